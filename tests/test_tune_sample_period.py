"""``tune`` takes the controller's sample period T as a constraint (issue 7)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from lyapforce.cli.tune import tune_problem
from lyapforce.errors import InfeasibleError
from lyapforce.sampled import max_sample_period
from lyapforce.spec import SimulationSpec, load_problem

POINT = Path(__file__).resolve().parents[1] / "examples" / "point_mass.toml"


def _with_period(T: float):
    prob = load_problem(POINT)
    return replace(prob, simulation=SimulationSpec(duration=1.0, sample_period=T))


def test_design_meets_the_period_and_its_limit_lies_above_it():
    run = tune_problem(_with_period(1e-3), show_progress=False)
    assert run.result.certified
    assert run.sampled is not None and run.sampled.verdict.stable
    assert run.sampled.verdict.spectral_radius < 1.0
    limit = max_sample_period(
        run.result.gains, run.bounds, (run.problem.environment.stiffness_min, run.problem.environment.stiffness_max)
    )
    assert limit.max_period > 1e-3


def test_continuous_design_skips_the_constraint():
    run = tune_problem(_with_period(1e-3), show_progress=False, sample_period=False)
    assert run.sampled is None


def test_too_slow_a_controller_is_infeasible_and_says_what_to_relax():
    with pytest.raises(InfeasibleError, match="sample_period") as info:
        tune_problem(_with_period(0.2), show_progress=False)
    assert "simulation.sample_period" in info.value.blocking
