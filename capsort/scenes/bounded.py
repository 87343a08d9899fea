"""A capsule carried through a meshed domain (the sorting device, a duct, a user's mesh).

What is built once per geometry (and cached across runs): the mesh, the
Stokes operator with its factorisation, the undisturbed flow ``u∞``; per
run: the GGEM solver (``α`` from the measured edge length where the capsule
meets the walls, :func:`capsort.solvers.ggem.ggem_parameters`, lowered where
the capsule is in coarser elements, :class:`capsort.solvers.ggem.LocalAlpha`), the singular
quadrature of the capsule's degree, and the capsule problem whose node
velocity is ``u = u∞ + disturbance(f/Ca + f_body)`` with the disturbance of
:class:`capsort.solvers.ggem.SurfaceGGEM`.

Stop rules: the centroid passes the outlet station (``outlet_dy``; a scene
with a flow), ``numerics.t_end``, stagnation (travel below 0.05 over 5 flow
times: stuck on the obstacle), and the failures area runaway and a node
through a wall.  Optional contact safeguards (``numerics.wall_repulsion``,
:mod:`capsort.contact`).
"""

from __future__ import annotations

import time

import numpy as np

from capsort.geometry.device_refinement import refined_zone
from capsort.geometry.distance import BoundaryDistance, smooth_patches
from capsort.solvers.flow import undisturbed_flow
from capsort.solvers.ggem import GGEMSolver, LocalAlpha, SurfaceGGEM, ggem_parameters
from capsort.solvers.ggem.walls import WallImages
from capsort.solvers.single_layer import SingleLayer

from ..capsule import CapsuleProblem, reference_shape
from ..contact import ContactLimiter, WallRepulsion, barrier_range
from ..handlers import Checkpoints, DegreeAdaptation, Handler, ProgressReport, Series, Snapshots
from ..io.case import CaseError
from ..io.placement import default_outlet_station, release_point
from ..membrane import Membrane
from ..simulation import Simulation, TimeStepping
from ..stiffness import MembraneStiffness, choose_time_scheme
from ..stop_rules import CapsulesOverlap, LeftDomain, OutletReached, ShapeRunaway, Stagnation
from ..study.stages import stage_stations, stage_values
from ..system import CapsuleSystem
from ..threads import with_threads
from .meshes import build_mesh, stokes_operator

__all__ = ["setup", "release_center", "alpha_probe", "SAMPLE_EVERY", "MIN_START_GAP"]

SAMPLE_EVERY = 0.05  # flow times between rows of the time series
BOUNDED_DT_MAX = 0.25  # largest step (flow times)
BOUNDED_STEP_TOL = 2e-4  # default absolute error per step of the coefficients (a)
MIN_START_GAP = 0.01  # a capsule released closer than this to a wall is refused (a)
STAGNATION_WINDOW = 5.0  # flow times over which a stuck capsule is detected
STAGNATION_DISTANCE = 0.05  # centroid travel (a) below which it counts as stuck


def release_center(case, c=None) -> np.ndarray:
    """Initial centroid of capsule section ``c`` (default ``case.capsule``): its
    ``center`` or (inlet + 3, h_ini, 0) (:func:`capsort.io.placement.release_point`)."""
    return np.asarray(release_point(case.scene, case.capsule if c is None else c))


def alpha_probe(scene, release: np.ndarray) -> tuple[np.ndarray, float]:
    """Ball whose mesh size sets ``α``: the device's upper gap, else the release region."""
    if scene.kind == "device" and scene.obstacle.shape != "none":
        r, xi, W = scene.obstacle.radius, scene.obstacle.stretch, scene.duct_width
        return np.array([-0.5 * r * xi, 0.5 * (0.5 * W + r), 0.0]), 0.5 * W - r
    return np.asarray(release, dtype=float), 2.0


class DeviceStages(Handler):
    """The paper's three stages (touching, gap, past) in the summary of a device run.

    ``max_energy_<stage>`` and ``max_tension_<stage>`` from the time series
    (:mod:`capsort.study.stages`).
    """

    name = "stages"

    def __init__(self, series: Series, scene, station: float):
        self.series = series
        self.stations = stage_stations(scene, station)

    def summary(self):
        values = stage_values(self.series.arrays(), self.stations)
        return {f"{key}_{name}": (None if v is None else v[key])
                for name, v in values.items() for key in ("max_energy", "max_tension")}


def _check_start(ref, flow, walls, key: str = "capsule") -> None:
    X = ref.points()
    if not np.all(flow.inside(X)):
        raise CaseError(f"{key}: the initial capsule (centre "
                        f"{np.round(ref.centroid(), 3).tolist()}) is not inside the domain")
    d = walls(X)
    if d < MIN_START_GAP:
        raise CaseError(f"{key}: the initial capsule overlaps a wall (gap {d:.3g} a)")


