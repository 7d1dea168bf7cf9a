"""Generate ``lyapforce/derivation/_derived.py``: the derivation's numeric forms and report, as source.

Run ``python -m lyapforce.derivation.codegen`` after any change to the derivation (``symbolic.py``,
``paper.py`` or this file); a test fails until the shipped module equals what this module
generates from a fresh :func:`lyapforce.derivation.symbolic.derive`. The generated module holds

* ``SOURCE_HASH``: :func:`lyapforce.derivation.forms.source_hash` of the source it was generated from;
* ``FORMS``: ``key -> (name, kind, where, shape, function)``, each function the numpy source
  of one lambdified form, printed by sympy's ``NumPyPrinter`` exactly as ``sympy.lambdify``
  prints it (common subexpressions eliminated as with ``cse=True``, except for the affine
  parts of :func:`affine_parts`, which the synthesis always lambdified without);
* ``LAWS``: ``key -> (name, parameters, function)``, the control laws the simulation runs
  (:data:`LAW_TABLE`), each a plain function of floats and sequences of floats (no numpy, no
  sympy; numba compiles the same function for the compiled core), and ``LAWS_HASH``, the
  SHA-256 of their source;
* ``REPORT``: :func:`report_of` of the derivation (the document of ``derive --json`` and the
  LaTeX strings of ``derive --latex``), every verdict as the derivation computed it.

This module imports sympy; it runs only when generating, or when the shipped results cannot
be used (:func:`lyapforce.derivation.forms.shipped_status`) and the derivation runs in process.
"""

from __future__ import annotations

import functools
import hashlib
import pprint
import sys
from pathlib import Path
from typing import Any

import sympy as sp
from sympy.printing.c import C99CodePrinter
from sympy.printing.numpy import NumPyPrinter

from lyapforce.derivation import forms as _forms
from lyapforce.derivation.forms import NumericForm, NumericForms
from lyapforce.derivation.symbolic import (
    SYMBOLS,
    Derivation,
    DerivationError,
    _argument_table,
    _make_symbols,
    derive,
)
from lyapforce.runtime.io import atomic_write

__all__ = [
    "AFFINE_GAINS", "COMPONENT_LAWS", "LAW_TABLE", "SIX_DOF_FORMS", "affine_parts", "law_component", "form_table", "derived_forms", "law_sources", "laws_hash",
    "CORE_C_LAWS", "core_c_source", "derived_laws", "report_of", "module_source", "write_module", "main",
]

#: The control laws generated for the simulation: key -> (derivation object, what it is,
#: parameters in call order). A scalar parameter is a float; ``x``, ``xdot``, ``x_d``, ``f_d``
#: (the force set point), ``f`` (the measured force), ``w`` (the force integral), ``g_Q``,
#: ``b_Q`` (``C_Q q̇ + g_Q``) and ``Jdot_qd`` (``J̇ q̇``) are sequences of 3 floats, read as
#: ``x[i]``; ``J`` and ``B_Q`` are 3x3, read as ``J[i][j]`` (a numpy array or nested lists).
#: ``T`` is the sample period (s), ``g`` the gravity term g(x) in operational space. The torque
#: laws return the joint torque as a tuple of 3 floats; the laws of :data:`COMPONENT_LAWS`
#: return one component (u_i of (16); the force integral after one sample period; ũ_i of (11)).
LAW_TABLE: dict[str, tuple[str, str, tuple[str, ...]]] = {
    "paper": ("tau_16", "joint torque of the law (16), J^T (u - g) + g_Q",
              ("kp", "kd", "kf", "ki", "x", "xdot", "x_d", "f_d", "f", "w", "J", "g_Q")),
    "full": ("tau_9", "joint torque of full compensation (9) with the input (11)",
             ("kp", "kd", "kf", "ki", "m_d", "x", "xdot", "x_d", "f_d", "f", "w", "J", "B_Q", "b_Q", "Jdot_qd")),
    "component": ("law_16", "u_i of the law (16), one component (arguments scalars or arrays)",
                  ("kp", "kd", "kf", "ki", "x", "xdot", "x_d", "f_d", "f", "w", "g")),
    "integral": ("integral_16", "digital update of the force integral of (16), w_i + T (f_d,i - f_i)",
                 ("T", "w", "f_d", "f")),
    "input": ("law_11", "ũ_i of the input (11) of full compensation, one component (arguments scalars or arrays)",
              ("kp", "kd", "kf", "ki", "x", "xdot", "x_d", "f_d", "f", "w")),
}

