"""The near-wall part of the GGEM split: Blake images about the walls (DESIGN §9).

Exact references: Blake's solution for a Stokeslet above a no-slip plane (the
image system written with the Oseen tensor must reproduce
``capsort.solvers.ggem.blake_velocity`` to round-off); and the hybrid solver
with images against Blake for a point force at heights 0.02–1.5 above a wall,
where the plain split fails (DESIGN §9 table: 3 % at d = 0.4, 38 % at 0.1,
beyond 100 % at 0.05).
"""

from __future__ import annotations

import numpy as np
import pytest

from capsort.geometry.builders import cached_mesh
from capsort.geometry.distance import BoundaryDistance, smooth_patches
from capsort.solvers.ggem import GGEMSolver, blake_velocity, default_alpha, median_edge_length
from capsort.solvers.ggem.kernels import local_velocity, oseen_velocity
from capsort.solvers.ggem.walls import (
    ImagePlanes,
    WallImages,
    blake_image_velocity,
    image_planes,
    image_weight,
    wall_image_velocity,
)
from capsort.solvers.stokes import StokesOperator

RNG = np.random.default_rng(9)


def plane(h, normal=(0.0, 0.0, 1.0)):
    return ImagePlanes.single(h, [normal])


@pytest.mark.parametrize("normal", [(0.0, 0.0, 1.0), (0.6, 0.0, 0.8)])
def test_image_system_is_blakes_solution(normal):
    """Oseen + the image system about any plane = Blake's solution (rotated), to round-off;
    and the total vanishes on the plane."""
    n = np.asarray(normal)
    base = np.array([0.1, -0.2, 0.0])
    y = (base - (base @ n) * n + 0.3 * n)[None]  # 0.3 above the plane through the origin
    F = np.array([[0.3, -0.5, 0.8]])
    pts = RNG.uniform(-2, 2, (60, 3))
    pts += (np.abs(pts @ n) + 0.05 - pts @ n)[:, None] * n  # all on the fluid side
    u = oseen_velocity(y, F, pts) + blake_image_velocity(y, F, plane(0.3, n), pts)
    # Blake in the frame where the plane is z = 0
    e1 = np.cross(n, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    Q = np.stack([e1, np.cross(n, e1), n])  # rows: the frame's axes
    ref = blake_velocity(y @ Q.T, F @ Q.T, pts @ Q.T) @ Q
    assert np.abs(u - ref).max() < 1e-13 * np.abs(ref).max()
    wall = RNG.uniform(-1, 1, (20, 3))
    wall -= (wall @ n)[:, None] * n
    u_wall = oseen_velocity(y, F, wall) + blake_image_velocity(y, F, plane(0.3, n), wall)
    assert np.abs(u_wall).max() < 1e-14


def test_compiled_images_are_blakes():
    """The compiled image sum equals the numpy reference (Blake's image system) to
    round-off, for two images of three sources at targets near and far; a weight and a
    cut-off act as documented."""
    y = np.array([[0.1, -0.2, 0.3], [0.5, 0.4, 0.05], [-0.3, 0.2, 0.9]])
    F = RNG.normal(size=(3, 3))
    planes = ImagePlanes(np.array([0, 1, 2, 0]), np.array([0.3, 0.05, 0.9, 0.4]),
                         np.array([[0, 0, 1.0], [0, 0, 1.0], [0, 0, 1.0], [1.0, 0, 0]]),
                         np.ones(4))
    x = RNG.uniform(-2, 2, (50, 3)) + [0, 0, 2.5]
    ref = blake_image_velocity(y, F, planes, x)
    np.testing.assert_allclose(wall_image_velocity(y, F, planes, x), ref,
                               rtol=1e-12, atol=1e-14 * np.abs(ref).max())
    half = ImagePlanes(planes.source, planes.height, planes.normal, np.full(4, 0.5))
    np.testing.assert_allclose(wall_image_velocity(y, F, half, x), 0.5 * ref, rtol=1e-12,
                               atol=1e-14 * np.abs(ref).max())
    assert not np.any(wall_image_velocity(y, F, planes, x, cutoff=1e-3))


def test_blocked_cutoff_sums_equal_the_all_pairs_loop(monkeypatch):
    """Above GROUPED_PAIRS a finite cut-off sum runs in blocks of nearby sources and
    targets; the local kernel and the images (with a blend weight) give the same sum
    as the loop over every pair, to round-off."""
    from capsort.solvers.ggem import pairs
    from capsort.solvers.ggem.walls import Blend

    rng = np.random.default_rng(5)
    n, m = 1200, 1000  # 1.2e6 pairs, above GROUPED_PAIRS
    y = rng.uniform(-2, 2, (n, 3))
    F = rng.normal(size=(n, 3))
    x = rng.uniform(-2.5, 2.5, (m, 3))
    planes = ImagePlanes(np.arange(n), np.full(n, 0.2), np.tile([0.0, 0.0, 1.0], (n, 1)),
                         rng.uniform(0.2, 1.0, n))
    cases = (lambda: local_velocity(y, F, x, 2.0, 0.7, pair_weight=Blend(0.5, 1)),
             lambda: wall_image_velocity(y, F, planes, x, 0.7, pair_weight=Blend(0.5, 2)))
    for run in cases:
        blocked = run()
        monkeypatch.setattr(pairs, "GROUPED_PAIRS", 10**9)
        direct = run()
        monkeypatch.undo()
        assert np.abs(direct).max() > 0
        np.testing.assert_allclose(blocked, direct, rtol=0, atol=1e-13 * np.abs(direct).max())


def test_coarse_blend_sums_over_every_pair_equal_the_weighted_loop():
    """The coarse side of a fine/coarse blend over every pair, ``Σ (1 − w(r)) K``, is
    summed as the vectorised ``Σ K`` minus the few pairs within the blend radius,
    ``Σ_{r < ρ} w K``; the Oseen part and the images equal the loop that weights every
    pair, to round-off.  Sources over the plane z = 0 and targets in the fluid above it
    (as the wall DOFs are), at least 0.02 from any source, and three on sources (which
    both skip): the pairs within the radius cancel, so the difference is the round-off
    of the nearest pairs' terms."""
    from scipy.spatial import cKDTree

    from capsort.solvers.ggem import pairs
    from capsort.solvers.ggem.walls import Blend

    rng = np.random.default_rng(9)
    n, m = 300, 400
    y = rng.uniform([-1.0, -1.0, 0.05], [1.0, 1.0, 1.0], (n, 3))
    F = rng.normal(size=(n, 3))
    planes = ImagePlanes(np.arange(n), y[:, 2].copy(), np.tile([0.0, 0.0, 1.0], (n, 1)),
                         rng.uniform(0.2, 1.0, n))
    x = rng.uniform([-1.5, -1.5, 0.0], [1.5, 1.5, 1.5], (m, 3))
    x = np.vstack([y[:3], x[cKDTree(y).query(x)[0] > 0.02]])
    coarse = Blend(0.4, 2)
    scale = 1.0 / (8.0 * np.pi)
    ref = np.zeros((len(x), 3))
    pairs.local_velocity_all(ref, *pairs.contiguous(x, y, F), 0.0, 1e300, scale, 0.4, 2, 1e-12)
    got = local_velocity(y, F, x, 0.0, np.inf, pair_weight=coarse)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-13 * np.abs(ref).max())
    ref = np.zeros((len(x), 3))
    pairs.image_velocity(ref, *pairs.contiguous(x, planes.mirrors(y), F * planes.weight[:, None],
                                                planes.normal, planes.height),
                         1e300, scale, 0.4, 2)
    got = wall_image_velocity(y, F, planes, x, pair_weight=coarse)
    assert np.abs(got - wall_image_velocity(y, F, planes, x)).max() > 1e-3 * np.abs(ref).max()
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-13 * np.abs(ref).max())


