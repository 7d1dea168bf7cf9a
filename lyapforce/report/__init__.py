"""Stability reports of a :class:`~lyapforce.job.JobResult`, in HTML and PDF.

The report package renders; it computes nothing. :func:`lyapforce.job.run_job` computes
every number and picture's data; :func:`render_html` writes one self-contained HTML file
(inline SVG, MathML, nothing fetched from the network) and :func:`render_pdf` a PDF
typeset with the ``typst`` Python package. Everything user-supplied is escaped in the
HTML (Jinja2 autoescape) and reaches typst only as JSON data, never as markup.

Examples
--------
>>> from lyapforce.job import run_job
>>> from lyapforce.report import write_reports
>>> from lyapforce.spec import default_problem
>>> files = write_reports(run_job(default_problem()), "out")  # doctest: +SKIP
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from lyapforce.job import JobResult
from lyapforce.report._context import SECTIONS
from lyapforce.report.figures import report_figures
from lyapforce.report.html import render_html
from lyapforce.report.pdf import render_pdf
from lyapforce.runtime.io import atomic_write_many

__all__ = ["SECTIONS", "ReportFiles", "render_html", "render_pdf", "write_reports", "write_report_files"]


@dataclass(frozen=True)
class ReportFiles:
    """Paths of the files a report was written to.

    Parameters
    ----------
    html : Path, optional
        The HTML report.
    pdf : Path, optional
        The PDF report.
    """

    html: Path | None
    pdf: Path | None


def write_report_files(
    job: JobResult, *, html: str | Path | None = None, pdf: str | Path | None = None,
    extra: Mapping[str | Path, bytes | str] | None = None,
) -> ReportFiles:
    """Write the HTML and/or PDF report of ``job`` to the given paths.

    The figures are drawn once and shared by both renderers.
    Both files are rendered first and then replaced atomically, together
    (:func:`lyapforce.runtime.io.atomic_write_many`): no file is ever half-written, and when
    either cannot be written both keep their previous contents.

    Parameters
    ----------
    job : JobResult
        The computed job.
    html : str or Path, optional
        Where to write the HTML report (parent directories are created).
    pdf : str or Path, optional
        Where to write the PDF report.
    extra : mapping of path to bytes or str, optional
        Further files written in the same unit (``report.json`` of a report folder).

    Returns
    -------
    ReportFiles

    Raises
    ------
    OutputError
        When a file cannot be written (the message names it); the old files are kept.
    """
    figures = report_figures(job) if (html is not None or pdf is not None) else []
    html_path = None if html is None else Path(html)
    pdf_path = None if pdf is None else Path(pdf)
    # Render both documents before touching the disk, then write them as one unit: a
    # failure of either (typst, a full disk, a file-size limit) keeps the old pair intact.
    contents: dict[str | Path, bytes | str] = {}
    if html_path is not None:
        contents[html_path] = render_html(job, figures=figures)
    if pdf_path is not None:
        contents[pdf_path] = render_pdf(job, figures=figures)
    contents.update(extra or {})
    atomic_write_many(contents)
    return ReportFiles(html=html_path, pdf=pdf_path)


def write_reports(
    job_result: JobResult, out_dir: str | Path, *, extra: Mapping[str, bytes | str] | None = None
) -> ReportFiles:
    """Write ``report.html`` and ``report.pdf`` of a job into ``out_dir``, as one unit.

    This is what ``lyapforce tune --report DIR`` calls.

    Parameters
    ----------
    job_result : JobResult
        The computed job (from :func:`lyapforce.job.run_job`).
    out_dir : str or Path
        Directory, created if missing.
    extra : mapping of file name to bytes or str, optional
        Further files of the folder written in the same unit (``{"report.json": ...}``):
        when any of them cannot be written, all keep their previous contents.

    Returns
    -------
    ReportFiles
    """
    out = Path(out_dir)
    return write_report_files(job_result, html=out / "report.html", pdf=out / "report.pdf",
                              extra={out / name: content for name, content in (extra or {}).items()})
