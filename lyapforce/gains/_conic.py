r"""The conic backend of :mod:`lyapforce.gains.synthesis`: the LMI data and the SDP solves.

The LMIs are **not typed in**: each entry of ``lyapforce.derivation.symbolic.derive().blocks``
is split with sympy into ``c₀ + Σ_g c_g · g`` (g the gains; see
:func:`lyapforce.derivation.codegen.affine_parts`), and the coefficients, lambdified in ρ, λ_M,
Φ, β and shipped with the derivation's other results, are evaluated per SDP
(:func:`affine_blocks`, :func:`lmi_data`).

No state is kept between solves: each SDP is a value (:class:`SDPProblem`: the design data,
the LMI coefficients at one ρ, the rate or the repair target) and its solution depends on it
alone. With Clarabel the SDP's conic form (``b − A z`` in zero, nonnegative, second-order and
2×2 PSD-triangle cones, :func:`conic_form`) is handed to the solver directly, which skips
cvxpy's canonicalisation (≈ 10× the solve itself for these 5-variable problems); the same SDPs
written in cvxpy (DPP, compiled once, every Parameter set per solve, :func:`cvxpy_problems`) are
the reference path, used for SCS and checked against the direct path in the tests.
:func:`solve_sdp` is the one entry point (tests patch it), :class:`SolveCounter` keeps the
statuses a design saw, and :func:`feasible_rate` / :func:`largest_ok` / :func:`log_bisect` are
the searches over ρ and the rate that :func:`lyapforce.gains.synthesis.tune` runs.

A private module: its names are the synthesis's building blocks, not part of the public API.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Any

import numpy as np

from lyapforce.errors import (
    InfeasibleError,
    SolverError,
    SpecError,
)
from lyapforce.spec import GainLimits, PlantBounds
from lyapforce.status import solve_counts_text, solver_status_text
from lyapforce.tolerances import (
    SOLVER_FEAS_TOL,
    SYNTHESIS_LMI_MARGIN,
    SYNTHESIS_SOLVER_GAP_TOL,
)

#: Gain names, in the order of the decision vector.
GAIN_NAMES: tuple[str, ...] = ("kp", "kd", "kf", "ki")


EPS = SYNTHESIS_LMI_MARGIN


def rho_for_rate(eps: float) -> float:
    """ρ/ω used for a target rate ω: the smallest the (42) margin ε admits, ω/(1 − ε)², plus ε."""
    return (1.0 + eps) / (1.0 - eps) ** 2


#: ρ used for a target rate ω in stage (i), at the design margin ε.
RHO_PER_RATE = rho_for_rate(EPS)


# --------------------------------------------------------------------------- SDP data (values)
#: The four margin LMIs ``M ⪰ ε Diag(M)`` and the block each is built from.
LMIS: tuple[tuple[str, str], ...] = (
    ("Q38", "Q38"),
    ("P40_xe_max", "P40_xe"),
    ("P40_xe_min", "P40_xe"),
    ("P40_s", "P40_s"),
)


SQRT2 = math.sqrt(2.0)


# --------------------------------------------------------------------------- symbolic blocks
@dataclass(frozen=True)
class AffineBlock:
    """A symmetric 2×2 block ``M = c₀ + Σ_g c_g g`` with coefficients ``c(ρ, λ_M, Φ, β)``."""

    name: str
    coefficients: Callable[..., np.ndarray]  # kwargs -> (5, 2, 2): c0, c_kp, c_kd, c_kf, c_ki


@lru_cache(maxsize=1)
def affine_blocks() -> dict[str, AffineBlock]:
    """Every block of the derivation split into its affine parts in the gains.

    The split is made with sympy by :func:`lyapforce.derivation.codegen.affine_parts` (a non-affine
    entry is refused there) and reaches this module as the forms ``"affine <block>"`` of the
    derivation's results (:func:`lyapforce.analysis.closedloop.forms`), so a fresh process does not
    re-run the derivation to tune.
    """
    from lyapforce.analysis.closedloop import forms

    out: dict[str, AffineBlock] = {}
    for key, form in forms().items():
        if not key.startswith("affine "):
            continue

        def coefficients(_form: Any = form, **kw: Any) -> np.ndarray:
            c = np.asarray(_form(**{a: kw.get(a, 0.0) for a in _form.args}), dtype=float)
            return c.reshape(*c.shape[:-2], 5, 2, 2)

        name = key.removeprefix("affine ")
        out[name] = AffineBlock(name=name, coefficients=coefficients)
    if not out:
        raise SolverError("the derivation's results hold no affine blocks; regenerate them.")
    return out


#: The kinds of SDP solved: feasibility at a rate ω, largest dissipation margin t at ω,
#: smallest k_F keeping the margin, and the repair distances.
KINDS = ("feasible", "dissipation", "min_kf", "l1", "l2", "linf")


@dataclass(frozen=True, eq=False)
class LmiDesign:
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
        """ρ/ω for a target rate ω at this design's margin ε (:func:`rho_for_rate`)."""
        return rho_for_rate(self.eps)


