"""Post-processing of sweeps: exit regions, their overlaps, separation verdicts.

Pure numpy; nothing here runs a simulation.  Conventions (DESIGN.md section 6):
lengths in capsule radii ``a``; a capsule leaves the device with its centre at
``outlet_dy`` above the mid-plane, and the region it occupies at the outlet is
modelled, as in the paper's outlet-displacement figure, by a circle of radius 1
(one capsule radius) around that centre in the outlet's (y, z) plane.  Two
capsules are sorted apart when their exit regions do not overlap, i.e. when
their outlet displacements differ by more than a diameter (2).

Tables are what :func:`capsort.study.sweep.run_sweep` writes: a list of row dicts,
a :class:`~capsort.study.sweep.SweepResult`, or the path of a ``results.csv`` (or of
the sweep's output directory).
"""

from __future__ import annotations

import csv
import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

#: Statuses of a run that count as finished: a sweep skips such a point on resume,
#: and only such rows enter the analysis.  The one copy (the sweep modules import it).
FINISHED = ("done", "steady")


# -------------------------------------------------------------------- circles
def _as_points(c) -> np.ndarray:
    """Centres as (..., 2) (y, z) arrays; a scalar is a y offset with z = 0."""
    c = np.asarray(c, dtype=float)
    if c.ndim == 0:
        return np.array([float(c), 0.0])
    if c.shape[-1] != 2:
        raise ValueError(f"a centre is a scalar y offset or a (y, z) pair; got shape {c.shape}")
    return c


def lens_area(d, radius: float = 1.0) -> np.ndarray:
    """Area of intersection of two circles of equal ``radius`` whose centres are ``d`` apart.

    ``A = 2 r² acos(d / 2r) − (d / 2) √(4 r² − d²)`` for ``d < 2r``, else 0
    (the two circular segments of the lens); ``A = π r²`` at ``d = 0``.

    Parameters
    ----------
    d : float or array
        Centre distance (same length unit as ``radius``), ``d >= 0``.
    radius : float

    Returns
    -------
    float or array (same shape as ``d``)
    """
    d = np.abs(np.asarray(d, dtype=float))
    r = float(radius)
    inside = d < 2 * r
    dc = np.where(inside, d, 0.0)  # keep sqrt/arccos in their domain where masked out
    area = 2 * r * r * np.arccos(dc / (2 * r)) - 0.5 * dc * np.sqrt(4 * r * r - dc * dc)
    area = np.where(inside, area, 0.0)
    return area[()] if area.ndim == 0 else area


def exit_overlap(c1, c2, radius: float = 1.0):
    """Area shared by the exit regions (circles of ``radius``) of two capsules.

    Parameters
    ----------
    c1, c2 : float or array_like
        Capsule centres at the outlet: scalars are y offsets from the
        mid-plane (``outlet_dy``); otherwise (y, z) pairs, arrays of shape
        (..., 2) broadcasting against each other.
    radius : float
        Radius of the exit region (default 1: one capsule radius).

    Returns
    -------
    float or array
        Intersection area in units of ``a²`` (π for coincident unit circles, 0
        once the centres are a diameter or more apart).
    """
    d = np.linalg.norm(_as_points(c1) - _as_points(c2), axis=-1)
    return lens_area(d, radius)


def overlap_fraction(c1, c2, radius: float = 1.0):
    """:func:`exit_overlap` as a fraction of one circle's area ``π r²`` (0 to 1)."""
    return exit_overlap(c1, c2, radius) / (math.pi * radius * radius)


@dataclass(frozen=True)
class Verdict:
    """Whether two capsules exit separated.

    Attributes
    ----------
    separated : bool
        ``distance > diameter``.
    distance : float
        ``|dy_a − dy_b|`` (units of ``a``).
    margin : float
        ``distance − diameter``: positive by how much they are separated,
        negative by how much their exit regions overlap along y.
    overlap_fraction : float
        Shared area of the exit circles (radius ``diameter/2``) over one circle's area.
    """

    separated: bool
    distance: float
    margin: float
    overlap_fraction: float

    def __bool__(self) -> bool:
        return self.separated


def separation_verdict(dy_a: float, dy_b: float, diameter: float = 2.0) -> Verdict:
    """Are two capsules sorted apart at the outlet?

    Parameters
    ----------
    dy_a, dy_b : float
        Outlet displacements from the mid-plane (units of ``a``).
    diameter : float
        Capsule diameter (default 2: the unit of length is the radius).

    Returns
    -------
    Verdict
        Separated if ``|dy_a − dy_b| > diameter`` (truthy then).
    """
    dist = abs(float(dy_a) - float(dy_b))
    return Verdict(separated=dist > diameter, distance=dist, margin=dist - diameter,
                   overlap_fraction=float(overlap_fraction(dy_a, dy_b, diameter / 2)))


