"""Compiled pair loops of the GGEM short range (numba): the local kernel and images.

For every (target, source) pair within the cut-off: the screened local kernel
``G_l`` (or the Oseen tensor, ``α = 0``), the smoothed forces' Gaussian density
at the FE nodes, and for every (target, image) pair Blake's exact image system
about a wall's tangent plane (:mod:`capsort.solvers.ggem.walls`).  In numpy each pair costs some
fifty temporary arrays plus the KD-tree pair list (~1 µs a pair measured on
this machine); these loops test every pair's distance and do the arithmetic
in registers (a few ns per pair tested).  The image formulas are those of
:func:`capsort.solvers.ggem.walls.blake_image_velocity`, which stays the
readable reference: the tests compare both.

Compiled on first use and cached on disk (``cache=True``), with the
floating-point licences that let LLVM vectorise and fuse the arithmetic
(reassociation, contraction, reciprocals, fast ``erfc``/``exp``) but not
those that assume no infinities or NaNs (an unbounded cut-off is ``inf``):
1.5× faster on the images, results equal to 1e-15 relative.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange
from scipy.spatial import cKDTree

__all__ = ["image_velocity", "image_velocity_dense", "local_velocity_all",
           "oseen_velocity_dense", "global_velocity_all", "gaussian_density", "contiguous",
           "source_groups", "cutoff_sum", "columns", "GROUPED_PAIRS"]

_SQRT_PI = math.sqrt(math.pi)
_PI_1_5 = math.pi**1.5
_FASTMATH = {"contract", "reassoc", "arcp", "afn", "nsz"}
#: Above this many (target, source) pairs a finite cut-off sum runs in dense blocks of
#: nearby sources and targets (:func:`cutoff_sum`).
GROUPED_PAIRS = 1_000_000


@njit(cache=True, error_model="numpy", fastmath=_FASTMATH)
def _blend(d, radius, mode):
    """1, the fine weight ``w`` (mode 1) or the coarse one ``1 − w`` (mode 2) of a pair."""
    if mode == 0:
        return 1.0
    t = min(max(2.0 * d / radius - 1.0, 0.0), 1.0)
    w = 0.5 * (1.0 + math.cos(math.pi * t))
    return w if mode == 1 else 1.0 - w


@njit(cache=True, error_model="numpy", fastmath=_FASTMATH)
def _pair(r2, rc2, skip2, radius, mode):
    """``(r, weight)`` of a pair at squared distance ``r2``; weight 0 beyond the cut-off
    (``r2 > rc2``) or on a source (``r2 <= skip2``)."""
    if r2 > rc2 or r2 <= skip2:
        return 0.0, 0.0
    r = math.sqrt(r2)
    return r, _blend(r, radius, mode)


@njit(cache=True, error_model="numpy", fastmath=_FASTMATH, inline="always")
def _blake_pair(Rx, Ry, Rz, inv, Fx, Fy, Fz, nx, ny, nz, h):
    """``8πμ u`` of one Blake image at ``R = x − y*`` (``inv = 1/|R|``), unweighted."""
    h2 = h * h
    fn = Fx * nx + Fy * ny + Fz * nz
    i2 = inv * inv
    A, A1, A2 = inv, -i2, 2.0 * i2 * inv
    B, B1, B2 = i2 * inv, -3.0 * i2 * i2, 12.0 * i2 * i2 * inv
    rF = Rx * Fx + Ry * Fy + Rz * Fz
    rn = Rx * nx + Ry * ny + Rz * nz
    rD = rF - 2.0 * fn * rn
    c_R = (-B * rF + h2 * (B2 + 6.0 * B1 * inv) * rD
           - 2.0 * h * (B1 * inv * rD * rn - B * fn))
    c_D = h2 * (A2 + 2.0 * A1 * inv + 2.0 * B) - 2.0 * h * B * rn
    c_n = -2.0 * h * A1 * inv * rD - 2.0 * fn * c_D
    c_F = c_D - A
    return (c_F * Fx + c_R * Rx + c_n * nx, c_F * Fy + c_R * Ry + c_n * ny,
            c_F * Fz + c_R * Rz + c_n * nz)


@njit(cache=True, error_model="numpy", fastmath=_FASTMATH, parallel=True)
def image_velocity(out, points, ystar, forces, normal, height, cutoff, scale,
                   blend_radius, blend_mode):
    """Accumulate ``scale · 8πμ u`` of Blake's images (pairs within ``cutoff``) into ``out``.

    ``forces[k]`` is the image's force times
    its weight; ``blend_mode`` 1/2 weights each pair by the fine/coarse blend of
    its distance to the mirror point (:func:`capsort.solvers.ggem.walls.blend_weight`
    with ``blend_radius``).  Targets are shared among the threads (each sums its
    images in order, so the result does not depend on the thread count).
    """
    rc2 = cutoff * cutoff
    for ii in prange(points.shape[0]):
        x0, x1, x2 = points[ii, 0], points[ii, 1], points[ii, 2]
        ux = uy = uz = 0.0
        for kk in range(ystar.shape[0]):
            Rx = x0 - ystar[kk, 0]
            Ry = x1 - ystar[kk, 1]
            Rz = x2 - ystar[kk, 2]
            r, w = _pair(Rx * Rx + Ry * Ry + Rz * Rz, rc2, 0.0, blend_radius, blend_mode)
            if w == 0.0:
                continue
            vx, vy, vz = _blake_pair(Rx, Ry, Rz, 1.0 / r, forces[kk, 0], forces[kk, 1],
                                     forces[kk, 2], normal[kk, 0], normal[kk, 1],
                                     normal[kk, 2], height[kk])
            ux += w * vx
            uy += w * vy
            uz += w * vz
        out[ii, 0] += scale * ux
        out[ii, 1] += scale * uy
        out[ii, 2] += scale * uz


@njit(cache=True, error_model="numpy", fastmath=_FASTMATH, parallel=True)
def image_velocity_dense(out, px, py, pz, yx, yy, yz, fx, fy, fz, nx, ny, nz, height, scale):
    """:func:`image_velocity` for every pair, unweighted: the same sum, vectorised.

    Coordinates come as separate contiguous columns (:func:`columns`) and the loop
    runs over targets outside, images inside, with no branch, so that LLVM
    evaluates several pairs per instruction (4× the pair loop above, measured on
    26000 images at 338 targets).
    """
    for ii in prange(px.shape[0]):
        x0, x1, x2 = px[ii], py[ii], pz[ii]
        ux = uy = uz = 0.0
        for kk in range(yx.shape[0]):
            Rx = x0 - yx[kk]
            Ry = x1 - yy[kk]
            Rz = x2 - yz[kk]
            inv = 1.0 / math.sqrt(Rx * Rx + Ry * Ry + Rz * Rz)
            vx, vy, vz = _blake_pair(Rx, Ry, Rz, inv, fx[kk], fy[kk], fz[kk], nx[kk], ny[kk],
                                     nz[kk], height[kk])
            ux += vx
            uy += vy
            uz += vz
        out[ii, 0] += scale * ux
        out[ii, 1] += scale * uy
        out[ii, 2] += scale * uz


@njit(cache=True, error_model="numpy", fastmath=_FASTMATH, parallel=True)
def oseen_velocity_dense(out, px, py, pz, yx, yy, yz, fx, fy, fz, scale, self_tol):
    """``scale · Σ_j S(x_i − y_j)·F_j`` over every pair farther than ``self_tol``, vectorised
    like :func:`image_velocity_dense` (the Oseen case of :func:`local_velocity_all`)."""
    st2 = self_tol * self_tol
    for ii in prange(px.shape[0]):
        x0, x1, x2 = px[ii], py[ii], pz[ii]
        ux = uy = uz = 0.0
        for j in range(yx.shape[0]):
            rx = x0 - yx[j]
            ry = x1 - yy[j]
            rz = x2 - yz[j]
            r2 = rx * rx + ry * ry + rz * rz
            keep = r2 > st2
            inv = 1.0 / math.sqrt(r2 if keep else 1.0)
            a = inv if keep else 0.0
            b = a * inv * inv * (rx * fx[j] + ry * fy[j] + rz * fz[j])
            ux += a * fx[j] + b * rx
            uy += a * fy[j] + b * ry
            uz += a * fz[j] + b * rz
        out[ii, 0] += scale * ux
        out[ii, 1] += scale * uy
        out[ii, 2] += scale * uz


@njit(cache=True, error_model="numpy", fastmath=_FASTMATH, parallel=True)
def local_velocity_all(out, points, sources, forces, alpha, cutoff, scale, blend_radius,
                       blend_mode, self_tol):
    """Accumulate ``scale · Σ_j G_l(x_i − y_j)·F_j`` (pairs within ``cutoff``) into ``out``.

    ``alpha = 0`` gives the unscreened Oseen tensor.

    Pairs closer than ``self_tol`` (a target on a source) are skipped; ``blend_mode``
    as in :func:`image_velocity`, with the pair distance ``|x_i − y_j|``.
    """
    c = 2.0 * alpha / _SQRT_PI
    rc2 = cutoff * cutoff
    st2 = self_tol * self_tol
    for i in prange(points.shape[0]):
        x0, x1, x2 = points[i, 0], points[i, 1], points[i, 2]
        ux = uy = uz = 0.0
        for j in range(sources.shape[0]):
            rx = x0 - sources[j, 0]
            ry = x1 - sources[j, 1]
            rz = x2 - sources[j, 2]
            d, w = _pair(rx * rx + ry * ry + rz * rz, rc2, st2, blend_radius, blend_mode)
            if w == 0.0:
                continue
            inv = 1.0 / d
            if alpha == 0.0:  # the Oseen tensor: no screening to evaluate
                e, gs = inv, 0.0
            else:
                s = alpha * d
                e = math.erfc(s) * inv
                gs = c * math.exp(-s * s)
            Fx, Fy, Fz = forces[j, 0], forces[j, 1], forces[j, 2]
            a = (e - gs) * w
            b = (e + gs) * inv * inv * w * (rx * Fx + ry * Fy + rz * Fz)
            ux += a * Fx + b * rx
            uy += a * Fy + b * ry
            uz += a * Fz + b * rz
        out[i, 0] += scale * ux
        out[i, 1] += scale * uy
        out[i, 2] += scale * uz


@njit(cache=True, error_model="numpy", fastmath=_FASTMATH, parallel=True)
def global_velocity_all(out, points, sources, forces, alpha, scale):
    """Accumulate ``scale · Σ_j G_g(x_i − y_j)·F_j`` over every pair into ``out``.

    The smooth global kernel, finite at ``r = 0``; below ``αr = 1e-4`` its
    series (relative error ``(αr)²``), as in
    :func:`capsort.solvers.ggem.kernels.global_kernel`.
    """
    c = 2.0 * alpha / _SQRT_PI
    b0 = c * alpha * alpha * (2.0 / 3.0)  # lim B/r² at r = 0
    for i in prange(points.shape[0]):
        xi, yi, zi = points[i, 0], points[i, 1], points[i, 2]
        ux = uy = uz = 0.0
        for j in range(sources.shape[0]):
            rx = xi - sources[j, 0]
            ry = yi - sources[j, 1]
            rz = zi - sources[j, 2]
            r2 = rx * rx + ry * ry + rz * rz
            s2 = alpha * alpha * r2
            gs = c * math.exp(-s2)
            if s2 < 1e-8:
                e = c * (1.0 - s2 / 3.0)
                b_r2 = b0
            else:
                d = math.sqrt(r2)
                e = math.erf(alpha * d) / d
                b_r2 = (e - gs) / r2
            a = e + gs
            fx, fy, fz = forces[j, 0], forces[j, 1], forces[j, 2]
            b = b_r2 * (rx * fx + ry * fy + rz * fz)
            ux += a * fx + b * rx
            uy += a * fy + b * ry
            uz += a * fz + b * rz
        out[i, 0] += scale * ux
        out[i, 1] += scale * uy
        out[i, 2] += scale * uz


@njit(cache=True, error_model="numpy", fastmath=_FASTMATH, parallel=True)
def gaussian_density(out, points, sources, forces, alpha, cutoff):
    """Accumulate ``Σ_j F_j g(x_i − y_j)`` (pairs within ``cutoff``) into ``out``.

    ``g`` is the modified Gaussian of :func:`capsort.solvers.ggem.kernels.gaussian`
    (units ``1/a³``), ``out`` is ``(n_points, 3)``.
    """
    a2 = alpha * alpha
    norm = alpha * a2 / _PI_1_5
    rc2 = cutoff * cutoff
    for i in prange(points.shape[0]):
        xi, yi, zi = points[i, 0], points[i, 1], points[i, 2]
        sx = sy = sz = 0.0
        for j in range(sources.shape[0]):
            rx = xi - sources[j, 0]
            ry = yi - sources[j, 1]
            rz = zi - sources[j, 2]
            r2 = rx * rx + ry * ry + rz * rz
            if r2 > rc2:
                continue
            s2 = a2 * r2
            g = norm * math.exp(-s2) * (2.5 - s2)
            sx += g * forces[j, 0]
            sy += g * forces[j, 1]
            sz += g * forces[j, 2]
        out[i, 0] += sx
        out[i, 1] += sy
        out[i, 2] += sz


def columns(*arrays):
    """The columns of ``(n, k)`` arrays (a vector ``(n,)`` is one) as contiguous float64
    vectors, in order."""
    out = []
    for a in arrays:
        a = np.asarray(a, dtype=float)
        out.extend([a] if a.ndim == 1 else list(a.T))
    return tuple(np.ascontiguousarray(c) for c in out)


def contiguous(*arrays):
    """The arrays as C-contiguous float64 (what the compiled loops take)."""
    return tuple(np.ascontiguousarray(a, dtype=np.float64) for a in arrays)


def source_groups(sources: np.ndarray, targets, cutoff: float, cell: float | None = None):
    """Split a cut-off sum into dense blocks: ``(source indices, target indices)`` pairs.

    Sources are grouped by cubic cells of side ``cell`` (default ``2 cutoff``);
    each group gets the targets within its bounding ball plus ``cutoff``.  Every
    (target, source) pair closer than ``cutoff`` lies in exactly one block, so a
    compiled loop over each block gives the same sum as one over all pairs,
    testing a few times the pairs in range instead of all of them.

    ``targets`` is an ``(m, 3)`` array or its :class:`scipy.spatial.cKDTree`.
    """
    tree = targets if isinstance(targets, cKDTree) else cKDTree(targets)
    cell = 2.0 * cutoff if cell is None else float(cell)
    keys = np.floor(np.asarray(sources) / cell).astype(np.int64)
    keys -= keys.min(axis=0)
    span = keys.max(axis=0) + 1
    group = (keys[:, 0] * span[1] + keys[:, 1]) * span[2] + keys[:, 2]  # one integer a cell
    order = np.argsort(group, kind="stable")
    bounds = np.flatnonzero(np.diff(group[order])) + 1
    for mine in np.split(order, bounds):
        if mine.size == 0:
            continue
        src = sources[mine]
        centre = 0.5 * (src.min(axis=0) + src.max(axis=0))
        radius = float(np.max(np.linalg.norm(src - centre, axis=1)))
        near = tree.query_ball_point(centre, radius + cutoff)
        if len(near):
            yield mine, np.asarray(near, dtype=np.int64)


def cutoff_sum(kernel, out, points, per_source, args, cutoff: float, tree=None):
    """``kernel(out, points, *per_source, *args)``, in blocks when the pairs are many.

    ``per_source`` are arrays with one row per source, the first the points the
    cut-off is measured from (sources, or mirror points); ``kernel`` is a
    compiled loop that accumulates the pairs within ``cutoff`` of them into
    ``out``.  Above :data:`GROUPED_PAIRS` pairs with a finite cut-off it runs on
    the blocks of :func:`source_groups` (``tree``: a KD-tree of ``points`` to
    reuse), with the same result.
    """
    centres = per_source[0]
    if not np.isfinite(cutoff) or len(points) * len(centres) <= GROUPED_PAIRS:
        kernel(out, points, *per_source, *args)
        return out
    for mine, near in source_groups(centres, points if tree is None else tree, cutoff):
        part = np.zeros((len(near), 3))
        kernel(part, points[near], *(a[mine] for a in per_source), *args)
        out[near] += part
    return out
