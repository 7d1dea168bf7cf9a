"""Sampled-data loop: exact discretisation, the T limit, and ZOH simulations either side of it."""

from __future__ import annotations

import json

import control
import numpy as np
import pytest
import scipy.linalg

from lyapforce.analysis import linear as L
from lyapforce.analysis import sampled as S
from lyapforce.analysis import stiffness as ST
from lyapforce.analysis.grid import GainGrid
from lyapforce.errors import SpecError
from lyapforce.spec import Gains, PlantBounds, SensorSpec, default_problem, to_dict

BOUNDS = PlantBounds(lambda_max=5.0, phi=2.0, lambda_min=1.0)
K = (5.0e3, 5.0e4)
GAINS = Gains(1000.0, 100.0, 1.0, 5.0)
N = np.array([0.0, 0.0, 1.0])

#: T is taken this fraction inside and outside the computed limit for the simulations.
T_OFFSET = 0.05


def test_discretisation_matches_python_control(rng):
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    B = Q @ np.diag([1.0, 2.0, 4.0]) @ Q.T
    A, Bp = S.plant_matrices(B, 2e4, N)
    T = 2e-3
    Phi, Gam = S.discretize(A, Bp, T)
    d = control.c2d(control.ss(A, Bp, np.eye(6), np.zeros((6, 3))), T, method="zoh")
    assert np.allclose(Phi, d.A, rtol=1e-10, atol=1e-12)
    assert np.allclose(Gam, d.B, rtol=1e-10, atol=1e-14)


def _expm_zoh(A, Bp, T):
    """Van Loan: Φ and Γ from scipy's expm of the augmented matrix (the independent reference)."""
    n, m = Bp.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, Bp
    E = scipy.linalg.expm(M * T)
    return E[:n, :n], E[:n, n:]


def test_closed_form_discretisation_matches_expm_on_random_loops(rng):
    # random inertia (Haar rotation, eigenvalues 0.1-30 kg), stiffness 1e2-1e6 N/m, normal,
    # T from 1e-6 s to 1 s (ωT from ~1e-5 to ~1e3, both sides of the series switch at 1)
    seen_series = seen_direct = False
    for _ in range(40):
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        B = Q @ np.diag(rng.uniform(0.1, 30.0, 3)) @ Q.T
        k = 10 ** rng.uniform(2, 6)
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        A, Bp = S.plant_matrices(B, k, n)
        assert S._zoh_terms(A, Bp) is not None  # the closed form, not expm, is what is tested
        w = np.sqrt(k * n @ np.linalg.solve(B, n))
        for T in np.geomspace(1e-6, 1.0, 9):
            Phi, Gam = S.discretize(A, Bp, T)
            Phi_r, Gam_r = _expm_zoh(A, Bp, T)
            # both are rounded: their difference grows like eps·ωT (measured <= 7e-15·ωT)
            tol = 1e-13 * max(1.0, w * T)
            assert np.linalg.norm(Phi - Phi_r) <= tol * np.linalg.norm(Phi_r)
            assert np.linalg.norm(Gam - Gam_r) <= tol * np.linalg.norm(Gam_r)
            seen_series |= w * T < S._SERIES_BELOW
            seen_direct |= w * T >= S._SERIES_BELOW
    assert seen_series and seen_direct


def test_zoh_coefficients_against_mpmath_either_side_of_the_series_switch(rng):
    import mpmath  # a dependency of sympy
    mpmath.mp.dps = 80  # f₄ at a = 1e-8 cancels 33 digits
    a_s = np.concatenate([[1e-8, 1 - 1e-12, 1.0, 1 + 1e-12], 10 ** rng.uniform(-4, 3, 40)])
    for a in a_s:
        x = mpmath.mpf(float(a))
        ref = ((1 - mpmath.cos(x)) / x**2, (x - mpmath.sin(x)) / x**3,
               (x**2 / 2 - 1 + mpmath.cos(x)) / x**4)
        for got, want in zip(S._zoh_coefficients(float(a)), ref, strict=True):
            assert got == pytest.approx(float(want), rel=1e-14)


