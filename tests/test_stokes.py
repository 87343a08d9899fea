"""Finite-element Stokes backend: exact solutions, convergence, periodicity, solvers, location.

Tolerances: problems whose exact solution lies in the Taylor–Hood space (quadratic
velocity, linear pressure) must be reproduced to solver tolerance (rtol 1e-8 on
the residual -> ~1e-9 on the field; we allow 1e-7).  Others are held to the
discretisation errors measured in the convergence study (test_duct_convergence
and the benchmark), with a factor ~1.5-2 of margin.
"""

import numpy as np
import pytest
from skfem import Functional, LinearForm

from capsort.geometry.mesh import DomainMesh
from capsort.solvers.duct_profile import (
    plane_poiseuille_profile,
    rectangular_duct_mean_over_max,
    rectangular_duct_profile,
)
from capsort.solvers.flow import undisturbed_flow, write_flow_vtu
from capsort.solvers.locate import PointLocator
from capsort.solvers.stokes import StokesOperator, linear

builders = pytest.importorskip("capsort.geometry.builders",
                               reason="capsort.geometry.builders (gmsh meshes) not available")


# ----------------------------------------------------------------- helpers
def all_dirichlet(mesh: DomainMesh) -> DomainMesh:
    """Same mesh with the outlet moved into the Dirichlet ``inlet`` group."""
    b = dict(mesh.boundaries)
    b["inlet"] = np.concatenate([b["inlet"], b["outlet"]])
    b["outlet"] = np.zeros((0, 3), dtype=np.int64)
    return DomainMesh(mesh.points, mesh.tets, b, mesh.periodic, mesh.period, mesh.params)


def duct_exact(x):
    """Fully developed 8 x 4 duct flow (mean velocity 1) at points (3, ...)."""
    return np.stack([rectangular_duct_profile(x[1], x[2]), 0 * x[0], 0 * x[0]])


def rel_l2_error(op, u, exact):
    """sqrt(int |u_h - u|^2 / int |u|^2) with op's quadrature (order 4)."""

    @Functional
    def err(w):
        ex = exact(w.x)
        return sum((w["u"][i] - ex[i]) ** 2 for i in range(3))

    @Functional
    def ref(w):
        ex = exact(w.x)
        return sum(ex[i] ** 2 for i in range(3))

    uh = op.basis_u.interpolate(u)
    return float(np.sqrt(err.assemble(op.basis_u, u=uh) / ref.assemble(op.basis_u)))


def dirichlet_from(op, exact):
    return op.interpolate(exact)


def face_flux(op, u, name):
    """Outward flux int u.n over one boundary group."""
    from skfem import FacetBasis

    fb = FacetBasis(op.mesh, op.basis_u.elem, facets=op.mesh.boundaries[name])

    @Functional
    def flux(w):
        return sum(w["u"][i] * w.n[i] for i in range(3))

    return float(flux.assemble(fb, u=fb.interpolate(u)))


# ------------------------------------------------------------ convergence
def test_duct_convergence():
    """8 x 4 duct piece, exact profile on every face: L2 error -> 0 at ~h^3.

    Measured (gmsh, length 2; rel. L2 error, local rate against N^(-1/3), N the
    velocity DOFs): h = 1.0: 2.69e-3; 0.75: 1.32e-3 (3.1); 0.6: 8.3e-4 (2.4);
    0.5: 5.8e-4 (2.7); 0.35: 2.1e-4 (3.1); 0.25: 8.6e-5 (3.0).  The fit over the
    three meshes used here gives ~2.6; we require > 2 and the default h = 0.6
    below 1e-3.
    """
    hs = (1.0, 0.75, 0.6)
    errs, ndofs = [], []
    for h in hs:
        op = StokesOperator(all_dirichlet(builders.build_duct(length=2.0, h=h)), method="direct")
        g = dirichlet_from(op, duct_exact)
        sol = op.solve(dirichlet=g)
        assert sol.residual < 1e-10
        errs.append(rel_l2_error(op, sol.u, duct_exact))
        ndofs.append(op.n_u)
    rate = -3 * np.polyfit(np.log(ndofs), np.log(errs), 1)[0]
    assert np.all(np.diff(errs) < 0)
    assert rate > 2.0, (errs, rate)
    assert errs[-1] < 1e-3  # the duct builder's default h = 0.6


