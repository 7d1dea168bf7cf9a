r"""Arm models for the operational-space quantities of section 2: B, C, g, eqs. (3a)-(3d).

The paper works with a non-redundant manipulator whose operational coordinates are the
position ``x`` (3,) of a point of the end effector, so that the joint-space model

.. math:: B_Q(q)\ddot q + C_Q(q,\dot q)\dot q + g_Q(q) = \tau

maps to the operational-space model ``B(x) ẍ + C(x, ẋ) ẋ + g(x) = u`` (2) by

.. math::

    B = J^{-T} B_Q J^{-1}                                  \quad (3a) \\
    C\dot x = J^{-T} C_Q \dot q - B \dot J \dot q             \quad (3b) \\
    g = J^{-T} g_Q                                          \quad (3c) \\
    u = J^{-T} \tau                                         \quad (3d)

where ``J`` is the translational Jacobian of the operational point (3×3, world-aligned).
Taking ``C_Q`` in Christoffel form makes ``Ḃ_Q − 2C_Q`` skew (4), and then, with
``C = J^{-T} C_Q J^{-1} − B J̇ J^{-1}``, ``Ḃ − 2C`` is skew too (5).

Inverse-kinematics branches
---------------------------
A 3-joint arm whose first joint (the waist) turns about an axis ``a₁`` that is not
horizontal and whose joints 2 and 3 (shoulder, elbow) turn about parallel axes ``a₂ ∥ a₃``
perpendicular to it (UR5, Puma 560, the Panda reduced model) has up to four position-IK
solutions, named ``<shoulder>_<elbow>``. With ``a₁`` oriented upwards (``a₁·z > 0``), ``p``
the operational point, ``r`` the component of ``p − c₁`` perpendicular to the waist axis
(``c₁`` a point on it) and ``o = ((p − c₁)·a₂) a₂`` the lateral offset from the waist axis
to the *arm plane* (the plane through ``p`` normal to ``a₂``, in which ``p`` moves under
joints 2–3):

* shoulder **left** when ``a₁ · (r × o) > 0``, **right** when ``< 0``: seen from above,
  looking from the waist axis towards the point, the arm plane lies to the left (right);
* elbow **up** when the elbow axis lies above the line from the shoulder axis to ``p`` in
  the arm plane: with ``s``, ``e`` the points where the joint-2 and joint-3 axes cross
  that plane and ``d = p − s``, ``(e − s) · (a₁ − (a₁·d̂) d̂) > 0``; **down** when ``< 0``.

Both tests use only the base frame, the joint axes and positions given by the forward
kinematics, so a built-in and the same arm from its URDF name the same pose alike
(:meth:`Robot.branch_of`). An arm without lateral offset (``o = 0``: the Panda reduced
model) has no left and right; its shoulder is **front** when ``a₁ · (r × a₂) > 0`` and
**back** otherwise, with ``a₂`` the joint-2 axis *as the model orients it* (a convention
of the model, the same for its URDF): names ``front_up`` ... ``back_down``.

Any other Pinocchio model (a SCARA, a planar elbow on a slide, ...) is named by a
*joint-sign pattern*. The model is probed at a few regular configurations spread over its
joint ranges: at each probe's point ``x`` every IK solution the seeds find is collected
(solutions within the joint limits, distinct to 1e-6). A joint *distinguishes* the
solutions when, at every probe with two solutions or more, its value (revolute angles
wrapped to [−π, π]) is positive on some and negative on others. A configuration ``q``
lies on the branch named by the signs of the distinguishing joints, in joint order, e.g.
``q2+`` or ``q2+_q3-`` (``q2`` is the model's second joint); a value within 1e-9 of zero
is on no branch. The branch names are every such pattern; ``"worst"`` bounds every one the
IK reaches at the box centre. A model whose solutions no joint's sign separates at every
probe (or with one solution), and the point model, have the one branch ``single``; there,
``"worst"`` bounds the solution the IK finds. These names are the model's own: they are
reported (bounds, ``--json``) and used inside the bound search, but ``--branch`` accepts
only the names above.
Which branches reach a given box within the joint limits depends on the arm and the box;
:func:`lyapforce.plant.bounds.compute_bounds` bounds every one that does (``"worst"``).

Models
------
* :class:`PinocchioRobot` — any 3-DOF positioning arm in Pinocchio: a URDF with the
  joints beyond three locked (:func:`load_urdf`), or one of the built-ins
  :func:`ur5`, :func:`panda`, :func:`puma560`.
* :class:`PointRobot` — an analytic Cartesian mechanism with closed-form ``B(x)`` whose
  bounds over a box are known exactly (the ground truth of the numeric bound search).

The derivative ``∂B/∂x_i`` (:meth:`Robot.dB_dx`) is exact: it is assembled from
Pinocchio's Christoffel Coriolis matrix (``∂B_Q/∂q_k = C_Q(q, e_k) + C_Q(q, e_k)^T``) and
its Jacobian time variation (``∂J/∂q_k = J̇(q, e_k)``), both linear in the velocity, by

.. math::

    \frac{\partial B}{\partial x_i} = J^{-T}\frac{\partial B_Q}{\partial x_i}J^{-1}
      - J^{-T}\Big(\frac{\partial J}{\partial x_i}\Big)^T B
      - B\,\frac{\partial J}{\partial x_i}J^{-1},
    \qquad \frac{\partial(\cdot)}{\partial x_i} = \sum_k \frac{\partial(\cdot)}{\partial q_k}(J^{-1})_{ki}.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import os
import sys
import tempfile
import warnings
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lyapforce import tolerances as tol
from lyapforce.catalogue import BUILTIN_ROBOTS
from lyapforce.catalogue import entry as builtin_entry
from lyapforce.errors import RobotModelError, SpecError
from lyapforce.runtime.io import not_a_file
from lyapforce.spec import (
    ARM_BRANCHES,
    BRANCH_NAMES,
    NO_OFFSET_BRANCHES,
    SINGLE_BRANCH,
    WORST_BRANCH,
    RobotSpec,
    Workspace,
    validate_branch,
)

__all__ = [
    "crba_stack",
    "model_fingerprint",
    "damped_newton",
    "OperationalState",
    "Robot",
    "PinocchioRobot",
    "PointRobot",
    "BRANCHES",
    "ARM_BRANCHES",
    "NO_OFFSET_BRANCHES",
    "SINGLE_BRANCH",
    "WORST_BRANCH",
    "GRAVITY",
    "SUGGESTED_WORKSPACES",
    "UR5_LOCK",
    "PANDA_LOCK",
    "load_robot",
    "load_urdf",
    "ur5",
    "panda",
    "puma560",
    "point",
    "example_robot_data_dir",
    "inertia_problem",
    "check_urdf_model",
    "check_pinocchio_model",
    "MODEL_CHECK_SAMPLES",
]

#: Every branch name a workspace (``--branch``) accepts: ``"worst"`` and the named branches
#: of the module docstring. :attr:`Robot.branch_names` lists those a given model has.
BRANCHES = BRANCH_NAMES

#: Standard gravity, m/s², along −z of the base frame for every model.
GRAVITY = 9.81

#: A box (lower, upper corners, m) known to be reachable on an elbow-up branch and away
#: from singularities, for built-ins whose base frame makes the default problem's box a
#: poor fit. The Puma 560's base frame is DH frame 0 at its shoulder, and with its joint
#: limits it cannot reach the default box's near corner (0.3, -0.1, 0.1) elbow up.
SUGGESTED_WORKSPACES: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    e.name: e.suggested_box for e in BUILTIN_ROBOTS if e.suggested_box is not None
}

_IK_MAX_ITER = 60
_IK_MAX_STEP = 0.5  # rad (or m) per Newton step


def velocity_linear_derivatives(arm: Any, q: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``∂J/∂q_k = J̇(q, e_k)`` and ``∂B_Q/∂q_k = C_Q(q, e_k) + C_Q(q, e_k)^T``, stacked (n, ·, ·).

    Exact: both are linear in the joint velocity (Christoffel form, ``Ḃ_Q = C_Q + C_Q^T``).
    Shared by the 3-coordinate arms and :class:`lyapforce.plant.operational.Arm6`.

    Parameters
    ----------
    arm : Robot or Arm6
        Gives ``jacobian_dot`` and ``coriolis_matrix``.
    q : (n,) ndarray
        Joint positions.
    n : int
        Number of joints.

    Returns
    -------
    (ndarray, ndarray)
        ``dJ[k]`` and ``dM[k]``.
    """
    eye = np.eye(n)
    dJ = np.empty((n, n, n))  # J is n x n (m = n)
    dM = np.empty((n, n, n))
    for k in range(n):
        dJ[k] = arm.jacobian_dot(q, eye[k])
        c = arm.coriolis_matrix(q, eye[k])
        dM[k] = c + c.T
    return dJ, dM


def wrap_into_limits(q: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                     revolute: Sequence[bool]) -> np.ndarray | None:
    """``q`` with each revolute angle shifted by a multiple of 2π into its limits (to
    ``JOINT_LIMIT_ATOL``); None when a joint cannot be brought inside.

    Parameters
    ----------
    q : (n,) ndarray
        Joint positions.
    lower, upper : (n,) ndarray
        Joint limits.
    revolute : sequence of bool
        Which joints are revolute.

    Returns
    -------
    ndarray or None
    """
    out = np.array(q, dtype=float)
    slack = tol.JOINT_LIMIT_ATOL
    for i, rev in enumerate(revolute):
        if rev:
            a = math.remainder(out[i], 2 * math.pi)  # in [-π, π]
            for cand in (a, a + 2 * math.pi, a - 2 * math.pi):
                if lower[i] - slack <= cand <= upper[i] + slack:
                    a = cand
                    break
            out[i] = a
        if not (lower[i] - slack <= out[i] <= upper[i] + slack):
            return None
    return out


