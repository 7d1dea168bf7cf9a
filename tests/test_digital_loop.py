"""The one digital loop (issue 24): analog vs digital filter, computation delay, every figure
from the same DigitalLoop, delays that grow linearly and are refused when longer than the run."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg

from lyapforce.analysis.digital_loop import DigitalLoop
from lyapforce.analysis.sampled import MAX_ANALYSED_DELAY, max_sample_period, sensor_chain
from lyapforce.analysis.stiffness import SamplePeriodConstraint, k_max_sampled
from lyapforce.errors import SpecError
from lyapforce.spec import ControllerSpec, Gains, PlantBounds, SensorSpec, problem_from_dict

GAINS = Gains(400.0, 60.0, 1.0, 5.0)
BOUNDS = PlantBounds(lambda_min=2.0, lambda_max=10.0, phi=0.0)
T = 1e-3
BETAS = np.geomspace(2.0, 10.0, 5)  # k_max_sampled's n_beta = 5


def _radius_independent(g, beta, k, T, *, cutoff=None, analog=False, delay=False):
    """The normal channel built here from physics, not from lyapforce's matrices.

    Penetration y, speed v, point mass beta on the spring k: beta y'' = u - k y. The sensor's
    analog filter x_a' = w_c (k y - x_a) runs in continuous time with the plant (its state is
    ZOH-discretised together with it); a digital filter is its ZOH equivalent on the samples.
    The law (16) along n, in deviations: u = -k_P y - k_D v - k_F m + k_I s, s+ = s - T m, with m
    the measured force deviation. ``delay``: u_j is applied over [t_{j+1}, t_{j+2}).
    """
    wc = None if cutoff is None else 2 * np.pi * cutoff
    if analog:
        A = np.array([[0.0, 1.0, 0.0], [-k / beta, 0.0, 0.0], [wc * k, 0.0, -wc]])
        B = np.array([[0.0], [1.0 / beta], [0.0]])
    else:
        A = np.array([[0.0, 1.0], [-k / beta, 0.0]])
        B = np.array([[0.0], [1.0 / beta]])
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n:] = A * T, B * T
    E = scipy.linalg.expm(M)
    Phi, Gam = E[:n, :n], E[:n, n]
    # state: plant (n), integral s, digital filter (0/1), command held (0/1)
    nd = 1 if (cutoff is not None and not analog) else 0
    N = n + 1 + nd + (1 if delay else 0)
    Acl = np.zeros((N, N))
    # the measured force m_j as a row over the state at j
    mrow = np.zeros(N)
    if analog:
        mrow[2] = 1.0
    elif nd:
        a = 1.0 - np.exp(-wc * T)  # m_j = (1-a) m_{j-1} + a k y_j
        mrow[n + 1] = 1.0 - a
        mrow[0] = a * k
    else:
        mrow[0] = k
    urow = np.zeros(N)
    urow[0], urow[1], urow[n] = -g.kp, -g.kd, g.ki
    urow = urow - g.kf * mrow
    if delay:
        iu = N - 1
        Acl[:n, :n] = Phi
        Acl[:n, iu] = Gam
        Acl[iu] = urow
    else:
        Acl[:n] = np.outer(Gam, urow)
        Acl[:n, :n] += Phi
    Acl[n] = -T * mrow
    Acl[n, n] += 1.0
    if nd:
        Acl[n + 1] = mrow
    return float(np.max(np.abs(np.linalg.eigvals(Acl))))


def _stable_everywhere(k, **kw):
    return max(_radius_independent(GAINS, b, k, T, **kw) for b in BETAS) < 1.0


@pytest.mark.parametrize(("analog", "expected"), [(True, (16_960.0, 17_000.0)),
                                                  (False, (21_630.0, 21_645.0))])
def test_the_issue_case_analog_against_digital_filter(analog, expected):
    """400/60/1/5, λ in [2, 10] kg, 1 kHz, 100 Hz first order: analog first loss near 16,960-17,000
    N/m (the independent model of the issue), the digital filter's 21,637 N/m unchanged."""
    sensor = SensorSpec(cutoff_hz=100.0, filter="analog" if analog else "digital")
    lim = k_max_sampled(GAINS, BOUNDS, loop=DigitalLoop.of(T, sensor), T=T)
    assert expected[0] <= lim.k_max <= expected[1]
    # both sides of the limit, in the model built here (bisection bracket rtol 1e-3 plus margin)
    assert _stable_everywhere(lim.k_max * (1 - 2e-3), cutoff=100.0, analog=analog)
    assert not _stable_everywhere(lim.bracket[1] * (1 + 2e-3), cutoff=100.0, analog=analog)


