r"""Proven bounds of the 6×6 inertia of a 6-joint arm over a pose box, eqs. (28) and (37).

The 6-DOF counterpart of :mod:`lyapforce.plant.proof`, in the coordinates of
:mod:`lyapforce.plant.operational`: ``x = (p, L·φ)``, ``φ = log(R R₀ᵀ)``,
``T⁻¹ = blockdiag(I₃, L J_l(φ)⁻¹)``, ``J_x = T⁻¹ J`` and

.. math:: B = J_x^{-T} B_Q J_x^{-1},

the structure of the 3-joint ``B = J^{-T} B_Q J^{-1}`` with the square ``J_x`` in place of
``J``, so that ``∂B/∂x_i`` is the same formula (:func:`lyapforce.plant.proof._operational`,
the one home of it) given ``J_x``, ``∂J_x/∂q_k``, ``B_Q`` and ``∂B_Q/∂q_k``.

**Enclosures over a joint box** (:func:`enclose_pose`). The chain's kinematics and ``B_Q``
run in first-order jets over the box (:meth:`lyapforce.plant.intervals.ChainEvaluator.tool`):
every quantity is a ball enclosing its value over the box, with balls enclosing its partials
``∂/∂q_k`` over the box. On these:

* ``φ``: with ``M = R R₀ᵀ``, ``s = vee(M − Mᵀ)/2 = sin θ · a`` and ``cos θ = (tr M − 1)/2``.
  Where ``cos θ > 0`` is proved (``θ < π/2``), ``θ = asin|s|`` and
  ``φ = g(|s|²) s`` with ``g(t) = asin(√t)/√t = Σ_k \binom{2k}{k} t^k / (4^k (2k+1))``; the
  coefficients are positive and decreasing, so the tail after ``N`` terms is at most
  ``c_{N+1} t^{N+1}/(1 − t)`` (its derivative likewise), and ``t = |s|² = 1 − cos²θ``
  bounds ``t`` away from 1.
* ``J_l(φ)⁻¹ = I − ½[φ]_× + c(θ²)[φ]_×²`` with
  ``c = 1/θ² − (1 + cos θ)/(2θ sin θ) = Σ_{n≥1} |B_{2n}| θ^{2n−2}/(2n)!`` (``B_{2n}`` the
  Bernoulli numbers, positive coefficients, ``|B_{2n}|/(2n)! = 2ζ(2n)/(2π)^{2n} ≤ 4/(2π)^{2n}``,
  so the tail after ``N`` terms is at most ``π^{-2} s^{N+1}/(1 − s)``, ``s = θ²/(4π²)``).
  A series with positive coefficients is increasing on ``t ≥ 0``: its range over
  ``[a, b]`` is enclosed by the partial sums at ``a`` and ``b`` plus the tail at ``b``.
* ``J_x = T⁻¹ J`` with its partials (the jets), ``B_Q`` with ``∂B_Q/∂q_k``, the inverse
  ``J_x⁻¹`` preconditioned (:func:`inverse_enclosure`), ``B = J_x^{-T} B_Q J_x^{-1}`` and its
  partials along q, ``∂B/∂q_k = J_x^{-T} ∂B_Q/∂q_k J_x^{-1} − K_k − K_kᵀ``,
  ``K_k = B ∂J_x/∂q_k J_x^{-1}`` — the formula of :func:`lyapforce.plant.proof._operational`
  along ``q_k`` instead of ``x_i`` — and ``∂B/∂x_i = Σ_k ∂B/∂q_k (J_x^{-1})_{ki}`` (chain rule).
  ``x``, ``J_x``, ``B_Q``, ``J_x⁻¹`` (slopes ``−J_x⁻¹ ∂J_x/∂q_k J_x⁻¹``) and ``B`` are met with
  their mean-value forms about the box centre (the value there, thin, plus slopes over the
  box times ``dq``), so that the slopes' overestimation enters at second order only;
  measured on a UR5 box of half-width 2.5 mrad this narrows ``J_x⁻¹`` and ``B`` by factors
  of about 20 and 60 over the plain ball evaluation.

Every operation is python-flint's ``arb`` (outward rounding), so each enclosure holds the
exact value for every configuration in the box; the tests check the floating-point values
of :class:`lyapforce.plant.operational.Arm6` at random points inside random boxes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from functools import cache

import numpy as np
from flint import arb, arb_mat, fmpq

from lyapforce.plant.intervals import (
    ChainEvaluator,
    DMat,
    DNum,
    _entries_matrix,
    _intersect,
    chain_from_pinocchio,
    down,
    hull,
    jet,
    up,
)
from lyapforce.plant.operational import Arm6

__all__ = ["PoseEnclosure", "PoseEvaluator", "enclose_pose", "inverse_enclosure", "rotation_log",
           "left_jacobian_inv_enclosure"]

#: ``cos θ`` must be proved above this over a joint box for its φ to be enclosed (θ < 84°).
COS_THETA_MIN = 0.1
_SERIES_TERMS = 16  # terms of the J_l⁻¹ coefficient series (tail < 1e-20 for θ < π/2)


# --------------------------------------------------------------------------- series with tails
@cache
def _asinc_coeffs(n: int) -> tuple[Fraction, ...]:
    """``c_k = C(2k, k) / (4^k (2k + 1))``, ``k = 0..n`` (asin(√t)/√t = Σ c_k t^k)."""
    out, c = [], Fraction(1)
    for k in range(n + 1):
        if k:
            c = c * Fraction((2 * k) * (2 * k - 1), 4 * k * k)
        out.append(c / (2 * k + 1))
    return tuple(out)


@cache
def _jlinv_coeffs(n: int) -> tuple[Fraction, ...]:
    """``a_j = |B_{2j+2}| / (2j + 2)!``, ``j = 0..n-1`` (c(θ²) = Σ a_j θ^{2j})."""
    out = []
    for j in range(n):
        b = fmpq.bernoulli(2 * j + 2)
        out.append(abs(Fraction(int(b.p), int(b.q))) / math.factorial(2 * j + 2))
    return tuple(out)


def _poly(coeffs: tuple[Fraction, ...], t: arb, deriv: bool) -> arb:
    """``Σ c_k t^k`` (or its derivative) at a ball, Horner, exact rational coefficients."""
    cs = [k * c for k, c in enumerate(coeffs)][1:] if deriv else list(coeffs)
    acc = arb(0)
    for c in reversed(cs):
        acc = acc * t + arb(fmpq(c.numerator, c.denominator))
    return acc


def _asinc_tail(b: arb, n: int, deriv: bool) -> arb:
    """Upper bound of the tail after ``c_0..c_n`` of ``asin(√t)/√t`` (or its derivative) at ``t = b < 1``."""
    c = _asinc_coeffs(n + 1)[-1]
    cn = arb(fmpq(c.numerator, c.denominator))
    if deriv:  # Σ_{k>n} k c_k t^{k-1} ≤ c_{n+1} d/dt[t^{n+1}/(1−t)]
        return cn * ((n + 1) * b**n * (1 - b) + b ** (n + 1)) / ((1 - b) * (1 - b))
    return cn * b ** (n + 1) / (1 - b)


def _jlinv_tail(b: arb, n: int, deriv: bool) -> arb:
    """Upper bound of the tail after ``a_0..a_{n-1}`` of ``c(u)`` (or its derivative) at ``u = b``."""
    rho = 1 / (4 * arb.pi() ** 2)
    s = b * rho
    if deriv:
        return rho / arb.pi() ** 2 * (n * s ** (n - 1) * (1 - s) + s**n) / ((1 - s) * (1 - s))
    return s**n / ((1 - s) * arb.pi() ** 2)


def _increasing(coeffs: tuple[Fraction, ...], tail, t: arb, t_max: float | None, deriv: bool) -> arb:
    """Range over ``t ≥ 0`` in the ball ``t`` (capped at ``t_max``) of a positive-coefficient series."""
    a = max(0.0, down(t))
    b = up(t) if t_max is None else min(up(t), t_max)
    lo = _poly(coeffs, arb(a), deriv)
    hi = _poly(coeffs, arb(b), deriv) + tail(arb(b), deriv)
    return hull(down(lo), up(hi))


def _apply(t, value, deriv):  # noqa: ANN001, ANN202 - arb or DNum
    """``f(t)`` for a ball or a jet, from enclosures of ``f`` and ``f'`` over a ball."""
    if isinstance(t, DNum):
        d = deriv(t.v)
        return DNum(value(t.v), [d * x for x in t.d])
    return value(t)


