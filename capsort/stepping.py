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
  ``spectral_radius(t, y)`` supplies the bound (:func:`power_spectral_radius`
  estimates one).  Fixed step ``dt`` by default; with ``adaptive=True`` the
  step comes from the local-error estimate of Sommeijer et al. (1997),
  ``(12 (y_n - y_{n+1}) + 6 h (F_n + F_{n+1})) / 15``, one more right-hand side
  per step (``F_{n+1}``, reused as the next step's first stage when no
  ``post_step`` changes the state).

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
``stage_rhs(t, y, anchor) -> f`` evaluates the fast part afresh and holds the
slow one at ``anchor``.  A step's first right-hand side (at its accepted start
state) and, where a scheme has one, its last (at the new state: FSAL, RKC2's
error estimate) are anchors; the stages between hold the first's.  The slow
part is then solved once per accepted step instead of at every stage, at the
cost of an ``O(h)`` error in it over the step, which the error estimate sees
through the last right-hand side.  Stability is the fast part's: the held
part is a constant forcing within the step.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = ["NumericalTrouble", "StepInfo", "IntegrationResult", "Stepper", "integrate",
           "power_spectral_radius"]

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


# Butcher tableaux -----------------------------------------------------------
_RK4 = (
    [[], [0.5], [0.0, 0.5], [0.0, 0.0, 1.0]],
    [1 / 6, 1 / 3, 1 / 3, 1 / 6],
    [0.0, 0.5, 0.5, 1.0],
)


def _rk4_step(rhs, t, y, dt, k1=None):
    A, b, c = _RK4
    ks = [rhs(t, y) if k1 is None else k1]
    for i in range(1, 4):
        yi = y + dt * sum(a * k for a, k in zip(A[i], ks, strict=False) if a)
        ks.append(rhs(t + c[i] * dt, yi))
    return y + dt * sum(bi * k for bi, k in zip(b, ks, strict=True)), 4


def _ssprk3_step(rhs, t, y, dt, k1=None):
    k = rhs(t, y) if k1 is None else k1
    y1 = y + dt * k
    y2 = 0.75 * y + 0.25 * (y1 + dt * rhs(t + dt, y1))
    return y / 3.0 + 2.0 / 3.0 * (y2 + dt * rhs(t + 0.5 * dt, y2)), 3


def _bs23_step(rhs, last_rhs, t, y, dt, k1):
    """One Bogacki–Shampine step: ``(y3, error vector, k4, anchor)``.

    ``k4`` is the right-hand side at the new point, from ``last_rhs -> (k4, anchor)``
    (FSAL: the next step's first).
    """
    k2 = rhs(t + 0.5 * dt, y + 0.5 * dt * k1)
    k3 = rhs(t + 0.75 * dt, y + 0.75 * dt * k2)
    y3 = y + dt * (2 / 9 * k1 + 1 / 3 * k2 + 4 / 9 * k3)
    k4, anchor = last_rhs(t + dt, y3)
    err = dt * (-5 / 72 * k1 + 1 / 12 * k2 + 1 / 9 * k3 - 1 / 8 * k4)
    return y3, err, k4, anchor


def _rkc_coefficients(s: int, eps: float = 2.0 / 13.0):
    """Damped second-order Runge–Kutta–Chebyshev coefficients (Verwer et al. 2004).

    Returns ``(mu, nu, mu_t, gamma_t, c)`` per stage ``j = 1..s`` (index 0 unused)
    and the real stability bound ``beta ~ 0.65 s^2``.
    """
    w0 = 1.0 + eps / s**2
    T = np.zeros(s + 1)
    dT = np.zeros(s + 1)
    d2T = np.zeros(s + 1)
    T[0], T[1], dT[1] = 1.0, w0, 1.0
    for j in range(2, s + 1):
        T[j] = 2 * w0 * T[j - 1] - T[j - 2]
        dT[j] = 2 * T[j - 1] + 2 * w0 * dT[j - 1] - dT[j - 2]
        d2T[j] = 4 * dT[j - 1] + 2 * w0 * d2T[j - 1] - d2T[j - 2]
    w1 = dT[s] / d2T[s]
    b = np.zeros(s + 1)
    b[2:] = d2T[2:] / dT[2:] ** 2
    b[0] = b[1] = b[2]
    a = 1.0 - b * T
    mu = np.zeros(s + 1)
    nu = np.zeros(s + 1)
    mu_t = np.zeros(s + 1)
    gam_t = np.zeros(s + 1)
    c = np.zeros(s + 1)
    mu_t[1] = b[1] * w1
    for j in range(2, s + 1):
        mu[j] = 2 * b[j] * w0 / b[j - 1]
        nu[j] = -b[j] / b[j - 2]
        mu_t[j] = 2 * b[j] * w1 / b[j - 1]
        gam_t[j] = -a[j - 1] * mu_t[j]
    c[2:] = w1 * d2T[2:] / dT[2:]
    c[1] = c[2] / dT[2]
    c[s] = 1.0
    beta = (w0 + 1.0) / w1
    return mu, nu, mu_t, gam_t, c, beta


def rkc_stages(h: float, rho: float) -> int:
    """Stages of damped RKC2 so that ``h * rho`` fits its real stability interval."""
    return max(2, 1 + int(math.ceil(math.sqrt(1.0 + 1.54 * h * rho))))


