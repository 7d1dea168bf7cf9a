"""The report's view model: a :class:`~lyapforce.job.JobResult` as plain, formatted strings.

Both renderers read the same dictionary, so the HTML and the PDF print the same digits.
It holds only str, bool, int, lists and dicts, and goes to typst as JSON (through
``sys_inputs``), where it is read as data, never parsed as markup.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lyapforce.analysis.stiffness import STIFFNESS_RANGE
from lyapforce.job import Beyond, JobResult, Run, envelope_scope_text
from lyapforce.presentation.format import certificate_block_name
from lyapforce.report._format import fmt, fmt_interval, fmt_vec
from lyapforce.report.math import MathConversionError, prose, to_typst
from lyapforce.report.wording import (
    CAMPAIGN6_METRICS,
    CAMPAIGN_METRICS,
    CONTROLLER,
    POLYTOPIC_RATE_LABEL,
    RUN_METRICS,
    SCENARIO,
    SIX_DOF_RUN_METRICS,
    block_description,
    campaign_sampled_text,
    design_texts,
    first_block,
    polytopic_status_text,
    simulation_branch_text,
    six_dof_text,
    summary_groups,
    verdict_text,
)
from lyapforce.simulation.approach import SPEED_RANGE
from lyapforce.status import SIMULATED, EnvelopeStatus

__all__ = ["SECTIONS", "build_context", "sym"]

#: (id, title) of every section of a report, in order.
SECTIONS: tuple[tuple[str, str], ...] = (
    ("summary", "Summary"),
    ("problem", "Problem"),
    ("bounds", "Plant bounds"),
    ("derivation", "Derived conditions and errata"),
    ("gains", "Gains, ρ window and margins"),
    ("certificate", "Certificate"),
    ("simulations", "Simulations"),
    ("region", "Certified region"),
    ("beyond", "Beyond the paper"),
    ("envelope", "Envelope"),
    ("reproduce", "Versions and reproduction"),
)

_PACKAGE_LABEL = {"pin": "Pinocchio (pin)", "clarabel": "Clarabel", "cvxpy": "CVXPY", "numpy": "NumPy",
                  "sympy": "SymPy", "scipy": "SciPy"}


def sym(base: str, sub: str = "", sup: str = "") -> dict[str, str]:
    """A symbol as data (base letter, subscript, superscript), rendered by each template.

    Parameters
    ----------
    base : str
        Base letter, e.g. ``"k"``, ``"λ"``.
    sub : str
        Subscript, e.g. ``"P"``.
    sup : str
        Superscript.
    """
    return {"base": base, "sub": sub, "sup": sup}


def _gain_rows(job: JobResult) -> list[dict[str, Any]]:
    g = job.design.gains
    lim = job.problem.limits
    active = set(() if job.design.tuned is None else job.design.tuned.active_limits)
    rows = []
    for key, s, unit in (
        ("kp", sym("k", "P"), "N/m"),
        ("kd", sym("k", "D"), "N·s/m"),
        ("kf", sym("k", "F"), "1"),
        ("ki", sym("k", "I"), "1/s"),
    ):
        r = getattr(lim, key)
        hit = sorted(a for a in active if key in a.replace("limits.", "").split("."))
        rows.append(
            {
                "key": key,
                "symbol": s,
                "value": fmt(getattr(g, key)),
                "unit": unit,
                "min": fmt(r.lo),
                "max": fmt(r.hi),
                "active": ", ".join(hit),
            }
        )
    return rows


def _problem_rows(job: JobResult) -> dict[str, list[dict[str, str]]]:
    p = job.problem
    out: dict[str, list[dict[str, str]]] = {}
    if p.robot is not None:
        r = p.robot
        rows = [{"label": "model", "value": r.name}]
        if r.urdf:
            rows.append({"label": "URDF", "value": r.urdf})
        if r.frame:
            rows.append({"label": "operational frame", "value": r.frame})
        if r.lock:
            vals = r.lock_values or (0.0,) * len(r.lock)
            rows.append(
                {"label": "locked joints", "value": ", ".join(f"{j} = {fmt(v)}" for j, v in zip(r.lock, vals, strict=True))}
            )
        rows.append({"label": "payload", "value": f"{fmt(r.payload)} kg"})
        out["Robot"] = rows
    else:
        out["Robot"] = [
            {
                "label": "model",
                "value": "none: the problem file gives raw bounds; the simulations use the analytic "
                "point model (robot.name = \"point\")",
            }
        ]
    if p.workspace is not None:
        w = p.workspace
        out["Workspace"] = [
            {"label": "box lower corner", "value": f"{fmt_vec(w.lower)} m"},
            {"label": "box upper corner", "value": f"{fmt_vec(w.upper)} m"},
            {"label": "error radius e_max", "value": f"{fmt(w.e_max)} m"},
            {"label": "IK branch", "value": w.branch},
        ]
    env = p.environment
    out["Environment"] = [
        {"label": "normal n (into the surface)", "value": fmt_vec(env.normal)},
        {"label": "plane point x0", "value": f"{fmt_vec(env.point)} m"},
        {"label": "nominal stiffness k", "value": f"{fmt(env.stiffness)} N/m"},
        {"label": "stiffness range [k_min, k_max]", "value": f"[{fmt(env.stiffness_min)}, {fmt(env.stiffness_max)}] N/m"},
    ]
    out["Task"] = [
        {"label": "position set point x_d", "value": f"{fmt_vec(p.task.position)} m"},
        {"label": "desired normal force f_dn", "value": f"{fmt(p.task.force)} N"},
    ]
    if p.six_dof:
        box = p.pose_box()
        c = box.coordinates
        ob = p.workspace.orientation_box if p.workspace is not None else None
        out["Orientation (6-DOF: position and orientation)"] = [
            {"label": "coordinates", "value": "x = (p, L·φ), R = exp([φ]×) R₀: p the tool frame's origin (m), "
             "φ the rotation vector of R R₀ᵀ (rad)"},
            {"label": "length scale L", "value": f"{fmt(c.length_scale)} m"},
            {"label": "reference orientation R₀ (rotation vector)", "value": f"{fmt_vec(c.reference_orientation)} rad"},
            {"label": "orientation box of φ", "value": "—" if ob is None else
             ", ".join(f"[{fmt(lo)}, {fmt(hi)}]" for lo, hi in ob) + " rad"},
            {"label": "orientation set point φ_d (relative to R₀)",
             "value": f"{fmt_vec(p.task.orientation or (0.0, 0.0, 0.0))} rad"},
            {"label": "rotational stiffness k_P·L² near φ = φ_d",
             "value": f"{fmt(job.design.gains.kp * c.length_scale ** 2)} N·m/rad"},
            {"label": "rotational damping k_D·L² near φ = φ_d",
             "value": f"{fmt(job.design.gains.kd * c.length_scale ** 2)} N·m·s/rad"},
        ]
    out["Design and simulation"] = [
        {"label": "required robustness factor γ_min", "value": fmt(p.design.robustness_min)},
        {"label": "fixed ρ", "value": "chosen by the design" if p.design.rho is None else f"{fmt(p.design.rho)} 1/s"},
        {"label": "simulated time", "value": _duration_text(job)},
        {"label": "controller sample period T", "value": "continuous" if p.simulation.sample_period == 0 else f"{fmt(p.simulation.sample_period)} s"},
    ]
    return out


def _duration_text(job: JobResult) -> str:
    asked = job.problem.simulation.duration
    ran = job.settings.duration if job.settings is not None else None
    if ran is None or ran == asked:
        return f"{fmt(asked)} s per run"
    return f"{fmt(ran)} s per run (quick mode; the problem asks {fmt(asked)} s)"


def _bounds(job: JobResult) -> dict[str, Any]:
    pbounds = job.bounds
    br, pb = pbounds.result, pbounds.plant
    given = job.problem.bounds is not None
    rows = []
    for key, s, value, at in (
        ("lambda_min", sym("λ", "m"), pb.lambda_min, br.lambda_min_at),
        ("lambda_max", sym("λ", "M"), pb.lambda_max, br.lambda_max_at),
        ("phi", sym("Φ"), pb.phi, br.phi_at),
    ):
        rows.append(
            {
                "key": key,
                "symbol": s,
                "value": fmt(value),
                "unit": "kg",
                "x": fmt_vec(at.x) if at is not None else "—",
                "q": fmt_vec(at.q) if at is not None else "—",
                "branch": at.branch if at is not None and at.branch else "—",
            }
        )
    return {
        "rows": rows,
        "kind": str(pbounds.kind),
        "source": pb.source,
        "robot": "—" if given or not br.robot else str(br.robot),
        "sigma_min_j": fmt(br.sigma_min_J, unit="m/rad"),  # as `lyapforce bounds` prints it
        "samples": str(br.samples) if br.samples else "—",
        "safety_factor": fmt(br.safety_factor),
    }


def _metric_table(runs: tuple[Run, ...]) -> dict[str, Any]:
    """Metrics as rows and runs as columns (a few runs, many metrics)."""
    columns = [
        {"scenario": SCENARIO.get(run.scenario, run.scenario), "controller": CONTROLLER.get(run.controller, run.controller)}
        for run in runs
    ]
    rows = [
        {"name": "converged to x∞, f_d", "unit": "", "cells": [fmt(run.converged) for run in runs]},
        {"name": "lost contact", "unit": "", "cells": [fmt(run.lost_contact) for run in runs]},
    ]
    six = any(run.six_dof for run in runs)
    for attr, label, unit in RUN_METRICS:
        if six and attr == "distance_to_equilibrium":
            label = "distance to x∞ (12) in x = (p, L·φ)"
        rows.append({"name": label, "unit": unit, "cells": [fmt(getattr(run.metrics, attr)) for run in runs]})
    if six:
        for attr, label, unit in SIX_DOF_RUN_METRICS:
            rows.append({"name": label, "unit": unit,
                         "cells": [fmt(getattr(run.summary, attr)) if run.six_dof else "—" for run in runs]})
    return {"columns": columns, "rows": rows}


def _share(count: int, share: float) -> str:
    return f"{count} points: {fmt(100.0 * share, 3)} % of the stable set"


def _period_text(limit: Any) -> str:
    """The largest stable T, said as a lower bound when no loss was found up to the scan's end."""
    if limit is None:
        return fmt(None)
    if limit.outside is None:
        return f"at least {fmt(limit.max_period)} (no loss of stability up to the end of the scan)"
    return fmt(limit.max_period)


