"""Benchmark: time against error of each accuracy preset (``numerics.preset``).

Run from the repository root::

    python benchmarks/bench_trajectory.py --runs RUNS_DIR [--run] [--degrees P ...] [--md OUT]

Device: the paper's device (``cases/zhu2014/stiff_Ca0.05_h0.015.yaml``) with a stiff
(Ca 0.05) and a floppy (Ca 0.2) capsule released at ``h_ini = 0.015``.  Every run is
on the presets' mesh and differs from its preset only in the degree, so one run per
degree serves both a preset and the reference: ``RUNS_DIR/{capsule}_p{degree}``
(``capsort run`` output; ``--run`` makes the missing ones, one after the other,
each a ``capsort run ... --set numerics.degree=N``; degrees beyond 18 are looked for
with ``--degrees`` but never made).  The reference is the
degree limit of outlet_dy from the three highest degrees run (:func:`degree_limit`:
Aitken's Δ², for a monotone or an alternating sequence; where the changes do not
shrink, the highest degree's value with its last change as the bound).  The mesh and
the time step are held at the presets' values:
their own errors are measured in ``benchmarks/results/device_refinement.md`` and
``multirate.md`` and are listed beside the table.

Shear: the steady Taylor D at Ca 0.0375, 0.15 and 0.6 (``--shear-ca``) at each
preset's degree against degree 16, each run to ``steady_tol = 2e-4`` (cheap: it
always runs; ``--no-shear`` skips it).

The error also depends on where the capsule's grid nodes sit (docs/reproduction.md,
"But the answer depends on where the grid's nodes sit"): a run named ``..._polex``
beside any run above is the same with the parametrisation's pole along x
(:data:`TURNED`: the same unit sphere, its nodes elsewhere).  At a reference degree
it is a check like the mesh and step ones (its shift added to every bound); beside a
preset's run it is a second row, and the preset's bound takes the worse
orientation.  ``--run`` makes the presets' turned runs too.

Wall times are the runs' own (``summary.json``); the machine and its load while
the runs ran are noted by hand in the results file.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from datetime import UTC, datetime
from pathlib import Path

from bench_shear import machine, run_shear

from capsort.geometry.files import write_text
from capsort.presets import DEGREE, MESH, PRESETS, STEP_TOL, preset_resolution

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "cases" / "zhu2014" / "stiff_Ca0.05_h0.015.yaml"
CAPSULES = {"stiff": 0.05, "floppy": 0.2}
REFERENCE_DEGREES = (14, 16, 18)  # made by --run; --degrees adds deeper ones that were run
REFERENCE_PRESET = "standard"  # the reference runs: this preset's mesh and step, degree varied
SHEAR_REFERENCE_DEGREE = 16
#: The case keys that turn the capsule's grid: its pole along x (the same sphere).
TURNED = ["capsule.shape=oblate", "capsule.aspect_ratio=1.0", "capsule.axis=[1.0,0.0,0.0]"]
TURNED_SUFFIX = "_polex"


def device_degree(preset: str, Ca: float) -> int:
    return preset_resolution(preset, "device", Ca)["numerics"]["degree"]


def run_device(out: Path, Ca: float, sets: list[str]) -> None:
    """``capsort run`` of the paper's device case at ``Ca`` with ``sets``, into ``out``."""
    cmd = [sys.executable, "-c", "import sys; from capsort.cli import main; sys.exit(main())",
           "run", str(CASE), "--set", f"capsule.Ca={Ca}", "--set", "output.progress=log",
           *(arg for item in sets for arg in ("--set", item)), "-o", str(out)]
    print("running: capsort", " ".join(cmd[3:]), flush=True)
    with open(out.with_suffix(".log"), "w") as log:
        subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, check=False)


def preset_run(runs: Path, name: str, preset: str, Ca: float) -> Path:
    """A preset's run: ``{name}_{preset}``, or the reference run of its degree where the
    preset differs from the reference resolution in the degree only."""
    own = runs / f"{name}_{preset}"
    if own.exists() or STEP_TOL[preset] != STEP_TOL[REFERENCE_PRESET]:
        return own
    return runs / f"{name}_p{device_degree(preset, Ca)}"


def read_run(path: Path) -> dict | None:
    summary = path / "summary.json"
    if not summary.exists():
        return None
    s = json.loads(summary.read_text())
    return dict(outlet_dy=s.get("outlet_dy"), status=s.get("stop_reason"),
                wall_s=s.get("wall_time_s"), steps=s.get("steps"),
                rhs=s.get("rhs_evaluations"), scheme=s.get("time_scheme"))


