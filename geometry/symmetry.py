"""Mirror a half-domain mesh about the plane y = 0 into an exactly symmetric mesh."""

from __future__ import annotations

import numpy as np

from .mesh import DomainMesh


def mirror_y(half: DomainMesh, plane_group: str = "mirror", tol: float = 1e-10) -> DomainMesh:
    """Reflect a mesh of ``y >= 0`` about ``y = 0`` and join the two halves.

    Parameters
    ----------
    half : DomainMesh
        Mesh of the half domain; its triangles on ``y = 0`` form ``plane_group``.
    plane_group : str
        Boundary group on the symmetry plane: it becomes interior and is dropped.
    tol : float
        Nodes with ``|y| < tol`` (units ``a``) lie on the plane and are shared.

    Returns
    -------
    DomainMesh
        Node ``i`` of the half keeps index ``i``; the mirror image of an
        off-plane node ``i`` gets index ``n + k``.  Reflection reverses
        orientation, so mirrored tets and triangles have two vertices swapped
        (tets stay positive, boundary normals outward).
    """
    P = half.points.copy()
    on_plane = np.abs(P[:, 1]) < tol
    P[on_plane, 1] = 0.0  # exactly on the plane, so that the mirror is exact
    off = np.flatnonzero(~on_plane)
    image = np.arange(len(P))
    image[off] = len(P) + np.arange(len(off))
    mirrored = P[off] * [1.0, -1.0, 1.0]
    points = np.vstack([P, mirrored])

    def reflect(cells):
        r = image[cells]
        r[:, [0, 1]] = r[:, [1, 0]]
        return r

    tets = np.vstack([half.tets, reflect(half.tets)])
    boundaries = {name: np.vstack([tri, reflect(tri)])
                  for name, tri in half.boundaries.items() if name != plane_group}
    periodic = None
    if half.periodic is not None:
        pairs = half.periodic
        periodic = np.vstack([pairs, image[pairs]])
        periodic = np.unique(periodic, axis=0)
    params = dict(half.params)
    return DomainMesh(points, tets, boundaries, periodic, half.period, params)
