"""Rigid-limit capsule driven toward and along a plane wall, against the exact mobilities.

Run from the repository root (one row per gap and direction; minutes each)::

    OMP_NUM_THREADS=1 python benchmarks/bench_wall_mobility.py [--gaps 1 0.5 0.2 0.1 0.05]
        [--directions normal parallel] [--degree 12] [--images on|off]

Writes ``benchmarks/results/wall_mobility.md`` and ``.json``.

A capsule (Ca small, Cb = 0, a sphere at rest) is released with its centre
``1 + δ`` above the bottom of a closed box (``scene.kind: mesh``, every face a
wall: ``[-200, 200]² × [0, 400]``, element size 0.5 within 3 of the capsule,
growing at 0.3 per unit length to 40) and driven by ``capsule.body_force`` of
unit size (a free rigid sphere would move at 1), normal to the wall or
parallel to it.  The membrane
stiffens within a few ``Ca`` flow times; after that the capsule moves like a
rigid sphere, and its centroid velocity (the ``velocity`` row at the end of a
run of 0.06–0.12 flow times) is compared with the exact mobility at the
*current* gap (it closes during the normal approach): Brenner (1961) normal,
Goldman, Cox & Brenner (1967) / O'Neill (1964) torque-free parallel, both from
:mod:`capsort.solvers.sphere_wall`.

The capsule must be stiff enough for its lubrication film not to deform:
the normal approach at δ = 0.1 and p = 12 came out 61 % too fast at
Ca = 0.005, 8 % at Ca = 0.001 (box 40 a wide), +2.46 % at 2e-4 and +1.98 %
at 1e-4 (this box; elastohydrodynamic flattening, ``∝ Ca``: the rigid limit
extrapolates to +1.5 %), so the normal rows run at ``Ca = min(1e-3, 1e-3 δ)``
and the parallel ones, insensitive to it, at 1e-3.  The box walls
are 200 radii away: by the method of reflections each changes the
resistance by ~(9/16 to 9/8)·a/L, 0.3–0.6 % in all (in a first box of
40 × 40 × 24 a capsule driven at its centre moved 13 % slower than in free
space: a closed container's return flow, hence the box of 400).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

import capsort
from capsort.geometry.box import build_box
from capsort.geometry.files import write_text
from capsort.scenes.bounded import setup
from capsort.solvers.sphere_wall import normal_resistance, parallel_mobility_torque_free

BOX = ((-200.0, -200.0, 0.0), (200.0, 200.0, 400.0))


def box_file(directory: Path) -> Path:
    """The closed box as a gmsh file (built once)."""
    path = directory / "wall_box_200_400.msh"
    if not path.exists():
        directory.mkdir(parents=True, exist_ok=True)
        build_box(*BOX, h=40.0, refine_ball=((0.0, 0.0, 1.5), 3.0, 0.5), write_msh=path)
    return path


def case(msh: Path, gap: float, direction: str, degree: int, Ca: float, t_end: float,
         images: bool, center=None) -> capsort.Case:
    force = [0.0, 0.0, -1.0] if direction == "normal" else [1.0, 0.0, 0.0]
    return capsort.load_case({
        "scene": {"kind": "mesh", "file": str(msh)},
        "capsule": {"Ca": Ca, "Cb": 0.0, "center": center or [0.0, 0.0, 1.0 + gap],
                    "body_force": force},
        "numerics": {"degree": degree, "t_end": t_end, "time_scheme": "rkc2",
                     "wall_images": images, "wall_repulsion": 0.0,
                     "volume_correction": False, "step_tol": 1e-4},
        "output": {"progress": "none", "vtk": False, "figures": False}})


def measure(c: capsort.Case, direction: str) -> dict:
    t0 = time.perf_counter()
    res = setup(c).run()
    s = res.series
    g = float(s["centroid"][-1, 2] - 1.0)
    v = s["velocity"][-1]
    if direction == "normal":
        u, exact = float(-v[2]), float(1.0 / normal_resistance(g))
    else:
        u, exact = float(v[0]), float(parallel_mobility_torque_free(g)[0])
    return dict(gap_end=g, velocity=u, exact=exact, ratio=u / exact,
                t_end=float(s["t"][-1]), status=res.summary["status"],
                rhs=res.summary["rhs_evaluations"], wall_s=time.perf_counter() - t0)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gaps", type=float, nargs="+", default=[1.0, 0.5, 0.2, 0.1, 0.05])
    ap.add_argument("--directions", nargs="+", default=["parallel", "normal"])
    ap.add_argument("--degree", type=int, default=12)
    ap.add_argument("--images", choices=["on", "off"], default="on")
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
    ap.add_argument("--cache", type=Path, default=Path(os.environ.get("TMPDIR", "/tmp")))
    a = ap.parse_args(argv)
    msh = box_file(a.cache)
    images = a.images == "on"
    rows = []
    for direction in a.directions:
        for gap in a.gaps:
            Ca = 1e-3 if direction == "parallel" else min(1e-3, 1e-3 * gap)
            t_end = 0.12 if direction == "normal" else 0.06
            row = measure(case(msh, gap, direction, a.degree, Ca, t_end, images), direction)
            row.update(gap=gap, direction=direction, Ca=Ca)
            rows.append(row)
            print(json.dumps(row), flush=True)
    lines = ["# Rigid-limit capsule near a plane wall: velocity against the exact mobility", "",
             f"Command: `OMP_NUM_THREADS=1 python benchmarks/bench_wall_mobility.py "
             f"--degree {a.degree} --images {a.images}`; closed box {BOX}, mesh 0.5 near "
             "the capsule; RKC2, step_tol 1e-4.  `ratio` = velocity / exact at the gap "
             "reached (Brenner 1961 normal; Goldman, Cox & Brenner 1967 torque-free "
             "parallel); the far walls (200 away) change the resistance by ~0.3–0.6 %.",
             "",
             "| direction | gap released | gap at the end | Ca | velocity | exact | ratio − 1 "
             "| RHS | wall s |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        gap = "–" if r["gap"] is None else f"{r['gap']:g}"
        lines.append(f"| {r['direction']} | {gap} | {r['gap_end']:.4f} | {r['Ca']:g} "
                     f"| {r['velocity']:.5f} | {r['exact']:.5f} | {100 * (r['ratio'] - 1):+.2f} % "
                     f"| {r['rhs']} | {r['wall_s']:.0f} |")
    a.out.mkdir(parents=True, exist_ok=True)
    stem = "wall_mobility" if images else "wall_mobility_plain"
    write_text(a.out / f"{stem}.md", "\n".join(lines) + "\n")
    write_text(a.out / f"{stem}.json", json.dumps(rows, indent=1))
    print("\n".join(lines))


if __name__ == "__main__":
    np.set_printoptions(precision=5)
    main()
