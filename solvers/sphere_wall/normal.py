"""A sphere moving normal to a plane wall: Brenner's (1961) series and its asymptotes."""

from __future__ import annotations

import math

import numpy as np

from .bipolar import (
    TRUNCATION,
    as_gap,
    as_output,
    bipolar_alpha,
    sinh_diff,
)

#: Cox & Brenner (1967) constant of the normal lubrication expansion (as quoted in the
#: task brief; a fit of the exact series gives 0.97128).
COX_BRENNER_CONSTANT = 0.971264



def _brenner_one(alpha: float, n_terms: int) -> float:
    n = np.arange(1, n_terms + 1, dtype=float)
    m = 2.0 * n + 1.0
    x = m * alpha
    bracket = np.empty_like(n)
    sa, s2a = math.sinh(alpha), math.sinh(2.0 * alpha)
    # Small m*alpha: the denominator 4 sinh^2(m a/2) - m^2 sinh^2 a ~ a^4 suffers
    # cancellation; factor it as (2 sinh(m a/2) - m sinh a)(2 sinh(m a/2) + m sinh a).
    small = x <= 4.0
    if np.any(small):
        ms, xs = m[small], x[small]
        num = 2.0 * np.sinh(xs) + ms * s2a
        den = sinh_diff(ms, np.full_like(xs, alpha)) * (2.0 * np.sinh(0.5 * xs) + ms * sa)
        bracket[small] = num / den - 1.0
    big = ~small
    if np.any(big):
        mb, xb = m[big], x[big]
        e = np.exp(-xb)
        # numerator and denominator both divided by e^{m alpha}
        num = -np.expm1(-2.0 * xb) + mb * s2a * e
        den = np.expm1(-xb) ** 2 - (mb * sa) ** 2 * e
        bracket[big] = num / den - 1.0
    coef = n * (n + 1.0) / ((2.0 * n - 1.0) * (2.0 * n + 3.0))
    return 4.0 / 3.0 * sa * float(np.sum(coef * bracket))


def normal_resistance(gap, n_terms=None):
    """Exact drag factor for a sphere translating perpendicular to the wall.

    Brenner (1961), Chem. Eng. Sci. 16, 242, eq. (2.19)::

        lambda = (4/3) sinh(alpha) sum_{n>=1} n(n+1)/((2n-1)(2n+3))
                 * [ (2 sinh((2n+1) alpha) + (2n+1) sinh(2 alpha))
                     / (4 sinh^2((n+1/2) alpha) - (2n+1)^2 sinh^2(alpha)) - 1 ],

    ``cosh(alpha) = h/a``.  The drag on the sphere moving towards or away from the wall
    with speed ``U`` is ``F = 6 pi mu a U lambda``.

    Parameters
    ----------
    gap : float or array_like
        Dimensionless gap ``delta = (h - a)/a > 0``.
    n_terms : int, optional
        Number of series terms; default :func:`default_terms` (``ceil(30/alpha) + 10``,
        truncation error < 1e-14 relative).

    Returns
    -------
    float or numpy.ndarray
        ``lambda_perp = F / (6 pi mu a U) >= 1``; e.g. 3.036064 at ``alpha = 1``.

    Notes
    -----
    Evaluated element-wise over ``gap`` (vectorised over the series index), in a form
    free of overflow for large ``n alpha`` and of cancellation for small
    ``(2n+1) alpha``.
    """
    g = as_gap(gap)
    al = np.asarray(bipolar_alpha(g))
    out = np.empty(g.shape)
    for idx in np.ndindex(g.shape):
        a = float(al[idx])
        nt = int(n_terms) if n_terms is not None else int(math.ceil(TRUNCATION / a)) + 10
        out[idx] = _brenner_one(a, nt)
    return as_output(out)


def normal_resistance_lubrication(gap):
    """Small-gap expansion of ``lambda_perp`` (Cox & Brenner 1967).

    ``lambda_perp ~ 1/delta + (1/5) ln(1/delta) + 0.971264``; the first term is the
    Reynolds lubrication (Taylor) result, the constant is from Cox & Brenner (1967),
    Chem. Eng. Sci. 22, 1753 (value as quoted in the task brief).  The error is
    ``O(delta ln delta)``.

    Parameters
    ----------
    gap : float or array_like
        Dimensionless gap ``delta = (h - a)/a > 0``.

    Returns
    -------
    float or numpy.ndarray
        Approximate ``F / (6 pi mu a U)``.
    """
    g = as_gap(gap)
    return as_output(1.0 / g - 0.2 * np.log(g) + COX_BRENNER_CONSTANT)


def normal_mobility_reflections(gap, order=5):
    """Far-field (method of reflections) series for ``1/lambda_perp``.

    ``1 - (9/8) x + (1/2) x^3 [- (135/256) x^4 - (1/8) x^5]``, ``x = a/h``.

    Parameters
    ----------
    gap : float or array_like
        Dimensionless gap ``delta = (h - a)/a > 0`` (``x = 1/(1 + delta)``).
    order : {3, 5}
        3: the classical terms (Lorentz 1907; Happel & Brenner 1965, sec. 7-4);
        5: also the ``x^4``, ``x^5`` terms (coefficients confirmed by fitting the exact
        series; see the package docstring for their provenance).

    Returns
    -------
    float or numpy.ndarray
        Approximate mobility ``U / (F / (6 pi mu a))`` normal to the wall.
    """
    x = 1.0 / (1.0 + as_gap(gap))
    s = 1.0 - 9.0 / 8.0 * x + 0.5 * x**3
    if order == 5:
        s = s - 135.0 / 256.0 * x**4 - 0.125 * x**5
    elif order != 3:
        raise ValueError("order must be 3 or 5")
    return as_output(s)
