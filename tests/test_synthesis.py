"""Tests of lyapforce.gains.synthesis: the SDP building blocks, tune, repair, errors and warnings."""

from __future__ import annotations

import dataclasses
import math
import re
import warnings

import numpy as np
import pytest

from lyapforce import (
    CertificateError,
    DesignSpec,
    GainLimits,
    Gains,
    InfeasibleError,
    PlantBounds,
    Range,
    SolverError,
    SolverInaccurateWarning,
    SpecError,
    load_problem,
)
from lyapforce.analysis.conditions import check
from lyapforce.derivation.results import numeric_forms
from lyapforce.derivation.symbolic import derive
from lyapforce.gains import _conic as conic
from lyapforce.gains import synthesis as syn
from lyapforce.status import solver_status_text
from lyapforce.tolerances import SYNTHESIS_BISECTION_RTOL, SYNTHESIS_LMI_MARGIN

EXAMPLES = __import__("pathlib").Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture(scope="module")
def point_mass():
    return load_problem(EXAMPLES / "point_mass.toml")


@pytest.fixture(scope="module")
def tuned(point_mass):
    p = point_mass
    return syn.tune(p.bounds, p.limits, stiffness=p.environment, design=p.design)


def ref_upper(kp, kd, lM, phi):
    """Hand-typed min(ρ_41, ρ_43)."""
    return np.minimum(kd / (lM + phi / 2 + kd**2 / (4 * kp)), np.sqrt(kp / lM))


# --------------------------------------------------------------------------- building blocks
def test_window_structure_used_by_the_design(rng):
    """(42) is the only lower bound on ρ; (41), (43) the only upper bounds; slacks monotone in ρ."""
    d = derive()
    assert set(d.rho_window.lower) == {"42"}
    assert set(d.rho_window.upper) == {"41", "43"}
    nf = numeric_forms()
    N = 500
    kw = dict(
        kp=rng.uniform(1, 1e4, N), kd=rng.uniform(1, 1e3, N), kf=rng.uniform(0, 10, N),
        ki=rng.uniform(0.1, 50, N), lambda_max=rng.uniform(0.5, 50, N), phi=rng.uniform(0, 50, N),
    )
    r1 = rng.uniform(0.01, 50, N)
    r2 = r1 * rng.uniform(1.01, 3, N)
    assert np.all(nf.slack["42"](rho=r2, **kw) > nf.slack["42"](rho=r1, **kw))
    for eq in ("41", "43"):
        assert np.all(nf.slack[eq](rho=r2, **kw) < nf.slack[eq](rho=r1, **kw))


@pytest.mark.parametrize("block", ["Q38", "P40_xe", "P40_s"])
def test_affine_split_reproduces_the_blocks(block, rng):
    parts = conic.affine_blocks()[block]
    nf = numeric_forms()
    for _ in range(20):
        g = dict(kp=rng.uniform(1, 1e4), kd=rng.uniform(1, 1e3), kf=rng.uniform(0, 5), ki=rng.uniform(0.1, 50))
        data = dict(rho=rng.uniform(0.1, 30), lambda_max=rng.uniform(1, 40), phi=rng.uniform(0, 20), beta=rng.uniform(1, 40))
        c = parts.coefficients(**data)
        M = c[0] + sum(c[i + 1] * g[n] for i, n in enumerate(syn.GAIN_NAMES))
        ref = nf.blocks[block](**g, **data)
        assert np.abs(M - ref).max() <= 1e-12 * max(1.0, np.abs(ref).max())


def test_scaled_dissipation_block_is_the_congruence(rng):
    parts = conic.affine_blocks()["Q38_scaled"]
    nf = numeric_forms()
    g = dict(kp=1234.0, kd=87.0, kf=0.3, ki=2.0)
    data = dict(rho=3.7, lambda_max=6.0, phi=4.0)
    c = parts.coefficients(**data)
    M = c[0] + sum(c[i + 1] * g[n] for i, n in enumerate(syn.GAIN_NAMES))
    D = np.diag([1.0, 1.0 / data["rho"]])
    assert np.allclose(M, D @ nf.blocks["Q38"](**g, **data) @ D, rtol=1e-12)


