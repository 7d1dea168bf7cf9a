"""``lyapforce tune --report DIR``: the main job's report, reusing tune's bounds and design."""

from __future__ import annotations

from pathlib import Path

import pytest
from pypdf import PdfReader
from typer.testing import CliRunner

from lyapforce.cli import app
from lyapforce.cli.tune import write_tune_report
from lyapforce.gains.workflow import design
from lyapforce.spec import load_problem

POINT = Path(__file__).resolve().parents[1] / "examples" / "point_mass.toml"
runner = CliRunner()


def test_report_uses_the_design_tune_printed(tmp_path, monkeypatch):
    run = design(load_problem(POINT), show_progress=False)
    calls = []
    import lyapforce.gains.sampled_design as sampled_design
    import lyapforce.gains.synthesis as synthesis
    import lyapforce.plant.bounds as bounds

    # The job must not bound or design again: fail loudly if the workflow's steps run (the
    # workflow imports them from their modules when it calls them).
    monkeypatch.setattr(synthesis, "tune", lambda *a, **k: calls.append("tune"))
    monkeypatch.setattr(sampled_design, "tune_sampled", lambda *a, **k: calls.append("tune_sampled"))
    monkeypatch.setattr(bounds, "plant_bounds_for", lambda *a, **k: calls.append("bounds"))
    files, job = write_tune_report(run, tmp_path / "rep", problem_file=POINT, quiet=True, quick=True)
    assert calls == [] and job.design.gains == run.gains
    html = files.html.read_text(encoding="utf-8")
    assert f"{run.gains.kp:.4g}" in html
    assert f"lyapforce tune {POINT} --report {tmp_path / 'rep'}" in html
    text = "".join(page.extract_text() for page in PdfReader(files.pdf).pages)
    assert "Certificate" in text


def test_report_folder_that_is_a_file_is_a_usage_error(tmp_path):
    f = tmp_path / "a-file"
    f.write_text("x")
    result = runner.invoke(app, ["tune", str(POINT), "--report", str(f), "-q"])
    assert result.exit_code == 2
    assert "is a file" in result.output


def test_report_folder_with_missing_parent_is_a_usage_error(tmp_path):
    result = runner.invoke(app, ["tune", str(POINT), "--report", str(tmp_path / "no" / "such"), "-q"])
    assert result.exit_code == 2
    assert "does not exist" in result.output


def test_report_json_is_the_job_result_and_matches_the_shipped_schema(tmp_path):
    """DIR/report.json: valid against lyapforce/data/report.schema.json (itself the schema the
    code generates), with the gains tune printed, the verdict's scope and peak forces."""
    import json

    import jsonschema

    from lyapforce.export.report_json import SCHEMA_PATH, job_document_schema

    shipped = json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))
    assert shipped == json.loads(json.dumps(job_document_schema(), ensure_ascii=False)), (
        "lyapforce/data/report.schema.json is stale: run "
        "`python -c 'from lyapforce.export.report_json import write_document_schema; write_document_schema()'`"
    )
    jsonschema.Draft202012Validator.check_schema(shipped)
    run = design(load_problem(POINT), show_progress=False)
    _, job = write_tune_report(run, tmp_path / "rep", problem_file=POINT, quiet=True, quick=True)
    doc = json.loads((tmp_path / "rep" / "report.json").read_text(encoding="utf-8"))
    jsonschema.validate(doc, shipped, cls=jsonschema.Draft202012Validator)
    assert doc["gains"] == {"kp": run.gains.kp, "kd": run.gains.kd, "kf": run.gains.kf, "ki": run.gains.ki}
    assert doc["rho"] == run.rho and doc["verdict"]["certified"] is run.certified
    assert doc["verdict"]["scope"]["loop"] == "nonlinear" and doc["verdict"]["scope"]["bounds"] == "given"
    assert doc["linearised"]["polytopic"]["scope"]["covers_robot"] is False
    assert doc["linearised"]["polytopic"]["scope"]["parameters"] == "frozen"
    for sim in doc["simulations"]:
        assert sim["metrics"]["peak_force"] > 0 and sim["scope"]["group"] == "simulation"
    assert doc["campaign"]["peak_force"] > 0 and doc["campaign"]["scope"]["covers_robot"] is False
    assert doc["versions"]["lyapforce"]
    # the first block, as the report shows it (new-user trial: report.json had the verdict only,
    # no answers): the same headline, marks and texts as the HTML's first block
    from lyapforce.report.wording import first_block

    ans, fb = doc["answers"], first_block(job)
    assert ans["headline"] == fb["headline"] and ans["met"] is fb["met"] and ans["ok"] is fb["ok"]
    assert [(ln["mark"], ln["question"], ln["answer"]) for ln in ans["lines"]] == [
        (ln["mark"], ln["question"], ln["answer"]) for ln in fb["lines"]]
    html = (tmp_path / "rep" / "report.html").read_text(encoding="utf-8")
    assert all(ln["question"] in html for ln in ans["lines"])
    assert ans["met"] is all(ln["ok"] is not False for ln in ans["lines"] if ln["required"])
    assert {ln["question"] for ln in ans["lines"]} >= {"stable in contact", "peak force"}
    # A document missing a required key, or with a wrong type, is refused by the schema.
    bad = dict(doc)
    del bad["verdict"]
    with pytest.raises(jsonschema.ValidationError, match="verdict"):
        jsonschema.validate(bad, shipped)
    bad = {**doc, "simulations": [{**doc["simulations"][0], "converged": "yes"}]}
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(bad, shipped)


