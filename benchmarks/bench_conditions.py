"""Throughput of :func:`lyapforce.analysis.conditions.check_many` (targets: >= 1e6 gain sets per second
at 1e6 sets; >= 2e6 sets/s at 1e7 sets with peak working memory <= 300 MB).

Rows:

- ``check_many`` on 1e7 random gain sets in a fresh subprocess (its default chunks): sets per
  second of CPU time and of wall time, and its peak memory by ``tracemalloc`` in a second
  subprocess: the working memory above the inputs and the results (what the chunks bound; the
  target), and the results themselves (12 arrays of 1e7 entries, ~1 GB, which any caller of a
  1e7-set evaluation holds) with the process's ``ru_maxrss``. Peer (self): the same call with
  ``chunk=None`` (one pass, the previous behaviour) in its own subprocess; ratio = its CPU
  time / ours, and the verdicts of the two are compared on every set.

- ``check_many`` on 1e6 random gain sets (point-mass bounds, with λ_m): the full verdict —
  window, ρ rule, slacks, closed-form eigenvalues of every certificate block, margins.
  Best of 3. Peer: the scalar :func:`~lyapforce.analysis.conditions.check` in a Python loop (6×6
  ``eigvalsh`` certificate per set, 300 sets, scaled); ratio = peer time / ours per set.
  The verdicts are compared on the peer's sets.
- the literal certificate in batch: ``numpy.linalg.eigvalsh`` on stacked 6×6 / 2×2 blocks for
  1e5 sets, against the closed-form 2×2 eigenvalues check_many uses; ratio = eigvalsh / ours.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from _row import Row

from lyapforce import Gains, PlantBounds
from lyapforce.analysis.conditions import check, check_many

TARGET = 1e6
BOUNDS = dict(lambda_max=6.0, phi=4.0, lambda_min=2.0)


def _sets(n: int, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    return (
        rng.uniform(100, 5000, n),
        rng.uniform(10, 500, n),
        rng.uniform(0, 5, n),
        rng.uniform(0.5, 50, n),
    )


_BIG = """
import json, resource, sys, time, tracemalloc
import numpy as np
from lyapforce.analysis.conditions import check_many
n, chunk, trace = int(sys.argv[1]), sys.argv[2], sys.argv[3] == "1"
rng = np.random.default_rng(0)
kp, kd = rng.uniform(100, 5000, n), rng.uniform(10, 500, n)
kf, ki = rng.uniform(0, 5, n), rng.uniform(0.5, 50, n)
kw = dict(lambda_max=6.0, phi=4.0, lambda_min=2.0)
check_many(kp[:10], kd[:10], kf[:10], ki[:10], **kw)  # lambdify warm-up
if chunk != "default":  # "none": one pass; else a number of sets
    kw["chunk"] = None if chunk == "none" else int(chunk)
if trace:
    tracemalloc.start()
t0, c0 = time.perf_counter(), time.process_time()
res = check_many(kp, kd, kf, ki, **kw)
wall, cpu = time.perf_counter() - t0, time.process_time() - c0
out = dict(wall=wall, cpu=cpu, maxrss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3,
           certified=float(res.certified.mean()), digest=int(np.packbits(res.certified).sum()))
if trace:
    cur, peak = tracemalloc.get_traced_memory()
    out.update(result_mb=cur / 1e6, transient_mb=(peak - cur) / 1e6)
else:
    np.save(sys.argv[4], res.certified)
