"""Sphinx extension: the pages of the lyapforce documentation that are generated from the code.

Nothing here is retyped from the library; every table is computed at build time:

* ``.. lyapforce-readme-commands::`` — the set-up commands, the README's first code block;
* ``.. lyapforce-output:: ARGS`` — runs ``python -m lyapforce ARGS`` and shows what it prints
  (``{tmp}`` in ARGS is replaced by a fresh temporary directory);
* ``.. lyapforce-printed::`` — the paper's inputs, definitions and assumptions as printed
  (:data:`lyapforce.derivation.paper.PRINTED`);
* ``.. lyapforce-conditions::`` and ``.. lyapforce-errata::`` — the derived conditions, the ρ
  window, the proven identities and the printed-vs-derived table of
  :func:`lyapforce.derivation.symbolic.derive`;
* ``.. lyapforce-cli::`` — every command of the typer app, walked as a click command tree
  (``typer.main.get_command``): usage, help and each parameter's help line as ``--help``
  prints it;
* ``.. lyapforce-problem-file::`` — every table and key of a problem file, from the
  dataclasses of :mod:`lyapforce.spec` (:func:`dataclasses.fields`: key, type, default) and
  the ``Parameters`` sections of their numpydoc docstrings (description, unit, range);
* ``.. lyapforce-robot:: NAME`` — one built-in arm: the model's own docstring, its active
  joints and limits, locked joints, operational frame and default box;
* at ``config-inited``: ``generated/api.rst`` (autosummary of ``lyapforce.__all__``, grouped
  by defining module), one ``generated/robots/NAME.rst`` per built-in robot, and copies of
  ``notebooks/*.ipynb`` under ``generated/notebooks/`` for myst-nb to execute.

Text that comes from help strings is put in text nodes (never parsed as reStructuredText);
docstrings are parsed, as autodoc parses them.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import re
import shutil
import subprocess
import sys
import tempfile
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from docutils import nodes
from docutils.parsers.rst import Directive, directives
from docutils.statemachine import StringList
from sphinx.util.nodes import nested_parse_with_titles

from lyapforce import catalogue as _catalogue

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
GENERATED = DOCS / "generated"

#: The built-in robot models, in the order of their pages (the one table, lyapforce.catalogue).
BUILTIN_ROBOTS = tuple(e.name for e in _catalogue.BUILTIN_ROBOTS)


# --------------------------------------------------------------------------- node helpers
def _section(document: nodes.document, title: str, ident: str | None = None) -> nodes.section:
    sec = nodes.section(ids=[nodes.make_id(ident or title)], names=[nodes.fully_normalize_name(ident or title)])
    sec += nodes.title(title, title)
    document.note_implicit_target(sec)
    return sec


def _para(*parts: nodes.Node | str) -> nodes.paragraph:
    p = nodes.paragraph()
    for part in parts:
        p += nodes.Text(part) if isinstance(part, str) else part
    return p


def _lit(text: str) -> nodes.literal:
    return nodes.literal(text, text)


def _math(latex: str) -> nodes.math:
    return nodes.math(latex, latex)


def _table(headers: list[str], rows: list[list[Any]], widths: list[int]) -> nodes.table:
    """A table; each cell is a string (text), a node, or a list of nodes."""
    table = nodes.table(classes=["longtable"])
    group = nodes.tgroup(cols=len(headers))
    table += group
    for w in widths:
        group += nodes.colspec(colwidth=w)
    head = nodes.thead()
    group += head
    row = nodes.row()
    for h in headers:
        row += nodes.entry("", _para(h))
    head += row
    body = nodes.tbody()
    group += body
    for cells in rows:
        row = nodes.row()
        for cell in cells:
            entry = nodes.entry()
            if isinstance(cell, str):
                entry += _para(cell)
            elif isinstance(cell, list):
                for c in cell:
                    entry += c
            else:
                entry += cell
            row += entry
        body += row
    return table


def _parse_rst(directive: Directive, text: str) -> list[nodes.Node]:
    """Parse reStructuredText (a docstring) in the directive's context."""
    holder = nodes.container()
    lines = StringList(text.splitlines(), source="<lyapforce docstring>")
    nested_parse_with_titles(directive.state, lines, holder)
    return list(holder.children)


