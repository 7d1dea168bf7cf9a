r"""The paper's stability proof rebuilt for any number m of operational coordinates (m = 6).

The paper writes its model for any m = n (eqs. (2)-(5)) and restricts itself to m = 3 "for
the purpose of the present work". :mod:`lyapforce.derivation.symbolic` rebuilds the proof at
m = 3 and compares it with the print; this module rebuilds it at a given m — the 6-DOF
coordinates x = (p, L·φ) of :mod:`lyapforce.plant.operational` are m = 6 — from the same
three inputs (the model (2), the frictionless contact (6)/(8), the law (16) of
:func:`lyapforce.derivation.symbolic.law_16_of`) and checks every identity by residual:

* B a general symmetric m×m matrix of symbols, ∂B/∂x_k a symmetric matrix of symbols each,
  C the Christoffel matrix of that B: (5) Ḃ − 2C skew and (35) proven at m;
* the contact normal n = (n₁, n₂, n₃, 0, …, 0): the issue's n = (n_p, 0₃) (a force on the
  position, no moment; the contact point is the tool frame's origin), |n_p| = 1 applied by
  the same reduction as at m = 3 (n₃² → 1 − n₁² − n₂²); at m = 3 it is the general unit n;
* the equilibrium (12)-(13), the coordinates (17)-(24) (s has one non-zero component, along
  n, for any m), the closed loop (26)-(27), P (30), V̇ (31)-(34), (36), the bound (38) and
  the forms (39)-(40), each proven by residual at m;
* the 2×2 blocks Q38, P40_xe, P40_s (whose positive definiteness the conditions are) and the
  coefficient of ṡ_n² are extracted *at m* and proven to be the blocks ⊗ I_m, and then
  compared with those of the shipped m = 3 derivation.

Result (:func:`derive_general` at m = 6, the test suite runs it): every identity holds, and
the blocks, hence (41)-(43), are identical to m = 3's. Why, in one line: every matrix of the
proof is ``a I_m + c n nᵀ`` or built from B, so the quadratic forms split into a channel along
n and m − 1 tangential channels with the same 2×2 coefficient matrices for every m; the only
m-dependent facts the proof uses are (37) and (28) for the m×m B and the m-vector e, which the
6-DOF bounds supply (λ_m, λ_M, Φ of the 6×6 B over the pose box, e in x = (p, L·φ)).

What does differ at m = 6 (assumptions, not conditions): the region where (37), (28) must
hold is the pose box, and the ball ‖e‖ ≤ e_max in (p, L·φ) around the equilibrium must lie in
it and keep ‖φ‖ < π; the equilibrium (12) puts the orientation at φ_d (n has no orientation
component); and f = k n nᵀ(x − x0) with n = (n_p, 0) is the paper's contact only if the
contact point is the tool frame's origin.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import sympy as sp

from lyapforce.derivation.symbolic import (
    SYMBOLS,
    Proof,
    _Prover,
    _q,
    _schur_relation,
    _solve_linear,
    derive,
    law_16_of,
    reduce_unit_normal,
)
from lyapforce.errors import SpecError

__all__ = ["GeneralDerivation", "derive_general"]


@dataclass(frozen=True, eq=False)
class GeneralDerivation:
    """The proof rebuilt at m operational coordinates.

    Attributes
    ----------
    m : int
        Number of operational coordinates (3 or 6).
    proofs : tuple of Proof
        Every identity, each with its residual (``"0"`` when it holds).
    blocks : dict of str to sympy Matrix
        ``Q38``, ``P40_xe``, ``P40_s`` (2×2) extracted at m.
    sdot_coefficient : sympy expression
        The coefficient c of ``−c ṡ_n²`` in (36), (38).
    conditions : dict of str to sympy relation
        (41)-(43) by the Schur complements of the blocks (as at m = 3).
    same_as_m3 : dict of str to bool
        Whether each block, the coefficient and each condition equal the shipped m = 3 ones.
    objects : dict of str to sympy objects
        ``P``, ``core`` (the matrix of V̇ = zᵀ core z with the Christoffel C), ``G``, ``M``,
        ``B``, ``dB``, ``n``, ``z``, ``xdot``, ``e``, ``S_e``, for numeric checks.
    seconds : float
        Time the derivation took.
    """

    m: int
    proofs: tuple[Proof, ...]
    blocks: dict[str, sp.Matrix]
    sdot_coefficient: sp.Expr
    conditions: dict[str, sp.Rel]
    same_as_m3: dict[str, bool]
    objects: dict[str, Any]
    seconds: float

    @property
    def holds(self) -> bool:
        """Every identity proven and every block equal to m = 3's."""
        return all(p.holds for p in self.proofs) and all(self.same_as_m3.values())


