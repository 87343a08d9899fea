"""Stop rules of a :class:`capsort.simulation.Simulation`.

Ending rules (``check(sim) -> reason or None``, after each accepted step):

* :class:`OutletReached` — the centroid passes the outlet station; records
  ``outlet_dy``, the centroid ``y`` there (linear between the two accepted
  states around the crossing);
* :class:`Stagnation` — the centroid travelled less than ``distance`` over
  ``window`` flow times (a capsule stuck in front of the obstacle): a
  physical outcome, the run is ``done``;
* :class:`SteadyState` — a series quantity (the shear scene's Taylor ``D``)
  changed by less than ``tol`` over ``window``.

Failure rules (``failure = True``: applied to every candidate state, raising
:class:`capsort.stepping.NumericalTrouble`, so the state is never accepted
and the run fails with the last good state kept):

* :class:`ShapeRunaway` — ``A/A0 − 1`` above a bound, ``|V/V0 − 1|`` above another
  (the enclosed fluid cannot leave), or either not finite;
* :class:`LeftDomain` — a membrane node outside the fluid domain.

Lengths in ``a``, times in the scene's unit.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

import numpy as np

from .handlers import Series
from .stepping import NumericalTrouble

if TYPE_CHECKING:  # pragma: no cover
    from .simulation import Simulation

__all__ = ["StopRule", "OutletReached", "Stagnation", "SteadyState", "ShapeRunaway",
           "LeftDomain", "CapsulesOverlap", "MAX_AREA_CHANGE", "MAX_VOLUME_DRIFT",
           "WARN_NODE_SPACING", "MAX_NODE_SPACING", "SUSPECT_VOLUME_DRIFT", "suspect"]

log = logging.getLogger("capsort")

#: ``A/A0 − 1`` beyond which a run is stopped as a runaway (a physical capsule of
#: the paper reaches at most ~0.5 at Ca = 0.3).
MAX_AREA_CHANGE = 5.0
#: ``|V/V0 − 1|`` beyond which a run is stopped: the enclosed fluid cannot leave,
#: so this much drift is numerical.  Loose on purpose (runs without the volume
#: correction drift by up to ~8 % and are reported as such); a Ca 0.3 capsule
#: held on the obstacle by the kinematic contact limiter ran on to V/V0 = 0.24
#: before this rule.
MAX_VOLUME_DRIFT = 0.2
#: A membrane stretched so far that its nodes are farther apart than this
#: (units ``a``) is no longer resolved by its degree: a warning, once.  On a
#: Ca 0.3 capsule spreading over the obstacle (degree 12) the single layer's
#: volume flux with the default rotated rule and with one twice as fine agreed
#: to 0.1 % of the volume per flow time up to a spacing of 0.9, differed by
#: 0.4 % at 1.1 and by 7 % at 1.3 (``benchmarks/volume_flux.py --resolution``).
WARN_NODE_SPACING = 1.0
#: Node spacing (``a``) beyond which a state fails: there the single layer's volume
#: flux with its rule and with one twice as fine differ by 7 % of the volume per flow
#: time (−4.4 % against +2.7 % at 1.30, 25 % apart at 1.54; same probe,
#: ``benchmarks/results/rear_corner.md``), so the state no longer solves the
#: equations.  Runs that reach the outlet stay below 0.92 (Ca 0.3 at degree 16 the
#: largest); a Ca 0.3 capsule draping over the obstacle at degree 16 went on to 2.1 a
#: at a step of ~1e-3 and ~30 s a step, crawling instead of ending.
MAX_NODE_SPACING = 1.3
#: ``|V/V0 − 1|`` beyond which a run that finished is marked ``suspect`` in its
#: summary (its answer is not resolved): the resolved device runs of the docs'
#: tables drift by at most 0.42 %, the five collapses measured first drifted by
#: 2 % (:meth:`ShapeRunaway._resolution`), and a Ca 0.3 capsule that reached the
#: outlet with the obstacle 0.01 off the mid-plane had drifted 12.4 % at degree 16.
SUSPECT_VOLUME_DRIFT = 0.02


class StopRule:
    """A condition that ends a run (see the module docstring)."""

    failure = False

    def check(self, sim: Simulation) -> str | None:
        """A reason to stop after the current step, or None."""
        return None

    def check_state(self, t: float, surface) -> None:
        """Failure rules: raise :class:`NumericalTrouble` for a state that must not be accepted."""

    def summary(self) -> dict:
        return {}


class OutletReached(StopRule):
    """Stop when the centroid reaches ``x >= station``; ``outlet_dy`` is its ``y`` there.

    Several capsules (a :class:`capsort.system.CapsuleSystem`): each capsule
    that reaches the station has its ``outlet_dy`` recorded and is retired
    (:meth:`capsort.simulation.Simulation.retire`: it stands still and no longer
    moves the others); the run stops when all have.  ``outlet_dy`` is then a
    list, one per capsule (None for one that never arrived).

    Parameters
    ----------
    station : float
        x of the outlet station (``a``).
    """

    def __init__(self, station: float):
        self.station = float(station)
        self._dy: list | None = None
        self._previous = None  # centroids of the previous accepted state

    @property
    def outlet_dy(self):
        if self._dy is None:
            return None
        return self._dy[0] if len(self._dy) == 1 else list(self._dy)

    def check(self, sim):
        c = np.atleast_2d(sim.problem.centroid(sim.state))
        several = len(c) > 1
        if self._dy is None:  # a resumed system knows its retired capsules' values
            records = getattr(sim.problem, "records", [{}] * len(c))
            self._dy = [r.get("outlet_dy") for r in records]
        prev, self._previous = self._previous, c
        for k in range(len(c)):
            if self._dy[k] is not None or c[k, 0] < self.station:
                continue
            if prev is None or prev[k, 0] >= self.station:
                dy = float(c[k, 1])
            else:
                w = (self.station - prev[k, 0]) / (c[k, 0] - prev[k, 0])
                dy = float(prev[k, 1] + w * (c[k, 1] - prev[k, 1]))
            self._dy[k] = dy
            if several:
                sim.retire(k, outlet_dy=dy)
        return "outlet" if all(d is not None for d in self._dy) else None

    def summary(self):
        return {"outlet_station": self.station, "outlet_dy": self.outlet_dy}


class Stagnation(StopRule):
    """Stop when the centroid travelled less than ``distance`` over the last ``window``.

    Uses the rows of the run's :class:`capsort.handlers.Series` (only rows
    recorded since this run started or resumed count, so a resumed run needs a
    full window of its own rows).
    """

    def __init__(self, window: float = 5.0, distance: float = 0.05):
        self.window = float(window)
        self.distance = float(distance)
        self.stuck_at = None

    def check(self, sim):
        series = sim.handler(Series)
        if series is None or not series.rows:
            return None
        ts = np.asarray(series.rows["t"])
        t = sim.t
        if t - ts[0] < self.window or ts[-1] <= sim.t0:
            return None
        k = int(np.searchsorted(ts, t - self.window))
        c = sim.problem.centroid(sim.state)
        if np.linalg.norm(c - np.asarray(series.rows["centroid"][k])) < self.distance:
            self.stuck_at = c.tolist()
            return "stagnation"
        return None

    def summary(self):
        return {} if self.stuck_at is None else {"stuck_at": self.stuck_at}


class SteadyState(StopRule):
    """Stop once ``quantity`` varied by less than ``tol`` over the last ``window`` (t >= t_min)."""

    def __init__(self, tol: float, quantity: str = "taylor_D", window: float = 1.0,
                 t_min: float = 2.0):
        self.tol, self.quantity = float(tol), quantity
        self.window, self.t_min = float(window), float(t_min)

    def check(self, sim):
        series = sim.handler(Series)
        if sim.t < self.t_min or series is None or series.last_t() != sim.t:
            return None
        ts = np.asarray(series.rows["t"])
        win = np.asarray(series.rows[self.quantity])[ts >= sim.t - self.window]
        # over time, for every capsule (several: a capsule axis after time)
        return "steady" if np.max(win.max(axis=0) - win.min(axis=0)) < self.tol else None


class ShapeRunaway(StopRule):
    """Fail when ``A/A0 − 1`` exceeds ``max_change``, the volume collapses, or either is not finite.

    A volume drift ``|V/V0 − 1|`` beyond ``max_volume_drift`` fails the state too, and so
    does a membrane whose nodes are farther apart than ``max_spacing``
    (:data:`MAX_NODE_SPACING`: it has outgrown its degree).

    Also keeps the largest area change and volume drift over every accepted
    state (``step_area_change``, ``step_volume_drift`` in the summary) and
    warns once when the volume drifts by more than ``warn_volume`` and once
    when the membrane's node spacing exceeds ``warn_spacing``
    (:data:`WARN_NODE_SPACING`), and once, loudly, when the drift passes
    :data:`SUSPECT_VOLUME_DRIFT` (the run goes on; :func:`suspect` marks its summary).
    """

    failure = True

    def __init__(self, area0: float, volume0: float, max_change: float = MAX_AREA_CHANGE,
                 warn_volume: float = 1e-3, max_volume_drift: float = MAX_VOLUME_DRIFT,
                 warn_spacing: float = WARN_NODE_SPACING,
                 max_spacing: float = MAX_NODE_SPACING):
        # arrays for several capsules (one per capsule), else numbers
        self.A0, self.V0 = np.asarray(area0, dtype=float), np.asarray(volume0, dtype=float)
        self.max_change, self.warn_volume = float(max_change), float(warn_volume)
        self.max_volume_drift = float(max_volume_drift)
        self.warn_spacing, self.max_spacing = float(warn_spacing), float(max_spacing)
        self.area_change = 0.0
        self.volume_drift = 0.0
        self._warned = self._warned_spacing = self._warned_suspect = False

    def check_state(self, t, surface):
        # several capsules (a capsort.system.SurfaceSet): per capsule, the worst counts
        rel = np.atleast_1d(surface.area() / self.A0 - 1.0)
        k = int(np.argmax(np.where(np.isfinite(rel), rel, np.inf)))
        which = f" of capsule {k}" if len(rel) > 1 else ""
        if not np.isfinite(rel[k]) or rel[k] > self.max_change:
            raise NumericalTrouble(f"area runaway{which} (A/A0 - 1 = {rel[k]:.3g})", t, None)
        rel = rel[k]
        ratios = np.atleast_1d(surface.volume() / self.V0)
        k = int(np.argmax(np.abs(ratios - 1.0)))
        ratio = ratios[k]
        dv = abs(ratio - 1.0)
        spacing = surface.node_spacing()
        resolution = self._resolution(surface, spacing)
        if not dv <= self.max_volume_drift:
            which = f" of capsule {k}" if len(ratios) > 1 else ""
            raise NumericalTrouble(f"volume collapse{which} (V/V0 = {ratio:.3g}, drift beyond "
                                   f"{self.max_volume_drift:g}){resolution}", t, None)
        if spacing > self.max_spacing:
            raise NumericalTrouble(f"membrane under-resolved (beyond {self.max_spacing:g} a)"
                                   f"{resolution}", t, None)
        self.area_change = max(self.area_change, rel)
        self.volume_drift = max(self.volume_drift, dv)
        if dv > self.warn_volume and not self._warned:
            self._warned = True
            log.warning("volume drift %.2e at t = %.3g exceeds %.0e", dv, t, self.warn_volume)
        if dv > SUSPECT_VOLUME_DRIFT and not self._warned_suspect:
            self._warned_suspect = True
            log.warning("volume drift %.1f %% at t = %.3g beyond %g %%%s: this run's answer "
                        "will not be resolved", 100 * dv, t, 100 * SUSPECT_VOLUME_DRIFT,
                        resolution)
        if resolution and not self._warned_spacing:
            self._warned_spacing = True
            log.warning("membrane under-resolved at t = %.3g%s", t, resolution)

    def _resolution(self, surface, spacing: float) -> str:
        """``": its nodes are … apart …; raise numerics.degree"`` when under-resolved, else ``""``.

        Why a volume collapses: in the five measured (Ca 0.25–0.3 on the
        obstacle at degree 10, 12, 16) the volume first drifted by 2 % when the
        nodes were 1.07–1.79 a apart, beyond :data:`WARN_NODE_SPACING`, and in
        the one probed the single layer's flux through the membrane was −20 %
        of the volume per flow time with its quadrature rule and −7 % with one
        twice as fine (``benchmarks/volume_flux.py --resolution``): the shape,
        not the flow, had lost its resolution.
        """
        if spacing <= self.warn_spacing:
            return ""
        return (f": its nodes are {spacing:.2f} a apart (stretched "
                f"{spacing * (surface.p + 1) / np.pi:.1f}x at degree {surface.p}); raise "
                "numerics.degree")

    def summary(self):
        return {"step_area_change": self.area_change, "step_volume_drift": self.volume_drift}


def suspect(summary: dict) -> str | None:
    """Why a run's answer is not resolved although it finished, or None.

    From the summary's ``volume_drift`` (largest ``|V/V0 − 1|`` over the
    recorded series, one value per capsule for several; it survives a resume)
    and, with ``numerics.volume_correction``, ``volume_restored`` (the volume it
    put back over the run, a fraction of V0: a drift hidden), each against
    :data:`SUSPECT_VOLUME_DRIFT`.
    """
    reasons = []
    for key, what in (("volume_drift", "volume drift"),
                      ("volume_restored", "volume put back by the correction")):
        value = summary.get(key)
        if value is None:
            continue
        values = np.atleast_1d(np.asarray(value, dtype=float))
        k = int(np.nanargmax(values)) if np.any(np.isfinite(values)) else 0
        if values[k] > SUSPECT_VOLUME_DRIFT:
            which = f" of capsule {k}" if len(values) > 1 else ""
            reasons.append(f"{what}{which} {100 * values[k]:.1f} %")
    if not reasons:
        return None
    return (f"{' and '.join(reasons)} beyond {100 * SUSPECT_VOLUME_DRIFT:g} %: the shape "
            "outgrew its resolution (raise numerics.degree or the preset)")


class LeftDomain(StopRule):
    """Fail when a membrane node is outside the fluid domain (it crossed a wall).

    Parameters
    ----------
    inside : callable ``points (n, 3) -> bool (n,)``
    """

    failure = True

    def __init__(self, inside):
        self.inside = inside

    def check_state(self, t, surface):
        n_out = int(np.count_nonzero(~self.inside(surface.points())))
        if n_out:
            raise NumericalTrouble(f"{n_out} membrane node(s) crossed a wall", t, None)


class CapsulesOverlap(StopRule):
    """Fail when a membrane node of one capsule is inside another (the membranes crossed).

    Retired capsules (past the outlet station) are left out: they no longer take part.
    """

    failure = True

    def check_state(self, t, surfaces):
        from capsort.solvers.capsule_pairs import NearSource

        active = getattr(surfaces, "active", [True] * len(surfaces))  # retired: ghosts
        sources = [NearSource(s) for s in surfaces]  # each capsule's grid and tree once
        for i, target in enumerate(surfaces):
            X = target.points()
            for j, source in enumerate(sources):
                if j != i and active[i] and active[j]:
                    n_in = int(np.count_nonzero(source.distance(X)[1]))
                    if n_in:
                        raise NumericalTrouble(f"{n_in} membrane node(s) of capsule {i} "
                                               f"inside capsule {j} (the membranes crossed)",
                                               t, None)
