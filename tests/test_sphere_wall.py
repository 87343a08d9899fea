"""Sphere near a plane no-slip wall: exact series vs published fits, asymptotes, reciprocity.

Reference data and where each number comes from
-----------------------------------------------
* ``lambda_perp = 3.036`` at ``alpha = 1`` (h/a = cosh 1 = 1.5431): Brenner (1961),
  Chem. Eng. Sci. 16, 242, as quoted in the task brief (the paper's table itself was not
  accessible).
* ``_CF_SMALL_GAP``: Chaoui & Feuillebois (2003), Q. J. Mech. Appl. Math. 56, 381,
  Tables 11 (``f_t``, ``t_t``) and 13 (``t_r``): coefficients of
  ``sum_{k=0}^{5} (a_k eps^k ln eps + b_k eps^k)``, eps = delta; and ``_PADE_*``: the same
  paper's Tables 9 (``f_t``), 10 (``t_t``) and 12 (``t_r``), Pade approximants in
  ``a/h``.  Both are fits to the authors' own high-accuracy bipolar solutions, transcribed
  here from the MATLAB Optical Tweezers Toolbox (github.com/ilent2/ott,
  ``+ott/+drag/ChaouiSphere.m`` and ``+ott/+drag/PadeSphere.m``), which cites those
  tables; they were not checked against the paper itself.  Normalisations as in
  ``sphere_wall`` (``t_t`` on 8 pi mu a^2 U, ``t_r`` on 8 pi mu a^3 Omega).
* Far-field coefficients ``5/16`` (``t_r - 1 ~ (5/16)(a/h)^3``) and ``3/32``
  (``t_t ~ (3/32)(a/h)^4``): method of reflections, e.g. Swan & Brady (2007), Phys.
  Fluids 19, 113306 (as implemented in stochasticHydroTools/RigidMultiblobsWall,
  ``mobilities/selfMobilitySwanBrady.py``: rotational mobility ``3/4 - (15/64)(a/h)^3``,
  coupling ``(3/32)(a/h)^4``); ``3/32`` is also the leading numerator coefficient of the
  Chaoui & Feuillebois Table 10 Pade approximant.
* Lubrication and reflection series: see the ``sphere_wall`` module docstring.

No published *table* of exact values was accessible (see the module docstring).  The
bounds below were set from the observed behaviour with a margin of 2-5x, so that they
fail if a coefficient, sign or normalisation is wrong.
"""

import math

import numpy as np
import pytest

from capsort.solvers import sphere_wall as sw

# Chaoui & Feuillebois (2003) Tables 11 and 13: (a_k, b_k), k = 0..5 (see module docstring).
_CF_SMALL_GAP = {
    "f_t": ([-8 / 15, -64 / 375, 0.011595712294862, -0.002559314461340, 0.002165777707452,
             0.000351260314552],
            [0.954293724783876, 0.429450132564500, -0.001897844702304, 0.002058408405495,
             0.000096108639584, -0.001248147281379]),
    "t_t": ([-1 / 10, -43 / 250, -0.036913066460225, 0.001486892317125, 0.000012689734456,
             0.000103798994187],
            [-0.192952745666190, 0.100579155700110, 0.094493729126963, 0.003821112414990,
             -0.000819028830091, -0.000097511506358]),
    "t_r": ([-2 / 5, -0.528001276176667, -0.212879560114862, -0.035965644690736,
             -0.006385459746252, 0.000167620439255],
            [0.370892565890165, 0.340079923061464, 0.225531274283815, 0.097897336215370,
             0.005878696055717, 0.001503759398496]),
}

