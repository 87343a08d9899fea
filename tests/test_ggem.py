"""GGEM split: kernels, smoothed-force assembly, and the hybrid FE-GGEM solver.

Exact references: the split identity ``G_l + G_g = Oseen``; ``∫ g = 1``; the
global free-space field ``G_g·F`` reproduced by the FE solve in a box; Blake's
image solution for a Stokeslet above a no-slip plane; independence of the total
velocity from ``α``; the two-plate far field (Liron & Mochon 1976).

Tolerances are set from the measurements in benchmarks/README.md (section
"GGEM") with a margin of about 2: the P2 error at ``α h = 1/√2`` is ~1 %.
"""

from __future__ import annotations

import numpy as np
import pytest
import skfem
from capsort.solvers import ggem
from capsort.solvers.ggem import (
    apply_global,
    apply_local,
    apply_oseen,
    blake_velocity,
    gaussian,
    global_kernel,
    local_kernel,
    local_velocity,
    oseen_kernel,
    oseen_velocity,
)
from capsort.solvers.hybrid import GGEMSolver
from capsort.solvers.smoothed_force import SmoothedForceAssembler, p2_shape, tet_quadrature

RNG = np.random.default_rng(20140217)


# ---------------------------------------------------------------- kernels
@pytest.mark.parametrize("alpha", [0.5, 2.0, 7.0])
def test_split_identity_to_roundoff(alpha):
    r = RNG.normal(size=(500, 3)) * RNG.uniform(0.01, 5.0, size=(500, 1)) / alpha
    total = local_kernel(r, alpha) + global_kernel(r, alpha)
    ose = oseen_kernel(r)
    scale = np.abs(ose).max(axis=(1, 2))
    assert np.max(np.abs(total - ose).max(axis=(1, 2)) / scale) < 1e-13
    f = RNG.normal(size=(500, 3))
    np.testing.assert_allclose(apply_local(r, f, alpha) + apply_global(r, f, alpha),
                               apply_oseen(r, f), rtol=1e-12, atol=1e-14 * np.abs(ose).max())


@pytest.mark.parametrize("alpha", [0.7, 3.0])
def test_gaussian_unit_integral_and_zero_second_moment(alpha):
    from scipy.integrate import quad

    mass = quad(lambda r: 4 * np.pi * r**2 * gaussian(r, alpha), 0, 20 / alpha)[0]
    second = quad(lambda r: 4 * np.pi * r**4 * gaussian(r, alpha), 0, 20 / alpha)[0]
    assert abs(mass - 1.0) < 1e-10
    assert abs(second) * alpha**2 < 1e-10  # the "modified" Gaussian: ∫ r² g = 0


@pytest.mark.parametrize("alpha", [0.5, 3.0])
def test_global_kernel_finite_at_origin(alpha):
    g0 = global_kernel(np.zeros((1, 3)), alpha)[0]
    np.testing.assert_allclose(g0, alpha / (2 * np.pi**1.5) * np.eye(3), rtol=1e-14)
    # continuity: the series branch and erf branch agree across s = 1e-4
    tiny = global_kernel(np.array([[1e-6, 0, 0], [2e-4 / alpha, 0, 0]]) , alpha)
    np.testing.assert_allclose(tiny, np.broadcast_to(g0, tiny.shape), rtol=1e-7)


def test_local_kernel_decays_like_gaussian():
    alpha = 2.0
    for s, bound in [(4.0, 1e-6), (5.0, 2e-10)]:
        r = np.array([[s / alpha, 0.0, 0.0], [0.0, s / alpha, s / alpha * 0]])
        ratio = np.abs(local_kernel(r, alpha)).max() / np.abs(oseen_kernel(r)).max()
        assert ratio < bound


