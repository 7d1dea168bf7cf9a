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

import enum
import inspect
import json
import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import MISSING, dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from lyapforce import catalogue
from lyapforce.catalogue import (  # the branch names are catalogue data; re-exported here
    ARM6_BRANCHES,
    ARM_BRANCHES,
    NO_OFFSET_BRANCHES,
    SINGLE_BRANCH,
    WORST_BRANCH,
)
from lyapforce.errors import SpecError
from lyapforce.runtime.io import not_a_file

__all__ = [
    "OperationalCoordinates",
    "PoseBox",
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
    "INTEGRAL_CODES",
    "COMPUTATION_DELAYS",
    "IntegralVariant",
    "SensorFilter",
    "SENSOR_FILTERS",
    "Problem",
    "check_delay_within_run",
    "Kind",
    "FieldInfo",
    "NumberRange",
    "field_range",
    "MAGNITUDE_MAX",
    "BOUNDS_METHODS",
    "MAX_FILE_BYTES",
    "MAX_DEPTH",
    "load_problem",
    "problem_from_dict",
    "problem_fields",
    "problem_json_schema",
    "problem_schema_path",
    "unit_vector",
    "positive_number",
    "shown",
    "got",
    "SHOWN_MAX",
    "default_problem",
    "default_problem_path",
    "to_dict",
]

Vec3 = tuple[float, float, float]
#: Three closed intervals ``((lo, hi), (lo, hi), (lo, hi))``: a box of the components of φ, rad.
Box3 = tuple[tuple[float, float], tuple[float, float], tuple[float, float]]
#: Field metadata: the field is left out of :func:`to_dict` while its value is None (the
#: 6-DOF keys, so that a 3-DOF problem's document, report.json and cache keys do not change).
OMIT_NONE = "omit_if_none"


# --------------------------------------------------------------------------- helpers
#: Largest magnitude any number in a specification may have. Physical inputs of this
#: controller (gains, kg, N/m, m, s) are many orders below it, even in other time units
#: (k_P in N/m per ms² is 1e6 times larger), and products of a few of them (the conditions
#: square gains and bounds) stay far from float overflow: ``check`` at every corner of
#: [1e-300, 1e15] raises no warning.
MAGNITUDE_MAX = 1.0e15


#: Longest rendering of a value that a message quotes, characters: a 400-digit integer or a
#: long text is cut (the message stays one readable line).
SHOWN_MAX = 40


def shown(value: Any) -> str:
    """``value`` as a message quotes it: TOML's spelling (``true``, ``'text'``), cut short.

    Parameters
    ----------
    value : object
        A value read from a problem file or a flag.

    Returns
    -------
    str
        At most about :data:`SHOWN_MAX` characters; a longer rendering is cut, with its
        length said (``"99999…99999 (400 characters)"``).
    """
    if isinstance(value, (bool, np.bool_)):
        text = "true" if value else "false"
    elif isinstance(value, (int, np.integer)):
        text = str(int(value))
    elif isinstance(value, (float, np.floating)):
        text = repr(float(value))
    elif value is None:
        text = "nothing"
    elif isinstance(value, str):
        text = repr(value)  # 'text': a TOML literal string
    else:
        try:
            text = json.dumps(value, ensure_ascii=False, allow_nan=True)
        except (TypeError, ValueError):  # not a TOML value: Python's own spelling
            text = repr(value)
    if len(text) > SHOWN_MAX:
        half = (SHOWN_MAX - 2) // 2
        text = f"{text[:half]}…{text[-half:]} ({len(text)} characters)"
    return text


def got(value: Any) -> str:
    """What a message says it got: the value and its type in plain words.

    ``true (a boolean)``, ``5 (an integer)``, ``'' (text)``, ``[1, 2] (a list)``,
    ``{"a": 1} (a table)``; values are rendered by :func:`shown`.

    Parameters
    ----------
    value : object
        The value refused.

    Returns
    -------
    str
    """
    if isinstance(value, (bool, np.bool_)):
        kind = "a boolean"
    elif isinstance(value, (int, np.integer)):
        kind = "an integer"
    elif isinstance(value, (float, np.floating)):
        kind = "a number"
    elif isinstance(value, str):
        kind = "text"
    elif isinstance(value, Mapping):
        kind = "a table"
    elif isinstance(value, (list, tuple)):
        kind = "a list"
    elif value is None:
        return "nothing"
    else:
        kind = f"a Python {type(value).__name__}"
    return f"{shown(value)} ({kind})"


def _is_number(value: Any) -> bool:
    # Exact types: a bool is not a number, nor is a string that looks like one.
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def _finite(field_name: str, value: Any) -> float:
    if not _is_number(value):
        raise SpecError(field_name, f"expected a number, got {got(value)}; write it without quotes, e.g. 1.5.")
    try:
        v = float(value)
    except OverflowError:  # an integer beyond the float range
        v = math.inf
    if not math.isfinite(v):
        raise SpecError(field_name, f"must be a finite number, got {shown(value)}.")
    if abs(v) > MAGNITUDE_MAX:
        raise SpecError(field_name, f"{v:g} is out of range: numbers must lie within ±{MAGNITUDE_MAX:g}.")
    return v


def _positive(field_name: str, value: Any, *, unit: str = "") -> float:
    v = _finite(field_name, value)
    if v <= 0.0:
        u = f" {unit}" if unit else ""
        raise SpecError(field_name, f"must be > 0{u}, got {v!r}.")
    return v


def positive_number(field_name: str, value: Any, *, unit: str = "") -> float:
    """``value`` as a float if it is a number in (0, :data:`MAGNITUDE_MAX`], else SpecError.

    Parameters
    ----------
    field_name : str
        The field or option for the message (``"--rho"``).
    value : object
        The value to check (a bool or text is refused).
    unit : str
        Unit for the message.

    Returns
    -------
    float
    """
    return _positive(field_name, value, unit=unit)


def _nonnegative(field_name: str, value: Any) -> float:
    v = _finite(field_name, value)
    if v < 0.0:
        raise SpecError(field_name, f"must be >= 0, got {v!r}.")
    return v


def _sequence(field_name: str, value: Any, what: str) -> Sequence[Any]:
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Sequence | np.ndarray):
        raise SpecError(field_name, f"expected {what}, got {got(value)}.")
    return value


def _vec3(field_name: str, value: Any, *, check=_finite) -> Vec3:  # type: ignore[no-untyped-def]
    seq = _sequence(field_name, value, "a list of three numbers [x, y, z]")
    if len(seq) != 3:
        raise SpecError(field_name, f"expected three numbers [x, y, z], got {len(seq)}.")
    return tuple(check(f"{field_name}[{i}]", v) for i, v in enumerate(seq))  # type: ignore[return-value]


def _any_finite(field_name: str, value: Any) -> float:
    # A component of a direction: any finite size (the vector is scaled before use).
    if not _is_number(value):
        raise SpecError(field_name, f"expected a number, got {got(value)}.")
    try:
        v = float(value)
    except OverflowError:
        v = math.inf
    if not math.isfinite(v):
        raise SpecError(field_name, f"must be a finite number, got {shown(value)}.")
    return v


def _text(field_name: str, value: Any, *, optional: bool = False) -> Any:
    if value is None and optional:
        return None
    if not isinstance(value, str):
        raise SpecError(field_name, f"expected text in quotes, got {got(value)}.")
    return value


def _names(field_name: str, value: Any) -> tuple[str, ...]:
    seq = _sequence(field_name, value, 'a list of names, e.g. ["j1", "j2"]')
    return tuple(_text(f"{field_name}[{i}]", v) for i, v in enumerate(seq))


def _numbers(field_name: str, value: Any) -> tuple[float, ...]:
    seq = _sequence(field_name, value, "a list of numbers, e.g. [0.0, 1.57]")
    return tuple(_finite(f"{field_name}[{i}]", v) for i, v in enumerate(seq))


def unit_vector(field_name: str, value: Any) -> Vec3:
    """A direction normalised to unit length, eq. (6)'s ``n``.

    The vector is first divided by its largest component, then by its norm, so that
    neither an overflowing square (``[0, 0, -1e200]``) nor an underflowing one
    (``[0, 0, 1e-200]``) changes the direction.

    Parameters
    ----------
    field_name : str
        Name of the field for messages.
    value : sequence of three numbers
        The vector; any finite, non-zero size.

    Returns
    -------
    tuple of three floats

    Raises
    ------
    SpecError
        For a zero vector, a non-finite or non-numeric component or a wrong length.
    """
    n = np.array(_vec3(field_name, value, check=_any_finite), dtype=float)
    scale = float(np.max(np.abs(n)))
    if scale == 0.0:
        raise SpecError(field_name, "must be a non-zero vector (the plane's normal).")
    n = n / scale
    return tuple(float(v) for v in n / float(np.linalg.norm(n)))  # type: ignore[return-value]


# --------------------------------------------------------------------------- ranges
#: The key of a dataclass field's metadata that holds its :class:`NumberRange`.
RANGE = "range"