def _asinc(t, t_max: float):  # noqa: ANN001, ANN202
    """``asin(√t)/√t`` over ``0 ≤ t ≤ t_max < 1`` (ball or jet)."""
    # terms until the tail at t_max is below 2^-60 of the sum
    n = 8
    while n < 400 and t_max ** (n + 1) / (1 - t_max) > 2.0**-60:
        n += 8
    cs = _asinc_coeffs(n)

    def tail(b: arb, deriv: bool) -> arb:
        return _asinc_tail(b, n, deriv)

    return _apply(t, lambda v: _increasing(cs, tail, v, t_max, False),
                  lambda v: _increasing(cs, tail, v, t_max, True))


def _jlinv_c(u):  # noqa: ANN001, ANN202
    """``c(θ²) = 1/θ² − (1 + cos θ)/(2θ sin θ)`` as a function of ``u = θ²`` (ball or jet)."""
    cs = _jlinv_coeffs(_SERIES_TERMS)

    def tail(b: arb, deriv: bool) -> arb:
        return _jlinv_tail(b, _SERIES_TERMS, deriv)

    return _apply(u, lambda v: _increasing(cs, tail, v, None, False),
                  lambda v: _increasing(cs, tail, v, None, True))


# --------------------------------------------------------------------------- SO(3)
def _value(x):  # noqa: ANN001, ANN202
    return x.v if isinstance(x, (DNum, DMat)) else x


