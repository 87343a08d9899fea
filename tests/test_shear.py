"""A capsule in unbounded simple shear (neo-Hookean, our Gs convention, Cb = 0).

References for the steady Taylor deformation of an initially spherical
neo-Hookean capsule (equal viscosities), converted to our ``Ca = μγ̇a/Gs``
(their ``Ca_E = Ca/3``, DESIGN §2): small deformation ``D = (25/12) Ca``
(Barthès-Biesel 1980, with ``Es = 3 Gs``); Ca = 0.075 -> D = 0.152 (Ramanujan
& Pozrikidis 1998); Ca = 0.3 (``Ca_E = 0.1``): the published band of
``test_shear_Ca03_within_the_published_band``.

Our own convergence (benchmarks/README.md): steady D at Ca = 0.075: p = 8:
0.15483, p = 12: 0.15483, p = 16: 0.15482; Ca = 0.3: 0.39791 (p = 12),
0.39789 (p = 16).  So the tolerances below are set by the literature, not by
our discretisation error (< 1e-4 relative).
"""

import numpy as np
import pytest

import capsort
from capsort.geometry.surface import ellipsoid, sphere
from capsort.membrane import Membrane
from capsort.scenes.unbounded import setup
from capsort.solvers.single_layer import SingleLayer


def shear_case(Ca, degree=8, t_end=1.0, **numerics):
    return capsort.load_case({
        "scene": {"kind": "shear"},
        "capsule": {"Ca": Ca, "Cb": 0.0},
        "numerics": dict(degree=degree, t_end=t_end, **numerics),
        "output": {"progress": "none", "vtk": False, "figures": False},
    })


def run_shear(Ca, degree=8, t_end=1.0, **numerics):
    """(result, simulation) of a shear case."""
    sim = setup(shear_case(Ca, degree, t_end, **numerics))
    return sim.run(), sim


def test_stretched_capsule_relaxes():
    """Sign of the load: without flow, an ellipsoid on a spherical reference shrinks back
    (its elastic energy decreases along the single-layer velocity)."""
    p = 8
    m = Membrane(sphere(p))
    s = ellipsoid(p, (1.2, 1.0, 1.0 / 1.2))
    f = m.load(s)
    u = SingleLayer(p).on_surface(s, f)
    # dE/dt = -int f.u dA < 0 with f the load on the fluid (dissipation > 0)
    assert s.integrate(np.sum(f * u, axis=0)) > 0.0
    s2 = type(s).from_grid(s.grid + 0.01 * u, p)
    assert m.energy(s2) < m.energy(s)


@pytest.fixture(scope="module")
def shear_Ca0075():
    """Ca = 0.075 at p = 8 for 10 shear times (shared by two tests)."""
    return run_shear(0.075, t_end=10.0)


def test_shear_Ca0075_tank_treads_at_the_published_D(shear_Ca0075):
    """Ca = 0.075 at p = 8 for 10 shear times: steady D within 3 % of 0.152 (R&P 1998;
    measured 0.15483, converged in p to 1e-4), tank-treading with volume drift < 1e-4."""
    r, sim = shear_Ca0075
    s, t, D = r.summary, r.series["t"], r.series["taylor_D"]
    assert s["status"] == "done" and s["stop_reason"] == "t_end"
    assert abs(D[-1] / 0.152 - 1) < 0.03, D[-1]
    assert 30.0 < r.series["inclination"][-1] < 40.0  # tank-treading orientation (36.7)
    assert s["volume_drift"] < 1e-4 and s["step_volume_drift"] < 1e-4
    assert np.ptp(D[t >= 5.0]) < 1e-4  # steady
    # tank-treading: steady shape (u.n ~ 0) while the membrane keeps moving tangentially
    surf = sim.surface()
    u = sim.problem.velocity(surf)
    un = np.abs(np.sum(u * surf.normal, axis=0)).max()
    ut = np.linalg.norm(u - np.sum(u * surf.normal, axis=0) * surf.normal, axis=0)
    assert ut.max() > 0.3 and un < 1e-2 * ut.max(), (un, ut.max())
    # symmetric flow: no drift (measured 1.2e-6 after 10 shear times: time-stepping error)
    assert np.abs(r.series["centroid"]).max() < 1e-5


def test_small_deformation_D_is_25_12_Ca():
    """D = (25/12) Ca at Ca = 0.01 within 3 % (the O(Ca²) correction is ~1 % here):
    steady after ~0.3 shear times, so t = 1 suffices (measured 0.020840 at p = 8)."""
    r, _ = run_shear(0.01, t_end=1.0)
    D = r.series["taylor_D"][-1]
    assert abs(D / (25 / 12 * 0.01) - 1) < 0.03, D
    assert abs(r.series["inclination"][-1] - 45.0) < 2.0  # small deformation: 45 degrees
    ext = r.series["extent"]
    assert ext.shape == (len(r.series["t"]), 3) and abs(ext[-1, 2] - 2.0) < 2e-3