@dataclass(frozen=True)
class NumberRange:
    """The values a numeric key admits: one statement read by the validator, the schema and the docs.

    Every number is also finite and within ±:data:`MAGNITUDE_MAX`. A field declares its range
    as metadata (``field(metadata={RANGE: NumberRange(0.0, exclusive=True)})``); its
    dataclass validates with :meth:`check`, :func:`problem_json_schema` writes
    :meth:`schema` and the problem-file reference prints :meth:`text`.

    Parameters
    ----------
    minimum : float, optional
        The smallest value (None: only ``-MAGNITUDE_MAX``).
    exclusive : bool
        Whether ``minimum`` itself is refused (``> minimum`` instead of ``>= minimum``).
    maximum : float, optional
        The largest value, included (None: only ``MAGNITUDE_MAX``).
    why : str
        Said in the refusal after the limit (``"1 means no margin"``).
    """

    minimum: float | None = None
    exclusive: bool = False
    maximum: float | None = None
    why: str = ""

    def text(self, unit: str = "") -> str:
        """The range for a reader: ``> 0``, ``>= 1``, ``1 to 2`` (with ``unit`` after it).

        Parameters
        ----------
        unit : str
            Appended after the number(s).

        Returns
        -------
        str
        """
        u = f" {unit}" if unit else ""
        if self.minimum is not None and self.maximum is not None:
            if self.exclusive:
                return f"> {self.minimum:g} and <= {self.maximum:g}{u}"
            return f"from {self.minimum:g} to {self.maximum:g}{u}"
        if self.minimum is not None:
            return f"{'>' if self.exclusive else '>='} {self.minimum:g}{u}"
        if self.maximum is not None:
            return f"<= {self.maximum:g}{u}"
        return ""

    def check(self, field_name: str, value: Any, *, unit: str = "") -> float:
        """``value`` as a float if it is a finite number in the range, else SpecError.

        Parameters
        ----------
        field_name : str
            The field for the message (``"bounds.lambda_max"``).
        value : object
            The value (a bool or text is refused).
        unit : str
            Unit for the message.

        Returns
        -------
        float
        """
        v = _finite(field_name, value)
        lo, hi = self.minimum, self.maximum
        if (lo is not None and (v < lo or (self.exclusive and v == lo))) or (hi is not None and v > hi):
            why = f" ({self.why})" if self.why else ""
            shown = value if isinstance(value, int) and not isinstance(value, bool) else v  # -1, not -1.0
            raise SpecError(field_name, f"must be {self.text(unit)}{why}, got {shown!r}.")
        return v

    def schema(self) -> dict[str, float]:
        """The JSON Schema keywords of the range (``exclusiveMinimum``, ``minimum``, ``maximum``).

        Returns
        -------
        dict
        """
        out: dict[str, float] = {}
        if self.minimum is not None:
            out["exclusiveMinimum" if self.exclusive else "minimum"] = self.minimum
        if self.maximum is not None:
            out["maximum"] = min(self.maximum, MAGNITUDE_MAX)
        return out


def _within(minimum: float | None = None, *, exclusive: bool = False, maximum: float | None = None,
            why: str = "", omit_if_none: bool = False, **kwargs: Any) -> Any:
    """A dataclass field whose admitted values are ``NumberRange(minimum, exclusive, maximum, why)``.

    ``omit_if_none``: left out of :func:`to_dict` while None (:data:`OMIT_NONE`)."""
    meta: dict[str, Any] = {RANGE: NumberRange(minimum, exclusive, maximum, why)}
    if omit_if_none:
        meta[OMIT_NONE] = True
    return field(metadata=meta, **kwargs)


def _six_dof_field() -> Any:
    """A 6-DOF-only key: default None, and then absent from :func:`to_dict`."""
    return field(default=None, metadata={OMIT_NONE: True})


def field_range(cls: type, name: str) -> NumberRange | None:
    """The :class:`NumberRange` a spec dataclass declares for one of its fields (None: none).

    Parameters
    ----------
    cls : type
        The dataclass (``PlantBounds``).
    name : str
        The field (``"lambda_max"``).

    Returns
    -------
    NumberRange or None
    """
    f = cls.__dataclass_fields__.get(name)  # type: ignore[attr-defined]
    return None if f is None else f.metadata.get(RANGE)


def _checked(obj: Any, table: str, name: str, *, unit: str = "") -> float:
    # A field's value validated against the range its metadata declares (the one statement).
    rng = field_range(type(obj), name)
    assert rng is not None, f"{type(obj).__name__}.{name} declares no range"
    return rng.check(f"{table}.{name}", getattr(obj, name), unit=unit)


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
        k_F > 0; the derivation holds for k_F >= 0, since k_F enters only through
        k'_F = 1 + k_F, so k_F = 0 is covered).
    ki : float
        Integral force gain k_I, 1/s. Must be > 0: the integral action is what
        removes the force error.
    """

    kp: float = _within(0.0, exclusive=True)
    kd: float = _within(0.0, exclusive=True)
    kf: float = _within(0.0)
    ki: float = _within(0.0, exclusive=True, why="the integral action removes the force error")

    def __post_init__(self) -> None:
        _set(self, "kp", _checked(self, "gains", "kp", unit="N/m"))
        _set(self, "kd", _checked(self, "gains", "kd", unit="N s/m"))
        _set(self, "kf", _checked(self, "gains", "kf"))
        _set(self, "ki", _checked(self, "gains", "ki", unit="1/s"))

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
        Φ, an upper bound of ‖Σ e_i ∂B/∂x_i‖ over the region of interest, kg. >= 0.
    lambda_min : float, optional
        λ_m, a lower bound of the smallest eigenvalue of B(x), kg. Needed for margins of
        V's positive definiteness; when absent, those margins are not reported.
    source : str
        Where the numbers come from ("user", "sampled estimate", ...). Free text, shown
        in reports (escaped).
    """

    lambda_max: float = _within(0.0, exclusive=True)
    phi: float = _within(0.0)
    lambda_min: float | None = _within(0.0, exclusive=True, default=None)
    source: str = "user"

    def __post_init__(self) -> None:
        lM = _checked(self, "bounds", "lambda_max", unit="kg")
        _set(self, "lambda_max", lM)
        _set(self, "phi", _checked(self, "bounds", "phi", unit="kg"))
        if self.lambda_min is not None:
            lm = _checked(self, "bounds", "lambda_min", unit="kg")
            if lm > lM:
                raise SpecError(
                    "bounds.lambda_min",
                    f"λ_m = {lm!r} exceeds λ_M = {lM!r}; λ_m is the smallest eigenvalue "
                    "of B, so it must be <= lambda_max.",
                )
            _set(self, "lambda_min", lm)
        _set(self, "source", _text("bounds.source", self.source))


# --------------------------------------------------------------------------- environment
@dataclass(frozen=True)
class Environment:
    """A frictionless elastic plane, eqs. (6)-(8).

    Parameters
    ----------
    normal : (3,) float
        Unit normal n, pointing into the environment. A non-unit vector is normalised
        (scaled first, so any finite size works); the zero vector is refused.
    point : (3,) float
        A point x0 of the undeformed plane, m.
    stiffness : float
        Nominal stiffness k, N/m (used by simulations).
    stiffness_min, stiffness_max : float
        Range [k_min, k_max] the design must cover, N/m. Default: the nominal value.
    """

    normal: Vec3 = (0.0, 0.0, -1.0)
    point: Vec3 = (0.0, 0.0, 0.0)
    stiffness: float = _within(0.0, exclusive=True, default=1.0e4)
    stiffness_min: float | None = _within(0.0, exclusive=True, default=None)
    stiffness_max: float | None = _within(0.0, exclusive=True, default=None)

    def __post_init__(self) -> None:
        _set(self, "normal", unit_vector("environment.normal", self.normal))
        _set(self, "point", _vec3("environment.point", self.point))
        k = _checked(self, "environment", "stiffness", unit="N/m")
        _set(self, "stiffness", k)
        kmin = k if self.stiffness_min is None else _checked(self, "environment", "stiffness_min", unit="N/m")
        kmax = k if self.stiffness_max is None else _checked(self, "environment", "stiffness_max", unit="N/m")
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

    Parameters
    ----------
    position : (3,) float
        Desired position x_d in the base frame, m.
    force : float
        Desired normal force f_dn along n, N. Must be >= 0.
    orientation : (3,) float, optional
        6-DOF arms only (``[robot] dof = 6``): the desired orientation φ_d, rad, as the rotation
        vector of R_d R₀ᵀ (relative to ``workspace.reference_orientation`` R₀), inside
        ``workspace.orientation_box`` (so ‖φ_d‖ < π). Default (0, 0, 0): the tool held at R₀.
    """

    position: Vec3 = (0.4, 0.0, 0.2)
    force: float = _within(0.0, why="a frictionless unilateral plane can only be pushed", default=10.0)
    orientation: Vec3 | None = _six_dof_field()

    def __post_init__(self) -> None:
        _set(self, "position", _vec3("task.position", self.position))
        _set(self, "force", _checked(self, "task", "force", unit="N"))
        if self.orientation is not None:
            _set(self, "orientation", _rotation_vector("task.orientation", _vec3("task.orientation", self.orientation)))


# --------------------------------------------------------------------------- limits
@dataclass(frozen=True)
class Range:
    """A closed interval [lo, hi] with 0 <= lo <= hi < inf."""

    lo: float = _within(0.0)
    hi: float = _within(0.0, exclusive=True)
    name: str = "range"

    def __post_init__(self) -> None:
        lo = field_range(Range, "lo").check(f"{self.name}.min", self.lo)  # type: ignore[union-attr]
        hi = _finite(f"{self.name}.max", self.hi)
        if hi < lo:
            raise SpecError(f"{self.name}.max", f"max = {hi!r} is below min = {lo!r}.")
        field_range(Range, "hi").check(f"{self.name}.max", hi)  # type: ignore[union-attr]
        _set(self, "lo", lo)
        _set(self, "hi", hi)

    def contains(self, value: float) -> bool:
        """Whether ``lo <= value <= hi``."""
        return self.lo <= value <= self.hi


@dataclass(frozen=True)
class GainLimits:
    """The user's admissible range for each gain (actuator, noise, sample-rate limits).

    Parameters
    ----------
    kp : Range
        Admissible k_P, N/m.
    kd : Range
        Admissible k_D, N s/m.
    kf : Range
        Admissible k_F, dimensionless.
    ki : Range
        Admissible k_I, 1/s. Its upper end must be > 0.
    """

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
        envelope allows it (:mod:`lyapforce.gains.envelope`), at this speed or at
        ``controller.approach_speed_limit`` when the set point ramps faster.
    """

    robustness_min: float = _within(1.0, why="1 means no margin", default=1.5)
    rho: float | None = _within(0.0, exclusive=True, default=None)
    max_force: float | None = _within(0.0, exclusive=True, default=None)
    approach_speed: float | None = _within(0.0, exclusive=True, default=None)

    def __post_init__(self) -> None:
        _set(self, "robustness_min", _checked(self, "design", "robustness_min"))
        if self.rho is not None:
            _set(self, "rho", _checked(self, "design", "rho", unit="1/s"))
        # Envelope requirements (lyapforce.gains.envelope): the largest contact force allowed after an
        # impact, N, and the set-point approach speed the task needs, m/s.
        for name in ("max_force", "approach_speed"):
            if getattr(self, name) is not None:
                _set(self, name, _checked(self, "design", name))


