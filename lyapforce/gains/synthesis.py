r"""Gain design as semidefinite programs: :func:`tune` and :func:`repair` (Clarabel, or SCS via cvxpy).

For a **fixed** ρ every block behind the certificate is affine in the gains — the −V̇ bound
matrix Q38 of (38), the (ẋ, e) block of (40) at ``β = γλ_M`` and the s-block of (40) — so
"the certificate holds" is a set of 2×2 linear matrix inequalities: an SDP. ρ is searched
outside the SDP (bisection, grid and golden section), one small SDP per step.

The LMIs come from the derivation and are solved by the conic backend
:mod:`lyapforce.gains._conic` (Clarabel directly, or cvxpy for SCS); this module holds the
designs built on it — the lexicographic :func:`tune` and the nearest-gains :func:`repair` —
and their results.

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
from lyapforce.gains import _conic  # solve_sdp is looked up at call time: one place to patch
from lyapforce.gains._conic import (
    EPS,
    GAIN_NAMES,
    RHO_PER_RATE,
    SOLVED,
    SDPProblem,
    SDPSolution,
    SolveCounter,
    backend_for,
    dissipation_scale,
    feasible_rate,
    inaccurate_hint,
    infeasible_or_raise,
    largest_ok,
    lmi_data,
    lmi_design,
    log_bisect,
    options_for_solver,
    rate_range,
    status_ok,
)
from lyapforce.spec import MAGNITUDE_MAX, DesignSpec, GainLimits, Gains, PlantBounds, Range
from lyapforce.status import solver_status_text
from lyapforce.tolerances import (
    SYNTHESIS_ACTIVE_LIMIT_RTOL,
    SYNTHESIS_BISECTION_RTOL,
    SYNTHESIS_DIAGNOSE_MARGIN,
    SYNTHESIS_LMI_MARGIN,
)

__all__ = [
    "OBJECTIVE",
    "REPAIR_DISTANCE",
    "RATE_BACKOFF",
    "SolveStats",
    "TuneResult",
    "GainChange",
    "RepairResult",
    "tune",
    "repair",
    "relative_changes",
]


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


def _stats(cnt: SolveCounter, t0: float) -> SolveStats:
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


def _diagnose(cnt: SolveCounter, bounds: PlantBounds, limits: GainLimits, gamma: float, rho: float | None) -> InfeasibleError:
    """Find what blocks the design and what to relax; return the InfeasibleError to raise.

    Tried in turn: (1) the design margin — is the problem feasible with the much smaller
    margin SYNTHESIS_DIAGNOSE_MARGIN, with gains that pass the numpy certificate? Then the
    limits do admit certified gains, only not with the room ε the design demands; (2) a fixed
    ``design.rho`` — is it feasible with ρ free, and for which ρ? (3) each limit (and γ)
    relaxed alone, up to x1000, bisected to the smallest relaxation that works.
    """

    def least_demanding(lim: GainLimits, gam: float, r: float | None, eps: float = EPS) -> tuple[bool, SDPProblem, SDPSolution]:
        # at a fixed ρ the least demanding rate is the smallest one (42) has to allow
        return feasible_rate(lmi_design(bounds, lim, gam, eps=eps), cnt, rate_range(lim)[0], r)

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
                f"ε = {EPS:g} (tune and repair require every matrix inequality of (38), (40) as "
                "M ⪰ ε·Diag(M), so that the numeric certificate passes robustly)."
            )
            blocking.append("design margin ε")
    # (2) a fixed design.rho
    if rho is not None and feasible(limits, gamma, None):
        lo, _ = rate_range(limits)
        r_min = RHO_PER_RATE * lo

        def ok_r(r: float) -> bool:
            return feasible(limits, gamma, r)

        r_max = largest_ok(ok_r, r_min, 2.0 * r_min, 1e-3) if ok_r(r_min) else r_min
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
                f = log_bisect(lambda f, _r=relax: not feasible(*_r(f)), 1.0, top, 1e-2)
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
    backend = backend_for(solver, backend)
    cnt = SolveCounter(solver=solver, options=options_for_solver(solver, solver_options), backend=backend)
    d = lmi_design(bounds, limits, gamma)
    w_lo, w_hi = rate_range(limits)
    fixed = design.rho
    if fixed is not None:
        w_hi = min(w_hi, fixed / RHO_PER_RATE)
        if w_hi < w_lo:
            raise InfeasibleError(
                f"design.rho = {fixed:g} 1/s is below the smallest force-loop rate the limits allow "
                f"(k_I/(1+k_F) >= {w_lo:.4g} 1/s), so (42) cannot hold.",
                blocking=("design.rho", "limits.ki.min", "limits.kf.max"),
                suggestion="Raise design.rho, lower limits.ki.min or raise limits.kf.max.",
            )

    def ok_rate(w: float) -> bool:
        return feasible_rate(d, cnt, w, fixed)[0]

    def diagnose() -> InfeasibleError:
        return _diagnose(cnt, bounds, limits, gamma, fixed)

    # ---- stage (i): the largest certified rate ω*
    if not feasible_rate(d, cnt, w_lo, fixed, strict=True)[0]:
        raise infeasible_or_raise(cnt, diagnose)
    capped = ok_rate(w_hi)  # ω* set by the limits (or the fixed ρ), not by (41)/(43)
    w_star = w_hi if capped else log_bisect(ok_rate, w_lo, w_hi, SYNTHESIS_BISECTION_RTOL)

    # ---- stage (ii): at ω = (1 − δ) ω*, the ρ with the largest dissipation margin. When the
    # limits (or a fixed ρ) cap ω*, the certificate has room left at ω* and nothing is given up.
    w = w_star if capped else max(w_lo, (1.0 - rb) * w_star)
    rho_lo = RHO_PER_RATE * w
    if fixed is not None:
        rho_lo = rho_hi = fixed
    else:

        def ok_rho(r: float) -> bool:
            sol = _conic.solve_sdp(SDPProblem("feasible", d, lmi_data(d, r), omega=w), cnt)
            return status_ok(sol.status, cnt, f"testing ρ = {r:.6g} 1/s", strict=False)

        top = RHO_PER_RATE * w_star * 1.01
        rho_hi = max(largest_ok(ok_rho, rho_lo, top, SYNTHESIS_BISECTION_RTOL), rho_lo)

    # normalise the objective LMI so that t is O(1)
    diss_scale = dissipation_scale(d, math.sqrt(rho_lo * rho_hi))

    def sdp_at(r: float, kind: str = "dissipation", t_min: float = 0.0) -> SDPProblem:
        return SDPProblem(kind, d, lmi_data(d, r, diss_scale), omega=w, t_min=t_min)

    def diss(r: float) -> float:
        sol = _conic.solve_sdp(sdp_at(r), cnt)
        ok = status_ok(sol.status, cnt, f"maximising the dissipation margin at ρ = {r:.6g} 1/s", strict=False)
        return float(sol.t) if ok and sol.t is not None else -np.inf

    rho_best, t_best = _golden_max(diss, rho_lo, rho_hi, 9, 20)
    if not np.isfinite(t_best):
        raise infeasible_or_raise(cnt, diagnose)

    # ---- stage (iii): smallest k_F at that ρ, keeping the margin (to 1e-6, relative)
    sol = _conic.solve_sdp(sdp_at(rho_best, "min_kf", t_best - 1e-6 * abs(t_best)), cnt)
    if sol.status in SOLVED:
        status_ok(sol.status, cnt, "minimising k_F")
    else:
        # stage (iii) failed (e.g. the margin constraint is infeasible to the solver's accuracy):
        # return the stage-(ii) gains, and say so
        note = (
            f"stage (iii) (smallest k_F at the margin) failed (the solver {solver_status_text(sol.status)}); the "
            "stage-(ii) gains (largest margin, k_F not minimised) are returned"
        )
        cnt.notes.append(note)
        warnings.warn(note + ".", SolverInaccurateWarning, stacklevel=2)
        sol = _conic.solve_sdp(sdp_at(rho_best), cnt)
        if not status_ok(sol.status, cnt, f"re-solving stage (ii) at ρ = {rho_best:.6g} 1/s"):
            raise SolverError(f"{solver} failed at the chosen ρ = {rho_best:g} 1/s ({solver_status_text(sol.status)}).")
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
    cnt: SolveCounter,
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
            + inaccurate_hint(cnt)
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
    backend = backend_for(solver, backend)
    cnt = SolveCounter(solver=solver, options=options_for_solver(solver, solver_options), backend=backend)
    before = check(g0, bounds, stiffness=kpair)
    # The γ-scaled window lies inside the nominal one ((41), (43) tighten as λ_M, Φ grow; (42)
    # does not involve them), so the ρ of the robust check certifies the nominal bounds too.
    robust_before = check(g0, _scaled(bounds, gam), stiffness=kpair) if gam > 1 else before
    nominal_at = check(g0, bounds, rho=robust_before.rho, stiffness=kpair) if gam > 1 else before
    if before.certified and robust_before.certified and nominal_at.certified and limits.contains(g0):
        return _repair_result(g0, g0, nominal_at, before, norm, gam, _stats(cnt, t0), False,
                              "already certified; nothing changed")
    d = lmi_design(bounds, limits, gam, center=g0.as_array())
    g0v = np.array([g0.kp, g0.kd, 1.0 + g0.kf, g0.ki])
    rel_b = -np.ones(4)
    rel_b[2] = 1.0 / g0v[2] - 1.0  # (1 + s x − k'_F0)/k'_F0
    rel = (d.scale / g0v, rel_b)

    def solve_at(r: float) -> SDPSolution:
        return _conic.solve_sdp(SDPProblem(norm, d, lmi_data(d, r), rel=rel), cnt)

    def diagnose() -> InfeasibleError:
        return _diagnose(cnt, bounds, limits, gam, None)

    # the ρ range where the limits admit certified gains: [ρ(ω_min), sup]
    w_lo, _ = rate_range(limits)
    rho_lo = RHO_PER_RATE * w_lo
    if not feasible_rate(d, cnt, w_lo, strict=True)[0]:
        raise infeasible_or_raise(cnt, diagnose)

    def ok_rho(r: float) -> bool:
        return status_ok(solve_at(r).status, cnt, f"testing ρ = {r:.6g} 1/s", strict=False)

    rho_hi = max(largest_ok(ok_rho, rho_lo, 2.0 * rho_lo, SYNTHESIS_BISECTION_RTOL), rho_lo)

    def neg_dist(r: float) -> float:
        sol = solve_at(r)
        ok = status_ok(sol.status, cnt, f"minimising the distance at ρ = {r:.6g} 1/s", strict=False)
        return -float(sol.value) if ok and sol.value is not None else -np.inf

    n_grid = int(min(41, max(9, 4 * math.log10(rho_hi / rho_lo) + 5)))
    rho_best, v = _golden_max(neg_dist, rho_lo, rho_hi, n_grid, 25)
    if not np.isfinite(v):
        raise infeasible_or_raise(cnt, diagnose)
    sol = solve_at(rho_best)
    if not status_ok(sol.status, cnt, f"minimising the distance at the chosen ρ = {rho_best:.6g} 1/s"):
        raise SolverError(f"{solver} found no repair at the chosen ρ = {rho_best:g} 1/s ({solver_status_text(sol.status)}).")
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
            + inaccurate_hint(cnt)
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
