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
from lyapforce.status import BoundsKind

ROOT = Path(__file__).resolve().parents[1]
POINT_MASS = ROOT / "examples" / "point_mass.toml"

#: Relative tolerance between the job's numbers and the independent numpy evaluation.
REL_TOL = 1e-9


def _hurwitz(kp, kd, kf, ki, lam_max, k_max):
    """Routh-Hurwitz of the normal channel β s³ + k_D s² + (k_P + (1+k_F) k) s + k_I k at β = λ_M,
    k = k_max, typed here from the characteristic polynomial (the independent reference)."""
    return kd * (kp + (1.0 + kf) * k_max) > lam_max * ki * k_max


def _f0(g, beta, k, n):
    """The linearised closed loop (27) on z = (ẋ, e, s_n) for B = βI, typed from COMMON.md."""
    eye = np.eye(3)
    F = np.zeros((7, 7))
    F[:3, :3] = -g.kd * eye / beta
    F[:3, 3:6] = (g.kp * eye + (1.0 + g.kf) * k * np.outer(n, n)) / beta
    F[:3, 6] = g.ki * k * n / beta
    F[3:6, :3] = -eye
    F[6, 3:6] = n
    return F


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
    assert set(back) >= {"derivation", "design", "certificate_failures", "runs", "campaign", "region", "beyond"}
    # The job holds the library's objects: the design carries the bounds and the check.
    assert {"bounds", "check", "gains", "rho"} <= set(back["design"])
    assert {"plant", "kind", "result"} <= set(back["design"]["bounds"])


def test_bounds_are_the_problem_s(job: JobResult):
    b = load_problem(POINT_MASS).bounds
    pb = job.bounds.plant
    assert (pb.lambda_min, pb.lambda_max, pb.phi) == (b.lambda_min, b.lambda_max, b.phi)
    assert job.bounds.kind is BoundsKind.GIVEN and job.bounds.kind == "given"
    assert pb.source == "analytic point model"


def test_tuned_gains_are_certified_within_limits_and_window(job: JobResult):
    from lyapforce.report.wording import design_texts
    from lyapforce.status import SamplePeriodStatus

    d, lim = job.design, job.problem.limits
    chk = d.check
    assert d.certified and job.certified and not job.certificate_failures
    assert lim.contains(d.gains)
    g = d.gains
    lo, hi = _window(g.kp, g.kd, g.kf, g.ki, job.bounds.plant.lambda_max, job.bounds.plant.phi)
    assert chk.rho_interval is not None
    assert chk.rho_interval[0] == pytest.approx(lo, rel=REL_TOL)
    assert chk.rho_interval[1] == pytest.approx(hi, rel=REL_TOL)
    assert lo < d.rho < hi
    assert set(chk.conditions) == {"41", "42", "43"}
    assert all(c.holds and c.slack > 0 for c in chk.conditions.values())
    assert chk.margins.robustness >= job.problem.design.robustness_min
    assert job.force_rate == pytest.approx(g.ki / (1 + g.kf), rel=REL_TOL)
    # Designed like `lyapforce tune`: the 1 kHz controller period is a constraint.
    assert d.sample_period in (SamplePeriodStatus.MET, SamplePeriodStatus.MET_KF_CAPPED)
    assert "sampled-data loop stable" in design_texts(job)["sampled"]


def test_certificate_eigenvalues_match_numpy(job: JobResult):
    """The (ẋ, e) block of P (40) at B = λ_M I, built here, has the reported eigenvalues."""
    cert = job.check.certificate
    g, rho, lM = job.design.gains, cert.rho, job.bounds.plant.lambda_max
    eye = np.eye(3)
    P = np.block([[lM * eye, -rho * lM * eye], [-rho * lM * eye, g.kp * eye]])
    name = next(n for n in cert.eigenvalues if n.startswith("P40_xe(lambda_max)"))
    np.testing.assert_allclose(np.sort(cert.eigenvalues[name]), np.linalg.eigvalsh(P), rtol=REL_TOL)
    d = np.sqrt(np.diag(P))
    assert np.min(cert.scaled_eigenvalues[name]) == pytest.approx(np.linalg.eigvalsh(P / np.outer(d, d))[0], rel=REL_TOL)
    assert all(np.min(ev) >= cert.rtol for ev in cert.scaled_eigenvalues.values())
    assert not job.certificate_failures  # every block passed the certificate's own re-check
    assert cert.rtol == tolerances.CERTIFICATE_EIG_RTOL
    assert all(v > 0 for v in cert.sdot_coefficient.values())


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
    m = run.metrics
    f_d = job.problem.task.force
    assert m.final_force_error <= tolerances.FINAL_FORCE_RTOL * f_d
    assert m.distance_to_equilibrium <= tolerances.FINAL_POSITION_ATOL
    assert run.trace.force[-1] == pytest.approx(f_d, rel=tolerances.FINAL_FORCE_RTOL)


