"""The compiled 6-joint core (lyapforce.simulation.fastsim6) against Pinocchio, Arm6 and the
Python loop of lyapforce.simulation.arm6.

Model quantities are compared with :class:`lyapforce.plant.operational.Arm6` (Pinocchio) at
random configurations, relative to the norm of the reference (``MODEL_RTOL``); the rotation
vector with Pinocchio's ``log3`` on random rotations, small ones and ones near π; whole runs
with ``simulate_arm6(engine="python")`` on the same problem and gains, every kept trajectory
in the max norm relative to the largest magnitude of the Python one (``TRAJ_RTOL``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from lyapforce.errors import SpecError
from lyapforce.plant.operational import load_arm6
from lyapforce.simulation import fastsim6
from lyapforce.simulation.arm6 import simulate_arm6
from lyapforce.spec import Gains, load_problem

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "ur5_6dof.toml"
GAINS = Gains(5000.0, 500.0, 0.0, 4.0)
#: The compiled model against Pinocchio's (different operation orders, double precision).
MODEL_RTOL = 1e-9
#: Whole runs: the same RK4 steps on the same dynamics.
TRAJ_RTOL = 1e-9


@pytest.fixture(scope="module")
def problem():
    return load_problem(EXAMPLE)


@pytest.fixture(scope="module")
def arm(problem):
    return load_arm6(problem.robot, problem.pose_box().coordinates)


def _rel(a: np.ndarray, ref: np.ndarray) -> float:
    return float(np.linalg.norm(a - ref) / max(np.linalg.norm(ref), 1e-300))


def test_pose_jacobian_and_dynamics_match_arm6(arm):
    model = fastsim6.arm6_model(arm)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = arm.reference_q + rng.uniform(-0.6, 0.6, 6)
        out = fastsim6.pose6(model, q, arm.R0, arm.L)
        assert _rel(out["x"], arm.coords(q)) <= MODEL_RTOL
        assert _rel(out["Jx"], arm.jacobian_x(q)) <= MODEL_RTOL
        assert _rel(out["B_Q"], arm.mass_matrix(q)) <= MODEL_RTOL
        assert _rel(out["gravity"], arm.gravity(q)) <= MODEL_RTOL


@pytest.mark.parametrize("angle", [0.0, 1e-7, 1e-5, 0.3, 2.0, np.pi - 1e-2, np.pi - 5e-4, np.pi - 1e-6])
def test_rotation_vector_matches_pinocchio_log3(angle):
    rng = np.random.default_rng(int(angle * 1e6) % 2**32)
    for _ in range(10):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        R = pin.exp3(angle * axis)
        got = fastsim6._log3(np.ascontiguousarray(R))
        want = pin.log3(R)
        # the round trip is the criterion (1e-14); near π Pinocchio's own log3 is the less
        # accurate of the two (its exp3 round trip reaches 6e-12 at π - 1e-2), so the agreement
        # with it is looser there
        np.testing.assert_allclose(pin.exp3(got), R, rtol=0, atol=1e-14)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 if angle < np.pi - 0.1 else 1e-10)


@pytest.mark.parametrize("timing", [dict(), dict(sample_period=2e-3, substeps=2)], ids=["continuous", "digital"])
def test_compiled_runs_match_the_python_loop(problem, arm, timing):
    kw = dict(duration=0.4, record_every=5, rho=1.0, **timing)  # rho: V(t) from the kept q̇ and w too
    py = simulate_arm6(problem, GAINS, arm=arm, engine="python", **kw)
    fast = simulate_arm6(problem, GAINS, arm=arm, engine="compiled", **kw)
    assert (py.summary.engine, fast.summary.engine) == ("python", "compiled")
    np.testing.assert_array_equal(py.t, fast.t)
    for name in ("q", "x", "f", "V"):
        a, b = getattr(py, name), getattr(fast, name)
        assert float(np.max(np.abs(a - b))) <= TRAJ_RTOL * max(float(np.max(np.abs(a))), 1e-300), name
    sp, sf = py.summary, fast.summary
    assert (sp.contact_losses, sp.diverged) == (sf.contact_losses, sf.diverged)
    assert sf.max_penetration == pytest.approx(sp.max_penetration, rel=TRAJ_RTOL)


def test_diverging_gains_stop_both_loops_at_the_same_step(problem, arm):
    bad = Gains(5000.0, 1.0, 0.0, 400.0)  # far outside (41)-(43)
    kw = dict(duration=2.0, record_every=1, stiffness=5e5)
    py = simulate_arm6(problem, bad, arm=arm, engine="python", **kw)
    fast = simulate_arm6(problem, bad, arm=arm, engine="compiled", **kw)
    assert py.summary.diverged == fast.summary.diverged
    assert len(py.t) == len(fast.t)


def test_engine_is_named_and_checked(problem, arm):
    assert simulate_arm6(problem, GAINS, arm=arm, duration=0.01, engine="python").summary.engine == "python"
    compiled = simulate_arm6(problem, GAINS, arm=arm, duration=0.01, engine="compiled").summary
    assert compiled.engine == "compiled" and compiled.core in ("c", "numba")
    assert compiled.core == "c" or fastsim6.is_ready6()  # the C core first (tests/test_ccore6.py)
    with pytest.raises(SpecError, match="engine"):
        simulate_arm6(problem, GAINS, arm=arm, duration=0.01, engine="numba")
    with pytest.raises(SpecError, match="record_every"):
        simulate_arm6(problem, GAINS, arm=arm, duration=0.01, record_every=0)
