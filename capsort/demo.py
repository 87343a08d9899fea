"""The built-in demo of ``capsort run`` (no case file): the paper's sorting test, coarse.

A stiff (Ca = 0.05) and a floppy (Ca = 0.3) capsule released side by side in
the sorting device (Zhu et al. 2014), each carried past the obstacle to the
outlet station, ending with the trajectory figure ``demo.png`` and a one-line
verdict on their separation.  The resolution is the coarsest that still
reaches the outlet (mesh 2.0/0.6, shortened inlet and diffuser; degree 10:
the floppy capsule wraps around the obstacle's rear corner, and at degree 6
and 8 its nodes are too sparse there and the step size falls to ~1e-5; the
stiff one steps with RKC2), so the numbers are qualitative: the README's
"Device runs" table gives the resolved ones.  The two runs go to two
processes at once (one core each); the mesh and the undisturbed flow are
built once, before, into the cache.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from capsort.solvers.flow import undisturbed_flow

from .api import run
from .io.case import load_case
from .io.figures import trajectory_figure
from .io.progress import setup_logging
from .scenes.meshes import build_mesh, stokes_operator
from .study.analysis import separation_verdict

log = logging.getLogger("capsort")

DEMO_CAPILLARY_NUMBERS = (0.05, 0.3)
THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def demo_case(Ca: float = 0.05) -> dict:
    """The demo's case for one capillary number (a dict, as a case file would give)."""
    return {
        "scene": {"kind": "device", "inlet_length": 8.0, "diffuser": {"length": 8.0},
                  "mesh": {"h_max": 2.0, "h_min": 0.6}},
        "capsule": {"Ca": Ca, "Cb": 0.01, "h_ini": 0.3},
        # the time scheme by default (auto): RKC2 for the stiff capsule, whose BS23 step
        # would sit at the explicit stability limit; BS23 for the floppy one
        "numerics": {"degree": 10, "t_end": 30.0},
        "output": {"snapshot_every": 1.0, "checkpoint_every": 5.0, "progress": "log"},
    }


def _run_one(case_data: dict, out: str):
    """Worker: one demo run (module level, so a process pool can pickle it)."""
    setup_logging()
    return run(load_case(case_data), out=out, progress="log")


def run_demo(out: str | Path, overrides=(), progress: str | None = None,
             workers: int | None = None) -> list:
    """Run the demo pair into ``out/Ca_<value>/`` and write ``out/demo.png``.

    Parameters
    ----------
    out : path of the demo directory
    overrides : ``key.path=value`` strings applied to both cases
    progress : unused (the two runs log lines; a bar per process would interleave)
    workers : processes (default: 2, or 1 on a one-core machine)

    Returns
    -------
    list of capsort.io.result.RunResult
    """
    out = Path(out)
    cases = [load_case(demo_case(Ca), overrides) for Ca in DEMO_CAPILLARY_NUMBERS]
    # Mesh, operator and undisturbed flow into the caches once, not once per process.
    first = cases[0]
    undisturbed_flow(stokes_operator(build_mesh(first), first.numerics.solver),
                     mean_velocity=1.0)
    workers = workers or min(len(cases), os.cpu_count() or 1)
    data = [c.model_dump(mode="json") for c in cases]
    dirs = [str(out / f"Ca_{c.capsule.Ca:g}") for c in cases]
    if workers > 1:
        # Fresh ("spawn") processes with one BLAS/OpenMP thread each: a fork of this
        # process, whose MKL/OpenMP pools the flow solve above has started, deadlocks
        # in its first threaded call; and two runs share the two cores.
        saved = {k: os.environ.get(k) for k in THREAD_VARIABLES}
        os.environ.update({k: "1" for k in THREAD_VARIABLES})
        try:
            with ProcessPoolExecutor(max_workers=workers,
                                     mp_context=multiprocessing.get_context("spawn")) as pool:
                results = list(pool.map(_run_one, data, dirs))
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
    else:
        results = [_run_one(d, o) for d, o in zip(data, dirs, strict=True)]
    runs = [dict(label=f"Ca = {r.summary['Ca']:g}", series=r.series, snapshots=r.snapshots)
            for r in results]
    trajectory_figure(out / "demo.png", runs, build_mesh(first).params,
                      station=results[0].summary.get("outlet_station"))
    dys = [r.summary.get("outlet_dy") for r in results]
    for r in results:
        s = r.summary
        log.info("Ca = %g: %s, outlet_dy = %s, %.0f s", s["Ca"], s["status"],
                 "-" if s.get("outlet_dy") is None else f"{s['outlet_dy']:.3f}",
                 s["wall_time_s"])
    if all(d is not None for d in dys):
        v = separation_verdict(dys[0], dys[1])
        log.info("separation at the outlet station: |dy| = %.3f, %s (exit regions overlap "
                 "%.0f %%)", v.distance, "separated" if v.separated else "not separated",
                 100 * v.overlap_fraction)
    return results
