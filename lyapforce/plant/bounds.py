r"""Plant bounds λ_m, λ_M, Φ of an arm over a workspace box, eqs. (28) and (37).

The stability conditions (41)-(43) need three facts about the plant over the region
where the task happens:

.. math::

    \lambda_m I \le B(x) \le \lambda_M I                              \quad (37) \\
    \Big\| \sum_{i=1}^3 e_i \frac{\partial B}{\partial x_i}(x) \Big\| \le \Phi
        \quad\text{for } x \in \mathcal{W},\ \|e\| \le e_{max}          \quad (28)

(spectral norm). For fixed ``x`` the map ``e ↦ Σ e_i D_i`` is linear, so the maximum over
the ball is ``e_max · φ(x)`` with ``φ(x) = max_{‖e‖=1} ‖Σ e_i D_i(x)‖``, ``D_i = ∂B/∂x_i``.
Since the ``D_i`` are symmetric, ``φ(x) = max_{‖e‖=‖v‖=1} |v^T (Σ e_i D_i) v|
= max_{‖v‖=1} ‖(v^T D_i v)_i‖``.

:func:`compute_bounds` samples the box (its corners, face and edge midpoints, centre and
a scrambled Sobol sequence), solves the inverse kinematics on an IK branch at each point, evaluates ``B`` and the exact ``∂B/∂x`` (:meth:`lyapforce.plant.robots.Robot.dB_dx`),
searches unit directions ``e`` (a Fibonacci half-sphere, then an alternating
``e ← w(v)/‖w(v)‖``, ``v ← top eigenvector`` ascent), and refines each extreme with a
bounded local optimiser (``scipy.optimize.minimize``, L-BFGS-B). The result is a *sampled
estimate*, not a guaranteed bound: nothing certifies that no sharper extreme hides between
samples. ``safety_factor`` inflates λ_M and Φ and deflates λ_m to cover that risk.

The bounds hold on one IK branch (shoulder × elbow, defined geometrically in
:mod:`lyapforce.plant.robots`): ``B(x)`` differs between the poses that place the operational point
at ``x``. With ``workspace.branch = "worst"`` (the default) every branch of the arm is
bounded over the box, branches that do not reach every point of it within the joint limits
are left out (the arm cannot work on them there without crossing a singularity), and the
result is the worst case over the rest: the smallest λ_m and σ_min(J), the largest λ_M and
Φ, each with the branch it comes from (:attr:`Extremum.branch`, :attr:`BoundsResult.branches`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from lyapforce import tolerances as tol
from lyapforce.errors import (
    RobotModelError,
    SingularWorkspaceError,
    SpecError,
    UnreachableWorkspaceError,
)
from lyapforce.plant.operational import Arm6
from lyapforce.plant.robots import SINGLE_BRANCH, WORST_BRANCH, PointRobot, Robot, load_robot
from lyapforce.plant.sobol import unit_points
from lyapforce.runtime import cache as _cache
from lyapforce.runtime.forkmap import fork_map, fork_workers
from lyapforce.runtime.numfmt import fmt_vec
from lyapforce.runtime.progress import SILENT, progress_bar
from lyapforce.spec import PlantBounds, PoseBox, Problem, RobotSpec, Workspace, to_dict
from lyapforce.status import PROVEN_HINT, PROVEN_HINT_6DOF, BoundsKind

__all__ = [
    "compute_pose_bounds",
    "coordinates_document",
    "six_dof_text",
    "six_dof_document",
    "Extremum",
    "BranchBounds",
    "BoundsResult",
    "compute_bounds",
    "plant_bounds_for",
    "simulation_branch",
    "phi_unit",
    "DEFAULT_SAMPLES",
    "DEFAULT_DIRECTIONS",
    "SAMPLED",
    "GUARANTEED",
    "USER",
]

Vec3 = tuple[float, float, float]

#: Number of Sobol points added to the structured points of the box (corners, centre...).
DEFAULT_SAMPLES = 512
#: Unit directions sampled on the half-sphere for φ(x) before the ascent.
DEFAULT_DIRECTIONS = 48
#: ``kind`` of a bound found by sampling and local refinement.
SAMPLED = BoundsKind.SAMPLED
#: ``kind`` of a bound that is proved (closed form).
GUARANTEED = BoundsKind.GUARANTEED
#: ``kind`` of raw bounds given in the problem file (the one name for them: ``"given"``).
USER = BoundsKind.GIVEN

_ASCENT_ITERS = 30
_REFINE_STARTS = 3


#: A point of the 3-coordinate model or of the 6-joint arm (x = (p, L·φ), or its six joint angles).
Point = tuple[float, float, float] | tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class Extremum:
    """Where an extreme value occurs.

    Attributes
    ----------
    value : float
        The raw value there (before any safety factor): kg for λ, kg for Φ (already times
        e_max), m/rad for σ_min(J).
    x : (3,) or (6,) tuple
        Operational point in the base frame, m (a 6-DOF arm: x = (p, L·φ)).
    q : (3,) or (6,) tuple
        Joint configuration, rad (or m).
    direction : (3,) or (6,) tuple, optional
        For Φ: the unit error direction ``e/‖e‖`` attaining it.
    branch : str, optional
        The IK branch ``q`` lies on (:meth:`lyapforce.plant.robots.Robot.branch_of`).
    """

    value: float
    x: Point
    q: Point
    direction: Point | None = None
    branch: str | None = None


@dataclass(frozen=True)
class BranchBounds:
    """λ_m, λ_M, Φ and σ_min(J) over the box on one IK branch.

    Attributes
    ----------
    name : str
        The branch (``"left_up"`` ...; :mod:`lyapforce.plant.robots`).
    lambda_min, lambda_max : float
        λ_m (divided by the safety factor) and λ_M (multiplied by it), kg.
    phi : float
        Φ (multiplied by the safety factor), kg.
    sigma_min_J : float
        Smallest σ_min(J) on the branch over the box, m/rad.
    lambda_min_at, lambda_max_at, phi_at, sigma_min_J_at : Extremum
        Where each extreme occurs on this branch (raw values).
    evaluations : int
        Point evaluations spent on this branch, refinement included.
    """

    name: str
    lambda_min: float
    lambda_max: float
    phi: float
    sigma_min_J: float
    lambda_min_at: Extremum
    lambda_max_at: Extremum
    phi_at: Extremum
    sigma_min_J_at: Extremum
    evaluations: int = 0


@dataclass(frozen=True)
class BoundsResult:
    """λ_m, λ_M and Φ of (28), (37) over a workspace, with where they occur.

    Attributes
    ----------
    lambda_min, lambda_max : float or None
        λ_m (divided by the safety factor) and λ_M (multiplied by it), kg.
    phi : float
        Φ (multiplied by the safety factor), kg.
    sigma_min_J : float or None
        Smallest σ_min(J) found over the workspace, m/rad.
    lambda_min_at, lambda_max_at, phi_at, sigma_min_J_at : Extremum or None
        Locations (x, q) of each extreme, with raw values and the IK branch they lie on.
    kind : BoundsKind
        ``"sampled estimate"``, ``"guaranteed"`` or ``"given"`` (:class:`~lyapforce.status.BoundsKind`).
    samples : int
        Workspace points evaluated (structured + Sobol; refinement evaluations excluded).
    evaluations : int
        All point evaluations, refinement included.
    safety_factor : float
        The factor applied (>= 1).
    robot : str
        Model name.
    workspace : Workspace or None
        The box, e_max and IK branch (``"worst"``: every reachable branch).
    refined : bool
        Whether local refinement ran.
    branches : tuple of BranchBounds
        One entry per branch bounded; the top-level values are the worst case over them.
    unreachable_branches : tuple of str
        Branches of the arm left out of ``"worst"`` because they do not reach the whole box.
    notes : tuple of str
        What the numbers rest on.
    coordinates : dict, optional
        For a 6-DOF arm (:func:`compute_pose_bounds`): the operational coordinates
        ``x = (p, L·φ)`` in words and numbers (convention, L, R₀, the orientation box);
        ``x`` of every :class:`Extremum` is then the 6-vector ``(p, L·φ)``, m. None: 3-DOF.
    """

    lambda_min: float | None
    lambda_max: float
    phi: float
    sigma_min_J: float | None
    kind: BoundsKind
    robot: str
    workspace: Workspace | None
    safety_factor: float = 1.0
    samples: int = 0
    evaluations: int = 0
    refined: bool = False
    lambda_min_at: Extremum | None = None
    lambda_max_at: Extremum | None = None
    phi_at: Extremum | None = None
    sigma_min_J_at: Extremum | None = None
    branches: tuple[BranchBounds, ...] = ()
    unreachable_branches: tuple[str, ...] = ()
    notes: tuple[str, ...] = field(default_factory=tuple)
    coordinates: dict[str, Any] | None = None

    def to_plant_bounds(self) -> PlantBounds:
        """The bounds as a :class:`~lyapforce.spec.PlantBounds` (source: kind and robot)."""
        source = self.kind if self.kind == USER else f"{self.kind} ({self.robot})"
        return PlantBounds(
            lambda_max=self.lambda_max, phi=self.phi, lambda_min=self.lambda_min, source=source
        )

    def summary(self) -> str:
        """A few human-readable lines."""
        lines = [f"bounds for {self.robot} ({self.kind}, safety factor {self.safety_factor:g})"]
        if self.lambda_min is not None:
            lines.append(f"  λ_m      = {self.lambda_min:.6g} kg" + _at(self.lambda_min_at))
        lines.append(f"  λ_M      = {self.lambda_max:.6g} kg" + _at(self.lambda_max_at))
        lines.append(f"  Φ        = {self.phi:.6g} kg" + _at(self.phi_at))
        if self.sigma_min_J is not None:
            lines.append(f"  σ_min(J) = {self.sigma_min_J:.4g} m/rad" + _at(self.sigma_min_J_at))
        if self.workspace is not None:
            w = self.workspace
            lines.append(
                f"  workspace = {list(w.lower)} .. {list(w.upper)} m, e_max = {w.e_max:g} m, "
                f"branch {w.branch}; {self.samples} samples, {self.evaluations} evaluations"
            )
        if len(self.branches) > 1 or self.unreachable_branches:
            w = max(11, *(len(b.name) for b in self.branches), *(len(n) for n in self.unreachable_branches))
            lines.append(f"  per branch:{'':<{w - 8}}λ_m (kg)     λ_M (kg)     Φ (kg)       σ_min(J)")
            for b in self.branches:
                lines.append(
                    f"    {b.name:<{w}} {b.lambda_min:<12.6g} {b.lambda_max:<12.6g} {b.phi:<12.6g} "
                    f"{b.sigma_min_J:.4g}"
                )
            for name in self.unreachable_branches:
                lines.append(f"    {name:<{w}} not reachable over the whole box (left out)")
        if self.coordinates is not None:
            c = self.coordinates
            lines.append(
                f"  6-DOF: position and orientation, x = (p, L·φ) with L = {c['length_scale']:g} m, "
                f"R = exp([φ]×) R₀, R₀ = rotation vector {list(c['reference_orientation'])} rad; "
                f"orientation box φ in {list(c['orientation_box']['lower'])} .. "
                f"{list(c['orientation_box']['upper'])} rad"
            )
        lines.extend(f"  note: {n}" for n in self.notes)
        return "\n".join(lines)


def _at(e: Extremum | None) -> str:
    if e is None:
        return ""
    where = "" if e.branch is None or e.branch == SINGLE_BRANCH else f", branch {e.branch}"
    return f"   at x = {_fmt(e.x)} m, q = {_fmt(e.q)}{where}"


def _fmt(v: Vec3) -> str:
    # the one vector formatter: a coordinate that is 0 up to rounding (5.967e-16 m beside
    # 0.3 m, format.ZERO_RTOL of the largest) prints as 0
    return fmt_vec(v, 4, plain=True)


# --------------------------------------------------------------------------- φ(x)
def _half_sphere(n: int) -> np.ndarray:
    """``n`` nearly uniform unit vectors on the half-sphere z >= 0 (Fibonacci lattice)."""
    i = np.arange(n) + 0.5
    z = 1.0 - i / n  # (0, 1]
    r = np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    t = math.pi * (3.0 - math.sqrt(5.0)) * i
    return np.stack([r * np.cos(t), r * np.sin(t), z], axis=1)


@functools.lru_cache(maxsize=8)
def _directions(m: int, n: int) -> np.ndarray:
    """Start directions on the unit sphere of R^m (±e give the same norm): the Fibonacci
    half-sphere for m = 3; for another m the m axes, the m(m − 1) diagonals (e_i ± e_j)/√2
    and seeded random unit vectors up to ``n`` in all."""
    if m == 3:
        out = _half_sphere(n)
        out.flags.writeable = False
        return out
    eye = np.eye(m)
    rows = [eye[i] for i in range(m)]
    for i, j in itertools.combinations(range(m), 2):
        rows += [(eye[i] + eye[j]) / math.sqrt(2.0), (eye[i] - eye[j]) / math.sqrt(2.0)]
    extra = max(0, n - len(rows))
    if extra:
        g = np.random.default_rng(20261223).standard_normal((extra, m))
        rows += list(g / np.linalg.norm(g, axis=1, keepdims=True))
    out = np.array(rows)
    out.flags.writeable = False
    return out


def phi_unit(
    D: np.ndarray, *, directions: int = DEFAULT_DIRECTIONS, start: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``φ = max_{‖e‖=1} ‖Σ e_i D_i‖`` (spectral norm) for a stack of derivative tensors.

    Parameters
    ----------
    D : (n, m, m, m) or (m, m, m) array
        ``D[p, i] = ∂B/∂x_i`` at point p (symmetric m×m each; m = 3, or 6 for the
        6-DOF model of :mod:`lyapforce.plant.operational`).
    directions : int
        Unit directions sampled before the ascent (for m ≠ 3: at least the m axes and the
        m(m − 1) diagonals, then seeded random ones up to ``directions``).
    start : (m,) array, optional
        Start the ascent from this unit direction instead of the sweep (a warm start from a
        nearby point's maximiser, used inside a local refinement; the ascent never
        decreases the value, but only the sweep searches every direction).

    Returns
    -------
    phi : (n,) ndarray
        The maxima, kg/m.
    e : (n, 3) ndarray
        Maximising unit directions.
    """
    D = np.asarray(D, dtype=float)
    single = D.ndim == 3
    if single:
        D = D[None]
    if start is not None:
        e = np.tile(np.asarray(start, dtype=float), (len(D), 1))
    else:
        dirs = _directions(D.shape[-1], directions)
        M = np.einsum("di,nijk->ndjk", dirs, D)
        vals = np.abs(np.linalg.eigvalsh(M))
        best = np.argmax(vals.max(axis=2), axis=1)
        e = dirs[best]
    # Alternating ascent: v ← top |eigen|vector of Σ e_i D_i, e ← w/‖w‖ with w_i = vᵀ D_i v.
    # Each half-step cannot decrease ‖w(v)‖ = max over e of |vᵀ(Σ e_i D_i)v|.
    phi = np.zeros(len(D))
    for _ in range(_ASCENT_ITERS):
        lam, vec = np.linalg.eigh(np.einsum("ni,nijk->njk", e, D))
        k = np.argmax(np.abs(lam), axis=1)
        v = vec[np.arange(len(D)), :, k]
        w = np.einsum("nj,nijk,nk->ni", v, D, v)
        nw = np.linalg.norm(w, axis=1)
        done = nw <= phi * (1.0 + 1e-13)
        phi = np.maximum(phi, nw)
        safe = nw > 0
        e = np.where(safe[:, None], w / np.where(safe, nw, 1.0)[:, None], e)
        if np.all(done):
            break
    # A final exact evaluation at the returned direction (the spectral norm itself).
    phi = np.abs(np.linalg.eigvalsh(np.einsum("ni,nijk->njk", e, D))).max(axis=1)
    if single:
        return phi[:1], e[:1]
    return phi, e