def _vec(name: str, m: int) -> sp.Matrix:
    return sp.Matrix(sp.symbols(f"{name}_1:{m + 1}", real=True))


def _iso_plus_nn(mat: sp.Matrix, n: sp.Matrix, n_p: sp.Matrix) -> tuple[sp.Expr, sp.Expr]:
    """``(a, c)`` with ``mat = a I_m + c n nᵀ`` (|n| = 1), from the trace and nᵀ mat n:
    ``tr = m a + c``, ``nᵀ mat n = a + c`` (the m = 3 helper's ``/2`` is ``/(m − 1)``)."""
    m = mat.shape[0]
    tr = mat.trace()
    nmn = reduce_unit_normal(_q(n, mat, n), n_p)
    a = sp.factor(reduce_unit_normal((tr - nmn) / (m - 1), n_p))
    c = sp.factor(reduce_unit_normal(nmn - a, n_p))
    return a, c


def _symbols(m: int) -> SimpleNamespace:
    ns = SimpleNamespace()
    ns.kp, ns.kd, ns.kf, ns.ki, ns.rho, ns.k = (SYMBOLS[s] for s in ("kp", "kd", "kf", "ki", "rho", "k"))
    ns.lam_M, ns.phi, ns.beta = SYMBOLS["lambda_max"], SYMBOLS["phi"], SYMBOLS["beta"]
    ns.x, ns.xdot, ns.e = _vec("x", m), _vec("xdot", m), _vec("e", m)
    ns.x_d, ns.x0, ns.g, ns.w, ns.f, ns.f_d = (_vec(s, m) for s in ("x_d", "x_0", "g", "w", "f", "f_d"))
    ns.n_p = sp.Matrix(sp.symbols("n_1:4", real=True))
    ns.n = sp.Matrix.vstack(ns.n_p, sp.zeros(m - 3, 1)) if m > 3 else ns.n_p
    ns.s_n, ns.sdot_n, ns.omega, ns.f_dn = (sp.Symbol(s, real=True) for s in ("s_n", "sdot_n", "omega", "f_dn"))
    idx = [(i, j) for i in range(m) for j in range(i, m)]
    ns.B = sp.Matrix(m, m, lambda i, j: sp.Symbol(f"B_{min(i, j) + 1}_{max(i, j) + 1}", real=True))
    ns.dB = [sp.Matrix(m, m, lambda i, j, kk=kk: sp.Symbol(f"B_{min(i, j) + 1}_{max(i, j) + 1},{kk + 1}", real=True))
             for kk in range(m)]
    ns.Binv = sp.Matrix(m, m, lambda i, j: sp.Symbol(f"Binv_{min(i, j) + 1}_{max(i, j) + 1}", real=True))
    ns.Cm = sp.Matrix(m, m, lambda i, j: sp.Symbol(f"C_{i + 1}_{j + 1}", real=True))
    ns.idx = idx
    ns.z = sp.Matrix.vstack(ns.xdot, ns.e, sp.Matrix([ns.s_n]))
    return ns