def test_campaign_summary(job: JobResult):
    c = job.campaign
    assert c is not None and c.summary.runs == QUICK.campaign_runs == len(c.runs)
    assert 0 <= c.summary.successes <= c.summary.runs
    assert 0.0 <= c.summary.success_rate <= 1.0


def test_region_grid_matches_the_window(job: JobResult):
    """Every grid point is certified exactly where the independent window is non-empty.

    Points whose window is within a relative 1e-6 of closing are skipped: there the
    certificate's eigenvalue tolerance legitimately decides.
    """
    r = job.region
    assert r is not None
    KP, KD = np.meshgrid(r.grid.kp, r.grid.kd)
    kf, ki = r.grid.kf, r.grid.ki
    lo, hi = _window(KP, KD, kf, ki, job.bounds.plant.lambda_max, job.bounds.plant.phi)
    clear = np.abs(hi - lo) > 1e-6 * hi
    assert clear.mean() > 0.9
    np.testing.assert_array_equal(r.certified[clear], (hi > lo)[clear])
    assert r.certified.any() and not r.certified.all()
    assert r.chosen == (job.design.gains.kp, job.design.gains.kd)


def test_beyond_exact_against_certified(job: JobResult):
    """The certified share equals an independent count on the region's grid.

    Counted twice: with ``lyapforce.analysis.linear``'s vectorised functions, and with the
    Routh-Hurwitz condition and the ρ window typed in this file (points within a relative
    1e-6 of either boundary are left out of the second count).
    """
    from lyapforce.analysis import linear

    bb, r, env = job.beyond, job.region, job.problem.environment
    assert bb is not None and r is not None
    b = bb.comparison  # lyapforce.analysis.linear.RegionComparison, as the module computed it
    lM, phi, k_max = job.bounds.plant.lambda_max, job.bounds.plant.phi, env.stiffness_max
    KP, KD = np.meshgrid(r.grid.kp, r.grid.kd)
    kf, ki = r.grid.kf, r.grid.ki
    stable = linear.isotropic_stable(KP, KD, kf, ki, lM, k_max)
    cert = linear.paper_certified(KP, KD, kf, ki, lM, phi)
    cert0 = linear.paper_certified(KP, KD, kf, ki, lM, 0.0)
    assert b.grid.size == KP.size
    assert b.grid == r.grid  # the comparison is computed on the region's own grid
    np.testing.assert_allclose(b.grid.kp, r.grid.kp, rtol=REL_TOL)
    assert b.stable_count == stable.sum() > 0
    assert (b.certified_count, b.certified_linear_count) == (cert.sum(), cert0.sum())
    assert 0.0 <= b.certified_share <= b.certified_linear_share <= 1.0
    assert 0.0 < b.certified_share < 1.0  # the paper gives some, not all, of the stable set away
    assert b.certified_share == pytest.approx((cert & stable).sum() / stable.sum(), rel=REL_TOL)
    assert b.certified_linear_share == pytest.approx((cert0 & stable).sum() / stable.sum(), rel=REL_TOL)
    assert b.certified_unstable == 0
    # Hand-typed: the same counts up to boundary points.
    margin = KD * (KP + (1.0 + kf) * k_max) / (lM * ki * k_max) - 1.0
    lo, hi = _window(KP, KD, kf, ki, lM, phi)
    clear = (np.abs(margin) > 1e-6) & (np.abs(hi - lo) > 1e-6 * hi)
    np.testing.assert_array_equal(stable[clear], _hurwitz(KP, KD, kf, ki, lM, k_max)[clear])
    np.testing.assert_array_equal(cert[clear], (hi > lo)[clear])


