"""Case validation and the CLI's contract for bad input: exit status 2, one clear line."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from capsort.cli import main
from capsort.io.case import load_case
from capsort.io.case_input import CaseError, yaml_load
from capsort.io.output import atomic_path

ROOT = Path(__file__).resolve().parents[1]


def write(tmp_path, text, name="case.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def run_cli(args, capsys):
    code = main(args)
    err = capsys.readouterr().err.strip()
    return code, err


def test_yaml_reads_exponent_without_dot_as_float():
    assert yaml_load("a: 1e-4\nb: 2E+3\nc: 1.5\nd: abc") == {"a": 1e-4, "b": 2000.0, "c": 1.5,
                                                             "d": "abc"}


def test_all_shipped_cases_validate():
    from capsort.study.sweep import load_sweep

    for path in sorted((ROOT / "cases").rglob("*.yaml")):
        if path.name.endswith(".sweep.yaml"):
            load_sweep(path)
            continue
        case = load_case(path)
        assert case.scene.kind in ("device", "duct", "shear", "free", "mesh"), path


def test_demo_is_the_device_pair():
    """The built-in demo is a stiff and a floppy capsule through the sorting device."""
    from capsort.demo import DEMO_CAPILLARY_NUMBERS, demo_case

    cases = [load_case(demo_case(Ca)) for Ca in DEMO_CAPILLARY_NUMBERS]
    assert [c.scene.kind for c in cases] == ["device", "device"]
    assert sorted(c.capsule.Ca for c in cases) == [0.05, 0.3]
    # the resolved near-wall treatment, as every case gets by default: no volume top-up
    assert all(c.numerics.wall_images and not c.numerics.volume_correction for c in cases)
    # the time scheme chosen from the membrane's stiffness: RKC2 for the stiff capsule
    # (BS23's stable step 2.51/ρ ≈ 0.012 there), BS23 for the floppy one (≈ 0.07, near
    # the accurate step)
    from capsort.scenes.bounded import setup

    assert all(c.numerics.time_scheme == "auto" for c in cases)
    schemes = [setup(c, progress="none").stepping.scheme for c in cases]
    assert schemes == ["rkc2", "bs23"]


def test_overrides_apply_and_validate():
    case = load_case(ROOT / "cases" / "device.yaml", ["capsule.Ca=0.3", "numerics.dt=1e-3"])
    assert case.capsule.Ca == 0.3 and case.numerics.dt == 1e-3
    with pytest.raises(CaseError, match=r"capsule\.Ca"):
        load_case(ROOT / "cases" / "device.yaml", ["capsule.Ca=0"])


@pytest.mark.parametrize(
    "text, key",
    [
        ("capsule: {Ca: 0.05, colour: red}\n", "capsule.colour: unknown key"),
        ("scene: {kind: device, inlet_length: -3}\n", "scene.inlet_length"),
        ("scene: {kind: device, obstacle: {radius: 4.5}}\n", "scene.obstacle.radius"),
        ("capsule: {Ca: -0.1}\n", "capsule.Ca"),
        ("capsule: {Ca: 0}\n", "capsule.Ca"),
        ("capsule: {h_ini: 3.5}\n", "capsule.h_ini"),
        ("scene: {kind: mesh}\n", "scene.file"),
        ("scene: {kind: mesh, file: nowhere.msh}\n", "nowhere.msh"),
        ("numerics: {degree: two}\n", "numerics.degree"),
        ("numerics: {ggem_alpha: -1}\n", "numerics.ggem_alpha"),
        ("scene: {z_periodic: true}\nnumerics: {ggem_alpha: 0}\n", "numerics.ggem_alpha"),
        ("scene: {z_periodic: true}\n", "numerics.wall_images"),
        ("scene: [1, 2\n", "not valid YAML"),
    ],
)
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, text, key):
    case = write(tmp_path, text)
    code, err = run_cli(["check", str(case)], capsys)
    assert code == 2
    assert len(err.splitlines()) == 1, err
    assert key in err
    if ".msh" not in key:  # schema errors name the case file; a mesh error names the mesh file
        assert str(case) in err


def test_missing_case_file_exits_2(tmp_path, capsys):
    code, err = run_cli(["check", str(tmp_path / "absent.yaml")], capsys)
    assert code == 2 and "absent.yaml" in err and len(err.splitlines()) == 1


def test_unwritable_output_dir_exits_2(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    case = write(tmp_path, "scene: {kind: shear}\ncapsule: {Ca: 0.1, Cb: 0}\n")
    code, err = run_cli(["run", str(case), "-o", str(blocker / "run")], capsys)
    assert code == 2 and "not writable" in err and len(err.splitlines()) == 1


def test_subprocess_prints_no_traceback(tmp_path):
    case = write(tmp_path, "capsule: {Ca: -1}\n")
    proc = subprocess.run([sys.executable, "-m", "capsort.cli", "check", str(case)],
                          capture_output=True, text=True, env={**os.environ, "PYTHONPATH": ""})
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_atomic_write_interrupted_leaves_previous_file(tmp_path):
    target = tmp_path / "summary.json"
    target.write_text('{"status": "old"}')
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text('{"status": "half')
        raise RuntimeError("killed mid-write")
    assert target.read_text() == '{"status": "old"}'
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]


def test_mesh_file_without_inlet_group_exits_2(tmp_path, capsys):
    """A user's mesh with a flow carries the groups inlet, outlet and wall (a closed
    container only wall): an outlet without an inlet is refused, the error names it."""
    import gmsh

    msh = tmp_path / "no_inlet.msh"
    gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("no_inlet")
        box = gmsh.model.occ.addBox(0, 0, 0, 4, 2, 2)
        gmsh.model.occ.synchronize()
        faces = [t for _, t in gmsh.model.getBoundary([(3, box)], oriented=False)]
        gmsh.model.addPhysicalGroup(2, faces[:1], name="outlet")
        gmsh.model.addPhysicalGroup(2, faces[1:], name="wall")
        gmsh.model.addPhysicalGroup(3, [box], name="fluid")
        gmsh.option.setNumber("Mesh.MeshSizeMax", 1.0)
        gmsh.model.mesh.generate(3)
        gmsh.write(str(msh))
    finally:
        gmsh.finalize()
    case = write(tmp_path, f"scene: {{kind: mesh, file: {msh.name}}}\n")
    code, err = run_cli(["check", str(case)], capsys)
    assert code == 2 and len(err.splitlines()) == 1
    assert "inlet" in err and "no_inlet.msh" in err


def test_device_mesh_refines_the_obstacle_only_where_h_min_is_coarser():
    """``h_edge`` and ``h_obstacle`` ``auto`` (the default) ask the builder for 0.08 at the
    rear corners and 0.35 in the band only where ``h_min`` is coarser; ``null`` asks for
    neither; an explicit size at or above ``h_min`` is a case error naming the key."""
    from capsort.io.placement import mesh_request

    def local(*sets):
        params = mesh_request(load_case({"scene": {"kind": "device"}}, list(sets)).scene)[1]
        return {k: params[k] for k in ("h_edge", "h_obstacle") if k in params}

    assert local("scene.mesh.h_min=0.5", "scene.mesh.h_max=1.6") == {"h_edge": 0.08,
                                                                     "h_obstacle": 0.35}
    assert local() == {"h_edge": 0.08, "h_obstacle": 0.35}  # the presets' 1.6/0.5
    assert local("scene.mesh.h_min=0.25") == {"h_edge": 0.08}  # no band
    assert local("scene.mesh.h_min=0.06") == {}
    assert local("scene.mesh.h_min=0.5", "scene.mesh.h_max=1.6", "scene.mesh.h_edge=null",
                 "scene.mesh.h_obstacle=0.3") == {"h_obstacle": 0.3}
    with pytest.raises(CaseError, match=r"scene\.mesh\.h_obstacle"):
        load_case({"scene": {"kind": "device"}},
                  ["scene.mesh.h_min=0.25", "scene.mesh.h_obstacle=0.25"])


def test_a_suspect_run_exits_0_and_says_why_on_stderr(capsys):
    """A finished but unresolved run is not a failure (exit 0), and not silent either."""
    from types import SimpleNamespace

    from capsort.cli import _report

    s = dict(status="done", stop_reason="outlet", outlet_dy=0.61,
             suspect="volume drift 12.4 % beyond 2 %: the shape outgrew its resolution")
    assert _report(SimpleNamespace(summary=s), "runs/x") == 0
    out, err = capsys.readouterr()
    assert "outlet_dy = 0.61" in out and "suspect result: volume drift 12.4 %" in err
    assert _report(SimpleNamespace(summary={**s, "suspect": None}), "runs/x") == 0
    assert "suspect" not in capsys.readouterr().err


def test_a_terminated_run_writes_its_summary_and_keeps_its_checkpoint(tmp_path):
    """SIGTERM (a batch system's kill) ends ``capsort run`` as Ctrl-C does: exit status 1,
    a ``summary.json`` with ``status: interrupted`` and the time reached, the checkpoint
    kept, and stderr naming the command that continues it."""
    import json
    import signal
    import time

    import yaml

    case = tmp_path / "shear.yaml"
    case.write_text(yaml.safe_dump({
        "scene": {"kind": "shear"}, "capsule": {"Ca": 0.05, "Cb": 0.0},
        "numerics": {"degree": 8, "t_end": 1000.0},
        "output": {"checkpoint_every": 1000.0, "vtk": False, "figures": False,
                   "progress": "none"}}))
    run = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "capsort.cli", "run", str(case), "-o",
                             str(run)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.monotonic() + 120.0
    while not (run / "checkpoint.h5").exists():  # written when the run starts stepping
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.1)
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1, err
    summary = json.loads((run / "summary.json").read_text())
    assert summary["status"] == "interrupted" and 0.0 < summary["t_end"] < 1000.0
    assert (run / "checkpoint.h5").exists()
    assert f"capsort resume {run}" in err and "Traceback" not in err