def lmi_design(
    bounds: PlantBounds,
    limits: GainLimits,
    gamma: float,
    *,
    eps: float = EPS,
    center: np.ndarray | None = None,
) -> LmiDesign:
    """The :class:`LmiDesign` of bounds, limits and γ; ``center`` (physical gains) sets the scaling.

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
    return LmiDesign(
        bounds=bounds, gamma=float(gamma), eps=float(eps), scale=scale,
        lo=lo / scale, hi=hi / scale, ref=np.clip(scale, lo, hi),
    )


@dataclass(frozen=True, eq=False)
class LMIData:
    """The affine coefficients (in x) of the margin LMIs and of the dissipation block at one ρ.

    ``lmis[i]`` is ``(5, 2, 2)``: ``c₀ + Σ c_i x_i`` is the symmetric matrix that must be ⪰ 0
    (the margin ``− ε Diag`` already subtracted); ``diss`` is ``D⁻¹ Q38 D⁻¹`` at the nominal
    bounds divided by ``diss_scale``, so that its λ_min (the variable t) is O(1).
    """

    rho: float
    lmis: tuple[np.ndarray, ...]
    diss: np.ndarray


def block_coefficients(d: LmiDesign, block: str, *, normalise: bool = True, **data: Any) -> np.ndarray:
    """Coefficients of one block in the decision vector x, optionally row-scaled to O(1)."""
    c = affine_blocks()[block].coefficients(**data)  # (5, 2, 2) in physical gains
    c[1:] *= d.scale[:, None, None]
    if normalise:
        # size of each diagonal entry near the reference gains, without cancellation
        xr = np.abs(d.ref / d.scale)
        diag = np.abs(np.diagonal(c[0])) + xr @ np.abs(np.diagonal(c[1:], axis1=1, axis2=2))
        S = 1.0 / np.sqrt(np.where(diag > 0, diag, 1.0))
        c = c * np.outer(S, S)[None]
    return 0.5 * (c + np.swapaxes(c, 1, 2))


def lmi_data(d: LmiDesign, rho: float, diss_scale: float = 1.0) -> LMIData:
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
    for key, block in LMIS:
        c = block_coefficients(d, block, **data[key])
        lmis.append(c - d.eps * c * eye)  # M − ε Diag(M), coefficient by coefficient
    diss = block_coefficients(d, "Q38_scaled", normalise=False, rho=rho, lambda_max=b.lambda_max, phi=b.phi)
    return LMIData(rho=float(rho), lmis=tuple(lmis), diss=diss / diss_scale)


def dissipation_scale(d: LmiDesign, rho: float) -> float:
    """Size of the dissipation block near the reference gains, to normalise its λ_min t."""
    q = affine_blocks()["Q38_scaled"].coefficients(rho=rho, lambda_max=d.bounds.lambda_max, phi=d.bounds.phi)
    ref = q[0] + np.tensordot(d.ref, q[1:], axes=1)
    return float(max(np.abs(np.diag(ref)).max(), 1e-12))


@dataclass(frozen=True, eq=False)
class SDPProblem:
    """One SDP, complete: solving it depends on nothing else (no state kept between solves).

    ``kind`` is one of :data:`KINDS`. Constraints: the LMIs of ``data``, ``lo <= x <= hi``;
    for feasible/dissipation/min_kf the rate ``k_I = ω (1 + k_F)``; for dissipation and
    min_kf ``diss(x) ⪰ t I``; for min_kf ``t >= t_min``. Repair kinds minimise the norm of
    ``rel = a ⊙ x + b`` (the relative changes).
    """

    kind: str
    design: LmiDesign
    data: LMIData
    omega: float = 0.0
    t_min: float = 0.0
    rel: tuple[np.ndarray, np.ndarray] | None = None


@dataclass(frozen=True, eq=False)
class SDPSolution:
    """A solve's outcome: cvxpy-style status, the gains x (scaled), t, the objective value."""

    status: str
    x: np.ndarray | None = None
    t: float | None = None
    value: float | None = None
    solve_time: float = 0.0

    def gains(self, d: LmiDesign) -> np.ndarray:
        """Physical gains ``s ⊙ x``."""
        assert self.x is not None
        return np.asarray(self.x, dtype=float) * d.scale


