"""The near-wall part of the GGEM split: Blake images of the local kernel (DESIGN §9).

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
vanishes on the plane.  Splitting each image singularity like the Stokeslet
itself, ``S = G_l + G_g``, gives

* the *local image* ``I_l`` (the same expression with ``G_l``): short-ranged
  (``~ e^{−α²R²}`` around ``y*``), and ``G_l + I_l = −(G_g + I_g)`` on the plane,
  smooth on the scale ``1/α``: the FE can represent that wall data;
* the *global image* ``I_g`` (with ``G_g``): smooth, a Stokes flow driven by the
  body force ``f_img = −F g(R) + h² (DF) ∇²g(R) − 2h n (DF)·∇g(R)`` (``g`` the
  modified Gaussian), which goes into the FE body force where it reaches the fluid.

The image system of ``S`` has no forcing in the fluid (its singularities sit in
the wall), so adding ``χ (I_l + I_g)`` for any weight ``χ`` changes the total
velocity by nothing but discretisation error: the split stays exact.  capsort
adds it for sources closer to a wall than a few element sizes, with a smooth
weight ``χ(h)`` (1 below ``h_full``, 0 beyond ``h_max``), about the tangent plane
at each source's nearest wall point (for a source nearest to an edge, the plane
normal to the line from the edge: the mirror point is then inside the solid for
convex edges).  On curved walls the remainder left to the FE is smooth on the
wall's curvature radius.  The mirror point must lie in the solid: true for
walls thicker than ``h_max`` (every built-in geometry); a user mesh with a
thinner wall can pass ``inside`` (a point-location test, expensive for the
many points outside the mesh) to drop the images whose mirror is in the fluid.

Kernels are written for ``G = A(r) I + B(r) r r`` (``r`` the vector from the
singular point, the radial functions and their derivatives in closed form), so
that ``G·a``, ``∇²(G·a)`` and ``(b·∇)(G·c)`` are exact.  Units: lengths ``a``,
forces ``μUa``, velocities ``U``; arrays of vectors ``(n, 3)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree
from scipy.special import erfc

__all__ = ["ImagePlanes", "WallImages", "image_planes", "image_weight", "blend_weight",
           "blake_image_velocity", "local_image_velocity", "image_force_density",
           "modified_gaussian_derivatives"]

SQRT_PI = np.sqrt(np.pi)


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


def image_planes(patches, sources: np.ndarray, h_full: float, h_max: float,
                 inside=None, merge_deg: tuple[float, float] = (20.0, 60.0)) -> ImagePlanes:
    """Images of the sources about every wall patch within ``h_max``.

    Parameters
    ----------
    patches : list of capsort.geometry.distance.BoundaryDistance
        The walls split at their sharp edges
        (:func:`capsort.geometry.distance.smooth_patches`).
    sources : (n, 3) array
    h_full, h_max : float
        See :func:`image_weight` (``a``).
    inside : callable ``points -> bool array``, optional
        Whether points are in the fluid: an image whose mirror point is in the
        fluid (a thin wall) is dropped.
    merge_deg : (float, float)
        Two images of one source whose plane normals are within ``merge_deg[0]``
        degrees are one image seen from two patches (a source beyond a convex
        edge, nearest to the edge from both faces): the farther one's weight is
        multiplied by a smooth factor that is 0 below ``merge_deg[0]`` and 1
        beyond ``merge_deg[1]``, so the weights stay continuous as the source
        moves round the edge.  Images about walls facing each other (a gap)
        are kept in full.
    """
    sources = np.atleast_2d(sources)
    rows = []  # (source, height, normal) per candidate image
    for patch in patches:
        near = np.flatnonzero(patch.box_distance(sources) < h_max)
        if near.size == 0:
            continue
        d, n = patch.query(sources[near])
        keep = d < h_max
        rows.append((near[keep], d[keep], n[keep]))
    if not rows:
        return ImagePlanes(np.zeros(0, int), np.zeros(0), np.zeros((0, 3)), np.zeros(0))
    src = np.concatenate([r[0] for r in rows])
    h = np.concatenate([r[1] for r in rows])
    nrm = np.concatenate([r[2] for r in rows])
    w = image_weight(h, h_full, h_max)
    # Merge duplicates: within each source, in order of height, damp an image whose
    # normal is close to that of a nearer one.
    order = np.lexsort((h, src))
    src, h, nrm, w = src[order], h[order], nrm[order], w[order]
    c0, c1 = np.cos(np.radians(merge_deg[0])), np.cos(np.radians(merge_deg[1]))
    starts = np.r_[0, np.flatnonzero(np.diff(src)) + 1]
    counts = np.diff(np.r_[starts, len(src)])
    for k in np.flatnonzero(counts > 1):
        a, b = starts[k], starts[k] + counts[k]
        for i in range(a + 1, b):
            cos = nrm[a:i] @ nrm[i]
            t = np.clip((cos - c1) / (c0 - c1), 0.0, 1.0)  # 1: same plane
            w[i] *= np.prod(1.0 - t * t * (3.0 - 2.0 * t))
    planes = ImagePlanes(src, h, nrm, w)
    keep = np.flatnonzero(w > 0)
    planes = planes.subset(keep)
    if inside is not None and len(planes):
        bad = inside(planes.mirrors(sources))
        planes = planes.subset(np.flatnonzero(~bad))
    return planes


# ---------------------------------------------------------------- radial kernels
def _local_radial(r, alpha):
    """``A, A', A'', B, B', B''`` of the local kernel ``G_l = A I + B r r`` (times 8πμ)."""
    c = 2.0 * alpha / SQRT_PI
    s = alpha * r
    g = c * np.exp(-s * s)
    inv = 1.0 / r
    E = erfc(s) * inv
    E1 = -(g + E) * inv
    E2 = 2.0 * alpha * alpha * g + 2.0 * (g + E) * inv * inv
    g1 = -2.0 * alpha * alpha * r * g
    g2 = (-2.0 * alpha * alpha + 4.0 * alpha**4 * r * r) * g
    P, P1, P2 = E + g, E1 + g1, E2 + g2
    i2 = inv * inv
    B = P * i2
    B1 = P1 * i2 - 2.0 * P * i2 * inv
    B2 = P2 * i2 - 4.0 * P1 * i2 * inv + 6.0 * P * i2 * i2
    return E - g, E1 - g1, E2 - g2, B, B1, B2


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


def local_image_velocity(sources, forces, planes: ImagePlanes, points, alpha: float,
                         cutoff: float, mu: float = 1.0, pair_weight=None,
                         compiled: bool = True, exact: bool = False) -> np.ndarray:
    """``Σ_images χ_k I_l(x_i; y_k)·F_k`` over the images within ``cutoff`` of their mirror.

    Parameters
    ----------
    sources, forces : (n, 3) arrays
        Point forces (``μUa``).
    planes : ImagePlanes
        The images: source index, height, normal, weight.
    points : (m, 3) array
        Targets (in the fluid, so never at a mirror point).
    alpha, cutoff : float
        GGEM splitting parameter and the local kernel's cut-off.
    pair_weight : callable ``distance -> weight``, optional
        Extra weight of each (target, image) pair as a function of the distance
        from the target to the mirror point (a partition of unity).
    compiled : bool
        The compiled pair loop (:mod:`.pairs`); False: the numpy reference.
    exact : bool
        Blake's exact image system (the Oseen singularities, long-ranged: use an
        infinite ``cutoff``) instead of the screened local one.
    """
    points = np.atleast_2d(np.asarray(points, dtype=float))
    out = np.zeros((len(points), 3))
    if len(planes) == 0 or len(points) == 0:
        return out
    ystar = planes.mirrors(sources)
    if compiled and (pair_weight is None or isinstance(pair_weight, Blend)):
        from .pairs import contiguous, image_velocity  # numba loads on first use

        F = np.asarray(forces, dtype=float)[planes.source] * planes.weight[:, None]
        mode, radius = (0, 1.0) if pair_weight is None else (pair_weight.mode,
                                                               pair_weight.radius)
        image_velocity(out, *contiguous(points, ystar, F, planes.normal, planes.height),
                       float(alpha), float(min(cutoff, 1e300)), 1.0 / (8.0 * np.pi * mu),
                       float(radius), mode, bool(exact))
        return out
    coo = cKDTree(points).sparse_distance_matrix(cKDTree(ystar), cutoff,
                                                 output_type="coo_matrix")
    i, k = coo.row, coo.col
    if i.size == 0:
        return out
    w = planes.weight[k]
    if pair_weight is not None:
        w = w * pair_weight(coo.data)
    F = np.asarray(forces)[planes.source[k]] * w[:, None]
    rows = _image_rows(points[i] - ystar[k], F, planes.normal[k], planes.height[k],
                       _oseen_radial if exact else _local_radial, alpha)
    for c in range(3):
        out[:, c] = np.bincount(i, weights=rows[:, c], minlength=len(points))
    return out / (8.0 * np.pi * mu)


def modified_gaussian_derivatives(r, alpha: float):
    """``g(r)``, ``g'(r)/r`` and ``∇²g`` of the modified Gaussian (units ``1/a³``, ``1/a⁵``).

    ``g = (α³/π^{3/2}) e^{−s²}(5/2 − s²)``, ``s = αr``;
    ``g'/r = −2α² (α³/π^{3/2}) e^{−s²}(7/2 − s²)``;
    ``∇²g = −2α² (α³/π^{3/2}) e^{−s²}(21/2 − 12 s² + 2 s⁴)``.
    """
    s2 = (alpha * np.asarray(r, dtype=float)) ** 2
    k = alpha**3 / np.pi**1.5 * np.exp(-s2)
    return (k * (2.5 - s2), -2.0 * alpha * alpha * k * (3.5 - s2),
            -2.0 * alpha * alpha * k * (10.5 - 12.0 * s2 + 2.0 * s2 * s2))


def image_force_density(sources, forces, planes: ImagePlanes, points, alpha: float,
                        cutoff: float, points_tree: cKDTree | None = None,
                        compiled: bool = True) -> np.ndarray:
    """Body force of the global images at ``points``: ``Σ_k χ_k f_img(x; y_k, F_k)``, (m, 3).

    ``f_img = −F g(R) + h² (DF) ∇²g(R) − 2h n [(DF)·R] g'(R)/R`` with ``R = x − y*``
    (``μU/a²`` for forces in ``μUa``); zero beyond ``cutoff`` of ``y*``.
    """
    points = np.atleast_2d(np.asarray(points, dtype=float))
    out = np.zeros((len(points), 3))
    if len(planes) == 0 or len(points) == 0:
        return out
    ystar = planes.mirrors(sources)
    if compiled:
        from .pairs import contiguous, image_density  # numba loads on first use

        F = np.asarray(forces, dtype=float)[planes.source] * planes.weight[:, None]
        image_density(out, *contiguous(points, ystar, F, planes.normal, planes.height),
                      float(alpha), float(cutoff))
        return out
    tree = cKDTree(points) if points_tree is None else points_tree
    coo = cKDTree(ystar).sparse_distance_matrix(tree, cutoff, output_type="coo_matrix")
    k, i = coo.row, coo.col
    if i.size == 0:
        return out
    R = points[i] - ystar[k]
    g, g1r, lap = modified_gaussian_derivatives(np.sqrt(np.einsum("ij,ij->i", R, R)), alpha)
    F = np.asarray(forces)[planes.source[k]] * planes.weight[k][:, None]
    n, h = planes.normal[k], planes.height[k]
    fn = np.einsum("ij,ij->i", F, n)
    rD = np.einsum("ij,ij->i", R, F) - 2.0 * fn * np.einsum("ij,ij->i", R, n)
    c_F = h * h * lap  # DF = F - 2 fn n
    rows = (c_F - g)[:, None] * F - (2.0 * fn * c_F + 2.0 * h * rD * g1r)[:, None] * n
    for c in range(3):
        out[:, c] = np.bincount(i, weights=rows[:, c], minlength=len(points))
    return out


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
    inside : callable ``points -> bool``, optional
        The fluid domain (an image whose mirror point is in the fluid is dropped).
    """

    def __init__(self, patches, h_max: float, h_full: float | None = None, inside=None):
        self.patches = list(patches)
        self.h_max = float(h_max)
        self.h_full = (2.0 / 3.0) * self.h_max if h_full is None else float(h_full)
        self.inside = inside

    @property
    def walls(self):
        """A distance object over all patches (``query`` gives the nearest of them)."""
        return _NearestOf(self.patches)

    def planes(self, sources: np.ndarray) -> ImagePlanes:
        """The images of the sources ``(n, 3)``."""
        return image_planes(self.patches, np.atleast_2d(sources), self.h_full, self.h_max,
                            self.inside)


class _NearestOf:
    """``query`` over several distance objects: the nearest wall point of any of them."""

    def __init__(self, patches):
        self.patches = patches

    def query(self, points):
        P = np.atleast_2d(points)
        best = np.full(len(P), np.inf)
        nrm = np.zeros_like(P)
        for patch in self.patches:
            d, n = patch.query(P)
            better = d < best
            best[better], nrm[better] = d[better], n[better]
        return best, nrm
