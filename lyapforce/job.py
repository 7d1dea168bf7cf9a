"""The main job: problem → bounds → gains → certificate → simulations → a frozen :class:`JobResult`.

This is where the numbers of a stability report are computed, by calling the other
modules in the order of the package's data flow (spec → symbolic → conditions →
synthesis / robots → bounds → simulate). :mod:`lyapforce.report` only renders a
:class:`JobResult`; it computes nothing.

Stages of :func:`run_job`:

1. **bounds** — λ_m, λ_M and Φ of eqs. (28) and (37) from the robot model over the
   workspace, or the raw ``[bounds]`` table (:func:`lyapforce.gains.workflow.problem_bounds`).
2. **derivation** — the symbolic rebuild of the proof and its errata table
   (:func:`lyapforce.derivation.symbolic.derive`).
3. **design** — the gains from the one workflow (:func:`lyapforce.gains.workflow.design`, as
   ``lyapforce tune``): tuned with the controller's period T as a constraint unless the
   problem fixes ``[gains]``; their check: ρ window, conditions (41)–(43), margins.
4. **certificate** — the eigenvalues of the blocks of P (40) at the worst-case B and of
   the −V̇ bound (38); the numpy re-check is what decides "certified".
5. **simulations** — the paper's law (16) against full compensation (9)+(11) in the
   contact scenario, the unplanned-contact scenario, and a small campaign over sampled
   uncertainty (:mod:`lyapforce.simulation.simulate`).
6. **region** — the certified region in the (k_P, k_D) plane at the chosen k_F, k_I.
7. **beyond** — beyond the paper: the exact (Routh–Hurwitz) stable share of that
   grid that (41)–(43) certify and the linearised verdict of the chosen gains
   (:mod:`lyapforce.analysis.linear`); the polytopic Lyapunov SDP and its decay rate
   (:mod:`lyapforce.analysis.polytopic`); the guaranteed region of attraction
   (:mod:`lyapforce.analysis.attraction`); the largest sample period (:mod:`lyapforce.analysis.sampled`).
8. **envelope** — which surfaces the gains can touch and how fast they can approach them
   (:func:`lyapforce.gains.envelope.envelope`): the largest stiffness of the linearised continuous
   and digital loops and the largest bounce-free approach speed, confirmed by nonlinear
   point-mass simulations either side of it (not in quick mode).

A :class:`JobResult` holds the library's own result objects — the workflow's
:class:`~lyapforce.gains.workflow.Design` (bounds, gains, :class:`~lyapforce.analysis.conditions.CheckResult`
and its certificate), each simulation's :class:`~lyapforce.simulation.simulate.SimulationSummary`, the
:class:`~lyapforce.simulation.campaign.CampaignResult`, the beyond-the-paper results of
:mod:`lyapforce.analysis.linear`, :mod:`lyapforce.analysis.polytopic`, :mod:`lyapforce.analysis.attraction` and
:mod:`lyapforce.analysis.sampled` — plus down-sampled traces (:class:`lyapforce.simulation.traces.Trace`) and the
region grid. The verdict (:attr:`JobResult.scope`), each run and each beyond-the-paper result
carry a :class:`~lyapforce.status.Scope` saying what they cover. It serialises with
:func:`lyapforce.spec.to_dict`; :func:`lyapforce.export.report_json.job_document` is the ``report.json`` document. The
report's wording lives in :mod:`lyapforce.report.wording`.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from importlib import metadata
from typing import Any, TypeVar

from lyapforce import __version__
from lyapforce.analysis.attraction import RegionOfAttraction, region_of_attraction
from lyapforce.analysis.conditions import (
    CertifiedRegion,
    CheckResult,
    DecayRate,
    certificate_failures,
    certified_region,
    linearized_decay_rate,
)
from lyapforce.analysis.digital_loop import DigitalLoop
from lyapforce.analysis.grid import GainGrid
from lyapforce.analysis.linear import (
    LinearizedVerdict,
    RegionComparison,
    linearized_verdict,
    region_comparison,
)
from lyapforce.analysis.polytopic import PolytopicCertificate, max_decay_rate
from lyapforce.analysis.sampled import SamplePeriodLimit, max_sample_period
from lyapforce.derivation.forms import EquationCheck  # a plain record: the job never imports sympy
from lyapforce.errors import LyapforceError, SpecError
from lyapforce.gains.envelope import Envelope, EnvelopePlan, envelope_plan
from lyapforce.gains.workflow import Design, ProblemBounds, problem_bounds
from lyapforce.gains.workflow import design as design_gains
from lyapforce.plant.bounds import simulation_branch as branch_simulated
from lyapforce.plant.robots import load_robot
from lyapforce.runtime.progress import progress_bar
from lyapforce.simulation.approach import CONTINUOUS_APPROACH_PERIOD
from lyapforce.simulation.arm6 import Arm6Summary, simulate_arm6
from lyapforce.simulation.campaign import CampaignResult, Uncertainty, run_campaign
from lyapforce.simulation.campaign6 import Campaign6Result
from lyapforce.simulation.simulate import (
    SimulationMetrics,
    simulate,
    simulation_problem,
)
from lyapforce.simulation.traces import Trace, trace_of, trace_of6
from lyapforce.spec import Gains, PlantBounds, Problem, Workspace
from lyapforce.status import (
    ENVELOPE_ISOTROPIC,
    LINEAR_EXACT_ISOTROPIC,
    LINEAR_SEARCH_ANY_SPD,
    POLYTOPIC_ALIGNED,
    POLYTOPIC_ISOTROPIC,
    SAMPLED_DATA_ISOTROPIC,
    SIMULATED,
    BoundsKind,
    Controller,
    EnvelopeStatus,
    Scenario,
    Scope,
    TimeModel,
    theorem_scope,
)

T = TypeVar("T")

__all__ = [
    "DerivationSummary",
    "Run",
    "RegionGrid",
    "Beyond",
    "JobResult",
    "QUICK",
    "FULL",
    "JobSettings",
    "run_job",
    "collect_versions",
    "default_command",
    "envelope_scope_text",
    "simulation_scope",
]

#: Distributions whose versions a report lists (import name in brackets where it differs).
VERSIONED_PACKAGES = ("lyapforce", "cvxpy", "clarabel", "pin", "numpy", "sympy", "scipy", "typst")


# --------------------------------------------------------------------------- sub-results
@dataclass(frozen=True)
class DerivationSummary:
    """The symbolic derivation as LaTeX strings (sympy objects do not serialise).

    Parameters
    ----------
    conditions : tuple of (str, str)
        ``(eq, LaTeX)`` of each derived condition (41)–(43).
    rho_window : tuple of (str, str, str)
        ``(side, eq, LaTeX)`` of each bound of the ρ window (``side`` is ``"lower"``/``"upper"``).
    equations : tuple of EquationCheck
        The errata table (:class:`lyapforce.derivation.forms.EquationCheck`, as derived).
    """

    conditions: tuple[tuple[str, str], ...]
    rho_window: tuple[tuple[str, str, str], ...]
    equations: tuple[EquationCheck, ...]


@dataclass(frozen=True, eq=False)
class Run:
    """One simulation: the library's summary of the run and its down-sampled trace.

    Parameters
    ----------
    summary : SimulationSummary or Arm6Summary
        :class:`lyapforce.simulation.simulate.SimulationSummary` (settings and metrics, peak force
        included), or for a 6-DOF problem :class:`lyapforce.simulation.arm6.Arm6Summary` (the same
        metrics, with the orientation and the 6-D equilibrium besides).
    trace : Trace
        Its time series, down-sampled (:func:`lyapforce.simulation.traces.trace_of`).
    scope : Scope
        What a simulation shows (:data:`lyapforce.status.SIMULATED`): particular runs, not a proof.
    """

    summary: Any
    trace: Trace
    scope: Scope = SIMULATED

    @property
    def six_dof(self) -> bool:
        """Whether this is a run of the whole 6-joint arm in x = (p, L·φ)."""
        return isinstance(self.summary, Arm6Summary)

    @property
    def scenario(self) -> str:
        """``"contact"``, ``"unplanned"`` or ``"setpoint"``."""
        return str(self.summary.scenario)

    @property
    def controller(self) -> str:
        """``"paper"`` (law (16)) or ``"full"`` (law (9)+(11))."""
        return str(self.summary.controller)

    @property
    def metrics(self) -> SimulationMetrics:
        """The run's :class:`~lyapforce.simulation.simulate.SimulationMetrics`."""
        m = self.summary.metrics
        assert m is not None  # every run the job makes has its metrics
        return m

    @property
    def converged(self) -> bool:
        """Whether the run ended within tolerance of x∞ (12) and f_d (13)."""
        return bool(self.summary.metrics.converged)

    @property
    def lost_contact(self) -> bool:
        """Whether the run left the surface after first touching it."""
        return self.summary.metrics.contact_losses > 0


