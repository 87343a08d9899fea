"""A capsule carried through a meshed duct: the coupled FE-GGEM + spectral run.

Coarse resolutions keep these fast (a 12 x 8 x 4 duct, h = 1.0/0.5, degree 8);
the tolerances below are set by comparing with finer runs of the same solver
(see each test), not by the paper.
"""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest
import yaml

import capsort
from capsort.cli import main
from capsort.io.checkpoint import read_checkpoint

COARSE = {
    "scene": {"kind": "duct", "duct_length": 12.0, "mesh": {"h_max": 1.0, "h_min": 0.5}},
    "capsule": {"Ca": 0.3, "Cb": 0.0, "h_ini": 0.0},
    "numerics": {"degree": 8, "t_end": 0.6},
    "output": {"progress": "none", "snapshot_every": 0.3, "checkpoint_every": 0.25,
               "vtk": False, "figures": False},
}


def case_with(**over):
    import copy

    data = copy.deepcopy(COARSE)
    for path, value in over.items():
        node = data
        keys = path.split("__")
        for k in keys[:-1]:
            node = node.setdefault(k, {})
        node[keys[-1]] = value
    return capsort.load_case(data)


def axial_speed(result, t_from: float) -> float:
    """Mean centroid speed along x after ``t_from`` (least-squares slope)."""
    t = result.series["t"]
    x = result.series["centroid"][:, 0]
    sel = t >= t_from
    return float(np.polyfit(t[sel], x[sel], 1)[0])


def test_mirror_symmetry_of_the_trajectory():
    """h_ini -> -h_ini gives the mirrored trajectory, to round-off on a symmetric mesh.

    With ``scene.mesh.mirror_symmetric`` the duct mesh is the reflection of its
    half, the capsule grid is symmetric under φ -> -φ and the direct solver has
    no warm start, so every operation of the mirrored run is the mirror image
    of the original one: y must flip sign and x, z agree to ~1e-9 a (round-off
    accumulated over the steps), while the offset itself is 0.5 a.
    """
    mesh = {"h_max": 1.0, "h_min": 0.5, "mirror_symmetric": True}
    up = capsort.run(case_with(capsule__h_ini=0.5, scene__mesh=mesh, numerics__solver="direct"))
    down = capsort.run(case_with(capsule__h_ini=-0.5, scene__mesh=mesh,
                                 numerics__solver="direct"))
    assert len(up.series["t"]) == len(down.series["t"])
    c_up, c_down = up.series["centroid"], down.series["centroid"]
    assert c_up[0, 1] == pytest.approx(0.5, abs=1e-12)
    assert np.max(np.abs(c_up[:, 1] + c_down[:, 1])) < 1e-9
    assert np.max(np.abs(c_up[:, [0, 2]] - c_down[:, [0, 2]])) < 1e-9
    # and the capsule did move and drift laterally, so the comparison means something
    assert c_up[-1, 0] - c_up[0, 0] > 0.3 and abs(c_up[-1, 1] - 0.5) > 1e-6


def test_stiff_capsule_moves_like_its_finer_reference_and_floppy_is_faster():
    """A stiff capsule (Ca = 0.05, D ~ 1e-3: rigid-like) on the duct axis.

    Reference: the same capsule with mesh h = 0.8/0.4 and degree 10.  Measured
    (2026-12-12, α from the measured edge length, cut-off 3/α, smoothed force
    and far wall data from the degree-p grid): coarse 1.813600, reference
    1.812614 U, a relative difference of 5.4e-4 (the same to 2 digits with every
    GGEM sum on the 2p grid: 1.813600 / 1.81261); the tolerance 2e-3
    leaves a factor ~4 for platform round-off in the solvers.  A floppy capsule
    (Ca = 0.3) deforms, which at these times reduces its drag against the
    Poiseuille-like flow, and it moves faster than the rigid-like one (measured
    +0.47 % over t in [1.5, 2]); that is required to exceed the tolerance of the
    speed itself, so an error of the size allowed above could not produce it.

    Volume: nothing restores it (``volume_correction`` is off by default), so
    the recorded drift is the velocity field's own; asserted below 1e-3 of V0
    (measured 1.6e-5, 3.6e-5, 3.4e-5 with the default near-wall images).
    """
    tol = 2e-3
    stiff = capsort.run(case_with(capsule__Ca=0.05, numerics__t_end=0.5))
    ref = capsort.run(case_with(capsule__Ca=0.05, numerics__t_end=0.5, numerics__degree=10,
                                scene__mesh={"h_max": 0.8, "h_min": 0.4}))
    v, v_ref = axial_speed(stiff, 0.2), axial_speed(ref, 0.2)
    assert abs(v / v_ref - 1) < tol, (v, v_ref)
    floppy = capsort.run(case_with(capsule__Ca=0.3, numerics__t_end=2.0))
    assert axial_speed(floppy, 1.5) > v_ref * (1 + tol)
    for r in (stiff, ref, floppy):
        assert "volume_restored" not in r.summary  # no correction acted
        assert r.summary["volume_drift"] < 1e-3, r.summary["volume_drift"]


