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
serve: the grid of degree ``source_degree`` (default ``2p``) for ``u_l`` at
every wall DOF; the capsule's own degree-``p`` grid for the smoothed body force
and its free-space twin ``Σ G_g·F`` (a density smooth on the scale ``1/α``;
measured: 5× cheaper assembly for a +0.155 % change of a device outlet_dy,
``benchmarks/bench_smoothed_sources.py``).  The wall data must not come from
the degree-``p`` grid at any distance (``near_wall_spacings`` finite, the
default before 2026-12-25): that grid cannot integrate the traction times a
stretched membrane's area element, and the error, aliasing, depends on where
the nodes sit — the same capsule with its grid's pole along x instead of z
left the device 1.4 % apart (docs/reproduction.md, "The cause: the wall
data's coarse quadrature"; from the 2p grid 0.57 %).

A *background* flow on the same mesh (the undisturbed ``u∞``, a P2 DOF
vector) is added to ``u_g`` before the one evaluation at the nodes, so the
nodes are located in the mesh once per call.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..capsule_pairs import pair_velocities
from ..quadrature_levels import child_nodes, level_weight, node_spacing
from ..surface_flow import SurfaceVelocity
from .hybrid import PointForces
from .kernels import global_free_velocity
from .walls import ImagePlanes, wall_image_velocity

__all__ = ["SurfaceGGEM", "LongRange", "NEAR_WALL_SPACINGS"]

#: Wall DOFs within this many coarse node spacings (π/p) of the membrane take
#: ``u_l`` from the fine (2p) quadrature, the rest from the degree-p grid:
#: ``inf``, every DOF from the 2p grid (see the module docstring for why; it costs
#: ~40 ms of a ~450 ms right-hand side at degree 16).
NEAR_WALL_SPACINGS = np.inf


#: Largest extrapolation of the held long range beyond its last anchor, in units
#: of the interval between its two anchors (:meth:`LongRange.held`).
MAX_EXTRAPOLATION = 2.0


@dataclass
class LongRange:
    """The long-range part of one velocity evaluation, to hold across a step's stages.

    What the FE carries: its field and the free-space twin subtracted at the
    nodes.  Multirate stepping (:class:`capsort.stepping.Stepper`,
    ``multirate``) solves it at a step's first state (an *anchor*) and, at the
    stages within the step, extrapolates it linearly in time from the last two
    anchors (:meth:`held`) while the short range (the single layer, the wall
    images) is evaluated afresh.

    Attributes
    ----------
    dofs : (n_u,) array
        P2 velocity DOFs of the FE field, the background flow included (``U``).
    terms : list of (points (m, 3), forces (m, 3), alpha)
        The smoothed sources, their split forces (``μUa``) and the split's ``α``
        (``1/a``): the free-space twin ``Σ G_g·F`` is the sum over the terms.
    """

    dofs: np.ndarray
    terms: list

    @classmethod
    def held(cls, anchors, t: float) -> LongRange:
        """The long range at time ``t`` from ``anchors``, newest first: ``((t_n, L_n), …)``.

        ``L_n + θ (L_n − L_{n−1})`` with ``θ = (t − t_n)/(t_n − t_{n−1})`` (at most
        :data:`MAX_EXTRAPOLATION`), second order in the step; ``L_n`` itself
        from a single anchor.  Linear in the DOFs and in the forces, so exact
        for a long range that varies linearly in time.
        """
        (t_n, last), *older = anchors
        if not older or older[0][0] >= t_n:
            return last
        t_m, prev = older[0]
        theta = min((t - t_n) / (t_n - t_m), MAX_EXTRAPOLATION)
        if theta <= 0.0:
            return last
        return cls((1.0 + theta) * last.dofs - theta * prev.dofs,
                   [(P, (1.0 + theta) * F, a) for P, F, a in last.terms]
                   + [(P, -theta * F, a) for P, F, a in prev.terms])

    def free_velocity(self, points: np.ndarray) -> np.ndarray:
        """``Σ G_g·F`` of the terms at ``points (n, 3)`` (``U``)."""
        out = np.zeros((len(points), 3))
        for P, F, alpha in self.terms:
            out += global_free_velocity(P, F, points, alpha)
        return out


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
        Grid of the smoothed force, its free-space twin and, with a finite
        ``near_wall_spacings``, the far wall data (default ``p``).
    near_wall_spacings : float
        See :data:`NEAR_WALL_SPACINGS` (default ``inf``: all wall data from the
        ``source_degree`` grid).
    contact_spacing : float
        Near-wall quadrature: once a source comes closer to a wall than twice
        what the 2p grid serves, the surface is resampled in levels, a source
        at height ``h`` from a grid of spacing at most ``contact_spacing × h``
        (:meth:`contact_sources`; the finest degree at most ``max_degree``).
        The images at the membrane nodes take every source from those levels;
        the wall data take the pairs closer than the blending radius
        ``ρ = 3 π/(2p)`` (three spacings of the 2p grid, where its quadrature
        of a kernel singular at that distance stops being accurate) from them,
        blended smoothly with the 2p grid in the pair distance.
    max_degree : int
        Finest near-wall level.
    local_alpha : callable, optional
        ``centroid -> (α, cut-off)`` set on the solver at every call
        (:class:`capsort.solvers.ggem.parameters.LocalAlpha`); default: the
        solver's fixed ``α``.

    Attributes
    ----------
    timings : dict
        Seconds spent per part, summed over calls: ``single_layer``,
        ``global_free``, ``near_wall`` (planes, fine grid, images at the nodes),
        ``wall_data``, ``assembly``, ``solve``, ``evaluate``.
    calls : int
    fine_degrees : list of int
        The finest near-wall level's degree at each call that used one.
    alpha_range : [float, float]
        The smallest and largest ``α`` of the calls.
    """

    #: Its long-range part can be held across a step's stages (:class:`LongRange`).
    holds_long_range = True

    def __init__(self, solver, single_layer, background=None, source_degree: int | None = None,
                 smooth_degree: int | None = None,
                 near_wall_spacings: float = NEAR_WALL_SPACINGS, contact_spacing: float = 1.0,
                 max_degree: int = 256, local_alpha=None):
        self.solver = solver
        self.local_alpha = local_alpha
        self.alpha_range = [np.inf, 0.0]  # smallest and largest α used
        self.background = None if background is None else np.asarray(background, dtype=float)
        self._degrees = (source_degree, smooth_degree)
        self.use_single_layer(single_layer)
        self.near_wall_spacings = float(near_wall_spacings)
        self.contact_spacing = float(contact_spacing)
        self.max_degree = int(max_degree)
        self.timings = {k: 0.0 for k in ("single_layer", "global_free", "near_wall",
                                         "wall_data", "assembly", "solve", "evaluate")}
        self.calls = 0  # evaluations with the long range solved
        self.stage_calls = 0  # evaluations with it held (multirate stages)
        self.fine_degrees: list[int] = []

    @property
    def alpha(self) -> float:
        return self.solver.alpha

    def use_single_layer(self, single_layer) -> None:
        """Serve capsules of ``single_layer``'s degree from now on (the counters carry on).

        The source grids follow it (``2p`` and ``p`` unless given explicitly);
        the solver, its operator and the wall data are the same for any degree.
        """
        source, smooth = self._degrees
        self.sl = single_layer
        self.source_degree = int(source or 2 * single_layer.p)
        self.smooth_degree = int(smooth or single_layer.p)
        self.blend = 3.0 * np.pi / self.source_degree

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
        """The near-wall quadrature: finer grids by source height, or None if not needed.

        Every pair that involves a wall (a source and a wall DOF, or a membrane
        node and a source's mirror point) is at least as far apart as the source
        is from the wall, ``h``, so a source needs a grid spacing of
        ``contact_spacing × h``, not of the smallest gap.  The levels are the 2p
        grid and its refinements by factors of 2 up to ``max_degree``
        (:meth:`contact_levels`); a partition of unity in ``h`` gives each
        source to the coarsest levels fine enough for it, blended over a factor
        of 2 in ``h`` where both are; the weights are folded into the point
        forces, which are linear in everything downstream.  A grid uniformly as
        fine as the smallest gap did the same with 2–5× the sources (measured
        on a capsule pressed on the obstacle and on a sphere over a plane), and
        changed degree in steps as the gap closed.  Of each finer level only
        the nodes whose parent on the coarser level is within reach are
        synthesised and located (:func:`..quadrature_levels.child_nodes`; a ring-restricted
        synthesis), so a level costs what its patch by the wall holds, not its
        whole grid.  The set is a complete quadrature of the whole surface (the
        2p nodes far from the walls keep weight 1), so that the images at the
        membrane nodes can take every source from it alone: a source-wise
        sum of Blake images is solenoidal, whereas blending two quadratures
        by the pair distance (as the wall data still do, where that does not
        matter) is not — it gave the Ca 0.05 capsule on the obstacle a
        spurious volume flux of −0.17 % per flow time.
        """
        images = self.solver.images
        if images is None:
            return None
        levels = self.contact_levels
        if len(levels) == 1:
            return None  # no finer level: the 2p grid serves every source
        heights = [np.pi / (self.contact_spacing * q) for q in levels]  # H_k: finest h served
        # Level k + 1 has weight at heights below 2 H_k; a child lies within half a
        # parent cell of its parent in each direction (under 0.71× the cell's size,
        # node_spacing) and the height is 1-Lipschitz, so its parents are the level-k
        # nodes below 2 H_k + that size.  The size is measured on the membrane (the
        # stretch times π/q), per node on the 2p grid and below as the largest of
        # the 2p parents' scaled by the level's degree.
        cell = node_spacing(near.points, levels[0])
        d = images.walls.query(near.points, 2.0 * heights[0] + cell)[0]
        if float(np.min(d)) >= 2.0 * heights[0]:
            return None  # the 2p grid alone is fine enough for every source
        Y, F, planes = [], [], []
        points, forces = near.points, near.forces
        index = np.arange(len(points))  # the level's nodes (flat indices into its grid)
        for k, q in enumerate(levels):
            if k > 0:
                if k == 1:
                    parents = index[d < 2.0 * heights[0] + cell]
                    size = float(cell[parents].max()) * levels[0] if parents.size else 0.0
                else:
                    parents = index[d < 2.0 * heights[k - 1] + size / levels[k - 1]]
                if parents.size == 0:
                    break
                index = child_nodes(levels[k - 1], q, parents)
                points, w, f = surf.quadrature(q, traction, nodes=index)
                forces = f.T * w[:, None]
                # distances wanted up to the weight's support and the next parents' reach
                used = 2.0 * heights[k - 1]
                if k + 1 < len(levels):
                    used = max(used, 2.0 * heights[k] + size / q)
                d = images.walls.query(points, used)[0]
            finest = k == len(levels) - 1
            weight = level_weight(d, heights[k], heights[k - 1] if k else None, finest)
            keep = np.flatnonzero(weight > 0.0)
            Y.append(points[keep])
            F.append(forces[keep] * weight[keep, None])
            # the 2p nodes' planes are known; the finer levels' are found here
            planes.append(near.planes.of_sources(keep, len(points)) if k == 0
                          else images.planes(Y[-1]))
            finest_used = q
        self.fine_degrees.append(finest_used)
        return self.solver.point_forces(np.vstack(Y), np.vstack(F),
                                        ImagePlanes.concatenate(planes, [len(y) for y in Y]))

    @property
    def contact_levels(self) -> list[int]:
        """Degrees of the near-wall levels: ``2p · 2^k`` up to ``max_degree``."""
        levels = [self.source_degree]
        while 2 * levels[-1] <= self.max_degree:
            levels.append(2 * levels[-1])
        return levels

    def velocity(self, surf, traction: np.ndarray, frozen: LongRange | None = None
                 ) -> SurfaceVelocity:
        """``background + u_d`` at the nodes of ``surf`` for the traction ``f`` (``μU/a``).

        With ``frozen`` (a :class:`LongRange`, e.g. :meth:`hold` of earlier calls'
        ones) the long-range part is taken from it instead of solved afresh
        (multirate stepping); the result's ``long_range`` is the part used.
        """
        return self.velocities([surf], [traction], frozen)[0]

    def velocities(self, surfs, tractions, frozen: LongRange | None = None
                   ) -> list[SurfaceVelocity]:
        """:meth:`velocity` of several capsules in the one domain, one result each.

        Everything is linear in the loads: the FE correction is solved once for
        the sum of every capsule's wall data and smoothed force, the wall images
        of every capsule's sources are summed at every node, and capsule ``i``
        adds the others' free-space single layers at its nodes
        (:func:`capsort.solvers.capsule_pairs.pair_velocities`, a grid fine
        enough for each node's distance) to its own singular one.  A node inside
        another capsule (crossed membranes) is flagged outside the fluid.
        """
        parts, inside, long_range = self._parts(surfs, tractions, frozen)
        u = sum(parts.values())
        out, start = [], 0
        for surf in surfs:
            n = surf.grid[0].size
            out.append(SurfaceVelocity(u[start:start + n].T.reshape(surf.grid.shape),
                                       inside[start:start + n], long_range))
            start += n
        return out

    @staticmethod
    def hold(anchors, t: float) -> LongRange:
        """The long range to hold at time ``t`` from earlier calls' (:meth:`LongRange.held`)."""
        return LongRange.held(anchors, t)

    def parts(self, surf, traction: np.ndarray) -> tuple[dict, np.ndarray]:
        """The velocity at the nodes of ``surf`` part by part, and which nodes are in the fluid.

        Returns ``({"u_fe": …, "u_sl": …, "-u_gf": …, "u_img": …, "u_pairs": …}, inside)``,
        each part ``(n_nodes, 3)`` in ``U``; their sum is :meth:`velocity`.
        ``u_fe`` is the FE field at the nodes, the background ``u∞`` included
        (both come from one evaluation); ``u_img`` is zero without images,
        ``u_pairs`` (the other capsules' single layers) is there only with several.
        """
        parts, inside, _ = self._parts([surf], [traction], None)
        return parts, inside

    def _parts(self, surfs, tractions, frozen):
        X = [surf.points() for surf in surfs]
        nears = fines = None
        if frozen is not None:
            if self.solver.images is not None:
                # the short range alone: what the images at the nodes need
                nears, fines = self._near_sources(surfs, tractions)
            if fines is not None and any(f is not None for f in fines):
                # The near-wall levels are on: the wall data change on the time the
                # capsule takes to cross the gap, and the stage is dear anyway.
                frozen = None
            else:
                self.stage_calls += 1
        if frozen is None:
            nears, smooths, fines, sol = self._solve(surfs, tractions, nears, fines)
            frozen = LongRange(self._fe_dofs(sol),
                               [(sm.points, self.solver.split_forces(sm)[0], self.solver.alpha)
                                for sm in smooths])
        X_all = np.vstack(X)
        t0 = time.perf_counter()
        u_img = np.zeros_like(X_all)
        for near, fine in zip(nears or [], fines or [], strict=True):  # None: held, no images
            if near.planes is not None:
                u_img += self._images_at_nodes(near, fine, X_all)
        t1 = time.perf_counter()
        u_sl = np.vstack([self.sl.on_surface(surf, f).reshape(3, -1).T
                          for surf, f in zip(surfs, tractions, strict=True)])
        t2 = time.perf_counter()
        u_pairs, crossed = pair_velocities(surfs, tractions, X, self.max_degree, self.sl.nthreads)
        u_pairs, crossed = np.vstack(u_pairs), np.concatenate(crossed)
        t3 = time.perf_counter()
        # the free-space global part of what the FE carries (the split fraction)
        u_gf = frozen.free_velocity(X_all)
        t4 = time.perf_counter()
        u_fe, inside = self.solver.op.evaluate(frozen.dofs, X_all)
        t5 = time.perf_counter()
        for name, dt in zip(("near_wall", "single_layer", "capsule_pairs", "global_free",
                             "evaluate"), (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4),
                            strict=True):
            self.timings[name] = self.timings.get(name, 0.0) + dt
        parts = {"u_fe": u_fe, "u_sl": u_sl, "-u_gf": -u_gf, "u_img": u_img}
        if len(surfs) > 1:
            parts["u_pairs"] = u_pairs
            inside = inside & ~crossed
        return parts, inside, frozen

    def _near_sources(self, surfs, tractions):
        """Each capsule's 2p sources (with their image planes) and near-wall levels (None
        where unneeded), as two lists."""
        nears, fines = [], []
        for surf, traction in zip(surfs, tractions, strict=True):
            t1 = time.perf_counter()
            near = self.sources(surf, traction, self.source_degree)
            t2 = time.perf_counter()
            fine = None if near.planes is None else self.contact_sources(surf, traction, near)
            t3 = time.perf_counter()
            self.timings["global_free"] += t2 - t1
            self.timings["near_wall"] += t3 - t2
            nears.append(near)
            fines.append(fine)
        return nears, fines

    def velocity_at(self, surf, traction: np.ndarray, points: np.ndarray) -> np.ndarray:
        """``background + u_d`` at points in the fluid off the membrane, ``(m, 3)`` in ``U``.

        The FE field plus the short range of the point forces (the near-wall
        levels when the membrane is close to a wall, else the 2p grid): accurate
        at points farther from the membrane than the quadrature's spacing
        there (a wall point under a membrane node, with the near-wall levels).
        What it is for: the no-slip residual on a wall under a capsule.
        """
        points = np.atleast_2d(np.asarray(points, dtype=float))
        (near,), _, (fine,), sol = self._solve([surf], [traction])
        u_fe, _ = self._fe_at(sol, points)
        return u_fe + self.solver.short_range(near if fine is None else fine, points)

    def _fe_dofs(self, sol) -> np.ndarray:
        """The FE field's DOFs, the background flow included."""
        return sol.u if self.background is None else sol.u + self.background

    def _fe_at(self, sol, points):
        """The FE field (the background included) at ``points`` and which lie in the mesh."""
        return self.solver.op.evaluate(self._fe_dofs(sol), points)


    def _solve(self, surfs, tractions, nears=None, fines=None):
        """The quadratures of the loads and the FE solution: ``(nears, smooths, fines, solution)``.

        One list entry per capsule; ``fines`` holds the near-wall levels' sets
        (None where not needed).  The FE problem is solved once for the sum of
        the capsules' wall data and smoothed forces (both linear in the loads).
        ``nears`` and ``fines`` already found (:meth:`_near_sources`) are used
        as they are.  Times its parts into :attr:`timings`.
        """
        self.calls += 1
        t = self.timings
        solver = self.solver
        if self.local_alpha is not None:
            # the sharpest mesh any capsule sees sets α for all (smallest α, widest cut-off)
            solver.set_alpha(*min((self.local_alpha(s.centroid()) for s in surfs),
                                  key=lambda pair: pair[0]))
        a = self.alpha_range
        a[0], a[1] = min(a[0], solver.alpha), max(a[1], solver.alpha)
        if nears is None:
            nears, fines = self._near_sources(surfs, tractions)
        dirichlet = load = 0.0
        smooths = []
        for surf, traction, near, fine in zip(surfs, tractions, nears, fines, strict=True):
            t1 = time.perf_counter()
            smooth = (near if self.smooth_degree == self.source_degree
                      else self.sources(surf, traction, self.smooth_degree))
            t2 = time.perf_counter()
            far = (dict(coarse=smooth, near=self.near_wall_spacings * np.pi / self.smooth_degree)
                   if np.isfinite(self.near_wall_spacings) else {})  # default: all from `near`
            dirichlet = dirichlet + solver.wall_data(near, fine=fine, blend=self.blend, **far)
            t3 = time.perf_counter()
            load = load + solver.body_force(smooth)
            t4 = time.perf_counter()
            smooths.append(smooth)
            for name, dt in zip(("global_free", "wall_data", "assembly"),
                                (t2 - t1, t3 - t2, t4 - t3), strict=True):
                t[name] += dt
        t4 = time.perf_counter()
        sol = solver.solve(load, dirichlet)
        t["solve"] += time.perf_counter() - t4
        return nears, smooths, fines, sol

    def _images_at_nodes(self, near: PointForces, fine: PointForces | None, X) -> np.ndarray:
        """The images at the membrane nodes: every source from one quadrature.

        ``fine`` (the near-wall levels, a complete quadrature) when a membrane
        node is close to a wall, else the 2p grid; never a pair-distance blend
        of the two, which would make the image field divergent (each source's
        image is solenoidal only as a whole).
        """
        return _image_only(self.solver, near if fine is None else fine, X)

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
