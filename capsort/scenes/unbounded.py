"""Capsules in unbounded fluid: simple shear ``u∞ = (y, 0, 0)`` or fluid at rest.  No mesh.

``scene.kind: shear``: units lengths ``a``, time ``1/γ̇`` (the scene is the
dimensionless problem whatever ``scene.shear_rate``), ``Ca = μγ̇a/Gs`` (our
``Gs`` convention; Ramanujan & Pozrikidis 1998 use ``Ca_E = Ca/3``).
``scene.kind: free``: the fluid at rest, capsules driven by their body forces
(``capsule.body_force``, units ``6πμaU``); ``U`` is the velocity a rigid
sphere would have under that force, time ``a/U``, ``Ca = μU/Gs``.  Node
velocity (equal viscosities inside and outside)::

    dX/dt = u∞(X) + SL[f/Ca + f_body](X)  (+ the other capsules' single layers)

Several capsules (``capsules:`` or ``train:``) share the flow: each moves with
its own single layer and the others' at its nodes
(:meth:`capsort.solvers.surface_flow.FreeSpaceFlow.velocities`), the state is
a :class:`capsort.system.CapsuleSystem`'s.

Diagnostics: those of :meth:`capsort.capsule.CapsuleProblem.diagnostics`;
the Taylor deformation ``D = (L − B)/(L + B)`` and the inclination of the long
axis to ``x`` are those of the equivalent ellipsoid in the shear plane
(:meth:`capsort.geometry.surface.CapsuleSurface.taylor_deformation`); the
summary adds ``steady_taylor_D``, the mean of ``D`` over the last time unit.

Time stepping: BS23 by default, its error controller settling at the explicit
stability limit ``dt ≈ 2.6 Ca/p`` (measured for p = 8, 12, 16 and
Ca = 0.01 … 0.075); the step tolerance defaults to ``1e-5`` of the largest
coefficient of the reference shape about the origin, so the same for a capsule
wherever it is released (``numerics.step_tol`` sets another absolute one):
volume drift at Ca = 0.075, p = 12 over 3 shear times drops from 1.8e-4 at
1e-4 to 4e-6, at no extra steps.
"""

from __future__ import annotations

import time

import numpy as np

from capsort.solvers.single_layer import SingleLayer
from capsort.solvers.surface_flow import FreeSpaceFlow

from ..capsule import CapsuleProblem, reference_shape
from ..handlers import Checkpoints, Handler, ProgressReport, Series, Snapshots
from ..io.placement import release_point
from ..membrane import Membrane
from ..simulation import Simulation, TimeStepping
from ..stiffness import MembraneStiffness, choose_time_scheme
from ..stop_rules import CapsulesOverlap, ShapeRunaway, SteadyState
from ..system import CapsuleSystem
from ..threads import with_threads

__all__ = ["setup", "simple_shear", "SHEAR_DT_MAX", "SHEAR_RTOL"]

SHEAR_DT_MAX = 0.05  # largest step (shear times): keeps the sampled series smooth
SHEAR_RTOL = 1e-5  # default step tolerance, of the reference shape's largest coefficient
SAMPLE_EVERY = 0.05  # shear times between rows of the time series


def simple_shear(X: np.ndarray) -> np.ndarray:
    """``u∞ = (y, 0, 0)`` at the nodes ``X (3, ...)`` (units ``γ̇ a``)."""
    u = np.zeros_like(X)
    u[0] = X[1]
    return u


class SteadyDeformation(Handler):
    """Adds ``steady_taylor_D`` to the summary: the mean ``D`` over the last time unit
    (one per capsule where there are several)."""

    name = "steady_deformation"

    def __init__(self, series: Series, window: float = 1.0):
        self.series, self.window = series, float(window)

    def summary(self):
        t = np.asarray(self.series.rows["t"])
        D = np.asarray(self.series.rows["taylor_D"])
        mean = np.mean(D[t >= t[-1] - self.window], axis=0)
        return {"steady_taylor_D": mean.tolist() if np.ndim(mean) else float(mean)}


def setup(case, out=None, progress: str = "auto") -> Simulation:
    """The simulation of a ``scene.kind: shear`` or ``free`` case (one capsule or several).

    Parameters
    ----------
    case : capsort.io.case.Case
    out : path, optional
        Run directory for checkpoints (none written without it).
    progress : {"auto", "bar", "log", "none"}
    """
    t0 = time.perf_counter()
    case = with_threads(case)
    nm, o = case.numerics, case.output
    members = case.members()
    background = simple_shear if case.scene.kind == "shear" else None
    sl = SingleLayer(nm.degree, nthreads=nm.nthreads)
    flow = FreeSpaceFlow(sl, background)

    def member(c):
        ref = reference_shape(c.shape, nm.degree, c.aspect_ratio, c.axis,
                              release_point(case.scene, c))
        membrane = Membrane(ref, law=c.law, Cb=c.Cb, bending_law=c.bending_law,
                            skalak_C=c.skalak_C, prestress=c.prestress, upsample=nm.upsample,
                            nthreads=nm.nthreads)
        problem = CapsuleProblem(ref, membrane, flow, c.Ca, body_force=c.body_force,
                                 volume_correction=nm.volume_correction,
                                 nthreads=nm.nthreads)
        problem.stiffness = MembraneStiffness(problem, sl, c.Ca)  # used by RKC2 only
        return problem

    problems = [member(c) for c in members]
    problem = problems[0] if len(problems) == 1 else CapsuleSystem(problems, flow,
                                                                   nthreads=nm.nthreads)
    scheme = nm.time_scheme
    if scheme == "auto":
        scheme = choose_time_scheme(problem.stiffness, problem.initial_state(), SHEAR_DT_MAX)
    dt = nm.dt
    if dt is None:  # inside the explicit stability limit ~2.6 Ca/p
        dt = min(SHEAR_DT_MAX, 2.0 * min(c.Ca for c in members) / nm.degree)
    atol = nm.step_tol
    if atol is None:
        # relative to one capsule's shape about the origin, not to the state's largest
        # coefficient: that grows with a capsule's distance from the origin, and a capsule
        # released at x = 30 took half the steps of the same capsule at 0
        shape = reference_shape(members[0].shape, nm.degree, members[0].aspect_ratio,
                                members[0].axis)
        atol = SHEAR_RTOL * float(np.max(np.abs(shape.coeffs)))
    stepping = TimeStepping(scheme, nm.t_end, dt, nm.adaptive_step, atol=atol,
                            dt_max=SHEAR_DT_MAX)
    series = Series(SAMPLE_EVERY)
    cas = ", ".join(f"{c.Ca:g}" for c in members)
    sim = Simulation(problem, stepping, label=f"{case.scene.kind} Ca={cas}")
    sim.add(series).add(Snapshots(o.snapshot_every)).add(SteadyDeformation(series))
    if out is not None:
        sim.add(Checkpoints(out, o.checkpoint_every))
    sim.add(ProgressReport(progress))
    sim.add(ShapeRunaway(np.squeeze(problem.A0), np.squeeze(problem.V0)))
    if len(problems) > 1:  # a node inside another capsule: the membranes crossed
        sim.add(CapsulesOverlap())
    if nm.steady_tol is not None:
        sim.add(SteadyState(nm.steady_tol))
    sim.extra_summary.update(scene=case.scene.kind)
    sim.setup_s = time.perf_counter() - t0
    return sim
