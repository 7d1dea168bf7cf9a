"""Math as a reader sees it: LaTeX → MathML (HTML), LaTeX → typst math (PDF), and prose.

The LaTeX strings here are lyapforce's own, never user input: the fixed equations below, the
paper's print (:mod:`lyapforce.derivation.paper`) and the derivation's forms (:mod:`lyapforce.derivation.symbolic`,
sympy's LaTeX printer). They reach the HTML through :func:`to_mathml` (latex2mathml) and the
PDF through :func:`to_typst` (a converter restricted to the LaTeX these sources emit, whose
output is typst *math* built only from the tokens it recognises). Anything that fails to
convert is shown as escaped text instead. The derivation's plain-text notes
(``sdot_n^2``, ``n^T(x - x0)``) go through :func:`prose`, which writes them with Unicode
symbols (ṡₙ², nᵀ(x − x₀); V̇ as dV/dt, because a combining dot is invisible in some browsers).
"""

from __future__ import annotations

import re
from functools import lru_cache
from xml.etree import ElementTree

from markupsafe import Markup

from lyapforce.errors import LyapforceError
from lyapforce.presentation.format import (
    prose,  # the derivation's plain-text notation in Unicode, one home
)

__all__ = ["to_mathml", "to_typst", "prose", "MathConversionError", "EQUATIONS"]

#: Fixed equations of the paper, keyed by equation number (LaTeX), as lyapforce derived them.
EQUATIONS: dict[str, str] = {
    "2": r"B(x)\ddot{x} + C(x,\dot{x})\dot{x} + g(x) = u - f",
    "8": r"f = k\, n n^{T} (x - x_0) \quad \text{while } n^{T}(x - x_0) > 0",
    "12": r"x_\infty = n\, \frac{f_{dn}}{k} + n n^{T} x_0 + (I - n n^{T})\, x_d",
    "16": (
        r"u = -k_D \dot{x} + k_P \Delta x + g(x) + f_d + k_F \Delta f"
        r" + k_I \int_0^t \Delta f\, d\tau"
    ),
    "28": r"\left\| \sum_{i=1}^{3} e_i \frac{\partial B}{\partial x_i} \right\| \le \Phi",
    "30": (
        r"P = \begin{pmatrix} B & -\rho B & 0 \\ -\rho B & k_P I + k'_F k\, n n^{T} & k_I k\, n \\"
        r" 0^{T} & k_I k\, n^{T} & \rho k_I k \end{pmatrix}"
    ),
    "37": r"\lambda_m I \le B(x) \le \lambda_M I",
    "38": (
        r"Q_{38} = \begin{pmatrix} k_D - \rho\lambda_M - \rho\Phi/2 & -\rho k_D/2 \\"
        r" -\rho k_D/2 & \rho k_P \end{pmatrix} \succ 0"
    ),
    "41": r"k_D - \rho\lambda_M - \frac{\rho\Phi}{2} > \frac{\rho k_D^{2}}{4 k_P}",
    "42": r"\rho\,(1 + k_F) > k_I",
    "43": r"k_P > \rho^{2} \lambda_M",
    "window": (
        r"\frac{k_I}{1 + k_F} < \rho < \min\left( \frac{k_D}{\lambda_M + \Phi/2 + k_D^{2}/(4 k_P)},"
        r" \sqrt{k_P/\lambda_M} \right)"
    ),
}


@lru_cache(maxsize=512)
def _convert(latex: str, display: str) -> str:
    import latex2mathml.converter

    return latex2mathml.converter.convert(latex, display=display)


_MATHML_NS = "{http://www.w3.org/1998/Math/MathML}"

#: Presentation-MathML elements the report lets through (anything else is refused).
_MATHML_ELEMENTS = frozenset(
    "math mrow mi mn mo ms mtext mspace msub msup msubsup mfrac msqrt mroot mstyle merror "
    "mpadded mphantom mfenced menclose munder mover munderover mmultiscripts mprescripts none "
    "mtable mtr mtd mlabeledtr semantics".split()
)


def _is_clean_mathml(markup: str) -> bool:
    """Whether ``markup`` is well-formed XML made of MathML elements only, with no
    event-handler or link attributes (latex2mathml does not escape everything it copies)."""
    try:
        root = ElementTree.fromstring(markup)
    except ElementTree.ParseError:
        return False
    for el in root.iter():
        tag = str(el.tag)
        if not tag.startswith(_MATHML_NS) or tag[len(_MATHML_NS):] not in _MATHML_ELEMENTS:
            return False
        for name in el.attrib:
            local = name.rsplit("}", 1)[-1].lower()
            if local.startswith("on") or local in ("href", "src"):
                return False
    return True


