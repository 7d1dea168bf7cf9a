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
from lyapforce.status import (
    ANSWERED_SOLVER_STATUSES,
    BoundsKind,
    Controller,
    SamplePeriodStatus,
    ScopeGroup,
    solve_counts_text,
    solver_status_text,
)

__all__ = [
    "SCENARIO",
    "CONTROLLER",
    "RUN_METRICS",
    "CAMPAIGN_METRICS",
    "CAMPAIGN6_METRICS",
    "block_description",
    "solver_text",
    "campaign_sampled_text",
    "design_texts",
    "polytopic_status_text",
    "POLYTOPIC_RATE_LABEL",
    "verdict_text",
    "six_dof_text",
    "SIX_DOF_RUN_METRICS",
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
    ("settling_time", "settling time (from x_d at rest: after a step or the set point's ramp)", "s"),
    ("contact_losses", "contact losses", ""),
    ("contact_loss_time", "time out of contact after first contact", "s"),
    ("max_penetration", "largest penetration", "m"),
    # "—" where V is not followed: not certified, full compensation, a sampled controller or
    # contact lost (SimulationMetrics.v_nonincreasing is None); the label says so.
    ("v_nonincreasing", "V (29) non-increasing once x_d is at rest (—: the proof does not cover the run)", ""),
)

#: (attribute of lyapforce.simulation.arm6.Arm6Summary, label, unit) a 6-DOF run adds to :data:`RUN_METRICS`.
SIX_DOF_RUN_METRICS: tuple[tuple[str, str, str], ...] = (
    ("position_error", "final position error ‖p − p∞‖", "m"),
    ("orientation_error", "final orientation error ‖φ − φ_d‖", "rad"),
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

#: (attribute of lyapforce.simulation.campaign6.Campaign6Summary, label, unit) a 6-DOF report shows.
CAMPAIGN6_METRICS: tuple[tuple[str, str, str], ...] = (
    ("worst_final_force_error", "final force error", "N"),
    ("worst_final_force_rel_error", "final relative force error", ""),
    ("worst_distance_to_equilibrium", "distance to x∞ (12) in x = (p, L·φ)", "m"),
    ("worst_position_error", "final position error ‖p − p∞‖", "m"),
    ("worst_orientation_error", "final orientation error ‖φ − φ_d‖", "rad"),
    ("worst_force_overshoot", "force overshoot", "N"),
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


def block_description(name: str, m: int = 3) -> str:
    """What the certificate matrix called ``name`` is (``""`` when unknown).

    Parameters
    ----------
    name : str
        A key of :attr:`lyapforce.analysis.conditions.Certificate.eigenvalues`.
    m : int
        The number of operational coordinates: at m = 6 an (ẋ, e) block is ⊗ I₆ (12×12).

    Returns
    -------
    str
    """
    text = next((text for prefix, text in _BLOCK_DESCRIPTIONS if name.startswith(prefix)), "")
    return text.replace("⊗ I₃", "⊗ I₆").replace("(6×6)", "(12×12)") if m == 6 else text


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
                "active_limits": "none", "solver": "—", "sampled": (sampled or "—").removesuffix(".")}
    st_ = t.stats
    return {
        "objective": str(t.objective),
        "active_limits": ", ".join(str(a) for a in t.active_limits) or "none",
        "solver": solver_text(st_),
        "sampled": (sampled or "—").removesuffix("."),  # the templates end the sentence
    }


def solver_text(stats: Any) -> str:
    """The design's solves in words, as the terminal's ``solver:`` and ``solves:`` lines give them:
    ``CLARABEL; 53 SDP solves: 39 solved, 13 proved infeasible, 1 stopped at its iteration or time
    limit (treated as "no certified design there"); the last solved, in 4.2 s``.

    Parameters
    ----------
    stats : SolveStats
        :class:`lyapforce.gains.synthesis.SolveStats` of the design.

    Returns
    -------
    str
    """
    counts = solve_counts_text(stats.status_counts) or "none"
    if any(code not in ANSWERED_SOLVER_STATUSES for code in stats.status_counts):
        counts += ' (treated as "no certified design there")'
    return (f"{stats.solver}; {stats.solves} SDP solve{'' if stats.solves == 1 else 's'}: {counts}; "
            f"the last {solver_status_text(stats.status)}, in {stats.wall_time:.2g} s")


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
        f"{pc.solver} {solver_status_text(pc.status)}; {pc.lyapunov}-dependent P over the {pc.vertices} "
        f"inertia/stiffness box ({pc.n_constraints} vertex LMIs)"
    )


