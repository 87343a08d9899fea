"""``capsort report``: the tables are rebuilt from the outputs alone and say what they hold."""

from __future__ import annotations

import json

import numpy as np
import pytest

from capsort.cli import main
from capsort.study.report import report, sweep_markdown
from capsort.study.separability import displacement_map, separability_table

CA = (0.05, 0.1, 0.2, 0.3)
H = (0.015, 0.15, 0.3)


def write_sweep(directory, failed=("Ca=0.3_h=0.3",)):
    directory.mkdir(parents=True, exist_ok=True)
    lines = ["name,capsule.Ca,capsule.h_ini,status,message,wall_time_s,outlet_dy"]
    for Ca in CA:
        for h in H:
            name = f"Ca={Ca:g}_h={h:g}"
            if name in failed:
                lines.append(f"{name},{Ca},{h},failed,volume collapse at t = 9.1,42.0,")
            else:
                lines.append(f"{name},{Ca},{h},done,,100.0,{4.0 - 10 * Ca + h:.6f}")
    (directory / "results.csv").write_text("\n".join(lines) + "\n")
    (directory / "sweep.json").write_text(json.dumps({
        "sweep": "map.yaml", "varied": ["capsule.Ca", "capsule.h_ini"], "finished": True,
        "n_points": len(CA) * len(H), "wall_time_s": 654.0, "scheduler": "LocalCluster(2)"}))
    return directory


def test_sweep_report_lists_time_failures_and_separability(tmp_path):
    d = write_sweep(tmp_path / "map")
    text = sweep_markdown(d)
    assert "11 of 12 points finished" in text and "took 654 s" in text
    assert "(1142 s of runs in all)" in text  # 11 × 100 + 42
    assert "- Ca=0.3_h=0.3: volume collapse at t = 9.1" in text
    rows = separability_table(displacement_map(d), [(0.015, h) for h in H])
    for r in rows:  # the table's numbers are the analysis's
        ratio = "none in the swept Ca" if np.isnan(r["ratio"]) else f"{r['ratio']:.3f}"
        assert f"| {r['spread']} | {ratio} |" in text
    assert "unknown" in text  # the margin over the failed point's cell
    assert f"{rows[0]['margin 0.05/0.3']:+.3f}" in text


