"""The guaranteed region of the whole arm (issue 21): `examples/ur5_6dof_region.toml`.

The table task of `examples/ur5_6dof.toml` has an empty guaranteed region (its error ball,
e_max = 0.01 m, is smaller than what the force integral's start alone needs); the region
example widens the ball to 0.04 m, with bounds over a pose box that contains it. These tests
check both sides of that limit, and that a run of the whole 6-joint arm started inside the
stated region does what the theorem says: V (29) never increases, the error stays inside the
ball, and the run reaches the equilibrium.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lyapforce.gains.region import guaranteed_region
from lyapforce.gains.workflow import design
from lyapforce.spec import load_problem

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
REGION = EXAMPLES / "ur5_6dof_region.toml"
TABLE = EXAMPLES / "ur5_6dof.toml"


@pytest.fixture(scope="module")
def region_design():  # noqa: ANN201
    p = load_problem(REGION)
    d = design(p, show_progress=False)
    out = guaranteed_region(d)
    assert out is not None, "the region example's gains are not certified"
    return p, d, out[0], out[1]


def test_the_table_example_has_no_guaranteed_region_and_the_region_example_has_one(region_design) -> None:  # noqa: ANN001
    """Both sides of the limit: at e_max = 0.01 m the integral state's V at rest (zero error,
    zero speed, w = 0) is at or above the level c* of the largest level set inside the ball, so
    no start is guaranteed; at 0.04 m it is below, and the region has a positive radius."""
    p, d, reg, e_max = region_design
    assert e_max == pytest.approx(0.04, rel=0, abs=1e-15)
    assert d.check.certified
    assert reg.rest_value < reg.level
    assert reg.guaranteed_error > 0.0 and reg.guaranteed_speed > 0.0
    assert reg.guaranteed_error < e_max  # a start at rest inside the ball, not the whole ball

    t = load_problem(TABLE)
    dt = design(t, show_progress=False)
    reg_t, e_t = guaranteed_region(dt)
    assert e_t == pytest.approx(0.01, rel=0, abs=1e-15)
    assert reg_t.rest_value >= reg_t.level
    assert reg_t.guaranteed_error == 0.0


def test_a_run_started_inside_the_region_keeps_V_nonincreasing_and_converges(region_design) -> None:  # noqa: ANN001
    """The 6-joint arm (compiled core, RK4 h = 1 ms, continuous law) started at rest with the
    error inside the stated region: ‖e(0)‖ < the guaranteed error (checked on the run's own
    first sample) and V(0) ≤ c*; then V(t) never increases (to 1e-9 of its start: RK4's error),
    ‖x(t) − x∞‖ stays within e_max, and after 5 s the error is below 1e-3 of its start (measured:
    4.8e-4 with the region example's tuned k_I = 2.27 1/s)."""
    from lyapforce.simulation.arm6 import simulate_arm6

    p, d, reg, e_max = region_design
    r = simulate_arm6(p, d.gains, duration=5.0, rho=d.rho, tangential_offset=0.5 * reg.guaranteed_error,
                      orientation_offset=(0.01, -0.01, 0.005), record_every=1)
    x_inf = np.asarray(r.summary.x_inf)
    err = np.linalg.norm(r.x - x_inf, axis=1)
    assert err[0] < reg.guaranteed_error
    assert r.V is not None
    assert r.V[0] <= reg.level
    assert np.all(np.diff(r.V) <= 1e-9 * r.V[0])
    assert float(err.max()) <= e_max
    assert err[-1] <= 1e-3 * err[0]
