"""The CLI fuzz run (issue 12): generated cases per second and how they ended.

Rows:

* problem files through ``lyapforce validate`` (the strict loader), in-process;
* CLI arguments of every command (``check``, ``tune`` and ``repair`` on raw bounds, small
  ``bounds`` and ``bounds --proof``, short ``simulate``, ``envelope`` and ``campaign``,
  ``report`` refused before its job) and usage errors.

Each row's note gives the outcome counts. A case that breaks the contract (a traceback, an
exit code outside {0, 1, 2}, an unnamed error, NaN in JSON) fails the benchmark, as in
``tests/test_fuzz.py``. The strategies are those of ``tests/fuzz_cases.py``.
"""

from __future__ import annotations

import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

from _row import Row

ROOT = Path(__file__).resolve().parents[1]
#: Cases per row.
CASES = 300


def _run(strategy, case) -> tuple[float, Counter[str]]:  # noqa: ANN001
    from hypothesis import HealthCheck, given, settings

    counts: Counter[str] = Counter()

    @settings(max_examples=CASES, deadline=None, database=None, derandomize=True,
              suppress_health_check=list(HealthCheck))
    @given(strategy)
    def body(x) -> None:  # noqa: ANN001
        counts[case(x)] += 1

    t0 = time.perf_counter()
    body()
    return time.perf_counter() - t0, counts


def rows() -> list[Row]:
    sys.path.insert(0, str(ROOT / "tests"))
    from fuzz_cases import CLI_ARGS, problem_files, run_case

    # Warm-up: imports and the cached derivation are not what this row measures.
    run_case(["check", "--kp", "2000", "--kd", "200", "--kf", "1", "--ki", "5", "--lambda-max", "31.6",
              "--phi", "16.7"])
    with tempfile.TemporaryDirectory() as tmp:
        t_files, files = _run(problem_files(),
                              lambda data: run_case(["validate", "{file}", "--json"], file_bytes=data,
                                                    tmp=Path(tmp)))
    t_args, args = _run(CLI_ARGS, run_case)

    def note(c: Counter[str]) -> str:
        return ", ".join(f"{k} {v}" for k, v in sorted(c.items())) + "; no traceback, no NaN"

    return [
        Row("fuzz: problem files (validate)", sum(files.values()) / t_files, "cases/s", note=note(files)),
        Row("fuzz: CLI arguments", sum(args.values()) / t_args, "cases/s", note=note(args)),
    ]
