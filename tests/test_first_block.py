"""The main job's first block (issue 24): one line per question, a mark each, at most 8 lines;
CERTIFIED never stands alone when a line fails."""

from __future__ import annotations

from dataclasses import replace

import pytest

from lyapforce.job import run_job
from lyapforce.report.wording import MARK_FAIL, MARK_PASS, first_block, first_block_text
from lyapforce.spec import ControllerSpec, default_problem

#: The practice the tool recommends, which the built-in default problem demonstrates: the
#: integral only in contact and the set point at 0.02 m/s, half the bounce-free approach speed
#: the envelope finds (0.0405 m/s).
RECOMMENDED = ControllerSpec(integral="in_contact", approach_speed_limit=0.02)


def test_the_default_problem_is_the_recommended_practice():
    assert default_problem().controller == RECOMMENDED


@pytest.fixture(scope="module")
def default_job():
    return run_job(default_problem(), show_progress=False, quick=True)


def test_first_block_of_the_default_problem_when_everything_passes(default_job):
    lines = first_block_text(default_job, "out/report.html")
    assert len(lines) <= 8
    assert lines[0] == "verdict: CERTIFIED: every answer below passes (each says what it rests on)"
    questions = [ln.split(":")[0].strip()[2:] for ln in lines[1:-1]]
    assert questions == ["stable in contact", "stiffest safe surface for this digital loop",
                         "bounce-free approach", "peak force", "sampled-data margin"]
    fb = first_block(default_job)
    assert all(ln["ok"] is not False for ln in fb["lines"])
    assert all(ln["mark"] == MARK_PASS for ln in fb["lines"] if ln["ok"])
    assert "set point moves at 0.02 m/s" in lines[3]
    assert "design.max_force not set" in lines[4]
    own = default_job.envelope.approach_at  # the impact at the default's own set-point speed
    assert f"{own.peak_force:.4g} N at the set point's 0.02 m/s" in lines[4]
    # the peak of the designed law's runs, not of the full-compensation comparison (9)+(11)
    paper = max(r.metrics.peak_force for r in default_job.runs if r.controller == "paper")
    full = max(r.metrics.peak_force for r in default_job.runs if r.controller == "full")
    assert paper != full
    assert "in the simulations of law (16)" in lines[4]
    assert f"{paper:.4g} N in the simulations of law (16)" in lines[4]
    assert lines[-1] == '  what each answer covers: "What this covers" in out/report.html#covers'


def test_first_block_when_one_line_fails():
    """The printed integral ("always") winds up in free space: no bounce-free approach, and the
    verdict says so beside CERTIFIED."""
    p = replace(default_problem(), controller=ControllerSpec())
    assert p.controller.integral == "always"
    job = run_job(p, show_progress=False, quick=True)
    lines = first_block_text(job)
    assert len(lines) <= 8
    assert lines[0].startswith("verdict: CERTIFIED in contact, but ")
    assert "bounce-free approach" in lines[0]
    approach = next(ln for ln in lines if ln.strip()[2:].startswith("bounce-free approach"))
    assert approach.strip().startswith(MARK_FAIL)
    fb = first_block(job)
    assert not fb["ok"]
    # the problem asks for no approach speed or force limit: the failing answer is
    # shown and marked, but the job is "met" (exit 0 of tune --report)
    assert fb["met"] and not next(ln for ln in fb["lines"] if ln["question"] == "bounce-free approach")["required"]


def test_a_failing_required_answer_makes_the_job_not_met(default_job):
    """A force limit the runs exceed (10.5 N, just above f_d = 10 N) is a requirement the
    problem sets: the job is not met."""
    assert first_block(default_job)["met"]
    strict = replace(default_job, problem=replace(
        default_job.problem, design=replace(default_job.problem.design, max_force=10.5)))
    fb = first_block(strict)
    peak = next(ln for ln in fb["lines"] if ln["question"] == "peak force")
    assert peak["required"] and peak["ok"] is False and peak["mark"] == MARK_FAIL
    assert not fb["met"] and not fb["ok"]


def test_the_report_keeps_the_printed_integral_as_the_comparison_case(default_job):
    from lyapforce.report.wording import summary_groups

    env = default_job.envelope
    assert env.controller.integral == "in_contact" and env.comparison is not None
    text = env.comparison_text()
    assert text.startswith("with the integral as printed in (16) (always): ")
    # the printed integral winds up in free space: it bounces where in_contact does not
    assert "no bounce-free approach" in text
    # ... and its bounce and peaks at the default's set-point speed, beside the recommended law's
    at, own = env.comparison_at, env.approach_at
    assert at.speed == own.speed == 0.02 and at.runs == own.runs == 9
    assert at.lost_contact > 0 and own.lost_contact == 0 and at.peak_force > own.peak_force
    assert (f"at the set point speed 0.02 m/s: peak force {at.peak_force:.4g} N, {at.lost_contact} of 9 "
            f"(β, k) runs lose contact (in_contact integral: {own.peak_force:.4g} N, 0 of 9)") in text
    rows = {r["label"]: r["value"] for g in summary_groups(default_job) for r in g["rows"]}
    assert rows["comparison case: the paper's integral as printed"].startswith(
        "with the integral as printed in (16) (always)")


def test_quick_runs_cover_the_set_point_ramp(default_job):
    """The quick job's 1 s runs ended before the default's 2 s ramp reached the table: the
    campaign never touched it and the first block said "0 N in the campaign". Quick runs now
    last the ramp plus 1.5 s, and a note says so."""
    assert any(n.startswith("Quick mode: runs of 3.5 s instead of 1 s") for n in default_job.notes)
    assert default_job.campaign_peak_force > default_job.problem.task.force
    line = next(ln for ln in first_block_text(default_job) if "peak force" in ln)
    assert " 0 N in the campaign" not in line


def test_an_empty_guaranteed_region_is_said_in_the_headline_and_the_first_line(default_job):
    """Both sides: the default's region is not empty and nothing is said; with an empty one (as
    on the 6-DOF example, where the integral state alone is above the largest level set) the
    first line and the headline say that no initial condition is guaranteed."""
    roa = default_job.beyond.attraction
    assert roa is not None and not roa.empty
    lines = first_block_text(default_job)
    assert "no initial condition is guaranteed" not in " ".join(lines)
    none = replace(roa, rest_value=roa.level)  # V at rest reaches c*: the region is empty
    assert none.empty
    empty = replace(default_job, beyond=replace(default_job.beyond, attraction=none))
    lines = first_block_text(empty)
    assert lines[0] == ("verdict: CERTIFIED in contact, but no initial condition is guaranteed (the region "
                        "from V (29) is empty; the first line says why)")
    assert "is empty: no start is guaranteed (with the force integral starting at zero, V = " in lines[1]
    assert lines[1].endswith("; try a larger workspace.e_max)") and "stable in contact" in lines[1]  # the why
