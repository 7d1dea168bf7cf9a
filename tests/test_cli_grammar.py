"""One CLI grammar, one number formatter, no internal names in any output (issue 15 items 4, 6-8;
issue 10 item 5)."""

from __future__ import annotations

import json
import re
import warnings
from dataclasses import replace
from pathlib import Path

import pytest
import typer
import typer.main
from constant_names import constant_names
from typer.testing import CliRunner

from lyapforce import tolerances as tol_mod
from lyapforce.cli import app
from lyapforce.cli._common import Overrides, override_flags
from lyapforce.presentation import format as fmtmod
from lyapforce.runtime import limits as limits_mod
from lyapforce.runtime import numfmt

runner = CliRunner()
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
POINT = str(EXAMPLES / "point_mass.toml")
GAINS = ["--kp", "2000", "--kd", "200", "--kf", "1", "--ki", "5"]
ANALYSIS = ("check", "tune", "repair", "simulate", "campaign", "report")
BOUND_FLAGS = {"--lambda-max", "--phi", "--lambda-min", "--k-min", "--k-max"}
GAIN_FLAGS = {"--kp", "--kd", "--kf", "--ki"}

#: A robot problem whose bounds are computed (the analytic point model): fast.
ROBOT_POINT = """
name = "point robot"
[robot]
name = "point"
[workspace]
lower = [-0.1, -0.1, -0.1]
upper = [0.1, 0.1, 0.1]
[environment]
stiffness_min = 1.0e4
stiffness_max = 4.0e4
"""


def _commands() -> dict:
    return typer.main.get_command(app).commands


# --- the formatter -------------------------------------------------------------------------------

def test_report_and_cli_share_the_one_formatter():
    from lyapforce.report import _format

    assert _format.fmt is numfmt.fmt and _format.fmt_vec is numfmt.fmt_vec
    assert _format.fmt_interval is numfmt.fmt_interval


@pytest.mark.parametrize("plain", [True, False])
def test_vector_component_below_the_stated_tolerance_prints_as_zero_on_both_sides(plain):
    """ZERO_RTOL times the largest component: just below prints 0, just above does not."""
    big = 0.5
    below = 0.9 * numfmt.ZERO_RTOL * big
    above = 1.1 * numfmt.ZERO_RTOL * big
    parts = numfmt.fmt_vec([big, below, -below], plain=plain)[1:-1].split(", ")
    assert parts[1:] == ["0", "0"]
    parts = numfmt.fmt_vec([big, above, -above], plain=plain)[1:-1].split(", ")
    assert "0" not in parts[1:]
    # the case: 5.6e-13 beside 0.5 m
    assert numfmt.fmt_vec([0.5, 5.6e-13, -0.01], plain=True) == "(0.5, 0, -0.01)"


def test_plain_style_pastes_back_and_typographic_style_reads():
    for v in (1234.5, -0.000123456, 3.0e7, 1.0):
        assert float(numfmt.fmt(v, 6, plain=True)) == pytest.approx(v, rel=1e-5)
    assert numfmt.fmt(float("inf"), plain=True) == "inf" and numfmt.fmt(float("inf")) == "∞"
    assert numfmt.fmt(-2.5) == numfmt.MINUS + "2.5" and numfmt.fmt(-2.5, plain=True) == "-2.5"
    assert numfmt.fmt(3.0, unit="N") == "3 N" and numfmt.fmt(None, unit="N") == "—"
    assert numfmt.fmt(1e-7, zero_below=1e-6) == "0" and numfmt.fmt(2e-6, zero_below=1e-6) != "0"


def test_the_sampled_data_verdict_is_one_sentence_in_both_styles():
    from types import SimpleNamespace

    v = SimpleNamespace(sample_period=0.002, delay=True, stable=False, spectral_radius=1.0123456, samples=9)
    capped = SimpleNamespace(kf_max_used=3.25, rounds=4)
    plain = fmtmod.sampled_verdict_text(v, capped, plain=True)
    assert plain == ("T = 0.002 s with a one-sample command delay (zero-order hold): sampled-data loop UNSTABLE, "
                     "spectral radius 1.01235 over 9 (B, k) vertices; gain limits lowered to meet it: k_F <= 3.25 "
                     "(4 designs)")
    both = SimpleNamespace(kf_max_used=5.0, rounds=3, lowered=(("kd", 197.947), ("ki", 2.5)))
    assert fmtmod.sampled_verdict_text(v, both, plain=True).endswith(
        "gain limits lowered to meet it: k_D <= 197.9 N·s/m, k_I <= 2.5 1/s (3 designs)")
    stable = SimpleNamespace(**{**vars(v), "stable": True, "delay": False, "sample_period": 1.5e-7})
    text = fmtmod.sampled_verdict_text(stable)
    assert "sampled-data loop stable" in text and "1.5 × 10⁻⁷ s" in text and "capped" not in text