# --------------------------------------------------------------------------- README commands
def readme_commands() -> str:
    """The README's first fenced code block (the two set-up commands)."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    match = re.search(r"```[a-z]*\n(.*?)```", text, flags=re.S)
    if match is None:
        raise RuntimeError("README.md has no fenced code block with the set-up commands")
    return match.group(1).rstrip("\n")


class ReadmeCommands(Directive):
    """The set-up commands, as the README gives them."""

    def run(self) -> list[nodes.Node]:
        code = readme_commands()
        block = nodes.literal_block(code, code, language="bash")
        return [block]


class CommandOutput(Directive):
    """Run ``python -m lyapforce ARGS`` and show its standard output (and the files it wrote)."""

    required_arguments = 1
    final_argument_whitespace = True
    option_spec = {"stderr": directives.flag}

    def run(self) -> list[nodes.Node]:
        with tempfile.TemporaryDirectory(prefix="lyapforce-docs-") as tmp:
            args = [a.replace("{tmp}", tmp) for a in self.arguments[0].split()]
            proc = subprocess.run(
                [sys.executable, "-m", "lyapforce", *args], cwd=tmp, capture_output=True, text=True,
                timeout=900, check=False,
            )
            if proc.returncode != 0:
                raise self.error(
                    f"'lyapforce {self.arguments[0]}' exited with {proc.returncode}:\n{proc.stderr[-3000:]}"
                )
            shown = " ".join(a.replace(tmp, "lyapforce-report") for a in args)
            out = proc.stdout.replace(tmp, "lyapforce-report").rstrip("\n")
            written = sorted(p.relative_to(tmp).as_posix() for p in Path(tmp).rglob("*") if p.is_file())
        text = f"$ lyapforce {shown}\n{out}"
        result: list[nodes.Node] = [nodes.literal_block(text, text, language="text")]
        if written:
            items = nodes.bullet_list()
            for name in written:
                items += nodes.list_item("", _para(_lit(f"lyapforce-report/{name}")))
            result += [_para("Files written:"), items]
        return result


# --------------------------------------------------------------------------- theory
@functools.lru_cache(maxsize=1)
def _derivation_report() -> dict[str, Any]:
    """The derivation's report, derived in this process (``derive --rebuild``), once per build."""
    from lyapforce.derivation.results import derivation_report

    return derivation_report(rebuild=True)


def errata_rows(report: Mapping[str, Any]) -> list[dict[str, str]]:
    """The errata table's rows: printed against derived for every equation the derivation touches.

    Text (``printed``, ``derived`` when a form has no LaTeX, ``note``, ``assumption``) is in the
    reports' notation (:func:`lyapforce.presentation.format.prose`: ``dV/dt``, ``ṡₙ²``, ``nᵀ``), never the
    derivation's plain-text code; ``printed_latex``/``derived_latex`` are typeset as math.

    Parameters
    ----------
    report : mapping
        :func:`lyapforce.derivation.results.derivation_report` (``document`` and ``latex``).

    Returns
    -------
    list of dict
        Keys ``eq``, ``verdict``, ``printed``, ``derived``, ``printed_latex``,
        ``derived_latex`` (``""`` when none), ``note``, ``assumption``.
    """
    from lyapforce.presentation.format import prose

    latex = report["latex"]["equations"]
    rows = []
    for c in report["document"]["equations"]:
        printed_latex, derived_latex = latex.get(c["eq"], ("", ""))
        rows.append({
            "eq": f"({c['eq']})", "verdict": "agrees" if c["agrees"] else "differs",
            "printed": prose(c["printed"]), "derived": prose(c["derived"]),
            "printed_latex": printed_latex or "", "derived_latex": derived_latex or "",
            "note": prose(c["note"]), "assumption": prose(c["assumption"]),
        })
    return rows


