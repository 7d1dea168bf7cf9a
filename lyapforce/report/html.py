"""The HTML stability report: one self-contained file (inline SVG, MathML, no network).

Rendered with Jinja2 with autoescaping on, so every user-supplied string (problem name,
description, paths, robot names) is escaped. Only two kinds of trusted markup enter the
page: MathML converted by :func:`lyapforce.report.math.to_mathml` from lyapforce's own
LaTeX, and matplotlib's SVG (text drawn as paths). Nothing is fetched to view it: no CDN,
no web fonts (the math font is ``Latin Modern Math`` when installed, else the browser's).
"""

from __future__ import annotations

import re
from importlib import resources
from typing import Any

from markupsafe import Markup

from lyapforce import __version__
from lyapforce.job import JobResult
from lyapforce.report._context import build_context
from lyapforce.report.figures import report_figures
from lyapforce.report.math import EQUATIONS, to_mathml

__all__ = ["render_html"]

_PROLOG = re.compile(r"^.*?(?=<svg\b)", re.DOTALL)


def _inline_svg(svg: str) -> Markup:
    # Drop the XML prolog and DOCTYPE: inside HTML the <svg> element stands alone.
    return Markup(_PROLOG.sub("", svg, count=1))


def _environment() -> Any:
    import jinja2

    loader = jinja2.FunctionLoader(
        lambda name: resources.files(__package__).joinpath(f"templates/{name}").read_text(encoding="utf-8")
    )
    return jinja2.Environment(
        loader=loader,
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        trim_blocks=False,
        lstrip_blocks=False,
    )


def render_html(job: JobResult, *, figures: list[dict[str, str]] | None = None) -> str:
    """Render the HTML report of a job.

    Parameters
    ----------
    job : JobResult
        The computed job (from :func:`lyapforce.job.run_job`).
    figures : list of dict, optional
        Figures from :func:`lyapforce.report.figures.report_figures`, when the caller has
        already drawn them (e.g. to share them with the PDF).

    Returns
    -------
    str
        The complete HTML document.
    """
    ctx = build_context(job)
    figs = report_figures(job) if figures is None else figures
    run_figs = [
        {"id": f["id"], "svg": _inline_svg(f["svg"]), "caption": f["caption"]}
        for f in figs
        if f["id"] not in ("region", "envelope")
    ]
    region = next((f for f in figs if f["id"] == "region"), None)
    envelope = next((f for f in figs if f["id"] == "envelope"), None)
    conditions = [
        {"eq": cond["eq"], "math": to_mathml(cond["latex"] or EQUATIONS.get(cond["eq"], ""), display=True)}
        for cond in ctx["derivation"]["conditions"]
    ] or [{"eq": eq, "math": to_mathml(EQUATIONS[eq], display=True)} for eq in ("41", "42", "43")]
    errata = [
        {
            **e,
            "printed_math": to_mathml(e["printed_latex"]) if e["printed_latex"] else None,
            "derived_math": to_mathml(e["derived_latex"]) if e["derived_latex"] else None,
        }
        for e in ctx["derivation"]["equations"]
    ]
    template = _environment().get_template("report.html.j2")
    return template.render(
        c=ctx,
        version=__version__,
        eq={k: to_mathml(v, display=True) for k, v in EQUATIONS.items()},
        # V with a real dot accent (MathML <mover>): a combining dot is invisible in Chromium.
        vdot=to_mathml(r"\dot{V}"),
        derived_conditions=conditions,
        errata=errata,
        run_figures=run_figs,
        region_svg=_inline_svg(region["svg"]) if region else Markup(""),
        envelope_svg=_inline_svg(envelope["svg"]) if envelope else None,
    )
