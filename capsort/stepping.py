"""Explicit Runge–Kutta time integration of ``dy/dt = rhs(t, y)`` for capsule nodes.

Generic: the state ``y`` is any numpy array (node positions, spherical-harmonic
coefficients, several capsules stacked); scenes supply ``rhs`` and hooks.

Schemes (``method``):

* ``"bs23"`` (default) — Bogacki–Shampine 3(2) embedded pair, FSAL (3 new
  right-hand sides per accepted step), step size from the embedded error
  estimate.  The membrane problem is stiff (the relaxation rate of a degree-l
  membrane mode grows like ``l / Ca``), so the explicit stability limit, not
  accuracy, usually sets ``dt``; the error controller finds that limit by
  itself (an unstable step produces a large error estimate and is rejected),
  and a user ``dt_rule`` (e.g. ``C * Ca * dx_min``) can cap it.
* ``"rk3"`` (Shu–Osher SSP-RK3), ``"rk4"`` (classical) — fixed step ``dt`` or
  ``dt_rule(t, y)``.
* ``"rkc2"`` — damped second-order Runge–Kutta–Chebyshev (Sommeijer, Shampine &
  Verwer 1997; Verwer, Sommeijer & Hundsdorfer 2004); its ``s`` stages stretch
  the real stability interval to ``~0.65 s^2`` so the stiffness costs
  ``O(sqrt(rho dt))`` right-hand sides per step instead of ``O(rho dt)``.  The
  membrane spectrum is nearly real and negative (single layer times elastic
  stiffness, both symmetric positive), which is what RKC needs;
  ``spectral_radius(t, y)`` supplies the bound
  (:func:`capsort.schemes.power_spectral_radius` estimates one).  Fixed step
  ``dt`` by default; with ``adaptive=True`` the step comes from the
  local-error estimate of Sommeijer et al. (1997),
  ``(12 (y_n - y_{n+1}) + 6 h (F_n + F_{n+1})) / 15``, one more right-hand side
  per step (``F_{n+1}``, reused as the next step's first stage when no
  ``post_step`` changes the state).

Step control (the adaptive schemes): the error norm is ``max |err| / (atol + rtol
max |y|)``; a step with a norm above 1 is retried at ``max(0.2, 0.9 err^(-1/3))`` times
its size; after an accepted one the next step follows the predictive controller of
Gustafsson (1994), as in RKC (:func:`_growth`), and does not grow right after a
rejection.  What the controller remembers is part of a checkpoint (:meth:`Stepper.memory`).

Hooks:

* ``post_step(t, y) -> y`` — applied to every accepted state (e.g. the volume
  correction of :mod:`capsort.shear`); it must be small and is logged by the
  scene.
* ``check(t, y)`` — raise :class:`NumericalTrouble` for a physically runaway
  state (e.g. area blow-up); non-finite states are detected here as well.
* ``callbacks`` — ``cb(t, y, info)`` after every accepted step (diagnostics,
  progress, output); returning ``True`` stops the integration.

Multirate (``multirate=(anchor_rhs, stage_rhs)``): the right-hand side has a
slow part that is costly and smooth (capsort's: the FE wall correction) and a
fast, stiff one (the membrane's own single layer).  ``anchor_rhs(t, y) -> (f,
anchor)`` evaluates both and returns what it solved of the slow part;
``stage_rhs(t, y, anchors) -> f`` evaluates the fast part afresh and holds the
slow one from ``anchors``, ``((t_n, anchor_n), (t_{n-1}, anchor_{n-1}))``
newest first: the step's start and the previous step's (capsort's extrapolates
linearly between them, so the scheme stays second order).  A step's first
right-hand side and, where a scheme has one, its last (FSAL, RKC2's error
estimate) are anchors; the stages between hold.  Stability is the fast part's:
the held part is a forcing given in advance within the step.  The schemes
themselves are in :mod:`capsort.schemes`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from .schemes import bs23_step, rk4_step, rkc_stages, rkc_step, ssprk3_step

__all__ = ["NumericalTrouble", "StepInfo", "IntegrationResult", "Stepper", "integrate"]

log = logging.getLogger(__name__)


class NumericalTrouble(RuntimeError):
    """The integration broke down; carries the last good state.

    Attributes
    ----------
    t : float
        Time of the last good state.
    state : ndarray
        Last good state (a copy).
    reason : str
    """

    def __init__(self, reason: str, t: float, state: np.ndarray):
        super().__init__(f"numerical trouble at t = {t:.6g}: {reason}")
        self.reason = reason
        self.t = float(t)
        self.state = None if state is None else np.array(state, copy=True)


@dataclass
class StepInfo:
    """What a callback learns about the step just accepted."""

    step: int
    dt: float
    n_rhs: int
    rejected: int
    error: float | None = None
    dt_next: float | None = None  # the step the controller proposes next (for checkpoints)


@dataclass
class IntegrationResult:
    """Outcome of :func:`integrate`."""

    t: float
    state: np.ndarray
    steps: int
    rejected: int
    n_rhs: int
    stopped_by_callback: bool = False
    dt_history: list[float] = field(default_factory=list)


def _finite(a) -> bool:
    return bool(np.all(np.isfinite(a)))


class Stepper:
    """Explicit Runge–Kutta stepper of ``dy/dt = rhs(t, y)``: one accepted step per call.

    The loop of :func:`integrate` and of :class:`capsort.simulation.Simulation`
    is built on it; the parameters are those of :func:`integrate`.

    Attributes
    ----------
    t : float
        Time of the current (last accepted) state.
    y : ndarray
        The current state.
    dt : float
        The step the controller proposes next.
    steps, rejected, n_rhs : int
        Counters (accepted steps, rejected trial steps, right-hand sides).
    history : list of float
        Accepted step sizes.
    """

    def __init__(self, rhs, state, t0: float, *, method: str = "bs23", dt: float | None = None,
                 dt_rule=None, dt_max: float = math.inf, dt_min: float = 1e-10,
                 rtol: float = 1e-4, atol: float = 1e-6, max_steps: int = 10_000_000,
                 post_step=None, check=None, spectral_radius=None,
                 adaptive: bool | None = None, t_end: float | None = None, multirate=None,
                 memory: dict | None = None):
        if method not in ("bs23", "rk3", "rk4", "rkc2"):
            raise ValueError(f"unknown method {method!r} (bs23 | rk3 | rk4 | rkc2)")
        adaptive = (method == "bs23") if adaptive is None else bool(adaptive)
        if adaptive and method in ("rk3", "rk4"):
            raise ValueError(f"method {method!r} has no error estimate (adaptive=False)")
        if method == "rkc2" and spectral_radius is None:
            raise ValueError("method 'rkc2' needs spectral_radius(t, y)")
        self.rhs, self.method, self.adaptive = rhs, method, adaptive
        if multirate is None:  # one rate: every right-hand side solves everything
            multirate = (lambda tt, yy: (rhs(tt, yy), None), lambda tt, yy, _: rhs(tt, yy))
        self._anchor_fn, self._stage_fn = multirate
        self.dt_rule, self.dt_max, self.dt_min = dt_rule, dt_max, dt_min
        self.rtol, self.atol, self.max_steps = rtol, atol, max_steps
        self.post_step, self.check, self.spectral_radius = post_step, check, spectral_radius
        self.y = np.array(state, copy=True)
        self.t = float(t0)
        if dt is None:
            span = (t_end - t0) if t_end is not None else 1.0
            dt = dt_rule(self.t, self.y) if dt_rule is not None else 1e-3 * span
        self.dt = min(float(dt), dt_max)
        self.steps = self.rejected = self.n_rhs = 0
        self.history: list[float] = []
        self._k1 = None  # rhs at the current state when known (FSAL)
        # multirate: the slow parts solved with _k1 and at the previous step's start,
        # ((t, part), ...) newest first; what the inner stages hold
        self._anchors: tuple = ()
        # the step controller's memory (:meth:`memory`): the last accepted step's error
        # and size, and whether a trial was rejected since
        memory = memory or {}
        self._err_prev = memory.get("err_prev")
        self._h_prev = memory.get("h_prev")
        self._after_reject = bool(memory.get("after_reject", False))
        if check is not None:
            check(self.t, self.y)

    def memory(self) -> dict:
        """What the step controller remembers (for a checkpoint; ``memory=`` restores it)."""
        return {k: v for k, v in (("err_prev", self._err_prev), ("h_prev", self._h_prev),
                                  ("after_reject", self._after_reject)) if v is not None}

    def _anchor_rhs(self, tt, yy):
        """A right-hand side that solves the slow part too: ``(f, anchor)``."""
        self.n_rhs += 1
        out, anchor = self._anchor_fn(tt, yy)
        if not _finite(out):
            raise _NonFinite()
        return out, anchor

    def _new_anchor(self, t, anchor):
        """Record the slow part solved at ``t`` (the previous step's start kept too)."""
        older = tuple(a for a in self._anchors if a[0] < t)[:1]
        self._anchors = ((t, anchor),) + older

    def _stage_rhs(self, anchors):
        """The right-hand side of a step's inner stages (the slow part held from ``anchors``)."""

        def rhs(tt, yy):
            self.n_rhs += 1
            out = self._stage_fn(tt, yy, anchors)
            if not _finite(out):
                raise _NonFinite()
            return out

        return rhs

    def forget(self) -> None:
        """Drop what the stepper carries over from the last step (the FSAL derivative and
        the multirate anchors): the right-hand side itself changed (a capsule left)."""
        self._k1 = None
        self._anchors = ()

    def derivative(self) -> np.ndarray:
        """``rhs(t, y)`` at the current state (reused when the last step already has it).

        May hold non-finite values (e.g. the last good state of a failed run);
        only a finite derivative is kept for the next step.
        """
        if self._k1 is not None:
            return self._k1
        self.n_rhs += 1
        k, anchor = self._anchor_fn(self.t, self.y)
        if _finite(k):
            self._k1 = k
            self._new_anchor(self.t, anchor)
        return k

    def step(self, t_end: float = math.inf) -> StepInfo:
        """Advance by one accepted step, not beyond ``t_end``; rejected trials are retried.

        Raises
        ------
        NumericalTrouble
            Non-finite state, step-size collapse, ``check`` failure or ``max_steps``;
            the stepper keeps the last good state.
        """
        method, adaptive = self.method, self.adaptive
        while True:
            t, y = self.t, self.y
            if self.steps >= self.max_steps:
                raise NumericalTrouble(f"max_steps = {self.max_steps} reached", t, y)
            h = self.dt
            if self.dt_rule is not None:
                h = min(h, self.dt_rule(t, y))
            h = min(h, self.dt_max, t_end - t)
            err_norm = None
            try:
                if self._k1 is None:
                    self._k1, anchor = self._anchor_rhs(t, y)
                    self._new_anchor(t, anchor)
                k1 = self._k1
                stage = self._stage_rhs(self._anchors)
                anchor_last = None
                if method == "bs23":
                    y_new, err, k_last, anchor_last = bs23_step(stage, self._anchor_rhs, t, y,
                                                                 h, k1)
                elif method == "rkc2":
                    s = rkc_stages(h, self.spectral_radius(t, y))
                    y_new, _ = rkc_step(stage, t, y, h, k1, s)
                    k_last = None
                    if adaptive:
                        k_last, anchor_last = self._anchor_rhs(t + h, y_new)
                        err = (12.0 * (y - y_new) + 6.0 * h * (k1 + k_last)) / 15.0
                else:
                    stepper = rk4_step if method == "rk4" else ssprk3_step
                    y_new, _ = stepper(stage, t, y, h, k1)
                    k_last = None
                if adaptive:
                    scale = self.atol + self.rtol * np.max(np.abs(y))
                    err_norm = float(np.max(np.abs(err)) / scale)
                    if not np.isfinite(err_norm):
                        raise _NonFinite()
            except _NonFinite:
                if not adaptive:
                    raise NumericalTrouble("non-finite velocity or state", t, y) from None
                self.rejected += 1
                self.dt = 0.25 * h
                if self.dt < self.dt_min:
                    raise NumericalTrouble("non-finite state and step size collapsed", t,
                                           y) from None
                log.debug("non-finite trial state at t=%g, dt -> %g", t, self.dt)
                continue
            if adaptive:
                # local error O(h^3) for both (BS23's embedded 2nd-order solution and RKC2):
                # exponent 1/3, safety 0.9
                fac = 0.9 * err_norm ** (-1.0 / 3.0) if err_norm > 0 else 5.0
                if err_norm > 1.0:
                    self.rejected += 1
                    self._after_reject = True
                    self.dt = h * max(0.2, fac)
                    if self.dt < self.dt_min:
                        raise NumericalTrouble(f"step size collapsed below {self.dt_min:g}", t,
                                               y)
                    continue
                self.dt = min(h * _growth(fac, err_norm, h, self._err_prev, self._h_prev,
                                          self._after_reject), self.dt_max)
                self._err_prev, self._h_prev, self._after_reject = err_norm, h, False
            break
        if not _finite(y_new):
            raise NumericalTrouble("non-finite state", t, y)
        t_new = t + h
        if self.post_step is not None:
            y_new = self.post_step(t_new, y_new)
            k_last = None  # the state changed: FSAL derivative no longer valid
        if self.check is not None:
            try:
                self.check(t_new, y_new)
            except NumericalTrouble as exc:
                raise NumericalTrouble(exc.reason, t, y) from exc
        self.y, self.t = y_new, t_new
        self._k1 = k_last
        if k_last is not None:
            self._new_anchor(t_new, anchor_last)
        self.steps += 1
        self.history.append(h)
        return StepInfo(step=self.steps, dt=h, n_rhs=self.n_rhs, rejected=self.rejected,
                        error=err_norm, dt_next=self.dt)


def _growth(fac: float, err: float, h: float, err_prev: float | None, h_prev: float | None,
            after_reject: bool) -> float:
    """Factor of the next step after an accepted one of size ``h`` and error ``err`` (≤ 1).

    ``fac`` is the elementary ``0.9 err^(-1/3)``.  With the previous accepted
    step's error and size, the predictive controller of Gustafsson (1994), the
    one of RKC (Sommeijer, Shampine & Verwer 1997), bounds it by
    ``fac (h / h_prev) (err_prev / err)^(1/3)``: a growing error slows the growth
    before it forces a rejection.  After a rejected trial the step does not grow
    (Hairer, Nørsett & Wanner, *Solving ODEs I*, §II.4).  Within [0.2, 5].
    """
    if err_prev is not None and h_prev and err > 0.0:
        fac = min(fac, fac * (h / h_prev) * (max(err_prev, 1e-10) / err) ** (1.0 / 3.0))
    if after_reject:
        fac = min(fac, 1.0)
    return min(5.0, max(0.2, fac))


def integrate(
    rhs: Callable[[float, np.ndarray], np.ndarray],
    state: np.ndarray,
    t0: float,
    t_end: float,
    *,
    method: str = "bs23",
    dt: float | None = None,
    dt_rule: Callable[[float, np.ndarray], float] | None = None,
    dt_max: float = math.inf,
    dt_min: float = 1e-10,
    rtol: float = 1e-4,
    atol: float = 1e-6,
    max_steps: int = 10_000_000,
    post_step: Callable[[float, np.ndarray], np.ndarray] | None = None,
    check: Callable[[float, np.ndarray], None] | None = None,
    callbacks: Sequence[Callable[[float, np.ndarray, StepInfo], bool | None]] = (),
    spectral_radius: Callable[[float, np.ndarray], float] | None = None,
    adaptive: bool | None = None,
    multirate=None,
) -> IntegrationResult:
    """Integrate ``dy/dt = rhs(t, y)`` from ``t0`` to ``t_end``.

    Parameters
    ----------
    rhs : callable ``(t, y) -> dy/dt``
        Same shape as ``y``; may raise :class:`NumericalTrouble`.
    state : ndarray
        Initial state (not modified).
    t0, t_end : float
        Time interval (scene units; shear: ``1/gamma_dot``).
    method : {"bs23", "rk3", "rk4", "rkc2"}
    dt : float, optional
        Fixed step for ``rk3``/``rk4``, initial step for ``bs23`` (default: from
        ``dt_rule`` or ``1e-3 (t_end - t0)``).
    dt_rule : callable ``(t, y) -> float``, optional
        Stability cap evaluated before every step (e.g. ``C * Ca / p``).
    dt_max, dt_min : float
        Bounds; a step below ``dt_min`` raises :class:`NumericalTrouble`.
    rtol, atol : float
        Embedded error tolerance, ``max |err| / (atol + rtol max|y|) <= 1``.
    max_steps : int
    post_step, check, callbacks
        Hooks, see the module docstring.
    spectral_radius : callable ``(t, y) -> float``, optional
        Upper bound of the Jacobian's spectral radius; required by ``rkc2``,
        which picks its number of stages from ``dt * spectral_radius``.
    adaptive : bool, optional
        Error-controlled step size; default True for ``bs23``, False otherwise;
        ``rkc2`` supports both, ``rk3``/``rk4`` only fixed steps.
    multirate : (anchor_rhs, stage_rhs), optional
        Hold a slow part across each step's inner stages (module docstring).

    Returns
    -------
    IntegrationResult

    Raises
    ------
    NumericalTrouble
        Non-finite state or right-hand side, step-size collapse, ``check``
        failure; ``.state`` is the last accepted (good) state.
    """
    st = Stepper(rhs, state, t0, method=method, dt=dt, dt_rule=dt_rule, dt_max=dt_max,
                 dt_min=dt_min, rtol=rtol, atol=atol, max_steps=max_steps, post_step=post_step,
                 check=check, spectral_radius=spectral_radius, adaptive=adaptive, t_end=t_end,
                 multirate=multirate)
    stop = False
    while st.t < t_end - 1e-12 * max(1.0, abs(t_end)) and not stop:
        info = st.step(t_end)
        for cb in callbacks:
            if cb(st.t, st.y, info):
                stop = True
    return IntegrationResult(t=st.t, state=st.y, steps=st.steps, rejected=st.rejected,
                             n_rhs=st.n_rhs, stopped_by_callback=stop, dt_history=st.history)


class _NonFinite(Exception):
    """Internal: a trial right-hand side or state was not finite."""