@dataclass(frozen=True, eq=False)
class RegionGrid(CertifiedRegion):
    """The certified region of the job: a :class:`~lyapforce.analysis.conditions.CertifiedRegion`
    on a log-spaced grid around the limits, plus what the job draws with it.

    Parameters
    ----------
    grid, certified, robustness, bounds
        As in :class:`lyapforce.analysis.conditions.CertifiedRegion` (the grid holds k_P, k_D
        and the chosen k_F, k_I; ``certified[i, j]`` is for ``(kd[i], kp[j])``; ``robustness``
        is γ*, the factor by which λ_M and Φ may both grow at each point).
    chosen : tuple of float
        The chosen (k_P, k_D).
    limits : tuple of float
        (kp_min, kp_max, kd_min, kd_max) of the problem, drawn as a box.
    robustness_min : float
        γ_min of the design (the region with γ* >= γ_min is the robustly certified one).
    """

    chosen: tuple[float, float]
    limits: tuple[float, float, float, float]
    robustness_min: float = 1.0


@dataclass(frozen=True, eq=False)
class Beyond:
    """Beyond the paper: the finished modules' own results, each with its scope.

    A part that could not be computed is None and says why in ``notes``.

    Parameters
    ----------
    comparison : RegionComparison
        Exact (Routh–Hurwitz) against certified on the region's grid
        (:func:`lyapforce.analysis.linear.region_comparison`).
    linearized : LinearizedVerdict
        Eigenvalue verdict of the chosen gains over the ranges (:func:`lyapforce.analysis.linear.linearized_verdict`).
    polytopic : PolytopicCertificate, optional
        The polytopic Lyapunov SDP at its largest decay rate (:func:`lyapforce.analysis.polytopic.max_decay_rate`).
    attraction : RegionOfAttraction, optional
        Guaranteed initial conditions (:func:`lyapforce.analysis.attraction.region_of_attraction`).
    e_max : float
        Radius of the error ball ``‖e‖ <= e_max`` over which Φ (28) holds, m.
    e_max_assumed : bool
        The problem gives raw bounds and no workspace: ``e_max`` is the default of ``workspace.e_max``.
    sample_period : float
        The controller's period T, s (0: continuous).
    period_limit, period_limit_delay : SamplePeriodLimit, optional
        Largest stable T without and with a one-sample delay (:func:`lyapforce.analysis.sampled.max_sample_period`).
    polytopic_region : str
        What was done about the SDP-certified gain region.
    notes : tuple of str
        Why a part is missing, and what each part assumes.
    exact_scope, linearized_scope, polytopic_scope, sampled_scope : Scope
        What each linearised result covers (all: B and k frozen in time).
    attraction_scope : Scope
        What the region of attraction covers (the theorem's scope: it comes from V (29)).
    digital_loop : DigitalLoop, optional
        The problem's digital loop (None in continuous time); ``period_limit`` is of that loop
        (its sensor and computation delay), ``period_limit_delay`` of it with a one-sample
        computation delay.
    """

    comparison: RegionComparison
    linearized: LinearizedVerdict
    polytopic: PolytopicCertificate | None
    attraction: RegionOfAttraction | None
    e_max: float
    e_max_assumed: bool
    sample_period: float
    period_limit: SamplePeriodLimit | None
    period_limit_delay: SamplePeriodLimit | None
    polytopic_region: str = ""
    notes: tuple[str, ...] = ()
    exact_scope: Scope = LINEAR_EXACT_ISOTROPIC
    linearized_scope: Scope = LINEAR_SEARCH_ANY_SPD
    polytopic_scope: Scope = POLYTOPIC_ISOTROPIC
    sampled_scope: Scope = SAMPLED_DATA_ISOTROPIC
    attraction_scope: Scope = field(default_factory=lambda: theorem_scope(BoundsKind.GIVEN))
    digital_loop: Any = None


