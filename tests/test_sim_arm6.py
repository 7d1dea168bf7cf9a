"""The 6-joint simulation in contact (lyapforce.simulation.arm6): the law (16) at m = 6 and the
6-D equilibrium (12)-(13) reached, checked against independent evaluations."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from typer.testing import CliRunner

from lyapforce.cli import app
from lyapforce.errors import SpecError
from lyapforce.simulation.arm6 import law16_operational, simulate_arm6
from lyapforce.spec import Gains, default_problem, load_problem

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "ur5_6dof.toml"
#: Gains certified over the example's pose box (tests/test_sixdof_problem.py checks them).
GAINS = Gains(5000.0, 500.0, 0.0, 4.0)


def test_law_is_the_derivations_at_m6() -> None:
    """u − g of :func:`law16_operational` equals (16) built by the derivation at m = 6 (symbolic.law_16_of
    on the m = 6 symbols of derivation.general), lambdified here, at random points (rtol 1e-12)."""
    import sympy as sp

    from lyapforce.derivation.general import _symbols
    from lyapforce.derivation.symbolic import law_16_of

    S = _symbols(6)
    expr = law_16_of(S).xreplace(dict.fromkeys(S.g, 0))
    vecs = (S.x, S.xdot, S.x_d, S.f_d, S.f, S.w)
    fn = sp.lambdify([S.kp, S.kd, S.kf, S.ki, *[list(v) for v in vecs]], expr, "numpy")
    rng = np.random.default_rng(7)
    for _ in range(20):
        g = rng.uniform(0.1, 10.0, 4)
        args = [rng.normal(size=6) for _ in vecs]
        want = np.asarray(fn(*g, *args), dtype=float).ravel()
        got = law16_operational(Gains(*g), *args)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def _independent_pose(problem, q):  # noqa: ANN001, ANN202
    """(p, φ) of the final configuration from Pinocchio directly (not through Arm6)."""
    from lyapforce.plant.operational import load_arm6

    arm = load_arm6(problem.robot, problem.pose_box().coordinates)
    data = arm.model.createData()
    pin.framesForwardKinematics(arm.model, data, q)
    M = data.oMf[arm.model.getFrameId(arm.frame)]
    R0 = pin.exp3(np.array(problem.pose_box().coordinates.reference_orientation))
    return M.translation.copy(), pin.log3(M.rotation @ R0.T)


@pytest.mark.slow  # bounds of the 6×6 B over the pose box (about 15 s of CPU) or a 5 s run
@pytest.mark.parametrize(("phi_d", "k"), [((0.0, 0.0, 0.0), None), ((0.05, -0.04, 0.03), 5.0e4)])
def test_contact_run_reaches_the_6d_equilibrium(phi_d: tuple, k: float | None) -> None:
    import dataclasses

    p = load_problem(EXAMPLE)
    p = dataclasses.replace(p, task=dataclasses.replace(p.task, orientation=phi_d))
    res = simulate_arm6(p, GAINS, branch="left_up_noflip", duration=5.0, stiffness=k)
    s = res.summary
    assert not s.diverged and s.contact_losses == 0
    # the equilibrium of (12)-(13), evaluated here: along n the plane is pressed by f_dn/k,
    # across n the position is x_d's, the orientation is φ_d, the force f_dn n
    kk = p.environment.stiffness if k is None else k
    n, x0, xd, fdn = p.environment.n, p.environment.x0, np.array(p.task.position), p.task.force
    p_inf = xd + n * (n @ (x0 - xd) + fdn / kk)
    np.testing.assert_allclose(s.x_inf[:3], p_inf, rtol=0, atol=1e-15)
    np.testing.assert_allclose(s.x_inf[3:], 0.1 * np.array(phi_d), rtol=0, atol=1e-15)
    # the final state, recomputed from the final q by Pinocchio: tolerances 1e-7 m, 1e-6 rad, 1e-3 N
    pos, phi = _independent_pose(p, res.q[-1])
    np.testing.assert_allclose(pos, p_inf, rtol=0, atol=1e-7)
    np.testing.assert_allclose(phi, phi_d, rtol=0, atol=1e-6)
    f = kk * n * max(0.0, float(n @ (pos - x0)))
    np.testing.assert_allclose(f, fdn * n, rtol=0, atol=1e-3)
    np.testing.assert_allclose(s.f_final[3:], 0.0, atol=0)  # no moment: n = (n_p, 0)
    assert s.distance_to_equilibrium < 1e-7
    # it started away from it (the test would pass vacuously otherwise)
    assert np.linalg.norm(res.x[0] - np.array(s.x_inf)) > 1e-3


@pytest.mark.slow  # bounds of the 6×6 B over the pose box (about 15 s of CPU) or a 5 s run
def test_zero_order_hold_run_reaches_the_same_equilibrium() -> None:
    p = load_problem(EXAMPLE)
    res = simulate_arm6(p, GAINS, branch="left_up_noflip", duration=5.0, sample_period=1e-3)
    s = res.summary
    assert s.sample_period == 1e-3 and not s.diverged
    assert s.distance_to_equilibrium < 1e-7 and s.final_force_error < 1e-3


def test_refuses_a_three_dof_problem_and_bad_steps() -> None:
    with pytest.raises(SpecError, match="dof = 6"):
        simulate_arm6(default_problem(), GAINS)
    with pytest.raises(SpecError) as info:
        simulate_arm6(load_problem(EXAMPLE), GAINS, step=0.0)
    assert info.value.field == "step"
    with pytest.raises(SpecError) as info:
        simulate_arm6(load_problem(EXAMPLE), GAINS, sample_period=-1.0)
    assert info.value.field == "sample_period"


@pytest.mark.slow  # bounds of the 6×6 B over the pose box (about 15 s of CPU) or a 5 s run
def test_simulate_cli_json_on_the_six_dof_problem(tmp_path: Path) -> None:
    runner = CliRunner()
    gains = ["--kp", "5000", "--kd", "500", "--kf", "0", "--ki", "4"]
    r = runner.invoke(app, ["simulate", str(EXAMPLE), *gains, "--duration", "4", "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    s = doc["summary"]
    assert doc["dof"] == 6 and doc["certified"] is True
    assert s["distance_to_equilibrium"] < 1e-6 and s["final_force_error"] < 1e-2
    assert s["coordinates"]["rotational_stiffness"] == pytest.approx(50.0, rel=1e-15)
    assert "6-DOF: position and orientation, coordinates x = (p, L·φ)" in doc["coordinates_text"]
    assert math.isfinite(s["real_time_factor"]) and s["real_time_factor"] > 0
    plot = tmp_path / "full.png"
    r = runner.invoke(app, ["simulate", str(EXAMPLE), *gains, "--controller", "full", "--duration", "0.2",
                            "--plot", str(plot)])
    assert r.exit_code == 0, r.output
    assert "contact scenario, full compensation (9)+(11)" in r.output
    assert plot.stat().st_size > 10_000  # the figure of the run (its panels are tested in test_report6)
    r = runner.invoke(app, ["simulate", str(EXAMPLE), *gains, "--scenario", "setpoint"])
    assert r.exit_code == 2 and "--scenario setpoint" in r.output
    r = runner.invoke(app, ["simulate", str(EXAMPLE), *gains, "--duration", "0.2"])
    assert r.exit_code == 0, r.output
    assert "6-DOF: position and orientation, coordinates x = (p, L·φ)" in r.output
    assert "k_P·L² = 50 N·m/rad" in r.output and "real-time factor" in r.output
    # the run's peak force and V's verdict are in the text too (they were in --json only)
    assert "peak normal force" in r.output and "V (29) at m = 6 non-increasing" in r.output
    v_row = next(ln for ln in r.output.splitlines() if "V (29) at m = 6 non-increasing" in ln)
    assert v_row.split()[-1] == "yes"  # certified gains, the paper's law, continuous time: V is judged


@pytest.mark.parametrize(("flags", "field"), [
    (["--scenario", "setpoint"], "--scenario"),
    (["--integrator", "semi-implicit"], "--integrator"),
    (["--scenario", "setpoint", "--integrator", "semi-implicit"], "--scenario"),
])
def test_simulate_json_error_names_the_flag_not_offered_at_m6(flags: list[str], field: str) -> None:
    r = CliRunner().invoke(app, ["simulate", str(EXAMPLE), *flags, "--json"])
    assert r.exit_code == 2, r.output
    doc = json.loads(r.stdout)
    assert doc["error"]["field"] == field
    assert doc["error"]["message"].startswith(field) and "not offered for a 6-DOF problem yet" in doc["error"]["message"]


# ------------------------------------------------------------------ full compensation (9)+(11) at m = 6
def test_jacobian_x_dot_qd_against_finite_differences() -> None:
    """J̇_x q̇ of Arm6 against a central difference of J_x along q̇ (rtol 1e-7: the difference's error)."""
    from lyapforce.plant.operational import load_arm6

    p = load_problem(EXAMPLE)
    arm = load_arm6(p.robot, p.pose_box().coordinates)
    q = arm.ik(p.pose_box().x_of((0.4, 0.0, 0.15), (0.05, -0.03, 0.02)))
    rng = np.random.default_rng(3)
    for _ in range(5):
        qd = rng.normal(size=6)
        eps = 1e-6
        fd = (arm.jacobian_x(q + eps * qd) - arm.jacobian_x(q - eps * qd)) / (2 * eps) @ qd
        got = arm.jacobian_x_dot_qd(q, qd)
        np.testing.assert_allclose(got, fd, rtol=0, atol=1e-7 * np.max(np.abs(fd)))


def test_full_compensation_makes_the_free_coordinates_a_linear_mass_spring_damper() -> None:
    """Under (9)+(11) the arm obeys m_d ẍ = ũ (10): along the plane and in orientation no force
    acts (f and f_d lie along n, so w stays 0 there), so each such coordinate follows
    m_d ë + k_D ė + k_P e = 0 from rest. Its closed-form solution (the 2×2 matrix exponential,
    evaluated here) against the simulated run of the whole 6-joint arm (atol 1e-7 of the start)."""
    from scipy.linalg import expm

    p = load_problem(EXAMPLE)
    m_d = 40.0
    r = simulate_arm6(p, GAINS, duration=0.4, controller="full", desired_mass=m_d, record_every=1,
                      engine="python")
    s = r.summary
    assert s.controller == "full" and s.desired_mass == m_d and s.engine == "python"
    A = np.array([[0.0, 1.0], [-GAINS.kp / m_d, -GAINS.kd / m_d]])
    x_d = np.asarray(s.x_inf)  # x_d's tangential and orientation coordinates are x∞'s (12)
    e0 = r.x[0] - x_d
    n = np.asarray(s.normal)
    t1 = np.cross(n, [1.0, 0.0, 0.0])
    t1 /= np.linalg.norm(t1)  # the tangential direction of the start offset (arm6._task6)
    free = {"tangential": (r.x[:, :3] - x_d[:3]) @ t1, **{f"L·φ_{i + 1}": r.x[:, 3 + i] - x_d[3 + i] for i in range(3)}}
    starts = {"tangential": float(e0[:3] @ t1), **{f"L·φ_{i + 1}": float(e0[3 + i]) for i in range(3)}}
    for name, e in free.items():
        want = np.array([(expm(A * t) @ [starts[name], 0.0])[0] for t in r.t])
        assert abs(starts[name]) > 1e-4, name  # the run starts off in this coordinate (not vacuous)
        np.testing.assert_allclose(e, want, rtol=0, atol=1e-7 * abs(starts[name]), err_msg=name)


def test_full_compensation_refuses_the_compiled_core_and_bad_mass() -> None:
    p = load_problem(EXAMPLE)
    with pytest.raises(SpecError, match="engine"):
        simulate_arm6(p, GAINS, duration=0.01, controller="full", engine="compiled")
    with pytest.raises(SpecError, match="desired_mass"):
        simulate_arm6(p, GAINS, duration=0.01, controller="full", desired_mass=-1.0)
    with pytest.raises(SpecError, match="controller"):
        simulate_arm6(p, GAINS, duration=0.01, controller="impedance")


@pytest.mark.slow  # a 4 s run of the whole arm
def test_unplanned_contact_starts_in_free_space_and_reaches_the_6d_equilibrium() -> None:
    p = load_problem(EXAMPLE)
    r = simulate_arm6(p, GAINS, duration=4.0, scenario="unplanned", record_every=1)
    s = r.summary
    assert s.scenario == "unplanned"
    n, x0 = np.asarray(s.normal), np.asarray(s.point)
    pen = r.x[:, :3] @ n - n @ x0
    # at rest, start_offset off the plane in free space (to the IK's tolerance), then in contact
    assert pen[0] == pytest.approx(-p.simulation.start_offset, abs=1e-9)
    assert np.all(r.f[0] == 0.0)
    assert s.metrics is not None and s.metrics.converged
    assert s.distance_to_equilibrium < 1e-6 and s.orientation_error < 1e-6
    np.testing.assert_allclose(r.x[-1], s.x_inf, rtol=0, atol=1e-6)
