"""Region of attraction: which initial errors the paper's Lyapunov argument guarantees.

The bound Φ of (28) holds for ``||e|| <= e_max`` only, so the proof of the theorem —
``V̇ <= 0`` from (38) — holds only while the error stays in that ball. A sublevel set
``Ω_c = {V <= c}`` of the paper's function V (29)–(30) that lies inside the ball is
positively invariant (V does not increase in it) and, by LaSalle, every trajectory
starting in it converges to the equilibrium without leaving ``||e|| <= e_max``.

Worst case over the inertia. V depends on the state through ``B = B(x)``; only
``λ_m I ⪯ B ⪯ λ_M I`` (37) is known. Writing ``y = nᵀe``,

.. math::

    V = \\tfrac12 (ẋ - ρe)^T B (ẋ - ρe) + \\tfrac12 e^T (k_P I - ρ^2 B) e
        + \\tfrac{k}{2} \\begin{pmatrix} s_n \\\\ y \\end{pmatrix}^T
          \\begin{pmatrix} ρ k_I & k_I \\\\ k_I & k'_F \\end{pmatrix}
          \\begin{pmatrix} s_n \\\\ y \\end{pmatrix},

(the ``k_I k s_n ṡ_n`` of the print's (39) is ``k_I k s_n y`` with ``ṡ_n = y`` by (24)).

* Largest level. Minimising V over ``ẋ`` (``ẋ = ρe``), over ``s_n`` (the 2x2 block's
  Schur complement ``k'_F - k_I/ρ >= 0`` by (42)), over the direction of e (tangential,
  ``y = 0``) and over B (``B = λ_M I``) gives ``min_{||e|| = e_max} V = ½ (k_P - ρ²λ_M)
  e_max²`` (positive by (43)). So

  .. math:: c^* = \\tfrac12 (k_P - ρ^2 λ_M)\\, e_{max}^2

  is the largest level with ``Ω_c ⊂ {||e|| <= e_max}`` for every admissible B (it is
  tight: the minimiser is admissible).
* Guaranteed initial conditions. With ``a = ||e(0)||``, ``b = ||ẋ(0)||`` and the initial
  integral state ``σ = s_n(0)``, the worst case over directions and B is

  .. math:: \\bar V(a, b) = \\tfrac12 λ_M b^2 + ρ λ_M a b + \\tfrac12 k_P a^2
            + \\tfrac{k}{2}\\left(ρ k_I σ^2 + 2 k_I |σ| a + k'_F a^2\\right)

  (e along n, ẋ against e, B = λ_M I along ẋ), exact at ``b = 0`` for any B. Every
  ``(a, b)`` with ``V̄(a, b) <= c*`` for every k in ``[k_min, k_max]`` converges. An error
  purely tangential to the plane (``y = 0``) is allowed further:
  ``V̄_t(a, 0) = ½ k_P a² + (k/2) ρ k_I σ²``.
* The integral state. With the force integral of (16) starting at zero,
  ``s_n(0) = -k_P nᵀ(x∞ - x_d) / (k_I k)`` (from (18)–(22); see
  :func:`initial_integral_state`). A controller whose integrator is preset to its
  equilibrium value has ``σ = 0``.
* ρ. Any ρ in the window of (41)–(43) gives a valid region (Φ taken at ``e_max``); the
  one maximising the guaranteed error at rest is chosen (bounded scalar search).

The bounds λ_m, λ_M and Φ must hold over every x with ``||x∞ - x|| <= e_max`` (for every
k of the range, x∞ moves with k by (12)). The model is that of (27): permanent
(bilateral) elastic contact. An unplanned-contact
start in free space is outside this analysis.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import minimize_scalar

from lyapforce.analysis import closedloop
from lyapforce.analysis.closedloop import (
    StiffnessLike,
    lyapunov_matrix,
    lyapunov_value,
    rho_window,
    stiffness_range,
)
from lyapforce.errors import InfeasibleError, SpecError
from lyapforce.spec import Environment, Gains, PlantBounds, Task
from lyapforce.tolerances import ATTRACTION_RHO_EDGE

__all__ = [
    "RegionOfAttraction",
    "rho_window",
    "lyapunov_matrix",
    "lyapunov_value",
    "level_set_bound",
    "worst_case_value",
    "initial_integral_state",
    "region_of_attraction",
]


# rho_window (41)-(43), lyapunov_matrix P (30) and lyapunov_value V (29) are those of
# lyapforce.analysis.closedloop (lambdified from lyapforce.derivation.symbolic), re-exported under their old names.


def level_set_bound(gains: Gains, bounds: PlantBounds, e_max: float, rho: float) -> float:
    """Largest c with ``{V <= c} ⊂ {||e|| <= e_max}`` for every admissible B: ``½(k_P − ρ²λ_M)e_max²``.

    Parameters
    ----------
    gains : Gains
        Controller gains.
    bounds : PlantBounds
        λ_M, kg.
    e_max : float
        Radius of the error ball of (28), m.
    rho : float
        ρ, 1/s.

    Returns
    -------
    float
        c*, J (negative when (43) fails at this ρ: then no level set works).
    """
    # k_P − ρ² λ_M is the slack of (43) at this ρ (the Schur complement of (40), block 1)
    slack43 = closedloop.forms().slack["43"](kp=gains.kp, rho=float(rho), lambda_max=bounds.lambda_max)
    return 0.5 * float(slack43) * float(e_max) ** 2


def worst_case_value(
    gains: Gains,
    bounds: PlantBounds,
    stiffness: float,
    rho: float,
    error: Any,
    speed: Any,
    sigma: float = 0.0,
    *,
    tangential: bool = False,
) -> np.ndarray:
    """``V̄``: the largest V over directions and admissible B for given norms (vectorised).

    Parameters
    ----------
    gains : Gains
        Controller gains.
    bounds : PlantBounds
        λ_M, kg.
    stiffness : float
        k, N/m.
    rho : float
        ρ, 1/s.
    error, speed : array_like
        ``a = ||e(0)||`` (m) and ``b = ||ẋ(0)||`` (m/s), broadcast together.
    sigma : float
        Initial integral state ``s_n(0)``, m·s.
    tangential : bool
        Restrict e to the plane (``nᵀe = 0``).

    Returns
    -------
    ndarray
        V̄, J.
    """
    a, b = np.broadcast_arrays(np.asarray(error, dtype=float), np.asarray(speed, dtype=float))
    # The maximiser, in the module docstring's order: B = λ_M I, e along n (along the plane
    # when tangential), ẋ against e, s_n with the sign that adds its cross term; then V is
    # P (30) evaluated there, not a retyped expansion.
    n = np.array([0.0, 0.0, 1.0])
    d = np.array([1.0, 0.0, 0.0]) if tangential else n
    z = np.concatenate(
        [-b[..., None] * d, a[..., None] * d, np.full(a.shape + (1,), abs(float(sigma)))], axis=-1
    )
    return np.asarray(
        lyapunov_value(gains, float(bounds.lambda_max), float(stiffness), float(rho), z, n), dtype=float
    )


def initial_integral_state(
    gains: Gains, environment: Environment, task: Task, stiffness: float | None = None
) -> float:
    """``s_n(0)`` when the force integral of (16) starts at zero, m·s.

    From (18)–(22): ``s_n = ∫₀ᵗ nᵀe dτ − k_P nᵀ(x∞ − x_d)/(k_I k)``, with x∞ of (12):
    :func:`lyapforce.analysis.closedloop.integral_state` with a zero force integral.

    Parameters
    ----------
    gains : Gains
        Controller gains (k_P, k_I).
    environment : Environment
        Plane (n, x0).
    task : Task
        x_d and f_dn.
    stiffness : float, optional
        k, N/m; default the environment's nominal stiffness.

    Returns
    -------
    float
        σ = s_n(0).
    """
    k = float(environment.stiffness if stiffness is None else stiffness)
    return closedloop.integral_state(
        gains, np.zeros(3), n=environment.n, x0=environment.x0, k=k, x_d=task.position, f_dn=task.force
    )


@dataclass(frozen=True)
class RegionOfAttraction:
    """Guaranteed initial conditions from a level set of the paper's V.

    Attributes
    ----------
    rho : float
        The ρ used, 1/s.
    rho_window : (float, float)
        The admissible window of (41)–(43), 1/s.
    level : float
        c* = ½(k_P − ρ²λ_M)e_max², J.
    e_max : float
        Radius of the error ball of (28), m.
    guaranteed_error : float
        Largest ``||e(0)||`` (m) in any direction, with ``ẋ(0) = 0``, that is guaranteed to
        converge for every admissible B and every k in range.
    guaranteed_error_tangential : float
        Same for errors in the plane (``nᵀe(0) = 0``), m.
    guaranteed_speed : float
        Largest ``||ẋ(0)||`` (m/s) at ``e(0) = 0``.
    tradeoff : tuple of (float, float)
        ``(||ẋ(0)||, largest ||e(0)||)`` pairs, m/s and m, any direction.
    sigma : tuple of float
        ``s_n(0)`` used at each stiffness of ``stiffness_grid``, m·s.
    stiffness_grid : tuple of float
        Stiffnesses evaluated (V̄ is convex in k; the endpoints decide), N/m.
    lambda_range : (float or None, float)
        λ_m, λ_M, kg.
    phi : float
        Φ, kg.
    rest_value : float
        ``V̄(0, 0)``, the largest V at zero error and zero velocity over ``stiffness_grid``:
        the integral state's share ``(k/2) ρ k_I σ²``, J (0 when σ = 0).
    """

    rho: float
    rho_window: tuple[float, float]
    level: float
    e_max: float
    guaranteed_error: float
    guaranteed_error_tangential: float
    guaranteed_speed: float
    tradeoff: tuple[tuple[float, float], ...]
    sigma: tuple[float, ...]
    stiffness_grid: tuple[float, ...]
    lambda_range: tuple[float | None, float]
    phi: float
    rest_value: float = 0.0

    @property
    def empty(self) -> bool:
        """Whether no initial condition is guaranteed: ``V̄(0, 0) >= c*``.

        The initial integral state σ alone (the force integral of (16) starting at zero) then
        puts even ``e(0) = 0, ẋ(0) = 0`` outside the largest level set inside the error ball
        (every ``guaranteed_*`` field is 0). ``c*`` grows as ``e_max²``; a controller whose
        integrator is preset to its equilibrium value (σ = 0) never has an empty region.
        """
        return self.rest_value >= self.level


def _largest_error(
    gains: Gains,
    bounds: PlantBounds,
    ks: np.ndarray,
    sigmas: np.ndarray,
    rho: float,
    c: float,
    speed: float,
    *,
    tangential: bool = False,
) -> float:
    """Largest a with V̄(a, speed) <= c at every k (V̄ is a quadratic in a).

    The coefficients of ``V̄(a) = A a² + B a + C₀`` are read off :func:`worst_case_value` at
    a = 0, 1, 2 m (exact for a quadratic up to rounding).
    """
    best = np.inf
    for k, s in zip(ks, sigmas, strict=True):
        v0, v1, v2 = worst_case_value(gains, bounds, k, rho, np.array([0.0, 1.0, 2.0]), speed, s,
                                      tangential=tangential)
        A = 0.5 * (v2 - 2.0 * v1 + v0)
        Bc = 0.5 * (4.0 * v1 - v2 - 3.0 * v0)
        C = v0 - c
        if C > 0:
            return 0.0
        a = (-Bc + np.sqrt(max(Bc**2 - 4 * A * C, 0.0))) / (2 * A)
        best = min(best, float(a))
    return float(best)


def region_of_attraction(
    gains: Gains,
    bounds: PlantBounds,
    stiffness: StiffnessLike,
    e_max: float,
    *,
    task: Task | None = None,
    sigma: float | None = None,
    rho: float | None = None,
    n_curve: int = 21,
) -> RegionOfAttraction:
    """The guaranteed initial errors and velocities of a level set of V inside ``||e|| <= e_max``.

    Parameters
    ----------
    gains : Gains
        Controller gains; (41)–(43) must hold for some ρ with the given Φ.
    bounds : PlantBounds
        λ_M and Φ (Φ valid over ``||e|| <= e_max``), kg.
    stiffness : Environment, (float, float) or float
        Stiffness range, N/m. With an Environment and a ``task``, ``s_n(0)`` follows from
        :func:`initial_integral_state` at each k.
    e_max : float
        Radius of the error ball, m.
    task : Task, optional
        Set points; needs ``stiffness`` to be an Environment.
    sigma : float, optional
        Initial integral state s_n(0), m·s (overrides ``task``; default 0: integrator preset
        at its equilibrium value).
    rho : float, optional
        Use this ρ (1/s, inside the window) instead of the best one.
    n_curve : int
        Points of the speed/error trade-off curve.

    Returns
    -------
    RegionOfAttraction

    Raises
    ------
    InfeasibleError
        If no ρ satisfies (41)–(43): the paper's argument gives no region.
    SpecError
        For a bad ``e_max``, ``rho`` or ``task`` without an Environment.
    """
    em = float(e_max)
    if not np.isfinite(em) or em <= 0:
        raise SpecError("e_max", f"must be a positive radius in m, got {e_max!r}.")
    win = rho_window(gains, bounds)
    if win is None:
        raise InfeasibleError(
            "No ρ satisfies (41)-(43) for these gains and bounds, so V gives no region of attraction.",
            suggestion="Raise k_D or k_F, lower k_I, or tighten λ_M and Φ.",
        )
    k_min, k_max = stiffness_range(stiffness)
    ks = np.array(sorted({k_min, k_max}))
    if sigma is not None:
        sig = np.full(ks.shape, float(sigma))
    elif task is not None:
        if not isinstance(stiffness, Environment):
            raise SpecError("task", "s_n(0) from a task needs the Environment as `stiffness`.")
        sig = np.array([initial_integral_state(gains, stiffness, task, k) for k in ks])
    else:
        sig = np.zeros(ks.shape)
    lo, hi = win
    edge = ATTRACTION_RHO_EDGE * (hi - lo)

    def guaranteed(r: float) -> float:
        c = level_set_bound(gains, bounds, em, r)
        return _largest_error(gains, bounds, ks, sig, r, c, 0.0)

    if rho is None:
        res = minimize_scalar(
            lambda r: -guaranteed(r), bounds=(lo + edge, hi - edge), method="bounded"
        )
        r_best = float(res.x)
        for cand in (lo + edge, hi - edge):  # the optimum is often at the lower edge
            if guaranteed(cand) > guaranteed(r_best):
                r_best = cand
    else:
        r_best = float(rho)
        if not lo < r_best < hi:
            raise SpecError(
                "rho", f"ρ = {r_best!r} is outside the window ({lo:.6g}, {hi:.6g}) of (41)-(43)."
            )
    c = level_set_bound(gains, bounds, em, r_best)
    a0 = _largest_error(gains, bounds, ks, sig, r_best, c, 0.0)
    a0t = _largest_error(gains, bounds, ks, sig, r_best, c, 0.0, tangential=True)
    # V̄(0, b) = ½ λ_M b² + V̄(0, 0): the largest speed at e(0) = 0 for every k
    b_max, rest = np.inf, 0.0
    for k, s in zip(ks, sig, strict=True):
        w0, w1 = worst_case_value(gains, bounds, k, r_best, 0.0, np.array([0.0, 1.0]), s)
        b_max = min(b_max, float(np.sqrt(max(c - w0, 0.0) / (w1 - w0))))
        rest = max(rest, float(w0))
    speeds = np.linspace(0.0, b_max, max(int(n_curve), 2))
    curve = tuple(
        (float(b), _largest_error(gains, bounds, ks, sig, r_best, c, float(b))) for b in speeds
    )
    return RegionOfAttraction(
        rho=r_best,
        rho_window=(lo, hi),
        level=c,
        e_max=em,
        guaranteed_error=a0,
        guaranteed_error_tangential=a0t,
        guaranteed_speed=b_max,
        tradeoff=curve,
        sigma=tuple(float(s) for s in sig),
        stiffness_grid=tuple(float(k) for k in ks),
        lambda_range=(bounds.lambda_min, bounds.lambda_max),
        phi=float(bounds.phi),
        rest_value=rest,
    )
