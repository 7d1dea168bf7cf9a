"""Number formatting shared by the HTML and PDF renderers, so both print the same digits."""

from __future__ import annotations

import math
from collections.abc import Sequence

__all__ = ["fmt", "fmt_vec", "fmt_interval", "MINUS"]

#: The typographic minus sign (U+2212); a hyphen is not a minus.
MINUS = "\u2212"

_SUPERSCRIPT = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")


def fmt(value: float | int | bool | None, sig: int = 4) -> str:
    """Format a number for a report.

    Fixed notation with ``sig`` significant digits for magnitudes in [1e-3, 1e6)
    (integers above ``10**sig`` are printed whole), otherwise ``m × 10ⁿ``. Negative
    numbers carry a true minus sign. ``None`` and non-finite values print as an em dash;
    booleans as ``yes``/``no``.

    Parameters
    ----------
    value : float, int, bool or None
        The number.
    sig : int
        Significant digits.

    Returns
    -------
    str
    """
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    v = float(value)
    if not math.isfinite(v):
        return "—" if math.isnan(v) else ("∞" if v > 0 else f"{MINUS}∞")
    if v == 0.0:
        return "0"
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
    return (MINUS + text) if v < 0 else text


def fmt_vec(values: Sequence[float] | None, sig: int = 4) -> str:
    """Format a vector as ``(a, b, c)``.

    Parameters
    ----------
    values : sequence of float or None
        The components.
    sig : int
        Significant digits.
    """
    if values is None:
        return "—"
    return "(" + ", ".join(fmt(v, sig) for v in values) + ")"


def fmt_interval(interval: tuple[float, float] | None, sig: int = 4) -> str:
    """Format an open interval as ``(lo, hi)``, or ``empty``.

    Parameters
    ----------
    interval : tuple of float or None
        The interval, None when empty.
    sig : int
        Significant digits.
    """
    if interval is None:
        return "empty"
    return f"({fmt(interval[0], sig)}, {fmt(interval[1], sig)})"
