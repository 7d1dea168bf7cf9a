"""The geometric scan + bisection shared by the stiffness and sample-period limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lyapforce.analysis.scan import SCAN_RATIO, first_loss, scan_method, scan_points


@pytest.mark.parametrize(
    "edge", [1.0 + 1e-9, 3.7, 63.9, 99.5], ids=["just-above-lo", "mid", "near-scan", "near-hi"]
)
def test_bracket_straddles_the_edge_to_rtol(edge):
    seen = []

    def check(x):
        seen.append(x)
        return x < edge, x

    good, good_info, bad, bad_info = first_loss(check, 1.0, 100.0, 1e-6)
    assert good < edge <= bad
    assert bad - good <= 1e-6 * good
    assert (good_info, bad_info) == (good, bad)
    assert seen[0] == 1.0 and max(seen) <= 100.0


def test_failing_low_end_and_passing_range():
    assert first_loss(lambda x: (x > 5.0, "i"), 1.0, 100.0, 1e-3) == (None, None, 1.0, "i")
    # every scanned value passes: the scan stops at hi, no failure found
    assert first_loss(lambda x: (True, x), 1.0, 100.0, 1e-3) == (100.0, 100.0, None, None)
    assert first_loss(lambda x: (True, x), 2.0, 2.0, 1e-3) == (2.0, 2.0, None, None)


def _bands(*bands):
    """A check failing inside each ``(a, b)`` band and passing elsewhere."""
    return lambda x: (not any(a <= x <= b for a, b in bands), x)


def test_the_first_band_is_found_where_doubling_stepped_over_it():
    # Failing on [10, 12] and above 50: 1, 2, 4, 8, 16, 32 pass, so a doubling scan stopped at
    # 64 and bisected to the second edge (50). The fine scan finds the first one.
    check = _bands((10.0, 12.0), (50.0, 1e9))
    good, _, bad, _ = first_loss(check, 1.0, 1e3, 1e-9)
    assert good < 10.0 <= bad and bad - good <= 1e-9 * good
    assert first_loss(check, 1.0, 1e3, 1e-9, ratio=2.0)[2] >= 50.0  # the old behaviour


def test_a_band_narrower_than_the_ratio_is_missed_unless_an_extra_point_lands_in_it():
    # What the docstring and scan_method() say: the scan's resolution is its ratio.
    lo_edge = 10.0 * SCAN_RATIO**0.3
    band = (lo_edge, lo_edge * SCAN_RATIO**0.2)  # between two scan points of 1 · r^j
    check = _bands(band, (1e6, 1e9))
    assert first_loss(check, 1.0, 1e3, 1e-9)[2] is None
    mid = math.sqrt(band[0] * band[1])
    good, _, bad, _ = first_loss(check, 1.0, 1e3, 1e-9, extra=[mid, 5e3, 0.5])
    assert good < band[0] <= bad <= mid
    assert "geometric scan of ratio 1.044" in scan_method()
    assert "narrower than the ratio can be missed" in scan_method()


@pytest.mark.parametrize("ratio", [SCAN_RATIO, 1.5, 3.0], ids=["default", "1.5", "3"])
def test_scan_points_are_at_most_a_ratio_apart_and_cover_the_range(ratio):
    pts = list(scan_points(2.0, 1e4, ratio, extra=[3.0, 1e5, 1.0]))
    assert pts[0] == 2.0 and pts[-1] == 1e4 and 3.0 in pts and 1e5 not in pts
    steps = np.diff(pts)
    assert np.all(steps > 0)
    assert np.max(np.array(pts[1:]) / np.array(pts[:-1])) <= ratio * (1 + 1e-12)
    with pytest.raises(ValueError, match="ratio"):
        list(scan_points(1.0, 2.0, 1.0))
