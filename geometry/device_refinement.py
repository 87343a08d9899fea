"""Local refinement of the device mesh at the obstacle (``h_edge``, ``h_obstacle``).

A capsule passing the obstacle needs finer elements than ``h_min`` in two
places: at the obstacle's rear corners, which it wraps within a few hundredths
of a radius, and in a band along the obstacle, where it slides.  This module
holds the two gmsh size fields (each graded to ``h_min`` and silent beyond its
reach), the zones they refine as predicates on points (to keep their small
edges out of the measured element size that sets GGEM's ``α`` and the wall
images' range), and the sizes a case file gets by default (``auto``).  The
device itself is built in :mod:`capsort.geometry.device`.  Lengths in ``a``.
"""

from __future__ import annotations

import numpy as np

from .box import SIZE_GROWTH

# Width of the ``h_obstacle`` band (units a): a capsule's radius, so that a
# capsule sliding along the obstacle has its near half inside it.
OBSTACLE_BAND = 1.0
# What a capsule passing the obstacle needs of the mesh there (the case files'
# ``auto`` sizes, :func:`auto_local_sizes`), measured at mesh 1.6/0.5:
# - along the obstacle, elements of 0.35: the P2 flow's weak divergence on the 0.5
#   elements changed the stiff capsule's volume by +0.5 % over its trajectory, 0.16 %
#   in all with the band (benchmarks/results/fe_divergence.md, docs/reproduction.md);
# - at the rear corners, 0.08: a capsule wraps them within 0.01-0.04 of the edge,
#   where no plane image applies, so the FE carries the wall remainder there
#   (README "Device runs"; 0.04 moved the stiff capsule by +0.2 % for 1.5x the FE unknowns).
AUTO_H_OBSTACLE = 0.35
AUTO_H_EDGE = 0.08


def auto_local_sizes(h_min: float) -> dict:
    """The local element sizes a device mesh of base size ``h_min`` gets by default.

    ``{"h_edge": …, "h_obstacle": …}``, each only where it is finer than
    ``h_min`` (a finer base mesh needs no band, and no corner zone below 0.08).
    """
    return {key: size for key, size in (("h_edge", AUTO_H_EDGE),
                                        ("h_obstacle", AUTO_H_OBSTACLE)) if size < h_min}


def rear_corner_curves(gmsh, r: float, y0: float, reach: float = 0.0) -> list[int]:
    """Curves along z at ``x = 0`` within ``reach`` of the obstacle's rear corners ``y0 ± r``.

    Before a fillet these are the two corners themselves; after one of radius
    ρ, the lines where each fillet meets the flat back (within ``reach = 2ρ``:
    against the curved front the tangent line lies a little beyond ρ).  The bound in
    y leaves out the back's own edge on a mirror plane and the diffuser's corners.
    """
    curves = []
    for _, c in gmsh.model.getEntities(1):
        x0, y_lo, z0, x1, y_hi, z1 = gmsh.model.getBoundingBox(1, c)
        if (abs(x0) < 1e-6 and abs(x1) < 1e-6 and y_hi - y_lo < 1e-6 and z1 - z0 > 1e-6
                and abs(abs(y_lo - y0) - r) <= reach + 1e-6):
            curves.append(c)
    if not curves:  # pragma: no cover - OCC invariant
        raise RuntimeError("could not find the obstacle's rear corners")
    return curves


def edge_grading(h_edge: float, h_min: float, growth: float = SIZE_GROWTH) -> float:
    """Distance from a rear corner at which the ``h_edge`` size field reaches ``h_min``."""
    return h_edge + (h_min - h_edge) / growth


def _local_size_field(gmsh, entities: str, tags, sampling: int, size: float, h_min: float,
                      inner: float, reach: float) -> int:
    """Size ``size`` within ``inner`` of the entities, rising to ``h_min`` at ``reach``.

    ``entities``: ``"CurvesList"`` or ``"SurfacesList"``.  The field says nothing
    beyond its reach (``StopAtDistMax``): a Threshold returns ``SizeMax`` there,
    and as one of the ``Min`` fields it capped the whole device at ``h_min`` (3×
    the velocity DOFs at mesh 1.6/0.5).
    """
    field = gmsh.model.mesh.field
    dist = field.add("Distance")
    field.setNumbers(dist, entities, tags)
    field.setNumber(dist, "Sampling", sampling)
    f = field.add("Threshold")
    for key, value in (("InField", dist), ("SizeMin", size), ("SizeMax", h_min),
                       ("DistMin", inner), ("DistMax", reach), ("StopAtDistMax", 1)):
        field.setNumber(f, key, value)
    return f