def test_vectorised_oseen_sum_is_the_oseen_tensor():
    """The imaged sources' Oseen part (α = 0, no cut-off) by the vectorised loop equals
    the numpy Oseen sum, a target on a source skipped in both."""
    rng = np.random.default_rng(8)
    y = rng.uniform(-1, 1, (50, 3))
    F = rng.normal(size=(50, 3))
    x = np.vstack([y[:2], rng.uniform(-3, 3, (30, 3))])
    ref = oseen_velocity(y, F, x)
    np.testing.assert_allclose(local_velocity(y, F, x, 0.0, np.inf), ref, rtol=0,
                               atol=1e-13 * np.abs(ref).max())


def test_image_weights():
    w = image_weight(np.array([0.0, 0.5, 0.75, 1.0, 2.0]), 0.5, 1.0)
    np.testing.assert_allclose(w, [1.0, 1.0, 0.5, 0.0, 0.0], atol=1e-15)


@pytest.fixture(scope="module")
def wall_box():
    """The DESIGN §9 box: [-4, 4]² × [0, 5], h_nom 0.5 around the source (edges 0.65)."""
    mesh = cached_mesh("box", dict(lower=(-4.0, -4.0, 0.0), upper=(4.0, 4.0, 5.0), h=1.0,
                                   refine_ball=((0.0, 0.0, 1.0), 2.5, 0.5)))
    op = StokesOperator(mesh, method="direct")
    h = median_edge_length(mesh.points, mesh.tets, (0.0, 0.0, 1.0), 2.0)
    return op, h, [BoundaryDistance(mesh, "wall", triangles=t) for t in smooth_patches(mesh)]


