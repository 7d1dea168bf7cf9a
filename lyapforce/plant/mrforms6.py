r"""Batched second-order forms of the 6-DOF operational quantities (issue 21, a step towards the proof).

The 6-DOF counterpart of :func:`lyapforce.plant.mrforms.forms_batch`: for a batch of joint
boxes of an all-revolute 6-joint chain, the second-order forms in six variables
(:class:`lyapforce.plant.mrforms.BForm`, 28 coefficients, every rounding error bounded) of

* the chain: ``p``, the tool's ``R``, the geometric Jacobian ``J = (J_v; J_ω)`` in base axes
  and its partials ``∂J/∂q_m``, ``B_Q`` and ``∂B_Q/∂q_m`` — the operations of
  :meth:`lyapforce.plant.intervals.ChainEvaluator._evaluate_forms` for n joints, with
  ``∂J_{ω,k}/∂q_m = z_m × z_k`` when joint ``m`` supports joint ``k`` (else 0);
* the coordinates of :mod:`lyapforce.plant.operational`: ``M = R R₀ᵀ``,
  ``s = vee(M − Mᵀ)/2``, ``φ = g(|s|²) s`` with ``g(t) = asin(√t)/√t``,
  ``J_l(φ)⁻¹ = I − ½[φ]_× + c(|φ|²)[φ]_×²`` (the series of :mod:`lyapforce.plant.so3series`),
  ``x = (p, L φ)``, ``J_x = (J_v; L J_l⁻¹ J_ω)`` and
  ``∂J_x/∂q_k = (∂J_v/∂q_k; L(∂J_l⁻¹/∂q_k J_ω + J_l⁻¹ ∂J_ω/∂q_k))`` with
  ``∂J_l⁻¹/∂q_k = −½[w_k]_× + 2c'(u)(φ·w_k)[φ]_×² + c(u)([w_k]_×[φ]_× + [φ]_×[w_k]_×)``,
  ``w_k = ∂φ/∂q_k = J_l⁻¹ J_{ω,k}``, ``u = |φ|²``;
* ``J_x⁻¹``, ``B = J_x^{-T} B_Q J_x^{-1}`` and
  ``D_i = ∂B/∂x_i = J_x^{-T} (Σ_k a_{ki} ∂B_Q/∂q_k) J_x^{-1} − K_i − K_iᵀ``,
  ``K_i = B (Σ_k a_{ki} ∂J_x/∂q_k) J_x^{-1}``, ``a = J_x⁻¹`` (the chain rule, as the ball
  evaluation :meth:`lyapforce.plant.proof6.PoseEvaluator.enclose` does it).

**Scalar functions of a form** (:func:`series_of`). For a 1×1 form ``T`` with centre value
``t_c`` (its constant coefficient, an exact float) and ``δ = T − t_c``,
``f(T) = f(t_c) + f'(t_c) δ + ½ f''(t_c) δ² + R`` with ``|R| ≤ sup|f'''| |δ|³/6`` over the
range of ``T`` on the box (Taylor's theorem with the Lagrange remainder). ``f``, ``f'``,
``f''`` at ``t_c`` are python-flint balls of the series (exact rational coefficients) plus
their tails, their radii carried into the forms; ``f'''`` of a series with non-negative
coefficients is increasing on ``t ≥ 0``, so its supremum is its value at the range's upper
end plus the tail there. Tails: with ``c_k ≤ C ρ^k`` for ``k > n``, the ``r``-th derivative's
tail at ``0 ≤ t ≤ b`` is at most ``C ρ^r (n+1)^r (ρb)^{n+1−r} / (1 − ((n+2)/(n+1))^r ρ b)`` (each
term ``k^{(r)} c_k t^{k−r} ≤ C ρ^r k^r (ρ t)^{k−r}``, a ratio of consecutive bounds at most the
denominator's); ``asin(√t)/√t`` has ``C = c_{n+1}``, ``ρ = 1`` (decreasing coefficients) and
``c(u)`` has ``C = π^{-2}``, ``ρ = 1/(4π²)`` (``|B_{2j+2}|/(2j+2)! ≤ 4/(2π)^{2j+2}``).

:func:`forms6_batch` evaluates all of it; the tests compare it with
:class:`lyapforce.plant.operational.Arm6` at random points of random boxes. The proof's
default engine takes its enclosures, its "outside" tests, its face proofs and its
contractions from these forms (:class:`lyapforce.plant.proof6._Arm6Plant`); the first-order
balls of :mod:`lyapforce.plant.proof6` are the reference engine.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from fractions import Fraction

import numpy as np
from flint import arb, arb_mat, fmpq
from flint import ctx as flint_ctx

from lyapforce.plant.mrforms import BForm, ChainForms, Ctx, _dn, _up, _upn, mr_of
from lyapforce.plant.so3series import COS_THETA_MIN, asinc_coeffs, jlinv_coeffs

__all__ = ["forms6_batch", "series_of", "ball_form", "ASINC", "JLINV_C"]


# --------------------------------------------------------------------------- forms from balls
def ball_form(mid: np.ndarray, rad: np.ndarray, ctx: Ctx) -> BForm:
    """A constant form per box: ``mid ± rad``.

    Parameters
    ----------
    mid, rad : ndarray (r, c, N) or (r, c)
        Midpoints and radii (floats, exact), per box or the same for every box.
    ctx : Ctx
        The batch.

    Returns
    -------
    BForm
        The constant forms (a value beyond :data:`lyapforce.plant.mrforms.BIG` marks its box not
        enclosed).
    """
    mid = np.asarray(mid, dtype=float)
    rad = np.asarray(rad, dtype=float)
    if mid.ndim == 2:
        mid = np.broadcast_to(mid[:, :, None], mid.shape + (ctx.N,))
    if rad.ndim == 2:
        rad = np.broadcast_to(rad[:, :, None], rad.shape + (ctx.N,))
    m = np.zeros(mid.shape[:2] + (ctx.t.ncoef, ctx.N))
    m[:, :, 0] = mid
    rr = np.array(rad, dtype=float)
    ctx.check(m, rr)
    return BForm(m, rr, ctx)


# --------------------------------------------------------------------------- series
class _Series:
    """A power series ``Σ c_k t^k`` with exact rational ``c_0..c_n`` and tails bounded by
    ``c_k ≤ C ρ^k`` for ``k > n`` (module docstring), on ``0 ≤ t < 1/ρ``."""

    def __init__(self, coeffs: tuple[Fraction, ...], C: Callable[[], arb], rho: Callable[[], arb]) -> None:
        self.q = coeffs
        self.c = [arb(fmpq(f.numerator, f.denominator)) for f in coeffs]
        self.n = len(coeffs) - 1
        self._C, self._rho = C, rho
        self._consts: tuple[arb, arb] | None = None
        self._scaled: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # per derivative: c_k k!/(k−r)!, down, up
        self._tail_floats: dict[int, tuple[np.ndarray, ...]] = {}  # per derivative: (K, ratio, ρ), up

    def _tail_consts(self) -> tuple[arb, arb]:
        """``(C, ρ)`` as balls, computed once (a series is built at one working precision:
        :func:`_series`)."""
        if self._consts is None:
            self._consts = (self._C(), self._rho())
        return self._consts

    def deriv(self, t: arb, r: int) -> arb:
        """The r-th derivative at ``t ≥ 0`` (a ball), its tail included: the reference the tests
        check :meth:`horner_many` and :meth:`tail_many` (what :func:`series_of` uses) against."""
        acc = arb(0)
        for k in range(self.n, r - 1, -1):
            fall = math.perm(k, r)
            acc = acc * t + self.c[k] * fall
        return acc + self.tail(t, r)

    def horner_many(self, t: np.ndarray, r: int) -> tuple[np.ndarray, np.ndarray]:
        """Floats ``(lo, hi)`` holding the r-th derivative's polynomial part (no tail) at every
        ``t ≥ 0`` of the array (exact floats).

        Every coefficient ``c_k k!/(k−r)!`` is positive and ``t ≥ 0``, so Horner's rule in
        float arithmetic rounded to nearest, each result stepped one float down (``lo``) or up
        (``hi``), brackets the exact sum: a rounding error is at most half the spacing at the
        result, subnormal ones included.
        """
        if r not in self._scaled:
            v = np.array([float(self.q[k] * math.perm(k, r)) for k in range(r, self.n + 1)])
            self._scaled[r] = (_dn(v), _upn(v))  # float(Fraction) is correctly rounded
        cl, ch = self._scaled[r]
        lo, hi = np.zeros_like(t), np.zeros_like(t)
        for j in range(len(cl) - 1, -1, -1):
            lo = _dn(_dn(lo * t) + cl[j])
            hi = _upn(_upn(hi * t) + ch[j])
        return lo, hi

    def tail_many(self, b: np.ndarray, r: int) -> np.ndarray:
        """Upper bounds (floats) of the r-th derivative's tail at every ``b ≥ 0`` of the array,
        ``inf`` where the bound does not hold: :meth:`tail`'s bound
        ``C ρ^r (n+1)^r (ρ b)^(n+1−r) / (1 − q)``, ``q = ((n+2)/(n+1))^r ρ b``, with its
        constants as balls once and each float operation on positive numbers stepped up (the
        denominator down)."""
        n = self.n
        if r not in self._tail_floats:
            C, rho = self._tail_consts()
            K = C * rho**r * arb(n + 1) ** r
            ratio = (arb(n + 2) / (n + 1)) ** r * rho
            self._tail_floats[r] = tuple(_upn(np.array(float(v.upper()))) for v in (K, ratio, rho))
        K, ratio, rho = self._tail_floats[r]
        b = np.maximum(b, 0.0)
        q = _upn(ratio * b)
        den = _dn(1.0 - q)
        x, p = _upn(rho * b), n + 1 - r
        pw = np.ones_like(b)
        while p:  # x**p by squaring, every product stepped up (x ≥ 0)
            if p & 1:
                pw = _upn(pw * x)
            x, p = _upn(x * x), p >> 1
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            bound = _upn(_upn(K * pw) / den)
        return np.where((q < 1.0) & (den > 0.0) & np.isfinite(bound), bound, np.inf)

    def tail(self, t: arb, r: int) -> arb:
        """A ball ``[0, bound]`` holding the r-th derivative's tail at ``t`` (``[±inf]`` if unbounded)."""
        n = self.n
        C, rho = self._tail_consts()
        b = arb(max(0.0, _upn(np.array(float(t.upper()))).item()))
        q = (arb(n + 2) / (n + 1)) ** r * rho * b  # the ratio as an exact ball, not a rounded float
        if not q < 1:
            return arb(0, math.inf)
        bound = C * rho**r * arb(n + 1) ** r * (rho * b) ** (n + 1 - r) / (1 - q)
        hi = _upn(np.array(float(bound.upper()))).item()  # ≥ the upper end at any working precision
        return arb(hi / 2, _upn(np.array(hi / 2)).item())