#: The laws of :data:`LAW_TABLE` written per component: their vector parameters are one
#: component (a float, or a numpy array of them: the functions broadcast), checked by
#: :func:`law_component` to act component by component (scalar gains), so the same function
#: serves m = 3, m = 6 and vectorised runs.
COMPONENT_LAWS: tuple[str, ...] = ("component", "integral", "input")

#: Scalar (non-component) parameters of the laws.
_LAW_SCALARS: tuple[str, ...] = ("kp", "kd", "kf", "ki", "m_d", "T")

#: The gains in which the blocks are affine, in the order of the parts ``c_0, c_kp, c_kd,
#: c_kf, c_ki`` of :func:`affine_parts`.
AFFINE_GAINS: tuple[str, ...] = ("kp", "kd", "kf", "ki")

#: Forms lambdified without common-subexpression elimination (as the synthesis always did
#: for them), by key prefix.
_NO_CSE_PREFIXES: tuple[str, ...] = ("affine ",)


def _zero(expr: Any) -> bool:
    """Exact zero test for a rational expression (numerator of the combined fraction)."""
    return sp.expand(sp.together(expr).as_numer_denom()[0]) == 0


def affine_parts(d: Derivation) -> dict[str, sp.Matrix]:
    """Each 2x2 block of the derivation split into its affine parts in the gains.

    ``M = c_0 + c_kp k_P + c_kd k_D + c_kf k_F + c_ki k_I`` with every ``c`` a function of
    ρ, λ_M, Φ, β only: the data of the synthesis' linear matrix inequalities. Besides the
    blocks ``"Q38"``, ``"P40_xe"``, ``"P40_s"``, ``"Q38_scaled"`` is (38) in the coordinates
    (ẋ, ρe), ``D⁻¹ Q38 D⁻¹`` with ``D = diag(1, ρ)`` (its λ_min is the scaled dissipation
    margin).

    Parameters
    ----------
    d : Derivation
        The derivation.

    Returns
    -------
    dict of str to sympy Matrix
        Block name -> the five 2x2 parts stacked into a 10x2 matrix.

    Raises
    ------
    DerivationError
        If a block is not a symmetric 2x2 matrix or not affine in the gains (it could not
        enter a semidefinite program).
    """
    gains = [SYMBOLS[n] for n in AFFINE_GAINS]
    rho = SYMBOLS["rho"]
    blocks: dict[str, Any] = {name: sp.Matrix(M) for name, M in d.blocks.items()}
    Dinv = sp.diag(1, 1 / rho)
    blocks["Q38_scaled"] = (Dinv * blocks["Q38"] * Dinv).applyfunc(sp.expand)
    out: dict[str, sp.Matrix] = {}
    zero = dict.fromkeys(gains, 0)
    for name, M in blocks.items():
        if M.shape != (2, 2) or not all(_zero(M[i, j] - M[j, i]) for i in range(2) for j in range(2)):
            raise DerivationError(f"block {name} of the derivation is not a symmetric 2x2 matrix.")
        parts = []
        for part in range(len(gains) + 1):
            C = sp.zeros(2, 2)
            for i in range(2):
                for j in range(2):
                    e = sp.expand(M[i, j])
                    for g1 in gains:
                        for g2 in gains:
                            if not _zero(sp.diff(e, g1, g2)):
                                raise DerivationError(f"block {name}[{i},{j}] is not affine in the gains.")
                    C[i, j] = e.subs(zero) if part == 0 else sp.diff(e, gains[part - 1])
            parts.append(C)
        out[name] = sp.Matrix.vstack(*parts)
    return out


