"""Campaigns of the whole 6-joint arm (issue 21): sampling, reproducibility, the CLI, convergence.

The library tests give the IK branch (so no bounds are computed) and short runs (0.3 s, on
the compiled core about 0.07 s each). The gains are the ones ``lyapforce tune
examples/ur5_6dof.toml`` certifies; the CLI test tunes them itself and checks that a campaign
on them converges.

Tolerances: samples are compared exactly (same seed, same numbers); a run's metrics are
compared exactly between executors (the same compiled loop on the same inputs); the peak force
is checked against k · (largest penetration) to 1e-12 relative (both over every step); the
convergence criteria are the project's (``FINAL_FORCE_RTOL``, ``FINAL_POSITION_ATOL``).
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from lyapforce import tolerances as tol
from lyapforce.cli import app
from lyapforce.errors import SpecError
from lyapforce.simulation.campaign6 import (
    Campaign6Options,
    Uncertainty6,
    run_campaign6,
    sample_campaign6,
)
from lyapforce.spec import Gains, default_problem, load_problem

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "ur5_6dof.toml"
#: What ``lyapforce tune examples/ur5_6dof.toml`` certifies (k_P, k_D at their limits).
GAINS6 = Gains(5000.0, 500.0, 0.0, 4.1635149404344896)
#: The branch of the example's largest λ_M (what simulation_branch picks for "worst").
BRANCH = "left_down_noflip"
#: Simulated time after which every run of the example on GAINS6 has settled: measured, the
#: worst final force error of 40 runs is 0.32 of the tolerance at 3 s and 0.025 at 4 s (the
#: slowest channel is the force integral at k_min).
SETTLED = 4.0
runner = CliRunner()


@pytest.fixture(scope="module")
def problem6():
    return load_problem(EXAMPLE)


def _short(problem, **over):  # noqa: ANN001, ANN003, ANN202
    opts = Campaign6Options(runs=3, workers=0, duration=0.3, branch=BRANCH, seed=7)
    return run_campaign6(problem, GAINS6, dataclasses.replace(opts, **over), show_progress=False)


def _outcome(run):  # noqa: ANN001, ANN202 - a run without its timings
    return run.sample, dataclasses.replace(run.metrics, real_time_factor=0.0), run.success


def test_same_seed_same_runs_on_every_executor(problem6) -> None:  # noqa: ANN001
    a, b = _short(problem6), _short(problem6)
    pool = _short(problem6, workers=2)
    assert [_outcome(r) for r in a.runs] == [_outcome(r) for r in b.runs] == [_outcome(r) for r in pool.runs]
    assert [r.sample.index for r in pool.runs] == [0, 1, 2]
    assert (a.scheduler, pool.scheduler, pool.workers) == ("local", "processes", 2)
    # one engine for every run (compiled when its kernel is cached, else the Python loop: the
    # runs, engine included, are the same on every executor, checked above)
    assert all(r.error is None for r in a.runs)
    assert len({r.metrics.engine for r in [*a.runs, *pool.runs]}) == 1


def test_runs_differ_across_seeds(problem6) -> None:  # noqa: ANN001
    a, b = sample_campaign6(problem6, 5, seed=0), sample_campaign6(problem6, 5, seed=1)
    for field in ("stiffness", "tilt_deg", "normal", "tangential_offset", "orientation_offset"):
        assert [getattr(s, field) for s in a] != [getattr(s, field) for s in b], field
    assert sample_campaign6(problem6, 5, seed=0) == a


def test_samples_stay_within_their_documented_bounds(problem6) -> None:  # noqa: ANN001
    env = problem6.environment
    unc = Uncertainty6()
    samples = sample_campaign6(problem6, 400, seed=3, uncertainty=unc)
    k = np.array([s.stiffness for s in samples])
    assert np.all((env.stiffness_min <= k) & (k <= env.stiffness_max))
    # log-uniform: the median of log k sits near the middle of [log k_min, log k_max] (400 draws:
    # its standard error is about 0.06 of the width; 0.15 is 2.5 of them)
    mid = 0.5 * (math.log(env.stiffness_min) + math.log(env.stiffness_max))
    width = math.log(env.stiffness_max) - math.log(env.stiffness_min)
    assert abs(float(np.median(np.log(k))) - mid) < 0.15 * width
    for s in samples:
        n = np.array(s.normal)
        assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-12)
        # the tilt is the angle between the run's normal and the nominal one
        assert math.degrees(math.acos(min(1.0, float(n @ env.n)))) == pytest.approx(s.tilt_deg, abs=1e-6)
        assert 0.0 <= s.tilt_deg <= unc.tilt_max_deg
        assert abs(s.tangential_offset) <= unc.tangential_offset_max
        assert max(abs(v) for v in s.orientation_offset) <= unc.orientation_offset_max
    fixed = sample_campaign6(problem6, 3, uncertainty=Uncertainty6(stiffness=False, tilt_max_deg=0.0))
    assert all(s.stiffness == env.stiffness and s.normal == env.normal for s in fixed)


def test_peak_force_is_the_stiffness_times_the_deepest_penetration(problem6) -> None:  # noqa: ANN001
    for r in _short(problem6).runs:
        m = r.metrics
        assert m.peak_force == pytest.approx(r.sample.stiffness * m.max_penetration, rel=1e-12)
        assert m.force_overshoot == pytest.approx(max(0.0, m.peak_force - problem6.task.force), rel=1e-12)


@pytest.mark.parametrize(("call", "field"), [
    (lambda p: run_campaign6(default_problem(), GAINS6, runs=1, workers=0), "robot.dof"),
    (lambda p: __import__("lyapforce.simulation.campaign", fromlist=["run_campaign"]).run_campaign(
        p, GAINS6, runs=1, workers=0), "robot.dof"),
    (lambda p: run_campaign6(p, GAINS6, runs=1, workers=0, branch="nosuch"), "branch"),
    (lambda p: run_campaign6(p, GAINS6, runs=1, workers=0, branch=BRANCH,
                             uncertainty=Uncertainty6(orientation_offset_max=0.2)),
     "uncertainty.orientation_offset_max"),
    (lambda p: Uncertainty6(tilt_max_deg=-1.0), "uncertainty.tilt_max_deg"),
    (lambda p: run_campaign6(p, GAINS6, runs=1, workers=0, branch=BRANCH, duration=-1.0), "simulation.duration"),
], ids=["3dof-problem", "6dof-to-3dof-campaign", "unknown-branch", "offset-outside-box", "negative-tilt",
        "negative-duration"])
def test_bad_settings_are_refused_by_name(problem6, call, field) -> None:  # noqa: ANN001
    with pytest.raises(SpecError) as info:
        call(problem6)
    assert info.value.field == field


@pytest.mark.parametrize(("extra", "flag"), [
    (["--scenario", "unplanned"], "--scenario unplanned"),
    (["--controller", "full"], "--controller full"),
], ids=["scenario", "controller"])
def test_cli_refuses_what_the_six_joint_campaign_does_not_run(extra, flag, tmp_path, monkeypatch) -> None:  # noqa: ANN001
    monkeypatch.chdir(tmp_path)
    t0 = time.perf_counter()
    r = runner.invoke(app, ["campaign", str(EXAMPLE), "--runs", "2", *extra])
    assert r.exit_code == 2, r.output
    assert r.stderr.startswith(f"error: {flag}:")
    assert "6-DOF campaign" in r.stderr and "Traceback" not in r.output
    assert time.perf_counter() - t0 < 5.0  # refused before bounds or tuning


@pytest.fixture(scope="module")
def tuned_campaign() -> dict:
    """One CLI campaign on the gains it tunes (bounds and tuning about 10 s, the runs about 1 s)."""
    r = runner.invoke(app, ["campaign", str(EXAMPLE), "--runs", "6", "--workers", "2", "--seed", "5",
                            "--duration", str(SETTLED), "--json", "--quiet"])
    assert r.exit_code == 0, r.output
    return json.loads(r.stdout)


@pytest.mark.slow  # the example's 6-DOF bounds and tuning, about 10 s
def test_cli_json_has_the_summary_and_every_run(tuned_campaign) -> None:  # noqa: ANN001
    d = tuned_campaign
    assert {"problem", "gains", "rho", "certified", "dof", "robot", "branch", "scenario", "controller",
            "duration", "sample_period", "uncertainty", "seed", "runs", "summary", "wall_time",
            "workers", "scheduler"} <= set(d)
    assert (d["dof"], d["scenario"], d["controller"], d["seed"], d["duration"]) == (6, "contact", "paper", 5, SETTLED)
    assert len(d["runs"]) == d["summary"]["runs"] == 6
    assert set(d["runs"][0]) == {"sample", "metrics", "success", "wall_time", "error"}
    assert {"peak_force", "orientation_error", "contact_losses", "converged",
            "distance_to_equilibrium"} <= set(d["runs"][0]["metrics"])
    assert set(d["uncertainty"]) == {"stiffness", "tilt_max_deg", "tangential_offset_max", "orientation_offset_max"}
    assert d["summary"]["coordinates"].startswith("6-DOF: position and orientation, coordinates x = (p, L·φ)")


@pytest.mark.slow  # the example's 6-DOF bounds and tuning, about 10 s
def test_a_campaign_on_tuned_gains_converges_in_every_run(tuned_campaign) -> None:  # noqa: ANN001
    d = tuned_campaign
    assert d["certified"] is True
    s = d["summary"]
    assert (s["successes"], s["diverged"], s["errors"]) == (6, 0, 0)
    f_dn = load_problem(EXAMPLE).task.force
    for run in d["runs"]:
        m = run["metrics"]
        assert m["converged"] and not m["diverged"]
        assert m["distance_to_equilibrium"] <= tol.FINAL_POSITION_ATOL
        assert m["final_force_error"] <= tol.FINAL_FORCE_RTOL * max(f_dn, 1.0)
    # the criteria are met with room: the settling time was chosen with a margin of 10 or more
    assert s["worst_final_force_error"] <= 0.1 * tol.FINAL_FORCE_RTOL * max(f_dn, 1.0)


@pytest.mark.slow  # reuses the bounds cached by tuned_campaign in this process
def test_cli_text_says_it_is_the_six_joint_arm(tuned_campaign) -> None:  # noqa: ANN001
    r = runner.invoke(app, ["campaign", str(EXAMPLE), "--runs", "2", "--workers", "0", "--duration", "0.3"])
    assert r.exit_code == 0, r.output
    assert r.stdout.startswith("6-DOF: position and orientation, coordinates x = (p, L·φ)")
    assert "of the 6-DOF arm ur5 (six joints" in r.stdout
    assert "no payload" in r.stdout


def test_the_campaign_figure_draws_the_six_joint_runs(problem6) -> None:  # noqa: ANN001
    """``plot_campaign`` of a 6-DOF campaign: peak force against k, and the final orientation
    error against the start's orientation offset, each point a run's own numbers."""
    from lyapforce.presentation.plots import plot_campaign

    res = _short(problem6)
    fig = plot_campaign(res, force_desired=float(problem6.task.force))
    a1, a2 = fig.axes
    ok = [r for r in res.runs if r.success]
    bad = [r for r in res.runs if not r.success]
    pts1 = np.concatenate([ln.get_xydata() for ln in a1.get_lines()[:2]])
    want1 = [(r.sample.stiffness, r.metrics.peak_force) for r in ok + bad]
    np.testing.assert_allclose(pts1, want1, rtol=0, atol=0)
    pts2 = np.concatenate([ln.get_xydata() for ln in a2.get_lines()[:2]])
    want2 = [(1e3 * float(np.linalg.norm(r.sample.orientation_offset)), r.metrics.orientation_error) for r in ok + bad]
    np.testing.assert_allclose(pts2, want2, rtol=1e-15, atol=0)
    assert "orientation" in a2.get_xlabel() and "orientation" in a2.get_ylabel()
    assert "6-joint arm" in fig._suptitle.get_text()


@pytest.mark.slow  # reuses the bounds cached by tuned_campaign in this process
def test_cli_plot_writes_the_six_joint_campaign_figure(tuned_campaign, tmp_path) -> None:  # noqa: ANN001
    out = tmp_path / "c6.png"
    r = runner.invoke(app, ["campaign", str(EXAMPLE), "--runs", "2", "--workers", "0", "--duration", "0.3",
                            "--plot", str(out), "-q"])
    assert r.exit_code == 0, r.output
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
