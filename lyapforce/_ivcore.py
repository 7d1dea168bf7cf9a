r"""Compiled interval kernel of a 3-joint arm's kinematics and ``B_Q``, for :mod:`lyapforce.proof`.

The same formulas as :meth:`lyapforce._intervals.ChainEvaluator.evaluate` (``p``, ``J``,
``∂J/∂q``, ``B_Q``, ``∂B_Q/∂q`` over a joint box; see that module for the equations),
compiled with numba and evaluated in floating-point **interval** arithmetic: each quantity is
a pair ``(lo, hi)`` of floats.

Outward rounding, explicitly. IEEE 754 round-to-nearest gives the exact result of one
``+``, ``−`` or ``×`` of two floats to within half an ulp, so after every operation the
lower end is moved down and the upper end up by one ulp (``np.nextafter``), which then
encloses the exact result (also for subnormal results, where ``+``/``−`` are exact and ``×``
errs by at most half the subnormal spacing). The step is taken branch-free by the
predecessor/successor bounds of Rump, Zimmermann, Boldo & Melquiond (2009), which move a
float by one or two ulps (``np.nextafter`` is a function call, 10× slower here); a
non-finite result (never met for an arm's magnitudes) makes the enclosure non-finite, which
the proof treats as "not bounded". A product of intervals takes the outward-rounded minimum
and maximum of the four end products. Only ``+``, ``−``, ``×`` occur: no division, no square root, no transcendental
function.

Transcendental functions: the enclosures of ``sin q_k`` and ``cos q_k`` over the joint
intervals are *inputs*, computed by python-flint's ``arb`` (rigorous, a few calls per box
from Python) — the kernel does not rest on the accuracy of any libm. The model's constants
(joint placements, axes, link inertias, masses, armature) are the same floats that the arb
path converts exactly, and enter as degenerate intervals.

Status: a first step of a compiled proof core, **not yet used** by :mod:`lyapforce.proof`.
Its enclosures are checked against the arb path and Pinocchio (tests/test_proof_ivcore.py),
but in this array style (a small temporary array per operation) one evaluation costs about
as much as the arb path (0.3–0.6 ms against 0.56 ms, the time going to allocations, ~100 ns
each, not to the arithmetic, ~1.5 ns an interval product), and turning its 75 intervals
back into arb balls costs another ~0.15 ms. Paying off needs an allocation-free kernel and
the rest of a box's work (operational-space B and D_i, eigenvalue bounds, the Φ covering)
in the same float intervals.

Cold compile: the kernel is compiled once per installation (``cache=True``);
:func:`compile_seconds` reports the time a cold compile took in this process (0 when the
cache was warm).
"""

from __future__ import annotations

import time

import numpy as np
from numba import njit

__all__ = ["ChainKernel", "compile_seconds"]

_COMPILE_SECONDS = 0.0

_INF = np.inf


#: Rump, Zimmermann, Boldo & Melquiond (2009), "Computing predecessor and successor in
#: rounding to nearest", BIT 49, Theorem 2.2: with ``e = fl(fl(φ|c|) + η)``,
#: ``φ = 2⁻⁵³(1 + 2⁻⁵²)`` and ``η = 2⁻¹⁰⁷⁴``, ``fl(c − e) ≤ pred(c)`` and ``fl(c + e) ≥ succ(c)``
#: for every finite float c: a branch-free step of at least one ulp outwards.
_PHI = 2.0**-53 * (1.0 + 2.0**-52)
_ETA = 2.0**-1074


@njit(cache=True, inline="always")
def _dn(x: float) -> float:
    return x - (_PHI * abs(x) + _ETA)


@njit(cache=True, inline="always")
def _upr(x: float) -> float:
    return x + (_PHI * abs(x) + _ETA)


@njit(cache=True)
def _add(out, a, b):  # noqa: ANN001, ANN202 - (..., 2) interval arrays, elementwise
    fa = a.reshape(-1, 2)
    fb = b.reshape(-1, 2)
    fo = out.reshape(-1, 2)
    for i in range(fa.shape[0]):
        fo[i, 0] = _dn(fa[i, 0] + fb[i, 0])
        fo[i, 1] = _upr(fa[i, 1] + fb[i, 1])


