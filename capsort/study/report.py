"""Markdown tables of finished runs and sweeps: what ``capsort report`` prints.

Everything is read back from the run directories (``case.yaml``,
``summary.json``, ``result.h5``) and a sweep's ``results.csv`` and
``sweep.json``, so a report can be rebuilt at any time from the outputs alone.

- :func:`run_row` and :func:`runs_markdown`: one row per run — resolution
  (preset, degree, mesh, step tolerance), stop reason, ``outlet_dy`` and the
  preset's expected error, the centroid's ``y`` where it crosses chosen
  stations (read off the time series), closest approach to a wall, largest
  area change, volume drift, wall time, steps, right-hand sides and the split of
  the wall time (FE solve, wall data, ...; the rest is "other");
- :func:`stages_markdown`: largest energy density and tension at the paper's
  three stages (:mod:`capsort.study.stages`);
- :func:`sweep_markdown`: a sweep's points, its wall time and failures with
  their messages, and, over Ca × h_ini, the separability table
  (:mod:`capsort.study.separability`).
"""

from __future__ import annotations

import json
from pathlib import Path

from capsort.io.case import load_case
from capsort.io.output import read_series
from capsort.io.placement import UNBOUNDED

from .analysis import FINISHED, read_table
from .separability import (
    CA_KEY,
    H_KEY,
    displacement_map,
    pair_separations,
    separability_table,
)
from .stages import stage_stations, stage_values, station_crossing_y
from .sweep.run import invocation_times
from .sweep.table import row_value
from .trains import capsule_rows, lone_like_gap, read_sweep_runs, spacing_effects

__all__ = ["SPLIT", "report", "run_row", "runs_markdown", "stages_markdown", "sweep_markdown"]

#: Columns of the cost split: (heading, key of summary.json's ``cost_s``).
SPLIT = (("FE solve", "solve"), ("wall data", "wall_data"), ("near wall", "near_wall"),
         ("G_g sum", "global_free"), ("single layer", "single_layer"),
         ("u at nodes", "evaluate"))

#: Stop reasons of a run that reached where it was going.
_ARRIVED = ("outlet", "t_end", "stagnation", "steady")


def run_row(run: Path, stations=()) -> dict:
    """The facts of one finished run directory (see the module docstring)."""
    run = Path(run)
    case = load_case(run / "case.yaml")
    s = json.loads((run / "summary.json").read_text())
    series = read_series(run)
    cost = s.get("cost_s", {})
    n = max(int(s.get("rhs_evaluations") or 0), 1)
    wall = float(s.get("wall_time_s") or 0.0)
    split = {name: cost.get(key, 0.0) / wall if wall else 0.0 for name, key in SPLIT}
    split["other"] = max(0.0, 1.0 - sum(split.values()))
    scene = case.scene
    members = case.members()
    one = len(members) == 1  # several: per-capsule lists; no stages or station crossings
    meshed = scene.kind not in UNBOUNDED  # no mesh and no release offset to show
    mesh = getattr(scene, "mesh", None) if meshed else None
    station = s.get("outlet_station")
    stages = (stage_values(series, stage_stations(scene, station))
              if scene.kind == "device" and station is not None and one else {})
    return dict(run=run.name, Ca=members[0].Ca if one else [c.Ca for c in members],
                h_ini=(([c.h_ini for c in members] if not one else members[0].h_ini)
                       if meshed else None),
                preset=s.get("preset", case.numerics.preset), degree=case.numerics.degree,
                mesh="–" if mesh is None else f"{mesh.h_max:g}/{mesh.h_min:g}",
                step_tol=case.numerics.step_tol, status=s.get("stop_reason") or s.get("status"),
                outlet_dy=s.get("outlet_dy"), expected_error=s.get("expected_error"),
                taylor_D=s.get("taylor_D"),
                stations={x: station_crossing_y(series["centroid"], x) if one else None
                          for x in stations},
                wall_s=wall, steps=s.get("steps"), rhs=n, split=split,
                closest=s.get("min_wall_distance"), area=s.get("max_area_change"),
                volume_drift=s.get("volume_drift"), message=s.get("message"),
                suspect=s.get("suspect"), stages=stages)


def _fmt(v, spec: str, nan: str = "–") -> str:
    if v is None:
        return "–"
    if isinstance(v, list | tuple) and all(x is None or isinstance(x, int | float) for x in v):
        return ", ".join(_fmt(x, spec, nan) for x in v)  # one per capsule
    if not isinstance(v, int | float):  # e.g. a varied capsules list: its text, shortened
        text = str(v)
        return text if len(text) <= 40 else text[:37] + "…"
    return nan if isinstance(v, float) and v != v else format(v, spec)