def blake_error(solver, d, F):
    rng = np.random.default_rng(1)
    ang, rad = rng.uniform(0, 2 * np.pi, 200), rng.uniform(0.2, 1.0, 200)
    pts = np.column_stack([rad * np.cos(ang), rad * np.sin(ang),
                           rng.choice([0.5 * d, d, 2 * d], 200)])
    y, F = np.array([[0.0, 0.0, d]]), np.asarray([F], dtype=float)
    u = solver.velocity(y, F, pts, boundary_velocity=lambda x: blake_velocity(y, F, x))
    ref = blake_velocity(y, F, pts)
    return float(np.sqrt(np.mean(np.sum((u - ref) ** 2, axis=1))
                         / np.mean(np.sum(ref**2, axis=1))))


@pytest.mark.parametrize("d", [0.4, 0.1, 0.02])
def test_images_keep_the_split_accurate_down_to_a_fiftieth_of_a_radius(wall_box, d):
    """A point force at height d above the wall, Blake's velocity on the far faces: with the
    images the rms error against Blake stays at the split's far-field level at every d
    (measured 2026-12-23: 0.00/0.00 % at d = 0.4, 0.1 and 0.02, parallel/normal; 1.15/1.90 %
    at 0.4 with an earlier version of the images), where the plain split gives
    3.5/16 %, 36/158 %, 800/3200 % (checked too, so the test shows what the images fix).
    Tolerance 2.5 %:
    the plain split's error at α h = 0.71 is 0.5–0.7 % far from walls and twice that at the
    smallest heights that are still resolved (DESIGN §9), with a margin of 2."""
    op, h, patches = wall_box
    alpha = default_alpha(h)
    imaged = GGEMSolver(op, alpha, 3.0 / alpha, images=WallImages(patches, h_max=3.0 * h))
    plain = GGEMSolver(op, alpha, 3.0 / alpha)
    for F in ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0]):
        assert blake_error(imaged, d, F) < 0.025, (d, F)
    if d <= 0.1:
        assert blake_error(plain, d, [0.0, 0.0, 1.0]) > 0.3


def test_free_space_split_leaves_the_fe_only_the_walls_reflection(wall_box):
    """α = 0, the split's free-space limit: the local kernel is the whole Oseen tensor,
    nothing is smoothed onto the mesh, and the FE carries only the wall's reflection.
    Against Blake (rms, parallel/normal force): with the images at d = 0.1 exact to
    round-off as with α h = 0.71 (measured 0.00/0.00 %; tolerance 2.5 % as above); and a
    force at d = 1.5, beyond the images (plain split), 0.06/0.19 % against 0.44/0.83 % with
    α h = 0.71: the FE error of the smoothed part is gone and only that of the smooth
    reflection is left.  Asserted: below 0.5 % and below half the α h = 0.71 error."""
    op, h, patches = wall_box
    alpha = default_alpha(h)
    free = GGEMSolver(op, 0.0, images=WallImages(patches, h_max=3.0 * h))
    assert free.cutoff == np.inf and not np.any(free.body_force(np.zeros((1, 3)), np.ones((1, 3))))
    for F in ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0]):
        assert blake_error(free, 0.1, F) < 0.025, F
    plain_free, plain = GGEMSolver(op, 0.0), GGEMSolver(op, alpha, 3.0 / alpha)
    for F in ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0]):
        e0, e = blake_error(plain_free, 1.5, F), blake_error(plain, 1.5, F)
        assert e0 < 0.005 and e0 < 0.5 * e, (F, e0, e)


@pytest.fixture(scope="module")
def step_mesh():
    """An L-shaped closed container, [0, 4]² × [0, 2] less the block [0, 2] × [2, 4] × [0, 2]:
    a re-entrant (270°) edge along x = y = 2."""
    from capsort.geometry.user_mesh import gmsh_session, model_to_domain_mesh, set_mesh_size_options

    with gmsh_session("step") as gmsh:
        occ = gmsh.model.occ
        out, _ = occ.cut([(3, occ.addBox(0, 0, 0, 4, 4, 2))], [(3, occ.addBox(0, 2, 0, 2, 2, 2))])
        occ.synchronize()
        gmsh.model.addPhysicalGroup(2, [t for _, t in gmsh.model.getEntities(2)], name="wall")
        gmsh.model.addPhysicalGroup(3, [t for _, t in out], name="fluid")
        set_mesh_size_options(gmsh, 0.5, 0.5)
        gmsh.model.mesh.generate(3)
        return model_to_domain_mesh(gmsh, params={"builder": "step"}, source="step",
                                    required=())


