"""The first loss of a property along a range: a fine geometric scan, then a bisection.

One home for the search of :func:`lyapforce.analysis.stiffness.k_max_sampled` (the largest stable
stiffness of the digital loop) and :func:`lyapforce.analysis.sampled.max_sample_period`
(the largest stable sample period): both scan upward from the low end by a geometric ratio
(:data:`SCAN_RATIO`, 16 points an octave, by default), at extra points the caller knows to be
suspect (where the contact resonance meets the Nyquist frequency: the band of instability
there can be narrower than any practical ratio), until the property fails, then bisect the
bracket to a relative width. Stability need not be monotone along either range (the digital
loop is unstable in bands, with stable stretches between), so the result is the first loss
*on the scan*: a band of instability narrower than the ratio, away from the extra points, can
be missed. :func:`scan_method` says so in words for the results' text.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator
from typing import TypeVar

Info = TypeVar("Info")

__all__ = ["SCAN_RATIO", "first_loss", "scan_method", "scan_points"]

#: Ratio of consecutive points of the geometric scan, 2^(1/16) (about 4.4 % apart).
SCAN_RATIO = 2.0 ** (1.0 / 16.0)


def scan_method(ratio: float = SCAN_RATIO) -> str:
    """The search in words, for a result's text and JSON.

    Parameters
    ----------
    ratio : float
        The scan's ratio.

    Returns
    -------
    str
    """
    return (f"first loss on a geometric scan of ratio {ratio:.4g}, then bisection; bands of "
            f"instability narrower than the ratio can be missed")


def scan_points(lo: float, hi: float, ratio: float = SCAN_RATIO,
                extra: Iterable[float] = ()) -> Iterator[float]:
    """``lo, lo·r, lo·r², …`` up to ``hi`` (the last capped at ``hi``), merged with ``extra``.

    Parameters
    ----------
    lo, hi : float
        The range, ``0 < lo <= hi``.
    ratio : float
        ``r > 1``.
    extra : iterable of float
        Further points; those outside ``(lo, hi)`` are dropped.

    Yields
    ------
    float
        Increasing, ``lo`` first, ``hi`` last (when ``hi > lo``).
    """
    if not (ratio > 1.0 and math.isfinite(ratio)):
        raise ValueError(f"the scan ratio must be a finite number > 1, got {ratio!r}.")
    if not 0.0 < lo <= hi:
        raise ValueError(f"the scan range must have 0 < lo <= hi, got ({lo!r}, {hi!r}).")
    pending = sorted({float(x) for x in extra if lo < x < hi})
    yield lo
    n = int(math.ceil(math.log(hi / lo) / math.log(ratio) - 1e-12))
    for j in range(1, n + 1):
        x = hi if j == n else lo * ratio**j
        while pending and pending[0] <= x:
            p = pending.pop(0)
            if p < x:
                yield p
        yield x


def first_loss(
    check: Callable[[float], tuple[bool, Info]],
    lo: float,
    hi: float,
    rtol: float,
    *,
    ratio: float = SCAN_RATIO,
    extra: Iterable[float] = (),
) -> tuple[float | None, Info | None, float | None, Info | None]:
    """Bracket the first value in ``[lo, hi]`` where ``check`` fails, on a geometric scan.

    ``check`` runs at :func:`scan_points` (``lo``, then ``lo·r, lo·r², …`` capped at ``hi``,
    with ``extra`` merged in) until it fails; the bracket between the last pass and the first
    failure is then halved while its width is above ``rtol`` times its lower end. A failing
    stretch narrower than the ratio, between two scan points, is not seen.

    Parameters
    ----------
    check : callable
        ``check(x) -> (passes, info)``; ``info`` is handed back for the bracket's ends.
    lo, hi : float
        The range, ``0 < lo <= hi``.
    rtol : float
        Relative width of the final bracket.
    ratio : float
        Ratio of consecutive scan points (> 1).
    extra : iterable of float
        Further scan points (suspect places the geometric scan could step over).

    Returns
    -------
    good, good_info : float or None, info or None
        The largest value found passing, and its info; None when ``lo`` already fails.
    bad, bad_info : float or None, info or None
        The smallest value found failing (``lo`` when ``lo`` fails), and its info; None when
        every scanned value up to ``hi`` passes.
    """
    good = good_info = bad = bad_info = None
    for x in scan_points(lo, hi, ratio, extra):
        ok, info = check(x)
        if not ok:
            bad, bad_info = x, info
            break
        good, good_info = x, info
    if good is None or bad is None:
        return good, good_info, bad, bad_info
    while bad - good > rtol * good:
        mid = 0.5 * (good + bad)
        ok, info = check(mid)
        if ok:
            good, good_info = mid, info
        else:
            bad, bad_info = mid, info
    return good, good_info, bad, bad_info
