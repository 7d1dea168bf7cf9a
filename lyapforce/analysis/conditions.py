"""The derived stability conditions (41)–(43) as numbers: ρ window, slacks, margins, certificate.

Everything here is numpy. The closed forms — the ρ window, the slack of each condition and
the 2×2 blocks behind (38) and (40) — are **not typed in**: they are the lambdified results
of :func:`lyapforce.derivation.results.numeric_forms`, i.e. of the sympy derivation; the window ends,
the stiffness range, the rule for a missing λ_m, the inertia samples and F₀ (for the decay
rate) are those of :mod:`lyapforce.analysis.closedloop`. What this module adds is the choice of ρ, the
margins, and the numeric certificate.

The conditions, as the symbolic module derives them (with the two errata of the print:
``ρ² λ_M`` in (43), ``ṡ_n²`` in (36)/(38))::

    (41)  k_D − ρ λ_M − ρ Φ/2 > ρ k_D² / (4 k_P)      ⟺  Q38 ≻ 0          (−V̇ bound, (38))
    (42)  ρ (1 + k_F) > k_I                           ⟺  P40_s ≻ 0        (V, (40) block 2)
    (43)  k_P > ρ² λ_M                                ⟺  P40_xe(λ_M) ≻ 0  (V, (40) block 1)

so that ``ρ`` must lie in the window ``ρ_42 < ρ < min(ρ_41, ρ_43)``.

Verdict. A gain set is *certified* when, at the chosen ρ, the :class:`Certificate` — the
matrices of (40) at the worst-case inertia, the −V̇ bound matrix of (38) and the ṡ_n²
coefficient, with eigenvalues computed by :func:`numpy.linalg.eigvalsh` — passes
:func:`verify_certificate`. That check and nothing else decides "certified"; the window is
reported alongside. :func:`check_many` applies the same criterion to arrays of gain sets
with the closed-form eigenvalues of the Jacobi-scaled 2×2 blocks (the 6×6 matrices are
Kronecker products ``M ⊗ I₃``, whose eigenvalues are those of ``M``, each three times, and
whose Jacobi scaling is that of ``M`` ⊗ I₃).

Positive definiteness is tested on ``D^-1/2 M D^-1/2`` (``D = diag(M)``), which is unit-free:
see :func:`verify_certificate`. Consequently, "the ρ window is non-empty" and "certified"
agree except when the window is extremely narrow: at the rule's ρ the scaled smallest
eigenvalues are about half the relative slacks, so a window with ``ρ_upper/ρ_lower − 1`` above
~1e-8 is certified (tested with a margin of 1e-6).

Units: k_P N/m, k_D N·s/m, k_F 1, k_I 1/s, ρ 1/s, λ and Φ kg, k N/m.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lyapforce.analysis import closedloop
from lyapforce.analysis.closedloop import (
    LAMBDA_MIN_ASSUMED_NOTE,
    LINEAR_SAMPLES,
    StiffnessRange,
    inertia_range,
    inertia_samples,
    stiffness_range,
)
from lyapforce.analysis.grid import GainGrid
from lyapforce.errors import SpecError
from lyapforce.spec import Gains, PlantBounds
from lyapforce.tolerances import CERTIFICATE_EIG_RTOL

__all__ = [
    "EQUATIONS",
    "StiffnessLike",
    "ConditionResult",
    "Margins",
    "Certificate",
    "CheckResult",
    "CheckArrays",
    "DecayRate",
    "CertifiedRegion",
    "check",
    "check_many",
    "verify_certificate",
    "robustness_rho",
    "certificate_failures",
    "build_certificate",
    "jacobi_scaled",
    "linearized_decay_rate",
    "certified_region",
    "stiffness_pair",
]

#: The derived conditions, by the paper's equation numbers.
EQUATIONS: tuple[str, ...] = ("41", "42", "43")

#: A stiffness range as :data:`lyapforce.analysis.closedloop.StiffnessLike` (a
#: :class:`~lyapforce.analysis.closedloop.StiffnessRange`, an :class:`~lyapforce.spec.Environment`, a
#: pair ``(k_min, k_max)`` in N/m or one value), or ``None`` (per unit stiffness).
StiffnessLike = closedloop.StiffnessLike | None


# --------------------------------------------------------------------------- the symbolic forms
def _forms() -> Any:
    """The lambdified results of the sympy derivation (:func:`lyapforce.analysis.closedloop.forms`)."""
    return closedloop.forms()


def _sdot_coefficient_fn() -> Any:
    """``k (ρ k'_F − k_I)``, the ṡ_n² coefficient of (36)/(38), lambdified from the derivation."""
    return _forms().sdot_coefficient


def _scale(eq: str, *, rho: Any, kp: Any, kd: Any, kf: Any) -> Any:
    """Natural size of the gain side of each condition, for the relative slack.

    (41): k_D (its left side at ρ → 0), (42): ρ (1 + k_F) (its left side),
    (43): k_P (its left side). Each relative slack is then dimensionless and < 1.
    """
    if eq == "41":
        return kd
    if eq == "42":
        return rho * (1.0 + kf)
    return kp


# --------------------------------------------------------------------------- input checking
def _array(name: str, value: Any, *, allow_zero: bool = False) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise SpecError(name, f"expected a number or an array of numbers, got {value!r}.") from None
    bad = ~np.isfinite(a) | ((a < 0.0) if allow_zero else (a <= 0.0))
    if np.any(bad):
        idx = tuple(int(i) for i in np.argwhere(bad)[0]) if a.ndim else ()
        v = a[idx] if a.ndim else float(a)
        where = f" (first at index {idx})" if a.ndim else ""
        need = ">= 0" if allow_zero else "> 0"
        raise SpecError(name, f"must be finite and {need}; got {v!r}{where}.")
    return a


def stiffness_pair(stiffness: StiffnessLike) -> StiffnessRange | None:
    """Return the :class:`~lyapforce.analysis.closedloop.StiffnessRange` ``(k_min, k_max)``, or ``None``.

    :func:`lyapforce.analysis.closedloop.stiffness_range`, with ``None`` passed through (per unit
    stiffness).

    Parameters
    ----------
    stiffness : StiffnessRange, Environment, (float, float), float or None
        An environment (its ``stiffness_min``/``stiffness_max``), a pair in N/m, one value,
        or ``None``.

    Returns
    -------
    StiffnessRange or None

    Raises
    ------
    SpecError
        If a value is not finite and positive, or ``k_min > k_max``.
    """
    return None if stiffness is None else stiffness_range(stiffness)


def _check_bounds(lambda_max: Any, phi: Any, lambda_min: Any) -> tuple[np.ndarray, ...]:
    lM = _array("bounds.lambda_max", lambda_max)
    ph = _array("bounds.phi", phi, allow_zero=True)
    if lambda_min is None:
        return lM, ph, None  # type: ignore[return-value]
    lm = _array("bounds.lambda_min", lambda_min)
    if np.any(lm > lM):
        raise SpecError(
            "bounds.lambda_min",
            "λ_m exceeds λ_M; λ_m is the smallest eigenvalue of B, so it must be <= lambda_max.",
        )
    return lM, ph, lm


# --------------------------------------------------------------------------- 2x2 eigenvalues
def _eig2(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form eigenvalues ``(λ_min, λ_max)`` of symmetric 2×2 matrices ``[[a, b], [b, c]]``.

    ``λ_min`` is computed as ``det / λ_max`` when ``λ_max > 0`` (no cancellation).
    """
    m = 0.5 * (a + c)
    d = 0.5 * (a - c)
    r = np.sqrt(d * d + b * b)
    big = m + r
    small = np.divide(a * c - b * b, big, out=np.asarray(m - r, dtype=float), where=big > 0)
    return small, big


def _jacobi_min2(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """λ_min of the Jacobi-scaled 2×2 ``D^-1/2 [[a, b], [b, c]] D^-1/2``, ``D = diag(a, c)``.

    That matrix is ``[[1, t], [t, 1]]`` with ``t = b/√(ac)``, so ``λ_min = 1 − |t|``
    (unit-free). Where a diagonal entry is not positive the matrix is not positive definite
    and ``-inf`` is returned. ``√a·√c`` instead of ``√(ac)`` avoids overflow.
    """
    a, b, c = np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float), np.asarray(c, float))
    pos = (a > 0) & (c > 0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t = np.abs(b) / (np.sqrt(np.where(pos, a, 1.0)) * np.sqrt(np.where(pos, c, 1.0)))
    out = np.where(pos, 1.0 - t, -np.inf)
    return np.where(np.isnan(out), -np.inf, out)


def _jacobi_min2m(M: np.ndarray) -> np.ndarray:
    """:func:`_jacobi_min2` of ``M[..., 2, 2]`` (upper triangle used)."""
    return _jacobi_min2(M[..., 0, 0], M[..., 0, 1], M[..., 1, 1])


def _passes(scaled_min: np.ndarray, rtol: float) -> np.ndarray:
    """The certificate's test on the Jacobi-scaled matrix: ``λ_min(D^-1/2 M D^-1/2) >= rtol``."""
    return scaled_min >= rtol


def jacobi_scaled(M: np.ndarray) -> np.ndarray | None:
    """``D^-1/2 M D^-1/2`` with ``D = diag(M)``, or ``None`` when a diagonal entry is not > 0.

    A congruence, so it has the same inertia (positive definiteness) as ``M``; its diagonal is
    all ones, so its eigenvalues are unit-free and lie in ``[0, n]`` when ``M ⪰ 0``. This is
    the (near-optimal, van der Sluis) diagonal equilibration: the eigenvalue test on it does
    not depend on the units of the entries.

    Parameters
    ----------
    M : (n, n) ndarray
        A symmetric matrix.

    Returns
    -------
    (n, n) ndarray or None
    """
    M = np.asarray(M, dtype=float)
    d = np.diag(M)
    if not np.all(d > 0):
        return None
    s = 1.0 / np.sqrt(d)
    N = (s[:, None] * M) * s[None, :]
    return 0.5 * (N + N.T)


# --------------------------------------------------------------------------- core (vectorised)
def _rule_rho(lo: np.ndarray, u41: np.ndarray, u43: np.ndarray) -> np.ndarray:
    r"""The ρ maximising the smallest relative slack of (41)–(43).

    With the scales of :func:`_scale` the relative slacks are, in terms of the window ends,
    ``r41 = 1 − ρ/ρ_41``, ``r42 = 1 − ρ_42/ρ`` and ``r43 = 1 − (ρ/ρ_43)²`` (tested against
    the symbolic slacks). ``r42`` increases with ρ, the other two decrease, so the max–min
    sits where ``r42`` meets the smaller of them: ``ρ = min(√(ρ_42 ρ_41), ∛(ρ_42 ρ_43²))``.
    When the window is empty this is the ρ where the worst condition is least violated.
    """
    return np.minimum(np.sqrt(lo * u41), np.cbrt(lo * u43 * u43))


def _core(
    kp: np.ndarray,
    kd: np.ndarray,
    kf: np.ndarray,
    ki: np.ndarray,
    lM: np.ndarray,
    phi: np.ndarray,
    lm: np.ndarray | None,
    rho: np.ndarray | None,
    rtol: float,
) -> dict[str, Any]:
    nf = _forms()
    kw = dict(kp=kp, kd=kd, kf=kf, ki=ki, lambda_max=lM, phi=phi)
    shape = np.broadcast_shapes(kp.shape, kd.shape, kf.shape, ki.shape, lM.shape, phi.shape)
    if lm is not None:
        shape = np.broadcast_shapes(shape, lm.shape)
    if rho is not None:
        shape = np.broadcast_shapes(shape, rho.shape)

    def full(x: Any) -> np.ndarray:
        return np.broadcast_to(np.asarray(x, dtype=float), shape)

    lo, u41, u43 = (full(v) for v in closedloop.rho_window_ends(kp, kd, kf, ki, lM, phi))
    up = np.minimum(u41, u43)
    nonempty = lo < up
    r = full(_rule_rho(lo, u41, u43) if rho is None else rho)

    kw_r = dict(kw, rho=r)
    slack = {eq: full(nf.slack[eq](**kw_r)) for eq in EQUATIONS}
    rel = {eq: slack[eq] / _scale(eq, rho=r, kp=kp, kd=kd, kf=kf) for eq in EQUATIONS}

    Q = np.broadcast_to(nf.blocks["Q38"](rho=r, kp=kp, kd=kd, lambda_max=lM, phi=phi), shape + (2, 2))
    q11, q12, q22 = Q[..., 0, 0], Q[..., 0, 1], Q[..., 1, 1]
    q_min, q_max = _eig2(q11, q12, q22)
    # D⁻¹ Q D⁻¹ with D = diag(1, ρ): the (38) form in the coordinates (ẋ, ρe), both m/s.
    qs_min, _ = _eig2(q11, q12 / r, q22 / (r * r))
    # The verdict: Jacobi-scaled eigenvalues (unit-free), as in certificate_failures.
    ok = _passes(_jacobi_min2(q11, q12, q22), rtol)
    ok &= _passes(_jacobi_min2m(nf.blocks["P40_xe"](rho=r, kp=kp, beta=lM)), rtol)
    ok &= _passes(_jacobi_min2m(nf.blocks["P40_s"](rho=r, kf=kf, ki=ki)), rtol)
    if lm is not None:
        # redundant given the λ_M block (see Certificate); evaluated so that both agree
        ok &= _passes(_jacobi_min2m(nf.blocks["P40_xe"](rho=r, kp=kp, beta=lm)), rtol)
    # ṡ_n² coefficient per unit stiffness, k (ρ k'_F − k_I) / k.
    sdot = full(_sdot_coefficient_fn()(rho=r, kf=kf, ki=ki, k=1.0))
    ok &= sdot > 0

    # Robustness γ*: scale λ_M and Φ by γ. The slacks of the upper-bound conditions are
    # affine in (λ_M, Φ), hence in γ; the allowed γ shrinks as ρ grows, so γ* is its value
    # at ρ → ρ_42⁺: the root of s(γ) = s(0) + γ (s(1) − s(0)) at ρ = ρ_42.
    kw_lo = dict(kw, rho=lo)
    zero = np.zeros(shape)
    gamma = np.full(shape, np.inf)
    for eq in nf.rho_upper:
        s1 = full(nf.slack[eq](**kw_lo))
        s0 = full(nf.slack[eq](**dict(kw_lo, lambda_max=zero, phi=zero)))
        with np.errstate(divide="ignore", invalid="ignore"):
            g = np.where(s0 - s1 > 0, s0 / (s0 - s1), np.inf)
        g = np.where(s0 > 0, g, 0.0)
        gamma = np.minimum(gamma, g)
    return dict(
        shape=shape,
        lo=lo,
        u41=u41,
        u43=u43,
        up=up,
        nonempty=nonempty,
        rho=r,
        slack=slack,
        rel=rel,
        certified=ok,
        dissipation=q_min,
        dissipation_scaled=qs_min,
        robustness=gamma,
    )


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class ConditionResult:
    """One derived condition at the chosen ρ.

    Attributes
    ----------
    holds : bool
        The strict inequality holds (``slack > 0``).
    slack : float
        Left side minus right side of the condition written as ``lhs > rhs``, in the
        condition's own units ((41): N·s/m; (42): 1/s; (43): N/m).
    relative_slack : float
        ``slack`` divided by the gain side of the condition — k_D for (41),
        ρ(1 + k_F) for (42), k_P for (43): dimensionless, < 1, positive iff it holds.
    """

    holds: bool
    slack: float
    relative_slack: float


@dataclass(frozen=True)
class Margins:
    """How far a gain set is from losing its certificate.

    Attributes
    ----------
    dissipation : float
        μ, the smallest eigenvalue of the −V̇ bound matrix ``Q38 ⊗ I₃`` of (38) at the chosen
        ρ: ``−V̇ >= μ (|ẋ|² + |e|²)`` (plus the ṡ_n² term). Its units mix (N·s/m on the ẋ
        entry, N/(m·s) on the e entry), so compare it only between designs in the same units.
    dissipation_scaled : float
        ``λ_min(D⁻¹ Q38 D⁻¹)`` with ``D = diag(1, ρ)``: the same bound in the coordinates
        ``(ẋ, ρe)``, both m/s, so that ``−V̇ >= μ_s (|ẋ|² + ρ²|e|²)``; units N·s/m.
    robustness : float
        γ*, the supremum of the factors γ by which λ_M and Φ may **both** be multiplied with
        the ρ window still non-empty. ``γ* > 1`` iff the window at the nominal bounds is
        non-empty — which is when the gains are certified, except within the stated tolerance
        of the window's edges (see the module docstring); ``0`` when no γ works. Independent
        of ρ. The certificate at a γ-scaled bound must be evaluated at a ρ inside the scaled
        window (the rule's ρ at nominal bounds may lie outside it).
    """

    dissipation: float
    dissipation_scaled: float
    robustness: float


@dataclass(frozen=True, eq=False)
class Certificate:
    """The numeric certificate at the worst-case inertia, re-checkable by :func:`verify_certificate`.

    Attributes
    ----------
    rho : float
        The free parameter ρ of (29)–(30), 1/s.
    stiffness : tuple of float
        Stiffness values k (N/m) at which the k-scaled blocks are given; ``(1.0,)`` means
        "per unit stiffness" (positive definiteness does not depend on k > 0).
    matrices : dict of str to ndarray
        ``"P40_xe(lambda_max)"`` and, when λ_m is known, ``"P40_xe(lambda_min)"``: the 6×6
        ``[[βI, −ρβI], [−ρβI, k_P I]]`` of (40) at β = λ_M and β = λ_m (β ∈ (0, λ_M] is
        covered by the λ_M block alone, through the Schur complement
        ``k_P − ρ²β >= k_P − ρ²λ_M``; see Notes). ``"k*P40_s(k=...)"``: the 2×2 s-block of (40) times k,
        for each k. ``"Q38 (x) I3"``: the 6×6 −V̇ bound matrix of (38) at λ_M and Φ.
    sdot_coefficient : dict of str to float
        ``k (ρ k'_F − k_I)``, the ṡ_n² coefficient of (36)/(38), for each k (N/(m·s)).
    eigenvalues : dict of str to ndarray
        ``numpy.linalg.eigvalsh`` of each matrix, ascending (in the matrices' own units).
    rtol : float
        Threshold of the verdict: a matrix M passes when ``diag(M) > 0`` and the smallest
        eigenvalue of the Jacobi-scaled ``D^-1/2 M D^-1/2`` (``D = diag(M)``, unit diagonal,
        eigenvalues in [0, n] when M ⪰ 0) is ``>= rtol``
        (:data:`lyapforce.tolerances.CERTIFICATE_EIG_RTOL`; see :func:`verify_certificate`).
    scaled_eigenvalues : dict of str to ndarray
        ``numpy.linalg.eigvalsh`` of each Jacobi-scaled matrix, ascending (unit-free; empty
        array when a diagonal entry is not positive). These decide the verdict.

    Notes
    -----
    The block ``P40_xe(lambda_min)`` is **redundant** for positive definiteness: the Schur
    complement ``k_P − ρ²β`` of ``[[β, −ρβ], [−ρβ, k_P]]`` shrinks as β grows, so the λ_M
    block covers every β ∈ (0, λ_M]. It is kept because λ_m gives V's lower bound (its
    eigenvalues are reported). Under the Jacobi-scaled test the two cannot disagree: the
    scaled block is ``[[1, −ρ√(β/k_P)], [·, 1]]`` with smallest eigenvalue ``1 − ρ√(β/k_P)``,
    larger at β = λ_m than at β = λ_M.
    """

    rho: float
    stiffness: tuple[float, ...]
    matrices: dict[str, np.ndarray]
    sdot_coefficient: dict[str, float]
    eigenvalues: dict[str, np.ndarray]
    rtol: float = CERTIFICATE_EIG_RTOL
    scaled_eigenvalues: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class CheckResult:
    """Verdict on one gain set: window, slacks, margins, certificate.

    Attributes
    ----------
    certified : bool
        :func:`verify_certificate` passed at ``rho``. This, and nothing else, is the verdict.
    gains : Gains
        The gains checked.
    bounds : PlantBounds
        The bounds used (λ_M, Φ and, if known, λ_m).
    rho_interval : (float, float) or None
        The open window ``(ρ_42, min(ρ_41, ρ_43))`` of admissible ρ, 1/s; ``None`` when empty.
    rho : float
        The ρ at which slacks, margins and certificate are evaluated, 1/s.
    rho_rule : str
        ``"user"`` when given, else ``"max-min relative slack"`` (see :func:`check`).
    conditions : dict of str to ConditionResult
        Keyed by equation number ``"41"``, ``"42"``, ``"43"``.
    margins : Margins
        Dissipation and robustness margins.
    certificate : Certificate
        The matrices and eigenvalues behind the verdict.
    reason : str
        Why the certificate failed (empty when certified).
    """

    certified: bool
    gains: Gains
    bounds: PlantBounds
    rho_interval: tuple[float, float] | None
    rho: float
    rho_rule: str
    conditions: dict[str, ConditionResult]
    margins: Margins
    certificate: Certificate
    reason: str = ""


@dataclass(frozen=True, eq=False)
class CheckArrays:
    """Vectorised verdicts, one entry per gain set (see :func:`check_many`).

    Attributes
    ----------
    certified : ndarray of bool
        The certificate criterion of :func:`verify_certificate`, applied to the closed-form
        eigenvalues of the Jacobi-scaled 2×2 blocks.
    window_nonempty : ndarray of bool
        ``rho_lower < rho_upper``.
    rho_lower, rho_upper : ndarray
        Window ends ρ_42 and ``min(ρ_41, ρ_43)``, 1/s.
    rho : ndarray
        The ρ used (the rule of :func:`check` unless given), 1/s.
    slack, relative_slack : dict of str to ndarray
        Per condition, as in :class:`ConditionResult`.
    dissipation, dissipation_scaled, robustness : ndarray
        As in :class:`Margins`.
    """

    certified: np.ndarray
    window_nonempty: np.ndarray
    rho_lower: np.ndarray
    rho_upper: np.ndarray
    rho: np.ndarray
    slack: dict[str, np.ndarray]
    relative_slack: dict[str, np.ndarray]
    dissipation: np.ndarray
    dissipation_scaled: np.ndarray
    robustness: np.ndarray


# --------------------------------------------------------------------------- certificate
def build_certificate(
    gains: Gains,
    bounds: PlantBounds,
    rho: float,
    stiffness: StiffnessLike = None,
) -> Certificate:
    """Assemble the certificate matrices of (38) and (40) at ρ and compute their eigenvalues.

    Parameters
    ----------
    gains : Gains
        The gains.
    bounds : PlantBounds
        λ_M, Φ (and λ_m if known), kg.
    rho : float
        ρ > 0, 1/s.
    stiffness : Environment, (float, float) or None
        The stiffness range ``[k_min, k_max]``, N/m; ``None`` gives the k-scaled blocks per
        unit stiffness.

    Returns
    -------
    Certificate
    """
    rho = float(_array("rho", rho))
    nf = _forms()
    kpair = stiffness_pair(stiffness)
    ks: tuple[float, ...] = (1.0,) if kpair is None else tuple(sorted(set(kpair)))
    I3 = np.eye(3)
    mats: dict[str, np.ndarray] = {}
    betas = [("lambda_max", bounds.lambda_max)]
    if bounds.lambda_min is not None:
        betas.append(("lambda_min", bounds.lambda_min))
    for label, beta in betas:
        P2 = np.asarray(nf.blocks["P40_xe"](rho=rho, kp=gains.kp, beta=beta), dtype=float)
        mats[f"P40_xe({label})"] = np.kron(P2, I3)
    Ps = np.asarray(nf.blocks["P40_s"](rho=rho, kf=gains.kf, ki=gains.ki), dtype=float)
    sdot: dict[str, float] = {}
    fn = _sdot_coefficient_fn()
    for k in ks:
        mats[f"k*P40_s(k={k:g})"] = k * Ps
        sdot[f"k={k:g}"] = float(fn(rho=rho, kf=gains.kf, ki=gains.ki, k=k))
    Q = np.asarray(
        nf.blocks["Q38"](
            rho=rho, kp=gains.kp, kd=gains.kd, lambda_max=bounds.lambda_max, phi=bounds.phi
        ),
        dtype=float,
    )
    mats["Q38 (x) I3"] = np.kron(Q, I3)
    eigs = {name: np.linalg.eigvalsh(M) for name, M in mats.items()}
    scaled = {}
    for name, M in mats.items():
        N = jacobi_scaled(M)
        scaled[name] = np.linalg.eigvalsh(N) if N is not None else np.empty(0)
    return Certificate(
        rho=rho, stiffness=ks, matrices=mats, sdot_coefficient=sdot, eigenvalues=eigs, scaled_eigenvalues=scaled
    )


def certificate_failures(cert: Certificate) -> list[str]:
    """Re-check a certificate from its matrices; return what fails (empty list: it passes).

    Parameters
    ----------
    cert : Certificate
        The certificate. Its stored eigenvalues are ignored: they are recomputed here with
        :func:`numpy.linalg.eigvalsh` from the stored matrices.

    Returns
    -------
    list of str
        One human-readable line per failing item.
    """
    out: list[str] = []
    if not (math.isfinite(cert.rho) and cert.rho > 0):
        out.append(f"rho = {cert.rho!r} is not a positive number")
    for name, M in cert.matrices.items():
        M = np.asarray(M, dtype=float)
        if not np.all(np.isfinite(M)):
            out.append(f"{name} has non-finite entries")
            continue
        if not np.allclose(M, M.T, rtol=0.0, atol=cert.rtol * max(1.0, float(np.abs(M).max()))):
            out.append(f"{name} is not symmetric")
            continue
        N = jacobi_scaled(M)
        if N is None:
            dmin = float(np.diag(M).min())
            out.append(f"{name} is not positive definite: a diagonal entry is {dmin:.4g} <= 0")
            continue
        smin = float(np.linalg.eigvalsh(N)[0])
        if not smin >= cert.rtol:
            out.append(
                f"{name} is not positive definite with margin: λ_min(D^-1/2 M D^-1/2) = "
                f"{smin:.4g}, D = diag(M) (needs >= {cert.rtol:g})"
            )
    for name, c in cert.sdot_coefficient.items():
        if not (math.isfinite(c) and c > 0):
            out.append(f"ṡ_n² coefficient k(ρk'_F − k_I), k'_F = 1 + k_F, at {name} is {c:.4g}, not > 0")
    return out


def verify_certificate(cert: Certificate) -> bool:
    """Whether every certificate matrix is positive definite, re-checked in numpy.

    A matrix M passes when its diagonal is positive and the Jacobi-scaled matrix
    ``D^-1/2 M D^-1/2`` (``D = diag(M)``; see :func:`jacobi_scaled`) has smallest eigenvalue
    ``>= cert.rtol`` (``numpy.linalg.eigvalsh``, recomputed from the stored matrices); the
    ṡ_n² coefficient must be > 0. The scaling is a congruence, so it does not change positive
    definiteness, and its eigenvalues are unit-free: the verdict does not depend on the units
    of the gains and bounds, nor on how much the entries of a block differ in size (a plain
    ``λ_min >= rtol·max|λ|`` test would reject, e.g., ``[[λ_m, ·], [·, k_P]]`` with
    ``k_P/λ_m > 1/rtol`` although it is comfortably positive definite).

    Then V of (29)–(30) is positive definite for every B with eigenvalues in (0, λ_M] and
    ``V̇ <= −(ẋ, e)ᵀ (Q38 ⊗ I₃) (ẋ, e) − c (nᵀe)² <= 0`` by (38) for every B, C allowed by
    (28) and (37): negative *semi*-definite in z = (ẋ, e, s_n), since V̇ does not depend on
    s_n (convergence of s_n follows by LaSalle's invariance principle, as in the paper).

    Parameters
    ----------
    cert : Certificate
        The certificate to check.

    Returns
    -------
    bool
    """
    return not certificate_failures(cert)


# --------------------------------------------------------------------------- check
def _gains(gains: Any) -> Gains:
    if isinstance(gains, Gains):
        return gains
    if isinstance(gains, Mapping):
        return Gains(**gains)
    raise SpecError("gains", f"expected a Gains (kp, kd, kf, ki), got {type(gains).__name__}.")


def check(
    gains: Gains,
    bounds: PlantBounds,
    *,
    rho: float | None = None,
    stiffness: StiffnessLike = None,
) -> CheckResult:
    """Check one gain set against the derived conditions (41)–(43) and certify it.

    ρ rule. Unless ``rho`` is given, ρ is the one maximising the smallest relative slack
    (:class:`ConditionResult`) of (41)–(43). The relative slacks are
    ``1 − ρ/ρ_41``, ``1 − ρ_42/ρ`` and ``1 − (ρ/ρ_43)²``, so this ρ is
    ``min(√(ρ_42 ρ_41), ∛(ρ_42 ρ_43²))`` — a geometric centre of the window. If the window is
    empty the same rule gives the ρ of the least-violated worst condition (slacks reported
    there, ``certified = False``).

    Parameters
    ----------
    gains : Gains
        k_P (N/m), k_D (N·s/m), k_F (1), k_I (1/s).
    bounds : PlantBounds
        λ_M and Φ of (28), (37) (kg); λ_m if known (adds the β = λ_m block of (40)).
    rho : float, optional
        Use this ρ (1/s) instead of the rule.
    stiffness : Environment, (float, float) or None
        ``[k_min, k_max]`` (N/m) for the k-scaled blocks of the certificate.

    Returns
    -------
    CheckResult

    Raises
    ------
    SpecError
        For invalid gains, bounds, ρ or stiffness.

    Examples
    --------
    >>> from lyapforce import Gains, PlantBounds
    >>> r = check(Gains(kp=2000, kd=200, kf=1, ki=5), PlantBounds(lambda_max=6, phi=4))
    >>> r.certified, r.margins.robustness > 1
    (True, True)
    """
    g = _gains(gains)
    if not isinstance(bounds, PlantBounds):
        raise SpecError("bounds", f"expected a PlantBounds, got {type(bounds).__name__}.")
    r_in = None if rho is None else _array("rho", rho)
    kpair = stiffness_pair(stiffness)
    lm = None if bounds.lambda_min is None else np.asarray(bounds.lambda_min, dtype=float)
    with np.errstate(all="ignore"):  # overflow is detected below and reported as such
        c = _core(
            *(np.asarray(v, dtype=float) for v in (g.kp, g.kd, g.kf, g.ki)),
            np.asarray(bounds.lambda_max, dtype=float),
            np.asarray(bounds.phi, dtype=float),
            lm,
            r_in,
            CERTIFICATE_EIG_RTOL,
        )
    ends = {"ρ_42": float(c["lo"]), "ρ_41": float(c["u41"]), "ρ_43": float(c["u43"]), "ρ": float(c["rho"])}
    if not all(math.isfinite(v) and v > 0 for v in ends.values()):
        shown = ", ".join(f"{k} = {v:.4g}" for k, v in ends.items())
        raise SpecError(
            "gains",
            f"the ρ window cannot be computed in floating point ({shown} 1/s): the gains and bounds "
            "span too many orders of magnitude (overflow or underflow). Express them in other units "
            "(e.g. kN/m, ms) so that the values are nearer 1.",
        )
    r = float(c["rho"])
    conds = {
        eq: ConditionResult(
            holds=bool(c["slack"][eq] > 0),
            slack=float(c["slack"][eq]),
            relative_slack=float(c["rel"][eq]),
        )
        for eq in EQUATIONS
    }
    cert = build_certificate(g, bounds, r, kpair)
    failures = certificate_failures(cert)
    interval = (float(c["lo"]), float(c["up"])) if bool(c["nonempty"]) else None
    if failures:
        if interval is None:
            reason = (
                f"the ρ window is empty (ρ_42 = {float(c['lo']):.4g} >= "
                f"min(ρ_41, ρ_43) = {float(c['up']):.4g} 1/s); "
            )
        elif not (interval[0] < r < interval[1]):
            reason = f"ρ = {r:.4g} 1/s lies outside the window ({interval[0]:.4g}, {interval[1]:.4g}); "
        else:
            reason = ""
        reason += "; ".join(failures)
    else:
        reason = ""
    return CheckResult(
        certified=not failures,
        gains=g,
        bounds=bounds,
        rho_interval=interval,
        rho=r,
        rho_rule="max-min relative slack" if rho is None else "user",
        conditions=conds,
        margins=Margins(
            dissipation=float(c["dissipation"]),
            dissipation_scaled=float(c["dissipation_scaled"]),
            robustness=float(c["robustness"]),
        ),
        certificate=cert,
        reason=reason,
    )


#: Gain sets evaluated at once by :func:`check_many` (its default ``chunk``). Every closed form
#: allocates a few temporaries per set; in blocks of this size they stay at a few MB whatever
#: the input size and mostly in cache, where one 1e7-set pass allocates ~2.5 GB of them and
#: runs 2-3x slower (chunks of 1e4-2e4 were the fastest measured; see
#: benchmarks/bench_conditions.py).
CHECK_MANY_CHUNK = 20_000


def _chunks(shape: tuple[int, ...], chunk: int) -> Any:
    """Index tuples (of ints and one slice) that tile ``shape`` in blocks of <= ``chunk`` sets.

    Blocks run along the leading axis; when one slice ``[i]`` of it already holds more than
    ``chunk`` sets, each is tiled in turn along the next axis. Every index is a basic index, so
    the inputs' broadcast views are sliced without copying.
    """
    if not shape:
        yield ()
        return
    per = math.prod(shape[1:])
    if per <= chunk or len(shape) == 1:
        step = max(1, chunk // max(per, 1))
        for i in range(0, shape[0], step):
            yield (slice(i, min(i + step, shape[0])),)
        return
    for i in range(shape[0]):
        for rest in _chunks(shape[1:], chunk):
            yield (i, *rest)


#: The entries of :func:`_core`'s result that :class:`CheckArrays` holds.
_RESULT_KEYS = (
    "certified", "nonempty", "lo", "up", "rho", "slack", "rel",
    "dissipation", "dissipation_scaled", "robustness",
)


def _empty_like_result(v: Any, shape: tuple[int, ...]) -> Any:
    if isinstance(v, dict):
        return {eq: np.empty(shape, dtype=np.asarray(a).dtype) for eq, a in v.items()}
    return np.empty(shape, dtype=np.asarray(v).dtype)


def _check_arrays(c: Mapping[str, Any]) -> CheckArrays:
    return CheckArrays(
        certified=np.asarray(c["certified"]),
        window_nonempty=np.asarray(c["nonempty"]),
        rho_lower=c["lo"],
        rho_upper=c["up"],
        rho=c["rho"],
        slack=c["slack"],
        relative_slack=c["rel"],
        dissipation=np.asarray(c["dissipation"]),
        dissipation_scaled=np.asarray(c["dissipation_scaled"]),
        robustness=c["robustness"],
    )


def check_many(
    kp: Any,
    kd: Any,
    kf: Any,
    ki: Any,
    *,
    lambda_max: Any,
    phi: Any,
    lambda_min: Any = None,
    rho: Any = None,
    chunk: int | None = CHECK_MANY_CHUNK,
) -> CheckArrays:
    """Vectorised :func:`check` over arrays of gain sets (and bounds), broadcasting.

    The broadcast inputs are evaluated in blocks of at most ``chunk`` gain sets, each written
    into preallocated result arrays, so the working memory beyond the inputs and the results is
    bounded by the chunk and not by the input size. Every operation is elementwise, so the
    results do not depend on ``chunk`` (tested against ``chunk=None`` to 1e-15 relative).

    Parameters
    ----------
    kp, kd, kf, ki : array_like
        Gains (N/m, N·s/m, 1, 1/s); broadcast together.
    lambda_max, phi : array_like
        λ_M and Φ, kg.
    lambda_min : array_like, optional
        λ_m, kg (adds the β = λ_m block of (40)).
    rho : array_like, optional
        ρ per gain set, 1/s; default: the rule of :func:`check`.
    chunk : int or None
        Largest number of gain sets evaluated at once (default :data:`CHECK_MANY_CHUNK`);
        ``None`` evaluates everything in one pass.

    Returns
    -------
    CheckArrays

    Raises
    ------
    SpecError
        If any entry is negative, zero where it must be positive, or not finite (the message
        gives the first offending index), or λ_m > λ_M, or ``chunk`` is not a positive integer.
    """
    if chunk is not None and (isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1):
        raise SpecError("chunk", f"must be a positive integer or None; got {chunk!r}.")
    kp_ = _array("gains.kp", kp)
    kd_ = _array("gains.kd", kd)
    kf_ = _array("gains.kf", kf, allow_zero=True)
    ki_ = _array("gains.ki", ki)
    lM, ph, lm = _check_bounds(lambda_max, phi, lambda_min)
    r = None if rho is None else _array("rho", rho)
    inputs = [kp_, kd_, kf_, ki_, lM, ph] + [x for x in (lm, r) if x is not None]
    shape = np.broadcast_shapes(*(x.shape for x in inputs))
    size = math.prod(shape)
    if chunk is None or size <= chunk:
        with np.errstate(all="ignore"):  # overflowing entries give NaN/inf: not certified
            c = _core(kp_, kd_, kf_, ki_, lM, ph, lm, r, CERTIFICATE_EIG_RTOL)
        return _check_arrays(c)

    def view(x: np.ndarray | None) -> np.ndarray | None:
        return None if x is None else np.broadcast_to(x, shape)

    vkp, vkd, vkf, vki, vlM, vph, vlm, vr = (view(x) for x in (kp_, kd_, kf_, ki_, lM, ph, lm, r))
    out: dict[str, Any] | None = None
    for idx in _chunks(shape, chunk):
        with np.errstate(all="ignore"):
            c = _core(
                vkp[idx], vkd[idx], vkf[idx], vki[idx], vlM[idx], vph[idx],
                None if vlm is None else vlm[idx], None if vr is None else vr[idx],
                CERTIFICATE_EIG_RTOL,
            )
        if out is None:
            out = {k: _empty_like_result(v, shape) for k, v in c.items() if k in _RESULT_KEYS}
        for k, dst in out.items():
            if isinstance(dst, dict):
                for eq, a in dst.items():
                    a[idx] = c[k][eq]
            else:
                dst[idx] = c[k]
    assert out is not None  # size > chunk >= 1: at least one block
    return _check_arrays(out)


# --------------------------------------------------------------------------- linearised speed
@dataclass(frozen=True)
class DecayRate:
    """Worst-case decay rate of the linearised closed loop, **sampled** over B and k.

    Attributes
    ----------
    rate : float
        ``min over samples of −max Re λ(F₀(B, k))``, 1/s: every sampled linearised loop
        decays at least like ``exp(−rate·t)`` (negative: some sample is unstable).
    worst_inertia_eigenvalues : tuple of float
        Eigenvalues (kg) of the sampled B attaining it.
    worst_inertia_isotropic : bool
        Whether that B is isotropic (βI).
    worst_stiffness : float
        The k (N/m) attaining it.
    samples : int
        Number of (B, k) pairs evaluated.
    note : str
        How B was sampled (and, when λ_m was missing, that 1 % of λ_M stood in for it).
    """

    rate: float
    worst_inertia_eigenvalues: tuple[float, float, float]
    worst_inertia_isotropic: bool
    worst_stiffness: float
    samples: int
    note: str


def linearized_decay_rate(
    gains: Gains,
    bounds: PlantBounds,
    stiffness: StiffnessLike,
    *,
    n_isotropic: int = LINEAR_SAMPLES["n_isotropic"],
    n_random: int = LINEAR_SAMPLES["n_random"],
    n_stiffness: int = LINEAR_SAMPLES["n_stiffness"],
    seed: int = 0,
) -> DecayRate:
    """Worst-case decay rate of the closed loop (27) linearised at the equilibrium.

    At ẋ = 0 the Coriolis term vanishes (C is linear in ẋ), so the linearisation is
    ``ż = F₀ z`` with ``F₀ = [[−k_D B⁻¹, B⁻¹(k_P I + k'_F k nnᵀ), k_I k B⁻¹ n], [−I, 0, 0],
    [0ᵀ, nᵀ, 0]]`` (27) (:func:`lyapforce.analysis.closedloop.closed_loop_matrix`, from the
    derivation). The rate ``−max Re λ(F₀)`` is minimised over a **sample** of the box
    (:func:`lyapforce.analysis.closedloop.inertia_samples`): isotropic ``βI`` on a geometric grid of [λ_m, λ_M], the six aligned anisotropic
    vertices, random unaligned B (Haar rotations, eigenvalues at the extremes or uniform),
    times a geometric grid of k in [k_min, k_max]. Sampled, so an upper estimate of the true
    worst case. In stiff contact the slow normal pole is ≈ −k_I/(1 + k_F): that is the speed
    of the force loop.

    Parameters
    ----------
    gains : Gains
        The gains.
    bounds : PlantBounds
        λ_M and, if known, λ_m (kg). Without λ_m,
        :func:`lyapforce.analysis.closedloop.assumed_lambda_min` (1 % of λ_M) stands in (said in
        ``note``).
    stiffness : Environment or (float, float)
        ``[k_min, k_max]``, N/m.
    n_isotropic : int
        Points of the isotropic grid (>= 2).
    n_random : int
        Random unaligned inertias.
    n_stiffness : int
        Points of the stiffness grid.
    seed : int
        Seed of the random inertias.

    Returns
    -------
    DecayRate
    """
    g = _gains(gains)
    kpair = stiffness_pair(stiffness)
    if kpair is None:
        raise SpecError("stiffness", "the decay rate needs the stiffness range (k_min, k_max) in N/m.")
    lm, lM, assumed = inertia_range(bounds)
    note = (
        f"sampled: {max(int(n_isotropic), 2)} isotropic βI, 6 aligned vertices, "
        f"{int(n_random)} random B in [λ_m, λ_M]"
        if lM > lm
        else "λ_m = λ_M: only B = λ_M I"
    )
    if assumed:
        note += f"; {LAMBDA_MIN_ASSUMED_NOTE}"
    n = np.array([0.0, 0.0, 1.0])  # the rate does not depend on how B and n are rotated together
    Bs = np.array(inertia_samples(lm, lM, n, n_isotropic=n_isotropic, n_random=n_random, seed=seed))
    ks = np.unique(np.geomspace(kpair[0], kpair[1], max(int(n_stiffness), 1)))
    nb, nk = len(Bs), len(ks)
    F = closedloop.closed_loop_matrices(g, Bs[:, None], ks[None, :], n)  # F₀ of (27), (nb, nk, 7, 7)
    lam = np.linalg.eigvals(F.reshape(-1, 7, 7))
    worst = lam.real.max(axis=1)
    i = int(np.argmax(worst))
    ib, ik = divmod(i, nk)
    return DecayRate(
        rate=float(-worst[i]),
        worst_inertia_eigenvalues=tuple(float(v) for v in np.linalg.eigvalsh(Bs[ib])),  # type: ignore[arg-type]
        worst_inertia_isotropic=bool(np.ptp(np.linalg.eigvalsh(Bs[ib])) <= 1e-12 * lM),
        worst_stiffness=float(ks[ik]),
        samples=int(nb * nk),
        note=note,
    )


# --------------------------------------------------------------------------- region pictures
@dataclass(frozen=True, eq=False)
class CertifiedRegion:
    """The certified set in the (k_P, k_D) plane for fixed k_F, k_I and bounds.

    Attributes
    ----------
    grid : GainGrid
        The grid: axes k_P (N/m) and k_D (N·s/m), the fixed k_F and k_I.
    certified : ndarray of bool, shape ``grid.shape`` (n_kd, n_kp)
        :func:`check_many` verdict at each grid point (rows: k_D).
    robustness : ndarray, shape ``grid.shape``
        γ* at each grid point (``> 1`` exactly where the window is non-empty).
    bounds : PlantBounds
        The bounds used.
    """

    grid: GainGrid
    certified: np.ndarray
    robustness: np.ndarray
    bounds: PlantBounds

    @property
    def fraction(self) -> float:
        """Share of grid points that are certified."""
        return float(np.mean(self.certified))


def certified_region(grid: GainGrid, bounds: PlantBounds) -> CertifiedRegion:
    """Evaluate the certificate on a (k_P, k_D) grid: the data of a region picture.

    Parameters
    ----------
    grid : GainGrid
        The grid (e.g. :meth:`GainGrid.spaced <lyapforce.analysis.grid.GainGrid.spaced>`).
    bounds : PlantBounds
        λ_M, Φ (and λ_m), kg.

    Returns
    -------
    CertifiedRegion
    """
    res = check_many(
        grid.kp[None, :],
        grid.kd[:, None],
        grid.kf,
        grid.ki,
        lambda_max=bounds.lambda_max,
        phi=bounds.phi,
        lambda_min=bounds.lambda_min,
    )
    return CertifiedRegion(
        grid=grid,
        certified=np.array(res.certified),
        robustness=np.array(res.robustness),
        bounds=bounds,
    )


def robustness_rho(res: Any) -> float:
    """The ρ at which a check's robustness factor γ* is attained: ρ_42, the window's lower end, 1/s.

    γ* (:class:`~lyapforce.analysis.conditions.Margins`) is a supremum over ρ, not a value at the ρ the
    check used: as λ_M and Φ grow towards γ* times their values, the window of (41)-(43) shrinks
    to its lower end ρ_42, which does not depend on them.

    Parameters
    ----------
    res : CheckResult
        The check (:func:`lyapforce.analysis.conditions.check`).

    Returns
    -------
    float
    """
    g, b = res.gains, res.bounds
    return float(closedloop.rho_window_ends(g.kp, g.kd, g.kf, g.ki, b.lambda_max, b.phi)[0])
