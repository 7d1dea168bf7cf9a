"""Proven bounds (:func:`lyapforce.plant.proof.proven_bounds`): time and gap on the UR5.

Rows:

* the default UR5 box (the default problem's workspace, every branch, worst case),
  tolerance 5 %, budget 60 s: wall time, with the CPU time (this process and the forked
  branch workers: the machine may be shared), the relative gaps of the proven λ_M and Φ to
  the attained (sampled) values and the number of boxes; target: both gaps ≤ 5 % within
  60 s on 2 cores. When the budget runs out first, the row shows the gaps of the best bounds
  proved by then (valid bounds; the worst case over every branch's best bounds).
* the default box at a load of 4 (two busy-loop processes beside the proof's own): target,
  inside the default 120 s budget within the 5 % gaps (issue 23).
* the same for boxes scaled about the default box's centre (edge factor in the name), to
  show how time and gap grow with the box size.
* the cold compile time of the proof's compiled kernels: there are none (the interval
  arithmetic is python-flint's arb, a compiled C library), so the row says so.
* one branch (``right_down``, the costliest since the engine below) of the default box,
  proved with the batched midpoint-radius engine (``engine="batched"``, the default:
  :mod:`lyapforce.plant.mrforms`) and, as its peer, with the python-flint reference
  (``engine="arb"``, the chain's forms matrix by matrix, box by box): a **self-comparison**
  (the same search, the previous implementation), CPU time of this process, back to back.

* "proof 6-DOF" (issue 21): :func:`lyapforce.plant.proof6.proven_pose_bounds` on the UR5's
  whole arm over a 5 cm cube × ±0.05 rad pose box round p = (0.4, 0, 0.15) m (the centre
  region of ``examples/ur5_6dof.toml``), R₀ = (π, 0, 0), L = 0.1 m, e_max = 0.025 m, on the
  branch ``left_up_noflip`` and ``worst``; tolerance 10 %, budget 300 s (the issue's target:
  within 10 % in ≤ 300 s). The note gives the gaps of the bounds proved, or why there are none.
  Measured 2026-12-25 on a quiet machine, back to back: before the pencil test on 6×6 forms
  and the 6-variable products by parts, 7679 boxes, λ_M within 58 %, Φ 5.6 times the sampled
  value, σ_min(J_x) within 89 %, λ_m not bounded away from 0; with them (and the eigenvalue,
  σ_min and Frobenius bounds of the whole batch at once), 15 743 boxes, λ_m within 2.3 %, λ_M
  26 %, Φ 2.35 times, σ 72 % (a self-comparison). (An earlier session
  recorded about 26 000 boxes for the former code on another machine; this machine gives
  7679 for it.) Not met. Later that day on a faster host, back to back: with the batch's
  series in floats, C-ordered products and Φ's stacked-norm bound (``mrforms.phi_stack_many``),
  50 943 boxes, λ_m within 2.4 %, λ_M 8.3 %, Φ 25 %, σ 57 %; without the stacked bound 53 503
  boxes, Φ 31 % (the same search otherwise: a self-comparison). Met for λ_m and λ_M, not for Φ.
  The two smaller boxes of :data:`POSE_SMALL` (rows before it) closed at 10 %: 1 cm × ±5 mrad in
  13.2 s (991 boxes), 2.5 cm × ±25 mrad in 182.9 s (28 333 boxes), measured the same day.
  At the edge since the forms' inverse keeps the signs of ``Z L_k`` and ∂B/∂x is formed with
  ``B (∂J/∂x J⁻¹)`` (the remainder of ∂B/∂x had been 2.6-8.7 times its linear part on the
  boxes holding the search up): ``python benchmarks/run.py proof`` on 2026-12-25, quiet
  machine, ``left_up_noflip`` met in 239 s, 52 711 boxes, λ_m within 9.9 %, λ_M 7.0 %, Φ 10 %,
  σ 76 %; the same row an hour later, the host slower (6.5 ms a box against 4.5), not met:
  300 s, 46 079 boxes, Φ 10.5 %; with the S⁵ covering no longer held back by σ_min(J_x)'s gap
  (six joints), back to back on that host: 227 s, 21 297 boxes, against 302 s, 52 711 boxes
  (this row, run again half an hour later: met, 271 s, 21 297 boxes);
  1 cm × ±5 mrad 7.1 s (809 boxes), 2.5 cm × ±25 mrad 75 s (16 625 boxes). ``worst`` (each
  reaching branch a proof of its own, two at a time) is not met: 300 s, λ_M 18.5 %, Φ 76 %. (The row
  passes a box budget of 10⁷ so that the time limit decides: the default 20 000 boxes ended an
  earlier run at 275 s.)
* "proof 6-DOF estimate" (:func:`_row6_scaling`): not a proof run. The ∂B/∂x enclosures of
  the second-order forms (and of the first-order balls) on small joint boxes against the true
  spread, and the box count and time a uniform refinement of the branch image's hull would take
  for Φ within 10 % on the same pose box. Measured 2026-12-25: forms c = 1.38 at 2.5 mrad, 1.46
  at 5 mrad, 2.1 at 10 mrad (balls: about 130 times); later that day, with the inverse's signed
  products, 1.23, 1.41 and 1.57, the goal radius at h ≈ 15 mrad, 1.9·10⁵ boxes at 4 ms: an estimate
  of 378 s. Before: the goal radius was reached at h ≈ 12.5 mrad,
  about 5.6·10⁵ boxes at 8-17 ms each (8 on a quiet machine): 40-80 min on 2 cores for the uniform
  count, against the 300 s budget.

The peer ratio of the box rows is proof time / sampled-estimate time (``compute_bounds``
with its defaults on the same box), the cost of turning the estimate into a proof, also a
self-comparison. Every row's note gives the machine's load average (1 min) before and after
it ran: the machine may be shared, and the proof's targets are for a quiet machine
(≤ 10 s wall) and for a load of 4 (inside the default 120 s budget).

Measured 2026-12-24 (session 13, ``python benchmarks/run.py``, nothing else running, load
1.1 before the row): the default box 4.71 s wall, 8.0 s CPU (5072 boxes, λ_M 2.61 %, Φ 5.00 %,
λ_m 3.86 %), and 6.85 s at load 4: both targets met. Interleaved by-hand runs of the same
row the same hour gave 4.1-7.4 s (the host's speed varies; CPU 6.6-7.6 s). The session's
changes: φ's ascent (a guide) batched per batch of boxes (one stacked ``eigh`` a step instead
of one call a box: 10532 calls -> 1581 on ``left_up``), 64 open boxes split together instead
of 32 (enclosures 476 -> 384 µs a box in one process, interleaved) and an in-place ``_mm``;
the same boxes and bounds on every branch. The ``bounds --robot ur5 --proof`` command adds
its imports and output, about 1 s.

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

With the chain's forms evaluated matrix by matrix (issue 23), on a machine shared by other
sessions (load 6-13, so CPU seconds are the comparable number; interleaved runs), the branch
``left_up`` of the default box (2227 boxes, same bounds to 4 digits): 20.5, 22.1, 18.7 s CPU
against 36.1, 33.7, 29.6 s entry by entry, 0.61 of it (1.6x). The whole default box
(``bounds --robot ur5 --proof --json``, default 120 s budget) ran out of the budget at loads
7-14 with either (35 s CPU for 3028 boxes against 61 s for 3196); with ``--time-limit 900``
it finished within 5 % in 125 s wall, 69 s CPU and 190 s, 78 s CPU (5038 boxes) against
173 s, 106 s CPU and 219 s, 99 s CPU (5032 boxes) entry by entry (load 6-9, two interleaved
rounds; the command's CPU includes the sampled estimate and the joint-box construction,
which did not change). So the quiet-machine target
(≤ 10 s wall, about 4 ms CPU a box over the ~4900 boxes on 2 cores) stayed open: a box cost
about 8-9 ms CPU, of which the forms' chain 37 %, the operational-space forms
(``_operational``) 18 %, the inverse-free eigenvalue tests 17 % (a py-spy sample: arb
arithmetic 33 %, interpreted Python 27 % + runtime 8 %, python-flint wrappers 17 %, numpy 14 %).

The batched engine (issue 23, :mod:`lyapforce.plant.mrforms`): the branch and bound splits up
to ``proof.BATCH`` (then 32) open boxes at once and evaluates their children's second-order forms,
``B``, ``D_i``, the first eigenvalue, σ_min(J) and Frobenius-φ bounds, the pencil test and the
sphere covering in float64 numpy arrays with a batch axis, every rounding error bounded
(midpoint-radius arithmetic, round to nearest: the module docstring states the bounds; the
tests check each against exact rationals). Also fixed: the orthogonality defect η of the
mean-value eigenvalue bound was ``inf`` whenever a ball of ``VᵀV − I`` straddled 0 (its square
root was not finite), so that bound gave up on many boxes. Measured on the whole default box
(``LYAPFORCE_CACHE=off bounds --robot ur5 --proof --json``; before = main at 36dce9c,
interleaved rounds, the machine shared by other sessions, so CPU seconds are the comparable
number): before 57.6-83.5 s CPU (5038 boxes; 37.5 s wall at load 0.1 -> 1.4 before the other
sessions started, 50-59 s at load 2-4.8); after (each branch proof also reusing its entry of
the worst case's sampled estimate) 18.2 s CPU, 11.8-15.6 s wall at load 2.8-3.3 (5072 boxes,
λ_m 3.8 %, λ_M 2.6 %, Φ 5.0 % gaps against 4.9, 3.7, 5.0 % before); with the sampled
estimates cached (the default) 13.8-14.2 s CPU. The branch ``right_down`` alone: 1909 boxes,
4.0-5 s CPU (arb engine: 18-20 s, 1879 boxes), about 2-2.6 ms a box. The quiet-machine wall
time could not be measured (other sessions kept the load at 1-5); from the CPU seconds, about
7-9 s on two free cores.
"""