def to_mathml(latex: str, *, display: bool = False) -> Markup:
    """Convert LaTeX to a MathML ``<math>`` element, safe to insert into the HTML.

    The converter's output is inserted only if it parses as XML and holds nothing but
    MathML elements; otherwise the LaTeX is shown as escaped text.

    Parameters
    ----------
    latex : str
        The LaTeX source (lyapforce's own or sympy's printer output).
    display : bool
        Block (``display="block"``) instead of inline math.

    Returns
    -------
    markupsafe.Markup
        The MathML, or the escaped LaTeX in a ``<code>`` element when conversion fails.
    """
    try:
        out = _convert(latex, "block" if display else "inline")
    except Exception:  # noqa: BLE001 - latex2mathml raises assorted errors on odd input
        out = ""
    if not out or not _is_clean_mathml(out):
        return Markup("<code>{}</code>").format(latex)
    return Markup(out)


# --------------------------------------------------------------------------- LaTeX → typst math
class MathConversionError(LyapforceError, ValueError):
    """LaTeX that :func:`to_typst` does not know (the caller shows the text instead)."""


#: LaTeX commands that are a typst math symbol (or nothing).
_SYMBOLS: dict[str, str] = {
    **{g: g for g in (
        "alpha beta gamma delta epsilon zeta eta theta iota kappa lambda mu nu xi pi rho sigma "
        "tau upsilon phi chi psi omega Gamma Delta Theta Lambda Xi Pi Sigma Upsilon Phi Psi Omega"
    ).split()},
    "varepsilon": "epsilon.alt", "varphi": "phi.alt", "vartheta": "theta.alt",
    "le": "<=", "leq": "<=", "ge": ">=", "geq": ">=", "neq": "!=", "ne": "!=", "lt": "<", "gt": ">",
    "otimes": "times.o", "times": "times", "cdot": "dot.op", "succ": "succ", "succeq": "succ.eq",
    "prec": "prec", "preceq": "prec.eq", "infty": "infinity", "partial": "partial", "sum": "sum",
    "int": "integral", "dots": "dots", "ldots": "dots", "cdots": "dots.c", "quad": "quad",
    "qquad": "wide", "in": "in", "to": "->", "mid": "|", "approx": "approx", "sim": "tilde.op",
    "pm": "plus.minus", "min": "min", "max": "max", "det": "det", "log": "log", "exp": "exp",
    "|": "‖", ",": "thin", ";": "med", ":": "med", " ": "space", "!": "",
    "{": "\\{", "}": "\\}", "textstyle": "", "displaystyle": "",
    "lbrace": "\\{", "rbrace": "\\}", "Vert": "‖", "lVert": "‖", "rVert": "‖",
}
#: LaTeX accents and fonts taking one argument, and the typst function they become.
_UNARY = {"dot": "dot", "ddot": "dot.double", "hat": "hat", "bar": "overline",
          "overline": "overline", "tilde": "tilde", "vec": "arrow", "mathbf": "bold",
          "boldsymbol": "bold", "sqrt": "sqrt", "mathcal": "cal"}
_TEXT = {"text", "mathrm", "operatorname", "textrm", "mathit"}
_FRACTIONS = {"frac", "tfrac", "dfrac"}
_MATRICES = {"pmatrix": '"("', "bmatrix": '"["', "matrix": "#none", "vmatrix": '"|"'}
#: Characters copied from LaTeX into typst math as they are (anything else is refused).
_PLAIN = frozenset("+-=<>()[]|'.!*")
_TOKEN = re.compile(r"\\([A-Za-z]+|.)|([A-Za-z])|([0-9]+(?:\.[0-9]+)?)|(\s+)|(.)", re.DOTALL)


def _tokens(latex: str) -> list[tuple[str, str]]:
    out = []
    for m in _TOKEN.finditer(latex):
        cmd, letter, number, space, other = m.groups()
        if cmd is not None:
            out.append(("cmd", cmd))
        elif letter is not None:
            out.append(("atom", letter))
        elif number is not None:
            out.append(("atom", number))
        elif space is not None:
            out.append(("space", " "))
        else:
            out.append(("char", other))
    return out


