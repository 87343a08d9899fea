"""A sphere moving parallel to a plane wall: O'Neill (1964), Dean & O'Neill (1963),
Goldman, Cox & Brenner (1967), and their asymptotes."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.linalg import solve_banded

from .bipolar import (
    SQRT2,
    TRUNCATION,
    as_gap,
    as_output,
    bipolar_alpha,
    coth_m1,
    csch,
    xcoth_m1,
)

#: Constants ``(c_ft, c_tt, c_tr)`` of the parallel lubrication expansions (see the
#: package docstring for sources).
LUBRICATION_CONSTANTS = {
    "chaoui-feuillebois": (0.954293724783876, -0.192952745666190, 0.370892565890165),
    "gcb": (0.9588, -0.1895, 0.3817),
}


class ParallelResistance(NamedTuple):
    """Dimensionless resistance coefficients for motion parallel to the wall.

    ``F_x = -6 pi mu a U f_t + 6 pi mu a^2 Omega f_r`` and
    ``T_y = 8 pi mu a^2 U t_t - 8 pi mu a^3 Omega t_r`` (see the package docstring).

    Attributes
    ----------
    f_t : numpy.ndarray
        Force from translation, on ``6 pi mu a U`` (O'Neill 1964); -> 1 far away.
    f_r : numpy.ndarray
        Force from rotation, on ``6 pi mu a^2 Omega`` (Dean & O'Neill 1963); -> 0.
    t_t : numpy.ndarray
        Torque from translation, on ``8 pi mu a^2 U`` (O'Neill 1964); -> 0.
    t_r : numpy.ndarray
        Torque from rotation, on ``8 pi mu a^3 Omega`` (Dean & O'Neill 1963); -> 1.
    """

    f_t: np.ndarray
    f_r: np.ndarray
    t_t: np.ndarray
    t_r: np.ndarray



def _parallel_one(alpha: float, n_terms: int) -> tuple[float, float, float, float]:
    """Resistance coefficients (f_t, f_r, t_t, t_r) at one ``alpha`` with N terms."""
    N = n_terms
    sh = math.sinh(alpha)
    ct = 1.0 / math.tanh(alpha)
    n = np.arange(0, N + 2, dtype=float)  # n = 0 .. N+1
    h_ = n + 0.5
    # k_n = (n+1/2) coth((n+1/2) alpha) - coth(alpha), cancellation-free.
    k = (xcoth_m1(h_ * alpha) - xcoth_m1(np.array([alpha]))[0]) / alpha

    # Tri-diagonal system for A_1..A_N (common to both problems).
    i = n[1 : N + 1]
    ca = (2 * i - 1) * k[0:N] - (2 * i - 3) * k[1 : N + 1]
    cb = (2 * i + 5) * k[1 : N + 1] - (2 * i + 3) * k[2 : N + 2]
    sub = ca * (i - 1) / (2 * i - 1)  # coefficient of A_{i-1}
    diag = -ca * i / (2 * i + 1) - cb * (i + 1) / (2 * i + 1)
    sup = cb * (i + 2) / (2 * i + 3)  # coefficient of A_{i+1}
    ab = np.zeros((3, N))
    ab[0, 1:] = sup[:-1]
    ab[1] = diag
    ab[2, :-1] = sub[1:]

    # Right-hand sides. Translation (O'Neill 1964): sqrt2 (2 coth(i+1/2) - coth(i-1/2)
    # - coth(i+3/2)) [arguments times alpha]; the "1"s of coth = 1 + (coth - 1) cancel.
    rhs_t = SQRT2 * (
        2 * coth_m1((i + 0.5) * alpha) - coth_m1((i - 0.5) * alpha)
        - coth_m1((i + 1.5) * alpha)
    )
    # Rotation (Dean & O'Neill 1963).
    rhs_r = (
        (2 * i + 1) ** 2 * (math.exp(alpha) / (2 * i - 1) + math.exp(-alpha) / (2 * i + 3))
        * csch((i + 0.5) * alpha)
        - (2 * i - 1) * csch((i - 0.5) * alpha)
        - (2 * i + 3) * csch((i + 1.5) * alpha)
    )
    rhs_r = -SQRT2 * np.exp(-(i + 0.5) * alpha) / ((2 * i + 1) * sh) * rhs_r

    sol = solve_banded((1, 1), ab, np.column_stack([rhs_t, rhs_r]))

    nn = n[: N + 1]  # n = 0 .. N for the force/torque series
    kn = k[: N + 1]
    csh = csch((nn + 0.5) * alpha)
    ea = np.exp(-(2 * nn + 1) * alpha)
    w_a = nn * (nn + 1)
    # L_n of Dean & O'Neill (rotation problem only)
    L = -(np.exp(-(nn - 0.5) * alpha) / (2 * nn - 1)
          - np.exp(-(nn + 1.5) * alpha) / (2 * nn + 3)) / SQRT2

    res = []
    for col, rot in ((0, False), (1, True)):
        A = np.zeros(N + 3)  # A[j] = A_{j-1}: A_{-1} = A_0 = 0, A_1..A_N, A_{N+1} = 0
        A[2 : N + 2] = sol[:, col]
        Am1, A0, Ap1 = A[0 : N + 1], A[1 : N + 2], A[2 : N + 3]  # A_{n-1}, A_n, A_{n+1}
        e_core = kn * ((nn - 1) * nn / (2 * nn - 1) * Am1
                       - (nn + 1) * (nn + 2) / (2 * nn + 3) * Ap1)
        c_core = -2 * kn * ((nn - 1) / (2 * nn - 1) * Am1 - A0 + (nn + 2) / (2 * nn + 3) * Ap1)
        B = (nn - 1) * Am1 - (2 * nn + 1) * A0 + (nn + 2) * Ap1
        D = 0.5 * ((nn + 1) * (nn + 2) * Ap1 - (nn - 1) * nn * Am1)
        if rot:
            E = (SQRT2 * (2 * nn + 1) * np.exp(-(nn + 0.5) * alpha) - L / sh) * csh + e_core
            C = c_core + 4 * L / sh * csh
        else:
            E = 2 * SQRT2 * np.exp(-(nn + 0.5) * alpha) * csh + e_core
            C = c_core
        # (C_0, B_0 only ever appear multiplied by n(n+1) = 0.)
        S = float(np.sum(E + w_a * C))
        G = float(np.sum((2 + ea) * (w_a * (2 * A0 + C * ct) - (2 * nn + 1 - ct) * E)
                         + (2 - ea) * (w_a * B * ct - (2 * nn + 1 - ct) * D)))
        if rot:
            f_r = -SQRT2 / 6.0 * sh**2 * S
            t_r = (1.0 - G * sh**3 / (4.0 * SQRT2)) / 3.0
            res.append((f_r, t_r))
        else:
            f_t = SQRT2 / 6.0 * sh * S
            t_t = G * sh**2 / (12.0 * SQRT2)
            res.append((f_t, t_t))
    (f_t, t_t), (f_r, t_r) = res
    return f_t, f_r, t_t, t_r


def parallel_resistance(gap, n_terms=None):
    """Exact resistance coefficients for translation/rotation parallel to the wall.

    O'Neill (1964) for translation parallel to the wall (``f_t``, ``t_t``) and Dean &
    O'Neill (1963) for rotation about an axis parallel to the wall (``f_r``, ``t_r``),
    in the notation of Goldman, Cox & Brenner (1967).  Each problem reduces to a
    tri-diagonal system for coefficients ``A_n`` (n = 1..N), solved directly, followed
    by series for the force and torque.

    Parameters
    ----------
    gap : float or array_like
        Dimensionless gap ``delta = (h - a)/a > 0``.
    n_terms : int, optional
        Truncation order ``N``; default :func:`default_terms`.

    Returns
    -------
    ParallelResistance
        ``(f_t, f_r, t_t, t_r)``, each a float or an array of ``gap``'s shape, with
        ``F_x = -6 pi mu a U f_t + 6 pi mu a^2 Omega f_r`` and
        ``T_y = 8 pi mu a^2 U t_t - 8 pi mu a^3 Omega t_r`` (all four positive;
        ``f_r = (4/3) t_t`` by reciprocity).  E.g. at ``delta = 0.01``:
        ``f_t = 3.422533``, ``t_t = 0.276517``, ``t_r = 2.240798``.
    """
    g = as_gap(gap)
    al = np.asarray(bipolar_alpha(g))
    out = np.empty((4,) + g.shape)
    for idx in np.ndindex(g.shape):
        a = float(al[idx])
        nt = int(n_terms) if n_terms is not None else int(math.ceil(TRUNCATION / a)) + 10
        out[(slice(None),) + idx] = _parallel_one(a, nt)
    return ParallelResistance(*(as_output(o) for o in out))


def _torque_free(r: ParallelResistance):
    det = r.f_t * r.t_r - r.f_r * r.t_t
    return r.t_r / det, r.t_t / det


def parallel_mobility_torque_free(gap, n_terms=None):
    """Exact velocity and rotation of a force-driven, torque-free sphere (parallel).

    A force ``F`` parallel to the wall acts on a sphere that is free to rotate
    (zero torque).  From :func:`parallel_resistance` (Goldman, Cox & Brenner 1967)::

        U* = U / (F/(6 pi mu a))       = t_r / (f_t t_r - f_r t_t)
        W* = a Omega / (F/(6 pi mu a)) = t_t / (f_t t_r - f_r t_t)

    Parameters
    ----------
    gap : float or array_like
        Dimensionless gap ``delta = (h - a)/a > 0``.
    n_terms : int, optional
        Truncation order; default :func:`default_terms`.

    Returns
    -------
    u : float or numpy.ndarray
        ``U*`` (1 far from the wall, ``~ -2/ln(delta)`` as ``delta -> 0``).
    omega : float or numpy.ndarray
        ``W*``: the rim speed ``a Omega`` in units of ``F/(6 pi mu a)``, positive in the
        rolling sense; ``omega/u = a Omega / U`` tends to 1/4 as ``delta -> 0`` and to
        ``(3/32)(a/h)^4`` far away.
    """
    u, w = _torque_free(parallel_resistance(gap, n_terms))
    return as_output(np.asarray(u)), as_output(np.asarray(w))


# ------------------------------------------------------------- parallel asymptotics


def parallel_resistance_lubrication(gap, constants="chaoui-feuillebois"):
    """Leading small-gap forms (``ln delta`` + constant) of the parallel coefficients.

    ``f_t = -(8/15) ln delta + c_ft``, ``t_t = -(1/10) ln delta + c_tt``,
    ``t_r = -(2/5) ln delta + c_tr``, ``f_r = (4/3) t_t``; errors ``O(delta ln delta)``.

    Parameters
    ----------
    gap : float or array_like
        Dimensionless gap ``delta = (h - a)/a > 0``.
    constants : {"chaoui-feuillebois", "gcb"}
        ``"chaoui-feuillebois"``: ``(0.954294, -0.192953, 0.370893)``, Chaoui &
        Feuillebois (2003) Tables 11 and 13 (via the ilent2/ott transcription;
        ``c_ft`` as O'Neill & Stewartson 1967).  ``"gcb"``: ``(0.9588, -0.1895,
        0.3817)``, Goldman, Cox & Brenner (1967) eqs. (2.65), (3.13) (via
        RigidMultiblobsWall ``selfMobilityGoldman.py``).

    Returns
    -------
    ParallelResistance
        Same normalisation as :func:`parallel_resistance`.
    """
    c_ft, c_tt, c_tr = LUBRICATION_CONSTANTS[constants]
    lg = np.log(as_gap(gap))
    f_t = -8.0 / 15.0 * lg + c_ft
    t_t = -0.1 * lg + c_tt
    t_r = -0.4 * lg + c_tr
    return ParallelResistance(as_output(f_t), as_output(4.0 / 3.0 * t_t), as_output(t_t),
                              as_output(t_r))


def parallel_mobility_lubrication(gap, constants="chaoui-feuillebois"):
    """Torque-free parallel mobility from the small-gap resistance forms.

    Combines :func:`parallel_resistance_lubrication` exactly as
    :func:`parallel_mobility_torque_free` combines the exact coefficients.  With
    ``constants="gcb"`` this is ``-2 (L - 0.95425) / (L^2 - 3.1881 L + 1.5905)``,
    ``L = ln delta``.

    Parameters
    ----------
    gap : float or array_like
        Dimensionless gap ``delta = (h - a)/a > 0`` (meaningful for ``delta << 1``).
    constants : {"chaoui-feuillebois", "gcb"}
        See :func:`parallel_resistance_lubrication`.

    Returns
    -------
    u, omega : float or numpy.ndarray
        ``U / (F/(6 pi mu a))`` and ``a Omega / (F/(6 pi mu a))``.
    """
    u, w = _torque_free(parallel_resistance_lubrication(gap, constants))
    return as_output(np.asarray(u)), as_output(np.asarray(w))


def parallel_mobility_gcb_small_gap(gap):
    """Widely quoted small-gap torque-free mobility attributed to GCB (1967).

    ``U / (F/(6 pi mu a)) = -2 (ln delta - 0.9543) / ((ln delta)^2 - 4.325 ln delta
    + 1.591)`` (as quoted in the task brief, and in Huang & Breuer 2007, Phys. Rev. E
    76, 046307).  **Inaccurate**: the coefficient 4.325 does not follow from GCB's
    own lubrication constants (which give 3.188, see
    :func:`parallel_mobility_lubrication`); the result is 12 % below the exact value at
    ``delta = 0.01``.  Kept only for comparison with the literature.

    Parameters
    ----------
    gap : float or array_like
        Dimensionless gap ``delta = (h - a)/a``, ``0 < delta << 1``.

    Returns
    -------
    float or numpy.ndarray
        Approximate ``U / (F/(6 pi mu a))``.
    """
    lg = np.log(as_gap(gap))
    return as_output(-2.0 * (lg - 0.9543) / (lg**2 - 4.325 * lg + 1.591))


def parallel_mobility_reflections(gap):
    """Faxen's far-field series for the parallel (torque-free) mobility.

    ``U / (F/(6 pi mu a)) ~ 1 - (9/16) x + (1/8) x^3 - (45/256) x^4 - (1/16) x^5``,
    ``x = a/h`` (Faxen 1923; Happel & Brenner 1965, sec. 7-4).  The error is
    ``~0.2 x^6``.

    Parameters
    ----------
    gap : float or array_like
        Dimensionless gap ``delta = (h - a)/a > 0`` (``x = 1/(1 + delta)``).

    Returns
    -------
    float or numpy.ndarray
        Approximate ``U / (F/(6 pi mu a))``.
    """
    x = 1.0 / (1.0 + as_gap(gap))
    return as_output(1.0 - 9.0 / 16.0 * x + x**3 / 8.0 - 45.0 / 256.0 * x**4 - x**5 / 16.0)