def test_the_sampled_data_verdict_names_the_sensor_it_covers():
    """A filtered or delayed force signal is part of what the verdict covers: it is said."""
    from types import SimpleNamespace

    from lyapforce.spec import SensorSpec

    base = dict(sample_period=0.001, stable=True, spectral_radius=0.99, samples=9)
    filt = SensorSpec(cutoff_hz=50.0, delay_samples=2)
    text = fmtmod.sampled_verdict_text(SimpleNamespace(**base, delay=False, sensor=filt), plain=True)
    assert text.startswith("T = 0.001 s with a 50 Hz low-pass force filter of order 1 and a 2-sample delay "
                           "(zero-order hold)")
    both = fmtmod.sampled_verdict_text(SimpleNamespace(**base, delay=True, sensor=SensorSpec(delay_samples=1)))
    assert "with a one-sample command delay and an unfiltered force signal delayed by 1 sample" in both
    ideal = fmtmod.sampled_verdict_text(SimpleNamespace(**base, delay=False, sensor=SensorSpec()))
    assert "filter" not in ideal and "delay" not in ideal


def test_the_linearised_verdict_is_one_sentence_in_both_styles():
    from types import SimpleNamespace

    up = SimpleNamespace(stable=False, max_real_part=18.921834)
    assert fmtmod.linearized_verdict_text(up, "a search", plain=True) == "UNSTABLE (max Re λ = 18.9218 1/s; a search)"
    down = SimpleNamespace(stable=True, max_real_part=-2.5)
    assert fmtmod.linearized_verdict_text(down) == f"stable (max Re λ = {numfmt.MINUS}2.5 1/s)"


def test_tune_prints_the_reports_sampled_data_sentence():
    """`tune` and the report say the same sentence (the report in its typographic style)."""
    from lyapforce.cli.tune import render_tune
    from lyapforce.gains.workflow import design
    from lyapforce.spec import load_problem

    run = design(load_problem(POINT), show_progress=False)
    assert run.sampled is not None
    assert f"sample period: {fmtmod.sampled_verdict_text(run.sampled, plain=True)}" in render_tune(run)


# --- values below a stated tolerance print as 0 ---------------------------------------------------

@pytest.mark.parametrize("plain", [True, False])
def test_a_value_at_most_its_tolerance_prints_as_zero_and_says_so_on_both_sides(plain):
    tol = tol_mod.DISPLAY_LENGTH_ATOL
    below, above = 0.9 * tol, 1.1 * tol
    zero = numfmt.fmt_below(below, tol, unit="m", plain=plain)
    assert zero.startswith("0 (below ") and zero.endswith(" m)")
    assert zero == f"0 (below {numfmt.fmt(tol, 2, unit='m', plain=plain)})"
    assert numfmt.fmt_below(-below, tol, unit="m", plain=plain) == zero
    assert numfmt.fmt_below(above, tol, unit="m", plain=plain) == numfmt.fmt(above, 4, unit="m", plain=plain)
    assert numfmt.fmt_below(0.0, tol, unit="m", plain=plain) == "0 m"  # an exact zero needs no tolerance
    assert numfmt.fmt_below(None, tol, unit="m", plain=plain) == "—"


def test_bounds_prints_a_rounding_level_coordinate_as_zero():
    """``x = (0.3, 5.967e-16, 0.1395)`` (the issue's case) prints through format.fmt_vec."""
    from lyapforce.plant.bounds import Extremum, _at

    e = Extremum(value=3.8, x=(0.3, 5.967e-16, 0.1395), q=(-2.449, 1e-17, 2.278))
    text = _at(e)
    assert "x = (0.3, 0, 0.1395) m" in text and "e-16" not in text and "e-17" not in text
    # a coordinate well above the relative tolerance is kept
    assert "x = (0.3, 0.001, 0.1395) m" in _at(Extremum(value=3.8, x=(0.3, 0.001, 0.1395), q=(0.0, 0.0, 0.0)))


