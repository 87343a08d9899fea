"""RKC2's local-error estimate of one step from a run's checkpoint: what limits the step.

Run from the repository root::

    OMP_NUM_THREADS=1 python benchmarks/step_error.py RUN_DIR 0.0025,0.005,0.01,0.02

For each variant of the case (as run; the contact limiter off; the limiter and the
last-resort barrier off) and each step size ``h``: RKC2's stages for the run's
spectral radius, the error norm the controller sees (> 1: rejected), the largest
error of a membrane node and its distance from the walls, and the wall distances
of the nodes that carry the error.  A smooth right-hand side gives an error norm
growing like ``h^3``; a switch in it (a term that turns on at a distance) like ``h``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import capsort
from capsort.io.checkpoint import read_checkpoint
from capsort.scenes.bounded import setup
from capsort.schemes import rkc_stages, rkc_step
from capsort.threads import use_threads

VARIANTS = {"as run": [],
            "no limiter": ["numerics.contact_limiter=false"],
            "no barrier, no limiter": ["numerics.contact_limiter=false",
                                       "numerics.wall_repulsion=0"]}


def step_errors(run: Path, steps) -> list[dict]:
    """Per variant and step size: stages, error norm and where the error sits."""
    ck = read_checkpoint(run)
    y, t = np.asarray(ck["state"]), float(ck["t"])
    rows = []
    for name, sets in VARIANTS.items():
        sim = setup(capsort.load_case(run / "case.yaml", sets))
        prob, stepping = sim.problem, sim.stepping
        use_threads(prob.nthreads)
        scale = stepping.atol + stepping.rtol * np.max(np.abs(y))
        rho = prob.spectral_radius(t, y)
        k1 = prob.rhs(t, y)
        X = prob.surface(y).points()
        d = prob.flow.solver.images.walls.query(X)[0]
        origin = prob.surface(np.zeros_like(y)).points()
        for h in steps:
            s = rkc_stages(h, rho)
            y_new, _ = rkc_step(prob.rhs, t, y, h, k1, s)
            err = (12.0 * (y - y_new) + 6.0 * h * (k1 + prob.rhs(t + h, y_new))) / 15.0
            e = np.linalg.norm(prob.surface(err).points() - origin, axis=1)  # linear in coeffs
            k = int(np.argmax(e))
            rows.append(dict(variant=name, t=t, h=h, stages=s, rho=rho,
                             err_norm=float(np.max(np.abs(err)) / scale), node_err=e[k],
                             node_dist=d[k], min_dist=float(d.min()),
                             carriers=np.sort(d[e > 0.3 * e[k]])[:6]))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("steps", help="step sizes, comma-separated")
    args = ap.parse_args()
    for r in step_errors(args.run, [float(h) for h in args.steps.split(",")]):
        print(f"{r['variant']:24s} t={r['t']:.3f} h={r['h']:.4f} s={r['stages']} "
              f"rho={r['rho']:.0f} err_norm={r['err_norm']:.3g} "
              f"largest node error {r['node_err']:.2e} at {r['node_dist']:.3f} from a wall "
              f"(closest node {r['min_dist']:.3f}); nodes with > 0.3 of it at "
              f"{np.round(r['carriers'], 3).tolist()}", flush=True)


if __name__ == "__main__":
    main()
