"""Accuracy presets: one name for the resolution that sets a run's error.

``numerics.preset`` (``draft``, ``standard`` -- the default -- or ``fine``)
fills in the resolution keys a case leaves unset; a key the case (or a
``--set``) gives explicitly wins.  What a preset sets, and why only these:

- ``numerics.degree``: the spherical-harmonic degree dominates the error of a
  device run (mesh 1.6/0.5, released at 0.015: the stiff capsule's outlet_dy
  is −3.6 % off the degree limit at degree 10, −1.1 % at 14, −0.17 % at 16, the
  Ca 0.2 capsule's −0.9 % at 14, −0.01 % at 16; the mesh 1.6/0.5 → 1.2/0.35
  moves it −0.13 % and the step tolerance 2e-4 → 1e-4 −0.15 % at degree 10;
  ``benchmarks/results/presets.md``).
- in a device (or a user mesh) the degree is raised to what a soft capsule
  needs to get round the obstacle at all (:data:`DEGREE_FOR_CA`): at degree 10
  a Ca 0.2 capsule released at 0.015 crawls at the sharp rear edge and passes
  at 12; a Ca 0.3 capsule released at 0.1–0.15 fails at 10 and passes at 16.
- ``scene.mesh.h_max`` / ``h_min`` (device and duct): 1.6 / 0.5 in every
  preset, since the mesh's error is a fifth of the degree's at the coarsest
  preset and a finer mesh costs 2–3× per right-hand side.
- ``numerics.step_tol`` (meshed scenes): 1e-3, 2e-4 (the scenes' default), 1e-4.
  Measured at degree 10 on the stiff capsule: outlet_dy 2.292, 2.279, 2.275 at
  1e-3, 2e-4, 1e-4; 1e-3 takes 1.4× fewer right-hand sides, and its +0.6 %
  is small beside draft's degree error.

The errors each preset is known to have are :data:`EXPECTED_ERROR`, measured
by ``benchmarks/bench_trajectory.py`` against a degree-converged reference;
the summary of a run reports them (:func:`expected_error`) where the run used
its preset's resolution.
"""

from __future__ import annotations

import copy
import math

__all__ = ["PRESETS", "DEGREE", "DEGREE_FOR_CA", "MESH", "STEP_TOL", "EXPECTED_ERROR",
           "apply_preset", "preset_resolution", "expected_error"]

PRESETS = ("draft", "standard", "fine")

#: Spherical-harmonic degree of each preset: (meshed scenes, shear).  In shear the
#: steady Taylor D (Ca 0.0375–0.6) is within 0.035 % of degree 16's at degree 8,
#: 0.011 % at 10 and 0.007 % at 12 (``benchmarks/results/presets.md``).
DEGREE = {"draft": (10, 8), "standard": (16, 10), "fine": (18, 12)}

#: The lowest degree with which a capsule of capillary number up to ``Ca`` gets
#: round the device's obstacle within draft's error (``(Ca_max, degree)``, first
#: match; measured at mesh 1.6/0.5: Ca 0.1 passes at 10, Ca 0.2 at 12 but not 10, Ca
#: 0.3 at 16 but not 10 -- docs/reproduction.md).  Ca 0.2 passes at 12 but, with the
#: capsule's grid turned (pole along x), exits 5.3 % low there (0.8925 against
#: 0.9428) and −0.39 % / −0.71 % (both orientations) at 14
#: (benchmarks/results/presets_orientation.md), so 14.  Scenes with walls the capsule
#: can wrap only: the device with an obstacle and user meshes.
DEGREE_FOR_CA = ((0.1, 10), (0.2, 14), (math.inf, 16))

#: Device and duct mesh sizes ``(h_max, h_min)`` of every preset.
MESH = (1.6, 0.5)

#: Step tolerance of each preset in meshed scenes (absolute, on the position
#: coefficients, units ``a``); shear keeps its relative default.
STEP_TOL = {"draft": 1e-3, "standard": 2e-4, "fine": 1e-4}

#: Measured bound on the relative error of each preset's headline number, by scene
#: kind.  Device: the larger over the stiff (Ca 0.05) and the floppy (Ca 0.2) capsule
#: released at 0.015, and over the capsule's grid in two orientations (pole along z and
#: along x: the error depends on where the nodes sit), of |outlet_dy error| against the
#: reference (mesh 1.6/0.5, step_tol 2e-4, the cases' linear law, the barrier's ``auto``
#: range), plus in size the reference's uncertainty and the shifts a finer mesh
#: (1.2/0.35 at degree 16: +0.39 %), a halved step (1e-4 at degree 18: −0.13 %) and
#: the turned grid at degree 20 (+0.04 %) make, each measured on the floppy capsule.
#: Since 2026-12-25 (every wall DOF's data from the 2p grid;
#: benchmarks/results/presets_orientation.md, docs/reproduction.md): references 2.3679 ±
#: 0.004 (stiff, Aitken's Δ² of degrees 14–18) and 0.9428 ± 0.003 (Ca 0.2, degree 20);
#: standard is worst for the floppy capsule turned (−1.01 %) → 1.89 %; draft for the
#: stiff capsule at degree 10 (−2.94 %, turned −0.26 %) → 3.68 % (Ca 0.2 at degree 14:
#: −0.71 % / −0.39 %; at 12, turned −5.34 %, which made it 14); fine (degree 18 at
#: step_tol 1e-4) for the floppy capsule (−0.45 %, turned +0.21 %; the stiff one −0.21 %
#: / −0.06 %) → 1.34 %, mostly the reference's own uncertainty and checks (0.88 % of
#: it).  Shear: the largest |error| of the steady Taylor D over Ca 0.0375, 0.15 and
#: 0.6 against degree 16 (benchmarks/results/presets.md).
EXPECTED_ERROR = {
    "device": {"draft": 0.037, "standard": 0.019, "fine": 0.0135},
    "shear": {"draft": 0.00035, "standard": 0.00011, "fine": 0.00007},
}

