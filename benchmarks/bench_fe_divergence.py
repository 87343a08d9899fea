"""Volume flux of the FE flow through capsule shapes: Taylor–Hood's weak divergence.

Run from the repository root on a device run directory whose checkpoint holds
snapshots (the capsule shapes along a trajectory past the obstacle)::

    OMP_NUM_THREADS=1 python benchmarks/bench_fe_divergence.py RUN_DIR [--first 4]

Every exact part of the velocity is solenoidal, so the flux ``∮ u·n dA`` of the
undisturbed flow ``u∞`` through a closed capsule surface measures the P2–P1
field's pointwise divergence there (Taylor–Hood is divergence-free only
against P1 pressures).  For each snapshot from ``--first`` on, the flux (by a
degree-30 quadrature of the shape, per flow time, in % of its volume) and the
rms difference of ``u∞`` on the shape from that of a finer mesh (1.2/0.35,
no grad-div), on the run's mesh with grad-div ``γ`` = 0, 1, 10, 100, on the
finer mesh with γ = 10, and on the run's mesh refined within a radius of the
obstacle (``scene.mesh.h_obstacle`` 0.35 and 0.25, γ = 0).  Writes
``benchmarks/results/fe_divergence.md``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from volume_flux import snapshot_states  # benchmarks/ is the script's directory

import capsort
from capsort.geometry.files import write_text
from capsort.geometry.surface import CapsuleSurface, SphericalGrid
from capsort.scenes.bounded import build_mesh
from capsort.solvers.flow import undisturbed_flow
from capsort.solvers.stokes import StokesOperator

FINE = ["scene.mesh.h_max=1.2", "scene.mesh.h_min=0.35"]
BAND = {h: [f"scene.mesh.h_obstacle={h}"] for h in (0.35, 0.25)}
QUADRATURE_DEGREE = 30


def snapshot_surfaces(run: Path, first: int) -> list[CapsuleSurface]:
    """The run's snapshot shapes (degree p) from ``first`` on."""
    p = capsort.load_case(run / "case.yaml").numerics.degree
    return [CapsuleSurface(c, p) for c in snapshot_states(run, SphericalGrid(p))[first:]]


def flow_on_shapes(run: Path, overrides, gamma: float, shapes):
    """``u∞`` at each shape's quadrature nodes and its flux (% of volume per flow time)."""
    case = capsort.load_case(run / "case.yaml", list(overrides))
    t0 = time.perf_counter()
    op = StokesOperator(build_mesh(case), method="direct", grad_div=gamma)
    flow = undisturbed_flow(op, mean_velocity=1.0)
    out = []
    for s in shapes:
        X = s.points()
        u = op.evaluate(flow.u, X)[0]
        wn = s.normal.reshape(3, -1).T * s.weights().ravel()[:, None]
        out.append((u, 100.0 * float(np.sum(u * wn)) / s.volume()))
    return out, time.perf_counter() - t0, op.n_u + op.n_p


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--first", type=int, default=4, help="first snapshot (default 4)")
    a = ap.parse_args(argv)
    surfaces = snapshot_surfaces(a.run, a.first)
    shapes = [s.upsample(QUADRATURE_DEGREE) for s in surfaces]
    centres = [s.centroid() for s in surfaces]
    ref, _, n = flow_on_shapes(a.run, FINE, 0.0, shapes)
    rows = [(f"1.2/0.35 ({n / 1e3:.0f}k)", 0.0, ref, None)]
    for overrides, mesh, gamma in [((), "base", 0.0), ((), "base", 1.0), ((), "base", 10.0),
                                   ((), "base", 100.0), (FINE, "1.2/0.35", 10.0),
                                   (BAND[0.35], "base + h_obstacle 0.35", 0.0),
                                   (BAND[0.25], "base + h_obstacle 0.25", 0.0)]:
        res, _, n = flow_on_shapes(a.run, overrides, gamma, shapes)
        err = [float(np.sqrt(np.mean(np.sum((u - ur) ** 2, 1)) / np.mean(np.sum(ur**2, 1))))
               for (u, _), (ur, _) in zip(res, ref, strict=True)]
        rows.append((f"{mesh} ({n / 1e3:.0f}k)", gamma, res, err))
    where = " · ".join(f"({c[0]:.2f}, {c[1]:.2f})" for c in centres)
    lines = ["# Volume flux of the FE flow through capsule shapes", "",
             f"Command: `OMP_NUM_THREADS=1 python benchmarks/bench_fe_divergence.py {a.run.name}"
             f" --first {a.first}`.  Shapes: the run's snapshots, centroids (x, y) {where}.",
             "Flux of the undisturbed flow u∞ through each shape (degree-30 quadrature), "
             "% of its volume per flow time; and the rms difference of u∞ on the shapes from "
             "the 1.2/0.35 mesh without grad-div (relative, per shape).  Base mesh: the run's; "
             "in brackets the FE unknowns.",
             "", "| mesh | grad-div γ | flux per shape (% / flow time) | rms difference from "
             "1.2/0.35, γ 0 |", "|---|---|---|---|"]
    for mesh, gamma, res, err in rows:
        flux = " ".join(f"{f:+.3f}" for _, f in res)
        diff = "reference" if err is None else " ".join(f"{e:.1e}" for e in err)
        lines.append(f"| {mesh} | {gamma:g} | {flux} | {diff} |")
    text = "\n".join(lines) + "\n"
    out = Path(__file__).resolve().parent / "results" / "fe_divergence.md"
    write_text(out, text)
    print(text)


if __name__ == "__main__":
    main()