@dataclass(frozen=True, eq=False)
class JobResult:
    """Everything a stability report shows, computed by :func:`run_job`.

    Parameters
    ----------
    problem : Problem
        The design problem.
    source : str
        Where it came from (a path, or ``"built-in default"``).
    command : str
        The command that reproduces the report.
    created : str
        UTC time stamp, ISO 8601.
    quick : bool
        Whether the job ran in quick mode (short simulations, tiny campaign, coarse grid).
    versions : tuple of (str, str)
        Versions of lyapforce and of its solvers and libraries.
    design : Design
        Stages 1 and 3: the workflow's bounds, gains and check (:class:`lyapforce.gains.workflow.Design`).
    derivation : DerivationSummary
        Stage 2.
    decay_rate : DecayRate
        Worst-case decay rate of the linearised loop over sampled B and k (the tune's, or
        :func:`lyapforce.analysis.conditions.linearized_decay_rate` for given gains).
    force_rate : float
        ω = k_I/(1 + k_F), 1/s: the speed of the force loop in stiff contact.
    certificate_failures : tuple of str
        Stage 4: what failed the numpy re-check of the certificate (empty: it passed).
    runs : tuple of Run
        Stage 5: single simulations.
    campaign : CampaignResult or Campaign6Result, optional
        Stage 5: the campaign (:class:`lyapforce.simulation.campaign.CampaignResult`; a 6-DOF
        problem's :class:`lyapforce.simulation.campaign6.Campaign6Result`).
    region : RegionGrid, optional
        Stage 6.
    beyond : Beyond, optional
        Stage 7: beyond the paper.
    envelope : Envelope, optional
        Stage 8: the envelope of the gains (:class:`lyapforce.gains.envelope.Envelope`); None when it
        could not be computed (``notes`` says why).
    timings : tuple of (str, float)
        Wall time of each stage, s (the bounds and design stages of a design handed in to
        :func:`run_job` say so in their names, with the time spent on them before the job when
        the caller gave it).
    notes : tuple of str
        Warnings raised along the way (solver inaccurate, a stage skipped, ...).
    settings : JobSettings, optional
        The sizes of the work done (:data:`QUICK` or :data:`FULL`).
    side_by_side : SideBySide, optional
        The stages that ran at the same time, and their wall time together.
    simulation_branch : str, optional
        The IK branch the simulations and the campaign start on
        (:func:`lyapforce.plant.bounds.simulation_branch`: the workspace's named branch, or for
        ``"worst"`` the branch of the largest λ_M); None when no simulation ran.
    """

    problem: Problem
    source: str
    command: str
    created: str
    quick: bool
    versions: tuple[tuple[str, str], ...]
    design: Design
    derivation: DerivationSummary
    decay_rate: DecayRate | None = None
    force_rate: float | None = None
    certificate_failures: tuple[str, ...] = ()
    runs: tuple[Run, ...] = ()
    campaign: CampaignResult | Campaign6Result | None = None
    region: RegionGrid | None = None
    beyond: Beyond | None = None
    envelope: Envelope | None = None
    timings: tuple[tuple[str, float], ...] = ()
    notes: tuple[str, ...] = field(default=())
    settings: JobSettings | None = None
    side_by_side: SideBySide | None = None

    @property
    def total_seconds(self) -> float:
        """The job's time, s: the sum of ``timings`` less the overlap of the stages that ran
        side by side (:attr:`side_by_side`)."""
        total = sum(t for _, t in self.timings)
        sb = self.side_by_side
        if sb is not None:
            own = sum(t for name, t in self.timings if name in sb.stages)
            total -= max(own - sb.wall_seconds, 0.0)
        return total
    simulation_branch: str | None = None

    @property
    def bounds(self) -> ProblemBounds:
        """The plant bounds and how they were obtained (:class:`lyapforce.gains.workflow.ProblemBounds`)."""
        return self.design.bounds

    @property
    def check(self) -> CheckResult:
        """The check of the gains: ρ window, conditions, margins, certificate."""
        return self.design.check

    @property
    def certified(self) -> bool:
        """The verdict: the check certifies and the certificate's numpy re-check passed."""
        return bool(self.design.certified) and not self.certificate_failures

    @property
    def scope(self) -> Scope:
        """What the verdict covers: the paper's theorem for the nonlinear loop under the bounds."""
        return theorem_scope(BoundsKind(self.design.bounds.kind), certified=self.certified)

    @property
    def envelope_scope(self) -> Scope:
        """What the envelope covers: :data:`lyapforce.status.ENVELOPE_ISOTROPIC`, continuous when T = 0
        (:attr:`lyapforce.gains.envelope.Envelope.scope` when the job has an envelope)."""
        from lyapforce.gains.envelope import envelope_scope

        return envelope_scope(self.problem.simulation.sample_period if self.envelope is None
                              else self.envelope.sample_period)

    @property
    def campaign_peak_force(self) -> float | None:
        """The largest peak contact force over the campaign's runs, N (None: no run started)."""
        if self.campaign is None:
            return None
        return max((r.metrics.peak_force for r in self.campaign.runs if r.metrics is not None), default=None)


# --------------------------------------------------------------------------- settings
@dataclass(frozen=True)
class JobSettings:
    """Sizes of the job's work.

    Parameters
    ----------
    duration : float, optional
        Simulated time of each run, s (None: the problem's ``simulation.duration``).
    campaign_runs : int
        Runs of the campaign (0 skips it).
    campaign_workers : int
        Local worker processes for the campaign (0: in this process, without Dask).
    region_points : int
        Grid points per axis of the certified-region picture.
    trace_points : int
        Samples kept of each trace for plotting.
    decay_rtol : float
        Relative width of the bisection bracket of the polytopic SDP's decay rate.
    envelope_confirm : bool
        Confirm the envelope's approach-speed limit by nonlinear simulations either side of it.
    """

    duration: float | None
    campaign_runs: int
    campaign_workers: int
    region_points: int
    trace_points: int
    decay_rtol: float = 1e-3
    envelope_confirm: bool = True


#: Quick mode: short simulations, a tiny campaign, a coarse region (tests, previews).
QUICK = JobSettings(
    duration=1.0, campaign_runs=4, campaign_workers=0, region_points=41, trace_points=400, decay_rtol=1e-2,
    envelope_confirm=False,
)
#: The full job (default).
FULL = JobSettings(duration=None, campaign_runs=24, campaign_workers=2, region_points=121, trace_points=1000)


# --------------------------------------------------------------------------- helpers
def collect_versions(packages: Sequence[str] = VERSIONED_PACKAGES) -> tuple[tuple[str, str], ...]:
    """Installed versions of ``packages`` (``"not installed"`` when absent).

    Parameters
    ----------
    packages : sequence of str
        Distribution names.

    Returns
    -------
    tuple of (str, str)
    """
    out = []
    for name in packages:
        if name == "lyapforce":
            out.append((name, __version__))
            continue
        try:
            out.append((name, metadata.version(name)))
        except metadata.PackageNotFoundError:
            out.append((name, "not installed"))
    return tuple(out)


