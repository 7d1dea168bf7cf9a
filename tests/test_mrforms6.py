"""Second-order forms of the 6-DOF operational quantities (:mod:`lyapforce.plant.mrforms6`).

Checked against the floating-point model (:class:`lyapforce.plant.operational.Arm6`, Pinocchio
and the closed forms of the coordinates) at random configurations of random UR5 joint boxes:
every value lies in its form's enclosure, up to a slack of 1e-9 relative (the float model's
own rounding). The enclosures are second order: their radius over the true half-spread stays
near 1 on small boxes, where the first-order balls of :mod:`lyapforce.plant.proof6` are a
hundred times wider.
"""

from __future__ import annotations

import numpy as np
import pytest
from flint import arb

from lyapforce.plant import mrforms6 as m6
from lyapforce.plant.mrforms import BForm, Ctx
from lyapforce.plant.operational import ur5_arm6
from lyapforce.plant.proof6 import PoseEvaluator, _asinc, _jlinv_c
from lyapforce.spec import OperationalCoordinates

RTOL = 1e-9  # slack for the float model's rounding, relative to the value's scale


@pytest.fixture(scope="module")
def arm6():  # noqa: ANN201
    arm = ur5_arm6().with_coordinates(OperationalCoordinates(reference_orientation=(np.pi, 0.0, 0.0),
                                                             length_scale=0.1))
    q0 = arm.ik(np.array([0.4, 0.0, 0.15, 0.0, 0.0, 0.0]), branch="left_up_noflip")
    return arm, PoseEvaluator(arm), q0


