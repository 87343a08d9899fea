"""Threads of a run: the count "auto" resolves to, and results independent of it."""

import numba
import numpy as np
import pytest

from capsort.solvers.ggem import pairs
from capsort.threads import available_cores, resolve_threads, use_threads


def test_auto_is_capped_by_omp_num_threads(monkeypatch):
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    assert resolve_threads("auto") == available_cores()
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    assert resolve_threads("auto") == 1
    monkeypatch.setenv("OMP_NUM_THREADS", "")  # unset in effect
    assert resolve_threads("auto") == available_cores()
    assert resolve_threads(3) == 3


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="one core")
def test_pair_loops_do_not_depend_on_the_thread_count():
    """Each target sums its sources in order whatever the threads: equal bits."""
    rng = np.random.default_rng(7)
    points, sources, forces = rng.random((500, 3)), rng.random((300, 3)), rng.random((300, 3))
    normal = np.tile([0.0, 0.0, 1.0], (300, 1))
    height = rng.random(300) + 0.1
    results = []
    before = numba.get_num_threads()
    try:
        for n in (1, 2):
            use_threads(n)
            local, images, dense = (np.zeros((500, 3)) for _ in range(3))
            pairs.local_velocity_all(local, points, sources, forces, 0.0, 0.5, 1.0, 0.0, 0,
                                     1e-12)
            pairs.image_velocity(images, points, sources, forces, normal, height, 0.5, 1.0,
                                 0.0, 0)
            pairs.oseen_velocity_dense(dense, *pairs.columns(points, sources, forces), 1.0,
                                       1e-12)
            results.append((local, images, dense))
    finally:
        numba.set_num_threads(before)
    for one, two in zip(*results, strict=True):
        assert np.array_equal(one, two)
        assert np.abs(one).max() > 0


def test_use_threads_holds_openblas_to_one_thread():
    import scipy.linalg  # noqa: F401  (scipy's OpenBLAS loaded, as in a run)
    from threadpoolctl import threadpool_info

    use_threads(1)
    blas = [i for i in threadpool_info() if i["internal_api"] == "openblas"]
    assert blas and all(i["num_threads"] == 1 for i in blas)