def condition_rows(report: Mapping[str, Any]) -> list[dict[str, str]]:
    """The derived conditions (41)-(43): LaTeX forms, verdict and where each comes from (prose).

    Parameters
    ----------
    report : mapping
        :func:`lyapforce.derivation.results.derivation_report`.

    Returns
    -------
    list of dict
        Keys ``eq``, ``derived_latex``, ``printed_latex``, ``verdict``, ``origin``.
    """
    from lyapforce.presentation.format import prose

    conds = report["document"]["conditions"]
    return [
        {"eq": f"({eq})", "derived_latex": cc["derived_latex"], "printed_latex": cc["printed_latex"],
         "verdict": "agrees" if cc["agrees"] else "differs", "origin": prose(cc["origin"])}
        for eq, cc in conds.items() if eq != "rho_window"
    ]


def identity_rows(report: Mapping[str, Any]) -> list[dict[str, str]]:
    """The identities proven on the way: name, equations, statement (prose), whether it holds.

    Parameters
    ----------
    report : mapping
        :func:`lyapforce.derivation.results.derivation_report`.

    Returns
    -------
    list of dict
        Keys ``name``, ``eqs``, ``statement``, ``holds``.
    """
    from lyapforce.presentation.format import prose

    return [
        {"name": p["name"], "eqs": ", ".join(f"({e})" for e in p["eqs"]), "statement": prose(p["statement"]),
         "holds": "yes" if p["holds"] else f"no: {prose(p['residual'])}"}
        for p in report["document"]["proofs"]
    ]


def derivation_text(report: Mapping[str, Any]) -> str:
    """Every piece of text (not math) the theory page shows from the derivation, one per line.

    Parameters
    ----------
    report : mapping
        :func:`lyapforce.derivation.results.derivation_report`.

    Returns
    -------
    str
    """
    keys = {"printed_latex", "derived_latex"}
    rows = errata_rows(report) + condition_rows(report) + identity_rows(report)
    return "\n".join(v for row in rows for k, v in row.items() if k not in keys)


class Printed(Directive):
    """The paper's inputs, definitions and assumptions as printed (:data:`lyapforce.derivation.paper.PRINTED`)."""

    def run(self) -> list[nodes.Node]:
        from lyapforce.derivation import paper
        from lyapforce.presentation.format import prose

        rows = []
        for eq, pe in paper.PRINTED.items():
            if pe.kind not in ("input", "definition", "assumption"):
                continue
            note = [_para(prose(pe.ocr))] if pe.ocr else [_para("")]
            rows.append([f"({eq})", pe.kind, _para(_math(pe.latex)), note])
        return [_table(["eq", "kind", "as printed", "OCR note"], rows, [6, 10, 54, 30])]


class Conditions(Directive):
    """The derived sufficient conditions, their origin, the ρ window and the proven identities."""

    def run(self) -> list[nodes.Node]:
        report = _derivation_report()
        tex = report["latex"]
        out: list[nodes.Node] = []
        rows = [[r["eq"], _para(_math(r["derived_latex"])), _para(_math(r["printed_latex"])), r["verdict"],
                 r["origin"]] for r in condition_rows(report)]
        out.append(_table(["eq", "derived", "printed", "verdict", "from"], rows, [6, 24, 24, 8, 38]))
        lo = r",\ ".join(tex["rho_lower"].values())
        hi = r",\ ".join(tex["rho_upper"].values())
        window = rf"\max\left({lo}\right) < \rho < \min\left({hi}\right)"
        out.append(_para("The conditions hold for some ρ exactly when the ρ window is not empty:"))
        out.append(nodes.math_block(window, window, nowrap=False, number=None))
        blocks = (
            ("Q_{38}", tex["blocks"]["Q38"], "the (ẋ, e) matrix of the bound (38) on V̇"),
            (r"P_{40,xe}(\beta)", tex["blocks"]["P40_xe"], "block 1 of (40), per eigenvalue β of B"),
            ("P_{40,s}", tex["blocks"]["P40_s"], "block 2 of (40), without its factor k/2"),
        )
        items = nodes.bullet_list()
        for name, mat, what in blocks:
            latex = f"{name} = {mat}"
            items += nodes.list_item("", _para(_math(latex), f": {what}."))
        coef = rf"k(\rho k'_F - k_I) = {tex['sdot_coefficient']}"
        items += nodes.list_item("", _para(_math(coef), ": minus the coefficient of ṡₙ² in (36)/(38)."))
        out += [_para("The 2×2 blocks the conditions are Schur complements of:"), items]
        identities = identity_rows(report)
        n_ok = sum(r["holds"] == "yes" for r in identities)
        out.append(_para(
            f"Identities proven on the way, each by reducing a residual to exactly zero "
            f"({n_ok} of {len(identities)} hold):"
        ))
        prow = [[_para(_lit(r["name"])), r["eqs"], r["statement"], r["holds"]] for r in identities]
        out.append(_table(["identity", "equations", "statement", "holds"], prow, [16, 14, 60, 10]))
        return out


