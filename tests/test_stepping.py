"""The time integrators of capsort.stepping on problems with exact solutions.

Orders of the fixed-step schemes, the BS23 error controller at the explicit
stability limit, RKC2's order and its cost on stiff systems with a real
negative spectrum (like the membrane's), the power-method spectral radius,
and the failure hooks (non-finite states, checks, callbacks).
"""

import numpy as np
import pytest

from capsort.schemes import power_spectral_radius
from capsort.stepping import NumericalTrouble, Stepper, integrate


@pytest.mark.parametrize("method,order", [("rk3", 3), ("rk4", 4)])
def test_fixed_step_order(method, order):
    """y' = -y + cos t: observed order of the fixed-step schemes."""
    def rhs(t, y):
        return -y + np.cos(t)

    exact = 0.5 * (np.cos(2.0) + np.sin(2.0)) + (1.0 - 0.5) * np.exp(-2.0)
    errs = [abs(integrate(rhs, np.array([1.0]), 0.0, 2.0, method=method, dt=dt).state[0]
                - exact) for dt in (0.1, 0.05)]
    assert abs(np.log2(errs[0] / errs[1]) - order) < 0.3


def test_adaptive_meets_tolerance_and_finds_stability_limit():
    """Stiff linear decay y' = -k y: BS23 stays stable and accurate; its steps settle near
    the explicit stability limit (|z| = 2.5 on the real axis for the 3-stage scheme)."""
    k = 1000.0

    def rhs(t, y):
        return -k * (y - np.sin(t))

    res = integrate(rhs, np.array([0.0]), 0.0, 1.0, rtol=1e-4, atol=1e-8)
    y_exact = (k * k * np.sin(1.0) - k * np.cos(1.0)) / (k * k + 1) \
        + k / (k * k + 1) * np.exp(-k)
    assert abs(res.state[0] - y_exact) < 1e-3
    assert np.median(res.dt_history[-50:]) * k < 3.0


def test_rkc2_second_order_and_cheap_when_stiff():
    """RKC2: order 2 on a non-stiff problem; on y' = -1000 (y - sin t) it is stable at
    dt = 0.01 (dt rho = 10) with 600 right-hand sides (BS23 needs ~1300)."""
    def rhs2(t, y):
        return -y + np.cos(t)

    ex2 = 0.5 * (np.cos(2.0) + np.sin(2.0)) + 0.5 * np.exp(-2.0)
    errs = [abs(integrate(rhs2, np.array([1.0]), 0.0, 2.0, method="rkc2", dt=dt,
                          spectral_radius=lambda t, y: 1.0).state[0] - ex2)
            for dt in (0.1, 0.05)]
    assert abs(np.log2(errs[0] / errs[1]) - 2.0) < 0.2
    k = 1000.0
    res = integrate(lambda t, y: -k * (y - np.sin(t)), np.array([0.0]), 0.0, 1.0,
                    method="rkc2", dt=0.01, spectral_radius=lambda t, y: k)
    exact = (k * k * np.sin(1.0) - k * np.cos(1.0)) / (k * k + 1)
    assert abs(res.state[0] - exact) < 1e-6 and res.n_rhs <= 600
    ref = integrate(lambda t, y: -k * (y - np.sin(t)), np.array([0.0]), 0.0, 1.0, rtol=1e-4)
    assert ref.n_rhs > 2 * res.n_rhs


def test_adaptive_rkc2_meets_tolerance_with_few_rhs_when_stiff():
    """Error-controlled RKC2 on a stiff heat-like system: 50 decoupled modes
    y_l' = -l^2 (y_l - sin t), l = 1..50 (rho = 2500, real negative spectrum as the
    membrane's).  Every mode's exact solution is known; the step is set by accuracy
    (the slow forced response), not by rho, so RKC2 needs several times fewer
    right-hand sides than BS23 at the same tolerance, and both meet it (the final
    error, a sum of ~h^3 local errors, is of the order of the per-step tolerance)."""
    lam = np.arange(1.0, 51.0) ** 2

    def rhs(t, y):
        return -lam * (y - np.sin(t))

    exact = lam * (lam * np.sin(2.0) - np.cos(2.0) + np.exp(-lam * 2.0)) / (lam**2 + 1)
    y0 = np.zeros(50)
    rkc = integrate(rhs, y0, 0.0, 2.0, method="rkc2", adaptive=True, rtol=0.0, atol=1e-5,
                    dt=1e-3, spectral_radius=lambda t, y: 1.2 * lam[-1])
    bs = integrate(rhs, y0, 0.0, 2.0, rtol=0.0, atol=1e-5, dt=1e-3)
    assert np.max(np.abs(rkc.state - exact)) < 1e-4
    assert np.max(np.abs(bs.state - exact)) < 1e-4
    assert bs.n_rhs > 3 * rkc.n_rhs, (bs.n_rhs, rkc.n_rhs)
    with pytest.raises(ValueError, match="no error estimate"):
        integrate(rhs, y0, 0.0, 1.0, method="rk3", dt=0.1, adaptive=True)


