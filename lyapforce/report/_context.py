"""The report's view model: a :class:`~lyapforce.job.JobResult` as plain, formatted strings.

Both renderers read the same dictionary, so the HTML and the PDF print the same digits.
It holds only str, bool, int, lists and dicts, and goes to typst as JSON (through
``sys_inputs``), where it is read as data, never parsed as markup.
"""

from __future__ import annotations

from typing import Any

from ..job import BeyondSummary, JobResult, RunSummary
from ._format import fmt, fmt_interval, fmt_vec
from .wording import CONTROLLER as _CONTROLLER
from .wording import POLYTOPIC_RATE_LABEL, summary_groups, verdict_text
from .wording import SCENARIO as _SCENARIO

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
    active = set(job.design.active_limits)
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
    b = job.bounds
    where = {e.quantity: e for e in b.extrema}
    rows = []
    for key, s, value in (
        ("lambda_min", sym("λ", "m"), b.lambda_min),
        ("lambda_max", sym("λ", "M"), b.lambda_max),
        ("phi", sym("Φ"), b.phi),
    ):
        e = where.get(key)
        rows.append(
            {
                "key": key,
                "symbol": s,
                "value": fmt(value),
                "unit": "kg",
                "x": fmt_vec(e.x) if e is not None and e.x is not None else "—",
                "q": fmt_vec(e.q) if e is not None and e.q is not None else "—",
            }
        )
    return {
        "rows": rows,
        "kind": b.kind,
        "source": b.source,
        "robot": b.robot or "—",
        "sigma_min_j": fmt(b.sigma_min_j),
        "samples": "—" if b.samples is None else str(b.samples),
        "safety_factor": fmt(b.safety_factor),
    }


def _metric_table(runs: tuple[RunSummary, ...]) -> dict[str, Any]:
    """Metrics as rows and runs as columns (a few runs, many metrics)."""
    names: list[tuple[str, str]] = []
    for run in runs:
        for m in run.metrics:
            if (m.name, m.unit) not in names:
                names.append((m.name, m.unit))
    columns = [
        {"scenario": _SCENARIO.get(run.scenario, run.scenario), "controller": _CONTROLLER.get(run.controller, run.controller)}
        for run in runs
    ]
    by_run = [{(m.name, m.unit): m for m in run.metrics} for run in runs]
    rows = [
        {"name": "converged to x∞, f_d", "unit": "", "cells": [fmt(run.converged) for run in runs]},
        {"name": "lost contact", "unit": "", "cells": [fmt(run.lost_contact) for run in runs]},
    ]
    for key in names:
        rows.append(
            {"name": key[0], "unit": key[1], "cells": [fmt(by[key].value) if key in by else "—" for by in by_run]}
        )
    return {"columns": columns, "rows": rows}


def _share(count: int, share: float) -> str:
    return f"{count} points: {fmt(100.0 * share, 3)} % of the stable set"


