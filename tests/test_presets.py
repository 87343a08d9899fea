"""Accuracy presets (``numerics.preset``): what they fill in, and that explicit keys win.

These check the schema's bookkeeping, not physics: the presets' errors are measured
by ``benchmarks/bench_trajectory.py`` (``benchmarks/results/presets.md``).
"""

import pytest

import capsort
from capsort.io.case import CaseError
from capsort.presets import (
    DEGREE,
    DEGREE_FOR_CA,
    EXPECTED_ERROR,
    MESH,
    STEP_TOL,
    apply_preset,
    expected_error,
)
from capsort.study.sweep import load_sweep


def _resolution(data, sets=()):
    case = capsort.load_case(data, list(sets))
    return case.numerics.preset, case.numerics.degree, (case.scene.mesh.h_max,
                                                        case.scene.mesh.h_min)


@pytest.mark.parametrize("preset", ["draft", "standard", "fine"])
def test_preset_fills_the_resolution_per_scene(preset):
    """A stiff capsule in the device and the duct gets the preset's degree, step
    tolerance and mesh; in shear the shear degree and the scene's relative tolerance
    (no mesh is built there)."""
    meshed, shear = DEGREE[preset]
    for kind in ("device", "duct"):
        data = {"scene": {"kind": kind}, "numerics": {"preset": preset}}
        assert _resolution(data) == (preset, meshed, MESH)
        # filled by the preset, not the schema's default (which is the same mesh)
        assert apply_preset(data)["scene"]["mesh"] == {"h_max": MESH[0], "h_min": MESH[1]}
        assert capsort.load_case(data).numerics.step_tol == STEP_TOL[preset]
    data = {"scene": {"kind": "shear"}, "numerics": {"preset": preset}}
    assert _resolution(data)[:2] == (preset, shear)
    assert capsort.load_case(data).numerics.step_tol is None


def test_standard_is_the_default_and_soft_capsules_get_the_degree_they_need():
    """No preset named: standard.  In the device a soft capsule's degree is raised to
    the one it gets round the obstacle with; not in a duct or a device without one."""
    assert _resolution({})[:2] == ("standard", DEGREE["standard"][0])
    for Ca in (0.05, 0.15, 0.2, 0.3):
        need = next(p for ca_max, p in DEGREE_FOR_CA if Ca <= ca_max)
        degree = _resolution({"capsule": {"Ca": Ca}, "numerics": {"preset": "draft"}})[1]
        assert degree == max(DEGREE["draft"][0], need)
        duct = {"scene": {"kind": "duct"}, "capsule": {"Ca": Ca}, "numerics": {"preset": "draft"}}
        assert _resolution(duct)[1] == DEGREE["draft"][0]
        bare = {"scene": {"obstacle": {"shape": "none"}}, "capsule": {"Ca": Ca},
                "numerics": {"preset": "draft"}}
        assert _resolution(bare)[1] == DEGREE["draft"][0]
    assert _resolution({"capsule": {"Ca": 0.3}}, ["numerics.preset=fine"])[1] == 18


def test_explicit_keys_override_the_preset_and_the_summary_says_so():
    """A key in the file or a ``--set`` wins; the summary then reports no expected
    error and names the keys that differ from the preset's."""
    case = capsort.load_case({"numerics": {"degree": 8}}, ["scene.mesh.h_min=0.4"])
    assert (case.numerics.degree, case.scene.mesh.h_min, case.scene.mesh.h_max) == (8, 0.4, 1.6)
    info = expected_error(case)
    assert info["expected_error"] is None
    assert info["resolution_overridden"] == ["numerics.degree", "scene.mesh.h_min"]
    plain = expected_error(capsort.load_case({"numerics": {"preset": "draft"}}))
    assert plain["preset"] == "draft" and plain["resolution_overridden"] == []
    # the measured bound is reported, and it orders the presets as their resolution does
    bounds = [expected_error(capsort.load_case({"numerics": {"preset": name}}))["expected_error"]
              for name in ("draft", "standard", "fine")]
    assert bounds == [EXPECTED_ERROR["device"][n] for n in ("draft", "standard", "fine")]
    assert bounds[0] > bounds[1] >= bounds[2] > 0


