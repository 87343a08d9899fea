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
from capsort.solvers.elements import P2_EDGES, p2_shape, reference_barycentric, tet_quadrature
from capsort.solvers.ggem import (
    GGEMSolver,
    LocalAlpha,
    apply_global,
    apply_local,
    apply_oseen,
    blake_velocity,
    gaussian,
    global_kernel,
    local_kernel,
    local_velocity,
    median_edge_length,
    oseen_kernel,
    oseen_velocity,
)
from capsort.solvers.ggem.smoothed_force import SmoothedForceAssembler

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
    bary = reference_barycentric(xi)
    ours = p2_shape(bary)  # (nq, 10)
    for k in range(10):
        np.testing.assert_allclose(ours[:, k], sb.basis[k][0].value[0], atol=1e-14)
    # one edge table per point: the same values
    per_point = np.broadcast_to(P2_EDGES, (len(xi), 6, 2))
    np.testing.assert_array_equal(p2_shape(bary, per_point), ours)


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


def test_compiled_global_free_velocity_equals_the_numpy_kernel():
    """Σ_j G_g·F_j by the compiled loop equals the numpy kernel row by row, targets on a
    source (the finite limit), 1e-6 from one (the series) and far away included."""
    from capsort.solvers.ggem.kernels import _dense_sum, global_free_velocity

    rng = np.random.default_rng(11)
    y = rng.uniform(-1, 1, (30, 3))
    F = rng.normal(size=(30, 3))
    x = np.vstack([y[:3], y[3:6] + 1e-6, rng.uniform(-4, 4, (40, 3))])
    for alpha in (0.7, 3.0):
        ref = _dense_sum(y, F, x, lambda r, f, a=alpha: apply_global(r, f, a))
        np.testing.assert_allclose(global_free_velocity(y, F, x, alpha), ref, rtol=0,
                                   atol=1e-12 * np.abs(ref).max())


def test_nodal_density_equals_the_direct_sum_over_scattered_groups(p2_box):
    """The blocked compiled sum is the plain Σ_j F_j g(|x_k − y_j|) (cut at 4/α) at every
    node, for sources in one block and spread over eight (cells of 2 cut-offs = 4 in
    the box [−3, 3]³)."""
    alpha, mesh, basis = p2_box
    nodal = SmoothedForceAssembler(mesh, basis.element_dofs, basis.N, alpha)
    rng = np.random.default_rng(3)
    lo, hi = mesh.p.min(axis=1), mesh.p.max(axis=1)
    for spread in (0.2, 1.0):
        y = lo + (hi - lo) * (0.5 + spread * (rng.random((40, 3)) - 0.5))
        F = rng.standard_normal((40, 3))
        x = nodal.nodes
        r = np.linalg.norm(x[:, None, :] - y[None], axis=2)
        g = np.where(r <= nodal.cutoff, gaussian(r, alpha), 0.0)
        np.testing.assert_allclose(nodal.nodal_density(y, F), g @ F,
                                   rtol=0, atol=1e-12 * np.abs(g @ F).max())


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


