"""Speed of the gain design (:func:`lyapforce.gains.synthesis.tune`): warm and cold, against SCS.

Rows (each says whether its peer is another solver or the project itself, "self"):

- warm ``tune`` on the default problem (UR5 bounds computed once, outside the timing) and on
  the point-mass example: best of 5 calls in this process (wall; the note adds CPU time),
  target <= 50 ms. Peer (self): the
  same design through the cvxpy path (Clarabel, problems compiled once, Parameters set per
  solve); ratio = cvxpy path / direct. The note gives the relative difference of ω*.
- warm ``tune`` on the default problem against Clarabel solving exactly the SDPs that tune
  solved (recorded from the same call, each handed the data tune hands it,
  :func:`conic.clarabel_data`, built beforehand: solver set-up and solve timed), target ratio
  <= 1.5 (issue 23). Peer: the solver itself. Measured (load 1.4): 61 ms against 16.3 ms,
  3.7x. Where tune's other 45 ms go (cProfile, per call, profiled times): evaluating the LMI
  coefficients at each ρ (``lmi_data``, 5 blocks per SDP) about 20 ms, building each conic
  form and its sparse matrices about 17 ms, the final check and linearised decay rate about
  12 ms: Python work per SDP, not the solver.
- cold ``tune``: the first call in a fresh process (imports, the symbolic derivation, the
  sympy split of the blocks), in a subprocess, point-mass example. Peer (self): the same with
  the cvxpy path (adds cvxpy's import and compilation); ratio = cvxpy / direct.
- ``tune`` with SCS (peer: another solver, through cvxpy, every solve cold,
  ``warm_start=False``) against Clarabel direct, both at the stated tolerances (Clarabel:
  tol_feas = SOLVER_FEAS_TOL, gaps SYNTHESIS_SOLVER_GAP_TOL; SCS: eps_abs = eps_rel =
  SOLVER_FEAS_TOL); ratio = SCS / Clarabel wall time; the note compares ω* and certificates.
- one stage-(ii) SDP (dissipation at fixed ρ): Clarabel handed the data directly, wall time
  of the call (building the conic data included), against SCS through cvxpy (cold,
  ``warm_start=False``, wall time of ``solve``); ratio = SCS / Clarabel. The note also gives
  Clarabel through cvxpy (self).
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
import warnings
from pathlib import Path

from _row import Row

from lyapforce import SolverInaccurateWarning, load_problem
from lyapforce.gains import _conic as conic
from lyapforce.gains import synthesis as syn

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "point_mass.toml"
TARGET_S = 0.050

_COLD = """
import json, time
t0 = time.perf_counter()
from lyapforce import load_problem
from lyapforce.gains import synthesis as syn
p = load_problem({path!r})
r = syn.tune(p.bounds, p.limits, stiffness=p.environment, design=p.design, backend={backend!r})
print(json.dumps({{"wall": time.perf_counter() - t0, "w": r.force_rate_max}}))
"""


def _tune(p, bounds, *, solver: str = "CLARABEL", backend: str | None = None):
    return syn.tune(bounds, p.limits, stiffness=p.environment, design=p.design, solver=solver, backend=backend)


def _warm(p, bounds, backend: str, repeat: int = 5):
    _tune(p, bounds, backend=backend)  # derivation, blocks (and the cvxpy compilation) done
    best, cpu, res = float("inf"), float("inf"), None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        res = _tune(p, bounds, backend=backend)
        best, cpu = min(best, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
    return best, res, cpu


def _cold(backend: str) -> float:
    code = _COLD.format(path=str(EXAMPLE), backend=backend)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(json.loads(proc.stdout.strip().splitlines()[-1])["wall"])


def rows() -> list[Row]:
    from lyapforce.plant.bounds import plant_bounds_for
    from lyapforce.spec import default_problem

    pm = load_problem(EXAMPLE)
    dp = default_problem()
    cases = {
        "default problem": (dp, plant_bounds_for(dp, show_progress=False).to_plant_bounds()),
        "point-mass example": (pm, pm.bounds),
    }
    out = []
    for label, (p, bounds) in cases.items():
        t_direct, r_direct, cpu_direct = _warm(p, bounds, "direct")
        t_cvx, r_cvx, _ = _warm(p, bounds, "cvxpy", repeat=3)
        dw = abs(r_direct.force_rate_max - r_cvx.force_rate_max) / r_cvx.force_rate_max
        out.append(
            Row(
                f"tune, warm ({label})",
                t_direct * 1e3,
                "ms",
                f"<= {TARGET_S * 1e3:g} ms",
                t_direct <= TARGET_S,
                t_cvx / t_direct,
                f"{r_direct.stats.solves} SDPs handed to Clarabel directly, solver time "
                f"{r_direct.stats.solver_time * 1e3:.1f} ms, process CPU time {cpu_direct * 1e3:.0f} ms "
                f"(wall exceeds it on a loaded machine); peer (self): the cvxpy path "
                f"{t_cvx * 1e3:.0f} ms; ratio = cvxpy/direct; |Δω*|/ω* = {dw:.1e}",
                self_peer=True,
            )
        )

    out.append(_against_clarabel(dp, cases["default problem"][1]))

    c_direct, c_cvx = _cold("direct"), _cold("cvxpy")
    out.append(
        Row(
            "tune, cold (first call in a fresh process, point-mass example)",
            c_direct,
            "s",
            ratio=c_cvx / c_direct,
            note=f"imports, derivation, block split included; peer (self): the cvxpy path "
            f"{c_cvx:.2f} s (cvxpy import and compilation); ratio = cvxpy/direct",
            self_peer=True,
        )
    )

    p = pm
    with warnings.catch_warnings():  # SCS's inaccurate solves are reported in the note instead
        warnings.simplefilter("ignore", SolverInaccurateWarning)
        _tune(p, p.bounds, solver="SCS")  # compile the cvxpy problems
        t0 = time.perf_counter()
        r_scs = _tune(p, p.bounds, solver="SCS")
        t_scs = time.perf_counter() - t0
    t_cl, r_cl, _ = _warm(p, p.bounds, "direct", repeat=3)
    dw = abs(r_scs.force_rate_max - r_cl.force_rate_max) / r_cl.force_rate_max
    out.append(
        Row(
            "tune: SCS via cvxpy (cold solves) vs Clarabel direct, point-mass",
            t_scs,
            "s",
            ratio=t_scs / t_cl,
            note=f"peer: SCS (another solver; warm_start=False), Clarabel {t_cl * 1e3:.0f} ms; "
            f"ratio = SCS/Clarabel; |Δω*|/ω* = {dw:.1e}; certified: Clarabel {r_cl.certified}, "
            f"SCS {r_scs.certified} (inaccurate: {r_scs.inaccurate}); SDPs {r_cl.stats.solves} / {r_scs.stats.solves}",
        )
    )

    # one stage-(ii) SDP at the designed ρ and rate
    d = conic.lmi_design(p.bounds, p.limits, p.design.robustness_min)
    data = conic.lmi_data(d, r_cl.rho, conic.dissipation_scale(d, r_cl.rho))
    sdp = conic.SDPProblem("dissipation", d, data, omega=r_cl.force_rate)
    times, values = {}, {}
    for name, solve in (
        ("direct", lambda: conic.solve_clarabel(sdp, conic.options_for_solver("CLARABEL"))),
        ("cvxpy-clarabel", lambda: conic.cvxpy_problems().solve(sdp, "CLARABEL", conic.options_for_solver("CLARABEL"))),
        ("scs", lambda: conic.cvxpy_problems().solve(sdp, "SCS", conic.options_for_solver("SCS"))),
    ):
        solve()
        best = float("inf")
        for _ in range(5):  # every solve cold: a warm-started SCS re-solve of the same data is free
            t0 = time.perf_counter()
            sol = solve()
            best = min(best, time.perf_counter() - t0)
        times[name], values[name] = best, sol.t
    dt = abs(values["scs"] - values["direct"]) / abs(values["direct"])
    out.append(
        Row(
            "one dissipation SDP at fixed rho: SCS via cvxpy vs Clarabel direct (wall)",
            times["scs"] * 1e3,
            "ms",
            ratio=times["scs"] / times["direct"],
            note=f"Clarabel direct {times['direct'] * 1e3:.2f} ms (data building included); peer: SCS "
            f"cold; ratio = SCS/Clarabel; self: Clarabel through cvxpy {times['cvxpy-clarabel'] * 1e3:.2f} ms; "
            f"best of 5; relative difference of the optimum (SCS) {dt:.1e}",
        )
    )
    return out


#: Warm ``tune`` against a direct Clarabel solve of the same SDPs (issue 23's target).
TARGET_CLARABEL_RATIO = 1.5


def _recorded_sdps(p, bounds) -> list:
    """The SDPs one warm ``tune`` hands to Clarabel, with their options, in order."""
    seen = []
    solve = conic.solve_clarabel

    def recording(sdp, options):
        seen.append((sdp, dict(options)))
        return solve(sdp, options)

    conic.solve_clarabel = recording
    try:
        _tune(p, bounds, backend="direct")
    finally:
        conic.solve_clarabel = solve
    return seen


def _against_clarabel(p, bounds) -> Row:
    """Warm ``tune`` (wall, best of 5) against Clarabel solving exactly the SDPs that tune solved,
    handed its own data built beforehand (solver set-up and solve timed, best of 5 rounds)."""
    import clarabel

    t_tune, res, _ = _warm(p, bounds, "direct")
    sdps = _recorded_sdps(p, bounds)
    data = [conic.clarabel_data(sdp, options) for sdp, options in sdps]
    best = float("inf")
    for _ in range(5):
        t0 = time.perf_counter()
        for P, q, A, b, cones, settings in data:
            clarabel.DefaultSolver(P, q, A, b, cones, settings).solve()
        best = min(best, time.perf_counter() - t0)
    ratio = t_tune / best
    return Row(
        "tune, warm (default problem) vs Clarabel on the same SDPs",
        t_tune * 1e3, "ms", f"<= {TARGET_CLARABEL_RATIO:g}x Clarabel", ratio <= TARGET_CLARABEL_RATIO, ratio,
        f"peer: Clarabel {clarabel.__version__} solving the {len(data)} SDPs this tune solved "
        f"({res.stats.solves} counted), its data built beforehand: {best * 1e3:.1f} ms (best of 5); "
        "ratio = tune / Clarabel",
    )


if __name__ == "__main__":
    for r in rows():
        print(r)
