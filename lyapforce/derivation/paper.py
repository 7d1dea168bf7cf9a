"""The printed equations of the paper, transcribed as data (the only place they are).

S. Chiaverini and B. Siciliano, *On the stability of a force/position control scheme for
robot manipulators*. Our copy is an OCR of the print (``shared/paper/``): some layouts are
garbled and the print itself carries misprints. Nothing here is trusted:
:mod:`lyapforce.derivation.symbolic` derives every result from the model (2), the contact (6)/(8) and the
control law (16) alone and compares its result against these transcriptions.

Each :class:`PrintedEquation` holds

* ``latex`` -- the equation as the OCR gives it (LaTeX, verbatim up to whitespace);
* ``text`` -- a plain-text reading of what is printed (after the OCR repairs in ``ocr``);
* ``ocr`` -- what the OCR garbled and how it was read (empty when the text is clean);
* ``builder`` -- where meaningful, a function that builds the *printed* form as a sympy
  object from a namespace of symbols supplied by :mod:`lyapforce.derivation.symbolic` (attributes
  ``B, Binv, C, Bdot, S_e, n, I3, kp, kd, kf, ki, k, rho, lam_M, phi, xdot, e, s_n, sdot_n,
  x_d, x0, f_dn, K, Kminus, z``). A builder transcribes the print, misprints included.

This module does not import :mod:`lyapforce.derivation.symbolic`; builders receive their symbols.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import sympy as sp

__all__ = ["PrintedEquation", "PRINTED", "LEGIBLE_38", "printed", "build_printed"]

#: Builder of the two legible entries of the garbled 2x2 matrix in (38).
LEGIBLE_38: Callable[[Any], tuple[sp.Expr, sp.Expr]]


@dataclass(frozen=True)
class PrintedEquation:
    """One numbered equation as printed in the paper.

    Attributes
    ----------
    eq : str
        Equation number, e.g. ``"27"``.
    latex : str
        The OCR's LaTeX for the equation.
    text : str
        Plain-text reading of the printed equation (misprints kept, OCR damage repaired as
        described in ``ocr``).
    kind : str
        ``"input"`` (model or control law taken as given), ``"definition"``, ``"result"``
        (something the paper derives), ``"assumption"`` or ``"condition"`` ((41)-(43)).
    ocr : str
        What the OCR garbled and how we read it; empty when clean.
    builder : callable or None
        ``builder(ns) -> sympy object`` building the printed form from a symbol namespace.
    """

    eq: str
    latex: str
    text: str
    kind: str
    ocr: str = ""
    builder: Callable[[Any], Any] | None = None


# --------------------------------------------------------------------------- builders
def _ks(ns: Any) -> sp.Matrix:
    """k_P I + k'_F k n n^T with k'_F = 1 + k_F, as printed below (27)."""
    return ns.kp * ns.I3 + (1 + ns.kf) * ns.k * ns.n * ns.n.T


def _b12(ns: Any) -> sp.Matrix:
    return ns.Kminus * (ns.f_dn * ns.n + ns.K * ns.x0) + (ns.I3 - ns.Kminus * ns.K) * ns.x_d


def _b13(ns: Any) -> sp.Matrix:
    return ns.K * (_b12(ns) - ns.x0)


def _b14(ns: Any) -> sp.Matrix:
    return ns.n * ns.n.T / ns.k


def _b15(ns: Any) -> tuple[sp.Matrix, sp.Matrix]:
    return ns.K * ns.Kminus, ns.Kminus * ns.K


def _b27(ns: Any) -> sp.Matrix:
    z3 = sp.zeros(3, 3)
    z31 = sp.zeros(3, 1)
    return sp.BlockMatrix(
        [
            [-ns.Binv * (ns.C + ns.kd * ns.I3), ns.Binv * _ks(ns), ns.ki * ns.k * ns.Binv * ns.n],
            [-ns.I3, z3, z31],
            [z31.T, ns.n.T, sp.zeros(1, 1)],
        ]
    ).as_explicit()


def _b30(ns: Any) -> sp.Matrix:
    z31 = sp.zeros(3, 1)
    return sp.BlockMatrix(
        [
            [ns.B, -ns.rho * ns.B, z31],
            [-ns.rho * ns.B, _ks(ns), ns.ki * ns.k * ns.n],
            [z31.T, ns.ki * ns.k * ns.n.T, sp.Matrix([[ns.rho * ns.ki * ns.k]])],
        ]
    ).as_explicit()


def _b32(ns: Any) -> sp.Matrix:
    """(32) as read column by column from the garbled OCR layout."""
    ks = _ks(ns)
    ck = ns.C + ns.kd * ns.I3
    return sp.BlockMatrix(
        [
            [-ck + ns.rho * ns.B, ks, ns.ki * ns.k * ns.n],
            [ns.rho * ck - ks, -ns.rho * ks + ns.ki * ns.k * ns.n * ns.n.T, -ns.rho * ns.ki * ns.k * ns.n],
            [-ns.ki * ns.k * ns.n.T, ns.rho * ns.ki * ns.k * ns.n.T, sp.zeros(1, 1)],
        ]
    ).as_explicit()


def _b33(ns: Any) -> sp.Matrix:
    z3 = sp.zeros(3, 3)
    z31 = sp.zeros(3, 1)
    half = sp.Rational(1, 2)
    return sp.BlockMatrix(
        [
            [half * ns.Bdot, -ns.rho / 2 * ns.Bdot, z31],
            [-ns.rho / 2 * ns.Bdot, z3, z31],
            [z31.T, z31.T, sp.zeros(1, 1)],
        ]
    ).as_explicit()


def _q(a: sp.Matrix, m: sp.Matrix, b: sp.Matrix) -> sp.Expr:
    return (a.T * m * b)[0, 0]


def _b34(ns: Any) -> sp.Expr:
    v, e = ns.xdot, ns.e
    return (
        _q(v, -ns.kd * ns.I3 + ns.rho * ns.B, v)
        + ns.rho * _q(e, ns.kd * ns.I3 + ns.C - ns.Bdot, v)
        + _q(e, ns.ki * ns.k * ns.n * ns.n.T - ns.rho * _ks(ns), e)
    )


def _b35(ns: Any) -> sp.Matrix:
    """Left-hand side (C - Bdot) xdot of (35); the right-hand side needs B(x) (built in symbolic)."""
    return (ns.C - ns.Bdot) * ns.xdot


def _b36(ns: Any) -> sp.Expr:
    v, e = ns.xdot, ns.e
    return (
        -_q(v, ns.kd * ns.I3 - ns.rho * ns.B, v)
        + ns.rho * ns.kd * _q(e, ns.I3, v)
        - ns.rho / 2 * _q(v, ns.S_e, v)
        - ns.rho * ns.kp * _q(e, ns.I3, e)
        - ns.k * (ns.rho * (1 + ns.kf) - ns.ki) * ns.s_n**2  # printed: s_n^2
    )


def _b38_tail(ns: Any) -> sp.Expr:
    """The legible tail of (38): the s_n^2 term (the 2x2 matrix before it is garbled)."""
    return -ns.k * (ns.rho * (1 + ns.kf) - ns.ki) * ns.s_n**2


def _b38_entries(ns: Any) -> tuple[sp.Expr, sp.Expr]:
    """The two legible entries of the garbled matrix of (38) (scalar factors of I).

    Parameters
    ----------
    ns : object
        Symbol namespace (see the module docstring).
    """
    return ns.kd - ns.rho * ns.lam_M - ns.rho * ns.phi / 2, -(ns.rho * ns.kd / 2)


def _b39(ns: Any) -> sp.Expr:
    v, e = ns.xdot, ns.e
    return (
        _q(v, ns.B, v) / 2
        - ns.rho * _q(v, ns.B, e)
        + ns.kp * _q(e, ns.I3, e) / 2
        + (1 + ns.kf) * ns.k * ns.s_n**2 / 2  # printed: s_n^2
        + ns.ki * ns.k * ns.s_n * ns.sdot_n
        + ns.rho / 2 * ns.ki * ns.k * ns.s_n**2
    )


def _b40(ns: Any) -> sp.Expr:
    w = sp.Matrix.vstack(ns.xdot, ns.e)
    p1 = sp.BlockMatrix([[ns.B, -ns.rho * ns.B], [-ns.rho * ns.B, ns.kp * ns.I3]]).as_explicit()
    s = sp.Matrix([ns.s_n, ns.sdot_n])
    p2 = sp.Matrix([[ns.rho * ns.ki, ns.ki], [ns.ki, 1 + ns.kf]])
    return _q(w, p1, w) / 2 + ns.k / 2 * _q(s, p2, s)


def _b41(ns: Any) -> sp.Rel:
    return sp.StrictGreaterThan(
        ns.kd - ns.rho * ns.lam_M - ns.rho * ns.phi / 2, ns.rho * ns.kd**2 / (4 * ns.kp)
    )


def _b42(ns: Any) -> sp.Rel:
    return sp.StrictGreaterThan(ns.rho * (1 + ns.kf), ns.ki)


def _b43(ns: Any) -> sp.Rel:
    return sp.StrictGreaterThan(ns.kp, ns.rho**2 * ns.lam_M**2)  # printed: lambda_M squared


# --------------------------------------------------------------------------- the print
_KS = "k_P I + k'_F k n n^T"

PRINTED: dict[str, PrintedEquation] = {
    p.eq: p
    for p in (
        PrintedEquation(
            "12",
            r"\mathbf{x}_\infty = \mathbf{K}^{-1} (\mathbf{f}_d + \mathbf{K} \mathbf{x}_0) + (\mathbf{I} - \mathbf{K}^{-1} \mathbf{K}) \mathbf{x}_d",
            "x_inf = K^- (f_d + K x0) + (I - K^- K) x_d",
            "result",
            "OCR prints K^{-1}; K has rank 1 and no inverse: the text below (14) names the "
            "generalised inverse K^-, read as K^-.",
            _b12,
        ),
        PrintedEquation("13", r"f_{\infty} = K(x_{\infty} - x_0) = f_d", "f_inf = K (x_inf - x0) = f_d", "result", "", _b13),
        PrintedEquation(
            "14",
            r"K^{-} = R \text{diag}(0, 0, 1/k) R^T = (1/k)nn^T",
            "K^- = R diag(0, 0, 1/k) R^T = (1/k) n n^T",
            "result",
            "",
            _b14,
        ),
        PrintedEquation(
            "15",
            r"KK^{-} = K^{-}K = R \text{diag}(0, 0, 1) R^T = nn^T",
            "K K^- = K^- K = R diag(0, 0, 1) R^T = n n^T",
            "result",
            "",
            _b15,
        ),
        PrintedEquation(
            "16",
            r"u = -K_D \dot{x} + K_P \Delta x + g(x) + f_d + K_F \Delta f + K_I \int_0^t \Delta f d\tau",
            "u = -K_D xdot + K_P dx + g(x) + f_d + K_F df + K_I int_0^t df dtau",
            "input",
        ),
        PrintedEquation("17", r"e = x_{\infty} - x", "e = x_inf - x", "definition"),
        PrintedEquation(
            "18",
            r"e = (I - K^{-}K) \Delta x + K^{-} \Delta f = \Delta x + K_P^{-1} d",
            "e = (I - K^- K) dx + K^- df = dx + K_P^-1 d",
            "result",
        ),
        PrintedEquation(
            "19", r"d = K_P K^{-} (f_d + K(x_0 - x_d))", "d = K_P K^- (f_d + K (x0 - x_d)), constant", "definition"
        ),
        PrintedEquation("20", r"K^{-} K e = K^{-} \Delta f", "K^- K e = K^- df", "result"),
        PrintedEquation("21", r"\dot{e} = -\dot{x}", "edot = -xdot", "result"),
        PrintedEquation(
            "22",
            r"s = R^T \left(\int_0^t K^{-} \Delta f d\tau - K_I^{-1} K^{-} d \right)",
            "s = R^T (int_0^t K^- df dtau - K_I^-1 K^- d)",
            "definition",
        ),
        PrintedEquation("23", r"s = (0 \ 0 \ s_n)^T", "s = (0, 0, s_n)^T", "result"),
        PrintedEquation("24", r"\dot{s}_n = n^T e", "sdot_n = n^T e", "result"),
        PrintedEquation("25", r"z = (\dot{x} \ e \ s_n)^T", "z = (xdot, e, s_n)", "definition"),
        PrintedEquation("26", r"\dot{z} = Fz", "zdot = F z", "result"),
        PrintedEquation(
            "27",
            r"F = \begin{pmatrix} -B^{-1}(C + k_D I) & B^{-1}(k_P I + k'_F k n n^T) & k_I k B^{-1} n \\ -I & 0 & 0 \\ 0^T & n^T & 0 \end{pmatrix}",
            f"F = [[-B^-1 (C + k_D I), B^-1 ({_KS}), k_I k B^-1 n], [-I, O, 0], [0^T, n^T, 0]], k'_F = 1 + k_F",
            "result",
            "",
            _b27,
        ),
        PrintedEquation(
            "28",
            r"\left\| \sum_{i=1}^3 \epsilon_i \frac{\partial \mathbf{B}}{\partial x_i} \right\| \leq \Phi < \infty",
            "|| sum_i e_i dB/dx_i || <= Phi < inf",
            "assumption",
            "OCR prints epsilon_i; it is e_i, the components of e (17), as in (36).",
        ),
        PrintedEquation("29", r"V = \frac{1}{2} \mathbf{z}^T \mathbf{P} \mathbf{z}", "V = 1/2 z^T P z", "definition"),
        PrintedEquation(
            "30",
            r"\mathbf{P} = \begin{pmatrix} \mathbf{B} & -\rho \mathbf{B} & \mathbf{0} \\ -\rho \mathbf{B} & k_P \mathbf{I} + k'_F k \mathbf{n} \mathbf{n}^T & k_I k \mathbf{n} \\ \mathbf{0}^T & k_I k \mathbf{n}^T & \rho k_I k \end{pmatrix}",
            f"P = [[B, -rho B, 0], [-rho B, {_KS}, k_I k n], [0^T, k_I k n^T, rho k_I k]]",
            "definition",
            "",
            _b30,
        ),
        PrintedEquation(
            "31",
            r"\dot{V} = \mathbf{z}^T \left(\mathbf{P} \mathbf{F} + \frac{1}{2} \dot{\mathbf{P}} \right) \mathbf{z}",
            "Vdot = z^T (P F + 1/2 Pdot) z",
            "result",
        ),
        PrintedEquation(
            "32",
            r"\mathbf{P} \mathbf{F} = \begin{pmatrix} -(\mathbf{C} + k_D \mathbf{I}) + \rho \mathbf{B} & & \\ \rho(\mathbf{C} + k_D \mathbf{I}) - (k_P \mathbf{I} + k'_F k \mathbf{n} \mathbf{n}^T) & & \\ -k_I k \mathbf{n}^T & & \\ & k_P \mathbf{I} + k'_F k \mathbf{n} \mathbf{n}^T & k_I k \mathbf{n} \\ -\rho(k_P \mathbf{I} + k'_F k \mathbf{n} \mathbf{n}^T) + k_I k \mathbf{n} \mathbf{n}^T & & -\rho k_I k \mathbf{n} \\ & \rho k_I k \mathbf{n}^T & 0 \end{pmatrix}",
            f"P F = [[-(C + k_D I) + rho B, {_KS}, k_I k n], [rho (C + k_D I) - ({_KS}), "
            f"-rho ({_KS}) + k_I k n n^T, -rho k_I k n], [-k_I k n^T, rho k_I k n^T, 0]]",
            "result",
            "OCR scattered the 3x3 block layout over six rows; every entry is legible and was "
            "reassembled column by column (column 1: three entries, column 2: three, column 3: three).",
            _b32,
        ),
        PrintedEquation(
            "33",
            r"\frac{1}{2} \dot{\mathbf{P}} = \begin{pmatrix} (1/2) \dot{\mathbf{B}} & -(\rho/2) \dot{\mathbf{B}} & \mathbf{0} \\ -(\rho/2) \dot{\mathbf{B}} & \mathbf{0} & \mathbf{0} \\ \mathbf{0}^T & \mathbf{0}^T & 0 \end{pmatrix}",
            "1/2 Pdot = [[Bdot/2, -rho/2 Bdot, 0], [-rho/2 Bdot, O, 0], [0^T, 0^T, 0]]",
            "result",
            "",
            _b33,
        ),
        PrintedEquation(
            "34",
            r"\dot{V} = \dot{\mathbf{x}}^T (-k_D \mathbf{I} + \rho \mathbf{B}) \dot{\mathbf{x}} + \rho \mathbf{e}^T (k_D \mathbf{I} + \mathbf{C} - \dot{\mathbf{B}}) \dot{\mathbf{x}} + \mathbf{e}^T (k_I k \mathbf{n} \mathbf{n}^T - \rho(k_P \mathbf{I} + k'_F k \mathbf{n} \mathbf{n}^T)) \mathbf{e}",
            f"Vdot = xdot^T (-k_D I + rho B) xdot + rho e^T (k_D I + C - Bdot) xdot + e^T (k_I k n n^T - rho ({_KS})) e",
            "result",
            "",
            _b34,
        ),
        PrintedEquation(
            "35",
            r"(\mathbf{C} - \dot{\mathbf{B}}) \dot{\mathbf{x}} = -\frac{1}{2} \frac{\partial (\dot{\mathbf{x}}^T \mathbf{B} \dot{\mathbf{x}})}{\partial \mathbf{x}}",
            "(C - Bdot) xdot = -1/2 d(xdot^T B xdot)/dx",
            "result",
            "",
            _b35,
        ),
        PrintedEquation(
            "36",
            r"\dot{V} = -\dot{\mathbf{x}}^T (k_D \mathbf{I} - \rho \mathbf{B}) \dot{\mathbf{x}} + \rho k_D \mathbf{e}^T \dot{\mathbf{x}} - \frac{\rho}{2} \dot{\mathbf{x}}^T \left(\sum_{i=1}^3 \epsilon_i \frac{\partial \mathbf{B}}{\partial x_i} \right) \dot{\mathbf{x}} - \rho k_P \mathbf{e}^T \mathbf{e} - k(\rho k'_F - k_I) s_n^2",
            "Vdot = -xdot^T (k_D I - rho B) xdot + rho k_D e^T xdot - rho/2 xdot^T (sum_i e_i dB/dx_i) xdot "
            "- rho k_P e^T e - k (rho k'_F - k_I) s_n^2",
            "result",
            "OCR prints epsilon_i for e_i.",
            _b36,
        ),
        PrintedEquation(
            "37",
            r"\lambda_m \mathbf{I} \leq \mathbf{B} \leq \lambda_M \mathbf{I}",
            "lambda_m I <= B <= lambda_M I",
            "assumption",
        ),
        PrintedEquation(
            "38",
            r"\dot{V} \leq -(\dot{\mathbf{x}}^T \quad \mathbf{e}^T) \begin{pmatrix} (k_D - \rho \lambda_M - \rho \Phi/2) \mathbf{I} & \\ & -(\rho k_D/2) \mathbf{I} \end{pmatrix} \begin{pmatrix} \dot{\mathbf{x}} \\ \mathbf{e} \end{pmatrix} - k(\rho k'_F - k_I) s_n^2",
            "Vdot <= -(xdot, e)^T [[(k_D - rho lambda_M - rho Phi/2) I, ?], [?, -(rho k_D/2) I ?]] (xdot, e) "
            "- k (rho k'_F - k_I) s_n^2",
            "result",
            "OCR garbled the 2x2 block matrix: only two entries survive, (k_D - rho lambda_M - rho Phi/2) I "
            "and -(rho k_D/2) I, placed on the diagonal; the off-diagonal pair and the rho k_P I entry "
            "are lost. Only the s_n^2 tail can be compared as printed.",
            _b38_tail,
        ),
        PrintedEquation(
            "39",
            r"V = \frac{1}{2} \dot{\mathbf{x}}^T \mathbf{B} \dot{\mathbf{x}} - \rho \dot{\mathbf{x}}^T \mathbf{B} \mathbf{e} + \frac{1}{2} k_P \mathbf{e}^T \mathbf{e} + \frac{1}{2} k'_F k s_n^2 + k_I k s_n \dot{s}_n + \frac{\rho}{2} k_I k s_n^2",
            "V = 1/2 xdot^T B xdot - rho xdot^T B e + 1/2 k_P e^T e + 1/2 k'_F k s_n^2 + k_I k s_n sdot_n "
            "+ rho/2 k_I k s_n^2",
            "result",
            "",
            _b39,
        ),
        PrintedEquation(
            "40",
            r"V = \frac{1}{2} (\dot{\mathbf{x}}^T \quad \mathbf{e}^T) \begin{pmatrix} \mathbf{B} & -\rho \mathbf{B} \\ -\rho \mathbf{B} & k_P \mathbf{I} \end{pmatrix} \begin{pmatrix} \dot{\mathbf{x}} \\ \mathbf{e} \end{pmatrix} + \frac{k}{2} (s_n \quad \dot{s}_n) \begin{pmatrix} \rho k_I & k_I \\ k_I & k'_F \end{pmatrix} \begin{pmatrix} s_n \\ \dot{s}_n \end{pmatrix}",
            "V = 1/2 (xdot, e)^T [[B, -rho B], [-rho B, k_P I]] (xdot, e) + k/2 (s_n, sdot_n) "
            "[[rho k_I, k_I], [k_I, k'_F]] (s_n, sdot_n)",
            "result",
            "",
            _b40,
        ),
        PrintedEquation(
            "41",
            r"k_D - \rho\lambda_M - \rho\Phi/2 > \rho k_D^2/4k_P",
            "k_D - rho lambda_M - rho Phi/2 > rho k_D^2 / (4 k_P)",
            "condition",
            "Printed rho k_D^2/4k_P is read as rho k_D^2 / (4 k_P), the only dimensionally consistent reading.",
            _b41,
        ),
        PrintedEquation("42", r"\rho(1 + k_F) > k_I", "rho (1 + k_F) > k_I", "condition", "", _b42),
        PrintedEquation(
            "43", r"k_P > \rho^2\lambda_M^2", "k_P > rho^2 lambda_M^2", "condition", "", _b43
        ),
    )
}


LEGIBLE_38 = _b38_entries


def printed(eq: str) -> PrintedEquation:
    """The transcription of equation ``eq``.

    Parameters
    ----------
    eq : str
        Equation number, ``"12"`` to ``"43"``.

    Returns
    -------
    PrintedEquation

    Raises
    ------
    KeyError
        If the equation is not transcribed.
    """
    return PRINTED[eq]


def build_printed(eq: str, ns: Any) -> Any:
    """Build the printed form of equation ``eq`` as a sympy object.

    Parameters
    ----------
    eq : str
        Equation number with a builder (see :data:`PRINTED`).
    ns : object
        Namespace of sympy symbols and matrices (see the module docstring).

    Returns
    -------
    sympy object
        Matrix, expression, relational or tuple of matrices, as printed.

    Raises
    ------
    KeyError
        If equation ``eq`` has no builder.
    """
    builder = PRINTED[eq].builder
    if builder is None:
        raise KeyError(f"equation ({eq}) has no sympy builder")
    return builder(ns)
