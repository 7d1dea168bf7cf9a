"""Campaigns: many closed-loop runs over sampled uncertainty, in parallel with Dask.

One set of gains is designed for a *range* of plants (stiffness in ``[k_min, k_max]``,
inertia bounds with a robustness factor); a campaign checks that promise by running
the simulation of :mod:`lyapforce.simulation.simulate` on plants drawn from that range and a bit
beyond: stiffness log-uniform in ``[k_min, k_max]``, the plane tilted about a random
axis, a payload at the operational point, and a random start. Runs go to a pool of
``workers`` processes on this machine (``workers=0``: in this process), or to a
``dask.distributed`` cluster when a ``scheduler`` is given or ``executor="dask"`` asks for
one (a :class:`~dask.distributed.LocalCluster` without a scheduler). The runs depend only
on the seed: every executor gives the same runs.

A Dask scheduler is trusted: Dask sends pickled objects, which run code where they are
loaded, so give ``scheduler`` only the address of a scheduler you run yourself. Ctrl-C
shuts the cluster and its workers down (:class:`DaskSession`) and leaves no process behind;
the local process pool is shut down the same way.
"""

from __future__ import annotations

import contextlib
import dataclasses
import itertools
import math
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from lyapforce import tolerances as tol
from lyapforce.errors import LyapforceError, SimulationError, SpecError
from lyapforce.runtime import interrupt as _interrupt
from lyapforce.runtime.limits import (
    WorkEstimate,
    allow_large_work,
    check_campaign,
    check_planned_simulation,
    check_workers,
    large_work_allowed,
)
from lyapforce.runtime.options import member, merged_options
from lyapforce.runtime.progress import progress_bar
from lyapforce.simulation.simulate import (
    DEFAULT_CONTINUOUS_STEP,
    SimulationMetrics,
    simulate,
    tangent_basis,
)
from lyapforce.spec import Environment, Gains, Problem, SimulationSpec
from lyapforce.status import Controller, Scenario

__all__ = [
    "CampaignOptions",
    "Uncertainty",
    "CampaignSample",
    "CampaignRun",
    "CampaignSummary",
    "CampaignResult",
    "sample_campaign",
    "draw_surface",
    "run_sample",
    "summarize",
    "run_campaign",
    "EXECUTORS",
    "DaskSession",
    "campaign_size",
    "scheduler_address",
    "check_settings",
    "RunPlan",
    "execute_runs",
]

#: Where a campaign's runs execute: "auto" (Dask when a scheduler is given, else a process
#: pool of ``workers``, or this process when ``workers = 0``), "processes", "serial", "dask".
EXECUTORS = ("auto", "processes", "serial", "dask")