def test_unstructured_matrix_falls_back_to_expm(rng):
    A, Bp = rng.normal(size=(6, 6)), rng.normal(size=(6, 3))
    assert S._zoh_terms(A, Bp) is None
    Phi, Gam = S.discretize(A, Bp, 0.3)
    Phi_r, Gam_r = _expm_zoh(A, Bp, 0.3)
    assert np.array_equal(Phi, Phi_r) and np.array_equal(Gam, Gam_r)


@pytest.mark.parametrize("delay", [False, True], ids=["no-delay", "delay"])
def test_sample_period_limit_unchanged_by_the_closed_form(monkeypatch, delay):
    # the job's T_max (max_sample_period, default samples and aligned vertices) with the
    # closed form against the same bisection through scipy's expm
    fast = [S.max_sample_period(GAINS, BOUNDS, K, delay=delay, vertices=v)
            for v in ("isotropic", "aligned")]
    monkeypatch.setattr(S, "_zoh_terms", lambda A, Bp: None)
    ref = [S.max_sample_period(GAINS, BOUNDS, K, delay=delay, vertices=v)
           for v in ("isotropic", "aligned")]
    for f, r in zip(fast, ref, strict=True):
        assert f.max_period == pytest.approx(r.max_period, rel=1e-9)
        assert f.bracket == pytest.approx(r.bracket, rel=1e-9)
        assert f.inside.spectral_radius == pytest.approx(r.inside.spectral_radius, rel=1e-12)


def test_small_period_recovers_the_continuous_loop():
    """log|μ|/T of the sampled loop tends to Re λ of F_0 (27) as T → 0."""
    for beta, k in ((1.0, 5e4), (5.0, 5e3)):
        lam = np.linalg.eigvals(L.closed_loop_matrix(GAINS, beta, k, N))
        for T in (1e-5, 1e-6):
            r = S.spectral_radius(GAINS, beta, k, T)
            assert np.log(r) / T == pytest.approx(lam.real.max(), rel=20 * T * np.abs(lam).max())


def _rk4_zoh(beta: float, k: float, T: float, steps: int, delay: bool, rng) -> np.ndarray:
    """Simulate the sampled loop: plant integrated by RK4 sub-steps (not expm), law (16) at samples.

    Returns the norm of the plant state (ẋ, e) at every sample.
    """
    g, n = GAINS, N
    A, Bp = S.plant_matrices(beta, k, n)  # ṗ = A p + B_p w: B ẍ = w + k nnᵀ e, ė = -ẋ
    p = rng.normal(size=6) * np.r_[np.full(3, 0.1), np.full(3, 1e-3)]
    sigma = 0.0
    w_prev = np.zeros(3)
    sub = 10
    h = T / sub
    norms = []
    for _ in range(steps):
        xd, e = p[:3], p[3:]
        w = -g.kd * xd + (g.kp * np.eye(3) + g.kf * k * np.outer(n, n)) @ e + g.ki * k * n * sigma
        applied = w_prev if delay else w
        sigma += T * (n @ e)  # forward-Euler force integral
        w_prev = w
        u = Bp @ applied
        for _ in range(sub):
            k1 = A @ p + u
            k2 = A @ (p + 0.5 * h * k1) + u
            k3 = A @ (p + 0.5 * h * k2) + u
            k4 = A @ (p + h * k3) + u
            p = p + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        norms.append(np.linalg.norm(p / np.r_[np.full(3, 0.1), np.full(3, 1e-3)]))
    return np.array(norms)


