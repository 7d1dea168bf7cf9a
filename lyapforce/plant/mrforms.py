r"""Batched second-order forms in midpoint-radius arithmetic (numpy), for :mod:`lyapforce.plant.proof`.

The proof's hot path evaluates, on every joint box, the chain's ``J``, ``B_Q``, ``∂J/∂q``,
``∂B_Q/∂q`` and then ``B`` and ``D_i = ∂B/∂x_i`` in second-order Taylor forms
(:class:`lyapforce.plant.intervals.QMat`, python-flint ``arb`` balls). There each 3×3 ball
operation costs a few microseconds of Python and wrapper overhead for 27 multiplications.
This module evaluates the *same* forms for a whole batch of boxes at once, as float64 numpy
arrays with the boxes on the last axis, and stays rigorous under the default
round-to-nearest mode by bounding every rounding error explicitly.

Representation
--------------
A :class:`BForm` over the joint boxes ``q_c + [-h, h]`` (one per batch entry) holds

.. math::

    X(q) \in X_c + \sum_k L_k\, dq_k + \sum_{k \le n} P_{kn}\, dq_k dq_n + [-\rho, \rho],

with the ten coefficient matrices ``X_c, L_k, P_kn`` **exact floats** (array ``m`` of shape
``(r, c, 10, N)``, order ``c, l_0, l_1, l_2`` then :data:`PAIRS`; in ``n`` variables
``1 + n + n(n+1)/2`` coefficients, :func:`_tables`) and a *centred* remainder
of radius ``ρ`` (array ``rr``, ``(r, c, N)``), for every ``q`` in the box. Every rounding
error made while computing a coefficient is bounded (below) and folded into ``ρ`` times the
bound of its monomial over the box (``1``, ``h_k``, ``h_k h_n``; ``dq_k² ∈ [0, h_k²]``),
so the coefficients can stay exact floats: the second-order cancellations of the Taylor
form happen exactly as in :class:`~lyapforce.plant.intervals.QMat`. Products bound the
terms of degree three and four, and the remainders, with the absolute values of the
coefficients, as ``QMat`` does with ball enclosures of its parts (``L_X P_Y + P_X (L_Y +
P_Y)``, ``(c + L + P)_X ρ_Y + ρ_X Y``).

Error bounds (Rump's analysis, round to nearest, ``u = 2⁻⁵³``)
--------------------------------------------------------------
Let every value in an operation be at most :data:`BIG` in magnitude (checked per box:
a box where some value is larger, or not finite, is reported as not enclosed).

1. *Midpoints.* A sum of at most ``n ≤`` :data:`N_DOT` products of floats, computed in any
   order (numpy's order; fused multiply-adds only lower the error), satisfies
   ``|fl(Σ a_i b_i) − Σ a_i b_i| ≤ γ_n Σ |a_i||b_i| + n η`` with ``γ_n = nu/(1 − nu)`` and
   ``η = 2⁻¹⁰⁷⁵`` per underflowing product (Higham, *Accuracy and Stability of Numerical
   Algorithms*, 2nd ed., eq. (3.5) and §2.1). Here ``γ_n ≤`` :data:`G` ``= 2(N_DOT + 1)u``
   bounds the relative part; a sum of two floats has ``|fl(a ± b) − (a ± b)| ≤ u|fl(a ± b)|``
   (no underflow error).
2. *Radii.* Every radius is an expression in non-negative floats built from ``+``, ``×``
   and ``÷`` by a nonnegative float, of depth at most :data:`K_OPS`, evaluated in round to
   nearest: each operation returns ``fl(z) ≥ z(1 − u) − η`` (``η`` only for products and
   quotients that underflow), so by induction the exact value is at most
   ``(ŷ + E')(1 − u)^{-K_OPS}`` where ``E'`` collects the absolute underflow terms, each an
   ``η`` multiplied by at most three factors ≤ ``2·BIG``, at most ``K_OPS·N_DOT`` of them:
   ``E' ≤ 2⁻⁹⁰⁰(1 − u)`` for ``BIG = 2⁴⁰``. :func:`_up` returns
   ``fl(fl(ŷ · (1 + 2(K_OPS + 2)u)) + 2⁻⁹⁰⁰)``; as ``1 + 2(K + 2)u ≥ (1 − u)^{-(K + 2)}`` for
   ``(K + 2)u ≤ 1/2``, and the two final operations lose at most a factor ``(1 − u)`` each
   (the last adds non-negatives, no underflow), the result is ≥ the exact radius.
3. *Transcendentals.* ``sin`` and ``cos`` of the box centres (three per box) come from
   python-flint's ``arb`` (rigorous balls); their midpoints are the coefficients and their
   radii go into ``ρ``. The Lagrange remainders ``∓(cos ξ, sin ξ) t³/6`` are bounded with
   ``|cos ξ| ≤ min(1, |cos q_c| + h)`` (likewise sin).
4. *Inverse.* ``X_c^{-1}`` is enclosed as ``Y ± ε`` with ``Y`` numpy's float inverse:
   with ``R = I − Y X_c`` bounded rigorously (1.) and ``‖R‖_∞ ≤ r ≤ 1/2``,
   ``X_c^{-1} = (I − R)^{-1} Y`` differs from ``Y`` by at most ``‖Y‖_∞ r/(1 − r) ≤ 2r‖Y‖_∞``
   entrywise. The inverse's coefficients (those of :meth:`lyapforce.plant.intervals.QMat.inv`)
   are computed in ball arithmetic with that ball and folded into ``ρ``; its remainder term
   ``E³(I + E)^{-1} Z`` (``Z`` the ball ``Y ± ε``) is bounded by ``|E³| (I + |E| + e²/(1 − e)) |Z|`` for
   ``‖E‖_∞ ≤ e < 1`` (``(I + E)^{-1} = I − E + E²(I + E)^{-1}``, the last term at most
   ``e²/(1 − e)`` entrywise; ``e`` is the smaller of the ∞- and 1-norm bounds, either of which
   bounds every entry). ``E = Z(L + S)`` (``Z`` the ball of ``X_c^{-1}``, ``L`` the linear and
   ``S`` the quadratic part with ``ρ``) is bounded entrywise by ``Σ_k |Z L_k| h_k + |Z||S|``
   and ``E_L² = (Σ_k dq_k Z L_k)²`` by ``Σ_{k≤n} |Z L_k Z L_n (+ Z L_n Z L_k)| h_k h_n``, the
   products taken with their signs: ``|Z||L_k|`` is several times ``|Z L_k|`` where ``X_c`` is
   ill-conditioned (on the UR5's 6-joint boxes the norm bound ``e`` of ``E`` was 0.26 against
   0.17, and the inverse's remainder 2.8 times larger), and the remainder of every result that
   uses the inverse (``B``, ``∂B/∂x``) grew with it. ``|E³|`` is bounded by the smaller of the
   bounds ``|E²||E|`` and ``|E||E²|``. A box failing ``r ≤ 1/2`` or ``e < 1`` is
   reported as not enclosed (as ``arb``'s inverse raising ``ZeroDivisionError``).

Exact operations need no bound: negation, transposition, selecting or zeroing rows and
columns, the skew matrix of a column, products by 0/1 masks.

:func:`forms_batch` evaluates :meth:`lyapforce.plant.intervals.ChainEvaluator._evaluate_forms`
and :func:`lyapforce.plant.proof._operational` in these forms for a batch of boxes;
:class:`BatchEnclosures` converts each box's results to ``arb`` balls (exactly:
``arb(mid, rad)`` represents a float midpoint and radius without rounding), so the per-box
eigenvalue, singular-value and Φ enclosures of :mod:`lyapforce.plant.intervals` run on them
unchanged. The ``arb`` evaluation stays the reference (``ChainEvaluator.evaluate``), which
the tests compare with this one.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache

import numpy as np
from flint import arb, arb_mat

__all__ = [
    "BForm", "BatchEnclosures", "forms_batch", "up_bound", "eig_bounds_mv_many", "phi_covering", "mr_of",
    "pencil_positive_many", "sharpen_pencil_many", "form_eig_bounds", "form_sigma_bounds", "phi_frobenius_many", "weyl_bounds_many", "sigma_min_lb_many", "phi_covering_many", "phi_covering_nd",
    "U", "G", "K_OPS", "N_DOT", "BIG",
]

#: Unit roundoff of float64, round to nearest.
U = 2.0**-53
#: Depth bound of every radius expression evaluated between two calls of :func:`_up`.
K_OPS = 100
#: Longest sum of products whose rounding error one bound covers.
N_DOT = 64
#: ``γ_n ≤ G`` for ``n ≤ N_DOT`` (a power-of-two multiple of u: exact).
G = 2.0 * (N_DOT + 1) * U
#: Largest magnitude for which the underflow terms stay below :data:`_ETA` (item 2 of the docstring).
BIG = 2.0**40
_UPF = 1.0 + 2.0 * (K_OPS + 2) * U  # exactly representable (an even multiple of u above 1)
_ETA = 2.0**-900
#: The pairs (k, n), k ≤ n, of the second-order coefficients, as in :class:`~lyapforce.plant.intervals.QMat`
#: (three variables; :func:`_tables` gives them for any number).
PAIRS = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


def up_bound(x: np.ndarray | float) -> np.ndarray | float:
    """A float ≥ the exact value of a non-negative expression whose round-to-nearest value is ``x``.

    The expression (``+``, ``×``, ``÷`` of non-negative floats, depth ≤ :data:`K_OPS`,
    magnitudes ≤ :data:`BIG`) is item 2 of the module docstring.

    Parameters
    ----------
    x : float or ndarray
        The computed (round-to-nearest) value, ≥ 0.

    Returns
    -------
    float or ndarray
        ``fl(fl(x (1 + 2(K_OPS + 2)u)) + 2⁻⁹⁰⁰)``.
    """
    return x * _UPF + _ETA


_up = up_bound


@dataclass(frozen=True)
class _Tables:
    """Coefficient layout of the forms in ``n`` variables: ``c``, ``l_0..l_{n-1}``, then the
    pairs ``(k, l)``, ``k ≤ l``, in lexicographic order (``1 + n + n(n+1)/2`` coefficients)."""

    n: int
    ncoef: int
    pairs: tuple
    diag: list  # coefficient indices of dq_k²
    off: list  # of dq_k dq_l, k < l
    PI: np.ndarray  # the coefficient pairs (i, j) of a product of degree ≤ 2, by output coefficient
    PJ: np.ndarray
    PQ: np.ndarray
    PSTART: np.ndarray
    pair_k: np.ndarray  # the pairs (k, l) as index arrays, and the positions of those with k < l
    pair_l: np.ndarray
    pair_off: np.ndarray


@cache
def _tables(n: int) -> _Tables:
    """:class:`_Tables` for ``n`` variables."""
    pairs = tuple((k, l) for k in range(n) for l in range(k, n))
    index = {kl: 1 + n + j for j, kl in enumerate(pairs)}
    ncoef = 1 + n + len(pairs)
    deg = [0] + [1] * n + [2] * len(pairs)
    out = []
    for i in range(ncoef):
        for j in range(ncoef):
            if deg[i] + deg[j] > 2:
                continue
            if i == 0:
                q = j
            elif j == 0:
                q = i
            else:
                a, b = i - 1, j - 1
                q = index[(min(a, b), max(a, b))]
            out.append((q, i, j))
    out.sort()
    qs = np.array([t[0] for t in out])
    starts = np.array([int(np.searchsorted(qs, q)) for q in range(ncoef)])
    assert np.all(np.diff(starts) > 0)
    return _Tables(n=n, ncoef=ncoef, pairs=pairs, diag=[index[(k, k)] for k in range(n)],
                   off=[index[kl] for kl in pairs if kl[0] != kl[1]],
                   PI=np.array([t[1] for t in out]), PJ=np.array([t[2] for t in out]), PQ=qs, PSTART=starts,
                   pair_k=np.array([k for k, _ in pairs]), pair_l=np.array([l for _, l in pairs]),
                   pair_off=np.array([j for j, (k, l) in enumerate(pairs) if k != l]))


assert _tables(3).pairs == PAIRS and _tables(3).diag == [4, 7, 9] and len(_tables(3).PI) == 28


class Ctx:
    """The batch's boxes: half-widths ``h`` (n, N), monomial bounds ``mb`` (ncoef, N), and ``ok`` (N,).

    ``mb`` bounds ``|monomial|`` over each box (``1``, ``h_k``, ``h_k h_n``, ``h_k²``), rounded up;
    ``half`` (n, N) is ``mb`` of ``dq_k²`` halved (exact), the midpoint of ``[0, h_k²]``.
    ``ok`` turns False for a box where some value exceeded :data:`BIG` or an inverse failed.
    ``t`` is the coefficient layout (:func:`_tables`) for the ``n`` variables.
    """

    def __init__(self, h: np.ndarray) -> None:
        h = np.asarray(h, dtype=float)
        self.h = h
        self.N = h.shape[1]
        self.n = h.shape[0]
        t = self.t = _tables(self.n)
        mb = np.empty((t.ncoef, self.N))
        mb[0] = 1.0
        mb[1:1 + self.n] = h
        for j, (k, n) in enumerate(t.pairs):
            mb[1 + self.n + j] = _up(h[k] * h[n])
        self.mb = mb
        self.half = mb[t.diag] * 0.5
        self.ok = np.all(np.isfinite(h), axis=0) & np.all(h <= BIG, axis=0)
        self.inv_e = np.zeros(self.N)  # the largest norm bound e of an inverse's E (a box fails from 1 on)

    def check(self, *arrays: np.ndarray) -> None:
        for a in arrays:
            # the common case in two reductions and no temporary (NaN fails both comparisons)
            if a.size == 0 or (a.max() <= BIG and a.min() >= -BIG):
                continue
            bad = ~(np.abs(a) <= BIG)
            if bad.any():
                self.ok &= ~bad.reshape(-1, self.N).any(axis=0)


def _fold(e: np.ndarray, ctx: Ctx) -> np.ndarray:
    """``Σ_j e_j mb_j`` over the coefficient axis (``e`` (r, c, ncoef, N) ≥ 0), rounded to nearest."""
    return np.einsum("rcjn,jn->rcn", e, ctx.mb)


def _in_range(*arrays: np.ndarray) -> np.ndarray:
    """Per matrix (last axis): every value finite and at most :data:`BIG` in magnitude (the
    range in which the rounding bounds of the module docstring hold)."""
    ok = None
    for a in arrays:
        r = np.all((np.abs(a) <= BIG).reshape(-1, a.shape[-1]), axis=0)
        ok = r if ok is None else ok & r
    return ok


def _mm(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Matrix product over the first two axes, broadcast over the rest (at most 3 terms a sum)."""
    # Every term has the result's shape: accumulate in place (the same sums in the same order
    # as ``out = out + term``, so bit for bit the same values, without a new array a term).
    out = A[:, 0:1] * B[0:1]
    for k in range(1, A.shape[1]):
        out += A[:, k:k + 1] * B[k:k + 1]
    return out


