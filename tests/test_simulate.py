"""Closed-loop simulation: equilibrium (12)-(13), convergence, V(t), divergence, errors.

Gains here are hand-picked and checked against the derived conditions with an
independent numpy evaluation of the ρ window of COMMON.md / the paper's (41)-(43)
(with the (43) erratum: k_P > ρ² λ_M).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from lyapforce import tolerances as tol
from lyapforce.analysis.closedloop import EquilibriumInputs
from lyapforce.errors import SimulationError, SpecError
from lyapforce.plant.robots import PointRobot, load_robot
from lyapforce.simulation.simulate import (
    _make_law,
    equilibrium,
    lyapunov_values,
    simulate,
    tangent_basis,
)
from lyapforce.spec import ControllerSpec, Gains, default_problem, problem_from_dict

#: Certified for the UR5 default (λ_M ≈ 31.6 kg, Φ ≈ 16.7 kg sampled) with margin.
UR5_GAINS = Gains(kp=5000.0, kd=500.0, kf=2.0, ki=10.0)
#: Certified for the point model over the default workspace.
POINT_GAINS = Gains(kp=2000.0, kd=200.0, kf=2.0, ki=10.0)


def rho_window(g: Gains, lambda_max: float, phi: float) -> tuple[float, float]:
    """Independent numpy/float evaluation of the ρ window (42) < ρ < min((41), (43))."""
    lo = g.ki / (1.0 + g.kf)
    hi = min(g.kd / (lambda_max + phi / 2.0 + g.kd**2 / (4.0 * g.kp)), math.sqrt(g.kp / lambda_max))
    return lo, hi


def geometric_rho(g: Gains, lambda_max: float, phi: float) -> float:
    lo, hi = rho_window(g, lambda_max, phi)
    assert lo < hi, "hand-picked gains must be certified"
    return math.sqrt(lo * hi)


@pytest.fixture(scope="module")
def ur5():
    return load_robot(default_problem().robot)


@pytest.fixture(scope="module")
def ur5_rho():
    from lyapforce.plant.bounds import plant_bounds_for

    b = plant_bounds_for(default_problem(), show_progress=False)
    # The certificate must hold with the design's robustness factor too.
    gamma = default_problem().design.robustness_min
    lo, hi = rho_window(UR5_GAINS, gamma * b.lambda_max, gamma * b.phi)
    assert lo < hi
    return geometric_rho(UR5_GAINS, b.lambda_max, b.phi)


def point_problem(**env):
    data = {
        "name": "point",
        "robot": {"name": "point"},
        "workspace": {"lower": [0.3, -0.1, 0.1], "upper": [0.5, 0.1, 0.2], "e_max": 0.05},
        "environment": {"normal": [0.0, 0.0, -1.0], "point": [0.4, 0.0, 0.15], "stiffness": 1e4,
                        "stiffness_min": 5e3, "stiffness_max": 5e4, **env},
        "task": {"position": [0.4, 0.0, 0.13], "force": 10.0},
        "simulation": {"duration": 2.0, "sample_period": 1e-3, "start_offset": 0.02},
    }
    return problem_from_dict(data)


@pytest.fixture(scope="module")
def point_rho():
    p = point_problem()
    _, lM, phi = PointRobot().exact_bounds(p.workspace)
    return geometric_rho(POINT_GAINS, lM, phi)


# --------------------------------------------------------------------------- equilibrium
@pytest.mark.parametrize(
    ("n", "k", "fdn"),
    [((0, 0, -1), 1e4, 10.0), ((1, 2, 3), 5e3, 3.0), ((0.3, -0.2, 0.9), 5e4, 0.0)],
    ids=["horizontal", "oblique", "zero-force"],
)
def test_equilibrium_matches_generalised_inverse_form(n, k, fdn, rng):
    n = np.asarray(n, dtype=float) / np.linalg.norm(n)
    x0, x_d = rng.normal(size=3), rng.normal(size=3)
    x_inf, f_inf = equilibrium(n, x0, k, x_d, fdn)
    # Independent evaluation of (12) with the Moore-Penrose inverse of K = k n n^T (14).
    K = k * np.outer(n, n)
    Km = np.linalg.pinv(K)
    ref = Km @ (fdn * n + K @ x0) + (np.eye(3) - Km @ K) @ x_d
    np.testing.assert_allclose(x_inf, ref, atol=1e-12)
    # (13): the contact force at x_inf is f_d, by residual.
    np.testing.assert_allclose(K @ (x_inf - x0) - f_inf, 0.0, atol=1e-9 * max(k, 1.0))
    np.testing.assert_allclose(f_inf, fdn * n)


def test_tangent_basis_is_a_rotation(rng):
    for _ in range(20):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        p1, p2 = tangent_basis(n)
        R = np.column_stack([p1, p2, n])
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)


# --------------------------------------------------------------------------- the law
def test_paper_law_gives_closed_loop_27_on_point_model(rng):
    """With q = x (J = I), the simulated acceleration must equal eq. (27) row 1."""
    p = point_problem()
    robot = PointRobot()
    g = POINT_GAINS
    env = p.environment
    n, x0, k, fdn = env.n, env.x0, env.stiffness, p.task.force
    x_d = np.array(p.task.position)
    x_inf, _ = equilibrium(n, x0, k, x_d, fdn)
    law = _make_law(robot, "paper", g, fdn * n, None)
    for _ in range(10):
        x = x_inf + 1e-3 * rng.normal(size=3)
        x = x + n * max(0.0, 1e-4 - n @ (x - x0))  # in contact
        xdot = rng.normal(size=3) * 0.05
        s_n = rng.normal() * 1e-3
        # Integral whose s_n (22) is the chosen one.
        int_n = k * (s_n + g.kp / (g.ki * k * k) * (fdn + k * n @ (x0 - x_d)))
        integral = int_n * n
        f = k * (n @ (x - x0)) * n
        tau = law(x, xdot, x, np.eye(3), xdot, f, integral, x_d)
        acc = robot.forward_dynamics(x, xdot, tau - f)
        B = robot.mass_matrix(x)
        C = robot.coriolis_matrix(x, xdot)
        e = x_inf - x
        ref = np.linalg.solve(
            B,
            -(C + g.kd * np.eye(3)) @ xdot
            + (g.kp * np.eye(3) + (1 + g.kf) * k * np.outer(n, n)) @ e
            + g.ki * k * s_n * n,
        )
        np.testing.assert_allclose(acc, ref, rtol=1e-9, atol=1e-9)


def test_lyapunov_values_match_quadratic_form_30(rng):
    g = POINT_GAINS
    n = np.array([0.0, 0.6, -0.8])
    x0, x_d = np.array([0.4, 0.0, 0.15]), np.array([0.41, 0.01, 0.12])
    k, fdn, rho = 2e4, 7.0, 4.0
    N = 5
    A = rng.normal(size=(N, 3, 3))
    B = A @ np.swapaxes(A, 1, 2) + 2 * np.eye(3)
    xdot, x, integral = rng.normal(size=(N, 3)), rng.normal(size=(N, 3)), rng.normal(size=(N, 3))
    V = lyapunov_values(B, xdot, x, integral, gains=g, rho=rho, at=EquilibriumInputs(n, x0, k, x_d, fdn))
    x_inf, _ = equilibrium(n, x0, k, x_d, fdn)
    for i in range(N):
        e = x_inf - x[i]
        s_n = n @ integral[i] / k - g.kp / (g.ki * k * k) * (fdn + k * n @ (x0 - x_d))
        P = np.zeros((7, 7))
        P[:3, :3] = B[i]
        P[:3, 3:6] = P[3:6, :3] = -rho * B[i]
        P[3:6, 3:6] = g.kp * np.eye(3) + (1 + g.kf) * k * np.outer(n, n)
        P[3:6, 6] = P[6, 3:6] = g.ki * k * n
        P[6, 6] = rho * g.ki * k
        z = np.concatenate([xdot[i], e, [s_n]])
        assert V[i] == pytest.approx(0.5 * z @ P @ z, rel=1e-10)


# --------------------------------------------------------------------------- point model
def test_point_model_holds_its_equilibrium_exactly(point_rho):
    """Setpoint scenario starts at (12) with the integral at rest: nothing moves until the step."""
    p = point_problem()
    res = simulate(p, POINT_GAINS, scenario="setpoint", rho=point_rho, duration=1.5)
    before = res.t < 0.5 - 1e-9
    x_inf0, _ = equilibrium(p.environment.n, p.environment.x0, p.environment.stiffness,
                            np.array(p.task.position), p.task.force)
    assert np.max(np.linalg.norm(res.x[before] - x_inf0, axis=1)) < 1e-12
    assert np.max(np.abs(res.f[before] @ p.environment.n - p.task.force)) < 1e-8
    m = res.metrics
    assert m.converged, m
    assert m.final_tangential_error < 1e-6


@pytest.mark.parametrize("controller", ["paper", "full"])
@pytest.mark.parametrize("scenario", ["contact", "unplanned"])
def test_point_model_converges_to_x_inf(point_rho, scenario, controller):
    p = point_problem()
    res = simulate(p, POINT_GAINS, scenario=scenario, controller=controller, rho=point_rho)
    m = res.metrics
    assert not m.diverged
    assert m.final_force_rel_error <= tol.FINAL_FORCE_RTOL
    assert m.distance_to_equilibrium <= tol.FINAL_POSITION_ATOL
    assert m.final_tangential_error <= tol.FINAL_POSITION_ATOL
    np.testing.assert_allclose(res.summary.x_inf, res.x_inf)


def test_v_nonincreasing_in_continuous_time_with_certified_rho(point_rho):
    p = point_problem()
    res = simulate(p, POINT_GAINS, scenario="contact", rho=point_rho, sample_period=0.0, duration=1.0)
    m = res.metrics
    assert res.V is not None and res.V[0] > 0
    assert m.v_nonincreasing is True, m.v_max_increase
    assert res.V[-1] < 1e-3 * res.V[0]


def test_v_check_can_fail_with_rho_outside_window():
    """ρ far below the (42) bound (k_I/(1+k_F) = 3.3/s): V is not a Lyapunov function."""
    p = point_problem()
    res = simulate(p, POINT_GAINS, scenario="contact", rho=0.05, sample_period=0.0, duration=1.0)
    assert res.metrics.v_nonincreasing is False
    assert res.metrics.v_max_increase > tol.V_INCREASE_RTOL


def test_v_check_not_applicable_to_digital_runs(point_rho):
    res = simulate(point_problem(), POINT_GAINS, scenario="contact", rho=point_rho, duration=0.5)
    assert res.metrics.v_nonincreasing is None
    assert res.V is not None


# --------------------------------------------------------------------------- UR5
@pytest.mark.parametrize("scenario", ["contact", "unplanned", "setpoint"])
def test_ur5_certified_gains_converge(ur5, ur5_rho, scenario):
    p = default_problem()
    # the default's set point moves at 0.02 m/s: the 5 cm step of "setpoint" takes 2.5 s
    duration = 6.5 if scenario == "setpoint" else 4.0
    res = simulate(p, UR5_GAINS, scenario=scenario, rho=ur5_rho, robot=ur5, duration=duration)
    m = res.metrics
    assert not m.diverged
    assert m.final_force_rel_error <= tol.FINAL_FORCE_RTOL, m
    assert m.distance_to_equilibrium <= tol.FINAL_POSITION_ATOL, m
    assert m.final_tangential_error <= 1e-6
    assert m.in_contact_at_end
    assert m.settling_time is not None and m.settling_time < 4.0
    if scenario == "setpoint":  # settling is counted from the end of the ramp
        assert m.settling_time < 0.7
    if scenario == "unplanned":
        # Starts in free space, start_offset off the plane.
        delta0 = p.environment.n @ (res.x[0] - p.environment.x0)
        assert delta0 == pytest.approx(-p.simulation.start_offset, abs=1e-9)


def test_ur5_continuous_time_v_nonincreasing(ur5, ur5_rho):
    """The theorem's setting: the law (16) as printed, x_d constant."""
    res = simulate(default_problem(), UR5_GAINS, scenario="contact", rho=ur5_rho, robot=ur5,
                   sample_period=0.0, duration=1.0, controller_spec=ControllerSpec())
    assert res.metrics.v_nonincreasing is True


