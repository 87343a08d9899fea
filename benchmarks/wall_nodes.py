"""The velocity of the membrane nodes nearest a wall, part by part, at a run's checkpoint.

Run from the repository root on a run directory that holds a checkpoint::

    OMP_NUM_THREADS=1 python benchmarks/wall_nodes.py RUN_DIR [--at-x X] [--nodes N] [--set K=V]

For the ``N`` nodes nearest a wall: the gap, the position and the component
along the nearest wall's normal (positive: away from the wall, in ``U``) of
each part of ``u = u∞ + u_g + u_sl − u_gf + u_img``
(:meth:`capsort.solvers.ggem.SurfaceGGEM.parts`), then the total's normal
and tangential parts; ``--at-x``: at the run's snapshot whose centroid is
nearest to ``x = X`` instead.  What it is for: telling, where a run stops at a wall,
whether the hydrodynamics drives a node into the wall or holds it off.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from volume_flux import snapshot_states, velocity_parts

import capsort
from capsort.geometry.distance import BoundaryDistance
from capsort.io.checkpoint import read_checkpoint
from capsort.scenes.bounded import setup

PARTS = ("u_inf", "u_g", "u_sl", "-u_gf", "u_img")


def node_parts(sim, state) -> tuple[dict, np.ndarray, np.ndarray, np.ndarray]:
    """``(parts, X, gap, normal)`` at every node of the capsule of coefficients ``state``."""
    parts, surf = velocity_parts(sim, state)
    X = surf.points()
    gap, normal = BoundaryDistance(sim.problem.flow.solver.op.domain, "wall").query(X)
    return parts, X, gap, normal


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--nodes", type=int, default=10)
    ap.add_argument("--at-x", type=float, default=None)
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    a = ap.parse_args(argv)
    sim = setup(capsort.load_case(a.run / "case.yaml", a.overrides))
    if a.at_x is None:
        ck = read_checkpoint(a.run)
        state, where = ck["state"], f"t = {ck['t']:.4f}"
    else:
        prob = sim.problem
        state = min(snapshot_states(a.run, prob.grid),
                    key=lambda s: abs(prob.centroid(s)[0] - a.at_x))
        where = f"snapshot at x = {prob.centroid(state)[0]:.3f}"
    parts, X, gap, normal = node_parts(sim, state)
    total = sum(parts.values())
    shown = np.argsort(gap)[:a.nodes]
    leak = wall_leak(sim, state, X[shown], gap[shown], normal[shown])
    print(f"{where}, alpha = {sim.problem.flow.solver.alpha:.3f}; "
          "normal components (U), positive away from the wall; leak: the velocity on "
          "the wall at the node's foot (no-slip: 0)")
    print("| node | gap | x | y | z | " + " | ".join(PARTS)
          + " | total | tangential | leak normal | leak tangential |")
    print("|---" * (len(PARTS) + 9) + "|")
    for i, k in enumerate(shown):
        n = normal[k]
        un = float(total[k] @ n)
        ln = float(leak[i] @ n)
        print(f"| {k} | {gap[k]:.4f} | {X[k, 0]:.3f} | {X[k, 1]:.3f} | {X[k, 2]:.3f} | "
              + " | ".join(f"{float(parts[p][k] @ n):+.3f}" for p in PARTS)
              + f" | {un:+.3f} | {np.linalg.norm(total[k] - un * n):.3f}"
              + f" | {ln:+.3f} | {np.linalg.norm(leak[i] - ln * n):.3f} |")


def wall_leak(sim, state, X, gap, normal) -> np.ndarray:
    """The velocity ``(m, 3)`` on the wall at the feet of the nodes ``X`` (1e-6 a inside the
    fluid): what the no-slip condition makes zero, and the FE's interpolation of its wall
    data between DOFs does not."""
    prob = sim.problem
    surf = prob.surface(state)
    foot = X - (gap - 1e-6)[:, None] * normal
    return prob.flow.velocity_at(surf, prob.traction(surf), foot)


if __name__ == "__main__":
    main()
