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
import re
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
import scipy.optimize

from lyapforce.analysis.linear import closed_loop_matrix, hurwitz_margin
from lyapforce.analysis.sampled import (
    discrete_closed_loop,
    sensor_chain,
    sensor_closed_loop,
)
from lyapforce.analysis.stiffness import SamplePeriodConstraint, k_max_continuous, k_max_sampled
from lyapforce.errors import SpecError
from lyapforce.gains.envelope import envelope
from lyapforce.plant.robots import PointRobot
from lyapforce.simulation.approach import (
    ApproachTask,
    approach_runs,
    approach_speed_max,
    confirm_approach,
)
from lyapforce.simulation.simulate import SensorModel, simulate
from lyapforce.spec import (
    ControllerSpec,
    Environment,
    Gains,
    PlantBounds,
    SensorSpec,
    SimulationSpec,
    problem_from_dict,
)
from lyapforce.status import EnvelopeStatus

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


def _jury_k(kd: float, beta: float, T: float) -> float:
    """The first root in k of Jury's ``P(-1) = 0``, ``k_D tan(ωT/2) = βω``, ``k = βω²``."""
    omega = scipy.optimize.brentq(lambda w: beta * w - kd * math.tan(w * T / 2), 1.0,
                                  (math.pi - 1e-9) / T, xtol=1e-12)
    return beta * omega**2


def _independent_radius(g, beta: float, k: float, T: float) -> float:
    """Spectral radius of the normal channel's ZOH loop, built here from ``scipy.linalg.expm``.

    Plant on ``(e, v)``: ``ė = -v``, ``β v̇ = w + k e``; law ``w = -k_D v + (k_P + k_F k) e +
    k_I k σ``, ``σ⁺ = σ + T e`` (ideal sensor, no delay).
    """
    import scipy.linalg

    A = np.array([[0.0, -1.0], [k / beta, 0.0]])
    Bc = np.array([[0.0], [1.0 / beta]])
    M = scipy.linalg.expm(np.block([[A, Bc], [np.zeros((1, 3))]]) * T)
    Phi, Gam = M[:2, :2], M[:2, 2]
    w = np.array([g.kp + g.kf * k, -g.kd, g.ki * k])  # on (e, v, σ)
    Acl = np.zeros((3, 3))
    Acl[:2, :2] = Phi
    Acl[:2, :] += np.outer(Gam, w)
    Acl[2] = [T, 0.0, 1.0]
    return _radius(Acl)


@pytest.fixture(scope="module")
def point_mass_envelope():
    from lyapforce.spec import load_problem

    return envelope(load_problem("examples/point_mass.toml"), confirm=False, figure=False)


def test_point_mass_example_k_max_sampled_is_the_first_jury_loss(point_mass_envelope):
    # The old doubling scan jumped from 1.68e7 (stable) to 3.36e7 (stable again: the resonance
    # aliased past Nyquist) and bisected onto the second crossing, 2.34e7: the loop was already
    # unstable at 1.83e7. The first loss is Jury's closed form at β = λ_m (k_I → 0; k_I = 16
    # moves it by 4e-5).
    env = point_mass_envelope
    ks = env.k_max_sampled
    T, g, beta = env.sample_period, env.gains, env.lambda_min
    assert ks.status is EnvelopeStatus.BOUNDED and ks.worst_beta == pytest.approx(beta)
    assert ks.k_max == pytest.approx(_jury_k(g.kd, beta, T), rel=LIMIT_RTOL)
    assert env.to_dict()["k_max_sampled"] == ks.k_max
    assert "geometric scan of ratio" in ks.method
    # independent evaluation either side, at every inertia of the bounds for "below"
    for b in np.geomspace(env.lambda_min, env.lambda_max, 7):
        assert _independent_radius(g, b, ks.k_max * (1 - SIDE), T) < 1.0
    assert _independent_radius(g, beta, ks.k_max * (1 + SIDE), T) > 1.0
    # and the stretch the old answer sat in: stable again above the first band, still below 2.34e7
    assert _independent_radius(g, beta, 2.1e7, T) < 1.0 < _independent_radius(g, beta, 1.9e7, T)


