r"""The envelope of a gain set: which surfaces it can touch and how fast it can approach them.

The paper's conditions (41)–(43) do not involve the stiffness ``k``: in continuous time they
certify every ``k > 0``. The digital loop with a force filter and a delay is stable only up
to some stiffness, and the printed law (16) integrates ``f_d - f`` in free space, so it hits
the surface with a wound-up integral. This module gathers, for one gain set and one loop, the
answers computed by :mod:`lyapforce.analysis.stiffness` (``k_max_continuous``,
``k_max_sampled``) and :mod:`lyapforce.simulation.approach` (``approach_speed_max``, the
confirmation runs and the impact map) into one :class:`Envelope`, designing the gains with
:func:`lyapforce.gains.workflow.design` when none are given:

``k_max_continuous``
    The largest stiffness for which the linearised continuous loop (27) is stable for every
    isotropic inertia ``B = βI``, ``β ∈ [λ_m, λ_M]``. The normal channel is
    ``β s³ + k_D s² + (k_P + k'_F k) s + k_I k`` (:func:`lyapforce.analysis.linear.hurwitz_margin`);
    its Routh condition ``k_D (k_P + k'_F k) > β k_I k`` is affine in ``k``:

    .. math::

        k\,(β k_I - k'_F k_D) < k_D k_P .

    So the loop is stable at every ``k > 0`` iff ``k'_F k_D >= λ_M k_I`` (gains certified by
    (41)–(43) always are: they need ``k_I/k'_F < ρ < k_D/λ_M``), and otherwise up to
    ``k_D k_P / (λ_M k_I - k'_F k_D)`` (worst at ``β = λ_M``; the tangential channels
    ``β s² + k_D s + k_P`` do not involve ``k``).
``k_max_sampled``
    The same for the digital loop at the controller's period T with the sensor's filter and
    delay (:func:`lyapforce.analysis.sampled.sampled_verdict`, the exact ZOH discretisation), by
    a geometric scan of ratio 2^(1/16) and bisection on ``k`` of the largest spectral radius
    over a grid of ``β``. The loop is unstable in bands (the contact resonance aliases past
    the Nyquist frequency, stable stretches between), so this is the *first* loss on the
    scan; the narrow band just below ``β(π/T)²`` is checked explicitly, and a band narrower
    than the ratio elsewhere can be missed.
``approach_speed_max``
    The largest speed of the position set point towards the surface for which, after the
    impact, the arm never loses contact and the normal force never exceeds
    ``design.max_force``, worst case over ``k ∈ [k_min, k_max]`` and ``β ∈ [λ_m, λ_M]`` (a
    3 × 3 grid), for the problem's integral variant. It is computed from the *exact response
    of the linearised normal loop*: the point mass ``β`` along ``n`` (gravity compensated,
    ``B = βI`` frozen), driven by the digital law at T (exact ZOH, sensor filter and delay,
    the variant's integral, the speed-limited set point), from rest at
    ``simulation.start_offset`` in free space, through the exact impact instant (the free
    flight within a sample is a parabola), with the integral accumulated in free space, then
    on the linear spring ``f = k y``. Peak force and contact are read at the samples; a loss
    of contact is the first sample with penetration < 0. It is confirmed by nonlinear
    simulations (:func:`lyapforce.simulation.simulate.simulate`, point model of mass ``β``, unilateral
    contact, RK4) just below and just above the value.

Scope: everything here is for a frozen, isotropic ``B = βI`` and a frozen ``k`` (the
linearised loop), not a certificate for the arm's inertia set (see :mod:`lyapforce.analysis.polytopic`).
In contact every integral variant is the law (16): the steady state (12)–(13) and the paper's
theorem are unchanged; the variants differ in free space only.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

from lyapforce.analysis.closedloop import inertia_range, stiffness_range
from lyapforce.analysis.digital_loop import DigitalLoop
from lyapforce.analysis.stiffness import (
    STIFFNESS_RANGE,
    SampledStiffnessLimit,
    k_max_continuous,
    k_max_sampled,
)
from lyapforce.runtime.numfmt import fmt
from lyapforce.simulation.approach import (
    SPEED_RANGE,
    ApproachAtSpeed,
    ApproachCheck,
    ApproachLimit,
    ImpactMap,
    approach_at_speed,
    approach_task,
    confirm_approach,
    envelope_approach,
    impact_map,
)
from lyapforce.spec import ControllerSpec, Gains, IntegralVariant, Problem, SensorSpec, to_dict
from lyapforce.status import EnvelopeStatus

__all__ = [
    "envelope_scope",
    "Envelope",
    "envelope",
    "EnvelopePlan",
    "envelope_plan",
]


# --------------------------------------------------------------------------- the envelope
@dataclass(frozen=True, eq=False)
class Envelope:
    """The envelope of one gain set and loop (module docstring).

    Attributes
    ----------
    gains : Gains
        The gains analysed.
    lambda_min, lambda_max : float
        Inertia bounds, kg.
    stiffness_range : (float, float)
        The problem's ``[k_min, k_max]``, N/m.
    sample_period : float
        T, s (0: continuous).
    sensor : SensorSpec
        Filter and delay of the loop.
    controller : ControllerSpec
        Integral variant and approach-speed limit.
    k_max_continuous : float or None
        N/m; None: stable at every k > 0.
    k_max_sampled : SampledStiffnessLimit
        The digital loop's limit.
    approach : ApproachLimit
        The approach-speed limit.
    checks : tuple of ApproachCheck
        Nonlinear simulations below and above the approach limit.
    impact : ImpactMap or None
        The figure's data.
    integral_at_equilibrium : float
        Largest ``|I_∞| = k_P |n^T(x_∞ - x_d)| / k_I`` over ``[k_min, k_max]``, N s: a clamp
        below it stops the loop short of (12)–(13).
    notes : tuple of str
        Scope and anything amiss.
    requirement : EnvelopeRequirement or None
        Whether the gains meet ``design.max_force`` / ``design.approach_speed`` (from the
        design, when the problem sets them).
    comparison : ApproachLimit or None
        The same approach with the integral as printed in (16) (``always``), the comparison
        case, when the problem's controller uses another variant (None otherwise).
    comparison_at : ApproachAtSpeed or None
        The comparison case's peak force and contact losses at the problem's set-point speed
        (``controller.approach_speed_limit``; the slowest speed scanned when none is set).
    approach_at : ApproachAtSpeed or None
        The same runs with the problem's own integral variant, beside the comparison.
    """

    gains: Gains
    lambda_min: float
    lambda_max: float
    stiffness_range: tuple[float, float]
    sample_period: float
    sensor: SensorSpec
    controller: ControllerSpec
    k_max_continuous: float | None
    k_max_sampled: SampledStiffnessLimit
    approach: ApproachLimit
    checks: tuple[ApproachCheck, ...]
    impact: ImpactMap | None
    integral_at_equilibrium: float
    notes: tuple[str, ...] = field(default_factory=tuple)
    requirement: Any = None
    comparison: ApproachLimit | None = None
    comparison_at: ApproachAtSpeed | None = None
    approach_at: ApproachAtSpeed | None = None

    def summary(self, *, plain: bool = True) -> str:
        """One line: "stable on surfaces up to … N/m at T = … ms with a … Hz filter; …".

        ``plain``: the command line's number style; False: the reports' (the one formatter,
        :func:`lyapforce.runtime.numfmt.fmt`, so a report never prints ``3.58e+07`` beside
        ``3.581 × 10⁷``).
        """
        def g(v: float) -> str:
            return fmt(v, 3, plain=plain)

        ks = self.k_max_sampled
        if self.sample_period <= 0:
            kc = self.k_max_continuous
            stab = ("stable on surfaces of every stiffness (continuous time)" if kc is None
                    else f"stable on surfaces up to {g(kc)} N/m (continuous time)")
        elif ks.status is EnvelopeStatus.UNSTABLE:
            stab = f"unstable on every surface at T = {self.sample_period * 1e3:g} ms"
        else:
            top = (f"up to {g(ks.k_max)} N/m" if ks.k_max is not None
                   else f"beyond {STIFFNESS_RANGE[1]:.0e} N/m")
            stab = f"stable on surfaces {top} at T = {self.sample_period * 1e3:g} ms"
            loop = self.loop  # the same words as DigitalLoop.describe, the loop of every figure
            stab += " with " + loop.sensor_words()
            if loop.delay:
                stab += " and a 1-sample computation delay"
        a = self.approach
        if a.unstable_loop is not None:
            app = f"no approach: {a.failure}"
        elif a.status is EnvelopeStatus.FAILS_SLOWEST:
            app = (f"no bounce-free approach down to {SPEED_RANGE[0]:g} m/s "
                   f"({a.integral} integral: {a.failure})")
        elif a.status is EnvelopeStatus.ABOVE_RANGE:
            app = (f"bounce-free approach on the whole scan of set-point speeds, up to "
                   f"{g(a.speed_max)} m/s{self._impact_text(plain)}")
        else:
            app = (f"bounce-free approach on a scan of set-point speeds up to {g(a.speed_max)} "
                   f"m/s{self._impact_text(plain)}")
        return f"{stab}; {app}"

    def comparison_text(self, *, plain: bool = True) -> str | None:
        """The comparison case in one line: the approach with the integral as printed (16)."""
        c = self.comparison
        if c is None:
            return None
        at, own = self.comparison_at, self.approach_at
        peaks = "" if at is None else (
            f"; at {'the set point' if self.controller.approach_speed_limit else 'the slowest scanned'} "
            f"speed {fmt(at.speed, 3, plain=plain)} m/s: peak force {fmt(at.peak_force, 4, plain=plain)} N, "
            f"{at.lost_contact} of {at.runs} (β, k) runs lose contact"
            + ("" if own is None else
               f" ({self.controller.integral} integral: {fmt(own.peak_force, 4, plain=plain)} N, "
               f"{own.lost_contact} of {own.runs})"))
        if c.speed_max is None:
            return (f"with the integral as printed in (16) (always): no bounce-free approach down "
                    f"to {SPEED_RANGE[0]:g} m/s ({c.failure})"
                    + ("" if c.peak_force is None else
                       f"; peak force {fmt(c.peak_force, 4, plain=plain)} N") + peaks)
        return (f"with the integral as printed in (16) (always): bounce-free on a scan of "
                f"set-point speeds up to {fmt(c.speed_max, 3, plain=plain)} m/s"
                + ("" if c.peak_force is None else f", peak force {fmt(c.peak_force, 4, plain=plain)} N")
                + peaks)

    def _impact_text(self, plain: bool = True) -> str:
        a = self.approach
        vi = ("" if a.impact_speed is None else
              f", impact at {fmt(a.impact_speed, 3, plain=plain)} m/s")
        return f" (set point from {fmt(a.start_offset * 1e3, 3, plain=plain)} mm off the surface{vi})"

    def approach_scope(self) -> str:
        """What ``approach_speed_max`` is: the set-point speed from the start offset."""
        a = self.approach
        if a.impact_speed is None:
            vi = ""
        elif a.speed_max is not None and abs(a.impact_speed - a.speed_max) <= 1e-3 * a.speed_max:
            # the arm has caught up with the set point before the surface: the two speeds agree
            vi = (f"; at that speed the arm has caught up with the set point before the surface and "
                  f"hits it at the same speed, {a.impact_speed:.4g} m/s")
        else:
            vi = f"; at that speed the arm hits the surface at up to {a.impact_speed:.4g} m/s"
        return (f"speed of the position set point moving into the surface from rest "
                f"{a.start_offset * 1e3:.4g} mm off it (simulation.start_offset), which the impact "
                f"speed may differ from{vi}; worst case over k in [k_min, k_max] and β in [λ_m, λ_M], "
                f"{a.integral} integral")

    def k_max_sampled_scope(self) -> str:
        """What loop ``k_max_sampled`` covers: ZOH at T, the force filter and delay given."""
        if self.sample_period <= 0:
            return "continuous-time controller: no digital loop"
        lo, hi = self.k_max_sampled.k_range
        return (f"{self.loop.describe()[:-1]}; isotropic β in [λ_m, λ_M]; k scanned over "
                f"[{lo:.4g}, {hi:.4g}] N/m (first loss on the scan)")

    @property
    def loop(self) -> DigitalLoop:
        """The digital loop of every digital figure of this envelope."""
        return DigitalLoop(self.sample_period, self.sensor, self.controller.computation_delay,
                           self.controller.integral, self.controller)

    @property
    def scope(self) -> Any:
        """What the envelope covers (:func:`envelope_scope` at its sample period)."""
        return envelope_scope(self.sample_period)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form: the three numbers first, then the details (``scope``: the one scope
        object of every ``--json`` and ``report.json``)."""
        return {
            "k_max_continuous": self.k_max_continuous,
            "k_max_sampled": self.k_max_sampled.k_max,
            "approach_speed_max": self.approach.speed_max,
            "summary": self.summary(),
            # the one scope object, plus the stiffness ranges actually scanned: the approach over
            # the problem's [k_min, k_max], k_max_sampled over its own (wider) scan range
            "scope": {**self.scope.document(),
                      "k_scanned": {"approach": list(self.stiffness_range),
                                    "k_max_sampled": list(self.k_max_sampled.k_range)}},
            "gains": to_dict(self.gains),
            "lambda_min": self.lambda_min,
            "lambda_max": self.lambda_max,
            "stiffness_range": list(self.stiffness_range),
            "sample_period": self.sample_period,
            "sensor": to_dict(self.sensor),
            "controller": to_dict(self.controller),
            "k_max_sampled_detail": {**to_dict(self.k_max_sampled),
                                     "status": self.k_max_sampled.status.value,
                                     "scope": self.k_max_sampled_scope(),
                                     "k_scanned": list(self.k_max_sampled.k_range)},
            "digital_loop": None if self.sample_period <= 0 else self.loop.document(),
            "comparison": None if self.comparison is None else {
                "integral": "always", "approach_speed_max": self.comparison.speed_max,
                "peak_force": self.comparison.peak_force,
                "at_speed": None if self.comparison_at is None else to_dict(self.comparison_at),
                "own_at_speed": None if self.approach_at is None else to_dict(self.approach_at),
                "text": self.comparison_text()},
            "approach": {**to_dict(self.approach), "status": self.approach.status.value,
                         "scope": self.approach_scope(),
                         "method": "exact response of the linearised normal loop (point mass "
                         "β along n, digital law at T, exact ZOH, sensor filter and delay) from "
                         "rest in free space through the impact, with the integral "
                         "accumulated in free space"},
            "checks": [to_dict(c) for c in self.checks],
            "integral_at_equilibrium": self.integral_at_equilibrium,
            "impact_map": None if self.impact is None else self.impact.to_dict(),
            "notes": list(self.notes),
            "requirement": None if self.requirement is None else {
                "met": self.requirement.met, "max_force": self.requirement.max_force,
                "approach_speed": self.requirement.approach_speed,
                "tries": self.requirement.tries,
                "changed_limits": list(self.requirement.changed_limits)},
        }