def _beyond(job: JobResult) -> dict[str, Any] | None:
    """Section "Beyond the paper" (issue 7): four groups of label/value rows, all formatted here."""
    b: BeyondSummary | None = job.beyond
    if b is None:
        return None
    r = job.region
    grid = f"{b.grid_points} points" if r is None else f"{len(r.kp)} × {len(r.kd)} = {b.grid_points} points"
    exact = [
        {"label": "(k_P, k_D) grid of the certified region (section 8)", "value": grid},
        {"label": "stable: Routh–Hurwitz, for every B = βI with β ≤ λ_M and k ≤ k_max (exact)", "value": f"{b.stable_count} points"},
        {"label": f"certified by (41)–(43) with Φ = {fmt(job.bounds.phi)} kg", "value": _share(b.certified_count, b.certified_share)},
        {"label": "certified by (41)–(43) with Φ = 0 (their verdict on the linearised loop)", "value": _share(b.certified_linear_count, b.certified_linear_share)},
        {"label": "certified but not stable (must be 0)", "value": str(b.certified_unstable)},
        {"label": "linearised loop at the chosen gains, B in [λ_m, λ_M], k in [k_min, k_max]", "value": "stable" if b.linearized_stable else "UNSTABLE"},
        {"label": f"largest real part of a pole, worst over {b.linearized_samples} (B, k) samples (1/s)", "value": fmt(b.max_real_part)},
        {"label": "closed-form Routh–Hurwitz verdict for B = βI", "value": "stable" if b.isotropic_exact else "UNSTABLE"},
    ]
    polytopic = [
        {"label": "SDP feasible for the chosen gains (numpy re-check passed)", "value": fmt(b.polytopic_certified)},
        {"label": POLYTOPIC_RATE_LABEL.get(b.polytopic_scope.inertia, POLYTOPIC_RATE_LABEL["isotropic"]) + " (1/s)",
         "value": fmt(b.polytopic_decay_rate)},
        {"label": "re-check: smallest eigenvalue of P over its largest, worst vertex (> 0)", "value": fmt(b.polytopic_recheck_min_eig_p)},
        {"label": "re-check: largest eigenvalue of a vertex LMI over its largest magnitude (< 0)", "value": fmt(b.polytopic_recheck_max_eig_lmi)},
        {"label": "solver and Lyapunov family", "value": b.polytopic_status or "—"},
        {"label": "grid gains the SDP certifies that (41)–(43) do not", "value": b.polytopic_region},
    ]
    e_max = f"{fmt(b.e_max)} m" + (" (assumed: the problem gives raw bounds, no workspace)" if b.e_max_assumed else "")
    roa = [
        {"label": "error radius e_max over which Φ (28) holds", "value": e_max},
        {"label": "ρ of the level set (1/s)", "value": fmt(b.roa_rho)},
        {"label": "level c* = ½(k_P − ρ²λ_M) e_max² (J)", "value": fmt(b.roa_level)},
        {"label": "guaranteed ‖e(0)‖ at rest, any direction (m)", "value": fmt(b.guaranteed_error)},
        {"label": "guaranteed ‖e(0)‖ at rest, in the plane (m)", "value": fmt(b.guaranteed_error_tangential)},
        {"label": "guaranteed ‖ẋ(0)‖ at zero error (m/s)", "value": fmt(b.guaranteed_speed)},
    ]
    sampled = [
        {"label": "the controller's period T (s)", "value": "continuous (T = 0)" if b.sample_period == 0 else fmt(b.sample_period)},
        {"label": "largest stable T, zero-order hold (s)", "value": fmt(b.max_period)},
        {"label": "largest stable T, zero-order hold and a one-sample delay (s)", "value": fmt(b.max_period_delay)},
    ]
    return {
        "scopes": {
            "exact": b.exact_scope.describe(),
            "linearized": b.linearized_scope.describe(),
            "polytopic": b.polytopic_scope.describe(),
            "roa": (b.roa_scope or job.scope).describe(),
            "sampled": b.sampled_scope.describe(),
        },
        "exact": exact,
        "polytopic": polytopic,
        "roa": roa,
        "sampled": sampled,
        "share": f"{fmt(100.0 * b.certified_share, 3)} %",
        "share_linear": f"{fmt(100.0 * b.certified_linear_share, 3)} %",
        "notes": list(b.notes),
    }


