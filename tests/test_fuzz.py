"""Fuzz the CLI in-process with generated arguments and problem files (issue 12).

Every case must end cleanly: no traceback, exit code 0, 1 or 2, one message naming a field,
option or path on exit 2, no NaN or infinity in JSON output (:func:`fuzz_cases.run_case`).
The default suite runs a bounded number of cases; ``pytest -m fuzz tests/test_fuzz.py``
runs the deep version (2 x 600 cases, derandomized like the default run so that a failure
is the same case everywhere) and prints the outcome counts (pyproject's addopts deselect it
otherwise).
"""

from __future__ import annotations

import sys
import tempfile
from collections import Counter
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parent))
from fuzz_cases import CLI_ARGS, CLI_ARGS_FAST, problem_files, run_case  # noqa: E402

FAST = settings(max_examples=60, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
# Derandomized too: a failure in CI is the same case on any machine, reproducible at once.
DEEP = settings(max_examples=600, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
OUTCOMES: dict[str, Counter[str]] = {"files": Counter(), "args": Counter()}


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
@given(problem_files(), st.sampled_from([[], ["--json"]]))
def test_problem_files_deep(data: bytes, extra: list[str]) -> None:
    OUTCOMES["files"][_file_case(data, extra)] += 1


@pytest.mark.fuzz
@pytest.mark.slow
@DEEP
@given(CLI_ARGS)
def test_cli_arguments_deep(args: list[str]) -> None:
    OUTCOMES["args"][run_case(args)] += 1


@pytest.mark.fuzz
@pytest.mark.slow
def test_deep_counts() -> None:
    """Print the deep run's outcome counts and require at least 1000 cases.

    It runs after the two deep tests (file order) and counts their cases: run alone, or after
    deep tests that ran nothing, it fails rather than pass having checked nothing.
    """
    total = sum(sum(c.values()) for c in OUTCOMES.values())
    print(f"\nfuzz outcomes: {dict((k, dict(v)) for k, v in OUTCOMES.items())}; total {total}")
    assert total >= 1000, f"the deep fuzz run judged {total} cases (run it with -m fuzz, whole file)"
    assert all(OUTCOMES.values()), "one of the deep runs judged no case"