from __future__ import annotations

import dataclasses
import os
import resource
import time

import numpy as np
from _row import Row, Spinners

from lyapforce.plant import proof
from lyapforce.plant.bounds import compute_bounds
from lyapforce.plant.proof import DEFAULT_TIME_LIMIT, ProofBudgetError, proven_bounds
from lyapforce.plant.robots import ur5
from lyapforce.spec import default_problem

TOL = 0.05
TIME_LIMIT_S = 60.0
SCALES = (0.05, 0.1, 0.25, 0.5)
#: The proof's wall-time target on a quiet machine (issue 23), s.
QUIET_TARGET_S = 10.0
#: Below this 1-min load average the machine counts as quiet for the target.
QUIET_LOAD = 1.5
#: The branch timed against the arb engine (the costliest on the default box).
PEER_BRANCH = "right_down"


def _load() -> float:
    return os.getloadavg()[0]


def _scaled(ws, s: float):  # noqa: ANN001, ANN202
    lo, hi = np.array(ws.lower), np.array(ws.upper)
    c = 0.5 * (lo + hi)
    return dataclasses.replace(ws, lower=tuple(c - s * (c - lo)), upper=tuple(c + s * (hi - c)))


def _cpu() -> float:
    """CPU seconds of this process and of its reaped children (the branch workers)."""
    me = resource.getrusage(resource.RUSAGE_SELF)
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + ch.ru_utime + ch.ru_stime