def test_analog_filter_is_27_percent_below_the_digital_one():
    dig = k_max_sampled(GAINS, BOUNDS, T, sensor=SensorSpec(cutoff_hz=100.0)).k_max
    ana = k_max_sampled(GAINS, BOUNDS, T, sensor=SensorSpec(cutoff_hz=100.0, filter="analog")).k_max
    assert dig == pytest.approx(21_637.0, rel=2e-4)  # the number lyapforce gave before
    assert 1.25 < dig / ana < 1.30


def test_computation_delay_against_the_one_sample_delay_model():
    """The one-sample computation delay: the command of sample j held over [t_{j+1}, t_{j+2})."""
    loop = DigitalLoop(T, SensorSpec(), computation_delay=1)
    lim = k_max_sampled(GAINS, BOUNDS, T, loop=loop)
    plain = k_max_sampled(GAINS, BOUNDS, T).k_max
    assert lim.k_max < plain
    assert _stable_everywhere(lim.k_max * (1 - 2e-3), delay=True)
    assert not _stable_everywhere(lim.bracket[1] * (1 + 2e-3), delay=True)
    # ideal sensor without delay: the model built here agrees with lyapforce's limit too
    assert _stable_everywhere(plain * (1 - 2e-3))


def test_the_loop_in_one_sentence():
    loop = DigitalLoop(T, SensorSpec(cutoff_hz=100.0, filter="analog", delay_samples=2),
                       computation_delay=1)
    text = loop.describe()
    assert text == ("digital loop: ZOH at T = 1 ms (1000 Hz), a 100 Hz first-order analog "
                    "(continuous-time, before the sampler) low-pass filter and a 2-sample sensor "
                    "delay (2 ms), command applied one sample after it is computed (1-sample "
                    "computation delay).")


def _problem(sensor: dict, controller: dict | None = None) -> object:
    data = {
        "bounds": {"lambda_min": 2.0, "lambda_max": 10.0, "phi": 0.0},
        "environment": {"normal": [0.0, 0.0, 1.0], "point": [0.0, 0.0, 0.0], "stiffness": 1.0e4,
                        "stiffness_min": 5.0e3, "stiffness_max": 1.5e4},
        "task": {"position": [0.0, 0.0, 0.02], "force": 10.0},
        "simulation": {"duration": 1.0, "sample_period": 0.001, "start_offset": 0.01},
        "sensor": sensor,
    }
    if controller:
        data["controller"] = controller
    return problem_from_dict(data)


def test_changing_the_sensor_moves_every_digital_figure():
    """One problem, two sensors: every digital figure is computed from the problem's loop."""
    from lyapforce.simulation.approach import approach_speed_max, approach_task
    from lyapforce.simulation.simulate import simulate, simulation_problem

    figures = []
    g = Gains(2000.0, 150.0, 0.5, 5.0)
    for filt in ("digital", "analog"):
        prob = _problem({"cutoff_hz": 100.0, "filter": filt}, {"integral": "in_contact"})
        loop = DigitalLoop.from_problem(prob)
        assert loop.analog_filter is (filt == "analog")
        env = prob.environment
        # the issue's gains for the stability figures (their limits lie inside the scans)
        tmax = max_sample_period(GAINS, BOUNDS, env, loop=loop).max_period
        verdict = SamplePeriodConstraint.from_problem(prob, BOUNDS).verdict(GAINS)
        kmax = k_max_sampled(GAINS, BOUNDS, T, loop=loop).k_max
        app = approach_speed_max(g, BOUNDS, (env.stiffness_min, env.stiffness_max),
                                 task=approach_task(prob), n_scan=4, rounds=1)
        sim = simulate(simulation_problem(prob)[0], g, duration=0.3, compute_lyapunov=False,
                       engine="python")
        figures.append((tmax, verdict.spectral_radius, kmax, app.peak_force,
                        float(np.max(np.abs(sim.f_measured)))))
    for a, b in zip(*figures, strict=True):
        assert a is not None and b is not None
        assert a != pytest.approx(b, rel=1e-6), figures


