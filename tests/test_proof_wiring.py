"""Proven bounds wired into the CLI, the problem file, the workflow, the job and the report.

``bounds --proof`` must return proven values that enclose a sampled estimate computed
independently (a separate ``bounds --json`` run on the same box and branch), a budget run out
must say so with the best proven bounds and a distinct exit code, and a problem asking for
``workspace.method = "proven"`` must carry the kind "proven" into every verdict and document.
The boxes are small (edge 4 mm on the UR5, about 3 s a branch) so that the tests stay fast.
"""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from lyapforce import errors
from lyapforce.cli import app
from lyapforce.cli.bounds import EXIT_PROOF_INCOMPLETE
from lyapforce.errors import ProofBudgetError, SpecError
from lyapforce.plant import proof
from lyapforce.plant.robots import example_robot_data_dir
from lyapforce.spec import BOUNDS_METHODS, Workspace, problem_from_dict, problem_json_schema
from lyapforce.status import BoundsKind, theorem_scope

runner = CliRunner()

#: A 4 mm UR5 box round x = (0.4, 0, 0.15), and an error radius whose ball fits inside it.
SMALL_BOX = "0.398:0.402,-0.002:0.002,0.148:0.152"
SMALL_E_MAX = "0.001"
BRANCH = "right_down"


def _run(*args: str) -> tuple[int, str, str]:
    res = runner.invoke(app, ["bounds", *args])
    return res.exit_code, res.stdout, res.stderr


def _encloses(p: dict, s: dict) -> None:
    """Proven bounds ``p`` bracket the sampled ``s`` (lower bounds below, upper bounds above)."""
    assert p["lambda_min"] <= s["lambda_min"]
    assert p["lambda_max"] >= s["lambda_max"]
    assert p["phi"] >= s["phi"]
    assert 0 < p["sigma_min_J"] <= s["sigma_min_J"]


@pytest.fixture(scope="module")
def proved() -> dict:
    code, out, err = _run("--robot", "ur5", "--workspace", SMALL_BOX, "--e-max", SMALL_E_MAX,
                          "--branch", BRANCH, "--proof", "--x-inf", "0.4,0,0.15", "--json")
    assert code == 0, err
    return json.loads(out)


def test_cli_proof_json_is_proven_and_encloses_an_independent_sampled_run(proved: dict) -> None:
    d = proved
    assert d["kind"] == "proven" and d["complete"] is True and d["branch"] == BRANCH
    # The proof's own sampled values, beside the proven ones.
    _encloses(d, {k: d["sampled_" + k] for k in ("lambda_min", "lambda_max", "phi", "sigma_min_J")})
    # A separate sampled search (more points, another seed) on the same box and branch.
    code, out, err = _run("--robot", "ur5", "--workspace", SMALL_BOX, "--e-max", SMALL_E_MAX,
                          "--branch", BRANCH, "--samples", "256", "--seed", "7", "--json")
    assert code == 0, err
    _encloses(d, json.loads(out))
    for k in ("lambda_min", "lambda_max", "phi", "sigma_min_J"):
        assert 0 <= d["gap_" + k] <= d["tol"] == pytest.approx(proof.DEFAULT_TOL)
    assert d["boxes"] >= 1 and d["seconds"] > 0
    assert d["error_ball_inside"] is True and d["x_inf"] == [0.4, 0.0, 0.15]


def test_cli_proof_text_says_proven_and_checks_the_error_ball() -> None:
    code, out, err = _run("--robot", "ur5", "--workspace", SMALL_BOX, "--e-max", SMALL_E_MAX,
                          "--branch", BRANCH, "--proof", "--tol", "0.2")
    assert code == 0, err
    assert out.startswith("proven bounds for ur5, branch right_down")
    assert "tolerance 20 %" in out and "error ball   not checked" in out
    # the symbols the rest of the CLI and the report use, not identifiers
    assert all(sym in out for sym in ("λ_m", "λ_M", "Φ", "σ_min(J)")), out
    assert not any(name in out for name in ("lambda_max", "lambda_min", "sigma_min_J", "x_inf")), out
    assert err.startswith("proving bounds for ur5 over the box (budget 120 s")  # no blank terminal


