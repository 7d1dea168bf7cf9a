"""``lyapforce derive``: the symbolic rebuild of the proof, its errata table, LaTeX or JSON.

A thin layer over :func:`lyapforce.symbolic.derive`. Text output (rich) by default;
``--latex`` prints a LaTeX fragment (the derived conditions, rho window, blocks and the
equation table); ``--json`` prints :meth:`~lyapforce.symbolic.Derivation.to_document`.
"""

from __future__ import annotations

import io

import sympy as sp
import typer
from rich.console import Console
from rich.table import Table

from ..symbolic import Derivation, derive, rho_window_text
from ._common import emit_json, fail, guarded

__all__ = ["register", "derive_command", "render_text", "render_latex"]


def render_text(d: Derivation, *, width: int = 160) -> str:
    """Summary and errata table as text (rich, no colour).

    Parameters
    ----------
    d : Derivation
        The derivation to print.
    width : int
        Console width in characters.

    Returns
    -------
    str
    """
    buf = io.StringIO()
    con = Console(file=buf, width=width, no_color=True, highlight=False, markup=False, emoji=False)
    n_ok = sum(p.holds for p in d.proofs)
    con.print(
        "Symbolic rebuild of Chiaverini & Siciliano's proof from (2), (6)/(8) and (16) alone: "
        "general symmetric B(x), its Christoffel C, a general unit normal n (n^T n = 1 by reduction)."
    )
    con.print(f"identities proven (residual reduced to 0): {n_ok}/{len(d.proofs)}; derivation took {d.seconds:.2f} s")
    con.print("")
    con.print("derived sufficient conditions (Schur complements of the 2x2 blocks of (38) and (40)):")
    for eq, cc in d.condition_checks.items():
        verdict = "agrees with print" if cc.agrees else f"DIFFERS from print: {sp.sstr(cc.printed.lhs)} > {sp.sstr(cc.printed.rhs)}"
        con.print(f"  ({eq}) {sp.sstr(cc.derived.lhs)} > {sp.sstr(cc.derived.rhs)}   [{verdict}]")
        con.print(f"        from {cc.origin}")
    con.print(f"  rho window: {rho_window_text(d.rho_window)}")
    con.print(f"  sdot_n^2 coefficient in (36)/(38): {sp.sstr(d.sdot_coefficient)}")
    con.print("")
    table = Table(title="errata: printed vs derived, eqs. (12)-(43)", show_lines=True)
    for col, kw in (("eq", {"no_wrap": True}), ("verdict", {"no_wrap": True}), ("printed", {"ratio": 3}),
                    ("derived", {"ratio": 3}), ("note / assumption", {"ratio": 4})):
        table.add_column(col, **kw)
    for c in d.equations:
        note = c.note + (f"\nassumes: {c.assumption}" if c.assumption else "")
        table.add_row(f"({c.eq})", "agrees" if c.agrees else "DIFFERS", c.printed, c.derived, note)
    con.print(table)
    differs = [c.eq for c in d.equations if not c.agrees]
    con.print(f"differing from the print: {', '.join(f'({e})' for e in differs) or 'none'}")
    return buf.getvalue()


def _tex_escape(text: str) -> str:
    for a, b in (("\\", r"\textbackslash{}"), ("&", r"\&"), ("%", r"\%"), ("$", r"\$"), ("#", r"\#"),
                 ("_", r"\_"), ("{", r"\{"), ("}", r"\}"), ("^", r"\^{}"), ("~", r"\~{}")):
        text = text.replace(a, b)
    return text


def render_latex(d: Derivation) -> str:
    """LaTeX fragment: derived conditions, rho window, blocks and the errata table.

    Parameters
    ----------
    d : Derivation
        The derivation to print.

    Returns
    -------
    str
        Needs ``amsmath`` and ``longtable``.
    """
    out = [r"% lyapforce derive --latex", r"\begin{align}"]
    rows = []
    for eq, cc in d.condition_checks.items():
        rows.append(rf"  {sp.latex(cc.derived)} \tag{{{eq}}}")
    out.append(" \\\\\n".join(rows))
    out += [r"\end{align}", r"\begin{equation*}"]
    lo = r",\ ".join(sp.latex(v) for v in d.rho_window.lower.values())
    hi = r",\ ".join(sp.latex(v) for v in d.rho_window.upper.values())
    out.append(rf"  \max\left({lo}\right) < \rho < \min\left({hi}\right)")
    out += [r"\end{equation*}", r"\begin{gather*}"]
    out.append(
        rf"  Q_{{38}} = {sp.latex(d.blocks['Q38'])},\quad P_{{40,xe}}(\beta) = {sp.latex(d.blocks['P40_xe'])},"
        rf"\quad P_{{40,s}} = {sp.latex(d.blocks['P40_s'])},\quad k(\rho k'_F - k_I) = {sp.latex(d.sdot_coefficient)}"
    )
    out += [r"\end{gather*}", r"\begin{longtable}{llp{0.3\textwidth}p{0.3\textwidth}p{0.25\textwidth}}",
            r"eq & verdict & printed & derived & note \\ \hline"]
    for c in d.equations:
        out.append(
            rf"({c.eq}) & {'agrees' if c.agrees else 'DIFFERS'} & ${c.printed_latex}$ & ${c.derived_latex}$ & "
            rf"{_tex_escape(c.note)} \\"
        )
    out.append(r"\end{longtable}")
    return "\n".join(out) + "\n"


@guarded
def derive_command(
    latex: bool = typer.Option(False, "--latex", help="Print LaTeX instead of the table."),
    json_out: bool = typer.Option(False, "--json", help="Print the derivation document as JSON."),
) -> None:
    """Rebuild the paper's proof symbolically and print the errata table (printed vs derived)."""
    if latex and json_out:
        fail("--latex and --json are exclusive; choose one.")
    d = derive()
    if json_out:
        emit_json(d.to_document())
    elif latex:
        typer.echo(render_latex(d), nl=False)
    else:
        typer.echo(render_text(d), nl=False)


def register(app: typer.Typer) -> None:
    """Add the ``derive`` command to ``app``.

    Parameters
    ----------
    app : typer.Typer
        The application.
    """
    app.command("derive")(derive_command)
