"""The envelope: stiffness limits, the approach-speed limit, the sensor in the loop.

Validation against closed forms derived by hand for reduced loops (tolerances stated where
used):

* pure integral force control on a spring through a ZOH, ``u_j = u_{j-1} + k_I T (f_d - m_j)``,
  ``f_j = k u_{j-1}``, built from the same sensor chain as the envelope's loop: with
  ``a = k_I k T`` the loop ``F_{j+1} = F_j - a m_j`` is stable iff ``a < 2`` (ideal sensor),
  ``a < 1`` (one-sample delay), ``a < 2 sin(π/(2(2d+1)))`` (d samples: the roots of
  ``z^{d+1} - z^d + a``), and ``a < 4/α - 2`` with the first-order filter
  ``m_j = m_{j-1} + α(f_j - m_{j-1})`` (char. polynomial ``z² - (2 - α - aα) z + (1 - α)``,
  Jury's ``P(-1) > 0``);
* the mass-spring normal channel under sampled PD (``k_I → 0``): with ``ω² = k/β``,
  ``c = cos ωT``, ``s = sin ωT`` the ZOH loop has ``det = 1 + g(1-c) - (k_D/β) s/ω`` and
  ``tr = 2c - g(1-c) - (k_D/β) s/ω``, ``g = (k_P + k_F k)/k``, so Jury's ``P(-1) > 0`` is
  ``k_D tan(ωT/2) < β ω``: the sampled limit in k;
* the continuous Routh bound ``k_D (k_P + k'_F k) > λ_M k_I k`` on both sides.
"""

from __future__ import annotations

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
import scipy.optimize

from lyapforce.envelope import (
    EnvelopeStatus,
    approach_runs,
    approach_speed_max,
    confirm_approach,
    envelope,
    k_max_continuous,
    k_max_sampled,
)
from lyapforce.errors import SpecError
from lyapforce.linear import closed_loop_matrix, hurwitz_margin
from lyapforce.robots import PointRobot
from lyapforce.sampled import (
    SamplePeriodConstraint,
    discrete_closed_loop,
    sensor_chain,
    sensor_closed_loop,
)
from lyapforce.simulate import SensorModel, simulate
from lyapforce.spec import (
    ControllerSpec,
    Environment,
    Gains,
    PlantBounds,
    SensorSpec,
    SimulationSpec,
    problem_from_dict,
)

#: Relative step either side of a limit.
SIDE = 1e-3
#: Agreement of a bisected limit with its closed form (the bisection's own rtol is 1e-4).
LIMIT_RTOL = 1e-3


