"""Gains tuned with the sampled-data loop at T as a constraint.

:func:`tune_sampled` runs :func:`lyapforce.gains.synthesis.tune` and re-checks the result with
:class:`lyapforce.analysis.stiffness.SamplePeriodConstraint`, narrowing k_F when the loop at T
is unstable, for at most :data:`SAMPLED_TUNE_MAX_ROUNDS` rounds.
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


#: How many times :func:`tune_sampled` lowers ``limits.kf.max`` and re-solves.
SAMPLED_TUNE_MAX_ROUNDS = 4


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
    """

    tune: Any
    verdict: SampledVerdict
    rounds: int
    kf_max_used: float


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
    sets T_max) and tune is solved again, at most :data:`SAMPLED_TUNE_MAX_ROUNDS` times.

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
    from lyapforce.spec import Range

    lim = limits
    for rounds in range(1, SAMPLED_TUNE_MAX_ROUNDS + 1):
        res = tune(bounds, lim, stiffness=stiffness, design=design, solver=solver)
        verdict = constraint.verdict(res.gains)
        if verdict.stable:
            return SampledTuneResult(res, verdict, rounds, lim.kf.hi)
        kf = constraint.largest_kf(res.gains)
        if kf is None or kf < lim.kf.lo or rounds == SAMPLED_TUNE_MAX_ROUNDS:
            break
        # Lower the k_F ceiling just below the largest passing value and design again.
        lim = replace(lim, kf=Range(lim.kf.lo, max(lim.kf.lo, 0.99 * kf), "limits.kf"))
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
    tries.append("raise limits.kd.max")
    text = ", ".join(tries[:-1]) + ", or " + tries[-1]
    return text[0].upper() + text[1:] + "."
