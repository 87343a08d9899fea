"""Analytic fully developed (Poiseuille) velocity profiles.

Two cross-sections are covered:

* the rectangular duct of width ``W`` (along y) and height ``H`` (along z), the
  inlet of the confined sorting device (Spiga & Morini, Int. Comm. Heat Mass
  Transfer 21 (1994) 469; the double Fourier series given there sums, over one
  index, to the single hyperbolic-cosine series used here, which converges far
  faster: exponentially inside the duct and like ``N**-3`` term-wise on the wall);
* the plane channel of width ``W`` (parabolic in y, uniform in z), the inlet of the
  z-periodic ("unconfined") device.

Conventions
-----------
Lengths in units of the capsule radius ``a``, velocities in units of the mean
velocity ``U``.  The profile is the axial (x) velocity component as a function of
the cross-stream coordinates ``(y, z)`` measured from the centre of the
cross-section; it vanishes on the walls ``|y| = W/2`` and ``|z| = H/2`` and is
zero (not extrapolated) outside the cross-section.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "rectangular_duct_profile",
    "rectangular_duct_mean_over_max",
    "plane_poiseuille_profile",
    "rectangular_duct_flux_factor",
]

#: Number of odd terms of the hyperbolic-cosine series.  The truncation error of
#: the profile is largest on the short walls, where the tail behaves like
#: ``sum_{n>N} n**-3 ~ N**-2 / 2``: 4000 odd terms (n up to 8000) leave < 1e-8
#: relative to the centre-line velocity; one step inside the duct the terms
#: decay exponentially and far fewer would do.
N_TERMS = 4000

#: Points evaluated per block, so that the (points x terms) work array stays small.
_BLOCK = 2048


def _half_sides(width: float, height: float) -> tuple[float, float, bool]:
    """Return (a, b, swapped): a the smaller half side, b the larger one.

    The series is written in the short direction ``s in (-a, a)`` (cosines) and the
    long direction ``t in (-b, b)`` (hyperbolic cosines); ``swapped`` says whether
    the short direction is z.
    """
    a, b = 0.5 * width, 0.5 * height
    if a <= b:
        return a, b, False
    return b, a, True


def _series_pressure_gradient_units(s: np.ndarray, t: np.ndarray, a: float, b: float) -> np.ndarray:
    """Velocity for ``-dp/dx / mu = 1`` at short/long coordinates ``(s, t)``.

    ``u = (a**2 - s**2)/2 - (16 a**2 / pi**3) sum_{n odd} (-1)**((n-1)/2) / n**3
    cosh(n pi t / 2a) / cosh(n pi b / 2a) cos(n pi s / 2a)``: the parabola of the
    infinite plane channel minus the correction that enforces no-slip on the short
    walls.  The cosh ratio is formed with exponentials of non-positive arguments
    (no overflow for long thin ducts).
    """
    n = 2.0 * np.arange(N_TERMS) + 1.0
    sign = np.where(np.arange(N_TERMS) % 2 == 0, 1.0, -1.0)
    k = n * np.pi / (2.0 * a)
    coef = sign / n**3
    out = np.empty(s.shape, dtype=float)
    # Points far from the short walls need few terms (the cosh ratio decays like
    # exp(-k (b - |t|))): process them in blocks sorted by distance to the wall and
    # keep, per block, only the terms whose ratio exceeds 1e-18.
    order = np.argsort(-np.abs(t))
    for lo in range(0, s.size, _BLOCK):
        idx = order[lo:lo + _BLOCK]
        ss = s[idx, None]
        tt = np.abs(t[idx, None])
        gap = b - tt.min()
        m = N_TERMS if gap <= 0 else int(min(N_TERMS, np.ceil(42.0 / (gap * k[0])) + 1))
        km, cm = k[:m], coef[:m]
        # cosh(k t)/cosh(k b) = exp(k (t-b)) (1 + exp(-2 k t)) / (1 + exp(-2 k b))
        ratio = (np.exp(km * (tt - b)) * (1.0 + np.exp(-2.0 * km * tt))
                 / (1.0 + np.exp(-2.0 * km * b)))
        corr = (cm * ratio * np.cos(km * ss)).sum(axis=1)
        out[idx] = 0.5 * (a * a - ss[:, 0] ** 2) - 16.0 * a * a / np.pi**3 * corr
    return out


def rectangular_duct_flux_factor(width: float, height: float) -> float:
    """Mean velocity of the duct for ``-dp/dx / mu = 1`` (units of length²).

    ``u_mean = (a**2/3) [1 - (192 a / (pi**5 b)) sum_{n odd} tanh(n pi b / 2a) / n**5]``
    with ``a <= b`` the half sides (White, Viscous Fluid Flow, eq. 3-48).
    """
    a, b, _ = _half_sides(width, height)
    n = 2.0 * np.arange(N_TERMS) + 1.0
    s = np.sum(np.tanh(n * np.pi * b / (2.0 * a)) / n**5)
    return float(a * a / 3.0 * (1.0 - 192.0 * a / (np.pi**5 * b) * s))


def rectangular_duct_profile(y, z, width: float = 8.0, height: float = 4.0,
                             mean_velocity: float = 1.0) -> np.ndarray:
    """Fully developed axial velocity in a rectangular duct.

    Parameters
    ----------
    y, z : array_like
        Cross-stream coordinates from the duct centre (units of ``a``); broadcast
        against each other.
    width, height : float
        Duct sides along y and z (units of ``a``).
    mean_velocity : float
        Mean (bulk) velocity over the cross-section; the profile scales linearly.

    Returns
    -------
    ndarray
        Axial velocity, same shape as the broadcast ``y, z``; zero on and outside
        the walls.
    """
    y, z = np.broadcast_arrays(np.asarray(y, dtype=float), np.asarray(z, dtype=float))
    a, b, swapped = _half_sides(width, height)
    s, t = (z, y) if swapped else (y, z)
    shape = s.shape
    s = s.ravel()
    t = t.ravel()
    inside = (np.abs(s) < a) & (np.abs(t) < b)
    u = np.zeros(s.shape)
    if np.any(inside):
        u[inside] = _series_pressure_gradient_units(s[inside], t[inside], a, b)
    u *= mean_velocity / rectangular_duct_flux_factor(width, height)
    return u.reshape(shape)


def rectangular_duct_mean_over_max(width: float = 8.0, height: float = 4.0) -> float:
    """Ratio ``u_mean / u_max`` of the rectangular duct (0.502059 for 8 x 4)."""
    umax = rectangular_duct_profile(0.0, 0.0, width, height, mean_velocity=1.0)
    return float(1.0 / umax)


def plane_poiseuille_profile(y, width: float = 8.0, mean_velocity: float = 1.0) -> np.ndarray:
    """Plane Poiseuille velocity ``1.5 U (1 - (2y/W)**2)`` across a channel of width ``W``.

    Parameters
    ----------
    y : array_like
        Cross-stream coordinate from the channel centre plane (units of ``a``).
    width : float
        Channel width (units of ``a``).
    mean_velocity : float
        Mean velocity ``U`` across the width (the maximum is ``1.5 U``).

    Returns
    -------
    ndarray
        Axial velocity; zero on and outside the walls.  Uniform in the other
        cross-stream direction (z), so the caller passes only y.
    """
    eta = 2.0 * np.asarray(y, dtype=float) / width
    return np.where(np.abs(eta) < 1.0, 1.5 * mean_velocity * (1.0 - eta**2), 0.0)
