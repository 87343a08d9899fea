"""From a validated case to the objects a scene needs, built once and cached.

A scene builds only what it needs: ``shear`` has no mesh at all; ``device``,
``duct`` and ``mesh`` share one mesh, one Stokes operator and one undisturbed
flow per geometry, cached on disk by a hash of the geometry and mesh
parameters (see :func:`capsort.geometry.builders.cached_mesh`).
"""

from __future__ import annotations

from collections import OrderedDict

from capsort.geometry import builders
from capsort.solvers.stokes import StokesOperator

from ..io.case import Case, CaseError
from ..io.placement import mesh_request


def build_mesh(case: Case, cache_dir=None):
    """Return the scene's :class:`~capsort.geometry.mesh.DomainMesh` (cached).

    Raises
    ------
    CaseError
        For a ``shear`` scene (it has no mesh) or an unusable mesh file.
    """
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


#: Operators kept in this process, most recently used last.  A device operator at the
#: standard mesh holds a factor of ~0.7 GB and its matrices: a sweep worker that kept
#: every geometry's grew by ~2.5 GB per geometry (a 9-geometry sweep would not fit in
#: 24 GB), and a sweep runs its points geometry by geometry, so two are enough.
_OPERATORS: OrderedDict[tuple, object] = OrderedDict()
KEEP_OPERATORS = 2


def stokes_operator(mesh, method: str = "auto"):
    """One :class:`~capsort.solvers.stokes.StokesOperator` per mesh and method in this process.

    The operator carries the assembled matrices and the preconditioner (or the
    factorisation), so every run on the same geometry reuses them; the least
    recently used beyond :data:`KEEP_OPERATORS` is released.
    """
    key = (repr(sorted(mesh.params.items())), mesh.n_points, mesh.n_tets, method)
    if key in _OPERATORS:
        _OPERATORS.move_to_end(key)
    else:
        while len(_OPERATORS) >= KEEP_OPERATORS:
            _OPERATORS.popitem(last=False)
        _OPERATORS[key] = StokesOperator(mesh, viscosity=1.0, method=method)
    return _OPERATORS[key]