def _asinc_series(b_max: float) -> _Series:
    """The series of ``asin(√t)/√t`` with enough terms that the tail bound of the third
    derivative (``(n+2)/(n+1))³ b < 1``) holds up to ``t = b_max < 1``."""
    n = 60  # the tail at t = 1/2 is below 1e-16 of the sum; the bound holds to t ≈ 0.95
    while n < 2000 and ((n + 2) / (n + 1)) ** 5 * b_max >= 0.999:
        n *= 2
    return _series(ASINC, n, flint_ctx.prec)


def _jlinv_series() -> _Series:
    return _series(JLINV_C, 20, flint_ctx.prec)


@functools.lru_cache(maxsize=16)
def _series(which: str, n: int, prec: int) -> _Series:
    """The series ``which`` with ``n`` terms, its coefficients as balls at working precision
    ``prec``, built once per precision (and with it the float coefficients and tail constants
    that :meth:`_Series.horner_many` and :meth:`_Series.tail_many` cache)."""
    del prec  # the cache key: balls made at one precision are not reused at another
    if which == JLINV_C:
        return _Series(jlinv_coeffs(n), lambda: 1 / arb.pi() ** 2, lambda: 1 / (4 * arb.pi() ** 2))
    cs = asinc_coeffs(n + 1)
    last = cs[-1]
    return _Series(cs[:-1], lambda: arb(fmpq(last.numerator, last.denominator)), lambda: arb(1))


