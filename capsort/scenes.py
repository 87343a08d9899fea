"""From a validated case to the objects a scene needs, built once and cached.

A scene builds only what it needs: ``shear`` has no mesh at all; ``device``,
``duct`` and ``mesh`` share one mesh, one Stokes operator and one undisturbed
flow per geometry, cached on disk by a hash of the geometry and mesh
parameters (see :func:`capsort.geometry.builders.cached_mesh`).
"""

from __future__ import annotations

from .case import Case, CaseError, Scene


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
            diffuser_angle_deg=scene.diffuser.angle_deg,
            diffuser_length=scene.diffuser.length,
            z_periodic=scene.z_periodic,
            h_max=m.h_max,
            h_min=m.h_min,
            refine_halfwidth=m.refine_halfwidth,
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


def build_mesh(case: Case, cache_dir=None):
    """Return the scene's :class:`~capsort.geometry.mesh.DomainMesh` (cached).

    Raises
    ------
    CaseError
        For a ``shear`` scene (it has no mesh) or an unusable mesh file.
    """
    from .geometry import builders

    scene = case.scene
    if scene.kind == "shear":
        raise CaseError("scene.kind: shear scenes are unbounded and have no mesh")
    if scene.kind == "mesh":
        try:
            return builders.load_mesh_file(scene.file)
        except (OSError, ValueError) as exc:
            raise CaseError(f"scene.file: {exc}") from None
    name, params = mesh_request(scene)
    try:
        return builders.cached_mesh(name, params, cache_dir=cache_dir)
    except ValueError as exc:  # the builders validate geometry with one-line messages
        raise CaseError(f"scene: {exc}") from None


_OPERATORS: dict[tuple, object] = {}


def stokes_operator(mesh, method: str = "auto"):
    """One :class:`~capsort.solvers.stokes.StokesOperator` per mesh and method in this process.

    The operator carries the assembled matrices and the preconditioner (or the
    factorisation), so every run on the same geometry reuses them.
    """
    from .solvers.stokes import StokesOperator

    key = (repr(sorted(mesh.params.items())), mesh.n_points, mesh.n_tets, method)
    if key not in _OPERATORS:
        _OPERATORS[key] = StokesOperator(mesh, viscosity=1.0, method=method)
    return _OPERATORS[key]