def _beyond(job: JobResult) -> dict[str, Any] | None:
    """Section "Beyond the paper" (issue 7): four groups of label/value rows, all formatted here."""
    b: Beyond | None = job.beyond
    if b is None:
        return None
    rc, lv, pc, roa = b.comparison, b.linearized, b.polytopic, b.attraction
    grid = f"{rc.grid.kp.size} × {rc.grid.kd.size} = {rc.grid.size} points"
    exact = [
        {"label": "(k_P, k_D) grid of the certified region (section 8)", "value": grid},
        {"label": "stable: Routh–Hurwitz, for every B = βI with β ≤ λ_M and k ≤ k_max (exact)", "value": f"{rc.stable_count} points"},
        {"label": f"certified by (41)–(43) with Φ = {fmt(job.bounds.plant.phi)} kg", "value": _share(rc.certified_count, rc.certified_share)},
        {"label": "certified by (41)–(43) with Φ = 0 (their verdict on the linearised loop)", "value": _share(rc.certified_linear_count, rc.certified_linear_share)},
        {"label": "certified but not stable (must be 0)", "value": str(rc.certified_unstable)},
        {"label": "linearised loop at the chosen gains, B in [λ_m, λ_M], k in [k_min, k_max]", "value": "stable" if lv.stable else "UNSTABLE"},
        # the decay rate tune prints, from the same samples (one number, one sample count)
        ({"label": f"worst-case linearised decay rate over {job.decay_rate.samples} (B, k) samples "
                   "(1/s; −max Re λ)", "value": fmt(job.decay_rate.rate)}
         if job.decay_rate is not None else
         {"label": f"largest real part of a pole, worst over {lv.samples} (B, k) samples (1/s)",
          "value": fmt(lv.max_real_part)}),
        {"label": "closed-form Routh–Hurwitz verdict for B = βI", "value": "stable" if lv.isotropic_exact else "UNSTABLE"},
    ]
    ok = pc is not None and pc.certified
    polytopic = [
        {"label": "SDP feasible for the chosen gains (numpy re-check passed)", "value": fmt(None if pc is None else pc.certified)},
        {"label": POLYTOPIC_RATE_LABEL.get(b.polytopic_scope.inertia, POLYTOPIC_RATE_LABEL["isotropic"]) + " (1/s)",
         "value": fmt(pc.alpha if ok else None)},
        {"label": "re-check: smallest eigenvalue of P over its largest, worst vertex (> 0)", "value": fmt(pc.recheck_min_eig_P if ok else None)},
        {"label": "re-check: largest eigenvalue of a vertex LMI over its largest magnitude (< 0)", "value": fmt(pc.recheck_max_eig_lmi if ok else None)},
        {"label": "solver and Lyapunov family", "value": polytopic_status_text(pc)},
        {"label": "grid gains the SDP certifies that (41)–(43) do not", "value": b.polytopic_region},
    ]
    e_max = f"{fmt(b.e_max)} m" + (" (assumed: the problem gives raw bounds, no workspace)" if b.e_max_assumed else "")
    roa_rows = [
        {"label": "error radius e_max over which Φ (28) holds", "value": e_max},
        {"label": "ρ of the level set (1/s)", "value": fmt(None if roa is None else roa.rho)},
        {"label": "level c* = ½(k_P − ρ²λ_M) e_max² (J)", "value": fmt(None if roa is None else roa.level)},
        {"label": "guaranteed ‖e(0)‖ at rest, any direction (m)", "value": fmt(None if roa is None else roa.guaranteed_error)},
        {"label": "guaranteed ‖e(0)‖ at rest, in the plane (m)", "value": fmt(None if roa is None else roa.guaranteed_error_tangential)},
        {"label": "guaranteed ‖ẋ(0)‖ at zero error (m/s)", "value": fmt(None if roa is None else roa.guaranteed_speed)},
    ]
    sampled = [
        {"label": "the controller's period T (s)", "value": "continuous (T = 0)" if b.sample_period == 0 else fmt(b.sample_period)},
        {"label": "the digital loop", "value": "continuous-time controller" if b.digital_loop is None
         else b.digital_loop.describe()},
        {"label": "largest stable T of this digital loop (s)" if b.sample_period > 0 else
         "largest stable T, were this continuous law run as a digital loop (s)", "value": _period_text(b.period_limit)},
        {"label": "largest stable T of this loop with a one-sample computation delay (s)" if b.sample_period > 0
         else "the same with a one-sample computation delay (s)",
         "value": _period_text(b.period_limit_delay)},
    ]
    return {
        "scopes": {
            "exact": b.exact_scope.describe(),
            "linearized": b.linearized_scope.describe(),
            "polytopic": b.polytopic_scope.describe(),
            "roa": b.attraction_scope.describe(),
            "sampled": b.sampled_scope.describe(),
        },
        "exact": exact,
        "polytopic": polytopic,
        "roa": roa_rows,
        "sampled": sampled,
        "share": f"{fmt(100.0 * rc.certified_share, 3)} %",
        "share_linear": f"{fmt(100.0 * rc.certified_linear_share, 3)} %",
        "notes": [prose(n) for n in b.notes],
    }


