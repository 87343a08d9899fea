"""Spectral closed surfaces of capsules: spherical-harmonic transforms and geometry.

A capsule surface is a map ``x(θ, φ)`` from the unit sphere (the parameter
space, which is attached to material points) to R³.  Each Cartesian coordinate
is expanded in spherical harmonics up to degree ``p`` (``lmax = mmax = p``),
as in Zhao, Isfahani, Olson & Freund, JCP 229 (2010) 3726.  Lengths are in
units of the capsule radius ``a``.

Conventions (shared with :mod:`capsort.solvers` and :mod:`capsort.membrane`)
---------------------------------------------------------------------------
* Coefficients: real fields are stored as complex ``alm`` in ducc0's (healpy)
  layout, spin 0, ``m >= 0`` only, index ``m (2 lmax + 1 - m) / 2 + l``;
  orthonormal complex harmonics ``Y_lm`` (Condon–Shortley phase).
* Canonical grid of degree ``p``: ducc0 geometry ``"GL"`` (Gauss–Legendre in
  θ), ``ntheta = p + 1`` rings, ``nphi = 2 p + 2`` points per ring,
  ``phi_j = 2π j / nphi`` (``phi0 = 0``).  The rings are ordered **north to
  south**: ``theta[0]`` is the ring nearest ``θ = 0`` and ``theta`` increases
  with the index.  No node sits on a pole, so ``1/sin θ`` is finite at every
  node.  Analysis on this grid is exact for fields of degree ``<= p``.
* Grid fields have shape ``(..., ntheta, nphi)``; where a flat ``(N, 3)`` array
  of points is needed, nodes are flattened in C order, ``k = i * nphi + j``.
* Upsampled grid for nonlinear products: the canonical grid of a degree
  ``q >= p`` (same rule).  Filtering back = analysis at degree ``q`` followed by
  truncation to ``p`` (:meth:`SphericalGrid.resample`).
* Derivatives are spectral: ``∂θ`` and ``∂φ/sinθ`` from ducc0's
  ``synthesis_2d_deriv1``; ``∂φ`` multiplies ``alm`` by ``i m``; second
  derivatives use the exact identities ``f_φφ = S[-m² a]``,
  ``f_θφ = ∂θ S[i m a]`` and ``f_θθ = S[-l(l+1) a] - cotθ f_θ - f_φφ/sin²θ``
  (the spherical Laplacian), so all are exact for band-limited fields.
* Mean curvature sign: ``H = (κ1 + κ2)/2 = ½ ∇_s · n`` with the outward unit
  normal, so a sphere of radius ``R`` has ``H = +1/R`` and ``K = 1/R²``.

All ducc0 calls take ``nthreads`` (default :data:`DEFAULT_NTHREADS` = 1, see
:func:`set_default_nthreads`).
"""

from __future__ import annotations

from functools import cached_property

import ducc0.sht as _sht
import numpy as np

__all__ = [
    "DEFAULT_NTHREADS",
    "set_default_nthreads",
    "nalm",
    "SphericalGrid",
    "CapsuleSurface",
    "sphere",
    "oblate",
    "ellipsoid",
    "rotation_to_axis",
]

GEOMETRY = "GL"
DEFAULT_NTHREADS = 1


def set_default_nthreads(n: int) -> None:
    """Set the thread count used by ducc0 calls when ``nthreads`` is not given."""
    global DEFAULT_NTHREADS
    DEFAULT_NTHREADS = int(n)


def _nt(nthreads):
    return DEFAULT_NTHREADS if nthreads is None else int(nthreads)


def nalm(lmax: int) -> int:
    """Number of stored coefficients for ``lmax = mmax`` (healpy layout)."""
    return (lmax + 1) * (lmax + 2) // 2


def _lm_arrays(lmax):
    m = np.concatenate([np.full(lmax + 1 - mm, mm) for mm in range(lmax + 1)])
    l = np.concatenate([np.arange(mm, lmax + 1) for mm in range(lmax + 1)])
    return l, m