@pytest.mark.parametrize("command", ["simulate", "campaign"])
def test_simulate_and_campaign_print_integrator_noise_as_zero_with_its_tolerance(command):
    """The point model settles to ~1e-13 m: the text says 0 (below 1e-09 m); --json keeps the value."""
    extra = ["--runs", "2", "--workers", "0"] if command == "campaign" else []
    args = [command, POINT, "-q", "--duration", "2", *extra]
    text = runner.invoke(app, args)
    assert text.exit_code == 0, text.output
    doc = json.loads(runner.invoke(app, [*args, "--json"]).stdout)
    key = "final_tangential_error" if command == "simulate" else "worst_final_tangential_error"
    raw = doc["metrics"][key] if command == "simulate" else doc["summary"][key]
    assert 0 < raw <= tol_mod.DISPLAY_LENGTH_ATOL  # the case: a nonzero value at rounding level
    label = "final tangential error" if command == "simulate" else "worst tangential error"
    line = next(ln for ln in text.stdout.splitlines() if ln.startswith(label))
    assert line.split(None, 3)[-1].strip() == f"0 (below {numfmt.fmt(tol_mod.DISPLAY_LENGTH_ATOL, 2, unit='m', plain=True)})"
    assert not re.search(r"\de-1[0-9]", text.stdout), text.stdout


# --- one grammar ---------------------------------------------------------------------------------

def test_every_analysis_command_takes_problem_and_the_same_overrides():
    cmds = _commands()
    for name in ANALYSIS:
        params = cmds[name].params
        args = [p for p in params if p.param_type_name == "argument"]
        assert [a.name for a in args] == ["problem"], name
        assert not args[0].required, name
        opts = {o for p in params if p.param_type_name == "option" for o in p.opts}
        assert BOUND_FLAGS <= opts, (name, BOUND_FLAGS - opts)
        if name != "tune":  # tune designs the gains; every other command takes them
            assert GAIN_FLAGS <= opts, (name, GAIN_FLAGS - opts)
        assert {"--quiet"} <= opts, name


def test_the_shared_options_have_one_help_text():
    cmds = _commands()
    texts: dict[str, set[str]] = {}
    for name in ANALYSIS:
        for p in cmds[name].params:
            for o in p.opts:
                if o in BOUND_FLAGS | GAIN_FLAGS:
                    texts.setdefault(o, set()).add(p.help)
    assert all(len(v) == 1 for v in texts.values()), texts


@pytest.mark.parametrize("name", [*ANALYSIS, "bounds", "derive", "validate"])
def test_flags_are_shown_as_flags_in_help(name):
    res = runner.invoke(app, [name, "--help"])
    assert res.exit_code == 0, res.output
    assert "<bool>" not in res.output
    assert re.search(r"^\s+--help\s+Show", res.output, re.M)


