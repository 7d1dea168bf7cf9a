"""Proven bounds (:func:`lyapforce.plant.proof.proven_bounds`): time and gap on the UR5.

Rows:

* the default UR5 box (the default problem's workspace, every branch, worst case),
  tolerance 5 %, budget 60 s: wall time, with the CPU time (this process and the forked
  branch workers: the machine may be shared), the relative gaps of the proven λ_M and Φ to
  the attained (sampled) values and the number of boxes; target: both gaps ≤ 5 % within
  60 s on 2 cores. When the budget runs out first, the row shows the gaps of the best bounds
  proved by then (valid bounds; the worst case over every branch's best bounds).
* the same for boxes scaled about the default box's centre (edge factor in the name), to
  show how time and gap grow with the box size.
* the cold compile time of the proof's compiled kernels: there are none (the interval
  arithmetic is python-flint's arb, a compiled C library), so the row says so.

The peer ratio is proof time / sampled-estimate time (``compute_bounds`` with its defaults
on the same box), the cost of turning the estimate into a proof.

Measured (2 cores shared with other jobs, load average 2.5-4; wall and CPU of the proof,
every branch): with the interval inverse of J, the ×0.1 box took 2390 boxes (CPU 17 s), the
×0.25 box ran out at 60 s (9918 boxes, Φ gap 85 %) and the default box ended at 60 s with
gaps λ_M 81 %, Φ 1019 %. With the second-order Taylor forms: ×0.1 396 boxes, ×0.25 2340
boxes, both within 5 %; the default box still ran out at 60 s (λ_M 6-20 %, Φ 14-98 %).
With each branch stopped at the worst case's extremes, one process per branch and the gap
target on λ_m, λ_M, Φ (σ_min(J) proved positive), on a quiet machine (load about 1): ×0.05
3.8 s (32 boxes), ×0.1 3.6 s (108), ×0.25 8.0 s (600), ×0.5 18.5 s (1722), the default box
34.7 s wall, 56 s CPU (4900 boxes), all within 5 % (default box: λ_M 3.27 %, Φ 5.00 %,
λ_m 5.00 %; σ_min(J) 30 %, not refined for).
"""

from __future__ import annotations

import dataclasses
import resource
import time

import numpy as np
from _row import Row

from lyapforce.plant.bounds import compute_bounds
from lyapforce.plant.proof import ProofBudgetError, proven_bounds
from lyapforce.plant.robots import ur5
from lyapforce.spec import default_problem

TOL = 0.05
TIME_LIMIT_S = 60.0
SCALES = (0.05, 0.1, 0.25, 0.5)


def _scaled(ws, s: float):  # noqa: ANN001, ANN202
    lo, hi = np.array(ws.lower), np.array(ws.upper)
    c = 0.5 * (lo + hi)
    return dataclasses.replace(ws, lower=tuple(c - s * (c - lo)), upper=tuple(c + s * (hi - c)))


def _cpu() -> float:
    """CPU seconds of this process and of its reaped children (the branch workers)."""
    me = resource.getrusage(resource.RUSAGE_SELF)
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + ch.ru_utime + ch.ru_stime


def _row(robot, ws, label: str) -> Row:  # noqa: ANN001
    t0 = time.perf_counter()
    sampled = compute_bounds(robot, ws, show_progress=False)
    t_sampled = time.perf_counter() - t0
    t0, c0 = time.perf_counter(), _cpu()
    try:
        p = proven_bounds(robot, ws, tol=TOL, time_limit=TIME_LIMIT_S, sampled=sampled)
        status = "within tol"
    except ProofBudgetError as exc:
        p = exc.partial
        status = "budget ran out"
    t = time.perf_counter() - t0 + t_sampled
    cpu = _cpu() - c0 + t_sampled
    if p is None:
        return Row(label, t, "s", f"<= {TIME_LIMIT_S:g} s, gaps <= {100 * TOL:g} %", False,
                   note=f"budget ran out before any complete partition; CPU {cpu:.1f} s")
    met = status == "within tol" and t <= TIME_LIMIT_S and max(p.gap_lambda_max, p.gap_phi) <= TOL
    return Row(
        label,
        t,
        "s",
        f"<= {TIME_LIMIT_S:g} s, gaps <= {100 * TOL:g} %",
        met,
        ratio=t / t_sampled,
        self_peer=True,
        note=(
            f"{status}; CPU {cpu:.1f} s; {p.boxes} boxes; gap lambda_max {100 * p.gap_lambda_max:.2f} %, "
            f"phi {100 * p.gap_phi:.2f} %, lambda_min {100 * p.gap_lambda_min:.2f} %, "
            f"sigma {100 * p.gap_sigma_min_J:.2f} %; proven lambda_max {p.lambda_max:.4g} "
            f"(sampled {sampled.lambda_max:.4g}) kg, phi {p.phi:.4g} (sampled {sampled.phi:.4g}) kg"
        ),
    )


def rows() -> list[Row]:
    robot = ur5()
    ws = default_problem().workspace
    out = [Row("proof compiled kernels, cold compile", 0.0, "s",
               note="none: the proof's interval arithmetic is python-flint's arb (compiled C)")]
    out += [_row(robot, _scaled(ws, s), f"proof UR5 box x{s:g}") for s in SCALES]
    out.append(_row(robot, ws, "proof UR5 default box"))
    return out
