"""``lyapforce repair``: the nearest certified gains to a given set, and what changed.

Bounds come either from a problem file (its ``[bounds]`` table, or computed from its
``[robot]`` and ``[workspace]``; its limits and stiffness range are used too) or from the
``--lambda-max``/``--phi`` flags. A thin layer over :func:`lyapforce.synthesis.repair`.
"""

from __future__ import annotations

import warnings
from typing import Annotated

import typer

from ..errors import SolverInaccurateWarning
from ..spec import Gains, PlantBounds, load_problem, to_dict
from ..synthesis import REPAIR_DISTANCE, RepairResult, repair
from ..workflow import GAIN_NAMES, problem_bounds
from ._common import (
    JsonFlag,
    KdOpt,
    KfOpt,
    KiOpt,
    KMaxOpt,
    KMinOpt,
    KpOpt,
    LambdaMaxOpt,
    LambdaMinOpt,
    PhiOpt,
    ProblemArg,
    QuietFlag,
    emit_json,
    fail,
    gain_flags,
    guarded,
    num,
    with_overrides,
)

__all__ = ["register", "render_repair", "repair_command"]



def render_repair(res: RepairResult) -> str:
    """Human-readable summary of a :class:`~lyapforce.synthesis.RepairResult`.

    Parameters
    ----------
    res : RepairResult
        The result.

    Returns
    -------
    str
    """
    before = res.original_check
    lines = [
        f"given gains: {'certified' if before.certified else 'NOT certified'}"
        + ("" if before.certified else f" ({before.reason.split(';')[0]})"),
    ]
    if res.note:
        lines.append(res.note)
    lines += ["", "gain   before          after           relative change"]
    unit = {"kp": "N/m", "kd": "N·s/m", "kf": "", "ki": "1/s"}
    for c in res.changes:
        rel = f"{100 * c.relative_change:+.3g} %" + (" (of 1+k_F)" if c.name == "kf" else "")
        lines.append(
            f"{c.name:<6} {num(c.before):<15} {num(c.after):<15} {rel if c.changed else 'unchanged'}  {unit[c.name]}"
        )
    m = res.check.margins
    lines += [
        "",
        f"distance ({res.norm} of relative changes): {num(res.distance)}",
        f"distance: {REPAIR_DISTANCE}",
        f"certified at ρ = {num(res.rho)} 1/s for λ_M, Φ x {num(res.robustness_required)}",
        f"new margins: μ = {num(m.dissipation)} (mixed units), μ_s = {num(m.dissipation_scaled)} N·s/m, "
        f"γ* = {num(m.robustness)}",
        f"solver: {res.stats.solver}, {res.stats.solves} SDPs, wall {res.stats.wall_time:.3g} s"
        + (
            "; statuses: " + ", ".join(f"{k} x{v}" for k, v in res.stats.status_counts.items())
            if res.stats.status_counts
            else ""
        ),
    ]
    if res.inaccurate:
        lines.append("WARNING: the repair rests on inaccurate or unresolved solves (it is still certified):")
    lines += [f"  note: {n}" for n in res.stats.notes]
    return "\n".join(lines)


@guarded
def repair_command(
    problem: ProblemArg = None,
    kp: KpOpt = None,
    kd: KdOpt = None,
    kf: KfOpt = None,
    ki: KiOpt = None,
    lambda_max: LambdaMaxOpt = None,
    phi: PhiOpt = None,
    lambda_min: LambdaMinOpt = None,
    k_min: KMinOpt = None,
    k_max: KMaxOpt = None,
    robustness: Annotated[float | None, typer.Option(
        "--robustness",
        help="Certify with λ_M and Φ times this (>= 1); default: the problem's design.robustness_min, else 1.",
    )] = None,
    norm: Annotated[str, typer.Option("--norm", help="l1 (few gains change), l2 or linf.")] = "l1",
    as_json: JsonFlag = False,
    quiet: QuietFlag = False,
) -> None:
    """The nearest certified gains (relative distance, k_F measured as 1 + k_F).

    Gains to repair: the flags, else the problem's [gains]. Bounds: --lambda-max/--phi, else
    the problem's [bounds] or those computed from its robot and workspace; the problem's
    limits and stiffness range are used too.
    """
    given = gain_flags(kp, kd, kf, ki)
    limits = None
    stiffness = None
    if problem is not None:
        prob = with_overrides(load_problem(problem), lambda_max=lambda_max, phi=phi,
                              lambda_min=lambda_min, k_min=k_min, k_max=k_max)
        bounds = problem_bounds(prob, show_progress=False if (quiet or as_json) else None).plant
        limits = prob.limits
        stiffness = (prob.environment.stiffness_min, prob.environment.stiffness_max)
        if robustness is None:
            robustness = prob.design.robustness_min
        if prob.gains is not None:
            given = {**to_dict(prob.gains), **given}
    else:
        if lambda_max is None or phi is None:
            fail("give a PROBLEM.toml or both --lambda-max and --phi.")
        bounds = PlantBounds(lambda_max=lambda_max, phi=phi, lambda_min=lambda_min)
        if (k_min is None) != (k_max is None):
            fail("give both --k-min and --k-max (the stiffness range, N/m); for a single stiffness give the same value twice.")
        if k_min is not None and k_max is not None:
            stiffness = (k_min, k_max)
    missing = [f"--{k}" for k in GAIN_NAMES if k not in given]
    if missing:
        fail(f"give {', '.join(missing)} (or a problem file with a [gains] table): the gains to repair.")
    gains = Gains(**given)
    with warnings.catch_warnings():
        if not as_json:  # the text below states it, with its notes: one warning, not two
            warnings.simplefilter("ignore", SolverInaccurateWarning)
        res = repair(gains, bounds, limits, robustness=1.0 if robustness is None else robustness,
                     stiffness=stiffness, norm=norm)
    if as_json:
        doc = to_dict(res)
        doc["distance_definition"] = REPAIR_DISTANCE
        emit_json(doc)
    else:
        typer.echo(render_repair(res))


def register(app: typer.Typer) -> None:
    """Add the ``repair`` command to ``app``."""
    app.command("repair")(repair_command)