def test_beyond_linearized_verdict_and_polytopic_certificate(job: JobResult):
    """The chosen gains: stable poles, and an SDP decay rate no faster than the slowest pole."""
    bb, env, g = job.beyond, job.problem.environment, job.design.gains
    assert bb is not None and bb.polytopic is not None
    lv, pc = bb.linearized, bb.polytopic
    n = np.asarray(env.normal, dtype=float) / np.linalg.norm(env.normal)
    lm, lM = job.bounds.plant.lambda_min, job.bounds.plant.lambda_max
    vertex_rates = [
        -np.max(np.linalg.eigvals(_f0(g, beta, k, n)).real)
        for beta in (lm, lM)
        for k in (env.stiffness_min, env.stiffness_max)
    ]
    assert lv.stable and lv.isotropic_exact and lv.max_real_part < 0
    # The verdict's worst case covers these vertices (and more).
    assert lv.max_real_part >= -min(vertex_rates) * (1 + 1e-9)
    assert pc.certified
    assert 0.0 < pc.alpha <= min(vertex_rates) * (1 + 1e-6)
    assert pc.recheck_min_eig_P > 0 and pc.recheck_max_eig_lmi < 0
    assert pc.vertices == "isotropic"
    assert bb.polytopic_region.startswith("not computed by the job")


def test_beyond_region_of_attraction_matches_attraction(job: JobResult):
    """Positive, ordered, inside e_max, and what lyapforce.analysis.attraction gives when called directly."""
    from lyapforce.analysis.attraction import region_of_attraction
    from lyapforce.spec import PlantBounds

    bb, p, g = job.beyond, job.problem, job.design.gains
    assert bb is not None and bb.e_max_assumed and bb.e_max == 0.05  # raw bounds: default e_max
    b = bb.attraction
    assert b is not None
    plant = job.bounds.plant
    pb = PlantBounds(lambda_max=plant.lambda_max, phi=plant.phi, lambda_min=plant.lambda_min)
    roa = region_of_attraction(g, pb, p.environment, bb.e_max, task=p.task)
    assert 0.0 < b.guaranteed_error <= b.guaranteed_error_tangential <= bb.e_max
    assert b.guaranteed_speed > 0.0
    assert b.guaranteed_error == pytest.approx(roa.guaranteed_error, rel=REL_TOL)
    assert b.guaranteed_error_tangential == pytest.approx(roa.guaranteed_error_tangential, rel=REL_TOL)
    assert b.guaranteed_speed == pytest.approx(roa.guaranteed_speed, rel=REL_TOL)
    # The level c* = ½(k_P − ρ²λ_M) e_max², typed here, at the reported ρ.
    lM = plant.lambda_max
    assert b.level == pytest.approx(0.5 * (g.kp - b.rho**2 * lM) * bb.e_max**2, rel=REL_TOL)


def test_beyond_largest_sample_period(job: JobResult):
    """Stable just inside each limit, unstable just outside; the delay costs period."""
    from lyapforce.analysis.sampled import sampled_verdict
    from lyapforce.spec import PlantBounds

    bb, env, g = job.beyond, job.problem.environment, job.design.gains
    assert bb is not None and bb.sample_period == job.problem.simulation.sample_period
    assert bb.period_limit is not None and bb.period_limit_delay is not None
    max_period, max_period_delay = bb.period_limit.max_period, bb.period_limit_delay.max_period
    assert 0.0 < max_period_delay < max_period
    assert bb.sample_period < max_period_delay  # the design met its 1 kHz constraint, with room
    plant = job.bounds.plant
    pb = PlantBounds(lambda_max=plant.lambda_max, phi=plant.phi, lambda_min=plant.lambda_min)
    for limit, delay in ((max_period, False), (max_period_delay, True)):
        assert sampled_verdict(g, pb, env, 0.99 * limit, delay=delay).stable
        assert not sampled_verdict(g, pb, env, 1.02 * limit, delay=delay).stable