# Chaoui & Feuillebois (2003) Tables 9, 10, 12: Pade numerator / denominator coefficients of
# powers 0, 1, 2, ... of a/h (see module docstring).
_PADE_F_T_NUM = np.array([
    1, 0.4908044826583015, -5.90898321344109, -3.513161629023979, 15.80843875779869,
    11.30264542595919, -25.4204600037753, -22.14718869548213, 27.75606833028832,
    29.9526704556636, -22.53144078030936, -29.85317514662991, 15.12200234577272,
    22.73667188770159, -9.321801836564585, -13.53137521420742, 5.305123513257424,
    6.470443605771711, -2.466589274362668, -2.64376415755527, 0.7771314187961326,
    1.010598905854913, -0.0982971888072048, -0.3696484621597229, -0.0388403557770505,
    0.1178052153278498, 0.0239731345108428, -0.0296092414452849, -0.0051932812835911,
    0.0051959782885691, 0.0004467306955688, -0.0005090795488796, -0.000228363463538,
    0.0001112835192454, 0.0001947778117732, -7.77784823648e-05, -6.08432770399e-05,
    2.04062418828e-05, 8.3269893273e-06,
])
_PADE_F_T_DEN = np.array([
    1, -0.0716955173416986, -6.185060734936385, -0.0643585714633657, 17.67016148445696,
    1.523001497550009, -31.01426172480879, -4.954320201860697, 37.77628319126566,
    8.652309295011968, -34.48759792283638, -9.729997904669744, 25.1038379563045,
    7.429678650239077, -15.27404332681901, -3.851463184869673, 7.906556846196544,
    1.331016334571074, -3.425437267156743, -0.3653047198870711, 1.213590449351925,
    0.17736939787655, -0.3562252726334449, -0.1215738645617847, 0.0924829508022898,
    0.0570985338450345, -0.0223176692443156, -0.0163260360921365, 0.0049336345493305,
    0.0024740275532692, -0.0007151856250505, -0.0001540322172991, -4.32110135947e-05,
    0.0001218740679878, 3.15676817145e-05, -9.015902395880001e-05, 1.36958535388e-05,
    1.57506941068e-05, -2.0983554747e-06,
])
_PADE_T_T_NUM = np.array([
    0, 0, 0, 0, 0.09375, 0.0354462028356808, -0.579468300806132, -0.1591806968088001,
    1.684271660585598, 0.2590332240370517, -3.039931455182939, -0.0645486159987336,
    3.775779829964429, -0.4424917088086144, -3.369606082766631, 0.8677197790058497,
    2.186029884404046, -0.8761868169616034, -1.019255413347043, 0.5698017880599795,
    0.3294504504024299, -0.2542214172218537, -0.0689937284425019, 0.08069871071313341,
    0.009754976607105101, -0.0201417209825254, -0.0030113344253303, 0.00573465790763,
    0.0016237250709576, -0.0024134043883321, -0.0002857520641057, 0.0009078237305454,
    -0.0001481233143099, -0.0002045995112581, 0.0001062038845836, 1.04657146092e-05,
    -2.68057642468e-05, 7.5227992668e-06, -7.108447371e-07,
])
_PADE_T_T_DEN = np.array([
    1, 0.7530928302472617, -5.687647897256018, -4.600162531467931, 14.76882088051622,
    12.91103642701678, -23.29858763429303, -22.25296929184059, 25.29493436494854,
    26.5642830424431, -20.72750462165812, -23.50889994415907, 14.19836128656816,
    16.11200873178104, -8.997934104703772, -8.788742696021004, 5.429244951802801,
    3.875169037920804, -2.922231227078997, -1.39865513395861, 1.292110589976938,
    0.4215695555772232, -0.448197601630543, -0.1083283065391708, 0.124185191948445,
    0.0237060050706818, -0.0323930735345231, -0.0041438522586214, 0.0102787025544772,
    7.94121908992e-05, -0.0034959095257686, 0.0004233705581285, 0.0009223046179774,
    -0.0002180191880766, -0.0001333546201417, 6.37844613933e-05, -9.629673995499999e-06,
    -1.16959858281e-05, -2.2007617119e-06,
])
_PADE_T_R_NUM = np.array([
    1, -7.583896435721591, -4.520791515452207, 67.11260143242998, 36.42574651104017,
    -227.5434101958575, -148.8868387007148, 425.6988546482454, 322.9424771530483,
    -511.7610421660615, -433.3830394473828, 435.5861115275547, 393.936379148109,
    -289.7726603465932, -257.2538676239516, 169.8215795297231, 127.1823575386862,
    -94.82693103294405, -50.91247220942023, 48.35849242381587, 18.11727026881632,
    -20.25249412643429, -6.130132187582351, 6.484108690858974, 1.862952443363098,
    -1.654641048274076, -0.4418054918716946, 0.4474639134552081, 0.0855305535945268,
    -0.1492902692086656, -0.0198209692030472, 0.0387758704005577, -0.0004298844398339,
    -0.0066929563118655, 0.0026047337056495, 0.0008666597716715, -0.000540602926851,
    -1.12860358089e-05,
])
_PADE_T_R_DEN = np.array([
    1, -7.583896435721591, -4.520791515452207, 66.80010143242998, 38.79571414720317,
    -226.1306628472786, -169.9181203983491, 414.7601777953259, 394.3029642171123,
    -469.1169610571635, -568.1911141292859, 347.3528087832516, 559.5050863555198,
    -177.4883257131791, -401.8573592578553, 74.37408529758471, 223.4938946349587,
    -37.73481649350607, -103.2373672310177, 22.7665029241818, 42.67274887872928,
    -10.36746751698483, -16.22807411144356, 2.438527754581998, 5.292549960411298,
    0.07274242964553571, -1.295532980021622, -0.1458737659618503, 0.2286349421460986,
    -0.0234720672648906, -0.0497699599389199, 0.0277057758052075, 0.0127677985914393,
    -0.0062955861393704, -0.0007922566399001, 0.0007258586021021, 1.3255383408e-06,
    7.55918974562e-05,
])