def _wait_quiet(max_s: float = 120.0) -> float:
    """Wait (at most ``max_s``) for the 1-min load average to fall below :data:`QUIET_LOAD`,
    so that the quiet-machine row is measured on a quiet machine when nothing else runs;
    the seconds waited."""
    t0 = time.perf_counter()
    while _load() >= QUIET_LOAD and time.perf_counter() - t0 < max_s:
        time.sleep(5.0)
    return time.perf_counter() - t0


def _row(robot, ws, label: str, time_limit: float = TIME_LIMIT_S, quiet_target: bool = False) -> Row:  # noqa: ANN001
    load0 = _load()
    t0 = time.perf_counter()
    sampled = compute_bounds(robot, ws, show_progress=False)
    t_sampled = time.perf_counter() - t0
    t0, c0 = time.perf_counter(), _cpu()
    try:
        p = proven_bounds(robot, ws, tol=TOL, time_limit=time_limit, sampled=sampled)
        status = "within tol"
    except ProofBudgetError as exc:
        p = exc.partial
        status = "budget ran out"
    t = time.perf_counter() - t0 + t_sampled
    cpu = _cpu() - c0 + t_sampled
    load = f"load {load0:.1f} -> {_load():.1f}"
    # the quiet-machine target only counts on a quiet machine; otherwise the budget's
    limit = QUIET_TARGET_S if quiet_target and load0 < QUIET_LOAD else time_limit
    target = (f"<= {QUIET_TARGET_S:g} s quiet, <= {time_limit:g} s loaded; gaps <= {100 * TOL:g} %"
              if quiet_target else f"<= {time_limit:g} s, gaps <= {100 * TOL:g} %")
    if p is None:
        return Row(label, t, "s", target, False,
                   note=f"budget ran out before any complete partition; CPU {cpu:.1f} s; {load}")
    met = status == "within tol" and t <= limit and max(p.gap_lambda_max, p.gap_phi) <= TOL
    return Row(
        label,
        t,
        "s",
        target,
        met,
        ratio=t / t_sampled,
        self_peer=True,
        note=(
            f"peer: the sampled estimate (self); {load}; judged against {limit:g} s; "
            f"{status}; CPU {cpu:.1f} s; {p.boxes} boxes; gap lambda_max {100 * p.gap_lambda_max:.2f} %, "
            f"phi {100 * p.gap_phi:.2f} %, lambda_min {100 * p.gap_lambda_min:.2f} %, "
            f"sigma {100 * p.gap_sigma_min_J:.2f} %; proven lambda_max {p.lambda_max:.4g} "
            f"(sampled {sampled.lambda_max:.4g}) kg, phi {p.phi:.4g} (sampled {sampled.phi:.4g}) kg"
        ),
    )


