r"""The envelope of a gain set: which surfaces it can touch and how fast it can approach them.

The paper's conditions (41)–(43) do not involve the stiffness ``k``: in continuous time they
certify every ``k > 0``. The digital loop with a force filter and a delay is stable only up
to some stiffness, and the printed law (16) integrates ``f_d - f`` in free space, so it hits
the surface with a wound-up integral. This module answers, for one gain set and one loop:

``k_max_continuous``
    The largest stiffness for which the linearised continuous loop (27) is stable for every
    isotropic inertia ``B = βI``, ``β ∈ [λ_m, λ_M]``. The normal channel is
    ``β s³ + k_D s² + (k_P + k'_F k) s + k_I k`` (:func:`lyapforce.linear.hurwitz_margin`);
    its Routh condition ``k_D (k_P + k'_F k) > β k_I k`` is affine in ``k``:

    .. math::

        k\,(β k_I - k'_F k_D) < k_D k_P .

    So the loop is stable at every ``k > 0`` iff ``k'_F k_D >= λ_M k_I`` (gains certified by
    (41)–(43) always are: they need ``k_I/k'_F < ρ < k_D/λ_M``), and otherwise up to
    ``k_D k_P / (λ_M k_I - k'_F k_D)`` (worst at ``β = λ_M``; the tangential channels
    ``β s² + k_D s + k_P`` do not involve ``k``).
``k_max_sampled``
    The same for the digital loop at the controller's period T with the sensor's filter and
    delay (:func:`lyapforce.sampled.sampled_verdict`, the exact ZOH discretisation), by
    a geometric scan of ratio 2^(1/16) and bisection on ``k`` of the largest spectral radius
    over a grid of ``β``. The loop is unstable in bands (the contact resonance aliases past
    the Nyquist frequency, stable stretches between), so this is the *first* loss on the
    scan; the narrow band just below ``β(π/T)²`` is checked explicitly, and a band narrower
    than the ratio elsewhere can be missed.
``approach_speed_max``
    The largest speed of the position set point towards the surface for which, after the
    impact, the arm never loses contact and the normal force never exceeds
    ``design.max_force``, worst case over ``k ∈ [k_min, k_max]`` and ``β ∈ [λ_m, λ_M]`` (a
    3 × 3 grid), for the problem's integral variant. It is computed from the *exact response
    of the linearised normal loop*: the point mass ``β`` along ``n`` (gravity compensated,
    ``B = βI`` frozen), driven by the digital law at T (exact ZOH, sensor filter and delay,
    the variant's integral, the speed-limited set point), from rest at
    ``simulation.start_offset`` in free space, through the exact impact instant (the free
    flight within a sample is a parabola), with the integral accumulated in free space, then
    on the linear spring ``f = k y``. Peak force and contact are read at the samples; a loss
    of contact is the first sample with penetration < 0. It is confirmed by nonlinear
    simulations (:func:`lyapforce.simulate.simulate`, point model of mass ``β``, unilateral
    contact, RK4) just below and just above the value.

Scope: everything here is for a frozen, isotropic ``B = βI`` and a frozen ``k`` (the
linearised loop), not a certificate for the arm's inertia set (see :mod:`lyapforce.polytopic`).
In contact every integral variant is the law (16): the steady state (12)–(13) and the paper's
theorem are unchanged; the variants differ in free space only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import StrEnum
from typing import Any

import numpy as np

from ._scan import SCAN_RATIO, first_loss, scan_method
from .closedloop import inertia_range, routh_stiffness_limit, stiffness_range
from .errors import SpecError
from .sampled import (
    discretize,
    nyquist_band_stiffness,
    plant_matrices,
    sensor_chain,
    spectral_radius,
    verdict_in_stiffness,
)
from .spec import ControllerSpec, Gains, PlantBounds, Problem, SensorSpec, to_dict
from .tolerances import SAMPLED_BISECTION_RTOL, SAMPLED_SPECTRAL_RTOL

__all__ = [
    "envelope_scope",
    "EnvelopeStatus",
    "SampledStiffnessLimit",
    "ApproachRuns",
    "ApproachLimit",
    "ApproachCheck",
    "ImpactMap",
    "Envelope",
    "k_max_continuous",
    "k_max_sampled",
    "approach_runs",
    "approach_speed_max",
    "confirm_approach",
    "impact_map",
    "envelope",
    "CONTINUOUS_APPROACH_PERIOD",
    "SPEED_RANGE",
    "STIFFNESS_RANGE",
]

#: Set-point speeds scanned for the approach, m/s.
SPEED_RANGE = (5.0e-3, 2.0)
#: Stiffness range scanned for ``k_max_sampled`` (N/m) and shown by the figure (foam to steel).
STIFFNESS_RANGE = (1.0, 1.0e10)
FIGURE_STIFFNESS = (1.0e3, 1.0e7)
#: Period of the digital loop standing in for a continuous-time controller (T = 0) in the
#: approach analysis, s.
CONTINUOUS_APPROACH_PERIOD = 1.0e-4
#: A run whose penetration or speed exceeds these is stopped as diverged (m, m/s).
_DIVERGED = 1.0


class EnvelopeStatus(StrEnum):
    """What an envelope number means; the text says what to try."""

    BOUNDED = "bounded"
    UNBOUNDED = "unbounded"
    UNSTABLE = "unstable at every stiffness"
    NOT_APPLICABLE = "not applicable"
    FAILS_SLOWEST = "fails at the slowest speed"
    ABOVE_RANGE = "passes at every speed scanned"
    STABLE_OVER_RANGE = "stable over the stiffness range scanned"

    def describe(self) -> str:
        """One sentence for a person."""
        return {
            "bounded": "the limit is finite: stiffer surfaces (or faster approaches) fail.",
            "unbounded": "stable at every stiffness k > 0 (k'_F k_D >= λ_M k_I).",
            "unstable at every stiffness": "the loop is unstable even on the softest surface "
            "scanned: lower the gains or the sample period.",
            "not applicable": "continuous-time controller: no sampled-data limit.",
            "fails at the slowest speed": "even the slowest approach scanned bounces or exceeds "
            "design.max_force; with integral = 'always' the integral winds up in free space "
            "(try 'in_contact' or 'clamped').",
            "passes at every speed scanned": "no speed in the scanned range fails.",
            "stable over the stiffness range scanned": "the digital loop is stable up to the "
            "stiffest surface scanned.",
        }[self.value]


def _sensor_of(sensor: Any) -> Any:
    return SensorSpec() if sensor is None else sensor


# --------------------------------------------------------------------------- stiffness limits
def k_max_continuous(gains: Gains, bounds: PlantBounds) -> float | None:
    """Largest k keeping the linearised continuous loop stable for B = βI, β ∈ [λ_m, λ_M].

    The Routh condition of the normal channel (:func:`lyapforce.linear.hurwitz_margin` is
    its relative margin) is affine in k: ``k_D k_P + k (k'_F k_D - β k_I) > 0`` (module
    docstring). The limit is its root at the β where it is tightest, ``β = λ_M``, solved in
    the derivation (:func:`lyapforce.closedloop.routh_stiffness_limit`).

    Parameters
    ----------
    gains : Gains
        k_P (N/m), k_D (N s/m), k_F, k_I (1/s).
    bounds : PlantBounds
        λ_m, λ_M, kg.

    Returns
    -------
    float or None
        ``k_D k_P / (λ_M k_I - k'_F k_D)`` N/m (stable for k below it, marginal at it), or
        None when the loop is stable at every k > 0 (``k'_F k_D >= λ_M k_I``).
    """
    _, lam_max, _ = inertia_range(bounds)
    return routh_stiffness_limit(gains, lam_max)


@dataclass(frozen=True)
class SampledStiffnessLimit:
    """The largest stiffness for which the digital loop is stable (sensor in the loop).

    Attributes
    ----------
    k_max : float or None
        N/m; None when no sampled-data limit applies (T = 0) or the loop is stable up to
        ``k_range[1]``; 0 when it is unstable at ``k_range[0]``.
    status : EnvelopeStatus
        bounded, unstable at every stiffness, not applicable, or stable over the range.
    sample_period : float
        T, s.
    bracket : (float, float)
        Final bisection bracket, N/m.
    worst_beta : float or None
        The inertia (kg) whose loop first loses stability above ``k_max``.
    spectral_radius_above : float or None
        Largest spectral radius at the unstable end of the bracket.
    betas : tuple of float
        The inertias checked, kg.
    method : str
        How it was found (:func:`lyapforce._scan.scan_method`): the first loss on a geometric
        scan, so a band of instability narrower than the scan's ratio can be missed.
    """

    k_max: float | None
    status: EnvelopeStatus
    sample_period: float
    bracket: tuple[float, float]
    worst_beta: float | None
    spectral_radius_above: float | None
    betas: tuple[float, ...]
    method: str = ""


def k_max_sampled(
    gains: Gains,
    bounds: PlantBounds,
    T: float,
    *,
    sensor: Any = None,
    n_beta: int = 5,
    k_range: tuple[float, float] = STIFFNESS_RANGE,
    rtol: float = SAMPLED_BISECTION_RTOL,
    ratio: float = SCAN_RATIO,
) -> SampledStiffnessLimit:
    """Largest k for which the digital loop at T (filter, delay, ZOH) is stable over β.

    k is scanned upward from ``k_range[0]`` geometrically by ``ratio`` (default 2^(1/16)),
    and at the middle of each β's band of instability next to Nyquist
    (:func:`lyapforce.sampled.nyquist_band_stiffness`: from the Jury root of
    ``k_D tan(ωT/2) = βω`` to ``β(π/T)²``, narrower than the ratio when ``k_D T/β`` is
    small), until :func:`lyapforce.sampled.sampled_verdict` at ``k`` (the sensor in the loop,
    ``n_beta`` geometric β in ``[λ_m, λ_M]``) is unstable; then the bracket is bisected to
    relative width ``rtol`` (:func:`lyapforce._scan.first_loss`). Stability is not monotone in
    k (above the first band the aliased loop can be stable again): this is the first loss on
    the scan, and a band of instability narrower than the ratio elsewhere can be missed.

    Parameters
    ----------
    gains : Gains
        Controller gains.
    bounds : PlantBounds
        λ_m, λ_M, kg.
    T : float
        Sample period, s (0: continuous time, ``not applicable``).
    sensor : SensorSpec, optional
        Filter and delay of the force signal.
    n_beta : int
        Inertias checked (>= 2, endpoints included).
    k_range : (float, float)
        Scan range, N/m.
    rtol : float
        Relative width of the final bracket.
    ratio : float
        Ratio of the geometric scan (> 1).

    Returns
    -------
    SampledStiffnessLimit
    """
    lam_min, lam_max, _ = inertia_range(bounds)
    betas = np.unique(np.geomspace(lam_min, lam_max, max(int(n_beta), 2)))
    bt = tuple(float(b) for b in betas)
    how = scan_method(ratio)
    if T <= 0:
        return SampledStiffnessLimit(None, EnvelopeStatus.NOT_APPLICABLE, 0.0, (0.0, 0.0), None,
                                     None, bt, how)
    lo_k, hi_k = float(k_range[0]), float(k_range[1])

    verdict = verdict_in_stiffness(gains, bounds, T, sensor=sensor, n_grid=n_beta)

    def stable(k: float) -> tuple[bool, tuple[float, float]]:
        v = verdict(k)
        return v.stable, (v.spectral_radius, v.worst_B[0][0])

    bands = (nyquist_band_stiffness(gains.kd, b, T) for b in bt)
    extra = [math.sqrt(lo * hi) for lo, hi in (b for b in bands if b is not None)]
    good, _, bad, bad_info = first_loss(stable, lo_k, hi_k, rtol, ratio=ratio, extra=extra)
    if bad is None:
        return SampledStiffnessLimit(None, EnvelopeStatus.STABLE_OVER_RANGE, T, (good, good), None,
                                     None, bt, how)
    bad_r, bad_b = bad_info
    if good is None:
        return SampledStiffnessLimit(0.0, EnvelopeStatus.UNSTABLE, T, (0.0, lo_k), bad_b, bad_r, bt,
                                     how)
    return SampledStiffnessLimit(good, EnvelopeStatus.BOUNDED, T, (good, bad), bad_b, bad_r, bt, how)


# --------------------------------------------------------------------------- the approach
def _normal_plant(beta: float, k: float, T: float) -> tuple[np.ndarray, np.ndarray]:
    """ZOH plant of the normal channel on ``(y, v)``, y the penetration (m), v = ẏ.

    Taken from :func:`lyapforce.sampled.plant_matrices` / :func:`~lyapforce.sampled.discretize`
    with ``n = e_z``: their channel ``(ẋ_z, e_z)`` with ``y = -e_z + const``; the input is
    ``u - g`` along n, so that ``β ÿ = (u - g) - k y``.
    """
    A, Bp = plant_matrices(float(beta), float(k), (0.0, 0.0, 1.0))
    Phi, Gam = discretize(A, Bp, T)
    idx = [2, 5]
    M = np.array([[0.0, -1.0], [1.0, 0.0]])  # (y, v) = M (v, e_z)
    return M @ Phi[np.ix_(idx, idx)] @ M.T, M @ Gam[idx, 2]


@dataclass(frozen=True, eq=False)
class ApproachRuns:
    """Outcomes of the linearised normal loop for a batch of (β, k, speed) (arrays, one per run).

    Attributes
    ----------
    beta, stiffness, speed : ndarray
        Inertia (kg), stiffness (N/m) and set-point speed (m/s) of each run.
    peak_force : ndarray
        Largest normal force after the impact, N (at the samples; inf when diverged).
    lost_contact : ndarray of bool
        A sample after the impact with penetration < 0.
    impacted : ndarray of bool
        Whether the arm reached the surface within the run.
    impact_speed : ndarray
        Speed at the impact instant, m/s.
    impact_integral : ndarray
        The force integral held at the impact, N s.
    impact_time : ndarray
        Time from the start to the impact, s.
    max_force : float or None
        The force limit applied, N.
    """

    beta: np.ndarray
    stiffness: np.ndarray
    speed: np.ndarray
    peak_force: np.ndarray
    lost_contact: np.ndarray
    impacted: np.ndarray
    impact_speed: np.ndarray
    impact_integral: np.ndarray
    impact_time: np.ndarray
    max_force: float | None

    @property
    def ok(self) -> np.ndarray:
        """Runs that hit, never lost contact and stayed at or below ``max_force``."""
        good = self.impacted & ~self.lost_contact & np.isfinite(self.peak_force)
        if self.max_force is not None:
            good &= self.peak_force <= self.max_force
        return good


def approach_runs(
    gains: Gains,
    beta: Any,
    stiffness: Any,
    speed: Any,
    *,
    T: float,
    f_dn: float,
    setpoint_depth: float,
    start_offset: float,
    settle: float,
    sensor: Any = None,
    controller: ControllerSpec | None = None,
    max_force: float | None = None,
) -> ApproachRuns:
    r"""The exact response of the linearised normal loop from rest in free space, batched.

    For each run: the point mass β starts at rest ``start_offset`` m before the plane
    (penetration ``y = -start_offset``), the set point starts there and moves into the
    surface at ``speed`` m/s up to the penetration ``setpoint_depth`` = ``n^T(x_d - x_0)``.
    The digital law at T, along n,

    .. math::

        u - g = -k_D v + k_P (y_r - y) + f_d + k_F (f_d - m) + k_I I,

    with ``m`` the measured force (sensor chain of :func:`lyapforce.sampled.sensor_chain` on
    ``f = k y`` after the impact, 0 before) and ``I`` updated as the variant says, drives the
    exact ZOH plant :func:`_normal_plant`. The impact instant within a sample is exact (free
    flight under the held command is a parabola); from it the held command acts on the
    spring for the rest of the sample. Each run continues ``settle`` s after its impact.

    Parameters
    ----------
    gains : Gains
        Controller gains.
    beta, stiffness, speed : array_like
        Broadcast together: inertia (kg), stiffness (N/m), set-point speed (m/s, > 0).
    T : float
        Sample period, s.
    f_dn : float
        Desired normal force, N.
    setpoint_depth : float
        ``n^T(x_d - x_0)``, m (> 0: behind the surface).
    start_offset : float
        Distance of the start from the surface, m (> 0).
    settle : float
        Time simulated after each impact, s.
    sensor : SensorSpec, optional
        Filter and delay (noise is not part of the linear analysis).
    controller : ControllerSpec, optional
        The integral variant (default ``always``).
    max_force : float, optional
        Force limit of :attr:`ApproachRuns.ok`, N.

    Returns
    -------
    ApproachRuns
    """
    cs = controller or ControllerSpec()
    b_arr, k_arr, v_arr = (np.asarray(a, dtype=float).ravel() for a in
                           np.broadcast_arrays(beta, stiffness, speed))
    nb = b_arr.size
    if start_offset <= 0:
        raise SpecError("simulation.start_offset", "the approach needs a start off the surface (> 0 m).")
    if np.any(v_arr <= 0):
        raise SpecError("speed", "set-point speeds must be > 0 m/s.")
    As, Bs, Cs, Ds = sensor_chain(sensor, T)
    bs, cs_row, ds = Bs[:, 0], Cs[0], float(Ds[0, 0])
    # Plants: one per distinct beta (free) and (beta, k) (contact).
    free_cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}
    cont_cache: dict[tuple[float, float], tuple[np.ndarray, np.ndarray]] = {}
    Pf = np.empty((nb, 2, 2))
    Gf = np.empty((nb, 2))
    Pc = np.empty((nb, 2, 2))
    Gc = np.empty((nb, 2))
    for i in range(nb):
        bk, kk = float(b_arr[i]), float(k_arr[i])
        if bk not in free_cache:
            free_cache[bk] = _normal_plant(bk, 0.0, T)
        if (bk, kk) not in cont_cache:
            cont_cache[(bk, kk)] = _normal_plant(bk, kk, T)
        Pf[i], Gf[i] = free_cache[bk]
        Pc[i], Gc[i] = cont_cache[(bk, kk)]
    kp, kd, kf, ki = gains.kp, gains.kd, gains.kf, gains.ki
    variant, limit, thr = cs.integral, cs.integral_limit, cs.threshold(f_dn)

    y = np.full(nb, -float(start_offset))
    v = np.zeros(nb)
    integ = np.zeros(nb)
    S = np.zeros((nb, As.shape[0]))
    contact = np.zeros(nb, dtype=bool)
    done = np.zeros(nb, dtype=bool)
    peak = np.zeros(nb)
    lost = np.zeros(nb, dtype=bool)
    t_imp = np.full(nb, np.nan)
    v_imp = np.full(nb, np.nan)
    i_imp = np.full(nb, np.nan)
    t_free_cap = (start_offset + max(setpoint_depth, 0.0)) / v_arr + settle + 1.0
    t_end = t_free_cap.copy()
    steps = int(math.ceil(float(np.max(t_end)) / T)) + 1
    for j in range(steps):
        t = j * T
        active = ~done
        if not active.any():
            break
        yr = np.minimum(-start_offset + v_arr * t, setpoint_depth)
        r = np.where(contact, k_arr * y, 0.0)
        m = S @ cs_row + ds * r
        w = -kd * v + kp * (yr - y) + f_dn + kf * (f_dn - m) + ki * integ
        dI = T * (f_dn - m)
        if variant == "always":
            integ = integ + dI
        elif variant == "in_contact":
            integ = integ + np.where(m > thr, dI, 0.0)
        else:
            integ = np.clip(integ + dI, -limit, limit)
        S = S @ As.T + np.outer(r, bs)
        y_c = Pc[:, 0, 0] * y + Pc[:, 0, 1] * v + Gc[:, 0] * w
        v_c = Pc[:, 1, 0] * y + Pc[:, 1, 1] * v + Gc[:, 1] * w
        y_f = Pf[:, 0, 0] * y + Pf[:, 0, 1] * v + Gf[:, 0] * w
        v_f = Pf[:, 1, 0] * y + Pf[:, 1, 1] * v + Gf[:, 1] * w
        y_new = np.where(contact, y_c, y_f)
        v_new = np.where(contact, v_c, v_f)
        hit = active & ~contact & (y_f >= 0.0)
        for i in np.nonzero(hit)[0]:
            a = w[i] / b_arr[i]
            # y + v τ + a τ²/2 = 0 on (0, T]: the first crossing of the free parabola.
            tau = _first_root(y[i], v[i], a, T)
            vi = v[i] + a * tau
            P, G = _normal_plant(b_arr[i], k_arr[i], T - tau) if T - tau > 0 else (np.eye(2), np.zeros(2))
            st = P @ np.array([0.0, vi]) + G * w[i]
            y_new[i], v_new[i] = st
            t_imp[i], v_imp[i], i_imp[i] = t + tau, vi, integ[i]
            t_end[i] = t + tau + settle
        # Contact runs (including those that just hit) after this step.
        was = contact & active
        lost |= was & (y_new < 0.0)
        contact = contact | hit
        pk = np.where(contact & active, k_arr * y_new, 0.0)
        peak = np.maximum(peak, pk)
        diverged = active & ~(np.abs(y_new) < _DIVERGED)
        peak[diverged] = np.inf
        y, v = np.where(active, y_new, y), np.where(active, v_new, v)
        done |= lost | diverged | (t + T >= t_end)
    return ApproachRuns(b_arr, k_arr, v_arr, peak, lost, contact, v_imp, i_imp, t_imp, max_force)


def _first_root(y: float, v: float, a: float, T: float) -> float:
    """Smallest τ in (0, T] with ``y + v τ + a τ²/2 = 0`` (y < 0 <= the value at T)."""
    if abs(a) * T < 1e-12 * max(abs(v), 1e-300):
        return min(T, max(0.0, -y / v))
    disc = max(v * v - 2.0 * a * y, 0.0)
    roots = [(-v + s * math.sqrt(disc)) / a for s in (1.0, -1.0)]
    cands = [r for r in roots if 0.0 <= r <= T * (1 + 1e-12)]
    return min(cands) if cands else T


@dataclass(frozen=True)
class ApproachLimit:
    """The largest set-point approach speed with no bounce and peak force within the limit.

    Attributes
    ----------
    speed_max : float or None
        m/s: every scanned speed up to it passes for every (β, k) of the grid; None when the
        slowest speed scanned already fails.
    status : EnvelopeStatus
        bounded, fails at the slowest speed, or passes at every speed scanned.
    bracket : (float, float)
        Last passing and first failing speed, m/s.
    worst_beta, worst_stiffness : float or None
        The (β, k) that fails first above ``speed_max`` (kg, N/m).
    failure : str or None
        Why it fails there ("loses contact", "peak force … N above design.max_force").
    peak_force : float or None
        Worst peak force over the grid at ``speed_max``, N.
    impact_speed : float or None
        Worst impact speed over the grid at ``speed_max``, m/s.
    integral : str
        The integral variant analysed.
    max_force : float or None
        The force limit applied, N (None: only loss of contact counts).
    betas, stiffnesses : tuple of float
        The grid, kg and N/m.
    speeds : tuple of float
        The speeds of the first scan, m/s.
    scan_ok : tuple of bool
        Whether each of them passed.
    sample_period : float
        T of the analysis, s.
    unstable_loop : str or None
        ``"free space"`` when the digital loop is unstable before contact (the free mass under
        sampled PD), ``"contact"`` when it is unstable in contact at every (β, k) of the grid;
        then ``failure`` says so and no speed can pass. None otherwise.
    start_offset : float
        Distance of the start from the surface, m: the speed is that of the set point moving
        from there into the surface (the arm starts at rest, so it hits at ``impact_speed``).
    """

    speed_max: float | None
    status: EnvelopeStatus
    bracket: tuple[float, float]
    worst_beta: float | None
    worst_stiffness: float | None
    failure: str | None
    peak_force: float | None
    impact_speed: float | None
    integral: str
    max_force: float | None
    betas: tuple[float, ...]
    stiffnesses: tuple[float, ...]
    speeds: tuple[float, ...]
    scan_ok: tuple[bool, ...]
    sample_period: float
    unstable_loop: str | None = None
    start_offset: float = 0.0


def _free_space_radius(gains: Gains, beta: float, T: float) -> float:
    """Spectral radius of the normal channel before contact: the free mass β under sampled PD.

    In free space the measured force is 0, so the integral is an open-loop input whatever the
    variant, and the loop on ``(y, v)`` is the ZOH plant :func:`_normal_plant` at ``k = 0``
    with ``w = -k_P y - k_D v`` (the tangential channels are the same loop).
    """
    P, G = _normal_plant(beta, 0.0, T)
    return float(np.max(np.abs(np.linalg.eigvals(P + np.outer(G, [-gains.kp, -gains.kd])))))


def _grid(lo: float, hi: float, n: int) -> np.ndarray:
    return np.unique(np.geomspace(lo, hi, n)) if hi > lo else np.array([lo])


def approach_speed_max(
    gains: Gains,
    bounds: PlantBounds,
    stiffness: tuple[float, float],
    *,
    T: float,
    f_dn: float,
    setpoint_depth: float,
    start_offset: float,
    settle: float,
    sensor: Any = None,
    controller: ControllerSpec | None = None,
    max_force: float | None = None,
    speeds: tuple[float, float] = SPEED_RANGE,
    n_scan: int = 16,
    n_refine: int = 8,
    rounds: int = 2,
) -> ApproachLimit:
    """Largest set-point speed passing :func:`approach_runs` for every (β, k) of a 3 × 3 grid.

    Speeds are scanned geometrically over ``speeds``; the bracket between the last speed that
    passes (all lower ones passing too) and the first that fails is refined ``rounds`` times
    with ``n_refine`` interior speeds.

    Parameters
    ----------
    gains : Gains
        Controller gains.
    bounds : PlantBounds
        λ_m, λ_M, kg.
    stiffness : (float, float)
        ``(k_min, k_max)``, N/m.
    T : float
        Sample period, s (> 0).
    f_dn : float
        Desired normal force, N.
    setpoint_depth : float
        ``n^T(x_d - x_0)``, m.
    start_offset : float
        Start distance from the surface, m.
    settle : float
        Time simulated after the impact, s.
    sensor : SensorSpec, optional
        Filter and delay.
    controller : ControllerSpec, optional
        Integral variant.
    max_force : float, optional
        Force limit, N.
    speeds : (float, float)
        Scan range, m/s.
    n_scan, n_refine, rounds : int
        Scan points, refinement points per round, rounds.

    Returns
    -------
    ApproachLimit
    """
    cs = controller or ControllerSpec()
    lam_min, lam_max, _ = inertia_range(bounds)
    betas = _grid(lam_min, lam_max, 3)
    ks = _grid(float(stiffness[0]), float(stiffness[1]), 3)
    BB, KK = (a.ravel() for a in np.meshgrid(betas, ks, indexing="ij"))
    ng = BB.size

    def run(vs: np.ndarray) -> tuple[ApproachRuns, np.ndarray]:
        V = np.repeat(vs, ng)
        res = approach_runs(
            gains, np.tile(BB, vs.size), np.tile(KK, vs.size), V, T=T, f_dn=f_dn,
            setpoint_depth=setpoint_depth, start_offset=start_offset, settle=settle,
            sensor=sensor, controller=cs, max_force=max_force,
        )
        return res, res.ok.reshape(vs.size, ng).all(axis=1)

    scan = np.geomspace(speeds[0], speeds[1], n_scan)
    stable_below = 1.0 - SAMPLED_SPECTRAL_RTOL
    free = [_free_space_radius(gains, float(b), T) for b in betas]
    if max(free) >= stable_below:  # no speed can pass: say why, not what the runs show
        i = int(np.argmax(free))
        common = dict(integral=cs.integral, max_force=max_force, betas=tuple(map(float, betas)),
                      stiffnesses=tuple(map(float, ks)), speeds=tuple(map(float, scan)),
                      scan_ok=(False,) * scan.size, sample_period=float(T),
                      start_offset=float(start_offset))
        why = (f"the digital loop is unstable in free space, before contact (spectral radius "
               f"{free[i]:.4g} at β = {betas[i]:.4g} kg): lower k_D or the sample period")
        return ApproachLimit(None, EnvelopeStatus.FAILS_SLOWEST, (0.0, float(scan[0])),
                             float(betas[i]), None, why, None, None, **common,
                             unstable_loop="free space")
    radius = np.array([spectral_radius(gains, float(b), float(k), T, sensor=sensor)
                       for b, k in zip(BB, KK, strict=True)])
    res, ok = run(scan)
    scan_ok = tuple(bool(o) for o in ok)
    common = dict(integral=cs.integral, max_force=max_force, betas=tuple(map(float, betas)),
                  stiffnesses=tuple(map(float, ks)), speeds=tuple(map(float, scan)),
                  scan_ok=scan_ok, sample_period=float(T), start_offset=float(start_offset))
    if np.all(radius >= stable_below):
        i = int(np.argmin(radius))
        why = (f"the digital loop is unstable in contact at every stiffness of the problem "
               f"(spectral radius {radius[i]:.4g} or more, k from {ks[0]:.4g} to {ks[-1]:.4g} "
               f"N/m): lower the gains or the sample period")
        return ApproachLimit(None, EnvelopeStatus.FAILS_SLOWEST, (0.0, float(scan[0])),
                             float(BB[i]), float(KK[i]), why, None, None, **common,
                             unstable_loop="contact")
    if not ok[0]:
        wb, wk, why = _first_failure(res, 0, ng, max_force, radius)
        return ApproachLimit(None, EnvelopeStatus.FAILS_SLOWEST, (0.0, float(scan[0])), wb, wk,
                             why, None, None, **common)
    i_fail = int(np.argmin(ok)) if not ok.all() else None
    if i_fail is None:
        pk, vi = _worst_at(res, n_scan - 1, ng)
        return ApproachLimit(float(scan[-1]), EnvelopeStatus.ABOVE_RANGE,
                             (float(scan[-1]), float(scan[-1])), None, None, None, pk, vi, **common)
    good, bad = float(scan[i_fail - 1]), float(scan[i_fail])
    good_res, good_i = res, i_fail - 1
    bad_res, bad_i = res, i_fail
    for _ in range(rounds):
        mid = np.geomspace(good, bad, n_refine + 2)[1:-1]
        r2, ok2 = run(mid)
        if ok2.all():
            good, good_res, good_i = float(mid[-1]), r2, mid.size - 1
            continue
        f = int(np.argmin(ok2))
        if f > 0:
            good, good_res, good_i = float(mid[f - 1]), r2, f - 1
        bad, bad_res, bad_i = float(mid[f]), r2, f
    wb, wk, why = _first_failure(bad_res, bad_i, ng, max_force, radius)
    pk, vi = _worst_at(good_res, good_i, ng)
    return ApproachLimit(good, EnvelopeStatus.BOUNDED, (good, bad), wb, wk, why, pk, vi, **common)


def _block(res: ApproachRuns, i: int, ng: int) -> slice:
    return slice(i * ng, (i + 1) * ng)


def _worst_at(res: ApproachRuns, i: int, ng: int) -> tuple[float, float]:
    s = _block(res, i, ng)
    return float(np.max(res.peak_force[s])), float(np.nanmax(res.impact_speed[s]))


def _distinct(a: float, b: float, sig: int = 4) -> tuple[str, str]:
    """``a`` and ``b`` with enough significant digits (from ``sig``, up to 15) to differ."""
    for n in range(sig, 16):
        sa, sb = f"{a:.{n}g}", f"{b:.{n}g}"
        if sa != sb:
            break
    return sa, sb


def _first_failure(res: ApproachRuns, i: int, ng: int, max_force: float | None,
                   radius: np.ndarray) -> tuple[float, float, str]:
    """The first failing run of speed block ``i`` and why (``radius``: contact loop per run)."""
    s = _block(res, i, ng)
    ok = res.ok[s]
    j = int(np.argmin(ok))
    b, k = float(res.beta[s][j]), float(res.stiffness[s][j])
    if radius[j] >= 1.0 - SAMPLED_SPECTRAL_RTOL:
        why = (f"the digital loop is unstable in contact at this stiffness (spectral radius "
               f"{radius[j]:.4g})")
    elif not res.impacted[s][j]:
        why = "never reaches the surface"
    elif not np.isfinite(res.peak_force[s][j]):
        why = "diverges after the impact"
    elif res.lost_contact[s][j]:
        why = "loses contact after the impact"
    else:
        pk, mf = _distinct(float(res.peak_force[s][j]), float(max_force))  # type: ignore[arg-type]
        why = f"peak force {pk} N above design.max_force = {mf} N"
    return b, k, why


# --------------------------------------------------------------------------- nonlinear check
@dataclass(frozen=True)
class ApproachCheck:
    """A nonlinear simulation at one set-point speed, against the envelope's prediction.

    Attributes
    ----------
    speed : float
        Set-point speed, m/s.
    predicted_ok : bool
        What the linearised analysis predicts (pass below ``speed_max``, fail above).
    peak_force : float
        Largest normal force after the impact, N.
    contact_losses : int
        Bounces.
    ok : bool
        No bounce and peak within ``design.max_force``.
    agrees : bool
        ``ok == predicted_ok``.
    """

    speed: float
    predicted_ok: bool
    peak_force: float
    contact_losses: int
    ok: bool
    agrees: bool


def confirm_approach(
    problem: Problem,
    gains: Gains,
    limit: ApproachLimit,
    *,
    margin: float = 0.05,
    settle: float | None = None,
) -> tuple[ApproachCheck, ...]:
    """Nonlinear simulations just below and just above ``limit.speed_max``.

    Runs :func:`lyapforce.simulate.simulate` (``unplanned`` scenario, no tangential offset)
    on the point model with constant isotropic inertia ``worst_beta`` and the stiffness
    ``worst_stiffness`` of the limit, with unilateral contact and the problem's sensor and
    integral variant, at ``(1 ∓ margin) speed_max``.

    Parameters
    ----------
    problem : Problem
        The problem (plane, task, T, sensor, controller, design.max_force).
    gains : Gains
        The gains.
    limit : ApproachLimit
        A bounded limit (others return no checks).
    margin : float
        Relative distance of the two speeds from the limit.
    settle : float, optional
        Time after the impact, s; default ``problem.simulation.duration``.

    Returns
    -------
    tuple of ApproachCheck
        Below, then above (empty when the limit is not bounded).
    """
    if limit.status is not EnvelopeStatus.BOUNDED or limit.speed_max is None:
        return ()
    from .robots import PointRobot
    from .simulate import SensorModel, simulate
    from .spec import RobotSpec

    beta, k = float(limit.worst_beta), float(limit.worst_stiffness)  # type: ignore[arg-type]
    env = replace(problem.environment, stiffness=k, stiffness_min=k, stiffness_max=k)
    robot = PointRobot(masses=(beta, beta, beta), weights=np.zeros((3, 3)))
    settle = problem.simulation.duration if settle is None else float(settle)
    depth = _setpoint_depth(problem)
    out = []
    for factor, predicted in ((1.0 - margin, True), (1.0 + margin, False)):
        speed = limit.speed_max * factor
        cspec = replace(problem.controller, approach_speed_limit=speed)
        prob = replace(problem, robot=RobotSpec(name="point"), environment=env, controller=cspec)
        duration = (problem.simulation.start_offset + max(depth, 0.0)) / speed + settle
        T = limit.sample_period
        res = simulate(prob, gains, scenario="unplanned", robot=robot, duration=duration,
                       sample_period=T, tangential_offset=0.0, compute_lyapunov=False,
                       sensor=SensorModel.from_spec(replace(problem.sensor, noise_std=0.0)))
        m = res.metrics
        peak = float(m.force_overshoot + problem.task.force)
        ok = m.contact_losses == 0 and not m.diverged and (
            limit.max_force is None or peak <= limit.max_force
        )
        out.append(ApproachCheck(float(speed), predicted, peak, int(m.contact_losses), bool(ok),
                                 bool(ok) == predicted))
    return tuple(out)


def _setpoint_depth(problem: Problem) -> float:
    env = problem.environment
    return float(env.n @ (np.asarray(problem.task.position) - env.x0))


def _approach_loop(problem: Problem) -> dict[str, Any]:
    """The loop and task keywords of :func:`approach_runs` for a problem.

    T, or :data:`CONTINUOUS_APPROACH_PERIOD` with an ideal sensor standing in for a
    continuous-time controller (T = 0); the task's force and set-point depth; the start offset
    and settling time of ``[simulation]``; ``[sensor]`` and ``[controller]``.
    """
    T = float(problem.simulation.sample_period)
    return dict(T=T if T > 0 else CONTINUOUS_APPROACH_PERIOD, f_dn=float(problem.task.force),
                setpoint_depth=_setpoint_depth(problem),
                start_offset=float(problem.simulation.start_offset),
                settle=float(problem.simulation.duration), sensor=problem.sensor if T > 0 else None,
                controller=problem.controller)


# --------------------------------------------------------------------------- the figure's data
@dataclass(frozen=True, eq=False)
class ImpactMap:
    """Peak force and overshoot over set-point speed × stiffness, at β = λ_M.

    Attributes
    ----------
    stiffness : ndarray
        N/m (log grid, foam to steel).
    speed : ndarray
        m/s.
    peak_force : ndarray
        (speed, stiffness) largest force after the impact, N; nan where the loop is unstable.
    lost_contact : ndarray of bool
        (speed, stiffness).
    f_dn : float
        Desired force, N (overshoot ratio = peak / f_dn).
    beta : float
        Inertia used, kg.
    """

    stiffness: np.ndarray
    speed: np.ndarray
    peak_force: np.ndarray
    lost_contact: np.ndarray
    f_dn: float
    beta: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return to_dict({"stiffness": self.stiffness, "speed": self.speed,
                        "peak_force": self.peak_force, "lost_contact": self.lost_contact,
                        "f_dn": self.f_dn, "beta": self.beta})


def impact_map(
    gains: Gains,
    beta: float,
    *,
    T: float,
    f_dn: float,
    setpoint_depth: float,
    start_offset: float,
    settle: float,
    sensor: Any = None,
    controller: ControllerSpec | None = None,
    k_stable: float | None = None,
    stiffness: tuple[float, float] = FIGURE_STIFFNESS,
    speeds: tuple[float, float] = SPEED_RANGE,
    n_k: int = 17,
    n_v: int = 12,
) -> ImpactMap:
    """:func:`approach_runs` over a speed × stiffness grid (the envelope's figure).

    Parameters
    ----------
    gains : Gains
        Controller gains.
    beta : float
        Inertia, kg.
    T : float
        Sample period, s.
    f_dn : float
        Desired force, N.
    setpoint_depth, start_offset, settle : float
        As in :func:`approach_runs`.
    sensor : SensorSpec, optional
        Filter and delay.
    controller : ControllerSpec, optional
        Integral variant.
    k_stable : float, optional
        Stiffness above which the digital loop is unstable (left nan), N/m.
    stiffness, speeds : (float, float)
        Ranges, N/m and m/s.
    n_k, n_v : int
        Grid sizes.

    Returns
    -------
    ImpactMap
    """
    ks = np.geomspace(stiffness[0], stiffness[1], n_k)
    vs = np.geomspace(speeds[0], speeds[1], n_v)
    V, K = np.meshgrid(vs, ks, indexing="ij")
    stable = np.ones_like(K, dtype=bool) if k_stable is None else K < k_stable
    peak = np.full(K.shape, np.nan)
    lost = np.zeros(K.shape, dtype=bool)
    if stable.any():
        res = approach_runs(gains, beta, K[stable], V[stable], T=T, f_dn=f_dn,
                            setpoint_depth=setpoint_depth, start_offset=start_offset,
                            settle=settle, sensor=sensor, controller=controller)
        pf = np.where(np.isfinite(res.peak_force), res.peak_force, np.nan)
        peak[stable] = pf
        lost[stable] = res.lost_contact
    return ImpactMap(ks, vs, peak, lost, float(f_dn), float(beta))


# --------------------------------------------------------------------------- the envelope
@dataclass(frozen=True, eq=False)
class Envelope:
    """The envelope of one gain set and loop (module docstring).

    Attributes
    ----------
    gains : Gains
        The gains analysed.
    lambda_min, lambda_max : float
        Inertia bounds, kg.
    stiffness_range : (float, float)
        The problem's ``[k_min, k_max]``, N/m.
    sample_period : float
        T, s (0: continuous).
    sensor : SensorSpec
        Filter and delay of the loop.
    controller : ControllerSpec
        Integral variant and approach-speed limit.
    k_max_continuous : float or None
        N/m; None: stable at every k > 0.
    k_max_sampled : SampledStiffnessLimit
        The digital loop's limit.
    approach : ApproachLimit
        The approach-speed limit.
    checks : tuple of ApproachCheck
        Nonlinear simulations below and above the approach limit.
    impact : ImpactMap or None
        The figure's data.
    integral_at_equilibrium : float
        Largest ``|I_∞| = k_P |n^T(x_∞ - x_d)| / k_I`` over ``[k_min, k_max]``, N s: a clamp
        below it stops the loop short of (12)–(13).
    notes : tuple of str
        Scope and anything amiss.
    requirement : EnvelopeRequirement or None
        Whether the gains meet ``design.max_force`` / ``design.approach_speed`` (from the
        design, when the problem sets them).
    """

    gains: Gains
    lambda_min: float
    lambda_max: float
    stiffness_range: tuple[float, float]
    sample_period: float
    sensor: SensorSpec
    controller: ControllerSpec
    k_max_continuous: float | None
    k_max_sampled: SampledStiffnessLimit
    approach: ApproachLimit
    checks: tuple[ApproachCheck, ...]
    impact: ImpactMap | None
    integral_at_equilibrium: float
    notes: tuple[str, ...] = field(default_factory=tuple)
    requirement: Any = None

    def summary(self) -> str:
        """One line: "stable on surfaces up to … N/m at T = … ms with a … Hz filter; …"."""
        ks = self.k_max_sampled
        if self.sample_period <= 0:
            kc = self.k_max_continuous
            stab = ("stable on surfaces of every stiffness (continuous time)" if kc is None
                    else f"stable on surfaces up to {kc:.3g} N/m (continuous time)")
        elif ks.status is EnvelopeStatus.UNSTABLE:
            stab = f"unstable on every surface at T = {self.sample_period * 1e3:g} ms"
        else:
            top = (f"up to {ks.k_max:.3g} N/m" if ks.k_max is not None
                   else f"beyond {STIFFNESS_RANGE[1]:.0e} N/m")
            stab = f"stable on surfaces {top} at T = {self.sample_period * 1e3:g} ms"
            s = self.sensor
            filt = (f"with a {s.cutoff_hz:g} Hz filter" if s.cutoff_hz is not None
                    else "with no force filter")
            if s.delay_samples:
                filt += f" and a {s.delay_samples}-sample delay"
            stab += " " + filt
        a = self.approach
        if a.unstable_loop is not None:
            app = f"no approach: {a.failure}"
        elif a.status is EnvelopeStatus.FAILS_SLOWEST:
            app = (f"no bounce-free approach down to {SPEED_RANGE[0]:g} m/s "
                   f"({a.integral} integral: {a.failure})")
        elif a.status is EnvelopeStatus.ABOVE_RANGE:
            app = (f"bounce-free approach at every set-point speed up to {a.speed_max:.3g} m/s "
                   f"scanned{self._impact_text()}")
        else:
            app = f"bounce-free approach up to {a.speed_max:.3g} m/s{self._impact_text()}"
        return f"{stab}; {app}"

    def _impact_text(self) -> str:
        a = self.approach
        vi = "" if a.impact_speed is None else f", impact at {a.impact_speed:.3g} m/s"
        return f" (set point from {a.start_offset * 1e3:.3g} mm off the surface{vi})"

    def approach_scope(self) -> str:
        """What ``approach_speed_max`` is: the set-point speed from the start offset."""
        a = self.approach
        vi = ("" if a.impact_speed is None else
              f"; at that speed the arm hits the surface at up to {a.impact_speed:.4g} m/s")
        return (f"speed of the position set point moving into the surface from rest "
                f"{a.start_offset * 1e3:.4g} mm off it (simulation.start_offset), not the impact "
                f"speed{vi}; worst case over k in [k_min, k_max] and β in [λ_m, λ_M], "
                f"{a.integral} integral")

    def k_max_sampled_scope(self) -> str:
        """What loop ``k_max_sampled`` covers: ZOH at T, the force filter and delay given."""
        if self.sample_period <= 0:
            return "continuous-time controller: no digital loop"
        s = self.sensor
        filt = ("no force filter" if s.cutoff_hz is None else
                f"a {s.cutoff_hz:g} Hz force filter of order {s.filter_order}"
                + (f" (damping {s.damping:g})" if s.filter_order == 2 else ""))
        dly = (f"a {s.delay_samples}-sample transport delay on the force signal"
               if s.delay_samples else "no transport delay on the force signal")
        return (f"the digital loop with zero-order hold at T = {self.sample_period * 1e3:g} ms, "
                f"{filt} and {dly}; no computation/command delay (the command acts at the "
                f"sample it is computed from); isotropic β in [λ_m, λ_M]")

    @property
    def scope(self) -> Any:
        """What the envelope covers (:func:`envelope_scope` at its sample period)."""
        return envelope_scope(self.sample_period)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form: the three numbers first, then the details (``scope``: the one scope
        object of every ``--json`` and ``report.json``)."""
        return {
            "k_max_continuous": self.k_max_continuous,
            "k_max_sampled": self.k_max_sampled.k_max,
            "approach_speed_max": self.approach.speed_max,
            "summary": self.summary(),
            "scope": self.scope.document(),
            "gains": to_dict(self.gains),
            "lambda_min": self.lambda_min,
            "lambda_max": self.lambda_max,
            "stiffness_range": list(self.stiffness_range),
            "sample_period": self.sample_period,
            "sensor": to_dict(self.sensor),
            "controller": to_dict(self.controller),
            "k_max_sampled_detail": {**to_dict(self.k_max_sampled),
                                     "status": self.k_max_sampled.status.value,
                                     "scope": self.k_max_sampled_scope()},
            "approach": {**to_dict(self.approach), "status": self.approach.status.value,
                         "scope": self.approach_scope(),
                         "method": "exact response of the linearised normal loop (point mass "
                         "β along n, digital law at T, exact ZOH, sensor filter and delay) from "
                         "rest in free space through the impact, with the integral "
                         "accumulated in free space"},
            "checks": [to_dict(c) for c in self.checks],
            "integral_at_equilibrium": self.integral_at_equilibrium,
            "impact_map": None if self.impact is None else self.impact.to_dict(),
            "notes": list(self.notes),
            "requirement": None if self.requirement is None else {
                "met": self.requirement.met, "max_force": self.requirement.max_force,
                "approach_speed": self.requirement.approach_speed,
                "tries": self.requirement.tries,
                "changed_limits": list(self.requirement.changed_limits)},
        }


def envelope(
    problem: Problem,
    gains: Gains | dict[str, float] | None = None,
    *,
    design: Any = None,
    confirm: bool = True,
    figure: bool = True,
) -> Envelope:
    """The envelope of a problem's gains (given, ``[gains]`` or tuned: the one workflow).

    Parameters
    ----------
    problem : Problem
        Bounds (or robot and workspace), stiffness range, task, T, ``[sensor]``,
        ``[controller]`` and ``design.max_force``.
    gains : Gains or mapping, optional
        Gains (or some of them) instead of the problem's; see
        :func:`lyapforce.workflow.design`.
    design : Design, optional
        A design already made for this problem (its bounds and gains are used).
    confirm : bool
        Run the nonlinear simulations either side of the approach limit.
    figure : bool
        Compute the peak-force map of the figure.

    Returns
    -------
    Envelope
    """
    from .workflow import design as make_design

    d = design if design is not None else make_design(problem, gains)
    g = d.gains
    pb = d.plant
    lam_min, lam_max, assumed = inertia_range(pb)
    krange = tuple(stiffness_range(problem.environment))
    T = float(problem.simulation.sample_period)
    sensor = problem.sensor
    cs = problem.controller
    notes = ["Scope: the linearised loop with frozen isotropic B = βI, β in [λ_m, λ_M], and "
             "frozen k; not a certificate for the arm's inertia set."]
    if assumed:
        notes.append("λ_m was not given: a fraction of λ_M stands in for it.")
    notes.append("Controller: " + cs.free_space_note(float(problem.task.force)))
    kc = k_max_continuous(g, pb)
    ks = k_max_sampled(g, pb, T, sensor=sensor)
    run = _approach_loop(problem)
    if T <= 0:
        notes.append(f"continuous-time controller: the approach is analysed with a "
                     f"{run['T'] * 1e3:g} ms digital loop standing in for it, and not confirmed by "
                     "nonlinear simulation.")
    if run["start_offset"] <= 0:
        raise SpecError("simulation.start_offset", "the envelope's approach starts off the "
                        "surface: give a start offset > 0 m.")
    approach = approach_speed_max(g, pb, krange, **run, max_force=problem.design.max_force)
    if problem.design.max_force is None:
        notes.append("design.max_force is not set: only a loss of contact limits the approach.")
    f_dn, depth = run["f_dn"], run["setpoint_depth"]
    i_eq = max(abs(g.kp * (f_dn / k - depth) / g.ki) for k in krange)
    if cs.integral == "clamped" and cs.integral_limit is not None and cs.integral_limit <= i_eq:
        notes.append(
            f"controller.integral_limit = {cs.integral_limit:g} N s is below the integral the "
            f"equilibrium (12)-(13) needs ({i_eq:.4g} N s): the clamp stops the loop short of f_d."
        )
    if ks.status is EnvelopeStatus.BOUNDED and ks.k_max is not None and ks.k_max < krange[1]:
        notes.append(f"the digital loop is unstable on the stiffest surfaces of the problem "
                     f"(k_max = {krange[1]:g} N/m > {ks.k_max:.4g} N/m).")
    checks = confirm_approach(problem, g, approach) if confirm and T > 0 else ()
    if checks and not all(c.agrees for c in checks):
        notes.append("a nonlinear simulation disagrees with the linearised approach limit "
                     "(see checks).")
    imap = None
    if figure:
        imap = impact_map(g, lam_max, **{**run, "settle": min(run["settle"], 2.0)},
                          k_stable=ks.k_max)
    return Envelope(g, lam_min, lam_max, krange, T, sensor, cs, kc, ks, approach, checks, imap,
                    float(i_eq), tuple(notes), getattr(d, "envelope_requirement", None))


# --------------------------------------------------------------------------- design requirement
@dataclass(frozen=True)
class EnvelopeRequirement:
    """Whether a design meets ``design.max_force`` / ``design.approach_speed``.

    Attributes
    ----------
    met : bool
        Every set-point speed up to the required one approaches without a loss of contact and
        with peak force <= ``max_force`` (worst case over the grid of :func:`approach_speed_max`).
    max_force : float or None
        N.
    approach_speed : float or None
        Required set-point speed, m/s (``design.approach_speed``, else
        ``controller.approach_speed_limit``; None: any bounce-free speed will do).
    approach : ApproachLimit
        The approach analysis of the design's gains.
    tries : int
        Designs evaluated (1: the first design met it).
    changed_limits : tuple of str
        The gain limits narrowed to meet it (e.g. ``"limits.kd.min = 250"``).
    """

    met: bool
    max_force: float | None
    approach_speed: float | None
    approach: ApproachLimit
    tries: int
    changed_limits: tuple[str, ...] = ()


def requirement_speed(problem: Problem) -> float | None:
    """The approach speed a problem requires: ``design.approach_speed`` or the set-point limit.

    Parameters
    ----------
    problem : Problem
        The problem.

    Returns
    -------
    float or None
        m/s.
    """
    v = problem.design.approach_speed
    return v if v is not None else problem.controller.approach_speed_limit


def _approach_of(problem: Problem, gains: Gains, plant: PlantBounds) -> ApproachLimit:
    v_req = requirement_speed(problem)
    hi = SPEED_RANGE[1] if v_req is None else max(v_req, SPEED_RANGE[0] * 1.01)
    return approach_speed_max(
        gains, plant, tuple(stiffness_range(problem.environment)), **_approach_loop(problem),
        max_force=problem.design.max_force, speeds=(min(SPEED_RANGE[0], hi / 1.01), hi),
        n_scan=8, n_refine=4, rounds=1,
    )


def _meets(a: ApproachLimit, v_req: float | None) -> bool:
    if a.speed_max is None:
        return False
    return v_req is None or a.status is EnvelopeStatus.ABOVE_RANGE or a.speed_max >= v_req


def check_requirement(problem: Problem, gains: Gains, plant: PlantBounds) -> EnvelopeRequirement:
    """:class:`EnvelopeRequirement` of given gains (nothing is re-designed).

    Parameters
    ----------
    problem : Problem
        Its ``design.max_force``, ``design.approach_speed``, sensor, controller, T.
    gains : Gains
        The gains.
    plant : PlantBounds
        λ_m, λ_M, kg.

    Returns
    -------
    EnvelopeRequirement
    """
    a = _approach_of(problem, gains, plant)
    v = requirement_speed(problem)
    return EnvelopeRequirement(_meets(a, v), problem.design.max_force, v, a, 1)


def meet_requirement(first: Any, redesign: Any) -> tuple[Any, EnvelopeRequirement]:
    """Tuned gains meeting ``design.max_force`` / ``design.approach_speed``, or which limit blocks.

    The approach is not convex in the gains, so it is an accept/reject test on tune's designs
    (as the sample period is): when the first design fails it, the design is repeated with
    more damping (``limits.kd.min`` raised to a half, then all, of ``limits.kd.max``: damping
    stops the bounce) and less integral action (``limits.ki.max`` scaled by 0.3 and 0.1: less
    wind-up in free space), and the first design that meets it is returned.

    Parameters
    ----------
    first : Design
        The workflow's design for the problem (tuned).
    redesign : callable
        ``redesign(limits) -> Design``: the workflow's design with other gain limits.

    Returns
    -------
    (Design, EnvelopeRequirement)

    Raises
    ------
    InfeasibleError
        When no candidate meets it, naming ``design.max_force``, ``design.approach_speed`` and
        the gain limits that would have to move.
    """
    from .errors import InfeasibleError
    from .spec import Range

    problem = first.problem
    v_req = requirement_speed(problem)
    req = check_requirement(problem, first.gains, first.plant)
    if req.met:
        return first, req
    lim = problem.limits
    best = (req.approach.speed_max or 0.0, first, req)
    tries = 1
    for kd_frac in (0.5, 1.0):
        for ki_scale in (1.0, 0.3, 0.1):
            kd_lo = max(lim.kd.lo, kd_frac * lim.kd.hi)
            ki_hi = max(lim.ki.lo, ki_scale * lim.ki.hi)
            limits = replace(lim, kd=Range(kd_lo, lim.kd.hi, "limits.kd"),
                             ki=Range(lim.ki.lo, ki_hi, "limits.ki"))
            try:
                d = redesign(limits)
            except InfeasibleError:
                continue
            tries += 1
            r = check_requirement(problem, d.gains, d.plant)
            changed = (f"limits.kd.min = {kd_lo:g}",) + (
                (f"limits.ki.max = {ki_hi:g}",) if ki_hi < lim.ki.hi else ())
            r = replace(r, tries=tries, changed_limits=changed)
            if r.met:
                return d, r
            if (r.approach.speed_max or 0.0) > best[0]:
                best = (r.approach.speed_max or 0.0, d, r)
    a = best[2].approach
    got = ("no bounce-free approach at all" if a.speed_max is None
           else f"at most {a.speed_max:.3g} m/s")
    want = "a bounce-free approach" if v_req is None else f"an approach at {v_req:g} m/s"
    mf = problem.design.max_force
    raise InfeasibleError(
        f"no certified gains within the limits give {want}"
        + (f" with a peak force <= design.max_force = {mf:g} N" if mf is not None else "")
        + f" ({problem.controller.integral} integral; best found: {got}; above it: "
        f"{a.failure}).",
        blocking=("design.max_force", "design.approach_speed", "limits.kd.max", "limits.ki.min",
                  "controller.integral"),
        suggestion="Lower design.approach_speed, raise design.max_force, raise limits.kd.max, "
        "or use controller.integral = 'in_contact' or 'clamped' (no wind-up in free space).",
    )


__all__ += ["EnvelopeRequirement", "requirement_speed", "check_requirement", "meet_requirement"]


def envelope_scope(sample_period: float) -> Any:
    """What an envelope at controller period ``sample_period`` covers.

    :data:`lyapforce.status.ENVELOPE_ISOTROPIC` (the linearised loop, frozen isotropic
    B = βI over [λ_m, λ_M] and frozen k), in continuous time when ``sample_period`` is 0.

    Parameters
    ----------
    sample_period : float
        T, s (0: continuous time).

    Returns
    -------
    Scope
    """
    import dataclasses

    from .status import ENVELOPE_ISOTROPIC, TimeModel

    if sample_period > 0:
        return ENVELOPE_ISOTROPIC
    return dataclasses.replace(ENVELOPE_ISOTROPIC, time=TimeModel.CONTINUOUS)