def _timed(timings: list[tuple[str, float]], name: str, fn: Callable[[], T]) -> T:
    t0 = time.perf_counter()
    out = fn()
    timings.append((name, time.perf_counter() - t0))
    return out


#: Timing-row labels of the stages a caller computed before the job and handed in.
HANDED_IN_TIMED = "{stage} (computed before the job, handed in)"
HANDED_IN_UNTIMED = "{stage} (handed in, reused: the time of computing it is not known)"


def _handed_in_timings(
    timings: list[tuple[str, float]], seconds: tuple[float, float] | None
) -> list[tuple[str, float]]:
    """The timing rows when the bounds and design were handed in (``run_job(designed=...)``).

    The job only reuses them (microseconds): with the caller's ``seconds`` (bounds, design)
    each row holds the time spent before the job plus the reuse, labelled as computed before
    the job; without them the row says the computing time is not known.
    """
    before = dict(zip(("bounds", "design"), seconds, strict=True)) if seconds is not None else {}
    out = []
    for stage, t in timings:
        if stage in ("bounds", "design"):
            if stage in before:
                stage, t = HANDED_IN_TIMED.format(stage=stage), before[stage] + t
            else:
                stage = HANDED_IN_UNTIMED.format(stage=stage)
        out.append((stage, t))
    return out


def default_command(source: str | None) -> str:
    """The ``lyapforce report`` command line that reproduces a report of ``source``.

    Parameters
    ----------
    source : str or None
        A problem file, ``"built-in default"`` (no file argument), or None when the problem
        was built in Python (the file argument is then a placeholder).

    Returns
    -------
    str
        The command line.
    """
    import shlex

    if source == "built-in default":
        arg = ""
    elif source is not None and source.endswith(".toml"):
        arg = " " + shlex.quote(source)
    else:
        arg = " PROBLEM.toml"
    return f"lyapforce report{arg} --html report.html --pdf report.pdf"


# --------------------------------------------------------------------------- stages
def _bounds_stage(problem: Problem, notes: list[str], given: ProblemBounds | None = None) -> ProblemBounds:
    """Stage 1: plant bounds (28), (37) from the workflow (:func:`lyapforce.gains.workflow.problem_bounds`)."""
    bounds = given if given is not None else problem_bounds(problem, show_progress=False)
    notes.extend(f"bounds: {n}" for n in bounds.result.notes)
    return bounds


def _derivation_stage() -> DerivationSummary:
    """Stage 2: the derived conditions (41)-(43), the ρ window and the errata table.

    From the derivation's results (:func:`lyapforce.derivation.results.derivation_report`: shipped with
    the package, or derived in this process when they do not match the derivation's source).
    """
    from lyapforce.derivation.results import derivation_report

    report = derivation_report()
    doc, tex = report["document"], report["latex"]
    conditions = tuple(sorted(tex["conditions"].items()))
    window = []
    for side in ("lower", "upper"):
        for eq, latex in sorted(tex[f"rho_{side}"].items()):
            window.append((side, str(eq), latex))

    rows = tuple(
        EquationCheck(
            eq=str(e["eq"]),
            agrees=bool(e["agrees"]),
            printed=str(e["printed"]),
            derived=str(e["derived"]),
            note=str(e["note"]),
            assumption=str(e["assumption"]),
            printed_latex=str(tex["equations"][e["eq"]][0]),
            derived_latex=str(tex["equations"][e["eq"]][1]),
        )
        for e in doc["equations"]
    )
    return DerivationSummary(conditions=conditions, rho_window=tuple(window), equations=rows)


def _design_stage(
    problem: Problem, bounds: ProblemBounds, notes: list[str], designed: Design | None = None
) -> Design:
    """Stage 3: the gains from the workflow (:func:`lyapforce.gains.workflow.design`).

    ``designed`` is a design already made for this problem and these bounds (``lyapforce
    tune --report``); it is used instead of designing again, and its warnings
    (:attr:`~lyapforce.gains.workflow.Design.warned`) are noted as if it had been made here.
    """
    if designed is not None:
        out = designed
    else:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # kept with the design (Design.warned), noted below
            out = design_gains(problem, bounds=bounds)
    # the design's warnings, whether it was made here or handed in (tune --report)
    notes.extend(f"tune: {m}" for m in out.warned)
    if out.check.reason:
        notes.append(f"check: {out.check.reason}")
    return out


def _decay_rate(problem: Problem, d: Design) -> DecayRate:
    """The linearised loop's worst-case decay rate: the tune's, or sampled here for given gains."""
    if d.tuned is not None:
        return d.tuned.decay_rate
    env = problem.environment
    return linearized_decay_rate(d.gains, d.plant, (float(env.stiffness_min), float(env.stiffness_max)))


def _simulation_problem(problem: Problem, notes: list[str]) -> Problem:
    """The problem the simulations run on (:func:`lyapforce.simulation.simulate.simulation_problem`)."""
    sim, note = simulation_problem(problem)
    if note:
        notes.append(note)
    return sim


def simulation_scope(sample_period: float) -> Scope:
    """What a simulation with controller period ``sample_period`` covers.

    A digital controller (T > 0, zero-order hold) is simulated as such, so its scope says
    sampled; T = 0 is the continuous-time law (16). Both the single runs and the campaign
    take their scope from here, from the period they actually ran at.

    Parameters
    ----------
    sample_period : float
        The controller period the runs used, s (0: continuous time).

    Returns
    -------
    Scope
        :data:`lyapforce.status.SIMULATED`, with ``time`` sampled when T > 0.
    """
    return SIMULATED if sample_period == 0 else dataclasses.replace(SIMULATED, time=TimeModel.SAMPLED)


def _campaign_stage(problem: Problem, gains: Gains, rho: float | None,
                    settings: JobSettings) -> CampaignResult | Campaign6Result | None:
    """Stage 5b: a small campaign over sampled uncertainty (:func:`lyapforce.simulation.campaign.run_campaign`)."""
    if settings.campaign_runs <= 0:
        return None
    if problem.six_dof:  # the whole 6-joint arm (lyapforce.simulation.campaign6)
        from lyapforce.simulation.campaign6 import run_campaign6

        return run_campaign6(problem, gains, rho=rho, runs=settings.campaign_runs,
                             workers=settings.campaign_workers, duration=settings.duration, show_progress=False)
    return run_campaign(
        problem,
        gains,
        runs=settings.campaign_runs,
        rho=rho,
        workers=settings.campaign_workers,
        duration=settings.duration,
        uncertainty=Uncertainty(),
        show_progress=False,
    )