def test_rkc2_moves_the_stiff_capsule_like_bs23_with_fewer_right_hand_sides():
    """``time_scheme: rkc2`` on the stiff duct capsule of the test above.

    BS23's step is pinned at the explicit limit (~2.6 Ca/p = 0.016); RKC2's is
    set by its error estimate.  Measured: speed 1.8135923 vs 1.8136001 U
    (4e-6 relative), 76 vs 135 right-hand sides, power-method spectral radius
    184–187 (1.16 p/Ca including the 1.2 margin).  Tolerance 1e-4: both runs meet the same per-step
    tolerance on the positions, so their speeds may differ by the time-stepping
    error only; 1e-4 is 25× what was measured and 20× below the spatial
    tolerance above, so a wrong stage coefficient or error formula fails it.
    """
    runs = {s: capsort.run(case_with(capsule__Ca=0.05, numerics__t_end=0.5,
                                     numerics__time_scheme=s)) for s in ("bs23", "rkc2")}
    v = {s: axial_speed(r, 0.2) for s, r in runs.items()}
    assert abs(v["rkc2"] / v["bs23"] - 1) < 1e-4, v
    n = {s: r.summary["rhs_evaluations"] for s, r in runs.items()}
    assert n["rkc2"] < 0.75 * n["bs23"], n
    lo, hi = runs["rkc2"].summary["spectral_radius_range"]
    # the membrane's radius (~0.97 p/Ca here) times the 1.2 margin, not garbage (a power
    # method that loses the imaginary part of the coefficients returns 0)
    assert 0.8 * 8 / 0.05 < lo <= hi < 1.5 * 8 / 0.05


def test_resume_equals_uninterrupted_run(tmp_path):
    """A run killed after a checkpoint and resumed ends where the uninterrupted one does.

    The run is started as a subprocess and SIGKILLed as soon as its first
    checkpoint exists (t = 0.1 of t_end = 1.2: eleven twelfths of the work are
    left, seconds of computing against the 20 ms polling interval, so the kill
    always lands).  The direct (PARDISO/SuperLU) solve has no warm start and
    the checkpoint holds the state, the controller's next step and every
    handler's progress, so the continued run repeats the same arithmetic and
    samples at the same times: the whole series, to round-off (1e-10 a and 1e-10 in
    time: threaded PARDISO is reproducible run to run only to ~1e-14, which the step
    controller carries into the step sizes; measured 2e-12).
    """
    case = case_with(numerics__solver="direct", numerics__t_end=1.2,
                     output={**COARSE["output"], "checkpoint_every": 0.1})
    full = capsort.run(case)
    case_file = tmp_path / "case.yaml"
    case_file.write_text(yaml.safe_dump(case.model_dump(mode="json")))
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "capsort.cli", "run", str(case_file),
                             "-o", str(out)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300

    def checkpoint_t():  # the initial state's checkpoint comes first (t = 0)
        try:
            return read_checkpoint(out)["t"]
        except (OSError, KeyError):
            return -1.0

    while checkpoint_t() < 0.1 and proc.poll() is None:
        assert time.monotonic() < deadline
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL, "the run ended before the kill"
    assert not (out / "summary.json").exists()
    ck = read_checkpoint(out)
    assert 0.1 <= ck["t"] < 0.6
    assert main(["resume", str(out)]) == 0
    with h5py.File(out / "result.h5") as f:
        t_resumed = f["series/t"][()]
        c_resumed = f["series/centroid"][()]
        n_snaps = len(f["snapshots"])
    assert t_resumed.shape == full.series["t"].shape
    assert np.max(np.abs(t_resumed - full.series["t"])) < 1e-10
    assert np.max(np.abs(c_resumed - full.series["centroid"])) < 1e-10
    assert n_snaps == len(full.snapshots)