def test_a_delay_longer_than_the_run_is_refused_with_its_length():
    with pytest.raises(SpecError, match=r"100,000 samples at T = 0.001 s is a delay of 100 s, "
                                        r"longer than the run of 1 s") as e:
        _problem({"delay_samples": 100_000})
    assert e.value.field == "sensor.delay_samples"


def test_a_delay_too_long_to_analyse_is_refused_with_an_estimate():
    d = MAX_ANALYSED_DELAY + 1
    with pytest.raises(SpecError, match=r"eigenvalue problem .* Gflop"):
        sensor_chain(SensorSpec(delay_samples=d), 1e-3)


def test_the_delay_line_grows_linearly_in_the_simulation():
    """A 900-sample delay (inside a 1 s run) simulates without a d x d matrix: the force the
    controller sees is the force of 900 samples before."""
    from lyapforce.simulation.simulate import simulate, simulation_problem

    prob = simulation_problem(_problem({"delay_samples": 900}))[0]
    res = simulate(prob, Gains(400.0, 60.0, 0.0, 5.0), duration=1.0, compute_lyapunov=False,
                   engine="python")
    f, fm = np.asarray(res.f), np.asarray(res.f_measured)
    assert np.allclose(fm[900:], f[:-900], atol=1e-9)
    assert np.allclose(fm[:900], f[0], atol=1e-9)


def test_computation_delay_and_filter_keys_are_validated():
    with pytest.raises(SpecError, match="controller.computation_delay"):
        ControllerSpec(computation_delay=2)
    with pytest.raises(SpecError, match="sensor.filter"):
        SensorSpec(cutoff_hz=10.0, filter="hardware")
    assert replace(SensorSpec(), filter="analog").filter == "analog"


def test_schema_knows_the_new_keys():
    from lyapforce.spec import problem_json_schema

    sch = problem_json_schema()
    props = sch["properties"]
    assert props["sensor"]["properties"]["filter"]["enum"] == ["digital", "analog"]
    assert props["controller"]["properties"]["computation_delay"]["enum"] == [0, 1]
    assert props["controller"]["properties"]["integral"]["enum"] == ["always", "in_contact", "clamped"]


# --------------------------------------------------------------------------- tune vs envelope
_CASE_SAMPLE_PERIOD = """name = "case1"
[bounds]
lambda_min = 3.0
lambda_max = 15.0
phi = 0.0
[environment]
normal = [0.0, 0.0, 1.0]
point = [0.0, 0.0, 0.0]
stiffness = 1.0e4
stiffness_min = 2.0e3
stiffness_max = 3.8e6
[task]
position = [0.0, 0.0, 0.01]
force = 10.0
[gains]
kp = 4000.0
kd = 200.0
kf = 0.2
ki = 7.30
[sensor]
cutoff_hz = 100.0
filter_order = 2
damping = 0.7
delay_samples = 2
[simulation]
duration = 2.0
sample_period = 0.002
start_offset = 0.01
"""


