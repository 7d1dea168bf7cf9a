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

from ..job import JobResult, RegionGrid, RunSummary  # noqa: E402

__all__ = ["runs_figure", "region_figure", "to_svg", "report_figures"]

_CONTROLLER_LABEL = {"paper": "paper law (16)", "full": "full compensation (9)+(11)"}
_COLORS = {"paper": "#1f5fa8", "full": "#d1731a"}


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


def runs_figure(runs: Sequence[RunSummary], *, title: str = "") -> Figure:
    """Force, normal and tangential position error, V(t) and contact state of some runs.

    Parameters
    ----------
    runs : sequence of RunSummary
        Runs to overlay (e.g. the paper's law and full compensation in one scenario).
    title : str
        Figure title (lyapforce's text, not user input).

    Returns
    -------
    Figure
    """
    fig = Figure(figsize=(7.0, 7.0), layout="constrained")
    axes = fig.subplots(5, 1, sharex=True, height_ratios=[3, 3, 3, 3, 1.4])
    ax_f, ax_n, ax_t, ax_v, ax_c = axes
    fd = None
    for i, run in enumerate(runs):
        tr = run.trace
        color = _COLORS.get(run.controller, None)
        label = _CONTROLLER_LABEL.get(run.controller, run.controller)
        ax_f.plot(tr.t, tr.force, color=color, lw=1.3, label=label)
        ax_n.plot(tr.t, 1e3 * np.asarray(tr.normal_error), color=color, lw=1.3)
        ax_t.plot(tr.t, 1e3 * np.asarray(tr.tangential_error), color=color, lw=1.3)
        if tr.lyapunov is not None:
            v = np.asarray(tr.lyapunov, dtype=float)
            if np.any(np.isfinite(v) & (v > 0)):
                floor = 1e-12 * np.nanmax(v)
                ax_v.semilogy(tr.t, np.where(v > floor, v, np.nan), color=color, lw=1.3)
        contact = np.asarray(tr.in_contact, dtype=float)
        ax_c.step(tr.t, contact * 0.8 + 0.1 + 0.04 * i, where="post", color=color, lw=1.2)
        fd = tr.force_desired
    if fd is not None:
        ax_f.axhline(fd, color="0.3", ls="--", lw=0.9, label="$f_d$")
    ax_f.set_ylabel("normal force (N)")
    ax_n.set_ylabel("$n^T(x - x_\\infty)$ (mm)")
    ax_t.set_ylabel("tangential\nerror (mm)")
    ax_v.set_ylabel("V (J)")
    ax_c.set_ylabel("contact")
    ax_c.set_yticks([0.1, 0.9], ["off", "on"])
    ax_c.set_ylim(-0.1, 1.1)
    ax_c.set_xlabel("t (s)")
    ax_f.legend(loc="best", fontsize=8, frameon=False)
    for ax in axes:
        ax.grid(True, lw=0.4, alpha=0.6)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def region_figure(region: RegionGrid) -> Figure:
    """The certified region in the (k_P, k_D) plane with the limits box and the chosen gains.

    Parameters
    ----------
    region : RegionGrid
        Grid computed by the job.

    Returns
    -------
    Figure
    """
    fig = Figure(figsize=(6.0, 4.4), layout="constrained")
    ax = fig.subplots()
    kp, kd = np.asarray(region.kp), np.asarray(region.kd)
    cert = np.asarray(region.certified, dtype=float)
    ax.contourf(kp, kd, cert, levels=[0.5, 1.5], colors=["#9fd39a"], alpha=0.9)
    ax.contour(kp, kd, cert, levels=[0.5], colors=["#2e7d32"], linewidths=1.2)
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
        matplotlib.patches.Patch(color="#9fd39a", label="certified by (41)–(43)"),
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
    when the job computed it, the certified region.

    Parameters
    ----------
    job : JobResult
        The computed job.

    Returns
    -------
    list of dict
        ``{"id", "svg", "caption"}``; ``id`` is ``"region"`` for the region picture and the
        scenario name otherwise.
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
            f"{base}. From top: normal contact force, position error along n from the predicted "
            "equilibrium x∞ (12), tangential position error, Lyapunov function V (29) with the "
            "certificate's ρ (the proof's function while in contact), contact state."
        )
        out.append({"id": sc, "svg": to_svg(runs_figure(runs), sc), "caption": caption})
    if job.region is not None:
        out.append({"id": "region", "svg": to_svg(region_figure(job.region), "region"), "caption": ""})
    return out