class SphericalGrid:
    """Canonical Gauss–Legendre grid and transforms of degree ``p``.

    Instances are cached: ``SphericalGrid(p) is SphericalGrid(p)``.

    Attributes
    ----------
    p : int
        Degree (``lmax = mmax = p``).
    ntheta, nphi : int
        ``p + 1`` and ``2 p + 2``.
    theta : ndarray (ntheta,)
        Colatitudes of the rings, increasing (north to south), radians.
    phi : ndarray (nphi,)
        Longitudes ``2π j / nphi``.
    w : ndarray (ntheta, nphi)
        Quadrature weights for ``∫ f dΩ`` over the unit sphere (they include
        ``sin θ``; they sum to ``4π``).
    sin_theta, cos_theta : ndarray (ntheta, 1)
        Broadcastable against grid fields.
    l, m : ndarray (nalm,)
        Degree and order of each stored coefficient.
    alm_weight : ndarray (nalm,)
        1 for ``m = 0`` and 2 for ``m > 0``: the inner product
        ``<a, b> = Σ alm_weight Re(conj(a) b)`` for which ducc0's adjoint
        transforms are adjoints.
    """

    _cache: dict[int, SphericalGrid] = {}

    def __new__(cls, p: int):
        p = int(p)
        if p < 1:
            raise ValueError(f"degree p must be >= 1, got {p}")
        inst = cls._cache.get(p)
        if inst is None:
            inst = super().__new__(cls)
            inst._setup(p)
            cls._cache[p] = inst
        return inst

    def _setup(self, p):
        self.p = p
        self.lmax = p
        self.ntheta = p + 1
        self.nphi = 2 * p + 2
        self.nalm = nalm(p)
        self.shape = (self.ntheta, self.nphi)
        self.npoints = self.ntheta * self.nphi
        x, _ = np.polynomial.legendre.leggauss(self.ntheta)
        # leggauss returns ascending cos θ; ducc0's GL rings start at the north pole.
        self.theta = np.arccos(x[::-1])
        self.phi = 2.0 * np.pi * np.arange(self.nphi) / self.nphi
        ringw = _sht.get_gridweights(GEOMETRY, self.ntheta)
        self.w = np.repeat((ringw / self.nphi)[:, None], self.nphi, axis=1)
        self.sin_theta = np.sin(self.theta)[:, None]
        self.cos_theta = np.cos(self.theta)[:, None]
        self.l, self.m = _lm_arrays(p)
        self.alm_weight = np.where(self.m == 0, 1.0, 2.0)
        self._sqrt_ll1 = np.sqrt(self.l * (self.l + 1.0))
        for arr in (self.theta, self.phi, self.w, self.l, self.m):
            arr.setflags(write=False)

    def __repr__(self):
        return f"SphericalGrid(p={self.p}: GL {self.ntheta}x{self.nphi})"

    def __reduce__(self):
        return (SphericalGrid, (self.p,))

    # ------------------------------------------------------------------ helpers
    def _maps(self, f):
        f = np.asarray(f, dtype=np.float64)
        if f.shape[-2:] != self.shape:
            raise ValueError(f"grid field must end with shape {self.shape}, got {f.shape}")
        return f.reshape((-1,) + self.shape), f.shape[:-2]

    def _alms(self, alm):
        alm = np.asarray(alm, dtype=np.complex128)
        if alm.shape[-1] != self.nalm:
            raise ValueError(f"alm must end with length {self.nalm}, got {alm.shape}")
        return alm.reshape(-1, self.nalm), alm.shape[:-1]

    def _kw(self, nthreads):
        return dict(lmax=self.p, mmax=self.p, geometry=GEOMETRY, nthreads=_nt(nthreads))

    def theta_grid(self):
        """θ at every node, shape (ntheta, nphi)."""
        return np.repeat(self.theta[:, None], self.nphi, axis=1)

    def phi_grid(self):
        """φ at every node, shape (ntheta, nphi)."""
        return np.repeat(self.phi[None, :], self.ntheta, axis=0)

    # --------------------------------------------------------------- transforms
    def analysis(self, f, nthreads=None):
        """Grid field(s) ``(..., ntheta, nphi)`` -> coefficients ``(..., nalm)``.

        Exact (to round-off) for fields of degree ``<= p``; otherwise the
        quadrature projection onto degree ``p``.
        """
        maps, lead = self._maps(f)
        out = np.empty((maps.shape[0], self.nalm), dtype=np.complex128)
        kw = self._kw(nthreads)
        for k in range(maps.shape[0]):
            out[k] = _sht.analysis_2d(map=maps[k : k + 1], spin=0, **kw)[0]
        return out.reshape(lead + (self.nalm,))

    def synthesis(self, alm, nthreads=None):
        """Coefficients ``(..., nalm)`` -> grid field(s) ``(..., ntheta, nphi)``."""
        alms, lead = self._alms(alm)
        out = np.empty((alms.shape[0],) + self.shape)
        kw = self._kw(nthreads)
        for k in range(alms.shape[0]):
            _sht.synthesis_2d(alm=alms[k : k + 1], spin=0, ntheta=self.ntheta,
                              nphi=self.nphi, map=out[k : k + 1], **kw)
        return out.reshape(lead + self.shape)

    def synthesis_deriv1(self, alm, nthreads=None):
        """Scaled gradient ``(∂θ f, ∂φ f / sinθ)``, shape ``(2, ..., ntheta, nphi)``."""
        alms, lead = self._alms(alm)
        out = np.empty((2, alms.shape[0]) + self.shape)
        kw = self._kw(nthreads)
        for k in range(alms.shape[0]):
            d = _sht.synthesis_2d_deriv1(alm=alms[k : k + 1], ntheta=self.ntheta,
                                         nphi=self.nphi, **kw)
            out[:, k] = d
        return out.reshape((2,) + lead + self.shape)

    def gradient(self, alm, nthreads=None):
        """Parametric derivatives ``(∂θ f, ∂φ f)``, shape ``(2, ..., ntheta, nphi)``."""
        d = self.synthesis_deriv1(alm, nthreads)
        d[1] *= self.sin_theta
        return d

    def dphi(self, alm):
        """Coefficients of ``∂φ f`` (exact: multiply by ``i m``)."""
        return np.asarray(alm) * (1j * self.m)

    def laplacian(self, alm):
        """Coefficients of the unit-sphere Laplacian ``Δ f`` (multiply by ``-l(l+1)``)."""
        return np.asarray(alm) * (-self.l * (self.l + 1.0))

    def second_derivatives(self, alm, nthreads=None):
        """Spectral second derivatives ``(f_θθ, f_θφ, f_φφ)``, shape ``(3, ..., nt, nphi)``.

        ``f_φφ = S[-m² a]``, ``f_θφ = ∂θ S[i m a]`` and, from the Laplacian,
        ``f_θθ = S[-l(l+1) a] - cotθ f_θ - f_φφ / sin²θ``; exact for band-limited
        fields (GL nodes avoid the poles; cancellation near them costs at most
        ~``log10(1/sin²θ_1)`` digits, ``θ_1 ≈ 2.4/(p + 1.5)``).
        """
        alm = np.asarray(alm, dtype=np.complex128)
        s, c = self.sin_theta, self.cos_theta
        f_t = self.synthesis_deriv1(alm, nthreads)[0]
        f_pp = self.synthesis(alm * (-(self.m.astype(float) ** 2)), nthreads)
        f_tp = self.synthesis_deriv1(self.dphi(alm), nthreads)[0]
        f_tt = self.synthesis(self.laplacian(alm), nthreads) - (c / s) * f_t - f_pp / s**2
        return np.stack([f_tt, f_tp, f_pp])

    # ------------------------------------------------------------------ adjoints
    def adjoint_synthesis(self, f, nthreads=None):
        """Adjoint of :meth:`synthesis` (w.r.t. the ``alm_weight`` inner product)."""
        maps, lead = self._maps(f)
        out = np.empty((maps.shape[0], self.nalm), dtype=np.complex128)
        kw = self._kw(nthreads)
        for k in range(maps.shape[0]):
            out[k] = _sht.adjoint_synthesis_2d(map=maps[k : k + 1], spin=0, **kw)[0]
        return out.reshape(lead + (self.nalm,))

    def adjoint_synthesis_deriv1(self, g_theta, g_phi, nthreads=None):
        """Adjoint of :meth:`synthesis_deriv1`: maps ``(g_θ, g_φ)`` -> ``(..., nalm)``.

        Uses ducc0's spin-1 ``GRAD_ONLY`` adjoint times ``sqrt(l(l+1))`` (the
        deriv1 synthesis is the spin-1 gradient synthesis of ``sqrt(l(l+1)) a``).
        """
        gt, lead = self._maps(g_theta)
        gp, _ = self._maps(g_phi)
        out = np.empty((gt.shape[0], self.nalm), dtype=np.complex128)
        kw = self._kw(nthreads)
        for k in range(gt.shape[0]):
            m2 = np.stack([gt[k], gp[k]])
            out[k] = _sht.adjoint_synthesis_2d(map=m2, spin=1, mode="GRAD_ONLY", **kw)[0]
        out *= self._sqrt_ll1
        return out.reshape(lead + (self.nalm,))

    def adjoint_analysis(self, alm, nthreads=None):
        """Adjoint of :meth:`analysis`: ``(..., nalm)`` -> ``(..., ntheta, nphi)``."""
        alms, lead = self._alms(alm)
        out = np.empty((alms.shape[0],) + self.shape)
        kw = self._kw(nthreads)
        for k in range(alms.shape[0]):
            _sht.adjoint_analysis_2d(alm=alms[k : k + 1], spin=0, ntheta=self.ntheta,
                                     nphi=self.nphi, map=out[k : k + 1], **kw)
        return out.reshape(lead + self.shape)

    # ------------------------------------------------------- other evaluations
    def synthesis_at(self, alm, theta, phi, epsilon=1e-13, nthreads=None):
        """Evaluate the expansion at arbitrary parametric points.

        Parameters
        ----------
        alm : array (..., nalm)
        theta, phi : array-like (n,)
            Colatitude in ``[0, π]`` and longitude (any real; wrapped to [0, 2π)).
        epsilon : float
            Requested accuracy of ducc0's ``synthesis_general`` (>= 2e-13),
            relative to the coefficient norm.

        Returns
        -------
        ndarray (..., n)
        """
        alms, lead = self._alms(alm)
        theta = np.atleast_1d(np.asarray(theta, dtype=np.float64))
        phi = np.mod(np.atleast_1d(np.asarray(phi, dtype=np.float64)), 2.0 * np.pi)
        loc = np.ascontiguousarray(np.stack([theta.ravel(), phi.ravel()], axis=-1))
        out = np.empty((alms.shape[0], loc.shape[0]))
        for k in range(alms.shape[0]):
            out[k] = _sht.synthesis_general(alm=alms[k : k + 1], spin=0, lmax=self.p,
                                            mmax=self.p, loc=loc, epsilon=epsilon,
                                            nthreads=_nt(nthreads))[0]
        return out.reshape(lead + theta.shape)

    def synthesis_deriv1_at(self, alm, theta, phi, epsilon=1e-13, nthreads=None):
        """Scaled gradient ``(∂θ f, ∂φ f / sinθ)`` at arbitrary points, shape (2, ..., n).

        ducc0's ``synthesis_general`` in ``DERIV1`` mode (the same convention
        as :meth:`synthesis_deriv1`).
        """
        alms, lead = self._alms(alm)
        theta = np.atleast_1d(np.asarray(theta, dtype=np.float64))
        phi = np.mod(np.atleast_1d(np.asarray(phi, dtype=np.float64)), 2.0 * np.pi)
        loc = np.ascontiguousarray(np.stack([theta.ravel(), phi.ravel()], axis=-1))
        out = np.empty((2, alms.shape[0], loc.shape[0]))
        for k in range(alms.shape[0]):
            out[:, k] = _sht.synthesis_general(alm=alms[k : k + 1], spin=1, lmax=self.p,
                                               mmax=self.p, loc=loc, epsilon=epsilon,
                                               mode="DERIV1", nthreads=_nt(nthreads))
        return out.reshape((2,) + lead + theta.shape)

    def resample(self, alm, q):
        """Re-index coefficients of degree ``p`` as degree ``q`` (zero-pad or truncate)."""
        alm = np.asarray(alm)
        src, dst = _resample_index(self.p, int(q))
        out = np.zeros(alm.shape[:-1] + (nalm(q),), dtype=np.complex128)
        out[..., dst] = alm[..., src]
        return out

    def upsample(self, f, q, nthreads=None):
        """Grid field of degree ``p`` -> the same band-limited field on grid ``q``."""
        return SphericalGrid(q).synthesis(self.resample(self.analysis(f, nthreads), q),
                                          nthreads)

    def filter_from(self, f_q, q, nthreads=None):
        """Field on grid ``q`` -> degree-``p`` coefficients (analysis at ``q``, truncate)."""
        return SphericalGrid(q).resample(SphericalGrid(q).analysis(f_q, nthreads), self.p)


