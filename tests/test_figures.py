"""The figures draw the data they are given: what is plotted equals the series (exactly),
failed sweep points are left out, and the files are written."""

from __future__ import annotations

import json

import matplotlib.pyplot as plt
import numpy as np
import pytest

from capsort.api import save_case
from capsort.io.case import load_case
from capsort.io.figures import (
    area_tension_plot,
    outlet_dy_plot,
    series_plot,
    stages_plot,
    trajectory_plot,
)
from capsort.io.output import RunFiles
from capsort.io.placement import mesh_request
from capsort.io.plots import plot_run, sweep_runs

DEVICE = {"scene": {"kind": "device", "inlet_length": 8.0, "diffuser": {"length": 8.0}}}


def series(seed: int = 0, n: int = 30):
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 6.0, n)
    c = np.stack([t - 5.0, 0.3 * np.sin(t), 0 * t], axis=1)
    return dict(t=t, centroid=c, taylor_D=rng.random(n), area=4 * np.pi * (1 + rng.random(n)),
                max_tension=rng.random(n), max_energy=rng.random(n), volume=np.ones(n),
                inclination=np.zeros(n), extent=np.ones((n, 3)))


def mesh_request_params():
    return mesh_request(load_case(DEVICE).scene)[1]


def test_series_plot_draws_the_series():
    s = series()
    fig = series_plot(s, Ca=0.2)
    a = fig.axes
    np.testing.assert_array_equal(a[0].lines[0].get_ydata(), s["taylor_D"])
    np.testing.assert_array_equal(a[1].lines[0].get_ydata(),
                                  (s["area"] / s["area"][0] - 1.0) / 0.2)
    np.testing.assert_array_equal(a[2].lines[0].get_ydata(), s["max_tension"])
    assert all(np.array_equal(ax.lines[0].get_xdata(), s["t"]) for ax in a)
    plt.close(fig)


def test_trajectory_plot_draws_each_centroid_path():
    runs = [dict(label=f"run {k}", series=series(k)) for k in range(2)]
    params = dict(mesh_request_params(), builder="device")
    fig = trajectory_plot(runs, params, station=4.0)
    ax = fig.axes[0]
    drawn = {ln.get_label(): ln.get_xydata() for ln in ax.lines if ln.get_label() in
             ("run 0", "run 1")}
    for run in runs:
        np.testing.assert_array_equal(drawn[run["label"]], run["series"]["centroid"][:, :2])
    plt.close(fig)