def test_check_takes_a_problem_file_with_given_bounds():
    res = runner.invoke(app, ["check", POINT, *GAINS, "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["bounds"]["lambda_max"] == 6.0 and doc["bounds"]["phi"] == 4.0
    assert doc["bounds"]["lambda_min"] == 2.0 and doc["bounds"]["kind"] == "given"
    assert doc["linearized"] is not None  # the problem's stiffness range was used


def test_check_computes_bounds_from_the_problems_robot(tmp_path):
    from lyapforce.gains.workflow import problem_bounds
    from lyapforce.spec import load_problem

    path = tmp_path / "robot.toml"
    path.write_text(ROBOT_POINT)
    res = runner.invoke(app, ["check", str(path), *GAINS, "--json"])
    assert res.exit_code in (0, 1), res.output
    doc = json.loads(res.stdout)
    pb = problem_bounds(load_problem(path), show_progress=False)
    assert doc["bounds"]["lambda_max"] == pytest.approx(pb.plant.lambda_max, rel=1e-12)
    assert doc["bounds"]["phi"] == pytest.approx(pb.plant.phi, rel=1e-12, abs=1e-12)
    assert doc["bounds"]["kind"] == str(pb.kind)
    # bound flags win over the computed ones
    res = runner.invoke(app, ["check", str(path), *GAINS, "--lambda-max", "6", "--phi", "4", "--json"])
    assert json.loads(res.stdout)["bounds"]["lambda_max"] == 6.0


def test_check_without_gains_or_bounds_says_what_to_give():
    res = runner.invoke(app, ["check", POINT])
    assert res.exit_code == 2 and "--kp, --kd, --kf, --ki" in res.output
    assert f"`lyapforce tune {POINT}` to design them" in res.output  # where the gains come from
    res = runner.invoke(app, ["check", *GAINS])
    assert res.exit_code == 2 and "--lambda-max" in res.output and "Traceback" not in res.output


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--kp", "2000"], "gains: give --kd, --kf, --ki (or a problem file with a [gains] table)"),
        ([*GAINS, "--lambda-max", "6"], "plant bounds: give a PROBLEM.toml or both --lambda-max and --phi"),
        ([*GAINS, "--lambda-max", "6", "--phi", "4", "--k-min", "1e4"],
         "stiffness range: give both --k-min and --k-max"),
    ],
    ids=["partial-gains", "half-bounds", "half-stiffness"],
)
@pytest.mark.parametrize("command", ["check", "repair"])
def test_check_and_repair_refuse_incomplete_flags_with_one_message(command, args, message):
    """Without a problem file, the flags alone must give the gains, the bounds and a whole range."""
    if "--lambda-max" not in args:
        args = [*args, "--lambda-max", "6", "--phi", "4"]
    res = runner.invoke(app, [command, *args])
    assert res.exit_code == 2, res.output
    assert res.output.startswith(f"error: {message}") and "Traceback" not in res.output


def test_report_refuses_a_partial_gain_set_without_a_gains_table():
    res = runner.invoke(app, ["report", "--kp", "5", "--quiet"])
    assert res.exit_code == 2
    assert "gains: give --kd, --kf, --ki (or a problem file with a [gains] table)" in res.output


def test_envelope_and_simulate_share_the_gain_and_controller_flags():
    """envelope takes the gain flags and the [controller] flags with the same help as simulate."""
    cmds = _commands()
    shared = GAIN_FLAGS | {"--integral", "--integral-limit", "--contact-threshold", "--quiet"}
    helps = {name: {o: p.help for p in cmds[name].params for o in p.opts if o in shared}
             for name in ("envelope", "simulate", "check")}
    assert set(helps["envelope"]) == shared and helps["envelope"] == helps["simulate"]
    assert all(helps["envelope"][o] == helps["check"][o] for o in GAIN_FLAGS | {"--quiet"})


def test_envelope_takes_the_bound_and_stiffness_flags_of_check_and_tune():
    """One grammar: envelope --lambda-max/--phi/--k-min/--k-max as check and tune (same help)."""
    cmds = _commands()
    helps = {name: {o: p.help for p in cmds[name].params for o in p.opts if o in BOUND_FLAGS}
             for name in ("envelope", "check", "tune")}
    assert set(helps["envelope"]) == BOUND_FLAGS
    assert helps["envelope"] == helps["check"] == helps["tune"]
    args = ["envelope", POINT, "--lambda-max", "5", "--phi", "3", "--k-min", "2e4", "--k-max", "3e4",
            "--no-confirm", "-q", "--json"]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["lambda_max"] == 5.0 and doc["stiffness_range"] == [2e4, 3e4]  # the problem says 6, [1e4, 4e4]
    bad = runner.invoke(app, ["envelope", POINT, "--lambda-max", "-1", "-q"])
    assert bad.exit_code == 2 and "error: --lambda-max:" in bad.output and "Traceback" not in bad.output