def _radius(M: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def _spring_integral_loop(a: float, sensor: SensorSpec | None, T: float = 1e-3) -> np.ndarray:
    """``F_{j+1} = F_j - a m_j``, ``m = chain(F)``: integral force control on a static spring."""
    A, B, C, D = sensor_chain(sensor, T)
    ns = A.shape[0]
    M = np.zeros((1 + ns, 1 + ns))
    M[0, 0] = 1.0 - a * D[0, 0]
    M[0, 1:] = -a * C[0]
    M[1:, 0] = B[:, 0]
    M[1:, 1:] = A
    return M


@pytest.mark.parametrize(
    ("sensor", "bound"),
    [
        (None, 2.0),
        (SensorSpec(delay_samples=1), 1.0),
        (SensorSpec(delay_samples=2), 2.0 * math.sin(math.pi / 10.0)),
        (SensorSpec(delay_samples=3), 2.0 * math.sin(math.pi / 14.0)),
        (SensorSpec(cutoff_hz=50.0), 4.0 / (1.0 - math.exp(-2 * math.pi * 50.0 * 1e-3)) - 2.0),
    ],
    ids=["ideal", "delay1", "delay2", "delay3", "filter50Hz"],
)
def test_integral_force_control_on_a_spring_classical_limits(sensor, bound):
    assert _radius(_spring_integral_loop(bound * (1 - SIDE), sensor)) < 1.0
    assert _radius(_spring_integral_loop(bound * (1 + SIDE), sensor)) > 1.0


@pytest.mark.parametrize(
    "sensor",
    [SensorSpec(cutoff_hz=30.0), SensorSpec(cutoff_hz=80.0, filter_order=2, damping=0.4),
     SensorSpec(cutoff_hz=10.0, filter_order=2, delay_samples=3), SensorSpec(delay_samples=4)],
    ids=["order1", "order2", "order2-delay", "delay"],
)
def test_sensor_chain_unit_dc_gain_and_delay(sensor):
    A, B, C, D = sensor_chain(sensor, 1e-3)
    dc = C @ np.linalg.solve(np.eye(A.shape[0]) - A, B) + D
    assert dc[0, 0] == pytest.approx(1.0, rel=1e-12)
    # impulse response: zero for the first d samples, then the filter's
    s = np.zeros(A.shape[0])
    out = []
    for j in range(12):
        r = 1.0 if j == 0 else 0.0
        out.append(float(C[0] @ s + D[0, 0] * r))
        s = A @ s + B[:, 0] * r
    d = sensor.delay_samples
    assert out[:d] == [0.0] * d
    assert out[d] > 0.0


def test_first_order_chain_is_the_simulation_filter():
    T, fc = 1e-3, 40.0
    a = 1.0 - math.exp(-2 * math.pi * fc * T)
    A, B, C, D = sensor_chain(SensorSpec(cutoff_hz=fc), T)
    rng = np.random.default_rng(3)
    u = rng.normal(size=50)
    s, y_prev, worst = np.zeros(1), 0.0, 0.0
    for uj in u:
        m = float(C[0] @ s + D[0, 0] * uj)
        y_prev = y_prev + a * (uj - y_prev)
        worst = max(worst, abs(m - y_prev))
        s = A @ s + B[:, 0] * uj
    assert worst < 1e-13


def test_ideal_sensor_loop_has_the_eigenvalues_of_the_existing_sampled_loop(rng):
    for _ in range(5):
        g = Gains(*rng.uniform([100, 10, 0, 0.5], [5000, 500, 5, 50]))
        beta, k, T = rng.uniform(1, 20), 10 ** rng.uniform(3, 6), 10 ** rng.uniform(-4, -2.5)
        a = np.sort_complex(np.linalg.eigvals(sensor_closed_loop(g, beta, k, T)))
        b = np.sort_complex(np.linalg.eigvals(discrete_closed_loop(g, beta, k, T)))
        assert np.max(np.abs(a - b)) < 1e-9


def test_sampled_pd_on_mass_spring_matches_hand_characteristic_polynomial(rng):
    for _ in range(5):
        kp, kd, kf = rng.uniform(10, 3000), rng.uniform(5, 300), rng.uniform(0, 3)
        beta, k, T = rng.uniform(1, 20), 10 ** rng.uniform(3, 6), 1e-3
        g = SimpleNamespace(kp=kp, kd=kd, kf=kf, ki=0.0)
        eig = np.linalg.eigvals(sensor_closed_loop(g, beta, k, T))
        w = math.sqrt(k / beta)
        c, s = math.cos(w * T), math.sin(w * T)
        gg = (kp + kf * k) / k
        tr = 2 * c - gg * (1 - c) - kd / beta * s / w
        det = 1 + gg * (1 - c) - kd / beta * s / w
        for z in np.roots([1.0, -tr, det]):
            assert np.min(np.abs(eig - z)) < 1e-8 * max(1.0, abs(z))


def test_k_max_sampled_matches_the_jury_closed_form():
    beta, T = 5.0, 1e-3
    g = Gains(1.0, 100.0, 0.0, 1e-3)
    pb = PlantBounds(lambda_max=beta, phi=0.0, lambda_min=beta)

    def jury(omega: float) -> float:  # P(-1)/2 of the normal channel: > 0 stable
        return beta * omega - g.kd * math.tan(omega * T / 2)

    omega = scipy.optimize.brentq(jury, 1.0, (math.pi - 1e-9) / T, xtol=1e-12)
    k_star = beta * omega**2
    lim = k_max_sampled(g, pb, T)
    assert lim.status is EnvelopeStatus.BOUNDED
    assert lim.k_max == pytest.approx(k_star, rel=LIMIT_RTOL)
    # continuous time: k'_F k_D = 100 >= λ_M k_I, stable at every k
    assert k_max_continuous(g, pb) is None


@pytest.mark.parametrize(
    "gains", [Gains(2000, 50, 0, 20), Gains(800, 120, 1.5, 80)], ids=["kf0", "kf1.5"]
)
def test_k_max_continuous_routh_both_sides(gains):
    pb = PlantBounds(lambda_max=5.0, phi=0.0, lambda_min=1.0)
    k_star = k_max_continuous(gains, pb)
    assert k_star is not None
    for beta in (1.0, 5.0):
        assert hurwitz_margin(gains.kp, gains.kd, gains.kf, gains.ki, beta, k_star * (1 - SIDE)) > 0
    assert hurwitz_margin(gains.kp, gains.kd, gains.kf, gains.ki, 5.0, k_star * (1 + SIDE)) < 0
    # independent: eigenvalues of the linearised loop (27) at β = λ_M
    below = np.linalg.eigvals(closed_loop_matrix(gains, 5.0, k_star * (1 - SIDE))).real.max()
    above = np.linalg.eigvals(closed_loop_matrix(gains, 5.0, k_star * (1 + SIDE))).real.max()
    assert below < 0 < above


def test_k_max_continuous_unbounded_exactly_when_kf_kd_dominates():
    pb = PlantBounds(lambda_max=5.0, phi=0.0, lambda_min=1.0)
    # k'_F k_D = λ_M k_I (1 + 1e-6): unbounded, stable at a huge k
    g = Gains(1000.0, 100.0, 0.0, 100.0 / 5.0 / (1 + 1e-6))
    assert k_max_continuous(g, pb) is None
    assert np.linalg.eigvals(closed_loop_matrix(g, 5.0, 1e12)).real.max() < 0
    # just on the other side: bounded
    g2 = replace(g, ki=100.0 / 5.0 * (1 + 1e-6))
    assert k_max_continuous(g2, pb) is not None


def test_k_max_sampled_unstable_at_every_stiffness():
    # k_D T / β = 5 > 2: sampled damping of the free mass is already unstable
    pb = PlantBounds(lambda_max=4.0, phi=0.0, lambda_min=2.0)
    lim = k_max_sampled(Gains(100.0, 1000.0, 0.0, 1.0), pb, 0.01)
    assert lim.status is EnvelopeStatus.UNSTABLE and lim.k_max == 0.0


def test_filter_and_delay_lower_the_sampled_limit():
    pb = PlantBounds(lambda_max=5.0, phi=0.0, lambda_min=2.0)
    g = Gains(1000.0, 100.0, 2.0, 5.0)
    ideal = k_max_sampled(g, pb, 1e-3).k_max
    filt = k_max_sampled(g, pb, 1e-3, sensor=SensorSpec(cutoff_hz=20.0)).k_max
    both = k_max_sampled(g, pb, 1e-3, sensor=SensorSpec(cutoff_hz=20.0, delay_samples=2)).k_max
    assert both < filt < ideal


def test_sensor_constraint_uses_the_sensor():
    prob = _point_problem(sensor=SensorSpec(cutoff_hz=20.0, delay_samples=2),
                          stiffness=(5e3, 2e4))
    g = Gains(1000.0, 100.0, 2.0, 5.0)
    plain = SamplePeriodConstraint.from_problem(replace(prob, sensor=SensorSpec()), with_sensor=True)
    with_sensor = SamplePeriodConstraint.from_problem(prob, with_sensor=True)
    without = SamplePeriodConstraint.from_problem(prob)
    assert plain.satisfied(g)
    assert not with_sensor.satisfied(g)
    assert without.satisfied(g) and without.sensor is None


# --------------------------------------------------------------------------- simulations
BETA = 5.0


def _point_problem(*, sensor=None, stiffness=(1e3, 1e3), T=1e-3, duration=3.0, controller=None,
                   max_force=None):
    lo, hi = stiffness
    data = {
        "bounds": {"lambda_max": BETA, "lambda_min": BETA, "phi": 0.0},
        "environment": {"normal": [0, 0, 1], "point": [0, 0, 0], "stiffness": lo,
                        "stiffness_min": lo, "stiffness_max": hi},
        "task": {"position": [0, 0, 0.01], "force": 10.0},
        "simulation": {"duration": duration, "sample_period": T, "start_offset": 0.02},
    }
    if max_force is not None:
        data["design"] = {"max_force": max_force}
    p = problem_from_dict(data)
    if sensor is not None:
        p = replace(p, sensor=sensor)
    if controller is not None:
        p = replace(p, controller=controller)
    return p


def _late_bounces(res) -> int:
    """Contact losses in the second half of a run (persistent bouncing)."""
    pen = res.x @ np.array([0.0, 0.0, 1.0])
    half = pen[len(pen) // 2:] > 0
    return int(np.count_nonzero(half[:-1] & ~half[1:]))


def _robot():
    return PointRobot(masses=(BETA,) * 3, weights=np.zeros((3, 3)))


@pytest.mark.slow
def test_continuous_limit_by_simulation_either_side():
    g = Gains(2000.0, 50.0, 0.0, 20.0)
    k_star = k_max_continuous(g, PlantBounds(lambda_max=BETA, phi=0.0, lambda_min=BETA))
    assert k_star == pytest.approx(2000.0, rel=1e-12)  # k_D k_P / (λ_M k_I - k_D)
    out = []
    for f in (0.8, 1.25):
        p = _point_problem(stiffness=(k_star * f, k_star * f), T=0.0, duration=5.0)
        res = simulate(p, g, robot=_robot(), sample_period=0.0, step=1e-3, scenario="contact",
                       tangential_offset=0.0, compute_lyapunov=False)
        out.append(_late_bounces(res))
    assert out[0] == 0 and out[1] > 0


@pytest.mark.slow
def test_sampled_limit_by_simulation_either_side():
    s = SensorSpec(cutoff_hz=20.0, delay_samples=2)
    g = Gains(1000.0, 100.0, 2.0, 5.0)
    lim = k_max_sampled(g, PlantBounds(lambda_max=BETA, phi=0.0, lambda_min=BETA), 1e-3, sensor=s)
    assert k_max_continuous(g, PlantBounds(lambda_max=BETA, phi=0.0)) is None
    out = []
    for f in (0.8, 1.25):
        k = lim.k_max * f
        p = _point_problem(sensor=s, stiffness=(k, k))
        res = simulate(p, g, robot=_robot(), scenario="contact", tangential_offset=0.0,
                       compute_lyapunov=False, substeps=2)
        out.append(_late_bounces(res))
    assert out[0] == 0 and out[1] > 0


@pytest.mark.slow
@pytest.mark.parametrize("variant", ["always", "in_contact"])
def test_approach_limit_confirmed_by_nonlinear_simulation(variant):
    g = Gains(2000.0, 150.0, 0.5, 5.0)
    cs = ControllerSpec(integral=variant)
    p = _point_problem(stiffness=(1e4, 1e4), controller=cs, duration=1.5, max_force=25.0)
    pb = PlantBounds(lambda_max=BETA, phi=0.0, lambda_min=BETA)
    lim = approach_speed_max(g, pb, (1e4, 1e4), T=1e-3, f_dn=10.0, setpoint_depth=0.01,
                             start_offset=0.02, settle=1.5, controller=cs, max_force=25.0,
                             speeds=(0.02, 2.0), n_scan=10)
    assert lim.status is EnvelopeStatus.BOUNDED
    checks = confirm_approach(p, g, lim, settle=1.5)
    assert [c.predicted_ok for c in checks] == [True, False]
    assert all(c.agrees for c in checks), checks


def test_in_contact_integral_holds_in_free_space_and_clamped_stays_bounded():
    g = Gains(1000.0, 100.0, 0.0, 5.0)
    for cs in (ControllerSpec(integral="in_contact"),
               ControllerSpec(integral="clamped", integral_limit=0.05)):
        p = _point_problem(controller=cs, duration=0.3)
        res = simulate(p, g, robot=_robot(), scenario="unplanned", tangential_offset=0.0,
                       compute_lyapunov=False)
        norm = np.linalg.norm(res.force_integral, axis=1)
        free = (res.x[:, 2] <= 0) & (res.f_measured[:, 2] <= cs.threshold(10.0))
        if cs.integral == "in_contact":
            first_contact = int(np.argmax(~free))
            assert np.all(norm[: first_contact + 1] == 0.0)
        else:
            assert norm.max() <= 0.05 * (1 + 1e-12)
            assert norm.max() == pytest.approx(0.05)  # the clamp was active
    # always: the printed law winds up at f_d per second in free space
    res = simulate(_point_problem(duration=0.05), g, robot=_robot(), scenario="unplanned",
                   tangential_offset=0.0, compute_lyapunov=False)
    assert res.force_integral[-1, 2] == pytest.approx(10.0 * res.t[-1], rel=1e-12)


def test_approach_speed_limit_moves_the_set_point_at_that_speed():
    cs = ControllerSpec(approach_speed_limit=0.05)
    p = _point_problem(controller=cs, duration=0.2)
    res = simulate(p, Gains(1000.0, 100.0, 0.0, 5.0), robot=_robot(), scenario="unplanned",
                   tangential_offset=0.0, compute_lyapunov=False)
    speed = np.linalg.norm(np.diff(res.x_d, axis=0), axis=1) / np.diff(res.t)
    assert np.allclose(speed, 0.05, rtol=1e-9)


def test_simulated_sensor_delay_shifts_the_measurement():
    d = 3
    p = _point_problem(sensor=SensorSpec(delay_samples=d), duration=0.05, stiffness=(1e4, 1e4))
    res = simulate(p, Gains(1000.0, 100.0, 0.0, 5.0), robot=_robot(), scenario="contact",
                   tangential_offset=0.0, compute_lyapunov=False)
    assert np.allclose(res.f_measured[d:], res.f[:-d], rtol=0, atol=1e-12)
    assert SensorModel.from_spec(p.sensor).delay_samples == d


# --------------------------------------------------------------------------- the result
def test_envelope_of_a_point_problem_has_the_three_numbers():
    p = replace(_point_problem(stiffness=(5e3, 2e4), duration=1.0),
                gains=Gains(2000.0, 150.0, 0.5, 5.0))
    env = envelope(p, confirm=False, figure=False)
    d = env.to_dict()
    assert set(d) >= {"k_max_continuous", "k_max_sampled", "approach_speed_max", "summary"}
    assert d["k_max_continuous"] is None  # k'_F k_D = 225 > λ_M k_I = 25
    assert d["k_max_sampled"] == env.k_max_sampled.k_max > 2e4
    line = env.summary()
    assert line.startswith("stable on surfaces up to ") and "at T = 1 ms" in line
    assert "with no force filter" in line and "bounce-free approach" in line


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("tables", "field"),
    [
        ({"sensor": {"cutoff_hz": 600.0}}, "sensor.cutoff_hz"),
        ({"sensor": {"cutoff_hz": 500.0}}, "sensor.cutoff_hz"),
        ({"sensor": {"delay_samples": -1}}, "sensor.delay_samples"),
        ({"sensor": {"delay_samples": 1.5}}, "sensor.delay_samples"),
        ({"sensor": {"filter_order": 3}}, "sensor.filter_order"),
        ({"sensor": {"damping": 0.0}}, "sensor.damping"),
        ({"sensor": {"noise_std": -1.0}}, "sensor.noise_std"),
        ({"sensor": {"cutoff_hz": 50.0}, "simulation": {"sample_period": 0.0}}, "sensor"),
        ({"controller": {"integral": "sometimes"}}, "controller.integral"),
        ({"controller": {"integral": "clamped"}}, "controller.integral_limit"),
        ({"controller": {"integral": "clamped", "integral_limit": 0.0}}, "controller.integral_limit"),
        ({"controller": {"approach_speed_limit": -0.1}}, "controller.approach_speed_limit"),
        ({"design": {"max_force": 10.0}}, "design.max_force"),
        ({"design": {"approach_speed": 0.0}}, "design.approach_speed"),
    ],
    ids=lambda v: v if isinstance(v, str) else None,
)
def test_bad_sensor_and_controller_input_names_the_field(tables, field):
    data = {"bounds": {"lambda_max": 5.0, "phi": 1.0}, "task": {"force": 10.0},
            "simulation": {"sample_period": 1e-3}}
    for key, value in tables.items():
        data[key] = {**data.get(key, {}), **value}
    with pytest.raises(SpecError, match=field.replace(".", r"\.")):
        problem_from_dict(data)


def test_continuous_run_refuses_digital_integral_variants():
    p = _point_problem(T=0.0, controller=ControllerSpec(integral="in_contact"))
    with pytest.raises(SpecError, match="controller.integral"):
        simulate(p, Gains(1000.0, 100.0, 0.0, 5.0), robot=_robot(), sample_period=0.0)


def test_environment_helper_is_consistent():
    # the problem helper builds what it says (guards the tests above)
    p = _point_problem(stiffness=(2e3, 4e3))
    assert p.environment == Environment((0, 0, 1), (0, 0, 0), 2e3, 2e3, 4e3)
    assert p.simulation == SimulationSpec(3.0, 1e-3, 0.02)


# --------------------------------------------------------------------------- command line
def test_cli_envelope_json_and_plot(tmp_path):
    import json

    from typer.testing import CliRunner

    from lyapforce.cli import app

    fig = tmp_path / "env.png"
    r = CliRunner().invoke(app, ["envelope", "examples/point_mass.toml", "--kp", "4000", "--kd",
                                 "375", "--kf", "0", "--ki", "16.3", "--json", "--no-confirm",
                                 "--plot", str(fig)])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["k_max_continuous"] is None and d["k_max_sampled"] > 4e4
    assert d["approach_speed_max"] > 0 and d["gain_source"] == "given"
    assert fig.stat().st_size > 0


@pytest.mark.parametrize(
    ("args", "field"),
    # A value given on the command line is named by its flag, not by the [controller] field.
    [(["--integral", "sometimes"], "error: --integral: unknown variant"),
     (["--integral", "clamped"], "give --integral-limit"),
     (["--integral-limit", "-1"], "error: --integral-limit:"),
     (["--plot", "x.pdf"], "--plot")],
    ids=["variant", "no-limit", "negative-limit", "plot-suffix"],
)
def test_cli_envelope_bad_input_exit_2(args, field):
    from typer.testing import CliRunner

    from lyapforce.cli import app

    r = CliRunner().invoke(app, ["envelope", "examples/point_mass.toml", *args])
    assert r.exit_code == 2
    assert field in r.output and "Traceback" not in r.output


# --------------------------------------------------------------------------- the workflow
def test_design_checks_given_gains_with_the_sensor_in_the_loop():
    from lyapforce.status import SamplePeriodStatus
    from lyapforce.workflow import design

    g = Gains(1000.0, 100.0, 4.0, 5.0)
    p = _point_problem(stiffness=(1e4, 4e4))
    assert design(p, g).sample_period is SamplePeriodStatus.MET
    slow = replace(p, sensor=SensorSpec(cutoff_hz=5.0, delay_samples=10))
    d = design(slow, g)
    assert d.sample_period is SamplePeriodStatus.VIOLATED
    assert d.sampled.spectral_radius > 1.0


@pytest.mark.slow
def test_tune_names_the_sensor_when_it_blocks():
    from lyapforce.errors import InfeasibleError
    from lyapforce.spec import Range, load_problem
    from lyapforce.workflow import design

    p = load_problem("examples/point_mass.toml")
    p = replace(p, limits=replace(p.limits, kf=Range(2.0, 5.0, "limits.kf")),
                sensor=SensorSpec(cutoff_hz=5.0, delay_samples=10))
    with pytest.raises(InfeasibleError, match="sensor.cutoff_hz") as info:
        design(p)
    assert {"sensor.cutoff_hz", "sensor.delay_samples"} <= set(info.value.blocking)


def test_problem_file_sensor_and_controller_tables(tmp_path):
    from lyapforce.spec import load_problem

    f = tmp_path / "p.toml"
    f.write_text(
        '[bounds]\nlambda_max = 5.0\nphi = 1.0\n'
        '[sensor]\ncutoff_hz = 100.0\nfilter_order = 2\ndamping = 0.5\ndelay_samples = 2\n'
        '[controller]\nintegral = "clamped"\nintegral_limit = 3.0\napproach_speed_limit = 0.1\n'
        '[design]\nmax_force = 50.0\napproach_speed = 0.05\n'
    )
    p = load_problem(f)
    assert p.sensor == SensorSpec(100.0, 2, 0.5, 2, 0.0)
    assert p.controller == ControllerSpec("clamped", 3.0, None, 0.1)
    assert (p.design.max_force, p.design.approach_speed) == (50.0, 0.05)


def test_cli_simulate_sensor_and_integral_flags():
    import json

    from typer.testing import CliRunner

    from lyapforce.cli import app

    r = CliRunner().invoke(app, ["simulate", "examples/point_mass.toml", "--kp", "2000", "--kd",
                                 "150", "--kf", "0.5", "--ki", "5", "--scenario", "unplanned",
                                 "--duration", "0.2", "--delay-samples", "2", "--integral",
                                 "in_contact", "--approach-speed-limit", "0.1", "--json", "-q"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["duration"] == pytest.approx(0.2)
    bad = CliRunner().invoke(app, ["simulate", "examples/point_mass.toml", "--delay-samples", "-1"])
    assert bad.exit_code == 2 and "error: --delay-samples:" in bad.output  # the flag is named


# --------------------------------------------------------------------------- design requirement
def test_given_gains_are_checked_against_max_force_and_approach_speed():
    from lyapforce.workflow import design

    g = Gains(2000.0, 150.0, 0.5, 5.0)
    p = _point_problem(stiffness=(1e4, 1e4), duration=1.5, max_force=25.0)
    ok = design(replace(p, design=replace(p.design, approach_speed=0.05)), g)
    assert ok.envelope_requirement.met and ok.gains == g
    fast = design(replace(p, design=replace(p.design, approach_speed=0.5)), g)
    assert not fast.envelope_requirement.met and fast.gains == g
    assert "design.max_force" in fast.note
    assert design(p, g).envelope_requirement.met  # max_force alone: some bounce-free speed


@pytest.mark.slow
def test_tune_meets_max_force_and_approach_speed_or_names_the_blocking_limit():
    from lyapforce.errors import InfeasibleError
    from lyapforce.spec import load_problem
    from lyapforce.workflow import design

    p = load_problem("examples/point_mass.toml")
    # the first design reaches 0.346 m/s without a bounce; 0.5 m/s and 150 N need more damping
    want = replace(p, design=replace(p.design, max_force=150.0, approach_speed=0.5))
    d = design(want)
    req = d.envelope_requirement
    assert req.met and req.tries > 1 and req.changed_limits
    assert req.approach.speed_max >= 0.5 and d.certified
    assert p.limits.contains(d.gains)
    blocked = replace(p, design=replace(p.design, max_force=60.0, approach_speed=0.3))
    with pytest.raises(InfeasibleError, match="design.max_force") as info:
        design(blocked)
    assert "design.approach_speed" in info.value.blocking


@pytest.mark.slow
@pytest.mark.parametrize(
    ("variant", "sensor"),
    [("always", None), ("in_contact", SensorSpec(cutoff_hz=50.0, delay_samples=1)),
     ("clamped", SensorSpec(cutoff_hz=80.0, filter_order=2))],
    ids=["always", "in_contact-filter-delay", "clamped-order2"],
)
def test_linearised_approach_is_the_exact_response_of_the_point_mass(variant, sensor):
    # The nonlinear run (unilateral contact, RK4 with 10 substeps) of a constant isotropic point
    # mass is the envelope's model up to the integrator: the peak force agrees to 1e-4.
    g = Gains(2000.0, 150.0, 0.5, 5.0)
    cs = ControllerSpec(integral=variant, integral_limit=0.5 if variant == "clamped" else None)
    for v in (0.1, 0.3):
        p = _point_problem(stiffness=(2e4, 2e4), duration=1.0, sensor=sensor,
                           controller=replace(cs, approach_speed_limit=v))
        lin = approach_runs(g, BETA, 2e4, v, T=1e-3, f_dn=10.0, setpoint_depth=0.01,
                            start_offset=0.02, settle=1.0, controller=cs, sensor=sensor)
        res = simulate(p, g, robot=_robot(), scenario="unplanned", tangential_offset=0.0,
                       compute_lyapunov=False, duration=0.03 / v + 1.0, substeps=10)
        peak = res.metrics.force_overshoot + 10.0
        assert peak == pytest.approx(float(lin.peak_force[0]), rel=1e-4)
        assert (res.metrics.contact_losses > 0) == bool(lin.lost_contact[0])


def test_certified_gains_are_stable_on_every_surface(rng):
    # (41)-(43) need k_I/k'_F < ρ < k_D/λ_M, hence k'_F k_D > λ_M k_I: k_max_continuous is None.
    from lyapforce.conditions import check_many

    pb = PlantBounds(lambda_max=6.0, phi=4.0, lambda_min=2.0)
    G = 10 ** rng.uniform([2, 1, -1, -1], [4, 3, 0.7, 1.7], size=(4000, 4))
    res = check_many(*G.T, lambda_max=pb.lambda_max, phi=pb.phi, lambda_min=pb.lambda_min)
    cert = np.asarray(res.certified, dtype=bool)
    assert cert.sum() >= 50  # the sample reaches the certified set
    for row, c in zip(G, cert, strict=True):
        k = k_max_continuous(Gains(*row), pb)
        if c:
            assert k is None
        else:
            assert k is None or k > 0


def test_python_only_reason_names_each_feature_beyond_the_printed_law():
    from lyapforce.simulate import python_only_reason

    ideal = SensorModel()
    assert python_only_reason(ideal, ControllerSpec()) is None
    assert python_only_reason(SensorModel(filter_time_constant=0.01), None) is None
    assert "delay" in python_only_reason(SensorModel(delay_samples=2), None)
    assert "second-order" in python_only_reason(
        SensorModel(filter_time_constant=0.01, filter_order=2), None)
    assert "in_contact" in python_only_reason(ideal, ControllerSpec(integral="in_contact"))
    assert "approach-speed" in python_only_reason(ideal, ControllerSpec(approach_speed_limit=0.1))


def test_cli_envelope_reports_the_design_requirement(tmp_path):
    from typer.testing import CliRunner

    from lyapforce.cli import app

    f = tmp_path / "p.toml"
    f.write_text(
        '[bounds]\nlambda_max = 5.0\nlambda_min = 5.0\nphi = 0.0\n'
        '[environment]\nnormal = [0, 0, 1]\npoint = [0, 0, 0]\nstiffness = 1e4\n'
        '[task]\nposition = [0, 0, 0.01]\nforce = 10.0\n'
        '[simulation]\nduration = 1.5\nsample_period = 0.001\nstart_offset = 0.02\n'
        '[design]\nmax_force = 25.0\napproach_speed = 0.5\n'
    )
    r = CliRunner().invoke(app, ["envelope", str(f), "--kp", "2000", "--kd", "150", "--kf", "0.5",
                                 "--ki", "5", "--no-confirm", "-q"])
    assert r.exit_code == 0, r.output
    assert "design requirement" in r.output
    assert "NOT met (peak <= 25 N, up to 0.5 m/s)" in r.output
