"""Tests of lyapforce.plant.robots: the operational-space model (3a)-(3d), ∂B/∂x, skew-symmetry (5)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from branch_check import geometric_branch

from lyapforce import tolerances as tol
from lyapforce.catalogue import BUILTIN_ROBOTS, builtin_names
from lyapforce.errors import RobotModelError, SpecError
from lyapforce.plant.robots import (
    ARM_BRANCHES,
    BRANCHES,
    UR5_LOCK,
    WORST_BRANCH,
    PointRobot,
    Robot,
    example_robot_data_dir,
    load_robot,
    load_urdf,
    panda,
    puma560,
    ur5,
)
from lyapforce.spec import RobotSpec

# Finite-difference step for derivative checks (rad): central differences have error
# O(h²) ≈ 1e-10 relative, well inside FINITE_DIFFERENCE_RTOL = 1e-5.
H = 1e-5


#: Every built-in, from the one table (lyapforce.catalogue): a new entry is tested here too.
NAMES = list(builtin_names())


@pytest.fixture(scope="module")
def robots() -> dict[str, Robot]:
    return {name: load_robot(RobotSpec(name=name)) for name in NAMES}


def _random_q(robot: Robot, rng: np.random.Generator) -> np.ndarray:
    """A configuration near the model's reference pose (away from singularities)."""
    for _ in range(100):
        q = robot.reference_q + 0.3 * rng.standard_normal(3)
        if robot.sigma_min(q) > 5 * tol.SIGMA_MIN_J_THRESHOLD:
            return q
    raise AssertionError("no regular configuration found")


def _B(robot: Robot, q: np.ndarray) -> np.ndarray:
    return robot.operational(q).B


# --------------------------------------------------------------------------- loading
@pytest.mark.parametrize("name", NAMES, ids=NAMES)
def test_builtin_loads_with_sane_numbers(robots: dict[str, Robot], name: str) -> None:
    r = robots[name]
    assert r.nq == 3 and len(r.joint_names) == 3
    assert r.q_lower.shape == r.q_upper.shape == (3,)
    assert np.all(r.q_lower < r.q_upper)
    q = r.reference_q
    st = r.operational(q)
    lam = np.linalg.eigvalsh(st.B)
    # Arms of 10-30 kg: operational inertia between 0.5 and 100 kg, positive definite.
    assert 0.5 < lam[0] <= lam[-1] < 100.0
    assert st.sigma_min > tol.SIGMA_MIN_J_THRESHOLD
    np.testing.assert_allclose(st.B, st.B.T, atol=1e-12)
    # gravity pulls down: the force needed to hold the arm points up (+z)
    assert st.g[2] > 0
    assert np.allclose(r.fk(r.ik(r.fk(q), q_guess=q)), r.fk(q), atol=1e-9)
    # the reference pose lies on a branch of the model, and the IK finds it there again
    b = r.branch_of(q)
    assert b in r.branch_names
    np.testing.assert_allclose(r.fk(r.ik(r.fk(q), branch=b)), r.fk(q), atol=1e-9)
    q2 = q + 0.1
    x2, J2 = r.kinematics(q2)
    np.testing.assert_array_equal(x2, r.fk(q2))
    np.testing.assert_array_equal(J2, r.jacobian(q2))


def test_load_robot_dispatch_and_payload() -> None:
    r = load_robot(RobotSpec(name="ur5", payload=2.0))
    base = ur5()
    q = base.reference_q
    # A point mass m at the operational point adds exactly m I to B(x), eq. (3a).
    np.testing.assert_allclose(r.operational(q).B - base.operational(q).B, 2.0 * np.eye(3), atol=1e-10)
    assert r.name.startswith("ur5")
    p = load_robot(RobotSpec(name="point", payload=1.5))
    np.testing.assert_allclose(p.mass_matrix(p.reference_q) - PointRobot().mass_matrix(p.reference_q), 1.5 * np.eye(3))


def test_with_payload_does_not_mutate_original() -> None:
    r = ur5()
    q = r.reference_q
    B0 = r.operational(q).B.copy()
    r.with_payload(3.0)
    np.testing.assert_array_equal(r.operational(q).B, B0)