def test_margin_on_42_gives_rho_per_rate():
    """With k_I = ω k'_F, the (42) block ⪰ ε Diag iff ρ >= ω/(1−ε)²."""
    eps = SYNTHESIS_LMI_MARGIN
    w, kfp = 3.0, 2.5

    def ok(rho):
        M = np.array([[rho * w * kfp, w * kfp], [w * kfp, kfp]])
        return np.linalg.eigvalsh(M - eps * np.diag(np.diag(M)))[0] >= -1e-12

    edge = w / (1 - eps) ** 2
    assert ok(edge * (1 + 1e-9)) and not ok(edge * (1 - 1e-6))
    assert conic.RHO_PER_RATE * w > edge


# --------------------------------------------------------------------------- tune
def test_tune_point_mass_certified_within_limits(tuned, point_mass):
    r, p = tuned, point_mass
    assert r.certified and r.check.certified and r.robust_check.certified
    assert p.limits.contains(r.gains)
    assert r.gains.ki >= p.limits.ki.lo > 0
    assert r.margins.robustness >= p.design.robustness_min
    assert r.force_rate == pytest.approx(r.gains.ki / (1 + r.gains.kf), rel=1e-12)
    assert r.force_rate == pytest.approx((1 - syn.RATE_BACKOFF) * r.force_rate_max, rel=1e-6)
    assert r.check.rho_interval is not None
    lo, hi = r.check.rho_interval
    assert lo < r.rho < hi
    assert r.stats.status == "optimal" and r.status == "optimal" and r.solver == "CLARABEL"
    assert r.decay_rate.rate > 0
    assert r.objective == syn.OBJECTIVE
    for name in r.active_limits:
        gname, side = name.split(".")[1:]
        rng_ = getattr(p.limits, gname)
        assert getattr(r.gains, gname) == (rng_.hi if side == "max" else rng_.lo)


def test_tune_rate_is_the_optimum(tuned, point_mass):
    """ω* against a brute-force scan of min(ρ_41, ρ_43) at γλ_M, γΦ over the (k_P, k_D) box."""
    p = point_mass
    g = p.design.robustness_min
    kp = np.geomspace(p.limits.kp.lo, p.limits.kp.hi, 400)
    kd = np.geomspace(p.limits.kd.lo, p.limits.kd.hi, 400)
    up = ref_upper(kp[None, :], kd[:, None], g * p.bounds.lambda_max, g * p.bounds.phi)
    w_ref = min(up.max(), p.limits.ki.hi / (1 + p.limits.kf.lo))
    # the LMI margin ε costs O(ε) of the rate; the scan resolution ~0.3 %
    assert tuned.force_rate_max == pytest.approx(w_ref, rel=1e-2)
    assert tuned.force_rate_max <= w_ref * (1 + 1e-3)


def test_tune_default_problem_is_certified_within_limits():
    from lyapforce.plant.bounds import plant_bounds_for
    from lyapforce.spec import default_problem

    p = default_problem()
    b = plant_bounds_for(p, show_progress=False).to_plant_bounds()
    r = syn.tune(b, p.limits, stiffness=p.environment, design=p.design)
    assert r.certified and r.robust_check.certified
    assert p.limits.contains(r.gains)
    assert r.margins.robustness >= p.design.robustness_min
    assert r.gains.ki >= p.limits.ki.lo


def test_tune_rate_capped_by_limits_gives_nothing_up(point_mass):
    p = point_mass
    lim = dataclasses.replace(p.limits, ki=Range(0.5, 2.0, "limits.ki"))
    r = syn.tune(p.bounds, lim, stiffness=p.environment, design=p.design)
    assert r.check.certified and lim.contains(r.gains)
    assert r.force_rate == pytest.approx(2.0 / (1 + lim.kf.lo), rel=1e-9)
    assert {"limits.ki.max", "limits.kf.min"} <= set(r.active_limits)


def test_tune_fixed_rho(point_mass):
    p = point_mass
    r = syn.tune(p.bounds, p.limits, stiffness=p.environment, design=DesignSpec(robustness_min=1.2, rho=5.0))
    assert r.rho == 5.0 and r.check.certified
    assert r.force_rate < 5.0


