"""``lyapforce tune --report DIR``: the main job's report, reusing tune's bounds and design."""

from __future__ import annotations

from pathlib import Path

from pypdf import PdfReader
from typer.testing import CliRunner

from lyapforce.cli import app
from lyapforce.cli.tune import write_tune_report
from lyapforce.spec import load_problem
from lyapforce.workflow import design

POINT = Path(__file__).resolve().parents[1] / "examples" / "point_mass.toml"
runner = CliRunner()


def test_report_uses_the_design_tune_printed(tmp_path, monkeypatch):
    run = design(load_problem(POINT), show_progress=False)
    calls = []
    import lyapforce.sampled as sampled
    import lyapforce.workflow as workflow

    # The job must not bound or design again: fail loudly if the workflow's steps run.
    monkeypatch.setattr(workflow, "tune", lambda *a, **k: calls.append("tune"))
    monkeypatch.setattr(sampled, "tune_sampled", lambda *a, **k: calls.append("tune_sampled"))
    monkeypatch.setattr(workflow, "plant_bounds_for", lambda *a, **k: calls.append("bounds"))
    files = write_tune_report(run, tmp_path / "rep", problem_file=POINT, quiet=True, quick=True)
    assert calls == []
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
