"""The command line assembles, answers --help and --version, and maps errors to exit code 2."""

from __future__ import annotations

import subprocess
import sys

import pytest
from typer.testing import CliRunner

from lyapforce import __version__
from lyapforce.cli import COMMAND_MODULES, app

runner = CliRunner()


def test_version():
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0
    assert result.stdout.strip() == __version__


def test_every_command_is_registered():
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0
    for name in COMMAND_MODULES:
        assert name in result.stdout, f"command {name!r} missing from --help"


def test_unknown_option_is_a_usage_error():
    result = runner.invoke(app, ["--no-such-option"])
    assert result.exit_code == 2


def test_python_dash_m_works():
    proc = subprocess.run(
        [sys.executable, "-m", "lyapforce", "--version"], capture_output=True, text=True, check=False
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == __version__


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["--no-such-option"], "error: no such option: --no-such-option (see 'lyapforce --help')."),
        (["nosuch"], "error: no such command 'nosuch' (see 'lyapforce --help')."),
        (["check", "--bogus"], "error: no such option: --bogus (see 'lyapforce check --help')."),
        (["check", "--kp", "abc"], "error: invalid value for '--kp': "),
        (["campaign", "--runs", "0"], "error: invalid value for '--runs': "),
        (["check", "a.toml", "b.toml"], "error: got unexpected extra argument"),
        (["simulate", "--scenario"], "error: option '--scenario' requires an argument"),
        # an option a user may expect (tune designs the gains): what to do, not click's guesses
        (["tune", "--kp", "100"], "error: no such option: --kp: tune designs the gains and takes none; "
                                  "check given gains with `lyapforce check --kp"),
    ],
    ids=["root-option", "command", "option", "not-a-number", "below-min", "extra-argument", "missing-value",
         "tune-gain"],
)
def test_a_parse_error_is_one_plain_line_with_exit_code_2(args, says):
    """The parser's errors read like every other input error: one `error: ...` line, exit 2."""
    result = runner.invoke(app, args, prog_name="lyapforce")
    assert result.exit_code == 2, result.output
    assert result.stdout == ""
    assert result.stderr.startswith(says), result.stderr
    assert result.stderr.count("\n") == 1 and result.stderr.endswith(".\n"), result.stderr
    assert "Usage:" not in result.output and "Error:" not in result.output


def test_a_bare_lyapforce_still_prints_its_help():
    result = runner.invoke(app, [], prog_name="lyapforce")
    assert result.exit_code == 2  # click's rule for a group called without a command
    assert result.output.startswith("Usage: lyapforce") and "Commands:" in result.output
    assert "error:" not in result.output


def test_a_parse_error_in_a_fresh_process_is_one_line():
    proc = subprocess.run(
        [sys.executable, "-m", "lyapforce", "check", "--kp", "abc"], capture_output=True, text=True, check=False
    )
    assert proc.returncode == 2
    assert proc.stderr.startswith("error: invalid value for '--kp'") and proc.stderr.count("\n") == 1
