"""The main job: a quick run on the point-mass example gives a complete, consistent result.

Checks are made against independent evaluations: the ρ window and the region grid against a
hand-typed numpy form of (41)-(43) (COMMON.md), the certificate's eigenvalues against
``numpy.linalg.eigvalsh`` of P (40) built here, the predicted equilibrium against (12).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lyapforce import tolerances
from lyapforce.job import QUICK, JobResult, collect_versions, default_command, run_job
from lyapforce.spec import load_problem, to_dict

ROOT = Path(__file__).resolve().parents[1]
POINT_MASS = ROOT / "examples" / "point_mass.toml"

#: Relative tolerance between the job's numbers and the independent numpy evaluation.
REL_TOL = 1e-9


def _window(kp, kd, kf, ki, lam_max, phi):
    """ρ window of (41)-(43), typed from COMMON.md on purpose (the independent reference)."""
    lo = ki / (1.0 + kf)
    hi = np.minimum(kd / (lam_max + phi / 2.0 + kd**2 / (4.0 * kp)), np.sqrt(kp / lam_max))
    return lo, hi


@pytest.fixture(scope="module")
def job() -> JobResult:
    return run_job(load_problem(POINT_MASS), show_progress=False, quick=True, source="examples/point_mass.toml")


def test_result_is_json_serialisable(job: JobResult):
    text = json.dumps(to_dict(job), allow_nan=False)
    back = json.loads(text)
    assert back["problem"]["name"] == "point-mass"
    assert set(back) >= {"bounds", "derivation", "design", "certificate", "runs", "campaign", "region"}


def test_bounds_are_the_problem_s(job: JobResult):
    b = load_problem(POINT_MASS).bounds
    assert (job.bounds.lambda_min, job.bounds.lambda_max, job.bounds.phi) == (b.lambda_min, b.lambda_max, b.phi)
    assert job.bounds.kind == "user"
    assert job.bounds.source == "analytic point model"


def test_tuned_gains_are_certified_within_limits_and_window(job: JobResult):
    d, lim = job.design, job.problem.limits
    assert d.certified and job.certificate.verified
    assert lim.contains(d.gains)
    g = d.gains
    lo, hi = _window(g.kp, g.kd, g.kf, g.ki, job.bounds.lambda_max, job.bounds.phi)
    assert d.rho_interval is not None
    assert d.rho_interval[0] == pytest.approx(lo, rel=REL_TOL)
    assert d.rho_interval[1] == pytest.approx(hi, rel=REL_TOL)
    assert lo < d.rho < hi
    assert {c.eq for c in d.conditions} == {"41", "42", "43"}
    assert all(c.holds and c.slack > 0 for c in d.conditions)
    assert d.robustness >= job.problem.design.robustness_min
    assert d.force_rate == pytest.approx(g.ki / (1 + g.kf), rel=REL_TOL)
    # Designed like `lyapforce tune`: the 1 kHz controller period is a constraint.
    assert "sampled-data loop stable" in d.sampled


def test_certificate_eigenvalues_match_numpy(job: JobResult):
    """The (ẋ, e) block of P (40) at B = λ_M I, built here, has the reported eigenvalues."""
    g, rho, lM = job.design.gains, job.certificate.rho, job.bounds.lambda_max
    eye = np.eye(3)
    P = np.block([[lM * eye, -rho * lM * eye], [-rho * lM * eye, g.kp * eye]])
    block = next(b for b in job.certificate.blocks if b.name.startswith("P40_xe(lambda_max)"))
    np.testing.assert_allclose(block.eigenvalues, np.linalg.eigvalsh(P), rtol=REL_TOL)
    d = np.sqrt(np.diag(P))
    assert block.scaled_min == pytest.approx(np.linalg.eigvalsh(P / np.outer(d, d))[0], rel=REL_TOL)
    assert all(b.scaled_min >= job.certificate.rtol for b in job.certificate.blocks)
    assert all(b.positive for b in job.certificate.blocks)
    assert job.certificate.rtol == tolerances.CERTIFICATE_EIG_RTOL
    assert all(v > 0 for _, v in job.certificate.sdot_coefficients)


def test_derivation_reports_the_errata(job: JobResult):
    by_eq = {e.eq: e for e in job.derivation.equations}
    assert not by_eq["43"].agrees  # ρ²λ_M² printed, ρ²λ_M derived
    assert by_eq["42"].agrees
    assert {eq for eq, _ in job.derivation.conditions} == {"41", "42", "43"}


def test_runs_compare_both_laws_and_unplanned_contact(job: JobResult):
    assert job.settings == QUICK and job.quick
    keys = [(r.scenario, r.controller) for r in job.runs]
    assert keys == [("contact", "paper"), ("contact", "full"), ("unplanned", "paper")]
    for run in job.runs:
        tr = run.trace
        assert len(tr.t) <= QUICK.trace_points
        assert tr.t[-1] == pytest.approx(QUICK.duration, rel=1e-6)
        assert tr.force.shape == tr.t.shape == tr.in_contact.shape
        assert np.all(np.isfinite(tr.force))
    unplanned = job.runs[2].trace
    assert not unplanned.in_contact[0]  # it starts in free space
    assert unplanned.in_contact[-1]


def test_paper_law_reaches_the_predicted_equilibrium(job: JobResult):
    """The paper's law, certified gains: final force error and distance to x∞ (12) within tolerance."""
    run = job.runs[0]
    by = {m.name: m.value for m in run.metrics}
    f_d = job.problem.task.force
    assert by["final force error"] <= tolerances.FINAL_FORCE_RTOL * f_d
    assert by["distance to x∞ (12)"] <= tolerances.FINAL_POSITION_ATOL
    assert run.trace.force[-1] == pytest.approx(f_d, rel=tolerances.FINAL_FORCE_RTOL)


