"""``lyapforce check`` on a digital controller judges its digital loop too (new-user trial: on a
problem with a sample period, CERTIFIED covered conditions (41)-(43) of the continuous-time
theorem only, and a line at the very end said the loop was not checked).

The loop at T, with the problem's sensor filter and delay, is judged as ``tune`` judges given
gains (the sampled-data scan of :class:`~lyapforce.analysis.stiffness.SamplePeriodConstraint`);
the headline says what CERTIFIED covers, and the exit code is 1 when the loop is unstable. Each
figure is compared with the library's scan run here, on a continuous and a digital problem,
text and ``--json``.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from lyapforce.analysis.conditions import check
from lyapforce.analysis.stiffness import SamplePeriodConstraint
from lyapforce.cli import app
from lyapforce.gains.workflow import problem_bounds
from lyapforce.spec import Gains, load_problem

ROOT = Path(__file__).resolve().parents[1]
SENSOR = ROOT / "examples" / "ur5_sensor.toml"  # T = 1 ms, 100 Hz second-order filter, 2-sample delay
POINT = ROOT / "examples" / "point_mass.toml"  # no [simulation]: T = 1 ms by default
STABLE = Gains(kp=5000.0, kd=500.0, kf=0.0, ki=4.83)
UNSTABLE = Gains(kp=5000.0, kd=500.0, kf=5.0, ki=40.0)  # (41)-(43) hold; the loop at T does not

runner = CliRunner()


def _flags(g: Gains) -> list[str]:
    return ["--kp", repr(g.kp), "--kd", repr(g.kd), "--kf", repr(g.kf), "--ki", repr(g.ki)]


def _run(path: Path | None, g: Gains, *extra: str) -> tuple[int, str]:
    args = ["check", *([] if path is None else [str(path)]), *_flags(g), "--quiet", *extra]
    r = runner.invoke(app, args)
    assert "Traceback" not in r.output
    return r.exit_code, r.stdout


def _library(path: Path, g: Gains):  # noqa: ANN202 - (certified, SampledVerdict)
    """The library's own answers: (41)-(43) and the sampled-data scan at the problem's T."""
    prob = load_problem(path)
    pb = problem_bounds(prob, show_progress=False)
    env = prob.environment
    theorem = check(g, pb.plant, stiffness=(env.stiffness_min, env.stiffness_max)).certified
    return theorem, SamplePeriodConstraint.from_problem(prob, pb.plant, with_sensor=True).verdict(g)


@pytest.fixture(scope="module")
def continuous(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The point-mass example as a continuous-time controller (T = 0)."""
    path = tmp_path_factory.mktemp("continuous") / "point_continuous.toml"
    path.write_text(POINT.read_text(encoding="utf-8") + "\n[simulation]\nsample_period = 0.0\n", encoding="utf-8")
    assert load_problem(path).simulation.sample_period == 0.0
    return path


POINT_GAINS = Gains(kp=400.0, kd=60.0, kf=1.0, ki=5.0)


def test_a_continuous_problem_keeps_the_plain_verdict(continuous: Path) -> None:
    code, out = _run(continuous, POINT_GAINS)
    assert code == 0
    lines = out.splitlines()
    assert lines[0] == "verdict: CERTIFIED (exit code 0)"
    # the verdict is printed once: without a digital loop the conditions' block does not repeat it
    assert sum(ln.startswith("verdict:") for ln in lines) == 1 and "verdict: CERTIFIED" not in lines
    assert "conditions (41)-(43), continuous time" not in out
    assert "digital loop" not in out and "not checked here" not in out
    code, out = _run(continuous, POINT_GAINS, "--json")
    doc = json.loads(out)
    assert code == 0 and doc["certified"] is True
    assert doc["sample_period_status"] == "continuous" and doc["sampled"] is None


def test_flags_without_a_problem_have_no_digital_loop() -> None:
    bounds = ["--lambda-max", "6", "--phi", "4", "--lambda-min", "2"]
    code, out = _run(None, POINT_GAINS, *bounds)
    assert code == 0 and out.splitlines()[0] == "verdict: CERTIFIED (exit code 0)"
    doc = json.loads(_run(None, POINT_GAINS, *bounds, "--json")[1])
    assert doc["sample_period_status"] == "continuous" and doc["sampled"] is None


def test_a_stable_digital_loop_is_said_in_the_verdict() -> None:
    theorem, v = _library(SENSOR, STABLE)
    assert theorem and v.stable  # the case's premise
    code, out = _run(SENSOR, STABLE)
    assert code == 0
    lines = out.splitlines()
    assert lines[0] == ("verdict: CERTIFIED (exit code 0): conditions (41)-(43), for continuous time; the digital "
                        "loop at T = 0.001 s is stable on its scan (below)")
    loop = lines[2]
    assert loop.startswith("  digital loop: ZOH at T = 1 ms (1000 Hz), a 100 Hz second-order")
    assert "2-sample sensor delay" in loop
    assert f"stable on a scan of {v.samples} (β, k) points, largest spectral radius {v.spectral_radius:.6g}" in loop
    assert "not a proof" in loop
    # the conditions' own block no longer reads as the whole verdict
    assert "conditions (41)-(43), continuous time: CERTIFIED" in lines
    assert "verdict: CERTIFIED" not in lines and "not checked here" not in out
    assert any(ln.startswith("  guaranteed region") for ln in lines)


