"""The first loss of a property along a range: a doubling scan, then a bisection.

One home for the search of :func:`lyapforce.envelope.k_max_sampled` (the largest stable
stiffness of the digital loop) and :func:`lyapforce.sampled.max_sample_period`
(the largest stable sample period): both scan upward from the low end by factors of 2 until the
property fails, then bisect the bracket arithmetically to a relative width. Stability need not
be monotone along either range, so this is the first loss on the scan, not a proof that
everything above it fails.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

Info = TypeVar("Info")

__all__ = ["first_loss"]


def first_loss(
    check: Callable[[float], tuple[bool, Info]], lo: float, hi: float, rtol: float
) -> tuple[float | None, Info | None, float | None, Info | None]:
    """Bracket the first value in ``[lo, hi]`` where ``check`` fails.

    ``lo`` is checked; then ``lo·2, lo·4, …`` (the last capped at ``hi``) until a check fails,
    and the bracket between the last pass and the first failure is halved while its width is
    above ``rtol`` times its lower end.

    Parameters
    ----------
    check : callable
        ``check(x) -> (passes, info)``; ``info`` is handed back for the bracket's ends.
    lo, hi : float
        The range, ``0 < lo``.
    rtol : float
        Relative width of the final bracket.

    Returns
    -------
    good, good_info : float or None, info or None
        The largest value found passing, and its info; None when ``lo`` already fails.
    bad, bad_info : float or None, info or None
        The smallest value found failing (``lo`` when ``lo`` fails), and its info; None when
        every scanned value up to ``hi`` passes.
    """
    ok, info = check(lo)
    if not ok:
        return None, None, lo, info
    good, good_info, bad, bad_info = lo, info, None, None
    x = lo
    while x < hi:
        x = min(2.0 * x, hi)
        ok, info = check(x)
        if ok:
            good, good_info = x, info
        else:
            bad, bad_info = x, info
            break
    if bad is None:
        return good, good_info, None, None
    while bad - good > rtol * good:
        mid = 0.5 * (good + bad)
        ok, info = check(mid)
        if ok:
            good, good_info = mid, info
        else:
            bad, bad_info = mid, info
    return good, good_info, bad, bad_info