_RESAMPLE_CACHE: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}


def _resample_index(p, q):
    key = (p, q)
    if key not in _RESAMPLE_CACHE:
        r = min(p, q)
        l, m = _lm_arrays(r)
        src = m * (2 * p + 1 - m) // 2 + l
        dst = m * (2 * q + 1 - m) // 2 + l
        _RESAMPLE_CACHE[key] = (src, dst)
    return _RESAMPLE_CACHE[key]


class CapsuleSurface:
    """Closed surface ``x(θ, φ)`` expanded in spherical harmonics to degree ``p``.

    Build with :meth:`from_grid`, :meth:`from_coeffs`, :func:`sphere`,
    :func:`oblate` or :func:`ellipsoid`.  Instances are treated as immutable;
    geometric quantities are computed on first use and cached.

    Attributes
    ----------
    p : int
    coeffs : ndarray (3, nalm), complex
    sgrid : SphericalGrid
    """

    def __init__(self, coeffs, p, nthreads=None):
        self.p = int(p)
        self.sgrid = SphericalGrid(self.p)
        coeffs = np.array(coeffs, dtype=np.complex128)
        if coeffs.shape != (3, self.sgrid.nalm):
            raise ValueError(f"coeffs must have shape (3, {self.sgrid.nalm}), got {coeffs.shape}")
        coeffs[:, self.sgrid.m == 0] = coeffs[:, self.sgrid.m == 0].real  # real fields
        coeffs.setflags(write=False)
        self.coeffs = coeffs
        self.nthreads = nthreads

    # ------------------------------------------------------------ construction
    @classmethod
    def from_grid(cls, X, p, nthreads=None):
        """From node positions ``X`` of shape (3, ntheta, nphi) on the grid of degree ``p``.

        ``X`` is projected onto degree ``p``; :attr:`grid` returns the projected
        (re-synthesised) positions, equal to ``X`` if ``X`` is band-limited.
        """
        X = np.asarray(X, dtype=np.float64)
        g = SphericalGrid(p)
        if X.shape != (3,) + g.shape:
            raise ValueError(f"X must have shape (3, {g.ntheta}, {g.nphi}), got {X.shape}")
        return cls(g.analysis(X, nthreads), p, nthreads)

    @classmethod
    def from_coeffs(cls, alm, p, nthreads=None):
        """From coefficients ``alm`` of shape (3, nalm(p))."""
        return cls(alm, p, nthreads)

    @classmethod
    def from_points(cls, pts, p, nthreads=None):
        """From a flat (N, 3) array of node positions in C order."""
        g = SphericalGrid(p)
        return cls.from_grid(np.asarray(pts).T.reshape((3,) + g.shape), p, nthreads)

    def __repr__(self):
        return f"CapsuleSurface(p={self.p}, area={self.area():.6g}, volume={self.volume():.6g})"

    # --------------------------------------------------------------- positions
    @cached_property
    def grid(self) -> np.ndarray:
        """Node positions, shape (3, ntheta, nphi)."""
        return self.sgrid.synthesis(self.coeffs, self.nthreads)

    def points(self) -> np.ndarray:
        """Node positions flattened in C order, shape (N, 3), ``N = ntheta * nphi``."""
        return self.grid.reshape(3, -1).T.copy()

    def evaluate(self, theta, phi, epsilon=1e-13):
        """Positions at arbitrary parametric points, shape (3, n)."""
        return self.sgrid.synthesis_at(self.coeffs, theta, phi, epsilon, self.nthreads)

    # ----------------------------------------------------------------- tangents
    @cached_property
    def _deriv1(self):
        return self.sgrid.synthesis_deriv1(self.coeffs, self.nthreads)

    @property
    def x_theta(self) -> np.ndarray:
        """``∂x/∂θ``, shape (3, ntheta, nphi)."""
        return self._deriv1[0]

    @property
    def x_phi_scaled(self) -> np.ndarray:
        """``(∂x/∂φ) / sinθ`` (finite at the poles), shape (3, ntheta, nphi)."""
        return self._deriv1[1]

    @cached_property
    def x_phi(self) -> np.ndarray:
        """``∂x/∂φ``, shape (3, ntheta, nphi)."""
        return self._deriv1[1] * self.sgrid.sin_theta

    @cached_property
    def _cross(self):
        return np.cross(self.x_theta, self.x_phi_scaled, axis=0)

    @cached_property
    def jacobian(self) -> np.ndarray:
        """``|x_θ × x_φ| / sinθ``: area element per unit solid angle, (ntheta, nphi)."""
        return np.sqrt(np.einsum("i...,i...->...", self._cross, self._cross))

    @cached_property
    def normal(self) -> np.ndarray:
        """Unit normal ``x_θ × x_φ / |x_θ × x_φ|`` (outward for the constructors here)."""
        return self._cross / self.jacobian

    def metric(self) -> np.ndarray:
        """Covariant metric ``(g_θθ, g_θφ, g_φφ)``, shape (3, ntheta, nphi)."""
        a, b = self.x_theta, self.x_phi
        return np.stack([np.sum(a * a, 0), np.sum(a * b, 0), np.sum(b * b, 0)])

    # ---------------------------------------------------------------- curvature
    @cached_property
    def _fundamental_forms(self):
        s = self.sgrid.sin_theta
        xtt, xtp, xpp = self.sgrid.second_derivatives(self.coeffs, self.nthreads)
        a, b, n = self.x_theta, self.x_phi_scaled, self.normal
        E, F, G = np.sum(a * a, 0), np.sum(a * b, 0), np.sum(b * b, 0)
        L = np.sum(xtt * n, 0)
        M = np.sum(xtp * n, 0) / s
        N = np.sum(xpp * n, 0) / s**2
        return E, F, G, L, M, N

    @cached_property
    def mean_curvature(self) -> np.ndarray:
        """Mean curvature ``H = ½ ∇_s·n`` on the grid; sphere of radius R: ``+1/R``."""
        E, F, G, L, M, N = self._fundamental_forms
        return -(E * N - 2 * F * M + G * L) / (2.0 * (E * G - F * F))

    @cached_property
    def gaussian_curvature(self) -> np.ndarray:
        """Gaussian curvature ``K`` on the grid (sphere: ``1/R²``)."""
        E, F, G, L, M, N = self._fundamental_forms
        return (L * N - M * M) / (E * G - F * F)

    # --------------------------------------------------------------- integrals
    def weights(self) -> np.ndarray:
        """Area weights: ``∫ f dA ≈ Σ f * weights()`` over the nodes, (ntheta, nphi).

        ``weights = jacobian * w`` with the GL solid-angle weights; the pole
        singularity of ``x_φ`` is absorbed by working with ``x_φ/sinθ``.
        """
        return self.jacobian * self.sgrid.w

    def integrate(self, f) -> np.ndarray:
        """``∫ f dA`` of a grid field (..., ntheta, nphi)."""
        return np.sum(np.asarray(f) * self.weights(), axis=(-2, -1))

    def area(self) -> float:
        """Surface area."""
        return float(np.sum(self.weights()))

    def _x_dot_ndA(self):
        # x·n dA per unit solid angle, without dividing by the jacobian.
        return np.einsum("i...,i...->...", self.grid, self._cross) * self.sgrid.w

    def volume(self) -> float:
        """Enclosed volume ``(1/3) ∫ x·n dA`` (divergence theorem)."""
        return float(np.sum(self._x_dot_ndA()) / 3.0)

    def centroid(self) -> np.ndarray:
        """Volume centroid ``(1/V) ∫ x dV = (1/4V) ∫ x (x·n) dA``, shape (3,)."""
        return np.sum(self.grid * self._x_dot_ndA(), axis=(1, 2)) / (4.0 * self.volume())

    def inertia_tensor(self) -> np.ndarray:
        """Inertia tensor of the enclosed volume (unit density) about its centroid.

        ``I_ij = ∫ (r² δ_ij - r_i r_j) dV`` with ``r = x - centroid``, from
        ``∫ r_i r_j dV = (1/5) ∫ r_i r_j (r·n) dA``.  Shape (3, 3).
        """
        r = self.grid - self.centroid()[:, None, None]
        rn = np.einsum("i...,i...->...", r, self._cross) * self.sgrid.w
        S = np.einsum("iab,jab,ab->ij", r, r, rn) / 5.0
        return np.trace(S) * np.eye(3) - S

    def equivalent_ellipsoid(self):
        """Semi-axes and axes of the ellipsoid with the same volume inertia tensor.

        For an ellipsoid ``I = (V/5) diag(b²+c², a²+c², a²+b²)``, inverted here.

        Returns
        -------
        semi_axes : ndarray (3,)
            Descending.
        axes : ndarray (3, 3)
            Column ``k`` is the unit direction of ``semi_axes[k]``.
        """
        vals, vecs = np.linalg.eigh(self.inertia_tensor())  # ascending moments
        V = self.volume()
        sq = 2.5 / V * (np.sum(vals) - 2.0 * vals)  # a_k² = (5/2V)(I_i + I_j - I_k)
        return np.sqrt(np.maximum(sq, 0.0)), vecs

    def taylor_deformation(self, plane_normal=None) -> float:
        """Taylor deformation ``D = (L − B)/(L + B)`` of the equivalent ellipsoid.

        ``L, B`` are the longest and shortest semi-axes, or, with
        ``plane_normal`` (e.g. the vorticity axis of a shear flow), the longest
        and shortest semi-axes of the ellipse cut by that plane (axes chosen as
        the two most in-plane principal directions).
        """
        ax, vecs = self.equivalent_ellipsoid()
        if plane_normal is None:
            L, B = ax[0], ax[2]
        else:
            nrm = np.asarray(plane_normal, dtype=float)
            out_of_plane = np.argmax(np.abs(vecs.T @ nrm) / np.linalg.norm(nrm))
            keep = [k for k in range(3) if k != out_of_plane]
            L, B = ax[keep[0]], ax[keep[1]]
        return float((L - B) / (L + B))

    def extent(self, q=None) -> np.ndarray:
        """Length of the capsule along x, y, z (max − min over a grid of degree ``q``).

        ``q`` defaults to ``max(4p, 64)``; this is a grid maximum, so the error
        is second order in the node spacing at the extremal points (relative
        ~1e-4 with the default).
        """
        q = max(4 * self.p, 64) if q is None else int(q)
        X = SphericalGrid(q).synthesis(self.sgrid.resample(self.coeffs, q), self.nthreads)
        X = X.reshape(3, -1)
        return X.max(axis=1) - X.min(axis=1)

    # -------------------------------------------------------------- transforms
    def upsample(self, q) -> CapsuleSurface:
        """The same surface represented at degree ``q`` (``q < p`` truncates)."""
        return CapsuleSurface(self.sgrid.resample(self.coeffs, q), q, self.nthreads)

    def translated(self, d) -> CapsuleSurface:
        """The surface moved by the vector ``d``."""
        c = np.array(self.coeffs)
        c[:, 0] += np.asarray(d, dtype=float) * np.sqrt(4.0 * np.pi)  # Y_00 = 1/sqrt(4π)
        return CapsuleSurface(c, self.p, self.nthreads)

    def rotated(self, R, center=None) -> CapsuleSurface:
        """The surface rotated by the 3×3 matrix ``R`` about ``center`` (default origin).

        The parametrisation (material labels) is carried along: node ``k`` of the
        result is ``R (x_k - c) + c``.
        """
        R = np.asarray(R, dtype=float)
        out = CapsuleSurface(R @ self.coeffs, self.p, self.nthreads)
        if center is not None:
            c = np.asarray(center, dtype=float)
            out = out.translated(c - R @ c)
        return out

    def scaled(self, factor, center=None) -> CapsuleSurface:
        """The surface scaled by ``factor`` about ``center`` (default origin)."""
        out = CapsuleSurface(float(factor) * self.coeffs, self.p, self.nthreads)
        if center is not None:
            c = np.asarray(center, dtype=float)
            out = out.translated(c - float(factor) * c)
        return out