def test_stages_plot_colours_triangles_by_the_energy_density():
    from scipy.spatial import ConvexHull

    p = np.random.default_rng(1).normal(size=(100, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    tri = ConvexHull(p).simplices
    W = p[:, 0] ** 2
    snap = dict(t=1.0, points=p, triangles=tri, point_data={"energy_density": W})
    params = dict(mesh_request_params(), builder="device")
    fig = stages_plot({"gap": snap}, {"gap": dict(t=1.0, max_energy=1.0, max_tension=2.0)},
                      params)
    pc = fig.axes[0].collections[0]
    assert sorted(pc.get_array()) == pytest.approx(sorted(W[tri].mean(axis=1)))
    plt.close(fig)


def write_point(directory, Ca, status, seed):
    case = load_case({**DEVICE, "capsule": {"Ca": Ca}})
    save_case(directory, case)
    RunFiles(directory).write_result(series(seed), [])
    (directory / "summary.json").write_text(json.dumps({"Ca": Ca, "status": status}))


def test_sweep_figures_leave_failed_points_out(tmp_path):
    """Three points, the middle one failed: the area/tension overlay and the outlet figure
    draw the two finished ones only, with their data."""
    for k, (Ca, status) in enumerate([(0.05, "done"), (0.2, "failed"), (0.3, "done")]):
        write_point(tmp_path / "points" / f"Ca={Ca:g}", Ca, status, k)
    (tmp_path / "results.csv").write_text(
        "name,capsule.Ca,capsule.h_ini,status,outlet_dy\n"
        "Ca=0.05,0.05,0.015,done,2.0\nCa=0.2,0.2,0.015,failed,\nCa=0.3,0.3,0.015,done,1.0\n")
    runs = sweep_runs(tmp_path)
    assert [r["label"] for r in runs] == ["Ca=0.05", "Ca=0.3"]
    fig = area_tension_plot(runs)
    lines = fig.axes[1].lines
    assert len(lines) == 2
    np.testing.assert_array_equal(lines[0].get_ydata(), series(0)["max_tension"])
    np.testing.assert_array_equal(lines[1].get_ydata(), series(2)["max_tension"])
    plt.close(fig)
    fig = outlet_dy_plot(tmp_path / "results.csv")
    line = fig.axes[0].lines[0]
    np.testing.assert_array_equal(line.get_xdata(), [0.05, 0.3])
    np.testing.assert_array_equal(line.get_ydata(), [2.0, 1.0])
    plt.close(fig)
    written = plot_run(tmp_path)
    assert [w.name for w in written] == ["outlet_dy.png", "area_tension.png", "trajectories.png"]
    assert all(w.stat().st_size > 10_000 for w in written)


def test_separability_plot_draws_the_map_and_marks_missing_points(tmp_path):
    """The map's swept points are marked (finished black, missing red) and the ratio curve
    is the analysis function's, at 25 spreads."""
    from capsort.io.figures import separability_figure, separability_plot
    from capsort.study.separability import DisplacementMap, smallest_separable_ratio

    Ca, h = np.array([0.05, 0.1, 0.2, 0.3]), np.array([0.015, 0.15, 0.3, 0.5])
    dy = 3.0 - 20.0 * Ca[:, None] + 1.0 * h[None, :]
    dy[3, 3] = np.nan
    m = DisplacementMap(Ca, h, dy)
    fig = separability_plot(m)
    left, right = fig.axes[0], fig.axes[1]  # the colour bar comes last
    assert len(left.lines[0].get_xdata()) == 15 and len(left.lines[1].get_xdata()) == 1
    curve = right.lines[0]
    tops = curve.get_xdata()
    assert len(tops) == 25
    np.testing.assert_allclose(curve.get_ydata()[-3],
                               smallest_separable_ratio(m, (0.015, tops[-3])).ratio)
    plt.close(fig)
    assert separability_figure(tmp_path / "s.png", m).stat().st_size > 10_000


def test_pair_separation_plot_draws_each_pairs_margin_by_device(tmp_path):
    """One panel per pair, one line per diffuser angle, the margins the analysis gives; a
    failed point is left out of its line."""
    from capsort.io.figures import pair_separation_figure, pair_separation_plot
    from capsort.study.separability import pair_separations

    rows = [{"status": "done", "scene.obstacle.radius": r, "scene.diffuser.angle_deg": t,
             "capsule.Ca": Ca, "outlet_dy": 3.0 - 10.0 * Ca * r / 2 - 0.01 * t}
            for r in (1.5, 2.0, 2.5) for t in (30.0, 60.0) for Ca in (0.05, 0.1, 0.15, 0.3)]
    rows[-1].update(status="failed", outlet_dy=None)  # r 2.5, θ 60, Ca 0.3
    by = ("scene.obstacle.radius", "scene.diffuser.angle_deg")
    fig = pair_separation_plot(rows, by)
    assert len(fig.axes) == 2 and all(len(ax.lines) == 3 for ax in fig.axes)  # 2 angles + 0
    expected = [r["margin 0.05/0.3"] for r in pair_separations(rows, by)
                if r[by[1]] == 30.0]
    np.testing.assert_allclose(fig.axes[0].lines[0].get_ydata(), expected, atol=1e-12)
    assert np.isnan(fig.axes[0].lines[1].get_ydata()[-1])  # the failed point
    plt.close(fig)
    assert pair_separation_figure(tmp_path / "d.png", rows, by).stat().st_size > 10_000
    with pytest.raises(ValueError, match="none of the pairs"):
        pair_separation_plot(rows, by, pairs=((0.05, 0.2),))