def test_coarser_quadrature_for_the_smoothed_force(wall_box):
    """The global part from a coarser quadrature of the same smooth surface load.

    A traction smooth on a unit sphere 1.5 above the wall (the capsule's
    situation), as point forces on its degree-16 grid; the smoothed body force
    and the far wall data from the degree-8 grid instead (``coarse``, ``near``
    of :meth:`GGEMSolver.wall_data`, as :class:`SurfaceGGEM` does).  The smoothed
    density varies on the scale 1/α, so its quadrature is spectrally accurate:
    measured 9e-9 relative at degree 8 and 1e-6 at degree 6 (with a 1e-9 solver
    tolerance).  Tolerance 1e-5: the module's MINRES tolerance (1e-7) and 100× the
    degree-6 value;
    forgetting a part (images, the far wall data) or mixing forces gives O(1).
    """
    from capsort.geometry.surface import sphere

    op, h = wall_box
    solver = GGEMSolver(op, ggem.default_alpha(h))
    c = np.array(BALL[0])

    def point_forces(p):
        s = sphere(p, center=tuple(c))
        X, w = s.points(), s.weights().ravel()
        f = np.zeros_like(X)
        f[:, 2] = 1.0 + (X[:, 0] - c[0])
        f[:, 0] = 0.3 * (X[:, 1] - c[1])
        return X, f * w[:, None]

    fine, coarse = point_forces(16), point_forces(8)
    pts = _ball_points(c, 1.3, 1.45)

    def global_part(wall_data, load):
        return op.evaluate(solver.solve(load, wall_data).u, pts)[0]

    ref = global_part(solver.wall_data(*fine), solver.body_force(*fine))
    same = global_part(solver.wall_data(*fine, coarse=fine, near=4 * np.pi / 8),
                       solver.body_force(*fine))
    assert np.abs(same - ref).max() < 1e-9 * np.abs(ref).max()
    # an infinite reach: every DOF from the fine quadrature (the coarse one unused)
    wide = global_part(solver.wall_data(*fine, coarse=coarse, near=np.inf),
                       solver.body_force(*fine))
    assert np.abs(wide - ref).max() < 1e-9 * np.abs(ref).max()
    got = global_part(solver.wall_data(*fine, coarse=coarse, near=4 * np.pi / 8),
                      solver.body_force(*coarse))
    rms, mx = _rel_errors(got, ref)
    assert mx < 1e-5, (rms, mx)


def test_local_alpha_keeps_the_blake_error_where_the_mesh_coarsens(wall_box):
    """A force where the box's mesh is coarse: α from the ball is too sharp there.

    The source sits 2 above the wall in the box's coarse corner region (nominal
    size 1.0 against the ball's 0.35).  With the ball's α (α h = 1/√2 there)
    the Blake error is 5.3 % / 7.8 % rms (parallel / normal force); with
    :class:`LocalAlpha` (weight radius 1 for a point force) α falls to 0.57×
    and the error to 0.86 % / 1.2 %, the rule's level (the ball: 0.5 % /
    0.65 %, :func:`test_blake_parallel_and_normal`).  Tolerances: 2.5 % (as
    there) for the local α, and the fixed α must be at least twice worse, so
    the test fails if α does not follow the mesh.  At the ball's centre α is
    the ball's.
    """
    op, h = wall_box
    alpha0 = ggem.default_alpha(h)
    local = LocalAlpha(op.domain, alpha0, ggem.MESH_CUTOFF / alpha0, BALL[0], radius=1.0)
    assert local(BALL[0]) == pytest.approx((alpha0, ggem.MESH_CUTOFF / alpha0), rel=1e-12)
    y = np.array([[2.8, -2.8, 2.0]])
    alpha, cutoff = local(y[0])
    assert alpha < 0.7 * alpha0
    pts = _ball_points(y[0], 0.3, 0.95)
    for F in (np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 0.0, 1.0]])):
        exact = blake_velocity(y, F, pts)
        err = {}
        for a, c in ((alpha0, ggem.MESH_CUTOFF / alpha0), (alpha, cutoff)):
            u = GGEMSolver(op, a, c).velocity(
                y, F, pts, boundary_velocity=lambda x, F=F: blake_velocity(y, F, x))
            err[a] = _rel_errors(u, exact)[0]
        print(f"local alpha F={F[0]}: fixed {err[alpha0]:.2e}, local {err[alpha]:.2e}")
        assert err[alpha] < 2.5e-2 and err[alpha0] > 2.0 * err[alpha], (F, err)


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
    the far field) Blake's log-log slopes are −1.25 and −2.18; the FE-GGEM ones
    agree to 0.05 and the magnitudes to 3 %.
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
    # Blake's data on the far faces: the finite box would otherwise add its own
    # recirculation (slope −1.63 instead of −1.91 for the single force).
    def far1(x):
        return blake_velocity(y1, F1, x)

    def farp(x):
        return blake_velocity(yp, Fp, x)

    u_near = np.linalg.norm(solver.velocity(y1, F1, y1 + [[0.0, 0.5, 0.0]], boundary_velocity=far1))
    u_wall = solver.velocity(y1, F1, wall, boundary_velocity=far1)
    assert np.nanmax(np.abs(u_wall)) < 5e-4 * u_near
    # decay along F, in the plane of the sources (across F the single force's wall
    # field has a near-cancellation that makes slopes meaningless)
    dist = np.array([0.8, 1.2, 1.8])
    line = np.column_stack([dist, np.zeros(3), np.full(3, 1.5)])
    single = np.linalg.norm(solver.velocity(y1, F1, line, boundary_velocity=far1), axis=1)
    pair = np.linalg.norm(solver.velocity(yp, Fp, line, boundary_velocity=farp), axis=1)
    slope_single = np.polyfit(np.log(dist), np.log(single), 1)[0]
    slope_pair = np.polyfit(np.log(dist), np.log(pair), 1)[0]
    print("wall", np.nanmax(np.abs(u_wall)) / u_near, "slopes", slope_single, slope_pair)
    assert slope_pair < slope_single - 0.6, (slope_single, slope_pair)
    for ys, Fs, slope in ((y1, F1, slope_single), (yp, Fp, slope_pair)):
        ref = np.linalg.norm(blake_velocity(ys, Fs, line), axis=1)
        assert abs(np.polyfit(np.log(dist), np.log(ref), 1)[0] - slope) < 0.05
    for ys, Fs, u in ((y1, F1, single), (yp, Fp, pair)):
        ref = np.linalg.norm(blake_velocity(ys, Fs, line), axis=1)
        assert np.max(np.abs(u / ref - 1)) < 0.03, (u, ref)