def test_power_spectral_radius_of_a_linear_map():
    """The nonlinear power method recovers max |lambda| of a symmetric negative
    definite Jacobian (eigenvalues -1 ... -400, the top two separated by 5 %)."""
    rng = np.random.default_rng(1)
    q, _ = np.linalg.qr(rng.standard_normal((30, 30)))
    ev = -np.concatenate([np.linspace(1.0, 380.0, 29), [400.0]])
    A = (q * ev) @ q.T

    def rhs(t, y):
        return A @ y + 3.0  # affine: the constant must drop out of J v

    rho, v = power_spectral_radius(rhs, 0.0, np.ones(30), iters=200, rtol=1e-6)
    assert rho == pytest.approx(400.0, rel=1e-3)
    assert abs(abs(v @ q[:, -1]) - 1.0) < 1e-2


def test_nan_raises_with_last_good_state():
    def rhs(t, y):
        return np.full_like(y, np.nan) if t > 0.5 else np.ones_like(y)

    with pytest.raises(NumericalTrouble) as exc:
        integrate(rhs, np.zeros(2), 0.0, 1.0, method="rk4", dt=0.1)
    assert np.all(np.isfinite(exc.value.state))
    assert 0.4 < exc.value.t < 0.65
    np.testing.assert_allclose(exc.value.state, exc.value.t)


def test_check_hook_and_callbacks():
    seen = []

    def check(t, y):
        if y[0] > 2.0:
            raise NumericalTrouble("runaway", t, y)

    with pytest.raises(NumericalTrouble) as exc:
        integrate(lambda t, y: y, np.ones(1), 0.0, 5.0, method="rk4", dt=0.01, check=check,
                  callbacks=[lambda t, y, info: seen.append(info.step)])
    assert exc.value.state[0] <= 2.0 and seen == list(range(1, len(seen) + 1))
    res = integrate(lambda t, y: y, np.ones(1), 0.0, 5.0, method="rk4", dt=0.01,
                    callbacks=[lambda t, y, info: t >= 1.0])
    assert res.stopped_by_callback and abs(res.t - 1.0) < 0.011


def test_stepper_steps_like_integrate_and_reuses_the_derivative():
    """``Stepper.step`` is the loop body of ``integrate``: same states; after an accepted
    BS23 step the derivative at the new state is known (FSAL) and costs nothing."""
    def rhs(t, y):
        return -y + np.cos(t)

    ref = integrate(rhs, np.array([1.0]), 0.0, 1.0, rtol=1e-6, atol=1e-9)
    st = Stepper(rhs, np.array([1.0]), 0.0, rtol=1e-6, atol=1e-9, t_end=1.0)
    while st.t < 1.0 - 1e-12:
        st.step(1.0)
    assert st.steps == ref.steps
    np.testing.assert_array_equal(st.y, ref.state)
    n = st.n_rhs
    k = st.derivative()
    assert st.n_rhs == n and np.allclose(k, rhs(st.t, st.y))


def test_area_and_volume_rules_fail_a_runaway_or_collapsed_state():
    """``ShapeRunaway`` rejects ``A/A0 − 1 > 5`` and a volume drift beyond 20 % (the
    enclosed fluid cannot leave: a capsule held by the kinematic contact limiter ran on
    to V/V0 = 0.24 before the volume rule), and keeps the largest drift it accepted."""
    from types import SimpleNamespace

    from capsort.stop_rules import MAX_VOLUME_DRIFT, ShapeRunaway

    def surface(area, volume):
        return SimpleNamespace(area=lambda: area, volume=lambda: volume, p=12,
                               node_spacing=lambda: 0.5)

    rule = ShapeRunaway(area0=4.0, volume0=2.0)
    rule.check_state(1.0, surface(8.0, 2.0 * (1 - 0.9 * MAX_VOLUME_DRIFT)))
    assert rule.volume_drift == pytest.approx(0.9 * MAX_VOLUME_DRIFT)
    with pytest.raises(NumericalTrouble, match="volume collapse"):
        rule.check_state(2.0, surface(8.0, 2.0 * (1 - 1.1 * MAX_VOLUME_DRIFT)))
    with pytest.raises(NumericalTrouble, match="volume collapse"):
        rule.check_state(2.0, surface(8.0, float("nan")))
    with pytest.raises(NumericalTrouble, match="area runaway"):
        rule.check_state(3.0, surface(4.0 * 6.5, 2.0))
    stretched = SimpleNamespace(area=lambda: 8.0, volume=lambda: 1.0, p=12,
                                node_spacing=lambda: 1.5)
    with pytest.raises(NumericalTrouble, match="1.50 a apart .*raise numerics.degree"):
        rule.check_state(4.0, stretched)  # the collapse of a membrane that outgrew its degree


