"""``lyapforce tune``: design certified gains for a problem file (default: the built-in problem).

The command body calls the one workflow, :func:`lyapforce.gains.workflow.design` (bounds, then tune
with the controller's sample period as a constraint), which returns a
:class:`~lyapforce.gains.workflow.Design`; printing is separate (:func:`render_tune`), and
``--report DIR`` runs the main job on the same design.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import replace
from pathlib import Path
from typing import Any

import typer

from lyapforce.cli._common import (
    EXIT_NOT_MET,
    JsonFlag,
    Overrides,
    ProblemArg,
    QuietFlag,
    bounds_text,
    coverage_text,
    emit_json,
    guarded,
    num,
    override_flags,
    rho_window_text,
    solver_lines,
    stage,
)
from lyapforce.cli._shared import REPORT_JSON, check_report_dir, region_line, write_job_folder
from lyapforce.errors import SolverInaccurateWarning
from lyapforce.export.design_json import tune_json
from lyapforce.gains.region import guaranteed_region
from lyapforce.gains.workflow import Design, design, problem_bounds
from lyapforce.presentation.format import sampled_verdict_text
from lyapforce.status import BoundsKind, SamplePeriodStatus, theorem_scope

__all__ = ["register", "render_tune", "render_headline", "render_simulations", "tune_command",
           "write_tune_report"]




def _sampled_line(d: Design) -> str:
    if d.sampled is None or d.sampled_tune is None:
        return f"sample period ({d.sample_period}): {d.sample_period.describe()}"
    capped = d.sampled_tune if d.sample_period is SamplePeriodStatus.MET_KF_CAPPED else None
    return f"sample period: {sampled_verdict_text(d.sampled, capped, plain=True)}"


def render_headline(run: Design, roa=None, e_max: float | None = None, report: Path | None = None) -> str:  # noqa: ANN001
    """The verdict with its scope, the assumptions and the guaranteed region of initial conditions.

    Parameters
    ----------
    run : Design
        The design.
    roa : RegionOfAttraction, optional
        :func:`lyapforce.analysis.attraction.region_of_attraction` of the design (None: not computed).
    e_max : float, optional
        The error radius over which Φ holds, m.
    report : Path, optional
        The ``--report`` folder, where the simulations are (None: tune runs none).

    Returns
    -------
    str
    """
    scope = theorem_scope(run.bounds.kind, certified=run.certified)
    lines = [
        f"verdict: {'CERTIFIED' if run.certified else 'NOT certified'} — {scope.describe()}",
    ]
    covers = coverage_text(run.bounds.result, run.gains.kp, run.bounds.ball_outside, kd=run.gains.kd)
    if covers is not None:
        lines.append(f"  covers: {covers}")
    if roa is not None:
        lines.append(region_line(roa, e_max, assumed=run.problem.workspace is None))
    lines.append(
        "  assumptions: contact permanent, force integral starting at zero, B varying within the "
        f"bounds ({run.bounds.kind}), continuous-time theorem"
        + ("" if run.sample_period is SamplePeriodStatus.CONTINUOUS else f"; sample period: {run.sample_period}")
    )
    lines.append(
        "  simulations: not run by tune; `lyapforce tune … --report DIR` (or `lyapforce simulate`) "
        "shows peak contact forces, overshoot and contact losses."
        if report is None else
        f"  simulations and impact: below, after the job, and in the report, {Path(report) / 'report.html'} "
        "(peak contact forces, overshoot, contact losses, the envelope): outside what the verdict covers."
    )
    return "\n".join(lines)


def render_simulations(job) -> str:  # noqa: ANN001 - JobResult, imported lazily
    """What the job's simulations showed, as the report's summary says it (group (c)).

    First the envelope's impact result (which surfaces, how fast: outside the theorem, which
    assumes permanent contact), then per run: converged or not, contact losses, peak contact
    force and overshoot (× f_d); the campaign's successes, runs that lost contact, worst peak
    and worst overshoot.

    Parameters
    ----------
    job : JobResult
        The main job's result.

    Returns
    -------
    str
    """
    from lyapforce.report.wording import summary_groups

    groups = summary_groups(job)
    group = next((g for g in groups if g["id"] == "simulation"), None)
    linear = next((g for g in groups if g["id"] == "linearised"), None)
    impact = [r for r in (linear["rows"] if linear else [])
              if r["label"].startswith(("envelope:", "comparison case"))]
    lines = []
    if impact:
        env = job.envelope
        plain = {"comparison": None if env is None else env.comparison_text(),
                 "envelope": None if env is None else env.summary()}  # the command line's numbers
        lines += ["At impact (the theorem assumes contact is permanent; this is not covered by it):",
                  *(f"  {r['label']}: {plain.get(r['label'].split(' ')[0].rstrip(':')) or r['value']}"
                    for r in impact)]
    if group is not None:
        lines += [f"{group['title']} (evidence, not proof; runs may start outside the guaranteed region):",
                  *(f"  {r['label']}: {r['value']}" for r in group["rows"])]
    return "\n".join(lines)


def render_tune(run: Design, region=None, report: Path | None = None, *,  # noqa: ANN001
                headline: bool = True) -> str:
    """Human-readable summary of a tuned :class:`~lyapforce.gains.workflow.Design`.

    The headline (verdict, scope, assumptions, guaranteed region), then gains, ρ, margins,
    objective, active limits, the sample-period verdict.

    Parameters
    ----------
    run : Design
        The design (its gains tuned: ``run.tuned`` is set).
    region : (RegionOfAttraction, float), optional
        :func:`guaranteed_region` of the design, for the headline.
    report : Path, optional
        The ``--report`` folder (the headline says the simulations are there).
    headline : bool
        Start with the headline (False: ``tune --report`` prints the job's first block,
        :func:`lyapforce.report.wording.first_block_text`, in its place).

    Returns
    -------
    str
    """
    assert run.tuned is not None, "render_tune shows a tuned design"
    r, b, g = run.tuned, run.plant, run.tuned.gains
    m = r.check.margins
    kmin, kmax = r.stiffness
    roa, e_max = region if region is not None else (None, None)
    lines = [
        *([render_headline(run, roa, e_max, report), ""] if headline else []),
        f"problem: {run.problem.name}",
        f"bounds ({run.bounds.kind}): {bounds_text(b)}; stiffness k in [{num(kmin)}, {num(kmax)}] N/m",
        *_bounds_note(run.bounds.kind, run.problem.six_dof),
        "",
        "gains (certified):",
        *(f"  {label} = {num(getattr(g, key)):>12} {unit:<7} limits {_range_text(run, key)}"
          for key, label, unit in (("kp", "k_P", "N/m"), ("kd", "k_D", "N·s/m"),
                                   ("kf", "k_F", ""), ("ki", "k_I", "1/s"))),
        f"active limits: {', '.join(r.active_limits) if r.active_limits else 'none'}",
        *_requirement_lines(run),
        "",
        f"ρ = {num(r.rho)} 1/s; window {rho_window_text(r.check.rho_interval)}",
        "  (the design's ρ; `lyapforce check` picks ρ by max-min relative slack — give it --rho "
        f"{num(r.rho)} to reproduce these margins)",
        f"force-loop rate ω = k_I/(1+k_F) = {num(r.force_rate)} 1/s (largest certified: {num(r.force_rate_max)} 1/s)",
        f"worst-case linearised decay rate = {num(r.decay_rate.rate)} 1/s ({r.decay_rate.samples} samples; {r.decay_rate.note}; "
        "linearised loop, B and k frozen in time: not a rate for the robot)",
        f"dissipation margin μ = {num(m.dissipation)} (mixed units); scaled μ_s = {num(m.dissipation_scaled)} N·s/m",
        f"robustness γ* = {num(m.robustness)} (required >= {num(r.robustness_required)})",
        "",
        _sampled_line(run),
        "",
        f"objective: {r.objective}",
        "",
        *solver_lines(r.stats, r.inaccurate, "design"),
    ]
    return "\n".join(lines)


def _range_text(run: Design, key: str) -> str:
    """The problem file's limits of one gain, and the narrowed ones the design used if any."""
    mine, used = getattr(run.problem.limits, key), getattr(run.tuned.limits, key)
    text = f"[{num(mine.lo)}, {num(mine.hi)}]"
    if (used.lo, used.hi) != (mine.lo, mine.hi):
        text += f", narrowed to [{num(used.lo)}, {num(used.hi)}]"
    return text


