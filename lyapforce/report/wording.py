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

from lyapforce.job import JobResult, Run
from lyapforce.presentation.format import (
    gain_flags_text,
    guaranteed_region_text,
    linearized_verdict_text,
    sampled_verdict_text,
)
from lyapforce.report._format import fmt, fmt_interval
from lyapforce.status import BoundsKind, SamplePeriodStatus, ScopeGroup

__all__ = [
    "SCENARIO",
    "CONTROLLER",
    "RUN_METRICS",
    "CAMPAIGN_METRICS",
    "block_description",
    "campaign_sampled_text",
    "design_texts",
    "polytopic_status_text",
    "POLYTOPIC_RATE_LABEL",
    "verdict_text",
    "run_outcome",
    "run_label",
    "repair_command",
    "summary_groups",
    "simulation_branch_text",
    "envelope_confirmation",
]

#: How a report names each simulated scenario.
SCENARIO = {
    "contact": "contact from rest near the equilibrium",
    "unplanned": "unplanned contact (start in free space)",
    "setpoint": "set-point change along the surface",
}
#: How a report names each controller.
CONTROLLER = {"paper": "paper law (16)", "full": "full compensation (9)+(11)"}

#: (attribute of lyapforce.simulation.simulate.SimulationMetrics, label, unit) shown in reports.
RUN_METRICS: tuple[tuple[str, str, str], ...] = (
    ("final_force_error", "final force error", "N"),
    ("final_tangential_error", "final tangential error", "m"),
    ("distance_to_equilibrium", "distance to x∞ (12)", "m"),
    ("peak_force", "peak contact force", "N"),
    ("force_overshoot", "force overshoot", "N"),
    ("settling_time", "settling time", "s"),
    ("contact_losses", "contact losses", ""),
    ("contact_loss_time", "time out of contact after first contact", "s"),
    ("max_penetration", "largest penetration", "m"),
    # "—" where V is not followed: not certified, full compensation, a sampled controller or
    # contact lost (SimulationMetrics.v_nonincreasing is None); the label says so.
    ("v_nonincreasing", "V (29) non-increasing (—: the proof does not cover the run)", ""),
)

#: (attribute of lyapforce.simulation.campaign.CampaignSummary, label, unit) shown in reports.
CAMPAIGN_METRICS: tuple[tuple[str, str, str], ...] = (
    ("worst_final_force_error", "final force error", "N"),
    ("worst_final_force_rel_error", "final relative force error", ""),
    ("worst_distance_to_equilibrium", "distance to x∞ (12)", "m"),
    ("worst_final_tangential_error", "final tangential error", "m"),
    ("worst_force_overshoot", "force overshoot", "N"),
    ("worst_settling_time", "settling time (runs that settled)", "s"),
    ("unsettled", "runs that never settled", ""),
    ("max_contact_losses", "contact losses in one run", ""),
    ("runs_lost_contact", "runs that lost contact at least once", ""),
    ("worst_max_penetration", "largest penetration", "m"),
    ("diverged", "diverged runs", ""),
    ("errors", "runs that failed to start", ""),
)

#: What each certificate matrix of :class:`lyapforce.analysis.conditions.Certificate` is, by name prefix.
_BLOCK_DESCRIPTIONS = (
    ("P40_xe(lambda_max)", "P (40), (ẋ, e) block at the worst-case inertia B = λ_M I (6×6)"),
    ("P40_xe(lambda_min)", "P (40), (ẋ, e) block at B = λ_m I (6×6)"),
    ("k*P40_s", "P (40), (s_n, ṡ_n) block times k (2×2)"),
    ("Q38", "bound of −dV/dt (38), (ẋ, e) block ⊗ I₃ at λ_M and Φ (6×6)"),
)


def block_description(name: str) -> str:
    """What the certificate matrix called ``name`` is (``""`` when unknown).

    Parameters
    ----------
    name : str
        A key of :attr:`lyapforce.analysis.conditions.Certificate.eigenvalues`.

    Returns
    -------
    str
    """
    return next((text for prefix, text in _BLOCK_DESCRIPTIONS if name.startswith(prefix)), "")