@dataclass(frozen=True)
class Uncertainty:
    """What a campaign varies from run to run.

    Parameters
    ----------
    stiffness : bool
        Draw k log-uniformly in ``[environment.stiffness_min, stiffness_max]`` (else the
        nominal k).
    tilt_max_deg : float
        Largest tilt of the plane's normal about a random axis through ``x0``, degrees.
    payload_max : float
        Largest extra point mass at the operational frame, kg (uniform in [0, max]).
    start_offset_range : (float, float)
        Factors on ``simulation.start_offset`` (unplanned contact), uniform.
    tangential_offset_max : float
        Largest start offset from x_d along the plane, m (uniform in [-max, max]).
    """

    stiffness: bool = True
    tilt_max_deg: float = 5.0
    payload_max: float = 0.5
    start_offset_range: tuple[float, float] = (0.5, 1.5)
    tangential_offset_max: float = 0.01

    def __post_init__(self) -> None:
        for name in ("tilt_max_deg", "payload_max", "tangential_offset_max"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise SpecError(f"uncertainty.{name}", f"must be a finite number >= 0, got {v!r}.")
        if self.tilt_max_deg >= 60.0:
            raise SpecError("uncertainty.tilt_max_deg", "must be below 60 degrees.")
        lo, hi = (float(v) for v in self.start_offset_range)
        if not (0 <= lo <= hi and math.isfinite(hi)):
            raise SpecError("uncertainty.start_offset_range", f"need 0 <= lo <= hi, got {(lo, hi)!r}.")
        object.__setattr__(self, "start_offset_range", (lo, hi))


@dataclass(frozen=True)
class CampaignSample:
    """The plant and start of one run.

    Attributes
    ----------
    index : int
        Run number.
    stiffness : float
        k, N/m.
    tilt_deg : float
        Tilt of the plane from the nominal one, degrees.
    normal : tuple of float
        The tilted unit normal.
    payload : float
        Extra mass at the operational frame, kg.
    start_offset : float
        Distance off the plane at the start (unplanned contact), m.
    tangential_offset : float
        Start offset from x_d along the plane, m.
    """

    index: int
    stiffness: float
    tilt_deg: float
    normal: tuple[float, float, float]
    payload: float
    start_offset: float
    tangential_offset: float


@dataclass(frozen=True)
class CampaignRun:
    """Outcome of one run.

    Attributes
    ----------
    sample : CampaignSample
        The plant and start.
    metrics : SimulationMetrics or None
        The run's metrics; None when it could not be set up (``error``).
    success : bool
        Whether the run meets the campaign's criteria (see :func:`summarize`).
    wall_time : float
        Seconds spent on the run.
    error : str or None
        Why the run could not be set up (e.g. an unreachable start).
    """

    sample: CampaignSample
    metrics: SimulationMetrics | None
    success: bool
    wall_time: float
    error: str | None = None


@dataclass(frozen=True)
class CampaignSummary:
    """Success rate and worst metrics of a campaign.

    Attributes
    ----------
    runs, successes, diverged, errors : int
        Counts.
    success_rate : float
        ``successes / runs``.
    criteria : str
        The success criteria, in words.
    worst_final_force_error : float or None
        Largest final ``|f_n - f_dn|``, N.
    worst_final_force_rel_error : float or None
        Largest final relative force error.
    worst_distance_to_equilibrium : float or None
        Largest final ``||x - x_inf||``, m.
    worst_final_tangential_error : float or None
        Largest final tangential error, m.
    worst_force_overshoot : float or None
        Largest force overshoot, N.
    worst_settling_time : float or None
        Longest settling time among runs that settled, s.
    unsettled : int
        Runs whose force never settled.
    max_contact_losses : int
        Most bounces in one run.
    runs_lost_contact : int
        Runs that lost contact at least once (one contact loss or more).
    worst_max_penetration : float or None
        Deepest penetration, m.
    worst_run : int or None
        Index of the run farthest from its equilibrium.
    """

    runs: int
    successes: int
    diverged: int
    errors: int
    success_rate: float
    criteria: str
    worst_final_force_error: float | None
    worst_final_force_rel_error: float | None
    worst_distance_to_equilibrium: float | None
    worst_final_tangential_error: float | None
    worst_force_overshoot: float | None
    worst_settling_time: float | None
    unsettled: int
    max_contact_losses: int
    runs_lost_contact: int
    worst_max_penetration: float | None
    worst_run: int | None


@dataclass(frozen=True)
class CampaignResult:
    """A finished campaign.

    Attributes
    ----------
    problem : str
        Name of the nominal problem.
    gains : Gains
        The gains every run used.
    rho : float or None
        Their certificate's ρ, 1/s.
    scenario : Scenario
        What each run simulated.
    controller : Controller
        The law each run ran.
    duration, sample_period : float
        Simulated time and controller period of each run, s.
    uncertainty : Uncertainty
        What was varied.
    seed : int
        Seed of the sampling.
    runs : tuple of CampaignRun
        Every run, in index order.
    summary : CampaignSummary
        Success rate and worst metrics.
    wall_time : float
        Seconds for the whole campaign (cluster start included).
    workers : int
        Worker processes used (0: in this process).
    scheduler : str
        ``"local"`` (this process), ``"processes"`` (a process pool), ``"LocalCluster"`` or
        the scheduler address.
    """

    problem: str
    gains: Gains
    rho: float | None
    scenario: Scenario
    controller: Controller
    duration: float
    sample_period: float
    uncertainty: Uncertainty
    seed: int
    runs: tuple[CampaignRun, ...]
    summary: CampaignSummary
    wall_time: float
    workers: int
    scheduler: str


# --------------------------------------------------------------------------- sampling
def _tilted(n: np.ndarray, tilt_rad: float, azimuth: float) -> np.ndarray:
    """Rotate ``n`` by ``tilt_rad`` about the unit axis ``cos(az) p1 + sin(az) p2`` (Rodrigues)."""
    p1, p2 = tangent_basis(n)
    axis = math.cos(azimuth) * p1 + math.sin(azimuth) * p2  # axis ⟂ n
    out = math.cos(tilt_rad) * n + math.sin(tilt_rad) * np.cross(axis, n)
    return out / np.linalg.norm(out)


def draw_surface(
    rng: np.random.Generator, env: Any, stiffness: bool, tilt_max_deg: float
) -> tuple[float, float, np.ndarray]:
    """One run's surface, drawn as both campaigns draw it (the 3-coordinate and the 6-joint one).

    In this order from ``rng``: k log-uniform in ``[env.stiffness_min, env.stiffness_max]`` (only
    when ``stiffness``; else ``env.stiffness``), then a tilt uniform in ``[0, tilt_max_deg]`` and
    its azimuth uniform in ``[0, 2π)``, about which the plane's normal is turned.

    Parameters
    ----------
    rng : numpy.random.Generator
        The campaign's generator (its state advances by two or three draws).
    env : EnvironmentSpec
        The nominal plane and its stiffness range.
    stiffness : bool
        Draw k (else the nominal stiffness).
    tilt_max_deg : float
        Largest tilt of the plane, degrees.

    Returns
    -------
    tuple of (float, float, ndarray)
        The stiffness k (N/m), the tilt (rad) and the tilted unit normal.
    """
    if stiffness:
        k = float(math.exp(rng.uniform(math.log(env.stiffness_min), math.log(env.stiffness_max))))
        k = min(max(k, env.stiffness_min), env.stiffness_max)
    else:
        k = env.stiffness
    tilt = math.radians(tilt_max_deg) * float(rng.uniform(0.0, 1.0))
    return k, tilt, _tilted(env.n, tilt, float(rng.uniform(0.0, 2.0 * math.pi)))


def sample_campaign(
    problem: Problem, runs: int, *, uncertainty: Uncertainty | None = None, seed: int = 0
) -> list[CampaignSample]:
    """Draw the plants and starts of a campaign (reproducible for a given ``seed``).

    Parameters
    ----------
    problem : Problem
        The nominal problem (plane, stiffness range, start offset).
    runs : int
        Number of runs, >= 1.
    uncertainty : Uncertainty, optional
        What to vary; default :class:`Uncertainty`.
    seed : int
        Seed of :func:`numpy.random.default_rng`.

    Returns
    -------
    list of CampaignSample
    """
    if int(runs) < 1:
        raise SpecError("runs", f"must be >= 1, got {runs!r}.")
    unc = uncertainty or Uncertainty()
    rng = np.random.default_rng(seed)
    env = problem.environment
    lo, hi = unc.start_offset_range
    out = []
    for i in range(int(runs)):
        k, tilt, n = draw_surface(rng, env, unc.stiffness, unc.tilt_max_deg)
        out.append(
            CampaignSample(
                index=i,
                stiffness=k,
                tilt_deg=math.degrees(tilt),
                normal=tuple(float(v) for v in n),  # type: ignore[arg-type]
                payload=unc.payload_max * float(rng.uniform(0.0, 1.0)),
                start_offset=problem.simulation.start_offset * float(rng.uniform(lo, hi)),
                tangential_offset=unc.tangential_offset_max * float(rng.uniform(-1.0, 1.0)),
            )
        )
    return out


# --------------------------------------------------------------------------- one run
_ROBOTS: dict[Any, Any] = {}


def _base_robot(problem: Problem) -> Any:
    """The problem's arm, loaded once per process (workers reuse it across runs)."""
    spec = problem.robot
    if spec is None:
        raise SpecError("robot", "a campaign needs a [robot] table (e.g. name = \"ur5\").")
    if spec not in _ROBOTS:
        from lyapforce.plant.robots import load_robot

        _ROBOTS[spec] = load_robot(spec)
    return _ROBOTS[spec]


def _success(metrics: SimulationMetrics) -> bool:
    return metrics.converged


CRITERIA = (
    f"not diverged, final |f_n − f_dn| ≤ {tol.FINAL_FORCE_RTOL:g} · max(f_dn, 1 N) and final "
    f"‖x − x∞‖ ≤ {tol.FINAL_POSITION_ATOL:g} m, with x∞ from eq. (12) for the run's own "
    "stiffness and plane"
)


def run_sample(
    problem: Problem,
    gains: Gains,
    sample: CampaignSample,
    *,
    rho: float | None = None,
    scenario: Scenario = Scenario.UNPLANNED,
    controller: Controller = Controller.PAPER,
    duration: float | None = None,
    sample_period: float | None = None,
) -> CampaignRun:
    """Run the simulation for one sampled plant (what each Dask task executes).

    Parameters
    ----------
    problem : Problem
        The nominal problem.
    gains : Gains
        The gains.
    sample : CampaignSample
        The plant and start of this run.
    rho : float, optional
        Certificate ρ, for V(t) in continuous-time runs.
    scenario : Scenario
        Scenario of :func:`lyapforce.simulation.simulate.simulate`.
    controller : Controller
        ``"paper"`` or ``"full"``.
    duration : float, optional
        Simulated time, s.
    sample_period : float, optional
        Controller period, s (0: continuous time).

    Returns
    -------
    CampaignRun
    """
    t0 = time.perf_counter()
    env = problem.environment
    try:
        env_i = Environment(
            normal=sample.normal, point=env.point, stiffness=sample.stiffness,
            stiffness_min=env.stiffness_min, stiffness_max=env.stiffness_max,
        )
        sim_i = dataclasses.replace(problem.simulation, start_offset=sample.start_offset)
        prob_i = dataclasses.replace(problem, environment=env_i, simulation=sim_i)
        robot = _base_robot(problem)
        if sample.payload > 0:
            robot = robot.with_payload(sample.payload)
        T = problem.simulation.sample_period if sample_period is None else sample_period
        res = simulate(
            prob_i, gains, controller=controller, scenario=scenario, rho=rho, robot=robot,
            duration=duration, sample_period=sample_period,
            tangential_offset=sample.tangential_offset, compute_lyapunov=(T == 0),
        )
    except (SimulationError, LyapforceError) as exc:
        return CampaignRun(sample, None, False, time.perf_counter() - t0, str(exc))
    m = res.metrics
    return CampaignRun(sample, m, _success(m), time.perf_counter() - t0)


# --------------------------------------------------------------------------- summary
def _worst(values: Sequence[float | None]) -> float | None:
    vals = [v for v in values if v is not None]
    return max(vals) if vals else None


def summarize(runs: Sequence[CampaignRun]) -> CampaignSummary:
    """Success rate and worst metrics of a set of runs.

    A run succeeds when it did not diverge and ends within
    ``tolerances.FINAL_FORCE_RTOL`` of the desired force and
    ``tolerances.FINAL_POSITION_ATOL`` of its own predicted equilibrium (12).

    Parameters
    ----------
    runs : sequence of CampaignRun
        The runs.

    Returns
    -------
    CampaignSummary
    """
    ms = [r.metrics for r in runs if r.metrics is not None]
    successes = sum(r.success for r in runs)
    worst_run = None
    if ms:
        ok = [r for r in runs if r.metrics is not None]
        worst_run = max(ok, key=lambda r: r.metrics.distance_to_equilibrium).sample.index  # type: ignore[union-attr]
    return CampaignSummary(
        runs=len(runs),
        successes=int(successes),
        diverged=sum(m.diverged for m in ms),
        errors=sum(r.metrics is None for r in runs),
        success_rate=successes / len(runs) if runs else 0.0,
        criteria=CRITERIA,
        worst_final_force_error=_worst([m.final_force_error for m in ms]),
        worst_final_force_rel_error=_worst([m.final_force_rel_error for m in ms]),
        worst_distance_to_equilibrium=_worst([m.distance_to_equilibrium for m in ms]),
        worst_final_tangential_error=_worst([m.final_tangential_error for m in ms]),
        worst_force_overshoot=_worst([m.force_overshoot for m in ms]),
        worst_settling_time=_worst([m.settling_time for m in ms]),
        unsettled=sum(m.settling_time is None for m in ms),
        max_contact_losses=max((m.contact_losses for m in ms), default=0),
        runs_lost_contact=sum(m.contact_losses >= 1 for m in ms),
        worst_max_penetration=_worst([m.max_penetration for m in ms]),
        worst_run=worst_run,
    )


# --------------------------------------------------------------------------- campaign
def campaign_size(
    problem: Problem, runs: int, *, duration: float | None = None, sample_period: float | None = None,
    workers: int | None = None,
) -> WorkEstimate:
    """Estimate a campaign's work and refuse it above the caps of :mod:`lyapforce.runtime.limits`.

    Call it before choosing gains, so that a mistyped ``--runs`` fails at once.

    Parameters
    ----------
    problem : Problem
        The nominal problem (its simulation settings are the defaults).
    runs : int
        Number of runs.
    duration, sample_period : float, optional
        Overrides of the problem's settings, s.
    workers : int, optional
        Local worker processes asked for, checked against
        :func:`lyapforce.runtime.limits.check_workers` (None: not checked).

    Returns
    -------
    WorkEstimate

    Raises
    ------
    WorkLimitError
        Above a cap (unless :func:`lyapforce.runtime.limits.allow_large_work` is active; the memory
        and hard worker limits apply even then).
    """
    sim = problem.simulation
    T = sim.sample_period if sample_period is None else float(sample_period)
    if sample_period is not None:  # the sensor was checked at load against the file's period
        problem.sensor.check_period(T, "sample_period")
    d = sim.duration if duration is None else float(duration)
    per_run = check_planned_simulation(d, T, continuous_step=_continuous_step(problem))
    est = check_campaign(int(runs), per_run.steps)
    if workers is not None:
        check_workers(workers, runs)
    return est


@dataclass(frozen=True)
class CampaignOptions:
    """How a campaign is run: the settings of :func:`run_campaign`, each with its default.

    Parameters
    ----------
    runs : int
        Number of runs.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``); the runs go there.
    workers : int
        Worker processes of the process pool or of the LocalCluster (one thread each); 0
        runs everything in this process. Ignored when ``scheduler`` is given. No more
        processes than runs are started, and more than
        :data:`lyapforce.runtime.limits.WORKERS_PER_CPU` per CPU are refused
        (:func:`lyapforce.runtime.limits.check_workers`).
    seed : int
        Seed of the sampling (:func:`sample_campaign`).
    scenario : Scenario
        Scenario of each run (default ``"unplanned"``: the hardest start); a string is taken
        as its member.
    controller : Controller
        ``"paper"`` or ``"full"``.
    duration : float, optional
        Simulated time of each run, s (default: the problem's).
    sample_period : float, optional
        Controller period, s (default: the problem's).
    uncertainty : Uncertainty, optional
        What to vary.
    connect_timeout : float
        Seconds to wait for the scheduler at ``scheduler``.
    executor : {"auto", "processes", "serial", "dask"}
        ``"auto"``: Dask when ``scheduler`` is given, else a pool of ``workers`` processes
        on this machine (forked, so they start in milliseconds and share the loaded robot
        and compiled simulation core), or this process when ``workers = 0``. ``"dask"``
        without a scheduler starts a LocalCluster of ``workers``. Same seed, same runs.
    """

    runs: int = 100
    scheduler: str | None = None
    workers: int = 2
    seed: int = 0
    scenario: Scenario = Scenario.UNPLANNED
    controller: Controller = Controller.PAPER
    duration: float | None = None
    sample_period: float | None = None
    uncertainty: Uncertainty | None = None
    connect_timeout: float = 10.0
    executor: str = "auto"

    def __post_init__(self) -> None:
        # a switch given as its string is taken as its member; an unknown one is refused by name
        object.__setattr__(self, "scenario", member(Scenario, self.scenario, "scenario", "scenario"))
        object.__setattr__(self, "controller", member(Controller, self.controller, "controller", "controller"))


def run_campaign(
    problem: Problem,
    gains: Gains,
    options: CampaignOptions | None = None,
    *,
    rho: float | None = None,
    show_progress: bool | None = None,
    **settings: Any,
) -> CampaignResult:
    """Run a campaign of closed-loop simulations over sampled uncertainty.

    Parameters
    ----------
    problem : Problem
        The nominal problem.
    gains : Gains
        The gains every run uses.
    rho : float, optional
        Certificate ρ (for V(t) in continuous-time runs).
    show_progress : bool, optional
        Progress bar (default: when stderr is a terminal).
    options : CampaignOptions, optional
        How a campaign is run; default ``CampaignOptions()``.
    **settings
        Fields of :class:`CampaignOptions`, each overriding ``options``.

    Returns
    -------
    CampaignResult

    Raises
    ------
    SpecError
        For bad settings.
    SimulationError
        If the Dask cluster cannot be started or reached, or the scheduler given has no workers.
    """
    _opts = merged_options(CampaignOptions, options, settings, owner='run_campaign')
    runs, scheduler, workers, seed = _opts.runs, _opts.scheduler, _opts.workers, _opts.seed
    scenario, controller, duration, sample_period = _opts.scenario, _opts.controller, _opts.duration, _opts.sample_period
    uncertainty, connect_timeout, executor = _opts.uncertainty, _opts.connect_timeout, _opts.executor
    if problem.six_dof:
        raise SpecError("robot.dof", "run_campaign runs the 3-coordinate simulation; for a 6-DOF problem "
                                     "use lyapforce.simulation.campaign6.run_campaign6.")
    workers = check_settings(problem, runs, workers=workers, executor=executor, scheduler=scheduler,
                             duration=duration, sample_period=sample_period)
    samples = sample_campaign(problem, runs, uncertainty=uncertainty, seed=seed)
    kwargs = dict(rho=rho, scenario=scenario, controller=controller, duration=duration,
                  sample_period=sample_period)
    t0 = time.perf_counter()
    plan = RunPlan(run=run_sample, kwargs=kwargs, prepare=_prepare_3dof)
    results, label, used = execute_runs(problem, gains, samples, plan, workers=workers, scheduler=scheduler,
                                        executor=executor, connect_timeout=connect_timeout,
                                        show_progress=show_progress)
    sim = problem.simulation
    return CampaignResult(
        problem=problem.name,
        gains=gains,
        rho=rho,
        scenario=scenario,
        controller=controller,
        duration=sim.duration if duration is None else float(duration),
        sample_period=sim.sample_period if sample_period is None else float(sample_period),
        uncertainty=uncertainty or Uncertainty(),
        seed=int(seed),
        runs=tuple(results),
        summary=summarize(results),
        wall_time=time.perf_counter() - t0,
        workers=used,
        scheduler=label,
    )


def check_settings(
    problem: Problem, runs: int, *, workers: int, executor: str, scheduler: str | None,
    duration: float | None, sample_period: float | None,
) -> int:
    """Refuse a campaign's bad settings before any sampling, cluster or run; the pool size.

    Shared by the 3-coordinate and the 6-joint campaigns: a bad duration or period would
    otherwise fail every run on the workers and report 0 % success, so the run settings are
    validated here once, and the caps of :mod:`lyapforce.runtime.limits` checked for the whole
    campaign (:func:`campaign_size`).

    Parameters
    ----------
    problem : Problem
        The nominal problem (it must have a ``[robot]``).
    runs : int
        Number of runs.
    workers : int
        Local worker processes asked for (>= 0).
    executor : str
        One of :data:`EXECUTORS`.
    scheduler : str, optional
        Address of a Dask scheduler (validated by :func:`scheduler_address`).
    duration, sample_period : float, optional
        Overrides of the problem's settings, s.

    Returns
    -------
    int
        The local pool's size: no more processes than runs, and a capped number
        (:func:`lyapforce.runtime.limits.check_workers`); ``workers`` unchanged with a scheduler.

    Raises
    ------
    SpecError
        For bad settings.
    WorkLimitError
        Above a cap.
    """
    if int(workers) < 0:
        raise SpecError("workers", f"must be >= 0, got {workers!r}.")
    if executor not in EXECUTORS:
        raise SpecError("executor", f"unknown executor {executor!r}; choose one of {', '.join(EXECUTORS)}.")
    if problem.robot is None:
        raise SpecError("robot", "a campaign needs a [robot] table (e.g. name = \"ur5\").")
    sim_spec = SimulationSpec(
        duration=problem.simulation.duration if duration is None else duration,
        sample_period=problem.simulation.sample_period if sample_period is None else sample_period,
    )
    campaign_size(problem, runs, duration=sim_spec.duration, sample_period=sim_spec.sample_period)
    if scheduler is not None:
        scheduler_address(scheduler)  # refused before any sampling or connecting
        return int(workers)
    return check_workers(workers, runs)


@dataclass(frozen=True, eq=False)
class RunPlan:
    """What each run of a campaign executes: the seam between the 3-coordinate and 6-joint campaigns.

    Attributes
    ----------
    run : callable
        ``run(problem, gains, sample, **kwargs)`` returns the run's record, which has
        ``.sample.index``; a module-level function, so that Dask can pickle it by name
        (:func:`run_sample`, :func:`lyapforce.simulation.campaign6.run_sample6`).
    kwargs : dict
        The keywords every run gets.
    prepare : callable
        ``prepare(problem, gains, samples, kwargs)``, called in this process before runs on
        this machine (in-process or forked): loads what the runs share (the arm, the compiled
        core when the campaign repays its compile), so forked workers inherit it.
    """

    run: Callable[..., Any]
    kwargs: dict[str, Any]
    prepare: Callable[..., None]


def execute_runs(
    problem: Problem, gains: Gains, samples: Sequence[Any], plan: RunPlan, *, workers: int,
    scheduler: str | None = None, executor: str = "auto", connect_timeout: float = 10.0,
    show_progress: bool | None = None,
) -> tuple[list[Any], str, int]:
    """Every sample's run on the chosen executor, with a progress bar; Ctrl-C leaves nothing behind.

    Parameters
    ----------
    problem : Problem
        The nominal problem (sent to each run).
    gains : Gains
        The gains (sent to each run).
    samples : sequence
        One sample per run (each has ``.index``).
    plan : RunPlan
        The per-run function, its keywords and its preparation.
    workers : int
        Local worker processes (0: in this process); checked by :func:`check_settings`.
    scheduler : str, optional
        Address of a Dask scheduler.
    executor : {"auto", "processes", "serial", "dask"}
        As :class:`CampaignOptions`.
    connect_timeout : float
        Seconds to wait for the scheduler.
    show_progress : bool, optional
        Progress bar (default: when stderr is a terminal).

    Returns
    -------
    (list, str, int)
        The runs' records in index order, the scheduler's label (``"local"``,
        ``"processes"``, ``"LocalCluster"`` or the address) and the workers used.
    """
    results: list[Any] = []
    with progress_bar(len(samples), "campaign", show=show_progress) as bar:
        if executor == "auto":
            executor = "dask" if scheduler is not None else ("serial" if int(workers) == 0 else "processes")
        if executor == "serial":
            label, used = "local", 0
            plan.prepare(problem, gains, samples, plan.kwargs)
            for s in samples:
                _interrupt.check()  # a Ctrl-C swallowed during the compile acts here
                results.append(plan.run(problem, gains, s, **plan.kwargs))
                bar.advance()
        elif executor == "processes":
            label, used = _run_pool(problem, gains, samples, plan, max(int(workers), 1), bar, results)
        else:
            label, used = _run_dask(problem, gains, samples, plan, scheduler, int(workers), bar, results,
                                    connect_timeout)
    results.sort(key=lambda r: r.sample.index)
    return results, label, used


def _prepare_3dof(problem: Problem, gains: Gains, samples: Sequence[CampaignSample],
                  kwargs: dict[str, Any]) -> None:
    """Load the arm here (forked workers inherit it) and a compiled core: the C core when it
    covers the arm and a compiler exists (built once per installation, about a second), else the
    numba kernels when the campaign is long enough to repay their compile (once per installation)."""
    robot = _base_robot(problem)
    from lyapforce.simulation import ccore

    if ccore.prepare_for(robot):
        return
    from lyapforce.simulation import fastsim as _fastsim

    _fastsim.prepare(len(samples) * _steps_per_run(problem, kwargs))


def _run_pool(
    problem: Problem, gains: Gains, samples: Sequence[Any], plan: RunPlan,
    workers: int, bar: Any, results: list[Any],
) -> tuple[str, int]:
    """The runs on a pool of ``workers`` processes of this machine.

    Workers ignore SIGINT (a Ctrl-C reaches the whole process group): the interrupt is taken
    here, the pending runs are cancelled and the workers terminated, so nothing is left
    behind. A SIGTERM to this process does the same, and the workers watch it
    (:func:`lyapforce.runtime.forkmap.worker_init`). A bounded window of runs is in flight, so memory stays flat for any number of runs.
    """
    import concurrent.futures as cf
    import multiprocessing as mp

    plan.prepare(problem, gains, samples, plan.kwargs)  # before forking: the workers inherit it
    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
    from lyapforce.runtime.forkmap import worker_init

    pool = cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=worker_init,
                                  initargs=(os.getpid(),))
    pending = iter(samples)
    window = max(4 * workers, 8)
    inflight: set[Any] = set()
    try:
        inflight = {pool.submit(plan.run, problem, gains, s, **plan.kwargs)
                    for s in itertools.islice(pending, window)}
        while inflight:
            done, inflight = cf.wait(inflight, return_when=cf.FIRST_COMPLETED)
            _interrupt.check()
            for fut in done:
                results.append(fut.result())
                bar.advance()
                nxt = next(pending, None)
                if nxt is not None:
                    inflight.add(pool.submit(plan.run, problem, gains, nxt, **plan.kwargs))
    except BaseException:
        with _sigint_deferred(reraise=False):  # a second Ctrl-C cannot leave workers behind
            _stop_pool(pool, inflight)
        raise
    pool.shutdown(wait=True)
    return "processes", workers