def degree_limit(values: dict[int, float]) -> tuple[float, float, str]:
    """``(y∞, bound, how)`` from ``{degree: y}``, the three highest degrees run.

    Equally spaced degrees whose changes shrink (``ρ = Δ₂/Δ₁``, ``|ρ| < 1``) are
    extrapolated by Aitken's Δ², exact for ``y∞ + C ρ^k`` of either sign of ``ρ``.
    Monotone (``ρ > 0``): the bound is the larger of the tail and the last change.
    Alternating (``ρ < 0``; the device's outlet_dy alternates with the degree in
    steps of 2, docs/reproduction.md): the limit lies between the last two values,
    and the bound is the farther of them from ``y∞``.  Otherwise the highest
    degree's value, with its last change as the bound.
    """
    ps = sorted(values)[-3:]
    if len(ps) < 2:
        return math.nan, math.inf, f"not enough reference degrees run ({ps})"
    y = [values[p] for p in ps]
    if len(ps) == 3 and ps[2] - ps[1] == ps[1] - ps[0]:
        d1, d2 = y[1] - y[0], y[2] - y[1]
        rho = d2 / d1 if d1 else math.inf
        if abs(rho) < 1:
            limit = y[2] + d2 * rho / (1 - rho)
            step = ps[1] - ps[0]
            if rho >= 0:
                return limit, max(abs(limit - y[2]), abs(d2)), \
                    f"geometric from p = {ps}, r = {rho:.2f} per {step} degrees"
            return limit, max(abs(limit - y[1]), abs(limit - y[2])), \
                f"alternating from p = {ps}, ρ = {rho:.2f} per {step} degrees (Aitken)"
    return y[-1], abs(y[-1] - y[-2]), f"degree {ps[-1]} (p = {ps} not converging)"


def device_tables(runs: Path, do_run: bool,
                  degrees=REFERENCE_DEGREES) -> tuple[list[str], dict]:
    """Per capsule: the degree limit, the reference's resolution checks and the presets'
    errors.  The mesh and step checks (made on whichever capsule has them) bound the
    reference's own error for both capsules: the largest shift of each kind is added.
    ``degrees``: the reference degrees looked for; ``--run`` makes the missing ones of
    :data:`REFERENCE_DEGREES` only (a deeper one is hours), and the limit uses the three
    highest a capsule has."""
    refs, checks, shift = {}, [], 0.0
    for name, Ca in CAPSULES.items():
        ref_runs = {p: runs / f"{name}_p{p}" for p in sorted(set(degrees))}
        for p, path in ref_runs.items():
            if do_run and p in REFERENCE_DEGREES and read_run(path) is None:
                run_device(path, Ca, [f"numerics.preset={REFERENCE_PRESET}",
                                      f"numerics.degree={p}"])
        rows = {p: read_run(path) for p, path in ref_runs.items()}
        refs[name] = degree_limit({p: r["outlet_dy"] for p, r in rows.items()
                                   if r and r["status"] == "outlet"}), rows
        lines, size = resolution_checks(runs, name, {device_degree(n, Ca) for n in PRESETS})
        checks += lines
        shift = max(shift, size)
    out = ["### The reference's mesh and step (added in size to every bound below)", "",
           *(checks or ["- none run", ""])]
    errors = {p: 0.0 for p in PRESETS}
    for name, Ca in CAPSULES.items():
        (ref, bound, how), rows = refs[name]
        seq = ", ".join(f"{p}: {r['outlet_dy']:.4f}" for p, r in rows.items()
                        if r and r["status"] == "outlet")
        out += [f"### {name} capsule (Ca = {Ca:g}, h_ini = 0.015)", "",
                f"Degree limit of outlet_dy (mesh {MESH[0]:g}/{MESH[1]:g}, step_tol "
                f"{STEP_TOL[REFERENCE_PRESET]:g}; degree {seq}): {ref:.4f} ± {bound:.1g} "
                f"({how}).", "",
                "| preset | degree | step_tol | outlet_dy | error vs degree limit | bound "
                "| wall s | steps | RHS | scheme |", "|---|---|---|---|---|---|---|---|---|---|"]
        for n in PRESETS:
            base = preset_run(runs, name, n, Ca)
            turned = base.with_name(base.name + TURNED_SUFFIX)
            for path, sets, label in ((base, [], n), (turned, TURNED, f"{n} (pole x)")):
                if do_run and read_run(path) is None:
                    run_device(path, Ca, [f"numerics.preset={n}", *sets])
                r = read_run(path)
                head = f"| {label} | {device_degree(n, Ca)} | {STEP_TOL[n]:g} |"
                if r is None or r["status"] != "outlet":
                    if r is not None or path is base:  # a missing turned run bounds nothing
                        errors[n] = math.inf
                    out.append(f"{head} {'not run' if r is None else r['status']} "
                               "| | | | | | |")
                    continue
                err = r["outlet_dy"] / ref - 1
                # a bound, not an estimate: the reference's own uncertainty and the
                # shifts its mesh, step and orientation make are added in size
                worst = abs(err) + bound / abs(ref) + shift
                errors[n] = max(errors[n], worst)
                out.append(f"{head} {r['outlet_dy']:.4f} | {err:+.2%} | {worst:.2%} | "
                           f"{r['wall_s']:.0f} | {r['steps']} | {r['rhs']} | {r['scheme']} |")
        out.append("")
    return out, errors


