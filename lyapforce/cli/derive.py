"""``lyapforce derive``: the symbolic rebuild of the proof, its errata table, LaTeX or JSON.

A thin layer over :func:`lyapforce.derivation.symbolic.derive`, answered from the derivation's results
shipped with the package (:func:`lyapforce.derivation.results.derivation_report`; no sympy is imported)
unless they do not match the derivation's source or ``--rebuild`` is given. Text output
(rich) by default; ``--latex`` prints a LaTeX fragment (the derived conditions, rho window,
blocks and the equation table); ``--json`` prints
:meth:`~lyapforce.derivation.symbolic.Derivation.to_document`, with ``"seconds"`` the time taken to
obtain it and ``"source"`` ``"shipped"`` or ``"derived"``.
"""

from __future__ import annotations

import io
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import typer

from lyapforce.cli._common import QuietFlag, emit_json, fail, guarded
from lyapforce.presentation.format import prose

if TYPE_CHECKING:  # sympy is imported only when the derivation runs in this process
    from lyapforce.derivation.symbolic import Derivation

__all__ = ["register", "derive_command", "render_text", "render_latex"]


def _report(d: Derivation | Mapping[str, Any]) -> Mapping[str, Any]:
    """The report of :func:`lyapforce.derivation.results.derivation_report` for ``d`` (a Derivation or a report)."""
    if isinstance(d, Mapping):
        return d
    from lyapforce.derivation.codegen import report_of

    report = report_of(d)
    report["document"].update(seconds=d.seconds, source="derived")
    return report


def _origin_text(doc: Mapping[str, Any]) -> str:
    if doc.get("source") == "shipped":
        return (f"results shipped with lyapforce for this derivation's source, loaded in {doc['seconds']:.2f} s "
                "(--rebuild re-derives)")
    return f"derivation took {doc['seconds']:.2f} s"


def render_text(d: Derivation | Mapping[str, Any], *, width: int = 160) -> str:
    """Summary and errata table as text (rich, no colour), in the reports' notation.

    The derivation's plain-text forms (sympy strings such as ``k_D**2*rho/(4*k_P)``, notes
    with ``Vdot``, ``n^T``) are written with Unicode symbols by :func:`lyapforce.presentation.format.prose`,
    as the reports write them; ``--json`` keeps the sympy strings.

    Parameters
    ----------
    d : Derivation or dict
        The derivation to print, or its report (:func:`lyapforce.derivation.results.derivation_report`).
    width : int
        Console width in characters.

    Returns
    -------
    str
    """
    from rich.console import Console
    from rich.table import Table

    doc = _report(d)["document"]
    buf = io.StringIO()
    con = Console(file=buf, width=width, no_color=True, highlight=False, markup=False, emoji=False)
    n_ok = sum(p["holds"] for p in doc["proofs"])
    con.print(
        "Symbolic rebuild of Chiaverini & Siciliano's proof from (2), (6)/(8) and (16) alone: "
        "general symmetric B(x), its Christoffel C, a general unit normal n (nᵀn = 1 by reduction)."
    )
    con.print(f"identities proven (residual reduced to 0): {n_ok}/{len(doc['proofs'])}; {_origin_text(doc)}")
    con.print("")
    con.print("derived sufficient conditions (Schur complements of the 2×2 blocks of (38) and (40)):")
    conds = doc["conditions"]
    for eq in (k for k in conds if k != "rho_window"):
        cc = conds[eq]
        verdict = "agrees with print" if cc["agrees"] else f"DIFFERS from print: {prose(cc['printed'])}"
        con.print(f"  ({eq}) {prose(cc['derived'])}   [{verdict}]")
        con.print(f"        from {prose(cc['origin'])}")
    con.print(f"  ρ window: {prose(conds['rho_window']['text'])}")
    con.print(f"  ṡₙ² coefficient in (36)/(38): {prose(doc['sdot_coefficient'])}")
    con.print("")
    table = Table(title="errata: printed vs derived, eqs. (12)-(43)", show_lines=True)
    for col, kw in (("eq", {"no_wrap": True}), ("verdict", {"no_wrap": True}), ("printed", {"ratio": 3}),
                    ("derived", {"ratio": 3}), ("note / assumption", {"ratio": 4})):
        table.add_column(col, **kw)
    for c in doc["equations"]:
        note = prose(c["note"]) + (f"\nassumes: {prose(c['assumption'])}" if c["assumption"] else "")
        table.add_row(f"({c['eq']})", "agrees" if c["agrees"] else "DIFFERS", prose(c["printed"]),
                      prose(c["derived"]), note)
    con.print(table)
    differs = [c["eq"] for c in doc["equations"] if not c["agrees"]]
    con.print(f"differing from the print: {', '.join(f'({e})' for e in differs) or 'none'}")
    return buf.getvalue()


