"""Bound-search speed: λ_m, λ_M, Φ of the UR5 over the default workspace.

Rows:

* ``compute_bounds`` on the UR5 default workspace (27 structured + 512 Sobol points,
  refinement on) on one IK branch (``left_up``), model already loaded: wall time, target
  < 2 s. Peer: the same search with ∂B/∂x by central finite differences through the inverse
  kinematics (what one does without Pinocchio's derivatives: 6 extra IK solves and B
  evaluations per point); ratio = peer / ours, the largest relative difference of
  (λ_m, λ_M, Φ) in the note.
* the same with the default ``branch = "worst"``: all four UR5 branches bounded, worst case
  kept; target < 8 s (four single-branch searches and one seed sweep at the centre); ratio =
  worst / one branch.
* exact ∂B/∂x at one configuration (:meth:`Robot.dB_dx`) against the same central
  differences; ratio = finite differences / exact, the relative error in the note.
* φ(x) = max over unit e of ‖Σ e_i ∂B/∂x_i‖ for all sample points, vectorised
  (:func:`lyapforce.plant.bounds.phi_unit`) against a per-point Python loop over the same
  directions and ascent; ratio = loop / vectorised.

* 6-DOF (issue 21): ``compute_pose_bounds`` of the whole 6-joint UR5 over the pose box of
  ``examples/ur5_6dof.toml`` (10 cm × 10 cm × 6 cm × ±0.15 rad, 589 points + refinement), worst
  over the eight branches (forked, one process per core): wall time, target ≤ 5 s; ratio =
  worst / one branch (the project against itself), the CPU of one branch in the note.

Each timing is the best of a few repetitions.
"""

from __future__ import annotations

import types

import numpy as np
from _row import Row, best_of

from lyapforce.plant.bounds import DEFAULT_DIRECTIONS, _half_sphere, compute_bounds, phi_unit
from lyapforce.plant.robots import ur5
from lyapforce.spec import default_problem

TARGET_WORST_S = 8.0
TARGET_6DOF_S = 5.0

TARGET_S = 2.0
H = 1e-6  # m, central-difference step



def _best(fn, repeat: int = 3) -> tuple[float, object]:
    return best_of(fn, repeat)


def _fd_dB(robot, q: np.ndarray) -> np.ndarray:
    """∂B/∂x_i by central differences of B(ik(x ± h e_i))."""
    x = robot.fk(q)
    D = np.empty((3, 3, 3))
    for i in range(3):
        e = np.zeros(3)
        e[i] = H
        qp = robot.ik(x + e, branch=robot.branch_of(q), q_guess=q)
        qm = robot.ik(x - e, branch=robot.branch_of(q), q_guess=q)
        D[i] = (robot.operational(qp).B - robot.operational(qm).B) / (2 * H)
    return D


def _fd_robot():
    """A UR5 whose internal point evaluation uses finite-difference ∂B/∂x."""
    robot = ur5()
    exact = robot._point_data

    def point_data(self, q):  # noqa: ANN001, ANN202
        J, Jinv, B, _dB, dJx = exact(q)
        return J, Jinv, B, _fd_dB(self, q), dJx

    robot._point_data = types.MethodType(point_data, robot)
    return robot


def _phi_loop(D: np.ndarray) -> np.ndarray:
    """The same φ search as phi_unit, one point at a time in Python."""
    dirs = _half_sphere(DEFAULT_DIRECTIONS)
    out = np.empty(len(D))
    for p, Dp in enumerate(D):
        vals = [np.abs(np.linalg.eigvalsh(np.einsum("i,ijk->jk", d, Dp))).max() for d in dirs]
        e = dirs[int(np.argmax(vals))]
        best = 0.0
        for _ in range(30):
            lam, vec = np.linalg.eigh(np.einsum("i,ijk->jk", e, Dp))
            v = vec[:, int(np.argmax(np.abs(lam)))]
            w = np.einsum("j,ijk,k->i", v, Dp, v)
            nw = float(np.linalg.norm(w))
            if nw <= best * (1 + 1e-13):
                break
            best, e = nw, w / nw
        out[p] = np.abs(np.linalg.eigvalsh(np.einsum("i,ijk->jk", e, Dp))).max()
    return out


