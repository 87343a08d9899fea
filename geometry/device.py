"""The sorting device of Zhu, Rorai, Mitra & Brandt (2014): duct, obstacle, diffuser.

Geometry (DESIGN.md §6), lengths in units of the capsule radius ``a``:

* straight duct ``x in [-inlet_length, 0]``, ``|y| <= W/2``, ``|z| <= H/2``;
* diffuser ``x in [0, diffuser_length]`` whose side walls diverge at
  ``diffuser_angle_deg``: ``|y| <= W/2 + x tan(angle)``, same height;
* obstacle: a half elliptic cylinder spanning the full height, symmetric about
  ``y = 0``, flat face on the junction plane ``x = 0``, curved side upstream,
  semi-axes ``obstacle_radius`` along y and ``obstacle_radius * obstacle_stretch``
  along x (so it occupies ``x in [-r*stretch, 0]``).

The mesh is an OpenCASCADE extrusion along z of the 2D section ``z = -H/2``.
"""

from __future__ import annotations

import math

import numpy as np

from .box import SIZE_GROWTH, _positive
from .device_refinement import band_size_field, edge_size_field, rear_corner_curves
from .mesh import DomainMesh
from .symmetry import mirror_y
from .user_mesh import gmsh_session, model_to_domain_mesh, set_mesh_size_options

OBSTACLE_SHAPES = ("semicircle", "none")
def validate_device_params(
    *,
    duct_width,
    duct_height,
    inlet_length,
    obstacle_shape,
    obstacle_radius,
    obstacle_stretch,
    diffuser_angle_deg,
    diffuser_length,
    h_max,
    h_min,
    refine_halfwidth,
    obstacle_offset=0.0,
) -> None:
    """Raise ``ValueError`` naming the first inconsistent device parameter."""
    for name, value in (
        ("duct_width", duct_width),
        ("duct_height", duct_height),
        ("inlet_length", inlet_length),
        ("diffuser_length", diffuser_length),
        ("h_max", h_max),
        ("h_min", h_min),
        ("refine_halfwidth", refine_halfwidth),
    ):
        _positive(name, value)
    if obstacle_shape not in OBSTACLE_SHAPES:
        raise ValueError(
            f"obstacle_shape={obstacle_shape!r} must be one of {', '.join(OBSTACLE_SHAPES)}"
        )
    try:
        angle_ok = 0.0 < float(diffuser_angle_deg) < 90.0
    except (TypeError, ValueError):
        angle_ok = False
    if not angle_ok:
        raise ValueError(f"diffuser_angle_deg={diffuser_angle_deg!r} must lie in (0, 90)")
    if h_min > h_max:
        raise ValueError(f"h_min={h_min} must not exceed h_max={h_max}")
    if obstacle_shape != "none":
        _positive("obstacle_radius", obstacle_radius)
        _positive("obstacle_stretch", obstacle_stretch)
        if obstacle_radius + abs(obstacle_offset) >= duct_width / 2:
            raise ValueError(
                f"obstacle_radius={obstacle_radius:g} (offset {obstacle_offset:g}) must be "
                f"smaller than duct_width/2={duct_width / 2:g} (the gaps would close)"
            )
        depth = obstacle_radius * obstacle_stretch
        if depth >= inlet_length:
            raise ValueError(
                f"obstacle_radius*obstacle_stretch={depth:g} must be smaller than "
                f"inlet_length={inlet_length:g} (the obstacle must fit in the inlet duct)"
            )


def _add_half_ellipse(occ, z0: float, r: float, stretch: float, y0: float = 0.0) -> int:
    """Half-ellipse surface ``x <= 0`` centred at ``y0`` (semi-axes ``r*stretch``, ``r``)."""
    rx = r * stretch
    if rx >= r:
        disk = occ.addDisk(0.0, y0, z0, rx, r)
    else:
        # OCC wants the major radius first: put it along y.
        disk = occ.addDisk(0.0, y0, z0, r, rx, zAxis=[0, 0, 1], xAxis=[0, 1, 0])
    pad = r + 1.0
    half_plane = occ.addRectangle(-rx - pad, y0 - pad, z0, rx + pad, 2 * pad)
    out, _ = occ.intersect([(2, disk)], [(2, half_plane)])
    return out[0][1]