def test_report_command_writes_markdown_and_rejects_other_directories(tmp_path, capsys):
    d = write_sweep(tmp_path / "map")
    out = tmp_path / "report.md"
    assert main(["report", str(d), "--md", str(out)]) == 0
    assert out.read_text() == report([d])
    assert main(["report", str(tmp_path / "nothing")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nothing" in err[0] and "neither a run" in err[0]


def test_margin_sign_matches_the_exit_positions(tmp_path):
    """dy = 4 − 10 Ca + h: over [0.015, 0.15] Ca 0.05 exits at least 2.5 − 0.135 above
    Ca 0.3, so the margin is 2.365 − 2; the best ratio is then finite."""
    m = displacement_map(write_sweep(tmp_path / "map", failed=()))
    (row,) = separability_table(m, [(0.015, 0.15)])
    assert row["margin 0.05/0.3"] == pytest.approx(2.5 - 0.135 - 2.0, abs=1e-12)
    assert np.isfinite(row["ratio"])


def test_run_rows_show_what_the_run_has(tmp_path):
    """A shear run has no mesh and no release offset: the row says so, and shows its D,
    wall time and cost split as summary.json has them."""
    from capsort.api import save_case
    from capsort.io.case import load_case
    from capsort.io.output import RunFiles
    from capsort.study.report import run_row, runs_markdown

    run = tmp_path / "shear"
    save_case(run, load_case({"scene": {"kind": "shear"}, "capsule": {"Ca": 0.15}}))
    n = 5
    RunFiles(run).write_result(dict(t=np.linspace(0, 1, n), centroid=np.zeros((n, 3)),
                                    taylor_D=np.full(n, 0.27), area=np.full(n, 12.6),
                                    max_tension=np.ones(n), max_energy=np.ones(n),
                                    volume=np.ones(n), inclination=np.zeros(n),
                                    extent=np.ones((n, 3))), [])
    (run / "summary.json").write_text(json.dumps({
        "status": "done", "stop_reason": "steady", "wall_time_s": 4.0, "steps": 95,
        "rhs_evaluations": 292, "taylor_D": 0.2718, "preset": "standard",
        "expected_error": 0.00011, "cost_s": {"single_layer": 3.0}}))
    row = run_row(run)
    assert row["mesh"] == "–" and row["h_ini"] is None and row["split"]["single layer"] == 0.75
    line = runs_markdown([row]).splitlines()[2]
    assert line.startswith("| shear | 0.15 | – | standard |") and "| 0.2718 |" in line
    assert "| 75% |" in line and "| 0.01% |" in line


def test_design_sweep_report_tabulates_pairs_by_device(tmp_path):
    """A sweep over a device key and Ca (no h_ini): the report adds the pairs' gaps by device,
    the same numbers as capsort.study.separability.pair_separations."""
    d = tmp_path / "design"
    d.mkdir()
    lines = ["name,scene.obstacle.radius,capsule.Ca,status,message,wall_time_s,outlet_dy"]
    for r in (1.5, 2.0, 2.5):
        for Ca in (0.05, 0.1, 0.15, 0.3):
            failed = r == 2.5 and Ca == 0.05
            lines.append(f"r{r}_Ca{Ca},{r},{Ca},{'stuck' if failed else 'done'},"
                         f"{'stuck at the obstacle' if failed else ''},10.0,"
                         f"{'' if failed else f'{r + 1 - 8 * Ca:.6f}'}")
    (d / "results.csv").write_text("\n".join(lines) + "\n")
    (d / "sweep.json").write_text(json.dumps({
        "sweep": "design.yaml", "varied": ["scene.obstacle.radius", "capsule.Ca"],
        "finished": True, "n_points": 12, "wall_time_s": 60.0, "scheduler": "LocalCluster(2)"}))
    text = sweep_markdown(d)
    assert "| radius | dy 0.05 | dy 0.3 | gap 0.05/0.3 | margin 0.05/0.3 |" in text
    assert "| 1.5 | 2.100 | 0.100 | 2.000 | +0.000 |" in text  # gap 8 × 0.25
    assert "| 2.5 | no value | 1.100 | no value | no value |" in text
    assert "- r2.5_Ca0.05: stuck at the obstacle" in text


def test_sweep_report_shows_each_capsule_of_a_pair(tmp_path):
    """A point of two capsules has outlet_dy_0, outlet_dy_1 columns and no outlet_dy: the
    points table shows both values, not a missing one."""
    d = tmp_path / "pairs"
    d.mkdir()
    (d / "results.csv").write_text(
        "name,status,message,wall_time_s,outlet_dy,outlet_dy_0,outlet_dy_1,taylor_D\n"
        "lone,done,,10.0,2.7350,,,0.0099\n"
        "pair,done,,20.0,,2.7762,0.8521,\n")
    (d / "sweep.json").write_text(json.dumps({"sweep": "pairs.yaml", "varied": [],
                                              "finished": True, "n_points": 2}))
    text = sweep_markdown(d)
    assert "| lone | done | 2.7350 | 0.0099 | 10 |" in text
    assert "| pair | done | 2.7762, 0.8521 | – | 20 |" in text


def test_suspect_points_are_flagged_and_kept_out_of_the_map(tmp_path):
    """A finished point whose run lost its volume (``suspect``) shows as such, is listed
    with the reason, and its outlet_dy does not enter the displacement map."""
    d = write_sweep(tmp_path / "map", failed=())
    lines = (d / "results.csv").read_text().splitlines()
    lines[0] += ",suspect"
    lines[1:] = [ln + ("," + "volume drift 12.4 % beyond 2 %" if ln.startswith("Ca=0.3_h=0.3,")
                       else ",") for ln in lines[1:]]
    (d / "results.csv").write_text("\n".join(lines) + "\n")
    text = sweep_markdown(d)
    assert "| done (suspect) |" in text and text.count("(suspect)") == 1
    assert "- Ca=0.3_h=0.3: volume drift 12.4 % beyond 2 %" in text
    dmap = displacement_map(d)
    i, j = list(dmap.Ca).index(0.3), list(dmap.h).index(0.3)
    assert np.isnan(dmap.dy[i, j]) and np.isfinite(dmap.dy[0, 0])