def test_bounds_reads_robot_and_workspace_from_a_problem_file_and_flags_override(tmp_path):
    """``bounds PROBLEM`` bounds the problem's [robot] over its [workspace]; flags win."""
    path = tmp_path / "robot.toml"
    path.write_text(ROBOT_POINT.replace("[workspace]", '[workspace]\ne_max = 0.02\nbranch = "single"'))
    res = runner.invoke(app, ["bounds", str(path), "--json", "-q"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["robot"] == "point"
    assert doc["workspace"]["lower"] == [-0.1, -0.1, -0.1] and doc["workspace"]["upper"] == [0.1, 0.1, 0.1]
    assert doc["workspace"]["e_max"] == 0.02 and doc["workspace"]["branch"] == "single"
    # the same box without the file needs the flags
    flags = ["--robot", "point", "--workspace", "-0.1:0.1,-0.1:0.1,-0.1:0.1", "--e-max", "0.02"]
    same = json.loads(runner.invoke(app, ["bounds", *flags, "--json", "-q"]).stdout)
    assert same["lambda_max"] == doc["lambda_max"] and same["phi"] == doc["phi"]
    # flags override the file
    res = runner.invoke(app, ["bounds", str(path), "--workspace", "0:0.05,0:0.05,0:0.05", "--e-max", "0.01",
                              "--json", "-q"])
    doc = json.loads(res.stdout)
    assert doc["workspace"]["upper"] == [0.05, 0.05, 0.05] and doc["workspace"]["e_max"] == 0.01


def test_bounds_of_a_problem_with_method_proven_proves(tmp_path, monkeypatch):
    from lyapforce.cli import bounds as bounds_cli

    seen = {}
    monkeypatch.setattr(bounds_cli, "_prove", lambda model, ws, *a: seen.update(robot=model.name, ws=ws))
    path = tmp_path / "robot.toml"
    path.write_text(ROBOT_POINT.replace("[workspace]", '[workspace]\nmethod = "proven"'))
    res = runner.invoke(app, ["bounds", str(path), "-q"])
    assert res.exit_code == 0, res.output
    assert seen["robot"] == "point" and seen["ws"].upper == (0.1, 0.1, 0.1)
    path.write_text(ROBOT_POINT)  # sampled (the default method): no proof
    seen.clear()
    assert runner.invoke(app, ["bounds", str(path), "-q"]).exit_code == 0 and not seen


def test_bounds_refuses_a_problem_without_a_robot_and_says_what_to_do():
    res = runner.invoke(app, ["bounds", POINT])
    assert res.exit_code == 2 and "Traceback" not in res.output
    assert "no [robot] table" in res.output and "--robot" in res.output
    res = runner.invoke(app, ["bounds", POINT, "--robot", "point", "--workspace", "-0.1:0.1,-0.1:0.1,-0.1:0.1",
                              "-q"])
    assert res.exit_code == 0, res.output


def test_override_flags_gives_the_command_one_overrides_value():
    """The decorator puts the flags in the signature (in place of ``flags``) and packs them."""
    seen = {}

    @override_flags(gains=False)
    def command(first: int = 0, flags: Overrides = Overrides(), last: int = 0) -> None:  # noqa: B008
        seen.update(first=first, flags=flags, last=last)

    mini = typer.Typer()
    mini.command()(command)
    mini.command("other")(lambda: None)  # two commands: typer then takes the command name
    res = runner.invoke(mini, ["command", "--first", "1", "--phi", "4", "--k-min", "1", "--k-max", "2",
                               "--last", "3"])
    assert res.exit_code == 0, res.output
    assert seen == {"first": 1, "last": 3, "flags": Overrides(phi=4.0, k_min=1.0, k_max=2.0)}
    res = runner.invoke(mini, ["command", "--kp", "1"])  # gains=False: no gain flags
    assert res.exit_code == 2
    help_text = runner.invoke(mini, ["command", "--help"]).output
    order = [help_text.index(o) for o in ("--first", "--lambda-max", "--k-max", "--last")]
    assert order == sorted(order)


def test_report_without_arguments_writes_lyapforce_report(tmp_path, monkeypatch):
    """The default folder is lyapforce-report/ (a file in its place is refused before any work)."""
    monkeypatch.chdir(tmp_path)
    Path("lyapforce-report").write_text("not a folder")
    res = runner.invoke(app, ["report"])
    assert res.exit_code == 2 and "'lyapforce-report' is a file" in res.output
    res = runner.invoke(app, ["report", "--out", "x", "--html", "r.html"])
    assert res.exit_code == 2 and "not both" in res.output


@pytest.mark.slow
def test_report_writes_the_folder_tune_report_writes(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = runner.invoke(app, ["report", POINT, "--quick", "--quiet"])
    assert res.exit_code == 0, res.output
    for name in ("report.html", "report.pdf", "report.json"):
        assert (tmp_path / "lyapforce-report" / name).stat().st_size > 0
    # it prints the verdict and its answers as `tune --report` does (the new-user trial found none)
    lines = res.stdout.splitlines()
    assert lines[0].startswith("verdict: ") and "what each answer covers" in res.stdout
    assert "lyapforce-report/report.html#covers" in res.stdout and "wrote " not in res.stdout  # quiet


def test_json_provenance_keys_are_the_same_in_every_command():
    """bounds.kind (as in `bounds --json`), gain_source, certified, scope, sample_period_status."""
    tune = json.loads(runner.invoke(app, ["tune", POINT, "--json", "-q"]).stdout)
    sim = json.loads(runner.invoke(app, ["simulate", POINT, "--json", "-q", "--duration", "0.05"]).stdout)
    for doc in (tune, sim):
        assert {"bounds", "gain_source", "certified", "scope", "sample_period_status", "rho"} <= set(doc)
        assert doc["bounds"]["kind"] == "given" and "bounds_kind" not in doc
    assert tune["gains"] == sim["gains"] and tune["rho"] == pytest.approx(sim["rho"])


# --- words, not internal names ------------------------------------------------------------------

def _constant_names() -> set[str]:
    """Every ALL_CAPS attribute of every lyapforce module (tests/constant_names.py)."""
    names = set(constant_names())
    # the modules the check began with are among them
    for mod in (tol_mod, limits_mod):
        assert {n for n in vars(mod) if re.fullmatch(r"[A-Z][A-Z0-9_]{3,}", n)} <= names
    return names


FAST_RUNS = [
    ["check", POINT, *GAINS],
    ["check", POINT, "--kp", "200", "--kd", "20", "--kf", "0", "--ki", "50"],  # not certified
    ["tune", POINT],
    ["repair", POINT, "--kp", "200", "--kd", "20", "--kf", "0", "--ki", "50"],
    ["simulate", POINT, "--duration", "0.05"],
    ["campaign", POINT, "--runs", "2", "--workers", "0", "--duration", "0.05"],
    ["bounds", "--robot", "point", "--workspace", "-0.1:0.1,-0.1:0.1,-0.1:0.1", "--samples", "16"],
    ["validate", POINT],
]
DEFAULT = str(EXAMPLES / "default.toml")
#: The same commands on the default problem (the UR5: sampled bounds, a robot, its branches).
DEFAULT_RUNS = [
    ["check", DEFAULT, "--kp", "2000", "--kd", "50", "--kf", "1", "--ki", "5"],  # not certified
    ["repair", DEFAULT, "--kp", "2000", "--kd", "50", "--kf", "1", "--ki", "5"],
    ["bounds", DEFAULT, "--samples", "64"],
    ["validate", DEFAULT],
    ["derive"],
]


@pytest.mark.parametrize("args", FAST_RUNS + DEFAULT_RUNS,
                         ids=lambda a: " ".join([a[0], *(Path(x).stem for x in a[1:2]), *a[2:4]]))
@pytest.mark.parametrize("as_json", [False, True], ids=["text", "json"])
def test_no_internal_constant_name_in_any_output(args, as_json):
    quiet = [] if args[0] in ("validate", "derive") else ["-q"]
    res = runner.invoke(app, [*args, *quiet, *(["--json"] if as_json else [])])
    assert res.exit_code in (0, 1), res.output
    found = set(re.findall(r"(?<![A-Za-z0-9_])[A-Z][A-Z0-9_]{3,}(?![A-Za-z0-9_])", res.output)) & _constant_names()
    assert not found, (found, res.output[:2000])
    if not as_json:  # the report's symbols x∞, f∞ in text; JSON keys stay ASCII (x_inf)
        assert not re.search(r"\b[xf]_inf\b", res.output), res.output[:2000]


def test_repair_states_an_inaccurate_solve_once(monkeypatch):
    """The result's own WARNING line carries it in text; the Python warning is not echoed again."""
    from lyapforce.cli import repair as repair_cli
    from lyapforce.errors import SolverInaccurateWarning

    real = repair_cli.repair
    text = "CLARABEL: the repair rests on inaccurate or unresolved solves (stage x inaccurate)"

    def inaccurate(*a, **k):
        res = real(*a, **k)
        warnings.warn(text, SolverInaccurateWarning, stacklevel=1)
        return replace(res, inaccurate=True, stats=replace(res.stats, notes=("stage x inaccurate",)))

    monkeypatch.setattr(repair_cli, "repair", inaccurate)
    res = runner.invoke(app, ["repair", POINT, "--kp", "200", "--kd", "20", "--kf", "0", "--ki", "50"])
    assert res.exit_code == 0, res.output
    assert res.output.count("rests on inaccurate") == 1
    assert res.output.count("stage x inaccurate") == 1
    res = runner.invoke(app, ["repair", POINT, "--kp", "200", "--kd", "20", "--kf", "0", "--ki", "50", "--json"])
    assert res.exit_code == 0
    assert res.stderr.count("rests on inaccurate") == 1  # JSON on stdout, the warning once on stderr


def test_simulate_explains_an_unevaluated_v():
    from lyapforce.cli.simulate import V_NOT_EVALUATED

    res = runner.invoke(app, ["simulate", POINT, "--duration", "0.05", "--controller", "full", "-q"])
    assert res.exit_code == 0, res.output
    assert V_NOT_EVALUATED in res.output and "n/a" not in res.output


# --- progress names its stage --------------------------------------------------------------------

def test_progress_bar_names_its_stage_and_updates_it():
    from lyapforce.runtime.progress import progress_bar

    with pytest.raises(ValueError, match="stage name"):
        with progress_bar(1, "  ", show=False):
            pass
    with progress_bar(3, "main job: bounds", show=True) as bar:
        assert bar._bar.tasks[0].description == "main job: bounds"
        bar.stage("main job: simulations")
        assert bar._bar.tasks[0].description == "main job: simulations"
    with progress_bar(3, "x: y", show=False) as bar:  # off (not a TTY, --quiet): a no-op
        bar.stage("z")
        bar.advance()


def test_main_job_names_every_stage(monkeypatch):
    """Each stage of the main job shows its name on the bar before it runs."""
    import lyapforce.job as job_mod
    from lyapforce.spec import load_problem

    seen: list[str] = []

    class Recorder:
        def advance(self, steps: int = 1) -> None:
            pass

        def stage(self, text: str) -> None:
            seen.append(text)

    from contextlib import contextmanager

    @contextmanager
    def fake_bar(total, description, *, show=None):
        seen.append(description)
        yield Recorder()

    monkeypatch.setattr(job_mod, "progress_bar", fake_bar)
    job_mod.run_job(load_problem(POINT), show_progress=True, quick=True)
    assert seen[0] == "main job: bounds"
    for stage in ("design", "certificate", "simulations", "envelope", "campaign", "region", "beyond"):
        assert any(stage in s for s in seen), (stage, seen)
    assert all(s.startswith("main job: ") for s in seen)
    # every label fits: "<label> <bar> n/N time" on an 80-column terminal
    too_long = [s for s in seen if len(s) > job_mod.STAGE_LABEL_MAX]
    assert not too_long, too_long
    monkeypatch.undo()
    for label in {*seen, "x" * job_mod.STAGE_LABEL_MAX}:
        line = _bar_line(label, total=len(job_mod.STAGES) + 2, done=len(job_mod.STAGES) + 1)
        assert line.startswith(label, 2) and line.endswith(f"{len(job_mod.STAGES) + 1}/{len(job_mod.STAGES) + 2} 0:00:00")
        bar_cells = line[2 + len(label):line.rindex(f"{len(job_mod.STAGES) + 1}/")].strip(" ")
        assert len(bar_cells) >= 1 and len(line[2 + len(label):line.rindex(" 0:00:00")]) >= 20, line


def _bar_line(label: str, *, total: int, done: int, width: int = 80) -> str:
    """The progress bar's line for ``label`` as a ``width``-column terminal shows it."""
    import io

    from rich.console import Console

    from lyapforce.runtime.progress import progress_bar

    with progress_bar(total, label, show=True) as bar:
        bar.advance(done)
        table = bar._bar.make_tasks_table(bar._bar.tasks)
        con = Console(width=width, file=io.StringIO(), color_system=None)
        con.print(table)
        return con.file.getvalue().rstrip("\n")


def test_a_label_longer_than_the_limit_squeezes_the_count_and_time():
    """The limit is needed: the former 66-character label cut "n/N time" at 80 columns."""
    line = _bar_line("main job: beyond the theorem (linearised, polytopic, sampled-data)", total=11, done=3)
    assert not line.endswith("3/11 0:00:00"), line


def test_checks_repair_command_names_the_problem_and_runs():
    import shlex

    bad = ["--kp", "200", "--kd", "20", "--kf", "0", "--ki", "50"]
    res = runner.invoke(app, ["check", POINT, *bad, "--json"])
    assert res.exit_code == 1
    line = json.loads(res.stdout)["repair_command"]
    words = shlex.split(line)
    assert words[:3] == ["lyapforce", "repair", POINT]
    fixed = runner.invoke(app, [*words[1:], "--json"])
    assert fixed.exit_code == 0, fixed.output
    assert json.loads(fixed.stdout)["certified"] is True


@pytest.mark.parametrize("command", ["check", "repair"])
def test_check_and_repair_help_says_what_happens_without_a_problem(command):
    """They judge given gains: without PROBLEM they need the bound flags, not the built-in default."""
    res = runner.invoke(app, [command, "--help"], terminal_width=200)
    assert res.exit_code == 0
    text = " ".join(res.output.split())
    assert "built-in default (UR5 on a table) when omitted" not in text
    assert "Without it no problem is assumed: give the four gains and both --lambda-max and --phi." in text
    assert "Without PROBLEM the built-in default problem is not used" in text
    # and that is what they do
    res = runner.invoke(app, [command, *GAINS])
    assert res.exit_code == 2 and "both --lambda-max and --phi" in res.output


def test_the_singular_point_refusal_writes_sigma_min_as_everywhere_else(monkeypatch):
    """σ_min(J), as bounds' summary and the report write it, not the ASCII sigma_min(J)."""
    from lyapforce import tolerances

    monkeypatch.setattr(tolerances, "SIGMA_MIN_J_THRESHOLD", 1e3)  # every configuration is "singular"
    res = runner.invoke(app, ["bounds", "--robot", "ur5", "--samples", "0", "--no-refine", "-q"])
    assert res.exit_code == 2, res.output
    assert "σ_min(J) = " in res.output and "sigma_min" not in res.output
    assert "near a singularity" in res.output and "Traceback" not in res.output


@pytest.mark.slow
def test_report_and_tune_report_exit_alike_when_a_required_answer_fails(tmp_path, monkeypatch):
    """New-user trial: with the same headline ('1 of 5 answers fail'), `tune --report` exited 1
    and `report` 0. A required answer that fails (design.max_force = 100 N: the tuned approach
    meets it, the campaign's 113 N does not) now makes both exit 1 (not met)."""
    import lyapforce.cli.tune as tune_cli

    strict = tmp_path / "strict.toml"
    text = Path(POINT).read_text()
    assert "[design]\n" in text
    strict.write_text(text.replace("[design]\n", "[design]\nmax_force = 100.0\n", 1))
    monkeypatch.chdir(tmp_path)
    rep = runner.invoke(app, ["report", str(strict), "--quick", "--quiet", "--out", "r"])
    real = tune_cli.write_tune_report
    monkeypatch.setattr(tune_cli, "write_tune_report", lambda run, out, **kw: real(run, out, **{**kw, "quick": True}))
    tun = runner.invoke(app, ["tune", str(strict), "--report", "t", "--quiet"])
    assert rep.exit_code == tun.exit_code == 1, rep.output + tun.output
    head_r, head_t = rep.stdout.splitlines()[0], tun.stdout.splitlines()[0]
    assert head_r == head_t and "fail (peak force)" in head_r, (head_r, head_t)
    # the default problem's job passes every answer: exit 0 (both sides of the rule)
    ok = runner.invoke(app, ["report", POINT, "--quick", "--quiet", "--out", "ok"])
    assert ok.exit_code == 0, ok.output