def test_k_max_sampled_finds_a_nyquist_band_narrower_than_the_scan_ratio():
    # The default problem's gains on β = 20 kg: k_D T/β = 0.025, the band of instability below
    # β(π/T)² is 1 % wide, under the scan's 4.4 % step, and the loop is stable again above it.
    # The scan checks the band explicitly (nyquist_band_stiffness), so k_max is its lower edge.
    from lyapforce.analysis.scan import SCAN_RATIO

    beta, T = 20.0, 1e-3
    g = Gains(5000.0, 500.0, 0.0, 4.83)
    k_star, k_nyq = _jury_k(g.kd, beta, T), beta * (math.pi / T) ** 2
    assert k_nyq / k_star < SCAN_RATIO
    lim = k_max_sampled(g, PlantBounds(lambda_max=beta, phi=0.0, lambda_min=beta), T)
    assert lim.k_max == pytest.approx(k_star, rel=LIMIT_RTOL)
    assert _independent_radius(g, beta, lim.k_max * (1 - SIDE), T) < 1.0
    assert _independent_radius(g, beta, lim.k_max * (1 + SIDE), T) > 1.0
    # stable again past the band: a scan stepping over it would report a later loss
    assert _independent_radius(g, beta, k_nyq * 1.02, T) < 1.0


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
    without = SamplePeriodConstraint.from_problem(prob, with_sensor=False)
    default = SamplePeriodConstraint.from_problem(prob)  # the problem's own loop: its sensor
    assert plain.satisfied(g)
    assert not with_sensor.satisfied(g) and not default.satisfied(g)
    assert without.satisfied(g) and without.sensor.cutoff_hz is None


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
    lim = approach_speed_max(g, pb, (1e4, 1e4), task=ApproachTask(T=1e-3, f_dn=10.0, setpoint_depth=0.01, start_offset=0.02, settle=1.5, controller=cs), max_force=25.0, speeds=(0.02, 2.0), n_scan=10)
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


@pytest.mark.parametrize("engine", ["python", "compiled"])
def test_continuous_run_gates_and_clamps_the_integral(engine):
    """In continuous time too: in_contact holds the integral at 0 in free space (always winds it
    up at f_d N s per s), and clamped keeps |w| <= its limit."""
    gains = Gains(1000.0, 100.0, 0.0, 5.0)
    kw = dict(robot=_robot(), sample_period=0.0, step=1e-3, scenario="unplanned", duration=1.0,
              compute_lyapunov=False, engine=engine)
    runs = {variant: simulate(_point_problem(T=0.0, controller=spec), gains, **kw)
            for variant, spec in (("always", ControllerSpec()),
                                  ("in_contact", ControllerSpec(integral="in_contact")),
                                  ("clamped", ControllerSpec(integral="clamped", integral_limit=0.05)))}
    n = np.array([0.0, 0.0, 1.0])
    free = runs["in_contact"].f @ n <= 1.0  # the default threshold, f_d / 10
    first = int(np.argmin(free))  # the first sample above the threshold
    assert first > 10  # the run starts in free space
    assert np.all(runs["in_contact"].force_integral[:first] == 0.0)
    always = runs["always"]
    before = int(np.argmax(always.f @ n > 0.0))  # its own first contact (it winds up, so sooner)
    assert before > 10
    np.testing.assert_allclose((always.force_integral @ n)[:before], 10.0 * always.t[:before], rtol=1e-9,
                               atol=1e-12)
    assert np.max(np.linalg.norm(runs["clamped"].force_integral, axis=1)) <= 0.05 * (1 + 1e-12)
    assert np.max(np.linalg.norm(runs["always"].force_integral, axis=1)) > 0.05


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
    from lyapforce.gains.workflow import design
    from lyapforce.status import SamplePeriodStatus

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
    from lyapforce.gains.workflow import design
    from lyapforce.spec import Range, load_problem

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
    # A value given on the command line is named by its flag, not by the [sensor] key.
    bad = CliRunner().invoke(app, ["simulate", "examples/point_mass.toml", "--delay-samples", "-1"])
    assert bad.exit_code == 2 and "error: --delay-samples: must be >= 0, got -1." in bad.output