def test_global_kernel_is_stokes_response_to_smoothed_force():
    """μ∇²u_g + F g = ∇p and ∇·u_g = 0, checked by finite differences.

    Taking the curl removes the unknown pressure: curl(∇²u_g + F g) = 0.  Centred
    differences with step ``e`` have error ``O(e²)``; with ``α e = 2e-3`` the
    residual relative to ``|curl(F g)|`` is below 1e-4.
    """
    alpha, mu = 1.5, 1.0
    F = np.array([0.3, -1.0, 0.6])
    e = 2e-3 / alpha

    def u(x):
        x = np.atleast_2d(x)
        return apply_global(x, np.broadcast_to(F, x.shape), alpha, mu)

    def w(x):  # μ∇²u + F g, (n, 3)
        lap = -6.0 * u(x)
        for k in range(3):
            d = np.zeros(3)
            d[k] = e
            lap = lap + u(x + d) + u(x - d)
        lap = lap / e**2
        return mu * lap + F * gaussian(np.linalg.norm(x, axis=1), alpha)[:, None]

    def curl(fun, x):
        J = np.zeros((len(x), 3, 3))  # J[:, i, k] = ∂_k fun_i
        for k in range(3):
            d = np.zeros(3)
            d[k] = 10 * e
            J[:, :, k] = (fun(x + d) - fun(x - d)) / (20 * e)
        return np.stack([J[:, 2, 1] - J[:, 1, 2], J[:, 0, 2] - J[:, 2, 0],
                         J[:, 1, 0] - J[:, 0, 1]], axis=1)

    x = RNG.normal(size=(20, 3)) / alpha
    residual = curl(w, x)
    scale = np.linalg.norm(curl(lambda z: F * gaussian(np.linalg.norm(z, axis=1), alpha)[:, None],
                                x), axis=1).max()
    assert np.abs(residual).max() / scale < 1e-3
    # divergence-free
    div = sum((u(x + e * np.eye(3)[k]) - u(x - e * np.eye(3)[k]))[:, k] for k in range(3)) / (2 * e)
    assert np.abs(div).max() / np.abs(u(x)).max() < 1e-6 * alpha


def test_local_velocity_matches_dense_sum_and_excludes_self():
    alpha = 2.0
    src = RNG.uniform(-2, 2, size=(300, 3))
    frc = RNG.normal(size=(300, 3))
    pts = np.vstack([src[:50], RNG.uniform(-2, 2, size=(50, 3))])
    got = local_velocity(src, frc, pts, alpha, cutoff=5.0 / alpha)
    r = pts[:, None] - src[None]
    d = np.linalg.norm(r, axis=2)
    ref = np.zeros((len(pts), 3))
    for i in range(len(pts)):
        keep = d[i] > 0
        ref[i] = apply_local(r[i, keep], frc[keep], alpha).sum(axis=0)
    # neglected beyond 5/α: |G_l|/|Oseen| < 2e-10
    np.testing.assert_allclose(got, ref, atol=1e-8 * np.abs(ref).max())
    with pytest.raises(ValueError):
        local_velocity(src, frc, src[:1], alpha, include_self=True)


def test_free_space_mode_is_oseen_sum_plus_self_term():
    alpha = 1.3
    src = RNG.uniform(-1, 1, size=(60, 3))
    frc = RNG.normal(size=(60, 3))
    pts = np.vstack([src, RNG.uniform(-1.5, 1.5, size=(40, 3))])
    solver = GGEMSolver(None, alpha)
    got = solver.velocity(src, frc, pts)
    ref = oseen_velocity(src, frc, pts)
    ref[:60] += alpha / (2 * np.pi**1.5) * frc  # G_g(0)·F_i at each source
    # local sum cut at 4/α: relative truncation ~5e-7 of the Oseen field there
    np.testing.assert_allclose(got, ref, atol=2e-6 * np.abs(ref).max())


# --------------------------------------------------------------- Blake
def test_blake_tensor_no_slip_and_divergence_free():
    y = np.array([[0.3, -0.2, 1.7]])
    F = RNG.normal(size=(1, 3))
    wall = RNG.normal(size=(50, 3)) * 3
    wall[:, 2] = 0.0
    u_wall = blake_velocity(y, F, wall)
    assert np.abs(u_wall).max() < 1e-15
    x = RNG.uniform(-2, 2, size=(10, 3))
    x[:, 2] = RNG.uniform(0.2, 3, size=10)
    e = 1e-5
    div = sum((blake_velocity(y, F, x + e * np.eye(3)[k])
               - blake_velocity(y, F, x - e * np.eye(3)[k]))[:, k] for k in range(3)) / (2 * e)
    assert np.abs(div).max() < 1e-8
    # far from the wall relative to the distance to the source: Oseen dominates
    near = y + np.array([[1e-3, 0, 0]])
    np.testing.assert_allclose(blake_velocity(y, F, near), oseen_velocity(y, F, near), rtol=2e-3)


