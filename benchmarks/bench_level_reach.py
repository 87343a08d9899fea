"""The near-wall levels' reach: measured on the membrane against the sphere's ``3π/q``.

Run from the repository root on run directories that hold a checkpoint at a
contact state::

    OMP_NUM_THREADS=1 python benchmarks/bench_level_reach.py RUN_DIR [RUN_DIR ...] [--calls 5]

A finer level's nodes are synthesised only as children of the coarser level's
nodes within reach of a wall (:meth:`capsort.solvers.ggem.SurfaceGGEM.contact_sources`).
The reach is the weight's support plus the parent cell's size; since 2026-12-25
the size is measured on the membrane (:func:`capsort.solvers.quadrature_levels.node_spacing`),
before it was ``3π/q``, the unit sphere's spacing with a margin of 3 (reproduced
here by replacing ``node_spacing`` with that constant).  Both must give the same
sources; the table gives the children synthesised per level, the median
right-hand side and its ``near_wall`` part (the variants called in turn), and
the largest difference of the right-hand sides.  Prints a markdown table.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import capsort
import capsort.solvers.ggem.surface as ggem_surface
from capsort.io.checkpoint import read_checkpoint
from capsort.scenes.bounded import setup

MEMBRANE = ggem_surface.node_spacing
CHILDREN = ggem_surface.child_nodes


def sphere_spacing(points, q):
    """The rule before 2026-12-25: ``3π/q`` for every node."""
    return np.full(len(points), 3.0 * np.pi / q)


def measure(run: Path, calls: int) -> dict:
    state = read_checkpoint(run)
    prob = setup(capsort.load_case(run / "case.yaml", ["numerics.nthreads=1"])).problem
    counts: list[int] = []

    def counting(p, q, parents):
        out = CHILDREN(p, q, parents)
        counts.append(len(out))
        return out

    ggem_surface.child_nodes = counting
    rules = {"membrane": MEMBRANE, "3π/q": sphere_spacing}
    rows = {name: [] for name in rules}
    try:
        for _ in range(calls + 1):  # the first round warms up
            for name, rule in rules.items():
                ggem_surface.node_spacing = rule
                counts.clear()
                timings = prob.flow.timings
                for k in timings:
                    timings[k] = 0.0
                t0 = time.perf_counter()
                v = prob.rhs(0.0, state["state"])
                rows[name].append((time.perf_counter() - t0, timings["near_wall"],
                                   list(counts), v))
    finally:
        ggem_surface.node_spacing, ggem_surface.child_nodes = MEMBRANE, CHILDREN
    out = {}
    for name, r in rows.items():
        r = r[1:]
        out[name] = dict(total=float(np.median([x[0] for x in r])),
                         near_wall=float(np.median([x[1] for x in r])), children=r[-1][2],
                         v=r[-1][3])
    a, b = out["membrane"]["v"], out["3π/q"]["v"]
    out["diff"] = float(np.abs(a - b).max() / np.abs(a).max())
    out["t"] = float(state["t"])
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path, nargs="+")
    ap.add_argument("--calls", type=int, default=5)
    a = ap.parse_args(argv)
    print("| state | reach | children per level | s per RHS | near_wall s | max RHS difference |")
    print("|---|---|---|---|---|---|")
    for run in a.runs:
        r = measure(run, a.calls)
        for name in ("3π/q", "membrane"):
            x = r[name]
            print(f"| {run.name} t = {r['t']:.2f} | {name} | "
                  f"{' / '.join(map(str, x['children']))} ({sum(x['children'])}) | "
                  f"{x['total']:.3f} | {x['near_wall']:.3f} | "
                  f"{r['diff']:.1e} |", flush=True)


if __name__ == "__main__":
    main()