def rotation_log(M) -> tuple[list, arb] | None:  # noqa: ANN001
    """``φ = log M`` of a rotation (ball matrix or jet) with ``cos θ`` proved > :data:`COS_THETA_MIN`.

    Parameters
    ----------
    M : arb_mat or DMat (3, 3)
        ``R R₀ᵀ`` over a joint box.

    Returns
    -------
    (list of 3, arb) or None
        ``φ`` (balls or jets) and the enclosure of ``cos θ``; None when ``cos θ`` is not
        proved above :data:`COS_THETA_MIN` (the formula's branch is not proved).
    """
    s = [(M[2, 1] - M[1, 2]) * 0.5, (M[0, 2] - M[2, 0]) * 0.5, (M[1, 0] - M[0, 1]) * 0.5]
    cos_t = _value((M[0, 0] + M[1, 1] + M[2, 2] - 1) * 0.5)
    if not cos_t > COS_THETA_MIN:
        return None
    t = s[0] * s[0] + s[1] * s[1] + s[2] * s[2]  # sin²θ
    c_lo = max(down(cos_t), COS_THETA_MIN)
    t_max = float(np.nextafter(1.0 - c_lo * c_lo * (1 - 2.0**-40), 2.0))  # sin²θ = 1 − cos²θ
    g = _asinc(t, t_max)
    return [g * si for si in s], cos_t


def left_jacobian_inv_enclosure(phi: list):  # noqa: ANN201
    """``J_l(φ)⁻¹ = I − ½[φ]_× + c(θ²)[φ]_×²`` for balls or jets ``φ`` (module docstring)."""
    z = arb(0)
    K = _entries_matrix([[z, -phi[2], phi[1]], [phi[2], z, -phi[0]], [-phi[1], phi[0], z]])
    u = phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2]
    c = _jlinv_c(u)
    eye = arb_mat([[1, 0, 0], [0, 1, 0], [0, 0, 1]])
    K2 = K * K
    return eye - K * arb(0.5) + K2 * c


def inverse_enclosure(A: arb_mat) -> arb_mat:
    """An enclosure of ``A'⁻¹`` for every ``A'`` in the ball matrix ``A``, preconditioned.

    With ``Y`` the floating-point inverse of the midpoint, ``Y A`` is close to ``I`` and its
    ball inverse (python-flint's, Gaussian elimination in ball arithmetic) stays narrow:
    ``A'⁻¹ = (Y A')⁻¹ Y``. Without the preconditioner the elimination fails (a pivot ball
    containing 0) on UR5 joint boxes of half-width 0.02 rad.

    Parameters
    ----------
    A : arb_mat
        Square ball matrix.

    Returns
    -------
    arb_mat

    Raises
    ------
    ZeroDivisionError
        If some matrix in ``A`` may be singular (or the preconditioned matrix is not proved
        regular).
    """
    n = A.nrows()
    Am = np.array([[float(A[i, j].mid()) for j in range(n)] for i in range(n)])
    if not np.all(np.isfinite(Am)):
        raise ZeroDivisionError("non-finite matrix")
    try:
        Yf = np.linalg.inv(Am)
    except np.linalg.LinAlgError:
        raise ZeroDivisionError("singular midpoint") from None
    Y = arb_mat([[float(v) for v in row] for row in Yf])
    return (Y * A).inv() * Y