def form_table(d: Derivation, *, whole_arm: bool = True) -> list[tuple[str, str, Any, str]]:
    """Every numeric form of the derivation: ``(key, name, expression, kind)``.

    The keys are those documented in :class:`lyapforce.derivation.forms.NumericForms`.

    Parameters
    ----------
    d : Derivation
        The derivation (:func:`lyapforce.derivation.symbolic.derive`).
    whole_arm : bool
        Include the m = 6 forms of :data:`SIX_DOF_FORMS` (their derivation,
        :func:`lyapforce.derivation.general.derive_general`, runs here).

    Returns
    -------
    list of tuple
        In a fixed order.
    """
    o = d.objects
    out: list[tuple[str, str, Any, str]] = []
    for eq, r in d.conditions.items():
        out.append((f"condition {eq}", f"condition ({eq})", r.lhs - r.rhs, "condition"))
    for eq, r in d.conditions.items():
        out.append((f"slack {eq}", f"slack of ({eq})", r.lhs - r.rhs, "value"))
    for eq, b in d.rho_window.lower.items():
        out.append((f"rho_lower {eq}", f"rho lower bound ({eq})", b, "value"))
    for eq, b in d.rho_window.upper.items():
        out.append((f"rho_upper {eq}", f"rho upper bound ({eq})", b, "value"))
    for name, m in d.blocks.items():
        out.append((f"block {name}", name, m, "matrix"))
    out.append(("sdot_coefficient", "sdot_n^2 coefficient", d.sdot_coefficient, "value"))
    out.append(("F0", "F0, eq. (27) at xdot = 0", o["F0"], "matrix"))
    out.append(("P", "P, eq. (30)", o["P"], "matrix"))
    out.append(("V", "V, eq. (29)", o["V"], "value"))
    out.append(("x_inf", "x_inf, eq. (12)", o["x_inf"], "matrix"))
    out.append(("s_n", "s_n, eq. (22)", o["s_n"], "value"))
    out.append(("omega_inf", "omega_inf, the force integral at the equilibrium (12)", o["omega_inf"], "value"))
    for name, stacked in affine_parts(d).items():
        out.append((f"affine {name}", f"affine parts of {name} in (k_P, k_D, k_F, k_I)", stacked, "matrix"))
    out += _channel_forms(d)
    if whole_arm:
        out += [(key, name, _six_dof_expr(key), kind) for key, name, kind in SIX_DOF_FORMS]
    return out


#: The forms of the whole arm (m = 6), ``(key, name, kind)``: P of (30) at m = 6, for V(t); the
#: other m = 6 objects V(t) needs are proven equal to the m = 3 forms by
#: :func:`lyapforce.derivation.general.derive_general` (``s_n`` in the position components,
#: ``x_inf``'s orientation at φ_d).
SIX_DOF_FORMS: tuple[tuple[str, str, str], ...] = (("P6", "P, eq. (30), m = 6", "matrix"),)


def _six_dof_expr(key: str) -> Any:
    """The expression of the m = 6 form ``key`` (runs :func:`derive_general` at m = 6, cached)."""
    from lyapforce.derivation.general import derive_general

    g = derive_general(6)
    if not all(p.holds for p in g.proofs):
        raise DerivationError("the m = 6 derivation has an identity that does not hold.")
    return {"P6": g.objects["P"]}[key]


