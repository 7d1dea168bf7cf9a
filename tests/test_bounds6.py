"""Tests of the 6-DOF sampled bounds (lyapforce.plant.bounds.compute_pose_bounds) and of
``lyapforce bounds --dof 6``, against an independent computation written here: an IK
continuation by Newton on finite-difference Jacobians of x = h(q), B from those Jacobians and
Pinocchio's joint-space inertia, and ∂B/∂x by central differences of that B."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pinocchio as pin
import pytest
from typer.testing import CliRunner

from lyapforce.cli import app
from lyapforce.plant.bounds import compute_pose_bounds, phi_unit
from lyapforce.plant.operational import Arm6, ur5_arm6
from lyapforce.spec import ARM6_BRANCHES, OperationalCoordinates, PoseBox, Workspace

runner = CliRunner()
DOWN = OperationalCoordinates((math.pi, 0.0, 0.0), 0.1)
POS_LO, POS_HI = (0.38, -0.05, 0.12), (0.46, 0.05, 0.18)
PHI_LO, PHI_HI = (-0.05, -0.05, -0.05), (0.05, 0.05, 0.05)
E_MAX = 0.02
H = 1e-6


@pytest.fixture(scope="module")
def arm() -> Arm6:
    return ur5_arm6(coordinates=DOWN)


# --------------------------------------------------------------------------- the test's own model
def _x_of_q(arm: Arm6, q: np.ndarray) -> np.ndarray:
    """x = (p, L·log(R R₀ᵀ)) from Pinocchio's forward kinematics (not the module's coords)."""
    model, data = arm.model, arm.model.createData()
    pin.forwardKinematics(model, data, q)
    M = pin.updateFramePlacement(model, data, model.getFrameId(arm.frame))
    R0 = pin.exp3(np.array(DOWN.reference_orientation))
    return np.concatenate([M.translation, DOWN.length_scale * pin.log3(M.rotation @ R0.T)])


def _jac_fd(arm: Arm6, q: np.ndarray) -> np.ndarray:
    cols = []
    for k in range(6):
        e = np.zeros(6)
        e[k] = H
        cols.append((_x_of_q(arm, q + e) - _x_of_q(arm, q - e)) / (2 * H))
    return np.array(cols).T


def _own_ik(arm: Arm6, x: np.ndarray, q0: np.ndarray) -> np.ndarray:
    q = q0.copy()
    for _ in range(50):
        r = x - _x_of_q(arm, q)
        if np.linalg.norm(r) < 1e-12:
            return q
        q = q + np.linalg.solve(_jac_fd(arm, q), r)
    raise AssertionError(f"own IK did not converge at {x}")


def _own_B(arm: Arm6, q: np.ndarray) -> np.ndarray:
    Jx = _jac_fd(arm, q)
    M = pin.crba(arm.model, arm.model.createData(), q)
    M = np.triu(M) + np.triu(M, 1).T
    Ji = np.linalg.inv(Jx)
    return Ji.T @ M @ Ji


def _own_phi(arm: Arm6, x: np.ndarray, q: np.ndarray, rng: np.random.Generator) -> float:
    """max_{‖e‖=1} ‖Σ e_i ∂B/∂x_i‖ with ∂B/∂x_i by differences of _own_B along _own_IK, the
    maximum by 4000 random directions and a projected ascent from the best 5."""
    h = 1e-4
    D = []
    for i in range(6):
        e = np.zeros(6)
        e[i] = h
        D.append((_own_B(arm, _own_ik(arm, x + e, q)) - _own_B(arm, _own_ik(arm, x - e, q))) / (2 * h))
    D = np.array(D)

    def val(e: np.ndarray) -> float:
        return float(np.abs(np.linalg.eigvalsh(np.einsum("i,ijk->jk", e / np.linalg.norm(e), D))).max())

    E = rng.standard_normal((4000, 6))
    vals = np.array([val(e) for e in E])
    best = 0.0
    from scipy.optimize import minimize

    for e0 in E[np.argsort(-vals)[:5]]:
        res = minimize(lambda e: -val(e), e0, method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-12, "maxiter": 4000})
        best = max(best, -float(res.fun))
    return best


def _box(branch: str) -> PoseBox:
    return PoseBox(Workspace(POS_LO, POS_HI, e_max=E_MAX, branch=branch), PHI_LO, PHI_HI, DOWN)


@pytest.mark.parametrize("branch", ["left_up_noflip", "right_down_flip"])
def test_bounds_on_two_branches_agree_with_an_independent_computation(arm: Arm6, branch: str) -> None:
    """On each branch: (i) at the reported extremes, the test's own IK and B give the same
    λ_m, λ_M (rtol 1e-7) and its own Φ (differences of B, its own direction search) agrees to
    1e-3; (ii) at 40 random poses of the box and every corner the test's λ_min(B) is not below
    λ_m, λ_max(B) not above λ_M (rtol 1e-9)."""
    res = compute_pose_bounds(arm, _box(branch), samples=64, show_progress=False)
    assert [b.name for b in res.branches] == [branch]
    rng = np.random.default_rng(7)
    for at, which in ((res.lambda_min_at, 0), (res.lambda_max_at, -1)):
        q = _own_ik(arm, np.array(at.x), np.array(at.q))
        assert arm.branch_of(q) == branch
        lam = np.linalg.eigvalsh(_own_B(arm, q))[which]
        assert lam == pytest.approx(at.value, rel=1e-7)
    q = _own_ik(arm, np.array(res.phi_at.x), np.array(res.phi_at.q))
    own = E_MAX * _own_phi(arm, np.array(res.phi_at.x), q, rng)
    assert own == pytest.approx(res.phi, rel=1e-3)
    # the continuation: from the branch's solution at the centre, outwards to each test pose
    lo = np.array(res.coordinates["x_lower"])
    hi = np.array(res.coordinates["x_upper"])
    centre = 0.5 * (lo + hi)
    q_c = arm.ik(centre, branch=branch)
    corners = [lo + (hi - lo) * np.array(c) for c in np.ndindex(*(2,) * 6)]
    poses = corners + [lo + (hi - lo) * rng.random(6) for _ in range(40)]
    for x in poses:
        q = q_c
        for t in (0.5, 1.0):  # two continuation steps from the centre
            q = _own_ik(arm, centre + t * (x - centre), q)
        assert arm.branch_of(q) == branch
        lam = np.linalg.eigvalsh(_own_B(arm, q))
        assert lam[0] >= res.lambda_min * (1 - 1e-9)
        assert lam[-1] <= res.lambda_max * (1 + 1e-9)


def test_worst_covers_every_branch_and_is_their_worst_case(arm: Arm6) -> None:
    res = compute_pose_bounds(arm, _box("worst"), samples=16, refine=False, show_progress=False)
    assert tuple(b.name for b in res.branches) == ARM6_BRANCHES
    assert res.lambda_max == max(b.lambda_max for b in res.branches)
    assert res.lambda_min == min(b.lambda_min for b in res.branches)
    assert res.phi == max(b.phi for b in res.branches)
    assert res.sigma_min_J == min(b.sigma_min_J for b in res.branches)
    assert res.coordinates is not None and res.coordinates["length_scale"] == 0.1
    # the per-branch table's columns line up under their headings with the longest branch name
    lines = res.summary().splitlines()
    head = next(i for i, ln in enumerate(lines) if "per branch:" in ln)
    col = lines[head].index("λ_m (kg)")
    for ln, b in zip(lines[head + 1:head + 9], res.branches, strict=True):
        assert ln.split()[0] == b.name and ln.index(f"{b.lambda_min:.6g}") == col, ln
    # λ_m is set by the rotational block's spin inertia over L²: quadrupling L² divides it
    res2 = compute_pose_bounds(arm, dataclasses.replace(
        _box("left_up_noflip"), coordinates=OperationalCoordinates(DOWN.reference_orientation, 0.2),
        orientation_lower=PHI_LO, orientation_upper=PHI_HI), samples=16, refine=False, show_progress=False)
    assert res2.lambda_min < res.branches[0].lambda_min


def test_phi_unit_in_six_dimensions_matches_a_dense_direction_search() -> None:
    """φ of phi_unit on random symmetric 6×6×6 stacks is the maximum of a dense random search
    (no direction does better by more than 1e-9) and attained by its returned direction."""
    rng = np.random.default_rng(11)
    for _ in range(5):
        A = rng.standard_normal((6, 6, 6))
        D = 0.5 * (A + np.transpose(A, (0, 2, 1)))
        phi, e = phi_unit(D)
        E = rng.standard_normal((20000, 6))
        E /= np.linalg.norm(E, axis=1, keepdims=True)
        dense = np.abs(np.linalg.eigvalsh(np.einsum("ni,ijk->njk", E, D))).max()
        assert phi[0] >= dense - 1e-9
        assert np.abs(np.linalg.eigvalsh(np.einsum("i,ijk->jk", e[0], D))).max() == pytest.approx(phi[0], rel=1e-12)


# --------------------------------------------------------------------------- CLI
ARGS = ["bounds", "--robot", "ur5", "--dof", "6", "--workspace", "0.38:0.46,-0.05:0.05,0.12:0.18",
        "--reference-orientation", "3.141592653589793,0,0", "--orientation-box", "-0.05:0.05,-0.05:0.05,-0.05:0.05",
        "--length-scale", "0.1", "--e-max", "0.02", "--samples", "8", "--no-refine"]


def test_cli_dof6_json_has_todays_keys_and_the_coordinates() -> None:
    r = runner.invoke(app, [*ARGS, "--branch", "left_up_noflip", "--json"])
    assert r.exit_code == 0, r.stderr
    d = json.loads(r.stdout)
    for key in ("lambda_min", "lambda_max", "phi", "sigma_min_J", "branches", "coordinates"):
        assert key in d
    c = d["coordinates"]
    assert c["length_scale"] == 0.1 and c["reference_orientation"] == [math.pi, 0.0, 0.0]
    np.testing.assert_allclose(c["reference_rotation_matrix"], np.diag([1.0, -1.0, -1.0]), atol=1e-12)
    assert "R = exp([φ]×) R₀" in c["convention"] and c["orientation_box"]["lower"] == [-0.05] * 3
    assert len(d["lambda_max_at"]["x"]) == 6 and len(d["lambda_max_at"]["q"]) == 6
    assert d["lambda_min"] > 0 and d["lambda_max"] >= d["lambda_min"] and d["phi"] > 0


@pytest.mark.parametrize(("extra", "flag"), [
    (["--orientation-box", "-2.3:0,0:2.3,0:0"], "--orientation-box"),
    (["--length-scale", "0"], "--length-scale"),
    (["--length-scale", "-1"], "--length-scale"),
    (["--orientation-box", "0.1:-0.1,0:0,0:0"], "--orientation-box"),
    (["--reference-orientation", "1,2"], "--reference-orientation"),
    (["--dof", "5"], "--dof"),
    (["--robot", "point"], "--dof"),
], ids=["reaches-pi", "L-zero", "L-negative", "inverted", "r0-two", "dof-5", "point-6"])
def test_cli_dof6_bad_input_names_the_flag_and_exits_2(extra: list[str], flag: str) -> None:
    r = runner.invoke(app, [*ARGS, *extra])
    assert r.exit_code == 2, r.output
    assert r.stderr.startswith(f"error: {flag}") or f"{flag}:" in r.stderr, r.stderr
    assert "Traceback" not in r.output


@pytest.mark.parametrize(("box", "words"), [
    ("0.05:-0.05,-0.05:0.05,-0.05:0.05", "inverted φ₁ interval '0.05:-0.05': MIN > MAX"),
    ("-0.05:0.05,0.05:-0.05,-0.05:0.05", "inverted φ₂ interval '0.05:-0.05'"),
    ("-0.05:0.05,-0.05:0.05,a:0.05", "'a' in the φ₃ interval is not a number"),
    ("-0.05:0.05,-0.05:0.05", "expected three intervals A0:A1,B0:B1,C0:C1 (rad), got 2"),
])
def test_cli_orientation_box_errors_name_the_phi_component(box: str, words: str) -> None:
    r = runner.invoke(app, [*ARGS[:ARGS.index("--orientation-box")], f"--orientation-box={box}",
                            *ARGS[ARGS.index("--orientation-box") + 2:]])
    assert r.exit_code == 2, r.output
    assert r.stderr.startswith(f"error: --orientation-box: {words}"), r.stderr
    assert " x interval" not in r.stderr and "(metres)" not in r.stderr


def test_cli_position_box_errors_keep_x_y_z() -> None:
    args = list(ARGS)
    args[args.index("--workspace") + 1] = "0.46:0.38,-0.05:0.05,0.12:0.18"
    r = runner.invoke(app, args)
    assert r.exit_code == 2 and r.stderr.startswith("error: --workspace: inverted x interval '0.46:0.38'"), r.stderr


def test_cli_reference_orientation_in_degrees_is_refused() -> None:
    args = list(ARGS)
    args[args.index("--reference-orientation") + 1] = "180,0,0"
    r = runner.invoke(app, args)
    assert r.exit_code == 2, r.output
    assert r.stderr.startswith("error: --reference-orientation: (180, 0, 0) has norm 180, "), r.stderr
    assert "rotation vector in radians, of norm ≤ π" in r.stderr and "did you give degrees?" in r.stderr
    doc = json.loads(runner.invoke(app, [*args, "--json"]).stdout)
    assert doc["error"]["field"] == "--reference-orientation" and doc["exit_code"] == 2


def test_cli_dof6_a_box_one_branch_cannot_cover_is_refused() -> None:
    """A position box reaching 1.2 m from the base (beyond the UR5's 0.85 m reach) on a named
    branch: exit 2 naming the pose and the branch."""
    args = list(ARGS)
    args[args.index("--workspace") + 1] = "0.38:1.2,-0.05:0.05,0.12:0.18"
    r = runner.invoke(app, [*args, "--branch", "left_up_noflip"])
    assert r.exit_code == 2, r.output
    assert "left_up_noflip" in r.stderr and "p = " in r.stderr and "not reachable" in r.stderr


def test_cli_orientation_flags_without_dof6_are_refused() -> None:
    r = runner.invoke(app, ["bounds", "--robot", "ur5", "--orientation-box", "0:0,0:0,0:0"])
    assert r.exit_code == 2 and "--dof 6" in r.stderr