def _one_branch(robot, ws, engine: str) -> tuple[float, float, int]:  # noqa: ANN001
    """CPU and wall seconds and boxes of the proof of one branch (this process only)."""
    ws = dataclasses.replace(ws, branch=PEER_BRANCH)
    sampled = compute_bounds(robot, ws, show_progress=False)
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        p = proven_bounds(robot, ws, tol=TOL, time_limit=600.0, sampled=sampled, engine=engine)
    except ProofBudgetError as exc:
        p = exc.partial
    return time.process_time() - c0, time.perf_counter() - t0, (p.boxes if p is not None else -1)


def _branch_row(robot, ws) -> Row:  # noqa: ANN001
    load0 = _load()
    cpu_new, wall_new, n_new = _one_branch(robot, ws, "batched")
    cpu_old, wall_old, n_old = _one_branch(robot, ws, "arb")
    return Row(
        f"proof UR5 default box, branch {PEER_BRANCH}, CPU",
        cpu_new,
        "s",
        ratio=cpu_new / cpu_old,
        self_peer=True,
        note=(
            f"peer: the arb engine, box by box, the previous implementation (self); "
            f"load {load0:.1f} -> {_load():.1f}; batched {cpu_new:.1f} s CPU ({wall_new:.1f} s wall, "
            f"{n_new} boxes, {1000 * cpu_new / max(n_new, 1):.2f} ms a box), arb {cpu_old:.1f} s CPU "
            f"({wall_old:.1f} s wall, {n_old} boxes)"
        ),
    )


#: The 6-DOF row's pose box (issue 21): a 5 cm cube × ±0.05 rad round the centre of
#: examples/ur5_6dof.toml's box, R₀ = (π, 0, 0) (tool pointing down), L = 0.1 m.
POSE_CENTRE = (0.4, 0.0, 0.15)
POSE_HALF_M = 0.025
POSE_HALF_RAD = 0.05
POSE_E_MAX = 0.025
#: The 6-DOF proof's budget and gap target (issue 21), s and relative.
POSE_TIME_LIMIT_S = 300.0
POSE_TOL = 0.10
POSE_BRANCH = "left_up_noflip"
#: A box budget the 300 s run cannot reach (the time limit decides, as the target says).
POSE_MAX_BOXES = 10_000_000


#: Smaller pose boxes round the same centre (half-widths m, rad) that the README quotes as
#: closing at the 10 % target: a 1 cm cube × ±5 mrad and a 2.5 cm cube × ±25 mrad.
POSE_SMALL = ((0.005, 0.005), (0.0125, 0.025))


def _pose_box(branch: str, half_m: float = POSE_HALF_M, half_rad: float = POSE_HALF_RAD):  # noqa: ANN202
    from lyapforce.spec import OperationalCoordinates, PoseBox, Workspace

    c = np.array(POSE_CENTRE)
    e_max = POSE_E_MAX if half_m == POSE_HALF_M else half_m
    ws = Workspace(lower=tuple(c - half_m), upper=tuple(c + half_m), e_max=e_max, branch=branch)
    coords = OperationalCoordinates(reference_orientation=(np.pi, 0.0, 0.0), length_scale=0.1)
    return PoseBox(ws, (-half_rad,) * 3, (half_rad,) * 3, coords)