def _stop_pool(pool: Any, inflight: set[Any]) -> None:
    """Cancel what is queued and end the workers now (:func:`lyapforce.runtime.forkmap.end_pool`)."""
    from lyapforce.runtime.forkmap import end_pool

    for fut in inflight:
        fut.cancel()
    end_pool(pool, grace=SHUTDOWN_TIMEOUT)


def _steps_per_run(problem: Problem, kwargs: dict[str, Any]) -> int:
    """Integration samples of one run, for the compile-or-not rule of the compiled core."""
    duration = kwargs.get("duration") or problem.simulation.duration
    period = kwargs.get("sample_period")
    period = problem.simulation.sample_period if period is None else period
    step = _continuous_step(problem)
    return int(float(duration) / (float(period) if period and period > 0 else step))


def _continuous_step(problem: Problem) -> float:
    """The integration step of a continuous-time run of ``problem``, s (the 6-joint arm's or the
    3-coordinate simulation's)."""
    if problem.six_dof:
        from lyapforce.simulation.arm6 import DEFAULT_STEP

        return DEFAULT_STEP
    return DEFAULT_CONTINUOUS_STEP


def _run_dask(
    problem: Problem, gains: Gains, samples: Sequence[Any], plan: RunPlan,
    scheduler: str | None, workers: int, bar: Any, results: list[Any], connect_timeout: float,
) -> tuple[str, int]:
    import importlib.util

    if importlib.util.find_spec("distributed") is None:  # pragma: no cover - a declared extra
        raise SimulationError(
            "campaigns need dask.distributed: pip install 'lyapforce[distributed]', or use workers=0."
        )
    with DaskSession(scheduler, workers, connect_timeout=connect_timeout) as session:
        from dask.distributed import as_completed

        client = session.client
        used = len(client.scheduler_info().get("workers", {}))
        if used == 0 and scheduler is not None:
            raise _no_workers(session.label)
        try:
            pf, gf = client.scatter([problem, gains], broadcast=True)
        except (TimeoutError, ValueError) as exc:  # the workers left between the two calls
            if "No valid workers" not in str(exc) or scheduler is None:
                raise
            raise _no_workers(session.label) from None
        allowed = large_work_allowed()
        # A bounded window of tasks in flight: memory stays flat however many runs are asked
        # for, and an interrupt has little to cancel.
        window = max(4 * max(used, 1), 8)
        pending = iter(samples)

        def submit(s: Any) -> Any:
            return client.submit(_run_sample_task, allowed, plan.run, pf, gf, s,
                                 key=f"lyapforce-run-{s.index}-{id(samples)}", **plan.kwargs)

        first = [submit(s) for s in itertools.islice(pending, window)]
        session.futures = first
        queue = as_completed(first)
        for fut in queue:
            results.append(fut.result())
            bar.advance()
            nxt = next(pending, None)
            if nxt is not None:
                queue.add(submit(nxt))
    return session.label, used


