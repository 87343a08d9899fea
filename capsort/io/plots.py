"""The figures of a run or sweep directory: what ``capsort plot DIR`` writes.

A run: ``series.png``; device and duct runs also ``trajectory.png`` (the path
in the device outline), device runs ``stages.png`` (shapes at the paper's
three stages coloured by energy density).  A sweep (a directory with
``results.csv``): ``outlet_dy.png``, ``area_tension.png`` and, when the
points share one device geometry, ``trajectories.png``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..study.analysis import FINISHED
from ..study.separability import CA_KEY, H_KEY, displacement_map
from ..study.stages import nearest_snapshots, stage_stations, stage_values
from ..study.trains import capsule_rows, read_sweep_runs, spacing_effects
from .case import Case, CaseError, load_case
from .figures import (
    area_tension_figure,
    outlet_dy_figure,
    pair_separation_figure,
    save_figure,
    separability_figure,
    series_figures,
    spacing_plot,
    stages_figure,
    trajectory_figure,
)
from .output import read_series, read_snapshots
from .placement import default_outlet_station, mesh_request

__all__ = ["plot_run"]


def plot_run(directory: str | Path, series: dict | None = None, case: Case | None = None):
    """Write the figures of a run or sweep directory; returns the paths written.

    A run: ``series.png`` (several capsules: also ``paths.png``); device and duct runs
    also ``trajectory.png``, device
    runs ``stages.png`` (shapes at the paper's three stages, :mod:`capsort.study.stages`).
    A sweep (a directory with ``results.csv``): ``outlet_dy.png`` and
    ``area_tension.png`` (every finished point's area change and tension).
    """
    directory = Path(directory)
    if series is None and (directory / "results.csv").exists():
        return _plot_sweep(directory)
    if not (directory / "result.h5").exists() and series is None:
        raise CaseError(f"{directory}: no result.h5 (run) or results.csv (sweep) to plot")
    if series is None:
        series = read_series(directory)
    if case is None and (directory / "case.yaml").exists():
        case = load_case(directory / "case.yaml")
    Ca = None
    if case is not None:
        members = case.members()
        Ca = members[0].Ca if len(members) == 1 else [c.Ca for c in members]
    written = series_figures(directory, series, Ca)
    if case is not None and case.scene.kind in ("device", "duct"):
        snaps = read_snapshots(directory) if (directory / "result.h5").exists() else []
        _, params = mesh_request(case.scene)
        params["builder"] = case.scene.kind
        station = default_outlet_station(case.scene)
        if len(members) > 1:  # one path per capsule (the snapshots hold them all)
            paths = [{"label": f"capsule {k}, Ca = {c.Ca:g}",
                      "series": {"centroid": np.asarray(series["centroid"])[:, k]}}
                     for k, c in enumerate(members)]
            written.append(trajectory_figure(directory / "trajectory.png", paths, params,
                                             station))
            return written
        written.append(trajectory_figure(
            directory / "trajectory.png",
            [{"label": f"Ca = {Ca:g}", "series": series, "snapshots": snaps}], params, station))
        if case.scene.kind == "device":
            values = stage_values(series, stage_stations(case.scene, station))
            at_stages = nearest_snapshots(snaps, values)
            if at_stages:
                written.append(stages_figure(
                    directory / "stages.png", at_stages, values, params,
                    f"Ca = {Ca:g}, h_ini = {case.capsule.h_ini:g}: energy density at the stages"))
    return written


def sweep_runs(directory: Path) -> list[dict]:
    """The finished points of a sweep directory, for the figures.

    Failed points (status not in ``FINISHED``) are left out: their last
    samples show the blow-up, not the physics.  Each entry holds ``Ca``,
    ``group`` (``h_ini``), ``label`` (the point's name), ``series`` and ``case``.
    """
    runs = []
    for point in sorted((Path(directory) / "points").glob("*/")):
        if not ((point / "result.h5").exists() and (point / "summary.json").exists()):
            continue
        summary = json.loads((point / "summary.json").read_text())
        if summary.get("status") not in FINISHED:
            continue
        case = load_case(point / "case.yaml")
        runs.append(dict(Ca=summary["Ca"], group=case.capsule.h_ini, label=point.name,
                         series=read_series(point), case=case))
    return runs


def _plot_sweep(directory: Path) -> list[Path]:
    """Figures of a sweep directory (see :func:`plot_run`)."""
    written = [outlet_dy_figure(directory / "outlet_dy.png", directory / "results.csv")]
    try:  # a sweep over Ca × h_ini with outlet displacements: its separability too
        dmap = displacement_map(directory / "results.csv")
    except ValueError:  # not a grid over Ca × h_ini (one curve, a shear sweep)
        dmap = None
    if dmap is not None and np.isfinite(dmap.dy).sum() >= 4:
        written.append(separability_figure(directory / "separability.png", dmap))
    meta = directory / "sweep.json"
    varied = json.loads(meta.read_text()).get("varied", []) if meta.exists() else []
    devices = [k for k in varied if k not in (CA_KEY, H_KEY)]
    if CA_KEY in varied and devices:  # a design study: pairs by device
        try:
            written.append(pair_separation_figure(directory / "design.png",
                                                  directory / "results.csv", devices))
        except ValueError:  # none of the pairs swept
            pass
    groups = spacing_effects(capsule_rows(read_sweep_runs(directory)))
    if groups:  # capsules one behind the other: the neighbour's effect against the gap
        written.append(save_figure(spacing_plot(groups), directory / "spacing.png"))
    runs = [r for r in sweep_runs(directory) if len(r["case"].members()) == 1]
    if runs:
        written.append(area_tension_figure(directory / "area_tension.png", runs))
    outlines = {json.dumps(mesh_request(r["case"].scene)[1], sort_keys=True)
                for r in runs if r["case"].scene.kind == "device"}
    if len(outlines) == 1 and all(r["case"].scene.kind == "device" for r in runs):
        params = dict(json.loads(outlines.pop()), builder="device")
        written.append(trajectory_figure(directory / "trajectories.png", runs, params,
                                         default_outlet_station(runs[0]["case"].scene)))
    return written