def _typst_or_empty(latex: str) -> str:
    """Typst math for the PDF, or ``""`` (the template then prints the plain-text form)."""
    if not latex:
        return ""
    try:
        return to_typst(latex)
    except MathConversionError:
        return ""


def _envelope(job: JobResult) -> dict[str, Any] | None:
    """Section "Envelope": the three numbers with their scope, the checks and the notes, formatted."""
    env = job.envelope
    if env is None:
        return None
    ks, a = env.k_max_sampled, env.approach
    kc = env.k_max_continuous
    T = env.sample_period
    continuous = (fmt(kc) if kc is not None else
                  "none: stable at every k > 0 (k'_F k_D ≥ λ_M k_I)")
    sampled = {
        EnvelopeStatus.BOUNDED: fmt(ks.k_max),
        EnvelopeStatus.NOT_APPLICABLE: "not applicable: continuous-time controller",
        EnvelopeStatus.STABLE_OVER_RANGE: f"none up to {fmt(STIFFNESS_RANGE[1])} N/m "
        "(stable over the whole range scanned)",
        EnvelopeStatus.UNSTABLE: f"0: unstable already at k = {fmt(STIFFNESS_RANGE[0])} N/m",
    }.get(ks.status, fmt(ks.k_max))
    if a.status is EnvelopeStatus.FAILS_SLOWEST:
        speed = f"none: at {fmt(SPEED_RANGE[0])} m/s already, β = {fmt(a.worst_beta)} kg, k = {fmt(a.worst_stiffness)} N/m {a.failure}"
    elif a.status is EnvelopeStatus.ABOVE_RANGE:
        speed = f"{fmt(a.speed_max)} or more (every speed scanned passes)"
    else:
        speed = fmt(a.speed_max)
    mf = "" if a.max_force is None else f" and peak force ≤ design.max_force = {fmt(a.max_force)} N"
    # Labels in words: the JSON keys (k_max_continuous, k_max_sampled, approach_speed_max) are
    # for programs, not for a reader of the report.
    numbers = [
        {"id": "envelope-k-continuous",
         "label": "largest stiffness, continuous loop: the largest k for which the linearised "
         "continuous-time loop is stable, Routh–Hurwitz in closed form, worst at β = λ_M (N/m)",
         "value": continuous},
        {"id": "envelope-k-sampled",
         # the loop's one sentence (DigitalLoop.describe), as every digital figure names it
         "label": (f"largest stiffness, {env.loop.describe()[:-1]}: the same for the sampled loop (exact "
                   "zero-order hold; first loss on a scan in k, then bisection) (N/m)") if T > 0 else
                  "largest stiffness, digital loop: none, the controller is continuous-time (N/m)",
         "value": sampled},
        {"id": "envelope-speed",
         "label": f"largest approach speed without bounce: the fastest set-point approach with no loss "
         f"of contact after the impact{mf}, worst over k in [{fmt(env.stiffness_range[0])}, "
         f"{fmt(env.stiffness_range[1])}] N/m and β in [{fmt(env.lambda_min)}, {fmt(env.lambda_max)}] kg, "
         f"{a.integral} integral (m/s)",
         "value": speed},
    ]
    checks = [
        {"speed": fmt(c.speed), "predicted": "passes" if c.predicted_ok else "fails",
         "peak": fmt(c.peak_force), "losses": str(c.contact_losses),
         "outcome": "passes" if c.ok else "fails", "agrees": fmt(c.agrees)}
        for c in env.checks
    ]
    caption = (
        "Peak normal force (left) and overshoot ratio peak/f_d (right) after the impact, from the "
        f"exact response of the linearised normal loop at β = λ_M = {fmt(env.lambda_max)} kg "
        f"({a.integral} integral), against the surface stiffness (log axis, foam to steel) and the "
        "set-point approach speed. Hatched: loses contact; blank: the digital loop is unstable; "
        "dotted: the problem's [k_min, k_max]; vertical line: the largest stiffness of the digital "
        "loop; horizontal line: the largest approach speed without bounce."
    )
    return {
        "summary": env.summary(plain=False),
        "scope": envelope_scope_text(env, job.envelope_scope),
        "numbers": numbers,
        "checks": checks,
        "caption": caption,
        "notes": list(env.notes),
    }