@functools.cache
def derive_general(m: int) -> GeneralDerivation:  # noqa: C901 - one linear story, in paper order
    """Rebuild F, P, V̇ and (41)-(43) at ``m`` operational coordinates, every identity by residual.

    Parameters
    ----------
    m : int
        3 or 6 (any m >= 3 works; the cost grows quickly with m).

    Returns
    -------
    GeneralDerivation

    Raises
    ------
    SpecError
        For m < 3 (the normal n_p has three components).
    """
    if isinstance(m, bool) or not isinstance(m, int) or m < 3:
        raise SpecError("m", f"the derivation needs m >= 3 operational coordinates, got {m!r}.")
    t0 = time.perf_counter()
    S = _symbols(m)
    prove = _Prover(S.n_p)
    n, k, x, v, e = S.n, S.k, S.x, S.xdot, S.e
    kp, kd, ki, rho = S.kp, S.kd, S.ki, S.rho
    Im = sp.eye(m)
    nnT = n * n.T
    B, dB = S.B, S.dB

    # ---- (5) and (35) for a general symmetric m×m B(x) ---------------------------------
    Bdot = sp.zeros(m, m)
    for kk in range(m):
        Bdot += dB[kk] * v[kk]
    christ = sp.Matrix(m, m, lambda i, j: sum((dB[kk][i, j] + dB[j][i, kk] - dB[i][j, kk]) * v[kk] for kk in range(m)) / 2)
    skew = Bdot - 2 * christ
    prove("skew", ("5",), f"Bdot - 2C is skew-symmetric for the Christoffel C of a general symmetric {m}x{m} B(x)", skew + skew.T)
    # (35): d(xdot^T B xdot)/dx_i = xdot^T dB_i xdot
    grad_kin = sp.Matrix([_q(v, dB[i], v) for i in range(m)])
    prove("35", ("35",), "(C - Bdot) xdot = -1/2 d(xdot^T B xdot)/dx", (christ - Bdot) * v + grad_kin / 2)
    S_e = sp.zeros(m, m)
    for kk in range(m):
        S_e += e[kk] * dB[kk]

    # ---- contact (6)/(8), law (16), equilibrium (12)-(13) ------------------------------
    K = k * nnT
    Km = nnT / k
    f_d = S.f_dn * n
    f = K * (x - S.x0)
    df = f_d - f
    u = law_16_of(S).xreplace({**dict(zip(S.f, f, strict=True)), **dict(zip(S.f_d, f_d, strict=True))})
    rhs = u - f - S.Cm * v - S.g
    prove("df_along_n", ("16", "22"), "(I - n n^T) df = 0: the force integral stays on n", (Im - nnT) * df)
    prove("14_ginv", ("14",), "K K^- K = K", K * Km * K - K)
    x_inf = n * S.f_dn / k + nnT * S.x0 + (Im - nnT) * S.x_d
    prove("13", ("13",), "f_inf = K (x_inf - x0) = f_d", K * (x_inf - S.x0) - f_d)
    if m > 3:
        prove("12_orientation", ("12",), "n = (n_p, 0): the equilibrium's last m - 3 coordinates are x_d's "
              "(the orientation is held at phi_d)", (x_inf - S.x_d)[3:, 0])
    eq_rhs = rhs.subs(dict.fromkeys(v, 0)).subs(dict(zip(S.w, n * S.omega, strict=True)))
    omega_inf = _solve_linear((n.T * eq_rhs.subs(dict(zip(x, x_inf, strict=True))))[0, 0], S.omega, S.n_p)
    prove("12_equilibrium", ("12", "13"), "x = x_inf, xdot = 0 is an equilibrium of (2), (6), (16)",
          sp.Matrix.vstack(eq_rhs.subs(dict(zip(x, x_inf, strict=True))).subs(S.omega, omega_inf),
                           sp.Matrix([(n.T * df.subs(dict(zip(x, x_inf, strict=True))))[0, 0]])))

    # ---- coordinates (17)-(24) ----------------------------------------------------------
    d = kp * n * (S.f_dn / k + (n.T * (S.x0 - S.x_d))[0, 0])  # (19)
    s_inner = Km * S.w - Km * d / ki
    prove("23", ("22", "23"), f"the tangential part of (22) vanishes for any w: s has one non-zero component (along n) of {m}",
          (Im - nnT) * s_inner)
    s_n_of = (n.T * s_inner)[0, 0]
    back = dict(zip(x, x_inf - e, strict=True))
    prove("24", ("24",), "sdot_n = n^T e", (n.T * Km * df)[0, 0].subs(back) - (n.T * e)[0, 0])
    omega_of_s = _solve_linear(s_n_of.subs(dict(zip(S.w, n * S.omega, strict=True))) - S.s_n, S.omega, S.n_p)

    # ---- closed loop (26)/(27) ---------------------------------------------------------
    to_z = {**back, **dict(zip(S.w, n * omega_of_s, strict=True))}
    rhs_z = reduce_unit_normal(rhs.subs(to_z), S.n_p)
    zero_z = dict.fromkeys(list(v) + list(e) + [S.s_n], 0)
    prove("offsets_cancel", ("27",), "the constant offsets cancel: B xddot vanishes at z = 0", rhs_z.subs(zero_z))
    G1 = rhs_z.jacobian(S.z)
    prove("27_linear", ("26", "27"), "B xddot = G1 z exactly", rhs_z - G1 * S.z)
    G = sp.Matrix.vstack(G1, -v.jacobian(S.z), sp.Matrix([(n.T * e)[0, 0]]).jacobian(S.z))
    M = sp.diag(B, Im, 1)
    Ks = G1[:, m:2 * m]
    a_ks, c_ks = _iso_plus_nn(Ks, n, S.n_p)
    prove("27_Ks", ("27",), f"the stiffness block is {sp.sstr(a_ks)} I + {sp.sstr(c_ks)} n n^T", Ks - (a_ks * Im + c_ks * nnT))
    prove("27_C", ("27",), "the velocity block is -k_D I - C", G1[:, 0:m] + kd * Im + S.Cm)

    # ---- P (30), V̇ (31)-(34), (36) ------------------------------------------------------
    b = G1[:, 2 * m]
    P = sp.Matrix(sp.BlockMatrix([
        [B, -rho * B, sp.zeros(m, 1)],
        [-rho * B, Ks, b],
        [sp.zeros(1, m), b.T, sp.Matrix([[rho * reduce_unit_normal((n.T * b)[0, 0], S.n_p)]])],
    ]).as_explicit())
    prove("30_symmetric", ("30",), "P is symmetric", P - P.T)
    L = P.copy()
    L[:, 0:m] = P[:, 0:m].xreplace({B[i, j]: (1 if i == j else 0) for i in range(m) for j in range(m)})
    prove("PMinv", ("32",), "P M^-1 = L, proven as L M = P", L * M - P)
    PF = (L * G).applyfunc(sp.expand)
    # P is affine in B (its only x-dependence): Pdot = sum_k xdot_k (P[B -> dB_k] - P[B -> 0])
    zeroB = {B[i, j]: 0 for i in range(m) for j in range(m)}
    P0 = P.xreplace(zeroB)
    Pdot = sp.zeros(2 * m + 1, 2 * m + 1)
    for kk in range(m):
        Pdot += (P.xreplace({B[i, j]: dB[kk][i, j] for i in range(m) for j in range(m)}) - P0) * v[kk]
    core = PF + Pdot / 2
    core_sym = ((core + core.T) / 2).applyfunc(sp.expand)
    z = S.z
    sub_christ = {S.Cm[i, j]: christ[i, j] for i in range(m) for j in range(m)}
    core_ch = core_sym.xreplace(sub_christ)
    Vdot = sp.expand(_q(z, core_ch, z))
    a_ee, c_ee = _iso_plus_nn(core_sym[m:2 * m, m:2 * m], n, S.n_p)
    sdot_coef = sp.factor(-c_ee)
    prove("36_ee", ("34", "36"), "e-block of (34) = a I - c n n^T", core_sym[m:2 * m, m:2 * m] - (a_ee * Im - sdot_coef * nnT))
    Vdot_36 = (
        -_q(v, kd * Im - rho * B, v) + rho * kd * _q(e, Im, v) - rho / 2 * _q(v, S_e, v)
        + a_ee * _q(e, Im, e) - sdot_coef * S.sdot_n**2
    )
    sdot_sub = {S.sdot_n: (n.T * e)[0, 0]}
    prove("36", ("31", "34", "35", "36"), f"Vdot = z^T (P F + Pdot/2) z with the Christoffel C is (36) at m = {m}",
          Vdot - Vdot_36.subs(sdot_sub))

    # ---- (38) ---------------------------------------------------------------------------
    bound = sp.expand(Vdot_36 + rho * _q(v, S.lam_M * Im - B, v) + rho / 2 * _q(v, S.phi * Im + S_e, v))
    Q = sp.Matrix(2, 2, lambda i, j: sp.expand(-sp.diff(bound, [v[0], e[0]][i], [v[0], e[0]][j]) / 2))
    wv = sp.Matrix.vstack(v, e)
    prove("38", ("37", "28", "38"), f"the bound (38) is -(xdot, e)^T (Q38 (x) I_{m}) (xdot, e) - c sdot_n^2",
          bound + _q(wv, sp.kronecker_product(Q, Im), wv) + sdot_coef * S.sdot_n**2)

    # ---- V (39), (40) -------------------------------------------------------------------
    a_p, c_p = _iso_plus_nn(P[m:2 * m, m:2 * m], n, S.n_p)
    prove("40_ee", ("40",), "the e-block of P is a I + c n n^T", P[m:2 * m, m:2 * m] - (a_p * Im + c_p * nnT))
    p23n = reduce_unit_normal((n.T * P[m:2 * m, 2 * m])[0, 0], S.n_p)
    prove("40_p23", ("40",), "the e-s_n block of P is along n", P[m:2 * m, 2 * m] - p23n * n)
    P40_s = (sp.Matrix([[P[2 * m, 2 * m], p23n], [p23n, c_p]]) / k).applyfunc(sp.factor)
    P_xe = sp.Matrix(sp.BlockMatrix([[P[0:m, 0:m], P[0:m, m:2 * m]], [P[m:2 * m, 0:m], a_p * Im]]).as_explicit())
    V = _q(z, P, z) / 2
    sn = sp.Matrix([S.s_n, (n.T * e)[0, 0]])
    prove("40", ("29", "40"), "V = 1/2 z^T P z splits into the (xdot, e) form and the (s_n, sdot_n) form",
          sp.expand(V - _q(wv, P_xe, wv) / 2 - k / 2 * _q(sn, P40_s, sn)))
    T = sp.Matrix(sp.BlockMatrix([[Im, rho * Im], [sp.zeros(m), Im]]).as_explicit())
    prove("40_congruence", ("40", "43"), "T^T P_xe T = diag(B, k_P I - rho^2 B)", T.T * P_xe * T - sp.diag(B, a_p * Im - rho**2 * B))
    Pb = P_xe.xreplace({B[i, j]: (S.beta if i == j else 0) for i in range(m) for j in range(m)})
    P40_xe = sp.Matrix([[Pb[0, 0], Pb[0, m]], [Pb[m, 0], Pb[m, m]]])
    prove("40_eigen", ("40", "43"), f"with B = beta I the {2 * m}x{2 * m} block is P40_xe(beta) (x) I_{m}",
          Pb - sp.kronecker_product(P40_xe, Im))

    # ---- (41)-(43) and the comparison with m = 3 -----------------------------------------
    conds: dict[str, sp.Rel] = {}
    l41, r41 = _schur_relation(Q, 1, clear_denominator=False)
    l42, r42 = _schur_relation(P40_s, 0, clear_denominator=True)
    l43b, r43b = _schur_relation(P40_xe, 0, clear_denominator=False)
    conds["41"] = sp.StrictGreaterThan(l41, r41, evaluate=False)
    conds["42"] = sp.StrictGreaterThan(l42, r42, evaluate=False)
    conds["43"] = sp.StrictGreaterThan(l43b.subs(S.beta, S.lam_M), r43b.subs(S.beta, S.lam_M), evaluate=False)
    three = derive()
    if m > 3:  # s_n of (22) reads only the position part: the m = 3 form holds with it (V(t) of a run)
        prove("22_position", ("22", "23"), "s_n at m = 6 is the m = 3 s_n of the position components "
              "(n = (n_p, 0): w, x0 and x_d enter through n^T only)", sp.Matrix([s_n_of - three.objects["s_n"]]))
    blocks = {"Q38": Q, "P40_xe": P40_xe, "P40_s": P40_s}
    same = {name: sp.simplify(blk - three.blocks[name]) == sp.zeros(2, 2) for name, blk in blocks.items()}
    same["sdot_coefficient"] = sp.simplify(sdot_coef - three.sdot_coefficient) == 0
    for eq, rel in conds.items():
        ref = three.conditions[eq]
        same[eq] = sp.simplify((rel.lhs - rel.rhs) - (ref.lhs - ref.rhs)) == 0
    objects = {"P": P, "core": core_ch, "G": G, "M": M, "B": B, "dB": dB, "n": n, "n_p": S.n_p, "z": z,
               "xdot": v, "e": e, "S_e": S_e, "christoffel": christ, "Vdot": Vdot, "V": V, "s_n": s_n_of,
               "x_inf": x_inf}
    return GeneralDerivation(
        m=m, proofs=tuple(prove.proofs), blocks=blocks, sdot_coefficient=sdot_coef, conditions=conds,
        same_as_m3=same, objects=objects, seconds=time.perf_counter() - t0,
    )
