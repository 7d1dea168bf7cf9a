"""The sentences a report says about a :class:`~lyapforce.job.JobResult`.

Only wording lives here: every number was computed by :mod:`lyapforce.job` and the modules it
calls. Each statement sits in one of three groups, by what it covers
(:class:`lyapforce.status.ScopeGroup`): (a) the paper's theorem for the nonlinear loop under the
stated bounds; (b) results for the linearised loop, each naming its inertia set and saying that B
and k are frozen in time; (c) what the simulations showed. A linearised or frozen-parameter
result is never called a certificate for the robot.
"""

from __future__ import annotations

import shlex
from typing import Any

from ..job import JobResult, RunSummary
from ..status import ScopeGroup
from ._format import fmt, fmt_interval

__all__ = [
    "SCENARIO",
    "CONTROLLER",
    "POLYTOPIC_RATE_LABEL",
    "verdict_text",
    "run_outcome",
    "run_label",
    "repair_command",
    "summary_groups",
]

#: How a report names each simulated scenario.
SCENARIO = {
    "contact": "contact from rest near the equilibrium",
    "unplanned": "unplanned contact (start in free space)",
    "setpoint": "set-point change along the surface",
}
#: How a report names each controller.
CONTROLLER = {"paper": "paper law (16)", "full": "full compensation (9)+(11)"}

#: What the polytopic SDP's decay rate is, wherever a report prints it.
POLYTOPIC_RATE_LABEL = {
    "isotropic": "decay rate α of the linearised loop with frozen isotropic B = βI, β ∈ [λ_m, λ_M], "
    "k ∈ [k_min, k_max] (dV/dt ≤ −2αV; not a rate for the robot)",
    "aligned": "decay rate α of the linearised loop with frozen B aligned with n, eigenvalues in "
    "[λ_m, λ_M], k ∈ [k_min, k_max] (dV/dt ≤ −2αV; not a rate for the robot)",
}


def verdict_text(job: JobResult) -> str:
    """The verdict line of the summary, with what it covers.

    Parameters
    ----------
    job : JobResult
        The computed job.

    Returns
    -------
    str
    """
    if job.design.certified and job.certificate.verified:
        return (
            "CERTIFIED by the paper's theorem (conditions (41)–(43), re-checked) for the nonlinear "
            f"loop under the stated bounds ({job.bounds.kind}), while contact is permanent and "
            "‖e‖ ≤ e_max."
        )
    return "NOT CERTIFIED: the numeric certificate does not hold for these gains."


def run_label(run: RunSummary) -> str:
    """``"<scenario>, <controller>"`` of a run."""
    return f"{SCENARIO.get(run.scenario, run.scenario)}, {CONTROLLER.get(run.controller, run.controller)}"


def _ratio(value: float | None, f_d: float) -> str:
    if value is None or f_d <= 0:
        return ""
    return f" ({fmt(value / f_d)} × f_d)"


def run_outcome(run: RunSummary) -> str:
    """What one run did: converged or not, contact kept or lost, peak force and overshoot.

    "Converged" is said only of a run that converged; a run that lost contact says so.

    Parameters
    ----------
    run : RunSummary
        The run.

    Returns
    -------
    str
    """
    m = run.outcome
    state = "converged to x∞ and f_d" if run.converged else "did not converge within the run"
    if m is None:
        return state
    if m.diverged:
        state = f"DIVERGED ({m.divergence_reason})"
    parts = [state]
    if m.contact_losses:
        parts.append(
            f"lost contact {m.contact_losses} time{'s' if m.contact_losses != 1 else ''} "
            f"({fmt(m.contact_loss_time)} s out of contact)"
        )
    f_d = run.trace.force_desired
    parts.append(f"peak force {fmt(m.peak_force)} N{_ratio(m.peak_force, f_d)}")
    parts.append(f"overshoot {fmt(m.force_overshoot)} N{_ratio(m.force_overshoot, f_d)}")
    return "; ".join(parts)


def repair_command(job: JobResult) -> str:
    """The ``lyapforce repair`` command that finds the nearest certified gains for the job's problem."""
    g = job.design.gains
    src = job.source
    arg = "" if src == "built-in default" else (
        " " + shlex.quote(src) if src.endswith(".toml") else " PROBLEM.toml"
    )
    return f"lyapforce repair{arg} --kp {g.kp:.6g} --kd {g.kd:.6g} --kf {g.kf:.6g} --ki {g.ki:.6g}"


def _assumptions(job: JobResult) -> str:
    kind = job.bounds.kind
    bounds = {
        "given": "bounds given in the problem (taken as true)",
        "sampled estimate": "bounds a sampled estimate over the workspace (not proved)",
        "guaranteed": "bounds proved over the workspace",
    }.get(str(kind), str(kind))
    return (
        f"theorem: contact permanent, ‖e‖ ≤ e_max, B varying within the bounds, {bounds}, "
        "continuous-time controller; linearised results: B and k frozen in time; simulations: "
        "the robot model, contact may be lost"
    )