def campaign_sampled_text(c: Any) -> str:
    """What a campaign sampled, in words.

    Parameters
    ----------
    c : CampaignResult or Campaign6Result
        :class:`lyapforce.simulation.campaign.CampaignResult` (or a 6-DOF problem's
        :class:`lyapforce.simulation.campaign6.Campaign6Result`).

    Returns
    -------
    str
    """
    unc = c.uncertainty
    if getattr(c, "dof", 3) == 6:  # the whole 6-joint arm: no payload, a start in position and orientation
        return (
            ("stiffness k log-uniform in [k_min, k_max], " if unc.stiffness else "")
            + f"plane tilt up to {unc.tilt_max_deg:g}°, tangential start offset up to "
            f"{unc.tangential_offset_max:g} m, start orientation φ − φ_d up to ±{unc.orientation_offset_max:g} rad "
            f"per component, no payload; the whole 6-joint arm, scenario '{c.scenario}', controller "
            f"'{c.controller}', {c.workers} worker(s), {c.duration:g} s each"
        )
    return (
        ("stiffness k log-uniform in [k_min, k_max], " if unc.stiffness else "")
        + f"plane tilt up to {unc.tilt_max_deg:g}°, payload up to {unc.payload_max:g} kg, "
        f"start offset × [{unc.start_offset_range[0]:g}, {unc.start_offset_range[1]:g}], "
        f"tangential start offset up to {unc.tangential_offset_max:g} m; "
        f"scenario '{c.scenario}', controller '{c.controller}', {c.workers} worker(s), "
        f"{c.duration:g} s each"
    )


#: What the polytopic SDP's decay rate is, wherever a report prints it.
POLYTOPIC_RATE_LABEL = {
    "isotropic": "decay rate α of the linearised loop with frozen isotropic B = βI, β ∈ [λ_m, λ_M], "
    "k ∈ [k_min, k_max] (dV/dt ≤ −2αV; not a rate for the robot)",
    "aligned": "decay rate α of the linearised loop with frozen B aligned with n, eigenvalues in "
    "[λ_m, λ_M], k ∈ [k_min, k_max] (dV/dt ≤ −2αV; not a rate for the robot)",
}


def six_dof_text(job: JobResult) -> str:
    """The "6-DOF: position and orientation, coordinates …" line of a 6-DOF job, else ``""``.

    It is :func:`lyapforce.plant.bounds.six_dof_text` of the bounds' coordinates, with the
    rotational stiffness k_P·L² of the job's gains.

    Parameters
    ----------
    job : JobResult
        The computed job.

    Returns
    -------
    str
    """
    coords = getattr(job.bounds.result, "coordinates", None)
    if coords is None:
        return ""
    from lyapforce.plant.bounds import six_dof_text as _text

    return _text(coords, job.design.gains.kp, job.design.gains.kd)