# --------------------------------------------------------------------------- robot
@dataclass(frozen=True)
class RobotSpec:
    """Which arm model to use: a built-in name or a URDF.

    Parameters
    ----------
    name : str
        A built-in model (``lyapforce bounds --help`` and the robot pages list them) or
        ``"urdf"`` for a URDF file.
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
    dof : int
        Active joints: 3 (position of the operational point; the default) or 6 (position
        and orientation: the built-ins that offer six joints, as their robot pages say, and a
        URDF locked down to six one-DOF joints).
    """

    name: str = "ur5"
    urdf: str | None = None
    frame: str | None = None
    lock: tuple[str, ...] = ()
    lock_values: tuple[float, ...] = ()
    payload: float = _within(0.0, default=0.0)
    dof: int = 3

    def __post_init__(self) -> None:
        name = _text("robot.name", self.name).lower()
        builtins = catalogue.builtin_names()
        if name not in (*builtins, catalogue.URDF_NAME):
            raise SpecError(
                "robot.name",
                f"unknown robot {shown(self.name)}; choose {', '.join(builtins)}, or "
                f"{catalogue.URDF_NAME} with robot.urdf.",
            )
        _set(self, "name", name)
        known = catalogue.entry(name)
        offered = known.dofs if known is not None else catalogue.URDF_DOFS
        dof = self.dof
        if isinstance(dof, bool) or not isinstance(dof, int | float) or dof != int(dof) or int(dof) not in offered:
            what = f"the built-in {name!r}" if known is not None else "a URDF model"
            raise SpecError(
                "robot.dof",
                f"{what} offers {' or '.join(map(str, offered))} active joints (3: position; 6: position "
                f"and orientation), got {shown(dof)}.",
            )
        _set(self, "dof", int(dof))
        if name == "urdf" and not self.urdf:
            raise SpecError("robot.urdf", "name = 'urdf' needs the path of a URDF file in robot.urdf.")
        if _text("robot.urdf", self.urdf, optional=True) is not None and not self.urdf.strip():
            raise SpecError("robot.urdf", "is empty; give the path of a URDF file.")
        if _text("robot.frame", self.frame, optional=True) is not None and not self.frame.strip():
            raise SpecError("robot.frame", "is empty; give the operational frame's name or leave it out.")
        _set(self, "lock", _names("robot.lock", self.lock))
        for i, j in enumerate(self.lock):
            if not j.strip():
                raise SpecError(f"robot.lock[{i}]", "is an empty joint name; give the joint's name.")
        vals = _numbers("robot.lock_values", self.lock_values)
        if vals and len(vals) != len(self.lock):
            raise SpecError(
                "robot.lock_values",
                f"gives {len(vals)} values for {len(self.lock)} locked joints; give one per joint or none.",
            )
        _set(self, "lock_values", vals)
        _set(self, "payload", _checked(self, "robot", "payload", unit="kg"))
        # The rules lyapforce.plant.robots.load_robot applies, here too: a problem that validates
        # is one every command can load.
        if name == "urdf" and not self.frame:
            raise SpecError("robot.frame", "a URDF robot needs the name of its operational frame "
                                           "(a link or joint of the URDF, e.g. frame = \"tool0\").")
        if known is None:
            return
        if self.lock and (not known.lockable or self.dof == 6):
            why = "all six joints are active" if known.lockable else "it fixes its own locked joints"
            raise SpecError("robot.lock", f"the built-in {name!r} with dof = {self.dof} takes no lock ({why}); "
                                          "use name = 'urdf' with a URDF file to choose the locked joints.")
        if vals and (self.dof == 6 or not known.lock_values):
            raise SpecError("robot.lock_values", f"the built-in {name!r} with dof = {self.dof} locks no joint "
                                                 "at a value you choose; drop robot.lock_values.")
        if vals and len(vals) != known.lock_values:
            count = {1: "one", 2: "two", 3: "three"}.get(known.lock_values, str(known.lock_values))
            raise SpecError("robot.lock_values", f"the built-in {name!r} needs {count} angles "
                                                 f"(rad), one for each of {', '.join(known.lockable)}.")
        if self.lock and tuple(self.lock) != known.lockable:
            raise SpecError("robot.lock", f"the built-in {name!r} locks {', '.join(known.lockable)}; got "
                                          f"{list(self.lock)}.")
        if known.frames and self.frame not in (None, *known.frames):
            raise SpecError("robot.frame", f"unknown frame {shown(self.frame)} for {known.title}; its only "
                                           f"frame{'s are' if len(known.frames) > 1 else ' is'} "
                                           f"{', '.join(map(repr, known.frames))}.")


#: Every value ``workspace.branch`` (and ``--branch``) accepts.
BRANCH_NAMES = (WORST_BRANCH, *ARM_BRANCHES, *NO_OFFSET_BRANCHES, SINGLE_BRANCH, *ARM6_BRANCHES)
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
            f"{shown(b)} no longer names one pose: it did not say which shoulder (left or right) the "
            f"arm works with. Use {WORST_BRANCH} (the default: every reachable branch, worst case) "
            f"or a full branch: {', '.join(ARM_BRANCHES)} (shoulder_elbow).",
        )
    if b not in BRANCH_NAMES:
        raise SpecError(
            field_name,
            f"unknown inverse-kinematics branch {shown(b)}; choose {WORST_BRANCH} or one of "
            f"{', '.join(BRANCH_NAMES[1:])}.",
        )
    return b


#: How a robot's bounds are obtained over its workspace (``workspace.method``).
BOUNDS_METHODS = ("sampled", "proven")


@dataclass(frozen=True)
class Workspace:
    """A box in the robot's base frame and an error radius, over which bounds are taken.

    Parameters
    ----------
    lower, upper : (3,) float
        Corners of the box, m. ``lower[i] <= upper[i]``.
    e_max : float
        Radius of the error ball ‖e‖ ≤ e_max in (28), m. > 0.
    branch : str
        Inverse-kinematics branch: ``"worst"`` (default) bounds every branch that reaches the
        whole box and keeps the worst case; ``"left_up"``, ``"left_down"``, ``"right_up"``,
        ``"right_down"`` name one shoulder × elbow branch of an arm with a lateral shoulder
        offset (UR5, Puma 560), ``"front_up"``, ``"front_down"``, ``"back_up"``,
        ``"back_down"`` one of an arm without (the reduced Panda), and ``"single"`` the point
        model's only one (the geometric definition is in :mod:`lyapforce.plant.robots`).
    method : str
        How the robot's λ_m, λ_M and Φ are obtained over the box: ``"sampled"`` (default), a
        sampled estimate (Sobol points and local refinement; fast, not a proof), or
        ``"proven"``, rigorous bounds by branch and bound in validated arithmetic
        (:func:`lyapforce.plant.proof.proven_bounds`, default tolerance 5 %, at most 20000 boxes and
        120 s); the certificate then holds for the arm over the box, and the error ball
        ‖x − x∞‖ ≤ e_max around the task's equilibrium is checked to lie inside it.
        A proof that cannot close within its budget is an error, never a sampled fallback.
        A 6-DOF problem takes ``"sampled"`` only: proven 6-DOF bounds are offered by ``lyapforce
        bounds --dof 6 --proof`` (:func:`lyapforce.plant.proof6.proven_pose_bounds`), whose proof
        does not close within a job's budget on a task-sized pose box.
    reference_orientation : (3,) float, optional
        6-DOF arms only (``[robot] dof = 6``): R₀, the nominal tool orientation in the base
        frame as a rotation vector, rad (tool pointing down: [3.141592653589793, 0, 0]), of
        norm ≤ π (a larger one, most likely degrees, is refused). Default (0, 0, 0).
    orientation_box : list of three [min, max], optional
        6-DOF arms only: the box of the components of φ (R = exp([φ]×) R₀), rad, over which
        B is bounded; every φ of it must have ‖φ‖ < π − 0.001. Default [[0, 0], [0, 0], [0, 0]].
    length_scale : float, optional
        6-DOF arms only: L > 0, m, of the orientation coordinates L·φ in x = (p, L·φ); λ_m,
        λ_M, Φ and the verdict depend on it. Default 0.1. In the coordinates x = (p, L·φ),
        e_max is the radius of the 6-D error ball, m.
    """

    lower: Vec3 = (0.3, -0.15, 0.05)
    upper: Vec3 = (0.5, 0.15, 0.25)
    e_max: float = _within(0.0, exclusive=True, default=0.05)
    branch: str = WORST_BRANCH
    method: str = "sampled"
    reference_orientation: Vec3 | None = _six_dof_field()
    orientation_box: Box3 | None = _six_dof_field()
    length_scale: float | None = _within(0.0, exclusive=True, default=None, omit_if_none=True)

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
        _set(self, "e_max", _checked(self, "workspace", "e_max", unit="m"))
        _set(self, "branch", validate_branch("workspace.branch", _text("workspace.branch", self.branch)))
        method = _text("workspace.method", self.method)
        if method not in BOUNDS_METHODS:
            raise SpecError(
                "workspace.method",
                f"unknown bounds method {shown(method)}; use {' or '.join(repr(m) for m in BOUNDS_METHODS)} "
                "(sampled: a fast estimate; proven: rigorous bounds, slower).",
            )
        if self.reference_orientation is not None:
            _set(self, "reference_orientation",
                 _vec3("workspace.reference_orientation", self.reference_orientation))
        if self.orientation_box is not None:
            _set(self, "orientation_box", _box3("workspace.orientation_box", self.orientation_box))
        if self.length_scale is not None:
            _set(self, "length_scale", _checked(self, "workspace", "length_scale", unit="m"))
        if self.six_dof_keys:
            self.pose_box()  # ‖φ‖ < π over the orientation box, named workspace.orientation_box

    @property
    def six_dof_keys(self) -> tuple[str, ...]:
        """The 6-DOF keys this workspace sets (``reference_orientation``, ...), in field order."""
        return tuple(k for k in _SIX_DOF_WORKSPACE_KEYS if getattr(self, k) is not None)

    def pose_box(self) -> PoseBox:
        """The pose box of a 6-DOF problem: this position box × the orientation box around R₀.

        Keys not set take their defaults: R₀ = (0, 0, 0), the orientation box {0}³, L = 0.1 m.

        Returns
        -------
        PoseBox
        """
        box = self.orientation_box or ((0.0, 0.0), (0.0, 0.0), (0.0, 0.0))
        coords = OperationalCoordinates(
            self.reference_orientation or (0.0, 0.0, 0.0),
            DEFAULT_LENGTH_SCALE if self.length_scale is None else self.length_scale,
        )
        return PoseBox(self, tuple(b[0] for b in box), tuple(b[1] for b in box), coords)  # type: ignore[arg-type]

    def ball_overshoot(self, centre: Sequence[float], radius: float | None = None) -> float:
        """How far the ball ``‖x − centre‖ ≤ radius`` (default ``e_max``) reaches out of the box, m.

        The theorem needs the bounds wherever ``‖e‖ ≤ e_max`` takes the arm around x∞; a
        value ``<= 0`` means the ball lies inside the box (its distance to the nearest face).

        Parameters
        ----------
        centre : (3,) sequence of float
            The ball's centre, m.
        radius : float, optional
            Its radius, m (default ``e_max``).

        Returns
        -------
        float
        """
        return _box_overshoot(self.lower, self.upper, centre, self.e_max if radius is None else float(radius))


