"""The PDF stability report, typeset with the ``typst`` Python package.

The template ``templates/report.typ`` is fixed text. The report's content reaches it only
through ``sys_inputs``: the view model as one JSON string (read with
``json(bytes(sys.inputs.data))``) and each figure's SVG bytes. Strings read from JSON are
inserted as text, so nothing a user supplied (a name with ``#``, ``]`` or ``$``) can
become typst markup; no escaper is needed and none can be forgotten.
"""

from __future__ import annotations

import json
from importlib import resources

from lyapforce import __version__
from lyapforce.errors import LyapforceError
from lyapforce.job import JobResult
from lyapforce.report._context import build_context
from lyapforce.report.figures import report_figures

__all__ = ["ReportRenderError", "render_pdf", "typst_inputs"]


class ReportRenderError(LyapforceError, RuntimeError):
    """The typesetter failed on a report (a bug in the template, not in the user's input)."""


def typst_inputs(job: JobResult, figures: list[dict[str, str]]) -> dict[str, str]:
    """The ``sys_inputs`` of the typst template for a job.

    Parameters
    ----------
    job : JobResult
        The computed job.
    figures : list of dict
        Figures from :func:`lyapforce.report.figures.report_figures`.

    Returns
    -------
    dict of str to str
        ``data`` (the view model as JSON) and ``fig_<id>`` (each figure's SVG).
    """
    ctx = build_context(job)
    ctx["version"] = __version__
    ctx["figures"] = [{"id": f["id"], "caption": f["caption"]} for f in figures]
    inputs = {"data": json.dumps(ctx, ensure_ascii=False, allow_nan=False)}
    for f in figures:
        inputs[f"fig_{f['id']}"] = f["svg"]
    return inputs


def render_pdf(job: JobResult, *, figures: list[dict[str, str]] | None = None) -> bytes:
    """Typeset the PDF report of a job.

    Parameters
    ----------
    job : JobResult
        The computed job (from :func:`lyapforce.job.run_job`).
    figures : list of dict, optional
        Figures already drawn by :func:`lyapforce.report.figures.report_figures`.

    Returns
    -------
    bytes
        The PDF document.

    Raises
    ------
    ReportRenderError
        If typst fails.
    """
    import typst

    figs = report_figures(job) if figures is None else figures
    source = resources.files(__package__).joinpath("templates/report.typ").read_bytes()
    try:
        return typst.compile(source, format="pdf", sys_inputs=typst_inputs(job, figs))
    except Exception as exc:  # typst raises its own TypstError types
        raise ReportRenderError(f"typst could not typeset the report: {exc}") from exc