@pytest.mark.slow
def test_duct_convergence_asymptotic():
    hs = (0.5, 0.35)
    errs = []
    for h in hs:
        op = StokesOperator(all_dirichlet(builders.build_duct(length=2.0, h=h)))
        sol = op.solve(dirichlet=dirichlet_from(op, duct_exact))
        errs.append(rel_l2_error(op, sol.u, duct_exact))
    rate = np.log(errs[0] / errs[1]) / np.log(hs[0] / hs[1])
    assert rate > 2.6, (errs, rate)


def test_fe_mean_over_max():
    """u_mean / u_max of the FE duct flow approaches 0.502059 (discretisation error ~1e-3)."""
    op = StokesOperator(all_dirichlet(builders.build_duct(length=2.0, h=0.6)), method="direct")
    sol = op.solve(dirichlet=dirichlet_from(op, duct_exact))
    g, w = np.polynomial.legendre.leggauss(24)
    y, z = np.meshgrid(4 * g * (1 - 1e-9), 2 * g * (1 - 1e-9), indexing="ij")
    pts = np.stack([np.zeros(y.size), y.ravel(), z.ravel()], axis=1)
    vals, inside = op.evaluate(sol.u, pts)
    assert inside.all()
    mean = float((np.outer(w, w).ravel() * vals[:, 0]).sum() / 4)
    umax = op.evaluate(sol.u, np.zeros((1, 3)))[0][0, 0]
    assert mean / umax == pytest.approx(rectangular_duct_mean_over_max(8, 4), abs=2e-3)


# ----------------------------------------------------------------- outlet
def _x_profile_error(op, sol, x_from):
    err = np.abs(sol.u - op.interpolate(duct_exact))
    return float(err[op.dof_points[0] >= x_from].max())


def test_outlet_do_nothing_keeps_profile():
    """Gradient form: (-pI + mu grad u) n = 0 is satisfied by duct flow, so the
    outlet profile matches the analytic one to the discretisation error of the
    inlet region (no spurious change)."""
    mesh = builders.build_duct(length=6.0, h=0.8)
    op = StokesOperator(mesh, viscous_form="gradient")
    sol = undisturbed_flow(op, use_cache=False).solution
    err_in = float(np.abs(sol.u - op.interpolate(duct_exact))[op.dof_points[0] < -1].max())
    err_out = _x_profile_error(op, sol, 2.0)
    assert err_out < 2.0 * err_in + 1e-3, (err_in, err_out)
    assert err_out < 0.02  # of u_max ~ 2


def test_outlet_zero_traction_adjusts_only_near_outlet():
    """Symmetric form: zero traction is *not* satisfied by duct flow (the shear
    mu du/dy acts on the outlet plane), so the flow adjusts near the outlet and
    the change decays into the duct within about one height.  Measured on the
    default duct (length 16, h = 0.6): max |u - u_exact| per unit length going
    upstream from the outlet 0.15, 0.073, 0.039, 0.018, then the discretisation
    level ~7e-3 (gradient form: ~5e-3 everywhere, outlet included)."""
    mesh = builders.build_duct(length=8.0, h=0.8)
    op = StokesOperator(mesh)
    sol = undisturbed_flow(op, use_cache=False).solution
    at_outlet = _x_profile_error(op, sol, 3.5)
    far = float(np.abs(sol.u - op.interpolate(duct_exact))[op.dof_points[0] < -1].max())
    assert at_outlet > 0.1  # the physics of zero traction, not a bug
    assert far < 0.02


# --------------------------------------------------------------- periodic
def test_periodic_plane_poiseuille():
    """z-periodic channel: plane Poiseuille (quadratic, in P2) everywhere, and
    periodic copies carry equal values."""
    mesh = builders.build_duct(length=4.0, h=0.7, z_periodic=True)
    op = StokesOperator(mesh, viscous_form="gradient")
    assert op.periodic
    sol = undisturbed_flow(op, use_cache=False).solution
    exact = plane_poiseuille_profile(op.dof_points[1]) * (op.dof_component == 0)
    assert np.abs(sol.u - exact).max() < 1e-7
    # P maps every DOF to a master at the same (x, y), z shifted by 0 or the period
    full = np.arange(op.n_u)
    master = op.periodic_map.master[full]
    d = op.dof_points[:, full] - op.dof_points[:, master]
    assert np.allclose(d[:2], 0) and np.all(np.isclose(d[2], 0) | np.isclose(d[2], 4.0))
    assert np.all(op.dof_component[master] == op.dof_component)
    assert np.isclose(d[2], 4.0).sum() > 0
    assert np.array_equal(sol.u, sol.u[master])