def _scaled_min(cert: Any, name: str) -> float | None:
    """Smallest eigenvalue of the Jacobi-scaled matrix, as the certificate computed it."""
    ev = cert.scaled_eigenvalues.get(name)
    return None if ev is None or not len(ev) else float(np.min(ev))


def _campaign(job: JobResult) -> dict[str, Any] | None:
    """The Monte-Carlo campaign's summary (None without a campaign)."""
    if job.campaign is None:
        return None
    c = job.campaign
    sm = c.summary
    return {
        "runs": str(sm.runs),
        "successes": str(sm.successes),
        "success_rate": f"{fmt(100.0 * sm.success_rate, 3)} %",
        "criteria": sm.criteria,
        "sampled": campaign_sampled_text(c),
        "seconds": fmt(c.wall_time, 3),
        "worst": [{"name": label, "value": fmt(getattr(sm, attr)), "unit": unit}
                  for attr, label, unit in (CAMPAIGN6_METRICS if getattr(c, "dof", 3) == 6 else CAMPAIGN_METRICS)],
    }


def _region(job: JobResult) -> dict[str, Any] | None:
    """The certified (k_P, k_D) region's grid and chosen point (None without a region)."""
    if job.region is None:
        return None
    r = job.region
    return {
        "kf": fmt(r.grid.kf),
        "ki": fmt(r.grid.ki),
        "kp": fmt(r.chosen[0]),
        "kd": fmt(r.chosen[1]),
        "points": f"{r.grid.kp.size} × {r.grid.kd.size}",
        "gamma": fmt(r.robustness_min),
    }