def test_shape_rule_warns_once_when_the_membrane_outgrows_its_degree(caplog):
    """A membrane whose nodes are stretched farther apart than ``WARN_NODE_SPACING``
    is no longer resolved: one warning naming the spacing and the degree, not one per step."""
    from types import SimpleNamespace

    from capsort.stop_rules import WARN_NODE_SPACING, ShapeRunaway

    def surface(spacing):
        return SimpleNamespace(area=lambda: 4.0, volume=lambda: 2.0, p=12,
                               node_spacing=lambda: spacing)

    rule = ShapeRunaway(area0=4.0, volume0=2.0)
    with caplog.at_level("WARNING"):
        rule.check_state(1.0, surface(0.9 * WARN_NODE_SPACING))
        assert not caplog.records
        rule.check_state(2.0, surface(1.1 * WARN_NODE_SPACING))
        rule.check_state(3.0, surface(1.25 * WARN_NODE_SPACING))
    assert len(caplog.records) == 1
    assert "under-resolved" in caplog.text and "degree 12" in caplog.text


def test_shape_rule_fails_a_membrane_beyond_its_resolution():
    """Nodes farther apart than ``MAX_NODE_SPACING`` fail the state even with the area and
    the volume in bounds: the run stops (last good state kept) instead of crawling on a
    shape its degree no longer represents, and the message says what to raise."""
    from types import SimpleNamespace

    from capsort.stop_rules import MAX_NODE_SPACING, WARN_NODE_SPACING, ShapeRunaway

    assert WARN_NODE_SPACING < MAX_NODE_SPACING
    rule = ShapeRunaway(area0=4.0, volume0=2.0)
    inside = SimpleNamespace(area=lambda: 4.0, volume=lambda: 2.0, p=16,
                             node_spacing=lambda: 0.99 * MAX_NODE_SPACING)
    rule.check_state(1.0, inside)
    beyond = SimpleNamespace(area=lambda: 4.0, volume=lambda: 2.0, p=16,
                             node_spacing=lambda: 1.01 * MAX_NODE_SPACING)
    with pytest.raises(NumericalTrouble, match=r"under-resolved .*1\.31 a apart .*degree 16"):
        rule.check_state(2.0, beyond)


def test_step_controller_slows_a_growing_error_and_does_not_grow_after_a_rejection():
    """The predictive controller (Gustafsson 1994, RKC's): an error that grew since the
    last step cuts the growth the elementary 0.9 err^(-1/3) proposes, one that fell does
    not raise it; right after a rejection the step does not grow; the bounds hold."""
    from capsort.stepping import _growth

    basic = 0.9 * 0.1 ** (-1.0 / 3.0)  # 1.94 at err 0.1
    assert _growth(basic, 0.1, 1.0, None, None, False) == pytest.approx(basic)
    rising = _growth(basic, 0.1, 1.0, 0.0125, 1.0, False)  # the error grew 8x at the same h
    assert rising == pytest.approx(basic / 2.0)
    assert _growth(basic, 0.1, 1.0, 0.8, 1.0, False) == pytest.approx(basic)
    assert _growth(basic, 0.1, 1.0, None, None, True) == 1.0
    assert _growth(0.9 * 1e-9 ** (-1.0 / 3.0), 1e-9, 1.0, None, None, False) == 5.0
    assert _growth(0.9, 0.999, 1.0, 1e-6, 1.0, False) == 0.2


def test_a_stepper_restored_from_its_memory_steps_as_the_one_that_went_on():
    """The controller's memory goes into a checkpoint: a stepper rebuilt from the state,
    the proposed step and :meth:`Stepper.memory` takes the same steps as the original."""
    def rhs(t, y):  # stiff: BS23 at its stability limit, where the controller's memory acts
        return -2000.0 * (y - np.sin(t))

    def stepper(*args, **kw):
        return Stepper(rhs, *args, method="bs23", rtol=1e-3, atol=1e-6, **kw)

    a = stepper(np.array([0.3]), 0.0)
    for _ in range(19):
        a.step()
    b = stepper(a.y, a.t, dt=a.dt, memory=a.memory())
    forgetful = stepper(a.y, a.t, dt=a.dt)
    for _ in range(40):
        a.step(), b.step(), forgetful.step()
    assert a.t == b.t and np.array_equal(a.y, b.y)
    assert forgetful.t != a.t  # the memory matters here (else this test could not fail)


