"""The GGEM parameters of a mesh: splitting parameter α and cut-off, from measured edges.

Policy (measured in ``benchmarks/bench_ggem.py`` and ``bench_ggem_cutoff.py``,
``benchmarks/README.md`` "GGEM"): ``α h = 1/√2`` with ``h`` the *measured*
median edge length of the tetrahedra where the capsule meets the walls (gmsh's
edges come out ~1.35 times the nominal size field; the Blake error grows like
``(α h)^3.4``), and a cut-off of ``3/α`` in meshed scenes instead of the
library default ``4/α``: the cost of the force assembly and of the local sums
grows like ``cutoff³``, while the Blake error at ``α h = 0.71`` moved from
0.522/0.679 % (4/α) to 0.525/0.682 % (3/α), parallel/normal force.
"""

from __future__ import annotations

import numpy as np

from .kernels import default_alpha
from .walls import blend_weight

__all__ = ["MESH_CUTOFF", "LocalAlpha", "ggem_parameters", "median_edge_length"]

MESH_CUTOFF = 3.0  # α × cut-off radius in meshed scenes


def mesh_edges(points, tets, exclude=None) -> tuple[np.ndarray, np.ndarray]:
    """Midpoints ``(n, 3)`` and lengths ``(n,)`` of the distinct tetrahedron edges.

    ``exclude``: a predicate on edge midpoints ``(n, 3) -> (n,) bool``; those
    edges are left out.
    """
    points = np.asarray(points, dtype=float)
    tets = np.asarray(tets)
    pairs = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]
    e = np.unique(np.sort(np.concatenate([tets[:, list(p)] for p in pairs]), axis=1), axis=0)
    a, b = points[e[:, 0]], points[e[:, 1]]
    mid, length = 0.5 * (a + b), np.linalg.norm(a - b, axis=1)
    if exclude is not None:
        keep = ~np.asarray(exclude(mid), dtype=bool)
        mid, length = mid[keep], length[keep]
    return mid, length


def median_edge_length(points, tets, center=None, radius=None, exclude=None) -> float:
    """Median tetrahedron edge length (``a``), optionally of edges within a ball.

    This is the ``h`` of the rule ``α h ≤ 1/√2`` as measured in the benchmark
    (pass the measured value, not the size-field setting, to
    :func:`capsort.solvers.ggem.kernels.default_alpha`).  ``exclude``: a
    predicate on edge midpoints ``(n, 3) -> (n,) bool``; those edges are left
    out (a locally refined zone, whose many small edges would otherwise set
    the median).
    """
    mid, length = mesh_edges(points, tets, exclude)
    if center is not None:
        length = length[np.linalg.norm(mid - np.asarray(center, dtype=float), axis=1) <= radius]
    return float(np.median(length))


def ggem_parameters(mesh, alpha: float | None = None, cutoff: float | None = None,
                    center=None, radius: float | None = None,
                    exclude=None) -> tuple[float, float, float]:
    """``(α, cut-off, h)`` for a mesh: ``α h = 1/√2`` with ``h`` measured, cut-off ``3/α``.

    Parameters
    ----------
    mesh : DomainMesh
    alpha, cutoff : float, optional
        Explicit values (``numerics.ggem_alpha``, ``numerics.ggem_cutoff``).
    center, radius : optional
        The ball whose edges set ``h`` (where the capsule meets the walls).
    exclude : callable, optional
        Edges left out of ``h`` (:func:`median_edge_length`).
    """
    h = median_edge_length(mesh.points, mesh.tets, center, radius, exclude)
    a = float(alpha) if alpha is not None else default_alpha(h)
    if a == 0.0:  # the free-space split: the whole Oseen tensor is local
        return a, np.inf, h
    return a, (float(cutoff) if cutoff is not None else MESH_CUTOFF / a), h


class LocalAlpha:
    """``α`` that follows the mesh the capsule is in: never sharper than the elements allow.

    One ``α`` for a whole run suits the elements where it was measured (the
    obstacle's gap); where the mesh coarsens along the path (the inlet, the
    diffuser: ``h`` up to 2× the gap's) the Gaussian of width ``1/α`` is
    under-resolved and the FE part of the split is in error — measured as a
    spurious volume flux of 1.9 % of the capsule's volume per flow time on
    average in the diffuser, 0.36 % with this (``benchmarks/results/local_alpha.md``).  The split is
    exact for any ``α``, so ``α`` may follow the capsule: with ``h̄(c)`` the
    mean edge length weighted smoothly about the capsule's centroid ``c``
    (weight 1 within ``radius``, a cosine ramp to 0 at ``2 radius``:
    :func:`capsort.solvers.ggem.walls.blend_weight`),

        α(c) = α_ref · min(1, h̄_ref / h̄(c)),

    ``α_ref`` the run's ``α`` (set by the ``α h = 1/√2`` rule in the
    reference ball) and ``h̄_ref = h̄`` at that ball's centre.  Continuous in ``c``, so the velocity
    stays a smooth function of the state; ``α`` is never raised above
    ``α_ref`` (a finer mesh only makes the same ``α`` more accurate).  The
    cost of a call does not grow: the sources' Gaussians cover a fixed number
    of elements and wall nodes at fixed ``α h``.

    Parameters
    ----------
    mesh : DomainMesh
    alpha_ref, cutoff_ref : float
        The run's ``α`` and cut-off (the cut-off scales like ``1/α``).
    center : (3,) array
        Centre of the ball where ``α_ref`` was measured (:func:`ggem_parameters`).
    exclude : callable, optional
        Edges left out (a locally refined zone, as in :func:`ggem_parameters`).
    radius : float
        Inner radius of the weight about the capsule's centroid (``a``): the
        capsule and its Gaussians.
    """

    def __init__(self, mesh, alpha_ref: float, cutoff_ref: float, center,
                 exclude=None, radius: float = 2.0):
        from scipy.spatial import cKDTree

        self.mid, self.length = mesh_edges(mesh.points, mesh.tets, exclude)
        self.tree = cKDTree(self.mid)
        self.radius = float(radius)
        self.alpha_ref, self.cutoff_ref = float(alpha_ref), float(cutoff_ref)
        self.h_ref = self.mean_edge_length(center)

    def mean_edge_length(self, center) -> float:
        """``h̄(c)``: the smoothly weighted mean edge length about ``c`` (``a``)."""
        c = np.asarray(center, dtype=float)
        idx = np.asarray(self.tree.query_ball_point(c, 2.0 * self.radius), dtype=np.int64)
        w = blend_weight(np.linalg.norm(self.mid[idx] - c, axis=1), 2.0 * self.radius)
        if not np.sum(w) > 0.0:  # nothing within reach (a capsule leaving the mesh)
            return float(self.length[self.tree.query(c)[1]])
        return float(np.sum(w * self.length[idx]) / np.sum(w))

    def __call__(self, center) -> tuple[float, float]:
        """``(α, cut-off)`` for a capsule centred at ``center``."""
        scale = min(1.0, self.h_ref / self.mean_edge_length(center))
        return self.alpha_ref * scale, self.cutoff_ref / scale