@pytest.mark.parametrize(("law", "stiffening"), [("helfrich", 22.0 / 3.0), ("linear", 8.0)])
def test_small_deformation_D_with_bending(law, stiffening):
    """Small-deformation theory with bending (docs/bending.md, derived as for Barthès-Biesel's
    25/12): ``D = (25/12) Ca / (1 + s Cb)`` with s = 22/3 for the energy law and 8 for
    Pozrikidis's linear law.  At Ca = 0.01, Cb = 0.1 the laws' D differ by 3.8 %; within
    0.5 % each (the O(Ca) correction measured 0.03 % without bending; measured here
    −0.047 % and −0.043 % at p = 8)."""
    case = shear_case(0.01, t_end=1.0)
    case.capsule.Cb, case.capsule.bending_law = 0.1, law
    D = setup(case).run().series["taylor_D"][-1]
    theory = 25 / 12 * 0.01 / (1 + stiffening * 0.1)
    assert abs(D / theory - 1) < 5e-3, (D, theory)


def test_linear_bending_law_on_the_published_bending_case():
    """The case several codes ran with bending: Ca_E = 0.05, E_b/(a² Es) = 0.0375 (Es = 3 Gs),
    i.e. Ca = 0.15, Cb = 0.1125.  Zhu & Brandt (2015), the paper's code, with the same linear
    law: D = 0.1537 (digitised, docs/bending.md).  Within 1.5 %: digitisation ~0.5 %, D's
    definition 0.3 %, ours converged in degree to 1e-5 (0.15301 at p = 8, 10, 12, 16); the
    energy law gives 0.1584 (+3.1 %) and would fail."""
    case = shear_case(0.15, t_end=3.0)  # steady from t ≈ 2
    case.capsule.Cb, case.capsule.bending_law = 0.1125, "linear"
    D = setup(case).run().series["taylor_D"][-1]
    assert abs(D / 0.1537 - 1) < 0.015, D


def test_rkc2_matches_bs23_with_fewer_right_hand_sides():
    """RKC2 (stages from the power-method stiffness) on the stiff Ca = 0.01 case: the same D
    as BS23 to 1e-3 relative, with fewer right-hand sides (its step is not held at the
    explicit limit 2.6 Ca/p).  Measured: 0.0208406 vs 0.0208405, 272 vs 937 RHS.  The
    default scheme (``auto``) picks RKC2 here: BS23's stable step 2.51/ρ ≈ 0.003 is far
    below the accurate one."""
    bs, _ = run_shear(0.01, t_end=1.0, time_scheme="bs23")
    rk, _ = run_shear(0.01, t_end=1.0)
    assert rk.summary["time_scheme"] == "rkc2" and bs.summary["time_scheme"] == "bs23"
    D_bs, D_rk = bs.series["taylor_D"][-1], rk.series["taylor_D"][-1]
    assert abs(D_rk / D_bs - 1) < 1e-3, (D_rk, D_bs)
    assert rk.summary["rhs_evaluations"] < 0.6 * bs.summary["rhs_evaluations"]


def test_fixed_step_rk3_agrees_and_an_unstable_step_fails_cleanly():
    """SSP-RK3 at dt = 2 Ca/p matches BS23 (measured |dD| = 1.5e-6 at t = 1); dt = 3.5 Ca/p
    exceeds the explicit stability limit (~2.6 Ca/p): the run ends ``failed`` -- the growing
    grid-scale mode flings the nodes apart (beyond ``MAX_NODE_SPACING``) before the area runs
    away -- and its last recorded state is the last good one (finite, area < 6 A0)."""
    Ca, p = 0.075, 8
    ref, _ = run_shear(Ca, t_end=1.0, time_scheme="bs23")
    r, _ = run_shear(Ca, t_end=1.0, time_scheme="rk3", dt=2.0 * Ca / p)
    assert abs(r.series["taylor_D"][-1] - ref.series["taylor_D"][-1]) < 1e-4
    bad, sim = run_shear(Ca, t_end=1.0, time_scheme="rk3", dt=3.5 * Ca / p)
    assert bad.summary["status"] == "failed" and "under-resolved" in bad.summary["message"]
    assert np.all(np.isfinite(sim.state)) and bad.series["t"][-1] == sim.t < 1.0
    assert bad.series["area"][-1] / bad.series["area"][0] < 6.0


