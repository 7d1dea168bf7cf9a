"""The paper's closed loop as numbers: F₀ (27), P (30), V (29), x∞ (12), s_n (22), the ρ window.

One home for the numeric objects every analysis needs. Nothing here is typed in: each
matrix and value is a lambdified form of :func:`lyapforce.derivation.results.numeric_forms` (the sympy
derivation, lambdified once and cached), evaluated at numbers:

* :func:`closed_loop_matrix` — F₀, the matrix of (27) at the equilibrium (ẋ = 0, so C = 0);
  :func:`loop_rows` — the rows of ``B ẍ = H z`` behind it (F₀ = F_c + E₁ B⁻¹ H).
* :func:`lyapunov_matrix`, :func:`lyapunov_value` — P of (30) and V = ½ zᵀ P z of (29).
* :func:`equilibrium` — x∞ of (12); :func:`integral_state` — s_n of (22) from the force
  integral.
* :func:`rho_window_ends`, :func:`rho_window`, :func:`window_nonempty` — the window of ρ
  implied by (41)–(43) (with the erratum ``k_P > ρ² λ_M``).
* :func:`channel_polynomials`, :func:`hurwitz_determinants`, :func:`routh_margin`,
  :func:`routh_stiffness_limit` — the normal and tangential channels of F₀ at ``B = βI``:
  their characteristic polynomials, Hurwitz determinants, the Routh margin and the stiffness
  limit solved from it (beyond the paper).

and the inputs they share, validated in one place:

* :class:`StiffnessRange` and :func:`stiffness_range` — the one stiffness type;
* :func:`inertia_range` with :func:`assumed_lambda_min` — the one rule for a missing λ_m;
* :func:`inertia_samples` — the one sampler of the inertia box (37).

Imports flow one way: this module needs :mod:`lyapforce.spec` and :mod:`lyapforce.derivation.symbolic`
(imported on first use: sympy is slow to import); :mod:`lyapforce.analysis.conditions` and the
beyond-the-paper modules (``linear``, ``polytopic``, ``attraction``, ``sampled``) and
:mod:`lyapforce.simulation.simulate` import it.

Units: k_P N/m, k_D N·s/m, k_F 1, k_I 1/s, ρ 1/s, λ and B kg, k N/m, e m, ẋ m/s, s_n m·s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, NamedTuple

import numpy as np

from lyapforce.errors import SpecError
from lyapforce.spec import Environment, Gains, PlantBounds
from lyapforce.tolerances import LAMBDA_MIN_FALLBACK_FRACTION, LINEAR_SYMMETRY_RTOL

__all__ = [
    "StiffnessRange",
    "StiffnessLike",
    "InertiaRange",
    "LAMBDA_MIN_ASSUMED_NOTE",
    "stiffness_range",
    "assumed_lambda_min",
    "inertia_range",
    "inertia_samples",
    "LINEAR_SAMPLES",
    "unit_normal",
    "plane_frame",
    "inertia_matrix",
    "closed_loop_matrix",
    "closed_loop_matrices",
    "loop_rows",
    "open_loop_matrix",
    "lyapunov_matrix",
    "lyapunov_value",
    "EquilibriumInputs",
    "lyapunov_values",
    "equilibrium",
    "integral_state",
    "equilibrium_integral",
    "rho_window_ends",
    "rho_window",
    "window_nonempty",
    "channel_polynomials",
    "hurwitz_determinants",
    "routh_margin",
    "routh_stiffness_limit",
]


@lru_cache(maxsize=1)
def forms() -> Any:
    """The lambdified forms of the derivation (:func:`lyapforce.derivation.results.numeric_forms`)."""
    from lyapforce.derivation.results import (
        numeric_forms,  # the same function, without importing sympy
    )

    return numeric_forms()


# --------------------------------------------------------------------------- stiffness
class StiffnessRange(NamedTuple):
    """The environment stiffness range ``[k_min, k_max]`` of (8), N/m (``0 < k_min <= k_max``).

    A tuple, so ``k_min, k_max = stiffness_range(...)`` works.

    Attributes
    ----------
    k_min : float
        Smallest stiffness, N/m.
    k_max : float
        Largest stiffness, N/m.
    """

    k_min: float
    k_max: float


#: What every function taking a stiffness accepts: a :class:`StiffnessRange`, an
#: :class:`~lyapforce.spec.Environment` (its ``[stiffness_min, stiffness_max]``), a pair
#: ``(k_min, k_max)`` in N/m, or one stiffness in N/m. (``lyapforce.analysis.conditions`` also takes
#: ``None`` there: per unit stiffness.)
StiffnessLike = StiffnessRange | Environment | tuple[float, float] | Sequence[float] | float


def _positive(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise SpecError(name, f"expected a stiffness in N/m, got {value!r}.") from None
    if not (np.isfinite(v) and v > 0):
        raise SpecError(name, f"stiffness must be positive and finite N/m, got {value!r}.")
    return v


def stiffness_range(stiffness: StiffnessLike) -> StiffnessRange:
    """Return the :class:`StiffnessRange` of an environment, a pair or one number.

    Parameters
    ----------
    stiffness : StiffnessRange, Environment, (float, float) or float
        The environment stiffness range, N/m.

    Returns
    -------
    StiffnessRange
        ``0 < k_min <= k_max``.

    Raises
    ------
    SpecError
        If a value is not positive and finite, there are not two values, or
        ``k_min > k_max``.
    """
    if isinstance(stiffness, Environment):
        return StiffnessRange(float(stiffness.stiffness_min), float(stiffness.stiffness_max))  # type: ignore[arg-type]
    if isinstance(stiffness, int | float | np.floating | np.integer):
        k = _positive("stiffness", stiffness)
        return StiffnessRange(k, k)
    try:
        vals = list(stiffness)  # type: ignore[arg-type]
    except TypeError:
        raise SpecError("stiffness", f"expected (k_min, k_max) in N/m, got {stiffness!r}.") from None
    if len(vals) != 2:
        raise SpecError("stiffness", f"expected (k_min, k_max) in N/m, got {len(vals)} values.")
    lo = _positive("stiffness.k_min", vals[0])
    hi = _positive("stiffness.k_max", vals[1])
    if lo > hi:
        raise SpecError("stiffness.k_min", f"k_min = {lo!r} exceeds k_max = {hi!r}; swap them.")
    return StiffnessRange(lo, hi)


# --------------------------------------------------------------------------- inertia box (37)
#: What an output says when it relied on :func:`assumed_lambda_min`.
LAMBDA_MIN_ASSUMED_NOTE = f"λ_m not given: {LAMBDA_MIN_FALLBACK_FRACTION:.0%} of λ_M assumed"


class InertiaRange(NamedTuple):
    """The eigenvalue range of B of (37), ``λ_m I ⪯ B ⪯ λ_M I``.

    Attributes
    ----------
    lambda_min : float
        λ_m, kg (assumed by :func:`assumed_lambda_min` when ``assumed``).
    lambda_max : float
        λ_M, kg.
    assumed : bool
        λ_m was not given and :func:`assumed_lambda_min` stands in for it.
    """

    lambda_min: float
    lambda_max: float
    assumed: bool


def assumed_lambda_min(lambda_max: float) -> float:
    """The λ_m that stands in for a missing one: ``λ_M · LAMBDA_MIN_FALLBACK_FRACTION`` (1 %).

    Why this rule and not λ_m = λ_M. Every use of λ_m outside the certificate is a *box* of
    inertias to sample or to cover: the linearised verdict and decay rate (sampled worst
    case), the polytopic SDP (a proof over the box) and the sampled-data verdict. Each of
    those results holds for every B in the box it was computed on, hence for every B in a
    smaller box. λ_m = λ_M shrinks the box to the one point ``B = λ_M I``, so it would claim
    a worst case (or a proof) over inertias it never looked at, i.e. it overstates; a small
    λ_m makes the box larger than the truth whenever the true λ_m is above it, so the
    result is conservative there (a smaller rate, a harder SDP). 1 % is a guess, not a
    bound: a real arm's λ_m/λ_M can be smaller near a singularity, which is why every output
    that relied on this rule says so (:data:`LAMBDA_MIN_ASSUMED_NOTE`, a
    ``lambda_min_assumed`` flag). The certificate of (40)–(43) does not need λ_m at all:
    its β = λ_M block covers every β ∈ (0, λ_M] (see :class:`lyapforce.analysis.conditions.Certificate`).

    Parameters
    ----------
    lambda_max : float
        λ_M, kg.

    Returns
    -------
    float
        The assumed λ_m, kg.
    """
    return float(lambda_max) * LAMBDA_MIN_FALLBACK_FRACTION


def inertia_range(bounds: PlantBounds) -> InertiaRange:
    """Return ``(λ_m, λ_M, assumed)`` of (37) from plant bounds.

    Parameters
    ----------
    bounds : PlantBounds
        λ_M is required; a missing λ_m is replaced by :func:`assumed_lambda_min` and
        ``assumed`` is True.

    Returns
    -------
    InertiaRange
    """
    lam_max = float(bounds.lambda_max)
    if bounds.lambda_min is None:
        return InertiaRange(assumed_lambda_min(lam_max), lam_max, True)
    return InertiaRange(float(bounds.lambda_min), lam_max, False)


def unit_normal(normal: Any = None, stiffness: Any = None) -> np.ndarray:
    """The unit normal n: ``normal`` normalised, else the environment's, else ``(0, 0, 1)``.

    Parameters
    ----------
    normal : (3,) array, optional
        A non-zero vector.
    stiffness : Environment or anything, optional
        Used for its ``n`` when it is an Environment and ``normal`` is None.

    Returns
    -------
    (3,) ndarray
    """
    if normal is None:
        n = stiffness.n if isinstance(stiffness, Environment) else np.array([0.0, 0.0, 1.0])
    else:
        n = np.asarray(normal, dtype=float).reshape(-1)
        if n.shape != (3,) or not np.all(np.isfinite(n)) or np.linalg.norm(n) < 1e-12:
            raise SpecError("normal", f"expected a non-zero 3-vector, got {normal!r}.")
    return n / np.linalg.norm(n)


def plane_frame(n: np.ndarray) -> np.ndarray:
    """Rotation ``R = (p_1 p_2 n)`` of eq. (7) for a unit normal n.

    Parameters
    ----------
    n : (3,) ndarray
        Unit normal.

    Returns
    -------
    (3, 3) ndarray
    """
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    p1 = np.cross(n, a)
    p1 /= np.linalg.norm(p1)
    p2 = np.cross(n, p1)
    return np.column_stack([p1, p2, n])


def inertia_matrix(B: Any) -> np.ndarray:
    """Validate an inertia: a scalar β (meaning βI) or a symmetric positive definite 3×3, kg.

    Parameters
    ----------
    B : float or (3, 3) array
        The inertia, kg.

    Returns
    -------
    (3, 3) ndarray
    """
    Bm = np.asarray(B, dtype=float)
    if Bm.ndim == 0:
        beta = float(Bm)
        if math.isfinite(beta) and beta > 0:  # βI: symmetric and positive definite as built
            return beta * np.eye(3)
        Bm = beta * np.eye(3)
    if Bm.shape != (3, 3) or not np.all(np.isfinite(Bm)):
        raise SpecError("B", f"expected a scalar or a 3x3 inertia matrix, got shape {Bm.shape}.")
    if not np.abs(Bm - Bm.T).max() <= LINEAR_SYMMETRY_RTOL * np.abs(Bm).max():
        raise SpecError("B", "the inertia matrix must be symmetric, eq. (3a).")
    if np.linalg.eigvalsh(Bm)[0] <= 0:
        raise SpecError("B", "the inertia matrix must be positive definite, eq. (37).")
    return Bm


#: The one sample of (B, k) the linearised loop's searches evaluate by default: isotropic βI
#: on a grid of ``n_isotropic`` points, the six aligned vertices, ``n_random`` random unaligned
#: B, times a geometric grid of ``n_stiffness`` stiffnesses (7 × 73 = 511 pairs). The decay rate
#: (:func:`lyapforce.analysis.conditions.linearized_decay_rate`) and the stability verdict
#: (:func:`lyapforce.analysis.linear.linearized_verdict`) take it, so they report the same count.
LINEAR_SAMPLES = {"n_isotropic": 7, "n_random": 60, "n_stiffness": 7}


def inertia_samples(
    lambda_min: float,
    lambda_max: float,
    normal: Any = (0.0, 0.0, 1.0),
    *,
    n_isotropic: int = LINEAR_SAMPLES["n_isotropic"],
    n_random: int = LINEAR_SAMPLES["n_random"],
    seed: int = 0,
) -> list[np.ndarray]:
    """Inertias within ``λ_m I ⪯ B ⪯ λ_M I`` (37) to evaluate the linearised loop on.

    Parameters
    ----------
    lambda_min, lambda_max : float
        Eigenvalue bounds of B, kg.
    normal : (3,) array
        The plane normal; the aligned vertices are diagonal in the frame ``(p_1, p_2, n)``.
    n_isotropic : int
        Number of isotropic ``βI`` on a geometric grid from λ_m to λ_M (at least 2).
    n_random : int
        Number of random unaligned inertias ``Q diag(b) Qᵀ`` (Haar Q; every other one with
        eigenvalues at the extremes λ_m, λ_M, the others uniform in between).
    seed : int
        Seed of the random inertias.

    Returns
    -------
    list of (3, 3) ndarray
        Isotropic grid, then (when ``λ_m < λ_M``) the 6 non-isotropic aligned vertices and
        the random ones.
    """
    lo, hi = float(lambda_min), float(lambda_max)
    out = [b * np.eye(3) for b in np.geomspace(lo, hi, max(int(n_isotropic), 2))]
    if not hi > lo:
        return out
    R = plane_frame(unit_normal(normal))
    for bits in range(1, 7):  # 0 and 7 are the isotropic vertices
        b = [hi if (bits >> i) & 1 else lo for i in range(3)]
        out.append(R @ np.diag(b) @ R.T)
    rng = np.random.default_rng(seed)
    for i in range(int(n_random)):
        Q, r = np.linalg.qr(rng.normal(size=(3, 3)))
        Q = Q * np.sign(np.diag(r))
        b = rng.choice([lo, hi], size=3) if i % 2 == 0 else rng.uniform(lo, hi, size=3)
        out.append(Q @ np.diag(b) @ Q.T)
    return out


# --------------------------------------------------------------------------- F0 (27)
def _gain_kw(gains: Gains) -> dict[str, float]:
    return {"kp": gains.kp, "kd": gains.kd, "kf": gains.kf, "ki": gains.ki}


def closed_loop_matrices(gains: Gains, B: Any, stiffness: Any, normal: Any = (0.0, 0.0, 1.0)) -> np.ndarray:
    """F₀ for stacks of inertias and stiffnesses (no validation of B; broadcasting).

    Parameters
    ----------
    gains : Gains
        k_P (N/m), k_D (N s/m), k_F (1), k_I (1/s).
    B : (..., 3, 3) array
        Symmetric positive definite inertias, kg.
    stiffness : array_like
        k, N/m, broadcast against the leading axes of B.
    normal : (3,) array
        Unit normal n (normalised here).

    Returns
    -------
    (..., 7, 7) ndarray
    """
    Binv = np.linalg.inv(np.asarray(B, dtype=float))
    return forms()["F0"](**_gain_kw(gains), Binv=Binv, k=np.asarray(stiffness, dtype=float), n=unit_normal(normal))


def closed_loop_matrix(gains: Gains, B: Any, stiffness: float, normal: Any = (0.0, 0.0, 1.0)) -> np.ndarray:
    r"""Linearised closed-loop matrix ``F₀(B, k)``: eq. (27) at ``ẋ = 0`` (``C = 0``).

    .. math::

        F_0 = \begin{pmatrix} -k_D B^{-1} & B^{-1}(k_P I + k'_F k n n^T) & k_I k B^{-1} n \\
        -I & 0 & 0 \\ 0^T & n^T & 0 \end{pmatrix}

    (the derivation's F with ``C = 0``; ``k'_F = 1 + k_F``).

    Parameters
    ----------
    gains : Gains
        k_P (N/m), k_D (N s/m), k_F (1), k_I (1/s).
    B : float or (3, 3) array
        Operational-space inertia at the equilibrium, kg (a scalar means ``βI``).
    stiffness : float
        Environment stiffness k, N/m.
    normal : (3,) array
        Unit normal n of the plane (normalised here).

    Returns
    -------
    (7, 7) ndarray
        ``F₀`` acting on ``z = (ẋ, e, s_n)``.
    """
    return closed_loop_matrices(gains, inertia_matrix(B), float(stiffness), normal)


def loop_rows(kp: float, kd: float, kf: float, ki: float, stiffness: Any, normal: Any = (0.0, 0.0, 1.0)) -> np.ndarray:
    """``H`` of ``B ẍ = H z`` at ``ẋ = 0`` (27), so that ``F₀ = F_c + E₁ B⁻¹ H``.

    ``H = [−k_D I, k_P I + k'_F k n nᵀ, k_I k n]``: the first three rows of F₀ at ``B⁻¹ = I``.
    With every gain 0 it is the contact force alone, ``[0, k n nᵀ, 0]``.

    Parameters
    ----------
    kp, kd, kf, ki : float
        Gains, N/m, N s/m, 1, 1/s (0 allowed).
    stiffness : array_like
        k, N/m.
    normal : (3,) array
        Unit normal n.

    Returns
    -------
    (..., 3, 7) ndarray
    """
    F = forms()["F0"](kp=kp, kd=kd, kf=kf, ki=ki, Binv=np.eye(3), k=np.asarray(stiffness, dtype=float),
                      n=unit_normal(normal))
    return F[..., :3, :]


def open_loop_matrix(B: Any, stiffness: float, normal: Any = (0.0, 0.0, 1.0)) -> np.ndarray:
    """F₀ of (27) with every gain zero: the arm on the elastic contact alone.

    ``[[0, k B⁻¹ n nᵀ, 0], [−I, 0, 0], [0ᵀ, nᵀ, 0]]``: the contact force (6)/(8) and the
    coordinate rates ``ė = −ẋ`` (21), ``ṡ_n = nᵀe`` (24). What the digital controller adds
    to it is ``E₁ B⁻¹ (H − H₀)`` (:func:`loop_rows`).

    Parameters
    ----------
    B : float or (3, 3) array
        Inertia at the equilibrium, kg.
    stiffness : float
        k, N/m.
    normal : (3,) array
        Unit normal n.

    Returns
    -------
    (7, 7) ndarray
    """
    Binv = np.linalg.inv(inertia_matrix(B))
    Fc, H0 = contact_parts(float(stiffness), tuple(float(v) for v in unit_normal(normal)))
    F = Fc.copy()
    F[:3] += Binv @ H0  # F₀ = F_c + E₁ B⁻¹ H₀ (loop_rows): B⁻¹ enters (27) only there
    return F


@lru_cache(maxsize=512)
def contact_parts(stiffness: float, normal: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    """``F_c`` (F₀ of (27) at B⁻¹ = 0, every gain 0) and ``H₀`` (:func:`loop_rows`, every gain 0).

    ``open_loop_matrix(B, k, n) = F_c + E₁ B⁻¹ H₀``: both parts are evaluated once per ``(k, n)``
    from the generated F₀, so a scan over inertias at one stiffness evaluates the form twice,
    not once per inertia. Read-only arrays (cached).

    Parameters
    ----------
    stiffness : float
        k, N/m.
    normal : tuple of 3 float
        Unit normal n.

    Returns
    -------
    F_c : (7, 7) ndarray
    H_0 : (3, 7) ndarray
    """
    n = np.array(normal, dtype=float)
    Fc = forms()["F0"](kp=0.0, kd=0.0, kf=0.0, ki=0.0, Binv=np.zeros((3, 3)), k=stiffness, n=n)
    H0 = np.array(loop_rows(0.0, 0.0, 0.0, 0.0, stiffness, n))
    Fc.setflags(write=False)
    H0.setflags(write=False)
    return Fc, H0


# --------------------------------------------------------------------------- P (30), V (29)
def lyapunov_matrix(gains: Gains, B: Any, stiffness: float, rho: float, normal: Any = (0.0, 0.0, 1.0)) -> np.ndarray:
    """The paper's Lyapunov matrix P, eq. (30), on ``z = (ẋ, e, s_n)``.

    Parameters
    ----------
    gains : Gains
        Controller gains.
    B : float or (3, 3) array
        Inertia B(x), kg (a scalar means βI).
    stiffness : float
        k, N/m.
    rho : float
        ρ, 1/s.
    normal : (3,) array
        Unit normal n.

    Returns
    -------
    (7, 7) ndarray
        ``P`` with ``V = ½ zᵀ P z`` (29).
    """
    Bm = np.asarray(B, dtype=float)
    Bm = float(Bm) * np.eye(3) if Bm.ndim == 0 else Bm
    return forms()["P"](**_gain_kw(gains), B=Bm, k=float(stiffness), rho=float(rho), n=unit_normal(normal))


def lyapunov_value(
    gains: Gains, B: Any, stiffness: Any, rho: float, z: Any, normal: Any = (0.0, 0.0, 1.0)
) -> Any:
    """``V = ½ zᵀ P z``, eqs. (29)–(30), for one state or a stack (broadcasting).

    Parameters
    ----------
    gains : Gains
        Controller gains.
    B : float, (m, m) or (N, m, m) array
        Inertia at the current x, kg (a scalar means βI); m = 3, or m = 6 for the whole arm in
        x = (p, L·φ) (then P is the m = 6 form ``"P6"`` of
        :func:`lyapforce.derivation.general.derive_general`).
    stiffness : float
        k, N/m.
    rho : float
        ρ, 1/s.
    z : (2m + 1,) or (N, 2m + 1) array
        ``(ẋ, e, s_n)``: m/s, m, m·s (7 entries, or 13 for m = 6).
    normal : (3,) array
        Unit normal n (for m = 6 its position part n_p: n = (n_p, 0)).

    Returns
    -------
    float or (N,) ndarray
        V, J.
    """
    zz = np.asarray(z, dtype=float)
    if zz.shape[-1:] not in ((7,), (13,)):
        raise SpecError("z", f"expected z = (ẋ, e, s_n) with 7 (m = 3) or 13 (m = 6) entries, got shape {zz.shape}.")
    m = (zz.shape[-1] - 1) // 2
    Bm = np.asarray(B, dtype=float)
    Bm = float(Bm) * np.eye(m) if Bm.ndim == 0 else Bm
    if Bm.shape[-2:] != (m, m):
        raise SpecError("B", f"z has {2 * m + 1} entries, so B must be {m}×{m}; got shape {Bm.shape}.")
    if m == 6:
        P = forms()["P6"](**_gain_kw(gains), B6=Bm, k=stiffness, rho=float(rho), n=unit_normal(normal))
        V = 0.5 * np.einsum("...i,...ij,...j->...", zz, P, zz)
    else:
        V = forms()["V"](**_gain_kw(gains), B=Bm, k=stiffness, rho=float(rho), n=unit_normal(normal),
                         xdot=zz[..., :3], e=zz[..., 3:6], s_n=zz[..., 6])
    return float(V) if np.ndim(V) == 0 else V


def equilibrium(n: Any, x0: Any, k: float, x_d: Any, f_dn: float) -> tuple[np.ndarray, np.ndarray]:
    r"""Equilibrium of the closed loop, eqs. (12)-(14).

    .. math::

        x_\infty = K^- (f_d + K x_0) + (I - K^- K) x_d
                 = n f_{dn}/k + n n^T x_0 + (I - n n^T) x_d, \qquad f_\infty = f_d .

    Parameters
    ----------
    n : (3,) array
        Unit normal of the plane (into the environment).
    x0 : (3,) array
        A point of the undeformed plane, m.
    k : float
        Stiffness, N/m.
    x_d : (3,) or (N, 3) array
        Position set point, m.
    f_dn : float
        Desired normal force, N (``f_d = f_dn n``).

    Returns
    -------
    x_inf, f_inf : (3,) or (N, 3) arrays
    """
    nv = unit_normal(n)
    x_inf = forms()["x_inf"](n=nv, x0=x0, k=k, x_d=x_d, f_dn=f_dn)
    return x_inf, f_dn * nv


def integral_state(
    gains: Gains, force_integral: Any, *, n: Any, x0: Any, k: float, x_d: Any, f_dn: float
) -> Any:
    r"""``s_n`` of (22) from the force integral ``w = ∫₀ᵗ Δf dτ`` of (16), m·s.

    .. math::

        s_n = n^T\big(K^- w - K^- d / k_I\big), \qquad d = K_P K^-(f_d + K(x_0 - x_d))\ (19).

    Parameters
    ----------
    gains : Gains
        Controller gains (k_P, k_I).
    force_integral : (3,) or (N, 3) array
        ``w``, N·s (zero when the integral starts now).
    n, x0 : (3,) arrays
        The plane (unit normal, point), m.
    k : float
        Stiffness, N/m.
    x_d : (3,) or (N, 3) array
        Position set point, m.
    f_dn : float
        Desired normal force, N.

    Returns
    -------
    float or (N,) ndarray
    """
    s = forms()["s_n"](kp=gains.kp, ki=gains.ki, w=force_integral, n=unit_normal(n), x0=x0, k=k,
                       x_d=x_d, f_dn=f_dn)
    return float(s) if s.ndim == 0 else s


def equilibrium_integral(gains: Gains, *, n: Any, x0: Any, k: float, x_d: Any, f_dn: float) -> np.ndarray:
    r"""The force integral ``w∞ = n ω∞`` of (16) at the equilibrium (12), N·s.

    .. math:: \omega_\infty = \frac{k_P}{k_I k}\big(f_{dn} + k\, n^T (x_0 - x_d)\big),

    where ``s_n`` of (22) is zero (:func:`integral_state` of it vanishes).

    Parameters
    ----------
    gains : Gains
        Controller gains (k_P, k_I).
    n, x0 : (3,) arrays
        The plane (unit normal, point), m.
    k : float
        Stiffness, N/m.
    x_d : (3,) array
        Position set point, m.
    f_dn : float
        Desired normal force, N.

    Returns
    -------
    (3,) ndarray
    """
    nv = unit_normal(n)
    om = forms()["omega_inf"](kp=gains.kp, ki=gains.ki, n=nv, x0=x0, k=k, x_d=x_d, f_dn=f_dn)
    return np.asarray(om)[..., None] * nv


@dataclass(frozen=True)
class EquilibriumInputs:
    """The contact and the set points that fix the equilibrium (12): the inputs of :func:`equilibrium`.

    Parameters
    ----------
    n : (3,) array
        Unit normal of the plane (into the environment).
    x0 : (3,) array
        A point of the undeformed plane, m.
    k : float
        Stiffness, N/m.
    x_d : (3,) or (N, 3) array
        Position set point, m (per sample, when it changes during a run).
    f_dn : float
        Desired normal force, N (``f_d = f_dn n``).
    """

    n: Any
    x0: Any
    k: float
    x_d: Any
    f_dn: float


def lyapunov_values(
    B: Any,
    xdot: Any,
    x: Any,
    force_integral: Any,
    *,
    gains: Gains,
    rho: float,
    at: EquilibriumInputs,
) -> np.ndarray:
    """The Lyapunov function (29)–(30) along a trajectory.

    ``V = ½ zᵀ P z`` with ``z = (ẋ, e, s_n)``, ``e = x∞ − x`` (17) with x∞ of (12) and s_n
    of (22) (:func:`integral_state`).

    For the whole arm (m = 6, x = (p, L·φ), n = (n_p, 0)) the derivation at m = 6
    (:func:`lyapforce.derivation.general.derive_general`) proves that x∞'s last three
    coordinates are x_d's (``12_orientation``) and that s_n is the m = 3 s_n of the position
    components (``22_position``); those are used here, with P of (30) at m = 6.

    Parameters
    ----------
    B : (N, m, m) array
        Operational-space inertia along the run, kg (m = 3, or 6 for the whole arm).
    xdot, x : (N, m) arrays
        Velocity (m/s) and position (m).
    force_integral : (N, m) array
        ``∫ (f_d − f) dt``, N s.
    gains : Gains
        The controller's gains.
    rho : float
        ρ of the certificate, 1/s.
    at : EquilibriumInputs
        The plane (n, x0: for m = 6 their position parts n_p, x0), the stiffness k and the set
        points (x_d of m coordinates, f_dn) of the run.

    Returns
    -------
    (N,) array
        V, J.
    """
    x = np.asarray(x, dtype=float)
    x_d = np.broadcast_to(np.asarray(at.x_d, dtype=float), x.shape)
    w = np.asarray(force_integral, dtype=float)
    n, x0, k, f_dn = at.n, at.x0, at.k, at.f_dn
    x_inf, _ = equilibrium(n, x0, k, x_d[..., :3], f_dn)
    if x.shape[-1] == 6:
        x_inf = np.concatenate([x_inf, x_d[..., 3:]], axis=-1)
    s_n = integral_state(gains, w[..., :3], n=n, x0=x0, k=k, x_d=x_d[..., :3], f_dn=f_dn)
    z = np.concatenate([np.asarray(xdot, dtype=float), x_inf - x, np.asarray(s_n)[..., None]], axis=-1)
    return np.asarray(lyapunov_value(gains, B, k, rho, z, n))


# --------------------------------------------------------------------------- ρ window (41)-(43)
def rho_window_ends(
    kp: Any, kd: Any, kf: Any, ki: Any, lambda_max: Any, phi: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ends ``(ρ_42, ρ_41, ρ_43)`` of the window of (41)–(43), 1/s (vectorised).

    ``ρ_42 = k_I/(1 + k_F)`` (lower), ``ρ_41 = k_D/(λ_M + Φ/2 + k_D²/(4k_P))`` and
    ``ρ_43 = √(k_P/λ_M)`` (upper; the derivation's ``ρ² λ_M``, not the print's ``ρ² λ_M²``).

    Parameters
    ----------
    kp, kd, kf, ki : array_like
        Gains (broadcast together).
    lambda_max, phi : array_like
        λ_M and Φ, kg.

    Returns
    -------
    tuple of ndarray
    """
    nf = forms()
    kw = dict(kp=kp, kd=kd, kf=kf, ki=ki, lambda_max=lambda_max, phi=phi)
    shape = np.broadcast_shapes(*(np.shape(v) for v in kw.values()))

    def full(v: Any) -> np.ndarray:
        return np.broadcast_to(np.asarray(v, dtype=float), shape)

    return full(nf.rho_lower["42"](**kw)), full(nf.rho_upper["41"](**kw)), full(nf.rho_upper["43"](**kw))


def window_nonempty(kp: Any, kd: Any, kf: Any, ki: Any, lambda_max: Any, phi: Any) -> np.ndarray:
    """Whether some ρ satisfies (41)–(43): ``ρ_42 < min(ρ_41, ρ_43)`` (vectorised).

    Parameters
    ----------
    kp, kd, kf, ki : array_like
        Gains (broadcast together).
    lambda_max : array_like
        λ_M, kg.
    phi : array_like
        Φ of (28), kg. ``phi = 0`` gives the certificate of the linearised loop.

    Returns
    -------
    ndarray of bool
    """
    lo, u41, u43 = rho_window_ends(kp, kd, kf, ki, lambda_max, phi)
    return lo < np.minimum(u41, u43)


def rho_window(gains: Gains, bounds: PlantBounds) -> tuple[float, float] | None:
    """The open interval of ρ satisfying (41)–(43), 1/s, or None when it is empty.

    Parameters
    ----------
    gains : Gains
        Controller gains.
    bounds : PlantBounds
        λ_M and Φ, kg.

    Returns
    -------
    (float, float) or None
        ``(ρ_42, min(ρ_41, ρ_43))`` (see :func:`rho_window_ends`).
    """
    lo, u41, u43 = rho_window_ends(gains.kp, gains.kd, gains.kf, gains.ki, bounds.lambda_max, bounds.phi)
    hi = float(min(u41, u43))
    return (float(lo), hi) if float(lo) < hi else None


# --------------------------------------------------------------------------- isotropic channels of F₀ (27)
def _channel_kw(kp: Any, kd: Any, kf: Any, ki: Any, beta: Any, stiffness: Any) -> tuple[dict[str, Any], tuple[int, ...]]:
    kw = dict(kp=kp, kd=kd, kf=kf, ki=ki, beta=beta, k=stiffness)
    return kw, np.broadcast_shapes(*(np.shape(v) for v in kw.values()))


def _channel_pair(
    kind: str, sizes: tuple[int, int], *args: Any
) -> tuple[np.ndarray, np.ndarray]:
    """The generated form ``"<kind> normal"`` and ``"<kind> tangential"`` at the channel arguments."""
    nf = forms()
    kw, shape = _channel_kw(*args)
    return (np.broadcast_to(nf[f"{kind} normal"](**kw), shape + (sizes[0],)),
            np.broadcast_to(nf[f"{kind} tangential"](**kw), shape + (sizes[1],)))


def channel_polynomials(
    kp: Any, kd: Any, kf: Any, ki: Any, beta: Any, stiffness: Any
) -> tuple[np.ndarray, np.ndarray]:
    """Characteristic polynomials of the channels of F₀(βI), eq. (27) (vectorised).

    With ``B = βI`` the loop splits into a normal channel ``(nᵀẋ, nᵀe, s_n)`` and two
    tangential ones ``(pᵀẋ, pᵀe)``, ``p ⟂ n``; each polynomial is ``det(s M_c − G_c)`` of
    the channel, i.e. ``β det(sI − F₀)`` restricted to it, and ``det(sI − F₀) = normal(s) ·
    tangential(s)² / β³`` (proven in :mod:`lyapforce.derivation.symbolic` for every unit n).

    Parameters
    ----------
    kp, kd, kf, ki : array_like
        Gains, N/m, N s/m, 1, 1/s (broadcast together with ``beta`` and ``stiffness``).
    beta : array_like
        Isotropic inertia β, kg.
    stiffness : array_like
        k, N/m.

    Returns
    -------
    normal : ndarray, shape ``broadcast + (4,)``
        Coefficients of the cubic, highest power of s first.
    tangential : ndarray, shape ``broadcast + (3,)``
        Coefficients of the quadratic, highest power first.
    """
    return _channel_pair("charpoly", (4, 3), kp, kd, kf, ki, beta, stiffness)


def hurwitz_determinants(
    kp: Any, kd: Any, kf: Any, ki: Any, beta: Any, stiffness: Any
) -> tuple[np.ndarray, np.ndarray]:
    """Hurwitz determinants ``Δ_1 … Δ_m`` of the channels of F₀(βI), eq. (27) (vectorised).

    The leading principal minors of each channel polynomial's Hurwitz matrix
    (:func:`channel_polynomials`); with positive coefficients the channel is Hurwitz iff all are
    positive. The tangential ones are positive for every positive gain; the normal channel's
    condition is ``Δ_2 > 0`` (``Δ_3 = a_3 Δ_2``).

    Parameters
    ----------
    kp, kd, kf, ki : array_like
        Gains, N/m, N s/m, 1, 1/s (broadcast together).
    beta : array_like
        Isotropic inertia β, kg.
    stiffness : array_like
        k, N/m.

    Returns
    -------
    normal : ndarray, shape ``broadcast + (3,)``
    tangential : ndarray, shape ``broadcast + (2,)``
    """
    return _channel_pair("hurwitz", (3, 2), kp, kd, kf, ki, beta, stiffness)


def routh_margin(kp: Any, kd: Any, kf: Any, ki: Any, beta: Any, stiffness: Any) -> Any:
    """Relative Routh margin ``Δ_2 / (Δ_1 a_2)`` of the normal channel of F₀(βI) (vectorised).

    The s¹ entry ``Δ_2/Δ_1`` of the Routh array of ``a_0 s³ + a_1 s² + a_2 s + a_3``
    (:func:`channel_polynomials`) relative to its value ``a_2`` without the integral: 1 at
    ``k_I = 0``, decreasing in β and in k; the isotropic loop is stable iff it is positive
    (all coefficients being positive).

    Parameters
    ----------
    kp, kd, kf, ki : array_like
        Gains, N/m, N s/m, 1, 1/s (broadcast together).
    beta : array_like
        Isotropic inertia β, kg.
    stiffness : array_like
        k, N/m.

    Returns
    -------
    float or ndarray
        The margin, in ``(-inf, 1]`` (a numpy float for scalar inputs).
    """
    kw, _ = _channel_kw(kp, kd, kf, ki, beta, stiffness)
    return forms()["routh_margin normal"](**kw)


def routh_stiffness_limit(gains: Gains, lambda_max: float) -> float | None:
    """The largest k for which the normal channel of F₀(βI), ``β <= λ_M``, is stable (27).

    The Routh condition ``Δ_2 > 0`` (:func:`hurwitz_determinants`) is affine in k, positive at
    ``k = 0`` and tightest at ``β = λ_M``; this is its root in k there, when its slope in k is
    negative (else the loop is stable at every k > 0).

    Parameters
    ----------
    gains : Gains
        k_P (N/m), k_D (N s/m), k_F (1), k_I (1/s).
    lambda_max : float
        λ_M, kg.

    Returns
    -------
    float or None
        The limit, N/m (stable below it, marginal at it), or None when ``dΔ_2/dk >= 0`` at
        ``β = λ_M``.
    """
    nf = forms()
    kw = {**_gain_kw(gains), "lambda_max": float(lambda_max)}
    if not float(nf["routh_k_slope"](**kw)) < 0.0:
        return None
    return float(nf["routh_k_limit"](**kw))
