"""The documentation's generated pages cover what they claim to (fast; no Sphinx build).

The full build (``python -m sphinx -W -b html docs docs/_build/html``) runs in CI after the
tests; these checks catch a generator that silently drops something: a public name missing
from the API reference, a command missing from the CLI reference, a problem-file table
missing from its reference, set-up commands that are not the README's.
"""

from __future__ import annotations

import dataclasses
import re
import sys
import typing
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytest.importorskip("sphinx")
pytest.importorskip("numpydoc")
sys.path.insert(0, str(ROOT / "docs" / "_ext"))
import lyapforce_docs  # noqa: E402


def test_setup_commands_are_the_readmes_first_two_lines() -> None:
    commands = lyapforce_docs.readme_commands().splitlines()
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(commands) == 2
    venv = "python3 -m venv .venv && . .venv/bin/activate && "  # works where pip refuses (PEP 668)
    assert commands[0].startswith(venv + "python -m pip install") and "lyapforce tune" in commands[0]
    assert commands[1].startswith(venv) and commands[1].endswith("python -m pytest")
    assert readme.index(commands[0]) < readme.index(commands[1]) < readme.index("## ")
    # CI runs the second one verbatim
    assert commands[1] in (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()


def test_api_page_lists_every_public_name_once() -> None:
    import lyapforce

    page = lyapforce_docs.api_page()
    listed = re.findall(r"^   (\w+)$", page, flags=re.M)
    public = [n for n in lyapforce.__all__ if not n.startswith("__")]
    assert sorted(listed) == sorted(public)
    for module in re.findall(r"^\.\. currentmodule:: (\S+)$", page, flags=re.M):
        assert module.startswith("lyapforce")


def test_cli_walk_reaches_every_command() -> None:
    import typer.main

    from lyapforce.cli import COMMAND_MODULES, app

    root = typer.main.get_command(app)
    ctx = root.context_class(root, info_name="lyapforce")
    paths = [path for path, _, _ in lyapforce_docs.walk_commands(root, ctx, ("lyapforce",))]
    assert paths[0] == ("lyapforce",)
    assert {p[1] for p in paths[1:]} >= set(COMMAND_MODULES)


def test_problem_tables_are_the_problem_dataclass_fields() -> None:
    from lyapforce.spec import Problem

    hints = typing.get_type_hints(Problem)
    tables = [f.name for f in dataclasses.fields(Problem)
              if dataclasses.is_dataclass(lyapforce_docs._strip_optional(hints[f.name]))]
    assert {"bounds", "robot", "workspace", "environment", "task", "limits", "design", "simulation"} <= set(tables)
    for name in tables:
        cls = lyapforce_docs._strip_optional(hints[name])
        docs = lyapforce_docs._param_docs(cls)
        missing = [f.name for f in dataclasses.fields(cls) if f.init and f.name not in docs]
        if cls.__name__ != "Range":
            assert not missing, f"[{name}] keys without a description in {cls.__name__}'s docstring: {missing}"


@pytest.mark.parametrize(
    ("tp", "text"),
    [(float, "number"), (float | None, "number, optional"), (tuple[float, float, float], "list of 3 number"),
     (tuple[str, ...], "list of string"), (str, "string")],
    ids=["float", "optional", "vec3", "names", "str"],
)
def test_type_text(tp: object, text: str) -> None:
    assert lyapforce_docs._type_text(tp) == text


#: The derivation's plain-text code, which the theory page must show in the reports' notation.
RAW_DERIVATION_CODE = re.compile(r"\*\*|\bVdot\b|sdot|\^T\b|Q38\[|\w\*\w")


def test_theory_page_text_is_prose_not_derivation_code() -> None:
    """Errata notes, assumptions, origins and identity statements go through format.prose."""
    from lyapforce.derivation.results import derivation_report
    from lyapforce.presentation.format import prose

    report = derivation_report()
    text = lyapforce_docs.derivation_text(report)
    assert not RAW_DERIVATION_CODE.search(text), RAW_DERIVATION_CODE.findall(text)
    doc = report["document"]
    # the source does hold the code (so the check above can fail) and each row is its prose
    raw = "\n".join(c["note"] + c["assumption"] for c in doc["equations"])
    assert RAW_DERIVATION_CODE.search(raw)
    notes = {r["eq"]: r["note"] for r in lyapforce_docs.errata_rows(report)}
    assert notes["(12)"] == prose(next(c["note"] for c in doc["equations"] if c["eq"] == "12"))
    assert "k k_I k_P²" in notes["(12)"]  # was ``determinant k*k_I*k_P**2``
    origins = {r["eq"]: r["origin"] for r in lyapforce_docs.condition_rows(report)}
    assert "dV/dt ≤ 0" in origins["(41)"]
    statements = " ".join(r["statement"] for r in lyapforce_docs.identity_rows(report))
    assert "(Q₃₈)₁₁" in statements


def test_the_cli_reference_keeps_double_hyphens() -> None:
    """Sphinx smartquotes would turn ``--proof`` into ``–proof`` in help text; conf.py turns it off."""
    import ast

    import typer.main

    from lyapforce.cli import app

    conf = ast.parse((ROOT / "docs" / "conf.py").read_text(encoding="utf-8"))
    settings = {t.id: n.value for n in conf.body if isinstance(n, ast.Assign)
                for t in n.targets if isinstance(t, ast.Name)}
    assert isinstance(settings.get("smartquotes"), ast.Constant) and settings["smartquotes"].value is False
    # the help text the reference shows as text does hold flags (so the setting matters)
    root = typer.main.get_command(app)
    ctx = root.context_class(root, info_name="lyapforce")
    texts = []
    for _path, cmd, cctx in lyapforce_docs.walk_commands(root, ctx, ("lyapforce",)):
        texts.append(cmd.help or "")
        texts += [rec[1] for p in cmd.get_params(cctx) if (rec := p.get_help_record(cctx)) and rec[1]]
    text = "\n".join(texts)
    assert len(re.findall(r"(?<!-)--[a-z]", text)) > 20
    assert not re.search(r"–[a-z]", text)  # no en dash where a flag was meant, at the source


def test_the_problem_file_page_and_robot_pages_name_no_internal_constant() -> None:
    """The page's text (keys, types, defaults, ranges, descriptions) has no ALL_CAPS names,
    no ``None``, no ``n^T`` and no ``issue N``; the robot pages say where their box comes from."""
    from constant_names import constant_names

    text = lyapforce_docs.problem_file_text()
    found = set(re.findall(r"[A-Z][A-Z0-9_]{3,}", text)) & constant_names()
    assert not found, found
    assert not re.search(r"\bNone\b|\^T\b|\bissue [0-9]", text), re.findall(r".{30}(?:None|\^T|issue [0-9]).{10}", text)
    for name in lyapforce_docs.BUILTIN_ROBOTS:
        _box, why = lyapforce_docs._robot_box(name)
        assert not set(re.findall(r"[A-Z][A-Z0-9_]{3,}", why)) & constant_names(), why


def test_api_docstrings_cite_the_paper_not_the_issue_tracker() -> None:
    """The API reference is generated from these docstrings: no "(issue 7)" in them."""
    import inspect

    import lyapforce

    cited = {}
    for name in lyapforce.__all__:
        obj = getattr(lyapforce, name)
        docs = [inspect.getdoc(obj) or ""]
        if inspect.isclass(obj):
            docs += [inspect.getdoc(m) or "" for _, m in inspect.getmembers(obj) if callable(m)]
        hits = [m.group(0) for d in docs for m in re.finditer(r"\bissue [0-9]+", d)]
        if hits:
            cited[name] = hits
    assert not cited, cited
    job = sys.modules["lyapforce.job"]
    assert not re.search(r"\bissue [0-9]", inspect.getdoc(job) or "")


def test_theory_linearised_paragraph_claims_only_what_the_scopes_cover() -> None:
    # The polytopic certificate is proved for B = βI (or B aligned with n) only, and the verdict
    # over any SPD B is a sampled search: the page must say what lyapforce.status says.
    from lyapforce import status

    text = (ROOT / "docs" / "theory.rst").read_text(encoding="utf-8")
    start = text.index("Linearised results, for frozen B and k")
    end = text.find("\n\n", start)
    paragraph = " ".join(text[start:end if end >= 0 else None].split())
    assert "every constant inertia" not in paragraph
    assert "every *constant* inertia" not in paragraph
    # the isotropic scope's inertia set and the search's evidence, in the scopes' own words
    assert status.POLYTOPIC_ISOTROPIC.inertia.meaning.split(" (")[0] in paragraph
    assert status.LINEAR_SEARCH_ANY_SPD.evidence.meaning.split("; ")[0] in paragraph