# --------------------------------------------------------------------------- design requirement
def test_given_gains_are_checked_against_max_force_and_approach_speed():
    from lyapforce.gains.workflow import design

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
    from lyapforce.gains.workflow import design
    from lyapforce.spec import load_problem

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


@pytest.mark.parametrize(
    ("design_speed", "ramp", "want", "source"),
    [(None, None, None, None), (0.3, None, 0.3, "design.approach_speed"),
     (None, 0.2, 0.2, "controller.approach_speed_limit"), (0.3, 0.5, 0.5, "controller.approach_speed_limit"),
     (0.5, 0.3, 0.5, "design.approach_speed"), (0.4, 0.4, 0.4, "controller.approach_speed_limit")],
)
def test_the_required_speed_is_the_faster_of_the_design_speed_and_the_set_points_ramp(design_speed, ramp, want,
                                                                                        source):
    from lyapforce.gains.requirement import requirement_speed, requirement_speed_source
    from lyapforce.spec import load_problem

    p = load_problem("examples/point_mass.toml")
    p = replace(p, design=replace(p.design, approach_speed=design_speed),
                controller=replace(p.controller, approach_speed_limit=ramp))
    assert requirement_speed(p) == want
    assert requirement_speed_source(p) == source


def test_tune_designs_for_the_speed_the_set_point_ramps_at_not_only_design_approach_speed():
    """New-user trial: design.approach_speed below the ramp speed certified a design whose own
    envelope bounced at the ramp speed the exported controller uses."""
    from lyapforce.errors import InfeasibleError
    from lyapforce.gains.workflow import design
    from lyapforce.spec import load_problem

    p = load_problem("examples/point_mass.toml")  # its first design: bounce-free up to 0.346 m/s
    slow = replace(p, design=replace(p.design, approach_speed=0.2),
                   controller=replace(p.controller, approach_speed_limit=0.5))
    d = design(slow)
    req = d.envelope_requirement
    assert req.approach_speed == 0.5
    assert req.met and req.tries > 1 and req.approach.speed_max >= 0.5
    # asked for beyond what any design reaches: refused, naming the ramp speed as the field to lower
    too_fast = replace(slow, controller=replace(p.controller, approach_speed_limit=50.0))
    with pytest.raises(InfeasibleError, match="approach at 50 m/s") as info:
        design(too_fast)
    assert "controller.approach_speed_limit" in info.value.blocking
    assert "lower controller.approach_speed_limit" in str(info.value.suggestion).lower()
    assert "the fastest the envelope scans" in str(info.value)  # 50 m/s is above the scan: not "met"


@pytest.mark.parametrize(("ramp", "met"), [(0.3, True), (0.5, False)])
def test_the_ramp_speed_alone_is_checked_on_the_first_design_on_both_sides_of_its_limit(ramp, met):
    """With only controller.approach_speed_limit set, the first design is kept and checked at the
    ramp speed (tune exits 1 and export refuses when it fails; simulate still runs it): the point
    mass's first design is bounce-free up to 0.346 m/s."""
    from lyapforce.gains.workflow import design
    from lyapforce.spec import load_problem

    p = load_problem("examples/point_mass.toml")
    first = design(p)
    d = design(replace(p, controller=replace(p.controller, approach_speed_limit=ramp)))
    req = d.envelope_requirement
    assert d.gains == first.gains and req.tries == 1 and not req.changed_limits
    assert req.approach_speed == ramp and req.met is met
    assert (req.approach.speed_max >= ramp) is met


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
        lin = approach_runs(g, BETA, 2e4, v, task=ApproachTask(T=1e-3, f_dn=10.0, setpoint_depth=0.01, start_offset=0.02, settle=1.0, sensor=sensor, controller=cs))
        res = simulate(p, g, robot=_robot(), scenario="unplanned", tangential_offset=0.0,
                       compute_lyapunov=False, duration=0.03 / v + 1.0, substeps=10)
        peak = res.metrics.force_overshoot + 10.0
        assert peak == pytest.approx(float(lin.peak_force[0]), rel=1e-4)
        assert (res.metrics.contact_losses > 0) == bool(lin.lost_contact[0])


