"""Point location in a tetrahedral mesh.

scikit-fem's ``Mesh.element_finder`` falls back to a search over all elements for
every point once one point misses, which is quadratic for a cloud that straddles
the boundary.  :class:`PointLocator` instead tests the ``k`` tetrahedra with the nearest
centroids (vectorised), then the ``4k`` nearest for the points that missed (on
graded meshes a point by the fine elements often does: 12 of a capsule's 578 nodes
by the obstacle, all found by the second pass, which cut the location from 58 to
8 ms), then, only for the few points still missing, every tetrahedron whose
centroid lies within the largest centroid-to-vertex distance of the mesh (a
complete search: a tetrahedron containing ``x`` has its centroid that close to
``x``).  Work is linear in the number of points.  P2 fields are evaluated at
the located points by :mod:`capsort.solvers.stokes.evaluate`.

Conventions
-----------
Points are ``(n, 3)`` arrays (units of ``a``).  Barycentric coordinates ``(n, 4)``
refer to the vertex order of the ``tets`` array handed to the locator.  A point is
inside when all its barycentric coordinates are ``>= -tol`` (``tol`` is
dimensionless, 1e-9 by default, so points on faces count as inside); others are
reported outside, never extrapolated.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["PointLocator"]


class PointLocator:
    """Find the tetrahedron containing each of many points.

    Parameters
    ----------
    points : (n_vertices, 3) array
        Mesh vertex coordinates.
    tets : (n_tets, 4) int array
        Vertex indices of each tetrahedron.
    k : int
        Number of nearest-centroid candidates tested in the first pass.
    tol : float
        Barycentric tolerance for "inside" (dimensionless).
    """

    def __init__(self, points: np.ndarray, tets: np.ndarray, k: int = 8, tol: float = 1e-9):
        self.points = np.asarray(points, dtype=float)
        self.tets = np.asarray(tets, dtype=np.int64)
        self.k = int(min(k, len(self.tets)))
        self.tol = float(tol)
        x = self.points[self.tets]  # (n_tets, 4, 3)
        self._x0 = x[:, 0]
        # Rows of T are the edge vectors from vertex 0: x - x0 = T^T lam[1:].
        edges = x[:, 1:] - x[:, :1]
        self._tinv = np.linalg.inv(np.transpose(edges, (0, 2, 1)))
        centroids = x.mean(axis=1)
        self._reach = float(np.linalg.norm(x - centroids[:, None], axis=2).max())
        self._tree = cKDTree(centroids)

    def barycentric(self, x: np.ndarray, cells: np.ndarray) -> np.ndarray:
        """Barycentric coordinates ``(..., 4)`` of points ``x (..., 3)`` in ``cells (...)``."""
        lam = np.einsum("...ij,...j->...i", self._tinv[cells], x - self._x0[cells])
        return np.concatenate([1.0 - lam.sum(axis=-1, keepdims=True), lam], axis=-1)

    def locate(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Locate points.

        Parameters
        ----------
        x : (n, 3) array
            Query points.

        Returns
        -------
        cells : (n,) int array
            Containing tetrahedron (-1 when outside).
        bary : (n, 4) array
            Barycentric coordinates in that tetrahedron (NaN when outside).
        inside : (n,) bool array
        """
        x = np.atleast_2d(np.asarray(x, dtype=float))
        n = len(x)
        cells = np.full(n, -1, dtype=np.int64)
        bary = np.full((n, 4), np.nan)
        if n == 0:
            return cells, bary, np.zeros(0, dtype=bool)
        miss = np.arange(n)
        # k nearest centroids, then 4k for the misses (graded meshes: a point near the
        # obstacle's fine elements is often missed by the first k), then all in reach
        for k in (self.k, min(4 * self.k, len(self.tets))):
            self._nearest(x, miss, k, cells, bary)
            miss = np.flatnonzero(cells < 0)
            if not miss.size:
                break
        if miss.size:
            self._fallback(x, miss, cells, bary)
        return cells, bary, cells >= 0

    def _nearest(self, x, pts, k, cells, bary):
        """Test the ``k`` tets of nearest centroid for the points ``pts``; fill the found."""
        _, cand = self._tree.query(x[pts], k=k)
        cand = cand.reshape(pts.size, -1)
        lam = self.barycentric(x[pts][:, None, :], cand)  # (m, k, 4)
        score = lam.min(axis=2)
        best = score.argmax(axis=1)
        rows = np.arange(pts.size)
        ok = score[rows, best] >= -self.tol
        cells[pts[ok]] = cand[ok, best[ok]]
        bary[pts[ok]] = lam[ok, best[ok]]

    def _fallback(self, x, miss, cells, bary):
        """Complete search for the missed points, vectorised over (point, candidate) pairs.

        Candidates are all tets whose centroid lies within the mesh's largest
        centroid-to-vertex distance of the point (a containing tet must).
        """
        lists = self._tree.query_ball_point(x[miss], self._reach * (1 + 1e-12))
        counts = np.fromiter((len(c) for c in lists), dtype=np.int64, count=len(lists))
        has = counts > 0
        if not has.any():
            return
        cand = np.fromiter((j for c in lists for j in c), dtype=np.int64, count=int(counts.sum()))
        owner = np.repeat(np.arange(miss.size), counts)
        lam = self.barycentric(x[miss][owner], cand)
        score = lam.min(axis=1)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])[has]
        best_score = np.maximum.reduceat(score, starts)
        # position of the best candidate of each point (first one reaching the max)
        is_best = score >= np.repeat(best_score, counts[has])
        first = np.flatnonzero(is_best)
        owners_best = owner[first]
        _, pick = np.unique(owners_best, return_index=True)
        j = first[pick]
        pts = miss[owner[j]]
        good = score[j] >= -self.tol
        cells[pts[good]] = cand[j[good]]
        bary[pts[good]] = lam[j[good]]

