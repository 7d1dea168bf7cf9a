"""What a fresh-clone review found the command line claiming, each with the test that would have caught it.

1. ``check`` on gains that fail claimed a "proved" scope, and printed γ* with no word that it is
   a supremum over ρ, not a value at the ρ the user gave.
2. An empty guaranteed region printed as bounds of 0 (the region itself: test_attraction.py).
3. ``tune --report DIR`` said the simulations were "not run by tune".
4. The margin advice named ``safety_factor``, a setting no problem file can hold.

(A scheduler without workers: test_campaign.py; the small messages: test_cli_messages.py.)
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from typer.testing import CliRunner

from lyapforce.analysis.conditions import check
from lyapforce.cli import app
from lyapforce.spec import Gains, PlantBounds, load_problem

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[1]
POINT = ROOT / "examples" / "point_mass.toml"
PROVEN = ROOT / "examples" / "ur5_proven.toml"

#: The review's gains: the window of (41)-(43) is (4, 7.58) 1/s, so ρ = 100 fails (41) and (43).
REVIEW_GAINS = ["--kp", "5000", "--kd", "500", "--kf", "0", "--ki", "4", "--lambda-max", "40", "--phi", "27"]


# --------------------------------------------------------------------------- 1. check's scope and γ*
def test_check_that_fails_at_the_rho_given_claims_no_proof_and_labels_gamma():
    res = runner.invoke(app, ["check", *REVIEW_GAINS, "--rho", "100"])
    assert res.exit_code == 1, res.output
    out = res.stdout
    scope = next(line for line in out.splitlines() if line.strip().startswith("scope:"))
    assert scope.strip().startswith("scope: checked, nothing proved")
    assert "re-checked numerically" not in scope
    gamma = next(line for line in out.splitlines() if line.startswith("robustness γ*"))
    assert "not a value at the ρ used" in gamma and "ρ_42 = 4 1/s" in gamma
    assert "at the ρ used (100 1/s) (41) and (43) fail" in out
    assert "choose ρ inside the window (4, 7.57576) 1/s" in out

    doc = json.loads(runner.invoke(app, ["check", *REVIEW_GAINS, "--rho", "100", "--json"]).stdout)
    assert doc["certified"] is False
    assert doc["scope"]["evidence"] == "not proved"
    assert doc["robustness_rho"] == pytest.approx(4.0, rel=1e-12)  # ρ_42 = k_I/(1 + k_F)


def test_check_that_passes_keeps_the_proved_scope_and_no_failure_line():
    res = runner.invoke(app, ["check", *REVIEW_GAINS])
    assert res.exit_code == 0, res.output
    scope = next(line for line in res.stdout.splitlines() if line.strip().startswith("scope:"))
    assert scope.strip().startswith("scope: proved:") and "nothing proved" not in scope
    assert "at the ρ used (" not in res.stdout
    doc = json.loads(runner.invoke(app, ["check", *REVIEW_GAINS, "--json"]).stdout)
    assert doc["certified"] is True and doc["scope"]["evidence"] == "proven"


def test_gamma_is_attained_at_the_window_lower_end_not_at_the_rho_used():
    """The label's claim, checked on both sides: λ_M and Φ times γ*(1 − δ) are certified at a ρ
    just above ρ_42; times γ*(1 + δ) no ρ works; and at ρ = 100 even the nominal bounds fail."""
    g, b = Gains(kp=5000.0, kd=500.0, kf=0.0, ki=4.0), PlantBounds(lambda_max=40.0, phi=27.0)
    gamma = check(g, b).margins.robustness
    rho_42 = g.ki / (1.0 + g.kf)
    delta = 1e-3  # relative step either side of γ*; the window's width scales with it

    def scaled(f: float) -> PlantBounds:
        return PlantBounds(lambda_max=f * b.lambda_max, phi=f * b.phi)

    inside = check(g, scaled(gamma * (1 - delta)))
    assert inside.rho_interval is not None and inside.rho_interval[0] == pytest.approx(rho_42)
    assert check(g, scaled(gamma * (1 - delta)), rho=rho_42 * (1 + delta ** 2)).certified
    assert check(g, scaled(gamma * (1 + delta))).rho_interval is None
    assert not check(g, b, rho=100.0).certified


def test_not_certified_design_json_says_nothing_is_proved():
    """The provenance keys every command's JSON shares (simulate here) carry the same scope."""
    res = runner.invoke(app, ["simulate", str(POINT), "--kp", "5000", "--kd", "1", "--kf", "0", "--ki", "100",
                              "--duration", "0.05", "--json", "-q"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["certified"] is False and doc["scope"]["evidence"] == "not proved"


def test_repair_labels_gamma_as_the_best_over_the_window():
    res = runner.invoke(app, ["repair", *REVIEW_GAINS])
    assert res.exit_code == 0, res.output
    gamma = next(line for line in res.stdout.splitlines() if line.startswith("robustness γ*"))
    assert "the best over the window" in gamma and "not a value at the ρ used" in gamma


# --------------------------------------------------------------------------- 2. empty region (CLI)
def test_tune_says_an_empty_region_is_empty_and_what_to_try():
    res = runner.invoke(app, ["tune", str(PROVEN), "-q"])
    assert res.exit_code == 0, res.output
    line = next(s for s in res.stdout.splitlines() if "guaranteed region" in s)
    assert "empty:" in line and "larger e_max" in line and "contains the larger ball" in line
    assert "‖e(0)‖ ≤ 0 m" not in line and "≤ 0 m/s" not in line


def test_tune_prints_a_nonempty_region_as_bounds():
    res = runner.invoke(app, ["tune", str(POINT), "-q"])
    assert res.exit_code == 0, res.output
    line = next(s for s in res.stdout.splitlines() if "guaranteed region" in s)
    assert "empty" not in line
    m = re.search(r"‖e\(0\)‖ ≤ ([0-9.e+-]+) m at rest", line)
    assert m is not None and float(m.group(1)) > 0.0


# --------------------------------------------------------------------------- 3. tune --report
def test_tune_with_report_says_where_the_simulations_are(tmp_path, monkeypatch):
    import lyapforce.cli.tune as tune_cli
    from lyapforce.report import ReportFiles

    out = tmp_path / "rep"

    def fake_report(run, out_dir, **_kw):  # the job's simulations are not what is tested here
        return ReportFiles(html=Path(out_dir) / "report.html", pdf=Path(out_dir) / "report.pdf"), fake_job

    import lyapforce.report.wording as wording

    monkeypatch.setattr(tune_cli, "render_simulations", lambda job: "(c) What the simulations showed: …")
    fake_job = None
    # the first block (issue 24) comes from the job: faked here with what it prints
    monkeypatch.setattr(wording, "first_block_text",
                        lambda job, report=None: ["verdict: CERTIFIED: every answer below passes (each says what it rests on)",
                                                  f'  what each answer covers: "What this covers" in {report}#covers'])
    monkeypatch.setattr(wording, "first_block", lambda job: {"ok": True, "met": True})

    monkeypatch.setattr(tune_cli, "write_tune_report", fake_report)
    res = runner.invoke(app, ["tune", str(POINT), "--report", str(out), "-q"])
    assert res.exit_code == 0, res.output
    lines = res.stdout.splitlines()
    # tune --report opens with the job's first block, which names where the scope is; the long
    # headline is not printed beside it
    assert lines[0] == "verdict: CERTIFIED: every answer below passes (each says what it rests on)"
    assert lines[1] == f'  what each answer covers: "What this covers" in {out / "report.html"}#covers'
    assert not any(s.startswith("verdict: CERTIFIED — ") for s in lines)
    assert "(c) What the simulations showed: …" in lines
    # without --report the headline still points to where they can be run
    plain = runner.invoke(app, ["tune", str(POINT), "-q"]).stdout
    line = next(s for s in plain.splitlines() if s.strip().startswith("simulations:"))
    assert "not run by tune" in line and "--report DIR" in line


# --------------------------------------------------------------------------- 4. margin advice
def test_margin_advice_names_settings_that_exist(tmp_path):
    """The sampled-bounds advice of `bounds` (its note) and of `tune` (its NOTE) is one text, and
    each setting it names is accepted where it says: problem-file fields and command flags."""
    from lyapforce.plant.bounds import compute_bounds
    from lyapforce.plant.robots import load_robot
    from lyapforce.spec import BOUNDS_METHODS, default_problem
    from lyapforce.status import BoundsKind

    hint = BoundsKind.SAMPLED.hint
    assert hint in BoundsKind.SAMPLED.describe()  # tune's NOTE prints describe()
    p = default_problem()
    r = compute_bounds(load_robot(p.robot), p.workspace, samples=0, refine=False, show_progress=False)
    assert any(hint in n for n in r.notes), r.notes
    assert "safety_factor for margin" not in " ".join(r.notes)
    for path in (ROOT / "lyapforce").rglob("*.py"):
        assert "safety_factor for margin" not in path.read_text(encoding="utf-8"), path
    # the problem-file fields it names validate ...
    f = tmp_path / "p.toml"
    f.write_text(POINT.read_text(encoding="utf-8").replace("robustness_min = 1.5", "robustness_min = 2.0"),
                 encoding="utf-8")
    assert load_problem(f).design.robustness_min == 2.0
    assert "design.robustness_min" in hint and 'workspace.method = "proven"' in hint
    assert "proven" in BOUNDS_METHODS
    # ... and the flags it names are the commands' own
    for command, flag in (("bounds", "--safety-factor"), ("bounds", "--proof"), ("repair", "--robustness")):
        assert f"{command} {flag}" in hint
        assert flag in runner.invoke(app, [command, "--help"], terminal_width=200).stdout


def test_repair_of_certified_gains_says_no_solver_was_needed():
    from typer.testing import CliRunner

    from lyapforce.cli import app

    res = CliRunner().invoke(app, ["repair", "--kp", "2000", "--kd", "200", "--kf", "1", "--ki", "5",
                                   "--lambda-max", "31.6", "--phi", "16.7"])
    assert res.exit_code == 0, res.output
    assert "solver: none needed (no SDP solved" in res.output
    assert ", the last ," not in res.output and "0 SDPs" not in res.output


def test_a_report_folder_with_other_files_is_refused_unless_overwrite(tmp_path, monkeypatch) -> None:
    """tune --report and report --out write into a new or empty folder or over a previous report;
    a folder with other files is refused (exit 2, naming the option) unless --overwrite."""
    import json

    from typer.testing import CliRunner

    import lyapforce.cli._shared as shared
    from lyapforce.cli import app
    from lyapforce.errors import SpecError

    runner = CliRunner()
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    for argv in (["tune", "--report", str(other), "-q"], ["report", "--out", str(other), "-q"]):
        res = runner.invoke(app, argv)
        assert res.exit_code == 2, res.output
        assert "already holds files that are not a lyapforce report (notes.txt)" in res.output
        assert "--overwrite" in res.output
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "report.json").write_text(json.dumps({"title": "somebody else's"}))
    with pytest.raises(SpecError, match="not a lyapforce report"):
        shared.check_report_dir(foreign)
    shared.check_report_dir(foreign, overwrite=True)
    shared.check_report_dir(other, overwrite=True)
    shared.check_report_dir(tmp_path / "new")
    previous = tmp_path / "previous"
    previous.mkdir()
    (previous / "report.json").write_text(json.dumps({"schema_version": 1, "versions": {}, "verdict": "x"}))
    (previous / "report.html").write_text("<html></html>")
    shared.check_report_dir(previous)  # a previous report is replaced
    (previous / "figure.svg").write_text("<svg/>")
    with pytest.raises(SpecError, match=r"figure\.svg"):
        shared.check_report_dir(previous)