ASINC = "asinc"
JLINV_C = "jlinv_c"


def series_of(T: BForm, which: str, order: int = 0, t_max: float | None = None) -> BForm:
    """``f^{(order)}(T)`` of a 1×1 form, ``f`` = ``asin(√t)/√t`` (``ASINC``, on ``0 ≤ T ≤ t_max < 1``)
    or the ``J_l⁻¹`` coefficient ``c(u)`` (``JLINV_C``) (module docstring).

    Parameters
    ----------
    T : BForm (1, 1)
    which : str
    order : int
        The derivative of ``f`` taken (0: ``f`` itself).
    t_max : float, optional
        An upper bound of ``T`` over every box (``ASINC``: required, < 1).

    Returns
    -------
    BForm (1, 1)
        A box where ``T``'s range leaves the series' domain is marked not enclosed (``ctx.ok``).
    """
    ctx = T.ctx
    if which == ASINC and (t_max is None or not t_max < 1.0):
        raise ValueError("ASINC needs t_max < 1")
    tc = T.m[0, 0, 0].copy()
    delta = _minus_centre(T)
    mid, rad = delta.enclosure_parts()
    dmax = _up(np.abs(mid[0, 0]) + rad[0, 0])  # |δ| over each box
    tmid, trad = T.enclosure_parts()
    t_hi = _upn(tmid[0, 0] + trad[0, 0])
    t_lo = _dn(tmid[0, 0] - trad[0, 0])
    N = ctx.N
    f = np.zeros((3, 2, N))
    f3 = np.zeros(N)
    b_hi = np.maximum(np.abs(t_lo), np.abs(t_hi))  # |f'''(t)| <= f'''(|t|): non-negative coefficients
    # the series are evaluated at t_c ≥ 0 (both callers pass sums of squares, whose constant
    # coefficient is a sum of float squares); a box where it is not is not enclosed
    ok = np.isfinite(b_hi) & (tc >= 0.0)
    if which == ASINC:
        ok &= b_hi <= t_max
        ser = _asinc_series(float(np.max(b_hi[ok])) if ok.any() else 0.0)
    else:
        ser = _jlinv_series()
    _series_many(ser, order, np.where(ok, tc, 0.0), np.where(ok, b_hi, 0.0), f, f3)
    f3 = np.where(ok, f3, np.inf)
    ctx.ok &= ok & np.isfinite(f3)
    f3 = np.where(np.isfinite(f3), f3, 0.0)
    half = f[2] * 0.5  # exact (a power of two)
    F0 = ball_form(f[0, 0][None, None], f[0, 1][None, None], ctx)
    F1 = ball_form(f[1, 0][None, None], f[1, 1][None, None], ctx)
    F2 = ball_form(half[0][None, None], half[1][None, None], ctx)
    out = F0 + F1.times(delta) + F2.times(delta.times(delta))
    rem = _up(_up(f3 / 6.0) * _up(_up(dmax * dmax) * dmax))
    return BForm(out.m, _up(out.rr + rem[None, None]), ctx)