def test_cli_proof_budget_exhausted_reports_partial_bounds_and_exit_code() -> None:
    # The small box is proved within 5 % on its first box, and a time budget is at the mercy of
    # the machine's load: a tight tolerance and a box budget run out deterministically.
    args = ("--robot", "ur5", "--workspace", SMALL_BOX, "--e-max", SMALL_E_MAX, "--branch", BRANCH,
            "--proof", "--max-boxes", "3", "--tol", "0.001")
    code, out, err = _run(*args)
    assert code == EXIT_PROOF_INCOMPLETE == 3
    assert "Best proven so far on branch right_down" in err and "λ_M ≤" in err
    assert "lambda_max" not in err and "max_boxes" not in err and "--time-limit" in err
    assert "--time-limit" in err and "Traceback" not in err and out == ""
    code, out, err = _run(*args, "--json")
    assert code == EXIT_PROOF_INCOMPLETE
    part = json.loads(out)
    assert part["complete"] is False and "Best proven so far" in part["error"]
    assert max(part["gap_" + k] for k in ("lambda_max", "phi")) > part["tol"]  # not within the target
    # The partial values are still valid proven bounds: they bracket the sampled estimate.
    _encloses(part, {k: part["sampled_" + k] for k in ("lambda_min", "lambda_max", "phi", "sigma_min_J")})


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--x-inf", "0.4,0,0.1515"], "--x-inf: the error ball"),  # the ball leaves the box at the top
        (["--x-inf", "0.4,0"], "three coordinates"),
        (["--tol", "0"], "--tol: "),
        (["--safety-factor", "1.5"], "proven bounds need none"),
    ],
    ids=["ball-outside", "x-inf-short", "tol-zero", "safety-factor"],
)
def test_cli_proof_bad_input_exits_2(args: list[str], match: str) -> None:
    code, _, err = _run("--robot", "ur5", "--workspace", SMALL_BOX, "--e-max", SMALL_E_MAX,
                        "--branch", BRANCH, "--proof", *args)
    assert code == 2 and match in err and "Traceback" not in err


def test_proof_flags_without_proof_are_refused() -> None:
    code, _, err = _run("--robot", "point", "--max-boxes", "10")
    assert code == 2 and "--max-boxes only applies to --proof" in err


def test_help_quotes_the_proof_defaults() -> None:
    res = runner.invoke(app, ["bounds", "--help"], env={"COLUMNS": "300"})
    text = " ".join(res.stdout.split())
    assert f"default {proof.DEFAULT_TOL:g}" in text
    assert f"default {proof.DEFAULT_TIME_LIMIT:g}" in text
    assert f"default {proof.DEFAULT_MAX_BOXES:d}" in text


def test_urdf_without_workspace_is_refused() -> None:
    urdf = example_robot_data_dir() / "ur_description" / "urdf" / "ur10_robot.urdf"
    code, out, err = _run("--urdf", str(urdf), "--frame", "tool0",
                          "--lock", "wrist_1_joint,wrist_2_joint,wrist_3_joint", "--json")
    assert code == 2 and "--urdf needs --workspace" in err and "Traceback" not in err
    doc = json.loads(out)  # with --json, the error document on stdout too (its field: the flag to give)
    assert doc["exit_code"] == 2 and doc["error"]["field"] == "--workspace"
    assert doc["error"]["message"].startswith("--urdf needs --workspace")


def test_point_model_proof_reproduces_its_closed_forms_from_outside() -> None:
    from lyapforce.plant.robots import PointRobot

    code, out, err = _run("--robot", "point", "--proof", "--json")
    assert code == 0, err
    d = json.loads(out)
    ws = Workspace(tuple(d["workspace"]["lower"]), tuple(d["workspace"]["upper"]), e_max=d["e_max"])
    lm, lM, phi = PointRobot().exact_bounds(ws)
    assert d["kind"] == "proven"
    assert d["lambda_min"] <= lm and d["lambda_max"] >= lM and d["phi"] >= phi
    assert d["lambda_max"] == pytest.approx(lM, rel=d["tol"]) and d["phi"] == pytest.approx(phi, rel=d["tol"])
    code, out, _ = _run("--robot", "point", "--proof", "--quiet")
    assert "m/rad" not in out and "σ_min(J)     >= 1 m/m" in out  # J = I: dimensionless


# --------------------------------------------------------------------------- problem file
_POINT_DOC = {
    "name": "point-proven",
    "robot": {"name": "point"},
    "workspace": {"lower": [0.3, -0.15, 0.05], "upper": [0.5, 0.15, 0.25], "e_max": 0.05, "method": "proven"},
    "environment": {"normal": [0.0, 0.0, -1.0], "point": [0.4, 0.0, 0.15], "stiffness": 1.0e4,
                    "stiffness_min": 5.0e3, "stiffness_max": 5.0e4},
    "task": {"position": [0.4, 0.0, 0.13], "force": 10.0},
}


