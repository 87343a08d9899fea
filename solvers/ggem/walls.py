"""The near-wall part of the GGEM split: Blake images about the walls (DESIGN §9).

Why: the plain split asks the FE to cancel the local velocity ``u_l`` on the
walls, but a force at height ``d`` above a wall makes ``u_l`` vary there on the
scale ``d``, far below the wall's element size once ``d < h/2``; the wall then
leaks.  The remedy keeps the wall's singular part in the short range.

For a point force ``F`` at ``y``, a height ``h`` above a plane with unit normal
``n`` (pointing into the fluid, towards ``y``), Blake's image system (J. R.
Blake 1971) at the mirror point ``y* = y − 2h n`` is, with ``R = x − y*`` and the
reflection ``D = I − 2 n n``::

    8πμ u_img = − S(R)·F + h² ∇²S(R)·(DF) − 2h [(DF)·∇] S(R)·n

(a Stokeslet, a source dipole ``∇²S/2`` and a Stokes doublet), and ``S + u_img``
vanishes on the plane.

capsort gives a source near a wall its whole half-space flow in the short range
(:meth:`capsort.solvers.ggem.GGEMSolver.short_range`): with an imaged fraction
``c`` (the largest of its image weights ``χ(h)``, a smooth weight, 1 below
``h_full`` and 0 beyond ``h_max``), the source contributes
``(1 − c) G_l·F`` plus ``c S·F + Σ_k χ_k u_img,k`` (the Oseen tensor and
Blake's exact image about the tangent plane at its nearest point of each
smooth wall patch ``k`` within ``h_max``), and only ``(1 − c) F`` is smoothed
into the FE body force.  The FE then carries the remainder on the walls:
on the plane itself nothing, on a curved wall a field smooth on the wall's
curvature radius, and on the other walls the smooth far field.  A first
version split the images like the Stokeslet (the screened image ``I_l`` in the
short range and the body force of the global image ``I_g`` in the FE); its
velocity was as accurate on a plane but its FE part was not solenoidal enough
near the walls (a capsule in the device lost 8 % of its volume by t = 8.5),
and it is gone.  The image system of ``S`` has no forcing in the fluid (its
singularities sit in the wall), so any weight ``χ`` changes the total
velocity by nothing but discretisation error: the split stays exact.  For a
source nearest to an edge, the plane is normal to the line from the edge,
and images of one source about near-parallel planes of two patches are
merged.  The mirror point must lie in the solid: an image whose mirror point
is less than ``3/4`` of its height inside the solid (round a re-entrant edge,
or behind a wall thinner than ``h_max``) is faded out smoothly, and gone where
the mirror is less than ``1/4`` deep (the side from the nearest wall
triangle's fluid normal).

Kernels are written for ``G = A(r) I + B(r) r r`` (``r`` the vector from the
singular point, the radial functions and their derivatives in closed form), so
that ``G·a``, ``∇²(G·a)`` and ``(b·∇)(G·c)`` are exact.  Units: lengths ``a``,
forces ``μUa``, velocities ``U``; arrays of vectors ``(n, 3)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ImagePlanes", "WallImages", "image_planes", "image_weight", "blend_weight",
           "blake_image_velocity", "wall_image_velocity"]

SQRT_PI = np.sqrt(np.pi)
#: Relative height difference over which the merge of two images of one source
#: passes from "equally near" to "the farther one is damped" (:func:`image_planes`).
MERGE_HEIGHT_BAND = 0.2


@dataclass
class ImagePlanes:
    """The images of a set of sources: for each image, its source, plane and weight.

    A source may have several images (one per nearby wall patch) or none.

    Attributes
    ----------
    source : (m,) int array
        Index of the image's source.
    height : (m,) array
        ``h``: distance of the source from the plane's foot point (``a``).
    normal : (m, 3) array
        Unit normal of the plane, from the wall point towards the source.
    weight : (m,) array
        ``χ`` in ``(0, 1]``.
    """

    source: np.ndarray
    height: np.ndarray
    normal: np.ndarray
    weight: np.ndarray

    @classmethod
    def single(cls, height, normal, weight=None) -> ImagePlanes:
        """One image per source, source ``k`` the ``k``-th row (tests, the point-force API)."""
        height = np.atleast_1d(np.asarray(height, dtype=float))
        w = np.ones_like(height) if weight is None else np.asarray(weight, dtype=float)
        return cls(np.arange(len(height)), height, np.atleast_2d(np.asarray(normal, float)), w)

    @property
    def active(self) -> np.ndarray:
        return np.flatnonzero(self.weight > 0)

    def subset(self, idx) -> ImagePlanes:
        return ImagePlanes(self.source[idx], self.height[idx], self.normal[idx], self.weight[idx])

    def of_sources(self, keep, n_sources: int) -> ImagePlanes:
        """The images of the sources ``keep`` (indices), renumbered ``0 … len(keep) − 1``."""
        new = np.full(n_sources, -1)
        new[keep] = np.arange(len(keep))
        sel = np.flatnonzero(new[self.source] >= 0)
        out = self.subset(sel)
        out.source = new[out.source]
        return out

    @classmethod
    def concatenate(cls, parts, counts) -> ImagePlanes:
        """The images of consecutive source sets (``counts`` sources each), renumbered."""
        offsets = np.concatenate([[0], np.cumsum(counts)[:-1]])
        return cls(np.concatenate([q.source + o for q, o in zip(parts, offsets, strict=True)]),
                   *(np.concatenate([getattr(q, f) for q in parts])
                     for f in ("height", "normal", "weight")))

    def mirrors(self, sources: np.ndarray) -> np.ndarray:
        """The mirror points ``y* = y − 2h n`` of the images, ``(m, 3)``."""
        return np.asarray(sources)[self.source] - 2.0 * self.height[:, None] * self.normal

    def fraction(self, n_sources: int) -> np.ndarray:
        """Per source: the largest weight of its images, ``c`` (0 without one).

        The imaged fraction of a source: its short range carries ``c`` times its
        full (Oseen) velocity with the images, the split the rest.
        """
        out = np.zeros(n_sources)
        np.maximum.at(out, self.source, self.weight)
        return out

    def min_height(self, n_sources: int) -> np.ndarray:
        """Per source: the smallest height of its images (inf without one)."""
        out = np.full(n_sources, np.inf)
        np.minimum.at(out, self.source, self.height)
        return out

    def __len__(self) -> int:
        return len(self.source)


def blend_weight(distance: np.ndarray, radius: float) -> np.ndarray:
    """Partition of unity between a fine and a coarse quadrature: ``w(t)``, ``t = d/radius``.

    1 for ``t <= 1/2``, 0 for ``t >= 1``, a cosine ramp between (C¹); the fine
    quadrature carries ``w``, the coarse one ``1 − w``.
    """
    t = np.clip(2.0 * np.asarray(distance, dtype=float) / radius - 1.0, 0.0, 1.0)
    return 0.5 * (1.0 + np.cos(np.pi * t))


class Blend:
    """A pair weight of the fine/coarse blend: ``w`` (``mode=1``) or ``1 − w`` (``mode=2``).

    Callable like any ``pair_weight`` (distance -> weight); the compiled loops
    recognise it and evaluate it in place.
    """

    def __init__(self, radius: float, mode: int):
        self.radius, self.mode = float(radius), int(mode)

    def __call__(self, d):
        w = blend_weight(d, self.radius)
        return w if self.mode == 1 else 1.0 - w


def image_weight(height: np.ndarray, h_full: float, h_max: float) -> np.ndarray:
    """Smooth weight ``χ(h)``: 1 for ``h <= h_full``, 0 for ``h >= h_max``, cosine between."""
    h = np.asarray(height, dtype=float)
    s = np.clip((h - h_full) / max(h_max - h_full, 1e-300), 0.0, 1.0)
    return 0.5 * (1.0 + np.cos(np.pi * s))


#: A mirror point's distance to the walls is at most this many times its source's
#: height (see :func:`image_planes`).
MIRROR_REACH = 1.5
#: An image's weight rises from 0 to 1 as its mirror point's depth in the solid goes
#: from these fractions of its height (:func:`image_planes`).
MIRROR_DEPTH = (0.5, 1.0)


def image_planes(patches, sources: np.ndarray, h_full: float, h_max: float,
                 merge_deg: tuple[float, float] = (20.0, 60.0), walls=None) -> ImagePlanes:
    """Images of the sources about every wall patch within ``h_max``.

    Parameters
    ----------
    patches : list of capsort.geometry.distance.BoundaryDistance
        The walls split at their sharp edges
        (:func:`capsort.geometry.distance.smooth_patches`).
    sources : (n, 3) array
    h_full, h_max : float
        See :func:`image_weight` (``a``).
    merge_deg : (float, float)
        Two images of one source whose plane normals are within ``merge_deg[0]``
        degrees are one image seen from two patches (a source beyond a convex
        edge, nearest to the edge from both faces): the farther one's weight is
        multiplied by a smooth factor that is 0 below ``merge_deg[0]`` and 1
        beyond ``merge_deg[1]``; which is farther is itself smooth: within a
        relative height difference of :data:`MERGE_HEIGHT_BAND` both share the
        damping (half each at equal heights), so the weights stay continuous
        as the source moves round the edge.  Images about walls facing each
        other (a gap) are kept in full.
    walls : capsort.geometry.distance.BoundaryDistance, optional
        All the walls at once, for the side of the mirror points (default: the
        nearest of the patches, slower).
    """
    sources = np.atleast_2d(sources)
    rows = []  # (source, height, normal) per candidate image
    for patch in patches:
        near = np.flatnonzero(patch.box_distance(sources) < h_max)
        if near.size == 0:
            continue
        d, n = patch.smooth_query(sources[near], bound=h_max)
        keep = (d > 0.0) & (d < h_max)
        rows.append((near[keep], d[keep], n[keep]))
    if not rows:
        return ImagePlanes(np.zeros(0, int), np.zeros(0), np.zeros((0, 3)), np.zeros(0))
    src = np.concatenate([r[0] for r in rows])
    h = np.concatenate([r[1] for r in rows])
    nrm = np.concatenate([r[2] for r in rows])
    w = image_weight(h, h_full, h_max)
    # An image about a patch's edge can put its mirror point in the fluid (a source
    # by the straight wall before a diffuser, seen from the diffuser's patch), or just
    # behind another patch: a singularity that near a wall makes the wall data vary
    # on a scale no element resolves (measured: a no-slip residual of 0.07-0.14 U rms
    # between the wall DOFs by a capsule pressed on the obstacle, mirrors of sources
    # by the duct's straight wall lying behind the diffuser's; 0.02-0.04 with this).
    # So an image has its full weight only where its mirror is as deep in the solid
    # as its height (its own plane the nearest wall: on a plane, or a curved patch
    # away from its edges), none below half that depth, a smooth ramp between.
    walls = _NearestOf(patches) if walls is None else walls
    # The foot point is a wall point within 1.5 h of the mirror point (h exactly from a
    # normal projection; the closest point's distance, below h / cos 40°, off a patch's
    # side: BoundaryDistance.smooth_query), so the search stops there.
    depth = -walls.signed_query(sources[src] - 2.0 * h[:, None] * nrm,
                                bound=MIRROR_REACH * h * (1.0 + 1e-9) + 1e-12)
    s = np.clip((depth / h - MIRROR_DEPTH[0]) / (MIRROR_DEPTH[1] - MIRROR_DEPTH[0]), 0.0, 1.0)
    w *= s * s * (3.0 - 2.0 * s)
    # Merge duplicates: two images of one source about near-parallel planes are one
    # image seen from two patches; the farther one loses the part the nearer one
    # already carries, min(w_i, w_j), times how alike the planes are.  Everything
    # is smooth: "farther" is soft (MERGE_HEIGHT_BAND; each loses half at a tie)
    # and the part lost is bounded by the other's weight after its fade.  With a
    # hard order applied before the fade, the imaged fraction of a source by the
    # diffuser corner jumped by 0.31 as two heights crossed (the nearer image was
    # the faded one): a jump in the velocity that cut the time step.
    order = np.lexsort((h, src))
    src, h, nrm, w = src[order], h[order], nrm[order], w[order]
    c0, c1 = np.cos(np.radians(merge_deg[0])), np.cos(np.radians(merge_deg[1]))
    starts = np.r_[0, np.flatnonzero(np.diff(src)) + 1]
    counts = np.diff(np.r_[starts, len(src)])
    rank = np.arange(len(src)) - np.repeat(starts, counts)  # 0 for a source's nearest image
    lost = np.zeros_like(w)
    # image i against every image j = i - lag of its source (h_j <= h_i), all sources at once
    for lag in range(1, int(counts.max())):
        i = np.flatnonzero(rank >= lag)
        j = i - lag
        cos = np.einsum("ij,ij->i", nrm[j], nrm[i])
        t = np.clip((cos - c1) / (c0 - c1), 0.0, 1.0)  # 1: same plane
        shared = t * t * (3.0 - 2.0 * t) * np.minimum(w[i], w[j])
        x = np.clip((h[i] - h[j]) / (MERGE_HEIGHT_BAND * 0.5 * (h[i] + h[j])) + 0.5, 0.0, 1.0)
        farther = x * x * (3.0 - 2.0 * x)  # how much i counts as the farther: 1/2 at a tie
        lost[i] += shared * farther
        lost[j] += shared * (1.0 - farther)
    w = np.maximum(w - lost, 0.0)
    planes = ImagePlanes(src, h, nrm, w)
    keep = np.flatnonzero(w > 0)
    return planes.subset(keep)


# ---------------------------------------------------------------- radial kernels
def _oseen_radial(r, alpha=None):
    """The same for the Oseen tensor ``S = I/r + r r/r³``."""
    inv = 1.0 / r
    i2 = inv * inv
    return inv, -i2, 2.0 * i2 * inv, i2 * inv, -3.0 * i2 * i2, 12.0 * i2 * i2 * inv


def _image_rows(R, F, n, h, radial, alpha):
    """``8πμ u`` of the image system for rows of (R = x − y*, F, n, h): shape (m, 3).

    ``−G·F + h² ∇²(G·DF) − 2h ((DF)·∇)(G·n)`` for ``G = A I + B r r``, collected
    as ``c_F F + c_R R + c_n n`` (``DF = F − 2 (F·n) n``).
    """
    r = np.sqrt(np.einsum("ij,ij->i", R, R))
    A, A1, A2, B, B1, B2 = radial(r, alpha)
    inv = 1.0 / r
    fn = np.einsum("ij,ij->i", F, n)
    rF = np.einsum("ij,ij->i", R, F)
    rn = np.einsum("ij,ij->i", R, n)
    rD = rF - 2.0 * fn * rn
    h2 = h * h
    lap_I = h2 * (A2 + 2.0 * A1 * inv + 2.0 * B)  # coefficient of DF
    c_R = -B * rF + h2 * (B2 + 6.0 * B1 * inv) * rD - 2.0 * h * (B1 * inv * rD * rn - B * fn)
    c_D = lap_I - 2.0 * h * B * rn
    c_n = -2.0 * h * A1 * inv * rD - 2.0 * fn * c_D
    return (c_D - A)[:, None] * F + c_R[:, None] * R + c_n[:, None] * n


def blake_image_velocity(sources, forces, planes: ImagePlanes, points, mu: float = 1.0):
    """Exact Blake image velocity (Oseen singularities) of all images at all points.

    The reference for the tests: ``oseen_velocity + blake_image_velocity`` is
    Blake's solution for a plane wall.  Direct ``O(N M)`` sum, weights ignored.
    """
    forces = np.atleast_2d(forces)
    points = np.atleast_2d(points)
    out = np.zeros((len(points), 3))
    ystar = planes.mirrors(np.atleast_2d(sources))
    m = len(points)
    for k in range(len(planes)):
        out += _image_rows(points - ystar[k], np.broadcast_to(forces[planes.source[k]], (m, 3)),
                           np.broadcast_to(planes.normal[k], (m, 3)),
                           np.full(m, planes.height[k]), _oseen_radial, None)
    return out / (8.0 * np.pi * mu)


def wall_image_velocity(sources, forces, planes: ImagePlanes, points, cutoff: float = np.inf,
                        mu: float = 1.0, pair_weight: Blend | None = None) -> np.ndarray:
    """``Σ_k χ_k u_img,k``: Blake's exact images, weighted, by the compiled pair loop.

    Parameters
    ----------
    sources, forces : (n, 3) arrays
        Point forces (``μUa``).
    planes : ImagePlanes
        The images: source index, height, normal, weight ``χ``.
    points : (m, 3) array
        Targets (in the fluid, so never at a mirror point).
    cutoff : float
        Pairs farther than this from the mirror point are left out (a blended
        fine level); default all.
    pair_weight : Blend, optional
        Extra weight of each (target, image) pair as a function of the distance
        from the target to the mirror point (a partition of unity).

    :func:`blake_image_velocity` is the same sum in numpy, unweighted: the
    readable reference the tests compare with.
    """
    points = np.atleast_2d(np.asarray(points, dtype=float))
    out = np.zeros((len(points), 3))
    if len(planes) == 0 or len(points) == 0:
        return out
    from .pairs import columns, contiguous, cutoff_sum, image_velocity, image_velocity_dense

    F = np.asarray(forces, dtype=float)[planes.source] * planes.weight[:, None]
    mode, radius = (0, 1.0) if pair_weight is None else (pair_weight.mode, pair_weight.radius)
    scale = 1.0 / (8.0 * np.pi * mu)
    if mode != 1 and not np.isfinite(cutoff):  # every pair: vectorised
        image_velocity_dense(out, *columns(points, planes.mirrors(sources), F, planes.normal,
                                           planes.height), scale)
        if mode == 2:  # Σ (1 − w) B = Σ B − Σ_{r < radius} w B: the few pairs in range
            points, *per_image = contiguous(points, planes.mirrors(sources), F, planes.normal,
                                            planes.height)
            out -= cutoff_sum(image_velocity, np.zeros_like(out), points, per_image,
                              (float(radius), scale, float(radius), 1), radius)
        return out
    points, *per_image = contiguous(points, planes.mirrors(sources), F, planes.normal,
                                    planes.height)
    return cutoff_sum(image_velocity, out, points, per_image,
                      (float(min(cutoff, 1e300)), scale, float(radius), mode), cutoff)


class WallImages:
    """Which sources get Blake images of the local kernel, and about which planes.

    Parameters
    ----------
    patches : list of capsort.geometry.distance.BoundaryDistance
        The walls split at their sharp edges
        (:func:`capsort.geometry.distance.smooth_patches`): a source gets an
        image about each patch within ``h_max`` (two facing walls of a gap: two
        images; round a convex edge the two faces' images merge smoothly).
    h_max : float
        Images fall smoothly from weight 1 at ``h_full`` to 0 at ``h_max``
        (:func:`image_weight`).  The scene's policy (``numerics.wall_image_range``,
        in units of the wall's element size ``h``): in full up to ``2h`` and none
        beyond ``3h``, because the plain split's wall correction is in error by
        2–9 % for a force normal to the wall at heights ``0.8h–1.5h``
        (``benchmarks/results/near_wall.md``), where the lower half of a capsule
        lies when it presses on a wall.
    h_full : float, optional
        Default ``2/3 h_max``.
    walls : capsort.geometry.distance.BoundaryDistance, optional
        All the walls as one (the side of the mirror points; default the patches).
    """

    def __init__(self, patches, h_max: float, h_full: float | None = None, walls=None):
        self.patches = list(patches)
        self._all_walls = walls
        self.h_max = float(h_max)
        self.h_full = (2.0 / 3.0) * self.h_max if h_full is None else float(h_full)

    @property
    def walls(self):
        """A distance object over all the walls (``query``, ``signed_query``)."""
        return _NearestOf(self.patches) if self._all_walls is None else self._all_walls

    def planes(self, sources: np.ndarray) -> ImagePlanes:
        """The images of the sources ``(n, 3)``."""
        return image_planes(self.patches, np.atleast_2d(sources), self.h_full, self.h_max,
                            walls=self._all_walls)


class _NearestOf:
    """``query`` over several distance objects: the nearest wall point of any of them."""

    def __init__(self, patches):
        self.patches = patches

    def query(self, points, bound=np.inf):
        P = np.atleast_2d(points)
        best = np.full(len(P), np.inf)
        nrm = np.zeros_like(P)
        for patch in self.patches:
            d, n = patch.query(P, bound)
            better = d < best
            best[better], nrm[better] = d[better], n[better]
        return best, nrm

    def signed_query(self, points, bound=np.inf):
        """Signed distance to the nearest patch (> 0 in the fluid).

        ``bound`` is accepted for the interface of
        :meth:`capsort.geometry.distance.BoundaryDistance.signed_query` and not
        used: it bounds the distance to the nearest patch, not to each one.
        """
        P = np.atleast_2d(points)
        best = np.full(len(P), np.inf)
        for patch in self.patches:
            s = patch.signed_query(P)
            better = np.abs(s) < np.abs(best)
            best[better] = s[better]
        return best
