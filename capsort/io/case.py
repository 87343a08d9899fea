"""The case file: a validated description of one simulation.

A case is YAML with four sections, ``scene``, ``capsule``, ``numerics`` and
``output`` (DESIGN.md section 7), and for several capsules a ``capsules`` list or
a ``train`` (:meth:`Case.members`).  Every key is validated by pydantic with
unknown keys forbidden, so a typo is an error rather than a silently ignored
setting.  Units: lengths in capsule radii ``a``, times in ``a/U`` (shear:
``1/γ̇``), tensions in ``Gs``.

Errors are raised as :class:`CaseError`, whose message is one line naming the
file and the key, e.g. ``case.yaml: capsule.Ca: must be > 0 (got -1)``; reading
the YAML and formatting the errors is :mod:`capsort.io.case_input`, which the
sweep files share; what a validated scene implies (release points, the outlet
station, the mesh it asks for) is :mod:`capsort.io.placement`.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from capsort.presets import DEGREE, MESH, apply_preset

from .case_input import (  # noqa: F401  (CaseError, yaml_load: part of this module's API)
    CaseError,
    apply_overrides,
    format_validation_error,
    read_yaml_file,
    yaml_load,
)
from .placement import CAPSULE_RADIUS, UNBOUNDED, bounding_radius, default_release_x, release_point

# ------------------------------------------------------------------------- schema
Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True)


class Obstacle(_Section):
    """The obstacle at the junction of duct and diffuser (DESIGN.md section 6)."""

    shape: Literal["semicircle", "none"] = "semicircle"
    radius: Positive = 2.0
    stretch: Positive = 1.0  # semi-axis along x = radius * stretch (the paper's ξ)
    offset: float = 0.0  # lateral offset of the obstacle's centre from y = 0 (imperfection)
    # radius of a fillet on the two rear corners (fabricated posts are never sharp); 0: sharp
    edge_radius: NonNegative = 0.0


class Diffuser(_Section):
    angle_deg: Annotated[float, Field(gt=0, lt=90)] = 45.0
    length: Positive = 12.0


class MeshSize(_Section):
    """Element sizes of the device mesh (units of ``a``)."""

    h_max: Positive = MESH[0]  # both from numerics.preset when unset (capsort.presets)
    h_min: Positive = MESH[1]
    refine_halfwidth: Positive = 2.5  # half-width of the refined corridor around y = 0
    # device only: element size at the obstacle's rear corners, graded to h_min (null: h_min;
    # auto: 0.08 where h_min is coarser: geometry.device_refinement.auto_local_sizes)
    h_edge: Positive | Literal["auto"] | None = "auto"
    # device only: element size within a radius of the obstacle, graded to h_min (null: h_min;
    # auto: 0.35 where h_min is coarser)
    h_obstacle: Positive | Literal["auto"] | None = "auto"
    mirror_symmetric: bool = False  # duct only: mesh exactly symmetric about y = 0

    def local_sizes(self) -> dict:
        """The device's local sizes as built: ``{"h_edge": …, "h_obstacle": …}``, set ones only."""
        from capsort.geometry.device_refinement import auto_local_sizes

        auto = auto_local_sizes(self.h_min)
        sizes = {k: (auto.get(k) if v == "auto" else v)
                 for k, v in (("h_edge", self.h_edge), ("h_obstacle", self.h_obstacle))}
        return {k: v for k, v in sizes.items() if v is not None}