def test_a_stable_digital_loop_in_json_is_the_librarys_scan() -> None:
    _, v = _library(SENSOR, STABLE)
    code, out = _run(SENSOR, STABLE, "--json")
    doc = json.loads(out)
    assert code == 0 and doc["certified"] is True
    assert doc["sample_period_status"] == "met"
    s = doc["sampled"]
    assert s["stable"] is True and s["samples"] == v.samples
    assert s["spectral_radius"] == pytest.approx(v.spectral_radius, rel=1e-12)
    assert s["sample_period"] == 0.001 and s["sensor"]["delay_samples"] == 2 and s["sensor"]["cutoff_hz"] == 100.0


def test_an_unstable_digital_loop_is_not_certified_and_exits_1() -> None:
    theorem, v = _library(SENSOR, UNSTABLE)
    assert theorem and not v.stable  # (41)-(43) hold: only the digital loop fails
    code, out = _run(SENSOR, UNSTABLE)
    assert code == 1
    lines = out.splitlines()
    assert lines[0].startswith("verdict: NOT certified for this digital loop (exit code 1): the digital loop at "
                               "T = 0.001 s is UNSTABLE")
    assert "conditions (41)-(43) hold, for continuous time only" in lines[0]
    assert "sampled-data loop UNSTABLE: stability is first lost at k = " in lines[2]
    assert f"{v.first_loss[0]:.4g} N/m" in lines[2]
    assert lines[3].startswith("  what to do: Lower simulation.sample_period")
    assert not any(ln.startswith("  guaranteed region") for ln in lines)
    assert "conditions (41)-(43), continuous time: CERTIFIED" in lines
    code, out = _run(SENSOR, UNSTABLE, "--json")
    doc = json.loads(out)
    assert code == 1
    # `certified` means what it means in the exported parameter set: for the controller that runs
    # the gains; (41)-(43) alone is `theorem_certified` (new-user trial: `certified: true`, exit 1)
    assert doc["theorem_certified"] is True and doc["certified"] is False
    assert doc["sample_period_status"] == "violated"
    assert doc["sampled"]["stable"] is False
    assert doc["sampled"]["first_loss"] == pytest.approx(list(v.first_loss), rel=1e-12)


def test_failed_conditions_on_a_digital_problem_say_both() -> None:
    bad = Gains(kp=4000.0, kd=5.0, kf=1.0, ki=5.0)
    theorem, v = _library(POINT, bad)
    assert not theorem
    code, out = _run(POINT, bad)
    assert code == 1
    head = out.splitlines()[0]
    assert head == ("verdict: NOT certified (exit code 1): conditions (41)-(43) fail; the digital loop at "
                    f"T = 0.001 s is {'stable' if v.stable else 'UNSTABLE'} on its scan (below)")
    assert "nearest certified gains, found by running: lyapforce repair" in out
    doc = json.loads(_run(POINT, bad, "--json")[1])
    assert doc["certified"] is False and doc["repair_command"].startswith("lyapforce repair")
    assert doc["sample_period_status"] == ("met" if v.stable else "violated")


@pytest.mark.slow  # the example's 6-DOF bounds (about 8 s)
def test_a_six_dof_digital_problem_is_judged_as_tune_judges_it() -> None:
    example = ROOT / "examples" / "ur5_6dof_digital.toml"
    g = Gains(kp=5000.0, kd=500.0, kf=0.0, ki=4.0)
    _, v = _library(example, g)
    code, out = _run(example, g, "--json")
    doc = json.loads(out)
    assert code == (0 if v.stable else 1)
    assert doc["sample_period_status"] == ("met" if v.stable else "violated")
    assert doc["sampled"]["spectral_radius"] == pytest.approx(v.spectral_radius, rel=1e-12)
    assert doc["six_dof"] is not None


def test_the_verdict_is_the_one_design_gives_given_gains(continuous: Path) -> None:
    """check's digital verdict (:func:`sample_period_verdict`) is the sample-period rule that
    :func:`design` applies to given gains (what tune, simulate and export use), on both sides."""
    from lyapforce.gains.workflow import design, sample_period_verdict
    from lyapforce.status import SamplePeriodStatus

    for g in (POINT_GAINS, Gains(kp=4000.0, kd=5.0, kf=5.0, ki=50.0)):
        prob = load_problem(POINT)
        d = design(prob, g)
        status, v = sample_period_verdict(prob, d.plant, g)
        assert status is d.sample_period and v.stable is d.sampled.stable
        assert v.spectral_radius == d.sampled.spectral_radius and v.samples == d.sampled.samples
    assert sample_period_verdict(load_problem(continuous), d.plant, POINT_GAINS) == (SamplePeriodStatus.CONTINUOUS, None)
