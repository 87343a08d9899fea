"""Output handlers of a :class:`capsort.simulation.Simulation`.

A handler is told about the start of a run, every accepted step, a stop rule
firing (``on_stop``) and the end.  The ones here record what a run directory
holds (DESIGN §7):

* :class:`Series` — the time series of ``result.h5`` on a regular time grid,
  plus the state at which the run stops;
* :class:`Snapshots` — surface snapshots (ParaView, figures) on a regular grid,
  the first and the last state included;
* :class:`Checkpoints` — ``checkpoint.h5`` on a regular grid, everything a
  killed run needs to continue (:meth:`capsort.simulation.Simulation.restore`);
* :class:`ProgressReport` — a bar on a terminal, log lines otherwise;
* :class:`DegreeAdaptation` — raises the capsule's degree when its membrane
  stretches beyond what the degree resolves.

Times are the scene's (``a/U``; shear ``1/γ̇``).  The sampling grids are
regular (``k * every`` from the start), so a resumed run samples at the same
times as an uninterrupted one.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

import numpy as np

from .io.checkpoint import write_checkpoint
from .io.progress import Progress
from .stepping import NumericalTrouble

if TYPE_CHECKING:  # pragma: no cover
    from .simulation import Simulation

__all__ = ["Handler", "Series", "Snapshots", "Checkpoints", "ProgressReport",
           "DegreeAdaptation", "RAISE_NODE_SPACING", "DEGREE_STEP"]

log = logging.getLogger("capsort")

_TIME_TOL = 1e-9  # a step landing this close before a grid time counts as on it
#: Node spacing (``a``) beyond which :class:`DegreeAdaptation` raises the degree: the
#: single layer's volume flux with its rule and one twice as fine agreed to 0.1 % of
#: the volume per flow time up to 0.9 on a Ca 0.3 capsule spreading over the obstacle
#: and parted beyond 1.1 (:data:`capsort.stop_rules.WARN_NODE_SPACING`).
RAISE_NODE_SPACING = 0.9
#: Degrees added at a time (10 -> 14 shrinks the spacing by 11/15).
DEGREE_STEP = 4


class Handler:
    """Something told about a run's start, each accepted step, a stop and its end.

    Subclasses override what they need.  A handler whose progress must
    survive a checkpoint implements :meth:`state` and :meth:`restore` and has
    a unique :attr:`name`.
    """

    name = "handler"

    def on_start(self, sim: Simulation) -> None:
        """Called once before the first step (also when resuming)."""

    def on_step(self, sim: Simulation) -> None:
        """Called after every accepted step."""

    def on_stop(self, sim: Simulation) -> None:
        """Called after the step on which a stop rule fired (``sim.stop_reason`` set)."""

    def on_end(self, sim: Simulation) -> None:
        """Called once when the run ends, whatever the reason."""

    def state(self) -> dict:
        """What a checkpoint keeps of this handler (plain arrays, lists and numbers)."""
        return {}

    def restore(self, state: dict) -> None:
        """Continue from :meth:`state` of an earlier run."""

    def summary(self) -> dict:
        """Scalars this handler adds to ``summary.json``."""
        return {}


class _Grid:
    """A regular time grid ``t0 + k every``: due at the first step at or past each time."""

    def __init__(self, every: float):
        self.every = float(every)
        self.next = None

    def start(self, t0: float) -> None:
        if self.next is None:
            self.next = t0 + self.every

    def due(self, t: float) -> bool:
        return t >= self.next - _TIME_TOL

    def advance(self, t: float) -> None:
        while self.next <= t + _TIME_TOL:
            self.next += self.every


class Series(Handler):
    """The time series: one row of the problem's diagnostics every ``every`` flow times.

    Each row holds ``t``, ``dt`` (the step that reached it), ``velocity`` (the
    mean velocity of the membrane nodes in that state: the area-weighted mean
    of the motion the state actually has) and the problem's diagnostics
    (:meth:`capsort.capsule.CapsuleProblem.diagnostics`).  The first state, the
    state a stop rule fired on and the final state are always rows.
    """

    name = "series"

    def __init__(self, every: float = 0.05):
        self.grid = _Grid(every)
        self.rows: dict[str, list] = {}

    def _record(self, sim: Simulation, dt: float) -> None:
        surf = sim.surface()
        try:
            rate = sim.rate()
        except NumericalTrouble:
            rate = None  # the last good state of a failed run may have no finite velocity
        row = {"t": sim.t, "dt": dt, "velocity": sim.problem.mean_velocity(surf, rate)}
        row.update(sim.problem.diagnostics(surf))
        for k, v in row.items():
            self.rows.setdefault(k, []).append(v)

    def last_t(self) -> float:
        return self.rows["t"][-1] if self.rows else -np.inf

    def on_start(self, sim):
        if not self.rows:
            self._record(sim, np.nan)
        self.grid.start(sim.t)

    def on_step(self, sim):
        if self.grid.due(sim.t):
            self._record(sim, sim.info.dt)
            self.grid.advance(sim.t)

    def on_stop(self, sim):
        if self.last_t() < sim.t:
            self._record(sim, sim.info.dt)

    def on_end(self, sim):
        if self.last_t() < sim.t:
            self._record(sim, np.nan)

    def arrays(self) -> dict[str, np.ndarray]:
        """The series as arrays, time along the first axis."""
        return {k: np.asarray(v) for k, v in self.rows.items()}

    def summary(self):
        """Extremes over the series and the final shape (DESIGN §7 summary keys)."""
        a = self.arrays()
        s = dict(max_tension=np.nanmax(a["max_tension"], axis=0),
                 max_energy=np.nanmax(a["max_energy"], axis=0),
                 max_area_change=np.max(a["area"] / a["area"][0] - 1.0, axis=0),
                 volume_drift=np.max(np.abs(a["volume"] / a["volume"][0] - 1.0), axis=0),
                 taylor_D=a["taylor_D"][-1], inclination_deg=a["inclination"][-1])
        if "node_spacing" in a:
            s["max_node_spacing"] = np.max(a["node_spacing"], axis=0)
        if "wall_distance" in a:
            s["min_wall_distance"] = np.min(a["wall_distance"], axis=0)
        # one capsule: numbers; several (a capsule axis after time): a list, one each
        return {k: v.tolist() if np.ndim(v) else float(v) for k, v in s.items()}

    def state(self):
        return {"rows": {k: np.asarray(v) for k, v in self.rows.items()},
                "next": self.grid.next}

    def restore(self, state):
        self.rows = {k: list(v) for k, v in state["rows"].items()}
        self.grid.next = float(state["next"])


class Snapshots(Handler):
    """Surface snapshots (points, triangles, energy density, tension) every ``every``.

    The first state and the last one (stop, ``t_end`` or the last good state
    of a failed run) are always kept.
    """

    name = "snapshots"

    def __init__(self, every: float = 1.0):
        self.grid = _Grid(every)
        self.snapshots: list[dict] = []

    def _take(self, sim) -> None:
        if self.snapshots and self.snapshots[-1]["t"] >= sim.t:
            return
        self.snapshots.append(sim.problem.snapshot(sim.t, sim.surface()))

    def on_start(self, sim):
        if not self.snapshots:
            self._take(sim)
        self.grid.start(sim.t)

    def on_step(self, sim):
        if self.grid.due(sim.t):
            self._take(sim)
            self.grid.advance(sim.t)

    def on_stop(self, sim):
        self._take(sim)

    def on_end(self, sim):
        self._take(sim)

    def state(self):
        return {"snapshots": self.snapshots, "next": self.grid.next}

    def restore(self, state):
        self.snapshots = list(state["snapshots"])
        self.grid.next = float(state["next"])


class Checkpoints(Handler):
    """``DIR/checkpoint.h5`` every ``every`` flow times (atomic), for ``capsort resume``.

    It holds the state, the proposed next step, the counters, the problem's
    accumulators and every handler's :meth:`Handler.state`.
    """

    name = "checkpoints"

    def __init__(self, directory, every: float = 5.0):
        self.directory = directory
        self.grid = _Grid(every)
        self.written = 0

    def on_start(self, sim):
        fresh = self.grid.next is None
        self.grid.start(sim.t)
        if fresh:  # the initial state: a run that fails at its first step keeps one too
            self.write(sim)

    def on_step(self, sim):
        if self.grid.due(sim.t):
            self.write(sim)
            self.grid.advance(sim.t)

    def write(self, sim) -> None:
        dt_next = sim.info.dt_next if sim.info is not None else sim.stepper.dt
        write_checkpoint(self.directory, dict(
            t=sim.t, state=sim.state, dt_next=dt_next, steps=sim.steps,
            stepper=sim.stepper.memory() if sim.stepper is not None else {},
            wall_time_s=sim.wall_time, problem=sim.problem.state(),
            handlers={h.name: h.state() for h in sim.handlers if h.state()}))
        self.written += 1

    def state(self):
        return {"next": self.grid.next}

    def restore(self, state):
        self.grid.next = float(state["next"])


class ProgressReport(Handler):
    """Progress towards ``t_end``: a bar on a terminal, a log line every 10 s otherwise.

    Parameters
    ----------
    mode : {"auto", "bar", "log", "none"}
    position : bool
        Also show the centroid's x and y (meshed scenes).
    """

    name = "progress"

    def __init__(self, mode: str = "auto", position: bool = False):
        self.mode = mode
        self.position = position
        self.bar = None

    def on_start(self, sim):
        self.bar = Progress(sim.stepping.t_end, self.mode, label=sim.label)

    def on_step(self, sim):
        info = {}
        if self.position:  # several capsules: the rearmost one's
            c = np.atleast_2d(sim.problem.centroid(sim.state))
            c = c[int(np.argmin(c[:, 0]))]
            info.update(x=float(c[0]), y=float(c[1]))
        self.bar.update(sim.t, **info, dt=float(sim.info.dt))

    def on_end(self, sim):
        if self.bar is not None:
            self.bar.close()


class DegreeAdaptation(Handler):
    """Raise the capsule's degree while its membrane outgrows it, up to ``max_degree``.

    After an accepted step whose nodes are farther apart than ``spacing`` (the
    largest distance between neighbouring nodes, ``a``), the run goes on at
    degree ``p + step`` (:meth:`capsort.simulation.Simulation.change_degree`:
    the same surface resampled, the material points of the finer grid on it).
    A floppy capsule spreading over the obstacle stretches its membrane 4–6×
    there and collapses numerically at a fixed degree ≤ 12 once the spacing
    passes ~1.1; the rest of a run keeps the degree it started with.  Opt-in
    (``numerics.max_degree``): raised from 10 to 14 and 18 while wrapping the
    obstacle's rear edge, the Ca 0.3 capsule released at 0.15 crawled there
    (dt 2e-4), whereas started at degree 16 it passes; the Ca 0.2 capsule raised
    from 10 to 14 reached the outlet 20 % off the run started at 14 — a late raise
    keeps the shape the low degree made.

    Parameters
    ----------
    max_degree : int
    spacing : float
        Default :data:`RAISE_NODE_SPACING`.
    step : int
        Default :data:`DEGREE_STEP`.
    """

    name = "degree"

    def __init__(self, max_degree: int, spacing: float = RAISE_NODE_SPACING,
                 step: int = DEGREE_STEP):
        self.max_degree, self.spacing, self.step = int(max_degree), float(spacing), int(step)
        self.changes: list[list[float]] = []  # [t, new degree] per raise

    def on_step(self, sim):
        p = sim.problem.p
        if p >= self.max_degree:
            return
        spacing = sim.surface().node_spacing()
        if spacing <= self.spacing:
            return
        q = min(p + self.step, self.max_degree)
        log.info("degree %d -> %d at t = %.4g: the membrane's nodes are %.2f a apart",
                 p, q, sim.t, spacing)
        sim.change_degree(q)
        self.changes.append([float(sim.t), q])

    def state(self):
        return {"changes": np.asarray(self.changes, dtype=float).reshape(-1, 2)}

    def restore(self, state):
        self.changes = [[float(t), int(q)] for t, q in np.asarray(state["changes"])]

    def summary(self):
        return {"degree_changes": [[t, int(q)] for t, q in self.changes]}