@pytest.mark.parametrize("delay", [False, True], ids=["no-delay", "one-sample-delay"])
def test_verdict_agrees_with_simulation_either_side_of_the_limit(rng, delay):
    lim = S.max_sample_period(GAINS, BOUNDS, K, delay=delay)
    assert 0 < lim.max_period < 1
    assert lim.inside.stable and not lim.outside.stable
    assert lim.bracket[1] - lim.bracket[0] <= 1e-3 * lim.max_period
    beta = lim.outside.worst_B[0][0]
    k = lim.outside.worst_k
    for factor, stable in ((1 - T_OFFSET, True), (1 + T_OFFSET, False)):
        T = factor * lim.max_period
        v = S.sampled_verdict(GAINS, BOUNDS, K, T, delay=delay)
        assert v.stable is stable
        mu = np.linalg.eigvals(S.discrete_closed_loop(GAINS, beta, k, T, delay=delay))
        dom = mu[np.argmax(np.abs(mu))]
        r = abs(dom)
        assert r == pytest.approx(S.spectral_radius(GAINS, beta, k, T, delay=delay))
        steps = int(np.ceil(2.0 / abs(np.log(r))))  # the dominant mode changes by e^±2
        # a complex dominant pair makes the norm oscillate: compare maxima over one period
        period = int(np.ceil(2 * np.pi / max(abs(np.angle(dom)), 2 * np.pi / steps)))
        norms = _rk4_zoh(beta, k, T, 2 * steps + period, delay, rng)
        late = norms[-period:].max()
        mid = norms[steps : steps + period].max()
        growth = late / mid  # dominant mode only, transients gone
        assert bool(growth < 1) is stable, (factor, growth, r)
        assert np.log(growth) / steps == pytest.approx(np.log(r), rel=0.05)


def test_delay_lowers_the_limit_and_kf_sets_it():
    t0 = S.max_sample_period(GAINS, BOUNDS, K).max_period
    t1 = S.max_sample_period(GAINS, BOUNDS, K, delay=True).max_period
    assert t1 < t0
    low_kf = S.max_sample_period(Gains(1000.0, 100.0, 0.3, 5.0), BOUNDS, K).max_period
    assert low_kf > t0


def test_constraint_for_tune():
    c = ST.SamplePeriodConstraint(5e-3, BOUNDS, K)
    assert not c.satisfied(GAINS) and c.margin(GAINS) < 0
    kf = c.largest_kf(GAINS)
    assert kf is not None and 0 < kf < GAINS.kf
    assert c.satisfied(Gains(GAINS.kp, GAINS.kd, kf, GAINS.ki))
    assert not c.satisfied(Gains(GAINS.kp, GAINS.kd, kf * 1.01 + 1e-3, GAINS.ki))
    fast = ST.SamplePeriodConstraint(1e-4, BOUNDS, K)
    assert fast.satisfied(GAINS) and fast.margin(GAINS) > 0 and fast.largest_kf(GAINS) == GAINS.kf


def test_constraint_from_the_default_problem():
    prob = default_problem()
    c = ST.SamplePeriodConstraint.from_problem(prob, BOUNDS)
    assert c.sample_period == prob.simulation.sample_period
    assert c.stiffness == (prob.environment.stiffness_min, prob.environment.stiffness_max)
    with pytest.raises(SpecError, match="bounds"):
        ST.SamplePeriodConstraint.from_problem(prob)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: S.sampled_verdict(GAINS, BOUNDS, K, 0.0), "positive time"),
        (lambda: S.sampled_verdict(GAINS, BOUNDS, K, 1e-3, vertices="full"), "vertices"),
        (lambda: S.max_sample_period(GAINS, BOUNDS, K, t_min=1.0, t_max=0.1), "below"),
        (lambda: ST.SamplePeriodConstraint(-1.0, BOUNDS, K), "positive time"),
    ],
    ids=["T-zero", "bad-vertices", "t-range", "constraint-T"],
)
def test_bad_input_raises_spec_error(call, match):
    with pytest.raises(SpecError, match=match):
        call()


