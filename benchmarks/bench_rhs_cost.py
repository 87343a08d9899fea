"""Cost of one right-hand side with and without the near-wall images, and where it goes.

Run from the repository root on run directories that hold a checkpoint (the
capsule states to time, e.g. a device run stopped while the capsule presses on
the obstacle)::

    OMP_NUM_THREADS=1 python benchmarks/bench_rhs_cost.py RUN_DIR [RUN_DIR ...] [--calls 9]
        [--alpha mesh 0] [--set numerics.wall_image_range=2.0] [--name rhs_cost]
        [--snapshot T]

``--snapshot T``: the state of each run's snapshot nearest ``T`` instead of its
checkpoint's (a finished run's contact states).

Writes ``benchmarks/results/rhs_cost.md`` (``--name``: another file name).  For
each state the case is set up once per variant — ``numerics.wall_images``
false / true for each ``numerics.ggem_alpha`` of ``--alpha``, nothing else
changed — and one right-hand side of each is evaluated to warm up (numba
compilation, caches).  Then the variants are called in turn, ``--calls``
rounds, so that all of them see the same load of a shared machine, and each
variant's median call is reported with its parts (those of
:class:`capsort.solvers.ggem.SurfaceGGEM`, ``timings``; the membrane load and
the rest are ``other``).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import capsort
from capsort.geometry.files import write_text
from capsort.io.checkpoint import read_checkpoint
from capsort.io.output import read_snapshots
from capsort.io.snapshots import snapshot_coefficients
from capsort.scenes.bounded import setup
from capsort.threads import use_threads

PARTS = ("single_layer", "global_free", "near_wall", "wall_data", "assembly", "solve",
         "evaluate")


def snapshot_state(run: Path, t: float, grid) -> dict:
    """``{"t", "state"}`` of the run's snapshot nearest ``t`` (as a checkpoint gives them),
    its shape coefficients on the problem's ``grid``."""
    snaps = read_snapshots(run)
    k = int(np.argmin([abs(float(snap["t"]) - t) for snap in snaps]))
    return {"t": float(snaps[k]["t"]), "state": snapshot_coefficients(snaps[k]["points"], grid)}


def time_variants(run: Path, variants: dict, calls: int, snapshot: float | None = None) -> dict:
    """Per variant (name -> overrides): the median right-hand side and its parts (s)."""
    problems = {name: setup(capsort.load_case(run / "case.yaml", sets)).problem
                for name, sets in variants.items()}
    state = (read_checkpoint(run) if snapshot is None
             else snapshot_state(run, snapshot, next(iter(problems.values())).grid))
    rows = {name: [] for name in problems}
    for prob in problems.values():
        prob.rhs(0.0, state["state"])
    for _ in range(calls):
        for name, prob in problems.items():
            use_threads(prob.nthreads)  # process-wide: each variant's own count
            timings = prob.flow.timings
            for k in timings:
                timings[k] = 0.0
            t0 = time.perf_counter()
            prob.rhs(0.0, state["state"])
            rows[name].append((time.perf_counter() - t0, dict(timings)))
    out = {}
    for name, prob in problems.items():
        total, median = sorted(rows[name], key=lambda r: r[0])[len(rows[name]) // 2]
        parts = {k: median[k] for k in PARTS}
        surf = prob.surface(state["state"])
        gap = float(prob.extra_diagnostics(surf).get("wall_distance", np.nan))
        out[name] = dict(t=float(state["t"]), gap=gap, total=total, parts=parts,
                         other=total - sum(parts.values()))
    return out


def table_head(lead: str) -> list[str]:
    """The markdown head of a parts table: ``lead`` columns, then the total and the parts."""
    head = f"| {lead} | s per RHS | " + " | ".join(PARTS) + " | other |"
    return [head, "|" + "---|" * (head.count("|") - 1)]


def part_cells(r: dict, spec: str = ".3f") -> str:
    """The parts and "other" of a :func:`time_variants` row, as table cells."""
    return " | ".join(f"{r['parts'][k]:{spec}}" for k in PARTS) + f" | {r['other']:{spec}}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path, nargs="+")
    ap.add_argument("--calls", type=int, default=9)
    ap.add_argument("--alpha", nargs="+", default=["mesh", "0"],
                    help="numerics.ggem_alpha values to compare")
    ap.add_argument("--set", dest="overrides", action="append", default=[],
                    metavar="KEY.PATH=VALUE", help="case override for every variant")
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
    ap.add_argument("--name", default="rhs_cost", help="the table's file name (without .md)")
    ap.add_argument("--snapshot", type=float, metavar="T",
                    help="the state of the snapshot nearest T, not the checkpoint's")
    a = ap.parse_args(argv)
    variants = {(alpha, images): [*a.overrides, f"numerics.ggem_alpha={alpha}",
                                  f"numerics.wall_images={str(images).lower()}"]
                for alpha in a.alpha for images in (False, True)}
    lines = ["# Cost of a right-hand side with and without the near-wall images", "",
             f"Command: `OMP_NUM_THREADS=1 python benchmarks/bench_rhs_cost.py RUN_DIR ... "
             f"--calls {a.calls} --alpha {' '.join(a.alpha)}"
             f"{''.join(' --set ' + o for o in a.overrides)}"
             f"{f' --snapshot {a.snapshot:g}' if a.snapshot is not None else ''}`; "
             f"seconds per right-hand side (the median of {a.calls} calls, the variants "
             "called in turn), one thread.", "",
             *table_head("state | wall gap | α | images")]
    for run in a.runs:
        rows = time_variants(run, variants, a.calls, a.snapshot)
        base = rows[(a.alpha[0], False)]["total"]
        for (alpha, images), r in rows.items():
            lines.append(f"| {run.name} t = {r['t']:.2f} | {r['gap']:.3f} | {alpha} | "
                         f"{'on' if images else 'off'} | {r['total']:.3f} "
                         f"({r['total'] / base:.2f}×) | {part_cells(r)} |")
        print("\n".join(lines[-len(rows):]), flush=True)
    lines += ["", f"(×: against α {a.alpha[0]} without images at the same state.)"]
    a.out.mkdir(parents=True, exist_ok=True)
    write_text(a.out / f"{a.name}.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
