"""Numbers as a person reads them: significant digits, a real minus sign, ×10 powers.

The one home of number formatting; sentences built on it live in
:mod:`lyapforce.presentation.format`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

__all__ = [
    "MINUS",
    "ZERO_RTOL",
    "fmt",
    "fmt_below",
    "fmt_vec",
    "fmt_interval",
]


#: The typographic minus sign (U+2212); a hyphen is not a minus.
MINUS = "\u2212"


#: Relative tolerance below which a vector's component prints as 0: components with
#: ``|v_i| <= ZERO_RTOL * max_j |v_j|`` are rounding noise of a zero coordinate.
ZERO_RTOL = 1e-9


_SUPERSCRIPT = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")


def fmt(
    value: float | int | bool | None,
    sig: int = 4,
    *,
    unit: str = "",
    zero_below: float = 0.0,
    plain: bool = False,
) -> str:
    """Format a number for a person.

    Parameters
    ----------
    value : float, int, bool or None
        The number. ``None`` prints as an em dash, NaN too; booleans as ``yes``/``no``.
    sig : int
        Significant digits.
    unit : str
        Appended after a space to finite numbers (``"N"``), not to ``yes``/``no`` or a dash.
    zero_below : float
        Magnitudes at most this (>= 0) print as ``0``: the tolerance below which the value is
        zero for the reader (0: only an exact zero).
    plain : bool
        ``True``: ``%g`` style, ASCII minus and ``inf`` (the command line). ``False``: the
        reports' typographic style (fixed notation for magnitudes in [1e-3, 1e6), integers
        above ``10**sig`` printed whole, otherwise ``m × 10ⁿ``; a true minus sign; ``∞``).

    Returns
    -------
    str
    """
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    v = float(value)
    tail = f" {unit}" if unit else ""
    if math.isnan(v):
        return "—"
    if math.isinf(v):
        if plain:
            return ("inf" if v > 0 else "-inf") + tail
        return ("∞" if v > 0 else f"{MINUS}∞") + tail
    if v == 0.0 or abs(v) <= zero_below:
        return "0" + tail
    if plain:
        return f"{v:.{sig}g}" + tail
    a = abs(v)
    if 1e-3 <= a < 1e6:
        exp = math.floor(math.log10(a))
        decimals = max(sig - 1 - exp, 0)
        text = f"{a:.{decimals}f}"
        if "." in text:
            text = text.rstrip("0").rstrip(".")
    else:
        mant, exp_s = f"{a:.{sig - 1}e}".split("e")
        mant = mant.rstrip("0").rstrip(".") if "." in mant else mant
        text = f"{mant} × 10{str(int(exp_s)).translate(_SUPERSCRIPT)}"
    return ((MINUS + text) if v < 0 else text) + tail


def fmt_below(
    value: float | None, tolerance: float, sig: int = 4, *, unit: str = "", plain: bool = False
) -> str:
    """Format a number that is 0 for the reader when at most ``tolerance`` in magnitude, saying so.

    ``8.8e-13`` m of final error beside a tolerance of ``1e-9`` m prints as ``0 (below 1e-09 m)``:
    the value is integrator or rounding noise (:data:`lyapforce.tolerances.DISPLAY_LENGTH_ATOL`),
    and the reader sees the tolerance that made it 0.

    Parameters
    ----------
    value : float or None
        The number (None or NaN: an em dash).
    tolerance : float
        Magnitudes at most this (> 0) print as ``0 (below TOLERANCE UNIT)``.
    sig : int
        Significant digits.
    unit : str
        The unit.
    plain : bool
        The command line's style (see :func:`fmt`).

    Returns
    -------
    str
    """
    if value is not None and math.isfinite(float(value)) and 0.0 < abs(float(value)) <= tolerance:
        return f"0 (below {fmt(tolerance, 2, unit=unit, plain=plain)})"
    return fmt(value, sig, unit=unit, plain=plain)


def fmt_vec(
    values: Sequence[float] | None, sig: int = 4, *, unit: str = "", plain: bool = False,
    brackets: str = "()",
) -> str:
    """Format a vector as ``(a, b, c)``; components at most :data:`ZERO_RTOL` of the largest print as 0.

    Parameters
    ----------
    values : sequence of float or None
        The components (None: an em dash).
    sig : int
        Significant digits.
    unit : str
        Appended after the closing bracket.
    plain : bool
        The command line's style (see :func:`fmt`).
    brackets : str
        Opening and closing characters.

    Returns
    -------
    str
    """
    if values is None:
        return "—"
    vals = [float(v) for v in values]
    finite = [abs(v) for v in vals if math.isfinite(v)]
    tol = ZERO_RTOL * max(finite, default=0.0)
    text = brackets[0] + ", ".join(fmt(v, sig, zero_below=tol, plain=plain) for v in vals) + brackets[1]
    return text + (f" {unit}" if unit else "")


def fmt_interval(
    interval: tuple[float, float] | None, sig: int = 4, *, unit: str = "", plain: bool = False
) -> str:
    """Format an open interval as ``(lo, hi)``, or ``empty``.

    Parameters
    ----------
    interval : tuple of float or None
        The interval, None when empty.
    sig : int
        Significant digits.
    unit : str
        Appended after the interval.
    plain : bool
        The command line's style (see :func:`fmt`).

    Returns
    -------
    str
    """
    if interval is None:
        return "empty"
    text = f"({fmt(interval[0], sig, plain=plain)}, {fmt(interval[1], sig, plain=plain)})"
    return text + (f" {unit}" if unit else "")