class _TypstMath:
    """Recursive-descent reader of a LaTeX token list, writing typst math."""

    def __init__(self, latex: str) -> None:
        self.toks = _tokens(latex)
        self.i = 0

    def peek(self) -> tuple[str, str] | None:
        return self.toks[self.i] if self.i < len(self.toks) else None

    def take(self) -> tuple[str, str]:
        tok = self.peek()
        if tok is None:
            raise MathConversionError("unexpected end of the LaTeX")
        self.i += 1
        return tok

    def skip_space(self) -> None:
        while self.peek() is not None and self.peek()[0] == "space":
            self.i += 1

    def group(self) -> str:
        """One argument: a ``{…}`` group or a single token."""
        self.skip_space()
        kind, val = self.peek() or ("", "")
        if (kind, val) == ("char", "{"):
            self.i += 1
            return self.seq(stop="}")
        if kind == "atom" and len(val) > 1 and val.isdigit():
            # ``\tfrac12``: an argument without braces is one character, not a number.
            self.toks[self.i] = ("atom", val[1:])
            return f" {val[0]} "
        return self.seq(single=True)

    def raw_group(self) -> str:
        """The literal text of a ``{…}`` group (for ``\\text`` and environment names)."""
        self.skip_space()
        if self.take() != ("char", "{"):
            raise MathConversionError("expected '{'")
        depth, parts = 1, []
        while True:
            kind, val = self.take()
            if (kind, val) == ("char", "{"):
                depth += 1
            elif (kind, val) == ("char", "}"):
                depth -= 1
                if depth == 0:
                    return "".join(parts)
            parts.append("\\" + val if kind == "cmd" else val)

    def matrix(self, env: str) -> str:
        rows: list[list[str]] = [[]]
        while True:
            cell = self.seq(stop_cell=True)
            kind, val = self.take()
            rows[-1].append(cell.strip() or '""')
            if kind == "cmd" and val == "\\":
                rows.append([])
            elif kind == "cmd" and val == "end":
                if self.raw_group() != env:
                    raise MathConversionError(f"unbalanced environment {env}")
                break
        if rows[-1] == ['""'] and len(rows) > 1:
            rows.pop()
        width = max(len(r) for r in rows)
        body = "; ".join(", ".join(r + ['""'] * (width - len(r))) for r in rows)
        return f"mat(delim: {_MATRICES[env]}, {body})"

    def seq(self, *, stop: str = "", single: bool = False, stop_cell: bool = False) -> str:
        out: list[str] = []
        while True:
            tok = self.peek()
            if tok is None:
                if stop:
                    raise MathConversionError(f"missing '{stop}'")
                break
            kind, val = tok
            if stop and (kind, val) == ("char", stop):
                self.i += 1
                break
            if stop_cell and ((kind, val) == ("char", "&") or (kind == "cmd" and val in ("\\", "end"))):
                break
            self.i += 1
            if kind == "space":
                if not single:
                    out.append(" ")
                continue
            if kind == "char" and val in "^_":
                arg = self.group()
                out.append(f"{val}({arg})")
                continue
            out.append(self.piece(kind, val))
            if single:
                break
        return "".join(out)

    def piece(self, kind: str, val: str) -> str:
        if kind == "atom":
            return f" {val} "
        if kind == "char":
            if val == "{":
                return " " + self.seq(stop="}") + " "
            if val == "/":
                return "\\/"
            if val == ",":
                return "\\, "
            if val == "~":
                return " "
            if val in _PLAIN:
                return f" {val} " if val not in "()[]'" else val
            raise MathConversionError(f"character {val!r} is not supported")
        if val in _FRACTIONS:
            num, den = self.group(), self.group()
            return f" frac({num}, {den}) "
        if val in _UNARY:
            return f" {_UNARY[val]}({self.group()}) "
        if val in _TEXT:
            text = self.raw_group().replace("\\", "\\\\").replace('"', '\\"')
            return f' "{text}" '
        if val == "begin":
            env = self.raw_group()
            if env not in _MATRICES:
                raise MathConversionError(f"environment {env} is not supported")
            return " " + self.matrix(env) + " "
        if val in ("left", "right"):
            # typst scales matched brackets itself; ``\left.`` is an invisible delimiter
            if self.peek() == ("char", "."):
                self.i += 1
            return " "
        if val in _SYMBOLS:
            return f" {_SYMBOLS[val]} "
        raise MathConversionError(f"command \\{val} is not supported")


@lru_cache(maxsize=512)
def to_typst(latex: str) -> str:
    """Convert LaTeX to typst math (the body of ``$ … $``), for the PDF report.

    Only the LaTeX that lyapforce's sources emit is understood: Greek letters, relations,
    ``\\frac``, ``\\sqrt``, accents (``\\dot``, ``\\ddot``), ``\\mathbf``, ``\\text``,
    sub- and superscripts, ``pmatrix``/``bmatrix`` and the usual operators. The result is made
    of those tokens only (letters and numbers as atoms, text as quoted typst strings, and the
    constant ``#none`` of an undelimited matrix), so it holds no other typst code; the
    template evaluates it in math mode.

    Parameters
    ----------
    latex : str
        LaTeX math (lyapforce's own, the paper's print or sympy's printer output).

    Returns
    -------
    str
        Typst math markup.

    Raises
    ------
    MathConversionError
        On a command, environment or character the converter does not know.
    """
    body = _TypstMath(latex).seq()
    return re.sub(r"\s+", " ", body).strip()


