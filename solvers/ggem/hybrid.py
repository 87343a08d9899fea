"""The hybrid mesh–integral (FE-GGEM) Stokes solver for point forces.

The velocity of point forces ``F_j`` at ``y_j`` in a bounded device (DESIGN.md §5,
Hernández-Ortiz, de Pablo & Graham 2007) is

``u = u_l + u_g``

- ``u_l(x) = Σ_j G_l(x − y_j)·F_j``: free-space local kernel, summed directly over
  the sources within ``cutoff`` of ``x`` (KD-tree);
- ``u_g``: Taylor–Hood FE solution of Stokes with body force ``Σ_j F_j g(x − y_j)``
  and Dirichlet data ``u_g = −u_l`` on every ``wall`` and ``inlet`` velocity DOF,
  zero traction on ``outlet``, periodic where the mesh is.  The direct solver
  reuses its factorisation; MINRES is warm-started from the previous solve.

The total ``u`` vanishes on walls and the inlet (up to the discretisation
error): it is the *disturbance* flow of the forces, to be added to the
undisturbed flow ``u∞``.  The verbs (:meth:`GGEMSolver.wall_data`,
:meth:`~GGEMSolver.body_force`, :meth:`~GGEMSolver.solve`) are public so that
a caller with its own short range (a capsule surface with a singular
quadrature, :class:`capsort.solvers.ggem.surface.SurfaceGGEM`) composes them.

Without a mesh (``op=None``) the solver is the free-space GGEM: ``u_g`` is the
analytic sum ``Σ_j G_g(x − y_j)·F_j``, so ``u`` is the Oseen sum (``O(N M)``).

Self-interaction: a target coinciding with a source gets no local self term
when ``include_self=False`` (``G_l`` is singular there; the caller's singular
quadrature provides it) but always the global one, ``G_g(0)·F = α/(2π^{3/2}μ) F``.

Conventions: lengths in ``a``, forces in ``μUa`` (velocities then in ``U``);
arrays of vectors are ``(n, 3)``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from .kernels import default_cutoff, global_free_velocity, local_velocity
from .smoothed_force import SmoothedForceAssembler
from .walls import (
    Blend,
    ImagePlanes,
    WallImages,
    wall_image_velocity,
)

__all__ = ["GGEMSolver", "GGEMParts", "PointForces"]

#: Wall DOFs between ``near`` and ``LEVEL_BAND × near`` of the fine sources blend the
#: fine and the coarse quadrature (:meth:`GGEMSolver.wall_data`).
LEVEL_BAND = 1.25


@dataclass
class PointForces:
    """A quadrature of a force distribution: point forces and, near walls, their image planes.

    Attributes
    ----------
    points, forces : (n, 3) arrays
        Where the forces act (``a``) and the forces (``μUa``).
    planes : ImagePlanes or None
        Blake image planes of the sources (None: no wall images).
    """

    points: np.ndarray
    forces: np.ndarray
    planes: ImagePlanes | None = None


@dataclass
class GGEMParts:
    """Velocity split returned by :meth:`GGEMSolver.parts`.

    Attributes
    ----------
    local : (m, 3) array
        ``u_l`` at the targets.
    global_ : (m, 3) array
        ``u_g`` at the targets (NaN rows outside the mesh).
    inside : (m,) bool array
        Targets inside the mesh (all True in free space).
    timings : dict
        Wall time (s) of ``local`` (target sum), ``wall_data`` (``u_l`` at the
        Dirichlet DOFs), ``assembly`` (smoothed-force load), ``solve`` (FE) and
        ``evaluate`` (``u_g`` at the targets; in free space the analytic sum).
    """

    local: np.ndarray
    global_: np.ndarray
    inside: np.ndarray
    timings: dict = field(default_factory=dict)

    @property
    def total(self) -> np.ndarray:
        """``u_l + u_g``."""
        return self.local + self.global_


class GGEMSolver:
    """Velocity of point forces by the GGEM split, in a meshed device or free space.

    Parameters
    ----------
    op : capsort.solvers.stokes.StokesOperator or None
        FE Stokes operator of the device; ``None`` for free space (no mesh).
    alpha : float
        Splitting parameter (``1/a``); with a mesh choose it from the local mesh
        size (:func:`capsort.solvers.ggem.parameters.ggem_parameters`).  ``0`` is
        the split's free-space limit: the local kernel is the whole Oseen tensor,
        nothing is smoothed onto the mesh, and the FE carries only the walls'
        reflection of the free-space flow (its Dirichlet data, at every wall DOF;
        not on a periodic mesh, whose lattice sum of Oseen tensors the FE
        would have to carry).
    cutoff : float, optional
        Radius of the local sum and of the force smoothing, default ``4/α``
        (``inf`` at ``α = 0``).
    mu : float
        Viscosity; with a mesh it must equal ``op.viscosity``.
    images : WallImages, optional
        Blake images of the local kernel for sources near the walls
        (:mod:`capsort.solvers.ggem.walls`): the short range then nearly vanishes
        on the walls by itself and the FE sees a wall correction smooth on the
        scale ``1/α``.  None: the plain split.
    """

    def __init__(self, op=None, alpha: float = 1.0, cutoff: float | None = None,
                 mu: float = 1.0, images: WallImages | None = None):
        self.op = op
        self.alpha = float(alpha)
        if self.alpha < 0.0:
            raise ValueError(f"alpha = {alpha} < 0")
        if self.free_space:  # the whole Oseen tensor is local
            self.cutoff = np.inf
        else:
            self.cutoff = default_cutoff(alpha) if cutoff is None else float(cutoff)
        self.mu = float(mu)
        self.images = images
        self._last = None
        if op is None:
            return
        if abs(op.viscosity - self.mu) > 1e-12 * max(1.0, self.mu):
            raise ValueError(f"mu={mu} differs from the operator's viscosity {op.viscosity}")
        if self.free_space and getattr(op, "periodic", False):
            raise ValueError("alpha = 0 (the free-space split) needs a mesh without periodic "
                             "faces: the FE would carry a lattice sum of Oseen tensors")
        if images is not None and getattr(op, "periodic", False):
            # the images' unscreened part (Oseen + Blake, 1/r²) reaches past the period
            # copies of the short range, so the field would not be periodic (6 % rms off
            # translation invariance by a side wall near the seam; README, Known
            # limitations)
            raise ValueError("wall images need a mesh without periodic faces: their "
                             "long-range part is not summed over the period")
        self.assembler = None if self.free_space else SmoothedForceAssembler(
            op.mesh, op.basis_u.element_dofs, op.n_u, self.alpha, self.cutoff)
        # Dirichlet DOFs share points (three components per node): evaluate u_l once
        # per distinct point.
        dd = np.asarray(op.dirichlet_dofs, dtype=np.int64)
        pts = op.dof_points[:, dd].T
        self._bc_dofs = dd
        self._bc_comp = op.dof_component[dd]
        self.wall_points, self._bc_inv = np.unique(pts, axis=0, return_inverse=True)
        self._bc_inv = self._bc_inv.ravel()
        self._periodic = bool(getattr(op, "periodic", False))
        if self._periodic:
            self._period = float(op.domain.period)

    @property
    def free_space(self) -> bool:
        """Whether this is the split's free-space limit, ``α = 0``."""
        return self.alpha == 0.0

    def set_alpha(self, alpha: float, cutoff: float) -> None:
        """Change ``α`` and the cut-off between calls (the split is exact for any ``α``).

        Nothing built once depends on them: the operator, the wall points and
        the element trees stay (:class:`capsort.solvers.ggem.parameters.LocalAlpha`).
        """
        if self.free_space or alpha <= 0.0:
            raise ValueError("set_alpha: a positive α, on a solver built with one")
        self.alpha, self.cutoff = float(alpha), float(cutoff)
        if self.op is not None:
            self.assembler.alpha, self.assembler.cutoff = self.alpha, self.cutoff

    # ------------------------------------------------------------- helpers
    def _wrap(self, x: np.ndarray) -> np.ndarray:
        """Map z into the period of a periodic mesh (others unchanged)."""
        return self.op.domain.wrap_periodic(x) if self._periodic else x

    def point_forces(self, sources, forces, planes=None) -> PointForces:
        """:class:`PointForces` with their image planes (when the solver has images)."""
        sources, forces = _as_forces(sources, forces)
        if planes is None and self.images is not None:
            planes = self.images.planes(sources)
        return PointForces(sources, forces, planes)

    def _with_images(self, pf: PointForces) -> PointForces:
        """Append the period copies of sources within reach of the periodic faces.

        Both the local sum and the smoothed force need them: a source near the top
        face acts on targets (and elements) near the bottom one.  A cut-off (plus
        the smoothed force's reach) longer than the period needs copies several
        periods away: ``α`` following the mesh falls to ~0.4 in the device's
        diffuser, where the cut-off is ~7 against a period of 4 (with one copy
        each way the short range there missed the pairs 4–7 apart).  A periodic
        solver has no wall images, so the copies carry no planes.  Identity on
        meshes that are not periodic.
        """
        if not (self.op is not None and self._periodic):
            return pf
        s = self._wrap(pf.points)
        z0 = float(self.op.mesh.p[2].min())
        reach = self.cutoff + self.assembler.reach
        period = self._period
        points, forces = [s], [pf.forces]
        # the copy k periods up is within reach of the period's top face when its
        # source is within reach − (k − 1) P of the bottom one (and down alike)
        for k in range(1, int(np.ceil(reach / period)) + 1):
            for sign, gap in ((1.0, s[:, 2] - z0), (-1.0, z0 + period - s[:, 2])):
                near = gap + (k - 1) * period < reach
                points.append(s[near] + [0.0, 0.0, sign * k * period])
                forces.append(pf.forces[near])
        return PointForces(np.vstack(points), np.vstack(forces), None)

    # ------------------------------------------------------------- the verbs
    def split_forces(self, pf: PointForces) -> tuple[np.ndarray, np.ndarray]:
        """``((1 − c) F, c F)``: the split part and the imaged part of each point force.

        ``c`` is the source's imaged fraction (:meth:`ImagePlanes.fraction`); 0
        without images.
        """
        if pf.planes is None:
            return pf.forces, None
        c = pf.planes.fraction(len(pf.points))[:, None]
        return (1.0 - c) * pf.forces, c * pf.forces

    def short_range(self, pf: PointForces, points, include_self: bool = False,
                    cutoff: float | None = None, pair_weight=None,
                    image_pair_weight=None) -> np.ndarray:
        """The short range of point forces at ``points``.

        Without images: ``Σ_j G_l(x − y_j)·F_j``.  With them, a source with imaged
        fraction ``c_j`` contributes ``(1 − c_j) G_l·F_j`` plus ``c_j`` times its
        whole half-space (Blake) velocity, ``c_j S·F_j + Σ_k χ_k B_img,k·F_j`` (the
        Oseen tensor and Blake's image about each wall patch it is near): near a
        wall the short range is then the exact near-wall flow, vanishing on the
        wall's tangent plane, and what the FE carries there is small and smooth.
        ``pair_weight`` / ``image_pair_weight`` (functions of the pair distance to
        ``y_j`` / to its mirror point) weight the pairs of a blended quadrature;
        ``cutoff`` limits every sum (a blended fine level).
        """
        pf = self._with_images(pf)
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        pts = self._wrap(pts) if self.op is not None else pts
        rc = self.cutoff if cutoff is None else cutoff
        split, imaged = self.split_forces(pf)
        u = np.zeros((len(pts), 3))
        # each sum over the sources it has (fully imaged sources have no split part,
        # and most have no imaged part): the pairs tested fall by the missing share
        some = slice(None) if imaged is None else self._nonzero(split)
        u += local_velocity(pf.points[some], split[some], pts, self.alpha, rc, self.mu,
                            include_self, pair_weight=pair_weight)
        if imaged is not None:
            far = np.inf if cutoff is None else cutoff
            some = self._nonzero(imaged)
            u += local_velocity(pf.points[some], imaged[some], pts, 0.0, far, self.mu,
                                include_self, pair_weight=pair_weight)  # α = 0: Oseen
            u += wall_image_velocity(pf.points, pf.forces, pf.planes, pts, far, self.mu,
                                     pair_weight=image_pair_weight)
        return u

    @staticmethod
    def _nonzero(forces: np.ndarray) -> np.ndarray:
        """Indices of the forces that are not exactly zero."""
        return np.flatnonzero(np.any(forces != 0.0, axis=1))

    def local(self, sources, forces, points, include_self: bool = False) -> np.ndarray:
        """The short range of point forces at ``points`` (images included when enabled)."""
        return self.short_range(self.point_forces(sources, forces), points, include_self)

    def wall_data(self, pf, forces=None, coarse=None, near: float | None = None,
                  fine=None, blend: float | None = None, boundary_velocity=None) -> np.ndarray:
        """Dirichlet vector of the global problem: ``u_g = b − u_short`` on wall and inlet DOFs.

        Parameters
        ----------
        pf : PointForces, or (n, 3) sources with ``forces``
            The quadrature used near the membrane.
        coarse : PointForces or (sources, forces), optional
            A coarser quadrature of the same force distribution, used for the
            DOFs farther than ``near`` from every source of ``pf`` (there the
            local kernel is smooth on the coarse spacing), alone beyond
            ``LEVEL_BAND × near`` and blended smoothly with ``pf`` between.
        near : float, optional
            See ``coarse`` (required with it).
        fine : PointForces, optional
            A finer quadrature for DOFs closer than ``blend`` to it (a membrane
            close to a wall): pairs closer than ``blend`` are blended smoothly
            from ``pf`` to ``fine`` (:func:`capsort.solvers.ggem.walls.blend_weight`).
        boundary_velocity : callable, optional
            ``b(x)`` for ``x (k, 3)`` returning ``(k, 3)``: the total disturbance
            velocity wanted on the Dirichlet DOFs (default zero: no-slip).  Tests
            use it to put an exact solution on a truncated domain's far walls.

        Returns
        -------
        (n_u,) array
        """
        if not isinstance(pf, PointForces):
            pf = self.point_forces(pf, forces)
        if coarse is not None and not isinstance(coarse, PointForces):
            coarse = self.point_forces(*coarse)
        if fine is not None and not isinstance(fine, PointForces):
            fine = self.point_forces(*fine)
        bc = self.wall_points
        # of the quadrature pf at each DOF (the rest: coarse)
        weight = np.ones(len(bc)) if coarse is None else self._level_weight(pf, bc, near)
        close, outside = weight > 0.0, weight < 1.0
        ub = np.zeros((len(bc), 3))
        if coarse is not None and np.any(outside):
            ub[outside] = (1.0 - weight[outside, None]) * self.short_range(coarse, bc[outside])
        if fine is None:
            ub[close] += weight[close, None] * self.short_range(pf, bc[close])
        else:
            # the blend touches only the DOFs within ``blend`` of a source or mirror
            # point (its pair weights are 1 on pf and 0 on fine beyond): the rest
            # take pf alone, by the cheaper unweighted sums
            idx = np.flatnonzero(close)
            paired = self._within(bc[idx], blend, pf, fine)
            inner, outer = Blend(blend, 1), Blend(blend, 2)
            b, p = idx[paired], idx[~paired]
            ub[b] += weight[b, None] * (
                self.short_range(pf, bc[b], pair_weight=outer, image_pair_weight=outer)
                + self.short_range(fine, bc[b], cutoff=blend, pair_weight=inner,
                                   image_pair_weight=inner))
            ub[p] += weight[p, None] * self.short_range(pf, bc[p])
        if boundary_velocity is not None:
            ub = ub - np.asarray(boundary_velocity(bc), dtype=float)
        dirichlet = np.zeros(self.op.n_u)
        dirichlet[self._bc_dofs] = -ub[self._bc_inv, self._bc_comp]
        return dirichlet

    def _within(self, points: np.ndarray, radius: float, *sets: PointForces) -> np.ndarray:
        """Which ``points`` lie within ``radius`` of a source or mirror point of ``sets``."""
        reach = []
        for pf in sets:
            pf = self._with_images(pf)
            reach.append(pf.points)
            if pf.planes is not None and len(pf.planes):
                reach.append(pf.planes.mirrors(pf.points))
        d, _ = cKDTree(np.vstack(reach)).query(points, distance_upper_bound=radius)
        return np.isfinite(d)

    def _level_weight(self, pf: PointForces, points: np.ndarray, near: float) -> np.ndarray:
        """1 within ``near`` of ``pf``'s sources, 0 beyond ``LEVEL_BAND × near``, a cosine
        ramp between: a DOF that changed quadrature abruptly as the capsule moved
        would make the velocity jump by the quadratures' difference and cut the
        time step.  ``near = inf``: every DOF (the coarse quadrature unused)."""
        if not np.isfinite(near):  # (d − near) / near would be NaN and drop every DOF
            return np.ones(len(points))
        d, _ = cKDTree(self._with_images(pf).points).query(
            points, distance_upper_bound=LEVEL_BAND * near)
        t = np.clip((d - near) / ((LEVEL_BAND - 1.0) * near), 0.0, 1.0)  # inf -> 1
        return 0.5 * (1.0 + np.cos(np.pi * t))

    def body_force(self, pf, forces=None) -> np.ndarray:
        """Load vector of the smoothed forces ``Σ_j (1 − c_j) F_j g(x − y_j)`` (``(n_u,)``).

        The imaged fraction ``c_j`` needs none: its whole half-space field is in
        the short range (:meth:`short_range`).
        """
        if self.free_space:  # α = 0: nothing is smoothed onto the mesh
            return np.zeros(self.op.n_u)
        if not isinstance(pf, PointForces):
            pf = self.point_forces(pf, forces)
        pf = self._with_images(pf)
        return self.assembler.assemble(pf.points, self.split_forces(pf)[0])

    def solve(self, load, dirichlet):
        """FE solution of the global problem (:class:`capsort.solvers.stokes.StokesSolution`).

        Warm-started from the previous call (MINRES); the direct solver reuses
        its factorisation.
        """
        sol = self.op.solve(load=load, dirichlet=dirichlet, x0=self._last)
        self._last = sol
        return sol

    # ------------------------------------------------------------- composites
    def parts(self, sources, forces, points, include_self: bool = False,
              boundary_velocity=None) -> GGEMParts:
        """Short-range and global velocities of point forces at ``points``, separately.

        Parameters
        ----------
        sources, forces : (n, 3) arrays
            Force positions (``a``) and point forces (``μUa``).
        points : (m, 3) array
            Targets (``a``).
        include_self : bool
            See :func:`capsort.solvers.ggem.kernels.local_velocity`; the global
            self term is always included.
        boundary_velocity : callable, optional
            See :meth:`wall_data`.
        """
        pf = self.point_forces(sources, forces)
        points = np.atleast_2d(np.asarray(points, dtype=float))
        t = {}
        t0 = time.perf_counter()
        ul = self.short_range(pf, points, include_self)
        t["local"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        if self.op is None:
            ug = global_free_velocity(pf.points, self.split_forces(pf)[0], points, self.alpha,
                                      self.mu)
            t["evaluate"] = time.perf_counter() - t0
            return GGEMParts(ul, ug, np.ones(len(points), dtype=bool), t)
        dirichlet = self.wall_data(pf, boundary_velocity=boundary_velocity)
        t["wall_data"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        load = self.body_force(pf)
        t["assembly"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        sol = self.solve(load, dirichlet)
        t["solve"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        ug, inside = self.op.evaluate(sol.u, points)
        t["evaluate"] = time.perf_counter() - t0
        return GGEMParts(ul, ug, inside, t)

    def velocity(self, sources, forces, points, include_self: bool = False,
                 boundary_velocity=None) -> np.ndarray:
        """Disturbance velocity ``u_short + u_g`` at ``points``, ``(m, 3)``.

        Same parameters as :meth:`parts`.  Rows of targets outside the mesh are NaN.
        """
        return self.parts(sources, forces, points, include_self, boundary_velocity).total


def _as_forces(sources, forces):
    sources = np.atleast_2d(np.asarray(sources, dtype=float))
    forces = np.atleast_2d(np.asarray(forces, dtype=float))
    if sources.shape != forces.shape or sources.shape[1:] != (3,):
        raise ValueError("sources and forces must both be (n, 3)")
    return sources, forces