def test_the_sample_period_constraint_is_the_envelopes_scan(tmp_path):
    """Issue 24's case: 2 ms, 100 Hz 2nd-order filter (ζ 0.7), 2-sample delay, 4000/200/0.2/7.30,
    λ in [3, 15] kg, k in [2e3, 3.8e6] N/m. The 3 x 3 grid called it met; the scan of k_max_sampled
    finds the loss at the envelope's own k_max_sampled (about 1.02e5 N/m) and says it."""
    from lyapforce.gains.envelope import envelope
    from lyapforce.gains.workflow import design
    from lyapforce.presentation.format import sampled_verdict_text
    from lyapforce.spec import load_problem
    from lyapforce.status import SamplePeriodStatus

    path = tmp_path / "case1.toml"
    path.write_text(_CASE_SAMPLE_PERIOD, encoding="utf-8")
    prob = load_problem(path)
    d = design(prob)
    assert d.sample_period is SamplePeriodStatus.VIOLATED
    env = envelope(prob, design=d, confirm=False, figure=False)
    k_env = env.k_max_sampled.k_max
    assert 1.0e5 < k_env < 1.04e5
    text = sampled_verdict_text(d.sampled, plain=True)
    assert "UNSTABLE: stability is first lost at k = 1.02e+05 N/m" in text
    assert f"{k_env:.3g}" in text.replace("e+05", "e+05")
    assert "scan" in text and "every" not in text and "vertices" not in text
    # the envelope's note says the loss lies inside the range, not "on the stiffest surfaces"
    assert any("loses stability inside the problem's stiffness range" in n for n in env.notes)
    assert env.to_dict()["k_max_sampled_detail"]["k_scanned"] == [1.0, 1.0e10]
    assert env.to_dict()["scope"]["k_scanned"] == {"approach": [2.0e3, 3.8e6],
                                                   "k_max_sampled": [1.0, 1.0e10]}


def test_tune_designs_the_case_with_less_damping_stable_over_the_whole_range(tmp_path):
    """Issue 24's 2 ms case through `tune` (it designs its own gains within the default limits).
    Its first design (k_D = 2000 N·s/m, the limit) loses stability inside [2e3, 3.8e6] N/m and k_F
    cannot help (it is 0); tune refused it until it learned to lower k_D (session 13's new-user
    trial). Now it designs k_D below the limit, and the envelope's own scan of those gains finds
    no loss of stability over the range."""
    from typer.testing import CliRunner

    from lyapforce.analysis.stiffness import SamplePeriodConstraint
    from lyapforce.cli import app
    from lyapforce.gains.workflow import design, problem_bounds
    from lyapforce.spec import load_problem
    from lyapforce.status import SamplePeriodStatus

    path = tmp_path / "case1.toml"
    path.write_text(_CASE_SAMPLE_PERIOD, encoding="utf-8")
    r = CliRunner().invoke(app, ["tune", str(path)])
    assert r.exit_code == 0, r.output
    assert "gain limits lowered to meet it: k_D <=" in " ".join(r.output.split())
    prob = load_problem(path)
    run = design(replace(prob, gains=None), show_progress=False)
    assert run.sample_period is SamplePeriodStatus.MET_KF_CAPPED and run.gains.kd < 2000.0
    c = SamplePeriodConstraint.from_problem(prob, problem_bounds(prob).plant)
    assert c.satisfied(run.gains) and c.limit(run.gains).k_max is None  # no loss on the scan
    assert not c.satisfied(replace(run.gains, kd=2000.0))  # the limit's k_D still fails


def test_tune_refuses_the_case_with_the_envelopes_number(tmp_path):
    """Issue 24's 2 ms case with k_D held at 1900-2000 N·s/m (limits.kd), so that lowering it
    cannot help: none keeps the loop stable over [2e3, 3.8e6] N/m, exit 1, and the message gives
    where the last design loses stability -- the envelope's k_max_sampled of those gains, not a
    bare radius."""
    import re

    from typer.testing import CliRunner

    from lyapforce.analysis.stiffness import SamplePeriodConstraint
    from lyapforce.cli import app
    from lyapforce.gains.workflow import problem_bounds
    from lyapforce.spec import Gains, load_problem

    path = tmp_path / "case1.toml"
    path.write_text(_CASE_SAMPLE_PERIOD + "[limits]\nkd = { min = 1900.0, max = 2000.0 }\n", encoding="utf-8")
    r = CliRunner().invoke(app, ["tune", str(path)])
    assert r.exit_code == 1, r.output
    out = " ".join(r.output.split())
    m = re.search(r"k_P = (\S+), k_D = (\S+), k_F = (\S+), k_I = (\S+)\) loses stability at k = (\S+) N/m, "
                  r"inside \[2000, 3\.8e\+06\] N/m on the scan of k_max_sampled", out)
    assert m, out
    kp, kd, kf, ki, k_loss = (float(v) for v in m.groups())
    prob = load_problem(path)
    lim = SamplePeriodConstraint.from_problem(prob, problem_bounds(prob).plant).limit(Gains(kp, kd, kf, ki))
    assert lim.k_max == pytest.approx(k_loss, rel=5e-3)  # the gains are printed to 4 digits