# ---------------------------------------------------------------- constructors
def rotation_to_axis(axis) -> np.ndarray:
    """A rotation matrix mapping ``e_z`` to the unit vector along ``axis``."""
    n = np.asarray(axis, dtype=float)
    n = n / np.linalg.norm(n)
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(helper, n)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    return np.stack([u, v, n], axis=1)


def ellipsoid(p, semi_axes=(1.0, 1.0, 1.0), rotation=None, center=(0.0, 0.0, 0.0),
              nthreads=None) -> CapsuleSurface:
    """Ellipsoid ``x = c + Q (A sinθcosφ, B sinθsinφ, C cosθ)`` (exactly degree 1).

    Parameters
    ----------
    semi_axes : (A, B, C)
        Semi-axes along the local x, y, z (in units of ``a``).
    rotation : (3, 3) array or None
        Local-to-global rotation ``Q`` (default identity).
    """
    g = SphericalGrid(p)
    th, ph = g.theta_grid(), g.phi_grid()
    A, B, C = semi_axes
    local = np.stack([A * np.sin(th) * np.cos(ph), B * np.sin(th) * np.sin(ph), C * np.cos(th)])
    Q = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
    X = np.einsum("ij,j...->i...", Q, local) + np.asarray(center, dtype=float)[:, None, None]
    return CapsuleSurface.from_grid(X, p, nthreads)


def sphere(p, radius=1.0, center=(0.0, 0.0, 0.0), nthreads=None) -> CapsuleSurface:
    """Sphere of radius ``radius`` with the standard parametrisation (pole along z)."""
    return ellipsoid(p, (radius, radius, radius), None, center, nthreads)


def oblate(p, aspect_ratio=1.0 / 1.2, axis=(0.0, 1.0, 0.0), volume=4.0 * np.pi / 3.0,
           center=(0.0, 0.0, 0.0), nthreads=None) -> CapsuleSurface:
    """Oblate spheroid with its short axis along ``axis``.

    Parameters
    ----------
    aspect_ratio : float
        Short / long semi-axis (paper: 1/1.2).
    axis : 3-vector
        Direction of the short (symmetry) axis; the parametric pole θ = 0 lies on it.
    volume : float
        Enclosed volume (default that of the unit sphere).
    """
    b = (3.0 * volume / (4.0 * np.pi * aspect_ratio)) ** (1.0 / 3.0)
    return ellipsoid(p, (b, b, aspect_ratio * b), rotation_to_axis(axis), center, nthreads)