def _no_workers(address: str) -> SimulationError:
    """The error for a scheduler that answers but has no worker to run on."""
    return SimulationError(
        f"the Dask scheduler at {address} has no workers, so no run can start. Start at least one "
        f"with `dask worker {address}` (on this or another machine) and run the campaign again, "
        "or omit --scheduler for a LocalCluster."
    )


def _run_sample_task(allowed: bool, run: Any, *args: Any, **kwargs: Any) -> Any:
    # On a worker: the caps were checked once for the whole campaign by the caller.
    with allow_large_work(allowed):
        return run(*args, **kwargs)


# --------------------------------------------------------------------------- Dask session
#: Code each LocalCluster worker runs first: ignore SIGINT (see :class:`DaskSession`).
_WORKER_PRELOAD = "import signal, threading\n" \
    "if threading.current_thread() is threading.main_thread():\n" \
    "    signal.signal(signal.SIGINT, signal.SIG_IGN)\n"


def _start_forkserver() -> None:
    """Start multiprocessing's fork server with SIGINT ignored, so that workers inherit that.

    Workers forked from the server get the server's SIGINT disposition back; spawned ones
    would take Python's default (KeyboardInterrupt) and print tracebacks when a Ctrl-C
    reaches the process group while they start. Ctrl-C is ignored here only for the few
    milliseconds the server takes to be spawned.
    """
    import multiprocessing.forkserver

    from distributed.utils import get_mp_context

    get_mp_context()  # Dask's fork-server preload list, as its own workers would set it
    if threading.current_thread() is not threading.main_thread():
        multiprocessing.forkserver.ensure_running()
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        multiprocessing.forkserver.ensure_running()
    finally:
        signal.signal(signal.SIGINT, old)


