"""``lyapforce tune``: design certified gains for a problem file (default: the built-in problem).

The command body calls :func:`tune_problem` (bounds, then :func:`lyapforce.synthesis.tune`),
which returns a :class:`TuneRun`; printing is separate (:func:`render_tune`), so further
outputs (e.g. a ``--report DIR`` option) can be added on the same result.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import typer

from ..spec import PlantBounds, Problem, to_dict
from ..synthesis import TuneResult, tune
from ._common import emit_json, guarded, load_problem_arg

__all__ = ["register", "TuneRun", "problem_bounds", "tune_problem", "render_tune", "tune_command", "write_tune_report"]


@dataclass(frozen=True, eq=False)
class TuneRun:
    """A problem, the bounds used and the design.

    Attributes
    ----------
    problem : Problem
        The problem solved.
    bounds : PlantBounds
        λ_m, λ_M, Φ used (the ``[bounds]`` table or computed from ``[robot]`` + ``[workspace]``).
    bounds_kind : str
        ``"given"`` or the kind reported by :func:`lyapforce.bounds.plant_bounds_for`.
    result : TuneResult
        The design.
    sampled : SampledTuneResult or None
        The sampled-data verdict at T when the period was a constraint.
    bounds_result : BoundsResult or None
        The full bound search (where the extremes occur), reused by ``--report``.
    """

    problem: Problem
    bounds: PlantBounds
    bounds_kind: str
    result: TuneResult
    sampled: Any = None
    bounds_result: Any = None


def problem_bounds(problem: Problem, *, show_progress: bool | None = None) -> tuple[PlantBounds, str]:
    """The plant bounds of a problem: its ``[bounds]`` table, or computed from the robot.

    Parameters
    ----------
    problem : Problem
        The problem.
    show_progress : bool, optional
        Progress bar of the bound search (None: when stderr is a terminal).

    Returns
    -------
    (PlantBounds, str)
        The bounds and their kind (``"given"``, or e.g. ``"sampled estimate"``).
    """
    if problem.bounds is not None:
        return problem.bounds, "given"
    from ..bounds import plant_bounds_for

    res = plant_bounds_for(problem, show_progress=show_progress)
    return res.to_plant_bounds(), str(res.kind)


def tune_problem(
    problem: Problem,
    *,
    show_progress: bool | None = None,
    solver: str = "CLARABEL",
    sample_period: bool = True,
) -> TuneRun:
    """Bounds, then :func:`lyapforce.synthesis.tune` with the problem's limits, stiffness, design.

    Parameters
    ----------
    problem : Problem
        The problem.
    show_progress : bool, optional
        Progress bar of the bound search.
    solver : str
        ``"CLARABEL"`` or ``"SCS"``.
    sample_period : bool
        Require the sampled-data loop at ``simulation.sample_period`` (when > 0) to be stable
        (:func:`lyapforce.sampled.tune_sampled`); False designs for continuous time only.

    Returns
    -------
    TuneRun
    """
    from ..bounds import plant_bounds_for

    bounds_result = plant_bounds_for(problem, show_progress=show_progress)
    if problem.bounds is not None:
        bounds, kind = problem.bounds, "given"
    else:
        bounds, kind = bounds_result.to_plant_bounds(), str(bounds_result.kind)
    if problem.simulation.sample_period > 0 and sample_period:
        # Issue 7: the controller's period T (simulation.sample_period) as a design constraint.
        from ..sampled import SamplePeriodConstraint, tune_sampled

        constraint = SamplePeriodConstraint.from_problem(problem, bounds)
        st = tune_sampled(
            bounds, problem.limits, stiffness=problem.environment, design=problem.design,
            constraint=constraint, solver=solver,
        )
        return TuneRun(problem=problem, bounds=bounds, bounds_kind=kind, result=st.tune, sampled=st,
                       bounds_result=bounds_result)
    res = tune(bounds, problem.limits, stiffness=problem.environment, design=problem.design, solver=solver)
    return TuneRun(problem=problem, bounds=bounds, bounds_kind=kind, result=res, bounds_result=bounds_result)


def _g(v: float) -> str:
    return "inf" if math.isinf(v) else f"{v:.6g}"


def _sampled_line(run: TuneRun) -> str:
    st = run.sampled
    if st is None:
        return "sample period: not a constraint (continuous-time design)"
    v = st.verdict
    text = (
        f"sample period T = {_g(v.sample_period)} s{' with one-sample delay' if v.delay else ''}: "
        f"sampled-data loop stable, spectral radius {v.spectral_radius:.6g} ({v.samples} (B, k) vertices)"
    )
    if st.rounds > 1:
        text += f"; k_F capped at {_g(st.kf_max_used)} to meet it ({st.rounds} designs)"
    return text


def render_tune(run: TuneRun) -> str:
    """Human-readable summary of a :class:`TuneRun`: gains, ρ, margins, objective, active limits.

    Parameters
    ----------
    run : TuneRun
        The run.

    Returns
    -------
    str
    """
    r, b, g = run.result, run.bounds, run.result.gains
    m = r.check.margins
    lim = r.limits
    kmin, kmax = r.stiffness
    lines = [
        f"problem: {run.problem.name}",
        f"bounds ({run.bounds_kind}): λ_M = {_g(b.lambda_max)} kg, Φ = {_g(b.phi)} kg"
        + ("" if b.lambda_min is None else f", λ_m = {_g(b.lambda_min)} kg")
        + f"; stiffness k in [{_g(kmin)}, {_g(kmax)}] N/m",
        *_bounds_note(run.bounds_kind),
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


def _bounds_note(kind: str) -> list[str]:
    """A warning line when the bounds the certificate rests on are not given or proved."""
    if kind in ("given", "user", "guaranteed"):
        return []
    return [
        f"NOTE: these bounds are a {kind} (sampled over the workspace, not proved): the certificate "
        "holds for the robot only if its true λ_M, Φ (and λ_m) lie within them."
    ]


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
    run = tune_problem(problem, show_progress=False if quiet else None, solver=solver, sample_period=not continuous)
    if as_json:
        emit_json(
            {
                "problem": run.problem.name,
                "bounds": to_dict(run.bounds),
                "bounds_kind": run.bounds_kind,
                "gains": to_dict(run.result.gains),
                "rho": run.result.rho,
                "certified": run.result.certified,
                "force_rate": run.result.force_rate,
                "force_rate_max": run.result.force_rate_max,
                "margins": to_dict(run.result.check.margins),
                "decay_rate": to_dict(run.result.decay_rate),
                "active_limits": list(run.result.active_limits),
                "objective": run.result.objective,
                "robustness_required": run.result.robustness_required,
                "stats": to_dict(run.result.stats),
                "inaccurate": run.result.inaccurate,
                "check": to_dict(run.result.check),
                "robust_check": to_dict(run.result.robust_check),
                "sampled": None if run.sampled is None else to_dict(run.sampled.verdict),
            }
        )
    else:
        typer.echo(render_tune(run))
    if report is not None:
        files = write_tune_report(run, report, problem_file=problem_file, quiet=quiet)
        # With --json, stdout holds only the JSON document: the paths go to stderr.
        typer.echo(f"report written to {files.html} and {files.pdf}", err=as_json)


def _check_report_dir(path: Path) -> None:
    from ..errors import SpecError

    if path.exists() and not path.is_dir():
        raise SpecError("--report", f"{str(path)!r} is a file; give a folder for report.html and report.pdf.")
    parent = path if path.exists() else path.parent
    if not parent.exists():
        raise SpecError("--report", f"folder {str(parent)!r} does not exist; create it or choose another path.")
    from .._io import OutputError, check_writable

    try:  # a read-only folder fails now, not after the work
        for name in ("report.html", "report.pdf"):
            check_writable(path / name) if path.is_dir() else check_writable(path, folder=True)
    except OutputError as exc:
        raise SpecError("--report", str(exc)) from None


def write_tune_report(
    run: TuneRun, out_dir: Path, *, problem_file: Path | None = None, quiet: bool = False, quick: bool = False
):
    """The main job on ``run``'s problem, reusing its bounds and design, written to ``out_dir``.

    Parameters
    ----------
    run : TuneRun
        The bounds and design of :func:`tune_problem` (not computed again).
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
        bounds_result=run.bounds_result, designed=run.sampled if run.sampled is not None else run.result,
    )
    return write_reports(job, out_dir)


def register(app: typer.Typer) -> None:
    """Add the ``tune`` command to ``app``."""
    app.command("tune")(tune_command)
