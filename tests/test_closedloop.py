"""lyapforce.analysis.closedloop: every numeric object equals the sympy derivation, and every consumer uses it.

Each form is compared with a *direct* evaluation of the expression of
:func:`lyapforce.derivation.symbolic.derive` (``subs`` of exact rationals at random points, then
``evalf``), not with the lambdified copy; the tolerance is
:data:`lyapforce.tolerances.SYMBOLIC_NUMERIC_RTOL` relative to the largest entry.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from lyapforce.analysis import attraction, closedloop, conditions, linear, polytopic, sampled
from lyapforce.derivation.symbolic import SYMBOLS, derive
from lyapforce.errors import SpecError
from lyapforce.simulation import simulate
from lyapforce.spec import Environment, Gains, PlantBounds
from lyapforce.tolerances import LAMBDA_MIN_FALLBACK_FRACTION, SYMBOLIC_NUMERIC_RTOL

D = derive()
S = D.symbols
N_POINTS = 4


def _point(rng: np.random.Generator) -> dict[str, object]:
    """A random admissible point: gains, bounds, ρ, k, a unit n, an SPD B, a state z, a task."""
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    B = Q @ np.diag(rng.uniform(0.5, 8.0, 3)) @ Q.T
    n = rng.normal(size=3)
    return {
        "gains": Gains(kp=rng.uniform(100, 5e3), kd=rng.uniform(10, 500), kf=rng.uniform(0, 3), ki=rng.uniform(0.5, 30)),
        "rho": rng.uniform(0.1, 20),
        "k": rng.uniform(1e3, 1e5),
        "lambda_max": rng.uniform(1, 20),
        "phi": rng.uniform(0, 10),
        "n": n / np.linalg.norm(n),
        "B": 0.5 * (B + B.T),
        "xdot": rng.normal(size=3),
        "e": rng.normal(size=3) * 1e-2,
        "s_n": rng.normal() * 1e-3,
        "x0": rng.normal(size=3),
        "x_d": rng.normal(size=3),
        "f_dn": rng.uniform(1, 50),
        "w": rng.normal(size=3),
    }


def _subs(p: dict[str, object]) -> dict[sp.Symbol, float]:
    """The point as a sympy substitution (floats as exact rationals: no rounding on the sympy side)."""
    g = p["gains"]
    out: dict[sp.Symbol, object] = {
        SYMBOLS["kp"]: g.kp, SYMBOLS["kd"]: g.kd, SYMBOLS["kf"]: g.kf, SYMBOLS["ki"]: g.ki,
        SYMBOLS["rho"]: p["rho"], SYMBOLS["k"]: p["k"], SYMBOLS["lambda_max"]: p["lambda_max"],
        SYMBOLS["phi"]: p["phi"], S["s_n"]: p["s_n"], S["f_dn"]: p["f_dn"],
    }
    Binv = np.linalg.inv(p["B"])
    for name, value in (("B", p["B"]), ("Binv", Binv)):
        for i in range(3):
            for j in range(i, 3):
                out[S[name][i, j]] = value[i, j]
    for name in ("n", "xdot", "e", "x0", "x_d", "w"):
        for i in range(3):
            out[S[name][i]] = p[name][i]
    return {s: sp.Rational(float(v)) for s, v in out.items()}


def _sym(expr: object, p: dict[str, object]) -> np.ndarray:
    """Direct evaluation of a derivation expression at the point."""
    v = sp.sympify(expr).xreplace(_subs(p))
    if isinstance(v, sp.MatrixBase):
        return np.array(v.evalf(30).tolist(), dtype=float)
    return np.array(float(v.evalf(30)))


def _close(got: np.ndarray, want: np.ndarray) -> None:
    scale = max(float(np.abs(want).max()), 1e-300)
    assert np.abs(np.asarray(got) - want).max() <= SYMBOLIC_NUMERIC_RTOL * scale


@pytest.fixture
def points(rng: np.random.Generator) -> list[dict[str, object]]:
    return [_point(rng) for _ in range(N_POINTS)]


# --------------------------------------------------------------------------- home == sympy
def test_F0_is_the_derived_F_at_zero_coriolis(points):
    for p in points:
        want = _sym(D.objects["F"].xreplace(dict.fromkeys(S["C"], 0)), p)
        _close(closedloop.closed_loop_matrix(p["gains"], p["B"], p["k"], p["n"]), want)


def test_loop_rows_and_open_loop_are_rows_of_F0(points):
    for p in points:
        g = p["gains"]
        F = _sym(D.objects["F0"], p)
        H = closedloop.loop_rows(g.kp, g.kd, g.kf, g.ki, p["k"], p["n"])
        _close(np.linalg.inv(p["B"]) @ H, F[:3])  # F₀ = F_c + E₁ B⁻¹ H
        zero = {SYMBOLS[a]: 0 for a in ("kp", "kd", "kf", "ki")}
        _close(closedloop.open_loop_matrix(p["B"], p["k"], p["n"]), _sym(D.objects["F0"].xreplace(zero), p))


def test_open_loop_from_cached_contact_parts_is_the_form_and_stays_unshared(points):
    """open_loop_matrix builds F₀ from parts cached per (k, n): the same matrix for a scalar β
    and for βI, twice in a row, and a caller that writes into its result changes no cache."""
    for p in points[:5]:
        beta = float(np.mean(np.linalg.eigvalsh(p["B"])))
        first = closedloop.open_loop_matrix(beta, p["k"], p["n"])
        first[:] = np.nan  # the caller owns its copy
        again = closedloop.open_loop_matrix(beta, p["k"], p["n"])
        assert np.all(np.isfinite(again))
        _close(again, closedloop.open_loop_matrix(beta * np.eye(3), p["k"], p["n"]))
        zero = {SYMBOLS[a]: 0 for a in ("kp", "kd", "kf", "ki")}
        want = _sym(D.objects["F0"].xreplace(zero), {**p, "B": beta * np.eye(3)})
        _close(again, want)


def test_scalar_inertia_is_checked_as_the_matrix_is():
    from lyapforce.errors import SpecError

    for bad in (0.0, -2.0):
        with pytest.raises(SpecError, match="positive definite"):
            closedloop.inertia_matrix(bad)
    with pytest.raises(SpecError, match="scalar or a 3x3"):
        closedloop.inertia_matrix(float("nan"))
    assert np.array_equal(closedloop.inertia_matrix(2.5), 2.5 * np.eye(3))


def test_P_is_eq30(points):
    for p in points:
        want = _sym(D.objects["P"], p)
        _close(closedloop.lyapunov_matrix(p["gains"], p["B"], p["k"], p["rho"], p["n"]), want)


def test_V_is_eq29_and_the_quadratic_form_of_P(points):
    for p in points:
        z = np.concatenate([p["xdot"], p["e"], [p["s_n"]]])
        got = closedloop.lyapunov_value(p["gains"], p["B"], p["k"], p["rho"], z, p["n"])
        _close(np.array(got), _sym(D.objects["V"], p))
        P = closedloop.lyapunov_matrix(p["gains"], p["B"], p["k"], p["rho"], p["n"])
        _close(np.array(got), np.array(0.5 * z @ P @ z))


def test_x_inf_s_n_and_the_equilibrium_integral_are_eqs12_and_22(points):
    for p in points:
        x_inf, f_inf = closedloop.equilibrium(p["n"], p["x0"], p["k"], p["x_d"], p["f_dn"])
        _close(x_inf, _sym(D.objects["x_inf"], p).reshape(3))
        np.testing.assert_allclose(f_inf, p["f_dn"] * p["n"], rtol=1e-15)
        s = closedloop.integral_state(p["gains"], p["w"], n=p["n"], x0=p["x0"], k=p["k"], x_d=p["x_d"], f_dn=p["f_dn"])
        _close(np.array(s), _sym(D.objects["s_n"], p))
        w_inf = closedloop.equilibrium_integral(p["gains"], n=p["n"], x0=p["x0"], k=p["k"], x_d=p["x_d"], f_dn=p["f_dn"])
        _close(w_inf, p["n"] * float(_sym(D.objects["omega_inf"], p)))
        # at the equilibrium integral, s_n of (22) vanishes
        s_inf = closedloop.integral_state(p["gains"], w_inf, n=p["n"], x0=p["x0"], k=p["k"], x_d=p["x_d"], f_dn=p["f_dn"])
        assert abs(s_inf) <= SYMBOLIC_NUMERIC_RTOL * float(np.abs(w_inf).max()) / p["k"]


def test_rho_window_and_slacks_are_41_to_43(points):
    for p in points:
        g = p["gains"]
        ends = closedloop.rho_window_ends(g.kp, g.kd, g.kf, g.ki, p["lambda_max"], p["phi"])
        for got, want in zip(ends, (D.rho_window.lower["42"], D.rho_window.upper["41"], D.rho_window.upper["43"]), strict=True):
            _close(got, _sym(want, p))
        lo, hi = float(ends[0]), float(min(ends[1], ends[2]))
        win = closedloop.rho_window(g, PlantBounds(lambda_max=p["lambda_max"], phi=p["phi"]))
        assert (win is None) == (lo >= hi)
        if win is not None:
            assert win == pytest.approx((lo, hi), rel=1e-15)
        # the slacks conditions reports are the derived lhs - rhs at its ρ
        r = conditions.check(g, PlantBounds(lambda_max=p["lambda_max"], phi=p["phi"]))
        q = dict(p, rho=r.rho)
        for eq, rel in D.conditions.items():
            _close(np.array(r.conditions[eq].slack), _sym(rel.lhs - rel.rhs, q))


def test_window_nonempty_on_both_sides_of_its_edge():
    """Just inside and just outside ρ_42 = min(ρ_41, ρ_43) (moving k_I), the verdict flips."""
    kp, kd, kf, lam, phi = 2000.0, 200.0, 1.0, 6.0, 4.0
    _, u41, u43 = closedloop.rho_window_ends(kp, kd, kf, 1.0, lam, phi)
    ki_edge = float(min(u41, u43)) * (1 + kf)  # ρ_42 = k_I/(1 + k_F) meets the upper end
    assert bool(closedloop.window_nonempty(kp, kd, kf, ki_edge * (1 - 1e-9), lam, phi))
    assert not bool(closedloop.window_nonempty(kp, kd, kf, ki_edge * (1 + 1e-9), lam, phi))


# --------------------------------------------------------------------------- consumers == home
def test_consumers_get_the_home_numbers(points):
    for p in points:
        g, B, k, n, rho = p["gains"], p["B"], p["k"], p["n"], p["rho"]
        F = closedloop.closed_loop_matrix(g, B, k, n)
        np.testing.assert_array_equal(linear.closed_loop_matrix(g, B, k, n), F)
        np.testing.assert_array_equal(linear.state_space(g, B, k, n).A, F)
        P = closedloop.lyapunov_matrix(g, B, k, rho, n)
        np.testing.assert_array_equal(attraction.lyapunov_matrix(g, B, k, rho, n), P)
        bounds = PlantBounds(lambda_max=p["lambda_max"], phi=p["phi"])
        assert attraction.rho_window(g, bounds) == closedloop.rho_window(g, bounds)
        kp, kd = np.array([g.kp, 10 * g.kp]), np.array([g.kd, 0.1 * g.kd])
        np.testing.assert_array_equal(
            linear.paper_certified(kp, kd, g.kf, g.ki, p["lambda_max"], p["phi"]),
            closedloop.window_nonempty(kp, kd, g.kf, g.ki, p["lambda_max"], p["phi"]),
        )
        prob = polytopic.PolytopicProblem(PlantBounds(lambda_max=5.0, phi=0.0, lambda_min=1.0), (k, 2 * k), normal=n)
        np.testing.assert_array_equal(prob._H(g, k), closedloop.loop_rows(g.kp, g.kd, g.kf, g.ki, k, n))
        A_p, B_p = sampled.plant_matrices(B, k, n)
        F_open = closedloop.open_loop_matrix(B, k, n)
        np.testing.assert_array_equal(A_p, F_open[:6, :6])
        # the sampled loop with T -> 0 is the continuous F₀: A_cl ≈ I + T F₀
        T = 1e-7
        A_cl = sampled.discrete_closed_loop(g, B, k, T, normal=n)
        np.testing.assert_allclose((A_cl - np.eye(7)) / T, F, rtol=1e-4, atol=1e-4 * np.abs(F).max())


def test_simulate_lyapunov_values_are_the_home_V(rng):
    p = _point(rng)
    g, n, k = p["gains"], p["n"], p["k"]
    N = 3
    Bs = np.stack([_point(rng)["B"] for _ in range(N)])
    xdot, x, w = rng.normal(size=(N, 3)), rng.normal(size=(N, 3)), rng.normal(size=(N, 3))
    at = closedloop.EquilibriumInputs(n=n, x0=p["x0"], k=k, x_d=p["x_d"], f_dn=p["f_dn"])
    V = simulate.lyapunov_values(Bs, xdot, x, w, gains=g, rho=p["rho"], at=at)
    for i in range(N):
        q = dict(p, B=Bs[i], xdot=xdot[i], w=w[i])
        x_inf = _sym(D.objects["x_inf"], q).reshape(3)
        q["e"] = x_inf - x[i]
        q["s_n"] = float(_sym(D.objects["s_n"], q))
        _close(np.array(V[i]), _sym(D.objects["V"], q))
    assert simulate.equilibrium is closedloop.equilibrium


def test_decay_rate_is_the_worst_F0_eigenvalue_over_the_one_sampler():
    g = Gains(kp=2000, kd=200, kf=1, ki=5)
    b = PlantBounds(lambda_max=6, phi=4, lambda_min=2)
    d = conditions.linearized_decay_rate(g, b, (1e4, 4e4), n_isotropic=3, n_random=4, n_stiffness=2)
    Bs = closedloop.inertia_samples(2, 6, (0, 0, 1), n_isotropic=3, n_random=4, seed=0)
    rates = [
        -np.linalg.eigvals(closedloop.closed_loop_matrix(g, B, k)).real.max() for B in Bs for k in (1e4, 4e4)
    ]
    assert d.samples == len(rates) == (3 + 6 + 4) * 2
    assert d.rate == pytest.approx(min(rates), rel=1e-12)


# --------------------------------------------------------------------------- shared inputs
def test_one_stiffness_type():
    env = Environment(normal=(0, 0, 1), point=(0, 0, 0), stiffness=2e4, stiffness_min=1e4, stiffness_max=5e4)
    for given, want in [((1e4, 5e4), (1e4, 5e4)), (3e3, (3e3, 3e3)), (env, (1e4, 5e4)),
                        (closedloop.StiffnessRange(1.0, 2.0), (1.0, 2.0))]:
        r = closedloop.stiffness_range(given)
        assert isinstance(r, closedloop.StiffnessRange) and r == want
        assert linear.stiffness_range(given) == r and conditions.stiffness_pair(given) == r
    assert conditions.stiffness_pair(None) is None
    for bad, match in [((5e4, 1e4), "swap"), ((1.0, 2.0, 3.0), "k_min, k_max"), (-1.0, "positive"),
                       ((0.0, 1.0), "positive"), ((1.0, float("inf")), "positive"), ("soft", "N/m")]:
        with pytest.raises(SpecError, match=match):
            closedloop.stiffness_range(bad)  # type: ignore[arg-type]


def test_one_lambda_min_rule_and_every_output_says_so():
    given = PlantBounds(lambda_max=6.0, phi=1.0, lambda_min=2.0)
    missing = PlantBounds(lambda_max=6.0, phi=1.0)
    assert closedloop.inertia_range(given) == (2.0, 6.0, False)
    assert closedloop.inertia_range(missing) == (6.0 * LAMBDA_MIN_FALLBACK_FRACTION, 6.0, True)
    assert closedloop.assumed_lambda_min(6.0) == pytest.approx(0.06)
    g, ks = Gains(kp=2000, kd=200, kf=1, ki=5), (1e4, 4e4)
    kw = dict(n_isotropic=2, n_random=2, n_stiffness=2)
    assert closedloop.LAMBDA_MIN_ASSUMED_NOTE in conditions.linearized_decay_rate(g, missing, ks, **kw).note
    assert closedloop.LAMBDA_MIN_ASSUMED_NOTE not in conditions.linearized_decay_rate(g, given, ks, **kw).note
    lv = linear.linearized_verdict(g, missing, ks, n_isotropic=2, n_random=2, n_stiffness=2, refine=False)
    assert lv.lambda_min_assumed and lv.lambda_range == (0.06, 6.0)
    assert not linear.linearized_verdict(g, given, ks, n_isotropic=2, n_random=2, n_stiffness=2, refine=False).lambda_min_assumed
    assert sampled.sampled_verdict(g, missing, ks, 1e-3).lambda_min_assumed
    assert not sampled.sampled_verdict(g, given, ks, 1e-3).lambda_min_assumed
    prob = polytopic.PolytopicProblem(missing, ks)
    assert prob.lambda_min_assumed and prob.lambda_range == (0.06, 6.0)


def test_the_one_sampler_stays_in_the_box(rng):
    lo, hi = 0.5, 4.0
    n = rng.normal(size=3)
    Bs = closedloop.inertia_samples(lo, hi, n, n_isotropic=4, n_random=30, seed=3)
    assert len(Bs) == 4 + 6 + 30
    eig = np.linalg.eigvalsh(np.array(Bs))
    assert eig.min() >= lo * (1 - 1e-12) and eig.max() <= hi * (1 + 1e-12)
    # the aligned vertices are diagonal in the plane frame (7), with n as third axis
    R = closedloop.plane_frame(n / np.linalg.norm(n))
    for B in Bs[4:10]:
        M = R.T @ B @ R
        assert np.allclose(M, np.diag(np.diag(M)), atol=1e-12 * hi)
        assert set(np.round(np.diag(M), 12)) <= {lo, hi}
    assert len(closedloop.inertia_samples(2.0, 2.0, n_isotropic=3)) == 3  # λ_m = λ_M: isotropic only


# --------------------------------------------------------------------------- isotropic channels of F₀
#: Coefficients of a characteristic polynomial from numpy's eigenvalues (``numpy.poly``) carry
#: the eigenvalue solver's backward error: relative to each coefficient, well within this.
CHARPOLY_EIG_RTOL = 1e-9
#: How far on each side of the closed-form stiffness limit the eigenvalues are checked.
LIMIT_SIDE = 1e-6


def _channel_point(rng: np.random.Generator) -> tuple[Gains, float, float, np.ndarray]:
    """Random gains over decades, an isotropic inertia β (kg), a stiffness k (N/m), a unit n."""
    g = Gains(kp=10 ** rng.uniform(1, 4), kd=10 ** rng.uniform(0, 3), kf=rng.uniform(0, 5), ki=10 ** rng.uniform(-1, 3))
    n = rng.normal(size=3)
    return g, float(10 ** rng.uniform(-0.5, 1.5)), float(10 ** rng.uniform(2, 5)), n / np.linalg.norm(n)


def _channel_bases(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal bases (7x3, 7x2) of the normal channel (nᵀẋ, nᵀe, s_n) and one tangential (pᵀẋ, pᵀe)."""
    p = closedloop.plane_frame(n)[:, 0]
    E_n = np.zeros((7, 3))
    E_n[0:3, 0], E_n[3:6, 1], E_n[6, 2] = n, n, 1.0
    E_t = np.zeros((7, 2))
    E_t[0:3, 0], E_t[3:6, 1] = p, p
    return E_n, E_t