class _DeferredForm(NumericForm):
    """A form whose expression is derived on its first use: a process deriving in place (no
    valid shipped results) does not run the m = 6 derivation unless it evaluates an m = 6 form."""

    def __init__(self, key: str, name: str, kind: str) -> None:  # noqa: D107 - the base's attributes, later
        self.name, self.kind, self._key = name, kind, key
        self._parts_v: tuple[Any, ...] | None = None
        self._compiled = None

    def _parts(self) -> tuple[Any, ...]:
        if self._parts_v is None:
            syms, entries, where, shape = _layout(self.name, _six_dof_expr(self._key))
            build = functools.partial(sp.lambdify, syms, entries, modules="numpy", cse=_cse(self._key))
            self._parts_v = (tuple((a, tuple(i)) for a, i in where), tuple(shape), build)
        return self._parts_v

    @property
    def _where(self) -> Any:  # type: ignore[override]
        return self._parts()[0]

    @property
    def args(self) -> tuple[str, ...]:  # type: ignore[override]
        return tuple(sorted({w[0] for w in self._where}))

    @property
    def shape(self) -> tuple[int, ...]:  # type: ignore[override]
        return self._parts()[1]

    @property
    def _build(self) -> Any:  # type: ignore[override]
        return self._parts()[2]


def _channel_forms(d: Derivation) -> list[tuple[str, str, Any, str]]:
    """The isotropic channels of F0 (27) at ``B = βI`` (beyond the paper), as forms.

    From the objects of :func:`lyapforce.derivation.symbolic._isotropic_channels`; the keys are those
    documented in :class:`lyapforce.derivation.forms.NumericForms`.
    """
    o = d.objects
    return [
        ("charpoly normal", "characteristic polynomial of the normal channel of F0(beta I), (27)",
         o["charpoly_normal"], "matrix"),
        ("charpoly tangential", "characteristic polynomial of a tangential channel of F0(beta I), (27)",
         o["charpoly_tangential"], "matrix"),
        ("hurwitz normal", "Hurwitz determinants of the normal channel of F0(beta I)", o["hurwitz_normal"], "matrix"),
        ("hurwitz tangential", "Hurwitz determinants of a tangential channel of F0(beta I)",
         o["hurwitz_tangential"], "matrix"),
        ("routh_margin normal", "relative Routh margin of the normal channel of F0(beta I)", o["routh_margin"], "value"),
        ("routh_k_limit", "stiffness at which the normal channel of F0(lambda_M I) loses stability",
         o["routh_k_limit"], "value"),
        ("routh_k_slope", "d(Hurwitz Delta_2)/dk of the normal channel at beta = lambda_M", o["routh_k_slope"], "value"),
    ]


def _layout(name: str, expr: Any) -> tuple[list[sp.Symbol], list[Any], tuple, tuple[int, ...]]:
    """Arguments (sorted by keyword and index), entries, ``where`` and shape of one form."""
    entries = list(expr) if isinstance(expr, sp.MatrixBase) else [expr]
    free = set().union(*(sp.sympify(t).free_symbols for t in entries))
    table = _argument_table()
    unknown = free - set(table)
    if unknown:
        raise DerivationError(f"{name}: symbols {sorted(map(str, unknown))} are not form arguments")
    syms = sorted(free, key=lambda s_: (table[s_][0], table[s_][1]))
    where = tuple(table[s_] for s_ in syms)
    shape: tuple[int, ...] = ()
    if isinstance(expr, sp.MatrixBase):  # a column vector gives shape (rows,)
        shape = (expr.rows,) if expr.cols == 1 else tuple(expr.shape)
    return syms, entries, where, shape


@functools.lru_cache(maxsize=1)
def derived_forms() -> NumericForms:
    """The forms of a fresh :func:`lyapforce.derivation.symbolic.derive`, lambdified on first call each.

    Returns
    -------
    NumericForms
        Cached; ``source == "derived"``.
    """
    forms: dict[str, NumericForm] = {}
    for key, name, expr, kind in form_table(derive(), whole_arm=False):
        syms, entries, where, shape = _layout(name, expr)
        build = functools.partial(sp.lambdify, syms, entries, modules="numpy", cse=_cse(key))
        forms[key] = NumericForm(name, kind, where, shape, build)
    for key, name, kind in SIX_DOF_FORMS:
        forms[key] = _DeferredForm(key, name, kind)
    return NumericForms(forms, source="derived")