def test_tune_infeasible_names_the_blocking_limit_and_the_fix_works(point_mass):
    p = point_mass
    tight = dataclasses.replace(p.limits, kp=Range(50.0, 300.0, "limits.kp"), ki=Range(40.0, 50.0, "limits.ki"))
    with pytest.raises(InfeasibleError, match="no gains within the limits") as info:
        syn.tune(p.bounds, tight, stiffness=p.environment, design=p.design)
    err = info.value
    assert "limits.kp.max" in err.blocking and "limits.ki.min" in err.blocking
    m = re.search(r"raise limits\.kp\.max to ([0-9.e+]+)", err.suggestion)
    assert m, err.suggestion
    fixed = dataclasses.replace(tight, kp=Range(50.0, float(m.group(1)), "limits.kp"))
    r = syn.tune(p.bounds, fixed, stiffness=p.environment, design=p.design)
    assert r.certified and fixed.contains(r.gains)


def test_tune_inaccurate_status_warns(point_mass, monkeypatch):
    p = point_mass
    real = conic.solve_sdp

    def fake(sdp, cnt):
        sol = real(sdp, cnt)
        inacc = sol.status == "optimal" and sdp.kind == "min_kf"
        return dataclasses.replace(sol, status="optimal_inaccurate") if inacc else sol

    monkeypatch.setattr(conic, "solve_sdp", fake)
    with pytest.warns(SolverInaccurateWarning, match="inaccurate"):
        r = syn.tune(p.bounds, p.limits, stiffness=p.environment, design=p.design)
    assert r.inaccurate and r.check.certified


def test_tune_never_reports_a_failing_certificate(point_mass, monkeypatch):
    p = point_mass
    real = syn.check

    def broken(gains, bounds, **kw):
        return dataclasses.replace(real(gains, bounds, **kw), certified=False, reason="forced for the test")

    monkeypatch.setattr(syn, "check", broken)
    with pytest.raises(CertificateError, match="forced for the test"):
        syn.tune(p.bounds, p.limits, stiffness=p.environment, design=p.design)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(limits=GainLimits(ki=Range(0.0, 10.0, "limits.ki"))), "limits.ki.min"),
        (dict(solver="MOSEK"), "solver"),
        (dict(rate_backoff=1.0), "rate_backoff"),
        (dict(stiffness=None), "stiffness"),
        (dict(stiffness=(10.0, 1.0)), "k_min"),
        (dict(bounds={"lambda_max": 1.0}), "bounds"),
    ],
    ids=["ki-min-zero", "unknown-solver", "backoff", "no-stiffness", "k-swapped", "bounds-type"],
)
def test_tune_bad_input(point_mass, kwargs, match):
    args = dict(bounds=point_mass.bounds, limits=point_mass.limits, stiffness=(1e4, 4e4))
    args.update(kwargs)
    with pytest.raises(SpecError, match=match):
        syn.tune(args.pop("bounds"), args.pop("limits"), **args)


def test_design_spec_rejects_robustness_below_one():
    with pytest.raises(SpecError, match="robustness_min"):
        DesignSpec(robustness_min=0.5)


# --------------------------------------------------------------------------- repair
BAD = Gains(kp=200.0, kd=20.0, kf=0.0, ki=50.0)


@pytest.mark.parametrize("norm", ["l1", "l2", "linf"], ids=["l1", "l2", "linf"])
def test_repair_moves_into_the_certified_region_by_the_reported_amount(point_mass, norm):
    b = point_mass.bounds
    assert not check(BAD, b).certified
    r = syn.repair(BAD, b, norm=norm, stiffness=(1e4, 4e4))
    assert r.certified and r.check.certified and not r.original_check.certified
    rel = syn.relative_changes(BAD, r.gains)
    expected = {"l1": np.abs(rel).sum(), "l2": np.linalg.norm(rel), "linf": np.abs(rel).max()}[norm]
    assert r.distance == pytest.approx(expected, rel=1e-12)
    for c, v in zip(r.changes, rel, strict=True):
        assert c.relative_change == pytest.approx(v, rel=1e-12, abs=1e-15)
        assert c.before == getattr(BAD, c.name) and c.after == getattr(r.gains, c.name)
    # nearest: 90 % of the way (gains are affine in the relative changes) is not yet certified
    g0, g1 = BAD.as_array(), r.gains.as_array()
    mid = Gains(*(g0 + 0.9 * (g1 - g0)))
    assert not check(mid, b).certified


def test_repair_l1_changes_few_gains(point_mass):
    r = syn.repair(BAD, point_mass.bounds)
    assert sum(c.changed for c in r.changes) == 1
    assert [c.name for c in r.changes if c.changed] == ["ki"]


def test_repair_with_limits_and_robustness(point_mass):
    p = point_mass
    r = syn.repair(BAD, p.bounds, p.limits, robustness=1.5)
    assert r.certified and p.limits.contains(r.gains)
    assert r.check.margins.robustness >= 1.5


def test_repair_of_certified_gains_changes_nothing(point_mass):
    good = Gains(kp=2000, kd=200, kf=1, ki=5)
    r = syn.repair(good, point_mass.bounds)
    assert r.gains == good and r.distance == 0.0 and "already certified" in r.note


def test_repair_bad_input(point_mass):
    with pytest.raises(SpecError, match="norm"):
        syn.repair(BAD, point_mass.bounds, norm="l3")
    with pytest.raises(SpecError, match="robustness"):
        syn.repair(BAD, point_mass.bounds, robustness=0.9)
    with pytest.raises(SpecError, match="gains.kp"):
        syn.repair(Gains(kp=-1, kd=1, kf=0, ki=1), point_mass.bounds)


def test_repair_infeasible_limits(point_mass):
    tight = GainLimits(
        kp=Range(50.0, 100.0, "limits.kp"), kd=Range(5.0, 10.0, "limits.kd"),
        kf=Range(0.0, 0.5, "limits.kf"), ki=Range(40.0, 50.0, "limits.ki"),
    )
    with pytest.raises(InfeasibleError, match="no gains within the limits"):
        syn.repair(BAD, point_mass.bounds, tight)


def test_solver_scs_agrees_with_clarabel(tuned, point_mass):
    p = point_mass
    r = syn.tune(p.bounds, p.limits, stiffness=p.environment, design=p.design, solver="SCS",
                 solver_options=dict(eps_abs=1e-7, eps_rel=1e-7))
    assert r.certified
    assert r.force_rate_max == pytest.approx(tuned.force_rate_max, rel=1e-2)
    assert math.isfinite(r.stats.solver_time)


# --------------------------------------------------------------------------- extreme but valid inputs
def _lim(kp, kd, kf, ki):
    return GainLimits(kp=Range(*kp, "limits.kp"), kd=Range(*kd, "limits.kd"),
                      kf=Range(*kf, "limits.kf"), ki=Range(*ki, "limits.ki"))


def test_tune_extreme_scales_passes_the_certificate():
    """k_P up to 1e9 N/m with λ_m = 1 kg: the ε margin (M ⪰ ε Diag M) implies the numpy test.

    Before the Jacobi-scaled test, tune raised CertificateError (λ_min(P40_xe(λ_m)) ≈ 1 < 1e-9·k_P).
    """
    b = PlantBounds(1e3, 1e3, 1)
    lim = _lim((1e6, 1e9), (1e3, 1e6), (0, 100), (1, 1e3))
    r = syn.tune(b, lim, stiffness=(1e5, 1e7), design=DesignSpec(1.0))
    assert r.certified and r.check.certified and lim.contains(r.gains)
    for ev in r.check.certificate.scaled_eigenvalues.values():
        assert ev[0] >= SYNTHESIS_LMI_MARGIN * (1 - 1e-3)  # the design margin, to the solver's accuracy


def test_repair_for_a_huge_robustness_passes_the_certificate():
    """γ = 1e6 makes ρ tiny (≈ 8e-5 1/s) and the blocks badly scaled: still certified, both checks."""
    r = syn.repair(Gains(2000, 20, 1, 5), PlantBounds(6, 4), robustness=1e6)
    assert r.certified and r.check.certified
    assert check(r.gains, syn._scaled(PlantBounds(6, 4), 1e6), rho=r.rho).certified