def test_channel_polynomials_are_the_eigenvalue_polynomials_of_F0(rng):
    """The generated coefficients equal β·numpy.poly of the channel blocks of numeric F₀(βI).

    Each block is the restriction of F₀ (the channel is invariant: F₀ E = E A, by residual),
    for a random unit n; the whole 7x7 polynomial is the product normal · tangential² / β³.
    """
    for _ in range(20):
        g, beta, k, n = _channel_point(rng)
        F = closedloop.closed_loop_matrix(g, beta, k, n)
        normal, tangential = closedloop.channel_polynomials(g.kp, g.kd, g.kf, g.ki, beta, k)
        for E, coeffs in zip(_channel_bases(n), (normal, tangential), strict=True):
            A = E.T @ F @ E
            np.testing.assert_allclose(F @ E, E @ A, rtol=0, atol=1e-12 * np.abs(F).max())
            np.testing.assert_allclose(coeffs, beta * np.poly(A), rtol=CHARPOLY_EIG_RTOL, atol=0)
        full = np.polymul(normal, np.polymul(tangential, tangential)) / beta**3
        np.testing.assert_allclose(np.poly(F), full, rtol=1e-7, atol=0)  # 7x7, repeated roots: looser


def test_channel_forms_are_the_derivation_at_random_points(rng):
    """Polynomials, Hurwitz determinants, margin and the k limit against sympy's own evaluation."""
    o = D.objects
    for _ in range(N_POINTS):
        g, beta, k, _n = _channel_point(rng)
        lam = beta * rng.uniform(1, 3)
        sub = {SYMBOLS["kp"]: g.kp, SYMBOLS["kd"]: g.kd, SYMBOLS["kf"]: g.kf, SYMBOLS["ki"]: g.ki,
               SYMBOLS["beta"]: beta, SYMBOLS["k"]: k, SYMBOLS["lambda_max"]: lam}
        sub = {s: sp.Rational(v) for s, v in sub.items()}

        def want(expr, sub=sub):
            v = sp.sympify(expr).xreplace(sub)
            return np.array(v.evalf(30).tolist() if isinstance(v, sp.MatrixBase) else v.evalf(30), dtype=float).reshape(-1)

        got_poly = closedloop.channel_polynomials(g.kp, g.kd, g.kf, g.ki, beta, k)
        got_hurwitz = closedloop.hurwitz_determinants(g.kp, g.kd, g.kf, g.ki, beta, k)
        for got, key in zip(got_poly + got_hurwitz, ("charpoly_normal", "charpoly_tangential", "hurwitz_normal",
                                                      "hurwitz_tangential"), strict=True):
            _close(got, want(o[key]))
        _close(np.array(closedloop.routh_margin(g.kp, g.kd, g.kf, g.ki, beta, k)), want(o["routh_margin"]))
        slope = float(want(o["routh_k_slope"])[0])
        limit = closedloop.routh_stiffness_limit(g, lam)
        assert (limit is None) == (slope >= 0)
        if limit is not None:
            _close(np.array(limit), want(o["routh_k_limit"]))


