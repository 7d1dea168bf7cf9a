"""Small command-line messages a fresh-clone review found wrong, each with the test that catches it.

A directory given as the problem file, a byte-order mark, ``--integral clamped`` without
``--integral-limit`` (named by the flag when it came from one), ``x_inf`` in a divergence reason.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from lyapforce.cli import app
from lyapforce.spec import load_problem

runner = CliRunner()
POINT = Path(__file__).resolve().parents[1] / "examples" / "point_mass.toml"


def test_a_directory_as_the_problem_is_named_a_directory(tmp_path):
    res = runner.invoke(app, ["check", str(tmp_path)])
    assert res.exit_code == 2
    assert "is a folder" in res.output and "not found" not in res.output
    res = runner.invoke(app, ["check", str(tmp_path / "missing.toml")])
    assert res.exit_code == 2 and "not found" in res.output


def test_a_problem_file_with_a_byte_order_mark_loads_as_without(tmp_path):
    text = POINT.read_text(encoding="utf-8")
    bom = tmp_path / "point_mass.toml"
    bom.write_bytes(b"\xef\xbb\xbf" + text.encode("utf-8"))
    assert bom.read_bytes()[:3] == b"\xef\xbb\xbf"
    assert load_problem(bom) == load_problem(POINT)
    res = runner.invoke(app, ["validate", str(bom)])
    assert res.exit_code == 0, res.output
    # a BOM later in the file is no byte-order mark: still refused, naming the file
    mid = tmp_path / "mid.toml"
    mid.write_bytes(text.encode("utf-8") + b"\n\xef\xbb\xbfname = 'x'\n")
    res = runner.invoke(app, ["validate", str(mid)])
    assert res.exit_code == 2 and "not valid TOML" in res.output


@pytest.mark.parametrize(
    ("args", "starts", "names"),
    [
        (["--integral", "clamped"], "error: --integral:", "--integral-limit"),
        (["--integral", "clamped", "--integral-limit", "-1"], "error: --integral-limit:", "> 0"),
        (["--contact-threshold", "0"], "error: --contact-threshold:", "> 0"),
    ],
    ids=["clamped-without-limit", "negative-limit", "zero-threshold"],
)
def test_controller_flags_are_named_as_flags(args, starts, names):
    res = runner.invoke(app, ["envelope", str(POINT), *args, "-q"])
    assert res.exit_code == 2, res.output
    assert res.output.startswith(starts) and names in res.output
    assert "Traceback" not in res.output


def test_controller_value_from_the_file_is_named_by_its_field(tmp_path):
    f = tmp_path / "clamped.toml"
    f.write_text(POINT.read_text(encoding="utf-8") + '\n[controller]\nintegral = "clamped"\n', encoding="utf-8")
    res = runner.invoke(app, ["envelope", str(f), "-q"])
    assert res.exit_code == 2
    assert "controller.integral_limit" in res.output and "--integral" not in res.output
    # the flag then supplies the missing limit
    from lyapforce.cli._shared import controller_overrides

    assert controller_overrides(load_problem(POINT), "clamped", 5.0, None, None).controller.integral_limit == 5.0


def test_divergence_reason_writes_x_infinity():
    from lyapforce import tolerances as tol
    from lyapforce.simulation.simulate import _divergence

    far = np.array([tol.DIVERGENCE_DISTANCE * 2.0, 0.0, 0.0])
    reason = _divergence(far, np.zeros(3), np.zeros(3))
    assert reason.endswith("ball around x∞") and "x_inf" not in reason
    assert "speed" in _divergence(np.zeros(3), np.array([2.0 * tol.DIVERGENCE_SPEED, 0.0, 0.0]), np.zeros(3))


@pytest.mark.parametrize("command, flag, word", [
    ("simulate", "--scenario", "scenario"), ("simulate", "--controller", "controller"),
    ("simulate", "--integrator", "integrator"), ("campaign", "--scenario", "scenario"),
])
def test_an_unknown_switch_value_names_its_flag(command, flag, word):
    """An unknown ``--scenario``/``--controller``/``--integrator`` value names the flag the user
    typed (it named the option's field, ``scenario:``), before any work is done."""
    res = runner.invoke(app, [command, flag, "bogus", "-q"])
    assert res.exit_code == 2
    line = res.output.strip().splitlines()[-1]
    assert line.startswith(f"error: {flag}: unknown {word} 'bogus'; choose one of"), line