def test_results_are_json_values():
    """Every result of the issue-7 modules serialises through spec.to_dict."""
    from lyapforce.analysis import attraction as A
    from lyapforce.analysis import polytopic as P

    results = [
        L.linearized_verdict(GAINS, BOUNDS, K, n_random=4, refine=False),
        L.region_comparison(BOUNDS, K, GainGrid([100.0, 1000.0], [10.0, 100.0], 1.0, 5.0)),
        P.polytopic_certificate(GAINS, BOUNDS, K),
        A.region_of_attraction(Gains(2000.0, 150.0, 2.0, 15.0), BOUNDS, K, 0.05),
        S.sampled_verdict(GAINS, BOUNDS, K, 1e-3),
        S.max_sample_period(GAINS, BOUNDS, K),
        ST.SamplePeriodConstraint(1e-3, BOUNDS, K),
    ]
    for r in results:
        d = json.loads(json.dumps(to_dict(r)))
        assert set(d) == set(r.__dataclass_fields__)


def _hand_sensor_loop_run(g, B, k, T, sensor, delay, x0, steps):
    """The digital law (16) with a force sensor, stepped by hand in physical units.

    ``r = k nᵀe``, ``m = C s + D r`` (sensor chain), ``w = −k_D ẋ + k_P e + k_F n m + k_I n I``,
    ``I⁺ = I + T m``, ``s⁺ = A s + B r``, ``p⁺ = Φ p + Γ w`` (``Γ w_{j−1}`` with a command delay).
    Returned in the states of :func:`lyapforce.analysis.sampled.discrete_closed_loop`: ``σ = I/k`` and the
    sensor state over k.
    """
    A, Bp = S.plant_matrices(B, k, N)
    Phi, Gam = S.discretize(A, Bp, T)
    As, Bs, Cs, Ds = S.sensor_chain(sensor, T)
    ns = As.shape[0]
    p, I, s = x0[:6].copy(), k * x0[6], k * x0[7:7 + ns].copy()
    w_prev = x0[7 + ns:].copy() if delay else None
    out = []
    for _ in range(steps):
        out.append(np.concatenate([p, [I / k], s / k] + ([w_prev] if delay else [])))
        r = k * N @ p[3:]
        m = float(Cs[0] @ s + Ds[0, 0] * r)
        w = -g.kd * p[:3] + g.kp * p[3:] + g.kf * N * m + g.ki * N * I
        p = Phi @ p + Gam @ (w_prev if delay else w)
        I, s = I + T * m, As @ s + Bs[:, 0] * r
        if delay:
            w_prev = w
    return np.array(out)


@pytest.mark.parametrize("delay", [False, True], ids=["no-delay", "command-delay"])
@pytest.mark.parametrize(
    "sensor",
    [None, SensorSpec(cutoff_hz=40.0), SensorSpec(cutoff_hz=80.0, filter_order=2, damping=0.5,
                                                  delay_samples=2), SensorSpec(delay_samples=3)],
    ids=["ideal", "order1", "order2-delay2", "delay3"],
)
def test_sensor_loop_matrix_steps_like_the_hand_written_law(rng, sensor, delay):
    # One code path for every sensor and delay: A_cl^j x0 against the law stepped by hand.
    g = Gains(*rng.uniform([200, 20, 0, 1], [3000, 300, 3, 30]))
    k, T, beta = 10 ** rng.uniform(3, 5), 10 ** rng.uniform(-4, -3), rng.uniform(1, 10)
    Acl = S.discrete_closed_loop(g, beta, k, T, delay=delay, sensor=sensor)
    x0 = rng.normal(size=Acl.shape[0])
    ref = _hand_sensor_loop_run(g, beta, k, T, sensor, delay, x0, 25)
    x, worst = x0.copy(), 0.0
    for j in range(25):
        worst = max(worst, float(np.max(np.abs(x - ref[j]))) / max(1.0, float(np.max(np.abs(ref[j])))))
        x = Acl @ x
    assert worst < 1e-9