def test_no_image_keeps_its_mirror_point_in_the_fluid(step_mesh):
    """Round a re-entrant edge a source by one face is nearest to the other face's edge;
    that patch's image about the edge line puts its mirror point in the fluid (the source
    (1, 1.5, 1): mirror (3, 2.5, 1)), a singularity beside the walls that once made the
    device's wall data ten times too large near its diffuser corner.  Every image kept
    must have its mirror at least half its height inside the solid (an image whose
    mirror lies just behind another face makes the wall data steep there), and the
    source keeps its image about the face it is by."""
    patches = [BoundaryDistance(step_mesh, "wall", triangles=t)
               for t in smooth_patches(step_mesh)]
    images = WallImages(patches, h_max=1.5)
    # the last source's image about the face y = 2 has its mirror 0.38 h deep, just
    # under the top face (kept with weight 0.16 when a quarter of h sufficed)
    y = np.array([[1.0, 1.5, 1.0], [1.5, 1.0, 0.8], [0.5, 1.8, 1.2], [1.9, 0.5, 1.0],
                  [1.716, 1.247, 1.693]])
    planes = images.planes(y)
    mirrors = planes.mirrors(y)
    depth = -images.walls.signed_query(mirrors)
    assert np.all(depth >= 0.5 * planes.height - 1e-9), (depth, planes.height)
    by_face = (planes.source == 0) & (np.abs(planes.normal[:, 1] + 1.0) < 1e-9)
    assert np.isclose(planes.weight[by_face].sum(), 1.0), planes.weight[planes.source == 0]
    # and the signed distance itself: the fluid side of the faces is positive
    s = images.walls.signed_query(np.array([[1.0, 1.0, 1.0], [1.0, 3.0, 1.0], [3.0, 3.0, -0.5]]))
    np.testing.assert_allclose(s, [1.0, -1.0, -0.5], atol=1e-12)


def test_image_normals_turn_smoothly_along_a_curved_wall():
    """Along a faceted cylinder (radius 2, h 0.5) the facet normal is constant on a
    facet and jumps across its edges; a source sliding past at 0.1 from the wall must
    see an image normal that turns smoothly (it drove the device's time step down to
    ~1e-3 when it did not): within 1° of the exact radial normal everywhere (measured
    0.58°), where the facet normal is up to 6.3° off."""
    from capsort.geometry.user_mesh import gmsh_session, model_to_domain_mesh, set_mesh_size_options

    with gmsh_session("cyl") as gmsh:
        occ = gmsh.model.occ
        vol = occ.addCylinder(0, 0, 0, 0, 0, 3, 2.0)
        occ.synchronize()
        gmsh.model.addPhysicalGroup(2, [t for _, t in gmsh.model.getEntities(2)], name="wall")
        gmsh.model.addPhysicalGroup(3, [vol], name="fluid")
        set_mesh_size_options(gmsh, 0.5, 0.5)
        gmsh.model.mesh.generate(3)
        mesh = model_to_domain_mesh(gmsh, params={"builder": "cyl"}, source="cyl", required=())
    side = max(smooth_patches(mesh), key=len)  # the curved side
    patch = BoundaryDistance(mesh, "wall", triangles=side)
    phi = np.linspace(0.0, 2.0 * np.pi, 721)
    P = np.column_stack([1.9 * np.cos(phi), 1.9 * np.sin(phi), np.full_like(phi, 1.5)])
    exact = -P * [1.0, 1.0, 0.0] / 1.9  # into the fluid, towards the axis
    _, n_facet = patch.query(P)
    h, n_smooth = patch.smooth_query(P)

    def angle(a, b):
        return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", a, b), -1, 1)))

    assert angle(n_facet, exact).max() > 3.0  # the facets are visible
    assert angle(n_smooth, exact).max() < 1.0
    np.testing.assert_allclose(h, 0.1, atol=0.02)


