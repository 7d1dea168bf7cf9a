"""6-DOF problem files (issue 21): the keys, their validation, and bounds / check / tune on them.

A 3-DOF problem's document (and so report.json and the cache keys built from it) must not
change with the 6-DOF keys; a 6-DOF problem takes its bounds of the 6×6 B from its pose box
(:func:`lyapforce.plant.bounds.compute_pose_bounds`) and every output states the coordinates.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import pytest
from typer.testing import CliRunner

from lyapforce.cli import app
from lyapforce.errors import SpecError
from lyapforce.runtime import cache as _cache
from lyapforce.spec import (
    DEFAULT_LENGTH_SCALE,
    OperationalCoordinates,
    PoseBox,
    Workspace,
    _jsonable,
    default_problem,
    load_problem,
    problem_from_dict,
    to_dict,
)

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "ur5_6dof.toml"
SIX_WS = ("reference_orientation", "orientation_box", "length_scale")
runner = CliRunner()


def _six(**over: dict) -> dict:
    """A 6-DOF problem document (the example's), with tables updated by ``over``."""
    import tomllib

    doc = tomllib.loads(EXAMPLE.read_text(encoding="utf-8"))
    for table, values in over.items():
        doc.setdefault(table, {}).update(values)
    return doc


# ------------------------------------------------------------------ 3-DOF unchanged
def test_three_dof_document_is_the_one_without_the_six_dof_keys() -> None:
    p = default_problem()
    doc = to_dict(p)
    assert set(doc["workspace"]) == {"lower", "upper", "e_max", "branch", "method"}
    assert set(doc["task"]) == {"position", "force"}
    # dataclasses.asdict differs from to_dict exactly by the six-dof keys, all None here
    full = dataclasses.asdict(p)
    for k in SIX_WS:
        assert full["workspace"].pop(k) is None
    assert full["task"].pop("orientation") is None
    assert _jsonable(full) == doc


def test_three_dof_cache_key_unchanged() -> None:
    ws = Workspace((0.3, -0.1, 0.09), (0.5, 0.1, 0.2), 0.05, "worst", "sampled")
    literal = {"lower": [0.3, -0.1, 0.09], "upper": [0.5, 0.1, 0.2], "e_max": 0.05, "branch": "worst",
               "method": "sampled"}
    assert _cache.cache_key({"workspace": to_dict(ws)}) == _cache.cache_key({"workspace": literal})
    # and a 6-DOF workspace gets a different key (its pose box is part of what is bounded)
    ws6 = dataclasses.replace(ws, orientation_box=((-0.1, 0.1), (0.0, 0.0), (0.0, 0.0)))
    assert _cache.cache_key({"workspace": to_dict(ws6)}) != _cache.cache_key({"workspace": literal})


# ------------------------------------------------------------------ 6-DOF keys
def test_six_dof_example_loads_with_its_pose_box() -> None:
    p = load_problem(EXAMPLE)
    assert p.six_dof and p.robot is not None and p.robot.dof == 6
    box = p.pose_box()
    assert box.coordinates == OperationalCoordinates((math.pi, 0.0, 0.0), 0.1)
    assert box.orientation_lower == (-0.15, -0.15, -0.15) and box.orientation_upper == (0.15, 0.15, 0.15)
    assert p.task.orientation == (0.0, 0.0, 0.0)
    doc = to_dict(p)
    assert doc["workspace"]["orientation_box"] == [[-0.15, 0.15]] * 3
    assert doc["task"]["orientation"] == [0.0, 0.0, 0.0]


def test_six_dof_defaults_are_filled_and_stated() -> None:
    doc = _six()
    for k in SIX_WS:
        del doc["workspace"][k]
    del doc["task"]["orientation"]
    p = problem_from_dict(doc)
    ws = p.workspace
    assert ws is not None
    assert ws.reference_orientation == (0.0, 0.0, 0.0)
    assert ws.orientation_box == ((0.0, 0.0), (0.0, 0.0), (0.0, 0.0))
    assert ws.length_scale == DEFAULT_LENGTH_SCALE
    assert p.task.orientation == (0.0, 0.0, 0.0)
    assert set(to_dict(p)["workspace"]) >= set(SIX_WS)


@pytest.mark.parametrize(("over", "field", "words"), [
    ({"workspace": {"orientation_box": [[-2.5, 2.5], [-2.0, 2.0], [0.0, 0.0]]}}, "workspace.orientation_box", "|φ|"),
    ({"workspace": {"orientation_box": [[-1.0, 1.0], [0.0, 0.0]]}}, "workspace.orientation_box", "three"),
    ({"workspace": {"orientation_box": [[0.1, -0.1], [0.0, 0.0], [0.0, 0.0]]}}, "workspace.orientation_box", "swap"),
    ({"workspace": {"orientation_box": [[0.0, 0.0], [0.1, -0.1], [0.0, 0.0]]}}, "workspace.orientation_box",
     "inverted interval of φ₂: min 0.1 > max -0.1"),
    ({"workspace": {"length_scale": 0.0}}, "workspace.length_scale", ">"),
    ({"workspace": {"length_scale": -0.1}}, "workspace.length_scale", ">"),
    ({"workspace": {"reference_orientation": [math.pi, 0.0]}}, "workspace.reference_orientation", "three"),
    ({"task": {"orientation": [0.2, 0.0, 0.0]}}, "task.orientation", "outside"),
    ({"simulation": {"sample_period": 0.001}, "sensor": {"noise_std": 0.1}}, "sensor.noise_std", "noise"),
    ({"sensor": {"cutoff_hz": 100.0}}, "sensor", "sample_period"),
    ({"workspace": {"method": "proven"}}, "workspace.method", "sampled"),
    ({"design": {"max_force": 20.0}}, "design.max_force", "6-DOF"),
])
def test_six_dof_bad_input_names_the_field(over: dict, field: str, words: str) -> None:
    with pytest.raises(SpecError) as info:
        problem_from_dict(_six(**over))
    assert info.value.field == field
    assert words in info.value.message


def test_orientation_box_limit_on_both_sides_of_pi() -> None:
    # |φ| < π − 1e-3 at the box's farthest corner: just inside is accepted, just beyond refused
    inside = math.pi - 2e-3
    outside = math.pi - 0.5e-3
    ok = problem_from_dict(_six(workspace={"orientation_box": [[0.0, inside], [0.0, 0.0], [0.0, 0.0]]}))
    assert ok.pose_box().orientation_upper[0] == inside
    with pytest.raises(SpecError) as info:
        problem_from_dict(_six(workspace={"orientation_box": [[0.0, outside], [0.0, 0.0], [0.0, 0.0]]}))
    assert info.value.field == "workspace.orientation_box"
    # R₀ is any rotation vector of norm ≤ π (the |φ| < π − 1e-3 rule is for φ and φ_d)
    far = problem_from_dict(_six(workspace={"reference_orientation": [2.0, 2.0, 1.0]}))
    assert far.pose_box().coordinates.reference_orientation == (2.0, 2.0, 1.0)


@pytest.mark.parametrize(("table", "key"), [("workspace", "reference_orientation"), ("task", "orientation")])
def test_a_rotation_vector_beyond_pi_is_refused_as_likely_degrees(table: str, key: str) -> None:
    with pytest.raises(SpecError) as info:
        problem_from_dict(_six(**{table: {key: [180.0, 0.0, 0.0]}}))
    assert info.value.field == f"{table}.{key}"
    assert "rotation vector in radians, of norm ≤ π" in info.value.message
    assert "did you give degrees?" in info.value.message
    # π itself (the example's R₀, tool pointing down) and π rounded up to 3.1416 are taken
    for r0 in ([math.pi, 0.0, 0.0], [3.1416, 0.0, 0.0]):
        ok = problem_from_dict(_six(workspace={"reference_orientation": r0}))
        assert ok.pose_box().coordinates.reference_orientation == tuple(r0)


def test_tune_refuses_a_reference_orientation_in_degrees(tmp_path: Path) -> None:
    text = EXAMPLE.read_text(encoding="utf-8")
    line = next(s for s in text.splitlines() if s.startswith("reference_orientation"))
    path = tmp_path / "degrees.toml"
    path.write_text(text.replace(line, "reference_orientation = [180.0, 0.0, 0.0]"), encoding="utf-8")
    r = runner.invoke(app, ["tune", str(path)])
    assert r.exit_code == 2, r.output
    assert r.stderr.startswith("error: workspace.reference_orientation: (180, 0, 0) has norm 180, "), r.stderr
    assert "rotation vector in radians, of norm ≤ π" in r.stderr and "did you give degrees?" in r.stderr


@pytest.mark.parametrize("over", [
    {"workspace": {"orientation_box": [[-0.1, 0.1], [0.0, 0.0], [0.0, 0.0]]}},
    {"workspace": {"length_scale": 0.2}},
    {"workspace": {"reference_orientation": [math.pi, 0.0, 0.0]}},
    {"task": {"orientation": [0.0, 0.0, 0.0]}},
])
def test_six_dof_keys_refused_on_a_three_dof_problem(over: dict) -> None:
    import tomllib

    doc = tomllib.loads((ROOT / "examples" / "default.toml").read_text(encoding="utf-8"))
    for table, values in over.items():
        doc[table].update(values)
    with pytest.raises(SpecError) as info:
        problem_from_dict(doc)
    key = next(iter(next(iter(over.values()))))
    assert info.value.field.endswith(key)
    assert "dof = 6" in info.value.message


def test_validate_cli_exit_codes(tmp_path: Path) -> None:
    r = runner.invoke(app, ["validate", str(EXAMPLE)])
    assert r.exit_code == 0, r.output
    # the coordinates line every 6-DOF output carries, with the problem's own L, R₀ and φ box
    line = r.output.splitlines()[1]
    assert line.startswith("6-DOF: position and orientation, coordinates x = (p, L·φ)")
    assert "L = 0.1 m" in line and "R₀ = rotation vector (3.14159, 0, 0) rad" in line
    assert "φ ∈ (-0.15, -0.15, -0.15) .. (0.15, 0.15, 0.15) rad" in line
    scaled = tmp_path / "scaled.toml"
    scaled.write_text(EXAMPLE.read_text(encoding="utf-8").replace("length_scale = 0.1", "length_scale = 0.25"),
                      encoding="utf-8")
    r = runner.invoke(app, ["validate", str(scaled)])
    assert r.exit_code == 0 and "L = 0.25 m" in r.output
    r = runner.invoke(app, ["validate"])  # a 3-coordinate problem has no such line
    assert r.exit_code == 0 and "6-DOF" not in r.output
    bad = tmp_path / "bad.toml"
    bad.write_text(EXAMPLE.read_text(encoding="utf-8").replace("length_scale = 0.1", "length_scale = -1.0"),
                   encoding="utf-8")
    r = runner.invoke(app, ["validate", str(bad)])
    assert r.exit_code == 2
    assert "workspace.length_scale" in r.output
    assert "Traceback" not in r.output


# ------------------------------------------------------------------ the 6-D error ball
def test_pose_box_ball_overshoot_against_its_definition() -> None:
    ws = Workspace((0.3, -0.1, 0.1), (0.5, 0.1, 0.2), 0.01)
    box = PoseBox(ws, (-0.1, -0.2, -0.3), (0.1, 0.2, 0.3), OperationalCoordinates((math.pi, 0, 0), 0.1))
    # at the centre: the nearest face is φ_1's (half-width L·0.1 = 0.01 m), so the ball of
    # radius 0.01 touches it: overshoot 0 to rounding; a smaller ball is inside by the gap
    c = box.x_of((0.4, 0.0, 0.15), (0.0, 0.0, 0.0))
    assert c[3:] == (0.0, 0.0, 0.0)
    assert box.ball_overshoot(c) == pytest.approx(0.0, abs=1e-15)
    assert box.ball_overshoot(c, 0.004) == pytest.approx(-0.006, abs=1e-15)
    # an orientation offset moves it out along L·φ_1 only: both sides of the face
    assert box.ball_overshoot(box.x_of((0.4, 0.0, 0.15), (0.05, 0.0, 0.0)), 0.004) == pytest.approx(-0.001, abs=1e-15)
    assert box.ball_overshoot(box.x_of((0.4, 0.0, 0.15), (0.08, 0.0, 0.0)), 0.004) == pytest.approx(0.002, abs=1e-15)


# ------------------------------------------------------------------ bounds / check / tune
@pytest.fixture(scope="module")
def example_bounds():  # noqa: ANN201
    # compute_pose_bounds over the example's pose box, as plant_bounds_for runs it (and keeps it
    # for the commands below, in this process)
    from lyapforce.plant.bounds import plant_bounds_for

    return plant_bounds_for(load_problem(EXAMPLE), show_progress=False)


@pytest.mark.slow  # bounds of the 6×6 B over the pose box (about 15 s of CPU) or a 5 s run
def test_problem_bounds_are_the_pose_bounds(example_bounds) -> None:  # noqa: ANN001
    from lyapforce.gains.workflow import problem_bounds
    from lyapforce.plant.bounds import compute_pose_bounds
    from lyapforce.plant.operational import load_arm6

    p = load_problem(EXAMPLE)
    assert p.robot is not None
    box = p.pose_box()
    direct = compute_pose_bounds(load_arm6(p.robot, box.coordinates), box, show_progress=False)
    assert (direct.lambda_min, direct.lambda_max, direct.phi) == (
        example_bounds.lambda_min, example_bounds.lambda_max, example_bounds.phi)
    pb = problem_bounds(p, show_progress=False)
    assert pb.result.coordinates == example_bounds.coordinates
    assert (pb.plant.lambda_min, pb.plant.lambda_max, pb.plant.phi) == (
        example_bounds.lambda_min, example_bounds.lambda_max, example_bounds.phi)
    assert len(pb.result.branches) == 8
    assert all(len(b.lambda_max_at.x) == 6 for b in pb.result.branches)
    assert not any("workspace.method = \"proven\"" in n for n in pb.result.notes)


@pytest.mark.slow  # bounds of the 6×6 B over the pose box (about 15 s of CPU) or a 5 s run
def test_bounds_cli_on_the_problem_file(example_bounds) -> None:  # noqa: ANN001
    r = runner.invoke(app, ["bounds", str(EXAMPLE), "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    for k in ("lambda_min", "lambda_max", "phi", "sigma_min_J", "branches", "coordinates"):
        assert k in doc
    assert doc["coordinates"]["length_scale"] == 0.1
    assert doc["coordinates"]["reference_orientation"] == [math.pi, 0.0, 0.0]
    assert doc["coordinates"]["orientation_box"]["lower"] == [-0.15] * 3
    assert doc["lambda_max"] == pytest.approx(example_bounds.lambda_max, rel=1e-12)
    # a flag replaces the problem's own value
    r = runner.invoke(app, ["bounds", str(EXAMPLE), "--length-scale", "-1"])
    assert r.exit_code == 2 and "--length-scale" in r.output


@pytest.mark.slow  # bounds of the 6×6 B over the pose box (about 15 s of CPU) or a 5 s run
def test_check_cli_states_the_coordinates_and_the_rotational_stiffness(example_bounds) -> None:  # noqa: ANN001
    from lyapforce.analysis.conditions import check
    from lyapforce.spec import Gains

    gains = ["--kp", "5000", "--kd", "500", "--kf", "0", "--ki", "4"]
    r = runner.invoke(app, ["check", str(EXAMPLE), *gains])
    assert r.exit_code == 0, r.output
    assert "6-DOF: position and orientation, coordinates x = (p, L·φ)" in r.output
    assert "L = 0.1 m, R₀ = rotation vector (3.14159, 0, 0) rad" in r.output
    assert "k_P·L² = 50 N·m/rad" in r.output  # 5000 N/m × (0.1 m)²
    assert "λ_min(Q₃₈ ⊗ I₆)" in r.output  # the −V̇ bound at m = 6
    assert "at m = 6 each (ẋ, e) block below is ⊗ I₆, 12×12" in r.output
    # the certificate's row says I₆ as the margin does; the verdict is printed once
    lines = r.output.splitlines()
    assert any(ln.startswith("  Q₃₈ ⊗ I₆ ") for ln in lines) and "⊗ I₃ " not in r.output
    assert sum(ln.startswith("verdict:") for ln in lines) == 1
    r = runner.invoke(app, ["check", str(EXAMPLE), *gains, "--json"])
    doc = json.loads(r.stdout)
    assert doc["six_dof"]["rotational_stiffness"] == pytest.approx(5000 * 0.1 ** 2, rel=1e-15)
    assert doc["bounds"]["coordinates"]["length_scale"] == 0.1
    # the verdict is that of the conditions (41)-(43) at the pose bounds (proven at m = 6
    # by lyapforce.derivation.general), computed independently here
    env = load_problem(EXAMPLE).environment
    ref = check(Gains(5000, 500, 0, 4), example_bounds.to_plant_bounds(),
                stiffness=(env.stiffness_min, env.stiffness_max))
    assert doc["certified"] is bool(ref.certified) is True
    # k_I beyond the window of (42) at the same bounds: not certified, exit 1
    r = runner.invoke(app, ["check", str(EXAMPLE), "--kp", "5000", "--kd", "500", "--kf", "0", "--ki", "50"])
    ref = check(Gains(5000, 500, 0, 50), example_bounds.to_plant_bounds(),
                stiffness=(env.stiffness_min, env.stiffness_max))
    assert r.exit_code == (0 if ref.certified else 1)


@pytest.mark.slow  # bounds of the 6×6 B over the pose box (about 15 s of CPU) or a 5 s run
def test_tune_cli_on_the_six_dof_problem(example_bounds) -> None:  # noqa: ANN001
    from lyapforce.analysis.conditions import check
    from lyapforce.spec import Gains

    r = runner.invoke(app, ["tune", str(EXAMPLE), "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["certified"] is True
    g = doc["gains"]
    assert doc["six_dof"]["rotational_stiffness"] == pytest.approx(g["kp"] * 0.1 ** 2, rel=1e-12)
    assert doc["bounds"]["lambda_max"] == pytest.approx(example_bounds.lambda_max, rel=1e-12)
    env = load_problem(EXAMPLE).environment
    ref = check(Gains(g["kp"], g["kd"], g["kf"], g["ki"]), example_bounds.to_plant_bounds(),
                stiffness=(env.stiffness_min, env.stiffness_max))
    assert ref.certified
    r = runner.invoke(app, ["tune", str(EXAMPLE)])
    assert r.exit_code == 0, r.output
    assert "6-DOF: position and orientation, coordinates x = (p, L·φ)" in r.output
    assert "N·m/rad" in r.output


@pytest.mark.parametrize("args", [
    ["simulate", str(EXAMPLE), "--scenario", "setpoint"],
    ["simulate", str(EXAMPLE), "--noise", "0.1"],
    ["campaign", str(EXAMPLE), "--runs", "1", "--scenario", "unplanned"],
])
def test_flags_not_offered_in_6dof_refuse_before_any_work(args: list[str], tmp_path: Path,
                                                             monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    import time

    t0 = time.perf_counter()
    r = runner.invoke(app, args)
    assert r.exit_code == 2, r.output
    assert "not offered for a 6-DOF problem" in r.output or "a 6-DOF campaign runs the contact" in r.output
    assert args[-2] in r.output  # the flag is named
    assert "Traceback" not in r.output
    assert time.perf_counter() - t0 < 5.0  # refused before bounds or tuning


def test_three_coordinate_simulation_refuses_a_six_dof_problem() -> None:
    from lyapforce.simulation.simulate import simulate
    from lyapforce.spec import Gains

    with pytest.raises(SpecError) as info:
        simulate(load_problem(EXAMPLE), Gains(5000, 500, 0, 4))
    assert info.value.field == "robot.dof"


@pytest.mark.slow  # bounds of the 6×6 B over the pose box (about 15 s of CPU) or a 5 s run
def test_repair_states_the_coordinates(example_bounds) -> None:  # noqa: ANN001
    r = runner.invoke(app, ["repair", str(EXAMPLE), "--kp", "5000", "--kd", "500", "--kf", "0", "--ki", "60", "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["bounds"]["coordinates"]["length_scale"] == 0.1
    assert doc["bounds"]["lambda_max"] == pytest.approx(example_bounds.lambda_max, rel=1e-12)
    kp = doc["gains"]["kp"]
    assert f"k_P·L² = {kp * 0.01:.6g} N·m/rad" in doc["coordinates_text"]


@pytest.mark.slow  # bounds of the 6×6 B over the pose box (about 15 s of CPU) or a 5 s run
def test_error_ball_leaving_the_pose_box_through_the_orientation_is_noted(example_bounds) -> None:  # noqa: ANN001
    """φ_d = 0.1 rad: the 6-D ball of radius e_max = 0.01 m around L·φ_d = 0.01 m reaches
    0.02 m, the box's face is at L·0.15 = 0.015 m: out by 5 mm; at φ_d = 0.04 it is inside."""
    from lyapforce.errors import BoundsCoverageWarning
    from lyapforce.gains.workflow import problem_bounds

    out = problem_from_dict(_six(task={"orientation": [0.1, 0.0, 0.0]}))
    with pytest.warns(BoundsCoverageWarning) as rec:
        pb = problem_bounds(out, show_progress=False)
    assert any("6-D error ball" in str(w.message) and "5 mm" in str(w.message) for w in rec)
    assert any("6-D error ball" in n for n in pb.result.notes)
    inside = problem_from_dict(_six(task={"orientation": [0.04, 0.0, 0.0]}))
    pb = problem_bounds(inside, show_progress=False)
    assert not any("error ball" in n for n in pb.result.notes)


def test_check_without_gains_is_refused_before_the_bounds(monkeypatch: pytest.MonkeyPatch) -> None:
    import lyapforce.cli.check as check_cli

    def no_bounds(*a, **k):  # noqa: ANN002, ANN003, ANN202 - the work that must not start
        raise AssertionError("the bounds were computed before the missing gains were refused")

    monkeypatch.setattr(check_cli, "problem_bounds", no_bounds)
    r = runner.invoke(app, ["check", str(EXAMPLE)])
    assert r.exit_code == 2, r.output
    assert "--kp" in r.output and "[gains]" in r.output
    assert "Traceback" not in r.output
