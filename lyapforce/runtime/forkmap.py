"""Independent pieces of work side by side in forked processes (one home for the pool).

The IK branches of the bounds search, the branch proofs and the report's figures are
independent of each other and each takes a second or more, so on a machine with several
cores they run side by side. The workers are forked: they inherit the loaded arm, the
compiled kernels and the job's results without pickling them, and start in milliseconds.
Only what a worker returns is pickled back.

A worker ignores SIGINT (a Ctrl-C reaches the whole process group): the parent takes it,
ends every worker (terminate, then kill after a grace) and raises ``KeyboardInterrupt``, so
nothing is left behind. A SIGTERM to the parent does the same (it raises
:class:`~lyapforce.runtime.interrupt.Terminated`, a ``KeyboardInterrupt``); a worker takes
SIGTERM's default action (it is how the parent ends it) and watches its parent
(:func:`worker_init`): on Linux the kernel kills it when the parent dies, however it dies
(``PR_SET_PDEATHSIG``), and everywhere a worker whose parent is already gone when it
starts exits at once. Warnings a worker raises are recorded there and re-issued in the
parent, in order, so the command line's warning policy sees them as if the work had run
in-process. Without ``fork`` (Windows, macOS spawn default) or with one worker the work
runs in this process, one item after another, with the same results.
"""

from __future__ import annotations

import os
import signal
import sys
import warnings
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

__all__ = ["fork_map", "fork_workers", "end_pool", "worker_init", "single_blas_thread"]

T = TypeVar("T")

#: Seconds a terminated worker is given before it is killed.
GRACE = 5.0

#: The function of the running :func:`fork_map` (inherited by the forked workers).
_TASK: list[Callable[..., Any]] = []


def fork_workers(items: int, workers: int | None = None) -> int:
    """How many processes :func:`fork_map` uses for ``items`` pieces of work.

    Parameters
    ----------
    items : int
        Pieces of work.
    workers : int, optional
        Upper bound, which may exceed the CPUs (work that stops early then leaves its CPU
        to the rest). Default: the CPUs this process may use.

    Returns
    -------
    int
        1 when ``fork`` is unavailable or this process is itself a worker (of a pool or a
        Dask cluster), else ``min(items, workers)`` (at least 1).
    """
    import multiprocessing as mp

    if "fork" not in mp.get_all_start_methods():
        return 1
    if mp.parent_process() is not None:
        # A worker already (a campaign's pool, a Dask worker, which is daemonic and may not
        # have children): its siblings use the other CPUs, so its own work runs in it.
        return 1
    if workers is None:
        try:
            workers = len(os.sched_getaffinity(0))
        except AttributeError:  # pragma: no cover - platforms without sched_getaffinity
            workers = os.cpu_count() or 1
    return max(1, min(int(items), int(workers)))


#: ``prctl`` option: the signal this process gets when its parent dies (Linux).
_PR_SET_PDEATHSIG = 1


def worker_init(parent: int) -> None:
    """First thing in a forked pool worker: ignore SIGINT, take SIGTERM's default, watch the parent.

    The parent takes Ctrl-C and ends its workers with SIGTERM (which must therefore kill a
    worker, whatever handler the parent had installed before forking). On Linux the worker
    asks the kernel for SIGKILL when its parent dies (``prctl(PR_SET_PDEATHSIG)``, through
    ``ctypes``), so a parent killed outright leaves no worker computing on; a parent that
    died before the request (``getppid() != parent``) makes the worker exit at once.

    Parameters
    ----------
    parent : int
        The parent's process id, taken before the fork.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover - no prctl: the check below remains
            pass
    if os.getppid() != parent:
        os._exit(1)
    single_blas_thread()


def single_blas_thread() -> None:
    """Limit the BLAS/OpenMP libraries of this process to one thread (threadpoolctl).

    Forked workers fill the cores already, and the matrices here are small, where a BLAS's own
    threads only contend with the other workers: the 6-DOF bounds of ``examples/ur5_6dof.toml``
    (eight branches on two workers) took 6.0 s with OpenBLAS's threads and 4.0–4.8 s with one.
    """
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)  # the limits hold for the process's life (nothing restores them)


def _call(args: tuple) -> tuple[Any, list[tuple[type[Warning], str]]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = _TASK[0](*args)
    return out, [(w.category, str(w.message)) for w in caught]


def fork_map(fn: Callable[..., T], args: Sequence[tuple], *, workers: int | None = None) -> list[T]:
    """``[fn(*a) for a in args]``, the calls side by side in forked processes.

    Parameters
    ----------
    fn : callable
        The work; it runs in a forked child, so it may use anything this process has
        loaded. Its return value must pickle.
    args : sequence of tuple
        The positional arguments of each call.
    workers : int, optional
        At most this many processes (default: one per CPU); see :func:`fork_workers`.
        With one, the calls run in this process.

    Returns
    -------
    list
        The results, in the order of ``args``.

    Raises
    ------
    Exception
        The first call's exception (in the order of ``args``), re-raised in this process;
        the other workers are ended first.
    KeyboardInterrupt
        On Ctrl-C, once every worker has been ended.
    """
    n = fork_workers(len(args), workers)
    if n <= 1:
        return [fn(*a) for a in args]
    import concurrent.futures as cf
    import multiprocessing as mp

    _TASK[:] = [fn]
    pool = cf.ProcessPoolExecutor(max_workers=n, mp_context=mp.get_context("fork"),
                                  initializer=worker_init, initargs=(os.getpid(),))
    try:
        futures = [pool.submit(_call, tuple(a)) for a in args]
        done = [f.result() for f in futures]
    except BaseException:
        end_pool(pool)
        raise
    finally:
        _TASK.clear()
    pool.shutdown(wait=True)
    out: list[T] = []
    for value, caught in done:
        for category, message in caught:
            warnings.warn(message, category, stacklevel=2)
        out.append(value)
    return out


def end_pool(pool: Any, *, grace: float = GRACE) -> None:
    """End a process pool's workers now: cancel what is queued, terminate, kill after ``grace`` s.

    Parameters
    ----------
    pool : concurrent.futures.ProcessPoolExecutor
        The pool (its own workers and, through them, nothing else: workers have no children).
    grace : float
        Seconds the terminated workers together get before each left is killed.
    """
    import time

    procs = list((getattr(pool, "_processes", None) or {}).values())
    thread = getattr(pool, "_executor_manager_thread", None)  # shutdown() forgets it
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        proc.terminate()
    deadline = time.monotonic() + grace
    for proc in procs:
        proc.join(timeout=max(deadline - time.monotonic(), 0.0))
        if proc.is_alive():
            proc.kill()
            proc.join(timeout=grace)
    # The pool's manager thread winds down on its own; a fork while it holds the pool's lock
    # would give the next pool's workers that lock held (a worker's garbage collector then waits
    # on it forever, in the pool's weakref callback): wait for the thread to end here.
    if thread is not None:
        thread.join(timeout=max(deadline - time.monotonic(), 1.0))