# --------------------------------------------------------------------------- solving: Clarabel
#: Clarabel's statuses as cvxpy names them (cvxpy's clarabel_conif.STATUS_MAP).
CLARABEL_STATUS = {
    "Solved": "optimal",
    "PrimalInfeasible": "infeasible",
    "DualInfeasible": "unbounded",
    "AlmostSolved": "optimal_inaccurate",
    "AlmostPrimalInfeasible": "infeasible_inaccurate",
    "AlmostDualInfeasible": "unbounded_inaccurate",
    "MaxIterations": "user_limit",
    "MaxTime": "user_limit",
}


def svec(c: np.ndarray) -> np.ndarray:
    """Clarabel's PSD-triangle vector of 2×2 matrices ``(..., 2, 2)``: (m₀₀, √2 m₀₁, m₁₁)."""
    return np.stack([c[..., 0, 0], SQRT2 * c[..., 0, 1], c[..., 1, 1]], axis=-1)


def conic_form(sdp: SDPProblem) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[tuple[str, int]]]:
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
        sv = svec(c)  # (5, 3)
        A = np.zeros((3, n))
        A[:, :4] = -sv[1:].T
        if t_col:
            A[:, 4] = svec(np.eye(2))  # − (− t I)
        add(A, sv[0], "psd")

    for c in sdp.data.lmis:
        add_psd(c, False)
    if kind in ("dissipation", "min_kf"):
        add_psd(sdp.data.diss, True)
    return q, np.vstack(rows_A), np.concatenate(rows_b), cones


def clarabel_data(sdp: SDPProblem, options: dict[str, Any]) -> tuple:
    """Clarabel's own problem data of ``sdp``: ``(P, q, A, b, cones, settings)`` for
    ``clarabel.DefaultSolver`` (:func:`solve_clarabel` solves it; the benchmarks time it alone)."""
    import clarabel
    from scipy import sparse

    q, A, b, cones = conic_form(sdp)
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
    return P, q, A_csc, b, [make[k](size) for k, size in cones], settings


