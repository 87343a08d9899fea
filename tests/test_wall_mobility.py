"""A rigid-limit capsule near a plane wall moves like a rigid sphere (exact mobilities).

The capsule is driven by ``capsule.body_force`` in a closed box (a user mesh
with only a ``wall`` group; the far walls are 200 radii away, which by the
method of reflections changes the resistance by 0.3–0.6 %) and compared
with Brenner (1961) for the approach normal to the wall and Goldman, Cox &
Brenner (1967) / O'Neill (1964) for the torque-free motion parallel to it
(:mod:`capsort.solvers.sphere_wall`).  Tolerances are the issue's: 2 % for
gaps ≥ 0.1 a, 5 % down to 0.05 a.  The capsule must be stiff for its film not
to deform (``benchmarks/bench_wall_mobility.py``: normal approach at δ = 0.1
is 61 % too fast at Ca = 0.005, 8 % at 1e-3, 2.46 % at 2e-4 and 1.98 % at 1e-4,
the elastohydrodynamic flattening ∝ Ca), so the normal cases run at
``Ca = 1e-3 δ`` (at most 1e-3); the parallel motion is insensitive to it (Ca = 1e-3).
Measured (p = 12, box 400): parallel −0.05, −0.07, +0.07, +0.90, +3.50 % at
δ = 1, 0.5, 0.2, 0.1, 0.05; normal −0.19, −0.07, +0.59 % at δ = 1, 0.5, 0.2
(Ca 2e-3 δ) and +1.98 % at 0.1 (Ca 1e-4).
The full table (gaps 0.05–1, both directions) is ``-m slow`` and the
benchmark; the default suite runs the parallel case at δ = 0.1.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from bench_wall_mobility import box_file, case, measure  # noqa: E402


@pytest.fixture(scope="module")
def box(tmp_path_factory):
    return box_file(tmp_path_factory.mktemp("wall_box"))


def check(box, direction, gap, degree=12, t_end=None):
    Ca = 1e-3 if direction == "parallel" else min(1e-3, 1e-3 * gap)
    t_end = t_end or (0.12 if direction == "normal" else 0.06)
    row = measure(case(box, gap, direction, degree, Ca, t_end, images=True), direction)
    tol = 0.02 if gap >= 0.1 else 0.05
    assert row["status"] == "done"
    assert abs(row["ratio"] - 1.0) < tol, row
    return row


def test_parallel_mobility_at_a_tenth_of_a_radius(box):
    """Torque-free translation parallel to the wall at δ = 0.1, p = 10, t = 0.05."""
    check(box, "parallel", 0.1, degree=10, t_end=0.05)


@pytest.mark.slow
@pytest.mark.parametrize("gap", [0.5, 0.2, 0.1, 0.05])
def test_parallel_mobility(box, gap):
    check(box, "parallel", gap)


@pytest.mark.slow
@pytest.mark.parametrize("gap", [0.5, 0.2, 0.1, 0.05])
def test_normal_mobility(box, gap):
    check(box, "normal", gap)
