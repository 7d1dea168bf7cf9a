"""The 6-joint simulation's digital loop as the hardware has it (issue 21): the sensor chain
(digital or analog filter, delay), the integral variants, the set-point ramp and the
computation delay, run by the 3-coordinate loop's own sample code
(:class:`lyapforce.simulation.digital.SampleController`).

Runs are short (1-2 s simulated at T = 1 ms, substeps 1, Python loop: about 0.6 ms a step) and
start on the ``left_up_noflip`` branch so that no bounds are computed. Tolerances are stated
beside each check.
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from lyapforce.cli import app
from lyapforce.errors import SpecError
from lyapforce.simulation.arm6 import equilibrium6, simulate_arm6
from lyapforce.spec import Gains, problem_from_dict

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "ur5_6dof.toml"
BRANCH = "left_up_noflip"
T = 1.0e-3
#: Hand-picked gains whose integral settles within the 2 s runs (k_I = 20 1/s; the certified
#: GAINS of tests/test_sim_arm6.py, k_I = 4 1/s, need about 5 s). The equilibrium (12)-(13) is
#: the loop's for any gains; these converge.
FAST = Gains(5000.0, 500.0, 0.0, 20.0)
#: The recorded measured force against the independent filter: rounding only, N.
FILTER_ATOL = 1e-9


def _problem(**tables):
    d = tomllib.loads(EXAMPLE.read_text())
    d["simulation"]["sample_period"] = T
    for table, values in tables.items():
        d[table] = {**d.get(table, {}), **values}
    return problem_from_dict(d)


@pytest.mark.parametrize("sensor", [
    {"cutoff_hz": 50.0, "delay_samples": 2},
    {"cutoff_hz": 50.0, "filter": "analog", "delay_samples": 1},
], ids=["digital-filter", "analog-filter"])
def test_filtered_delayed_late_loop_reaches_the_6d_equilibrium(sensor):
    # a first-order filter, a sensor delay and a one-sample computation delay: the steady state
    # is still (12)-(13) in 6-D (2 s at 1 kHz)
    p = _problem(sensor=sensor, controller={"computation_delay": 1, "integral": "always"})
    # the Python loop, the reference (the compiled core's run of it: tests/test_fastsim6_digital.py)
    r = simulate_arm6(p, FAST, branch=BRANCH, duration=2.0, sample_period=T, engine="python")
    assert r.summary.engine == "python"
    assert_at_6d_equilibrium(r, p, sensor)


def assert_at_6d_equilibrium(r, p, sensor) -> None:  # noqa: ANN001 - Arm6Result, Problem, dict
    """A 2 s run with a one-sample computation delay ends at the 6-D equilibrium (12)-(13).

    Tolerances: 1e-7 m in x = (p, L·φ), 1e-7 rad, 1e-4 N (the runs reach ~1e-9 m, 1e-8 rad, 1e-6 N).
    """
    s = r.summary
    assert not s.diverged and s.contact_losses == 0
    x_inf, f_inf = equilibrium6(p, p.environment.stiffness)
    np.testing.assert_allclose(r.x[-1], x_inf, rtol=0, atol=1e-7)
    np.testing.assert_allclose(np.asarray(s.phi_final), np.asarray(s.phi_d), rtol=0, atol=1e-7)
    np.testing.assert_allclose(r.f[-1], f_inf, rtol=0, atol=1e-4)
    np.testing.assert_allclose(r.f_measured[-1], f_inf, rtol=0, atol=1e-4)
    assert np.linalg.norm(r.x[0] - x_inf) > 1e-3  # it started away from it
    loop = s.digital_loop
    assert loop["computation_delay"] == 1 and loop["delay_samples"] == sensor["delay_samples"]
    assert loop["filter"] == sensor.get("filter", "digital") and loop["cutoff_hz"] == 50.0


def test_sensed_force_is_an_independent_first_order_filter_of_the_raw_force():
    # along n: u_j = r_{j-d} (the register holds r_0 before the first sample), then
    # m_j = a m_{j-1} + (1 - a) u_j with a = exp(-2π f_c T) (the ZOH equivalent of ω_c/(s + ω_c)),
    # started at rest (m_{-1} = u_0), read after the update; written here from its definition
    fc, d = 40.0, 3
    p = _problem(sensor={"cutoff_hz": fc, "delay_samples": d})
    r = simulate_arm6(p, FAST, branch=BRANCH, duration=0.5, sample_period=T, engine="python")
    S = r.t_samples.size
    np.testing.assert_allclose(r.t[:S], r.t_samples, rtol=0, atol=1e-15)  # record_every 1, substeps 1
    n6 = np.concatenate([p.environment.n, np.zeros(3)])
    raw = r.f[:S] @ n6
    a = math.exp(-2.0 * math.pi * fc * T)
    m_prev, expected = raw[0], np.empty(S)
    for j in range(S):
        u = raw[max(j - d, 0)]
        m_prev = a * m_prev + (1.0 - a) * u
        expected[j] = m_prev
    assert np.ptp(raw) > 1.0  # the force moves (the test would pass vacuously otherwise)
    np.testing.assert_allclose(r.f_measured @ n6, expected, rtol=0, atol=FILTER_ATOL)
    np.testing.assert_array_equal(r.f_measured[:, 3:], 0.0)  # no moment: n = (n_p, 0)
    assert np.max(np.abs(r.f_measured @ n6 - raw)) > 0.1  # and the filter does act


def _unplanned(controller, duration=0.6):
    p = _problem(controller=controller)
    # the Python loop, the reference (the compiled core runs the variants too: tests/test_fastsim6_digital.py)
    return p, simulate_arm6(p, FAST, branch=BRANCH, duration=duration, sample_period=T, scenario="unplanned",
                            engine="python")


def _first_contact(p, r):
    n6 = np.concatenate([p.environment.n, np.zeros(3)])
    fn = r.f_measured @ n6
    hits = np.flatnonzero(fn > 0.0)
    assert hits.size and hits[0] > 10, "the unplanned run must spend samples in free space"
    return int(hits[0]), n6


def test_in_contact_integral_stays_zero_in_free_space():
    p, r = _unplanned({"integral": "in_contact"})
    j0, n6 = _first_contact(p, r)
    np.testing.assert_array_equal(r.force_integral[: j0 + 1], 0.0)  # exactly: no update before contact
    assert abs(r.force_integral[-1] @ n6) > 1e-3  # it runs once in contact


def test_always_integral_winds_up_in_free_space_by_the_rectangle_rule():
    p, r = _unplanned({"integral": "always"})
    j0, n6 = _first_contact(p, r)
    # σ_j = j T f_d while the measured force is zero (rounding of j additions: 1e-12 N·s)
    j = np.arange(j0 + 1)
    np.testing.assert_allclose(r.force_integral[: j0 + 1] @ n6, j * T * p.task.force, rtol=0, atol=1e-12)


def test_clamped_integral_stays_within_its_limit_and_reaches_it():
    limit = 0.05
    p, r = _unplanned({"integral": "clamped", "integral_limit": limit})
    j0, _ = _first_contact(p, r)
    norms = np.linalg.norm(r.force_integral, axis=1)
    assert np.all(norms <= limit * (1 + 1e-12))
    assert norms[j0] == pytest.approx(limit, rel=1e-12)  # it wound up to the limit in free space


def test_ramp_moves_the_set_point_at_the_speed_limit_in_x():
    v = 0.1
    p = _problem(controller={"approach_speed_limit": v})
    r = simulate_arm6(p, FAST, branch=BRANCH, duration=0.5, sample_period=T, scenario="unplanned", engine="python")
    xd = r.x_d
    steps = np.linalg.norm(np.diff(xd, axis=0), axis=1)
    assert np.all(steps <= v * T * (1 + 1e-9))  # never faster than v in x = (p, L·φ)
    np.testing.assert_allclose(xd[0], r.x[0], rtol=0, atol=1e-15)  # from the start's x
    target = np.asarray(_problem().pose_box().x_of(p.task.position, p.task.orientation))
    np.testing.assert_allclose(xd[-1], target, rtol=0, atol=1e-15)  # and it arrives
    assert steps.max() == pytest.approx(v * T, rel=1e-9)


def test_computation_delay_changes_the_run_and_nothing_else_at_the_first_sample():
    runs = [simulate_arm6(_problem(controller={"computation_delay": cd}), FAST, branch=BRANCH, duration=0.05,
                          sample_period=T, engine="python") for cd in (0, 1)]
    # the first period holds w_0 either way; after it the late command shows
    np.testing.assert_array_equal(runs[0].q[1], runs[1].q[1])
    assert np.max(np.abs(runs[0].q[-1] - runs[1].q[-1])) > 1e-9


def test_noise_and_a_continuous_sensor_chain_are_refused_by_the_run():
    from lyapforce.spec import SensorSpec

    p = _problem()
    with pytest.raises(SpecError) as info:
        simulate_arm6(p, FAST, branch=BRANCH, duration=0.01, sample_period=T, sensor=SensorSpec(noise_std=0.1))
    assert info.value.field == "sensor.noise_std"
    with pytest.raises(SpecError) as info:
        simulate_arm6(_problem(sensor={"cutoff_hz": 50.0}), FAST, branch=BRANCH, duration=0.01, sample_period=0.0)
    assert info.value.field == "sensor" and "sample period" in info.value.message


# ------------------------------------------------------------------ the command line
def _write(tmp_path, **tables):
    d = tomllib.loads(EXAMPLE.read_text())
    d["simulation"]["sample_period"] = T
    for table, values in tables.items():
        d[table] = {**d.get(table, {}), **values}
    lines = []
    for key, value in d.items():
        if not isinstance(value, dict):
            lines.append(f"{key} = {json.dumps(value)}")
    for key, value in d.items():
        if isinstance(value, dict):
            lines.append(f"[{key}]")
            for k, v in value.items():
                if isinstance(v, dict):
                    v = "{ " + ", ".join(f"{a} = {json.dumps(b)}" for a, b in v.items()) + " }"
                    lines.append(f"{k} = {v}")
                else:
                    lines.append(f"{k} = {json.dumps(v)}")
    path = tmp_path / "six.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


GAIN_FLAGS = ["--kp", "5000", "--kd", "500", "--kf", "0", "--ki", "20"]


@pytest.mark.parametrize(("tables", "argv", "field"), [
    ({"sensor": {"noise_std": 0.1}}, [], "sensor.noise_std"),
    ({"sensor": {"cutoff_hz": 50.0}, "simulation": {"sample_period": 0.0}}, [], "sensor"),
    ({"controller": {"integral": "in_contact"}, "simulation": {"sample_period": 0.0}}, [], "controller.integral"),
    ({}, ["--noise", "0.1"], "--noise"),
    ({"sensor": {"cutoff_hz": 50.0}}, ["--sample-period", "0"], "--sample-period"),
    ({"simulation": {"sample_period": 0.0}}, ["--cutoff-hz", "100"], "--cutoff-hz"),
], ids=["noise", "continuous-sensor", "continuous-variant", "noise-flag", "continuous-run-of-a-sensor",
        "filter-flag-on-a-continuous-problem"])
def test_what_is_still_not_modelled_exits_2_naming_the_field(tmp_path, tables, argv, field):
    path = _write(tmp_path, **tables)
    r = CliRunner().invoke(app, ["simulate", str(path), *GAIN_FLAGS, "--duration", "0.01", *argv])
    assert r.exit_code == 2, r.output
    assert field in r.output


def test_validate_accepts_a_digital_six_dof_problem_with_a_sensor(tmp_path):
    path = _write(tmp_path, sensor={"cutoff_hz": 50.0, "delay_samples": 1},
                  controller={"integral": "in_contact", "computation_delay": 1})
    r = CliRunner().invoke(app, ["validate", str(path)])
    assert r.exit_code == 0, r.output


@pytest.mark.slow  # the gains are given, but simulate still bounds the 6×6 B over the pose box (~15 s)
def test_simulate_cli_runs_the_six_dof_digital_loop(tmp_path):
    path = _write(tmp_path, sensor={"cutoff_hz": 50.0, "delay_samples": 1}, controller={"computation_delay": 1})
    r = CliRunner().invoke(app, ["simulate", str(path), *GAIN_FLAGS, "--duration", "0.3", "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)["summary"]
    # either loop runs it (auto: compiled once its digital kernel is cached, else Python for 300 steps)
    assert s["engine"] in ("python", "compiled") and s["digital_loop"]["delay_samples"] == 1
    assert "50 Hz first-order digital" in s["digital_loop"]["description"]


@pytest.mark.slow  # bounds of the 6×6 B over the pose box (~15 s) and two point-model confirmation runs
def test_envelope_of_a_six_dof_in_contact_problem_confirms_its_approach_limit(tmp_path):
    # the in_contact integral bounds the approach speed, which the envelope confirms by nonlinear
    # runs of the point model on the position channels (it refused the 6-DOF keys before)
    path = _write(tmp_path, controller={"integral": "in_contact"})
    r = CliRunner().invoke(app, ["envelope", str(path), "--kp", "5000", "--kd", "500", "--kf", "0", "--ki", "4"])
    assert r.exit_code == 0, r.output
    assert r.output.count("agrees with the analysis") == 2
