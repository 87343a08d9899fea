"""One right-hand side on one and on two threads, and where its time goes.

Run from the repository root on run directories that hold a checkpoint (a
capsule state to time), e.g. the stiff capsule pressed on the obstacle::

    capsort run cases/zhu2014/stiff_Ca0.05_h0.015.yaml -o runs/contact/stiff_t85 \\
        --set numerics.t_end=8.5
    python benchmarks/bench_threads.py runs/contact/stiff_t85 [--calls 11] [--threads 1 2]

Writes ``benchmarks/results/threads.md``: for each thread count
(``numerics.nthreads``: ducc0's transforms and the compiled pair loops; MKL's
PARDISO keeps its own threads, OpenBLAS one, see :mod:`capsort.threads`) the
median of ``--calls`` right-hand sides, the counts called in turn, and its parts
(:class:`capsort.solvers.ggem.SurfaceGGEM` ``timings``; "other" is the membrane
load and the rest).  Run it on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import os
import platform
from pathlib import Path

from bench_rhs_cost import part_cells, table_head, time_variants

from capsort.geometry.files import write_text


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path, nargs="+")
    ap.add_argument("--calls", type=int, default=11)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
    a = ap.parse_args(argv)
    variants = {n: [f"numerics.nthreads={n}"] for n in a.threads}
    lines = ["# One right-hand side on one and two threads", "",
             f"Command: `python benchmarks/bench_threads.py "
             f"{' '.join(str(r) for r in a.runs)} --calls {a.calls}`; median of {a.calls} "
             f"calls; machine: {platform.machine()}, {platform.processor() or 'cpu'}, "
             f"{len(os.sched_getaffinity(0))} cores.", "",
             *table_head("state | wall gap | threads")]
    for run in a.runs:
        rows = time_variants(run, variants, a.calls)
        base = rows[a.threads[0]]["total"]
        for n, r in rows.items():
            lines.append(f"| {run.name} t = {r['t']:.2f} | {r['gap']:.3f} | {n} | "
                         f"{r['total']:.4f} ({base / r['total']:.2f}× faster) | "
                         f"{part_cells(r, '.4f')} |")
    a.out.mkdir(parents=True, exist_ok=True)
    write_text(a.out / "threads.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
