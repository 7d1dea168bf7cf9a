"""lyapforce.simulation.fastapproach: the compiled approach loop against the numpy step."""

from __future__ import annotations

import numpy as np
import pytest

from lyapforce.errors import SpecError
from lyapforce.simulation.approach import ApproachTask, approach_runs
from lyapforce.spec import ControllerSpec, Gains, SensorSpec

pytest.importorskip("numba")  # a core dependency: present wherever lyapforce is installed

GAINS = Gains(kp=5000.0, kd=500.0, kf=0.3, ki=4.8)
BETA = np.array([10.0, 20.0, 40.0])[:, None, None]
STIFFNESS = np.array([5.0e3, 2.0e4, 5.0e4])[None, :, None]
SPEED = np.geomspace(0.005, 0.5, 6)[None, None, :]
#: The compiled loop sums its matrix-vector products in index order, numpy's BLAS may fuse
#: or reorder them: the runs agree to this relative tolerance, not bit for bit.
RTOL = 1e-12

CASES = {
    "ideal sensor, printed integral": (None, ControllerSpec(integral="always")),
    "digital filter, in contact": (SensorSpec(cutoff_hz=100.0, filter_order=2), ControllerSpec(integral="in_contact")),
    "analog filter, clamped": (SensorSpec(cutoff_hz=80.0, filter_order=2, filter="analog"),
                               ControllerSpec(integral="clamped", integral_limit=2.0)),
    "sensor delay, computation delay": (SensorSpec(delay_samples=2, cutoff_hz=150.0),
                                        ControllerSpec(integral="in_contact", computation_delay=1)),
    "first-order analog filter, delay, printed": (SensorSpec(cutoff_hz=60.0, filter="analog", delay_samples=1),
                                                  ControllerSpec(integral="always", computation_delay=1)),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_compiled_runs_equal_the_numpy_step(case: str) -> None:
    sensor, controller = CASES[case]
    task = ApproachTask(T=1e-3, f_dn=10.0, setpoint_depth=0.02, start_offset=0.02, settle=0.8,
                        sensor=sensor, controller=controller)
    ref = approach_runs(GAINS, BETA, STIFFNESS, SPEED, task=task, engine="numpy", max_force=25.0)
    got = approach_runs(GAINS, BETA, STIFFNESS, SPEED, task=task, engine="compiled", max_force=25.0)
    assert np.array_equal(got.impacted, ref.impacted) and got.impacted.all()
    assert np.array_equal(got.lost_contact, ref.lost_contact)
    assert np.array_equal(got.ok, ref.ok)
    for name in ("peak_force", "impact_speed", "impact_integral", "impact_time"):
        np.testing.assert_allclose(getattr(got, name), getattr(ref, name), rtol=RTOL, atol=0.0, err_msg=name)
    # the batch is not trivial: some runs bounce or exceed the limit, others pass
    assert 0 < int(ref.ok.sum()) < ref.ok.size


def test_runs_that_lose_contact_end_alike() -> None:
    # little damping and a stiff surface at a slow sample rate: every run bounces off
    gains = Gains(kp=5000.0, kd=1.0, kf=0.0, ki=50.0)
    task = ApproachTask(T=5e-3, f_dn=10.0, setpoint_depth=0.02, start_offset=0.01, settle=2.0)
    ref = approach_runs(gains, 10.0, [1e6, 1e7, 1e8], 0.05, task=task, engine="numpy")
    got = approach_runs(gains, 10.0, [1e6, 1e7, 1e8], 0.05, task=task, engine="compiled")
    assert ref.lost_contact.all() and np.array_equal(got.lost_contact, ref.lost_contact)
    np.testing.assert_allclose(got.peak_force, ref.peak_force, rtol=RTOL)
    np.testing.assert_allclose(got.impact_time, ref.impact_time, rtol=RTOL)


def test_an_unknown_engine_is_named() -> None:
    task = ApproachTask(T=1e-3, f_dn=10.0, setpoint_depth=0.02, start_offset=0.02, settle=0.5)
    with pytest.raises(SpecError, match="engine"):
        approach_runs(GAINS, 10.0, 1e4, 0.01, task=task, engine="fast")
