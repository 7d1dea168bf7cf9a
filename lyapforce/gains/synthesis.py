r"""Gain design as semidefinite programs: :func:`tune` and :func:`repair` (Clarabel, or SCS via cvxpy).

For a **fixed** ρ every block behind the certificate is affine in the gains — the −V̇ bound
matrix Q38 of (38), the (ẋ, e) block of (40) at ``β = γλ_M`` and the s-block of (40) — so
"the certificate holds" is a set of 2×2 linear matrix inequalities: an SDP. ρ is searched
outside the SDP (bisection, grid and golden section), one small SDP per step.

The LMIs are **not typed in**: each entry of ``lyapforce.derivation.symbolic.derive().blocks`` is split
with sympy into ``c₀ + Σ_g c_g · g`` (g the gains; a non-affine entry is refused; see
:func:`lyapforce.derivation.codegen.affine_parts`), and the coefficients, lambdified in ρ, λ_M, Φ, β
(shipped with the derivation's other results), are evaluated per SDP.

No state is kept between solves: each SDP is a value (:class:`_SDP`: the design data, the
LMI coefficients at one ρ, the rate or the repair target) and its solution depends on it
alone. With Clarabel the SDP's conic form (``b − A z`` in zero, nonnegative, second-order and
2×2 PSD-triangle cones) is handed to the solver directly, which skips cvxpy's
canonicalisation (≈ 10× the solve itself for these 5-variable problems); the same SDPs
written in cvxpy (DPP, compiled once, every Parameter set per solve) are the reference path,
used for SCS and checked against the direct path in the tests.

Every LMI carries a relative margin, ``M ⪰ ε · Diag(M)`` with ε =
:data:`~lyapforce.tolerances.SYNTHESIS_LMI_MARGIN` (invariant under diagonal rescaling, so
independent of units), which leaves the numeric certificate room: ``M ⪰ ε Diag(M)`` is
exactly ``λ_min(D^-1/2 M D^-1/2) >= ε`` (D = diag(M)), and the numpy certificate asks the
same scaled eigenvalue to be ``>= CERTIFICATE_EIG_RTOL`` (1e-9 ≪ ε = 1e-3), so a solution
that meets the LMIs to the solver's accuracy passes it whatever the units or the spread of
the entries. The LMIs at γλ_M, γΦ imply those at the nominal bounds (the scaled off-diagonal
entries grow with λ_M and Φ). Whatever the solver returns is then re-checked by
:func:`lyapforce.analysis.conditions.check`; only a passing certificate is reported as certified.

Facts used (each tested in ``tests/test_synthesis.py``): (42) is the only condition that
bounds ρ from below, (41) and (43) only bound it from above; with the margin, (42) with
``k_I = ω (1 + k_F)`` holds iff ``ρ >= ω / (1 − ε)²``.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Any

import numpy as np

from lyapforce.analysis.conditions import (
    CheckResult,
    DecayRate,
    StiffnessLike,
    check,
    linearized_decay_rate,
    stiffness_pair,
)
from lyapforce.errors import (
    CertificateError,
    InfeasibleError,
    SolverError,
    SolverInaccurateWarning,
    SpecError,
)
from lyapforce.spec import MAGNITUDE_MAX, DesignSpec, GainLimits, Gains, PlantBounds, Range
from lyapforce.tolerances import (
    SOLVER_FEAS_TOL,
    SYNTHESIS_ACTIVE_LIMIT_RTOL,
    SYNTHESIS_BISECTION_RTOL,
    SYNTHESIS_DIAGNOSE_MARGIN,
    SYNTHESIS_LMI_MARGIN,
    SYNTHESIS_SOLVER_GAP_TOL,
)

__all__ = [
    "OBJECTIVE",
    "REPAIR_DISTANCE",
    "RATE_BACKOFF",
    "GAIN_NAMES",
    "SolveStats",
    "TuneResult",
    "GainChange",
    "RepairResult",
    "tune",
    "repair",
    "relative_changes",
]

#: Gain names, in the order of the decision vector.
GAIN_NAMES: tuple[str, ...] = ("kp", "kd", "kf", "ki")

#: Fraction of the largest certified force-loop rate given up in stage (ii) of :func:`tune`
#: to buy dissipation margin (at ω* itself the feasible set is a single point).
RATE_BACKOFF = 0.1

#: What :func:`tune` maximises, stated exactly (printed by ``lyapforce tune``).
OBJECTIVE = (
    "Lexicographic. (i) Maximise the certified force-loop rate ω = k_I/(1+k_F) [1/s] subject to "
    "the matrix inequalities of (38) and (40) holding with the design margin "
    f"ε = {SYNTHESIS_LMI_MARGIN:g} (each matrix M ⪰ ε·Diag(M), for β = γλ_M and β = λ_m in "
    "(40)), with λ_M and Φ multiplied by γ = design.robustness_min, and every gain in its "
    "limits (k_I >= limits.ki.min > 0). (ii) Fix ω at "
    f"{100 * (1 - RATE_BACKOFF):g} % of that largest rate ω* (ω* itself when the gain limits, "
    "not the inequalities, cap it) and choose ρ and the gains maximising the scaled dissipation "
    "margin λ_min(D⁻¹ Q₃₈ D⁻¹), D = diag(1, ρ), at the nominal bounds [N·s/m]. (iii) At that ρ, "
    "keeping that margin (to 1e-6), take the smallest k_F (least force-noise gain, best-damped "
    "stiff contact mode)."
)

#: The distance :func:`repair` minimises, stated exactly.
REPAIR_DISTANCE = (
    "norm of the relative changes (kp-kp0)/kp0, (kd-kd0)/kd0, (k'_F-k'_F0)/k'_F0 with "
    "k'_F = 1+k_F (k_F may be 0), (ki-ki0)/ki0; 1-norm by default (few gains change)."
)

_EPS = SYNTHESIS_LMI_MARGIN


def _rho_per_rate(eps: float) -> float:
    """ρ/ω used for a target rate ω: the smallest the (42) margin ε admits, ω/(1 − ε)², plus ε."""
    return (1.0 + eps) / (1.0 - eps) ** 2


#: ρ used for a target rate ω in stage (i), at the design margin ε.
_RHO_PER_RATE = _rho_per_rate(_EPS)


# --------------------------------------------------------------------------- symbolic blocks
@dataclass(frozen=True)
class _AffineBlock:
    """A symmetric 2×2 block ``M = c₀ + Σ_g c_g g`` with coefficients ``c(ρ, λ_M, Φ, β)``."""

    name: str
    coefficients: Callable[..., np.ndarray]  # kwargs -> (5, 2, 2): c0, c_kp, c_kd, c_kf, c_ki


@lru_cache(maxsize=1)
def _affine_blocks() -> dict[str, _AffineBlock]:
    """Every block of the derivation split into its affine parts in the gains.

    The split is made with sympy by :func:`lyapforce.derivation.codegen.affine_parts` (a non-affine
    entry is refused there) and reaches this module as the forms ``"affine <block>"`` of the
    derivation's results (:func:`lyapforce.analysis.closedloop.forms`), so a fresh process does not
    re-run the derivation to tune.
    """
    from lyapforce.analysis.closedloop import forms

    out: dict[str, _AffineBlock] = {}
    for key, form in forms().items():
        if not key.startswith("affine "):
            continue

        def coefficients(_form: Any = form, **kw: Any) -> np.ndarray:
            c = np.asarray(_form(**{a: kw.get(a, 0.0) for a in _form.args}), dtype=float)
            return c.reshape(*c.shape[:-2], 5, 2, 2)

        name = key.removeprefix("affine ")
        out[name] = _AffineBlock(name=name, coefficients=coefficients)
    if not out:
        raise SolverError("the derivation's results hold no affine blocks; regenerate them.")
    return out


# --------------------------------------------------------------------------- SDP data (values)
#: The four margin LMIs ``M ⪰ ε Diag(M)`` and the block each is built from.
_LMIS: tuple[tuple[str, str], ...] = (
    ("Q38", "Q38"),
    ("P40_xe_max", "P40_xe"),
    ("P40_xe_min", "P40_xe"),
    ("P40_s", "P40_s"),
)
#: The kinds of SDP solved: feasibility at a rate ω, largest dissipation margin t at ω,
#: smallest k_F keeping the margin, and the repair distances.
_KINDS = ("feasible", "dissipation", "min_kf", "l1", "l2", "linf")


@dataclass(frozen=True, eq=False)
class _Design:
    """What stays fixed while ρ moves: bounds, γ, the LMI margin ε and the variable scaling.

    The gains are ``g = s ⊙ x`` with x the decision vector and s a per-gain scale, so that x is
    O(1); each LMI is diagonally rescaled (a congruence, which changes neither its sign nor
    ``M ⪰ ε Diag(M)``) to entries of order one. A value: every SDP is built from it alone.
    """

    bounds: PlantBounds
    gamma: float
    eps: float
    scale: np.ndarray  # (4,) s
    lo: np.ndarray  # (4,) limits.lo / s
    hi: np.ndarray  # (4,) limits.hi / s
    ref: np.ndarray  # (4,) reference gains for the row scaling of the LMIs

    @property
    def rho_per_rate(self) -> float:
        """ρ/ω for a target rate ω at this design's margin ε (:func:`_rho_per_rate`)."""
        return _rho_per_rate(self.eps)