# ------------------------------------------------------ smoothed force
def test_tet_quadrature_exactness():
    xi, w = tet_quadrature(3)  # degree 5
    assert abs(w.sum() - 1 / 6) < 1e-15
    # ∫ x^a y^b z^c over the reference tet = a! b! c! / (a + b + c + 3)!
    from math import factorial

    for a, b, c in [(2, 1, 2), (5, 0, 0), (1, 1, 3)]:
        exact = factorial(a) * factorial(b) * factorial(c) / factorial(a + b + c + 3)
        assert abs(np.sum(w * xi[:, 0] ** a * xi[:, 1] ** b * xi[:, 2] ** c) - exact) < 1e-15


def _tensor_box(half, h):
    n = int(round(2 * half / h)) + 1
    xs = np.linspace(-half, half, n)
    return skfem.MeshTet.init_tensor(xs, xs, xs)


@pytest.fixture(scope="module")
def p2_box():
    alpha = 2.0
    mesh = _tensor_box(3.0, 1 / (np.sqrt(2) * alpha))
    basis = skfem.CellBasis(mesh, skfem.ElementVector(skfem.ElementTetP2()), intorder=8)
    return alpha, mesh, basis


def test_p2_shape_matches_skfem_ordering(p2_box):
    _, mesh, _ = p2_box
    sb = skfem.CellBasis(mesh, skfem.ElementTetP2(), intorder=2)
    xi = sb.X.T  # reference quadrature points
    ours = p2_shape(xi)
    for k in range(10):
        np.testing.assert_allclose(ours[k], sb.basis[k][0].value[0], atol=1e-14)


def test_smoothed_force_against_skfem_and_total_force(p2_box):
    alpha, mesh, basis = p2_box
    y = np.array([0.13, 0.21, -0.07])
    F = np.array([1.0, -2.0, 0.5])

    @skfem.LinearForm
    def load(v, w):
        r = np.sqrt(sum((w.x[k] - y[k]) ** 2 for k in range(3)))
        return gaussian(r, alpha) * sum(F[k] * v[k] for k in range(3))

    ref = load.assemble(basis)
    quadr = SmoothedForceAssembler(mesh, basis.element_dofs, basis.N, alpha, method="quadrature",
                                   n_quad=4)
    nodal = SmoothedForceAssembler(mesh, basis.element_dofs, basis.N, alpha, method="nodal")
    bq = quadr.assemble(y[None], F[None])
    bn = nodal.assemble(y[None], F[None])
    # quadrature: degree-7 rule vs skfem's degree-8 at αh = 0.71 — agree to 1e-4 of max
    assert np.abs(bq - ref).max() < 1e-4 * np.abs(ref).max()
    # nodal (P2 interpolant of g): a few % per DOF, O((αh)³) — measured 2.1e-2
    assert np.abs(bn - ref).max() < 4e-2 * np.abs(ref).max()
    # total force: partition of unity; only the truncation beyond 4/α is lost (7.6e-6)
    for b in (bq, bn):
        total = np.array([b[basis.nodal_dofs[c]].sum() + b[basis.edge_dofs[c]].sum()
                          for c in range(3)])
        np.testing.assert_allclose(total, F, atol=1.5e-5 * np.abs(F).max())


def test_smoothed_force_source_on_node_and_weights(p2_box):
    alpha, mesh, basis = p2_box
    nodal = SmoothedForceAssembler(mesh, basis.element_dofs, basis.N, alpha)
    y = mesh.p[:, :1].T.copy() * 0  # the origin is a mesh vertex
    b = nodal.assemble(y, np.array([[0.0, 0.0, 2.0]]), weights=np.array([0.5]))
    total = [b[basis.nodal_dofs[c]].sum() + b[basis.edge_dofs[c]].sum() for c in range(3)]
    np.testing.assert_allclose(total, [0, 0, 1.0], atol=2e-5)