def test_volume_correction_restores_the_volume():
    """With the correction on, the volume is restored after every step (to the second order
    of the tiny displacement) and what was put back is reported."""
    r, _ = run_shear(0.075, t_end=0.5, volume_correction=True)
    s = r.summary
    assert s["volume_drift"] < 1e-9
    assert 0 < s["volume_restored_max_step"] < 1e-5 and s["volume_restored"] > 0


def test_steady_state_rule_stops_early_at_the_steady_D(shear_Ca0075):
    """``numerics.steady_tol`` ends the run once D changed less than 1e-4 over one shear time:
    it stops before t_end, with D within that tolerance of the 10-time run's value."""
    long, _ = shear_Ca0075
    r, _ = run_shear(0.075, t_end=10.0, steady_tol=1e-4)
    assert r.summary["stop_reason"] == "steady" and r.summary["status"] == "done"
    assert r.summary["t_end"] < 8.0
    assert abs(r.series["taylor_D"][-1] - long.series["taylor_D"][-1]) < 2e-4


#: Published steady D at our Ca = 0.3 (their Ca_E = 0.1), neo-Hookean, no bending.  The
#: definitions of D differ between them (profile in the shear plane vs. the inertia
#: ellipsoid) and so do the resolutions.
PUBLISHED_D_CA03 = {
    "Ramanujan & Pozrikidis 1998": (0.384, 0.386),
    "Doddi & Bagchi 2008": (0.391, 0.393),
    "Huet & Wachs 2023, finest": (0.3817, 0.3817),
    "Huet & Wachs 2023, coarser": (0.3754, 0.3754),
}


def test_shear_Ca03_within_the_published_band():
    """Ca = 0.3: steady D within the published band, widened upwards as the data say.

    The published values span 0.3754–0.393 and rise with resolution (Huet & Wachs:
    +0.0063 from their coarser to their finest mesh, not converged), so a converged value
    can lie above the highest one by about that increment; the D definitions (inertia
    ellipsoid vs. shear-plane profile) differ by 0.0007 in our own runs
    (benchmarks/shear_D_definitions.py).  Band: [0.3754, 0.393 + 0.0063 + 0.0007 = 0.400].
    Measured: 0.39791 at p = 12 (converged in p to 5e-5 and steady from t = 8), 1.2 % above
    Doddi & Bagchi, 3.2 % above Ramanujan & Pozrikidis and 4.2 % above Huet & Wachs's finest.
    """
    lo = min(v[0] for v in PUBLISHED_D_CA03.values())
    hi = max(v[1] for v in PUBLISHED_D_CA03.values()) + (0.3817 - 0.3754) + 0.0007
    r, _ = run_shear(0.3, degree=12, t_end=10.0)
    D = r.summary["steady_taylor_D"]
    assert lo <= D <= hi, (D, lo, hi)


@pytest.mark.slow
@pytest.mark.parametrize("Ca", [0.01, 0.6])
def test_stable_for_ten_shear_times(Ca):
    """Stiff and soft capsules run 10 shear times: no trouble, volume drift < 1e-4."""
    r, _ = run_shear(Ca, degree=12, t_end=10.0)
    assert r.summary["status"] == "done"
    assert r.summary["volume_drift"] < 1e-4, r.summary["volume_drift"]


def test_the_initial_checkpoint_resumes_to_the_same_run(tmp_path):
    """A run keeps a checkpoint of its initial state (so one that fails at its first step
    still has one); resuming from it, with no later checkpoint written, repeats the run
    step for step: same step count and the same D to round-off."""
    import json

    import yaml

    from capsort.cli import main
    from capsort.io.checkpoint import read_checkpoint

    case = tmp_path / "shear.yaml"
    case.write_text(yaml.safe_dump({
        "scene": {"kind": "shear"}, "capsule": {"Ca": 0.05, "Cb": 0.0},
        "numerics": {"degree": 8, "t_end": 0.5},
        "output": {"checkpoint_every": 10.0, "snapshot_every": 0.25, "vtk": False,
                   "figures": False, "progress": "none"}}))
    run = tmp_path / "run"
    assert main(["run", str(case), "-o", str(run)]) == 0
    full = json.loads((run / "summary.json").read_text())
    assert read_checkpoint(run)["t"] == 0.0
    (run / "summary.json").unlink()
    assert main(["resume", str(run)]) == 0
    again = json.loads((run / "summary.json").read_text())
    assert again["steps"] == full["steps"]
    assert abs(again["taylor_D"] - full["taylor_D"]) < 1e-12
