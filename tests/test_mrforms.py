"""The batched midpoint-radius forms (lyapforce.plant.mrforms) against exact and independent references.

Three levels, each against a reference that shares no rounding with the code under test:

* every rounding-error bound, on adversarial inputs (cancellation, tiny, subnormal and huge
  magnitudes), against exact rational arithmetic (:class:`fractions.Fraction`): the exact
  result of each operation, for exact points inside the operands, lies within the computed
  midpoint ± radius;
* the chain (:func:`~lyapforce.plant.mrforms.forms_batch`): its enclosures of ``J``, ``B`` and
  ``D_i = ∂B/∂x_i`` hold Pinocchio's values at points of random boxes (corners included),
  overlap the python-flint reference (``ChainEvaluator.evaluate`` and ``_operational``),
  hold the reference's midpoints and are at most a few per cent wider; a box evaluated in a
  batch gets exactly the enclosures it gets alone (the vectorised ones are the scalar ones);
* the proof: the batched engine's bounds bracket the sampled values, as the reference
  engine's do, and agree with them within the gap target.
"""

from __future__ import annotations

import dataclasses
from fractions import Fraction as F

import numpy as np
import pytest
from flint import arb

from lyapforce.plant import mrforms as mf
from lyapforce.plant import proof
from lyapforce.plant.bounds import compute_bounds
from lyapforce.plant.intervals import (
    ChainEvaluator,
    QMat,
    chain_from_pinocchio,
    hull,
    qmat_of_batch,
)
from lyapforce.plant.robots import panda, puma560, ur5
from lyapforce.spec import Workspace

#: Relative slack for float samples (Pinocchio's values carry ~1e-13 rounding) against enclosures.
SAMPLE_RTOL = 1e-9
#: The batched enclosure's radius may exceed the reference's by this fraction at most (its
#: remainders are bounded through absolute values where arb keeps signed midpoints; measured
#: up to 17 % on these boxes of half-width up to 0.04 rad, 2-6 % on the proof's typical boxes).
WIDTH_RTOL = 0.25
PAIRS = mf.PAIRS

# Magnitude families: cancellation-prone, tiny, subnormal, large.
_SCALES = [1.0, 1e-8, 1e8, 1e-300, 5e-324 * 7, 1e11]


