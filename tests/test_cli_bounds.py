"""Tests of ``lyapforce bounds`` (the CLI layer over lyapforce.plant.bounds)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from branch_check import geometric_branch
from typer.testing import CliRunner

from lyapforce.cli import app
from lyapforce.cli.bounds import parse_workspace
from lyapforce.errors import SpecError
from lyapforce.plant.robots import (
    ARM_BRANCHES,
    SUGGESTED_WORKSPACES,
    PointRobot,
    example_robot_data_dir,
    ur5,
)
from lyapforce.spec import Workspace, default_problem

runner = CliRunner()
UR5_URDF = str(example_robot_data_dir() / "ur_description" / "urdf" / "ur5_robot.urdf")


def _run(*args: str) -> tuple[int, str, str]:
    res = runner.invoke(app, ["bounds", *args])
    return res.exit_code, res.stdout, res.stderr


def _box(name: str) -> str:
    lo, hi = SUGGESTED_WORKSPACES[name]
    return ",".join(f"{a}:{b}" for a, b in zip(lo, hi, strict=True))


def test_point_json_recovers_exact_bounds() -> None:
    code, out, _ = _run("--robot", "point", "--workspace", "0.3:0.5,-0.1:0.1,0.1:0.2", "--e-max", "0.05", "--json")
    assert code == 0
    d = json.loads(out)
    lm, lM, phi = PointRobot().exact_bounds(Workspace((0.3, -0.1, 0.1), (0.5, 0.1, 0.2), e_max=0.05))
    assert d["lambda_min"] == pytest.approx(lm, rel=1e-6)
    assert d["lambda_max"] == pytest.approx(lM, rel=1e-6)
    assert d["phi"] == pytest.approx(phi, rel=1e-6)
    for key in ("sigma_min_J", "kind", "lambda_min_at", "lambda_max_at", "phi_at", "sigma_min_J_at"):
        assert key in d
    assert len(d["lambda_max_at"]["q"]) == 3 and len(d["phi_at"]["x"]) == 3
    assert d["kind"] == "guaranteed"  # closed forms: exact, not a sampled estimate
    assert d["sigma_min_J"] is None  # J = I of the point model: no m/rad to report


@pytest.mark.parametrize(
    "args",
    [["--robot", "ur5"], ["--robot", "panda"], ["--robot", "puma560", "--workspace", _box("puma560")]],
    ids=["ur5", "panda", "puma560"],
)
def test_builtin_arms_give_bounds(args: list[str]) -> None:
    code, out, err = _run(*args, "--samples", "64", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert 0 < d["lambda_min"] < d["lambda_max"] < 100 and d["phi"] > 0
    assert d["sigma_min_J"] > 0.02


def test_text_output_and_defaults() -> None:
    code, out, _ = _run("--robot", "point", "--quiet", "--samples", "16")
    assert code == 0
    assert "λ_M" in out and "guaranteed" in out and "sampled estimate" not in out  # text symbols
    assert "m/rad" not in out  # the point model is prismatic: no σ_min(J) in m/rad
    assert "[0.3, -0.1, 0.09] .. [0.5, 0.1, 0.2]" in out  # the default problem's box


# The two routes build the same Pinocchio model; their IK solutions agree to ~1e-11 rad, so
# every bound agrees to this relative tolerance (the refinement amplifies nothing beyond it).
ROUTES_RTOL = 1e-9
#: The default problem's box, as --workspace text.
DEFAULT_BOX = ",".join(
    f"{a}:{b}" for a, b in zip(default_problem().workspace.lower, default_problem().workspace.upper, strict=True)
)
EXTREMES = ("lambda_min", "lambda_max", "phi", "sigma_min_J")


@pytest.fixture(scope="module")
def ur5_both_routes() -> tuple[dict, dict]:
    """``bounds --json`` of the UR5 built-in and of its URDF, default branch (worst)."""
    lock = "wrist_1_joint,wrist_2_joint,wrist_3_joint"
    # A URDF needs its box named: the default problem's (the built-in UR5's default).
    code, out, err = _run("--urdf", UR5_URDF, "--frame", "tool0", "--lock", lock, "--workspace", DEFAULT_BOX,
                          "--samples", "32", "--json")
    assert code == 0, err
    code2, out2, err2 = _run("--robot", "ur5", "--samples", "32", "--json")
    assert code2 == 0, err2
    return json.loads(out2), json.loads(out)


def test_urdf_with_lock_matches_builtin_on_every_branch(ur5_both_routes: tuple[dict, dict]) -> None:
    """Each of the four UR5 branches gives the same numbers by both routes (the issue: the
    old elbow_down landed on different shoulders, λ_M 18.92 against 24.69 kg)."""
    builtin, urdf = ur5_both_routes
    assert [b["name"] for b in builtin["branches"]] == [b["name"] for b in urdf["branches"]] == list(ARM_BRANCHES)
    for a, b in zip(builtin["branches"], urdf["branches"], strict=True):
        for key in EXTREMES:
            assert a[key] == pytest.approx(b[key], rel=ROUTES_RTOL), (a["name"], key)
            assert a[f"{key}_at"]["branch"] == b[f"{key}_at"]["branch"] == a["name"]
            # (not x: two points of the box may tie to 1e-9, e.g. λ_m on both faces y = ±0.1)
    for key in EXTREMES:
        assert builtin[key] == pytest.approx(urdf[key], rel=ROUTES_RTOL)
        assert builtin[f"{key}_at"]["branch"] == urdf[f"{key}_at"]["branch"]


def test_json_branches_and_worst_case(ur5_both_routes: tuple[dict, dict]) -> None:
    """The top level is the worst case over ``branches`` and names where it comes from; the
    branch of every extreme is recomputed from its q by the independent geometric test."""
    d = ur5_both_routes[0]
    assert d["workspace"]["branch"] == "worst"
    br = d["branches"]
    assert d["lambda_min"] == min(b["lambda_min"] for b in br)
    assert d["lambda_max"] == max(b["lambda_max"] for b in br)
    assert d["phi"] == max(b["phi"] for b in br)
    assert d["sigma_min_J"] == min(b["sigma_min_J"] for b in br)
    by = {b["name"]: b for b in br}
    robot = ur5()
    for key in EXTREMES:
        assert d[key] == by[d[f"{key}_at"]["branch"]][key]
        for entry in (d, *br):
            at = entry[f"{key}_at"]
            assert geometric_branch(robot, at["q"]) == at["branch"]
            assert robot.fk(np.asarray(at["q"])) == pytest.approx(at["x"], abs=1e-9)


def test_named_branch_and_text_output() -> None:
    code, out, err = _run("--robot", "ur5", "--branch", "right_down", "--samples", "16", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert [b["name"] for b in d["branches"]] == ["right_down"] and d["lambda_max_at"]["branch"] == "right_down"
    code, out, _ = _run("--robot", "ur5", "--samples", "8", "--no-refine", "--quiet")
    assert code == 0
    assert "per branch" in out and all(name in out for name in ARM_BRANCHES)
    assert "branch worst" in out


def test_help_states_the_branch_definition() -> None:
    res = runner.invoke(app, ["bounds", "--help"], env={"COLUMNS": "200"})
    text = " ".join(res.stdout.split())
    for phrase in ("worst", "left_up", "right_down", "Shoulder left", "elbow up", "--urdf"):
        assert phrase in text, phrase


def test_safety_factor_flag() -> None:
    base = ["--robot", "point", "--samples", "16", "--json"]
    a = json.loads(_run(*base)[1])
    b = json.loads(_run(*base, "--safety-factor", "1.5")[1])
    assert b["lambda_max"] == pytest.approx(1.5 * a["lambda_max"])
    assert b["phi"] == pytest.approx(1.5 * a["phi"])


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--robot", "point", "--workspace", "0.5:0.3,0:1,0:1"], "inverted x interval"),
        (["--robot", "point", "--workspace", "0.3:0.5,0:1"], "expected three intervals"),
        (["--robot", "point", "--workspace", "0.3:0.5,0:1,__import__('os'):1"], "is not a number"),
        (["--robot", "point", "--e-max", "0"], "--e-max: must be > 0"),  # the flag is named
        (["--robot", "point", "--e-max", "-1"], "--e-max: must be > 0"),
        (["--robot", "robby"], "unknown robot 'robby'"),
        (["--robot", "ur5", "--frame", "nope"], r"unknown frame 'nope'; valid frames are: .*tool0"),
        (["--urdf", UR5_URDF, "--frame", "tool0", "--lock", "wrist_9", "--workspace", "0.3:0.5,-0.1:0.1,0.1:0.2"],
         r"unknown joint 'wrist_9'.*wrist_1_joint"),
        (["--urdf", UR5_URDF], "needs --frame"),
        (["--robot", "ur5", "--urdf", UR5_URDF], "either --robot or --urdf"),
        (["--robot", "point", "--safety-factor", "0.5"], "--safety-factor"),
        (["--robot", "ur5", "--branch", "sideways"], "unknown inverse-kinematics branch 'sideways'"),
        (["--robot", "ur5", "--branch", "elbow_down"], "'elbow_down' no longer names one pose.*left_up"),
        (["--robot", "ur5", "--branch", "any"], "'any' no longer names one pose.*worst"),
        (["--robot", "panda", "--branch", "left_up"], "panda has no inverse-kinematics branch 'left_up'"),
        (["--robot", "ur5", "--workspace", "1.0:1.1,0:0.1,0:0.1"], "no inverse-kinematics branch of ur5"),
        (["--robot", "ur5", "--branch", "right_up", "--samples", "8", "--workspace", "1.0:1.1,0:0.1,0:0.1"],
         r"box \[1.0, 0.0, 0.0\] .. \[1.1, 0.1, 0.1\] m is not reachable by ur5 on the 'right_up' branch"),
        (["--robot", "puma560", "--samples", "8", "--workspace", "0.3:0.5,-0.1:0.1,0.1:0.2"],
         r"reachable box is --workspace 0\.35:0\.55"),
    ],
    ids=[
        "inverted-box",
        "two-intervals",
        "no-eval",
        "zero-e-max",
        "negative-e-max",
        "unknown-robot",
        "unknown-frame",
        "unknown-joint",
        "urdf-no-frame",
        "robot-and-urdf",
        "safety-below-one",
        "bad-branch",
        "legacy-elbow-down",
        "legacy-any",
        "panda-no-left",
        "unreachable",
        "unreachable-named-branch",
        "puma-default-box-hint",
    ],
)
def test_bad_input_exits_2_without_traceback(args: list[str], match: str) -> None:
    code, out, err = _run(*args)
    assert code == 2
    assert "Traceback" not in out + err
    assert err.startswith("error: ")
    import re

    assert re.search(match, err), err


def test_parse_workspace() -> None:
    assert parse_workspace(" -0.1:0.1, 0:0.2 ,1e-1:2.5e-1") == ((-0.1, 0.0, 0.1), (0.1, 0.2, 0.25))
    with pytest.raises(SpecError, match="must be MIN:MAX"):
        parse_workspace("0:1:2,0:1,0:1")
    with pytest.raises(SpecError, match="must be finite"):
        parse_workspace("0:inf,0:1,0:1")


def test_puma560_without_a_workspace_uses_its_reachable_box():
    from lyapforce.plant.robots import SUGGESTED_WORKSPACES

    result = runner.invoke(app, ["bounds", "--robot", "puma560", "--samples", "8", "--json"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    lo, hi = SUGGESTED_WORKSPACES["puma560"]
    assert tuple(doc["workspace"]["lower"]) == lo and tuple(doc["workspace"]["upper"]) == hi
