"""Tests of the gmsh builders in capsort.geometry (lengths in units of a).

Tolerances: faces that are planar are meshed exactly, so their volumes and
areas agree with the exact values to round-off (1e-12 relative). The
obstacle's curved side is replaced by triangles whose vertices lie on the
(convex) elliptic cylinder: the triangles lie inside the obstacle, so the fluid
volume can only grow, by at most the curved area times the largest sagitta
``c²/(8 R_min)`` of a chord of horizontal length ``c`` on a curve of smallest
radius of curvature ``R_min``; the triangulated curved area is smaller than the
exact one by a relative ``<= c²/(8 R_min²)``. ``c`` is measured on the mesh, so
the bounds hold whatever sizes gmsh picked, and they are O(h²/r²).
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from scipy.integrate import quad

from capsort.geometry import box as box_module
from capsort.geometry.builders import (
    DomainMesh,
    build_box,
    build_device,
    build_duct,
    cache_key,
    cached_mesh,
    device_outline,
    device_volume,
    load_mesh_file,
)
from capsort.geometry.user_mesh import boundary_facets, gmsh_session

COARSE = dict(h_max=1.2, h_min=0.5)  # cheap device variants for the shape checks


# --------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def device_default():
    return build_device()


@pytest.fixture(scope="module")
def device_periodic():
    return build_device(z_periodic=True, **COARSE)


@pytest.fixture(scope="module")
def duct():
    return build_duct(width=6.0, height=3.0, length=10.0, h=0.7)


@pytest.fixture(scope="module")
def duct_periodic():
    return build_duct(width=6.0, height=3.0, length=10.0, h=0.7, z_periodic=True, h_min=0.35)


# --------------------------------------------------------------------------- helpers
def signed_volumes(mesh: DomainMesh) -> np.ndarray:
    p = mesh.points[mesh.tets]
    return np.einsum(
        "ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), p[:, 3] - p[:, 0]
    ) / 6.0


def sorted_rows(tri: np.ndarray) -> set:
    return {tuple(t) for t in np.sort(tri, axis=1).tolist()}


def assert_groups_partition_boundary(mesh: DomainMesh, periodic_z: float | None = None):
    """inlet/outlet/wall are disjoint and cover every boundary facet (but periodic faces)."""
    groups = {k: sorted_rows(mesh.boundaries[k]) for k in ("inlet", "outlet", "wall")}
    for k, rows in groups.items():
        assert len(rows) == len(mesh.boundaries[k]), f"duplicate triangles in {k}"
    names = list(groups)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            assert not groups[a] & groups[b], f"groups {a} and {b} overlap"
    named = set().union(*groups.values())
    bnd = sorted_rows(boundary_facets(mesh.tets))
    assert named <= bnd, "group triangles that are not boundary facets"
    rest = np.array(sorted(bnd - named), dtype=np.int64).reshape(-1, 3)
    if periodic_z is None:
        assert len(rest) == 0, f"{len(rest)} boundary facets in no group"
        # Outward orientation: the divergence theorem V = (1/3) sum x.n dA holds.
        tri = np.concatenate([mesh.boundaries[k] for k in groups])
        p = mesh.points[tri]
        n_da = 0.5 * np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        flux = np.einsum("ij,ij->", p.mean(axis=1), n_da) / 3
        assert flux == pytest.approx(mesh.volume(), rel=1e-12)
    else:
        z = mesh.points[rest][:, :, 2]
        assert len(rest) > 0
        on_face = np.all(np.isclose(np.abs(z), periodic_z / 2, atol=1e-12), axis=1)
        assert on_face.all(), "unassigned facets off the periodic faces"


def assert_periodic_pairs(mesh: DomainMesh, height: float):
    assert mesh.period == pytest.approx(height, abs=1e-14)
    s, m = mesh.periodic.T
    d = mesh.points[s] - mesh.points[m]
    np.testing.assert_allclose(d, np.tile([0.0, 0.0, height], (len(d), 1)), rtol=0, atol=1e-12)
    z = mesh.points[:, 2]
    top = np.flatnonzero(np.abs(z - height / 2) < 1e-12)
    bottom = np.flatnonzero(np.abs(z + height / 2) < 1e-12)
    # Every node of the top face is the slave of exactly one bottom node.
    np.testing.assert_array_equal(np.sort(s), top)
    np.testing.assert_array_equal(np.sort(m), bottom)


def curved_obstacle_bounds(mesh: DomainMesh, r: float, xi: float):
    """(curved area exact, R_min, largest horizontal chord) of the obstacle side."""
    rx = r * xi
    arc = quad(lambda t: math.hypot(rx * math.sin(t), r * math.cos(t)), -np.pi / 2, np.pi / 2)[0]
    area = arc * mesh.params["duct_height"]
    r_min = min(r * r / rx, rx * rx / r)  # ellipse radii of curvature at its vertices
    wall = mesh.boundaries["wall"]
    p = mesh.points[wall]
    # Curved triangles: all three nodes on the ellipse, strictly upstream of x = 0.
    on = np.abs((p[..., 0] / rx) ** 2 + (p[..., 1] / r) ** 2 - 1) < 1e-6
    # (Exclude top/bottom triangles whose corners happen to sit on the curve.)
    curved = np.all(on, axis=1) & np.any(p[..., 0] < -1e-9, axis=1)
    curved &= np.ptp(p[..., 2], axis=1) > 1e-9
    q = p[curved][..., :2]
    pairs = ((0, 1), (1, 2), (0, 2))
    chord = max(np.linalg.norm(q[:, i] - q[:, j], axis=1).max() for i, j in pairs)
    return area, r_min, chord


# --------------------------------------------------------------------------- box and duct
def test_duct_volume_areas_and_groups(duct):
    W, H, L = 6.0, 3.0, 10.0
    assert duct.volume() == pytest.approx(W * H * L, rel=1e-12)
    assert duct.boundary_area("inlet") == pytest.approx(W * H, rel=1e-12)
    assert duct.boundary_area("outlet") == pytest.approx(W * H, rel=1e-12)
    assert duct.boundary_area("wall") == pytest.approx(2 * (W + H) * L, rel=1e-12)
    p = duct.points[duct.boundaries["inlet"]]
    normals = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    assert np.all(normals[:, 0] < 0) and np.allclose(normals[:, 1:], 0)  # outward = -x
    x = duct.points[:, 0]
    assert np.allclose(duct.points[duct.boundaries["inlet"]][..., 0], -L / 2)
    assert np.allclose(duct.points[duct.boundaries["outlet"]][..., 0], L / 2)
    assert x.min() == pytest.approx(-L / 2) and x.max() == pytest.approx(L / 2)
    assert signed_volumes(duct).min() > 0
    assert_groups_partition_boundary(duct)


def test_duct_periodic_pairs_and_axis_refinement(duct_periodic, duct):
    m = duct_periodic
    W, H, L = 6.0, 3.0, 10.0
    assert m.volume() == pytest.approx(W * H * L, rel=1e-12)
    assert m.boundary_area("wall") == pytest.approx(2 * H * L, rel=1e-12)  # only y = ±W/2
    assert_periodic_pairs(m, H)
    assert_groups_partition_boundary(m, periodic_z=H)
    assert signed_volumes(m).min() > 0
    # Refinement near y = 0: edges there are about h_min, twice finer than at the walls.
    sk = m.to_skfem()
    e = sk.edges.T
    mid = 0.5 * (m.points[e[:, 0]] + m.points[e[:, 1]])
    length = np.linalg.norm(m.points[e[:, 0]] - m.points[e[:, 1]], axis=1)
    core = length[np.abs(mid[:, 1]) < 0.75].mean()
    outer = length[np.abs(mid[:, 1]) > 2.6].mean()
    assert core < 0.65 * outer
    assert m.n_points > 1.5 * duct.n_points


def test_box_all_walls_and_named_faces():
    m = build_box([0, 0, 0], [2.0, 1.0, 1.5], h=0.4)
    assert m.volume() == pytest.approx(3.0, rel=1e-12)
    assert m.boundaries["inlet"].shape == (0, 3) and m.boundaries["outlet"].shape == (0, 3)
    assert m.boundary_area("wall") == pytest.approx(2 * (2 + 3 + 1.5), rel=1e-12)
    assert_groups_partition_boundary(m)
    m2 = build_box([0, 0, 0], [2.0, 1.0, 1.5], h=0.4, inlet_face="y-", outlet_face="z+")
    assert m2.boundary_area("inlet") == pytest.approx(2 * 1.5, rel=1e-12)
    assert m2.boundary_area("outlet") == pytest.approx(2 * 1.0, rel=1e-12)
    assert np.allclose(m2.points[m2.boundaries["inlet"]][..., 1], 0.0)
    assert np.allclose(m2.points[m2.boundaries["outlet"]][..., 2], 1.5)
    assert_groups_partition_boundary(m2)
    sk = m2.to_skfem()
    assert set(sk.boundaries) >= {"inlet", "outlet", "wall"}


def test_box_refinement_plane_and_ball():
    h, h_fine = 0.4, 0.1
    m = build_box([-1, -1, 0], [1, 1, 1.5], h=h, refine_near_plane=("z-", h_fine, 0.2),
                  refine_ball=([0.5, 0.5, 1.0], 0.2, 0.08))
    assert m.volume() == pytest.approx(6.0, rel=1e-12)
    assert signed_volumes(m).min() > 0
    sk = m.to_skfem()
    e = sk.edges.T
    mid = 0.5 * (m.points[e[:, 0]] + m.points[e[:, 1]])
    length = np.linalg.norm(m.points[e[:, 0]] - m.points[e[:, 1]], axis=1)
    to_ball = np.linalg.norm(mid - [0.5, 0.5, 1.0], axis=1)
    near = length[mid[:, 2] < 0.15].mean()
    ball = length[to_ball < 0.15].mean()
    far = length[(mid[:, 2] > 0.9) & (to_ball > 1.0)].mean()
    # gmsh edges are ~1-1.5 times the target size.
    assert near < 1.6 * h_fine
    assert ball < 1.6 * 0.08
    assert far > 0.8 * h


def test_builds_are_deterministic_and_leave_gmsh_clean():
    import gmsh

    if gmsh.isInitialized():  # left over by some other code in this process
        gmsh.finalize()
    a = build_box([0, 0, 0], [1, 1, 1], h=0.25, refine_ball=([0.5, 0.5, 0.5], 0.2, 0.1))
    b = build_box([0, 0, 0], [1, 1, 1], h=0.25, refine_ball=([0.5, 0.5, 0.5], 0.2, 0.1))
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.tets, b.tets)
    assert not gmsh.isInitialized()
    # Inside a user's own gmsh session: the session survives, options are restored.
    gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 1)
        gmsh.model.add("users_model")
        c = build_box([0, 0, 0], [1, 1, 1], h=0.25, refine_ball=([0.5, 0.5, 0.5], 0.2, 0.1))
        assert gmsh.isInitialized()
        assert gmsh.model.getCurrent() == "users_model"
        assert gmsh.option.getNumber("General.Terminal") == 1
        np.testing.assert_array_equal(a.tets, c.tets)
    finally:
        gmsh.finalize()


# --------------------------------------------------------------------------- device
def test_default_device_volume_areas_and_size(device_default):
    m = device_default
    W, H, L_d = 8.0, 4.0, 12.0
    exact = device_volume(m.params)
    assert exact == pytest.approx((8 * 12 + (8 + 12) * 12 - 2 * np.pi) * 4, rel=1e-14)
    area, r_min, chord = curved_obstacle_bounds(m, 2.0, 1.0)
    excess = m.volume() - exact
    assert -1e-9 <= excess <= area * chord**2 / (8 * r_min)
    assert m.boundary_area("inlet") == pytest.approx(W * H, rel=1e-12)
    assert m.boundary_area("outlet") == pytest.approx((W + 2 * L_d * math.tan(math.pi / 4)) * H,
                                                      rel=1e-12)
    flat = 2 * 12 * H + 2 * (L_d / math.cos(math.pi / 4)) * H + 2 * 2.0 * H
    section = exact / H
    wall_exact = flat + area + 2 * section
    # Top and bottom gain the polygonal excess (excess/H each); the curved side
    # is shorter than the exact arc.
    deficit = m.boundary_area("wall") - wall_exact - 2 * excess / H
    assert -area * chord**2 / (8 * r_min**2) <= deficit <= 1e-9
    assert signed_volumes(m).min() > 0
    assert_groups_partition_boundary(m)
    # Budget of the P2 velocity space: vertices + edges in 100k-400k.
    sk = m.to_skfem()
    n_p2 = m.n_points + sk.edges.shape[1]
    assert 100_000 <= n_p2 <= 400_000
    for key in ("h_max", "h_min", "refine_halfwidth", "size_growth"):
        assert key in m.params


def test_default_device_refinement_follows_capsule_path(device_default):
    m = device_default
    sk = m.to_skfem()
    e = sk.edges.T
    mid = 0.5 * (m.points[e[:, 0]] + m.points[e[:, 1]])
    length = np.linalg.norm(m.points[e[:, 0]] - m.points[e[:, 1]], axis=1)
    x, y = mid[:, 0], np.abs(mid[:, 1])
    corridor = length[(x < -5) & (y < 2.0)].mean()
    gap = length[(np.abs(x) < 0.5) & (y > 2.2) & (y < 3.8)].mean()
    # Approach to the gaps, refined only by the distance to the obstacle.
    approach = length[(x > -2.0) & (x < -1.0) & (y > 2.8) & (y < 3.6)].mean()
    assert approach < 1.5 * 0.25
    outside = length[(x < -7) & (y > 3.6)].mean()
    far_diffuser = length[x > 10].mean()
    assert corridor < 1.5 * 0.25 and gap < 1.5 * 0.25
    assert outside > 2 * corridor and far_diffuser > 2 * corridor


@pytest.mark.parametrize(
    "kw",
    [dict(obstacle_stretch=2.0), dict(obstacle_stretch=2 / 3), dict(obstacle_shape="none")],
    ids=["stretch2", "stretch2/3", "no-obstacle"],
)
def test_device_variants_volume(kw):
    m = build_device(**kw, **COARSE)
    exact = device_volume(m.params)
    excess = m.volume() - exact
    if kw.get("obstacle_shape") == "none":
        assert exact == pytest.approx((8 * 12 + (8 + 12) * 12) * 4, rel=1e-14)
        assert abs(excess) < 1e-10 * exact
    else:
        xi = kw["obstacle_stretch"]
        assert exact == pytest.approx((8 * 12 + 20 * 12 - np.pi * 2 * xi) * 4, rel=1e-14)
        area, r_min, chord = curved_obstacle_bounds(m, 2.0, xi)
        assert -1e-9 <= excess <= area * chord**2 / (8 * r_min)
        # The obstacle reaches upstream to x = -r*xi (its nodes lie on the ellipse).
        wall = m.points[np.unique(m.boundaries["wall"])]
        inside = wall[(np.abs(wall[:, 1]) < 2.0 - 1e-9) & (np.abs(wall[:, 2]) < 2.0 - 1e-9)]
        upstream = inside[inside[:, 0] < -1e-9]
        assert -2.0 * xi - 1e-9 <= upstream[:, 0].min() <= -2.0 * xi + chord
    assert m.boundary_area("inlet") == pytest.approx(32.0, rel=1e-12)
    assert m.boundary_area("outlet") == pytest.approx(128.0, rel=1e-12)
    assert signed_volumes(m).min() > 0
    assert_groups_partition_boundary(m)


def test_device_periodic(device_periodic):
    m = device_periodic
    again = build_device(z_periodic=True, **COARSE)  # deterministic build
    np.testing.assert_array_equal(m.points, again.points)
    np.testing.assert_array_equal(m.tets, again.tets)
    np.testing.assert_array_equal(m.periodic, again.periodic)
    H = 4.0
    assert_periodic_pairs(m, H)
    assert_groups_partition_boundary(m, periodic_z=H)
    area, r_min, chord = curved_obstacle_bounds(m, 2.0, 1.0)
    flat = 2 * 12 * H + 2 * (12 / math.cos(math.pi / 4)) * H + 2 * 2.0 * H
    deficit = m.boundary_area("wall") - (flat + area)
    assert -area * chord**2 / (8 * r_min**2) <= deficit <= 1e-9
    assert signed_volumes(m).min() > 0


@pytest.mark.parametrize(
    "kw, words",
    [
        (dict(obstacle_radius=4.5), ["obstacle_radius=4.5", "duct_width/2=4"]),
        (dict(inlet_length=-1.0), ["inlet_length=-1.0"]),
        (dict(diffuser_angle_deg=90.0), ["diffuser_angle_deg=90.0", "(0, 90)"]),
        (dict(diffuser_angle_deg=0.0), ["diffuser_angle_deg=0.0"]),
        (dict(h_min=1.0, h_max=0.5), ["h_min=1.0", "h_max=0.5"]),
        (dict(obstacle_shape="square"), ["obstacle_shape='square'"]),
        (dict(obstacle_stretch=7.0), ["obstacle_radius*obstacle_stretch=14", "inlet_length=12"]),
        (dict(duct_height=0.0), ["duct_height=0.0"]),
    ],
)
def test_device_rejects_bad_parameters(kw, words):
    with pytest.raises(ValueError) as err:
        build_device(**kw)
    for w in words:
        assert w in str(err.value)


def test_box_and_duct_reject_bad_parameters():
    with pytest.raises(ValueError, match="upper"):
        build_box([0, 0, 0], [1, -1, 1])
    with pytest.raises(ValueError, match="inlet_face='w-'"):
        build_box([0, 0, 0], [1, 1, 1], inlet_face="w-")
    with pytest.raises(ValueError, match="refine_near_plane"):
        build_box([0, 0, 0], [1, 1, 1], refine_near_plane=("z-", 0.1))
    with pytest.raises(ValueError, match="length=-2"):
        build_duct(length=-2)


# --------------------------------------------------------------------------- outline
def test_device_outline_matches_geometry():
    p = dict(duct_width=8.0, inlet_length=10.0, diffuser_length=6.0, diffuser_angle_deg=30.0,
             obstacle_radius=1.5, obstacle_stretch=2.0)
    lower, upper, inlet, outlet, obstacle = device_outline(p)
    y_out = 4 + 6 * math.tan(math.radians(30))
    np.testing.assert_allclose(lower, [[-10, -4], [0, -4], [6, -y_out]], atol=1e-14)
    np.testing.assert_allclose(upper[:, 1], -lower[:, 1])
    assert np.ptp(inlet[:, 1]) == pytest.approx(8.0) and np.ptp(outlet[:, 1]) == pytest.approx(
        2 * y_out)
    np.testing.assert_allclose(obstacle[0], obstacle[-1])
    assert obstacle[:, 0].min() == pytest.approx(-3.0) and obstacle[:, 0].max() == pytest.approx(0)
    assert np.abs(obstacle[:, 1]).max() == pytest.approx(1.5)
    assert len(device_outline({**p, "obstacle_shape": "none"})) == 4
    duct_lines = device_outline({"builder": "duct", "width": 6.0, "length": 10.0})
    np.testing.assert_allclose(duct_lines[0], [[-5, -3], [5, -3]])


def test_outline_from_mesh_params(device_periodic):
    lines = device_outline(device_periodic.params)
    allpts = np.vstack(lines)
    xy = device_periodic.points[:, :2]
    # The mesh fills exactly the outlined region's bounding box.
    np.testing.assert_allclose(allpts.min(axis=0), xy.min(axis=0), atol=1e-9)
    np.testing.assert_allclose(allpts.max(axis=0), xy.max(axis=0), atol=1e-9)


# --------------------------------------------------------------------------- cache
def test_cached_mesh_identical_and_keyed(tmp_path, monkeypatch):
    params = dict(width=4.0, height=2.0, length=6.0, h=0.6)
    first = cached_mesh("duct", params, cache_dir=tmp_path)
    files = list(tmp_path.glob("*.npz"))
    assert len(files) == 1

    @functools.wraps(box_module.build_duct)
    def no_rebuild(**kw):
        raise AssertionError("cache miss")

    monkeypatch.setattr(box_module, "build_duct", no_rebuild)
    again = cached_mesh("duct", params, cache_dir=tmp_path)
    np.testing.assert_array_equal(first.points, again.points)
    np.testing.assert_array_equal(first.tets, again.tets)
    for k in first.boundaries:
        np.testing.assert_array_equal(first.boundaries[k], again.boundaries[k])
    assert first.params == again.params and again.periodic is None
    # A mesh's own params hit the same entry; defaults filled in give the same key.
    cached_mesh("duct", first.params, cache_dir=tmp_path)
    assert cache_key("duct", params) == cache_key("duct", {**params, "z_periodic": False})
    assert cache_key("duct", params) != cache_key("duct", {**params, "h": 0.5})
    assert cache_key("duct", params) != cache_key("box", {"lower": [0, 0, 0], "upper": [1, 1, 1]})
    with pytest.raises(ValueError, match="unknown parameter 'hh'"):
        cache_key("duct", {"hh": 1})
    box_params = {"lower": (0, 0, 0), "upper": [1.0, 1.0, 1.0], "h": 0.5}
    b1 = cached_mesh("box", box_params, cache_dir=tmp_path)
    b2 = cached_mesh("box", b1.params, cache_dir=tmp_path)  # tuples/lists hash alike
    np.testing.assert_array_equal(b1.tets, b2.tets)
    assert len(list(tmp_path.glob("box-*.npz"))) == 1


def test_cached_mesh_periodic_env_dir_and_corrupt_entry(tmp_path, monkeypatch):
    monkeypatch.setenv("CAPSORT_CACHE", str(tmp_path / "env"))
    params = dict(width=4.0, height=2.0, length=4.0, h=0.6, z_periodic=True)
    first = cached_mesh("duct", params)
    (entry,) = (tmp_path / "env").glob("*.npz")
    again = cached_mesh("duct", params)
    np.testing.assert_array_equal(first.periodic, again.periodic)
    assert again.period == 2.0
    entry.write_bytes(b"not a zip file")
    rebuilt = cached_mesh("duct", params)
    np.testing.assert_array_equal(first.tets, rebuilt.tets)
    assert DomainMesh.load(entry).n_tets == first.n_tets


# --------------------------------------------------------------------------- user mesh files
def write_box_msh(path, groups=("inlet", "outlet", "wall"), version=4.1, n_wall=5, order=1):
    """A 2 x 1 x 1 box: inlet x = 0, outlet x = 2, the rest (``n_wall`` faces) wall."""
    with gmsh_session("writer") as gmsh:
        vol = gmsh.model.occ.addBox(0, 0, 0, 2, 1, 1)
        gmsh.model.occ.synchronize()
        faces = {}
        for _, tag in gmsh.model.getEntities(2):
            c = gmsh.model.occ.getCenterOfMass(2, tag)
            key = "inlet" if abs(c[0]) < 1e-9 else "outlet" if abs(c[0] - 2) < 1e-9 else "wall"
            faces.setdefault(key, []).append(tag)
        faces["wall"] = faces["wall"][:n_wall]
        for name in groups:
            gmsh.model.addPhysicalGroup(2, faces[name], name=name)
        gmsh.model.addPhysicalGroup(3, [vol], name="fluid")
        gmsh.option.setNumber("Mesh.MeshSizeMax", 0.3)
        gmsh.option.setNumber("Mesh.MshFileVersion", version)
        gmsh.model.mesh.generate(3)
        if order > 1:
            gmsh.model.mesh.setOrder(order)
        gmsh.write(str(path))


@pytest.mark.parametrize("version, order", [(2.2, 1), (4.1, 1), (4.1, 2)])
def test_load_mesh_file_roundtrip(tmp_path, version, order):
    path = tmp_path / "box.msh"
    write_box_msh(path, version=version, order=order)
    m = load_mesh_file(path)
    # Quadratic files are reduced to their corner nodes (every node is a tet vertex).
    np.testing.assert_array_equal(np.unique(m.tets), np.arange(m.n_points))
    assert m.volume() == pytest.approx(2.0, rel=1e-12)
    assert m.boundary_area("inlet") == pytest.approx(1.0, rel=1e-12)
    assert m.boundary_area("outlet") == pytest.approx(1.0, rel=1e-12)
    assert m.boundary_area("wall") == pytest.approx(8.0, rel=1e-12)
    assert signed_volumes(m).min() > 0
    assert_groups_partition_boundary(m)
    assert m.params["builder"] == "file"
    cached = cached_mesh("file", {"path": str(path)}, cache_dir=tmp_path / "c")
    np.testing.assert_array_equal(cached.tets, m.tets)


def test_load_mesh_file_errors(tmp_path):
    missing = tmp_path / "no_inlet.msh"
    write_box_msh(missing, groups=("outlet", "wall"))
    expected = r"mesh file .*no_inlet\.msh has no physical group 'inlet'"
    with pytest.raises(ValueError, match=expected):
        load_mesh_file(missing)
    with pytest.raises(FileNotFoundError, match="nowhere.msh"):
        load_mesh_file(tmp_path / "nowhere.msh")
    open_side = tmp_path / "open_side.msh"
    write_box_msh(open_side, n_wall=3)
    with pytest.raises(ValueError, match="open_side.msh: .* boundary triangles belong to no"):
        load_mesh_file(open_side)
    garbage = tmp_path / "garbage.msh"
    garbage.write_text("this is not a mesh\n")
    with pytest.raises(ValueError, match="garbage.msh"):
        load_mesh_file(garbage)


def _segment_distance(P, A, B):
    """Distance from points (n, 3) to the segments A-B (m, 3): (n, m)."""
    AB = B - A
    t = np.einsum("nmk,mk->nm", P[:, None, :] - A[None], AB) / np.einsum("mk,mk->m", AB, AB)
    t = np.clip(t, 0.0, 1.0)
    return np.linalg.norm(P[:, None, :] - (A[None] + t[..., None] * AB[None]), axis=2)


def _brute_force_distance(P, A, B, C):
    """Distance to triangles by the plane where the foot is inside, else the edges."""
    n = np.cross(B - A, C - A)
    n /= np.linalg.norm(n, axis=1)[:, None]
    h = np.einsum("nmk,mk->nm", P[:, None, :] - A[None], n)
    foot = P[:, None, :] - h[..., None] * n[None]
    inside = np.ones(h.shape, dtype=bool)
    for U, V in ((A, B), (B, C), (C, A)):  # foot on the inner side of each edge
        inside &= np.einsum("nmk,mk->nm", np.cross(V - U, foot - U[None]), n) >= 0.0
    edge = np.minimum(np.minimum(_segment_distance(P, A, B), _segment_distance(P, B, C)),
                      _segment_distance(P, C, A))
    return np.where(inside, np.minimum(np.abs(h), edge), edge).min(axis=1)


def test_boundary_distance_equals_brute_force_on_the_device_walls():
    """Walls of graded size (0.5 to 1.2): the hierarchy's search equals a sweep over
    every triangle, for points in the fluid, inside the obstacle (mirror points) and
    outside the device's bounding box."""
    from capsort.geometry.distance import BoundaryDistance

    mesh = build_device(**COARSE)
    walls = BoundaryDistance(mesh)
    rng = np.random.default_rng(3)
    lo, hi = mesh.points.min(axis=0), mesh.points.max(axis=0)
    P = rng.uniform(lo - 1.5, hi + 1.5, size=(400, 3))
    tri = mesh.boundaries["wall"]
    A, B, C = (mesh.points[tri[:, i]] for i in range(3))
    exact = np.concatenate([_brute_force_distance(chunk, A, B, C)
                            for chunk in np.array_split(P, 8)])
    assert np.max(np.abs(walls.query(P)[0] - exact)) < 1e-12
    # A search radius prunes without changing what it finds: exact within it, inf
    # beyond; the same with one radius per point, and for the signed distance.
    d, n = walls.query(P, bound=0.6)
    within = exact < 0.6
    assert np.max(np.abs(d[within] - exact[within])) < 1e-12
    assert np.all(np.isinf(d[~within])) and np.all(n[~within] == 0.0)
    radius = rng.uniform(0.2, 2.0, len(P))
    d = walls.query(P, bound=radius)[0]
    within = exact < radius
    assert np.max(np.abs(d[within] - exact[within])) < 1e-12 and np.all(np.isinf(d[~within]))
    signed = walls.signed_query(P)
    assert np.array_equal(walls.signed_query(P, bound=exact * (1 + 1e-9) + 1e-12), signed)
    with pytest.raises(ValueError, match="bound"):
        walls.signed_query(P, bound=0.5 * exact)