# --------------------------------------------------------------------------- repair: limits and ρ
LIM_A = _lim((100, 5000), (10, 500), (0, 5), (0.5, 50))


@pytest.mark.parametrize(
    "gains",
    [
        Gains(5000 * (1 + 5e-6), 30, 0, 5),  # k_P a hair above its max, not certified
        Gains(5000 * (1 + 5e-6), 300, 1, 5),  # certified, but k_P a hair above its max
        Gains(5000, 10 * (1 - 1e-6), 0, 40),  # k_D a hair below its min
    ],
    ids=["kp-above-max", "certified-outside", "kd-below-min"],
)
def test_repair_returns_gains_within_the_limits_that_pass_the_certificate(gains):
    """A gain moved by < SYNTHESIS_ACTIVE_LIMIT_RTOL is reset to its given value only when that
    value is inside its limits: the result must lie within the limits (exactly, no tolerance)
    and pass both checks at the returned ρ."""
    b = PlantBounds(6, 4, 1)
    assert not LIM_A.contains(gains)
    r = syn.repair(gains, b, LIM_A, stiffness=(5e3, 5e4))
    assert LIM_A.contains(r.gains), r.gains
    assert r.certified and check(r.gains, b, rho=r.rho, stiffness=(5e3, 5e4)).certified
    assert r.distance > 0 and "already certified" not in r.note


def test_repair_already_certified_returns_a_rho_that_certifies_the_robustness():
    """The already-certified path must return a ρ passing the nominal and the γ-scaled check."""
    b, g, gam = PlantBounds(6, 4), Gains(2000, 200, 1, 5), 9.0
    r = syn.repair(g, b, robustness=gam)
    assert "already certified" in r.note and r.gains == g
    assert check(g, syn._scaled(b, gam), rho=r.rho).certified
    assert check(g, b, rho=r.rho).certified and r.check.certified and r.check.rho == r.rho


# --------------------------------------------------------------------------- solver statuses
def _fake_status(monkeypatch, rewrite):
    """Wrap conic.solve_sdp: ``rewrite(sdp, status, n)`` gives the status reported for solve n."""
    real, calls = conic.solve_sdp, []

    def fake(sdp, cnt):
        sol = real(sdp, cnt)
        calls.append(sol.status)
        return dataclasses.replace(sol, status=rewrite(sdp, sol.status, len(calls)))

    monkeypatch.setattr(conic, "solve_sdp", fake)
    return calls


@pytest.mark.parametrize("opts", [{"max_iter": 2}, {"max_iter": 8}], ids=["max-iter-2", "max-iter-8"])
def test_iteration_limit_is_a_solver_error_not_infeasibility(point_mass, opts):
    """user_limit is neither a solution nor a proof of infeasibility. max_iter = 2 stops the very
    first solve: SolverError naming the status. max_iter = 8 stops some bisection steps: either
    SolverError, or certified gains flagged inaccurate with a warning; never InfeasibleError."""
    p = point_mass
    calls = [
        lambda: syn.tune(p.bounds, p.limits, stiffness=p.environment, design=p.design, solver_options=opts),
        lambda: syn.repair(BAD, p.bounds, p.limits, solver_options=opts),
    ]
    for call in calls:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                r = call()
            except SolverError as e:
                assert not isinstance(e, InfeasibleError), str(e)
                # the status in words, not the solver's code
                assert solver_status_text("user_limit") in str(e) and "user_limit" not in str(e)
                continue
        assert opts["max_iter"] > 2
        assert r.check.certified and r.inaccurate
        assert any(issubclass(w.category, SolverInaccurateWarning) for w in caught)
        assert r.stats.status_counts.get("user_limit", 0) > 0


def test_solve_counts_are_written_count_first_solved_first():
    from lyapforce.status import solve_counts_text

    counts = {"infeasible": 13, "optimal": 39, "user_limit": 1}
    assert solve_counts_text(counts) == "39 solved, 13 proved infeasible, 1 stopped at its iteration or time limit"
    assert solve_counts_text({}) == ""