class Scene(_Section):
    # shear: unbounded simple shear; free: unbounded fluid at rest (capsules driven by
    # body forces); device, duct, mesh: meshed (section 6 of DESIGN.md)
    kind: Literal["device", "duct", "shear", "free", "mesh"] = "device"
    duct_width: Positive = 8.0
    duct_height: Positive = 4.0
    z_periodic: bool = False
    inlet_length: Positive = 12.0
    duct_length: Positive = 16.0  # kind: duct only
    obstacle: Obstacle = Obstacle()
    diffuser: Diffuser = Diffuser()
    mesh: MeshSize = MeshSize()
    shear_rate: Positive = 1.0  # kind: shear only; sets the time unit 1/shear_rate
    file: str | None = None  # kind: mesh only: gmsh .msh with groups inlet, outlet, wall
    outlet_station: float | None = None  # x where outlet_dy is read; default: see README

    @model_validator(mode="after")
    def _consistent(self) -> Scene:
        if self.kind == "mesh" and not self.file:
            raise ValueError("scene.file: required when scene.kind is 'mesh'")
        if self.kind != "mesh" and self.file:
            raise ValueError("scene.file: only allowed when scene.kind is 'mesh'")
        if self.kind == "device" and self.obstacle.shape != "none":
            if self.obstacle.radius + abs(self.obstacle.offset) >= self.duct_width / 2:
                raise ValueError(
                    f"scene.obstacle.radius: {self.obstacle.radius:g} (offset "
                    f"{self.obstacle.offset:g}) leaves no gap in a duct of width "
                    f"{self.duct_width:g} (need radius + |offset| < duct_width/2 = "
                    f"{self.duct_width / 2:g})"
                )
            if self.obstacle.radius * self.obstacle.stretch >= self.inlet_length:
                raise ValueError("scene.obstacle.stretch: obstacle longer than the inlet duct")
        if self.mesh.mirror_symmetric and self.kind != "duct":
            raise ValueError("scene.mesh.mirror_symmetric: only available for scene.kind duct")
        if self.mesh.h_min > self.mesh.h_max:
            raise ValueError("scene.mesh.h_min: must not exceed scene.mesh.h_max")
        for key in ("h_edge", "h_obstacle"):
            size = getattr(self.mesh, key)
            if isinstance(size, float) and size >= self.mesh.h_min:
                raise ValueError(f"scene.mesh.{key}: {size:g} must be below scene.mesh.h_min "
                                 f"= {self.mesh.h_min:g} (null: no local refinement)")
        return self


class Capsule(_Section):
    Ca: Positive = 0.05
    Cb: NonNegative = 0.01
    # helfrich: the load is the bending energy's gradient; linear: Pozrikidis's (2001)
    # strong-form moment law (capsort.membrane.bending, docs/bending.md)
    bending_law: Literal["helfrich", "linear"] = "helfrich"
    law: Literal["neo_hookean", "skalak"] = "neo_hookean"
    skalak_C: Positive = 1.0
    shape: Literal["sphere", "oblate"] = "sphere"
    aspect_ratio: Annotated[float, Field(gt=0, le=1)] = 1 / 1.2
    axis: tuple[float, float, float] = (0.0, 1.0, 0.0)
    prestress: Annotated[float, Field(ge=0, lt=1)] = 0.0
    h_ini: float = 0.015  # centre offset from the mid-plane y = 0 at release
    x_ini: float | None = None  # release x; default: 3 radii downstream of the inlet
    center: tuple[float, float, float] | None = None  # overrides h_ini / x_ini
    # total external force on the capsule (density mismatch), units 6 pi mu a U
    body_force: tuple[float, float, float] | None = None

    @model_validator(mode="after")
    def _axis(self) -> Capsule:
        if math.fsum(c * c for c in self.axis) == 0:
            raise ValueError("capsule.axis: must be a non-zero vector")
        return self


class Train(_Section):
    """A row of copies of the ``capsule`` section (a train of identical capsules).

    Capsule ``k`` (0 the leader) is released at the section's release point
    moved by ``−k · spacing`` along x and by ``offsets[k]`` along y.
    """

    n: Annotated[int, Field(ge=2, le=64)]
    spacing: Annotated[float, Field(gt=2)]  # centre-to-centre distance along x (a)
    offsets: list[float] | None = None  # lateral (y) offset of each capsule (a); n values

    @model_validator(mode="after")
    def _offsets(self) -> Train:
        if self.offsets is not None and len(self.offsets) != self.n:
            raise ValueError(f"train.offsets: {len(self.offsets)} values for n = {self.n} "
                             "capsules")
        return self


