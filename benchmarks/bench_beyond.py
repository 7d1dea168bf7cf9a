"""Speed of the beyond-the-paper analyses (issue 7): polytopic SDP, exact region, T limit.

Rows:

* polytopic SDP (parameter-dependent P, 4 isotropic vertices), one re-solve of the compiled
  DPP problem with Clarabel, default problem's stiffness range, gains (1000, 100, 1, 5):
  best wall time, target < 50 ms. Peer: the same compiled problem with SCS (eps 1e-7),
  every solve **cold** (``warm_start=False``: cvxpy otherwise warm-starts SCS from the
  previous solution of identical data, which then takes 0 iterations); its iteration count
  is in the note; ratio = SCS / Clarabel. Both certificates are re-checked in numpy (note).
* the same with the 16 aligned vertices.
* first solve, including cvxpy compilation (Clarabel), for reference.
* exact (Routh–Hurwitz, vectorised) stable region on a 200 x 200 (k_P, k_D) grid with the
  (41)–(43) region beside it: wall time, target < 0.1 s. Peer: numpy eigenvalues of
  F_0(λ_M I, k_max) point by point (timed on 400 points, scaled to the grid); ratio =
  peer / ours (self: the project's own F_0).
* largest sample period (scan + bisection over 9 isotropic (β, k) samples), without and with
  the one-sample delay, as the job's beyond stage runs it: target < 0.5 s. Peer (self): the
  same bisection with the ZOH by ``scipy.linalg.expm`` of the augmented matrix at every
  (vertex, T) — the previous method; ratio = peer / ours; the note gives both expm counts
  and whether the two T_max agree to 1e-9.

Each timing is the best of a few repetitions.
"""

from __future__ import annotations

import functools
from unittest import mock

import numpy as np
import scipy.linalg
from _row import Row, best_of

from lyapforce.analysis import linear as L
from lyapforce.analysis import polytopic as P
from lyapforce.analysis import sampled as S
from lyapforce.analysis.grid import GainGrid
from lyapforce.spec import Gains, PlantBounds

BOUNDS = PlantBounds(lambda_max=5.0, phi=2.0, lambda_min=1.0, source="benchmark")
K = (5.0e3, 5.0e4)
GAINS = Gains(1000.0, 100.0, 1.0, 5.0)



def _best(fn, repeat: int = 5) -> tuple[float, object]:
    return best_of(fn, repeat)


def _sdp_rows(vertices: str, target_s: float) -> list[Row]:
    probs = {
        s: P.PolytopicProblem(BOUNDS, K, vertices=vertices, solver=s) for s in ("CLARABEL", "SCS")
    }
    t_first, _ = _best(
        lambda: P.PolytopicProblem(BOUNDS, K, vertices=vertices).solve(GAINS), repeat=1
    )
    times, certs = {}, {}
    for s, prob in probs.items():
        prob.solve(GAINS)  # compile
        if s == "SCS":  # the same work from the same state: no warm start from the last solve
            prob._problem.solve = functools.partial(prob._problem.solve, warm_start=False)
        times[s], certs[s] = _best(lambda prob=prob: prob.solve(GAINS))
    scs_iters = probs["SCS"]._problem.solver_stats.num_iters
    note = (
        f"{certs['CLARABEL'].n_constraints} vertices; certified: Clarabel "
        f"{certs['CLARABEL'].certified}, SCS {certs['SCS'].certified}; peer: SCS cold "
        f"({times['SCS'] * 1e3:.1f} ms, {scs_iters} iterations); ratio = SCS/Clarabel"
    )
    rows = [
        Row(
            f"polytopic SDP re-solve ({vertices})",
            times["CLARABEL"] * 1e3,
            "ms",
            f"< {target_s * 1e3:g} ms",
            times["CLARABEL"] < target_s,
            times["SCS"] / times["CLARABEL"],
            note,
        )
    ]
    if vertices == "isotropic":
        rows.append(
            Row(
                "polytopic SDP first solve (compile)",
                t_first * 1e3,
                "ms",
                note="cvxpy compilation + Clarabel",
            )
        )
    return rows


def _grid_row() -> Row:
    kp = np.geomspace(100, 5000, 200)
    kd = np.geomspace(10, 500, 200)
    t_ours, rc = _best(lambda: L.region_comparison(BOUNDS, K, GainGrid(kp, kd, 1.0, 5.0)))
    sub_kp, sub_kd = np.meshgrid(kp[::10], kd[::10])

    def peer() -> int:
        n = 0
        for a, b in zip(sub_kp.ravel(), sub_kd.ravel(), strict=True):
            F = L.closed_loop_matrix(Gains(a, b, 1.0, 5.0), BOUNDS.lambda_max, K[1], (0, 0, 1))
            n += int(np.linalg.eigvals(F).real.max() < 0)
        return n

    t_peer, _ = _best(peer, repeat=2)
    t_peer_full = t_peer * kp.size * kd.size / sub_kp.size
    return Row(
        "exact vs certified region, 200x200 grid",
        t_ours * 1e3,
        "ms",
        "< 100 ms",
        t_ours < 0.1,
        t_peer_full / t_ours,
        f"peer (self): numpy eigvals of the project's F_0 per point; certified share {rc.certified_share:.3f} (Φ = {BOUNDS.phi:g} kg), "
        f"{rc.certified_linear_share:.3f} at Φ = 0; ratio = eigenvalue loop / vectorised",
        self_peer=True,
    )


def _both_limits() -> list[S.SamplePeriodLimit]:
    return [S.max_sample_period(GAINS, BOUNDS, K, delay=d) for d in (False, True)]


def _counting_expm() -> tuple[list[int], object]:
    calls = [0]
    real = scipy.linalg.expm

    def expm(*args, **kwargs):  # noqa: ANN002, ANN003
        calls[0] += 1
        return real(*args, **kwargs)

    return calls, expm


def _sampled_row() -> Row:
    calls, expm = _counting_expm()
    with mock.patch.object(scipy.linalg, "expm", expm):
        _both_limits()
        n_ours = calls[0]
    t, lims = _best(_both_limits, repeat=3)
    calls[0] = 0
    with mock.patch.object(scipy.linalg, "expm", expm), mock.patch.object(S, "_zoh_terms", lambda A, Bp: None):
        t_peer, ref = _best(_both_limits, repeat=1)
    n_peer = calls[0]
    same = all(abs(a.max_period - b.max_period) <= 1e-9 * b.max_period for a, b in zip(lims, ref, strict=True))
    return Row(
        "largest sample period (bisection), without and with delay",
        t * 1e3,
        "ms",
        "< 500 ms",
        t < 0.5,
        t_peer / t,
        f"T_max = {lims[0].max_period * 1e3:.3f} / {lims[1].max_period * 1e3:.3f} ms, bracket rtol 1e-4; "
        f"closed-form ZOH, {n_ours} expm calls; peer (self): expm at every (vertex, T), plant and controller built once per vertex as ours, {n_peer} calls "
        f"({t_peer * 1e3:.0f} ms); ratio = peer/ours; T_max agree to 1e-9: {same}",
        self_peer=True,
    )


def rows() -> list[Row]:
    """Benchmark rows of :mod:`lyapforce.analysis.linear`, :mod:`~lyapforce.analysis.polytopic`, :mod:`~lyapforce.analysis.sampled`."""
    return [
        *_sdp_rows("isotropic", 0.05),
        *_sdp_rows("aligned", 0.2),
        _grid_row(),
        _sampled_row(),
    ]


if __name__ == "__main__":
    for r in rows():
        print(r)