def design_texts(job: JobResult) -> dict[str, str]:
    """The design's objective, active limits, solver and sampled-data verdict, as sentences.

    Parameters
    ----------
    job : JobResult
        The computed job.

    Returns
    -------
    dict
        ``objective``, ``active_limits``, ``solver``, ``sampled``.
    """
    d = job.design
    if d.sampled is not None:
        capped = d.sampled_tune if d.sample_period is SamplePeriodStatus.MET_KF_CAPPED else None
        sampled = sampled_verdict_text(d.sampled, capped)
    else:
        sampled = d.sample_period.describe()
    t = d.tuned
    if t is None:
        return {"objective": f"none: the gains were {d.source.origin}, not designed",
                "active_limits": "none", "solver": "—", "sampled": sampled or "—"}
    st_ = t.stats
    return {
        "objective": str(t.objective),
        "active_limits": ", ".join(str(a) for a in t.active_limits) or "none",
        "solver": f"{st_.solver}, status {st_.status}; {st_.solves} SDP solves "
        f"({st_.inaccurate} inaccurate, {st_.failures} failed) in {st_.wall_time:.2g} s",
        "sampled": sampled or "—",
    }


def polytopic_status_text(pc: Any) -> str:
    """Solver status and the vertex set / Lyapunov family of a polytopic result.

    Parameters
    ----------
    pc : PolytopicCertificate or None
        :func:`lyapforce.analysis.polytopic.max_decay_rate`'s result (None: the SDP failed).

    Returns
    -------
    str
    """
    if pc is None:
        return "failed"
    return (
        f"{pc.solver} {pc.status}; {pc.lyapunov}-dependent P over the {pc.vertices} "
        f"inertia/stiffness box ({pc.n_constraints} vertex LMIs)"
    )


def campaign_sampled_text(c: Any) -> str:
    """What a campaign sampled, in words.

    Parameters
    ----------
    c : CampaignResult
        :class:`lyapforce.simulation.campaign.CampaignResult`.

    Returns
    -------
    str
    """
    unc = c.uncertainty
    return (
        ("stiffness k log-uniform in [k_min, k_max], " if unc.stiffness else "")
        + f"plane tilt up to {unc.tilt_max_deg:g}°, payload up to {unc.payload_max:g} kg, "
        f"start offset × [{unc.start_offset_range[0]:g}, {unc.start_offset_range[1]:g}], "
        f"tangential start offset up to {unc.tangential_offset_max:g} m; "
        f"scenario {c.scenario!r}, controller {c.controller!r}, {c.workers} worker(s), "
        f"{c.duration:g} s each"
    )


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
    if job.certified:
        return (
            "CERTIFIED by the paper's theorem (conditions (41)–(43), re-checked) for the nonlinear "
            f"loop under the stated bounds ({job.bounds.kind}), while contact is permanent and "
            "‖e‖ ≤ e_max."
        )
    return "NOT CERTIFIED: the numeric certificate does not hold for these gains."


def run_label(run: Run) -> str:
    """``"<scenario>, <controller>"`` of a run.

    Parameters
    ----------
    run : Run
        The run.

    Returns
    -------
    str
    """
    return f"{SCENARIO.get(run.scenario, run.scenario)}, {CONTROLLER.get(run.controller, run.controller)}"


def _ratio(value: float | None, f_d: float) -> str:
    if value is None or f_d <= 0:
        return ""
    return f" ({fmt(value / f_d)} × f_d)"


def run_outcome(run: Run) -> str:
    """What one run did: converged or not, contact kept or lost, peak force and overshoot.

    "Converged" is said only of a run that converged; a run that lost contact says so.

    Parameters
    ----------
    run : Run
        The run.

    Returns
    -------
    str
    """
    m = run.metrics
    state = "converged to x∞ and f_d" if run.converged else "did not converge within the run"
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


def simulation_branch_text(job: JobResult) -> str | None:
    """Which IK branch the simulations ran on, and why that one (None: no simulation ran).

    Parameters
    ----------
    job : JobResult
        The computed job.

    Returns
    -------
    str or None
    """
    b = job.simulation_branch
    if b is None:
        return None
    ws = job.problem.workspace
    if ws is not None and ws.branch == b:
        return f"{b} (the workspace's branch)"
    at = job.bounds.result.lambda_max_at
    if ws is not None and at is not None and at.branch == b:
        return f"{b} (the branch of the largest λ_M over the box; workspace branch \"{ws.branch}\")"
    return f"{b} (the model's only branch)" if b == "single" else b


def repair_command(job: JobResult) -> str:
    """The ``lyapforce repair`` command that finds the nearest certified gains for the job's problem.

    Parameters
    ----------
    job : JobResult
        The computed job.

    Returns
    -------
    str
    """
    g = job.design.gains
    src = job.source
    arg = "" if src == "built-in default" else (
        " " + shlex.quote(src) if src.endswith(".toml") else " PROBLEM.toml"
    )
    return f"lyapforce repair{arg} {gain_flags_text(g)}"