def _log_range(lo: float, hi: float, value: float) -> tuple[float, float]:
    """A geometric plotting range around [lo, hi] that also holds ``value``."""
    lo = lo if lo > 0 else hi * 1e-3
    return (min(lo, value) / 3.0, max(hi, value) * 3.0)


def _region_stage(problem: Problem, pb: PlantBounds, gains: Gains, settings: JobSettings) -> RegionGrid:
    """Stage 6: the certified region on a (k_P, k_D) grid at the chosen k_F, k_I."""
    lim = problem.limits
    grid = GainGrid.spaced(
        gains.kf,
        gains.ki,
        kp_range=_log_range(lim.kp.lo, lim.kp.hi, gains.kp),
        kd_range=_log_range(lim.kd.lo, lim.kd.hi, gains.kd),
        n_kp=settings.region_points,
        n_kd=settings.region_points,
    )
    region = certified_region(grid, pb)
    return RegionGrid(
        grid=region.grid,
        certified=region.certified,
        robustness=region.robustness,
        bounds=region.bounds,
        chosen=(float(gains.kp), float(gains.kd)),
        limits=(float(lim.kp.lo), float(lim.kp.hi), float(lim.kd.lo), float(lim.kd.hi)),
        robustness_min=float(problem.design.robustness_min),
    )


#: Why the job does not map the SDP-certified gain region (measured on the point-mass example).
POLYTOPIC_REGION_SKIPPED = (
    "not computed by the job: mapping it takes one SDP per stable grid point (0.1–0.2 s each: 5–7 s "
    "for a 9 × 9 grid of the point-mass example, 1.7 s for 5 × 5), far beyond the job's time budget. "
    "Notebook 04 maps it (with the library's polytopic region function)."
)


def _raw_e_max() -> float:
    """The default ``workspace.e_max`` of :class:`lyapforce.spec.Workspace`, m."""
    return float(next(f.default for f in dataclasses.fields(Workspace) if f.name == "e_max"))


def _beyond_stage(
    problem: Problem,
    pb: PlantBounds,
    gains: Gains,
    region: RegionGrid,
    settings: JobSettings,
    kind: BoundsKind = BoundsKind.GIVEN,
    certified: bool = True,
) -> Beyond:
    """Stage 7: beyond the paper, each part from its finished module.

    1. exact against certified on the region's (k_P, k_D) grid
       (:func:`lyapforce.analysis.linear.region_comparison`) and the linearised verdict of the gains;
    2. the polytopic Lyapunov SDP's largest decay rate (:func:`lyapforce.analysis.polytopic.max_decay_rate`);
    3. the region of attraction (:func:`lyapforce.analysis.attraction.region_of_attraction`), the force
       integral of (16) starting at zero;
    4. the largest sample period without and with a one-sample delay
       (:func:`lyapforce.analysis.sampled.max_sample_period`).
    """
    env = problem.environment
    notes: list[str] = []
    if problem.six_dof:
        notes.append(SIX_DOF_BEYOND_NOTE)
    rc = region_comparison(pb, env, region.grid)
    lv = linearized_verdict(gains, pb, env)
    if lv.lambda_min_assumed:
        notes.append("linearised verdict: λ_m not given; a fraction of λ_M was assumed.")

    pc = None
    try:
        pc = max_decay_rate(gains, pb, env, rtol=settings.decay_rtol)
    except LyapforceError as exc:
        notes.append(f"polytopic SDP: {exc}")

    ws = problem.workspace
    e_max = _raw_e_max() if ws is None else float(ws.e_max)
    if ws is None:
        notes.append(
            f"region of attraction: the problem gives raw bounds and no [workspace]; Φ is taken to "
            f"hold over ‖e‖ ≤ e_max = {e_max:g} m (the default of workspace.e_max)."
        )
    roa = None
    try:
        roa = region_of_attraction(gains, pb, env, e_max, task=problem.task)
    except LyapforceError as exc:
        notes.append(f"region of attraction: {exc}")

    limits: list[SamplePeriodLimit | None] = []
    T = float(problem.simulation.sample_period)
    # The problem's digital loop (its sensor chain and computation delay), then the same loop
    # with a one-sample computation delay.
    sensor = problem.sensor if T > 0 else None
    own_delay = bool(problem.controller.computation_delay)
    for delay in (own_delay, True):
        try:
            limits.append(max_sample_period(gains, pb, env, delay=delay, sensor=sensor))
        except LyapforceError as exc:
            notes.append(f"largest sample period (delay={delay}): {exc}")
            limits.append(None)

    return Beyond(
        comparison=rc,
        linearized=lv,
        polytopic=pc,
        attraction=roa,
        e_max=e_max,
        e_max_assumed=ws is None,
        sample_period=float(problem.simulation.sample_period),
        period_limit=limits[0],
        period_limit_delay=limits[1],
        polytopic_region=POLYTOPIC_REGION_SKIPPED,
        digital_loop=DigitalLoop.from_problem(problem) if T > 0 else None,
        notes=tuple(notes),
        polytopic_scope=POLYTOPIC_ALIGNED if pc is not None and pc.vertices == "aligned" else POLYTOPIC_ISOTROPIC,
        attraction_scope=theorem_scope(kind, certified=certified),
    )


def _envelope_problem(problem: Problem, settings: JobSettings) -> Problem:
    """The problem the envelope is computed for: the approach is followed for the job's simulated
    time after each impact (``settings.duration``, else the problem's ``simulation.duration``)."""
    sim = problem.simulation
    if settings.duration is not None and settings.duration < sim.duration:
        return dataclasses.replace(problem, simulation=dataclasses.replace(sim, duration=settings.duration))
    return problem


def _envelope_plan(problem: Problem, made: Design, settings: JobSettings, notes: list[str]) -> EnvelopePlan | None:
    """Stage 8's parts (:func:`lyapforce.gains.envelope.envelope_plan`); None with a note when
    the envelope cannot be computed. The nonlinear confirmation runs unless
    ``settings.envelope_confirm`` is off (quick mode)."""
    try:
        return envelope_plan(_envelope_problem(problem, settings), design=made,
                             confirm=settings.envelope_confirm, figure=True)
    except LyapforceError as exc:
        notes.append(f"envelope: not computed: {exc}")
        return None


def _envelope_part(part: Callable[[], Any]) -> tuple[bool, Any]:
    """One part of the envelope: ``(True, result)``, or ``(False, message)`` when it cannot be
    computed (a :class:`LyapforceError`; anything else is a bug and propagates)."""
    try:
        return True, part()
    except LyapforceError as exc:
        return False, str(exc)