def _mm_gen(A: np.ndarray, B: np.ndarray, matmul: bool) -> np.ndarray:
    return _mm(A, B) if matmul else A * B


def _mm_gen_einsum(A: np.ndarray, B: np.ndarray, matmul: bool) -> np.ndarray:
    """:func:`_mm_gen` by one ``einsum`` (``optimize`` off: no BLAS), faster on the 6×6 forms.

    Each entry is still an inner product over the inner dimension, summed in some order: the
    rounding bounds of the callers hold for any order (the 3-joint forms keep :func:`_mm`'s
    term-by-term sums, the order their proofs were shipped with).
    """
    return np.einsum("ik...,kj...->ij...", A, B) if matmul else A * B


def _coefficients_by_parts(X: np.ndarray, Y: np.ndarray, matmul: bool, t: _Tables) -> np.ndarray:
    """The coefficients of the product of forms with coefficients ``X``, ``Y`` (degree ≤ 2 kept).

    The same sums as the pairs of :func:`_tables` (``c = X_c Y_c``, ``l_k = X_c Y_k + X_k Y_c``,
    ``p_kl = X_c Y_kl + X_kl Y_c + X_k Y_l + X_l Y_k``, one linear product when ``k = l``),
    formed as whole-array products of the constant, linear and quadratic parts: about three
    times faster than gathering the pairs for six variables. Each coefficient is still a sum
    of at most ``4 r`` products (``r`` the inner dimension), in another order, so the rounding
    bound of :meth:`BForm._product` holds as it stands.
    """
    q0 = 1 + t.n
    pk, pl, off = t.pair_k, t.pair_l, t.pair_off
    mmg = _mm_gen_einsum
    # einsum is 5-10 times slower on a transposed layout (the boxes' axis not innermost, as a
    # transpose or an inverse leaves it) than on a C-ordered copy, which costs far less
    X, Y = np.ascontiguousarray(X), np.ascontiguousarray(Y)
    out = mmg(X[:, :, 0:1], Y, matmul)
    out[:, :, 1:] += mmg(X[:, :, 1:], Y[:, :, 0:1], matmul)
    XL, YL = X[:, :, 1:q0], Y[:, :, 1:q0]
    out[:, :, q0:] += mmg(XL[:, :, pk], YL[:, :, pl], matmul)
    out[:, :, q0 + off] += mmg(XL[:, :, pl[off]], YL[:, :, pk[off]], matmul)
    return out