def _requirement_text(req: Any, source: str | None = None) -> str:
    """``max_force 150 N, approach_speed 0.5 m/s`` of an envelope requirement (the speed named by
    its ``source`` field when that is the set point's ramp)."""
    speed = ("" if req.approach_speed is None else
             f"the set point's ramp at {num(req.approach_speed, 'm/s')} (controller.approach_speed_limit)"
             if source == "controller.approach_speed_limit" else f"approach_speed {num(req.approach_speed, 'm/s')}")
    parts = [f"max_force {num(req.max_force, 'N')}" if req.max_force is not None else "", speed]
    return ", ".join(p for p in parts if p) or "a bounce-free approach"


def _requirement_lines(run: Design) -> list[str]:
    """The design requirement (``design.max_force`` / ``design.approach_speed``), when set."""
    req = run.envelope_requirement
    if req is None:
        return []
    from lyapforce.gains.requirement import requirement_speed_source

    source = requirement_speed_source(run.problem)
    head = f"design requirement {'met' if req.met else 'NOT met'}: {_requirement_text(req, source)}"
    if req.changed_limits:
        head += (" (limits narrowed to meet it: " + ", ".join(req.changed_limits)
                 + "; the problem file's limits are unchanged)")
    a = req.approach
    upto = ("on the whole scan of set-point speeds, up to"
            if a.status.value == "passes at every speed scanned"
            else "on a scan of set-point speeds up to")
    got = ("no bounce-free approach" if a.speed_max is None else
           f"bounce-free approach {upto} {num(a.speed_max, 'm/s', 4)}"
           + (f", peak force {num(a.peak_force, 'N', 4)}" if a.peak_force is not None else "")
           + (f", impact at {num(a.impact_speed, 'm/s', 4)}" if a.impact_speed is not None
              else ""))
    lines = [head, f"  envelope of these gains: {got} ({a.integral} integral; {req.tries} "
                   f"design{'' if req.tries == 1 else 's'} tried)"]
    if not req.met:
        lines.append("  the controller would move its set point faster than these gains approach without a "
                     "bounce: lower controller.approach_speed_limit, or set design.approach_speed (and "
                     "design.max_force) for tune to design for it (exit code 1)")
    return lines


