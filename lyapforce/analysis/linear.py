"""The linearised closed loop: exact stability against the certified region.

Linearising the closed loop (26)-(27) at its equilibrium ``z = 0`` (where ``ẋ = 0``, so the
Coriolis term ``C(x, ẋ)`` vanishes and ``B = B(x∞)`` is constant) gives

.. math::

    \\dot z = F_0(B, k)\\, z, \\qquad
    F_0 = \\begin{pmatrix} -k_D B^{-1} & B^{-1}(k_P I + k'_F k n n^T) & k_I k B^{-1} n \\\\
    -I & 0 & 0 \\\\ 0^T & n^T & 0 \\end{pmatrix},

with ``z = (ẋ, e, s_n)`` and ``k'_F = 1 + k_F``. For an isotropic inertia ``B = βI`` the loop
splits into one normal and two tangential channels with characteristic polynomials

.. math::

    \\beta s^3 + k_D s^2 + (k_P + k'_F k) s + k_I k \\quad\\text{(normal)}, \\qquad
    \\beta s^2 + k_D s + k_P \\quad\\text{(tangential)},

so Routh–Hurwitz gives the exact stability condition ``k_D (k_P + k'_F k) > β k_I k``
(every coefficient being positive already). It is tightest at ``β = λ_M`` and ``k = k_max``:
the exact isotropic region is ``k_D (k_P / k_max + 1 + k_F) > λ_M k_I``.

Compared with the paper's sufficient conditions (41)–(43) (with the erratum
``k_P > ρ² λ_M``) this is what they give away: the certificate needs
``k_I / (1 + k_F) < ρ < k_D / (λ_M + Φ/2 + k_D²/(4 k_P))``, i.e. it drops the helpful
``k_P / k`` term and charges ``k_D² / (4 k_P)`` and ``Φ/2``. :func:`region_comparison`
measures the share of the stable gain set the certificate covers.

For a general (anisotropic, not aligned with n) inertia there is no such factorisation;
:func:`linearized_verdict` then computes the eigenvalues of F₀ (the poles of
:func:`state_space`) over an isotropic grid, the aligned anisotropic vertices and random unaligned
inertias within ``[λ_m, λ_M]``, and over ``k`` in ``[k_min, k_max]``.

F₀, the isotropic channels' polynomials and Routh margin, the stiffness range, the inertia
range (with its one rule for a missing λ_m) and the inertia samples come from
:mod:`lyapforce.analysis.closedloop`, i.e. from the sympy derivation.

The linearised verdict concerns the equilibrium only (local, exponential stability); it
needs neither Φ nor ``e_max``. The paper's Lyapunov argument is what covers the
nonlinear loop over ``||e|| <= e_max`` (see :mod:`lyapforce.analysis.attraction`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from lyapforce.analysis.closedloop import (
    LINEAR_SAMPLES,
    StiffnessLike,
    channel_polynomials,
    closed_loop_matrices,
    closed_loop_matrix,
    inertia_matrix,
    inertia_range,
    inertia_samples,
    routh_margin,
    stiffness_range,
    unit_normal,
    window_nonempty,
)
from lyapforce.analysis.grid import GainGrid
from lyapforce.spec import Gains, PlantBounds
from lyapforce.tolerances import LINEAR_STABILITY_RTOL

if TYPE_CHECKING:  # python-control is imported by state_space only (it loads matplotlib)
    import control

__all__ = [
    "StiffnessLike",
    "LinearizedVerdict",
    "RegionComparison",
    "stiffness_range",
    "inertia_range",
    "closed_loop_matrix",
    "state_space",
    "characteristic_polynomials",
    "hurwitz_margin",
    "routh_hurwitz_stable",
    "isotropic_stable",
    "paper_certified",
    "inertia_samples",
    "linearized_verdict",
    "grid_verdicts",
    "GridVerdicts",
    "bool_grid",
    "region_comparison",
]

# StiffnessLike, stiffness_range, inertia_range, inertia_samples and closed_loop_matrix (F₀ of
# (27)) live in lyapforce.analysis.closedloop (one home, produced from lyapforce.derivation.symbolic); they are
# re-exported here under their old names.


# --------------------------------------------------------------------------- the matrix
def state_space(
    gains: Gains, B: Any, stiffness: float, normal: Any = (0.0, 0.0, 1.0)
) -> control.StateSpace:
    """The linearised loop as a python-control :class:`~control.StateSpace`.

    Input: a force disturbance on the end effector, N (it enters as ``B⁻¹ w``);
    output: the position error e, m.

    Parameters
    ----------
    gains : Gains
        Controller gains.
    B : float or (3, 3) array
        Inertia at the equilibrium, kg.
    stiffness : float
        Environment stiffness k, N/m.
    normal : (3,) array
        Unit normal n.

    Returns
    -------
    control.StateSpace
        ``ss(F_0, [B⁻¹; 0; 0], [0 I 0], 0)``, 7 states, 3 inputs, 3 outputs.
    """
    import control

    F = closed_loop_matrix(gains, B, stiffness, normal)
    Bm = inertia_matrix(B)
    Bin = np.zeros((7, 3))
    Bin[:3] = np.linalg.inv(Bm)
    Cout = np.zeros((3, 7))
    Cout[:, 3:6] = np.eye(3)
    return control.ss(F, Bin, Cout, np.zeros((3, 3)))


# --------------------------------------------------------------------------- isotropic: exact
# The channel polynomials and the Routh margin are the derivation's (lyapforce.analysis.closedloop, from
# lyapforce.derivation.symbolic); this module adds the verdicts built on them.
def characteristic_polynomials(
    gains: Gains, beta: float, stiffness: float
) -> tuple[np.ndarray, np.ndarray]:
    """Characteristic polynomials of the isotropic loop ``B = βI``.

    The channels of F₀ (27) from :func:`lyapforce.analysis.closedloop.channel_polynomials`.

    Parameters
    ----------
    gains : Gains
        Controller gains.
    beta : float
        Isotropic inertia β, kg.
    stiffness : float
        k, N/m.

    Returns
    -------
    normal, tangential : ndarray
        Coefficients, highest power first: ``[β, k_D, k_P + k'_F k, k_I k]`` and
        ``[β, k_D, k_P]``. ``det(sI - F_0) = normal(s) · tangential(s)² / β³``.
    """
    normal, tangential = channel_polynomials(gains.kp, gains.kd, gains.kf, gains.ki, float(beta), float(stiffness))
    return np.array(normal), np.array(tangential)


#: Relative Routh–Hurwitz margin ``Δ_2 / (Δ_1 a_2)`` of the normal channel (vectorised): the
#: function :func:`lyapforce.analysis.closedloop.routh_margin` under the name this module has
#: always used, ``(k_D (k_P + k'_F k) − β k_I k) / (k_D (k_P + k'_F k))``; the isotropic loop is
#: stable iff it is positive (all coefficients being positive).
hurwitz_margin = routh_margin


def routh_hurwitz_stable(gains: Gains, beta: float, stiffness: float) -> bool:
    """Routh–Hurwitz verdict for the isotropic linearised loop ``B = βI``.

    Parameters
    ----------
    gains : Gains
        Controller gains.
    beta : float
        Isotropic inertia β, kg.
    stiffness : float
        k, N/m.

    Returns
    -------
    bool
        True iff both ``β s³ + k_D s² + (k_P + k'_F k) s + k_I k`` and
        ``β s² + k_D s + k_P`` are Hurwitz.
    """
    normal, tangential = characteristic_polynomials(gains, beta, stiffness)
    if np.any(normal <= 0) or np.any(tangential <= 0):
        return False
    return bool(hurwitz_margin(gains.kp, gains.kd, gains.kf, gains.ki, beta, stiffness) > 0.0)


def isotropic_stable(
    kp: Any, kd: Any, kf: Any, ki: Any, lambda_max: float, k_max: float
) -> np.ndarray:
    """Exact stability for every ``B = βI``, ``β <= λ_M`` and ``k <= k_max`` (vectorised).

    The normal-channel condition ``k_D (k_P + k'_F k) > β k_I k`` is tightest at
    ``β = λ_M`` and ``k = k_max`` (its ratio ``k_D (k_P/k + k'_F) / β`` decreases in both).

    Parameters
    ----------
    kp, kd, kf, ki : array_like
        Gains (broadcast together).
    lambda_max : float
        λ_M, kg.
    k_max : float
        Largest stiffness, N/m.

    Returns
    -------
    ndarray of bool
    """
    return hurwitz_margin(kp, kd, kf, ki, lambda_max, k_max) > 0.0


# --------------------------------------------------------------------------- certified
#: Whether some ρ satisfies (41)–(43) (with the erratum ``k_P > ρ²λ_M``), vectorised: the
#: window of :func:`lyapforce.analysis.closedloop.window_nonempty`, lambdified from the derivation.
paper_certified = window_nonempty


# --------------------------------------------------------------------------- general B
@dataclass(frozen=True)
class LinearizedVerdict:
    """Eigenvalue verdict on the linearised loop over the inertia and stiffness ranges.

    Attributes
    ----------
    stable : bool
        Every sampled ``F_0(B, k)`` is Hurwitz: ``max Re λ < -LINEAR_STABILITY_RTOL ·
        max |λ|``.
    max_real_part : float
        Largest real part over all samples, 1/s (negative when stable).
    worst_B : tuple of tuple of float
        The inertia (3x3, kg) attaining ``max_real_part``.
    worst_k : float
        The stiffness attaining it, N/m.
    isotropic_exact : bool
        The closed-form Routh–Hurwitz verdict for ``B = βI``, ``β <= λ_M``, ``k <= k_max``.
    lambda_range : (float, float)
        ``(λ_m, λ_M)`` used, kg.
    stiffness_range : (float, float)
        ``(k_min, k_max)`` used, N/m.
    lambda_min_assumed : bool
        λ_m was absent from the bounds and
        :func:`~lyapforce.analysis.closedloop.assumed_lambda_min` (1 % of λ_M) stood in for it.
    samples : int
        Number of ``(B, k)`` pairs whose eigenvalues were computed (before refinement).
    refined : bool
        A local search (Nelder–Mead over rotation, eigenvalues of B and k) started from the
        worst sample; its result is included in ``max_real_part``.
    """

    stable: bool
    max_real_part: float
    worst_B: tuple[tuple[float, float, float], ...]
    worst_k: float
    isotropic_exact: bool
    lambda_range: tuple[float, float]
    stiffness_range: tuple[float, float]
    lambda_min_assumed: bool
    samples: int
    refined: bool = False


def linearized_verdict(
    gains: Gains,
    bounds: PlantBounds,
    stiffness: StiffnessLike,
    *,
    normal: Any = None,
    n_isotropic: int = LINEAR_SAMPLES["n_isotropic"],
    n_stiffness: int = LINEAR_SAMPLES["n_stiffness"],
    n_random: int = LINEAR_SAMPLES["n_random"],
    seed: int = 0,
    refine: bool = True,
) -> LinearizedVerdict:
    """Eigenvalues of the linearised loop for B within its bounds and k within its range.

    Computes the poles of :func:`state_space` (the eigenvalues of F₀, in one batched
    ``numpy.linalg.eigvals``) for every inertia of :func:`inertia_samples` and every stiffness of a geometric grid over
    ``[k_min, k_max]`` (endpoints included). Routh–Hurwitz is exact for isotropic B;
    the unaligned samples are a search, not a proof, for anisotropic B (the
    polytopic SDP of :mod:`lyapforce.analysis.polytopic` gives a proof).

    Parameters
    ----------
    gains : Gains
        Controller gains.
    bounds : PlantBounds
        λ_m, λ_M of (37); Φ is not used (it is second order at the equilibrium).
    stiffness : Environment, (float, float) or float
        The stiffness range, N/m.
    normal : (3,) array, optional
        Plane normal; default the environment's, or ``(0, 0, 1)``.
    n_isotropic, n_random, seed : int
        Passed to :func:`inertia_samples`.
    n_stiffness : int
        Number of stiffness values (geometric grid, at least 2 unless k_min = k_max).
    refine : bool
        Follow the samples with a local search for a worse ``(B, k)`` (any orientation).

    Returns
    -------
    LinearizedVerdict
    """
    lam_min, lam_max, assumed = inertia_range(bounds)
    k_min, k_max = stiffness_range(stiffness)
    n = unit_normal(normal, stiffness)
    ks = np.unique(np.geomspace(k_min, k_max, max(int(n_stiffness), 2)))
    Bs = inertia_samples(lam_min, lam_max, n, n_isotropic=n_isotropic, n_random=n_random, seed=seed)
    # the poles of state_space(gains, B, k, n) are the eigenvalues of F₀(B, k): all at once
    poles = np.linalg.eigvals(closed_loop_matrices(gains, np.array(Bs)[:, None], ks[None, :], n))
    re_all = poles.real.max(axis=-1)  # (n_B, n_k)
    stable = bool(np.all(re_all < -LINEAR_STABILITY_RTOL * np.abs(poles).max(axis=-1)))
    ib, ik = np.unravel_index(int(np.argmax(re_all)), re_all.shape)
    worst = (float(re_all[ib, ik]), Bs[ib], float(ks[ik]))
    if refine and lam_max > lam_min:
        re, B, k = _refine_worst(gains, n, (lam_min, lam_max), (k_min, k_max), worst[1], worst[2])
        if re > worst[0]:
            worst = (re, B, k)
            poles = np.linalg.eigvals(closed_loop_matrix(gains, B, k, n))
            if re >= -LINEAR_STABILITY_RTOL * float(np.max(np.abs(poles))):
                stable = False
    iso = bool(isotropic_stable(gains.kp, gains.kd, gains.kf, gains.ki, lam_max, k_max))
    return LinearizedVerdict(
        stable=stable,
        max_real_part=worst[0],
        worst_B=tuple(tuple(float(v) for v in row) for row in worst[1]),  # type: ignore[misc]
        worst_k=worst[2],
        isotropic_exact=iso,
        lambda_range=(lam_min, lam_max),
        stiffness_range=(k_min, k_max),
        lambda_min_assumed=assumed,
        samples=len(Bs) * len(ks),
        refined=bool(refine and lam_max > lam_min),
    )


def _refine_worst(
    gains: Gains,
    n: np.ndarray,
    lam: tuple[float, float],
    krange: tuple[float, float],
    B0: np.ndarray,
    k0: float,
) -> tuple[float, np.ndarray, float]:
    """Local ascent of max Re λ(F_0(B, k)) over all B in [λ_m, λ_M] and k in range.

    B = Q diag(b) Qᵀ with Q = exp(skew(a)) and b, log k mapped through a logistic function
    into their intervals, so the search is unconstrained (Nelder–Mead from the worst sample).
    """
    from scipy.optimize import minimize
    from scipy.spatial.transform import Rotation

    lo, hi = lam
    lk = (np.log(krange[0]), np.log(krange[1]))
    eps = 1e-6

    def logit(x: np.ndarray) -> np.ndarray:
        x = np.clip(x, eps, 1 - eps)
        return np.log(x / (1 - x))

    def unpack(t: np.ndarray) -> tuple[np.ndarray, float]:
        Q = Rotation.from_rotvec(t[:3]).as_matrix()
        b = lo + (hi - lo) / (1 + np.exp(-t[3:6]))
        k = (
            float(np.exp(lk[0] + (lk[1] - lk[0]) / (1 + np.exp(-t[6]))))
            if lk[1] > lk[0]
            else krange[0]
        )
        return Q @ np.diag(b) @ Q.T, k

    def f(t: np.ndarray) -> float:
        B, k = unpack(t)
        return -float(np.max(np.linalg.eigvals(closed_loop_matrix(gains, B, k, n)).real))

    w, V = np.linalg.eigh(0.5 * (B0 + B0.T))
    if np.linalg.det(V) < 0:
        V[:, 0] = -V[:, 0]
    kk = (np.log(k0) - lk[0]) / (lk[1] - lk[0]) if lk[1] > lk[0] else 0.5
    t0 = np.concatenate(
        [Rotation.from_matrix(V).as_rotvec(), logit((w - lo) / (hi - lo)), logit(np.array([kk]))]
    )
    res = minimize(
        f, t0, method="Nelder-Mead", options={"maxfev": 400, "xatol": 1e-6, "fatol": 1e-9}
    )
    B, k = unpack(res.x)
    return -float(res.fun), B, k


# --------------------------------------------------------------------------- regions
@dataclass(frozen=True)
class RegionComparison:
    """Exact stable set against the (41)–(43) certified set on a (k_P, k_D) grid.

    Attributes
    ----------
    grid : GainGrid
        The grid: k_P (N/m, columns), k_D (N s/m, rows), the fixed k_F (1) and k_I (1/s).
    stable : tuple of tuple of bool
        ``stable[i][j]``: the linearised loop at ``(kd[i], kp[j])`` is stable for every
        ``B = βI``, ``β <= λ_M``, ``k <= k_max`` (Routh–Hurwitz, exact).
    certified : tuple of tuple of bool
        Some ρ satisfies (41)–(43) with the given Φ.
    certified_linear : tuple of tuple of bool
        Same with ``Φ = 0``: what the paper's certificate gives for the linearised loop.
    stable_count, certified_count, certified_linear_count : int
        Grid points in each set.
    certified_share : float
        ``|certified ∩ stable| / |stable|`` (0 when nothing is stable).
    certified_linear_share : float
        Same with ``Φ = 0``.
    certified_unstable : int
        Grid points certified but not stable: must be 0 (a certificate proves stability).
    lambda_max, phi, k_max : float
        The plant facts used, kg, kg, N/m.
    """

    grid: GainGrid
    stable: tuple[tuple[bool, ...], ...]
    certified: tuple[tuple[bool, ...], ...]
    certified_linear: tuple[tuple[bool, ...], ...]
    stable_count: int
    certified_count: int
    certified_linear_count: int
    certified_share: float
    certified_linear_share: float
    certified_unstable: int
    lambda_max: float
    phi: float
    k_max: float

    def arrays(self) -> dict[str, np.ndarray]:
        """The grids as numpy arrays (``kp``, ``kd``, ``stable``, ``certified``, ``certified_linear``)."""
        return {
            "kp": np.asarray(self.grid.kp),
            "kd": np.asarray(self.grid.kd),
            "stable": np.asarray(self.stable, dtype=bool),
            "certified": np.asarray(self.certified, dtype=bool),
            "certified_linear": np.asarray(self.certified_linear, dtype=bool),
        }


def bool_grid(a: np.ndarray) -> tuple[tuple[bool, ...], ...]:
    """A boolean verdict array as nested tuples (rows k_D), the form region results store.

    Parameters
    ----------
    a : (n_kd, n_kp) array_like of bool
        A verdict array on a :class:`~lyapforce.analysis.grid.GainGrid`.

    Returns
    -------
    tuple of tuple of bool
    """
    return tuple(tuple(bool(v) for v in row) for row in np.asarray(a))


class GridVerdicts(NamedTuple):
    """The exact and the (41)–(43) verdicts on a :class:`GainGrid` (arrays of ``grid.shape``).

    Attributes
    ----------
    stable : ndarray of bool
        :func:`isotropic_stable` at λ_M and k_max.
    certified : ndarray of bool
        :func:`paper_certified` with Φ.
    certified_linear : ndarray of bool
        :func:`paper_certified` with ``Φ = 0``.
    lambda_max, phi, k_max : float
        The plant facts used, kg, kg, N/m.
    """

    stable: np.ndarray
    certified: np.ndarray
    certified_linear: np.ndarray
    lambda_max: float
    phi: float
    k_max: float


def grid_verdicts(
    bounds: PlantBounds,
    stiffness: StiffnessLike,
    grid: GainGrid,
    *,
    phi: float | None = None,
) -> GridVerdicts:
    """The exact and the (41)–(43) verdicts on a (k_P, k_D) grid.

    The common ground of :func:`region_comparison` and
    :func:`lyapforce.analysis.polytopic.polytopic_region`.

    Parameters
    ----------
    bounds : PlantBounds
        λ_M and Φ, kg.
    stiffness : Environment, (float, float) or float
        Stiffness range, N/m (its largest k decides exact stability).
    grid : GainGrid
        The grid (validated when it was built).
    phi : float, optional
        Φ of (28) for the certificate, kg; default ``bounds.phi``.

    Returns
    -------
    GridVerdicts
        Rows k_D, columns k_P: :func:`isotropic_stable`, and :func:`paper_certified` with Φ and
        with ``Φ = 0``.

    Raises
    ------
    SpecError
        For an invalid stiffness range.
    """
    _, k_max = stiffness_range(stiffness)
    lam_max = float(bounds.lambda_max)
    ph = float(bounds.phi if phi is None else phi)
    KP, KD = grid.mesh()
    return GridVerdicts(
        stable=isotropic_stable(KP, KD, grid.kf, grid.ki, lam_max, k_max),
        certified=paper_certified(KP, KD, grid.kf, grid.ki, lam_max, ph),
        certified_linear=paper_certified(KP, KD, grid.kf, grid.ki, lam_max, 0.0),
        lambda_max=lam_max,
        phi=ph,
        k_max=float(k_max),
    )


def region_comparison(
    bounds: PlantBounds,
    stiffness: StiffnessLike,
    grid: GainGrid,
    *,
    phi: float | None = None,
) -> RegionComparison:
    """Exact (Routh–Hurwitz) stable region against the (41)–(43) certified region.

    Parameters
    ----------
    bounds : PlantBounds
        λ_M and Φ.
    stiffness : Environment, (float, float) or float
        Stiffness range, N/m (only k_max matters for the isotropic exact region).
    grid : GainGrid
        The (k_P, k_D) grid at fixed k_F, k_I.
    phi : float, optional
        Φ to certify with, kg; default ``bounds.phi``.

    Returns
    -------
    RegionComparison
    """
    v = grid_verdicts(bounds, stiffness, grid, phi=phi)
    stable, cert, cert_lin = v.stable, v.certified, v.certified_linear
    n_stable = int(stable.sum())

    def share(c: np.ndarray) -> float:
        return float((c & stable).sum() / n_stable) if n_stable else 0.0

    return RegionComparison(
        grid=grid,
        stable=bool_grid(stable),
        certified=bool_grid(cert),
        certified_linear=bool_grid(cert_lin),
        stable_count=n_stable,
        certified_count=int(cert.sum()),
        certified_linear_count=int(cert_lin.sum()),
        certified_share=share(cert),
        certified_linear_share=share(cert_lin),
        certified_unstable=int(((cert | cert_lin) & ~stable).sum()),
        lambda_max=v.lambda_max,
        phi=v.phi,
        k_max=v.k_max,
    )
