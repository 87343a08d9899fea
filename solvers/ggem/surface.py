"""The velocity of a load on a capsule surface in a meshed domain: the GGEM composition.

For a traction ``f`` on the capsule (``μU/a``; quadrature nodes ``y_j`` with
point forces ``F_j = f_j w_j``) the disturbance velocity at the membrane
nodes ``x_i`` is (DESIGN §5)::

    u_d(x_i) = SL[f](x_i) − Σ_j G_g(x_i − y_j)·F_j + u_g(x_i)

- ``SL[f]`` is the free-space single layer with the singular (rotated-pole)
  quadrature: the Oseen part of the capsule's own flow;
- ``Σ_j G_g·F_j`` is the smooth free-space global part, so that the first two
  terms are the *local* velocity ``u_l`` at the nodes (never summed directly);
- ``u_g`` is the FE solution with body force ``Σ_j F_j g(x − y_j)`` and
  ``u_g = −u_l`` on the walls and the inlet
  (:class:`capsort.solvers.ggem.hybrid.GGEMSolver`).

In free space ``u_g`` equals the subtracted sum up to the FE error, so the
total tends to the exact single layer whatever the quadrature: the split only
adds the (smooth) wall correction.  Two quadratures of the same traction
serve: the grid of degree ``source_degree`` (default ``2p``) for ``u_l`` at the
wall DOFs within ``near_wall_spacings`` coarse node spacings of the membrane,
where the kernel is nearly singular on that spacing; the capsule's own
degree-``p`` grid for the farther wall DOFs, the smoothed body force and its
free-space twin ``Σ G_g·F`` (a density smooth on the scale ``1/α``; measured:
2.7× cheaper per call for a +0.155 % change of a device outlet_dy,
``benchmarks/bench_smoothed_sources.py``).

A *background* flow on the same mesh (the undisturbed ``u∞``, a P2 DOF
vector) is added to ``u_g`` before the one evaluation at the nodes, so the
nodes are located in the mesh once per call.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.spatial import cKDTree

from capsort.geometry.surface import SphericalGrid

from ..surface_flow import SurfaceVelocity
from .hybrid import PointForces
from .kernels import global_free_velocity
from .walls import Blend, wall_image_velocity

__all__ = ["SurfaceGGEM", "NEAR_WALL_SPACINGS"]

#: Wall DOFs within this many coarse node spacings (π/p) of the membrane take
#: ``u_l`` from the fine (2p) quadrature (``benchmarks/bench_smoothed_sources.py``).
NEAR_WALL_SPACINGS = 4.0


class SurfaceGGEM:
    """Node velocities of a capsule surface load in a meshed domain (see the module docstring).

    Parameters
    ----------
    solver : GGEMSolver
        Hybrid solver on the domain's mesh (its operator is reused for every call);
        with ``solver.images`` the near-wall treatment below is on.
    single_layer : capsort.solvers.single_layer.SingleLayer
        Singular quadrature of the capsule's degree ``p``.
    background : (n_u,) array, optional
        P2 velocity DOFs of an undisturbed flow on the same mesh, added at the nodes.
    source_degree : int, optional
        Grid of the near-wall sources (default ``2p``).
    smooth_degree : int, optional
        Grid of the smoothed force, its free-space twin and the far wall data
        (default ``p``).
    near_wall_spacings : float
        See :data:`NEAR_WALL_SPACINGS` (``inf``: all wall data from the fine grid).
    contact_spacing : float
        Near-wall quadrature: when a membrane node comes closer to a wall than
        the blending radius ``ρ = 3 π/(2p)`` (three spacings of the 2p grid,
        where that grid's quadrature of a kernel singular at distance ``d``
        stops being accurate), the short range of the pairs closer than ``ρ``
        (wall data: source to wall DOF; images: membrane node to mirror point)
        is taken from a finer grid of spacing ``contact_spacing × d_min``,
        blended smoothly with the 2p grid (a partition of unity in the pair
        distance).  The finer grid's degree is capped at ``max_degree``.

    Attributes
    ----------
    timings : dict
        Seconds spent per part, summed over calls: ``single_layer``,
        ``global_free``, ``near_wall`` (planes, fine grid, images at the nodes),
        ``wall_data``, ``assembly``, ``solve``, ``evaluate``.
    calls : int
    fine_degrees : list of int
        The fine grid's degree at each call that used one.
    """

    def __init__(self, solver, single_layer, background=None, source_degree: int | None = None,
                 smooth_degree: int | None = None,
                 near_wall_spacings: float = NEAR_WALL_SPACINGS, contact_spacing: float = 1.0,
                 max_degree: int = 192):
        self.solver = solver
        self.sl = single_layer
        self.background = None if background is None else np.asarray(background, dtype=float)
        self.source_degree = int(source_degree or 2 * single_layer.p)
        self.smooth_degree = int(smooth_degree or single_layer.p)
        self.near_wall_spacings = float(near_wall_spacings)
        self.contact_spacing = float(contact_spacing)
        self.max_degree = int(max_degree)
        self.blend = 3.0 * np.pi / self.source_degree
        self.timings = {k: 0.0 for k in ("single_layer", "global_free", "near_wall",
                                         "wall_data", "assembly", "solve", "evaluate")}
        self.calls = 0
        self.fine_degrees: list[int] = []
        self._q_fine: int | None = None

    @property
    def alpha(self) -> float:
        return self.solver.alpha

    def sources(self, surf, traction: np.ndarray, degree: int) -> PointForces:
        """Point forces ``F_j = f_j w_j`` at the grid nodes ``y_j`` of ``degree`` (with planes)."""
        if degree == surf.p:
            Y, F = surf.points(), (traction * surf.weights()).reshape(3, -1).T
        else:
            fine = surf.upsample(degree)
            f_fine = surf.sgrid.upsample(np.asarray(traction, dtype=float), degree)
            Y, F = fine.points(), (f_fine * fine.weights()).reshape(3, -1).T
        return self.solver.point_forces(Y, F)

    def contact_sources(self, surf, traction: np.ndarray, near: PointForces) -> PointForces | None:
        """The fine near-wall quadrature (sources within ``ρ`` of a wall), or None if not needed.

        Only the part of the fine grid near the walls is kept: a fine node is a
        candidate when the 2p node closest to it in parameter space is within
        ``ρ`` plus two 2p spacings of a wall, and is kept when its own distance
        is below ``ρ``.
        """
        images = self.solver.images
        node_height = near.planes.min_height(len(near.points))
        d_min = float(np.min(node_height))
        if images is None or d_min >= self.blend:
            return None
        q = self._fine_degree(np.pi / (self.contact_spacing * max(d_min, 1e-3)))
        Y, w, f = surf.quadrature(q, traction)
        parent = _parametric_parent(self.source_degree, q)
        margin = 2.0 * np.pi / self.source_degree * 1.5
        cand = np.flatnonzero(node_height[parent] < self.blend + margin)
        d, _ = images.walls.query(Y[cand])
        keep = cand[d < self.blend]
        return self.solver.point_forces(Y[keep], f.T[keep] * w[keep, None])

    def _fine_degree(self, wanted: float) -> int:
        """The fine grid's degree for a wanted one: steps of 25 %, kept while it suffices.

        Each change of the degree changes the velocity by the difference of two
        quadratures; a degree that followed the gap in steps of 4 did so several
        times within one time step as a capsule closed on a wall, and the error
        estimate cut the step.  So the degree moves on a ladder ``2p · 1.25^k``
        (multiples of 4), up as soon as the wanted degree exceeds it and down
        only once it falls below ``1/1.5`` of it.
        """
        q = self._q_fine
        if q is None or wanted > q or wanted < q / 1.5:
            q = self.source_degree
            while q < wanted and q < self.max_degree:
                q = int(np.ceil(q * 1.25 / 4.0)) * 4
            q = self._q_fine = min(q, self.max_degree)
        self.fine_degrees.append(q)
        return q

    def velocity(self, surf, traction: np.ndarray) -> SurfaceVelocity:
        """``background + u_d`` at the nodes of ``surf`` for the traction ``f`` (``μU/a``)."""
        self.calls += 1
        t = self.timings
        solver = self.solver
        X = surf.points()
        t0 = time.perf_counter()
        u_sl = self.sl.on_surface(surf, traction).reshape(3, -1).T
        t1 = time.perf_counter()
        near = self.sources(surf, traction, self.source_degree)
        smooth = (near if self.smooth_degree == self.source_degree
                  else self.sources(surf, traction, self.smooth_degree))
        # the free-space global part of what the FE carries (the split fraction)
        u_gf = global_free_velocity(smooth.points, solver.split_forces(smooth)[0], X,
                                    solver.alpha)
        t2 = time.perf_counter()
        fine, u_img = None, 0.0
        if near.planes is not None:
            fine = self.contact_sources(surf, traction, near)
            u_img = self._images_at_nodes(near, fine, X)
        t3 = time.perf_counter()
        dirichlet = solver.wall_data(near, coarse=smooth,
                                     near=self.near_wall_spacings * np.pi / self.smooth_degree,
                                     fine=fine, blend=self.blend)
        t4 = time.perf_counter()
        load = solver.body_force(smooth)
        t5 = time.perf_counter()
        sol = solver.solve(load, dirichlet)
        t6 = time.perf_counter()
        dofs = sol.u if self.background is None else sol.u + self.background
        u_g, inside = solver.op.evaluate(dofs, X)
        t7 = time.perf_counter()
        for name, dt in zip(("single_layer", "global_free", "near_wall", "wall_data", "assembly",
                             "solve", "evaluate"),
                            (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, t6 - t5, t7 - t6),
                            strict=True):
            t[name] += dt
        u = u_g + (u_sl - u_gf) + u_img
        return SurfaceVelocity(u.T.reshape(surf.grid.shape), inside)

    def _images_at_nodes(self, near: PointForces, fine: PointForces | None, X) -> np.ndarray:
        """The images at the membrane nodes, blended to the fine grid near the walls."""
        solver = self.solver
        if fine is None:
            return _image_only(solver, near, X)
        rho = self.blend
        return (_image_only(solver, near, X, pair_weight=Blend(rho, 2))
                + _image_only(solver, fine, X, cutoff=rho, pair_weight=Blend(rho, 1)))

    def inside(self, points: np.ndarray) -> np.ndarray:
        """Which points lie inside the fluid domain (the mesh)."""
        _, inside = self.solver.op.evaluate(np.zeros(self.solver.op.n_u), points)
        return inside


def _image_only(solver, pf: PointForces, points, cutoff=None, pair_weight=None):
    """``Σ_j χ_j B_img(x; y_j)·F_j``: Blake's exact images only (no ``G_l``)."""
    if pf.planes is None:
        return np.zeros((len(points), 3))
    pf = solver._with_images(pf)
    points = solver._wrap(np.atleast_2d(points)) if solver.op is not None else points
    return wall_image_velocity(pf.points, pf.forces, pf.planes, points,
                               np.inf if cutoff is None else cutoff, solver.mu,
                               pair_weight=pair_weight)


_PARENTS: dict[tuple[int, int], np.ndarray] = {}


def _parametric_parent(p: int, q: int) -> np.ndarray:
    """For each node of the degree-``q`` grid, the nearest node of the degree-``p`` grid.

    Nearest on the parameter (unit) sphere; built once per pair of degrees.
    """
    key = (p, q)
    if key not in _PARENTS:
        def unit(g):
            th, ph = g.theta_grid().ravel(), g.phi_grid().ravel()
            return np.column_stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph),
                                    np.cos(th)])

        _, idx = cKDTree(unit(SphericalGrid(p))).query(unit(SphericalGrid(q)))
        _PARENTS[key] = idx
    return _PARENTS[key]