def _row6(branch: str, half_m: float = POSE_HALF_M, half_rad: float = POSE_HALF_RAD) -> Row:
    """``proven_pose_bounds`` on the 6-DOF pose box: wall time, gaps, boxes (or where it stopped)."""
    from lyapforce.plant.operational import ur5_arm6
    from lyapforce.plant.proof6 import proven_pose_bounds

    box = _pose_box(branch, half_m, half_rad)
    arm = ur5_arm6().with_coordinates(box.coordinates)
    load0 = _load()
    t0, c0 = time.perf_counter(), _cpu()
    try:
        p = proven_pose_bounds(arm, box, tol=POSE_TOL, time_limit=POSE_TIME_LIMIT_S, max_boxes=POSE_MAX_BOXES)
        status, why = "within tol", ""
    except ProofBudgetError as exc:
        p, status, why = exc.partial, "budget ran out", str(exc).split(";")[0]
    except proof.ProofError as exc:
        p, status, why = None, type(exc).__name__, str(exc)
    t, cpu = time.perf_counter() - t0, _cpu() - c0
    label = f"proof 6-DOF UR5 {200 * half_m:g} cm cube x ±{half_rad:g} rad, {branch}"
    target = f"<= {POSE_TIME_LIMIT_S:g} s, gaps <= {100 * POSE_TOL:g} %"
    load = f"load {load0:.1f} -> {_load():.1f}"
    if p is None:
        return Row(label, t, "s", target, False, note=f"{status}: {why[:300]}; CPU {cpu:.1f} s; {load}")
    lam_min = (f"lambda_min {100 * p.gap_lambda_min:.3g} %" if p.lambda_min_bounded
               else "lambda_min not yet bounded away from 0")
    met = status == "within tol" and t <= POSE_TIME_LIMIT_S and p.within_tol
    return Row(
        label, t, "s", target, met,
        note=(f"{status}; CPU {cpu:.1f} s; {load}; {p.boxes} boxes, {p.face_pieces} face pieces; gaps "
              f"lambda_max {100 * p.gap_lambda_max:.3g} %, phi {100 * p.gap_phi:.3g} %, {lam_min}, sigma "
              f"{100 * p.gap_sigma_min_J:.3g} %; proven lambda_max {p.lambda_max:.4g} kg, phi {p.phi:.4g} kg"),
    )


#: Joint-box half-widths (rad) at which the 6-DOF enclosures are measured against the true spread.
SCALING_HALF_WIDTHS = (0.0025, 0.005, 0.01)
#: The Φ gap the 6-DOF estimate aims at (the target's 10 %), as enclosure radius / max |∂B/∂x_i| entry.
SCALING_GAP = 0.10


