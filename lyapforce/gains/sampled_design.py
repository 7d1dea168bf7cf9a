"""Gains tuned with the sampled-data loop at T as a constraint.

:func:`tune_sampled` runs :func:`lyapforce.gains.synthesis.tune` and re-checks the result with
:class:`lyapforce.analysis.stiffness.SamplePeriodConstraint`, narrowing k_F when the loop at T
is unstable, or k_D when k_F cannot help, for at most :data:`SAMPLED_TUNE_MAX_ROUNDS` rounds.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from lyapforce.analysis.closedloop import StiffnessLike
from lyapforce.analysis.sampled import SampledVerdict
from lyapforce.analysis.stiffness import SamplePeriodConstraint
from lyapforce.spec import PlantBounds

__all__ = [
    "SAMPLED_TUNE_MAX_ROUNDS",
    "SampledTuneResult",
    "tune_sampled",
]


#: How many times :func:`tune_sampled` solves (lowering ``limits.kf.max``, then ``limits.kd.max``).
SAMPLED_TUNE_MAX_ROUNDS = 6


@dataclass(frozen=True)
class SampledTuneResult:
    """A design that is certified by (41)-(43) *and* stable as a sampled-data loop at T.

    Attributes
    ----------
    tune : TuneResult
        The final design of :func:`lyapforce.gains.synthesis.tune`.
    verdict : SampledVerdict
        The sampled-data verdict of its gains at T.
    rounds : int
        Number of ``tune`` solves (1 when the first design already met the constraint).
    kf_max_used : float
        The upper limit on k_F of the final solve (the user's ``limits.kf.max`` or lower).
    lowered : tuple of (str, float)
        Every gain ceiling the final solve lowered below the user's, as ``(gain, ceiling)``
        with gain ``"kf"``, ``"kd"`` or ``"ki"`` (empty when the first design met T).
    """

    tune: Any
    verdict: SampledVerdict
    rounds: int
    kf_max_used: float
    lowered: tuple[tuple[str, float], ...] = ()


def tune_sampled(
    bounds: PlantBounds,
    limits: Any,
    *,
    stiffness: StiffnessLike,
    design: Any = None,
    constraint: SamplePeriodConstraint,
    solver: str = "CLARABEL",
) -> SampledTuneResult:
    """:func:`lyapforce.gains.synthesis.tune` with the sample period T as a constraint.

    The sampled-data condition (spectral radius < 1 of the ZOH loop at T) is not convex in
    the gains, so it cannot enter tune's SDPs. It is applied as an accept/reject test: when
    the tuned gains fail it, ``limits.kf.max`` is lowered to the largest k_F that passes with
    the other gains fixed (:meth:`SamplePeriodConstraint.largest_kf`; k_F is the gain that
    sets T_max) and tune is solved again, at most :data:`SAMPLED_TUNE_MAX_ROUNDS` times. When
    k_F cannot help (it is at ``limits.kf.min``, or even k_F = 0 fails), ``limits.kd.max`` is
    lowered to the largest k_D that passes (:meth:`SamplePeriodConstraint.largest_kd`: a slow
    controller or a light inertia limits the damping itself) and tune is solved again.

    Parameters
    ----------
    bounds : PlantBounds
        λ_m, λ_M, Φ.
    limits : GainLimits
        The user's gain limits.
    stiffness : Environment, (float, float) or float
        The stiffness range, N/m.
    design : DesignSpec, optional
        Robustness requirement and optional fixed ρ.
    constraint : SamplePeriodConstraint
        T, the delay model and the vertices checked.
    solver : str
        ``"CLARABEL"`` or ``"SCS"``.

    Returns
    -------
    SampledTuneResult

    Raises
    ------
    InfeasibleError
        When no k_F within the limits meets the constraint.
    """
    from dataclasses import replace

    from lyapforce.errors import InfeasibleError
    from lyapforce.gains.synthesis import tune
    from lyapforce.spec import Gains, Range

    lim = limits

    def lowered_for_damping() -> bool:  # k_D's or k_I's ceiling already lowered for the loop at T
        return lim.kd.hi < limits.kd.hi or lim.ki.hi < limits.ki.hi

    for rounds in range(1, SAMPLED_TUNE_MAX_ROUNDS + 1):
        try:
            res = tune(bounds, lim, stiffness=stiffness, design=design, solver=solver)
        except InfeasibleError:
            if not lowered_for_damping():
                raise
            # (41)-(43) need more damping (or a faster integral) than the digital loop at T allows
            raise InfeasibleError(
                f"no certified gains within the limits keep the sampled-data loop stable at "
                f"T = {constraint.sample_period:g} s: the loop at T needs k_D <= {lim.kd.hi:.4g} N·s/m "
                f"and k_I <= {lim.ki.hi:.4g} 1/s (the damping of the lightest inertia, k_D T / λ_m, "
                "is too large for the sample period), and within those no gains meet (41)-(43).",
                blocking=("simulation.sample_period", "limits.kd.max"),
                suggestion="Lower simulation.sample_period (a faster controller).",
            ) from None
        verdict = constraint.verdict(res.gains)
        if verdict.stable:
            lowered = tuple((g, getattr(lim, g).hi) for g in ("kf", "kd", "ki")
                            if getattr(lim, g).hi < getattr(limits, g).hi)
            return SampledTuneResult(res, verdict, rounds, lim.kf.hi, lowered)
        if rounds == SAMPLED_TUNE_MAX_ROUNDS:
            break
        kf = constraint.largest_kf(res.gains)
        if kf is not None and kf >= lim.kf.lo and kf < res.gains.kf:
            # Lower the k_F ceiling just below the largest passing value and design again.
            lim = replace(lim, kf=Range(lim.kf.lo, max(lim.kf.lo, 0.99 * kf), "limits.kf"))
            continue
        # k_F cannot help (already at its floor, or even k_F = 0 fails): a slow controller or a
        # light inertia limits the damping itself, and the integral with it
        # (SamplePeriodConstraint.largest_gain). k_D first, judged with the mildest k_F and k_I
        # the limits allow; then k_I, when the design at the lower k_D still fails.
        mild = Gains(res.gains.kp, res.gains.kd, lim.kf.lo, lim.ki.lo)
        kd = None if lowered_for_damping() else constraint.largest_gain(mild, "kd", lim.kd.lo)
        if kd is not None and kd < res.gains.kd:
            lim = replace(lim, kd=Range(lim.kd.lo, max(lim.kd.lo, 0.99 * kd), "limits.kd"))
            continue
        ki = constraint.largest_gain(Gains(res.gains.kp, res.gains.kd, lim.kf.lo, res.gains.ki), "ki", lim.ki.lo)
        if ki is None or ki >= res.gains.ki:
            break
        lim = replace(lim, ki=Range(lim.ki.lo, max(lim.ki.lo, 0.99 * ki), "limits.ki"))
    T = constraint.sample_period
    loss = verdict.first_loss
    k_lo, k_hi = constraint.stiffness
    where = ("" if loss is None else
             f" already at k_min = {loss[1]:.4g} N/m" if not loss[0] else
             f" at k = {loss[0]:.4g} N/m, inside [{k_lo:.4g}, {k_hi:.4g}] N/m")
    raise InfeasibleError(
        f"no certified gains within the limits keep the sampled-data loop stable at T = {T:g} s: "
        f"the last design (k_P = {res.gains.kp:.4g}, k_D = {res.gains.kd:.4g}, k_F = {res.gains.kf:.4g}, "
        f"k_I = {res.gains.ki:.4g}) loses stability{where} on the scan of k_max_sampled "
        f"(spectral radius {verdict.spectral_radius:.6g}).",
        blocking=("simulation.sample_period", "limits.kf.min", "limits.kd.max"),
        suggestion=sampled_hint(limits),
    )


def sampled_hint(limits: Any) -> str:
    """What to try when no certified gains keep the sampled loop stable, naming only settings
    that can still move: ``limits.kf.min`` only when it is above 0.

    Parameters
    ----------
    limits : GainLimits
        The problem's gain limits.
    """
    tries = ["lower simulation.sample_period (a faster controller)"]
    if limits.kf.lo > 0:
        tries.append("lower limits.kf.min")
    tries.append("widen limits.kd (at a slow T a light inertia limits k_D from above, as too "
                 "little damping limits it from below)")
    text = ", ".join(tries[:-1]) + ", or " + tries[-1]
    return text[0].upper() + text[1:] + "."