def _design(
    bounds: PlantBounds,
    limits: GainLimits,
    gamma: float,
    *,
    eps: float = _EPS,
    center: np.ndarray | None = None,
) -> _Design:
    """The :class:`_Design` of bounds, limits and γ; ``center`` (physical gains) sets the scaling.

    Without ``center`` each gain is scaled by the geometric mean of its limits (k_F by that of
    1 + k_F), so that the decision vector is O(1) wherever the optimum lies.
    """
    lo = np.array([getattr(limits, n).lo for n in GAIN_NAMES])
    hi = np.array([getattr(limits, n).hi for n in GAIN_NAMES])
    if center is None:
        scale = np.sqrt(np.maximum(lo, 1e-6 * hi) * hi)
        scale[2] = math.sqrt((1.0 + lo[2]) * (1.0 + hi[2]))
    else:
        scale = np.array(center, dtype=float)
        scale[2] = 1.0 + scale[2]
    return _Design(
        bounds=bounds, gamma=float(gamma), eps=float(eps), scale=scale,
        lo=lo / scale, hi=hi / scale, ref=np.clip(scale, lo, hi),
    )


@dataclass(frozen=True, eq=False)
class _LMIData:
    """The affine coefficients (in x) of the margin LMIs and of the dissipation block at one ρ.

    ``lmis[i]`` is ``(5, 2, 2)``: ``c₀ + Σ c_i x_i`` is the symmetric matrix that must be ⪰ 0
    (the margin ``− ε Diag`` already subtracted); ``diss`` is ``D⁻¹ Q38 D⁻¹`` at the nominal
    bounds divided by ``diss_scale``, so that its λ_min (the variable t) is O(1).
    """

    rho: float
    lmis: tuple[np.ndarray, ...]
    diss: np.ndarray


def _coefficients(d: _Design, block: str, *, normalise: bool = True, **data: Any) -> np.ndarray:
    """Coefficients of one block in the decision vector x, optionally row-scaled to O(1)."""
    c = _affine_blocks()[block].coefficients(**data)  # (5, 2, 2) in physical gains
    c[1:] *= d.scale[:, None, None]
    if normalise:
        # size of each diagonal entry near the reference gains, without cancellation
        xr = np.abs(d.ref / d.scale)
        diag = np.abs(np.diagonal(c[0])) + xr @ np.abs(np.diagonal(c[1:], axis1=1, axis2=2))
        S = 1.0 / np.sqrt(np.where(diag > 0, diag, 1.0))
        c = c * np.outer(S, S)[None]
    return 0.5 * (c + np.swapaxes(c, 1, 2))


def _lmi_data(d: _Design, rho: float, diss_scale: float = 1.0) -> _LMIData:
    """The LMIs of (38) and (40) at ρ, λ_M and Φ multiplied by γ (a pure function of its inputs)."""
    b = d.bounds
    lM, phi = d.gamma * b.lambda_max, d.gamma * b.phi
    lm = b.lambda_min if b.lambda_min is not None else b.lambda_max
    data = {
        "Q38": dict(rho=rho, lambda_max=lM, phi=phi),
        "P40_xe_max": dict(rho=rho, beta=lM),
        "P40_xe_min": dict(rho=rho, beta=lm),
        "P40_s": dict(rho=rho),
    }
    eye = np.eye(2)[None]
    lmis = []
    for key, block in _LMIS:
        c = _coefficients(d, block, **data[key])
        lmis.append(c - d.eps * c * eye)  # M − ε Diag(M), coefficient by coefficient
    diss = _coefficients(d, "Q38_scaled", normalise=False, rho=rho, lambda_max=b.lambda_max, phi=b.phi)
    return _LMIData(rho=float(rho), lmis=tuple(lmis), diss=diss / diss_scale)


def _diss_scale(d: _Design, rho: float) -> float:
    """Size of the dissipation block near the reference gains, to normalise its λ_min t."""
    q = _affine_blocks()["Q38_scaled"].coefficients(rho=rho, lambda_max=d.bounds.lambda_max, phi=d.bounds.phi)
    ref = q[0] + np.tensordot(d.ref, q[1:], axes=1)
    return float(max(np.abs(np.diag(ref)).max(), 1e-12))


@dataclass(frozen=True, eq=False)
class _SDP:
    """One SDP, complete: solving it depends on nothing else (no state kept between solves).

    ``kind`` is one of :data:`_KINDS`. Constraints: the LMIs of ``data``, ``lo <= x <= hi``;
    for feasible/dissipation/min_kf the rate ``k_I = ω (1 + k_F)``; for dissipation and
    min_kf ``diss(x) ⪰ t I``; for min_kf ``t >= t_min``. Repair kinds minimise the norm of
    ``rel = a ⊙ x + b`` (the relative changes).
    """

    kind: str
    design: _Design
    data: _LMIData
    omega: float = 0.0
    t_min: float = 0.0
    rel: tuple[np.ndarray, np.ndarray] | None = None


@dataclass(frozen=True, eq=False)
class _Solution:
    """A solve's outcome: cvxpy-style status, the gains x (scaled), t, the objective value."""

    status: str
    x: np.ndarray | None = None
    t: float | None = None
    value: float | None = None
    solve_time: float = 0.0

    def gains(self, d: _Design) -> np.ndarray:
        """Physical gains ``s ⊙ x``."""
        assert self.x is not None
        return np.asarray(self.x, dtype=float) * d.scale


# --------------------------------------------------------------------------- solving: Clarabel
#: Clarabel's statuses as cvxpy names them (cvxpy's clarabel_conif.STATUS_MAP).
_CLARABEL_STATUS = {
    "Solved": "optimal",
    "PrimalInfeasible": "infeasible",
    "DualInfeasible": "unbounded",
    "AlmostSolved": "optimal_inaccurate",
    "AlmostPrimalInfeasible": "infeasible_inaccurate",
    "AlmostDualInfeasible": "unbounded_inaccurate",
    "MaxIterations": "user_limit",
    "MaxTime": "user_limit",
}
_SQRT2 = math.sqrt(2.0)


def _svec(c: np.ndarray) -> np.ndarray:
    """Clarabel's PSD-triangle vector of 2×2 matrices ``(..., 2, 2)``: (m₀₀, √2 m₀₁, m₁₁)."""
    return np.stack([c[..., 0, 0], _SQRT2 * c[..., 0, 1], c[..., 1, 1]], axis=-1)


def _conic_form(sdp: _SDP) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[tuple[str, int]]]:
    """``min qᵀz  s.t.  b − A z ∈ K`` for Clarabel: (q, A dense, b, cones as (kind, size)).

    z = (x, extra): extra is t (dissipation, min_kf), the bound u on the norm (l2, linf) or
    one bound per component (l1). Cones in order: zero, nonnegative, second-order, PSD.
    """
    d, kind = sdp.design, sdp.kind
    n_extra = {"feasible": 0, "dissipation": 1, "min_kf": 1, "l1": 4, "l2": 1, "linf": 1}[kind]
    n = 4 + n_extra
    rows_A: list[np.ndarray] = []
    rows_b: list[np.ndarray] = []
    cones: list[tuple[str, int]] = []

    def add(A: np.ndarray, b: np.ndarray, cone: str) -> None:
        A = np.atleast_2d(A)
        rows_A.append(A)
        rows_b.append(np.atleast_1d(b))
        cones.append((cone, A.shape[0]))

    eye4 = np.zeros((4, n))
    eye4[:, :4] = np.eye(4)
    q = np.zeros(n)
    if kind in ("feasible", "dissipation", "min_kf"):
        # k_I = ω (1 + k_F):  s_I x_I − ω s_F x_F = ω
        row = np.zeros(n)
        row[3], row[2] = d.scale[3], -sdp.omega * d.scale[2]
        add(row, np.array([sdp.omega]), "zero")
    nonneg_A = [-eye4, eye4]  # x − lo >= 0, hi − x >= 0
    nonneg_b = [-d.lo, d.hi]
    if kind == "dissipation":
        q[4] = -1.0
    elif kind == "min_kf":
        q[2] = 1.0
        row = np.zeros((1, n))
        row[0, 4] = -1.0  # t − t_min >= 0
        nonneg_A.append(row)
        nonneg_b.append(np.array([-sdp.t_min]))
    elif kind in ("l1", "l2", "linf"):
        assert sdp.rel is not None
        a, bb = sdp.rel
        ax = eye4 * a[:, None]  # rows: a_i e_i
        if kind == "l2":
            q[4] = 1.0
            A = np.zeros((5, n))
            A[0, 4] = -1.0
            A[1:] = -ax
            soc = (A, np.concatenate([[0.0], bb]))
        else:
            u = np.zeros((4, n))
            if kind == "l1":
                u[:, 4:] = -np.eye(4)
                q[4:] = 1.0
            else:
                u[:, 4] = -1.0
                q[4] = 1.0
            nonneg_A += [u + ax, u - ax]  # u − rel >= 0, u + rel >= 0
            nonneg_b += [-bb, bb]
    add(np.vstack(nonneg_A), np.concatenate(nonneg_b), "nonneg")
    if kind == "l2":
        add(*soc, "soc")

    def add_psd(c: np.ndarray, t_col: bool) -> None:
        sv = _svec(c)  # (5, 3)
        A = np.zeros((3, n))
        A[:, :4] = -sv[1:].T
        if t_col:
            A[:, 4] = _svec(np.eye(2))  # − (− t I)
        add(A, sv[0], "psd")

    for c in sdp.data.lmis:
        add_psd(c, False)
    if kind in ("dissipation", "min_kf"):
        add_psd(sdp.data.diss, True)
    return q, np.vstack(rows_A), np.concatenate(rows_b), cones