#: The 6-DOF keys of [workspace], in field order.
_SIX_DOF_WORKSPACE_KEYS = ("reference_orientation", "orientation_box", "length_scale")


def _box_overshoot(lower: Sequence[float], upper: Sequence[float], centre: Sequence[float], r: float) -> float:
    """How far the ball ``‖x − centre‖ ≤ r`` reaches out of the box ``[lower, upper]`` (any dimension), m.

    The ball's extent along axis i is ``centre_i ± r``; ``<= 0``: inside, by the distance to
    the nearest face."""
    return max(max(lo - (c - r), (c + r) - hi) for lo, c, hi in zip(lower, centre, upper, strict=True))


def _box3(field_name: str, value: Any) -> Box3:
    """Three ``[min, max]`` intervals, each finite with min <= max."""
    rows = _sequence(field_name, value, "a list of three [min, max] pairs")
    if len(rows) != 3:
        raise SpecError(field_name, f"expected {Kind.BOX3.value}, got {got(value)}.")
    out = []
    for i, row in enumerate(rows):
        pair = _sequence(field_name, row, "a list of three [min, max] pairs")
        if len(pair) != 2:
            raise SpecError(field_name, f"interval {i + 1} must be [min, max], got {got(row)}.")
        lo, hi = _finite(field_name, pair[0]), _finite(field_name, pair[1])
        if lo > hi:
            raise SpecError(field_name, f"inverted interval of φ{'₁₂₃'[i]}: min {lo!r} > max {hi!r}; swap them.")
        out.append((lo, hi))
    return tuple(out)  # type: ignore[return-value]


#: How far past π the norm of a rotation vector given as R₀ or φ_d may reach, rad: room for π
#: rounded up (3.1416); anything larger is not the rotation vector of a rotation.
ROTATION_NORM_SLACK = 1e-3


def _rotation_vector(field_name: str, value: Vec3) -> Vec3:
    """A rotation vector, rad, of norm <= π: a larger one is refused (most likely degrees)."""
    norm = math.sqrt(sum(v * v for v in value))
    if norm > math.pi + ROTATION_NORM_SLACK:
        raise SpecError(
            field_name,
            f"({', '.join(f'{v:g}' for v in value)}) has norm {norm:.6g}, but this is a rotation vector "
            "in radians, of norm ≤ π (3.14159; its direction the axis, its norm the angle): did you give "
            "degrees? (180° about x is [3.141592653589793, 0, 0].)",
        )
    return value


#: Default characteristic length L of the orientation coordinates L·φ, m.
DEFAULT_LENGTH_SCALE = 0.1
#: How close ‖φ‖ may come to π on an orientation box, rad: the rotation vector's log map is
#: not smooth at ‖φ‖ = π (two vectors name the same rotation there).
PI_MARGIN = 1e-3


@dataclass(frozen=True)
class OperationalCoordinates:
    """The 6-DOF operational coordinates x = (p, L·φ) of a tool frame.

    ``p`` is the tool frame's origin in the base frame (m); ``φ`` the rotation vector of
    ``R R₀ᵀ`` (``R = exp([φ]×) R₀``, R the tool frame's orientation in the base frame); ``L``
    a characteristic length that gives the orientation coordinates the unit of a length.

    Parameters
    ----------
    reference_orientation : (3,) float
        R₀ as a rotation vector in the base frame, rad (tool pointing down: (π, 0, 0)), of
        norm ≤ π (a larger one, most likely degrees, is refused).
    length_scale : float
        L, m (> 0; default 0.1).
    """

    reference_orientation: Vec3 = (0.0, 0.0, 0.0)
    length_scale: float = _within(0.0, exclusive=True, default=DEFAULT_LENGTH_SCALE)

    def __post_init__(self) -> None:
        r0 = _vec3("workspace.reference_orientation", self.reference_orientation)
        _set(self, "reference_orientation", _rotation_vector("workspace.reference_orientation", r0))
        rng = field_range(OperationalCoordinates, "length_scale")
        assert rng is not None
        _set(self, "length_scale", rng.check("workspace.length_scale", self.length_scale, unit="m"))


@dataclass(frozen=True)
class PoseBox:
    """A pose box: a position box (with e_max and branch) × a box of φ components around R₀.

    Parameters
    ----------
    workspace : Workspace
        The position box of the tool frame's origin, the error radius e_max of (28) (in the
        coordinates x = (p, L·φ), m) and the IK branch.
    orientation_lower, orientation_upper : (3,) float
        Corners of the box of φ components, rad. Every φ of the box has ‖φ‖ < π − 1e-3.
    coordinates : OperationalCoordinates
        R₀ and L.
    """

    workspace: Workspace
    orientation_lower: Vec3 = (0.0, 0.0, 0.0)
    orientation_upper: Vec3 = (0.0, 0.0, 0.0)
    coordinates: OperationalCoordinates = field(default_factory=OperationalCoordinates)

    def __post_init__(self) -> None:
        if not isinstance(self.workspace, Workspace):
            raise SpecError("workspace", f"expected a Workspace, got {type(self.workspace).__name__}.")
        if not isinstance(self.coordinates, OperationalCoordinates):
            raise SpecError("coordinates", f"expected OperationalCoordinates, got {type(self.coordinates).__name__}.")
        lo = _vec3("workspace.orientation_box", self.orientation_lower)
        hi = _vec3("workspace.orientation_box", self.orientation_upper)
        for i in range(3):
            if lo[i] > hi[i]:
                raise SpecError("workspace.orientation_box",
                                f"inverted interval of φ{'₁₂₃'[i]}: min {lo[i]!r} > max {hi[i]!r}; swap them.")
        far = [lo[i] if abs(lo[i]) >= abs(hi[i]) else hi[i] for i in range(3)]
        reach = math.sqrt(sum(v * v for v in far))
        if reach >= math.pi - PI_MARGIN:
            raise SpecError(
                "workspace.orientation_box",
                f"reaches |φ| = {reach:.6g} rad at φ = ({', '.join(f'{v:g}' for v in far)}) rad; every φ "
                f"of the box must have |φ| < π − {PI_MARGIN:g} rad (the rotation vector is not smooth at "
                "‖φ‖ = π). Shrink the orientation box, or choose a reference orientation R₀ nearer the "
                "orientations of the task.",
            )
        _set(self, "orientation_lower", lo)
        _set(self, "orientation_upper", hi)

    @property
    def lower(self) -> tuple[float, ...]:
        """Lower corner of the box in x = (p, L·φ), m."""
        L = self.coordinates.length_scale
        return (*self.workspace.lower, *(L * v for v in self.orientation_lower))

    @property
    def upper(self) -> tuple[float, ...]:
        """Upper corner of the box in x = (p, L·φ), m."""
        L = self.coordinates.length_scale
        return (*self.workspace.upper, *(L * v for v in self.orientation_upper))

    def x_of(self, position: Sequence[float], orientation: Sequence[float]) -> tuple[float, ...]:
        """``x = (p, L·φ)`` of a position p (m) and an orientation φ (rad), m."""
        L = self.coordinates.length_scale
        return (*(float(v) for v in position), *(L * float(v) for v in orientation))

    def ball_overshoot(self, centre: Sequence[float], radius: float | None = None) -> float:
        """How far the 6-D ball ``‖x − centre‖ ≤ radius`` (default ``workspace.e_max``) in
        x = (p, L·φ) reaches out of the pose box, m (``<= 0``: inside).

        Parameters
        ----------
        centre : (6,) sequence of float
            The ball's centre in x = (p, L·φ), m (:meth:`x_of`).
        radius : float, optional
            Its radius, m.

        Returns
        -------
        float
        """
        r = self.workspace.e_max if radius is None else float(radius)
        return _box_overshoot(self.lower, self.upper, centre, r)

    def contains_orientation(self, phi: Sequence[float]) -> bool:
        """Whether φ (rad) lies in the orientation box."""
        return all(lo <= float(v) <= hi for lo, v, hi in zip(self.orientation_lower, phi, self.orientation_upper,
                                                             strict=True))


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

    duration: float = _within(0.0, exclusive=True, default=5.0)
    sample_period: float = _within(0.0, default=1.0e-3)
    start_offset: float = _within(0.0, default=0.02)

    def __post_init__(self) -> None:
        _set(self, "duration", _checked(self, "simulation", "duration", unit="s"))
        _set(self, "sample_period", _checked(self, "simulation", "sample_period", unit="s"))
        _set(self, "start_offset", _checked(self, "simulation", "start_offset", unit="m"))


