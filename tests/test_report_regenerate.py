"""``reports/regenerate.py``, the script that writes the shipped sample reports, runs and writes them.

It once broke on a rename that no test saw (it is not part of the package). Here it is imported
from its file and run into a temporary folder on the point-mass example: with the main job
replaced by a made-up one (its call checked against :func:`lyapforce.job.run_job`'s signature;
what is measured is the script's wiring and the files it writes), and, marked slow, with the real
job in quick mode and over every example as the script runs.
"""

from __future__ import annotations

import dataclasses
import html as html_lib
import importlib.util
import inspect
import io
import re
from pathlib import Path

import pytest
from pypdf import PdfReader

import lyapforce.job as job_module
from lyapforce.report._format import fmt
from lyapforce.report.wording import summary_groups, verdict_text
from lyapforce.spec import load_problem

ROOT = Path(__file__).resolve().parents[1]
POINT = ROOT / "examples" / "point_mass.toml"
TINY = dataclasses.replace(job_module.QUICK, duration=0.05, campaign_runs=1, region_points=5, trace_points=20)


def _script():
    spec = importlib.util.spec_from_file_location("regenerate_under_test", ROOT / "reports" / "regenerate.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _text(markup: str) -> str:
    """The page's text: tags dropped, entities decoded, white space folded."""
    return " ".join(html_lib.unescape(re.sub(r"<[^>]+>", " ", markup)).split())


def _pdf_text(path: Path) -> str:
    reader = PdfReader(io.BytesIO(path.read_bytes()))
    return " ".join(" ".join(page.extract_text() or "" for page in reader.pages).split())


def _check_report(job, files, tmp_path: Path) -> None:
    """The two files hold the job's summary, its gains and the command that reproduces them."""
    name = load_problem(POINT).name
    assert files.html == tmp_path / f"{name}.html" and files.pdf == tmp_path / f"{name}.pdf"
    assert job.problem.name == name and job.source == "examples/point_mass.toml"

    page = files.html.read_text(encoding="utf-8")
    text = _text(page)
    assert f"Stability report: {name}" in text
    assert verdict_text(job) in text
    # Every statement of the summary, under its group's title, as the report states them.
    for group in summary_groups(job):
        assert group["title"] in text
        for row in group["rows"]:
            assert " ".join(f"{row['label']} {row['value']}".split()) in text, row
    # The gains table and the command that reproduces the report (this folder, quick mode).
    for key in ("kp", "kd", "kf", "ki"):
        cell = re.search(rf'id="gain-{key}">([^<]*)<', page)
        assert cell is not None and cell.group(1) == fmt(getattr(job.design.gains, key)), key
    command = (f"lyapforce report examples/point_mass.toml --html {tmp_path / name}.html "
               f"--pdf {tmp_path / name}.pdf --quick")
    assert job.command == command and command in text

    pdf = _pdf_text(files.pdf)
    assert files.pdf.read_bytes().startswith(b"%PDF")
    assert name in pdf and "Summary" in pdf
    assert ("NOT CERTIFIED" in pdf) == (not job.certified) and "CERTIFIED" in pdf


def test_regenerate_writes_the_report_of_the_job_it_runs(tmp_path, monkeypatch):
    from test_report import synthetic_job

    real = job_module.run_job
    calls = []

    def made_up(*args, **kwargs):
        bound = inspect.signature(real).bind(*args, **kwargs)  # a renamed argument fails here
        calls.append(bound.arguments)
        return dataclasses.replace(
            synthetic_job(), source=kwargs["source"], command=kwargs["command"], quick=kwargs["quick"]
        )

    monkeypatch.setattr(job_module, "run_job", made_up)
    job, files = _script().regenerate(POINT, tmp_path, quick=True)
    assert len(calls) == 1 and calls[0]["problem"] == load_problem(POINT)
    _check_report(job, files, tmp_path)


@pytest.mark.slow
def test_regenerate_runs_the_real_quick_job(tmp_path, monkeypatch):
    monkeypatch.setattr(job_module, "QUICK", TINY)
    job, files = _script().regenerate(POINT, tmp_path, quick=True)
    assert job.design.source.origin  # a real design
    _check_report(job, files, tmp_path)


@pytest.mark.slow
def test_regenerate_main_writes_every_example_into_the_reports_folder(tmp_path, monkeypatch):
    """The script's command-line entry point over all examples, into a stand-in reports folder."""
    script = _script()
    monkeypatch.setattr(script, "REPORTS", tmp_path)
    assert script.main([]) == 0
    for example in sorted((ROOT / "examples").glob("*.toml")):
        name = load_problem(example).name
        text = _text((tmp_path / f"{name}.html").read_text(encoding="utf-8"))
        assert f"Stability report: {name}" in text and "quick mode" not in text
        assert (tmp_path / f"{name}.pdf").stat().st_size > 10_000
