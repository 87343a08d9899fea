"""Near-wall accuracy of the GGEM split: a point force close to a plane wall, three treatments.

Run from the repository root (about 10 minutes on 2 cores)::

    OMP_NUM_THREADS=1 python benchmarks/bench_near_wall.py [--heights 1.5 0.4 0.1 0.05 0.02]

Writes ``benchmarks/results/near_wall.md`` and ``.json``.

Set-up (DESIGN §9): a point force at height ``d`` above the plane ``z = 0`` of
the box [-4, 4]² × [0, 5], mesh refined to ``h_nom = 0.5`` in a ball of radius
2.5 around the source (measured median edge 0.645), ``α = 1/(√2 h)``, cut-off
``3/α``, direct solve, Blake's exact velocity imposed on the far faces, so the
error is the split's alone.  Error: rms over 200 points 0.2–1.0 from the
source laterally at heights ``d/2``, ``d`` and ``2d`` of ``|u − u_Blake|``,
divided by the rms of ``|u_Blake|`` (a velocity that vanishes at the wall, so
the number overstates the damage close to it).  Treatments:

``plain``
    the GGEM split as in Hernández-Ortiz et al. (2007): the FE must cancel the
    local velocity on the wall;
``images``
    for sources within ``3h`` of the wall (in full up to ``2h``), their whole
    half-space (Blake) velocity in the short range, the FE carrying only the
    split fraction of the rest (:meth:`capsort.solvers.ggem.GGEMSolver.short_range`);
``refined``
    the plain split on a mesh refined to ``d/2`` on the wall under the source
    (a ball of radius ``4 d`` around the foot point; ``α`` unchanged): the
    third candidate of DESIGN §9, whose mesh would have to follow the capsule.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from capsort.geometry.builders import cached_mesh
from capsort.geometry.distance import BoundaryDistance, smooth_patches
from capsort.geometry.files import write_text
from capsort.solvers.ggem import GGEMSolver, blake_velocity, default_alpha, median_edge_length
from capsort.solvers.ggem.walls import WallImages
from capsort.solvers.stokes import StokesOperator

LOWER, UPPER = (-4.0, -4.0, 0.0), (4.0, 4.0, 5.0)
H_NOM = 0.5


def box(d: float, refine_wall: bool):
    params = dict(lower=LOWER, upper=UPPER, h=1.0, refine_ball=((0.0, 0.0, 1.0), 2.5, H_NOM))
    if refine_wall:
        params["extra_balls"] = [((0.0, 0.0, 0.0), 4.0 * d, 0.5 * d)]
    return cached_mesh("box", params)


def sample_points(d: float, n: int = 200, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    ang = rng.uniform(0, 2 * np.pi, n)
    rad = rng.uniform(0.2, 1.0, n)
    z = rng.choice([0.5 * d, d, 2.0 * d], n)
    return np.column_stack([rad * np.cos(ang), rad * np.sin(ang), z])


def errors(solver, d: float) -> dict:
    y = np.array([[0.0, 0.0, d]])
    pts = sample_points(d)
    out = {}
    for name, F in (("parallel", [[1.0, 0, 0]]), ("normal", [[0, 0, 1.0]])):
        F = np.asarray(F)
        t0 = time.perf_counter()
        u = solver.velocity(y, F, pts, boundary_velocity=lambda x, F=F: blake_velocity(y, F, x))
        out[f"time_{name}"] = time.perf_counter() - t0
        ref = blake_velocity(y, F, pts)
        err = np.linalg.norm(u - ref, axis=1)
        out[name] = float(np.sqrt(np.mean(err**2) / np.mean(np.sum(ref**2, axis=1))))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--heights", type=float, nargs="+",
                    default=[1.5, 0.8, 0.4, 0.2, 0.1, 0.05, 0.02])
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
    ap.add_argument("--no-refined", action="store_true")
    a = ap.parse_args(argv)
    rows = []
    base = box(1.0, False)
    op = StokesOperator(base, method="direct")
    h = median_edge_length(base.points, base.tets, (0.0, 0.0, 1.0), 2.0)
    alpha = default_alpha(h)
    patches = [BoundaryDistance(base, "wall", triangles=t) for t in smooth_patches(base)]
    images = WallImages(patches, h_max=3.0 * h)
    plain = GGEMSolver(op, alpha, 3.0 / alpha)
    imaged = GGEMSolver(op, alpha, 3.0 / alpha, images=images)
    for d in a.heights:
        row = dict(d=d, h=h, alpha=alpha, fe_unknowns=op.n_u + op.n_p)
        row["plain"] = errors(plain, d)
        row["images"] = errors(imaged, d)
        if not a.no_refined:
            mesh = box(d, True)
            t0 = time.perf_counter()
            op_r = StokesOperator(mesh, method="direct")
            row["refined_setup_s"] = time.perf_counter() - t0
            row["refined_unknowns"] = op_r.n_u + op_r.n_p
            row["refined"] = errors(GGEMSolver(op_r, alpha, 3.0 / alpha), d)
        rows.append(row)
        print(json.dumps(row), flush=True)
    lines = ["# Near-wall GGEM accuracy: point force at height d above a plane wall", "",
             "Command: `OMP_NUM_THREADS=1 python benchmarks/bench_near_wall.py`; "
             f"mesh h = {h:.3f} (measured), α = {alpha:.3f}, cut-off 3/α, "
             f"{op.n_u + op.n_p} FE unknowns.  rms relative error against Blake (%), "
             "force parallel / normal to the wall; time per call (s); the refined mesh's "
             "operator set-up (it would recur whenever the capsule moves).", "",
             "| d | plain ∥ | plain ⊥ | images ∥ | images ⊥ | refined ∥ | refined ⊥ "
             "| refined unknowns | refined setup s | s/call plain | s/call images "
             "| s/call refined |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        ref = r.get("refined", {})

        def pct(v):
            return "–" if v is None else f"{100 * v:.2f}"
        lines.append(
            f"| {r['d']:g} | {pct(r['plain']['parallel'])} | {pct(r['plain']['normal'])} "
            f"| {pct(r['images']['parallel'])} | {pct(r['images']['normal'])} "
            f"| {pct(ref.get('parallel'))} | {pct(ref.get('normal'))} "
            f"| {r.get('refined_unknowns', '–')} | {r.get('refined_setup_s', float('nan')):.0f} "
            f"| {r['plain']['time_normal']:.2f} "
            f"| {r['images']['time_normal']:.2f} "
            f"| {ref.get('time_normal', float('nan')):.2f} |")
    a.out.mkdir(parents=True, exist_ok=True)
    write_text(a.out / "near_wall.md", "\n".join(lines) + "\n")
    write_text(a.out / "near_wall.json", json.dumps(rows, indent=1))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