def _row6_scaling() -> Row:
    """How many joint boxes the 6-DOF proof would need on the benchmark's pose box: an estimate
    from measured enclosures, not a proof run.

    On joint boxes of half-width h round the branch's solution at the pose box centre, the
    radius of the ∂B/∂x enclosure (largest entry) of the second-order forms of
    :func:`lyapforce.plant.mrforms6.forms6_batch` (the default engine) is measured against the
    true half-spread of ∂B/∂x over the box (300 random points, largest entry) and against the
    largest entry of ∂B/∂x (the scale of Φ); the first-order balls of
    :meth:`lyapforce.plant.proof6.PoseEvaluator.enclose` are measured beside them. A box gives Φ
    within ``SCALING_GAP`` when its radius is at most ``SCALING_GAP`` times that scale: the
    largest such h on the grid gives the box count, the product over the joints of the branch
    image's width (:meth:`_Arm6Plant._image_hull`, the IK at the box centre and its 64 corners)
    over the box edge 2h, and the time, that count times the measured time of one box of a
    batch of 64 in forms, over 2 cores. This counts a uniform refinement of the image's hull:
    the search refines only where the bounds need it, and drops the boxes outside the image,
    but also contracts and splits boxes (not counted).
    """
    from lyapforce.plant import mrforms6
    from lyapforce.plant.operational import ur5_arm6
    from lyapforce.plant.proof6 import _Arm6Plant

    box = _pose_box(POSE_BRANCH)
    arm = ur5_arm6().with_coordinates(box.coordinates)
    plant = _Arm6Plant(arm, POSE_BRANCH, box)
    qc, qmin, qmax = plant._image_hull()
    widths = qmax - qmin
    pe = plant.pe
    L = float(arm.L)
    rng = np.random.default_rng(0)
    D = np.array([arm._point_data(qc + rng.uniform(-0.5, 0.5, 6) * widths)[3] for _ in range(300)])
    scale = float(np.max(np.abs(D)))
    goal = SCALING_GAP * scale
    rows, best = [], None
    for h in SCALING_HALF_WIDTHS + (0.0125, 0.015):
        out = mrforms6.forms6_batch(pe.ev, qc[:, None], np.full((6, 1), h), pe.R0t, L)
        rad = max(float(F.enclosure_parts()[1].max()) for F in out["D"]) if out["ctx"].ok[0] else float("inf")
        e = pe.enclose(qc - h, qc + h)
        rad1 = (max(float(d[i, j].rad()) for d in e.D for i in range(6) for j in range(6))
                if e is not None else float("inf"))
        Dh = np.array([arm._point_data(qc + rng.uniform(-h, h, 6))[3] for _ in range(300)])
        spread = float(np.max((Dh.max(axis=0) - Dh.min(axis=0)) / 2))
        rows.append((h, rad, rad1, spread))
        if rad <= goal:
            best = h
    N = 64
    qcs = qc[:, None] + rng.uniform(-0.02, 0.02, (6, N))
    t0 = time.perf_counter()
    mrforms6.forms6_batch(pe.ev, qcs, np.full((6, N), 0.01), pe.R0t, L)
    t_box = (time.perf_counter() - t0) / N
    count = float(np.prod(np.maximum(widths / (2.0 * best), 1.0))) if best is not None else float("inf")
    t_est = count * t_box / 2.0
    ratios = "; ".join(f"h {1e3 * h:g} mrad: forms {r:.3g} (c = {r / sp:.2f}), balls {r1:.3g}, true {sp:.3g}"
                       for h, r, r1, sp in rows)
    return Row(
        f"proof 6-DOF estimate: boxes for Phi within {100 * SCALING_GAP:g} % ({POSE_BRANCH}, second-order forms)",
        t_est, "s (estimate)", f"<= {POSE_TIME_LIMIT_S:g} s", t_est <= POSE_TIME_LIMIT_S,
        note=(f"not a proof run: dB/dx enclosure radius (kg/m, largest entry) against the true half-spread, "
              f"{ratios}; largest entry {scale:.3g}, goal radius {goal:.3g}; largest h on the grid within it "
              f"{'none' if best is None else f'{1e3 * best:g} mrad'}: {count:.2g} boxes (uniform refinement of the "
              f"image's hull) x {1e3 * t_box:.1f} ms a box in forms (batch of {N}) / 2 cores; image widths "
              f"{np.round(widths, 3).tolist()} rad"),
    )


def rows() -> list[Row]:
    robot = ur5()
    ws = default_problem().workspace
    out = [Row("proof compiled kernels, cold compile", 0.0, "s",
               note="none: the proof's arithmetic is numpy (the batched midpoint-radius engine) and "
                    "python-flint's arb (compiled C); nothing is compiled at run time")]
    out += [_row(robot, _scaled(ws, s), f"proof UR5 box x{s:g}") for s in SCALES]
    _wait_quiet()  # the rows above raise the 1-min load average: the quiet target needs it to settle
    out.append(_row(robot, ws, "proof UR5 default box", DEFAULT_TIME_LIMIT, quiet_target=True))
    with Spinners(2):  # load 4: two busy loops beside the proof's own processes
        loaded = _row(robot, ws, "proof UR5 default box at load 4 (two busy-loop processes beside it)",
                      DEFAULT_TIME_LIMIT)
    out.append(dataclasses.replace(loaded, target=f"inside the default {DEFAULT_TIME_LIMIT:g} s budget, gaps <= "
                                                  f"{100 * TOL:g} %"))
    out.append(_branch_row(robot, ws))
    out += [_row6(POSE_BRANCH, hm, hr) for hm, hr in POSE_SMALL]
    out += [_row6(POSE_BRANCH), _row6(proof.WORST), _row6_scaling()]
    return out