def _is_helper(proc: Any, parent: int) -> bool:
    # multiprocessing's resource tracker and fork server exit by themselves with this process
    # (and are reused by a later campaign); killing the tracker early makes it print tracebacks.
    try:
        return proc.ppid() == parent and any(
            "resource_tracker" in part or "forkserver" in part for part in proc.cmdline()
        )
    except Exception:  # noqa: BLE001 - a process that vanished is not the tracker
        return False


#: Seconds an interrupted campaign waits for the cluster to close before killing its workers.
SHUTDOWN_TIMEOUT = 1.0
_SCHEMES = ("tcp",)


def scheduler_address(address: str) -> tuple[str, str, int]:
    """Validate a Dask scheduler address before anything connects to it.

    A Dask scheduler is trusted: Dask moves pickled objects, so connect only to a scheduler
    you run yourself. Only plain ``tcp://HOST:PORT`` (or ``HOST:PORT``) is accepted; TLS and
    UCX need security or transport settings this command does not take.

    Parameters
    ----------
    address : str
        ``tcp://HOST:PORT`` or ``HOST:PORT``.

    Returns
    -------
    (str, str, int)
        The normalised address ``tcp://HOST:PORT``, the host and the port.

    Raises
    ------
    SpecError
        Naming ``--scheduler`` and what is wrong.
    """
    text = str(address).strip()
    scheme, sep, rest = text.partition("://")
    if not sep:
        scheme, rest = "tcp", text
    hint = "give it as tcp://HOST:PORT (e.g. tcp://127.0.0.1:8786), or omit --scheduler."
    if scheme.lower() not in _SCHEMES:
        raise SpecError("--scheduler", f"the {scheme}:// protocol is not supported; {hint}")
    host, colon, port_text = rest.rpartition(":")
    host = host.strip("[]")
    if not colon or not host or any(c in host for c in "/?#@ ") or not port_text.isdigit():
        raise SpecError("--scheduler", f"{text!r} is not an address HOST:PORT; {hint}")
    port = int(port_text)
    if not 0 < port < 65536:
        raise SpecError("--scheduler", f"port {port} is outside 1-65535; {hint}")
    _check_host_name(host, hint)
    return f"tcp://{host}:{port}", host, port


