"""The main job: problem → bounds → gains → certificate → simulations → a frozen :class:`JobResult`.

This is where the numbers of a stability report are computed, by calling the other
modules in the order of the package's data flow (spec → symbolic → conditions →
synthesis / robots → bounds → simulate). :mod:`lyapforce.report` only renders a
:class:`JobResult`; it computes nothing.

Stages of :func:`run_job`:

1. **bounds** — λ_m, λ_M and Φ of eqs. (28) and (37) from the robot model over the
   workspace, or the raw ``[bounds]`` table (:func:`lyapforce.workflow.problem_bounds`).
2. **derivation** — the symbolic rebuild of the proof and its errata table
   (:func:`lyapforce.symbolic.derive`).
3. **design** — the gains from the one workflow (:func:`lyapforce.workflow.design`, as
   ``lyapforce tune``): tuned with the controller's period T as a constraint unless the
   problem fixes ``[gains]``; their check: ρ window, conditions (41)–(43), margins.
4. **certificate** — the eigenvalues of the blocks of P (40) at the worst-case B and of
   the −V̇ bound (38); the numpy re-check is what decides "certified".
5. **simulations** — the paper's law (16) against full compensation (9)+(11) in the
   contact scenario, the unplanned-contact scenario, and a small campaign over sampled
   uncertainty (:mod:`lyapforce.simulate`).
6. **region** — the certified region in the (k_P, k_D) plane at the chosen k_F, k_I.
7. **beyond** — beyond the paper (issue 7): the exact (Routh–Hurwitz) stable share of that
   grid that (41)–(43) certify and the linearised verdict of the chosen gains
   (:mod:`lyapforce.linear`); the polytopic Lyapunov SDP and its decay rate
   (:mod:`lyapforce.polytopic`); the guaranteed region of attraction
   (:mod:`lyapforce.attraction`); the largest sample period (:mod:`lyapforce.sampled`).

Every sub-result is a small frozen dataclass of plain numbers, strings, tuples and
arrays, so a :class:`JobResult` prints, compares field by field and serialises with
:func:`lyapforce.spec.to_dict`.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from importlib import metadata
from typing import Any, TypeVar

import numpy as np

from . import __version__
from ._progress import Progress, progress_bar
from .attraction import region_of_attraction
from .campaign import Uncertainty, run_campaign
from .conditions import (
    CheckResult,
    certificate_failures,
    certified_region_grid,
    jacobi_scaled,
    linearized_decay_rate,
)
from .errors import LyapforceError, SpecError
from .linear import linearized_verdict, region_comparison
from .polytopic import max_decay_rate
from .robots import load_robot
from .sampled import SampledVerdict, max_sample_period
from .simulate import SimulationResult, simulate, simulation_problem
from .spec import Gains, PlantBounds, Problem, Workspace
from .status import BoundsKind, GainSource, SamplePeriodStatus
from .workflow import Design, ProblemBounds, problem_bounds
from .workflow import design as design_gains

T = TypeVar("T")

__all__ = [
    "Extremum",
    "BoundsSummary",
    "EquationRow",
    "DerivationSummary",
    "ConditionRow",
    "DesignSummary",
    "EigenBlock",
    "CertificateSummary",
    "Metric",
    "Trace",
    "RunSummary",
    "CampaignSummary",
    "RegionGrid",
    "BeyondSummary",
    "JobResult",
    "QUICK",
    "FULL",
    "JobSettings",
    "run_job",
    "collect_versions",
    "default_command",
]

#: Distributions whose versions a report lists (import name in brackets where it differs).
VERSIONED_PACKAGES = ("lyapforce", "cvxpy", "clarabel", "pin", "numpy", "sympy", "scipy", "typst")


# --------------------------------------------------------------------------- sub-results
@dataclass(frozen=True)
class Extremum:
    """Where one bound is attained over the workspace.

    Parameters
    ----------
    quantity : str
        ``"lambda_min"``, ``"lambda_max"`` or ``"phi"``.
    value : float
        The bound, kg.
    x : tuple of float, optional
        Operational point (m, base frame) where it occurs.
    q : tuple of float, optional
        Joint configuration (rad or m) where it occurs.
    """

    quantity: str
    value: float
    x: tuple[float, ...] | None = None
    q: tuple[float, ...] | None = None


@dataclass(frozen=True)
class BoundsSummary:
    """Plant bounds of eqs. (28) and (37) and where they occur.

    Parameters
    ----------
    lambda_min, lambda_max : float
        λ_m (may be None for raw bounds without it) and λ_M, kg.
    phi : float
        Φ of (28), kg.
    kind : BoundsKind
        ``"given"``, ``"sampled estimate"`` or ``"guaranteed"``
        (:meth:`~lyapforce.status.BoundsKind.describe` says what the certificate rests on).
    source : str
        Free text: where the numbers come from.
    robot : str
        Robot model name (``""`` for raw bounds).
    sigma_min_j : float, optional
        Smallest singular value of J over the workspace, m/rad.
    samples : int, optional
        Number of workspace samples.
    safety_factor : float
        Factor applied to λ_M and Φ (and 1/factor to λ_m).
    extrema : tuple of Extremum
        Where each bound occurs.
    """

    lambda_min: float | None
    lambda_max: float
    phi: float
    kind: BoundsKind
    source: str
    robot: str = ""
    sigma_min_j: float | None = None
    samples: int | None = None
    safety_factor: float = 1.0
    extrema: tuple[Extremum, ...] = ()


@dataclass(frozen=True)
class EquationRow:
    """One row of the errata table: a printed equation of the paper against the derivation.

    Parameters
    ----------
    eq : str
        Equation number, e.g. ``"43"``.
    agrees : bool
        Whether the printed form agrees with the derivation.
    printed, derived : str
        The two forms, as given by :func:`lyapforce.symbolic.derive`.
    note : str
        One-line comment.
    assumption : str
        Assumption the step rests on, if any.
    printed_latex, derived_latex : str
        The same forms as LaTeX (``""`` when not available).
    """

    eq: str
    agrees: bool
    printed: str
    derived: str
    note: str = ""
    assumption: str = ""
    printed_latex: str = ""
    derived_latex: str = ""


@dataclass(frozen=True)
class DerivationSummary:
    """The symbolic derivation as the report shows it.

    Parameters
    ----------
    conditions : tuple of (str, str)
        ``(eq, LaTeX)`` of each derived condition (41)–(43).
    rho_window : tuple of (str, str, str)
        ``(side, eq, LaTeX)`` of each bound of the ρ window (``side`` is ``"lower"``/``"upper"``).
    equations : tuple of EquationRow
        The errata table.
    """

    conditions: tuple[tuple[str, str], ...]
    rho_window: tuple[tuple[str, str, str], ...]
    equations: tuple[EquationRow, ...]


@dataclass(frozen=True)
class ConditionRow:
    """One condition (41)–(43) evaluated at the chosen gains and ρ.

    Parameters
    ----------
    eq : str
        Equation number.
    holds : bool
        Whether the strict inequality holds.
    slack : float
        lhs − rhs of the inequality written as lhs > rhs (units of the condition).
    relative_slack : float, optional
        Slack divided by the magnitude of the right-hand side.
    """

    eq: str
    holds: bool
    slack: float
    relative_slack: float | None = None


@dataclass(frozen=True)
class DesignSummary:
    """The gains, the ρ window and the margins.

    Parameters
    ----------
    gains : Gains
        The gains of the law (16).
    origin : str
        Where the gains came from, as a phrase (:attr:`lyapforce.status.GainSource.origin`).
    certified : bool
        The verdict of the numeric certificate.
    rho : float, optional
        The ρ used by the certificate, 1/s.
    rho_interval : tuple of float, optional
        The open window (ρ_lower, ρ_upper) allowed by (41)–(43); None when empty.
    conditions : tuple of ConditionRow
        Slack of each condition at ρ.
    dissipation_margin : float, optional
        μ: the smallest eigenvalue of the (38) ẋ/e matrix at ρ (mixed units).
    dissipation_scaled : float, optional
        The same in the coordinates (ẋ, ρe), N·s/m.
    robustness : float, optional
        γ*: the largest factor by which λ_M and Φ may both grow with the gains certified.
    robustness_min : float
        The factor the design was required to reach.
    decay_rate : float, optional
        Worst-case decay rate of the linearised closed loop, 1/s (sampled).
    force_rate : float, optional
        ω = k_I/(1 + k_F), 1/s: the speed of the force loop in stiff contact.
    objective : str
        What ``tune`` maximised, under which constraints.
    active_limits : tuple of str
        Gain limits at which the design sits.
    solver : str
        Solver name and status.
    sampled : str
        The sampled-data verdict at the controller's period T (zero-order hold), or why none
        was made.
    source : GainSource, optional
        Where the gains came from (:class:`lyapforce.status.GainSource`).
    sample_period_status : SamplePeriodStatus, optional
        What the design found at T (:class:`lyapforce.status.SamplePeriodStatus`).
    """

    gains: Gains
    origin: str
    certified: bool
    rho: float | None
    rho_interval: tuple[float, float] | None
    conditions: tuple[ConditionRow, ...] = ()
    dissipation_margin: float | None = None
    dissipation_scaled: float | None = None
    robustness: float | None = None
    robustness_min: float = 1.0
    decay_rate: float | None = None
    force_rate: float | None = None
    objective: str = ""
    active_limits: tuple[str, ...] = ()
    solver: str = ""
    sampled: str = ""
    source: GainSource | None = None
    sample_period_status: SamplePeriodStatus | None = None


@dataclass(frozen=True)
class EigenBlock:
    """Eigenvalues of one certificate matrix.

    Parameters
    ----------
    name : str
        Short label, e.g. ``"P40_xe(λ_M)"``.
    description : str
        What the matrix is.
    eigenvalues : tuple of float
        Its eigenvalues (``numpy.linalg.eigvalsh``), ascending.
    positive : bool
        Whether it passed the positive-definiteness test of the certificate.
    scaled_min : float, optional
        The smallest eigenvalue of the Jacobi-scaled matrix ``D^-1/2 M D^-1/2``, D = diag(M),
        on which the certificate tests positive definiteness (unit-free; None when a diagonal
        entry is not positive).
    """

    name: str
    description: str
    eigenvalues: tuple[float, ...]
    positive: bool
    scaled_min: float | None = None


@dataclass(frozen=True)
class CertificateSummary:
    """The numeric certificate: ρ and the eigenvalues of P (40) and of the −V̇ bound (38).

    Parameters
    ----------
    rho : float, optional
        The certificate's ρ, 1/s.
    blocks : tuple of EigenBlock
        Each matrix checked.
    sdot_coefficients : tuple of (str, float)
        The ṡ_n² coefficient k(ρk'_F − k_I) of (36)/(38) at each stiffness, N/(m·s); > 0.
    verified : bool
        Whether every block passed (this alone decides "certified").
    rtol : float
        Relative eigenvalue tolerance of the check.
    failures : tuple of str
        What failed the re-check (empty when verified).
    """

    rho: float | None
    blocks: tuple[EigenBlock, ...]
    verified: bool
    rtol: float
    sdot_coefficients: tuple[tuple[str, float], ...] = ()
    failures: tuple[str, ...] = ()


@dataclass(frozen=True)
class Metric:
    """A named number with its unit.

    Parameters
    ----------
    name : str
        Label.
    value : float or bool or None
        The value (None when not applicable).
    unit : str
        Unit, ``""`` when dimensionless.
    """

    name: str
    value: float | bool | None
    unit: str = ""


@dataclass(frozen=True)
class Trace:
    """Time series of one simulation, as the report plots them.

    Parameters
    ----------
    t : ndarray
        Time, s.
    force : ndarray
        Normal contact force nᵀf, N.
    force_desired : float
        f_dn, N.
    normal_error : ndarray
        nᵀ(x − x∞), m.
    tangential_error : ndarray
        ‖(I − nnᵀ)(x − x_d)‖, m.
    lyapunov : ndarray, optional
        V(t) of (29), J (NaN where not defined).
    in_contact : ndarray of bool
        Whether the end effector presses on the plane.
    """

    t: np.ndarray
    force: np.ndarray
    force_desired: float
    normal_error: np.ndarray
    tangential_error: np.ndarray
    lyapunov: np.ndarray | None
    in_contact: np.ndarray


@dataclass(frozen=True)
class RunSummary:
    """One simulation: scenario, controller, metrics and a trace.

    Parameters
    ----------
    scenario : str
        ``"contact"``, ``"unplanned"``, ...
    controller : str
        ``"paper"`` (law (16)) or ``"full"`` (law (9)+(11)).
    converged : bool
        Whether the run ended within tolerance of x∞ (12) and f_d (13).
    metrics : tuple of Metric
        The run's metrics.
    trace : Trace
        Its time series.
    """

    scenario: str
    controller: str
    converged: bool
    metrics: tuple[Metric, ...]
    trace: Trace


@dataclass(frozen=True)
class CampaignSummary:
    """Summary of a campaign of runs over sampled uncertainty.

    Parameters
    ----------
    runs : int
        Number of runs.
    successes : int
        Runs meeting the success criteria.
    criteria : str
        What counts as success.
    sampled : str
        What was sampled.
    worst : tuple of Metric
        Worst value of each metric over the runs.
    seconds : float
        Wall time, s.
    """

    runs: int
    successes: int
    criteria: str
    sampled: str
    worst: tuple[Metric, ...]
    seconds: float

    @property
    def success_rate(self) -> float:
        """Share of successful runs, in [0, 1]."""
        return self.successes / self.runs if self.runs else 0.0


@dataclass(frozen=True)
class RegionGrid:
    """The certified region on a (k_P, k_D) grid at fixed k_F, k_I.

    Parameters
    ----------
    kp : ndarray, shape (m,)
        Grid of k_P, N/m (log-spaced).
    kd : ndarray, shape (l,)
        Grid of k_D, N s/m (log-spaced).
    certified : ndarray of bool, shape (l, m)
        ``certified[i, j]`` for ``(kd[i], kp[j])``.
    robustness : ndarray, shape (l, m)
        γ* at each grid point: the factor by which λ_M and Φ may both grow there.
    robustness_min : float
        γ_min of the design (the region with γ* >= γ_min is the robustly certified one).
    kf, ki : float
        The fixed k_F and k_I.
    chosen : tuple of float
        The chosen (k_P, k_D).
    limits : tuple of float
        (kp_min, kp_max, kd_min, kd_max) of the problem, drawn as a box.
    """

    kp: np.ndarray
    kd: np.ndarray
    certified: np.ndarray
    kf: float
    ki: float
    chosen: tuple[float, float]
    limits: tuple[float, float, float, float]
    robustness: np.ndarray | None = None
    robustness_min: float = 1.0


@dataclass(frozen=True)
class BeyondSummary:
    """Beyond the paper (issue 7): how conservative (41)–(43) are and what more is certified.

    Every number is computed by the finished modules :mod:`lyapforce.linear`,
    :mod:`lyapforce.polytopic`, :mod:`lyapforce.attraction` and :mod:`lyapforce.sampled`;
    a part that could not be computed is None and says why in ``notes``.

    Parameters
    ----------
    grid_points : int
        Points of the (k_P, k_D) grid of the region stage (at the chosen k_F, k_I).
    stable_count : int
        Grid points where the linearised loop is stable for every B = βI, β <= λ_M,
        k <= k_max (Routh–Hurwitz on the characteristic polynomial, exact).
    certified_count, certified_linear_count : int
        Grid points that (41)–(43) certify with the bounds' Φ, and with Φ = 0.
    certified_share, certified_linear_share : float
        The share of the stable points that (41)–(43) certify, with Φ and with Φ = 0, in [0, 1].
    certified_unstable : int
        Grid points certified but not stable (0: a certificate proves stability).
    linearized_stable : bool
        Eigenvalue verdict on the linearised loop (26)–(27) at the chosen gains, over B within
        [λ_m, λ_M] and k within [k_min, k_max] (:func:`lyapforce.linear.linearized_verdict`).
    max_real_part : float
        Its largest real part of a pole, 1/s (negative when stable).
    isotropic_exact : bool
        The closed-form Routh–Hurwitz verdict for B = βI.
    linearized_samples : int
        (B, k) pairs whose poles were computed.
    polytopic_certified : bool, optional
        The parameter-dependent Lyapunov SDP over the isotropic inertia/stiffness box
        certifies the chosen gains, re-checked in numpy (:func:`lyapforce.polytopic.max_decay_rate`).
    polytopic_decay_rate : float, optional
        The largest certified decay rate α (V̇ <= −2αV), 1/s.
    polytopic_recheck_min_eig_p : float, optional
        Re-check: smallest eigenvalue of P over its largest at the worst vertex (> 0).
    polytopic_recheck_max_eig_lmi : float, optional
        Re-check: largest eigenvalue of any vertex LMI over its largest magnitude (< 0).
    polytopic_status : str
        Solver status and the vertex set / Lyapunov family used.
    polytopic_region : str
        What was done about the SDP-certified gain region (:func:`lyapforce.polytopic.polytopic_region`).
    e_max : float
        Radius of the error ball ``||e|| <= e_max`` over which Φ (28) holds, m.
    e_max_assumed : bool
        The problem gives raw bounds and no workspace: ``e_max`` is the default of
        ``workspace.e_max``.
    roa_rho : float, optional
        The ρ of the level set of V (29)–(30), 1/s.
    roa_level : float, optional
        c* = ½(k_P − ρ²λ_M)e_max², J.
    guaranteed_error : float, optional
        Largest ``||e(0)||`` at rest (ẋ(0) = 0) in any direction guaranteed to converge, m,
        with the force integral of (16) starting at zero.
    guaranteed_error_tangential : float, optional
        The same for errors in the plane (nᵀe(0) = 0), m.
    guaranteed_speed : float, optional
        Largest ``||ẋ(0)||`` at ``e(0) = 0``, m/s.
    sample_period : float
        The controller's period T of the problem, s (0: continuous).
    max_period : float, optional
        Largest T keeping the sampled-data loop (zero-order hold) stable over the isotropic
        (B, k) grid, s (:func:`lyapforce.sampled.max_sample_period`).
    max_period_delay : float, optional
        The same with a one-sample delay, s.
    notes : tuple of str
        Why a part is missing, and what each part assumes.
    """

    grid_points: int
    stable_count: int
    certified_count: int
    certified_linear_count: int
    certified_share: float
    certified_linear_share: float
    certified_unstable: int
    linearized_stable: bool
    max_real_part: float
    isotropic_exact: bool
    linearized_samples: int
    polytopic_certified: bool | None
    polytopic_decay_rate: float | None
    polytopic_recheck_min_eig_p: float | None
    polytopic_recheck_max_eig_lmi: float | None
    polytopic_status: str
    polytopic_region: str
    e_max: float
    e_max_assumed: bool
    roa_rho: float | None
    roa_level: float | None
    guaranteed_error: float | None
    guaranteed_error_tangential: float | None
    guaranteed_speed: float | None
    sample_period: float
    max_period: float | None
    max_period_delay: float | None
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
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
    bounds : BoundsSummary
        Stage 1.
    derivation : DerivationSummary
        Stage 2.
    design : DesignSummary
        Stage 3.
    certificate : CertificateSummary
        Stage 4.
    runs : tuple of RunSummary
        Stage 5: single simulations.
    campaign : CampaignSummary, optional
        Stage 5: the campaign.
    region : RegionGrid, optional
        Stage 6.
    beyond : BeyondSummary, optional
        Stage 7: beyond the paper (issue 7).
    timings : tuple of (str, float)
        Wall time of each stage, s.
    notes : tuple of str
        Warnings raised along the way (solver inaccurate, a stage skipped, ...).
    settings : JobSettings, optional
        The sizes of the work done (:data:`QUICK` or :data:`FULL`).
    """

    problem: Problem
    source: str
    command: str
    created: str
    quick: bool
    versions: tuple[tuple[str, str], ...]
    bounds: BoundsSummary
    derivation: DerivationSummary
    design: DesignSummary
    certificate: CertificateSummary
    runs: tuple[RunSummary, ...] = ()
    campaign: CampaignSummary | None = None
    region: RegionGrid | None = None
    beyond: BeyondSummary | None = None
    timings: tuple[tuple[str, float], ...] = ()
    notes: tuple[str, ...] = field(default=())
    settings: JobSettings | None = None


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
    """

    duration: float | None
    campaign_runs: int
    campaign_workers: int
    region_points: int
    trace_points: int
    decay_rtol: float = 1e-3


#: Quick mode: short simulations, a tiny campaign, a coarse region (tests, previews).
QUICK = JobSettings(
    duration=1.0, campaign_runs=4, campaign_workers=0, region_points=41, trace_points=400, decay_rtol=1e-2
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


def _opt_float(value: Any) -> float | None:
    if value is None:
        return None
    v = float(value)
    return v if np.isfinite(v) else None


def _vec(value: Any) -> tuple[float, ...] | None:
    if value is None:
        return None
    return tuple(float(v) for v in np.ravel(np.asarray(value, dtype=float)))


def _timed(timings: list[tuple[str, float]], name: str, fn: Callable[[], T]) -> T:
    t0 = time.perf_counter()
    out = fn()
    timings.append((name, time.perf_counter() - t0))
    return out


def _stiffness(problem: Problem) -> tuple[float, float]:
    env = problem.environment
    return (float(env.stiffness_min), float(env.stiffness_max))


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
def _extremum(quantity: str, value: float | None, at: Any) -> Extremum | None:
    if at is None or value is None:
        return None
    return Extremum(quantity=quantity, value=float(value), x=_vec(at.x), q=_vec(at.q))


def _bounds_stage(problem: Problem, notes: list[str], given: ProblemBounds | None = None) -> ProblemBounds:
    """Stage 1: plant bounds (28), (37) from the workflow (:func:`lyapforce.workflow.problem_bounds`)."""
    bounds = given if given is not None else problem_bounds(problem, show_progress=False)
    notes.extend(f"bounds: {n}" for n in bounds.result.notes)
    return bounds


def _bounds_summary(problem: Problem, bounds: ProblemBounds) -> BoundsSummary:
    """The report's view of the bounds: values, kind, where each extreme occurs."""
    br, pb = bounds.result, bounds.plant
    extrema = (
        _extremum("lambda_min", br.lambda_min, br.lambda_min_at),
        _extremum("lambda_max", br.lambda_max, br.lambda_max_at),
        _extremum("phi", br.phi, br.phi_at),
    )
    return BoundsSummary(
        lambda_min=_opt_float(pb.lambda_min),
        lambda_max=float(pb.lambda_max),
        phi=float(pb.phi),
        kind=bounds.kind,
        source=pb.source,
        robot="" if problem.bounds is not None else str(br.robot),
        sigma_min_j=_opt_float(br.sigma_min_J),
        samples=int(br.samples) or None,
        safety_factor=float(br.safety_factor),
        extrema=tuple(e for e in extrema if e is not None),
    )


def _derivation_stage() -> DerivationSummary:
    """Stage 2: the derived conditions (41)-(43), the ρ window and the errata table.

    From the derivation's results (:func:`lyapforce._forms.derivation_report`: shipped with
    the package, or derived in this process when they do not match the derivation's source).
    """
    from ._forms import derivation_report

    report = derivation_report()
    doc, tex = report["document"], report["latex"]
    conditions = tuple(sorted(tex["conditions"].items()))
    window = []
    for side in ("lower", "upper"):
        for eq, latex in sorted(tex[f"rho_{side}"].items()):
            window.append((side, str(eq), latex))
    rows = tuple(
        EquationRow(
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


#: What each certificate matrix of :class:`lyapforce.conditions.Certificate` is, by name prefix.
_BLOCK_DESCRIPTIONS = (
    ("P40_xe(lambda_max)", "P (40), (ẋ, e) block at the worst-case inertia B = λ_M I (6×6)"),
    ("P40_xe(lambda_min)", "P (40), (ẋ, e) block at B = λ_m I (6×6)"),
    ("k*P40_s", "P (40), (s_n, ṡ_n) block times k (2×2)"),
    ("Q38", "bound of −dV/dt (38), (ẋ, e) block ⊗ I₃ at λ_M and Φ (6×6)"),
)


def _describe_block(name: str) -> str:
    return next((text for prefix, text in _BLOCK_DESCRIPTIONS if name.startswith(prefix)), "")


def _sampled_text(v: SampledVerdict) -> str:
    delay = " with a one-sample delay" if v.delay else ""
    state = "stable" if v.stable else "UNSTABLE"
    return (
        f"T = {v.sample_period:.4g} s{delay} (zero-order hold): sampled-data loop {state}, "
        f"spectral radius {v.spectral_radius:.6g} over {v.samples} (B, k) vertices"
    )


def _design_stage(
    problem: Problem, bounds: ProblemBounds, notes: list[str], designed: Design | None = None
) -> Design:
    """Stage 3: the gains from the workflow (:func:`lyapforce.workflow.design`).

    ``designed`` is a design already made for this problem and these bounds (``lyapforce
    tune --report``); it is used instead of designing again.
    """
    if designed is not None:
        return designed
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = design_gains(problem, bounds=bounds)
    notes.extend(f"tune: {w.message}" for w in caught)
    return out


def _design_summary(problem: Problem, d: Design, notes: list[str]) -> DesignSummary:
    """The report's view of a :class:`~lyapforce.workflow.Design`: gains, window, slacks, margins."""
    chk, gains = d.check, d.gains
    if d.sampled is not None:
        sampled_text = _sampled_text(d.sampled)
        st = d.sampled_tune
        if st is not None and st.rounds > 1:
            sampled_text += f"; k_F capped at {st.kf_max_used:.4g} to meet it ({st.rounds} designs)"
    else:
        sampled_text = d.sample_period.describe()
    tuned = d.tuned
    if tuned is None:
        decay = linearized_decay_rate(gains, d.plant, _stiffness(problem)).rate
        objective = f"none: the gains were {d.source.origin}, not designed"
        active: tuple[str, ...] = ()
        solver = ""
    else:
        decay = tuned.decay_rate.rate
        objective = str(tuned.objective)
        active = tuple(str(a) for a in tuned.active_limits)
        st_ = tuned.stats
        solver = (
            f"{st_.solver}, status {st_.status}; {st_.solves} SDP solves "
            f"({st_.inaccurate} inaccurate, {st_.failures} failed) in {st_.wall_time:.2g} s"
        )
    if chk.reason:
        notes.append(f"check: {chk.reason}")
    conditions = tuple(
        ConditionRow(eq=str(eq), holds=bool(cr.holds), slack=float(cr.slack), relative_slack=_opt_float(cr.relative_slack))
        for eq, cr in sorted(chk.conditions.items())
    )
    interval = chk.rho_interval
    return DesignSummary(
        gains=gains,
        origin=d.source.origin,
        certified=bool(chk.certified),
        rho=_opt_float(chk.rho),
        rho_interval=None if interval is None else (float(interval[0]), float(interval[1])),
        conditions=conditions,
        dissipation_margin=_opt_float(chk.margins.dissipation),
        dissipation_scaled=_opt_float(chk.margins.dissipation_scaled),
        robustness=_opt_float(chk.margins.robustness),
        robustness_min=float(problem.design.robustness_min),
        decay_rate=_opt_float(decay),
        force_rate=float(gains.ki / (1.0 + gains.kf)),
        objective=objective,
        active_limits=active,
        solver=solver,
        sampled=sampled_text,
        source=d.source,
        sample_period_status=d.sample_period,
    )


def _certificate_stage(chk: CheckResult) -> CertificateSummary:
    """Stage 4: the certificate's matrices and eigenvalues; the numpy re-check decides."""
    cert = chk.certificate
    failures = tuple(certificate_failures(cert))
    blocks = []
    for name, values in cert.eigenvalues.items():
        scaled = jacobi_scaled(cert.matrices[name])
        blocks.append(
            EigenBlock(
                name=str(name),
                description=_describe_block(str(name)),
                eigenvalues=tuple(float(v) for v in np.sort(np.asarray(values, dtype=float))),
                # The verdict is the certificate's own (certificate_failures), not re-derived here.
                positive=not any(f.startswith(f"{name} ") for f in failures),
                scaled_min=None if scaled is None else float(np.linalg.eigvalsh(scaled)[0]),
            )
        )
    return CertificateSummary(
        rho=float(cert.rho),
        blocks=tuple(blocks),
        verified=not failures,
        rtol=float(cert.rtol),
        sdot_coefficients=tuple((str(k), float(v)) for k, v in cert.sdot_coefficient.items()),
        failures=failures,
    )


#: (attribute of lyapforce.simulate.SimulationMetrics, label, unit) shown in reports.
RUN_METRICS: tuple[tuple[str, str, str], ...] = (
    ("final_force_error", "final force error", "N"),
    ("final_tangential_error", "final tangential error", "m"),
    ("distance_to_equilibrium", "distance to x∞ (12)", "m"),
    ("force_overshoot", "force overshoot", "N"),
    ("settling_time", "settling time", "s"),
    ("contact_losses", "contact losses", ""),
    ("max_penetration", "largest penetration", "m"),
    ("v_nonincreasing", "V non-increasing", ""),
)


def _trace(res: SimulationResult, problem: Problem, points: int) -> Trace:
    """Down-sample a :class:`lyapforce.simulate.SimulationResult` to what the plots show."""
    t = np.asarray(res.t, dtype=float)
    idx = np.unique(np.linspace(0, len(t) - 1, min(points, len(t))).round().astype(int))
    n = np.asarray(problem.environment.normal, dtype=float)
    x0 = np.asarray(problem.environment.point, dtype=float)
    x = np.asarray(res.x, dtype=float)[idx]
    f = np.asarray(res.f, dtype=float)[idx]
    x_d = np.asarray(res.x_d, dtype=float)
    x_d = x_d[idx] if x_d.ndim == 2 else np.broadcast_to(x_d, x.shape)
    tangential = (x - x_d) - np.outer((x - x_d) @ n, n)
    V = None if res.V is None else np.asarray(res.V, dtype=float)[idx]
    return Trace(
        t=t[idx],
        force=f @ n,
        force_desired=float(problem.task.force),
        normal_error=(x - np.asarray(res.x_inf, dtype=float)) @ n,
        tangential_error=np.linalg.norm(tangential, axis=1),
        lyapunov=V,
        in_contact=(x - x0) @ n > 0.0,
    )


def _run_summary(res: SimulationResult, problem: Problem, points: int) -> RunSummary:
    m = res.metrics
    metrics = tuple(Metric(label, getattr(m, attr), unit) for attr, label, unit in RUN_METRICS)
    s = res.summary
    return RunSummary(
        scenario=str(s.scenario),
        controller=str(s.controller),
        converged=bool(m.converged),
        metrics=metrics,
        trace=_trace(res, problem, points),
    )


def _simulation_problem(problem: Problem, notes: list[str]) -> Problem:
    """The problem the simulations run on (:func:`lyapforce.simulate.simulation_problem`)."""
    sim, note = simulation_problem(problem)
    if note:
        notes.append(note)
    return sim


def _runs_stage(
    problem: Problem, gains: Gains, rho: float | None, settings: JobSettings, progress: Progress
) -> tuple[RunSummary, ...]:
    """Stage 5a: the paper's law against full compensation, and unplanned contact."""
    assert problem.robot is not None  # _simulation_problem supplies one
    robot = load_robot(problem.robot)
    out = []
    for scenario, controller in (("contact", "paper"), ("contact", "full"), ("unplanned", "paper")):
        res = simulate(
            problem,
            gains,
            controller=controller,
            scenario=scenario,
            rho=rho,
            robot=robot,
            duration=settings.duration,
        )
        out.append(_run_summary(res, problem, settings.trace_points))
        progress.advance()
    return tuple(out)


#: (attribute of lyapforce.campaign.CampaignSummary, label, unit) shown in reports.
CAMPAIGN_METRICS: tuple[tuple[str, str, str], ...] = (
    ("worst_final_force_error", "final force error", "N"),
    ("worst_final_force_rel_error", "final relative force error", ""),
    ("worst_distance_to_equilibrium", "distance to x∞ (12)", "m"),
    ("worst_final_tangential_error", "final tangential error", "m"),
    ("worst_force_overshoot", "force overshoot", "N"),
    ("worst_settling_time", "settling time (runs that settled)", "s"),
    ("unsettled", "runs that never settled", ""),
    ("max_contact_losses", "contact losses in one run", ""),
    ("worst_max_penetration", "largest penetration", "m"),
    ("diverged", "diverged runs", ""),
    ("errors", "runs that failed to start", ""),
)


def _campaign_stage(problem: Problem, gains: Gains, rho: float | None, settings: JobSettings) -> CampaignSummary | None:
    """Stage 5b: a small campaign over sampled uncertainty (:func:`lyapforce.campaign.run_campaign`)."""
    if settings.campaign_runs <= 0:
        return None
    t0 = time.perf_counter()
    unc = Uncertainty()
    res = run_campaign(
        problem,
        gains,
        runs=settings.campaign_runs,
        rho=rho,
        workers=settings.campaign_workers,
        duration=settings.duration,
        uncertainty=unc,
        show_progress=False,
    )
    s = res.summary
    sampled = (
        ("stiffness k log-uniform in [k_min, k_max], " if unc.stiffness else "")
        + f"plane tilt up to {unc.tilt_max_deg:g}°, payload up to {unc.payload_max:g} kg, "
        f"start offset × [{unc.start_offset_range[0]:g}, {unc.start_offset_range[1]:g}], "
        f"tangential start offset up to {unc.tangential_offset_max:g} m; "
        f"scenario {res.scenario!r}, controller {res.controller!r}, {res.workers} worker(s), "
        f"{res.duration:g} s each"
    )
    return CampaignSummary(
        runs=int(s.runs),
        successes=int(s.successes),
        criteria=str(s.criteria),
        sampled=sampled,
        worst=tuple(Metric(label, getattr(s, attr), unit) for attr, label, unit in CAMPAIGN_METRICS),
        seconds=time.perf_counter() - t0,
    )


def _log_range(lo: float, hi: float, value: float) -> tuple[float, float]:
    """A geometric plotting range around [lo, hi] that also holds ``value``."""
    lo = lo if lo > 0 else hi * 1e-3
    return (min(lo, value) / 3.0, max(hi, value) * 3.0)


def _region_stage(problem: Problem, pb: PlantBounds, gains: Gains, settings: JobSettings) -> RegionGrid:
    """Stage 6: the certified region on a (k_P, k_D) grid at the chosen k_F, k_I."""
    lim = problem.limits
    region = certified_region_grid(
        gains.kf,
        gains.ki,
        pb,
        kp_range=_log_range(lim.kp.lo, lim.kp.hi, gains.kp),
        kd_range=_log_range(lim.kd.lo, lim.kd.hi, gains.kd),
        n_kp=settings.region_points,
        n_kd=settings.region_points,
    )
    return RegionGrid(
        kp=np.asarray(region.kp, dtype=float),
        kd=np.asarray(region.kd, dtype=float),
        certified=np.asarray(region.certified, dtype=bool),
        kf=float(gains.kf),
        ki=float(gains.ki),
        chosen=(float(gains.kp), float(gains.kd)),
        limits=(float(lim.kp.lo), float(lim.kp.hi), float(lim.kd.lo), float(lim.kd.hi)),
        robustness=np.asarray(region.robustness, dtype=float),
        robustness_min=float(problem.design.robustness_min),
    )


#: Why the job does not map the SDP-certified gain region (measured on the point-mass example).
POLYTOPIC_REGION_SKIPPED = (
    "not computed by the job: lyapforce.polytopic.polytopic_region solves one SDP per stable grid "
    "point (0.1–0.2 s each: 5–7 s for a 9 × 9 grid of the point-mass example, 1.7 s for 5 × 5), "
    "far beyond the job's time budget. Notebook 04 maps it."
)


def _raw_e_max() -> float:
    """The default ``workspace.e_max`` of :class:`lyapforce.spec.Workspace`, m."""
    return float(next(f.default for f in dataclasses.fields(Workspace) if f.name == "e_max"))


def _beyond_stage(
    problem: Problem, pb: PlantBounds, gains: Gains, region: RegionGrid, settings: JobSettings
) -> BeyondSummary:
    """Stage 7: beyond the paper (issue 7), each part from its finished module.

    1. exact against certified on the region's (k_P, k_D) grid
       (:func:`lyapforce.linear.region_comparison`) and the linearised verdict of the gains;
    2. the polytopic Lyapunov SDP's largest decay rate (:func:`lyapforce.polytopic.max_decay_rate`);
    3. the region of attraction (:func:`lyapforce.attraction.region_of_attraction`), the force
       integral of (16) starting at zero;
    4. the largest sample period without and with a one-sample delay
       (:func:`lyapforce.sampled.max_sample_period`).
    """
    env = problem.environment
    notes: list[str] = []
    rc = region_comparison(pb, env, gains.kf, gains.ki, region.kp, region.kd)
    lv = linearized_verdict(gains, pb, env)
    if lv.lambda_min_assumed:
        notes.append("linearised verdict: λ_m not given; a fraction of λ_M was assumed.")

    poly_ok: bool | None = None
    alpha = min_p = max_lmi = None
    status = ""
    try:
        pc = max_decay_rate(gains, pb, env, rtol=settings.decay_rtol)
    except LyapforceError as exc:
        notes.append(f"polytopic SDP: {exc}")
        status = "failed"
    else:
        poly_ok = bool(pc.certified)
        alpha = _opt_float(pc.alpha) if pc.certified else None
        min_p = _opt_float(pc.recheck_min_eig_P) if pc.certified else None
        max_lmi = _opt_float(pc.recheck_max_eig_lmi) if pc.certified else None
        status = (
            f"{pc.solver} {pc.status}; {pc.lyapunov}-dependent P over the {pc.vertices} "
            f"inertia/stiffness box ({pc.n_constraints} vertex LMIs)"
        )

    ws = problem.workspace
    assumed = ws is None
    e_max = _raw_e_max() if ws is None else float(ws.e_max)
    if assumed:
        notes.append(
            f"region of attraction: the problem gives raw bounds and no [workspace]; Φ is taken to "
            f"hold over ‖e‖ ≤ e_max = {e_max:g} m (the default of workspace.e_max)."
        )
    roa = None
    try:
        roa = region_of_attraction(gains, pb, env, e_max, task=problem.task)
    except LyapforceError as exc:
        notes.append(f"region of attraction: {exc}")

    period = float(problem.simulation.sample_period)
    limits: list[float | None] = []
    for delay in (False, True):
        try:
            limits.append(_opt_float(max_sample_period(gains, pb, env, delay=delay).max_period))
        except LyapforceError as exc:
            notes.append(f"largest sample period (delay={delay}): {exc}")
            limits.append(None)

    return BeyondSummary(
        grid_points=len(rc.kp) * len(rc.kd),
        stable_count=int(rc.stable_count),
        certified_count=int(rc.certified_count),
        certified_linear_count=int(rc.certified_linear_count),
        certified_share=float(rc.certified_share),
        certified_linear_share=float(rc.certified_linear_share),
        certified_unstable=int(rc.certified_unstable),
        linearized_stable=bool(lv.stable),
        max_real_part=float(lv.max_real_part),
        isotropic_exact=bool(lv.isotropic_exact),
        linearized_samples=int(lv.samples),
        polytopic_certified=poly_ok,
        polytopic_decay_rate=alpha,
        polytopic_recheck_min_eig_p=min_p,
        polytopic_recheck_max_eig_lmi=max_lmi,
        polytopic_status=status,
        polytopic_region=POLYTOPIC_REGION_SKIPPED,
        e_max=e_max,
        e_max_assumed=assumed,
        roa_rho=None if roa is None else float(roa.rho),
        roa_level=None if roa is None else float(roa.level),
        guaranteed_error=None if roa is None else float(roa.guaranteed_error),
        guaranteed_error_tangential=None if roa is None else float(roa.guaranteed_error_tangential),
        guaranteed_speed=None if roa is None else float(roa.guaranteed_speed),
        sample_period=period,
        max_period=limits[0],
        max_period_delay=limits[1],
        notes=tuple(notes),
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
    "where the contact force, not cancelled, adds k. With small k_F the first can fail where the second holds."
)

STAGES = ("bounds", "derivation", "design", "certificate", "simulations", "campaign", "region", "beyond")


def run_job(
    problem: Problem,
    *,
    show_progress: bool | None = None,
    quick: bool = False,
    source: str | None = None,
    command: str | None = None,
    designed: Design | None = None,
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
        (:func:`lyapforce.workflow.design`, as ``lyapforce tune --report`` does); default:
        obtained here by the same workflow, so the job's gains are those ``lyapforce tune``
        prints.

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
    notes: list[str] = []
    timings: list[tuple[str, float]] = []
    with progress_bar(len(STAGES) + 2, "main job", show=show_progress) as bar:
        given_bounds = None if designed is None else designed.bounds
        pbounds = _timed(timings, "bounds", lambda: _bounds_stage(problem, notes, given_bounds))
        bounds = _bounds_summary(problem, pbounds)
        pb = pbounds.plant
        bar.advance()
        derivation = _timed(timings, "derivation", _derivation_stage)
        bar.advance()
        made = _timed(timings, "design", lambda: _design_stage(problem, pbounds, notes, designed))
        design = _design_summary(problem, made, notes)
        bar.advance()
        certificate = _timed(timings, "certificate", lambda: _certificate_stage(made.check))
        bar.advance()
        if design.certified != certificate.verified:
            notes.append("The check's verdict and the certificate's re-check disagree; the report trusts the re-check.")
        sim_problem = _simulation_problem(problem, notes)
        # The simulations use the workflow's ρ (None when not certified), as `lyapforce simulate`.
        runs = _timed(
            timings, "simulations", lambda: _runs_stage(sim_problem, made.gains, made.rho, settings, bar)
        )
        if quick:
            # Quick runs are previews: too short to settle, so "not converged" says nothing
            # about stability and the stability explanation below would mislead.
            notes.append(QUICK_MODE_NOTE)
        elif any(r.controller == "full" and not r.converged for r in runs):
            notes.append(FULL_COMPENSATION_NOTE)
        campaign = _timed(
            timings, "campaign", lambda: _campaign_stage(sim_problem, made.gains, made.rho, settings),
        )
        bar.advance()
        region = _timed(timings, "region", lambda: _region_stage(problem, pb, design.gains, settings))
        bar.advance()
        beyond = _timed(
            timings, "beyond", lambda: _beyond_stage(problem, pb, design.gains, region, settings)
        )
        bar.advance()
    return JobResult(
        problem=problem,
        source=source,
        command=command,
        created=datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        quick=quick,
        versions=collect_versions(),
        bounds=bounds,
        derivation=derivation,
        design=design,
        certificate=certificate,
        runs=runs,
        campaign=campaign,
        region=region,
        beyond=beyond,
        timings=tuple(timings),
        notes=tuple(notes),
        settings=settings,
    )
