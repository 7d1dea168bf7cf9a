"""The command line's start-up: ``--help`` builds no command, a command builds only itself.

What is measured in seconds lives in ``benchmarks/bench_cli.py``; these tests assert the
structure that makes it fast, and that the lazily built group is the same CLI.
"""

from __future__ import annotations

import json
import subprocess
import sys

import typer.main
from typer.testing import CliRunner

from lyapforce.cli import COMMANDS, app

_PROBE = """
import sys, json
from lyapforce.cli import main
sys.argv = ["lyapforce", *json.loads(sys.argv[1])]
try:
    main()
except SystemExit:
    pass
mods = sorted(m for m in sys.modules if m.startswith(("lyapforce.", "numpy", "scipy", "sympy", "cvxpy",
                                                     "pinocchio", "matplotlib", "pydantic")))
print("MODULES=" + json.dumps(mods))
"""


def _modules_after(argv: list[str]) -> list[str]:
    proc = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(argv)], capture_output=True, text=True,
                          timeout=120, check=False)
    line = next(ln for ln in proc.stdout.splitlines() if ln.startswith("MODULES="))
    return json.loads(line.removeprefix("MODULES="))


def test_help_imports_no_command_and_no_numpy() -> None:
    mods = _modules_after(["--help"])
    commands = [m for m in mods if m.removeprefix("lyapforce.cli.") in COMMANDS]
    assert commands == []
    assert not any(m.split(".")[0] in {"numpy", "scipy", "sympy", "cvxpy", "pinocchio", "matplotlib"} for m in mods)


def test_a_command_imports_only_its_own_module() -> None:
    mods = _modules_after(["validate", "--help"])
    commands = {m.removeprefix("lyapforce.cli.") for m in mods} & set(COMMANDS)
    assert commands == {"validate"}


def test_help_lists_every_command_with_its_summary_in_order() -> None:
    out = CliRunner().invoke(app, ["--help"]).output
    section = out.split("Commands:")[1].split("\n\n")[0]  # up to the exit codes' paragraph
    listed = [line.split()[0] for line in section.splitlines() if line.startswith("  ") and not line.startswith("   ")]
    assert listed == list(COMMANDS)
    for name, summary in COMMANDS.items():
        assert " ".join(summary.split()[:4]) in " ".join(out.split()), name


def test_the_lazy_group_holds_each_module_s_command() -> None:
    group = typer.main.get_command(app)
    ctx = group.context_class(group, info_name="lyapforce")
    assert group.list_commands(ctx) == list(COMMANDS)
    for name in COMMANDS:
        cmd = group.get_command(ctx, name)
        assert cmd is not None and cmd.name == name
        assert cmd.short_help == COMMANDS[name]
        assert cmd.epilog.endswith("143 terminated.")  # the exit codes at the foot of its --help
        assert group.get_command(ctx, name) is cmd  # built once
    assert group.get_command(ctx, "nosuch") is None


def test_an_unknown_command_is_one_line_and_exit_2() -> None:
    r = CliRunner().invoke(app, ["nosuch"])
    assert r.exit_code == 2
    assert "no such command 'nosuch'" in r.output


# --------------------------------------------------------------------------- -q on every command
def test_every_command_takes_quiet_and_validate_q_prints_nothing_when_valid(tmp_path):
    """``-q``/``--quiet`` is accepted by every command (its help lists it); ``validate -q``
    prints nothing for a valid file (exit 0) and still names the field of a bad one (exit 2);
    ``derive --rebuild -q`` drops its stderr note."""
    r = CliRunner()
    names = list(COMMANDS)
    assert {"derive", "validate", "check", "tune", "bounds", "export"} <= set(names)
    for name in names:
        h = r.invoke(app, [name, "--help"])
        assert h.exit_code == 0 and "--quiet" in h.stdout, name
    ok = r.invoke(app, ["validate", "-q", "examples/ur5_6dof.toml"])
    assert ok.exit_code == 0 and ok.stdout == "" and ok.stderr == ""
    bad = tmp_path / "bad.toml"
    bad.write_text('[workspace]\nlength_scale = -1.0\n', encoding="utf-8")
    res = r.invoke(app, ["validate", "-q", str(bad)])
    assert res.exit_code == 2 and "length_scale" in res.stderr and res.stdout == ""
    d = r.invoke(app, ["derive", "--json", "--rebuild", "-q"])
    assert d.exit_code == 0 and d.stderr == "" and json.loads(d.stdout)["source"] == "derived"
