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


# The [sensor] and [controller] tables go through the same strict loader as every other table.
@pytest.mark.parametrize(
    ("body", "field", "what"),
    [
        ('[sensor]\ncutoff_hz = "50"\n', "sensor.cutoff_hz", "expected a number"),
        ("[sensor]\nfilter_order = 2.0\n", "sensor.filter_order", "whole number"),
        ("[sensor]\nfilter_order = true\n", "sensor.filter_order", "whole number"),
        ("[sensor]\ndelay_samples = -1\n", "sensor.delay_samples", ">= 0"),
        ('[controller]\nintegral = "bogus"\n', "controller.integral", "always, in_contact, clamped"),
        ("[controller]\nintegral = 1\n", "controller.integral", "text"),
    ],
    ids=["quoted-cutoff", "float-order", "bool-order", "negative-delay", "bad-variant", "number-variant"],
)
def test_sensor_and_controller_tables_are_strict(tmp_path, body, field, what) -> None:
    from lyapforce.spec import load_problem

    path = tmp_path / "p.toml"
    path.write_text('name = "x"\n[bounds]\nlambda_max = 10.0\nphi = 1.0\n' + body, encoding="utf-8")
    with pytest.raises(SpecError, match=field) as err:
        load_problem(path)
    assert what in str(err.value)


def test_integer_fields_accept_whole_numbers(tmp_path) -> None:
    from lyapforce.spec import load_problem

    path = tmp_path / "p.toml"
    path.write_text('name = "x"\n[bounds]\nlambda_max = 10.0\nphi = 1.0\n[simulation]\nsample_period = 0.001\n'
                    "[sensor]\nfilter_order = 2\ncutoff_hz = 50.0\ndelay_samples = 3\n", encoding="utf-8")
    p = load_problem(path)
    assert (p.sensor.filter_order, p.sensor.delay_samples) == (2, 3)
    assert isinstance(p.sensor.delay_samples, int)
