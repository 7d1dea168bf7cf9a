"""``lyapforce repair``: the nearest certified gains to a given set, and what changed.

Bounds come either from a problem file (its ``[bounds]`` table, or computed from its
``[robot]`` and ``[workspace]``; its limits and stiffness range are used too) or from the
``--lambda-max``/``--phi`` flags. A thin layer over :func:`lyapforce.synthesis.repair`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import typer

from ..spec import Gains, PlantBounds, load_problem, to_dict
from ._common import emit_json, fail, guarded

if TYPE_CHECKING:  # synthesis is imported when the command runs, not for --help
    from ..synthesis import RepairResult

__all__ = ["register", "render_repair", "repair_command"]


def _repair_distance() -> str:
    from ..synthesis import REPAIR_DISTANCE

    return REPAIR_DISTANCE


def _g(v: float) -> str:
    return "inf" if math.isinf(v) else f"{v:.6g}"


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
            f"{c.name:<6} {_g(c.before):<15} {_g(c.after):<15} {rel if c.changed else 'unchanged'}  {unit[c.name]}"
        )
    m = res.check.margins
    lines += [
        "",
        f"distance ({res.norm} of relative changes): {res.distance:.6g}",
        f"distance: {_repair_distance()}",
        f"certified at ρ = {_g(res.rho)} 1/s for λ_M, Φ x {_g(res.robustness_required)}",
        f"new margins: μ = {_g(m.dissipation)} (mixed units), μ_s = {_g(m.dissipation_scaled)} N·s/m, "
        f"γ* = {_g(m.robustness)}",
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
    problem_file: Path | None = typer.Argument(  # noqa: B008 - typer idiom
        None, help="TOML problem file giving bounds, limits and stiffness (or use the bound flags)."
    ),
    kp: float = typer.Option(..., "--kp", help="k_P to repair, N/m."),
    kd: float = typer.Option(..., "--kd", help="k_D to repair, N·s/m."),
    kf: float = typer.Option(..., "--kf", help="k_F to repair."),
    ki: float = typer.Option(..., "--ki", help="k_I to repair, 1/s."),
    lambda_max: float | None = typer.Option(None, "--lambda-max", help="λ_M, kg (instead of a problem file)."),
    phi: float | None = typer.Option(None, "--phi", help="Φ, kg (instead of a problem file)."),
    lambda_min: float | None = typer.Option(None, "--lambda-min", help="λ_m, kg."),
    k_min: float | None = typer.Option(None, "--k-min", help="Smallest environment stiffness, N/m."),
    k_max: float | None = typer.Option(None, "--k-max", help="Largest environment stiffness, N/m."),
    robustness: float | None = typer.Option(
        None, "--robustness",
        help="Certify with λ_M and Φ times this (>= 1); default: the problem's design.robustness_min, else 1.",
    ),
    norm: str = typer.Option("l1", "--norm", help="l1 (few gains change), l2 or linf."),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
) -> None:
    """The nearest certified gains (relative distance, k_F measured as 1 + k_F)."""
    gains = Gains(kp=kp, kd=kd, kf=kf, ki=ki)
    flags = lambda_max is not None or phi is not None
    limits = None
    stiffness = None
    if problem_file is not None:
        if flags:
            fail("give either PROBLEM.toml or --lambda-max/--phi, not both.")
        problem = load_problem(problem_file)
        from ..workflow import problem_bounds

        bounds = problem_bounds(problem, show_progress=False if quiet else None).plant
        limits = problem.limits
        stiffness = (problem.environment.stiffness_min, problem.environment.stiffness_max)
        if robustness is None:
            robustness = problem.design.robustness_min
    else:
        if lambda_max is None or phi is None:
            fail("give a PROBLEM.toml or both --lambda-max and --phi.")
        bounds = PlantBounds(lambda_max=lambda_max, phi=phi, lambda_min=lambda_min)
    if (k_min is None) != (k_max is None):
        fail("give both --k-min and --k-max (the stiffness range, N/m); for a single stiffness give the same value twice.")
    if k_min is not None and k_max is not None:
        stiffness = (k_min, k_max)
    from ..synthesis import repair

    res = repair(gains, bounds, limits, robustness=1.0 if robustness is None else robustness,
                 stiffness=stiffness, norm=norm)
    if as_json:
        doc = to_dict(res)
        doc["distance_definition"] = _repair_distance()
        emit_json(doc)
    else:
        typer.echo(render_repair(res))


def register(app: typer.Typer) -> None:
    """Add the ``repair`` command to ``app``."""
    app.command("repair")(repair_command)
