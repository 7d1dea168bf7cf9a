r"""Proven bounds of the 6×6 inertia of a 6-joint arm over a pose box, eqs. (28) and (37).

The 6-DOF counterpart of :mod:`lyapforce.plant.proof`, in the coordinates of
:mod:`lyapforce.plant.operational`: ``x = (p, L·φ)``, ``φ = log(R R₀ᵀ)``,
``T⁻¹ = blockdiag(I₃, L J_l(φ)⁻¹)``, ``J_x = T⁻¹ J`` and

.. math:: B = J_x^{-T} B_Q J_x^{-1},

the structure of the 3-joint ``B = J^{-T} B_Q J^{-1}`` with the square ``J_x`` in place of
``J``, so that ``∂B/∂x_i`` is the formula of :func:`lyapforce.plant.proof._operational` given
``J_x``, ``∂J_x/∂q_k``, ``B_Q`` and ``∂B_Q/∂q_k``; here it is taken along ``q_k`` and then
chained to ``x_i`` (below), which on the same ball inputs gave an enclosure of ``∂B/∂x``
8 times narrower than the formula along ``x_i`` (UR5 joint box of half-width 2.5 mrad).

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
  measured on a UR5 box of half-width 2.5 mrad this narrows ``B`` from a radius of 5.6 kg
  (the plain ball evaluation) to 0.18 kg, against a true half-spread of 0.08 kg.

Every operation is python-flint's ``arb`` (outward rounding), so each enclosure holds the
exact value for every configuration in the box; the tests check the floating-point values
of :class:`lyapforce.plant.operational.Arm6` at random points inside random boxes.

**The search** (:func:`proven_pose_bounds`) is :mod:`lyapforce.plant.proof`'s branch and bound
over joint boxes, with the 6-joint plant :class:`_Arm6Plant` (its docstring states the proof).
The enclosures above (first order in the jets, python-flint balls) are the reference engine
(``ProofSettings.engine = "arb"``): measured on a UR5 joint box of half-width 2.5 mrad,
``B``'s radius is about twice the true half-spread, but ``∂B/∂x``'s about a hundred times.
The default engine (``"batched"``) evaluates ``x``, ``J_x``, ``B`` and ``∂B/∂x`` of many boxes
at once in second-order forms in the six joint variables (:mod:`lyapforce.plant.mrforms6`,
:meth:`_Arm6Plant.enclose_many`), whose ``∂B/∂x`` radius is 1.2 times the true half-spread on
the same box, and proves the root box's faces with second-order ``x`` forms; Φ is bounded by
the covering of S⁵ where the Frobenius bound is not enough (measured bounds and times: the
docs' theory page, "Proven 6-DOF bounds").
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
from flint import arb, arb_mat, fmpq

from lyapforce import tolerances as tol_mod
from lyapforce.errors import ProofBudgetError, ProofCoverageError, RobotModelError, SpecError
from lyapforce.plant import mrforms, mrforms6
from lyapforce.plant.bounds import BoundsResult, compute_pose_bounds, coordinates_document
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
from lyapforce.plant.proof import (
    BATCH,
    BUDGET_HINT,
    WORST,
    ProofSettings,
    ProvenBounds,
    _assemble,
    _branch_and_bound,
    _check_engine,
    _check_tol,
    _Enclosure,
    _gauss_seidel_pass,
    _GroupPencil,
    _Search,
    _seed_attained,
    _worst_case,
    check_budget,
)
from lyapforce.plant.so3series import COS_THETA_MIN, asinc_coeffs, jlinv_coeffs
from lyapforce.runtime.options import merged_options
from lyapforce.spec import PoseBox

__all__ = ["PoseEnclosure", "PoseEvaluator", "enclose_pose", "inverse_enclosure", "rotation_log",
           "left_jacobian_inv_enclosure", "proven_pose_bounds", "COS_THETA_MIN"]

_SERIES_TERMS = 16  # terms of the J_l⁻¹ coefficient series (tail < 1e-20 for θ < π/2)


# --------------------------------------------------------------------------- series with tails
_asinc_coeffs = asinc_coeffs
_jlinv_coeffs = jlinv_coeffs


_ARB_COEFFS: dict[tuple[int, bool], tuple[tuple, tuple[arb, ...]]] = {}


def _arb_coeffs(coeffs: tuple[Fraction, ...], deriv: bool) -> tuple[arb, ...]:
    """The coefficients (of the derivative) as exact balls, highest degree first (converted once
    per coefficient tuple: the tuples come from the cached :mod:`lyapforce.plant.so3series`
    functions, so they are looked up by identity, not hashed)."""
    hit = _ARB_COEFFS.get((id(coeffs), deriv))
    if hit is not None and hit[0] is coeffs:
        return hit[1]
    cs = [k * c for k, c in enumerate(coeffs)][1:] if deriv else list(coeffs)
    out = tuple(arb(fmpq(c.numerator, c.denominator)) for c in reversed(cs))
    _ARB_COEFFS[(id(coeffs), deriv)] = (coeffs, out)  # the tuple kept alive: its id stays its own
    return out


def _poly(coeffs: tuple[Fraction, ...], t: arb, deriv: bool) -> arb:
    """``Σ c_k t^k`` (or its derivative) at a ball, Horner, exact rational coefficients."""
    acc = arb(0)
    for c in _arb_coeffs(coeffs, deriv):
        acc = acc * t + c
    return acc


def _asinc_tail(b: arb, n: int, deriv: bool) -> arb:
    """Upper bound of the tail after ``c_0..c_n`` of ``asin(√t)/√t`` (or its derivative) at ``t = b < 1``."""
    c = _asinc_coeffs(n + 1)[-1]
    cn = arb(fmpq(c.numerator, c.denominator))
    if deriv:  # Σ_{k>n} k c_k t^{k-1} ≤ c_{n+1} d/dt[t^{n+1}/(1−t)]
        return cn * ((n + 1) * b**n * (1 - b) + b ** (n + 1)) / ((1 - b) * (1 - b))
    return cn * b ** (n + 1) / (1 - b)


def _jlinv_tail(b: arb, n: int, deriv: bool) -> arb:
    """Upper bound of the tail after ``a_0..a_{n-1}`` of ``c(u)`` (or its derivative) at ``u = b``
    (unbounded, ``[± inf]``, where the bound's series diverges: ``u ≥ 2π²``)."""
    rho = 1 / (4 * arb.pi() ** 2)
    s = b * rho
    if not s < 0.5:
        return arb(0, math.inf)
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
def _rotation_enclosure(r: Sequence[float]) -> arb_mat:
    """``exp([r]_×)`` of a rotation vector (rad) in ball arithmetic (Rodrigues), so that
    ``R R₀ᵀ`` encloses an exact rotation (the float matrix of R₀ is orthogonal only to rounding)."""
    v = [arb(float(c)) for c in r]
    eye = arb_mat([[1, 0, 0], [0, 1, 0], [0, 0, 1]])
    if all(float(c) == 0.0 for c in r):
        return eye
    th = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
    a = [c / th for c in v]
    z = arb(0)
    K = arb_mat([[z, -a[2], a[1]], [a[2], z, -a[0]], [-a[1], a[0], z]])
    sn, cs = th.sin_cos()
    return eye + K * sn + (K * K) * (1 - cs)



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
    """``J_l(φ)⁻¹ = I − ½[φ]_× + c(θ²)[φ]_×²`` for balls or jets ``φ`` (module docstring).

    Parameters
    ----------
    phi : list of 3
        ``φ``, rad: arb balls or :class:`~lyapforce.plant.intervals.DNum` jets.

    Returns
    -------
    arb_mat or DMat (3, 3)
    """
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
        self.R0t = _rotation_enclosure(arm.coordinates.reference_orientation).transpose()
        self.L = arb(float(arm.L))

    def _x_and_jx(self, q: list, inertia: bool = True):  # noqa: ANN001, ANN202
        """``(x, φ, cos θ, T⁻¹ block, J_x, B_Q)`` over ``q`` (balls or jets; ``B_Q`` None unless
        ``inertia``), or None (``cos θ`` not proved above :data:`COS_THETA_MIN`)."""
        tk = self.ev.tool(q, inertia=inertia)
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
                K = B * (dJx[k] * Ji)  # grouped as in mrforms6._forms6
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


# --------------------------------------------------------------------------- the search
class _Pencil6Batch:
    """The pencil test of a batch of joint boxes: ``λ_min(B) > μ`` iff ``B_Q − μ J_xᵀJ_x ≻ 0``.

    ``B = J_x⁻ᵀ B_Q J_x⁻¹`` in the coordinates x (eq. (3) with ``J_x = ∂x/∂q``), so by
    Sylvester's law of inertia the test needs no inverse, on boxes where ``J_x`` is proved
    regular (σ_min > 0, which :func:`lyapforce.plant.proof._pencil_many` requires): the
    forms of ``B_Q`` and ``J_x`` (their product ``J_xᵀJ_x`` formed once, when first needed)
    are those of :func:`lyapforce.plant.mrforms6.forms6_batch`.
    """

    __slots__ = ("M", "Jx", "B_centre", "_jtj")

    def __init__(self, M: mrforms.BForm, Jx: mrforms.BForm, B_centre: np.ndarray) -> None:
        self.M, self.Jx, self.B_centre, self._jtj = M, Jx, B_centre, None

    def sharpen_pencil(self, ns: Sequence[int], lam_lo: np.ndarray, lam_hi: np.ndarray,
                       targets: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
        """:func:`lyapforce.plant.mrforms.sharpen_pencil_many` for the boxes ``ns`` of the batch."""
        if self._jtj is None:
            self._jtj = self.Jx.T() @ self.Jx
        return mrforms.sharpen_pencil_many(self.M, self._jtj, self.B_centre, ns, (lam_lo, lam_hi), targets)


def _fmt(v: np.ndarray | Sequence[float]) -> str:
    return "(" + ", ".join(f"{float(c):.4g}" for c in v) + ")"


class _Arm6Plant:
    r"""A 6-joint arm on one IK branch over a pose box, searched in joint space.

    The plant interface of :func:`lyapforce.plant.proof._branch_and_bound` (``root_boxes``,
    ``centre``, ``contract``, ``enclose``, ``split_weights``). The root box ``Q0`` is proved to
    hold the branch's image of the pose box ``X`` by its faces (:func:`proven_pose_bounds`,
    step 1); a joint box whose ``x`` enclosure misses ``X`` holds no point of the image and is
    dropped.
    """

    coordinates = "joint"

    def __init__(self, arm: Arm6, branch: str, box: PoseBox, *, batched: bool = True) -> None:
        self.arm = arm
        self.branch = branch
        self.box = box
        self.pe = PoseEvaluator(arm)
        c = self.pe.ev.c
        #: second-order forms of many boxes at once (:meth:`enclose_many`), where the chain allows
        self.batched = bool(batched) and all(c.revolute) and c.R_frame is not None and all(
            np.array_equal(I, np.asarray(I).T) for I in c.inertia)
        self.form_failures = 0  # boxes whose forms failed (evaluated in balls instead)
        self.w_lo = np.asarray(box.lower, dtype=float)
        self.w_hi = np.asarray(box.upper, dtype=float)
        atol = tol_mod.JOINT_LIMIT_ATOL
        self.q_lo = arm.q_lower - atol
        self.q_hi = arm.q_upper + atol
        self.face_pieces = 0
        self.seed: np.ndarray | None = None  # q* of the reachability proof, set by root_boxes
        self.face_hit: tuple | None = None  # (joint, q, x) of the last face point found inside the box

    # -- the root box
    def _ik(self, x: np.ndarray, q_guess: np.ndarray | None) -> np.ndarray:
        try:
            return self.arm.ik(x, branch=self.branch, q_guess=q_guess)
        except RobotModelError as exc:
            raise ProofCoverageError(f"the pose box cannot be covered on the {self.branch!r} branch: {exc}") from None

    def _image_hull(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The branch's IK solutions at the centre and the 2⁶ corners of the pose box (a guide only)."""
        lo, hi = self.w_lo, self.w_hi
        centre = 0.5 * (lo + hi)
        q_c = self._ik(centre, None)
        qs = [q_c]
        for corner in itertools.product(*zip(lo, hi, strict=True)):
            x = np.array(corner)
            try:
                q = self.arm.ik(x, branch=self.branch, q_guess=q_c)
            except RobotModelError:
                continue  # the proof decides whether the box is covered, not the guide
            # the branch is continuous: take each revolute angle within π of the centre's
            # (the IK may return it shifted by 2π), when that stays within the joint limits
            near = q_c + np.mod(q - q_c + math.pi, 2 * math.pi) - math.pi
            q = np.where(self.arm._revolute & (near >= self.q_lo) & (near <= self.q_hi), near, q)
            qs.append(q)
        Qs = np.array(qs)
        return q_c, Qs.min(axis=0), Qs.max(axis=0)

    def x_enclosure(self, lo: np.ndarray, hi: np.ndarray) -> list[arb] | None:
        """``x = (p, L·φ)`` over the joint box: the jets' direct enclosure met with the mean-value
        form about the centre; None where ``cos θ`` is not proved above :data:`COS_THETA_MIN`."""
        n = 6
        Q = [hull(float(lo[i]), float(hi[i])) for i in range(n)]
        qc = 0.5 * (np.asarray(lo, dtype=float) + np.asarray(hi, dtype=float))
        out = self.pe._x_and_jx(jet(Q), inertia=False)
        pt = self.pe._x_and_jx([arb(float(v)) for v in qc], inertia=False)
        if out is None or pt is None:
            return None
        xs = []
        for i in range(6):
            mv = pt[0][i]
            for k in range(n):
                mv = mv + out[4].v[i, k] * (Q[k] - float(qc[k]))
            xv = out[0][i].v
            xs.append(mv.intersection(xv) if mv.overlaps(xv) else xv)
        return xs

    def seed_inside(self, q: np.ndarray) -> bool:
        """Hypothesis (iii) of the reachability proof: ``x(q)`` lies in the interior of the pose
        box (proved in ball arithmetic at the exact float ``q``)."""
        pt = self.pe._x_and_jx([arb(float(v)) for v in q], inertia=False)
        return pt is not None and all(
            down(pt[0][i]) > self.w_lo[i] and up(pt[0][i]) < self.w_hi[i] for i in range(6)
        )

    def _misses(self, lo: np.ndarray, hi: np.ndarray) -> bool:
        x = self.x_enclosure(lo, hi)
        return x is not None and any(
            not (up(x[i]) >= self.w_lo[i] and down(x[i]) <= self.w_hi[i]) for i in range(6)
        )

    def _face_clear(self, k: int, value: float, lo: np.ndarray, hi: np.ndarray, deadline: float) -> bool:
        """Prove that x({q_k = value} × the other five ranges) misses the pose box, piece by piece."""
        a0, b0 = lo.copy(), hi.copy()
        a0[k] = b0[k] = value
        stack = [(a0, b0)]
        min_w = 1e-6 * float(np.max(hi - lo))
        while stack:
            batch = [stack.pop() for _ in range(min(len(stack), BATCH if self.batched else 1))]
            self.face_pieces += len(batch)
            for (a, b), miss in zip(batch, self._misses_many(batch), strict=True):
                if miss:
                    continue
                if time.perf_counter() > deadline:
                    return False
                w = b - a
                w[k] = 0.0
                j = int(np.argmax(w))
                if w[j] < min_w:
                    q = 0.5 * (a + b)
                    self.face_hit = (k, q, self.arm.coords(q))
                    return False
                m = 0.5 * (a[j] + b[j])
                b1, a2 = b.copy(), a.copy()
                b1[j] = m
                a2[j] = m
                stack.append((a, b1))
                stack.append((a2, b))
        return True

    def _forms(self, boxes: Sequence[tuple[np.ndarray, np.ndarray]], *, full: bool) -> tuple[dict, np.ndarray, np.ndarray]:
        """:func:`lyapforce.plant.mrforms6.forms6_batch` over the boxes ``(lo, hi)``: ``(out, qc, h)``."""
        lo = np.array([b[0] for b in boxes], dtype=float).T
        hi = np.array([b[1] for b in boxes], dtype=float).T
        qc = 0.5 * (lo + hi)
        h = mrforms.half_widths(lo, hi, qc)
        return mrforms6.forms6_batch(self.pe.ev, qc, h, self.pe.R0t, float(self.arm.L), full=full), qc, h

    def _misses_many(self, pieces: list[tuple[np.ndarray, np.ndarray]]) -> list[bool]:
        """:meth:`_misses` of each piece: with ``batched``, ``x`` in second-order forms of all of
        them at once (:func:`lyapforce.plant.mrforms6.forms6_batch`, ``full=False``); a piece
        whose forms fail is decided by the ball enclosure."""
        if not self.batched:
            return [self._misses(a, b) for a, b in pieces]
        out, _qc, _h = self._forms(pieces, full=False)
        xm, xr = out["x"].enclosure_parts()
        xm, xr = xm[:, 0], xr[:, 0]
        good = out["ctx"].ok & np.all(np.isfinite(xm) & np.isfinite(xr), axis=0)
        x_lo, x_hi = mrforms._dn(xm - xr), mrforms._upn(xm + xr)
        miss = np.any((x_hi < self.w_lo[:, None]) | (x_lo > self.w_hi[:, None]), axis=0)
        return [bool(miss[n]) if good[n] else self._misses(a, b) for n, (a, b) in enumerate(pieces)]

    def root_boxes(self, deadline: float) -> list[tuple[np.ndarray, np.ndarray]]:
        """``[Q0]``: a joint box whose twelve faces map outside the pose box (hypothesis (i)),
        holding a seed ``q*`` with ``x(q*)`` in the interior of the box (hypothesis (iii));
        see :func:`proven_pose_bounds`."""
        q_c, qmin, qmax = self._image_hull()
        if not self.seed_inside(q_c):
            raise ProofCoverageError(
                f"{self.arm.name}: the {self.branch!r} branch's IK solution q = {_fmt(q_c)} at the pose box "
                "centre could not be proved (ball arithmetic) to map inside the box, so the box cannot be "
                "proved reachable on the branch. Check the box (is it flat, or the IK inaccurate there?)."
            )
        # one margin for every joint, a fraction of the largest span: a joint the box hardly
        # moves (a wrist joint) would otherwise get a face so near the image that proving it
        # clear of the pose box takes thousands of pieces
        span = float(np.max(qmax - qmin))
        for margin in (0.3, 0.6, 1.2):
            lo = np.maximum(qmin - margin * span - 0.002, self.q_lo)
            hi = np.minimum(qmax + margin * span + 0.002, self.q_hi)
            ok = all(self._face_clear(k, float(v), lo, hi, deadline) for k in range(6) for v in (lo[k], hi[k]))
            if ok and np.all(q_c >= lo) and np.all(q_c <= hi):
                self.seed = q_c
                return [(lo, hi)]
            if time.perf_counter() > deadline:
                raise ProofBudgetError(
                    f"{self.arm.name}: the time limit ran out while proving the {self.branch!r} branch's "
                    f"joint box ({self.face_pieces} face pieces checked, the faces not all proved to miss "
                    f"the pose box yet), before any bound; {BUDGET_HINT}."
                )
        hit = ""
        if self.face_hit is not None:
            k, qh, xh = self.face_hit
            xa = np.asarray(xh, dtype=float)
            if bool(np.all(xa >= self.w_lo) and np.all(xa <= self.w_hi)):
                hit = f" (the face of joint {k + 1} at q = {_fmt(qh)} maps to x = {_fmt(xh)} m, inside the box)"
            else:  # the piece's point lies outside, but no enclosure of the piece proved it (none found)
                hit = (f" (on the face of joint {k + 1}, a piece round q = {_fmt(qh)}, whose centre maps to "
                       f"x = {_fmt(xh)} m outside the box, could not be enclosed tightly enough to prove it "
                       "misses the box: the forms fail there, as they do near a singularity of J_x)")
        raise ProofCoverageError(
            f"{self.arm.name}: could not prove a joint box around the {self.branch!r} branch's solution "
            f"q = {_fmt(q_c)} whose faces all map outside the pose box{hit}, so neither the branch's image "
            "nor the reachability of every pose on the branch can be proved: part of the box may be out "
            "of reach on the branch, or the branch comes close to a joint limit, a singularity or another "
            "branch there. Shrink or move the box."
        )

    # -- joint boxes of the search
    def centre(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        q = 0.5 * (lo + hi)
        x = self.arm.coords(q)
        inside = bool(np.all(x >= self.w_lo) and np.all(x <= self.w_hi))
        return q, x, inside

    def contract(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Shrink the joint box to a box holding its configurations that map into the pose box
        (:meth:`_gauss_seidel`); None when it holds none."""
        return self._gauss_seidel(np.asarray(lo, dtype=float), np.asarray(hi, dtype=float), self.w_lo, self.w_hi)

    def contract_many(self, boxes: Sequence[tuple[np.ndarray, np.ndarray]]) -> list[tuple[np.ndarray, np.ndarray] | None]:
        """:meth:`contract` of each box; with ``batched``, on the second-order ``x`` forms of all of
        them at once.

        The form gives ``x(q) ∈ C + L (q − q_c)`` over the box, ``L`` its exact float linear
        coefficients and ``C`` the ball of its centre, quadratic part and remainder; a
        configuration mapping into the pose box ``X`` has ``L (q − q_c) ∈ X − C``, and one
        preconditioned Gauss-Seidel pass (``Y ≈ L⁻¹``, ``Y L`` in ball arithmetic) on that
        system with a point matrix bounds it, as :meth:`_gauss_seidel` does with the interval
        ``J_x``. A box whose form fails is contracted by :meth:`contract`.
        """
        if not self.batched or not boxes:
            return [self.contract(lo, hi) for lo, hi in boxes]
        out, qc, _h = self._forms(boxes, full=False)
        X = out["x"]
        cm, cr = X.enclosure_parts(mv=True)
        good = out["x_ok"] & np.all(np.isfinite(cm[:, 0]) & np.isfinite(cr[:, 0]), axis=0)
        res: list[tuple[np.ndarray, np.ndarray] | None] = []
        for n, (blo, bhi) in enumerate(boxes):
            Lf = X.m[:, 0, 1:7, n]
            if not good[n] or not np.all(np.isfinite(Lf)):
                res.append(self.contract(blo, bhi))
                continue
            try:
                Yf = np.linalg.inv(Lf)
            except np.linalg.LinAlgError:
                res.append(self.contract(blo, bhi))
                continue
            if not np.all(np.isfinite(Yf)):
                res.append(self.contract(blo, bhi))
                continue
            res.append(self._gauss_seidel_linear(np.asarray(blo, dtype=float), np.asarray(bhi, dtype=float),
                                                 qc[:, n], Lf, Yf, cm[:, 0, n], cr[:, 0, n]))
        return res

    def _gauss_seidel_linear(self, qlo: np.ndarray, qhi: np.ndarray, qc: np.ndarray, Lf: np.ndarray,
                             Yf: np.ndarray, cm: np.ndarray, cr: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """One preconditioned Gauss-Seidel pass on ``L dq ∈ X − C`` (:meth:`contract_many`)."""
        n = 6
        Y = arb_mat([[float(v) for v in row] for row in Yf])
        A = Y * arb_mat([[float(v) for v in row] for row in Lf])
        r = [hull(float(self.w_lo[i]), float(self.w_hi[i])) - arb(float(cm[i]), float(cr[i])) for i in range(n)]
        Yr = Y * arb_mat([[v] for v in r])
        b = [Yr[k, 0] for k in range(n)]
        dq = [hull(float(qlo[k]), float(qhi[k])) - float(qc[k]) for k in range(n)]
        return _gauss_seidel_pass(A, b, dq, qlo, qhi, qc)

    def _gauss_seidel(self, qlo: np.ndarray, qhi: np.ndarray, xlo: np.ndarray,
                      xhi: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """A joint box holding every configuration of ``[qlo, qhi]`` that maps into the pose box
        ``[xlo, xhi]``: one preconditioned Gauss-Seidel pass on ``x(q) = x(q_c) + J̄ (q − q_c)``
        with ``J̄`` in the enclosure of ``J_x`` over the joint box (as
        :meth:`lyapforce.plant.proof._ChainPlant.contract`); None when there is none."""
        n = 6
        Q = [hull(float(qlo[i]), float(qhi[i])) for i in range(n)]
        qc = 0.5 * (qlo + qhi)
        out = self.pe._x_and_jx(jet(Q), inertia=False)
        pt = self.pe._x_and_jx([arb(float(v)) for v in qc], inertia=False)
        if out is None or pt is None:
            return qlo, qhi
        xc = pt[0]
        # J_x over the box: the direct enclosure met with its mean-value form
        JQ = out[4].v
        mv = pt[4]
        for k in range(n):
            mv = mv + out[4].d[k] * (Q[k] - float(qc[k]))
        JQ = _intersect(JQ, mv)
        Jm = np.array([[float(pt[4][i, j].mid()) for j in range(n)] for i in range(n)])
        try:
            Yf = np.linalg.inv(Jm)
        except np.linalg.LinAlgError:
            return qlo, qhi
        if not np.all(np.isfinite(Yf)):
            return qlo, qhi
        Y = arb_mat([[float(v) for v in row] for row in Yf])
        A = Y * JQ
        r = [hull(float(xlo[i]), float(xhi[i])) - xc[i] for i in range(n)]
        Yr = Y * arb_mat([[v] for v in r])
        b = [Yr[k, 0] for k in range(n)]
        return _gauss_seidel_pass(A, b, [Q[k] - float(qc[k]) for k in range(n)], qlo, qhi, qc)

    def enclose(self, lo: np.ndarray, hi: np.ndarray) -> _Enclosure | str | None:
        """Enclosures over the joint box (:meth:`PoseEvaluator.enclose`); ``"outside"`` if its
        ``x`` misses the pose box, None if ``J_x`` may be singular (or ``cos θ`` is unproved)."""
        e = self.pe.enclose(lo, hi)
        if e is None:
            return None
        inside = True
        for i in range(6):
            if not (up(e.x[i]) >= self.w_lo[i] and down(e.x[i]) <= self.w_hi[i]):
                return "outside"
            inside = inside and down(e.x[i]) >= self.w_lo[i] and up(e.x[i]) <= self.w_hi[i]
        return _Enclosure(B=e.B, D=e.D, J=e.Jx, q_centre=0.5 * (lo + hi), B_mv=e.B_mv, J_mv=e.J_mv,
                          maps_inside=inside)

    def enclose_many(self, boxes: Sequence[tuple[np.ndarray, np.ndarray]]) -> list[_Enclosure | str | None]:
        """:meth:`enclose` of each box, in second-order forms of all of them at once.

        With ``batched``, ``x``, ``J_x``, ``B`` and ``∂B/∂x_i`` come from
        :func:`lyapforce.plant.mrforms6.forms6_batch` (second-order forms in the six joint
        variables, midpoint-radius numpy arithmetic with every rounding error bounded): on a
        UR5 joint box of half-width 2.5 mrad the ``∂B/∂x`` enclosure's radius is 1.2 times the
        true half-spread (1.4 before the inverse kept the signs of its products and ∂B/∂x was regrouped), against about 130 times for the first-order balls of :meth:`enclose`.
        A box whose forms fail (a value out of range, an inverse or ``cos θ > COS_THETA_MIN``
        not proved) gets no enclosure and is split (the first-order balls are wider still);
        one whose ``x`` form misses the pose box is ``"outside"``. Every enclosure holds its
        quantity for every configuration of its box.
        """
        if not self.batched or not boxes:
            return [self.enclose(lo, hi) for lo, hi in boxes]
        out, qc, h = self._forms(boxes, full=True)
        parts = {k: (out[k].enclosure_parts(), out[k].enclosure_parts(mv=True)) for k in ("B", "Jx")}
        Dparts = [F.enclosure_parts() for F in out["D"]]
        xm, xr = out["x"].enclosure_parts()
        xm, xr = xm[:, 0], xr[:, 0]
        x_good = out["x_ok"] & np.all(np.isfinite(xm) & np.isfinite(xr), axis=0)
        x_lo, x_hi = mrforms._dn(xm - xr), mrforms._upn(xm + xr)
        miss = x_good & np.any((x_hi < self.w_lo[:, None]) | (x_lo > self.w_hi[:, None]), axis=0)
        inside = x_good & np.all((x_lo >= self.w_lo[:, None]) & (x_hi <= self.w_hi[:, None]), axis=0)
        good = out["ctx"].ok & x_good
        for arr in [a for v in parts.values() for pr in v for a in pr] + [a for pr in Dparts for a in pr]:
            good &= np.all(np.isfinite(arr).reshape(-1, len(boxes)), axis=0)
        res: list[_Enclosure | str | None] = []
        pencil = _Pencil6Batch(out["M"], out["Jx"], parts["B"][1][0])
        # λ(B) and σ_min(J_x) of every box at once, as the per-box ball bounds would give them
        lam_lo, lam_hi = mrforms.form_eig_bounds(out["B"], parts["B"])
        sig = mrforms.form_sigma_bounds(out["Jx"], parts["Jx"])
        # the smaller of two relaxations of φ (28): the Frobenius one and ‖[D_1 … D_6]‖₂
        phi_f = np.minimum(mrforms.phi_frobenius_many(Dparts), mrforms.phi_stack_many(Dparts))
        for n in range(len(boxes)):
            if miss[n]:
                res.append("outside")
                continue
            if not good[n]:
                # the forms fail on this box (too wide for them, or J_x not proved regular):
                # the first-order balls are wider still, so the box is split (no enclosure)
                self.form_failures += 1
                res.append(None)
                continue
            steps = [arb(0.0, float(h[k, n])) for k in range(6)]

            def mat(mr: tuple, n: int = n) -> arb_mat:
                return mrforms._arb_matrix(mr[0][:, :, n], mr[1][:, :, n])

            def mv(name: str, n: int = n, steps: list = steps) -> tuple:
                F = out[name]
                return (mat(parts[name][1]), [mrforms._arb_matrix(F.m[:, :, 1 + k, n], None) for k in range(6)],
                        steps)

            res.append(_Enclosure(
                B=mat(parts["B"][0]), D=tuple(mat(d) for d in Dparts), J=mat(parts["Jx"][0]),
                q_centre=qc[:, n].copy(), B_mv=mv("B"), J_mv=mv("Jx"), maps_inside=bool(inside[n]),
                pencil=_GroupPencil(pencil, n),
                lam_bounds=(float(lam_lo[n]), float(lam_hi[n])), sigma_lb=float(sig[n]), phi_frob=float(phi_f[n]),
            ))
        return res

    def split_weights(self, enc: _Enclosure | None, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Edge lengths weighted by how far each joint moves x."""
        if enc is None:
            return hi - lo
        Jm = np.array([[float(enc.J[i, j].mid()) for j in range(6)] for i in range(6)])
        return (hi - lo) * (np.linalg.norm(Jm, axis=0) + 1e-3)


def _pose_text(box: PoseBox) -> str:
    ws = box.workspace
    c = box.coordinates
    return (f"p in {list(ws.lower)} .. {list(ws.upper)} m × φ in {list(box.orientation_lower)} .. "
            f"{list(box.orientation_upper)} rad around R₀ = {list(c.reference_orientation)} (rotation vector), "
            f"L = {c.length_scale:g} m")


def proven_pose_bounds(
    arm: Arm6,
    box: PoseBox,
    options: ProofSettings | None = None,
    *,
    sampled: BoundsResult | None = None,
    attained: Sequence[float] | None = None,
    **settings: Any,
) -> ProvenBounds:
    r"""Prove λ_m, λ_M (37), Φ (28) of the 6×6 B and a lower bound of σ_min(J_x) over a pose box.

    The proof, for one IK branch (``box.workspace.branch``) over the pose box ``X`` (position
    box × orientation box of φ, in ``x = (p, L·φ)``), is the 3-joint proof of
    :mod:`lyapforce.plant.proof` with ``x = h(q)`` in place of the forward kinematics:

    1. **The branch's image, enclosed.** A joint box ``Q0`` is built around the branch's IK
       solutions at the box's centre and 2⁶ corners (a guide only), with one margin for every
       joint, and *proved* to contain the whole image ``q_b(X)``: ``x`` of each of its twelve
       faces misses ``X`` (ball arithmetic on face pieces, bisected until each is excluded), and
       it holds the seed ``q*`` (the IK at the centre) with ``x(q*)`` proved inside ``X``.
       Hypotheses (i)–(iii) of the 3-joint proof's reachability argument then hold (σ_min(J_x)
       is proved positive on every kept box), and that argument uses nothing of the dimension:
       every pose of the box has an IK solution in ``Q0``, every such solution satisfies the
       bounds, and the branch's solution, continued from the IK at the centre, stays in ``Q0``
       (the one modelling assumption: a branch is a continuous IK solution over the box).
       ``Q0`` is clipped to the joint limits.
    2. **Plant quantities over joint boxes** (:func:`enclose_pose`): the search bisects ``Q0``,
       drops boxes whose ``x`` enclosure misses ``X`` (or that the Gauss-Seidel contraction
       empties), and bounds the others; a box reaching a configuration where ``J_x`` may be
       singular, or where ``cos |φ| > COS_THETA_MIN`` is not proved, is split.
    3. **Eigenvalues and norms**: λ(B) by :func:`lyapforce.plant.intervals._eig_bounds_mv`, σ_min(J_x)
       by :func:`lyapforce.plant.intervals._sigma_min_lb_mv`, and ``φ ≤ ‖[vec D_1 … vec D_6]‖₂``
       (the Frobenius bound) and, where that is not enough, the 3-joint proof's covering of the
       sphere carried to S⁵ (:func:`lyapforce.plant.mrforms.phi_covering_nd`), Φ = e_max φ. The branch and bound, stopping rule and partial results are
       :func:`lyapforce.plant.proof._branch_and_bound`'s.

    ``branch = "worst"`` proves every branch the sampled estimate keeps (those the IK finds at
    the centre that reach every sampled pose), each as above, and returns the worst case — a
    chosen set of branches, not one proved complete (as for the 3-joint proof).

    Parameters
    ----------
    arm : Arm6
        The 6-joint arm (re-expressed in ``box.coordinates`` when its own differ).
    box : PoseBox
        The pose box; its workspace's ``e_max`` (m, in x) and ``branch`` are used.
    options : ProofSettings, optional
        Gap target and budgets (``workers`` is not used: the branches run one after the other).
    sampled : BoundsResult, optional
        The sampled estimate on the same box and branch
        (:func:`lyapforce.plant.bounds.compute_pose_bounds`; computed when omitted and
        ``run_sampled``).
    attained : sequence of 4 floats, optional
        As for :func:`lyapforce.plant.proof.proven_bounds` (a stopping rule only).
    **settings
        Fields of :class:`~lyapforce.plant.proof.ProofSettings`, each overriding ``options``.

    Returns
    -------
    ProvenBounds
        With ``pose`` (the coordinates and the pose box, as the sampled 6-DOF result's
        ``coordinates``) and ``coordinates = "joint"``; ``sigma_min_J`` is σ_min(J_x), m/rad.

    Raises
    ------
    SpecError
        A bad budget, or a pose box whose φ reaches ``acos(COS_THETA_MIN)``.
    ProofCoverageError
        The branch's image of the box could not be proved (a face of ``Q0`` not proved to miss
        the box), or the IK misses the centre.
    ProofSingularError
        σ_min(J_x) cannot be bounded away from 0 (names the point).
    ProofBudgetError
        A budget ran out first; ``.partial`` holds the valid bounds proved so far.
    """
    opts = merged_options(ProofSettings, options, settings, owner="proven_pose_bounds")
    t0 = time.perf_counter()
    if not isinstance(arm, Arm6):
        raise SpecError("robot.dof", f"proven 6-DOF bounds need a 6-joint arm (dof = 6), got {type(arm).__name__}.")
    if not isinstance(box, PoseBox):
        raise SpecError("workspace", f"expected a PoseBox, got {type(box).__name__}.")
    check_budget(opts.tol, opts.time_limit, opts.max_boxes)
    if arm.coordinates != box.coordinates:
        arm = arm.with_coordinates(box.coordinates)
    far = [max(abs(a), abs(b)) for a, b in zip(box.orientation_lower, box.orientation_upper, strict=True)]
    reach = math.sqrt(sum(v * v for v in far))
    limit = math.acos(COS_THETA_MIN)
    if reach >= limit:
        raise SpecError(
            "workspace.orientation_box",
            f"reaches |φ| = {reach:.6g} rad at φ = {_fmt(far)} rad; proven 6-DOF bounds need every φ of the box "
            f"below {limit:.4g} rad (cos |φ| > {COS_THETA_MIN:g}, where the log of the rotation is enclosed). "
            "Shrink the orientation box or choose R₀ nearer the task's orientations.",
        )
    ws = box.workspace
    if ws.branch == WORST:
        return _worst6(arm, box, opts, t0)
    if ws.branch not in arm.branch_names:
        raise RobotModelError(
            f"{arm.name} with six joints has no inverse-kinematics branch {ws.branch!r}; its branches are "
            f"{', '.join(arm.branch_names)} (or {WORST!r})."
        )
    if sampled is None and opts.run_sampled:
        sampled = compute_pose_bounds(arm, box, show_progress=False)
    plant = _Arm6Plant(arm, ws.branch, box, batched=_check_engine(opts.engine) == "batched")
    s = _Search(robot=arm, plant=plant, ws=ws, tol=_check_tol(opts.tol), t0=t0, x_inf=None, ball_inside=None,
                batch=BATCH if plant.batched else 1)
    _seed_attained(s, sampled, False, attained)
    pose = coordinates_document(arm, box)

    def note() -> str:
        return (f"6-DOF: pose box {_pose_text(box)}; σ_min(J) is σ_min(J_x) (m/rad); the branch's image is "
                f"proved to lie in the initial joint box as in the 3-joint proof (its twelve faces map outside "
                f"the pose box, {plant.face_pieces} face pieces checked); Φ is bounded by the Frobenius norm "
                "of ∂B/∂x and, where that is not enough, by a covering of the sphere of directions e in six "
                "dimensions")

    try:
        leaves = _branch_and_bound(s, opts.max_boxes, float(opts.time_limit))
    except ProofBudgetError as exc:
        if exc.partial is not None:  # the message already quotes the partial bounds
            exc.partial = dataclasses.replace(exc.partial, pose=pose, notes=(*exc.partial.notes, note()),
                                              face_pieces=plant.face_pieces)
        raise
    result = _assemble(s, leaves)
    return dataclasses.replace(result, pose=pose, notes=(*result.notes, note()))


def _worst6(arm: Arm6, box: PoseBox, opts: ProofSettings, t0: float) -> ProvenBounds:
    """``branch = "worst"``: each branch the sampled estimate keeps, proved in turn; the worst case."""
    ws = box.workspace
    sampled = compute_pose_bounds(arm, box, show_progress=False) if opts.run_sampled else None
    if sampled is not None:
        names = [b.name for b in sampled.branches]
        missed = list(sampled.unreachable_branches)
    else:
        names = list(arm.ik_solutions(0.5 * (np.asarray(box.lower) + np.asarray(box.upper))))
        missed = []
    if not names:
        raise ProofCoverageError(f"{arm.name}: no IK branch reaches the whole pose box; shrink or move it.")
    floor = None
    if sampled is not None and sampled.lambda_min is not None:
        floor = (sampled.lambda_min, sampled.lambda_max, sampled.phi / ws.e_max, sampled.sigma_min_J)
    parts: list[ProvenBounds] = []
    partials: list[ProvenBounds] = []
    out_of_budget: list[str] = []
    per_branch = float(opts.time_limit) / len(names)
    for k, b in enumerate(names):
        left = min(float(opts.time_limit) - (time.perf_counter() - t0), per_branch * (k + 1) - (time.perf_counter() - t0))
        left = max(left, 1e-3)
        sub = dataclasses.replace(box, workspace=dataclasses.replace(ws, branch=b))
        own = next((bb for bb in sampled.branches if bb.name == b), None) if sampled is not None else None
        try:
            parts.append(proven_pose_bounds(
                arm, sub, dataclasses.replace(opts, time_limit=left, max_boxes=max(1, opts.max_boxes // len(names))),
                sampled=_branch_result(sampled, own, sub) if own is not None else None, attained=floor,
            ))
        except ProofBudgetError as exc:
            out_of_budget.append(b)
            if exc.partial is not None:
                partials.append(exc.partial)
    pose = coordinates_document(arm, box)
    if out_of_budget:
        msg = (f"{arm.name}: the budget ran out on branch(es) {', '.join(out_of_budget)} before every bound "
               f"was within {100 * opts.tol:g} % of the attained value; {BUDGET_HINT}.")
        combined = None
        if len(partials) == len(out_of_budget):
            combined = dataclasses.replace(_worst_case(parts + partials, names, ws, t0, missed), pose=pose)
        raise ProofBudgetError(msg, partial=combined)
    return dataclasses.replace(_worst_case(parts, names, ws, t0, missed), pose=pose)


def _branch_result(sampled: BoundsResult, own: Any, box: PoseBox) -> BoundsResult:
    """The sampled result of one branch (its extremes) as a :class:`BoundsResult` for the search."""
    return dataclasses.replace(
        sampled, lambda_min=own.lambda_min, lambda_max=own.lambda_max, phi=own.phi,
        sigma_min_J=own.sigma_min_J, lambda_min_at=own.lambda_min_at, lambda_max_at=own.lambda_max_at,
        phi_at=own.phi_at, sigma_min_J_at=own.sigma_min_J_at, branches=(own,), workspace=box.workspace,
    )