def test_blow_up_exits_1_and_keeps_the_checkpoint(tmp_path, capsys):
    """A fixed explicit step far above the membrane's stability limit blows up.

    For Ca = 0.01 at degree 8 the stable explicit step is ~1e-3; dt = 0.1 with
    RK3 must diverge within a few steps: exit status 1, a message, and the last
    checkpoint and summary left on disk (no garbage written as a result).
    """
    case = tmp_path / "case.yaml"
    data = dict(COARSE)
    data["capsule"] = {"Ca": 0.01, "Cb": 0.0, "h_ini": 0.0}
    data["numerics"] = {"degree": 8, "t_end": 3.0, "dt": 0.1, "time_scheme": "rk3"}
    data["output"] = dict(COARSE["output"], checkpoint_every=0.1)
    case.write_text(yaml.safe_dump(data))
    out = tmp_path / "run"
    code = main(["run", str(case), "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 1
    assert "run failed" in err
    summary = yaml.safe_load((out / "summary.json").read_text())
    assert summary["status"] == "failed"
    assert (out / "checkpoint.h5").exists()
    ck = read_checkpoint(out)
    assert np.all(np.isfinite(ck["state"]))


def test_start_outside_the_domain_is_refused(tmp_path, capsys):
    case = tmp_path / "case.yaml"
    data = dict(COARSE, capsule={"Ca": 0.3, "center": [0.0, 3.5, 0.0]})
    case.write_text(yaml.safe_dump(data))
    code = main(["run", str(case), "-o", str(tmp_path / "run")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "capsule" in err and len(err.splitlines()) == 1
    shutil.rmtree(tmp_path / "run", ignore_errors=True)


class _PlaneWall:
    """The no-slip plane ``y = 0`` as a wall-distance object (``query`` like BoundaryDistance)."""

    def query(self, points):
        P = np.atleast_2d(points)
        n = np.zeros_like(P)
        n[:, 1] = np.where(P[:, 1] >= 0, 1.0, -1.0)
        return np.abs(P[:, 1]), n


def _push_against_plane(limit_in_coefficients: bool, t_end: float = 1.5, strength: float = 100.0,
                        speed: float = 1.0, conserve_volume: bool = True):
    """A Ca = 0.3 capsule driven toward the plane y = 0 by a uniform traction.

    Node velocity ``u = SL[f + f_push + f_rep]/Ca`` (free-space single layer;
    ``f_push`` uniform along -y, sized so the free-space speed is ``speed``;
    ``f_rep`` the wall repulsion of the given strength, 0 = off), released with
    a gap of 0.2 > d0 = 0.15.  The wall enters only through the contact
    safeguards, which is what is tested.  Returns the smallest signed node
    height ``y`` over all accepted steps and the final surface.
    """
    from capsort.capsule import CapsuleProblem, reference_shape
    from capsort.contact import ContactLimiter, WallRepulsion
    from capsort.membrane import Membrane
    from capsort.solvers.single_layer import SingleLayer
    from capsort.solvers.surface_flow import SurfaceVelocity
    from capsort.stepping import integrate

    p, Ca, d0 = 8, 0.3, 0.15
    push = 1.5 * Ca * speed  # free-space speed `speed`
    walls = _PlaneWall()
    sl = SingleLayer(p)
    ref = reference_shape("sphere", p, center=(0.0, 1.2, 0.0))
    rep = WallRepulsion(walls, Ca, strength=strength, range_=d0) if strength > 0 else None

    def nodal_clamp(X, u):
        """The former rule applied to the nodal velocity (undone by the projection)."""
        d, n = walls.query(X)
        w = np.clip((d0 - d) / (0.5 * d0), 0.0, 1.0)
        un = np.einsum("ij,ij->i", u, n)
        return u - (w * np.minimum(un, 0.0))[:, None] * n

    class PushedFlow:
        def velocity(self, surf, traction):  # traction in mu U / a: (load + rep) / Ca
            f = traction.copy()
            f[1] -= push / Ca  # uniform traction: net force 4 pi push, speed 2 push/(3 Ca)
            u = sl.on_surface(surf, f).reshape(3, -1).T
            if not limit_in_coefficients:  # the former nodal clamp, projected afterwards
                u = nodal_clamp(surf.points(), u)
            return SurfaceVelocity(u.T.reshape(surf.grid.shape), np.ones(len(u), bool))

    contact = (ContactLimiter(walls, d0, ref.sgrid, conserve_volume=conserve_volume)
               if limit_in_coefficients else None)
    prob = CapsuleProblem(ref, Membrane(ref), PushedFlow(), Ca, contact=contact,
                          repulsion=rep)
    lowest = [np.inf]

    def watch(t, y, info):
        lowest[0] = min(lowest[0], float(prob.surface(y).points()[:, 1].min()))

    res = integrate(prob.rhs, ref.coeffs, 0.0, t_end, dt=1e-3, dt_max=0.25, rtol=0.0,
                    atol=2e-4, callbacks=[watch])
    return lowest[0], prob.surface(res.state)


def test_contact_limiter_keeps_a_pushed_capsule_off_the_wall():
    """The contact rule holds for the nodes' actual (projected) motion.

    The limiter alone (repulsion off, so that it is what is tested) must stop a
    capsule driven at speed U against a plane (0.8 flow times: it would travel
    0.8 against a gap of 0.2): no node closer than d0/2 = 0.075, less the
    explicit-step overshoot, which the step controller (2e-4 per step) keeps
    far below 0.005.  The former clamp of the nodal velocity, undone by the
    projection on degree p (a node clamped to zero speed still moved at ~0.5 U
    after projection), lets the nodes through to 0.046 in the same test: that
    is checked too, so the test fails if the limiter regresses to it.

    Volume: the flow here is the free-space single layer, solenoidal up to its
    quadrature, so what the capsule loses is the limiter's.  Its flux-free
    correction keeps the volume within 0.2 % (measured: +0.02 %); the bare
    pushes (``conserve_volume=False``) lose 28 %, checked to be over 10 % so
    that the test fails if the compensation stops acting.
    """
    low, surf = _push_against_plane(True, t_end=0.8, strength=0.0)
    assert low > 0.075 - 0.005, low
    assert surf.centroid()[1] < 0.7  # it did reach the wall and flatten against it
    V0 = 4.0 * np.pi / 3.0
    assert abs(surf.volume() / V0 - 1.0) < 2e-3, surf.volume() / V0
    low_bare, bare = _push_against_plane(True, t_end=0.8, strength=0.0, conserve_volume=False)
    assert low_bare > 0.075 - 0.005, low_bare
    assert bare.volume() / V0 - 1.0 < -0.1, bare.volume() / V0
    low_nodal, _ = _push_against_plane(False, t_end=0.8, strength=0.0)
    assert low_nodal < 0.06, low_nodal


def test_contact_limiter_changes_nothing_away_from_walls():
    """No node within d0 of a wall: the right-hand side is bit-identical to the projection."""
    from capsort.contact import ContactLimiter
    from capsort.geometry.surface import SphericalGrid, sphere

    p = 8
    grid = SphericalGrid(p)
    surf = sphere(p, center=(0.0, 1.16, 0.0))  # lowest node at y > 0.15
    assert surf.points()[:, 1].min() > 0.15
    rng = np.random.default_rng(1)
    u = rng.standard_normal((3,) + grid.shape)
    lim = ContactLimiter(_PlaneWall(), 0.15, grid)
    assert np.array_equal(lim.coefficients(surf, u), grid.analysis(u))
    assert lim.active == 0


def test_solve_lcp_kkt_conditions():
    """The contact LCP solver meets the complementarity conditions, also for singular M.

    Hand case: M = [[2, 1], [1, 2]], r = (1, -1): μ = (1/2, 0) (the second push
    is not needed: w₂ = 1/2 + 1 > 0).  Random case: M a rank-deficient Gram
    matrix (rank 5 of 30, like a draped capsule's close nodes); the conditions
    μ ≥ 0, Mμ − r ≥ 0, μ·(Mμ − r) = 0 hold to 1e-8 of |r| and μ stays bounded.
    """
    from capsort.contact import solve_lcp

    mu = solve_lcp(np.array([[2.0, 1.0], [1.0, 2.0]]), np.array([1.0, -1.0]))
    assert np.allclose(mu, [0.5, 0.0], atol=1e-12)
    rng = np.random.default_rng(3)
    A = rng.standard_normal((5, 30))
    M = A.T @ A + 1e-12 * np.eye(30)
    r = M @ np.abs(rng.standard_normal(30)) - 0.1 * rng.random(30)  # feasible
    mu = solve_lcp(M, r)
    g = M @ mu - r
    scale = np.abs(r).max()
    assert mu.min() >= 0
    assert g.min() > -1e-8 * scale, g.min()
    assert abs(mu @ g) < 1e-8 * scale * np.abs(mu).sum(), mu @ g
    assert np.abs(mu).max() < 1e3 * np.abs(r).max() / np.diag(M).min()


def test_outlet_rule_interpolates_between_accepted_states():
    """outlet_dy is y interpolated linearly where x reaches the station, between the two
    accepted states around the crossing (hand values)."""
    from types import SimpleNamespace

    from capsort.stop_rules import OutletReached

    path = iter([[6.0, 1.0, 0.0], [7.5, 1.3, 0.0], [8.5, 1.5, 0.0]])
    sim = SimpleNamespace(state=None, problem=SimpleNamespace(
        centroid=lambda y: np.array(next(path))))
    rule = OutletReached(8.0)
    assert rule.check(sim) is None and rule.check(sim) is None
    assert rule.check(sim) == "outlet"
    assert rule.outlet_dy == pytest.approx(1.3 + 0.5 * 0.2, abs=1e-15)
    first = OutletReached(5.0)
    path = iter([[6.0, 1.0, 0.0]])
    assert first.check(sim) == "outlet" and first.outlet_dy == 1.0  # past at the start


def test_repulsion_without_the_limiter():
    """``numerics.contact_limiter: false`` keeps the repulsion and drops the kinematic limiter."""
    from capsort.scenes.bounded import setup

    with_both = setup(case_with(numerics__wall_repulsion=100.0), progress="none").problem
    force_only = setup(case_with(numerics__wall_repulsion=100.0, numerics__contact_limiter=False),
                       progress="none").problem
    assert with_both.contact is not None and with_both.repulsion is not None
    assert force_only.contact is None and force_only.repulsion is not None


def test_barrier_range_follows_the_degree():
    """``numerics.wall_repulsion_range: auto`` (the default) gives the barrier and the
    limiter 0.06 below degree 16 and 0.03 from 16, where the flow itself holds a stiff
    capsule off the obstacle's edge (capsort.contact.BARRIER_RANGE); a number is taken as
    given, and the summary's ``barrier_range`` is the range used."""
    from capsort.contact import barrier_range
    from capsort.scenes.bounded import setup

    assert barrier_range(10) == 0.06 and barrier_range(15) == 0.06
    assert barrier_range(16) == 0.03 and barrier_range(18) == 0.03
    assert barrier_range(18, 0.01) == 0.01
    sim = setup(case_with(numerics__wall_repulsion=100.0), progress="none")
    assert sim.problem.repulsion.d0 == 0.06 and sim.problem.contact.d0 == 0.06  # degree 8
    assert sim.extra_summary["barrier_range"] == 0.06
    given = setup(case_with(numerics__wall_repulsion_range=0.02), progress="none")
    assert given.problem.repulsion.d0 == 0.02 and given.problem.contact.d0 == 0.02
    off = setup(case_with(numerics__wall_repulsion=0.0), progress="none")
    assert off.problem.repulsion is None and off.extra_summary["barrier_range"] is None


def test_degree_raised_mid_run_goes_on_on_the_same_surface(tmp_path):
    """``numerics.max_degree``: a run whose degree is raised (8 -> 12, forced at the first
    step here by a zero spacing threshold) goes on from the same surface, resampled with
    its material parametrisation, and so moves like the run at degree 12 from the start.

    The sphere is exact at any degree and the first step (dt = 1e-3) moves it by 2e-3,
    so the two runs differ by that step's degree-8 error only: measured 2e-6 in the
    axial speed; 1e-5 allows for round-off and would be exceeded many times over by a
    mislabelled resampling (the membrane would see a spurious strain) or a reference
    left at degree 8.  A checkpoint written after the raise resumes at degree 12.
    """
    from capsort.handlers import DegreeAdaptation
    from capsort.scenes.bounded import setup

    case = case_with(capsule__Ca=0.05, numerics__t_end=0.5, numerics__max_degree=12)
    (tmp_path / "run").mkdir()
    sim = setup(case, tmp_path / "run", progress="none")
    sim.handler(DegreeAdaptation).spacing = 0.0
    raised = sim.run()
    fixed = capsort.run(case_with(capsule__Ca=0.05, numerics__t_end=0.5,
                                  numerics__degree=12, numerics__max_degree=12))
    assert raised.summary["degree"] == 12
    assert [q for _, q in raised.summary["degree_changes"]] == [12]
    assert "degree_changes" not in fixed.summary  # max_degree = degree: no adaptation
    v, v_ref = axial_speed(raised, 0.2), axial_speed(fixed, 0.2)
    assert abs(v / v_ref - 1) < 1e-5, (v, v_ref)
    # the area change (1.0e-3 here) to the time-stepping error: the step controller
    # restarts at the raise, so the step sequences differ (measured 3e-6 apart)
    assert abs(raised.summary["max_area_change"] - fixed.summary["max_area_change"]) < 1e-5
    again = setup(case, progress="none")
    again.restore(read_checkpoint(tmp_path / "run"))
    assert again.problem.p == 12
    assert again.problem.surface(again.state).p == 12
