"""Exact reference values for a rigid sphere near one plane no-slip wall in Stokes flow.

Reference ("published exact") values for validation tests of the capsule solver: the
resistance and mobility of a rigid sphere of radius ``a`` whose centre is at height
``h`` above a single infinite plane no-slip wall, in an unbounded quiescent Newtonian
fluid of viscosity ``mu`` (zero Reynolds number).

Conventions
-----------
* All functions take the dimensionless gap ``delta = (h - a)/a > 0`` (``h`` = height of
  the centre above the wall) and accept scalars or arrays of any shape; they return
  numpy floats or arrays of the same shape.  The bipolar coordinate of the sphere
  surface is ``alpha = arccosh(h/a) = arccosh(1 + delta)``; the series are in
  ``exp(-n alpha)``.
* The wall is ``z = 0``, the fluid and the sphere are in ``z > 0``.  "Parallel" motion
  is translation ``U`` along ``+x`` and rotation ``Omega`` about ``+y``.  A positive
  ``Omega`` is the *rolling* sense for motion along ``+x`` (the point of the sphere
  nearest the wall moves at ``U - a Omega`` in the lab frame).
* Resistances are made dimensionless with the unbounded-fluid (Stokes) values, so every
  coefficient tends to 1 (diagonal) or 0 (coupling) far from the wall:

  - normal translation:  ``F_z = -6 pi mu a U_z lambda_perp``;
  - parallel motion (:class:`ParallelResistance`; notation of Goldman, Cox & Brenner
    1967, force coefficients ``f`` on ``6 pi mu a^k``, torque coefficients ``t`` on
    ``8 pi mu a^k``)::

        F_x = -6 pi mu a   U f_t  + 6 pi mu a^2 Omega f_r
        T_y = +8 pi mu a^2 U t_t  - 8 pi mu a^3 Omega t_r

    with ``F_x``, ``T_y`` the hydrodynamic force and torque (about the centre) on the
    sphere.  All four coefficients are positive: a translating, non-rotating sphere
    feels a torque in the rolling sense (the thin-gap side is dragged hardest), and a
    sphere rotating in the rolling sense is pushed along ``+x``.  The Lorentz reciprocal
    theorem (symmetry of the resistance matrix) requires ``6 f_r = 8 t_t``, i.e.
    ``f_r = (4/3) t_t``; the two are computed from *different* bipolar solutions here,
    so this is a genuine check (satisfied to round-off).
* Mobility of a force-driven, torque-free ("freely rotating") sphere under an external
  force ``F`` along ``+x``: ``T_y = 0`` gives ``a Omega = (t_t / t_r) U`` and::

        U / (F / (6 pi mu a))         = t_r / (f_t t_r - f_r t_t)
        a Omega / (F / (6 pi mu a))   = t_t / (f_t t_r - f_r t_t)

  (the rotation is returned as the rim speed ``a Omega`` in units of the Stokes
  velocity ``F/(6 pi mu a)``; positive = rolling sense).  As ``delta -> 0``,
  ``a Omega / U -> 1/4`` (ratio of the logarithmic terms of ``t_t`` and ``t_r``) while
  ``U -> 0`` like ``-2 / ln(delta)``.

Exact solutions implemented
---------------------------
* :func:`normal_resistance`: Brenner (1961), Chem. Eng. Sci. 16, 242, eq. (2.19)
  (bipolar-coordinate stream function), summed in an overflow-free form.
* :func:`parallel_resistance`: the bipolar-coordinate solutions of O'Neill (1964),
  Mathematika 11, 67 (translation parallel to the wall) and Dean & O'Neill (1963),
  Mathematika 10, 13 (rotation about an axis parallel to the wall), each reduced to one
  tri-diagonal linear system for the coefficients ``A_n`` plus series for the force and
  torque; these are the solutions combined by Goldman, Cox & Brenner (1967), Chem. Eng.
  Sci. 22, 637.  The recurrences were read from the public MATLAB code
  haloless/StupidCFD (``StokesianDynBox/WallBody/WallParallelTrans.m`` and
  ``WallParallelRot.m``) and re-implemented here; the signs and normalisations were
  fixed independently by the checks listed below, not taken on trust.
* :func:`parallel_mobility_torque_free`: the torque-free combination above.

Truncation
----------
Both exact solutions are truncated at ``N = ceil(30/alpha) + 10`` terms (see
:func:`default_terms`).  The terms (and the ``A_n``) decay like ``exp(-2 n alpha)``
times powers of ``n``, so the neglected tail is ``~exp(-60)``; comparing with
``N(100/alpha)`` gives a truncation error below ``1e-14`` (relative) for all
``1e-5 <= delta <= 100``.  The remaining error is round-off.  Checked against a
40-digit (mpmath) evaluation of the same formulas: ``lambda_perp`` to ``< 5e-15``
relative for ``1e-6 <= delta <= 100``; ``f_t`` and ``t_r`` to ``< 1e-14`` and the
couplings ``f_r``, ``t_t`` to ``< 6e-14`` relative for ``1e-4 <= delta <= 1``.  Far
from the wall the couplings (``~ (a/h)^4``) are accurate to ``~1e-15`` *absolute*
(relative ``1e-10`` at ``delta = 10``, ``4e-6`` at ``delta = 100``).  At
``delta = 1e-6`` the parallel coefficients agree with the Chaoui & Feuillebois
small-gap expansion (below) to ``1e-11``.  Cost: ``O(N)`` per gap (``N = 223`` at
``delta = 0.01``, ``21224`` at ``delta = 1e-6``, about 50 ms).

Published values available for validation, and what is *not* available
----------------------------------------------------------------------
No published *table* of the exact coefficients (Brenner 1961 Table 1; O'Neill 1964 /
Goldman, Cox & Brenner 1967 tables of ``f_t, f_r, t_t, t_r``; Chaoui & Feuillebois 2003
tables) could be consulted for this module: the papers themselves were not accessible.
What the tests rely on instead:

1. the anchor ``lambda_perp = 3.036`` at ``alpha = 1`` (``h/a = cosh 1 = 1.5431``),
   attributed to Brenner (1961) in the task brief (the series gives 3.036064);
2. the fits of Chaoui & Feuillebois (2003), Q. J. Mech. Appl. Math. 56, 381, to their
   own high-accuracy bipolar computations: small-gap expansions
   ``sum_k (a_k eps^k ln eps + b_k eps^k)``, k = 0..5 (their Tables 11 and 13) and
   Pade approximants in ``a/h`` (Tables 9, 10, 12), as transcribed in the MATLAB
   Optical Tweezers Toolbox, ilent2/ott, files ``+ott/+drag/ChaouiSphere.m`` and
   ``+ott/+drag/PadeSphere.m`` (not checked against the paper itself).  The exact
   values here agree with them to ``~1e-8`` in their ranges of validity, which is an
   independent confirmation of both the implementation and the signs;
3. the lubrication and method-of-reflections asymptotes below, and the reciprocal
   relation ``f_r = (4/3) t_t``.

Asymptotic forms (for cross-checks)
-----------------------------------
* :func:`normal_resistance_lubrication`: ``1/delta + (1/5) ln(1/delta) + 0.971264``
  (Cox & Brenner 1967, Chem. Eng. Sci. 22, 1753; constant as quoted in the task brief,
  the paper was not consulted).  A least-squares fit of the exact series for
  ``1e-5 <= delta <= 1e-3`` to ``c + d delta ln delta + e delta`` gives ``c = 0.97128``,
  consistent to ``2e-5``.
* :func:`normal_mobility_reflections`: ``1/lambda_perp ~ 1 - (9/8) x + (1/2) x^3
  - (135/256) x^4 - (1/8) x^5``, ``x = a/h``.  The ``x`` and ``x^3`` terms are the
  classical method-of-reflections result (Lorentz 1907; Faxen; see Happel & Brenner,
  *Low Reynolds Number Hydrodynamics*, 1965, sec. 7-4).  The ``x^4`` and ``x^5``
  coefficients were obtained here by fitting the exact Brenner series for
  ``8 <= h/a <= 60`` (fit: -0.527343 and -0.12505) and identified with the rationals
  -135/256 and -1/8; they are believed to be the higher reflection terms (e.g.
  Cichocki & Jones 1998, Physica A 258, 273) but that was not verified against a
  paper.  Note that the often-quoted fit form ``... - (57/100) x^4 + (1/5) x^5 + ...``
  is *not* the asymptotic series (it leaves an ``O(x^4)`` error).
* :func:`parallel_mobility_reflections`: Faxen's series ``1 - (9/16) x + (1/8) x^3
  - (45/256) x^4 - (1/16) x^5`` (Faxen 1923; Happel & Brenner 1965, sec. 7-4; as
  implemented in stochasticHydroTools/RigidMultiblobsWall
  ``mobilities/selfMobilityFauxcheux.py``).  It is the torque-free mobility (the
  rotation coupling changes it only at ``O(x^8)``); the exact result minus the series
  is ``~0.2 x^6``.
* :func:`parallel_resistance_lubrication`: the leading ``ln delta`` + constant terms of
  the four coefficients,

  ``f_t = -(8/15) ln delta + c_ft``, ``t_t = -(1/10) ln delta + c_tt``,
  ``t_r = -(2/5) ln delta + c_tr``, ``f_r = (4/3) t_t``,

  with either the constants of Chaoui & Feuillebois 2003 (Tables 11, 13, via the ott
  transcription above; ``c_ft = 0.954294`` agrees with O'Neill & Stewartson 1967,
  J. Fluid Mech. 27, 705) or the original ones of Goldman, Cox & Brenner 1967, eqs.
  (2.65) and (3.13), as transcribed in RigidMultiblobsWall
  ``mobilities/selfMobilityGoldman.py`` (``c_ft = 0.9588``, ``c_tt = -0.1895``,
  ``c_tr = 0.3817``).  :func:`parallel_mobility_lubrication` combines them into the
  torque-free mobility.
* :func:`parallel_mobility_gcb_small_gap`: the widely quoted small-gap formula
  ``-2 (ln delta - 0.9543) / ((ln delta)^2 - 4.325 ln delta + 1.591)`` attributed to
  Goldman, Cox & Brenner (1967) (e.g. Huang & Breuer 2007, Phys. Rev. E 76, 046307; in
  RigidMultiblobsWall ``mobilities/selfMobilityHuang.py``).  **Caution:** its linear
  coefficient is inconsistent with GCB's own lubrication constants, which give
  ``(ln delta)^2 - 3.188 ln delta + 1.5905`` (the same correction appears commented out
  in ``selfMobilityHuang.py``).  With 4.325 the formula is 12 % low at
  ``delta = 0.01`` and converges to the exact result only like ``1/|ln delta|``
  (6 % low at ``delta = 1e-6``); use :func:`parallel_mobility_lubrication` or the exact
  function instead.
"""

from .bipolar import TRUNCATION, bipolar_alpha, default_terms
from .normal import (
    COX_BRENNER_CONSTANT,
    normal_mobility_reflections,
    normal_resistance,
    normal_resistance_lubrication,
)
from .parallel import (
    LUBRICATION_CONSTANTS,
    ParallelResistance,
    parallel_mobility_gcb_small_gap,
    parallel_mobility_lubrication,
    parallel_mobility_reflections,
    parallel_mobility_torque_free,
    parallel_resistance,
    parallel_resistance_lubrication,
)

__all__ = [
    "COX_BRENNER_CONSTANT",
    "LUBRICATION_CONSTANTS",
    "TRUNCATION",
    "ParallelResistance",
    "bipolar_alpha",
    "default_terms",
    "normal_resistance",
    "normal_resistance_lubrication",
    "normal_mobility_reflections",
    "parallel_resistance",
    "parallel_mobility_torque_free",
    "parallel_resistance_lubrication",
    "parallel_mobility_lubrication",
    "parallel_mobility_gcb_small_gap",
    "parallel_mobility_reflections",
]
