"""Proven bounds (:func:`lyapforce.proof.proven_bounds`): time and gap on the UR5.

Rows:

* the default UR5 box (the default problem's workspace, elbow up), tolerance 5 %, budget
  60 s: wall time and the relative gaps of the proven λ_M and Φ to the attained (sampled)
  values; target: both gaps ≤ 5 % within 60 s on 2 cores. When the budget runs out first,
  the row shows the gaps of the best bounds proved by then (they are valid bounds).
* the same for boxes scaled about the default box's centre (edge factor in the name), to
  show how time and gap grow with the box size.

The peer ratio is proof time / sampled-estimate time (``compute_bounds`` with its defaults
on the same box), the cost of turning the estimate into a proof.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from _row import Row

from lyapforce.bounds import compute_bounds
from lyapforce.proof import ProofBudgetError, proven_bounds
from lyapforce.robots import ur5
from lyapforce.spec import default_problem

TOL = 0.05
TIME_LIMIT_S = 60.0
SCALES = (0.02, 0.05, 0.1, 0.25)


def _scaled(ws, s: float):  # noqa: ANN001, ANN202
    lo, hi = np.array(ws.lower), np.array(ws.upper)
    c = 0.5 * (lo + hi)
    return dataclasses.replace(ws, lower=tuple(c - s * (c - lo)), upper=tuple(c + s * (hi - c)))


def _row(robot, ws, label: str) -> Row:  # noqa: ANN001
    t0 = time.perf_counter()
    sampled = compute_bounds(robot, ws, show_progress=False)
    t_sampled = time.perf_counter() - t0
    t0 = time.perf_counter()
    try:
        p = proven_bounds(robot, ws, tol=TOL, time_limit=TIME_LIMIT_S, sampled=sampled)
        status = "within tol"
    except ProofBudgetError as exc:
        p = exc.partial
        status = "budget ran out"
    t = time.perf_counter() - t0 + t_sampled
    if p is None:
        return Row(label, t, "s", f"<= {TIME_LIMIT_S:g} s, gaps <= {100 * TOL:g} %", False,
                   note="budget ran out before any complete partition")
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
            f"{status}; {p.boxes} boxes; gap lambda_max {100 * p.gap_lambda_max:.2f} %, "
            f"phi {100 * p.gap_phi:.2f} %, lambda_min {100 * p.gap_lambda_min:.2f} %, "
            f"sigma {100 * p.gap_sigma_min_J:.2f} %; proven lambda_max {p.lambda_max:.4g} "
            f"(sampled {sampled.lambda_max:.4g}) kg, phi {p.phi:.4g} (sampled {sampled.phi:.4g}) kg"
        ),
    )


def rows() -> list[Row]:
    robot = ur5()
    ws = default_problem().workspace
    out = [_row(robot, _scaled(ws, s), f"proof UR5 box x{s:g}") for s in SCALES]
    out.append(_row(robot, ws, "proof UR5 default box"))
    return out
