"""Tests of ``lyapforce bounds`` (the CLI layer over lyapforce.bounds)."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from lyapforce.cli import app
from lyapforce.cli.bounds import parse_workspace
from lyapforce.errors import SpecError
from lyapforce.robots import SUGGESTED_WORKSPACES, PointRobot, example_robot_data_dir
from lyapforce.spec import Workspace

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
    assert d["kind"] == "sampled estimate"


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
    assert "lambda_max" in out and "sampled estimate" in out
    assert "[0.3, -0.1, 0.1] .. [0.5, 0.1, 0.2]" in out  # the default problem's box


def test_urdf_with_lock_matches_builtin() -> None:
    lock = "wrist_1_joint,wrist_2_joint,wrist_3_joint"
    code, out, err = _run("--urdf", UR5_URDF, "--frame", "tool0", "--lock", lock, "--samples", "32", "--json")
    assert code == 0, err
    code2, out2, _ = _run("--robot", "ur5", "--samples", "32", "--json")
    a, b = json.loads(out), json.loads(out2)
    assert a["lambda_max"] == pytest.approx(b["lambda_max"], rel=1e-9)
    assert a["phi"] == pytest.approx(b["phi"], rel=1e-9)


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
        (["--robot", "point", "--e-max", "0"], "e_max: must be > 0"),
        (["--robot", "point", "--e-max", "-1"], "e_max: must be > 0"),
        (["--robot", "robby"], "unknown robot 'robby'"),
        (["--robot", "ur5", "--frame", "nope"], r"unknown frame 'nope'; valid frames are: .*tool0"),
        (["--urdf", UR5_URDF, "--frame", "tool0", "--lock", "wrist_9"], r"unknown joint 'wrist_9'.*wrist_1_joint"),
        (["--urdf", UR5_URDF], "needs --frame"),
        (["--robot", "ur5", "--urdf", UR5_URDF], "either --robot or --urdf"),
        (["--robot", "point", "--safety-factor", "0.5"], "safety_factor"),
        (["--robot", "ur5", "--branch", "sideways"], "unknown branch"),
        (["--robot", "ur5", "--workspace", "1.0:1.1,0:0.1,0:0.1"], "not reachable by ur5"),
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
        "unreachable",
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
    from lyapforce.robots import SUGGESTED_WORKSPACES

    result = runner.invoke(app, ["bounds", "--robot", "puma560", "--samples", "8", "--json"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    lo, hi = SUGGESTED_WORKSPACES["puma560"]
    assert tuple(doc["workspace"]["lower"]) == lo and tuple(doc["workspace"]["upper"]) == hi