class Errata(Directive):
    """Printed against derived, for every equation the derivation touches."""

    def run(self) -> list[nodes.Node]:
        rows = []
        table_rows = errata_rows(_derivation_report())
        for r in table_rows:
            printed = _para(_math(r["printed_latex"])) if r["printed_latex"] else _para(r["printed"])
            derived = _para(_math(r["derived_latex"])) if r["derived_latex"] else _para(r["derived"])
            note = [_para(r["note"])]
            if r["assumption"]:
                note.append(_para(nodes.emphasis("assumes: ", "assumes: "), r["assumption"]))
            rows.append([r["eq"], r["verdict"], printed, derived, note])
        table = _table(["eq", "verdict", "printed", "derived", "note"], rows, [6, 8, 26, 26, 34])
        differs = [r["eq"] for r in table_rows if r["verdict"] == "differs"]
        summary = _para(f"{len(table_rows)} equations compared; differing from the print: "
                        f"{', '.join(differs) or 'none'}.")
        return [summary, table]


# --------------------------------------------------------------------------- CLI
def walk_commands(cmd: Any, ctx: Any, path: tuple[str, ...]) -> list[tuple[tuple[str, ...], Any, Any]]:
    """``(path, command, context)`` for ``cmd`` and, depth first, every visible subcommand."""
    out = [(path, cmd, ctx)]
    sub = getattr(cmd, "commands", None)
    if sub:
        for name in cmd.list_commands(ctx):
            child = cmd.get_command(ctx, name)
            if child is None or getattr(child, "hidden", False):
                continue
            cctx = child.context_class(child, info_name=name, parent=ctx)
            out += walk_commands(child, cctx, (*path, name))
    return out


def _help_paragraphs(text: str) -> list[nodes.Node]:
    paras = [p for p in re.split(r"\n\s*\n", inspect.cleandoc(text or "")) if p.strip()]
    return [_para(" ".join(line.strip() for line in p.splitlines() if line.strip() != "\b")) for p in paras]


class CliReference(Directive):
    """Every command of ``lyapforce``: usage, help, parameters, as ``--help`` prints them."""

    def run(self) -> list[nodes.Node]:
        import typer.main

        from lyapforce.cli import app

        root = typer.main.get_command(app)
        rctx = root.context_class(root, info_name="lyapforce")
        out: list[nodes.Node] = []
        for path, cmd, ctx in walk_commands(root, rctx, ("lyapforce",)):
            title = " ".join(path)
            sec = _section(self.state.document, title, f"cli-{'-'.join(path)}")
            usage = cmd.get_usage(ctx)
            sec += nodes.literal_block(usage, usage, language="text")
            for p in _help_paragraphs(cmd.help or ""):
                sec += p
            records = [(param, param.get_help_record(ctx)) for param in cmd.get_params(ctx)]
            records = [(param, rec) for param, rec in records if rec is not None]
            if records:
                items = nodes.definition_list()
                for _param, (opts, help_text) in records:
                    item = nodes.definition_list_item()
                    item += nodes.term("", "", _lit(opts))
                    item += nodes.definition("", _para(help_text or ""))
                    items += item
                sec += items
            if getattr(cmd, "commands", None):
                listing = nodes.bullet_list()
                for name in cmd.list_commands(ctx):
                    child = cmd.get_command(ctx, name)
                    if child is not None and not getattr(child, "hidden", False):
                        first = inspect.cleandoc(child.short_help or child.help or "").split("\n\n")[0]
                        short = " ".join(first.split())
                        listing += nodes.list_item("", _para(_lit(name), f": {short}"))
                sec += _para("Commands:")
                sec += listing
            out.append(sec)
        return out


