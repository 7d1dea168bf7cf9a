"""Start-up of the command line: what a user waits for before any work is done.

Rows (each a fresh ``python`` process, wall time from start to exit, median of
:data:`REPEAT` runs, and its CPU time in the note (less sensitive to a shared machine's
load); the peer ``python -c pass`` runs interleaved with them, in the same loop, so both see
the same load; ratio = ours / peer, wall time):

* ``lyapforce --help``: target <= 0.3 s and <= 15x the peer.
* ``lyapforce check`` with gains and bounds on the command line: the conditions, ρ window,
  margins and certificate: target <= 0.5 s (issue 23) and <= 30x the peer.
* the same with a stiffness range (``--k-min/--k-max``), so the linearised verdict runs
  too (sampled eigenvalues and a Nelder–Mead refinement: it imports scipy.optimize): target
  <= 0.8 s (issue 23) and <= 30x the peer.
* ``lyapforce derive --json`` answered from the derivation's results shipped with the
  package (lyapforce/derivation/_derived.py): target <= 0.5 s.
* ``lyapforce derive --json`` without them: the package copied to a temporary folder without
  ``_derived.py``, so the sympy derivation runs in the process (what every process paid
  before the results were shipped): target <= 2 s.
* ``lyapforce simulate --json`` on the built-in default problem (caches warm: the bounds and
  the tuned design in a disk cache the warm-up run fills, the compiled kernels in numba's
  cache): the whole command, target <= 1 s (issue 23); the note gives the run's own reported
  ``wall_time`` (the loop, kernel loading excluded) and whether the gains were read back.

Each command's exit code is checked; a failing command raises instead of giving a row.
"""

from __future__ import annotations

import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _row import Row

ROOT = Path(__file__).resolve().parents[1]
REPEAT = 5
CHECK_ARGS = ["check", "--kp", "400", "--kd", "120", "--kf", "0.5", "--ki", "2", "--lambda-max", "20",
              "--phi", "8", "--k-min", "1e3", "--k-max", "1e4"]


def _cpu_children() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _env(root: Path, cache: Path | None) -> dict[str, str]:
    """The processes' environment: bytecode written as a user's Python does (a session's
    ``PYTHONDONTWRITEBYTECODE`` would make every run compile the sources again), and the disk
    cache on in ``cache`` (filled by the warm-up run) when given, else off as in ``run.py``."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPATH"] = str(root)
    if cache is not None:
        env.update(LYAPFORCE_CACHE="on", LYAPFORCE_CACHE_DIR=str(cache))
    return env


def _run(argv: list[str], root: Path, cache: Path | None = None) -> tuple[float, float]:
    """Wall time and CPU time (user + system) of one fresh process, s."""
    env = _env(root, cache)
    c0, t0 = _cpu_children(), time.perf_counter()
    proc = subprocess.run([sys.executable, *argv], cwd=root, env=env, capture_output=True, text=True, check=False)
    wall, cpu = time.perf_counter() - t0, _cpu_children() - c0
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} exited {proc.returncode}: {proc.stderr[-1000:]}")
    return wall, cpu


def _package_without_shipped_results(tmp: Path) -> Path:
    shutil.copytree(ROOT / "lyapforce", tmp / "lyapforce", ignore=shutil.ignore_patterns("__pycache__", "_derived.py"))
    return tmp


def rows() -> list[Row]:
    """The rows described in the module docstring."""
    cases = {
        "--help": (["-m", "lyapforce", "--help"], 0.3, 15.0),
        "check": (["-m", "lyapforce", *CHECK_ARGS[:-4]], 0.5, 30.0),  # issue 23's targets
        "check --k-min --k-max": (["-m", "lyapforce", *CHECK_ARGS], 0.8, 30.0),
        "derive --json, shipped results": (["-m", "lyapforce", "derive", "--json"], 0.5, None),
        "derive --json, no shipped results": (["-m", "lyapforce", "derive", "--json"], 2.0, None),
        "simulate --json, default problem": (["-m", "lyapforce", "simulate", "--json", "-q"], 1.0, None),
    }
    with tempfile.TemporaryDirectory(prefix="lyapforce-bench-") as tmp:
        bare = _package_without_shipped_results(Path(tmp))
        roots = {name: (bare if "no shipped" in name else ROOT) for name in cases}
        # simulate as a user runs it again: the bounds and the tuned design in the disk cache
        caches = {name: (Path(tmp) / "cache" if name.startswith("simulate") else None) for name in cases}
        for name, (argv, _, _) in cases.items():  # warm-up: byte-compile, fill the OS file cache
            _run(argv, roots[name], caches[name])
        times: dict[str, list[tuple[float, float]]] = {name: [] for name in cases}
        peer: list[tuple[float, float]] = []
        for _ in range(REPEAT):
            for name, (argv, _, _) in cases.items():
                peer.append(_run(["-c", "pass"], ROOT))
                times[name].append(_run(argv, roots[name], caches[name]))
        sim_doc = None
        if "simulate --json, default problem" in cases:
            import json

            proc = subprocess.run([sys.executable, *cases["simulate --json, default problem"][0]], cwd=ROOT,
                                  env=_env(ROOT, caches["simulate --json, default problem"]),
                                  capture_output=True, text=True, check=True)
            sim_doc = json.loads(proc.stdout)
    p = statistics.median(w for w, _ in peer)
    p_cpu = statistics.median(c for _, c in peer)
    out = []
    for name, (_, target_s, target_ratio) in cases.items():
        t = statistics.median(w for w, _ in times[name])
        cpu = statistics.median(c for _, c in times[name])
        ratio = t / p
        met = t <= target_s and (target_ratio is None or ratio <= target_ratio)
        target = f"<= {target_s:g} s" + ("" if target_ratio is None else f", <= {target_ratio:g}x peer")
        extra = ""
        if name.startswith("simulate") and sim_doc is not None:
            extra = (f"; the run's reported wall_time {sim_doc['wall_time'] * 1e3:.0f} ms ({sim_doc['engine']}); "
                     f"gains read back: {sim_doc['gains_read_back']}; 1-min load {os.getloadavg()[0]:.1f}")
        out.append(Row(f"cold `lyapforce {name}`", t, "s", target, met, ratio,
                       note=f"median of {REPEAT}; CPU {cpu:.2f} s; peer `python -c pass` {p * 1e3:.0f} ms "
                            f"(CPU {p_cpu * 1e3:.0f} ms, same loop); ratio = ours/peer (wall){extra}"))
    return out


if __name__ == "__main__":
    for r in rows():
        print(f"{r.name:<45} {r.value_text():>10}  ratio {r.ratio_text():>6}  {r.target:<26} met {r.met_text()}  {r.note}")