def test_boundary_distance_is_exact_near_walls():
    """Distance to the walls of a box vs the analytic distance (any point within 0.5)."""
    from capsort.geometry.distance import BoundaryDistance

    mesh = build_box((0, 0, 0), (2, 3, 4), h=0.7)
    rng = np.random.default_rng(1)
    P = rng.uniform([0, 0, 0], [2, 3, 4], size=(3000, 3))
    faces = np.stack([P[:, 0], 2 - P[:, 0], P[:, 1], 3 - P[:, 1], P[:, 2], 4 - P[:, 2]])
    exact = faces.min(axis=0)
    d, n = BoundaryDistance(mesh).query(P)
    near = exact < 0.5
    assert np.max(np.abs(d - exact)) < 1e-12  # every point, near the walls or not
    # the unit vector points from the wall into the domain
    k = np.argmin(faces, axis=0)
    inward = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])[k]
    assert np.all(np.einsum("ij,ij->i", n[near], inward[near]) > 1 - 1e-9)


def test_edge_size_refines_the_obstacles_rear_corners_only():
    """``h_edge`` sets the wall triangles' size along the obstacle's two rear corners
    (x = 0, y = ±2, along z) and leaves the obstacle's front and the middle of its
    flat back at ``h_min``; without it
    the mesh parameters (the cache key) are those of before."""
    mesh = build_device(h_max=1.6, h_min=0.5, h_edge=0.12)
    assert mesh.params["h_edge"] == 0.12
    assert "h_edge" not in build_device(**COARSE).params
    tri = mesh.boundaries["wall"]
    P = mesh.points
    centroid = P[tri].mean(axis=1)
    edge = np.linalg.norm(P[tri[:, 1]] - P[tri[:, 0]], axis=1)
    to_corner = np.hypot(centroid[:, 0], np.abs(centroid[:, 1]) - 2.0)
    at_corner = to_corner < 0.1
    on_circle = np.abs(np.hypot(centroid[:, 0], centroid[:, 1]) - 2.0) < 0.05
    front = on_circle & (centroid[:, 0] < -1.5)
    assert at_corner.sum() > 50
    assert np.median(edge[at_corner]) < 1.5 * 0.12
    assert np.median(edge[front]) > 0.6 * 0.5
    # the flat back's middle, where the half-mesh's mirror plane cuts it, is not a corner
    back_middle = (np.abs(centroid[:, 0]) < 1e-9) & (np.abs(centroid[:, 1]) < 0.5)
    assert np.median(edge[back_middle]) > 0.6 * 0.5
    # beyond the corners' zone the mesh is the plain one: the diffuser's end keeps
    # h_max's size (the field capped the whole device at h_min before: 3.6x the
    # vertices at h_edge 0.08, 1.8x now)
    plain = build_device(h_max=1.6, h_min=0.5)
    assert _far_wall_edge(plain) > 0.8 * 1.6
    assert _far_wall_edge(mesh) == pytest.approx(_far_wall_edge(plain), rel=0.1)
    # GGEM's h (which sets α) is measured in the upper gap, which the corner's graded
    # zone overlaps: its many small edges are left out, so h stays that of h_min
    # (without that: 0.20 against 0.67 at h_edge 0.08, α 3.5 instead of 1.05, and the
    # FE, at 0.5 along the path, lost a capsule 6 % of its volume per flow time).
    h_plain, h_all, h_kept = _gap_edge_lengths(plain, mesh)
    assert h_all < 0.5 * h_plain
    assert h_kept == pytest.approx(h_plain, rel=0.1), (h_kept, h_plain)