# --------------------------------------------------------------------------- problem file
def _type_text(tp: Any) -> str:
    """A field's type as a problem-file reader thinks of it (number, list of 3 number, ...)."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        inner = [a for a in args if a is not type(None)]
        text = " or ".join(_type_text(a) for a in inner)
        return f"{text}, optional" if len(inner) < len(args) else text
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"list of {_type_text(args[0])}"
        if args and all(a is args[0] for a in args):
            return f"list of {len(args)} {_type_text(args[0])}"
        return "list [" + ", ".join(_type_text(a) for a in args) + "]"
    if dataclasses.is_dataclass(tp):
        return f"table ({tp.__name__})"
    return {float: "number", int: "integer", str: "string", bool: "boolean"}.get(tp, getattr(tp, "__name__", str(tp)))


def _default_of(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
        return f.default_factory()  # type: ignore[misc]
    return dataclasses.MISSING


def _default_text(value: Any) -> str:
    if value is dataclasses.MISSING:
        return "required"
    if value is None:
        return "not set"
    if isinstance(value, str):
        return repr(value) if value else '""'
    if isinstance(value, tuple):
        return "[" + ", ".join(_default_text(v) for v in value) + "]"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def _param_docs(cls: type) -> dict[str, str]:
    """Descriptions from the class's numpydoc ``Parameters`` (and ``Attributes``) sections."""
    from numpydoc.docscrape import NumpyDocString

    doc = NumpyDocString(inspect.getdoc(cls) or "")
    out: dict[str, str] = {}
    for section in ("Parameters", "Attributes"):
        for p in doc[section]:
            for name in p.name.split(","):
                out.setdefault(name.strip(), "\n".join(p.desc).strip())
    return out


def _range_value(value: Any) -> str:
    """A Range default as ``[lo, hi]``; anything else as its text."""
    lo, hi = getattr(value, "lo", None), getattr(value, "hi", None)
    if lo is not None and hi is not None:
        return f"[{lo:g}, {hi:g}]"
    return _default_text(value)


def _range_text(cls: type, name: str, *, nested: bool = False) -> str:
    """The admitted values of a key, from the range its field declares (what validation enforces)."""
    from lyapforce.spec import Range, field_range

    if nested:  # a [limits] interval: its min and max have the ranges of Range's fields
        lo, hi = field_range(Range, "lo"), field_range(Range, "hi")
        return f"min {lo.text()}, max {hi.text()}, min <= max" if lo and hi else ""
    rng = field_range(cls, name)
    return "" if rng is None else rng.text()