def build_context(job: JobResult) -> dict[str, Any]:
    """Turn a job result into the report's view model.

    Parameters
    ----------
    job : JobResult
        The computed job.

    Returns
    -------
    dict
        JSON-ready: str, bool, int, list and dict only.
    """
    d = job.design
    cert = job.certificate
    verdict = verdict_text(job)
    runs_by_scenario: dict[str, list[str]] = {}
    for i, run in enumerate(job.runs):
        runs_by_scenario.setdefault(run.scenario, []).append(str(i))
    campaign = None
    if job.campaign is not None:
        c = job.campaign
        campaign = {
            "runs": str(c.runs),
            "successes": str(c.successes),
            "success_rate": f"{fmt(100.0 * c.success_rate, 3)} %",
            "criteria": c.criteria,
            "sampled": c.sampled,
            "seconds": fmt(c.seconds, 3),
            "worst": [{"name": m.name, "value": fmt(m.value), "unit": m.unit} for m in c.worst],
        }
    region = None
    if job.region is not None:
        r = job.region
        region = {
            "kf": fmt(r.kf),
            "ki": fmt(r.ki),
            "kp": fmt(r.chosen[0]),
            "kd": fmt(r.chosen[1]),
            "points": f"{len(r.kp)} × {len(r.kd)}",
            "gamma": fmt(r.robustness_min),
        }
    beyond = _beyond(job)
    return {
        "summary": summary_groups(job),
        "scope": job.scope.describe(),
        "sections": [{"id": i, "title": t} for i, t in SECTIONS],
        "name": job.problem.name,
        "description": job.problem.description,
        "source": job.source,
        "created": job.created,
        "quick": job.quick,
        "command": job.command,
        "certified": bool(d.certified and cert.verified),
        "verdict": verdict,
        "problem": [{"title": k, "rows": v} for k, v in _problem_rows(job).items()],
        "bounds": _bounds(job),
        "derivation": {
            "conditions": [{"eq": eq, "latex": tex} for eq, tex in job.derivation.conditions],
            "window": [{"side": s, "eq": eq, "latex": tex} for s, eq, tex in job.derivation.rho_window],
            "equations": [
                {
                    "eq": e.eq,
                    "agrees": e.agrees,
                    "verdict": "agrees" if e.agrees else "ERRATUM",
                    "printed": e.printed,
                    "derived": e.derived,
                    "printed_latex": e.printed_latex,
                    "derived_latex": e.derived_latex,
                    "note": e.note,
                    "assumption": e.assumption,
                }
                for e in job.derivation.equations
            ],
            "errata": sum(not e.agrees for e in job.derivation.equations),
        },
        "design": {
            "origin": d.origin,
            "certified": fmt(d.certified),
            "gains": _gain_rows(job),
            "rho": fmt(d.rho),
            "rho_interval": fmt_interval(d.rho_interval),
            "conditions": [
                {"eq": c.eq, "holds": fmt(c.holds), "slack": fmt(c.slack), "relative": fmt(c.relative_slack)}
                for c in d.conditions
            ],
            "margins": [
                {"name": "dissipation margin μ (smallest eigenvalue of Q38 at ρ; mixed units)", "value": fmt(d.dissipation_margin)},
                {"name": "dissipation margin in (ẋ, ρe) coordinates (N·s/m)", "value": fmt(d.dissipation_scaled)},
                {"name": "robustness factor γ* (λ_M and Φ may both grow by this factor)", "value": fmt(d.robustness)},
                {"name": "required robustness factor γ_min", "value": fmt(d.robustness_min)},
                {"name": "force-loop rate ω = k_I/(1 + k_F) (1/s)", "value": fmt(d.force_rate)},
                {"name": "worst-case decay rate of the linearised loop over sampled SPD B in [λ_m, λ_M], B and k frozen in time (1/s; a search, not a proof)", "value": fmt(d.decay_rate)},
            ],
            "objective": d.objective,
            "active_limits": ", ".join(d.active_limits) or "none",
            "solver": d.solver or "—",
            "sampled": d.sampled or "—",
        },
        "certificate": {
            "rho": fmt(cert.rho),
            "verified": fmt(cert.verified),
            "rtol": fmt(cert.rtol),
            "sdot": [{"name": n, "value": fmt(v)} for n, v in cert.sdot_coefficients],
            "failures": list(cert.failures),
            "blocks": [
                {
                    "name": b.name,
                    "description": b.description,
                    "eigenvalues": ", ".join(fmt(v) for v in b.eigenvalues),
                    "min": fmt(min(b.eigenvalues) if b.eigenvalues else None),
                    "scaled_min": fmt(b.scaled_min),
                    "positive": fmt(b.positive),
                }
                for b in cert.blocks
            ],
        },
        "simulations": {
            "table": _metric_table(job.runs),
            "scenarios": list(runs_by_scenario),
            "campaign": campaign,
        },
        "region": region,
        "beyond": beyond,
        "versions": [{"name": _PACKAGE_LABEL.get(n, n), "version": v} for n, v in job.versions],
        "timings": [{"stage": s, "seconds": fmt(t, 3)} for s, t in job.timings],
        "total_seconds": fmt(sum(t for _, t in job.timings), 3),
        "notes": list(job.notes),
    }
