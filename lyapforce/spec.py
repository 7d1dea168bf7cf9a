"""Specifications: frozen, validated dataclasses for gains, bounds, environment and problems.

Everything a user supplies enters lyapforce through this module. Each dataclass
validates itself in ``__post_init__`` and raises :class:`~lyapforce.errors.SpecError`
naming the field and what to do. Problem files are TOML, parsed with :mod:`tomllib`;
nothing in them is evaluated.

Sign convention (used everywhere in lyapforce): the plane's unit normal ``n`` points
*into* the environment, away from the robot. The penetration is
``delta = n^T (x - x0)`` and the contact force exerted by the manipulator on the
environment is ``f = k n n^T (x - x0)``, eq. (6)/(8), while ``delta > 0`` (unilateral
contact: ``f = 0`` otherwise). A desired force ``f_d = f_dn n`` with ``f_dn > 0`` presses.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .errors import SpecError

__all__ = [
    "Gains",
    "PlantBounds",
    "Environment",
    "Task",
    "Range",
    "GainLimits",
    "DesignSpec",
    "RobotSpec",
    "Workspace",
    "SimulationSpec",
    "SensorSpec",
    "ControllerSpec",
    "INTEGRAL_VARIANTS",
    "Problem",
    "load_problem",
    "problem_from_dict",
    "default_problem",
    "default_problem_path",
    "to_dict",
]

Vec3 = tuple[float, float, float]


# --------------------------------------------------------------------------- helpers
def _finite(field_name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise SpecError(field_name, f"expected a number, got {value!r}.") from None
    if not math.isfinite(v):
        raise SpecError(field_name, f"must be a finite number, got {value!r}.")
    return v


def _positive(field_name: str, value: Any, *, unit: str = "") -> float:
    v = _finite(field_name, value)
    if v <= 0.0:
        u = f" {unit}" if unit else ""
        raise SpecError(field_name, f"must be > 0{u}, got {v!r}.")
    return v


def _nonnegative(field_name: str, value: Any) -> float:
    v = _finite(field_name, value)
    if v < 0.0:
        raise SpecError(field_name, f"must be >= 0, got {v!r}.")
    return v


def _vec3(field_name: str, value: Any) -> Vec3:
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence | np.ndarray):
        raise SpecError(field_name, f"expected three numbers [x, y, z], got {value!r}.")
    if len(value) != 3:
        raise SpecError(field_name, f"expected three numbers [x, y, z], got {len(value)}.")
    return tuple(_finite(f"{field_name}[{i}]", v) for i, v in enumerate(value))  # type: ignore[return-value]


def _set(obj: Any, name: str, value: Any) -> None:
    object.__setattr__(obj, name, value)


# --------------------------------------------------------------------------- gains
@dataclass(frozen=True)
class Gains:
    """Scalar gains of the control law (16): ``K_P = kp I`` etc.

    Parameters
    ----------
    kp : float
        Position stiffness k_P, N/m. Must be > 0.
    kd : float
        Damping k_D, N s/m. Must be > 0.
    kf : float
        Proportional force gain k_F, dimensionless. Must be >= 0 (the paper takes
        k_F > 0; k_F = 0 keeps k'_F = 1 + k_F = 1 and is admitted).
    ki : float
        Integral force gain k_I, 1/s. Must be > 0: the integral action is what
        removes the force error.
    """

    kp: float
    kd: float
    kf: float
    ki: float

    def __post_init__(self) -> None:
        _set(self, "kp", _positive("gains.kp", self.kp, unit="N/m"))
        _set(self, "kd", _positive("gains.kd", self.kd, unit="N s/m"))
        _set(self, "kf", _nonnegative("gains.kf", self.kf))
        _set(self, "ki", _positive("gains.ki", self.ki, unit="1/s"))

    def as_array(self) -> np.ndarray:
        """Return ``[kp, kd, kf, ki]`` as a float array."""
        return np.array([self.kp, self.kd, self.kf, self.ki], dtype=float)


# --------------------------------------------------------------------------- bounds
@dataclass(frozen=True)
class PlantBounds:
    """Bounds on the operational-space inertia, eqs. (28) and (37).

    Parameters
    ----------
    lambda_max : float
        λ_M, an upper bound of the largest eigenvalue of B(x), kg.
    phi : float
        Φ, an upper bound of ``||Σ e_i ∂B/∂x_i||`` over the region of interest, kg. >= 0.
    lambda_min : float, optional
        λ_m, a lower bound of the smallest eigenvalue of B(x), kg. Needed for margins of
        V's positive definiteness; when absent, those margins are not reported.
    source : str
        Where the numbers come from ("user", "sampled estimate", ...). Free text, shown
        in reports (escaped).
    """

    lambda_max: float
    phi: float
    lambda_min: float | None = None
    source: str = "user"

    def __post_init__(self) -> None:
        lM = _positive("bounds.lambda_max", self.lambda_max, unit="kg")
        _set(self, "lambda_max", lM)
        _set(self, "phi", _nonnegative("bounds.phi", self.phi))
        if self.lambda_min is not None:
            lm = _positive("bounds.lambda_min", self.lambda_min, unit="kg")
            if lm > lM:
                raise SpecError(
                    "bounds.lambda_min",
                    f"λ_m = {lm!r} exceeds λ_M = {lM!r}; λ_m is the smallest eigenvalue "
                    "of B, so it must be <= lambda_max.",
                )
            _set(self, "lambda_min", lm)
        _set(self, "source", str(self.source))


# --------------------------------------------------------------------------- environment
@dataclass(frozen=True)
class Environment:
    """A frictionless elastic plane, eqs. (6)-(8).

    Parameters
    ----------
    normal : (3,) float
        Unit normal n, pointing into the environment. A non-unit vector is normalised;
        the zero vector is refused.
    point : (3,) float
        A point x0 of the undeformed plane, m.
    stiffness : float
        Nominal stiffness k, N/m (used by simulations).
    stiffness_min, stiffness_max : float
        Range [k_min, k_max] the design must cover, N/m. Default: the nominal value.
    """

    normal: Vec3 = (0.0, 0.0, -1.0)
    point: Vec3 = (0.0, 0.0, 0.0)
    stiffness: float = 1.0e4
    stiffness_min: float | None = None
    stiffness_max: float | None = None

    def __post_init__(self) -> None:
        n = np.array(_vec3("environment.normal", self.normal))
        nn = float(np.linalg.norm(n))
        if nn < 1e-12:
            raise SpecError("environment.normal", "must be a non-zero vector (the plane's normal).")
        _set(self, "normal", tuple(float(v) for v in n / nn))
        _set(self, "point", _vec3("environment.point", self.point))
        k = _positive("environment.stiffness", self.stiffness, unit="N/m")
        _set(self, "stiffness", k)
        kmin = k if self.stiffness_min is None else _positive("environment.stiffness_min", self.stiffness_min)
        kmax = k if self.stiffness_max is None else _positive("environment.stiffness_max", self.stiffness_max)
        if kmin > kmax:
            raise SpecError(
                "environment.stiffness_min",
                f"k_min = {kmin!r} exceeds k_max = {kmax!r}; swap them.",
            )
        if not (kmin <= k <= kmax):
            raise SpecError(
                "environment.stiffness",
                f"nominal k = {k!r} lies outside [stiffness_min, stiffness_max] = [{kmin!r}, {kmax!r}].",
            )
        _set(self, "stiffness_min", kmin)
        _set(self, "stiffness_max", kmax)

    @property
    def n(self) -> np.ndarray:
        """The unit normal as an array."""
        return np.array(self.normal)

    @property
    def x0(self) -> np.ndarray:
        """The plane point as an array."""
        return np.array(self.point)


@dataclass(frozen=True)
class Task:
    """Set points of the task: position x_d (m) and desired normal force f_dn (N).

    The force set point is ``f_d = force * n`` so that ``f_d ∈ R(K)``, as the paper
    assumes below eq. (11). ``force >= 0`` presses against the plane.
    """

    position: Vec3 = (0.4, 0.0, 0.2)
    force: float = 10.0

    def __post_init__(self) -> None:
        _set(self, "position", _vec3("task.position", self.position))
        f = _finite("task.force", self.force)
        if f < 0:
            raise SpecError(
                "task.force",
                f"must be >= 0 N (a frictionless unilateral plane can only be pushed), got {f!r}.",
            )
        _set(self, "force", f)


# --------------------------------------------------------------------------- limits
@dataclass(frozen=True)
class Range:
    """A closed interval [lo, hi] with 0 <= lo <= hi < inf."""

    lo: float
    hi: float
    name: str = "range"

    def __post_init__(self) -> None:
        lo = _nonnegative(f"{self.name}.min", self.lo)
        hi = _finite(f"{self.name}.max", self.hi)
        if hi < lo:
            raise SpecError(f"{self.name}.max", f"max = {hi!r} is below min = {lo!r}.")
        if hi <= 0:
            raise SpecError(f"{self.name}.max", f"must be > 0, got {hi!r}.")
        _set(self, "lo", lo)
        _set(self, "hi", hi)

    def contains(self, value: float) -> bool:
        """Whether ``lo <= value <= hi``."""
        return self.lo <= value <= self.hi


@dataclass(frozen=True)
class GainLimits:
    """The user's admissible range for each gain (actuator, noise, sample-rate limits)."""

    kp: Range = field(default_factory=lambda: Range(10.0, 1.0e5, "limits.kp"))
    kd: Range = field(default_factory=lambda: Range(1.0, 2.0e3, "limits.kd"))
    kf: Range = field(default_factory=lambda: Range(0.0, 10.0, "limits.kf"))
    ki: Range = field(default_factory=lambda: Range(0.1, 100.0, "limits.ki"))

    def __post_init__(self) -> None:
        for name in ("kp", "kd", "kf", "ki"):
            r = getattr(self, name)
            if not isinstance(r, Range):
                raise SpecError(f"limits.{name}", "expected {min = ..., max = ...}.")
        if self.ki.hi <= 0:
            raise SpecError("limits.ki.max", "must be > 0: the integral action removes the force error.")

    def contains(self, gains: Gains) -> bool:
        """Whether every gain lies within its range."""
        return all(getattr(self, n).contains(getattr(gains, n)) for n in ("kp", "kd", "kf", "ki"))


@dataclass(frozen=True)
class DesignSpec:
    """Requirements for gain design (``tune``, ``repair``).

    Parameters
    ----------
    robustness_min : float
        γ_min >= 1: the certificate must survive λ_M and Φ both multiplied by this.
    rho : float, optional
        Fix ρ instead of letting the design choose it, 1/s.
    max_force : float, optional
        Largest normal contact force allowed after an impact, N (must exceed ``task.force``;
        checked by :class:`Problem`). Used by the envelope and by ``tune``.
    approach_speed : float, optional
        Set-point approach speed the task needs, m/s: ``tune`` looks for gains whose
        envelope allows it (:mod:`lyapforce.envelope`).
    """

    robustness_min: float = 1.5
    rho: float | None = None
    max_force: float | None = None
    approach_speed: float | None = None

    def __post_init__(self) -> None:
        g = _finite("design.robustness_min", self.robustness_min)
        if g < 1.0:
            raise SpecError("design.robustness_min", f"must be >= 1 (1 means no margin), got {g!r}.")
        _set(self, "robustness_min", g)
        if self.rho is not None:
            _set(self, "rho", _positive("design.rho", self.rho, unit="1/s"))
        # Envelope requirements (lyapforce.envelope): the largest contact force allowed after an
        # impact, N, and the set-point approach speed the task needs, m/s.
        for name in ("max_force", "approach_speed"):
            if getattr(self, name) is not None:
                _set(self, name, _positive(f"design.{name}", getattr(self, name)))


# --------------------------------------------------------------------------- robot
@dataclass(frozen=True)
class RobotSpec:
    """Which arm model to use: a built-in name or a URDF.

    Parameters
    ----------
    name : str
        ``"ur5"``, ``"panda"``, ``"puma560"``, ``"point"`` or ``"urdf"``.
    urdf : str, optional
        Path of a URDF file (``name = "urdf"``).
    frame : str, optional
        Operational frame (built-ins have defaults).
    lock : tuple of str
        Joints to lock (URDF models).
    lock_values : tuple of float
        Values of the locked joints, rad or m; zeros when empty.
    payload : float
        Extra point mass at the operational frame, kg.
    """

    name: str = "ur5"
    urdf: str | None = None
    frame: str | None = None
    lock: tuple[str, ...] = ()
    lock_values: tuple[float, ...] = ()
    payload: float = 0.0

    def __post_init__(self) -> None:
        name = str(self.name).lower()
        if name not in ("ur5", "panda", "puma560", "point", "urdf"):
            raise SpecError(
                "robot.name",
                f"unknown robot {self.name!r}; choose ur5, panda, puma560, point, or urdf with robot.urdf.",
            )
        _set(self, "name", name)
        if name == "urdf" and not self.urdf:
            raise SpecError("robot.urdf", "name = 'urdf' needs the path of a URDF file in robot.urdf.")
        _set(self, "lock", tuple(str(j) for j in self.lock))
        vals = tuple(_finite(f"robot.lock_values[{i}]", v) for i, v in enumerate(self.lock_values))
        if vals and len(vals) != len(self.lock):
            raise SpecError(
                "robot.lock_values",
                f"gives {len(vals)} values for {len(self.lock)} locked joints; give one per joint or none.",
            )
        _set(self, "lock_values", vals)
        _set(self, "payload", _nonnegative("robot.payload", self.payload))


#: ``workspace.branch`` meaning "bound every reachable IK branch and keep the worst case".
WORST_BRANCH = "worst"
#: Shoulder × elbow branches of an arm whose shoulder has a lateral offset (UR5, Puma 560);
#: the geometric definition is in :mod:`lyapforce.robots` ("Inverse-kinematics branches").
ARM_BRANCHES = ("left_up", "left_down", "right_up", "right_down")
#: The same for an arm without lateral offset (Panda reduced model): front/back is the side
#: of the waist axis the arm plane faces, by the orientation of the model's joint-2 axis.
NO_OFFSET_BRANCHES = ("front_up", "front_down", "back_up", "back_down")
#: The one branch of a model whose IK has a single solution (the point model) or whose
#: first three joints are not a waist and two parallel joints.
SINGLE_BRANCH = "single"
#: Every value ``workspace.branch`` (and ``--branch``) accepts.
BRANCH_NAMES = (WORST_BRANCH, *ARM_BRANCHES, *NO_OFFSET_BRANCHES, SINGLE_BRANCH)
_LEGACY_BRANCHES = ("elbow_up", "elbow_down", "any")


def validate_branch(field_name: str, branch: Any) -> str:
    """``branch`` if it is one of :data:`BRANCH_NAMES`; else a SpecError naming them.

    The names of lyapforce < 0.2 (``elbow_up``, ``elbow_down``, ``any``) are refused: they
    did not fix the shoulder, so one name could mean two poses with different bounds.
    """
    b = str(branch)
    if b in _LEGACY_BRANCHES:
        raise SpecError(
            field_name,
            f"{b!r} no longer names one pose: it did not say which shoulder (left or right) the "
            f"arm works with. Use {WORST_BRANCH} (the default: every reachable branch, worst case) "
            f"or a full branch: {', '.join(ARM_BRANCHES)} (shoulder_elbow).",
        )
    if b not in BRANCH_NAMES:
        raise SpecError(
            field_name,
            f"unknown inverse-kinematics branch {b!r}; choose {WORST_BRANCH} or one of "
            f"{', '.join(BRANCH_NAMES[1:])}.",
        )
    return b


@dataclass(frozen=True)
class Workspace:
    """A box in the robot's base frame and an error radius, over which bounds are taken.

    Parameters
    ----------
    lower, upper : (3,) float
        Corners of the box, m. ``lower[i] <= upper[i]``.
    e_max : float
        Radius of the error ball ``||e|| <= e_max`` in (28), m. > 0.
    branch : str
        Inverse-kinematics branch (:data:`BRANCH_NAMES`): ``"worst"`` (default) bounds every
        branch that reaches the whole box and keeps the worst case; ``"left_up"``,
        ``"left_down"``, ``"right_up"``, ``"right_down"`` name one shoulder × elbow branch
        (defined in :mod:`lyapforce.robots`).
    """

    lower: Vec3 = (0.3, -0.15, 0.05)
    upper: Vec3 = (0.5, 0.15, 0.25)
    e_max: float = 0.05
    branch: str = WORST_BRANCH

    def __post_init__(self) -> None:
        lo = _vec3("workspace.lower", self.lower)
        hi = _vec3("workspace.upper", self.upper)
        for i, axis in enumerate("xyz"):
            if lo[i] > hi[i]:
                raise SpecError(
                    "workspace",
                    f"inverted box along {axis}: min {lo[i]!r} > max {hi[i]!r}; swap them.",
                )
        _set(self, "lower", lo)
        _set(self, "upper", hi)
        _set(self, "e_max", _positive("workspace.e_max", self.e_max, unit="m"))
        _set(self, "branch", validate_branch("workspace.branch", self.branch))


@dataclass(frozen=True)
class SimulationSpec:
    """Settings for validating simulations.

    Parameters
    ----------
    duration : float
        Simulated time, s.
    sample_period : float
        Controller period T, s (zero-order hold). 0 means continuous time.
    start_offset : float
        Initial distance of the end effector from the plane along -n for the
        unplanned-contact scenario, m (>= 0).
    """

    duration: float = 5.0
    sample_period: float = 1.0e-3
    start_offset: float = 0.02

    def __post_init__(self) -> None:
        _set(self, "duration", _positive("simulation.duration", self.duration, unit="s"))
        _set(self, "sample_period", _nonnegative("simulation.sample_period", self.sample_period))
        _set(self, "start_offset", _nonnegative("simulation.start_offset", self.start_offset))


# --------------------------------------------------------------------------- sensor, controller
@dataclass(frozen=True)
class SensorSpec:
    """The force sensor of the digital loop: low-pass filter, transport delay, noise.

    Used by the sampled-data analysis and the envelope (:mod:`lyapforce.sampled`,
    :mod:`lyapforce.envelope`) and by digital simulations (:class:`lyapforce.simulate.SensorModel`).
    The filter acts on the sampled force: its ZOH equivalent, updated with the current sample
    (first order: ``y_j = y_{j-1} + a (f_j - y_{j-1})``, ``a = 1 - exp(-2π f_c T)``).

    Parameters
    ----------
    cutoff_hz : float, optional
        Cut-off frequency f_c of the low-pass filter, Hz; None: no filter. Must lie below the
        Nyquist frequency ``1/(2T)`` (checked by :class:`Problem` against
        ``simulation.sample_period``).
    filter_order : int
        1 (``ω_c/(s + ω_c)``) or 2 (``ω_c²/(s² + 2ζω_c s + ω_c²)``).
    damping : float
        ζ of the second-order filter, > 0.
    delay_samples : int
        Transport delay d of the force signal, whole samples (>= 0).
    noise_std : float
        White measurement noise per component, N (>= 0; simulations only).
    """

    cutoff_hz: float | None = None
    filter_order: int = 1
    damping: float = 0.7071067811865476
    delay_samples: int = 0
    noise_std: float = 0.0

    def __post_init__(self) -> None:
        if self.cutoff_hz is not None:
            _set(self, "cutoff_hz", _positive("sensor.cutoff_hz", self.cutoff_hz, unit="Hz"))
        if isinstance(self.filter_order, bool) or self.filter_order not in (1, 2):
            raise SpecError("sensor.filter_order", f"must be 1 or 2, got {self.filter_order!r}.")
        _set(self, "filter_order", int(self.filter_order))
        _set(self, "damping", _positive("sensor.damping", self.damping))
        d = self.delay_samples
        if isinstance(d, bool) or not isinstance(d, int | float) or d != int(d) or d < 0:
            raise SpecError(
                "sensor.delay_samples", f"must be a whole number of samples >= 0, got {d!r}."
            )
        _set(self, "delay_samples", int(d))
        _set(self, "noise_std", _nonnegative("sensor.noise_std", self.noise_std))

    def check_period(self, T: float, field_name: str = "simulation.sample_period") -> None:
        """Raise a SpecError when the filter's cut-off is not below the Nyquist frequency of T.

        Parameters
        ----------
        T : float
            Sample period, s (0: continuous time, where a filter or delay is refused).
        field_name : str
            Where T comes from, for the message.
        """
        if T <= 0:
            if self.cutoff_hz is not None or self.delay_samples:
                raise SpecError(
                    "sensor",
                    f"a filter and a delay in samples model a digital sensor: give {field_name} > 0.",
                )
            return
        if self.cutoff_hz is not None and self.cutoff_hz >= 0.5 / T:
            raise SpecError(
                "sensor.cutoff_hz",
                f"{self.cutoff_hz:g} Hz is not below the Nyquist frequency 1/(2T) = {0.5 / T:g} Hz "
                f"of T = {T:g} s; lower the cut-off or the sample period.",
            )


#: Force-integral variants of the law (16) in free space, see :class:`ControllerSpec`.
INTEGRAL_VARIANTS = ("always", "in_contact", "clamped")


@dataclass(frozen=True)
class ControllerSpec:
    """How the law (16) behaves before contact: its force integral and set-point speed.

    In contact (force above the threshold, integral below its limit) every variant *is* the
    law (16): the steady state (12)–(13) and the paper's theorem are unchanged. They differ
    in free space only, where ``f = 0`` and the printed integral winds up at ``f_d`` N s per s.

    Parameters
    ----------
    integral : {"always", "in_contact", "clamped"}
        ``always``: the integral as printed (integrates ``f_d - f`` in free space too);
        ``in_contact``: it integrates only while the measured normal force exceeds
        ``contact_threshold`` (held otherwise); ``clamped``: anti-windup, ``‖∫‖ <= integral_limit``.
    integral_limit : float, optional
        Clamp of the integral, N s (> 0; needed by ``clamped``). It must exceed the
        equilibrium's integral ``k_P n^T(x_∞ - x_d)/k_I`` in magnitude, or the clamp stops
        the loop short of (12)–(13) (the envelope says so).
    contact_threshold : float, optional
        Force threshold of ``in_contact``, N (> 0); default a tenth of ``task.force``.
    approach_speed_limit : float, optional
        Largest speed of the position set point, m/s: x_d moves from the start towards
        ``task.position`` at this speed (None: it steps there at once).
    """

    integral: str = "always"
    integral_limit: float | None = None
    contact_threshold: float | None = None
    approach_speed_limit: float | None = None

    def __post_init__(self) -> None:
        if self.integral not in INTEGRAL_VARIANTS:
            raise SpecError(
                "controller.integral",
                f"unknown variant {self.integral!r}; choose one of {', '.join(INTEGRAL_VARIANTS)}.",
            )
        for name, unit in (
            ("integral_limit", "N s"), ("contact_threshold", "N"), ("approach_speed_limit", "m/s")
        ):
            if getattr(self, name) is not None:
                _set(self, name, _positive(f"controller.{name}", getattr(self, name), unit=unit))
        if self.integral == "clamped" and self.integral_limit is None:
            raise SpecError(
                "controller.integral_limit", "integral = 'clamped' needs a limit > 0, in N s."
            )

    def free_space_note(self, f_dn: float) -> str:
        """How this variant differs from the printed law (16) in free space (one sentence).

        Parameters
        ----------
        f_dn : float
            Desired normal force, N.
        """
        if self.integral == "always":
            return (f"integral as printed in (16): in free space it winds up at f_d = {f_dn:g} N s "
                    "per second.")
        same = "in contact it is the law (16), with the same steady state (12)-(13)"
        if self.integral == "in_contact":
            return (f"integral held while the measured force is at or below "
                    f"{self.threshold(f_dn):g} N (free space); {same}.")
        return (f"integral clamped to |∫| <= {self.integral_limit:g} N s (anti-windup); {same} "
                "while the equilibrium's integral is within the clamp.")

    def threshold(self, f_dn: float) -> float:
        """The ``in_contact`` force threshold, N: ``contact_threshold`` or ``f_dn / 10``.

        Parameters
        ----------
        f_dn : float
            Desired normal force, N.
        """
        return float(self.contact_threshold) if self.contact_threshold is not None else 0.1 * f_dn


# --------------------------------------------------------------------------- problem
@dataclass(frozen=True)
class Problem:
    """A complete design problem: plant (bounds or robot + workspace), environment, task, limits.

    Exactly one of ``bounds`` or ``robot`` (with ``workspace``) gives the plant facts.
    """

    name: str = "problem"
    description: str = ""
    bounds: PlantBounds | None = None
    robot: RobotSpec | None = None
    workspace: Workspace | None = None
    environment: Environment = field(default_factory=Environment)
    task: Task = field(default_factory=Task)
    limits: GainLimits = field(default_factory=GainLimits)
    design: DesignSpec = field(default_factory=DesignSpec)
    simulation: SimulationSpec = field(default_factory=SimulationSpec)
    gains: Gains | None = None
    sensor: SensorSpec = field(default_factory=SensorSpec)
    controller: ControllerSpec = field(default_factory=ControllerSpec)

    def __post_init__(self) -> None:
        _set(self, "name", str(self.name))
        _set(self, "description", str(self.description))
        if self.bounds is None and self.robot is None:
            raise SpecError(
                "problem",
                "needs either a [bounds] table (lambda_max, phi) or a [robot] table with a [workspace].",
            )
        if self.robot is not None and self.workspace is None and self.bounds is None:
            raise SpecError("workspace", "a [robot] problem needs a [workspace] box over which to bound B(x).")
        self.sensor.check_period(self.simulation.sample_period)
        mf = self.design.max_force
        if mf is not None and mf <= self.task.force:
            raise SpecError(
                "design.max_force",
                f"{mf:g} N is not above the desired force task.force = {self.task.force:g} N; "
                "the steady state (13) alone reaches f_d.",
            )


_TABLES: dict[str, type] = {
    "bounds": PlantBounds,
    "robot": RobotSpec,
    "workspace": Workspace,
    "environment": Environment,
    "task": Task,
    "design": DesignSpec,
    "simulation": SimulationSpec,
    "gains": Gains,
    "sensor": SensorSpec,
    "controller": ControllerSpec,
}


def _build(cls: type, table_name: str, data: Any) -> Any:
    if not isinstance(data, Mapping):
        raise SpecError(table_name, f"expected a table, got {type(data).__name__}.")
    allowed = set(cls.__dataclass_fields__)  # type: ignore[attr-defined]
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise SpecError(
            f"{table_name}.{unknown[0]}",
            f"unknown key; allowed keys in [{table_name}] are: {', '.join(sorted(allowed))}.",
        )
    kwargs = dict(data)
    for key in ("lock",):
        if key in kwargs and isinstance(kwargs[key], str):
            raise SpecError(f"{table_name}.{key}", "expected a list of joint names, e.g. [\"j1\", \"j2\"].")
    return cls(**kwargs)


def _build_limits(data: Any) -> GainLimits:
    if not isinstance(data, Mapping):
        raise SpecError("limits", f"expected a table, got {type(data).__name__}.")
    defaults = GainLimits()
    out = {}
    for key, value in data.items():
        if key not in ("kp", "kd", "kf", "ki"):
            raise SpecError(f"limits.{key}", "unknown gain; limits are given for kp, kd, kf, ki.")
        fname = f"limits.{key}"
        if isinstance(value, Mapping):
            unknown = sorted(set(value) - {"min", "max"})
            if unknown:
                raise SpecError(f"{fname}.{unknown[0]}", "unknown key; use min and max.")
            d = getattr(defaults, key)
            out[key] = Range(value.get("min", d.lo), value.get("max", d.hi), fname)
        elif isinstance(value, Sequence) and not isinstance(value, str) and len(value) == 2:
            out[key] = Range(value[0], value[1], fname)
        else:
            raise SpecError(fname, "expected {min = ..., max = ...} or [min, max].")
    return GainLimits(**out)


def problem_from_dict(data: Mapping[str, Any]) -> Problem:
    """Build a :class:`Problem` from a parsed TOML document.

    Parameters
    ----------
    data : mapping
        The document: top-level ``name``, ``description`` and the tables ``bounds``,
        ``robot``, ``workspace``, ``environment``, ``task``, ``limits``, ``design``,
        ``simulation``, ``gains``.

    Returns
    -------
    Problem

    Raises
    ------
    SpecError
        For an unknown key, a missing table or an invalid value, naming the field.
    """
    if not isinstance(data, Mapping):
        raise SpecError("problem", "expected a TOML document (a table at top level).")
    allowed = {"name", "description", "limits", *_TABLES}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise SpecError(unknown[0], f"unknown top-level key; allowed: {', '.join(sorted(allowed))}.")
    kwargs: dict[str, Any] = {}
    for key in ("name", "description"):
        if key in data:
            kwargs[key] = str(data[key])
    for key, cls in _TABLES.items():
        if key in data:
            kwargs[key] = _build(cls, key, data[key])
    if "limits" in data:
        kwargs["limits"] = _build_limits(data["limits"])
    return Problem(**kwargs)


def load_problem(path: str | Path) -> Problem:
    """Read a TOML problem file.

    Parameters
    ----------
    path : str or Path
        The file. It is parsed with :mod:`tomllib`; nothing in it is executed.

    Raises
    ------
    SpecError
        If the file is missing, is not valid TOML, or holds an invalid problem.
    """
    p = Path(path)
    if not p.is_file():
        raise SpecError("problem", f"file {str(p)!r} not found; give the path of a TOML problem file.")
    try:
        with p.open("rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError("problem", f"{str(p)!r} is not valid TOML: {exc}.") from None
    data.setdefault("name", p.stem)
    return problem_from_dict(data)


def default_problem_path() -> Path:
    """Path of the built-in default problem shipped inside the package."""
    return Path(str(resources.files("lyapforce").joinpath("data/default.toml")))


def default_problem() -> Problem:
    """The built-in default problem (a copy lives in ``examples/default.toml``)."""
    return load_problem(default_problem_path())


def to_dict(obj: Any) -> Any:
    """JSON-ready form of a spec or result.

    Parameters
    ----------
    obj : dataclass instance, mapping, sequence or scalar
        Dataclasses go through :func:`dataclasses.asdict`; tuples and arrays become lists,
        numpy scalars become Python scalars, non-finite floats become ``None``.
    """
    if hasattr(obj, "__dataclass_fields__"):
        return _jsonable(asdict(obj))
    return _jsonable(obj)


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    return value