def test_v_is_judged_from_the_end_of_the_set_point_ramp(ur5, ur5_rho):
    """With the default's 0.02 m/s ramp x∞ moves with x_d until the ramp ends; from then on the
    theorem's loop runs and V never grows (on both sides of the ramp's end)."""
    p = default_problem()
    assert p.controller.approach_speed_limit == 0.02
    res = simulate(p, UR5_GAINS, scenario="contact", rho=ur5_rho, robot=ur5, sample_period=0.0,
                   duration=2.5)
    still = res.x_d[-1]
    moving = np.linalg.norm(res.x_d - still, axis=1) > 0.0
    end = res.t[np.flatnonzero(moving)[-1] + 1]  # the first sample with x_d at rest
    assert 0.5 < end < 2.0
    assert res.metrics.v_nonincreasing is True
    V = res.V
    assert np.max(np.diff(V[res.t >= end])) <= tol.V_INCREASE_RTOL * np.max(np.abs(V[res.t >= end]))


def test_rk4_and_semi_implicit_agree(ur5):
    p = default_problem()
    a = simulate(p, UR5_GAINS, scenario="unplanned", robot=ur5, duration=1.0, compute_lyapunov=False)
    b = simulate(p, UR5_GAINS, scenario="unplanned", robot=ur5, duration=1.0, integrator="semi-implicit",
                 compute_lyapunov=False)
    n = p.environment.n
    peak = np.max(a.f @ n)
    # Semi-implicit Euler is first order: a few percent of the peak force at T = 1 ms.
    assert np.max(np.abs(a.f @ n - b.f @ n)) < 0.05 * peak