def _classify_faces(gmsh, *, x_in, x_out, z_lo, z_hi, scale) -> dict[str, list[int]]:
    """Sort the surfaces of the extruded volume by their bounding boxes."""
    tol = 1e-7 * scale
    faces = {"inlet": [], "outlet": [], "wall": [], "z-": [], "z+": [], "mirror": []}
    for _, tag in gmsh.model.getEntities(2):
        x0, y0, z0, x1, y1, z1 = gmsh.model.getBoundingBox(2, tag)
        if abs(y0) < tol and abs(y1) < tol:
            faces["mirror"].append(tag)
        elif abs(z0 - z_lo) < tol and abs(z1 - z_lo) < tol:
            faces["z-"].append(tag)
        elif abs(z0 - z_hi) < tol and abs(z1 - z_hi) < tol:
            faces["z+"].append(tag)
        elif abs(x0 - x_in) < tol and abs(x1 - x_in) < tol:
            faces["inlet"].append(tag)
        elif abs(x0 - x_out) < tol and abs(x1 - x_out) < tol:
            faces["outlet"].append(tag)
        else:
            faces["wall"].append(tag)
    return faces


def build_device(
    *,
    duct_width: float = 8.0,
    duct_height: float = 4.0,
    inlet_length: float = 12.0,
    obstacle_shape: str = "semicircle",
    obstacle_radius: float = 2.0,
    obstacle_stretch: float = 1.0,
    diffuser_angle_deg: float = 45.0,
    diffuser_length: float = 12.0,
    z_periodic: bool = False,
    h_max: float = 0.8,
    h_min: float = 0.25,
    refine_halfwidth: float = 2.5,
    obstacle_offset: float = 0.0,
    h_edge: float | None = None,
    h_obstacle: float | None = None,
    edge_radius: float = 0.0,
    verbose: bool = False,
) -> DomainMesh:
    """Tetrahedral mesh of the sorting device (duct + obstacle + diffuser).

    Parameters
    ----------
    duct_width, duct_height : float
        Width ``W`` (y) and height ``H`` (z) of the inlet duct (units of ``a``).
    inlet_length : float
        Length of the straight duct upstream of the junction ``x = 0``; the
        ``inlet`` face is ``x = -inlet_length``.
    obstacle_shape : {"semicircle", "none"}
        Half (elliptic) cylinder at the junction, or no obstacle.
    obstacle_radius : float
        Semi-axis ``r`` along y (the gaps are ``W/2 - r`` wide).
    obstacle_stretch : float
        ``ξ``: the semi-axis along x is ``r * ξ`` (1: semicircle).
    diffuser_angle_deg : float
        Half-angle of the diffuser walls, in (0, 90) degrees.
    diffuser_length : float
        The ``outlet`` face is ``x = diffuser_length``, width
        ``W + 2 diffuser_length tan(angle)``.
    z_periodic : bool
        If true the faces ``z = ±H/2`` are periodic and belong to no boundary
        group; ``periodic`` holds ``(slave, master)`` node pairs with
        ``x[slave] = x[master] + (0, 0, H)`` (slave on ``z = +H/2``),
        ``period = H``.
    h_max : float
        Largest element size (units of ``a``).
    h_min : float
        Element size along the capsules' path, namely
        (i) within the gap width ``W/2 - r`` of the obstacle surface (the gaps
        and the obstacle's front), (ii) in the inlet corridor
        ``|y| < refine_halfwidth``, ``x <= 0``, and (iii) at the junction; in the
        diffuser the size grows with the local width, ``h_min * w(x)/W``, as the
        flow there slows down and spreads like ``W/w(x)``. Sizes grow at rate
        :data:`capsort.geometry.box.SIZE_GROWTH` away from refined regions and
        are capped at ``h_max``.
    refine_halfwidth : float
        Half-width of the refined inlet corridor (units of ``a``).
    h_edge : float, optional
        Element size at the obstacle's rear corners (the two edges along z where
        its flat back meets its curved front), graded to ``h_min`` at
        :data:`capsort.geometry.box.SIZE_GROWTH`; default ``h_min`` there.  A
        capsule passing a corner within a fraction of ``h_min`` leaves a wall
        remainder that varies on its distance to the corner, which the plane
        images cannot take (no finite image system exists for a 90° wedge).
    h_obstacle : float, optional
        Element size within
        :data:`capsort.geometry.device_refinement.OBSTACLE_BAND` of the obstacle's surface,
        graded to ``h_min`` at :data:`capsort.geometry.box.SIZE_GROWTH`; default
        ``h_min`` there.  A capsule sliding along the obstacle lies inside that
        band, and the P2 flow's pointwise divergence there (Taylor–Hood is
        divergence-free only weakly, an error ``O(h²)``) is what changes its
        volume (``benchmarks/results/fe_divergence.md``).
    obstacle_offset : float
        Lateral offset ``ε`` of the obstacle's centre from ``y = 0`` (a
        fabrication imperfection).  With ``ε = 0`` the half ``y >= 0`` is meshed
        and reflected, so the mesh is exactly mirror-symmetric; otherwise the
        whole section is meshed.
    verbose : bool
        Print gmsh's messages.

    Returns
    -------
    DomainMesh
        Linear, positively oriented tets with groups ``inlet``, ``outlet`` and
        ``wall`` (side walls, top/bottom unless periodic, obstacle); ``params``
        records every argument (``builder="device"``) and ``size_growth``.

    Raises
    ------
    ValueError
        Naming the parameter, for non-positive lengths or sizes, an angle
        outside (0, 90), an obstacle that closes the gaps or does not fit.
    """
    kw = dict(
        duct_width=duct_width, duct_height=duct_height, inlet_length=inlet_length,
        obstacle_shape=obstacle_shape, obstacle_radius=obstacle_radius,
        obstacle_stretch=obstacle_stretch, diffuser_angle_deg=diffuser_angle_deg,
        diffuser_length=diffuser_length, h_max=h_max, h_min=h_min,
        refine_halfwidth=refine_halfwidth,
    )
    validate_device_params(**kw, obstacle_offset=obstacle_offset)
    W, H, L_in, L_d = map(float, (duct_width, duct_height, inlet_length, diffuser_length))
    r, xi = float(obstacle_radius), float(obstacle_stretch)
    h_max, h_min, rhw = float(h_max), float(h_min), float(refine_halfwidth)
    has_obstacle = obstacle_shape != "none"
    tan = math.tan(math.radians(float(diffuser_angle_deg)))
    params = {"builder": "device", **{k: (v if isinstance(v, str) else float(v))
                                      for k, v in kw.items()}}
    params["z_periodic"] = bool(z_periodic)
    offset = float(obstacle_offset)
    symmetric = offset == 0.0
    if not symmetric:  # recorded only when used (plots, flow cache keys of the symmetric device)
        params["obstacle_offset"] = offset
    edge_radius = float(edge_radius)
    if edge_radius:  # likewise
        if not 0.0 < edge_radius < 0.5 * min(r, r * xi):
            raise ValueError(f"edge_radius={edge_radius} must lie in (0, radius/2)")
        params["edge_radius"] = edge_radius
    for key, value in (("h_edge", h_edge), ("h_obstacle", h_obstacle)):  # likewise
        if value is not None:
            if not value > 0:
                raise ValueError(f"{key}={value} must be positive")
            params[key] = float(value)
    params["size_growth"] = SIZE_GROWTH
    z0 = -H / 2
    y_out = W / 2 + L_d * tan

    with gmsh_session("device", verbose=verbose) as gmsh:
        occ = gmsh.model.occ
        corners = [(-L_in, -W / 2), (0.0, -W / 2), (L_d, -y_out),
                   (L_d, y_out), (0.0, W / 2), (-L_in, W / 2)]
        pts = [occ.addPoint(x, y, z0) for x, y in corners]
        lines = [occ.addLine(pts[i], pts[(i + 1) % len(pts)]) for i in range(len(pts))]
        section = occ.addPlaneSurface([occ.addCurveLoop(lines)])
        if has_obstacle:
            half = _add_half_ellipse(occ, z0, r, xi, offset)
            cut, _ = occ.cut([(2, section)], [(2, half)])
            section = cut[0][1]
        if symmetric:
            # Mesh the half y >= 0 only and reflect it (mirror_y below): the mesh is then
            # exactly symmetric about y = 0, like the device, and so are its solutions.
            upper = occ.addRectangle(-L_in - 1, 0.0, z0, L_in + L_d + 2, y_out + 1)
            kept, _ = occ.intersect([(2, section)], [(2, upper)])
            section = kept[0][1]
        ext = occ.extrude([(2, section)], 0, 0, H)
        volume = [t for d, t in ext if d == 3][0]
        occ.synchronize()
        if edge_radius and has_obstacle:
            volume = _fillet_rear_corners(gmsh, volume, r, offset, edge_radius)

        faces = _classify_faces(gmsh, x_in=-L_in, x_out=L_d, z_lo=z0, z_hi=H / 2,
                                scale=max(W, H, L_in, L_d))
        obstacle_faces = []
        if has_obstacle:
            # Obstacle faces: the walls inside the obstacle's bounding box (a margin
            # for OCC's padded boxes, well below the gap and the obstacle depth).
            eps = 0.1 * min(W / 2 - r, r * xi, 1e-2)
            for tag in faces["wall"]:
                x0, y0, _, x1, y1, _ = gmsh.model.getBoundingBox(2, tag)
                if (x0 > -r * xi - eps and x1 < eps and y0 > offset - r - eps
                        and y1 < offset + r + eps):
                    obstacle_faces.append(tag)
        if has_obstacle and not obstacle_faces:  # pragma: no cover - OCC invariant
            raise RuntimeError("could not identify the obstacle faces")
        if len(faces["z-"]) != 1 or len(faces["z+"]) != 1 or not faces["inlet"] \
                or not faces["outlet"]:  # pragma: no cover - OCC invariant
            raise RuntimeError(f"unexpected device faces: {faces}")
        periodic_surfaces = None
        walls = list(faces["wall"])
        if z_periodic:
            affine = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, H, 0, 0, 0, 1]
            gmsh.model.mesh.setPeriodic(2, faces["z+"], faces["z-"], affine)
            periodic_surfaces = [(faces["z+"][0], faces["z-"][0])]
        else:
            walls += faces["z-"] + faces["z+"]
        gmsh.model.addPhysicalGroup(2, faces["inlet"], name="inlet")
        gmsh.model.addPhysicalGroup(2, faces["outlet"], name="outlet")
        gmsh.model.addPhysicalGroup(2, sorted(walls), name="wall")
        if symmetric:
            gmsh.model.addPhysicalGroup(2, sorted(faces["mirror"]), name="mirror")
        gmsh.model.addPhysicalGroup(3, [volume], name="fluid")

        fields = _device_size_fields(
            gmsh, obstacle_faces=obstacle_faces, W=W, H=H, L_in=L_in, r=r if has_obstacle else 0,
            tan=tan, h_min=h_min, h_max=h_max, rhw=rhw,
        )
        if h_edge is not None and has_obstacle:
            fields.append(edge_size_field(gmsh, r, offset, edge_radius, h_edge, h_min))
        if h_obstacle is not None and has_obstacle:
            fields.append(band_size_field(gmsh, obstacle_faces, h_obstacle, h_min))
        set_mesh_size_options(gmsh, min(h_min, h_edge or h_min, h_obstacle or h_min), h_max)
        fmin = gmsh.model.mesh.field.add("Min")
        gmsh.model.mesh.field.setNumbers(fmin, "FieldsList", fields)
        gmsh.model.mesh.field.setAsBackgroundMesh(fmin)
        gmsh.model.mesh.generate(3)
        mesh = model_to_domain_mesh(
            gmsh, params=params, source="device mesh",
            periodic_surfaces=periodic_surfaces, period=H if z_periodic else None,
        )
    return mirror_y(mesh, plane_group="mirror") if symmetric else mesh


