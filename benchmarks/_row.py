"""The row type every benchmark module returns."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Row:
    """One line of the benchmark table.

    ``met`` is None when there is no target; ``ratio`` is None when no peer ran. ``self_peer``
    marks a row whose peer is the project itself (another of its own code paths, not another
    tool): its ratio is printed with "self" beside it.
    """

    name: str
    value: float
    unit: str
    target: str = ""
    met: bool | None = None
    ratio: float | None = None
    note: str = ""
    self_peer: bool = False

    def value_text(self) -> str:
        return f"{self.value:.4g} {self.unit}"

    def met_text(self) -> str:
        return "" if self.met is None else ("yes" if self.met else "NO")

    def ratio_text(self) -> str:
        if self.ratio is None:
            return ""
        return f"{self.ratio:.3g} self" if self.self_peer else f"{self.ratio:.3g}"


def best_of(fn: Callable[[], Any], repeat: int = 3) -> tuple[float, Any]:
    """Smallest wall time of ``repeat`` calls of ``fn`` (s), and the last call's result."""
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


class Spinners:
    """``n`` busy-loop processes (``python -c 'while True: pass'``) for the "load 4" rows: with
    the measured work's own two processes, about four runnable on the 2-core machine. Killed on
    exit, whatever happens inside the block."""

    def __init__(self, n: int = 2) -> None:
        self.n = n
        self.procs: list = []

    def __enter__(self) -> Spinners:
        import subprocess
        import sys

        self.procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(self.n)]
        time.sleep(0.5)  # let them start spinning before the measurement
        return self

    def __exit__(self, *exc: object) -> None:
        for p in self.procs:
            p.kill()
        for p in self.procs:
            p.wait(timeout=10)