def verdict_text(job: JobResult) -> str:
    """The verdict line of the summary, with what it covers (and, for a 6-DOF problem, its coordinates).

    Parameters
    ----------
    job : JobResult
        The computed job.

    Returns
    -------
    str
    """
    six = six_dof_text(job)
    tail = f" {six}." if six else ""
    if job.certified:
        return (
            "CERTIFIED by the paper's theorem (conditions (41)–(43), re-checked) for the nonlinear "
            f"loop under the stated bounds ({job.bounds.kind}), while contact is permanent and "
            f"‖e‖ ≤ e_max.{tail}"
        )
    return f"NOT CERTIFIED: the numeric certificate does not hold for these gains.{tail}"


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
    label = f"{SCENARIO.get(run.scenario, run.scenario)}, {CONTROLLER.get(run.controller, run.controller)}"
    return f"{label}, whole 6-joint arm" if run.six_dof else label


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
    if run.six_dof:
        parts.append(f"final orientation error ‖φ − φ_d‖ = {fmt(run.summary.orientation_error)} rad")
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
            {"label": (f"largest stable sample period T of this digital loop ({b.sampled_scope.short()}) (s)"
                       if b.sample_period > 0 else
                       f"largest stable sample period T, were this continuous law run as a digital loop "
                       f"({b.sampled_scope.short()}) (s)"),
             "value": fmt(None if b.period_limit is None else b.period_limit.max_period)
             + ("" if b.digital_loop is None else f" — {b.digital_loop.describe()}")},
        ]

    env = job.envelope
    if env is not None:
        linear.append({"label": f"envelope: which surfaces, how fast ({job.envelope_scope.short()}; "
                       f"{envelope_confirmation(env)})", "value": env.summary(plain=False)})
        comparison = env.comparison_text(plain=False)
        if comparison is not None:
            linear.append({"label": "comparison case: the paper's integral as printed",
                           "value": comparison})

    sims = [{"label": f"simulation: {run_label(run)}", "value": run_outcome(run)} for run in job.runs]
    branch = simulation_branch_text(job)
    if branch is not None and (job.runs or job.campaign is not None):
        what = "the simulations and the campaign" if job.campaign is not None else "the simulations"
        sims.insert(0, {"label": f"IK branch {what} ran on", "value": branch})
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


# --------------------------------------------------------------------------- the first block
#: The marks of the first block: the answer holds, fails, or there is no requirement to judge.
MARK_PASS, MARK_FAIL, MARK_NONE = "✓", "✗", "–"

#: Where the long scope text lives (one section, referenced from the first block).
COVERS_SECTION = "What this covers"


def _mark(ok: bool | None) -> str:
    return MARK_NONE if ok is None else (MARK_PASS if ok else MARK_FAIL)


#: Said on each first-block answer that the linearised envelope or sample-period analysis gives:
#: they evaluate the loop with a frozen isotropic inertia B = βI over [λ_m, λ_M] (and a frozen
#: k), not the arm's inertia set; a 6-DOF problem's whole-arm runs may behave otherwise.
LINEARISED_ISOTROPIC = "linearised, B = βI"