def _derivation(job: JobResult) -> dict[str, Any]:
    """The derivation section: conditions (41)-(43), the ρ window, printed vs derived equations."""
    return {
        "conditions": [{"eq": eq, "latex": tex} for eq, tex in job.derivation.conditions],
        "window": [{"side": s, "eq": eq, "latex": tex} for s, eq, tex in job.derivation.rho_window],
        "equations": [
            {
                "eq": e.eq,
                "agrees": e.agrees,
                "verdict": "agrees" if e.agrees else "ERRATUM",
                "printed": prose(e.printed),
                "derived": prose(e.derived),
                "printed_latex": e.printed_latex,
                "derived_latex": e.derived_latex,
                "printed_typst": _typst_or_empty(e.printed_latex),
                "derived_typst": _typst_or_empty(e.derived_latex),
                "note": prose(e.note),
                "assumption": prose(e.assumption),
            }
            for e in job.derivation.equations
        ],
        "errata": sum(not e.agrees for e in job.derivation.equations),
    }


def _design(job: JobResult, texts: dict[str, Any]) -> dict[str, Any]:
    """The design section: gains, ρ, the conditions' slacks, the margins and the design texts."""
    d = job.design
    chk = d.check
    return {
        "origin": d.source.origin,
        "certified": fmt(d.certified),
        "gains": _gain_rows(job),
        "rho": fmt(d.rho),
        "rho_interval": fmt_interval(chk.rho_interval),
        "conditions": [
            {"eq": eq, "holds": fmt(c.holds), "slack": fmt(c.slack), "relative": fmt(c.relative_slack)}
            for eq, c in sorted(chk.conditions.items())
        ],
        "margins": [
            {"name": "dissipation margin μ (smallest eigenvalue of Q₃₈ at ρ; mixed units)", "value": fmt(chk.margins.dissipation)},
            {"name": "dissipation margin in (ẋ, ρe) coordinates (N·s/m)", "value": fmt(chk.margins.dissipation_scaled)},
            {"name": "robustness factor γ* (λ_M and Φ may both grow by this factor)", "value": fmt(chk.margins.robustness)},
            {"name": "required robustness factor γ_min", "value": fmt(job.problem.design.robustness_min)},
            {"name": "force-loop rate ω = k_I/(1 + k_F) (1/s)", "value": fmt(job.force_rate)},
            {"name": "worst-case decay rate of the linearised loop over sampled SPD B in [λ_m, λ_M], B and k frozen in time (1/s; a search, not a proof)",
             "value": fmt(None if job.decay_rate is None else job.decay_rate.rate)},
        ],
        "objective": texts["objective"],
        "active_limits": texts["active_limits"],
        "solver": texts["solver"],
        "sampled": texts["sampled"],
    }