def test_certified_gains_are_stable_on_every_surface(rng):
    # (41)-(43) need k_I/k'_F < ρ < k_D/λ_M, hence k'_F k_D > λ_M k_I: k_max_continuous is None.
    from lyapforce.analysis.conditions import check_many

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


# --------------------------------------------------------------------------- failure reasons, text
def _write(tmp_path, text: str):
    f = tmp_path / "p.toml"
    f.write_text(text)
    return str(f)


_POINT_T10 = (
    '[bounds]\nlambda_min = 2.0\nlambda_max = 5.0\nphi = 0.0\n'
    '[environment]\nnormal = [0, 0, 1]\npoint = [0, 0, 0]\nstiffness = 1e4\n'
    '[task]\nposition = [0, 0, 0.01]\nforce = 10.0\n'
    '[simulation]\nsample_period = 0.01\nstart_offset = 0.02\nduration = 1.0\n'
)


def test_free_space_instability_is_named_not_a_loss_of_contact(tmp_path):
    # k_D T/β = 5 > 2 at β = 2 kg: the free mass under sampled damping diverges before contact.
    from typer.testing import CliRunner

    from lyapforce.cli import app

    g = Gains(100.0, 1000.0, 0.0, 1.0)
    pb = PlantBounds(lambda_max=5.0, phi=0.0, lambda_min=2.0)
    lim = approach_speed_max(g, pb, (1e4, 1e4), task=ApproachTask(T=0.01, f_dn=10.0, setpoint_depth=0.01, start_offset=0.02, settle=1.0))
    assert lim.unstable_loop == "free space" and lim.speed_max is None
    assert "unstable in free space, before contact" in lim.failure
    # the just-stable side: k_D T/β just below 2 at β = λ_m has no such verdict
    ok = approach_speed_max(replace(g, kd=2 * 2.0 / 0.01 * (1 - SIDE)), pb, (1e4, 1e4), task=ApproachTask(T=0.01, f_dn=10.0, setpoint_depth=0.01, start_offset=0.02, settle=1.0))
    assert ok.unstable_loop is None
    r = CliRunner().invoke(app, ["envelope", _write(tmp_path, _POINT_T10), "--kp", "100", "--kd",
                                 "1000", "--kf", "0", "--ki", "1", "--no-confirm", "-q"])
    assert r.exit_code == 0, r.output
    assert "unstable in free space" in r.output
    assert "loses contact" not in r.output and "above it" not in r.output


def test_contact_instability_at_every_stiffness_is_named():
    # A slow filter and a long delay on the force signal: stable in free space, unstable in
    # contact at every (β, k) of the grid (independently: the sampled verdict there).
    from lyapforce.analysis.sampled import sampled_verdict

    g, s = Gains(1000.0, 100.0, 4.0, 5.0), SensorSpec(cutoff_hz=5.0, delay_samples=10)
    pb = PlantBounds(lambda_max=6.0, phi=0.0, lambda_min=2.0)
    for b in (2.0, 6.0):
        for k in (1e4, 4e4):
            assert not sampled_verdict(g, PlantBounds(lambda_max=b, phi=0.0, lambda_min=b), k,
                                       1e-3, sensor=s).stable
    lim = approach_speed_max(g, pb, (1e4, 4e4), task=ApproachTask(T=1e-3, f_dn=5.0, setpoint_depth=0.01, start_offset=0.02, settle=0.5, sensor=s))
    assert lim.unstable_loop == "contact"
    assert "unstable in contact at every stiffness" in lim.failure


