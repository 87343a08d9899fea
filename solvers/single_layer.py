"""Free-space Stokes single-layer potential on a spherical-harmonic capsule surface.

The velocity induced by a surface load ``f`` (force per unit area exerted by the
membrane on the fluid) in unbounded Stokes flow of viscosity 1 is

    u(x) = (1 / 8 pi) \\int_S  S(x - y) . f(y)  dA(y),     S(r) = I / |r| + r r / |r|^3 .

Callers scale by ``1/Ca`` (or ``1/mu``) themselves.

Conventions (shared with :mod:`capsort.geometry.surface`): degree ``p``,
``lmax = mmax = p``; real fields as complex ``alm`` in ducc0 (healpy) layout,
spin 0; canonical grid = ducc0 ``"GL"`` geometry with ``ntheta = p + 1`` Gauss–
Legendre colatitudes and ``nphi = 2p + 2`` longitudes ``phi_j = 2 pi j / nphi``;
grid fields have shape ``(..., ntheta, nphi)``.

Singular quadrature (targets on the surface)
--------------------------------------------
For a target at parametric position ``(theta0, phi0)`` the parameter sphere is
rotated so that the target sits at the north pole of a new polar frame
``(theta', phi')`` (Graham & Sloan 2002; Zhao et al., JCP 229 (2010) 3726;
Veerapaneni et al., JCP 230 (2011) 5610).  In that frame the integrand is
``S(x0 - y) . f(y) J(y) sin(theta')`` with ``J = dA / dOmega`` the area element
per unit solid angle; ``sin(theta')`` cancels the ``1/r`` singularity, the
product is smooth in ``theta'`` on ``[0, pi]`` and periodic in ``phi'``, so a
Gauss–Legendre rule in ``theta'`` times the trapezoidal rule in ``phi'``
converges spectrally.

Cost: the fields ``X`` (3 coordinates) and ``f J`` (3 components) are needed at
every target's rotated nodes, ``N * M`` points (``N = 2 (p+1)^2``, ``M =
(2p+1)(2p+2)`` by default). Rather than a non-uniform transform per target
(DESIGN §4: 0.2 s at p = 16) we use that the rotated node sets of all targets
on one colatitude ring differ only by a rotation about ``z``: node ``k`` of
target ``(theta_i, phi_j)`` has parametric position ``(theta_ik, phi_ik +
phi_j)``. Thus for each target ring ``i`` and rotated node ``k`` the values for
all ``nphi`` targets of the ring form one *iso-latitude ring* at colatitude
``theta_ik`` with ``nphi`` equispaced pixels starting at ``phi_ik``. All
``(p+1) M`` such rings are synthesised with ducc0's general ring transforms:
``alm2leg`` (Legendre sums per ring) at the unique colatitudes -- rotated nodes
``phi'`` and ``-phi'`` share theirs, which halves that part -- then ``leg2map``
(one short FFT per ring) twice, with ``phi0`` and ``-phi0``, straight into the
destination rings. ``O(p^5)`` work in total, no per-target matrices, ``O(p^4)``
memory for the output only. The kernel is then summed with numpy over the ``N x
M`` pairs.

The rotated rule has ``2p + 1`` Gauss–Legendre nodes in ``theta'`` (not
``p + 1``): the integrand ``S . f J sin(theta')`` is a product of degree-``p``
fields, and a capsule at its resolution limit (a deformed membrane has
coefficients up to degree ``p``) aliases on ``p + 1`` nodes.  On a rough
surface with a random degree-``p`` traction (``tests/test_single_layer.py``)
the error against a converged rule is 1.4e-2 with ``p + 1`` and 1.7e-4 with
``2p + 1`` nodes at p = 10 (9.8e-3 and 2.3e-4 at p = 16); in the device the
spurious volume flux of the single layer of a Ca 0.2 capsule flattened on the
obstacle fell from 5.9 % to 0.7 % of its volume per flow time.  Smooth data
(ellipsoids) are limited by the representation of ``f``, not by the rule.
Cost (1 thread, 6 fields): p = 10: 27 ms with ``p + 1`` nodes, 38 ms with
``2p + 1``; p = 16: 127 and 332 ms per :meth:`SingleLayer.on_surface`
(``leg2map`` ~50 %, ``alm2leg`` ~20 %, the kernel arithmetic ~25 %).
"""

from __future__ import annotations

import ducc0
import numpy as np

from capsort.geometry.surface import SphericalGrid

from .ggem.kernels import oseen_velocity

__all__ = ["SingleLayer"]

_INV_8PI = 1.0 / (8.0 * np.pi)


