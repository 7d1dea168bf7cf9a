"""The envelope requirement rule: ``design.max_force`` and ``design.approach_speed``.

Tuned gains must approach the surface within these (:func:`meet_requirement`, an
accept/reject test with narrowed k_D/k_I limits); given gains are checked
(:func:`check_requirement`). :func:`lyapforce.gains.workflow.design` applies the rule.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from lyapforce.simulation.approach import ApproachLimit, envelope_approach
from lyapforce.spec import Gains, IntegralVariant, PlantBounds, Problem
from lyapforce.status import EnvelopeStatus

__all__ = [
    "EnvelopeRequirement",
    "requirement_speed",
    "requirement_speed_source",
    "check_requirement",
    "meet_requirement",
]


# --------------------------------------------------------------------------- design requirement
@dataclass(frozen=True)
class EnvelopeRequirement:
    """Whether a design meets ``design.max_force`` / ``design.approach_speed``.

    Attributes
    ----------
    met : bool
        The envelope's approach limit (:func:`envelope_approach`, a scan of set-point speeds) is
        at or above the required speed: every *scanned* speed up to it approaches without a loss
        of contact and with peak force <= ``max_force`` (worst case over the (β, k) grid).
    max_force : float or None
        N.
    approach_speed : float or None
        Required set-point speed, m/s (``design.approach_speed``, else
        ``controller.approach_speed_limit``; None: any bounce-free speed will do).
    approach : ApproachLimit
        The approach analysis of the design's gains.
    tries : int
        Designs evaluated (1: the first design met it).
    changed_limits : tuple of str
        The gain limits narrowed to meet it (e.g. ``"limits.kd.min = 250"``).
    """

    met: bool
    max_force: float | None
    approach_speed: float | None
    approach: ApproachLimit
    tries: int
    changed_limits: tuple[str, ...] = ()


def requirement_speed(problem: Problem) -> float | None:
    """The approach speed a problem requires: the faster of ``design.approach_speed`` and the
    set point's ramp speed ``controller.approach_speed_limit``, those that are set.

    The controller moves its set point at ``controller.approach_speed_limit`` (the exported law
    does too), so a design must approach without a bounce at that speed whatever
    ``design.approach_speed`` asks; a faster ``design.approach_speed`` asks for margin.

    Parameters
    ----------
    problem : Problem
        The problem.

    Returns
    -------
    float or None
        m/s; None when neither is set.
    """
    speeds = [v for v in (problem.design.approach_speed, problem.controller.approach_speed_limit) if v is not None]
    return max(speeds) if speeds else None


def requirement_speed_source(problem: Problem) -> str | None:
    """Which field :func:`requirement_speed` comes from: ``"design.approach_speed"`` or
    ``"controller.approach_speed_limit"`` (the set point's ramp; the ramp when they are equal).

    Parameters
    ----------
    problem : Problem
        The problem.

    Returns
    -------
    str or None
        None when neither is set.
    """
    v = requirement_speed(problem)
    if v is None:
        return None
    return ("controller.approach_speed_limit" if problem.controller.approach_speed_limit == v
            else "design.approach_speed")


def _approach_of(problem: Problem, gains: Gains, plant: PlantBounds) -> ApproachLimit:
    """The envelope's own approach analysis (:func:`envelope_approach`): one answer for both."""
    return envelope_approach(problem, gains, plant)


def _meets(a: ApproachLimit, v_req: float | None) -> bool:
    if a.speed_max is None:
        return False
    # a design that passes the whole scan meets speeds up to the scan's top only (speed_max is
    # then the fastest speed scanned): nothing faster was run
    return v_req is None or a.speed_max >= v_req


def check_requirement(problem: Problem, gains: Gains, plant: PlantBounds) -> EnvelopeRequirement:
    """:class:`EnvelopeRequirement` of given gains (nothing is re-designed).

    Parameters
    ----------
    problem : Problem
        Its ``design.max_force``, ``design.approach_speed``, sensor, controller, T.
    gains : Gains
        The gains.
    plant : PlantBounds
        λ_m, λ_M, kg.

    Returns
    -------
    EnvelopeRequirement
    """
    a = _approach_of(problem, gains, plant)
    v = requirement_speed(problem)
    return EnvelopeRequirement(_meets(a, v), problem.design.max_force, v, a, 1)


def meet_requirement(first: Any, redesign: Any) -> tuple[Any, EnvelopeRequirement]:
    """Tuned gains meeting ``design.max_force`` / ``design.approach_speed``, or which limit blocks.

    The approach is not convex in the gains, so it is an accept/reject test on tune's designs
    (as the sample period is): when the first design fails it, the design is repeated with
    more damping (``limits.kd.min`` raised to a half, then all, of ``limits.kd.max``: damping
    stops the bounce) and less integral action (``limits.ki.max`` scaled by 0.3 and 0.1: less
    wind-up in free space), and the first design that meets it is returned.

    Parameters
    ----------
    first : Design
        The workflow's design for the problem (tuned).
    redesign : callable
        ``redesign(limits) -> Design``: the workflow's design with other gain limits.

    Returns
    -------
    (Design, EnvelopeRequirement)

    Raises
    ------
    InfeasibleError
        When no candidate meets it, naming ``design.max_force``, ``design.approach_speed`` and
        the gain limits that would have to move.
    """
    from lyapforce.errors import InfeasibleError
    from lyapforce.spec import Range

    problem = first.problem
    v_req = requirement_speed(problem)
    req = check_requirement(problem, first.gains, first.plant)
    if req.met:
        return first, req
    lim = problem.limits
    best = (req.approach.speed_max or 0.0, first, req)
    tries = 1
    for kd_frac in (0.5, 1.0):
        for ki_scale in (1.0, 0.3, 0.1):
            kd_lo = max(lim.kd.lo, kd_frac * lim.kd.hi)
            ki_hi = max(lim.ki.lo, ki_scale * lim.ki.hi)
            limits = replace(lim, kd=Range(kd_lo, lim.kd.hi, "limits.kd"),
                             ki=Range(lim.ki.lo, ki_hi, "limits.ki"))
            try:
                d = redesign(limits)
            except InfeasibleError:
                continue
            tries += 1
            r = check_requirement(problem, d.gains, d.plant)
            changed = (f"limits.kd.min = {kd_lo:g}",) + (
                (f"limits.ki.max = {ki_hi:g}",) if ki_hi < lim.ki.hi else ())
            r = replace(r, tries=tries, changed_limits=changed)
            if r.met:
                return d, r
            if (r.approach.speed_max or 0.0) > best[0]:
                best = (r.approach.speed_max or 0.0, d, r)
    a = best[2].approach
    got = ("no bounce-free approach at all" if a.speed_max is None
           else f"at most {a.speed_max:.3g} m/s")
    if a.status is EnvelopeStatus.ABOVE_RANGE:
        why = (f"bounce-free at every speed scanned, up to {a.speed_max:.3g} m/s, the fastest the "
               "envelope scans; faster approaches are not analysed")
    else:
        why = f"best found: {got}; above it: {a.failure}"
    want = "a bounce-free approach" if v_req is None else f"an approach at {v_req:g} m/s"
    mf = problem.design.max_force
    raise InfeasibleError(
        f"no certified gains within the limits give {want}"
        + (f" with a peak force <= design.max_force = {mf:g} N" if mf is not None else "")
        + f" ({problem.controller.integral} integral; {why}).",
        blocking=("design.max_force", "design.approach_speed", "controller.approach_speed_limit",
                  "limits.kd.max", "limits.ki.min", "controller.integral"),
        suggestion=_requirement_hint(problem),
    )


def _requirement_hint(problem: Problem) -> str:
    """What to try, naming only settings that exist and are not already at the advised value."""
    tries = []
    if requirement_speed_source(problem) == "controller.approach_speed_limit":
        tries.append("lower controller.approach_speed_limit (the set point's ramp speed)")
    elif problem.design.approach_speed is not None:
        tries.append("lower design.approach_speed")
    if problem.design.max_force is not None:
        tries.append("raise design.max_force")
    tries.append("raise limits.kd.max")
    if problem.controller.integral == IntegralVariant.ALWAYS:
        tries.append("use controller.integral = 'in_contact' or 'clamped' (no wind-up in free "
                     "space)")
    text = ", ".join(tries[:-1]) + (", or " if len(tries) > 1 else "") + tries[-1]
    return text[0].upper() + text[1:] + "."
