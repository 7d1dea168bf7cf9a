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
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
#: Where the sample reports live.
REPORTS = ROOT / "reports"


def regenerate(example: Path, out_dir: Path = REPORTS, *, quick: bool = False) -> tuple[Any, Any]:
    """Run the main job on one example and write its HTML and PDF report to ``out_dir``.

    Parameters
    ----------
    example : Path
        An ``examples/*.toml`` file.
    out_dir : Path
        The folder for ``<problem name>.html`` and ``.pdf`` (default: ``reports/``).
    quick : bool
        The job's quick mode (short simulations; for tests and previews, not for the shipped
        samples).

    Returns
    -------
    (JobResult, ReportFiles)
        The job and the files written.
    """
    from lyapforce.cli.report import report_command_line
    from lyapforce.job import run_job
    from lyapforce.report import write_report_files
    from lyapforce.spec import load_problem

    problem = load_problem(example)
    rel, shown = _shown(example), _shown(out_dir)
    html, pdf = shown / f"{problem.name}.html", shown / f"{problem.name}.pdf"
    command = report_command_line(rel, html, pdf, quick=quick)
    job = run_job(problem, source=str(rel), command=command, quick=quick)
    files = write_report_files(job, html=Path(out_dir) / html.name, pdf=Path(out_dir) / pdf.name)
    return job, files


def _shown(path: Path) -> Path:
    """``path`` as a report and the console name it: relative to the repository when inside it."""
    path = Path(path).resolve()
    return path.relative_to(ROOT) if path.is_relative_to(ROOT) else path


def main(argv: list[str]) -> int:
    """Regenerate the reports of the examples named in ``argv`` (all when empty).

    Parameters
    ----------
    argv : list of str
        Example stems (``default``, ``point_mass``).

    Returns
    -------
    int
        The exit code.
    """
    examples = sorted((ROOT / "examples").glob("*.toml"))
    if argv:
        examples = [p for p in examples if p.stem in argv]

    for path in examples:
        t0 = time.perf_counter()
        _, files = regenerate(path, REPORTS)
        print(f"{_shown(path)} -> {_shown(files.html)}, {_shown(files.pdf)} ({time.perf_counter() - t0:.1f} s)",
              flush=True)
    return 0


if __name__ == "__main__":  # the guard matters: campaign workers re-import this module
    raise SystemExit(main(sys.argv[1:]))