def _solve_clarabel(sdp: _SDP, options: dict[str, Any]) -> _Solution:
    """Hand the small SDP to Clarabel directly (no cvxpy canonicalisation; same settings)."""
    import clarabel
    from scipy import sparse

    q, A, b, cones = _conic_form(sdp)
    make = {
        "zero": clarabel.ZeroConeT,
        "nonneg": clarabel.NonnegativeConeT,
        "soc": clarabel.SecondOrderConeT,
        "psd": lambda k: clarabel.PSDTriangleConeT(2),
    }
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    for key, value in options.items():
        setattr(settings, key, value)
    (m, n), cols = A.shape, np.arange(A.shape[1] + 1)
    # dense CSC (explicit zeros are fine for Clarabel; built without scipy's dense scan)
    A_csc = sparse.csc_matrix((A.ravel(order="F"), np.tile(np.arange(m), n), cols * m), shape=(m, n))
    P = sparse.csc_matrix((np.zeros(0), np.zeros(0, dtype=np.int64), np.zeros(n + 1, dtype=np.int64)), shape=(n, n))
    solver = clarabel.DefaultSolver(P, q, A_csc, b, [make[k](size) for k, size in cones], settings)
    sol = solver.solve()
    status = _CLARABEL_STATUS.get(str(sol.status).split(".")[-1], "solver_error")
    out = _Solution(status=status, solve_time=float(sol.solve_time))
    if status in _SOLVED:
        z = np.asarray(sol.x, dtype=float)
        t = float(z[4]) if sdp.kind in ("dissipation", "min_kf") else None
        # the objective as stated: t for "maximise t", qᵀz for the minimisations
        value = float(z[4]) if sdp.kind == "dissipation" else float(q @ z)
        out = replace(out, x=z[:4], t=t, value=value)
    return out


# --------------------------------------------------------------------------- solving: cvxpy
class _CvxpyProblems:
    """The same SDPs written in cvxpy (the reference path, and the SCS path), compiled once.

    Every Parameter is set from the :class:`_SDP` before each solve, so that a solve depends on
    its SDP alone, never on what was solved before; solves are never warm-started (cvxpy's
    Clarabel warm start would reuse the previous solver object and its settings).
    """

    def __init__(self) -> None:
        import cvxpy as cp

        self.x = cp.Variable(4, name="x")
        self.t = cp.Variable(name="t")
        self.lo = cp.Parameter(4, name="lo")
        self.hi = cp.Parameter(4, name="hi")
        self.rate = cp.Parameter(4, name="rate_row")  # rate_row · x == omega
        self.w = cp.Parameter(name="omega")
        self.t_min = cp.Parameter(name="t_min")
        self.a = cp.Parameter(4, name="rel_a")
        self.b = cp.Parameter(4, name="rel_b")
        self.par: list[list[Any]] = []
        exprs = []
        for i in range(len(_LMIS) + 1):
            ps = [cp.Parameter((2, 2), name=f"lmi{i}_c{j}") for j in range(5)]
            self.par.append(ps)
            M = ps[0] + sum(ps[j + 1] * self.x[j] for j in range(4))
            exprs.append((M + M.T) / 2)
        base = [e >> 0 for e in exprs[:-1]] + [self.x >= self.lo, self.x <= self.hi]
        rate = [self.rate @ self.x == self.w]
        diss = [exprs[-1] - self.t * np.eye(2) >> 0]
        rel = cp.multiply(self.a, self.x) + self.b
        self.problems = {
            "feasible": cp.Problem(cp.Minimize(0), base + rate),
            "dissipation": cp.Problem(cp.Maximize(self.t), base + rate + diss),
            "min_kf": cp.Problem(cp.Minimize(self.x[2]), base + rate + diss + [self.t >= self.t_min]),
            "l1": cp.Problem(cp.Minimize(cp.norm1(rel)), base),
            "l2": cp.Problem(cp.Minimize(cp.norm2(rel)), base),
            "linf": cp.Problem(cp.Minimize(cp.norm_inf(rel)), base),
        }
        for p in self.problems.values():
            assert p.is_dpp(), "synthesis problems must be DPP"

    def solve(self, sdp: _SDP, solver: str, options: dict[str, Any]) -> _Solution:
        import cvxpy as cp

        d = sdp.design
        self.lo.value, self.hi.value = d.lo, d.hi
        self.rate.value = np.array([0.0, 0.0, -sdp.omega * d.scale[2], d.scale[3]])
        self.w.value = float(sdp.omega)
        self.t_min.value = float(sdp.t_min)
        a, b = sdp.rel if sdp.rel is not None else (np.zeros(4), np.zeros(4))
        self.a.value, self.b.value = a, b
        for ps, c in zip(self.par, (*sdp.data.lmis, sdp.data.diss), strict=True):
            for p, v in zip(ps, c, strict=True):
                p.value = v
        prob = self.problems[sdp.kind]
        try:
            with warnings.catch_warnings():
                # cvxpy's own "may be inaccurate" warning: statuses are counted by the caller,
                # and SolverInaccurateWarning is issued when an inaccurate solve is behind a result.
                warnings.filterwarnings("ignore", message="Solution may be inaccurate", category=UserWarning)
                prob.solve(solver=solver, warm_start=False, **options)
        except cp.error.SolverError:
            return _Solution(status="solver_error")
        st = prob.solver_stats
        out = _Solution(status=str(prob.status), solve_time=float(st.solve_time or 0.0) if st else 0.0)
        if out.status in _SOLVED and self.x.value is not None:
            t = float(self.t.value) if sdp.kind in ("dissipation", "min_kf") else None
            out = replace(out, x=np.array(self.x.value, dtype=float), t=t, value=float(prob.value))
        return out


@lru_cache(maxsize=1)
def _cvxpy_problems() -> _CvxpyProblems:
    """The compiled cvxpy problems (structure only: every value is set per solve)."""
    return _CvxpyProblems()


#: How the SDPs are solved: ``"direct"`` hands Clarabel the conic data itself; ``"cvxpy"``
#: goes through cvxpy (the reference; the only path for SCS).
_BACKENDS = ("direct", "cvxpy")


def _backend_for(solver: str, backend: str | None = None) -> str:
    """The backend for ``solver``: direct for Clarabel unless ``backend`` says otherwise."""
    if backend is None:
        return "direct" if solver == "CLARABEL" else "cvxpy"
    if backend not in _BACKENDS or (backend == "direct" and solver != "CLARABEL"):
        raise SpecError("backend", f"{backend!r} cannot run {solver}; use one of {_BACKENDS}.")
    return backend


# --------------------------------------------------------------------------- solving
@dataclass
class _Counter:
    solver: str
    options: dict[str, Any]
    #: one of _BACKENDS
    backend: str = "direct"
    solves: int = 0
    inaccurate: int = 0
    failures: int = 0
    solver_time: float = 0.0
    last_status: str = ""
    #: how many solves returned each status
    status_counts: dict[str, int] = field(default_factory=dict)
    #: solves whose outcome was used (a bisection step, a sweep point, the final solve) and
    #: that returned an ``*_inaccurate`` status
    used_inaccurate: int = 0
    #: status of the last solve passed through :func:`_ok`
    last_used_status: str = ""
    #: bisection / sweep steps that ended with a status other than solved or infeasible
    unresolved: dict[str, int] = field(default_factory=dict)
    #: things the caller must be told (e.g. a stage that failed and was skipped)
    notes: list[str] = field(default_factory=list)

    @property
    def inaccurate_result(self) -> bool:
        """Some solve whose outcome was used was inaccurate or unresolved."""
        return self.used_inaccurate > 0 or bool(self.unresolved)

    def all_notes(self) -> tuple[str, ...]:
        out = list(self.notes)
        if self.used_inaccurate:
            out.append(f"{self.used_inaccurate} solve(s) whose outcome was used returned an *_inaccurate status")
        if self.unresolved:
            what = ", ".join(f"{k} x{v}" for k, v in sorted(self.unresolved.items()))
            out.append(
                f"bisection/sweep steps that ended with neither a solution nor a proof of infeasibility "
                f"({what}) were treated as 'no certified design there' (conservative: the result is "
                "re-certified, but may not be the optimum)"
            )
        return tuple(out)