def test_versions_and_command(job: JobResult):
    names = dict(job.versions)
    for pkg in ("lyapforce", "cvxpy", "clarabel", "pin", "numpy", "sympy"):
        assert pkg in names and names[pkg] != "not installed"
    assert job.command.startswith("lyapforce report examples/point_mass.toml")
    assert dict(collect_versions(("no-such-package-xyz",)))["no-such-package-xyz"] == "not installed"
    assert [s for s, _ in job.timings] == [
        "bounds", "derivation", "design", "certificate", "region", "simulations", "beyond", "envelope",
        "campaign",
    ]
    # simulations, beyond and envelope ran side by side: the job's time counts their overlap once
    sb = job.side_by_side
    assert sb is not None and sb.stages == ("simulations", "beyond", "envelope") and sb.processes >= 1
    rows = dict(job.timings)
    own = sum(rows[s] for s in sb.stages)
    assert 0 < sb.wall_seconds <= own * 1.05 + 0.05  # never longer than one after another
    assert job.total_seconds == pytest.approx(sum(rows.values()) - max(own - sb.wall_seconds, 0.0), rel=1e-12)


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
    assert job.design.gains == gains and job.design.source.origin == "given in the problem file"
    assert not job.design.certified and not job.certified
    assert job.check.rho_interval is None
    assert job.certificate_failures
    # Beyond the paper: no ρ window, so V gives no region of attraction, and the report says why.
    b = job.beyond
    assert b is not None and b.attraction is None
    assert any(n.startswith("region of attraction: No ρ satisfies") for n in b.notes)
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


def test_quick_mode_says_its_runs_are_previews(job: JobResult):
    """A quick job's short runs don't settle: the notes say so instead of explaining instability."""
    from lyapforce.job import FULL_COMPENSATION_NOTE, QUICK_MODE_NOTE

    assert QUICK_MODE_NOTE in job.notes
    assert FULL_COMPENSATION_NOTE not in job.notes


def test_every_verdict_carries_its_scope(job: JobResult):
    """The theorem covers the nonlinear loop under the given bounds; the beyond-the-paper results
    the linearised loop with B and k frozen (the polytopic SDP: isotropic B only); runs are
    simulations. The JSON carries the same labels."""
    from lyapforce.status import InertiaSet, Parameters, ScopeGroup

    assert job.scope.covers_robot and job.scope.bounds is BoundsKind.GIVEN
    b = job.beyond
    assert b is not None
    assert b.polytopic_scope.inertia is InertiaSet.ISOTROPIC and not b.polytopic_scope.covers_robot
    for scope in (b.exact_scope, b.linearized_scope, b.polytopic_scope, b.sampled_scope):
        assert scope.group is ScopeGroup.LINEARISED and scope.parameters is Parameters.FROZEN
    assert b.attraction_scope.group is ScopeGroup.THEOREM
    assert all(r.scope.group is ScopeGroup.SIMULATION for r in job.runs)
    doc = json.loads(json.dumps(to_dict(job), allow_nan=False))
    assert doc["beyond"]["polytopic_scope"]["parameters"] == "frozen"
    assert doc["beyond"]["polytopic_scope"]["inertia"] == "isotropic"


def test_runs_carry_the_simulation_s_metrics(job: JobResult):
    """Peak force and contact losses come from lyapforce.simulation.simulate's own metrics; the campaign's
    worst peak is the largest of its runs'."""
    for run in job.runs:
        m = run.metrics
        assert m is run.summary.metrics and m.converged == run.converged
        assert m.peak_force >= job.problem.task.force * (1 - tolerances.FINAL_FORCE_RTOL) or not m.converged
        # The trace is down-sampled from the run: its largest force cannot exceed the run's peak.
        assert m.peak_force >= float(np.max(run.trace.force)) - 1e-9 * m.peak_force
        assert run.lost_contact == (m.contact_losses > 0)
        assert m.contact_loss_time >= 0.0 and (m.contact_loss_time > 0) <= (m.contact_losses > 0)
    from lyapforce.export.report_json import job_document

    c = job.campaign
    assert c is not None
    peak = max(r.metrics.peak_force for r in c.runs if r.metrics is not None)
    assert peak > 0 and job_document(job)["campaign"]["peak_force"] == peak == job.campaign_peak_force


def test_simulation_scope_names_the_digital_controller(job: JobResult):
    """The runs use the problem's controller period; their scope says sampled when T > 0."""
    from lyapforce.status import Evidence, TimeModel

    T = job.problem.simulation.sample_period
    for run in job.runs:
        assert run.summary.sample_period == T
        assert run.scope.evidence is Evidence.SIMULATED and not run.scope.covers_robot
        assert run.scope.time is (TimeModel.SAMPLED if T > 0 else TimeModel.CONTINUOUS)


def test_campaign_scope_names_the_controller_it_ran(job: JobResult):
    """report.json's campaign scope takes its time model from the campaign's own period, as the
    single runs do: a campaign at T > 0 is a digital controller, never "continuous-time"."""
    import dataclasses

    from lyapforce.export.report_json import job_document
    from lyapforce.status import TimeModel

    c = job.campaign
    assert c is not None and c.sample_period == job.problem.simulation.sample_period > 0
    for period, time_model in ((c.sample_period, TimeModel.SAMPLED), (0.0, TimeModel.CONTINUOUS)):
        doc = job_document(dataclasses.replace(job, campaign=dataclasses.replace(c, sample_period=period)))
        scope = doc["campaign"]["scope"]
        assert scope["time"] == time_model.value and time_model.meaning in scope["text"]
        other = TimeModel.CONTINUOUS if time_model is TimeModel.SAMPLED else TimeModel.SAMPLED
        assert other.meaning not in scope["text"]
        assert scope["group"] == "simulation" and scope["covers_robot"] is False
    # The runs and the campaign at the same period carry the same scope.
    assert job_document(job)["campaign"]["scope"] == job_document(job)["simulations"][0]["scope"]


def test_envelope_stage_holds_the_envelope_of_the_job_s_gains(job: JobResult):
    """Stage 8: the envelope of the designed gains; k_max_continuous is the Routh bound typed
    here from β s³ + k_D s² + (k_P + (1 + k_F) k) s + k_I k at β = λ_M; quick mode skips the
    nonlinear confirmation and says so; report.json carries the three numbers, valid against
    the shipped schema."""
    import jsonschema

    from lyapforce.export.report_json import SCHEMA_PATH, job_document
    from lyapforce.job import ENVELOPE_QUICK_NOTE

    env = job.envelope
    assert env is not None and env.gains == job.design.gains
    g, lam_max = job.design.gains, job.bounds.plant.lambda_max
    excess = lam_max * g.ki - (1.0 + g.kf) * g.kd
    if excess > 0:
        k_c = g.kd * g.kp / excess
        assert env.k_max_continuous == pytest.approx(k_c, rel=REL_TOL)
        assert _hurwitz(g.kp, g.kd, g.kf, g.ki, lam_max, 0.99 * k_c)
        assert not _hurwitz(g.kp, g.kd, g.kf, g.ki, lam_max, 1.01 * k_c)
    else:
        assert env.k_max_continuous is None
    assert env.checks == ()  # quick mode: no nonlinear confirmation
    assert ENVELOPE_QUICK_NOTE.format(settle=QUICK.duration) in job.notes
    doc = json.loads(json.dumps(job_document(job), allow_nan=False))
    jsonschema.validate(doc, json.loads(SCHEMA_PATH.read_text(encoding="utf-8")),
                        cls=jsonschema.Draft202012Validator)
    e = doc["envelope"]
    assert (e["k_max_continuous"], e["k_max_sampled"], e["approach_speed_max"]) == (
        env.k_max_continuous, env.k_max_sampled.k_max, env.approach.speed_max)
    assert e["summary"] == env.summary()
    assert e["scope"]["loop"] == "linearised" and e["scope"]["inertia"] == "isotropic"
    assert e["scope"]["parameters"] == "frozen" and e["scope"]["covers_robot"] is False
    assert "not confirmed by nonlinear simulation (not run in quick mode)" in e["scope"]["text"]


