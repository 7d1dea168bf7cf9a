"""Speed of the symbolic rebuild (:mod:`lyapforce.derivation.symbolic`).

Rows:

* cold ``derive()``: a fresh ``python`` process imports lyapforce.derivation.symbolic and runs the whole
  derivation (every proof of (12)-(43)); wall time of the process from start to finish,
  best of 3, target < 2 s. The note splits it: ``import lyapforce`` (the package's eager
  imports), importing the symbolic module (sympy), and the derivation itself with its CPU
  time (the machine is shared: CPU time is the less load-dependent figure).
* ``numeric_forms()`` load after ``derive()``: the shipped results (lyapforce/derivation/_derived.py,
  checked against the derivation's source) or, when they are stale, the lambdified forms.
* conditions (41)-(43) on 100 000 gain points: the lambdified numpy forms against sympy's
  ``.subs``/``evalf`` on the derived relations, point by point (the peer: what one would do
  without lambdify); the peer runs on 300 points and is scaled per point; ratio = peer / ours.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np
from _row import Row

TARGET_S = 2.0

_COLD = r"""
import json, time
t0 = time.perf_counter(); c0 = time.process_time()
import lyapforce
ta = time.perf_counter()
from lyapforce.derivation.symbolic import derive
t1 = time.perf_counter(); c1 = time.process_time()
d = derive()
t2 = time.perf_counter()
print(json.dumps({"package": ta - t0, "import": t1 - ta, "derive": t2 - t1, "cpu": time.process_time() - c0,
                  "cpu_derive": time.process_time() - c1, "ok": d.all_proofs_hold}))
"""


def _cold() -> tuple[float, dict]:
    best, info = float("inf"), {}
    for _ in range(3):
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, "-c", _COLD], capture_output=True, text=True, check=True)
        wall = time.perf_counter() - t0
        if wall < best:
            best, info = wall, json.loads(out.stdout.strip().splitlines()[-1])
    return best, info


def _points(n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    return {
        "kp": rng.uniform(100, 1e4, n), "kd": rng.uniform(10, 500, n), "kf": rng.uniform(0.1, 3, n),
        "ki": rng.uniform(0.1, 20, n), "rho": rng.uniform(0.01, 2, n), "lambda_max": rng.uniform(1, 10, n),
        "phi": rng.uniform(0, 10, n),
    }


def rows() -> list[Row]:
    """Benchmark rows for ``benchmarks/run.py``."""
    out: list[Row] = []
    wall, info = _cold()
    out.append(Row(
        "derive(), cold process (import + full derivation)", wall, "s", f"< {TARGET_S:g} s", wall < TARGET_S, None,
        f"derive {info.get('derive', float('nan')):.2f} s (CPU {info.get('cpu_derive', float('nan')):.2f} s), "
        f"import lyapforce {info.get('package', float('nan')):.2f} s, import symbolic+sympy "
        f"{info.get('import', float('nan')):.2f} s, process CPU {info.get('cpu', float('nan')):.2f} s; proofs hold: {info.get('ok')}",
    ))

    from lyapforce.derivation.results import numeric_forms
    from lyapforce.derivation.symbolic import SYMBOLS, derive

    d = derive()
    t0 = time.perf_counter()
    nf = numeric_forms()
    out.append(Row("numeric_forms() load", time.perf_counter() - t0, "s",
                   note=f"after derive(); source: {nf.source} (lyapforce/derivation/_derived.py unless stale)"))

    rng = np.random.default_rng(0)
    n = 100_000
    p = _points(n, rng)
    best = float("inf")
    for _ in range(5):
        t0 = time.perf_counter()
        res = [nf.conditions[eq](**p) for eq in ("41", "42", "43")]
        best = min(best, time.perf_counter() - t0)
    ours = best / n
    m = 300
    t0 = time.perf_counter()
    peer_res = []
    for i in range(m):
        vals = {SYMBOLS[k]: float(v[i]) for k, v in p.items()}
        peer_res.append([bool(d.conditions[eq].subs(vals)) for eq in ("41", "42", "43")])
    peer = (time.perf_counter() - t0) / m
    agree = all(peer_res[i][j] == bool(res[j][i]) for i in range(m) for j in range(3))
    out.append(Row(
        "conditions (41)-(43), lambdified numpy, per point", ours * 1e6, "us", ratio=peer / ours,
        self_peer=True,
        note=f"peer (self): sympy .subs on the derived relations, per point ({peer * 1e6:.0f} us); ratio = peer/ours; verdicts agree on {m} points: {agree}",
    ))
    return out


if __name__ == "__main__":
    for r in rows():
        print(r)
