"""lyapforce.runtime.cache: the disk cache of the sampled bounds search."""

from __future__ import annotations

import json
import os
from dataclasses import replace
from pathlib import Path

import pytest

import lyapforce.plant.bounds as bounds_mod
from lyapforce.errors import CacheWarning
from lyapforce.plant.bounds import BoundsResult, compute_bounds
from lyapforce.plant.robots import PointRobot, load_robot, ur5
from lyapforce.runtime import cache as _cache
from lyapforce.spec import RobotSpec, Workspace, default_problem, to_dict

BOX = replace(default_problem().workspace, lower=(0.38, -0.02, 0.12), upper=(0.42, 0.02, 0.14))


@pytest.fixture
def cache(disk_cache: Path) -> Path:
    return disk_cache


def _entries(cache: Path) -> list[Path]:
    return sorted((cache / "bounds").glob("*.json")) if (cache / "bounds").exists() else []


def _no_search(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
    raise AssertionError("the search ran although the result was cached")


def test_a_second_call_reads_the_same_result_back(cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    first = compute_bounds(ur5(), BOX, samples=8)
    assert len(_entries(cache)) == 1
    monkeypatch.setattr(bounds_mod, "_compute_bounds", _no_search)
    again = compute_bounds(ur5(), BOX, samples=8)
    assert again == first  # every field, floats bit for bit (JSON keeps repr precision)
    assert isinstance(again.branches, tuple) and again.branches[0].lambda_max_at.q == first.branches[0].lambda_max_at.q


def test_settings_box_and_model_are_in_the_key(cache: Path) -> None:
    robot = ur5()
    compute_bounds(robot, BOX, samples=8)
    compute_bounds(robot, BOX, samples=9)
    compute_bounds(robot, replace(BOX, e_max=0.04), samples=8)
    compute_bounds(robot, BOX, samples=8, safety_factor=1.1)
    compute_bounds(robot.with_payload(0.5), BOX, samples=8)
    assert len(_entries(cache)) == 5
    assert robot.fingerprint() != robot.with_payload(0.5).fingerprint()
    assert robot.fingerprint() == ur5().fingerprint()


def test_an_edited_urdf_is_a_new_model(tmp_path: Path) -> None:
    from lyapforce.plant.robots import example_robot_data_dir

    src = example_robot_data_dir() / "ur_description" / "urdf" / "ur5_robot.urdf"
    text = src.read_text()
    spec = dict(name="urdf", frame="tool0", lock=("wrist_1_joint", "wrist_2_joint", "wrist_3_joint"))
    a = tmp_path / "a.urdf"
    a.write_text(text)
    b = tmp_path / "b.urdf"
    marker = '<mass value="8.393"/>'
    assert marker in text
    b.write_text(text.replace(marker, '<mass value="8.4"/>', 1))
    fa = load_robot(RobotSpec(urdf=str(a), **spec)).fingerprint()
    fb = load_robot(RobotSpec(urdf=str(b), **spec)).fingerprint()
    assert fa != fb
    assert fa == load_robot(RobotSpec(urdf=str(a), **spec)).fingerprint()


@pytest.mark.parametrize("damage", ["truncated", "not json", "other key", "wrong type", "missing field"])
def test_a_damaged_entry_is_a_miss_and_is_rewritten(cache: Path, damage: str) -> None:
    good = compute_bounds(ur5(), BOX, samples=8)
    (path,) = _entries(cache)
    entry = json.loads(path.read_text())
    if damage == "truncated":
        path.write_text(path.read_text()[: len(path.read_text()) // 2])
    elif damage == "not json":
        path.write_bytes(b"\xff\xfe\x00")
    elif damage == "other key":
        entry["key"] = "0" * 64
        path.write_text(json.dumps(entry))
    elif damage == "wrong type":
        entry["value"]["lambda_max"] = "40"
        path.write_text(json.dumps(entry))
    else:
        del entry["value"]["phi"]
        path.write_text(json.dumps(entry))
    assert compute_bounds(ur5(), BOX, samples=8) == good
    assert _cache.from_dict(BoundsResult, _cache.load("bounds", path.stem)) == good  # rewritten whole


def test_off_writes_nothing_and_an_unwritable_folder_is_skipped(cache: Path, monkeypatch: pytest.MonkeyPatch,
                                                               tmp_path: Path) -> None:
    monkeypatch.setenv(_cache.ENV_SWITCH, "off")
    compute_bounds(ur5(), BOX, samples=8)
    assert not cache.exists()
    monkeypatch.setenv(_cache.ENV_SWITCH, "on")
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv(_cache.ENV_DIR, str(blocker))  # the cache folder cannot be made
    monkeypatch.setattr(_cache, "_WARNED", set())
    with pytest.warns(CacheWarning, match="is a file, not a folder: nothing is cached") as caught:
        assert compute_bounds(ur5(), BOX, samples=8).lambda_max > 0
        assert compute_bounds(ur5(), BOX, samples=8).lambda_max > 0
    assert len([w for w in caught if w.category is CacheWarning]) == 1  # said once per process
    assert blocker.read_text() == "not a folder"


def test_a_cache_folder_that_is_a_file_is_one_warning_line(tmp_path: Path) -> None:
    import subprocess
    import sys

    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    env = {**os.environ, _cache.ENV_DIR: str(blocker), _cache.ENV_SWITCH: "on"}
    r = subprocess.run([sys.executable, "-m", "lyapforce", "bounds", "--json"], capture_output=True, text=True,
                       env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    lines = [line for line in r.stderr.splitlines() if "LYAPFORCE_CACHE_DIR" in line]
    assert lines == [f"warning: LYAPFORCE_CACHE_DIR = {str(blocker)!r} is a file, not a folder: nothing is cached "
                     "(point LYAPFORCE_CACHE_DIR at a folder, or set LYAPFORCE_CACHE=off to say so)."]
    assert json.loads(r.stdout)["warnings"] == [lines[0].removeprefix("warning: ")]


def test_errors_and_the_point_model_are_not_cached(cache: Path) -> None:
    from lyapforce.errors import UnreachableWorkspaceError

    far = Workspace((1.5, -0.1, 0.1), (1.6, 0.1, 0.2), e_max=0.01)
    for _ in range(2):
        with pytest.raises(UnreachableWorkspaceError):
            compute_bounds(ur5(), far, samples=4)
    compute_bounds(PointRobot(), BOX, samples=4)
    assert _entries(cache) == []


def test_from_dict_is_strict() -> None:
    res = compute_bounds(PointRobot(), BOX, samples=4)
    data = to_dict(res)
    assert _cache.from_dict(BoundsResult, json.loads(json.dumps(data))) == res
    for field, value in (("lambda_max", True), ("samples", 4.0), ("kind", "made up"), ("branches", {}),
                         ("refined", 1)):
        bad = {**data, field: value}
        with pytest.raises(ValueError):
            _cache.from_dict(BoundsResult, bad)
    with pytest.raises(ValueError):
        _cache.from_dict(BoundsResult, {**data, "extra": 1})
    assert os.environ.get(_cache.ENV_SWITCH) == "off"  # the suite's default (conftest)


# -- the 6-DOF search (compute_pose_bounds): the same cache, its own kind "pose-bounds"

def _pose_box(phi: float = 0.05, length: float = 0.1):  # noqa: ANN202
    from lyapforce.spec import OperationalCoordinates, PoseBox

    down = OperationalCoordinates((3.141592653589793, 0.0, 0.0), length)
    ws = Workspace((0.38, -0.02, 0.14), (0.42, 0.02, 0.17), e_max=0.01, branch="worst")
    return PoseBox(ws, (-phi, -phi, -phi), (phi, phi, phi), down)


def _pose_entries(cache: Path) -> list[Path]:
    return sorted((cache / "pose-bounds").glob("*.json")) if (cache / "pose-bounds").exists() else []


def test_the_6dof_search_is_read_back_the_same(cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from lyapforce.plant.bounds import compute_pose_bounds
    from lyapforce.plant.operational import ur5_arm6

    box = _pose_box()
    first = compute_pose_bounds(ur5_arm6(coordinates=box.coordinates), box, samples=4, refine=False, show_progress=False)
    assert len(_pose_entries(cache)) == 1
    monkeypatch.setattr(bounds_mod, "_compute_pose_bounds", _no_search)
    again = compute_pose_bounds(ur5_arm6(coordinates=box.coordinates), box, samples=4, refine=False, show_progress=False)
    assert again == first  # every field, the coordinates document rebuilt from the arm and the box
    assert to_dict(again) == to_dict(first)
    assert again.coordinates is not None and again.coordinates == first.coordinates


def test_the_6dof_key_has_the_orientation_box_and_the_length_scale(cache: Path) -> None:
    from lyapforce.plant.bounds import compute_pose_bounds
    from lyapforce.plant.operational import ur5_arm6

    for box in (_pose_box(), _pose_box(phi=0.04), _pose_box(length=0.2)):
        compute_pose_bounds(ur5_arm6(coordinates=box.coordinates), box, samples=4, refine=False, show_progress=False)
    compute_pose_bounds(ur5_arm6(coordinates=_pose_box().coordinates), _pose_box(), samples=5, refine=False,
                        show_progress=False)
    assert len(_pose_entries(cache)) == 4
    down = _pose_box().coordinates
    assert ur5_arm6(coordinates=down).fingerprint() == ur5_arm6(coordinates=down).fingerprint()
    assert ur5_arm6(coordinates=down).fingerprint() != ur5_arm6(coordinates=_pose_box(length=0.2).coordinates).fingerprint()


def test_a_damaged_6dof_entry_is_a_miss(cache: Path) -> None:
    from lyapforce.plant.bounds import compute_pose_bounds
    from lyapforce.plant.operational import ur5_arm6

    box = _pose_box()
    good = compute_pose_bounds(ur5_arm6(coordinates=box.coordinates), box, samples=4, refine=False, show_progress=False)
    (path,) = _pose_entries(cache)
    entry = json.loads(path.read_text())
    entry["value"]["lambda_min"] = -1.0  # an impossible value, the checksum recomputed as a tamper would
    entry["sha256"] = _cache.checksum(entry["value"])
    path.write_text(json.dumps(entry))
    assert compute_pose_bounds(ur5_arm6(coordinates=box.coordinates), box, samples=4, refine=False,
                               show_progress=False) == good
