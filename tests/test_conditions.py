"""Tests of lyapforce.analysis.conditions against an independent, hand-typed numpy reference.

The reference below is typed from the derivation on purpose (the module itself takes every
closed form from lyapforce.derivation.symbolic): agreement of the two is the cross-check. The property
tests build the full 7×7 P (30) and F (27) with a Christoffel-consistent C and check
P ≻ 0 and V̇ = zᵀ(PF + ½Ṗ)z ≤ −(bound (38)) for random inertias allowed by (28), (37).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from lyapforce import Gains, PlantBounds, SpecError
from lyapforce.analysis.conditions import (
    EQUATIONS,
    build_certificate,
    certificate_failures,
    certified_region,
    check,
    check_many,
    linearized_decay_rate,
    stiffness_pair,
    verify_certificate,
)
from lyapforce.analysis.grid import GainGrid
from lyapforce.tolerances import CERTIFICATE_EIG_RTOL

#: Relative agreement required between the module and the hand-typed reference.
REF_RTOL = 1e-10

SETTINGS = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# --------------------------------------------------------------------------- reference
def ref_window(kp, kd, kf, ki, lM, phi):
    """Hand-typed window ends: ρ_42 = k_I/(1+k_F), ρ_41, ρ_43 (with the (43) erratum)."""
    lo = ki / (1.0 + kf)
    u41 = kd / (lM + phi / 2.0 + kd**2 / (4.0 * kp))
    u43 = np.sqrt(kp / lM)
    return lo, u41, u43


def ref_holds(rho, kp, kd, kf, ki, lM, phi):
    """Hand-typed conditions (41)-(43) at ρ, each as a bool."""
    c41 = kd - rho * lM - rho * phi / 2.0 > rho * kd**2 / (4.0 * kp)
    c42 = rho * (1.0 + kf) > ki
    c43 = kp > rho**2 * lM
    return c41, c42, c43


def ref_relative_slacks(rho, kp, kd, kf, ki, lM, phi):
    s41 = (kd - rho * lM - rho * phi / 2.0 - rho * kd**2 / (4.0 * kp)) / kd
    s42 = (rho * (1.0 + kf) - ki) / (rho * (1.0 + kf))
    s43 = (kp - rho**2 * lM) / kp
    return s41, s42, s43


def random_rotation(rng):
    Q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    return Q * np.sign(np.diag(r))


def christoffel_C(dB, xdot):
    """C_ij = Σ_k Γ_ijk ẋ_k, Γ_ijk = ½(∂_k B_ij + ∂_j B_ik − ∂_i B_jk); dB[k] = ∂B/∂x_k."""
    G = 0.5 * (
        np.einsum("kij->ijk", dB) + np.einsum("jik->ijk", dB) - np.einsum("ijk->ijk", dB)
    )
    return G @ xdot


def closed_loop(B, C, g, k, n):
    """F of (27), typed here independently."""
    Binv = np.linalg.inv(B)
    F = np.zeros((7, 7))
    F[:3, :3] = -Binv @ (C + g.kd * np.eye(3))
    F[:3, 3:6] = Binv @ (g.kp * np.eye(3) + (1 + g.kf) * k * np.outer(n, n))
    F[:3, 6] = g.ki * k * Binv @ n
    F[3:6, :3] = -np.eye(3)
    F[6, 3:6] = n
    return F


def lyapunov_P(B, g, k, n, rho):
    """P of (30), typed here independently."""
    P = np.zeros((7, 7))
    P[:3, :3] = B
    P[:3, 3:6] = -rho * B
    P[3:6, :3] = -rho * B
    P[3:6, 3:6] = g.kp * np.eye(3) + (1 + g.kf) * k * np.outer(n, n)
    P[3:6, 6] = g.ki * k * n
    P[6, 3:6] = g.ki * k * n
    P[6, 6] = rho * g.ki * k
    return P


# --------------------------------------------------------------------------- strategies
@st.composite
def problems(draw, mostly_certified: bool = True):
    """Bounds and gains; with ``mostly_certified`` the gains are built to have a window."""
    lm = draw(st.floats(0.2, 20.0))
    lM = lm * draw(st.floats(1.0, 8.0))
    phi = draw(st.floats(0.0, 3.0)) * lM
    kp = draw(st.floats(10.0, 1e5))
    a = lM + phi / 2
    kd = 2 * math.sqrt(a * kp) * draw(st.floats(0.2, 4.0))
    kf = draw(st.floats(0.0, 10.0))
    lo, u41, u43 = ref_window(kp, kd, kf, 1.0, lM, phi)
    up = min(u41, u43)
    frac = draw(st.floats(0.01, 0.97)) if mostly_certified else draw(st.floats(0.01, 3.0))
    ki = frac * up * (1 + kf)
    return Gains(kp=kp, kd=kd, kf=kf, ki=ki), PlantBounds(lambda_max=lM, phi=phi, lambda_min=lm)


# --------------------------------------------------------------------------- window
def test_window_matches_reference(rng):
    N = 2000
    kp, kd = rng.uniform(1, 1e5, N), rng.uniform(0.1, 2e3, N)
    kf, ki = rng.uniform(0, 10, N), rng.uniform(0.01, 100, N)
    lM, phi = rng.uniform(0.1, 50, N), rng.uniform(0, 50, N)
    res = check_many(kp, kd, kf, ki, lambda_max=lM, phi=phi)
    lo, u41, u43 = ref_window(kp, kd, kf, ki, lM, phi)
    np.testing.assert_allclose(res.rho_lower, lo, rtol=REF_RTOL)
    np.testing.assert_allclose(res.rho_upper, np.minimum(u41, u43), rtol=REF_RTOL)
    assert np.array_equal(res.window_nonempty, lo < np.minimum(u41, u43))
    # both outcomes occur in this sample, so the comparison is not vacuous
    assert 0.05 < res.window_nonempty.mean() < 0.95


@SETTINGS
@given(problems(mostly_certified=False))
def test_window_agrees_with_brute_force_scan(prob):
    g, b = prob
    r = check(g, b)
    rho = np.geomspace(1e-4, 1e4, 40001) * math.sqrt(g.kp / b.lambda_max) * 1e-1
    ok = np.logical_and.reduce(ref_holds(rho, g.kp, g.kd, g.kf, g.ki, b.lambda_max, b.phi))
    step = rho[1] / rho[0]
    if r.rho_interval is None:
        assert not ok.any()
    else:
        lo, hi = r.rho_interval
        inside = (rho > lo * step) & (rho < hi / step)
        # every scan point well inside the window satisfies all three, none outside does
        assert ok[inside].all()
        assert not ok[(rho < lo) | (rho > hi)].any()
        if inside.any():
            assert rho[ok].min() <= lo * step**2 and rho[ok].max() >= hi / step**2


@SETTINGS
@given(problems(mostly_certified=False))
def test_relative_slacks_and_rho_rule(prob):
    g, b = prob
    r = check(g, b)
    ref = ref_relative_slacks(r.rho, g.kp, g.kd, g.kf, g.ki, b.lambda_max, b.phi)
    for eq, v in zip(EQUATIONS, ref, strict=True):
        assert r.conditions[eq].relative_slack == pytest.approx(v, rel=1e-9, abs=1e-12)
        assert r.conditions[eq].holds == (r.conditions[eq].slack > 0)
    # the rule maximises the smallest relative slack: compare with a dense scan around ρ
    rho = r.rho * np.geomspace(0.2, 5.0, 4001)
    worst = np.minimum.reduce(ref_relative_slacks(rho, g.kp, g.kd, g.kf, g.ki, b.lambda_max, b.phi))
    assert min(ref) >= worst.max() - 1e-9


def test_user_rho_outside_window_is_not_certified():
    g, b = Gains(kp=2000, kd=200, kf=1, ki=5), PlantBounds(lambda_max=6, phi=4)
    r = check(g, b)
    assert r.certified and r.rho_interval is not None
    lo, hi = r.rho_interval
    assert check(g, b, rho=0.5 * (lo + hi)).certified
    for bad in (0.9 * lo, 1.1 * hi):
        rb = check(g, b, rho=bad)
        assert rb.rho_rule == "user"
        assert not rb.certified and "outside the window" in rb.reason


# --------------------------------------------------------------------------- properties
@SETTINGS
@given(problems(), st.integers(0, 2**32 - 1))
def test_certified_implies_P_pd_and_Vdot_nonpositive(prob, seed):
    g, b = prob
    kmin = 10 ** (seed % 5 + 2)
    kmax = kmin * 10
    r = check(g, b, stiffness=(kmin, kmax))
    assume(r.certified)
    rng = np.random.default_rng(seed)
    rho = r.rho
    Q2 = np.array([[g.kd - rho * b.lambda_max - rho * b.phi / 2, -rho * g.kd / 2], [-rho * g.kd / 2, rho * g.kp]])
    for _ in range(20):
        R = random_rotation(rng)
        eig = rng.uniform(b.lambda_min, b.lambda_max, 3)
        eig[rng.integers(3)] = rng.choice([b.lambda_min, b.lambda_max])
        B = R @ np.diag(eig) @ R.T
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        k = rng.uniform(kmin, kmax)
        xdot, e, sn = rng.normal(size=3) * rng.uniform(0.01, 10), rng.normal(size=3), rng.normal()
        dB = rng.normal(size=(3, 3, 3))
        dB = 0.5 * (dB + np.transpose(dB, (0, 2, 1)))
        S = np.einsum("i,ijk->jk", e, dB)
        nS = np.abs(np.linalg.eigvalsh(S)).max()
        dB *= (b.phi * rng.uniform(0, 1) / nS) if b.phi > 0 else 0.0
        C = christoffel_C(dB, xdot)
        Bdot = np.einsum("k,kij->ij", xdot, dB)
        # skew-symmetry (5) of the numpy C, so the reference itself is right
        assert np.allclose(Bdot - 2 * C, -(Bdot - 2 * C).T, atol=1e-12 * (1 + np.abs(Bdot).max()))
        P = lyapunov_P(B, g, k, n, rho)
        Pev = np.linalg.eigvalsh(P)
        assert Pev[0] > 0, f"P not positive definite: {Pev}"
        F = closed_loop(B, C, g, k, n)
        Pdot = np.zeros((7, 7))
        Pdot[:3, :3] = Bdot
        Pdot[:3, 3:6] = Pdot[3:6, :3] = -rho * Bdot
        z = np.concatenate([xdot, e, [sn]])
        vdot = z @ (P @ F + 0.5 * Pdot) @ z
        w = np.concatenate([xdot, e])
        bound = -w @ np.kron(Q2, np.eye(3)) @ w - k * (rho * (1 + g.kf) - g.ki) * (n @ e) ** 2
        scale = (np.abs(P).max() * np.abs(F).max() + np.abs(Pdot).max()) * (z @ z)
        assert vdot <= bound + 1e-9 * scale
        assert bound <= 0


@SETTINGS
@given(problems(mostly_certified=False))
def test_robustness_factor_by_bisection(prob):
    g, b = prob
    gam = check(g, b).margins.robustness

    def nonempty(f):
        lo, u41, u43 = ref_window(g.kp, g.kd, g.kf, g.ki, f * b.lambda_max, f * b.phi)
        return lo < min(u41, u43)

    lo_f, hi_f = 1e-9, 1e9
    if not nonempty(lo_f):
        assert gam == 0.0
        return
    for _ in range(200):
        mid = math.sqrt(lo_f * hi_f)
        lo_f, hi_f = (mid, hi_f) if nonempty(mid) else (lo_f, mid)
    assert gam == pytest.approx(lo_f, rel=1e-7)
    if abs(gam - 1.0) > 1e-9:  # away from the boundary, where rounding decides
        assert (gam > 1) == (check(g, b).rho_interval is not None)


def test_check_many_agrees_with_check(rng):
    N = 300
    kp, kd = rng.uniform(100, 5000, N), rng.uniform(10, 500, N)
    kf, ki = rng.uniform(0, 5, N), rng.uniform(0.5, 50, N)
    b = PlantBounds(lambda_max=6.0, phi=4.0, lambda_min=2.0)
    many = check_many(kp, kd, kf, ki, lambda_max=6.0, phi=4.0, lambda_min=2.0)
    assert 0.1 < many.certified.mean() < 0.9
    for i in range(N):
        r = check(Gains(kp[i], kd[i], kf[i], ki[i]), b)
        assert r.certified == bool(many.certified[i])
        assert r.rho == pytest.approx(many.rho[i], rel=1e-12)
        assert r.margins.robustness == pytest.approx(many.robustness[i], rel=1e-12)
        assert r.margins.dissipation == pytest.approx(many.dissipation[i], rel=1e-9, abs=1e-9)


def _assert_same_check_arrays(a, b, rtol=1e-15):
    """Verdicts equal exactly; every float result equal to ``rtol`` relative (NaN where NaN)."""
    assert a.certified.shape == b.certified.shape
    assert np.array_equal(a.certified, b.certified)
    assert np.array_equal(a.window_nonempty, b.window_nonempty)
    floats = [(a.rho_lower, b.rho_lower), (a.rho_upper, b.rho_upper), (a.rho, b.rho),
              (a.dissipation, b.dissipation), (a.dissipation_scaled, b.dissipation_scaled),
              (a.robustness, b.robustness)]
    floats += [(a.slack[eq], b.slack[eq]) for eq in a.slack]
    floats += [(a.relative_slack[eq], b.relative_slack[eq]) for eq in a.relative_slack]
    for x, y in floats:
        x, y = np.broadcast_to(x, a.certified.shape), np.broadcast_to(y, a.certified.shape)
        np.testing.assert_allclose(x, y, rtol=rtol, atol=0.0, equal_nan=True)


@pytest.mark.parametrize(
    "chunk, shape",
    [(7, (1000,)), (1, (13,)), (64, (30, 40)), (5, (3, 40)), (999, (1000,))],
    ids=["1d-chunk7", "1d-chunk1", "2d-rows", "2d-inside-rows", "1d-one-short"],
)
def test_check_many_chunks_agree_with_one_pass(rng, chunk, shape):
    # chunk smaller than the input: the same verdicts and slacks as chunk=None (one pass),
    # with λ_m given and a per-set ρ on some inputs, and bounds broadcast along an axis
    kp, kd = rng.uniform(100, 5000, shape), rng.uniform(10, 500, shape)
    kf, ki = rng.uniform(0, 5, shape), rng.uniform(0.5, 50, shape)
    lM = rng.uniform(4, 8, shape[-1])  # broadcast along the last axis
    kw = dict(lambda_max=lM, phi=4.0, lambda_min=2.0)
    one = check_many(kp, kd, kf, ki, **kw, chunk=None)
    assert 0.05 < one.certified.mean() < 0.95  # both verdicts present
    _assert_same_check_arrays(check_many(kp, kd, kf, ki, **kw, chunk=chunk), one)
    rho = rng.uniform(0.1, 5, shape)
    _assert_same_check_arrays(
        check_many(kp, kd, kf, ki, **kw, rho=rho, chunk=chunk),
        check_many(kp, kd, kf, ki, **kw, rho=rho, chunk=None),
    )


def test_check_many_chunk_must_be_positive_integer():
    for bad in (0, -3, 2.5, True):
        with pytest.raises(SpecError, match="chunk"):
            check_many(1e3, 1e2, 1.0, 5.0, lambda_max=6.0, phi=4.0, chunk=bad)


# --------------------------------------------------------------------------- certificate
def test_certificate_contents_and_residuals():
    g = Gains(kp=2000, kd=200, kf=1, ki=5)
    b = PlantBounds(lambda_max=6, phi=4, lambda_min=2)
    r = check(g, b, stiffness=(1e4, 4e4))
    cert = r.certificate
    assert r.certified and verify_certificate(cert)
    assert set(cert.matrices) == {
        "P40_xe(lambda_max)",
        "P40_xe(lambda_min)",
        "k*P40_s(k=10000)",
        "k*P40_s(k=40000)",
        "Q38 (x) I3",
    }
    rho = r.rho
    I3 = np.eye(3)
    ref = {
        "P40_xe(lambda_max)": np.block([[6 * I3, -rho * 6 * I3], [-rho * 6 * I3, 2000 * I3]]),
        "P40_xe(lambda_min)": np.block([[2 * I3, -rho * 2 * I3], [-rho * 2 * I3, 2000 * I3]]),
        "k*P40_s(k=40000)": 4e4 * np.array([[rho * 5, 5], [5, 2]]),
        "Q38 (x) I3": np.block(
            [[(200 - rho * 6 - rho * 2) * I3, -rho * 100 * I3], [-rho * 100 * I3, rho * 2000 * I3]]
        ),
    }
    for name, M in ref.items():
        assert np.abs(cert.matrices[name] - M).max() <= 1e-12 * np.abs(M).max()
        np.testing.assert_allclose(cert.eigenvalues[name], np.linalg.eigvalsh(M), rtol=1e-10)
    assert cert.sdot_coefficient["k=40000"] == pytest.approx(4e4 * (rho * 2 - 5), rel=1e-12)
    # μ is the smallest eigenvalue of the (38) matrix, which is Q38 ⊗ I3
    assert r.margins.dissipation == pytest.approx(cert.eigenvalues["Q38 (x) I3"][0], rel=1e-9)


def test_tampered_certificate_fails():
    g, b = Gains(kp=2000, kd=200, kf=1, ki=5), PlantBounds(lambda_max=6, phi=4)
    cert = check(g, b).certificate
    assert verify_certificate(cert)
    M = cert.matrices["Q38 (x) I3"]
    M[0, 0] = -1.0  # break positive definiteness; stored eigenvalues are not trusted
    assert not verify_certificate(cert)
    assert any("Q38" in f for f in certificate_failures(cert))


def test_certificate_without_lambda_min_has_one_P_block():
    cert = build_certificate(Gains(2000, 200, 1, 5), PlantBounds(lambda_max=6, phi=4), 3.0)
    assert [n for n in cert.matrices if n.startswith("P40_xe")] == ["P40_xe(lambda_max)"]
    assert cert.stiffness == (1.0,)


# --------------------------------------------------------------------------- decay rate
def test_decay_rate_isotropic_matches_polynomial_roots():
    g = Gains(kp=2000, kd=200, kf=1, ki=5)
    beta, k = 4.0, 2e4
    b = PlantBounds(lambda_max=beta, phi=1.0, lambda_min=beta)
    d = linearized_decay_rate(g, b, (k, k))
    normal = np.roots([beta, g.kd, g.kp + (1 + g.kf) * k, g.ki * k])
    tang = np.roots([beta, g.kd, g.kp])
    expected = -max(normal.real.max(), tang.real.max())
    assert d.rate == pytest.approx(expected, rel=1e-8)
    assert d.worst_inertia_isotropic
    # in stiff contact the slow pole is close to -k_I/(1+k_F)
    assert d.rate == pytest.approx(g.ki / (1 + g.kf), rel=0.05)


def test_decay_rate_sampled_over_box():
    g = Gains(kp=2000, kd=200, kf=1, ki=5)
    b = PlantBounds(lambda_max=6, phi=4, lambda_min=2)
    d = linearized_decay_rate(g, b, (1e4, 4e4))
    assert d.samples == (7 + 6 + 60) * 7
    assert d.rate > 0
    single = linearized_decay_rate(g, PlantBounds(lambda_max=6, phi=4, lambda_min=6), (1e4, 1e4))
    assert d.rate <= single.rate + 1e-12  # worst case over a larger box is no faster


# --------------------------------------------------------------------------- region
def test_region_grid_shrinks_with_phi():
    b1 = PlantBounds(lambda_max=6, phi=0.0)
    b2 = PlantBounds(lambda_max=6, phi=20.0)
    kw = dict(kp_range=(50, 4000), kd_range=(5, 400), n_kp=60, n_kd=50)
    grid = GainGrid.spaced(1.0, 5.0, **kw)
    r1 = certified_region(grid, b1)
    r2 = certified_region(grid, b2)
    assert r1.certified.shape == (50, 60)
    assert r2.fraction < r1.fraction
    assert not np.any(r2.certified & ~r1.certified)
    i, j = 20, 30
    single = check(Gains(r1.grid.kp[j], r1.grid.kd[i], 1.0, 5.0), b1)
    assert single.certified == bool(r1.certified[i, j])


def test_plot_certified_region(tmp_path):
    from lyapforce.presentation.plots import plot_certified_region

    regs = [
        certified_region(GainGrid.spaced(1.0, 5.0, kp_range=(50, 4000), kd_range=(5, 400), n_kp=40, n_kd=40),
                         PlantBounds(lambda_max=6, phi=phi))
        for phi in (0.0, 16.0)
    ]
    fig = plot_certified_region(regs, tmp_path / "region.png", points={"tuned": (2000.0, 200.0)})
    ax = fig.axes[0]
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[0].startswith("Φ = 0 kg") and labels[-1] == "tuned"
    assert (tmp_path / "region.png").stat().st_size > 1000
    with pytest.raises(SpecError, match="regions"):
        plot_certified_region([])


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        (dict(kp=-1.0), "gains.kp"),
        (dict(kd=float("nan")), "gains.kd"),
        (dict(kf=-0.5), "gains.kf"),
        (dict(ki=0.0), "gains.ki"),
        (dict(lambda_max=-1.0), "bounds.lambda_max"),
        (dict(phi=-1.0), "bounds.phi"),
        (dict(lambda_min=7.0), "bounds.lambda_min"),
        (dict(rho=-2.0), "rho"),
        (dict(kp=[1.0, float("inf")]), "gains.kp"),
    ],
    ids=["kp<0", "kd-nan", "kf<0", "ki=0", "lambdaM<0", "phi<0", "lm>lM", "rho<0", "kp-inf"],
)
def test_bad_input_check_many(kwargs, field):
    args = dict(kp=100.0, kd=10.0, kf=0.0, ki=1.0, lambda_max=6.0, phi=1.0, lambda_min=None, rho=None)
    args.update(kwargs)
    with pytest.raises(SpecError, match=field.replace(".", r"\.")):
        check_many(
            args.pop("kp"), args.pop("kd"), args.pop("kf"), args.pop("ki"), **args
        )


def test_bad_input_check():
    with pytest.raises(SpecError, match="gains.kp"):
        check(Gains(kp=-1, kd=1, kf=0, ki=1), PlantBounds(lambda_max=1, phi=0))
    with pytest.raises(SpecError, match="lambda_min"):
        PlantBounds(lambda_max=1, phi=0, lambda_min=2)
    with pytest.raises(SpecError, match="bounds"):
        check(Gains(1, 1, 0, 1), {"lambda_max": 1})  # type: ignore[arg-type]
    with pytest.raises(SpecError, match="rho"):
        check(Gains(1, 1, 0, 1), PlantBounds(lambda_max=1, phi=0), rho=float("nan"))
    with pytest.raises(SpecError, match="k_min"):
        stiffness_pair((10.0, 1.0))


def test_certificate_rtol_is_the_shared_constant():
    cert = check(Gains(2000, 200, 1, 5), PlantBounds(lambda_max=6, phi=4)).certificate
    assert cert.rtol == CERTIFICATE_EIG_RTOL


# --------------------------------------------------------------------------- scale invariance
@pytest.mark.parametrize(
    ("gains", "bounds"),
    [
        (Gains(5e7, 2000, 1, 5), PlantBounds(2.0, 1.0, lambda_min=0.05)),
        (Gains(1e9, 1e6, 0, 500), PlantBounds(1e3, 1e3, lambda_min=1.0)),
        (Gains(588766.6, 34.1586, 1.34419, 22.6109), PlantBounds(0.0509234, 0.022357, lambda_min=1.41473e-4)),
    ],
    ids=["kp5e7-lm0.05", "kp1e9-lm1", "random-lm1e-4"],
)
def test_more_plant_information_never_removes_the_certificate(gains, bounds):
    """Adding λ_m (only narrows the set of inertias) keeps a certificate; the λ_m block is redundant.

    Before the Jacobi-scaled test these were rejected: λ_min(P40_xe(λ_m)) ≈ λ_m < 1e-9 · k_P.
    """
    no_lm = PlantBounds(bounds.lambda_max, bounds.phi)
    assert check(gains, no_lm).certified
    r = check(gains, bounds)
    assert r.certified, r.reason
    assert bool(check_many(*gains.as_array(), lambda_max=bounds.lambda_max, phi=bounds.phi,
                           lambda_min=bounds.lambda_min).certified)
    # the scaled eigenvalues of the λ_m block are never below those of the λ_M block
    se = r.certificate.scaled_eigenvalues
    assert se["P40_xe(lambda_min)"][0] >= se["P40_xe(lambda_max)"][0] - 1e-15
    # raw eigenvalues still reported, in their units (λ_m is V's lower bound)
    assert r.certificate.eigenvalues["P40_xe(lambda_min)"][0] == pytest.approx(
        np.linalg.eigvalsh(r.certificate.matrices["P40_xe(lambda_min)"])[0], rel=1e-12
    )


def test_verdict_is_invariant_under_a_change_of_time_unit():
    """Seconds → milliseconds rescales k_P by 1e-6, k_D, k_I, ρ by 1e-3 (λ, Φ in kg unchanged).

    The verdict must not depend on the unit (the scaled eigenvalues are unit-free).
    """
    g = Gains(5e7, 2000, 1, 5)
    b = PlantBounds(2.0, 1.0, lambda_min=0.05)
    r1 = check(g, b)
    for s in (1e-3, 1e3):
        gs = Gains(g.kp * s * s, g.kd * s, g.kf, g.ki * s)
        r2 = check(gs, b, rho=r1.rho * s)
        assert r2.certified == r1.certified
        for name, ev in r1.certificate.scaled_eigenvalues.items():
            np.testing.assert_allclose(r2.certificate.scaled_eigenvalues[name], ev, rtol=1e-9, atol=1e-12)


#: The verdict and "the ρ window is non-empty" may disagree only when the window's relative
#: width ρ_upper/ρ_lower − 1 is below this (the scaled eigenvalues at the rule's ρ are about a
#: quarter of the width; the verdict needs >= CERTIFICATE_EIG_RTOL = 1e-9).
WINDOW_EDGE_RTOL = 1e-6


def test_window_nonempty_iff_certified_away_from_the_edges():
    """Random gains and bounds over many decades, plus points placed just inside/outside the edge."""
    rng = np.random.default_rng(1)
    n = 20000
    kp, kd, kf, ki = (10 ** rng.uniform(a, c, n) for a, c in [(0, 6), (-1, 4), (-2, 2), (-2, 3)])
    lM = 10 ** rng.uniform(-2, 2, n)
    phi = lM * 10 ** rng.uniform(-3, 1, n)
    lm = lM * 10 ** rng.uniform(-3, 0, n)
    # move k_I so that the window's relative width is ±10^u, u in [-12, 0]
    lo, u41, u43 = ref_window(kp, kd, kf, ki, lM, phi)
    up = np.minimum(u41, u43)
    half = n // 2
    width = 10 ** rng.uniform(-12, 0, n - half) * rng.choice([-1.0, 1.0], n - half)
    ki = ki.copy()
    ki[half:] = up[half:] / (1.0 + width) * (1.0 + kf[half:])
    cm = check_many(kp, kd, kf, ki, lambda_max=lM, phi=phi, lambda_min=lm)
    rel_width = cm.rho_upper / cm.rho_lower - 1.0
    disagree = cm.window_nonempty != cm.certified
    assert not np.any(disagree & (np.abs(rel_width) > WINDOW_EDGE_RTOL)), rel_width[disagree].max()
    assert not np.any(cm.certified & ~cm.window_nonempty)
    # and the scalar check agrees with check_many on a sample including the edge points
    for i in rng.choice(n, 40, replace=False):
        r = check(Gains(kp[i], kd[i], kf[i], ki[i]), PlantBounds(lM[i], phi[i], lm[i]))
        assert r.certified == bool(cm.certified[i]), (i, r.reason)