class _ArgPrinter(NumPyPrinter):
    """numpy printer that writes the form's arguments as ``a0, a1, ...`` (valid identifiers)."""

    def __init__(self, names: dict[sp.Symbol, str]) -> None:
        super().__init__({"fully_qualified_modules": True, "inline": True, "allow_unknown_functions": False})
        self._names = names

    def _print_Symbol(self, expr: sp.Symbol) -> str:
        name = self._names.get(expr)
        return name if name is not None else super()._print_Symbol(expr)


class _LawPrinter(_ArgPrinter):
    """The laws' printer: ``1/(b)`` for ``b**-1`` (a float power is slower, in Python and numba)."""

    def _print_Pow(self, expr: sp.Pow, rational: bool = False) -> str:
        if expr.exp == -1:
            return f"1/({self._print(expr.base)})"
        return super()._print_Pow(expr, rational=rational)


def _cse(key: str) -> bool:
    return not key.startswith(_NO_CSE_PREFIXES)


def _function_source(fname: str, syms: list[sp.Symbol], entries: list[Any], *, cse: bool = True) -> str:
    """``def fname(a0, ...): ...; return [entries]``, common subexpressions eliminated if ``cse``."""
    names = {s_: f"a{i}" for i, s_ in enumerate(syms)}
    # the same call as sympy.lambdify(..., cse=True), so that the printed order of terms (and
    # hence the floating-point result, to the last bit) is that of the lambdified function
    cses, reduced = sp.cse(entries, list=False) if cse else ([], entries)
    printer = _ArgPrinter(names)
    lines = [f"def {fname}({', '.join(names.values())}):"]
    for s_, e in cses:
        lines.append(f"    {printer.doprint(s_)} = {printer.doprint(e)}")
    lines.append(f"    return [{', '.join(printer.doprint(e) for e in reduced)}]")
    return "\n".join(lines) + "\n"


def _law_parameters() -> dict[str, Any]:
    """Parameter name of :data:`LAW_TABLE` -> its symbol (scalar) or symbol matrix."""
    S = _make_symbols()
    names = ("x", "xdot", "x_d", "f_d", "f", "w", "g", "J", "B_Q", "b_Q", "g_Q", "Jdot_qd", "m_d", "T")
    return {**SYMBOLS, **{name: getattr(S, name) for name in names}}


def law_component(expr: sp.Matrix, symbols: Any, scalars: tuple[str, ...],
                  vectors: tuple[str, ...]) -> sp.Expr:
    """Row 0 of a law, after checking that every row is row 0 in its own components.

    Parameters
    ----------
    expr : sympy Matrix
        The law, m x 1.
    symbols : namespace
        The derivation's symbols (:func:`lyapforce.derivation.symbolic._make_symbols`).
    scalars, vectors : tuple of str
        Names (attributes of ``symbols``) of the scalar and of the vector arguments.

    Returns
    -------
    sympy Expr

    Raises
    ------
    ValueError
        If a row couples components (then the law cannot be written per component).
    """
    own_scalars = {getattr(symbols, name) for name in scalars}
    for r in range(expr.rows):
        own = own_scalars | {getattr(symbols, name)[r] for name in vectors}
        if not expr[r].free_symbols <= own:
            raise ValueError(f"row {r} of the law couples components: it holds "
                             f"{sorted(map(str, expr[r].free_symbols - own))}")
        sub = {getattr(symbols, name)[r]: getattr(symbols, name)[0] for name in vectors}
        if sp.expand(expr[r].xreplace(sub) - expr[0]) != 0:
            raise ValueError(f"row {r} of the law is not row 0 in its own components")
    return expr[0]


