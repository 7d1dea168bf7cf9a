"""Caps on the work one command may start, with the estimate that a refusal states.

A mistyped flag (``--sample-period 1e-9``, ``--duration 1e9``, ``--runs 1e23``) would
otherwise run until killed. Before a simulation or a campaign starts, its size is estimated
(integration steps, runs, memory of the recorded traces, wall time) and refused above a
stated cap with a :class:`~lyapforce.errors.WorkLimitError` that gives the estimate and the
flag to override it. The caps are about a hundred times the default problem's work.

The override is scoped: :func:`allow_large_work` (the CLI's ``lyapforce --force ...``)
lifts the caps inside a ``with`` block, for the current thread or task only. Two limits
stay even then: work whose estimated memory exceeds this machine's physical memory, and a
pool of more worker processes than :data:`HARD_WORKERS_PER_CPU` per CPU (a fork bomb, not
a campaign).
"""

from __future__ import annotations

import contextlib
import contextvars
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass

from lyapforce.errors import WorkLimitError

__all__ = [
    "MAX_SIMULATION_STEPS",
    "MAX_CAMPAIGN_RUNS",
    "MAX_CAMPAIGN_STEPS",
    "STEPS_PER_SECOND",
    "BYTES_PER_SAMPLE",
    "OVERRIDE_HINT",
    "WorkEstimate",
    "allow_large_work",
    "large_work_allowed",
    "check_simulation",
    "check_planned_simulation",
    "check_campaign",
    "check_samples",
    "MAX_BOUND_SAMPLES",
    "BYTES_PER_CAMPAIGN_RUN",
    "WORKERS_PER_CPU",
    "HARD_WORKERS_PER_CPU",
    "cpu_count",
    "physical_memory",
    "check_workers",
]

#: Integration steps of one simulation (the default problem: 5 000).
MAX_SIMULATION_STEPS = 1_000_000
#: Runs of one campaign (the default: 100).
MAX_CAMPAIGN_RUNS = 100_000
#: Integration steps of all runs of one campaign together.
MAX_CAMPAIGN_STEPS = 50_000_000
#: Measured speed of the Python simulation loop on a UR5 (2-core machine), steps per second;
#: used only for the time estimate in messages.
STEPS_PER_SECOND = 8_000.0
#: Measured speed of the compiled cores on the same run, steps per second: the numba core's
#: (about 100 000; the C core runs 2-4 times faster); used only for the time estimate in messages.
COMPILED_STEPS_PER_SECOND = 100_000.0
#: Measured memory of one recorded control sample (traces kept for plots and metrics), bytes.
BYTES_PER_SAMPLE = 1_600.0
#: Measured memory of one campaign run kept until the end (its drawn sample, about 0.5 kB,
#: and its result with metrics, about 1.2 kB), bytes.
BYTES_PER_CAMPAIGN_RUN = 2_000.0
#: Local worker processes allowed per CPU of this machine (more only slows the runs down).
WORKERS_PER_CPU = 4
#: Worker processes per CPU that not even ``--force`` allows.
HARD_WORKERS_PER_CPU = 32
#: What a refusal tells the user to do to run the work anyway.
OVERRIDE_HINT = "put --force before the command (lyapforce --force simulate ...) to run it anyway"

_ALLOWED: contextvars.ContextVar[bool] = contextvars.ContextVar("lyapforce_large_work", default=False)


@dataclass(frozen=True)
class WorkEstimate:
    """The estimated size of a piece of work.

    Parameters
    ----------
    steps : int
        Integration steps in total.
    runs : int
        Simulations.
    memory_bytes : float
        Memory of what the work keeps (recorded traces, a campaign's samples and results), bytes.
    seconds : float
        Wall time on one core, s (simulations: with the Python loop).
    compiled_seconds : float, optional
        Simulations: the wall time on one core with a compiled core, s (at most; None for other work).
    """

    steps: int
    runs: int
    memory_bytes: float
    seconds: float
    compiled_seconds: float | None = None

    def describe(self) -> str:
        """The estimate in words (``"about 2e+07 steps, 3.2 GB, 40 min"``)."""
        mem = f"{_size(self.memory_bytes)} in memory, " if self.memory_bytes > 0 else ""
        if self.compiled_seconds is None:
            when = f"{_duration(self.seconds)} on one core"
        else:
            when = (f"{_duration(self.seconds)} on one core with the Python loop, at most "
                    f"{_duration(self.compiled_seconds)} with the compiled core")
        return f"about {self.steps:.3g} integration steps in {self.runs:.3g} run(s), {mem}{when}"


