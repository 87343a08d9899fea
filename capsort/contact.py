"""Contact safeguards at the walls: a short-range repulsion and a kinematic limiter.

Both are stand-ins for unresolved lubrication films (``numerics.wall_repulsion``
> 0 switches them on, ``numerics.contact_limiter`` the second):
:class:`WallRepulsion` adds a repulsive traction to the membrane load (a
force, so its flow is a Stokes flow); :class:`ContactLimiter` bounds the
wall-ward speed of the *projected* node velocity in coefficient space (a
clamp of the nodal velocity would be undone by the projection on degree
``p``), solving a small complementarity problem (:func:`solve_lcp`), and
returns the flux of its pushes elsewhere on the membrane so that it keeps
the volume.  Both vanish identically when no node is within
``numerics.wall_repulsion_range`` of a wall.  Lengths in ``a``, tractions in
``Gs/a``.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

__all__ = ["WallRepulsion", "ContactLimiter", "solve_lcp", "BARRIER_RANGE", "barrier_range"]

#: The barrier's range by the membrane's degree (``numerics.wall_repulsion_range:
#: auto``): ``(lowest degree, range in a)``, the last match.  Below degree 16 the
#: membrane's nodes cannot form the lubrication film at the obstacle's sharp rear
#: edge and the barrier sets the gap there (closest approach 0.55 × the range at
#: degree 10, the stiff capsule's outlet_dy −2.5 % per halving); from degree 16 the
#: flow holds the stiff capsule 0.028 off the edge by itself (the same outlet_dy to
#: 0.005 % with the barrier at 0.015 and off) and a range of 0.06 lifted it to 0.039
#: and its outlet_dy by +0.57 %, while a Ca 0.2 capsule, which without any barrier
#: put a node through the wall, moved by −0.10 % from 0.03 to 0.015
#: (docs/reproduction.md, "The barrier").
BARRIER_RANGE = ((0, 0.06), (16, 0.03))


def barrier_range(degree: int, value="auto") -> float:
    """The barrier's range ``d0`` (units ``a``) for a membrane of ``degree``.

    ``value`` is ``numerics.wall_repulsion_range``: a number is returned as
    given, ``"auto"`` picks from :data:`BARRIER_RANGE`.
    """
    if value != "auto":
        return float(value)
    return next(r for p, r in reversed(BARRIER_RANGE) if degree >= p)


class WallRepulsion:
    """Short-range wall repulsion and contact limiter: a stand-in for unresolved lubrication.

    Traction on the fluid at a membrane node a distance ``d < d0`` from a wall::

        f = Ca * strength * (1 - d/d0)**2 * n_wall      (units Gs/a)

    with ``n_wall`` the unit vector from the closest wall point to the node.
    Scaled by ``Ca`` so that the velocity it induces, ``~ f l / (4π Ca)`` over a
    patch of size ``l``, does not depend on the capsule's stiffness.  The GGEM
    wall correction treats the membrane as point forces, which cannot resolve
    the lubrication film once the gap falls below the node spacing; without
    this term nodes then cross the wall and the run stops.  It is zero for
    every node farther than ``d0`` from the walls (the summary reports the
    smallest gap, so a run where it acted is visible).

    Parameters
    ----------
    walls : capsort.geometry.distance.BoundaryDistance
    Ca : float
    strength : float
        Dimensionless amplitude (default 100: stops an approach at speed ~U).
    range_ : float
        ``d0`` in units of ``a``.
    """

    def __init__(self, walls, Ca: float, strength: float = 100.0, range_: float = 0.15):
        self.walls = walls
        self.amplitude = float(Ca) * float(strength)
        self.d0 = float(range_)

    def traction(self, points: np.ndarray) -> np.ndarray:
        """Traction ``(n, 3)`` at the nodes ``points (n, 3)``."""
        d, n = self.walls.query(points)
        s = np.clip(1.0 - d / self.d0, 0.0, None)
        return (self.amplitude * s * s)[:, None] * n


class ContactLimiter:
    """Non-penetration of the walls, enforced on the velocity the nodes actually get.

    The state is the degree-``p`` coefficient set, so node ``i`` moves with the
    *projected* velocity ``v = P u`` (``P`` = synthesis ∘ analysis on the grid,
    a smoothing projection, not the identity), not with the nodal velocity ``u``
    the flow solver returns.  A clamp on ``u`` at single nodes is spread by
    ``P`` over the whole surface and largely undone at the node itself: in the
    device at Ca = 0.3 a node clamped to zero wall-ward speed still approached
    the obstacle's back face at 0.6–1.6 U after projection, reached it, and the
    run stopped (a node within round-off of a wall has an ill-defined wall
    normal; the unsigned distance flips it and the repulsion then pushes the
    node through).

    Rule (the lubrication film can thin but never close): with ``d_i`` the wall
    distance of node ``i``, ``n_i`` the unit vector from the closest wall point,
    ``v_n = v_i·n_i`` and the ramp ``w_i = clip((d0 − d_i)/(d0/2), 0, 1)``
    (0 beyond ``d0``, 1 inside ``d0/2``), the projected velocity must satisfy
    ``v_n ≥ (1 − w_i) min(v0_n, 0)`` at every node, ``v0`` the unlimited projected
    velocity: the wall-ward speed fades
    linearly to zero between ``d0`` and ``d0/2``, so a node that comes in at
    speed ``V`` approaches ``d0/2`` exponentially (rate ``2V/d0``) and cannot
    reach the wall in the time-continuous dynamics.  Tangential motion is
    untouched.  The correction is the nodal velocity ``δu = Σ_j λ_j n_j e_j``
    along the wall normals of the band nodes (within ``d0``), with pushes only
    (``λ ≥ 0``) and only where the bound would be violated: a linear
    complementarity problem, symmetric positive semi-definite after scaling by
    the quadrature weights, solved as a bound-constrained QP (:func:`solve_lcp`),
    which stays bounded when many close nodes make it near-singular (a capsule
    draped over the obstacle's tip; the unconstrained least-squares solve used
    before returned huge pushes and pulls there, and the step size collapsed).  If
    no node is
    within ``d0`` of a wall the velocity is returned unchanged (bit for bit);
    when one is, the correction is a smooth degree-``p`` field and so slightly
    changes the velocity of the whole capsule — the unavoidable price of a
    global (spectral) representation, and the same as a repulsive force would.

    Volume: a kinematic constraint is not a Stokes flow.  The pushes alone
    remove inflow at the contact without the flow that the lubrication
    pressure drives elsewhere, and so shrink the capsule: a stiff capsule
    passing the obstacle's rear corner lost 0.65 % of its volume in 0.4 flow
    times there, with the flow's own flux averaging zero (probe of
    2026-12-23; before ``numerics.volume_correction`` topped it up).  The
    correction is therefore made flux-free (``conserve_volume``): a uniform
    normal velocity ``c N`` on the nodes outside the band (weight ``1 − w``;
    ``N`` the capsule's outward normal) returns the pushes' flux, ``c`` fixed
    so that the *projected* correction has zero flux ``∮ δv·N dA``.  Its
    small effect on the band nodes enters the complementarity problem, which
    is re-solved with it (a fixed point, converged in 2–3 passes because the
    band is a few nodes).

    Parameters
    ----------
    walls : capsort.geometry.distance.BoundaryDistance
    range_ : float
        ``d0`` (units ``a``), the repulsion range.
    grid : capsort.geometry.surface.SphericalGrid
    nthreads : int
    conserve_volume : bool
        Make the correction flux-free (above); ``False`` gives the bare pushes.
    """

    PASSES = 5  # fixed-point passes of the compensation (2-3 suffice; see above)

    def __init__(self, walls, range_: float, grid, nthreads: int = 1,
                 conserve_volume: bool = True):
        self.walls = walls
        self.d0 = float(range_)
        self.grid = grid
        self.nthreads = nthreads
        self.conserve_volume = bool(conserve_volume)
        self._P = None
        self.active = 0  # nodes corrected at the last call (diagnostics)

    @property
    def P(self) -> np.ndarray:
        """Scalar projection matrix, ``(P f)_i = Σ_j P[i, j] f_j`` (built once)."""
        if self._P is None:
            n = self.grid.npoints
            eye = np.eye(n).reshape((n,) + self.grid.shape)
            R = self.grid.synthesis(self.grid.analysis(eye, self.nthreads), self.nthreads)
            self._P = R.reshape(n, n).T.copy()
        return self._P

    def coefficients(self, surf, u: np.ndarray) -> np.ndarray:
        """Coefficients of the limited velocity of the capsule ``surf``; ``u (3, ntheta, nphi)``."""
        alm = self.grid.analysis(u, self.nthreads)
        self.active = 0
        d, n = self.walls.query(surf.points())
        w = np.clip((self.d0 - d) / (0.5 * self.d0), 0.0, 1.0)
        band = np.flatnonzero(w > 0)
        if band.size == 0:
            return alm
        U = np.asarray(u, dtype=float).reshape(3, -1).T.copy()  # (N, 3)
        P, nb = self.P, n[band]
        # Allowed wall-ward speed, from the unlimited projected velocity v0.
        vn0 = np.einsum("ij,ij->i", P[band] @ U, nb)
        target = (1.0 - w[band]) * np.minimum(vn0, 0.0)
        # Pushes λ_j ≥ 0 along n_j at the band nodes.  With P = Q W (Q symmetric,
        # W the quadrature weights) and μ = W λ, the conditions
        #   v_n = vn0 + M' μ ≥ target,  μ ≥ 0,  μ · (v_n − target) = 0
        # are a linear complementarity problem with M' = (n_i·n_j) Q_ij symmetric
        # positive semi-definite (Schur product of two PSD matrices): a push only
        # where the bound would be violated, none that pulls.
        wq = self.grid.w.ravel()[band]
        Mq = (nb @ nb.T) * P[np.ix_(band, band)] / wq[None, :]
        mu = solve_lcp(Mq, target - vn0)
        self.active = int(np.count_nonzero(mu))
        if self.active == 0:
            return alm
        lam = mu / wq  # push speeds along n_j
        if self.conserve_volume:
            lam, comp = self._flux_free(surf, band, w, nb, wq, Mq, target - vn0, lam)
            self.active = int(np.count_nonzero(lam))  # the pushes finally taken
            U += comp
        U[band] += lam[:, None] * nb
        return self.grid.analysis(U.T.reshape(u.shape), self.nthreads)

    def _flux_free(self, surf, band, w, nb, wq, Mq, r, lam):
        """Push speeds ``lam`` and the compensation ``c (1 − w) N`` of zero projected flux.

        The flux of the projected nodal field ``δU`` is ``Σ_j g_j·δU_j`` with
        ``g = Pᵀ (N dA)``.  ``c`` follows from the pushes; the pushes are then
        re-solved with the compensation's wall-normal speed at the band nodes
        added to the free velocity (``r`` is the LCP's right-hand side without
        it), and so on.
        """
        P = self.P
        N = surf.normal.reshape(3, -1).T
        g = P.T @ (N * surf.weights().reshape(-1, 1))
        m = (1.0 - w)[:, None] * N
        flux_m = float(np.sum(g * m))
        gn = np.einsum("ij,ij->i", g[band], nb)  # flux per unit push speed along n_j
        pm_n = np.einsum("ij,ij->i", P[band] @ m, nb)  # speed along n_j per unit c
        c = -float(gn @ lam) / flux_m
        for _ in range(self.PASSES):
            lam = solve_lcp(Mq, r - c * pm_n) / wq
            c_new = -float(gn @ lam) / flux_m  # zero flux for the pushes now taken
            converged = abs(c_new - c) <= 1e-3 * abs(c_new)
            c = c_new
            if converged:
                break
        return lam, c * m


def solve_lcp(M: np.ndarray, r: np.ndarray, tol: float = 1e-10) -> np.ndarray:
    """``μ ≥ 0`` with ``M μ − r ≥ 0`` and ``μ·(M μ − r) = 0``, ``M`` symmetric PSD.

    Solved as the bound-constrained quadratic program ``min ½ μᵀMμ − rᵀμ`` over
    ``μ ≥ 0`` (its optimality conditions are the complementarity conditions) by
    L-BFGS-B, with ``M`` shifted by ``1e-10 tr(M)/n`` so that the minimum exists
    even when ``M`` is singular (many close nodes of a draped capsule).  A
    projected Gauss–Seidel solver was tried first: it stalls on such matrices
    (thousands of sweeps, violations of order ``|r|``), L-BFGS-B converges in
    ~100 iterations (20–50 ms for 150 unknowns).  ``tol``: projected-gradient
    tolerance relative to ``max |r|``.
    """
    r = np.asarray(r, dtype=float)
    n = len(r)
    if n == 0 or np.all(r <= 0):
        return np.zeros(n)
    Ms = M + (1e-10 * np.trace(M) / n) * np.eye(n)
    scale = float(np.max(np.abs(r)))

    def objective(mu):
        g = Ms @ mu - r
        return 0.5 * mu @ (g - r), g

    res = minimize(objective, np.zeros(n), jac=True, method="L-BFGS-B",
                   bounds=[(0.0, None)] * n,
                   options=dict(maxiter=20 * n + 100, ftol=1e-16, gtol=tol * scale))
    return np.maximum(res.x, 0.0)