# --------------------------------------------------------------------------- evaluation
class _Point(NamedTuple):
    """What the search needs at one workspace point."""

    q: np.ndarray  # joint configuration
    B: np.ndarray  # operational inertia (3a)
    dB: np.ndarray  # [i] = ∂B/∂x_i
    sigma: float  # σ_min(J)
    u: np.ndarray  # left singular vector of σ_min
    v: np.ndarray  # right singular vector of σ_min
    dJx: np.ndarray  # [i] = ∂J/∂x_i
    Jinv: np.ndarray  # J⁻¹ = ∂q/∂x


class _Evaluator:
    """Inverse kinematics + B, ∂B/∂x at points of the box, counting evaluations.

    ``robot`` is a 3-joint :class:`~lyapforce.plant.robots.Robot` or a 6-joint
    :class:`~lyapforce.plant.operational.Arm6`: both give ``ik(x, branch=, q_guess=)``,
    ``_point_data(q) = (J, J⁻¹, B, ∂B/∂x, ∂J/∂x)`` and ``branch_names``.
    """

    def __init__(self, robot: Robot, workspace: Workspace, branch: str, box: str | None = None) -> None:
        self.robot = robot
        self.ws = workspace
        self.branch = branch
        self.count = 0
        self.box = _box(workspace) if box is None else box

    def where(self, x: np.ndarray) -> str:
        """``x`` for a message: the point (m), or the pose ``p`` (m), ``φ`` (rad) in 6-D."""
        if len(x) == 6:
            L = self.robot.L  # type: ignore[attr-defined]
            return f"p = {_fmt(tuple(x[:3]))} m, φ = {_fmt(tuple(np.asarray(x[3:]) / L))} rad"
        return f"x = {_fmt(tuple(x))} m"

    def ik(self, x: np.ndarray, q_guess: np.ndarray | None) -> np.ndarray:
        try:
            return self.robot.ik(x, branch=self.branch, q_guess=q_guess)
        except RobotModelError:
            raise UnreachableWorkspaceError(
                f"workspace point {self.where(x)} of the box {self.box} is not "
                f"reachable by {self.robot.name} on the {self.branch!r} branch within its joint "
                "limits; shrink or move the workspace box, or choose another branch (workspace.branch "
                f"in the problem file, --branch of lyapforce bounds: {', '.join(self.robot.branch_names)}, "
                f"or {WORST_BRANCH!r} for every branch that reaches the box)."
            ) from None

    def at(self, x: np.ndarray, q_guess: np.ndarray | None) -> _Point:
        """The quantities at ``x`` (IK seeded with ``q_guess``); refuses singular points."""
        self.count += 1
        q = self.ik(x, q_guess)
        J, Jinv, B, dB, dJx = self.robot._point_data(q)
        U, s, Vt = np.linalg.svd(J)
        if s[-1] < tol.SIGMA_MIN_J_THRESHOLD:
            raise SingularWorkspaceError(
                f"{self.robot.name} is near a singularity in the workspace: σ_min(J) = {s[-1]:.4g} m/rad "
                f"< threshold {tol.SIGMA_MIN_J_THRESHOLD:g} at {self.where(x)}, q = {_fmt(tuple(q))} "
                f"(branch {self.branch}); B(x) grows without bound there. Shrink the box or move it "
                "away from that point" + (", or name one branch (workspace.branch in the problem file, --branch of "
                                          "lyapforce bounds)." if self.ws.branch == WORST_BRANCH else ".")
            )
        return _Point(q, B, dB, float(s[-1]), U[:, -1], Vt[-1], dJx, Jinv)