def test_image_foot_moves_continuously_round_a_convex_wall():
    """Outside a faceted cylinder (the obstacle's kind of wall: radius 2, h 0.5,
    unstructured, so some facet edges are slightly concave) the closest point
    leaps between triangles; the image's height and normal must still vary
    continuously along a path at heights 0.1–1 (measured with the normal
    projection: |dn/ds| ≤ 0.51 against the exact 1/r ≤ 0.48, |dh/ds| ≤ 0.12,
    ≤ 0.35° off the radial normal; with the closest point's interpolated normal
    |dn/ds| reached 9.1 and |dh/ds| 3.4 at height 1, jumps that cut the
    device's time step)."""
    from capsort.geometry.user_mesh import gmsh_session, model_to_domain_mesh, set_mesh_size_options

    with gmsh_session("cylinder_outside") as gmsh:
        occ = gmsh.model.occ
        fluid, _ = occ.cut([(3, occ.addBox(-4, -4, 0, 8, 8, 3))],
                           [(3, occ.addCylinder(0, 0, 0, 0, 0, 3, 2.0))])
        occ.synchronize()
        gmsh.model.addPhysicalGroup(2, [t for _, t in gmsh.model.getEntities(2)], name="wall")
        gmsh.model.addPhysicalGroup(3, [t for _, t in fluid], name="fluid")
        set_mesh_size_options(gmsh, 0.5, 0.5)
        gmsh.model.mesh.generate(3)
        mesh = model_to_domain_mesh(gmsh, params={"builder": "cylinder_outside"},
                                    source="cylinder_outside", required=())
    P = mesh.points

    def radius(tri):
        return np.linalg.norm(P[tri].mean(axis=1)[:, :2], axis=1)

    side = max((t for t in smooth_patches(mesh) if np.allclose(radius(t), 2.0, atol=0.1)), key=len)
    patch = BoundaryDistance(mesh, "wall", triangles=side)
    phi = np.linspace(0.3, 0.3 + np.pi / 2, 4001)
    for r in (2.1, 2.3, 3.0):
        X = np.column_stack([r * np.cos(phi), r * np.sin(phi), 1.5 + 0.3 * np.sin(2 * phi)])
        h, n = patch.smooth_query(X)
        ds = np.linalg.norm(np.diff(X, axis=0), axis=1)
        assert np.max(np.linalg.norm(np.diff(n, axis=0), axis=1) / ds) < 1.5 / r, r
        assert np.max(np.abs(np.diff(h)) / ds) < 0.25, r
        radial = X * [1.0, 1.0, 0.0] / r
        off = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", n, radial), -1.0, 1.0)))
        assert off.max() < 0.5, r


class _PlanePatch:
    """A wall patch that is an infinite plane (``n·(x − x0) = 0``, fluid on the ``n`` side)."""

    def __init__(self, normal, x0):
        self.n, self.x0 = np.asarray(normal, float), np.asarray(x0, float)

    def box_distance(self, P):
        return np.zeros(len(P))

    def smooth_query(self, P, bound=np.inf):
        h = (P - self.x0) @ self.n
        return np.where(h < bound, h, np.inf), np.broadcast_to(self.n, P.shape).copy()


class _SolidBeyondY4:
    """The solid y > 4, with the mirror depth cut down towards x = 0.6 (a wall that
    ends there, as the straight wall ends at the diffuser): a mirror point above
    (x, 4) lies ``(y − 4) · clip(0.6 − x, 0, 1)`` deep."""

    def signed_query(self, P, bound=np.inf):
        return -(P[:, 1] - 4.0) * np.clip(0.6 - P[:, 0], 0.0, 1.0)


def test_merged_images_stay_continuous_when_their_heights_cross():
    """Two patches whose planes are 23° apart (a source by the diffuser corner sees
    both), the nearer image faded because its mirror point is shallow: moving the
    source so that the two heights cross, the imaged fraction must not jump (the
    old hard 'damp the farther one' order, applied before the fade, made it jump
    by 0.31 in the device; here by 0.33); and two identical planes at equal
    heights count once."""
    a = np.radians(23.0)
    patches = [_PlanePatch([0.0, -1.0, 0.0], [0.0, 4.0, 0.0]),
               _PlanePatch([np.sin(a), -np.cos(a), 0.0], [0.0, 4.0, 0.0])]
    x = np.linspace(-0.5, 0.8, 2601)
    Y = np.column_stack([x, np.full_like(x, 2.6), np.zeros_like(x)])
    planes = image_planes(patches, Y, h_full=0.5, h_max=2.0, walls=_SolidBeyondY4())
    c = planes.fraction(len(Y))
    h = np.stack([p.smooth_query(Y)[0] for p in patches])
    assert np.any(np.diff(np.sign(h[0] - h[1])) != 0)  # the heights do cross
    assert np.max(np.abs(np.diff(c))) < 5e-3
    same = [_PlanePatch([0.0, -1.0, 0.0], [0.0, 4.0, 0.0])] * 2
    twice = image_planes(same, Y[:1], h_full=2.0, h_max=3.0, walls=_SolidBeyondY4())
    assert np.isclose(twice.weight.sum(), 1.0)