class SingleLayer:
    """Single-layer operator of degree ``p``: precomputes the rotated quadrature once.

    Parameters
    ----------
    p : int
        Spherical-harmonic degree of the surfaces it will be applied to.
    nthreads : int
        Threads for the ducc0 transforms.
    rot_theta : int, optional
        Gauss–Legendre nodes in the rotated colatitude ``theta'`` (default
        ``2p + 1``: de-aliased for fields resolved up to degree ``p``).
    rot_phi : int, optional
        Trapezoidal nodes in the rotated longitude ``phi'`` (default ``2p + 2``).
    upsample : int, optional
        Degree ``q`` of the upsampled grid used by :meth:`at_points` (default ``2p``).

    Notes
    -----
    The accuracy on the surface is set by the degree-``p`` representation of
    ``f J`` (interpolated to the rotated nodes) and by the rotated rule; the
    default rule resolves products of degree-``p`` fields (module notes), so
    what remains is the representation.
    """

    def __init__(self, p: int, nthreads: int = 1, rot_theta: int | None = None,
                 rot_phi: int | None = None, upsample: int | None = None):
        self.p = int(p)
        self.nthreads = int(nthreads)
        sg = SphericalGrid(self.p)
        self.ntheta, self.nphi = sg.ntheta, sg.nphi
        self.n_rot_theta = int(rot_theta or 2 * self.p + 1)
        self.n_rot_phi = int(rot_phi or 2 * self.p + 2)
        self.upsample_degree = int(upsample or 2 * self.p)
        self.theta = np.asarray(sg.theta)
        self._build_rotated_rule()

    # -- precomputation -------------------------------------------------
    def _build_rotated_rule(self) -> None:
        """Rotated nodes per target ring, laid out as a ducc0 ring geometry."""
        t, w = np.polynomial.legendre.leggauss(self.n_rot_theta)
        tp = 0.5 * np.pi * (t + 1.0)  # theta' in (0, pi): GL in theta', not cos(theta')
        wt = 0.5 * np.pi * w * np.sin(tp)
        pp = 2.0 * np.pi * np.arange(self.n_rot_phi) / self.n_rot_phi
        TP, PP = np.meshgrid(tp, pp, indexing="ij")
        xr = np.sin(TP) * np.cos(PP)
        yr = np.sin(TP) * np.sin(PP)
        zr = np.cos(TP)
        self.rot_weights = np.repeat(wt, self.n_rot_phi) * (2.0 * np.pi / self.n_rot_phi)
        # Rotation R_y(theta0) takes the rotated north pole to (theta0, phi = 0).
        c0, s0 = np.cos(self.theta)[:, None], np.sin(self.theta)[:, None]
        x = c0 * xr.ravel() + s0 * zr.ravel()
        y = np.broadcast_to(yr.ravel(), x.shape)
        z = -s0 * xr.ravel() + c0 * zr.ravel()
        ring_theta = np.arccos(np.clip(z, -1.0, 1.0)).ravel()
        ring_phi0 = np.mod(np.arctan2(y, x), 2.0 * np.pi).ravel()
        # The rotated nodes phi' and -phi' share their colatitude (mirror y -> -y): the
        # Legendre sums are computed once per unique colatitude and synthesised twice,
        # with phi0 and -phi0, straight into the two destination rings (no gather).
        nb = self.n_rot_phi
        ub = np.arange(nb // 2 + 1)
        mirror = (nb - ub) % nb
        th3 = ring_theta.reshape(self.ntheta, self.n_rot_theta, nb)
        ph3 = ring_phi0.reshape(self.ntheta, self.n_rot_theta, nb)
        ring_id = np.arange(th3.size).reshape(th3.shape)
        self._leg_theta = np.ascontiguousarray(th3[:, :, ub].ravel())
        self._passes = []
        for bsel in (ub, mirror):
            self._passes.append((
                np.ascontiguousarray(ph3[:, :, bsel].ravel()),
                (ring_id[:, :, bsel].ravel() * self.nphi).astype(np.uintp),
            ))
        self._ring_nphi = np.full(self._leg_theta.size, self.nphi, dtype=np.uintp)
        self._npix = th3.size * self.nphi
        self.n_rot = self.n_rot_theta * self.n_rot_phi

    def rotated_values(self, alm: np.ndarray) -> np.ndarray:
        """Fields at every target's rotated nodes.

        Parameters
        ----------
        alm : (nfield, nalm) complex array
            Degree-``p`` coefficients of real fields.

        Returns
        -------
        (nfield, ntheta, n_rot, nphi) array
            ``out[c, i, k, j]`` = field ``c`` at rotated node ``k`` of target ``(i, j)``.
        """
        alm = np.ascontiguousarray(alm, dtype=np.complex128)
        nf = alm.shape[0]
        # Legendre sums L_m(theta_k) = sum_l lambda_lm(theta_k) a_lm at unique colatitudes,
        # then one ring synthesis (FFT) per rotated node covering the whole target ring.
        leg = np.empty((nf, self._leg_theta.size, self.p + 1), dtype=np.complex128)
        for c in range(nf):
            ducc0.sht.alm2leg(alm=alm[c:c + 1], lmax=self.p, theta=self._leg_theta, spin=0,
                              nthreads=self.nthreads, leg=leg[c:c + 1])
        out = np.empty((nf, self._npix))
        for phi0, start in self._passes:
            ducc0.sht.leg2map(leg=leg, nphi=self._ring_nphi, phi0=phi0, ringstart=start,
                              nthreads=self.nthreads, map=out)
        return out.reshape(nf, self.ntheta, self.n_rot, self.nphi)

    # -- evaluation -------------------------------------------------------
    def on_grid(self, X: np.ndarray, jac: np.ndarray, traction: np.ndarray,
                X_alm: np.ndarray | None = None) -> np.ndarray:
        """Single layer at the grid nodes from raw grid arrays.

        Parameters
        ----------
        X : (3, ntheta, nphi) array
            Node coordinates (units of ``a``).
        jac : (ntheta, nphi) array
            Area element per unit solid angle, ``|X_theta x X_phi| / sin(theta)``.
        traction : (3, ntheta, nphi) array
            Load on the fluid per unit area.
        X_alm : (3, nalm) complex array, optional
            Coefficients of ``X`` if already known (saves three analyses).

        Returns
        -------
        (3, ntheta, nphi) array
            Velocity at the nodes for viscosity 1.
        """
        X = np.asarray(X, dtype=float)
        sg = SphericalGrid(self.p)
        h = np.asarray(traction, dtype=float) * jac
        if X_alm is None:
            X_alm = sg.analysis(X, self.nthreads)
        # f J is not band-limited; its degree-p projection is what the rotated rule sees.
        alm = np.concatenate([X_alm, sg.analysis(h, self.nthreads)])
        vals = self.rotated_values(alm)
        w = self.rot_weights[None, :, None]
        # r = x0 - y for target (i, j) and its rotated node k: shapes (ntheta, n_rot, nphi)
        rx = X[0][:, None, :] - vals[0]
        ry = X[1][:, None, :] - vals[1]
        rz = X[2][:, None, :] - vals[2]
        hx, hy, hz = vals[3], vals[4], vals[5]
        r2 = rx * rx + ry * ry + rz * rz
        inv = 1.0 / np.sqrt(r2)
        # S.h = h / r + r (r.h) / r^3
        winv = w * inv
        rh = (rx * hx + ry * hy + rz * hz) * winv * inv * inv
        u = np.empty_like(X)
        u[0] = np.einsum("ikj,ikj->ij", hx, winv) + np.einsum("ikj,ikj->ij", rx, rh)
        u[1] = np.einsum("ikj,ikj->ij", hy, winv) + np.einsum("ikj,ikj->ij", ry, rh)
        u[2] = np.einsum("ikj,ikj->ij", hz, winv) + np.einsum("ikj,ikj->ij", rz, rh)
        return u * _INV_8PI

    def on_surface(self, surface, traction: np.ndarray) -> np.ndarray:
        """Single-layer velocity at the surface's grid nodes (singular quadrature).

        Parameters
        ----------
        surface : capsort.geometry.surface.CapsuleSurface
            Degree-``p`` surface (same ``p`` as this operator).
        traction : (3, ntheta, nphi) array
            Load exerted on the fluid, per unit area (e.g. ``Membrane.load``).

        Returns
        -------
        (3, ntheta, nphi) array
            ``(1/8pi) int S . f dA`` at every node, viscosity 1 (divide by Ca or mu).
        """
        _check_degree(surface, self.p)
        return self.on_grid(surface.grid, surface.jacobian, traction, X_alm=surface.coeffs)

    def at_points(self, surface, traction: np.ndarray, points: np.ndarray) -> np.ndarray:
        """Single-layer velocity at arbitrary points off the surface (smooth quadrature).

        Surface and load are interpolated spectrally (as degree-``p`` fields) to
        the canonical grid of degree ``q = upsample`` (default ``2p``), where the
        area element is recomputed exactly, and the Stokeslets are summed with
        that grid's weights.  Near-surface limit: the rule is spectrally
        accurate for targets farther than a few upsampled node spacings
        (``~ 3 pi / q``, i.e. ~0.3 a at p = 16, q = 32) from the surface; its error
        grows as the target approaches and is O(1) on the surface (use
        :meth:`on_surface` there).  The test suite measures this.

        Parameters
        ----------
        surface : CapsuleSurface
        traction : (3, ntheta, nphi) array
        points : (n, 3) array

        Returns
        -------
        (n, 3) array
        """
        _check_degree(surface, self.p)
        q = self.upsample_degree
        fine = surface.upsample(q)
        f_fine = surface.sgrid.upsample(np.asarray(traction, dtype=float), q, self.nthreads)
        src = fine.grid.reshape(3, -1).T
        F = (f_fine * fine.weights()).reshape(3, -1).T
        return oseen_velocity(src, F, np.atleast_2d(points))


def _check_degree(surface, p: int) -> None:
    if surface.p != p:
        raise ValueError(f"surface has degree {surface.p}, operator was built for {p}")
