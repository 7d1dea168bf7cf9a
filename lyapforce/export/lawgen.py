"""Generate ``lyapforce/export/_law.py``: the law (16) printed as C99 and as Python, per component.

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

__all__ = ["LAW_OBJECT", "INTEGRAL_OBJECT", "law_component", "law_texts", "module_source", "write_module", "main"]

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