def test_near_wall_levels_are_a_partition_of_unity():
    """The level weights of the near-wall quadrature sum to 1 at every source height and
    are never negative (4 levels, heights from far below the finest to beyond the coarsest)."""
    from capsort.solvers.quadrature_levels import level_weight

    H = [0.2, 0.1, 0.05, 0.025]  # finest height served by each level (factor 2 apart)
    h = np.geomspace(1e-4, 2.0, 400)
    w = np.array([level_weight(h, H[k], H[k - 1] if k else None, k == len(H) - 1)
                  for k in range(len(H))])
    assert np.all(w >= -1e-15)
    np.testing.assert_allclose(w.sum(axis=0), 1.0, atol=1e-14)
    assert np.all(w[0][h >= 2 * H[0]] == 1.0) and np.all(w[-1][h <= H[-1]] == 1.0)


def test_near_wall_levels_match_a_uniformly_fine_grid(wall_box):
    """A sphere 0.03 above the box's floor with a smooth traction: the multi-level
    near-wall quadrature (sources by height, ``contact_spacing`` 1/2) gives the same
    pair-blended sums ``Σ_j B(r) F_j / r`` at the wall DOFs under the sphere as every
    node of a uniform degree-320 grid closer than ρ (spacing 0.01, a third of the gap).
    Measured 3.6e-4 relative (max over DOFs) with 29k sources against 64k; tolerance
    2e-3, the quadrature error of ``1/r`` at three spacings' distance."""
    from capsort.geometry.surface import sphere
    from capsort.solvers.ggem.surface import SurfaceGGEM
    from capsort.solvers.ggem.walls import blend_weight
    from capsort.solvers.single_layer import SingleLayer

    op, h, patches = wall_box
    alpha = default_alpha(h)
    solver = GGEMSolver(op, alpha, 3.0 / alpha, images=WallImages(patches, h_max=3.0 * h))
    p = 10
    flow = SurfaceGGEM(solver, SingleLayer(p), contact_spacing=0.5, max_degree=320)
    surf = sphere(p, center=(0.1, -0.05, 1.03))
    th = surf.sgrid.theta_grid()
    ph = surf.sgrid.phi_grid()
    traction = np.stack([np.cos(th) * np.sin(ph), np.sin(th) + 0.3, np.cos(2 * th)])
    traction = np.broadcast_to(traction, (3,) + surf.grid.shape[1:]).copy()
    near = flow.sources(surf, traction, flow.source_degree)
    fine = flow.contact_sources(surf, traction, near)
    assert flow.fine_degrees[-1] == 320
    rho = flow.blend
    Y, w, f = surf.quadrature(320, traction)
    d = solver.images.walls.query(Y)[0]
    keep = d < rho
    ref_pts, ref_F = Y[keep], f.T[keep] * w[keep, None]
    wall = solver.wall_points
    under = wall[np.linalg.norm(wall[:, :2] - [0.1, -0.05], axis=1) < 0.6]
    under = under[under[:, 2] < 1e-9]

    def blended_sum(P, F):
        r = np.linalg.norm(under[:, None, :] - P[None], axis=2)
        return np.einsum("nm,mk->nk", blend_weight(r, rho) / r, F)

    ref = blended_sum(ref_pts, ref_F)
    err = np.abs(blended_sum(fine.points, fine.forces) - ref).max() / np.abs(ref).max()
    assert err < 2e-3, err


def near_wall_sources(wall_box, surf, **flow_options):
    """The box's solver with images, a degree-10 :class:`SurfaceGGEM` and a smooth traction
    with a net force on ``surf``: ``(solver, flow, traction, 2p sources, near-wall set)``."""
    from capsort.solvers.ggem.surface import SurfaceGGEM
    from capsort.solvers.single_layer import SingleLayer

    op, h, patches = wall_box
    alpha = default_alpha(h)
    solver = GGEMSolver(op, alpha, 3.0 / alpha, images=WallImages(patches, h_max=3.0 * h))
    flow = SurfaceGGEM(solver, SingleLayer(surf.p), **flow_options)
    th, ph = surf.sgrid.theta_grid(), surf.sgrid.phi_grid()
    traction = np.broadcast_to(np.stack([np.cos(th) * np.sin(ph), np.sin(th) + 0.3,
                                         np.cos(2 * th) - 1.0]),
                               (3,) + surf.grid.shape[1:]).copy()
    near = flow.sources(surf, traction, flow.source_degree)
    return solver, flow, traction, near, flow.contact_sources(surf, traction, near)