def test_periodic_evaluation_wraps_z():
    """On a z-periodic mesh a point and its translates by multiples of the period
    give the same velocity; ``DomainMesh.wrap_periodic`` maps z into the period."""
    mesh = builders.build_duct(length=4.0, h=1.0, z_periodic=True)
    op = StokesOperator(mesh, method="direct")
    z0, period = float(mesh.points[:, 2].min()), float(mesh.period)

    def field(x):  # smooth and z-periodic, so the P2 interpolant is periodic too
        c = np.cos(2 * np.pi * x[2] / period)
        return np.stack([c * (16 - x[1] ** 2), x[0] * c, np.sin(2 * np.pi * x[2] / period)])

    u = op.interpolate(field)
    rng = np.random.default_rng(4)
    pts = rng.uniform([-2, -4, z0], [2, 4, z0 + period], size=(300, 3)) * [0.999, 0.999, 1]
    ref, inside = op.evaluate(u, pts)
    assert inside.all()
    for k in (-2, -1, 1, 3):
        shifted = pts + [0.0, 0.0, k * period]
        wrapped = mesh.wrap_periodic(shifted)
        assert np.all((wrapped[:, 2] >= z0) & (wrapped[:, 2] <= z0 + period))
        assert np.abs(wrapped - pts).max() < 1e-12 * (1 + abs(k)) * period
        vals, ok = op.evaluate(u, shifted)
        assert ok.all() and np.abs(vals - ref).max() < 1e-10
    flat = builders.build_duct(length=4.0, h=1.0)
    assert flat.wrap_periodic(pts) is pts  # not periodic: unchanged


def test_periodic_symmetric_form_all_dirichlet():
    """Symmetric form with the outlet also Dirichlet: exact plane Poiseuille."""
    mesh = all_dirichlet(builders.build_duct(length=3.0, h=0.8, z_periodic=True))
    op = StokesOperator(mesh)

    def exact(x):
        return np.stack([plane_poiseuille_profile(x[1]), 0 * x[0], 0 * x[0]])

    sol = op.solve(dirichlet=op.interpolate(exact))
    assert np.abs(sol.u - op.interpolate(exact)).max() < 1e-7


def test_periodic_body_force_drives_poiseuille():
    """A uniform body force f = (G, 0, 0) between walls, periodic in z, no inlet
    flow imposed at the walls only: with the outlet and inlet Dirichlet at the
    exact profile, the pressure stays constant (checks the folded load)."""
    mesh = all_dirichlet(builders.build_duct(length=3.0, h=0.8, z_periodic=True))
    op = StokesOperator(mesh)
    G = 3.0 / 16.0  # -mu u" = G for u = 1.5 (1 - (y/4)^2)

    @LinearForm
    def force(v, w):
        return G * v[0]

    load = force.assemble(op.basis_u)

    def exact(x):
        return np.stack([plane_poiseuille_profile(x[1]), 0 * x[0], 0 * x[0]])

    sol = op.solve(load=load, dirichlet=op.interpolate(exact))
    assert np.abs(sol.u - op.interpolate(exact)).max() < 1e-7
    assert np.ptp(sol.p) < 1e-6


# ---------------------------------------------------------- all-Dirichlet box
@pytest.mark.parametrize("grad_div", [0.0, 10.0])
def test_box_polynomial_flow_with_body_force(grad_div):
    """u = (y^2, z^2, x^2), p = x + 2y - z, f = -mu lap u + grad p = (-1, 0, -3):
    in the Taylor–Hood space, so exact; pressure mean fixed to zero.  With a grad-div
    term too: it vanishes on a solenoidal field (a wrong index in it, e.g. the
    transpose of the strain coupling, would not)."""
    mesh = builders.build_box([-1, -1, -1], [1, 1, 1], h=0.7)
    op = StokesOperator(mesh, grad_div=grad_div)
    assert op.pressure_nullspace

    def exact(x):
        return np.stack([x[1] ** 2, x[2] ** 2, x[0] ** 2])

    @LinearForm
    def force(v, w):
        return -1.0 * v[0] - 3.0 * v[2]

    sol = op.solve(load=force.assemble(op.basis_u), dirichlet=op.interpolate(exact))
    assert np.abs(sol.u - op.interpolate(exact)).max() < 1e-7
    x = op.mesh.p
    p_exact = x[0] + 2 * x[1] - x[2]
    p_exact -= p_exact.mean()  # box symmetric: nodal mean ~ integral mean
    assert np.abs(sol.p - sol.p.mean() - p_exact).max() < 1e-6
    # the bordered system enforces int p = 0 exactly
    assert abs((op.M_p @ sol.p).sum()) < 1e-10 * (op.M_p @ np.abs(sol.p)).sum()


