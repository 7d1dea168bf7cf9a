"""Output files and run settings named on the command line are checked before any work starts."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from lyapforce.cli import app

runner = CliRunner()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["simulate", "--plot", "/nonexistent_dir/x.png", "--duration", "0.1", "-q"], "does not exist"),
        (["simulate", "--plot", "figure.pdf", "--duration", "0.1", "-q"], ".png or .svg"),
        (["campaign", "--runs", "2", "--plot", "/nonexistent_dir/c.svg", "-q"], "does not exist"),
        (["campaign", "--runs", "2", "--duration", "nan", "-q"], "error: --duration:"),
        (["campaign", "--runs", "2", "--duration", "-1", "-q"], "error: --duration:"),
    ],
    ids=["plot-missing-folder", "plot-bad-suffix", "campaign-plot-missing-folder", "campaign-nan-duration",
         "campaign-negative-duration"],
)
def test_bad_outputs_and_settings_exit_2_without_traceback(args, message):
    result = runner.invoke(app, args)
    assert result.exit_code == 2, result.output
    assert message in result.output
    assert "Traceback" not in result.output


def test_unwritable_file_is_a_message_not_a_traceback(tmp_path):
    target = tmp_path / "looks-like-a-file.png"
    target.mkdir()
    result = runner.invoke(app, ["simulate", "--plot", str(target), "--duration", "0.1", "-q"])
    assert result.exit_code == 2
    assert "is a folder" in result.output


POINT = __import__("pathlib").Path(__file__).resolve().parents[1] / "examples" / "point_mass.toml"


@pytest.mark.parametrize(
    "args",
    [["simulate", str(POINT), "--duration", "1", "--json"],
     ["campaign", str(POINT), "--runs", "2", "--workers", "0", "--duration", "1", "--json"]],
    ids=["simulate", "campaign"],
)
def test_raw_bounds_problem_is_simulated_on_the_point_model(args):
    """simulate and campaign treat a [bounds]-only problem as the report does: point model."""
    import json

    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert "point model" in result.stderr
    assert doc  # a real result document


def test_repair_takes_the_problem_files_robustness_requirement():
    import json

    args = ["repair", "--kp", "2000", "--kd", "50", "--kf", "0", "--ki", "40", str(POINT), "--json"]
    doc = json.loads(runner.invoke(app, args).stdout)
    assert doc["robustness_required"] == 1.5  # design.robustness_min of examples/point_mass.toml
    assert doc["check"]["margins"]["robustness"] >= 1.5
    doc = json.loads(runner.invoke(app, [*args, "--robustness", "1"]).stdout)
    assert doc["robustness_required"] == 1.0


def test_solver_warnings_are_one_line_messages(monkeypatch):
    """A SolverInaccurateWarning reaches the user as 'warning: ...', not as a file:line dump."""
    import warnings

    import typer

    from lyapforce.cli._common import guarded
    from lyapforce.errors import SolverInaccurateWarning

    lines = []
    monkeypatch.setattr(typer, "echo", lambda msg, err=False: lines.append((msg, err)))

    @guarded
    def body():
        warnings.warn("the solve was inaccurate", SolverInaccurateWarning, stacklevel=1)
        return 7

    assert body() == 7
    assert lines == [("warning: the solve was inaccurate", True)]
