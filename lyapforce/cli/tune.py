"""``lyapforce tune``: design certified gains for a problem file (default: the built-in problem).

The command body calls the one workflow, :func:`lyapforce.workflow.design` (bounds, then tune
with the controller's sample period as a constraint), which returns a
:class:`~lyapforce.workflow.Design`; printing is separate (:func:`render_tune`), and
``--report DIR`` runs the main job on the same design.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

import typer

from ..spec import to_dict
from ..status import BoundsKind, SamplePeriodStatus
from ._common import emit_json, guarded, load_problem_arg

if TYPE_CHECKING:  # the workflow (synthesis, bounds) is imported when a command runs, not for --help
    from ..workflow import Design

__all__ = ["register", "render_tune", "tune_command", "tune_json", "write_tune_report"]


def _g(v: float) -> str:
    return "inf" if math.isinf(v) else f"{v:.6g}"


def _sampled_line(d: Design) -> str:
    v, st = d.sampled, d.sampled_tune
    if v is None or st is None:
        return f"sample period ({d.sample_period}): {d.sample_period.describe()}"
    text = (
        f"sample period T = {_g(v.sample_period)} s{' with one-sample delay' if v.delay else ''}: "
        f"sampled-data loop stable, spectral radius {v.spectral_radius:.6g} ({v.samples} (B, k) vertices)"
    )
    if d.sample_period is SamplePeriodStatus.MET_KF_CAPPED:
        text += f"; k_F capped at {_g(st.kf_max_used)} to meet it ({st.rounds} designs)"
    return text


def render_tune(run: Design) -> str:
    """Human-readable summary of a tuned :class:`~lyapforce.workflow.Design`.

    Gains, ρ, margins, objective, active limits, the sample-period verdict.

    Parameters
    ----------
    run : Design
        The design (its gains tuned: ``run.tuned`` is set).

    Returns
    -------
    str
    """
    assert run.tuned is not None, "render_tune shows a tuned design"
    r, b, g = run.tuned, run.plant, run.tuned.gains
    m = r.check.margins
    lim = r.limits
    kmin, kmax = r.stiffness
    lines = [
        f"problem: {run.problem.name}",
        f"bounds ({run.bounds.kind}): λ_M = {_g(b.lambda_max)} kg, Φ = {_g(b.phi)} kg"
        + ("" if b.lambda_min is None else f", λ_m = {_g(b.lambda_min)} kg")
        + f"; stiffness k in [{_g(kmin)}, {_g(kmax)}] N/m",
        *_bounds_note(run.bounds.kind),
        "",
        "gains (certified):",
        f"  k_P = {_g(g.kp):>12} N/m     limits [{_g(lim.kp.lo)}, {_g(lim.kp.hi)}]",
        f"  k_D = {_g(g.kd):>12} N·s/m   limits [{_g(lim.kd.lo)}, {_g(lim.kd.hi)}]",
        f"  k_F = {_g(g.kf):>12}         limits [{_g(lim.kf.lo)}, {_g(lim.kf.hi)}]",
        f"  k_I = {_g(g.ki):>12} 1/s     limits [{_g(lim.ki.lo)}, {_g(lim.ki.hi)}]",
        f"active limits: {', '.join(r.active_limits) if r.active_limits else 'none'}",
        "",
        f"ρ = {_g(r.rho)} 1/s; window "
        + ("empty" if r.check.rho_interval is None else f"({_g(r.check.rho_interval[0])}, {_g(r.check.rho_interval[1])}) 1/s"),
        "  (the design's ρ; `lyapforce check` picks ρ by max-min relative slack — give it --rho "
        f"{_g(r.rho)} to reproduce these margins)",
        f"force-loop rate ω = k_I/(1+k_F) = {_g(r.force_rate)} 1/s (largest certified: {_g(r.force_rate_max)} 1/s)",
        f"worst-case linearised decay rate = {_g(r.decay_rate.rate)} 1/s ({r.decay_rate.samples} samples; {r.decay_rate.note})",
        f"dissipation margin μ = {_g(m.dissipation)} (mixed units); scaled μ_s = {_g(m.dissipation_scaled)} N·s/m",
        f"robustness γ* = {_g(m.robustness)} (required >= {_g(r.robustness_required)})",
        "",
        _sampled_line(run),
        "",
        f"objective: {r.objective}",
        "",
        f"solver: {r.stats.solver}, last status {r.stats.status}, {r.stats.solves} SDPs"
        + (f" ({r.stats.inaccurate} inaccurate)" if r.stats.inaccurate else "")
        + f", solver time {r.stats.solver_time:.3g} s, wall {r.stats.wall_time:.3g} s",
        "statuses: " + ", ".join(f"{k} x{v}" for k, v in r.stats.status_counts.items()),
    ]
    if r.inaccurate:
        lines.append("WARNING: the design rests on inaccurate or unresolved solves (it is still certified):")
    lines += [f"  note: {n}" for n in r.stats.notes]
    return "\n".join(lines)


def _bounds_note(kind: BoundsKind) -> list[str]:
    """A warning line when the bounds the certificate rests on are not given or proved."""
    if kind.proved:
        return []
    return [f"NOTE: these bounds are a {kind}, not proved. {kind.describe()}"]


@guarded
def tune_command(
    problem_file: Path | None = typer.Argument(  # noqa: B008 - typer idiom
        None, help="TOML problem file (default: the built-in default problem)."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
    solver: str = typer.Option("CLARABEL", "--solver", help="CLARABEL or SCS."),
    continuous: bool = typer.Option(
        False, "--continuous", help="Ignore simulation.sample_period: design for continuous time."
    ),
    report: Path | None = typer.Option(  # noqa: B008 - typer idiom
        None, "--report", help="Also run the main job and write DIR/report.html and DIR/report.pdf."
    ),
) -> None:
    """Design certified gains: maximise the force-loop rate, then the dissipation margin."""
    if report is not None:
        _check_report_dir(report)
    problem = load_problem_arg(problem_file)
    if problem.gains is not None:
        # `tune` designs: a [gains] table is what it would replace (simulate, campaign and
        # report use the table's gains).
        problem = replace(problem, gains=None)
        if not quiet:
            typer.echo("note: the problem's [gains] are not used by tune; it designs new ones.", err=True)
    from ..workflow import design

    run = design(problem, show_progress=False if quiet else None, solver=solver, sample_period=not continuous)
    if as_json:
        emit_json(tune_json(run))
    else:
        typer.echo(render_tune(run))
    if report is not None:
        files = write_tune_report(run, report, problem_file=problem_file, quiet=quiet)
        # With --json, stdout holds only the JSON document: the paths go to stderr.
        typer.echo(f"report written to {files.html} and {files.pdf}", err=as_json)


def tune_json(run: Design) -> dict:
    """The JSON document of ``lyapforce tune --json`` for a tuned design.

    Parameters
    ----------
    run : Design
        The design (``run.tuned`` set).

    Returns
    -------
    dict
    """
    r = run.tuned
    assert r is not None, "tune_json shows a tuned design"
    return {
        "problem": run.problem.name,
        "bounds": to_dict(run.plant),
        "bounds_kind": run.bounds.kind,
        "gains": to_dict(run.gains),
        "rho": run.rho,
        "certified": run.certified,
        "gain_source": run.source,
        "force_rate": r.force_rate,
        "force_rate_max": r.force_rate_max,
        "margins": to_dict(r.check.margins),
        "decay_rate": to_dict(r.decay_rate),
        "active_limits": list(r.active_limits),
        "objective": r.objective,
        "robustness_required": r.robustness_required,
        "stats": to_dict(r.stats),
        "inaccurate": r.inaccurate,
        "check": to_dict(r.check),
        "robust_check": to_dict(r.robust_check),
        "sample_period_status": run.sample_period,
        "sampled": None if run.sampled is None else to_dict(run.sampled),
    }


def _check_report_dir(path: Path) -> None:
    from ..errors import SpecError

    if path.exists() and not path.is_dir():
        raise SpecError("--report", f"{str(path)!r} is a file; give a folder for report.html and report.pdf.")
    parent = path if path.exists() else path.parent
    if not parent.exists():
        raise SpecError("--report", f"folder {str(parent)!r} does not exist; create it or choose another path.")


def write_tune_report(
    run: Design, out_dir: Path, *, problem_file: Path | None = None, quiet: bool = False, quick: bool = False
):
    """The main job on ``run``'s problem, reusing its bounds and design, written to ``out_dir``.

    Parameters
    ----------
    run : Design
        The bounds and design of :func:`lyapforce.workflow.design` (not computed again).
    out_dir : Path
        Folder for ``report.html`` and ``report.pdf`` (created when missing).
    problem_file : Path, optional
        The problem file, for the reproducing command (None: the built-in default).
    quiet : bool
        No progress bar.
    quick : bool
        The job's quick mode (short simulations; previews and tests).

    Returns
    -------
    ReportFiles
    """
    from ..job import run_job
    from ..report import write_reports

    source = "built-in default" if problem_file is None else str(problem_file)
    command = "lyapforce tune" + ("" if problem_file is None else f" {problem_file}") + f" --report {out_dir}"
    job = run_job(
        run.problem, show_progress=False if quiet else None, quick=quick, source=source, command=command,
        designed=run,
    )
    return write_reports(job, out_dir)


def register(app: typer.Typer) -> None:
    """Add the ``tune`` command to ``app``."""
    app.command("tune")(tune_command)
