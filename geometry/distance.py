"""Exact distance from points to a mesh's boundary triangles (e.g. the no-slip walls).

Candidates come from a KD-tree of triangle centroids; the closest point on each
candidate triangle is computed exactly (projection on the plane when it falls
inside, else the closest point on the three edges), vectorised over points and
candidates.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def _closest_on_segments(P, A, B):
    """Closest points on segments AB to points P (all (..., 3))."""
    AB = B - A
    t = np.einsum("...i,...i->...", P - A, AB) / np.maximum(np.einsum("...i,...i->...", AB, AB),
                                                           1e-300)
    return A + np.clip(t, 0.0, 1.0)[..., None] * AB


def closest_point_on_triangles(P, A, B, C):
    """Closest point of each triangle (A, B, C) to P; arrays broadcast over (..., 3)."""
    n = np.cross(B - A, C - A)
    nn = np.maximum(np.einsum("...i,...i->...", n, n), 1e-300)
    d = np.einsum("...i,...i->...", P - A, n) / nn
    Q = P - d[..., None] * n  # projection on the plane
    # Barycentric signs: Q inside iff it is on the inner side of all three edges.
    inside = np.ones(Q.shape[:-1], dtype=bool)
    for U, V in ((A, B), (B, C), (C, A)):
        inside &= np.einsum("...i,...i->...", np.cross(V - U, Q - U), n) >= 0
    best = Q.copy()
    if not np.all(inside):
        cands = np.stack([_closest_on_segments(P, A, B), _closest_on_segments(P, B, C),
                          _closest_on_segments(P, C, A)], axis=-2)
        dist = np.linalg.norm(cands - P[..., None, :], axis=-1)
        edge = np.take_along_axis(cands, np.argmin(dist, axis=-1)[..., None, None], axis=-2)
        best = np.where(inside[..., None], Q, edge[..., 0, :])
    return best


class BoundaryDistance:
    """Distance from points to the triangles of one boundary group.

    Parameters
    ----------
    mesh : DomainMesh
    group : str
        Boundary group (default ``wall``).
    k : int
        Candidate triangles per point for the first estimate (nearest centroids).
    exact_within : float
        Points whose estimate is below this (units ``a``) get the exact distance:
        every triangle with its centroid within ``estimate + R`` (``R`` the largest
        centroid-to-vertex distance) is checked, which must contain the closest
        one.  Farther points keep the estimate, an upper bound.
    """

    def __init__(self, mesh, group: str = "wall", k: int = 8, exact_within: float = 0.5):
        tri = mesh.boundaries[group]
        self.A, self.B, self.C = (mesh.points[tri[:, i]] for i in range(3))
        centroids = (self.A + self.B + self.C) / 3
        self.R = float(max(np.linalg.norm(V - centroids, axis=1).max()
                           for V in (self.A, self.B, self.C)))
        self.tree = cKDTree(centroids)
        self.k = min(int(k), len(tri))
        self.exact_within = float(exact_within)
        # One-entry memo: within one velocity evaluation the repulsion and the
        # contact limiter ask for the same nodes (as distinct arrays).
        self._memo: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def _closest(self, P, idx):
        Q = closest_point_on_triangles(P[:, None, :], self.A[idx], self.B[idx], self.C[idx])
        dist = np.linalg.norm(Q - P[:, None, :], axis=-1)
        j = np.argmin(dist, axis=1)
        rows = np.arange(len(P))
        return dist[rows, j], Q[rows, j]

    def query(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distances ``(n,)`` and unit vectors ``(n, 3)`` from the closest wall point.

        Units of the mesh (``a``).
        """
        P = np.atleast_2d(np.asarray(points, dtype=float))
        if self._memo is not None and np.array_equal(self._memo[0], P):
            return self._memo[1].copy(), self._memo[2].copy()
        _, idx = self.tree.query(P, k=self.k)
        d, Q = self._closest(P, idx.reshape(len(P), -1))
        near = np.flatnonzero(d < self.exact_within)
        if near.size:
            lists = self.tree.query_ball_point(P[near], r=d[near] + self.R)
            counts = np.fromiter((len(c) for c in lists), dtype=np.int64, count=near.size)
            flat = np.fromiter((i for c in lists for i in c), dtype=np.int64,
                               count=int(counts.sum()))
            owner = np.repeat(np.arange(near.size), counts)
            Pq = P[near][owner]
            Qc = closest_point_on_triangles(Pq, self.A[flat], self.B[flat], self.C[flat])
            dc = np.linalg.norm(Qc - Pq, axis=1)
            order = np.lexsort((dc, owner))  # by owner, then distance
            first = order[np.r_[0, np.flatnonzero(np.diff(owner[order])) + 1]]
            d[near] = dc[first]
            Q[near] = Qc[first]
        v = P - Q
        n = v / np.maximum(d, 1e-300)[:, None]
        self._memo = (P.copy(), d, n)
        return d.copy(), n.copy()

    def __call__(self, points: np.ndarray) -> float:
        """Smallest distance from the points to the boundary."""
        return float(self.query(points)[0].min())