class BForm:
    """A batch of second-order matrix forms with exact float coefficients (module docstring).

    Parameters
    ----------
    m : ndarray (r, c, ncoef, N)
        Coefficients ``c, l_0..l_{n-1}, p_kn`` (exact floats; ``ncoef = 1 + n + n(n+1)/2``, 10 for
        three variables).
    rr : ndarray (r, c, N)
        Radius of the centred remainder.
    ctx : Ctx
    """

    __slots__ = ("m", "rr", "ctx", "_abs")
    __array_ufunc__ = None  # ``ndarray @ form`` and ``ndarray - form`` defer to the form

    def __init__(self, m: np.ndarray, rr: np.ndarray, ctx: Ctx) -> None:
        self.m, self.rr, self.ctx = m, rr, ctx
        self._abs = None

    # -- construction
    @staticmethod
    def const(A: np.ndarray, ctx: Ctx) -> BForm:
        """The exact float matrix ``A`` (r, c) as a form (no remainder)."""
        A = np.asarray(A, dtype=float)
        m = np.zeros(A.shape + (ctx.t.ncoef, ctx.N))
        m[:, :, 0, :] = A[:, :, None]
        ctx.check(m)
        return BForm(m, np.zeros(A.shape + (ctx.N,)), ctx)

    @staticmethod
    def variables(qc: np.ndarray, ctx: Ctx) -> list[BForm]:
        """``q_k = q_{c,k} + dq_k`` (scalar forms, shape (1, 1)) at the exact float centres ``qc`` (n, N)."""
        out = []
        for k in range(ctx.n):
            m = np.zeros((1, 1, ctx.t.ncoef, ctx.N))
            m[0, 0, 0] = qc[k]
            m[0, 0, 1 + k] = 1.0
            ctx.check(m)
            out.append(BForm(m, np.zeros((1, 1, ctx.N)), ctx))
        return out

    @property
    def shape(self) -> tuple[int, int]:
        return self.m.shape[:2]

    # -- exact operations
    def T(self) -> BForm:  # noqa: N802
        return BForm(self.m.transpose(1, 0, 2, 3), self.rr.transpose(1, 0, 2), self.ctx)

    def __neg__(self) -> BForm:
        return BForm(-self.m, self.rr, self.ctx)

    def col(self, k: int) -> BForm:
        return BForm(self.m[:, k:k + 1], self.rr[:, k:k + 1], self.ctx)

    def entry(self, i: int, j: int) -> BForm:
        return BForm(self.m[i:i + 1, j:j + 1], self.rr[i:i + 1, j:j + 1], self.ctx)

    def mask(self, keep: Sequence[bool], rows: bool = False) -> BForm | None:
        """Columns (rows if ``rows``) where ``keep`` is false set to zero; None if none is kept."""
        if all(keep):
            return self
        if not any(keep):
            return None
        kv = np.array([bool(v) for v in keep], dtype=float)
        if rows:
            return BForm(self.m * kv[:, None, None, None], self.rr * kv[:, None, None], self.ctx)
        return BForm(self.m * kv[None, :, None, None], self.rr * kv[None, :, None], self.ctx)

    def skew(self) -> BForm:
        """``[v]_×`` of a 3×1 form (entries ±entries of v: exact)."""
        a, b, c = self.m[0, 0], self.m[1, 0], self.m[2, 0]
        ra, rb, rc = self.rr[0, 0], self.rr[1, 0], self.rr[2, 0]
        z, zr = np.zeros_like(a), np.zeros_like(ra)
        m = np.stack([np.stack([z, -c, b]), np.stack([c, z, -a]), np.stack([-b, a, z])])
        rr = np.stack([np.stack([zr, rc, rb]), np.stack([rc, zr, ra]), np.stack([rb, ra, zr])])
        return BForm(m, rr, self.ctx)

    @staticmethod
    def hstack(cols: Sequence[BForm | None], ctx: Ctx) -> BForm:
        """The form with columns ``cols`` (r×1 forms, None: 0; r = 3 unless a column says otherwise)."""
        r = next((c.shape[0] for c in cols if c is not None), 3)
        m = np.zeros((r, len(cols), ctx.t.ncoef, ctx.N))
        rr = np.zeros((r, len(cols), ctx.N))
        for k, col in enumerate(cols):
            if col is not None:
                m[:, k] = col.m[:, 0]
                rr[:, k] = col.rr[:, 0]
        return BForm(m, rr, ctx)

    # -- rounded operations
    def _with_error(self, m: np.ndarray, rr: np.ndarray, err: np.ndarray | None = None,
                    folded: np.ndarray | None = None) -> BForm:
        """The form with coefficients ``m`` whose rounding errors are at most ``err`` (per
        coefficient), or contribute at most ``folded`` to the remainder (``Σ_q err_q mb_q``)."""
        extra = _fold(err, self.ctx) if err is not None else folded
        rr = _up(rr + extra)
        self.ctx.check(m, rr)
        return BForm(m, rr, self.ctx)

    def _weighted_abs(self) -> np.ndarray:
        """``Σ_q |X_q| mb_q`` (r, c, N): the coefficients' absolute values weighted by their monomials' bounds."""
        c, lin, _ = self._abs_parts()
        q0 = 1 + self.ctx.n
        a = np.abs(self.m[:, :, q0:])
        return c + lin + np.einsum("rcjn,jn->rcn", a, self.ctx.mb[q0:])

    def __add__(self, o: BForm | np.ndarray) -> BForm:
        if isinstance(o, BForm):
            m = self.m + o.m
            return self._with_error(m, self.rr + o.rr, U * np.abs(m))
        m = self.m.copy()
        m[:, :, 0] = m[:, :, 0] + np.broadcast_to(np.asarray(o, dtype=float), self.shape)[:, :, None]
        return self._with_error(m, self.rr, U * np.abs(m))

    __radd__ = __add__

    def __sub__(self, o: BForm | np.ndarray) -> BForm:
        return self + (-o if isinstance(o, BForm) else -np.asarray(o, dtype=float))

    def __rsub__(self, o: np.ndarray) -> BForm:
        return (-self) + o

    def scale(self, s: float) -> BForm:
        """``s X`` for a float ``s``."""
        m = self.m * s
        return self._with_error(m, abs(s) * self.rr, U * np.abs(m))

    def __rmatmul__(self, A: np.ndarray) -> BForm:
        """``A X`` for an exact float matrix ``A``."""
        A = np.asarray(A, dtype=float)
        m = np.einsum("ik,kjqn->ijqn", A, self.m)
        # err_q ≤ G |A| |X_q| for each coefficient q, so Σ_q err_q mb_q ≤ G |A| (Σ_q |X_q| mb_q)
        folded = G * np.einsum("ik,kjn->ijn", np.abs(A), self._weighted_abs())
        return self._with_error(m, np.einsum("ik,kjn->ijn", np.abs(A), self.rr), folded=folded)

    def __matmul__(self, o: BForm | np.ndarray) -> BForm:
        if not isinstance(o, BForm):
            A = np.asarray(o, dtype=float)
            m = np.einsum("ikqn,kj->ijqn", self.m, A)
            folded = G * np.einsum("ikn,kj->ijn", self._weighted_abs(), np.abs(A))
            return self._with_error(m, np.einsum("ikn,kj->ijn", self.rr, np.abs(A)), folded=folded)
        return self._product(o, True)

    def times(self, o: BForm) -> BForm:
        """Entrywise product, ``self`` a scalar form (1, 1) broadcast over ``o``."""
        return self._product(o, False)

    def _abs_parts(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(|c|, Σ|L_k| h_k, |Σ_k P_kk h_k²/2| + Σ_k |P_kk| h_k²/2 + Σ_{k<n} |P_kn| h_k h_n)``: bounds of
        the parts' absolute values over the box (rounded to nearest; the callers round up)."""
        if self._abs is None:
            self._abs = self._abs_parts_of()
        return self._abs

    def _abs_parts_of(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        a = np.abs(self.m)
        ctx = self.ctx
        n, t = ctx.n, ctx.t
        lin = np.einsum("rcjn,jn->rcn", a[:, :, 1:1 + n], ctx.mb[1:1 + n])
        # Σ_k P_kk dq_k² = Σ_k P_kk half_k + Σ_k P_kk (dq_k² − half_k), |dq_k² − half_k| ≤ half_k
        dmid = np.abs(np.einsum("rcjn,jn->rcn", self.m[:, :, t.diag], ctx.half))
        quad = (dmid + np.einsum("rcjn,jn->rcn", a[:, :, t.diag], ctx.half)
                + np.einsum("rcjn,jn->rcn", a[:, :, t.off], ctx.mb[t.off]))
        # (the rounding of dmid: G times the sum of the absolute terms, rounded up)
        quad = quad + G * np.einsum("rcjn,jn->rcn", a[:, :, t.diag], ctx.half)
        return a[:, :, 0], lin, quad

    def _product(self, o: BForm, matmul: bool) -> BForm:
        X, Y = self.m, o.m
        t = self.ctx.t
        if t.n <= 3:
            # the pairs' products summed per coefficient (the order of the shipped 3-joint proofs)
            A, B = X[:, :, t.PI], Y[:, :, t.PJ]
            P = _mm_gen(A, B, matmul)
            m = np.add.reduceat(P, t.PSTART, axis=2)
        else:
            m = _coefficients_by_parts(X, Y, matmul, t)
        # Rounding: coefficient q is a sum of at most 4r products (4 pairs of r-term dot
        # products, r the inner dimension: 12 for 3×3, 24 for 6×6), so err_q ≤ G Σ_{(i,j) → q}
        # |X_i||Y_j| mb-weighted; summed over q with the monomial bounds, Σ_q err_q mb_q ≤
        # G (Σ_i |X_i| mb_i)(Σ_j |Y_j| mb_j), as mb_q ≤ mb_i mb_j for the monomial q = i·j of every
        # pair, up to the upward rounding of mb_q (a factor 1 + 205u, far inside G = 130u against
        # the γ_24 ≤ 25u needed for r ≤ 6).
        mmg = _mm_gen if t.n <= 3 else _mm_gen_einsum
        wX, wY = self._weighted_abs(), o._weighted_abs()
        folded = G * mmg(wX, wY, matmul)
        cX, lX, qX = self._abs_parts()
        cY, lY, qY = o._abs_parts()
        high = mmg(lX, qY, matmul) + mmg(qX, lY + qY, matmul)
        rem = mmg(cX + lX + qX, o.rr, matmul) + mmg(self.rr, cY + lY + qY + o.rr, matmul)
        return self._with_error(m, high + rem, folded=folded)

    # -- scalar functions
    def sin_cos(self) -> tuple[BForm, BForm]:
        """``sin, cos`` of a variable ``q_k`` of :meth:`variables` (Lagrange remainders of order 3)."""
        ctx = self.ctx
        k = int(np.flatnonzero(self.m[0, 0, 1:1 + ctx.n, 0] != 0)[0])
        assert np.all(self.m[0, 0, 1 + k] == 1.0) and not self.rr.any()
        qc = self.m[0, 0, 0]
        s_m, s_r, c_m, c_r = (np.empty(ctx.N) for _ in range(4))
        for n, v in enumerate(qc.tolist()):
            s, c = arb(v).sin_cos()
            s_m[n], s_r[n] = float(s.mid()), float(s.rad())
            c_m[n], c_r[n] = float(c.mid()), float(c.rad())
        h = ctx.h[k]
        hk2 = ctx.mb[ctx.t.diag[k]]
        h3 = _up(hk2 * h / 6.0)
        cos_bound = np.minimum(1.0, _up(np.abs(c_m) + c_r + h))
        sin_bound = np.minimum(1.0, _up(np.abs(s_m) + s_r + h))
        d = ctx.t.diag[k]

        def form(c0: np.ndarray, r0: np.ndarray, l1: np.ndarray, r1: np.ndarray, rem_bound: np.ndarray) -> BForm:
            # value c0 ± r0, slope l1 ± r1, dq_k² coefficient −c0/2 (± r0/2)
            m = np.zeros((1, 1, ctx.t.ncoef, ctx.N))
            m[0, 0, 0], m[0, 0, 1 + k], m[0, 0, d] = c0, l1, -0.5 * c0
            rr = _up(r0 + r1 * h + 0.5 * r0 * hk2 + _up(h3 * rem_bound))
            return BForm(m, rr[None, None], ctx)

        return form(s_m, s_r, c_m, c_r, cos_bound), form(c_m, c_r, -s_m, s_r, sin_bound)

    # -- inverse
    def inv(self) -> BForm:
        """Inverse of a square form, ``X^{-1} = Y − YΔY + YΔYΔY − E³(I + E)^{-1}Y`` (item 4 of the docstring)."""
        ctx = self.ctx
        Xc = self.m[:, :, 0]  # (r, r, N)
        r_ = Xc.shape[0]
        Xn = np.moveaxis(Xc, -1, 0)
        det = np.linalg.det(Xn)
        good = np.isfinite(det) & (det != 0.0)
        Xs = np.where(good[:, None, None], Xn, np.eye(r_))
        Y = np.moveaxis(np.linalg.inv(Xs), 0, -1)  # (r, r, N)
        ctx.ok &= good & np.all(np.isfinite(Y).reshape(r_ * r_, -1), axis=0)
        Y = np.where(np.isfinite(Y), Y, 0.0)
        # R = I − Y X_c, rigorously: |R| ≤ |fl(R)| + G (I + |Y||X_c|)
        eye = np.eye(r_)[:, :, None]
        R = eye - _mm(Y, Xc)
        Rb = _up(np.abs(R) + G * (eye + _mm(np.abs(Y), np.abs(Xc))))
        r = _up(Rb.sum(axis=1).max(axis=0))
        ynorm = _up(np.abs(Y).sum(axis=1).max(axis=0))
        ctx.ok &= r <= 0.5
        eps = _up(2.0 * r * ynorm)  # |X_c^{-1} − Y| ≤ eps entrywise
        Zb = _Ball(Y, np.broadcast_to(eps, Y.shape).copy(), ctx)
        L = [_Ball(self.m[:, :, 1 + k], np.zeros_like(Y), ctx) for k in range(ctx.n)]
        ZL = [Zb @ Lk for Lk in L]
        coef: list[_Ball] = [Zb] + [-(z @ Zb) for z in ZL]
        # |E_L²| ≤ Σ_k |(Z L_k)²| h_k² + Σ_{k<n} |Z L_k Z L_n + Z L_n Z L_k| h_k h_n (E_L = Σ_k dq_k Z L_k),
        # the products with their signs, as for |ZL| below (with |ZL|² the E³ term was twice as large)
        E2L = np.zeros_like(Y)
        for j, (k, n) in enumerate(ctx.t.pairs):
            Pj = _Ball(self.m[:, :, 1 + ctx.n + j], np.zeros_like(Y), ctx)
            if k == n:
                P2 = ZL[k] @ ZL[k]
                q = P2 @ Zb
            else:
                P1, P2 = ZL[k] @ ZL[n], ZL[n] @ ZL[k]
                q = P1 @ Zb + P2 @ Zb
                P2 = P1 + P2
            E2L = _up(E2L + _up(P2.abs_upper() * ctx.mb[1 + ctx.n + j]))
            coef.append(q - Zb @ Pj @ Zb)
        m = np.stack([c.m for c in coef], axis=2)
        err = np.stack([c.r for c in coef], axis=2)
        # remainder: −Zρ Z + Z(L Z S + S Z L + S Z S)Z − E³(I + E)^{-1}Z, with Δ = L + S, E = ZΔ
        _cX, _lX, qX = self._abs_parts()
        Za = Zb.abs_upper()
        Sa = _up(qX + self.rr)  # |S| ≤ quadratic part + remainder (as absolute bounds)
        # |ZL| ≤ Σ_k |Z L_k| h_k, the products' balls taken with their signs (the cancellations
        # of Z L_k kept: with |Z||L_k| the E³ term was 4.6 times larger on a 6-joint box), and |ZS| ≤ |Z||S|
        ZLa = ZL[0].abs_upper() * ctx.mb[1]
        for k in range(1, ctx.n):
            ZLa = _up(ZLa + ZL[k].abs_upper() * ctx.mb[1 + k])
        ZLa = _up(ZLa)
        ZSa = _up(_mm(Za, Sa))
        Ea = _up(ZLa + ZSa)
        # any norm that bounds every entry serves: the smaller of ‖·‖∞ and ‖·‖₁
        e = np.minimum(_up(Ea.sum(axis=1).max(axis=0)), _up(Ea.sum(axis=0).max(axis=0)))
        ctx.inv_e = np.maximum(ctx.inv_e, np.where(np.isfinite(e), e, np.inf))
        ctx.ok &= e < 1.0
        e_safe = np.where(e < 1.0, e, 0.0)
        # (I + E)^{-1} = I − E + E²(I + E)^{-1}, ‖E²(I + E)^{-1}‖_∞ ≤ e²/(1 − e): entrywise
        # |(I + E)^{-1}| ≤ I + |E| + e²/(1 − e)
        f = _up(e_safe * e_safe / (1.0 - e_safe))
        inv_b = _up(eye + Ea + f[None, None, :])
        t1 = _mm(_mm(Za, self.rr), Za)
        # Z(LZS + SZL + SZS)Z = ((ZL)(ZS) + (ZS)(ZL) + (ZS)(ZS))Z
        mid = _up(_mm(ZLa, ZSa) + _mm(ZSa, ZLa) + _mm(ZSa, ZSa))
        t2 = _mm(mid, Za)
        # |E³| ≤ |E²||E| and |E||E²|, |E²| ≤ |E_L²| + |ZL||ZS| + |ZS||ZL| + |ZS|²
        E2 = _up(E2L + mid)
        E3 = np.minimum(_up(_mm(E2, Ea)), _up(_mm(Ea, E2)))
        t3 = _mm(_mm(E3, inv_b), Za)
        rr = _up(_up(t1) + _up(t2) + _up(t3))
        return self._with_error(m, rr, err)

    # -- results over the box
    def enclosure_parts(self, mv: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """``(mid, rad)`` (r, c, N) of a ball holding ``X(q)`` over each box (``mv``: the
        mean-value centre ``C`` with ``X(q) ∈ C + Σ_k L_k dq_k``, i.e. without the linear part)."""
        ctx = self.ctx
        c = self.m[:, :, 0]
        t = ctx.t
        pd = self.m[:, :, t.diag]
        mid = c + np.einsum("rcjn,jn->rcn", pd, ctx.half)
        a = np.abs(self.m)
        mid_err = G * (np.abs(c) + np.einsum("rcjn,jn->rcn", a[:, :, t.diag], ctx.half))
        rad = (np.einsum("rcjn,jn->rcn", a[:, :, t.off], ctx.mb[t.off])
               + np.einsum("rcjn,jn->rcn", a[:, :, t.diag], ctx.half) + self.rr + mid_err)
        if not mv:
            rad = rad + np.einsum("rcjn,jn->rcn", a[:, :, 1:1 + ctx.n], ctx.mb[1:1 + ctx.n])
        return mid, _up(rad)


class _Ball:
    """A batch of ball matrices ``(mid, rad)`` (r, c, N) in midpoint-radius arithmetic (for :meth:`BForm.inv`)."""

    __slots__ = ("m", "r", "ctx")

    def __init__(self, m: np.ndarray, r: np.ndarray, ctx: Ctx) -> None:
        self.m, self.r, self.ctx = m, r, ctx

    def __neg__(self) -> _Ball:
        return _Ball(-self.m, self.r, self.ctx)

    def __matmul__(self, o: _Ball) -> _Ball:
        # A B ⊆ A_m B_m ± (|A_m| B_r + A_r (|B_m| + B_r)), plus the rounding of A_m B_m
        am, bm = np.abs(self.m), np.abs(o.m)
        m = _mm(self.m, o.m)
        r = _up(_mm(am, o.r) + _mm(self.r, bm + o.r) + G * _mm(am, bm))
        self.ctx.check(m, r)
        return _Ball(m, r, self.ctx)

    def __add__(self, o: _Ball) -> _Ball:
        m = self.m + o.m
        return _Ball(m, _up(self.r + o.r + U * np.abs(m)), self.ctx)

    def __sub__(self, o: _Ball) -> _Ball:
        return self + (-o)

    def abs_upper(self) -> np.ndarray:
        return _up(np.abs(self.m) + self.r)


# --------------------------------------------------------------------------- the chain, batched
class ChainForms:
    """The chain's frames, point Jacobians and ``B_Q`` in forms over a batch of joint boxes.

    The operations of :meth:`lyapforce.plant.intervals.ChainEvaluator._evaluate_forms` for an
    all-revolute chain of n joints (shared by :func:`forms_batch`, three joints, and
    :func:`lyapforce.plant.mrforms6.forms6_batch`, six): world rotations ``Rw``, origins ``ow``,
    axes ``zw`` and their skew forms ``W`` of the joint frames, and the operational point ``pf``.

    Parameters
    ----------
    ev : ChainEvaluator
    q : list of BForm
        The joint variables (:meth:`BForm.variables`).
    ctx : Ctx
    """

    def __init__(self, ev, q: list[BForm], ctx: Ctx) -> None:  # noqa: ANN001 - ChainEvaluator
        c = ev.c
        n = c.n
        self.c, self.n, self.sup, self.ctx = c, n, ev.support, ctx
        eye = np.eye(3)
        Rp = [np.asarray(R, dtype=float) for R in c.R_place]
        pp = [np.asarray(p, dtype=float).reshape(3, 1) for p in c.p_place]
        ax = [np.asarray(a, dtype=float).reshape(3, 1) for a in c.axis]
        Ks = [_np_skew(np.asarray(a, dtype=float)) for a in c.axis]
        # [a]_×² as a form: its products' rounding (none for a coordinate axis) goes into the remainder
        K2s = [BForm.const(K, ctx) @ K for K in Ks]
        Rw: list = [None] * n
        ow: list = [None] * n
        zw: list = [None] * n
        for i in range(n):
            par = c.parent[i]
            if par < 0:
                Rpre = BForm.const(Rp[i], ctx)
                o = BForm.const(pp[i], ctx)
            else:
                Rpre = Rw[par] @ Rp[i]
                o = ow[par] + Rw[par] @ pp[i]
            s, co = q[i].sin_cos()
            Rj = s.times(BForm.const(Ks[i], ctx)) + (1.0 - co).times(K2s[i]) + eye
            Rw[i] = Rpre @ Rj
            ow[i] = o
            zw[i] = Rpre @ ax[i]
        self.Rw, self.ow, self.zw = Rw, ow, zw
        self.W = [z.skew() for z in zw]
        f = c.frame_joint
        self.pf = ow[f] + Rw[f] @ np.asarray(c.p_frame, dtype=float).reshape(3, 1)
        self.Zc = BForm.hstack(zw, ctx)

    def point_jacobian(self, a: BForm, body: int) -> BForm:
        """``[z_k × (a − o_k)]_k`` (zero for the joints not supporting ``body``), 3×n."""
        W, ow, sup = self.W, self.ow, self.sup
        return BForm.hstack([W[k] @ (a - ow[k]) if k in sup[body] else None for k in range(self.n)], self.ctx)

    def d_point_jacobian(self, A: BForm, body: int, m: int) -> BForm | None:
        """``∂A/∂q_m`` of the point Jacobian ``A`` of a point of ``body``: column ``k`` is
        ``z_m × A_k`` if ``m`` supports ``k``, ``z_k × A_m`` if not (both supporting ``body``);
        None when ``m`` does not support ``body`` (the derivative is zero)."""
        W, sup, n = self.W, self.sup, self.n
        if m not in sup[body]:
            return None
        out = (W[m] @ A).mask([k in sup[body] and m in sup[k] for k in range(n)])
        cols: list = [None] * n
        Am = A.col(m)
        extra = False
        for k in sup[body]:
            if m not in sup[k]:
                cols[k] = W[k] @ Am
                extra = True
        if extra:
            t = BForm.hstack(cols, self.ctx)
            out = t if out is None else out + t
        return BForm.const(np.zeros((3, n)), self.ctx) if out is None else out

    def inertia(self) -> tuple[BForm, list]:
        """``B_Q`` and ``∂B_Q/∂q_m`` (None where zero), the body sum of :meth:`_evaluate_forms`."""
        c, sup, n, ctx, W, Rw, ow = self.c, self.sup, self.n, self.ctx, self.W, self.Rw, self.ow
        M = BForm.const(np.diag(np.asarray(c.armature, dtype=float)), ctx)
        dM: list = [None] * n
        for j in range(n):
            cm = ow[j] + Rw[j] @ np.asarray(c.lever[j], dtype=float).reshape(3, 1)
            Jv = self.point_jacobian(cm, j)
            Jw = self.Zc.mask([k in sup[j] for k in range(n)])
            Iw = (Rw[j] @ np.asarray(c.inertia[j], dtype=float)) @ Rw[j].T()
            IJw = Iw @ Jw
            M = M + (Jv.T() @ Jv).scale(float(c.mass[j])) + Jw.T() @ IJw
            for m in sup[j]:
                dJv = self.d_point_jacobian(Jv, j, m)
                t1 = dJv.T() @ Jv
                G_ = (W[m] @ Jw).T() @ IJw
                NG = G_.mask([not (k in sup[j] and m in sup[k] and k != m) for k in range(n)], rows=True)
                term = (t1 + t1.T()).scale(float(c.mass[j]))
                if NG is not None:
                    term = term - (NG + NG.T())
                dM[m] = term if dM[m] is None else dM[m] + term
        return M, dM


def forms_batch(ev, qc: np.ndarray, h: np.ndarray) -> dict:  # noqa: ANN001 - ChainEvaluator
    """``p, J, ∂J/∂q, B_Q, ∂B_Q/∂q``, then ``J^{-1}, B, D_i`` in forms over a batch of joint boxes.

    The operations of :meth:`lyapforce.plant.intervals.ChainEvaluator._evaluate_forms` and
    :func:`lyapforce.plant.proof._operational`, one for one, on :class:`BForm` batches.

    Parameters
    ----------
    ev : ChainEvaluator
        With ``matrix_level`` (an all-revolute 3-joint chain, symmetric link inertias).
    qc : ndarray (3, N)
        Box centres (exact floats), rad.
    h : ndarray (3, N)
        Half-widths, rad: each box is contained in ``qc ± h``.

    Returns
    -------
    dict
        ``ctx`` (its ``ok`` marks the boxes enclosed), forms ``p``, ``J``, ``M``, ``B`` and
        the list ``D``.
    """
    c = ev.c
    ctx = Ctx(h)
    q = BForm.variables(np.asarray(qc, dtype=float), ctx)
    ch = ChainForms(ev, q, ctx)
    f = c.frame_joint
    pf = ch.pf
    J = ch.point_jacobian(pf, f)
    dJ = [ch.d_point_jacobian(J, f, m) for m in range(3)]
    M, dM = ch.inertia()
    zero = BForm.const(np.zeros((3, 3)), ctx)
    dJ = [zero if d is None else d for d in dJ]
    dM = [zero if d is None else d for d in dM]
    # _operational: J^{-1}, B = J^{-T} B_Q J^{-1}, D_i = J^{-T} ∂_x B_Q J^{-1} − K − Kᵀ
    position_ok = ctx.ok.copy()  # p's enclosure was computed (and checked) before any inverse
    Jinv = J.inv()
    Jit = Jinv.T()
    B = (Jit @ M) @ Jinv
    D = []
    for i in range(3):
        a = [Jinv.entry(k, i) for k in range(3)]
        dJx = a[0].times(dJ[0]) + a[1].times(dJ[1]) + a[2].times(dJ[2])
        dMx = a[0].times(dM[0]) + a[1].times(dM[1]) + a[2].times(dM[2])
        K = B @ (dJx @ Jinv)  # as _operational: the remainder of B meets |∂J/∂x_i J⁻¹|, not |∂J/∂x_i||J⁻¹|
        D.append((Jit @ dMx) @ Jinv - K - K.T())
    return {"ctx": ctx, "p": pf, "J": J, "M": M, "B": B, "D": D, "position_ok": position_ok}


def _np_skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


# --------------------------------------------------------------------------- conversion to arb
def _arb_matrix(mid: np.ndarray, rad: np.ndarray | None) -> arb_mat:
    """An arb ball matrix with exactly these float midpoints and radii (``arb(m, r)`` is exact)."""
    if rad is None:
        return arb_mat(mid.tolist())
    return arb_mat([[arb(a, b) for a, b in zip(rm, rr, strict=True)] for rm, rr in
                    zip(mid.tolist(), rad.tolist(), strict=True)])


class _LazyMV:
    """A mean-value triple ``(centre, slopes, steps)`` built in arb when first unpacked;
    ``numpy()`` gives the same as float arrays (midpoint-radius) without conversion."""

    __slots__ = ("_make", "_value", "numpy")

    def __init__(self, make, numpy=None) -> None:  # noqa: ANN001
        self._make, self._value, self.numpy = make, None, numpy

    def _get(self) -> tuple:
        if self._value is None:
            self._value = self._make()
        return self._value

    def __iter__(self):  # noqa: ANN204
        return iter(self._get())

    def __getitem__(self, i: int):  # noqa: ANN204
        return self._get()[i]


class BatchEnclosures:
    """The per-box ``arb`` objects the proof's enclosure tests take, from :func:`forms_batch`.

    Parameters
    ----------
    out : dict
        The result of :func:`forms_batch`.
    qc, h : ndarray (3, N)
        The boxes' centres and half-widths, as given to it.
    """

    def __init__(self, out: dict, qc: np.ndarray, h: np.ndarray) -> None:
        self.out = out
        self._jtj = None
        self._lam = None
        self._sigma = None
        self._phi = None
        self.ctx = out["ctx"]
        self.qc, self.h = qc, h
        pm, pr = out["p"].enclosure_parts()
        self.p = (pm[:, 0], pr[:, 0])  # (3, N) each
        #: the boxes whose position enclosure is valid (every value in range up to it)
        self.position_ok = out["position_ok"] & np.all(np.isfinite(pm[:, 0]) & np.isfinite(pr[:, 0]), axis=0)
        self.parts = {}
        for name in ("B", "J"):
            F = out[name]
            self.parts[name] = (F.enclosure_parts(), F.enclosure_parts(mv=True))
        self.Dparts = [(F.enclosure_parts(), F.enclosure_parts(mv=True)) for F in out["D"]]
        good = self.ctx.ok.copy()
        for arrs in [self.p] + [a for v in self.parts.values() for a in v] + [a for v in self.Dparts for a in v]:
            for x in arrs:
                good &= np.all(np.isfinite(x).reshape(-1, self.ctx.N), axis=0)
        self.good = good

    def position(self, n: int) -> list[arb]:
        """The operational point's enclosure over box ``n`` (3 arb balls)."""
        pm, pr = self.p
        return [arb(float(pm[i, n]), float(pr[i, n])) for i in range(3)]

    def steps(self, n: int) -> list[arb]:
        return [arb(0.0, float(self.h[k, n])) for k in range(3)]

    def _mat(self, mr: tuple[np.ndarray, np.ndarray], n: int) -> arb_mat:
        return _arb_matrix(mr[0][:, :, n], mr[1][:, :, n])

    def _slopes(self, F: BForm, n: int) -> list[arb_mat]:
        return [_arb_matrix(F.m[:, :, 1 + k, n], None) for k in range(3)]

    def enclosure(self, n: int) -> dict:
        """``B``, ``D``, ``J`` and their mean-value sets over box ``n`` (arb), as :class:`~lyapforce.plant.proof._Enclosure` takes them."""
        st = self.steps(n)
        (Be, Bmv), (Je, Jmv) = self.parts["B"], self.parts["J"]
        out = self.out
        return {
            "B": self._mat(Be, n), "J": self._mat(Je, n),
            "D": tuple(self._mat(e, n) for e, _ in self.Dparts),
            "B_mv": _LazyMV(lambda: (self._mat(Bmv, n), self._slopes(out["B"], n), st)),
            "J_mv": (self._mat(Jmv, n), self._slopes(out["J"], n), st),
            "D_mv": _LazyMV(lambda: (tuple(self._mat(mv, n) for _, mv in self.Dparts),
                                     tuple(self._slopes(F, n) for F in out["D"]), st),
                            numpy=lambda: self.phi_arrays(n)),
        }

    def phi_arrays(self, n: int) -> tuple:
        """``(D, centres, slopes, steps)`` of box ``n`` as the float arrays :func:`phi_covering` takes."""
        Dm = np.array([e[0][:, :, n] for e, _ in self.Dparts])
        Dr = np.array([e[1][:, :, n] for e, _ in self.Dparts])
        Cm = np.array([mv[0][:, :, n] for _, mv in self.Dparts])
        Cr = np.array([mv[1][:, :, n] for _, mv in self.Dparts])
        Sm = np.array([[F.m[:, :, 1 + k, n] for k in range(3)] for F in self.out["D"]])
        steps = [(0.0, float(self.h[k, n])) for k in range(3)]
        return (Dm, Dr), (Cm, Cr), (Sm, np.zeros_like(Sm)), steps

    def lambda_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)`` (N,): bounds of the eigenvalues of ``B`` over every box of the batch, the
        better of :func:`eig_bounds_mv_many` on its mean-value set (``C + Σ_k L_k dq_k``) met with
        its enclosure and :func:`weyl_bounds_many` on the enclosure (as
        :func:`lyapforce.plant.intervals._eig_bounds_mv` with ``direct=True``).

        Returns
        -------
        tuple of ndarray
        """
        if self._lam is None:
            self._lam = form_eig_bounds(self.out["B"], self.parts["B"])
        return self._lam

    def sigma_bounds(self) -> np.ndarray:
        """Lower bounds (N,) of σ_min(J) over every box of the batch (:func:`sigma_min_lb_many`).

        Returns
        -------
        ndarray
        """
        if self._sigma is None:
            self._sigma = form_sigma_bounds(self.out["J"], self.parts["J"])
        return self._sigma

    def phi_frobenius(self) -> np.ndarray:
        """``φ ≤ ‖[vec D_1, vec D_2, vec D_3]‖₂`` (N,) over every box of the batch, as
        :func:`lyapforce.plant.intervals._phi_frobenius`: the Gram matrix of the ``D_i`` in
        ball arithmetic, its largest eigenvalue bounded by :func:`weyl_bounds_many`.

        Returns
        -------
        ndarray
        """
        if self._phi is None:
            self._phi = phi_frobenius_many([e for e, _ in self.Dparts])
        return self._phi

    def phi_cover(self, ns: Sequence[int], targets: np.ndarray, max_cells: int) -> np.ndarray:
        """:func:`phi_covering_many` for the boxes ``ns`` of the batch (the covering's bounds of φ).

        Parameters
        ----------
        ns : sequence of int
            Boxes of the batch.
        targets : ndarray
            Their targets.
        max_cells : int
            Cells per box at most.

        Returns
        -------
        ndarray
        """
        idx = np.asarray(ns, dtype=int)
        Dm = np.stack([e[0][..., idx] for e, _ in self.Dparts])
        Dr = np.stack([e[1][..., idx] for e, _ in self.Dparts])
        Cm = np.stack([mv[0][..., idx] for _, mv in self.Dparts])
        Cr = np.stack([mv[1][..., idx] for _, mv in self.Dparts])
        Sm = np.stack([np.stack([F.m[:, :, 1 + k][..., idx] * self.ctx.h[k, idx] for k in range(3)])
                       for F in self.out["D"]])
        Sr = _up(U * np.abs(Sm))  # the products L_k h_k rounded to nearest
        return phi_covering_many((Dm, Dr), (Cm, Cr), (Sm, Sr), np.asarray(targets, dtype=float), max_cells)

    def phi_radius(self, n: int) -> float:
        """``‖radii of D‖_F`` of box ``n`` (a guide for whether the covering can pay off)."""
        return float(np.sqrt(sum(float(np.sum(e[1][..., n] ** 2)) for e, _ in self.Dparts)))

    def sharpen_pencil(
        self, ns: Sequence[int], lam_lo: np.ndarray, lam_hi: np.ndarray, targets: tuple[float, float],
    ) -> tuple[np.ndarray, np.ndarray]:
        """:func:`sharpen_pencil_many` for the boxes ``ns`` of the batch (``B_Q`` and ``J`` of the batch).

        Parameters
        ----------
        ns : sequence of int
            Boxes of the batch.
        lam_lo, lam_hi : ndarray
            Their proven bounds so far, kg.
        targets : (float, float)
            The values of λ_m and λ_M the search needs, kg.

        Returns
        -------
        tuple of ndarray
            The sharpened ``(lam_lo, lam_hi)``.
        """
        if self._jtj is None:
            J = self.out["J"]
            self._jtj = J.T() @ J
        return sharpen_pencil_many(self.out["M"], self._jtj, self.parts["B"][1][0], ns, (lam_lo, lam_hi), targets)

    def qmat_parts(self, name: str, n: int) -> tuple:
        """Form ``name`` (``"J"``, ``"M"``, ...) of box ``n`` as arb parts ``(centre, variables
        (Q_c, Q), c, l, p, r)``: what :func:`lyapforce.plant.intervals.qmat_of_batch` makes a
        :class:`~lyapforce.plant.intervals.QMat` of (this module imports nothing of it)."""
        F = self.out[name]
        Q = [arb(float(self.qc[k, n]), float(self.h[k, n])) for k in range(3)]
        qc = [arb(float(self.qc[k, n])) for k in range(3)]
        c = _arb_matrix(F.m[:, :, 0, n], None)
        l = [_arb_matrix(F.m[:, :, 1 + k, n], None) for k in range(3)]  # noqa: E741
        p = [_arb_matrix(F.m[:, :, 4 + j, n], None) for j in range(6)]
        rr = F.rr[:, :, n]
        r = _arb_matrix(np.zeros_like(rr), rr)
        return qc, Q, c, l, p, r


def half_widths(lo: np.ndarray, hi: np.ndarray, qc: np.ndarray) -> np.ndarray:
    """``h ≥ max(hi − qc, qc − lo)`` (rounded up), so that ``[lo, hi] ⊆ qc ± h``."""
    return _up(np.maximum(hi - qc, qc - lo))



# --------------------------------------------------------------------------- Φ: the covering of the sphere, cells batched
# Directed rounding by one ulp: under round to nearest the exact result of an operation lies
# within half an ulp of the computed one, so stepping to the next float outwards bounds it.
def _dn(x: np.ndarray) -> np.ndarray:
    return np.nextafter(x, -np.inf)


def _upn(x: np.ndarray) -> np.ndarray:
    return np.nextafter(x, np.inf)


def mr_of(A) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001 - arb_mat
    """``(mid, rad)`` float arrays of a ball matrix, the float ball containing the arb one.

    Parameters
    ----------
    A : arb_mat
        The ball matrix.

    Returns
    -------
    tuple of ndarray
        Midpoints (nearest floats) and radii (rounded up, covering the midpoints' rounding).
    """
    n, m = A.nrows(), A.ncols()
    mid = np.empty((n, m))
    rad = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            a = A[i, j]
            am = a.mid()
            f = float(am)
            r = a.rad()
            if arb(f) != am:  # a midpoint beyond float precision: cover the difference
                r = r + abs(am - f)
            mid[i, j] = f
            rad[i, j] = float(r.upper()) if arb(float(r.upper())) >= r.upper() else _upn(float(r.upper()))
    return mid, rad


def _bmm(Am: np.ndarray, Ar: np.ndarray, Bm: np.ndarray, Br: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ball product (midpoint-radius, rigorous; module docstring items 1-2)."""
    am, bm = np.abs(Am), np.abs(Bm)
    return _mm(Am, Bm), _up(_mm(am, Br) + _mm(Ar, bm + Br) + G * _mm(am, bm))


def _combine(c: np.ndarray, Xm: np.ndarray, Xr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``Σ_i c_i X_i`` for exact coefficients ``c`` (3, M) and ball matrices ``X_i`` (3, 3, 3): (3, 3, M)."""
    m = np.einsum("iab,iM->abM", Xm, c)
    ac = np.abs(c)
    r = _up(np.einsum("iab,iM->abM", Xr, ac) + G * np.einsum("iab,iM->abM", np.abs(Xm), ac))
    return m, r


def _combine_per(c: np.ndarray, Xm: np.ndarray, Xr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``Σ_i c_i X_i`` with a matrix per cell: ``c`` (3, M), ``X`` (3, 3, 3, M)."""
    m = np.einsum("iabM,iM->abM", Xm, c)
    ac = np.abs(c)
    r = _up(np.einsum("iabM,iM->abM", Xr, ac) + G * np.einsum("iabM,iM->abM", np.abs(Xm), ac))
    return m, r


#: The Gershgorin scalings α of :func:`lyapforce.plant.intervals._gershgorin`.
_ALPHAS = (1.0, 0.3, 0.1, 0.03, 0.01, 0.003)


@cache
def _ratios(n: int = 3) -> np.ndarray:
    """``s_i/s_j`` (upper bounds) of the scalings ``s = α e_k + (1 − e_k)``: (len(_ALPHAS), 2, n, n),
    k = 0 then n − 1. Diagonal entries 0 (the discs' radii skip them)."""
    R = np.ones((len(_ALPHAS), 2, n, n))
    for a, alpha in enumerate(_ALPHAS):
        inv_alpha = float(_upn(1.0 / alpha))  # ≥ 1/α
        for kk, k in enumerate((0, n - 1)):
            R[a, kk, k, :] = alpha  # i = k: α / 1, exact
            R[a, kk, :, k] = inv_alpha  # j = k: 1 / α
    R[:, :, np.arange(n), np.arange(n)] = 0.0
    R.setflags(write=False)
    return R


def _gershgorin_many(Tm: np.ndarray, Tr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi)`` (M,): Gershgorin bounds of the eigenvalues of every real-spectrum matrix in
    the balls ``T`` (n, n, M), after the similarity ``diag(s) T diag(s)⁻¹`` with ``s = α e_k + (1 − e_k)``
    (``k = 0`` for lo, ``k = n − 1`` for hi), best of :data:`_ALPHAS` (as :func:`~lyapforce.plant.intervals._gershgorin`)."""
    a = _up(np.abs(Tm) + Tr)  # ≥ |T'_ij|
    rad = _up(np.einsum("akij,ijM->akiM", _ratios(Tm.shape[0]), a))  # disc radii, (alpha, k, i, M)
    dm, dr = np.diagonal(Tm).T, np.diagonal(Tr).T  # (n, M)
    dlo = _dn(dm - dr)
    dhi = _upn(dm + dr)
    lo = np.max(np.min(_dn(dlo[None] - rad[:, 0]), axis=1), axis=0)
    hi = np.min(np.max(_upn(dhi[None] + rad[:, 1]), axis=1), axis=0)
    return lo, hi


def _congruence(V: np.ndarray, Xm: np.ndarray, Xr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``Vᵀ X V`` for exact float ``V`` (n, n, M) and balls ``X`` (n, n, K, M): midpoints and radii."""
    Vb = V[:, :, None, :]
    Va = np.abs(Vb)
    Vt, Vta = Vb.transpose(1, 0, 2, 3), Va.transpose(1, 0, 2, 3)
    Ym = _mm(Xm, Vb)
    Yr = _up(_mm(Xr, Va) + G * _mm(np.abs(Xm), Va))
    Pm = _mm(Vt, Ym)
    Pr = _up(_mm(Vta, Yr) + G * _mm(Vta, np.abs(Ym)))
    return Pm, Pr


def eig_bounds_mv_many(
    box: tuple[np.ndarray, np.ndarray], centre: tuple[np.ndarray, np.ndarray],
    slopes: Sequence[tuple[np.ndarray, np.ndarray]], steps: Sequence[tuple[float, float]],
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`lyapforce.plant.intervals._eig_bounds_mv` (``direct=False``) for M ball matrices (n, n, M) at once.

    With ``V`` the float eigenvectors of the centre's midpoints, ``T = VᵀCV + Σ_n (VᵀG_nV) steps_n``
    met with ``VᵀAV``, scaled Gershgorin discs bound the eigenvalues of T and Ostrowski's
    theorem (``θ ∈ [1 − η, 1 + η]``, ``η ≥ ‖VᵀV − I‖_F``) carries them back. Every rounding is
    bounded (module docstring; signed results are stepped one ulp outwards, which bounds a
    round-to-nearest result); ``(-inf, inf)`` where a value is not finite or ``η ≥ 1/2``.

    Parameters
    ----------
    box : (mid, rad)
        Ball matrices ``A`` (n, n, M) holding the matrices bounded.
    centre : (mid, rad)
        ``C`` (n, n, M) of the mean-value set ``C + Σ_n G_n steps_n``.
    slopes : sequence of (mid, rad)
        ``G_n``, each (n, n, M).
    steps : sequence of (float, float)
        ``steps_n`` as (midpoint, radius), the same for every matrix.

    Returns
    -------
    tuple of ndarray
        ``(lo, hi)`` (M,): ``lo ≤ λ_min``, ``λ_max ≤ hi`` for every symmetric matrix in both sets.
    """
    Cm, Cr = centre
    n, M = Cm.shape[0], Cm.shape[2]
    S = 0.5 * (Cm + Cm.transpose(1, 0, 2))  # any symmetric float matrix serves (a guide)
    finite = np.all(np.isfinite(S).reshape(-1, M), axis=0) & _in_range(Cm, Cr, box[0], box[1])
    for g in slopes:
        finite &= _in_range(g[0], g[1])
    S = np.where(finite[None, None, :], S, 0.0)
    _w, Vn = np.linalg.eigh(np.moveaxis(S, -1, 0))
    V = np.moveaxis(Vn, 0, -1)  # (n, n, M), exact floats
    Xm = np.stack([Cm, box[0]] + [g[0] for g in slopes], axis=2)
    Xr = np.stack([Cr, box[1]] + [g[1] for g in slopes], axis=2)
    Pm, Pr = _congruence(V, Xm, Xr)
    sm = np.array([float(x[0]) for x in steps])[None, None, :, None]
    sr = np.array([float(x[1]) for x in steps])[None, None, :, None]
    Gm, Gr = Pm[:, :, 2:], Pr[:, :, 2:]
    # (G ± Gr)(s ± sr) ⊆ G s ± (|G| sr + Gr (|s| + sr)); the sum of the four terms rounded
    Qm = Gm * sm
    Tm = Pm[:, :, 0] + Qm.sum(axis=2)
    Tr = _up(Pr[:, :, 0] + np.sum(np.abs(Gm) * sr + Gr * (np.abs(sm) + sr), axis=2)
             + G * (np.abs(Pm[:, :, 0]) + np.sum(np.abs(Qm), axis=2)))
    Bm, Br = Pm[:, :, 1], Pr[:, :, 1]
    lo = np.maximum(_dn(Tm - Tr), _dn(Bm - Br))
    hi = np.minimum(_upn(Tm + Tr), _upn(Bm + Br))
    meet = lo <= hi
    mid = 0.5 * (lo + hi)
    rad = _upn(np.maximum(_upn(hi - mid), _upn(mid - lo)))
    Tm, Tr = np.where(meet, mid, Tm), np.where(meet, rad, Tr)
    # η ≥ ‖VᵀV − I‖_F: |fl(VᵀV) − VᵀV| ≤ G |Vᵀ||V|, the subtraction of I stepped outwards
    Em = _mm(V.transpose(1, 0, 2), V)
    Ea = _up(_upn(np.abs(Em - np.eye(n)[:, :, None])) + G * _mm(np.abs(V).transpose(1, 0, 2), np.abs(V)))
    eta = _upn(np.sqrt(_up(np.sum(Ea * Ea, axis=(0, 1)))))
    lo_t, hi_t = _gershgorin_many(Tm, Tr)
    ok = finite & (eta < 0.5) & np.all(np.isfinite(Tr).reshape(-1, M), axis=0)
    eta = np.where(ok, eta, 0.0)
    p1, m1 = _upn(1.0 + eta), _dn(1.0 - eta)
    lo = np.where(lo_t > 0, _dn(lo_t / p1), _dn(lo_t / m1))
    hi = np.where(hi_t > 0, _upn(hi_t / m1), _upn(hi_t / p1))
    lo = np.where(ok & np.isfinite(lo), lo, -np.inf)
    hi = np.where(ok & np.isfinite(hi), hi, np.inf)
    return lo, hi


def _transform(Ut: np.ndarray, V: np.ndarray, Xm: np.ndarray, Xr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``Uᵀ X V`` for exact float ``Uᵀ``, ``V`` (3, 3, M) and balls ``X`` (3, 3, K, M)."""
    Vb, Ub = V[:, :, None, :], Ut[:, :, None, :]
    Va, Ua = np.abs(Vb), np.abs(Ub)
    Ym = _mm(Xm, Vb)
    Yr = _up(_mm(Xr, Va) + G * _mm(np.abs(Xm), Va))
    Pm = _mm(Ub, Ym)
    Pr = _up(_mm(Ua, Yr) + G * _mm(Ua, np.abs(Ym)))
    return Pm, Pr


def _orth_defect_many(V: np.ndarray) -> np.ndarray:
    """``η ≥ ‖VᵀV − I‖_F`` (M,) for exact float ``V`` (n, n, M)."""
    Em = _mm(V.transpose(1, 0, 2), V)
    Ea = _up(_upn(np.abs(Em - np.eye(V.shape[0])[:, :, None])) + G * _mm(np.abs(V).transpose(1, 0, 2), np.abs(V)))
    return _upn(np.sqrt(_up(np.sum(Ea * Ea, axis=(0, 1)))))


def phi_frobenius_many(D: Sequence[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """``φ ≤ ‖[vec D_1, …, vec D_m]‖₂`` (N,) for ball tensors ``D_i`` (mid, rad), each (m, m, N),
    as :func:`lyapforce.plant.intervals._phi_frobenius`: the Gram matrix of the ``D_i`` in
    ball arithmetic (inner products of m² ≤ 36 terms, inside the rounding bound ``G``), its
    largest eigenvalue bounded by :func:`weyl_bounds_many`.

    Parameters
    ----------
    D : sequence of (ndarray, ndarray)
        ``D_i`` over each box (``∂B/∂x_i``), midpoints and radii.

    Returns
    -------
    ndarray
        ``inf`` where nothing is proved.
    """
    # the Gram matrix ⟨D_i, D_j⟩ (i, j over the first axis, the sum over both matrix axes)
    return _sqrt_top_eig_of_products(D, "iabn,jabn->ijn")


def _sqrt_top_eig_of_products(D: Sequence[tuple[np.ndarray, np.ndarray]], spec: str) -> np.ndarray:
    """``√λ_max`` (N,) of the sums of products ``einsum(spec, D, D)`` of the ball tensor ``D``
    (stacked on a first axis), in ball arithmetic: ``Σ m m' ± Σ (|m| r' + r (|m'| + r'))`` plus
    ``G Σ |m||m'|`` of rounding (sums of at most 36 products, inside ``G``), the eigenvalue
    bounded by :func:`weyl_bounds_many`; ``inf`` where nothing is proved."""
    Dm = np.stack([e[0] for e in D])
    Dr = np.stack([e[1] for e in D])
    am = np.abs(Dm)
    Sm = np.einsum(spec, Dm, Dm)
    Sr = _up(np.einsum(spec, am, Dr) + np.einsum(spec, Dr, am + Dr) + G * np.einsum(spec, am, am))
    _lo, hi = weyl_bounds_many(Sm, Sr)
    phi = _upn(np.sqrt(np.maximum(hi, 0.0)))
    return np.where(np.isfinite(phi), phi, np.inf)


def phi_stack_many(D: Sequence[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """``φ ≤ ‖[D_1 … D_m]‖₂ = √λ_max(Σ_i D_i D_iᵀ)`` (N,) for ball tensors ``D_i`` (mid, rad), each
    (n, n, N).

    For a unit ``e``, ``Σ_i e_i D_i = [D_1 … D_m] (e ⊗ I)`` and ``‖e ⊗ I‖₂ = 1``, so the bound
    holds for any matrices (no symmetry used). It is a different relaxation from
    :func:`phi_frobenius_many` (neither is always the smaller; take the minimum): on the UR5's
    whole arm, tool pointing down, it is 8-16 % above φ where that one is 28-48 % above
    (measured at 8 random poses of the 6-DOF benchmark box). ``Σ_i D_i D_iᵀ`` in ball
    arithmetic (sums of ``m·n ≤ 36`` products, inside the rounding bound ``G``), its largest
    eigenvalue bounded by :func:`weyl_bounds_many`.

    Parameters
    ----------
    D : sequence of (ndarray, ndarray)
        ``D_i`` over each box (``∂B/∂x_i``), midpoints and radii.

    Returns
    -------
    ndarray
        ``inf`` where nothing is proved.
    """
    # (Σ_i D_i D_iᵀ)_ab = Σ_i Σ_k D_iak D_ibk
    return _sqrt_top_eig_of_products(D, "iakn,ibkn->abn")


def _scaled_slopes(F: BForm) -> list[tuple[np.ndarray, np.ndarray]]:
    """The linear parts ``L_k dq_k = (L_k h_k) t``, ``t ∈ [−1, 1]``, of a form's boxes (balls of
    the rounded products ``L_k h_k``): the steps differ by box, so the slopes carry them."""
    sl = []
    for k in range(F.ctx.n):
        gm = F.m[:, :, 1 + k] * F.ctx.h[k]
        sl.append((gm, _up(U * np.abs(gm))))
    return sl


def form_eig_bounds(F: BForm, parts: tuple) -> tuple[np.ndarray, np.ndarray]:
    """Bounds ``(lo, hi)`` (N,) of the eigenvalues of the symmetric matrices a form holds over
    each of its boxes: the better of :func:`eig_bounds_mv_many` on the mean-value set
    ``C + Σ_k L_k dq_k`` met with the enclosure, and :func:`weyl_bounds_many` on the enclosure
    (as :func:`lyapforce.plant.intervals._eig_bounds_mv` with ``direct=True``).

    Parameters
    ----------
    F : BForm
        An n×n form (``B`` of the batch).
    parts : tuple
        ``(F.enclosure_parts(), F.enclosure_parts(mv=True))``.

    Returns
    -------
    tuple of ndarray
    """
    box, cen = parts
    lo, hi = eig_bounds_mv_many(box, cen, _scaled_slopes(F), [(0.0, 1.0)] * F.ctx.n)
    dlo, dhi = weyl_bounds_many(*box)
    return np.maximum(lo, dlo), np.minimum(hi, dhi)


def form_sigma_bounds(F: BForm, parts: tuple) -> np.ndarray:
    """Lower bounds (N,) of σ_min over each box of an n×n form (:func:`sigma_min_lb_many`).

    Parameters
    ----------
    F : BForm
        The form (``J`` or ``J_x`` of the batch).
    parts : tuple
        ``(F.enclosure_parts(), F.enclosure_parts(mv=True))``.

    Returns
    -------
    ndarray
        ``-inf`` where nothing is proved.
    """
    box, cen = parts
    return sigma_min_lb_many(box, cen, _scaled_slopes(F), [(0.0, 1.0)] * F.ctx.n)


def sigma_min_lb_many(
    box: tuple[np.ndarray, np.ndarray], centre: tuple[np.ndarray, np.ndarray],
    slopes: Sequence[tuple[np.ndarray, np.ndarray]], steps: Sequence[tuple[float, float]],
) -> np.ndarray:
    """:func:`lyapforce.plant.intervals._sigma_min_lb_mv` for M ball matrices (n, n, M) at once.

    The better of Weyl's bound for singular values, ``σ_min(J') ≥ σ_min(J_m) − ‖J' − J_m‖_F``
    (``σ_min(J_m)² ≥`` the lower bound of :func:`weyl_bounds_many` on ``J_mᵀJ_m``), and the
    bound through the float SVD ``U, V`` of the centre: ``T = UᵀCV + Σ_n (UᵀG_nV) steps_n``
    met with ``UᵀJV``, ``σ_min(T) ≥ min_i |T_ii| − ‖offdiag T‖_F`` and
    ``σ_min(J) ≥ σ_min(T)/√((1 + η_U)(1 + η_V))``.

    Parameters
    ----------
    box : (mid, rad)
        Ball matrices holding ``J`` (3, 3, M).
    centre : (mid, rad)
        ``C`` of the mean-value set ``C + Σ_n G_n steps_n``.
    slopes : sequence of (mid, rad)
        ``G_n``.
    steps : sequence of (float, float)
        ``steps_n`` (midpoint, radius).

    Returns
    -------
    ndarray (M,)
        Lower bounds (``-inf`` where none could be proved).
    """
    Jm, Jr = box
    finite = _in_range(Jm, Jr, centre[0], centre[1])
    for g in slopes:
        finite &= _in_range(g[0], g[1])
    Jm = np.where(finite[None, None], Jm, 0.0)
    # Weyl: JmᵀJm (ball, exact inputs) bounded below; ‖J' − Jm‖_F ≤ ‖Jr‖_F
    Gm = _mm(Jm.transpose(1, 0, 2), Jm)
    Gr = _up(G * _mm(np.abs(Jm).transpose(1, 0, 2), np.abs(Jm)))
    glo, _ = weyl_bounds_many(Gm, Gr)
    s0 = _dn(np.sqrt(_dn(np.maximum(glo, 0.0))))
    fro = _upn(np.sqrt(_up(np.sum(Jr * Jr, axis=(0, 1)))))
    base = _dn(s0 - fro)
    # through the SVD of the centre
    Cm, Cr = centre
    Cs = np.where(finite[None, None], Cm, 0.0)
    Un, _sv, Vtn = np.linalg.svd(np.moveaxis(Cs, -1, 0))
    U = np.moveaxis(Un, 0, -1)
    V = np.moveaxis(Vtn.transpose(0, 2, 1), 0, -1)
    Ut = U.transpose(1, 0, 2)
    Xm = np.stack([Cm, box[0]] + [g[0] for g in slopes], axis=2)
    Xr = np.stack([Cr, box[1]] + [g[1] for g in slopes], axis=2)
    Pm, Pr = _transform(Ut, V, np.where(np.isfinite(Xm), Xm, 0.0), np.where(np.isfinite(Xr), Xr, np.inf))
    sm = np.array([float(x[0]) for x in steps])[None, None, :, None]
    sr = np.array([float(x[1]) for x in steps])[None, None, :, None]
    Hm, Hr = Pm[:, :, 2:], Pr[:, :, 2:]
    Qm = Hm * sm
    Tm = Pm[:, :, 0] + Qm.sum(axis=2)
    Tr = _up(Pr[:, :, 0] + np.sum(np.abs(Hm) * sr + Hr * (np.abs(sm) + sr), axis=2)
             + G * (np.abs(Pm[:, :, 0]) + np.sum(np.abs(Qm), axis=2)))
    Bm, Br = Pm[:, :, 1], Pr[:, :, 1]
    lo = np.maximum(_dn(Tm - Tr), _dn(Bm - Br))
    hi = np.minimum(_upn(Tm + Tr), _upn(Bm + Br))
    meet = lo <= hi
    # |T'_ij| ≤ max(|lo|, |hi|); |T'_ii| ≥ the distance of [lo, hi] from 0 (0 if it contains 0)
    lo = np.where(meet, lo, _dn(Tm - Tr))
    hi = np.where(meet, hi, _upn(Tm + Tr))
    absup = np.maximum(np.abs(lo), np.abs(hi))
    dlo, dhi = np.diagonal(lo).T, np.diagonal(hi).T  # (n, M)
    dabs = np.where(dlo > 0, dlo, np.where(dhi < 0, -dhi, 0.0))
    diag = np.min(dabs, axis=0)
    offmask = (~np.eye(lo.shape[0], dtype=bool))[:, :, None]
    off = _upn(np.sqrt(_up(np.sum(np.where(offmask, absup * absup, 0.0), axis=(0, 1)))))
    sig_t = _dn(diag - off)
    eu, ev = _orth_defect_many(U), _orth_defect_many(V)
    scale = _upn(np.sqrt(_up((1.0 + eu) * (1.0 + ev))))
    mv = np.where(sig_t > 0, _dn(sig_t / scale), sig_t)
    ok = finite & (eu < 0.5) & (ev < 0.5) & np.isfinite(mv)
    out = np.where(ok, np.maximum(base, mv), np.where(finite, base, -np.inf))
    return np.where(np.isfinite(out), out, -np.inf)


def weyl_bounds_many(Am: np.ndarray, Ar: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weyl's bounds ``λ(S) ∓ ‖R‖₂`` for every symmetric matrix in the balls ``(Am, Ar)`` (n, n, M).

    ``S`` is the float symmetric part of the midpoints and ``R_ij ≥ |A'_ij − S_ij|`` for every
    symmetric member (each of the entries ``(i, j)``, ``(j, i)`` holds ``A'_ij``);
    ``‖R‖₂ ≤ min(‖R‖_F, max row sum)``. The eigenvalues of the float ``S`` are bounded by
    :func:`eig_bounds_mv_many` (rotated into its float eigenvectors: tight to rounding), as
    :func:`lyapforce.plant.intervals._eig_bounds` proves them by Sylvester's criterion.

    Parameters
    ----------
    Am, Ar : ndarray (n, n, M)
        Midpoints and radii.

    Returns
    -------
    tuple of ndarray
        ``(lo, hi)`` (M,).
    """
    ok = _in_range(Am, Ar)
    Am, Ar = np.where(ok, Am, 0.0), np.where(ok, Ar, np.inf)
    S = 0.5 * (Am + Am.transpose(1, 0, 2))
    d1 = _up(_upn(np.abs(Am - S)) + Ar)
    d2 = _up(_upn(np.abs(Am.transpose(1, 0, 2) - S)) + Ar.transpose(1, 0, 2))
    R = np.minimum(d1, d2)
    fro = _upn(np.sqrt(_up(np.sum(R * R, axis=(0, 1)))))
    row = _up(np.max(np.sum(R, axis=1), axis=0))
    r = np.minimum(fro, row)
    z = np.zeros_like(S)
    slo, shi = eig_bounds_mv_many((S, z), (S, z), [], [])
    lo, hi = _dn(slo - r), _upn(shi + r)
    return np.where(ok & np.isfinite(lo), lo, -np.inf), np.where(ok & np.isfinite(hi), hi, np.inf)


def phi_covering(
    D: tuple[np.ndarray, np.ndarray], centres: tuple[np.ndarray, np.ndarray],
    slopes: tuple[np.ndarray, np.ndarray], steps: Sequence[tuple[float, float]],
    target: float, max_cells: int,
) -> float:
    """Upper bound of ``φ = max_{‖e‖=1} ‖Σ e_i D_i‖`` by the covering of the sphere, cells in batches.

    The covering of :func:`lyapforce.plant.intervals._phi_ub` (each cell of a cube face, of
    centre direction ``e_C`` and angular radius δ: ``φ ≤ max_C ‖Σ e_{C,i} D_i‖ / (‖e_C‖ cos δ)``),
    each cell's norm bounded through the mean-value form (:func:`eig_bounds_mv_many`). Cells
    are refined in rounds, the worst first, until the bound is at most ``target`` or about
    ``max_cells`` cells have been evaluated.

    Parameters
    ----------
    D : (mid, rad), each (3, 3, 3)
        ``D_i`` (first axis i) over the box.
    centres, slopes : (mid, rad)
        ``D_i ∈ centres_i + Σ_n slopes_i[n] steps_n``: centres (3, 3, 3), slopes (3, 3, 3, 3) (i, n, a, b).
    steps : sequence of 3 (mid, rad)
    target : float
    max_cells : int

    Returns
    -------
    float
        The bound (``inf`` if no cell could be bounded).
    """
    cells = np.array([(f, u0, u0 + 1.0, v0, v0 + 1.0) for f in range(3) for u0 in (-1.0, 0.0)
                      for v0 in (-1.0, 0.0)])
    done_max = -np.inf
    count = 0
    while True:
        b = _cell_bounds(cells, D, centres, slopes, steps)
        count += len(cells)
        worst = max(done_max, float(np.max(b)))
        if worst <= target or count >= max_cells:
            return worst
        bad = b > target
        if 4 * int(bad.sum()) > max_cells - count + 3:
            return worst  # the budget cannot split every cell above the target: no refinement can finish
        done_max = max(done_max, float(np.max(b[~bad])) if (~bad).any() else -np.inf)
        f, u0, u1, v0, v1 = cells[bad].T
        um, vm = 0.5 * (u0 + u1), 0.5 * (v0 + v1)
        cells = np.concatenate([
            np.stack([f, a0, a1, b0, b1], axis=1)
            for a0, a1 in ((u0, um), (um, u1)) for b0, b1 in ((v0, vm), (vm, v1))
        ])


def _cell_bounds(cells: np.ndarray, D: tuple, centres: tuple, slopes: tuple, steps: Sequence,
                 bidx: np.ndarray | None = None) -> np.ndarray:
    """Upper bounds of ``‖Σ e_{C,i} D_i‖ / (‖e_C‖ cos δ_C)`` over the cells (M, 5) ``(face, u0, u1, v0, v1)``
    (``bidx``: the box of each cell, the arrays then carrying a last axis of boxes)."""
    M = len(cells)
    f = cells[:, 0].astype(int)
    u0, u1, v0, v1 = cells[:, 1], cells[:, 2], cells[:, 3], cells[:, 4]
    uc, vc = 0.5 * (u0 + u1), 0.5 * (v0 + v1)  # dyadic: exact
    c = np.zeros((3, M))
    idx = np.arange(M)
    c[f, idx] = 1.0
    c[(f + 1) % 3, idx] = uc
    c[(f + 2) % 3, idx] = vc
    if bidx is None:
        Lm, Lr = _combine(c, *D)
        Cm, Cr = _combine(c, *centres)
        Sm, Sr = slopes
        sl = [_combine(c, Sm[:, n], Sr[:, n]) for n in range(Sm.shape[1])]
    else:
        Lm, Lr = _combine_per(c, D[0][..., bidx], D[1][..., bidx])
        Cm, Cr = _combine_per(c, centres[0][..., bidx], centres[1][..., bidx])
        Sm, Sr = slopes
        sl = [_combine_per(c, Sm[:, n][..., bidx], Sr[:, n][..., bidx]) for n in range(Sm.shape[1])]
    lo, hi = eig_bounds_mv_many((Lm, Lr), (Cm, Cr), sl, steps)
    norm = np.maximum(hi, -lo)
    norm_c = _dn(np.sqrt(_dn(_dn(1.0 + _dn(uc * uc)) + _dn(vc * vc))))
    du, dv = u1 - u0, v1 - v0
    half_diag_sq = _upn(_upn(_upn(du * du) + _upn(dv * dv)) * 0.25)
    cos_delta = _dn(1.0 - _upn(half_diag_sq * 0.5))
    den = _dn(norm_c * cos_delta)
    out = np.where(cos_delta > 0, _upn(norm / np.where(den > 0, den, 1.0)), np.inf)
    return np.where(np.isfinite(out) & (den > 0), out, np.inf)


# --------------------------------------------------------------------------- the pencil test, batched
def sharpen_pencil_many(
    Mf: BForm, JtJ: BForm, B_centre: np.ndarray, ns: Sequence[int], bounds: tuple[np.ndarray, np.ndarray],
    targets: tuple[float, float],
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`lyapforce.plant.intervals._pencil_bounds` for the boxes ``ns`` of a batch at once.

    The same steps — the target first if it lies between the bound and the centre's
    eigenvalue, then bisection, three tests a side — each round's tests of every box
    proved together by :func:`pencil_positive_many`. ``B = J⁻ᵀ B_Q J⁻¹`` for the ``J`` whose
    ``JᵀJ`` is given: the 3-coordinate model's Jacobian, or ``J_x`` of the 6-coordinate one.

    Parameters
    ----------
    Mf, JtJ : BForm
        ``B_Q`` and ``JᵀJ`` over the batch's boxes.
    B_centre : ndarray (n, n, N)
        Midpoints of B at the boxes' centres (a guide: where to test).
    ns : sequence of int
        Boxes of the batch.
    bounds : (ndarray, ndarray)
        Their proven ``(λ_min, λ_max)`` bounds so far, kg.
    targets : (float, float)
        The values of λ_m and λ_M the search needs, kg.

    Returns
    -------
    tuple of ndarray
        The sharpened ``(lam_lo, lam_hi)``, each at least as tight as ``bounds``.
    """
    idx = np.asarray(ns, dtype=int)
    Bm = B_centre[:, :, idx]
    S = 0.5 * (Bm + Bm.transpose(1, 0, 2))
    S = np.where(np.isfinite(S), S, 0.0)
    w = np.linalg.eigvalsh(np.moveaxis(S, -1, 0))
    out = []
    for bound, est, target, sign in ((np.asarray(bounds[0], float), w[:, 0], targets[0], 1.0),
                                     (np.asarray(bounds[1], float), w[:, -1], targets[1], -1.0)):
        active = (sign * (est - bound) > 0) & ~(sign * (bound - target) >= 0)
        good, bad = bound.copy(), est.copy()
        between = (sign * (target - bound) > 0) & (sign * (est - target) > 0)
        mu = np.where(between, target, 0.5 * (bound + est))
        for _ in range(3):
            sel = np.flatnonzero(active)
            if len(sel) == 0:
                break
            pos = pencil_positive_many(Mf, JtJ, idx[sel], mu[sel], np.full(len(sel), sign))
            g = good[sel]
            b = bad[sel]
            g = np.where(pos, mu[sel], g)
            b = np.where(pos, b, mu[sel])
            good[sel], bad[sel] = g, b
            mu[sel] = 0.5 * (g + b)
        out.append(np.where(active, good, bound))
    return out[0], out[1]


def pencil_positive_many(Mf: BForm, JtJ: BForm, idx: np.ndarray, mu: np.ndarray, sign: np.ndarray) -> np.ndarray:
    """Whether ``sign (B_Q − μ JᵀJ) ≻ 0`` is proved over box ``idx[p]``, for each p (bool (P,)).

    The forms ``A = sign (B_Q − μ JᵀJ)`` (coefficients rounded to nearest, their errors
    ``G (|B_Q| + |μ| |JᵀJ|)`` folded into the remainder with ``|μ| ρ_{JᵀJ}``) of the selected
    boxes, their eigenvalues bounded below by :func:`eig_bounds_mv_many` on the mean-value set
    ``C + Σ_k L_k dq_k`` met with the enclosure: the batched form of the inverse-free test of
    :func:`lyapforce.plant.intervals._pencil_bounds` (``λ_min(B) > μ`` iff
    ``B_Q − μ JᵀJ ≻ 0``, by Sylvester's law of inertia).

    Parameters
    ----------
    Mf, JtJ : BForm
        ``B_Q`` and ``JᵀJ`` over the batch's boxes.
    idx : ndarray of int (P,)
        The box of each test.
    mu : ndarray (P,)
        The value tested, kg.
    sign : ndarray (P,)
        +1 (``λ_min > μ``) or −1 (``λ_max < μ``).

    Returns
    -------
    ndarray of bool (P,)
    """
    ctx = Mf.ctx
    sub = Ctx(ctx.h[:, idx])
    mm, jm = Mf.m[..., idx], JtJ.m[..., idx]
    m = sign * (mm - mu * jm)
    err = G * (np.abs(mm) + np.abs(mu) * np.abs(jm))
    A = BForm(m, _up(Mf.rr[..., idx] + np.abs(mu) * JtJ.rr[..., idx]), sub)._with_error(
        m, _up(Mf.rr[..., idx] + np.abs(mu) * JtJ.rr[..., idx]), err)
    ok = ctx.ok[idx] & sub.ok
    box = A.enclosure_parts()
    cen = A.enclosure_parts(mv=True)
    nv = sub.n
    # the steps dq_k ∈ [−h_k, h_k] differ by box: scale the slopes instead (exact: G_k h_k ⊆ ball)
    sl = []
    for k in range(nv):
        gm = A.m[:, :, 1 + k] * sub.h[k]
        sl.append((gm, _up(U * np.abs(gm))))
    lo, _hi = eig_bounds_mv_many(box, cen, sl, [(0.0, 1.0)] * nv)
    return ok & (lo > 0.0)


def phi_covering_many(
    D: tuple[np.ndarray, np.ndarray], centres: tuple[np.ndarray, np.ndarray],
    slopes: tuple[np.ndarray, np.ndarray], targets: np.ndarray, max_cells: int,
) -> np.ndarray:
    """:func:`phi_covering` for B boxes at once, the cells of all of them in each round.

    Parameters
    ----------
    D, centres : (mid, rad), each (3, 3, 3, B)
        ``D_i`` over each box and the centres of their mean-value forms (axes i, a, b, box).
    slopes : (mid, rad), each (3, 3, 3, 3, B)
        Slopes (axes i, n, a, b, box) already multiplied by the half-widths, so that
        ``D_i ∈ centres_i + Σ_n slopes_i[n] t_n`` with ``t_n ∈ [−1, 1]``.
    targets : ndarray (B,)
        Each box's target.
    max_cells : int
        Cells evaluated per box at most (about).

    Returns
    -------
    ndarray (B,)
        The bounds.
    """
    nb = len(targets)
    base = np.array([(f, u0, u0 + 1.0, v0, v0 + 1.0) for f in range(3) for u0 in (-1.0, 0.0)
                     for v0 in (-1.0, 0.0)])
    cells = np.tile(base, (nb, 1))
    bidx = np.repeat(np.arange(nb), len(base))
    done_max = np.full(nb, -np.inf)
    count = np.zeros(nb, dtype=int)
    result = np.full(nb, np.nan)
    while len(cells):
        b = _cell_bounds(cells, D, centres, slopes, [(0.0, 1.0)] * 3, bidx)
        np.add.at(count, bidx, 1)
        worst = done_max.copy()
        np.maximum.at(worst, bidx, b)
        bad = b > targets[bidx]
        nbad = np.zeros(nb, dtype=int)
        np.add.at(nbad, bidx, bad.astype(int))
        active = np.zeros(nb, dtype=bool)
        active[bidx] = True
        finish = active & ((worst <= targets) | (count >= max_cells) | (4 * nbad > max_cells - count + 3))
        result[finish] = worst[finish]
        go = active & ~finish
        good_max = np.full(nb, -np.inf)
        sel = ~bad & go[bidx]
        np.maximum.at(good_max, bidx[sel], b[sel])
        done_max = np.maximum(done_max, good_max)
        split = bad & go[bidx]
        f, u0, u1, v0, v1 = cells[split].T
        sb = bidx[split]
        um, vm = 0.5 * (u0 + u1), 0.5 * (v0 + v1)
        cells = np.concatenate([np.stack([f, a0, a1, b0, b1], axis=1)
                                for a0, a1 in ((u0, um), (um, u1)) for b0, b1 in ((v0, vm), (vm, v1))])
        bidx = np.concatenate([sb] * 4)
    return result


# --------------------------------------------------------------------------- the covering in m dimensions
def _cube_cell_bounds(face: np.ndarray, lo: np.ndarray, hi: np.ndarray, bidx: np.ndarray,
                      Dm: np.ndarray, Dr: np.ndarray) -> np.ndarray:
    """Upper bounds of ``‖Σ c_i D_i‖ / (‖c‖ cos δ)`` over cells of the faces ``x_f = 1`` of the cube.

    ``face`` (M,), ``lo, hi`` (M, m − 1): the cell's ranges of the other coordinates (dyadic,
    from bisections of ``[−1, 1]``); ``c`` the cell's centre (exact); ``Dm, Dr`` (m, n, n, B)
    the balls of ``D_i`` of each box, ``bidx`` (M,) the box of each cell.
    """
    M = len(face)
    m = Dm.shape[0]
    uc = 0.5 * (lo + hi)  # dyadic: exact
    c = np.empty((M, m))
    rows = np.arange(M)
    others = np.array([[j for j in range(m) if j != f] for f in range(m)])  # (m, m − 1)
    c[rows[:, None], others[face]] = uc
    c[rows, face] = 1.0
    Am, Ar = _combine_per(c.T, Dm[..., bidx], Dr[..., bidx])
    elo, ehi = weyl_bounds_many(Am, Ar)
    norm = np.maximum(ehi, -elo)
    # ‖c‖² ≥ 1 (the face's coordinate), the half-diagonal hd of the cell; for e in the cell's
    # cone, the triangle (0, c, e) gives sin∠(c, e) ≤ |e − c|/‖c‖ ≤ hd/‖c‖, and c·e ≥ 1 > 0
    # (each coordinate's cell lies on one side of 0 or is centred at 0), so
    # cos∠ ≥ √(1 − hd²/‖c‖²).
    c2 = np.ones(M)
    for j in range(m - 1):
        c2 = _dn(c2 + _dn(uc[:, j] * uc[:, j]))
    w = 0.5 * (hi - lo)  # exact
    hd2 = np.zeros(M)
    for j in range(m - 1):
        hd2 = _upn(hd2 + _upn(w[:, j] * w[:, j]))
    x = _upn(hd2 / c2)
    cos_delta = np.where(x < 1.0, _dn(np.sqrt(np.maximum(_dn(1.0 - x), 0.0))), 0.0)
    den = _dn(_dn(np.sqrt(c2)) * cos_delta)
    out = np.where(den > 0, _upn(norm / np.where(den > 0, den, 1.0)), np.inf)
    return np.where(np.isfinite(out), out, np.inf)


def phi_covering_nd(Dm: np.ndarray, Dr: np.ndarray, targets: np.ndarray, max_cells: int) -> np.ndarray:
    r"""Upper bounds of ``φ = max_{‖e‖=1} ‖Σ_i e_i D_i‖`` for ball tensors of any dimension m, by a
    covering of the sphere ``S^{m−1}``, B boxes at once.

    The argument of the 3-joint covering (:mod:`lyapforce.plant.proof`, step 3) holds in any
    dimension: for each member ``D'`` of the balls, let ``v*`` be a unit vector with
    ``|v*ᵀ(Σ e*_i D'_i)v*| = φ(D')`` and ``w_i = v*ᵀ D'_i v*``; then ``e* = ±w/‖w‖`` and, for a
    direction ``c`` with ``∠(c, ±e*) ≤ δ``,
    ``‖Σ ĉ_i D'_i‖ ≥ |ĉ·w| = φ(D') cos∠(ĉ, e*) ≥ φ(D') cos δ``. The cells are boxes on the m
    faces ``x_f = +1`` of the cube ``[−1, 1]^m`` (the faces ``x_f = −1`` give the same norms),
    which cover every direction up to sign, so

    .. math:: φ \le \max_C \frac{\lVert Σ_i c_i D_i \rVert}{\lVert c \rVert \cos δ_C},

    a bound of second order in the cell size. Each cell's norm is bounded by Weyl's
    inequality (:func:`weyl_bounds_many`) on the ball ``Σ c_i D_i``; ``cos δ_C`` is bounded
    below from the cell's half-diagonal (:func:`_cube_cell_bounds`). Cells whose bound exceeds
    their box's target are bisected across their longest side, in rounds; a box stops when
    every cell meets its target, when about ``max_cells`` cells have been evaluated, or when
    the cells left cannot all be split within that budget. The value returned is the maximum
    over a covering at every stage, so it is a valid bound either way (only looser).

    Parameters
    ----------
    Dm, Dr : ndarray (m, n, n, B)
        Midpoints and radii of ``D_i`` (first axis i) over each box.
    targets : ndarray (B,)
        Each box's target.
    max_cells : int
        Cells evaluated per box at most (about).

    Returns
    -------
    ndarray (B,)
        The bounds (``inf`` where a cell could not be bounded).
    """
    m, nb = Dm.shape[0], Dm.shape[-1]
    targets = np.asarray(targets, dtype=float)
    face = np.tile(np.arange(m), nb)
    bidx = np.repeat(np.arange(nb), m)
    lo = -np.ones((len(face), m - 1))
    hi = np.ones((len(face), m - 1))
    done_max = np.full(nb, -np.inf)
    count = np.zeros(nb, dtype=int)
    result = np.full(nb, np.inf)
    while len(face):
        b = _cube_cell_bounds(face, lo, hi, bidx, Dm, Dr)
        np.add.at(count, bidx, 1)
        worst = done_max.copy()
        np.maximum.at(worst, bidx, b)
        bad = b > targets[bidx]
        nbad = np.zeros(nb, dtype=int)
        np.add.at(nbad, bidx, bad.astype(int))
        active = np.zeros(nb, dtype=bool)
        active[bidx] = True
        finish = active & ((worst <= targets) | (count >= max_cells) | (2 * nbad > max_cells - count))
        result[finish] = worst[finish]
        go = active & ~finish
        good_max = np.full(nb, -np.inf)
        sel = ~bad & go[bidx]
        np.maximum.at(good_max, bidx[sel], b[sel])
        done_max = np.maximum(done_max, good_max)
        split = bad & go[bidx]
        lo_s, hi_s = lo[split], hi[split]
        k = np.argmax(hi_s - lo_s, axis=1)
        rows = np.arange(len(k))
        mid = 0.5 * (lo_s[rows, k] + hi_s[rows, k])  # dyadic: exact
        hi1, lo2 = hi_s.copy(), lo_s.copy()
        hi1[rows, k] = mid
        lo2[rows, k] = mid
        face = np.concatenate([face[split], face[split]])
        bidx = np.concatenate([bidx[split], bidx[split]])
        lo = np.concatenate([lo_s, lo2])
        hi = np.concatenate([hi1, hi_s])
    return result