_WRAPS = ("device", "mesh")  # scenes where a soft capsule may wrap a sharp wall


def _default(section: str, key: str):
    from .io.case import Capsule, Scene

    model = {"capsule": Capsule, "scene": Scene}[section]
    return model.model_fields[key].default


def preset_resolution(name: str, kind: str, Ca: float, obstacle: bool = True) -> dict:
    """The keys a preset sets for one scene, as a nested case dict.

    Parameters
    ----------
    name : {"draft", "standard", "fine"}
    kind : str
        ``scene.kind``.
    Ca : float
        The capsule's capillary number (raises the degree where the capsule
        can wrap a wall: :data:`DEGREE_FOR_CA`).
    obstacle : bool
        Whether a device has its obstacle (``scene.obstacle.shape != "none"``).

    Returns
    -------
    dict
        ``{"numerics": {"degree": p, "step_tol": …}, "scene": {"mesh": {"h_max": …,
        "h_min": …}}}`` (in shear the degree only; the mesh only for the device and
        the duct).
    """
    meshed, shear = DEGREE[name]
    if kind in ("shear", "free"):  # unbounded: no walls to wrap, no mesh
        return {"numerics": {"degree": shear}}
    degree = meshed
    if kind in _WRAPS and (kind != "device" or obstacle):
        degree = max(degree, next(p for ca_max, p in DEGREE_FOR_CA if Ca <= ca_max))
    keys: dict = {"numerics": {"degree": degree, "step_tol": STEP_TOL[name]}}
    if kind in ("device", "duct"):
        keys["scene"] = {"mesh": {"h_max": MESH[0], "h_min": MESH[1]}}
    return keys


def apply_preset(data: dict) -> dict:
    """Fill the keys ``numerics.preset`` sets into a raw case dict where they are unset.

    A copy is returned; input the schema will reject (an unknown preset, a
    section that is not a mapping, a ``Ca`` that is not a number) is passed on
    untouched so that the schema's one-line error names it.
    """
    if not isinstance(data, dict):
        return data
    sections = {k: data.get(k, {}) for k in ("scene", "capsule", "numerics")}
    if not all(isinstance(s, dict) for s in sections.values()):
        return data
    name = sections["numerics"].get("preset", "standard")
    kind = sections["scene"].get("kind", _default("scene", "kind"))
    Ca = _largest_Ca(data, sections["capsule"])
    obstacle = sections["scene"].get("obstacle", {})
    if name not in PRESETS or not isinstance(Ca, int | float) or not isinstance(obstacle, dict):
        return data
    keys = preset_resolution(name, kind, float(Ca), obstacle.get("shape") != "none")
    out = copy.deepcopy(data)
    _fill(out, keys)
    return out


def _largest_Ca(data: dict, capsule: dict):
    """The largest ``Ca`` of a raw case's capsules (the one that needs the most degree);
    a non-number is passed on for the schema to name."""
    capsules = data.get("capsules")
    sections = capsules if isinstance(capsules, list) and capsules else [capsule]
    values = [c.get("Ca", _default("capsule", "Ca")) if isinstance(c, dict) else None
              for c in sections]
    if not all(isinstance(v, int | float) for v in values):
        return None
    return max(values)


def _fill(node: dict, keys: dict) -> None:
    for key, value in keys.items():
        if isinstance(value, dict):
            child = node.setdefault(key, {})
            if isinstance(child, dict):  # else the schema names the bad section
                _fill(child, value)
        else:
            node.setdefault(key, value)


def expected_error(case) -> dict:
    """The preset and its measured error, for a run's summary.

    Returns
    -------
    dict
        ``preset``; ``expected_error``: the preset's measured relative error of
        the scene's headline number (outlet_dy, or the steady Taylor D in shear),
        or ``None`` where the run's resolution is not its preset's (an explicit
        key overrode it) or the preset was not measured on this scene kind;
        ``resolution_overridden``: the keys that differ from the preset's.
    """
    kind = case.scene.kind
    name = case.numerics.preset
    Ca = max(c.Ca for c in case.members())
    wanted = preset_resolution(name, kind, Ca, case.scene.obstacle.shape != "none")
    used = {"numerics.degree": case.numerics.degree, "numerics.step_tol": case.numerics.step_tol,
            "scene.mesh.h_max": case.scene.mesh.h_max, "scene.mesh.h_min": case.scene.mesh.h_min}
    overridden = [key for key, value in _flatten(wanted).items() if used[key] != value]
    error = EXPECTED_ERROR.get(kind, {}).get(name)
    if len(case.members()) > 1:  # measured on one capsule only
        error = None
    return {"preset": name, "expected_error": None if overridden else error,
            "resolution_overridden": overridden}


def _flatten(keys: dict, prefix: str = "") -> dict:
    """``{"a": {"b": 1}}`` → ``{"a.b": 1}``."""
    flat = {}
    for key, value in keys.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat
