"""lyapforce.runtime.cache: the disk cache of the sampled bounds search."""

from __future__ import annotations

import json
import os
from dataclasses import replace
from pathlib import Path

import pytest

import lyapforce.plant.bounds as bounds_mod
from lyapforce.plant.bounds import BoundsResult, compute_bounds
from lyapforce.plant.robots import PointRobot, load_robot, ur5
from lyapforce.runtime import cache as _cache
from lyapforce.spec import RobotSpec, Workspace, default_problem, to_dict

BOX = replace(default_problem().workspace, lower=(0.38, -0.02, 0.12), upper=(0.42, 0.02, 0.14))


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv(_cache.ENV_SWITCH, "on")
    monkeypatch.setenv(_cache.ENV_DIR, str(tmp_path / "cache"))
    return tmp_path / "cache"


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
    assert compute_bounds(ur5(), BOX, samples=8).lambda_max > 0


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
