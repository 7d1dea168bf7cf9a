"""``lyapforce check``, ``tune`` and ``repair``: output, JSON schema, exit codes."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from typer.testing import CliRunner

from lyapforce.cli import app
from lyapforce.spec import GainLimits, Gains, Range

runner = CliRunner()
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
POINT = str(EXAMPLES / "point_mass.toml")
GOOD = ["--kp", "2000", "--kd", "200", "--kf", "1", "--ki", "5"]
BAD = ["--kp", "200", "--kd", "20", "--kf", "0", "--ki", "50"]
BOUNDS = ["--lambda-max", "6", "--phi", "4"]


def run(args):
    return runner.invoke(app, args)


@pytest.mark.parametrize(
    ("gains", "certified"), [(GOOD, True), (BAD, False)], ids=["certified", "not-certified"]
)
def test_check_json_schema_and_exit_code(gains, certified):
    """Exit 0 when certified, 1 when the input is valid but not certified (scripts gate on it)."""
    res = run(["check", *gains, *BOUNDS, "--lambda-min", "2", "--k-min", "1e4", "--k-max", "4e4", "--json"])
    assert res.exit_code == (0 if certified else 1), res.output
    doc = json.loads(res.stdout)
    for key in ("certified", "rho_interval", "rho", "conditions", "margins"):
        assert key in doc
    assert doc["certified"] is certified
    assert set(doc["conditions"]) == {"41", "42", "43"}
    for c in doc["conditions"].values():
        assert isinstance(c["holds"], bool) and isinstance(c["slack"], float)
    assert {"dissipation", "robustness"} <= set(doc["margins"])
    if certified:
        lo, hi = doc["rho_interval"]
        assert lo < doc["rho"] < hi
    else:
        assert doc["rho_interval"] is None
        assert doc["reason"]
        # Not certified: the JSON names the command that finds the nearest certified gains.
        assert doc["repair_command"].startswith("lyapforce repair --kp 200 --kd 20 --kf 0 --ki 50")
    # The verdict says what it covers: the nonlinear loop under the bounds given; the
    # linearised verdict is for frozen B and k only.
    assert doc["scope"]["loop"] == "nonlinear" and doc["scope"]["bounds"] == "given"
    assert doc["linearized_scope"]["parameters"] == "frozen"


def test_check_text_output():
    res = run(["check", *GOOD, *BOUNDS])
    assert res.exit_code == 0
    assert "verdict: CERTIFIED" in res.stdout
    assert "ρ window: (2.5, 15.3846) 1/s" in res.stdout
    for eq in ("(41)", "(42)", "(43)"):
        assert eq in res.stdout
    assert "robustness γ*" in res.stdout
    assert res.stdout.startswith("verdict: CERTIFIED (exit code 0)")
    res = run(["check", *BAD, *BOUNDS])
    assert res.exit_code == 1 and "NOT certified" in res.stdout and "ρ window: empty" in res.stdout
    # The output says once that no linearised verdict was asked for, and how to get it.
    assert res.stdout.count("--k-min/--k-max") == 1, res.stdout
    assert "linearised verdict: give --k-min/--k-max (and --lambda-min) to compute it." in res.stdout
    assert "linearised loop" not in res.stdout.split("\n\n")[0]
    assert "nearest certified gains, found by running: lyapforce repair --kp 200 --kd 20 --kf 0 --ki 50 --lambda-max 6 --phi 4" in res.stdout


def test_check_not_certified_headline_gives_the_linearised_verdict_and_a_working_repair():
    """With the ranges, the headline says whether the linearised loop is stable, and its repair
    command runs and finds certified gains."""
    import shlex

    res = run(["check", *BAD, *BOUNDS, "--k-min", "1e4", "--k-max", "4e4"])
    assert res.exit_code == 1
    head = res.stdout.split("\n\n")[0]
    assert "linearised loop over the ranges: UNSTABLE" in head
    assert "B and k frozen in time" in head
    line = next(s for s in head.splitlines() if "nearest certified gains, found by running:" in s).split(": ", 1)[1]
    rep = run([*shlex.split(line)[1:], "--json", "-q"])
    assert rep.exit_code == 0, rep.output
    assert json.loads(rep.stdout)["certified"] is True


def test_check_help_documents_the_exit_codes():
    res = run(["check", "--help"])
    assert res.exit_code == 0
    flat = " ".join(res.stdout.split())
    assert "0 when the gains are certified, 1 when they are valid input but not certified" in flat


@pytest.mark.parametrize(
    ("args", "message"),
    [
        # a value given by a flag is named by its flag
        (["--kp", "-1", "--kd", "1", "--kf", "0", "--ki", "1", *BOUNDS], "error: --kp:"),
        (["--kp", "nan", "--kd", "1", "--kf", "0", "--ki", "1", *BOUNDS], "error: --kp:"),
        ([*GOOD, "--lambda-max", "6", "--phi", "-1"], "error: --phi:"),
        ([*GOOD, *BOUNDS, "--lambda-min", "7"], "error: --lambda-min:"),
        ([*GOOD, *BOUNDS, "--rho", "-1"], "rho"),
        ([*GOOD, *BOUNDS, "--k-min", "10", "--k-max", "1"], "--k-min"),  # the flag, named as the user typed it
    ],
    ids=["kp<0", "kp-nan", "phi<0", "lm>lM", "rho<0", "k-swapped"],
)
def test_check_bad_input_exit_two_without_traceback(args, message):
    res = run(["check", *args])
    assert res.exit_code == 2
    assert message in res.output and "error:" in res.output
    assert "Traceback" not in res.output


def test_check_overflowing_window_is_a_clear_error_without_warnings():
    """Extreme but finite input: the ρ window overflows; the message says so (not "rho: must be
    finite" for a ρ the user never gave), exit 2, and no RuntimeWarning leaks."""
    import warnings

    from lyapforce import PlantBounds, SpecError
    from lyapforce.analysis.conditions import check

    big = ["--kp", "1e308", "--kd", "1e308", "--kf", "1e308", "--ki", "1e308"]
    res = run(["check", *big, "--lambda-max", "1e-308", "--phi", "0"])
    assert res.exit_code == 2 and "Traceback" not in res.output
    # Since issue 12 such magnitudes are refused where they enter (spec.MAGNITUDE_MAX), naming
    # the field, before any window is computed.
    assert "--kp" in res.output and "out of range" in res.output
    assert "rho: must be finite" not in res.output
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(SpecError, match="out of range"):
            check(Gains(1e308, 1e308, 1e308, 1e308), PlantBounds(lambda_max=1e-308, phi=0))


def test_check_missing_option_is_a_usage_error():
    res = run(["check", "--kp", "1"])
    assert res.exit_code == 2


def test_tune_point_mass_json():
    res = run(["tune", POINT, "--json", "--quiet"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    g = Gains(**doc["gains"])
    lim = GainLimits(
        kp=Range(50, 4000, "limits.kp"), kd=Range(5, 400, "limits.kd"),
        kf=Range(0, 5, "limits.kf"), ki=Range(0.5, 50, "limits.ki"),
    )
    assert lim.contains(g)
    assert doc["certified"] is True and doc["check"]["certified"] is True
    assert doc["margins"]["robustness"] >= 1.5
    assert doc["objective"].startswith("Lexicographic")
    assert isinstance(doc["active_limits"], list)
    # the robustness-scaled check and the inaccuracy flag are part of the result
    assert doc["robust_check"]["certified"] is True and doc["robust_check"]["rho"] == doc["rho"]
    assert doc["robust_check"]["bounds"]["lambda_max"] == pytest.approx(1.5 * doc["bounds"]["lambda_max"], rel=1e-12)
    assert doc["inaccurate"] is False
    assert sum(doc["stats"]["status_counts"].values()) == doc["stats"]["solves"] + doc["stats"]["failures"]


def test_tune_default_problem_text():
    res = run(["tune", "--quiet"])
    assert res.exit_code == 0, res.output
    for text in ("problem: ur5-table", "gains (certified)", "active limits:", "ρ =", "objective:", "robustness γ*"):
        assert text in res.stdout
    # the default problem's bounds are sampled from the robot: the output must say the
    # certificate rests on that estimate
    assert "bounds (sampled estimate)" in res.stdout
    assert "NOTE: these bounds are a sampled estimate" in res.stdout and "solves:" in res.stdout


def test_tune_infeasible_problem_exits_one(tmp_path):
    """No gains within the limits is "not met" (1), not bad input (2): a script can tell them apart."""
    text = (EXAMPLES / "point_mass.toml").read_text().replace(
        "ki = { min = 0.5, max = 50.0 }", "ki = { min = 45.0, max = 50.0 }"
    ).replace("kp = { min = 50.0, max = 4000.0 }", "kp = { min = 50.0, max = 100.0 }")
    p = tmp_path / "tight.toml"
    p.write_text(text)
    res = run(["tune", str(p), "--quiet"])
    assert res.exit_code == 1
    assert "no gains within the limits" in res.output and "Relax" in res.output
    assert "Traceback" not in res.output


def test_tune_missing_file_exits_two(tmp_path):
    res = run(["tune", str(tmp_path / "nope.toml")])
    assert res.exit_code == 2 and "not found" in res.output


def test_repair_with_flags_json():
    res = run(["repair", *BAD, *BOUNDS, "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["certified"] is True and doc["original_check"]["certified"] is False
    assert doc["distance"] > 0 and doc["norm"] == "l1"
    assert [c["name"] for c in doc["changes"]] == ["kp", "kd", "kf", "ki"]


def test_repair_with_problem_file_text():
    res = run(["repair", POINT, *BAD, "--robustness", "1.2"])
    assert res.exit_code == 0, res.output
    assert "NOT certified" in res.stdout and "distance (l1" in res.stdout
    line = next(ln for ln in res.stdout.splitlines() if ln.startswith("solves: "))
    # count first, then the status in words: "solves: 39 solved, 14 proved infeasible"
    assert re.fullmatch(r"solves: \d+ solved(, \d+ [a-z ]+)*", line), line
    assert " x" not in line and "optimal" not in res.stdout


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ([*BAD], "PROBLEM.toml or both"),
        ([POINT, *BAD, "--lambda-max", "6"], None),
        ([*BAD, *BOUNDS, "--norm", "l7"], "norm"),
        ([*BAD, *BOUNDS, "--robustness", "0.5"], "robustness"),
    ],
    ids=["no-bounds", "half-bounds-kept", "bad-norm", "robustness<1"],
)
def test_repair_bad_input(args, message):
    res = run(["repair", *args])
    if message is None:  # one bound flag over a problem's [bounds] table: the other is kept
        assert res.exit_code == 0, res.output
        return
    assert res.exit_code == 2
    assert message in res.output and "Traceback" not in res.output


def test_bound_flags_override_the_problem_files_bounds():
    """The one grammar: a problem file and bound flags together, the flags win (issue 15 item 4)."""
    res = run(["repair", POINT, *BAD, "--lambda-max", "7.5", "--phi", "3", "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["check"]["bounds"]["lambda_max"] == 7.5 and doc["check"]["bounds"]["phi"] == 3.0
    assert doc["check"]["bounds"]["lambda_min"] == 2.0  # the problem's, not overridden


def test_repair_text_uses_the_symbols_of_the_other_commands():
    """k_P … k_I as check and tune print them, not the JSON keys kp … ki (issue 15 audit item 9)."""
    res = run(["repair", POINT, *BAD, "-q"])
    assert res.exit_code == 0, res.output
    rows = [ln.split()[0] for ln in res.stdout.splitlines()
            if ln.split() and ln.split()[0] in ("kp", "kd", "kf", "ki", "k_P", "k_D", "k_F", "k_I")]
    assert rows == ["k_P", "k_D", "k_F", "k_I"]
    assert not re.search(r"\bk[pdfi]0?\b", res.stdout), res.stdout
    assert "(k_P − k_P0)/k_P0" in res.stdout and "(k_I − k_I0)/k_I0" in res.stdout
    assert "λ_M and Φ × 1.5" in res.stdout  # design.robustness_min of the problem


@pytest.mark.parametrize(
    ("args", "kind"), [(["repair", POINT, *BAD], "given"), (["repair", *BAD, *BOUNDS], "given")],
    ids=["problem", "flags"],
)
def test_repair_prints_the_bounds_it_used_as_check_and_tune_do(args, kind):
    from lyapforce.cli._common import bounds_text
    from lyapforce.spec import PlantBounds

    res = run([*args, "-q"])
    assert res.exit_code == 0, res.output
    first = res.stdout.splitlines()[0]
    doc = json.loads(run([*args, "-q", "--json"]).stdout)
    b = doc["original_check"]["bounds"]
    shown = bounds_text(PlantBounds(b["lambda_max"], b["phi"], b["lambda_min"]))
    assert first == f"bounds ({kind}): {shown}"
    assert doc["bounds"]["kind"] == kind and doc["bounds"]["lambda_max"] == b["lambda_max"]


def test_repair_of_a_robot_problem_says_its_bounds_are_a_sampled_estimate(tmp_path):
    path = tmp_path / "arm.toml"
    path.write_text('[robot]\nname = "puma560"\n[workspace]\nlower = [0.35, -0.1, 0.0]\n'
                    'upper = [0.45, 0.1, 0.1]\n')
    res = run(["repair", str(path), *BAD, "-q"])
    assert res.exit_code == 0, res.output
    assert res.stdout.startswith("bounds (sampled estimate): λ_M = ")


def test_check_without_a_stiffness_range_says_which_k_the_blocks_were_checked_at():
    """The k-scaled blocks at k = 1 N/m: the text says so and why that covers every k > 0."""
    from lyapforce.analysis.conditions import check
    from lyapforce.cli.check import PER_UNIT_STIFFNESS_NOTE

    res = run(["check", *BAD, "--lambda-max", "31.6", "--phi", "16.7"])
    assert res.exit_code == 1
    assert res.stdout.count(PER_UNIT_STIFFNESS_NOTE) == 1
    assert "k = 1 N/m" in PER_UNIT_STIFFNESS_NOTE and "every k > 0" in PER_UNIT_STIFFNESS_NOTE
    block = next(ln for ln in res.stdout.splitlines() if "block at k = " in ln and "λ_min =" in ln)
    assert "k = 1 N/m" in block
    # the claim: the verdict of the k-scaled block is the same at any k > 0
    from lyapforce.spec import Gains, PlantBounds

    g, b = Gains(200, 20, 0, 50), PlantBounds(31.6, 16.7)
    per_unit = check(g, b, rho=0.3).certificate.scaled_eigenvalues
    for k in (1e-3, 1e3, 1e6):
        at_k = check(g, b, rho=0.3, stiffness=(k, k)).certificate.scaled_eigenvalues
        s_unit = next(v for n, v in per_unit.items() if n.startswith("k*P40_s"))
        s_k = next(v for n, v in at_k.items() if n.startswith("k*P40_s"))
        assert s_k == pytest.approx(s_unit, rel=1e-9)  # Jacobi-scaled: k cancels
    # with a range, the blocks are at its ends and the note is not printed
    ranged = run(["check", *BAD, "--lambda-max", "31.6", "--phi", "16.7", "--k-min", "1e4", "--k-max", "4e4"])
    assert PER_UNIT_STIFFNESS_NOTE not in ranged.stdout and "k = 10000 N/m" in ranged.stdout


def test_check_problem_headline_shows_the_guaranteed_region():
    """``check PROBLEM.toml --kp …``, certified: the headline gives the region of initial errors
    and speeds lyapforce.analysis.attraction guarantees, as tune's does; not certified, none."""
    import dataclasses

    from lyapforce.analysis.attraction import region_of_attraction
    from lyapforce.gains.workflow import problem_bounds
    from lyapforce.spec import Workspace, load_problem

    res = run(["check", POINT, *GOOD, "-q"])
    assert res.exit_code == 0, res.output
    head = res.stdout.split("\n\n")[0]
    problem = load_problem(POINT)
    plant = problem_bounds(problem, show_progress=False).plant
    gains = Gains(kp=2000.0, kd=200.0, kf=1.0, ki=5.0)
    # no [workspace] in this file: Φ is over the default error radius
    assert problem.workspace is None
    e_max = next(f.default for f in dataclasses.fields(Workspace) if f.name == "e_max")
    roa = region_of_attraction(gains, plant, problem.environment, e_max, task=problem.task)
    line = next(s for s in head.splitlines() if s.strip().startswith("guaranteed region"))
    assert f"‖e‖ ≤ e_max = {e_max:g} m" in line
    assert f"‖e(0)‖ ≤ {roa.guaranteed_error:.6g} m at rest" in line
    assert f"‖ẋ(0)‖ ≤ {roa.guaranteed_speed:.6g} m/s" in line
    bad = run(["check", POINT, *BAD, "-q"])
    assert bad.exit_code == 1 and "guaranteed region" not in bad.stdout


def test_check_and_tune_json_scope_and_bounds_are_report_json_s():
    """check --json and tune --json give the verdict's scope as report.json does (the schema's
    scope object: group, covers_robot, bounds_proven, text), and their bounds block says whether
    the bounds are proved and names the IK branch of each extreme."""
    import jsonschema

    from lyapforce.export.report_json import SCHEMA_PATH
    from lyapforce.gains.workflow import problem_bounds
    from lyapforce.spec import load_problem

    scope_schema = json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))["properties"]["verdict"]["properties"]["scope"]
    default = str(EXAMPLES / "default.toml")
    checked = run(["check", default, "--kp", "5000", "--kd", "500", "--kf", "0", "--ki", "4.8", "--json", "-q"])
    assert checked.exit_code == 0, checked.output
    tuned = run(["tune", POINT, "--json", "-q"])
    assert tuned.exit_code == 0, tuned.output
    for doc in (json.loads(checked.stdout), json.loads(tuned.stdout)):
        jsonschema.validate(doc["scope"], scope_schema, cls=jsonschema.Draft202012Validator)
        assert set(doc["scope"]) == set(scope_schema["required"])
    doc = json.loads(checked.stdout)
    # the UR5 bounds are a sampled estimate: the theorem's scope is the robot's inertia set,
    # but the bounds it rests on are not proved, and the text says so
    assert doc["scope"]["covers_robot"] is True and doc["scope"]["bounds_proven"] is False
    assert "sampled estimate" in doc["scope"]["text"] and doc["bounds"]["proven"] is False
    result = problem_bounds(load_problem(default), show_progress=False).result
    assert doc["bounds"]["branches"] == [b.name for b in result.branches] and len(result.branches) == 4
    worst = {"lambda_min": min, "lambda_max": max, "phi": max, "sigma_min_J": min}
    for key, pick in worst.items():
        assert doc["bounds"]["extreme_branches"][key] == pick(result.branches, key=lambda b: getattr(b, key)).name
    # given bounds: proved by assumption, no branches
    point = json.loads(tuned.stdout)
    assert point["bounds"]["proven"] is True and point["scope"]["bounds_proven"] is True
    assert point["bounds"]["branches"] == [] and set(point["bounds"]["extreme_branches"].values()) == {None}


def test_tune_headline_says_which_arm_box_and_branches_its_bounds_cover():
    """The verdict's line names the arm, the box, ‖e‖ ≤ e_max and the IK branches the bounds were
    taken over (the worst case's λ_M branch), from the bounds result itself; a problem with
    bounds given in the file has no arm and no such line."""
    from lyapforce.gains.workflow import problem_bounds
    from lyapforce.spec import default_problem

    res = run(["tune", "-q"])
    assert res.exit_code == 0, res.output
    line = next(ln for ln in res.stdout.splitlines() if ln.strip().startswith("covers:"))
    result = problem_bounds(default_problem(), show_progress=False).result
    ws = result.workspace
    assert line.strip().startswith(f"covers: {result.robot} over the box x ∈ [{ws.lower[0]:g}, {ws.upper[0]:g}]")
    assert f"‖e‖ ≤ {ws.e_max:g} m" in line
    assert "IK branches " + ", ".join(b.name for b in result.branches) in line
    assert f"λ_M on {result.lambda_max_at.branch}" in line
    given = run(["tune", POINT, "-q"])
    assert given.exit_code == 0 and "covers:" not in given.stdout


def test_check_problem_headline_says_which_arm_box_and_branches_its_bounds_cover():
    """``check PROBLEM`` with a robot names what its bounds cover, as tune does; flags-only
    bounds (no arm) have no such line."""
    res = run(["check", "examples/default.toml", *GOOD, "-q"])
    assert res.exit_code == 0, res.output
    head = res.stdout.split("\n\n")[0]
    assert "covers: ur5 over the box x ∈ [0.3, 0.5]" in head and "IK branches left_up" in head
    flags = run(["check", *GOOD, "--lambda-max", "31.6", "--phi", "16.7", "-q"])
    assert flags.exit_code == 0 and "covers:" not in flags.stdout


@pytest.mark.parametrize(("kp", "why"), [(5000.0, "outside the limits (limits.kp.max = 4000 N/m)"), (3000.0, None)])
def test_repair_says_why_it_changes_gains_that_are_certified(kp, why):
    """New-user trial: repair printed 'given gains: certified' and moved k_P 6000 -> 5000 without
    naming limits.kp.max. Inside the point mass's limits (k_P <= 4000), nothing is said or changed."""
    from typer.testing import CliRunner

    from lyapforce.cli import app

    ex = str(Path(__file__).resolve().parents[1] / "examples" / "point_mass.toml")
    r = CliRunner().invoke(app, ["repair", ex, "--kp", str(kp), "--kd", "300", "--kf", "0.5", "--ki", "5",
                                 "--robustness", "1"])
    assert r.exit_code == 0, r.output
    lines = r.stdout.splitlines()
    assert lines[1] == "given gains: certified"
    if why is None:
        assert "changed although certified" not in r.stdout and "nothing changed" in r.stdout
    else:
        assert lines[2] == f"  changed although certified: {why}"
        assert "-20 %" in r.stdout


@pytest.mark.parametrize(("example", "assumed"), [("point_mass.toml", True), ("default.toml", False)])
def test_tune_and_check_say_when_e_max_is_assumed(example, assumed):
    """New-user trial: with raw bounds and no workspace, tune printed ‖e‖ ≤ e_max = 0.05 m without
    saying it is the default (the report did). With a workspace, it is the problem's: no note."""
    ex = str(Path(__file__).resolve().parents[1] / "examples" / example)
    note = "(assumed: the problem gives raw bounds, no workspace)"
    gains = ["--kp", "2000", "--kd", "150", "--kf", "0.5", "--ki", "5"] if assumed else \
        ["--kp", "5000", "--kd", "500", "--kf", "0", "--ki", "4"]  # certified on each (check prints the region then)
    for args in (["tune", ex], ["check", ex, *gains]):
        r = CliRunner().invoke(app, args)
        (line,) = [ln for ln in r.stdout.splitlines() if ln.startswith("  guaranteed region")]
        assert (note in line) is assumed, line


@pytest.mark.parametrize(("tries", "words"), [(1, "1 design tried)"), (3, "3 designs tried)")])
def test_envelope_line_counts_designs_in_words(tries: int, words: str) -> None:
    from types import SimpleNamespace

    from lyapforce.cli.tune import _requirement_lines
    from lyapforce.spec import default_problem

    approach = SimpleNamespace(status=SimpleNamespace(value="passes at every speed scanned"), speed_max=0.5,
                               peak_force=20.0, impact_speed=None, integral="in_contact")
    req = SimpleNamespace(met=True, max_force=None, approach_speed=0.2, changed_limits=(), approach=approach,
                          tries=tries)
    lines = _requirement_lines(SimpleNamespace(envelope_requirement=req, problem=default_problem()))
    assert lines[1].endswith(f"(in_contact integral; {words}"), lines[1]
    assert "design(s)" not in " ".join(lines)