def _wall_edges(mesh, where):
    """Edge lengths of the wall triangles whose centroids satisfy ``where (n, 3) -> bool``."""
    t = mesh.boundaries["wall"]
    c = mesh.points[t].mean(axis=1)
    e = np.linalg.norm(mesh.points[t[:, 1]] - mesh.points[t[:, 0]], axis=1)
    return e[where(c)]


def _far_wall_edge(mesh):
    """Median wall edge at the diffuser's end (x > 8), where the plain mesh has ``h_max``."""
    return np.median(_wall_edges(mesh, lambda c: c[:, 0] > 8.0))


def test_obstacle_band_refines_the_obstacle_and_stops_at_its_reach():
    """``h_obstacle`` sets the size of the obstacle's wall triangles (its curved
    front) and leaves the diffuser's end at ``h_max``: its field says nothing
    beyond its reach (without ``StopAtDistMax`` it would return ``h_min`` there
    and cap the whole device at it).  Without it the parameters (the cache key)
    are those of before."""
    mesh = build_device(h_max=1.6, h_min=0.5, h_obstacle=0.3)
    plain = build_device(h_max=1.6, h_min=0.5)
    assert mesh.params["h_obstacle"] == 0.3 and "h_obstacle" not in plain.params

    def front(c):
        return (np.abs(np.hypot(c[:, 0], c[:, 1]) - 2.0) < 0.05) & (c[:, 0] < -0.5)

    assert np.median(_wall_edges(mesh, front)) < 1.3 * 0.3
    assert np.median(_wall_edges(plain, front)) > 0.6 * 0.5
    assert _far_wall_edge(plain) > 0.8 * 1.6
    assert _far_wall_edge(mesh) == pytest.approx(_far_wall_edge(plain), rel=0.1)
    with pytest.raises(ValueError, match="h_obstacle"):
        build_device(h_max=1.6, h_min=0.5, h_obstacle=0.0)
    # GGEM's h is measured in the upper gap, which the band fills to a third: its
    # small edges are left out (refined_zone), so α stays that of h_min
    h_plain, h_all, h_kept = _gap_edge_lengths(plain, mesh)
    # measured: plain 0.671, with the band 0.445, the band left out 0.643 (−4 %: the
    # graded elements beyond the reach); 10 %, as for h_edge, is 10 % in α
    assert h_all < 0.8 * h_plain  # the band does change the gap's median edge
    assert h_kept == pytest.approx(h_plain, rel=0.1), (h_kept, h_plain)


