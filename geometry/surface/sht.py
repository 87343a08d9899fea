"""Spherical-harmonic transforms on the canonical Gauss–Legendre grid (ducc0).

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

All ducc0 calls take ``nthreads`` (default :data:`DEFAULT_NTHREADS` = 1, see
:func:`set_default_nthreads`).
"""

from __future__ import annotations

import ducc0.sht as _sht
import numpy as np

__all__ = ["DEFAULT_NTHREADS", "set_default_nthreads", "nalm", "SphericalGrid"]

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

    def synthesis_on(self, alm, q: int, deriv1: bool = False, nthreads=None, rings=None):
        """Degree-``p`` coefficients evaluated on the canonical grid of a degree ``q >= p``.

        The same band-limited field as ``SphericalGrid(q).synthesis(resample(alm, q))``
        at a cost ``O(p² q + q² log q)`` instead of ``O(q³)`` (ducc0's ring
        synthesis with ``lmax = p`` on the finer grid's rings).  ``deriv1``: the
        scaled gradient ``(∂θ f, ∂φ f / sinθ)`` instead, with a leading axis of 2.
        ``rings``: only these ring (θ) indices of the degree-``q`` grid (default
        all); a near-wall quadrature needs a fine grid only in the patch by the
        wall, a few rings, whose cost is ``O(rings · (p² + q log q))`` whatever
        ``q``.  Returns shape ``(..., n_rings, nphi_q)``.
        """
        alms, lead = self._alms(alm)
        g = SphericalGrid(q)
        rings = np.arange(g.ntheta) if rings is None else np.asarray(rings, dtype=np.int64)
        n = len(rings)
        kw = dict(theta=np.ascontiguousarray(g.theta[rings]), lmax=self.p, mmax=self.p,
                  nphi=np.full(n, g.nphi, dtype=np.uintp), phi0=np.zeros(n),
                  ringstart=(np.arange(n) * g.nphi).astype(np.uintp), nthreads=_nt(nthreads))
        if deriv1:
            out = np.empty((2, alms.shape[0], n * g.nphi))
            for k in range(alms.shape[0]):
                out[:, k] = _sht.synthesis_deriv1(alm=alms[k : k + 1], **kw)
            return out.reshape((2,) + lead + (n, g.nphi))
        out = np.empty((alms.shape[0], 1, n * g.nphi))
        for k in range(alms.shape[0]):
            _sht.synthesis(alm=alms[k : k + 1], spin=0, map=out[k], **kw)
        return out.reshape(lead + (n, g.nphi))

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