def _solver_options(solver: str, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """Stated tolerances: feasibility SOLVER_FEAS_TOL, gap SYNTHESIS_SOLVER_GAP_TOL; ``extra`` wins."""
    if solver == "CLARABEL":
        opts: dict[str, Any] = dict(
            tol_feas=SOLVER_FEAS_TOL, tol_gap_abs=SYNTHESIS_SOLVER_GAP_TOL, tol_gap_rel=SYNTHESIS_SOLVER_GAP_TOL
        )
    else:  # SCS: one accuracy for residuals and gap
        opts = dict(eps_abs=SOLVER_FEAS_TOL, eps_rel=SOLVER_FEAS_TOL, max_iters=200_000)
    opts.update(extra or {})
    return opts



def _solve(sdp: _SDP, cnt: _Counter) -> _Solution:
    """Solve one SDP on ``cnt``'s backend and count its status ('solver_error' when it raised)."""
    if cnt.backend == "direct":
        sol = _solve_clarabel(sdp, cnt.options)
    else:
        sol = _cvxpy_problems().solve(sdp, cnt.solver, cnt.options)
    status = sol.status
    cnt.status_counts[status] = cnt.status_counts.get(status, 0) + 1
    cnt.last_status = status
    if status == "solver_error":
        cnt.failures += 1
        return sol
    cnt.solves += 1
    cnt.solver_time += sol.solve_time
    if status.endswith("inaccurate"):
        cnt.inaccurate += 1
    if status in ("unbounded", "unbounded_inaccurate"):
        raise SolverError(f"{cnt.solver} reports the design problem unbounded ({status}); this is a bug.")
    return sol


_SOLVED = ("optimal", "optimal_inaccurate")
_INFEASIBLE = ("infeasible", "infeasible_inaccurate")


def _ok(status: str, cnt: _Counter, what: str, *, strict: bool = True) -> bool:
    """Whether the solve found a point (True) or proved infeasibility (False).

    Any other status (``user_limit``: iteration or time limit; ``solver_error``; anything
    unknown) is neither an answer nor a proof. With ``strict`` (a solve that decides the
    outcome: the first feasibility test, the final solve) it raises :class:`SolverError`
    naming the status, instead of being read as "infeasible". Without (one step of a
    bisection or sweep) it counts as "no certified design found there" — conservative, the
    returned gains are re-certified anyway — and is counted in ``cnt.unresolved``. An
    ``*_inaccurate`` status is used and counted in ``cnt.used_inaccurate``. Either count makes
    the result ``inaccurate`` (with a :class:`SolverInaccurateWarning`).
    """
    cnt.last_used_status = status
    if status in _SOLVED or status in _INFEASIBLE:
        if status.endswith("inaccurate"):
            cnt.used_inaccurate += 1
        return status in _SOLVED
    if not strict:
        cnt.unresolved[status] = cnt.unresolved.get(status, 0) + 1
        return False
    raise SolverError(
        f"{cnt.solver} stopped with status {status!r} while {what}: that is neither a solution "
        "nor a proof of infeasibility. Allow more iterations or looser tolerances "
        "(solver_options), or try the other solver."
    )


def _inaccurate_hint(cnt: _Counter) -> str:
    """A sentence for error messages when inaccurate solves were behind the answer."""
    if not cnt.used_inaccurate:
        return ""
    return (
        f" ({cnt.used_inaccurate} of the {cnt.solves} solves behind it returned an *_inaccurate "
        "status: tighten the solver tolerances or allow more iterations.)"
    )


def _infeasible_or_raise(cnt: _Counter, diagnose: Callable[[], InfeasibleError]) -> SolverError:
    """The InfeasibleError of ``diagnose`` only when the decisive solve *proved* infeasibility."""
    if cnt.unresolved:
        what = ", ".join(f"{k} x{v}" for k, v in sorted(cnt.unresolved.items()))
        return SolverError(
            f"{cnt.solver} found no design, but some solves ended with neither a solution nor a "
            f"proof of infeasibility ({what}), so no limit is blamed. Allow more iterations or "
            "looser tolerances (solver_options), or try the other solver."
        )
    if cnt.last_used_status != "infeasible":
        return SolverError(
            f"{cnt.solver} returned {cnt.last_used_status!r} for the least demanding design the limits "
            "allow: infeasibility is not proved to the requested accuracy, so no limit is blamed. "
            "Tighten the solver tolerances (solver_options) or try the other solver."
        )
    return diagnose()


def _feasible_rate(
    d: _Design, cnt: _Counter, omega: float, rho: float | None = None, *, strict: bool = False
) -> tuple[bool, _SDP, _Solution]:
    """Is there a certified design with force-loop rate ω (at ρ, or the best ρ for ω)?"""
    sdp = _SDP("feasible", d, _lmi_data(d, d.rho_per_rate * omega if rho is None else rho), omega=omega)
    sol = _solve(sdp, cnt)
    what = f"testing the force-loop rate ω = {omega:.6g} 1/s"
    return _ok(sol.status, cnt, what, strict=strict), sdp, sol


def _log_bisect(ok: Callable[[float], bool], good: float, bad: float, rtol: float) -> float:
    """Largest value (to ``rtol``, geometric) with ``ok`` true between ``good`` (true) and ``bad``."""
    while abs(math.log(bad / good)) > math.log1p(rtol):
        mid = math.sqrt(good * bad)
        if ok(mid):
            good = mid
        else:
            bad = mid
    return good


def _largest_ok(ok: Callable[[float], bool], good: float, top: float, rtol: float) -> float:
    """The upper end of the ρ range where ``ok`` holds, ``ok(good)`` being true (the ρ bracket).

    ``top`` is doubled until ``ok`` fails, then the edge is bisected in log scale to ``rtol``.
    Used wherever a ρ range is searched: (41) and (43) cap ρ, so the range is bounded.
    """
    for _ in range(80):
        if not ok(top):
            break
        good, top = top, 2.0 * top
    else:
        raise SolverError("the feasible ρ range appears unbounded; this is a bug.")
    return _log_bisect(ok, good, top, rtol)


def _rate_range(limits: GainLimits) -> tuple[float, float]:
    """Smallest and largest ω = k_I/(1 + k_F) the limits allow, 1/s."""
    return limits.ki.lo / (1.0 + limits.kf.hi), limits.ki.hi / (1.0 + limits.kf.lo)


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class SolveStats:
    """Solver bookkeeping of a design.

    Attributes
    ----------
    solver : str
        ``"CLARABEL"`` or ``"SCS"``.
    status : str
        Status of the solve that produced the returned gains, in cvxpy's names (``"optimal"``,
        ``"infeasible"``, ``"user_limit"``, ...; Clarabel's own statuses mapped as cvxpy maps them).
    solves : int
        Number of SDPs solved (bisections and sweeps included).
    inaccurate : int
        Of those, how many returned an ``*_inaccurate`` status.
    failures : int
        Solves where the solver raised (status ``solver_error``; reported as SolverError).
    solver_time : float
        Sum of the solvers' own times, s.
    wall_time : float
        Wall time of the whole call, s.
    status_counts : dict of str to int
        How many solves returned each cvxpy status (``"solver_error"`` when the solver raised).
    notes : tuple of str
        What the caller must know about how the result was reached (e.g. a design stage that
        failed and was skipped; it was also issued as a warning).
    """

    solver: str
    status: str
    solves: int
    inaccurate: int
    failures: int
    solver_time: float
    wall_time: float
    status_counts: dict[str, int] = field(default_factory=dict)
    notes: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False)
class TuneResult:
    """Designed gains, their certificate and how they were found (see :data:`OBJECTIVE`).

    Attributes
    ----------
    certified : bool
        Always True for a returned result (otherwise :func:`tune` raises); kept for symmetry
        with :class:`RepairResult`.
    gains : Gains
        The designed gains.
    rho : float
        The ρ of the design's certificate, 1/s.
    objective : str
        :data:`OBJECTIVE`.
    force_rate : float
        ω = k_I/(1 + k_F) of the gains, 1/s: in stiff contact the slow normal pole is ≈ −ω.
    force_rate_max : float
        ω*, the largest certified rate found in stage (i), 1/s.
    robustness_required : float
        γ = design.robustness_min used in the LMIs.
    check : CheckResult
        :func:`lyapforce.analysis.conditions.check` of the gains at ``rho`` and the nominal bounds.
    robust_check : CheckResult
        The same with λ_M and Φ multiplied by ``robustness_required``.
    decay_rate : DecayRate
        Worst-case (sampled) decay rate of the linearised loop over [λ_m, λ_M] × [k_min, k_max].
    active_limits : tuple of str
        Limits the design sits on, e.g. ``("limits.kp.max",)``.
    stats : SolveStats
        Solver, statuses, counts and times.
    inaccurate : bool
        Some solve behind the result was ``*_inaccurate`` (a SolverInaccurateWarning was issued;
        the certificate was re-checked in numpy regardless).
    bounds : PlantBounds
        The bounds designed for.
    limits : GainLimits
        The limits designed within.
    stiffness : (float, float)
        ``[k_min, k_max]``, N/m.
    """

    certified: bool
    gains: Gains
    rho: float
    objective: str
    force_rate: float
    force_rate_max: float
    robustness_required: float
    check: CheckResult
    robust_check: CheckResult
    decay_rate: DecayRate
    active_limits: tuple[str, ...]
    stats: SolveStats
    inaccurate: bool
    bounds: PlantBounds
    limits: GainLimits
    stiffness: tuple[float, float]

    @property
    def margins(self) -> Any:
        """The :class:`~lyapforce.analysis.conditions.Margins` of the design at nominal bounds."""
        return self.check.margins

    @property
    def status(self) -> str:
        """cvxpy status of the solve that produced the gains."""
        return self.stats.status

    @property
    def solver(self) -> str:
        """The solver used."""
        return self.stats.solver


