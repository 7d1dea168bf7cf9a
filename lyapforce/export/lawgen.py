"""Generate ``lyapforce/export/_law.py``: the law (16) printed as C99 and as Python, per component,
and the torque laws of the C simulation core (:func:`core_c_source`).

Run ``python -m lyapforce.export.lawgen`` after any change to the derivation's law (16)
(:func:`lyapforce.derivation.symbolic._control_laws`, object ``"law_16"``); a test
regenerates the text and requires it equal to the shipped module, as for
``lyapforce/derivation/_derived.py``. The exporters of :mod:`lyapforce.export` read the
shipped text only (the derivation takes seconds; an export must not).

The law is printed from the derivation's sympy expression, never retyped: sympy's
``C99CodePrinter`` for the C header and ``PythonCodePrinter`` for the Python module. The law
(16) acts component by component (scalar gains): :func:`law_component` checks that every row of
the derived 3x1 law is row 0 with its own components' symbols, and prints row 0 with the
component index ``i``, so that the exported controller loops over ``i < LF_M`` for any m.
"""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path
from typing import Any

import sympy as sp
from sympy.printing.c import C99CodePrinter
from sympy.printing.pycode import PythonCodePrinter

from lyapforce.runtime.io import atomic_write

__all__ = ["LAW_OBJECT", "INTEGRAL_OBJECT", "CORE_LAWS", "law_component", "law_texts", "core_c_source",
           "module_source", "write_module", "main"]

#: The derivation object exported: u of the law (16) in operational space.
LAW_OBJECT = "law_16"
#: The derivation object of the digital integral's update, w + T (f_d - f).
INTEGRAL_OBJECT = "integral_16"
#: Names of the integral update's arguments in the generated code.
_C_INTEGRAL = {"T": "p->T", "w": "s->w[i]", "f_d": "p->f_d[i]", "f": "fm[i]"}
_PY_INTEGRAL = {"T": "p.T", "w": "s.w[i]", "f_d": "p.f_d[i]", "f": "fm[i]"}

#: Name of each vector argument of the law in the generated code (component ``i``).
#: ``f`` is the force after the sensor chain, ``w`` the force integral, ``x_d`` the set point
#: after the ramp; ``f_d`` is a parameter of the exported controller.
_C_VECTORS = {"x": "x[i]", "xdot": "xdot[i]", "x_d": "xd[i]", "f_d": "p->f_d[i]", "f": "fm[i]",
              "w": "s->w[i]", "g": "g[i]"}
_C_SCALARS = {"kp": "p->kp", "kd": "p->kd", "kf": "p->kf", "ki": "p->ki"}
_PY_VECTORS = {"x": "x[i]", "xdot": "xdot[i]", "x_d": "xd[i]", "f_d": "p.f_d[i]", "f": "fm[i]",
               "w": "s.w[i]", "g": "g[i]"}
_PY_SCALARS = {"kp": "p.kp", "kd": "p.kd", "kf": "p.kf", "ki": "p.ki"}


def law_component(expr: sp.Matrix, symbols: Any) -> sp.Expr:
    """Row 0 of the law (16): :func:`lyapforce.derivation.codegen.law_component` with its arguments.

    Parameters
    ----------
    expr : sympy Matrix
        The law (16), m x 1.
    symbols : namespace
        The derivation's symbols.

    Returns
    -------
    sympy Expr
        Row 0 (ValueError when a row couples components).
    """
    from lyapforce.derivation.codegen import law_component as component

    return component(expr, symbols, tuple(_C_SCALARS), tuple(_C_VECTORS))


class _Names:
    def __init__(self, names: dict[sp.Symbol, str]) -> None:
        self._names = names

    def _print_Symbol(self, expr: sp.Symbol) -> str:  # noqa: N802 - sympy's printer API
        return self._names[expr]


class _C(_Names, C99CodePrinter):
    def __init__(self, names: dict[sp.Symbol, str]) -> None:
        C99CodePrinter.__init__(self)
        _Names.__init__(self, names)


class _Py(_Names, PythonCodePrinter):
    def __init__(self, names: dict[sp.Symbol, str]) -> None:
        PythonCodePrinter.__init__(self)
        _Names.__init__(self, names)


def law_texts(d: Any = None) -> dict[str, str]:
    """The right-hand sides of ``u[i] = ...`` of the law (16) and of ``w[i] = ...`` of the
    digital integral's update, as C99 and as Python.

    Parameters
    ----------
    d : Derivation, optional
        Default :func:`lyapforce.derivation.symbolic.derive` (run in this process).

    Returns
    -------
    dict
        ``{"c": ..., "python": ..., "c_integral": ..., "python_integral": ...}``: expressions in
        the names of the generated controllers (``p->kp``, ``x[i]``, ``fm[i]`` the filtered
        force, ``s->w[i]`` the integral, ``p->T`` the sample period, ...).
    """
    from lyapforce.derivation.codegen import law_component as component
    from lyapforce.derivation.symbolic import _make_symbols, derive

    d = derive() if d is None else d
    S = _make_symbols()
    row = law_component(sp.Matrix(d.objects[LAW_OBJECT]), S)
    integral = component(sp.Matrix(d.objects[INTEGRAL_OBJECT]), S, ("T",), ("w", "f_d", "f"))

    def names(expr: sp.Expr, vectors: dict[str, str], scalars: dict[str, str]) -> dict[sp.Symbol, str]:
        out = {getattr(S, k): v for k, v in scalars.items()}
        out.update({getattr(S, k)[0]: v for k, v in vectors.items()})
        unknown = expr.free_symbols - set(out)
        if unknown:
            raise ValueError(f"law (16) holds symbols {sorted(map(str, unknown))} the export does not know")
        return out

    def split(table: dict[str, str]) -> tuple[dict[str, str], dict[str, str]]:
        return {k: v for k, v in table.items() if k != "T"}, {k: v for k, v in table.items() if k == "T"}

    return {"c": _C(names(row, _C_VECTORS, _C_SCALARS)).doprint(row),
            "python": _Py(names(row, _PY_VECTORS, _PY_SCALARS)).doprint(row),
            "c_integral": _C(names(integral, *split(_C_INTEGRAL))).doprint(integral),
            "python_integral": _Py(names(integral, *split(_PY_INTEGRAL))).doprint(integral)}


