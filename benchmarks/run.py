"""Run every benchmark and print one table.

Usage::

    python benchmarks/run.py            # all benchmark modules
    python benchmarks/run.py symbolic   # only benchmarks/bench_symbolic.py

Each ``benchmarks/bench_<name>.py`` defines ``rows() -> list[Row]`` and is picked up by
its name (e.g. ``bench_fuzz.py``: the CLI fuzz run, cases per second and outcome counts). A row states what
was measured, the value, the target, and where a peer ran in the same process, the
ratio ours/peer (or peer/ours, as its note says); a ratio marked "self" compares the project
with itself (another of its own code paths), not with another tool.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
# Every row measures the work itself: the disk cache of sampled bounds (lyapforce.runtime.cache) would
# answer a repeated search from the user's cache folder. The rows that measure the cache set it
# themselves (bench_report's `tune --report` row).
os.environ["LYAPFORCE_CACHE"] = "off"
sys.path.insert(0, str(HERE))

from _row import Row  # noqa: E402


def _modules(selected: list[str]) -> list[Path]:
    files = sorted(HERE.glob("bench_*.py"))
    if selected:
        files = [f for f in files if f.stem.removeprefix("bench_") in selected]
    return files


def main(argv: list[str]) -> int:
    rows: list[Row] = []
    for path in _modules(argv):
        spec = importlib.util.spec_from_file_location(path.stem, path)
        assert spec and spec.loader
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        print(f"running {path.name} ...", file=sys.stderr, flush=True)
        rows.extend(mod.rows())
    from rich.console import Console
    from rich.table import Table

    table = Table(title="lyapforce benchmarks")
    for col in ("benchmark", "value", "target", "met", "peer ratio", "note"):
        table.add_column(col)
    for r in rows:
        table.add_row(r.name, r.value_text(), r.target or "", r.met_text(), r.ratio_text(), r.note)
    Console(width=160).print(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