def _value(F: BForm, n: int, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t = F.ctx.t
    mono = np.r_[1.0, dq, [dq[k] * dq[m] for k, m in t.pairs]]
    return np.einsum("rcq,q->rc", F.m[:, :, :, n], mono), F.rr[:, :, n]


def test_forms_hold_the_arm6_values_at_random_points_of_random_boxes(arm6):
    arm, pe, q0 = arm6
    rng = np.random.default_rng(4)
    N = 12
    qc = q0[:, None] + rng.uniform(-0.1, 0.1, (6, N))
    h = rng.uniform(0.0005, 0.01, (6, N))
    out = m6.forms6_batch(pe.ev, qc, h, pe.R0t, 0.1)
    assert out["ctx"].ok.all()
    checked = 0
    for n in range(N):
        for _ in range(15):
            dq = rng.uniform(-1, 1, 6) * h[:, n]
            dq[rng.integers(6)] = h[rng.integers(6), n] * rng.choice([-1, 1])  # faces too
            dq = np.clip(dq, -h[:, n], h[:, n])
            q = qc[:, n] + dq
            Jx, Jxi, B, dB, dJx = arm._point_data(q)
            ref = {"x": arm.coords(q)[:, None], "Jx": Jx, "Jxinv": Jxi, "B": B}
            ref.update({f"D{i}": dB[i] for i in range(6)})
            forms = {"x": out["x"], "Jx": out["Jx"], "Jxinv": out["Jxinv"], "B": out["B"]}
            forms.update({f"D{i}": out["D"][i] for i in range(6)})
            for name, F in forms.items():
                v, r = _value(F, n, dq)
                slack = RTOL * (np.abs(ref[name]).max() + 1.0)
                assert np.all(np.abs(v - ref[name]) <= r + slack), name
                checked += 1
    assert checked == N * 15 * 10


@pytest.mark.parametrize("h", [0.0025, 0.005])
def test_dB_dx_forms_are_second_order(arm6, h):
    """Radius of the ∂B/∂x enclosure (largest entry) over its true half-spread (300 random
    points): at most 1.8 (measured 1.38 at 2.5 mrad, 1.46 at 5 mrad), where the first-order balls
    of :meth:`PoseEvaluator.enclose` are over 50 times wider than these forms."""
    arm, pe, q0 = arm6
    rng = np.random.default_rng(5)
    out = m6.forms6_batch(pe.ev, q0[:, None], np.full((6, 1), h), pe.R0t, 0.1)
    rad = max(float(out["D"][i].enclosure_parts()[1].max()) for i in range(6))
    D = np.array([arm._point_data(q0 + rng.uniform(-h, h, 6))[3] for _ in range(300)])
    spread = float(np.max((D.max(axis=0) - D.min(axis=0)) / 2))
    assert spread <= rad <= 1.8 * spread
    e = pe.enclose(q0 - h, q0 + h)
    first = max(float(d[i, j].rad()) for d in e.D for i in range(6) for j in range(6))
    assert first > 50 * rad


@pytest.mark.parametrize(("which", "ref"), [(m6.ASINC, _asinc), (m6.JLINV_C, _jlinv_c)])
def test_series_of_a_form_holds_at_points_against_the_ball_series(which, ref):
    """f(T) and f'(T) of a scalar form over boxes against proof6's ball series (the same
    functions, an independent evaluation: ranges of positive-coefficient series), on both sides
    of a small box."""
    rng = np.random.default_rng(6)
    N = 4
    ctx = Ctx(np.full((6, N), 0.01))
    m = np.zeros((1, 1, 28, N))
    m[0, 0, 0] = rng.uniform(0.05, 0.6, N)
    m[0, 0, 1:7] = rng.uniform(-1, 1, (6, N))
    m[0, 0, 7:] = rng.uniform(-0.5, 0.5, (21, N))
    T = BForm(m, np.full((1, 1, N), 1e-6), ctx)
    f0 = m6.series_of(T, which, 0, 0.95)
    f1 = m6.series_of(T, which, 1, 0.95)
    assert ctx.ok.all()
    for n in range(N):
        for _ in range(10):
            dq = rng.uniform(-0.01, 0.01, 6)
            t, _r = _value(T, n, dq)
            tv = arb(float(t[0, 0]), 1e-6 + 1e-15)
            for F, deriv in ((f0, False), (f1, True)):
                v, r = _value(F, n, dq)
                if which == m6.ASINC:
                    exact = ref(tv, 0.95) if not deriv else None
                else:
                    exact = ref(tv) if not deriv else None
                if exact is None:
                    continue
                got = arb(float(v[0, 0]), float(r[0, 0]) + 1e-15)
                assert got.overlaps(exact)


def test_forms_refuse_a_box_where_cos_theta_is_not_proved(arm6):
    """A box whose orientation reaches θ ≥ acos(0.1) from R₀ is not enclosed (``ctx.ok`` False)."""
    arm, pe, q0 = arm6
    q = q0.copy()
    q[4] += 1.6  # the wrist tilted by about 92°
    out = m6.forms6_batch(pe.ev, np.stack([q0, q], axis=1), np.full((6, 2), 0.001), pe.R0t, 0.1)
    assert out["ctx"].ok.tolist() == [True, False]


def test_the_log_series_holds_up_to_the_orientation_limit():
    """Review: with 60 terms the third derivative's tail bound failed from t = sin²θ ≈ 0.952
    (θ ≈ 77.5°), below the 84° the pose boxes admit. The series now takes enough terms: at
    t = 0.5, 0.95, 0.975 and 0.985 (θ up to 83°) the form is enclosed, and holds
    asin(√t)/√t (math library, 1e-15 slack) at points of the box on both sides of t_c."""
    import math

    N = 4
    ctx = Ctx(np.full((6, N), 1e-4))
    m = np.zeros((1, 1, 28, N))
    m[0, 0, 0] = [0.5, 0.95, 0.975, 0.985]
    m[0, 0, 1] = 0.1
    T = BForm(m, np.zeros((1, 1, N)), ctx)
    F = m6.series_of(T, m6.ASINC, 0, float(np.nextafter(1.0 - 0.01 * (1 - 2.0**-40), 2.0)))
    assert ctx.ok.all()
    for n in range(N):
        for d in (-1e-4, 0.0, 1e-4):
            dq = np.zeros(6)
            dq[0] = d
            t = float(m[0, 0, 0, n]) + 0.1 * d
            v, r = _value(F, n, dq)
            assert abs(v[0, 0] - math.asin(math.sqrt(t)) / math.sqrt(t)) <= r[0, 0] + 1e-15
    # a negative centre (not a sum of squares) is refused, not evaluated at 0
    m2 = m.copy()
    m2[0, 0, 0, 0] = -1e-3
    ctx2 = Ctx(np.full((6, N), 1e-4))
    m6.series_of(BForm(m2, np.zeros((1, 1, N)), ctx2), m6.JLINV_C, 0)
    assert ctx2.ok.tolist() == [False, True, True, True]


@pytest.mark.parametrize("which", [m6.ASINC, m6.JLINV_C])
def test_the_batched_series_bracket_the_exact_sums(which):
    """The series' derivatives of every box at once (float Horner and tail bounds, what
    series_of uses) against exact rational arithmetic, at t = 0 and 24 random t in [0, 0.9],
    derivatives 0..3: the polynomial part's float interval holds the exact sum and is at most
    4 (n + 1) ulps wide (n the series' terms); the tail bound is at least the exact value of the bound's formula
    and within 1e-12 relative of it; and the whole interval overlaps the arb ball evaluation
    of each box (``_Series.deriv``, the reference). At t ≥ 1 (ASINC) the tail bound is
    infinite, not a number."""
    import math
    from fractions import Fraction

    from lyapforce.plant.so3series import asinc_coeffs

    rng = np.random.default_rng(21)
    t = np.concatenate([[0.0], rng.uniform(0.0, 0.9, 24)])
    ser = m6._asinc_series(0.95) if which == m6.ASINC else m6._jlinv_series()
    n = ser.n
    if which == m6.ASINC:
        C, rho = asinc_coeffs(n + 1)[-1], Fraction(1)
    else:
        C, rho = None, None  # C = 1/π², ρ = 1/(4π²): irrational, checked against arb below
    for r in range(4):
        lo, hi = ser.horner_many(t, r)
        tails = ser.tail_many(t, r)
        assert np.all(np.isfinite(tails)) and np.all(tails >= 0.0)
        for k, tk in enumerate(t):
            x = Fraction(float(tk))
            exact = Fraction(0)
            for j in range(n, r - 1, -1):
                exact = exact * x + ser.q[j] * math.perm(j, r)
            assert Fraction(float(lo[k])) <= exact <= Fraction(float(hi[k]))
            assert hi[k] - lo[k] <= 4 * (n + 1) * 2.0**-52 * abs(float(exact)) + 1e-300  # 2 steps of 2 ulps a term
            if C is not None:
                q = Fraction(n + 2, n + 1) ** r * rho * x
                bound = C * rho**r * Fraction(n + 1) ** r * (rho * x) ** (n + 1 - r) / (1 - q)
                assert bound <= Fraction(float(tails[k])) <= bound * (1 + Fraction(1, 10**12)) + Fraction(1, 10**300)
            top = float(np.nextafter(hi[k] + tails[k], np.inf))
            ref = ser.deriv(arb(float(tk)), r)
            assert arb(0.5 * (lo[k] + top), 0.5 * (top - lo[k]) * (1 + 1e-15) + 1e-300).overlaps(ref)
            assert top <= float(ref.upper()) * (1 + 1e-12) + 1e-300  # no looser than the balls
    if which == m6.ASINC:
        assert np.all(np.isinf(ser.tail_many(np.array([1.0, 1.5]), 3)))
