"""Which part of the velocity changes a capsule's volume: the flux of each part through it.

Run from the repository root on a run directory that holds a checkpoint::

    OMP_NUM_THREADS=1 python benchmarks/volume_flux.py RUN_DIR [--set KEY.PATH=VALUE ...]

The capsule's volume changes at the rate ``∮ u·n dA``; every part of the exact
velocity is solenoidal, so each part's flux (by the capsule's own quadrature)
is a discretisation error: the undisturbed FE flow ``u∞`` and the FE
correction ``u_g`` (Taylor–Hood is divergence-free only weakly), the singular
single layer ``u_sl`` (its quadrature), the free-space global part ``u_gf``
and the wall images ``u_img``.  ``u = u∞ + u_sl − u_gf + u_g + u_img``; the
traction already carries ``1/Ca``.  Printed: each flux and the total, in
volume per flow time (the capsule's volume for scale).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import capsort
from capsort.io.checkpoint import read_checkpoint
from capsort.scenes.bounded import setup
from capsort.solvers.ggem.kernels import global_free_velocity


def part_fluxes(run: Path, overrides=()) -> dict:
    """Flux of each velocity part through the capsule at the run's checkpoint."""
    case = capsort.load_case(run / "case.yaml", list(overrides))
    sim = setup(case)
    ck = read_checkpoint(run)
    prob = sim.problem
    surf = prob.surface(ck["state"])
    flow, solver = prob.flow, prob.flow.solver
    f = prob.traction(surf)
    X = surf.points()
    wn = surf.normal.reshape(3, -1).T * surf.weights().ravel()[:, None]

    def flux(u):
        return float(np.sum(u * wn))

    near = flow.sources(surf, f, flow.source_degree)
    smooth = flow.sources(surf, f, flow.smooth_degree)
    fine = flow.contact_sources(surf, f, near) if near.planes is not None else None
    dirichlet = solver.wall_data(near, coarse=smooth,
                                 near=flow.near_wall_spacings * np.pi / flow.smooth_degree,
                                 fine=fine, blend=flow.blend)
    sol = solver.solve(solver.body_force(smooth), dirichlet)
    parts = {
        "u_inf": solver.op.evaluate(flow.background, X)[0],
        "u_sl": flow.sl.on_surface(surf, f).reshape(3, -1).T,
        "-u_gf": -global_free_velocity(smooth.points, solver.split_forces(smooth)[0], X,
                                       solver.alpha),
        "u_g": solver.op.evaluate(sol.u, X)[0],
        "u_img": (flow._images_at_nodes(near, fine, X) if near.planes is not None
                  else np.zeros_like(X)),
    }
    out = {k: flux(v) for k, v in parts.items()}
    out["total"] = sum(out.values())
    out.update(t=float(ck["t"]), volume=float(surf.volume()))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    a = ap.parse_args(argv)
    r = part_fluxes(a.run, a.overrides)
    print(f"t = {r['t']:.3f}, volume {r['volume']:.4f}; flux (volume per flow time):")
    for k in ("u_inf", "u_sl", "-u_gf", "u_g", "u_img", "total"):
        print(f"  {k:6s} {r[k]:+.4e}  ({100 * r[k] / r['volume']:+.2f} % per flow time)")


if __name__ == "__main__":
    main()