def _certificate(job: JobResult) -> dict[str, Any]:
    """The certificate section: ρ, the numeric re-check and the eigenvalues of each block."""
    cert = job.design.check.certificate
    m = 6 if job.problem.six_dof else 3
    return {
        "rho": fmt(cert.rho),
        "verified": fmt(not job.certificate_failures),
        "rtol": fmt(cert.rtol),
        "sdot": [{"name": str(n), "value": fmt(v)} for n, v in cert.sdot_coefficient.items()],
        "failures": [prose(f) for f in job.certificate_failures],
        "blocks": [
            {
                "name": certificate_block_name(str(name), m),
                "description": block_description(str(name), m),
                "eigenvalues": ", ".join(fmt(v) for v in np.sort(np.asarray(ev, dtype=float))),
                "min": fmt(float(np.min(ev)) if len(ev) else None),
                "scaled_min": fmt(_scaled_min(cert, name)),
                "positive": fmt(not any(f.startswith(f"{name} ") for f in job.certificate_failures)),
            }
            for name, ev in cert.eigenvalues.items()
        ],
    }


def _simulations(job: JobResult) -> dict[str, Any]:
    """The simulations section: the metric table, the branch simulated, scenarios and campaign."""
    runs_by_scenario: dict[str, list[str]] = {}
    for i, run in enumerate(job.runs):
        runs_by_scenario.setdefault(run.scenario, []).append(str(i))
    return {
        "table": _metric_table(job.runs),
        "six_dof": any(r.six_dof for r in job.runs),
        "branch": simulation_branch_text(job) or "—",
        "scenarios": list(runs_by_scenario),
        "campaign": _campaign(job),
    }