def stokeslet(x, x0=(2.5, 0.3, -0.2), f=(0.3, -1.0, 0.5)):
    """Oseen tensor velocity (mu = 1) of a point force outside the box."""
    r = x - np.asarray(x0, dtype=float).reshape(3, *([1] * (x.ndim - 1)))
    f = np.asarray(f, dtype=float).reshape(3, *([1] * (x.ndim - 1)))
    rn = np.sqrt((r**2).sum(axis=0))
    return (f / rn + r * (r * f).sum(axis=0) / rn**3) / (8 * np.pi)


def test_box_stokeslet():
    """Exact Stokeslet boundary data on an all-Dirichlet box, converging like P2."""
    errs = []
    for h in (0.5, 0.35):
        op = StokesOperator(builders.build_box([-1, -1, -1], [1, 1, 1], h=h))
        sol = op.solve(dirichlet=op.interpolate(stokeslet))
        errs.append(rel_l2_error(op, sol.u, stokeslet))
    # measured 1.37e-3 and 4.4e-4 (ratio 3.1, i.e. rate ~3.2 in h)
    assert errs[1] < 6e-4
    assert errs[0] / errs[1] > (0.5 / 0.35) ** 2


def test_grad_div_shrinks_the_pointwise_divergence():
    """The Stokeslet on the h = 0.5 box with a grad-div term γ = 10: the L2 norm of
    div u_h (P2 gradients at the quadrature points) falls, but only by 17 % (measured
    6.8e-4 -> 5.6e-4), and the velocity error rises by 35 % (1.37e-3 -> 1.84e-3): the
    trade-off for which it is off by default (P2–P1 on unstructured tetrahedra has few
    pointwise-solenoidal fields).  Bounds: the divergence below 0.9× and the error
    below 2× the plain one's.  A sign or index error in the term fails the first."""
    mesh = builders.build_box([-1, -1, -1], [1, 1, 1], h=0.5)
    out = {}
    for gamma in (0.0, 10.0):
        op = StokesOperator(mesh, grad_div=gamma)
        sol = op.solve(dirichlet=op.interpolate(stokeslet))
        div = op.basis_u.interpolate(sol.u).grad
        div = div[0, 0] + div[1, 1] + div[2, 2]
        out[gamma] = (float(np.sqrt(np.sum(div**2 * op.basis_u.dx))),
                      rel_l2_error(op, sol.u, stokeslet))
    assert out[10.0][0] < 0.9 * out[0.0][0]
    assert out[10.0][1] < 2.0 * out[0.0][1]


# ----------------------------------------------------------------- solvers
@pytest.fixture(scope="module")
def duct_ops():
    mesh = builders.build_duct(length=4.0, h=0.8)
    return (StokesOperator(mesh, method="minres", rtol=1e-9),
            StokesOperator(mesh, method="direct"))


def test_minres_matches_direct_and_true_residual(duct_ops):
    it, direct = duct_ops
    f_it = undisturbed_flow(it, use_cache=False).solution
    f_d = undisturbed_flow(direct, use_cache=False).solution
    assert f_it.residual <= 1e-9
    rhs_check = np.linalg.norm(f_it.u - f_d.u) / np.linalg.norm(f_d.u)
    # residual 1e-9 with condition number ~1e4 of the velocity part: 1e-5 margin
    assert rhs_check < 1e-6
    assert f_d.residual < 1e-12