@dataclass(frozen=True)
class GainChange:
    """One gain's change in a repair.

    Attributes
    ----------
    name : str
        ``"kp"``, ``"kd"``, ``"kf"`` or ``"ki"``.
    before, after : float
        The value before and after.
    relative_change : float
        ``(after − before)/before``; for k_F that of ``k'_F = 1 + k_F``.
    changed : bool
        ``after != before``. (A gain the solver moved by less than SYNTHESIS_ACTIVE_LIMIT_RTOL
        is returned with its given value when that value lies within its limits, so it is
        unchanged; one moved into its limits from just outside is changed, however little.)
    """

    name: str
    before: float
    after: float
    relative_change: float
    changed: bool


@dataclass(frozen=True, eq=False)
class RepairResult:
    """The nearest certified gains to a given set (see :data:`REPAIR_DISTANCE`).

    Attributes
    ----------
    certified : bool
        The repaired gains pass the certificate (always True for a returned result).
    original : Gains
        The gains given.
    gains : Gains
        The repaired gains (the originals when they were already certified).
    rho : float
        ρ of the repaired gains' certificate, 1/s.
    distance : float
        Norm of the relative changes (``norm``), recomputed in numpy from the two gain sets.
    norm : str
        ``"l1"``, ``"l2"`` or ``"linf"``.
    changes : tuple of GainChange
        Per gain.
    check : CheckResult
        Check of the repaired gains at ``rho``, nominal bounds.
    original_check : CheckResult
        Check of the original gains.
    robustness_required : float
        γ the repair certified for (λ_M, Φ scaled by it).
    stats : SolveStats
        Solver bookkeeping.
    inaccurate : bool
        Some solve behind the result was ``*_inaccurate``.
    note : str
        E.g. "already certified".
    """

    certified: bool
    original: Gains
    gains: Gains
    rho: float
    distance: float
    norm: str
    changes: tuple[GainChange, ...]
    check: CheckResult
    original_check: CheckResult
    robustness_required: float
    stats: SolveStats
    inaccurate: bool
    note: str = ""

    @property
    def margins(self) -> Any:
        """The :class:`~lyapforce.analysis.conditions.Margins` of the repaired gains."""
        return self.check.margins


# --------------------------------------------------------------------------- helpers
def _validate(bounds: Any, limits: Any, design: Any, solver: str) -> tuple[PlantBounds, GainLimits, DesignSpec, str]:
    if not isinstance(bounds, PlantBounds):
        raise SpecError("bounds", f"expected a PlantBounds, got {type(bounds).__name__}.")
    if not isinstance(limits, GainLimits):
        raise SpecError("limits", f"expected a GainLimits, got {type(limits).__name__}.")
    if design is None:
        design = DesignSpec()
    if not isinstance(design, DesignSpec):
        raise SpecError("design", f"expected a DesignSpec, got {type(design).__name__}.")
    s = str(solver).upper()
    if s not in ("CLARABEL", "SCS"):
        raise SpecError("solver", f"unknown solver {solver!r}; use CLARABEL or SCS.")
    for n in ("kp", "kd", "ki"):
        if getattr(limits, n).lo <= 0:
            raise SpecError(
                f"limits.{n}.min",
                f"must be > 0 for a design (got {getattr(limits, n).lo!r}); "
                + ("the integral action is what removes the force error." if n == "ki" else "the gain must stay positive."),
            )
    return bounds, limits, design, s


def _scaled(bounds: PlantBounds, gamma: float) -> PlantBounds:
    return replace(
        bounds,
        lambda_max=gamma * bounds.lambda_max,
        phi=gamma * bounds.phi,
        source=f"{bounds.source} x {gamma:g}",
    )


def _limits_at(v: float, r: Range, name: str) -> tuple[str, ...]:
    """Which ends of its limits a gain sits on: ``"min"``, ``"max"`` (the one snap rule).

    "On" means within SYNTHESIS_ACTIVE_LIMIT_RTOL of the end, relative to the end's size (k_F
    measured as k'_F = 1 + k_F, since k_F may be 0).
    """
    off = 1.0 if name == "kf" else 0.0
    out = []
    if abs(v - r.lo) <= SYNTHESIS_ACTIVE_LIMIT_RTOL * (r.lo + off):
        out.append("min")
    if abs(v - r.hi) <= SYNTHESIS_ACTIVE_LIMIT_RTOL * (r.hi + off):
        out.append("max")
    return tuple(out)


def _gains_from(v: np.ndarray, limits: GainLimits) -> Gains:
    """Clip to the limits and snap values on a limit (:func:`_limits_at`) onto it.

    The solver's interior point stops a hair inside a bound; snapping is harmless under the
    ε margin of the LMIs, and the numpy certificate is checked afterwards anyway.
    """
    vals = []
    for x, n in zip(v, GAIN_NAMES, strict=True):
        r: Range = getattr(limits, n)
        x = min(max(float(x), r.lo), r.hi)
        at = _limits_at(x, r, n)
        vals.append(r.lo if "min" in at else r.hi if "max" in at else x)
    return Gains(*vals)


def _active(g: Gains, limits: GainLimits) -> tuple[str, ...]:
    """The limits the gains sit on, e.g. ``("limits.kp.max",)``."""
    return tuple(f"limits.{n}.{side}" for n in GAIN_NAMES for side in _limits_at(getattr(g, n), getattr(limits, n), n))


def _stats(cnt: _Counter, t0: float) -> SolveStats:
    return SolveStats(
        solver=cnt.solver,
        status=cnt.last_status,
        solves=cnt.solves,
        inaccurate=cnt.inaccurate,
        failures=cnt.failures,
        solver_time=cnt.solver_time,
        wall_time=time.perf_counter() - t0,
        status_counts=dict(sorted(cnt.status_counts.items())),
        notes=cnt.all_notes(),
    )


def _relaxations(limits: GainLimits, gamma: float) -> list[tuple[str, Callable[[float], tuple[GainLimits, float]], float]]:
    """(field, f(factor) -> (limits, γ), current value) for every limit that could block."""

    def lim(name: str, lo: float | None = None, hi: float | None = None) -> GainLimits:
        r: Range = getattr(limits, name)
        new = Range(r.lo if lo is None else lo, r.hi if hi is None else hi, f"limits.{name}")
        return replace(limits, **{name: new})

    kf_hi = limits.kf.hi
    out: list[tuple[str, Callable[[float], tuple[GainLimits, float]], float]] = [
        ("limits.kp.max", lambda f: (lim("kp", hi=limits.kp.hi * f), gamma), limits.kp.hi),
        ("limits.kd.max", lambda f: (lim("kd", hi=limits.kd.hi * f), gamma), limits.kd.hi),
        ("limits.kd.min", lambda f: (lim("kd", lo=limits.kd.lo / f), gamma), limits.kd.lo),
        ("limits.ki.min", lambda f: (lim("ki", lo=limits.ki.lo / f), gamma), limits.ki.lo),
        ("limits.kf.max", lambda f: (lim("kf", hi=(1 + kf_hi) * f - 1), gamma), kf_hi),
    ]
    if gamma > 1.0:
        out.append(("design.robustness_min", lambda f: (limits, max(1.0, gamma / f)), gamma))
    return out


