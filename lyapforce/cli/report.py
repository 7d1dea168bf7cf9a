"""``lyapforce report``: run the main job on a problem and write its stability report.

A thin layer: :func:`lyapforce.job.run_job` computes, :mod:`lyapforce.report` renders. With no
output options it writes ``lyapforce-report/`` (``report.html``, ``report.pdf`` and
``report.json``), the folder ``lyapforce tune --report DIR`` writes; ``--html``/``--pdf``
name single files instead.
"""

from __future__ import annotations

import shlex
from pathlib import Path
from typing import Annotated

import typer

from lyapforce.cli._common import (
    EXIT_NOT_MET,
    Overrides,
    ProblemArg,
    QuietFlag,
    design_gains_text,
    guarded,
    output_path,
    override_flags,
    stage,
)

__all__ = ["register", "report_command", "report_command_line", "DEFAULT_REPORT_DIR"]

#: The folder ``lyapforce report`` writes when given no output option.
DEFAULT_REPORT_DIR = Path("lyapforce-report")


def report_command_line(
    problem: Path | None, html: Path | None, pdf: Path | None, *, quick: bool = False,
    out: Path | None = None,
) -> str:
    """The shell command line that regenerates a report with these arguments.

    Parameters
    ----------
    problem : Path, optional
        Problem file (None: the built-in default).
    html, pdf : Path, optional
        Output files.
    quick : bool
        Whether ``--quick`` was given.
    out : Path, optional
        Output folder given with ``--out`` (None: not given).

    Returns
    -------
    str
    """
    parts = ["lyapforce", "report"]
    if problem is not None:
        parts.append(str(problem))
    if out is not None:
        parts += ["--out", str(out)]
    if html is not None:
        parts += ["--html", str(html)]
    if pdf is not None:
        parts += ["--pdf", str(pdf)]
    if quick:
        parts.append("--quick")
    return shlex.join(parts)


@guarded
@override_flags()
def report_command(
    problem: ProblemArg = None,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out", help="Folder for report.html, report.pdf and report.json (default: lyapforce-report).",
            show_default=False,
        ),
    ] = None,
    html: Annotated[Path | None, typer.Option("--html", help="Write only the HTML report, to this file.")] = None,
    pdf: Annotated[Path | None, typer.Option("--pdf", help="Write only the PDF report, to this file.")] = None,
    flags: Overrides = Overrides(),  # noqa: B008 - the override flags (override_flags)
    quick: Annotated[
        bool, typer.Option("--quick", help="Short simulations, a tiny campaign, a coarse region (previews).")
    ] = False,
    quiet: QuietFlag = False,
    overwrite: Annotated[bool, typer.Option(
        "--overwrite", help="Write into an --out folder that holds other files (a previous report is replaced "
                            "without it).")] = False,
) -> None:
    """Run the main job (bounds, gains, certificate, simulations) and write its report."""
    from lyapforce.errors import SpecError

    if out is not None and (html is not None or pdf is not None):
        raise SpecError("--out", "give either a folder (--out DIR) or files (--html FILE, --pdf FILE), not both.")
    folder = None
    if html is None and pdf is None:
        from lyapforce.cli._shared import check_report_dir

        folder = DEFAULT_REPORT_DIR if out is None else out
        check_report_dir(folder, "--out", overwrite=overwrite)
    # Check the outputs before the job runs (it takes tens of seconds).
    output_path(html, "--html", (".html", ".htm"))
    output_path(pdf, "--pdf", (".pdf",))
    with stage("report: loading the libraries", quiet):
        from lyapforce.job import run_job

    prob = flags.load(problem)
    if flags.gains():  # the flags replace the problem's [gains] (given gains: the report checks them)
        from dataclasses import replace

        prob = replace(prob, gains=flags.gains_over(prob.gains, "the gains to report on"))
    source = "built-in default" if problem is None else str(problem)
    job = run_job(
        prob,
        show_progress=False if quiet else None,
        quick=quick,
        source=source,
        command=report_command_line(problem, html, pdf, quick=quick, out=out),
    )
    if folder is not None:
        from lyapforce.cli._shared import write_job_folder

        paths = write_job_folder(job, folder)
    else:
        from lyapforce.report import write_report_files

        files = write_report_files(job, html=html, pdf=pdf)
        paths = [p for p in (files.html, files.pdf) if p is not None]
    from lyapforce.report.wording import first_block, first_block_text

    page = next((p for p in paths if p.suffix in (".html", ".htm")), None)
    # the verdict and its answers, as `tune --report` prints them (the 6-DOF model line included)
    typer.echo("\n".join(first_block_text(job, None if page is None else str(page))))
    typer.echo(f"{job.problem.name}: gains {design_gains_text(job.design, job.certified)}")
    if not quiet:
        for path in paths:
            typer.echo(f"wrote {path}")
    if not first_block(job)["met"]:
        raise typer.Exit(EXIT_NOT_MET)  # as `tune --report`: a required answer of the first block fails


def register(app: typer.Typer) -> None:
    """Add the ``report`` command to ``app``."""
    app.command("report")(report_command)
