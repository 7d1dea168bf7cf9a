"""The figures show what a person needs: peak force per campaign run with readable ticks, the
exact stable set under the certified one, and one sign convention for the normal error."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
from matplotlib.collections import Collection
from matplotlib.contour import ContourSet
from test_report import synthetic_campaign, synthetic_job
from test_simulate import POINT_GAINS, point_problem

from lyapforce.analysis.linear import region_comparison
from lyapforce.job import Run
from lyapforce.presentation.plots import (
    NORMAL_ERROR_LABEL,
    plot_campaign,
    plot_region_grid,
    plot_simulation,
)
from lyapforce.report.figures import runs_figure
from lyapforce.simulation.simulate import simulate
from lyapforce.simulation.traces import trace_of


# --------------------------------------------------------------------------- campaign
def _campaign(stiffness: list[float], peaks: list[float]):
    job = synthetic_job()
    c = synthetic_campaign(job.problem, job.problem.gains)
    base = c.runs[0]
    runs = tuple(
        dataclasses.replace(
            base,
            sample=dataclasses.replace(base.sample, index=i, stiffness=k),
            metrics=dataclasses.replace(base.metrics, peak_force=p, distance_to_equilibrium=1e-14),
            success=i % 2 == 0,
        )
        for i, (k, p) in enumerate(zip(stiffness, peaks, strict=True))
    )
    return dataclasses.replace(c, runs=runs)


def _overlaps(labels) -> list[tuple[str, str]]:
    boxes = [(t.get_text(), t.get_window_extent()) for t in labels if t.get_visible() and t.get_text()]
    return [(a, b) for (a, ba), (b, bb) in itertools.combinations(boxes, 2) if ba.overlaps(bb)]


@pytest.mark.parametrize(
    "stiffness",
    [[1.2e4, 1.5e4, 2.1e4, 2.9e4, 3.4e4], [1e3, 5e3, 3e4, 2e5, 9e5]],
    ids=["under-a-decade", "three-decades"],
)
def test_campaign_left_panel_is_peak_force_per_run_with_readable_ticks(stiffness):
    peaks = [5.5, 7.25, 6.0, 9.5, 5.125]
    fig = plot_campaign(_campaign(stiffness, peaks), force_desired=5.0)
    left = fig.axes[0]
    assert left.get_ylabel() == "peak contact force, N"
    points = [(x, y) for line in left.get_lines() if line.get_linestyle() == "None"
              for x, y in zip(line.get_xdata(), line.get_ydata(), strict=True)]
    assert sorted(points) == sorted(zip(stiffness, peaks, strict=True))
    # the desired force is drawn and named
    assert any(np.allclose(line.get_ydata(), 5.0) for line in left.get_lines() if line.get_linestyle() == "--")
    fig.canvas.draw()
    labels = left.get_xticklabels(minor=False) + left.get_xticklabels(minor=True)
    shown = [t for t in labels if t.get_text()]
    lo, hi = left.get_xlim()
    assert 2 <= sum(lo <= t.get_position()[0] <= hi for t in shown) <= 8
    assert not _overlaps(labels)


# --------------------------------------------------------------------------- region
def _contour_sets(ax) -> list[ContourSet]:
    return [c for c in ax.collections if isinstance(c, ContourSet)] + [
        c for c in ax.get_children() if isinstance(c, ContourSet) and c not in ax.collections
    ]


def test_region_grid_figure_draws_the_exact_stable_set_and_the_certified_set():
    job = synthetic_job()
    r = job.region
    rc = region_comparison(job.bounds.plant, (1e4, 4e4), r.grid)
    region = dataclasses.replace(r, certified=np.array(rc.certified))
    assert 0 < rc.certified_count < rc.stable_count < r.grid.size
    with_stable = plot_region_grid(region, rc).axes[0]
    without = plot_region_grid(region).axes[0]
    labels = [t.get_text() for t in with_stable.get_legend().get_texts()]
    assert any(lab.startswith("stable, exact") for lab in labels)
    # the same stable-set legend as plot_certified_region's, with the share the report quotes
    assert f"{100 * rc.certified_share:.0f}% of it certified" in labels[0]
    assert "certified by (41)–(43)" in labels
    assert not any(t.get_text().startswith("stable") for t in without.get_legend().get_texts())
    # two more contour sets with the stable set (its fill and its boundary)
    assert len(_contour_sets(with_stable)) == len(_contour_sets(without)) + 2
    filled = [c for c in _contour_sets(with_stable) if c.filled]
    assert len(filled) == 2
    assert all(isinstance(c, Collection) for c in filled)


# --------------------------------------------------------------------------- one sign convention
@pytest.fixture(scope="module")
def contact_run():
    return simulate(point_problem(), POINT_GAINS, scenario="unplanned", duration=0.6)


def _normal_axis(fig):
    ax = fig.axes[1]
    (line,) = ax.get_lines()
    return ax.get_ylabel(), np.asarray(line.get_xdata()), np.asarray(line.get_ydata())


def test_cli_and_report_simulation_figures_use_one_normal_error_sign(contact_run):
    """Both figures plot nᵀ(x − x∞) (mm) as their label says, computed here from the run's state;
    its difference from the penetration nᵀ(x − x0) is the constant nᵀ(x0 − x∞) = −f_dn/k."""
    res = contact_run
    s = res.summary
    n = np.asarray(s.normal, dtype=float)
    expected = 1e3 * (np.asarray(res.x) - np.asarray(res.x_inf)) @ n
    cli_label, cli_t, cli_y = _normal_axis(plot_simulation(res))
    np.testing.assert_allclose(cli_t, res.t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(cli_y, expected, rtol=1e-12, atol=1e-12)
    trace = trace_of(res, points=150)
    rep_label, rep_t, rep_y = _normal_axis(runs_figure([Run(summary=s, trace=trace)]))
    assert cli_label == rep_label == NORMAL_ERROR_LABEL
    assert "n^T(x - x_\\infty)" in rep_label
    np.testing.assert_allclose(rep_y, np.interp(rep_t, cli_t, cli_y), rtol=1e-12, atol=1e-12)
    offset = rep_y - 1e3 * np.asarray(trace.penetration)
    f_dn = float(np.asarray(s.f_d) @ n)
    np.testing.assert_allclose(offset, -1e3 * f_dn / s.stiffness, rtol=1e-9, atol=1e-12)
    # the run starts in free space, short of the surface: a negative normal error
    assert rep_y[0] < 0 < np.max(rep_y)


def test_plot_certified_region_draws_the_exact_stable_set_when_given():
    from lyapforce.analysis.conditions import certified_region
    from lyapforce.analysis.grid import GainGrid
    from lyapforce.presentation.plots import plot_certified_region

    job = synthetic_job()
    b, r = job.bounds.plant, job.region
    grid = GainGrid.spaced(r.grid.kf, r.grid.ki, kp_range=(10.0, 1e5), kd_range=(1.0, 2e3), n_kp=30, n_kd=30)
    reg = certified_region(grid, b)
    rc = region_comparison(b, (1e4, 4e4), grid)
    with_stable = plot_certified_region(reg, stable=rc).axes[0]
    without = plot_certified_region(reg).axes[0]
    labels = [t.get_text() for t in with_stable.get_legend().get_texts()]
    assert labels[0].startswith("stable, exact") and f"{100 * rc.certified_share:.0f}% of it certified" in labels[0]
    assert len(labels) == len(without.get_legend().get_texts()) + 1
    assert len(_contour_sets(with_stable)) == len(_contour_sets(without)) + 2


def test_v_panel_of_a_digital_run_says_it_is_for_reference_only():
    """V (29) is the proof's function for the continuous-time law in contact: drawn for a
    digital loop, the panel says it is for reference only, and says nothing for T = 0."""
    import dataclasses

    import numpy as np

    from lyapforce.presentation.plots import simulation_figure
    from lyapforce.simulation.traces import Trace

    t = np.linspace(0.0, 1.0, 50)
    base = Trace(t=t, force=10 + 0 * t, force_desired=10.0, normal_error=0 * t, tangential_error=0 * t,
                 lyapunov=np.exp(-t), in_contact=np.ones_like(t, dtype=bool), penetration=1e-3 + 0 * t,
                 rho=4.0, sample_period=1e-3)
    titles = [ax.get_title() for ax in simulation_figure([base]).axes]
    assert any("for reference only" in s and "T = 1 ms" in s for s in titles), titles
    continuous = dataclasses.replace(base, sample_period=0.0)
    titles = [ax.get_title() for ax in simulation_figure([continuous]).axes]
    assert any(s.startswith("Lyapunov function (29)-(30)") for s in titles)
    assert not any("for reference" in s for s in titles)


def test_v_panel_says_when_round_off_is_not_drawn():
    """Both sides: V decaying to round-off (below 1e-12 of its peak) ends early on the log axis
    and the title says why; a V that stays above it says nothing of the kind."""
    import dataclasses

    import numpy as np

    from lyapforce.presentation.plots import V_FLOOR_RTOL, simulation_figure
    from lyapforce.simulation.traces import Trace

    t = np.linspace(0.0, 5.0, 200)
    base = Trace(t=t, force=10 + 0 * t, force_desired=10.0, normal_error=0 * t, tangential_error=0 * t,
                 lyapunov=np.exp(-t), in_contact=np.ones_like(t, dtype=bool), penetration=1e-3 + 0 * t,
                 rho=4.0, sample_period=0.0)
    title = next(ax.get_title() for ax in simulation_figure([base]).axes if "Lyapunov" in ax.get_title())
    assert "not drawn" not in title
    tiny = dataclasses.replace(base, lyapunov=np.exp(-12 * t))  # reaches 1e-26 of its peak
    assert np.exp(-60.0) < V_FLOOR_RTOL
    title = next(ax.get_title() for ax in simulation_figure([tiny]).axes if "Lyapunov" in ax.get_title())
    assert "below 1e-12 of its peak (round-off) not drawn" in title
