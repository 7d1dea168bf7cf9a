"""lyapforce.runtime.forkmap: independent work side by side in forked processes."""

from __future__ import annotations

import os
import warnings

import pytest

from lyapforce.errors import UnreachableWorkspaceError
from lyapforce.runtime import forkmap as _forkmap
from lyapforce.runtime.forkmap import fork_map, fork_workers

needs_fork = pytest.mark.skipif(fork_workers(2, 2) < 2, reason="this platform has no fork start method")


@needs_fork
def test_results_come_back_in_order_from_other_processes() -> None:
    parent = os.getpid()
    big = list(range(10_000))  # inherited by the workers, never sent to them

    def work(i: int) -> tuple[int, int, int]:
        return i, os.getpid(), big[i] * 2

    out = fork_map(work, [(i,) for i in range(5)], workers=2)
    assert [o[0] for o in out] == list(range(5))
    assert [o[2] for o in out] == [0, 2, 4, 6, 8]
    assert all(pid != parent for _, pid, _ in out)


def test_one_worker_runs_here_with_the_same_results() -> None:
    parent = os.getpid()
    out = fork_map(lambda i: (i * i, os.getpid()), [(i,) for i in range(4)], workers=1)
    assert [o[0] for o in out] == [0, 1, 4, 9]
    assert {o[1] for o in out} == {parent}


@needs_fork
def test_an_error_in_a_worker_is_raised_here_with_its_message() -> None:
    def work(i: int) -> int:
        if i == 2:
            raise UnreachableWorkspaceError(f"point {i} is out of reach")
        return i

    with pytest.raises(UnreachableWorkspaceError, match="point 2 is out of reach"):
        fork_map(work, [(i,) for i in range(4)], workers=2)
    assert _forkmap._TASK == []  # nothing of the failed call is left behind


@needs_fork
def test_warnings_of_the_workers_are_reissued_here_in_order() -> None:
    def work(i: int) -> int:
        warnings.warn(f"note {i}", UserWarning, stacklevel=1)
        return i

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert fork_map(work, [(i,) for i in range(3)], workers=2) == [0, 1, 2]
    assert [str(w.message) for w in caught] == ["note 0", "note 1", "note 2"]
    assert all(w.category is UserWarning for w in caught)


def test_fork_workers_counts() -> None:
    assert fork_workers(0) == 1
    assert fork_workers(1, 8) == 1
    if fork_workers(2, 2) == 2:  # a platform with fork
        assert fork_workers(4, 3) == 3
        assert fork_workers(3, 8) == 3
        assert fork_workers(100) == len(os.sched_getaffinity(0))


@needs_fork
def test_a_worker_runs_its_own_work_in_itself() -> None:
    """Inside a worker process (a campaign's pool, a daemonic Dask worker, which may not have
    children) fork_map runs the calls in that process."""
    import concurrent.futures as cf
    import multiprocessing as mp

    with cf.ProcessPoolExecutor(1, mp_context=mp.get_context("fork")) as pool:
        assert pool.submit(fork_workers, 4, 4).result() == 1
        pids = pool.submit(fork_map, os.getpid, [(), ()]).result()
        worker = pool.submit(os.getpid).result()
    assert pids == [worker, worker]
    ctx = mp.get_context("fork")
    queue = ctx.Queue()
    daemon = ctx.Process(target=lambda: queue.put(fork_map(lambda i: i + 1, [(1,), (2,)])), daemon=True)
    daemon.start()
    assert queue.get(timeout=30) == [2, 3]
    daemon.join(timeout=30)


def test_workers_run_one_blas_thread() -> None:
    """Forked workers limit their BLAS to one thread (threadpoolctl): they fill the cores already."""
    import numpy  # noqa: F401 - its BLAS is what the workers limit
    from threadpoolctl import threadpool_info

    from lyapforce.runtime.forkmap import fork_map

    def threads(_i: int) -> list[int]:
        return [lib["num_threads"] for lib in threadpool_info() if lib.get("user_api") == "blas"]

    out = fork_map(threads, [(0,), (1,)], workers=2)
    assert all(t == [1] * len(t) and t for t in out), out


@needs_fork
def test_end_pool_leaves_no_manager_thread_for_the_next_fork() -> None:
    """A pool ended early (an error, Ctrl-C) has its manager thread gone when end_pool returns:
    a fork while that thread held the pool's lock left the next workers waiting on it forever
    (seen once in CI, in the test after the worker error)."""
    import concurrent.futures as cf
    import multiprocessing as mp
    import time

    pool = cf.ProcessPoolExecutor(max_workers=2, mp_context=mp.get_context("fork"))
    futures = [pool.submit(time.sleep, 30) for _ in range(2)]
    thread = pool._executor_manager_thread
    assert thread is not None and thread.is_alive()
    t0 = time.monotonic()
    _forkmap.end_pool(pool, grace=2.0)
    assert not thread.is_alive()
    assert time.monotonic() - t0 < 5.0
    assert all(f.done() for f in futures)
    # and a fork_map right after it runs to the end
    assert fork_map(lambda i: i * i, [(i,) for i in range(4)], workers=2) == [0, 1, 4, 9]
