"""Error and cost of the near-wall quadrature against its spacing, at a checkpoint.

Run from the repository root on a run directory whose checkpoint has a capsule
close to a wall (e.g. a device run with ``numerics.wall_images: true`` stopped
while the capsule presses on the obstacle)::

    OMP_NUM_THREADS=1 python benchmarks/bench_contact_spacing.py RUN_DIR
        [--spacings 2 1 0.5] [--reference 0.25] [--reference-degree 640]

For each ``numerics.contact_spacing`` the right-hand side (the rate of the
membrane's position coefficients) is evaluated at the checkpoint and compared
with a reference at a finer spacing and a higher top level (``max_degree``);
the error is the relative 2-norm over all coefficients.  CPU seconds per
right-hand side are the mean of ``--calls`` after one warm-up call.  Writes
``benchmarks/results/contact_spacing.md``.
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


def rate(run: Path, spacing: float, max_degree: int | None, calls: int):
    """(rate of the coefficients, CPU s per right-hand side, finest level, wall gap)."""
    case = capsort.load_case(run / "case.yaml", [f"numerics.contact_spacing={spacing}",
                                                 "numerics.wall_images=true"])
    prob = setup(case).problem
    if max_degree is not None:
        prob.flow.max_degree = int(max_degree)
    state = read_checkpoint(run)["state"]
    r = np.asarray(prob.rhs(0.0, state))
    t0 = time.process_time()
    for _ in range(calls):
        prob.rhs(0.0, state)
    cpu = (time.process_time() - t0) / calls
    gap = float(prob.extra_diagnostics(prob.surface(state)).get("wall_distance", np.nan))
    return r, cpu, prob.flow.fine_degrees[-1] if prob.flow.fine_degrees else None, gap


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--spacings", type=float, nargs="+", default=[2.0, 1.0, 0.5])
    ap.add_argument("--reference", type=float, default=0.25)
    ap.add_argument("--reference-degree", type=int, default=640)
    ap.add_argument("--calls", type=int, default=3)
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
    a = ap.parse_args(argv)
    ref, _, ref_q, gap = rate(a.run, a.reference, a.reference_degree, 1)
    lines = ["# Near-wall quadrature: error and cost against `contact_spacing`", "",
             f"Command: `OMP_NUM_THREADS=1 python benchmarks/bench_contact_spacing.py "
             f"{a.run.name} --reference {a.reference} --reference-degree "
             f"{a.reference_degree}`; state: checkpoint of `{a.run.name}`, smallest "
             f"node–wall gap {gap:.4f}; reference: spacing {a.reference}, finest level "
             f"{ref_q}.  Error: relative 2-norm of the coefficients' rate; CPU s per "
             f"right-hand side (mean of {a.calls}), one thread.", "",
             "| contact_spacing | finest level | error | CPU s per RHS |", "|---|---|---|---|"]
    for s in a.spacings:
        r, cpu, q, _ = rate(a.run, s, None, a.calls)
        err = float(np.linalg.norm(r - ref) / np.linalg.norm(ref))
        lines.append(f"| {s:g} | {q} | {err:.2e} | {cpu:.3f} |")
        print(lines[-1], flush=True)
    a.out.mkdir(parents=True, exist_ok=True)
    write_text(a.out / "contact_spacing.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
