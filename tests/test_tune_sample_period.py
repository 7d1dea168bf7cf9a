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
        assert hint.startswith("Lower simulation.sample_period") and hint.endswith("raise limits.kd.max.")

    from lyapforce.spec import SensorSpec

    filtered = replace(prob, limits=at_zero, sensor=SensorSpec(cutoff_hz=2.0))
    with pytest.raises(InfeasibleError) as info:
        design(filtered, show_progress=False)
    text = info.value.suggestion
    assert "Raise sensor.cutoff_hz" in text and "delay_samples" not in text
    assert "limits.kf.min" not in text
    assert "sensor's filter." in str(info.value)