def test_workspace_method_is_validated_strictly() -> None:
    assert Workspace().method == "sampled" and BOUNDS_METHODS == ("sampled", "proven")
    assert problem_from_dict(_POINT_DOC).workspace.method == "proven"
    bad = {**_POINT_DOC, "workspace": {**_POINT_DOC["workspace"], "method": "exact"}}
    with pytest.raises(SpecError, match="unknown bounds method 'exact'") as info:
        problem_from_dict(bad)
    assert info.value.field == "workspace.method"
    with pytest.raises(SpecError, match="must be text|text") as info:
        problem_from_dict({**_POINT_DOC, "workspace": {**_POINT_DOC["workspace"], "method": True}})
    assert info.value.field == "workspace.method"
    with pytest.raises(SpecError, match=r"belongs to \[workspace\]") as info:
        problem_from_dict({**_POINT_DOC, "bounds": {"lambda_max": 5.0, "phi": 1.0, "method": "proven"}})
    assert info.value.field == "bounds.method"
    entry = problem_json_schema()["properties"]["workspace"]["properties"]["method"]
    assert entry["enum"] == ["sampled", "proven"] and entry["default"] == "sampled"
    assert "proven" in entry["description"]


def test_error_ball_leaving_the_box_is_refused_for_proven_bounds() -> None:
    from lyapforce.gains.workflow import problem_bounds

    # Equilibrium z = 0.15 - f/k and e_max = 0.05: the box's floor at 0.12 cuts the ball.
    ws = {**_POINT_DOC["workspace"], "lower": [0.3, -0.15, 0.12]}
    with pytest.raises(SpecError, match="error ball") as info:
        problem_bounds(problem_from_dict({**_POINT_DOC, "workspace": ws}))
    assert info.value.field == "workspace"


@pytest.fixture(scope="module")
def proven_job():
    from lyapforce.job import run_job

    return run_job(problem_from_dict(_POINT_DOC), show_progress=False, quick=True)


def test_problem_asking_for_proven_bounds_designs_on_them(proven_job) -> None:
    from lyapforce.export.report_json import job_document
    from lyapforce.report.wording import summary_groups, verdict_text

    d = proven_job.design
    assert d.bounds.kind is BoundsKind.PROVEN and d.bounds.proof is not None
    p = d.bounds.proof
    assert (d.plant.lambda_min, d.plant.lambda_max, d.plant.phi) == (p.lambda_min, p.lambda_max, p.phi)
    assert p.error_ball_inside is True and d.certified
    assert d.plant.source.startswith("proven")
    assert "proven" in theorem_scope(d.bounds.kind).describe()
    doc = job_document(proven_job)
    assert doc["bounds"]["kind"] == "proven"
    theorem = {r["label"]: r["value"] for r in summary_groups(proven_job)[0]["rows"]}
    assert "bounds proven over the workspace box" in theorem["assumptions"]
    assert theorem["plant bounds λ_M, Φ (kg)"].endswith("(proven)")
    assert "(proven)" in verdict_text(proven_job)
    assert not any("sampled estimate" in str(v) for v in theorem.values())


def test_proven_kind_says_what_it_covers() -> None:
    text = BoundsKind.PROVEN.describe()
    assert BoundsKind.PROVEN == "proven" and BoundsKind.PROVEN.proved
    assert "every point x of the workspace box" in text and "a continuous IK solution over the box" in text
    # reachability is proved by proof.py (its module docstring), no longer checked on a grid
    assert "reachable on the branch is proved" in text and "grid" not in text
    for kind in BoundsKind:
        assert kind.scope_phrase and kind.assumption  # every kind has its wording


def test_proof_errors_live_in_errors_and_stay_importable_from_proof() -> None:
    for name in ("ProofError", "ProofBudgetError", "ProofCoverageError", "ProofSingularError"):
        assert getattr(proof, name) is getattr(errors, name)
        assert issubclass(getattr(errors, name), errors.LyapforceError)
    assert issubclass(ProofBudgetError, RuntimeError)
    import lyapforce

    assert lyapforce.proven_bounds is proof.proven_bounds and lyapforce.ProvenBounds is proof.ProvenBounds


