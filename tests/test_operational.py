"""Tests of lyapforce.plant.operational: the 6-DOF coordinates x = (p, L·φ), B, ∂B/∂x, branches.

Every check is against an independent evaluation: the kinetic energy in joint space, finite
differences of the rotation matrix and of the forward kinematics, a closed-form left
Jacobian written here (not Pinocchio's Jexp3), the potential energy, and the 3-joint model.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from lyapforce import tolerances as tol
from lyapforce.errors import RobotModelError, SingularWorkspaceError, SpecError
from lyapforce.plant.operational import (
    Arm6,
    left_jacobian,
    left_jacobian_inv,
    load_arm6,
    load_urdf6,
    puma560_arm6,
    ur5_arm6,
)
from lyapforce.plant.robots import example_robot_data_dir, puma560, ur5
from lyapforce.spec import ARM6_BRANCHES, OperationalCoordinates, PoseBox, RobotSpec, Workspace

DOWN = OperationalCoordinates((math.pi, 0.0, 0.0), 0.1)
#: Central-difference step, rad (or m): truncation O(h²) ≈ 1e-12 relative, rounding ≈ 1e-11/h.
H = 1e-6


@pytest.fixture(scope="module")
def arms() -> dict[str, Arm6]:
    return {"ur5": ur5_arm6(coordinates=DOWN),
            "puma560": puma560_arm6(coordinates=OperationalCoordinates((0.0, math.pi / 2, 0.0), 0.25))}


def _regular_q(arm: Arm6, rng: np.random.Generator) -> np.ndarray:
    for _ in range(200):
        q = arm.reference_q + 0.3 * rng.standard_normal(6)
        if arm.sigma_min(q) > 3 * tol.SIGMA_MIN_J_THRESHOLD and np.linalg.norm(arm.coords(q)[3:]) / arm.L < 2.5:
            return q
    raise AssertionError("no regular configuration")


def _own_left_jacobian(phi: np.ndarray) -> np.ndarray:
    """J_l(φ) = I + (1 − cos θ)/θ² [φ]× + (θ − sin θ)/θ³ [φ]×², written here."""
    th = float(np.linalg.norm(phi))
    S = np.array([[0, -phi[2], phi[1]], [phi[2], 0, -phi[0]], [-phi[1], phi[0], 0]])
    return np.eye(3) + (1 - math.cos(th)) / th**2 * S + (th - math.sin(th)) / th**3 * (S @ S)


@pytest.mark.parametrize("name", ["ur5", "puma560"])
def test_kinetic_energy_of_B_is_the_joint_space_one(arms: dict[str, Arm6], name: str) -> None:
    """½ẋᵀBẋ = ½q̇ᵀB_Qq̇ with ẋ = J_x q̇, at 20 random regular configurations (rtol 1e-9)."""
    arm = arms[name]
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = _regular_q(arm, rng)
        qd = rng.standard_normal(6)
        st = arm.operational(q)
        xd = st.Jx @ qd
        ke_x = 0.5 * xd @ st.B @ xd
        ke_q = 0.5 * qd @ arm.mass_matrix(q) @ qd
        assert ke_x == pytest.approx(ke_q, rel=1e-9)
        # B = Tᵀ Λ T with Λ of the twist: ½ νᵀΛν is the same energy (ν = J q̇)
        nu = st.J @ qd
        assert 0.5 * nu @ st.Lambda @ nu == pytest.approx(ke_q, rel=1e-9)
        assert np.all(np.linalg.eigvalsh(st.B) > 0)
        # gravity: J_xᵀ g(x) = g_Q(q)
        np.testing.assert_allclose(st.Jx.T @ st.g, arm.gravity(q), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("name", ["ur5", "puma560"])
def test_T_and_J_x_against_finite_differences_of_R_and_of_x(arms: dict[str, Arm6], name: str) -> None:
    """ω from (Ṙ Rᵀ)^∨ by central differences of R(x(t)) = exp([φ + tφ̇]×)R₀ equals the
    rotational rows of T(x) ẋ; J_x q̇ equals the difference of x = h(q) along q̇; J_l is the
    closed form written here (atol 1e-7)."""
    arm = arms[name]
    rng = np.random.default_rng(2)
    for _ in range(10):
        q = _regular_q(arm, rng)
        x = arm.coords(q)
        xd = rng.standard_normal(6)

        def R(t: float, x=x, xd=xd) -> np.ndarray:
            return arm.pose_of_x(x + t * xd)[1]

        W = (R(H) - R(-H)) / (2 * H) @ R(0.0).T
        omega = np.array([W[2, 1], W[0, 2], W[1, 0]])
        np.testing.assert_allclose(arm.T(x)[3:] @ xd, omega, atol=1e-7)
        np.testing.assert_allclose(arm.T(x)[:3] @ xd, xd[:3], atol=0)
        np.testing.assert_allclose(left_jacobian(x[3:] / arm.L), _own_left_jacobian(x[3:] / arm.L), atol=1e-12)
        np.testing.assert_allclose(left_jacobian_inv(x[3:] / arm.L) @ left_jacobian(x[3:] / arm.L), np.eye(3), atol=1e-12)
        qd = rng.standard_normal(6)
        fd = (arm.coords(q + H * qd) - arm.coords(q - H * qd)) / (2 * H)
        np.testing.assert_allclose(arm.jacobian_x(q) @ qd, fd, atol=1e-7)


@pytest.mark.parametrize("name", ["ur5", "puma560"])
def test_dB_dx_against_finite_differences_along_the_inverse_kinematics(arms: dict[str, Arm6], name: str) -> None:
    """∂B/∂x_i of the module against central differences of B(x) at x ± h e_i solved by the IK
    on the same branch (relative to the largest entry, 1e-6)."""
    arm = arms[name]
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = _regular_q(arm, rng)
        x = arm.coords(q)
        dB = arm.dB_dx(q)
        for i in range(6):
            e = np.zeros(6)
            e[i] = H
            qp = arm.ik(x + e, q_guess=q)
            qm = arm.ik(x - e, q_guess=q)
            assert np.linalg.norm(qp - q) < 1e-4 and np.linalg.norm(qm - q) < 1e-4
            fd = (arm.operational(qp).B - arm.operational(qm).B) / (2 * H)
            scale = max(np.abs(dB[i]).max(), 1.0)
            assert np.abs(fd - dB[i]).max() / scale < 1e-6, (i, np.abs(fd - dB[i]).max())


def test_gravity_is_the_gradient_of_the_potential_energy(arms: dict[str, Arm6]) -> None:
    """g(x) = ∂U/∂x with U from Pinocchio's potential energy, by differences along the IK."""
    arm = arms["ur5"]
    rng = np.random.default_rng(4)
    q = _regular_q(arm, rng)
    x = arm.coords(q)
    g = arm.operational(q).g
    data = arm.model.createData()
    for i in range(6):
        e = np.zeros(6)
        e[i] = H
        up = pin.computePotentialEnergy(arm.model, data, arm.ik(x + e, q_guess=q))
        um = pin.computePotentialEnergy(arm.model, data, arm.ik(x - e, q_guess=q))
        assert (up - um) / (2 * H) == pytest.approx(g[i], abs=1e-5)


