"""Cost of one right-hand side with and without the near-wall images, and where it goes.

Run from the repository root on a run directory that holds a checkpoint (the
capsule state to time, e.g. a device run stopped while the capsule presses on
the obstacle)::

    OMP_NUM_THREADS=1 python benchmarks/bench_rhs_cost.py RUN_DIR [RUN_DIR ...] [--calls 5]
        [--set numerics.wall_image_range=2.0]

Writes ``benchmarks/results/rhs_cost.md`` (``--name``: another file name).  For
each state, the case is set up twice (``numerics.wall_images`` false / true,
nothing else changed), one right-hand side is evaluated to warm up (numba
compilation, caches), then
``--calls`` are timed; the parts are those of
:class:`capsort.solvers.ggem.SurfaceGGEM` (``timings``), the membrane load and
the rest are ``other``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import capsort
from capsort.geometry.files import write_text
from capsort.io.checkpoint import read_checkpoint
from capsort.scenes.bounded import setup

PARTS = ("single_layer", "global_free", "near_wall", "wall_data", "assembly", "solve",
         "evaluate")


def time_rhs(run: Path, images: bool, calls: int, overrides=()) -> dict:
    """Seconds per right-hand side, in total and per part, at the run's checkpoint."""
    case = capsort.load_case(run / "case.yaml",
                             [*overrides, f"numerics.wall_images={str(images).lower()}"])
    sim = setup(case)
    ck = read_checkpoint(run)
    prob = sim.problem
    prob.rhs(0.0, ck["state"])
    timings = prob.flow.timings
    for k in timings:
        timings[k] = 0.0
    t0 = time.perf_counter()
    for _ in range(calls):
        prob.rhs(0.0, ck["state"])
    total = (time.perf_counter() - t0) / calls
    parts = {k: timings[k] / calls for k in PARTS}
    surf = prob.surface(ck["state"])
    gap = float(prob.extra_diagnostics(surf).get("wall_distance", np.nan))
    return dict(t=float(ck["t"]), gap=gap, total=total, parts=parts,
                other=total - sum(parts.values()))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path, nargs="+")
    ap.add_argument("--calls", type=int, default=5)
    ap.add_argument("--set", dest="overrides", action="append", default=[],
                    metavar="KEY.PATH=VALUE", help="case override for both timings")
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
    ap.add_argument("--name", default="rhs_cost", help="the table's file name (without .md)")
    a = ap.parse_args(argv)
    head = "| state | wall gap | images | s per RHS | " + " | ".join(PARTS) + " | other |"
    lines = ["# Cost of a right-hand side with and without the near-wall images", "",
             f"Command: `OMP_NUM_THREADS=1 python benchmarks/bench_rhs_cost.py RUN_DIR ... "
             f"--calls {a.calls}{''.join(' --set ' + o for o in a.overrides)}`; "
             f"seconds per right-hand side (mean of {a.calls}), one thread.", "", head,
             "|" + "---|" * (head.count("|") - 1)]
    for run in a.runs:
        rows = {images: time_rhs(run, images, a.calls, a.overrides) for images in (False, True)}
        for images, r in rows.items():
            cells = " | ".join(f"{r['parts'][k]:.3f}" for k in PARTS)
            lines.append(f"| {run.name} t = {r['t']:.2f} | {r['gap']:.3f} | "
                         f"{'on' if images else 'off'} | {r['total']:.3f} | {cells} "
                         f"| {r['other']:.3f} |")
        ratio = rows[True]["total"] / rows[False]["total"]
        lines.append(f"| | | on / off | {ratio:.2f} |" + " |" * (len(PARTS) + 1))
        print("\n".join(lines[-3:]), flush=True)
    a.out.mkdir(parents=True, exist_ok=True)
    write_text(a.out / f"{a.name}.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