def test_peak_and_max_force_print_with_digits_that_differ():
    # max_force a hair below the peak at the failing speed: "150 N above 150 N" said nothing.
    import re

    g = Gains(2000.0, 150.0, 0.5, 5.0)
    pb = PlantBounds(lambda_max=BETA, phi=0.0, lambda_min=BETA)
    task = ApproachTask(T=1e-3, f_dn=10.0, setpoint_depth=0.01, start_offset=0.02, settle=1.0)
    peak = float(approach_runs(g, BETA, 1e4, 0.3, task=task).peak_force[0])
    mf = peak * (1 - 1e-7)
    lim = approach_speed_max(g, pb, (1e4, 1e4), task=task, max_force=mf, speeds=(0.01, 0.3),
                             n_scan=2, rounds=0)
    assert lim.status is EnvelopeStatus.BOUNDED and lim.bracket[1] == pytest.approx(0.3)
    m = re.fullmatch(r"peak force (\S+) N above design\.max_force = (\S+) N", lim.failure)
    assert m is not None, lim.failure
    shown_peak, shown_max = m.groups()
    assert shown_peak != shown_max and float(shown_peak) > float(shown_max)
    assert float(shown_max) == pytest.approx(mf, rel=1e-6)


def test_envelope_text_says_which_loop_and_which_speed(tmp_path):
    from typer.testing import CliRunner

    from lyapforce.cli import app

    text = (_POINT_T10.replace("sample_period = 0.01", "sample_period = 0.001")
            + '[sensor]\ncutoff_hz = 100.0\nfilter_order = 2\ndelay_samples = 2\n')
    r = CliRunner().invoke(app, ["envelope", _write(tmp_path, text), "--kp", "2000", "--kd",
                                 "150", "--kf", "0.5", "--ki", "5", "--no-confirm", "-q"])
    assert r.exit_code == 0, r.output
    out = r.output
    assert "ZOH at T = 1 ms (1000 Hz)" in out
    assert "a 100 Hz second-order (ζ 0.707) digital (on the samples) low-pass filter" in out
    assert "a 2-sample sensor delay (2 ms)" in out
    assert "command applied at the sample it is computed from" in out
    assert "k scanned over [1, 1e+10] N/m" in out
    assert "geometric scan of ratio 1.044" in out
    assert "set point moving into the surface from rest 20 mm off it" in out
    summary = next(line for line in out.splitlines() if line.startswith("stable on surfaces"))
    m = re.search(r"set point from 20 mm off the surface, impact at (\S+) m/s", summary)
    assert m is not None, summary
    # the impact speed shown is the arm's, below the set point's (it starts at rest)
    v_max = float(re.search(r"bounce-free approach on a scan of set-point speeds up to (\S+) m/s",
                            summary).group(1))
    assert 0 < float(m.group(1)) < v_max


def test_figure_names_a_limit_above_the_plotted_range_instead_of_drawing_it():
    from lyapforce.presentation.plots import plot_envelope
    from lyapforce.simulation.approach import FIGURE_STIFFNESS

    p = replace(_point_problem(stiffness=(5e3, 2e4), duration=0.5),
                gains=Gains(2000.0, 150.0, 0.0, 5.0))  # k_F = 0: k_max near β(π/T)²
    env = envelope(p, confirm=False)
    ks = env.k_max_sampled.k_max
    assert ks > FIGURE_STIFFNESS[1]
    fig = plot_envelope(env)
    (legend,) = fig.legends  # one legend for both panels, below them (it covers no data)
    texts = [t.get_text() for t in legend.get_texts()]
    assert any("largest stiffness" in t and "above the plotted range" in t for t in texts)
    assert all(ax.get_legend() is None for ax in fig.axes)
    for ax in fig.axes[:2]:
        xs = [float(np.asarray(ln.get_xdata())[0]) for ln in ax.lines if len(ln.get_xdata())]
        assert all(x <= FIGURE_STIFFNESS[1] for x in xs)  # nothing drawn off the axis
    # inside the range it is a line, as before
    lim = replace(env.k_max_sampled, k_max=1e5)
    fig = plot_envelope(replace(env, k_max_sampled=lim))
    assert any(float(np.asarray(ln.get_xdata())[0]) == 1e5 for ln in fig.axes[0].lines)


