"""Bipolar coordinates and series helpers of the sphere–wall solutions (see the package).

Units: lengths in sphere radii ``a``; ``gap = h/a − 1``.
"""

from __future__ import annotations

import math

import numpy as np

#: Truncation constant: ``N = ceil(TRUNCATION / alpha) + 10`` terms (tail ~ exp(-2 * 30)).
TRUNCATION = 30.0

SQRT2 = math.sqrt(2.0)


def as_gap(gap) -> np.ndarray:
    g = np.asarray(gap, dtype=float)
    if not np.all(np.isfinite(g)) or np.any(g <= 0.0):
        raise ValueError("gap = (h - a)/a must be finite and > 0")
    return g


def as_output(x: np.ndarray):
    """Return a numpy float for 0-d input, the array otherwise."""
    return x[()] if x.ndim == 0 else x


def bipolar_alpha(gap):
    """Bipolar coordinate ``alpha = arccosh(1 + delta)`` of the sphere surface.

    Parameters
    ----------
    gap : float or array_like
        Dimensionless gap ``delta = (h - a)/a > 0``.

    Returns
    -------
    float or numpy.ndarray
        ``alpha``, evaluated as ``log1p(delta + sqrt(delta (2 + delta)))`` (no loss of
        precision for small gaps, where ``alpha ~ sqrt(2 delta)``).
    """
    g = as_gap(gap)
    return as_output(np.log1p(g + np.sqrt(g * (2.0 + g))))


def default_terms(gap):
    """Number of terms ``N = ceil(30/alpha) + 10`` used by the exact series.

    Parameters
    ----------
    gap : float or array_like
        Dimensionless gap ``delta = (h - a)/a > 0``.

    Returns
    -------
    int or numpy.ndarray of int
        Truncation order; the neglected tail is ``~exp(-60)`` relative.
    """
    al = np.asarray(bipolar_alpha(gap))
    return as_output(np.ceil(TRUNCATION / al).astype(int) + 10)


def coth_m1(x):
    """``coth(x) - 1 = 2 e^{-2x} / (1 - e^{-2x})`` without overflow, for ``x > 0``."""
    e = np.exp(-2.0 * x)
    return 2.0 * e / (-np.expm1(-2.0 * x))


def csch(x):
    """``1/sinh(x) = 2 e^{-x} / (1 - e^{-2x})`` without overflow, for ``x > 0``."""
    return 2.0 * np.exp(-x) / (-np.expm1(-2.0 * x))


#: Taylor coefficients of ``x coth(x) - 1 = sum_{k>=1} c_k x^{2k}``,
#: ``c_k = 2^{2k} B_{2k} / (2k)!`` (Bernoulli numbers ``B_2 .. B_20``).
_BERNOULLI_2K = [(1, 6), (-1, 30), (1, 42), (-1, 30), (5, 66), (-691, 2730), (7, 6),
                 (-3617, 510), (43867, 798), (-174611, 330)]
_XCOTH_COEF = [4**k * p / q / math.factorial(2 * k)
               for k, (p, q) in enumerate(_BERNOULLI_2K, start=1)]


def xcoth_m1(x):
    """``x coth(x) - 1`` for ``x > 0``, accurate also for small ``x`` (~ x^2/3)."""
    x = np.asarray(x, dtype=float)
    out = np.empty_like(x)
    small = x < 0.5
    x2 = x[small] ** 2
    acc = np.zeros_like(x2)
    for c in reversed(_XCOTH_COEF):  # Horner in x^2; truncation < 1e-16 relative
        acc = (acc + c) * x2
    out[small] = acc
    xl = x[~small]
    out[~small] = xl * (1.0 + coth_m1(xl)) - 1.0
    return out


def sinh_diff(m, y):
    """``2 sinh(m y / 2) - m sinh(y)`` for ``m >= 3``, ``y > 0``, without cancellation.

    Only called where ``m y <= 4``; uses
    ``m sum_{k>=1} y^{2k+1} ((m/2)^{2k} - 1) / (2k+1)!``.
    """
    total = np.zeros_like(y)
    term_y = y.copy()  # y^{2k+1}/(2k+1)!, built up
    q = (0.5 * m) ** 2
    qk = np.ones_like(y)
    for k in range(1, 30):
        term_y = term_y * y * y / ((2 * k) * (2 * k + 1))
        qk = qk * q
        total = total + term_y * (qk - 1.0)
    return m * total