@njit(cache=True)
def _sub(out, a, b):  # noqa: ANN001, ANN202
    fa = a.reshape(-1, 2)
    fb = b.reshape(-1, 2)
    fo = out.reshape(-1, 2)
    for i in range(fa.shape[0]):
        lo = _dn(fa[i, 0] - fb[i, 1])
        hi = _upr(fa[i, 1] - fb[i, 0])
        fo[i, 0] = lo
        fo[i, 1] = hi


@njit(cache=True, inline="always")
def _mul1(alo: float, ahi: float, blo: float, bhi: float) -> tuple[float, float]:
    p1 = alo * blo
    p2 = alo * bhi
    p3 = ahi * blo
    p4 = ahi * bhi
    return _dn(min(min(p1, p2), min(p3, p4))), _upr(max(max(p1, p2), max(p3, p4)))


@njit(cache=True, inline="always")
def _fma1(acc_lo: float, acc_hi: float, alo: float, ahi: float, blo: float, bhi: float):  # noqa: ANN202
    """acc + a·b, each step rounded outwards."""
    lo, hi = _mul1(alo, ahi, blo, bhi)
    return _dn(acc_lo + lo), _upr(acc_hi + hi)


@njit(cache=True)
def _scale(out, a, s):  # noqa: ANN001, ANN202 - a (..., 2) times the interval s (2,)
    fa = a.reshape(-1, 2)
    fo = out.reshape(-1, 2)
    for i in range(fa.shape[0]):
        lo, hi = _mul1(fa[i, 0], fa[i, 1], s[0], s[1])
        fo[i, 0] = lo
        fo[i, 1] = hi


@njit(cache=True)
def _mm(A, B):  # noqa: ANN001, ANN202 - (n, m, 2) @ (m, k, 2)
    n, m, k = A.shape[0], A.shape[1], B.shape[1]
    C = np.zeros((n, k, 2))
    for i in range(n):
        for j in range(k):
            lo, hi = 0.0, 0.0
            for t in range(m):
                lo, hi = _fma1(lo, hi, A[i, t, 0], A[i, t, 1], B[t, j, 0], B[t, j, 1])
            C[i, j, 0] = lo
            C[i, j, 1] = hi
    return C


@njit(cache=True)
def _mv(A, v):  # noqa: ANN001, ANN202 - (3, 3, 2) @ (3, 2)
    out = np.zeros((3, 2))
    for i in range(3):
        lo, hi = 0.0, 0.0
        for t in range(3):
            lo, hi = _fma1(lo, hi, A[i, t, 0], A[i, t, 1], v[t, 0], v[t, 1])
        out[i, 0] = lo
        out[i, 1] = hi
    return out


@njit(cache=True)
def _tr(A):  # noqa: ANN001, ANN202
    out = np.empty((A.shape[1], A.shape[0], 2))
    for i in range(A.shape[0]):
        for j in range(A.shape[1]):
            out[j, i, 0] = A[i, j, 0]
            out[j, i, 1] = A[i, j, 1]
    return out


@njit(cache=True)
def _cross(a, b):  # noqa: ANN001, ANN202 - (3, 2) × (3, 2), as a[1]b[2] − a[2]b[1], ...
    out = np.empty((3, 2))
    for i in range(3):
        j, k = (i + 1) % 3, (i + 2) % 3
        lo1, hi1 = _mul1(a[j, 0], a[j, 1], b[k, 0], b[k, 1])
        lo2, hi2 = _mul1(a[k, 0], a[k, 1], b[j, 0], b[j, 1])
        out[i, 0] = _dn(lo1 - hi2)
        out[i, 1] = _upr(hi1 - lo2)
    return out


@njit(cache=True)
def _vadd(a, b):  # noqa: ANN001, ANN202
    out = np.empty_like(a)
    _add(out, a, b)
    return out


@njit(cache=True)
def _vsub(a, b):  # noqa: ANN001, ANN202
    out = np.empty_like(a)
    _sub(out, a, b)
    return out


@njit(cache=True)
def _dpoint(k, a, body, ow, zw, sup, rev):  # noqa: ANN001, ANN202
    """∂a/∂q_k for a point a attached to body."""
    if not sup[k, body]:
        return np.zeros((3, 2))
    if rev[k]:
        return _cross(zw[k], _vsub(a, ow[k]))
    return zw[k].copy()


@njit(cache=True)
def _dvector(k, v, body, zw, sup, rev):  # noqa: ANN001, ANN202
    if not sup[k, body] or not rev[k]:
        return np.zeros((3, 2))
    return _cross(zw[k], v)


