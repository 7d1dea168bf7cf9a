"""Figures of a report, drawn with matplotlib from a :class:`~lyapforce.job.JobResult` as SVG.

Only drawing happens here: every number plotted was computed by :mod:`lyapforce.job`.
SVG output is deterministic (fixed hash salt per figure, no date) and has text as paths,
so the HTML embeds it inline and typst embeds the same bytes.
"""

from __future__ import annotations

import functools
import io
from collections.abc import Callable, Sequence

import matplotlib

matplotlib.use("Agg")

from matplotlib.figure import Figure  # noqa: E402

from lyapforce.job import JobResult, Run  # noqa: E402
from lyapforce.presentation.plots import plot_envelope, plot_region_grid, simulation_figure  # noqa: E402
from lyapforce.runtime.forkmap import fork_map  # noqa: E402

__all__ = ["runs_figure", "to_svg", "report_figures"]


def to_svg(fig: Figure, name: str) -> str:
    """Render ``fig`` as an SVG document string.

    Parameters
    ----------
    fig : Figure
        The figure.
    name : str
        A name unique within the report: it salts the SVG element ids, so several
        figures inlined in one HTML page do not share ids.

    Returns
    -------
    str
        The ``<svg>`` document (with its XML prolog).
    """
    buf = io.StringIO()
    with matplotlib.rc_context({"svg.hashsalt": f"lyapforce-{name}", "svg.fonttype": "path"}):
        fig.savefig(buf, format="svg", metadata={"Date": None}, bbox_inches="tight")
    return buf.getvalue()


def runs_figure(runs: Sequence[Run], *, title: str = "") -> Figure:
    """The simulation figure of some runs overlaid (:func:`lyapforce.presentation.plots.simulation_figure`).

    Parameters
    ----------
    runs : sequence of Run
        The job's runs whose traces the figure overlays.
    title : str
        As for :func:`~lyapforce.presentation.plots.simulation_figure`.

    Returns
    -------
    Figure
    """
    return simulation_figure([run.trace for run in runs], title=title)


_SCENARIO_CAPTION = {
    "contact": "Contact from rest near the equilibrium",
    "unplanned": "Unplanned contact: the arm starts in free space and x_d lies behind the surface",
    "setpoint": "Set-point change along the surface",
}


#: The caption of a 6-DOF run's figure (the whole 6-joint arm, x = (p, L·φ)).
SIX_DOF_CAPTION = (
    "{base}: the whole 6-joint arm, x = (p, L·φ). From top: normal contact force, normal error "
    "nᵀ(p − p∞) of the tool frame's origin from the predicted equilibrium (12) (positive: beyond "
    "it, into the surface), tangential position error, orientation error ‖φ − φ_d‖ (φ the rotation "
    "vector of R R₀ᵀ), penetration nᵀ(p − x0) (contact while positive)."
)


def report_figures(job: JobResult) -> list[dict[str, str]]:
    """Every figure of a report, as SVG with its id and caption.

    One figure per simulated scenario (all controllers of that scenario overlaid) and,
    when the job computed them, the certified region (:func:`lyapforce.presentation.plots.plot_region_grid`)
    and the envelope (:func:`lyapforce.presentation.plots.plot_envelope`).

    Parameters
    ----------
    job : JobResult
        The computed job.

    Returns
    -------
    list of dict
        ``{"id", "svg", "caption"}``; ``id`` is ``"region"`` for the region picture,
        ``"envelope"`` for the envelope's and the scenario name otherwise.
    """
    # (id, how to draw it, caption); drawn side by side in forked processes (each figure
    # takes about a second of matplotlib layout and SVG output).
    todo: list[tuple[str, Callable[[], Figure], str]] = []
    scenarios: list[str] = []
    for run in job.runs:
        if run.scenario not in scenarios:
            scenarios.append(run.scenario)
    for sc in scenarios:
        runs = [r for r in job.runs if r.scenario == sc]
        base = _SCENARIO_CAPTION.get(sc, sc)
        if any(r.six_dof for r in runs):
            todo.append((sc, functools.partial(runs_figure, runs), SIX_DOF_CAPTION.format(base=base)))
            continue
        caption = (
            f"{base}. From top: normal contact force, normal error nᵀ(x − x∞) from the predicted "
            "equilibrium x∞ (12) (positive: beyond x∞, into the surface), tangential position error, Lyapunov function V (29) with the "
            "certificate's ρ (the proof's function while in contact), penetration nᵀ(x − x0) "
            "(contact while positive)."
        )
        todo.append((sc, functools.partial(runs_figure, runs), caption))
    if job.region is not None:
        comparison = None if job.beyond is None else job.beyond.comparison
        todo.append(("region", functools.partial(plot_region_grid, job.region, comparison), ""))
    env = job.envelope
    if env is not None and env.impact is not None:
        todo.append(("envelope", functools.partial(plot_envelope, env), ""))
    # The workers inherit ``todo``: only the index goes to them and only the SVG text back.
    svgs = fork_map(lambda i: to_svg(todo[i][1](), todo[i][0]), [(i,) for i in range(len(todo))])
    return [{"id": name, "svg": svg, "caption": caption}
            for (name, _, caption), svg in zip(todo, svgs, strict=True)]