# --------------------------------------------------------------------------- sensor, controller
class SensorFilter(enum.StrEnum):
    """Where the force sensor's low-pass filter acts (``[sensor] filter``).

    A member equals (and serialises as) its string: ``SensorFilter.ANALOG == "analog"``.
    """

    DIGITAL = "digital"
    ANALOG = "analog"


#: The values of ``sensor.filter``.
SENSOR_FILTERS = tuple(v.value for v in SensorFilter)


@dataclass(frozen=True)
class SensorSpec:
    """The force sensor of the digital loop: low-pass filter, transport delay, noise.

    Used by the sampled-data analysis and the envelope (:mod:`lyapforce.analysis.sampled`,
    :mod:`lyapforce.gains.envelope`) and by digital simulations (:class:`lyapforce.simulation.simulate.SensorModel`).
    ``filter = "digital"``: the filter acts on the sampled force, its ZOH equivalent updated
    with the current sample (first order: ``y_j = y_{j-1} + a (f_j - y_{j-1})``,
    ``a = 1 - exp(-2π f_c T)``), after the delay. ``filter = "analog"``: the filter acts in
    continuous time on the contact force before the sampler (a hardware anti-aliasing stage),
    so its state is part of the ZOH-discretised plant; the delay follows the sampler.

    Parameters
    ----------
    cutoff_hz : float, optional
        Cut-off frequency f_c of the low-pass filter, Hz; leave it out for no filter. Must lie
        below the Nyquist frequency ``1/(2T)`` (checked by :class:`Problem` against
        ``simulation.sample_period``, and by :meth:`check_period` again wherever a run
        overrides the period).
    filter_order : int
        1 (``ω_c/(s + ω_c)``) or 2 (``ω_c²/(s² + 2ζω_c s + ω_c²)``).
    damping : float
        ζ of the second-order filter, > 0.
    delay_samples : int
        Transport delay d of the force signal, whole samples (>= 0).
    noise_std : float
        White measurement noise per component, N (>= 0; simulations only).
    filter : SensorFilter
        Where the low-pass filter acts: ``digital`` on the samples (firmware), ``analog`` in
        continuous time on the force before the sampler (hardware).
    """

    cutoff_hz: float | None = _within(0.0, exclusive=True, default=None)
    filter_order: int = _within(1.0, maximum=2.0, default=1)
    damping: float = _within(0.0, exclusive=True, default=0.7071067811865476)
    delay_samples: int = _within(0.0, default=0)
    noise_std: float = _within(0.0, default=0.0)
    filter: SensorFilter = SensorFilter.DIGITAL

    def __post_init__(self) -> None:
        if self.cutoff_hz is not None:
            _set(self, "cutoff_hz", _checked(self, "sensor", "cutoff_hz", unit="Hz"))
        order = field_range(SensorSpec, "filter_order")
        allowed = range(int(order.minimum), int(order.maximum) + 1)  # type: ignore[union-attr, arg-type]
        if isinstance(self.filter_order, bool) or self.filter_order not in allowed:
            raise SpecError("sensor.filter_order", f"must be {' or '.join(map(str, allowed))}, got {self.filter_order!r}.")
        _set(self, "filter_order", int(self.filter_order))
        _set(self, "damping", _checked(self, "sensor", "damping"))
        d = self.delay_samples
        if isinstance(d, bool) or not isinstance(d, int | float) or d != int(d):
            raise SpecError(
                "sensor.delay_samples", f"must be a whole number of samples >= 0, got {d!r}."
            )
        _set(self, "delay_samples", int(_checked(self, "sensor", "delay_samples")))
        _set(self, "noise_std", _checked(self, "sensor", "noise_std", unit="N"))
        f = self.filter
        if not isinstance(f, str) or f not in SENSOR_FILTERS:
            raise SpecError(
                "sensor.filter",
                f"unknown filter {shown(self.filter)}; choose one of {', '.join(SENSOR_FILTERS)} "
                "(digital: on the samples; analog: in continuous time before the sampler).",
            )
        _set(self, "filter", SensorFilter(f))

    @property
    def analog(self) -> bool:
        """Whether the filter acts in continuous time before the sampler (and there is one)."""
        return self.cutoff_hz is not None and self.filter == SensorFilter.ANALOG

    def check_period(
        self,
        T: float,
        field_name: str = "simulation.sample_period",
        cutoff_name: str = "sensor.cutoff_hz",
    ) -> None:
        """Raise a SpecError when the filter's cut-off is not below the Nyquist frequency of T.

        Run at load against ``simulation.sample_period`` and again wherever the period (or
        the sensor) is overridden, with the names the values came from (a flag or a key).

        Parameters
        ----------
        T : float
            Sample period, s (0: continuous time, where a filter or delay is refused).
        field_name : str
            Where T comes from (``simulation.sample_period``, ``--sample-period``), for the
            message.
        cutoff_name : str
            Where the cut-off comes from (``sensor.cutoff_hz``, ``--cutoff-hz``): the field
            of the error.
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
                cutoff_name,
                f"{self.cutoff_hz:g} Hz is not below the Nyquist frequency 1/(2T) = {0.5 / T:g} Hz "
                f"of {field_name} = {T:g} s; lower {cutoff_name} or {field_name}.",
            )


class IntegralVariant(enum.StrEnum):
    """The force integral of the law (16) in free space (``[controller] integral``).

    Defined once: :class:`ControllerSpec` validates against it, the digital loop
    (:class:`lyapforce.analysis.digital_loop.DigitalLoop`), the simulation and the approach
    runs read it. A member equals (and serialises as) its string:
    ``IntegralVariant.CLAMPED == "clamped"``.
    """

    ALWAYS = "always"
    IN_CONTACT = "in_contact"
    CLAMPED = "clamped"


#: Force-integral variants of the law (16) in free space, see :class:`ControllerSpec`.
INTEGRAL_VARIANTS = tuple(v.value for v in IntegralVariant)
#: Each variant's integer code, its place in :class:`IntegralVariant` (always 0, in_contact 1,
#: clamped 2): the compiled core's kernels and the exported controllers' ``LF_INTEGRAL_*`` use it.
INTEGRAL_CODES = {v.value: i for i, v in enumerate(IntegralVariant)}

#: The values of ``controller.computation_delay``, samples.
COMPUTATION_DELAYS = (0, 1)


@dataclass(frozen=True)
class ControllerSpec:
    """How the law (16) behaves before contact: its force integral and set-point speed.

    In contact (force above the threshold, integral below its limit) every variant *is* the
    law (16): the steady state (12)–(13) and the paper's theorem are unchanged. They differ
    in free space only, where ``f = 0`` and the printed integral winds up at ``f_d`` N s per s.

    A variant given as a string is taken as its member (an unknown one is refused naming
    ``controller.integral``), as ``SensorSpec.filter`` is.

    Parameters
    ----------
    integral : IntegralVariant
        ``always``: the integral as printed (integrates ``f_d - f`` in free space too);
        ``in_contact``: it integrates only while the measured normal force exceeds
        ``contact_threshold`` (held otherwise); ``clamped``: anti-windup, ``‖∫‖ <= integral_limit``.
    integral_limit : float, optional
        Clamp of the integral, N s (> 0; needed by ``clamped``). It must exceed the
        equilibrium's integral k_P nᵀ(x∞ − x_d)/k_I in magnitude, or the clamp stops
        the loop short of (12)–(13) (the envelope says so).
    contact_threshold : float, optional
        Force threshold of ``in_contact``, N (> 0); default a tenth of ``task.force``.
    approach_speed_limit : float, optional
        Largest speed of the position set point, m/s: x_d moves from the start towards
        ``task.position`` at this speed (left out: it steps there at once). The gains must
        approach without a bounce at it: ``tune`` checks it, and exits 1 when it fails;
        ``export`` refuses it.
    computation_delay : int
        Samples between sampling and applying the command: 0 (the command computed from
        sample j is applied at t_j) or 1 (applied at t_{j+1}, a one-sample computation delay).
    """

    integral: IntegralVariant = IntegralVariant.ALWAYS
    integral_limit: float | None = _within(0.0, exclusive=True, default=None)
    contact_threshold: float | None = _within(0.0, exclusive=True, default=None)
    approach_speed_limit: float | None = _within(0.0, exclusive=True, default=None)
    computation_delay: int = 0

    def __post_init__(self) -> None:
        cd = self.computation_delay
        if isinstance(cd, bool) or cd not in COMPUTATION_DELAYS:
            raise SpecError(
                "controller.computation_delay",
                f"must be 0 or 1 samples (the command of sample j applied at j or j+1), got {shown(cd)}.",
            )
        _set(self, "computation_delay", int(cd))
        if not isinstance(self.integral, str) or self.integral not in INTEGRAL_VARIANTS:
            raise SpecError(
                "controller.integral",
                f"unknown variant {shown(self.integral)}; choose one of {', '.join(INTEGRAL_VARIANTS)}.",
            )
        _set(self, "integral", IntegralVariant(self.integral))
        for name, unit in (
            ("integral_limit", "N s"), ("contact_threshold", "N"), ("approach_speed_limit", "m/s")
        ):
            if getattr(self, name) is not None:
                _set(self, name, _checked(self, "controller", name, unit=unit))
        if self.integral == IntegralVariant.CLAMPED and self.integral_limit is None:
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
        if self.integral == IntegralVariant.ALWAYS:
            return (f"integral as printed in (16): in free space it winds up at f_d = {f_dn:g} N s "
                    "per second.")
        same = "in contact it is the law (16), with the same steady state (12)-(13)"
        if self.integral == IntegralVariant.IN_CONTACT:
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


def check_delay_within_run(delay_samples: int, T: float, duration: float,
                           field_name: str = "sensor.delay_samples") -> None:
    """Refuse a sensor delay longer than the run, with the delay in seconds and the run's length.

    A delay of d samples is ``d T`` s; a run of ``duration`` s never sees a force sample that
    arrives later, and the loop's state (a shift register of d samples) would cost memory and
    time for nothing.

    Parameters
    ----------
    delay_samples : int
        d, samples.
    T : float
        Sample period, s (0: continuous time; the delay is refused elsewhere).
    duration : float
        Length of the run, s.
    field_name : str
        Where d comes from (``sensor.delay_samples``, ``--delay-samples``).
    """
    if T <= 0 or delay_samples <= 0:
        return
    if delay_samples * T > duration:
        raise SpecError(
            field_name,
            f"{delay_samples:,} samples at T = {T:g} s is a delay of {delay_samples * T:g} s, longer "
            f"than the run of {duration:g} s (simulation.duration): no force sample would reach the "
            f"controller. A real sensor delays by a few samples; at most {int(duration / T):,} here.",
        )


# --------------------------------------------------------------------------- problem
@dataclass(frozen=True)
class Problem:
    """A complete design problem: plant (bounds or robot + workspace), environment, task, limits.

    Exactly one of ``bounds`` or ``robot`` (with ``workspace``) gives the plant facts.

    Parameters
    ----------
    name : str
        Name of the problem, shown in outputs and reports (a problem file's stem when the
        file gives none).
    description : str
        One line saying what the problem is, shown in reports.
    bounds : PlantBounds, optional
        Raw plant bounds, taken as true.
    robot : RobotSpec, optional
        The arm model whose bounds lyapforce estimates over ``workspace``.
    workspace : Workspace, optional
        The box (and error radius) over which the robot's bounds are taken.
    environment : Environment
        The elastic plane.
    task : Task
        Set points.
    limits : GainLimits
        Admissible gain ranges.
    design : DesignSpec
        Design requirements.
    simulation : SimulationSpec
        Simulation settings.
    gains : Gains, optional
        Gains to use instead of tuned ones (:func:`lyapforce.gains.workflow.choose_gains`).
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
        _set(self, "name", _text("name", self.name))
        _set(self, "description", _text("description", self.description))
        if self.bounds is None and self.robot is None:
            raise SpecError(
                "problem",
                "needs either a [bounds] table (lambda_max, phi) or a [robot] table with a [workspace].",
            )
        if self.robot is not None and self.workspace is None and self.bounds is None:
            raise SpecError("workspace", "a [robot] problem needs a [workspace] box over which to bound B(x).")
        if self.six_dof:
            self._check_six_dof()
        else:
            self._refuse_six_dof_keys()
        self._check_branch()
        self.sensor.check_period(self.simulation.sample_period)
        check_delay_within_run(self.sensor.delay_samples, self.simulation.sample_period,
                               self.simulation.duration)
        mf = self.design.max_force
        if mf is not None and mf <= self.task.force:
            raise SpecError(
                "design.max_force",
                f"{mf:g} N is not above the desired force task.force = {self.task.force:g} N; "
                "the steady state (13) alone reaches f_d.",
            )
        c = self.controller
        if c.integral == IntegralVariant.IN_CONTACT and self.task.force > 0 and c.threshold(self.task.force) >= self.task.force:
            raise SpecError(
                "controller.contact_threshold",
                f"{c.threshold(self.task.force):g} N is not below the desired force task.force = {self.task.force:g} N: "
                "the in_contact integral runs only while the measured force exceeds it, so the force would not settle "
                "at f_d (the steady state (13) is not reached); give a threshold below f_d (default f_d/10).",
            )


    @property
    def six_dof(self) -> bool:
        """Whether the problem is a 6-joint arm in position and orientation (``[robot] dof = 6``)."""
        return self.robot is not None and self.robot.dof == 6

    def pose_box(self) -> PoseBox:
        """The pose box of a 6-DOF problem (:meth:`Workspace.pose_box`).

        Raises
        ------
        SpecError
            For a 3-DOF problem.
        """
        if not self.six_dof or self.workspace is None:
            raise SpecError("robot.dof", "a pose box belongs to a 6-DOF problem ([robot] dof = 6 with a [workspace]).")
        return self.workspace.pose_box()

    def _check_branch(self) -> None:
        """A built-in robot's ``workspace.branch`` is one of its own branches (or ``worst``).

        A URDF model's branches depend on its geometry: they are checked when it is built.
        """
        if self.robot is None or self.workspace is None or self.workspace.branch == WORST_BRANCH:
            return
        known = catalogue.entry(self.robot.name)
        own = known.branch_names(self.robot.dof) if known is not None else ()
        if own and self.workspace.branch not in own:
            raise SpecError(
                "workspace.branch",
                f"{known.title} with {({3: 'three', 6: 'six'}).get(self.robot.dof, self.robot.dof)} joints has no "
                "inverse-kinematics branch "
                f"{shown(self.workspace.branch)}; its branches are {', '.join(own)}, or {WORST_BRANCH} "
                "(every reachable branch, worst case).",
            )

    def _refuse_six_dof_keys(self) -> None:
        """A 3-DOF problem (or raw bounds) setting a 6-DOF key is refused, naming the key."""
        keys = [f"workspace.{k}" for k in (self.workspace.six_dof_keys if self.workspace is not None else ())]
        if self.task.orientation is not None:
            keys.append("task.orientation")
        if keys:
            dof = self.robot.dof if self.robot is not None else None
            raise SpecError(
                keys[0],
                "applies to a 6-joint arm in position and orientation only ([robot] dof = 6); this problem "
                + ("has no [robot]" if dof is None else f"has dof = {dof}")
                + f". Remove {', '.join(keys)}, or set dof = 6 for a built-in arm that offers it.",
            )

    def _check_six_dof(self) -> None:
        """A 6-DOF problem: its pose box and φ_d, and what is not analysed in 6-D yet (refused).

        The keys not set take their defaults here (R₀ = 0, orientation box {0}³, L = 0.1 m,
        φ_d = 0), so that the problem's document states every number the analysis uses.
        """
        from dataclasses import replace

        if self.bounds is not None:
            raise SpecError(
                "bounds",
                "a 6-DOF problem ([robot] dof = 6) takes its bounds of the 6×6 B from the pose box "
                "([workspace] with reference_orientation, orientation_box, length_scale); remove [bounds] "
                "(or the --lambda-max, --phi and --lambda-min flags, which give one).",
            )
        if self.robot is not None and self.robot.payload:
            raise SpecError("robot.payload", "a payload on the 6-joint model is not supported yet; give 0 "
                            "(or dof = 3 for the 3-joint model, which takes one).")
        ws = self.workspace
        assert ws is not None  # checked above: a [robot] problem without [bounds] has a [workspace]
        if ws.method != "sampled":
            raise SpecError(
                "workspace.method",
                f"{ws.method!r} bounds are not offered for a 6-DOF problem yet: the 6-DOF proof "
                "(`lyapforce bounds --dof 6 --proof`) does not close within a job's budget on a pose box "
                "the size of a task's; use method = \"sampled\" here (a sampled estimate of λ_m, λ_M, Φ "
                "of the 6×6 B over the pose box) and `lyapforce bounds --dof 6 --proof` for proven "
                "(possibly partial) bounds.",
            )
        ws = replace(
            ws,
            reference_orientation=ws.reference_orientation or (0.0, 0.0, 0.0),
            orientation_box=ws.orientation_box or ((0.0, 0.0), (0.0, 0.0), (0.0, 0.0)),
            length_scale=DEFAULT_LENGTH_SCALE if ws.length_scale is None else ws.length_scale,
        )
        _set(self, "workspace", ws)
        task = self.task if self.task.orientation is not None else replace(self.task, orientation=(0.0, 0.0, 0.0))
        _set(self, "task", task)
        box = ws.pose_box()
        phi_d = task.orientation
        assert phi_d is not None
        if not box.contains_orientation(phi_d):
            raise SpecError(
                "task.orientation",
                f"φ_d = ({', '.join(f'{v:g}' for v in phi_d)}) rad lies outside workspace.orientation_box "
                f"{[list(b) for b in ws.orientation_box]} rad (φ_d is relative to R₀); widen the box to hold "
                "φ_d, or change task.orientation.",
            )
        self._check_six_dof_digital()
        for key in ("max_force", "approach_speed"):
            if getattr(self.design, key, None) is not None:
                raise SpecError(
                    f"design.{key}",
                    "the approach-envelope requirement is analysed for the 3-coordinate model only and is "
                    "not offered for a 6-DOF problem yet; remove it.",
                )


    def _check_six_dof_digital(self) -> None:
        """A 6-DOF loop: what the 6-joint simulation models, and only that.

        The sampled-data analysis and the envelope of a 6-DOF problem are the 3-coordinate ones
        with the 6×6 bounds (for B aligned with n the loop splits into the same normal and
        tangential channels; :mod:`lyapforce.analysis.digital_loop`), and they model every
        sensor and variant. The 6-joint simulation (:mod:`lyapforce.simulation.arm6`) runs the
        same digital loop (ZOH at T, a digital or analog force filter, sensor delay, integral
        variant, set-point ramp, computation delay:
        :class:`lyapforce.simulation.digital.SampleController`), so those are accepted with T >
        0. Refused, rather than analysed with them and simulated without: sensor noise (not
        modelled at m = 6), and in continuous time (T = 0) a sensor chain, an integral variant
        or a ramp (the 6-joint continuous-time run has the printed integral and a stepped set
        point only).
        """
        s = self.sensor
        if s.noise_std:
            raise SpecError(
                "sensor.noise_std",
                "sensor noise is not modelled in the 6-joint simulation (what noise on the moment components "
                "of f would be is not defined for it); remove sensor.noise_std from the 6-DOF problem.",
            )
        if self.simulation.sample_period > 0:
            return
        c = self.controller
        asked = [k for k, v in (("sensor", s.cutoff_hz is not None or bool(s.delay_samples)),
                                ("controller.integral", c.integral != IntegralVariant.ALWAYS),
                                ("controller.approach_speed_limit", c.approach_speed_limit is not None)) if v]
        if asked:
            raise SpecError(
                asked[0],
                "a 6-DOF problem in continuous time (simulation.sample_period = 0) runs the law (16) as "
                "printed, the integral always running, with a stepped set point and no sampled sensor: the "
                "sensor chain, the integral variants and the ramp are modelled in the 6-joint digital loop; "
                f"give simulation.sample_period > 0 (e.g. 0.001) or remove {', '.join(asked)}.",
            )