def rows() -> list[Row]:
    from dataclasses import replace

    ws_worst = default_problem().workspace
    ws = replace(ws_worst, branch="left_up")
    robot = ur5()
    compute_bounds(robot, ws, show_progress=False)  # warm-up (imports, caches)
    t_ours, ours = _best(lambda: compute_bounds(robot, ws, show_progress=False))
    t_worst, worst = _best(lambda: compute_bounds(robot, ws_worst, show_progress=False), repeat=2)
    fd = _fd_robot()
    t_peer, peer = _best(lambda: compute_bounds(fd, ws, show_progress=False), repeat=1)
    diff = max(
        abs(a - b) / abs(b)
        for a, b in ((ours.lambda_min, peer.lambda_min), (ours.lambda_max, peer.lambda_max), (ours.phi, peer.phi))
    )
    out = [
        Row(
            name="bounds: UR5 default workspace, one branch (539 pts + refine)",
            value=t_ours,
            unit="s",
            target=f"< {TARGET_S:g} s",
            met=t_ours < TARGET_S,
            ratio=t_peer / t_ours,
            self_peer=True,
            note=f"peer = same search, FD dB/dx via IK ({t_peer:.3g} s); peer/ours; max rel. diff {diff:.1e}",
        ),
        Row(
            name="bounds: UR5 default workspace, worst over 4 branches",
            value=t_worst,
            unit="s",
            target=f"< {TARGET_WORST_S:g} s",
            met=t_worst < TARGET_WORST_S,
            ratio=t_worst / t_ours,
            self_peer=True,
            note=f"ratio = worst / one branch; lambda_max {worst.lambda_max:.4g} kg on "
            f"{worst.lambda_max_at.branch}, {len(worst.branches)} branches",
        ),
    ]

    q = robot.reference_q
    t_exact, D = _best(lambda: [robot.dB_dx(q) for _ in range(200)])
    t_fd, Dfd = _best(lambda: [_fd_dB(robot, q) for _ in range(200)])
    err = float(np.abs(Dfd[0] - D[0]).max() / np.abs(D[0]).max())
    out.append(
        Row(
            name="exact dB/dx at one configuration",
            value=t_exact / 200 * 1e6,
            unit="µs",
            ratio=t_fd / t_exact,
            self_peer=True,
            note=f"peer = central differences through IK ({t_fd / 200 * 1e6:.3g} µs); peer/ours; rel. err {err:.1e}",
        )
    )

    out.append(_row_6dof())

    rng = np.random.default_rng(0)
    lo, hi = np.array(ws.lower), np.array(ws.upper)
    Ds, qg = [], None
    for x in lo + (hi - lo) * rng.random((539, 3)):
        qg = robot.ik(x, branch=ws.branch, q_guess=qg)
        Ds.append(robot.dB_dx(qg))
    Ds = np.array(Ds)
    t_vec, (phi_v, _e) = _best(lambda: phi_unit(Ds))
    t_loop, phi_l = _best(lambda: _phi_loop(Ds), repeat=1)
    agree = float(np.abs(phi_v - phi_l).max() / phi_v.max())
    out.append(
        Row(
            name="phi(x) over 539 points, vectorised",
            value=t_vec * 1e3,
            unit="ms",
            ratio=t_loop / t_vec,
            self_peer=True,
            note=f"peer = per-point Python loop ({t_loop * 1e3:.3g} ms); peer/ours; max rel. diff {agree:.1e}",
        )
    )
    return out


def _row_6dof() -> Row:
    """The 6×6 bounds of the whole UR5 over the example's pose box, worst over its branches."""
    import time
    from dataclasses import replace
    from pathlib import Path

    from lyapforce.plant.bounds import compute_pose_bounds
    from lyapforce.plant.operational import load_arm6
    from lyapforce.spec import load_problem

    problem = load_problem(Path(__file__).resolve().parents[1] / "examples" / "ur5_6dof.toml")
    box = problem.pose_box()
    arm = load_arm6(problem.robot, box.coordinates)
    one = replace(box, workspace=replace(box.workspace, branch="left_down_noflip"))
    compute_pose_bounds(arm, one, show_progress=False)  # warm-up (imports, Pinocchio data)
    c0 = time.process_time()
    t_one, _ = _best(lambda: compute_pose_bounds(arm, one, show_progress=False), repeat=1)
    cpu_one = time.process_time() - c0
    t_worst, worst = _best(lambda: compute_pose_bounds(arm, box, show_progress=False), repeat=2)
    return Row(
        name="bounds 6-DOF: UR5 pose box of examples/ur5_6dof.toml, worst over 8 branches",
        value=t_worst,
        unit="s",
        target=f"<= {TARGET_6DOF_S:g} s",
        met=t_worst <= TARGET_6DOF_S,
        ratio=t_worst / t_one,
        self_peer=True,
        note=f"ratio = worst / one branch ({t_one:.3g} s wall, {cpu_one:.3g} s CPU); branches forked on the "
        f"cores; lambda_max {worst.lambda_max:.4g} kg on {worst.lambda_max_at.branch}, "
        f"{len(worst.branches)} branches",
    )