def _box(ws: Workspace) -> str:
    return f"{list(ws.lower)} .. {list(ws.upper)} m"


def _structured_points(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Corners, edge midpoints, face centres and the centre of a 3-D box (27 points); in
    another dimension m the 2^m corners, the 2m face centres and the centre."""
    m = len(lo)
    if m != 3:
        mid = 0.5 * (lo + hi)
        corners = np.array([np.where(np.array(c, dtype=bool), hi, lo) for c in itertools.product((0, 1), repeat=m)])
        faces = []
        for i in range(m):
            for end in (lo[i], hi[i]):
                f = mid.copy()
                f[i] = end
                faces.append(f)
        return np.vstack([corners, np.array(faces), mid[None]])
    grid = np.stack(
        np.meshgrid(*[np.array([lo[i], 0.5 * (lo[i] + hi[i]), hi[i]]) for i in range(3)], indexing="ij"),
        axis=-1,
    ).reshape(-1, 3)
    return grid


def _unique_rows(p: np.ndarray) -> np.ndarray:
    _, idx = np.unique(np.round(p, 12), axis=0, return_index=True)
    return p[np.sort(idx)]


def compute_bounds(
    robot: Robot,
    workspace: Workspace,
    *,
    samples: int = DEFAULT_SAMPLES,
    seed: int = 0,
    refine: bool = True,
    safety_factor: float = 1.0,
    show_progress: bool | None = None,
) -> BoundsResult:
    """Estimate λ_m, λ_M (37) and Φ (28) of ``robot`` over ``workspace``.

    Parameters
    ----------
    robot : Robot
        The arm (:func:`lyapforce.plant.robots.load_robot`).
    workspace : Workspace
        Box in the base frame (m), error radius ``e_max`` (m) and IK branch: one of
        ``robot.branch_names``, or ``"worst"`` for the worst case over every branch that
        reaches the whole box (module docstring).
    samples : int
        Sobol points added to the 27 structured points of the box (>= 0).
    seed : int
        Seed of the scrambled Sobol sequence (results are reproducible).
    refine : bool
        Polish each extreme with a bounded local optimiser from the best samples.
    safety_factor : float
        >= 1: multiplies λ_M and Φ, divides λ_m.
    show_progress : bool, optional
        Progress bar (None: only on a terminal).

    Returns
    -------
    BoundsResult
        ``kind = "sampled estimate"``; ``branches`` holds one entry per branch bounded. For
        the analytic :class:`~lyapforce.plant.robots.PointRobot` the values are its closed forms
        (``kind = "guaranteed"``, no σ_min(J): J = I); its ``branches`` entry keeps the
        search's own values.

    Raises
    ------
    UnreachableWorkspaceError
        If a point of the box is unreachable on the named branch, or (``"worst"``) no branch
        reaches the whole box; the message names the branch(es) and the box.
    SingularWorkspaceError
        If a point of the box on a bounded branch has σ_min(J) below
        ``tolerances.SIGMA_MIN_J_THRESHOLD`` (the message names the point).
    RobotModelError
        If the named branch is not one of ``robot.branch_names``.
    SpecError
        For ``samples < 0``, ``safety_factor < 1`` or a workspace that is not a Workspace.

    Notes
    -----
    The search is deterministic, so its result is kept in the user's cache folder
    (:mod:`lyapforce.runtime.cache`) under a key made of the arm model's fingerprint
    (:meth:`~lyapforce.plant.robots.Robot.fingerprint`), the box, these settings, the library
    versions and the source of the modules that compute it; a later call with the same
    key reads it back instead of searching again (the same result, field for field).
    ``LYAPFORCE_CACHE=off`` turns this off. Errors are never cached.
    """
    if not isinstance(workspace, Workspace):
        raise SpecError("workspace", f"expected a Workspace, got {type(workspace).__name__}.")
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 0:
        raise SpecError("samples", f"must be an integer >= 0, got {samples!r}.")
    sf = float(safety_factor)
    if not math.isfinite(sf) or sf < 1.0:
        raise SpecError("safety_factor", f"must be a finite number >= 1 (1 means none), got {safety_factor!r}.")
    key = _cache_key(robot, workspace, samples, seed, refine, sf)
    cached = _read_cached("bounds", key)
    if cached is not None:
        return cached
    result = _compute_bounds(robot, workspace, samples, seed, refine, sf, show_progress)
    if key is not None:
        _cache.store("bounds", key, to_dict(result))
    return result


def _read_cached(kind: str, key: str | None) -> BoundsResult | None:
    """The search result kept under ``key`` when it rebuilds and passes :func:`_plausible`; else
    None (a miss: computed again, and the entry rewritten)."""
    if key is None:
        return None
    hit = _cache.load(kind, key)
    if hit is None:
        return None
    with contextlib.suppress(ValueError, TypeError, OverflowError, RecursionError):
        cached = _cache.from_dict(BoundsResult, hit)
        if _plausible(cached):
            return cached
    return None


def _plausible(result: BoundsResult) -> bool:
    """The range check of a cached result, as for user input, and its internal consistency.

    Ranges: ``0 < λ_m ≤ λ_M``, ``Φ ≥ 0``, ``σ_min(J) ≥ 0`` on the result and each of its
    branches (every number is already finite: :func:`lyapforce.runtime.cache.from_dict`),
    and a safety factor ``≥ 1``. Consistency, exactly as :func:`_bound_branch` and
    :func:`_compute_bounds` compute them (the same floating-point operations): each branch's
    bounds from its extremes' values (``λ_m = value / s``, ``λ_M = value · s``,
    ``Φ = value · s``, ``σ = value``), and the result's from the worst over its branches. A
    value changed alone is refused even when the entry's checksum was recomputed.
    """
    sf = result.safety_factor

    def ok(lm: float | None, lM: float, ph: float, sg: float | None) -> bool:
        return (lM > 0 and ph >= 0 and (lm is None or 0 < lm <= lM) and (sg is None or sg >= 0))

    def at(e: Extremum | None, value: float, f) -> bool:  # noqa: ANN001
        return e is None or f(e.value) == value

    if not (sf >= 1.0 and result.samples >= 0 and result.evaluations >= 0
            and ok(result.lambda_min, result.lambda_max, result.phi, result.sigma_min_J)
            and all(ok(b.lambda_min, b.lambda_max, b.phi, b.sigma_min_J) for b in result.branches)):
        return False
    for b in result.branches:
        if not (at(b.lambda_min_at, b.lambda_min, lambda v: v / sf) and at(b.lambda_max_at, b.lambda_max, lambda v: v * sf)
                and at(b.phi_at, b.phi, lambda v: v * sf) and at(b.sigma_min_J_at, b.sigma_min_J, lambda v: v)):
            return False
    if result.branches and result.kind == SAMPLED:
        bs = result.branches
        return (result.lambda_min == min(b.lambda_min for b in bs) and result.lambda_max == max(b.lambda_max for b in bs)
                and result.phi == max(b.phi for b in bs) and result.sigma_min_J == min(b.sigma_min_J for b in bs))
    return True


def _cache_key(
    robot: Robot, workspace: Workspace, samples: int, seed: int, refine: bool, sf: float
) -> str | None:
    """The disk-cache key of a search (:mod:`lyapforce.runtime.cache`), or None: not cached."""
    fp = robot.fingerprint()
    if fp is None or _cache.cache_dir() is None:
        return None
    import scipy

    from lyapforce import __version__

    return _cache.cache_key({
        "robot": fp,
        "workspace": to_dict(workspace),
        "samples": int(samples), "seed": int(seed), "refine": bool(refine), "safety_factor": sf,
        "versions": [__version__, np.__version__, scipy.__version__, _pinocchio_version()],
        "source": _cache.source_digest("plant.bounds", "plant.robots", "spec", "status", "tolerances"),
    })


def _pinocchio_version() -> str:
    import pinocchio

    return str(pinocchio.__version__)


def _compute_bounds(
    robot: Robot, workspace: Workspace, samples: int, seed: int, refine: bool, sf: float,
    show_progress: bool | None,
) -> BoundsResult:
    """:func:`compute_bounds` without the disk cache (arguments validated)."""
    if workspace.branch != WORST_BRANCH:
        robot._check_branch_name(workspace.branch)
    lo = np.asarray(workspace.lower, dtype=float)
    hi = np.asarray(workspace.upper, dtype=float)
    result = _search(robot, workspace, lo, hi, samples, seed, refine, sf, show_progress, _box(workspace))
    if isinstance(robot, PointRobot):
        return _exact_point(result, robot, workspace, sf)
    return result


def _search(
    robot: Any, workspace: Workspace, lo: np.ndarray, hi: np.ndarray, samples: int, seed: int,
    refine: bool, sf: float, show_progress: bool | None, box: str,
) -> BoundsResult:
    """The sampled search over the box ``[lo, hi]`` (3-D for a :class:`Robot`, 6-D for an
    :class:`~lyapforce.plant.operational.Arm6`) on every branch asked for, and the worst case."""
    worst = workspace.branch == WORST_BRANCH
    names = robot.branch_names if worst else (workspace.branch,)
    pts = _structured_points(lo, hi)
    if samples > 0:
        u = unit_points(len(lo), samples, seed)  # scipy's scrambled Sobol points, shipped for the defaults
        pts = np.vstack([pts, lo + (hi - lo) * u])
    pts = _unique_rows(pts)
    n = len(pts)
    refine_starts = 4 * _REFINE_STARTS if refine else 0

    found: list[BranchBounds] = []
    missed: list[str] = []
    evaluations = 0
    all_names = names
    if worst and len(names) > 1:
        # One sweep of the seeds at the centre finds every branch there; a branch missing
        # at the centre does not reach the whole box (saves a failed search per branch).
        at_centre = robot.ik_solutions(0.5 * (lo + hi))
        missed = [b for b in names if b not in at_centre]
        names = tuple(b for b in names if b in at_centre)
    side_by_side = fork_workers(len(names)) > 1

    def one(name: str, bar: Any = None) -> tuple[BranchBounds | None, int]:
        ev = _Evaluator(robot, workspace, name, box)
        try:
            return _bound_branch(ev, pts, lo, hi, refine, sf, SILENT if bar is None else bar), ev.count
        except UnreachableWorkspaceError:
            if not worst:
                raise
            return None, ev.count

    with progress_bar(len(names) * (n + refine_starts), f"bounds {robot.name}: sampling", show=show_progress) as bar:
        if side_by_side:
            # The branches are independent: one forked process each (lyapforce.runtime.forkmap).
            if refine:  # imported once, before the fork: each child would import it again (0.5 s)
                import scipy.optimize  # noqa: F401
            bar.stage(f"bounds {robot.name}: branches {', '.join(names)} side by side")
            outcomes = fork_map(one, [(name,) for name in names])
            bar.advance(len(names) * (n + refine_starts))
        else:
            outcomes = []
            for name in names:
                bar.stage(f"bounds {robot.name}: branch {name}")
                outcomes.append(one(name, bar))
    for name, (bb, count) in zip(names, outcomes, strict=True):
        if bb is None:
            missed.append(name)
        else:
            found.append(bb)
        evaluations += count
    missed = [b for b in all_names if b in missed]
    if not found:
        raise UnreachableWorkspaceError(
            f"no inverse-kinematics branch of {robot.name} ({', '.join(all_names)}) reaches every point "
            f"of the box {box} within its joint limits; shrink or move the box."
        )
    # The worst case over the branches bounded (ties: the first branch in robot.branch_names).
    b_lm = min(found, key=lambda b: b.lambda_min)
    b_lM = max(found, key=lambda b: b.lambda_max)
    b_ph = max(found, key=lambda b: b.phi)
    b_sg = min(found, key=lambda b: b.sigma_min_J)
    which = "" if len(found) == 1 else f" on {len(found)} IK branches ({', '.join(b.name for b in found)})"
    notes = [
        f"sampled estimate over {n} points of the box{which}"
        + (" with local refinement of each extreme" if refine else "")
        + f"; not a guaranteed bound. {SAMPLED.hint}",
    ]
    if missed:
        notes.append(
            f"branches {', '.join(missed)} do not reach the whole box within the joint limits and "
            "are left out of the worst case"
        )
    return BoundsResult(
        lambda_min=b_lm.lambda_min,
        lambda_max=b_lM.lambda_max,
        phi=b_ph.phi,
        sigma_min_J=b_sg.sigma_min_J,
        kind=SAMPLED,
        robot=robot.name,
        workspace=workspace,
        safety_factor=sf,
        samples=n,
        evaluations=evaluations,
        refined=bool(refine),
        notes=tuple(notes),
        lambda_min_at=b_lm.lambda_min_at,
        lambda_max_at=b_lM.lambda_max_at,
        phi_at=b_ph.phi_at,
        sigma_min_J_at=b_sg.sigma_min_J_at,
        branches=tuple(found),
        unreachable_branches=tuple(missed),
    )


#: The 6-DOF coordinates in words (the ``coordinates.convention`` of a 6-DOF result).
COORDINATES_CONVENTION = (
    "x = (p, L·φ): p the tool frame's origin in the base frame (m); φ the rotation vector of "
    "R R₀ᵀ, i.e. R = exp([φ]×) R₀ with R the tool frame's orientation in the base frame (rad); "
    "L a characteristic length (m). The twist (v, ω) in base axes is T(x) ẋ with "
    "T = blockdiag(I₃, J_l(φ)/L), J_l the left Jacobian of SO(3); B = Tᵀ Λ T with "
    "Λ = (J M⁻¹ Jᵀ)⁻¹ and J the tool frame's geometric Jacobian in base axes; every entry of B "
    "is in kg and of J_x = ∂x/∂q in m/rad. A gain k_P acts on orientation as k_P·L² N·m/rad "
    "near φ_d."
)


def coordinates_document(arm: Arm6, box: PoseBox) -> dict[str, Any]:
    """The ``coordinates`` entry of a 6-DOF result: the convention, L, R₀ and the orientation box.

    Parameters
    ----------
    arm : Arm6
        The arm (its tool frame and R₀ as a matrix).
    box : PoseBox
        The pose box (L, R₀, the orientation box and the box in x = (p, L·φ)).

    Returns
    -------
    dict
    """
    c = box.coordinates
    return {
        "dof": 6,
        "convention": COORDINATES_CONVENTION,
        "frame": arm.frame,
        "length_scale": float(c.length_scale),
        "length_scale_unit": "m",
        "reference_orientation": [float(v) for v in c.reference_orientation],
        "reference_orientation_unit": "rad (rotation vector of R₀ in the base frame)",
        "reference_rotation_matrix": [[float(v) for v in row] for row in arm.R0],
        "orientation_box": {
            "lower": [float(v) for v in box.orientation_lower],
            "upper": [float(v) for v in box.orientation_upper],
            "unit": "rad (components of φ)",
        },
        "x_lower": [float(v) for v in box.lower],
        "x_upper": [float(v) for v in box.upper],
        "x_unit": "m",
    }


def _vec_text(v: Any) -> str:
    return "(" + ", ".join(f"{float(c):.6g}" for c in v) + ")"


#: What a 6-DOF verdict rests on beside the bounds: the conditions are the paper's, proven again at m = 6.
SIX_DOF_CONDITIONS = (
    "conditions (41)–(43) as for m = 3: the proof rebuilt at m = 6 with n = (n_p, 0) (contact at the "
    "tool frame's origin, no moment) gives the same blocks and conditions; a digital loop's figures "
    "(T > 0) evaluate B = βI (and, where they say so, B aligned with n), for which the 6-D loop splits "
    "into the 3-coordinate loop's normal and tangential channels"
)


def six_dof_text(coordinates: Mapping[str, Any], kp: float | None = None, kd: float | None = None) -> str:
    """The line every 6-DOF output carries: ``"6-DOF: position and orientation, coordinates …"``.

    Parameters
    ----------
    coordinates : mapping
        :func:`coordinates_document` (``BoundsResult.coordinates``).
    kp : float, optional
        k_P, N/m: adds the rotational stiffness k_P·L², N·m/rad.
    kd : float, optional
        k_D, N·s/m: adds the rotational damping k_D·L², N·m·s/rad (with ``kp``).

    Returns
    -------
    str
    """
    c = coordinates
    box = c["orientation_box"]
    text = (f"6-DOF: position and orientation, coordinates x = (p, L·φ), R = exp([φ]×) R₀, "
            f"L = {c['length_scale']:g} m, R₀ = rotation vector {_vec_text(c['reference_orientation'])} rad, "
            f"φ ∈ {_vec_text(box['lower'])} .. {_vec_text(box['upper'])} rad")
    if kp is not None:
        L2 = c["length_scale"] ** 2
        text += f"; rotational stiffness k_P·L² = {kp * L2:.6g} N·m/rad near φ = φ_d"
        text += ("" if kd is None else f", rotational damping k_D·L² = {kd * L2:.6g} N·m·s/rad") + (
            " (translational k_P N/m" + ("" if kd is None else ", k_D N·s/m") + ")")
    return f"{text}; {SIX_DOF_CONDITIONS}"


def six_dof_document(coordinates: Mapping[str, Any], kp: float | None = None,
                     kd: float | None = None) -> dict[str, Any]:
    """:func:`coordinates_document` with the rotational stiffness k_P·L² (N·m/rad) and the conditions' basis.

    Parameters
    ----------
    coordinates : mapping
        :func:`coordinates_document`.
    kp : float, optional
        k_P, N/m (None: no stiffness entry).
    kd : float, optional
        k_D, N·s/m (None: no damping entry): the rotational damping k_D·L², N·m·s/rad.

    Returns
    -------
    dict
    """
    out = {**coordinates, "text": six_dof_text(coordinates, kp, kd), "conditions": SIX_DOF_CONDITIONS}
    if kp is not None:
        out.update(rotational_stiffness=float(kp) * float(coordinates["length_scale"]) ** 2,
                   rotational_stiffness_unit="N·m/rad",
                   rotational_stiffness_note="k_P·L² near φ = φ_d; in general the moment is "
                                             "k_P L J_l⁻ᵀ(φ)·L(φ_d − φ)")
    if kd is not None:
        out.update(rotational_damping=float(kd) * float(coordinates["length_scale"]) ** 2,
                   rotational_damping_unit="N·m·s/rad")
    return out


def compute_pose_bounds(
    arm: Arm6,
    box: PoseBox,
    *,
    samples: int = DEFAULT_SAMPLES,
    seed: int = 0,
    refine: bool = True,
    safety_factor: float = 1.0,
    show_progress: bool | None = None,
) -> BoundsResult:
    """λ_m, λ_M (37), Φ (28) of the 6×6 B and σ_min(J_x) of a 6-joint arm over a pose box.

    The same sampled search as :func:`compute_bounds` (structured points of the box — its
    2⁶ corners, 12 face centres and centre — and a scrambled Sobol sequence in the six
    coordinates, IK continuation on each branch, local refinement of each extreme), in the
    coordinates ``x = (p, L·φ)`` of :mod:`lyapforce.plant.operational`. ``Φ = e_max ·
    max_x max_{‖e‖=1} ‖Σ_{i=1}^6 e_i ∂B/∂x_i‖`` with e in those coordinates (m). A sampled
    estimate, not a guaranteed bound.

    ``"worst"`` keeps exactly the branches that (a) the IK seeds find at the centre of the
    pose box and (b) the continuation then reaches at every sampled and refined pose within
    the joint limits; any other branch is left out and listed in ``unreachable_branches``.
    Like the bounds themselves this is established on the samples, not proved.

    Parameters
    ----------
    arm : Arm6
        The 6-joint arm (:func:`lyapforce.plant.operational.load_arm6`); it is re-expressed
        in ``box.coordinates`` if its own differ.
    box : PoseBox
        Position box (with e_max and branch: ``"worst"`` or one of ``arm.branch_names``)
        × orientation box of φ around R₀.
    samples, seed, refine, safety_factor, show_progress
        As for :func:`compute_bounds`.

    Returns
    -------
    BoundsResult
        With ``coordinates`` (:func:`coordinates_document`); ``x`` of each extreme is
        ``(p, L·φ)``.

    Raises
    ------
    UnreachableWorkspaceError
        A pose of the box unreachable on the named branch, or no branch reaches it all.
    SingularWorkspaceError
        σ_min(J_x) below ``tolerances.SIGMA_MIN_J_THRESHOLD`` at a pose of the box (shoulder,
        elbow or wrist singularity); the message names the pose.
    RobotModelError
        A branch the arm does not have.

    Notes
    -----
    Cached on disk as :func:`compute_bounds` is (kind ``pose-bounds``), under a key made of
    :meth:`~lyapforce.plant.operational.Arm6.fingerprint` (which includes R₀ and L), the pose
    box, these settings, the library versions and the source of the modules that compute it;
    the ``coordinates`` document is rebuilt from the arm and the box on a hit.
    ``LYAPFORCE_CACHE=off`` turns this off. Errors are never cached.
    """
    if not isinstance(arm, Arm6):
        raise SpecError("robot.dof", f"6-DOF bounds need a 6-joint arm (dof = 6), got {type(arm).__name__}.")
    if not isinstance(box, PoseBox):
        raise SpecError("workspace", f"expected a PoseBox, got {type(box).__name__}.")
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 0:
        raise SpecError("samples", f"must be an integer >= 0, got {samples!r}.")
    sf = float(safety_factor)
    if not math.isfinite(sf) or sf < 1.0:
        raise SpecError("safety_factor", f"must be a finite number >= 1 (1 means none), got {safety_factor!r}.")
    if arm.coordinates != box.coordinates:
        arm = arm.with_coordinates(box.coordinates)
    ws = box.workspace
    if ws.branch != WORST_BRANCH and ws.branch not in arm.branch_names:
        raise RobotModelError(
            f"{arm.name} with six joints has no inverse-kinematics branch {ws.branch!r}; its branches are "
            f"{', '.join(arm.branch_names)} (or {WORST_BRANCH!r} for every branch that reaches the box)."
        )
    key = _pose_cache_key(arm, box, samples, seed, refine, sf)
    cached = _read_cached("pose-bounds", key)
    if cached is not None and cached.coordinates is None:  # stored without it (below)
        return dataclasses.replace(cached, coordinates=coordinates_document(arm, box))
    result = _compute_pose_bounds(arm, box, samples, seed, refine, sf, show_progress)
    if key is not None:  # the coordinates document is rebuilt from the arm and box on a hit
        _cache.store("pose-bounds", key, to_dict(dataclasses.replace(result, coordinates=None)))
    return result


def _pose_cache_key(arm: Arm6, box: PoseBox, samples: int, seed: int, refine: bool, sf: float) -> str | None:
    """The disk-cache key of a 6-DOF search, as :func:`_cache_key` (the arm's fingerprint, the
    pose box, the settings, the versions and the source of the modules that compute it)."""
    if _cache.cache_dir() is None:
        return None
    import scipy

    from lyapforce import __version__

    return _cache.cache_key({
        "arm6": arm.fingerprint(),
        "box": to_dict(box),
        "samples": int(samples), "seed": int(seed), "refine": bool(refine), "safety_factor": sf,
        "versions": [__version__, np.__version__, scipy.__version__, _pinocchio_version()],
        "source": _cache.source_digest("plant.bounds", "plant.operational", "plant.robots", "spec", "status",
                                       "tolerances"),
    })


def _compute_pose_bounds(arm: Arm6, box: PoseBox, samples: int, seed: int, refine: bool, sf: float,
                         show_progress: bool | None) -> BoundsResult:
    """:func:`compute_pose_bounds` without the disk cache (arguments validated, coordinates matched)."""
    ws = box.workspace
    lo = np.asarray(box.lower, dtype=float)
    hi = np.asarray(box.upper, dtype=float)
    text = (f"p in {list(ws.lower)} .. {list(ws.upper)} m × φ in {list(box.orientation_lower)} .. "
            f"{list(box.orientation_upper)} rad")
    result = _search(arm, ws, lo, hi, samples, seed, refine, sf, show_progress, text)
    kept = tuple(n.replace(PROVEN_HINT, PROVEN_HINT_6DOF) for n in result.notes)
    notes = (*kept, "6-DOF: position and orientation; λ_m, λ_M, Φ in kg and σ_min(J_x) in m/rad "
             f"depend on L = {box.coordinates.length_scale:g} m")
    return dataclasses.replace(result, coordinates=coordinates_document(arm, box), notes=notes)


def _exact_point(result: BoundsResult, robot: PointRobot, workspace: Workspace, sf: float) -> BoundsResult:
    """The point model's bounds in closed form (:meth:`PointRobot.exact_bounds`): exact, not sampled.

    The search's locations are kept (they attain the closed forms), and so is its own
    result in ``branches`` (the sampled values, which recover the closed forms); σ_min(J) is
    left out of the top level, since J = I (q = x) is dimensionless and never singular.
    """
    lm, lM, phi = robot.exact_bounds(workspace)
    return dataclasses.replace(
        result, lambda_min=lm / sf, lambda_max=lM * sf, phi=phi * sf, sigma_min_J=None,
        sigma_min_J_at=None, kind=GUARANTEED,
        notes=("exact closed-form bounds of the analytic point model over the box; J = I "
               "(q = x), so there is no singularity",),
    )


def _bound_branch(
    ev: _Evaluator,
    pts: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    refine: bool,
    sf: float,
    bar,  # noqa: ANN001 - progress bar
) -> BranchBounds:
    """Sample, then refine, the four extremes on the evaluator's branch."""
    n = len(pts)
    m = len(lo)
    nq = ev.robot.nq
    center = 0.5 * (lo + hi)
    Q = np.empty((n, nq))
    Bs = np.empty((n, m, m))
    Ds = np.empty((n, m, m, m))
    sig = np.empty(n)
    q_c = ev.ik(center, None)
    # Continuation: visit the points outwards from the centre and seed each IK with the
    # solution at the nearest point already solved, so that Newton stays on the branch.
    order = np.argsort(np.linalg.norm((pts - center) / np.where(hi > lo, hi - lo, 1.0), axis=1))
    solved_x = np.empty((n + 1, m))
    solved_q = np.empty((n + 1, nq))
    solved_x[0], solved_q[0] = center, q_c
    # In 6-D the neighbours are farther apart: the guess is the first-order prediction
    # q_near + J⁻¹(x_near)(x − x_near) (3-D keeps the neighbour's q itself).
    predict = m != 3
    solved_Jinv: list[np.ndarray | None] = [None] * (n + 1)
    for k, p in enumerate(order, start=1):
        near = int(np.argmin(np.sum((solved_x[:k] - pts[p]) ** 2, axis=1)))
        guess = solved_q[near]
        if predict and solved_Jinv[near] is not None:
            guess = guess + solved_Jinv[near] @ (pts[p] - solved_x[near])
        pt = ev.at(pts[p], guess)
        Q[p], Bs[p], Ds[p], sig[p] = pt.q, pt.B, pt.dB, pt.sigma
        solved_x[k], solved_q[k] = pts[p], pt.q
        solved_Jinv[k] = pt.Jinv
        if k % 64 == 0:
            bar.advance(64)
    bar.advance(n % 64)
    lam = np.linalg.eigvalsh(Bs)
    bad = ~np.all(np.isfinite(lam), axis=1) | (lam[:, 0] <= 0.0)
    if np.any(bad):  # the robot model check samples joint space; this is the box itself
        p = int(np.flatnonzero(bad)[0])
        x, q = pts[p], Q[p]
        raise RobotModelError(
            f"{ev.robot.name}: the inertia matrix B(x) is not positive definite at x = ({x[0]:.4g}, {x[1]:.4g}, "
            f"{x[2]:.4g}) m (q = ({q[0]:.4g}, {q[1]:.4g}, {q[2]:.4g}), branch {ev.branch}; smallest eigenvalue "
            f"{lam[p, 0]:.4g} kg); an arm's kinetic energy is positive: check the masses and inertias of its links "
            "(see 'robot model check' in the docs' robot page).")
    phis, dirs = phi_unit(Ds)
    lam_min_v, lam_max_v = lam[:, 0], lam[:, -1]
    best: dict[str, tuple[float, np.ndarray, np.ndarray, np.ndarray | None]] = {}
    for key, vals, sign in (
        ("lambda_min", lam_min_v, 1.0),
        ("lambda_max", lam_max_v, -1.0),
        ("phi", phis, -1.0),
        ("sigma", sig, 1.0),
    ):
        p = int(np.argmin(sign * vals))
        best[key] = (float(vals[p]), pts[p].copy(), Q[p].copy(), dirs[p].copy() if key == "phi" else None)
        if refine:
            for p0 in np.argsort(sign * vals)[:_REFINE_STARTS]:
                cand = _refine(ev, key, pts[p0], Q[p0], lo, hi)
                if cand is not None and sign * cand[0] < sign * best[key][0]:
                    best[key] = cand
                bar.advance(1)

    lm, lM, ph, sg = best["lambda_min"], best["lambda_max"], best["phi"], best["sigma"]
    e_max = ev.ws.e_max

    def ext(b: tuple[float, np.ndarray, np.ndarray, np.ndarray | None], scale: float = 1.0) -> Extremum:
        d = None if b[3] is None else tuple(float(c) for c in b[3])
        return Extremum(
            value=float(b[0] * scale),
            x=tuple(float(c) for c in b[1]),  # type: ignore[arg-type]
            q=tuple(float(c) for c in b[2]),  # type: ignore[arg-type]
            direction=d,  # type: ignore[arg-type]
            branch=ev.branch,
        )

    return BranchBounds(
        name=ev.branch,
        lambda_min=lm[0] / sf,
        lambda_max=lM[0] * sf,
        phi=ph[0] * e_max * sf,
        sigma_min_J=sg[0],
        lambda_min_at=ext(lm),
        lambda_max_at=ext(lM),
        phi_at=ext(ph, e_max),
        sigma_min_J_at=ext(sg),
        evaluations=ev.count,
    )


