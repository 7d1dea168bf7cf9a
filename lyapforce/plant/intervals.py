r"""Ball-arithmetic kinematics and dynamics of a 3-joint arm, for :mod:`lyapforce.plant.proof`.

Everything here is evaluated with python-flint's ``arb`` balls (midpoint, radius, outward
rounding in every operation), so that each result encloses the exact value for *every*
joint configuration in the input box. The arm is described by the Pinocchio model's own
parameters (:class:`Chain`: joint placements, axes, link inertias, armature, operational
frame), so any model that :class:`lyapforce.plant.robots.PinocchioRobot` accepts can be enclosed.

With ``z_k`` the world axis and ``o_k`` the world origin of joint ``k``, ``p`` the
operational point and ``c_j`` the centre of mass of body ``j``:

.. math::

    J_{:,k} = z_k \times (p - o_k) \ \text{(revolute)},\qquad J_{:,k} = z_k \ \text{(prismatic)},

    B_Q = \sum_j m_j J_{v,j}^T J_{v,j} + J_{\omega,j}^T R_j I_j R_j^T J_{\omega,j}
          + \operatorname{diag}(\text{armature}),

the velocity Jacobians of body ``j`` taken over the joints that support it. A point or
vector attached to body ``j`` moves with ``q_k`` (``k`` supporting ``j``) by
``∂a/∂q_k = z_k × (a − o_k)`` (point), ``z_k × a`` (vector) for a revolute joint and
``z_k`` (point), 0 (vector) for a prismatic one; ``∂J/∂q`` and ``∂B_Q/∂q`` follow by the
product rule. The same formulas evaluated in floating point are checked against
Pinocchio's ``computeFrameJacobian``, ``getFrameJacobianTimeVariation``, ``crba`` and
``computeCoriolisMatrix`` in the tests.

The evaluator is written once for any number type with ``+``, ``−``, ``×`` and ``sin_cos``:
arb balls (enclosures over a box, or at a point), :class:`DNum` jets (derivatives), and
:class:`QMat` second-order Taylor forms over a joint box, in which :mod:`lyapforce.plant.proof`
runs the whole computation so that dependent quantities stay correlated.

For second-order forms of an all-revolute chain (the proof's hot path), a second evaluator
(``ChainEvaluator._evaluate_forms``) computes the same functions in whole-matrix products of
forms instead of entry by entry: cross products as products with skew forms, ``∂J/∂q`` and
``∂B_Q/∂q`` rearranged by exact identities (the Jacobi identity of the cross product, the
skew-symmetry of ``[z]_×`` and the symmetry of ``R I Rᵀ``). Every operation is still one
of :class:`QMat`'s, i.e. python-flint ball arithmetic; the entry-by-entry evaluation stays
as the reference (``evaluate(..., reference=True)``, ``ChainEvaluator(matrix_level=False)``)
that the tests compare it with.

Last, the enclosures the proof's search bounds each box with: eigenvalues of ball matrices
(Weyl, Sylvester, scaled Gershgorin in the midpoint's eigenvectors, the pencil test for
λ(B)), a lower bound of σ_min(J), and upper bounds of φ (Frobenius, and the covering of the
sphere); :mod:`lyapforce.plant.proof` (step 3 of its docstring) states the mathematics.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from flint import arb, arb_mat

from lyapforce.errors import RobotModelError
from lyapforce.plant.bounds import phi_unit

__all__ = [
    "Chain", "chain_from_pinocchio", "ChainEvaluator", "Kinematics", "ToolKinematics", "DNum", "DMat", "jet",
    "QMat", "qmat_of_batch",
]

Vec = list  # a list of three arb balls


# --------------------------------------------------------------------------- rounding
def up(x: arb) -> float:
    """A float >= every point of the ball ``x`` (+inf when ``x`` is not finite)."""
    if not x.is_finite():
        return math.inf
    u = x.upper()
    f = float(u.mid()) + 2.0 * float(u.rad())
    while not (arb(f) >= u):
        f = math.nextafter(f, math.inf)
    return f


def down(x: arb) -> float:
    """A float <= every point of the ball ``x`` (-inf when ``x`` is not finite)."""
    return -up(-x)


def hull(lo: float, hi: float) -> arb:
    """The smallest ball this module builds that contains the interval ``[lo, hi]``."""
    return arb(lo).union(arb(hi))


# --------------------------------------------------------------------------- small algebra
def _cross(a: Vec, b: Vec) -> Vec:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _sub(a: Vec, b: Vec) -> Vec:
    return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]


def _add(a: Vec, b: Vec) -> Vec:
    return [a[0] + b[0], a[1] + b[1], a[2] + b[2]]


def _matvec(R: arb_mat, v: Vec) -> Vec:
    return [R[i, 0] * v[0] + R[i, 1] * v[1] + R[i, 2] * v[2] for i in range(3)]


def _cols(cols: list[Vec]) -> arb_mat:
    """3×n matrix whose columns are ``cols``."""
    return _entries_matrix([[c[i] for c in cols] for i in range(3)])


def _skew(z: Vec) -> arb_mat:
    zero = arb(0)
    return _entries_matrix([[zero, -z[2], z[1]], [z[2], zero, -z[0]], [-z[1], z[0], zero]])



_ZERO: Vec = [arb(0), arb(0), arb(0)]  # shared: vectors are never modified in place


def _zero() -> Vec:
    return _ZERO


# --------------------------------------------------------------------------- first-order jets
class DNum:
    """A ball with its partial derivatives (forward mode, ``∂/∂q_0..n-1``), all arb balls.

    Evaluating the kinematics with jets over a joint box encloses the derivatives of every
    output over the box, which the proof uses for mean-value forms.
    """

    __slots__ = ("v", "d")

    def __init__(self, v: arb, d: list) -> None:
        self.v = v
        self.d = d

    def __add__(self, o):  # noqa: ANN001, ANN204
        if isinstance(o, DNum):
            return DNum(self.v + o.v, [a + b for a, b in zip(self.d, o.d, strict=True)])
        if isinstance(o, (DMat, arb_mat)):
            return NotImplemented
        return DNum(self.v + o, self.d)

    __radd__ = __add__

    def __neg__(self):  # noqa: ANN204
        return DNum(-self.v, [-a for a in self.d])

    def __sub__(self, o):  # noqa: ANN001, ANN204
        if isinstance(o, DNum):
            return DNum(self.v - o.v, [a - b for a, b in zip(self.d, o.d, strict=True)])
        return DNum(self.v - o, self.d)

    def __rsub__(self, o):  # noqa: ANN001, ANN204
        return DNum(o - self.v, [-a for a in self.d])

    def __mul__(self, o):  # noqa: ANN001, ANN204
        if isinstance(o, DNum):
            return DNum(self.v * o.v, [a * o.v + self.v * b for a, b in zip(self.d, o.d, strict=True)])
        if isinstance(o, (DMat, arb_mat)):
            return NotImplemented
        return DNum(self.v * o, [a * o for a in self.d])

    def __rmul__(self, o):  # noqa: ANN001, ANN204
        if isinstance(o, arb_mat):
            return DMat(o * self.v, [o * a for a in self.d])
        return DNum(self.v * o, [a * o for a in self.d])

    def sin_cos(self) -> tuple[DNum, DNum]:
        s, c = self.v.sin_cos()
        return DNum(s, [c * a for a in self.d]), DNum(c, [-(s * a) for a in self.d])


class DMat:
    """An arb ball matrix with its partial derivatives (see :class:`DNum`)."""

    __slots__ = ("v", "d")

    def __init__(self, v: arb_mat, d: list) -> None:
        self.v = v
        self.d = d

    def nrows(self) -> int:
        return self.v.nrows()

    def ncols(self) -> int:
        return self.v.ncols()

    def __getitem__(self, ij):  # noqa: ANN001, ANN204
        return DNum(self.v[ij], [a[ij] for a in self.d])

    def __setitem__(self, ij, x) -> None:  # noqa: ANN001
        if isinstance(x, DNum):
            self.v[ij] = x.v
            for a, b in zip(self.d, x.d, strict=True):
                a[ij] = b
        else:
            self.v[ij] = x
            for a in self.d:
                a[ij] = 0

    def __add__(self, o):  # noqa: ANN001, ANN204
        if isinstance(o, DMat):
            return DMat(self.v + o.v, [a + b for a, b in zip(self.d, o.d, strict=True)])
        return DMat(self.v + o, [a for a in self.d])

    __radd__ = __add__

    def __neg__(self):  # noqa: ANN204
        return DMat(-self.v, [-a for a in self.d])

    def __sub__(self, o):  # noqa: ANN001, ANN204
        if isinstance(o, DMat):
            return DMat(self.v - o.v, [a - b for a, b in zip(self.d, o.d, strict=True)])
        return DMat(self.v - o, [a for a in self.d])

    def __rsub__(self, o):  # noqa: ANN001, ANN204
        return DMat(o - self.v, [-a for a in self.d])

    def __mul__(self, o):  # noqa: ANN001, ANN204
        if isinstance(o, DMat):
            return DMat(self.v * o.v, [a * o.v + self.v * b for a, b in zip(self.d, o.d, strict=True)])
        if isinstance(o, DNum):
            return DMat(self.v * o.v, [a * o.v + self.v * b for a, b in zip(self.d, o.d, strict=True)])
        return DMat(self.v * o, [a * o for a in self.d])

    def __rmul__(self, o):  # noqa: ANN001, ANN204
        if isinstance(o, DNum):
            return DMat(self.v * o.v, [a * o.v + self.v * b for a, b in zip(self.d, o.d, strict=True)])
        return DMat(o * self.v, [o * a for a in self.d])

    def transpose(self) -> DMat:
        return DMat(self.v.transpose(), [a.transpose() for a in self.d])

    def inv(self) -> DMat:
        """Inverse; ``∂(A⁻¹) = −A⁻¹ ∂A A⁻¹``. Raises ZeroDivisionError like ``arb_mat.inv``."""
        vi = self.v.inv()
        return DMat(vi, [-(vi * a * vi) for a in self.d])


def jet(Q: list) -> list[DNum]:
    """The joint box ``Q`` (n arb) as jets with unit partials.

    Parameters
    ----------
    Q : list of arb
        The n joint intervals.

    Returns
    -------
    list of DNum
        Each joint with its value and the unit partials of the n joints.
    """
    n = len(Q)
    return [DNum(Q[i], [arb(1) if k == i else arb(0) for k in range(n)]) for i in range(n)]


def _entries_matrix(rows: list[list]):  # noqa: ANN202 - arb_mat or DMat
    """An arb_mat from arb entries, or a DMat when some entry is a jet."""
    try:  # arb entries, the common case: no scan of the entries for jets
        return arb_mat(rows)
    except TypeError:  # "cannot create arb from type DNum"
        if any(isinstance(x, QMat) for row in rows for x in row):
            return _qmat_from_entries(rows)
        if not any(isinstance(x, DNum) for row in rows for x in row):
            raise
    v = arb_mat([[x.v if isinstance(x, DNum) else x for x in row] for row in rows])
    nd = next(len(x.d) for row in rows for x in row if isinstance(x, DNum))
    d = [
        arb_mat([[x.d[k] if isinstance(x, DNum) else arb(0) for x in row] for row in rows])
        for k in range(nd)
    ]
    return DMat(v, d)


# --------------------------------------------------------------------------- the chain
@dataclass(frozen=True, eq=False)
class Chain:
    """The parameters of an n-joint Pinocchio model that its kinematics and ``B_Q`` need.

    Attributes
    ----------
    parent : tuple of int
        Parent joint index (0 to n-1) of each joint, -1 for the base.
    R_place, p_place : tuple of (3, 3) / (3,) ndarray
        Placement of each joint frame in its parent's frame (``model.jointPlacements``).
    axis : tuple of (3,) ndarray
        Unit axis of each joint in its own frame.
    revolute : tuple of bool
        Revolute (True) or prismatic (False).
    mass, lever, inertia : per joint
        Body mass (kg), centre of mass in the joint frame (m), rotational inertia about the
        centre of mass in the joint frame (kg m²), as in ``model.inertias``.
    armature : (n,) ndarray
        Rotor inertia added to the diagonal of ``B_Q`` (kg m² or kg).
    frame_joint : int
        Joint (0 to n-1) carrying the operational frame.
    p_frame : (3,) ndarray
        Origin of the operational frame in that joint's frame, m.
    R_frame : (3, 3) ndarray, optional
        Orientation of the operational frame in that joint's frame (None: not read; the
        orientation, :meth:`ChainEvaluator.tool`, needs it).
    """

    parent: tuple[int, ...]
    R_place: tuple[np.ndarray, ...]
    p_place: tuple[np.ndarray, ...]
    axis: tuple[np.ndarray, ...]
    revolute: tuple[bool, ...]
    mass: tuple[float, ...]
    lever: tuple[np.ndarray, ...]
    inertia: tuple[np.ndarray, ...]
    armature: np.ndarray
    frame_joint: int
    p_frame: np.ndarray
    R_frame: np.ndarray | None = None

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.parent)

    def support(self, j: int) -> tuple[int, ...]:
        """Joints that move body ``j`` (its ancestors and itself), base first."""
        out = []
        while j >= 0:
            out.append(j)
            j = self.parent[j]
        return tuple(reversed(out))


def chain_from_pinocchio(model, frame_id: int) -> Chain:  # noqa: ANN001 - pinocchio.Model
    """Read a :class:`Chain` from an n-joint Pinocchio model and its operational frame.

    Parameters
    ----------
    model : pinocchio.Model
        A model of n one-DOF joints (the reduced 3-joint model, or a 6-joint arm).
    frame_id : int
        Index of the operational frame in ``model.frames``.

    Returns
    -------
    Chain

    Raises
    ------
    RobotModelError
        If a joint is neither a revolute joint about an axis through its origin nor a
        prismatic joint (its motion subspace is read from Pinocchio at q = 0).
    """
    parent, Rp, pp, axes, rev, mass, lever, inertia = [], [], [], [], [], [], [], []
    n = model.njoints - 1
    for i in range(1, n + 1):
        jm = model.joints[i]
        jd = jm.createData()
        jm.calc(jd, np.zeros(jm.nq))
        S = np.asarray(jd.S, dtype=float).reshape(6)
        lin, ang = S[:3], S[3:]
        if np.linalg.norm(ang) > 1e-12 and np.linalg.norm(lin) <= 1e-12:
            rev.append(True)
            axes.append(ang / np.linalg.norm(ang))
        elif np.linalg.norm(ang) <= 1e-12 and np.linalg.norm(lin) > 1e-12:
            rev.append(False)
            axes.append(lin / np.linalg.norm(lin))
        else:
            raise RobotModelError(
                f"joint {model.names[i]!r} ({jm.shortname()}) is neither revolute nor prismatic; "
                "the proven bounds support only those."
            )
        parent.append(int(model.parents[i]) - 1)
        Rp.append(np.array(model.jointPlacements[i].rotation, dtype=float))
        pp.append(np.array(model.jointPlacements[i].translation, dtype=float))
        inert = model.inertias[i]
        mass.append(float(inert.mass))
        lever.append(np.array(inert.lever, dtype=float))
        inertia.append(np.array(inert.inertia, dtype=float))
    fr = model.frames[frame_id]
    return Chain(
        parent=tuple(parent),  # type: ignore[arg-type]
        R_place=tuple(Rp),
        p_place=tuple(pp),
        axis=tuple(axes),
        revolute=tuple(rev),  # type: ignore[arg-type]
        mass=tuple(mass),  # type: ignore[arg-type]
        lever=tuple(lever),
        inertia=tuple(inertia),
        armature=np.array(model.armature, dtype=float).reshape(n),
        frame_joint=int(fr.parentJoint) - 1,
        p_frame=np.array(fr.placement.translation, dtype=float),
        R_frame=np.array(fr.placement.rotation, dtype=float),
    )


def _amat(A: np.ndarray) -> arb_mat:
    return arb_mat([[float(v) for v in row] for row in np.asarray(A, dtype=float)])


def _avec(v: np.ndarray) -> Vec:
    return [arb(float(c)) for c in v]


# --------------------------------------------------------------------------- evaluation
@dataclass(frozen=True, eq=False)
class Kinematics:
    """Enclosures over a joint box (each an arb ball or ball matrix).

    Attributes
    ----------
    p : list of 3 arb
        Operational point, m.
    J : arb_mat (3, 3)
        Translational Jacobian ``∂p/∂q``.
    dJ : tuple of 3 arb_mat, optional
        ``∂J/∂q_k``.
    M : arb_mat, optional
        Joint-space inertia ``B_Q``.
    dM : tuple of 3 arb_mat, optional
        ``∂B_Q/∂q_k``.
    """

    p: Vec
    J: arb_mat
    dJ: tuple[arb_mat, arb_mat, arb_mat] | None = None
    M: arb_mat | None = None
    dM: tuple[arb_mat, arb_mat, arb_mat] | None = None


@dataclass(frozen=True, eq=False)
class ToolKinematics:
    """Enclosures of the operational frame over a joint box (:meth:`ChainEvaluator.tool`).

    Attributes
    ----------
    p : list of 3
        Origin of the frame in the base frame, m.
    R : (3, 3)
        Its orientation in the base frame.
    J : (6, n)
        Geometric Jacobian, rows ``(v, ω)`` in base axes (m/rad, 1).
    M : (n, n) or None
        ``B_Q``.

    Each is an arb ball (matrix), or a jet (:class:`DNum`, :class:`DMat`) when the joints were.
    """

    p: list
    R: object
    J: object
    M: object = None


class ChainEvaluator:
    """Evaluates a :class:`Chain` in ball arithmetic (constants converted once).

    Parameters
    ----------
    chain : Chain
    matrix_level : bool
        Evaluate second-order forms matrix by matrix (:meth:`_evaluate_forms`) when the chain
        allows it (all joints revolute, symmetric link inertias); False keeps the
        entry-by-entry evaluation everywhere (the reference, for tests and benchmarks).
    """

    def __init__(self, chain: Chain, *, matrix_level: bool = True) -> None:
        self.c = chain
        self.R_place = [_amat(R) for R in chain.R_place]
        self.p_place = [_avec(p) for p in chain.p_place]
        self.axis = [_avec(a) for a in chain.axis]
        self.K = [_amat(_np_skew(a)) for a in chain.axis]
        self.K2 = [_amat(_np_skew(a) @ _np_skew(a)) for a in chain.axis]
        self.lever = [_avec(v) for v in chain.lever]
        self.inertia = [_amat(I) for I in chain.inertia]
        self.mass = [arb(m) for m in chain.mass]
        self.p_frame = _avec(chain.p_frame)
        self.n = chain.n
        self.support = [chain.support(j) for j in range(chain.n)]
        self.R_frame = None if chain.R_frame is None else _amat(chain.R_frame)
        self.eye = arb_mat([[1, 0, 0], [0, 1, 0], [0, 0, 1]])
        # -- for the matrix-level path (:meth:`_evaluate_forms`): columns and exact masks
        self.p_place_col = [_acol(p) for p in chain.p_place]
        self.axis_col = [_acol(a) for a in chain.axis]
        self.lever_col = [_acol(v) for v in chain.lever]
        self.p_frame_col = _acol(chain.p_frame)
        self.armature_diag = _amat(np.diag(chain.armature))
        # the matrix-level path is written for 3 joints (QMat's three variables)
        self.matrix_level = bool(matrix_level) and chain.n == 3 and all(chain.revolute) and all(
            np.array_equal(I, np.asarray(I).T) for I in chain.inertia
        )

    # -- placements
    def _frames(self, q: Vec) -> tuple[list[arb_mat], list[Vec], list[Vec]]:
        """World rotation, origin and axis of each joint frame."""
        c = self.c
        Rw: list[arb_mat] = [None] * self.n  # type: ignore[list-item]
        ow: list[Vec] = [None] * self.n  # type: ignore[list-item]
        zw: list[Vec] = [None] * self.n  # type: ignore[list-item]
        for i in range(self.n):
            par = c.parent[i]
            if par < 0:
                Rpar, opar = self.eye, _zero()
            else:
                Rpar, opar = Rw[par], ow[par]
            Rpre = Rpar * self.R_place[i]
            o = _add(opar, _matvec(Rpar, self.p_place[i]))
            z = _matvec(Rpre, self.axis[i])
            if c.revolute[i]:
                s, co = q[i].sin_cos()
                # Rodrigues: R(θ) = I + sin θ K + (1 − cos θ) K², K = [a]×
                Rj = self.eye + self.K[i] * s + self.K2[i] * (1 - co)
                Rw[i] = Rpre * Rj
            else:
                Rw[i] = Rpre
                o = _add(o, [z[0] * q[i], z[1] * q[i], z[2] * q[i]])
            ow[i], zw[i] = o, z
        return Rw, ow, zw

    def _dpoint(self, k: int, a: Vec, body: int, ow: list[Vec], zw: list[Vec]) -> Vec:
        """∂a/∂q_k for a point ``a`` attached to ``body``."""
        if k not in self.support[body]:
            return _zero()
        if self.c.revolute[k]:
            return _cross(zw[k], _sub(a, ow[k]))
        return list(zw[k])

    def _dvector(self, k: int, v: Vec, body: int, zw: list[Vec]) -> Vec:
        """∂v/∂q_k for a free vector ``v`` attached to ``body``."""
        if k not in self.support[body] or not self.c.revolute[k]:
            return _zero()
        return _cross(zw[k], v)

    def _point_jacobian(self, a: Vec, body: int, ow: list[Vec], zw: list[Vec]) -> list[Vec]:
        return [self._dpoint(k, a, body, ow, zw) for k in range(self.n)]

    def fk(self, q: Vec) -> Vec:
        """Operational point only."""
        Rw, ow, _ = self._frames(q)
        f = self.c.frame_joint
        return _add(ow[f], _matvec(Rw[f], self.p_frame))

    def tool(self, q: Vec, *, inertia: bool = True) -> ToolKinematics:
        r"""Pose, geometric Jacobian and ``B_Q`` of the operational frame over the box ``q``.

        The Jacobian's rows are ``(v, ω)`` in base axes (Pinocchio's LOCAL_WORLD_ALIGNED):
        ``J_{v,k} = z_k × (p − o_k)``, ``J_{ω,k} = z_k`` for a revolute joint (``z_k``, 0 for a
        prismatic one). With jets (:func:`jet`) for ``q`` every result is a jet, so that its
        partials enclose ``∂/∂q_k`` of the same functions (``∂J/∂q_k``, ``∂B_Q/∂q_k``).

        Parameters
        ----------
        q : list
            The n joint values: arb balls (a box, or a point) or :class:`DNum` jets.
        inertia : bool
            Also ``B_Q`` (the body sum of :meth:`evaluate`).

        Returns
        -------
        ToolKinematics

        Raises
        ------
        RobotModelError
            If the chain was read without the operational frame's orientation.
        """
        if self.R_frame is None:
            raise RobotModelError("the chain has no operational frame orientation (Chain.R_frame).")
        c = self.c
        Rw, ow, zw = self._frames(q)
        f = c.frame_joint
        p = _add(ow[f], _matvec(Rw[f], self.p_frame))
        R = Rw[f] * self.R_frame
        Jv = self._point_jacobian(p, f, ow, zw)
        Jw = [list(zw[k]) if (k in self.support[f] and c.revolute[k]) else _zero() for k in range(self.n)]
        J = _entries_matrix([[col[i] for col in Jv] for i in range(3)] + [[col[i] for col in Jw] for i in range(3)])
        M = self._inertia(Rw, ow, zw, False)[0] if inertia else None
        return ToolKinematics(p=p, R=R, J=J, M=M)

    def evaluate(
        self, q: Vec, *, derivatives: bool = True, inertia: bool = True, reference: bool = False
    ) -> Kinematics:
        """Enclosures of ``p``, ``J`` (and ``∂J/∂q``, ``B_Q``, ``∂B_Q/∂q``) over the box ``q``.

        With second-order forms (:class:`QMat`) for ``q`` and an all-revolute chain, the whole
        computation runs at the matrix level (:meth:`_evaluate_forms`, about 4x faster);
        ``reference=True`` keeps the entry-by-entry evaluation below, the reference it is
        tested against.
        """
        if (
            not reference and derivatives and inertia and self.matrix_level
            and all(isinstance(x, QMat) for x in q)
        ):
            return self._evaluate_forms(q)
        c = self.c
        n = self.n
        Rw, ow, zw = self._frames(q)
        f = c.frame_joint
        p = _add(ow[f], _matvec(Rw[f], self.p_frame))
        Jc = self._point_jacobian(p, f, ow, zw)
        J = _cols(Jc)
        if not derivatives and not inertia:
            return Kinematics(p=p, J=J)
        dJ = None
        if derivatives:
            dJ_list = []
            for m in range(n):
                cols = []
                for k in range(n):
                    if k not in self.support[f]:
                        cols.append(_zero())
                        continue
                    # J_k = z_k × (p − o_k) (revolute) or z_k; z_k, o_k attached to body k
                    dz = _zero() if m == k else self._dvector(m, zw[k], k, zw)
                    if c.revolute[k]:
                        dp = Jc[m]
                        do = _zero() if m == k else self._dpoint(m, ow[k], k, ow, zw)
                        cols.append(_add(_cross(dz, _sub(p, ow[k])), _cross(zw[k], _sub(dp, do))))
                    else:
                        cols.append(dz)
                dJ_list.append(_cols(cols))
            dJ = tuple(dJ_list)
        if not inertia:
            return Kinematics(p=p, J=J, dJ=dJ)  # type: ignore[arg-type]
        M, dM = self._inertia(Rw, ow, zw, derivatives)
        return Kinematics(p=p, J=J, dJ=dJ, M=M, dM=dM)  # type: ignore[arg-type]

    def _inertia(self, Rw: list, ow: list, zw: list, derivatives: bool) -> tuple:
        """``B_Q`` (and ``∂B_Q/∂q_k`` when ``derivatives``, else None) from the joint frames of
        :meth:`_frames`, entry by entry (module docstring: the sum over the bodies)."""
        c = self.c
        n = self.n
        M = arb_mat(n, n)
        dM = [arb_mat(n, n) for _ in range(n)]
        for j in range(n):
            cm = _add(ow[j], _matvec(Rw[j], self.lever[j]))
            Jv_cols = self._point_jacobian(cm, j, ow, zw)
            Jw_cols = [
                list(zw[k]) if (k in self.support[j] and c.revolute[k]) else _zero() for k in range(n)
            ]
            Jv, Jw = _cols(Jv_cols), _cols(Jw_cols)
            Iw = Rw[j] * self.inertia[j] * Rw[j].transpose()
            Jvt, Jwt = Jv.transpose(), Jw.transpose()
            IJw = Iw * Jw
            M += (Jvt * Jv) * self.mass[j] + Jwt * IJw
            if not derivatives:
                continue
            for m in range(n):
                if m not in self.support[j]:
                    continue
                dcm = Jv_cols[m]
                dJv_cols, dJw_cols = [], []
                for k in range(n):
                    if k not in self.support[j]:
                        dJv_cols.append(_zero())
                        dJw_cols.append(_zero())
                        continue
                    dz = _zero() if m == k else self._dvector(m, zw[k], k, zw)
                    if c.revolute[k]:
                        do = _zero() if m == k else self._dpoint(m, ow[k], k, ow, zw)
                        dJv_cols.append(
                            _add(_cross(dz, _sub(cm, ow[k])), _cross(zw[k], _sub(dcm, do)))
                        )
                        dJw_cols.append(dz)
                    else:
                        dJv_cols.append(dz)
                        dJw_cols.append(_zero())
                dJv, dJw = _cols(dJv_cols), _cols(dJw_cols)
                if c.revolute[m]:
                    Zm = _skew(zw[m])
                    dIw = Zm * Iw - Iw * Zm
                else:
                    dIw = arb_mat(3, 3)
                t1 = dJv.transpose() * Jv
                t2 = dJw.transpose() * IJw
                dM[m] += (t1 + t1.transpose()) * self.mass[j] + t2 + t2.transpose()
                dM[m] += Jwt * dIw * Jw
        for i in range(n):
            M[i, i] = M[i, i] + float(c.armature[i])
        return M, (tuple(dM) if derivatives else None)

    # -- the matrix-level path
    def _evaluate_forms(self, q: list[QMat]) -> Kinematics:
        r""":meth:`evaluate` of an all-revolute chain in second-order forms, matrix by matrix.

        The same functions as the entry-by-entry evaluation, in whole-matrix products of
        forms (``z × v = [z]_× v`` with the skew form ``[z]_×``, built coefficient by
        coefficient), with two exact identities that replace most of its cross products:

        * ``∂J_k/∂q_m = z_m × J_k`` when joint ``m`` supports joint ``k`` (the derivatives
          ``∂z_k = z_m × z_k`` and ``∂(p − o_k) = z_m × (p − o_k)`` of the reference, combined
          by the Jacobi identity ``(a × b) × c + b × (a × c) = a × (b × c)``), and
          ``∂J_k/∂q_m = z_k × J_m`` otherwise (only ``p`` moves); likewise for the centre of
          mass Jacobians ``J_{v,j}``;
        * the rotational part of ``∂B_Q/∂q_m``,
          ``∂J_ωᵀ I_w J_ω + J_ωᵀ I_w ∂J_ω + J_ωᵀ ([z_m]_× I_w − I_w [z_m]_×) J_ω``, equals
          ``−(N G + (N G)ᵀ)`` with ``G = ([z_m]_× J_ω)ᵀ I_w J_ω`` and ``N`` the diagonal
          0/1 matrix of the columns ``∂J_ω`` leaves at zero (as ``[z_m]_×ᵀ = −[z_m]_×`` and
          ``I_w = R I Rᵀ`` is symmetric, which ``matrix_level`` checks of ``I``).

        Every operation is one of :class:`QMat`'s (python-flint ball arithmetic, outward
        rounded), so the results enclose the same functions as the reference; their
        remainders differ from the reference's only by the order of evaluation.
        """
        c = self.c
        sup = self.support
        Rw: list = [None] * 3
        ow: list = [None] * 3
        zw: list = [None] * 3
        for i in range(3):
            par = c.parent[i]
            Rpar = self.eye if par < 0 else Rw[par]
            Rpre = Rpar * self.R_place[i]
            o = Rpar * self.p_place_col[i]
            if par >= 0:
                o = ow[par] + o
            s, co = q[i].sin_cos()
            Rj = self.eye + self.K[i] * s + self.K2[i] * (1 - co)  # Rodrigues, as _frames
            Rw[i] = Rpre * Rj
            ow[i] = o
            zw[i] = Rpre * self.axis_col[i]
        W = [_skew_col(z) for z in zw]
        f = c.frame_joint
        pf = ow[f] + Rw[f] * self.p_frame_col
        J = self._point_jacobian_m(pf, f, ow, W)
        dJ = tuple(self._d_point_jacobian_m(J, f, m, W) for m in range(3))
        Zc = _hstack(zw)
        M = self.armature_diag
        dM: list = [None, None, None]
        for j in range(3):
            cm = ow[j] + Rw[j] * self.lever_col[j]
            Jv = self._point_jacobian_m(cm, j, ow, W)
            Jw = _masked(Zc, [k in sup[j] for k in range(3)])
            Iw = (Rw[j] * self.inertia[j]) * Rw[j].transpose()
            IJw = Iw * Jw
            M = M + (Jv.transpose() * Jv) * self.mass[j] + Jw.transpose() * IJw
            for m in sup[j]:
                dJv = self._d_point_jacobian_m(Jv, j, m, W)
                t1 = dJv.transpose() * Jv
                G = (W[m] * Jw).transpose() * IJw
                NG = _masked(G, [not (k in sup[j] and m in sup[k] and k != m) for k in range(3)], left=True)
                term = (t1 + t1.transpose()) * self.mass[j]
                if NG is not None:
                    term = term - (NG + NG.transpose())
                dM[m] = term if dM[m] is None else dM[m] + term
        zero = arb_mat(3, 3)
        dM = [zero if d is None else d for d in dM]
        p = [pf[i, 0] for i in range(3)]
        return Kinematics(p=p, J=J, dJ=dJ, M=M, dM=tuple(dM))  # type: ignore[arg-type]

    def _point_jacobian_m(self, a, body: int, ow: list, W: list):  # noqa: ANN001, ANN202
        """``[z_k × (a − o_k)]_k`` (zero for the joints not supporting ``body``), a 3×3 form."""
        return _hstack([W[k] * (a - ow[k]) if k in self.support[body] else None for k in range(3)])

    def _d_point_jacobian_m(self, A, body: int, m: int, W: list):  # noqa: ANN001, ANN202
        """``∂A/∂q_m`` of the point Jacobian ``A`` of a point of ``body`` (see
        :meth:`_evaluate_forms`): column ``k`` is ``z_m × A_k`` if ``m`` supports ``k``,
        ``z_k × A_m`` if not (both supporting ``body``), else zero."""
        sup = self.support
        if m not in sup[body]:
            return arb_mat(3, 3)
        out = _masked(W[m] * A, [k in sup[body] and m in sup[k] for k in range(3)])
        Am = None
        for k in sup[body]:
            if m not in sup[k]:
                if Am is None:
                    Am = A * _UNIT_COL[m]
                t = (W[k] * Am) * _UNIT_ROW[k]
                out = t if out is None else out + t
        return arb_mat(3, 3) if out is None else out


_UNIT_COL = [arb_mat([[1 if i == k else 0] for i in range(3)]) for k in range(3)]
_UNIT_ROW = [arb_mat([[1 if i == k else 0 for i in range(3)]]) for k in range(3)]
_MASKS: dict = {}


def _masked(X, keep: list, left: bool = False):  # noqa: ANN001, ANN202
    """``X D`` (``D X`` if ``left``) with ``D = diag(keep)`` the 0/1 mask of :func:`_mask`;
    ``X`` itself when every entry is kept (the product by the identity is exact), None (zero)
    when none is."""
    if all(keep):
        return X
    if not any(keep):
        return None
    return _mask(keep) * X if left else X * _mask(keep)


def _mask(keep: list) -> arb_mat:
    """The exact diagonal 0/1 matrix keeping the columns (or rows) where ``keep`` is true."""
    key = tuple(bool(v) for v in keep)
    if key not in _MASKS:
        _MASKS[key] = arb_mat([[1 if (i == j and key[i]) else 0 for j in range(3)] for i in range(3)])
    return _MASKS[key]


def _hstack(cols: list):  # noqa: ANN202 - QMat or arb_mat
    """The 3×3 matrix (form) whose columns are the 3×1 forms or matrices ``cols`` (None: 0),
    as ``Σ_k col_k e_kᵀ`` (exact: products by 0 and 1)."""
    out = None
    for k, col in enumerate(cols):
        if col is None:
            continue
        t = col * _UNIT_ROW[k]
        out = t if out is None else out + t
    return arb_mat(3, 3) if out is None else out


def _skew_entries(v: arb_mat) -> arb_mat:
    z = arb(0)
    a, b, c = v[0, 0], v[1, 0], v[2, 0]
    return arb_mat([[z, -c, b], [c, z, -a], [-b, a, z]])


def _skew_col(v):  # noqa: ANN001, ANN202 - QMat or arb_mat
    """``[v]_×`` (``[v]_× w = v × w``) of a 3×1 form or ball column, coefficient by coefficient
    (the map is linear and its entries are ±entries of ``v``: exact, remainder included)."""
    if not isinstance(v, QMat):
        return _skew_entries(v)
    return v._new(_skew_entries(v.c), [_skew_entries(a) for a in v.l],
                  [_skew_entries(a) for a in v.p], _skew_entries(v.r))


def _acol(v: np.ndarray) -> arb_mat:
    return arb_mat([[float(c)] for c in np.asarray(v, dtype=float)])


def _np_skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


# --------------------------------------------------------------------------- second-order forms
_PAIRS = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))  # (k, n), k ≤ n


class QMat:
    r"""A ball matrix (or ball) over a joint box as a second-order form with a remainder.

    For every ``q`` in the box (``dq = q − q_c``)

    .. math::

        X(q) = X_c + \sum_k L_k\, dq_k + \sum_{k \le n} P_{kn}\, dq_k dq_n + \rho(q),

    with ``X_c``, ``L_k``, ``P_kn`` fixed (exact) values held in thin balls ``c``, ``l``, ``p``
    (the Taylor coefficients at ``q_c``) and ``ρ(q) ∈ r`` of third order in the box size.
    Products keep the second-order cross terms
    ``L_X L_Y`` exactly, so that the second-order terms cancel as they do at a point, and put
    only third-order terms into the remainder; ``sin``/``cos`` carry their third-order
    Lagrange remainders and the inverse ``(I + E)^{-1} = I − E + E² − E³(I + E)^{-1}``.
    ``dq_k dq_n`` is enclosed as the ball product for ``k ≠ n`` and as ``[0, max dq_k²]``
    for ``k = n``.
    """

    __slots__ = ("c", "l", "p", "r", "ctx", "_lin", "_quad", "_dev")

    def __init__(self, c, l: list, p: list, r, ctx: tuple) -> None:  # noqa: ANN001, E741
        self.c, self.l, self.p, self.r, self.ctx = c, l, p, r, ctx
        self._lin = self._quad = self._dev = None

    @property
    def dq(self) -> list:
        return self.ctx[0]

    @staticmethod
    def variables(qc: list, Q: list) -> list[QMat]:
        """The joint coordinates ``q_k = q_{c,k} + dq_k`` over the box ``Q`` (centre ``qc``)."""
        dq = [Q[k] - qc[k] for k in range(3)]
        w = []
        for k, n in _PAIRS:
            if k == n:
                h = dq[k].abs_upper()
                w.append(arb(0).union(h * h))
            else:
                w.append(dq[k] * dq[n])
        ctx = (dq, w)
        zero = arb(0)
        return [
            QMat(qc[i], [arb(1) if k == i else zero for k in range(3)], [zero] * 6, zero, ctx)
            for i in range(3)
        ]

    def lin(self):  # noqa: ANN201
        if self._lin is None:
            dq = self.ctx[0]
            self._lin = self.l[0] * dq[0] + self.l[1] * dq[1] + self.l[2] * dq[2]
        return self._lin

    def quad(self):  # noqa: ANN201
        if self._quad is None:
            w, p = self.ctx[1], self.p
            self._quad = p[0] * w[0] + p[1] * w[1] + p[2] * w[2] + p[3] * w[3] + p[4] * w[4] + p[5] * w[5]
        return self._quad

    def dev(self):  # noqa: ANN201
        """A ball enclosing ``X(q) − X_c`` over the box."""
        if self._dev is None:
            self._dev = self.lin() + self.quad() + self.r
        return self._dev

    def enclosure(self):  # noqa: ANN201
        """A ball enclosing ``X(q)`` for every q in the box."""
        return self.c + self.dev()

    def mv_centre(self):  # noqa: ANN201
        """``C`` with ``X(q) ∈ C + Σ_k L_k dq_k`` over the box (a mean-value-like form)."""
        return self.c + self.quad() + self.r

    def nrows(self) -> int:
        return self.c.nrows()

    def ncols(self) -> int:
        return self.c.ncols()

    def _new(self, c, l, p, r) -> QMat:  # noqa: ANN001, E741
        return QMat(c, l, p, r, self.ctx)

    def __getitem__(self, ij) -> QMat:  # noqa: ANN001
        return self._new(self.c[ij], [a[ij] for a in self.l], [a[ij] for a in self.p], self.r[ij])

    def __setitem__(self, ij, x) -> None:  # noqa: ANN001
        self.c, self.r = arb_mat(self.c), arb_mat(self.r)
        self.l = [arb_mat(a) for a in self.l]
        self.p = [arb_mat(a) for a in self.p]
        self._lin = self._quad = self._dev = None
        if isinstance(x, QMat):
            self.c[ij], self.r[ij] = x.c, x.r
            for a, b in zip(self.l, x.l, strict=True):
                a[ij] = b
            for a, b in zip(self.p, x.p, strict=True):
                a[ij] = b
        else:
            self.c[ij], self.r[ij] = x, 0
            for a in self.l + self.p:
                a[ij] = 0

    def __add__(self, o) -> QMat:  # noqa: ANN001
        if isinstance(o, QMat):
            return self._new(self.c + o.c, [a + b for a, b in zip(self.l, o.l, strict=True)],
                             [a + b for a, b in zip(self.p, o.p, strict=True)], self.r + o.r)
        return self._new(self.c + o, self.l, self.p, self.r)

    __radd__ = __add__

    def __sub__(self, o) -> QMat:  # noqa: ANN001
        if isinstance(o, QMat):
            return self._new(self.c - o.c, [a - b for a, b in zip(self.l, o.l, strict=True)],
                             [a - b for a, b in zip(self.p, o.p, strict=True)], self.r - o.r)
        return self._new(self.c - o, self.l, self.p, self.r)

    def __rsub__(self, o) -> QMat:  # noqa: ANN001
        return self._new(o - self.c, [-a for a in self.l], [-a for a in self.p], -self.r)

    def __neg__(self) -> QMat:
        return self._new(-self.c, [-a for a in self.l], [-a for a in self.p], -self.r)

    def __mul__(self, o) -> QMat:  # noqa: ANN001
        if not isinstance(o, QMat):  # a constant: exact scaling
            return self._new(self.c * o, [a * o for a in self.l], [a * o for a in self.p], self.r * o)
        cX, cY = self.c, o.c
        x0, x1, x2 = self.l
        y0, y1, y2 = o.l
        pX, pY = self.p, o.p
        c = cX * cY
        l = [cX * y0 + x0 * cY, cX * y1 + x1 * cY, cX * y2 + x2 * cY]  # noqa: E741
        # the pairs of _PAIRS, unrolled: (0,0) (0,1) (0,2) (1,1) (1,2) (2,2)
        p = [
            cX * pY[0] + pX[0] * cY + x0 * y0,
            cX * pY[1] + pX[1] * cY + (x0 * y1 + x1 * y0),
            cX * pY[2] + pX[2] * cY + (x0 * y2 + x2 * y0),
            cX * pY[3] + pX[3] * cY + x1 * y1,
            cX * pY[4] + pX[4] * cY + (x1 * y2 + x2 * y1),
            cX * pY[5] + pX[5] * cY + x2 * y2,
        ]
        LX, PX, LY, PY = self.lin(), self.quad(), o.lin(), o.quad()
        # (c + L + P)_X ρ_Y + ρ_X Y + L_X P_Y + P_X (L_Y + P_Y): the terms of order three and up
        r = (cX + LX + PX) * o.r + self.r * (cY + o.dev()) + LX * PY + PX * (LY + PY)
        return self._new(c, l, p, r)

    def __rmul__(self, o) -> QMat:  # noqa: ANN001
        return self._new(o * self.c, [o * a for a in self.l], [o * a for a in self.p], o * self.r)

    def __truediv__(self, o) -> QMat:  # noqa: ANN001 - by a constant only
        return self._new(self.c / o, [a / o for a in self.l], [a / o for a in self.p], self.r / o)

    def transpose(self) -> QMat:
        return self._new(self.c.transpose(), [a.transpose() for a in self.l],
                         [a.transpose() for a in self.p], self.r.transpose())

    def _square_coeffs(self) -> list:
        """Coefficients of ``(Σ_k l_k dq_k)²`` on the pairs (scalars)."""
        l = self.l  # noqa: E741
        return [l[k] * l[k] if k == n else 2 * (l[k] * l[n]) for k, n in _PAIRS]

    def sin_cos(self) -> tuple[QMat, QMat]:
        r"""``sin x, cos x`` of a scalar form, ``t = x − x_c = L + S`` (``S`` = quadratic part
        plus remainder): ``sin(x_c + t) = s + C t − ½ s t² − ⅙ cos ξ t³`` and
        ``cos(x_c + t) = C − s t − ½ C t² + ⅙ sin ξ t³``, ``t² = L² + 2LS + S²``."""
        s, C = self.c.sin_cos()
        L = self.lin()
        S = self.quad() + self.r
        t = self.dev()
        t3 = t * t * t
        sX, cX = (self.c + t).sin_cos()
        sq = self._square_coeffs()
        LS = L * S
        S2 = S * S
        sin = self._new(s, [C * a for a in self.l], [C * a - s * b / 2 for a, b in zip(self.p, sq, strict=True)],
                        C * self.r - s * LS - s * S2 / 2 - cX * t3 / 6)
        cos = self._new(C, [-(s * a) for a in self.l], [-(s * a) - C * b / 2 for a, b in zip(self.p, sq, strict=True)],
                        -(s * self.r) - C * LS - C * S2 / 2 + sX * t3 / 6)
        return sin, cos

    def inv(self) -> QMat:
        r"""Inverse, with ``Y = X_c^{-1}``, ``Δ = X − X_c = L + S`` and ``E = YΔ``:
        ``X^{-1} = Y − YΔY + YΔYΔY − E³(I + E)^{-1}Y`` (exact). Linear part ``−Y L_k Y``,
        quadratic ``−Y P Y + Y L Y L Y``, remainder
        ``−Y ρ Y + Y(L Y S + S Y L + S Y S)Y − E³(I + E)^{-1} Y``.
        Raises ZeroDivisionError when ``X_c`` or ``I + E`` may be singular."""
        Y = self.c.inv()
        n = Y.nrows()
        eye = arb_mat([[1 if i == j else 0 for j in range(n)] for i in range(n)])
        YL = [Y * a for a in self.l]
        l = [-(a * Y) for a in YL]  # noqa: E741
        p = []
        for j, (k, m) in enumerate(_PAIRS):
            q = YL[k] * YL[k] * Y if k == m else YL[k] * YL[m] * Y + YL[m] * YL[k] * Y
            p.append(q - Y * self.p[j] * Y)
        L = self.lin()
        S = self.quad() + self.r
        E = Y * self.dev()
        r = (-(Y * self.r * Y) + Y * (L * Y * S + S * Y * L + S * Y * S) * Y
             - E * E * E * (eye + E).inv() * Y)
        return self._new(Y, l, p, r)


def qmat_of_batch(batch, name: str, n: int) -> QMat:  # noqa: ANN001 - mrforms.BatchEnclosures
    """Form ``name`` of box ``n`` of a batched evaluation (:mod:`lyapforce.plant.mrforms`) as a
    :class:`QMat` (its exact coefficients and its remainder ball, converted exactly).

    Parameters
    ----------
    batch : BatchEnclosures
        :class:`lyapforce.plant.mrforms.BatchEnclosures` of the boxes.
    name : str
        The form: ``"J"``, ``"M"``, ... (the keys of the batch's forms).
    n : int
        The box's index in the batch.

    Returns
    -------
    QMat
        The same form over the same box, in arb balls.
    """
    qc, Q, c, l, p, r = batch.qmat_parts(name, n)  # noqa: E741
    ctx = QMat.variables(qc, Q)[0].ctx
    return QMat(c, l, p, r, ctx)


def _qmat_from_entries(rows: list[list]) -> QMat:
    """A matrix form from scalar second-order forms and constant entries."""
    ctx = next(x.ctx for row in rows for x in row if isinstance(x, QMat))
    zero = arb(0)

    def part(f) -> arb_mat:  # noqa: ANN001
        return arb_mat([[f(x) for x in row] for row in rows])

    return QMat(
        part(lambda x: x.c if isinstance(x, QMat) else x),
        [part(lambda x, k=k: x.l[k] if isinstance(x, QMat) else zero) for k in range(3)],
        [part(lambda x, j=j: x.p[j] if isinstance(x, QMat) else zero) for j in range(6)],
        part(lambda x: x.r if isinstance(x, QMat) else zero),
        ctx,
    )


# --------------------------------------------------------------------------- enclosures of B, Φ and σ_min(J)
# Rigorous bounds of eigenvalues, singular values and norms of ball matrices, used by the
# branch and bound of :mod:`lyapforce.plant.proof` (its module docstring, step 3, gives the maths).
_PHI_CELLS = 80  # sphere cells evaluated at most per box for the fine Φ bound

def _sym_parts(A: arb_mat) -> tuple[np.ndarray, arb]:
    """Exactly symmetric float midpoint ``S`` of a ball matrix and ``r ≥ ‖A' − S‖₂``.

    Valid for every *symmetric* ``A'`` in the ball ``A`` (entries ``(i, j)`` and ``(j, i)``
    both contain ``A'_ij``, so their intersection does).
    """
    n = A.nrows()
    S = np.empty((n, n))
    R = [[arb(0)] * n for _ in range(n)]
    for i in range(n):
        for j in range(i, n):
            a = A[i, j]
            if i != j and a.overlaps(A[j, i]):
                a = a.intersection(A[j, i])
            m = float(a.mid())
            S[i, j] = S[j, i] = m
            r = (a - m).abs_upper()
            R[i][j] = R[j][i] = r
    fro = arb(0)
    row_max = arb(0)
    for i in range(n):
        row = arb(0)
        for j in range(n):
            fro += R[i][j] * R[i][j]
            row += R[i][j]
        row_max = row_max.max(row)
    bound = fro.sqrt().upper().min(row_max)
    return S, arb(up(bound))


def _pd(A: list[list[arb]]) -> bool:
    """Sylvester's criterion in ball arithmetic: True only if ``A`` is certainly positive definite."""
    n = len(A)
    if n >= 1 and not A[0][0] > 0:
        return False
    if n >= 2 and not (A[0][0] * A[1][1] - A[0][1] * A[1][0]) > 0:
        return False
    # every leading minor from the third on (all n of them: three alone do not decide n > 3)
    for k in range(3, n + 1):
        if not arb_mat([row[:k] for row in A[:k]]).det() > 0:
            return False
    return True


def _lambda_max_of(S: np.ndarray, approx: float) -> arb:
    """An exact ``μ`` with ``λ_max(S) ≤ μ`` for a float symmetric matrix (proved, not estimated)."""
    n = len(S)
    scale = max(float(np.abs(S).max()), 1e-300)
    for e in (2.0**-40, 2.0**-30, 2.0**-20, 2.0**-10):
        mu = approx + e * scale
        A = [[(arb(mu) if i == j else arb(0)) - S[i, j] for j in range(n)] for i in range(n)]
        if _pd(A):
            return arb(mu)
    # Gershgorin discs: always valid, rarely needed (clustered eigenvalues).
    g = arb(-math.inf)
    for i in range(n):
        ri = arb(S[i, i])
        for j in range(n):
            if j != i:
                ri += abs(arb(S[i, j]))
        g = g.max(ri)
    return arb(up(g))


def _eig_bounds(A: arb_mat) -> tuple[float, float]:
    """``(lo, hi)`` with ``lo ≤ λ_min(A') ≤ λ_max(A') ≤ hi`` for every symmetric ``A'`` in ``A``."""
    S, r = _sym_parts(A)
    if not np.all(np.isfinite(S)):
        return -math.inf, math.inf
    w = np.linalg.eigvalsh(S)
    hi = _lambda_max_of(S, float(w[-1])) + r
    lo = -_lambda_max_of(-S, float(-w[0])) - r
    return down(lo), up(hi)


def _scale_ratio(si: float, sj: float) -> arb:
    """``si / sj`` as a ball that contains the exact quotient of the two floats (outward rounding,
    as everywhere in the proof: a float quotient could round the disc's radius down)."""
    return arb(si) / arb(sj)


#: The scalings α of :func:`_gershgorin`, each with the balls of ``α / 1`` and ``1 / α``.
_GERSHGORIN_SCALES = {a: (_scale_ratio(a, 1.0), _scale_ratio(1.0, a)) for a in (1.0, 0.3, 0.1, 0.03, 0.01, 0.003)}


def _gershgorin(T: arb_mat, k: int, lower: bool) -> float:
    """Gershgorin bound on the eigenvalues of every (real-spectrum) matrix in the ball ``T``,
    after the similarity ``diag(α e_k + (1 − e_k)) T diag(...)⁻¹`` (best of a few α): a
    lower bound of λ_min if ``lower`` else an upper bound of λ_max."""
    n = T.nrows()
    best = -math.inf if lower else math.inf
    for ratio_k, ratio_other in _GERSHGORIN_SCALES.values():
        val = math.inf if lower else -math.inf
        for i in range(n):
            r = arb(0)
            for j in range(n):
                if j != i:
                    # s_i / s_j with s = α e_k + (1 − e_k): α (i = k), 1/α (j = k), else 1
                    a = abs(T[i, j])
                    r += a * ratio_k if i == k else (a * ratio_other if j == k else a)
            if lower:
                val = min(val, down(T[i, i] - r.upper()))
            else:
                val = max(val, up(T[i, i] + r.upper()))
        best = max(best, val) if lower else min(best, val)
    return best


def _eig_bounds_mv(
    box: arb_mat, centre: arb_mat, slopes: Sequence[arb_mat], steps: Sequence[arb],
    direct: bool = True,
) -> tuple[float, float]:
    """``(lo, hi)`` bracketing the eigenvalues of every symmetric ``A`` in ``box`` that also lies in
    the mean-value set ``centre + Σ_n slopes_n steps_n``; tight to first order.

    With ``V`` the floating-point eigenvectors of the midpoint, ``T = Vᵀ A V`` is enclosed as
    ``VᵀCV + Σ_n (VᵀG_nV) steps_n``: its diagonal radii are then the first-order changes of the
    eigenvalues themselves. Gershgorin discs (scaled, second order in the off-diagonal part)
    bound the eigenvalues of ``T``; Ostrowski's theorem (``λ_k(VᵀAV) = θ_k λ_k(A)`` with
    ``θ_k`` between the extreme eigenvalues of ``VᵀV``) carries them back to ``A``.
    Falls back to :func:`_eig_bounds` when that is tighter (``direct=False``: that bound is
    not computed, and ``(-inf, inf)`` stands for it).
    """
    lo0, hi0 = _eig_bounds(box) if direct else (-math.inf, math.inf)
    S, _ = _sym_parts(centre)
    if not np.all(np.isfinite(S)):
        return lo0, hi0
    w, Vf = np.linalg.eigh(S)
    V = arb_mat([[float(v) for v in row] for row in Vf])
    Vt = V.transpose()
    T = Vt * centre * V
    for G, st in zip(slopes, steps, strict=True):
        T = T + (Vt * G * V) * st
    T = _intersect(T, Vt * box * V)
    eta = _orth_defect(V)
    if not eta < 0.5:
        return lo0, hi0
    lo_t = arb(_gershgorin(T, 0, True))
    hi_t = arb(_gershgorin(T, T.nrows() - 1, False))
    lo = lo_t / (1 + eta) if lo_t > 0 else lo_t / (1 - eta)
    hi = hi_t / (1 - eta) if hi_t > 0 else hi_t / (1 + eta)
    return max(lo0, down(lo)), min(hi0, up(hi))


def _sigma_min_lb(J: arb_mat) -> float:
    """A lower bound of σ_min over every matrix in the ball ``J`` (Weyl for singular values)."""
    n = J.nrows()
    Jm = np.array([[float(J[i, j].mid()) for j in range(n)] for i in range(n)])
    if not np.all(np.isfinite(Jm)):
        return -math.inf
    Ja = arb_mat([[float(v) for v in row] for row in Jm])
    lo, _ = _eig_bounds(Ja.transpose() * Ja)
    s = down(arb(max(lo, 0.0)).sqrt())
    R = [[(J[i, j] - Jm[i, j]).abs_upper() for j in range(n)] for i in range(n)]
    fro = arb(0)
    for i in range(n):
        for j in range(n):
            fro += R[i][j] * R[i][j]
    return down(arb(s) - fro.sqrt())


def _orth_defect(V: arb_mat) -> arb:
    """``η ≥ ‖VᵀV − I‖₂`` (Frobenius), so that the singular values of V lie in ``[√(1−η), √(1+η)]``."""
    E = V.transpose() * V
    eta = arb(0)
    for i in range(E.nrows()):
        for j in range(E.ncols()):
            # |e| rounded up first: the square of a ball straddling 0 straddles 0 too, and its
            # square root is then not finite (η = inf, which made the bound give up)
            e = (E[i, j] - (1 if i == j else 0)).abs_upper()
            eta += e * e
    return arb(up(eta.sqrt()))


def _sigma_min_lb_mv(
    box: arb_mat, centre: arb_mat, slopes: Sequence[arb_mat], steps: Sequence[arb]
) -> float:
    """Lower bound of σ_min over the ball ``box`` met with the mean-value set, tight to first order.

    ``T = Uᵀ J V`` with the floating-point SVD of the centre: ``σ_min(T) ≥ min_i |T_ii| −
    ‖offdiag T‖_F`` (Weyl), and ``σ_min(J) ≥ σ_min(T) / (σ_max(U) σ_max(V))``.
    """
    base = _sigma_min_lb(box)
    n = box.nrows()
    Cm = np.array([[float(centre[i, j].mid()) for j in range(n)] for i in range(n)])
    if not np.all(np.isfinite(Cm)):
        return base
    Uf, _sv, Vtf = np.linalg.svd(Cm)
    U = arb_mat([[float(v) for v in row] for row in Uf])
    V = arb_mat([[float(v) for v in row] for row in Vtf.T])
    Ut = U.transpose()
    T = Ut * centre * V
    for G, st in zip(slopes, steps, strict=True):
        T = T + (Ut * G * V) * st
    T = _intersect(T, Ut * box * V)
    eu, ev = _orth_defect(U), _orth_defect(V)
    if not (eu < 0.5 and ev < 0.5):
        return base
    diag = min(down(abs(T[i, i]).lower()) if not T[i, i].contains(0) else 0.0 for i in range(n))
    off = arb(0)
    for i in range(n):
        for j in range(n):
            if i != j:
                a = abs(T[i, j]).upper()
                off += a * a
    sig_t = arb(diag) - off.sqrt()
    scale = ((1 + eu) * (1 + ev)).sqrt()
    return max(base, down(sig_t / scale) if sig_t > 0 else down(sig_t))


def _pencil_bounds(
    gen: tuple, lam_lo: float, lam_hi: float, centre_B: arb_mat, targets: tuple[float, float]
) -> tuple[float, float]:
    """Sharpen ``(lam_lo, lam_hi)`` for ``B = J^{-T} B_Q J^{-1}`` without inverting J.

    ``λ_min(B) > μ`` iff ``B_Q − μ JᵀJ ≻ 0`` and ``λ_max(B) < μ`` iff ``μ JᵀJ − B_Q ≻ 0``
    (congruence by J, Sylvester's law of inertia). These matrices are polynomials in ``J``
    and ``B_Q``: ``gen = (J, B_Q)`` are their second-order forms over the joint box
    (:class:`lyapforce.plant.intervals.QMat`), so ``B_Q − μ JᵀJ`` is formed with its exact
    Taylor coefficients and a third-order remainder, free of the inverse of J, and its eigenvalues bounded
    by :func:`_eig_bounds_mv`. ``targets`` (the values the search needs) are tried
    first, then a few bisection steps towards the centre's eigenvalues; the sharpest proved
    ``μ`` is kept (on a box that must be split anyway these steps do not change the search's
    outcome, but they keep the bounds reported when a budget runs out tight: measured on the
    default UR5 box, λ_m's gap after 10 000 boxes was 143 % with them and 440 % without).
    """
    Jf, Mf = gen
    S, _ = _sym_parts(centre_B)
    if not np.all(np.isfinite(S)):
        return lam_lo, lam_hi
    w = np.linalg.eigvalsh(S)
    JtJ = Jf.transpose() * Jf

    def positive(mu: float, sign: float) -> bool:
        A = (Mf - JtJ * arb(mu)) * arb(sign)
        Ab = A.enclosure()
        lo, _ = _eig_bounds_mv(Ab, A.mv_centre(), A.l, A.dq, direct=False)
        return lo > 0.0 or _eig_bounds(Ab)[0] > 0.0  # the direct bound only when needed

    def sharpen(bound: float, est: float, target: float, sign: float) -> float:
        # prove μ = target if it lies between the direct bound and the estimate, then
        # bisect (a few steps) towards the estimate if it passed, towards the bound if not
        if not (sign * (est - bound) > 0) or sign * (bound - target) >= 0:
            return bound  # nothing to gain, or already good enough
        good, bad = bound, est
        mu = target if sign * (target - bound) > 0 and sign * (est - target) > 0 else 0.5 * (bound + est)
        for _ in range(3):
            if positive(mu, sign):
                good = mu
            else:
                bad = mu
            mu = 0.5 * (good + bad)
        return good

    lo_best = sharpen(lam_lo, float(w[0]), targets[0], 1.0)
    hi_best = sharpen(lam_hi, float(w[-1]), targets[1], -1.0)
    return lo_best, hi_best


def _norm_ub(A: arb_mat) -> float:
    """Upper bound of the spectral norm over the symmetric matrices in ``A``: ``μ + ‖R‖₂`` with
    ``μI ± S ≻ 0`` proved for the midpoint ``S``."""
    S, r = _sym_parts(A)
    if not np.all(np.isfinite(S)):
        return math.inf
    w = np.linalg.eigvalsh(S)
    mu = float(np.max(np.abs(w))) * (1.0 + 2.0**-40) + 1e-300
    m = arb(mu)
    n = len(S)
    plus = [[(m if i == j else arb(0)) - S[i, j] for j in range(n)] for i in range(n)]
    minus = [[(m if i == j else arb(0)) + S[i, j] for j in range(n)] for i in range(n)]
    if _pd(plus) and _pd(minus):
        return up(m + r)
    lo, hi = _eig_bounds(A)
    return max(hi, -lo)


def _phi_frobenius(D: Sequence[arb_mat]) -> float:
    """``φ ≤ ‖[vec D_1, …, vec D_m]‖₂`` (as ``‖·‖₂ ≤ ‖·‖_F``), for m ball matrices of size m."""
    m = len(D)
    G = arb_mat(m, m)
    for i in range(m):
        for j in range(i, m):
            s = arb(0)
            for a in range(m):
                for b in range(m):
                    s += D[i][a, b] * D[j][a, b]
            G[i, j] = s
            G[j, i] = s
    _, hi = _eig_bounds(G)
    return up(arb(max(hi, 0.0)).sqrt())


def _phi_mid(D: Sequence[arb_mat]) -> float:
    """φ of the midpoint tensor in floating point (a guide, not a bound)."""
    m = len(D)
    mid = np.array([[[float(D[i][a, b].mid()) for b in range(m)] for a in range(m)] for i in range(m)])
    return float(phi_unit(mid)[0][0])


def _phi_ub(
    D: Sequence[arb_mat], target: float, guide: float | None = None, mv: tuple | None = None,
    batched: bool = False,
) -> float:
    """Upper bound of ``φ = max_{‖e‖=1} ‖Σ e_i D_i‖`` over the ball tensor ``D``.

    Refines the covering of the sphere (module docstring of :mod:`lyapforce.plant.proof`,
    step 3) only until the bound is at most ``target`` or :data:`_PHI_CELLS` cells have been evaluated. ``guide`` (an
    estimate of φ inside the box) decides whether refining can pay off. ``mv`` =
    ``(centres, slopes, steps)``, when given, says that every ``D_i`` of the box also lies
    in ``centres_i + Σ_n slopes_i[n] steps_n``: each cell's norm is then bounded through
    :func:`_eig_bounds_mv`, whose eigenvalue enclosure is tight to first order (its width is
    the first-order change of the eigenvalues, not the norm of the entries' radii).
    ``batched`` (with ``mv``): the cells are bounded through the mean-value form only, many
    at a time, by :func:`lyapforce.plant.mrforms.phi_covering` (midpoint-radius numpy
    arithmetic with proven rounding bounds; the same covering argument).
    """
    coarse = _phi_frobenius(D)
    if coarse <= target:
        return coarse
    # The covering cannot beat φ of the midpoint plus part of the radius: when that already
    # exceeds the target the box must be split anyway, so the refinement is skipped (this
    # only saves time; the bound returned is valid either way).
    rad = math.sqrt(sum(float(D[i][a, b].rad()) ** 2 for i in range(3) for a in range(3) for b in range(3)))
    if (_phi_mid(D) if guide is None else guide) + 0.5 * rad > target:
        return coarse
    if mv is not None and batched:
        # the same covering, its cells bounded in batches in midpoint-radius arithmetic
        from lyapforce.plant import mrforms

        arrays = getattr(mv, "numpy", None)
        if arrays is not None:  # the batched engine's own float arrays (no conversion)
            Dnp, Cnp, Snp, steps = arrays()
        else:
            cen, sl, st = mv
            Dmr = [mrforms.mr_of(d) for d in D]
            Cmr = [mrforms.mr_of(d) for d in cen]
            Smr = [[mrforms.mr_of(g) for g in row] for row in sl]
            steps = []
            for x in st:
                xm = float(x.mid())
                steps.append((xm, up(abs(x - xm))))
            Dnp = (np.array([m for m, _ in Dmr]), np.array([r for _, r in Dmr]))
            Cnp = (np.array([m for m, _ in Cmr]), np.array([r for _, r in Cmr]))
            Snp = (np.array([[m for m, _ in row] for row in Smr]), np.array([[r for _, r in row] for row in Smr]))
        b = mrforms.phi_covering(Dnp, Cnp, Snp, steps, target, _PHI_CELLS)
        return min(coarse, b)

    def cell_bound(face: int, u0: float, u1: float, v0: float, v1: float) -> float:
        uc, vc = 0.5 * (u0 + u1), 0.5 * (v0 + v1)  # dyadic: exact
        c = [0.0, 0.0, 0.0]
        c[face], c[(face + 1) % 3], c[(face + 2) % 3] = 1.0, uc, vc
        L = D[0] * c[0] + D[1] * c[1] + D[2] * c[2]
        norm_c = (arb(1) + arb(uc) * uc + arb(vc) * vc).sqrt()
        half_diag_sq = (arb(u1 - u0) * (u1 - u0) + arb(v1 - v0) * (v1 - v0)) / 4
        cos_delta = 1 - half_diag_sq / 2  # chord ≤ half-diagonal on the face plane (|a| ≥ 1)
        if not cos_delta > 0:
            return math.inf
        norm = _norm_ub(L)
        if mv is not None and up(arb(norm) / (norm_c * cos_delta)) > target:
            # the first-order form only where the direct bound does not already suffice
            cen, sl, st = mv
            Lc = cen[0] * c[0] + cen[1] * c[1] + cen[2] * c[2]
            Ls = [sl[0][n] * c[0] + sl[1][n] * c[1] + sl[2][n] * c[2] for n in range(len(st))]
            lo, hi = _eig_bounds_mv(L, Lc, Ls, st, direct=False)
            norm = min(norm, max(hi, -lo))
        return up(arb(norm) / (norm_c * cos_delta))

    heap: list[tuple[float, int, tuple[int, float, float, float, float]]] = []
    count = 0
    for f in range(3):
        for u0, u1 in ((-1.0, 0.0), (0.0, 1.0)):
            for v0, v1 in ((-1.0, 0.0), (0.0, 1.0)):
                b = cell_bound(f, u0, u1, v0, v1)
                count += 1
                heapq.heappush(heap, (-b, count, (f, u0, u1, v0, v1)))
    while count < _PHI_CELLS and -heap[0][0] > target:
        _, _, (f, u0, u1, v0, v1) = heapq.heappop(heap)
        um, vm = 0.5 * (u0 + u1), 0.5 * (v0 + v1)
        for a0, a1 in ((u0, um), (um, u1)):
            for b0, b1 in ((v0, vm), (vm, v1)):
                count += 1
                heapq.heappush(heap, (-cell_bound(f, a0, a1, b0, b1), count, (f, a0, a1, b0, b1)))
    return min(coarse, -heap[0][0])


def _intersect(A: arb_mat, B: arb_mat) -> arb_mat:
    n, m = A.nrows(), A.ncols()
    out = arb_mat(n, m)
    for i in range(n):
        for j in range(m):
            a, b = A[i, j], B[i, j]
            out[i, j] = a.intersection(b) if a.overlaps(b) else a
    return out
