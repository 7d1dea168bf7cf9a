"""The main job end to end, and the cost of rendering its report.

Rows:

* ``lyapforce tune --report DIR`` on the built-in default (UR5 on a table), as a user runs it:
  a fresh process, wall time from start to exit with all three files written, median of
  :data:`REPEAT` runs, its CPU time (children included) in the note. Target <= 10 s. The
  caches a second run of an installation has are warm: numba's compiled kernels and the disk
  cache of sampled bounds (:mod:`lyapforce.runtime.cache`, in a temporary folder filled by a first
  run). Peer: the same command with the bounds cache off (``LYAPFORCE_CACHE=off``, the
  search runs; ratio = ours / peer, a comparison of the project with itself); the same at a
  load of 4 (two busy-loop processes beside it; target <= 20 s) and the first run of a fresh
  installation, with empty numba, C-core and bounds caches (every compile included; target
  <= 40 s), each one run;
* the full main job on the built-in default (UR5 on a table) in a warm process: bounds,
  derivation, tune, certificate, three simulations, a campaign, the region grid, beyond,
  envelope, with each stage's time in the note; peer: the same job in quick mode (ratio
  full / quick);
* drawing the report's figures (matplotlib → SVG);
* rendering the HTML and typesetting the PDF from the same figures; peer of the PDF row:
  the HTML row (ratio PDF / HTML).
"""

from __future__ import annotations

import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _row import Row, Spinners, best_of

#: The first issue asked for the main job in "well under a minute or two" (a warm process).
JOB_TARGET_S = 60.0
#: ``tune --report`` end to end in a fresh process, caches warm (the speed issue's target).
CLI_TARGET_S = 10.0
#: The same at a load of 4, and the first job of a fresh installation, compiles included (issue 23).
LOAD4_TARGET_S = 20.0
FIRST_TARGET_S = 40.0
REPEAT = 3
ROOT = Path(__file__).resolve().parents[1]


def _cli_job(out: Path, cache: Path, *, cache_on: bool, extra_env: dict | None = None) -> tuple[float, float]:
    """Wall and CPU time (children included) of one ``tune --report`` in a fresh process."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "LYAPFORCE_CACHE_DIR": str(cache),
           "LYAPFORCE_CACHE": "on" if cache_on else "off", **(extra_env or {})}
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "lyapforce", "tune", "--report", str(out), "--quiet"],
                          cwd=ROOT, env=env, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0 or not (out / "report.json").is_file():
        raise RuntimeError(f"tune --report exited {proc.returncode}: {proc.stderr[-1000:]}")
    return wall, (r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime)


def _cli_rows() -> list[Row]:
    with tempfile.TemporaryDirectory(prefix="lyapforce-bench-") as tmp:
        cache, out = Path(tmp) / "cache", Path(tmp) / "report"
        _cli_job(out, cache, cache_on=True)  # fills the bounds cache (and numba's, if empty)
        warm, off = [], []
        for _ in range(REPEAT):  # interleaved, so both see the same load
            warm.append(_cli_job(out, cache, cache_on=True))
            off.append(_cli_job(out, cache, cache_on=False))
        with Spinners(2):  # load 4: two busy loops beside the job's own two processes
            loaded = _cli_job(out, cache, cache_on=True)
        # a fresh installation: nothing compiled or cached yet (numba's kernels, the C core,
        # the bounds): every compile the first job needs is in its time
        first = _cli_job(Path(tmp) / "first", Path(tmp) / "empty-cache", cache_on=True,
                         extra_env={"NUMBA_CACHE_DIR": str(Path(tmp) / "empty-numba")})
    w, c = statistics.median(t for t, _ in warm), statistics.median(t for _, t in warm)
    wo, co = statistics.median(t for t, _ in off), statistics.median(t for _, t in off)
    return [Row(
        "main job: `lyapforce tune --report DIR`, fresh process, caches warm", w, "s",
        target=f"<= {CLI_TARGET_S:g} s", met=w <= CLI_TARGET_S, ratio=w / wo, self_peer=True,
        note=(f"median of {REPEAT}; CPU {c:.1f} s ({os.cpu_count()} CPUs); peer: the bounds cache off "
              f"{wo:.3g} s (CPU {co:.1f} s), ratio = ours / peer"),
    ), Row(
        "main job at load 4 (two busy-loop processes beside it), caches warm", loaded[0], "s",
        target=f"<= {LOAD4_TARGET_S:g} s", met=loaded[0] <= LOAD4_TARGET_S, ratio=loaded[0] / w, self_peer=True,
        note=f"one run; CPU {loaded[1]:.1f} s; ratio = loaded / quiet median (the row above)",
    ), Row(
        "main job, first run of a fresh installation (empty numba, C-core and bounds caches)", first[0], "s",
        target=f"<= {FIRST_TARGET_S:g} s", met=first[0] <= FIRST_TARGET_S, ratio=first[0] / w, self_peer=True,
        note=(f"one run, every compile included (NUMBA_CACHE_DIR and LYAPFORCE_CACHE_DIR empty folders); "
              f"CPU {first[1]:.1f} s; ratio = first / warm median"),
    )]


def rows() -> list[Row]:
    from lyapforce.job import run_job
    from lyapforce.report import render_html, render_pdf
    from lyapforce.report.figures import report_figures
    from lyapforce.spec import default_problem

    problem = default_problem()
    # Warm-up: imports, the lru-cached symbolic derivation (its cold time is in bench_symbolic).
    run_job(problem, show_progress=False, quick=True)
    t0 = time.perf_counter()
    quick = run_job(problem, show_progress=False, quick=True)
    t_quick = time.perf_counter() - t0
    t0 = time.perf_counter()
    job = run_job(problem, show_progress=False)
    t_full = time.perf_counter() - t0
    stages = ", ".join(f"{name} {sec:.2g} s" for name, sec in job.timings)

    figures = report_figures(job)
    t_fig, _ = best_of(lambda: report_figures(job), 2)
    t_html, _ = best_of(lambda: render_html(job, figures=figures), 3)
    t_pdf, _ = best_of(lambda: render_pdf(job, figures=figures), 3)
    del quick
    return [
        *_cli_rows(),
        Row(
            "report: main job (run_job), UR5 default, warm process",
            t_full,
            "s",
            target=f"< {JOB_TARGET_S:g} s",
            met=t_full < JOB_TARGET_S,
            ratio=t_full / t_quick,
            self_peer=True,
            note=f"ratio = full / quick mode ({t_quick:.2g} s); warm process (derive() cached); {stages}",
        ),
        Row("report: figures (matplotlib SVG)", t_fig, "s", note="best of 2"),
        Row("report: HTML render (Jinja2 + MathML)", t_html, "s", note="best of 3, figures drawn once"),
        Row(
            "report: PDF typeset (typst)",
            t_pdf,
            "s",
            ratio=t_pdf / t_html,
            self_peer=True,
            note="ratio = PDF / HTML render time, same figures",
        ),
    ]