def test_ideal_sensor_is_exactly_the_plain_loop():
    for delay in (False, True):
        plain = S.discrete_closed_loop(GAINS, 3.0, 2e4, 1e-3, delay=delay)
        ideal = S.discrete_closed_loop(GAINS, 3.0, 2e4, 1e-3, delay=delay, sensor=SensorSpec())
        assert np.array_equal(plain, ideal)
    v = S.sampled_verdict(GAINS, BOUNDS, K, 1e-3, sensor=SensorSpec(cutoff_hz=30.0, delay_samples=1))
    assert v.sensor is not None and v.samples == S.sampled_verdict(GAINS, BOUNDS, K, 1e-3).samples


def _normal_radius(g: Gains, beta: float, k: float, T: float) -> float:
    """Spectral radius of the normal channel's ZOH loop, built here by ``expm`` (ideal sensor).

    Plant on ``(e, v)``: ``ė = -v``, ``β v̇ = w + k e``; law ``w = -k_D v + (k_P + k_F k) e +
    k_I k σ``, ``σ⁺ = σ + T e``.
    """
    A = np.array([[0.0, -1.0], [k / beta, 0.0]])
    Bc = np.array([[0.0], [1.0 / beta]])
    M = scipy.linalg.expm(np.block([[A, Bc], [np.zeros((1, 3))]]) * T)
    Acl = np.zeros((3, 3))
    Acl[:2, :2] = M[:2, :2]
    Acl[:2, :] += np.outer(M[:2, 2], [g.kp + g.kf * k, -g.kd, g.ki * k])
    Acl[2] = [T, 0.0, 1.0]
    return float(np.max(np.abs(np.linalg.eigvals(Acl))))


def test_max_sample_period_is_the_first_loss_in_a_band_narrower_than_the_scan_ratio():
    # β = 20 kg on k = 1e8 N/m: the contact mode reaches Nyquist at T = π/ω = 1.405 ms, and
    # the band of instability below it (Jury: k_D tan(ωT/2) > βω) is 0.7 % wide, under the
    # scan's 4.4 % step; above it the loop is stable again up to 1.6 ms. The limit is the
    # band's lower edge, T₁ = 2 arctan(βω/k_D)/ω (k_I → 0; k_I = 4.83 moves it by < 1e-4).
    from lyapforce.analysis.scan import SCAN_RATIO

    g, beta, k = Gains(5000.0, 500.0, 0.0, 4.83), 20.0, 1e8
    w = np.sqrt(k / beta)
    t1, t_nyq = 2.0 * np.arctan(beta * w / g.kd) / w, np.pi / w
    assert t_nyq / t1 < SCAN_RATIO
    lim = S.max_sample_period(g, PlantBounds(lambda_max=beta, phi=0.0, lambda_min=beta), k)
    assert lim.max_period == pytest.approx(t1, rel=1e-3)
    assert "geometric scan of ratio" in lim.method
    side = 1e-3
    assert _normal_radius(g, beta, k, lim.max_period * (1 - side)) < 1.0
    assert _normal_radius(g, beta, k, lim.max_period * (1 + side)) > 1.0
    assert _normal_radius(g, beta, k, t_nyq * 1.05) < 1.0  # stable again past the band


def test_verdict_in_stiffness_is_sampled_verdict_at_that_stiffness(rng: np.random.Generator) -> None:
    """The stiffness scan's verdict (inertias built once) is sampled_verdict at the one k, field
    for field, with and without a sensor, at random k over ten decades."""
    g = Gains(kp=2000.0, kd=300.0, kf=0.5, ki=8.0)
    b = PlantBounds(lambda_max=12.0, phi=5.0, lambda_min=1.5)
    for sensor in (None, SensorSpec(cutoff_hz=80.0, filter_order=2, delay_samples=1)):
        at = S.verdict_in_stiffness(g, b, 1e-3, n_grid=4, sensor=sensor)
        for k in 10.0 ** rng.uniform(1.0, 9.0, 6):
            assert at(k) == S.sampled_verdict(g, b, float(k), 1e-3, n_grid=4, sensor=sensor)