def _gap_edge_lengths(plain, refined):
    """GGEM's measured ``h`` in the upper gap: plain mesh, refined with and without the zones."""
    import capsort
    from capsort.geometry.device_refinement import refined_zone
    from capsort.scenes.bounded import alpha_probe
    from capsort.solvers.ggem import ggem_parameters

    probe = alpha_probe(capsort.load_case({"scene": {"kind": "device"}}).scene, None)
    assert refined_zone(plain.params) is None
    return tuple(ggem_parameters(m, None, None, *probe, exclude=zone)[2] for m, zone in
                 ((plain, None), (refined, None), (refined, refined_zone(refined.params))))


def test_edge_radius_rounds_the_rear_corners():
    """``edge_radius`` fillets the obstacle's rear corners: the fluid gains
    ``2 ρ² (1 − π/4) H`` (the mesh's volume follows the exact one as closely as the
    sharp device's does, 2e-4 relative), and with the fillet resolved (``h_edge`` =
    ρ/3) the curved front and the flat back are one smooth wall patch."""
    from capsort.geometry.device import device_volume
    from capsort.geometry.distance import smooth_patches

    sharp = build_device(h_max=1.6, h_min=0.5)
    round_ = build_device(h_max=1.6, h_min=0.5, edge_radius=0.2, h_edge=0.07)
    assert round_.params["edge_radius"] == 0.2 and "edge_radius" not in sharp.params
    gain = device_volume(round_.params) - device_volume(sharp.params)
    assert gain == pytest.approx(2 * 0.2**2 * (1 - np.pi / 4) * 4.0, rel=1e-12)
    assert round_.volume() == pytest.approx(device_volume(round_.params), rel=2e-4)
    assert len(smooth_patches(round_)) == len(smooth_patches(sharp)) - 1
    with pytest.raises(ValueError, match="edge_radius"):
        build_device(**COARSE, edge_radius=1.5)


