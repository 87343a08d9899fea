"""Device trajectories at coarse resolution: a floppy and a stiff capsule past the obstacle.

Run from the repository root (one run at a time; each is minutes to tens of minutes)::

    OMP_NUM_THREADS=1 python benchmarks/bench_device.py CASE.yaml [--ca 0.05 0.3] [--h 0.3 0.015]

``CASE.yaml`` is a device case (e.g. mesh ``h_max 1.6, h_min 0.5``, degree 8,
``t_end 40``).  Every (Ca, h_ini) pair is run with ``capsort run CASE -o
benchmarks/runs/device_Ca{Ca}_h{h} --set capsule.Ca=.. --set capsule.h_ini=..``
and the table ``benchmarks/results/device.md`` / ``device.json`` lists the
status, the outlet displacement ``outlet_dy`` (centroid y at the outlet station
x = 8), the wall time, the smallest membrane-wall gap (the contact limiter
holds it at ``>= wall_repulsion_range / 2``), the largest tension and the
volume drift, with the command that made each row.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

KEYS = ("status", "stop_reason", "outlet_dy", "wall_time_s", "min_wall_distance",
        "max_tension", "volume_drift", "steps")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case")
    ap.add_argument("--ca", type=float, nargs="+", default=[0.05, 0.3])
    ap.add_argument("--h", type=float, nargs="+", default=[0.3, 0.015])
    ap.add_argument("--set", action="append", default=[], help="extra --set key=value")
    args = ap.parse_args(argv)
    root = Path(__file__).resolve().parent
    rows = []
    for h in args.h:
        for ca in args.ca:
            out = root / "runs" / f"device_Ca{ca:g}_h{h:g}"
            cmd = ["capsort", "run", args.case, "-o", str(out), "--set", f"capsule.Ca={ca}",
                   "--set", f"capsule.h_ini={h}", "--set", "output.vtk=false",
                   "--set", "output.figures=false"]
            for s in args.set:
                cmd += ["--set", s]
            subprocess.run(cmd, check=False)
            s = json.loads((out / "summary.json").read_text())
            rows.append(dict(Ca=ca, h_ini=h, command=" ".join(cmd),
                             **{k: s.get(k) for k in KEYS}))
    res = root / "results"
    res.mkdir(exist_ok=True)
    (res / "device.json").write_text(json.dumps(rows, indent=2))
    lines = ["| Ca | h_ini | status | outlet_dy | wall s | min gap | max tension | vol drift |",
             "|---|---|---|---|---|---|---|---|"]
    def f(v, fmt):
        return "–" if v is None else format(v, fmt)

    for r in rows:
        lines.append(f"| {r['Ca']:g} | {r['h_ini']:g} | {r['stop_reason']} | "
                     f"{f(r['outlet_dy'], '.3f')} | {f(r['wall_time_s'], '.0f')} | "
                     f"{f(r['min_wall_distance'], '.3f')} | {f(r['max_tension'], '.2f')} | "
                     f"{f(r['volume_drift'], '.3f')} |")
    lines += ["", "Commands:", ""] + [f"    {r['command']}" for r in rows]
    (res / "device.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