# ------------------------------------------------------- slow validation
@pytest.mark.slow
def test_blake_error_decreases_under_refinement():
    """Blake error at fixed α on three meshes (nominal 0.5, 0.35, 0.25).

    α is the default of the coarsest mesh (α h = 1/√2 there), so refining lowers
    α h.  (At *fixed α h* the error is roughly scale invariant — the benchmark
    table shows both.)  Asserted: the error falls monotonically and by at least
    a factor 2 from the coarsest to the finest mesh.
    """
    from capsort.geometry.box import build_box
    from capsort.solvers.stokes import StokesOperator

    y = np.array([[0.0, 0.0, 1.5]])
    F = np.array([[1.0, 0.0, 0.0]])
    pts = _ball_points(y[0], 0.3, 1.4)
    errs = []
    alpha = None
    for h_nom in (0.5, 0.35, 0.25):
        mesh = build_box(BOX_LOWER, BOX_UPPER, h=1.0, refine_ball=(BALL[0], BALL[1], h_nom))
        op = StokesOperator(mesh, method="minres", rtol=1e-7)
        h = median_edge_length(mesh.points, mesh.tets, BALL[0], 2.0)
        alpha = ggem.default_alpha(h) if alpha is None else alpha
        u = GGEMSolver(op, alpha).velocity(
            y, F, pts, boundary_velocity=lambda x: blake_velocity(y, F, x))
        errs.append(_rel_errors(u, blake_velocity(y, F, pts))[0])
        print(f"refinement h_nom={h_nom} h={h:.3f} n_u={op.n_u} rms {errs[-1]:.2e}")
    assert errs[0] > errs[1] > errs[2] and errs[2] < 0.5 * errs[0], errs


def liron_mochon_far_field(F, height, gap, points, mu=1.0):
    """Far field of a force parallel to two plates ``z = 0, gap`` (Liron & Mochon 1976).

    ``u = 3 h (H − h) z (H − z) / (2π μ H³) · (2 ρ̂ρ̂ − I)·F / ρ²`` — a Hele-Shaw
    source dipole with the Poiseuille profile across the gap.  Derivation: the
    reciprocal theorem with a Hele-Shaw point source of flux ``Q`` at ``X``
    (velocity ``Q/(2πR) · 6 z(H−z)/H³`` radially) gives the far pressure
    ``p = 3 h (H − h) (F·ρ) / (π H³ ρ²)``; lubrication then gives
    ``u = −z(H−z)∇p/(2μ)``.
    """
    rho = points[:, :2]
    r = np.linalg.norm(rho, axis=1)
    rhat = rho / r[:, None]
    f = np.asarray(F, dtype=float)[:2]
    z = points[:, 2]
    amp = 3 * height * (gap - height) * z * (gap - z) / (2 * np.pi * mu * gap**3)
    u2 = (2 * rhat * (rhat @ f)[:, None] - f) / r[:, None] ** 2
    return np.column_stack([amp[:, None] * u2, np.zeros(len(points))])