# --------------------------------------------------------------------------- problem files
class Kind(enum.Enum):
    """The type a problem-file field must have (exact: a bool or a quoted number is refused)."""

    NUMBER = "a number"
    INTEGER = "a whole number without a decimal point, e.g. 2"
    TEXT = "text in quotes"
    VEC3 = "a list of three numbers [x, y, z]"
    NAMES = 'a list of names, e.g. ["j1", "j2"]'
    NUMBERS = "a list of numbers, e.g. [0.0, 1.57]"
    RANGE = "{min = ..., max = ...} or [min, max]"
    BOX3 = "a list of three [min, max] pairs, e.g. [[-0.1, 0.1], [-0.1, 0.1], [0.0, 0.0]]"


# Field types follow from each dataclass's own annotations, so a new field cannot be added
# without the loader and the schema knowing its type.
_KIND_OF_ANNOTATION = {
    "float": Kind.NUMBER,
    "float | None": Kind.NUMBER,
    "int": Kind.INTEGER,
    "str": Kind.TEXT,
    "str | None": Kind.TEXT,
    "SensorFilter": Kind.TEXT,  # a text field whose values are an enumeration's
    "IntegralVariant": Kind.TEXT,
    "Vec3": Kind.VEC3,
    "Vec3 | None": Kind.VEC3,
    "Box3 | None": Kind.BOX3,
    "tuple[str, ...]": Kind.NAMES,
    "tuple[float, ...]": Kind.NUMBERS,
    "Range": Kind.RANGE,
}