def test_envelope_that_cannot_be_computed_is_none_with_a_note(job: JobResult, monkeypatch):
    import lyapforce.job as jobmod
    from lyapforce.errors import SpecError

    def fail(*args, **kwargs):
        raise SpecError("simulation.start_offset", "the envelope's approach starts off the surface.")

    monkeypatch.setattr(jobmod, "envelope_plan", fail)
    notes: list[str] = []
    assert jobmod._envelope_stage(job.problem, job.design, QUICK, notes) is None
    assert len(notes) == 1 and notes[0].startswith("envelope: not computed:")
    assert "simulation.start_offset" in notes[0]
    # A part that fails in a worker (here: the approach part) gives the same note.
    import lyapforce.gains.envelope as envmod

    monkeypatch.setattr(envmod, "envelope_approach", fail)
    notes = []
    plan = envmod.envelope_plan(job.problem, design=job.design, confirm=False)
    outcomes = [jobmod._envelope_part(part) for _, part in plan.parts]
    # the comparison part runs the same function when the variant is not the printed integral
    comparison_fails = job.problem.controller.integral != "always"
    assert [ok for ok, _ in outcomes] == [True, False, not comparison_fails]
    assert jobmod._envelope_result(job.problem, plan, outcomes, QUICK, notes) is None
    assert len(notes) == 1 and "simulation.start_offset" in notes[0]
    bare = jobmod.dataclasses.replace(job, envelope=None)
    from lyapforce.export.report_json import job_document

    assert job_document(bare)["envelope"] is None


def test_the_job_envelope_side_by_side_is_the_envelope_one_after_another(job: JobResult):
    """The job runs the envelope's parts in forked workers; the result is the envelope
    computed in this process, part after part (every field of its document). The parts are also
    run here in three forked workers (forced, whatever the CPU count): their results come back
    through pickling and assemble into the same document."""
    import lyapforce.job as jobmod
    from lyapforce.gains.envelope import envelope, envelope_plan
    from lyapforce.runtime.forkmap import fork_map

    problem = jobmod._envelope_problem(job.problem, QUICK)
    here = envelope(problem, design=job.design, confirm=QUICK.envelope_confirm)
    assert job.envelope is not None and here.to_dict() == job.envelope.to_dict()
    plan = envelope_plan(problem, design=job.design, confirm=QUICK.envelope_confirm)
    forked = fork_map(lambda i: plan.parts[i][1](), [(i,) for i in range(len(plan.parts))], workers=3)
    assert plan.assemble(forked).to_dict() == here.to_dict()


def _only_the_design_stages(monkeypatch: pytest.MonkeyPatch) -> None:
    """Skip the job's simulations, campaign, region, beyond and envelope (the timing of the
    bounds and design stages does not depend on them; the test stays fast)."""
    import lyapforce.job as job_module

    monkeypatch.setattr(job_module, "_side_by_side", lambda *a, **k: ((), None, None, [], [], 1))
    for name in ("_campaign_stage", "_region_stage"):
        monkeypatch.setattr(job_module, name, lambda *a, **k: None)


def test_timings_of_a_design_handed_in_are_its_real_time(monkeypatch: pytest.MonkeyPatch):
    """A design handed in (as `tune --report` does) was computed before the job: its timing rows
    hold the time measured around that computation, labelled so, never the job's reuse of it
    (microseconds for what took seconds); without the times they say the time is not known."""
    import time

    from lyapforce.gains.workflow import design, problem_bounds
    from lyapforce.job import HANDED_IN_TIMED, HANDED_IN_UNTIMED
    from lyapforce.report._context import build_context

    _only_the_design_stages(monkeypatch)
    problem = load_problem(POINT_MASS)
    t0 = time.perf_counter()
    pb = problem_bounds(problem, show_progress=False)
    t1 = time.perf_counter()
    made = design(problem, bounds=pb, show_progress=False)
    t2 = time.perf_counter()
    job = run_job(problem, show_progress=False, quick=True, designed=made, designed_seconds=(t1 - t0, t2 - t1))
    rows = dict(job.timings)
    bounds_row, design_row = (HANDED_IN_TIMED.format(stage=s) for s in ("bounds", "design"))
    assert "bounds" not in rows and "design" not in rows
    assert rows[bounds_row] >= t1 - t0 and rows[design_row] >= t2 - t1
    assert rows[bounds_row] + rows[design_row] >= t2 - t0 > 1e-3  # seconds, not the reuse's µs
    stages = [t["stage"] for t in build_context(job)["timings"]]
    assert bounds_row in stages and design_row in stages

    untimed = dict(run_job(problem, show_progress=False, quick=True, designed=made).timings)
    assert HANDED_IN_UNTIMED.format(stage="bounds") in untimed
    assert HANDED_IN_UNTIMED.format(stage="design") in untimed
    assert "bounds" not in untimed and "design" not in untimed
    # A job that designs itself times its own stages under their plain names.
    own = dict(run_job(problem, show_progress=False, quick=True).timings)
    assert "bounds" in own and "design" in own and own["design"] > 1e-3


