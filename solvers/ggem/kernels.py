"""GGEM kernels: the Ewald-like split of the Stokeslet into local and global parts.

Hernández-Ortiz, de Pablo & Graham, PRL 98 (2007) 140602 (DESIGN.md §5).  A point
force ``F`` at ``y`` is split into ``F[δ − g]`` (local, summed directly in free
space, decays like ``exp(−α²r²)``) and ``F g`` (global, smooth, solved on the mesh
with the walls).  With ``r = x − y``, ``r = |r|``, ``r̂ = r/r`` and ``s = αr``:

- modified Gaussian (unit integral, zero second moment)
  ``g(r) = (α³/π^{3/2}) e^{−s²} (5/2 − s²)``;
- local kernel ``G_l = (1/8πμ)[(I + r̂r̂) erfc(s)/r − (I − r̂r̂)(2α/√π) e^{−s²}]``;
- global free-space kernel ``G_g = Oseen − G_l =
  (1/8πμ)[(I + r̂r̂) erf(s)/r + (I − r̂r̂)(2α/√π) e^{−s²}]``, ``G_g(0) = α/(2π^{3/2}μ) I``;
- Oseen tensor ``S = (1/8πμ)(I + r̂r̂)/r``.

Conventions: lengths in units of the capsule radius ``a``, ``α`` in ``1/a``,
forces in ``μUa`` (any consistent unit), velocities ``u = G·F``.  Arrays of
vectors are ``(n, 3)``.  All functions are vectorised over rows.

The local sums use a :class:`scipy.spatial.cKDTree` so their cost is
``O(N × neighbours within the cut-off)``, never ``O(N M)``.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree
from scipy.special import erf, erfc

__all__ = [
    "gaussian",
    "local_kernel",
    "global_kernel",
    "oseen_kernel",
    "apply_local",
    "apply_global",
    "apply_oseen",
    "local_velocity",
    "global_free_velocity",
    "oseen_velocity",
    "neighbour_pairs",
    "default_alpha",
    "default_cutoff",
    "blake_velocity",
    "H_ALPHA_RULE",
]

SQRT_PI = np.sqrt(np.pi)

#: Up to this many (target, source) pairs the local sum tests every pair in a
#: compiled loop (:mod:`.pairs`, ~5 ns a pair) instead of building KD-tree pair
#: lists and numpy temporaries (~0.5 µs a pair within the cut-off).
COMPILED_PAIRS = 20_000_000

#: The COPSS rule of thumb ``h < 1/(√2 α)`` written as ``α h ≤ H_ALPHA_RULE``
#: (``h`` the local mesh size near the sources).  :func:`default_alpha` uses it;
#: benchmarks/bench_ggem.py measures the Blake error as a function of ``α h``.
H_ALPHA_RULE = 1.0 / np.sqrt(2.0)


def default_alpha(h: float, factor: float = H_ALPHA_RULE) -> float:
    """Splitting parameter for a mesh of size ``h`` near the forces.

    Parameters
    ----------
    h : float
        Mesh size (median tetrahedron edge length, units of ``a``) in the region
        the smoothed forces cover — measure it
        (:func:`capsort.solvers.hybrid.median_edge_length`); gmsh edges come out
        ~1.35 times the nominal size-field value.
    factor : float
        ``α h``; the default is the rule ``h = 1/(√2 α)``.  Measured Blake error
        (rms relative, benchmarks/README.md "GGEM"): 0.5–0.7 % at ``α h = 0.71``,
        independent of ``h`` at fixed ``α h``; it scales like ``(α h)^3.4``
        (1.7–1.9 % at 1.0, 0.2–0.3 % at 0.5, 0.05–0.26 % at 0.35).  Smaller
        factors cost a wider local sum (``∝ (α h)^-3`` neighbours).

    Returns
    -------
    float
        ``α`` in ``1/a``.
    """
    if h <= 0:
        raise ValueError("mesh size h must be positive")
    return float(factor / h)


def default_cutoff(alpha: float) -> float:
    """Cut-off radius of the local sum, ``4/α`` (local kernel / Oseen ≈ 5e-7 there)."""
    return 4.0 / float(alpha)


def _split_r(r: np.ndarray):
    """Return ``|r|`` (n,) and ``r̂`` (n, 3), with ``r̂ = 0`` where ``r = 0``."""
    r = np.asarray(r, dtype=float)
    d = np.sqrt(np.einsum("ij,ij->i", r, r))
    with np.errstate(invalid="ignore", divide="ignore"):
        rhat = np.where(d[:, None] > 0, r / d[:, None], 0.0)
    return d, rhat


def gaussian(r, alpha: float) -> np.ndarray:
    """Modified Gaussian ``g`` of the GGEM split (units ``1/a³``).

    Parameters
    ----------
    r : array_like
        Distances ``|x − y|`` (any shape, units of ``a``).
    alpha : float
        Splitting parameter (``1/a``).
    """
    s2 = (alpha * np.asarray(r, dtype=float)) ** 2
    return (alpha**3 / np.pi**1.5) * np.exp(-s2) * (2.5 - s2)


def _coefficients(d: np.ndarray, alpha: float, part: str):
    """Scalar coefficients ``(A, B)`` with ``G = (A I + B r̂r̂)/(8πμ)`` (μ = 1).

    ``part`` is ``"local"``, ``"global"`` or ``"oseen"``.  At ``r = 0`` the global
    part takes its finite limit; local and Oseen are infinite there.
    """
    s = alpha * d
    gauss = (2.0 * alpha / SQRT_PI) * np.exp(-(s**2))
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        if part == "oseen":
            return inv, inv
        if part == "local":
            e = erfc(s) * inv
            return e - gauss, e + gauss
        if part == "global":
            # erf(s)/r → 2α/√π as r → 0; use the series below s = 1e-4 (error s⁴).
            small = s < 1e-4
            e = np.where(small, (2.0 * alpha / SQRT_PI) * (1.0 - s**2 / 3.0), erf(s) * inv)
            return e + gauss, e - gauss
    raise ValueError(f"unknown kernel part {part!r}")


def _tensor(r, alpha: float, mu: float, part: str) -> np.ndarray:
    d, rhat = _split_r(np.atleast_2d(r))
    a, b = _coefficients(d, alpha, part)
    eye = np.eye(3)[None]
    return (a[:, None, None] * eye + b[:, None, None] * rhat[:, :, None] * rhat[:, None, :]) / (
        8.0 * np.pi * mu
    )


def local_kernel(r, alpha: float, mu: float = 1.0) -> np.ndarray:
    """Local tensor ``G_l(r)``, shape ``(n, 3, 3)`` for ``r`` of shape ``(n, 3)``."""
    return _tensor(r, alpha, mu, "local")


def global_kernel(r, alpha: float, mu: float = 1.0) -> np.ndarray:
    """Global free-space tensor ``G_g(r)``, ``(n, 3, 3)``; finite at ``r = 0``."""
    return _tensor(r, alpha, mu, "global")


def oseen_kernel(r, mu: float = 1.0) -> np.ndarray:
    """Oseen tensor ``(I + r̂r̂)/(8πμ r)``, ``(n, 3, 3)``."""
    return _tensor(r, 1.0, mu, "oseen")


def _apply(r, f, alpha: float, mu: float, part: str) -> np.ndarray:
    """``G(r_k)·f_k`` for each row ``k`` without forming the tensors."""
    d, rhat = _split_r(np.atleast_2d(r))
    f = np.atleast_2d(np.asarray(f, dtype=float))
    a, b = _coefficients(d, alpha, part)
    rf = np.einsum("ij,ij->i", rhat, f)
    return (a[:, None] * f + (b * rf)[:, None] * rhat) / (8.0 * np.pi * mu)


def apply_local(r, f, alpha: float, mu: float = 1.0) -> np.ndarray:
    """Rows ``G_l(r_k)·f_k``, shape ``(n, 3)``."""
    return _apply(r, f, alpha, mu, "local")


def apply_global(r, f, alpha: float, mu: float = 1.0) -> np.ndarray:
    """Rows ``G_g(r_k)·f_k``, shape ``(n, 3)``."""
    return _apply(r, f, alpha, mu, "global")


def apply_oseen(r, f, mu: float = 1.0) -> np.ndarray:
    """Rows ``S(r_k)·f_k``, shape ``(n, 3)``."""
    return _apply(r, f, 1.0, mu, "oseen")


def neighbour_pairs(points, sources, cutoff: float, tree: cKDTree | None = None):
    """All (target, source) index pairs closer than ``cutoff``.

    Parameters
    ----------
    points : (m, 3) array
        Targets.
    sources : (n, 3) array
        Sources.
    cutoff : float
        Radius (units of ``a``).
    tree : cKDTree, optional
        A tree of ``sources`` built earlier (reuse it across calls).

    Returns
    -------
    i, j : int arrays
        Target and source indices of every pair with ``|x_i − y_j| ≤ cutoff``.
    """
    points = np.atleast_2d(np.asarray(points, dtype=float))
    sources = np.atleast_2d(np.asarray(sources, dtype=float))
    if len(points) == 0 or len(sources) == 0:
        e = np.zeros(0, dtype=np.int64)
        return e, e
    if tree is None:
        tree = cKDTree(sources)
    ptree = cKDTree(points)
    coo = ptree.sparse_distance_matrix(tree, cutoff, output_type="coo_matrix")
    # The "coo_matrix" output keeps coincident pairs (distance 0): the caller
    # decides about self-interaction.
    return coo.row.astype(np.int64), coo.col.astype(np.int64)


def local_velocity(
    sources,
    forces,
    points,
    alpha: float,
    cutoff: float | None = None,
    mu: float = 1.0,
    include_self: bool = False,
    tree: cKDTree | None = None,
    self_tol: float = 1e-12,
    chunk_pairs: int = 2_000_000,
    pair_weight=None,
) -> np.ndarray:
    """Local velocity ``u_l(x_i) = Σ_j G_l(x_i − y_j)·F_j`` over neighbours.

    Parameters
    ----------
    sources, forces : (n, 3) arrays
        Point-force positions (``a``) and forces.
    points : (m, 3) array
        Targets.
    alpha : float
        Splitting parameter (``1/a``).
    cutoff : float, optional
        Radius of the sum, default ``4/α``.
    mu : float
        Viscosity.
    include_self : bool
        If False, pairs whose distance is below ``self_tol`` (a target on a source:
        the self-interaction) are skipped.  If True such a pair is an error, since
        ``G_l`` is singular at ``r = 0``.
    tree : cKDTree, optional
        Tree of ``sources`` to reuse.
    chunk_pairs : int
        Rough bound on the (target, source) pairs handled at once.
    pair_weight : callable ``distance -> weight``, optional
        Weight of each (target, source) pair as a function of its distance: a
        partition of unity between two quadratures of the same force
        distribution (:mod:`capsort.solvers.ggem.walls`).

    Returns
    -------
    (m, 3) array
    """
    sources = np.atleast_2d(np.asarray(sources, dtype=float))
    forces = np.atleast_2d(np.asarray(forces, dtype=float))
    points = np.atleast_2d(np.asarray(points, dtype=float))
    cutoff = default_cutoff(alpha) if cutoff is None else cutoff
    n_pairs = len(points) * len(sources)
    mode = 0 if pair_weight is None else getattr(pair_weight, "mode", None)
    dense_oseen = alpha == 0.0 and mode in (0, 2) and not np.isfinite(cutoff)
    if (not include_self and mode is not None
            and (n_pairs <= COMPILED_PAIRS or np.isfinite(cutoff) or dense_oseen)):
        # The compiled loop (no pair lists); numba loads on this first compiled
        # call, not with the package.  Many pairs and a finite cut-off: in dense
        # blocks of nearby sources and targets; every pair of the Oseen sum
        # (the imaged sources, no cut-off): vectorised, ~100× the pair lists.
        from .pairs import columns, contiguous, cutoff_sum, local_velocity_all, oseen_velocity_dense

        out = np.zeros((len(points), 3))
        radius = 1.0 if pair_weight is None else pair_weight.radius
        if dense_oseen:  # vectorised Oseen sum
            oseen_velocity_dense(out, *columns(points, sources, forces),
                                 1.0 / (8.0 * np.pi * mu), float(self_tol))
            if mode == 2:  # Σ (1 − w) G = Σ G − Σ_{r < radius} w G
                points, sources, forces = contiguous(points, sources, forces)
                out -= cutoff_sum(local_velocity_all, np.zeros_like(out), points,
                                  (sources, forces), (0.0, float(radius), 1.0 / (8.0 * np.pi * mu),
                                                      float(radius), 1, float(self_tol)), radius)
            return out
        points, sources, forces = contiguous(points, sources, forces)
        return cutoff_sum(local_velocity_all, out, points, (sources, forces),
                          (float(alpha), float(cutoff), 1.0 / (8.0 * np.pi * mu),
                           float(radius), mode, float(self_tol)), cutoff)
    if tree is None and len(sources):
        tree = cKDTree(sources)
    out = np.zeros((len(points), 3))
    # Targets in blocks so that the pair arrays stay ~chunk_pairs long (memory and
    # cache: a capsule of 8000 points within one cut-off has 6.4e7 pairs).
    density = len(sources) * min(1.0, (2 * cutoff) ** 3 / max(_extent_volume(sources), 1e-300))
    block = max(1, int(chunk_pairs // max(1.0, density)))
    for a in range(0, len(points), block):
        out[a : a + block] = _local_block(sources, forces, points[a : a + block], alpha, cutoff,
                                          mu, include_self, tree, self_tol, pair_weight)
    return out


def _extent_volume(x: np.ndarray) -> float:
    """Volume of the bounding box of ``x`` (padded so flat clouds are not zero)."""
    if len(x) == 0:
        return 0.0
    ext = np.ptp(x, axis=0)
    return float(np.prod(ext + 1e-3 * max(ext.max(), 1.0)))


def _local_block(sources, forces, points, alpha, cutoff, mu, include_self, tree, self_tol,
                 pair_weight=None):
    """``u_l`` at one block of targets; lean on purpose (this is the hot loop)."""
    out = np.zeros((len(points), 3))
    if len(points) == 0 or len(sources) == 0:
        return out
    pairs = cKDTree(points).sparse_distance_matrix(tree, cutoff, output_type="ndarray")
    i, j, d = pairs["i"], pairs["j"], pairs["v"]
    close = d <= self_tol
    if np.any(close):
        if include_self:
            raise ValueError("a target coincides with a source: G_l is singular there")
        keep = ~close
        i, j, d = i[keep], j[keep], d[keep]
    r = points[i] - sources[j]
    f = forces[j] if pair_weight is None else forces[j] * pair_weight(d)[:, None]
    A, B = _coefficients(d, alpha, "local")
    inv = 1.0 / d
    a = A / (8.0 * np.pi * mu)
    # b r̂r̂·F written with the unnormalised r: b/d² (r·F) r
    rf = (B * inv * inv / (8.0 * np.pi * mu)) * np.einsum("ij,ij->i", r, f)
    for c in range(3):
        out[:, c] = np.bincount(i, weights=a * f[:, c] + rf * r[:, c], minlength=len(points))
    return out


def _dense_sum(sources, forces, points, fn, chunk: int = 2_000_000) -> np.ndarray:
    """Direct ``O(N M)`` sum of ``fn(r, f)`` in chunks bounded by ``chunk`` pairs."""
    sources = np.atleast_2d(np.asarray(sources, dtype=float))
    forces = np.atleast_2d(np.asarray(forces, dtype=float))
    points = np.atleast_2d(np.asarray(points, dtype=float))
    out = np.zeros((len(points), 3))
    step = max(1, chunk // max(1, len(sources)))
    for a in range(0, len(points), step):
        p = points[a : a + step]
        r = (p[:, None, :] - sources[None, :, :]).reshape(-1, 3)
        f = np.broadcast_to(forces[None], (len(p), len(sources), 3)).reshape(-1, 3)
        out[a : a + step] = fn(r, f).reshape(len(p), len(sources), 3).sum(axis=1)
    return out


def global_free_velocity(sources, forces, points, alpha: float, mu: float = 1.0) -> np.ndarray:
    """Analytic global velocity in free space, ``Σ_j G_g(x_i − y_j)·F_j`` (direct sum).

    Finite at the sources (``G_g(0) = α/(2π^{3/2}μ) I``), so it always includes the
    self term.  Cost ``O(N M)`` in a compiled loop (:mod:`.pairs`; the numpy
    :func:`apply_global` is the reference the tests compare with).
    """
    from .pairs import contiguous, global_velocity_all

    sources, forces, points = (np.atleast_2d(np.asarray(a, dtype=float))
                               for a in (sources, forces, points))
    out = np.zeros((len(points), 3))
    if len(sources) and len(points) and alpha > 0.0:  # G_g vanishes at α = 0
        global_velocity_all(out, *contiguous(points, sources, forces), float(alpha),
                            1.0 / (8.0 * np.pi * mu))
    return out


def oseen_velocity(sources, forces, points, mu: float = 1.0, self_tol: float = 1e-12) -> np.ndarray:
    """Direct Oseen sum ``Σ_j S(x_i − y_j)·F_j``, skipping coincident pairs.

    The smooth (point-force) quadrature of a single layer off its surface, and
    the free-space reference of the tests; ``O(N M)`` in chunks.
    """

    def fn(r, f):
        d = np.sqrt(np.einsum("ij,ij->i", r, r))
        with np.errstate(invalid="ignore"):
            v = apply_oseen(r, f, mu)
        v[d <= self_tol] = 0.0
        return v

    return _dense_sum(sources, forces, points, fn)


def blake_velocity(sources, forces, points, wall_z: float = 0.0, mu: float = 1.0) -> np.ndarray:
    """Velocity of Stokeslets above the no-slip plane ``z = wall_z`` (Blake 1971).

    Exact reference for the wall correction.  With ``h = y_3 − wall_z`` the height
    of the source, ``r = x − y``, ``R = x − y*`` (``y*`` the mirror image) and
    ``S_ij(r) = δ_ij/r + r_i r_j/r³``:

    ``8πμ u_i = F_j [S_ij(r) − S_ij(R) + 2h D_j ∂_{R_j} H_i(R)]``,
    ``H_i = h R_i/R³ − (δ_i3/R + R_i R_3/R³)``, ``D = diag(1, 1, −1)``

    (J. R. Blake, Proc. Camb. Phil. Soc. 70 (1971) 303, eq. (4.12) written with the
    image derivatives expanded).  Direct ``O(N M)`` sum; points must not coincide
    with sources.

    Parameters
    ----------
    sources, forces : (n, 3) arrays
        Positions (``z > wall_z``) and forces.
    points : (m, 3) array
        Targets (``z ≥ wall_z``).
    wall_z : float
        Height of the wall.
    mu : float
        Viscosity.

    Returns
    -------
    (m, 3) array
    """
    sources = np.atleast_2d(np.asarray(sources, dtype=float))
    forces = np.atleast_2d(np.asarray(forces, dtype=float))
    points = np.atleast_2d(np.asarray(points, dtype=float))
    out = np.zeros((len(points), 3))
    eye = np.eye(3)
    dsign = np.array([1.0, 1.0, -1.0])
    for y, f in zip(sources, forces, strict=True):
        h = y[2] - wall_z
        ystar = np.array([y[0], y[1], wall_z - h])
        r = points - y
        R = points - ystar
        rn = np.linalg.norm(r, axis=1)[:, None, None]
        Rn = np.linalg.norm(R, axis=1)[:, None, None]
        S_r = eye / rn + r[:, :, None] * r[:, None, :] / rn**3
        S_R = eye / Rn + R[:, :, None] * R[:, None, :] / Rn**3
        Ri, Rk = R[:, :, None], R[:, None, :]  # dH[:, i, k] = ∂H_i/∂R_k
        R3 = R[:, 2][:, None, None]
        e3i = eye[2][None, :, None]
        e3k = eye[2][None, None, :]
        dH = (
            h * (eye / Rn**3 - 3.0 * Ri * Rk / Rn**5)
            + e3i * Rk / Rn**3
            - (eye * R3 + Ri * e3k) / Rn**3
            + 3.0 * Ri * R3 * Rk / Rn**5
        )
        kern = S_r - S_R + 2.0 * h * dH * dsign[None, None, :]
        out += kern @ f
    return out / (8.0 * np.pi * mu)
