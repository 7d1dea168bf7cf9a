"""The one workflow from a problem to its gains: problem → bounds → design.

Every command (``tune``, ``simulate``, ``campaign``, ``report``, ``repair``), the simulation
helpers and the main job (:func:`lyapforce.job.run_job`) get their bounds and gains here, so
that they cannot disagree on them:

1. **bounds** (:func:`problem_bounds`) — the problem's ``[bounds]`` table as given, or λ_m,
   λ_M and Φ of (28), (37) computed over ``[workspace]`` for ``[robot]``: a sampled estimate
   (:func:`lyapforce.plant.bounds.plant_bounds_for`), or, with ``workspace.method = "proven"``,
   proven bounds (:func:`lyapforce.plant.proof.proven_bounds`), with their
   :class:`~lyapforce.status.BoundsKind`;
2. **gains** (:func:`design`) — given (by the caller, or in the problem's ``[gains]``) and
   checked (:func:`lyapforce.analysis.conditions.check`), or tuned (:func:`lyapforce.gains.synthesis.tune`);
3. **the sample-period rule**, stated once: when ``simulation.sample_period`` T > 0 the
   sampled-data loop at T is a design constraint for tuned gains
   (:func:`lyapforce.gains.sampled_design.tune_sampled`) and a check for given ones
   (:meth:`lyapforce.analysis.stiffness.SamplePeriodConstraint.verdict`), with the force sensor's filter
   and delay of ``[sensor]`` in the loop (``from_problem(..., with_sensor=True)``);
   T = 0 is continuous time;
4. **the envelope requirement**: when ``design.max_force`` or ``design.approach_speed`` is set,
   tuned gains must approach the surface within them (:func:`lyapforce.gains.requirement.meet_requirement`,
   an accept/reject test with narrowed k_D/k_I limits) and given ones are checked.

Import direction: this module sits above ``spec``/``conditions``/``bounds``/``synthesis``/
``sampled`` and below ``simulate``, ``campaign``, ``job``, ``report`` and ``cli``; it imports
none of those. (``sampled``, and through it python-control, is imported only when T > 0, so
that ``import lyapforce.simulation.simulate`` stays light.)
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from contextvars import ContextVar
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from lyapforce.analysis.conditions import CheckResult, check
from lyapforce.errors import BoundsCoverageWarning, InfeasibleError, SpecError
from lyapforce.spec import Gains, IntegralVariant, PlantBounds, Problem, Workspace
from lyapforce.status import BoundsKind, GainSource, SamplePeriodStatus, Verdict

if TYPE_CHECKING:  # pragma: no cover - typing only
    from lyapforce.analysis.sampled import SampledVerdict
    from lyapforce.gains.sampled_design import SampledTuneResult
    from lyapforce.gains.synthesis import TuneResult
    from lyapforce.plant.bounds import BoundsResult
    from lyapforce.plant.proof import ProvenBounds

__all__ = [
    "GainChoice",
    "choose_gains",
"ProblemBounds", "Design", "problem_bounds", "design", "sample_period_verdict", "error_ball_inside",
    "GAIN_NAMES"]

#: Names of the gains of the law (16), as in :class:`lyapforce.spec.Gains`.
GAIN_NAMES = ("kp", "kd", "kf", "ki")
#: Set while :func:`_design_for_envelope` makes the designs its requirement accepts or rejects:
#: they are designed without it (the set point's ramp speed, which is part of it, cannot be
#: taken out of the problem: the loop's description names it).
_WITHOUT_REQUIREMENT: ContextVar[bool] = ContextVar("lyapforce_design_without_requirement", default=False)


@dataclass(frozen=True, eq=False)
class ProblemBounds:
    """The plant bounds a problem's certificate rests on, with how they were obtained.

    Attributes
    ----------
    plant : PlantBounds
        λ_m, λ_M, Φ (kg) used by the certificate: the ``[bounds]`` table as given (its
        ``source`` kept), or those of ``result``.
    kind : BoundsKind
        ``given``, ``sampled estimate``, ``guaranteed`` or ``proven``;
        :meth:`BoundsKind.describe` says what the certificate then rests on.
    result : BoundsResult
        The bound search of :func:`lyapforce.plant.bounds.plant_bounds_for` (where each extreme
        occurs); for given bounds, the table wrapped as it is; for proven bounds, the proven
        values (``kind = "proven"``) at the locations of the sampled extremes.
    proof : ProvenBounds or None
        The proof (:func:`lyapforce.plant.proof.proven_bounds`: sampled values beside the proven
        ones, gaps, boxes, time, branches) when ``workspace.method = "proven"``.
    ball_outside : str
        For bounds sampled over a ``[workspace]``: the note saying that the theorem's error ball
        ``‖x − x∞‖ ≤ e_max`` around the task's equilibrium leaves the box (the bounds then do not
        cover the whole motion the theorem allows); ``""`` when it does not, or when there is no
        workspace (proven bounds refuse such a box).
    """

    plant: PlantBounds
    kind: BoundsKind
    result: BoundsResult
    proof: ProvenBounds | None = None
    ball_outside: str = ""


@dataclass(frozen=True, eq=False)
class Design:
    """A problem's bounds and gains, the certificate's verdict and ρ, and where they came from.

    Attributes
    ----------
    problem : Problem
        The problem designed for.
    bounds : ProblemBounds
        The bounds and their kind.
    gains : Gains
        The gains of the law (16).
    source : GainSource
        ``given`` (by the caller), ``problem`` (its ``[gains]``) or ``tuned``.
    check : CheckResult
        :func:`lyapforce.analysis.conditions.check` of the gains at the design's ρ (for tuned gains,
        ``tuned.check``).
    rho : float or None
        ρ of the certificate, 1/s (the design's for tuned gains; the problem's
        ``design.rho`` or the check's rule for given ones); None when not certified, since V
        of (29) is then not the proof's function.
    tuned : TuneResult or None
        The design of :func:`lyapforce.gains.synthesis.tune` (None for given gains).
    sample_period : SamplePeriodStatus
        What was required and found at the controller's period T.
    sampled : SampledVerdict or None
        The sampled-data verdict of the gains at T (None when T = 0 or not checked).
    sampled_tune : SampledTuneResult or None
        The T-constrained design (:func:`lyapforce.gains.sampled_design.tune_sampled`), when one ran.
    envelope_requirement : EnvelopeRequirement or None
        Whether the gains meet ``design.max_force`` / ``design.approach_speed``
        (:mod:`lyapforce.gains.envelope`); None when the problem sets neither.
    completed_from : tuple of (str, str)
        For a partial set of given gains: each gain not given, with where it was taken from
        (``("kd", "tuned")``); empty otherwise.
    warned : tuple of str
        The warnings the design raised (a solver inaccurate, ...), also issued as warnings: a
        report made from this design later states them (:func:`lyapforce.job.run_job`).
    stored : bool
        The tuned gains were read back from this installation's cache
        (:mod:`lyapforce.gains.stored`, ``design(..., reuse=True)``) with the certificate and the
        sample-period verdict computed again; ``tuned`` and ``sampled_tune`` are then None.
    """

    problem: Problem
    bounds: ProblemBounds
    gains: Gains
    source: GainSource
    check: CheckResult
    rho: float | None
    tuned: TuneResult | None = None
    sample_period: SamplePeriodStatus = SamplePeriodStatus.CONTINUOUS
    sampled: SampledVerdict | None = None
    sampled_tune: SampledTuneResult | None = None
    envelope_requirement: Any = None
    completed_from: tuple[tuple[str, str], ...] = ()
    warned: tuple[str, ...] = ()
    stored: bool = False

    @property
    def certified(self) -> bool:
        """Whether the numeric certificate holds for these gains and bounds."""
        return bool(self.check.certified)

    @property
    def certified_at_T(self) -> bool:
        """:attr:`certified`, and for a digital controller its loop at T stable on the scan.

        The meaning of ``certified`` in the commands' JSON documents, as in the exported
        parameter set (where (41)-(43) alone is ``theorem_certified``): gains certified by the
        continuous-time theorem whose digital loop at T is unstable are not certified for the
        controller that runs them.
        """
        return bool(self.check.certified) and self.sample_period.ok

    @property
    def verdict(self) -> Verdict:
        """:attr:`certified` as a :class:`~lyapforce.status.Verdict`."""
        return Verdict.CERTIFIED if self.certified else Verdict.NOT_CERTIFIED

    @property
    def plant(self) -> PlantBounds:
        """The plant bounds the certificate rests on (``bounds.plant``)."""
        return self.bounds.plant

    @property
    def note(self) -> str:
        """One line for a person when something is amiss (uncertified, unstable at T), else ``""``."""
        parts = []
        if not self.certified:
            parts.append("not certified for the plant bounds: V(t) is not the proof's function")
        if self.sample_period is SamplePeriodStatus.VIOLATED:
            parts.append(f"sampled-data loop unstable at T = {self.problem.simulation.sample_period:g} s")
        req = self.envelope_requirement
        if req is not None and not req.met:
            from lyapforce.gains.requirement import requirement_speed_source

            asked = [f for f, v in (("design.max_force", self.problem.design.max_force),) if v is not None]
            source = requirement_speed_source(self.problem)
            if source is not None:
                asked.append(source)
            parts.append(f"the approach does not meet {' / '.join(asked) or 'the approach requirement'}")
        return "; ".join(parts)


def problem_bounds(problem: Problem, *, show_progress: bool | None = None) -> ProblemBounds:
    """Step 1: the plant bounds of a problem, as given or computed, with their kind.

    Parameters
    ----------
    problem : Problem
        Its ``[bounds]`` table, or ``[robot]`` + ``[workspace]`` to bound over (28), (37).
    show_progress : bool, optional
        Progress bar of the bound search (None: when stderr is a terminal).

    Returns
    -------
    ProblemBounds

    Raises
    ------
    SpecError
        For proven bounds, when the error ball ``‖x − x∞‖ ≤ e_max`` around the task's
        equilibrium (12) (at k_min and at k_max) leaves the workspace box.
    ProofError
        For proven bounds that cannot be proved (budget, coverage, singularity); a budget
        error quotes the best proven bounds so far. There is no sampled fallback.
    """
    if problem.bounds is None and problem.workspace is not None and problem.workspace.method == "proven":
        return _proven_problem_bounds(problem, show_progress)
    from lyapforce.plant.bounds import (
        plant_bounds_for,  # imported here: `lyapforce --help` does not need it
    )

    result = plant_bounds_for(problem, show_progress=show_progress)
    plant = problem.bounds if problem.bounds is not None else result.to_plant_bounds()
    outside = ""
    if problem.bounds is None and problem.workspace is not None:
        outside = _ball_outside_note(problem)
        if outside:
            warnings.warn(outside, BoundsCoverageWarning, stacklevel=2)
            result = replace(result, notes=(*result.notes, outside))
    return ProblemBounds(plant=plant, kind=BoundsKind(result.kind), result=result, ball_outside=outside)


def _ball_outside_note(problem: Problem) -> str:
    """A note when the error ball around the task's equilibrium leaves the workspace box; else ``""``.

    The theorem needs (28) and (37) wherever the motion ``‖x − x∞‖ ≤ e_max`` can go; bounds
    over a box that does not hold that ball do not cover all of it (proven bounds refuse it).
    """
    ws = problem.workspace
    assert ws is not None
    if problem.six_dof:  # [six-dof] hook: the 6-D ball in x = (p, L·φ) around (x∞, L·φ_d)
        box, phi_d = problem.pose_box(), problem.task.orientation
        assert phi_d is not None
        worst = max(box.ball_overshoot(box.x_of(x, phi_d)) for x in _equilibria(problem))
    else:
        worst = max(ws.ball_overshoot(x) for x in _equilibria(problem))
    if worst <= 0.0:
        return ""
    if problem.six_dof:
        return (f"the 6-D error ball ‖x − x∞‖ ≤ e_max = {ws.e_max:g} m in x = (p, L·φ) around the task's "
                f"equilibrium (position x∞ of (12) for k_min to k_max, orientation at φ_d) leaves the pose box "
                f"by up to {worst * 1e3:.3g} mm: the bounds do not cover the whole motion the theorem allows; "
                "enlarge the position or orientation box, or lower workspace.e_max.")
    return (f"the error ball ‖x − x∞‖ ≤ e_max = {ws.e_max:g} m around the task's equilibrium "
            f"(k_min to k_max) leaves the workspace box by up to {worst * 1e3:.3g} mm: the bounds "
            "do not cover the whole motion the theorem allows; enlarge the box or lower "
            "workspace.e_max.")


def _equilibria(problem: Problem) -> tuple[tuple[float, float, float], ...]:
    """x∞ of (12) at k_min and k_max: the segment the error ball moves along as k varies."""
    from lyapforce.analysis.closedloop import (
        equilibrium,  # the derivation's x∞; only the proven path needs it
    )

    env, task = problem.environment, problem.task
    out = []
    for k in (env.stiffness_min, env.stiffness_max):
        x, _ = equilibrium(env.normal, env.point, k, task.position, task.force)
        out.append(tuple(float(v) for v in x))
    return tuple(out)  # type: ignore[return-value]


def error_ball_inside(ws: Workspace, x_inf: tuple[float, float, float]) -> bool:
    """Whether the error ball ``‖x − x_inf‖ ≤ e_max`` lies inside the box of ``ws``.

    Parameters
    ----------
    ws : Workspace
        The box (m) and ``e_max`` (m).
    x_inf : (3,) tuple
        The ball's centre, m.

    Returns
    -------
    bool
    """
    return ws.ball_overshoot(x_inf) <= 0.0


def _proven_problem_bounds(problem: Problem, show_progress: bool | None) -> ProblemBounds:
    """Proven bounds of a problem's robot over its workspace (``workspace.method = "proven"``)."""
    from lyapforce.plant.proof import proven_bounds
    from lyapforce.plant.robots import load_robot

    ws, spec = problem.workspace, problem.robot
    assert ws is not None and spec is not None
    ends = _equilibria(problem)
    for x in ends:
        if not error_ball_inside(ws, x):
            raise SpecError(
                "workspace",
                f"the error ball ‖x − x∞‖ ≤ e_max = {ws.e_max:g} m around the equilibrium x∞ = "
                f"({', '.join(f'{c:.4g}' for c in x)}) m of the task (k in [k_min, k_max]) leaves "
                f"the box {list(ws.lower)} .. {list(ws.upper)} m, so bounds proven over the box do not "
                "cover the motion; enlarge the box or lower workspace.e_max.",
            )
    # The sampled estimate (shared with simulation_branch) guides the proof and is shown beside it.
    from lyapforce.plant.bounds import plant_bounds_for

    sampled = plant_bounds_for(problem, show_progress=show_progress)
    proof = proven_bounds(load_robot(spec), ws, x_inf=ends[0], sampled=sampled)
    # The sampled result (its sample counts and the locations of its extremes) with the proven
    # values, kind and notes in place of the sampled ones.
    result = replace(
        sampled,
        lambda_min=proof.lambda_min,
        lambda_max=proof.lambda_max,
        phi=proof.phi,
        sigma_min_J=proof.sigma_min_J,
        kind=BoundsKind.PROVEN,
        robot=proof.robot,
        workspace=ws,
        safety_factor=1.0,
        branches=(),
        notes=(
            f"proven over the box on branch {proof.branch} ({proof.boxes} boxes, {proof.seconds:.1f} s; "
            f"gaps to the sampled values: λ_m {100 * proof.gap_lambda_min:.2f} %, "
            f"λ_M {100 * proof.gap_lambda_max:.2f} %, Φ {100 * proof.gap_phi:.2f} %); "
            "the locations shown are those of the sampled extremes",
            "the error ball ‖x − x∞‖ ≤ e_max around the task's equilibrium (k_min to k_max) lies "
            "inside the box",
            *proof.notes,
        ),
    )
    return ProblemBounds(plant=proof.to_plant_bounds(), kind=BoundsKind.PROVEN, result=result, proof=proof)


def _given_gains(problem: Problem, gains: Gains | Mapping[str, float] | None) -> tuple[Gains | None, GainSource]:
    """The gains to check (None: to tune) and their source; a partial mapping overrides."""
    if gains is None:
        return problem.gains, (GainSource.PROBLEM if problem.gains is not None else GainSource.TUNED)
    if isinstance(gains, Gains):
        return gains, GainSource.GIVEN
    unknown = sorted(set(gains) - set(GAIN_NAMES))
    if unknown:
        raise SpecError("gains", f"unknown gain(s) {', '.join(unknown)}; use {', '.join(GAIN_NAMES)}.")
    if not gains:
        return _given_gains(problem, None)
    if set(gains) == set(GAIN_NAMES):  # all four: nothing to complete, so nothing is tuned
        return Gains(**{k: float(gains[k]) for k in GAIN_NAMES}), GainSource.GIVEN
    return None, GainSource.GIVEN  # partial: completed from the base design by design()


def design(
    problem: Problem,
    gains: Gains | Mapping[str, float] | None = None,
    *,
    bounds: ProblemBounds | None = None,
    sample_period: bool = True,
    solver: str = "CLARABEL",
    show_progress: bool | None = None,
    reuse: bool = False,
    keep: bool = True,
) -> Design:
    """Steps 1–3: bounds, then the gains (given and checked, or tuned), with T as the rule says.

    Gains precedence: ``gains`` > the problem's ``[gains]`` > tuned. A partial mapping
    (e.g. ``{"ki": 5.0}`` from command-line flags) replaces only those gains of the design
    the problem would otherwise get.

    Sample-period rule (``T = problem.simulation.sample_period``): T = 0 — continuous, no
    constraint; tuned gains with T > 0 — the sampled-data loop at T is a design constraint
    (:func:`lyapforce.gains.sampled_design.tune_sampled`); given gains with T > 0 — it is checked and
    reported (:attr:`Design.sample_period` is ``violated`` when it fails; the gains are still
    used). ``sample_period=False`` designs or checks for continuous time only (``ignored``).

    Parameters
    ----------
    problem : Problem
        The problem (bounds or robot and workspace, limits, design, stiffness, T).
    gains : Gains or mapping of str to float, optional
        Gains to use instead of the problem's, or some of them (keys ``kp``, ``kd``, ``kf``,
        ``ki``).
    bounds : ProblemBounds, optional
        Bounds already obtained for this problem (:func:`problem_bounds`); default: obtained here.
    sample_period : bool
        Apply the sample-period rule (default); False ignores ``simulation.sample_period``.
    solver : str
        ``"CLARABEL"`` or ``"SCS"``, for tuning.
    show_progress : bool, optional
        Progress bar of the bound search.
    reuse : bool
        For a command that runs only the design's gains, certificate, ρ and T verdict
        (``simulate``, ``envelope``, ``campaign``): gains to be tuned are read back from the
        disk cache when this installation tuned them for the same problem, bounds and code
        before, with the certificate and the T verdict computed again
        (:mod:`lyapforce.gains.stored`; :attr:`Design.stored`); else tuned.
    keep : bool
        Keep tuned, certified gains in the disk cache for a later ``reuse`` (default; the
        design's own steps pass False).

    Returns
    -------
    Design

    Raises
    ------
    LyapforceError
        Bad problem or gains, singular workspace, or no certified gains within the limits
        (:class:`~lyapforce.errors.InfeasibleError`, also when no design meets T).
    """
    if bounds is None:
        bounds = problem_bounds(problem, show_progress=show_progress)
    key = None
    if (reuse or keep) and gains is None and problem.gains is None:
        from lyapforce.gains import stored as _stored

        key = _stored.design_key(problem, bounds.plant, bounds.result, solver=solver, sample_period=sample_period)
        kept = _stored.load(key) if key is not None and reuse else None
        again = _restored(problem, bounds, kept) if kept is not None else None
        if again is not None:
            _stored.reissue(kept)
            _check_clamp(problem, again.gains)
            return again
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = _design(problem, gains, bounds, sample_period, solver)
    for w in caught:  # issued again, and kept with the design for the report made from it
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    if key is not None and out.source is GainSource.TUNED and out.certified and out.rho is not None:
        _stored.store(key, _stored.StoredDesign(
            out.gains, float(out.rho), out.sample_period, out.envelope_requirement,
            tuple((w.category.__name__, str(w.message)) for w in caught)))
    _check_clamp(problem, out.gains)
    return replace(out, warned=tuple(str(w.message) for w in caught)) if caught else out


def _check_clamp(problem: Problem, gains: Gains) -> None:
    """Refuse a clamped integral whose limit is below the integral the equilibrium (12)-(13)
    needs with ``gains`` (:func:`lyapforce.analysis.closedloop.equilibrium_integral`, largest over
    k in [k_min, k_max]): clamped there, the loop settles away from f_d."""
    c = problem.controller
    if c.integral != IntegralVariant.CLAMPED or c.integral_limit is None:
        return
    from lyapforce.analysis.closedloop import equilibrium_integral

    env, task = problem.environment, problem.task
    need = max(float(np.linalg.norm(equilibrium_integral(gains, n=env.n, x0=env.x0, k=float(k), x_d=task.position,
                                                          f_dn=task.force)))
               for k in (env.stiffness_min, env.stiffness, env.stiffness_max))
    if c.integral_limit <= need:
        raise SpecError(
            "controller.integral_limit",
            f"{c.integral_limit:g} N s is not above the force integral the equilibrium (12)-(13) needs with the "
            f"gains k_P = {gains.kp:g} N/m, k_I = {gains.ki:g} 1/s: up to {need:.4g} N s over k in "
            f"[{env.stiffness_min:g}, {env.stiffness_max:g}] N/m; clamped below it, the force would not settle at "
            f"f_d. Raise integral_limit above {need:.4g} N s, or use integral = 'in_contact'.",
        )


def _restored(problem: Problem, bounds: ProblemBounds, kept: Any) -> Design | None:
    """The design of a stored entry (:mod:`lyapforce.gains.stored`), its certificate and T
    verdict computed again; None unless both pass as they did when it was stored."""
    pb = bounds.plant
    env = problem.environment
    chk = check(kept.gains, pb, rho=kept.rho, stiffness=(env.stiffness_min, env.stiffness_max))
    if not chk.certified or chk.rho is None or float(chk.rho) != kept.rho:
        return None
    verdict = None
    if kept.sample_period in (SamplePeriodStatus.MET, SamplePeriodStatus.MET_KF_CAPPED):
        from lyapforce.analysis.stiffness import SamplePeriodConstraint

        verdict = SamplePeriodConstraint.from_problem(problem, pb, with_sensor=True).verdict(kept.gains)
        if not verdict.stable:
            return None
    elif kept.sample_period not in (SamplePeriodStatus.CONTINUOUS, SamplePeriodStatus.IGNORED):
        return None
    return Design(problem, bounds, kept.gains, GainSource.TUNED, chk, kept.rho, None, kept.sample_period,
                  verdict, None, kept.envelope_requirement, warned=tuple(m for _, m in kept.warned), stored=True)


def _design(problem: Problem, gains: Gains | Mapping[str, float] | None, bounds: ProblemBounds,
            sample_period: bool, solver: str) -> Design:
    """:func:`design` once the bounds are known (its steps 2–3)."""
    if not _WITHOUT_REQUIREMENT.get() and (
            problem.design.max_force is not None or problem.design.approach_speed is not None
            or problem.controller.approach_speed_limit is not None):
        # the set point's ramp speed is a requirement too (the controller moves x_d at it): alone,
        # it is checked, not designed for (tune says when it fails; export refuses it)
        return _design_for_envelope(problem, gains, bounds, sample_period, solver)
    chosen, source = _given_gains(problem, gains)
    completed: tuple[tuple[str, str], ...] = ()
    if chosen is None and source is GainSource.GIVEN:
        assert isinstance(gains, Mapping)
        base = design(problem, bounds=bounds, sample_period=sample_period, solver=solver, keep=False)
        chosen = replace(base.gains, **{k: float(v) for k, v in gains.items()})
        completed = tuple((name, str(base.source)) for name in GAIN_NAMES if name not in gains)
    pb = bounds.plant
    env = problem.environment
    stiffness = (env.stiffness_min, env.stiffness_max)
    T = float(problem.simulation.sample_period)
    constrained = T > 0 and sample_period
    constraint = None
    if constrained:
        # The loop at T includes the problem's [sensor] (filter, delay): a constraint too.
        from lyapforce.analysis.stiffness import SamplePeriodConstraint

        constraint = SamplePeriodConstraint.from_problem(problem, pb, with_sensor=True)

    if chosen is not None:
        chk = check(chosen, pb, rho=problem.design.rho, stiffness=stiffness)
        status, verdict = _status_without_design(T, sample_period)
        if constraint is not None:
            status, verdict = _given_verdict(constraint, chosen)
        rho = float(chk.rho) if chk.certified and chk.rho is not None else None
        return Design(problem, bounds, chosen, source, chk, rho, None, status, verdict, None,
                      completed_from=completed)

    if constraint is not None:
        from lyapforce.gains import sampled_design

        try:
            st = sampled_design.tune_sampled(
                pb, problem.limits, stiffness=stiffness, design=problem.design,
                constraint=constraint, solver=solver,
            )
        except InfeasibleError as exc:
            sensor = problem.sensor
            if sensor.cutoff_hz is None and sensor.delay_samples == 0:
                raise
            msg = str(exc)
            if exc.suggestion and msg.endswith(exc.suggestion):
                msg = msg[: -len(exc.suggestion)].rstrip()
            moves = [text for present, text in ((sensor.cutoff_hz is not None, "raise sensor.cutoff_hz"),
                                                 (sensor.delay_samples > 0, "lower sensor.delay_samples"))
                     if present]
            parts = [name for present, name in ((sensor.cutoff_hz is not None, "filter"),
                                                (sensor.delay_samples > 0, "delay")) if present]
            tries = " or ".join(moves)
            raise InfeasibleError(
                f"{msg} The loop includes the force sensor's {' and '.join(parts)}.",
                blocking=(*exc.blocking, *(m.split()[1] for m in moves)),
                suggestion=tries[0].upper() + tries[1:]
                + " (a slower or later force signal destabilises the loop); or "
                + exc.suggestion[0].lower() + exc.suggestion[1:],
            ) from None
        status = SamplePeriodStatus.MET if st.rounds == 1 else SamplePeriodStatus.MET_KF_CAPPED
        res = st.tune
        return Design(problem, bounds, res.gains, source, res.check, _tuned_rho(res), res, status,
                      st.verdict, st)
    from lyapforce.gains.synthesis import tune  # imported here: `lyapforce --help` does not need it

    res = tune(pb, problem.limits, stiffness=stiffness, design=problem.design, solver=solver)
    status, _ = _status_without_design(T, sample_period)
    return Design(problem, bounds, res.gains, source, res.check, _tuned_rho(res), res, status)


def _design_for_envelope(
    problem: Problem,
    gains: Gains | Mapping[str, float] | None,
    bounds: ProblemBounds,
    sample_period: bool,
    solver: str,
) -> Design:
    """The envelope requirement rule: tuned gains must meet ``design.max_force`` and
    ``design.approach_speed`` (:func:`lyapforce.gains.requirement.meet_requirement`), at the
    faster of ``design.approach_speed`` and the set point's ramp speed; given ones, and tuned
    ones when only the ramp speed is set, are checked
    (:func:`lyapforce.gains.requirement.check_requirement`: ``envelope_requirement.met``)."""
    from lyapforce.gains.requirement import check_requirement, meet_requirement

    # the designs without the requirement (the set point's ramp speed, part of it, stays in the
    # problem: only the approach depends on it, and the loop's description names it)
    plain = replace(problem, design=replace(problem.design, max_force=None, approach_speed=None))
    inner = _WITHOUT_REQUIREMENT.set(True)
    try:
        base = replace(design(plain, gains, bounds=bounds, sample_period=sample_period, solver=solver,
                              keep=False), problem=problem)  # kept once, with its requirement, by the caller
        asked = problem.design.max_force is not None or problem.design.approach_speed is not None
        if base.source is not GainSource.TUNED or not asked:
            return replace(base, envelope_requirement=check_requirement(problem, base.gains, base.plant))

        def redesign(limits: object) -> Design:
            d = design(replace(plain, limits=limits), bounds=bounds, sample_period=sample_period, keep=False,
                       solver=solver)
            return replace(d, problem=problem)

        d, req = meet_requirement(base, redesign)
    finally:
        _WITHOUT_REQUIREMENT.reset(inner)
    return replace(d, envelope_requirement=req)


def sample_period_verdict(problem: Problem, plant: PlantBounds, gains: Gains
                          ) -> tuple[SamplePeriodStatus, SampledVerdict | None]:
    """The sample-period rule for given gains (step 3 of :func:`design`), on its own.

    What :func:`design` finds for given gains at the problem's T, without the design's other
    steps (its envelope requirement runs simulations): ``lyapforce check`` states it beside
    the conditions (41)-(43), which are continuous-time. A scan, not a proof (see
    :attr:`~lyapforce.status.SamplePeriodStatus.MET`); about 0.1-0.3 s.

    Parameters
    ----------
    problem : Problem
        Gives T (``simulation.sample_period``), the ``[sensor]`` chain, the computation delay
        and the stiffness range.
    plant : PlantBounds
        λ_m, λ_M, kg (the bounds the gains are checked with).
    gains : Gains
        The gains.

    Returns
    -------
    (SamplePeriodStatus, SampledVerdict or None)
        ``continuous`` and None when T = 0; else ``met`` or ``violated`` with the scan's verdict.
    """
    if not float(problem.simulation.sample_period) > 0:
        return SamplePeriodStatus.CONTINUOUS, None
    from lyapforce.analysis.stiffness import SamplePeriodConstraint

    return _given_verdict(SamplePeriodConstraint.from_problem(problem, plant, with_sensor=True), gains)


def _given_verdict(constraint: Any, gains: Gains) -> tuple[SamplePeriodStatus, SampledVerdict]:
    """The status and verdict of given gains under a :class:`SamplePeriodConstraint`."""
    verdict = constraint.verdict(gains)
    return (SamplePeriodStatus.MET if verdict.stable else SamplePeriodStatus.VIOLATED), verdict


def _tuned_rho(res: TuneResult) -> float | None:
    """The design's ρ when its check certifies it (tune raises otherwise), else None."""
    return float(res.rho) if res.check.certified else None


def _status_without_design(T: float, sample_period: bool) -> tuple[SamplePeriodStatus, None]:
    """The status when T does not constrain: continuous time, or the rule switched off."""
    return (SamplePeriodStatus.CONTINUOUS if T <= 0 else SamplePeriodStatus.IGNORED), None


#: The gains a run uses, their certificate ρ and where they came from: the workflow's
#: :class:`lyapforce.gains.workflow.Design` (``gains``, ``rho``, ``certified``, ``source``, ``note``).
GainChoice = Design


# --------------------------------------------------------------------------- gains
def choose_gains(
    problem: Problem,
    gains: Gains | Mapping[str, float] | None = None,
    *,
    bounds: ProblemBounds | None = None,
    show_progress: bool | None = None,
) -> Design:
    """Pick the gains of a run and the certificate's ρ: :func:`lyapforce.gains.workflow.design`.

    A thin alias kept for existing callers, so that a simulation runs exactly the gains
    ``lyapforce tune`` prints (bounds, ``[gains]`` or tuning, and the sample-period rule all
    come from the one workflow).

    Parameters
    ----------
    problem : Problem
        The problem (plant bounds, limits, design, stiffness range, sample period).
    gains : Gains or mapping of str to float, optional
        Gains (or some of them) to use instead of the problem's.
    bounds : ProblemBounds, optional
        Bounds already obtained (:func:`lyapforce.gains.workflow.problem_bounds`).
    show_progress : bool, optional
        Progress bar of the bounds computation.

    Returns
    -------
    Design
    """
    return design(problem, gains, bounds=bounds, show_progress=show_progress)
