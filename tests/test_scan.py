"""The doubling scan + bisection shared by the stiffness and sample-period limits."""

from __future__ import annotations

import pytest

from lyapforce._scan import first_loss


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