def test_wall_data_blend_only_where_the_levels_reach(wall_box, monkeypatch):
    """The wall data of a capsule 0.03 above the floor with the near-wall levels on: the
    pair-blended sums are taken only at the wall DOFs within the blend radius of a source
    or mirror point (beyond it the blend's weights are exactly 1 on the 2p grid and 0 on
    the levels), and the result equals the blend taken at every DOF to round-off.  Some
    DOFs must be in each group, or the test checks nothing."""
    from capsort.geometry.surface import sphere

    surf = sphere(10, center=(0.1, -0.05, 1.03))
    solver, flow, _, near, fine = near_wall_sources(wall_box, surf)
    paired = solver._within(solver.wall_points, flow.blend, near, fine)
    assert 0 < paired.sum() < len(paired)
    got = solver.wall_data(near, fine=fine, blend=flow.blend)
    monkeypatch.setattr(solver, "_within", lambda pts, radius, *sets: np.ones(len(pts), bool))
    ref = solver.wall_data(near, fine=fine, blend=flow.blend)
    assert np.abs(ref).max() > 0
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-13 * np.abs(ref).max())


def test_oseen_sum_over_many_pairs_stays_vectorised(monkeypatch):
    """The imaged sources' Oseen sum (α = 0, no cut-off) at more targets than
    ``COMPILED_PAIRS`` allows pairs takes the vectorised loop, not the numpy pair lists
    (which cost ~100× as much a pair: 20 s a call for every wall DOF of a capsule on the
    obstacle), and still equals the numpy Oseen sum."""
    from capsort.solvers.ggem import kernels

    rng = np.random.default_rng(8)
    y = rng.uniform(-1, 1, (50, 3))
    F = rng.normal(size=(50, 3))
    x = rng.uniform(-3, 3, (40, 3))
    monkeypatch.setattr(kernels, "COMPILED_PAIRS", 10)

    def no_pair_lists(*args, **kwargs):
        raise AssertionError("the pair-list path was taken")

    monkeypatch.setattr(kernels, "_local_block", no_pair_lists)
    ref = oseen_velocity(y, F, x)
    np.testing.assert_allclose(local_velocity(y, F, x, 0.0, np.inf), ref, rtol=0,
                               atol=1e-13 * np.abs(ref).max())


def test_near_wall_images_are_solenoidal(wall_box):
    """The images at a capsule 0.03 above the floor, with the near-wall levels on, carry no
    net volume flux through the capsule: every source's Blake image is solenoidal, so a
    sum over one complete quadrature of the surface is too (the flux is taken by a
    degree-40 quadrature of the same surface).  The near-wall set is that quadrature: its
    total force is the 2p grid's.  The set used before held only the sources closer to a
    wall than the blend radius and was blended with the 2p grid by the pair distance; that
    dropped the pairs of farther sources whose mirror points lie close to a second face
    (round the obstacle's rear corner: a spurious volume flux of −0.17 % per flow time on
    the Ca 0.05 capsule there, up to 0.68 U of wall data).  On this plane the old blend
    happens to be solenoidal too, but its set fails the total-force check.  Tolerances:
    1e-4 of ``∮|u_img·n|`` (measured 3e-10), and 5e-3 for the total force (measured
    5.6e-4, the 2p grid's quadrature error of the area element; the old set held 15 %
    and 10 % of its components)."""
    from capsort.geometry.surface import sphere

    surf = sphere(10, center=(0.1, -0.05, 1.03))
    _, flow, _, near, fine = near_wall_sources(wall_box, surf)
    assert fine is not None
    total = near.forces.sum(axis=0)
    err = np.abs(fine.forces.sum(axis=0) - total).max() / np.abs(total).max()
    assert err < 5e-3, err
    s = surf.upsample(40)
    wn = s.normal.reshape(3, -1).T * s.weights().ravel()[:, None]
    un = np.sum(flow._images_at_nodes(near, fine, s.points()) * wn, axis=1)
    assert abs(un.sum()) < 1e-4 * np.abs(un).sum(), (un.sum(), np.abs(un).sum())