def _rkc_step(rhs, t, y, h, k1, s):
    mu, nu, mu_t, gam_t, c, _ = _rkc_coefficients(s)
    y_prev2 = y
    y_prev = y + mu_t[1] * h * k1
    for j in range(2, s + 1):
        f = rhs(t + c[j - 1] * h, y_prev)
        y_j = ((1.0 - mu[j] - nu[j]) * y + mu[j] * y_prev + nu[j] * y_prev2
               + mu_t[j] * h * f + gam_t[j] * h * k1)
        y_prev2, y_prev = y_prev, y_j
    return y_prev, s


def power_spectral_radius(rhs: Callable[[float, np.ndarray], np.ndarray], t: float,
                          y: np.ndarray, v: np.ndarray | None = None, iters: int = 12,
                          rtol: float = 0.02, seed: int = 0) -> tuple[float, np.ndarray]:
    """Spectral radius of the Jacobian of ``rhs`` at ``(t, y)`` by the nonlinear power method.

    ``J v ~ (rhs(t, y + e v) - rhs(t, y)) / e`` with ``e`` a small multiple of
    ``|y|`` (Sommeijer, Shampine & Verwer 1997, section 3.4).  Stops when two
    successive estimates agree to ``rtol`` or after ``iters`` products; the power
    method approaches the largest ``|lambda|`` from below, so callers add a
    margin.  Pass the returned vector back as ``v`` to warm-start the next call.

    Returns
    -------
    rho : float
        Estimate of ``max |lambda(J)|`` (units: 1 / time).
    v : ndarray
        The last iterate (unit norm).
    """
    y = np.asarray(y)  # real, or complex (spherical-harmonic coefficients: a real-linear J)
    f0 = rhs(t, y)
    if v is None:
        rng = np.random.default_rng(seed)
        v = rng.standard_normal(y.shape)
        if np.iscomplexobj(y):
            v = v + 1j * rng.standard_normal(y.shape)
    v = v / np.linalg.norm(v)
    eps = 1e-7 * max(1.0, float(np.linalg.norm(y)))
    rho = 0.0
    for _ in range(iters):
        jv = (rhs(t, y + eps * v) - f0) / eps
        new = float(np.linalg.norm(jv))
        if new == 0.0 or not np.isfinite(new):
            break
        v = jv / new
        if abs(new - rho) <= rtol * new:
            rho = new
            break
        rho = new
    return rho, v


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
                 adaptive: bool | None = None, t_end: float | None = None, multirate=None):
        if method not in ("bs23", "rk3", "rk4", "rkc2"):
            raise ValueError(f"unknown method {method!r} (bs23 | rk3 | rk4 | rkc2)")
        adaptive = (method == "bs23") if adaptive is None else bool(adaptive)
        if adaptive and method in ("rk3", "rk4"):
            raise ValueError(f"method {method!r} has no error estimate (adaptive=False)")
        if method == "rkc2" and spectral_radius is None:
            raise ValueError("method 'rkc2' needs spectral_radius(t, y)")
        self.rhs, self.method, self.adaptive = rhs, method, adaptive
        self.multirate = multirate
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
        if check is not None:
            check(self.t, self.y)

    def _rhs(self, tt, yy):
        self.n_rhs += 1
        out = self.rhs(tt, yy)
        if not _finite(out):
            raise _NonFinite()
        return out

    def _anchor_rhs(self, tt, yy):
        """A right-hand side that solves the slow part too: ``(f, anchor)``."""
        if self.multirate is None:
            return self._rhs(tt, yy), None
        self.n_rhs += 1
        out, anchor = self.multirate[0](tt, yy)
        if not _finite(out):
            raise _NonFinite()
        return out, anchor

    def _new_anchor(self, t, anchor):
        """Record the slow part solved at ``t`` (the previous step's start kept too)."""
        older = tuple(a for a in self._anchors if a[0] < t)[:1]
        self._anchors = ((t, anchor),) + older

    def _stage_rhs(self, anchors):
        """The right-hand side of a step's inner stages (the slow part held from ``anchors``)."""
        if self.multirate is None:
            return self._rhs
        stage = self.multirate[1]

        def rhs(tt, yy):
            self.n_rhs += 1
            out = stage(tt, yy, anchors)
            if not _finite(out):
                raise _NonFinite()
            return out

        return rhs

    def derivative(self) -> np.ndarray:
        """``rhs(t, y)`` at the current state (reused when the last step already has it).

        May hold non-finite values (e.g. the last good state of a failed run);
        only a finite derivative is kept for the next step.
        """
        if self._k1 is not None:
            return self._k1
        self.n_rhs += 1
        k, anchor = ((self.rhs(self.t, self.y), None) if self.multirate is None
                     else self.multirate[0](self.t, self.y))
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
                    y_new, err, k_last, anchor_last = _bs23_step(stage, self._anchor_rhs, t, y,
                                                                 h, k1)
                elif method == "rkc2":
                    s = rkc_stages(h, self.spectral_radius(t, y))
                    y_new, _ = _rkc_step(stage, t, y, h, k1, s)
                    k_last = None
                    if adaptive:
                        k_last, anchor_last = self._anchor_rhs(t + h, y_new)
                        err = (12.0 * (y - y_new) + 6.0 * h * (k1 + k_last)) / 15.0
                else:
                    stepper = _rk4_step if method == "rk4" else _ssprk3_step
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
                    self.dt = h * max(0.2, fac)
                    if self.dt < self.dt_min:
                        raise NumericalTrouble(f"step size collapsed below {self.dt_min:g}", t,
                                               y)
                    continue
                self.dt = min(h * min(5.0, max(0.2, fac)), self.dt_max)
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