print(json.dumps(out))
"""


def _big(n: int, chunk: str, trace: bool, verdicts: Path) -> dict:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    env["PYTHONPATH"] = str(Path(__file__).resolve().parents[1]) + os.pathsep + env.get("PYTHONPATH", "")
    p = subprocess.run(
        [sys.executable, "-c", _BIG, str(n), chunk, "1" if trace else "0", str(verdicts)],
        capture_output=True, text=True, env=env, check=True,
    )
    return json.loads(p.stdout.strip().splitlines()[-1])


def _big_rows() -> list[Row]:
    import tempfile

    n = 10_000_000
    with tempfile.TemporaryDirectory() as tmp:
        ours = _big(n, "default", False, Path(tmp) / "ours.npy")
        mem = _big(n, "default", True, Path(tmp) / "unused.npy")
        one = _big(n, "none", False, Path(tmp) / "one.npy")
        agree = bool(np.array_equal(np.load(Path(tmp) / "ours.npy"), np.load(Path(tmp) / "one.npy")))
    cpu_rate, wall_rate = n / ours["cpu"], n / ours["wall"]
    return [
        Row(
            "check_many at 1e7 sets, chunked (CPU time)",
            cpu_rate,
            "sets/s",
            ">= 2e+06 sets/s",
            cpu_rate >= 2e6,
            one["cpu"] / ours["cpu"],
            f"self: peer = the same call with chunk=None ({n / one['cpu']:.3g} sets/s CPU, "
            f"maxrss {one['maxrss_mb']:.0f} MB); ratio = peer CPU / ours; wall {wall_rate:.3g} sets/s "
            f"(loaded machine); verdicts agree on all 1e7: {agree}",
            self_peer=True,
        ),
        Row(
            "check_many at 1e7 sets: peak working memory",
            mem["transient_mb"],
            "MB",
            "<= 300 MB",
            mem["transient_mb"] <= 300,
            None,
            f"tracemalloc peak above inputs and results; the results themselves {mem['result_mb']:.0f} MB, "
            f"inputs {4 * 8 * n / 1e6:.0f} MB, process maxrss {ours['maxrss_mb']:.0f} MB "
            f"(one pass: {one['maxrss_mb']:.0f} MB)",
        ),
    ]


def rows() -> list[Row]:
    rng = np.random.default_rng(0)
    n = 1_000_000
    kp, kd, kf, ki = _sets(n, rng)
    check_many(kp[:10], kd[:10], kf[:10], ki[:10], **BOUNDS)  # lambdify warm-up
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        res = check_many(kp, kd, kf, ki, **BOUNDS)
        best = min(best, time.perf_counter() - t0)
    rate = n / best

    m = 300
    b = PlantBounds(**BOUNDS)
    t0 = time.perf_counter()
    verdicts = [check(Gains(kp[i], kd[i], kf[i], ki[i]), b).certified for i in range(m)]
    peer = (time.perf_counter() - t0) / m
    agree = bool(np.array_equal(np.array(verdicts), res.certified[:m]))
    out = [
        Row(
            "check_many: verdict + margins per gain set",
            rate,
            "sets/s",
            f">= {TARGET:.0e} sets/s",
            rate >= TARGET,
            peer * rate,
            f"{n:.0e} sets, best of 3 ({best:.3f} s wall), {100 * res.certified.mean():.1f}% certified; peer: scalar "
            f"check() loop ({peer * 1e6:.0f} us/set, 6x6 eigvalsh); ratio = peer/ours; verdicts agree on {m}: {agree}",
            self_peer=True,
        )
    ]

    # the certificate's eigenvalues: closed-form 2x2 (ours) vs stacked eigvalsh (literal)
    n2 = 100_000
    rho = res.rho[:n2]
    t0 = time.perf_counter()
    ours = check_many(kp[:n2], kd[:n2], kf[:n2], ki[:n2], **BOUNDS, rho=rho)
    t_ours = time.perf_counter() - t0
    t0 = time.perf_counter()
    I3 = np.eye(3)
    a = kd[:n2] - rho * (BOUNDS["lambda_max"] + BOUNDS["phi"] / 2)
    Q = np.empty((n2, 2, 2))
    Q[:, 0, 0], Q[:, 0, 1], Q[:, 1, 0], Q[:, 1, 1] = a, -rho * kd[:n2] / 2, -rho * kd[:n2] / 2, rho * kp[:n2]
    ev_q = np.linalg.eigvalsh(np.einsum("nij,kl->nikjl", Q, I3).reshape(n2, 6, 6))
    P = np.empty((n2, 2, 2))
    lM = BOUNDS["lambda_max"]
    P[:, 0, 0], P[:, 0, 1], P[:, 1, 0], P[:, 1, 1] = lM, -rho * lM, -rho * lM, kp[:n2]
    ev_p = np.linalg.eigvalsh(np.einsum("nij,kl->nikjl", P, I3).reshape(n2, 6, 6))
    S = np.empty((n2, 2, 2))
    S[:, 0, 0], S[:, 0, 1], S[:, 1, 0], S[:, 1, 1] = rho * ki[:n2], ki[:n2], ki[:n2], 1 + kf[:n2]
    ev_s = np.linalg.eigvalsh(S)
    t_lit = time.perf_counter() - t0
    mu_err = float(np.max(np.abs(ev_q[:, 0] - ours.dissipation) / np.maximum(1.0, np.abs(ev_q[:, -1]))))
    pos = (ev_q[:, 0] > 0) & (ev_p[:, 0] > 0) & (ev_s[:, 0] > 0)
    out.append(
        Row(
            "certificate eigenvalues, closed-form 2x2 (in check_many)",
            n2 / t_ours,
            "sets/s",
            ratio=t_lit / t_ours,
            note=f"peer: stacked numpy eigvalsh of the 6x6 Q38(x)I3, P40_xe(x)I3 and 2x2 P40_s ({n2 / t_lit:.3g} sets/s, "
            f"without window/margins); ratio = peer/ours; max |Δμ|/max|λ| = {mu_err:.1e}; "
            f"positivity agrees: {bool(np.mean(pos == ours.certified) > 0.999)}",
        )
    )
    out.extend(_big_rows())
    return out


if __name__ == "__main__":
    for r in rows():
        print(r)