# --------------------------------------------------------------------------- enclosures over a joint box
@dataclass(frozen=True, eq=False)
class PoseEnclosure:
    """Ball enclosures over one joint box of a 6-joint arm (:func:`enclose_pose`).

    Attributes
    ----------
    x : list of 6 arb
        ``x = (p, L·φ)``, m (the direct enclosure met with the mean-value form).
    phi : list of 3 arb
        ``φ = log(R R₀ᵀ)``, rad.
    cos_theta : arb
        ``cos |φ|``.
    T_inv : arb_mat (6, 6)
        ``blockdiag(I₃, L J_l(φ)⁻¹)``.
    Jx : arb_mat (6, 6)
        ``J_x = T⁻¹ J``, m/rad.
    dJx : tuple of 6 arb_mat
        ``∂J_x/∂q_k``.
    M : arb_mat (6, 6)
        ``B_Q``; ``dM`` its partials ``∂B_Q/∂q_k``.
    B : arb_mat (6, 6)
        ``B = J_x^{-T} B_Q J_x^{-1}`` (3a), kg.
    D : tuple of 6 arb_mat
        ``∂B/∂x_i``, kg/m.
    B_mv, J_mv : tuple
        ``(centre, slopes, steps)``: ``B ∈ centre + Σ_k slopes_k steps_k`` over the box
        (likewise ``J_x``), for :func:`lyapforce.plant.intervals._eig_bounds_mv`.
    """

    x: list
    phi: list
    cos_theta: arb
    T_inv: arb_mat
    Jx: arb_mat
    dJx: tuple
    M: arb_mat
    dM: tuple
    B: arb_mat
    D: tuple
    B_mv: tuple
    J_mv: tuple