def _cf_small_gap(name, eps):
    a, b = _CF_SMALL_GAP[name]
    eps = np.asarray(eps, dtype=float)
    k = np.arange(6)
    e = eps[..., None] ** k
    return np.sum((np.array(a) * np.log(eps)[..., None] + np.array(b)) * e, axis=-1)


def _pade(num, den, gap):
    x = 1.0 / (1.0 + np.asarray(gap, dtype=float))
    return np.polynomial.polynomial.polyval(x, num) / np.polynomial.polynomial.polyval(x, den)


_PADE = {"f_t": (_PADE_F_T_NUM, _PADE_F_T_DEN), "t_t": (_PADE_T_T_NUM, _PADE_T_T_DEN),
         "t_r": (_PADE_T_R_NUM, _PADE_T_R_DEN)}


# ------------------------------------------------------------------------ normal motion


def test_brenner_anchor_alpha_one():
    # Brenner (1961): lambda = 3.036 at alpha = 1 (value quoted in the task brief).
    gap = math.cosh(1.0) - 1.0
    assert sw.bipolar_alpha(gap) == pytest.approx(1.0, rel=1e-14)
    assert sw.normal_resistance(gap) == pytest.approx(3.036, abs=5e-4)


def test_normal_resistance_approaches_lubrication():
    gaps = np.array([1e-1, 1e-2, 1e-3, 1e-4])
    exact = sw.normal_resistance(gaps)
    rel = np.abs(sw.normal_resistance_lubrication(gaps) / exact - 1.0)
    assert np.all(np.diff(rel) < 0)  # shrinks as delta -> 0
    assert rel[1] < 1e-4  # delta = 0.01 (observed 3.8e-5)
    # the error of the expansion is O(delta ln delta), i.e. O(delta^2 ln delta) relative
    assert np.all(rel[1:] < 0.2 * gaps[1:] ** 2 * np.abs(np.log(gaps[1:])))


def test_normal_resistance_approaches_reflections():
    gaps = np.geomspace(3.0, 100.0, 15)
    x = 1.0 / (1.0 + gaps)
    mob = 1.0 / sw.normal_resistance(gaps)
    assert np.all(np.abs(mob - sw.normal_mobility_reflections(gaps)) < 1.0 * x**6)
    # the classical 3-term series is only good to O(x^4): it fails the same bound
    err3 = np.abs(mob - sw.normal_mobility_reflections(gaps, order=3))
    assert np.all(err3 < 0.6 * x**4)
    assert err3[0] > 1.0 * x[0] ** 6
    assert np.all(sw.normal_resistance(gaps) > 1.0)


# ---------------------------------------------------------------------- parallel motion


@pytest.mark.parametrize("name", ["f_t", "t_t", "t_r"])
def test_parallel_matches_chaoui_feuillebois_small_gap(name):
    gaps = np.geomspace(1e-5, 0.5, 12)
    exact = getattr(sw.parallel_resistance(gaps), name)
    np.testing.assert_allclose(exact, _cf_small_gap(name, gaps), rtol=1e-7)  # obs. < 5e-9


