"""Tabulate finished device runs: outlet displacement, wall time and per-call cost split.

Run from the repository root on any run directories (``capsort run`` outputs)::

    python benchmarks/device_report.py RUN_DIR [RUN_DIR ...] [--stations 6 8] [--md OUT.md]

For each run it reads ``case.yaml``, ``summary.json`` and ``result.h5`` and prints
one row: resolution (degree, mesh ``h_max/h_min``, measured edge length behind
α), status, ``outlet_dy`` at the case's station and the centroid's ``y`` where it
crosses each ``--stations`` x (linear interpolation of the time series: this is
how moving the outlet station is measured without another run), the closest
approach to a wall, the largest area ratio and the volume drift, wall time,
steps, right-hand sides, seconds per right-hand side, and the split of that cost
(FE solve, smoothed-force assembly, wall data = local velocity at the wall
DOFs, local sum, free-space global sum, singular single layer, undisturbed
flow; the rest of the wall time — membrane forces, transforms, contact
limiter, diagnostics, output — is "other").  A second table gives the largest
energy density and tension at the paper's three stages (``capsort.study.stages``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from capsort.io.case import load_case
from capsort.io.output import read_series
from capsort.study.stages import stage_stations, stage_values, station_crossing_y

SPLIT = (("FE solve", "solve"), ("assembly", "assembly"), ("wall data", "wall_data"),
         ("G_g sum", "global_free"), ("single layer", "single_layer"),
         ("u∞ + u_g at nodes", "evaluate"))


def row(run: Path, stations) -> dict:
    case = load_case(run / "case.yaml")
    s = json.loads((run / "summary.json").read_text())
    series = read_series(run)
    cost = s.get("cost_s", {})
    n = max(int(s.get("rhs_evaluations") or 0), 1)
    loop = s["wall_time_s"]
    split = {name: cost.get(key, 0.0) / loop for name, key in SPLIT}
    split["other"] = max(0.0, 1.0 - sum(split.values()))
    m = case.scene.mesh
    return dict(run=run.name, Ca=case.capsule.Ca, h_ini=case.capsule.h_ini,
                degree=case.numerics.degree, mesh=f"{m.h_max:g}/{m.h_min:g}",
                step_tol=case.numerics.step_tol or 2e-4, inlet=case.scene.inlet_length,
                edge=s.get("ggem_edge_length"), status=s.get("stop_reason"),
                outlet_dy=s.get("outlet_dy"),
                stations={x: station_crossing_y(series["centroid"], x) for x in stations},
                wall_s=loop, steps=s.get("steps"), rhs=n, s_per_rhs=loop / n, split=split,
                volume_restored=s.get("volume_restored"), fe_unknowns=s.get("fe_unknowns"),
                volume_drift=s.get("volume_drift"), closest=s.get("min_wall_distance"),
                area=s.get("max_area_change"), message=s.get("message"),
                stages=stage_values(series, stage_stations(case.scene, s["outlet_station"])))


def fmt(v, spec):
    return "–" if v is None else format(v, spec)


def markdown(rows, stations) -> str:
    head = (["run", "Ca", "h_ini", "p", "mesh", "tol", "inlet", "stop", "outlet_dy"]
            + [f"y(x={x:g})" for x in stations]
            + ["closest", "max A/A0 − 1", "max vol. drift", "wall s", "steps", "RHS", "s/RHS",
               "vol. restored"]
            + [name for name, _ in SPLIT] + ["other"])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [r["run"], f"{r['Ca']:g}", f"{r['h_ini']:g}", str(r["degree"]), r["mesh"],
                 f"{r['step_tol']:g}", f"{r['inlet']:g}", str(r["status"]),
                 fmt(r["outlet_dy"], ".3f")]
        cells += [fmt(r["stations"][x], ".3f") for x in stations]
        cells += [fmt(r["closest"], ".3f"), fmt(r["area"], ".2f"), fmt(r["volume_drift"], ".2%")]
        cells += [f"{r['wall_s']:.0f}", str(r["steps"]), str(r["rhs"]),
                  f"{r['s_per_rhs']:.2f}", fmt(r["volume_restored"], ".3f")]
        cells += [f"{100 * r['split'][name]:.0f}%" for name, _ in SPLIT]
        cells += [f"{100 * r['split']['other']:.0f}%"]
        lines.append("| " + " | ".join(cells) + " |")
    failed = [r for r in rows if r["status"] not in ("outlet", "t_end", "stagnation", "steady")]
    lines += [""] + [f"- {r['run']}: {r['message']}" for r in failed if r["message"]]
    return "\n".join(lines) + "\n"


def stages_markdown(rows) -> str:
    """E_max and τ_max (units Gs) at the stages touching / gap / past, and t there."""
    head = ["run", "Ca", "h_ini", "p", "stage", "t", "x", "y", "E_max", "τ_max", "A/A0 − 1"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        for name, v in r["stages"].items():
            cells = [r["run"], f"{r['Ca']:g}", f"{r['h_ini']:g}", str(r["degree"]), name]
            cells += (["not reached"] + [""] * 5 if v is None else
                      [f"{v['t']:.2f}", f"{v['x']:.2f}", f"{v['y']:.3f}", f"{v['max_energy']:.3g}",
                       f"{v['max_tension']:.3g}", f"{v['area_change']:.3g}"])
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--stations", type=float, nargs="*", default=[6.0, 8.0])
    ap.add_argument("--md", type=Path, help="also write the table to this file")
    args = ap.parse_args(argv)
    rows = [row(r, args.stations) for r in args.runs if (r / "summary.json").exists()]
    text = markdown(rows, args.stations) + "\n" + stages_markdown(rows)
    print(text)
    if args.md:
        args.md.write_text(text)


if __name__ == "__main__":
    main()