@pytest.mark.parametrize("status", ["infeasible_inaccurate", "solver_error"], ids=["infeasible-inacc", "solver-error"])
def test_unproved_infeasibility_is_not_an_infeasible_error(point_mass, monkeypatch, status):
    p = point_mass
    _fake_status(monkeypatch, lambda sdp, st, n: status)
    with pytest.raises(SolverError, match=solver_status_text(status)) as ei:
        syn.tune(p.bounds, p.limits, stiffness=p.environment, design=p.design)
    assert not isinstance(ei.value, InfeasibleError)
    assert status not in str(ei.value)


def test_inaccurate_solve_in_the_bisection_flags_the_result(point_mass, monkeypatch):
    """Only the 3rd solve (a step of the ω bisection) is inaccurate: the result must say so."""
    p = point_mass
    _fake_status(monkeypatch, lambda sdp, st, n: "optimal_inaccurate" if (n == 3 and st == "optimal") else st)
    with pytest.warns(SolverInaccurateWarning, match="inaccurate"):
        r = syn.tune(p.bounds, p.limits, stiffness=p.environment, design=p.design)
    assert r.inaccurate and r.check.certified
    assert any("inaccurate" in n for n in r.stats.notes)


def test_failed_min_kf_stage_is_reported(point_mass, monkeypatch):
    p = point_mass
    _fake_status(monkeypatch, lambda sdp, st, n: "infeasible" if sdp.kind == "min_kf" else st)
    with pytest.warns(SolverInaccurateWarning, match=r"stage \(iii\)"):
        r = syn.tune(p.bounds, p.limits, stiffness=p.environment, design=p.design)
    assert r.check.certified and any("stage (iii)" in n for n in r.stats.notes)


def test_solve_stats_count_every_status(tuned):
    st = tuned.stats
    assert sum(st.status_counts.values()) == st.solves + st.failures
    assert st.status_counts.get("optimal", 0) >= 1 and st.status == "optimal"


def _same_tune(a, b):
    assert a.gains == b.gains and a.rho == b.rho and a.force_rate_max == b.force_rate_max
    assert a.stats.status_counts == b.stats.status_counts and a.inaccurate == b.inaccurate


def _same_repair(a, b):
    assert a.gains == b.gains and a.rho == b.rho and a.distance == b.distance
    assert a.stats.status_counts == b.stats.status_counts and a.inaccurate == b.inaccurate


@pytest.mark.parametrize(
    "backend", [pytest.param("direct"), pytest.param("cvxpy", marks=pytest.mark.slow)], ids=conic.BACKENDS
)
def test_results_do_not_depend_on_the_call_history(point_mass, backend):
    """Nothing leaks between calls (no shared model state, no warm start): tune and repair give
    identical results (exactly) before and after a failing solve (max_iter = 2), an infeasible
    design, a tune with other bounds and a repair with other data and another norm."""
    p = point_mass

    def tune(bounds=p.bounds, limits=p.limits, design=p.design, **kw):
        return syn.tune(bounds, limits, stiffness=p.environment, design=design, backend=backend, **kw)

    def repair(gains=BAD, bounds=p.bounds, **kw):
        return syn.repair(gains, bounds, stiffness=(1e4, 4e4), backend=backend, **kw)

    first_tune, first_repair = tune(), repair()
    with pytest.raises(SolverError):
        tune(solver_options={"max_iter": 2})
    tight = dataclasses.replace(p.limits, kp=Range(50.0, 300.0, "limits.kp"), ki=Range(40.0, 50.0, "limits.ki"))
    with pytest.raises(InfeasibleError):
        tune(limits=tight)
    tune(bounds=PlantBounds(6, 0, 6), design=DesignSpec(1.5))
    repair(Gains(300.0, 5.0, 2.0, 40.0), PlantBounds(20, 10, 2), norm="linf", robustness=2.0)
    _same_tune(tune(), first_tune)
    _same_repair(repair(), first_repair)
    with pytest.raises(SolverError):
        repair(solver_options={"max_iter": 2})
    _same_repair(repair(), first_repair)
    _same_tune(tune(), first_tune)