class PoseEvaluator:
    """Ball-arithmetic ``x``, ``J_x``, ``B``, ``∂B/∂x`` of an :class:`~lyapforce.plant.operational.Arm6`.

    Parameters
    ----------
    arm : Arm6
        The arm; its coordinates (R₀, L) are the ones enclosed.
    """

    def __init__(self, arm: Arm6) -> None:
        self.arm = arm
        self.ev = ChainEvaluator(chain_from_pinocchio(arm.model, arm.frame_id))
        self.n = self.ev.n
        self.R0t = arb_mat([[float(v) for v in row] for row in np.asarray(arm.R0, dtype=float).T])
        self.L = arb(float(arm.L))

    def _x_and_jx(self, q: list):  # noqa: ANN001, ANN202
        """``(x, φ, cos θ, T⁻¹ block, J_x, B_Q)`` over ``q`` (balls or jets), or None (θ not proved < π/2)."""
        tk = self.ev.tool(q)
        log = rotation_log(tk.R * self.R0t)
        if log is None:
            return None
        phi, cos_t = log
        Li = left_jacobian_inv_enclosure(phi) * self.L
        J = tk.J
        n = self.n
        Jw = _entries_matrix([[J[3 + i, k] for k in range(n)] for i in range(3)])
        A = Li * Jw
        Jx = _entries_matrix([[J[i, k] for k in range(n)] for i in range(3)]
                             + [[A[i, k] for k in range(n)] for i in range(3)])
        x = list(tk.p) + [v * self.L for v in phi]
        return x, phi, cos_t, Li, Jx, tk.M

    def point(self, q: np.ndarray):  # noqa: ANN201
        """``(x, J_x, B, B_Q, J_x⁻¹)`` at the float configuration ``q`` (thin balls), or None."""
        out = self._x_and_jx([arb(float(v)) for v in q])
        if out is None:
            return None
        x, _phi, _c, _Li, Jx, M = out
        try:
            Ji = inverse_enclosure(Jx)
        except ZeroDivisionError:
            return None
        return x, Jx, Ji.transpose() * M * Ji, M, Ji

    def enclose(self, lo: np.ndarray, hi: np.ndarray) -> PoseEnclosure | None:
        """Enclosures over the joint box ``[lo, hi]`` (rad); None if ``cos θ`` is not proved
        above :data:`COS_THETA_MIN` or ``J_x`` may be singular somewhere in the box."""
        n = self.n
        Q = [hull(float(lo[i]), float(hi[i])) for i in range(n)]
        qc = 0.5 * (np.asarray(lo, dtype=float) + np.asarray(hi, dtype=float))
        out = self._x_and_jx(jet(Q))
        centre = self.point(qc)
        if out is None or centre is None:
            return None
        x, phi, cos_t, Li, Jx, M = out
        x_c, Jx_c, B_c, M_c, Ji_c = centre
        steps = [Q[k] - float(qc[k]) for k in range(n)]
        dJx, dM = list(Jx.d), list(M.d)
        # Mean-value forms about the centre, met with the direct enclosures: value at the
        # centre (thin) plus slopes over the box times dq, so that the slopes' own
        # overestimation enters at second order only.
        Jx_box = _intersect(Jx.v, _mean_value(Jx_c, dJx, steps))
        M_box = _intersect(M.v, _mean_value(M_c, dM, steps))
        try:
            Ji = inverse_enclosure(Jx_box)
        except ZeroDivisionError:
            return None
        Jit = Ji.transpose()
        B = Jit * M_box * Ji
        for _ in range(2):  # each pass narrows the slopes, then the values
            Ji = _intersect(Ji, _mean_value(Ji_c, [-(Ji * d * Ji) for d in dJx], steps))
            Jit = Ji.transpose()
            Bq = []
            for k in range(n):
                K = B * dJx[k] * Ji
                Bq.append(Jit * dM[k] * Ji - K - K.transpose())
            B = _intersect(B, _mean_value(B_c, Bq, steps))
        # ∂B/∂x_i = Σ_k ∂B/∂q_k ∂q_k/∂x_i (the chain rule; (∂q/∂x) = J_x⁻¹)
        D = []
        for i in range(6):
            d = Bq[0] * Ji[0, i]
            for k in range(1, n):
                d = d + Bq[k] * Ji[k, i]
            D.append(d)
        xs = []
        for i in range(6):
            mv = x_c[i]
            for k in range(n):
                mv = mv + Jx_box[i, k] * steps[k]
            xv = x[i].v
            xs.append(mv.intersection(xv) if mv.overlaps(xv) else xv)
        Tinv = arb_mat(6, 6)
        for i in range(3):
            Tinv[i, i] = 1
            for j in range(3):
                Tinv[3 + i, 3 + j] = Li.v[i, j]
        return PoseEnclosure(
            x=xs, phi=[v.v for v in phi], cos_theta=cos_t, T_inv=Tinv,
            Jx=Jx_box, dJx=tuple(dJx), M=M_box, dM=tuple(dM), B=B, D=tuple(D),
            B_mv=(B_c, Bq, steps), J_mv=(Jx_c, dJx, steps),
        )


def _mean_value(centre: arb_mat, slopes: list, steps: list) -> arb_mat:
    """``centre + Σ_k slopes_k steps_k``."""
    out = centre
    for g, st in zip(slopes, steps, strict=True):
        out = out + g * st
    return out


def enclose_pose(arm: Arm6, lo: np.ndarray, hi: np.ndarray) -> PoseEnclosure | None:
    """Enclosures of ``x``, ``φ``, ``T⁻¹``, ``J_x``, ``B`` (3a) and ``∂B/∂x_i`` over a joint box.

    Parameters
    ----------
    arm : Arm6
        The 6-joint arm (its R₀ and L).
    lo, hi : (6,) array
        Corners of the joint box, rad.

    Returns
    -------
    PoseEnclosure or None
        None when the box reaches ``|φ| ≥ acos(COS_THETA_MIN)`` (not proved otherwise) or a
        configuration where ``J_x`` may be singular.
    """
    return PoseEvaluator(arm).enclose(lo, hi)