def law_sources(d: Derivation) -> list[tuple[str, str, tuple[str, ...], str, str]]:
    """The source of each control law of :data:`LAW_TABLE`, generated from the derivation.

    Parameters
    ----------
    d : Derivation
        The derivation (its objects ``"tau_16"``, ``"tau_9"``).

    Returns
    -------
    list of (key, name, parameters, function name, source)
        In the order of :data:`LAW_TABLE`; each source defines ``law_<key>`` with common
        subexpressions eliminated, returning a tuple of floats.

    Raises
    ------
    DerivationError
        If a law holds a symbol that is not one of its parameters.
    """
    table = _law_parameters()
    S = _make_symbols()
    out = []
    for key, (obj, name, params) in LAW_TABLE.items():
        expr = sp.Matrix(d.objects[obj])
        names: dict[sp.Symbol, str] = {}
        if key in COMPONENT_LAWS:
            vectors = tuple(p for p in params if p not in _LAW_SCALARS and p not in SYMBOLS)
            try:
                expr = sp.Matrix([law_component(expr, S, tuple(p for p in params if p not in vectors),
                                                vectors)])
            except ValueError as exc:
                raise DerivationError(f"law {key}: {exc}") from None
            names = {**{table[p]: p for p in params if p not in vectors},
                     **{table[p][0]: p for p in vectors}}
        for p in params if key not in COMPONENT_LAWS else ():
            m = table[p]
            if isinstance(m, sp.MatrixBase):
                for i in range(m.rows):
                    for j in range(m.cols):
                        names[m[i, j]] = f"{p}[{i}][{j}]" if m.cols > 1 else f"{p}[{i}]"
            else:
                names[m] = p
        unknown = expr.free_symbols - set(names)
        if unknown:
            raise DerivationError(f"law {key}: symbols {sorted(map(str, unknown))} are not among its parameters {params}")
        fname = f"law_{key}"
        cses, reduced = sp.cse(list(expr), list=False, symbols=sp.numbered_symbols("t"))
        printer = _LawPrinter(names)
        lines = [f"def {fname}({', '.join(params)}):", f'    """The {name} (generated)."""']
        lines += [f"    {printer.doprint(s_)} = {printer.doprint(e)}" for s_, e in cses]
        if key in COMPONENT_LAWS:
            lines.append(f"    return {printer.doprint(reduced[0])}")
        else:
            lines.append(f"    return ({', '.join(printer.doprint(e) for e in reduced)})")
        out.append((key, name, params, fname, "\n".join(lines) + "\n"))
    return out


#: The laws of the C simulation core (``lyapforce/simulation/ccore.c``): key of :data:`LAW_TABLE`
#: -> the C function printed for it (:func:`core_c_source`).
#: ``component`` (u_i of (16)) is the 6-joint core's law (``ccore6.c``), as it is the numba one's.
CORE_C_LAWS: dict[str, str] = {"paper": "lf_law_paper", "full": "lf_law_full", "integral": "lf_law_integral",
                               "component": "lf_law_component"}


class _CorePrinter(C99CodePrinter):
    """C99 printer of the core's laws: named symbols, and ``1.0/(b)`` for ``b**-1`` (the Python
    laws' ``1/(b)``, :class:`_LawPrinter`)."""

    def __init__(self, names: dict[sp.Symbol, str]) -> None:
        super().__init__()
        self._names = names

    def _print_Symbol(self, expr: sp.Symbol) -> str:  # noqa: N802 - sympy's printer API
        return self._names[expr]

    def _print_Pow(self, expr: sp.Pow, rational: bool = False) -> str:  # noqa: ARG002, N802 - sympy's API
        if expr.exp == -1:
            return f"1.0/({self._print(expr.base)})"
        return super()._print_Pow(expr)


