"""The built-in demo of ``capsort run`` (no case file).

Until the device coupling lands (issue 5), the demo is the classic validation
of the capsule model: a stiff (Ca = 0.05) and a floppy (Ca = 0.3) neo-Hookean
capsule in unbounded simple shear at a coarse degree, reported against the
small-deformation theory D = (25/12) Ca (valid for the stiff one only).
"""

from __future__ import annotations

import logging
from pathlib import Path

from .case import load_case

log = logging.getLogger("capsort")

DEMO_CAPILLARY_NUMBERS = (0.05, 0.3)


def demo_case(Ca: float = 0.05) -> dict:
    """The demo's case for one capillary number (a dict, as a case file would give)."""
    return {
        "scene": {"kind": "shear"},
        "capsule": {"Ca": Ca, "Cb": 0.0, "law": "neo_hookean"},
        "numerics": {"degree": 10, "t_end": 8.0},
        "output": {"snapshot_every": 0.5},
    }


def run_demo(out: str | Path, overrides=(), progress: str | None = None) -> list:
    """Run the demo into ``out/Ca_<value>/`` and a comparison figure ``out/demo.png``."""
    from .figures import compare_deformation
    from .runner import run

    out = Path(out)
    results = []
    for Ca in DEMO_CAPILLARY_NUMBERS:
        case = load_case(demo_case(Ca), overrides)
        res = run(case, out=out / f"Ca_{Ca:g}", progress=progress)
        D = res.summary["steady_taylor_D"]
        log.info("Ca = %g: steady D = %.4f (small-deformation theory 25/12 Ca = %.4f)",
                 Ca, D, 25 / 12 * Ca)
        results.append(res)
    compare_deformation(out / "demo.png", results)
    return results