def envelope(
    problem: Problem,
    gains: Gains | dict[str, float] | None = None,
    *,
    design: Any = None,
    confirm: bool = True,
    figure: bool = True,
) -> Envelope:
    """The envelope of a problem's gains (given, ``[gains]`` or tuned: the one workflow).

    The parts of :func:`envelope_plan` computed one after another; the main job runs the same
    parts side by side (:mod:`lyapforce.job`), with the same result.

    Parameters
    ----------
    problem : Problem
        Bounds (or robot and workspace), stiffness range, task, T, ``[sensor]``,
        ``[controller]`` and ``design.max_force``.
    gains : Gains or mapping, optional
        Gains (or some of them) instead of the problem's; see
        :func:`lyapforce.gains.workflow.design`.
    design : Design, optional
        A design already made for this problem (its bounds and gains are used).
    confirm : bool
        Run the nonlinear simulations either side of the approach limit.
    figure : bool
        Compute the peak-force map of the figure.

    Returns
    -------
    Envelope
    """
    plan = envelope_plan(problem, gains, design=design, confirm=confirm, figure=figure)
    return plan.assemble([part() for _, part in plan.parts])


@dataclass(frozen=True, eq=False)
class EnvelopePlan:
    """The envelope of one design as parts that do not depend on each other.

    Each part is a function of no arguments (it holds the problem, gains and bounds); the
    results, in the order of :attr:`parts`, go to :meth:`assemble`. The stiffness part is
    ``k_max_sampled`` and the impact map (which is drawn up to that limit), the approach part
    the approach-speed limit of the problem's integral variant and its nonlinear confirmation,
    the comparison part the same limit for the paper's integral as printed with both
    variants' runs at the problem's set-point speed (three Nones when the problem's variant is
    the printed one).

    Attributes
    ----------
    parts : tuple of (str, callable)
        ``("stiffness", ...)``, ``("approach", ...)``, ``("comparison", ...)``: name and work.
    """

    parts: tuple[tuple[str, Any], ...]
    _finish: Any = field(repr=False)

    def assemble(self, results: list[Any]) -> Envelope:
        """The :class:`Envelope` from the parts' results, given in the order of :attr:`parts`.

        Parameters
        ----------
        results : list
            What each part returned.

        Returns
        -------
        Envelope
        """
        if len(results) != len(self.parts):
            raise ValueError(f"{len(self.parts)} results expected, got {len(results)}")
        return self._finish(*results)