def solutions_by_branch(arm: Any, solve: Callable[[np.ndarray], np.ndarray | None]) -> dict[str, np.ndarray]:
    """One IK solution per branch of ``arm``: ``solve`` (a Newton iteration to the target) from
    each of its seeds, wrapped into the joint limits and classified by ``arm.branch_of``; a
    solution on a branch boundary (``branch_of`` None) is left out. Shared by the 3-coordinate
    arms and :class:`lyapforce.plant.operational.Arm6`.

    Parameters
    ----------
    arm : Robot or Arm6
        Gives ``branch_seeds``, ``_wrap``, ``branch_of`` and ``branch_names``.
    solve : callable
        ``seed -> q`` or None (no convergence).

    Returns
    -------
    dict of str to ndarray
        ``{branch: q}`` in the order of ``arm.branch_names``.
    """
    out: dict[str, np.ndarray] = {}
    for s in arm.branch_seeds(None):
        q = solve(s)
        q = None if q is None else arm._wrap(q)
        if q is None:
            continue
        name = arm.branch_of(q)
        if name is not None and name not in out:
            out[name] = q
            if len(out) == len(arm.branch_names):
                break
    return {b: out[b] for b in arm.branch_names if b in out}


def damped_newton(
    residual: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    q0: np.ndarray,
    *,
    max_iter: int = _IK_MAX_ITER,
    max_step: float = _IK_MAX_STEP,
) -> np.ndarray | None:
    """Damped Newton with backtracking on a kinematic residual, the one IK iteration of the plant.

    Each step solves ``J dq = e`` in the least-squares sense, is capped at ``max_step`` and
    halved until ``|e|`` decreases (at most 12 halvings).

    Parameters
    ----------
    residual : callable
        ``residual(q) -> (e, J)``: the task-space error (target minus reached) and the Jacobian
        of the reached task coordinates at ``q`` (so that ``J dq = e`` reduces ``e``).
    q0 : ndarray
        Start configuration.
    max_iter : int
        Newton iterations.
    max_step : float
        Largest step norm, rad (or m).

    Returns
    -------
    ndarray or None
        ``q`` with ``|e(q)| <= IK_POSITION_ATOL``, or None when the iteration does not converge.
    """
    q = np.array(q0, dtype=float)
    err, J = residual(q)
    nerr = float(np.linalg.norm(err))
    for _ in range(max_iter):
        if nerr <= tol.IK_POSITION_ATOL:
            return q
        dq = np.linalg.lstsq(J, err, rcond=1e-8)[0]
        n = float(np.linalg.norm(dq))
        if n > max_step:
            dq *= max_step / n
        step = 1.0
        for _ls in range(12):  # backtracking: accept the first step that lowers |e|
            qn = q + step * dq
            en, Jn = residual(qn)
            nn = float(np.linalg.norm(en))
            if nn < nerr:
                break
            step *= 0.5
        else:
            return None
        q, err, nerr, J = qn, en, nn, Jn
    return q if nerr <= tol.IK_POSITION_ATOL else None
# Structure test of the branch naming: axes parallel / perpendicular to within this (|sin|
# or |cos| of the angle), a lateral shoulder offset counted when larger than this, m.
_AXIS_ATOL = 1e-6
_OFFSET_ATOL = 1e-6
# A point closer than this (m²) to a branch boundary (shoulder or elbow test = 0) is on
# no branch: the arm is at the shoulder or elbow singularity there.
_BRANCH_ATOL = 1e-9


def _lazy(make):  # noqa: ANN001, ANN202 - a thunk returning a list
    yield from make()


# --------------------------------------------------------------------------- state
@dataclass(frozen=True, eq=False)
class OperationalState:
    """Operational-space quantities at one configuration, eqs. (3a)-(3c).

    Attributes
    ----------
    B : (3, 3) ndarray
        Operational-space inertia ``J^{-T} B_Q J^{-1}`` (3a), kg.
    C : (3, 3) ndarray
        Coriolis/centrifugal matrix with ``C ẋ = J^{-T} C_Q q̇ − B J̇ q̇`` (3b), kg/s. Zero when
        no joint velocity was given.
    g : (3,) ndarray
        Gravity force ``J^{-T} g_Q`` (3c), N.
    J : (3, 3) ndarray
        Translational Jacobian of the operational point, m/rad.
    sigma_min : float
        Smallest singular value of ``J``, m/rad; small means near a singularity.
    """

    B: np.ndarray
    C: np.ndarray
    g: np.ndarray
    J: np.ndarray
    sigma_min: float


def _vec(name: str, value: Sequence[float] | np.ndarray, n: int = 3) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n,):
        raise RobotModelError(f"{name}: expected an array of shape ({n},), got shape {arr.shape}.")
    if not np.all(np.isfinite(arr)):
        raise RobotModelError(f"{name}: must be finite, got {arr.tolist()}.")
    return arr


