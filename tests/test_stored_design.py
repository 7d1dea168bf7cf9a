"""lyapforce.gains.stored: a tuned design read back by the commands that only run its gains."""

from __future__ import annotations

import json
import warnings
from dataclasses import replace
from pathlib import Path

import pytest

import lyapforce.gains.workflow as workflow
from lyapforce.errors import SolverInaccurateWarning
from lyapforce.gains import stored as stored_mod
from lyapforce.runtime import cache as _cache
from lyapforce.spec import Gains, Task, default_problem, to_dict
from lyapforce.status import GainSource, SamplePeriodStatus


@pytest.fixture
def cache(disk_cache: Path) -> Path:
    return disk_cache


def _entries(cache: Path) -> list[Path]:
    return sorted((cache / "design").glob("*.json")) if (cache / "design").exists() else []


def _no_tuning(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
    raise AssertionError("the design was tuned although it was stored")


def _design(problem, **kw):  # noqa: ANN001, ANN003, ANN202 - warnings recorded, not shown
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        d = workflow.design(problem, show_progress=False, **kw)
    return d, [(w.category, str(w.message)) for w in caught]


def test_a_stored_design_has_the_same_gains_certificate_and_verdict(cache: Path,
                                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    problem = default_problem()
    assert problem.simulation.sample_period > 0  # the T verdict is computed again on the way back
    first, warned_first = _design(problem, reuse=True)
    assert not first.stored and first.tuned is not None and len(_entries(cache)) == 1
    monkeypatch.setattr(workflow, "_design", _no_tuning)
    again, warned_again = _design(problem, reuse=True)
    assert again.stored and again.tuned is None and again.sampled_tune is None
    assert again.source is GainSource.TUNED
    assert again.gains == first.gains and again.rho == first.rho  # floats bit for bit
    assert again.certified and again.sample_period is first.sample_period is SamplePeriodStatus.MET
    assert to_dict(again.check) == to_dict(first.check)  # the certificate, recomputed, is the tuned one
    assert again.sampled is not None and to_dict(again.sampled) == to_dict(first.sampled)
    assert again.warned == first.warned
    assert [c for c, _ in warned_again] == [c for c, _ in warned_first]  # issued again, same categories
    assert [m for _, m in warned_again] == [m for _, m in warned_first]


def test_without_reuse_or_with_given_gains_it_always_tunes_or_checks(cache: Path) -> None:
    problem = default_problem()
    d, _ = _design(problem)  # tune's and the job's design: tuned, and kept for a later reuse
    assert not d.stored and d.tuned is not None and len(_entries(cache)) == 1
    again, _ = _design(problem)
    assert not again.stored and again.tuned is not None
    back, _ = _design(problem, reuse=True)
    assert back.stored and back.gains == d.gains
    (entry,) = _entries(cache)
    entry.unlink()
    _design(problem, keep=False)
    assert _entries(cache) == []
    given = Gains(kp=3000.0, kd=400.0, kf=0.2, ki=5.0)
    g, _ = _design(problem, gains=given, reuse=True)
    assert not g.stored and g.source is GainSource.GIVEN and _entries(cache) == []
    p, _ = _design(replace(problem, gains=given), reuse=True)
    assert not p.stored and p.source is GainSource.PROBLEM and _entries(cache) == []


def test_the_problem_is_in_the_key(cache: Path) -> None:
    problem = default_problem()
    _design(problem, reuse=True)
    other = replace(problem, task=Task(position=problem.task.position, force=12.0))
    d, _ = _design(other, reuse=True)
    assert not d.stored and len(_entries(cache)) == 2
    _design(problem, reuse=True, sample_period=False)
    assert len(_entries(cache)) == 3


@pytest.mark.parametrize("damage", ["gains that fail the certificate", "a rho the conditions refuse", "unknown status",
                                    "foreign warning", "missing field"])
def test_an_entry_that_does_not_recheck_is_tuned_again(cache: Path, damage: str) -> None:
    problem = default_problem()
    good, _ = _design(problem, reuse=True)
    (path,) = _entries(cache)
    entry = json.loads(path.read_text())
    value = entry["value"]
    if damage == "gains that fail the certificate":
        value["gains"]["kd"] = 1.0e-3  # no damping: conditions (41)-(43) fail
    elif damage == "a rho the conditions refuse":
        value["rho"] = value["rho"] * 2.0
    elif damage == "unknown status":
        value["sample_period"] = "violated"
    elif damage == "foreign warning":
        value["warned"] = [["DeprecationWarning", "x"]]
    else:
        del value["rho"]
    entry["sha256"] = _cache.checksum(value)  # as a deliberate edit would: only the re-check stands in the way
    path.write_text(json.dumps(entry))
    again, _ = _design(problem, reuse=True)
    assert not again.stored and again.tuned is not None
    assert again.gains == good.gains
    assert stored_mod.load(path.stem) is not None  # rewritten whole
    back, _ = _design(problem, reuse=True)
    assert back.stored and back.gains == good.gains


def test_cache_off_stores_nothing(cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(_cache.ENV_SWITCH, "off")
    for _ in range(2):
        d, _ = _design(default_problem(), reuse=True)
        assert not d.stored
    assert not cache.exists()


def test_stored_warnings_are_reissued_with_their_category(cache: Path) -> None:
    problem = default_problem()
    key = stored_mod.design_key(problem, workflow.problem_bounds(problem, show_progress=False).plant,
                                workflow.problem_bounds(problem, show_progress=False).result,
                                solver="CLARABEL", sample_period=True)
    assert key is not None
    first, _ = _design(problem, reuse=True)
    kept = stored_mod.load(key)
    assert kept is not None and kept.gains == first.gains
    stored_mod.store(key, replace(kept, warned=(("SolverInaccurateWarning", "a stored note"),)))
    again, warned = _design(problem, reuse=True)
    assert again.stored and again.warned == ("a stored note",)
    assert (SolverInaccurateWarning, "a stored note") in warned


def test_the_cli_says_the_gains_were_read_back(cache: Path) -> None:
    from typer.testing import CliRunner

    from lyapforce.cli import app

    runner = CliRunner()
    first = runner.invoke(app, ["simulate", "--json", "-q", "--duration", "0.05"])
    assert first.exit_code == 0, first.output
    assert json.loads(first.stdout)["gains_read_back"] is False
    text = runner.invoke(app, ["simulate", "-q", "--duration", "0.05"])
    assert text.exit_code == 0, text.output
    assert "read back from an earlier run, certificate re-checked" in text.stdout
    again = runner.invoke(app, ["simulate", "--json", "-q", "--duration", "0.05"])
    doc = json.loads(again.stdout)
    assert doc["gains_read_back"] is True and doc["certified"] is True
    assert doc["gains"] == json.loads(first.stdout)["gains"]