def _envelope_result(problem: Problem, plan: EnvelopePlan | None, outcomes: list[tuple[bool, Any]],
                     settings: JobSettings, notes: list[str]) -> Envelope | None:
    """The envelope from its parts' outcomes (:func:`_envelope_part`), None with a note when a
    part could not be computed."""
    if plan is None:
        return None
    failed = [value for ok, value in outcomes if not ok]
    if failed:
        notes.append(f"envelope: not computed: {failed[0]}")
        return None
    env = plan.assemble([value for _, value in outcomes])
    if not settings.envelope_confirm and problem.simulation.sample_period > 0:  # T = 0: never confirmed
        notes.append(ENVELOPE_QUICK_NOTE.format(
            settle=_envelope_problem(problem, settings).simulation.duration))
    return env


def _envelope_stage(problem: Problem, made: Design, settings: JobSettings, notes: list[str]) -> Envelope | None:
    """Stage 8: the envelope of the gains (:func:`lyapforce.gains.envelope.envelope`), its parts
    one after another (:func:`_side_by_side` runs them side by side, with the same result).

    The approach is followed for the job's simulated time after each impact
    (``settings.duration``, else the problem's ``simulation.duration``); the nonlinear
    confirmation runs unless ``settings.envelope_confirm`` is off (quick mode). An envelope that
    cannot be computed is None, and a note says why.
    """
    plan = _envelope_plan(problem, made, settings, notes)
    outcomes = [] if plan is None else [_envelope_part(part) for _, part in plan.parts]
    return _envelope_result(problem, plan, outcomes, settings, notes)


#: Said when the envelope's approach limit was not confirmed by simulation (quick mode).
ENVELOPE_QUICK_NOTE = (
    "Quick mode: the envelope's approach-speed limit is followed for {settle:g} s after each impact "
    "and is not confirmed by nonlinear simulation; run the report without --quick for the "
    "confirmation."
)


def envelope_scope_text(env: Envelope, scope: Scope = ENVELOPE_ISOTROPIC) -> str:
    """What the envelope covers, in one sentence: linearised, frozen, isotropic B, and its confirmation.

    Parameters
    ----------
    env : Envelope
        The envelope (its nonlinear checks say whether the approach limit was confirmed).
    scope : Scope
        Its structured scope (:attr:`JobResult.envelope_scope`).

    Returns
    -------
    str
    """
    timing = (scope.time.meaning if env.sample_period > 0 else
              f"{scope.time.meaning} (the approach analysed with a {CONTINUOUS_APPROACH_PERIOD * 1e3:g} ms digital "
              "loop standing in for it)")
    if env.checks:
        agree = all(c.agrees for c in env.checks)
        speeds = " and ".join(f"{c.speed:.3g} m/s" for c in env.checks)
        confirmed = (
            f"the approach-speed limit confirmed by nonlinear simulation of a point mass of "
            f"β = {env.approach.worst_beta:.3g} kg on k = {env.approach.worst_stiffness:.3g} N/m just "
            f"below and just above it ({speeds}): "
            + ("both agree" if agree else "a simulation DISAGREES with the linearised limit")
        )
    else:
        if env.sample_period <= 0:
            why = "continuous-time controller"
        elif env.approach.status is not EnvelopeStatus.BOUNDED:
            why = f"no finite limit to confirm: {env.approach.status}"
        else:
            why = "not run in quick mode"
        confirmed = f"the approach-speed limit not confirmed by nonlinear simulation ({why})"
    return (
        f"{scope.loop.meaning}; {scope.inertia.meaning}; {scope.parameters.meaning}; {timing}; "
        "the stiffness limits scan k beyond [k_min, k_max], the approach speed is the worst case "
        f"over k in [k_min, k_max] and β in [λ_m, λ_M]; {scope.evidence.meaning}; {confirmed}. "
        "Not a certificate for the arm's inertia set."
    )


#: Said in a report when the full-compensation run does not converge.
QUICK_MODE_NOTE = (
    "Quick mode (a preview): the simulations and the campaign runs are too short to settle, so "
    "'did not converge within the run' and campaign failures here say nothing about stability; "
    "run the report without --quick for the verdicts."
)

FULL_COMPENSATION_NOTE = (
    "The full-compensation run did not converge. Its gains were designed and certified for the "
    "paper's law (16) only. Under (9)+(11) with perfect compensation the normal loop is "
    "m_d s^3 + k_D s^2 + (k_P + k_F k) s + k_I k (from (10), (11), (6)), stable only if "
    "k_D (k_P + k_F k) > m_d k_I k; under (16) it is beta s^3 + k_D s^2 + (k_P + (1 + k_F) k) s + k_I k, "
    "where the contact force, not cancelled, adds k. With small k_F the first is stable by a narrower "
    "margin, or not at all, where the second holds: the run may be unstable, or stable but slower and "
    "less damped, overshooting and losing contact after the impact (its metrics above say which)."
)

#: The stages :func:`run_job` runs side by side (they depend on the design and the region only).
SIDE_BY_SIDE = ("simulations", "beyond", "envelope")


@dataclass(frozen=True)
class SideBySide:
    """Stages of the job that ran at the same time, in forked processes (:mod:`lyapforce.runtime.forkmap`).

    Attributes
    ----------
    stages : tuple of str
        Their names in :attr:`JobResult.timings` (each row is that stage's own time).
    processes : int
        Processes they ran on (1: one after another, in the job's process).
    wall_seconds : float
        Their wall time together, s.
    """

    stages: tuple[str, ...]
    processes: int
    wall_seconds: float


#: The runs of stage 5a (scenario, controller); a 6-DOF problem runs the same on the whole
#: 6-joint arm (:func:`_run_one`).
_SIMULATED = ((Scenario.CONTACT, Controller.PAPER), (Scenario.CONTACT, Controller.FULL),
              (Scenario.UNPLANNED, Controller.PAPER))

#: Said in a 6-DOF report's "Beyond the paper": which loop its linearised results are of.
SIX_DOF_BEYOND_NOTE = (
    "6-DOF problem: these linearised results are those of the 3-coordinate loop with the bounds of "
    "the 6×6 B. For B = βI (and B aligned with n) the 6-D loop splits into that loop's normal and "
    "tangential channels, so the exact region, the SDP and the sample period cover it; the "
    "eigenvalue search samples 3×3 B, not the 6×6 B that couples position and orientation."
)