# ------------------------------------------------------------ FE-GGEM
# One wall-bounded box serves every FE test: no-slip plane z = 0 (the Blake wall),
# far faces at distance >= 3.5 from the sources, mesh refined (nominal 0.35,
# median edge ~0.45) in a ball around the sources.  MINRES to 1e-7: the solver
# error is far below the ~1 % discretisation error being measured.
BOX_LOWER, BOX_UPPER = (-4.0, -4.0, 0.0), (4.0, 4.0, 5.0)
BALL = ((0.0, 0.0, 1.5), 2.5, 0.35)


@pytest.fixture(scope="module")
def wall_box():
    from capsort.geometry.box import build_box
    from capsort.solvers.hybrid import median_edge_length
    from capsort.solvers.stokes import StokesOperator

    mesh = build_box(BOX_LOWER, BOX_UPPER, h=1.0, refine_ball=BALL)
    op = StokesOperator(mesh, method="minres", rtol=1e-7)
    h = median_edge_length(mesh.points, mesh.tets, BALL[0], 2.0)
    return op, h


def _ball_points(center, rmin, rmax, n=150, seed=1):
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    return np.asarray(center) + d * rng.uniform(rmin, rmax, size=(n, 1))


def _rel_errors(got, ref):
    """(rms error / rms |ref|, max error / max |ref|) over the sample points.

    Not pointwise relative: near the wall Blake's velocity itself goes to zero.
    """
    err = np.linalg.norm(got - ref, axis=1)
    scale = np.linalg.norm(ref, axis=1)
    return float(np.sqrt(np.mean(err**2) / np.mean(scale**2))), float(err.max() / scale.max())


def test_global_problem_in_box_reproduces_free_space_kernel(wall_box):
    """FE solve with load F g and Dirichlet G_g·F on all faces gives G_g·F inside.

    Measured (median edge 0.45, α h = 0.71): rms relative error 2e-3, max 6e-3.
    """
    op, h = wall_box
    alpha = ggem.default_alpha(h)
    y = np.array([[0.1, -0.05, 1.6]])
    F = np.array([[0.6, -0.3, 1.0]])
    solver = GGEMSolver(op, alpha)
    load = solver.assembler.assemble(y, F)
    exact = op.interpolate(lambda x: apply_global(x.T - y, np.broadcast_to(F, x.T.shape), alpha).T)
    sol = op.solve(load=load, dirichlet=exact)
    pts = _ball_points(y[0], 0.0, 1.4)
    got, inside = op.evaluate(sol.u, pts)
    assert inside.all()
    rms, mx = _rel_errors(got, apply_global(pts - y, np.broadcast_to(F, pts.shape), alpha))
    print(f"global in box: rms {rms:.2e} max {mx:.2e}")
    assert rms < 1e-2 and mx < 2.5e-2, (rms, mx)


@pytest.mark.parametrize(
    "height",
    [1.0, pytest.param(2.0, marks=pytest.mark.slow), pytest.param(3.0, marks=pytest.mark.slow)],
)
def test_blake_parallel_and_normal(wall_box, height):
    """Point force at ``height`` above the no-slip plane vs Blake's image system.

    The far faces get Blake's velocity (the finite box is then exact), so what is
    measured is the GGEM error: local sum + P2 solve of the smoothed problem.
    Measured at the default α (α h = 1/√2, median edge 0.45): height 1: rms
    0.59 % (parallel) / 1.03 % (normal), max 0.66 % / 1.5 %; height 3: rms
    0.42 % / 0.47 %, max 0.45 % / 0.51 %.  Tolerances: about twice that.
    """
    op, h = wall_box
    solver = GGEMSolver(op, ggem.default_alpha(h))
    y = np.array([[0.0, 0.0, height]])
    pts = _ball_points(y[0], 0.3, 0.95 * min(height, 1.5))
    for F in (np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 0.0, 1.0]])):
        u = solver.velocity(y, F, pts, boundary_velocity=lambda x, F=F: blake_velocity(y, F, x))
        rms, mx = _rel_errors(u, blake_velocity(y, F, pts))
        print(f"Blake h={height} F={F[0]}: rms {rms:.2e} max {mx:.2e}")
        assert rms < 2.5e-2 and mx < 4e-2, (F, height, rms, mx)