@pytest.mark.slow
def test_two_plates_far_field():
    """Force parallel to two plates (gap 1) at heights 0.5 and 0.25.

    The closed box (side walls at ±10) adds to the dipole field a nearly uniform
    image flow along F; the difference ``u_x(ρ, 0) − u_x(0, ρ)`` (along F minus
    across it, mid-gap) cancels that uniform part and equals ``2A/ρ²``.  Asserted:
    log-log slope −2 ± 0.15 over ρ = 2–4, amplitude within 5 % of Liron & Mochon,
    and the ratio of the amplitudes at the two heights equal to the ``h(H−h)``
    ratio 0.75 within 2 %.  Measured: slopes −1.953 / −1.954, amplitudes 0.994 /
    0.996 × the formula, ratio 0.7518.
    """
    from capsort.geometry.box import build_box
    from capsort.solvers.stokes import StokesOperator

    gap = 1.0
    mesh = build_box((-10.0, -10.0, 0.0), (10.0, 10.0, gap), h=0.6,
                     refine_ball=((0.0, 0.0, 0.5), 4.5, 0.25))
    op = StokesOperator(mesh, method="minres", rtol=1e-7)
    h = median_edge_length(mesh.points, mesh.tets, (0.0, 0.0, 0.5), 2.0)
    solver = GGEMSolver(op, ggem.default_alpha(h))
    rho = np.array([2.0, 2.5, 3.0, 3.5, 4.0])
    along = np.column_stack([rho, np.zeros(5), np.full(5, gap / 2)])
    across = np.column_stack([np.zeros(5), rho, np.full(5, gap / 2)])
    F = np.array([[1.0, 0.0, 0.0]])
    amps = []
    for height in (0.5, 0.25):
        y = np.array([[0.0, 0.0, height]])
        u = solver.velocity(y, F, np.vstack([along, across]))
        diff = u[:5, 0] - u[5:, 0]
        ref = liron_mochon_far_field(F[0], height, gap, along)[:, 0] - \
            liron_mochon_far_field(F[0], height, gap, across)[:, 0]
        slope = np.polyfit(np.log(rho), np.log(diff), 1)[0]
        amp = np.mean(diff * rho**2) / 2
        amps.append(amp)
        print(f"two plates h={height}: slope {slope:.3f}, amplitude {amp:.4e} vs "
              f"{np.mean(ref * rho**2) / 2:.4e}")
        assert abs(slope + 2) < 0.15
        assert abs(np.mean(diff * rho**2) / np.mean(ref * rho**2) - 1) < 0.05
    assert abs(amps[1] / amps[0] / 0.75 - 1) < 0.02, amps


def test_z_periodic_images_make_the_field_translation_invariant():
    """In a z-periodic channel a force near the seam acts across it.

    The same force at z = 2.75 and at z = 1.25 (period 3) must give the same field
    up to the shift (mesh not translation invariant: the difference is the
    discretisation error, measured 5.9e-3 rms relative, 7.2e-3 max); with the
    ±period images of the local sum and of the smoothed force switched off the
    same comparison gives 0.185 rms (checked by hand).
    """
    from capsort.geometry.box import mesh_box_model
    from capsort.solvers.stokes import StokesOperator

    groups = {"x-": "wall", "x+": "wall", "y-": "wall", "y+": "wall", "z-": None, "z+": None}
    mesh = mesh_box_model((-2.0, -2.0, 0.0), (2.0, 2.0, 3.0), h=0.4, face_groups=groups,
                          params={"builder": "test-periodic"}, z_periodic=True)
    op = StokesOperator(mesh, method="minres", rtol=1e-7)
    solver = GGEMSolver(op, ggem.default_alpha(median_edge_length(mesh.points, mesh.tets)))
    F = np.array([[0.3, 0.5, 1.0]])
    pts = _ball_points((0.0, 0.0, 0.0), 0.3, 1.2, n=100)  # straddles the seam z = 0 = 3
    pts[:, 2] = np.mod(pts[:, 2], 3.0)
    y_seam = np.array([[0.1, 0.0, 2.75]])
    u_seam = solver.velocity(y_seam, F, pts)
    u_mid = solver.velocity(y_seam - [0.0, 0.0, 1.5], F, pts - [0.0, 0.0, 1.5])
    rms, mx = _rel_errors(u_seam, u_mid)
    print(f"periodic shift: rms {rms:.2e} max {mx:.2e}")
    assert rms < 2e-2 and mx < 3e-2, (rms, mx)