def test_signed_distance_has_the_right_side_round_the_obstacles_rear_corners():
    """Points near the obstacle's two 90° rear edges (x = 0, y = ±2): the sign of
    :meth:`BoundaryDistance.signed_query` says solid exactly inside the half-disc
    (points within 0.03 of its faceted arc, where a chord's sagitta of ~0.016 blurs
    the answer, left out).  The nearest triangle's own plane, used before, got 39 of
    ~3900 such points wrong (fluid above an edge taken for solid)."""
    from capsort.geometry.distance import BoundaryDistance

    mesh = build_device(**COARSE)
    walls = BoundaryDistance(mesh)
    rng = np.random.default_rng(0)
    n = 4000
    y = rng.uniform(1.2, 2.8, n) * rng.choice([-1.0, 1.0], n)
    P = np.column_stack([rng.uniform(-0.8, 0.8, n), y, rng.uniform(-1.7, 1.7, n)])
    r = np.hypot(P[:, 0], P[:, 1])
    solid = (P[:, 0] < 0.0) & (r < 2.0)
    clear = ~((P[:, 0] < 0.0) & (np.abs(r - 2.0) < 0.03))
    s = walls.signed_query(P)
    assert clear.sum() > 3500
    assert np.array_equal(s[clear] < 0.0, solid[clear])
    assert np.allclose(np.abs(s), walls.query(P)[0], rtol=0, atol=1e-14)
