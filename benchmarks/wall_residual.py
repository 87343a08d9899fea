"""No-slip residual on the walls near a capsule: how well the FE imposes the wall data.

Run from the repository root on a run directory that holds a checkpoint::

    OMP_NUM_THREADS=1 python benchmarks/wall_residual.py RUN_DIR [--set KEY=VALUE ...]

The FE imposes the wall data exactly at the wall DOFs; between them the velocity on the
wall is the P2 interpolation of the data plus the short range evaluated exactly
(:meth:`capsort.solvers.ggem.SurfaceGGEM.velocity_at`).  Printed: ``|u|`` (``U``; it
should vanish) at points inside the wall triangles (centroids and three points between
the centroid and the edge midpoints), binned by their distance to the membrane nodes.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

import capsort
from capsort.io.checkpoint import read_checkpoint
from capsort.scenes.bounded import setup

BINS = ((0.0, 0.1), (0.1, 0.3), (0.3, 1.0), (1.0, 3.0))


def wall_points(mesh) -> np.ndarray:
    """Points inside every wall triangle: its centroid and three towards its edges."""
    tri, P = mesh.boundaries["wall"], mesh.points
    C = P[tri].mean(axis=1)
    towards = [0.5 * (C + 0.5 * (P[tri[:, i]] + P[tri[:, (i + 1) % 3]])) for i in range(3)]
    return np.vstack([C, *towards])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    a = ap.parse_args(argv)
    prob = setup(capsort.load_case(a.run / "case.yaml", a.overrides)).problem
    surf = prob.surface(read_checkpoint(a.run)["state"])
    traction = prob.traction(surf)
    pts = wall_points(prob.flow.solver.op.domain)
    d = cKDTree(surf.points()).query(pts)[0]
    print("| distance to the membrane | points | rms |u| | max |u| |")
    print("|---|---|---|---|")
    for lo, hi in BINS:
        sel = (d >= lo) & (d < hi)
        if not sel.any():
            continue
        u = np.linalg.norm(prob.flow.velocity_at(surf, traction, pts[sel]), axis=1)
        print(f"| {lo:g}–{hi:g} | {int(sel.sum())} | {np.sqrt(np.mean(u**2)):.4f} | "
              f"{u.max():.4f} |")


if __name__ == "__main__":
    main()