@pytest.mark.parametrize(
    "kwargs, message",
    [({"designed_seconds": (1.0, 2.0)}, "pass designed too"), ({"designed_seconds": (1.0, -2.0)}, "each >= 0")],
    ids=["no-design", "negative"],
)
def test_designed_seconds_that_make_no_sense_are_refused(kwargs, message, monkeypatch):
    from lyapforce.errors import SpecError
    from lyapforce.gains.workflow import design

    problem = load_problem(POINT_MASS)
    if message != "pass designed too":
        kwargs = {**kwargs, "designed": design(problem, show_progress=False)}
    with pytest.raises(SpecError, match=message):
        run_job(problem, show_progress=False, quick=True, **kwargs)


def test_tune_report_timing_table_holds_tune_s_own_time(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """`lyapforce tune --report`: the report's design row is the time tune spent designing
    (measured here around tune's call of the workflow), not the job's microseconds of reuse."""
    import re
    import time

    from typer.testing import CliRunner

    import lyapforce.cli.tune as tune_cli
    from lyapforce.cli import app
    from lyapforce.job import HANDED_IN_TIMED

    _only_the_design_stages(monkeypatch)
    elapsed: list[float] = []
    real_design = tune_cli.design

    def timed_design(*args, **kwargs):
        t0 = time.perf_counter()
        out = real_design(*args, **kwargs)
        elapsed.append(time.perf_counter() - t0)
        return out

    monkeypatch.setattr(tune_cli, "design", timed_design)
    result = CliRunner().invoke(app, ["tune", str(POINT_MASS), "--report", str(tmp_path / "rep"), "-q"])
    assert result.exit_code == 0, result.output
    html = (tmp_path / "rep" / "report.html").read_text(encoding="utf-8")
    row = re.search(re.escape(HANDED_IN_TIMED.format(stage="design")) + r'</td><td class="num">([0-9.]+)<', html)
    assert row is not None, "the design's timing row is missing or not labelled as computed by tune"
    # The report prints 3 significant digits (at most 0.5 % off): allow 1 %.
    assert len(elapsed) == 1 and float(row.group(1)) >= 0.99 * elapsed[0] > 1e-3


def test_a_job_whose_gains_fail_claims_no_proof(job: JobResult):
    """The theorem's scope (report summary (a), report.json) says "not proved" when the
    verdict is not certified, as check does; certified jobs keep "proven"."""
    import dataclasses

    from lyapforce.status import Evidence

    assert job.certified and job.scope.evidence is Evidence.PROVEN
    failed = dataclasses.replace(job, certificate_failures=("Q38 (x) I3 is not positive definite",))
    assert not failed.certified
    assert failed.scope.evidence is Evidence.NOT_PROVED and not failed.scope.covers_robot


def test_a_handed_in_design_keeps_its_warnings_in_the_job_notes():
    """tune --report hands its design to the job: the design's warnings (a solver inaccurate,
    ...) are the job's notes as when the job designs itself (they reached the terminal only)."""
    import dataclasses
    import warnings

    from lyapforce.gains.workflow import design
    from lyapforce.job import _design_stage

    problem = load_problem(POINT_MASS)
    made = design(problem, show_progress=False)
    warned = dataclasses.replace(made, warned=("SOLVER: the design rests on inaccurate solves (stand-in)",))
    notes: list[str] = []
    assert _design_stage(problem, warned.bounds, notes, warned) is warned
    assert notes[0] == "tune: SOLVER: the design rests on inaccurate solves (stand-in)"
    # and design() itself keeps what it warned, issuing it too
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        again = design(problem, show_progress=False)
    assert again.warned == tuple(str(w.message) for w in caught)