def _check_host_name(host: str, hint: str) -> None:
    """Refuse a host that no resolver could look up (an empty or 64-character label, more
    than 253 characters) before a socket call raises a UnicodeError on it."""
    import ipaddress

    try:
        ipaddress.ip_address(host)
        return
    except ValueError:
        pass
    try:
        encoded = host.encode("idna")
    except (UnicodeError, ValueError):
        raise SpecError("--scheduler", f"cannot resolve the host name {host!r}: a dot-separated part of it "
                                       f"is empty or longer than 63 characters; {hint}") from None
    if len(encoded.rstrip(b".")) > 253:
        raise SpecError("--scheduler", f"cannot resolve the host name {host[:40]!r}… (longer than 253 "
                                       f"characters); {hint}")


def _probe_scheduler(host: str, port: int, timeout: float) -> None:
    """Check within ``timeout`` that a Dask server answers at host:port.

    A Dask server speaks first: it sends its handshake, a message whose first eight bytes
    are its length. A peer that stays silent, or whose first message could not be a
    handshake (a web server, another protocol), is refused here, before Dask would wait
    forever or try to allocate the length it read.
    """
    import socket
    import struct

    where = f"tcp://{host}:{port}"
    try:
        with socket.create_connection((host, port), timeout=timeout) as sock:
            sock.settimeout(timeout)
            head = b""
            while len(head) < 8:
                chunk = sock.recv(8 - len(head))
                if not chunk:
                    raise SimulationError(f"the service at {where} closed the connection: it is not a "
                                          "Dask scheduler. Check --scheduler.")
                head += chunk
    except TimeoutError:
        raise SimulationError(f"the service at {where} accepted the connection but did not answer "
                              f"within {timeout:g} s, as a Dask scheduler would. Check --scheduler.") from None
    except OSError as exc:
        raise SimulationError(f"cannot reach the Dask scheduler at {where}: {exc.strerror or exc}. "
                              "Start it (dask scheduler) or check --scheduler.") from None
    except (UnicodeError, ValueError) as exc:  # the resolver's own refusal of the name (idna)
        raise SpecError("--scheduler", f"cannot resolve the host name {host!r} ({exc}); give it as "
                                       "tcp://HOST:PORT with a valid host name or address.") from None
    (length,) = struct.unpack("<Q", head)
    if not 0 < length < 1 << 26:
        raise SimulationError(f"the service at {where} does not speak the Dask protocol. Check --scheduler.")


