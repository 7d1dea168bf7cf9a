"""``tune`` takes the controller's sample period T as a constraint (issue 7)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from lyapforce.analysis.sampled import max_sample_period
from lyapforce.errors import InfeasibleError
from lyapforce.gains.workflow import design
from lyapforce.spec import SimulationSpec, load_problem
from lyapforce.status import SamplePeriodStatus

POINT = Path(__file__).resolve().parents[1] / "examples" / "point_mass.toml"


def _with_period(T: float):
    prob = load_problem(POINT)
    return replace(prob, simulation=SimulationSpec(duration=1.0, sample_period=T))


def test_design_meets_the_period_and_its_limit_lies_above_it():
    run = design(_with_period(1e-3), show_progress=False)
    assert run.certified and run.tuned is not None and run.tuned.certified
    assert run.sampled_tune is not None and run.sampled is not None and run.sampled.stable
    assert run.sampled.spectral_radius < 1.0
    assert run.sample_period in (SamplePeriodStatus.MET, SamplePeriodStatus.MET_KF_CAPPED)
    limit = max_sample_period(
        run.gains, run.plant, (run.problem.environment.stiffness_min, run.problem.environment.stiffness_max)
    )
    assert limit.max_period > 1e-3


def test_continuous_design_skips_the_constraint():
    run = design(_with_period(1e-3), show_progress=False, sample_period=False)
    assert run.sampled is None and run.sampled_tune is None
    assert run.sample_period is SamplePeriodStatus.IGNORED


def test_too_slow_a_controller_is_infeasible_and_says_what_to_relax():
    with pytest.raises(InfeasibleError, match="sample_period") as info:
        design(_with_period(0.2), show_progress=False)
    assert "simulation.sample_period" in info.value.blocking


def test_the_hint_names_only_settings_that_can_still_move():
    """limits.kf.min is advised only when above 0; the sensor's filter and delay only when set."""
    from lyapforce.gains.sampled_design import sampled_hint
    from lyapforce.spec import GainLimits, Range

    prob = _with_period(0.2)
    at_zero = replace(prob.limits, kf=Range(0.0, 5.0, "limits.kf"))
    above = replace(prob.limits, kf=Range(0.5, 5.0, "limits.kf"))
    assert isinstance(prob.limits, GainLimits)
    assert "limits.kf.min" not in sampled_hint(at_zero)
    assert "lower limits.kf.min" in sampled_hint(above)
    for hint in (sampled_hint(at_zero), sampled_hint(above)):
        assert hint.startswith("Lower simulation.sample_period") and "widen limits.kd" in hint
        assert "raise limits.kd.max" not in hint  # at a slow T, less damping is what helps

    from lyapforce.spec import SensorSpec

    filtered = replace(prob, limits=at_zero, sensor=SensorSpec(cutoff_hz=2.0))
    with pytest.raises(InfeasibleError) as info:
        design(filtered, show_progress=False)
    text = info.value.suggestion
    assert "Raise sensor.cutoff_hz" in text and "delay_samples" not in text
    assert "limits.kf.min" not in text
    assert "sensor's filter." in str(info.value)


DEFAULT = Path(__file__).resolve().parents[1] / "examples" / "default.toml"


@pytest.fixture(scope="module")
def slow_default():
    """The default UR5 task at T = 20 ms (the new-user trial): its first design, k_D = 500 N·s/m at
    k_F = 0, is unstable at T whatever k_F, while gains with less damping are certified and stable."""
    from lyapforce.analysis.stiffness import SamplePeriodConstraint
    from lyapforce.gains.workflow import problem_bounds

    prob = load_problem(DEFAULT)
    prob = replace(prob, simulation=replace(prob.simulation, sample_period=0.02))
    pb = problem_bounds(prob, show_progress=False)
    return prob, pb, SamplePeriodConstraint.from_problem(prob, pb.plant)


def test_largest_gain_passes_and_a_little_more_fails(slow_default):
    """Both sides of the limit the bisection finds: the returned k_D (k_I) passes the constraint,
    0.5 % above it fails; the scan's start (the failing design) fails; None when nothing passes."""
    from lyapforce.spec import Gains

    _, _, c = slow_default
    g = Gains(5000.0, 500.0, 0.0, 0.5)
    assert not c.satisfied(g)
    kd = c.largest_gain(g, "kd", 10.0)
    assert kd is not None and 10.0 < kd < 500.0
    assert c.satisfied(replace(g, kd=kd)) and not c.satisfied(replace(g, kd=kd * 1.005))
    g2 = Gains(5000.0, 150.0, 0.0, 20.0)
    ki = c.largest_gain(g2, "ki", 0.5)
    assert ki is not None and c.satisfied(replace(g2, ki=ki)) and not c.satisfied(replace(g2, ki=ki * 1.005))
    passing = replace(g, kd=150.0)
    assert c.satisfied(passing) and c.largest_gain(passing, "kd", 10.0) == 150.0  # already passes: itself
    assert c.largest_gain(Gains(5000.0, 500.0, 0.0, 50.0), "kd", 400.0) is None  # 400-500 all fail


def test_a_slow_controller_gets_less_damping_not_an_infeasible_verdict(slow_default):
    """tune said no certified gains keep the loop stable at T = 20 ms (and advised raising
    limits.kd.max); lowering the k_D ceiling (then k_I's) finds certified gains that are stable at
    T, checked here by the constraint itself and by the largest stable T of the gains."""
    prob, pb, c = slow_default
    run = design(prob, bounds=pb, show_progress=False)
    assert run.certified and run.sample_period is SamplePeriodStatus.MET_KF_CAPPED
    assert run.sampled is not None and run.sampled.stable and c.satisfied(run.gains)
    lowered = dict(run.sampled_tune.lowered)
    assert "kd" in lowered and run.gains.kd <= lowered["kd"] < prob.limits.kd.hi
    limit = max_sample_period(run.gains, run.plant, (prob.environment.stiffness_min, prob.environment.stiffness_max))
    assert limit.max_period > 0.02