def resolution_checks(runs: Path, name: str, preset_degrees=()) -> tuple[list[str], float]:
    """The reference's mesh, step and orientation checks, where run:
    ``{name}_mesh_p{p}`` (degree p on mesh 1.2/0.35), ``{name}_p{p}_tol{T}`` (degree p
    at step_tol T) and ``{name}_p{p}_polex`` (degree p, the grid turned), each against
    ``{name}_p{p}``.  Returns lines and the largest relative shift of each kind, added.
    A turned run at one of ``preset_degrees`` is that preset's second row instead
    (:func:`device_tables`), not a check of the reference.
    """
    lines, worst = [], {"mesh": 0.0, "step": 0.0, "turned": 0.0}
    for kind, pattern in (("mesh", f"{name}_mesh_p*"), ("step", f"{name}_p*_tol*"),
                          ("turned", f"{name}_p*{TURNED_SUFFIX}")):
        for path in sorted(runs.glob(pattern)):
            if path.suffix == ".log":
                continue
            p = int(path.name.split("_p")[1].split("_")[0])
            if kind == "turned" and p in preset_degrees:
                continue
            r, base = read_run(path), read_run(runs / f"{name}_p{p}")
            if not (r and base and r["status"] == base["status"] == "outlet"):
                continue
            d = r["outlet_dy"] / base["outlet_dy"] - 1
            worst[kind] = max(worst[kind], abs(d))
            what = {"mesh": "mesh 1.2/0.35", "turned": "the grid's pole along x",
                    "step": f"step_tol {path.name.split('_tol')[-1]}"}[kind]
            lines.append(f"- {what} at degree {p}: outlet_dy {r['outlet_dy']:.4f} against "
                         f"{base['outlet_dy']:.4f} ({r['wall_s']:.0f} s): {d:+.2%}")
    return (lines + [""] if lines else lines), sum(worst.values())


def shear_table(cas) -> tuple[list[str], dict]:
    degrees = sorted({DEGREE[p][1] for p in PRESETS} | {SHEAR_REFERENCE_DEGREE})
    lines = [f"### Shear: steady Taylor D against degree {SHEAR_REFERENCE_DEGREE}", "",
             "| Ca | degree | preset | D | error | wall s | steps |",
             "|---|---|---|---|---|---|---|"]
    errors = {p: 0.0 for p in PRESETS}
    for Ca in cas:
        D = {}
        for p in degrees:
            result, _ = run_shear(Ca, p, 12.0, 2e-4, None, 1)
            D[p] = (float(result.series["taylor_D"][-1]), result.summary)
        ref = D[SHEAR_REFERENCE_DEGREE][0]
        for p in degrees:
            value, s = D[p]
            presets = ", ".join(n for n in PRESETS if DEGREE[n][1] == p) or "reference"
            err = value / ref - 1
            for n in PRESETS:
                if DEGREE[n][1] == p:
                    errors[n] = max(errors[n], abs(err))
            lines.append(f"| {Ca:g} | {p} | {presets} | {value:.5f} | {err:+.3%} | "
                         f"{s['wall_time_s']:.1f} | {s['steps']} |")
    return lines + [""], errors


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, required=True, help="directory of the device runs")
    ap.add_argument("--run", action="store_true", help="make the missing device runs")
    ap.add_argument("--degrees", type=int, nargs="+", default=list(REFERENCE_DEGREES),
                    help="reference degrees to look for (the three highest run are used)")
    ap.add_argument("--no-shear", action="store_true")
    ap.add_argument("--shear-ca", type=float, nargs="+", default=[0.0375, 0.15, 0.6])
    ap.add_argument("--md", type=Path, help="also write the tables to this file")
    a = ap.parse_args(argv)
    a.runs.mkdir(parents=True, exist_ok=True)
    device, dev_err = device_tables(a.runs, a.run, a.degrees)
    shear, sh_err = ([], {}) if a.no_shear else shear_table(a.shear_ca)
    summary = ["| preset | device degree (Ca ≤ 0.1 / 0.2 / 0.3) | device outlet_dy error bound | "
               "shear degree | shear D error |", "|---|---|---|---|---|"]
    for n in PRESETS:
        degs = " / ".join(str(device_degree(n, Ca)) for Ca in (0.1, 0.2, 0.3))
        shear_err = f"{sh_err[n]:.3%}" if n in sh_err else "–"
        summary.append(f"| {n} | {degs} | {dev_err[n]:.2%} | {DEGREE[n][1]} | {shear_err} |")
    args = " ".join(argv if argv is not None else sys.argv[1:])
    text = "\n".join(["# Accuracy presets: time against error", "",
                      f"- command: `python benchmarks/bench_trajectory.py {args}`",
                      f"- machine: {machine()}",
                      f"- date: {datetime.now(UTC):%Y-%m-%d %H:%M} UTC", "",
                      *summary, "", *device, *shear])
    print(text)
    if a.md:
        a.md.parent.mkdir(parents=True, exist_ok=True)
        write_text(a.md, text + "\n")


if __name__ == "__main__":
    main()
