"""Validation of the specification dataclasses and the TOML loader."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from lyapforce.errors import LyapforceError, SpecError
from lyapforce.spec import (
    Environment,
    Gains,
    PlantBounds,
    Workspace,
    default_problem,
    default_problem_path,
    load_problem,
    problem_from_dict,
)

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"kp": -1, "kd": 1, "kf": 1, "ki": 1}, "gains.kp"),
        ({"kp": 1, "kd": math.nan, "kf": 1, "ki": 1}, "gains.kd"),
        ({"kp": 1, "kd": 1, "kf": -0.5, "ki": 1}, "gains.kf"),
        ({"kp": 1, "kd": 1, "kf": 1, "ki": 0}, "gains.ki"),
        ({"kp": "abc", "kd": 1, "kf": 1, "ki": 1}, "gains.kp"),
    ],
    ids=["negative-kp", "nan-kd", "negative-kf", "zero-ki", "string-kp"],
)
def test_bad_gains_name_the_field(kwargs, field):
    with pytest.raises(SpecError, match=field) as info:
        Gains(**kwargs)
    assert info.value.field == field
    assert isinstance(info.value, ValueError) and isinstance(info.value, LyapforceError)


def test_bounds_order_and_sign():
    with pytest.raises(SpecError, match="bounds.lambda_min"):
        PlantBounds(lambda_max=1.0, phi=0.0, lambda_min=2.0)
    with pytest.raises(SpecError, match="bounds.phi"):
        PlantBounds(lambda_max=1.0, phi=-1.0)


def test_environment_normalises_and_refuses_zero():
    env = Environment(normal=(0.0, 0.0, -2.0))
    assert env.normal == (0.0, 0.0, -1.0)
    with pytest.raises(SpecError, match="environment.normal"):
        Environment(normal=(0.0, 0.0, 0.0))
    with pytest.raises(SpecError, match="stiffness_min"):
        Environment(stiffness=1.0, stiffness_min=5.0, stiffness_max=2.0)


def test_inverted_workspace_box():
    with pytest.raises(SpecError, match="inverted box along y"):
        Workspace(lower=(0, 1, 0), upper=(1, 0, 1))
    with pytest.raises(SpecError, match="workspace.e_max"):
        Workspace(e_max=0.0)


def test_unknown_keys_are_refused():
    with pytest.raises(SpecError, match="bounds.lamda_max"):
        problem_from_dict({"bounds": {"lamda_max": 1.0, "phi": 0.0}})
    with pytest.raises(SpecError, match="limits.kx"):
        problem_from_dict({"bounds": {"lambda_max": 1.0, "phi": 0.0}, "limits": {"kx": [1, 2]}})
    with pytest.raises(SpecError, match="problem"):
        problem_from_dict({})


def test_bad_toml_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("this is = = not toml")
    with pytest.raises(SpecError, match="not valid TOML"):
        load_problem(bad)
    with pytest.raises(SpecError, match="not found"):
        load_problem(tmp_path / "missing.toml")


def test_default_problem_is_shipped_and_copied_in_examples():
    shipped = default_problem_path().read_text()
    assert shipped == (ROOT / "examples" / "default.toml").read_text()
    prob = default_problem()
    assert prob.robot is not None and prob.robot.name == "ur5"
    assert prob.environment.stiffness_min <= prob.environment.stiffness <= prob.environment.stiffness_max


@pytest.mark.parametrize("path", sorted((ROOT / "examples").glob("*.toml")), ids=lambda p: p.name)
def test_examples_load(path):
    load_problem(path)
