"""Nested quadrature levels of a spherical-harmonic surface, refined by distance.

A kernel nearly singular at distance ``d`` from a source needs a grid spacing
of a fraction of ``d``.  The levels are the canonical grids of degrees
``q0, 2 q0, 4 q0, ...``; a partition of unity in ``d`` (:func:`level_weight`)
gives each source (or source–target pair) to the coarsest levels fine enough
for it, and of each finer level only the children of the coarser level's
nodes within reach are formed (:func:`child_nodes`), so a level costs what its
patch holds.  Used by the near-wall sources
(:meth:`capsort.solvers.ggem.surface.SurfaceGGEM.contact_sources`, ``d`` the
source's height over a wall); a pair distance serves the same way for two
surfaces near each other.
"""

from __future__ import annotations

import numpy as np

from capsort.geometry.surface import SphericalGrid

from .ggem.walls import blend_weight

__all__ = ["level_weight", "child_nodes", "node_spacing"]


def level_weight(h, finest_h, coarser_finest_h, finest: bool) -> np.ndarray:
    """Partition of unity over the near-wall levels, as a function of the source height.

    Level ``k`` serves heights ``h >= H_k`` (``finest_h``); ``S_k(h)`` rises
    from 0 at ``H_k`` to 1 at ``2 H_k`` (the C¹ cosine ramp of
    :func:`blend_weight`).  The weights ``S_0``, ``S_k − S_{k−1}`` and, on the
    finest level ``K``, ``1 − S_{K−1}`` sum to 1; each hands over to the next
    coarser level only where both are fine enough.
    """
    rise = 1.0 - blend_weight(h, 2.0 * finest_h)
    if coarser_finest_h is None:
        return np.ones_like(h) if finest else rise
    rise_coarser = 1.0 - blend_weight(h, 2.0 * coarser_finest_h)
    return (1.0 if finest else rise) - rise_coarser


_CHILDREN: dict[tuple[int, int], tuple] = {}


def child_nodes(p: int, q: int, parents: np.ndarray) -> np.ndarray:
    """The nodes of the degree-``q`` grid whose parent is one of ``parents`` (degree ``p``).

    A node's parent is the node of the coarser grid on the nearest ring (in θ)
    at the nearest azimuth (in φ): every fine node has exactly one, within half
    a coarse spacing in each direction.  ``parents`` and the result are flat
    indices (ring-major) into their grids; the result is sorted.
    """
    key = (p, q)
    if key not in _CHILDREN:
        gp, gq = SphericalGrid(p), SphericalGrid(q)
        mid = 0.5 * (gp.theta[1:] + gp.theta[:-1])
        ring_parent = np.searchsorted(mid, gq.theta)  # coarse ring of each fine ring
        ring_lo = np.searchsorted(ring_parent, np.arange(gp.ntheta), side="left")
        ring_hi = np.searchsorted(ring_parent, np.arange(gp.ntheta), side="right")
        # fine azimuths j with round(φ_j / Δφ_p) = i (mod nphi_p): a run of indices
        # centred on φ_i, which wraps round 2π for i = 0
        ratio = gq.nphi / gp.nphi
        phi_lo = np.ceil((np.arange(gp.nphi) - 0.5) * ratio - 1e-9).astype(np.int64)
        phi_hi = np.ceil((np.arange(gp.nphi) + 0.5) * ratio - 1e-9).astype(np.int64)
        _CHILDREN[key] = (ring_lo, ring_hi, phi_lo, phi_hi, gp.nphi, gq.nphi)
    ring_lo, ring_hi, phi_lo, phi_hi, nphi_p, nphi_q = _CHILDREN[key]
    i, j = np.divmod(np.asarray(parents, dtype=np.int64), nphi_p)
    n_r = ring_hi[i] - ring_lo[i]
    n_f = phi_hi[j] - phi_lo[j]
    R, P = int(n_r.max()), int(n_f.max())
    rr = ring_lo[i][:, None, None] + np.arange(R)[None, :, None]
    ff = phi_lo[j][:, None, None] + np.arange(P)[None, None, :]
    ok = (np.arange(R)[None, :, None] < n_r[:, None, None]) & (
        np.arange(P)[None, None, :] < n_f[:, None, None])
    flat = rr * nphi_q + np.mod(ff, nphi_q)
    return np.unique(flat[ok])


def node_spacing(points: np.ndarray, q: int) -> np.ndarray:
    """Each node's largest distance to its four grid neighbours (units of ``points``).

    ``points`` (``(ntheta·nphi, 3)``, ring-major) are the nodes of the whole
    degree-``q`` grid on a surface; the neighbours are the adjacent azimuths
    (wrapping round 2π) and rings.  A child of a node (:func:`child_nodes`) lies
    within half a cell of it in each direction, so within ``0.71×`` this
    distance; on a stretched membrane it is the stretch times ``π/q``.
    """
    g = SphericalGrid(q)
    x = np.asarray(points, dtype=float).reshape(g.ntheta, g.nphi, 3)
    along = np.linalg.norm(np.roll(x, -1, axis=1) - x, axis=2)
    out = np.maximum(along, np.roll(along, 1, axis=1))
    across = np.linalg.norm(x[1:] - x[:-1], axis=2)
    out[1:] = np.maximum(out[1:], across)
    out[:-1] = np.maximum(out[:-1], across)
    return out.ravel()