def solve_clarabel(sdp: SDPProblem, options: dict[str, Any]) -> SDPSolution:
    """Hand the small SDP to Clarabel directly (no cvxpy canonicalisation; same settings)."""
    import clarabel

    P, q, A, b, cones, settings = clarabel_data(sdp, options)
    sol = clarabel.DefaultSolver(P, q, A, b, cones, settings).solve()
    status = CLARABEL_STATUS.get(str(sol.status).split(".")[-1], "solver_error")
    out = SDPSolution(status=status, solve_time=float(sol.solve_time))
    if status in SOLVED:
        z = np.asarray(sol.x, dtype=float)
        t = float(z[4]) if sdp.kind in ("dissipation", "min_kf") else None
        # the objective as stated: t for "maximise t", qᵀz for the minimisations
        value = float(z[4]) if sdp.kind == "dissipation" else float(q @ z)
        out = replace(out, x=z[:4], t=t, value=value)
    return out


# --------------------------------------------------------------------------- solving: cvxpy
class CvxpyProblems:
    """The same SDPs written in cvxpy (the reference path, and the SCS path), compiled once.

    Every Parameter is set from the :class:`SDPProblem` before each solve, so that a solve depends on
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
        for i in range(len(LMIS) + 1):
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

    def solve(self, sdp: SDPProblem, solver: str, options: dict[str, Any]) -> SDPSolution:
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
            return SDPSolution(status="solver_error")
        st = prob.solver_stats
        out = SDPSolution(status=str(prob.status), solve_time=float(st.solve_time or 0.0) if st else 0.0)
        if out.status in SOLVED and self.x.value is not None:
            t = float(self.t.value) if sdp.kind in ("dissipation", "min_kf") else None
            out = replace(out, x=np.array(self.x.value, dtype=float), t=t, value=float(prob.value))
        return out


@lru_cache(maxsize=1)
def cvxpy_problems() -> CvxpyProblems:
    """The compiled cvxpy problems (structure only: every value is set per solve)."""
    return CvxpyProblems()


#: How the SDPs are solved: ``"direct"`` hands Clarabel the conic data itself; ``"cvxpy"``
#: goes through cvxpy (the reference; the only path for SCS).
BACKENDS = ("direct", "cvxpy")


def backend_for(solver: str, backend: str | None = None) -> str:
    """The backend for ``solver``: direct for Clarabel unless ``backend`` says otherwise."""
    if backend is None:
        return "direct" if solver == "CLARABEL" else "cvxpy"
    if backend not in BACKENDS or (backend == "direct" and solver != "CLARABEL"):
        raise SpecError("backend", f"{backend!r} cannot run {solver}; use one of {BACKENDS}.")
    return backend


# --------------------------------------------------------------------------- solving
@dataclass
class SolveCounter:
    solver: str
    options: dict[str, Any]
    #: one of BACKENDS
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
    #: status of the last solve passed through :func:`status_ok`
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
            out.append(f"{self.used_inaccurate} solve(s) whose outcome was used were inaccurate (solved to reduced accuracy)")
        if self.unresolved:
            what = solve_counts_text(self.unresolved)
            out.append(
                f"bisection/sweep steps that ended with neither a solution nor a proof of infeasibility "
                f"({what}) were treated as 'no certified design there' (conservative: the result is "
                "re-certified, but may not be the optimum)"
            )
        return tuple(out)


def options_for_solver(solver: str, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """Stated tolerances: feasibility SOLVER_FEAS_TOL, gap SYNTHESIS_SOLVER_GAP_TOL; ``extra`` wins."""
    if solver == "CLARABEL":
        opts: dict[str, Any] = dict(
            tol_feas=SOLVER_FEAS_TOL, tol_gap_abs=SYNTHESIS_SOLVER_GAP_TOL, tol_gap_rel=SYNTHESIS_SOLVER_GAP_TOL
        )
    else:  # SCS: one accuracy for residuals and gap
        opts = dict(eps_abs=SOLVER_FEAS_TOL, eps_rel=SOLVER_FEAS_TOL, max_iters=200_000)
    opts.update(extra or {})
    return opts


def solve_sdp(sdp: SDPProblem, cnt: SolveCounter) -> SDPSolution:
    """Solve one SDP on ``cnt``'s backend and count its status ('solver_error' when it raised)."""
    if cnt.backend == "direct":
        sol = solve_clarabel(sdp, cnt.options)
    else:
        sol = cvxpy_problems().solve(sdp, cnt.solver, cnt.options)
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