def test_divergence_is_detected_and_stops_the_run(ur5):
    """k_D = 1 N s/m with k_I = 100/s is far outside the certified region (42)."""
    bad = Gains(kp=5000.0, kd=1.0, kf=0.0, ki=100.0)  # with the integral as printed: it winds up
    res = simulate(default_problem(), bad, scenario="contact", robot=ur5, rho=1.0,
                   controller_spec=ControllerSpec())
    m = res.metrics
    assert m.diverged and not m.converged
    assert m.divergence_reason
    assert m.divergence_time is not None and m.divergence_time < default_problem().simulation.duration
    assert len(res.t) < 5001
    for arr in (res.x, res.q, res.f, res.u, res.force_integral):
        assert np.all(np.isfinite(arr))
    json.dumps(res.to_dict(), allow_nan=False)


def test_sensor_noise_is_seeded_and_filtered(ur5):
    from lyapforce.simulation.simulate import SensorModel

    p = default_problem()
    s = SensorModel(noise_std=0.5, cutoff_hz=30.0, seed=3)
    a = simulate(p, UR5_GAINS, robot=ur5, duration=1.0, sensor=s, compute_lyapunov=False)
    b = simulate(p, UR5_GAINS, robot=ur5, duration=1.0, sensor=s, compute_lyapunov=False)
    np.testing.assert_array_equal(a.f_measured, b.f_measured)
    assert not np.allclose(a.f_measured, a.f)
    # Filtered noise has a much smaller spread than the raw sigma.
    late = a.t > 0.8
    resid = (a.f_measured - a.f)[late] @ p.environment.n
    assert 0 < np.std(resid) < 0.5