def test_no_gains_meeting_the_requirements_exits_1_not_2():
    import typer

    from lyapforce.cli._common import EXIT_NOT_MET, guarded
    from lyapforce.errors import InfeasibleError

    @guarded
    def cmd() -> None:
        raise InfeasibleError("no gains", blocking=(), suggestion="")

    with pytest.raises(typer.Exit) as e:
        cmd()
    assert e.value.exit_code == EXIT_NOT_MET == 1


def test_every_help_states_the_exit_codes():
    from typer.testing import CliRunner

    from lyapforce.cli import app

    for name in ("tune", "check", "envelope", "simulate"):
        out = " ".join(CliRunner().invoke(app, [name, "--help"]).output.split())
        if name == "check":  # its own help states the codes it returns; the foot adds the signals'
            assert "Exit code: 0 when the gains are certified, 1 when" in out
            assert "Exit codes: 0 met" not in out and "3 incomplete" not in out
        else:
            assert "Exit codes: 0 met / certified; 1 not met or not certified" in out, name
        assert "130 interrupted; 143 terminated" in out, name
        assert out.count("130 interrupted") == 1, name


def test_simulate_refuses_a_huge_delay_with_exit_2(tmp_path):
    from typer.testing import CliRunner

    from lyapforce.cli import app

    path = tmp_path / "case1.toml"
    path.write_text(_CASE_SAMPLE_PERIOD, encoding="utf-8")
    r = CliRunner().invoke(app, ["simulate", str(path), "--delay-samples", "100000"])
    assert r.exit_code == 2
    assert "Traceback" not in r.output
    assert "--delay-samples: 100,000 samples at T = 0.002 s is a delay of 200 s" in r.output


def test_the_approach_requirement_is_judged_on_the_envelopes_number(tmp_path):
    """design.approach_speed is "met" only when the envelope's own approach limit reaches it;
    tune's words say "scan", never "every", and carry the envelope's number."""
    from lyapforce.cli.tune import _requirement_lines
    from lyapforce.gains.envelope import envelope
    from lyapforce.gains.workflow import design
    from lyapforce.spec import load_problem

    base = _CASE_SAMPLE_PERIOD.split("[gains]")[0].replace("stiffness_min = 2.0e3", "stiffness_min = 5.0e3")
    base = base.replace("stiffness_max = 3.8e6", "stiffness_max = 5.0e4")
    base = base.replace("lambda_min = 3.0", "lambda_min = 2.0").replace("lambda_max = 15.0", "lambda_max = 10.0")
    text = (base + "[gains]\nkp = 2000.0\nkd = 150.0\nkf = 0.5\nki = 5.0\n"
            "[controller]\nintegral = \"in_contact\"\n"
            "[simulation]\nduration = 5.0\nsample_period = 0.001\nstart_offset = 0.02\n")
    results = {}
    for v_req in (0.0056, 0.0058):
        path = tmp_path / f"req{v_req}.toml"
        path.write_text(text + f"[design]\napproach_speed = {v_req}\n", encoding="utf-8")
        prob = load_problem(path)
        d = design(prob)
        env = envelope(prob, design=d, confirm=False, figure=False)
        v_env = env.approach.speed_max
        assert d.envelope_requirement.approach.speed_max == v_env  # one answer for both
        lines = " ".join(_requirement_lines(d))
        assert f"{v_env:.4g} m/s" in lines and "scan" in lines and "every" not in lines
        results[v_req] = (d.envelope_requirement.met, v_env, lines)
    v_env = results[0.0056][1]
    assert 0.0056 < v_env < 0.0058  # the two requirements straddle the envelope's limit
    assert results[0.0056][0] and results[0.0056][2].startswith("design requirement met")
    assert not results[0.0058][0] and results[0.0058][2].startswith("design requirement NOT met")