def _diagnose(cnt: _Counter, bounds: PlantBounds, limits: GainLimits, gamma: float, rho: float | None) -> InfeasibleError:
    """Find what blocks the design and what to relax; return the InfeasibleError to raise.

    Tried in turn: (1) the design margin — is the problem feasible with the much smaller
    margin SYNTHESIS_DIAGNOSE_MARGIN, with gains that pass the numpy certificate? Then the
    limits do admit certified gains, only not with the room ε the design demands; (2) a fixed
    ``design.rho`` — is it feasible with ρ free, and for which ρ? (3) each limit (and γ)
    relaxed alone, up to x1000, bisected to the smallest relaxation that works.
    """

    def least_demanding(lim: GainLimits, gam: float, r: float | None, eps: float = _EPS) -> tuple[bool, _SDP, _Solution]:
        # at a fixed ρ the least demanding rate is the smallest one (42) has to allow
        return _feasible_rate(_design(bounds, lim, gam, eps=eps), cnt, _rate_range(lim)[0], r)

    def feasible(lim: GainLimits, gam: float, r: float | None = rho) -> bool:
        return least_demanding(lim, gam, r)[0]

    fixes: list[str] = []
    blocking: list[str] = []
    head = ""
    # (1) the design margin ε
    ok_small, sdp, sol = least_demanding(limits, gamma, rho, SYNTHESIS_DIAGNOSE_MARGIN)
    if ok_small:
        g = _gains_from(sol.gains(sdp.design), limits)
        r_small = sdp.data.rho
        nominal = check(g, bounds, rho=r_small)
        robust = check(g, _scaled(bounds, gamma), rho=r_small)
        if nominal.certified and robust.certified:
            head = (
                f"the limits admit gains that pass the certificate — e.g. {g} at ρ = {r_small:.6g} 1/s "
                f"(lyapforce check certifies them) — but only with less room than the design margin "
                f"ε = {_EPS:g} (tune and repair require every matrix inequality of (38), (40) as "
                "M ⪰ ε·Diag(M), so that the numeric certificate passes robustly)."
            )
            blocking.append("design margin ε")
    # (2) a fixed design.rho
    if rho is not None and feasible(limits, gamma, None):
        lo, _ = _rate_range(limits)
        r_min = _RHO_PER_RATE * lo

        def ok_r(r: float) -> bool:
            return feasible(limits, gamma, r)

        r_max = _largest_ok(ok_r, r_min, 2.0 * r_min, 1e-3) if ok_r(r_min) else r_min
        fixes.append(
            f"set design.rho within [{r_min:.4g}, {r_max:.4g}] 1/s (now {rho:g}), or remove it and "
            "let tune choose ρ"
        )
        blocking.append("design.rho")
        if not head:
            head = (
                f"no gains within the limits are certified at the fixed design.rho = {rho:g} 1/s: "
                f"with these limits certified gains exist only for ρ in [{r_min:.4g}, {r_max:.4g}] 1/s "
                + ("((41) and (43) cap ρ)." if rho > r_max else "((42) needs ρ >= k_I/(1+k_F)).")
            )
    # (3) each limit alone
    for name, relax, current in _relaxations(limits, gamma):
        for top in (10.0, 1000.0):
            try:
                ok_top = feasible(*relax(top))
            except SpecError:
                ok_top = False
            if ok_top:
                f = _log_bisect(lambda f, _r=relax: not feasible(*_r(f)), 1.0, top, 1e-2)
                f = f * 1.01
                new_lim, new_gam = relax(f)
                if name == "design.robustness_min":
                    value = new_gam
                    fixes.append(f"lower {name} to {value:.4g} (now {current:.4g})")
                else:
                    gname, side = name.split(".")[1:]
                    value = getattr(getattr(new_lim, gname), "hi" if side == "max" else "lo")
                    verb = "raise" if side == "max" else "lower"
                    fixes.append(f"{verb} {name} to {value:.4g} (now {current:.4g})")
                blocking.append(name)
                break
    where = "" if rho is None else f" at the fixed design.rho = {rho:g} 1/s"
    msg = head or (
        f"no gains within the limits are certified{where} with λ_M and Φ multiplied by "
        f"γ = {gamma:g}: (41) and (43) cap ρ below what (42) needs with k_I >= limits.ki.min "
        f"and k_F <= limits.kf.max."
    )
    if fixes:
        suggestion = "Relax one of: " + "; ".join(fixes) + "."
    else:
        suggestion = (
            "No single limit (relaxed up to x1000) restores feasibility: relax several at once "
            "(larger kp.max and kd.max, smaller ki.min)" + (", or a smaller design.robustness_min." if gamma > 1 else ".")
        )
        blocking += [n for n, _, _ in _relaxations(limits, gamma)]
    return InfeasibleError(msg, blocking=tuple(blocking), suggestion=suggestion)


def _golden_max(
    f: Callable[[float], float], lo: float, hi: float, n_grid: int, iters: int,
    rtol: float = SYNTHESIS_BISECTION_RTOL,
) -> tuple[float, float]:
    """Maximise ``f`` over ``[lo, hi]`` in log scale: grid, then golden section around the best.

    The golden section stops after ``iters`` steps or once its bracket is narrower than
    ``rtol`` (relative, the accuracy every other ρ search of the design is held to).
    """
    if hi <= lo * (1 + 1e-12):
        return lo, f(lo)
    xs = np.geomspace(lo, hi, n_grid)
    vals = np.array([f(x) for x in xs])
    i = int(np.nanargmax(vals))
    a = math.log(xs[max(i - 1, 0)])
    b = math.log(xs[min(i + 1, n_grid - 1)])
    best_x, best_v = float(xs[i]), float(vals[i])
    g = (math.sqrt(5) - 1) / 2
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = f(math.exp(c)), f(math.exp(d))
    for _ in range(iters):
        if b - a <= math.log1p(rtol):
            break
        if fc >= fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = f(math.exp(c))
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = f(math.exp(d))
    for x, v in ((math.exp(c), fc), (math.exp(d), fd)):
        if v > best_v:
            best_x, best_v = x, v
    return best_x, best_v