# --------------------------------------------------------------------------- sensor flags, period
_C100 = _POINT_T10.replace("sample_period = 0.01", "sample_period = 0.001") + (
    '[sensor]\ncutoff_hz = 100.0\n')
_SIM = ["--kp", "2000", "--kd", "150", "--kf", "0.5", "--ki", "5", "--duration", "0.1", "-q"]


@pytest.mark.parametrize(
    ("args", "code", "named"),
    [
        # the file's 100 Hz cut-off against the overridden period: Nyquist 50 Hz, then 250 Hz
        (["--sample-period", "0.01"], 2, ("error: sensor.cutoff_hz: 100 Hz", "--sample-period")),
        (["--sample-period", "0.002"], 0, ()),
        (["--cutoff-hz", "600"], 2, ("error: --cutoff-hz: 600 Hz", "simulation.sample_period")),
        (["--cutoff-hz", "499"], 0, ()),
        (["--cutoff-hz", "100", "--sample-period", "0.01"], 2, ("--cutoff-hz", "--sample-period")),
        (["--filter-order", "3"], 2, ("error: --filter-order: must be 1 or 2",)),
        (["--cutoff-hz", "-5"], 2, ("error: --cutoff-hz: must be > 0 Hz",)),
        (["--sample-period", "0"], 2, ("give --sample-period > 0",)),
    ],
    ids=["file-cutoff-vs-flag-period", "below-nyquist", "flag-cutoff", "flag-cutoff-ok",
         "both-flags", "order", "negative-cutoff", "continuous-with-filter"],
)
def test_cli_simulate_checks_the_sensor_at_the_period_it_runs(tmp_path, args, code, named):
    from typer.testing import CliRunner

    from lyapforce.cli import app

    r = CliRunner().invoke(app, ["simulate", _write(tmp_path, _C100), *_SIM, *args])
    assert r.exit_code == code, r.output
    assert all(n in r.output for n in named), r.output
    assert "Traceback" not in r.output


def test_simulate_flags_are_the_problem_keys(tmp_path):
    from lyapforce.cli.simulate import sensor_overrides
    from lyapforce.spec import load_problem

    p = load_problem(_write(tmp_path, _C100))
    s = sensor_overrides(p, 50.0, 2, 2, None, None)
    assert s == replace(p.sensor, cutoff_hz=50.0, filter_order=2, delay_samples=2)
    assert sensor_overrides(p, 0.0, None, None, None, None).cutoff_hz is None  # 0: no filter
    assert sensor_overrides(p, None, None, None, None, None) == p.sensor


def test_library_runs_check_the_sensor_at_an_overridden_period(tmp_path):
    from lyapforce.simulation.campaign import campaign_size
    from lyapforce.spec import load_problem

    p = load_problem(_write(tmp_path, _C100))
    g = Gains(2000.0, 150.0, 0.5, 5.0)
    with pytest.raises(SpecError, match=r"sensor\.cutoff_hz: .* of sample_period = 0\.01 s"):
        simulate(p, g, robot=_robot(), sample_period=0.01, duration=0.05)
    with pytest.raises(SpecError, match=r"sensor\.cutoff_hz"):
        campaign_size(p, 4, sample_period=0.01)
    res = simulate(p, g, robot=_robot(), sample_period=0.002, duration=0.05)  # 100 < 250 Hz
    assert res.t[-1] == pytest.approx(0.05)
    assert campaign_size(p, 4, sample_period=0.002).steps > 0