def test_urdf_matches_builtin_ur5() -> None:
    path = example_robot_data_dir() / "ur_description" / "urdf" / "ur5_robot.urdf"
    r = load_robot(
        RobotSpec(name="urdf", urdf=str(path), frame="tool0", lock=("wrist_1_joint", "wrist_2_joint", "wrist_3_joint"))
    )
    b = ur5()
    q = b.reference_q
    np.testing.assert_allclose(r.operational(q).B, b.operational(q).B, rtol=1e-12)
    assert r.joint_names == b.joint_names


def test_urdf_without_seeds_finds_the_branch() -> None:
    """A URDF model has no hand-set IK seeds: the generic seed grid still finds the branch."""
    from lyapforce.plant.robots import PANDA_LOCK

    path = example_robot_data_dir() / "panda_description" / "urdf" / "panda.urdf"
    r = load_urdf(path, "panda_hand_tcp", list(PANDA_LOCK), list(PANDA_LOCK.values()))
    b = panda()
    x = np.array([0.45, 0.05, 0.12])
    assert r.branch_names == b.branch_names == ("front_up", "front_down", "back_up", "back_down")
    q = r.ik(x, branch="front_up")
    np.testing.assert_allclose(q, b.ik(x, branch="front_up"), atol=1e-9)
    np.testing.assert_allclose(r.operational(q).B, b.operational(q).B, rtol=1e-12)


def test_puma560_matches_published_inertia_and_gravity() -> None:
    """The hand-built six-joint model reproduces the Robotics Toolbox values at q_n.

    Reference: ``p560.inertia(qn)`` and ``p560.gravload(qn)`` for
    ``qn = [0, π/4, π, 0, π/4, 0]``, as printed in P. Corke, *Robotics, Vision and
    Control* (Springer 2011), ch. 9 (model with motor inertias Jm G²), 4 digits.
    """
    import pinocchio as pin

    from lyapforce.plant.robots import _puma560_full_model

    m = _puma560_full_model()
    d = m.createData()
    qn = np.array([0.0, math.pi / 4, math.pi, 0.0, math.pi / 4, 0.0])
    M = pin.crba(m, d, qn)
    M = np.triu(M) + np.triu(M, 1).T
    M_ref = np.array(
        [
            [3.6594, -0.4044, 0.1006, -0.0025, 0.0, 0.0],
            [-0.4044, 4.4137, 0.3509, 0.0, 0.0024, 0.0],
            [0.1006, 0.3509, 0.9378, 0.0, 0.0015, 0.0],
            [-0.0025, 0.0, 0.0, 0.1925, 0.0, 0.0],
            [0.0, 0.0024, 0.0015, 0.0, 0.1713, 0.0],
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.1941],
        ]
    )
    np.testing.assert_allclose(M, M_ref, atol=6e-5)
    g = pin.computeGeneralizedGravity(m, d, qn)
    np.testing.assert_allclose(g, [0.0, 31.6399, 6.0351, 0.0, 0.0283, 0.0], atol=6e-5)


# --------------------------------------------------------------------------- derivatives
@pytest.mark.parametrize("name", NAMES, ids=NAMES)
def test_dB_dx_matches_central_differences(robots: dict[str, Robot], name: str, rng: np.random.Generator) -> None:
    r = robots[name]
    for _ in range(3):
        q = _random_q(r, rng)
        D = r.dB_dx(q)
        x = r.fk(q)
        scale = np.abs(D).max()
        for i in range(3):
            # independent route: through the inverse kinematics, B(x ± h e_i)
            xp, xm = x.copy(), x.copy()
            xp[i] += H
            xm[i] -= H
            qp = r.ik(xp, q_guess=q)
            qm = r.ik(xm, q_guess=q)
            fd = (_B(r, qp) - _B(r, qm)) / (2 * H)
            assert np.abs(fd - D[i]).max() <= tol.FINITE_DIFFERENCE_RTOL * scale, (name, i)


@pytest.mark.parametrize("name", NAMES, ids=NAMES)
def test_jacobian_dot_matches_central_differences(robots: dict[str, Robot], name: str, rng: np.random.Generator) -> None:
    r = robots[name]
    q = _random_q(r, rng)
    qd = rng.standard_normal(3)
    fd = (r.jacobian(q + H * qd) - r.jacobian(q - H * qd)) / (2 * H)
    Jd = r.jacobian_dot(q, qd)
    assert np.abs(fd - Jd).max() <= tol.FINITE_DIFFERENCE_RTOL * max(np.abs(Jd).max(), 1.0)