class Numerics(_Section):
    # the resolution keys a case leaves unset (degree; the device's and duct's mesh sizes)
    # come from the preset (capsort.presets); the defaults below are the standard
    # preset's for a stiff capsule in the device, for sections built on their own
    preset: Literal["draft", "standard", "fine"] = "standard"
    degree: Annotated[int, Field(ge=4, le=64)] = DEGREE["standard"][0]
    # meshed scenes: raise the degree by 4 (up to this) whenever the membrane's nodes
    # are stretched farther apart than 0.9 a; null (or at most degree): fixed
    max_degree: Annotated[int, Field(ge=4, le=64)] | None = None
    upsample: Annotated[int, Field(ge=4, le=128)] | None = None  # de-aliasing degree
    t_end: Positive = 100.0
    # auto: rkc2 where the membrane's stiffness pins bs23's step below the accurate one
    # (capsort.stiffness.choose_time_scheme), else bs23; rk3/rk4 need a fixed dt
    time_scheme: Literal["auto", "bs23", "rkc2", "rk3", "rk4"] = "auto"
    dt: Positive | None = None  # bs23, rkc2: first step; rk3/rk4: the fixed step
    # bs23, rkc2: absolute error per step of the position coefficients (a); None: the
    # scene's default (meshed scenes 2e-4; unbounded 1e-5 of the reference shape's
    # largest coefficient)
    step_tol: Positive | None = None
    # shear: stop once the Taylor D changed less than this over one shear time (t >= 2)
    steady_tol: Positive | None = None
    # restore the volume after every step (a uniform normal displacement); off by default:
    # the velocity keeps it (device trajectories drift 0.15-0.67 %, docs/reproduction.md)
    volume_correction: bool = False
    # GGEM splitting parameter α (1/a): 0 is the split's free-space limit (nothing smoothed
    # onto the mesh, the FE carries only the walls' reflection; not on periodic meshes);
    # "mesh": α h = 1/√2 from the measured edges; None (auto): 0, or "mesh" when periodic
    ggem_alpha: NonNegative | Literal["mesh"] | None = None
    ggem_cutoff: Positive | None = None
    # with α from the mesh: α follows the mesh about the capsule (never sharper than at
    # the obstacle's gap; solvers.ggem.parameters.LocalAlpha)
    ggem_local_alpha: bool = True
    solver: Literal["auto", "minres", "direct"] = "auto"
    # the last-resort barrier: a short-range wall repulsion (strength; 0: off) and its range
    # d0 (a), inside which the near-wall treatment leaves the gap to it; "auto": by the
    # membrane's degree, 0.06 below 16 and 0.03 from 16 (capsort.contact.barrier_range)
    wall_repulsion: NonNegative = 100.0
    wall_repulsion_range: Positive | Literal["auto"] = "auto"
    # with the repulsion, the kinematic limiter of the projected velocity (its pushes'
    # flux returned as a uniform normal velocity elsewhere: it keeps the volume)
    contact_limiter: bool = True
    # near-wall short range (DESIGN §9): a source near a wall takes its whole half-space
    # (Oseen + Blake image) flow; the range in units of the wall's element size (in
    # full up to 2/3 of it)
    wall_images: bool = True
    wall_image_range: Positive = 3.0
    # near-wall quadrature: a source at height h above a wall from a grid of spacing
    # at most this × h
    contact_spacing: Positive = 1.0
    # its finest grid's degree: sources closer than π/(contact_spacing·this) to a
    # wall are served by a grid coarser than their height
    contact_max_degree: Annotated[int, Field(ge=8, le=8192)] = 256
    # meshed scenes: solve the FE wall correction once per time step and hold it
    # across the step's inner stages, except where the capsule is within reach of a
    # wall (the single layer and the wall images stay fresh in every stage)
    multirate: bool = False
    # threads of the spherical-harmonic transforms and the pair loops; "auto": the
    # cores available, capped by OMP_NUM_THREADS (capsort.threads)
    nthreads: Literal["auto"] | Annotated[int, Field(ge=1, le=64)] = "auto"


    def ggem_alpha_for(self, periodic: bool) -> float | str:
        """The splitting parameter a scene uses: a number, or ``"mesh"`` (the edge rule).

        The default is the free-space split (``α = 0``), measured against the edge
        rule (``α h = 1/√2``) on the device: it carries none of the smoothed
        forces' FE error (a force beyond the wall images: 0.06/0.19 % from Blake
        against 0.44/0.83 %; a floppy capsule's volume drift through the diffuser
        3× smaller) at 0.72× the cost of a right-hand side without the wall images
        and 0.78–0.89× with them (``benchmarks/results/free_space_split.md``).  A
        periodic mesh needs the edge rule: its FE would otherwise carry a lattice
        sum of Oseen tensors.
        """
        if self.ggem_alpha is not None:
            return self.ggem_alpha
        return "mesh" if periodic else 0.0

    @property
    def adaptive_step(self) -> bool:
        """Whether the step is error-controlled (``auto``, ``bs23``, ``rkc2``) or fixed."""
        return self.time_scheme in ("auto", "bs23", "rkc2")

    @model_validator(mode="after")
    def _fixed_step(self) -> Numerics:
        if not self.adaptive_step and self.dt is None:
            raise ValueError(f"numerics.dt: required with time_scheme {self.time_scheme!r}")
        return self