def _device_size_fields(gmsh, *, obstacle_faces, W, H, L_in, r, tan, h_min, h_max, rhw):
    """Size fields whose minimum is the device's element size (see build_device)."""
    field = gmsh.model.mesh.field
    ramp = (h_max - h_min) / SIZE_GROWTH  # distance over which sizes reach h_max
    fields = []
    # Inlet corridor |y| < rhw, x <= 0 (the Box transition layer grades it).
    f = field.add("Box")
    for key, value in (("XMin", -L_in - ramp - 1), ("XMax", 0.0), ("YMin", -rhw),
                       ("YMax", rhw), ("ZMin", -H), ("ZMax", H), ("VIn", h_min),
                       ("VOut", h_max), ("Thickness", ramp)):
        field.setNumber(f, key, value)
    fields.append(f)
    # Junction and diffuser: h_min at x = 0 over the whole width, growing with
    # the local width w(x)/W downstream and at SIZE_GROWTH upstream.
    f = field.add("MathEval")
    field.setString(
        f, "F",
        f"{h_min!r}*(1 + {tan / (W / 2)!r}*max(x, 0)) + {SIZE_GROWTH!r}*max(-x, 0)",
    )
    fields.append(f)
    if obstacle_faces:
        # Obstacle front and gaps: h_min within the gap width of the obstacle.
        gap = W / 2 - r
        dist = field.add("Distance")
        field.setNumbers(dist, "SurfacesList", obstacle_faces)
        field.setNumber(dist, "Sampling", 60)
        f = field.add("Threshold")
        for key, value in (("InField", dist), ("SizeMin", h_min), ("SizeMax", h_max),
                           ("DistMin", gap), ("DistMax", gap + ramp)):
            field.setNumber(f, key, value)
        fields.append(f)
    return fields


def _fillet_rear_corners(gmsh, volume: int, r: float, y0: float, radius: float) -> int:
    """Round the obstacle's rear corners (the fluid's edges along z at x = 0, y = y0 ± r)."""
    out = gmsh.model.occ.fillet([volume], rear_corner_curves(gmsh, r, y0), [radius])
    gmsh.model.occ.synchronize()
    return [t for d, t in out if d == 3][0]


def device_volume(params: dict) -> float:
    """Exact fluid volume of the device (units of ``a³``), for checks."""
    W, H = params["duct_width"], params["duct_height"]
    L_in, L_d = params["inlet_length"], params["diffuser_length"]
    tan = math.tan(math.radians(params["diffuser_angle_deg"]))
    area = W * L_in + (W + L_d * tan) * L_d  # inlet rectangle + trapezoid
    if params.get("obstacle_shape", "semicircle") != "none":
        area -= 0.5 * np.pi * params["obstacle_radius"] ** 2 * params["obstacle_stretch"]
        # a fillet of radius ρ at a 90° corner gives the fluid ρ²(1 − π/4), two corners
        area += 2.0 * params.get("edge_radius", 0.0) ** 2 * (1.0 - np.pi / 4.0)
    return float(area * H)
