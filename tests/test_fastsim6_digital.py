"""The compiled 6-joint core's digital loop (lyapforce.simulation.fastsim6, ``_digital6``) against
the Python loop of lyapforce.simulation.arm6 (issue 21): the sensor chain (digital filter of
order 1 and 2, analog filter with substeps, sensor delay), each integral variant, the set-point
ramp, the computation delay and their combinations.

Each case runs the same problem, gains and start on both engines for 60 ms (60 samples at
T = 1 ms; 120-240 RK4 steps with substeps) and compares every kept trajectory (q, x, f, V(t)) and
every sample (the measured force, the integral the command used, the set point) in the max norm
relative to the largest magnitude of the Python one, to ``TRAJ_RTOL`` = 1e-11: the same RK4 steps
on the same dynamics, in another order of operations (the runs agree to 5e-14 or better on the
2-core development machine; tests/test_fastsim6.py allows 1e-9 for its 0.4 s runs); the times
exactly; the counts (contact losses, divergence) exactly and the largest penetration to 1e-11
relative. Each case also checks that its feature
acts in the run, so that the comparison is not vacuous. One longer run (2 s) reaches the 6-D
equilibrium (12)-(13) through the filtered, delayed, late loop on the compiled core.

The unplanned runs start 5 mm off the plane (``simulation.start_offset``), so that the 60 ms
cross free space (about 30 samples) and the contact.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
from test_arm6_digital import assert_at_6d_equilibrium

from lyapforce.errors import SpecError
from lyapforce.plant.operational import load_arm6
from lyapforce.simulation import arm6 as arm6_module
from lyapforce.simulation import fastsim6
from lyapforce.simulation.arm6 import compiled_core_lacks6, simulate_arm6
from lyapforce.simulation.digital import SampleController
from lyapforce.spec import Gains, SensorSpec, load_problem, problem_from_dict
from lyapforce.status import Engine

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "ur5_6dof.toml"
BRANCH = "left_up_noflip"  # no bounds computed for the start
T = 1.0e-3
#: The gains of tests/test_arm6_digital.py (k_I = 20 1/s: the integral settles within 2 s).
FAST = Gains(5000.0, 500.0, 0.0, 20.0)
#: Compiled against Python, max norm relative to the Python run's largest magnitude (observed: 5e-14).
TRAJ_RTOL = 1e-11
#: Simulated time of a parity case, s.
SHORT = 0.06
#: The unplanned runs' start, off the plane along −n, m.
START_OFFSET = 0.005


def _problem(**tables):
    d = tomllib.loads(EXAMPLE.read_text())
    d["simulation"]["sample_period"] = T
    d["simulation"]["start_offset"] = START_OFFSET
    for table, values in tables.items():
        d[table] = {**d.get(table, {}), **values}
    return problem_from_dict(d)


@pytest.fixture(scope="module")
def arm():
    p = _problem()
    return load_arm6(p.robot, p.pose_box().coordinates)


def _n6(p):
    return np.concatenate([p.environment.n, np.zeros(3)])


def _first_contact(p, r):
    fn = r.f_measured @ _n6(p)
    hits = np.flatnonzero(fn > 0.0)
    assert hits.size and hits[0] > 10, "the unplanned run must spend samples in free space"
    return int(hits[0])


def _lags(p, r):
    # the raw force at the samples (record_every 1: every step kept) against what the law saw
    sub = round(r.summary.sample_period / r.summary.step)
    raw = r.f[: sub * r.t_samples.size : sub] @ _n6(p)
    return float(np.max(np.abs(r.f_measured @ _n6(p) - raw))) > 0.1


def _in_contact_gate(p, r):
    j0 = _first_contact(p, r)
    return bool(np.all(r.force_integral[: j0 + 1] == 0.0)) and abs(r.force_integral[-1] @ _n6(p)) > 1e-3


def _clamp(p, r):
    norms = np.linalg.norm(r.force_integral, axis=1)
    return bool(np.all(norms <= 0.05 * (1 + 1e-12))) and abs(float(norms.max()) - 0.05) <= 1e-12


def _winds_up(p, r):
    return abs(r.force_integral[10] @ _n6(p) - 10 * T * p.task.force) <= 1e-12


def _ramp_moves(p, r):
    steps = np.linalg.norm(np.diff(r.x_d, axis=0), axis=1)
    return float(steps.max()) == pytest.approx(0.1 * T, rel=1e-9) and bool(np.all(steps <= 0.1 * T * (1 + 1e-9)))


def _late(p, r):
    q_now = simulate_arm6(_problem(), FAST, branch=BRANCH, duration=SHORT, sample_period=T, engine="compiled",
                          record_every=1).q
    return float(np.max(np.abs(q_now[-1] - r.q[-1]))) > 1e-9 and bool(np.all(q_now[1] == r.q[1]))


CASES = {
    # id: (tables, run settings, "the feature acts" check)
    "digital-filter-1st-order": ({"sensor": {"cutoff_hz": 60.0}}, {}, _lags),
    "digital-filter-2nd-order": ({"sensor": {"cutoff_hz": 60.0, "filter_order": 2, "damping": 0.6}}, {}, _lags),
    "analog-filter-1st-order-substeps": ({"sensor": {"cutoff_hz": 60.0, "filter": "analog"}},
                                         {"sample_period": 2 * T, "substeps": 2}, _lags),
    "analog-filter-2nd-order-substeps": ({"sensor": {"cutoff_hz": 60.0, "filter": "analog", "filter_order": 2}},
                                         {"sample_period": 2 * T, "substeps": 4}, _lags),
    "sensor-delay": ({"sensor": {"delay_samples": 3}}, {}, _lags),
    "integral-always-unplanned": ({}, {"scenario": "unplanned"}, _winds_up),
    "integral-in-contact": ({"controller": {"integral": "in_contact"}}, {"scenario": "unplanned"}, _in_contact_gate),
    "integral-clamped": ({"controller": {"integral": "clamped", "integral_limit": 0.05}}, {"scenario": "unplanned"},
                         _clamp),
    "ramp": ({"controller": {"approach_speed_limit": 0.1}}, {}, _ramp_moves),
    "computation-delay": ({"controller": {"computation_delay": 1}}, {}, _late),
    "combined-digital": ({"sensor": {"cutoff_hz": 60.0, "filter_order": 2, "delay_samples": 2},
                          "controller": {"integral": "in_contact", "approach_speed_limit": 0.1,
                                         "computation_delay": 1}},
                         {"substeps": 2}, _lags),
    "combined-analog": ({"sensor": {"cutoff_hz": 60.0, "filter": "analog", "filter_order": 2, "delay_samples": 1},
                         "controller": {"integral": "clamped", "integral_limit": 0.05, "approach_speed_limit": 0.5,
                                        "computation_delay": 1}},
                        {"scenario": "unplanned", "substeps": 2, "sample_period": 2 * T},
                        lambda p, r: _clamp(p, r) and _lags(p, r)),
}


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_compiled_digital_loop_matches_the_python_loop(arm, case):
    tables, settings, acts = CASES[case]
    p = _problem(**tables)
    kw = {**dict(branch=BRANCH, duration=SHORT, sample_period=T, record_every=1, rho=1.0, arm=arm), **settings}
    py = simulate_arm6(p, FAST, engine="python", **kw)
    fast = simulate_arm6(p, FAST, engine="compiled", **kw)
    assert (py.summary.engine, fast.summary.engine) == ("python", "compiled")
    np.testing.assert_array_equal(py.t, fast.t)
    np.testing.assert_array_equal(py.t_samples, fast.t_samples)
    for name in ("q", "x", "f", "V", "f_measured", "force_integral", "x_d"):
        a, b = getattr(py, name), getattr(fast, name)
        assert a.shape == b.shape, name
        err = float(np.max(np.abs(a - b)))
        assert err <= TRAJ_RTOL * max(float(np.max(np.abs(a))), 1e-300), (name, err)
    sp, sf = py.summary, fast.summary
    assert (sp.contact_losses, sp.diverged) == (sf.contact_losses, sf.diverged)
    assert sf.max_penetration == pytest.approx(sp.max_penetration, rel=TRAJ_RTOL)
    assert sf.digital_loop == sp.digital_loop
    assert acts(p, fast), "the feature must act in the run"


@pytest.mark.parametrize("sensor", [
    {"cutoff_hz": 50.0, "filter_order": 2, "delay_samples": 2},
    {"cutoff_hz": 50.0, "filter": "analog", "delay_samples": 1},
], ids=["digital-filter", "analog-filter"])
def test_compiled_filtered_delayed_late_loop_reaches_the_6d_equilibrium(arm, sensor):
    # 2 s at 1 kHz on the compiled core; tolerances those of the Python loop's test in
    # tests/test_arm6_digital.py: 1e-7 m in x = (p, L·φ), 1e-7 rad, 1e-4 N
    p = _problem(sensor=sensor, controller={"computation_delay": 1, "integral": "in_contact"})
    r = simulate_arm6(p, FAST, arm=arm, branch=BRANCH, duration=2.0, sample_period=T, engine="compiled")
    assert r.summary.engine == "compiled"
    assert_at_6d_equilibrium(r, p, sensor)


def test_auto_picks_the_compiled_digital_loop_once_its_kernel_is_ready(arm, monkeypatch):
    # the numba core's choice: the C core, which "auto" runs first when a compiler exists
    # (tests/test_ccore6.py), set aside
    from lyapforce.simulation import ccore

    monkeypatch.setattr(ccore, "run6_reason", lambda arm: "set aside by the test")
    p = _problem(sensor={"cutoff_hz": 50.0, "delay_samples": 1},
                 controller={"integral": "in_contact", "approach_speed_limit": 0.1, "computation_delay": 1})
    kw = dict(arm=arm, branch=BRANCH, duration=0.01, sample_period=T)
    assert simulate_arm6(p, FAST, engine="compiled", **kw).summary.core == "numba"
    assert fastsim6.is_ready6(True)
    assert simulate_arm6(p, FAST, **kw).summary.engine == "compiled"  # auto
    # not ready: a short run takes the Python loop, a long one compiles (COMPILE_WORTH_STEPS6)
    monkeypatch.setattr(fastsim6, "is_ready6", lambda digital=False: False)
    assert simulate_arm6(p, FAST, **kw).summary.engine == "python"
    steps = fastsim6.COMPILE_WORTH_STEPS6
    assert arm6_module._engine6(Engine.AUTO, arm, steps - 1, True) == (Engine.PYTHON, "")
    assert arm6_module._engine6(Engine.AUTO, arm, steps, True) == (Engine.COMPILED, "numba")
    assert arm6_module._engine6(Engine.PYTHON, arm, steps, True) == (Engine.PYTHON, "")


def test_what_the_compiled_core_still_lacks_is_refused_by_name(arm):
    everything = _problem(sensor={"cutoff_hz": 50.0, "filter": "analog", "filter_order": 2, "delay_samples": 2},
                          controller={"integral": "clamped", "integral_limit": 0.1, "approach_speed_limit": 0.1,
                                      "computation_delay": 1})
    assert compiled_core_lacks6(everything.sensor, everything.controller) == ()
    noisy = SensorSpec(noise_std=0.1)
    assert compiled_core_lacks6(noisy, everything.controller) == ("sensor.noise_std",)
    # noise: refused by the run (either engine), naming the key
    with pytest.raises(SpecError, match="noise") as info:
        simulate_arm6(_problem(), FAST, arm=arm, branch=BRANCH, duration=0.01, sample_period=T, sensor=noisy,
                      engine="compiled")
    assert info.value.field == "sensor.noise_std"
    # full compensation (9)+(11): the Python loop only, refused naming the engine
    with pytest.raises(SpecError, match="full compensation") as info:
        simulate_arm6(_problem(), FAST, arm=arm, branch=BRANCH, duration=0.01, sample_period=T, controller="full",
                      engine="compiled")
    assert info.value.field == "engine"
    # and the kernel's front refuses a noisy sample rather than dropping the noise
    p = _problem()
    n6 = _n6(p)
    ctl = SampleController(p.sensor, T, p.controller, n=n6, f_d=p.task.force * n6, f_dn=p.task.force,
                           noise=np.zeros((2, 6)))
    z6 = np.zeros(6)
    run = fastsim6.Run6(q0=arm.reference_q, x_d=z6, f_d=z6, n=p.environment.n, x0=np.asarray(p.environment.x0),
                        k=1e4, R0=arm.R0, L=arm.L, gains=FAST, h=T, steps=1, digital=True, sample=ctl)
    with pytest.raises(ValueError, match="noise"):
        fastsim6.run6(fastsim6.arm6_model(arm), run)


@pytest.mark.parametrize("scenario", ["contact", "unplanned"])
def test_the_deployable_digital_example_runs_compiled_with_a_modest_peak_force(arm, scenario):
    # examples/ur5_6dof_digital.toml: T = 1 ms, a 100 Hz second-order filter with 2 samples of
    # latency, the in_contact integral and a 0.01 m/s ramp; with the certified gains of
    # tests/test_sim_arm6.py it reaches (12)-(13) within its 6 s (unplanned: settled at 5.6 s) with
    # a peak normal force near 21-22 N, where examples/ur5_6dof.toml's stepped set point peaks at 73 N
    p = load_problem(ROOT / "examples" / "ur5_6dof_digital.toml")
    r = simulate_arm6(p, Gains(5000.0, 500.0, 0.0, 4.0), arm=arm, branch=BRANCH, scenario=scenario,
                      sample_period=p.simulation.sample_period, engine="compiled")
    s, m = r.summary, r.summary.metrics
    assert s.engine == "compiled" and s.duration == pytest.approx(6.0)
    assert m.converged and s.contact_losses == 0
    assert 10.0 < m.peak_force < 25.0  # N: above f_d, well below the stepped set point's 73 N
    loop = s.digital_loop
    assert (loop["cutoff_hz"], loop["filter_order"], loop["delay_samples"]) == (100.0, 2, 2)
    assert loop["integral"] == "in_contact"


def test_the_sample_period_defaults_to_the_problems(arm):
    # as duration does: a digital problem run without sample_period= runs its digital loop
    p = load_problem(ROOT / "examples" / "ur5_6dof_digital.toml")
    r = simulate_arm6(p, Gains(5000.0, 500.0, 0.0, 4.0), arm=arm, branch=BRANCH, duration=0.02)
    assert r.summary.sample_period == p.simulation.sample_period == 0.001
    assert r.summary.digital_loop is not None and r.summary.digital_loop["delay_samples"] == 2
    c = simulate_arm6(p, Gains(5000.0, 500.0, 0.0, 4.0), arm=arm, branch=BRANCH, duration=0.02, sample_period=0.0,
                      sensor=SensorSpec(), controller_spec=p.controller.__class__())
    assert c.summary.sample_period == 0.0 and c.summary.digital_loop is None