@pytest.mark.parametrize("name", ["ur5", "puma560"])
def test_wrist_locked_velocities_give_the_3_dof_kinetic_energy(arms: dict[str, Arm6], name: str) -> None:
    """On ẋ = J_x (q̇_a, 0) the 6-DOF kinetic energy equals the 3-joint model's ½ẋ₃ᵀB₃ẋ₃ with its
    wrist locked at the same angles (the blocks of B differ: locking the wrist is not holding
    the orientation). rtol 1e-9."""
    arm = arms[name]
    rng = np.random.default_rng(5)
    for _ in range(6):
        q = _regular_q(arm, rng)
        if name == "ur5":
            three = ur5(lock_values=tuple(q[3:]))
        else:
            q[3:] = 0.0  # the 3-joint Puma locks its wrist at 0
            if arm.sigma_min(q) < tol.SIGMA_MIN_J_THRESHOLD:
                continue
            three = puma560()
        qa = rng.standard_normal(3)
        st6 = arm.operational(q)
        xd6 = st6.Jx @ np.concatenate([qa, np.zeros(3)])
        st3 = three.operational(q[:3])
        xd3 = st3.J @ qa
        assert 0.5 * xd6 @ st6.B @ xd6 == pytest.approx(0.5 * xd3 @ st3.B @ xd3, rel=1e-9)
        assert not np.allclose(st6.B[:3, :3], st3.B, rtol=1e-3)


def test_the_ur5_has_eight_named_branches_and_each_solution_is_on_its_own() -> None:
    """At a pose in front of the base the seeds find all eight branches; each solution meets the
    pose to 1e-10, lies on the branch it is filed under, and the IK asked for that branch from
    the reference pose returns the same configuration (mod 2π)."""
    arm = ur5_arm6(coordinates=DOWN)
    assert arm.branch_names == ARM6_BRANCHES
    x = np.array([0.4, 0.1, 0.15, 0.01, -0.02, 0.03])
    sols = arm.ik_solutions(x)
    assert tuple(sols) == ARM6_BRANCHES
    qs = list(sols.values())
    for i, (b, q) in enumerate(sols.items()):
        assert np.abs(arm.coords(q) - x).max() < 1e-10
        assert arm.branch_of(q) == b
        for q2 in qs[i + 1:]:
            assert np.linalg.norm(np.remainder(q - q2 + np.pi, 2 * np.pi) - np.pi) > 1e-3
        again = arm.ik(x, branch=b)
        assert arm.branch_of(again) == b
        np.testing.assert_allclose(np.remainder(again - q + np.pi, 2 * np.pi) - np.pi, 0.0, atol=1e-7)
    # the wrist test is the sign of (a4 x a5) . a6: flipping the wrist changes its sign only
    sh, el, wr = arm.branch_tests(sols["left_up_noflip"])
    sh2, el2, wr2 = arm.branch_tests(sols["left_up_flip"])
    assert sh > 0 and sh2 > 0 and el > 0 and el2 > 0 and wr > 0 > wr2