def _series_many(ser: _Series, order: int, tc: np.ndarray, b_hi: np.ndarray, f: np.ndarray, f3: np.ndarray) -> None:
    """``f[r] = (mid, rad)`` of the derivative ``order + r`` (r < 3) at every ``tc`` and ``f3`` ≥
    the derivative ``order + 3`` at ``b_hi``, the boxes all at once (:meth:`_Series.horner_many`,
    :meth:`_Series.tail_many`; ``inf`` where a tail is unbounded)."""
    for r in range(3):
        lo, hi = ser.horner_many(tc, order + r)
        top = _upn(hi + ser.tail_many(tc, order + r))
        mid = 0.5 * (lo + top)
        f[r, 0] = mid
        f[r, 1] = _upn(np.maximum(_upn(top - mid), _upn(mid - lo)))
    f3[:] = _upn(ser.horner_many(b_hi, order + 3)[1] + ser.tail_many(b_hi, order + 3))


def _minus_centre(T: BForm) -> BForm:
    """``T − t_c`` with ``t_c`` the constant coefficient: exactly zero constant, the rest unchanged."""
    m = T.m.copy()
    m[:, :, 0] = 0.0
    return BForm(m, T.rr.copy(), T.ctx)


# --------------------------------------------------------------------------- the chain and the coordinates
def _vstack(top: BForm, bottom: BForm) -> BForm:
    return BForm(np.concatenate([top.m, bottom.m]), np.concatenate([top.rr, bottom.rr]), top.ctx)