def first_block(job: JobResult, *, plain: bool = False) -> dict[str, Any]:
    """The main job's first answer: one line per question a user acts on, each with a mark.

    In order: stable in contact (proved, for which bounds and stiffness range); the stiffest
    safe surface for this digital loop; the bounce-free approach speed; the peak force at impact
    and in the campaign against f_d and ``design.max_force``; the sampled-data margin. The
    headline says CERTIFIED alone only when no line fails. The scope of each answer is in one
    place, the report's "What this covers" section.

    Parameters
    ----------
    job : JobResult
        The computed job.
    plain : bool
        The command line's number style.

    Returns
    -------
    dict
        ``{"headline": str, "ok": bool, "met": bool, "lines": [{"mark", "ok", "question",
        "answer", "required"}], "model": str}`` (``model``: the 6-DOF line of
        :func:`six_dof_text`, empty for the 3-coordinate model): ``ok`` when no line fails; ``met`` when no *required* line
        fails — the certificate, the stiffness range and the sample period of the problem, and
        the requirements it sets (an approach speed, ``design.max_force``). An answer to a
        question the problem asks nothing of (no set-point speed or force limit) is shown, and
        marked, but does not make the job "not met".
        (at most 5 lines; with the headline, the 6-DOF model line and the reference, at most 8 printed lines).
    """
    from lyapforce.gains.requirement import requirement_speed, requirement_speed_source

    def f(v: float | None, sig: int = 4, unit: str = "") -> str:
        return fmt(v, sig, unit=unit, plain=plain)

    p = job.problem
    env_spec = p.environment
    pb = job.bounds.plant
    k_lo, k_hi = float(env_spec.stiffness_min), float(env_spec.stiffness_max)
    lines: list[dict[str, Any]] = []

    def add(question: str, ok: bool | None, answer: str, *, required: bool = True) -> None:
        # required: the answer is about the problem as given (its certificate, stiffness range,
        # sample period, or a requirement it sets); the others answer a question the problem
        # asks nothing of (an approach speed or a force limit it does not set)
        lines.append({"mark": _mark(ok), "ok": ok, "question": question, "answer": answer,
                      "required": required})

    lam_min = getattr(pb, "lambda_min", None)
    lam = (f"λ in [{f(lam_min)}, {f(pb.lambda_max)}] kg" if lam_min is not None
           else f"λ_M = {f(pb.lambda_max)} kg")
    roa = None if job.beyond is None else job.beyond.attraction
    no_start = job.certified and roa is not None and roa.empty  # proved, yet no start is guaranteed
    add("stable in contact", job.certified,
        ("proved" if job.certified else "NOT proved")
        + f" for {lam}, Φ = {f(pb.phi)} kg ({job.bounds.kind}), k in [{f(k_lo)}, {f(k_hi)}] N/m"
        + ("; but the guaranteed region of initial conditions (from V (29), ‖e‖ ≤ e_max = "
           f"{f(roa.e_max, unit='m')}) is empty: no start is guaranteed (with the force integral starting "
           f"at zero, V = {f(roa.rest_value, unit='J')} at zero error and speed, at or above the largest level "
           f"set inside the ball, c* = {f(roa.level, unit='J')}; try a larger workspace.e_max)"
           if no_start else ""))

    env = job.envelope
    b = job.beyond
    T = float(p.simulation.sample_period)
    if env is not None and T > 0:
        ks = env.k_max_sampled
        if ks.k_max is None:
            add("stiffest safe surface for this digital loop", True,
                f"stable on the whole scan up to {f(ks.k_range[1], unit='N/m')} ({LINEARISED_ISOTROPIC}; k_max = "
                f"{f(k_hi, unit='N/m')})")
        else:
            add("stiffest safe surface for this digital loop", ks.k_max >= k_hi,
                f"{f(ks.k_max, unit='N/m')} (first loss on a scan; {LINEARISED_ISOTROPIC}), against k_max = "
                f"{f(k_hi, unit='N/m')}")
    elif env is not None:
        kc = env.k_max_continuous
        add("stiffest safe surface (continuous time)", kc is None or kc >= k_hi,
            (f"every k > 0 ({LINEARISED_ISOTROPIC})" if kc is None else
             f"{f(kc, unit='N/m')} ({LINEARISED_ISOTROPIC}) against k_max = {f(k_hi, unit='N/m')}"))

    if env is not None:
        a = env.approach
        v_req = requirement_speed(p)
        if a.speed_max is None:
            add("bounce-free approach", False,
                f"none down to the slowest speed scanned ({a.integral} integral, {LINEARISED_ISOTROPIC}: "
                f"{a.failure})",
                required=v_req is not None)
        else:
            ok = v_req is None or a.speed_max >= v_req
            src = requirement_speed_source(p)
            need = ("" if v_req is None else
                    f"; design.approach_speed = {f(v_req, unit='m/s')}" if src == "design.approach_speed"
                    else f"; the set point moves at {f(v_req, unit='m/s')} (controller.approach_speed_limit)"
                    + ("" if p.design.approach_speed is None else
                       f", above design.approach_speed = {f(p.design.approach_speed, unit='m/s')}"
                       if p.design.approach_speed < v_req else ""))
            add("bounce-free approach", ok,
                f"on a scan of set-point speeds up to {f(a.speed_max, unit='m/s')} "
                f"({a.integral} integral; {LINEARISED_ISOTROPIC}){need}", required=v_req is not None)

    f_d = float(p.task.force)
    mf = p.design.max_force
    # the designed law's runs only: the full-compensation run (9)+(11) is a comparison
    sims = [r.metrics.peak_force for r in job.runs if r.metrics is not None and r.controller == Controller.PAPER]
    peak_sim = max(sims) if sims else None
    peak_camp = job.campaign_peak_force
    peak_imp = None if env is None else env.approach.peak_force
    own = None if env is None else getattr(env, "approach_at", None)  # at the speed the set point moves
    shown_own = (own is not None and peak_imp is not None and bool(p.controller.approach_speed_limit)
                 and own.speed != env.approach.speed_max)
    peak_own = own.peak_force if shown_own else None
    worst = max((v for v in (peak_sim, peak_camp, peak_imp, peak_own) if v is not None), default=None)
    parts = []
    if peak_imp is not None:
        parts.append(f"{f(peak_imp, unit='N')} at impact (at the approach limit, "
                     f"{f(env.approach.speed_max, unit='m/s')})")
        if shown_own:
            parts.append(f"{f(own.peak_force, unit='N')} at the set point's {f(own.speed, unit='m/s')}")
    if peak_sim is not None:
        parts.append(f"{f(peak_sim, unit='N')} in the simulations of law (16)")
    if peak_camp is not None:
        parts.append(f"{f(peak_camp, unit='N')} in the campaign")
    limit = (f"design.max_force = {f(mf, unit='N')}" if mf is not None
             else "design.max_force not set")
    if parts:
        add("peak force", None if mf is None or worst is None else worst <= mf,
            ", ".join(parts) + f" (f_d = {f(f_d, unit='N')}; {limit})", required=mf is not None)

    if T > 0 and b is not None and b.period_limit is not None:
        lim = b.period_limit
        tm = lim.max_period
        atleast = "at least " if lim.outside is None else ""  # stable up to the scan's end
        add("sampled-data margin", tm > T,
            f"T = {f(T, unit='s')}, largest stable T of this loop on a scan ({LINEARISED_ISOTROPIC}) "
            f"{atleast}{f(tm, unit='s')}"
            + (f" ({atleast}{f(tm / T, 3)} × T)" if tm > 0 else ""))

    failed = [ln for ln in lines if ln["ok"] is False]
    empty = "; and no initial condition is guaranteed (the region from V (29) is empty)" if no_start else ""
    if job.certified and not failed:
        headline = ("CERTIFIED: every answer below passes (each says what it rests on)" if not no_start else
                    "CERTIFIED in contact, but no initial condition is guaranteed (the region from V (29) is "
                    "empty; the first line says why)")
    elif job.certified:
        headline = (f"CERTIFIED in contact, but {len(failed)} of {len(lines)} answers fail "
                    f"({', '.join(ln['question'] for ln in failed)}){empty}")
    else:
        headline = "NOT CERTIFIED"
    met = job.certified and not any(ln["required"] for ln in failed)
    return {"headline": headline, "ok": job.certified and not failed, "met": met, "lines": lines,
            "model": six_dof_text(job)}


def first_block_text(job: JobResult, report: str | None = None) -> list[str]:
    """:func:`first_block` as the command line prints it (at most 8 lines).

    Parameters
    ----------
    job : JobResult
        The computed job.
    report : str, optional
        Where the report is (its "What this covers" section holds the scope).

    Returns
    -------
    list of str
    """
    fb = first_block(job, plain=True)
    out = [f"verdict: {fb['headline']}"]
    out += [f"  {ln['mark']} {ln['question']}: {ln['answer']}" for ln in fb["lines"]]
    if fb["model"]:
        out.append(f"  model: {fb['model']}")
    where = f"{report}#covers" if report else "the report"
    out.append(f"  what each answer covers: \"{COVERS_SECTION}\" in {where}")
    return out


__all__ += ["first_block", "first_block_text", "MARK_PASS", "MARK_FAIL", "MARK_NONE",
            "COVERS_SECTION"]