def _simulation_scope(job: JobResult) -> str:
    """The runs' scope, and the digital loop they ran (the sentence every digital figure names)."""
    text = (job.runs[0].scope if job.runs else SIMULATED).describe()
    loop = None if job.beyond is None else job.beyond.digital_loop
    return text if loop is None else f"{text} Each run's {loop.describe()}"


def build_context(job: JobResult) -> dict[str, Any]:
    """Turn a job result into the report's view model: one entry per report section.

    Parameters
    ----------
    job : JobResult
        The computed job.

    Returns
    -------
    dict
        JSON-ready: str, bool, int, list and dict only.
    """
    texts = design_texts(job)
    verdict = verdict_text(job)
    return {
        "summary": summary_groups(job),
        "first_block": first_block(job),
        "scope": job.scope.describe(),
        "simulation_scope": _simulation_scope(job),
        "sections": [{"id": i, "title": t} for i, t in SECTIONS],
        "name": job.problem.name,
        "description": job.problem.description,
        "source": job.source,
        "created": job.created,
        "quick": job.quick,
        "command": job.command,
        "certified": job.certified,
        "verdict": verdict,
        "six_dof": six_dof_text(job) or None,
        "problem": [{"title": k, "rows": v} for k, v in _problem_rows(job).items()],
        "bounds": _bounds(job),
        "derivation": _derivation(job),
        "design": _design(job, texts),
        "certificate": _certificate(job),
        "simulations": _simulations(job),
        "region": _region(job),
        "beyond": _beyond(job),
        "envelope": _envelope(job),
        "versions": [{"name": _PACKAGE_LABEL.get(n, n), "version": v} for n, v in job.versions],
        "timings": [{"stage": _stage_label(job, s), "seconds": fmt(t, 3)} for s, t in job.timings],
        "total_seconds": fmt(job.total_seconds, 3),
        "notes": [prose(n) for n in job.notes],
    }


def _stage_label(job: JobResult, stage: str) -> str:
    """A timing row's label; stages that ran at the same time say so (the total counts them once)."""
    sb = job.side_by_side
    if sb is None or stage not in sb.stages or sb.processes < 2:
        return stage
    return f"{stage} (side by side on {sb.processes} processes)"

