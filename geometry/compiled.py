"""Compiled loops of the geometry layer (numba), loaded on first use.

``build_bvh`` / ``bvh_closest``: a bounding-volume hierarchy over triangles and the
exact closest point of many points on them, by Ericson's region tests
(*Real-Time Collision Detection* §5.1.5), pruned by the boxes;
``normal_projection``: the foot point of each point along the vertex normals
interpolated linearly over a triangle (Newton's method from the closest point).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

__all__ = ["build_bvh", "bvh_closest", "normal_projection"]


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
def _try(px, py, pz, A, B, C, t, best, Q, tri, p):
    qx, qy, qz = _closest_on_triangle(px, py, pz, A, B, C, t)
    ex, ey, ez = px - qx, py - qy, pz - qz
    dist = np.sqrt(ex * ex + ey * ey + ez * ez)
    if dist < best[p]:
        best[p] = dist
        tri[p] = t
        Q[p, 0], Q[p, 1], Q[p, 2] = qx, qy, qz


@njit(cache=True, error_model="numpy")
def normal_projection(P, A, B, C, corner_normals, candidates, Q0, d0, iterations, h_out, n_out,
                      found):
    """Normal projection of ``P`` onto the first candidate triangle that holds it, in place.

    For triangle ``(A, B, C)`` with vertex normals ``N_A, N_B, N_C`` solve
    ``A + u (B − A) + v (C − A) + h N(u, v) = P`` with ``N = N_A + u (N_B − N_A) +
    v (N_C − N_A)`` by Newton's method (Cramer's rule), starting from the
    barycentric coordinates of ``Q0`` (the closest point) in the triangle's plane
    and ``h = d0``.  Accepted when ``u, v ≥ 0``, ``u + v ≤ 1`` (to 1e-9), ``h > 0``
    and the residual is below ``1e-10 (1 + h)``; then ``h_out = h |N|``,
    ``n_out = N / |N|`` and ``found`` is set.
    """
    for p in range(P.shape[0]):
        found[p] = False
        for j in range(candidates.shape[1]):
            t = candidates[p, j]
            if t < 0:  # the padding of a short candidate row
                break
            a0, a1, a2 = A[t, 0], A[t, 1], A[t, 2]
            e10, e11, e12 = B[t, 0] - a0, B[t, 1] - a1, B[t, 2] - a2
            e20, e21, e22 = C[t, 0] - a0, C[t, 1] - a1, C[t, 2] - a2
            n00, n01 = corner_normals[t, 0, 0], corner_normals[t, 0, 1]
            n02 = corner_normals[t, 0, 2]
            m10 = corner_normals[t, 1, 0] - n00
            m11 = corner_normals[t, 1, 1] - n01
            m12 = corner_normals[t, 1, 2] - n02
            m20 = corner_normals[t, 2, 0] - n00
            m21 = corner_normals[t, 2, 1] - n01
            m22 = corner_normals[t, 2, 2] - n02
            # start: barycentric coordinates of Q0 in the triangle's plane
            q0, q1, q2 = Q0[p, 0] - a0, Q0[p, 1] - a1, Q0[p, 2] - a2
            d00 = e10 * e10 + e11 * e11 + e12 * e12
            d01 = e10 * e20 + e11 * e21 + e12 * e22
            d11 = e20 * e20 + e21 * e21 + e22 * e22
            b0 = q0 * e10 + q1 * e11 + q2 * e12
            b1 = q0 * e20 + q1 * e21 + q2 * e22
            den = d00 * d11 - d01 * d01
            u = (d11 * b0 - d01 * b1) / den
            v = (d00 * b1 - d01 * b0) / den
            h = d0[p]
            r0 = r1 = r2 = N0 = N1 = N2 = 0.0
            for it in range(iterations + 1):  # the last pass: the residual at the final iterate
                N0 = n00 + u * m10 + v * m20
                N1 = n01 + u * m11 + v * m21
                N2 = n02 + u * m12 + v * m22
                r0 = a0 + u * e10 + v * e20 + h * N0 - P[p, 0]
                r1 = a1 + u * e11 + v * e21 + h * N1 - P[p, 1]
                r2 = a2 + u * e12 + v * e22 + h * N2 - P[p, 2]
                if it == iterations:
                    break
                # Jacobian columns: d/du, d/dv, d/dh
                j00, j10, j20 = e10 + h * m10, e11 + h * m11, e12 + h * m12
                j01, j11, j21 = e20 + h * m20, e21 + h * m21, e22 + h * m22
                j02, j12, j22 = N0, N1, N2
                det = (j00 * (j11 * j22 - j12 * j21) - j01 * (j10 * j22 - j12 * j20)
                       + j02 * (j10 * j21 - j11 * j20))
                if det == 0.0:
                    break
                u -= (r0 * (j11 * j22 - j12 * j21) - j01 * (r1 * j22 - j12 * r2)
                      + j02 * (r1 * j21 - j11 * r2)) / det
                v -= (j00 * (r1 * j22 - j12 * r2) - r0 * (j10 * j22 - j12 * j20)
                      + j02 * (j10 * r2 - r1 * j20)) / det
                h -= (j00 * (j11 * r2 - r1 * j21) - j01 * (j10 * r2 - r1 * j20)
                      + r0 * (j10 * j21 - j11 * j20)) / det
            res = np.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
            tol = 1e-9
            if (u >= -tol and v >= -tol and u + v <= 1.0 + tol and h > 0.0
                    and res < 1e-10 * (1.0 + abs(h))):
                norm = np.sqrt(N0 * N0 + N1 * N1 + N2 * N2)
                h_out[p] = h * norm
                n_out[p, 0], n_out[p, 1], n_out[p, 2] = N0 / norm, N1 / norm, N2 / norm
                found[p] = True
                break


#: Triangles per leaf of the bounding-volume hierarchy.
LEAF_SIZE = 4


@njit(cache=True)
def build_bvh(A, B, C):
    """Bounding-volume hierarchy (axis-aligned boxes) over triangles, built top-down.

    Each node's triangles are split at the median centroid along the longest
    axis of their centroids' box, down to :data:`LEAF_SIZE` triangles a leaf.

    Returns
    -------
    lo, hi : (m, 3) arrays
        The nodes' boxes.
    child : (m, 2) int array
        Children of an inner node, ``-1`` at a leaf.
    span : (m, 2) int array
        ``order[span[i, 0]:span[i, 1]]`` are the triangles under node ``i``.
    order : (n,) int array
        Triangle indices, grouped by leaf.
    """
    n = A.shape[0]
    tlo = np.minimum(np.minimum(A, B), C)
    thi = np.maximum(np.maximum(A, B), C)
    cen = (A + B + C) / 3.0
    order = np.arange(n)
    cap = 2 * n + 1
    lo = np.empty((cap, 3))
    hi = np.empty((cap, 3))
    child = np.full((cap, 2), -1, dtype=np.int64)
    span = np.empty((cap, 2), dtype=np.int64)
    span[0, 0], span[0, 1] = 0, n
    m = 1
    stack = np.empty(cap, dtype=np.int64)
    stack[0] = 0
    top = 1
    while top > 0:
        top -= 1
        node = stack[top]
        s, e = span[node, 0], span[node, 1]
        for a in range(3):
            lo[node, a] = np.inf
            hi[node, a] = -np.inf
        clo = np.full(3, np.inf)
        chi = np.full(3, -np.inf)
        for i in range(s, e):
            t = order[i]
            for a in range(3):
                lo[node, a] = min(lo[node, a], tlo[t, a])
                hi[node, a] = max(hi[node, a], thi[t, a])
                clo[a] = min(clo[a], cen[t, a])
                chi[a] = max(chi[a], cen[t, a])
        if e - s <= LEAF_SIZE:
            continue
        axis = int(np.argmax(chi - clo))
        seg = order[s:e]
        seg = seg[np.argsort(cen[seg, axis])]
        order[s:e] = seg
        mid = (s + e) // 2
        for k, (a0, a1) in enumerate(((s, mid), (mid, e))):
            span[m, 0], span[m, 1] = a0, a1
            child[node, k] = m
            stack[top] = m
            top += 1
            m += 1
    return lo[:m].copy(), hi[:m].copy(), child[:m].copy(), span[:m].copy(), order


@njit(cache=True, error_model="numpy")
def _box_distance2(px, py, pz, lo, hi, i):
    gx = max(lo[i, 0] - px, 0.0) + max(px - hi[i, 0], 0.0)
    gy = max(lo[i, 1] - py, 0.0) + max(py - hi[i, 1], 0.0)
    gz = max(lo[i, 2] - pz, 0.0) + max(pz - hi[i, 2], 0.0)
    return gx * gx + gy * gy + gz * gz


#: Points a thread takes at a time in :func:`bvh_closest` (each block has its own stack).
BLOCK = 32


@njit(cache=True, error_model="numpy", parallel=True)
def bvh_closest(P, A, B, C, lo, hi, child, span, order, best, Q, tri):
    """Exact closest point of each point on the triangles of a hierarchy, in place.

    Depth-first, the nearer child first; a node is skipped when its box is
    no nearer than the best distance so far, so every triangle that could be
    nearer is tried.  ``best`` comes in as each point's search radius (``inf``
    for no limit; a known upper bound prunes from the root): a point with no
    triangle nearer keeps it and its ``tri`` is left as it came.  Blocks of
    :data:`BLOCK` points are shared among the threads (each point's search is
    its own, so the result does not depend on their number).
    """
    n = P.shape[0]
    for b in prange((n + BLOCK - 1) // BLOCK):
        _closest_block(P, A, B, C, lo, hi, child, span, order, best, Q, tri, b * BLOCK,
                       min(n, (b + 1) * BLOCK))


@njit(cache=True, error_model="numpy")
def _closest_block(P, A, B, C, lo, hi, child, span, order, best, Q, tri, start, stop):
    """:func:`bvh_closest` for the points ``start:stop``.

    Each stacked node carries its box distance, found once when its parent was
    opened, and a child no nearer than the best so far is not stacked at all
    (22 % off the queries of a contact state, the triangles tried and their
    order unchanged: ties go to the second child, as before).
    """
    stack = np.empty(2 * lo.shape[0] + 2, dtype=np.int64)
    dist2 = np.empty(2 * lo.shape[0] + 2)
    for p in range(start, stop):
        px, py, pz = P[p, 0], P[p, 1], P[p, 2]
        stack[0] = 0
        dist2[0] = _box_distance2(px, py, pz, lo, hi, 0)
        top = 1
        while top > 0:
            top -= 1
            if dist2[top] >= best[p] * best[p]:
                continue
            node = stack[top]
            c0 = child[node, 0]
            if c0 < 0:
                for i in range(span[node, 0], span[node, 1]):
                    _try(px, py, pz, A, B, C, order[i], best, Q, tri, p)
                continue
            c1 = child[node, 1]
            d0 = _box_distance2(px, py, pz, lo, hi, c0)
            d1 = _box_distance2(px, py, pz, lo, hi, c1)
            if d0 >= d1:  # c0 the nearer, opened first
                c0, c1, d0, d1 = c1, c0, d1, d0
            b2 = best[p] * best[p]
            if d1 < b2:  # the farther one, popped last
                stack[top], dist2[top] = c1, d1
                top += 1
            if d0 < b2:
                stack[top], dist2[top] = c0, d0
                top += 1