def test_z_periodic_split_does_not_depend_on_a_cutoff_beyond_the_period():
    """The split is exact for any α, also when the cut-off spans several periods.

    In the periodic channel above (period 3) a force's velocity with the edge
    rule's α (cut-off 4/α ≈ 2.2) and with α = 0.3 (cut-off 13, four periods)
    must agree to the discretisation error (the translation test above: 5.9e-3
    rms): measured 5.3e-3 rms relative, 9.1e-3 max, within twice that.  With the
    one period copy each way the code had before, the second missed the pairs
    more than a period apart: 2.3e-2 rms, 2.6e-2 max (checked by reverting).
    """
    from capsort.geometry.box import mesh_box_model
    from capsort.solvers.stokes import StokesOperator

    groups = {"x-": "wall", "x+": "wall", "y-": "wall", "y+": "wall", "z-": None, "z+": None}
    mesh = mesh_box_model((-2.0, -2.0, 0.0), (2.0, 2.0, 3.0), h=0.4, face_groups=groups,
                          params={"builder": "test-periodic"}, z_periodic=True)
    op = StokesOperator(mesh, method="minres", rtol=1e-8)
    sharp = GGEMSolver(op, ggem.default_alpha(median_edge_length(mesh.points, mesh.tets)))
    broad = GGEMSolver(op, 0.3)
    assert broad.cutoff > 4.0 * 3.0
    F = np.array([[0.3, 0.5, 1.0]])
    y = np.array([[0.1, 0.0, 2.75]])
    pts = _ball_points((0.0, 0.0, 1.5), 0.4, 1.5, n=100)
    rms, mx = _rel_errors(broad.velocity(y, F, pts), sharp.velocity(y, F, pts))
    print(f"periodic, cut-off beyond the period: rms {rms:.2e} max {mx:.2e}")
    assert rms < 1e-2 and mx < 2e-2, (rms, mx)


def test_wall_images_are_refused_on_a_periodic_mesh():
    """The images' unscreened part is not summed over the period: not silently wrong."""
    from capsort.geometry.box import mesh_box_model
    from capsort.geometry.distance import BoundaryDistance, smooth_patches
    from capsort.solvers.ggem.walls import WallImages
    from capsort.solvers.stokes import StokesOperator

    groups = {"x-": "wall", "x+": "wall", "y-": "wall", "y+": "wall", "z-": None, "z+": None}
    mesh = mesh_box_model((-2.0, -2.0, 0.0), (2.0, 2.0, 3.0), h=0.4, face_groups=groups,
                          params={"builder": "test-periodic"}, z_periodic=True)
    op = StokesOperator(mesh, method="minres", rtol=1e-8)
    images = WallImages([BoundaryDistance(mesh, "wall", triangles=t)
                         for t in smooth_patches(mesh)], h_max=1.0)
    with pytest.raises(ValueError, match="periodic"):
        GGEMSolver(op, 1.0, images=images)


def test_warm_start_reuses_previous_solution(wall_box):
    """A repeated call starts MINRES from the last solution: (almost) no iterations."""
    op, h = wall_box
    solver = GGEMSolver(op, ggem.default_alpha(h))
    y = np.array([[0.2, 0.1, 1.4]])
    F = np.array([[0.0, 1.0, 0.5]])
    load, bc = solver.body_force(y, F), solver.wall_data(y, F)
    first = solver.solve(load, bc)
    second = solver.solve(load, bc)
    assert first.iterations > 20
    assert second.iterations <= 2
    np.testing.assert_allclose(second.u, first.u, atol=1e-6 * np.abs(first.u).max())