@njit(cache=True)
def _cols(cols):  # noqa: ANN001, ANN202 - (ncols, 3, 2) -> (3, ncols, 2)
    out = np.empty((3, cols.shape[0], 2))
    for c in range(cols.shape[0]):
        for i in range(3):
            out[i, c, 0] = cols[c, i, 0]
            out[i, c, 1] = cols[c, i, 1]
    return out


@njit(cache=True)
def _evaluate(sc, qv, parent, rev, sup, R_place, p_place, axis, K, K2, lever, inertia, mass,
              armature, frame_joint, p_frame):  # noqa: ANN001, ANN202
    eye = np.zeros((3, 3, 2))
    for i in range(3):
        eye[i, i, 0] = 1.0
        eye[i, i, 1] = 1.0
    Rw = np.zeros((3, 3, 3, 2))
    ow = np.zeros((3, 3, 2))
    zw = np.zeros((3, 3, 2))
    for i in range(3):
        par = parent[i]
        if par < 0:
            Rpar = eye
            opar = np.zeros((3, 2))
        else:
            Rpar = Rw[par]
            opar = ow[par]
        Rpre = _mm(Rpar, R_place[i])
        o = _vadd(opar, _mv(Rpar, p_place[i]))
        z = _mv(Rpre, axis[i])
        if rev[i]:
            s = sc[i, 0]
            omc = np.empty(2)
            omc[0] = _dn(1.0 - sc[i, 1, 1])
            omc[1] = _upr(1.0 - sc[i, 1, 0])
            Ks = np.empty((3, 3, 2))
            _scale(Ks, K[i], s)
            K2c = np.empty((3, 3, 2))
            _scale(K2c, K2[i], omc)
            Rj = _vadd(_vadd(eye, Ks), K2c)
            Rw[i] = _mm(Rpre, Rj)
        else:
            Rw[i] = Rpre
            zq = np.empty((3, 2))
            _scale(zq, z, qv[i])
            o = _vadd(o, zq)
        ow[i] = o
        zw[i] = z
    f = frame_joint
    p = _vadd(ow[f], _mv(Rw[f], p_frame))
    Jc = np.zeros((3, 3, 2))
    for k in range(3):
        Jc[k] = _dpoint(k, p, f, ow, zw, sup, rev)
    J = _cols(Jc)
    dJ = np.zeros((3, 3, 3, 2))
    for m in range(3):
        cols = np.zeros((3, 3, 2))
        for k in range(3):
            if not sup[k, f]:
                continue
            dz = np.zeros((3, 2)) if m == k else _dvector(m, zw[k], k, zw, sup, rev)
            if rev[k]:
                do = np.zeros((3, 2)) if m == k else _dpoint(m, ow[k], k, ow, zw, sup, rev)
                cols[k] = _vadd(_cross(dz, _vsub(p, ow[k])), _cross(zw[k], _vsub(Jc[m], do)))
            else:
                cols[k] = dz
        dJ[m] = _cols(cols)
    M = np.zeros((3, 3, 2))
    dM = np.zeros((3, 3, 3, 2))
    for j in range(3):
        cm = _vadd(ow[j], _mv(Rw[j], lever[j]))
        Jv_cols = np.zeros((3, 3, 2))
        Jw_cols = np.zeros((3, 3, 2))
        for k in range(3):
            Jv_cols[k] = _dpoint(k, cm, j, ow, zw, sup, rev)
            if sup[k, j] and rev[k]:
                Jw_cols[k] = zw[k]
        Jv = _cols(Jv_cols)
        Jw = _cols(Jw_cols)
        Iw = _mm(_mm(Rw[j], inertia[j]), _tr(Rw[j]))
        Jvt = _tr(Jv)
        Jwt = _tr(Jw)
        IJw = _mm(Iw, Jw)
        term = np.empty((3, 3, 2))
        _scale(term, _mm(Jvt, Jv), mass[j])
        M = _vadd(M, _vadd(term, _mm(Jwt, IJw)))
        for m in range(3):
            if not sup[m, j]:
                continue
            dcm = Jv_cols[m]
            dJv_cols = np.zeros((3, 3, 2))
            dJw_cols = np.zeros((3, 3, 2))
            for k in range(3):
                if not sup[k, j]:
                    continue
                dz = np.zeros((3, 2)) if m == k else _dvector(m, zw[k], k, zw, sup, rev)
                if rev[k]:
                    do = np.zeros((3, 2)) if m == k else _dpoint(m, ow[k], k, ow, zw, sup, rev)
                    dJv_cols[k] = _vadd(_cross(dz, _vsub(cm, ow[k])), _cross(zw[k], _vsub(dcm, do)))
                    dJw_cols[k] = dz
                else:
                    dJv_cols[k] = dz
            dJv = _cols(dJv_cols)
            dJw = _cols(dJw_cols)
            t1 = _mm(_tr(dJv), Jv)
            t2 = _mm(_tr(dJw), IJw)
            sym = np.empty((3, 3, 2))
            _scale(sym, _vadd(t1, _tr(t1)), mass[j])
            acc = _vadd(_vadd(sym, t2), _tr(t2))
            if rev[m]:
                Zm = np.zeros((3, 3, 2))
                z = zw[m]
                # skew(z) = [[0, -z2, z1], [z2, 0, -z0], [-z1, z0, 0]]
                Zm[0, 1, 0], Zm[0, 1, 1] = -z[2, 1], -z[2, 0]
                Zm[0, 2] = z[1]
                Zm[1, 0] = z[2]
                Zm[1, 2, 0], Zm[1, 2, 1] = -z[0, 1], -z[0, 0]
                Zm[2, 0, 0], Zm[2, 0, 1] = -z[1, 1], -z[1, 0]
                Zm[2, 1] = z[0]
                dIw = _vsub(_mm(Zm, Iw), _mm(Iw, Zm))
                acc = _vadd(acc, _mm(_mm(Jwt, dIw), Jw))
            dM[m] = _vadd(dM[m], acc)
    for i in range(3):
        M[i, i, 0] = _dn(M[i, i, 0] + armature[i])
        M[i, i, 1] = _upr(M[i, i, 1] + armature[i])
    return p, J, dJ, M, dM