SOLVED = ("optimal", "optimal_inaccurate")


INFEASIBLE = ("infeasible", "infeasible_inaccurate")


def status_ok(status: str, cnt: SolveCounter, what: str, *, strict: bool = True) -> bool:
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
    if status in SOLVED or status in INFEASIBLE:
        if status.endswith("inaccurate"):
            cnt.used_inaccurate += 1
        return status in SOLVED
    if not strict:
        cnt.unresolved[status] = cnt.unresolved.get(status, 0) + 1
        return False
    raise SolverError(
        f"{cnt.solver} {solver_status_text(status)} while {what}: that is neither a solution "
        "nor a proof of infeasibility. Allow more iterations or looser tolerances "
        "(solver_options), or try the other solver."
    )


def inaccurate_hint(cnt: SolveCounter) -> str:
    """A sentence for error messages when inaccurate solves were behind the answer."""
    if not cnt.used_inaccurate:
        return ""
    return (
        f" ({cnt.used_inaccurate} of the {cnt.solves} solves behind it were inaccurate "
        "(solved to reduced accuracy): tighten the solver tolerances or allow more iterations.)"
    )


def infeasible_or_raise(cnt: SolveCounter, diagnose: Callable[[], InfeasibleError]) -> SolverError:
    """The InfeasibleError of ``diagnose`` only when the decisive solve *proved* infeasibility."""
    if cnt.unresolved:
        what = solve_counts_text(cnt.unresolved)
        return SolverError(
            f"{cnt.solver} found no design, but some solves ended with neither a solution nor a "
            f"proof of infeasibility ({what}), so no limit is blamed. Allow more iterations or "
            "looser tolerances (solver_options), or try the other solver."
        )
    if cnt.last_used_status != "infeasible":
        return SolverError(
            f"{cnt.solver} answered \"{solver_status_text(cnt.last_used_status)}\" for the least demanding design the limits "
            "allow: infeasibility is not proved to the requested accuracy, so no limit is blamed. "
            "Tighten the solver tolerances (solver_options) or try the other solver."
        )
    return diagnose()


def feasible_rate(
    d: LmiDesign, cnt: SolveCounter, omega: float, rho: float | None = None, *, strict: bool = False
) -> tuple[bool, SDPProblem, SDPSolution]:
    """Is there a certified design with force-loop rate ω (at ρ, or the best ρ for ω)?"""
    sdp = SDPProblem("feasible", d, lmi_data(d, d.rho_per_rate * omega if rho is None else rho), omega=omega)
    sol = solve_sdp(sdp, cnt)
    what = f"testing the force-loop rate ω = {omega:.6g} 1/s"
    return status_ok(sol.status, cnt, what, strict=strict), sdp, sol


def log_bisect(ok: Callable[[float], bool], good: float, bad: float, rtol: float) -> float:
    """Largest value (to ``rtol``, geometric) with ``ok`` true between ``good`` (true) and ``bad``."""
    while abs(math.log(bad / good)) > math.log1p(rtol):
        mid = math.sqrt(good * bad)
        if ok(mid):
            good = mid
        else:
            bad = mid
    return good


def largest_ok(ok: Callable[[float], bool], good: float, top: float, rtol: float) -> float:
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
    return log_bisect(ok, good, top, rtol)


def rate_range(limits: GainLimits) -> tuple[float, float]:
    """Smallest and largest ω = k_I/(1 + k_F) the limits allow, 1/s."""
    return limits.ki.lo / (1.0 + limits.kf.hi), limits.ki.hi / (1.0 + limits.kf.lo)


