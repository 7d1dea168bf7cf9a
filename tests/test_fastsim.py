"""The compiled simulation core against Pinocchio and against the Python loop.

Pinocchio is the source of truth: the compiled model's ``B_Q``, bias forces
``C_Q q̇ + g_Q``, ``g_Q``, operational point, Jacobian and ``J̇ q̇`` are compared with
Pinocchio's at random states, relative to the norm of Pinocchio's value (tolerance
``MODEL_RTOL``). Whole runs are compared with ``simulate(engine="python")``, the reference
loop, on the same scenario, gains and controller: every recorded trajectory, in the max
norm over samples and components, relative to the largest magnitude of the Python
trajectory (tolerance ``TRAJ_RTOL``).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from lyapforce import tolerances as tol
from lyapforce.errors import SpecError
from lyapforce.plant.robots import (
    PinocchioRobot,
    PointRobot,
    example_robot_data_dir,
    load_urdf,
    puma560,
    ur5,
)
from lyapforce.simulation import fastsim as _fastsim
from lyapforce.simulation.simulate import (
    SensorModel,
    _divergence_reason,
    _make_law,
    _run_compiled,
    _run_digital,
    _Setup,
    equilibrium,
    simulate,
)
from lyapforce.spec import ControllerSpec, Gains, default_problem

#: Relative tolerance of the model comparison (the brief: 1e-9 relative).
MODEL_RTOL = 1e-9
#: Relative tolerance of the trajectory comparison (max norm, relative to the Python run).
TRAJ_RTOL = 1e-9
GAINS = Gains(kp=5000.0, kd=500.0, kf=2.0, ki=10.0)
TRAJECTORIES = ("q", "qd", "x", "xdot", "f", "f_measured", "u", "tau", "force_integral", "x_d")


@pytest.fixture(autouse=True)
def _numba_core(monkeypatch):
    """These tests hold the numba core: the C core (preferred when a compiler exists, and held to
    this one by tests/test_ccore.py) is set aside, so that engine "compiled" runs numba here."""
    from lyapforce.simulation import ccore

    monkeypatch.setattr(ccore, "run_reason", lambda robot: "set aside by tests/test_fastsim.py")


def _handmade() -> PinocchioRobot:
    """A chain with an unaligned revolute, an unaligned prismatic and an RX joint, random inertias."""
    rng = np.random.default_rng(7)
    model = pin.Model()
    model.name = "handmade"
    model.gravity = pin.Motion(np.array([0.3, -0.2, -9.81]), np.zeros(3))
    joints = (
        pin.JointModelRevoluteUnaligned(np.array([0.2, 0.1, 1.0]) / math.sqrt(1.05)),
        pin.JointModelPrismaticUnaligned(np.array([1.0, 0.5, -0.3]) / math.sqrt(1.34)),
        pin.JointModelRX(),
    )
    parent = 0
    for i, jm in enumerate(joints, start=1):
        R = pin.rpy.rpyToMatrix(*rng.uniform(-1, 1, 3))
        placement = pin.SE3(R, rng.uniform(-0.3, 0.3, 3))
        jid = model.addJoint(parent, jm, placement, f"j{i}", np.array([1e3]), np.array([1e3]),
                             np.array([-4.0]), np.array([4.0]))
        model.addJointFrame(jid, -1)
        A = rng.uniform(-1, 1, (3, 3))
        inertia = pin.Inertia(rng.uniform(1, 5), rng.uniform(-0.2, 0.2, 3), A @ A.T * 0.1 + 0.01 * np.eye(3))
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
        model.addBodyFrame(f"b{i}", jid, pin.SE3.Identity(), -1)
        model.armature[jid - 1] = 0.05 * i
        parent = jid
    model.addFrame(pin.Frame("tip", 3, model.getFrameId("b3"), pin.SE3(np.eye(3), np.array([0.1, 0.2, 0.3])),
                             pin.FrameType.OP_FRAME))
    return PinocchioRobot(model, "tip", name="handmade")


def _urdf_reduced() -> PinocchioRobot:
    """The UR5 URDF reduced differently: the base joint locked, two wrist joints active."""
    path = example_robot_data_dir() / "ur_description" / "urdf" / "ur5_robot.urdf"
    return load_urdf(path, "tool0", ["shoulder_pan_joint", "elbow_joint", "wrist_3_joint"], [0.3, 1.1, 0.0])


ROBOTS = {
    "ur5": ur5,
    "ur5-wrist-1.0": lambda: ur5("tool0", (1.0, -0.5, 0.2)),
    "ur5+2kg": lambda: ur5().with_payload(2.0),
    "puma560-armature": puma560,
    "urdf-reduced": _urdf_reduced,
    "handmade-prismatic": _handmade,
}


def _rel(a: np.ndarray, ref: np.ndarray) -> float:
    return float(np.linalg.norm(a - ref) / max(np.linalg.norm(ref), 1e-300))


@pytest.mark.parametrize("name", list(ROBOTS), ids=list(ROBOTS))
def test_compiled_model_matches_pinocchio(name: str) -> None:
    robot = ROBOTS[name]()
    assert _fastsim.unsupported_reason(robot) is None
    model = _fastsim.export_model(robot)
    m, d = robot.model, robot.data
    rng = np.random.default_rng(1)
    for _ in range(20):
        q, qd = rng.uniform(-3, 3, 3), rng.uniform(-3, 3, 3)
        out = _fastsim.dynamics(model, q, qd)
        ref = {
            "x": robot.fk(q),
            "J": robot.jacobian(q),
            "Jdot_qd": robot.jacobian_dot(q, qd) @ qd,
            "B_Q": robot.mass_matrix(q),
            "bias": np.array(pin.nonLinearEffects(m, d, q, qd)),
            "gravity": robot.gravity(q),
        }
        for key, value in ref.items():
            assert _rel(out[key], value) <= MODEL_RTOL, (key, q, qd)
        # the forward dynamics the loop integrates, against Pinocchio's ABA
        tau = rng.uniform(-50, 50, 3)
        qdd = np.linalg.solve(out["B_Q"], tau - out["bias"])
        assert _rel(qdd, robot.forward_dynamics(q, qd, tau)) <= MODEL_RTOL


def test_compiled_point_model_matches_its_closed_form() -> None:
    robot = PointRobot().with_payload(1.5)
    model = _fastsim.export_model(robot)
    rng = np.random.default_rng(2)
    for _ in range(20):
        q, qd = rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3)
        out = _fastsim.dynamics(model, q, qd)
        assert _rel(out["B_Q"], robot.mass_matrix(q)) <= MODEL_RTOL
        assert _rel(out["bias"], robot.coriolis_matrix(q, qd) @ qd + robot.gravity(q)) <= MODEL_RTOL
        assert _rel(out["gravity"], robot.gravity(q)) <= MODEL_RTOL
        np.testing.assert_array_equal(out["J"], np.eye(3))
        np.testing.assert_array_equal(out["x"], q)


def _compare(python, compiled) -> float:
    assert python.summary.engine == "python" and compiled.summary.engine == "compiled"
    assert compiled.summary.core == "numba"
    assert python.t.shape == compiled.t.shape
    np.testing.assert_array_equal(python.t, compiled.t)
    worst = 0.0
    for name in TRAJECTORIES:
        a, b = getattr(python, name), getattr(compiled, name)
        scale = max(float(np.max(np.abs(a))), 1e-300)
        worst = max(worst, float(np.max(np.abs(a - b))) / scale)
    mp, mc = python.metrics, compiled.metrics
    assert (mp.diverged, mp.converged, mp.contact_losses, mp.in_contact_at_end) == (
        mc.diverged, mc.converged, mc.contact_losses, mc.in_contact_at_end)
    return worst


CASES = {
    "digital-rk4": {},
    "digital-semi-implicit": {"integrator": "semi-implicit"},
    "digital-full-unplanned": {"controller": "full", "scenario": "unplanned"},
    "digital-setpoint-substeps": {"scenario": "setpoint", "substeps": 3, "duration": 0.9},
    "digital-sensor": {"sensor": SensorModel(noise_std=0.5, cutoff_hz=40.0, seed=3)},
    "digital-in-contact-ramp": {"controller_spec": ControllerSpec(integral="in_contact",
                                                                  approach_speed_limit=0.05)},
    "digital-clamped-late": {"controller_spec": ControllerSpec(integral="clamped", integral_limit=0.5,
                                                               computation_delay=1),
                             "integrator": "semi-implicit"},
    "digital-delay-second-order": {"sensor": SensorModel(cutoff_hz=80.0, filter_order=2,
                                                         damping=0.6, delay_samples=3, noise_std=0.2,
                                                         seed=1)},
    "digital-analog-filter": {"sensor": SensorModel(cutoff_hz=50.0, filter="analog",
                                                    noise_std=0.1, delay_samples=1),
                              "substeps": 2},
    "continuous-rk4": {"sample_period": 0.0, "step": 1e-3},
    "continuous-in-contact": {"sample_period": 0.0, "step": 1e-3,
                              "controller_spec": ControllerSpec(integral="in_contact")},
    "continuous-clamped": {"sample_period": 0.0, "step": 1e-3, "integrator": "semi-implicit",
                           "controller_spec": ControllerSpec(integral="clamped", integral_limit=0.5)},
    "continuous-ramp": {"sample_period": 0.0, "step": 1e-3,
                        "controller_spec": ControllerSpec(approach_speed_limit=0.05)},
    "continuous-full-semi-implicit": {"sample_period": 0.0, "step": 1e-3, "controller": "full",
                                      "integrator": "semi-implicit"},
}


@pytest.fixture(scope="module")
def ur5_setup():
    problem = default_problem()
    from lyapforce.plant.robots import load_robot

    return problem, load_robot(problem.robot)


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_compiled_runs_match_the_python_loop(case: str, ur5_setup) -> None:
    problem, robot = ur5_setup
    kw = {"duration": 0.6, "sample_period": 1e-3, "compute_lyapunov": False, **CASES[case]}
    py = simulate(problem, GAINS, robot=robot, engine="python", **kw)
    fast = simulate(problem, GAINS, robot=robot, engine="compiled", **kw)
    assert _compare(py, fast) <= TRAJ_RTOL


@pytest.mark.parametrize("case", ["digital-sensor", "digital-in-contact-ramp", "digital-clamped-late",
                                  "digital-delay-second-order", "digital-analog-filter",
                                  "continuous-in-contact", "continuous-clamped", "continuous-ramp"])
def test_each_loop_feature_changes_the_compiled_run(case: str, ur5_setup) -> None:
    """The cases above are not vacuous: each feature moves the compiled trajectory."""
    problem, robot = ur5_setup
    kw = {"duration": 0.6, "sample_period": 1e-3, "compute_lyapunov": False, "engine": "compiled",
          "controller_spec": ControllerSpec()}
    if case.startswith("continuous-"):
        kw.update(sample_period=0.0, step=1e-3, integrator=CASES[case].get("integrator", "rk4"))
    base = simulate(problem, GAINS, robot=robot, **kw)
    feature = simulate(problem, GAINS, robot=robot, **{**kw, **CASES[case]})
    moved = max(float(np.max(np.abs(getattr(base, name) - getattr(feature, name))))
                / max(float(np.max(np.abs(getattr(base, name)))), 1e-300)
                for name in ("x", "f_measured", "force_integral", "tau"))
    assert moved > 1e-3


def test_default_ur5_run_matches_the_python_loop(ur5_setup) -> None:
    """The benchmark scenario: 5 s, 1 kHz, RK4, ZOH, contact at 1e4 N/m."""
    problem, robot = ur5_setup
    assert problem.environment.stiffness == 1e4
    kw = {"duration": 5.0, "sample_period": 1e-3, "integrator": "rk4", "rho": None}
    py = simulate(problem, GAINS, robot=robot, engine="python", **kw)
    _fastsim.warm_up()
    fast = simulate(problem, GAINS, robot=robot, **kw)  # "auto" picks the compiled core once compiled
    assert _compare(py, fast) <= TRAJ_RTOL
    assert fast.metrics.converged


@pytest.mark.parametrize("controller", ["paper", "full"])
@pytest.mark.parametrize("name", ["puma560-armature", "urdf-reduced", "handmade-prismatic"])
def test_other_chains_run_like_the_python_loop(name: str, controller: str) -> None:
    """The two loops from the same start on arms whose IK branches the scenarios do not fit."""
    robot = ROBOTS[name]()
    q0 = robot.reference_q + 0.2
    x_start = robot.fk(q0)
    n = np.array([0.0, 0.0, -1.0])  # a plane through the start point, pressed from below
    x_d = x_start + np.array([0.01, 0.005, 0.002])
    f_d = 5.0 * n
    x_inf, _ = equilibrium(n, x_start, 1e4, x_d, 5.0)
    setup = _Setup(q0, np.zeros(3), np.zeros(3), x_d, x_d, 0.0)
    m_d = 4.0 if controller == "full" else None
    common = dict(n=n, x0=x_start, k=1e4, f_d=f_d, x_inf=x_inf, T=1e-3, substeps=2, duration=0.3,
                  integrator="rk4", sensor=SensorModel())
    law = _make_law(robot, controller, GAINS, f_d, m_d)
    py = _run_digital(robot, law, setup, **common)
    fast = _run_compiled(robot, controller, GAINS, m_d, setup, h=5e-4, **common)
    # (the full law near a singular configuration may run away: then both stop at one sample)
    assert len(py.t) == len(fast.t) >= 100
    assert type(py) is type(fast)  # both loops return the one record type
    assert (_divergence_reason(py, x_inf), py.t_diverged) == (_divergence_reason(fast, x_inf), fast.t_diverged)
    for name in ("q", "qd", "x", "f", "tau", "force_integral"):
        a, b = np.array(getattr(py, name)), np.array(getattr(fast, name))
        assert float(np.max(np.abs(a - b))) <= TRAJ_RTOL * max(float(np.max(np.abs(a))), 1e-300), name


def test_point_model_runs_like_the_python_loop() -> None:
    problem = default_problem()
    robot = PointRobot()
    kw = {"duration": 0.6, "sample_period": 1e-3, "compute_lyapunov": False}
    py = simulate(problem, GAINS, robot=robot, engine="python", **kw)
    fast = simulate(problem, GAINS, robot=robot, **kw)
    assert _compare(py, fast) <= TRAJ_RTOL


def test_divergence_is_reported_the_same_way(ur5_setup, monkeypatch) -> None:
    problem, robot = ur5_setup
    # A speed limit the first approach exceeds: both loops stop at the same sample.
    monkeypatch.setattr(tol, "DIVERGENCE_SPEED", 0.02)
    kw = {"duration": 0.5, "sample_period": 1e-3, "compute_lyapunov": False}
    py = simulate(problem, GAINS, robot=robot, engine="python", **kw)
    fast = simulate(problem, GAINS, robot=robot, engine="compiled", **kw)
    assert py.metrics.diverged and fast.metrics.diverged
    assert fast.metrics.divergence_reason == py.metrics.divergence_reason
    assert fast.metrics.divergence_time == py.metrics.divergence_time
    assert _compare(py, fast) <= TRAJ_RTOL


def test_engine_choice_and_errors(ur5_setup) -> None:
    problem, robot = ur5_setup
    kw = {"duration": 0.01, "sample_period": 1e-3, "compute_lyapunov": False}
    assert simulate(problem, GAINS, robot=robot, **kw).summary.engine == "compiled"
    assert simulate(problem, GAINS, robot=robot, engine="python", **kw).summary.engine == "python"
    assert simulate(problem, GAINS, robot=robot, **kw).to_dict()["engine"] == "compiled"

    class Custom(PointRobot):
        """A subclass may change the dynamics: the compiled core does not assume it."""

    custom = Custom()
    assert _fastsim.unsupported_reason(custom) is not None
    assert simulate(problem, GAINS, robot=custom, **kw).summary.engine == "python"
    with pytest.raises(SpecError, match="engine.*Custom"):
        simulate(problem, GAINS, robot=custom, engine="compiled", **kw)
    with pytest.raises(SpecError, match="unknown engine 'numba'"):
        simulate(problem, GAINS, robot=robot, engine="numba", **kw)
    with pytest.raises(ValueError, match="Custom"):
        _fastsim.export_model(custom)


def test_unsupported_joint_is_named() -> None:
    model = pin.Model()
    for i, jm in enumerate((pin.JointModelRZ(), pin.JointModelHZ(0.1), pin.JointModelRY()), start=1):
        jid = model.addJoint(i - 1, jm, pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.2])), f"j{i}",
                             np.array([1e3]), np.array([1e3]), np.array([-3.0]), np.array([3.0]))
        model.addJointFrame(jid, -1)
        model.appendBodyToJoint(jid, pin.Inertia.Random(), pin.SE3.Identity())
        model.addBodyFrame(f"b{i}", jid, pin.SE3.Identity(), -1)
    robot = PinocchioRobot(model, "b3", name="helical")
    reason = _fastsim.unsupported_reason(robot)
    assert reason is not None and "'j2'" in reason and "JointModelHZ" in reason


def test_prepare_compiles_only_when_the_work_repays_it() -> None:
    # Once compiled in this process the kernels are ready whatever the work; below the
    # threshold prepare() never compiles on its own, at it it always does.
    _fastsim.warm_up()
    assert _fastsim.is_ready()
    assert _fastsim.prepare(0) is True
    assert _fastsim.prepare(_fastsim.COMPILE_WORTH_SAMPLES) is True