def _adversarial(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Floats mixing signs and the magnitudes of ``_SCALES``, with near-cancelling pairs."""
    x = rng.standard_normal(shape) * rng.choice(_SCALES, size=shape)
    flat = x.reshape(-1)
    for i in range(0, flat.size - 1, 3):  # a + b ≈ 0: catastrophic cancellation
        flat[i + 1] = -flat[i] * (1 + rng.choice([0.0, 2.0**-52, 2.0**-30]))
    return x


def _frac(a: np.ndarray) -> np.ndarray:
    return np.vectorize(F, otypes=[object])(a)


def _point_in(mid: np.ndarray, rad: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Exact rational points inside the balls (corners and random)."""
    t = np.vectorize(F, otypes=[object])(rng.choice([-1, 1, 0], size=mid.shape))
    return _frac(mid) + t * _frac(rad)


def _mm_exact(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    return np.array([[sum((A[i, k] * B[k, j] for k in range(A.shape[1])), F(0)) for j in range(B.shape[1])]
                     for i in range(A.shape[0])], dtype=object)


# --------------------------------------------------------------------------- rounding bounds
def test_up_bound_covers_sums_of_products_exactly():
    rng = np.random.default_rng(0)
    for _ in range(200):
        a = np.abs(_adversarial(rng, (12,)))
        b = np.abs(_adversarial(rng, (12,)))
        a = np.minimum(a, 2.0**19)
        b = np.minimum(b, 2.0**19)
        y = float(np.sum(a * b))
        exact = sum((F(x) * F(z) for x, z in zip(a.tolist(), b.tolist(), strict=True)), F(0))
        assert F(mf.up_bound(y)) >= exact


@pytest.mark.parametrize("seed", range(6), ids=lambda s: f"seed{s}")
def test_ball_product_encloses_exact_products(seed):
    rng = np.random.default_rng(seed)
    N = 4
    ctx = mf.Ctx(np.full((3, N), 0.01))
    Am, Bm = _adversarial(rng, (3, 3, N)), _adversarial(rng, (3, 3, N))
    Ar, Br = np.abs(_adversarial(rng, (3, 3, N))) * 1e-3, np.abs(_adversarial(rng, (3, 3, N))) * 1e-3
    A, B = mf._Ball(Am, Ar, ctx), mf._Ball(Bm, Br, ctx)
    C = A @ B
    D = A + B
    for n in range(N):
        if not ctx.ok[n]:
            continue
        for _ in range(3):
            a = _point_in(Am[:, :, n], Ar[:, :, n], rng)
            b = _point_in(Bm[:, :, n], Br[:, :, n], rng)
            ex = _mm_exact(a, b)
            for i in range(3):
                for j in range(3):
                    assert abs(ex[i, j] - F(C.m[i, j, n])) <= F(C.r[i, j, n])
                    assert abs(a[i, j] + b[i, j] - F(D.m[i, j, n])) <= F(D.r[i, j, n])


def _random_form(rng: np.random.Generator, ctx: mf.Ctx, shape: tuple[int, int], scale: float = 1.0) -> mf.BForm:
    m = _adversarial(rng, shape + (10, ctx.N)) * scale
    m[:, :, 4:] *= 0.1
    rr = np.abs(_adversarial(rng, shape + (ctx.N,))) * 1e-4 * scale
    return mf.BForm(m, rr, ctx)


def _form_at(X: mf.BForm, n: int, dq: list[F]) -> np.ndarray:
    """The exact polynomial part of box ``n``'s form at ``dq``."""
    mono = [F(1), dq[0], dq[1], dq[2]] + [dq[k] * dq[m] for k, m in PAIRS]
    r, c = X.shape
    return np.array([[sum((F(X.m[i, j, t, n]) * mono[t] for t in range(10)), F(0)) for j in range(c)]
                     for i in range(r)], dtype=object)


def _members(X: mf.BForm, n: int, dq: list[F], rng: np.random.Generator) -> np.ndarray:
    """An exact value the form allows at ``dq``: its polynomial plus a remainder inside ``rr``."""
    t = rng.choice([-1, 1, 0], size=X.shape)
    return _form_at(X, n, dq) + np.vectorize(F, otypes=[object])(t) * _frac(X.rr[:, :, n])


def _assert_holds(Z: mf.BForm, n: int, dq: list[F], exact: np.ndarray) -> None:
    poly = _form_at(Z, n, dq)
    for i in range(Z.shape[0]):
        for j in range(Z.shape[1]):
            assert abs(exact[i, j] - poly[i, j]) <= F(Z.rr[i, j, n]), (i, j)


def _dq_points(h: np.ndarray, n: int, rng: np.random.Generator) -> list[list[F]]:
    pts = [[F(float(h[k, n])) * s[k] for k in range(3)] for s in np.ndindex(3, 3, 3)]
    pts = [[p[k] - F(float(h[k, n])) for k in range(3)] for p in pts]  # −h, 0, +h on each axis
    pts += [[F(float(v)) for v in rng.uniform(-1, 1, 3) * h[:, n]] for _ in range(4)]
    return pts


@pytest.mark.parametrize("seed", range(4), ids=lambda s: f"seed{s}")
def test_form_operations_hold_exactly_at_points(seed):
    """Sum, difference, scaling, constant and form products, entrywise products: the exact
    result of the operands' members lies in the result form at every point of the box."""
    rng = np.random.default_rng(10 + seed)
    N = 2
    h = rng.uniform(0.001, 0.05, (3, N))
    ctx = mf.Ctx(h)
    X, Y = _random_form(rng, ctx, (3, 3)), _random_form(rng, ctx, (3, 3))
    s = _random_form(rng, ctx, (1, 1))
    A = _adversarial(rng, (3, 3))
    ops = {
        "add": (X + Y, lambda x, y, sv: x + y),
        "sub": (X - Y, lambda x, y, sv: x - y),
        "scale": (X.scale(0.3), lambda x, y, sv: x * F(0.3)),
        "const": (A @ X, lambda x, y, sv: _mm_exact(_frac(A), x)),
        "rconst": (X @ A, lambda x, y, sv: _mm_exact(x, _frac(A))),
        "matmul": (X @ Y, lambda x, y, sv: _mm_exact(x, y)),
        "times": (s.times(X), lambda x, y, sv: sv[0, 0] * x),
        "cminus": (1.0 - X, lambda x, y, sv: np.eye(3, dtype=int).astype(object) * F(1) - x),
    }
    for n in range(N):
        if not ctx.ok[n]:
            continue
        for dq in _dq_points(h, n, rng)[::5]:
            x, y, sv = _members(X, n, dq, rng), _members(Y, n, dq, rng), _members(s, n, dq, rng)
            for name, (Z, f) in ops.items():
                assert ctx.ok[n], name
                _assert_holds(Z, n, dq, f(x, y, sv))


def _inv_exact(A: np.ndarray) -> np.ndarray:
    a, b, c, d, e, f_, g, h, i = A.reshape(-1)
    det = a * (e * i - f_ * h) - b * (d * i - f_ * g) + c * (d * h - e * g)
    adj = np.array([[e * i - f_ * h, c * h - b * i, b * f_ - c * e],
                    [f_ * g - d * i, a * i - c * g, c * d - a * f_],
                    [d * h - e * g, b * g - a * h, a * e - b * d]], dtype=object)
    return adj / det


@pytest.mark.parametrize("seed", range(4), ids=lambda s: f"seed{s}")
def test_inverse_form_holds_exactly_at_points(seed):
    rng = np.random.default_rng(20 + seed)
    N = 3
    h = rng.uniform(0.001, 0.03, (3, N))
    ctx = mf.Ctx(h)
    scale = rng.choice([1.0, 1e-8, 1e8, 1e-11], size=N)  # any magnitude up to BIG, well conditioned
    m = rng.standard_normal((3, 3, 10, N)) * 0.3
    m[:, :, 0] = np.eye(3)[:, :, None] + 0.2 * m[:, :, 0]
    m *= scale
    rr = np.full((3, 3, N), 1e-5) * scale
    X = mf.BForm(m, rr, ctx)
    Z = X.inv()
    for n in range(N):
        assert ctx.ok[n]
        for dq in _dq_points(h, n, rng)[::4]:
            _assert_holds(Z, n, dq, _inv_exact(_members(X, n, dq, rng)))


def _ur5_batch(seed: int, N: int):  # noqa: ANN202 - N random UR5 joint boxes of half-width 2-8 mrad, evaluated
    robot = ur5()
    ev = ChainEvaluator(chain_from_pinocchio(robot.model, robot.frame_id))
    rng = np.random.default_rng(seed)
    qc = robot.reference_q[:, None] + rng.uniform(-0.3, 0.3, (3, N))
    hw = rng.uniform(0.002, 0.008, (3, N))
    lo, hi = qc - hw, qc + hw
    h = mf.half_widths(lo, hi, qc)
    return robot, ev, qc, h, mf.BatchEnclosures(mf.forms_batch(ev, qc, h), qc, h), lo, hi


def test_values_beyond_big_are_refused_not_bounded():
    ctx = mf.Ctx(np.full((3, 2), 0.01))
    m = np.zeros((3, 3, 10, 2))
    m[:, :, 0, 0] = np.eye(3)
    m[:, :, 0, 1] = np.eye(3) * 2.0**-600  # its inverse exceeds BIG
    Z = mf.BForm(m, np.zeros((3, 3, 2)), ctx).inv()
    assert ctx.ok.tolist() == [True, False]
    assert np.all(Z.m[:, :, 0, 0] == np.eye(3))


def test_sin_cos_forms_hold_at_points():
    rng = np.random.default_rng(3)
    N = 5
    qc = np.array([rng.uniform(-3.2, 3.2, N), np.zeros(N) + 1e-300, np.full(N, 1e5)])
    h = rng.uniform(0.001, 0.2, (3, N))
    ctx = mf.Ctx(h)
    q = mf.BForm.variables(qc, ctx)
    for k in range(3):
        s, c = q[k].sin_cos()
        for n in range(N):
            for dq in _dq_points(h, n, rng)[::3]:
                x = arb(float(qc[k, n])) + arb(dq[k].numerator) / dq[k].denominator
                sx, cx = x.sin_cos()
                for form, val in ((s, sx), (c, cx)):
                    poly = float(_form_at(form, n, dq)[0, 0])
                    # the exact polynomial, rounded once, ± one ulp, must meet [val ± rr]
                    ball = arb(poly, abs(poly) * 2.0**-51 + float(form.rr[0, 0, n]))
                    assert ball.overlaps(val) and (ball - val).contains(0)


# --------------------------------------------------------------------------- the chain
@pytest.fixture(scope="module", params=["ur5", "panda", "puma560"])
def arm(request):  # noqa: ANN001, ANN201
    robot = {"ur5": ur5, "panda": panda, "puma560": puma560}[request.param]()
    return robot, ChainEvaluator(chain_from_pinocchio(robot.model, robot.frame_id))


def _boxes(robot, n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # noqa: ANN001
    rng = np.random.default_rng(seed)
    qc = robot.reference_q[:, None] + rng.uniform(-0.6, 0.6, (3, n))
    hw = rng.uniform(0.002, 0.04, (3, n))
    lo, hi = qc - hw, qc + hw
    c = 0.5 * (lo + hi)
    return lo, hi, c, mf.half_widths(lo, hi, c)


def _reference(ev: ChainEvaluator, lo: np.ndarray, hi: np.ndarray, qc: np.ndarray) -> dict:
    Q = [hull(float(lo[i]), float(hi[i])) for i in range(3)]
    kin = ev.evaluate(QMat.variables([arb(float(v)) for v in qc], Q))
    _Jinv, B, D = proof._operational(kin.J, kin.M, kin.dJ, kin.dM)
    return {"J": kin.J.enclosure(), "B": B.enclosure(), "D": [d.enclosure() for d in D]}


def _mats(e: dict) -> list[tuple[str, object]]:
    return [("J", e["J"]), ("B", e["B"])] + [(f"D{i}", e["D"][i]) for i in range(3)]


def test_batched_chain_encloses_pinocchio_values_at_points(arm):
    robot, ev = arm
    lo, hi, qc, h = _boxes(robot, 5, 1)
    be = mf.BatchEnclosures(mf.forms_batch(ev, qc, h), qc, h)
    rng = np.random.default_rng(2)
    assert be.good.sum() >= 3
    for n in range(qc.shape[1]):
        if not be.good[n]:  # (the proof evaluates such a box in arb)
            continue
        e = be.enclosure(n)
        pts = [lo[:, n] + (hi[:, n] - lo[:, n]) * np.array(c) for c in np.ndindex(2, 2, 2)]
        pts += [lo[:, n] + (hi[:, n] - lo[:, n]) * rng.random(3) for _ in range(4)]
        for q in pts:
            J, _Ji, B, dB, _ = robot._point_data(q)
            ref = {"J": J, "B": B, "D0": dB[0], "D1": dB[1], "D2": dB[2]}
            x = robot.fk(q)
            for i in range(3):
                assert be.position(n)[i].overlaps(arb(float(x[i]), SAMPLE_RTOL))
            for name, E in _mats(e):
                scale = max(1.0, float(np.abs(ref[name]).max()))
                for a in range(3):
                    for b in range(3):
                        assert E[a, b].overlaps(arb(float(ref[name][a, b]), SAMPLE_RTOL * scale)), (name, a, b)


def test_batched_chain_meets_the_arb_reference(arm):
    """Overlap, the reference's midpoints inside, and (where the inverse of J is well inside
    its condition, ‖E‖ < 1/2) width within WIDTH_RTOL of it: near ‖E‖ = 1 the batched
    inverse's remainder bound e²/(1 − e) grows, and the search splits such boxes anyway."""
    robot, ev = arm
    lo, hi, qc, h = _boxes(robot, 4, 3)
    be = mf.BatchEnclosures(mf.forms_batch(ev, qc, h), qc, h)
    compared = 0
    for n in range(qc.shape[1]):
        if not be.good[n]:
            continue
        tight = be.ctx.inv_e[n] < 0.5
        compared += tight
        got = dict(_mats(be.enclosure(n)))
        ref = dict(_mats(_reference(ev, lo[:, n], hi[:, n], qc[:, n])))
        for name in got:
            A, R = got[name], ref[name]
            for a in range(3):
                for b in range(3):
                    assert A[a, b].overlaps(R[a, b]), name
                    assert A[a, b].contains(R[a, b].mid()), name
                    ra, rb = float(A[a, b].rad()), float(R[a, b].rad())
                    assert not tight or ra <= rb * (1 + WIDTH_RTOL) + 1e-12, (name, a, b, ra, rb)
    assert compared >= 2


def test_vectorised_enclosures_are_the_scalar_ones(arm):
    """A box in a batch gets exactly the enclosures it gets evaluated alone (batch of one)."""
    robot, ev = arm
    lo, hi, qc, h = _boxes(robot, 6, 4)
    batch = mf.BatchEnclosures(mf.forms_batch(ev, qc, h), qc, h)
    for n in range(qc.shape[1]):
        one = mf.BatchEnclosures(mf.forms_batch(ev, qc[:, n:n + 1], h[:, n:n + 1]), qc[:, n:n + 1], h[:, n:n + 1])
        A, B = dict(_mats(batch.enclosure(n))), dict(_mats(one.enclosure(0)))
        for name in A:
            for a in range(3):
                for b in range(3):
                    assert A[name][a, b] == B[name][a, b] or (
                        A[name][a, b].mid() == B[name][a, b].mid() and A[name][a, b].rad() == B[name][a, b].rad()
                    ), name


def test_pencil_forms_convert_to_arb_forms_holding_points():
    robot = ur5()
    ev = ChainEvaluator(chain_from_pinocchio(robot.model, robot.frame_id))
    lo, hi, qc, h = _boxes(robot, 2, 5)
    be = mf.BatchEnclosures(mf.forms_batch(ev, qc, h), qc, h)
    for n in range(2):
        Jf, Mf = qmat_of_batch(be, "J", n), qmat_of_batch(be, "M", n)
        JE, ME = Jf.enclosure(), Mf.enclosure()
        for c in np.ndindex(2, 2, 2):
            q = lo[:, n] + (hi[:, n] - lo[:, n]) * np.array(c)
            J, M = robot.jacobian(q), robot.mass_matrix(q)
            for a in range(3):
                for b in range(3):
                    assert JE[a, b].overlaps(arb(float(J[a, b]), SAMPLE_RTOL))
                    assert ME[a, b].overlaps(arb(float(M[a, b]), SAMPLE_RTOL * max(1.0, float(np.abs(M).max()))))


# --------------------------------------------------------------------------- the proof
def test_batched_engine_brackets_samples_and_matches_the_reference():
    robot = ur5()
    c = np.array([0.4, 0.0, 0.15])
    ws = Workspace(tuple(c - 0.01), tuple(c + 0.01), 0.05, "left_up")
    sampled = compute_bounds(robot, ws, samples=64, show_progress=False)
    res = {e: proof.proven_bounds(robot, ws, tol=0.05, sampled=sampled, time_limit=120, engine=e)
           for e in ("batched", "arb")}
    for p in res.values():
        assert p.within_tol
        assert p.lambda_min <= sampled.lambda_min * (1 + SAMPLE_RTOL)
        assert p.lambda_max >= sampled.lambda_max * (1 - SAMPLE_RTOL)
        assert p.phi >= sampled.phi * (1 - SAMPLE_RTOL)
        assert 0.0 < p.sigma_min_J <= sampled.sigma_min_J * (1 + SAMPLE_RTOL)
    a, b = res["batched"], res["arb"]
    for q in ("lambda_min", "lambda_max", "phi"):
        assert abs(getattr(a, q) - getattr(b, q)) <= 0.05 * abs(getattr(b, q)), q


def test_engine_is_validated_and_the_point_model_ignores_it():
    from lyapforce.errors import SpecError
    from lyapforce.plant.robots import PointRobot

    ws = Workspace((0.3, -0.1, 0.1), (0.5, 0.1, 0.2), 0.05, "single")
    with pytest.raises(SpecError, match="engine"):
        proof.proven_bounds(PointRobot(), ws, engine="fast")
    p = proof.proven_bounds(PointRobot(), dataclasses.replace(ws), engine="batched", time_limit=30)
    assert p.lambda_min > 0


# --------------------------------------------------------------------------- batched eigenvalue and Φ bounds
def _sym(rng: np.random.Generator, M: int, scale: float) -> np.ndarray:
    A = rng.standard_normal((3, 3, M)) * scale
    return 0.5 * (A + A.transpose(1, 0, 2))


@pytest.mark.parametrize("scale", [1.0, 1e-7, 1e6], ids=["unit", "tiny", "huge"])
def test_batched_mean_value_eigenvalue_bounds_hold_for_members(scale):
    """Every symmetric member ``C' + Σ G_n' s_n`` of the mean-value set has its eigenvalues in [lo, hi]."""
    rng = np.random.default_rng(5)
    M = 40
    Cm = _sym(rng, M, scale) + np.eye(3)[:, :, None] * 5 * scale
    Cr = np.abs(_sym(rng, M, scale)) * 1e-3
    Gs = [(_sym(rng, M, scale), np.abs(_sym(rng, M, scale)) * 1e-3) for _ in range(3)]
    steps = [(0.0, 0.02), (0.001, 0.01), (0.0, 0.03)]
    # a box holding the whole mean-value set (so the intersection cuts nothing wrongly)
    Bm = Cm.copy()
    Br = Cr + sum((np.abs(g) + gr) * (abs(sm) + sr) for (g, gr), (sm, sr) in zip(Gs, steps, strict=True)) * 1.01
    Bm = Bm + sum(g * sm for (g, _), (sm, _) in zip(Gs, steps, strict=True))
    lo, hi = mf.eig_bounds_mv_many((Bm, Br), (Cm, Cr), Gs, steps)
    assert np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))
    for _ in range(30):
        t = rng.uniform(-1, 1, (3, 3, M))
        t = 0.5 * (t + t.transpose(1, 0, 2))
        A = Cm + t * Cr
        for (g, gr), (sm, sr) in zip(Gs, steps, strict=True):
            u = rng.uniform(-1, 1, (3, 3, M))
            u = 0.5 * (u + u.transpose(1, 0, 2))
            A = A + (g + u * gr) * (sm + rng.uniform(-1, 1, M) * sr)
        w = np.linalg.eigvalsh(np.moveaxis(A, -1, 0))
        slack = 1e-12 * scale * 10
        assert np.all(w[:, 0] >= lo - slack) and np.all(w[:, -1] <= hi + slack)
    # tight to first order: the width of [lo, hi] beyond the centre's spread is of the size of the radii
    wc = np.linalg.eigvalsh(np.moveaxis(Cm, -1, 0))
    assert np.all(wc[:, 0] - lo <= 0.2 * scale * 10) and np.all(hi - wc[:, -1] <= 0.2 * scale * 10)


def test_batched_phi_covering_bounds_pinocchio_phi_and_matches_the_arb_covering():
    from lyapforce.plant.bounds import phi_unit
    from lyapforce.plant.intervals import _phi_frobenius, _phi_ub

    N = 4
    robot, ev, qc, h, be, lo, hi = _ur5_batch(seed=8, N=N)
    for n in range(N):
        e = be.enclosure(n)
        D, mv = e["D"], e["D_mv"]
        Dm = np.array([[[float(D[i][a, b].mid()) for b in range(3)] for a in range(3)] for i in range(3)])
        guide = float(phi_unit(Dm)[0][0])
        pts = [lo[:, n] + (hi[:, n] - lo[:, n]) * np.array(c) for c in np.ndindex(2, 2, 2)]
        sampled = max(float(phi_unit(robot._point_data(q)[3])[0][0]) for q in pts)
        for tgt in (1.02 * guide, 1.05 * guide):
            fast = _phi_ub(D, tgt, guide, mv, batched=True)
            ref = _phi_ub(D, tgt, guide, mv)
            assert fast >= sampled * (1 - SAMPLE_RTOL) and ref >= sampled * (1 - SAMPLE_RTOL)
            assert fast <= _phi_frobenius(D)
            assert fast <= ref * 1.05  # as tight as the arb covering, within a few per cent


@pytest.mark.parametrize("n", [3, 6])
@pytest.mark.parametrize("scale", [1.0, 1e-7, 1e6], ids=["unit", "tiny", "huge"])
def test_batched_weyl_bounds_hold_for_symmetric_members(scale, n):
    """n × n (3 for the 3-joint proof, 6 for the 6-DOF covering): every symmetric member's
    eigenvalues in [lo, hi] (slack 1e-11 relative to the scale), and the bounds within the
    radius's Frobenius norm of the midpoint's eigenvalues."""
    rng = np.random.default_rng(6 + n)
    M = 40
    Am = rng.standard_normal((n, n, M)) * scale  # not symmetric: the members are the symmetric ones
    Ar = np.abs(rng.standard_normal((n, n, M))) * scale * 0.05 + np.abs(Am - Am.transpose(1, 0, 2))
    lo, hi = mf.weyl_bounds_many(Am, Ar)
    S = 0.5 * (Am + Am.transpose(1, 0, 2))
    for _ in range(30):
        t = rng.uniform(-1, 1, (n, n, M))
        t = 0.5 * (t + t.transpose(1, 0, 2))
        A = S + t * np.minimum(Ar, Ar.transpose(1, 0, 2)) * 0.999
        w = np.linalg.eigvalsh(np.moveaxis(A, -1, 0))
        assert np.all(w[:, 0] >= lo - 1e-12 * scale * 10) and np.all(w[:, -1] <= hi + 1e-12 * scale * 10)
    ws = np.linalg.eigvalsh(np.moveaxis(S, -1, 0))
    R = np.minimum(Ar, Ar.transpose(1, 0, 2)) + np.abs(Am - S)
    fro = np.sqrt(np.sum(R * R, axis=(0, 1)))
    assert np.all(ws[:, 0] - lo <= 1.001 * fro + 1e-9 * scale) and np.all(hi - ws[:, -1] <= 1.001 * fro + 1e-9 * scale)


def test_batched_pencil_test_proves_only_true_bounds():
    """Whatever the batched pencil test proves (``λ_min(B) > μ``, ``λ_max(B) < μ``) holds at
    points of the box, and the sharpened bounds bracket the eigenvalues of B there."""
    robot = ur5()
    ev = ChainEvaluator(chain_from_pinocchio(robot.model, robot.frame_id))
    lo, hi, qc, h = _boxes(robot, 6, 7)
    be = mf.BatchEnclosures(mf.forms_batch(ev, qc, h), qc, h)
    N = qc.shape[1]
    lam_lo, lam_hi = be.lambda_bounds()
    samples = []
    for n in range(N):
        pts = [lo[:, n] + (hi[:, n] - lo[:, n]) * np.array(c) for c in np.ndindex(2, 2, 2)]
        w = np.array([np.linalg.eigvalsh(robot._point_data(q)[2]) for q in pts])
        samples.append((w[:, 0].min(), w[:, -1].max()))
        assert lam_lo[n] <= w[:, 0].min() * (1 + SAMPLE_RTOL) and lam_hi[n] >= w[:, -1].max() * (1 - SAMPLE_RTOL)
    smin = np.array([a for a, _ in samples])
    smax = np.array([b for _, b in samples])
    JtJ = be.out["J"].T() @ be.out["J"]
    for frac in (0.5, 0.9, 0.99, 1.0, 1.01, 1.1):
        idx = np.arange(N)
        pos_lo = mf.pencil_positive_many(be.out["M"], JtJ, idx, smin * frac, np.ones(N))
        pos_hi = mf.pencil_positive_many(be.out["M"], JtJ, idx, smax / frac, -np.ones(N))
        assert not np.any(pos_lo & (smin * frac >= smin)), frac  # never proves λ_min > μ ≥ a sampled λ
        assert not np.any(pos_hi & (smax / frac <= smax)), frac
    assert np.all(mf.pencil_positive_many(be.out["M"], JtJ, np.arange(N), smin * 0.5, np.ones(N)))
    targets = (float(smin.min()) * 0.95, float(smax.max()) * 1.05)
    a, b = be.sharpen_pencil(list(range(N)), lam_lo, lam_hi, targets)
    assert np.all(a >= lam_lo) and np.all(b <= lam_hi)
    assert np.all(a <= smin * (1 + SAMPLE_RTOL)) and np.all(b >= smax * (1 - SAMPLE_RTOL))


def test_batched_sigma_min_bound_holds_at_points_and_meets_the_arb_one():
    from lyapforce.plant.intervals import _sigma_min_lb_mv

    robot = ur5()
    ev = ChainEvaluator(chain_from_pinocchio(robot.model, robot.frame_id))
    lo, hi, qc, h = _boxes(robot, 6, 11)
    be = mf.BatchEnclosures(mf.forms_batch(ev, qc, h), qc, h)
    sg = be.sigma_bounds()
    rng = np.random.default_rng(12)
    for n in range(qc.shape[1]):
        if not be.good[n]:
            continue
        pts = [lo[:, n] + (hi[:, n] - lo[:, n]) * np.array(c) for c in np.ndindex(2, 2, 2)]
        pts += [lo[:, n] + (hi[:, n] - lo[:, n]) * rng.random(3) for _ in range(8)]
        smin = min(np.linalg.svd(robot.jacobian(q), compute_uv=False)[-1] for q in pts)
        assert sg[n] <= smin * (1 + SAMPLE_RTOL)
        e = be.enclosure(n)
        ref = _sigma_min_lb_mv(e["J"], *e["J_mv"])
        assert abs(sg[n] - ref) <= 1e-6 * max(1.0, abs(ref))


@pytest.mark.parametrize("scale", [1.0, 1e-6, 1e5], ids=["unit", "tiny", "huge"])
def test_batched_sigma_min_bound_holds_for_members(scale):
    rng = np.random.default_rng(13)
    M = 30
    Cm = (np.eye(3)[:, :, None] + 0.3 * rng.standard_normal((3, 3, M))) * scale
    Cr = np.abs(rng.standard_normal((3, 3, M))) * 1e-3 * scale
    Gs = [(rng.standard_normal((3, 3, M)) * 0.1 * scale, np.zeros((3, 3, M))) for _ in range(3)]
    steps = [(0.0, 0.05)] * 3
    Bm = Cm
    Br = Cr + sum(np.abs(g) * 0.05 for g, _ in Gs) * 1.01
    sg = mf.sigma_min_lb_many((Bm, Br), (Cm, Cr), Gs, steps)
    for _ in range(20):
        A = Cm + rng.uniform(-1, 1, (3, 3, M)) * Cr
        for g, _ in Gs:
            A = A + g * rng.uniform(-0.05, 0.05, M)
        s = np.linalg.svd(np.moveaxis(A, -1, 0), compute_uv=False)[:, -1]
        assert np.all(s >= sg - 1e-12 * scale)


def test_batched_frobenius_phi_bound_meets_the_arb_one_and_bounds_points():
    from lyapforce.plant.bounds import phi_unit
    from lyapforce.plant.intervals import _phi_frobenius

    robot = ur5()
    ev = ChainEvaluator(chain_from_pinocchio(robot.model, robot.frame_id))
    lo, hi, qc, h = _boxes(robot, 5, 14)
    be = mf.BatchEnclosures(mf.forms_batch(ev, qc, h), qc, h)
    ph = be.phi_frobenius()
    for n in range(qc.shape[1]):
        if not be.good[n]:
            continue
        ref = _phi_frobenius(be.enclosure(n)["D"])
        assert ref * (1 - 1e-6) <= ph[n] <= ref * (1 + 1e-9)  # (arb proves its eigenvalue with a 2^-40 slack)
        for c in np.ndindex(2, 2, 2):
            q = lo[:, n] + (hi[:, n] - lo[:, n]) * np.array(c)
            assert float(phi_unit(robot._point_data(q)[3])[0][0]) <= ph[n] * (1 + SAMPLE_RTOL)


def test_covering_of_many_boxes_bounds_each_as_its_own_covering_does():
    """The covering run for a batch's boxes together gives each box a valid bound (above φ at
    its corners), as tight as the covering of that box alone."""
    from lyapforce.plant.bounds import phi_unit
    from lyapforce.plant.intervals import _PHI_CELLS

    N = 5
    robot, ev, qc, h, be, lo, hi = _ur5_batch(seed=15, N=N)
    ns = [n for n in range(N) if be.good[n]]
    guides = []
    for n in ns:
        Dm = np.array([e[0][..., n] for e, _ in be.Dparts])
        guides.append(float(phi_unit(Dm)[0][0]))
    targets = np.array(guides) * 1.05
    many = be.phi_cover(ns, targets, _PHI_CELLS)
    for k, n in enumerate(ns):
        alone = mf.phi_covering(*be.phi_arrays(n)[:3], be.phi_arrays(n)[3], float(targets[k]), _PHI_CELLS)
        assert many[k] <= alone * (1 + 1e-6)
        for c in np.ndindex(2, 2, 2):
            q = lo[:, n] + (hi[:, n] - lo[:, n]) * np.array(c)
            assert float(phi_unit(robot._point_data(q)[3])[0][0]) <= many[k] * (1 + SAMPLE_RTOL)


def test_each_branch_gets_its_own_sampled_estimate_from_the_worst_case_one():
    """The branch proofs of ``branch="worst"`` take their sampled estimates from the worst case's
    (not sampled again): the same values compute_bounds gives on each branch alone."""
    robot = ur5()
    c = np.array([0.4, 0.0, 0.15])
    ws = Workspace(tuple(c - 0.03), tuple(c + 0.03), 0.05, "worst")
    floor, _unreachable, est = proof._worst_attained(robot, ws, ws.e_max)
    assert floor is not None and est is not None and est.branches
    for bb in est.branches:
        got = proof._branch_estimate(est, bb.name)
        alone = compute_bounds(robot, dataclasses.replace(ws, branch=bb.name), show_progress=False)
        for f in ("lambda_min", "lambda_max", "phi", "sigma_min_J", "lambda_min_at", "lambda_max_at", "phi_at"):
            assert getattr(got, f) == getattr(alone, f), (bb.name, f)
        assert got.workspace.branch == bb.name


# --------------------------------------------------------------------------- the covering of S^{m-1}
def _phi_true(D: np.ndarray, rng: np.random.Generator, starts: int = 40) -> float:
    """φ of a thin tensor (m, n, n) by projected ascent from many random starts (an
    evaluation independent of the covering and of :func:`phi_unit`'s sweep)."""
    m = D.shape[0]
    best = 0.0
    for _ in range(starts):
        e = rng.standard_normal(m)
        e /= np.linalg.norm(e)
        for _ in range(200):  # e ← w(v)/‖w(v)‖, v the top eigenvector in |λ|: never decreases φ
            A = np.einsum("i,iab->ab", e, D)
            w, V = np.linalg.eigh(A)
            v = V[:, np.argmax(np.abs(w))]
            g = np.einsum("a,iab,b->i", v, D, v)
            e = g / np.linalg.norm(g)
        best = max(best, float(np.max(np.abs(np.linalg.eigvalsh(np.einsum("i,iab->ab", e, D))))))
    return best


def _sym_tensor(rng: np.random.Generator, m: int, n: int) -> np.ndarray:
    D = rng.standard_normal((m, n, n))
    return 0.5 * (D + D.transpose(0, 2, 1))


@pytest.mark.parametrize("m", [3, 6])
def test_covering_in_m_dimensions_bounds_phi_and_reaches_the_target(m):
    """Thin tensors: the bound is ≥ φ (independent ascent, 1e-9 relative slack for that
    evaluation's rounding) and, with a target 5 % above φ, it reaches the target — below the
    Frobenius bound, which alone stays above φ by more than the target allows."""
    rng = np.random.default_rng(40 + m)
    B = 5
    Ds = [_sym_tensor(rng, m, m) for _ in range(B)]
    phis = np.array([_phi_true(D, rng) for D in Ds])
    Dm = np.stack(Ds, axis=-1)
    got = mf.phi_covering_nd(Dm, np.zeros_like(Dm), 1.05 * phis, 20000)
    assert np.all(got >= phis * (1 - 1e-9))
    assert np.all(got <= 1.05 * phis)
    fro = np.array([np.linalg.norm(D.reshape(m, -1).T, 2) for D in Ds])
    assert np.all(fro >= phis * (1 - 1e-9))
    if m == 6:
        assert np.any(fro > 1.05 * phis)  # where the covering is needed at all


def test_covering_of_balls_bounds_every_member():
    """Ball tensors (6, 6, 6): the bound is ≥ φ of random symmetric members of the balls,
    whatever the target (a stopped covering is still a bound)."""
    rng = np.random.default_rng(9)
    B = 3
    Dm = np.stack([_sym_tensor(rng, 6, 6) for _ in range(B)], axis=-1)
    Dr = 0.02 * np.abs(np.stack([_sym_tensor(rng, 6, 6) for _ in range(B)], axis=-1))
    Dr = np.maximum(Dr, Dr.transpose(0, 2, 1, 3))
    for tgt_scale, cells in ((1.1, 20000), (0.5, 200)):
        phis_mid = np.array([_phi_true(Dm[..., k], rng, 10) for k in range(B)])
        got = mf.phi_covering_nd(Dm, Dr, tgt_scale * phis_mid, cells)
        for k in range(B):
            for _ in range(5):
                t = rng.uniform(-1, 1, (6, 6, 6))
                t = 0.5 * (t + t.transpose(0, 2, 1))
                member = Dm[..., k] + t * Dr[..., k]
                assert _phi_true(member, rng, 6) <= got[k] * (1 + 1e-9)


def test_covering_of_a_6dof_box_beats_the_frobenius_bound_and_holds_at_points():
    """On a UR5 joint box of half-width 0.1 mrad (the whole arm, tool pointing down), the
    covering bound of φ over the box's ∂B/∂x enclosure is ≥ φ at random configurations of the
    box and below the Frobenius bound of the same enclosure (which exceeds φ there by ~35 %)."""
    from lyapforce.plant.intervals import _phi_frobenius
    from lyapforce.plant.operational import ur5_arm6
    from lyapforce.plant.proof6 import PoseEvaluator
    from lyapforce.spec import OperationalCoordinates

    arm = ur5_arm6().with_coordinates(OperationalCoordinates(reference_orientation=(np.pi, 0.0, 0.0), length_scale=0.1))
    q = arm.ik(np.array([0.4, 0.0, 0.15, 0.0, 0.0, 0.0]), branch="left_up_noflip")
    h = 1e-4
    enc = PoseEvaluator(arm).enclose(q - h, q + h)
    rng = np.random.default_rng(3)
    pts = [_phi_true(arm.dB_dx(q + rng.uniform(-h, h, 6)), rng, 8) for _ in range(6)]
    guide = max(pts)
    balls = proof._phi_cover_nd(list(enc.D), 1.15 * guide, guide, None)
    assert balls is not None
    Dm, Dr = balls

    def cover(Dms, Drs, targets):  # noqa: ANN001, ANN202
        return mf.phi_covering_nd(np.stack(Dms, axis=-1), np.stack(Drs, axis=-1), np.array(targets),
                                  proof.PHI_CELLS_ND)

    got = float(cover([Dm], [Dr], [1.15 * guide])[0])
    fro = _phi_frobenius(list(enc.D))
    assert guide <= got <= 1.15 * guide < fro
    # the proof covers a batch's boxes in one call: each box's bound is the one its own call
    # gives (here beside a box with twice the radii and a lower target), bit for bit
    alone = float(cover([Dm], [2 * Dr], [1.1 * guide])[0])
    both = cover([Dm, Dm], [Dr, 2 * Dr], [1.15 * guide, 1.1 * guide])
    assert both.tolist() == [got, alone]
    # a target the covering cannot reach from these balls: skipped (None), the box is split instead
    assert proof._phi_cover_nd(list(enc.D), 0.9 * guide, guide, None) is None


# --------------------------------------------------------------------------- forms in six variables
def _form_at_n(X: mf.BForm, n: int, dq: list[F]) -> np.ndarray:
    """The exact polynomial part of box ``n``'s form at ``dq`` (any number of variables)."""
    t = X.ctx.t
    mono = [F(1)] + list(dq) + [dq[k] * dq[m] for k, m in t.pairs]
    r, c = X.shape
    return np.array([[sum((F(X.m[i, j, q, n]) * mono[q] for q in range(t.ncoef)), F(0)) for j in range(c)]
                     for i in range(r)], dtype=object)


def _members_n(X: mf.BForm, n: int, dq: list[F], rng: np.random.Generator) -> np.ndarray:
    t = rng.choice([-1, 1, 0], size=X.shape)
    return _form_at_n(X, n, dq) + np.vectorize(F, otypes=[object])(t) * _frac(X.rr[:, :, n])


def _assert_holds_n(Z: mf.BForm, n: int, dq: list[F], exact: np.ndarray) -> None:
    poly = _form_at_n(Z, n, dq)
    for i in range(Z.shape[0]):
        for j in range(Z.shape[1]):
            assert abs(exact[i, j] - poly[i, j]) <= F(Z.rr[i, j, n]), (i, j)


def _inv_exact_n(A: np.ndarray) -> np.ndarray:
    """Exact inverse of a rational matrix (Gauss-Jordan in fractions)."""
    r = A.shape[0]
    M = [list(A[i]) + [F(int(i == j)) for j in range(r)] for i in range(r)]
    for c in range(r):
        p = next(i for i in range(c, r) if M[i][c] != 0)
        M[c], M[p] = M[p], M[c]
        piv = M[c][c]
        M[c] = [v / piv for v in M[c]]
        for i in range(r):
            if i != c and M[i][c] != 0:
                f = M[i][c]
                M[i] = [a - f * b for a, b in zip(M[i], M[c], strict=True)]
    return np.array([row[r:] for row in M], dtype=object)


def _dq_points_n(h: np.ndarray, n: int, rng: np.random.Generator, count: int) -> list[list[F]]:
    """Corners of the box (random ones), its centre and random points, exact."""
    nv = h.shape[0]
    pts = [[F(0)] * nv]
    for _ in range(count):
        s = rng.choice([-1, 1], size=nv)
        pts.append([F(float(h[k, n])) * int(s[k]) for k in range(nv)])
        pts.append([F(float(v)) for v in rng.uniform(-1, 1, nv) * h[:, n]])
    return pts


def test_form_layout_in_six_variables():
    """28 coefficients (1 + 6 + 21), the pairs in lexicographic order, 3-variable layout unchanged."""
    t6, t3 = mf._tables(6), mf._tables(3)
    assert t6.ncoef == 28 and len(t6.pairs) == 21 and t6.pairs[0] == (0, 0) and t6.pairs[-1] == (5, 5)
    assert t3.ncoef == 10 and t3.pairs == mf.PAIRS and t3.diag == [4, 7, 9] and t3.off == [5, 6, 8]
    # every product coefficient pair (i, j) of degree ≤ 2 appears once: 1·28 + 27·1 + 6·6
    assert len(t6.PI) == 28 + 27 + 36


@pytest.mark.parametrize("seed", range(2), ids=lambda s: f"seed{s}")
def test_forms_in_six_variables_hold_exactly_at_points(seed):
    """6 variables, 6×6 forms: sums, products (with constants, forms, entrywise), the inverse and
    sin/cos of a variable hold the exact result of the operands' members at corners, the centre
    and random points of each box (exact rational arithmetic; sin/cos against arb balls)."""
    rng = np.random.default_rng(60 + seed)
    N = 2
    h = rng.uniform(0.001, 0.03, (6, N))
    ctx = mf.Ctx(h)

    def form(shape: tuple[int, int], scale: float = 1.0) -> mf.BForm:
        m = rng.standard_normal(shape + (28, N)) * scale
        m[:, :, 7:] *= 0.1
        return mf.BForm(m, np.abs(rng.standard_normal(shape + (N,))) * 1e-5 * scale, ctx)

    X, Y, s = form((6, 6)), form((6, 6)), form((1, 1))
    A = rng.standard_normal((6, 6))
    W = form((6, 6), 0.1)
    W.m[:, :, 0] += np.eye(6)[:, :, None]  # well conditioned, for the inverse
    ops = {
        "add": (X + Y, lambda x, y, sv, w: x + y),
        "scale": (X.scale(0.3), lambda x, y, sv, w: x * F(0.3)),
        "const": (A @ X, lambda x, y, sv, w: _mm_exact(_frac(A), x)),
        "matmul": (X @ Y, lambda x, y, sv, w: _mm_exact(x, y)),
        "times": (s.times(X), lambda x, y, sv, w: sv[0, 0] * x),
        "inv": (W.inv(), lambda x, y, sv, w: _inv_exact_n(w)),
    }
    for n in range(N):
        assert ctx.ok[n]
        for dq in _dq_points_n(h, n, rng, 3):
            x, y, sv, w = (_members_n(Z, n, dq, rng) for Z in (X, Y, s, W))
            for name, (Z, f) in ops.items():
                assert ctx.ok[n], name
                _assert_holds_n(Z, n, dq, f(x, y, sv, w))
    qc = rng.uniform(-3.0, 3.0, (6, N))
    q = mf.BForm.variables(qc, ctx)
    for k in (0, 5):
        sf, cf = q[k].sin_cos()
        for n in range(N):
            for dq in _dq_points_n(h, n, rng, 2):
                xv = arb(float(qc[k, n])) + arb(dq[k].numerator) / dq[k].denominator
                sx, cx = xv.sin_cos()
                for fm, val in ((sf, sx), (cf, cx)):
                    poly = float(_form_at_n(fm, n, dq)[0, 0])
                    ball = arb(poly, abs(poly) * 2.0**-51 + float(fm.rr[0, 0, n]))
                    assert ball.overlaps(val) and (ball - val).contains(0)


def test_the_inverse_keeps_the_cancellations_of_z_times_the_linear_part():
    """``X(δ) = A(I + Σ δ_k N_k)`` with ``A`` of condition number 10³: ``Z L_k = N_k`` is small, but
    ``|Z||L_k| = |A⁻¹||A N_k|`` is not (its Neumann bound exceeds 1). The inverse's remainder is bounded with
    the products ``Z L_k`` taken with their signs, so the box is enclosed (with ``|Z||L_k|`` the
    Neumann bound ``e < 1`` failed), the result holds the exact inverse at corners and random
    points (exact rationals), and the remainder, relative to ``max |A⁻¹|``, is within a factor 4
    of the one for ``A = I`` (measured 2.6: it does not grow like κ)."""
    rng = np.random.default_rng(31)
    U, _ = np.linalg.qr(rng.standard_normal((6, 6)))
    V, _ = np.linalg.qr(rng.standard_normal((6, 6)))
    h = np.full((6, 1), 0.01)
    Nk = rng.uniform(-0.05, 0.05, (6, 6, 6))
    rel = []
    for A in (np.eye(6), U @ np.diag(np.geomspace(1.0, 1e-3, 6)) @ V.T):
        m = np.zeros((6, 6, 28, 1))
        m[:, :, 0, 0] = A
        for k in range(6):
            m[:, :, 1 + k, 0] = A @ Nk[k]
        ctx = mf.Ctx(h)
        X = mf.BForm(m, np.zeros((6, 6, 1)), ctx)
        Z = X.inv()
        assert ctx.ok[0]
        old_e = np.abs(np.linalg.inv(A)) @ sum(np.abs(A @ Nk[k]) * 0.01 for k in range(6))
        if A[0, 1] != 0.0:
            assert min(old_e.sum(axis=0).max(), old_e.sum(axis=1).max()) > 1.0  # without the signs: fails
        for dq in _dq_points_n(h, 0, rng, 2):
            _assert_holds_n(Z, 0, dq, _inv_exact_n(_members_n(X, 0, dq, rng)))
        rel.append(float(Z.rr[:, :, 0].max() / np.abs(np.linalg.inv(A)).max()))
    assert rel[1] <= 4.0 * rel[0], rel


def test_forms_in_six_variables_are_second_order():
    """The inverse of a 6×6 form with a linear part: its remainder shrinks as h³ (halving h
    divides it by about 8, at least by 6), so the linear and quadratic parts are exact."""
    rng = np.random.default_rng(7)
    base = rng.standard_normal((6, 6, 28)) * 0.2
    base[:, :, 0] += np.eye(6)
    base[:, :, 7:] = 0.0
    out = []
    for hh in (0.02, 0.01):
        ctx = mf.Ctx(np.full((6, 1), hh))
        Z = mf.BForm(base[..., None].copy(), np.zeros((6, 6, 1)), ctx).inv()
        out.append(float(Z.rr.max()))
    assert out[0] / out[1] >= 6.0, out


@pytest.mark.parametrize("matmul", [True, False], ids=["matmul", "times"])
def test_six_variable_product_coefficients_are_the_exact_sums_within_their_rounding_bound(matmul):
    """The 6-variable product coefficients (formed by parts, not by gathering the pairs) are the
    exact sums Σ_{(i,j)→q} X_i Y_j of the layout's pairs, each within G Σ |X_i||Y_j| (the bound
    the remainder folds in), entry by entry, in exact rational arithmetic."""
    rng = np.random.default_rng(11)
    t = mf._tables(6)
    N = 2
    X = rng.standard_normal((2, 3, t.ncoef, N)) if matmul else rng.standard_normal((1, 1, t.ncoef, N))
    Y = rng.standard_normal((3, 2, t.ncoef, N))
    got = mf._coefficients_by_parts(X, Y, matmul, t)
    inner = X.shape[1] if matmul else 1
    for a in range(got.shape[0]):
        for b in range(got.shape[1]):
            for n in range(N):
                exact = [F(0)] * t.ncoef
                mag = [F(0)] * t.ncoef
                for i, j, q in zip(t.PI.tolist(), t.PJ.tolist(), t.PQ.tolist(), strict=True):
                    for k in range(inner):
                        xa = X[a, k, i, n] if matmul else X[0, 0, i, n]
                        yb = Y[k, b, j, n] if matmul else Y[a, b, j, n]
                        exact[q] += F(xa) * F(yb)
                        mag[q] += abs(F(xa) * F(yb))
                for q in range(t.ncoef):
                    assert abs(F(got[a, b, q, n]) - exact[q]) <= F(mf.G) * mag[q], (a, b, q, n)


def test_the_stacked_norm_bound_of_phi_holds_for_members_and_beats_frobenius_on_the_arm():
    """φ ≤ ‖[D_1 … D_6]‖₂ (:func:`mrforms.phi_stack_many`): on 12 random symmetric ball tensors
    (6, 6, 6) the bound is ≥ φ of 5 random symmetric members of each ball (ascent from 8
    starts) and ≥ the exact √λ_max(Σ D_i D_iᵀ) of its midpoint; on the UR5's whole arm (tool
    pointing down, 8 poses of the 6-DOF benchmark box, thin balls) it lies between φ and the
    Frobenius bound of the same tensor, and within 20 % of φ (measured 8-16 %, Frobenius 28-48 %)."""
    from lyapforce.plant.operational import ur5_arm6
    from lyapforce.spec import OperationalCoordinates

    rng = np.random.default_rng(17)
    N = 12
    Dm = rng.standard_normal((6, 6, 6, N))
    Dm = 0.5 * (Dm + Dm.transpose(0, 2, 1, 3))
    Dr = rng.uniform(0.0, 0.05, (6, 6, 6, N))
    Dr = 0.5 * (Dr + Dr.transpose(0, 2, 1, 3))
    got = mf.phi_stack_many([(Dm[i], Dr[i]) for i in range(6)])
    for k in range(N):
        S = sum(Dm[i, :, :, k] @ Dm[i, :, :, k].T for i in range(6))
        assert np.sqrt(np.linalg.eigvalsh(S).max()) <= got[k]
        for _ in range(5):
            t = rng.uniform(-1, 1, (6, 6, 6))
            t = 0.5 * (t + t.transpose(0, 2, 1))
            assert _phi_true(Dm[..., k] + t * Dr[..., k], rng, 8) <= got[k] * (1 + 1e-12)
    arm = ur5_arm6().with_coordinates(OperationalCoordinates(reference_orientation=(np.pi, 0.0, 0.0), length_scale=0.1))
    for _ in range(8):
        x = np.array([0.4, 0.0, 0.15, 0.0, 0.0, 0.0]) + np.r_[rng.uniform(-0.025, 0.025, 3), rng.uniform(-0.005, 0.005, 3)]
        D = arm.dB_dx(arm.ik(x, branch="left_up_noflip"))
        balls = [(D[i][..., None], np.full((6, 6, 1), 1e-9)) for i in range(6)]
        stack = float(mf.phi_stack_many(balls)[0])
        fro = float(mf.phi_frobenius_many(balls)[0])
        phi = _phi_true(D, rng, 20)
        assert phi <= stack < fro
        assert stack <= 1.2 * phi