def _tex_escape(text: str) -> str:
    for a, b in (("\\", r"\textbackslash{}"), ("&", r"\&"), ("%", r"\%"), ("$", r"\$"), ("#", r"\#"),
                 ("_", r"\_"), ("{", r"\{"), ("}", r"\}"), ("^", r"\^{}"), ("~", r"\~{}")):
        text = text.replace(a, b)
    return text


def render_latex(d: Derivation | Mapping[str, Any]) -> str:
    """LaTeX fragment: derived conditions, rho window, blocks and the errata table.

    Parameters
    ----------
    d : Derivation or dict
        The derivation to print, or its report (:func:`lyapforce.derivation.results.derivation_report`).

    Returns
    -------
    str
        Needs ``amsmath`` and ``longtable``.
    """
    report = _report(d)
    doc, tex = report["document"], report["latex"]
    out = [r"% lyapforce derive --latex", r"\begin{align}"]
    rows = []
    for eq, cond in tex["conditions"].items():
        rows.append(rf"  {cond} \tag{{{eq}}}")
    out.append(" \\\\\n".join(rows))
    out += [r"\end{align}", r"\begin{equation*}"]
    lo = r",\ ".join(tex["rho_lower"].values())
    hi = r",\ ".join(tex["rho_upper"].values())
    out.append(rf"  \max\left({lo}\right) < \rho < \min\left({hi}\right)")
    out += [r"\end{equation*}", r"\begin{gather*}"]
    blocks = tex["blocks"]
    out.append(
        rf"  Q_{{38}} = {blocks['Q38']},\quad P_{{40,xe}}(\beta) = {blocks['P40_xe']},"
        rf"\quad P_{{40,s}} = {blocks['P40_s']},\quad k(\rho k'_F - k_I) = {tex['sdot_coefficient']}"
    )
    out += [r"\end{gather*}", r"\begin{longtable}{llp{0.3\textwidth}p{0.3\textwidth}p{0.25\textwidth}}",
            r"eq & verdict & printed & derived & note \\ \hline"]
    for c in doc["equations"]:
        printed_latex, derived_latex = tex["equations"][c["eq"]]
        out.append(
            rf"({c['eq']}) & {'agrees' if c['agrees'] else 'DIFFERS'} & ${printed_latex}$ & ${derived_latex}$ & "
            rf"{_tex_escape(c['note'])} \\"
        )
    out.append(r"\end{longtable}")
    return "\n".join(out) + "\n"


@guarded
def derive_command(
    latex: bool = typer.Option(False, "--latex", help="Print LaTeX instead of the table."),
    json_out: bool = typer.Option(False, "--json", help="Print the derivation document as JSON."),
    rebuild: bool = typer.Option(
        False, "--rebuild", help="Run the sympy derivation again (about 2 s) instead of using the results "
        "shipped with lyapforce; says on stderr whether the shipped results equal it."
    ),
    quiet: QuietFlag = False,
) -> None:
    """Rebuild the paper's proof symbolically and print the errata table (printed vs derived)."""
    if latex and json_out:
        fail("--latex and --json are exclusive; choose one.")
    from lyapforce.derivation.forms import shipped_status
    from lyapforce.derivation.results import derivation_report

    report = derivation_report(rebuild=rebuild)
    if rebuild and not quiet:
        typer.echo(_shipped_verdict(shipped_status()), err=True)
    if json_out:
        emit_json(report["document"])
    elif latex:
        typer.echo(render_latex(report), nl=False)
    else:
        typer.echo(render_text(report), nl=False)


def _shipped_verdict(status: Any) -> str:  # noqa: ANN401 - a ShippedStatus
    """One line: do the shipped results equal the derivation that just ran?"""
    if not status.usable:
        return f"note: shipped results not used: {status.reason}"
    from pathlib import Path

    from lyapforce.derivation import forms as _forms
    from lyapforce.derivation.codegen import module_source

    shipped = (Path(_forms.__file__).resolve().parent / _forms.SHIPPED_MODULE).read_text(encoding="utf-8")
    if module_source() == shipped:
        return "note: the shipped results equal this derivation's, form for form and verdict for verdict."
    return ("note: the shipped results DIFFER from this derivation's (another sympy version?); "
            "regenerate them with `python -m lyapforce.derivation.codegen`.")


def register(app: typer.Typer) -> None:
    """Add the ``derive`` command to ``app``.

    Parameters
    ----------
    app : typer.Typer
        The application.
    """
    app.command("derive")(derive_command)
