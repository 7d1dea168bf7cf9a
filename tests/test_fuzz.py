"""Fuzz the CLI in-process with generated arguments and problem files (issue 12).

Every case must end cleanly: no traceback, exit code 0, 1 or 2, one message naming a field,
option or path on exit 2, no NaN or infinity in JSON output (:func:`fuzz_cases.run_case`).
The default suite runs a bounded number of cases; ``pytest -m fuzz tests/test_fuzz.py``
runs the deep version (2 x 600 cases, plus 300 of issue 25's inputs with a known verdict
and 100 damaged cache entries; derandomized like the default run so that a failure is the
same case everywhere, or on seed N with ``LYAPFORCE_FUZZ_SEED=N``) and prints the outcome
counts (pyproject's addopts deselect it otherwise). Issue 25's cases also fail on an
accepted bad input (a refused one must exit 2 with its message), not only on a traceback.
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import tempfile
from collections import Counter
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parent))
from fuzz_cases import (  # noqa: E402
    CLI_ARGS,
    CLI_ARGS_FAST,
    HARDENING_CASES,
    Case,
    problem_files,
    run_case,
    run_expected,
    runner,
)

from lyapforce.cli import app  # noqa: E402

FAST = settings(max_examples=60, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
#: ``LYAPFORCE_FUZZ_SEED=N`` runs the deep tests on seed N (random, reproducible with the same N);
#: unset, they are derandomized too: a failure in CI is the same case on any machine.
FUZZ_SEED = os.environ.get("LYAPFORCE_FUZZ_SEED")
DEEP = settings(max_examples=600, deadline=None, derandomize=FUZZ_SEED is None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
DEEP_SEED = seed(int(FUZZ_SEED)) if FUZZ_SEED is not None else (lambda f: f)
OUTCOMES: dict[str, Counter[str]] = {"files": Counter(), "args": Counter(), "hardening": Counter(),
                                     "cache": Counter()}


def _file_case(data: bytes, extra: list[str]) -> str:
    with tempfile.TemporaryDirectory() as tmp:
        return run_case(["validate", "{file}", *extra], file_bytes=data, tmp=Path(tmp))


@FAST
@given(problem_files(), st.sampled_from([[], ["--json"]]))
def test_problem_files(data: bytes, extra: list[str]) -> None:
    _file_case(data, extra)


@settings(FAST, max_examples=40)
@given(CLI_ARGS_FAST)
def test_cli_arguments(args: list[str]) -> None:
    run_case(args)


@pytest.mark.fuzz
@pytest.mark.slow
@DEEP
@DEEP_SEED
@given(problem_files(), st.sampled_from([[], ["--json"]]))
def test_problem_files_deep(data: bytes, extra: list[str]) -> None:
    OUTCOMES["files"][_file_case(data, extra)] += 1


@pytest.mark.fuzz
@pytest.mark.slow
@DEEP
@DEEP_SEED
@given(CLI_ARGS)
def test_cli_arguments_deep(args: list[str]) -> None:
    OUTCOMES["args"][run_case(args)] += 1


# ------------------------------------------------------------------ issue 25: inputs with a known verdict
def _hardening_case(case: Case) -> str:
    with tempfile.TemporaryDirectory() as tmp:
        outcome = run_expected(case, Path(tmp))
    return f"{case.kind}: {outcome}"


@settings(FAST, max_examples=30)
@given(HARDENING_CASES)
def test_hardening_inputs(case: Case) -> None:
    _hardening_case(case)


@pytest.mark.fuzz
@pytest.mark.slow
@settings(DEEP, max_examples=300)
@DEEP_SEED
@given(HARDENING_CASES)
def test_hardening_inputs_deep(case: Case) -> None:
    OUTCOMES["hardening"][_hardening_case(case)] += 1


# A damaged disk-cache entry: computed again, never printed. The good result is computed once.
_CACHE_ARGS = ["bounds", "--robot", "ur5", "--workspace", "0.38:0.42,-0.02:0.02,0.12:0.14", "--samples", "4",
               "--no-refine", "--quiet", "--json"]
_GOOD: dict[str, tuple[str, dict]] = {}
_FIELDS = ("lambda_min", "lambda_max", "phi", "sigma_min_J")
#: Values no valid entry holds (NaN is written as the JSON token, so that no checksum seals it).
_IMPOSSIBLE = st.sampled_from(["NaN", "Infinity", 10**400, -(10**400), -1.0, 0.0, 1e-3, -1e-300, "x", None, True,
                               [1.0], {"a": 1}])
_ANY = st.one_of(_IMPOSSIBLE, st.floats(allow_nan=False, allow_infinity=False))


@st.composite
def cache_damage(draw: st.DrawFn) -> tuple[str, object, bool, str]:
    """(how, value, resealed, where): a field replaced (checksum kept: any value; checksum
    recomputed: only impossible values, a plausible tamper that reseals is out of scope), or
    the file replaced by a FIFO, a folder, random or truncated bytes."""
    how = draw(st.sampled_from(["field", "field", "sealed", "fifo", "folder", "bytes", "truncate"]))
    where = draw(st.sampled_from([*(f"top:{f}" for f in _FIELDS), *(f"branch:{f}" for f in _FIELDS)]))
    if how == "sealed":
        value = draw(_IMPOSSIBLE.filter(lambda v: v not in ("NaN", "Infinity")))
        if where.endswith("sigma_min_J") and value in (0.0, 1e-3):
            value = -1.0  # σ_min(J) = 0 or 1e-3 is a value the range check lets through
        if where.endswith("lambda_min") and value == 1e-3:
            value = 0.0
        return how, value, True, where
    if how == "bytes":
        return how, draw(st.binary(max_size=64)), False, where
    return how, draw(_ANY), False, where


def _damage(path: Path, how: str, value: object, where: str) -> None:
    from lyapforce.runtime import cache as _cache

    if how == "fifo":
        path.unlink()
        os.mkfifo(path)
        return
    if how == "folder":
        path.unlink()
        path.mkdir()
        return
    if how == "bytes":
        path.write_bytes(value)  # type: ignore[arg-type]
        return
    if how == "truncate":
        path.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 3])
        return
    entry = json.loads(path.read_text())
    table, name = where.split(":")
    target = entry["value"] if table == "top" else entry["value"]["branches"][0]
    token = value if value in ("NaN", "Infinity") else None
    target[name] = 12345.678 if token else value
    if how == "sealed":
        entry["sha256"] = _cache.checksum(entry["value"])
    text = json.dumps(entry)
    if token:
        text = text.replace("12345.678", token)
    path.write_text(text)


@contextlib.contextmanager
def _cache_env(folder: Path):  # noqa: ANN202
    saved = {k: os.environ.get(k) for k in ("LYAPFORCE_CACHE", "LYAPFORCE_CACHE_DIR")}
    os.environ.update(LYAPFORCE_CACHE="on", LYAPFORCE_CACHE_DIR=str(folder))
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _cache_case(damage: tuple[str, object, bool, str]) -> str:
    how, value, _, where = damage
    with tempfile.TemporaryDirectory() as tmp, _cache_env(Path(tmp)):
        if "good" not in _GOOD:
            r = runner.invoke(app, _CACHE_ARGS)
            assert r.exit_code == 0, r.output
            (entry,) = (Path(tmp) / "bounds").glob("*.json")
            _GOOD["good"] = (r.stdout, json.loads(entry.read_text()))
        good_out, good_entry = _GOOD["good"]
        (Path(tmp) / "bounds").mkdir(exist_ok=True)
        path = Path(tmp) / "bounds" / f"{good_entry['key']}.json"
        path.write_text(json.dumps(good_entry))
        _damage(path, how, value, where)
        r = runner.invoke(app, _CACHE_ARGS)
        run_case_ok = r.exception is None or isinstance(r.exception, SystemExit)
        assert run_case_ok, f"{damage}: traceback {r.exception!r}"
        assert r.exit_code == 0, f"{damage}: exit {r.exit_code}: {r.output[-300:]}"
        # computed again: the same document as the good run, never the damaged value
        assert json.loads(r.stdout) == json.loads(good_out), f"damaged entry printed ({damage})"
    return f"cache {how}"


@settings(FAST, max_examples=12)
@given(cache_damage())
def test_damaged_cache_entries(damage: tuple[str, object, bool, str]) -> None:
    _cache_case(damage)


@pytest.mark.fuzz
@pytest.mark.slow
@settings(DEEP, max_examples=100)
@DEEP_SEED
@given(cache_damage())
def test_damaged_cache_entries_deep(damage: tuple[str, object, bool, str]) -> None:
    OUTCOMES["cache"][_cache_case(damage)] += 1


@pytest.mark.fuzz
@pytest.mark.slow
def test_deep_counts() -> None:
    """Print the deep run's outcome counts and require at least 1000 cases.

    It runs after the two deep tests (file order) and counts their cases: run alone, or after
    deep tests that ran nothing, it fails rather than pass having checked nothing.
    """
    total = sum(sum(c.values()) for c in OUTCOMES.values())
    print(f"\nfuzz outcomes: {dict((k, dict(v)) for k, v in OUTCOMES.items())}; total {total}")
    print(f"fuzz seed: {FUZZ_SEED or 'derandomized'}")
    assert total >= 1000, f"the deep fuzz run judged {total} cases (run it with -m fuzz, whole file)"
    assert all(OUTCOMES.values()), "one of the deep runs judged no case"