class Output(_Section):
    snapshot_every: Positive = 1.0  # flow times between surface snapshots
    checkpoint_every: Positive = 5.0  # flow times between checkpoints
    vtk: bool = True  # write capsule surfaces (.vtu + .pvd) for ParaView
    figures: bool = True
    progress: Literal["auto", "bar", "log", "none"] = "auto"


class Case(_Section):
    """A whole case file.  Build with :func:`load_case`."""

    scene: Scene = Scene()
    capsule: Capsule = Capsule()
    # several capsules (each entry's keys override the capsule section's); or
    # ``train``: copies of ``capsule``
    capsules: Annotated[list[Capsule], Field(min_length=1)] | None = None
    train: Train | None = None
    numerics: Numerics = Numerics()
    output: Output = Output()

    @model_validator(mode="before")
    @classmethod
    def _preset(cls, data: Any) -> Any:
        return apply_preset(_one_capsule_list(data))

    def members(self) -> list[Capsule]:
        """The capsules of the case, in order: ``capsules``, the ``train``, or ``capsule``.

        A train's copies carry their release point: ``center`` where the
        template has one or the scene is unbounded (from the origin), else
        ``x_ini`` and ``h_ini`` (meshed scenes).
        """
        if self.capsules is not None:
            return list(self.capsules)
        if self.train is None:
            return [self.capsule]
        c, tr = self.capsule, self.train
        out = []
        for k in range(tr.n):
            dy = tr.offsets[k] if tr.offsets is not None else 0.0
            if c.center is not None or self.scene.kind in UNBOUNDED:
                x, y, z = c.center if c.center is not None else (0.0, 0.0, 0.0)
                moved = {"center": (x - k * tr.spacing, y + dy, z)}
            else:
                x0 = c.x_ini if c.x_ini is not None else default_release_x(self.scene)
                moved = {"x_ini": x0 - k * tr.spacing, "h_ini": c.h_ini + dy}
            out.append(c.model_copy(update=moved))
        return out

    @model_validator(mode="after")
    def _several(self) -> Case:
        if self.capsules is not None and self.train is not None:
            raise ValueError("train: copies the capsule section; not with a capsules list")
        members = self.members()
        if len(members) > 1:
            key = "train" if self.train is not None else "capsules"
            centres = [np.asarray(release_point(self.scene, c)) for c in members]
            for i in range(len(members)):
                for j in range(i):
                    gap = np.linalg.norm(centres[i] - centres[j])
                    need = bounding_radius(members[i]) + bounding_radius(members[j])
                    if gap <= need:
                        raise ValueError(
                            f"{key}: capsules {j} and {i} overlap (centres {gap:.3g} apart, "
                            f"need more than {need:.3g}; set each capsule's center)")
        return self

    @model_validator(mode="after")
    def _start_inside(self) -> Case:
        s = self.scene
        members = self.members()
        for k, c in enumerate(members):
            self._check_release(c, "capsule" if len(members) == 1 else f"capsules.{k}")
        if s.kind in ("device", "duct") and s.duct_height <= 2 * CAPSULE_RADIUS:
            raise ValueError(
                f"scene.duct_height: {s.duct_height:g} is too low for a capsule of radius 1"
            )
        if self.numerics.ggem_alpha == 0 and s.z_periodic:
            raise ValueError("numerics.ggem_alpha: 0 (the free-space split) needs a mesh "
                             "without periodic faces (scene.z_periodic: true)")
        if self.numerics.wall_images and s.z_periodic:
            # the images' unscreened part (Oseen + Blake) reaches beyond the period
            # copies the short range sums, so the field is not periodic: a force by a
            # side wall near the seam broke translation invariance by 6 % rms (1.4 %
            # without images), and a stiff capsule in the unconfined device's
            # diffuser moved 0.22 U off its streamline (docs/reproduction.md, claim 8)
            raise ValueError("numerics.wall_images: not yet on z-periodic meshes (their "
                             "long-range part is not summed over the period); set "
                             "numerics.wall_images: false for scene.z_periodic: true")
        return self

    def _check_release(self, c: Capsule, key: str) -> None:
        s = self.scene
        if s.kind in ("device", "duct") and c.center is None:
            half = s.duct_width / 2
            if abs(c.h_ini) + CAPSULE_RADIUS >= half:
                raise ValueError(
                    f"{key}.h_ini: {c.h_ini:g} puts the capsule outside the duct or against "
                    f"its wall (need |h_ini| + 1 < duct_width/2 = {half:g})"
                )


