"""``lyapforce repair``: the nearest certified gains to a given set, and what changed.

Bounds come either from a problem file (its ``[bounds]`` table, or computed from its
``[robot]`` and ``[workspace]``; its limits and stiffness range are used too) or from the
``--lambda-max``/``--phi`` flags. A thin layer over :func:`lyapforce.gains.synthesis.repair`.
"""

from __future__ import annotations

import re
import warnings
from typing import Annotated

import typer

from lyapforce.cli._common import (
    GAIN_TEXT,
    GivenGainsProblemArg,
    JsonFlag,
    Overrides,
    QuietFlag,
    bounds_text,
    emit_json,
    guarded,
    num,
    override_flags,
    robustness_text,
    six_dof_line,
    solver_lines,
)
from lyapforce.errors import SolverInaccurateWarning
from lyapforce.export.design_json import repair_document
from lyapforce.gains.synthesis import REPAIR_DISTANCE, RepairResult, repair
from lyapforce.gains.workflow import problem_bounds
from lyapforce.presentation.format import prose
from lyapforce.spec import GainLimits
from lyapforce.status import BoundsKind

__all__ = ["register", "render_repair", "repair_command"]



def _symbols(text: str) -> str:
    """The gains' keys written as the other commands print them: ``kp`` as ``k_P``, ``kp0`` as ``k_P0``."""
    text = re.sub(r"\bk([pdfi])(0?)\b", lambda m: f"k_{m[1].upper()}{m[2]}", text)
    return re.sub(r"(?<=\w)-(?=k)", " − ", text)


def _why_changed(res: RepairResult, limits: GainLimits | None, robustness: float) -> str:
    """Why certified gains were changed: the limits they lie outside, or the robustness asked."""
    if not res.original_check.certified or not any(c.changed for c in res.changes):
        return ""
    out = []
    unit = {key: u for key, _, u in GAIN_TEXT}
    if limits is not None:
        for c in res.changes:
            r = getattr(limits, c.name)
            if c.before > r.hi:
                out.append(f"{r.name}.max = {num(r.hi, unit[c.name])}")
            elif c.before < r.lo:
                out.append(f"{r.name}.min = {num(r.lo, unit[c.name])}")
    if out:
        return f"  changed although certified: outside the limits ({', '.join(out)})"
    if robustness > 1.0:
        return (f"  changed although certified: certified for the bounds, not for λ_M and Φ × {robustness:g} "
                "(design.robustness_min, --robustness)")
    return ""


def render_repair(res: RepairResult, kind: BoundsKind = BoundsKind.GIVEN, limits: GainLimits | None = None,
                  robustness: float = 1.0) -> str:
    """Human-readable summary of a :class:`~lyapforce.gains.synthesis.RepairResult`.

    Parameters
    ----------
    res : RepairResult
        The result.
    kind : BoundsKind
        How the bounds were obtained (said on the bounds line, as ``tune`` says it).
    limits : GainLimits, optional
        The limits repaired into (to say why certified gains changed).
    robustness : float
        The robustness factor repaired for (likewise).

    Returns
    -------
    str
    """
    before = res.original_check
    lines = [
        f"bounds ({kind}): {bounds_text(before.bounds)}",
        f"given gains: {'certified' if before.certified else 'NOT certified'}"
        + ("" if before.certified else f" ({prose(before.reason.split(';')[0])})"),
    ]
    why = _why_changed(res, limits, robustness)
    if why:
        lines.append(why)
    if res.note:
        lines.append(res.note)
    lines += ["", "gain   before          after           relative change"]
    unit = {key: u for key, _, u in GAIN_TEXT}
    symbol = {key: name for key, name, _ in GAIN_TEXT}
    for c in res.changes:
        rel = f"{100 * c.relative_change:+.3g} %" + (" (of 1 + k_F)" if c.name == "kf" else "")
        lines.append(
            f"{symbol[c.name]:<6} {num(c.before):<15} {num(c.after):<15} {rel if c.changed else 'unchanged'}  "
            f"{unit[c.name]}"
        )
    m = res.check.margins
    lines += [
        "",
        f"distance ({res.norm} of relative changes): {num(res.distance)}",
        f"distance: {_symbols(REPAIR_DISTANCE)}",
        f"certified at ρ = {num(res.rho)} 1/s for λ_M and Φ × {num(res.robustness_required)}",
        f"new margins: μ = {num(m.dissipation)} (mixed units), μ_s = {num(m.dissipation_scaled)} N·s/m",
        f"robustness γ* = {robustness_text(res.check)}",
        *solver_lines(res.stats, res.inaccurate, "repair"),
    ]
    return "\n".join(lines)


@guarded
@override_flags()
def repair_command(
    problem: GivenGainsProblemArg = None,
    flags: Overrides = Overrides(),  # noqa: B008 - the override flags (override_flags)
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
    limits and stiffness range are used too. Without PROBLEM the built-in default problem is
    not used: the flags must give the gains and both --lambda-max and --phi.
    """
    pb = None
    if problem is None:
        bounds, limits, stiffness, table = flags.plant_bounds(), None, flags.stiffness(), None
        kind = BoundsKind.GIVEN
    else:
        prob = flags.load(problem)
        pb = problem_bounds(prob, show_progress=False if (quiet or as_json) else None)
        bounds, kind = pb.plant, pb.kind
        limits, table = prob.limits, prob.gains
        stiffness = (prob.environment.stiffness_min, prob.environment.stiffness_max)
        if robustness is None:
            robustness = prob.design.robustness_min
    gains = flags.gains_over(table, "the gains to repair")
    with warnings.catch_warnings():
        if not as_json:  # the text below states it, with its notes: one warning, not two
            warnings.simplefilter("ignore", SolverInaccurateWarning)
        res = repair(gains, bounds, limits, robustness=1.0 if robustness is None else robustness,
                     stiffness=stiffness, norm=norm)
    if as_json:
        emit_json(repair_document(res, bounds, kind, pb))
    else:
        typer.echo(render_repair(res, kind, limits, 1.0 if robustness is None else robustness))
        line = "" if pb is None else six_dof_line(pb.result, res.gains.kp, res.gains.kd)
        if line:  # 6-DOF: the rotational stiffness of the repaired gains
            typer.echo(line)


def register(app: typer.Typer) -> None:
    """Add the ``repair`` command to ``app``."""
    app.command("repair")(repair_command)