@pytest.mark.parametrize("name", NAMES, ids=NAMES)
def test_joint_space_christoffel_identity(robots: dict[str, Robot], name: str, rng: np.random.Generator) -> None:
    """Ḃ_Q = C_Q + C_Q^T (Christoffel form), i.e. Ḃ_Q − 2C_Q skew, eq. (4)."""
    r = robots[name]
    q = _random_q(r, rng)
    qd = rng.standard_normal(3)
    Md = (r.mass_matrix(q + H * qd) - r.mass_matrix(q - H * qd)) / (2 * H)
    C = r.coriolis_matrix(q, qd)
    assert np.abs(Md - C - C.T).max() <= tol.FINITE_DIFFERENCE_RTOL * max(np.abs(Md).max(), 1.0)


@pytest.mark.parametrize("name", NAMES, ids=NAMES)
def test_operational_skew_symmetry_eq5(robots: dict[str, Robot], name: str, rng: np.random.Generator) -> None:
    """S = Ḃ − 2C is skew-symmetric, eq. (5); Ḃ by a 4th-order difference along the motion."""
    r = robots[name]
    for _ in range(5):
        q = _random_q(r, rng)
        qd = rng.standard_normal(3)
        h = 1e-4
        Bd = (
            -_B(r, q + 2 * h * qd) + 8 * _B(r, q + h * qd) - 8 * _B(r, q - h * qd) + _B(r, q - 2 * h * qd)
        ) / (12 * h)
        S = Bd - 2 * r.operational(q, qd).C
        scale = max(np.abs(Bd).max(), 1.0)
        assert np.abs(S + S.T).max() <= tol.SKEW_SYMMETRY_ATOL * scale, name
        # and S itself is not trivially zero for the arms
        if name != "point":
            assert np.abs(S).max() > 1e-3


