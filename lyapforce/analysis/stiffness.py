"""Stiffness limits of the contact loop: k_max in continuous time and for the digital loop.

:func:`k_max_continuous` is the Routh limit of the linearised channels (from the
derivation, through :mod:`lyapforce.analysis.closedloop`); :func:`k_max_sampled` is the first
loss of stability of the sampled-data loop of :mod:`lyapforce.analysis.sampled` (ZOH at T, the
sensor's filter and delay) found by the geometric scan of :mod:`lyapforce.analysis.scan` plus
the Nyquist-band check. Both are read by the envelope (:mod:`lyapforce.gains.envelope`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from lyapforce.analysis.closedloop import inertia_range, routh_stiffness_limit
from lyapforce.analysis.digital_loop import DigitalLoop
from lyapforce.analysis.sampled import (
    SampledVerdict,
    discretize,
    nyquist_band_stiffness,
    plant_matrices,
    verdict_in_stiffness,
)
from lyapforce.analysis.scan import SCAN_RATIO, first_loss, scan_method
from lyapforce.errors import SpecError
from lyapforce.spec import Gains, PlantBounds, Problem, SensorSpec
from lyapforce.status import EnvelopeStatus
from lyapforce.tolerances import SAMPLED_BISECTION_RTOL

__all__ = [
    "STIFFNESS_RANGE",
    "k_max_continuous",
    "SampledStiffnessLimit",
    "k_max_sampled",
    "SamplePeriodConstraint",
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

    ``k_range`` is the range actually scanned (the problem's ``[k_min, k_max]`` for tune's
    constraint, :data:`STIFFNESS_RANGE` for the envelope).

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
    k_range : (float, float)
        The stiffness range scanned, N/m.
    spectral_radius_max : float or None
        The largest spectral radius met on the scan (up to and including the first loss).
    worst_k : float or None
        The stiffness (N/m) of ``spectral_radius_max``.
    points : int
        Stiffnesses evaluated (each at every β of ``betas``).
    """

    k_max: float | None
    status: EnvelopeStatus
    sample_period: float
    bracket: tuple[float, float]
    worst_beta: float | None
    spectral_radius_above: float | None
    betas: tuple[float, ...]
    method: str = ""
    k_range: tuple[float, float] = STIFFNESS_RANGE
    spectral_radius_max: float | None = None
    worst_k: float | None = None
    points: int = 0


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
    loop: DigitalLoop | None = None,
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
    loop : DigitalLoop, optional
        The digital loop (:class:`lyapforce.analysis.digital_loop.DigitalLoop`: its T, sensor
        chain and computation delay); given, it replaces ``T`` and ``sensor``.

    Returns
    -------
    SampledStiffnessLimit
    """
    delay = False
    if loop is not None:
        T, sensor, delay = loop.sample_period, loop.sensor, loop.delay
    lam_min, lam_max, _ = inertia_range(bounds)
    betas = np.unique(np.geomspace(lam_min, lam_max, max(int(n_beta), 2)))
    bt = tuple(float(b) for b in betas)
    how = scan_method(ratio)
    if T <= 0:
        return SampledStiffnessLimit(None, EnvelopeStatus.NOT_APPLICABLE, 0.0, (0.0, 0.0), None,
                                     None, bt, how, tuple(map(float, k_range)))
    lo_k, hi_k = float(k_range[0]), float(k_range[1])

    verdict = verdict_in_stiffness(gains, bounds, T, sensor=sensor, delay=delay, n_grid=n_beta)

    seen = {"r": -1.0, "k": None, "n": 0}

    def stable(k: float) -> tuple[bool, tuple[float, float]]:
        v = verdict(k)
        seen["n"] += 1
        if v.spectral_radius > seen["r"]:
            seen["r"], seen["k"] = v.spectral_radius, float(k)
        return v.stable, (v.spectral_radius, v.worst_B[0][0])

    bands = (nyquist_band_stiffness(gains.kd, b, T) for b in bt)
    extra = [math.sqrt(lo * hi) for lo, hi in (b for b in bands if b is not None)]
    good, _, bad, bad_info = first_loss(stable, lo_k, hi_k, rtol, ratio=ratio, extra=extra)
    kr = (lo_k, hi_k)
    tail = (kr, float(seen["r"]), seen["k"], int(seen["n"]))
    if bad is None:
        return SampledStiffnessLimit(None, EnvelopeStatus.STABLE_OVER_RANGE, T, (good, good), None,
                                     None, bt, how, *tail)
    bad_r, bad_b = bad_info
    if good is None:
        return SampledStiffnessLimit(0.0, EnvelopeStatus.UNSTABLE, T, (0.0, lo_k), bad_b, bad_r, bt,
                                     how, *tail)
    return SampledStiffnessLimit(good, EnvelopeStatus.BOUNDED, T, (good, bad), bad_b, bad_r, bt, how,
                                 *tail)


# --------------------------------------------------------------------------- tune's constraint
def _largest_passing(ok: Any, lo: float, hi: float, resolution: float) -> float:
    """Bisection between ``lo`` (passes ``ok``) and ``hi`` (fails) down to ``resolution``: the
    largest passing value found, itself passing."""
    while hi - lo > resolution:
        mid = 0.5 * (lo + hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return lo


#: Values of the geometric scan of :meth:`SamplePeriodConstraint.largest_gain` (ratio about 1.3
#: from limits.kd.max = 500 down to 10 N·s/m).
GAIN_SCAN = 16


@dataclass(frozen=True)
class SamplePeriodConstraint:
    """A sample-period requirement that ``tune`` applies to its candidate gains.

    The requirement "the digital loop at T is stable for every (β, k) of the problem" is
    answered by the same search as the envelope's stiffest safe surface: :func:`k_max_sampled`
    over the problem's own ``[k_min, k_max]`` (a first-loss geometric scan in k with the
    Nyquist-band check, at each of ``n_beta`` geometric β in ``[λ_m, λ_M]``). The constraint
    holds when that scan finds no loss of stability in the range — evidence of a *scan*, not a
    proof for every point in between.

    Attributes
    ----------
    sample_period : float
        T, s.
    bounds : PlantBounds
        λ_m, λ_M, kg.
    stiffness : (float, float)
        ``(k_min, k_max)``, N/m.
    delay : bool
        One-sample computation delay (ignored when ``loop`` is given).
    vertices : str
        ``"isotropic"`` (the scan's β = βI).
    normal : (float, float, float)
        Plane normal.
    sensor : SensorSpec or None
        Filter and delay of the force sensor (ignored when ``loop`` is given).
    loop : DigitalLoop, optional
        The problem's digital loop; built from ``sample_period``, ``sensor``, ``delay`` when
        left out.
    n_beta : int
        Inertias of the scan (as :func:`k_max_sampled`).
    """

    sample_period: float
    bounds: PlantBounds
    stiffness: tuple[float, float]
    delay: bool = False
    vertices: str = "isotropic"
    normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    sensor: Any = None
    loop: Any = None
    n_beta: int = 5

    def __post_init__(self) -> None:
        from lyapforce.analysis.closedloop import stiffness_range
        from lyapforce.analysis.sampled import _period

        object.__setattr__(self, "sample_period", _period(self.sample_period))
        object.__setattr__(self, "stiffness", stiffness_range(self.stiffness))
        if self.vertices != "isotropic":
            raise SpecError("vertices", f"the stiffness scan takes isotropic β only, got {self.vertices!r}.")
        if self.loop is None:
            object.__setattr__(self, "loop", DigitalLoop.of(self.sample_period, self.sensor, self.delay))
        else:
            object.__setattr__(self, "sensor", self.loop.sensor)
            object.__setattr__(self, "delay", self.loop.delay)
            object.__setattr__(self, "sample_period", self.loop.sample_period)

    @classmethod
    def from_problem(
        cls,
        problem: Problem,
        bounds: PlantBounds | None = None,
        *,
        delay: bool | None = None,
        with_sensor: bool = True,
    ) -> SamplePeriodConstraint:
        """Build from a problem: its digital loop (T, ``[sensor]``, computation delay) and range.

        Parameters
        ----------
        problem : Problem
            Gives T (``simulation.sample_period``, > 0), the stiffness range, n, the sensor and
            ``controller.computation_delay``.
        bounds : PlantBounds, optional
            Plant bounds; default ``problem.bounds``.
        delay : bool, optional
            Override the problem's computation delay.
        with_sensor : bool
            Put the problem's ``[sensor]`` in the loop (default; False: an ideal sensor).

        Returns
        -------
        SamplePeriodConstraint
        """
        b = bounds if bounds is not None else problem.bounds
        if b is None:
            raise SpecError("bounds", "the sample-period constraint needs plant bounds (λ_m, λ_M).")
        T = problem.simulation.sample_period
        if T <= 0:
            raise SpecError(
                "simulation.sample_period", "is 0 (continuous time): no sampled-data constraint."
            )
        loop = DigitalLoop.from_problem(problem, sensor=None if with_sensor else SensorSpec())
        if delay is not None:
            loop = replace(loop, computation_delay=int(bool(delay)))
        env = problem.environment
        return cls(T, b, (env.stiffness_min, env.stiffness_max), loop.delay, "isotropic",
                   env.normal, loop.sensor, loop)

    def limit(self, gains: Gains) -> SampledStiffnessLimit:
        """:func:`k_max_sampled` of ``gains`` over this constraint's ``[k_min, k_max]``.

        Parameters
        ----------
        gains : Gains
            Candidate gains.

        Returns
        -------
        SampledStiffnessLimit
        """
        return k_max_sampled(gains, self.bounds, self.sample_period, loop=self.loop,
                             n_beta=self.n_beta, k_range=self.stiffness)

    def verdict(self, gains: Gains) -> SampledVerdict:
        """The constraint's verdict: stable iff the scan of :meth:`limit` finds no loss.

        ``spectral_radius`` is the largest met on the scan (at the first loss when there is
        one), ``samples`` the (β, k) points evaluated, ``method`` says it was a scan and
        ``first_loss`` gives the stiffness where stability is first lost (None: none found).

        Parameters
        ----------
        gains : Gains
            Candidate gains.

        Returns
        -------
        SampledVerdict
        """
        lim = self.limit(gains)
        stable = lim.status is EnvelopeStatus.STABLE_OVER_RANGE
        if stable:
            r, k = lim.spectral_radius_max, lim.worst_k
            beta = None
        else:
            r, k, beta = lim.spectral_radius_above, lim.bracket[1], lim.worst_beta
        b = float(beta) if beta is not None else float(lim.betas[-1])
        return SampledVerdict(
            stable=bool(stable),
            spectral_radius=float(r if r is not None else math.inf),
            worst_B=tuple(tuple(b if i == j else 0.0 for j in range(3)) for i in range(3)),
            worst_k=float(k if k is not None else self.stiffness[0]),
            sample_period=self.sample_period,
            delay=self.loop.delay,
            samples=lim.points * len(lim.betas),
            lambda_min_assumed=inertia_range(self.bounds).assumed,
            sensor=self.loop.sensor,
            method=("scan in k over [" + f"{self.stiffness[0]:.4g}, {self.stiffness[1]:.4g}] N/m at "
                    f"{len(lim.betas)} β in [λ_m, λ_M]: " + lim.method),
            first_loss=None if stable else (lim.k_max, lim.bracket[1]),
            loop=self.loop,
        )

    def margin(self, gains: Gains) -> float:
        """``1 - spectral radius`` of :meth:`verdict` (positive when the constraint holds)."""
        return 1.0 - self.verdict(gains).spectral_radius

    def satisfied(self, gains: Gains) -> bool:
        """Whether the scan of :meth:`verdict` finds the loop stable over the whole range."""
        return self.verdict(gains).stable

    def largest_kf(self, gains: Gains, *, rtol: float = 1e-3) -> float | None:
        """Largest ``k_F <= gains.kf`` (others fixed) meeting the constraint, or None.

        Measured on the default problem, ``k_F`` is the gain that sets T_max most
        (T_max falls roughly like ``1/(1 + k_F)``: the contact mode
        ``β s² + k_D s + (1 + k_F) k`` speeds up), while raising k_D *raises* T_max. So
        lowering ``limits.kf.max`` is the natural response when tune's gains fail.

        Parameters
        ----------
        gains : Gains
            Candidate gains.
        rtol : float
            Resolution on k_F relative to ``gains.kf`` (absolute when ``gains.kf = 0``).

        Returns
        -------
        float or None
            ``gains.kf`` when it already satisfies the constraint; None when even
            ``k_F = 0`` fails.
        """
        if self.satisfied(gains):
            return gains.kf

        def with_kf(v: float) -> Gains:
            return Gains(gains.kp, gains.kd, v, gains.ki)

        if not self.satisfied(with_kf(0.0)):
            return None
        return _largest_passing(lambda v: self.satisfied(with_kf(v)), 0.0, gains.kf, rtol * max(gains.kf, 1.0))

    def largest_gain(self, gains: Gains, name: str, lowest: float, *, rtol: float = 1e-3) -> float | None:
        """Largest value of gain ``name`` in ``[lowest, its value]`` (others fixed) meeting the
        constraint, or None.

        For ``"kd"`` and ``"ki"``, when k_F cannot help (:meth:`largest_kf`). Raising k_D raises
        T_max while the contact mode sets it, but the damping of a light inertia has a sampled
        limit of its own: on the mode ``β s² + k_D s`` a zero-order hold at T loses stability
        once ``k_D T / β`` passes about 2, so with a small λ_m or a slow controller it is k_D
        that must come down, and the force integral's k_I with it (the new-user trial: T =
        20 ms, λ_m = 3.8 kg, k_P = 5000 N/m: k_D = 500 N·s/m unstable at every k_I, k_D in
        100-200 stable for k_I <= 3 1/s). Too little damping fails too, so the passing values
        form a band: a geometric scan down from the gain's value to ``lowest`` (:data:`GAIN_SCAN`
        values) finds the largest passing value of the scan, then a bisection between it and
        the failing value above it. The value returned passes; a band narrower than the scan's
        ratio can be missed (then None).

        Parameters
        ----------
        gains : Gains
            Candidate gains.
        name : str
            ``"kp"``, ``"kd"``, ``"kf"`` or ``"ki"``.
        lowest : float
            The smallest value allowed (the gain's lower limit), > 0.
        rtol : float
            Resolution relative to the gain's value.

        Returns
        -------
        float or None
            The gain's value when the gains already satisfy the constraint; None when no value
            of the scan passes.
        """
        import dataclasses

        top = float(getattr(gains, name))
        if self.satisfied(gains):
            return top
        lowest = float(lowest)
        if not (0.0 < lowest < top):
            return None

        def ok(v: float) -> bool:
            return self.satisfied(dataclasses.replace(gains, **{name: v}))

        scan = np.geomspace(top, lowest, GAIN_SCAN)
        hi = lo = None
        for above, v in zip(scan[:-1], scan[1:], strict=True):
            if ok(float(v)):
                hi, lo = float(above), float(v)
                break
        if lo is None or hi is None:
            return None
        return _largest_passing(ok, lo, hi, rtol * top)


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
