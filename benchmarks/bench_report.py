"""The main job end to end, and the cost of rendering its report.

Rows:

* the full main job on the built-in default (UR5 on a table): bounds, derivation, tune,
  certificate, three simulations, a campaign, the region grid; peer: the same job in
  quick mode (ratio full / quick);
* drawing the report's figures (matplotlib → SVG);
* rendering the HTML and typesetting the PDF from the same figures; peer of the PDF row:
  the HTML row (ratio PDF / HTML).
"""

from __future__ import annotations

import time

from _row import Row, best_of

#: The issue asks for the main job in "well under a minute or two".
JOB_TARGET_S = 60.0


def rows() -> list[Row]:
    from lyapforce.job import run_job
    from lyapforce.report import render_html, render_pdf
    from lyapforce.report.figures import report_figures
    from lyapforce.spec import default_problem

    problem = default_problem()
    # Warm-up: imports, the lru-cached symbolic derivation (its cold time is in bench_symbolic).
    run_job(problem, show_progress=False, quick=True)
    t0 = time.perf_counter()
    quick = run_job(problem, show_progress=False, quick=True)
    t_quick = time.perf_counter() - t0
    t0 = time.perf_counter()
    job = run_job(problem, show_progress=False)
    t_full = time.perf_counter() - t0
    stages = ", ".join(f"{name} {sec:.2g} s" for name, sec in job.timings)

    figures = report_figures(job)
    t_fig, _ = best_of(lambda: report_figures(job), 2)
    t_html, _ = best_of(lambda: render_html(job, figures=figures), 3)
    t_pdf, _ = best_of(lambda: render_pdf(job, figures=figures), 3)
    del quick
    return [
        Row(
            "report: main job, UR5 default, end to end",
            t_full,
            "s",
            target=f"< {JOB_TARGET_S:g} s",
            met=t_full < JOB_TARGET_S,
            ratio=t_full / t_quick,
            self_peer=True,
            note=f"ratio = full / quick mode ({t_quick:.2g} s); warm process (derive() cached); {stages}",
        ),
        Row("report: figures (matplotlib SVG)", t_fig, "s", note="best of 2"),
        Row("report: HTML render (Jinja2 + MathML)", t_html, "s", note="best of 3, figures drawn once"),
        Row(
            "report: PDF typeset (typst)",
            t_pdf,
            "s",
            ratio=t_pdf / t_html,
            self_peer=True,
            note="ratio = PDF / HTML render time, same figures",
        ),
    ]