@pytest.mark.parametrize("name", NAMES, ids=NAMES)
def test_eq3b_coriolis_consistency(robots: dict[str, Robot], name: str, rng: np.random.Generator) -> None:
    """C ẋ = J^{-T} C_Q q̇ − B J̇ q̇ (3b), against an independent numpy evaluation."""
    r = robots[name]
    q = _random_q(r, rng)
    qd = rng.standard_normal(3)
    st = r.operational(q, qd)
    J = r.jacobian(q)
    Jit = np.linalg.inv(J).T
    BQ = r.mass_matrix(q)
    B_ref = Jit @ BQ @ np.linalg.inv(J)
    np.testing.assert_allclose(st.B, B_ref, rtol=1e-10, atol=1e-10)  # (3a)
    np.testing.assert_allclose(st.g, Jit @ r.gravity(q), rtol=1e-10, atol=1e-10)  # (3c)
    lhs = st.C @ (J @ qd)
    rhs = Jit @ r.coriolis_matrix(q, qd) @ qd - B_ref @ r.jacobian_dot(q, qd) @ qd
    np.testing.assert_allclose(lhs, rhs, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("name", NAMES, ids=NAMES)
def test_eq35_lagrangian_identity(robots: dict[str, Robot], name: str, rng: np.random.Generator) -> None:
    """(C − Ḃ) ẋ = −½ ∂(ẋ^T B ẋ)/∂x, eq. (35), with Ḃ = Σ_i ẋ_i ∂B/∂x_i from dB_dx."""
    r = robots[name]
    q = _random_q(r, rng)
    qd = rng.standard_normal(3)
    st = r.operational(q, qd)
    xd = st.J @ qd
    D = r.dB_dx(q)
    Bdot = np.einsum("i,ijk->jk", xd, D)
    lhs = (st.C - Bdot) @ xd
    rhs = -0.5 * np.einsum("j,ijk,k->i", xd, D, xd)
    assert np.abs(lhs - rhs).max() <= 1e-9 * max(np.abs(rhs).max(), 1.0)


@pytest.mark.parametrize("name", NAMES, ids=NAMES)
def test_operational_model_reproduces_joint_dynamics(robots: dict[str, Robot], name: str, rng: np.random.Generator) -> None:
    """With τ = J^T u (3d), the joint-space accelerations satisfy B ẍ + C ẋ + g = u, eq. (2)."""
    r = robots[name]
    q = _random_q(r, rng)
    qd = rng.standard_normal(3)
    u = 10 * rng.standard_normal(3)
    st = r.operational(q, qd)
    qdd = r.forward_dynamics(q, qd, r.joint_torque(q, u))
    # forward dynamics residual in joint space
    res_q = r.mass_matrix(q) @ qdd + r.coriolis_matrix(q, qd) @ qd + r.gravity(q) - r.joint_torque(q, u)
    assert np.abs(res_q).max() < 1e-9
    xdd = st.J @ qdd + r.jacobian_dot(q, qd) @ qd
    res = st.B @ xdd + st.C @ (st.J @ qd) + st.g - u
    assert np.abs(res).max() < 1e-8 * max(1.0, np.abs(u).max())


def test_point_model_closed_form(rng: np.random.Generator) -> None:
    p = PointRobot()
    x = rng.uniform(-0.5, 0.5, 3)
    b = p.masses + p.weights @ (x - p.center) ** 2
    np.testing.assert_allclose(p.operational(x).B, np.diag(b))
    D = p.dB_dx(x)
    for i in range(3):
        np.testing.assert_allclose(D[i], np.diag(2 * p.weights[:, i] * (x[i] - p.center[i])), atol=1e-14)
    assert np.array_equal(p.jacobian(x), np.eye(3))
    assert np.abs(D).max() > 0  # B depends on x, so Φ > 0


# --------------------------------------------------------------------------- inverse kinematics
REACHABLE = {"ur5": ARM_BRANCHES, "puma560": ("right_up", "right_down")}


@pytest.mark.parametrize("name", ["ur5", "puma560"], ids=["ur5", "puma560"])
def test_ik_branches_are_distinct_and_named_geometrically(robots: dict[str, Robot], name: str) -> None:
    """Each named branch is one pose, and its name agrees with the independent test from q.

    In front of the base the UR5 reaches all four branches; the Puma 560's waist limit
    (±160°) leaves only the right shoulder there.
    """
    r = robots[name]
    x = np.array([0.45, 0.0, 0.15])
    assert r.branch_names == ARM_BRANCHES
    sols = r.ik_solutions(x)
    assert tuple(sols) == REACHABLE[name]
    for b, q in sols.items():
        q2 = r.ik(x, branch=b)
        assert np.linalg.norm(r.fk(q2) - x) < 1e-9
        assert r.branch_of(q2) == b == geometric_branch(r, q2)
        assert np.all(q2 >= r.q_lower) and np.all(q2 <= r.q_upper)
        # one pose per branch: the two solutions place every joint alike (up to 2π)
        np.testing.assert_allclose(np.angle(np.exp(1j * (q2 - q))), 0.0, atol=1e-7)
    poses = np.array([r.fk(q) for q in sols.values()])
    np.testing.assert_allclose(poses, np.broadcast_to(x, poses.shape), atol=1e-9)
    angles = np.array(list(sols.values()))
    assert len({tuple(np.round(np.angle(np.exp(1j * a)), 3)) for a in angles}) == len(sols)


def test_branch_names_agree_between_builtin_and_urdf(rng: np.random.Generator) -> None:
    """The UR5 built-in and its URDF classify random configurations alike (issue: they did not)."""
    path = example_robot_data_dir() / "ur_description" / "urdf" / "ur5_robot.urdf"
    u, b = load_urdf(path, "tool0", UR5_LOCK), ur5()
    seen = set()
    for _ in range(200):
        q = rng.uniform(-math.pi, math.pi, 3)
        if b.sigma_min(q) < 5 * tol.SIGMA_MIN_J_THRESHOLD:
            continue
        name = b.branch_of(q)
        assert name == u.branch_of(q) == geometric_branch(b, q)
        seen.add(name)
    assert seen == set(ARM_BRANCHES)
    x = np.array([0.4, 0.05, 0.12])
    for name in ARM_BRANCHES:
        np.testing.assert_allclose(
            u.operational(u.ik(x, branch=name)).B, b.operational(b.ik(x, branch=name)).B, rtol=1e-9
        )


def test_branch_tests_change_sign_at_the_singularities(robots: dict[str, Robot]) -> None:
    """The elbow test vanishes at the stretched arm and the shoulder test on the offset cylinder.

    Both sides of each boundary are checked: the branch name flips across it.
    """
    r = robots["ur5"]
    from scipy.optimize import brentq

    # elbow: along q3 from a bent to the opposite bend the elbow test crosses 0 where σ_min → 0
    q1, q2 = -0.3, -0.8
    q3s = brentq(lambda t: r.branch_tests(np.array([q1, q2, t]))[1], -1.5, 1.5, xtol=1e-12)
    assert r.sigma_min(np.array([q1, q2, q3s])) < 1e-6
    below, above = r.branch_of(np.array([q1, q2, q3s - 1e-3])), r.branch_of(np.array([q1, q2, q3s + 1e-3]))
    assert {below, above} == {"left_up", "left_down"} or {below, above} == {"right_up", "right_down"}
    assert below.split("_")[0] == above.split("_")[0]
    # shoulder: lifting the arm over the waist axis, the point crosses the cylinder |r| = |o|
    # (zero horizontal reach in the arm plane), where the shoulder test vanishes and J is singular
    q3 = 1.2
    q2s = brentq(lambda t: r.branch_tests(np.array([q1, t, q3]))[0], -2.6, -1.0, xtol=1e-12)
    assert r.sigma_min(np.array([q1, q2s, q3])) < 1e-6
    p = r.fk(np.array([q1, q2s, q3]))
    geo = r._branch_geometry(np.array([q1, q2s, q3]))
    assert math.hypot(p[0], p[1]) == pytest.approx(abs(float((p - geo[3]) @ geo[1])), rel=1e-6)
    sides = {r.branch_of(np.array([q1, q2s + h, q3])).split("_")[0] for h in (-1e-3, 1e-3)}
    assert sides == {"left", "right"}


def test_ik_unreachable_and_bad_branch(robots: dict[str, Robot]) -> None:
    with pytest.raises(RobotModelError, match="unreachable"):
        robots["ur5"].ik([3.0, 0.0, 0.0])
    with pytest.raises(RobotModelError, match="front_down"):
        robots["panda"].ik([0.4, 0.0, 0.15], branch="front_down")  # joint 4 bends one way only
    with pytest.raises(RobotModelError, match="unknown inverse-kinematics branch 'sideways'"):
        robots["ur5"].ik([0.4, 0.0, 0.15], branch="sideways")
    with pytest.raises(RobotModelError, match=r"panda has no inverse-kinematics branch 'left_up'.*front_up"):
        robots["panda"].ik([0.4, 0.0, 0.15], branch="left_up")
    with pytest.raises(RobotModelError, match="'worst' is not one pose"):
        robots["ur5"].ik([0.4, 0.0, 0.15], branch=WORST_BRANCH)
    assert set(BRANCHES) >= {WORST_BRANCH, *ARM_BRANCHES}
    assert robots["point"].branch_names == ("single",)
    np.testing.assert_array_equal(robots["point"].ik([0.1, 0.2, 0.3], branch="single"), [0.1, 0.2, 0.3])


@pytest.mark.parametrize("old", ["elbow_up", "elbow_down", "any"], ids=["elbow_up", "elbow_down", "any"])
def test_legacy_branch_names_are_refused_naming_the_new_ones(robots: dict[str, Robot], old: str) -> None:
    """The old names did not fix the shoulder, so they cannot be mapped to one pose."""
    with pytest.raises(RobotModelError, match=rf"'{old}' no longer names one pose.*left_up, left_down"):
        robots["ur5"].ik([0.4, 0.0, 0.15], branch=old)
    with pytest.raises(SpecError, match=r"workspace.branch: .*worst"):
        from lyapforce.spec import Workspace

        Workspace(branch=old)


# --------------------------------------------------------------------------- errors
def test_unknown_frame_names_valid_ones() -> None:
    with pytest.raises(RobotModelError, match=r"unknown frame 'nope'.*tool0"):
        load_robot(RobotSpec(name="ur5", frame="nope"))


def test_urdf_errors() -> None:
    path = example_robot_data_dir() / "ur_description" / "urdf" / "ur5_robot.urdf"
    with pytest.raises(RobotModelError, match=r"unknown joint 'wrist_9'.*wrist_1_joint"):
        load_urdf(path, "tool0", ["wrist_9"])
    with pytest.raises(RobotModelError, match="lock joints until exactly three"):
        load_urdf(path, "tool0", ["wrist_1_joint"])
    with pytest.raises(RobotModelError, match="not found"):
        load_urdf("/nonexistent/robot.urdf", "tool0", [])
    with pytest.raises(RobotModelError, match="outside its limits"):
        load_urdf(path, "tool0", ["wrist_1_joint", "wrist_2_joint", "wrist_3_joint"], [0.0, 0.0, 99.0])
    # refused when the spec is made (so a problem file that validates is one that loads)
    with pytest.raises(SpecError, match="needs the name of its operational frame"):
        load_robot(RobotSpec(name="urdf", urdf=str(path)))
    with pytest.raises(SpecError, match="fixes its own locked joints"):
        load_robot(RobotSpec(name="panda", lock=("panda_joint1",)))


def test_payload_must_be_nonnegative() -> None:
    with pytest.raises(RobotModelError, match="payload"):
        ur5().with_payload(-1.0)
    with pytest.raises(SpecError, match="robot.payload"):
        RobotSpec(name="ur5", payload=-1.0)


def test_inertia_blows_up_near_elbow_singularity() -> None:
    """B(x) grows without bound as σ_min(J) → 0: why singular workspaces are refused."""
    from scipy.optimize import minimize_scalar

    r = ur5()
    res = minimize_scalar(
        lambda q3: r.sigma_min(np.array([0.0, -0.5, q3])),
        bounds=(-0.5, 0.5),
        method="bounded",
        options={"xatol": 1e-12},
    )
    q = np.array([0.0, -0.5, res.x])
    assert r.sigma_min(q) < 1e-4
    assert np.linalg.eigvalsh(r.operational(q).B)[-1] > 1e6  # kg, against ~30 kg at regular poses


@pytest.mark.parametrize("name", NAMES, ids=NAMES)
def test_robots_pickle_for_worker_processes(robots: dict[str, Robot], name: str) -> None:
    import pickle

    r = robots[name]
    r2 = pickle.loads(pickle.dumps(r.with_payload(0.5)))
    q = r.reference_q
    np.testing.assert_array_equal(r2.dB_dx(q), r.with_payload(0.5).dB_dx(q))
    assert r2.frame == r.frame and r2.joint_names == r.joint_names


# --------------------------------------------------------------------------- the one table
def test_the_catalogue_is_what_validation_the_factory_and_the_cli_read() -> None:
    """Every entry builds at its default frame, the factory's class matches the hand-named
    builders, and the spec and the CLI accept exactly the table's names (plus urdf)."""
    from lyapforce.cli.bounds import ROBOTS

    assert tuple(NAMES) == ROBOTS == tuple(e.name for e in BUILTIN_ROBOTS)
    assert len(set(NAMES)) == len(NAMES)
    by_hand = {"ur5": ur5, "panda": panda, "puma560": puma560, "point": PointRobot}
    for e in BUILTIN_ROBOTS:
        assert e.default_dof == 3 and 3 in e.dofs
        r = load_robot(RobotSpec(name=e.name))
        assert r.frame == e.frame and r.nq == 3
        if e.name in by_hand:
            ref = by_hand[e.name]()
            q = r.reference_q
            np.testing.assert_allclose(r.operational(q).B, ref.operational(q).B, rtol=1e-12)
        for bad in (4, 5, 7):
            with pytest.raises(SpecError, match="robot.dof"):
                RobotSpec(name=e.name, dof=bad)
        if 6 not in e.dofs:
            with pytest.raises(SpecError, match="robot.dof"):
                RobotSpec(name=e.name, dof=6)
    with pytest.raises(SpecError, match="robot.name"):
        RobotSpec(name="ur10")
    # the UR5's lock values come from its entry's count
    with pytest.raises(SpecError, match="robot.lock_values"):
        RobotSpec(name="ur5", lock=UR5_LOCK, lock_values=(0.0, 0.0))
    with pytest.raises(SpecError, match="robot.lock"):
        RobotSpec(name="ur5", lock=("wrist_1_joint",))
    with pytest.raises(SpecError, match="robot.lock"):
        RobotSpec(name="ur5", dof=6, lock=UR5_LOCK)
    with pytest.raises(RobotModelError, match="load_arm6"):
        load_robot(RobotSpec(name="ur5", dof=6))


def test_each_arm_reports_the_joints_its_builder_locked() -> None:
    """The docs' robot pages list ``robot.locked``: it must be what was locked, for every entry
    (no per-name table elsewhere), and follow the UR5's lock values and a URDF's lock."""
    for e in BUILTIN_ROBOTS:
        r = load_robot(RobotSpec(name=e.name))
        locked = getattr(r, "locked", {})
        if isinstance(r, PointRobot):
            assert locked == {}
            continue
        assert locked and not set(locked) & set(r.joint_names)
        assert r.model.nq == 3 and all(np.isfinite(v) for v in locked.values())
    assert load_robot(RobotSpec(name="puma560")).locked == {"joint4": 0.0, "joint5": 0.0, "joint6": 0.0}
    from lyapforce.plant.robots import PANDA_LOCK

    assert load_robot(RobotSpec(name="panda")).locked == dict(PANDA_LOCK)
    ur = load_robot(RobotSpec(name="ur5", lock=UR5_LOCK, lock_values=(0.1, -0.2, 0.3)))
    assert ur.locked == dict(zip(UR5_LOCK, (0.1, -0.2, 0.3), strict=True))
    assert ur.with_payload(1.0).locked == ur.locked
    path = example_robot_data_dir() / "ur_description" / "urdf" / "ur5_robot.urdf"
    assert load_urdf(path, "tool0", UR5_LOCK).locked == dict.fromkeys(UR5_LOCK, 0.0)




def test_catalogue_branches_are_the_models_own() -> None:
    """Each built-in's listed IK branches (what ``validate`` checks ``workspace.branch`` against)
    equal those of the model it builds, for every number of joints it offers."""
    from lyapforce.plant.operational import load_arm6
    from lyapforce.spec import OperationalCoordinates

    coords = OperationalCoordinates(reference_orientation=(math.pi, 0.0, 0.0), length_scale=0.1)
    for e in BUILTIN_ROBOTS:
        assert {d for d, _ in e.branches} == set(e.dofs)
        for dof in e.dofs:
            spec = RobotSpec(name=e.name, dof=dof)
            model = load_robot(spec) if dof == 3 else load_arm6(spec, coords)
            assert e.branch_names(dof) == tuple(model.branch_names), (e.name, dof)


@pytest.mark.parametrize("name, dof, good, bad", [
    ("ur5", 3, "left_down", "left_up_flip"), ("ur5", 6, "left_up_flip", "left_up"),
    ("panda", 3, "front_up", "left_up"), ("point", 3, "single", "front_up"),
])
def test_a_branch_the_robot_lacks_is_refused_at_validation(name: str, dof: int, good: str, bad: str) -> None:
    """Both sides: the robot's own branch is accepted, another model's is refused naming the field,
    the robot's branches and ``worst``."""
    from lyapforce.spec import problem_from_dict

    def doc(branch: str) -> dict:
        ws = {"lower": [0.35, -0.1, 0.1], "upper": [0.5, 0.1, 0.2], "branch": branch}
        if dof == 6:
            ws |= {"reference_orientation": [math.pi, 0.0, 0.0], "orientation_box": [[-0.1, 0.1]] * 3}
        return {"robot": {"name": name, "dof": dof}, "workspace": ws}

    assert problem_from_dict(doc(good)).workspace.branch == good
    assert problem_from_dict(doc("worst")).workspace.branch == "worst"
    with pytest.raises(SpecError, match="workspace.branch") as e:
        problem_from_dict(doc(bad))
    entry = next(x for x in BUILTIN_ROBOTS if x.name == name)
    assert all(b in str(e.value) for b in entry.branch_names(dof)) and "worst" in str(e.value)


@pytest.mark.parametrize("name", ["ur5", "panda", "puma560", "point"])
def test_mass_matrices_is_mass_matrix_row_by_row(name: str, rng: np.random.Generator) -> None:
    """The stacked B_Q (V(t) of a run) equals :meth:`mass_matrix` at each row, bit for bit, and
    is symmetric (crba fills one triangle)."""
    r = load_robot(RobotSpec(name=name))
    q = r.reference_q + 0.3 * rng.standard_normal((25, 3))
    M = r.mass_matrices(q)
    assert M.shape == (25, 3, 3)
    np.testing.assert_array_equal(M, np.stack([r.mass_matrix(qi) for qi in q]))
    np.testing.assert_array_equal(M, np.swapaxes(M, 1, 2))
