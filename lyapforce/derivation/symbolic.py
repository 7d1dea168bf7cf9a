"""The symbolic rebuild of the paper's stability proof, eqs. (12)-(43).

Everything here is *derived* with sympy from three inputs only: the operational-space
model (2), the elastic contact (6)/(8) and the control law (16). The printed equations live
in :mod:`lyapforce.derivation.paper` and are used for comparison only.

Model
-----
* B(x) is a general symmetric 3x3 matrix whose six entries are unknown functions of
  ``x = (x_1, x_2, x_3)``; positive definiteness enters only through the bounds (37).
  For the algebra each entry ``B_ij(x)`` and each partial derivative ``dB_ij/dx_k`` is
  replaced by a plain symbol (``B_ij`` and ``B_ij,k``), which keeps every expression
  polynomial and the derivation fast.
* C is the Christoffel-form Coriolis matrix of that B. (Only the product ``C xdot`` enters
  (34)-(36), so any C with the same ``C xdot`` gives the same result.)
* n is a general unit normal: its components are free symbols and the constraint
  ``n^T n = 1`` is applied by reduction, ``n_3^2 -> 1 - n_1^2 - n_2^2``.
* k, the gains k_P, k_D, k_I and the free parameter rho are positive symbols; k_F is a
  nonnegative one (the paper takes k_F > 0, but every step holds at k_F = 0: k_F enters only
  through k'_F = 1 + k_F ≥ 1, and each sign the derivation decides is decided for k_F ≥ 0).
  f_d = f_dn n lies in R(K) as the paper requires.

Every identity is proven by reducing a residual to exactly zero; each proof is kept as a
:class:`Proof`. The sufficient conditions (41)-(43) are obtained from the quadratic forms
(38) and (40) through Schur complements of their 2x2 blocks -- they are not typed in -- and
are compared with the print in :attr:`Derivation.equations`.

Beyond the paper, the linearised loop F0 of (27) at ``B = beta I`` is split into its normal
and tangential channels: their characteristic polynomials, Hurwitz determinants, the Routh
condition and the stiffness limit solved from it (:func:`_isotropic_channels`), proven for
every unit n, for :mod:`lyapforce.analysis.linear` and :mod:`lyapforce.gains.envelope`.

Errata found (see :func:`derive` and ``lyapforce derive``): (36), (38) and (39) print
``s_n^2`` where the derivation gives ``sdot_n^2 = (n^T e)^2``; (43) prints
``rho^2 lambda_M^2`` where the derivation (and dimensional analysis) gives ``rho^2 lambda_M``;
(12) shows ``K^{-1}`` for the generalised inverse ``K^-``; (32) and (38) are garbled by OCR.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import numpy as np
import sympy as sp

from lyapforce.derivation import paper
from lyapforce.derivation.forms import (
    ARRAY_ARGUMENTS,
    SCALAR_ARGUMENTS,
    STATE_SCALARS,
    EquationCheck,
    NumericForm,
    NumericForms,
)
from lyapforce.errors import LyapforceError, SpecError

__all__ = [
    "SYMBOLS",
    "UNITS",
    "EquationCheck",
    "ConditionCheck",
    "Proof",
    "RhoWindow",
    "Derivation",
    "NumericForm",
    "NumericForms",
    "ARRAY_ARGUMENTS",
    "STATE_SCALARS",
    "DerivationError",
    "derive",
    "reduce_unit_normal",
    "law_11_of",
    "law_16_of",
]


class DerivationError(LyapforceError):
    """A step of the symbolic derivation did not come out as it must (a bug, not bad input)."""


# --------------------------------------------------------------------------- symbols
_kp = sp.Symbol("k_P", positive=True)
_kd = sp.Symbol("k_D", positive=True)
_kf = sp.Symbol("k_F", nonnegative=True)
_ki = sp.Symbol("k_I", positive=True)
_rho = sp.Symbol("rho", positive=True)
_lam_M = sp.Symbol("lambda_M", positive=True)
_lam_m = sp.Symbol("lambda_m", positive=True)
_phi = sp.Symbol("Phi", nonnegative=True)
_beta = sp.Symbol("beta", positive=True)
_k = sp.Symbol("k", positive=True)

#: The scalar symbols of the conditions, keyed by the keyword names the numeric forms take.
SYMBOLS: dict[str, sp.Symbol] = {
    "kp": _kp,
    "kd": _kd,
    "kf": _kf,
    "ki": _ki,
    "rho": _rho,
    "lambda_max": _lam_M,
    "lambda_min": _lam_m,
    "phi": _phi,
    "beta": _beta,
    "k": _k,
}

#: SI units of each symbol, as (kg, m, s) exponents: used for the dimensional check.
UNITS: dict[str, tuple[int, int, int]] = {
    "kp": (1, 0, -2),  # N/m
    "kd": (1, 0, -1),  # N s/m
    "kf": (0, 0, 0),  # 1
    "ki": (0, 0, -1),  # 1/s
    "rho": (0, 0, -1),  # 1/s
    "lambda_max": (1, 0, 0),  # kg
    "lambda_min": (1, 0, 0),  # kg
    "phi": (1, 0, 0),  # kg
    "beta": (1, 0, 0),  # kg (an eigenvalue of B)
    "k": (1, 0, -2),  # N/m
}

_NAME_OF: dict[sp.Symbol, str] = {s: name for name, s in SYMBOLS.items()}


def _vec(name: str) -> sp.Matrix:
    return sp.Matrix(sp.symbols(f"{name}_1:4", real=True))


def _make_symbols() -> SimpleNamespace:
    """All symbols of the derivation, in one namespace (also the builders' namespace)."""
    ns = SimpleNamespace()
    ns.kp, ns.kd, ns.kf, ns.ki, ns.rho, ns.k = _kp, _kd, _kf, _ki, _rho, _k
    ns.lam_M, ns.lam_m, ns.phi, ns.beta = _lam_M, _lam_m, _phi, _beta
    ns.x, ns.xdot, ns.e = _vec("x"), _vec("xdot"), _vec("e")
    ns.x_d, ns.x0, ns.g, ns.w = _vec("x_d"), _vec("x_0"), _vec("g"), _vec("w")
    ns.p1, ns.p2 = _vec("p1"), _vec("p2")
    ns.n = _vec("n")
    ns.s_n = sp.Symbol("s_n", real=True)
    ns.sdot_n = sp.Symbol("sdot_n", real=True)
    ns.omega = sp.Symbol("omega", real=True)
    ns.f_dn = sp.Symbol("f_dn", real=True)
    ns.T = sp.Symbol("T", positive=True)  # sample period of the digital loop, s
    ns.I3 = sp.eye(3)
    x1, x2, x3 = ns.x
    idx = [(i, j) for i in range(3) for j in range(i, 3)]
    bfun = {ij: sp.Function(f"B_{ij[0] + 1}{ij[1] + 1}", real=True)(x1, x2, x3) for ij in idx}
    bsym = {ij: sp.Symbol(f"B_{ij[0] + 1}{ij[1] + 1}", real=True) for ij in idx}
    dbsym = {
        (ij, kk): sp.Symbol(f"B_{ij[0] + 1}{ij[1] + 1},{kk + 1}", real=True) for ij in idx for kk in range(3)
    }

    def sym_mat(table: Mapping[tuple[int, int], Any]) -> sp.Matrix:
        return sp.Matrix(3, 3, lambda i, j: table[(min(i, j), max(i, j))])

    ns.Bfun = sym_mat(bfun)
    ns.B = sym_mat(bsym)
    ns.dB = [sym_mat({ij: dbsym[(ij, kk)] for ij in idx}) for kk in range(3)]
    ns.to_symbols = {bfun[ij]: bsym[ij] for ij in idx}
    ns.to_symbols.update({sp.Derivative(bfun[ij], ns.x[kk]): dbsym[(ij, kk)] for ij in idx for kk in range(3)})
    ns.Binv = sym_mat({ij: sp.Symbol(f"Binv_{ij[0] + 1}{ij[1] + 1}", real=True) for ij in idx})
    ns.Cm = sp.Matrix(3, 3, lambda i, j: sp.Symbol(f"C_{i + 1}{j + 1}", real=True))
    # the control laws' own inputs: the measured force f, the force set point f_d as a vector,
    # the desired mass m_d of (9), and the joint-space quantities of (3a)-(3d) through which the
    # laws act (J, B_Q, the bias b_Q = C_Q qdot + g_Q, g_Q and Jdot qdot)
    ns.f, ns.f_d = _vec("f"), _vec("f_d")
    ns.m_d = sp.Symbol("m_d", positive=True)
    ns.J = sp.Matrix(3, 3, lambda i, j: sp.Symbol(f"J_{i + 1}{j + 1}", real=True))
    ns.B_Q = sp.Matrix(3, 3, lambda i, j: sp.Symbol(f"B_Q{i + 1}{j + 1}", real=True))
    ns.b_Q, ns.g_Q, ns.Jdot_qd = _vec("b_Q"), _vec("g_Q"), _vec("Jdot_qd")
    ns.z = sp.Matrix.vstack(ns.xdot, ns.e, sp.Matrix([ns.s_n]))
    ns.unit = {ns.n[2] ** 2: 1 - ns.n[0] ** 2 - ns.n[1] ** 2}
    return ns


def reduce_unit_normal(expr: Any, n: sp.Matrix | None = None) -> Any:
    """Expand ``expr`` and reduce it with the constraint ``n^T n = 1``.

    Every power ``n_3^p`` (p >= 2) becomes ``n_3^(p mod 2) (1 - n_1^2 - n_2^2)^(p div 2)``
    (expanded), so a polynomial in n is brought to a normal form, of degree at most one in
    n_3, that is zero if and only if the expression vanishes on the unit sphere.

    Parameters
    ----------
    expr : sympy expression or Matrix
        What to reduce.
    n : sympy Matrix, optional
        The 3x1 normal; defaults to the module's ``(n_1, n_2, n_3)``.

    Returns
    -------
    sympy expression or Matrix
        The reduced, expanded form.
    """
    if n is None:
        n = _vec("n")
    n1, n2, n3 = n
    root = sp.sqrt(1 - n1**2 - n2**2)
    # n3 -> sqrt(1 - n1^2 - n2^2) makes expand() collapse every even power of n3; the odd
    # remainder is a single sqrt factor, renamed back to n3 (a polynomial identity on the
    # sphere, valid for either sign of n3).
    fwd, back = {n3: root}, {root: n3}

    def one(e: Any) -> Any:
        return sp.expand(sp.sympify(e).xreplace(fwd)).xreplace(back)

    if isinstance(expr, sp.MatrixBase):
        return expr.applyfunc(one)
    return one(expr)


def _is_zero(expr: Any, n: sp.Matrix) -> bool:
    """Whether ``expr`` vanishes for every unit n.

    n_3 is replaced by ``sqrt(1 - n_1^2 - n_2^2)`` and the result expanded: a polynomial
    vanishes on the unit sphere iff it vanishes on the open upper half (the sphere is an
    irreducible variety in which that half is Zariski-dense), and on that half the
    substitution is exact. Rational expressions are tested through their numerator.
    """
    expr = sp.sympify(expr)
    if expr == 0:
        return True
    root = {n[2]: sp.sqrt(1 - n[0] ** 2 - n[1] ** 2)}
    r = sp.expand(expr.xreplace(root))
    if r == 0:
        return True
    if not any(p.exp.is_negative for p in r.atoms(sp.Pow)):
        return False  # an expanded polynomial that is not 0
    return sp.expand(sp.numer(sp.together(r))) == 0


def _q(a: sp.Matrix, m: sp.Matrix, b: sp.Matrix) -> sp.Expr:
    return (a.T * m * b)[0, 0]


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class Proof:
    """One identity of the derivation, proven by reducing its residual to zero.

    Attributes
    ----------
    name : str
        Short identifier (``"skew"``, ``"offsets_cancel"``, ...).
    eqs : tuple of str
        Paper equations the identity concerns.
    statement : str
        What is proven, in words.
    residual : str
        The reduced residual (``"0"`` when the identity holds).
    holds : bool
        Whether the residual reduced to zero.
    """

    name: str
    eqs: tuple[str, ...]
    statement: str
    residual: str
    holds: bool


@dataclass(frozen=True)
class ConditionCheck:
    """A sufficient condition (41)-(43): derived from a quadratic form and compared with the print.

    Attributes
    ----------
    eq : str
        ``"41"``, ``"42"`` or ``"43"``.
    derived : sympy Relational
        The derived strict inequality ``lhs > rhs``.
    printed : sympy Relational
        The printed inequality, as transcribed.
    agrees : bool
        Whether both define the same set of gains.
    origin : str
        Which quadratic form and which Schur complement the condition comes from.
    dimensionally_consistent : tuple of bool
        (derived, printed): whether every term of ``lhs - rhs`` has the same SI unit.
    """

    eq: str
    derived: sp.Rel
    printed: sp.Rel
    agrees: bool
    origin: str
    dimensionally_consistent: tuple[bool, bool]


@dataclass(frozen=True)
class RhoWindow:
    """The window of the free parameter rho implied by the conditions.

    ``max(lower.values()) < rho < min(upper.values())``; each bound is keyed by the number
    of the condition it comes from.

    Attributes
    ----------
    lower : dict of str to sympy Expr
        Lower bounds (``"42"``: ``k_I / (1 + k_F)``).
    upper : dict of str to sympy Expr
        Upper bounds (``"41"``, ``"43"``).
    """

    lower: dict[str, sp.Expr]
    upper: dict[str, sp.Expr]


@dataclass(frozen=True)
class Derivation:
    """The result of :func:`derive`: the whole proof, rebuilt.

    Attributes
    ----------
    equations : tuple of EquationCheck
        Printed vs derived for every equation (12)-(43) the derivation touches.
    conditions : dict of str to sympy Relational
        Derived sufficient conditions keyed ``"41"``, ``"42"``, ``"43"``, in :data:`SYMBOLS`.
    rho_window : RhoWindow
        Closed-form bounds on rho from each condition.
    blocks : dict of str to sympy Matrix
        ``"Q38"``: the 2x2 (xdot, e) matrix of the bound (38) (``Vdot <= -w^T (Q38 (x) I) w - ...``);
        ``"P40_xe"``: the 2x2 per-eigenvalue block of (40), block 1, in ``beta`` (an eigenvalue
        of B); ``"P40_s"``: the 2x2 of (40), block 2, without its factor k/2.
    sdot_coefficient : sympy Expr
        ``k (rho k'_F - k_I)``: minus the coefficient of ``sdot_n^2`` in (36)/(38).
    condition_checks : dict of str to ConditionCheck
        Derived vs printed, origin and units of each condition.
    proofs : tuple of Proof
        Every identity proven on the way (all must hold).
    comparisons : tuple of Proof
        Derived-minus-printed residuals (a failing one is an erratum, not a bug).
    symbols : dict
        The symbols and symbol matrices used (``"B"``, ``"dB"``, ``"Binv"``, ``"C"`` (the
        placeholder for C(x, xdot)), ``"n"``, ``"xdot"``, ``"e"``, ``"s_n"``, ``"x"``, ...; the
        laws' ``"f"`` (measured force), ``"f_d"``, ``"m_d"``, ``"J"``, ``"B_Q"``, ``"b_Q"``,
        ``"g_Q"``, ``"Jdot_qd"``).
    objects : dict
        Intermediate results by name, for the notebook and the tests (``"F"``, ``"M"``, ``"G"``,
        ``"F0"`` (F at ``C = 0``), ``"s_n"`` ((22) in the force integral w), ``"V"`` (29),
        ``"P"``, ``"PF"``, ``"half_Pdot"``, ``"core_sym"``, ``"Vdot_34"``, ``"Vdot_36"``,
        ``"Vdot_38_bound"``, ``"V_39"``, ``"V_40"``, ``"x_inf"``, ``"christoffel"``, the laws
        ``"law_11"``, ``"law_16"``, ``"law_9"`` and their joint torques ``"tau_16"``,
        ``"tau_9"``, ...).
    seconds : float
        Wall time of the derivation (s).
    """

    equations: tuple[EquationCheck, ...]
    conditions: dict[str, sp.Rel]
    rho_window: RhoWindow
    blocks: dict[str, sp.Matrix]
    sdot_coefficient: sp.Expr
    condition_checks: dict[str, ConditionCheck] = field(default_factory=dict)
    proofs: tuple[Proof, ...] = ()
    comparisons: tuple[Proof, ...] = ()
    symbols: dict[str, Any] = field(default_factory=dict)
    objects: dict[str, Any] = field(default_factory=dict)
    seconds: float = 0.0

    def equation(self, eq: str) -> EquationCheck:
        """The check of equation ``eq``.

        Parameters
        ----------
        eq : str
            Equation number.

        Returns
        -------
        EquationCheck

        Raises
        ------
        SpecError
            If the derivation does not touch equation ``eq``.
        """
        for c in self.equations:
            if c.eq == eq:
                return c
        raise SpecError("eq", f"equation ({eq}) is not checked; choose one of {[c.eq for c in self.equations]}.")

    def proofs_for(self, *eqs: str) -> tuple[Proof, ...]:
        """The proofs and comparisons that concern any of the equations ``eqs``.

        Parameters
        ----------
        *eqs : str
            Equation numbers.

        Returns
        -------
        tuple of Proof
            Proofs first, then printed-vs-derived comparisons.
        """
        wanted = set(eqs)
        return tuple(p for p in self.proofs + self.comparisons if wanted & set(p.eqs))

    @property
    def all_proofs_hold(self) -> bool:
        """Whether every identity reduced to zero."""
        return all(p.holds for p in self.proofs)

    def to_document(self) -> dict[str, Any]:
        """JSON-ready summary: equations, conditions (with the rho window) and proofs."""
        conds: dict[str, Any] = {}
        for eq, cc in self.condition_checks.items():
            conds[eq] = {
                "derived": _rel_text(cc.derived),
                "printed": _rel_text(cc.printed),
                "agrees": cc.agrees,
                "origin": cc.origin,
                "derived_latex": sp.latex(cc.derived),
                "printed_latex": sp.latex(cc.printed),
                "dimensionally_consistent": {"derived": cc.dimensionally_consistent[0], "printed": cc.dimensionally_consistent[1]},
            }
        conds["rho_window"] = {
            "lower": {k: sp.sstr(v) for k, v in self.rho_window.lower.items()},
            "upper": {k: sp.sstr(v) for k, v in self.rho_window.upper.items()},
            "text": rho_window_text(self.rho_window),
        }
        return {
            "equations": [
                {
                    "eq": c.eq,
                    "agrees": c.agrees,
                    "printed": c.printed,
                    "derived": c.derived,
                    "note": c.note,
                    "assumption": c.assumption,
                }
                for c in self.equations
            ],
            "conditions": conds,
            "blocks": {k: sp.sstr(v.tolist()) for k, v in self.blocks.items()},
            "sdot_coefficient": sp.sstr(self.sdot_coefficient),
            "proofs": [
                {"name": p.name, "eqs": list(p.eqs), "statement": p.statement, "holds": p.holds, "residual": p.residual}
                for p in self.proofs
            ],
            "comparisons": [
                {"name": p.name, "eqs": list(p.eqs), "statement": p.statement, "holds": p.holds, "residual": p.residual}
                for p in self.comparisons
            ],
            "all_proofs_hold": self.all_proofs_hold,
            "seconds": self.seconds,
        }


def _rel_text(rel: sp.Rel) -> str:
    return f"{sp.sstr(rel.lhs)} > {sp.sstr(rel.rhs)}"


def rho_window_text(window: RhoWindow) -> str:
    """``max(...) < rho < min(...)`` as text.

    Parameters
    ----------
    window : RhoWindow
        The window to print.
    """
    lo = [f"{sp.sstr(v)} [{k}]" for k, v in window.lower.items()]
    hi = [f"{sp.sstr(v)} [{k}]" for k, v in window.upper.items()]
    lo_s = lo[0] if len(lo) == 1 else f"max({', '.join(lo)})"
    hi_s = hi[0] if len(hi) == 1 else f"min({', '.join(hi)})"
    return f"{lo_s} < rho < {hi_s}"


__all__.append("rho_window_text")


# --------------------------------------------------------------------------- helpers
class _Prover:
    """Collects proofs; an identity that does not reduce to zero is recorded, not hidden."""

    def __init__(self, n: sp.Matrix) -> None:
        self.n = n
        self.proofs: list[Proof] = []
        self.comparisons: list[Proof] = []

    def __call__(self, name: str, eqs: tuple[str, ...], statement: str, residual: Any) -> bool:
        proof = self.check(name, eqs, statement, residual)
        self.proofs.append(proof)
        return proof.holds

    def compare(self, name: str, eqs: tuple[str, ...], statement: str, residual: Any) -> bool:
        """Like a proof, but a printed-vs-derived comparison: allowed to fail (an erratum)."""
        proof = self.check(name, eqs, statement, residual)
        self.comparisons.append(proof)
        return proof.holds

    def check(self, name: str, eqs: tuple[str, ...], statement: str, residual: Any) -> Proof:
        entries = list(residual) if isinstance(residual, sp.MatrixBase) else [residual]
        bad = [r for r in entries if not _is_zero(r, self.n)]
        text = "0" if not bad else sp.sstr(reduce_unit_normal(bad[0], self.n))
        return Proof(name, tuple(eqs), statement, text, not bad)


def _iso_plus_nn(m: sp.Matrix, n: sp.Matrix) -> tuple[sp.Expr, sp.Expr]:
    """Coefficients (a, c) with m = a I + c n n^T, from trace and n^T m n (|n| = 1)."""
    tr = m.trace()
    nmn = reduce_unit_normal(_q(n, m, n), n)
    a = sp.factor(reduce_unit_normal((tr - nmn) / 2, n))
    c = sp.factor(reduce_unit_normal(nmn - a, n))
    return a, c


def _solve_linear(expr: sp.Expr, var: sp.Symbol, n: sp.Matrix) -> sp.Expr:
    """The root of ``expr`` (affine in ``var``, reduced with n^T n = 1)."""
    expr = reduce_unit_normal(expr, n)
    a = sp.diff(expr, var)
    if var in a.free_symbols or a == 0:
        raise DerivationError(f"{expr} is not affine in {var}")
    return reduce_unit_normal(-expr.subs(var, 0) / a, n)


def _dims(expr: sp.Expr) -> set[tuple[sp.Rational, ...]]:
    out: set[tuple[sp.Rational, ...]] = set()
    for term in sp.Add.make_args(sp.expand(expr)):
        dim = [sp.Integer(0)] * 3
        for base, exp in term.as_powers_dict().items():
            if base.is_number:
                continue
            name = _NAME_OF.get(base)
            if name is None:
                raise DerivationError(f"no unit known for symbol {base}")
            for i in range(3):
                dim[i] += sp.nsimplify(exp) * UNITS[name][i]
        out.add(tuple(dim))
    return out


def _homogeneous(rel: sp.Rel) -> bool:
    return len(_dims(rel.lhs) | _dims(rel.rhs)) == 1


def _schur_relation(m2: sp.Matrix, pivot: int, *, clear_denominator: bool) -> tuple[sp.Expr, sp.Expr]:
    """Strict inequality ``lhs > rhs`` equivalent to m2 > 0 given the pivot entry is positive.

    With pivot p and other index o, m2 > 0 iff m2[p, p] > 0 and the Schur complement
    m2[o, o] - m2[o, p]^2 / m2[p, p] > 0; the latter is written m2[o, o] > m2[o, p]^2 / m2[p, p].
    """
    o = 1 - pivot
    if not m2[pivot, pivot].is_positive:
        raise DerivationError(f"pivot {m2[pivot, pivot]} is not known to be positive")
    lhs = m2[o, o]
    rhs = sp.cancel(m2[o, pivot] ** 2 / m2[pivot, pivot])
    if clear_denominator:
        den = sp.denom(rhs)
        if not den.is_positive:
            raise DerivationError(f"denominator {den} is not known to be positive")
        lhs, rhs = sp.factor(lhs * den), sp.cancel(rhs * den)
    return lhs, rhs


def _window_bound(slack: sp.Expr) -> tuple[str, sp.Expr]:
    """The bound on rho > 0 where ``slack(rho) > 0``, for slack strictly monotone in rho > 0.

    The slack's numerator must be ``c0 + c1 rho`` or ``c0 + c2 rho^2`` with a positive
    denominator; the sign of d(slack)/d(rho) over rho > 0 decides lower or upper bound.
    """
    num, den = sp.fraction(sp.together(slack))
    if not den.is_positive:
        raise DerivationError(f"denominator {den} of {slack} is not known to be positive")
    poly = sp.Poly(sp.expand(num), _rho)
    c = {m[0]: coef for m, coef in zip(poly.monoms(), poly.coeffs(), strict=True)}
    if poly.degree() == 1:
        root = sp.cancel(-c.get(0, 0) / c[1])
    elif poly.degree() == 2 and 1 not in c:
        root = sp.sqrt(sp.cancel(-c.get(0, 0) / c[2]))
    else:
        raise DerivationError(f"slack {slack} is not of the expected form in rho")
    if not root.is_positive:
        raise DerivationError(f"root {root} of {slack} is not known to be positive")
    slope = sp.diff(slack, _rho)
    if slope.is_negative:
        return "upper", root
    if slope.is_positive:
        return "lower", root
    raise DerivationError(f"slack {slack} is not monotone in rho > 0")


# --------------------------------------------------------------------------- the control laws
def law_11_of(S: SimpleNamespace) -> sp.Matrix:
    """The input (11) ``ũ = −k_D ẋ + k_P (x_d − x) + k_F (f_d − f) + k_I w``, ``w = ∫(f_d − f)``.

    Parameters
    ----------
    S : SimpleNamespace
        The gains ``kp, kd, kf, ki`` and the vectors ``xdot, x, x_d, f, f_d, w``, any dimension m.

    Returns
    -------
    sympy.Matrix
        ũ, m × 1.
    """
    return -S.kd * S.xdot + S.kp * (S.x_d - S.x) + S.kf * (S.f_d - S.f) + S.ki * S.w


def law_16_of(S: SimpleNamespace) -> sp.Matrix:
    """The parallel law (16) ``u = ũ + g + f_d`` (gravity compensation, force feed-forward).

    Written out term by term, so that the proof ``16_is_11`` compares two statements;
    :mod:`lyapforce.derivation.general` uses it at m = 6.

    Parameters
    ----------
    S : SimpleNamespace
        As for :func:`law_11_of`, with ``g`` as well.

    Returns
    -------
    sympy.Matrix
        u, m × 1.
    """
    return -S.kd * S.xdot + S.kp * (S.x_d - S.x) + S.g + S.f_d + S.kf * (S.f_d - S.f) + S.ki * S.w


def _control_laws(S: SimpleNamespace, prove: _Prover) -> dict[str, sp.Matrix]:
    """The laws (9), (11) and (16) in operational space and as the joint torques that realise them.

    In the measured force ``f`` (the force the controller reads, which the closed loop of (26)
    replaces by the contact force (6)) and the force set point ``f_d`` (a vector; the closed
    loop takes ``f_d = f_dn n``). The joint-space forms use ``tau = J^T u`` (3d) with (3a)-(3c):
    ``B = J^-T B_Q J^-1``, ``C xdot = J^-T C_Q qdot - B Jdot qdot`` (for ``xdot = J qdot``),
    ``g = J^-T g_Q``; they are proven equal to ``J^T u`` with matrix symbols, J^-1 written as
    ``adj(J) / det(J)`` in the explicit forms.

    Returns
    -------
    dict of str to sympy Matrix
        ``"law_11"`` (ũ), ``"law_16"`` (u of (16)), ``"law_9"`` (u of (9), in ``B``, ``C``),
        ``"tau_16"`` (``J^T (u - g) + g_Q``), ``"tau_9"`` (``B_Q J^-1 (M_d^-1 ũ - Jdot qdot)
        + b_Q + J^T f``, with the bias ``b_Q = C_Q qdot + g_Q``) and ``"integral_16"`` (the
        digital loop's update ``w + T (f_d - f)`` of the force integral), all 3x1.
    """
    f, f_d, v = S.f, S.f_d, S.xdot
    law_11 = law_11_of(S)  # (11): ũ, w = int_0^t (f_d - f)
    law_16 = law_16_of(S)  # (16)
    law_9 = S.B * law_11 / S.m_d + S.Cm * v + S.g + f  # (9) with M_d = m_d I, exact estimates
    prove("16_is_11", ("11", "16"), "(16) is the input (11) plus gravity compensation and force feed-forward: "
          "u = u~ + g + f_d", law_16 - (law_11 + S.g + f_d))
    prove("10", ("2", "9", "10"), "(9) with exact compensation (f measured = f) turns (2) into M_d xddot = u~: "
          "B xddot = u - f - C xdot - g = B M_d^-1 u~", (law_9 - f - S.Cm * v - S.g) - S.B * law_11 / S.m_d)

    def joint(J: Any, Jinv: Any, u_no_g: Any, ut: Any, B_Q: Any, b_Q: Any, g_Q: Any, Jdqd: Any,
              fm: Any) -> tuple[Any, Any]:
        # (16): tau = J^T u = J^T (u - g) + g_Q by (3c); (9): J qddot + Jdot qdot = xddot = M_d^-1 ũ (10)
        return J.T * u_no_g + g_Q, B_Q * (Jinv * (ut / S.m_d - Jdqd)) + b_Q + J.T * fm

    Jinv = S.J.adjugate() / S.J.det()
    prove("3_Jinv", ("3",), "J^-1 = adj(J) / det(J)", (S.J * Jinv - sp.eye(3)).applyfunc(sp.cancel))
    tau_16, tau_9 = joint(S.J, Jinv, law_16.xreplace(dict.fromkeys(S.g, 0)), law_11, S.B_Q, S.b_Q, S.g_Q,
                          S.Jdot_qd, f)
    # the same construction with matrix symbols, against J^T u with (3a)-(3c)
    J, B_Q, C_Q, Jd = (sp.MatrixSymbol(name, 3, 3) for name in ("J", "B_Q", "C_Q", "Jdot"))
    u_no_g, ut, qd, g_Q, fm = (sp.MatrixSymbol(name, 3, 1) for name in ("v", "ut", "qdot", "g_Q", "f"))
    B = J.T.I * B_Q * J.I  # (3a)
    C = J.T.I * C_Q * J.I - B * Jd * J.I  # (3b)
    g = J.T.I * g_Q  # (3c)
    t16, t9 = joint(J, J.I, u_no_g, ut, B_Q, C_Q * qd + g_Q, g_Q, Jd * qd, fm)
    u9 = B * ut / S.m_d + C * (J * qd) + g + fm  # (9) with xdot = J qdot
    prove("3_tau_16", ("3", "16"), "tau = J^T u of (16) is J^T (u - g) + g_Q, by (3c)",
          sp.Matrix(sp.expand(J.T * (u_no_g + g) - t16).doit()))
    prove("3_tau_9", ("3", "9", "10"), "tau = J^T u of (9) is B_Q J^-1 (M_d^-1 u~ - Jdot qdot) + C_Q qdot + g_Q "
          "+ J^T f, by (3a)-(3c)", sp.Matrix(sp.expand(J.T * u9 - t9).doit()))
    # The digital loop's force integral (lyapforce.analysis.digital_loop, step 5): w of (16) is
    # int_0^t (f_d - f), entering u as k_I w; over one sample period T, with the force held
    # with the sample, the rectangle rule gives w+ = w + T (f_d - f).
    integral_16 = S.w + S.T * (f_d - f)
    prove("16_integral", ("16",), "the integral enters (16) as k_I w (du/dw = k_I I), and the digital "
          "update w+ = w + T (f_d - f) is the rectangle rule of w = int_0^t (f_d - f) over T",
          sp.Matrix.hstack(law_16.jacobian(S.w) - S.ki * sp.eye(3),
                           (integral_16 - S.w) / S.T - (f_d - f)))
    return {"law_11": law_11, "law_16": law_16, "law_9": law_9, "tau_16": tau_16, "tau_9": tau_9,
            "integral_16": integral_16}


# --------------------------------------------------------------------------- the derivation
def _take(st: SimpleNamespace, names: str) -> tuple[Any, ...]:
    """The objects ``names`` (space-separated) of the story so far, in that order."""
    return tuple(getattr(st, name) for name in names.split())


def _christoffel_stage(st: SimpleNamespace) -> None:
    """Stage of :func:`_derive_all`: B(x), its derivatives and the Christoffel C; (5) and (35)."""
    S, v, prove, x, e, obj = _take(st, "S v prove x e obj")
    B, dB = S.B, S.dB
    Bdot = sp.zeros(3, 3)
    for kk in range(3):
        Bdot += dB[kk] * v[kk]
    christ = sp.Matrix(
        3, 3, lambda i, j: sum((dB[kk][i, j] + dB[j][i, kk] - dB[i][j, kk]) * v[kk] for kk in range(3)) / 2
    )
    skew = Bdot - 2 * christ
    prove("skew", ("5",), "Bdot - 2C is skew-symmetric for the Christoffel C of a general symmetric B(x)", skew + skew.T)
    kinetic = _q(v, S.Bfun, v)
    grad_kin = sp.Matrix([sp.diff(kinetic, x[i]).xreplace(S.to_symbols) for i in range(3)])
    prove("35", ("35",), "(C - Bdot) xdot = -1/2 d(xdot^T B xdot)/dx", (christ - Bdot) * v + grad_kin / 2)
    S_e = sp.zeros(3, 3)
    for kk in range(3):
        S_e += e[kk] * dB[kk]
    obj.update(Bdot=Bdot, christoffel=christ, S_e=S_e)
    st.__dict__.update(B=B, Bdot=Bdot, S_e=S_e, christ=christ, dB=dB)


def _laws_stage(st: SimpleNamespace) -> None:
    """Stage of :func:`_derive_all`: the control laws (9), (11), (16), in the measured force f."""
    S, prove, obj = _take(st, "S prove obj")
    laws = _control_laws(S, prove)
    obj.update(laws)
    st.__dict__.update(laws=laws)


def _contact_stage(st: SimpleNamespace) -> None:
    """Stage of :func:`_derive_all`: contact (6)/(8) and control law (16) in the original coordinates."""
    (k, nnT, S, n, x, laws, prove, kd, v, kp, kf, ki, I3) = _take(st, (
        "k nnT S n x laws prove kd v kp kf ki I3"
    ))
    K = k * nnT  # (8)
    Km = nnT / k  # (14), a generalised inverse of K
    f_d = S.f_dn * n  # f_d in R(K)
    f = K * (x - S.x0)  # (6)
    dx = S.x_d - x
    df = f_d - f
    # (16) with the measured force the contact force (6) and f_d = f_dn n; w = int_0^t df dtau
    u = laws["law_16"].xreplace({**dict(zip(S.f, f, strict=True)), **dict(zip(S.f_d, f_d, strict=True))})
    prove("16_closed", ("6", "16"), "the law (16) in the contact force (6): u = -k_D xdot + k_P dx + g + f_d + k_F df + k_I w",
          u - (-kd * v + kp * dx + S.g + f_d + kf * df + ki * S.w))
    Cm = S.Cm  # C(x, xdot) evaluated at the current state
    rhs = u - f - Cm * v - S.g  # (2): B xddot = u - f - C xdot - g
    prove(
        "df_along_n",
        ("16", "22"),
        "the force error lies along n: (I - n n^T) df = 0, so the integral w (w(0) = 0) stays on n: w = n omega",
        (I3 - nnT) * df,
    )
    st.__dict__.update(Cm=Cm, K=K, Km=Km, df=df, dx=dx, f_d=f_d, rhs=rhs)


def _equilibrium_stage(st: SimpleNamespace) -> None:
    """Stage of :func:`_derive_all`: equilibrium (12)-(15)."""
    (Km, f_d, K, S, I3, n, k, nnT, prove, rhs, v, df, x, obj) = _take(st, (
        "Km f_d K S I3 n k nnT prove rhs v df x obj"
    ))
    x_inf = Km * (f_d + K * S.x0) + (I3 - Km * K) * S.x_d  # (12) with K^- for the K^{-1} of the OCR
    x_inf_compact = n * S.f_dn / k + nnT * S.x0 + (I3 - nnT) * S.x_d
    prove("12_compact", ("12",), "x_inf = n f_dn / k + n n^T x0 + (I - n n^T) x_d", x_inf - x_inf_compact)
    x_inf = x_inf_compact
    prove("13", ("13",), "f_inf = K (x_inf - x0) = f_d", K * (x_inf - S.x0) - f_d)
    prove("14_ginv", ("14",), "K K^- K = K: K^- = n n^T / k is a generalised inverse of K", K * Km * K - K)
    R = sp.Matrix.hstack(S.p1, S.p2, n)
    prove("14_R", ("14",), "R diag(0, 0, 1/k) R^T = n n^T / k", R * sp.diag(0, 0, 1 / k) * R.T - Km)
    prove("15", ("15",), "K K^- = K^- K = n n^T", sp.Matrix.hstack(K * Km - nnT, Km * K - nnT))
    # unique equilibrium of the original loop: xdot = 0, xddot = 0, wdot = df = 0, w = n omega
    eqs_eq = reduce_unit_normal(
        sp.Matrix.vstack(
            rhs.subs(dict.fromkeys(v, 0)).subs(dict(zip(S.w, n * S.omega, strict=True))), sp.Matrix([(n.T * df)[0, 0]])
        ),
        n,
    )
    unknowns = list(x) + [S.omega]
    A_eq = eqs_eq.jacobian(unknowns)
    det_eq = sp.factor(reduce_unit_normal(A_eq.det(method="laplace"), n))
    omega_inf = _solve_linear((n.T * eqs_eq[:3, 0].subs(dict(zip(x, x_inf, strict=True))))[0, 0], S.omega, n)
    at_inf = eqs_eq.subs(dict(zip(x, x_inf, strict=True))).subs(S.omega, omega_inf)
    prove("12_equilibrium", ("12", "13"), "x = x_inf, xdot = 0 is an equilibrium of (2), (6), (16)", at_inf)
    unique = bool(det_eq.is_nonzero)
    prove("12_unique", ("12",), f"the equilibrium equations are linear in (x, omega) with determinant {sp.sstr(det_eq)} != 0",
          sp.Integer(0) if unique else det_eq)
    obj.update(x_inf=x_inf, equilibrium_determinant=det_eq, omega_inf=omega_inf)
    st.__dict__.update(det_eq=det_eq, x_inf=x_inf)


def _coordinates_stage(st: SimpleNamespace) -> None:
    """Stage of :func:`_derive_all`: coordinates (17)-(24)."""
    (kp, Km, f_d, K, S, n, k, prove, x, v, x_inf, I3, dx, df, ki, nnT, e, obj) = _take(st, (
        "kp Km f_d K S n k prove x v x_inf I3 dx df ki nnT e obj"
    ))
    d = kp * Km * (f_d + K * (S.x0 - S.x_d))  # (19)
    d_compact = kp * n * (S.f_dn / k + (n.T * (S.x0 - S.x_d))[0, 0])
    prove("19_compact", ("19",), "d = k_P n (f_dn / k + n^T (x0 - x_d))", d - d_compact)
    d = d_compact
    state = set(x) | set(v) | set(S.w)
    prove("19_constant", ("19",), "d depends on no state variable", sp.Integer(len(d.free_symbols & state)))
    e_of_x = x_inf - x  # (17)
    prove("18a", ("18",), "e = (I - K^- K) dx + K^- df", e_of_x - ((I3 - Km * K) * dx + Km * df))
    prove("18b", ("18",), "e = dx + K_P^-1 d", e_of_x - (dx + d / kp))
    prove("20", ("20",), "K^- K e = K^- df", Km * K * e_of_x - Km * df)
    edot = sp.Matrix([sum(sp.diff(ei, x[i]) * v[i] for i in range(3)) for ei in e_of_x])
    prove("21", ("21",), "edot = -xdot (x_inf is constant)", edot + v)
    s_inner = Km * S.w - Km * d / ki  # (22) before the rotation R^T
    prove("23", ("22", "23"), "the tangential part of (22) vanishes for any w: s = (0, 0, s_n)", (I3 - nnT) * s_inner)
    s_n_of = (n.T * s_inner)[0, 0]  # third row of R^T is n^T
    sdot_n_of = (n.T * Km * df)[0, 0]  # d/dt s_n with wdot = df
    back = dict(zip(x, x_inf - e, strict=True))
    prove("24", ("24",), "sdot_n = n^T e", sdot_n_of.subs(back) - (n.T * e)[0, 0])
    omega_of_s = _solve_linear(s_n_of.subs(dict(zip(S.w, n * S.omega, strict=True))) - S.s_n, S.omega, n)
    obj.update(d=d, omega_of_s=omega_of_s, s_n=s_n_of)
    st.__dict__.update(back=back, d=d, omega_of_s=omega_of_s)


def _closed_loop_stage(st: SimpleNamespace) -> None:
    """Stage of :func:`_derive_all`: closed loop (26)/(27)."""
    (back, S, n, omega_of_s, prove, kp, dx, e, d, ki, k, rhs, v, B, I3, nnT, Cm, obj, Bdot, S_e,
     K, Km) = _take(st, (
        "back S n omega_of_s prove kp dx e d ki k rhs v B I3 nnT Cm obj Bdot S_e K Km"
    ))
    to_z = {**back, **dict(zip(S.w, n * omega_of_s, strict=True))}
    prove("offsets_kp", ("18", "19"), "k_P dx = k_P e - d", (kp * dx).subs(back) - (kp * e - d))
    prove("offsets_ki", ("19", "22"), "k_I int df = k_I k n s_n + d", (ki * S.w).subs(to_z) - (ki * k * n * S.s_n + d))
    rhs_z = reduce_unit_normal(rhs.subs(to_z), n)
    zero_z = dict.fromkeys(list(v) + list(e) + [S.s_n], 0)
    prove("offsets_cancel", ("27",), "the constant offsets (d, x_d, x0, f_d) cancel: B xddot vanishes at z = 0", rhs_z.subs(zero_z))
    G1 = rhs_z.jacobian(S.z)
    prove("27_linear", ("26", "27"), "B xddot = G1 z exactly (C is C(x, xdot) at the current state)", rhs_z - G1 * S.z)
    G = sp.Matrix.vstack(G1, -v.jacobian(S.z), sp.Matrix([(n.T * e)[0, 0]]).jacobian(S.z))
    M = sp.diag(B, I3, 1)
    Minv = sp.diag(S.Binv, I3, 1)  # B^-1 written with its own symbols
    F = Minv * G  # (27): M zdot = G z
    Ks = G1[:, 3:6]
    a_ks, c_ks = _iso_plus_nn(Ks, n)
    prove("27_Ks", ("27",), f"the stiffness block is {sp.sstr(a_ks)} I + {sp.sstr(c_ks)} n n^T", Ks - (a_ks * I3 + c_ks * nnT))
    # the linearisation at the equilibrium: xdot = 0, so C(x, xdot) = 0 (C is linear in xdot)
    F0 = F.xreplace(dict.fromkeys(Cm, 0))
    obj.update(M=M, G=G, F=F, F0=F0, Minv=Minv, Ks=Ks)
    # beyond the paper: the isotropic channels of F0, their Hurwitz determinants and Routh limit in k
    obj.update(_isotropic_channels(S, prove, obj))

    ns = SimpleNamespace(**vars(S))
    ns.C, ns.Bdot, ns.S_e, ns.K, ns.Kminus = Cm, Bdot, S_e, K, Km
    agrees: dict[str, bool] = {}
    agrees["27"] = prove.compare("27_printed", ("27",), "derived F equals printed F", F - paper.build_printed("27", ns))
    st.__dict__.update(G=G, G1=G1, Ks=Ks, M=M, agrees=agrees, ns=ns)


def _vdot_stage(st: SimpleNamespace) -> None:
    """Stage of :func:`_derive_all`: P (30), PF (32), Pdot/2 (33), Vdot (31)."""
    (B, rho, Ks, G1, n, agrees, prove, ns, M, G, S, x, v, Cm, christ, obj) = _take(st, (
        "B rho Ks G1 n agrees prove ns M G S x v Cm christ obj"
    ))
    P = sp.BlockMatrix(
        [
            [B, -rho * B, sp.zeros(3, 1)],
            [-rho * B, Ks, G1[:, 6]],
            [sp.zeros(1, 3), G1[:, 6].T, sp.Matrix([[rho * reduce_unit_normal((n.T * G1[:, 6])[0, 0], n)]])],
        ]
    ).as_explicit()
    P = sp.Matrix(P)
    agrees["30"] = prove.compare("30_printed", ("30",), "P (built from the closed-loop stiffness Ks and k_I k n) equals printed P", P - paper.build_printed("30", ns))
    prove("30_symmetric", ("30",), "P is symmetric", P - P.T)
    L = P.copy()
    L[:, 0:3] = P[:, 0:3].xreplace({B[i, j]: (1 if i == j else 0) for i in range(3) for j in range(3)})
    prove("PMinv", ("32",), "P M^-1 = L, proven as L M = P", L * M - P)
    PF = (L * G).applyfunc(sp.expand)
    agrees["32"] = prove.compare("32_printed", ("32",), "PF = L G equals printed (32) as read", PF - paper.build_printed("32", ns))
    Pfun = P.xreplace({B[i, j]: S.Bfun[i, j] for i in range(3) for j in range(3)})
    Pdot = sp.zeros(7, 7)
    for kk in range(3):
        Pdot += Pfun.diff(x[kk]).xreplace(S.to_symbols) * v[kk]
    half_Pdot = Pdot / 2
    agrees["33"] = prove.compare("33_printed", ("33",), "P depends on x only through B(x): Pdot/2 equals printed (33)", half_Pdot - paper.build_printed("33", ns))
    z = S.z
    V = _q(z, P, z) / 2
    # dV/dt = (dV/dz) zdot + (dV/dx) xdot = (P z)^T M^-1 G z + 1/2 z^T Pdot z = z^T (L G + Pdot/2) z:
    # dV/dz = P z because P is symmetric (30_symmetric), and V depends on x only through B(x),
    # linearly, so dV/dx_k = 1/2 z^T (dP/dx_k) z. The tests check this against finite differences.
    agrees["31"] = True
    core = PF + half_Pdot
    core_sym = ((core + core.T) / 2).applyfunc(sp.expand)
    Vdot_C = sp.expand(_q(z, core_sym, z))  # with the placeholder C
    printed34_C = paper.build_printed("34", ns)
    prove("34_uses_5", ("5", "34"), "Vdot - (34) = xdot^T (Bdot/2 - C) xdot for any C: (34) uses (5)",
          Vdot_C - printed34_C - _q(v, half_Pdot[0:3, 0:3] - Cm, v))
    sub_christ = {Cm[i, j]: christ[i, j] for i in range(3) for j in range(3)}
    Vdot_34 = sp.expand(Vdot_C.xreplace(sub_christ))
    ns_ch = SimpleNamespace(**vars(ns))
    ns_ch.C = christ
    agrees["34"] = prove.compare("34_printed", ("34",), "with the Christoffel C, Vdot equals printed (34)", Vdot_34 - paper.build_printed("34", ns_ch))
    obj.update(P=P, L=L, PF=PF, Pdot=Pdot, half_Pdot=half_Pdot, core=core, core_sym=core_sym, Vdot_31=Vdot_C, Vdot_34=Vdot_34, V=V)
    st.__dict__.update(P=P, V=V, Vdot_34=Vdot_34, core_sym=core_sym, z=z)


def _vdot_36_stage(st: SimpleNamespace) -> None:
    """Stage of :func:`_derive_all`: (36): apply (35) and sdot_n = n^T e."""
    (core_sym, n, prove, I3, nnT, v, kd, rho, B, e, S_e, S, Vdot_34, ns, agrees, obj) = _take(st, (
        "core_sym n prove I3 nnT v kd rho B e S_e S Vdot_34 ns agrees obj"
    ))
    a_ee, c_ee = _iso_plus_nn(core_sym[3:6, 3:6], n)
    sdot_coef = sp.factor(-c_ee)
    prove("36_ee", ("34", "36"), f"e-block of (34) = {sp.sstr(a_ee)} I - k(rho k'_F - k_I) n n^T",
          core_sym[3:6, 3:6] - (a_ee * I3 - sdot_coef * nnT))
    Vdot_36 = (
        -_q(v, kd * I3 - rho * B, v)
        + rho * kd * _q(e, I3, v)
        - rho / 2 * _q(v, S_e, v)
        + a_ee * _q(e, I3, e)
        - sdot_coef * S.sdot_n**2
    )
    sdot_sub = {S.sdot_n: (n.T * e)[0, 0]}
    prove("36", ("35", "36"), "Vdot (34) rewritten with (35) and (24)", Vdot_34 - Vdot_36.subs(sdot_sub))
    printed36 = paper.build_printed("36", ns)
    agrees["36"] = prove.compare("36_printed", ("36",), "derived (36) equals printed (36)", Vdot_36.subs(sdot_sub) - printed36)
    prove.compare("36_read_sdot", ("36",), "printed (36) with s_n^2 read as sdot_n^2 equals the derivation",
          printed36.subs(S.s_n, (n.T * e)[0, 0]) - Vdot_36.subs(sdot_sub))
    obj.update(Vdot_36=Vdot_36)
    st.__dict__.update(Vdot_36=Vdot_36, sdot_coef=sdot_coef, sdot_sub=sdot_sub)


def _bound_38_stage(st: SimpleNamespace) -> None:
    """Stage of :func:`_derive_all`: (38): bound with (37) and (28)."""
    (rho, v, S, I3, B, S_e, Vdot_36, e, prove, sdot_coef, ns, agrees, obj) = _take(st, (
        "rho v S I3 B S_e Vdot_36 e prove sdot_coef ns agrees obj"
    ))
    slack_B = rho * _q(v, S.lam_M * I3 - B, v)  # >= 0 by (37), rho > 0
    slack_phi = rho / 2 * _q(v, S.phi * I3 + S_e, v)  # >= 0 by (28), rho > 0
    bound = sp.expand(Vdot_36 + slack_B + slack_phi)
    Q = sp.Matrix(2, 2, lambda i, j: sp.expand(-sp.diff(bound, [v[0], e[0]][i], [v[0], e[0]][j]) / 2))
    wv = sp.Matrix.vstack(v, e)
    prove("38", ("37", "28", "38"), "Vdot <= Vdot + rho xdot^T(lambda_M I - B)xdot + rho/2 xdot^T(Phi I + S_e)xdot = "
          "-(xdot, e)^T (Q38 (x) I) (xdot, e) - k(rho k'_F - k_I) sdot_n^2",
          bound + _q(wv, sp.kronecker_product(Q, I3), wv) + sdot_coef * S.sdot_n**2)
    tail_printed = paper.build_printed("38", ns)
    # the print's tail has s_n^2 where the derivation has sdot_n^2: compare as printed
    agrees["38"] = prove.compare("38_tail_printed", ("38",), "the tail of (38) equals printed", tail_printed + sdot_coef * S.sdot_n**2)
    prove.compare("38_tail_read_sdot", ("38",), "the tail of (38), s_n read as sdot_n, equals printed",
                  tail_printed.subs(S.s_n, S.sdot_n) + sdot_coef * S.sdot_n**2)
    q00, q01 = paper.LEGIBLE_38(ns)
    legible = prove.compare("38_legible_entries", ("38",), "the two legible entries of the garbled matrix are Q38[0,0], Q38[0,1]",
                            sp.Matrix([q00 - Q[0, 0], q01 - Q[0, 1]]))
    agrees["38"] = agrees["38"] and legible
    obj.update(Vdot_38_bound=bound, Q38_full=sp.kronecker_product(Q, I3))
    st.__dict__.update(Q=Q, wv=wv)


def _forms_39_40_stage(st: SimpleNamespace) -> None:
    """Stage of :func:`_derive_all`: V (39), (40)."""
    (P, n, I3, prove, k, wv, S, V, sdot_sub, agrees, ns, v, B, rho, e, obj) = _take(st, (
        "P n I3 prove k wv S V sdot_sub agrees ns v B rho e obj"
    ))
    a_p, c_p = _iso_plus_nn(P[3:6, 3:6], n)
    P_xe_full = sp.BlockMatrix([[P[0:3, 0:3], P[0:3, 3:6]], [P[3:6, 0:3], a_p * I3]]).as_explicit()
    p23n = reduce_unit_normal((n.T * P[3:6, 6])[0, 0], n)
    prove("40_p23", ("40",), "the e-s_n block of P is along n", P[3:6, 6] - p23n * n)
    P40_s = (sp.Matrix([[P[6, 6], p23n], [p23n, c_p]]) / k).applyfunc(sp.factor)
    V_40 = _q(wv, P_xe_full, wv) / 2 + k / 2 * _q(sp.Matrix([S.s_n, S.sdot_n]), P40_s, sp.Matrix([S.s_n, S.sdot_n]))
    prove("40", ("29", "40"), "V = 1/2 z^T P z equals the compact form (40)", V - V_40.subs(sdot_sub))
    agrees["40"] = prove.compare("40_printed", ("40",), "derived (40) equals printed (40)", (V_40 - paper.build_printed("40", ns)).subs(sdot_sub))
    V_39 = (
        _q(v, B, v) / 2 - rho * _q(v, B, e) + a_p * _q(e, I3, e) / 2
        + k * P40_s[1, 1] / 2 * S.sdot_n**2 + k * P40_s[0, 1] * S.s_n * S.sdot_n + k * P40_s[0, 0] / 2 * S.s_n**2
    )
    prove("39", ("39",), "V expanded term by term", V - V_39.subs(sdot_sub))
    printed39 = paper.build_printed("39", ns)
    agrees["39"] = prove.compare("39_printed", ("39",), "derived (39) equals printed (39)", (V_39 - printed39).subs(sdot_sub))
    prove("40_p12", ("40",), "P_12 = -rho P_11, so P_11^-1 P_12 = -rho I", P_xe_full[0:3, 3:6] + rho * P_xe_full[0:3, 0:3])
    T = sp.BlockMatrix([[I3, rho * I3], [sp.zeros(3), I3]]).as_explicit()
    schur_xe = a_p * I3 - rho**2 * B
    prove("40_congruence", ("40", "43"), "T^T P_xe T = diag(B, k_P I - rho^2 B), T = [[I, rho I], [0, I]]",
          T.T * P_xe_full * T - sp.diag(B, schur_xe))
    Pb = P_xe_full.xreplace({B[i, j]: (S.beta if i == j else 0) for i in range(3) for j in range(3)})
    P40_xe = sp.Matrix([[Pb[0, 0], Pb[0, 3]], [Pb[3, 0], Pb[3, 3]]])
    prove("40_eigen", ("40", "43"), "with B = beta I the 6x6 block is P40_xe(beta) (x) I",
          Pb - sp.kronecker_product(P40_xe, I3))
    obj.update(V_39=V_39, V_40=V_40, P_xe=P_xe_full, P40_s=P40_s, schur_xe=schur_xe, T=T)
    st.__dict__.update(P40_s=P40_s, P40_xe=P40_xe)


def _conditions_stage(st: SimpleNamespace) -> None:
    """Stage of :func:`_derive_all`: conditions (41)-(43) by Schur complements."""
    Q, P40_s, P40_xe, S, prove, ns, agrees = _take(st, "Q P40_s P40_xe S prove ns agrees")
    conds: dict[str, sp.Rel] = {}
    checks: dict[str, ConditionCheck] = {}
    origin = {
        "41": "Q38 > 0 (Vdot <= 0 in (38)): Schur complement of the e-e pivot rho k_P",
        "42": "(40) block 2 > 0 (V > 0): Schur complement of the pivot rho k_I; the sdot_n^2 term of (38) "
        "needs only the weaker rho k'_F >= k_I",
        "43": "(40) block 1 > 0 (V > 0): Schur complement k_P I - rho^2 B > 0, per eigenvalue beta of B, worst at beta = lambda_M by (37)",
    }
    l41, r41 = _schur_relation(Q, 1, clear_denominator=False)
    l42, r42 = _schur_relation(P40_s, 0, clear_denominator=True)
    l43b, r43b = _schur_relation(P40_xe, 0, clear_denominator=False)
    if not sp.diff(l43b - r43b, S.beta).is_negative:
        raise DerivationError("(43) slack is not decreasing in beta")
    l43, r43 = l43b.subs(S.beta, S.lam_M), r43b.subs(S.beta, S.lam_M)
    implied = sp.cancel(Q[0, 0] - (l41 - r41))
    prove("41_implies_q11", ("41",), "(41) implies Q38[0,0] > 0: Q38[0,0] - slack41 = rho k_D^2/(4 k_P) > 0",
          sp.Integer(0) if implied.is_positive else implied)
    for eq, (lhs, rhs) in {"41": (l41, r41), "42": (l42, r42), "43": (l43, r43)}.items():
        rel = sp.StrictGreaterThan(lhs, rhs, evaluate=False)
        pr = paper.build_printed(eq, ns)
        diff = sp.cancel((lhs - rhs) - (pr.lhs - pr.rhs))
        same = diff == 0
        if not same:
            ratio = sp.cancel((pr.lhs - pr.rhs) / (lhs - rhs))
            same = bool(ratio.is_positive) and not (ratio.free_symbols & {_rho})
        conds[eq] = rel
        checks[eq] = ConditionCheck(eq, rel, pr, bool(same), origin[eq], (_homogeneous(rel), _homogeneous(pr)))
        agrees[eq] = bool(same)
    # (41) implies (43): with k_D > rho lambda_M (from (41)), the identity
    # 4 (k_D - rho lambda_M) slack43 = 4 k_P slack41|_{Phi=0} + rho (k_D - 2 rho lambda_M)^2
    # makes slack43 > 0 whenever slack41 > 0 (slack41 only grows as Phi decreases).
    slack41_phi0 = sp.expand(4 * _kp * (l41 - r41).subs(S.phi, 0))
    prove("41_implies_43", ("41", "43"),
          "(41) implies (43): 4 (k_D - rho lambda_M)(k_P - rho^2 lambda_M) = 4 k_P slack41|_(Phi=0) "
          "+ rho (k_D - 2 rho lambda_M)^2, so (43) is redundant given (41)",
          4 * (_kd - _rho * S.lam_M) * (l43 - r43) - slack41_phi0 - _rho * (_kd - 2 * _rho * S.lam_M) ** 2)
    lower: dict[str, sp.Expr] = {}
    upper: dict[str, sp.Expr] = {}
    for eq, rel in conds.items():
        side, bound_rho = _window_bound(rel.lhs - rel.rhs)
        (lower if side == "lower" else upper)[eq] = bound_rho
    window = RhoWindow(lower=lower, upper=upper)
    blocks = {"Q38": Q, "P40_xe": P40_xe, "P40_s": P40_s}
    st.__dict__.update(blocks=blocks, checks=checks, conds=conds, window=window)


def _derive_all() -> Derivation:
    """The derivation in paper order: each stage adds its objects to the story ``st``."""
    t0 = time.perf_counter()
    S = _make_symbols()
    prove = _Prover(S.n)
    obj: dict[str, Any] = {}
    n, I3, k, x, v, e = S.n, S.I3, S.k, S.x, S.xdot, S.e
    kp, kd, kf, ki, rho = S.kp, S.kd, S.kf, S.ki, S.rho
    nnT = n * n.T

    st = SimpleNamespace(I3=I3, S=S, e=e, k=k, kd=kd, kf=kf, ki=ki, kp=kp, n=n, nnT=nnT, obj=obj,
                         prove=prove, rho=rho, t0=t0, v=v, x=x)
    _christoffel_stage(st)
    _laws_stage(st)
    _contact_stage(st)
    _equilibrium_stage(st)
    _coordinates_stage(st)
    _closed_loop_stage(st)
    _vdot_stage(st)
    _vdot_36_stage(st)
    _bound_38_stage(st)
    _forms_39_40_stage(st)
    _conditions_stage(st)
    (x, v, e, S, z, n, B, dB, Cm, agrees, obj, checks, window, Q, P40_xe, P40_s, sdot_coef,
     det_eq, prove, ns, conds, blocks, t0) = _take(st, (
        "x v e S z n B dB Cm agrees obj checks window Q P40_xe P40_s sdot_coef det_eq "
        "prove ns conds blocks t0"
    ))
    symbols = {
        **{name: s for name, s in SYMBOLS.items()},
        "x": x, "xdot": v, "e": e, "s_n": S.s_n, "sdot_n": S.sdot_n, "z": z, "n": n, "B": B, "dB": dB,
        "Binv": S.Binv, "C": Cm, "x_d": S.x_d, "x0": S.x0, "f_dn": S.f_dn, "g": S.g, "w": S.w, "omega": S.omega,
        "Bfun": S.Bfun, "f": S.f, "f_d": S.f_d, "m_d": S.m_d, "J": S.J, "B_Q": S.B_Q, "b_Q": S.b_Q, "g_Q": S.g_Q,
        "Jdot_qd": S.Jdot_qd, "T": S.T,
    }
    equations = _equation_table(agrees, obj, checks, window, Q, P40_xe, P40_s, sdot_coef, det_eq, prove.proofs, ns)
    return Derivation(
        equations=equations,
        conditions=conds,
        rho_window=window,
        blocks=blocks,
        sdot_coefficient=sdot_coef,
        condition_checks=checks,
        proofs=tuple(prove.proofs),
        comparisons=tuple(prove.comparisons),
        symbols=symbols,
        objects=obj,
        seconds=time.perf_counter() - t0,
    )


# --------------------------------------------------------------------------- errata table
_A_CONTACT = (
    "contact is permanent and bilateral: (6) is used for every x, so the plane never releases the end "
    "effector (a real contact is unilateral, f = 0 when n^T(x - x0) < 0); contact at the equilibrium needs f_dn > 0"
)
_A_W0 = "the force integral starts from zero (int_0^t), so it stays on n"
_A_LOCAL = (
    "(28) bounds a quantity that grows with ||e||: it can hold only while e stays in a bounded region, "
    "so the theorem is local (the region must contain the sublevel set of V the motion starts in)"
)
_A_B = "(37) must hold uniformly over the region the motion visits (away from kinematic singularities)"
_A_C = "C in Christoffel form, or any C with the same C xdot (that is all (34)-(36) use)"
_A_GAINS = ("k > 0, rho > 0, k_P, k_D, k_I > 0 and k_F >= 0 (used to divide and to keep pivots positive; "
            "k_F enters only through 1 + k_F, and the derivation runs with k_F >= 0, so k_F = 0 is covered)")


def _equation_table(
    agrees: dict[str, bool],
    obj: dict[str, Any],
    checks: dict[str, ConditionCheck],
    window: RhoWindow,
    Q: sp.Matrix,
    P40_xe: sp.Matrix,
    P40_s: sp.Matrix,
    sdot_coef: sp.Expr,
    det_eq: sp.Expr,
    proofs: list[Proof],
    ns: SimpleNamespace,
) -> tuple[EquationCheck, ...]:
    held = {p.name: p.holds for p in proofs}

    def ok(*names: str) -> bool:
        return all(held[nm] for nm in names)

    s, lx = sp.sstr, sp.latex
    Ks = obj["Ks"]
    a_ks, c_ks = _iso_plus_nn(Ks, ns.n)
    ks_txt = f"{s(a_ks)} I + {s(c_ks)} n n^T"
    ks_tex = rf"{lx(a_ks)} I + {lx(c_ks)}\, n n^T"
    kIk = s(sp.factor(reduce_unit_normal((ns.n.T * obj["G"][0:3, 6])[0, 0], ns.n)))
    q_txt = s(Q.tolist())
    c43 = checks["43"]
    # a witness that the printed (43), on its own, admits an indefinite V when lambda_M < 1 kg
    # (together with (41) it cannot: proof "41_implies_43")
    wit = {_lam_M: sp.Rational(1, 2), _rho: 1, _kp: sp.Rational(3, 10), _beta: sp.Rational(1, 2)}
    pr_slack = float((c43.printed.lhs - c43.printed.rhs).subs(wit))
    de_slack = float((c43.derived.lhs - c43.derived.rhs).subs(wit))
    min_eig = float(np.linalg.eigvalsh(np.array(P40_xe.subs(wit).tolist(), dtype=float)).min())
    rows: list[tuple[str, bool, str, str, str, str]] = [
        ("12", ok("12_compact", "12_equilibrium", "12_unique"),
         "x_inf = n f_dn/k + n n^T x0 + (I - n n^T) x_d (K^- = n n^T / k)", r"x_\infty = \frac{f_{dn}}{k} n + n n^T x_0 + (I - n n^T) x_d",
         f"agrees reading the printed K^-1 as the generalised inverse K^-; the equilibrium is unique (determinant {s(det_eq)})", _A_CONTACT),
        ("13", ok("13"), "K (x_inf - x0) - f_d = 0", r"K(x_\infty - x_0) = f_d", "agrees", ""),
        ("14", ok("14_ginv", "14_R"), "K^- = n n^T / k with K K^- K = K", r"K^- = \tfrac{1}{k} n n^T", "agrees: a generalised inverse (K has rank 1)", ""),
        ("15", ok("15"), "K K^- = K^- K = n n^T", r"K K^- = K^- K = n n^T", "agrees (uses n^T n = 1)", ""),
        ("16", ok("16_closed", "16_is_11", "3_tau_16"), "input: u = -k_D xdot + k_P dx + g + f_d + k_F df + k_I w, wdot = df", r"u = -k_D \dot x + k_P \Delta x + g + f_d + k_F \Delta f + k_I \int_0^t \Delta f",
         "input: the control law, used as given with f_d = f_dn n in R(K)", ""),
        ("17", True, "e = x_inf - x", r"e = x_\infty - x", "definition", ""),
        ("18", ok("18a", "18b"), "e = (I - K^- K) dx + K^- df = dx + d/k_P", r"e = (I - K^-K)\Delta x + K^-\Delta f = \Delta x + K_P^{-1} d", "agrees (both equalities)", ""),
        ("19", ok("19_constant"), "d = k_P n (f_dn/k + n^T (x0 - x_d)), free of x, xdot and the integral", r"d = K_P K^-(f_d + K(x_0 - x_d))", "agrees: d is constant", ""),
        ("20", ok("20"), "K^- K e = K^- df", r"K^- K e = K^- \Delta f", "agrees", ""),
        ("21", ok("21"), "edot = -xdot", r"\dot e = -\dot x", "agrees", ""),
        ("22", ok("df_along_n"), "s = R^T (K^- w - K_I^-1 K^- d), w = int_0^t df = n omega", r"s = R^T(K^- w - K_I^{-1} K^- d)", "definition; the force error lies along n", _A_W0),
        ("23", ok("23"), "s = (0, 0, s_n), s_n = n^T (K^- w - K^- d / k_I)", r"s = (0, 0, s_n)^T", "agrees: the tangential part vanishes for any w", ""),
        ("24", ok("24"), "sdot_n = n^T e", r"\dot s_n = n^T e", "agrees (uses (20) and n^T n = 1)", ""),
        ("25", True, "z = (xdot, e, s_n)", r"z = (\dot x, e, s_n)", "definition", ""),
        ("26", ok("27_linear", "offsets_cancel"), "M zdot = G z, M = diag(B, I, 1): zdot = F(x, xdot) z", r"\dot z = F(x, \dot x)\, z",
         "agrees; F depends on the state through B(x) and C(x, xdot), so (26) is quasi-linear, not LTI", _A_CONTACT),
        ("27", agrees["27"] and ok("offsets_kp", "offsets_ki", "offsets_cancel", "27_Ks"),
         f"F = [[-B^-1 (C + k_D I), B^-1 ({ks_txt}), {kIk} B^-1 n], [-I, O, 0], [0^T, n^T, 0]]",
         rf"F = \begin{{pmatrix}} -B^{{-1}}(C + k_D I) & B^{{-1}}({ks_tex}) & {kIk.replace('*', ' ')} B^{{-1}} n \\ -I & O & 0 \\ 0^T & n^T & 0 \end{{pmatrix}}",
         "agrees; the offsets cancel: k_P dx = k_P e - d and k_I w = k_I k n s_n + d", _A_CONTACT),
        ("28", True, "|| sum_i e_i dB/dx_i || <= Phi (spectral norm), used as -rho/2 xdot^T S_e xdot <= rho Phi/2 |xdot|^2",
         r"\|\textstyle\sum_i e_i \partial B/\partial x_i\| \le \Phi", "assumption; the printed epsilon_i are the components e_i of e", _A_LOCAL),
        ("29", True, "V = 1/2 z^T P z", r"V = \tfrac12 z^T P z", "definition", ""),
        ("30", agrees["30"] and ok("30_symmetric"), f"P = [[B, -rho B, 0], [-rho B, {ks_txt}, {kIk} n], [0^T, {kIk} n^T, rho {kIk}]]",
         rf"P = \begin{{pmatrix}} B & -\rho B & 0 \\ -\rho B & {ks_tex} & k_I k\, n \\ 0^T & k_I k\, n^T & \rho k_I k \end{{pmatrix}}",
         "agrees; P is symmetric, its e-e block is the closed-loop stiffness of (27)", ""),
        ("31", ok("PMinv", "30_symmetric"), "Vdot = (P z)^T M^-1 G z + dV/dx xdot = z^T (P F + Pdot/2) z", r"\dot V = z^T(PF + \tfrac12\dot P) z",
         "agrees; P depends on x through B(x) only", ""),
        ("32", agrees["32"] and ok("PMinv"), "P F = L G, L = P M^-1; entries as in the reading of (32)", r"PF = L G,\ L = P M^{-1}",
         "agrees once the printed layout, scattered by the scan's OCR, is reassembled column by column", ""),
        ("33", agrees["33"], "Pdot/2 = [[Bdot/2, -rho/2 Bdot, 0], [-rho/2 Bdot, O, 0], [0^T, 0^T, 0]]", r"\tfrac12\dot P", "agrees", ""),
        ("34", agrees["34"] and ok("34_uses_5", "skew"), "Vdot = xdot^T(-k_D I + rho B)xdot + rho e^T(k_D I + C - Bdot)xdot + e^T(k_I k n n^T - rho Ks)e",
         r"\dot V = \dot x^T(-k_D I + \rho B)\dot x + \rho e^T(k_D I + C - \dot B)\dot x + e^T(k_I k n n^T - \rho K_s) e",
         "agrees; uses the skew-symmetry (5), which holds for the Christoffel C", _A_C),
        ("35", ok("35"), "(C - Bdot) xdot = -1/2 d(xdot^T B xdot)/dx", r"(C - \dot B)\dot x = -\tfrac12 \partial(\dot x^T B \dot x)/\partial x",
         "agrees, proven for a general symmetric B(x)", _A_C),
        ("36", agrees["36"],
         f"Vdot = -xdot^T(k_D I - rho B)xdot + rho k_D e^T xdot - rho/2 xdot^T S_e xdot + ({s(_a_ee_of(obj, ns))}) e^T e - {s(sdot_coef)} sdot_n^2, S_e = sum_i e_i dB/dx_i",
         rf"\dot V = \dots - {lx(sdot_coef)}\,\dot s_n^2",
         "DIFFERS: prints s_n^2; the derivation gives sdot_n^2 = (n^T e)^2 (the e-block of (34)); agrees once s_n is read sdot_n", ""),
        ("37", True, "lambda_m I <= B(x) <= lambda_M I", r"\lambda_m I \le B \le \lambda_M I", "assumption; used as rho xdot^T(lambda_M I - B)xdot >= 0", _A_B),
        ("38", agrees["38"] and ok("38"),
         f"Vdot <= -(xdot, e)^T (Q38 (x) I) (xdot, e) - {s(sdot_coef)} sdot_n^2, Q38 = {q_txt}",
         rf"\dot V \le -\begin{{pmatrix}}\dot x\\ e\end{{pmatrix}}^T \left({lx(Q)} \otimes I\right)\begin{{pmatrix}}\dot x\\ e\end{{pmatrix}} - {lx(sdot_coef)}\,\dot s_n^2",
         "DIFFERS: the tail prints s_n^2 for sdot_n^2; the matrix is garbled by OCR (its two legible entries match Q38[0,0] and Q38[0,1])",
         _A_LOCAL + "; " + _A_B),
        ("39", agrees["39"],
         f"V = 1/2 xdot^T B xdot - rho xdot^T B e + 1/2 k_P e^T e + 1/2 {s(_k_times(P40_s[1, 1]))} sdot_n^2 + {s(_k_times(P40_s[0, 1]))} s_n sdot_n + 1/2 {s(_k_times(P40_s[0, 0]))} s_n^2",
         r"V = \tfrac12 \dot x^T B \dot x - \rho \dot x^T B e + \tfrac12 k_P e^Te + \tfrac12 k'_F k\, \dot s_n^2 + k_I k\, s_n \dot s_n + \tfrac{\rho}{2} k_I k\, s_n^2",
         "DIFFERS: prints 1/2 k'_F k s_n^2; the derivation gives 1/2 k'_F k sdot_n^2 (consistent with the printed (40))", ""),
        ("40", agrees["40"] and ok("40", "40_p23"),
         f"V = 1/2 (xdot, e)^T [[B, -rho B], [-rho B, k_P I]] (xdot, e) + k/2 (s_n, sdot_n) {s(P40_s.tolist())} (s_n, sdot_n)",
         rf"V = \tfrac12 w^T \begin{{pmatrix}} B & -\rho B\\ -\rho B & k_P I\end{{pmatrix}} w + \tfrac{{k}}{{2}} (s_n, \dot s_n) {lx(P40_s)} (s_n, \dot s_n)^T",
         "agrees; note sdot_n = n^T e is not independent of e", ""),
    ]
    out = [
        EquationCheck(eq, bool(agr), paper.PRINTED[eq].text, der, note, asm, paper.PRINTED[eq].latex, der_tex)
        for eq, agr, der, der_tex, note, asm in rows
    ]
    cond_notes = {
        "41": "agrees: Schur complement of Q38 (Vdot <= 0); it implies Q38[0,0] > 0 and also (43)",
        "42": "agrees: it is the positivity of block 2 of (40) (V > 0), not a Vdot condition; (38) needs only rho k'_F >= k_I",
        "43": (
            "DIFFERS: prints rho^2 lambda_M^2, dimensionally inconsistent (N/m vs kg^2/s^2); the derivation gives "
            f"rho^2 lambda_M (block 1 of (40)). On its own the print is weaker for lambda_M < 1 kg "
            f"(lambda_M = 0.5 kg, rho = 1/s, k_P = 0.3 N/m passes it, slack {pr_slack:.3g}, not the derivation, "
            f"slack {de_slack:.3g}; block 1 of (40) then has eigenvalue {min_eig:.3g} < 0), but (41) implies the derived (43) "
            + ("(proven), so the misprint never admits unsafe gains; for lambda_M > 1 kg it needlessly shrinks the window"
               if ok("41_implies_43") else "(NOT proven: see the proofs)")
        ),
    }
    for eq in ("41", "42", "43"):
        c = checks[eq]
        out.append(
            EquationCheck(
                eq, c.agrees, paper.PRINTED[eq].text, _rel_text(c.derived), cond_notes[eq], _A_GAINS if eq != "43" else _A_B,
                paper.PRINTED[eq].latex, sp.latex(c.derived),
            )
        )
    return tuple(out)


def _a_ee_of(obj: dict[str, Any], ns: SimpleNamespace) -> sp.Expr:
    """Isotropic coefficient of the e-e block of the symmetric core (``-rho k_P``)."""
    return _iso_plus_nn(obj["core_sym"][3:6, 3:6], ns.n)[0]


def _k_times(expr: sp.Expr) -> sp.Expr:
    """``k * expr`` factored (used to print the coefficients of (39))."""
    return sp.factor(_k * expr)


# --------------------------------------------------------------------------- isotropic channels of F0
# Beyond the paper: the linearised loop F0 of (27) with an isotropic inertia B = beta I splits into
# a normal channel (n^T xdot, n^T e, s_n) and two tangential ones (p^T xdot, p^T e), p ⟂ n. Their
# characteristic polynomials, Hurwitz determinants and the stiffness limit of the Routh condition
# are derived here from the derivation's own F0, M and G (lyapforce.analysis.linear and lyapforce.gains.envelope
# use them through lyapforce.analysis.closedloop).

#: The Laplace variable of the channels' characteristic polynomials.
_s = sp.Symbol("s")


def _hurwitz_determinants(coeffs: list[sp.Expr]) -> list[sp.Expr]:
    """The leading principal minors ``Δ_1 … Δ_m`` of the Hurwitz matrix of ``a_0 s^m + … + a_m``.

    The Hurwitz matrix has entries ``H_ij = a_(2j - i)`` (1-based; ``a_l = 0`` outside
    ``0 … m``); with ``a_0 > 0`` the polynomial is Hurwitz iff every ``Δ_r > 0``.
    """
    m = len(coeffs) - 1

    def a(i: int) -> sp.Expr:
        return coeffs[i] if 0 <= i <= m else sp.Integer(0)

    H = sp.Matrix(m, m, lambda i, j: a(2 * j - i + 1))
    return [H[:r, :r].det() for r in range(1, m + 1)]


def _positive_or_first(exprs: list[sp.Expr]) -> sp.Expr:
    """``0`` when every expression is known positive, else the first one that is not (a residual)."""
    return next((e for e in exprs if not sp.sympify(e).is_positive), sp.Integer(0))


def _isotropic_channels(S: SimpleNamespace, prove: _Prover, obj: dict[str, Any]) -> dict[str, Any]:
    """The channels of F0 (27) at ``B = beta I``: polynomials, Hurwitz determinants, stiffness limit.

    With ``E_n = diag(n, n, 1)`` (7x3) the normal channel has the descriptor pair
    ``M_n = E_n^T M E_n``, ``G_n = E_n^T G_0 E_n`` (``M ż = G z`` of (26) at ``C = 0``); the
    tangential channel's ``M_t``, ``G_t`` are the isotropic parts ``a`` of ``a I + c n n^T`` of
    the (ẋ, e) blocks of ``M`` and ``G_0``. Proven for every unit n: ``M F0 = G_0``; each
    channel is invariant under F0 (``F0 E_n = E_n M_n^-1 G_n``, ``F0 diag(Π, Π, 0) =
    diag(M_t^-1 G_t ⊗ Π, 0)`` with ``Π = I - n n^T``); each polynomial ``det(s M_c - G_c)`` is
    ``beta det(sI - F0|_c)``; and ``det(s M - G_0) = beta^3 det(sI - F0) = p_n p_t^2``.

    The Routh condition of the normal cubic is its second Hurwitz determinant ``Δ_2 > 0``
    (``Δ_1 > 0`` and ``Δ_3 = a_3 Δ_2``; the coefficients are positive), affine in k, positive
    at ``k = 0`` and decreasing in beta: its root in k at ``beta = lambda_M`` is the stiffness
    limit, finite iff the slope ``dΔ_2/dk`` there is negative. The tangential quadratic is
    Hurwitz for every positive gain.

    Returns
    -------
    dict
        Objects of the derivation: ``"F0_iso"`` (F0 at ``B = beta I``), ``"channel_normal"``,
        ``"channel_tangential"`` (``(M_c, G_c)``), ``"charpoly_normal"``,
        ``"charpoly_tangential"`` (coefficients, highest power of s first, as column
        matrices), ``"hurwitz_normal"``, ``"hurwitz_tangential"`` (``Δ_1 … Δ_m``),
        ``"routh_normal"`` (``Δ_2``, the Routh condition ``Δ_2 > 0``), ``"routh_margin"``
        (``Δ_2 / (Δ_1 a_2)``: the s^1 entry ``Δ_2/Δ_1`` of the Routh array relative to its value
        ``a_2`` without the integral), ``"routh_k_limit"`` (the root in k of ``Δ_2`` at
        ``beta = lambda_M``, N/m) and ``"routh_k_slope"`` (``dΔ_2/dk`` at ``beta = lambda_M``).
    """
    n, beta, k, I3 = S.n, S.beta, S.k, S.I3
    eqs = ("27",)
    iso_B = {S.B[i, j]: (beta if i == j else 0) for i in range(3) for j in range(3)}
    iso_Binv = {S.Binv[i, j]: (1 / beta if i == j else 0) for i in range(3) for j in range(3)}
    F0 = obj["F0"].xreplace(iso_Binv)
    M = obj["M"].xreplace(iso_B)
    G0 = obj["G"].xreplace(dict.fromkeys(S.Cm, 0))
    prove("iso_F0", eqs, "with B = beta I, M F0 = G (C = 0): F0 is the descriptor pair (M, G) of (26)",
          (M * F0 - G0).applyfunc(sp.cancel))

    # normal channel: (n^T xdot, n^T e, s_n)
    E = sp.zeros(7, 3)
    E[0:3, 0], E[3:6, 1], E[6, 2] = n, n, 1
    M_n, G_n = reduce_unit_normal(E.T * M * E, n), reduce_unit_normal(E.T * G0 * E, n)
    A_n = M_n.inv() * G_n
    prove("iso_normal_channel", eqs, "with B = beta I the normal channel is invariant: F0 E_n = E_n M_n^-1 G_n, "
          "E_n = diag(n, n, 1)", F0 * E - E * A_n)

    # tangential channels: (p^T xdot, p^T e) for p ⟂ n
    Pi = I3 - n * n.T
    M_t = sp.Matrix(2, 2, lambda i, j: _iso_plus_nn(M[3 * i:3 * i + 3, 3 * j:3 * j + 3], n)[0])
    G_t = sp.Matrix(2, 2, lambda i, j: _iso_plus_nn(G0[3 * i:3 * i + 3, 3 * j:3 * j + 3], n)[0])
    A_t = M_t.inv() * G_t
    prove("iso_tangential_channel", eqs, "with B = beta I the tangential channels are invariant: "
          "F0 diag(Pi, Pi, 0) = diag(M_t^-1 G_t (x) Pi, 0), Pi = I - n n^T",
          F0 * sp.diag(Pi, Pi, 0) - sp.diag(sp.kronecker_product(A_t, Pi), 0))

    p_n = sp.expand((_s * M_n - G_n).det())
    p_t = sp.expand((_s * M_t - G_t).det())
    prove("iso_channel_polynomials", eqs, "each channel polynomial det(s M_c - G_c) is beta det(sI - F0 restricted "
          "to the channel)", sp.Matrix([p_n - M_n.det() * (_s * sp.eye(3) - A_n).det(),
                                        p_t - M_t.det() * (_s * sp.eye(2) - A_t).det()]).applyfunc(sp.cancel))
    prove("iso_factorises", eqs, "det(s M - G) = beta^3 det(sI - F0) = p_n(s) p_t(s)^2 for every unit n",
          (_s * M - G0).det(method="laplace") - p_n * p_t**2)  # Laplace: the fastest here (M, G are sparse)
    c_n, c_t = sp.Poly(p_n, _s).all_coeffs(), sp.Poly(p_t, _s).all_coeffs()
    if (len(c_n), len(c_t)) != (4, 3):
        raise DerivationError(f"the channel polynomials {p_n}, {p_t} are not a cubic and a quadratic in s")
    prove("iso_coefficients_positive", eqs, "every coefficient of both channel polynomials is positive",
          _positive_or_first(c_n + c_t))

    h_n, h_t = _hurwitz_determinants(c_n), _hurwitz_determinants(c_t)
    prove("iso_tangential_hurwitz", eqs, "the tangential quadratic is Hurwitz for every positive gain: "
          "its Hurwitz determinants are positive", _positive_or_first(h_t))
    routh = sp.expand(h_n[1])
    prove("iso_routh", eqs, "the normal cubic (positive coefficients) is Hurwitz iff Delta_2 > 0: "
          "Delta_1 > 0 and Delta_3 = a_3 Delta_2", sp.Matrix([_positive_or_first(h_n[:1]), h_n[2] - c_n[3] * h_n[1]]))
    margin = h_n[1] / (h_n[0] * c_n[2])  # the s^1 entry Δ2/Δ1 of the Routh array over a_2
    prove("iso_margin", eqs, "the relative Routh margin is 1 without the integral (k_I = 0) and decreases "
          "in beta and in k", sp.Matrix([margin.subs(S.ki, 0) - 1,
                                         _positive_or_first([-sp.factor(sp.diff(margin, beta)),
                                                             -sp.factor(sp.diff(margin, k))])]))
    at_M = {beta: S.lam_M}
    k_limit = _solve_linear(routh.subs(at_M), k, n)  # raises unless Δ2 is affine in k
    slope = sp.expand(sp.diff(routh, k).subs(at_M))
    prove("iso_k_limit", eqs, "Delta_2 is affine in k, positive at k = 0 and decreasing in beta: at beta = "
          "lambda_M it vanishes at k_limit, which bounds the stable k iff dDelta_2/dk < 0",
          sp.Matrix([sp.cancel(routh.subs(at_M).subs(k, k_limit)),
                     _positive_or_first([routh.subs(k, 0), -sp.diff(routh, beta)])]))
    return {
        "F0_iso": F0, "channel_normal": (M_n, G_n), "channel_tangential": (M_t, G_t),
        "charpoly_normal": sp.Matrix(c_n), "charpoly_tangential": sp.Matrix(c_t),
        "hurwitz_normal": sp.Matrix(h_n), "hurwitz_tangential": sp.Matrix(h_t),
        "routh_normal": routh, "routh_margin": margin, "routh_k_limit": k_limit, "routh_k_slope": slope,
    }


# --------------------------------------------------------------------------- public entry points
@functools.lru_cache(maxsize=1)
def derive() -> Derivation:
    """Rebuild the paper's proof, eqs. (12)-(43), from (2), (6)/(8) and (16) alone.

    The steps, in paper order: Christoffel C of a general B(x) with the skew-symmetry (5)
    and the identity (35); the equilibrium (12)-(15) and its uniqueness; the coordinates
    (17)-(24); the closed loop ``M zdot = G z`` giving F (27) with the offsets cancelling;
    P (30), PF (32), Pdot/2 (33), Vdot (31)/(34); (36) through (35) and (24); the bound (38)
    through (37) and (28); V (39)/(40); the conditions (41)-(43) as Schur complements of the
    2x2 blocks of (38) and (40), and the rho window they imply; beyond the paper, the
    channels of F0 at ``B = beta I`` and their Routh condition. Each identity is a
    :class:`Proof`; each numbered equation is compared with :mod:`lyapforce.derivation.paper`.

    Returns
    -------
    Derivation
        Cached: repeated calls return the same object.

    Raises
    ------
    DerivationError
        If a step that must succeed structurally does not (a bug, never bad input).

    Examples
    --------
    >>> from lyapforce.derivation.symbolic import derive
    >>> d = derive()
    >>> d.equation("43").agrees
    False
    """
    return _derive_all()


@functools.lru_cache(maxsize=1)
def _argument_table() -> dict[sp.Symbol, tuple[str, tuple[int, ...]]]:
    """Every symbol a numeric form may contain -> (keyword, index into that keyword's array)."""
    if tuple(SYMBOLS) != SCALAR_ARGUMENTS:
        raise DerivationError(f"SYMBOLS {tuple(SYMBOLS)} and the forms' scalar arguments {SCALAR_ARGUMENTS} differ")
    S = _make_symbols()
    table: dict[sp.Symbol, tuple[str, tuple[int, ...]]] = {s_: (name, ()) for name, s_ in SYMBOLS.items()}
    table[S.s_n] = ("s_n", ())
    table[S.f_dn] = ("f_dn", ())
    arrays = {"B": S.B, "Binv": S.Binv, "n": S.n, "xdot": S.xdot, "e": S.e, "x0": S.x0, "x_d": S.x_d, "w": S.w}
    for name, m in arrays.items():
        shape = ARRAY_ARGUMENTS[name]
        for i in range(m.rows):
            for j in range(m.cols):
                idx = (i, j) if len(shape) == 2 else (i,)
                table.setdefault(m[i, j], (name, idx))  # symmetric: the upper triangle comes first
    # the 6×6 B of the m = 6 derivation (lyapforce.derivation.general names its entries B_i_j)
    for i in range(6):
        for j in range(i, 6):
            table[sp.Symbol(f"B_{i + 1}_{j + 1}", real=True)] = ("B6", (i, j))
    return table
