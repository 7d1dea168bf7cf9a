"""``lyapforce simulate`` and ``lyapforce campaign``: JSON content, figures, gain precedence, errors."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from lyapforce import tolerances as tol
from lyapforce.cli import app

runner = CliRunner()

#: The analytic point model with its exact bounds over the workspace (PointRobot.exact_bounds),
#: so that no bound search runs; gains certified for them.
POINT_TOML = """
name = "point-cli"
[robot]
name = "point"
[workspace]
lower = [0.30, -0.10, 0.10]
upper = [0.50, 0.10, 0.20]
e_max = 0.05
[bounds]
lambda_max = 4.464
lambda_min = 2.0
phi = 0.3737
[environment]
normal = [0.0, 0.0, -1.0]
point = [0.40, 0.0, 0.15]
stiffness = 1.0e4
stiffness_min = 5.0e3
stiffness_max = 5.0e4
[task]
position = [0.40, 0.0, 0.13]
force = 10.0
[simulation]
duration = 1.5
sample_period = 0.001
start_offset = 0.02
[gains]
kp = 2000.0
kd = 200.0
kf = 2.0
ki = 10.0
"""


@pytest.fixture
def point_file(tmp_path: Path) -> Path:
    p = tmp_path / "point.toml"
    p.write_text(POINT_TOML)
    return p


def _json(result) -> dict:
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def test_simulate_json_has_prediction_beside_final_state(point_file):
    d = _json(runner.invoke(app, ["simulate", str(point_file), "--scenario", "unplanned", "--json",
                                  "--duration", "3"]))
    for key in ("x_inf", "f_inf", "x_final", "f_final", "metrics", "gains", "rho", "certified"):
        assert key in d
    assert d["gain_source"] == "problem" and d["certified"] is True
    assert d["rho"] > 0
    x_inf, x_fin = np.array(d["x_inf"]), np.array(d["x_final"])
    assert np.linalg.norm(x_fin - x_inf) <= tol.FINAL_POSITION_ATOL
    # x_inf of eq. (12): on the plane's normal line through x_d, f_dn/k inside the plane.
    np.testing.assert_allclose(x_inf, [0.40, 0.0, 0.15 - 10.0 / 1.0e4], atol=1e-12)
    np.testing.assert_allclose(d["f_inf"], [0.0, 0.0, -10.0])
    assert abs(np.array(d["f_final"]) @ [0, 0, -1] - 10.0) <= tol.FINAL_FORCE_RTOL * 10.0
    assert d["metrics"]["converged"] is True


def test_flags_override_problem_gains_one_by_one(point_file):
    d = _json(runner.invoke(app, ["simulate", str(point_file), "--ki", "5", "--json", "--duration", "0.3"]))
    assert d["gains"] == {"kp": 2000.0, "kd": 200.0, "kf": 2.0, "ki": 5.0}
    assert d["gain_source"] == "given"


def test_uncertified_flags_are_said_so(point_file):
    # k_I/(1+k_F) = 50/s exceeds every admissible ρ: (42) cannot hold with (41).
    d = _json(runner.invoke(app, ["simulate", str(point_file), "--kf", "0", "--ki", "50", "--json",
                                  "--duration", "0.3"]))
    assert d["certified"] is False and d["rho"] is None
    assert "not certified" in d["note"]


@pytest.mark.parametrize("suffix", [".png", ".svg"])
def test_simulate_writes_a_figure(point_file, tmp_path, suffix):
    out = tmp_path / f"run{suffix}"
    r = runner.invoke(app, ["simulate", str(point_file), "--duration", "0.3", "--plot", str(out), "--quiet"])
    assert r.exit_code == 0, r.output
    assert out.stat().st_size > 1000
    assert "predicted x∞ (12)" in r.stdout and "x_inf" not in r.stdout  # the report's symbol


def test_text_output_reports_divergence_and_exits_1(point_file):
    """A diverged run prints its summary, then exits 1 (new-user trial: it exited 0); with --json
    too, after one JSON document; a run that does not diverge exits 0 (the other side)."""
    args = ["simulate", str(point_file), "--kd", "1", "--kf", "0", "--ki", "100", "--kp", "5000"]
    r = runner.invoke(app, args)
    assert r.exit_code == 1, r.output
    assert "diverged" in r.stdout and "yes, at t =" in r.stdout
    r = runner.invoke(app, [*args, "--json"])
    assert r.exit_code == 1 and json.loads(r.stdout)["metrics"]["diverged"] is True
    ok = runner.invoke(app, ["simulate", str(point_file), "--duration", "0.3", "--quiet"])
    assert ok.exit_code == 0, ok.output
    assert re.search(r"^diverged\s+no$", ok.stdout, flags=re.M)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--scenario", "bounce"], "scenario"),
        (["--controller", "pid"], "controller"),
        (["--plot", "out.pdf"], ".png or .svg"),
        (["--kp", "-5"], "error: --kp:"),
        (["--sample-period", "0", "--noise", "1"], "sensor"),
    ],
    ids=["scenario", "controller", "plot-suffix", "negative-kp", "noise-continuous"],
)
def test_simulate_bad_input_exits_2_without_traceback(point_file, args, needle):
    r = runner.invoke(app, ["simulate", str(point_file), "--duration", "0.2", *args])
    assert r.exit_code == 2
    assert needle in r.output
    assert "Traceback" not in r.output


def test_missing_problem_file(tmp_path):
    r = runner.invoke(app, ["simulate", str(tmp_path / "nope.toml")])
    assert r.exit_code == 2 and "not found" in r.output


def test_campaign_json_in_process(point_file):
    d = _json(runner.invoke(app, ["campaign", str(point_file), "--runs", "3", "--workers", "0",
                                  "--duration", "3", "--json", "--quiet"]))
    s = d["summary"]
    assert s["runs"] == 3 and len(d["runs"]) == 3
    assert s["success_rate"] == 1.0, s
    assert d["scheduler"] == "local"


def test_campaign_text_and_bad_scheduler(point_file):
    r = runner.invoke(app, ["campaign", str(point_file), "--runs", "2", "--workers", "0", "--duration", "1.0"])
    assert r.exit_code == 0, r.output
    assert "success rate" in r.stdout and "criteria" in r.stdout
    r = runner.invoke(app, ["campaign", str(point_file), "--runs", "0"])
    assert r.exit_code == 2


def test_simulate_ur5_default_with_flags():
    d = _json(runner.invoke(app, ["simulate", "--kp", "5000", "--kd", "500", "--kf", "2", "--ki", "10",
                                  "--duration", "3", "--json", "--quiet"]))
    assert d["robot"] == "ur5" and d["certified"] is True
    assert d["metrics"]["distance_to_equilibrium"] <= tol.FINAL_POSITION_ATOL
    assert d["metrics"]["final_tangential_error"] <= 1e-6


def test_simulate_text_names_the_integral_variant_and_the_set_point():
    """The digital run's header says which integral variant and set point ran (new-user trial:
    only the lower peak showed them)."""
    from typer.testing import CliRunner

    from lyapforce.cli import app

    r = CliRunner().invoke(app, ["simulate", "-q", "--duration", "0.05"])
    assert r.exit_code == 0, r.output
    line = r.output.splitlines()[2]
    assert line.startswith("integral: integral held while the measured force is at or below 1 N (free space)")
    assert line.endswith("set point moved to task.position at 0.02 m/s (controller.approach_speed_limit).")
    r = CliRunner().invoke(app, ["simulate", "-q", "--duration", "0.05", "--integral", "always"])
    assert "integral: integral as printed in (16)" in r.output.splitlines()[2]


def test_a_6dof_delay_longer_than_the_run_is_refused_before_any_design():
    """One line, exit 2, naming the flag; no design ran (its solver warning used to come first)."""
    from pathlib import Path

    from typer.testing import CliRunner

    from lyapforce.cli import app

    example = str(Path(__file__).resolve().parents[1] / "examples" / "ur5_6dof_digital.toml")
    r = CliRunner().invoke(app, ["simulate", example, "--delay-samples", "100000"])
    assert r.exit_code == 2
    assert r.output.splitlines() == [r.output.strip()] and r.output.startswith("error: --delay-samples: 100,000 samples")


def test_text_output_has_the_peak_normal_force_of_the_run(point_file):
    """New-user trial: the 3-coordinate text lacked the peak normal force the 6-DOF output prints.
    The line (same wording) and ``--json``'s ``metrics.peak_force`` are checked against the
    trajectory of the same run, computed here: max_t n̂ᵀf(t), which on the frictionless plane is
    also max_t ‖f(t)‖."""
    from lyapforce.simulation.simulate import simulate, simulation_problem
    from lyapforce.spec import load_problem

    prob, _ = simulation_problem(load_problem(point_file))
    res = simulate(prob, prob.gains)
    n = np.asarray(prob.environment.normal, dtype=float)
    n /= np.linalg.norm(n)
    peak = float(max(0.0, np.max(res.f @ n)))
    assert peak == pytest.approx(float(np.max(np.linalg.norm(res.f, axis=1))), rel=1e-9)  # frictionless
    assert peak > 1.05 * prob.task.force  # an overshoot: the peak is not the final force

    doc = _json(runner.invoke(app, ["simulate", str(point_file), "--json", "--quiet"]))
    np.testing.assert_allclose(doc["x_final"], res.summary.x_final, rtol=0, atol=1e-12)  # the same run
    assert doc["metrics"]["peak_force"] == pytest.approx(peak, rel=1e-12)

    r = runner.invoke(app, ["simulate", str(point_file), "--quiet"])
    assert r.exit_code == 0, r.output
    rows = [ln for ln in r.stdout.splitlines() if ln.startswith("peak normal force ")]
    assert len(rows) == 1
    value, unit = rows[0].split()[-2:]
    assert unit == "N" and float(value) == pytest.approx(peak, rel=5e-4)  # printed to 4 digits


@pytest.mark.slow  # the 6-DOF example's bounds (about 8 s)
def test_the_peak_normal_force_line_reads_the_same_for_3_and_6_coordinates(point_file):
    six = str(Path(__file__).resolve().parents[1] / "examples" / "ur5_6dof.toml")
    outs = [runner.invoke(app, ["simulate", str(point_file), "--quiet"]),
            runner.invoke(app, ["simulate", six, "--kp", "5000", "--kd", "500", "--kf", "0", "--ki", "4",
                                "--duration", "0.5", "--quiet"])]
    for r in outs:
        assert r.exit_code == 0, r.output
        (row,) = [ln for ln in r.stdout.splitlines() if ln.startswith("peak normal force ")]
        assert row.endswith(" N")


def test_a_negative_sample_period_is_refused_before_any_note_and_bounds_are_judged_before_pairing():
    """New-user trial: `simulate --sample-period -1` printed a note about running at T = -1 s
    before refusing it, and `tune --lambda-max -1` asked for --phi instead of refusing -1.
    Both sides: -1 is refused (exit 2, naming the flag), 0 (continuous) and Φ = 0 are accepted."""
    r = runner.invoke(app, ["simulate", "--sample-period", "-1"])
    assert r.exit_code == 2 and "note:" not in r.output
    assert "--sample-period: must be >= 0 s" in r.output
    r = runner.invoke(app, ["tune", "--lambda-max", "-1"])
    assert r.exit_code == 2 and "--lambda-max: must be > 0 kg" in r.output and "give both" not in r.output
    r = runner.invoke(app, ["tune", "--phi", "-1"])
    assert r.exit_code == 2 and "--phi: must be >= 0 kg" in r.output
    r = runner.invoke(app, ["check", "--lambda-max", "20", "--phi", "0", "--kp", "400", "--kd", "120",
                            "--kf", "0.5", "--ki", "2"])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["tune", "--lambda-max", "20"])
    assert r.exit_code == 2 and "give both" in r.output  # a missing partner is still named