@pytest.mark.slow
def test_cli_proof_worst_case_lists_every_branch() -> None:
    """``--branch worst`` (the default): the top level is the worst case over the branches listed."""
    code, out, err = _run("--robot", "ur5", "--workspace", SMALL_BOX, "--e-max", SMALL_E_MAX, "--proof", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["kind"] == "proven" and d["branch"] == "worst"
    parts = d["branches"]
    assert sorted(b["branch"] for b in parts) == sorted(("left_up", "left_down", "right_up", "right_down"))
    assert d["lambda_min"] == min(b["lambda_min"] for b in parts)
    assert d["lambda_max"] == max(b["lambda_max"] for b in parts)
    assert d["phi"] == max(b["phi"] for b in parts)
    for b in parts:
        _encloses(b, {k: b["sampled_" + k] for k in ("lambda_min", "lambda_max", "phi", "sigma_min_J")})


# --------------------------------------------------------------------------- the UR5 example
def test_ur5_proven_example_job_and_report_say_proven(monkeypatch: pytest.MonkeyPatch) -> None:
    """examples/ur5_proven.toml: the UR5 problem whose error ball fits its box, bounds proven;
    the report's summary and report.json say "proven" (never "sampled estimate")."""
    import dataclasses
    from pathlib import Path

    import lyapforce.job as job_module
    from lyapforce.export.report_json import job_document
    from lyapforce.job import run_job
    from lyapforce.report.wording import summary_groups, verdict_text
    from lyapforce.spec import load_problem

    problem = load_problem(Path(__file__).resolve().parents[1] / "examples" / "ur5_proven.toml")
    assert problem.robot.name == "ur5" and problem.workspace.method == "proven"
    # the job's quick settings cut further (as in test_workflow): the bounds are what is tested
    monkeypatch.setattr(job_module, "QUICK", dataclasses.replace(
        job_module.QUICK, duration=0.05, campaign_runs=1, region_points=5, trace_points=20))
    job = run_job(problem, show_progress=False, quick=True)
    d = job.design
    assert d.bounds.kind is BoundsKind.PROVEN and d.bounds.proof is not None
    p = d.bounds.proof
    assert p.kind == "proven" and p.within_tol and p.error_ball_inside is True
    assert p.branch == problem.workspace.branch and p.sigma_min_J > 0
    assert (d.plant.lambda_min, d.plant.lambda_max, d.plant.phi) == (p.lambda_min, p.lambda_max, p.phi)
    # the proven values bracket the sampled estimate the proof ran beside
    assert p.lambda_min <= p.sampled_lambda_min and p.lambda_max >= p.sampled_lambda_max
    assert p.phi >= p.sampled_phi
    theorem = {r["label"]: r["value"] for r in summary_groups(job)[0]["rows"]}
    assert theorem["plant bounds λ_M, Φ (kg)"].endswith("(proven)")
    assert "bounds proven over the workspace box" in theorem["assumptions"]
    assert not any("sampled estimate" in str(v) for v in theorem.values())
    assert "(proven)" in verdict_text(job)
    doc = json.loads(json.dumps(job_document(job)))  # what report.json holds
    assert doc["bounds"]["kind"] == "proven"


def test_the_worst_case_proof_uses_the_callers_estimate_instead_of_sampling_again(monkeypatch):
    """proven_bounds(branch="worst", sampled=s) ignored s and ran the sampled search a second
    time (1.4 s on the default box). It now uses s when s is the worst case over the same box at
    the same e_max (the same bounds as sampling itself), and samples when it is not."""
    import dataclasses

    from lyapforce.plant.bounds import compute_bounds
    from lyapforce.plant.robots import ur5

    robot = ur5()
    c = (0.4, 0.0, 0.145)
    ws = Workspace(lower=tuple(v - 0.01 for v in c), upper=tuple(v + 0.01 for v in c), e_max=0.005, branch="worst")
    s = compute_bounds(robot, ws, show_progress=False)
    calls = []
    real = proof.compute_bounds
    monkeypatch.setattr(proof, "compute_bounds", lambda *a, **k: calls.append(a[1]) or real(*a, **k))
    reused = proof.proven_bounds(robot, ws, sampled=s)
    assert calls == []
    fresh = proof.proven_bounds(robot, ws)  # samples once itself: the same search, the same bounds
    assert len(calls) == 1
    for key in ("lambda_min", "lambda_max", "phi", "sigma_min_J", "boxes"):
        assert getattr(reused, key) == getattr(fresh, key), key
    other = compute_bounds(robot, dataclasses.replace(ws, e_max=0.004), show_progress=False)
    proof.proven_bounds(robot, ws, sampled=other)  # another e_max: not the same estimate
    assert len(calls) == 2