def problem_file_tables() -> list[dict[str, Any]]:
    """The problem-file reference as data: one entry per table (the top-level keys first).

    Everything is read from :mod:`lyapforce.spec`: keys, types and defaults from the
    dataclasses' fields, ranges from the fields' :class:`~lyapforce.spec.NumberRange` (the
    statement the validators check and the JSON schema carries), descriptions from the
    ``Parameters`` sections of their docstrings (reStructuredText).

    Returns
    -------
    list of dict
        Keys ``title``, ``ident``, ``intro`` (plain sentences), ``summary`` (reStructuredText
        paragraphs) and ``rows``: dicts with ``key``, ``type``, ``default``, ``range``,
        ``description`` (reStructuredText).
    """
    from numpydoc.docscrape import NumpyDocString

    from lyapforce import spec

    problem = spec.Problem
    hints = typing.get_type_hints(problem)
    docs = _param_docs(problem)
    missing = "(not documented in the docstring)"
    top = [f for f in dataclasses.fields(problem) if not dataclasses.is_dataclass(_strip_optional(hints[f.name]))]
    tables = [f for f in dataclasses.fields(problem) if dataclasses.is_dataclass(_strip_optional(hints[f.name]))]
    out = [{
        "title": "Top-level keys", "ident": "problem-top-level",
        "intro": [f"Every number in a problem file is finite and within ±{spec.MAGNITUDE_MAX:g}; the range "
                  "column gives the narrower range of each key, as the validation enforces it."],
        "summary": [],
        "rows": [{"key": f.name, "type": _type_text(hints[f.name]), "default": _default_text(_default_of(f)),
                  "range": "", "description": docs.get(f.name, "") or missing} for f in top],
    }]
    for f in tables:
        cls = _strip_optional(hints[f.name])
        optional = _default_of(f) is None
        doc = NumpyDocString(inspect.getdoc(cls) or "")
        summary = "\n".join(doc["Summary"] + [""] + doc["Extended Summary"]).strip()
        cls_hints = typing.get_type_hints(cls)
        nested = all(dataclasses.is_dataclass(cls_hints[g.name]) for g in dataclasses.fields(cls))
        cls_docs = _param_docs(cls)
        rows = []
        for g in dataclasses.fields(cls):
            if not g.init:
                continue
            tp = cls_hints.get(g.name, g.type)
            default = _default_of(g)
            if dataclasses.is_dataclass(tp) and nested:
                type_text, default_text = f"interval [min, max] ({tp.__name__})", _range_value(default)
            else:
                type_text, default_text = _type_text(tp), _default_text(default)
            desc = cls_docs.get(g.name, "")
            if not desc and dataclasses.is_dataclass(tp):
                desc = (inspect.getdoc(tp) or "").split("\n\n")[0]
            rows.append({"key": g.name, "type": type_text, "default": default_text,
                         "range": _range_text(cls, g.name, nested=nested and dataclasses.is_dataclass(tp)),
                         "description": desc or missing})
        out.append({
            "title": f"[{f.name}]", "ident": f"problem-table-{f.name}",
            "intro": [f"Class {cls.__module__}.{cls.__name__}; "
                      + ("optional table." if optional else "optional table (every key has a default).")],
            "summary": [t for t in (docs.get(f.name, ""), summary) if t],
            "rows": rows,
        })
    return out


def problem_file_text() -> str:
    """Every piece of text the problem-file page shows, one per line (for checks without Sphinx).

    Returns
    -------
    str
    """
    lines = []
    for table in problem_file_tables():
        lines += [table["title"], *table["intro"], *table["summary"]]
        for row in table["rows"]:
            lines += [str(v) for v in row.values()]
    return "\n".join(lines)


class ProblemFile(Directive):
    """Every table and key of a problem file, from the dataclasses of ``lyapforce.spec``."""

    def run(self) -> list[nodes.Node]:
        out: list[nodes.Node] = []
        for table in problem_file_tables():
            sec = _section(self.state.document, table["title"], table["ident"])
            for text in table["intro"]:
                sec += _para(text)
            for text in table["summary"]:
                sec += _parse_rst(self, text)
            rows = [[_para(_lit(r["key"])), r["type"], _para(_lit(r["default"])),
                     _para(r["range"]) if r["range"] else _para("—" if r["type"].startswith(("number", "integer"))
                                                                else ""),
                     _parse_rst(self, r["description"])] for r in table["rows"]]
            sec += _table(["key", "type", "default", "range", "description (unit)"], rows, [14, 14, 12, 12, 48])
            out.append(sec)
        return out


def _strip_optional(tp: Any) -> Any:
    args = [a for a in typing.get_args(tp) if a is not type(None)]
    return args[0] if typing.get_origin(tp) is not None and len(args) == 1 else tp


# --------------------------------------------------------------------------- robots
def _robot_box(name: str) -> tuple[Any, str]:
    """The box the ``bounds`` command uses for a built-in when no ``--workspace`` is given."""
    from lyapforce.plant.robots import SUGGESTED_WORKSPACES
    from lyapforce.spec import Workspace, default_problem

    ws = default_problem().workspace or Workspace()
    if name in SUGGESTED_WORKSPACES:
        lo, hi = SUGGESTED_WORKSPACES[name]
        box = Workspace(lower=lo, upper=hi, e_max=ws.e_max, branch=ws.branch)
        return box, (f"this model's reachable box, which lyapforce bounds --robot {name} uses when no "
                     "--workspace is given")
    return ws, "the box of the built-in default problem"