def test_total_velocity_independent_of_alpha(wall_box):
    """Three α: the total velocity of three forces changes only by the FE error.

    No-slip on every face; α = 0.6, 0.8, 1 × default.  Measured spread (rms
    relative, over α pairs): 2.1e-3, 3.9e-3, 5.8e-3 — the size of the Blake error.
    """
    op, h = wall_box
    rng = np.random.default_rng(3)
    y = np.array([[0.0, 0.0, 1.5], [0.5, 0.3, 1.2], [-0.4, 0.2, 2.0]])
    F = rng.normal(size=(3, 3))
    pts = _ball_points((0.0, 0.1, 1.6), 0.4, 1.0)
    pts = pts[np.min(np.linalg.norm(pts[:, None] - y[None], axis=2), axis=1) > 0.3]
    alpha0 = ggem.default_alpha(h)
    vel = [GGEMSolver(op, a).velocity(y, F, pts) for a in (0.6 * alpha0, 0.8 * alpha0, alpha0)]
    for a in range(3):
        for b in range(a):
            rms, _ = _rel_errors(vel[a], vel[b])
            print(f"alpha spread {a},{b}: rms {rms:.2e}")
            assert rms < 1.5e-2, (a, b, rms)
    # while the split itself moves: the local share changes by far more than that
    l1 = local_velocity(y, F, pts, 0.6 * alpha0)
    l2 = local_velocity(y, F, pts, alpha0)
    assert _rel_errors(l1, l2)[0] > 0.2


def test_no_slip_and_stresslet_decay(wall_box):
    """Total velocity vanishes on the wall; a force-free pair decays faster.

    On the plane z = 0 the total velocity is ``u_l + u_g`` with ``u_g = −u_l`` at
    the DOFs: between DOFs it is the P2 interpolation error of ``u_l``, measured
    4.5e-5 of the velocity 0.5 from the source.  A pair +F, −F at distance 0.4
    along F (stresslet, no net force or torque) parallel to the wall decays
    faster than a single force: at 0.8–1.8 from the sources (height 1.5, not yet
    the far field) the log-log slopes are −1.63 and −1.98, as Blake's.
    """
    op, h = wall_box
    solver = GGEMSolver(op, ggem.default_alpha(h))
    y1 = np.array([[0.0, 0.0, 1.5]])
    F1 = np.array([[1.0, 0.0, 0.0]])
    yp = np.array([[0.2, 0.0, 1.5], [-0.2, 0.0, 1.5]])
    Fp = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    rng = np.random.default_rng(5)
    wall = np.column_stack([rng.uniform(-1.5, 1.5, 100), rng.uniform(-1.5, 1.5, 100),
                            np.full(100, 1e-12)])
    u_near = np.linalg.norm(solver.velocity(y1, F1, y1 + [[0.0, 0.5, 0.0]]))
    u_wall = solver.velocity(y1, F1, wall)
    assert np.nanmax(np.abs(u_wall)) < 5e-4 * u_near
    # decay along y (perpendicular to F), in the plane of the sources
    dist = np.array([0.8, 1.2, 1.8])
    line = np.column_stack([np.zeros(3), dist, np.full(3, 1.5)])
    single = np.linalg.norm(solver.velocity(y1, F1, line), axis=1)
    pair = np.linalg.norm(solver.velocity(yp, Fp, line), axis=1)
    slope_single = np.polyfit(np.log(dist), np.log(single), 1)[0]
    slope_pair = np.polyfit(np.log(dist), np.log(pair), 1)[0]
    print("wall", np.nanmax(np.abs(u_wall)) / u_near, "slopes", slope_single, slope_pair)
    assert slope_pair < slope_single - 0.25, (slope_single, slope_pair)
    for ys, Fs, slope in ((y1, F1, slope_single), (yp, Fp, slope_pair)):
        ref = np.linalg.norm(blake_velocity(ys, Fs, line), axis=1)
        assert abs(np.polyfit(np.log(dist), np.log(ref), 1)[0] - slope) < 0.08
    # and both agree with Blake (no-slip far faces, 3.5 away: a few % there)
    for ys, Fs, u in ((y1, F1, single), (yp, Fp, pair)):
        ref = np.linalg.norm(blake_velocity(ys, Fs, line), axis=1)
        assert np.max(np.abs(u / ref - 1)) < 0.15, (u, ref)
