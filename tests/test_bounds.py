"""Tests of lyapforce.plant.bounds: λ_m, λ_M (37) and Φ (28) over a workspace."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from branch_check import geometric_branch

from lyapforce import tolerances as tol
from lyapforce.errors import SingularWorkspaceError, SpecError, UnreachableWorkspaceError
from lyapforce.plant.bounds import (
    GUARANTEED,
    SAMPLED,
    USER,
    BoundsResult,
    compute_bounds,
    phi_unit,
    plant_bounds_for,
    simulation_branch,
)
from lyapforce.plant.robots import ARM_BRANCHES, PointRobot, ur5
from lyapforce.spec import PlantBounds, Problem, RobotSpec, Workspace, default_problem, to_dict

# The numeric search must recover the point model's exact bounds to this relative error.
# λ_M and Φ sit at box corners (sampled exactly); λ_m may sit inside the box and is found
# by the bounded L-BFGS-B refinement, which converges far below this.
RECOVERY_RTOL = 1e-6

BOXES = {
    "default": Workspace((0.3, -0.1, 0.1), (0.5, 0.1, 0.2), e_max=0.05),
    # s outside the box: λ_m on a face, Φ at another corner
    "offset": Workspace((0.45, 0.05, -0.3), (0.9, 0.4, -0.1), e_max=0.02),
    # a flat box (zero thickness along z)
    "flat": Workspace((0.2, -0.2, 0.15), (0.6, 0.3, 0.15), e_max=0.1),
}


@pytest.fixture(scope="module")
def ur5_default() -> BoundsResult:
    return compute_bounds(ur5(), default_problem().workspace)


@pytest.mark.parametrize("box", list(BOXES), ids=list(BOXES))
def test_recovers_point_model_exact_bounds(box: str) -> None:
    ws = BOXES[box]
    robot = PointRobot()
    lm, lM, phi = robot.exact_bounds(ws)
    res = compute_bounds(robot, ws, samples=128)
    # The point model's bounds are its closed forms (exact); the search's own values, kept in
    # its one branch entry, must recover them.
    assert res.kind == GUARANTEED and (res.lambda_min, res.lambda_max, res.phi) == (lm, lM, phi)
    assert res.sigma_min_J is None  # J = I: dimensionless, never singular
    search = res.branches[0]
    assert search.lambda_min == pytest.approx(lm, rel=RECOVERY_RTOL)
    assert search.lambda_max == pytest.approx(lM, rel=RECOVERY_RTOL)
    assert search.phi == pytest.approx(phi, rel=RECOVERY_RTOL)
    assert phi > 0  # B depends on x
    pts = robot.exact_extreme_points(ws)
    np.testing.assert_allclose(res.lambda_min_at.x, pts["lambda_min"], atol=1e-4)
    np.testing.assert_allclose(res.lambda_max_at.x, pts["lambda_max"], atol=1e-9)


def test_point_exact_bounds_by_brute_force() -> None:
    """The closed form agrees with a dense grid evaluation (an independent route)."""
    robot = PointRobot()
    ws = BOXES["offset"]
    lm, lM, phi = robot.exact_bounds(ws)
    axes = [np.linspace(ws.lower[i], ws.upper[i], 21) for i in range(3)]
    X = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    b = robot.masses[None, :] + ((X - robot.center) ** 2) @ robot.weights.T
    grad = 2 * robot.weights[None, :, :] * (X - robot.center)[:, None, :]
    assert b.min() >= lm - 1e-12 and b.max() == pytest.approx(lM, rel=1e-12)
    assert ws.e_max * np.linalg.norm(grad, axis=2).max() == pytest.approx(phi, rel=1e-12)


def test_refinement_improves_interior_minimum() -> None:
    ws = BOXES["default"]
    robot = PointRobot()
    lm = robot.exact_bounds(ws)[0]
    # The search's own values (the point model's top level is its closed form).
    rough_res = compute_bounds(robot, ws, samples=32, refine=False)
    fine_res = compute_bounds(robot, ws, samples=32, refine=True)
    rough, fine = rough_res.branches[0], fine_res.branches[0]
    assert rough.lambda_min >= lm and fine.lambda_min >= lm - 1e-12
    assert abs(fine.lambda_min - lm) < abs(rough.lambda_min - lm)
    assert not rough_res.refined and fine_res.refined


def test_phi_unit_against_dense_directions(rng: np.random.Generator) -> None:
    A = rng.standard_normal((20, 3, 3, 3))
    D = A + np.transpose(A, (0, 1, 3, 2))
    phi, e = phi_unit(D)
    u = rng.standard_normal((4000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    dense = np.abs(np.linalg.eigvalsh(np.einsum("di,nijk->ndjk", u, D))).max(axis=(1, 2))
    # φ is a maximum: never below a dense sample, and attained at the returned e.
    assert np.all(phi >= dense * (1 - 1e-12))
    assert np.all(phi <= dense * (1 + 2e-2))  # dense sampling is within a few % of the max
    at_e = np.abs(np.linalg.eigvalsh(np.einsum("ni,nijk->njk", e, D))).max(axis=1)
    np.testing.assert_allclose(at_e, phi, rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(e, axis=1), 1.0, rtol=1e-12)


def test_safety_factor_scales_bounds() -> None:
    ws = BOXES["default"]
    robot = PointRobot()
    a = compute_bounds(robot, ws, samples=16)
    b = compute_bounds(robot, ws, samples=16, safety_factor=2.0)
    assert b.lambda_max == pytest.approx(2 * a.lambda_max)
    assert b.phi == pytest.approx(2 * a.phi)
    assert b.lambda_min == pytest.approx(a.lambda_min / 2)
    assert b.lambda_max_at.value == pytest.approx(a.lambda_max)  # locations carry raw values
    assert b.safety_factor == 2.0


def test_ur5_default_workspace(ur5_default: BoundsResult) -> None:
    r = ur5_default
    assert r.kind == SAMPLED and r.robot == "ur5"
    assert r.workspace.branch == "worst"
    assert 0 < r.lambda_min < r.lambda_max and r.phi > 0
    assert r.sigma_min_J >= tol.SIGMA_MIN_J_THRESHOLD
    robot = ur5()
    # each reported extreme (top level and per branch) is reproduced at its configuration,
    # which lies on the branch it names by the independent geometric test
    for b in (r, *r.branches):
        for ext, which in ((b.lambda_min_at, 0), (b.lambda_max_at, -1)):
            q = np.array(ext.q)
            np.testing.assert_allclose(robot.fk(q), ext.x, atol=1e-9)
            assert np.linalg.eigvalsh(robot.operational(q).B)[which] == pytest.approx(ext.value, rel=1e-9)
        for ext in (b.lambda_min_at, b.lambda_max_at, b.phi_at, b.sigma_min_J_at):
            assert geometric_branch(robot, ext.q) == ext.branch
            assert b is r or ext.branch == b.name
        q = np.array(b.phi_at.q)
        M = np.einsum("i,ijk->jk", b.phi_at.direction, robot.dB_dx(q))
        assert r.workspace.e_max * np.abs(np.linalg.eigvalsh(M)).max() == pytest.approx(b.phi, rel=1e-9)


def test_worst_case_dominates_every_branch(ur5_default: BoundsResult) -> None:
    """``worst`` = min λ_m, max λ_M and Φ, min σ_min(J) over the four UR5 branches, each
    entry equal to a search on that branch alone; the top level names its branch."""
    r = ur5_default
    assert tuple(b.name for b in r.branches) == ARM_BRANCHES and r.unreachable_branches == ()
    robot = ur5()
    for b in r.branches:
        one = compute_bounds(robot, replace(r.workspace, branch=b.name))
        assert one.branches == (b,)
        assert (one.lambda_min, one.lambda_max, one.phi, one.sigma_min_J) == (
            b.lambda_min, b.lambda_max, b.phi, b.sigma_min_J)
        assert r.lambda_min <= b.lambda_min and r.lambda_max >= b.lambda_max
        assert r.phi >= b.phi and r.sigma_min_J <= b.sigma_min_J
    by = {b.name: b for b in r.branches}
    assert r.lambda_min == by[r.lambda_min_at.branch].lambda_min
    assert r.lambda_max == by[r.lambda_max_at.branch].lambda_max
    assert r.phi == by[r.phi_at.branch].phi
    assert r.sigma_min_J == by[r.sigma_min_J_at.branch].sigma_min_J
    # the branches really differ: a single-branch bound would miss the worst λ_M by > 5 %
    assert min(b.lambda_max for b in r.branches) < 0.95 * r.lambda_max
    assert "per branch" in r.summary() and "branch right_down" in r.summary()


def test_ur5_estimate_dominates_fresh_samples(ur5_default: BoundsResult, rng: np.random.Generator) -> None:
    """No independent random point of the box exceeds the sampled estimate (beyond 1%)."""
    robot = ur5()
    ws = ur5_default.workspace
    lo, hi = np.array(ws.lower), np.array(ws.upper)
    for b in ur5_default.branches:
        q = None
        for x in lo + (hi - lo) * rng.random((20, 3)):
            q = robot.ik(x, branch=b.name, q_guess=q)
            lam = np.linalg.eigvalsh(robot.operational(q).B)
            assert lam[0] >= b.lambda_min * (1 - 1e-2)
            assert lam[-1] <= b.lambda_max * (1 + 1e-2)
            phi = ws.e_max * phi_unit(robot.dB_dx(q))[0][0]
            assert phi <= b.phi * (1 + 1e-2)


def test_reproducible_with_seed() -> None:
    ws = BOXES["default"]
    a = compute_bounds(PointRobot(), ws, samples=64, seed=3)
    b = compute_bounds(PointRobot(), ws, samples=64, seed=3)
    assert a == b


def test_result_is_json_and_plant_bounds(ur5_default: BoundsResult) -> None:
    d = to_dict(ur5_default)
    text = json.dumps(d, allow_nan=False)
    for key in ("lambda_min", "lambda_max", "phi", "sigma_min_J", "kind", "lambda_max_at", "phi_at", "branches"):
        assert key in d
    assert "q" in d["lambda_max_at"] and len(d["phi_at"]["direction"]) == 3
    assert d["lambda_max_at"]["branch"] in ARM_BRANCHES
    assert [b["name"] for b in d["branches"]] == list(ARM_BRANCHES)
    for b in d["branches"]:
        for key in ("lambda_min", "lambda_max", "phi", "sigma_min_J"):
            assert b[f"{key}_at"]["branch"] == b["name"] and len(b[f"{key}_at"]["x"]) == 3
    assert json.loads(text)["kind"] == SAMPLED
    pb = ur5_default.to_plant_bounds()
    assert isinstance(pb, PlantBounds)
    assert pb.lambda_max == ur5_default.lambda_max and pb.phi == ur5_default.phi
    assert pb.source == "sampled estimate (ur5)"


# --------------------------------------------------------------------------- plant_bounds_for
def test_plant_bounds_for_wraps_user_bounds() -> None:
    p = Problem(bounds=PlantBounds(lambda_max=12.0, phi=3.0, lambda_min=2.0))
    r = plant_bounds_for(p)
    assert r.kind == USER and r.lambda_max == 12.0 and r.phi == 3.0 and r.lambda_min == 2.0
    assert r.to_plant_bounds() == PlantBounds(lambda_max=12.0, phi=3.0, lambda_min=2.0, source=USER)


def test_plant_bounds_for_robot_problem_uses_payload() -> None:
    ws = BOXES["default"]
    p = Problem(robot=RobotSpec(name="point", payload=1.0), workspace=ws)
    r = plant_bounds_for(p, show_progress=False)
    lm, lM, phi = PointRobot().with_payload(1.0).exact_bounds(ws)
    assert r.lambda_max == pytest.approx(lM, rel=RECOVERY_RTOL)
    assert r.lambda_min == pytest.approx(lm, rel=RECOVERY_RTOL)
    assert r.robot == "point+1kg"
    assert r.kind is GUARANTEED  # the point model's bounds are exact closed forms
    assert r.branches[0].lambda_max == pytest.approx(lM, rel=RECOVERY_RTOL)  # the search agrees


# --------------------------------------------------------------------------- errors
def test_singular_workspace_is_refused_naming_the_point() -> None:
    robot = ur5()
    # 0.01 % short of the elbow singularity (σ_min ≈ 0.005 m/rad)
    qs = np.array([0.0, -0.5, -0.2367739965])
    x = 0.9999 * robot.fk(qs) + 1e-4 * np.array([0.0, 0.11, 0.09])
    with pytest.raises(SingularWorkspaceError, match=r"σ_min\(J\) = .* < threshold 0\.02 at x = \(0\.727"):
        compute_bounds(robot, Workspace(tuple(x), tuple(x)), samples=0)


def test_unreachable_workspace_is_refused() -> None:
    with pytest.raises(UnreachableWorkspaceError, match=r"no inverse-kinematics branch of ur5 .*reaches"):
        compute_bounds(ur5(), Workspace((1.0, 0.0, 0.0), (1.1, 0.1, 0.1)), samples=8)
    with pytest.raises(
        UnreachableWorkspaceError, match=r"of the box \[1.0, 0.0, 0.0\] .. \[1.1, 0.1, 0.1\] m .*'right_up' branch"
    ):
        compute_bounds(ur5(), Workspace((1.0, 0.0, 0.0), (1.1, 0.1, 0.1), branch="right_up"), samples=8)


def test_worst_leaves_out_branches_that_miss_part_of_the_box() -> None:
    """The Puma 560's waist limit lets only one branch cover its suggested box; a branch
    that reaches part of it is not bounded, and named alone it is refused."""
    from lyapforce.plant.robots import SUGGESTED_WORKSPACES, puma560

    robot = puma560()
    ws = Workspace(*SUGGESTED_WORKSPACES["puma560"])
    res = compute_bounds(robot, ws, samples=16, refine=False)
    assert [b.name for b in res.branches] == ["right_up"]
    assert res.unreachable_branches == ("left_up", "left_down", "right_down")
    assert res.lambda_max == res.branches[0].lambda_max
    assert "left out" in res.summary()
    assert robot.ik(ws.upper, branch="right_down") is not None  # reachable at part of the box
    with pytest.raises(UnreachableWorkspaceError, match="'right_down' branch"):
        compute_bounds(robot, replace(ws, branch="right_down"), samples=16, refine=False)


def test_named_branch_the_robot_lacks_is_refused() -> None:
    from lyapforce.errors import RobotModelError

    with pytest.raises(RobotModelError, match="the point model|point has no inverse-kinematics branch 'left_up'"):
        compute_bounds(PointRobot(), replace(BOXES["default"], branch="left_up"), samples=4)
    res = compute_bounds(PointRobot(), replace(BOXES["default"], branch="single"), samples=4)
    assert [b.name for b in res.branches] == ["single"] and res.lambda_max_at.branch == "single"


def test_simulation_branch_is_the_worst_lambda_max_branch(ur5_default: BoundsResult) -> None:
    p = default_problem()
    assert p.workspace.branch == "worst"
    assert simulation_branch(p, ur5()) == ur5_default.lambda_max_at.branch
    named = replace(p, workspace=replace(p.workspace, branch="left_down"))
    assert simulation_branch(named, ur5()) == "left_down"
    assert simulation_branch(p, PointRobot()) == "single"


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"samples": -1}, "samples"), ({"safety_factor": 0.5}, "safety_factor"), ({"samples": 2.5}, "samples")],
    ids=["negative-samples", "safety-below-one", "float-samples"],
)
def test_bad_arguments(kwargs: dict, match: str) -> None:
    with pytest.raises(SpecError, match=match):
        compute_bounds(PointRobot(), BOXES["default"], **kwargs)


@pytest.mark.parametrize("e_max", [0.0, -0.1], ids=["zero", "negative"])
def test_nonpositive_e_max_is_refused(e_max: float) -> None:
    with pytest.raises(SpecError, match="workspace.e_max"):
        Workspace((0.3, -0.1, 0.1), (0.5, 0.1, 0.2), e_max=e_max)


def test_inverted_box_is_refused() -> None:
    with pytest.raises(SpecError, match="inverted box along x"):
        Workspace((0.5, -0.1, 0.1), (0.3, 0.1, 0.2))


def test_default_problem_bounds_come_from_the_ur5() -> None:
    """What ``tune`` calls: the default problem has a robot and a workspace, no raw bounds."""
    p = default_problem()
    assert p.bounds is None and p.robot is not None and p.robot.name == "ur5"
    r = plant_bounds_for(p, show_progress=False)
    assert r.kind == SAMPLED and r.robot == "ur5"
    pb = r.to_plant_bounds()
    assert pb.lambda_min is not None and 0 < pb.lambda_min < pb.lambda_max and pb.phi > 0


def test_large_box_stays_on_the_named_branch() -> None:
    robot = ur5()
    res = compute_bounds(robot, Workspace((0.3, -0.4, -0.2), (0.6, 0.4, 0.3), branch="left_up"), samples=128)
    for ext in (res.lambda_min_at, res.lambda_max_at, res.phi_at, res.sigma_min_J_at):
        q = np.array(ext.q)
        assert ext.branch == "left_up" == geometric_branch(robot, q)
        np.testing.assert_allclose(robot.fk(q), ext.x, atol=1e-9)


def test_progress_bar_on_does_not_change_the_result() -> None:
    ws = BOXES["default"]
    a = compute_bounds(PointRobot(), ws, samples=16, show_progress=True)
    b = compute_bounds(PointRobot(), ws, samples=16, show_progress=False)
    assert a == b


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ur5", "panda", "puma560"], ids=["ur5", "panda", "puma560"])
def test_estimate_is_stable_under_denser_sampling(name: str) -> None:
    """The default search agrees with one on 4× more points (another seed) to 1e-6."""
    from lyapforce.plant.robots import SUGGESTED_WORKSPACES, load_robot

    robot = load_robot(RobotSpec(name=name))
    ws = Workspace(*SUGGESTED_WORKSPACES[name]) if name in SUGGESTED_WORKSPACES else default_problem().workspace
    a = compute_bounds(robot, ws)
    b = compute_bounds(robot, ws, samples=2048, seed=1)
    for key in ("lambda_min", "lambda_max", "phi", "sigma_min_J"):
        assert getattr(a, key) == pytest.approx(getattr(b, key), rel=1e-6), key


def test_branches_side_by_side_give_the_serial_result(monkeypatch: pytest.MonkeyPatch) -> None:
    """The branches of ``worst`` run in forked processes (lyapforce.runtime.forkmap) when there is
    more than one CPU; the result is the one of the branches run one after another, exactly."""
    import lyapforce.plant.bounds as bounds_mod

    ws = replace(default_problem().workspace, lower=(0.35, -0.05, 0.1), upper=(0.45, 0.05, 0.15))
    monkeypatch.setattr(bounds_mod, "fork_workers", lambda items, workers=None: 2)
    forked = compute_bounds(ur5(), ws, samples=16)
    monkeypatch.setattr(bounds_mod, "fork_workers", lambda items, workers=None: 1)
    serial = compute_bounds(ur5(), ws, samples=16)
    assert len(serial.branches) == 4
    assert forked == serial


# A SCARA-like arm (waist, parallel elbow, vertical quill): its two IK solutions are not
# shoulder × elbow; the second link's centre of mass is off its axis, so they differ in B.
_SCARA_URDF = """<?xml version="1.0"?>
<robot name="scara">
  <link name="base"><inertial><origin xyz="0 0 0"/><mass value="5"/>
    <inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="arm1"><inertial><origin xyz="0.2 0 0"/><mass value="4"/>
    <inertia ixx="0.01" iyy="0.06" izz="0.06" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="arm2"><inertial><origin xyz="0.15 0.08 0"/><mass value="2.5"/>
    <inertia ixx="0.005" iyy="0.03" izz="0.03" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="quill"><inertial><origin xyz="0 0 0"/><mass value="1"/>
    <inertia ixx="0.002" iyy="0.002" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tool"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm1"/><origin xyz="0 0 0.4"/>
    <axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <joint name="j2" type="revolute"><parent link="arm1"/><child link="arm2"/><origin xyz="0.4 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-2.6" upper="2.6" effort="100" velocity="3"/></joint>
  <joint name="j3" type="prismatic"><parent link="arm2"/><child link="quill"/><origin xyz="0.3 0 0"/>
    <axis xyz="0 0 -1"/><limit lower="0" upper="0.3" effort="100" velocity="1"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="quill"/><child link="tool"/>
    <origin xyz="0 0 -0.05"/></joint>