@pytest.mark.parametrize("name", ["f_t", "t_t", "t_r"])
def test_parallel_matches_chaoui_feuillebois_pade(name):
    gaps = np.geomspace(0.2, 100.0, 14)
    exact = getattr(sw.parallel_resistance(gaps), name)
    num, den = _PADE[name]
    np.testing.assert_allclose(exact, _pade(num, den, gaps), rtol=1e-7, atol=1e-12)


def test_reciprocal_relation():
    # Lorentz reciprocity: 6 pi mu a^2 f_r = 8 pi mu a^2 t_t; f_r comes from Dean &
    # O'Neill's rotation solution, t_t from O'Neill's translation solution.
    gaps = np.geomspace(1e-4, 10.0, 12)
    r = sw.parallel_resistance(gaps)
    np.testing.assert_allclose(r.f_r, 4.0 / 3.0 * r.t_t, rtol=1e-9, atol=1e-15)
    for c in r:
        assert np.all(c > 0)
    # positive-definite resistance matrix
    assert np.all(6.0 * r.f_t * 8.0 * r.t_r - 6.0 * r.f_r * 8.0 * r.t_t > 0)


def test_parallel_resistance_approaches_lubrication():
    gaps = np.array([1e-1, 1e-2, 1e-3, 1e-4])
    exact = sw.parallel_resistance(gaps)
    lub = sw.parallel_resistance_lubrication(gaps)
    bounds_at_001 = {"f_t": 0.01, "t_t": 0.08, "t_r": 0.03}  # observed 0.35 %, 3.2 %, 1.2 %
    for name, bound in bounds_at_001.items():
        rel = np.abs(getattr(lub, name) / getattr(exact, name) - 1.0)
        assert np.all(np.diff(rel) < 0), name
        assert rel[1] < bound, name


def test_torque_free_mobility_approaches_lubrication():
    gaps = np.array([1e-1, 1e-2, 1e-3, 1e-4, 1e-5])
    u, w = sw.parallel_mobility_torque_free(gaps)
    ul, wl = sw.parallel_mobility_lubrication(gaps)
    rel_u = np.abs(ul / u - 1.0)
    rel_w = np.abs(wl / w - 1.0)
    assert np.all(np.diff(rel_u) < 0) and np.all(np.diff(rel_w) < 0)
    assert rel_u[1] < 0.01  # delta = 0.01 (observed 0.29 %)
    assert rel_w[1] < 0.05  # (observed 1.7 %)
    assert rel_u[3] < 1e-4  # delta = 1e-4 (observed 2.5e-5)
    # GCB's own (less accurate) constants: within 0.1 % for 1e-5 <= delta <= 1e-3
    ug, _ = sw.parallel_mobility_lubrication(gaps, constants="gcb")
    assert np.all(np.abs(ug[2:] / u[2:] - 1.0) < 1e-3)


def test_quoted_gcb_small_gap_formula_is_inaccurate():
    # The widely quoted -2(L - 0.9543)/(L^2 - 4.325 L + 1.591) shares only the leading
    # -2/ln(delta) with the exact result: 12 % low at delta = 0.01, still 6 % at 1e-6.
    gaps = np.array([1e-2, 1e-4, 1e-6])
    u, _ = sw.parallel_mobility_torque_free(gaps)
    rel = sw.parallel_mobility_gcb_small_gap(gaps) / u - 1.0
    assert np.all(rel < -0.05)
    assert np.all(np.diff(np.abs(rel)) < 0)


def test_torque_free_mobility_approaches_reflections():
    gaps = np.geomspace(3.0, 100.0, 12)
    x = 1.0 / (1.0 + gaps)
    u, w = sw.parallel_mobility_torque_free(gaps)
    err = u - sw.parallel_mobility_reflections(gaps)
    assert np.all(np.abs(err) < 0.25 * x**6)  # observed 0.14 .. 0.20 x^6
    # rotation of the freely moving sphere: a Omega / (F/6 pi mu a) ~ (3/32) x^4
    assert np.all(np.abs(w / (3.0 / 32.0 * x**4) - 1.0) < 1.5 * x)