def core_c_source(d: Derivation) -> str:
    """The C99 functions of the torque laws (16) and (9)+(11) and of the digital integral's update
    for the C simulation core (:mod:`lyapforce.simulation.ccore`), shipped as ``C_CORE_LAWS``.

    Printed from the objects of :data:`LAW_TABLE` with the common-subexpression elimination of
    :func:`law_sources` (the same call, so the same subexpressions and order of terms as the
    Python functions the numba core compiles: both cores compute the same floating-point
    operations). Vectors are ``const double v[3]``, ``J`` and ``B_Q`` ``const double M[3][3]``
    (``M[i][j]``); a torque law writes ``out[3]``; the integral update and ``u_i`` of (16) (the
    6-joint core's law, on each of the six components) are one component.

    Parameters
    ----------
    d : Derivation
        The derivation.

    Returns
    -------
    str

    Raises
    ------
    DerivationError
        If a law holds a symbol that is not one of its parameters.
    """
    table, S = _law_parameters(), _make_symbols()
    parts = []
    for key, fname in CORE_C_LAWS.items():
        obj, name, params = LAW_TABLE[key]
        expr = sp.Matrix(d.objects[obj])
        if key in COMPONENT_LAWS:  # one component: scalar arguments
            vectors = tuple(p for p in params if p not in _LAW_SCALARS and p not in SYMBOLS)
            try:
                row = law_component(expr, S, tuple(p for p in params if p not in vectors), vectors)
            except ValueError as exc:
                raise DerivationError(f"law {key}: {exc}") from None
            names = {**{table[p]: p for p in params if p not in vectors}, **{table[p][0]: p for p in vectors}}
            args = ", ".join(f"const double {p}" for p in params)
            body = _CorePrinter(names).doprint(row)
            parts.append(f"/* {name} */\nstatic double {fname}({args})\n{{\n    return {body};\n}}\n")
            continue
        names, args = {}, []
        for p in params:
            m = table[p]
            if isinstance(m, sp.MatrixBase) and m.cols > 1:
                names.update({m[i, j]: f"{p}[{i}][{j}]" for i in range(m.rows) for j in range(m.cols)})
                args.append(f"const double {p}[{m.rows}][{m.cols}]")
            elif isinstance(m, sp.MatrixBase):
                names.update({m[i, 0]: f"{p}[{i}]" for i in range(m.rows)})
                args.append(f"const double {p}[{m.rows}]")
            else:
                names[m] = p
                args.append(f"const double {p}")
        unknown = expr.free_symbols - set(names)
        if unknown:
            raise DerivationError(f"law {key}: symbols {sorted(map(str, unknown))} are not among its parameters")
        cses, reduced = sp.cse(list(expr), list=False, symbols=sp.numbered_symbols("t"))  # as law_sources
        printer = _CorePrinter({**names, **{s_: str(s_) for s_, _ in cses}})
        lines = [f"/* {name} */", f"static void {fname}({', '.join(args)}, double out[3])", "{"]
        lines += [f"    const double {s_} = {printer.doprint(e)};" for s_, e in cses]
        lines += [f"    out[{i}] = {printer.doprint(e)};" for i, e in enumerate(reduced)]
        parts.append("\n".join(lines) + "\n}\n")
    return "\n".join(parts)


def laws_hash(sources: list[tuple[str, str, tuple[str, ...], str, str]]) -> str:
    """SHA-256 (hex) of the laws' generated source (what the compiled core's cache is keyed on).

    Parameters
    ----------
    sources : list
        :func:`law_sources`.
    """
    return hashlib.sha256("".join(src for *_, src in sources).encode("utf-8")).hexdigest()


@functools.lru_cache(maxsize=1)
def derived_laws() -> tuple[dict[str, tuple[str, tuple[str, ...], Any]], str]:
    """The laws of a fresh :func:`lyapforce.derivation.symbolic.derive`, compiled from their generated source.

    Returns
    -------
    (dict, str)
        ``key -> (name, parameters, function)`` as the shipped ``LAWS``, and :func:`laws_hash`.
    """
    sources = law_sources(derive())
    namespace: dict[str, Any] = {}
    laws = {}
    for key, name, params, fname, src in sources:
        exec(compile(src, f"<lyapforce law {key}>", "exec"), namespace)  # noqa: S102 - our generated source
        laws[key] = (name, params, namespace[fname])
    return laws, laws_hash(sources)