def envelope_plan(
    problem: Problem,
    gains: Gains | dict[str, float] | None = None,
    *,
    design: Any = None,
    confirm: bool = True,
    figure: bool = True,
) -> EnvelopePlan:
    """The parts of :func:`envelope` (same parameters), to run one after another or side by side.

    Parameters
    ----------
    problem : Problem
        As :func:`envelope`.
    gains : Gains or mapping, optional
        As :func:`envelope`.
    design : Design, optional
        As :func:`envelope`.
    confirm : bool
        As :func:`envelope`.
    figure : bool
        As :func:`envelope`.

    Returns
    -------
    EnvelopePlan
    """
    from lyapforce.gains.workflow import design as make_design

    d = design if design is not None else make_design(problem, gains)
    g = d.gains
    pb = d.plant
    lam_min, lam_max, assumed = inertia_range(pb)
    krange = tuple(stiffness_range(problem.environment))
    T = float(problem.simulation.sample_period)
    cs = problem.controller
    run = approach_task(problem)

    def stiffness_part() -> tuple[SampledStiffnessLimit, ImpactMap | None]:
        loop = DigitalLoop.from_problem(problem) if T > 0 else None
        ks = k_max_sampled(g, pb, T, loop=loop)
        imap = None
        if figure:
            imap = impact_map(g, lam_max, task=replace(run, settle=min(run.settle, 2.0)),
                              k_stable=ks.k_max)
        return ks, imap

    def approach_part() -> tuple[ApproachLimit, tuple[ApproachCheck, ...]]:
        approach = envelope_approach(problem, g, pb)  # the requirement is judged on the same object
        checks = confirm_approach(problem, g, approach) if confirm and T > 0 else ()
        return approach, tuple(checks)

    def comparison_part() -> tuple[ApproachLimit | None, ApproachAtSpeed | None, ApproachAtSpeed | None]:
        if cs.integral == IntegralVariant.ALWAYS:
            return None, None, None
        # the paper's integral as printed, the comparison case
        printed = replace(problem, controller=replace(cs, integral="always", integral_limit=None))
        comparison = envelope_approach(printed, g, pb)
        # its bounce and peaks at the speed the problem's set point moves (or the slowest scanned)
        v_at = cs.approach_speed_limit or SPEED_RANGE[0]
        comparison_at = approach_at_speed(g, pb, krange, v_at, task=approach_task(printed))
        approach_at = approach_at_speed(g, pb, krange, v_at, task=approach_task(problem))
        return comparison, comparison_at, approach_at

    def finish(stiff: tuple, appr: tuple, compared: tuple) -> Envelope:
        ks, imap = stiff
        approach, checks = appr
        comparison, comparison_at, approach_at = compared
        notes = ["Scope: the linearised loop with frozen isotropic B = βI, β in [λ_m, λ_M], and "
                 "frozen k; not a certificate for the arm's inertia set."]
        if assumed:
            notes.append("λ_m was not given: a fraction of λ_M stands in for it.")
        notes.append("Controller: " + cs.free_space_note(float(problem.task.force)))
        kc = k_max_continuous(g, pb)
        if T <= 0:
            notes.append(f"continuous-time controller: the approach is analysed with a "
                         f"{run.T * 1e3:g} ms digital loop standing in for it, and not confirmed by "
                         "nonlinear simulation.")
        if problem.design.max_force is None:
            notes.append("design.max_force is not set: only a loss of contact limits the approach.")
        f_dn, depth = run.f_dn, run.setpoint_depth
        i_eq = max(abs(g.kp * (f_dn / k - depth) / g.ki) for k in krange)
        if cs.integral == IntegralVariant.CLAMPED and cs.integral_limit is not None and cs.integral_limit <= i_eq:
            notes.append(
                f"controller.integral_limit = {cs.integral_limit:g} N s is below the integral the "
                f"equilibrium (12)-(13) needs ({i_eq:.4g} N s): the clamp stops the loop short of f_d."
            )
        if ks.status is EnvelopeStatus.BOUNDED and ks.k_max is not None and ks.k_max < krange[1]:
            if ks.k_max < krange[0]:
                notes.append(f"the digital loop is unstable from below the problem's softest surface: "
                             f"stability is first lost at k = {ks.k_max:.4g} N/m < k_min = "
                             f"{krange[0]:g} N/m (first loss on the scan).")
            else:
                notes.append(f"the digital loop loses stability inside the problem's stiffness range: "
                             f"first loss at k = {ks.k_max:.4g} N/m, within [{krange[0]:g}, "
                             f"{krange[1]:g}] N/m (first loss on the scan; it may be stable again "
                             f"above).")
        if checks and not all(c.agrees for c in checks):
            notes.append("a nonlinear simulation disagrees with the linearised approach limit "
                         "(see checks).")
        return Envelope(g, lam_min, lam_max, krange, T, problem.sensor, cs, kc, ks, approach, checks,
                        imap, float(i_eq), tuple(notes), getattr(d, "envelope_requirement", None),
                        comparison, comparison_at, approach_at)

    return EnvelopePlan(parts=(("stiffness", stiffness_part), ("approach", approach_part),
                               ("comparison", comparison_part)), _finish=finish)



def envelope_scope(sample_period: float) -> Any:
    """What an envelope at controller period ``sample_period`` covers.

    :data:`lyapforce.status.ENVELOPE_ISOTROPIC` (the linearised loop, frozen isotropic
    B = βI over [λ_m, λ_M] and frozen k), in continuous time when ``sample_period`` is 0.

    Parameters
    ----------
    sample_period : float
        T, s (0: continuous time).

    Returns
    -------
    Scope
    """
    import dataclasses

    from lyapforce.status import ENVELOPE_ISOTROPIC, TimeModel

    if sample_period > 0:
        return ENVELOPE_ISOTROPIC
    return dataclasses.replace(ENVELOPE_ISOTROPIC, time=TimeModel.CONTINUOUS)