_TABLES: dict[str, type] = {
    "bounds": PlantBounds,
    "robot": RobotSpec,
    "workspace": Workspace,
    "environment": Environment,
    "task": Task,
    "limits": GainLimits,
    "design": DesignSpec,
    "simulation": SimulationSpec,
    "gains": Gains,
    "sensor": SensorSpec,
    "controller": ControllerSpec,
}
_TOP_TEXT = ("name", "description")

#: Largest problem file read, bytes (a real one is about 1 kB).
MAX_FILE_BYTES = 1_000_000
#: Deepest nesting of tables and lists in a problem file (a real one has 3).
MAX_DEPTH = 8
#: Most dot-separated parts of one key a problem file may have (a real one has at most 3:
#: ``limits.kp.min``). Checked on the text before parsing: ``tomllib`` takes time and memory
#: quadratic in the parts of a dotted key (a 600 kB key of 300,000 parts ran for minutes).
MAX_KEY_PARTS = 32

# The pre-scan of :func:`_check_key_parts`: comments and strings (basic, literal,
# multi-line; whose dots are no keys'), matched in one pass (the alternatives start with
# different characters and their repeats are disjoint: linear time), then every run of
# dotted key parts outside them (a run starts only where no part character precedes it).
_SCAN_MASK = re.compile(
    r'#[^\n]*'
    r'|"""(?:[^"\\]|\\.|"(?!""))*(?:"""\"{0,2}|\Z)'
    r"|'''(?:[^']|'(?!''))*(?:''''{0,2}|\Z)"
    r'|"(?:[^"\\\n]|\\.)*"?'
    r"|'[^'\n]*'?",
    re.DOTALL,
)
_SCAN_KEY_RUN = re.compile(r"(?<![A-Za-z0-9_-])(?:[A-Za-z0-9_-]+[ \t]*\.[ \t]*)+[A-Za-z0-9_-]")


@dataclass(frozen=True)
class FieldInfo:
    """One key of a problem-file table.

    Parameters
    ----------
    table : str
        The table (``"gains"``).
    name : str
        The key (``"kp"``).
    kind : Kind
        The type the value must have.
    required : bool
        Whether the key must be present when the table is.
    default : object
        The value used when the key is absent (None: not set).
    doc : str
        Description, from the dataclass's docstring.
    range : NumberRange, optional
        The values a numeric key admits (its field's metadata), None for other keys.
    """

    table: str
    name: str
    kind: Kind
    required: bool
    default: Any
    doc: str
    range: NumberRange | None = None


def _param_docs(cls: type) -> dict[str, str]:
    # numpydoc "name : type" / "a, b : type" lines and the indented text under them.
    doc = inspect.getdoc(cls) or ""
    out: dict[str, str] = {}
    names: list[str] = []
    in_params = False
    for line in doc.splitlines():
        if line.strip() == "Parameters":
            in_params = True
            continue
        if not in_params or set(line.strip()) == {"-"}:
            continue
        head = re.match(r"^(\w+(?:, \w+)*) : (.*)$", line)
        if head:
            names = [n.strip() for n in head.group(1).split(",")]
            for n in names:
                out[n] = ""
        elif line.startswith("    ") and names:
            for n in names:
                out[n] = (out[n] + " " + line.strip()).strip()
        elif line.strip() and not line.startswith(" "):
            in_params = False
    return out


def _default_of(f: Any) -> Any:
    if f.default is not MISSING:
        return f.default
    if f.default_factory is not MISSING:
        return f.default_factory()
    return MISSING


def problem_fields() -> dict[str, tuple[FieldInfo, ...]]:
    """Every table of a problem file and its keys, derived from the spec dataclasses.

    Returns
    -------
    dict of str to tuple of FieldInfo
        Table name to its keys; ``""`` holds the top-level keys ``name`` and ``description``.
    """
    tables: dict[str, tuple[FieldInfo, ...]] = {
        "": tuple(FieldInfo("", k, Kind.TEXT, False, None, "") for k in _TOP_TEXT)
    }
    for table, cls in _TABLES.items():
        docs = _param_docs(cls)
        infos = []
        for f in fields(cls):
            kind = _KIND_OF_ANNOTATION.get(str(f.type))
            if kind is None:  # pragma: no cover - guards future edits of the dataclasses
                raise TypeError(f"{cls.__name__}.{f.name}: no problem-file type for {f.type!r}")
            default = _default_of(f)
            infos.append(
                FieldInfo(table, f.name, kind, default is MISSING, None if default is MISSING else default,
                          docs.get(f.name, ""), f.metadata.get(RANGE))
            )
        tables[table] = tuple(infos)
    return tables


def _check_key_parts(text: str, where: str) -> None:
    """Refuse a key of more than :data:`MAX_KEY_PARTS` dotted parts, before ``tomllib`` parses.

    One linear pass: comments are dropped and every string (basic, literal, multi-line) is
    replaced by one bare character, keeping its line breaks, so that a dot inside them is not
    counted and a quoted key part counts as one part; then each run of dotted parts is found
    once (linear time) and its dots counted. A run in a value position (a
    number has at most one dot) is no valid TOML either.

    Raises
    ------
    SpecError
        ``problem``, with the line of the long key.
    """
    def mask(m: re.Match[str]) -> str:
        g = m.group()
        return "" if g[0] == "#" else "S" + "\n" * g.count("\n")

    masked = _SCAN_MASK.sub(mask, text)
    hit = next((r for r in _SCAN_KEY_RUN.finditer(masked) if r.group().count(".") >= MAX_KEY_PARTS), None)
    if hit is not None:
        line = masked.count("\n", 0, hit.start()) + 1
        raise SpecError("problem", f"{where} line {line}: a dotted key of more than {MAX_KEY_PARTS} parts; a "
                                   "problem file's keys have at most 3 (limits.kp.min): write the key "
                                   "as its table and name.")


def _depth(data: Any) -> int:
    # Iterative, so that a pathological document cannot exhaust the stack here.
    deepest, stack = 0, [(data, 0)]
    while stack:
        value, d = stack.pop()
        deepest = max(deepest, d)
        if deepest > MAX_DEPTH:
            return deepest
        if isinstance(value, Mapping):
            stack.extend((v, d + 1) for v in value.values())
        elif isinstance(value, list):
            stack.extend((v, d + 1) for v in value)
    return deepest


def _check_kind(where: str, kind: Kind, value: Any) -> Any:
    """``value`` if it has exactly the type ``kind`` (numbers also range-checked), else SpecError."""
    if kind is Kind.NUMBER:
        return _finite(where, value)
    if kind is Kind.INTEGER:
        if isinstance(value, bool) or not isinstance(value, int):
            raise SpecError(where, f"expected {Kind.INTEGER.value}, got {got(value)}.")
        _finite(where, value)
        return value
    if kind is Kind.TEXT:
        return _text(where, value)
    if kind is Kind.VEC3:
        return list(_vec3(where, value, check=_any_finite if where == "environment.normal" else _finite))
    if kind is Kind.NAMES:
        return list(_names(where, value))
    if kind is Kind.NUMBERS:
        return list(_numbers(where, value))
    if kind is Kind.BOX3:
        return [list(b) for b in _box3(where, value)]
    raise AssertionError(kind)  # pragma: no cover


def _build(table: str, data: Any, infos: tuple[FieldInfo, ...]) -> Any:
    cls = _TABLES[table]
    if not isinstance(data, Mapping):
        raise SpecError(table, f"expected a table [{table}], got {got(data)}.")
    by_name = {i.name: i for i in infos}
    unknown = sorted(set(data) - set(by_name))
    if unknown:
        key = unknown[0] if len(unknown[0]) <= SHOWN_MAX else unknown[0][: SHOWN_MAX - 1] + "…"
        raise SpecError(
            f"{table}.{key}",
            f"unknown key in [{table}]; allowed keys are: {', '.join(sorted(by_name))}.",
        )
    missing = [i.name for i in infos if i.required and i.name not in data]
    if missing:
        keys = ", ".join(missing)
        raise SpecError(
            f"{table}.{missing[0]}",
            f"missing key{'s' if len(missing) > 1 else ''} {keys} in [{table}]; "
            f"a [{table}] table needs {', '.join(i.name for i in infos if i.required)}.",
        )
    kwargs = {k: _check_kind(f"{table}.{k}", by_name[k].kind, v) for k, v in data.items()}
    return cls(**kwargs)


