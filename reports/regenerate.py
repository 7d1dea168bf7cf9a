"""Regenerate the sample reports of the built-in examples (one command, from the repo root).

Usage::

    python reports/regenerate.py            # every examples/*.toml
    python reports/regenerate.py default    # only examples/default.toml

Each ``examples/<file>.toml`` gives ``reports/<problem name>.html`` and ``.pdf``, exactly
as ``lyapforce report examples/<file>.toml --html reports/<name>.html --pdf
reports/<name>.pdf`` would (that command is printed in each report).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str]) -> int:
    from lyapforce.cli.report import report_command_line
    from lyapforce.job import run_job
    from lyapforce.report import write_report_files
    from lyapforce.spec import load_problem

    examples = sorted((ROOT / "examples").glob("*.toml"))
    if argv:
        examples = [p for p in examples if p.stem in argv]
    for path in examples:
        problem = load_problem(path)
        rel = path.relative_to(ROOT)
        html = Path("reports") / f"{problem.name}.html"
        pdf = Path("reports") / f"{problem.name}.pdf"
        t0 = time.perf_counter()
        job = run_job(problem, source=str(rel), command=report_command_line(rel, html, pdf))
        write_report_files(job, html=ROOT / html, pdf=ROOT / pdf)
        print(f"{rel} -> {html}, {pdf} ({time.perf_counter() - t0:.1f} s)", flush=True)
    return 0


if __name__ == "__main__":  # the guard matters: campaign workers re-import this module
    raise SystemExit(main(sys.argv[1:]))