def _one_capsule_list(data: Any) -> Any:
    """The ``capsules`` entries completed from the ``capsule`` section (each entry's keys
    override it); a list of one is then the ``capsule`` section itself (one code path)."""
    if not (isinstance(data, dict) and isinstance(data.get("capsules"), list)):
        return data
    data = dict(data)
    template = data.get("capsule", {})
    if isinstance(template, dict):
        data["capsules"] = [{**template, **c} if isinstance(c, dict) else c
                            for c in data["capsules"]]
    if len(data["capsules"]) == 1 and "train" not in data:
        data["capsule"] = data.pop("capsules")[0]
    return data


# ------------------------------------------------------------------------ loading
def load_case(source: str | Path | dict | Case, overrides=()) -> Case:
    """Read and validate a case.

    Parameters
    ----------
    source : path, dict or Case
        A YAML file, an already parsed mapping, or a :class:`Case` (returned
        as a validated copy).
    overrides : sequence of str
        ``key.path=value`` strings applied before validation (the CLI's ``--set``).

    Returns
    -------
    Case

    Raises
    ------
    CaseError
        One line naming the file and the offending key.
    """
    if isinstance(source, Case):
        data, name = source.model_dump(mode="json"), "case"
    elif isinstance(source, dict):
        data, name = source, "case"
    else:
        path = Path(source)
        name = str(path)
        data = read_yaml_file(path, "case file")
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise CaseError(f"{name}: a case file must be a mapping of sections")
        if data.get("scene", {}) and isinstance(data["scene"], dict) and data["scene"].get("file"):
            f = Path(data["scene"]["file"])
            if not f.is_absolute():
                data = copy.deepcopy(data)
                data["scene"]["file"] = str((path.parent / f).resolve())
    data = apply_overrides(data, overrides)
    try:
        return Case.model_validate(data)
    except ValidationError as err:
        raise CaseError(format_validation_error(err, name)) from None
