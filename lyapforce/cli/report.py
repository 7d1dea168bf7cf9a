"""``lyapforce report``: run the main job on a problem and write its stability report.

A thin layer: :func:`lyapforce.job.run_job` computes, :mod:`lyapforce.report` renders.
"""

from __future__ import annotations

import shlex
from pathlib import Path
from typing import Annotated

import typer

from ._common import fail, guarded, load_problem_arg, output_path

__all__ = ["register", "report_command"]


def report_command(problem: Path | None, html: Path | None, pdf: Path | None, *, quick: bool = False) -> str:
    """The shell command line that regenerates a report with these arguments.

    Parameters
    ----------
    problem : Path, optional
        Problem file (None: the built-in default).
    html, pdf : Path, optional
        Output files.
    quick : bool
        Whether ``--quick`` was given.
    """
    parts = ["lyapforce", "report"]
    if problem is not None:
        parts.append(str(problem))
    if html is not None:
        parts += ["--html", str(html)]
    if pdf is not None:
        parts += ["--pdf", str(pdf)]
    if quick:
        parts.append("--quick")
    return shlex.join(parts)


def register(app: typer.Typer) -> None:
    """Add the ``report`` command to ``app``.

    Parameters
    ----------
    app : typer.Typer
        The CLI application.
    """

    @app.command("report")
    @guarded
    def report(
        problem: Annotated[
            Path | None,
            typer.Argument(help="TOML problem file; the built-in default (UR5 on a table) when omitted."),
        ] = None,
        html: Annotated[Path | None, typer.Option("--html", help="Write the HTML report to this file.")] = None,
        pdf: Annotated[Path | None, typer.Option("--pdf", help="Write the PDF report to this file.")] = None,
        quick: Annotated[
            bool, typer.Option("--quick", help="Short simulations, a tiny campaign, a coarse region (previews).")
        ] = False,
        quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bars or messages.")] = False,
    ) -> None:
        """Run the main job (bounds, gains, certificate, simulations) and write its report."""
        if html is None and pdf is None:
            fail("give --html FILE and/or --pdf FILE: where to write the report.")
        # Check the outputs before the job runs (it takes tens of seconds).
        output_path(html, "--html", (".html", ".htm"))
        output_path(pdf, "--pdf", (".pdf",))
        from ..job import run_job
        from ..report import write_report_files

        prob = load_problem_arg(problem)
        source = "built-in default" if problem is None else str(problem)
        job = run_job(
            prob,
            show_progress=False if quiet else None,
            quick=quick,
            source=source,
            command=report_command(problem, html, pdf, quick=quick),
        )
        files = write_report_files(job, html=html, pdf=pdf)
        if not quiet:
            verdict = "certified" if job.certified else "NOT certified"
            g = job.design.gains
            typer.echo(
                f"{job.problem.name}: gains kp={g.kp:.6g} kd={g.kd:.6g} kf={g.kf:.6g} ki={g.ki:.6g} ({verdict})"
            )
            for path in (files.html, files.pdf):
                if path is not None:
                    typer.echo(f"wrote {path}")