def _bounds_note(kind: BoundsKind, six_dof: bool = False) -> list[str]:
    """A warning line when the bounds the certificate rests on are not given or proved."""
    if kind.proved:
        return []
    return [f"NOTE: these bounds are a {kind}, not proved. {kind.describe_for(six_dof)}"]


@guarded
@override_flags(gains=False)
def tune_command(
    problem: ProblemArg = None,
    flags: Overrides = Overrides(),  # noqa: B008 - the bound and stiffness flags (override_flags)
    as_json: JsonFlag = False,
    quiet: QuietFlag = False,
    solver: str = typer.Option("CLARABEL", "--solver", help="CLARABEL or SCS."),
    continuous: bool = typer.Option(
        False, "--continuous", help="Ignore simulation.sample_period: design for continuous time."
    ),
    report: Path | None = typer.Option(  # noqa: B008 - typer idiom
        None, "--report",
        help="Also run the main job and write DIR/report.html, DIR/report.pdf and DIR/report.json "
        "(the machine-readable job result; schema: lyapforce/data/report.schema.json).",
    ),
    overwrite: bool = typer.Option(
        False, "--overwrite",
        help="Write the --report files into a folder that holds other files (a previous report is replaced "
             "without it).",
    ),
) -> None:
    """Design certified gains: maximise the force-loop rate, then the dissipation margin."""
    if report is not None:
        check_report_dir(report, overwrite=overwrite)
    problem_file = problem
    problem = flags.load(problem_file)
    if problem.gains is not None:
        # `tune` designs: a [gains] table is what it would replace (simulate, campaign and
        # report use the table's gains).
        problem = replace(problem, gains=None)
        if not quiet:
            typer.echo("note: the problem's [gains] are not used by tune; it designs new ones.", err=True)
    show = False if quiet else None
    t0 = time.perf_counter()
    pb = problem_bounds(problem, show_progress=show)
    t1 = time.perf_counter()
    with stage("tune: design, ρ search (semidefinite programs)", quiet), warnings.catch_warnings():
        if not as_json:  # the text states it, with its notes: one warning, not two
            warnings.simplefilter("ignore", SolverInaccurateWarning)
        run = design(problem, bounds=pb, solver=solver, sample_period=not continuous)
    seconds = (t1 - t0, time.perf_counter() - t1)  # the report's timing table shows them
    if as_json:
        emit_json(tune_json(run))
    elif report is None:
        typer.echo(render_tune(run, guaranteed_region(run), report))
    if report is not None:
        files, job = write_tune_report(run, report, problem_file=problem_file, quiet=quiet, seconds=seconds)
        from lyapforce.report.wording import first_block, first_block_text

        if not as_json:  # the first block answers the user's questions from the whole job
            typer.echo("\n".join(first_block_text(job, str(Path(report) / "report.html"))))
            typer.echo("")
            typer.echo(render_tune(run, guaranteed_region(run), report, headline=False))
            typer.echo("")
            typer.echo(render_simulations(job))
        # With --json, stdout holds only the JSON document: the paths go to stderr.
        typer.echo(
            f"report written to {files.html}, {files.pdf} and {Path(report) / REPORT_JSON}", err=as_json
        )
        if not first_block(job)["met"]:
            raise typer.Exit(EXIT_NOT_MET)  # a required answer of the first block fails: "not met"
    req = run.envelope_requirement
    if req is not None and not req.met:
        # certified, but the set point's ramp is faster than the gains' bounce-free approach
        raise typer.Exit(EXIT_NOT_MET)