# --------------------------------------------------------------------------- direct Clarabel = cvxpy
#: How close the direct Clarabel path must come to the cvxpy path. ω* and ρ come from
#: bisections to SYNTHESIS_BISECTION_RTOL (a step may fall either way within the solvers'
#: accuracy): 2·RTOL. Gains: 1e-3 relative, because when k_F sits on its minimum stage (iii)
#: is degenerate in k_D (every k_D keeping the margin is optimal; the two paths stop at
#: different interior points, seen ~6e-5 apart). Margins: 1e-3 relative for the same reason;
#: the certified dissipation margin of stage (ii) (the optimum itself) 1e-6.
SAME_RATE_RTOL = 2 * SYNTHESIS_BISECTION_RTOL
SAME_GAINS_RTOL = 1e-3


@pytest.fixture(scope="module")
def default_design():
    from lyapforce.plant.bounds import plant_bounds_for
    from lyapforce.spec import default_problem

    p = default_problem()
    return p, plant_bounds_for(p, show_progress=False).to_plant_bounds()


def _sdp_cases(point_mass):
    p = point_mass
    d = conic.lmi_design(p.bounds, p.limits, 1.5)
    w = 2.0
    rho = conic.RHO_PER_RATE * w * 1.3
    data = conic.lmi_data(d, rho, conic.dissipation_scale(d, rho))
    g0 = np.array([BAD.kp, BAD.kd, 1.0 + BAD.kf, BAD.ki])
    dr = conic.lmi_design(p.bounds, p.limits, 1.0, center=BAD.as_array())
    rel_b = -np.ones(4)
    rel_b[2] = 1.0 / g0[2] - 1.0
    rel = (dr.scale / g0, rel_b)
    cases = {k: conic.SDPProblem(k, d, data, omega=w) for k in ("feasible", "dissipation")}
    t_best = conic.solve_clarabel(cases["dissipation"], conic.options_for_solver("CLARABEL")).t
    cases["min_kf"] = conic.SDPProblem("min_kf", d, data, omega=w, t_min=t_best * (1 - 1e-6))
    for k in ("l1", "l2", "linf"):
        cases[k] = conic.SDPProblem(k, dr, conic.lmi_data(dr, 5.0), rel=rel)
    cases["infeasible"] = conic.SDPProblem("feasible", d, conic.lmi_data(d, 1e3), omega=w)
    return cases


def test_direct_clarabel_solves_each_sdp_like_cvxpy(point_mass):
    """Each kind of SDP handed to Clarabel directly: same status, same optimum (1e-6 relative,
    the stated gap tolerance is 1e-7) and a point meeting the constraints, as through cvxpy."""
    opts = conic.options_for_solver("CLARABEL")
    cases = _sdp_cases(point_mass)
    assert set(conic.KINDS) < set(cases)
    for name, sdp in cases.items():
        direct = conic.solve_clarabel(sdp, opts)
        ref = conic.cvxpy_problems().solve(sdp, "CLARABEL", opts)
        assert direct.status == ref.status, name
        if name == "infeasible":
            assert direct.status == "infeasible"
            continue
        assert direct.status == "optimal", name
        assert direct.value == pytest.approx(ref.value, rel=1e-6, abs=1e-9), name
        x = direct.x
        for c in sdp.data.lmis:  # M(x) − ε Diag(M(x)) ⪰ 0 to the solver's feasibility tolerance
            M = c[0] + np.tensordot(x, c[1:], axes=1)
            assert np.linalg.eigvalsh(M)[0] >= -1e-7, name
        assert np.all(x >= sdp.design.lo - 1e-7) and np.all(x <= sdp.design.hi + 1e-7), name


def _close(a, b, rtol):
    return np.all(np.abs(np.asarray(a) - np.asarray(b)) <= rtol * np.abs(np.asarray(b)))


