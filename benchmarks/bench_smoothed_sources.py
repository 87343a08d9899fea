"""Which point forces feed the GGEM global part: accuracy and cost of the choices.

Run from the repository root on a bounded case (one run per variant, in turn)::

    OMP_NUM_THREADS=1 python benchmarks/bench_smoothed_sources.py CASE.yaml [--set k=v ...]

Variants of :class:`capsort.solvers.ggem.SurfaceGGEM` (the physics is the same,
only the quadrature of the membrane traction changes):

``all-2p``
    every GGEM sum from the 2p grid (capsort before 2026-12-12);
``smooth-p`` (the default since 2026-12-25)
    the smoothed body force and its free-space twin from the degree-p grid,
    the wall data from the 2p grid;
``smooth-p+far-p`` (the default from 2026-12-12 to 2026-12-25)
    also the wall data farther than 4 coarse spacings from the membrane from
    the degree-p grid (its error depends on the grid's orientation:
    ``benchmarks/bench_grid_orientation.py``).

Prints one Markdown row per variant: outlet_dy (or the final centroid), its
change from ``all-2p``, right-hand sides, wall time and milliseconds per
right-hand side of each part.  Run on an otherwise idle machine: the variants
run one after the other, so their times are comparable.
"""

from __future__ import annotations

import argparse
import math
import time

from capsort.io.case import load_case
from capsort.scenes.bounded import setup

VARIANTS = {"all-2p": dict(smooth=2, near=math.inf),
            "smooth-p": dict(smooth=1, near=math.inf),
            "smooth-p+far-p": dict(smooth=1, near=4.0)}


def run_variant(case, name: str) -> dict:
    v = VARIANTS[name]
    sim = setup(case, None, "none")
    flow = sim.problem.flow
    flow.smooth_degree = v["smooth"] * case.numerics.degree
    flow.near_wall_spacings = v["near"]
    t0 = time.perf_counter()
    res = sim.run()
    wall = time.perf_counter() - t0
    s = res.summary
    n = max(s["rhs_evaluations"], 1)
    return dict(variant=name, outlet_dy=s["outlet_dy"], end=res.series["centroid"][-1].tolist(),
                status=s["stop_reason"], rhs=n, wall=wall,
                ms={k: 1e3 * t / n for k, t in s["cost_s"].items()})


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    args = ap.parse_args(argv)
    case = load_case(args.case, args.set)
    rows = [run_variant(case, name) for name in args.variants]
    parts = ("assembly", "wall_data", "solve", "evaluate", "global_free", "single_layer")
    print("| variant | stop | outlet_dy | vs all-2p | final centroid | RHS | wall s | ms/RHS | "
          + " | ".join(parts) + " |")
    print("|" + "---|" * (8 + len(parts)))
    ref = rows[0]["outlet_dy"]
    for r in rows:
        dy = r["outlet_dy"]
        rel = "–" if dy is None or ref is None else f"{100 * (dy / ref - 1):+.3f} %"
        cells = [r["variant"], str(r["status"]), "–" if dy is None else f"{dy:.5f}", rel,
                 str([round(c, 4) for c in r["end"]]), str(r["rhs"]), f"{r['wall']:.1f}",
                 f"{1e3 * r['wall'] / r['rhs']:.0f}"]
        cells += [f"{r['ms'].get(k, 0.0):.1f}" for k in parts]
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