def _refine(
    ev: _Evaluator, key: str, x0: np.ndarray, q0: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray | None] | None:
    """Bounded local search of one extreme from a sample; returns (value, x, q, e) or None."""
    from scipy.optimize import minimize

    free = hi > lo
    if not np.any(free):
        return None
    span = np.where(free, hi - lo, 1.0)
    sign = 1.0 if key in ("lambda_min", "sigma") else -1.0
    state: dict[str, Any] = {"q": q0.copy(), "e": None}
    # In 6-D the sweep of directions dominates a refinement step: the ascent there starts
    # from the previous step's maximiser (the final value below is a full sweep again).
    warm = len(lo) != 3

    def full(z: np.ndarray) -> np.ndarray:
        x = lo.copy()
        x[free] = lo[free] + z * span[free]
        return np.clip(x, lo, hi)

    def fun(z: np.ndarray) -> tuple[float, np.ndarray]:
        pt = ev.at(full(z), state["q"])
        state["q"] = pt.q
        if key == "phi":
            vals, e = phi_unit(pt.dB, start=state["e"] if warm else None)
            if warm:
                state["e"] = e[0]
            return sign * float(vals[0]), np.zeros(int(free.sum()))  # gradient by finite differences
        if key == "sigma":
            # ∂σ_min/∂x_i = u^T (∂J/∂x_i) v for the smallest singular triple (simple σ).
            g = np.einsum("a,iab,b->i", pt.u, pt.dJx, pt.v)
            val = pt.sigma
        else:
            w, V = np.linalg.eigh(pt.B)
            v = V[:, 0] if key == "lambda_min" else V[:, -1]
            val = float(w[0] if key == "lambda_min" else w[-1])
            g = np.einsum("a,iab,b->i", v, pt.dB, v)  # ∂λ/∂x_i = vᵀ D_i v (simple eigenvalue)
        return sign * val, sign * (g[free] * span[free])

    z0 = ((x0 - lo) / span)[free]
    bounds = [(0.0, 1.0)] * int(free.sum())
    if key == "phi":
        # 6-D: each finite-difference gradient costs seven evaluations; fewer iterations
        res = minimize(lambda z: fun(z)[0], z0, method="L-BFGS-B", bounds=bounds,
                       options={"maxiter": 40 if len(lo) == 3 else 12, "eps": 1e-6})
    else:
        res = minimize(fun, z0, jac=True, method="L-BFGS-B", bounds=bounds, options={"maxiter": 60})
    x = full(np.clip(res.x, 0.0, 1.0))
    pt = ev.at(x, state["q"])
    if key == "phi":
        val_arr, e = phi_unit(pt.dB)
        return float(val_arr[0]), x, pt.q, e[0]
    if key == "sigma":
        return pt.sigma, x, pt.q, None
    w = np.linalg.eigvalsh(pt.B)
    return float(w[0] if key == "lambda_min" else w[-1]), x, pt.q, None