def _build_limits(data: Any) -> GainLimits:
    if not isinstance(data, Mapping):
        raise SpecError("limits", f"expected a table [limits], got {got(data)}.")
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
            lo = _finite(f"{fname}.min", value["min"]) if "min" in value else d.lo
            hi = _finite(f"{fname}.max", value["max"]) if "max" in value else d.hi
            out[key] = Range(lo, hi, fname)
        elif isinstance(value, list) and len(value) == 2:
            out[key] = Range(_finite(f"{fname}.min", value[0]), _finite(f"{fname}.max", value[1]), fname)
        else:
            raise SpecError(fname, f"expected {Kind.RANGE.value}, got {got(value)}.")
    return GainLimits(**out)


def problem_from_dict(data: Mapping[str, Any]) -> Problem:
    """Build a :class:`Problem` from a parsed TOML document, strictly.

    Every value must have exactly its field's type (:class:`Kind`): a bool is not a
    number, a quoted number is text, a list has its stated length and element type.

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
        For an unknown or missing key (named with its table), a value of the wrong type,
        nesting deeper than :data:`MAX_DEPTH`, or an invalid value, naming the field.
    """
    if not isinstance(data, Mapping):
        raise SpecError("problem", "expected a TOML document (a table at top level).")
    if _depth(data) > MAX_DEPTH:
        raise SpecError("problem", f"tables or lists are nested deeper than {MAX_DEPTH} levels; "
                                   "a problem file has only the tables [bounds], [robot], ....")
    fields_ = problem_fields()
    allowed = {*_TOP_TEXT, *_TABLES}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise SpecError(unknown[0], f"unknown top-level key; allowed: {', '.join(sorted(allowed))}.")
    kwargs: dict[str, Any] = {}
    for key in _TOP_TEXT:
        if key in data:
            kwargs[key] = _text(key, data[key])
    if isinstance(data.get("bounds"), Mapping) and "method" in data["bounds"]:
        raise SpecError(
            "bounds.method",
            "the bounds method belongs to [workspace] (write method = \"proven\" or \"sampled\" "
            "there): [bounds] holds raw numbers taken as true, which are neither sampled nor proven.",
        )
    for key in _TABLES:
        if key in data:
            kwargs[key] = _build_limits(data[key]) if key == "limits" else _build(key, data[key], fields_[key])
    return Problem(**kwargs)


def load_problem(path: str | Path) -> Problem:
    """Read a TOML problem file, strictly (see :func:`problem_from_dict`).

    Parameters
    ----------
    path : str or Path
        The file: UTF-8 TOML of at most :data:`MAX_FILE_BYTES` bytes (a leading byte-order
        mark is accepted). It is parsed with :mod:`tomllib`; nothing in it is executed.

    Returns
    -------
    Problem

    Raises
    ------
    SpecError
        If the file is missing, a folder, a device or pipe, unreadable, too large, not UTF-8,
        not valid TOML, or holds an invalid problem (a ``robot.urdf`` that is not a regular
        file included). The message names the field and the file.
    """
    p = Path(path)
    where = f"{str(p)!r}"
    why = not_a_file(p)
    if why is not None:  # a folder, a device (/dev/zero) or a pipe is not "not found"
        raise _file_error(p, f"file {where} {why}; give the path of a TOML problem file.")
    try:
        with p.open("rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise _file_error(p, f"cannot read {where}: {exc.strerror or exc}.") from None
    if len(raw) > MAX_FILE_BYTES:
        raise _file_error(p, f"{where} is larger than {MAX_FILE_BYTES} bytes; "
                                "a problem file is a short TOML text (about 1 kB).")
    try:
        # utf-8-sig: a leading byte-order mark (some Windows editors write one) is dropped
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise _file_error(p, f"{where} is not UTF-8 text (byte {exc.start} on line {line}); "
                                "save it as UTF-8.") from None
    _check_key_parts(text, where)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise _file_error(p, f"{where} is not valid TOML: {exc}.") from None
    except RecursionError:
        raise _file_error(p, f"{where} nests tables or lists too deeply (more than {MAX_DEPTH} "
                                "levels); a problem file has only the tables [bounds], [robot], ....") from None
    data.setdefault("name", p.stem)
    try:
        problem = problem_from_dict(data)
        urdf = problem.robot.urdf if problem.robot is not None else None
        why = None if urdf is None else not_a_file(urdf)
        if why is not None:  # what loading the robot would refuse, said now
            raise SpecError("robot.urdf", f"URDF file {urdf!r} {why}; give the path of a URDF file.")
        return problem
    except SpecError as exc:
        err = SpecError(exc.field, f"{exc.message} (in {where})")
        err.path = str(p)  # the value came from this file (not from a flag)
        raise err from None


def _file_error(path: Path, message: str) -> SpecError:
    """An error about the problem file itself (field ``problem``), with the file's path in
    ``path`` as an error in one of its fields has it."""
    err = SpecError("problem", message)
    err.path = str(path)  # type: ignore[attr-defined]
    return err


def problem_json_schema() -> dict[str, Any]:
    """A JSON Schema (draft 2020-12) of the problem file, from the same spec as the loader.

    Editors use it to check and complete problem files (TOML maps onto JSON one to one);
    ``lyapforce/data/problem.schema.json`` ships it.

    Returns
    -------
    dict
        The schema.
    """
    number = {"type": "number", "minimum": -MAGNITUDE_MAX, "maximum": MAGNITUDE_MAX}

    def ranged(entry: dict[str, Any], rng: NumberRange | None) -> dict[str, Any]:
        # the field's own range (the one its validator checks) in place of the magnitude limits
        if rng is not None:
            if rng.minimum is not None:
                entry.pop("minimum", None)
            entry.update(rng.schema())
        return entry

    def of_kind(kind: Kind, rng: NumberRange | None = None) -> dict[str, Any]:
        if kind is Kind.NUMBER:
            return ranged(dict(number), rng)
        if kind is Kind.INTEGER:
            entry = ranged({"type": "integer", "minimum": -MAGNITUDE_MAX, "maximum": MAGNITUDE_MAX}, rng)
            return {k: int(v) if isinstance(v, float) else v for k, v in entry.items()}
        if kind is Kind.TEXT:
            return {"type": "string"}
        if kind is Kind.VEC3:
            return {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}
        if kind is Kind.NAMES:
            return {"type": "array", "items": {"type": "string", "minLength": 1}}
        if kind is Kind.NUMBERS:
            return {"type": "array", "items": dict(number)}
        if kind is Kind.BOX3:
            pair = {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}
            return {"type": "array", "items": pair, "minItems": 3, "maxItems": 3}
        lo, hi = ranged(dict(number), field_range(Range, "lo")), ranged(dict(number), field_range(Range, "hi"))
        return {
            "oneOf": [
                {"type": "object", "additionalProperties": False,
                 "properties": {"min": lo, "max": hi}},
                {"type": "array", "prefixItems": [lo, hi], "items": False, "minItems": 2, "maxItems": 2},
            ]
        }

    tables = problem_fields()
    props: dict[str, Any] = {
        "name": {"type": "string", "description": "Name of the problem (default: the file's name)."},
        "description": {"type": "string", "description": "Free text shown in reports."},
    }
    for table, infos in tables.items():
        if not table:
            continue
        tprops: dict[str, Any] = {}
        for i in infos:
            entry = of_kind(i.kind, i.range)
            if i.doc:
                entry["description"] = i.doc
            choices = {("workspace", "method"): BOUNDS_METHODS,
                       ("sensor", "filter"): SENSOR_FILTERS,
                       ("controller", "integral"): INTEGRAL_VARIANTS,
                       ("controller", "computation_delay"): COMPUTATION_DELAYS,
                       ("robot", "dof"): sorted({d for e in catalogue.BUILTIN_ROBOTS for d in e.dofs}
                                                | set(catalogue.URDF_DOFS))}.get((table, i.name))
            if choices is not None:  # the values the loader admits, and no others
                entry["enum"] = list(choices)
                entry.pop("minimum", None)
                entry.pop("maximum", None)
            default = i.default
            if isinstance(default, Range):
                default = {"min": default.lo, "max": default.hi}
            elif isinstance(default, tuple):
                default = list(default)
            if default is not None and not i.required:
                entry["default"] = default
            tprops[i.name] = entry
        schema: dict[str, Any] = {
            "type": "object",
            "additionalProperties": False,
            "properties": tprops,
            "description": (inspect.getdoc(_TABLES[table]) or "").splitlines()[0],
        }
        required = [i.name for i in infos if i.required]
        if required:
            schema["required"] = required
        props[table] = schema
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://lyapforce.invalid/problem.schema.json",
        "title": "lyapforce problem file",
        "description": "A design problem for lyapforce (TOML). Generated from lyapforce.spec; "
                       "do not edit by hand (run lyapforce.spec.problem_json_schema()).",
        "type": "object",
        "additionalProperties": False,
        "properties": props,
        "anyOf": [{"required": ["bounds"]}, {"required": ["robot", "workspace"]}],
    }


def problem_schema_path() -> Path:
    """Path of the shipped JSON Schema, ``lyapforce/data/problem.schema.json``."""
    return Path(str(resources.files("lyapforce").joinpath("data/problem.schema.json")))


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
        Dataclasses become dicts (fields marked :data:`OMIT_NONE` left out while None); tuples and arrays become lists,
        numpy scalars become Python scalars, non-finite floats become ``None``.
    """
    return _jsonable(_asdict(obj))


def _asdict(value: Any) -> Any:
    """:func:`dataclasses.asdict` leaving out the fields marked :data:`OMIT_NONE` while None.

    So a 3-DOF problem's document (and report.json and the cache keys built from it) holds
    exactly the keys it held before the 6-DOF keys existed."""
    if hasattr(value, "__dataclass_fields__") and not isinstance(value, type):
        return {f.name: _asdict(getattr(value, f.name)) for f in fields(value)
                if not (f.metadata.get(OMIT_NONE) and getattr(value, f.name) is None)}
    if isinstance(value, Mapping):
        return {k: _asdict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_asdict(v) for v in value]
    return value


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
    if isinstance(value, enum.Enum):
        return value.value
    return value
