"""Campaigns: reproducible sampling, the summary's arithmetic, a small LocalCluster run."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from lyapforce import tolerances as tol
from lyapforce.errors import SpecError
from lyapforce.simulation.campaign import (
    CampaignRun,
    CampaignSample,
    Uncertainty,
    run_campaign,
    run_sample,
    sample_campaign,
    summarize,
)
from lyapforce.simulation.simulate import SimulationMetrics
from lyapforce.spec import ControllerSpec, Gains, default_problem, to_dict

GAINS = Gains(kp=5000.0, kd=500.0, kf=2.0, ki=10.0)  # certified for the UR5 default


def test_sampling_is_reproducible_and_within_ranges():
    p = default_problem()
    unc = Uncertainty(tilt_max_deg=4.0, payload_max=0.3)
    a = sample_campaign(p, 50, uncertainty=unc, seed=7)
    b = sample_campaign(p, 50, uncertainty=unc, seed=7)
    c = sample_campaign(p, 50, uncertainty=unc, seed=8)
    assert a == b and a != c
    env = p.environment
    n0 = env.n
    for s in a:
        assert env.stiffness_min <= s.stiffness <= env.stiffness_max
        assert 0.0 <= s.payload <= 0.3
        n = np.array(s.normal)
        assert np.linalg.norm(n) == pytest.approx(1.0)
        # The tilt recorded is the angle between the sampled and the nominal normal.
        angle = math.degrees(math.acos(np.clip(n @ n0, -1.0, 1.0)))
        assert angle == pytest.approx(s.tilt_deg, abs=1e-6)
        assert s.tilt_deg <= 4.0 + 1e-12
        lo, hi = unc.start_offset_range
        assert lo * p.simulation.start_offset <= s.start_offset <= hi * p.simulation.start_offset
    # log-uniform: the median of log k sits near the middle of [log kmin, log kmax]
    logs = np.log([s.stiffness for s in sample_campaign(p, 400, seed=1)])
    mid = 0.5 * (math.log(env.stiffness_min) + math.log(env.stiffness_max))
    assert abs(np.median(logs) - mid) < 0.2


def _metrics(dist: float, *, diverged: bool = False, settle: float | None = 1.0) -> SimulationMetrics:
    return SimulationMetrics(
        final_force_error=10 * dist, final_force_rel_error=dist, final_tangential_error=dist / 2,
        distance_to_equilibrium=dist, force_overshoot=5.0 + dist, settling_time=settle,
        contact_losses=int(diverged), max_penetration=0.001, in_contact_at_end=True,
        v_nonincreasing=None, v_max_increase=None, diverged=diverged,
        divergence_reason="x" if diverged else None, divergence_time=1.0 if diverged else None,
        converged=not diverged and dist <= tol.FINAL_POSITION_ATOL,
    )


def test_summary_counts_and_worst_values():
    s = CampaignSample(0, 1e4, 0.0, (0.0, 0.0, -1.0), 0.0, 0.02, 0.0)
    runs = [
        CampaignRun(s, _metrics(1e-6), True, 0.1),
        CampaignRun(dataclass_replace(s, index=1), _metrics(0.3, diverged=True, settle=None), False, 0.1),
        CampaignRun(dataclass_replace(s, index=2), _metrics(2e-4, settle=2.5), True, 0.1),
        CampaignRun(dataclass_replace(s, index=3), None, False, 0.0, error="unreachable"),
    ]
    sm = summarize(runs)
    assert (sm.runs, sm.successes, sm.diverged, sm.errors) == (4, 2, 1, 1)
    assert sm.success_rate == pytest.approx(0.5)
    assert sm.worst_distance_to_equilibrium == pytest.approx(0.3)
    assert sm.worst_run == 1
    assert sm.worst_settling_time == pytest.approx(2.5)
    assert sm.unsettled == 1
    assert sm.max_contact_losses == 1
    assert sm.runs_lost_contact == 1
    # the criteria state the tolerances by value, in words (no constant names, issue 15 item 6)
    assert f"≤ {tol.FINAL_POSITION_ATOL:g} m" in sm.criteria
    assert f"≤ {tol.FINAL_FORCE_RTOL:g} · max(f_dn, 1 N)" in sm.criteria


def test_summary_counts_runs_that_lost_contact_not_losses():
    # runs_lost_contact counts runs with one loss or more; max_contact_losses is the most in one run
    s = CampaignSample(0, 1e4, 0.0, (0.0, 0.0, -1.0), 0.0, 0.02, 0.0)
    losses = (0, 3, 1, 0, 2)
    runs = [
        CampaignRun(dataclass_replace(s, index=i),
                    dataclass_replace(_metrics(1e-6), contact_losses=n), True, 0.1)
        for i, n in enumerate(losses)
    ]
    runs.append(CampaignRun(dataclass_replace(s, index=9), None, False, 0.0, error="unreachable"))
    sm = summarize(runs)
    assert sm.runs_lost_contact == 3
    assert sm.max_contact_losses == 3
    assert summarize(runs[:1]).runs_lost_contact == 0


def dataclass_replace(obj, **kw):
    import dataclasses

    return dataclasses.replace(obj, **kw)


def test_one_sample_runs_in_process():
    p = default_problem()
    s = sample_campaign(p, 1, seed=3)[0]
    r = run_sample(p, GAINS, s, duration=5.0)  # the default ramps x_d over 2 s
    assert r.error is None and r.metrics is not None
    assert r.success, r.metrics
    assert r.metrics.distance_to_equilibrium <= tol.FINAL_POSITION_ATOL


def test_small_campaign_on_a_local_cluster():
    p = default_problem()
    res = run_campaign(p, GAINS, runs=8, workers=2, duration=5.0, seed=11, show_progress=False,
                       executor="dask")
    assert res.scheduler == "LocalCluster" and res.workers == 2
    assert [r.sample.index for r in res.runs] == list(range(8))
    sm = res.summary
    assert sm.runs == 8 and sm.errors == 0 and sm.diverged == 0
    assert sm.success_rate == 1.0, sm
    assert sm.worst_final_force_rel_error <= tol.FINAL_FORCE_RTOL
    json.dumps(to_dict(res), allow_nan=False)
    # Same seed in process: the same plants, the same outcomes.
    serial = run_campaign(p, GAINS, runs=2, workers=0, duration=5.0, seed=11, show_progress=False)
    assert serial.runs[1].sample == res.runs[1].sample
    assert serial.runs[1].metrics.final_force_error == pytest.approx(res.runs[1].metrics.final_force_error, rel=1e-9)


def test_process_pool_is_the_default_and_gives_the_same_runs():
    """Without a scheduler the runs go to a local process pool; the seed fixes every run."""
    p = default_problem()
    kw = dict(runs=4, duration=0.5, seed=5, show_progress=False)
    pool = run_campaign(p, GAINS, workers=2, **kw)
    assert pool.scheduler == "processes" and pool.workers == 2
    serial = run_campaign(p, GAINS, workers=0, **kw)
    assert serial.scheduler == "local" and serial.workers == 0
    assert [r.sample for r in pool.runs] == [r.sample for r in serial.runs]
    assert [r.metrics for r in pool.runs] == [r.metrics for r in serial.runs]
    with pytest.raises(SpecError, match="unknown executor 'threads'"):
        run_campaign(p, GAINS, executor="threads", **kw)


def test_diverging_gains_are_reported_not_raised():
    bad = Gains(kp=5000.0, kd=1.0, kf=0.0, ki=100.0)  # with the integral as printed: it winds up
    printed = replace(default_problem(), controller=ControllerSpec())
    res = run_campaign(printed, bad, runs=2, workers=0, duration=3.0, show_progress=False)
    assert res.summary.diverged == 2 and res.summary.success_rate == 0.0


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"scenario": "nope"}, "scenario"), ({"controller": "nope"}, "controller"),
     ({"workers": -1}, "workers"), ({"runs": 0}, "runs")],
    ids=["scenario", "controller", "workers", "runs"],
)
def test_bad_campaign_settings(kwargs, field):
    with pytest.raises(SpecError, match=field):
        run_campaign(default_problem(), GAINS, **{"workers": 0, **kwargs})


@pytest.mark.parametrize("address", ["tcp://127.0.0.1:9", "no-port"], ids=["unreachable", "malformed"])
def test_bad_scheduler_is_a_clean_error(address):
    from lyapforce.errors import SimulationError

    # A malformed address is refused before connecting, as a usage error (issue 12).
    expected = SpecError if address == "no-port" else SimulationError
    with pytest.raises(expected, match="scheduler"):
        run_campaign(default_problem(), GAINS, runs=1, scheduler=address, show_progress=False,
                     connect_timeout=1.0)


@pytest.mark.slow
def test_hundred_run_campaign_from_the_cli():
    """The issue's acceptance run: 100 runs on the default problem, two local processes, via the CLI."""
    from typer.testing import CliRunner

    from lyapforce.cli import app

    r = CliRunner().invoke(app, ["campaign", "--runs", "100", "--workers", "2", "--duration", "5",
                                 "--kp", "5000", "--kd", "500", "--kf", "2", "--ki", "10", "--json", "--quiet"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["summary"]["runs"] == 100 and d["scheduler"] == "processes"
    assert d["summary"]["errors"] == 0 and d["summary"]["diverged"] == 0
    assert d["summary"]["success_rate"] >= 0.95, d["summary"]


def test_campaign_on_a_given_scheduler():
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=50) as cluster:
        res = run_campaign(default_problem(), GAINS, runs=2, scheduler=cluster.scheduler_address,
                           duration=5.0, show_progress=False)
    assert res.scheduler == cluster.scheduler_address and res.workers == 1
    assert res.summary.runs == 2 and res.summary.success_rate == 1.0


# --------------------------------------------------------------------------- a scheduler without workers
class _FakeClient:
    def __init__(self, workers: dict, scatter_error: Exception | None = None) -> None:
        self._workers, self._error = workers, scatter_error

    def scheduler_info(self) -> dict:
        return {"workers": self._workers}

    def scatter(self, *_a, **_k):
        raise self._error or AssertionError("scatter should not be reached")


def _fake_session(client: _FakeClient):
    class FakeSession:
        def __init__(self, scheduler, workers, *, connect_timeout=10.0):
            self.label, self.client, self.futures = str(scheduler), client, []

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return None

    return FakeSession


@pytest.mark.parametrize(
    "client",
    [_FakeClient({}), _FakeClient({"tcp://w": {}}, TimeoutError("No valid workers found"))],
    ids=["none-at-start", "gone-at-scatter"],
)
def test_scheduler_without_workers_says_so_and_how_to_start_one(monkeypatch, client):
    """Faked where Dask reports it: no workers listed, or the scatter finding none (Dask's
    TimeoutError is an OSError, which the CLI printed as ``cannot access: No valid workers found.``)."""
    import lyapforce.simulation.campaign as campaign
    from lyapforce.errors import SimulationError

    monkeypatch.setattr(campaign, "DaskSession", _fake_session(client))
    address = "tcp://10.0.0.1:8786"
    with pytest.raises(SimulationError, match="has no workers") as info:
        run_campaign(default_problem(), GAINS, runs=1, scheduler=address, show_progress=False)
    assert f"`dask worker {address}`" in str(info.value)
    assert "No valid workers found" not in str(info.value)


def test_a_real_scheduler_without_workers_from_the_cli():
    """A scheduler started in this process with no workers (about 1-2 s), through the CLI."""
    from dask.distributed import LocalCluster
    from typer.testing import CliRunner

    from lyapforce.cli import app

    point = __import__("pathlib").Path(__file__).resolve().parents[1] / "examples" / "point_mass.toml"
    with LocalCluster(n_workers=0, processes=False, protocol="tcp", dashboard_address=":0",
                      silence_logs=50) as cluster:
        address = cluster.scheduler_address
        res = CliRunner().invoke(app, ["campaign", str(point), "--scheduler", address, "--runs", "1", "-q"])
    assert res.exit_code == 2, res.output
    assert "has no workers" in res.output and f"dask worker {address}" in res.output
    assert "cannot access" not in res.output