def test_result_is_json_ready(point_rho):
    res = simulate(point_problem(), POINT_GAINS, rho=point_rho, duration=0.2)
    d = json.loads(json.dumps(res.to_dict(arrays=True), allow_nan=False))
    for key in ("x_inf", "f_inf", "x_final", "f_final", "metrics", "gains", "rho"):
        assert key in d
    assert len(d["t"]) == len(res.t)
    # u = J^{-T} tau (3d) by residual.
    J = np.eye(3)
    np.testing.assert_allclose(J.T @ res.u[3], res.tau[3])


# --------------------------------------------------------------------------- errors
@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"scenario": "bounce"}, "scenario"),
        ({"controller": "pid"}, "controller"),
        ({"integrator": "euler"}, "integrator"),
        ({"duration": -1.0}, "simulation.duration"),
        ({"sample_period": -1e-3}, "simulation.sample_period"),
        ({"rho": -1.0}, "rho"),
        ({"substeps": 0}, "substeps"),
    ],
    ids=["scenario", "controller", "integrator", "duration", "period", "rho", "substeps"],
)
def test_bad_settings_name_the_field(kwargs, field):
    with pytest.raises(SpecError, match=field):
        simulate(point_problem(), POINT_GAINS, **kwargs)


def test_the_run_sensor_is_the_problem_sensor_with_a_seed():
    """One sensor type: a run's sensor is a SensorSpec (what the analysis reads) plus a seed."""
    from lyapforce.simulation.simulate import SensorModel
    from lyapforce.spec import SensorSpec

    spec = SensorSpec(cutoff_hz=100.0, filter_order=2, damping=0.6, delay_samples=2, noise_std=0.3,
                      filter="analog")
    run = SensorModel.from_spec(spec, seed=7)
    assert isinstance(run, SensorSpec) and run.seed == 7
    assert all(getattr(run, name) == getattr(spec, name)
               for name in ("cutoff_hz", "filter_order", "damping", "delay_samples", "noise_std", "filter"))
    assert run.analog and run.active
    assert run.filter_time_constant == pytest.approx(1.0 / (2.0 * np.pi * 100.0), rel=1e-15)
    assert SensorModel().filter_time_constant == 0.0 and not SensorModel().active
    with pytest.raises(SpecError, match="sensor.filter_order"):
        SensorModel(filter_order=3)
    with pytest.raises(SpecError, match="seed"):
        SensorModel(seed=-1)


