"""The command line assembles, answers --help and --version, and maps errors to exit code 2."""

from __future__ import annotations

import subprocess
import sys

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