def test_load_arm6_follows_the_catalogue_and_refuses_what_it_cannot_build() -> None:
    arm = load_arm6(RobotSpec(name="ur5", dof=6), DOWN)
    assert arm.frame == "tool0" and arm.L == 0.1
    assert load_arm6(RobotSpec(name="puma560", dof=6)).frame == "link6"
    panda = load_arm6(RobotSpec(name="panda", dof=6), DOWN)
    assert "panda_joint3" not in panda.joint_names and panda.branch_names == ("single",)
    q = panda.ik(np.array([0.45, 0.0, 0.3, 0.0, 0.0, 0.0]))
    assert np.abs(panda.coords(q) - np.array([0.45, 0.0, 0.3, 0.0, 0.0, 0.0])).max() < 1e-10
    with pytest.raises(SpecError, match="robot.dof"):
        RobotSpec(name="point", dof=6)
    with pytest.raises(RobotModelError, match="load_robot"):
        load_arm6(RobotSpec(name="ur5"))


def test_a_urdf_must_reduce_to_six_joints_and_the_panda_is_made_non_redundant() -> None:
    """7 free joints (the Panda without its fingers) is refused with how many to lock; locking
    panda_joint3 at 0 leaves six; 4 and 5 free joints are refused too."""
    path = example_robot_data_dir() / "panda_description" / "urdf" / "panda.urdf"
    fingers = ["panda_finger_joint1", "panda_finger_joint2"]
    with pytest.raises(SpecError, match="lock 1 more") as info:
        load_urdf6(path, "panda_hand_tcp", fingers)
    assert info.value.field == "robot.lock" and "m = n" in str(info.value)
    arm = load_urdf6(path, "panda_hand_tcp", ["panda_joint3", *fingers], coordinates=DOWN)
    assert arm.nq == 6 and "panda_joint3" not in arm.joint_names
    q = np.array([0.0, 0.3, -2.0, 0.0, 2.0, 0.8])
    st = arm.operational(q)
    qd = np.arange(1.0, 7.0) / 7
    xd = st.Jx @ qd
    assert 0.5 * xd @ st.B @ xd == pytest.approx(0.5 * qd @ arm.mass_matrix(q) @ qd, rel=1e-9)
    for extra, left in ((["panda_joint5"], 5), (["panda_joint5", "panda_joint6"], 4)):
        with pytest.raises(SpecError, match=f"has {left} free joints"):
            load_urdf6(path, "panda_hand_tcp", ["panda_joint3", *fingers, *extra])


def test_a_pose_box_reaching_pi_or_with_L_not_positive_is_refused() -> None:
    ws = Workspace((0.35, -0.1, 0.1), (0.5, 0.1, 0.2))
    with pytest.raises(SpecError, match=r"reaches \|φ\| = 3.25") as info:
        PoseBox(ws, (-2.3, -0.1, 0.0), (0.1, 2.3, 0.0), DOWN)
    assert info.value.field == "workspace.orientation_box" and "(-2.3, 2.3, 0)" in str(info.value)
    # just inside is accepted (|φ| < π − 1e-3)
    r = (math.pi - 2e-3) / math.sqrt(2)
    PoseBox(ws, (-r, -r, 0.0), (r, r, 0.0), DOWN)
    for L in (0.0, -0.1, math.inf):
        with pytest.raises(SpecError, match="length_scale"):
            OperationalCoordinates((0, 0, 0), L)


def test_a_pose_box_at_a_wrist_singularity_is_refused_with_the_point() -> None:
    """A small pose box whose centre has the UR5's wrist nearly straight (axes 4 and 6 parallel:
    q5 ≈ 0, σ_min(J_x) < threshold) is refused, the message naming σ_min and the pose."""
    from lyapforce.plant.bounds import compute_pose_bounds

    arm = ur5_arm6(coordinates=DOWN)
    q = np.array([-0.45, -1.2, 1.9, -2.2, 0.002, 0.0])
    assert arm.sigma_min(q) < tol.SIGMA_MIN_J_THRESHOLD
    x = arm.coords(q)
    p, phi = x[:3], x[3:] / arm.L
    assert np.linalg.norm(phi) < math.pi - 0.1
    coords = DOWN
    box = PoseBox(Workspace(tuple(p - 0.005), tuple(p + 0.005), e_max=0.01,
                            branch=arm.branch_of(q + np.array([0, 0, 0, 0, 0.05, 0])) or "worst"),
                  tuple(phi - 0.01), tuple(phi + 0.01), coords)
    with pytest.raises(SingularWorkspaceError, match=r"σ_min\(J\) = .* at p = .* m, φ = .* rad"):
        compute_pose_bounds(arm, box, samples=16, refine=False, show_progress=False)