def test_far_field_resistance_coefficients():
    gaps = np.geomspace(3.0, 100.0, 12)
    x = 1.0 / (1.0 + gaps)
    r = sw.parallel_resistance(gaps)
    assert np.all(np.abs((r.t_r - 1.0) / x**3 - 5.0 / 16.0) < 0.05 * x)
    assert np.all(np.abs(r.t_t / x**4 - 3.0 / 32.0) < 0.1 * x)
    assert np.all(np.abs(r.f_t - 1.0 / (1.0 - 9.0 / 16.0 * x)) < 0.15 * x**3)


def test_torque_free_qualitative():
    gaps = np.geomspace(1e-6, 100.0, 25)
    u, w = sw.parallel_mobility_torque_free(gaps)
    r = sw.parallel_resistance(gaps)
    assert np.all((u > 0) & (u < 1)) and np.all(np.diff(u) > 0)
    assert np.all(w > 0)  # rolling sense
    ratio = w / u  # a Omega / U, -> 1/4 as delta -> 0
    assert np.all(ratio < 0.25) and np.all(np.diff(ratio) < 0)
    assert ratio[0] > 0.2
    assert np.all(u >= 1.0 / r.f_t)  # freedom to rotate can only speed the sphere up


# --------------------------------------------------------------------------- numerics


# 40-digit mpmath evaluation of the same series (Brenner; O'Neill and Dean & O'Neill with
# N = ceil(60/alpha) + 20), made while writing sphere_wall -- NOT published values: they
# guard the round-off behaviour (e.g. the cancellation-free small-gap form of Brenner's
# denominator, without which lambda at delta = 1e-6 is off by 1e-10).
_EXTENDED_PRECISION = {
    1e-6: {"lam": 1000003.734382867526923},
    1e-2: {"lam": 101.8961723246134889, "f_t": 3.422532966365639732,
           "t_t": 0.2765174026634164637, "t_r": 2.240797649368494268},
    1e-4: {"f_t": 5.866675390167272445, "t_t": 0.7282497716390408612,
           "t_r": 4.055549051364778029},
    1.0: {"lam": 2.125535566760040200, "f_t": 1.382752382411223054,
          "t_t": 0.005024711229087972740, "t_r": 1.041783554806616861},
}


@pytest.mark.parametrize("gap", sorted(_EXTENDED_PRECISION))
def test_against_extended_precision_evaluation(gap):
    ref = _EXTENDED_PRECISION[gap]
    r = sw.parallel_resistance(gap) if gap >= 1e-4 else None
    for name, value in ref.items():
        got = sw.normal_resistance(gap) if name == "lam" else getattr(r, name)
        assert got == pytest.approx(value, rel=2e-13), name



@pytest.mark.parametrize("gap", [1e-3, 1e-2, 0.1, 1.0, 10.0])
def test_truncation_converged(gap):
    n = sw.default_terms(gap)
    np.testing.assert_allclose(sw.normal_resistance(gap, n_terms=2 * n),
                               sw.normal_resistance(gap), rtol=1e-13)
    r1, r2 = sw.parallel_resistance(gap), sw.parallel_resistance(gap, n_terms=2 * n)
    for a, b in zip(r1, r2, strict=True):
        np.testing.assert_allclose(b, a, rtol=1e-13, atol=1e-16)
    # ... and the truncation matters: a quarter of the terms is visibly wrong near the wall
    if gap <= 0.1:
        coarse = sw.parallel_resistance(gap, n_terms=max(n // 4, 2))
        assert abs(coarse.f_t / r1.f_t - 1.0) > 1e-9


def test_shapes_and_validation():
    gaps = np.array([[0.01, 0.1], [1.0, 3.0]])
    lam = sw.normal_resistance(gaps)
    u, w = sw.parallel_mobility_torque_free(gaps)
    assert lam.shape == u.shape == w.shape == gaps.shape
    assert lam[1, 0] == pytest.approx(sw.normal_resistance(1.0), rel=1e-15)
    assert u[0, 1] == pytest.approx(sw.parallel_mobility_torque_free(0.1)[0], rel=1e-15)
    assert np.ndim(sw.normal_resistance(0.5)) == 0
    for bad in (0.0, -0.1, np.inf, np.nan):
        with pytest.raises(ValueError):
            sw.normal_resistance(bad)
        with pytest.raises(ValueError):
            sw.parallel_resistance(bad)
