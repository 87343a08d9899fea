"""Benchmark: does one right-hand side depend on how the capsule's grid is oriented?

Run from the repository root::

    OMP_NUM_THREADS=1 python benchmarks/bench_grid_orientation.py [GAP]

The same deformed capsule (the reference sphere stretched by diag(0.8, 1.25, 1.0), its
front ``GAP`` (default 0.06) from the obstacle's apex of the paper's device, Ca 0.2,
degree 16) is set up twice: with the parametrisation's pole along z (capsort's sphere)
and along x (``shape: oblate, aspect_ratio: 1, axis: [1, 0, 0]``).  The material
points, the deformation and so the exact velocity are the same; what differs is only
where the grids' nodes sit.  For each variant of the wall treatment the script prints
the area-weighted mean of each velocity part (``u_fe``, the FE field with the
background; ``u_img``, the wall images at the nodes) for pole z and the difference
pole x − pole z, and the seconds the wall data took.  The variants: as configured
(every wall DOF from the 2p quadrature, the default since 2026-12-25); without the
wall images; the wall DOFs beyond 4 coarse spacings from the membrane from the
degree-p grid (``near_wall_spacings = 4``, the default before); the same on degree 24
(``smooth_degree = 24``).
Results: docs/reproduction.md, "The wall data's coarse quadrature".
"""

from __future__ import annotations

import sys

import numpy as np
from bench_trajectory import TURNED

import capsort
from capsort.geometry.surface import CapsuleSurface
from capsort.scenes.bounded import setup
from capsort.threads import use_threads

CASE = "cases/zhu2014/stiff_Ca0.05_h0.015.yaml"
POLES = {"z": [], "x": TURNED}
VARIANTS = {"as configured": ([], {}),
            "no wall images": (["numerics.wall_images=false"], {}),
            "far wall data on degree p": ([], {"near_wall_spacings": 4.0}),
            "far wall data on degree 24": ([], {"near_wall_spacings": 4.0, "smooth_degree": 24})}
STRETCH = np.diag([0.8, 1.25, 1.0])


def mean_parts(gap: float, sets: list[str], flow_attrs: dict) -> dict:
    """Area-weighted mean of each velocity part, per pole."""
    out = {}
    for pole, pole_sets in POLES.items():
        case = capsort.load_case(CASE, ["capsule.Ca=0.2", "numerics.nthreads=1",
                                        *pole_sets, *sets])
        prob = setup(case).problem
        use_threads(1)
        for name, value in flow_attrs.items():
            setattr(prob.flow, name, value)
        ref = prob.reference
        X = ref.grid.reshape(3, -1) - np.asarray(ref.centroid())[:, None]
        center = np.array([-2.0 - gap - STRETCH[0, 0], 0.3, 0.1])
        X = center[:, None] + STRETCH @ X
        surf = prob.surface(CapsuleSurface.from_grid(X.reshape(ref.grid.shape), ref.p).coeffs)
        prob.flow.parts(surf, prob.traction(surf))  # compiles and warms up: not timed
        before = prob.flow.timings["wall_data"]
        parts, _ = prob.flow.parts(surf, prob.traction(surf))
        w = surf.weights().reshape(-1)
        out[pole] = {k: (w[:, None] * v).sum(0) / w.sum() for k, v in parts.items()
                     if k in ("u_fe", "u_img")}
        out[pole]["wall data s"] = prob.flow.timings["wall_data"] - before
    return out


def main() -> None:
    gap = float(sys.argv[1]) if len(sys.argv) > 1 else 0.06
    print(f"gap {gap}: mean velocity parts, pole z, and pole x − pole z")
    for name, (sets, attrs) in VARIANTS.items():
        res = mean_parts(gap, sets, attrs)
        for part in ("u_fe", "u_img"):
            z, x = res["z"][part], res["x"][part]
            print(f"{name:32s} {part:6s} z {np.round(z, 6)}  x − z {np.round(x - z, 6)}",
                  flush=True)
        print(f"{name:32s} wall data {res['z']['wall data s']:.3f} s a call (pole z)",
              flush=True)


if __name__ == "__main__":
    main()