def test_tune_headline_states_scope_assumptions_and_the_guaranteed_region():
    """tune's text output opens with the verdict, what it covers, the assumptions and the
    region of initial conditions lyapforce.analysis.attraction guarantees for the design."""
    from lyapforce.analysis.attraction import region_of_attraction

    result = runner.invoke(app, ["tune", str(POINT), "-q"])
    assert result.exit_code == 0, result.output
    head = result.stdout.split("\n\n")[0]
    assert head.startswith("verdict: CERTIFIED") and "for the bounds given" in head
    assert "assumptions: contact permanent" in head
    problem = load_problem(POINT)
    run = design(problem, show_progress=False)
    roa = region_of_attraction(run.gains, run.plant, problem.environment, 0.05, task=problem.task)
    assert f"‖e(0)‖ ≤ {roa.guaranteed_error:.6g} m at rest" in head
    assert "peak contact forces" in head  # where to get the simulations' evidence


def test_tune_json_carries_the_scope_of_its_verdict_and_decay_rate():
    import json

    result = runner.invoke(app, ["tune", str(POINT), "--json", "-q"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert doc["scope"]["loop"] == "nonlinear" and doc["scope"]["bounds"] == "given"
    fields = {k: v for k, v in doc["decay_rate_scope"].items() if k != "text"}
    assert fields == {
        "loop": "linearised", "inertia": "any SPD", "parameters": "frozen", "time": "continuous",
        "evidence": "sampled search", "bounds": None, "contact": "permanent",
        "group": "linearised", "covers_robot": False, "bounds_proven": None,
    }
    assert "not a proof" in doc["decay_rate_scope"]["text"]


def test_tune_report_prints_what_the_simulations_showed(tmp_path, monkeypatch):
    """After the job, ``tune --report`` prints each run's outcome (converged or not, contact
    losses, peak force and overshoot × f_d) and the campaign's worst, in the report's words."""
    import re

    import lyapforce.cli.tune as tune_cli
    from lyapforce.report.wording import run_label

    real, jobs = tune_cli.write_tune_report, []

    def quick(run, out_dir, **kw):  # noqa: ANN001, ANN202 - the job in quick mode (fast)
        files, job = real(run, out_dir, **{**kw, "quick": True})
        jobs.append(job)
        return files, job

    monkeypatch.setattr(tune_cli, "write_tune_report", quick)
    res = runner.invoke(app, ["tune", str(POINT), "--report", str(tmp_path / "rep"), "-q"])
    assert res.exit_code == 0, res.output
    (job,) = jobs
    text = res.stdout[res.stdout.index("(c) What the simulations showed (evidence, not proof"):]
    f_d = float(job.problem.task.force)
    # the impact result comes first, said to be outside the theorem, in the envelope's words
    impact = res.stdout[res.stdout.index("At impact (the theorem assumes contact is permanent"):]
    assert job.envelope is not None and job.envelope.summary() in impact.splitlines()[1]
    assert job.runs
    for r in job.runs:
        line = next(s for s in text.splitlines() if s.strip().startswith(f"simulation: {run_label(r)}:"))
        assert ("converged to x∞ and f_d" in line) is r.converged
        assert ("lost contact" in line) is (r.metrics.contact_losses > 0)
        # the printed peak is the run's metric (4 digits); the stored trace (a subsample of the
        # run) never exceeds it
        m = re.search(r"peak force ([0-9.]+) N \(([0-9.]+) × f_d\)", line)
        assert m is not None, line
        peak = r.metrics.peak_force
        assert float(m.group(1)) == pytest.approx(peak, rel=1e-3)
        assert float(m.group(2)) == pytest.approx(peak / f_d, rel=1e-3)
        assert float(max(r.trace.force)) <= peak * (1 + 1e-12)
        assert re.search(r"overshoot [0-9.]+ N \([0-9.]+ × f_d\)", line)
    sm = job.campaign.summary
    line = next(s for s in text.splitlines() if s.strip().startswith("campaign over sampled uncertainty:"))
    assert f"{sm.successes} of {sm.runs} runs succeeded; {sm.runs_lost_contact} lost contact at least once" in line
    assert "worst peak force" in line and "worst overshoot" in line
    m = re.search(r"worst peak force ([0-9.]+) N", line)
    assert float(m.group(1)) == pytest.approx(job.campaign_peak_force, rel=1e-3)


def test_ur5_report_json_matches_the_schema_with_its_branches():
    """A UR5 job's report.json (quick mode, the default problem: four IK branches) validates
    against the shipped schema, whose ``bounds.branches`` items are typed: an entry without
    its ``name``, or with λ_M as text, is refused."""
    import json

    import jsonschema

    from lyapforce.export.report_json import SCHEMA_PATH, job_document
    from lyapforce.job import run_job
    from lyapforce.spec import default_problem

    shipped = json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))
    job = run_job(default_problem(), show_progress=False, quick=True, source="built-in default")
    doc = json.loads(json.dumps(job_document(job), allow_nan=False))
    jsonschema.validate(doc, shipped, cls=jsonschema.Draft202012Validator)
    branches = doc["bounds"]["branches"]
    assert [b["name"] for b in branches] == ["left_up", "left_down", "right_up", "right_down"]
    assert doc["bounds"]["lambda_max"] == max(b["lambda_max"] for b in branches)
    assert {s["branch"] for s in doc["simulations"]} == {doc["bounds"]["lambda_max_at"]["branch"]}
    for broken in ({k: v for k, v in branches[0].items() if k != "name"},
                   {**branches[0], "lambda_max": "24 kg"},
                   {**branches[0], "lambda_max_at": {**branches[0]["lambda_max_at"], "x": [0.4, 0.0]}}):
        bad = {**doc, "bounds": {**doc["bounds"], "branches": [broken, *branches[1:]]}}
        with pytest.raises(jsonschema.ValidationError):
            jsonschema.validate(bad, shipped, cls=jsonschema.Draft202012Validator)
