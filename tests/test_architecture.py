"""The layer contract (pyproject's ``[tool.importlinter]``) holds, and it can fail.

``lint-imports`` (import-linter, on grimp's import graph) checks four contracts: the layers
from the CLI down to the shared vocabulary, that the computing layers import nothing that
draws (report, CLI, figures, sentences, matplotlib, jinja2, typst, typer), that no two
modules of any package import each other in a circle, and that the CLI's commands import
none of each other (what two share lives in ``cli._common`` or ``cli._shared``). Function-level and ``TYPE_CHECKING``
imports count. The refuting tests copy the package into a temporary folder, add one wrong
import there and require the contract to break, naming it.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import pytest
import typer
from typer.testing import CliRunner

from lyapforce.cli._common import flag_group, with_flag_groups

ROOT = Path(__file__).resolve().parents[1]
LINT = shutil.which("lint-imports") or str(Path(sys.executable).with_name("lint-imports"))


def _lint(cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {"PATH": str(Path(sys.executable).parent), "PYTHONPATH": str(cwd), "HOME": str(cwd)}
    return subprocess.run([LINT, "--no-cache"], cwd=cwd, capture_output=True, text=True,
                          env=env, timeout=120)


@pytest.fixture
def package_copy(tmp_path: Path) -> Path:
    shutil.copytree(ROOT / "lyapforce", tmp_path / "lyapforce",
                    ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    return tmp_path


def test_the_layer_contract_holds_on_the_package() -> None:
    out = _lint(ROOT)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "4 kept, 0 broken" in out.stdout


def test_the_contract_runs_on_a_copy(package_copy: Path) -> None:
    """The copy is analysed, not the installed package: unchanged, it keeps the contract."""
    out = _lint(package_copy)
    assert out.returncode == 0, out.stdout + out.stderr


def test_a_function_level_import_upwards_breaks_the_layers(package_copy: Path) -> None:
    bad = package_copy / "lyapforce" / "analysis" / "_upward.py"
    bad.write_text("def f():\n    from lyapforce.gains.workflow import design\n    return design\n")
    out = _lint(package_copy)
    assert out.returncode != 0
    assert "lyapforce.analysis._upward -> lyapforce.gains.workflow" in out.stdout
    assert "BROKEN" in out.stdout


def test_a_figure_in_a_computing_layer_breaks_the_contract(package_copy: Path) -> None:
    bad = package_copy / "lyapforce" / "simulation" / "_draws.py"
    bad.write_text("import matplotlib\n")
    out = _lint(package_copy)
    assert out.returncode != 0
    assert "lyapforce.simulation._draws -> matplotlib" in out.stdout


def test_an_import_circle_breaks_the_contract(package_copy: Path) -> None:
    """paper is imported by symbolic; paper importing symbolic back closes a circle."""
    paper = package_copy / "lyapforce" / "derivation" / "paper.py"
    paper.write_text(paper.read_text() + "\n\ndef _back():\n    from lyapforce.derivation import symbolic\n"
                     "    return symbolic\n")
    out = _lint(package_copy)
    assert out.returncode != 0
    assert "No import cycles" in out.stdout and "BROKEN" in out.stdout


def test_a_command_importing_another_breaks_the_contract(package_copy: Path) -> None:
    """check borrowing a helper of tune (as it did for the region line) makes them dependent."""
    check = package_copy / "lyapforce" / "cli" / "check.py"
    check.write_text(check.read_text() + "\n\ndef _borrowed():\n    from lyapforce.cli.tune import render_tune\n"
                     "    return render_tune\n")
    out = _lint(package_copy)
    assert out.returncode != 0
    assert "commands import none of each other" in out.stdout and "BROKEN" in out.stdout
    assert "lyapforce.cli.check -> lyapforce.cli.tune" in out.stdout


@flag_group
@dataclass(frozen=True)
class _Box:
    """Two flags of a test command."""

    lower: Annotated[float, typer.Option("--lower", help="Lower corner, m.")] = 0.1
    upper: Annotated[float | None, typer.Option("--upper", help="Upper corner, m.")] = None


def test_flag_groups_expand_into_flags_and_come_back_as_one_object() -> None:
    """A command declares a group of flags as one parameter; --help shows each flag."""
    seen = []
    app = typer.Typer()

    @app.command()
    @with_flag_groups
    def cmd(name: str, box: _Box, verbose: bool = False) -> None:
        seen.append((name, box, verbose))

    runner = CliRunner()
    out = runner.invoke(app, ["--help"])
    assert out.exit_code == 0 and "--lower" in out.output and "--upper" in out.output
    assert runner.invoke(app, ["arm", "--upper", "0.5"]).exit_code == 0
    assert seen[-1] == ("arm", _Box(lower=0.1, upper=0.5), False)
    assert runner.invoke(app, ["arm", "--lower", "x"]).exit_code == 2  # typer's own parse error


def test_every_module_of_the_package_sits_in_a_layer() -> None:
    """A new module or subpackage must be placed in the contract (and so on the docs' page)."""
    import pkgutil
    import tomllib

    import lyapforce

    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    contract = next(c for c in config["tool"]["importlinter"]["contracts"] if c["id"] == "layers")
    layers = [name.strip() for layer in contract["layers"] for name in layer.split("|")]
    outside = []
    for info in pkgutil.walk_packages(lyapforce.__path__, "lyapforce."):
        if info.name == "lyapforce.__main__":
            continue
        if not any(info.name == layer or info.name.startswith(layer + ".") for layer in layers):
            outside.append(info.name)
    assert outside == []
    sys.path.insert(0, str(ROOT / "docs" / "_ext"))
    try:
        import lyapforce_docs
    finally:
        sys.path.pop(0)
    assert [row[0] for row in lyapforce_docs.layer_rows()] == layers


def test_no_public_function_takes_more_than_ten_parameters() -> None:
    """Long signatures become options objects (``SimulationOptions``, ``CampaignOptions``, ...)
    or, for commands, flag groups; dataclass constructors are exempt.

    Every ``def`` is read, wherever it stands (module level, under an ``if`` or ``try``, in a
    class, in a nested class): a function is public when its name and every class around it
    are public; functions inside functions are private by construction. The CLI's commands
    count their declared parameters (a flag group is one). Exempt: the two generated modules,
    ``derivation/_derived.py`` and ``export/_law.py``, whose law functions take the symbols of
    the equation they print (``law_full``: 15), as the derivation writes them."""
    import ast

    def count(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
        a = fn.args
        n = len(a.posonlyargs) + len(a.args) + len(a.kwonlyargs) + bool(a.vararg) + bool(a.kwarg)
        return n - 1 if a.args and a.args[0].arg in ("self", "cls") else n

    long, seen = [], 0

    def visit(node: ast.AST, path: Path, where: str) -> None:
        nonlocal seen
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.ClassDef):
                if not child.name.startswith("_"):
                    visit(child, path, f"{where}{child.name}.")
            elif isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                if not child.name.startswith("_"):
                    seen += 1
                    if count(child) > 10:
                        long.append(f"{path.relative_to(ROOT)}:{where}{child.name} ({count(child)})")
            else:  # if / try / with blocks at module or class level
                visit(child, path, where)

    for path in sorted((ROOT / "lyapforce").rglob("*.py")):
        if path.name in ("_derived.py", "_law.py"):
            continue
        visit(ast.parse(path.read_text(encoding="utf-8")), path, "")
    assert seen > 500  # the scan reached the package's public functions and methods
    assert long == []