def test_minres_with_single_level_amg():
    """A velocity block below AMG's coarse size (a one-level hierarchy) works too."""
    mesh = builders.build_box([-1, -1, -1], [1, 1, 1], h=0.6)
    it = StokesOperator(mesh, method="minres")
    assert len(it._amg.levels) == 1
    direct = StokesOperator(mesh, method="direct")

    def exact(x):
        return np.stack([x[1] ** 2, x[2] ** 2, x[0] ** 2])

    a = it.solve(dirichlet=it.interpolate(exact))
    b = direct.solve(dirichlet=direct.interpolate(exact))
    assert a.method == "minres" and a.residual <= it.rtol
    assert np.abs(a.u - b.u).max() < 1e-6


def test_superlu_backend_matches(duct_ops, monkeypatch):
    """The SuperLU fallback (no pypardiso) gives the same solution."""
    _, direct = duct_ops
    monkeypatch.setattr(linear, "have_pardiso", lambda: False)
    op = StokesOperator(direct.domain, method="direct")
    assert op.direct_backend == "superlu"
    assert op.factorise().nnz > op.n_free
    a = undisturbed_flow(op, use_cache=False).solution
    b = undisturbed_flow(direct, use_cache=False).solution
    assert a.residual < 1e-12
    assert np.linalg.norm(a.u - b.u) < 1e-10 * np.linalg.norm(b.u)


@pytest.mark.skipif(not linear.have_pardiso(), reason="pypardiso not installed")
def test_pardiso_back_substitution_matches_pypardiso(duct_ops):
    """The factor's own phase-33 call equals pypardiso's solve, for one and several
    right-hand sides, and solves K x = b to round-off."""
    _, direct = duct_ops
    lu = direct.factorise()
    assert lu._direct
    rng = np.random.default_rng(3)
    b = rng.standard_normal((direct.K.shape[0], 2))
    x = lu.solve(b)
    reference = lu._solver.solve(lu.U, b)
    assert np.abs(x - reference).max() <= 1e-12 * np.abs(reference).max()
    assert np.abs(lu.solve(b[:, 0]) - x[:, 0]).max() <= 1e-12 * np.abs(x).max()
    r = b - direct.K @ x
    assert np.linalg.norm(r) < 1e-10 * np.linalg.norm(b)


def test_warm_start_fewer_iterations(duct_ops):
    it, _ = duct_ops
    from capsort.solvers.flow import inlet_dirichlet, inlet_geometry

    g = inlet_dirichlet(it, inlet_geometry(it))
    cold = it.solve(dirichlet=g)

    @LinearForm
    def bump(v, w):
        r2 = (w.x[0] - 0.5) ** 2 + w.x[1] ** 2 + w.x[2] ** 2
        return 1e-3 * np.exp(-4 * r2) * v[1]

    load = bump.assemble(it.basis_u)
    warm = it.solve(load=load, dirichlet=g, x0=cold)
    again_cold = it.solve(load=load, dirichlet=g)
    assert warm.residual <= it.rtol and again_cold.residual <= it.rtol
    assert warm.iterations < 0.8 * again_cold.iterations, (warm.iterations, again_cold.iterations)
    assert np.linalg.norm(warm.u - again_cold.u) < 1e-6 * np.linalg.norm(cold.u)


# -------------------------------------------------------------- locate/eval
def test_locator_in_and_out():
    mesh = builders.build_duct(length=4.0, h=0.8)
    loc = PointLocator(mesh.points, mesh.tets)
    rng = np.random.default_rng(1)
    inside_pts = rng.uniform([-2, -4, -2], [2, 4, 2], size=(3000, 3)) * 0.999
    outside_pts = np.concatenate([
        rng.uniform([-2, 4.001, -2], [2, 5, 2], size=(500, 3)),
        rng.uniform([2.01, -4, -2], [3, 4, 2], size=(500, 3)),
        rng.uniform(-50, 50, size=(200, 3)) + [0, 0, 60],
    ])
    cells, bary, inside = loc.locate(np.concatenate([inside_pts, outside_pts]))
    assert inside[:3000].all() and not inside[3000:].any()
    assert np.all(cells[3000:] == -1) and np.isnan(bary[3000:]).all()
    # barycentric coordinates reproduce the points
    x = np.einsum("nk,nkj->nj", bary[:3000], mesh.points[mesh.tets[cells[:3000]]])
    assert np.abs(x - inside_pts).max() < 1e-12
    assert (bary[:3000] >= -1e-9).all()