# --------------------------------------------------------------------------- tune's requirement text
def test_tune_text_and_json_state_the_requirement_and_both_sets_of_limits():
    from lyapforce.cli.tune import render_tune
    from lyapforce.export.design_json import tune_json
    from lyapforce.gains.requirement import EnvelopeRequirement
    from lyapforce.gains.workflow import design
    from lyapforce.spec import Range, load_problem

    p = load_problem("examples/point_mass.toml")
    d = design(p)
    assert tune_json(d)["requirement"] is None
    assert "design requirement" not in render_tune(d)
    # the narrowed limits the requirement loop would hand to tune, and its verdict
    lim = p.limits
    used = replace(lim, kd=Range(200.0, lim.kd.hi, "limits.kd"), ki=Range(lim.ki.lo, 5.0, "limits.ki"))
    a = approach_speed_max(d.gains, d.plant, (1e4, 4e4), task=ApproachTask(T=1e-3, f_dn=5.0, setpoint_depth=0.02, start_offset=0.02, settle=0.5), speeds=(0.005, 0.05), n_scan=3)
    req = EnvelopeRequirement(True, 150.0, 0.5, a, 4,
                              ("limits.kd.min = 200", "limits.ki.max = 5"))
    run = replace(d, tuned=replace(d.tuned, limits=used), envelope_requirement=req)
    text = render_tune(run)
    assert ("design requirement met: max_force 150 N, approach_speed 0.5 m/s (limits narrowed to "
            "meet it: limits.kd.min = 200, limits.ki.max = 5") in text
    assert "limits [5, 400], narrowed to [200, 400]" in text  # the file's, then the used ones
    assert "limits [0.5, 50], narrowed to [0.5, 5]" in text
    assert "limits [50, 4000]\n" in text  # k_P: not narrowed, no second range
    js = tune_json(run)
    assert js["requirement"]["met"] is True and js["requirement"]["tries"] == 4
    assert js["requirement"]["narrowed_limits"] == {"kd": {"min": 200.0, "max": 400.0},
                                                    "ki": {"min": 0.5, "max": 5.0}}
    assert js["requirement"]["approach_speed_max"] == a.speed_max
    assert js["limits"]["kd"]["lo"] == 5.0 and js["limits_used"]["kd"]["lo"] == 200.0


@pytest.mark.slow
def test_cli_tune_reports_the_met_requirement(tmp_path):
    import json

    from typer.testing import CliRunner

    from lyapforce.cli import app

    text = open("examples/point_mass.toml").read() + "max_force = 150.0\napproach_speed = 0.5\n"
    f = _write(tmp_path, text)
    r = CliRunner().invoke(app, ["tune", f, "-q"])
    assert r.exit_code == 0, r.output
    assert "design requirement met: max_force 150 N, approach_speed 0.5 m/s" in r.output
    assert "limits [5, 400], narrowed to" in r.output
    js = json.loads(CliRunner().invoke(app, ["tune", f, "--json", "-q"]).stdout)
    assert js["requirement"]["met"] and js["requirement"]["narrowed_limits"]


# --------------------------------------------------------------------------- the sensor example
def test_ur5_sensor_example_loads_with_its_sensor_and_controller():
    import tomllib

    from lyapforce.spec import load_problem, problem_json_schema

    jsonschema = pytest.importorskip("jsonschema")
    path = "examples/ur5_sensor.toml"
    with open(path, "rb") as fh:
        jsonschema.validate(tomllib.load(fh), problem_json_schema())
    p = load_problem(path)
    assert p.simulation.sample_period == 1e-3
    assert (p.sensor.cutoff_hz, p.sensor.filter_order, p.sensor.delay_samples) == (100.0, 2, 2)
    assert p.controller.integral == "in_contact"


@pytest.mark.slow
def test_ur5_sensor_example_envelope_runs_with_the_sensor_in_the_loop():
    from lyapforce.spec import load_problem

    env = envelope(load_problem("examples/ur5_sensor.toml"), confirm=False, figure=False)
    d = env.to_dict()
    assert d["k_max_sampled"] is not None and d["k_max_sampled"] > env.stiffness_range[1]
    assert d["approach_speed_max"] is not None and d["approach_speed_max"] > 0
    assert ("a 100 Hz second-order (ζ 0.707) digital (on the samples) low-pass filter and a "
            "2-sample sensor delay (2 ms)") in d["k_max_sampled_detail"]["scope"]
    assert ("with a 100 Hz second-order (ζ 0.707) digital (on the samples) low-pass filter and "
            "a 2-sample sensor delay (2 ms)") in d["summary"]


