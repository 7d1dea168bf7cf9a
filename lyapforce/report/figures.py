"""Figures of a report, drawn with matplotlib from a :class:`~lyapforce.job.JobResult` as SVG.

Only drawing happens here: every number plotted was computed by :mod:`lyapforce.job`.
SVG output is deterministic (fixed hash salt per figure, no date) and has text as paths,
so the HTML embeds it inline and typst embeds the same bytes.
"""

from __future__ import annotations

import io
from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")

import matplotlib.lines  # noqa: E402
import matplotlib.patches  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ..job import JobResult, RegionGrid, Run  # noqa: E402
from ..linear import RegionComparison  # noqa: E402
from ..plots import plot_envelope, simulation_figure  # noqa: E402

__all__ = ["runs_figure", "region_figure", "to_svg", "report_figures"]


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
    """The simulation figure of some runs overlaid (:func:`lyapforce.plots.simulation_figure`).

    Parameters
    ----------
    runs : sequence of Run
        Runs to overlay (e.g. the paper's law and full compensation in one scenario).
    title : str
        Figure title (lyapforce's text, not user input).

    Returns
    -------
    Figure
    """
    return simulation_figure([run.trace for run in runs], title=title)


#: Colours of the region figure: the exact stable set, the certified set, its boundary.
_STABLE_FILL, _STABLE_EDGE = "#dbe7f5", "#1f5fa8"
_CERT_FILL, _CERT_EDGE = "#9fd39a", "#2e7d32"


def region_figure(region: RegionGrid, comparison: RegionComparison | None = None) -> Figure:
    """The certified region in the (k_P, k_D) plane, inside the exact stable set when given,
    with the limits box and the chosen gains.

    Parameters
    ----------
    region : RegionGrid
        Grid computed by the job (the (41)–(43) certified set).
    comparison : RegionComparison, optional
        :func:`lyapforce.linear.region_comparison` on the same grid: its exact (Routh–Hurwitz)
        stable set of the linearised loop is filled and outlined under the certified set, so
        the share the report quotes can be seen.

    Returns
    -------
    Figure
    """
    fig = Figure(figsize=(6.0, 4.4), layout="constrained")
    ax = fig.subplots()
    kp, kd = np.asarray(region.kp), np.asarray(region.kd)
    cert = np.asarray(region.certified, dtype=float)
    stable = None
    if comparison is not None:
        stable = np.asarray(comparison.stable, dtype=float)
        skp, skd = np.asarray(comparison.kp), np.asarray(comparison.kd)
        ax.contourf(skp, skd, stable, levels=[0.5, 1.5], colors=[_STABLE_FILL])
        if 0.0 < stable.mean() < 1.0:
            ax.contour(skp, skd, stable, levels=[0.5], colors=[_STABLE_EDGE], linewidths=1.4)
    ax.contourf(kp, kd, cert, levels=[0.5, 1.5], colors=[_CERT_FILL], alpha=0.9)
    ax.contour(kp, kd, cert, levels=[0.5], colors=[_CERT_EDGE], linewidths=1.2)
    robust = region.robustness is not None and region.robustness_min > 1.0
    if robust:
        gamma = np.nan_to_num(np.asarray(region.robustness, dtype=float), nan=0.0)
        if gamma.min() < region.robustness_min < gamma.max():
            ax.contour(kp, kd, gamma, levels=[region.robustness_min], colors=["#1b5e20"],
                       linewidths=1.4, linestyles=":")
    lo_p, hi_p, lo_d, hi_d = region.limits
    lo_p, lo_d = max(lo_p, kp[0]), max(lo_d, kd[0])  # a lower limit of 0 starts at the axis
    ax.add_patch(
        matplotlib.patches.Rectangle(
            (lo_p, lo_d), hi_p - lo_p, hi_d - lo_d, fill=False, ls="--", lw=1.0, ec="0.25"
        )
    )
    ax.plot(*region.chosen, marker="*", ms=14, color="#c62828", mec="k", mew=0.6, ls="none")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(kp[0], kp[-1])
    ax.set_ylim(kd[0], kd[-1])
    ax.set_xlabel("$k_P$ (N/m)")
    ax.set_ylabel("$k_D$ (N s/m)")
    ax.grid(True, which="both", lw=0.3, alpha=0.5)
    handles = [
        *(
            [matplotlib.patches.Patch(fc=_STABLE_FILL, ec=_STABLE_EDGE,
                                      label="stable, exact (linearised loop, B = βI)")]
            if stable is not None else []
        ),
        matplotlib.patches.Patch(fc=_CERT_FILL, ec=_CERT_EDGE, label="certified by (41)–(43)"),
        *(
            [matplotlib.lines.Line2D([], [], ls=":", color="#1b5e20", lw=1.4,
                                     label=f"certified with λ_M, Φ × {region.robustness_min:g}")]
            if robust else []
        ),
        matplotlib.lines.Line2D([], [], ls="--", color="0.25", label="gain limits"),
        matplotlib.lines.Line2D([], [], marker="*", ls="none", color="#c62828", ms=10, label="chosen gains"),
    ]
    ax.legend(handles=handles, loc="lower right", fontsize=8, framealpha=0.9)
    return fig


_SCENARIO_CAPTION = {
    "contact": "Contact from rest near the equilibrium",
    "unplanned": "Unplanned contact: the arm starts in free space and x_d lies behind the surface",
    "setpoint": "Set-point change along the surface",
}


def report_figures(job: JobResult) -> list[dict[str, str]]:
    """Every figure of a report, as SVG with its id and caption.

    One figure per simulated scenario (all controllers of that scenario overlaid) and,
    when the job computed them, the certified region and the envelope
    (:func:`lyapforce.plots.plot_envelope`).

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
    out: list[dict[str, str]] = []
    scenarios: list[str] = []
    for run in job.runs:
        if run.scenario not in scenarios:
            scenarios.append(run.scenario)
    for sc in scenarios:
        runs = [r for r in job.runs if r.scenario == sc]
        base = _SCENARIO_CAPTION.get(sc, sc)
        caption = (
            f"{base}. From top: normal contact force, normal error nᵀ(x − x∞) from the predicted "
            "equilibrium x∞ (12) (positive: beyond x∞, into the surface), tangential position error, Lyapunov function V (29) with the "
            "certificate's ρ (the proof's function while in contact), penetration nᵀ(x − x0) "
            "(contact while positive)."
        )
        out.append({"id": sc, "svg": to_svg(runs_figure(runs), sc), "caption": caption})
    if job.region is not None:
        comparison = None if job.beyond is None else job.beyond.comparison
        out.append({"id": "region", "svg": to_svg(region_figure(job.region, comparison), "region"),
                    "caption": ""})
    env = job.envelope
    if env is not None and env.impact is not None:
        out.append({"id": "envelope", "svg": to_svg(plot_envelope(env), "envelope"), "caption": ""})
    return out