#: The laws of the C simulation core (``lyapforce/simulation/ccore.c``): key of
#: :data:`lyapforce.derivation.codegen.LAW_TABLE` -> the C function printed for it.
CORE_LAWS: dict[str, str] = {"paper": "lf_law_paper", "full": "lf_law_full", "integral": "lf_law_integral"}


class _CoreC(_C):
    """C99 printer of the core's laws: ``1.0/(b)`` for ``b**-1``, as the Python laws' ``1/(b)``."""

    def _print_Pow(self, expr: sp.Pow, rational: bool = False) -> str:  # noqa: ARG002 - sympy's API
        if expr.exp == -1:
            return f"1.0/({self._print(expr.base)})"
        return super()._print_Pow(expr)


def core_c_source(d: Any = None) -> str:
    """The C99 functions of the torque laws (16) and (9)+(11) and of the digital integral's
    update, for the C simulation core (:mod:`lyapforce.simulation.ccore`).

    Printed from the same derivation objects, with the same common-subexpression elimination
    and order of terms, as the Python functions the numba core compiles
    (:func:`lyapforce.derivation.codegen.law_sources`), so that both cores compute the same
    floating-point operations. Vectors are ``const double v[3]`` (``v[i]``), ``J`` and ``B_Q``
    ``const double M[3][3]`` (``M[i][j]``); the torques are written into ``out[3]``.

    Parameters
    ----------
    d : Derivation, optional
        Default :func:`lyapforce.derivation.symbolic.derive` (run in this process).

    Returns
    -------
    str
    """
    from lyapforce.derivation.codegen import LAW_TABLE, _law_parameters
    from lyapforce.derivation.codegen import law_component as component
    from lyapforce.derivation.symbolic import _make_symbols, derive

    d = derive() if d is None else d
    S, table = _make_symbols(), _law_parameters()
    parts = []
    for key, fname in CORE_LAWS.items():
        obj, name, params = LAW_TABLE[key]
        expr = sp.Matrix(d.objects[obj])
        if key == "integral":  # one component, scalars
            row = component(expr, S, ("T",), ("w", "f_d", "f"))
            names = {table["T"]: "T", **{table[p][0]: p for p in ("w", "f_d", "f")}}
            body = _CoreC(names).doprint(row)
            args = ", ".join(f"const double {p}" for p in params)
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
            raise ValueError(f"law {key} holds symbols {sorted(map(str, unknown))} the core does not know")
        # the call of codegen.law_sources: the same subexpressions, in the same order
        cses, reduced = sp.cse(list(expr), list=False, symbols=sp.numbered_symbols("t"))
        printer = _CoreC({**names, **{s_: str(s_) for s_, _ in cses}})
        lines = [f"/* {name} */", f"static void {fname}({', '.join(args)}, double out[3])", "{"]
        lines += [f"    const double {s_} = {printer.doprint(e)};" for s_, e in cses]
        lines += [f"    out[{i}] = {printer.doprint(e)};" for i, e in enumerate(reduced)]
        parts.append("\n".join(lines) + "\n}\n")
    return "\n".join(parts)


def module_source(d: Any = None) -> str:
    """The full text of ``lyapforce/export/_law.py``.

    Parameters
    ----------
    d : Derivation, optional
        Default: a fresh derivation.

    Returns
    -------
    str
    """
    from lyapforce.derivation.symbolic import derive

    d = derive() if d is None else d
    texts = law_texts(d)
    keys = ("c", "python", "c_integral", "python_integral")
    digest = hashlib.sha256("\n".join(texts[k] for k in keys).encode("utf-8")).hexdigest()
    return "\n".join([
        '"""The law (16), u_i, and the digital integral\'s update, w_i, printed from the derivation by',
        '``python -m lyapforce.export.lawgen``: do not edit."""',
        "",
        f"C_LAW = {texts['c']!r}",
        f"PYTHON_LAW = {texts['python']!r}",
        f"C_INTEGRAL = {texts['c_integral']!r}",
        f"PYTHON_INTEGRAL = {texts['python_integral']!r}",
        f"LAW_HASH = {digest!r}",
        "#: The laws of the C simulation core (lyapforce/simulation/ccore.c), as C99 functions.",
        f"C_CORE_LAWS = {core_c_source(d)!r}",
        "",
    ])


def write_module(path: Path | None = None) -> Path:
    """Write :func:`module_source` atomically to ``path`` (default the package's ``_law.py``).

    Parameters
    ----------
    path : Path, optional
        The file; default the package's ``_law.py``.

    Returns
    -------
    Path
    """
    target = Path(__file__).resolve().parent / "_law.py" if path is None else path
    text = module_source()
    atomic_write(target, text)
    return target


def main(argv: list[str] | None = None) -> int:
    """``python -m lyapforce.export.lawgen``: regenerate the shipped law text.

    Parameters
    ----------
    argv : list of str, optional
        Unused (no options).
    """
    print(f"wrote {write_module()}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