def envelope_confirmation(env: Any) -> str:
    """Whether the envelope's approach-speed limit was confirmed by nonlinear simulation, in words.

    Parameters
    ----------
    env : Envelope
        :class:`lyapforce.gains.envelope.Envelope`.

    Returns
    -------
    str
    """
    if not env.checks:
        return "approach limit not confirmed by simulation"
    if all(c.agrees for c in env.checks):
        return "approach limit confirmed by nonlinear point-mass simulation either side"
    return "a nonlinear point-mass simulation DISAGREES with the approach limit"


def _assumptions(job: JobResult) -> str:
    bounds = BoundsKind(job.bounds.kind).assumption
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
    chk, pb = d.check, job.bounds.plant
    certified = job.certified
    roa = None if b is None else b.attraction
    lv = None if b is None else b.linearized
    theorem = [
        {"label": "verdict", "value": "CERTIFIED" if certified else "NOT CERTIFIED"},
        {"label": "assumptions", "value": _assumptions(job)},
        {"label": "plant bounds λ_M, Φ (kg)", "value": f"{fmt(pb.lambda_max)}, {fmt(pb.phi)} ({job.bounds.kind})"},
        {"label": "ρ window (1/s)", "value": fmt_interval(chk.rho_interval)},
        {"label": "robustness factor γ* (required γ_min)",
         "value": f"{fmt(chk.margins.robustness)} ({fmt(job.problem.design.robustness_min)})"},
        {"label": "force-loop rate ω = k_I/(1 + k_F) (1/s)", "value": fmt(job.force_rate)},
        {"label": "errata found in the paper", "value": str(sum(not e.agrees for e in job.derivation.equations))},
    ]
    if roa is not None:
        theorem.append(
            {
                "label": "guaranteed region of initial conditions (from V (29))",
                "value": guaranteed_region_text(roa),
            }
        )
    elif b is not None:
        theorem.append({"label": "guaranteed region of initial conditions", "value": "none (no ρ window)"})
    if not certified:
        if b is not None and lv is not None:
            theorem.append(
                {
                    "label": "linearised loop over the ranges",
                    "value": linearized_verdict_text(lv, b.linearized_scope.short()),
                }
            )
        theorem.append({"label": "nearest certified gains, found by running", "value": repair_command(job)})

    linear: list[dict[str, str]] = []
    if b is not None and lv is not None:
        pc = b.polytopic
        linear = [
            {"label": f"share of the exactly stable (k_P, k_D) grid that (41)–(43) certify ({b.exact_scope.short()})",
             "value": f"{fmt(100.0 * b.comparison.certified_share, 3)} %"},
            {"label": f"linearised loop at the chosen gains ({b.linearized_scope.short()})",
             "value": f"{'stable' if lv.stable else 'UNSTABLE'}, max Re λ = {fmt(lv.max_real_part)} 1/s"},
            {"label": POLYTOPIC_RATE_LABEL.get(b.polytopic_scope.inertia, POLYTOPIC_RATE_LABEL["isotropic"]) + " (1/s)",
             "value": fmt(pc.alpha if pc is not None and pc.certified else None)},
            {"label": f"largest stable sample period T, zero-order hold ({b.sampled_scope.short()}) (s)",
             "value": fmt(None if b.period_limit is None else b.period_limit.max_period)},
        ]

    env = job.envelope
    if env is not None:
        linear.append({"label": f"envelope: which surfaces, how fast ({job.envelope_scope.short()}; "
                       f"{envelope_confirmation(env)})", "value": env.summary()})

    sims = [{"label": f"simulation: {run_label(run)}", "value": run_outcome(run)} for run in job.runs]
    branch = simulation_branch_text(job)
    if branch is not None and (job.runs or job.campaign is not None):
        sims.insert(0, {"label": "IK branch the simulations and the campaign ran on", "value": branch})
    if job.campaign is not None:
        c = job.campaign
        sm = c.summary
        f_d = float(job.problem.task.force)
        peak = job.campaign_peak_force
        value = f"{sm.successes} of {sm.runs} runs succeeded; {sm.runs_lost_contact} lost contact at least once"
        if peak is not None:
            value += f"; worst peak force {fmt(peak)} N{_ratio(peak, f_d)}"
        if sm.worst_force_overshoot is not None:
            value += f"; worst overshoot {fmt(sm.worst_force_overshoot)} N{_ratio(sm.worst_force_overshoot, f_d)}"
        value += f"; most contact losses in one run: {sm.max_contact_losses}"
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
