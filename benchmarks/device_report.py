"""Tabulate finished device runs: ``capsort report`` with the stations the benchmarks use.

Run from the repository root on any run directories (``capsort run`` outputs)::

    python benchmarks/device_report.py RUN_DIR [RUN_DIR ...] [--stations 6 8] [--md OUT.md]

The same as ``capsort report RUN_DIR ... --stations 6 8`` (the tables are
:mod:`capsort.study.report`'s): resolution, stop reason, ``outlet_dy``, the
centroid's ``y`` where it crosses each station, closest approach, area and
volume, wall time, steps, right-hand sides and the split of the wall time; then
the energy density and tension at the paper's three stages.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from capsort.study.report import report


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--stations", type=float, nargs="*", default=[6.0, 8.0])
    ap.add_argument("--md", type=Path, help="also write the table to this file")
    args = ap.parse_args(argv)
    text = report([r for r in args.runs if (r / "summary.json").exists()], args.stations)
    print(text)
    if args.md:
        args.md.write_text(text)


if __name__ == "__main__":
    main()
