r"""Campaigns of the whole 6-joint arm: many contact runs over sampled uncertainty (issue 21).

The 6-DOF sibling of :mod:`lyapforce.simulation.campaign`: the same pool, Dask cluster,
progress bar, Ctrl-C handling and work caps (:func:`lyapforce.simulation.campaign.execute_runs`,
:func:`~lyapforce.simulation.campaign.check_settings`), with a per-run function that runs
:func:`lyapforce.simulation.arm6.simulate_arm6` (the paper's law (16) in ``x = (p, L·φ)``, the
contact scenario, RK4) instead of the 3-coordinate simulation.

What a run samples (:class:`Uncertainty6`), from :func:`numpy.random.default_rng` of the seed
only, so every executor gives the same runs:

* the stiffness k, log-uniform in ``[environment.stiffness_min, stiffness_max]``;
* a tilt of the plane by an angle uniform in ``[0, tilt_max_deg]`` about a random axis
  perpendicular to the nominal normal, through ``environment.point``: the plane's normal
  n_p turns, the 6-D normal stays ``n = (n_p, 0)`` (contact at the tool frame's origin, no
  moment), so the run's equilibrium (12)-(13) is that of the tilted plane, which the run
  computes, and the certificate (41)-(43) does not depend on n;
* the start: at rest on the undeformed (tilted) plane, a signed tangential offset uniform in
  ``[−tangential_offset_max, tangential_offset_max]`` m from x_d along the plane's tangent
  t₁ that :func:`~lyapforce.simulation.arm6.simulate_arm6` uses, and an orientation offset
  φ − φ_d with each component uniform in ``[−orientation_offset_max, orientation_offset_max]``
  rad.

No payload is sampled: the 6-joint model takes none yet (``robot.payload`` is refused).

A run converges as a 3-coordinate run does (:data:`CRITERIA6`): not diverged, final force
error ``‖f − f_d‖ ≤ FINAL_FORCE_RTOL · max(f_dn, 1 N)`` and final ``‖x − x∞‖ ≤
FINAL_POSITION_ATOL`` (m, in x = (p, L·φ), so the orientation error counts as L·‖φ − φ_d‖),
with x∞ of (12) for the run's own stiffness and plane.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from lyapforce import tolerances as tol
from lyapforce.errors import LyapforceError, SpecError
from lyapforce.runtime.options import merged_options
from lyapforce.simulation.arm6 import Arm6Result, simulate_arm6
from lyapforce.simulation.campaign import (
    RunPlan,
    _continuous_step,
    _worst,
    check_settings,
    draw_surface,
    execute_runs,
)
from lyapforce.spec import Gains, Problem
from lyapforce.status import Controller, Engine, Scenario

__all__ = [
    "Uncertainty6",
    "Campaign6Sample",
    "Campaign6Metrics",
    "Campaign6Run",
    "Campaign6Summary",
    "Campaign6Result",
    "Campaign6Options",
    "CRITERIA6",
    "sample_campaign6",
    "run_sample6",
    "summarize6",
    "run_campaign6",
]

#: What a 6-DOF run must meet to count as converged (the 3-coordinate campaign's criteria).
CRITERIA6 = (
    f"not diverged, final ‖f − f_d‖ ≤ {tol.FINAL_FORCE_RTOL:g} · max(f_dn, 1 N) and final "
    f"‖x − x∞‖ ≤ {tol.FINAL_POSITION_ATOL:g} m in x = (p, L·φ), with x∞ from eq. (12) (orientation "
    "at φ_d) for the run's own stiffness and plane"
)


@dataclass(frozen=True)
class Uncertainty6:
    """What a 6-DOF campaign varies from run to run (the module docstring says how).

    Parameters
    ----------
    stiffness : bool
        Draw k log-uniformly in ``[environment.stiffness_min, stiffness_max]`` (else the
        nominal k).
    tilt_max_deg : float
        Largest tilt of the plane's normal n_p about a random axis through ``x0``, degrees
        (below 60).
    tangential_offset_max : float
        Largest start offset from x_d along the plane, m (uniform in [-max, max]); the
        default is the 6-joint simulation's own start offset, 1 cm.
    orientation_offset_max : float
        Largest |φ_i − φ_d,i| of each component at the start, rad (uniform in [-max, max]);
        the default, 0.03 rad (1.7°), is the largest component of the 6-joint simulation's
        own start, and lies well inside the example's orientation box of ±0.15 rad.
    """

    stiffness: bool = True
    tilt_max_deg: float = 5.0
    tangential_offset_max: float = 0.01
    orientation_offset_max: float = 0.03

    def __post_init__(self) -> None:
        for name in ("tilt_max_deg", "tangential_offset_max", "orientation_offset_max"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise SpecError(f"uncertainty.{name}", f"must be a finite number >= 0, got {v!r}.")
        if self.tilt_max_deg >= 60.0:
            raise SpecError("uncertainty.tilt_max_deg", "must be below 60 degrees.")


@dataclass(frozen=True)
class Campaign6Sample:
    """The plant and start of one 6-DOF run.

    Attributes
    ----------
    index : int
        Run number.
    stiffness : float
        k, N/m.
    tilt_deg : float
        Tilt of the plane from the nominal one, degrees.
    normal : tuple of float
        The tilted unit normal n_p (the 6-D normal is (n_p, 0)).
    tangential_offset : float
        Start offset from x_d along the plane, m.
    orientation_offset : tuple of float
        φ − φ_d at the start, rad.
    """

    index: int
    stiffness: float
    tilt_deg: float
    normal: tuple[float, float, float]
    tangential_offset: float
    orientation_offset: tuple[float, float, float]


@dataclass(frozen=True)
class Campaign6Metrics:
    """What one 6-DOF run measured (from its :class:`~lyapforce.simulation.arm6.Arm6Summary` and samples).

    Attributes
    ----------
    branch : str
        IK branch of the start.
    engine : Engine
        ``"compiled"`` or ``"python"``: which loop ran.
    distance_to_equilibrium : float
        Final ‖x − x∞‖ in x = (p, L·φ), m.
    position_error : float
        Final ‖p − x∞,p‖, m.
    orientation_error : float
        Final ‖φ − φ_d‖, rad.
    final_force_error : float
        Final ‖f − f_d‖, N (the normal force's error: f and f_d are along n).
    final_force_rel_error : float or None
        ``final_force_error / f_dn`` (None when f_dn = 0).
    peak_force : float
        Largest normal force ``nᵀf`` over every integration step of the run, N (0 if never
        in contact).
    force_overshoot : float
        ``max(0, peak_force − f_dn)``, N.
    max_penetration : float
        Largest nᵀ(x − x0), m.
    contact_losses : int
        Times the contact opened after being made.
    diverged : bool
        Joint speeds beyond 1000 rad/s or a non-finite state.
    converged : bool
        The criteria of :data:`CRITERIA6`.
    real_time_factor : float
        Simulated / wall time of the loop.
    """

    branch: str
    engine: Engine
    distance_to_equilibrium: float
    position_error: float
    orientation_error: float
    final_force_error: float
    final_force_rel_error: float | None
    peak_force: float
    force_overshoot: float
    max_penetration: float
    contact_losses: int
    diverged: bool
    converged: bool
    real_time_factor: float


@dataclass(frozen=True)
class Campaign6Run:
    """Outcome of one 6-DOF run.

    Attributes
    ----------
    sample : Campaign6Sample
        The plant and start.
    metrics : Campaign6Metrics or None
        The run's metrics; None when it could not be set up (``error``).
    success : bool
        Whether the run converged (:data:`CRITERIA6`).
    wall_time : float
        Seconds spent on the run (start pose and loop).
    error : str or None
        Why the run could not be set up (e.g. an unreachable start).
    """

    sample: Campaign6Sample
    metrics: Campaign6Metrics | None
    success: bool
    wall_time: float
    error: str | None = None


@dataclass(frozen=True)
class Campaign6Summary:
    """Success rate and worst metrics of a 6-DOF campaign.

    Attributes
    ----------
    runs, successes, diverged, errors : int
        Counts.
    success_rate : float
        ``successes / runs``.
    criteria : str
        The success criteria, in words (:data:`CRITERIA6`).
    coordinates : str
        The "6-DOF: position and orientation, coordinates x = (p, L·φ) …" line of every 6-DOF
        output (:func:`lyapforce.plant.bounds.six_dof_text`).
    worst_distance_to_equilibrium : float or None
        Largest final ‖x − x∞‖, m.
    worst_position_error : float or None
        Largest final ‖p − x∞,p‖, m.
    worst_orientation_error : float or None
        Largest final ‖φ − φ_d‖, rad.
    worst_final_force_error : float or None
        Largest final ‖f − f_d‖, N.
    worst_final_force_rel_error : float or None
        Largest final relative force error.
    worst_peak_force : float or None
        Largest peak normal force, N.
    worst_force_overshoot : float or None
        Largest force overshoot, N.
    max_contact_losses : int
        Most contact losses in one run.
    runs_lost_contact : int
        Runs that lost contact at least once.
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
    coordinates: str
    worst_distance_to_equilibrium: float | None
    worst_position_error: float | None
    worst_orientation_error: float | None
    worst_final_force_error: float | None
    worst_final_force_rel_error: float | None
    worst_peak_force: float | None
    worst_force_overshoot: float | None
    max_contact_losses: int
    runs_lost_contact: int
    worst_max_penetration: float | None
    worst_run: int | None


@dataclass(frozen=True)
class Campaign6Result:
    """A finished 6-DOF campaign.

    Attributes
    ----------
    problem : str
        Name of the nominal problem.
    dof : int
        6.
    robot : str
        The arm.
    branch : str
        IK branch every run starts on.
    gains : Gains
        The gains every run used.
    rho : float or None
        Their certificate's ρ, 1/s (not used by the runs: reported with the gains).
    scenario : Scenario
        ``"contact"``: what the 6-joint campaign runs.
    controller : Controller
        ``"paper"`` (law (16)).
    duration, sample_period : float
        Simulated time and controller period of each run, s (0: continuous time).
    uncertainty : Uncertainty6
        What was varied.
    seed : int
        Seed of the sampling.
    runs : tuple of Campaign6Run
        Every run, in index order.
    summary : Campaign6Summary
        Success rate and worst metrics.
    wall_time : float
        Seconds for the whole campaign (cluster start included).
    workers : int
        Worker processes used (0: in this process).
    scheduler : str
        ``"local"``, ``"processes"``, ``"LocalCluster"`` or the scheduler address.
    """

    problem: str
    dof: int
    robot: str
    branch: str
    gains: Gains
    rho: float | None
    scenario: Scenario
    controller: Controller
    duration: float
    sample_period: float
    uncertainty: Uncertainty6
    seed: int
    runs: tuple[Campaign6Run, ...]
    summary: Campaign6Summary
    wall_time: float
    workers: int
    scheduler: str


@dataclass(frozen=True)
class Campaign6Options:
    """How a 6-DOF campaign is run: the settings of :func:`run_campaign6`, each with its default.

    Parameters
    ----------
    runs : int
        Number of runs.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``); the runs go there.
    workers : int
        Worker processes of the pool or LocalCluster; 0 runs everything in this process (as
        :class:`lyapforce.simulation.campaign.CampaignOptions`).
    seed : int
        Seed of the sampling (:func:`sample_campaign6`).
    duration : float, optional
        Simulated time of each run, s (default: the problem's).
    sample_period : float, optional
        Controller period T, s (default: the problem's; T > 0 holds the law's torque over each
        period, through the problem's digital loop — its ``[sensor]`` filter and delay, integral
        variant, set-point ramp and computation delay — as ``lyapforce simulate`` does).
    uncertainty : Uncertainty6, optional
        What to vary.
    branch : str, optional
        IK branch every run starts on (default:
        :func:`lyapforce.plant.bounds.simulation_branch`, the branch of the largest λ_M for
        ``workspace.branch = "worst"``, which needs the problem's bounds once in this process).
    connect_timeout : float
        Seconds to wait for the scheduler.
    executor : {"auto", "processes", "serial", "dask"}
        As :class:`lyapforce.simulation.campaign.CampaignOptions`.
    """

    runs: int = 100
    scheduler: str | None = None
    workers: int = 2
    seed: int = 0
    duration: float | None = None
    sample_period: float | None = None
    uncertainty: Uncertainty6 | None = None
    branch: str | None = None
    connect_timeout: float = 10.0
    executor: str = "auto"


# --------------------------------------------------------------------------- sampling
def sample_campaign6(
    problem: Problem, runs: int, *, uncertainty: Uncertainty6 | None = None, seed: int = 0
) -> list[Campaign6Sample]:
    """Draw the plants and starts of a 6-DOF campaign (reproducible for a given ``seed``).

    Parameters
    ----------
    problem : Problem
        The nominal problem (plane and stiffness range).
    runs : int
        Number of runs, >= 1.
    uncertainty : Uncertainty6, optional
        What to vary; default :class:`Uncertainty6`.
    seed : int
        Seed of :func:`numpy.random.default_rng`.

    Returns
    -------
    list of Campaign6Sample
    """
    if int(runs) < 1:
        raise SpecError("runs", f"must be >= 1, got {runs!r}.")
    unc = uncertainty or Uncertainty6()
    rng = np.random.default_rng(seed)
    env = problem.environment
    out = []
    for i in range(int(runs)):
        k, tilt, n = draw_surface(rng, env, unc.stiffness, unc.tilt_max_deg)
        offset = unc.tangential_offset_max * float(rng.uniform(-1.0, 1.0))
        dphi = unc.orientation_offset_max * rng.uniform(-1.0, 1.0, size=3)
        out.append(Campaign6Sample(
            index=i, stiffness=k, tilt_deg=math.degrees(tilt),
            normal=tuple(float(v) for v in n),  # type: ignore[arg-type]
            tangential_offset=offset,
            orientation_offset=tuple(float(v) for v in dphi),  # type: ignore[arg-type]
        ))
    return out


# --------------------------------------------------------------------------- one run
_ARMS: dict[Any, Any] = {}


def _arm6(problem: Problem) -> Any:
    """The problem's 6-joint arm in its coordinates, loaded once per process (workers reuse it)."""
    box = problem.pose_box()
    key = (problem.robot, box.coordinates)
    if key not in _ARMS:
        from lyapforce.plant.operational import load_arm6

        assert problem.robot is not None  # check_settings refused a problem without one
        _ARMS[key] = load_arm6(problem.robot, box.coordinates)
    return _ARMS[key]


def _metrics(res: Arm6Result, normal: np.ndarray, f_dn: float) -> Campaign6Metrics:
    """A run's metrics: its summary, the peak of nᵀf over the kept samples and the verdict."""
    s = res.summary
    fn = res.f[:, :3] @ normal  # f = k·pen·(n_p, 0), so nᵀf is the normal force
    peak = float(max(0.0, float(np.max(fn)))) if fn.size else 0.0
    converged = (not s.diverged and s.final_force_error <= tol.FINAL_FORCE_RTOL * max(f_dn, 1.0)
                 and s.distance_to_equilibrium <= tol.FINAL_POSITION_ATOL)
    return Campaign6Metrics(
        branch=s.branch, engine=s.engine, distance_to_equilibrium=s.distance_to_equilibrium,
        position_error=s.position_error, orientation_error=s.orientation_error,
        final_force_error=s.final_force_error,
        final_force_rel_error=(s.final_force_error / f_dn) if f_dn > 0 else None,
        peak_force=peak, force_overshoot=max(0.0, peak - f_dn), max_penetration=s.max_penetration,
        contact_losses=s.contact_losses, diverged=s.diverged, converged=bool(converged),
        real_time_factor=s.real_time_factor,
    )


def run_sample6(
    problem: Problem,
    gains: Gains,
    sample: Campaign6Sample,
    *,
    branch: str,
    duration: float | None = None,
    sample_period: float | None = None,
) -> Campaign6Run:
    """Run the 6-joint contact simulation for one sampled plant (what each pool or Dask task executes).

    Parameters
    ----------
    problem : Problem
        The nominal 6-DOF problem.
    gains : Gains
        The gains.
    sample : Campaign6Sample
        The plant and start of this run.
    branch : str
        IK branch of the start.
    duration : float, optional
        Simulated time, s.
    sample_period : float, optional
        Controller period, s (0: continuous time; default the problem's).

    Returns
    -------
    Campaign6Run
    """
    t0 = time.perf_counter()
    env = dataclasses.replace(problem.environment, normal=sample.normal, stiffness=sample.stiffness)
    prob_i = dataclasses.replace(problem, environment=env)
    T = problem.simulation.sample_period if sample_period is None else float(sample_period)
    try:
        # record_every=1: the peak force is taken over every integration step, not every tenth
        res = simulate_arm6(prob_i, gains, arm=_arm6(problem), branch=branch, duration=duration,
                            sample_period=T, substeps=1, stiffness=sample.stiffness,
                            tangential_offset=sample.tangential_offset,
                            orientation_offset=sample.orientation_offset, record_every=1)
    except LyapforceError as exc:
        return Campaign6Run(sample, None, False, time.perf_counter() - t0, str(exc))
    m = _metrics(res, env.n, float(problem.task.force))
    return Campaign6Run(sample, m, m.converged, time.perf_counter() - t0)


# --------------------------------------------------------------------------- summary
def summarize6(runs: Sequence[Campaign6Run], *, coordinates: str = "") -> Campaign6Summary:
    """Success rate and worst metrics of a set of 6-DOF runs.

    Parameters
    ----------
    runs : sequence of Campaign6Run
        The runs.
    coordinates : str
        The 6-DOF coordinates line (:func:`lyapforce.plant.bounds.six_dof_text`).

    Returns
    -------
    Campaign6Summary
    """
    ok = [r for r in runs if r.metrics is not None]
    ms = [r.metrics for r in ok if r.metrics is not None]
    successes = sum(r.success for r in runs)
    worst_run = max(ok, key=lambda r: r.metrics.distance_to_equilibrium).sample.index if ok else None  # type: ignore[union-attr]
    return Campaign6Summary(
        runs=len(runs), successes=int(successes), diverged=sum(m.diverged for m in ms),
        errors=sum(r.metrics is None for r in runs),
        success_rate=successes / len(runs) if runs else 0.0,
        criteria=CRITERIA6, coordinates=coordinates,
        worst_distance_to_equilibrium=_worst([m.distance_to_equilibrium for m in ms]),
        worst_position_error=_worst([m.position_error for m in ms]),
        worst_orientation_error=_worst([m.orientation_error for m in ms]),
        worst_final_force_error=_worst([m.final_force_error for m in ms]),
        worst_final_force_rel_error=_worst([m.final_force_rel_error for m in ms]),
        worst_peak_force=_worst([m.peak_force for m in ms]),
        worst_force_overshoot=_worst([m.force_overshoot for m in ms]),
        max_contact_losses=max((m.contact_losses for m in ms), default=0),
        runs_lost_contact=sum(m.contact_losses >= 1 for m in ms),
        worst_max_penetration=_worst([m.max_penetration for m in ms]),
        worst_run=worst_run,
    )


# --------------------------------------------------------------------------- campaign
def _prepare6(problem: Problem, gains: Gains, samples: Sequence[Campaign6Sample], kwargs: dict[str, Any]) -> None:
    """Load the arm here (forked workers inherit it) and the compiled 6-joint core when it is
    cached or the campaign repays its compile (:func:`lyapforce.simulation.arm6.prepare6`)."""
    from lyapforce.simulation.arm6 import prepare6

    prepare6(problem, gains, _arm6(problem), len(samples) * _steps6(problem, kwargs), branch=kwargs["branch"])


def _steps6(problem: Problem, kwargs: dict[str, Any]) -> int:
    """Integration steps of one 6-DOF run."""
    d = problem.simulation.duration if kwargs.get("duration") is None else kwargs["duration"]
    T = problem.simulation.sample_period if kwargs.get("sample_period") is None else kwargs["sample_period"]
    return int(float(d) / (float(T) if T and T > 0 else _continuous_step(problem)))


def _checked_start(problem: Problem, unc: Uncertainty6) -> None:
    """Refuse an orientation offset that can start a run outside the problem's orientation box
    (the box the bounds, and so the certificate, cover)."""
    box = problem.pose_box()
    phi_d = problem.task.orientation or (0.0, 0.0, 0.0)
    d = unc.orientation_offset_max
    for i in range(3):
        if phi_d[i] - d < box.orientation_lower[i] or phi_d[i] + d > box.orientation_upper[i]:
            raise SpecError(
                "uncertainty.orientation_offset_max",
                f"{d:g} rad takes φ_{i + 1} = {phi_d[i]:g} ± {d:g} rad outside the orientation box "
                f"[{box.orientation_lower[i]:g}, {box.orientation_upper[i]:g}] rad the certificate "
                "covers; give a smaller offset or widen workspace.orientation_box.",
            )


def run_campaign6(
    problem: Problem,
    gains: Gains,
    options: Campaign6Options | None = None,
    *,
    rho: float | None = None,
    show_progress: bool | None = None,
    **settings: Any,
) -> Campaign6Result:
    """Run a campaign of 6-joint contact simulations over sampled uncertainty (the module docstring).

    Parameters
    ----------
    problem : Problem
        The nominal 6-DOF problem (``[robot] dof = 6``).
    gains : Gains
        The gains every run uses.
    rho : float, optional
        Certificate ρ, 1/s (kept with the result).
    show_progress : bool, optional
        Progress bar (default: when stderr is a terminal).
    options : Campaign6Options, optional
        How the campaign is run; default ``Campaign6Options()``.
    **settings
        Fields of :class:`Campaign6Options`, each overriding ``options``.

    Returns
    -------
    Campaign6Result

    Raises
    ------
    SpecError
        A problem that is not 6-DOF, or bad settings (named).
    WorkLimitError
        Above a cap of :mod:`lyapforce.runtime.limits`.
    SimulationError
        If the Dask cluster cannot be started or reached, or the scheduler given has no workers.
    """
    o = merged_options(Campaign6Options, options, settings, owner="run_campaign6")
    if not problem.six_dof:
        raise SpecError("robot.dof", "run_campaign6 needs a 6-DOF problem ([robot] dof = 6); for a "
                                     "3-coordinate one use lyapforce.simulation.campaign.run_campaign.")
    unc = o.uncertainty or Uncertainty6()
    if not isinstance(unc, Uncertainty6):
        raise SpecError("uncertainty", f"expected an Uncertainty6, got {type(unc).__name__}.")
    workers = check_settings(problem, o.runs, workers=o.workers, executor=o.executor, scheduler=o.scheduler,
                             duration=o.duration, sample_period=o.sample_period)
    _checked_start(problem, unc)
    arm = _arm6(problem)
    if o.branch is None:
        from lyapforce.plant.bounds import simulation_branch

        branch = simulation_branch(problem, arm)  # type: ignore[arg-type]
    elif o.branch in arm.branch_names:
        branch = o.branch
    else:
        raise SpecError("branch", f"unknown IK branch {o.branch!r}; choose one of {', '.join(arm.branch_names)}.")
    from lyapforce.plant.bounds import coordinates_document, six_dof_text

    line = six_dof_text(coordinates_document(arm, problem.pose_box()), float(gains.kp), float(gains.kd))
    samples = sample_campaign6(problem, o.runs, uncertainty=unc, seed=o.seed)
    t0 = time.perf_counter()
    plan = RunPlan(run=run_sample6, prepare=_prepare6,
                   kwargs=dict(branch=branch, duration=o.duration, sample_period=o.sample_period))
    results, label, used = execute_runs(problem, gains, samples, plan, workers=workers, scheduler=o.scheduler,
                                        executor=o.executor, connect_timeout=o.connect_timeout,
                                        show_progress=show_progress)
    sim = problem.simulation
    return Campaign6Result(
        problem=problem.name, dof=6, robot=arm.name, branch=str(branch), gains=gains, rho=rho,
        scenario=Scenario.CONTACT, controller=Controller.PAPER,
        duration=sim.duration if o.duration is None else float(o.duration),
        sample_period=sim.sample_period if o.sample_period is None else float(o.sample_period),
        uncertainty=unc, seed=int(o.seed), runs=tuple(results),
        summary=summarize6(results, coordinates=line), wall_time=time.perf_counter() - t0,
        workers=used, scheduler=label,
    )