def write_tune_report(
    run: Design, out_dir: Path, *, problem_file: Path | None = None, quiet: bool = False, quick: bool = False,
    seconds: tuple[float, float] | None = None,
):
    """The main job on ``run``'s problem, reusing its bounds and design, written to ``out_dir``.

    Parameters
    ----------
    run : Design
        The bounds and design of :func:`lyapforce.gains.workflow.design` (not computed again).
    out_dir : Path
        Folder for ``report.html``, ``report.pdf`` and ``report.json`` (created when missing);
        ``report.json`` is :func:`lyapforce.export.report_json.job_document`, valid against
        ``lyapforce/data/report.schema.json``.
    problem_file : Path, optional
        The problem file, for the reproducing command (None: the built-in default).
    quiet : bool
        No progress bar.
    quick : bool
        The job's quick mode (short simulations; previews and tests).
    seconds : tuple of (float, float), optional
        Wall time tune spent on the bounds and on the design, s, for the report's timing table
        (:func:`lyapforce.job.run_job`'s ``designed_seconds``).

    Returns
    -------
    (ReportFiles, JobResult)
        The files written and the job (for the command's summary of the simulations).
    """
    from lyapforce.job import run_job

    source = "built-in default" if problem_file is None else str(problem_file)
    command = "lyapforce tune" + ("" if problem_file is None else f" {problem_file}") + f" --report {out_dir}"
    job = run_job(
        run.problem, show_progress=False if quiet else None, quick=quick, source=source, command=command,
        designed=run, designed_seconds=seconds,
    )
    from lyapforce.report import ReportFiles

    html, pdf, _ = write_job_folder(job, out_dir)
    return ReportFiles(html=html, pdf=pdf), job


def register(app: typer.Typer) -> None:
    """Add the ``tune`` command to ``app``."""
    app.command("tune")(tune_command)