def summary_groups(job: JobResult) -> list[dict[str, Any]]:
    """The summary's statements in their three scope groups.

    Parameters
    ----------
    job : JobResult
        The computed job.

    Returns
    -------
    list of dict
        ``{"id", "title", "scope", "rows": [{"label", "value"}]}`` for the theorem, the
        linearised loop and the simulations, in that order.
    """
    d, b = job.design, job.beyond
    certified = bool(d.certified and job.certificate.verified)
    theorem = [
        {"label": "verdict", "value": "CERTIFIED" if certified else "NOT CERTIFIED"},
        {"label": "assumptions", "value": _assumptions(job)},
        {"label": "plant bounds λ_M, Φ (kg)", "value": f"{fmt(job.bounds.lambda_max)}, {fmt(job.bounds.phi)} ({job.bounds.kind})"},
        {"label": "ρ window (1/s)", "value": fmt_interval(d.rho_interval)},
        {"label": "robustness factor γ* (required γ_min)", "value": f"{fmt(d.robustness)} ({fmt(d.robustness_min)})"},
        {"label": "force-loop rate ω = k_I/(1 + k_F) (1/s)", "value": fmt(d.force_rate)},
        {"label": "errata found in the paper", "value": str(sum(not e.agrees for e in job.derivation.equations))},
    ]
    if b is not None and b.guaranteed_error is not None:
        theorem.append(
            {
                "label": "guaranteed region of initial conditions (from V (29))",
                "value": f"‖e(0)‖ ≤ {fmt(b.guaranteed_error)} m at rest (in the plane ≤ "
                f"{fmt(b.guaranteed_error_tangential)} m), ‖ẋ(0)‖ ≤ {fmt(b.guaranteed_speed)} m/s at zero error",
            }
        )
    elif b is not None:
        theorem.append({"label": "guaranteed region of initial conditions", "value": "none (no ρ window)"})
    if not certified:
        if b is not None:
            theorem.append(
                {
                    "label": "linearised loop over the ranges",
                    "value": ("stable" if b.linearized_stable else "UNSTABLE")
                    + f" (max Re λ = {fmt(b.max_real_part)} 1/s; {b.linearized_scope.short()})",
                }
            )
        theorem.append({"label": "nearest certified gains", "value": repair_command(job)})

    linear: list[dict[str, str]] = []
    if b is not None:
        linear = [
            {"label": f"share of the exactly stable (k_P, k_D) grid that (41)–(43) certify ({b.exact_scope.short()})",
             "value": f"{fmt(100.0 * b.certified_share, 3)} %"},
            {"label": f"linearised loop at the chosen gains ({b.linearized_scope.short()})",
             "value": f"{'stable' if b.linearized_stable else 'UNSTABLE'}, max Re λ = {fmt(b.max_real_part)} 1/s"},
            {"label": POLYTOPIC_RATE_LABEL.get(b.polytopic_scope.inertia, POLYTOPIC_RATE_LABEL["isotropic"]) + " (1/s)",
             "value": fmt(b.polytopic_decay_rate)},
            {"label": f"largest stable sample period T, zero-order hold ({b.sampled_scope.short()}) (s)",
             "value": fmt(b.max_period)},
        ]

    sims = [{"label": f"simulation: {run_label(run)}", "value": run_outcome(run)} for run in job.runs]
    if job.campaign is not None:
        c = job.campaign
        worst = {m.name: m for m in c.worst}
        over = worst.get("force overshoot")
        losses = worst.get("contact losses in one run")
        f_d = float(job.problem.task.force)
        value = f"{c.successes} of {c.runs} runs succeeded"
        if c.peak_force is not None:
            value += f"; worst peak force {fmt(c.peak_force)} N{_ratio(c.peak_force, f_d)}"
        if over is not None and over.value is not None:
            value += f"; worst overshoot {fmt(over.value)} N{_ratio(float(over.value), f_d)}"
        if losses is not None:
            value += f"; most contact losses in one run: {fmt(losses.value)}"
        sims.append({"label": "campaign over sampled uncertainty", "value": value})
    if not job.runs and job.campaign is None:
        sims.append({"label": "simulations", "value": "none were run"})

    out = []
    for group, rows in ((ScopeGroup.THEOREM, theorem), (ScopeGroup.LINEARISED, linear),
                        (ScopeGroup.SIMULATION, sims)):
        if rows:
            out.append({"id": str(group), "title": _GROUP_TITLE[group], "scope": group.meaning, "rows": rows})
    return out


_GROUP_TITLE = {
    ScopeGroup.THEOREM: "(a) The theorem, for the nonlinear loop",
    ScopeGroup.LINEARISED: "(b) The linearised loop, B and k frozen in time",
    ScopeGroup.SIMULATION: "(c) What the simulations showed",
}