# --------------------------------------------------------------------------- base class
class Robot(ABC):
    """A non-redundant 3-DOF positioning arm (joint space ↔ operational space).

    Subclasses provide the joint-space primitives (forward kinematics, Jacobian and its
    derivatives, ``B_Q``, ``C_Q``, ``g_Q``); this class builds the operational-space
    model (3a)-(3d), its exact derivative ``∂B/∂x`` and a branch-aware inverse kinematics.

    Attributes
    ----------
    name : str
        Model name (a built-in's, :data:`lyapforce.catalogue.BUILTIN_ROBOTS`, or the URDF stem).
    frame : str
        Name of the operational frame whose origin is ``x``.
    joint_names : tuple of str
        The three active joints.
    q_lower, q_upper : (3,) ndarray
        Joint limits, rad or m (±inf where the model has none).
    nq : int
        Always 3.
    """

    nq: int = 3

    def __init__(
        self,
        name: str,
        frame: str,
        joint_names: Sequence[str],
        q_lower: np.ndarray,
        q_upper: np.ndarray,
        revolute: Sequence[bool],
        reference_q: np.ndarray,
    ) -> None:
        self.name = str(name)
        self.frame = str(frame)
        self.joint_names = tuple(str(j) for j in joint_names)
        self.q_lower = np.asarray(q_lower, dtype=float).copy()
        self.q_upper = np.asarray(q_upper, dtype=float).copy()
        self._revolute = np.asarray(revolute, dtype=bool)
        self.reference_q = np.asarray(reference_q, dtype=float).copy()
        self._seeds: dict[str, list[np.ndarray]] = {}
        self._grid: np.ndarray | None = None
        self._branch_kind: str | None = None
        self._sign_joints: tuple[int, ...] = ()

    #: Whether an unstructured model is probed for joint-sign branches (not the point model).
    _sign_branches = True

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, frame={self.frame!r}, joints={self.joint_names})"

    # ------------------------------------------------------------------ primitives
    @abstractmethod
    def fk(self, q: np.ndarray) -> np.ndarray:
        """Position of the operational point in the base frame, m."""

    @abstractmethod
    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Translational Jacobian ``∂x/∂q`` (3, 3), world-aligned (LOCAL_WORLD_ALIGNED)."""

    @abstractmethod
    def jacobian_dot(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Time derivative ``J̇(q, q̇)`` (3, 3) of :meth:`jacobian` along the motion."""

    @abstractmethod
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia ``B_Q(q)`` (3, 3), symmetric."""

    def mass_matrices(self, q: np.ndarray) -> np.ndarray:
        """:meth:`mass_matrix` at each row of ``q`` (N, 3): an (N, 3, 3) stack."""
        return np.stack([self.mass_matrix(qi) for qi in np.asarray(q, dtype=float)])

    @abstractmethod
    def coriolis_matrix(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Joint-space Coriolis matrix ``C_Q(q, q̇)`` in Christoffel form (``Ḃ_Q − 2C_Q`` skew, (4))."""

    @abstractmethod
    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Joint-space gravity torque ``g_Q(q)`` (3,), N·m or N."""

    @abstractmethod
    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Joint accelerations ``q̈ = B_Q^{-1}(τ − C_Q q̇ − g_Q)``."""

    @abstractmethod
    def with_payload(self, mass_kg: float) -> Robot:
        """A copy carrying an extra point mass ``mass_kg`` at the operational point."""

    def fingerprint(self) -> str | None:
        """SHA-256 of everything that defines this model's kinematics and inertia, or None.

        Two models with the same fingerprint give the same B(x), IK and joint limits; the
        disk cache of bounds (:mod:`lyapforce.runtime.cache`) keys on it. None: not cached.
        """
        return None

    def _branch_geometry(self, q: np.ndarray) -> tuple[np.ndarray, ...] | None:
        """``(a1, a2, a3, c1, s, e, p)`` at ``q`` for the branch tests (None: no such joints).

        The three joint axes (unit, base frame), a point on the waist axis, points on the
        shoulder and elbow axes, and the operational point (module docstring), m.
        """
        return None

    @property
    def branch_names(self) -> tuple[str, ...]:
        """The IK branches this model has (module docstring), in a fixed order."""
        if self._branch_kind is None:
            self._branch_kind = self._classify_structure()
        if self._branch_kind == "signs":
            return tuple(
                "_".join(f"q{i + 1}{s}" for i, s in zip(self._sign_joints, pattern, strict=True))
                for pattern in itertools.product("+-", repeat=len(self._sign_joints))
            )
        return {
            "arm": ARM_BRANCHES,
            "no_offset": NO_OFFSET_BRANCHES,
        }.get(self._branch_kind, (SINGLE_BRANCH,))

    def _classify_structure(self) -> str:
        """``"arm"``, ``"no_offset"``, ``"signs"`` or ``"single"`` (module docstring)."""
        kind = self._shoulder_elbow_kind()
        if kind is not None:
            return kind
        if not self._sign_branches:
            return "single"
        self._sign_joints = self._distinguishing_joints()
        return "signs" if self._sign_joints else "single"

    def _shoulder_elbow_kind(self) -> str | None:
        """``"arm"`` or ``"no_offset"`` for a waist and two parallel joints, from the axes; else None."""
        if not np.all(self._revolute):
            return None
        geo = self._branch_geometry(self.reference_q)
        if geo is None:
            return None
        a1, a2, a3, c1, _s, _e, p = geo
        if (
            abs(a1[2]) <= _AXIS_ATOL
            or abs(float(a1 @ a2)) > _AXIS_ATOL
            or np.linalg.norm(np.cross(a2, a3)) > _AXIS_ATOL
        ):
            return None
        return "arm" if abs(float((p - c1) @ a2)) > _OFFSET_ATOL else "no_offset"

    def _joint_values(self, q: np.ndarray) -> np.ndarray:
        """``q`` with revolute angles wrapped to [−π, π] (the values whose signs name branches)."""
        return np.array([math.remainder(float(v), 2 * math.pi) if r else float(v)
                         for v, r in zip(q, self._revolute, strict=True)])

    def _all_solutions(self, x: np.ndarray) -> list[np.ndarray]:
        """Every distinct IK solution at ``x`` (within the limits) that the seeds find."""
        out: list[np.ndarray] = []
        for s in self.branch_seeds(None):
            q = self._newton(x, s)
            q = None if q is None else self._wrap(q)
            if q is not None and all(np.linalg.norm(q - o) > 1e-6 for o in out):
                out.append(q)
        return out

    def _distinguishing_joints(self, probes: int = 4) -> tuple[int, ...]:
        """The joints whose sign separates the IK solutions at every probe (module docstring)."""
        self.branch_seeds(None)  # builds the grid of seeds over the joint ranges
        grid = list(self._grid) if self._grid is not None and len(self._grid) else [self.reference_q]
        step = max(1, len(grid) // (3 * probes))
        found: set[int] | None = None
        used = 0
        for q0 in grid[::step]:
            if used >= probes:
                break
            try:
                if self.sigma_min(q0) < 1e-3:
                    continue
            except np.linalg.LinAlgError:
                continue
            sols = self._all_solutions(self.fk(q0))
            if len(sols) < 2:
                continue
            vals = np.array([self._joint_values(q) for q in sols])
            split = {i for i in range(3) if (vals[:, i] > _BRANCH_ATOL).any() and (vals[:, i] < -_BRANCH_ATOL).any()}
            found = split if found is None else found & split
            used += 1
        return tuple(sorted(found or ()))

    def branch_tests(self, q: np.ndarray) -> tuple[float, float]:
        """The two signed branch tests at ``q`` (module docstring): ``(shoulder, elbow)``.

        ``shoulder`` is ``a₁·(r × o)`` (m², > 0: left) for an arm with lateral offset, or
        ``a₁·(r × a₂)`` (m, > 0: front) without; ``elbow`` is the height of the elbow axis
        above the shoulder–point line in the arm plane (m, > 0: up). ``(nan, nan)`` for a
        single-branch model.
        """
        if self.branch_names == (SINGLE_BRANCH,) or self._branch_kind == "signs":
            return math.nan, math.nan
        a1, a2, _a3, c1, s, e, p = self._branch_geometry(_vec("q", q))  # type: ignore[misc]
        a1 = a1 if a1[2] > 0 else -a1
        r = p - c1
        r = r - (r @ a1) * a1  # reach from the waist axis, perpendicular to it
        if self._branch_kind == "arm":
            o = ((p - c1) @ a2) * a2  # lateral offset from the waist axis to the arm plane
            shoulder = float(a1 @ np.cross(r, o))
        else:
            shoulder = float(a1 @ np.cross(r, a2))
        # elbow: project the shoulder and elbow axes' points into the arm plane (along a2)
        sp = s - ((s - p) @ a2) * a2
        ep = e - ((e - p) @ a2) * a2
        d = p - sp
        nd = float(np.linalg.norm(d))
        if nd < _BRANCH_ATOL:
            return shoulder, 0.0
        d = d / nd
        up = a1 - (a1 @ d) * d
        nu = float(np.linalg.norm(up))
        if nu < _BRANCH_ATOL:
            return shoulder, 0.0
        return shoulder, float((ep - sp) @ up) / nu

    def branch_of(self, q: np.ndarray) -> str | None:
        """The name of the IK branch configuration ``q`` lies on (module docstring).

        None when ``q`` is on a branch boundary (a shoulder or elbow singularity).
        """
        names = self.branch_names
        if names == (SINGLE_BRANCH,):
            return SINGLE_BRANCH
        if self._branch_kind == "signs":
            v = self._joint_values(_vec("q", q))[list(self._sign_joints)]
            if np.any(np.abs(v) < _BRANCH_ATOL):
                return None
            return "_".join(f"q{i + 1}{'+' if s > 0 else '-'}" for i, s in zip(self._sign_joints, v, strict=True))
        shoulder, elbow = self.branch_tests(q)
        if abs(shoulder) < _BRANCH_ATOL or abs(elbow) < _BRANCH_ATOL:
            return None
        # names are ordered (+,+), (+,-), (-,+), (-,-): left/front first, up first
        return names[(0 if shoulder > 0 else 2) + (0 if elbow > 0 else 1)]

    # ------------------------------------------------------------------ derivatives
    def joint_derivatives(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact ``∂J/∂q_k`` and ``∂B_Q/∂q_k``, each stacked as (3, 3, 3) with ``[k]`` the k-th.

        Both come from quantities linear in the joint velocity: ``∂J/∂q_k = J̇(q, e_k)`` and
        ``∂B_Q/∂q_k = C_Q(q, e_k) + C_Q(q, e_k)^T`` (Christoffel form, ``Ḃ_Q = C_Q + C_Q^T``).
        """
        return velocity_linear_derivatives(self, q, 3)

    def kinematics(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(x, J)``: operational point and translational Jacobian in one pass."""
        return self.fk(q), self.jacobian(q)

    def sigma_min(self, q: np.ndarray) -> float:
        """Smallest singular value of the translational Jacobian, m/rad."""
        return float(np.linalg.svd(self.jacobian(_vec("q", q)), compute_uv=False)[-1])

    def operational(self, q: np.ndarray, qd: np.ndarray | None = None) -> OperationalState:
        """Operational-space ``B``, ``C``, ``g``, eqs. (3a)-(3c), at ``q`` (and ``q̇``).

        Parameters
        ----------
        q : (3,) array
            Joint configuration.
        qd : (3,) array, optional
            Joint velocity; ``C`` is the zero matrix when omitted.

        Raises
        ------
        RobotModelError
            At a singular configuration (``J`` not invertible).
        """
        q = _vec("q", q)
        J = self.jacobian(q)
        sv = np.linalg.svd(J, compute_uv=False)
        if sv[-1] <= 1e-12 * max(sv[0], 1.0):
            raise RobotModelError(f"singular configuration q = {q.tolist()}: J is not invertible.")
        Jinv = np.linalg.inv(J)
        BQ = self.mass_matrix(q)
        B = Jinv.T @ BQ @ Jinv  # (3a)
        B = 0.5 * (B + B.T)
        g = Jinv.T @ self.gravity(q)  # (3c)
        if qd is None:
            C = np.zeros((3, 3))
        else:
            qd = _vec("qd", qd)
            # (3b): C ẋ = J^{-T} C_Q q̇ − B J̇ q̇ with ẋ = J q̇, as a matrix acting on ẋ.
            C = Jinv.T @ self.coriolis_matrix(q, qd) @ Jinv - B @ self.jacobian_dot(q, qd) @ Jinv
        return OperationalState(B=B, C=C, g=g, J=J, sigma_min=float(sv[-1]))

    def joint_torque(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Joint torques producing the operational force ``u``: ``τ = J^T u``, from (3d)."""
        return self.jacobian(_vec("q", q)).T @ _vec("u", u)

    def dB_dx(self, q: np.ndarray) -> np.ndarray:
        """Exact ``∂B/∂x_i`` at ``q``, stacked as (3, 3, 3) with ``[i] = ∂B/∂x_i``, kg/m.

        See the module docstring for the formula; no finite differences are involved.
        """
        return self._point_data(_vec("q", q))[3]

    def _point_data(
        self, q: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(J, Jinv, B, dB_dx, dJ_dx)`` at ``q`` (internal, shared by the bound search)."""
        J = self.jacobian(q)
        Jinv = np.linalg.inv(J)
        BQ = self.mass_matrix(q)
        B = Jinv.T @ BQ @ Jinv
        B = 0.5 * (B + B.T)
        dJq, dMq = self.joint_derivatives(q)
        # ∂(.)/∂x_i = Σ_k ∂(.)/∂q_k (J^{-1})_{ki}
        dJx = np.einsum("kab,ki->iab", dJq, Jinv)
        dMx = np.einsum("kab,ki->iab", dMq, Jinv)
        T = Jinv.T @ dMx @ Jinv  # J^{-T} ∂B_Q/∂x_i J^{-1}
        K = B @ dJx @ Jinv  # B ∂J/∂x_i J^{-1}
        dB = T - K - np.transpose(K, (0, 2, 1))
        dB = 0.5 * (dB + np.transpose(dB, (0, 2, 1)))
        return J, Jinv, B, dB, dJx

    # ------------------------------------------------------------------ inverse kinematics
    def _check_branch_name(self, branch: str | None) -> None:
        """Refuse a name that is not one of this model's branches (None: any branch)."""
        if branch is None or branch in self.branch_names:
            return
        try:
            validate_branch("branch", branch)
        except SpecError as exc:  # re-raised as the robot's error, same text
            raise RobotModelError(str(exc)) from None
        if branch == WORST_BRANCH:
            raise RobotModelError(
                f"branch {WORST_BRANCH!r} is not one pose: the inverse kinematics needs one of "
                f"{self.name}'s branches ({', '.join(self.branch_names)}); bounds take "
                f"{WORST_BRANCH!r} and report which branch each extreme comes from."
            )
        if branch not in self.branch_names:
            why = {
                "no_offset": "its shoulder has no lateral offset, so it has no left and right",
                "single": "its inverse kinematics has one solution branch",
            }.get(str(self._branch_kind), "")
            raise RobotModelError(
                f"{self.name} has no inverse-kinematics branch {branch!r}"
                + (f" ({why})" if why else "")
                + f"; its branches are {', '.join(self.branch_names)}."
            )

    def _branch_ok(self, q: np.ndarray, branch: str | None) -> bool:
        if branch is None or branch == SINGLE_BRANCH:
            return True
        return self.branch_of(q) == branch

    def _wrap(self, q: np.ndarray) -> np.ndarray | None:
        """Shift revolute angles by multiples of 2π into the limits; None if impossible."""
        return wrap_into_limits(q, self.q_lower, self.q_upper, self._revolute)

    def _newton(self, x: np.ndarray, q0: np.ndarray) -> np.ndarray | None:
        """Damped Newton iterations on ``fk(q) = x`` from ``q0``; None if no convergence."""

        def residual(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            xq, J = self.kinematics(q)
            return x - xq, J

        return damped_newton(residual, q0)

    def branch_seeds(self, branch: str | None) -> list[np.ndarray]:
        """Starting configurations of the IK for ``branch`` (None: every seed).

        The model's own seeds for the branch come first, then its reference configuration,
        then a grid over the joint ranges (six angles a turn for a joint that turns fully,
        five across a limited range), so that a URDF model without hand-set seeds finds
        every branch.
        """
        own = self._seeds.get(branch, []) if branch is not None else [
            q for v in self._seeds.values() for q in v
        ]
        seeds = [s.copy() for s in own] + [self.reference_q.copy()]
        if self._grid is None:
            axes = []
            for lo, hi, rev in zip(self.q_lower, self.q_upper, self._revolute, strict=True):
                if rev and (not (math.isfinite(lo) and math.isfinite(hi)) or hi - lo >= 2 * math.pi - 1e-9):
                    axes.append(np.linspace(-math.pi, math.pi, 6, endpoint=False) + math.pi / 6)
                elif math.isfinite(lo) and math.isfinite(hi):
                    axes.append(lo + (hi - lo) * np.array([0.1, 0.3, 0.5, 0.7, 0.9]))
                else:
                    axes.append(np.array([-1.0, 0.0, 1.0]))
            self._grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
        return seeds + list(self._grid)

    def ik_solutions(self, x: Sequence[float] | np.ndarray) -> dict[str, np.ndarray]:
        """Every IK solution at ``x`` the seeds find, one per branch: ``{branch: q}``.

        Solutions on a branch boundary (a singular configuration) are left out.
        """
        x = _vec("x", x)
        return solutions_by_branch(self, lambda seed: self._newton(x, seed))

    def ik(
        self,
        x: Sequence[float] | np.ndarray,
        *,
        branch: str | None = None,
        q_guess: np.ndarray | None = None,
    ) -> np.ndarray:
        """Joint configuration placing the operational point at ``x`` on ``branch``.

        Parameters
        ----------
        x : (3,) array
            Target position in the base frame, m.
        branch : str, optional
            One of :attr:`branch_names` (``"left_up"``, ``"left_down"``, ``"right_up"``,
            ``"right_down"`` for an arm with a lateral shoulder offset; geometric definition
            in the module docstring). None: the first solution found from ``q_guess`` (or
            the seeds), on whichever branch.
        q_guess : (3,) array, optional
            Start of the Newton iterations (e.g. the solution at a nearby point); the
            branch's seeds are tried after it.

        Returns
        -------
        (3,) ndarray
            A solution within the joint limits, accurate to ``tolerances.IK_POSITION_ATOL``.

        Raises
        ------
        RobotModelError
            If ``x`` is unreachable on that branch within the joint limits.
        """
        x = _vec("x", x)
        self._check_branch_name(branch)
        first = [] if q_guess is None else [_vec("q_guess", q_guess)]
        # The guess alone settles almost every call of a continuation: build the seed list
        # only when it fails.
        for s in itertools.chain(first, _lazy(lambda: self.branch_seeds(branch))):
            q = self._newton(x, s)
            if q is None:
                continue
            q = self._wrap(q)
            if q is not None and self._branch_ok(q, branch):
                return q
        raise RobotModelError(
            f"{self.name}: position x = {np.round(x, 6).tolist()} m is unreachable "
            + ("" if branch is None else f"on the {branch!r} branch ")
            + "within the joint limits; move the point (or the workspace box) closer to the "
            "robot" + ("." if branch is None else ", or try another branch.")
        )


# --------------------------------------------------------------------------- Pinocchio models
# --------------------------------------------------------------------------- model check
#: Relative tolerance of the robot model check: an inertia's symmetry, its positive
#: definiteness and the triangle inequality of its principal moments are tested to this
#: fraction of the sum of its absolute entries (rounding in a URDF's printed decimals stays
#: well inside it).
_INERTIA_RTOL = 1e-9
#: Number of configurations (besides the reference pose) at which the model check tests
#: that B_Q(q), hence B(x) = J^{-T} B_Q J^{-1} wherever J is regular, is positive definite.
MODEL_CHECK_SAMPLES = 64
_FIX_INERTIA = ("give the link's mass (kg) as a finite number > 0 and its inertia (kg m²) as a "
                "symmetric positive definite tensor whose principal moments satisfy the triangle "
                "inequality (each at most the sum of the other two); see 'robot model check' in the "
                "docs' robot page")


def inertia_problem(mass: float, inertia: np.ndarray, *, strict: bool = True) -> str | None:
    """What makes ``(mass, inertia)`` physically impossible, or None when it is a body.

    Parameters
    ----------
    mass : float
        Mass, kg.
    inertia : (3, 3) array
        Rotational inertia about the centre of mass, kg m².
    strict : bool
        True (a URDF's links): as under Returns. False (the bodies of a built Pinocchio
        model, which include the built-ins' published tables): mass 0 with a symmetric
        positive semi-definite inertia is accepted (the convention of giving a body that
        only turns about its joint axis its moment about that axis alone: the Puma 560's
        link 1) and the triangle inequality is not tested (the Puma 560's published link 3
        inertia, 0.066, 0.086, 0.0125 kg m², violates it by 0.0075 kg m²).

    Returns
    -------
    str or None
        None for a massless placeholder (mass 0 and inertia 0, as URDFs give for frames)
        and for a real body: mass finite and > 0, inertia finite, symmetric, positive
        definite, its principal moments ``a ≤ b ≤ c`` with ``a + b ≥ c`` (all to
        :data:`_INERTIA_RTOL` of the sum of the inertia's absolute entries); otherwise one
        phrase saying what is wrong.
    """
    I = np.asarray(inertia, dtype=float)
    if not math.isfinite(mass):
        return f"mass {mass!r} is not a finite number"
    if not np.all(np.isfinite(I)):
        return "inertia has a non-finite entry"
    if mass < 0:
        return f"mass {mass:g} kg is negative"
    scale = float(np.sum(np.abs(I)))
    if mass == 0 and scale == 0:
        return None
    tol_abs = _INERTIA_RTOL * max(scale, np.finfo(float).tiny)
    if np.max(np.abs(I - I.T)) > tol_abs:
        return "inertia is not symmetric"
    ev = np.linalg.eigvalsh(0.5 * (I + I.T))
    if mass == 0:
        if not strict and ev[0] >= -tol_abs:
            return None
        return "mass is 0 kg but the inertia is not zero"
    if ev[0] <= tol_abs:
        return f"inertia is not positive definite (principal moments {ev[0]:.4g}, {ev[1]:.4g}, {ev[2]:.4g} kg m²)"
    if strict and ev[0] + ev[1] < ev[2] - tol_abs:
        return (f"inertia violates the triangle inequality (principal moments {ev[0]:.4g} + {ev[1]:.4g} "
                f"< {ev[2]:.4g} kg m²)")
    return None


def _urdf_number(text: str | None) -> float | None:
    """A URDF attribute's number (``float`` of the stripped text; never ``eval``), or None."""
    if text is None:
        return None
    try:
        return float(text.strip())
    except ValueError:
        return None


def check_urdf_model(path: Path, active: Sequence[str] | None, *, name: str) -> None:
    """The robot model check of a URDF's own text (docs: 'robot model check').

    The file is read with :mod:`xml.etree.ElementTree` (no entity expansion beyond what
    expat allows, nothing evaluated). Every ``<link>``'s ``<inertial>`` must give a finite
    ``<mass value>`` and six finite ``<inertia>`` numbers and pass :func:`inertia_problem`
    (the URDF parser drops an inertial element it cannot read and the model would be
    missing that link's mass: that is refused too). No joint among ``active`` (the three
    joints left after locking) may carry ``<mimic>`` or be mimicked by another joint
    (``active = None``: the inertial elements only).

    Parameters
    ----------
    path : Path
        The URDF file (already read by the URDF parser).
    active : sequence of str or None
        The names of the three joints left after locking (None: skip the mimic check).
    name : str
        Model name, for the messages.

    Raises
    ------
    RobotModelError
        Naming the link or joint and what to change.
    """
    import xml.etree.ElementTree as ET

    where = f"{name}: URDF {str(path)!r}"
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError, ValueError) as exc:
        raise RobotModelError(f"{where} cannot be read as XML ({exc}); give a well-formed URDF file.") from None
    for link in root.iter("link"):
        lname = link.get("name", "?")
        for inertial in link.findall("inertial"):
            mass_el = inertial.find("mass")
            mass = _urdf_number(None if mass_el is None else mass_el.get("value"))
            if mass is None or not math.isfinite(mass):
                got = "missing" if mass_el is None or mass_el.get("value") is None else repr(mass_el.get("value"))
                raise RobotModelError(
                    f"{where}: link {lname!r} has an unreadable <mass value> ({got}; the URDF parser drops such "
                    f"an inertial element, which would leave the link without mass); {_FIX_INERTIA}.")
            inertia_el = inertial.find("inertia")
            vals = {}
            for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
                raw = None if inertia_el is None else inertia_el.get(k)
                v = _urdf_number(raw)
                if v is None or not math.isfinite(v):
                    got = "missing" if raw is None else repr(raw)
                    raise RobotModelError(
                        f"{where}: link {lname!r} has an unreadable <inertia {k}> ({got}; the URDF parser drops "
                        f"such an inertial element, which would leave the link without mass); {_FIX_INERTIA}.")
                vals[k] = v
            origin = inertial.find("origin")
            for attr in ("xyz", "rpy"):
                raw = None if origin is None else origin.get(attr)
                if raw is not None:
                    nums = [_urdf_number(t) for t in raw.split()]
                    if len(nums) != 3 or any(v is None or not math.isfinite(v) for v in nums):
                        raise RobotModelError(
                            f"{where}: link {lname!r} has an unreadable <inertial><origin {attr}={raw!r}>; give "
                            "three finite numbers.")
            I = np.array([[vals["ixx"], vals["ixy"], vals["ixz"]],
                          [vals["ixy"], vals["iyy"], vals["iyz"]],
                          [vals["ixz"], vals["iyz"], vals["izz"]]])
            why = inertia_problem(mass, I)
            if why is not None:
                raise RobotModelError(f"{where}: link {lname!r}: {why}; {_FIX_INERTIA}.")
    if active is None:
        return
    act = set(active)
    for joint in root.iter("joint"):
        jname = joint.get("name", "?")
        mimic = joint.find("mimic")
        if mimic is None:
            continue
        leader = mimic.get("joint", "?")
        if jname in act or leader in act:
            moving = jname if jname in act else leader
            raise RobotModelError(
                f"{where}: joint {jname!r} mimics joint {leader!r} and {moving!r} is one of the three active "
                "joints; lyapforce models independent joints only: lock both joints (robot.lock) or remove the "
                "<mimic> element and give the arm three independent joints (see 'robot model check' in the docs' robot page).")


def check_pinocchio_model(model, *, name: str) -> None:  # noqa: ANN001 - pinocchio.Model
    """The robot model check of the bodies of a (reduced) Pinocchio model.

    The body that each joint carries (links rigidly attached to it merged in) must pass
    :func:`inertia_problem` with ``strict=False`` (a URDF's links are checked strictly by
    :func:`check_urdf_model`), and every armature entry must be finite and >= 0.

    Parameters
    ----------
    model : pinocchio.Model
        The (reduced) model.
    name : str
        Model name, for the messages.

    Raises
    ------
    RobotModelError
        Naming the joint whose body is impossible.
    """
    for j in range(1, model.njoints):
        Y = model.inertias[j]
        why = inertia_problem(float(Y.mass), np.array(Y.inertia, dtype=float), strict=False)
        if why is None and not np.all(np.isfinite(np.asarray(Y.lever, dtype=float))):
            why = "centre of mass is not finite"
        if why is not None:
            raise RobotModelError(f"{name}: the body carried by joint {model.names[j]!r}: {why}; {_FIX_INERTIA}.")
    arm = np.asarray(model.armature, dtype=float)
    if arm.size and (not np.all(np.isfinite(arm)) or np.any(arm < 0)):
        raise RobotModelError(f"{name}: a joint armature (rotor inertia) is negative or not finite: "
                              f"{arm.tolist()}; give finite values >= 0.")


def _pin():  # noqa: ANN202 - module
    import pinocchio as pin

    return pin


def model_fingerprint(model, name: str, frame: str, description: str, reference_q: np.ndarray,  # noqa: ANN001
                      seeds: dict[str, list[np.ndarray]], extra: bytes = b"") -> str:
    """SHA-256 of what an arm model's B(x), IK and joint limits depend on (the disk cache's key).

    Parameters
    ----------
    model : pinocchio.Model
        Serialised whole (joints, placements, inertias, limits, frames).
    name, frame, description : str
        The model's name, operational frame and one-line description.
    reference_q : ndarray
        The reference configuration.
    seeds : dict of str to list of ndarray
        The IK starts per branch.
    extra : bytes
        Anything else the arm's coordinates depend on (a 6-joint arm's R₀ and L).

    Returns
    -------
    str
    """
    import hashlib

    h = hashlib.sha256(model.saveToString().encode("utf-8"))
    h.update(f"\0{name}\0{frame}\0{description}\0".encode())
    h.update(extra)
    h.update(np.asarray(reference_q, dtype=float).tobytes())
    for branch in sorted(seeds):
        h.update(branch.encode())
        for seed in seeds[branch]:
            h.update(np.asarray(seed, dtype=float).tobytes())
    return h.hexdigest()


def crba_stack(model: Any, data: Any, q: np.ndarray) -> np.ndarray:
    """Joint-space inertias ``B_Q(q_i)`` of a Pinocchio model for each row of ``q``, (N, n, n).

    One ``crba`` call per row into a preallocated stack, the lower triangles (which ``crba``
    leaves unfilled) mirrored once for the whole stack: V(t) of a run needs B_Q at every sample.

    Parameters
    ----------
    model, data : pinocchio.Model, pinocchio.Data
        The model and its data (overwritten).
    q : (N, n) or (n,) array
        Configurations, rad (or m).

    Returns
    -------
    (N, n, n) ndarray
        Symmetric B_Q at each row.
    """
    crba = _pin().crba
    q = np.atleast_2d(np.asarray(q, dtype=float))
    n = int(model.nv)
    out = np.empty((len(q), n, n))
    for i, qi in enumerate(q):
        out[i] = crba(model, data, qi)
    lo = np.tril_indices(n, -1)
    out[:, lo[0], lo[1]] = out[:, lo[1], lo[0]]
    return out


class PinocchioRobot(Robot):
    """A 3-DOF positioning arm backed by a Pinocchio model (``pin``).

    Parameters
    ----------
    model : pinocchio.Model
        A model with exactly three one-degree-of-freedom joints (``nq == nv == 3``).
    frame : str
        Operational frame; its origin is the operational point ``x``.
    name : str
        Model name.
    seeds : dict, optional
        IK seeds per branch, e.g. ``{"left_up": [q0]}`` (they only speed the search up).
    reference_q : (3,) array, optional
        A configuration inside the workspace of interest (default: zero where the limits
        allow it, else mid-range).
    description : str
        One line saying what was locked and where the operational frame is (for reports).
    locked : dict of str to float, optional
        The joints the builder locked and their values (rad, or m for a prismatic joint), as
        ``_reduce`` fixed them; the documentation's robot pages list them.

    Attributes
    ----------
    model, data : pinocchio.Model, pinocchio.Data
        The reduced model and its work space (mutable: one robot per thread).
    frame_id : int
        Pinocchio index of the operational frame.
    """

    def __init__(
        self,
        model,  # noqa: ANN001 - pinocchio.Model
        frame: str,
        *,
        name: str,
        seeds: dict[str, list[np.ndarray]] | None = None,
        reference_q: np.ndarray | None = None,
        description: str = "",
        locked: dict[str, float] | None = None,
    ) -> None:
        pin = _pin()
        if model.nq != 3 or model.nv != 3 or model.njoints != 4:
            names = [model.names[i] for i in range(1, model.njoints)]
            listed = f": {', '.join(names)}" if names else ""
            raise RobotModelError(
                f"{name}: the model has {model.njoints - 1} joints (nq = {model.nq}, nv = {model.nv})"
                f"{listed}; lock joints until exactly three one-DOF joints remain "
                "(continuous joints count twice in nq: lock them or replace them by revolute ones)."
            )
        if not model.existFrame(frame):
            frames = sorted({f.name for f in model.frames if f.name != "universe"})
            raise RobotModelError(
                f"{name}: unknown frame {frame!r}; valid frames are: {', '.join(frames)}."
            )
        check_pinocchio_model(model, name=name)
        self.model = model
        self.data = model.createData()
        self.frame_id = int(model.getFrameId(frame))
        self.description = description
        self.locked = dict(locked or {})
        lo = np.array(model.lowerPositionLimit, dtype=float)
        hi = np.array(model.upperPositionLimit, dtype=float)
        lo[np.abs(lo) > 1e10] = -np.inf
        hi[np.abs(hi) > 1e10] = np.inf
        revolute = ["R" in model.joints[i].shortname().replace("JointModel", "") for i in range(1, 4)]
        if reference_q is None:
            # zero when the limits allow it (URDF zero poses are usually regular), else mid-range
            mid = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), 0.0)
            reference_q = np.where((lo <= 0.0) & (hi >= 0.0), 0.0, mid)
        super().__init__(
            name=name,
            frame=frame,
            joint_names=[model.names[i] for i in range(1, 4)],
            q_lower=lo,
            q_upper=hi,
            revolute=revolute,
            reference_q=reference_q,
        )
        self._seeds = {k: [np.asarray(s, dtype=float) for s in v] for k, v in (seeds or {}).items()}
        self._lwa = pin.LOCAL_WORLD_ALIGNED
        self._pin = pin
        self._check_mass_matrix()

    def _check_mass_matrix(self) -> None:
        """Refuse the model where ``B_Q(q)`` is not positive definite (Cholesky), at the
        reference pose and :data:`MODEL_CHECK_SAMPLES` configurations spread over the joint
        ranges (a fixed seed: the same points every time; ±π for an unlimited joint).
        Where ``J`` is regular, ``B(x) = J^{-T} B_Q J^{-1}`` is positive definite exactly
        when ``B_Q`` is; the message names the configuration and its point ``x``."""
        lo = np.where(np.isfinite(self.q_lower), self.q_lower, -math.pi)
        hi = np.where(np.isfinite(self.q_upper), self.q_upper, math.pi)
        rng = np.random.default_rng(20250325)
        qs = [np.asarray(self.reference_q, dtype=float)]
        qs += list(lo + (hi - lo) * rng.random((MODEL_CHECK_SAMPLES, 3)))
        for q in qs:
            M = self.mass_matrix(q)
            ok = bool(np.all(np.isfinite(M)))
            if ok:
                try:
                    np.linalg.cholesky(M)
                except np.linalg.LinAlgError:
                    ok = False
            if not ok:
                x = self.fk(q)
                lam = np.linalg.eigvalsh(M)[0] if np.all(np.isfinite(M)) else float("nan")
                raise RobotModelError(
                    f"{self.name}: the inertia matrix B(x) is not positive definite at q = "
                    f"({q[0]:.4g}, {q[1]:.4g}, {q[2]:.4g}) (x = ({x[0]:.4g}, {x[1]:.4g}, {x[2]:.4g}) m; smallest "
                    f"eigenvalue of B_Q {lam:.4g}); an arm's kinetic energy is positive: check the masses and "
                    "inertias of its links (see 'robot model check' in the docs' robot page).")

    def fingerprint(self) -> str:
        """SHA-256 of the whole serialised Pinocchio model (joints, placements, inertias, limits,
        frames), the operational frame, the name, IK seeds and reference pose."""
        return model_fingerprint(self.model, self.name, self.frame, self.description, self.reference_q, self._seeds)

    def __getstate__(self) -> dict:
        # Picklable for worker processes: the model travels, the work data is rebuilt.
        state = self.__dict__.copy()
        for key in ("_pin", "data", "_lwa"):
            state.pop(key, None)
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._pin = _pin()
        self._lwa = self._pin.LOCAL_WORLD_ALIGNED
        self.data = self.model.createData()

    # ------------------------------------------------------------------ primitives
    def fk(self, q: np.ndarray) -> np.ndarray:
        pin = self._pin
        pin.forwardKinematics(self.model, self.data, q)
        return pin.updateFramePlacement(self.model, self.data, self.frame_id).translation.copy()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        J = self._pin.computeFrameJacobian(self.model, self.data, q, self.frame_id, self._lwa)
        return np.array(J[:3])

    def kinematics(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # computeFrameJacobian runs the forward kinematics and places the frame as well.
        J = self._pin.computeFrameJacobian(self.model, self.data, q, self.frame_id, self._lwa)
        return self.data.oMf[self.frame_id].translation.copy(), np.array(J[:3])

    def jacobian_dot(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        pin = self._pin
        pin.computeJointJacobiansTimeVariation(self.model, self.data, q, qd)
        pin.updateFramePlacement(self.model, self.data, self.frame_id)
        Jd = pin.getFrameJacobianTimeVariation(self.model, self.data, self.frame_id, self._lwa)
        return np.array(Jd[:3])

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        M = self._pin.crba(self.model, self.data, q)
        # crba fills the upper triangle only.
        return np.triu(M) + np.triu(M, 1).T

    def mass_matrices(self, q: np.ndarray) -> np.ndarray:
        return crba_stack(self.model, self.data, q)

    def coriolis_matrix(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return np.array(self._pin.computeCoriolisMatrix(self.model, self.data, q, qd))

    def gravity(self, q: np.ndarray) -> np.ndarray:
        return np.array(self._pin.computeGeneralizedGravity(self.model, self.data, q))

    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return np.array(self._pin.aba(self.model, self.data, q, qd, tau))

    def _branch_geometry(self, q: np.ndarray) -> tuple[np.ndarray, ...] | None:
        pin = self._pin
        pin.computeJointJacobians(self.model, self.data, q)  # also runs the kinematics
        # Column k of the world-frame joint Jacobian is joint k's twist; its angular part is
        # the axis (unit for a revolute joint), and the joint origin lies on the axis.
        axes = [np.array(self.data.J[3:, k]) for k in range(3)]
        if any(abs(float(np.linalg.norm(a)) - 1.0) > _AXIS_ATOL for a in axes):
            return None
        origins = [self.data.oMi[k + 1].translation.copy() for k in range(3)]
        p = pin.updateFramePlacement(self.model, self.data, self.frame_id).translation.copy()
        return axes[0], axes[1], axes[2], origins[0], origins[1], origins[2], p

    def with_payload(self, mass_kg: float) -> PinocchioRobot:
        """A copy with a point mass ``mass_kg`` (kg) at the operational point.

        The mass is added to the inertia of the joint that carries the operational frame,
        at the frame's origin (a point mass has no rotational inertia of its own).
        """
        m = float(mass_kg)
        if not math.isfinite(m) or m < 0:
            raise RobotModelError(f"payload mass must be a finite number >= 0 kg, got {mass_kg!r}.")
        pin = self._pin
        model = self.model.copy()
        fr = model.frames[self.frame_id]
        jid = fr.parentJoint
        c = fr.placement.translation.copy()
        model.inertias[jid] = model.inertias[jid] + pin.Inertia(m, c, np.zeros((3, 3)))
        robot = PinocchioRobot(
            model,
            self.frame,
            name=self.name if m == 0 else f"{self.name}+{m:g}kg",
            seeds=self._seeds,
            reference_q=self.reference_q,
            description=self.description,
            locked=self.locked,
        )
        return robot


def example_robot_data_dir() -> Path:
    """Directory of the URDFs shipped by the ``example-robot-data`` package.

    The package installs them under ``<site-packages>/cmeel.prefix/share/example-robot-data/
    robots``; the site-packages directories of the running interpreter are searched.
    """
    import site
    import sysconfig

    candidates: list[Path] = []
    for p in [sysconfig.get_paths().get("purelib"), sysconfig.get_paths().get("platlib"), *site.getsitepackages(), *sys.path]:
        if p:
            candidates.append(Path(p) / "cmeel.prefix" / "share" / "example-robot-data" / "robots")
    candidates.append(Path(sys.prefix) / "share" / "example-robot-data" / "robots")
    for c in candidates:
        if c.is_dir():
            return c
    raise RobotModelError(
        "example-robot-data URDFs not found; install them with `pip install example-robot-data`."
    )


#: Longest excerpt of what the URDF parser printed that an error message quotes, characters.
PARSER_SAYS_MAX = 200


@contextlib.contextmanager
def _parser_output() -> Iterator[list[str]]:
    """Hold what C++ libraries write to file descriptor 2 (urdfdom prints its own error
    lines there) while the block runs; the list receives it, as one line, at the end."""
    said: list[str] = []
    try:
        sys.stderr.flush()
        tmp = tempfile.TemporaryFile()
    except (OSError, ValueError):  # no stderr, or no room for a temporary file: let it print
        yield said
        return
    with tmp:
        saved = os.dup(2)
        os.dup2(tmp.fileno(), 2)
        try:
            yield said
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            text = " ".join(tmp.read(64 * 1024).decode("utf-8", "replace").split())
            text = text.removeprefix("Error:").strip()
            if len(text) > PARSER_SAYS_MAX:
                text = text[: PARSER_SAYS_MAX - 1].rstrip() + "…"
            said.append(text)


def _build_urdf_model(path: Path, name: str | None = None):  # noqa: ANN202 - pinocchio.Model
    pin = _pin()
    why = not_a_file(path)
    if why is not None:
        raise RobotModelError(f"URDF file {str(path)!r} {why}; give the path of a URDF file.")
    model, error = None, ""
    with _parser_output() as said:
        try:
            model = pin.buildModelFromUrdf(str(path))
        except Exception as exc:  # pinocchio raises ValueError/RuntimeError on a bad URDF
            error = f"cannot read URDF {str(path)!r}: {str(exc).rstrip('.')}"
    told = said[0] if said else ""
    if model is None:
        raise RobotModelError(error + (f" (the URDF parser said: {told})." if told else "."))
    # Before the parser's warning: an inertial element it dropped is an error, not a warning.
    check_urdf_model(path, None, name=name or path.stem)
    if told:  # a model was built, but the parser had something to say: one warning line
        warnings.warn(f"the URDF parser said about {str(path)!r}: {told}", RuntimeWarning, stacklevel=2)
    return model


def _reduce(model, lock: Sequence[str], values: Sequence[float], *, name: str):  # noqa: ANN001, ANN202
    """Lock the named joints at ``values`` (``pin.buildReducedModel``)."""
    pin = _pin()
    valid = [model.names[i] for i in range(1, model.njoints)]
    ids = []
    for j in lock:
        if not model.existJointName(j):
            raise RobotModelError(f"{name}: unknown joint {j!r} to lock; valid joints are: {', '.join(valid)}.")
        ids.append(int(model.getJointId(j)))
    if len(set(ids)) != len(ids):
        raise RobotModelError(f"{name}: a joint is listed twice in lock = {list(lock)}.")
    vals = list(values) if values else [0.0] * len(lock)
    q_ref = pin.neutral(model)
    for jid, v in zip(ids, vals, strict=True):
        jm = model.joints[jid]
        if jm.nq != 1:
            raise RobotModelError(
                f"{name}: joint {model.names[jid]!r} has {jm.nq} configuration coordinates; only "
                "one-DOF joints can be locked at a value (its neutral is used otherwise)."
            )
        lo, hi = model.lowerPositionLimit[jm.idx_q], model.upperPositionLimit[jm.idx_q]
        if not (lo - 1e-9 <= v <= hi + 1e-9):
            raise RobotModelError(
                f"{name}: lock value {v!r} of joint {model.names[jid]!r} is outside its limits [{lo:g}, {hi:g}]."
            )
        q_ref[jm.idx_q] = v
    if not ids:
        return model
    return pin.buildReducedModel(model, sorted(ids), q_ref)


def load_urdf(
    path: str | Path,
    frame: str,
    lock: Sequence[str] = (),
    lock_values: Sequence[float] = (),
    *,
    name: str | None = None,
) -> PinocchioRobot:
    """A 3-DOF positioning arm from a URDF, with ``lock`` joints fixed at ``lock_values``.

    Parameters
    ----------
    path : str or Path
        The URDF file (meshes are not needed).
    frame : str
        Operational frame (a link or joint name of the URDF).
    lock : sequence of str
        Joints to lock; exactly three one-DOF joints must remain.
    lock_values : sequence of float
        Values of the locked joints (rad or m); zeros when empty.
    name : str, optional
        Model name (default: the file stem).

    Raises
    ------
    RobotModelError
        For a missing or invalid file, an unknown joint or frame (naming the valid ones),
        or a model that does not reduce to three one-DOF joints.
    SpecError
        ``robot.urdf``, for a model with fewer than three movable joints.

    Notes
    -----
    The IK branches of :meth:`Robot.ik` are geometric (module docstring): from the joint
    axes and origins of the reduced model in the base frame, the same tests as for the
    built-ins, so ``load_urdf(ur5_robot.urdf, "tool0", UR5_LOCK)`` and :func:`ur5` name
    every pose alike. A model whose remaining joints are not a waist and two parallel
    joints has the one branch ``"single"``.
    """
    p = Path(path)
    nm = name or p.stem
    model = _build_urdf_model(p, nm)
    if model.nv < 3:  # nothing to lock could leave three joints: the file is not an arm's
        joints = [model.names[i] for i in range(1, model.njoints)]
        listed = f" ({', '.join(joints)})" if joints else ""
        raise SpecError("robot.urdf", f"the URDF {str(p)!r} has {model.nv} movable joint(s){listed}; a "
                                      "positioning arm needs at least three one-DOF joints.")
    if lock_values and len(lock_values) != len(lock):
        raise RobotModelError(f"{nm}: {len(lock_values)} lock values for {len(lock)} locked joints.")
    reduced = _reduce(model, lock, lock_values, name=nm)
    check_urdf_model(p, [reduced.names[i] for i in range(1, reduced.njoints)], name=nm)
    return PinocchioRobot(reduced, frame, name=nm, description=f"URDF {p.name}, locked {list(lock)}",
                          locked=dict(zip(lock, lock_values or (0.0,) * len(lock), strict=True)))


# --------------------------------------------------------------------------- built-ins
#: UR5: the three wrist joints are locked at these values (rad); operational frame tool0.
UR5_LOCK = builtin_entry("ur5").lockable  # type: ignore[union-attr]
#: Panda: joints locked (rad) to leave joints 1, 2, 4 as a positioning arm (see :func:`panda`).
PANDA_LOCK = {
    "panda_joint3": 0.0,
    "panda_joint5": 0.0,
    "panda_joint6": math.pi / 2,
    "panda_joint7": math.pi / 4,
    "panda_finger_joint1": 0.0,
    "panda_finger_joint2": 0.0,
}


def ur5(frame: str = "tool0", lock_values: Sequence[float] = (0.0, 0.0, 0.0)) -> PinocchioRobot:
    """Universal Robots UR5 (example-robot-data ``ur5_robot.urdf``), wrist locked.

    Active joints: ``shoulder_pan_joint``, ``shoulder_lift_joint``, ``elbow_joint``.
    Locked: ``wrist_1_joint``, ``wrist_2_joint``, ``wrist_3_joint`` at ``lock_values``
    (default 0 rad). Operational point: origin of frame ``tool0``.
    All four branches exist in front of the base. With the lateral offset o = 0.191 m of
    the arm plane from the waist axis, a point at azimuth ψ and horizontal distance ρ has
    joint 1 at ψ − asin(o/ρ) on ``left_*`` and at ψ − π + asin(o/ρ) on ``right_*``
    (−0.50 and −2.64 rad at x = (0.4, 0, 0.15) m): on the right branches the base turns
    round so that the arm plane passes the point on its other side.

    Parameters
    ----------
    frame : str
        Operational frame (default ``tool0``).
    lock_values : sequence of 3 float
        Angles of ``wrist_1_joint``, ``wrist_2_joint``, ``wrist_3_joint``, rad.
    """
    path = example_robot_data_dir() / "ur_description" / "urdf" / "ur5_robot.urdf"
    model = _build_urdf_model(path, "ur5")
    reduced = _reduce(model, UR5_LOCK, lock_values, name="ur5")
    check_urdf_model(path, [reduced.names[i] for i in range(1, reduced.njoints)], name="ur5")
    seeds = {
        "left_up": [np.array([-0.5, -1.24, 2.02])],
        "left_down": [np.array([-0.5, 0.9, -2.49])],
        "right_up": [np.array([-2.64, -1.9, -2.49])],
        "right_down": [np.array([-2.64, 2.24, 2.02])],
    }
    return PinocchioRobot(
        reduced,
        frame,
        name="ur5",
        seeds=seeds,
        reference_q=np.array([-0.45, -1.2, 1.9]),
        description="UR5 (example-robot-data), wrist_1/2/3 locked at "
        f"{list(lock_values)} rad, operational frame {frame}",
        locked=dict(zip(UR5_LOCK, (float(v) for v in lock_values), strict=True)),
    )


def panda(frame: str = "panda_hand_tcp") -> PinocchioRobot:
    """Franka Emika Panda (example-robot-data ``panda.urdf``) reduced to a positioning arm.

    Active joints: ``panda_joint1`` (base yaw), ``panda_joint2`` (shoulder pitch),
    ``panda_joint4`` (elbow). Locked (rad): ``panda_joint3 = 0``, ``panda_joint5 = 0``,
    ``panda_joint6 = π/2``, ``panda_joint7 = π/4`` (the wrist of Franka's "ready" pose) and
    both fingers at 0 m (closed). Operational point: origin of ``panda_hand_tcp`` (between
    the fingertips). The arm plane passes through the waist axis (no lateral offset), so
    its branches are named ``front``/``back`` × ``up``/``down`` (module docstring); with
    ``panda_joint4`` limited to [−3.07, −0.07] rad and ``panda_joint1`` to ±2.90 rad, in
    front of the base only ``front_up`` is reachable.

    Parameters
    ----------
    frame : str
        Operational frame (default ``panda_hand_tcp``).
    """
    path = example_robot_data_dir() / "panda_description" / "urdf" / "panda.urdf"
    model = _build_urdf_model(path, "panda")
    reduced = _reduce(model, tuple(PANDA_LOCK), tuple(PANDA_LOCK.values()), name="panda")
    check_urdf_model(path, [reduced.names[i] for i in range(1, reduced.njoints)], name="panda")
    seeds = {"front_up": [np.array([0.0, 0.3, -2.4]), np.array([0.0, 0.0, -1.8])]}
    return PinocchioRobot(
        reduced,
        frame,
        name="panda",
        seeds=seeds,
        reference_q=np.array([0.0, 0.3, -2.4]),
        description="Franka Panda (example-robot-data), joints 1, 2, 4 active; joint3 = 0, "
        f"joint5 = 0, joint6 = π/2, joint7 = π/4, fingers 0; operational frame {frame}",
        locked=dict(PANDA_LOCK),
    )


# Puma 560 parameters: standard DH and link inertial parameters as tabulated by
# P. I. Corke and B. Armstrong-Hélouvry, "A search for consensus among model parameters
# reported for the PUMA 560 robot", Proc. IEEE ICRA 1994, pp. 1608-1613, which takes the
# kinematics and link masses, centres of mass and inertias from B. Armstrong, O. Khatib and
# J. Burdick, "The explicit dynamic model and inertial parameters of the PUMA 560 arm",
# Proc. IEEE ICRA 1986, pp. 510-518; the motor inertias Jm and gear ratios G are those of
# the same consensus table. They are the values of Corke's Robotics Toolbox model
# ``mdl_puma560`` / ``Puma560``. The joint limits are those the toolbox quotes from
# Wang & Chen, "A combined optimization method for solving the inverse kinematics problem
# of mechanical manipulators", IEEE Trans. Robotics and Automation 7(4), 1991 (in the DH
# convention above, joint 2 in [-45°, 225°] and joint 3 in [-225°, 45°]). Rows: (d m, a m, alpha rad, mass kg, r_com m in link frame
# i, [Ixx, Iyy, Izz] kg m² about the COM in link frame i, Jm kg m², G, qlim deg).
_PUMA_DH = (
    (0.0, 0.0, math.pi / 2, 0.0, (0.0, 0.0, 0.0), (0.0, 0.35, 0.0), 200e-6, -62.6111, (-160.0, 160.0)),
    (0.0, 0.4318, 0.0, 17.4, (-0.3638, 0.006, 0.2275), (0.13, 0.524, 0.539), 200e-6, 107.815, (-45.0, 225.0)),
    (0.15005, 0.0203, -math.pi / 2, 4.8, (-0.0203, -0.0141, 0.070), (0.066, 0.086, 0.0125), 200e-6, -53.7063, (-225.0, 45.0)),
    (0.4318, 0.0, math.pi / 2, 0.82, (0.0, 0.019, 0.0), (1.8e-3, 1.3e-3, 1.8e-3), 33e-6, 76.0364, (-110.0, 170.0)),
    (0.0, 0.0, -math.pi / 2, 0.34, (0.0, 0.0, 0.0), (0.3e-3, 0.4e-3, 0.3e-3), 33e-6, 71.923, (-100.0, 100.0)),
    (0.0, 0.0, 0.0, 0.09, (0.0, 0.0, 0.032), (0.15e-3, 0.15e-3, 0.04e-3), 33e-6, 76.686, (-266.0, 266.0)),
)


def _puma560_full_model(*, armature: bool = True):  # noqa: ANN202 - pinocchio.Model
    """The six-joint Puma 560 built joint by joint from the standard DH table above.

    Standard DH: ``T_i = Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i)``. Joint i rotates about z of
    frame i−1, so the Pinocchio joint i sits at frame i−1 (its placement in joint i−1 is
    ``S_{i−1} = Tz(d) Tx(a) Rx(α)`` of the previous row) and the link-i body, whose inertial
    parameters are given in DH frame i, is placed at ``S_i`` in joint i. Base frame: DH
    frame 0, at the shoulder (intersection of axes 1 and 2), z up. With ``armature`` the
    reflected motor inertia ``Jm G²`` is added on each joint's diagonal of ``B_Q``.
    """
    pin = _pin()
    model = pin.Model()
    model.name = "puma560"
    model.gravity = pin.Motion(np.array([0.0, 0.0, -GRAVITY]), np.zeros(3))

    def S(d: float, a: float, alpha: float) -> pin.SE3:
        c, s = math.cos(alpha), math.sin(alpha)
        R = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
        return pin.SE3(R, np.array([a, 0.0, d]))

    parent = 0
    placement = pin.SE3.Identity()
    deg = math.pi / 180
    for i, (d, a, alpha, m, r, inertia, jm, gear, qlim) in enumerate(_PUMA_DH, start=1):
        jid = model.addJoint(
            parent,
            pin.JointModelRZ(),
            placement,
            f"joint{i}",
            np.array([1e3]),  # max effort (not used)
            np.array([1e3]),  # max velocity (not used)
            np.array([qlim[0] * deg]),
            np.array([qlim[1] * deg]),
        )
        model.addJointFrame(jid, -1)
        Si = S(d, a, alpha)
        body = pin.Inertia(m, np.array(r), np.diag(inertia))
        model.appendBodyToJoint(jid, Si.act(body), pin.SE3.Identity())
        model.addBodyFrame(f"link{i}", jid, Si, -1)
        if armature:
            model.armature[jid - 1] = jm * gear**2
        parent, placement = jid, Si
    # The wrist centre: origin of DH frame 4 (= 5 = 6), d4 along the axis of joint 4.
    d4 = _PUMA_DH[3][0]
    model.addFrame(
        pin.Frame(
            "wrist_center",
            4,
            model.getFrameId("link4"),
            pin.SE3(np.eye(3), np.array([0.0, 0.0, d4])),
            pin.FrameType.OP_FRAME,
        )
    )
    return model


def puma560(frame: str = "wrist_center", *, armature: bool = True) -> PinocchioRobot:
    """Unimation Puma 560, first three joints, built by hand from published parameters.

    The six-joint model (:func:`_puma560_full_model`, parameters cited there) is reduced by
    locking joints 4-6 at 0; the wrist links' masses stay in the model, rigidly attached
    to link 3. Operational point: the wrist centre (origin of DH frame 4, a distance
    ``d4 = 0.4318 m`` along the forearm). Base frame: DH frame 0 at the shoulder.
    ``armature`` adds the reflected rotor inertias ``Jm G²`` (0.78, 2.32, 0.58 kg m²).

    Parameters
    ----------
    frame : str
        Operational frame (default ``wrist_center``; ``link1`` ... ``link6`` also exist).
    armature : bool
        Include the motor inertias reflected through the gears (default True, as in the
        published model).
    """
    full = _puma560_full_model(armature=armature)
    wrist = {"joint4": 0.0, "joint5": 0.0, "joint6": 0.0}
    reduced = _reduce(full, tuple(wrist), tuple(wrist.values()), name="puma560")
    seeds = {
        "right_up": [np.array([0.4, 1.4, -3.6]), np.array([0.0, 0.8, -2.6])],
        "right_down": [np.array([0.4, -0.6, 0.6]), np.array([0.0, -0.2, 0.2])],
    }
    return PinocchioRobot(
        reduced,
        frame,
        name="puma560",
        seeds=seeds,
        reference_q=np.array([0.4, 1.4, -3.6]),
        description="Puma 560 (Corke & Armstrong-Hélouvry 1994 parameters), joints 1-3, wrist "
        f"locked at 0, operational frame {frame}",
        locked=wrist,
    )


# --------------------------------------------------------------------------- analytic model
class PointRobot(Robot):
    r"""An analytic Cartesian mechanism with closed-form inertia, ``q = x`` (``J = I``).

    Each prismatic axis j drives its carriage through a variable-ratio transmission, so
    that its reflected inertia depends on the position; the kinetic energy is
    ``T = ½ ẋ^T B(x) ẋ`` with

    .. math:: B(x) = \operatorname{diag}(b_1, b_2, b_3),\qquad
              b_j(x) = m_j + \sum_i w_{ji}\,(x_i - s_i)^2 ,

    and the potential energy ``m_g g₀ x_3``. Because ``B`` is diagonal and every term is
    separable in the coordinates, the bounds over a box are closed-form
    (:meth:`exact_bounds`): λ_m/λ_M are the extreme ``b_j`` (the minimum at the point of
    the box nearest to ``s``, the maximum at the farthest corner), and since
    ``Σ e_i ∂B/∂x_i = diag(e·∇b_j)``, ``max_{‖e‖=1} ‖Σ e_i ∂B/∂x_i‖ = max_j ‖∇b_j(x)‖`` with
    ``∇b_j = 2 w_j ⊙ (x − s)``, largest at the corner farthest from ``s``.

    Parameters
    ----------
    masses : (3,) float
        ``m_j`` > 0, kg.
    weights : (3, 3) float
        ``w_{ji}`` >= 0, kg/m².
    center : (3,) float
        ``s``, m.
    gravity_mass : float
        ``m_g``, kg (gravity acts along −z).
    """

    _sign_branches = False  # q = x: one IK solution

    def __init__(
        self,
        masses: Sequence[float] = (4.0, 3.0, 2.0),
        weights: Sequence[Sequence[float]] | np.ndarray = ((20.0, 10.0, 5.0), (5.0, 30.0, 10.0), (10.0, 5.0, 40.0)),
        center: Sequence[float] = (0.38, 0.02, 0.12),
        gravity_mass: float = 9.0,
        *,
        name: str = "point",
    ) -> None:
        m = np.asarray(masses, dtype=float)
        w = np.asarray(weights, dtype=float)
        if m.shape != (3,) or np.any(m <= 0) or w.shape != (3, 3) or np.any(w < 0):
            raise RobotModelError("point model: masses must be three numbers > 0 and weights a 3×3 array >= 0.")
        self.masses = m
        self.weights = w
        self.center = _vec("center", center)
        self.gravity_mass = float(gravity_mass)
        inf = np.full(3, np.inf)
        super().__init__(
            name=name,
            frame="tool",
            joint_names=("x", "y", "z"),
            q_lower=-inf,
            q_upper=inf,
            revolute=(False, False, False),
            reference_q=self.center.copy(),
        )

    def _b(self, x: np.ndarray) -> np.ndarray:
        return self.masses + self.weights @ (x - self.center) ** 2

    def _grad_b(self, x: np.ndarray) -> np.ndarray:
        """``[j, i] = ∂b_j/∂x_i = 2 w_ji (x_i − s_i)``."""
        return 2.0 * self.weights * (x - self.center)[None, :]

    def fk(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(q, dtype=float).copy()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        return np.eye(3)

    def jacobian_dot(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return np.zeros((3, 3))

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        return np.diag(self._b(np.asarray(q, dtype=float)))

    def coriolis_matrix(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        # Christoffel: C_kj = Σ_i ½(∂B_kj/∂q_i + ∂B_ki/∂q_j − ∂B_ij/∂q_k) q̇_i, B diagonal.
        G = self._grad_b(np.asarray(q, dtype=float))  # G[j, i] = ∂b_j/∂q_i
        qd = np.asarray(qd, dtype=float)
        # C_kj = ½ δ_kj Σ_i ∂b_k/∂q_i q̇_i + ½ ∂b_k/∂q_j q̇_k − ½ ∂b_j/∂q_k q̇_j
        return 0.5 * np.diag(G @ qd) + 0.5 * G * qd[:, None] - 0.5 * G.T * qd[None, :]

    def gravity(self, q: np.ndarray) -> np.ndarray:
        return np.array([0.0, 0.0, self.gravity_mass * GRAVITY])

    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        qd = np.asarray(qd, dtype=float)
        rhs = np.asarray(tau, dtype=float) - self.coriolis_matrix(q, qd) @ qd - self.gravity(q)
        return rhs / self._b(q)

    def joint_derivatives(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        G = self._grad_b(np.asarray(q, dtype=float))
        dM = np.zeros((3, 3, 3))
        for k in range(3):
            dM[k] = np.diag(G[:, k])
        return np.zeros((3, 3, 3)), dM

    def ik(
        self,
        x: Sequence[float] | np.ndarray,
        *,
        branch: str | None = None,
        q_guess: np.ndarray | None = None,
    ) -> np.ndarray:
        """``q = x``: the mechanism has the one branch ``"single"`` (None also accepted)."""
        self._check_branch_name(branch)
        return _vec("x", x).copy()

    def with_payload(self, mass_kg: float) -> PointRobot:
        """A copy with ``mass_kg`` added to every ``m_j`` and to ``m_g``."""
        m = float(mass_kg)
        if not math.isfinite(m) or m < 0:
            raise RobotModelError(f"payload mass must be a finite number >= 0 kg, got {mass_kg!r}.")
        return PointRobot(
            self.masses + m,
            self.weights,
            self.center,
            self.gravity_mass + m,
            name=self.name if m == 0 else f"{self.name}+{m:g}kg",
        )

    def exact_bounds(self, workspace: Workspace) -> tuple[float, float, float]:
        """Closed-form ``(λ_m, λ_M, Φ)`` of this model over ``workspace``, eqs. (28), (37).

        ``Φ = e_max · max_x max_j ‖∇b_j(x)‖``. All three are exact (guaranteed and tight).
        """
        lo = np.asarray(workspace.lower, dtype=float)
        hi = np.asarray(workspace.upper, dtype=float)
        s = self.center
        near = np.clip(s, lo, hi) - s  # per-axis offset of the nearest point
        far = np.maximum(np.abs(lo - s), np.abs(hi - s))  # per-axis farthest offset
        lam_min = float(np.min(self.masses + self.weights @ near**2))
        lam_max = float(np.max(self.masses + self.weights @ far**2))
        grad_max = float(np.max(2.0 * np.sqrt((self.weights**2) @ far**2)))
        return lam_min, lam_max, workspace.e_max * grad_max

    def exact_extreme_points(self, workspace: Workspace) -> dict[str, np.ndarray]:
        """Where the exact extremes occur: ``{"lambda_min": x, "lambda_max": x, "phi": x}``."""
        lo = np.asarray(workspace.lower, dtype=float)
        hi = np.asarray(workspace.upper, dtype=float)
        s = self.center
        far_pt = np.where(np.abs(lo - s) >= np.abs(hi - s), lo, hi)
        return {"lambda_min": np.clip(s, lo, hi), "lambda_max": far_pt, "phi": far_pt}


# --------------------------------------------------------------------------- factory
def point(frame: str = "tool") -> PointRobot:
    """The analytic point model (:class:`PointRobot` with its default parameters); its one frame is ``tool``.

    Parameters
    ----------
    frame : str
        ``"tool"``, the only frame.

    Returns
    -------
    PointRobot
    """
    if frame != "tool":
        raise RobotModelError(f"unknown frame {frame!r} for the point model; its only frame is 'tool'.")
    return PointRobot()


def load_robot(spec: RobotSpec) -> Robot:
    """Build the 3-joint robot a :class:`~lyapforce.spec.RobotSpec` names, with its payload.

    Parameters
    ----------
    spec : RobotSpec
        ``name`` a built-in of :data:`lyapforce.catalogue.BUILTIN_ROBOTS` (its builder, the
        one the entry names for ``dof = 3``, is called with ``frame`` or the entry's default
        frame, and with ``lock_values`` when the entry takes them: the UR5's three wrist
        angles, rad), or ``urdf``, which needs ``urdf``, ``frame`` and ``lock``. ``payload``
        (kg) is added at the operational point. ``dof`` must be 3: the 6-joint models are
        built by :func:`lyapforce.plant.operational.load_arm6`.

    Raises
    ------
    RobotModelError
        Unknown frame or joint (naming the valid ones), unreadable URDF, a model that
        does not reduce to three one-DOF joints, or ``dof = 6``.
    """
    if not isinstance(spec, RobotSpec):
        raise RobotModelError(f"load_robot expects a RobotSpec, got {type(spec).__name__}.")
    if spec.dof != 3:
        raise RobotModelError(
            f"robot.dof = {spec.dof}: the 3-joint model loader cannot build it; 6-joint models "
            "(position and orientation) are built by lyapforce.plant.operational.load_arm6."
        )
    known = builtin_entry(spec.name)  # RobotSpec has checked the frame, lock and lock_values rules
    if known is not None:
        build = globals()[known.builder(3)]
        kwargs = {"lock_values": spec.lock_values or (0.0,) * known.lock_values} if known.lock_values else {}
        robot: Robot = build(spec.frame or known.frame, **kwargs)
    else:
        robot = load_urdf(spec.urdf or "", spec.frame or "", spec.lock, spec.lock_values)
    if spec.payload:
        robot = robot.with_payload(spec.payload)
    return robot
