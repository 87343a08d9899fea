"""What a validated scene implies: where capsules start, where outlet_dy is read, which mesh.

Pure functions of the case's sections (:mod:`capsort.io.case`), which uses them
itself while validating (the release points of several capsules must not
overlap).  Lengths in capsule radii ``a``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .case_input import CaseError

if TYPE_CHECKING:
    from .case import Capsule, Scene

__all__ = ["CAPSULE_RADIUS", "UNBOUNDED", "bounding_radius", "release_point",
           "default_release_x", "default_outlet_station", "mesh_request"]

CAPSULE_RADIUS = 1.0  # lengths are in units of the capsule's equilibrium radius

UNBOUNDED = ("shear", "free")  # scene kinds without a mesh


def bounding_radius(c: Capsule) -> float:
    """Radius of the sphere about its centre that holds a capsule's reference shape (a)."""
    return 1.0 if c.shape == "sphere" else c.aspect_ratio ** (-1.0 / 3.0)


def release_point(scene: Scene, c: Capsule) -> tuple[float, float, float]:
    """A capsule's initial centroid (``a``): its ``center``, else in unbounded scenes the
    origin, in meshed ones ``(x_ini, h_ini, 0)`` (``x_ini`` default: :func:`default_release_x`)."""
    if c.center is not None:
        return tuple(float(v) for v in c.center)
    if scene.kind in UNBOUNDED:
        return (0.0, 0.0, 0.0)
    x0 = default_release_x(scene) if c.x_ini is None else c.x_ini
    return (float(x0), float(c.h_ini), 0.0)


def default_release_x(scene: Scene) -> float:
    """x of a capsule's release point when ``capsule.x_ini`` is unset (``a``).

    Three radii downstream of the inlet: the device's at ``−inlet_length``, the
    duct's (and a user mesh's) at ``−duct_length/2``.
    """
    if scene.kind == "device":
        return -scene.inlet_length + 3.0
    return -scene.duct_length / 2 + 3.0


def default_outlet_station(scene: Scene) -> float:
    """x of the station where ``outlet_dy`` is read (units of ``a``).

    Default: one duct height upstream of the outlet plane of a device, where the
    zero-traction outlet condition no longer disturbs the flow (it relaxes
    within about one height, see ``tests/test_stokes.py``); the duct's outlet
    station is at 3/4 of its length.
    """
    if scene.outlet_station is not None:
        return scene.outlet_station
    if scene.kind == "device":
        return scene.diffuser.length - scene.duct_height
    return scene.duct_length / 4


def mesh_request(scene: Scene) -> tuple[str, dict]:
    """The builder name and parameters of a scene's mesh (the cache key's content)."""
    m = scene.mesh
    if scene.kind == "device":
        return "device", dict(
            duct_width=scene.duct_width,
            duct_height=scene.duct_height,
            inlet_length=scene.inlet_length,
            obstacle_shape=scene.obstacle.shape,
            obstacle_radius=scene.obstacle.radius,
            obstacle_stretch=scene.obstacle.stretch,
            **({"obstacle_offset": scene.obstacle.offset} if scene.obstacle.offset else {}),
            **({"edge_radius": scene.obstacle.edge_radius} if scene.obstacle.edge_radius else {}),
            diffuser_angle_deg=scene.diffuser.angle_deg,
            diffuser_length=scene.diffuser.length,
            z_periodic=scene.z_periodic,
            h_max=m.h_max,
            h_min=m.h_min,
            refine_halfwidth=m.refine_halfwidth,
            **m.local_sizes(),
        )
    if scene.kind == "duct":
        return "duct", dict(
            width=scene.duct_width,
            height=scene.duct_height,
            length=scene.duct_length,
            h=m.h_max,
            h_min=m.h_min,
            z_periodic=scene.z_periodic,
            mirror_symmetric=m.mirror_symmetric,
        )
    raise CaseError(f"scene.kind: {scene.kind!r} has no built mesh")