</robot>
"""


def test_other_branch_structure_is_named_by_joint_signs_and_worst_dominates(tmp_path):
    """An arm that is not shoulder × elbow: its IK solutions are enumerated and named by the sign
    of the joint that separates them (the elbow q2 here), and ``worst`` bounds both."""
    from lyapforce.plant.robots import load_urdf

    path = tmp_path / "scara.urdf"
    path.write_text(_SCARA_URDF, encoding="utf-8")
    robot = load_urdf(path, "tool")
    assert robot.branch_names == ("q2+", "q2-")
    centre = np.array([0.45, 0.2, 0.25])
    sols = robot.ik_solutions(centre)
    assert set(sols) == {"q2+", "q2-"}
    for name, q in sols.items():
        assert np.linalg.norm(robot.fk(q) - centre) < 1e-8
        assert bool(q[1] > 0) is (name == "q2+")  # the name is the sign of the joint
        assert np.allclose(robot.ik(centre, branch=name), q, atol=1e-6)
    ws = Workspace((0.42, 0.17, 0.2), (0.48, 0.23, 0.3), 0.01, "worst")
    r = compute_bounds(robot, ws, show_progress=False)
    assert [b.name for b in r.branches] == ["q2+", "q2-"] and r.unreachable_branches == ()
    lM = [b.lambda_max for b in r.branches]
    assert abs(lM[0] - lM[1]) > 1e-3 * max(lM)  # two different poses, not one counted twice
    assert r.lambda_min == min(b.lambda_min for b in r.branches)
    assert r.lambda_max == max(lM) and r.phi == max(b.phi for b in r.branches)
    assert r.sigma_min_J == min(b.sigma_min_J for b in r.branches)
    for at in (r.lambda_min_at, r.lambda_max_at, r.phi_at, r.sigma_min_J_at):
        # the branch of each extreme, from the joint angles it reports
        assert at.branch == ("q2+" if at.q[1] > 0 else "q2-")
        assert np.linalg.norm(robot.fk(np.asarray(at.q)) - np.asarray(at.x)) < 1e-8
    for b in r.branches:  # the worst case dominates each branch, whose extremes lie on it
        assert b.lambda_max <= r.lambda_max and b.lambda_min >= r.lambda_min and b.phi <= r.phi
        assert {robot.branch_of(np.asarray(at.q)) for at in (b.lambda_min_at, b.lambda_max_at)} == {b.name}