def _status(row: dict) -> str:
    """The status cell: the word, and "(suspect)" for an unresolved finished run."""
    return f"{row.get('status')}{' (suspect)' if row.get('suspect') else ''}"


def _table(head, rows) -> list[str]:
    return (["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
            + ["| " + " | ".join(r) + " |" for r in rows])


def runs_markdown(rows, stations=()) -> str:
    """The runs' table and, below it, the messages of runs that did not arrive."""
    head = (["run", "Ca", "h_ini", "preset", "p", "mesh", "stop", "outlet_dy", "expected error"]
            + [f"y(x={x:g})" for x in stations]
            + ["D", "closest", "max A/A0 − 1", "vol. drift", "wall s", "steps", "RHS"]
            + [name for name, _ in SPLIT] + ["other"])
    cells = []
    for r in rows:
        c = [r["run"], _fmt(r["Ca"], "g"), _fmt(r["h_ini"], "g"), str(r["preset"]),
             str(r["degree"]), r["mesh"], _status(r), _fmt(r["outlet_dy"], ".4f"),
             _fmt(r["expected_error"], ".2%")]
        c += [_fmt(r["stations"][x], ".3f") for x in stations]
        c += [_fmt(r["taylor_D"], ".4f"), _fmt(r["closest"], ".3f"), _fmt(r["area"], ".2f"),
              _fmt(r["volume_drift"], ".2%"), f"{r['wall_s']:.0f}", str(r["steps"]),
              str(r["rhs"])]
        c += [f"{100 * r['split'][name]:.0f}%" for name, _ in SPLIT]
        c.append(f"{100 * r['split']['other']:.0f}%")
        cells.append(c)
    lines = _table(head, cells)
    notes = [f"- {r['run']}: {r['message']}" for r in rows
             if r["status"] not in _ARRIVED and r["message"]]
    notes += [f"- {r['run']} (suspect): {r['suspect']}" for r in rows if r.get("suspect")]
    return "\n".join(lines + ([""] + notes if notes else [])) + "\n"


def stages_markdown(rows) -> str:
    """E_max and τ_max (units Gs) at the stages touching / gap / past, and t there."""
    head = ["run", "Ca", "h_ini", "p", "stage", "t", "x", "y", "E_max", "τ_max", "A/A0 − 1"]
    cells = []
    for r in rows:
        for name, v in r["stages"].items():
            c = [r["run"], _fmt(r["Ca"], "g"), _fmt(r["h_ini"], "g"), str(r["degree"]), name]
            c += (["not reached"] + [""] * 5 if v is None else
                  [f"{v['t']:.2f}", f"{v['x']:.2f}", f"{v['y']:.3f}", f"{v['max_energy']:.3g}",
                   f"{v['max_tension']:.3g}", f"{v['area_change']:.3g}"])
            cells.append(c)
    return "\n".join(_table(head, cells)) + "\n" if cells else ""


def sweep_markdown(directory: Path, spreads=None) -> str:
    """A sweep directory: its points, wall time, failures and (Ca × h_ini) separability.

    ``spreads``: release spreads ``(h_lo, h_hi)`` for the separability table
    (default: from the smallest swept offset to each swept offset).
    """
    directory = Path(directory)
    meta = json.loads((directory / "sweep.json").read_text())
    rows = read_table(directory)
    varied = list(meta.get("varied", []))
    head = ["name", *varied, "status", "outlet_dy", "taylor_D", "wall s"]
    cells = [[str(r.get("name")), *(_fmt(r.get(k), "g") for k in varied), _status(r),
              _fmt(row_value(r, "outlet_dy"), ".4f"), _fmt(row_value(r, "taylor_D"), ".4f"),
              _fmt(r.get("wall_time_s"), ".0f")] for r in rows]
    done = [r for r in rows if r.get("status") in FINISHED]
    total = sum(float(r.get("wall_time_s") or 0.0) for r in rows)
    times = invocation_times(meta)
    last = times["last_run"] or {}
    sweep_total = times["wall_time_total_s"]
    lines = [f"Sweep `{meta.get('sweep') or directory.name}`: {len(done)} of "
             f"{meta.get('n_points')} points finished"
             f"{'' if meta.get('finished') else ' (interrupted)'}; `capsort sweep` took "
             f"{sweep_total:.0f} s of wall time in all, the last invocation that ran points "
             f"{last.get('wall_time_s') or 0.0:.0f} s on {last.get('scheduler') or 'the cluster'}"
             f" ({total:.0f} s of runs in all).", ""]
    lines += _table(head, cells)
    failed = [r for r in rows if r.get("status") not in FINISHED]
    if failed:
        lines += ["", "Failed points:"]
        lines += [f"- {r.get('name')}: {r.get('message') or r.get('status')}" for r in failed]
    suspects = [r for r in done if r.get("suspect")]
    if suspects:
        lines += ["", "Suspect points (finished, not resolved):"]
        lines += [f"- {r.get('name')}: {r['suspect']}" for r in suspects]
    try:
        dmap = displacement_map(rows)
    except ValueError:
        dmap = None
    if dmap is not None:
        if spreads is None:
            spreads = [(dmap.h[0], h) for h in dmap.h]
        sep = separability_table(dmap, spreads)
        keys = [k for k in sep[0] if k.startswith("margin")]
        lines += ["", "Separability over release spreads (exit regions of radius a; "
                  "margin > 0: sorted apart over the whole spread):", ""]
        lines += _table(["h_ini spread", "smallest Ca ratio", "pair", *keys],
                        [[r["spread"], _fmt(r["ratio"], ".3f", "none in the swept Ca"),
                          "–" if r["ratio"] != r["ratio"] else
                          f"{r['Ca_stiff']:.3g} / {r['Ca_soft']:.3g}",
                          *(_fmt(r[k], "+.3f", "unknown") for k in keys)] for r in sep])
    devices = [k for k in varied if k not in (CA_KEY, H_KEY)]
    sep = pair_separations(rows, devices) if CA_KEY in varied and devices else []
    keys = [k for k in sep[0] if k not in devices] if sep else []
    if keys:  # a design study with at least one pair swept
        lines += ["", "Pairs released at the same point, by device (gap between their outlet "
                  "displacements; margin = gap − 2, > 0: sorted apart; no value: a point "
                  "failed or did not finish):", ""]
        lines += _table([*(k.rsplit(".", 1)[-1] for k in devices), *keys],
                        [[*(_fmt(r[k], "g") for k in devices),
                          *(_fmt(r[k], "+.3f" if k.startswith("margin") else ".3f",
                                 "no value") for k in keys)] for r in sep])
    lines += _trains_markdown(directory)
    return "\n".join(lines) + "\n"


def _trains_markdown(directory: Path) -> list[str]:
    """The table of :mod:`capsort.study.trains` where the sweep ran pairs of capsules."""
    rows = capsule_rows(read_sweep_runs(directory))
    if not rows:
        return []
    lines = ["", "Capsules one behind the other (gap: between their surfaces along x at "
             "release; change: outlet_dy against the same capsule alone):", ""]
    lines += _table(["Ca", "role", "neighbour Ca", "gap", "outlet_dy", "alone", "change"],
                    [[f"{r['Ca']:g}", r["role"], f"{r['neighbour_Ca']:g}", f"{r['gap']:g}",
                      _fmt(r["outlet_dy"], ".4f", "no value"), _fmt(r["alone"], ".4f"),
                      "–" if r["change"] is None else f"{100 * r['change']:+.2f} %"]
                     for r in rows])
    groups = spacing_effects(rows)
    lines += ["", "Gap from which on each behaves like a lone capsule (outlet_dy within 2 %):",
              ""]
    lines += _table(["Ca", "role", "neighbour Ca", "lone-like from gap"],
                    [[f"{ca:g}", role, f"{nb:g}",
                      _fmt(lone_like_gap(g["gap"], g["change"]), "g", "")
                      .replace("–", "beyond the swept gaps")]
                     for (role, ca, nb), g in groups.items()])
    return lines


def report(paths, stations=()) -> str:
    """The report of run and sweep directories, in the order given."""
    runs, parts = [], []
    for p in map(Path, paths):
        if (p / "sweep.json").exists():
            parts.append(sweep_markdown(p))
        elif (p / "summary.json").exists():
            runs.append(run_row(p, stations))
        else:
            raise FileNotFoundError(f"{p}: neither a run (summary.json) nor a sweep "
                                    "(sweep.json) directory")
    if runs:
        parts.insert(0, runs_markdown(runs, stations) + "\n" + stages_markdown(runs))
    return "\n".join(parts)