def test_sensor_needs_a_sample_period():
    from lyapforce.simulation.simulate import SensorModel

    with pytest.raises(SpecError, match="sensor"):
        simulate(point_problem(), POINT_GAINS, sample_period=0.0, sensor=SensorModel(noise_std=1.0))


def test_problem_without_robot_is_refused():
    p = problem_from_dict({"bounds": {"lambda_max": 10.0, "phi": 1.0}})
    with pytest.raises(SpecError, match="robot"):
        simulate(p, POINT_GAINS)


def test_unreachable_start_is_a_simulation_error(ur5):
    p = problem_from_dict({
        "robot": {"name": "ur5"},
        "workspace": {"lower": [0.3, -0.1, 0.1], "upper": [0.5, 0.1, 0.2]},
        "environment": {"point": [3.0, 0.0, 0.15]},
        "task": {"position": [3.0, 0.0, 0.13]},
    })
    with pytest.raises(SimulationError, match="cannot place the arm"):
        simulate(p, UR5_GAINS, robot=ur5)


def test_recorded_arrays_are_consistent_with_the_arm(ur5, ur5_rho):
    """x = fk(q), xdot = J qdot and tau = J^T u (3d), by residual at every 25th sample."""
    res = simulate(default_problem(), UR5_GAINS, robot=ur5, rho=ur5_rho, duration=0.5)
    for i in range(0, len(res.t), 25):
        J = ur5.jacobian(res.q[i])
        np.testing.assert_allclose(ur5.fk(res.q[i]), res.x[i], atol=1e-14)
        np.testing.assert_allclose(J @ res.qd[i], res.xdot[i], atol=1e-14)
        np.testing.assert_allclose(J.T @ res.u[i], res.tau[i], atol=1e-9)
    np.testing.assert_allclose(np.diff(res.t), default_problem().simulation.sample_period, rtol=1e-9)


def test_plot_simulation_returns_a_figure_and_saves_by_suffix(point_rho, tmp_path):
    from matplotlib.figure import Figure

    from lyapforce.presentation.plots import plot_simulation

    res = simulate(point_problem(), POINT_GAINS, scenario="unplanned", rho=point_rho, duration=0.3)
    fig = plot_simulation(res, tmp_path / "run.svg")
    assert isinstance(fig, Figure) and len(fig.axes) == 5
    assert (tmp_path / "run.svg").read_text().lstrip().startswith("<?xml")
    # Normal force panel: the plotted line is n^T f.
    line = fig.axes[0].get_lines()[0]
    np.testing.assert_allclose(line.get_ydata(), res.f @ point_problem().environment.n)
    with pytest.raises(SpecError, match="png or .svg"):
        plot_simulation(res, tmp_path / "run.jpg")


@pytest.mark.parametrize(("integrator", "order"), [("rk4", 4), ("semi-implicit", 1)], ids=["rk4", "semi-implicit"])
def test_integrator_convergence_order(ur5, integrator, order):
    """Halving the plant step (substeps per held sample) divides the error by 2**order.

    The contact scenario stays in contact from t = 0 (no switching), so the ZOH plant is
    smooth over each sample and the classical orders must show. Reference: RK4, 32 substeps.
    """
    p = default_problem()
    kw = dict(robot=ur5, duration=0.2, compute_lyapunov=False)
    ref = simulate(p, UR5_GAINS, substeps=32, **kw)
    errs = [np.abs(simulate(p, UR5_GAINS, substeps=s, integrator=integrator, **kw).q - ref.q).max()
            for s in (1, 2, 4)]
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    np.testing.assert_allclose(np.log2(ratios), order, atol=0.25)


def test_tuned_gains_on_the_ur5_default_converge(ur5):
    """The issue's acceptance run with the designed gains: choose_gains -> workflow.design."""
    from lyapforce.gains.workflow import choose_gains

    choice = choose_gains(default_problem(), show_progress=False)
    assert choice.source == "tuned" and choice.certified and choice.rho > 0
    for scenario in ("contact", "unplanned"):
        m = simulate(default_problem(), choice.gains, scenario=scenario, rho=choice.rho, robot=ur5).metrics
        assert m.converged and m.final_tangential_error <= 1e-6, (scenario, m)