@contextlib.contextmanager
def _sigint_deferred(*, reraise: bool = True) -> Iterator[None]:
    """Hold Ctrl-C back while the block runs; raise it (``reraise``) when the block ends.

    Dask's start-up and shutdown are not safe to interrupt at an arbitrary point (an
    interrupted start-up left ``AssertionError: Status.init`` and hung workers); here a
    Ctrl-C is only noted, and acted on once the block is done.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    seen: list[int] = []
    old = signal.signal(signal.SIGINT, lambda signum, frame: seen.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
    if seen and reraise:
        raise KeyboardInterrupt


def _with_deadline(fn: Any, timeout: float) -> tuple[bool, Any, BaseException | None]:
    """Run ``fn()`` in a daemon thread; (finished, value, error) after at most ``timeout`` s."""
    box: dict[str, Any] = {}

    def target() -> None:
        try:
            box["value"] = fn()
        except BaseException as exc:  # noqa: BLE001 - handed to the caller
            box["error"] = exc

    t = threading.Thread(target=target, daemon=True, name="lyapforce-deadline")
    t.start()
    t.join(timeout)
    return (not t.is_alive(), box.get("value"), box.get("error"))


class DaskSession:
    """A Dask client (and LocalCluster) that always shuts down, within a bounded time.

    On leaving the ``with`` block, normally or by an exception (Ctrl-C included): the
    client and cluster are closed with a deadline of :data:`SHUTDOWN_TIMEOUT` s each, and
    any worker process of the LocalCluster still alive is then killed, so that nothing is
    left behind. SIGINT is held back while the cluster starts and while it shuts down, so
    a second Ctrl-C cannot break the shutdown.

    Parameters
    ----------
    scheduler : str, optional
        Address of a running scheduler (validated by :func:`scheduler_address`, probed
        within ``connect_timeout``); None starts a LocalCluster.
    workers : int
        LocalCluster worker processes.
    connect_timeout : float
        Seconds for reaching the scheduler, handshake included.
    """

    def __init__(self, scheduler: str | None, workers: int, *, connect_timeout: float = 10.0) -> None:
        self.scheduler = scheduler
        self.workers = int(workers)
        self.connect_timeout = float(connect_timeout)
        self.client: Any = None
        self.cluster: Any = None
        self.label = "LocalCluster" if scheduler is None else str(scheduler)
        self.futures: list[Any] = []
        self._children: list[Any] = []

    def __enter__(self) -> DaskSession:
        if self.scheduler is not None:
            address, host, port = scheduler_address(self.scheduler)
            self.label = address
            _probe_scheduler(host, port, self.connect_timeout)  # before Dask's (slow) import
            from dask.distributed import Client

            done, client, err = _with_deadline(
                lambda: Client(address, timeout=f"{self.connect_timeout}s"), self.connect_timeout + 2.0
            )
            if not done or err is not None:
                reason = "no answer in time" if not done else (str(err) or type(err).__name__)
                if isinstance(err, KeyboardInterrupt):
                    raise err
                raise SimulationError(f"cannot connect to the Dask scheduler at {address}: {reason}. "
                                      "Check --scheduler, or omit it for a LocalCluster.")
            self.client = client
            return self
        import dask
        import psutil
        from dask.distributed import Client, LocalCluster

        me = psutil.Process()
        before = {p.pid for p in me.children(recursive=True)}
        try:
            with dask.config.set({"distributed.worker.multiprocessing-method": "forkserver"}):
                _start_forkserver()
                with _sigint_deferred():
                    try:
                        # The workers ignore SIGINT (forked from a server that ignores it, and
                        # the preload for restarted ones): a Ctrl-C sent to the whole process
                        # group reaches only this process, which shuts them down.
                        self.cluster = LocalCluster(
                            n_workers=max(self.workers, 1), threads_per_worker=1, processes=True,
                            dashboard_address=":0", silence_logs=50, preload=[_WORKER_PRELOAD],
                        )
                        self.client = Client(self.cluster)
                    finally:
                        self._children = [
                            p for p in me.children(recursive=True)
                            if p.pid not in before and not _is_helper(p, me.pid)
                        ]
        except (OSError, TimeoutError, ValueError, RuntimeError) as exc:
            self._shutdown()
            raise SimulationError(f"cannot start a Dask LocalCluster of {self.workers} workers: {exc}") from None
        except BaseException:
            self._shutdown()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self._shutdown()

    def _shutdown(self) -> None:
        with _sigint_deferred(reraise=False):  # a second Ctrl-C cannot break the shutdown
            if self.client is not None:
                client = self.client
                _with_deadline(lambda: client.close(timeout=SHUTDOWN_TIMEOUT), SHUTDOWN_TIMEOUT + 0.5)
            if self.cluster is not None:
                cluster = self.cluster
                _with_deadline(lambda: cluster.close(timeout=SHUTDOWN_TIMEOUT), SHUTDOWN_TIMEOUT + 0.5)
            self._kill_children()
        self.client = self.cluster = None

    def _kill_children(self) -> None:
        import psutil

        alive = []
        for p in self._children:
            with contextlib.suppress(psutil.Error):
                if p.is_running():
                    p.kill()
                    alive.append(p)
        psutil.wait_procs(alive, timeout=1.0)