def _size(b: float) -> str:
    for unit, f in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if b >= f:
            return f"{b / f:.3g} {unit}"
    return f"{b / 1e3:.3g} kB"


def _duration(s: float) -> str:
    for unit, f in (("years", 3.15e7), ("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if s >= f:
            return f"{s / f:.3g} {unit}"
    return f"{s:.3g} s"


@contextlib.contextmanager
def allow_large_work(allowed: bool = True) -> Iterator[None]:
    """Lift (or with ``allowed=False`` restore) the caps inside the block.

    Parameters
    ----------
    allowed : bool
        Whether work above the caps may run.
    """
    token = _ALLOWED.set(bool(allowed))
    try:
        yield
    finally:
        _ALLOWED.reset(token)


def large_work_allowed() -> bool:
    """Whether the caps are lifted (:func:`allow_large_work`)."""
    return _ALLOWED.get()


def _steps(duration: float, step: float) -> int:
    if not (math.isfinite(duration) and math.isfinite(step) and duration > 0 and step > 0):
        return 0  # not a size: the settings' own validation names what is wrong
    n = duration / step
    return int(n) if math.isfinite(n) and n < 1e300 else 10**300


def _refuse_above_cap(over: bool, field: str, message: str, command: str = "simulate") -> None:
    """The one override rule: work over a cap is refused unless :func:`allow_large_work` is active.

    The message ends with how to override it for ``command`` (:data:`OVERRIDE_HINT`).
    """
    if over and not large_work_allowed():
        raise WorkLimitError(field, f"{message}, or {OVERRIDE_HINT.replace('simulate', command)}.")


def cpu_count() -> int:
    """CPUs this process may run on (at least 1)."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return max(os.cpu_count() or 1, 1)


def physical_memory() -> float:
    """This machine's physical memory, bytes (infinite when it cannot be read)."""
    try:
        return float(os.sysconf("SC_PAGE_SIZE")) * float(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, OSError, ValueError):  # pragma: no cover - not POSIX
        return math.inf


def _refuse_beyond_memory(est: WorkEstimate, field: str, message: str) -> None:
    """Refuse work whose memory estimate exceeds physical memory, whatever ``--force`` says:
    it would allocate until the system kills it."""
    mem = physical_memory()
    if est.memory_bytes > mem:
        raise WorkLimitError(field, f"{message} need about {_size(est.memory_bytes)} of memory, more than "
                                    f"this machine's {_size(mem)}; --force does not lift this limit.")


def check_workers(workers: int, runs: int | None = None, *, field: str = "--workers") -> int:
    """The size of a local pool of ``workers`` processes for ``runs`` runs, or a refusal.

    No more processes than runs are started. More than :data:`WORKERS_PER_CPU` per CPU
    is refused (unless :func:`allow_large_work` is active) and more than
    :data:`HARD_WORKERS_PER_CPU` per CPU always.

    Parameters
    ----------
    workers : int
        Worker processes asked for (0: none, the runs go in this process).
    runs : int, optional
        Runs to share out.
    field : str
        The setting named in the message.

    Returns
    -------
    int
        ``min(workers, runs)``.

    Raises
    ------
    WorkLimitError
        Above a cap.
    """
    workers = int(workers)
    cpus = cpu_count()
    hard = HARD_WORKERS_PER_CPU * cpus
    if workers > hard:
        raise WorkLimitError(field, f"{workers} worker processes on {cpus} CPU(s) are far too many: "
                                    f"more than {WORKERS_PER_CPU * cpus} ({WORKERS_PER_CPU} per CPU) only "
                                    "slows the runs down, and --force allows at most "
                                    f"{hard} ({HARD_WORKERS_PER_CPU} per CPU); use at most "
                                    f"{WORKERS_PER_CPU * cpus}.")
    _refuse_above_cap(
        workers > WORKERS_PER_CPU * cpus,
        field,
        f"{workers} worker processes on {cpus} CPU(s) is more than the cap of {WORKERS_PER_CPU * cpus} "
        f"({WORKERS_PER_CPU} per CPU), and more only slow the runs down. Use fewer",
        "campaign",
    )
    return workers if runs is None else min(workers, max(int(runs), 1))


def check_simulation(duration: float, step: float, *, field: str = "simulation") -> WorkEstimate:
    """Estimate one simulation and refuse it above :data:`MAX_SIMULATION_STEPS`.

    Parameters
    ----------
    duration : float
        Simulated time, s.
    step : float
        Integration step, s (the sample period over the substeps, or the continuous step).
    field : str
        The setting named in the message.

    Returns
    -------
    WorkEstimate

    Raises
    ------
    WorkLimitError
        Above the cap, unless :func:`allow_large_work` is active; beyond physical memory always.
    """
    steps = _steps(duration, step)
    est = WorkEstimate(steps, 1, steps * BYTES_PER_SAMPLE, steps / STEPS_PER_SECOND,
                       steps / COMPILED_STEPS_PER_SECOND)
    _refuse_above_cap(
        steps > MAX_SIMULATION_STEPS,
        field,
        f"a run of {duration:g} s with a step of {step:g} s is {est.describe()}; the cap is "
        f"{MAX_SIMULATION_STEPS:.3g} steps. Shorten the duration or lengthen the sample period",
    )
    _refuse_beyond_memory(est, field, f"the traces of a run of {duration:g} s with a step of {step:g} s")
    return est


def check_planned_simulation(duration: float, sample_period: float, *, continuous_step: float,
                             substeps: int = 1) -> WorkEstimate:
    """:func:`check_simulation` for a run given as its settings (sample period 0: continuous).

    Parameters
    ----------
    duration : float
        Simulated time, s.
    sample_period : float
        Controller period T, s; 0 for a continuous-time run.
    continuous_step : float
        Integration step of a continuous-time run, s.
    substeps : int
        Plant steps per control sample.

    Returns
    -------
    WorkEstimate
    """
    step = sample_period / max(int(substeps), 1) if sample_period > 0 else continuous_step
    return check_simulation(duration, step)


def check_campaign(runs: int, steps_per_run: int, *, field: str = "--runs") -> WorkEstimate:
    """Estimate a campaign and refuse it above :data:`MAX_CAMPAIGN_RUNS` or :data:`MAX_CAMPAIGN_STEPS`.

    Parameters
    ----------
    runs : int
        Number of runs.
    steps_per_run : int
        Integration steps of each run.
    field : str
        The setting named in the message.

    Returns
    -------
    WorkEstimate

    Raises
    ------
    WorkLimitError
        Above a cap, unless :func:`allow_large_work` is active; beyond physical memory always.
    """
    total = int(runs) * int(steps_per_run)
    est = WorkEstimate(total, int(runs), int(runs) * BYTES_PER_CAMPAIGN_RUN, total / STEPS_PER_SECOND,
                       total / COMPILED_STEPS_PER_SECOND)
    _refuse_above_cap(
        runs > MAX_CAMPAIGN_RUNS or total > MAX_CAMPAIGN_STEPS,
        field,
        f"{runs:.3g} runs of {steps_per_run:.3g} steps each are {est.describe()}; the caps are "
        f"{MAX_CAMPAIGN_RUNS:.3g} runs and {MAX_CAMPAIGN_STEPS:.3g} steps. Use fewer runs or shorter "
        "ones",
        "campaign",
    )
    # The runs' samples and results are all kept: an impossible size is refused even with --force.
    _refuse_beyond_memory(est, field, f"the samples and results of {runs:.3g} runs")
    return est


#: Sample points of one bound search (the default: 512).
MAX_BOUND_SAMPLES = 1_000_000
#: Measured cost of one sample of a bound search (B, its derivative), s.
SECONDS_PER_BOUND_SAMPLE = 2.0e-4


def check_samples(samples: int, *, field: str = "--samples") -> WorkEstimate:
    """Refuse a bound search of more than :data:`MAX_BOUND_SAMPLES` points.

    Parameters
    ----------
    samples : int
        Sample points.
    field : str
        The setting named in the message.

    Returns
    -------
    WorkEstimate

    Raises
    ------
    WorkLimitError
        Above the cap, unless :func:`allow_large_work` is active.
    """
    est = WorkEstimate(int(samples), 0, 0.0, samples * SECONDS_PER_BOUND_SAMPLE)
    _refuse_above_cap(
        samples > MAX_BOUND_SAMPLES,
        field,
        f"{samples:.3g} sample points take about {_duration(est.seconds)} on one core; the cap is "
        f"{MAX_BOUND_SAMPLES:.3g}. Use fewer",
        "bounds",
    )
    return est