def report_of(d: Derivation) -> dict[str, Any]:
    """The report of ``lyapforce derive``, as plain data.

    Parameters
    ----------
    d : Derivation
        The derivation.

    Returns
    -------
    dict
        ``"document"``: :meth:`~lyapforce.derivation.symbolic.Derivation.to_document` without
        ``"seconds"`` (a wall time, not a result); ``"latex"``: ``"conditions"`` (eq -> the
        derived condition), ``"rho_lower"`` and ``"rho_upper"`` (eq -> bound),
        ``"blocks"`` (name -> matrix), ``"sdot_coefficient"`` and ``"equations"`` (eq ->
        ``[printed, derived]``), all LaTeX.
    """
    doc = d.to_document()
    doc.pop("seconds")
    latex = {
        "conditions": {eq: sp.latex(cc.derived) for eq, cc in d.condition_checks.items()},
        "rho_lower": {eq: sp.latex(v) for eq, v in d.rho_window.lower.items()},
        "rho_upper": {eq: sp.latex(v) for eq, v in d.rho_window.upper.items()},
        "blocks": {name: sp.latex(m) for name, m in d.blocks.items()},
        "sdot_coefficient": sp.latex(d.sdot_coefficient),
        "equations": {c.eq: [c.printed_latex, c.derived_latex] for c in d.equations},
    }
    return {"document": doc, "latex": latex}


def module_source(d: Derivation | None = None, *, package: Path | None = None) -> str:
    """The full text of ``lyapforce/derivation/_derived.py`` for the derivation ``d``.

    Parameters
    ----------
    d : Derivation, optional
        Defaults to :func:`lyapforce.derivation.symbolic.derive` (run in this process).
    package : Path, optional
        The package folder whose source is hashed; defaults to the installed one.

    Returns
    -------
    str
        Header line (the body's SHA-256) and body; deterministic for a given derivation.
    """
    d = derive() if d is None else d
    parts = [
        "# ruff: noqa",
        '"""The derivation\'s results, generated by ``python -m lyapforce.derivation.codegen``: do not edit.',
        "",
        "Loaded by :mod:`lyapforce.derivation.forms` only when the hash in the first line matches this text",
        "and ``SOURCE_HASH`` matches the derivation's source on disk.",
        '"""',
        "",
        "import numpy",
        "",
        f"SOURCE_HASH = {_forms.source_hash(package)!r}",
        f"SYMPY_VERSION = {sp.__version__!r}",
        "",
    ]
    table = []
    for i, (key, name, expr, kind) in enumerate(form_table(d)):
        syms, entries, where, shape = _layout(name, expr)
        fname = f"_f{i}"
        parts += ["", f"# {key}", _function_source(fname, syms, entries, cse=_cse(key))]
        table.append(f"    {key!r}: ({name!r}, {kind!r}, {where!r}, {shape!r}, {fname}),")
    parts += ["", "FORMS = {", *table, "}", ""]
    laws = law_sources(d)
    for key, *_, src in laws:
        parts += ["", f"# law {key}", src]
    parts += ["", "LAWS = {"]
    parts += [f"    {key!r}: ({name!r}, {params!r}, {fname})," for key, name, params, fname, _ in laws]
    parts += ["}", f"LAWS_HASH = {laws_hash(laws)!r}", ""]
    parts += ["# The laws of the C simulation core (lyapforce/simulation/ccore.c), C99 (core_c_source).",
              f"C_CORE_LAWS = {core_c_source(d)!r}", ""]
    parts += ["REPORT = " + pprint.pformat(report_of(d), width=120, sort_dicts=False), ""]
    body = "\n".join(parts)
    return _forms.header_line(body) + body


def write_module(path: Path | None = None) -> Path:
    """Write :func:`module_source` atomically (a temporary file, then ``os.replace``).

    Parameters
    ----------
    path : Path, optional
        Defaults to the package's ``_derived.py``.

    Returns
    -------
    Path
        The file written.
    """
    target = Path(_forms.__file__).resolve().parent / _forms.SHIPPED_MODULE if path is None else path
    text = module_source()
    atomic_write(target, text)
    return target


def main(argv: list[str] | None = None) -> int:
    """``python -m lyapforce.derivation.codegen``: regenerate the shipped module and say where.

    Parameters
    ----------
    argv : list of str, optional
        Unused (no options).
    """
    path = write_module()
    print(f"wrote {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