def test_figure_draws_the_approach_limit_over_the_stiffness_range_it_covers():
    """approach_speed_max is the worst case over k in [k_min, k_max]: its line spans that range
    only, not stiffnesses where contact is lost at any speed."""
    from lyapforce.presentation.plots import plot_envelope

    p = _point_problem(stiffness=(5e3, 2e4), duration=0.5)
    env = envelope(p, confirm=False)
    v = env.approach.speed_max
    assert v is not None
    fig = plot_envelope(env)
    lo, hi = env.stiffness_range
    for ax in fig.axes[:2]:
        (segs,) = [c.get_segments() for c in ax.collections if c.get_label().startswith("largest approach")]
        (seg,) = segs
        assert seg[0][0] == pytest.approx(lo) and seg[1][0] == pytest.approx(hi)
        assert seg[0][1] == pytest.approx(v) and seg[1][1] == pytest.approx(v)



def test_envelope_json_scope_is_the_scope_object_of_every_output():
    """``envelope --json`` gives its scope as report.json and check/tune do (Scope.document):
    the linearised group, frozen isotropic B, and not a certificate for the robot."""
    from typer.testing import CliRunner

    from lyapforce.cli import app
    from lyapforce.status import ENVELOPE_ISOTROPIC

    r = CliRunner().invoke(app, ["envelope", "examples/point_mass.toml", "--json", "--no-confirm", "-q"])
    assert r.exit_code == 0, r.output
    import json

    scope = json.loads(r.stdout)["scope"]
    # the one scope object, and the stiffness ranges actually scanned (issue 24)
    k_scanned = scope.pop("k_scanned")
    assert scope == ENVELOPE_ISOTROPIC.document()
    assert k_scanned == {"approach": [1.0e4, 4.0e4], "k_max_sampled": [1.0, 1.0e10]}
    assert scope["group"] == "linearised" and scope["covers_robot"] is False


@pytest.mark.parametrize(("impact", "same"), [(0.04046, True), (0.030, False)])
def test_the_approach_scope_says_when_the_impact_is_at_the_set_point_speed(impact, same):
    """New-user trial: '… not the impact speed; at that speed the arm hits the surface at up to
    0.04046 m/s' when the two were equal. Equal: said so; different: the impact speed is given."""
    from lyapforce.gains.envelope import Envelope

    a = SimpleNamespace(impact_speed=impact, speed_max=0.04046, start_offset=0.02, integral="in_contact")
    text = Envelope.approach_scope(SimpleNamespace(approach=a))
    assert "not the impact speed" not in text
    assert ("caught up with the set point" in text) is same
    assert (f"hits the surface at up to {impact:.4g} m/s" in text) is (not same)


def test_envelope_approach_reuses_its_last_answer_only_for_the_same_problem_gains_and_plant(monkeypatch):
    """The design's requirement and the envelope ask the same question in one job: answered once.
    Any change of problem, gains or plant is computed afresh (equal to an uncached evaluation)."""
    from lyapforce.simulation import approach as ap

    p = _point_problem(stiffness=(2e4, 4e4))
    g, pb = Gains(2000.0, 150.0, 0.5, 5.0), PlantBounds(lambda_min=2.0, lambda_max=6.0, phi=4.0)
    calls = []
    real = ap.approach_speed_max
    monkeypatch.setattr(ap, "approach_speed_max", lambda *a, **k: calls.append(1) or real(*a, **k))
    monkeypatch.setattr(ap, "_LAST_APPROACH", [None])
    first = ap.envelope_approach(p, g, pb)
    again = ap.envelope_approach(p, g, pb)
    assert again is first and len(calls) == 1
    other = ap.envelope_approach(p, replace(g, kd=300.0), pb)
    assert len(calls) == 2 and other != first
    fresh = real(replace(g, kd=300.0), pb, (2e4, 4e4), task=ap.approach_task(p), max_force=p.design.max_force)
    assert other == fresh
    ap.envelope_approach(p, g, replace(pb, lambda_max=7.0))
    assert len(calls) == 3