def test_hurwitz_determinants_are_those_of_the_eigenvalue_polynomial(rng):
    """Leading minors of the Hurwitz matrix of numpy.poly(F₀ block); Δ_2's sign is the eigenvalue verdict."""
    stable_seen = unstable_seen = 0
    for _ in range(40):
        g, beta, k, n = _channel_point(rng)
        F = closedloop.closed_loop_matrix(g, beta, k, n)
        h_n, h_t = closedloop.hurwitz_determinants(g.kp, g.kd, g.kf, g.ki, beta, k)
        for E, h in zip(_channel_bases(n), (h_n, h_t), strict=True):
            a = beta * np.poly(E.T @ F @ E)
            m = len(a) - 1
            H = np.array([[a[2 * j - i + 1] if 0 <= 2 * j - i + 1 <= m else 0.0 for j in range(m)] for i in range(m)])
            minors = np.array([np.linalg.det(H[:r, :r]) for r in range(1, m + 1)])
            # Δ_r is a sum of products of r coefficients: its rounding is relative to that scale
            scale = np.array([np.prod(np.sort(np.abs(a))[::-1][:r]) for r in range(1, m + 1)])
            assert np.all(np.abs(h - minors) <= CHARPOLY_EIG_RTOL * np.maximum(np.abs(minors), scale))
        stable = bool(np.linalg.eigvals(F).real.max() < 0)
        if abs(h_n[1]) > 1e-6 * g.kd * (g.kp + (1 + g.kf) * k):  # away from the boundary
            assert (h_n[1] > 0) == stable
            stable_seen += stable
            unstable_seen += not stable
    assert stable_seen >= 5 and unstable_seen >= 5, "the sample must exercise both verdicts"