def plant_bounds_for(problem: Problem, *, show_progress: bool | None = None) -> BoundsResult:
    """The plant bounds a problem calls for.

    Parameters
    ----------
    problem : Problem
        With ``bounds`` given, they are wrapped as they are (``kind = "given"``). Otherwise
        the robot of ``problem.robot`` (with its payload) is loaded and bounded over
        ``problem.workspace`` by :func:`compute_bounds` (a 6-DOF problem, ``dof = 6``: the
        6-joint arm over its pose box by :func:`compute_pose_bounds`) with default settings (once per
        robot spec and box in a process: the result is deterministic and frozen, and is
        reused by later calls and by :func:`simulation_branch`).
    show_progress : bool, optional
        Progress bar (None: only on a terminal).

    Returns
    -------
    BoundsResult
    """
    if problem.bounds is not None:
        b = problem.bounds
        return BoundsResult(
            lambda_min=b.lambda_min,
            lambda_max=b.lambda_max,
            phi=b.phi,
            sigma_min_J=None,
            kind=USER,
            robot=problem.robot.name if problem.robot is not None else "user",
            workspace=problem.workspace,
            notes=(f"bounds given in the problem file (source: {b.source})",),
        )
    assert problem.robot is not None and problem.workspace is not None  # Problem validates this
    return _robot_bounds(problem.robot, problem.workspace, show_progress)


