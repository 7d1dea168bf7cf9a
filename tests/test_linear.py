"""The linearised loop: Routh–Hurwitz against eigenvalues, the exact and certified regions."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from lyapforce.analysis import linear as L
from lyapforce.analysis.conditions import check
from lyapforce.analysis.grid import GainGrid
from lyapforce.errors import SpecError
from lyapforce.spec import Environment, Gains, PlantBounds

#: Eigenvalue cases whose Routh–Hurwitz margin is this close to 0 are skipped (the
#: verdict there is decided by rounding, not by the criterion).
MARGIN_SKIP = 1e-6

ENV = Environment(normal=(0.0, 0.0, -1.0), stiffness=1e4, stiffness_min=5e3, stiffness_max=5e4)
BOUNDS = PlantBounds(lambda_max=5.0, phi=2.0, lambda_min=1.0)


def _random_gains(rng: np.random.Generator) -> Gains:
    return Gains(
        kp=10 ** rng.uniform(1, 4),
        kd=10 ** rng.uniform(0, 3),
        kf=rng.uniform(0, 5),
        ki=10 ** rng.uniform(-1, 3),
    )


def test_closed_loop_matrix_matches_eq27_by_residual(rng):
    """F_0 z reproduces B ẍ = -k_D ẋ + (k_P I + k'_F k nnᵀ) e + k_I k n s_n, ė = -ẋ, ṡ_n = nᵀe."""
    g = _random_gains(rng)
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    B = Q @ np.diag(rng.uniform(1, 5, 3)) @ Q.T
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    k = 2.0e4
    F = L.closed_loop_matrix(g, B, k, n)
    z = rng.normal(size=7)
    xd, e, s = z[:3], z[3:6], z[6]
    rhs = -g.kd * xd + (g.kp * np.eye(3) + (1 + g.kf) * k * np.outer(n, n)) @ e + g.ki * k * n * s
    dz = F @ z
    assert np.allclose(B @ dz[:3], rhs, rtol=1e-12, atol=1e-9 * np.abs(rhs).max())
    assert np.allclose(dz[3:6], -xd, rtol=0, atol=1e-15)
    assert dz[6] == pytest.approx(n @ e, rel=1e-12)


def test_characteristic_polynomial_factorises(rng):
    """det(sI - F_0(βI)) = normal(s) tangential(s)² / β³ (coefficient residual)."""
    for _ in range(20):
        g = _random_gains(rng)
        beta = rng.uniform(0.5, 10)
        k = 10 ** rng.uniform(3, 5)
        F = L.closed_loop_matrix(g, beta, k, (0, 0, 1))
        normal, tangential = L.characteristic_polynomials(g, beta, k)
        expected = np.polymul(normal, np.polymul(tangential, tangential)) / beta**3
        got = np.poly(F)
        assert np.allclose(got, expected, rtol=1e-7, atol=0), (got, expected)


def test_routh_hurwitz_agrees_with_eigenvalues_at_random_gains(rng):
    """The closed-form verdict equals the sign of max Re eig (numpy and python-control)."""
    agree = checked = 0
    stable_seen = unstable_seen = 0
    for _ in range(400):
        g = _random_gains(rng)
        beta = 10 ** rng.uniform(-0.5, 1.5)
        k = 10 ** rng.uniform(2, 5)
        m = float(L.hurwitz_margin(g.kp, g.kd, g.kf, g.ki, beta, k))
        if abs(m) < MARGIN_SKIP:
            continue
        checked += 1
        rh = L.routh_hurwitz_stable(g, beta, k)
        eig = np.linalg.eigvals(L.closed_loop_matrix(g, beta, k, (0, 0, 1)))
        poles = L.state_space(g, beta, k, (0, 0, 1)).poles()
        assert np.allclose(np.sort_complex(eig), np.sort_complex(poles), rtol=1e-8, atol=1e-8)
        stable_eig = bool(eig.real.max() < 0)
        agree += rh == stable_eig
        stable_seen += stable_eig
        unstable_seen += not stable_eig
    assert checked > 300
    assert agree == checked
    assert stable_seen > 50 and unstable_seen > 50, "the sample must exercise both verdicts"


_gain = st.floats(min_value=1e-2, max_value=1e5)
_kf = st.floats(min_value=0.0, max_value=10.0)


@settings(max_examples=300, deadline=None)
@given(kp=_gain, kd=_gain, kf=_kf, ki=_gain, beta=st.floats(0.1, 100.0), k=st.floats(1.0, 1e6))
def test_routh_hurwitz_equals_eigenvalues_for_every_valid_input(kp, kd, kf, ki, beta, k):
    """Property: the closed form and numpy's eigenvalues agree away from the boundary."""
    g = Gains(kp, kd, kf, ki)
    m = float(L.hurwitz_margin(kp, kd, kf, ki, beta, k))
    assume(abs(m) > MARGIN_SKIP)
    eig = np.linalg.eigvals(L.closed_loop_matrix(g, beta, k, (0.0, 0.0, 1.0)))
    scale = np.abs(eig).max()
    assume(abs(eig.real.max()) > 1e-9 * scale)  # eigenvalues resolvable in double precision
    assert L.routh_hurwitz_stable(g, beta, k) == bool(eig.real.max() < 0)


@settings(max_examples=300, deadline=None)
@given(
    kp=_gain,
    kd=_gain,
    kf=_kf,
    ki=_gain,
    lam=st.floats(0.1, 100.0),
    phi=st.floats(0.0, 100.0),
    kmax=st.floats(1.0, 1e6),
)
def test_certified_implies_exactly_stable_for_every_valid_input(kp, kd, kf, ki, lam, phi, kmax):
    """Property: (41)–(43) at any Φ >= 0 imply the exact isotropic condition (a theorem)."""
    if L.paper_certified(kp, kd, kf, ki, lam, phi):
        assert L.isotropic_stable(kp, kd, kf, ki, lam, kmax)


def test_isotropic_region_is_worst_at_lambda_max_and_k_max(rng):
    """Stable at (λ_M, k_max) implies stable for every smaller β and k (eigenvalues on a grid)."""
    for _ in range(30):
        g = _random_gains(rng)
        if not L.isotropic_stable(g.kp, g.kd, g.kf, g.ki, 5.0, 5e4):
            continue
        for beta in (0.5, 1.0, 2.5, 5.0):
            for k in (1e2, 5e3, 5e4):
                eig = np.linalg.eigvals(L.closed_loop_matrix(g, beta, k, (0, 0, 1)))
                assert eig.real.max() < 0


def test_paper_certified_agrees_with_conditions_module(rng):
    """The stand-alone ρ window of (41)–(43) gives conditions.check's verdict."""
    n = 0
    for _ in range(150):
        g = _random_gains(rng)
        lo = g.ki / (1 + g.kf)
        hi = min(g.kd / (5.0 + 1.0 + g.kd**2 / (4 * g.kp)), np.sqrt(g.kp / 5.0))
        if abs(hi - lo) < 1e-3 * max(lo, hi):  # boundary cases: the certificate's margin decides
            continue
        mine = bool(L.paper_certified(g.kp, g.kd, g.kf, g.ki, 5.0, 2.0))
        theirs = check(g, PlantBounds(lambda_max=5.0, phi=2.0)).certified
        assert mine == theirs, g
        n += mine
    assert n > 10


def test_certified_region_lies_inside_the_exact_region():
    rc = L.region_comparison(
        BOUNDS, ENV, GainGrid(np.geomspace(100, 5000, 25), np.geomspace(10, 500, 25), 1.0, 5.0)
    )
    a = rc.arrays()
    assert rc.certified_unstable == 0
    assert not np.any(a["certified"] & ~a["stable"])
    assert not np.any(a["certified_linear"] & ~a["stable"])
    # Φ only removes certified points
    assert not np.any(a["certified"] & ~a["certified_linear"])
    # shares, recomputed independently
    KP, KD = np.meshgrid(a["kp"], a["kd"])
    stable = KD * (KP / 5e4 + 2.0) > 5.0 * 5.0
    assert np.array_equal(stable, a["stable"])
    assert rc.certified_share == pytest.approx((a["certified"] & stable).sum() / stable.sum())
    assert 0 < rc.certified_share < 1


def test_linearized_verdict_stable_and_unstable():
    good = L.linearized_verdict(Gains(1000, 100, 1, 5), BOUNDS, ENV)
    assert good.stable and good.isotropic_exact and good.max_real_part < 0
    n = L.LINEAR_SAMPLES  # the one default sample, shared with the decay rate
    assert good.samples == (n["n_isotropic"] + 6 + n["n_random"]) * n["n_stiffness"] == 511
    # k_D (k_P/k + k'_F) < λ_M k_I at k_max: unstable at B = λ_M I, k = k_max
    bad_gains = Gains(1000, 10, 0.0, 5.0)
    assert not L.isotropic_stable(1000, 10, 0, 5, 5.0, 5e4)
    bad = L.linearized_verdict(bad_gains, BOUNDS, ENV)
    assert not bad.stable and not bad.isotropic_exact and bad.max_real_part > 0
    assert bad.worst_k == pytest.approx(5e4)
    assert np.allclose(bad.worst_B, 5.0 * np.eye(3))


def test_anisotropic_search_finds_nothing_worse_than_lambda_max(rng):
    """Observed fact (not a theorem): over random gains stable at B = λ_M I, k = k_max, the
    sampled and locally optimised unaligned inertias stay stable and no worse than the worst
    isotropic βI."""
    n = 0
    while n < 8:
        g = _random_gains(rng)
        if not L.isotropic_stable(g.kp, g.kd, g.kf, g.ki, 5.0, 5e4):
            continue
        n += 1
        v = L.linearized_verdict(g, BOUNDS, ENV, n_random=20, n_stiffness=3)
        assert v.refined and v.stable
        iso = max(  # the worst isotropic pole, on a fine (β, k) grid
            np.linalg.eigvals(L.closed_loop_matrix(g, b, k, ENV.n)).real.max()
            for b in np.geomspace(1.0, 5.0, 30)
            for k in np.geomspace(5e3, 5e4, 10)
        )
        assert v.max_real_part <= iso + 1e-3 * abs(iso)


def test_linearized_verdict_without_lambda_min_says_so():
    v = L.linearized_verdict(
        Gains(1000, 100, 1, 5), PlantBounds(lambda_max=5.0, phi=2.0), (5e3, 5e4)
    )
    assert v.lambda_min_assumed
    assert v.lambda_range[0] < v.lambda_range[1] == 5.0


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: L.stiffness_range((5e4, 5e3)), "swap"),
        (lambda: L.stiffness_range((1.0, 2.0, 3.0)), "k_min, k_max"),
        (lambda: L.stiffness_range(-1.0), "positive"),
        (
            lambda: L.closed_loop_matrix(Gains(1, 1, 1, 1), [[1, 2, 0], [0, 1, 0], [0, 0, 1]], 1.0),
            "symmetric",
        ),
        (lambda: L.closed_loop_matrix(Gains(1, 1, 1, 1), -np.eye(3), 1.0), "positive definite"),
        (lambda: L.closed_loop_matrix(Gains(1, 1, 1, 1), 1.0, 1.0, (0, 0, 0)), "non-zero"),
        (lambda: GainGrid([], [1.0], 1, 5), "grid.kp"),
        (lambda: GainGrid([1.0], [-1.0], 1, 5), "grid.kd"),
    ],
    ids=["k-swapped", "k-three", "k-negative", "B-asym", "B-indef", "n-zero", "kp-empty", "kd-neg"],
)
def test_bad_input_raises_spec_error(call, match):
    with pytest.raises(SpecError, match=match):
        call()


def test_decay_rate_and_verdict_search_the_same_sample():
    """tune's decay rate and check's linearised verdict report the same count (they printed 511
    and 255) and, unrefined, the same worst pole (rtol 1e-9), for a tilted plane too."""
    from lyapforce.analysis.conditions import linearized_decay_rate

    for env in (ENV, dataclasses.replace(ENV, normal=(0.0, 0.6, 0.8))):
        g = Gains(1000, 100, 1, 5)
        d = linearized_decay_rate(g, BOUNDS, env)
        v = L.linearized_verdict(g, BOUNDS, env, refine=False)
        assert d.samples == v.samples == 511
        assert v.max_real_part == pytest.approx(-d.rate, rel=1e-9)