# --------------------------------------------------------------------------- tune
def tune(
    bounds: PlantBounds,
    limits: GainLimits,
    *,
    stiffness: StiffnessLike,
    design: DesignSpec | None = None,
    solver: str = "CLARABEL",
    rate_backoff: float = RATE_BACKOFF,
    solver_options: dict[str, Any] | None = None,
    backend: str | None = None,
) -> TuneResult:
    r"""Design certified gains: maximise the force-loop rate, then the dissipation margin.

    The objective, exactly (:data:`OBJECTIVE`):

    (i) maximise the certified force-loop rate ω = k_I/(1 + k_F) (1/s) subject to the LMIs of
        (38) and (40) with relative margin ε, at λ_M and Φ multiplied by
        γ = ``design.robustness_min``, and every gain within ``limits`` (so
        ``k_I >= limits.ki.min > 0``: the integral action never vanishes). For a target ω
        the best ρ is the smallest (42) admits, ``ρ = ω(1 + ε)/(1 − ε)²``, because (41) and
        (43) only get harder as ρ grows; ω* is found by bisection on ω, one SDP per step.
    (ii) fix ω = (1 − ``rate_backoff``)·ω* (ω* itself when the limits or a fixed ρ, not
         (41)/(43), cap it: then the LMIs still have room at ω*) and sweep ρ (one SDP per ρ;
         grid, then golden section in log ρ) maximising the scaled dissipation margin
         ``λ_min(D⁻¹ Q₃₈ D⁻¹)``, D = diag(1, ρ), at the nominal bounds (N·s/m). With the
         present blocks ``D⁻¹ Q38 D⁻¹ = [[k_D − ρ(λ_M + Φ/2), −k_D/2], [−k_D/2, k_P/ρ]]``
         decreases with ρ, so the sweep ends at the smallest admissible ρ; it is kept
         generic so that another margin (e.g. the unscaled μ) can be swapped in.
    (iii) at that ρ, keeping that margin (to 1e-6), minimise k_F (k_I = ω(1 + k_F) follows):
          the least force-error gain amplifies sensor noise least and keeps the stiff contact
          mode ``β s² + k_D s + (1 + k_F) k`` best damped.

    Why ω: in stiff contact the normal loop ``β s³ + k_D s² + (k_P + k'_F k) s + k_I k`` has
    its slow pole at ≈ −ω, so ω is the speed at which the force error dies out; (42) caps it
    below ρ and (41), (43) cap ρ. The worst-case linearised decay rate over the
    inertia/stiffness box is reported too (:func:`~lyapforce.analysis.conditions.linearized_decay_rate`).

    Parameters
    ----------
    bounds : PlantBounds
        λ_M, Φ and (for the decay rate and the β = λ_m block) λ_m, kg.
    limits : GainLimits
        Admissible range of each gain; ``kp``, ``kd`` and ``ki`` minima must be > 0.
    stiffness : Environment or (float, float)
        ``[k_min, k_max]``, N/m.
    design : DesignSpec, optional
        ``robustness_min`` (γ >= 1) and optionally a fixed ``rho``.
    solver : str
        ``"CLARABEL"`` (default; the SDPs are handed to it directly) or ``"SCS"`` (through cvxpy).
    rate_backoff : float
        Fraction of ω* given up in stage (ii), in [0, 1).
    solver_options : dict, optional
        Extra solver settings, overriding the stated tolerances (Clarabel: ``tol_feas =
        SOLVER_FEAS_TOL``, ``tol_gap_abs = tol_gap_rel = SYNTHESIS_SOLVER_GAP_TOL``; SCS:
        ``eps_abs = eps_rel = SOLVER_FEAS_TOL``).
    backend : str, optional
        How the SDPs are solved: ``"direct"`` (Clarabel given the conic data itself; the
        default for Clarabel) or ``"cvxpy"`` (through cvxpy: the reference path, and the only
        one for SCS). Both give the same design within the tolerances stated in the tests.

    Returns
    -------
    TuneResult

    Raises
    ------
    InfeasibleError
        When the solver proves the design infeasible; names what blocks it — the design margin
        ε itself (the limits admit certified gains, but with less room than ε), a fixed
        ``design.rho`` (with the ρ range that works), or limits — and by how much to relax each.
    SolverError
        When a decisive solve ends with neither a solution nor a proof of infeasibility
        (e.g. ``user_limit``): the status is named and no limit is blamed.
    CertificateError
        When the solver's answer fails the numpy certificate (it is never reported certified).
    SpecError
        For invalid arguments.

    Warns
    -----
    SolverInaccurateWarning
        When a solve behind the result returned ``optimal_inaccurate``.
    """
    t0 = time.perf_counter()
    bounds, limits, design, solver = _validate(bounds, limits, design, solver)
    kpair = stiffness_pair(stiffness)
    if kpair is None:
        raise SpecError("stiffness", "tune needs the stiffness range (k_min, k_max) in N/m.")
    rb = float(rate_backoff)
    if not (0.0 <= rb < 1.0):
        raise SpecError("rate_backoff", f"must be in [0, 1), got {rate_backoff!r}.")
    gamma = design.robustness_min
    backend = _backend_for(solver, backend)
    cnt = _Counter(solver=solver, options=_solver_options(solver, solver_options), backend=backend)
    d = _design(bounds, limits, gamma)
    w_lo, w_hi = _rate_range(limits)
    fixed = design.rho
    if fixed is not None:
        w_hi = min(w_hi, fixed / _RHO_PER_RATE)
        if w_hi < w_lo:
            raise InfeasibleError(
                f"design.rho = {fixed:g} 1/s is below the smallest force-loop rate the limits allow "
                f"(k_I/(1+k_F) >= {w_lo:.4g} 1/s), so (42) cannot hold.",
                blocking=("design.rho", "limits.ki.min", "limits.kf.max"),
                suggestion="Raise design.rho, lower limits.ki.min or raise limits.kf.max.",
            )

    def ok_rate(w: float) -> bool:
        return _feasible_rate(d, cnt, w, fixed)[0]

    def diagnose() -> InfeasibleError:
        return _diagnose(cnt, bounds, limits, gamma, fixed)

    # ---- stage (i): the largest certified rate ω*
    if not _feasible_rate(d, cnt, w_lo, fixed, strict=True)[0]:
        raise _infeasible_or_raise(cnt, diagnose)
    capped = ok_rate(w_hi)  # ω* set by the limits (or the fixed ρ), not by (41)/(43)
    w_star = w_hi if capped else _log_bisect(ok_rate, w_lo, w_hi, SYNTHESIS_BISECTION_RTOL)

    # ---- stage (ii): at ω = (1 − δ) ω*, the ρ with the largest dissipation margin. When the
    # limits (or a fixed ρ) cap ω*, the certificate has room left at ω* and nothing is given up.
    w = w_star if capped else max(w_lo, (1.0 - rb) * w_star)
    rho_lo = _RHO_PER_RATE * w
    if fixed is not None:
        rho_lo = rho_hi = fixed
    else:

        def ok_rho(r: float) -> bool:
            sol = _solve(_SDP("feasible", d, _lmi_data(d, r), omega=w), cnt)
            return _ok(sol.status, cnt, f"testing ρ = {r:.6g} 1/s", strict=False)

        top = _RHO_PER_RATE * w_star * 1.01
        rho_hi = max(_largest_ok(ok_rho, rho_lo, top, SYNTHESIS_BISECTION_RTOL), rho_lo)

    # normalise the objective LMI so that t is O(1)
    diss_scale = _diss_scale(d, math.sqrt(rho_lo * rho_hi))

    def sdp_at(r: float, kind: str = "dissipation", t_min: float = 0.0) -> _SDP:
        return _SDP(kind, d, _lmi_data(d, r, diss_scale), omega=w, t_min=t_min)

    def diss(r: float) -> float:
        sol = _solve(sdp_at(r), cnt)
        ok = _ok(sol.status, cnt, f"maximising the dissipation margin at ρ = {r:.6g} 1/s", strict=False)
        return float(sol.t) if ok and sol.t is not None else -np.inf

    rho_best, t_best = _golden_max(diss, rho_lo, rho_hi, 9, 20)
    if not np.isfinite(t_best):
        raise _infeasible_or_raise(cnt, diagnose)

    # ---- stage (iii): smallest k_F at that ρ, keeping the margin (to 1e-6, relative)
    sol = _solve(sdp_at(rho_best, "min_kf", t_best - 1e-6 * abs(t_best)), cnt)
    if sol.status in _SOLVED:
        _ok(sol.status, cnt, "minimising k_F")
    else:
        # stage (iii) failed (e.g. the margin constraint is infeasible to the solver's accuracy):
        # return the stage-(ii) gains, and say so
        note = (
            f"stage (iii) (smallest k_F at the margin) failed with status {sol.status!r}; the "
            "stage-(ii) gains (largest margin, k_F not minimised) are returned"
        )
        cnt.notes.append(note)
        warnings.warn(note + ".", SolverInaccurateWarning, stacklevel=2)
        sol = _solve(sdp_at(rho_best), cnt)
        if not _ok(sol.status, cnt, f"re-solving stage (ii) at ρ = {rho_best:.6g} 1/s"):
            raise SolverError(f"{solver} failed at the chosen ρ = {rho_best:g} 1/s (status {sol.status}).")
    cnt.last_status = sol.status
    inaccurate = cnt.inaccurate_result
    gains = _gains_from(sol.gains(d), limits)
    return _finish_tune(gains, rho_best, w_star, gamma, bounds, limits, kpair, cnt, t0, inaccurate)


def _finish_tune(
    gains: Gains,
    rho: float,
    w_star: float,
    gamma: float,
    bounds: PlantBounds,
    limits: GainLimits,
    kpair: tuple[float, float],
    cnt: _Counter,
    t0: float,
    inaccurate: bool,
) -> TuneResult:
    res = check(gains, bounds, rho=rho, stiffness=kpair)
    rob = check(gains, _scaled(bounds, gamma), rho=rho, stiffness=kpair)
    if not (res.certified and rob.certified):
        bad = res if not res.certified else rob
        raise CertificateError(
            f"the designed gains {gains} fail the numpy certificate at ρ = {rho:.6g} 1/s"
            + ("" if res.certified else " (nominal bounds)")
            + f": {bad.reason}"
            + _inaccurate_hint(cnt)
        )
    if inaccurate:
        warnings.warn(
            f"{cnt.solver}: the design rests on inaccurate or unresolved solves ("
            + "; ".join(n for n in cnt.all_notes() if "stage (iii)" not in n)
            + "); the gains pass the numpy certificate but the optimum may be off.",
            SolverInaccurateWarning,
            stacklevel=3,
        )
    return TuneResult(
        certified=True,
        gains=gains,
        rho=rho,
        objective=OBJECTIVE,
        force_rate=gains.ki / (1.0 + gains.kf),
        force_rate_max=w_star,
        robustness_required=gamma,
        check=res,
        robust_check=rob,
        decay_rate=linearized_decay_rate(gains, bounds, kpair),
        active_limits=_active(gains, limits),
        stats=_stats(cnt, t0),
        inaccurate=inaccurate,
        bounds=bounds,
        limits=limits,
        stiffness=kpair,
    )


# --------------------------------------------------------------------------- repair
def relative_changes(before: Gains, after: Gains) -> np.ndarray:
    """The relative changes of :data:`REPAIR_DISTANCE`, ordered as :data:`GAIN_NAMES`.

    Parameters
    ----------
    before, after : Gains
        The two gain sets.

    Returns
    -------
    (4,) ndarray
        ``(kp−kp0)/kp0, (kd−kd0)/kd0, (k'_F−k'_F0)/k'_F0, (ki−ki0)/ki0`` with ``k'_F = 1 + k_F``.
    """
    b = np.array([before.kp, before.kd, 1.0 + before.kf, before.ki])
    a = np.array([after.kp, after.kd, 1.0 + after.kf, after.ki])
    return (a - b) / b


def _norm(v: np.ndarray, norm: str) -> float:
    return float({"l1": np.sum(np.abs(v)), "l2": np.linalg.norm(v), "linf": np.max(np.abs(v))}[norm])


def _wide_limits(g: Gains) -> GainLimits:
    """Default repair limits: three decades either side of each given gain (within the
    admitted magnitudes: a limit the user never gave must not be the one refused)."""
    f, top = 1e3, MAGNITUDE_MAX
    return GainLimits(
        kp=Range(g.kp / f, min(g.kp * f, top), "limits.kp"),
        kd=Range(g.kd / f, min(g.kd * f, top), "limits.kd"),
        kf=Range(0.0, min((1.0 + g.kf) * f, top), "limits.kf"),
        ki=Range(g.ki / f, min(g.ki * f, top), "limits.ki"),
    )