def _rows(X: BForm, rows: slice) -> BForm:
    return BForm(X.m[rows], X.rr[rows], X.ctx)


def _col_from(entries: list[BForm]) -> BForm:
    """A column form from 1×1 forms."""
    return BForm(np.concatenate([e.m for e in entries]), np.concatenate([e.rr for e in entries]), entries[0].ctx)


def _zeros(r: int, c: int, ctx: Ctx) -> BForm:
    return BForm.const(np.zeros((r, c)), ctx)


def forms6_batch(ev, qc: np.ndarray, h: np.ndarray, R0t: arb_mat, L: float, *, full: bool = True) -> dict:  # noqa: ANN001
    """The forms of the module docstring over a batch of joint boxes of a 6-joint chain.

    Parameters
    ----------
    ev : ChainEvaluator
        Of an all-revolute chain with symmetric link inertias and the tool's orientation.
    qc : ndarray (n, N)
        Box centres (exact floats), rad.
    h : ndarray (n, N)
        Half-widths, rad.
    R0t : arb_mat (3, 3)
        ``R₀ᵀ`` (a ball enclosing the exact rotation).
    L : float
        The length scale, m (exact).
    full : bool
        False: ``x`` and ``phi`` only (the kinematics and the log; for the proofs that faces
        of a joint box map outside the pose box).

    Returns
    -------
    dict
        ``ctx`` (``ok`` marks the boxes enclosed), ``x_ok`` (the boxes whose ``x`` and ``phi`` are
        enclosed, a superset), forms ``x`` (6×1), ``phi`` (3×1), ``J``
        (6×n), ``Jx``, ``M`` (B_Q), ``B``, ``Jxinv``, the lists ``dJx``, ``dM`` (by joint) and ``D``
        (by ``x_i``).
    """
    c = ev.c
    if not (all(c.revolute) and c.R_frame is not None):
        raise ValueError("forms6_batch needs an all-revolute chain with the tool's orientation")
    # On wide boxes values overflow to inf or nan: such a box is marked not enclosed (its
    # values leave the range the rounding bounds cover, Ctx.check), so the floating-point
    # warnings say nothing more.
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return _forms6(ev, qc, h, R0t, L, full)


def _log_forms(Rt: BForm, R0t: arb_mat, ctx: Ctx) -> BForm:
    """``φ = g(|s|²) s`` of ``R R₀ᵀ`` (3×1); boxes where ``cos θ > COS_THETA_MIN`` is not proved are
    marked not enclosed."""
    R0m, R0r = mr_of(R0t)
    Mrot = Rt @ ball_form(R0m, R0r, ctx)
    s = _col_from([(Mrot.entry(2, 1) - Mrot.entry(1, 2)).scale(0.5), (Mrot.entry(0, 2) - Mrot.entry(2, 0)).scale(0.5),
                   (Mrot.entry(1, 0) - Mrot.entry(0, 1)).scale(0.5)])
    t = s.T() @ s  # sin²θ
    cos_t = (Mrot.entry(0, 0) + Mrot.entry(1, 1) + Mrot.entry(2, 2) - 1.0).scale(0.5)
    cmid, crad = cos_t.enclosure_parts()
    c_lo = _dn(cmid[0, 0] - crad[0, 0])
    ctx.ok &= c_lo > COS_THETA_MIN  # the branch θ < π/2 of θ = asin|s| is proved
    t_max = float(np.nextafter(1.0 - COS_THETA_MIN * COS_THETA_MIN * (1 - 2.0**-40), 2.0))
    return series_of(t, ASINC, 0, t_max).times(s)


