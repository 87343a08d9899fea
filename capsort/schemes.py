"""One step of each explicit Runge–Kutta scheme of :mod:`capsort.stepping`, and RKC2's stiffness.

Pure functions of ``(rhs, t, y, h, k1, ...)``: ``rhs(t, y) -> dy/dt`` is called
for the stages, ``k1`` is the right-hand side at ``(t, y)`` (known to the
caller: FSAL, or the step's anchor in multirate stepping).  The loop that
chooses the step, rejects and retries is :class:`capsort.stepping.Stepper`.

* :func:`rk4_step` (classical), :func:`ssprk3_step` (Shu–Osher SSP-RK3): fixed step;
* :func:`bs23_step`: Bogacki–Shampine 3(2), FSAL, with its embedded error;
* :func:`rkc_step`: damped second-order Runge–Kutta–Chebyshev with ``s`` stages
  (Sommeijer, Shampine & Verwer 1997; Verwer, Sommeijer & Hundsdorfer 2004),
  real stability interval ``~0.65 s²``; :func:`rkc_stages` picks ``s`` from
  ``h ρ``, and :func:`power_spectral_radius` estimates ``ρ``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

__all__ = ["rk4_step", "ssprk3_step", "bs23_step", "rkc_step", "rkc_coefficients",
           "rkc_stages", "power_spectral_radius"]


# Butcher tableaux -----------------------------------------------------------
_RK4 = (
    [[], [0.5], [0.0, 0.5], [0.0, 0.0, 1.0]],
    [1 / 6, 1 / 3, 1 / 3, 1 / 6],
    [0.0, 0.5, 0.5, 1.0],
)


def rk4_step(rhs, t, y, dt, k1=None):
    A, b, c = _RK4
    ks = [rhs(t, y) if k1 is None else k1]
    for i in range(1, 4):
        yi = y + dt * sum(a * k for a, k in zip(A[i], ks, strict=False) if a)
        ks.append(rhs(t + c[i] * dt, yi))
    return y + dt * sum(bi * k for bi, k in zip(b, ks, strict=True)), 4


def ssprk3_step(rhs, t, y, dt, k1=None):
    k = rhs(t, y) if k1 is None else k1
    y1 = y + dt * k
    y2 = 0.75 * y + 0.25 * (y1 + dt * rhs(t + dt, y1))
    return y / 3.0 + 2.0 / 3.0 * (y2 + dt * rhs(t + 0.5 * dt, y2)), 3


def bs23_step(rhs, last_rhs, t, y, dt, k1):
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


def rkc_coefficients(s: int, eps: float = 2.0 / 13.0):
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


def rkc_step(rhs, t, y, h, k1, s):
    mu, nu, mu_t, gam_t, c, _ = rkc_coefficients(s)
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
