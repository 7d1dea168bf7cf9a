"""LaTeX → MathML for the HTML report (latex2mathml), and the fixed equations a report shows.

The LaTeX strings here are lyapforce's own, never user input. Strings that come from the
symbolic module (sympy's LaTeX printer) go through :func:`to_mathml` too; anything that
fails to convert is shown as escaped text instead.
"""

from __future__ import annotations

from functools import lru_cache
from xml.etree import ElementTree

from markupsafe import Markup

__all__ = ["to_mathml", "EQUATIONS"]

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
