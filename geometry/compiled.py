"""Compiled loops of the geometry layer (numba), loaded on first use.

``closest_points``: the exact closest point of many points on a set of
triangles, by Ericson's region tests (*Real-Time Collision Detection* §5.1.5),
over every triangle whose bounding sphere reaches within the current estimate.
``candidate_points``: each point's closest point on each of its candidate
triangles (for blends over near-equidistant triangles).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["candidate_points", "closest_points"]


@njit(cache=True, error_model="numpy")
def _closest_on_triangle(px, py, pz, A, B, C, t):
    """Closest point of triangle ``t`` to ``(px, py, pz)`` (Ericson's region tests)."""
    ax, ay, az = A[t, 0], A[t, 1], A[t, 2]
    abx, aby, abz = B[t, 0] - ax, B[t, 1] - ay, B[t, 2] - az
    acx, acy, acz = C[t, 0] - ax, C[t, 1] - ay, C[t, 2] - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az
    bpx, bpy, bpz = px - B[t, 0], py - B[t, 1], pz - B[t, 2]
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return B[t, 0], B[t, 1], B[t, 2]
    cpx, cpy, cpz = px - C[t, 0], py - C[t, 1], pz - C[t, 2]
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return C[t, 0], C[t, 1], C[t, 2]
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return ax + v * abx, ay + v * aby, az + v * abz
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return ax + w * acx, ay + w * acy, az + w * acz
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return (B[t, 0] + w * (C[t, 0] - B[t, 0]), B[t, 1] + w * (C[t, 1] - B[t, 1]),
                B[t, 2] + w * (C[t, 2] - B[t, 2]))
    den = 1.0 / (va + vb + vc)
    v, w = vb * den, vc * den
    return ax + abx * v + acx * w, ay + aby * v + acy * w, az + abz * v + acz * w


@njit(cache=True, error_model="numpy")
def closest_points(P, A, B, C, centroid, radius, candidates, reach_k, best, Q, tri, sweep):
    """Exact closest points of ``P`` on the triangles ``(A, B, C)``, in place.

    ``candidates`` (n, k): triangles tried first (the nearest centroids, the
    k-th of them ``reach_k`` away).  Any closer triangle has its centroid
    within ``best + max(radius)``; if that is inside ``reach_k`` the candidates
    held it, else every triangle whose bounding sphere (``centroid``,
    ``radius``) reaches within ``best`` is tried.  ``best``, ``Q`` and ``tri``
    receive the distance, the point and the triangle's index.  ``sweep`` False:
    the candidates only (the nearest of them, not always the nearest of all).
    """
    r_max = 0.0
    for t in range(radius.shape[0]):
        r_max = max(r_max, radius[t])
    for p in range(P.shape[0]):
        px, py, pz = P[p, 0], P[p, 1], P[p, 2]
        best[p] = np.inf
        for j in range(candidates.shape[1]):
            _try(px, py, pz, A, B, C, candidates[p, j], best, Q, tri, p)
        if not sweep or best[p] + r_max < reach_k[p]:
            continue
        for t in range(A.shape[0]):
            dx, dy, dz = px - centroid[t, 0], py - centroid[t, 1], pz - centroid[t, 2]
            reach = best[p] + radius[t]
            if dx * dx + dy * dy + dz * dz <= reach * reach:
                _try(px, py, pz, A, B, C, t, best, Q, tri, p)


@njit(cache=True, error_model="numpy")
def _try(px, py, pz, A, B, C, t, best, Q, tri, p):
    qx, qy, qz = _closest_on_triangle(px, py, pz, A, B, C, t)
    ex, ey, ez = px - qx, py - qy, pz - qz
    dist = np.sqrt(ex * ex + ey * ey + ez * ez)
    if dist < best[p]:
        best[p] = dist
        tri[p] = t
        Q[p, 0], Q[p, 1], Q[p, 2] = qx, qy, qz


@njit(cache=True, error_model="numpy")
def candidate_points(P, A, B, C, candidates, dist, Q):
    """Closest point ``Q[p, j]`` and distance ``dist[p, j]`` of ``P[p]`` on triangle ``candidates[p, j]``."""
    for p in range(P.shape[0]):
        px, py, pz = P[p, 0], P[p, 1], P[p, 2]
        for j in range(candidates.shape[1]):
            qx, qy, qz = _closest_on_triangle(px, py, pz, A, B, C, candidates[p, j])
            ex, ey, ez = px - qx, py - qy, pz - qz
            dist[p, j] = np.sqrt(ex * ex + ey * ey + ez * ez)
            Q[p, j, 0], Q[p, j, 1], Q[p, j, 2] = qx, qy, qz