#: Said in a 6-DOF report: what its simulations and campaign are.
SIX_DOF_RUNS_NOTE = (
    "6-DOF problem: the whole 6-joint arm is simulated in x = (p, L·φ) in contact under the "
    "paper's law (16) and under full compensation (9)+(11), and from free space (unplanned "
    "contact) under law (16); its campaign samples stiffness, plane tilt and the start in "
    "position and orientation (no payload) of contact runs under law (16)."
)


def _load_core(problem: Problem, robot: Any) -> None:
    """A 3-joint compiled core loaded here, so that the forked workers inherit it: the C core when
    it can be built (once per installation, about a second), else numba's kernels when cached on disk."""
    from lyapforce.simulation import ccore
    from lyapforce.simulation import fastsim as _fastsim

    if problem.six_dof or not ccore.prepare_for(robot):
        _fastsim.prepare(0)


def _side_by_side(
    sim_problem: Problem, robot: Any, problem: Problem, pb: PlantBounds, made: Design, region: RegionGrid,
    settings: JobSettings, kind: BoundsKind,
) -> tuple[tuple[Run, ...], Beyond, Envelope | None, list[tuple[str, float]], list[str], int]:
    """Stages 5a, 7 and 8 side by side: the three runs, beyond the paper, the envelope's parts.

    The envelope is computed as its independent parts (:class:`lyapforce.gains.envelope.EnvelopePlan`:
    the stiffness limit, the approach limit, the comparison case), so that the two processes
    finish together. Each task runs in a forked worker (the arm, the kernels and the design are inherited),
    with its own notes and timer; the results come back in a fixed order, so the job is the
    same whether they ran side by side or one after another.
    """
    from lyapforce.runtime.forkmap import fork_map, fork_workers
    from lyapforce.simulation import fastapproach as _fastapproach

    _fastapproach.ensure_loaded()  # the envelope's approach runs (compiled once, a few seconds)
    if problem.six_dof:  # the 6-joint core, compiled when the job's runs and campaign repay it
        from lyapforce.simulation.arm6 import DEFAULT_STEP, prepare6

        sim = sim_problem.simulation
        per_run = (sim.duration if settings.duration is None else settings.duration) / (
            sim.sample_period if sim.sample_period > 0 else DEFAULT_STEP)
        paper_runs = sum(ct == Controller.PAPER for _, ct in _SIMULATED) + settings.campaign_runs
        prepare6(sim_problem, made.gains, robot, int(per_run * paper_runs))
    tasks: list[tuple[str, Callable[[list[str]], Any]]] = [
        ("simulations", lambda nt, sc=sc, ct=ct: _run_one(sim_problem, made, settings, robot, sc, ct))
        for sc, ct in _SIMULATED
    ]
    nr = len(tasks)
    tasks.append(("beyond", lambda nt: _beyond_stage(problem, pb, made.gains, region, settings, kind,
                                                    made.certified)))
    env_notes: list[str] = []
    plan = _envelope_plan(problem, made, settings, env_notes)
    parts = () if plan is None else plan.parts
    tasks.extend(("envelope", lambda nt, part=part: _envelope_part(part)) for _, part in parts)
    # Longest first, so that two processes finish together: on the default problem the
    # envelope's stiffness part and beyond take the longest, then its other parts, then the runs.
    ne = len(parts)
    env_tasks = list(range(nr + 1, nr + 1 + ne))
    order = [*env_tasks[:1], nr, *env_tasks[1:], *range(nr)]

    def task(i: int) -> tuple[Any, list[str], float]:
        t0 = time.perf_counter()
        nt: list[str] = []
        out = tasks[i][1](nt)
        return out, nt, time.perf_counter() - t0

    done = dict(zip(order, fork_map(task, [(i,) for i in order]), strict=True))
    processes = fork_workers(len(order))
    runs = tuple(done[i][0] for i in range(nr))
    envelope = _envelope_result(problem, plan, [done[i][0] for i in env_tasks], settings, env_notes)
    timings = [("simulations", sum(done[i][2] for i in range(nr))), ("beyond", done[nr][2]),
               ("envelope", sum(done[i][2] for i in env_tasks))]
    notes = [n for i in range(nr + 1) for n in done[i][1]] + env_notes
    return runs, done[nr][0], envelope, timings, notes, processes


def _run_one(problem: Problem, made: Design, settings: JobSettings, robot: Any, scenario: str,
             controller: str) -> Run:
    """One of stage 5a's runs: the paper's law or full compensation in one scenario (a 6-DOF
    problem: the 6-joint arm in contact, :func:`lyapforce.simulation.arm6.simulate_arm6`)."""
    if problem.six_dof:
        r6 = simulate_arm6(problem, made.gains, arm=robot, duration=settings.duration,
                           sample_period=problem.simulation.sample_period, controller=controller,
                           scenario=scenario, rho=made.rho)
        return Run(summary=r6.summary, trace=trace_of6(r6, settings.trace_points),
                   scope=simulation_scope(r6.summary.sample_period))
    res = simulate(problem, made.gains, controller=controller, scenario=scenario, rho=made.rho,
                   robot=robot, duration=settings.duration)
    scope = simulation_scope(res.summary.sample_period)
    return Run(summary=res.summary, trace=trace_of(res, settings.trace_points), scope=scope)


STAGES = ("bounds", "derivation", "design", "certificate", "simulations", "campaign", "region", "beyond",
          "envelope")

#: Longest stage label of the main job's progress bar, characters: with the spinner, a bar of
#: at least 20 cells, the count ``nn/nn`` and the elapsed time ``0:00:00``, the line fits an
#: 80-column terminal (a longer label squeezed the count and the time to ``3… 0:…``).
STAGE_LABEL_MAX = 44


def _covering_the_ramp(problem: Problem, settings: JobSettings, notes: list[str]) -> JobSettings:
    """Quick runs long enough for a set-point ramp to reach the task and the contact to settle.

    With ``controller.approach_speed_limit`` the set point moves from the start (up to
    ``simulation.start_offset`` off the surface) to ``task.position`` at that speed: a run
    shorter than that never reaches its task (the quick job's 1 s runs of the default problem,
    whose ramp takes 2 s, never touched the surface in the campaign). The runs are lengthened to
    the ramp plus 1.5 s, at most the problem's own duration, and a note says so.
    """
    v = problem.controller.approach_speed_limit
    sim = problem.simulation
    if settings.duration is None or not v:  # a 6-DOF problem's runs ramp the set point too
        return settings
    env = problem.environment
    depth = abs(sum(n * (p - x) for n, p, x in zip(env.n, problem.task.position, env.x0, strict=True)))
    ramp = (float(sim.start_offset) + depth) / float(v)
    need = min(float(sim.duration), ramp + 1.5)
    if need <= settings.duration:
        return settings
    notes.append(f"Quick mode: runs of {need:.3g} s instead of {settings.duration:g} s, so that the set "
                 f"point's ramp at {v:g} m/s (controller.approach_speed_limit) reaches task.position "
                 f"({ramp:.3g} s) and the contact settles.")
    return dataclasses.replace(settings, duration=need)


