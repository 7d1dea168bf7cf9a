r"""Operational coordinates of a 6-joint arm: position and orientation, m = n = 6, eqs. (2)-(5).

The paper writes its model for any m = n (eqs. (2)-(5): "when m = n, the operational
variables constitute a set of Lagrangian generalized coordinates and B assumes the meaning
of a true inertia matrix"). This module builds that model for the whole arm, in the
coordinates fixed by the project (so that results compare with independent computations):

* ``x = (p, L·φ) ∈ R⁶``: ``p`` the tool frame's origin in the base frame (m), ``φ`` the
  rotation vector of ``R R₀ᵀ``, i.e. ``R = exp([φ]×) R₀`` (R the tool frame's orientation in
  the base frame, R₀ a nominal orientation given as a rotation vector), ``L > 0`` a
  characteristic length (m, default 0.1). ``x = h(q)`` is a function of the configuration,
  invertible on a box away from ``‖φ‖ = π`` and from kinematic singularities: these are
  Lagrangian coordinates, so ``B`` is a true inertia, (5) holds with the Christoffel ``C``.
* The twist ``ν = (v, ω)`` in base axes is ``ν = T(x) ẋ`` with

  .. math:: T(x) = \operatorname{blockdiag}\big(I_3,\ J_l(φ)/L\big),

  ``J_l`` the left Jacobian of SO(3) (``ω = J_l(φ) φ̇``; Pinocchio's ``Jexp3`` is the right
  Jacobian ``J_r``, and ``J_l(φ) = J_r(φ)ᵀ``).
* ``J`` the 6×6 geometric Jacobian of the tool frame in base axes (Pinocchio's
  LOCAL_WORLD_ALIGNED, rows ``(v, ω)``), ``J_x = ∂x/∂q = T⁻¹ J`` and

  .. math:: B(x) = T^T Λ(q) T = J_x^{-T} B_Q J_x^{-1},\qquad Λ = (J B_Q^{-1} J^T)^{-1},
            \qquad g(x) = J_x^{-T} g_Q(q),\qquad τ = J_x^T u   \quad (3a),(3c),(3d)

  so that ``½ ẋᵀ B ẋ = ½ q̇ᵀ B_Q q̇`` and ``J_xᵀ g(x) = g_Q(q)``. Every entry of ``J_x`` is
  in m/rad and every entry of ``B`` in kg (the orientation rows carry L).

The derivative ``∂B/∂x_i`` (:meth:`Arm6.dB_dx`) is the formula of
:mod:`lyapforce.plant.robots` with ``J_x`` in place of ``J``:

.. math::

    \frac{\partial B}{\partial x_i} = J_x^{-T}\frac{\partial B_Q}{\partial x_i}J_x^{-1}
      - J_x^{-T}\Big(\frac{\partial J_x}{\partial x_i}\Big)^T B
      - B\,\frac{\partial J_x}{\partial x_i}J_x^{-1},

with ``∂B_Q/∂q_k = C_Q(q, e_k) + C_Q(q, e_k)ᵀ`` and ``∂J/∂q_k = J̇(q, e_k)`` exact (from
Pinocchio), and ``∂J_x/∂q_k = T⁻¹ ∂J/∂q_k + (∂T⁻¹/∂q_k) J`` where ``∂T⁻¹/∂q_k`` needs
``∂J_l⁻¹/∂φ_j`` (central differences of the closed-form 3×3 ``J_l⁻¹(φ)``, step
:data:`PHI_STEP`, truncation error below 1e-11 relative; the tests check the whole ``∂B/∂x``
against finite differences of ``B`` along the inverse kinematics) times
``∂φ/∂q = J_l⁻¹ J_ω``.

Inverse-kinematics branches
---------------------------
A 6-joint arm whose first three joints are a waist and two parallel joints (as in
:mod:`lyapforce.plant.robots`) and whose joints 4 and 5 have intersecting (or nearly
intersecting) axes — the UR5 (axes 4 ∩ 5 at its wrist-1 centre) and the Puma 560 (a
spherical wrist) — has up to eight IK solutions of a pose, named
``<shoulder>_<elbow>_<wrist>``:

* shoulder and elbow: the tests of :mod:`lyapforce.plant.robots` with the *wrist point*
  ``w`` (the point of axis 4 nearest axis 5) in place of the operational point — ``w`` is
  what joints 1–3 place, and its lateral offset from the waist axis is the arm plane's;
* wrist **noflip** when ``(a₄ × a₅) · a₆ > 0`` for the last three joint axes (unit, as the
  model orients them), **flip** when ``< 0``; ``= 0`` is the wrist singularity (axes 4
  and 6 parallel).

Another 6-joint model has the one branch ``single`` (the solution the IK finds).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lyapforce.catalogue import entry as builtin_entry
from lyapforce.errors import RobotModelError, SpecError
from lyapforce.plant import robots as _robots
from lyapforce.spec import (
    ARM6_BRANCHES,
    SINGLE_BRANCH,
    OperationalCoordinates,
    RobotSpec,
)

__all__ = [
    "Arm6",
    "OperationalState6",
    "left_jacobian",
    "left_jacobian_inv",
    "rotation_vector",
    "load_arm6",
    "ur5_arm6",
    "puma560_arm6",
    "panda_arm6",
    "load_urdf6",
    "PANDA6_LOCK",
    "PHI_STEP",
]

#: Central-difference step in φ for ∂J_l⁻¹/∂φ, rad.
PHI_STEP = 1e-5
_IK_MAX_ITER = 80
_IK_MAX_STEP = 0.5
_BRANCH_ATOL = 1e-9
_AXIS_ATOL = 1e-6
#: Panda made non-redundant: joint 3 (the upper-arm roll) locked at 0 rad, the fingers at 0 m.
PANDA6_LOCK = {"panda_joint3": 0.0, "panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}


def _pin():  # noqa: ANN202
    return _robots._pin()


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def left_jacobian(phi: Sequence[float] | np.ndarray) -> np.ndarray:
    """``J_l(φ)`` of SO(3): ``ω = J_l(φ) φ̇`` for ``R = exp([φ]×) R₀`` (``= Jexp3(φ)ᵀ``).

    Parameters
    ----------
    phi : (3,) array_like
        Rotation vector, rad.

    Returns
    -------
    (3, 3) ndarray
    """
    return np.array(_pin().Jexp3(np.asarray(phi, dtype=float))).T


def left_jacobian_inv(phi: Sequence[float] | np.ndarray) -> np.ndarray:
    r"""``J_l(φ)⁻¹ = I − ½[φ]× + (1/θ² − (1 + cos θ)/(2θ sin θ)) [φ]×²``, θ = ‖φ‖ < π.

    Parameters
    ----------
    phi : (3,) array_like
        Rotation vector, rad (‖φ‖ < π).

    Returns
    -------
    (3, 3) ndarray
    """
    p = np.asarray(phi, dtype=float)
    th = float(np.linalg.norm(p))
    S = _skew(p)
    if th < 1e-6:
        c = 1.0 / 12.0 + th * th / 720.0
    else:
        c = 1.0 / th**2 - (1.0 + math.cos(th)) / (2.0 * th * math.sin(th))
    return np.eye(3) - 0.5 * S + c * (S @ S)


def rotation_vector(R: np.ndarray) -> np.ndarray:
    """The rotation vector φ of ``R`` (``R = exp([φ]×)``, ‖φ‖ <= π).

    Parameters
    ----------
    R : (3, 3) array_like
        A rotation matrix.

    Returns
    -------
    (3,) ndarray
        φ, rad.
    """
    return np.array(_pin().log3(np.asarray(R, dtype=float)))


@dataclass(frozen=True, eq=False)
class OperationalState6:
    """6-DOF operational quantities at one configuration (module docstring).

    Attributes
    ----------
    x : (6,) ndarray
        ``(p, L·φ)``, m.
    B : (6, 6) ndarray
        ``T(x)ᵀ Λ(q) T(x)``, kg.
    Lambda : (6, 6) ndarray
        ``(J B_Q⁻¹ Jᵀ)⁻¹`` of the twist, kg and kg·m² blocks.
    g : (6,) ndarray
        ``J_x⁻ᵀ g_Q``, N.
    J : (6, 6) ndarray
        Geometric Jacobian (LOCAL_WORLD_ALIGNED, rows v, ω).
    Jx : (6, 6) ndarray
        ``∂x/∂q = T⁻¹ J``, m/rad.
    T : (6, 6) ndarray
        ``blockdiag(I₃, J_l(φ)/L)``.
    sigma_min : float
        Smallest singular value of ``J_x``, m/rad.
    """

    x: np.ndarray
    B: np.ndarray
    Lambda: np.ndarray
    g: np.ndarray
    J: np.ndarray
    Jx: np.ndarray
    T: np.ndarray
    sigma_min: float


class Arm6:
    """A non-redundant 6-joint arm in the coordinates ``x = (p, L·φ)`` (module docstring).

    Parameters
    ----------
    model : pinocchio.Model
        Six one-DOF joints.
    frame : str
        The tool frame (its origin is ``p``, its orientation ``R``).
    coordinates : OperationalCoordinates
        R₀ and L.
    name : str
        Model name.
    seeds : dict of str to list of (6,) arrays, optional
        Hand-set IK starts per branch.
    reference_q : (6,) array, optional
        A regular configuration (default 0 where the limits allow).
    description : str
        One line on what the model is.
    """

    nq = 6

    def __init__(
        self,
        model,  # noqa: ANN001 - pinocchio.Model
        frame: str,
        coordinates: OperationalCoordinates | None = None,
        *,
        name: str,
        seeds: dict[str, list[np.ndarray]] | None = None,
        reference_q: np.ndarray | None = None,
        description: str = "",
    ) -> None:
        pin = _pin()
        if model.nq != 6 or model.nv != 6 or any(model.joints[i].nq != 1 for i in range(1, model.njoints)):
            raise RobotModelError(f"{name}: a 6-DOF arm needs six one-DOF joints; the model has nq = {model.nq}.")
        if not model.existFrame(frame):
            names = sorted({f.name for f in model.frames if f.name != "universe"})
            raise RobotModelError(f"{name}: unknown operational frame {frame!r}; frames are: {', '.join(names)}.")
        self.model = model
        self.data = model.createData()
        self.frame = frame
        self.frame_id = model.getFrameId(frame)
        self.name = name
        self.description = description
        self.coordinates = coordinates or OperationalCoordinates()
        self.L = float(self.coordinates.length_scale)
        self.R0 = np.array(pin.exp3(np.asarray(self.coordinates.reference_orientation, dtype=float)))
        self.joint_names = tuple(model.names[i] for i in range(1, 7))
        self.q_lower = np.array(model.lowerPositionLimit, dtype=float)
        self.q_upper = np.array(model.upperPositionLimit, dtype=float)
        self._revolute = np.array(["R" in model.joints[i].shortname().replace("JointModel", "")
                                   for i in range(1, 7)])
        if reference_q is None:
            mid = np.where(np.isfinite(self.q_lower) & np.isfinite(self.q_upper), 0.5 * (self.q_lower + self.q_upper), 0.0)
            reference_q = np.where((self.q_lower <= 0) & (self.q_upper >= 0), 0.0, mid)
        self.reference_q = np.asarray(reference_q, dtype=float).copy()
        self._seeds = {k: [np.asarray(s, dtype=float) for s in v] for k, v in (seeds or {}).items()}
        self._lwa = pin.LOCAL_WORLD_ALIGNED
        self._kind: str | None = None
        self._grid: list[np.ndarray] | None = None

    def __repr__(self) -> str:
        return f"Arm6(name={self.name!r}, frame={self.frame!r}, L={self.L:g}, R0={self.coordinates.reference_orientation})"

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state.pop("data", None)
        state.pop("_lwa", None)
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self.data = self.model.createData()
        self._lwa = _pin().LOCAL_WORLD_ALIGNED

    def fingerprint(self) -> str:
        """SHA-256 of what the arm's B(x), IK and joint limits depend on: the whole serialised
        Pinocchio model, the tool frame, the name and description, the coordinates (R₀, L),
        the reference configuration and the IK seeds (the disk cache's key,
        :mod:`lyapforce.runtime.cache`)."""
        coords = np.asarray([*self.coordinates.reference_orientation, self.L], dtype=float).tobytes()
        return _robots.model_fingerprint(self.model, self.name, self.frame, self.description, self.reference_q,
                                         self._seeds, extra=coords)

    def with_coordinates(self, coordinates: OperationalCoordinates) -> Arm6:
        """The same arm in other coordinates (R₀, L)."""
        return Arm6(self.model, self.frame, coordinates, name=self.name, seeds=self._seeds,
                    reference_q=self.reference_q, description=self.description)

    # ------------------------------------------------------------------ kinematics
    def pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(p, R)`` of the tool frame at ``q``."""
        pin = _pin()
        pin.forwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        M = pin.updateFramePlacement(self.model, self.data, self.frame_id)
        return M.translation.copy(), M.rotation.copy()

    def x_of_pose(self, p: np.ndarray, R: np.ndarray) -> np.ndarray:
        """``x = (p, L·φ)`` with ``φ = log(R R₀ᵀ)``."""
        return np.concatenate([np.asarray(p, dtype=float), self.L * rotation_vector(R @ self.R0.T)])

    def coords(self, q: np.ndarray) -> np.ndarray:
        """``x = h(q) = (p, L·φ)``, m."""
        return self.x_of_pose(*self.pose(q))

    def pose_of_x(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(p, R)`` with ``R = exp([φ]×) R₀``, ``φ = x[3:]/L``."""
        x = np.asarray(x, dtype=float)
        return x[:3].copy(), np.array(_pin().exp3(x[3:] / self.L)) @ self.R0

    def T(self, x: np.ndarray) -> np.ndarray:
        """``T(x) = blockdiag(I₃, J_l(φ)/L)``: the twist ``ν = T(x) ẋ``."""
        out = np.eye(6)
        out[3:, 3:] = left_jacobian(np.asarray(x, dtype=float)[3:] / self.L) / self.L
        return out

    def T_inv(self, x: np.ndarray) -> np.ndarray:
        """``T(x)⁻¹ = blockdiag(I₃, L J_l(φ)⁻¹)``."""
        out = np.eye(6)
        out[3:, 3:] = self.L * left_jacobian_inv(np.asarray(x, dtype=float)[3:] / self.L)
        return out

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Geometric Jacobian of the tool frame, LOCAL_WORLD_ALIGNED (rows v, ω), 6×6."""
        return np.array(_pin().computeFrameJacobian(self.model, self.data, np.asarray(q, dtype=float),
                                                    self.frame_id, self._lwa))

    def jacobian_x(self, q: np.ndarray) -> np.ndarray:
        """``J_x = ∂x/∂q = T(x)⁻¹ J``, m/rad."""
        J = self.jacobian(q)
        x = self.x_of_pose(self.data.oMf[self.frame_id].translation, self.data.oMf[self.frame_id].rotation)
        return self.T_inv(x) @ J

    def sigma_min(self, q: np.ndarray) -> float:
        """Smallest singular value of ``J_x``, m/rad."""
        return float(np.linalg.svd(self.jacobian_x(q), compute_uv=False)[-1])

    # ------------------------------------------------------------------ dynamics
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """``B_Q(q)``, symmetric 6×6."""
        M = _pin().crba(self.model, self.data, np.asarray(q, dtype=float))
        return np.triu(M) + np.triu(M, 1).T

    def coriolis_matrix(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """``C_Q(q, q̇)`` in Christoffel form."""
        return np.array(_pin().computeCoriolisMatrix(self.model, self.data, np.asarray(q, dtype=float),
                                                     np.asarray(qd, dtype=float)))

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """``g_Q(q)``, N·m."""
        return np.array(_pin().computeGeneralizedGravity(self.model, self.data, np.asarray(q, dtype=float)))

    def jacobian_dot(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """``J̇(q, q̇)`` of :meth:`jacobian`."""
        pin = _pin()
        pin.computeJointJacobiansTimeVariation(self.model, self.data, np.asarray(q, dtype=float),
                                               np.asarray(qd, dtype=float))
        pin.updateFramePlacement(self.model, self.data, self.frame_id)
        return np.array(pin.getFrameJacobianTimeVariation(self.model, self.data, self.frame_id, self._lwa))

    def jacobian_x_dot_qd(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """``J̇_x q̇``, m/s²: the part of ``ẍ = J_x q̈ + J̇_x q̇`` that is not ``J_x q̈``.

        With ``J_x = T(x)⁻¹ J``: ``J̇_x q̇ = T⁻¹ J̇ q̇ + (d/dt T⁻¹) J q̇``, where ``d/dt T⁻¹ =
        blockdiag(0, L Σ_j ∂(J_l⁻¹)/∂φ_j φ̇_j)`` and ``φ̇ = (J_x q̇)[3:] / L`` (the derivative of
        ``J_l⁻¹`` by central differences of its closed form, as for ∂B/∂x).

        Parameters
        ----------
        q, qd : (6,) array
            Joint angles (rad) and speeds (rad/s).

        Returns
        -------
        (6,) ndarray
        """
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        J = self.jacobian(q)
        x = self.x_of_pose(self.data.oMf[self.frame_id].translation, self.data.oMf[self.frame_id].rotation)
        Tinv = self.T_inv(x)
        nu = J @ qd
        phid = (Tinv @ nu)[3:] / self.L
        out = Tinv @ (self.jacobian_dot(q, qd) @ qd)
        d = self._dTinv_dphi(x[3:] / self.L)
        out[3:] += self.L * np.einsum("jab,j,b->a", d, phid, nu[3:])
        return out

    def nonlinear_effects(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """``b_Q = C_Q(q, q̇) q̇ + g_Q(q)``, N·m (Pinocchio's ``nonLinearEffects``)."""
        return np.array(_pin().nonLinearEffects(self.model, self.data, np.asarray(q, dtype=float),
                                                np.asarray(qd, dtype=float)))

    def inertias_x(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``B(x)`` and ``ẋ = J_x q̇`` along a run: stacks (N, 6, 6) kg and (N, 6) m/s.

        ``B = J_x⁻ᵀ B_Q J_x⁻¹`` (= ``T(x)ᵀ Λ T(x)`` of :meth:`operational`, since
        ``J_x = T⁻¹ J``), one Jacobian and one ``crba`` per row, the rest batched (V(t) of a
        run; :meth:`operational` per row is several times slower).

        Parameters
        ----------
        q, qd : (N, 6) arrays
            Joint angles (rad) and speeds (rad/s).
        """
        q, qd = np.atleast_2d(np.asarray(q, dtype=float)), np.atleast_2d(np.asarray(qd, dtype=float))
        Jx = np.stack([self.jacobian_x(qi) for qi in q])
        M = _robots.crba_stack(self.model, self.data, q)
        Jinv = np.linalg.inv(Jx)
        B = np.einsum("nji,njk,nkl->nil", Jinv, M, Jinv)
        return 0.5 * (B + np.swapaxes(B, 1, 2)), np.einsum("nij,nj->ni", Jx, qd)

    def operational(self, q: np.ndarray) -> OperationalState6:
        """``x``, ``B``, ``Λ``, ``g``, ``J``, ``J_x``, ``T`` and σ_min(J_x) at ``q``.

        Raises
        ------
        RobotModelError
            At a singular configuration (``J`` not invertible).
        """
        q = np.asarray(q, dtype=float)
        J = self.jacobian(q)
        x = self.x_of_pose(self.data.oMf[self.frame_id].translation, self.data.oMf[self.frame_id].rotation)
        Jx = self.T_inv(x) @ J
        sv = np.linalg.svd(Jx, compute_uv=False)
        if sv[-1] <= 1e-12 * max(sv[0], 1.0):
            raise RobotModelError(f"{self.name}: singular configuration q = {q.tolist()}: J is not invertible.")
        BQ = self.mass_matrix(q)
        Lam = np.linalg.inv(J @ np.linalg.solve(BQ, J.T))
        Lam = 0.5 * (Lam + Lam.T)
        T = self.T(x)
        B = T.T @ Lam @ T
        B = 0.5 * (B + B.T)
        g = np.linalg.solve(Jx.T, self.gravity(q))
        return OperationalState6(x=x, B=B, Lambda=Lam, g=g, J=J, Jx=Jx, T=T, sigma_min=float(sv[-1]))

    def _dTinv_dphi(self, phi: np.ndarray) -> np.ndarray:
        """``[j] = ∂(J_l⁻¹)/∂φ_j`` (3, 3, 3), central differences of the closed form."""
        h = PHI_STEP
        out = np.empty((3, 3, 3))
        for j in range(3):
            e = np.zeros(3)
            e[j] = h
            out[j] = (left_jacobian_inv(phi + e) - left_jacobian_inv(phi - e)) / (2 * h)
        return out

    def _point_data(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(J_x, J_x⁻¹, B, ∂B/∂x, ∂J_x/∂x)`` at ``q`` (``[i]``: derivative along x_i)."""
        q = np.asarray(q, dtype=float)
        J = self.jacobian(q)
        M = self.data.oMf[self.frame_id]
        x = self.x_of_pose(M.translation, M.rotation)
        phi = x[3:] / self.L
        Li = left_jacobian_inv(phi)
        Tinv = np.eye(6)
        Tinv[3:, 3:] = self.L * Li
        Jx = Tinv @ J
        Jxinv = np.linalg.inv(Jx)
        BQ = self.mass_matrix(q)
        B = Jxinv.T @ BQ @ Jxinv
        B = 0.5 * (B + B.T)
        dJq, dMq = _robots.velocity_linear_derivatives(self, q, 6)
        # ∂φ/∂q = J_l⁻¹ J_ω; ∂T⁻¹/∂q_k = blockdiag(0, L Σ_j ∂J_l⁻¹/∂φ_j ∂φ_j/∂q_k)
        dphi_dq = Li @ J[3:]
        dLi = self._dTinv_dphi(phi)
        dTq = np.einsum("jab,jk->kab", dLi, dphi_dq) * self.L
        dJxq = np.einsum("ab,kbc->kac", Tinv, dJq)
        dJxq[:, 3:, :] += np.einsum("kab,bc->kac", dTq, J[3:])
        dJx = np.einsum("kab,ki->iab", dJxq, Jxinv)
        dMx = np.einsum("kab,ki->iab", dMq, Jxinv)
        Tm = Jxinv.T @ dMx @ Jxinv
        K = B @ dJx @ Jxinv
        dB = Tm - K - np.transpose(K, (0, 2, 1))
        dB = 0.5 * (dB + np.transpose(dB, (0, 2, 1)))
        return Jx, Jxinv, B, dB, dJx

    def dB_dx(self, q: np.ndarray) -> np.ndarray:
        """``∂B/∂x_i`` at ``q``, stacked (6, 6, 6) with ``[i] = ∂B/∂x_i``, kg/m."""
        return self._point_data(q)[3]

    def joint_torque(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``τ = J_xᵀ u`` (3d)."""
        return self.jacobian_x(q).T @ np.asarray(u, dtype=float)

    # ------------------------------------------------------------------ branches
    def _axes(self, q: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]] | None:
        pin = _pin()
        pin.computeJointJacobians(self.model, self.data, np.asarray(q, dtype=float))
        axes = [np.array(self.data.J[3:, k]) for k in range(6)]
        if any(abs(float(np.linalg.norm(a)) - 1.0) > _AXIS_ATOL for a in axes):
            return None
        origins = [self.data.oMi[k + 1].translation.copy() for k in range(6)]
        return axes, origins

    @staticmethod
    def _nearest_on_first(o1: np.ndarray, a1: np.ndarray, o2: np.ndarray, a2: np.ndarray) -> np.ndarray:
        """The point of line (o1, a1) nearest line (o2, a2) (o1 for parallel lines)."""
        b = float(a1 @ a2)
        d = o1 - o2
        den = 1.0 - b * b
        if den < 1e-12:
            return o1.copy()
        t = (b * float(a2 @ d) - float(a1 @ d)) / den
        return o1 + t * a1

    @property
    def branch_names(self) -> tuple[str, ...]:
        """``ARM6_BRANCHES`` for a waist, two parallel joints and a wrist; else ``("single",)``."""
        if self._kind is None:
            self._kind = self._structure()
        return ARM6_BRANCHES if self._kind == "arm" else (SINGLE_BRANCH,)

    def _structure(self) -> str:
        if not np.all(self._revolute):
            return "single"
        geo = self._axes(self.reference_q)
        if geo is None:
            return "single"
        a, o = geo
        if abs(a[0][2]) <= _AXIS_ATOL or abs(float(a[0] @ a[1])) > _AXIS_ATOL or np.linalg.norm(np.cross(a[1], a[2])) > _AXIS_ATOL:
            return "single"
        w = self._nearest_on_first(o[3], a[3], o[4], a[4])
        c1 = o[0]
        if abs(float((w - c1) @ a[1])) <= 1e-6:
            return "single"  # no lateral offset: no left and right (not a built-in here)
        return "arm"

    def branch_tests(self, q: np.ndarray) -> tuple[float, float, float]:
        """``(shoulder, elbow, wrist)`` signed tests at ``q`` (module docstring); nan for ``single``.

        ``shoulder`` is ``a₁·(r × o)`` (m²; > 0: left), ``elbow`` the height of the elbow
        axis above the shoulder–wrist-point line in the arm plane (m; > 0: up), ``wrist``
        ``(a₄ × a₅)·a₆`` (> 0: noflip).
        """
        if self.branch_names == (SINGLE_BRANCH,):
            return math.nan, math.nan, math.nan
        a, o = self._axes(q)  # type: ignore[misc]
        # plain float arithmetic on 3-vectors: numpy's per-call overhead dominates here
        a1 = a[0].tolist() if a[0][2] > 0 else (-a[0]).tolist()
        a2 = a[1].tolist()
        c1, s, e = o[0].tolist(), o[1].tolist(), o[2].tolist()
        p = self._nearest_on_first(o[3], a[3], o[4], a[4]).tolist()  # the wrist point w

        def dot(u: list[float], v: list[float]) -> float:
            return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]

        def cross(u: list[float], v: list[float]) -> list[float]:
            return [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]

        def sub(u: list[float], v: list[float]) -> list[float]:
            return [u[0] - v[0], u[1] - v[1], u[2] - v[2]]

        def axpy(t: float, u: list[float], v: list[float]) -> list[float]:  # v + t u
            return [v[0] + t * u[0], v[1] + t * u[1], v[2] + t * u[2]]

        pc = sub(p, c1)
        r = axpy(-dot(pc, a1), a1, pc)
        off = [dot(pc, a2) * c for c in a2]
        shoulder = dot(a1, cross(r, off))
        sp = axpy(-dot(sub(s, p), a2), a2, s)
        ep = axpy(-dot(sub(e, p), a2), a2, e)
        d = sub(p, sp)
        nd = math.sqrt(dot(d, d))
        elbow = 0.0
        if nd > _BRANCH_ATOL:
            d = [c / nd for c in d]
            up = axpy(-dot(a1, d), d, a1)
            nu = math.sqrt(dot(up, up))
            if nu > _BRANCH_ATOL:
                elbow = dot(sub(ep, sp), up) / nu
        wrist = dot(cross(a[3].tolist(), a[4].tolist()), a[5].tolist())
        return shoulder, elbow, wrist

    def branch_of(self, q: np.ndarray) -> str | None:
        """The branch ``q`` lies on; None on a boundary (shoulder, elbow or wrist singularity)."""
        names = self.branch_names
        if names == (SINGLE_BRANCH,):
            return SINGLE_BRANCH
        sh, el, wr = self.branch_tests(q)
        if min(abs(sh), abs(el), abs(wr)) < _BRANCH_ATOL:
            return None
        return names[(0 if sh > 0 else 4) + (0 if el > 0 else 2) + (0 if wr > 0 else 1)]

    # ------------------------------------------------------------------ inverse kinematics
    def _wrap(self, q: np.ndarray) -> np.ndarray | None:
        """Shift revolute angles by multiples of 2π into the limits; None if impossible."""
        return _robots.wrap_into_limits(q, self.q_lower, self.q_upper, self._revolute)

    def _newton(self, p_t: np.ndarray, R_t: np.ndarray, q0: np.ndarray) -> np.ndarray | None:
        """Damped Newton on the pose error ``(p_t − p, log(R_t Rᵀ))`` with the geometric J."""
        pin = _pin()

        def residual(qq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            # R_t = exp([e_ω]×) R: a small rotation δ = J_ω dq applied to R (base axes) meets
            # R_t for δ = e_ω, so the Newton step solves J dq = (e_p, e_ω)
            J = np.array(pin.computeFrameJacobian(self.model, self.data, qq, self.frame_id, self._lwa))
            M = self.data.oMf[self.frame_id]
            return np.concatenate([p_t - M.translation, np.array(pin.log3(R_t @ M.rotation.T))]), J

        return _robots.damped_newton(residual, q0, max_iter=_IK_MAX_ITER, max_step=_IK_MAX_STEP)

    def _seed_grid(self) -> list[np.ndarray]:
        if self._grid is None:
            axes = []
            counts = (6, 6, 4, 4, 2, 1)
            for i, (lo, hi, n) in enumerate(zip(self.q_lower, self.q_upper, counts, strict=True)):
                lo_, hi_ = max(lo, -math.pi), min(hi, math.pi)
                if i == 4:
                    axes.append(np.array([lo_ + 0.25 * (hi_ - lo_), lo_ + 0.75 * (hi_ - lo_)]))
                elif n == 1:
                    axes.append(np.array([0.5 * (lo_ + hi_)]))
                else:
                    axes.append(lo_ + (hi_ - lo_) * (np.arange(n) + 0.5) / n)
            self._grid = [np.array(c) for c in itertools.product(*axes)]
        return self._grid

    def branch_seeds(self, branch: str | None) -> list[np.ndarray]:
        """Hand-set seeds of ``branch`` (None: all), the reference pose, then a grid."""
        own = self._seeds.get(branch, []) if branch is not None else [s for v in self._seeds.values() for s in v]
        return [s.copy() for s in own] + [self.reference_q.copy()] + self._seed_grid()

    def _target(self, x: Sequence[float] | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x = np.asarray(x, dtype=float)
        if x.shape != (6,) or not np.all(np.isfinite(x)):
            raise RobotModelError(f"x: expected six finite numbers (p, L·φ), got {np.asarray(x).tolist()}.")
        if np.linalg.norm(x[3:]) / self.L >= math.pi:
            raise RobotModelError(f"x: |φ| = {np.linalg.norm(x[3:]) / self.L:.6g} rad >= π; the coordinates are "
                                  "defined for ‖φ‖ < π.")
        p, R = self.pose_of_x(x)
        return x, p, R

    def ik_solutions(self, x: Sequence[float] | np.ndarray) -> dict[str, np.ndarray]:
        """Every IK solution of the pose ``x`` that the seeds find, one per branch."""
        _x, p, R = self._target(x)
        return _robots.solutions_by_branch(self, lambda seed: self._newton(p, R, seed))

    def ik(self, x: Sequence[float] | np.ndarray, *, branch: str | None = None,
           q_guess: np.ndarray | None = None) -> np.ndarray:
        """Joint configuration at pose ``x = (p, L·φ)`` on ``branch`` (None: any).

        Raises
        ------
        RobotModelError
            If the pose is unreachable on that branch within the joint limits.
        """
        _x, p, R = self._target(x)
        if branch is not None and branch not in self.branch_names:
            raise RobotModelError(f"{self.name} with six joints has no inverse-kinematics branch {branch!r}; its "
                                  f"branches are {', '.join(self.branch_names)}.")
        seeds = ([] if q_guess is None else [np.asarray(q_guess, dtype=float)])
        for s in itertools.chain(seeds, (s for s in self.branch_seeds(branch))):
            q = self._newton(p, R, s)
            q = None if q is None else self._wrap(q)
            if q is not None and (branch is None or branch == SINGLE_BRANCH or self.branch_of(q) == branch):
                return q
        raise RobotModelError(
            f"{self.name}: pose p = {np.round(p, 6).tolist()} m, φ = {np.round(x[3:] / self.L, 6).tolist()} rad "
            "is unreachable" + ("" if branch is None else f" on the {branch!r} branch") + " within the joint limits."
        )


# --------------------------------------------------------------------------- builders
def ur5_arm6(frame: str = "tool0", coordinates: OperationalCoordinates | None = None) -> Arm6:
    """Universal Robots UR5 (example-robot-data ``ur5_robot.urdf``), all six joints active.

    Operational frame ``tool0``: ``p`` its origin, ``R`` its orientation. Eight IK branches
    (module docstring) in front of the base.

    Parameters
    ----------
    frame : str
        The tool frame (its origin is p, its orientation R).
    coordinates : OperationalCoordinates, optional
        R₀ and L (default R₀ = I, L = 0.1 m).

    Returns
    -------
    Arm6
    """
    path = _robots.example_robot_data_dir() / "ur_description" / "urdf" / "ur5_robot.urdf"
    model = _robots._build_urdf_model(path)
    return Arm6(model, frame, coordinates, name="ur5",
                reference_q=np.array([-0.45, -1.2, 1.9, -2.2, -1.57, 0.0]),
                description=f"UR5 (example-robot-data), all six joints, tool frame {frame}")


def puma560_arm6(frame: str = "link6", coordinates: OperationalCoordinates | None = None,
                 *, armature: bool = True) -> Arm6:
    """Unimation Puma 560, all six joints (parameters of :func:`lyapforce.plant.robots.puma560`).

    Tool frame ``link6`` (DH frame 6, whose origin is the wrist centre: the published model
    has no tool offset). Base frame: DH frame 0 at the shoulder.

    Parameters
    ----------
    frame : str
        The tool frame (its origin is p, its orientation R).
    coordinates : OperationalCoordinates, optional
        R₀ and L (default R₀ = I, L = 0.1 m).
    armature : bool
        Include the published motor armature (rotor inertia) in the model.

    Returns
    -------
    Arm6
    """
    model = _robots._puma560_full_model(armature=armature)
    return Arm6(model, frame, coordinates, name="puma560",
                reference_q=np.array([0.4, 1.4, -3.6, 0.3, 0.8, 0.2]),
                description=f"Puma 560 (Corke & Armstrong-Hélouvry 1994 parameters), all six joints, tool frame {frame}")


def load_urdf6(path: str | Path, frame: str, lock: Sequence[str] = (), lock_values: Sequence[float] = (),
               coordinates: OperationalCoordinates | None = None, *, name: str | None = None) -> Arm6:
    """A 6-joint arm from a URDF, with ``lock`` joints fixed at ``lock_values``.

    Parameters
    ----------
    path : str or Path
        The URDF file.
    frame : str
        The tool frame.
    lock : sequence of str
        Joints to fix.
    lock_values : sequence of float
        Their values (rad or m; default 0).
    coordinates : OperationalCoordinates, optional
        R₀ and L.
    name : str, optional
        Model name (default: the file's stem).

    Returns
    -------
    Arm6

    Raises
    ------
    SpecError
        ``robot.lock``, when the model does not reduce to six one-DOF joints, saying how many
        more joints to lock (a redundant arm as such is refused: the paper's model needs
        m = n, its B a true inertia of Lagrangian coordinates).
    """
    p = Path(path)
    nm = name or p.stem
    model = _robots._build_urdf_model(p)
    reduced = _robots._reduce(model, lock, lock_values, name=nm)
    free = reduced.nv
    if free != 6 or reduced.nq != 6:
        joints = [reduced.names[i] for i in range(1, reduced.njoints)]
        if free > 6:
            what = (f"lock {free - 6} more of {', '.join(joints)} (robot.lock, with robot.lock_values): the "
                    "paper's model needs m = n = 6, so a redundant arm is refused as such")
        else:
            what = f"lock fewer joints ({free} left: {', '.join(joints)}), or use dof = 3 for a positioning arm"
        raise SpecError("robot.lock", f"{nm} has {free} free joints after locking {list(lock)}; a 6-DOF arm "
                                      f"needs exactly six one-DOF joints: {what}.")
    return Arm6(reduced, frame, coordinates, name=nm, description=f"URDF {p.name}, locked {list(lock)}")


def load_arm6(spec: RobotSpec, coordinates: OperationalCoordinates | None = None) -> Arm6:
    """The 6-joint arm a :class:`~lyapforce.spec.RobotSpec` with ``dof = 6`` names.

    Parameters
    ----------
    spec : RobotSpec
        A built-in offering six joints (its entry's 6-joint builder is called with ``frame``
        or the default tool frame) or ``urdf`` (``urdf``, ``frame``, ``lock``).
    coordinates : OperationalCoordinates, optional
        R₀ and L (default R₀ = I, L = 0.1 m).
    """
    if spec.dof != 6:
        raise RobotModelError(f"load_arm6 builds 6-joint models; robot.dof = {spec.dof} is built by load_robot.")
    if spec.payload:
        raise SpecError("robot.payload", "a payload on the 6-joint model is not supported yet; give 0.")
    known = builtin_entry(spec.name)
    if known is not None:
        build = globals()[known.builder(6)]
        if spec.frame is None:
            return build(coordinates=coordinates)
        return build(spec.frame, coordinates=coordinates)
    return load_urdf6(spec.urdf or "", spec.frame or "", spec.lock, spec.lock_values, coordinates)


def panda_arm6(frame: str = "panda_hand_tcp", coordinates: OperationalCoordinates | None = None) -> Arm6:
    """Franka Emika Panda (example-robot-data ``panda.urdf``) made non-redundant: six joints.

    The Panda has seven joints; the paper's model needs m = n = 6, so ``panda_joint3`` (the
    upper-arm roll) is locked at 0 rad and the fingers at 0 m (:data:`PANDA6_LOCK`). The
    remaining joints 1, 2, 4, 5, 6, 7 have no lateral shoulder offset, so the model has the one
    branch ``single`` (the solution the IK finds from the reference pose, Franka's "ready"
    pose with joint 3 at 0).

    Parameters
    ----------
    frame : str
        The tool frame (its origin is p, its orientation R).
    coordinates : OperationalCoordinates, optional
        R₀ and L (default R₀ = I, L = 0.1 m).

    Returns
    -------
    Arm6
    """
    path = _robots.example_robot_data_dir() / "panda_description" / "urdf" / "panda.urdf"
    model = _robots._build_urdf_model(path)
    reduced = _robots._reduce(model, tuple(PANDA6_LOCK), tuple(PANDA6_LOCK.values()), name="panda")
    return Arm6(reduced, frame, coordinates, name="panda",
                reference_q=np.array([0.0, -0.785, -2.356, 0.0, 1.571, 0.785]),
                description=f"Franka Panda (example-robot-data), joint 3 locked at 0 rad, fingers at 0 m, tool frame {frame}")
