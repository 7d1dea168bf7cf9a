"""Stiffness limits of the contact loop: k_max in continuous time and for the digital loop.

:func:`k_max_continuous` is the Routh limit of the linearised channels (from the
derivation, through :mod:`lyapforce.analysis.closedloop`); :func:`k_max_sampled` is the first
loss of stability of the sampled-data loop of :mod:`lyapforce.analysis.sampled` (ZOH at T, the
sensor's filter and delay) found by the geometric scan of :mod:`lyapforce.analysis.scan` plus
the Nyquist-band check. Both are read by the envelope (:mod:`lyapforce.gains.envelope`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from lyapforce.analysis.closedloop import inertia_range, routh_stiffness_limit
from lyapforce.analysis.sampled import (
    discretize,
    nyquist_band_stiffness,
    plant_matrices,
    verdict_in_stiffness,
)
from lyapforce.analysis.scan import SCAN_RATIO, first_loss, scan_method
from lyapforce.spec import Gains, PlantBounds, SensorSpec
from lyapforce.status import EnvelopeStatus
from lyapforce.tolerances import SAMPLED_BISECTION_RTOL

__all__ = [
    "STIFFNESS_RANGE",
    "k_max_continuous",
    "SampledStiffnessLimit",
    "k_max_sampled",
]


#: Stiffness range scanned for ``k_max_sampled`` (N/m) and shown by the figure (foam to steel).
STIFFNESS_RANGE = (1.0, 1.0e10)


def _sensor_of(sensor: Any) -> Any:
    return SensorSpec() if sensor is None else sensor


# --------------------------------------------------------------------------- stiffness limits
def k_max_continuous(gains: Gains, bounds: PlantBounds) -> float | None:
    """Largest k keeping the linearised continuous loop stable for B = βI, β ∈ [λ_m, λ_M].

    The Routh condition of the normal channel (:func:`lyapforce.analysis.linear.hurwitz_margin` is
    its relative margin) is affine in k: ``k_D k_P + k (k'_F k_D - β k_I) > 0`` (module
    docstring). The limit is its root at the β where it is tightest, ``β = λ_M``, solved in
    the derivation (:func:`lyapforce.analysis.closedloop.routh_stiffness_limit`).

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
        How it was found (:func:`lyapforce.analysis.scan.scan_method`): the first loss on a geometric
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
    (:func:`lyapforce.analysis.sampled.nyquist_band_stiffness`: from the Jury root of
    ``k_D tan(ωT/2) = βω`` to ``β(π/T)²``, narrower than the ratio when ``k_D T/β`` is
    small), until :func:`lyapforce.analysis.sampled.sampled_verdict` at ``k`` (the sensor in the loop,
    ``n_beta`` geometric β in ``[λ_m, λ_M]``) is unstable; then the bracket is bisected to
    relative width ``rtol`` (:func:`lyapforce.analysis.scan.first_loss`). Stability is not monotone in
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

    Taken from :func:`lyapforce.analysis.sampled.plant_matrices` / :func:`~lyapforce.analysis.sampled.discretize`
    with ``n = e_z``: their channel ``(ẋ_z, e_z)`` with ``y = -e_z + const``; the input is
    ``u - g`` along n, so that ``β ÿ = (u - g) - k y``.
    """
    A, Bp = plant_matrices(float(beta), float(k), (0.0, 0.0, 1.0))
    Phi, Gam = discretize(A, Bp, T)
    idx = [2, 5]
    M = np.array([[0.0, -1.0], [1.0, 0.0]])  # (y, v) = M (v, e_z)
    return M @ Phi[np.ix_(idx, idx)] @ M.T, M @ Gam[idx, 2]
