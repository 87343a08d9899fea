"""Exact distance from points to a mesh's boundary triangles (e.g. the no-slip walls).

A bounding-volume hierarchy of the triangles (axis-aligned boxes, median
splits) is searched by a compiled loop (numba), nearer boxes first and any
box no nearer than the best so far skipped, so every distance is exact (the
closest point on a triangle by Ericson's region tests, *Real-Time Collision
Detection* §5.1.5) and the cost is logarithmic whatever the grading of the
mesh.  A KD-tree over the centroids with a ball query of the largest
triangle's radius did the same before at 10-40 µs a point where sizes differ
(the device's walls, 0.5 to 1.6): the ball caught the many small triangles
for the sake of the few large ones; a uniform grid of cells was as slow on a
strongly graded mesh (a box 400 a wide refined to 0.3 under a capsule).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def _barycentric(Q, A, B, C):
    """Barycentric coordinates ``(n, 3)`` of points ``Q`` on triangles ``(A, B, C)``."""
    v0, v1, v2 = B - A, C - A, Q - A
    d00, d01, d11 = (np.einsum("ij,ij->i", a, b) for a, b in ((v0, v0), (v0, v1), (v1, v1)))
    d20, d21 = np.einsum("ij,ij->i", v2, v0), np.einsum("ij,ij->i", v2, v1)
    den = d00 * d11 - d01 * d01
    v = (d11 * d20 - d01 * d21) / den
    w = (d00 * d21 - d01 * d20) / den
    return np.clip(np.column_stack([1.0 - v - w, v, w]), 0.0, 1.0)


def _pseudo_normals(points, tri, face_normal):
    """Per triangle, the pseudo-normals of its 7 features ``(n, 7, 3)``.

    Index 0 the face; 1–3 the edges opposite corners 0–2 (sum of the normals
    of the triangles sharing the edge); 4–6 the corners (the incident
    triangles' normals weighted by their angle there).  Only the direction
    matters (a sign test).
    """
    n_tri = len(tri)
    out = np.zeros((n_tri, 7, 3))
    out[:, 0] = face_normal
    # edges: (corner opposite, the two end vertices), keyed by the sorted pair
    ends = np.stack([tri[:, [1, 2]], tri[:, [2, 0]], tri[:, [0, 1]]], axis=1)  # (n, 3, 2)
    key = np.sort(ends.reshape(-1, 2), axis=1)
    _, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.ravel()
    edge_sum = np.zeros((inv.max() + 1, 3))
    np.add.at(edge_sum, inv, np.repeat(face_normal, 3, axis=0))
    out[:, 1:4] = edge_sum[inv].reshape(n_tri, 3, 3)
    # corners: angle-weighted
    X = points[tri]  # (n, 3, 3)
    vertex_sum = np.zeros_like(points)
    for i in range(3):
        u = X[:, (i + 1) % 3] - X[:, i]
        v = X[:, (i + 2) % 3] - X[:, i]
        cos = np.einsum("ij,ij->i", u, v) / (np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1))
        np.add.at(vertex_sum, tri[:, i], np.arccos(np.clip(cos, -1.0, 1.0))[:, None] * face_normal)
    out[:, 4:7] = vertex_sum[tri]
    return out


#: Triangles (nearest centroids to the closest point's triangle) searched for
#: the normal projection of :meth:`BoundaryDistance.smooth_query`.
SMOOTH_CANDIDATES = 12
#: Newton iterations of the normal projection (from the closest point).
PROJECTION_ITERATIONS = 6


def _projection_candidates(centroids: np.ndarray) -> np.ndarray:
    """Per triangle, where its points' normal projections are sought ``(n, 1 + k)``.

    The triangle itself first (the usual holder), then the
    :data:`SMOOTH_CANDIDATES` nearest centroids to its own: the foot point of
    the normal projection lies within a triangle or two of the closest point.
    A table built once, in place of a neighbour search per query point.
    """
    k = min(SMOOTH_CANDIDATES + 1, len(centroids))
    near = np.asarray(cKDTree(centroids).query(centroids, k=k)[1], dtype=np.int64)
    near = near.reshape(len(centroids), -1)[:, 1:]  # the nearest is the triangle itself
    return np.ascontiguousarray(np.column_stack([np.arange(len(centroids)), near]))


class BoundaryDistance:
    """Distance from points to the triangles of one boundary group.

    Parameters
    ----------
    mesh : DomainMesh
    group : str
        Boundary group (default ``wall``).
    triangles : (n, 3) int array, optional
        Use these triangles instead of the group's (e.g. one of :func:`smooth_patches`).

    Attributes
    ----------
    fluid_normal : (n, 3) array
        Unit normal of each triangle pointing into the fluid (the mesh orders
        boundary triangles with outward right-hand normals,
        :class:`capsort.geometry.mesh.DomainMesh`), for :meth:`signed_query`.
    """

    def __init__(self, mesh, group: str = "wall", triangles=None):
        tri = mesh.boundaries[group] if triangles is None else np.asarray(triangles)
        self.A, self.B, self.C = (mesh.points[tri[:, i]] for i in range(3))
        # the mesh orders boundary triangles with outward right-hand normals
        n = np.cross(self.B - self.A, self.C - self.A)
        self.fluid_normal = -n / np.linalg.norm(n, axis=1)[:, None]
        # area-weighted vertex normals of these triangles, per triangle corner
        vertex_normal = np.zeros_like(mesh.points)
        for i in range(3):
            np.add.at(vertex_normal, tri[:, i], -0.5 * n)
        vertex_normal /= np.maximum(np.linalg.norm(vertex_normal, axis=1), 1e-300)[:, None]
        self._corner_normals = np.ascontiguousarray(
            np.stack([vertex_normal[tri[:, i]] for i in range(3)], axis=1))
        self._sign_normals = _pseudo_normals(mesh.points, tri, self.fluid_normal)
        self.lower = np.minimum(np.minimum(self.A, self.B), self.C).min(axis=0)
        self.upper = np.maximum(np.maximum(self.A, self.B), self.C).max(axis=0)
        centroids = (self.A + self.B + self.C) / 3
        self.A, self.B, self.C = (np.ascontiguousarray(V) for V in (self.A, self.B, self.C))
        self._candidates = _projection_candidates(centroids)
        from .compiled import build_bvh  # numba loads on first use

        self._bvh = build_bvh(self.A, self.B, self.C)
        # One-entry memo: within one velocity evaluation the repulsion and the
        # contact limiter ask for the same nodes (as distinct arrays).
        self._memo: tuple[np.ndarray, ...] | None = None

    def query(self, points: np.ndarray, bound=np.inf) -> tuple[np.ndarray, np.ndarray]:
        """Distances ``(n,)`` and unit vectors ``(n, 3)`` from the closest wall point.

        Units of the mesh (``a``).  Points with no wall nearer than ``bound`` (a
        scalar or one per point) get ``inf`` and a zero vector (a finite bound
        prunes the search: ask for no more than is used).
        """
        P = np.atleast_2d(np.asarray(points, dtype=float))
        if (self._memo is not None and np.array_equal(self._memo[3], bound)
                and np.array_equal(self._memo[0], P)):
            return self._memo[1].copy(), self._memo[2].copy()
        d, Q, _ = self._closest(P, bound)
        n = np.zeros_like(P)
        hit = np.isfinite(d)
        n[hit] = (P[hit] - Q[hit]) / np.maximum(d[hit], 1e-300)[:, None]
        self._memo = (P.copy(), d, n, np.array(bound, dtype=float))
        return d.copy(), n.copy()

    def smooth_query(self, points: np.ndarray, bound=np.inf) -> tuple[np.ndarray, np.ndarray]:
        """Heights ``(n,)`` and unit normals ``(n, 3)`` that vary smoothly along the surface.

        The faceted surface's own normal (:meth:`query`) is constant on a facet and
        turns abruptly across its edges, and the closest point itself leaps from
        one triangle to another across the slightly concave edges an unstructured
        triangulation of a curved wall has (measured on the device's obstacle: an
        image's height by 0.002 and its normal by 0.4° within a step of 1e-4,
        which cut the time step).  Either would put kinks into anything built on
        it (the wall images).  So the foot point is instead the *normal
        projection* onto the triangles with their vertex normals interpolated
        linearly (as in Phong shading): the point ``Q`` of a triangle with
        ``P − Q`` along the interpolated normal ``N(Q)``, found by Newton's method
        from the closest point.  ``N`` is continuous across edges, so foot point,
        height ``|P − Q|`` and normal ``N/|N|`` move continuously with ``P`` (for
        heights below the wall's curvature radius, where the projection is
        unique), and on a smooth wall they approach the exact ones as the
        vertex normals do.  Where no triangle of the patch holds the projection
        (the point is off to the side of the patch, round an edge) the closest
        point is used, its interpolated normal turning to the geometric one
        between 20° and 40° apart.

        Points with no triangle nearer than ``bound`` get ``h = inf`` and a zero
        normal (a finite bound prunes the search).
        """
        P = np.atleast_2d(np.asarray(points, dtype=float))
        h, n = np.full(len(P), np.inf), np.zeros_like(P)
        d, Q, tri = self._closest(P, bound)
        hit = np.flatnonzero(np.isfinite(d))
        if hit.size == 0:
            return h, n
        P, d, Q, tri = P[hit], d[hit], Q[hit], tri[hit]
        from .compiled import normal_projection

        hh, nn, found = np.empty(len(P)), np.empty_like(P), np.zeros(len(P), dtype=np.bool_)
        normal_projection(np.ascontiguousarray(P), self.A, self.B, self.C, self._corner_normals,
                          self._candidates[tri], np.ascontiguousarray(Q), d,
                          PROJECTION_ITERATIONS, hh, nn, found)
        side = np.flatnonzero(~found)  # off to the side of the patch: the closest point
        hh[side], nn[side] = self._closest_point_normals(P[side], Q[side], tri[side], d[side])
        h[hit], n[hit] = hh, nn
        return h, n

    def _closest_point_normals(self, P, Q, tri, d):
        """Height and normal from the closest point: interpolated normal, geometric off the side."""
        geo = (P - Q) / np.maximum(d, 1e-300)[:, None]
        lam = _barycentric(Q, self.A[tri], self.B[tri], self.C[tri])
        n = np.einsum("ij,ijk->ik", lam, self._corner_normals[tri])
        n /= np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]
        cos = np.einsum("ij,ij->i", geo, n)
        t = np.clip((cos - np.cos(np.radians(40.0)))
                    / (np.cos(np.radians(20.0)) - np.cos(np.radians(40.0))), 0.0, 1.0)
        t = t * t * (3.0 - 2.0 * t)  # 1: interpolated normal, 0: geometric
        n = t[:, None] * n + (1.0 - t[:, None]) * geo
        n /= np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]
        return np.einsum("ij,ij->i", P - Q, n), n

    def signed_query(self, points: np.ndarray, bound=np.inf) -> np.ndarray:
        """Signed distance ``(n,)`` to the nearest triangle: > 0 on the fluid side.

        ``bound`` (a scalar or one per point) must be an upper bound of each
        point's distance (it prunes the search); a point found farther raises.

        The side is that of the *pseudo-normal* of the closest point's feature
        (Bærentzen & Aanæs, IEEE TVCG 11, 2005): the triangle's normal inside
        it, the sum of the two triangles' normals on an edge, the angle-weighted
        sum of the incident triangles' normals at a vertex.  That is exact for
        any point of a closed surface; the nearest triangle's own plane, used
        before, put the fluid above a convex edge on the solid side whenever
        the closest point was the edge and the triangle the other face (the
        obstacle's rear corners: points 0.7 above them had −0.7).
        """
        P = np.atleast_2d(np.asarray(points, dtype=float))
        d, Q, tri = self._closest(P, bound)
        if not np.all(np.isfinite(d)):
            raise ValueError("signed_query: a point farther from the walls than its bound")
        lam = _barycentric(Q, self.A[tri], self.B[tri], self.C[tri])
        on = lam < 1e-9  # which barycentric coordinates vanish: edge or vertex
        feature = np.zeros(len(P), dtype=np.int64)  # 0: the face itself
        one = on.sum(axis=1) == 1  # on the edge opposite the vanishing corner
        feature[one] = 1 + np.argmax(on[one], axis=1)
        two = on.sum(axis=1) >= 2  # at the corner that does not vanish
        feature[two] = 4 + np.argmin(on[two], axis=1)
        side = np.einsum("ij,ij->i", P - Q, self._sign_normals[tri, feature])
        return np.where(side < 0.0, -d, d)

    def _closest(self, P, bound=np.inf):
        """Distance, closest point and nearest triangle of each point (exact).

        Within ``bound`` (a scalar or one per point): a point with no triangle
        nearer gets ``d = inf`` and ``tri = -1``.
        """
        P = np.ascontiguousarray(np.atleast_2d(np.asarray(P, dtype=float)))
        d = np.empty(len(P))
        d[:] = bound
        Q, tri = np.zeros_like(P), np.full(len(P), -1, dtype=np.int64)
        if len(P):
            from .compiled import bvh_closest

            bvh_closest(P, self.A, self.B, self.C, *self._bvh, d, Q, tri)
        d[tri < 0] = np.inf
        return d, Q, tri

    def __call__(self, points: np.ndarray) -> float:
        """Smallest distance from the points to the boundary."""
        return float(self.query(points)[0].min())

    def box_distance(self, points: np.ndarray) -> np.ndarray:
        """Distance from each point to the triangles' bounding box (a lower bound)."""
        P = np.atleast_2d(points)
        gap = np.maximum(self.lower - P, 0.0) + np.maximum(P - self.upper, 0.0)
        return np.linalg.norm(gap, axis=1)


def smooth_patches(mesh, group: str = "wall", max_angle_deg: float = 30.0) -> list[np.ndarray]:
    """Split a boundary group into smooth patches at its sharp edges.

    Two triangles sharing an edge belong to the same patch when their normals
    differ by less than ``max_angle_deg`` (the device's sharp edges are 45° and
    90°; its curved faces turn by a few degrees per triangle).

    Returns
    -------
    list of (n_k, 3) int arrays
        The triangles of each patch.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    tri = mesh.boundaries[group]
    P = mesh.points
    nrm = np.cross(P[tri[:, 1]] - P[tri[:, 0]], P[tri[:, 2]] - P[tri[:, 0]])
    nrm /= np.linalg.norm(nrm, axis=1)[:, None]
    edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    owner = np.tile(np.arange(len(tri)), 3)
    key = edges[:, 0] * len(P) + edges[:, 1]
    order = np.argsort(key, kind="stable")
    k, o = key[order], owner[order]
    same = np.flatnonzero(k[1:] == k[:-1])  # consecutive rows sharing an edge
    a, b = o[same], o[same + 1]
    smooth = np.einsum("ij,ij->i", nrm[a], nrm[b]) > np.cos(np.radians(max_angle_deg))
    a, b = a[smooth], b[smooth]
    graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(len(tri), len(tri)))
    n, label = connected_components(graph, directed=False)
    return [tri[label == c] for c in range(n)]