def run_job(
    problem: Problem,
    *,
    show_progress: bool | None = None,
    quick: bool = False,
    source: str | None = None,
    command: str | None = None,
    designed: Design | None = None,
    designed_seconds: tuple[float, float] | None = None,
) -> JobResult:
    """Run the main job on a problem and return everything its report shows.

    Parameters
    ----------
    problem : Problem
        The design problem (e.g. :func:`lyapforce.spec.load_problem`).
    show_progress : bool, optional
        Progress bars: None (default) when stderr is a terminal, False never, True always.
    quick : bool
        Quick mode (:data:`QUICK`): short simulations, a tiny campaign, a coarse region
        grid — for tests and previews. Default: :data:`FULL`.
    source : str, optional
        Where the problem came from (a path, or ``"built-in default"``), shown in the
        report; default: the problem's name, said to be built in Python.
    command : str, optional
        The command that reproduces the report; default a ``lyapforce report`` line.
    designed : Design, optional
        The bounds and gains already obtained for ``problem`` by the workflow
        (:func:`lyapforce.gains.workflow.design`, as ``lyapforce tune --report`` does); default:
        obtained here by the same workflow, so the job's gains are those ``lyapforce tune``
        prints.
    designed_seconds : tuple of (float, float), optional
        Wall time the caller spent obtaining ``designed``: (bounds, design), s. The timing rows
        of the bounds and design stages then hold these times (the job only reuses the
        results), labelled as computed before the job; without it they are labelled as handed
        in, their time not known, so the report never passes the reuse's microseconds off as
        the computation's time.

    Returns
    -------
    JobResult

    Raises
    ------
    LyapforceError
        From any stage (bad problem, singular workspace, infeasible design, ...).
    """
    settings = QUICK if quick else FULL
    if designed is not None and designed.problem is not problem and designed.problem != problem:
        raise SpecError("designed", "the design was made for another problem; pass that problem, or no design.")
    if command is None:
        command = default_command(source)
    if source is None:
        source = f"problem {problem.name!r} (built in Python)"
    if designed_seconds is not None:
        if designed is None:
            raise SpecError("designed_seconds", "is the time spent on a design handed in: pass designed too.")
        if len(designed_seconds) != 2 or not all(math.isfinite(t) and t >= 0 for t in designed_seconds):
            raise SpecError(
                "designed_seconds", f"must be (bounds, design) seconds, each >= 0; got {designed_seconds!r}."
            )
    notes: list[str] = []
    settings = _covering_the_ramp(problem, settings, notes)
    timings: list[tuple[str, float]] = []
    with progress_bar(len(STAGES) + 2, "main job: bounds", show=show_progress) as bar:
        given_bounds = None if designed is None else designed.bounds
        pbounds = _timed(timings, "bounds", lambda: _bounds_stage(problem, notes, given_bounds))
        pb = pbounds.plant
        bar.advance()
        bar.stage("main job: derivation of the conditions")
        derivation = _timed(timings, "derivation", _derivation_stage)
        bar.advance()
        bar.stage("main job: design (ρ search)")
        made = _timed(timings, "design", lambda: _design_stage(problem, pbounds, notes, designed))
        decay = _decay_rate(problem, made)
        bar.advance()
        # Stage 4: the certificate's own re-check (lyapforce.analysis.conditions) decides "certified".
        bar.stage("main job: certificate re-check")
        failures = _timed(timings, "certificate", lambda: tuple(certificate_failures(made.check.certificate)))
        bar.advance()
        if made.certified == bool(failures):
            notes.append("The check's verdict and the certificate's re-check disagree; the report trusts the re-check.")
        sim_problem = _simulation_problem(problem, notes)
        assert sim_problem.robot is not None  # _simulation_problem supplies one
        if problem.six_dof:
            from lyapforce.plant.operational import load_arm6

            robot: Any = load_arm6(sim_problem.robot, sim_problem.pose_box().coordinates)
            notes.append(SIX_DOF_RUNS_NOTE)
        else:
            robot = load_robot(sim_problem.robot)
        sim_branch = branch_simulated(sim_problem, robot)
        bar.stage("main job: region of certified gains")
        region = _timed(timings, "region", lambda: _region_stage(problem, pb, made.gains, settings))
        bar.advance()
        # Stages 5a, 7 and 8 depend on the design and the region only, not on each other: they
        # run side by side in forked processes (one per CPU), each timed on its own.
        bar.stage("main job: simulations, beyond and envelope")
        _load_core(problem, robot)  # before the timer: a first build is not the stages' time
        t_side = time.perf_counter()
        runs, beyond, envelope, side_timings, side_notes, processes = _side_by_side(
            sim_problem, robot, problem, pb, made, region, settings, pbounds.kind
        )
        side_wall = time.perf_counter() - t_side
        timings.extend(side_timings)
        notes.extend(side_notes)
        bar.advance(5)  # three runs, beyond, envelope
        if quick:
            # Quick runs are previews: too short to settle, so "not converged" says nothing
            # about stability and the stability explanation below would mislead.
            notes.append(QUICK_MODE_NOTE)
        elif any(r.controller == Controller.FULL and not r.converged for r in runs):
            notes.append(FULL_COMPENSATION_NOTE)
        bar.stage("main job: campaign")
        campaign = _timed(
            timings, "campaign", lambda: _campaign_stage(sim_problem, made.gains, made.rho, settings),
        )
        bar.advance()
    if designed is not None:
        timings = _handed_in_timings(timings, designed_seconds)
    return JobResult(
        problem=problem,
        source=source,
        command=command,
        created=datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        quick=quick,
        versions=collect_versions(),
        design=made,
        derivation=derivation,
        decay_rate=decay,
        force_rate=float(made.gains.ki / (1.0 + made.gains.kf)),
        certificate_failures=failures,
        runs=runs,
        campaign=campaign,
        region=region,
        beyond=beyond,
        envelope=envelope,
        timings=tuple(timings),
        notes=tuple(notes),
        settings=settings,
        side_by_side=SideBySide(stages=SIDE_BY_SIDE, processes=processes, wall_seconds=side_wall),
        simulation_branch=sim_branch,
    )