# --------------------------------------------------------------------- tables
def _parse_cell(text: str) -> Any:
    if text == "":
        return None
    if text in ("true", "false"):
        return text == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def read_table(path: str | Path) -> list[dict]:
    """Rows of a sweep's ``results.csv`` (numbers parsed, empty cells ``None``).

    ``path`` may be the CSV file or the sweep's output directory.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "results.csv"
    with path.open(newline="") as fh:
        return [{k: _parse_cell(v) for k, v in row.items()} for row in csv.DictReader(fh)]


def as_rows(table) -> list[dict]:
    """A table as a list of row dicts (from rows, a SweepResult or a CSV path)."""
    if isinstance(table, str | Path):
        return read_table(table)
    rows = getattr(table, "rows", table)
    return [dict(r) for r in rows]


def _number(v) -> float:
    if isinstance(v, bool) or v is None:
        return math.nan
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def _usable(row: dict, keys) -> bool:
    """A finished row, not ``suspect`` (unresolved), with finite values for ``keys``."""
    ok = row.get("status", "done") in FINISHED and not row.get("suspect")
    return ok and all(math.isfinite(_number(row.get(k))) for k in keys)


def pairwise_overlaps(table, key: str | tuple[str, str] = "outlet_dy", radius: float = 1.0,
                      label: str = "name") -> list[dict]:
    """Exit-region overlap of every pair of points of a sweep table.

    Parameters
    ----------
    table : rows, SweepResult or path
    key : str or (str, str)
        Column of the outlet y offset, or the (y, z) columns of the outlet centre.
    radius : float
        Exit-region radius (default 1, so "separated" means more than a diameter apart).
    label : str
        Column naming the points in the result.

    Returns
    -------
    list of dict
        One entry per pair ``i < j`` of usable rows (finished, finite centre):
        ``a``, ``b`` (labels), ``distance``, ``overlap`` (area, units of
        ``a²``), ``overlap_fraction`` and ``separated`` (``distance > 2 radius``).
    """
    keys = (key,) if isinstance(key, str) else tuple(key)
    rows = [r for r in as_rows(table) if _usable(r, keys)]
    out = []
    for ra, rb in itertools.combinations(rows, 2):
        ca = [_number(ra[k]) for k in keys]
        cb = [_number(rb[k]) for k in keys]
        ca, cb = (ca[0], cb[0]) if len(keys) == 1 else (ca, cb)
        dist = float(np.linalg.norm(_as_points(ca) - _as_points(cb)))
        area = float(exit_overlap(ca, cb, radius))
        out.append(dict(a=ra.get(label), b=rb.get(label), distance=dist, overlap=area,
                        overlap_fraction=area / (math.pi * radius * radius),
                        separated=dist > 2 * radius))
    return out


def _group_order(group: tuple) -> tuple:
    """Sort key of a group: numbers by value, before anything else by text."""
    return tuple((0, _number(v), "") if math.isfinite(_number(v)) else (1, 0.0, str(v))
                 for v in group)


def outlet_dy_curve(table, by=("capsule.h_ini",), x: str = "capsule.Ca",
                    y: str = "outlet_dy") -> dict[tuple, tuple[np.ndarray, np.ndarray]]:
    """Outlet displacement against capillary number, one curve per group.

    Parameters
    ----------
    table : rows, SweepResult or path
    by : sequence of str
        Columns that define a curve (default the release offset ``capsule.h_ini``).
    x, y : str
        Abscissa (default ``capsule.Ca``) and ordinate (default ``outlet_dy``).

    Returns
    -------
    dict
        ``(value of by[0], ...) -> (x array, y array)`` sorted by ``x``; rows
        that failed or lack a finite ``x`` or ``y`` are left out.
    """
    by = (by,) if isinstance(by, str) else tuple(by)
    groups: dict[tuple, list[tuple[float, float]]] = {}
    for row in as_rows(table):
        if _usable(row, (x, y)):
            groups.setdefault(tuple(row.get(k) for k in by), []).append(
                (_number(row[x]), _number(row[y])))
    curves = {}
    for group in sorted(groups, key=_group_order):
        pts = np.array(sorted(groups[group]))
        curves[group] = (pts[:, 0], pts[:, 1])
    return curves