def test_a_fragmented_approach_pass_set_is_said_to_be_a_scan():
    """Issue 24's approach case in its pattern (λ in [2, 10] kg, k up to 5e4 N/m, grazing rebounds
    at β = 10 kg, k = 5e4 N/m): the pass set in speed is fragmented -- a dense scan of 501 speeds
    below the envelope's limit finds some that lose contact, on the envelope's own (β, k) grid.
    The issue's gains for that case are not in its text, so the case is rebuilt with these gains.
    A requirement inside the fragmented zone is judged on the envelope's number and said to rest
    on a scan, never on "every" speed."""
    from dataclasses import replace as dc_replace

    from lyapforce.cli.tune import _requirement_lines
    from lyapforce.gains.workflow import design
    from lyapforce.simulation.approach import _grid, approach_runs, approach_task

    data = {"bounds": {"lambda_min": 2.0, "lambda_max": 10.0, "phi": 0.0},
            "environment": {"normal": [0.0, 0.0, 1.0], "point": [0.0, 0.0, 0.0], "stiffness": 1.0e4,
                            "stiffness_min": 5.0e3, "stiffness_max": 5.0e4},
            "task": {"position": [0.0, 0.0, 0.01], "force": 10.0},
            "gains": {"kp": 2000.0, "kd": 150.0, "kf": 0.5, "ki": 5.0},
            "controller": {"integral": "in_contact"}, "design": {"approach_speed": 0.0057},
            "simulation": {"duration": 5.0, "sample_period": 0.001, "start_offset": 0.02}}
    prob = problem_from_dict(data)
    d = design(prob)
    v_env = d.envelope_requirement.approach.speed_max
    assert 0.0057 < v_env < 0.0058 and d.envelope_requirement.met
    lines = " ".join(_requirement_lines(d))
    assert lines.startswith("design requirement met") and f"{v_env:.4g} m/s" in lines
    assert "on a scan of set-point speeds" in lines and "every" not in lines
    # the fragments: dense speeds below the requirement, on the envelope's 3 x 3 (β, k) grid
    g = Gains(2000.0, 150.0, 0.5, 5.0)
    BB, KK = (a.ravel() for a in np.meshgrid(_grid(2.0, 10.0, 3), _grid(5e3, 5e4, 3), indexing="ij"))
    vs = np.linspace(0.005, 0.0057, 501)
    task = approach_task(prob)
    res = approach_runs(g, np.tile(BB, vs.size), np.tile(KK, vs.size), np.repeat(vs, BB.size),
                        task=dc_replace(task))
    ok = res.ok.reshape(vs.size, BB.size)
    lost = ~ok.all(axis=1)
    assert 0 < lost.sum() < 0.05 * vs.size  # a few grazing rebounds, not a band
    assert ok[lost][:, BB.size - 1].sum() == 0  # all at the grid's β = 10 kg, k = 5e4 N/m
    assert ok[:, :-1].all()


def test_envelope_refuses_a_delay_too_long_to_analyse_with_exit_2(tmp_path):
    from typer.testing import CliRunner

    from lyapforce.cli import app

    path = tmp_path / "case.toml"
    path.write_text(_CASE_SAMPLE_PERIOD.replace("delay_samples = 2", "delay_samples = 500"),
                    encoding="utf-8")
    r = CliRunner().invoke(app, ["envelope", str(path), "--no-confirm", "-q"])
    assert r.exit_code == 2 and "Traceback" not in r.output
    assert ("sensor.delay_samples: a 500-sample delay makes each spectral radius a 512 x 512 "
            "eigenvalue problem") in r.output


def test_a_budget_that_runs_out_exits_3():
    import typer

    from lyapforce.cli._common import EXIT_INCOMPLETE, guarded
    from lyapforce.errors import ProofBudgetError

    @guarded
    def cmd() -> None:
        raise ProofBudgetError("the box budget ran out")

    with pytest.raises(typer.Exit) as e:
        cmd()
    assert e.value.exit_code == EXIT_INCOMPLETE == 3