@pytest.mark.parametrize("stretch", [(1.0, 1.0, 1.0), (3.0, 1.4, 0.35)])
def test_near_wall_levels_miss_no_weighted_node_of_a_stretched_membrane(wall_box, stretch):
    """The near-wall levels synthesise only the children of nodes within reach of a wall;
    the set must still be every node of every level with a nonzero weight, as the
    whole grids of the levels give it.  A sphere and a pancake (axes 3, 1.4, 0.35: its
    nodes up to 3× the sphere's spacing apart, as on a capsule spread over the obstacle)
    0.03 above the floor, four levels (degree 20 to 160).  The reach is the weight's
    support plus the parent cell's size measured on the membrane (without the size the
    sphere loses nodes).  Exact: the same nodes, the same weighted forces."""
    from capsort.geometry.surface import ellipsoid
    from capsort.solvers.quadrature_levels import level_weight

    surf = ellipsoid(10, stretch, None, (0.1, -0.05, 0.03 + stretch[2]))
    solver, flow, traction, _, fine = near_wall_sources(wall_box, surf, max_degree=160)
    assert fine is not None and flow.fine_degrees[-1] == 160
    levels = flow.contact_levels
    heights = [np.pi / (flow.contact_spacing * q) for q in levels]
    ref_Y, ref_F = [], []
    for k, q in enumerate(levels):
        Y, w, f = surf.quadrature(q, traction)
        d = solver.images.walls.query(Y)[0]
        weight = level_weight(d, heights[k], heights[k - 1] if k else None, k == len(levels) - 1)
        keep = weight > 0.0
        ref_Y.append(Y[keep])
        ref_F.append(f.T[keep] * (w * weight)[keep, None])
    ref_Y, ref_F = np.vstack(ref_Y), np.vstack(ref_F)
    assert len(fine.points) == len(ref_Y)
    np.testing.assert_allclose(fine.points, ref_Y, atol=1e-12)
    np.testing.assert_allclose(fine.forces, ref_F, atol=1e-12 * np.abs(ref_F).max())


@pytest.mark.parametrize("p", [20, 24])
def test_child_nodes_partition_the_finer_grid_by_nearest_parent(p):
    """Every node of the degree-2p grid has exactly one parent among the degree-p nodes
    (the children of all parents are the whole finer grid, each once), and that parent
    is its nearest node on the unit sphere, the rule the near-wall levels rely on
    (a child is never farther from its parent than a coarse spacing)."""
    from scipy.spatial import cKDTree

    from capsort.geometry.surface import SphericalGrid
    from capsort.solvers.quadrature_levels import child_nodes

    def unit(g):
        th, ph = g.theta_grid().ravel(), g.phi_grid().ravel()
        return np.column_stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)])

    gp, gq = SphericalGrid(p), SphericalGrid(2 * p)
    parent = np.full(gq.npoints, -1)
    count = np.zeros(gq.npoints, dtype=int)
    for c in range(gp.npoints):
        kids = child_nodes(p, 2 * p, np.array([c]))
        parent[kids] = c
        count[kids] += 1
    assert np.all(count == 1)
    nearest = cKDTree(unit(gp)).query(unit(gq))[1]
    assert np.array_equal(parent, nearest)
    together = child_nodes(p, 2 * p, np.arange(0, gp.npoints, 7))
    assert np.array_equal(together, np.flatnonzero(np.isin(parent, np.arange(0, gp.npoints, 7))))


def test_held_long_range_equals_the_solved_one_at_its_anchor_and_is_solved_by_walls(wall_box):
    """Multirate stages (``SurfaceGGEM.velocity(..., frozen=…)``): holding a call's own
    long range reproduces that call to round-off (the stage and the anchor differ only
    in what they hold, not in how they sum); far from the walls the hold is used (no FE
    solve), while a capsule whose near-wall levels are on (0.03 above the floor) is
    solved afresh, since its wall data change on the time it takes to cross the gap."""
    from capsort.geometry.surface import sphere
    from capsort.solvers.ggem.surface import SurfaceGGEM
    from capsort.solvers.single_layer import SingleLayer

    op, h, patches = wall_box
    solver = GGEMSolver(op, 0.0, 0.0, images=WallImages(patches, h_max=3.0 * h))
    p = 8
    flow = SurfaceGGEM(solver, SingleLayer(p))
    for z, held_used in ((2.5, True), (1.03, False)):
        surf = sphere(p, center=(0.1, -0.05, z))
        th, ph = surf.sgrid.theta_grid(), surf.sgrid.phi_grid()
        traction = np.broadcast_to(np.stack([np.cos(th) * np.sin(ph), np.sin(th) + 0.3,
                                             np.cos(2 * th)]), (3,) + surf.grid.shape[1:]).copy()
        fresh = flow.velocity(surf, traction)
        calls, stages = flow.calls, flow.stage_calls
        held = flow.velocity(surf, traction, frozen=fresh.long_range)
        # to round-off: near the wall the held call solves again, and threaded PARDISO
        # repeats a solve only to ~1e-16 relative here
        assert np.abs(held.u - fresh.u).max() <= 1e-12 * np.abs(fresh.u).max()
        assert (flow.stage_calls - stages, flow.calls - calls) == ((1, 0) if held_used
                                                                   else (0, 1))