class RobotPage(Directive):
    """One built-in robot: its documentation, active and locked joints, frame and default box."""

    required_arguments = 1

    def run(self) -> list[nodes.Node]:
        import numpy as np

        from lyapforce.plant import robots
        from lyapforce.spec import RobotSpec

        name = self.arguments[0]
        robot = robots.load_robot(RobotSpec(name=name))
        known = _catalogue.entry(name)
        # the builder's docstring describes a model built on the generic Pinocchio class; a
        # builder returning its own class (an analytic model) is described by that class
        builder = getattr(robots, known.builder(3)) if known is not None else robots.load_urdf
        factory = builder if type(robot) is robots.PinocchioRobot else type(robot)
        out: list[nodes.Node] = []
        out += _parse_rst(self, inspect.getdoc(factory).split("\nParameters\n")[0])
        desc = getattr(robot, "description", "")
        facts = nodes.bullet_list()
        facts += nodes.list_item("", _para("robot.name = ", _lit(repr(name)), f" (model {type(robot).__name__})"))
        if desc:
            facts += nodes.list_item("", _para("model: ", desc))
        facts += nodes.list_item("", _para("operational frame (default): ", _lit(robot.frame)))
        if known is not None:
            dofs = " or ".join(f"{d}{' (default)' if d == known.default_dof else ''}" for d in known.dofs)
            facts += nodes.list_item("", _para("robot.dof (--dof): ", dofs, "; ", known.description))
        box, box_why = _robot_box(name)
        facts += nodes.list_item("", _para(
            "default box: lower ", _lit(str(list(box.lower))), ", upper ", _lit(str(list(box.upper))),
            f" m, e_max = {box.e_max:g} m, branch ", _lit(box.branch), f"; {box_why}.",
        ))
        exact = getattr(robot, "exact_bounds", None)
        if exact is not None:
            lam_min, lam_max, phi = exact(box)
            facts += nodes.list_item("", _para(
                f"exact bounds over the default box (closed form, {type(robot).__name__}.exact_bounds): "
                f"λ_m = {lam_min:.6g} kg, λ_M = {lam_max:.6g} kg, Φ = {phi:.6g} kg.",
            ))
        out.append(facts)
        rows = []
        revolute = getattr(robot, "_revolute", np.ones(3, dtype=bool))
        for j, jn in enumerate(robot.joint_names):
            unit = "rad" if revolute[j] else "m"
            lo, hi = robot.q_lower[j], robot.q_upper[j]
            rows.append([_para(_lit(jn)), "revolute" if revolute[j] else "prismatic", f"[{lo:.4g}, {hi:.4g}] {unit}"])
        out.append(_para("Active joints (the three the model keeps):"))
        out.append(_table(["joint", "kind", "limits"], rows, [40, 20, 40]))
        locked = getattr(robot, "locked", {})  # what the builder locked, and at which values
        if locked:
            lrows = [[_para(_lit(j)), f"{v:.4g}"] for j, v in locked.items()]
            out.append(_para("Locked joints and their values (rad; m for a prismatic joint such as a finger):"))
            out.append(_table(["joint", "value"], lrows, [60, 40]))
        return out


# --------------------------------------------------------------------------- architecture
def layer_rows() -> list[tuple[str, list[str], str]]:
    """The layers of the import contract (``pyproject.toml``), top first: name, modules, summary.

    Read from ``[tool.importlinter]`` (the contract ``lint-imports`` holds in the tests) and
    from each module's docstring, so that the page cannot drift from the code.
    """
    import importlib
    import pkgutil
    import tomllib

    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    contract = next(c for c in config["tool"]["importlinter"]["contracts"] if c.get("id") == "layers")
    rows = []
    for layer in contract["layers"]:
        for name in [s.strip() for s in layer.split("|")]:
            mod = importlib.import_module(name)
            modules = []
            if hasattr(mod, "__path__"):
                modules = sorted(m.name for m in pkgutil.iter_modules(mod.__path__))
            summary = (inspect.getdoc(mod) or "").split("\n\n")[0].replace("\n", " ")
            rows.append((name, modules, summary))
    return rows