def edge_size_field(gmsh, r: float, y0: float, edge_radius: float, h_edge: float,
                    h_min: float) -> int:
    """Size ``h_edge`` at the obstacle's rear corners (its edges along z), graded to ``h_min``."""
    curves = rear_corner_curves(gmsh, r, y0, 2.0 * edge_radius)
    return _local_size_field(gmsh, "CurvesList", curves, 100, h_edge, h_min, h_edge,
                             edge_grading(h_edge, h_min))


def band_reach(h_band: float, h_min: float, growth: float = SIZE_GROWTH) -> float:
    """Distance from the obstacle at which the ``h_obstacle`` band reaches ``h_min``."""
    return OBSTACLE_BAND + max(h_min - h_band, 0.0) / growth


def band_size_field(gmsh, faces, h_band: float, h_min: float) -> int:
    """Size ``h_band`` within :data:`OBSTACLE_BAND` of the surfaces ``faces``, graded to h_min."""
    return _local_size_field(gmsh, "SurfacesList", faces, 60, h_band, h_min, OBSTACLE_BAND,
                             band_reach(h_band, h_min))


def edge_zone(params: dict):
    """Where ``h_edge`` refines the mesh: a predicate on points ``(n, 3) -> (n,) bool``.

    True within the size field's reach (:func:`edge_grading`, plus the fillet's
    size) of the obstacle's two rear corners (the lines x = 0,
    y = offset ± r); None for a device mesh without ``h_edge``.  Used to keep
    the corners' refinement out of the measured ``h`` that sets GGEM's ``α``.
    """
    if params.get("builder") != "device" or "h_edge" not in params:
        return None
    reach = (edge_grading(params["h_edge"], params["h_min"],
                           params.get("size_growth", SIZE_GROWTH))
             + 2.0 * params.get("edge_radius", 0.0))
    r, y0 = params["obstacle_radius"], params.get("obstacle_offset", 0.0)
    corners = np.array([[0.0, y0 - r], [0.0, y0 + r]])

    def inside(points):
        xy = np.asarray(points, dtype=float)[:, None, :2]
        return np.min(np.linalg.norm(xy - corners[None], axis=2), axis=1) < reach

    return inside


def band_zone(params: dict, samples: int = 4000):
    """Where ``h_obstacle`` refines the mesh: a predicate on points ``(n, 3) -> (n,) bool``.

    True within the band field's reach (:func:`band_size_field`) of the
    obstacle's surface (in the plane: the obstacle spans the duct's height);
    None for a device mesh without ``h_obstacle``.  The outline (the
    half-ellipse and its flat back) is sampled ``samples`` times, so the reach
    is met to its spacing (~0.003 a), on the generous side.
    """
    if params.get("builder") != "device" or "h_obstacle" not in params:
        return None
    from scipy.spatial import cKDTree

    reach = band_reach(params["h_obstacle"], params["h_min"],
                       params.get("size_growth", SIZE_GROWTH))
    r, xi = params["obstacle_radius"], params.get("obstacle_stretch", 1.0)
    y0 = params.get("obstacle_offset", 0.0)
    theta = np.linspace(0.5 * np.pi, 1.5 * np.pi, samples // 2)
    front = np.column_stack([r * xi * np.cos(theta), y0 + r * np.sin(theta)])
    back = np.column_stack([np.zeros(samples // 2), np.linspace(y0 - r, y0 + r, samples // 2)])
    outline = cKDTree(np.vstack([front, back]))
    spacing = np.pi * r * max(xi, 1.0) / (samples // 2)

    def inside(points):
        return outline.query(np.asarray(points, dtype=float)[:, :2])[0] < reach + spacing

    return inside


def refined_zone(params: dict):
    """The device's locally refined zones (``h_edge``, ``h_obstacle``) as one predicate.

    None when the mesh has neither.  Used to keep their small elements out of
    the measured ``h`` that sets GGEM's ``α``: ``α`` must suit the elements
    the smoothed forces meet along the whole path (``h_min``), not the
    finest spot, and so must the wall images' range, which is counted in
    the same ``h`` (at mesh 1.6/0.5 the band's edges made it 0.564 instead of
    0.650: α 1.25 instead of 1.09, an image range of 1.69 instead of 1.95).
    """
    zones = [z for z in (edge_zone(params), band_zone(params)) if z is not None]
    if not zones:
        return None
    return lambda points: np.logical_or.reduce([z(points) for z in zones])