def _forms6(ev, qc: np.ndarray, h: np.ndarray, R0t: arb_mat, L: float, full: bool) -> dict:  # noqa: ANN001
    """:func:`forms6_batch`'s evaluation."""
    c = ev.c
    n = c.n
    ctx = Ctx(h)
    sup = ev.support
    q = BForm.variables(np.asarray(qc, dtype=float), ctx)
    eye = np.eye(3)
    ch = ChainForms(ev, q, ctx)
    W = ch.W
    f = c.frame_joint
    pf = ch.pf
    Rt = ch.Rw[f] @ np.asarray(c.R_frame, dtype=float)
    phi = _log_forms(Rt, R0t, ctx)
    x = _vstack(pf, phi.scale(L))
    x_ok = ctx.ok.copy()  # the boxes whose x is enclosed (the steps below may fail others)
    if not full:
        return {"ctx": ctx, "x": x, "phi": phi, "x_ok": x_ok}

    def d_angular(A: BForm, m: int) -> BForm:
        """``∂J_ω/∂q_m`` of the tool's angular Jacobian: column k is ``z_m × z_k`` when joint
        ``m`` supports joint ``k`` (``z_m × z_m = 0``), else zero."""
        out = (W[m] @ A).mask([k in sup[f] and m in sup[k] for k in range(n)])
        return _zeros(3, n, ctx) if out is None else out

    Jv = ch.point_jacobian(pf, f)
    Jw = ch.Zc.mask([k in sup[f] for k in range(n)])
    dJv = [ch.d_point_jacobian(Jv, f, m) for m in range(n)]
    dJv = [_zeros(3, n, ctx) if d is None else d for d in dJv]
    dJw = [d_angular(Jw, m) for m in range(n)]
    M, dM = ch.inertia()
    dM = [_zeros(n, n, ctx) if d is None else d for d in dM]
    # -- the coordinates: φ = log(R R₀ᵀ), J_l(φ)⁻¹, x, J_x and its partials
    u = phi.T() @ phi
    cu = series_of(u, JLINV_C, 0)
    dcu = series_of(u, JLINV_C, 1)
    K = phi.skew()
    K2 = K @ K
    Li = cu.times(K2) + K.scale(-0.5) + eye
    A = Li @ Jw  # ∂φ/∂q, 3×n
    Jx = _vstack(Jv, A.scale(L))
    dJx = []
    for k in range(n):
        wk = A.col(k)
        Wk = wk.skew()
        dLi = Wk.scale(-0.5) + (dcu.times(phi.T() @ wk).scale(2.0)).times(K2) + cu.times(Wk @ K + K @ Wk)
        dJx.append(_vstack(dJv[k], (dLi @ Jw + Li @ dJw[k]).scale(L)))
    Jxinv = Jx.inv()
    Jit = Jxinv.T()
    B = (Jit @ M) @ Jxinv
    D = []
    for i in range(6):
        a = [Jxinv.entry(k, i) for k in range(n)]
        dJ = a[0].times(dJx[0])
        dMx = a[0].times(dM[0])
        for k in range(1, n):
            dJ = dJ + a[k].times(dJx[k])
            dMx = dMx + a[k].times(dM[k])
        # B (∂J_x/∂x_i J_x⁻¹): B's remainder then meets |∂J_x/∂x_i J_x⁻¹| (with its cancellations)
        # rather than |∂J_x/∂x_i||J_x⁻¹|, and J_x⁻¹'s meets |B||∂J_x/∂x_i| rather than |B ∂J_x/∂x_i|
        # (a trade: B's remainder is the larger one); on one of the benchmark box's worst boxes
        # that halved the remainder of ∂B/∂x_1, 0.54 → 0.27 of its norm (Kf's norm is about 3
        # times ∂B/∂x's: its antisymmetric part cancels)
        Kf = B @ (dJ @ Jxinv)
        D.append((Jit @ dMx) @ Jxinv - Kf - Kf.T())
    return {"ctx": ctx, "x": x, "x_ok": x_ok, "phi": phi, "J": _vstack(Jv, Jw), "Jx": Jx, "M": M, "B": B, "Jxinv": Jxinv,
            "dJx": dJx, "dM": dM, "D": D}
