"""The derivation's results as numbers: the shipped module when it is current, else sympy.

The three entry points here — :func:`numeric_forms`, :func:`control_laws` and
:func:`derivation_report` — answer from the generated module ``_derived.py`` when
:func:`lyapforce.derivation.forms.load_shipped` finds it current, and otherwise run the
derivation of :mod:`lyapforce.derivation.symbolic` in this process and generate the forms
with :mod:`lyapforce.derivation.codegen`. This module sits at the top of the derivation
package (forms < symbolic < codegen < results), so that the loader itself never imports the
sympy side and no import circle exists.
"""

from __future__ import annotations

import functools
from typing import Any

from lyapforce.derivation.forms import ControlLaws, NumericForms, cached_shipped, shipped_forms

__all__ = [
    "numeric_forms",
    "control_laws",
    "c_core_laws",
    "derivation_report",
]


# --------------------------------------------------------------------------- public entry points
@functools.lru_cache(maxsize=1)
def numeric_forms() -> NumericForms:
    """The conditions, ρ window, blocks and closed-loop objects of the derivation, as numbers.

    From the shipped results when :func:`shipped_status` allows it (no sympy is imported),
    otherwise by lambdifying a fresh :func:`lyapforce.derivation.symbolic.derive` in this process. Both
    give the same forms: a test regenerates the shipped module from a fresh derivation.

    Returns
    -------
    NumericForms
        Cached. Every callable takes keyword arguments named as in
        :data:`lyapforce.derivation.symbolic.SYMBOLS` (``kp, kd, kf, ki, rho, lambda_max, lambda_min,
        phi, beta, k``) and :data:`ARRAY_ARGUMENTS` (extras ignored) and broadcasts over
        numpy arrays.

    Examples
    --------
    >>> from lyapforce.derivation.symbolic import numeric_forms
    >>> nf = numeric_forms()
    >>> bool(nf.conditions["42"](rho=1.0, kf=0.5, ki=1.0))
    True
    >>> nf["F0"].shape
    (7, 7)
    """
    status, mod = cached_shipped()
    if status.usable and mod is not None:
        return shipped_forms(mod)
    from lyapforce.derivation.codegen import derived_forms

    return derived_forms()


@functools.lru_cache(maxsize=1)
def control_laws() -> ControlLaws:
    """The control laws (16) and (9)+(11) as plain functions (see :class:`ControlLaws`).

    From the shipped module when :func:`shipped_status` allows it (no sympy), otherwise
    generated from a fresh derivation in this process.

    Returns
    -------
    ControlLaws
        Cached.
    """
    status, mod = cached_shipped()
    if status.usable and mod is not None:
        laws, digest, source = mod.LAWS, mod.LAWS_HASH, "shipped"
    else:
        from lyapforce.derivation.codegen import derived_laws

        (laws, digest), source = derived_laws(), "derived"
    return ControlLaws(
        paper=laws["paper"][2], full=laws["full"][2], component=laws["component"][2],
        integral=laws["integral"][2], input=laws["input"][2],
        parameters={key: tuple(params) for key, (_, params, _) in laws.items()},
        source_hash=digest, source=source,
    )


@functools.lru_cache(maxsize=1)
def c_core_laws() -> str:
    """The C99 text of the laws (16), (9)+(11), the integral update and u_i of (16) for the C simulation core.

    From the shipped module when current (no sympy), otherwise printed from a fresh derivation
    (:func:`lyapforce.derivation.codegen.core_c_source`).

    Returns
    -------
    str
        Cached; the functions ``lf_law_paper``, ``lf_law_full``, ``lf_law_integral`` and
        ``lf_law_component`` (the 6-joint core's law, one component).
    """
    status, mod = cached_shipped()
    if status.usable and mod is not None and hasattr(mod, "C_CORE_LAWS"):
        return str(mod.C_CORE_LAWS)
    from lyapforce.derivation.codegen import core_c_source
    from lyapforce.derivation.symbolic import derive

    return core_c_source(derive())


def derivation_report(*, rebuild: bool = False) -> dict[str, Any]:
    """The report of ``lyapforce derive``: equations, errata verdicts, conditions, LaTeX.

    Parameters
    ----------
    rebuild : bool
        Run the derivation in this process even when the shipped results are usable.

    Returns
    -------
    dict
        JSON-ready (see :func:`lyapforce.derivation.codegen.report_of`): ``"document"`` (the document
        of :meth:`lyapforce.derivation.symbolic.Derivation.to_document`, with ``"seconds"`` the time
        this process took to obtain it and ``"source"`` ``"shipped"`` or ``"derived"``) and
        ``"latex"`` (the LaTeX strings of ``derive --latex``).
    """
    import copy
    import time

    t0 = time.perf_counter()
    status, mod = cached_shipped()
    if status.usable and mod is not None and not rebuild:
        report = copy.deepcopy(mod.REPORT)
        source = "shipped"
    else:
        from lyapforce.derivation.codegen import report_of
        from lyapforce.derivation.symbolic import derive

        report = report_of(derive())
        source = "derived"
    report["document"]["seconds"] = time.perf_counter() - t0
    report["document"]["source"] = source
    return report
