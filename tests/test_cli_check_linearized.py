"""``lyapforce check`` reports the linearised verdict (issue 7) beside the certificate."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from lyapforce.cli import app

runner = CliRunner()
BOUNDS = ["--lambda-max", "31.6", "--lambda-min", "4.3", "--phi", "16.7"]
RANGE = ["--k-min", "5000", "--k-max", "50000"]


def _check(*args: str) -> dict:
    result = runner.invoke(app, ["check", *args, "--json"])
    doc = json.loads(result.stdout)
    # 0 when certified, 1 when valid input but not certified.
    assert result.exit_code == (0 if doc["certified"] else 1), result.output
    return doc


def test_certified_gains_are_linearly_stable():
    doc = _check("--kp", "2000", "--kd", "200", "--kf", "1", "--ki", "5", *BOUNDS, *RANGE)
    assert doc["certified"] is True
    assert doc["linearized"]["stable"] is True
    assert doc["linearized"]["max_real_part"] < 0


@pytest.mark.parametrize("kd", ["1", "0.5"], ids=["kd-1", "kd-0.5"])
def test_underdamped_gains_are_reported_unstable(kd):
    # Routh-Hurwitz of the normal loop beta s^3 + k_D s^2 + (k_P + k'_F k) s + k_I k fails:
    # k_D (k_P + k) = 0.5..1 * 5.01e4  <  beta k_I k = 31.6 * 50 * 5e4.
    doc = _check("--kp", "100", "--kd", kd, "--kf", "0", "--ki", "50", *BOUNDS, *RANGE)
    assert doc["certified"] is False
    assert doc["linearized"]["stable"] is False
    assert doc["linearized"]["max_real_part"] > 0


def test_no_stiffness_range_means_no_linearised_verdict():
    doc = _check("--kp", "2000", "--kd", "200", "--kf", "1", "--ki", "5", *BOUNDS)
    assert doc["linearized"] is None
    text = runner.invoke(app, ["check", "--kp", "2000", "--kd", "200", "--kf", "1", "--ki", "5", *BOUNDS])
    assert "--k-min" in text.stdout


@pytest.mark.parametrize("command", ["check", "repair"], ids=["check", "repair"])
@pytest.mark.parametrize("flag", ["--k-min", "--k-max"], ids=["only-k-min", "only-k-max"])
def test_half_a_stiffness_range_is_a_usage_error(command, flag):
    result = runner.invoke(
        app, [command, "--kp", "2000", "--kd", "200", "--kf", "1", "--ki", "5", *BOUNDS, flag, "5000"]
    )
    assert result.exit_code == 2
    assert "give both --k-min and --k-max" in result.output


def test_check_json_says_when_the_error_ball_leaves_the_box(tmp_path):
    """The certificate rests on bounds sampled over the workspace box; when the theorem's error
    ball around the equilibrium leaves that box, ``check --json`` says so in
    ``bounds.error_ball_outside`` (a script gating on ``certified`` alone would not see the
    warning, which goes to stderr), and the key is null on the default's box (both sides)."""
    from pathlib import Path

    default = (Path(__file__).resolve().parents[1] / "examples" / "default.toml").read_text()
    assert "e_max = 0.05" in default
    gains = ["--kp", "5000", "--kd", "500", "--kf", "0", "--ki", "4"]
    wide = tmp_path / "wide.toml"
    wide.write_text(default.replace("e_max = 0.05", "e_max = 0.2"))
    doc = _check(str(wide), *gains)
    assert doc["certified"] is True
    assert "leaves the workspace box" in doc["bounds"]["error_ball_outside"]
    inside = tmp_path / "inside.toml"
    inside.write_text(default)
    assert _check(str(inside), *gains)["bounds"]["error_ball_outside"] is None


def test_check_text_says_only_motions_in_the_box_are_covered(tmp_path):
    """The text verdict's ``covers:`` line carries it too (not only the warning on stderr): when
    the error ball leaves the box, and not on the default's box (both sides)."""
    from pathlib import Path

    default = (Path(__file__).resolve().parents[1] / "examples" / "default.toml").read_text()
    gains = ["--kp", "5000", "--kd", "500", "--kf", "0", "--ki", "4"]
    wide, inside = tmp_path / "wide.toml", tmp_path / "inside.toml"
    wide.write_text(default.replace("e_max = 0.05", "e_max = 0.2"))
    inside.write_text(default)

    def covers(path: Path) -> str:
        r = runner.invoke(app, ["check", str(path), *gains])
        assert r.exit_code == 0, r.output
        return next(ln for ln in r.stdout.splitlines() if ln.strip().startswith("covers:"))

    assert "only motions that stay inside the box are covered" in covers(wide)
    assert "only motions" not in covers(inside)