class Layers(Directive):
    """The table of layers, top to bottom, with the modules each holds and what it owns."""

    def run(self) -> list[nodes.Node]:
        rows = []
        for name, modules, summary in layer_rows():
            mods = ", ".join(modules) if modules else "(one module)"
            rows.append([_para(_lit(name)), _para(mods), _parse_rst(self, summary)])
        return [_table(["layer (top first)", "modules", "what it owns"], rows, [22, 30, 48])]


# --------------------------------------------------------------------------- generated files
def _write_if_changed(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")


def api_page() -> str:
    """``generated/api.rst``: one autosummary per defining module of ``lyapforce.__all__``."""
    import lyapforce

    by_module: dict[str, list[str]] = {}
    for name in lyapforce.__all__:
        if name.startswith("__"):
            continue
        obj = getattr(lyapforce, name)
        module = getattr(obj, "__module__", None) or "lyapforce"
        if not hasattr(sys.modules.get(module), name):
            # An alias (e.g. simulate.GainChoice = workflow.Design): document it where the
            # alias name lives, so that autosummary can import it by that name.
            module = next((m for m, mod in sorted(sys.modules.items())
                           if m.startswith("lyapforce.") and getattr(mod, name, None) is obj), "lyapforce")
        by_module.setdefault(module, []).append(name)
    lines = [
        "API reference",
        "=============",
        "",
        "The public names of :mod:`lyapforce` (``lyapforce.__all__``), grouped by the module that",
        "defines them; each is also importable as ``lyapforce.NAME``. Generated from the",
        "docstrings.",
        "",
    ]
    for module, names in by_module.items():
        mod = sys.modules[module]
        summary = (inspect.getdoc(mod) or "").split("\n\n")[0].replace("\n", " ")
        lines += [module, "-" * len(module), "", f".. currentmodule:: {module}", ""]
        if summary:
            lines += [summary, ""]
        lines += [".. autosummary::", "   :toctree: api", ""]
        lines += [f"   {n}" for n in names]
        lines.append("")
    return "\n".join(lines)


def robot_page(name: str) -> str:
    """``generated/robots/NAME.rst``: title and the robot directive."""
    known = _catalogue.entry(name)
    title = known.title if known is not None else name
    return (
        f"{title}\n{'=' * len(title)}\n\n.. lyapforce-robot:: {name}\n\n"
        f"What ``lyapforce bounds --robot {name}`` printed when this page was built (its default box):\n\n"
        f".. lyapforce-output:: bounds --robot {name}\n"
    )


def generate(app: Any, config: Any = None) -> None:
    """Write the generated sources before Sphinx reads the documents."""
    _write_if_changed(GENERATED / "api.rst", api_page())
    for i, name in enumerate(BUILTIN_ROBOTS):
        _write_if_changed(GENERATED / "robots" / f"{i + 1}_{name}.rst", robot_page(name))
    nb_dir = GENERATED / "notebooks"
    nb_dir.mkdir(parents=True, exist_ok=True)
    sources = sorted((ROOT / "notebooks").glob("*.ipynb"))
    for stale in nb_dir.glob("*.ipynb"):
        if stale.name not in {s.name for s in sources}:
            stale.unlink()
    for src in sources:
        dst = nb_dir / src.name
        if not dst.exists() or dst.read_bytes() != src.read_bytes():
            shutil.copyfile(src, dst)


def setup(app: Any) -> dict[str, Any]:
    app.add_directive("lyapforce-readme-commands", ReadmeCommands)
    app.add_directive("lyapforce-output", CommandOutput)
    app.add_directive("lyapforce-printed", Printed)
    app.add_directive("lyapforce-conditions", Conditions)
    app.add_directive("lyapforce-errata", Errata)
    app.add_directive("lyapforce-cli", CliReference)
    app.add_directive("lyapforce-problem-file", ProblemFile)
    app.add_directive("lyapforce-robot", RobotPage)
    app.add_directive("lyapforce-layers", Layers)
    # config-inited: before the environment lists the source files, which autosummary's
    # stub generation (at builder-inited) reads
    app.connect("config-inited", generate)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