# The default search is deterministic (seeded Sobol points, deterministic refinement) and its
# result is frozen, so one process computes it once per (robot spec, box): ``tune`` and the
# simulations that follow it (which need the branch of the worst λ_M) share it. A URDF file
# edited while the process runs is not seen again.
_CACHE_SIZE = 16
_ROBOT_BOUNDS: dict[tuple[RobotSpec, Workspace], BoundsResult] = {}


def _robot_bounds(spec: RobotSpec, workspace: Workspace, show_progress: bool | None) -> BoundsResult:
    key = (spec, workspace)
    hit = _ROBOT_BOUNDS.get(key)
    if hit is None and spec.dof == 6:
        # A 6-DOF problem: the 6×6 B of x = (p, L·φ) over the pose box of its [workspace]
        # (Problem has filled R₀, the orientation box and L).
        from lyapforce.plant.operational import load_arm6

        box = workspace.pose_box()
        hit = compute_pose_bounds(load_arm6(spec, box.coordinates), box, show_progress=show_progress)
        _remember(key, hit)
    if hit is None:
        hit = compute_bounds(load_robot(spec), workspace, show_progress=show_progress)
        _remember(key, hit)
    return hit


def _remember(key: tuple[RobotSpec, Workspace], hit: BoundsResult) -> None:
    """Keep ``hit`` in the per-process cache, dropping the oldest entry when it is full."""
    if len(_ROBOT_BOUNDS) >= _CACHE_SIZE:
        _ROBOT_BOUNDS.pop(next(iter(_ROBOT_BOUNDS)))
    _ROBOT_BOUNDS[key] = hit


def simulation_branch(problem: Problem, robot: Robot) -> str:
    """The IK branch a simulation of ``problem`` on ``robot`` starts on.

    A named ``workspace.branch`` is used as it is. For ``"worst"`` (the default) it is the
    branch on which the problem's arm has its largest λ_M over the box (the worst case of
    :func:`plant_bounds_for`'s search, computed once per robot and box in a process and
    shared with it); a robot with one branch (the point model) uses it.

    Parameters
    ----------
    problem : Problem
        Its ``workspace.branch`` and, for ``"worst"``, its ``robot`` and ``workspace``.
    robot : Robot
        The model the simulation runs on.

    Returns
    -------
    str
        One of ``robot.branch_names``.
    """
    names = getattr(robot, "branch_names", (SINGLE_BRANCH,))
    ws = problem.workspace
    branch = ws.branch if ws is not None else WORST_BRANCH
    if branch != WORST_BRANCH:
        return branch
    if len(names) == 1 or ws is None or problem.robot is None:
        return names[0]
    at = _robot_bounds(problem.robot, ws, False).lambda_max_at
    assert at is not None and at.branch is not None
    return at.branch