def repair(
    gains: Gains,
    bounds: PlantBounds,
    limits: GainLimits | None = None,
    *,
    robustness: float = 1.0,
    stiffness: StiffnessLike = None,
    norm: str = "l1",
    solver: str = "CLARABEL",
    solver_options: dict[str, Any] | None = None,
    backend: str | None = None,
) -> RepairResult:
    r"""The nearest certified gains, in a scale-aware distance (:data:`REPAIR_DISTANCE`).

    Minimises ``‖r‖`` with ``r = ((k_P−k_P⁰)/k_P⁰, (k_D−k_D⁰)/k_D⁰, (k'_F−k'_F⁰)/k'_F⁰,
    (k_I−k_I⁰)/k_I⁰)``, ``k'_F = 1 + k_F`` (k_F may be 0), subject to the LMIs of (38) and
    (40) with relative margin ε at λ_M, Φ multiplied by ``robustness``, and the limits. For
    each ρ this is an SDP; ρ is swept (one SDP per ρ: grid, then golden section in log ρ) over
    the range where the limits admit certified gains. The 1-norm (default) tends to change as
    few gains as possible. Gains already certified (at that robustness) are returned unchanged.

    Parameters
    ----------
    gains : Gains
        The gains to repair.
    bounds : PlantBounds
        λ_M, Φ (and λ_m), kg.
    limits : GainLimits, optional
        Where the repaired gains may lie; default three decades either side of each gain.
    robustness : float
        γ >= 1 to certify for (1: just certified, with the LMI margin).
    stiffness : Environment or (float, float), optional
        ``[k_min, k_max]`` for the certificate's k-scaled blocks, N/m.
    norm : str
        ``"l1"`` (default), ``"l2"`` or ``"linf"``.
    solver : str
        ``"CLARABEL"`` (default; the SDPs are handed to it directly) or ``"SCS"`` (through cvxpy).
    solver_options : dict, optional
        Extra solver settings (see :func:`tune`).
    backend : str, optional
        ``"direct"`` or ``"cvxpy"``: how the SDPs are solved (see :func:`tune`).

    Returns
    -------
    RepairResult

    Raises
    ------
    InfeasibleError
        When no gains within the limits are certified (names the blocking limits).
    CertificateError
        When the solver's answer fails the numpy certificate.
    SpecError
        For invalid arguments.
    """
    t0 = time.perf_counter()
    g0 = gains if isinstance(gains, Gains) else Gains(**gains)
    if limits is None:
        limits = _wide_limits(g0)
    gam = float(robustness)
    if not (math.isfinite(gam) and gam >= 1.0):
        raise SpecError("robustness", f"must be >= 1, got {robustness!r}.")
    bounds, limits, _, solver = _validate(bounds, limits, DesignSpec(robustness_min=gam), solver)
    if norm not in ("l1", "l2", "linf"):
        raise SpecError("norm", f"unknown norm {norm!r}; use l1, l2 or linf.")
    kpair = stiffness_pair(stiffness)
    backend = _backend_for(solver, backend)
    cnt = _Counter(solver=solver, options=_solver_options(solver, solver_options), backend=backend)
    before = check(g0, bounds, stiffness=kpair)
    # The γ-scaled window lies inside the nominal one ((41), (43) tighten as λ_M, Φ grow; (42)
    # does not involve them), so the ρ of the robust check certifies the nominal bounds too.
    robust_before = check(g0, _scaled(bounds, gam), stiffness=kpair) if gam > 1 else before
    nominal_at = check(g0, bounds, rho=robust_before.rho, stiffness=kpair) if gam > 1 else before
    if before.certified and robust_before.certified and nominal_at.certified and limits.contains(g0):
        return _repair_result(g0, g0, nominal_at, before, norm, gam, _stats(cnt, t0), False,
                              "already certified; nothing changed")
    d = _design(bounds, limits, gam, center=g0.as_array())
    g0v = np.array([g0.kp, g0.kd, 1.0 + g0.kf, g0.ki])
    rel_b = -np.ones(4)
    rel_b[2] = 1.0 / g0v[2] - 1.0  # (1 + s x − k'_F0)/k'_F0
    rel = (d.scale / g0v, rel_b)

    def solve_at(r: float) -> _Solution:
        return _solve(_SDP(norm, d, _lmi_data(d, r), rel=rel), cnt)

    def diagnose() -> InfeasibleError:
        return _diagnose(cnt, bounds, limits, gam, None)

    # the ρ range where the limits admit certified gains: [ρ(ω_min), sup]
    w_lo, _ = _rate_range(limits)
    rho_lo = _RHO_PER_RATE * w_lo
    if not _feasible_rate(d, cnt, w_lo, strict=True)[0]:
        raise _infeasible_or_raise(cnt, diagnose)

    def ok_rho(r: float) -> bool:
        return _ok(solve_at(r).status, cnt, f"testing ρ = {r:.6g} 1/s", strict=False)

    rho_hi = max(_largest_ok(ok_rho, rho_lo, 2.0 * rho_lo, SYNTHESIS_BISECTION_RTOL), rho_lo)

    def neg_dist(r: float) -> float:
        sol = solve_at(r)
        ok = _ok(sol.status, cnt, f"minimising the distance at ρ = {r:.6g} 1/s", strict=False)
        return -float(sol.value) if ok and sol.value is not None else -np.inf

    n_grid = int(min(41, max(9, 4 * math.log10(rho_hi / rho_lo) + 5)))
    rho_best, v = _golden_max(neg_dist, rho_lo, rho_hi, n_grid, 25)
    if not np.isfinite(v):
        raise _infeasible_or_raise(cnt, diagnose)
    sol = solve_at(rho_best)
    if not _ok(sol.status, cnt, f"minimising the distance at the chosen ρ = {rho_best:.6g} 1/s"):
        raise SolverError(f"{solver} found no repair at the chosen ρ = {rho_best:g} 1/s (status {sol.status}).")
    inaccurate = cnt.inaccurate_result
    g_solver = _gains_from(sol.gains(d), limits)
    # A gain the solver moved by less than SYNTHESIS_ACTIVE_LIMIT_RTOL keeps its given value,
    # but only when that value lies within its limits (a given gain outside them must move
    # inside), and only if the gains so reset still pass the certificate; otherwise the
    # solver's (clipped) gains are returned. The certificate is computed on the gains returned.
    inside = np.array([getattr(limits, n).contains(getattr(g0, n)) for n in GAIN_NAMES])
    keep = (np.abs(relative_changes(g0, g_solver)) <= SYNTHESIS_ACTIVE_LIMIT_RTOL) & inside
    candidates = [g_solver]
    if keep.any():
        candidates.insert(0, Gains(*np.where(keep, g0.as_array(), g_solver.as_array())))
    for g1 in candidates:
        if not limits.contains(g1):  # cannot happen (clipped, reset only inside): guard anyway
            raise CertificateError(f"the repaired gains {g1} lie outside the limits; this is a bug.")
        res = check(g1, bounds, rho=rho_best, stiffness=kpair)
        rob = check(g1, _scaled(bounds, gam), rho=rho_best, stiffness=kpair) if gam > 1 else res
        if res.certified and rob.certified:
            break
    else:
        bad = res if not res.certified else rob
        raise CertificateError(
            f"the repaired gains {g1} fail the numpy certificate at ρ = {rho_best:.6g} 1/s: {bad.reason}"
            + _inaccurate_hint(cnt)
        )
    if inaccurate:
        warnings.warn(
            f"{solver}: the repair rests on inaccurate or unresolved solves ("
            + "; ".join(cnt.all_notes())
            + "); the repaired gains pass the numpy certificate but may not be the nearest.",
            SolverInaccurateWarning,
            stacklevel=2,
        )
    return _repair_result(g0, g1, res, before, norm, gam, _stats(cnt, t0), inaccurate, "")


def _repair_result(
    g0: Gains,
    g1: Gains,
    chk: CheckResult,
    before: CheckResult,
    norm: str,
    gam: float,
    stats: SolveStats,
    inaccurate: bool,
    note: str,
) -> RepairResult:
    """The :class:`RepairResult` of moving ``g0`` to the certified ``g1`` (``chk`` at its ρ)."""
    r = relative_changes(g0, g1)
    changes = tuple(
        GainChange(n, getattr(g0, n), getattr(g1, n), float(ri), bool(getattr(g1, n) != getattr(g0, n)))
        for n, ri in zip(GAIN_NAMES, r, strict=True)
    )
    return RepairResult(
        certified=True,
        original=g0,
        gains=g1,
        rho=chk.rho,
        distance=_norm(r, norm),
        norm=norm,
        changes=changes,
        check=chk,
        original_check=before,
        robustness_required=gam,
        stats=stats,
        inaccurate=inaccurate,
        note=note,
    )
