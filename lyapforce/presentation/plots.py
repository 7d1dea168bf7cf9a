"""Matplotlib figures from lyapforce results (Agg backend; no computation here).

Every function returns a :class:`matplotlib.figure.Figure` and, when given ``path``,
also saves it (PNG or SVG, chosen by the file suffix). Figures are built with the
object-oriented API (no ``pyplot`` state), so they are safe in worker processes and
in tests.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from lyapforce.errors import SpecError  # noqa: E402
from lyapforce.simulation.traces import Trace, trace_of

__all__ = [
    "simulation_figure",
    "save_figure",
    "plot_simulation",
    "plot_campaign",
    "plot_certified_region",
    "plot_region_grid",
    "NORMAL_ERROR_LABEL",
]

#: File suffixes :func:`save_figure` accepts.
FIGURE_SUFFIXES = (".png", ".svg")


def save_figure(fig: Figure, path: str | Path, *, dpi: int = 120) -> Path:
    """Save ``fig`` as PNG or SVG, chosen by the suffix of ``path``.

    Parameters
    ----------
    fig : Figure
        The figure.
    path : str or Path
        Target file; its suffix must be ``.png`` or ``.svg``.
    dpi : int
        Resolution of PNG output.

    Returns
    -------
    Path
        The path written.

    Raises
    ------
    SpecError
        If the suffix is neither ``.png`` nor ``.svg``.
    """
    p = Path(path)
    if p.suffix.lower() not in FIGURE_SUFFIXES:
        raise SpecError("plot", f"cannot write {str(p)!r}: use a .png or .svg file name.")
    kwargs: dict[str, Any] = {"format": p.suffix.lower().lstrip(".")}
    if kwargs["format"] == "png":
        kwargs["dpi"] = dpi
    from lyapforce.runtime.io import atomic_write

    atomic_write(p, lambda tmp: fig.savefig(tmp, **kwargs))  # never a half-written figure
    return p


def _finish(fig: Figure, path: str | Path | None) -> Figure:
    if path is not None:
        save_figure(fig, path)
    return fig


#: The normal-error axis of every simulation figure: the sign is stated (positive: beyond x∞,
#: deeper into the surface, the sign of the penetration nᵀ(x − x0)).
NORMAL_ERROR_LABEL = "normal error\n$n^T(x - x_\\infty)$ (mm)"

_CONTROLLER_LABEL = {"paper": "paper law (16)", "full": "full compensation (9)+(11)"}
#: V(t) is drawn on a log axis down to this fraction of its peak; below it is round-off.
V_FLOOR_RTOL = 1e-12
_COLORS = {"paper": "#1f5fa8", "full": "#d1731a"}


def simulation_figure(traces: Sequence[Trace], *, title: str = "") -> Figure:
    """Five stacked panels of one or more runs overlaid (the one simulation figure).

    1. normal contact force ``nᵀf`` against ``f_dn`` (and the measurement when it differs);
    2. normal position error ``nᵀ(x − x∞)`` with x∞ of eq. (12), mm;
    3. tangential position error ``‖(I − nnᵀ)(x − x_d)‖``, mm (goes to 0);
    4. for the 6-joint arm (traces with ``orientation_error``) only: the orientation error
       ‖φ − φ_d‖, mrad;
    5. the Lyapunov function V(t) of eqs. (29)–(30) (log scale; m = 6 for the 6-joint arm;
       absent without ρ);
    6. penetration ``nᵀ(x − x0)``, mm, with free-space intervals shaded (one run) — the contact state.

    Used by ``lyapforce simulate --plot`` (:func:`plot_simulation`) and by the report.

    Parameters
    ----------
    traces : sequence of Trace
        Runs to overlay (e.g. the paper's law and full compensation in one scenario).
    title : str
        Figure title (lyapforce's text, not user input).

    Returns
    -------
    Figure
    """
    orientation = any(tr.orientation_error is not None for tr in traces)
    fig = Figure(figsize=(7.0, 8.9 if orientation else 7.5), layout="constrained")
    if orientation:
        axes = fig.subplots(6, 1, sharex=True, height_ratios=[3, 3, 3, 3, 3, 2])
        ax_f, ax_n, ax_t, ax_o, ax_v, ax_c = axes
    else:
        axes = fig.subplots(5, 1, sharex=True, height_ratios=[3, 3, 3, 3, 2])
        ax_f, ax_n, ax_t, ax_v, ax_c = axes
    fd = None
    has_v = clipped = False
    for i, tr in enumerate(traces):
        color = _COLORS.get(tr.controller, f"C{i}")
        label = _CONTROLLER_LABEL.get(tr.controller, tr.controller)
        if tr.force_measured is not None:
            ax_f.plot(tr.t, tr.force_measured, color="0.7", lw=0.8, label="measured")
        ax_f.plot(tr.t, tr.force, color=color, lw=1.3, label=label)
        ax_n.plot(tr.t, 1e3 * np.asarray(tr.normal_error), color=color, lw=1.3)
        ax_t.plot(tr.t, 1e3 * np.asarray(tr.tangential_error), color=color, lw=1.3)
        if orientation and tr.orientation_error is not None:
            ax_o.plot(tr.t, 1e3 * np.asarray(tr.orientation_error), color=color, lw=1.3)
        if tr.lyapunov is not None:
            v = np.asarray(tr.lyapunov, dtype=float)
            if np.any(np.isfinite(v) & (v > 0)):
                has_v = True
                floor = V_FLOOR_RTOL * np.nanmax(v)
                clipped = clipped or bool(np.any(np.isfinite(v) & (v <= floor)))
                ax_v.semilogy(tr.t, np.where(v > floor, v, np.nan), color=color, lw=1.3)
        if tr.penetration is not None:
            ax_c.plot(tr.t, 1e3 * np.asarray(tr.penetration), color=color, lw=1.2)
        else:
            contact = np.asarray(tr.in_contact, dtype=float)
            ax_c.step(tr.t, contact * 0.8 + 0.1 + 0.04 * i, where="post", color=color, lw=1.2)
        if tr.divergence_time is not None:
            for a in axes:
                a.axvline(tr.divergence_time, color="C3", lw=1.0)
            ax_f.set_title(f"diverged at t = {tr.divergence_time:.3g} s: {tr.divergence}",
                           color="C3", fontsize="small")
        fd = tr.force_desired
    if len(traces) == 1 and traces[0].penetration is not None:
        free = ~np.asarray(traces[0].in_contact, dtype=bool)
        if free.any():
            ax_c.fill_between(traces[0].t, 0, 1, where=free, color="0.85",
                              transform=ax_c.get_xaxis_transform(), label="free space", step="post")
            if free.mean() >= 0.01:  # a legend entry for shading one can see (not a first sample)
                ax_c.legend(loc="best", fontsize=8, frameon=False)
    if fd is not None:
        ax_f.axhline(fd, color="0.3", ls="--", lw=0.9, label="$f_{dn}$")
    ax_f.set_ylabel("normal force (N)")
    ax_n.set_ylabel(NORMAL_ERROR_LABEL)
    ax_t.set_ylabel("tangential\nerror (mm)")
    ax_v.set_ylabel("V (J)")
    if orientation:
        ax_o.set_ylabel("orientation\nerror (mrad)")
        ax_o.set_title("orientation error ‖φ − φ$_d$‖ (6-DOF, x = (p, L·φ))", fontsize="small")
    if not has_v:
        ax_v.text(0.5, 0.5, "V(t) not computed (no certificate ρ)", ha="center", va="center",
                  transform=ax_v.transAxes)
    rhos = {tr.rho for tr in traces if tr.rho is not None}
    if has_v and len(rhos) == 1:
        periods = {tr.sample_period for tr in traces if tr.lyapunov is not None}
        digital = max(periods, default=0.0)
        ax_v.set_title(f"Lyapunov function (29)-(30){', m = 6' if orientation else ''}, ρ = {rhos.pop():.3g} 1/s"
                       + ("" if digital == 0 else f"; for reference only (digital loop, T = {digital * 1e3:.3g} ms)")
                       + (f"; below {V_FLOOR_RTOL:.0e} of its peak (round-off) not drawn" if clipped else ""),
                       fontsize="small")
    if any(tr.penetration is not None for tr in traces):
        ax_c.axhline(0.0, color="0.5", lw=0.8)
        ax_c.set_ylabel("penetration\n(mm)")
    else:
        ax_c.set_ylabel("contact")
        ax_c.set_yticks([0.1, 0.9], ["off", "on"])
        ax_c.set_ylim(-0.1, 1.1)
    ax_c.set_xlabel("t (s)")
    ax_f.legend(loc="best", fontsize=8, frameon=False)
    for ax in axes:
        ax.grid(True, lw=0.4, alpha=0.6)
    if title:
        fig.suptitle(fitted_title(title, fig, 10), fontsize=10)
    return fig


def fitted_title(title: str, fig: Figure, fontsize: float) -> str:
    """``title`` wrapped at spaces so that each line fits the figure's width (no clipping).

    A line of ``fontsize`` pt text holds about ``width / (0.6 fontsize)`` characters (a
    conservative mean glyph width for the default sans-serif font); 90 % of the width is used.
    """
    import textwrap

    width_pt = fig.get_figwidth() * 72.0
    chars = max(int(0.9 * width_pt / (0.6 * fontsize)), 20)
    return "\n".join(textwrap.wrap(title, chars)) if len(title) > chars else title


def plot_simulation(result: Any, path: str | Path | None = None, *, title: str | None = None) -> Figure:
    """The simulation figure (:func:`simulation_figure`) of one run (``lyapforce simulate --plot``).

    Parameters
    ----------
    result : SimulationResult
        The run.
    path : str or Path, optional
        Also save the figure there (``.png`` or ``.svg``).
    title : str, optional
        Figure title (default: scenario, controller, robot, gains).

    Returns
    -------
    Figure
    """
    s = result.summary
    g = s.gains
    fig = simulation_figure(
        [trace_of(result)],
        title=title
        or f"{s.scenario} scenario, {s.controller} controller, {s.robot}: "
        f"k_P={g.kp:g}, k_D={g.kd:g}, k_F={g.kf:g}, k_I={g.ki:g}; k={s.stiffness:g} N/m",
    )
    return _finish(fig, path)


def _log_axis_ticks(axis: Any, lo: float, hi: float) -> None:
    """Three to six labelled ticks on a log axis spanning ``[lo, hi]``, whatever its range.

    Matplotlib labels the minor ticks of a log axis that spans less than a decade, and those
    labels collide. Here the ticks are chosen once: powers of ten when there are at least three,
    else 1-2-5 per decade, else evenly spaced round numbers; minor ticks carry no labels.
    """
    from matplotlib.ticker import FixedLocator, FuncFormatter, MaxNLocator, NullFormatter

    def label(x: float, _pos: int) -> str:
        e = int(np.floor(np.log10(x) + 1e-9))
        m = x / 10.0**e
        if -2 <= e <= 3:
            return f"{x:g}"
        return f"$10^{{{e}}}$" if abs(m - 1.0) < 1e-6 else f"${m:.2g}\\times10^{{{e}}}$"

    decades = np.arange(np.floor(np.log10(lo)), np.ceil(np.log10(hi)) + 1)
    ticks: list[float] = []
    for subs in ((1.0,), (1.0, 2.0, 5.0)):
        cand = [m * 10.0**e for e in decades for m in subs]
        ticks = [t for t in cand if lo <= t <= hi]
        if 3 <= len(ticks) <= 7:
            break
    if not 3 <= len(ticks) <= 7:
        ticks = [t for t in MaxNLocator(nbins=4, steps=[1, 2, 5, 10]).tick_values(lo, hi) if lo <= t <= hi and t > 0]
    axis.set_major_locator(FixedLocator(ticks))
    axis.set_major_formatter(FuncFormatter(label))
    axis.set_minor_formatter(NullFormatter())


def plot_campaign(result: Any, path: str | Path | None = None, *, force_desired: float | None = None) -> Figure:
    """Outcomes of a campaign (:class:`lyapforce.simulation.campaign.CampaignResult`, or of the
    whole 6-joint arm, :class:`lyapforce.simulation.campaign6.Campaign6Result`).

    Left: peak normal contact force of each run against the run's stiffness (log k), successes
    and failures marked, with the desired force when given. Right: force settling time against
    the plane tilt; for the 6-joint arm, the final orientation error ‖φ − φ_d‖ against the
    start's orientation offset (log scale). (The final distance to x∞ is not shown: for a
    converged run it is integrator noise, about 1e-14 m.)

    Parameters
    ----------
    result : CampaignResult or Campaign6Result
        The campaign.
    path : str or Path, optional
        Also save the figure there (``.png`` or ``.svg``).
    force_desired : float, optional
        f_dn, N, drawn as a dashed line (the peak force's reference).

    Returns
    -------
    Figure
    """
    six = getattr(result, "dof", 3) == 6
    runs = [r for r in result.runs if r.metrics is not None]
    k = np.array([r.sample.stiffness for r in runs])
    peak = np.array([r.metrics.peak_force for r in runs])
    ok = np.array([r.success for r in runs], dtype=bool)
    if six:  # the start's orientation offset (mrad) and the final orientation error (rad)
        xs = np.array([1e3 * float(np.linalg.norm(r.sample.orientation_offset)) for r in runs])
        ys = np.array([r.metrics.orientation_error for r in runs])
    else:
        xs = np.array([r.sample.tilt_deg for r in runs])
        ys = np.array([np.nan if r.metrics.settling_time is None else r.metrics.settling_time for r in runs])
    fig = Figure(figsize=(9.0, 3.8), layout="constrained")
    a1, a2 = fig.subplots(1, 2)
    if runs:
        a1.plot(k[ok], peak[ok], "o", color="C2", label="success")
        a1.plot(k[~ok], peak[~ok], "x", color="C3", label="failure")
        a2.plot(xs[ok], ys[ok], "o", color="C2")
        a2.plot(xs[~ok], ys[~ok], "x", color="C3")
    if force_desired is not None:
        a1.axhline(force_desired, color="0.4", ls="--", lw=1.0, label="desired force $f_{dn}$")
    a1.set_xscale("log")
    if runs:
        _log_axis_ticks(a1.xaxis, *a1.get_xlim())
    a1.set_ylim(bottom=0.0)
    a1.set_xlabel("stiffness k, N/m")
    a1.set_ylabel("peak contact force, N")
    a1.legend(loc="best", fontsize="small")
    if six:
        a2.set_xlabel("start orientation offset ‖φ(0) − φ$_d$‖, mrad")
        a2.set_ylabel("final orientation error ‖φ − φ$_d$‖, rad")
        if runs and np.all(ys > 0):
            a2.set_yscale("log")
    else:
        a2.set_xlabel("plane tilt, deg")
        a2.set_ylabel("force settling time, s")
    for ax in (a1, a2):
        ax.grid(True, lw=0.4, alpha=0.6)
    sm = result.summary
    what = ("the whole 6-joint arm, contact, paper law (16)" if six
            else f"{result.scenario}, {result.controller}")
    fig.suptitle(f"campaign of {sm.runs} runs ({what}): success rate {100 * sm.success_rate:.1f}%",
                 fontsize="medium")
    return _finish(fig, path)


#: Colours of the (k_P, k_D) plane: the exact stable set (fill, edge), the report's certified set.
STABLE_FILL, STABLE_EDGE = "#dbe7f5", "#1f5fa8"
CERTIFIED_FILL, CERTIFIED_EDGE = "#9fd39a", "#2e7d32"


def _stable_set(ax: Any, comparison: Any) -> Any:
    """Fill and outline the exact stable set of a :func:`lyapforce.analysis.linear.region_comparison`.

    Returns its legend handle, which quotes the share of it that (41)–(43) certify.
    """
    from matplotlib.patches import Patch

    st = np.asarray(comparison.stable, dtype=float)
    kp, kd = np.asarray(comparison.grid.kp), np.asarray(comparison.grid.kd)
    ax.contourf(kp, kd, st, levels=[0.5, 1.5], colors=[STABLE_FILL])
    if 0.0 < st.mean() < 1.0:
        ax.contour(kp, kd, st, levels=[0.5], colors=[STABLE_EDGE], linewidths=1.4)
    return Patch(fc=STABLE_FILL, ec=STABLE_EDGE, label="stable, exact (linearised loop, B = βI): "
                 f"{100 * comparison.certified_share:.0f}% of it certified")


def _gain_plane(ax: Any) -> None:
    """Log axes of the (k_P, k_D) plane with their labels."""
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("$k_P$ (N/m)")
    ax.set_ylabel("$k_D$ (N·s/m)")


def plot_certified_region(
    regions: Any,
    path: str | Path | None = None,
    *,
    labels: Any = None,
    points: Any = None,
    title: str | None = None,
    stable: Any = None,
) -> Figure:
    """Certified region(s) in the (k_P, k_D) plane (:class:`lyapforce.analysis.conditions.CertifiedRegion`).

    The first region is filled; every region's boundary is drawn as a contour, so several
    regions (e.g. for growing Φ) show how the certified set moves. With ``stable``, the exact
    stable set of the linearised loop is filled beneath them.

    Parameters
    ----------
    regions : CertifiedRegion or sequence of CertifiedRegion
        From :func:`lyapforce.analysis.conditions.certified_region`, on the same kind of grid.
    path : str or Path, optional
        Also save the figure here (PNG or SVG).
    labels : sequence of str, optional
        One legend label per region (default: ``"Φ = ... kg"``).
    points : mapping of str to (float, float), optional
        Gain sets to mark, ``label -> (k_P, k_D)``.
    title : str, optional
        Figure title (default: the fixed k_F, k_I and λ_M).
    stable : RegionComparison, optional
        :func:`lyapforce.analysis.linear.region_comparison`: its exact (Routh–Hurwitz) stable set of the
        linearised loop (B = βI, B and k frozen) is filled and outlined, with its share certified.

    Returns
    -------
    Figure
    """
    from matplotlib.lines import Line2D

    regs = list(regions) if isinstance(regions, list | tuple) else [regions]
    if not regs:
        raise SpecError("regions", "give at least one CertifiedRegion.")
    labs = list(labels) if labels is not None else [f"Φ = {r.bounds.phi:g} kg" for r in regs]
    fig = Figure(figsize=(6.4, 4.8), layout="constrained")
    ax = fig.subplots()
    first = regs[0]
    handles: list[Any] = [] if stable is None else [_stable_set(ax, stable)]
    shift = 2 if stable is not None else 0  # green and on, apart from the stable set's blue
    ax.contourf(first.grid.kp, first.grid.kd, first.certified.astype(float), levels=[0.5, 1.5], colors=[f"C{shift}"],
                alpha=0.25)
    for i, (r, lab) in enumerate(zip(regs, labs, strict=True)):
        color = f"C{(i + shift) % 10}"
        if r.certified.any() and not r.certified.all():
            ax.contour(r.grid.kp, r.grid.kd, r.certified.astype(float), levels=[0.5], colors=[color], linewidths=1.6)
        handles.append(Line2D([], [], color=color, lw=1.6, label=f"{lab} ({100 * r.fraction:.0f}% of grid)"))
    for j, (lab, (kp, kd)) in enumerate(dict(points or {}).items()):
        (h,) = ax.plot([kp], [kd], marker="o*sD^v"[j % 6], ls="none", ms=8, color="k", label=lab)
        handles.append(h)
    _gain_plane(ax)
    # the certified set lies towards large gains, so the lower left is usually free
    ax.legend(handles=handles, loc="lower left", fontsize="small")
    ax.set_title(
        title
        or f"certified (k_P, k_D) for k_F = {first.grid.kf:g}, k_I = {first.grid.ki:g} 1/s, λ_M = {first.bounds.lambda_max:g} kg",
        fontsize="medium",
    )
    return _finish(fig, path)


def plot_region_grid(region: Any, comparison: Any = None, path: str | Path | None = None) -> Figure:
    """The main job's certified region in the (k_P, k_D) plane: the report's region figure.

    The (41)–(43) certified set inside the exact stable set when given, the robust set's
    boundary when the design asks for robustness, the limits box and the chosen gains.

    Parameters
    ----------
    region : RegionGrid
        :class:`lyapforce.job.RegionGrid`, the certified region computed by the main job.
    comparison : RegionComparison, optional
        :func:`lyapforce.analysis.linear.region_comparison` on the same grid: its exact (Routh–Hurwitz)
        stable set of the linearised loop is filled and outlined under the certified set, so
        the share the report quotes can be seen.
    path : str or Path, optional
        Also save the figure here (PNG or SVG).

    Returns
    -------
    Figure
    """
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch, Rectangle

    fig = Figure(figsize=(6.0, 4.4), layout="constrained")
    ax = fig.subplots()
    kp, kd = np.asarray(region.grid.kp), np.asarray(region.grid.kd)
    cert = np.asarray(region.certified, dtype=float)
    handles: list[Any] = [] if comparison is None else [_stable_set(ax, comparison)]
    ax.contourf(kp, kd, cert, levels=[0.5, 1.5], colors=[CERTIFIED_FILL], alpha=0.9)
    ax.contour(kp, kd, cert, levels=[0.5], colors=[CERTIFIED_EDGE], linewidths=1.2)
    handles.append(Patch(fc=CERTIFIED_FILL, ec=CERTIFIED_EDGE, label="certified by (41)–(43)"))
    if region.robustness_min > 1.0:
        gamma = np.nan_to_num(np.asarray(region.robustness, dtype=float), nan=0.0)
        if gamma.min() < region.robustness_min < gamma.max():
            ax.contour(kp, kd, gamma, levels=[region.robustness_min], colors=["#1b5e20"],
                       linewidths=1.4, linestyles=":")
        handles.append(Line2D([], [], ls=":", color="#1b5e20", lw=1.4,
                              label=f"certified with λ_M, Φ × {region.robustness_min:g}"))
    lo_p, hi_p, lo_d, hi_d = region.limits
    lo_p, lo_d = max(lo_p, kp[0]), max(lo_d, kd[0])  # a lower limit of 0 starts at the axis
    ax.add_patch(Rectangle((lo_p, lo_d), hi_p - lo_p, hi_d - lo_d, fill=False, ls="--", lw=1.0, ec="0.25"))
    ax.plot(*region.chosen, marker="*", ms=14, color="#c62828", mec="k", mew=0.6, ls="none")
    handles += [
        Line2D([], [], ls="--", color="0.25", label="gain limits"),
        Line2D([], [], marker="*", ls="none", color="#c62828", ms=10, label="chosen gains"),
    ]
    _gain_plane(ax)
    ax.set_xlim(kp[0], kp[-1])
    ax.set_ylim(kd[0], kd[-1])
    ax.grid(True, which="both", lw=0.3, alpha=0.5)
    ax.legend(handles=handles, loc="lower right", fontsize=8, framealpha=0.9)
    return _finish(fig, path)


def _hline_over(ax: Any, x0: float, x1: float, y: float, **kw: Any) -> None:
    ax.hlines(y, x0, x1, **kw)


def _limit_line(draw: Any, value: float, shown: tuple[float, float], label: str,
                color: str, ax: Any = None) -> None:
    """``draw(value)`` (``axvline``/``axhline``/a ``hlines`` over a range) when inside ``shown``,
    else a legend-only entry on ``ax`` (default: the axes ``draw`` is bound to)."""
    lo, hi = float(min(shown)), float(max(shown))
    if lo <= value <= hi:
        draw(value, color=color, lw=1.2, label=label)
        return
    side = "above" if value > hi else "below"
    ax = draw.__self__ if ax is None else ax
    ax.plot([], [], color=color, lw=1.2, ls="none", marker="none",
            label=f"{label} ({side} the plotted range)")


def plot_envelope(env: Any, path: str | Path | None = None) -> Figure:
    """Peak contact force and overshoot after the impact vs approach speed and stiffness.

    Two panels over the envelope's :class:`~lyapforce.simulation.approach.ImpactMap` (stiffness on a log
    axis, foam 1e3 to steel 1e7 N/m; set-point approach speed on a log axis): the peak normal
    force (N) and the overshoot ratio ``peak / f_d``. Cells where the digital loop is unstable
    are blank, cells that lose contact are hatched; lines mark ``[k_min, k_max]``,
    ``k_max_sampled`` and ``approach_speed_max`` (over ``[k_min, k_max]``, the stiffnesses it is
    the worst case over; a limit outside the axes is drawn as no line: its legend entry says
    "above the plotted range" or "below"). One legend, below the panels.

    Parameters
    ----------
    env : Envelope
        :func:`lyapforce.gains.envelope.envelope` result with its impact map.
    path : str or Path, optional
        Also save the figure there (``.png`` or ``.svg``).

    Returns
    -------
    Figure
    """
    from matplotlib.colors import LogNorm

    im = env.impact
    if im is None:
        raise SpecError("envelope", "the envelope was computed without its figure data (figure=False).")
    fig = Figure(figsize=(10.0, 4.2), layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    data = (im.peak_force, im.peak_force / im.f_dn)
    labels = ("peak normal force, N", "overshoot ratio peak / $f_d$")
    for ax, z, lab in zip(axes, data, labels, strict=True):
        zz = np.where(np.isfinite(z) & (z > 0), z, np.nan)
        finite = zz[np.isfinite(zz)]
        norm = LogNorm(vmin=float(finite.min()), vmax=float(finite.max())) if finite.size else None
        pc = ax.pcolormesh(im.stiffness, im.speed, zz, shading="nearest", norm=norm, cmap="viridis")
        fig.colorbar(pc, ax=ax, label=lab)
        if im.lost_contact.any():
            ax.contourf(im.stiffness, im.speed, im.lost_contact.astype(float), levels=[0.5, 1.5],
                        colors="none", hatches=["//"])
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlim(im.stiffness[0], im.stiffness[-1])
        ax.set_xlabel("surface stiffness k, N/m")
        lo, hi = env.stiffness_range
        ax.axvspan(lo, hi, color="w", alpha=0.15, lw=0)
        ax.axvline(lo, color="w", lw=0.8, ls=":")
        ax.axvline(hi, color="w", lw=0.8, ls=":")
        # A limit outside the plotted range gets a legend entry saying so, not a line off the axes.
        ks = env.k_max_sampled.k_max
        if ks:
            lab = f"largest stiffness, digital loop: {ks:.3g} N/m"
            _limit_line(ax.axvline, ks, (im.stiffness[0], im.stiffness[-1]), lab, "C3")
        v = env.approach.speed_max
        if v is not None:
            # computed as the worst case over k in [k_min, k_max]: drawn over that range only
            lab = f"largest approach speed without bounce, k in [k_min, k_max]: {v:.3g} m/s"
            _limit_line(functools.partial(_hline_over, ax, lo, hi), v, (im.speed[0], im.speed[-1]),
                        lab, "C1", ax)
    handles, names = axes[0].get_legend_handles_labels()
    if handles:  # one legend for both panels, below them, where it covers no data
        fig.legend(handles, names, loc="outside lower center", ncols=min(len(handles), 2),
                   fontsize="small", frameon=False)
    axes[0].set_ylabel("set-point approach speed, m/s")
    fig.suptitle(f"Impact envelope at β = {im.beta:.3g} kg ({env.approach.integral} integral; "
                 "hatched: loses contact; blank: unstable)", fontsize="medium")
    return _finish(fig, path)

__all__ += ["plot_envelope"]