def test_p2_evaluation_exact_for_quadratics():
    mesh = builders.build_duct(length=4.0, h=0.8)
    op = StokesOperator(mesh, method="direct")

    def quad(x):
        return np.stack([x[0] ** 2 - x[1] * x[2], 3 * x[1] * x[0] + x[2], 1 + x[2] ** 2 - x[0]])

    u = op.interpolate(quad)
    rng = np.random.default_rng(2)
    pts = rng.uniform([-2, -4, -2], [2, 4, 2], size=(2000, 3))
    pts = np.concatenate([pts, [[0.0, 5.0, 0.0], [10.0, 0.0, 0.0]]])
    vals, inside = op.evaluate(u, pts)
    assert inside[:2000].all() and not inside[2000:].any()
    assert np.abs(vals[:2000] - quad(pts[:2000].T).T).max() < 1e-11
    assert np.isnan(vals[2000:]).all()


# ------------------------------------------------------------------ device
@pytest.fixture(scope="module")
def device_flow():
    build_device = getattr(builders, "build_device", None)
    if build_device is None:
        pytest.skip("capsort.geometry.builders.build_device not available yet")
    mesh = build_device(h_max=1.2, h_min=0.6, inlet_length=6.0, diffuser_length=6.0)
    op = StokesOperator(mesh, method="minres", rtol=1e-9)
    return op, undisturbed_flow(op, use_cache=False)


def test_device_flux_and_divergence(device_flow):
    op, flow = device_flow
    q_in = -face_flux(op, flow.u, "inlet")
    q_out = face_flux(op, flow.u, "outlet")
    assert q_in == pytest.approx(32.0, rel=5e-3)  # mean 1 over 8 x 4, P2 interpolant of the series
    # discrete mass conservation: int div u_h q = 0 for q = 1 in P1 -> solver tolerance
    assert abs(q_out - q_in) < 1e-6 * q_in
    assert abs(face_flux(op, flow.u, "wall")) < 1e-12 * q_in

    @Functional
    def div2(w):
        return (w["u"].grad[0, 0] + w["u"].grad[1, 1] + w["u"].grad[2, 2]) ** 2

    @Functional
    def grad2(w):
        return (w["u"].grad ** 2).sum(axis=(0, 1))

    uh = op.basis_u.interpolate(flow.u)
    ratio = np.sqrt(div2.assemble(op.basis_u, u=uh) / grad2.assemble(op.basis_u, u=uh))
    # Taylor–Hood is only weakly divergence free: ||div u_h|| / ||grad u_h|| is a
    # discretisation error, measured 0.084 at this coarse mesh (h_min 0.6).
    assert ratio < 0.12, ratio


def test_device_mirror_symmetry(device_flow):
    op, flow = device_flow
    rng = np.random.default_rng(3)
    pts = rng.uniform([-6, -4, -2], [6, 4, 2], size=(3000, 3))
    mirrored = pts * [1, -1, 1]
    a, ia = op.evaluate(flow.u, pts)
    b, ib = op.evaluate(flow.u, mirrored)
    ok = ia & ib
    assert ok.sum() > 1000
    diff = np.abs(a[ok] - b[ok] * [1, -1, 1]).max()
    # The device mesh is built as the mirror image of its half y >= 0, so the
    # discrete problem is exactly symmetric and the solution is symmetric to the
    # solver tolerance (true residual 1e-9): allow 1e-6 of u_max.
    assert diff < 1e-6 * np.nanmax(np.abs(a))


# ------------------------------------------------------------- cache & vtu
def test_flow_cache_and_vtu(tmp_path, monkeypatch):
    import meshio

    monkeypatch.setenv("CAPSORT_CACHE", str(tmp_path / "cache"))
    mesh = builders.build_duct(length=3.0, h=1.0)
    op = StokesOperator(mesh, viscous_form="gradient")  # duct flow exact up to h
    first = undisturbed_flow(op)
    second = undisturbed_flow(op)
    assert second.solution.method == "cache"
    assert np.array_equal(first.u, second.u)
    other = undisturbed_flow(op, mean_velocity=2.0)
    assert other.solution.method != "cache"
    assert np.allclose(other.u, 2 * first.u, atol=1e-7)
    write_flow_vtu(tmp_path / "flow.vtu", op, first)
    m = meshio.read(tmp_path / "flow.vtu")
    assert m.point_data["velocity"].shape == (mesh.n_points, 3)
    v0 = m.point_data["velocity"]
    ref = duct_exact(m.points.T).T
    assert np.abs(v0 - ref).max() < 0.1 * ref.max()