@pytest.mark.parametrize("which", ["default", "point_mass"])
def test_direct_tune_matches_the_cvxpy_path(which, point_mass, default_design):
    if which == "default":
        p, bounds = default_design
    else:
        p, bounds = point_mass, point_mass.bounds
    kw = dict(stiffness=p.environment, design=p.design)
    direct = syn.tune(bounds, p.limits, backend="direct", **kw)
    ref = syn.tune(bounds, p.limits, backend="cvxpy", **kw)
    assert direct.certified and direct.check.certified and direct.robust_check.certified
    assert direct.force_rate_max == pytest.approx(ref.force_rate_max, rel=SAME_RATE_RTOL)
    assert direct.rho == pytest.approx(ref.rho, rel=SAME_RATE_RTOL)
    assert _close(direct.gains.as_array(), ref.gains.as_array(), SAME_GAINS_RTOL)
    assert set(direct.active_limits) == set(ref.active_limits)
    for name in ("dissipation", "dissipation_scaled", "robustness"):
        assert getattr(direct.margins, name) == pytest.approx(getattr(ref.margins, name), rel=SAME_GAINS_RTOL)
    assert direct.stats.solves == ref.stats.solves


@pytest.mark.parametrize("norm", ["l1", "l2", "linf"])
def test_direct_repair_matches_the_cvxpy_path(point_mass, norm):
    kw = dict(norm=norm, stiffness=(1e4, 4e4))
    direct = syn.repair(BAD, point_mass.bounds, backend="direct", **kw)
    ref = syn.repair(BAD, point_mass.bounds, backend="cvxpy", **kw)
    assert direct.rho == pytest.approx(ref.rho, rel=SAME_RATE_RTOL)
    assert direct.distance == pytest.approx(ref.distance, rel=1e-6)
    assert _close(direct.gains.as_array(), ref.gains.as_array(), 1e-6)


def test_backend_that_cannot_run_the_solver_is_refused(point_mass):
    p = point_mass
    with pytest.raises(SpecError, match="backend"):
        syn.tune(p.bounds, p.limits, stiffness=p.environment, solver="SCS", backend="direct")


# --------------------------------------------------------------------------- infeasibility messages
def test_infeasible_only_by_the_design_margin_says_so():
    """Limits that admit exactly one gain set, certified by check but with less room than ε:
    the error must not claim "no gains within the limits are certified"; it names the margin."""
    b, g = PlantBounds(6, 4, 1), Gains(2000, 200, 1, 30.7)
    assert check(g, b).certified
    one = _lim((2000, 2000), (200, 200), (1, 1), (30.7, 30.7))
    with pytest.raises(InfeasibleError, match="design margin") as info:
        syn.tune(b, one, stiffness=(5e3, 5e4), design=DesignSpec(1.0))
    err = info.value
    assert "no gains within the limits are certified" not in str(err)
    assert "design margin ε" in err.blocking and f"ε = {SYNTHESIS_LMI_MARGIN:g}" in str(err)


def test_infeasible_fixed_rho_names_design_rho_and_the_range_works(point_mass):
    """design.rho = 200 1/s is far above what (41), (43) allow: design.rho must be named, with a
    ρ range in which tune then succeeds."""
    p = point_mass
    design = DesignSpec(robustness_min=1.0, rho=200.0)
    with pytest.raises(InfeasibleError, match="design.rho") as info:
        syn.tune(p.bounds, p.limits, stiffness=p.environment, design=design)
    err = info.value
    assert err.blocking[0] == "design.rho"
    m = re.search(r"set design\.rho within \[([0-9.e+-]+), ([0-9.e+-]+)\]", err.suggestion)
    assert m, err.suggestion
    lo, hi = float(m.group(1)), float(m.group(2))
    assert lo < hi < 200.0
    r = syn.tune(p.bounds, p.limits, stiffness=p.environment, design=DesignSpec(1.0, rho=math.sqrt(lo * hi)))
    assert r.certified and r.rho == pytest.approx(math.sqrt(lo * hi), rel=1e-12)


def test_repair_reports_a_tiny_move_into_the_limits_as_a_change():
    """k_P 5e-6 above its max, certified: it is moved onto the max; the change table must say so
    (changed means after != before, exactly), and the distance is that move."""
    g = Gains(5000 * (1 + 5e-6), 300, 1, 5)
    r = syn.repair(g, PlantBounds(6, 4, 1), LIM_A, stiffness=(5e3, 5e4))
    changed = {c.name: c.changed for c in r.changes}
    assert changed == {"kp": True, "kd": False, "kf": False, "ki": False}
    assert r.distance == pytest.approx(5e-6 / (1 + 5e-6), rel=1e-9)