def test_campaign_summary(job: JobResult):
    c = job.campaign
    assert c is not None and c.runs == QUICK.campaign_runs
    assert 0 <= c.successes <= c.runs
    assert 0.0 <= c.success_rate <= 1.0


def test_region_grid_matches_the_window(job: JobResult):
    """Every grid point is certified exactly where the independent window is non-empty.

    Points whose window is within a relative 1e-6 of closing are skipped: there the
    certificate's eigenvalue tolerance legitimately decides.
    """
    r = job.region
    assert r is not None
    KP, KD = np.meshgrid(r.kp, r.kd)
    lo, hi = _window(KP, KD, r.kf, r.ki, job.bounds.lambda_max, job.bounds.phi)
    clear = np.abs(hi - lo) > 1e-6 * hi
    assert clear.mean() > 0.9
    np.testing.assert_array_equal(r.certified[clear], (hi > lo)[clear])
    assert r.certified.any() and not r.certified.all()
    assert r.chosen == (job.design.gains.kp, job.design.gains.kd)


def test_versions_and_command(job: JobResult):
    names = dict(job.versions)
    for pkg in ("lyapforce", "cvxpy", "clarabel", "pin", "numpy", "sympy"):
        assert pkg in names and names[pkg] != "not installed"
    assert job.command.startswith("lyapforce report examples/point_mass.toml")
    assert dict(collect_versions(("no-such-package-xyz",)))["no-such-package-xyz"] == "not installed"
    assert [s for s, _ in job.timings] == [
        "bounds", "derivation", "design", "certificate", "simulations", "campaign", "region"
    ]


def test_uncertified_gains_give_a_not_certified_report(tmp_path: Path):
    """Given gains outside the region: the job still completes and says so."""
    import dataclasses

    from lyapforce.report import write_report_files
    from lyapforce.spec import Gains

    gains = Gains(kp=100.0, kd=10.0, kf=0.0, ki=5.0)
    problem = dataclasses.replace(load_problem(POINT_MASS), gains=gains)
    lo, hi = _window(gains.kp, gains.kd, gains.kf, gains.ki, 6.0, 4.0)
    assert lo > hi  # the independent window is empty
    job = run_job(problem, show_progress=False, quick=True)
    assert job.design.gains == gains and job.design.origin == "given in the problem file"
    assert not job.design.certified and not job.certificate.verified
    assert job.design.rho_interval is None
    assert job.certificate.failures
    files = write_report_files(job, html=tmp_path / "r.html")
    assert "NOT CERTIFIED" in files.html.read_text(encoding="utf-8")


@pytest.mark.parametrize(
    ("source", "command"),
    [
        ("built-in default", "lyapforce report --html report.html --pdf report.pdf"),
        ("examples/point_mass.toml", "lyapforce report examples/point_mass.toml --html report.html --pdf report.pdf"),
        ("my dir/p.toml", "lyapforce report 'my dir/p.toml' --html report.html --pdf report.pdf"),
        (None, "lyapforce report PROBLEM.toml --html report.html --pdf report.pdf"),
    ],
    ids=["default", "file", "quoted", "python-built"],
)
def test_default_command(source, command):
    assert default_command(source) == command