def test_routh_stiffness_limit_sits_exactly_on_the_eigenvalue_boundary(rng):
    """Slightly below the closed-form k limit F₀(λ_M I) is stable, slightly above it is not
    (eigenvalues, random unit n); at it a pair of poles is on the imaginary axis; and the limit
    is worst at β = λ_M (a smaller β is still stable just above it)."""
    checked = 0
    while checked < 10:
        g, lam, _k, n = _channel_point(rng)
        limit = closedloop.routh_stiffness_limit(g, lam)
        if limit is None:
            assert np.linalg.eigvals(closedloop.closed_loop_matrix(g, lam, 1e9, n)).real.max() < 0
            continue
        checked += 1
        below, at, above = (np.linalg.eigvals(closedloop.closed_loop_matrix(g, lam, limit * f, n))
                            for f in (1 - LIMIT_SIDE, 1.0, 1 + LIMIT_SIDE))
        assert below.real.max() < 0 < above.real.max()
        assert abs(at.real.max()) <= 1e-7 * np.abs(at).max()
        smaller = np.linalg.eigvals(closedloop.closed_loop_matrix(g, 0.5 * lam, limit * (1 + LIMIT_SIDE), n))
        assert smaller.real.max() < 0
        assert abs(float(closedloop.routh_margin(g.kp, g.kd, g.kf, g.ki, lam, limit))) <= 1e-12


def test_consumers_get_the_home_channel_numbers(rng):
    """linear and envelope answer with the home's channel forms (no second copy)."""
    from lyapforce.analysis.stiffness import k_max_continuous

    for _ in range(N_POINTS):
        g, beta, k, _n = _channel_point(rng)
        normal, tangential = linear.characteristic_polynomials(g, beta, k)
        home = closedloop.channel_polynomials(g.kp, g.kd, g.kf, g.ki, beta, k)
        np.testing.assert_array_equal(normal, home[0])
        np.testing.assert_array_equal(tangential, home[1])
        assert linear.hurwitz_margin(g.kp, g.kd, g.kf, g.ki, beta, k) == closedloop.routh_margin(g.kp, g.kd, g.kf, g.ki, beta, k)
        bounds = PlantBounds(lambda_max=beta, phi=0.0, lambda_min=0.5 * beta)
        assert k_max_continuous(g, bounds) == closedloop.routh_stiffness_limit(g, beta)