def setup(case, out=None, progress: str = "auto") -> Simulation:
    """The simulation of a ``device``, ``duct`` or ``mesh`` case.

    Parameters
    ----------
    case : capsort.io.case.Case
    out : path, optional
        Run directory for checkpoints (none written without it).
    progress : {"auto", "bar", "log", "none"}
    """
    members = case.members()
    several = len(members) > 1
    if several and case.numerics.max_degree is not None:
        raise CaseError("numerics.max_degree: raising the degree during a run is for one "
                        "capsule; several run at numerics.degree")
    t0 = time.perf_counter()
    case = with_threads(case)
    nm, o, scene = case.numerics, case.output, case.scene
    op = stokes_operator(build_mesh(case), nm.solver)
    mesh = op.domain  # the cached operator's own mesh object
    background = undisturbed_flow(op, mean_velocity=1.0)
    centers = [release_center(case, m) for m in members]
    center = centers[0]
    # the refined zones (h_edge, h_obstacle) are left out of h: α must suit the elements
    # the smoothed forces meet along the whole path (h_min), not its finest spots
    probe, exclude = alpha_probe(scene, center), refined_zone(mesh.params)
    choice = nm.ggem_alpha_for(bool(getattr(op, "periodic", False)))
    alpha, cutoff, h = ggem_parameters(mesh, None if choice == "mesh" else choice,
                                       nm.ggem_cutoff, *probe, exclude=exclude)
    local_alpha = None
    if nm.ggem_local_alpha and choice == "mesh":
        local_alpha = LocalAlpha(mesh, alpha, cutoff, probe[0], exclude=exclude)
    walls = BoundaryDistance(mesh, "wall")
    images = None
    if nm.wall_images:
        patches = [BoundaryDistance(mesh, "wall", triangles=t) for t in smooth_patches(mesh)]
        images = WallImages(patches, h_max=nm.wall_image_range * h, walls=walls)
    flow = SurfaceGGEM(GGEMSolver(op, alpha, cutoff, images=images),
                       SingleLayer(nm.degree, nthreads=nm.nthreads),
                       background=background.u, contact_spacing=nm.contact_spacing,
                       max_degree=nm.contact_max_degree,
                       local_alpha=local_alpha)

    def member_at(degree: int, c, center) -> CapsuleProblem:
        """One capsule's problem at ``degree`` on the one flow."""
        ref = reference_shape(c.shape, degree, c.aspect_ratio, c.axis, center)
        repulsion = contact = None
        if nm.wall_repulsion > 0:
            d0 = barrier_range(degree, nm.wall_repulsion_range)
            repulsion = WallRepulsion(walls, c.Ca, nm.wall_repulsion, d0)
            if nm.contact_limiter:
                contact = ContactLimiter(walls, d0, ref.sgrid, nm.nthreads)
        upsample = None if nm.upsample is None else round(nm.upsample * degree / nm.degree)
        membrane = Membrane(ref, law=c.law, Cb=c.Cb, bending_law=c.bending_law,
                            skalak_C=c.skalak_C, prestress=c.prestress, upsample=upsample,
                            nthreads=nm.nthreads)
        problem = CapsuleProblem(
            ref, membrane, flow, c.Ca, body_force=c.body_force, contact=contact,
            repulsion=repulsion, volume_correction=nm.volume_correction,
            extra_diagnostics=lambda s: {"wall_distance": walls(s.points())},
            hold_long_range=nm.multirate, nthreads=nm.nthreads)
        problem.stiffness = MembraneStiffness(problem, flow.sl, c.Ca)  # used by RKC2 only
        return problem

    def problem_at(degree: int):
        """The problem at ``degree`` on the one flow (its solver and mesh reused): one
        capsule's, or the system of several."""
        flow.use_single_layer(SingleLayer(degree, nthreads=nm.nthreads))
        problems = [member_at(degree, m, x) for m, x in zip(members, centers, strict=True)]
        if not several:
            return problems[0]
        return CapsuleSystem(problems, flow, nthreads=nm.nthreads)

    problem = problem_at(nm.degree)
    for k, member in enumerate(problem.members if several else [problem]):
        _check_start(member.reference, flow, walls, f"capsules.{k}" if several else "capsule")
    scheme = nm.time_scheme
    if scheme == "auto":
        scheme = choose_time_scheme(problem.stiffness, problem.initial_state(), BOUNDED_DT_MAX)
    stepping = TimeStepping(scheme, nm.t_end, nm.dt or 1e-3, nm.adaptive_step,
                            atol=nm.step_tol or BOUNDED_STEP_TOL, dt_max=BOUNDED_DT_MAX)
    station = default_outlet_station(scene)
    series = Series(SAMPLE_EVERY)
    cas = ", ".join(f"{m.Ca:g}" for m in members)
    sim = Simulation(problem, stepping, label=f"{scene.kind} Ca={cas}", problem_at=problem_at)
    sim.add(series).add(Snapshots(o.snapshot_every))
    if nm.max_degree is not None and nm.max_degree > nm.degree:
        sim.add(DegreeAdaptation(nm.max_degree))
    if scene.kind == "device" and not several:  # (the stages of one capsule's path)
        sim.add(DeviceStages(series, scene, station))
    if out is not None:
        sim.add(Checkpoints(out, o.checkpoint_every))
    sim.add(ProgressReport(progress, position=True))
    if background.has_flow:
        sim.add(OutletReached(station))
    sim.add(Stagnation(STAGNATION_WINDOW, STAGNATION_DISTANCE))
    sim.add(ShapeRunaway(np.squeeze(problem.A0), np.squeeze(problem.V0)))
    sim.add(LeftDomain(flow.inside))
    if several:
        sim.add(CapsulesOverlap())
    sim.extra_summary.update(scene=scene.kind, fe_unknowns=int(op.n_u + op.n_p),
                             ggem_alpha=alpha, ggem_cutoff=cutoff, ggem_edge_length=h,
                             barrier_range=(barrier_range(nm.degree, nm.wall_repulsion_range)
                                            if nm.wall_repulsion > 0 else None))
    sim.setup_s = time.perf_counter() - t0
    return sim