def test_a_finished_run_that_lost_its_volume_is_suspect(caplog):
    """A run may finish with its volume off by more than the resolved runs ever drift
    (≤ 0.42 %): beyond ``SUSPECT_VOLUME_DRIFT`` its summary says why, naming the capsule
    of several, and the shape rule warns once as it happens."""
    from types import SimpleNamespace

    from capsort.stop_rules import SUSPECT_VOLUME_DRIFT, ShapeRunaway, suspect

    assert suspect({"volume_drift": 0.5 * SUSPECT_VOLUME_DRIFT}) is None
    assert suspect({}) is None  # a summary without the series (nothing recorded)
    one = suspect({"volume_drift": 0.124})
    assert "12.4 %" in one and "numerics.degree" in one and "capsule" not in one
    assert "capsule 1" in suspect({"volume_drift": [0.001, 1.5 * SUSPECT_VOLUME_DRIFT]})
    hidden = suspect({"volume_drift": 1e-4, "volume_restored": 0.137})  # the correction's
    assert "put back by the correction 13.7 %" in hidden and "drift" not in hidden.split(":")[0]

    def surface(volume):
        return SimpleNamespace(area=lambda: 4.0, volume=lambda: volume, p=12,
                               node_spacing=lambda: 0.5)

    rule = ShapeRunaway(area0=4.0, volume0=2.0, warn_volume=1.0)  # the suspect warning only
    with caplog.at_level("WARNING"):
        rule.check_state(1.0, surface(2.0 * (1 + 0.9 * SUSPECT_VOLUME_DRIFT)))
        assert not caplog.records
        rule.check_state(2.0, surface(2.0 * (1 + 1.2 * SUSPECT_VOLUME_DRIFT)))
        rule.check_state(3.0, surface(2.0 * (1 + 1.5 * SUSPECT_VOLUME_DRIFT)))
    assert len(caplog.records) == 1 and "not be resolved" in caplog.text


def _multirate_problem(k, c):
    """y' = -k (y - sin t) + c y, the second term the "slow" part held by multirate stages.

    The slow part goes through :meth:`capsort.solvers.ggem.surface.LongRange.held`
    (its DOFs the held vector), the extrapolation the device runs use.  Returns the
    right-hand sides, the exact solution from y(0) = 0, and the anchor counter.
    """
    from capsort.solvers.ggem.surface import LongRange

    solved = []

    def anchor_rhs(t, y):
        solved.append(t)
        return -k * (y - np.sin(t)) + c * y, LongRange(c * y, [])

    def stage_rhs(t, y, anchors):
        return -k * (y - np.sin(t)) + LongRange.held(anchors, t).dofs

    r = k - c

    def exact(t):
        return k * (r * np.sin(t) - np.cos(t) + np.exp(-r * t)) / (r * r + 1.0)

    return (anchor_rhs, stage_rhs), exact, solved


def test_multirate_stays_second_order_with_the_slow_part_solved_once_a_step():
    """Held and extrapolated from the last two anchors, the slow part keeps RKC2 second
    order (held constant it would be first order: the error ratio of a halved step 2,
    not 4); on the stiff problem (k = 1000) it is solved once per step and the answer
    matches the exact one as the plain RKC2's does."""
    mr, exact, solved = _multirate_problem(1.0, 0.5)
    errs = []
    for dt in (0.1, 0.05):
        res = integrate(None, np.array([0.0]), 0.0, 2.0, method="rkc2", dt=dt,
                        spectral_radius=lambda t, y: 1.0, multirate=mr)
        errs.append(abs(res.state[0] - exact(2.0)))
    assert abs(np.log2(errs[0] / errs[1]) - 2.0) < 0.3
    mr, exact, solved = _multirate_problem(1000.0, 0.5)
    res = integrate(None, np.array([0.0]), 0.0, 1.0, method="rkc2", dt=0.01,
                    spectral_radius=lambda t, y: 1000.0, multirate=mr)
    assert len(solved) == res.steps == 100 and res.n_rhs > 5 * res.steps
    assert abs(res.state[0] - exact(1.0)) < 1e-6


def test_multirate_bs23_meets_its_tolerance():
    """BS23 with the slow part held: the FSAL right-hand side is an anchor, so each
    accepted step solves it once; the answer stays within the tolerance's reach."""
    mr, exact, solved = _multirate_problem(50.0, 2.0)
    res = integrate(None, np.array([0.0]), 0.0, 2.0, rtol=1e-6, atol=1e-9, multirate=mr)
    assert abs(res.state[0] - exact(2.0)) < 1e-4
    assert len(solved) <= res.steps + res.rejected + 1