def _pt(a: np.ndarray) -> np.ndarray:
    """A float array as degenerate intervals (..., 2)."""
    a = np.asarray(a, dtype=float)
    return np.stack([a, a], axis=-1)


class ChainKernel:
    """The compiled kernel bound to one :class:`lyapforce._intervals.Chain`.

    Parameters
    ----------
    chain : Chain
        The arm's parameters (read from Pinocchio).
    """

    def __init__(self, chain) -> None:  # noqa: ANN001 - _intervals.Chain
        from ._intervals import _np_skew

        c = chain
        self.parent = np.array(c.parent, dtype=np.int64)
        self.rev = np.array(c.revolute, dtype=np.bool_)
        sup = np.zeros((3, 3), dtype=np.bool_)
        for j in range(3):
            for k in c.support(j):
                sup[k, j] = True
        self.sup = sup
        self.R_place = _pt(np.array(c.R_place))
        self.p_place = _pt(np.array(c.p_place))
        self.axis = _pt(np.array(c.axis))
        self.K = _pt(np.array([_np_skew(a) for a in c.axis]))
        self.K2 = _pt(np.array([_np_skew(a) @ _np_skew(a) for a in c.axis]))
        self.lever = _pt(np.array(c.lever))
        self.inertia = _pt(np.array(c.inertia))
        self.mass = _pt(np.array(c.mass))
        self.armature = np.array(c.armature, dtype=float)
        self.frame_joint = int(c.frame_joint)
        self.p_frame = _pt(np.array(c.p_frame))

    def evaluate(self, sc: np.ndarray, qv: np.ndarray) -> tuple[np.ndarray, ...]:
        """``(p, J, dJ, M, dM)`` as interval arrays (last axis ``(lo, hi)``).

        Parameters
        ----------
        sc : (3, 2, 2) ndarray
            ``sc[k, 0]``, ``sc[k, 1]``: enclosures ``(lo, hi)`` of ``sin q_k``, ``cos q_k``
            over the joint box (rigorous, e.g. from arb).
        qv : (3, 2) ndarray
            The joint box (used by prismatic joints).
        """
        global _COMPILE_SECONDS
        t0 = time.perf_counter()
        first = not _evaluate.signatures
        out = _evaluate(sc, qv, self.parent, self.rev, self.sup, self.R_place, self.p_place,
                        self.axis, self.K, self.K2, self.lever, self.inertia, self.mass,
                        self.armature, self.frame_joint, self.p_frame)
        if first:
            _COMPILE_SECONDS = time.perf_counter() - t0
        return out


def compile_seconds() -> float:
    """Seconds the first call of the kernel took in this process (compile or cache load)."""
    return _COMPILE_SECONDS
