"""Threads of one run: how many it uses, and the thread pools that must not spin against them.

A run threads the spherical-harmonic transforms (ducc0) and the compiled pair
loops of the GGEM short range and the wall distance (numba, ``prange`` over
targets; each target's sum keeps its order, so the result does not depend on
the thread count).  MKL's PARDISO threads the FE back-substitution by itself
(0.059 s on two threads against 0.093 s on one for the paper's device at the
standard preset, ``benchmarks/results/threads.md``).

What has to be kept in check is idle spinning: OpenBLAS, which numpy calls for
the norms and dot products of the solver's vectors, busy-waits on every core
for a while after each call, and a ducc0 transform started within that time
runs at the speed of one thread or slower (measured: the single layer of a
degree-16 capsule took 0.047 s right after an FE solve, 0.031 s otherwise, 0.045
s on one thread).  Those vectors are small, so OpenBLAS gets one thread.
"""

from __future__ import annotations

import os

__all__ = ["available_cores", "resolve_threads", "use_threads", "with_threads"]


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity where the OS reports it)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not on Linux
        return os.cpu_count() or 1


def resolve_threads(setting: int | str) -> int:
    """The thread count of ``numerics.nthreads``: a number, or ``"auto"``.

    ``"auto"`` is the cores available, capped by ``OMP_NUM_THREADS`` where it is
    set (the sweep's workers and the demo's two processes set it to 1: one run
    per core).
    """
    if setting != "auto":
        return int(setting)
    n = available_cores()
    cap = os.environ.get("OMP_NUM_THREADS", "")
    if cap.strip().isdigit() and int(cap) >= 1:
        n = min(n, int(cap))
    return max(n, 1)


def use_threads(setting: int | str) -> int:
    """Set this process's compiled loops to ``setting`` threads and OpenBLAS to one.

    Returns the thread count (for ducc0, which takes it per call).  Process-wide:
    one run per process, as the CLI, the sweeps and the demo run them.
    """
    import numba
    from threadpoolctl import ThreadpoolController

    n = resolve_threads(setting)
    numba.set_num_threads(max(1, min(n, numba.config.NUMBA_NUM_THREADS)))
    # numpy's and scipy's OpenBLAS (both loaded by now); MKL, PARDISO's, keeps its threads
    ThreadpoolController().select(internal_api="openblas").limit(limits=1)
    return n


def with_threads(case):
    """:func:`use_threads` for a case; the case with ``numerics.nthreads`` a number.

    What every scene's set-up calls first, so that its components get the count.
    """
    n = use_threads(case.numerics.nthreads)
    if n == case.numerics.nthreads:
        return case
    return case.model_copy(update={"numerics": case.numerics.model_copy(update={"nthreads": n})})
