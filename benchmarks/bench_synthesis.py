"""Speed of the gain design (:func:`lyapforce.synthesis.tune`), and Clarabel against SCS.

Rows:

- warm ``tune`` on the point-mass example (compiled DPP problems reused; best of 3), target
  < 1 s. Peer: the first ``tune`` of a fresh process (import, symbolic derivation, sympy
  split of the blocks, cvxpy compilation), in a subprocess; ratio = cold / warm.
- ``tune`` with SCS against Clarabel on the same problem, both at the stated tolerances
  (Clarabel: tol_feas = SOLVER_FEAS_TOL, gaps SYNTHESIS_SOLVER_GAP_TOL; SCS: eps_abs =
  eps_rel = SOLVER_FEAS_TOL); ratio = SCS / Clarabel wall time; the note gives the relative
  difference of the optimum ω* and both certificates.
- one stage-(ii) SDP (the dissipation problem at fixed ρ), solver time only, same tolerances;
  ratio = SCS / Clarabel.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

from _row import Row

from lyapforce import load_problem
from lyapforce import synthesis as syn

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "point_mass.toml"
TARGET_S = 1.0

_COLD = """
import json, time
t0 = time.perf_counter()
from lyapforce import load_problem
from lyapforce.synthesis import tune
p = load_problem({path!r})
r = tune(p.bounds, p.limits, stiffness=p.environment, design=p.design)
print(json.dumps({{"wall": time.perf_counter() - t0, "w": r.force_rate_max}}))
"""


def _tune(p, solver: str = "CLARABEL"):
    return syn.tune(p.bounds, p.limits, stiffness=p.environment, design=p.design, solver=solver)


def rows() -> list[Row]:
    p = load_problem(EXAMPLE)
    _tune(p)  # compile
    warm = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        r_cl = _tune(p)
        warm = min(warm, time.perf_counter() - t0)
    proc = subprocess.run(
        [sys.executable, "-c", _COLD.format(path=str(EXAMPLE))], capture_output=True, text=True, check=True
    )
    cold = json.loads(proc.stdout.strip().splitlines()[-1])["wall"]
    out = [
        Row(
            "tune, warm (point-mass example)",
            warm,
            "s",
            f"< {TARGET_S:g} s",
            warm < TARGET_S,
            cold / warm,
            f"{r_cl.stats.solves} SDPs, solver time {r_cl.stats.solver_time:.3f} s (rest: cvxpy parameter "
            f"updates and the numpy certificate); peer: cold first call in a fresh process "
            f"({cold:.2f} s); ratio = cold/warm",
        )
    ]

    _tune(p, "SCS")  # compile the SCS model
    t0 = time.perf_counter()
    r_scs = _tune(p, "SCS")
    t_scs = time.perf_counter() - t0
    t0 = time.perf_counter()
    r_cl = _tune(p)
    t_cl = time.perf_counter() - t0
    dw = abs(r_scs.force_rate_max - r_cl.force_rate_max) / r_cl.force_rate_max
    dkd = abs(r_scs.gains.kd - r_cl.gains.kd) / r_cl.gains.kd
    out.append(
        Row(
            "tune with SCS vs Clarabel (same problem, stated tolerances)",
            t_scs,
            "s",
            ratio=t_scs / t_cl,
            note=f"Clarabel {t_cl:.3f} s; ratio = SCS/Clarabel; |Δω*|/ω* = {dw:.1e} (same bisection path), "
            f"|Δk_D|/k_D = {dkd:.1e}; "
            f"certified: Clarabel {r_cl.certified}, SCS {r_scs.certified}; "
            f"SDPs {r_cl.stats.solves} / {r_scs.stats.solves}",
        )
    )

    # a single stage-(ii) SDP at the designed ρ, solver time only
    times = {}
    values = {}
    for solver in ("CLARABEL", "SCS"):
        m = syn._model(solver)
        m.set_problem(p.bounds, p.limits, p.design.robustness_min)
        m.diss_scale = 1.0
        m.set_rate(r_cl.force_rate)
        m.set_rho(r_cl.rho)
        best = float("inf")
        for _ in range(5):  # cold starts: a warm-started SCS re-solve of the same data is free
            m.dissipation.solve(solver=solver, warm_start=False, **syn._solver_options(solver))
            best = min(best, float(m.dissipation.solver_stats.solve_time))
        times[solver] = best
        values[solver] = float(m.t.value)
    dt = abs(values["SCS"] - values["CLARABEL"]) / abs(values["CLARABEL"])
    out.append(
        Row(
            "one dissipation SDP at fixed rho: SCS vs Clarabel solver time",
            times["SCS"] * 1e3,
            "ms",
            ratio=times["SCS"] / times["CLARABEL"],
            note=f"Clarabel {times['CLARABEL'] * 1e3:.2f} ms; ratio = SCS/Clarabel; best of 5 cold starts; "
            f"relative difference of the optimum {dt:.1e}",
        )
    )
    return out


if __name__ == "__main__":
    for r in rows():
        print(r)
