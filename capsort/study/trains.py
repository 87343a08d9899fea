"""Capsules one behind the other: how much a neighbour moves each one's outlet_dy.

A sweep of runs with several capsules (``capsules:`` lists, e.g.
``cases/zhu2014/pair_spacing.sweep.yaml``) and the same capsules alone: for
every capsule of a multi-capsule run, its outlet displacement beside the lone
capsule's of the same ``Ca`` (and release offset), as a function of the gap
to the capsule ahead of or behind it.  Pure post-processing (no simulation).

Conventions: lengths ``a``; the *gap* ``s`` of a pair is the distance between
their surfaces along x at release, ``|Δx| − 2`` for spheres; a capsule's
*role* is ``leader`` (released downstream) or ``trailer``; its relative change
is ``(dy − dy_alone)/|dy_alone|``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from capsort.io.case import load_case
from capsort.io.placement import release_point

from .analysis import FINISHED

__all__ = ["capsule_rows", "spacing_effects", "lone_like_gap", "read_sweep_runs"]


def read_sweep_runs(directory: str | Path) -> list[dict]:
    """Every finished point of a sweep as ``{"Ca": [...], "x": [...], "h": [...],
    "outlet_dy": [...]}`` (one entry per capsule, in release order), from each point's
    ``case.yaml`` and ``summary.json``."""
    runs = []
    points = Path(directory) / "points"
    for point in sorted(points.iterdir()) if points.is_dir() else []:
        summary_file = point / "summary.json"
        if not summary_file.exists():
            continue
        summary = json.loads(summary_file.read_text())
        if str(summary.get("status", "")).split(":")[0] not in FINISHED:
            continue
        case = load_case(point / "case.yaml")
        members = case.members()
        dy = summary.get("outlet_dy")
        dy = dy if isinstance(dy, list) else [dy] * len(members)  # None: no station
        centres = [release_point(case.scene, c) for c in members]
        runs.append({"name": point.name, "Ca": [c.Ca for c in members],
                     "x": [p[0] for p in centres], "h": [p[1] for p in centres],
                     "outlet_dy": dy})
    return runs


def capsule_rows(runs: list[dict]) -> list[dict]:
    """One row per capsule of every two-capsule run, with its lone reference.

    ``runs``: as :func:`read_sweep_runs` gives.  The one-capsule runs are
    the references, matched by ``Ca`` and release point ``(x, h)``: a capsule
    released farther up a duct has longer to migrate across it, so a trailer
    is compared with a lone capsule released where it was.  Rows: ``Ca``,
    ``role``, ``neighbour_Ca``, ``gap``, ``outlet_dy``, ``alone``, ``change``
    (relative; None where either value is missing).
    """
    def key(r, k):
        return r["Ca"][k], round(r["x"][k], 9), round(r["h"][k], 9)

    alone = {key(r, 0): r["outlet_dy"][0] for r in runs if len(r["Ca"]) == 1}
    rows = []
    for r in runs:
        if len(r["Ca"]) != 2:
            continue
        lead = int(np.argmax(r["x"]))
        gap = abs(r["x"][0] - r["x"][1]) - 2.0
        for k in range(2):
            ref = alone.get(key(r, k))
            dy = r["outlet_dy"][k]
            change = None if ref is None or dy is None else (dy - ref) / abs(ref)
            rows.append({"Ca": r["Ca"][k], "role": "leader" if k == lead else "trailer",
                         "neighbour_Ca": r["Ca"][1 - k], "gap": gap, "outlet_dy": dy,
                         "alone": ref, "change": change})
    return sorted(rows, key=lambda r: (r["role"], r["Ca"], r["gap"]))


def spacing_effects(rows: list[dict]) -> dict:
    """The rows of :func:`capsule_rows` grouped by (role, Ca, neighbour_Ca): gaps and changes."""
    groups: dict = {}
    for r in rows:
        g = groups.setdefault((r["role"], r["Ca"], r["neighbour_Ca"]), {"gap": [], "change": []})
        g["gap"].append(r["gap"])
        g["change"].append(np.nan if r["change"] is None else r["change"])
    return {k: {"gap": np.asarray(v["gap"]), "change": np.asarray(v["change"])}
            for k, v in groups.items()}


def lone_like_gap(gaps, changes, tol: float = 0.02) -> float | None:
    """The smallest swept gap from which on every change is within ``tol`` (None: none is).

    A missing value (NaN) at a gap counts as not within; ``tol`` is relative
    (0.02: issue #15's "within 2 %").
    """
    gaps, changes = np.asarray(gaps, dtype=float), np.asarray(changes, dtype=float)
    order = np.argsort(gaps)
    gaps, ok = gaps[order], np.abs(changes[order]) <= tol  # NaN compares False
    for i in range(len(gaps)):
        if np.all(ok[i:]):
            return float(gaps[i])
    return None