def test_a_validated_case_keeps_its_resolution_when_read_again():
    """``case.yaml`` of a run (what resume reads) and a sweep point hold every key, so a
    preset is applied once: re-reading a soft capsule's case keeps its degree."""
    case = capsort.load_case({"capsule": {"Ca": 0.3}, "numerics": {"preset": "draft"}})
    again = capsort.load_case(case.model_dump(mode="json"))
    assert again == case and again.numerics.degree == 16


def test_sweep_points_get_their_own_capillary_numbers_degree():
    """A sweep over Ca applies the preset per point (each point's case is built from
    the base dict with its values set, then validated)."""
    sweep = load_sweep({"base": {"numerics": {"preset": "draft"}},
                        "vary": {"capsule.Ca": [0.05, 0.2, 0.3]}})
    degrees = [p.case_data["numerics"]["degree"] for p in sweep.points]
    assert degrees == [10, 14, 16]


def test_an_unknown_preset_is_a_one_line_error_naming_the_key():
    with pytest.raises(CaseError, match=r"numerics\.preset: .*'draft', 'standard' or 'fine'"):
        capsort.load_case({"numerics": {"preset": "rough"}})


def test_degree_limit_recovers_geometric_and_alternating_sequences():
    """The reference's extrapolation (benchmarks/bench_trajectory.py) is exact for
    ``y∞ + C ρ^k`` of either sign of ``ρ`` and its bound contains the limit; a sequence
    whose changes do not shrink falls back to the highest degree with its last change."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from bench_trajectory import degree_limit

    for rho in (0.4, -0.8):
        seq = {p: 0.94 + 0.01 * rho ** ((p - 14) // 2) for p in (14, 16, 18, 20)}
        limit, bound, how = degree_limit(seq)
        assert limit == pytest.approx(0.94, abs=1e-12)
        assert ("alternating" in how) == (rho < 0) and "16, 18, 20" in how
    # a perturbed alternating sequence (the amplitude not exactly geometric): its limit
    # lies between the last two values, and the bound covers that whole interval
    seq = {16: 0.9430, 18: 0.9366, 20: 0.9415}
    limit, bound, _ = degree_limit(seq)
    assert min(seq[18], seq[20]) < limit < max(seq[18], seq[20])
    assert bound == pytest.approx(max(abs(limit - seq[18]), abs(limit - seq[20])))
    limit, bound, how = degree_limit({14: 0.93, 16: 0.95, 18: 0.92})
    assert limit == 0.92 and bound == pytest.approx(0.03) and "not converging" in how


def test_preset_bound_takes_the_worse_orientation(tmp_path):
    """benchmarks/bench_trajectory.py on synthetic run directories: a preset's run with
    its grid turned (``..._polex``) is a second row and the bound takes the worse of
    the two orientations; a turned run at a reference-only degree is a check whose
    shift is added to every bound; a missing turned run bounds nothing."""
    import json
    import math
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from bench_trajectory import device_degree, device_tables

    def run(name, y):
        (tmp_path / name).mkdir()
        (tmp_path / name / "summary.json").write_text(json.dumps(dict(
            outlet_dy=y, stop_reason="outlet", wall_time_s=1.0, steps=1,
            rhs_evaluations=1, time_scheme="rkc2")))

    limit = 1.0  # both capsules: degrees 16 / 18 / 20 converge geometrically (ρ = 0.5) to it
    for name in ("stiff", "floppy"):
        for p, y in ((16, 1.004), (18, 1.002), (20, 1.001)):
            run(f"{name}_p{p}", y)
    p16 = device_degree("standard", 0.2)
    assert p16 == 16
    run("floppy_p16_polex", 0.990)  # standard, turned: −1.0 %
    lines, errors = device_tables(tmp_path, False, degrees=(16, 18, 20))
    bound = 0.001 / limit  # the tail of the geometric sequence
    assert errors["standard"] == pytest.approx(0.010 + bound)
    assert any("standard (pole x)" in line and "-1.00%" in line for line in lines)
    run("stiff_p20_polex", 1.003)  # the reference degree turned: +0.2 % on every bound
    _, errors = device_tables(tmp_path, False, degrees=(16, 18, 20))
    assert errors["standard"] == pytest.approx(0.010 + bound + 0.002 / 1.001)
    assert errors["fine"] == math.inf  # its own run (step_tol 1e-4) was not made
