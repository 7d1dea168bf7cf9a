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
a scrambled Sobol sequence), solves the inverse kinematics on the stated branch at each
point, evaluates ``B`` and the exact ``∂B/∂x`` (:meth:`lyapforce.robots.Robot.dB_dx`),
searches unit directions ``e`` (a Fibonacci half-sphere, then an alternating
``e ← w(v)/‖w(v)‖``, ``v ← top eigenvector`` ascent), and refines each extreme with a
bounded local optimiser (``scipy.optimize.minimize``, L-BFGS-B). The result is a *sampled
estimate*, not a guaranteed bound: nothing certifies that no sharper extreme hides between
samples. ``safety_factor`` inflates λ_M and Φ and deflates λ_m to cover that risk.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from . import tolerances as tol
from ._progress import progress_bar
from .errors import RobotModelError, SingularWorkspaceError, SpecError
from .robots import Robot, load_robot
from .spec import PlantBounds, Problem, Workspace
from .status import BoundsKind

__all__ = [
    "Extremum",
    "BoundsResult",
    "compute_bounds",
    "plant_bounds_for",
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


@dataclass(frozen=True)
class Extremum:
    """Where an extreme value occurs.

    Attributes
    ----------
    value : float
        The raw value there (before any safety factor): kg for λ, kg for Φ (already times
        e_max), m/rad for σ_min(J).
    x : (3,) tuple
        Operational point in the base frame, m.
    q : (3,) tuple
        Joint configuration, rad (or m).
    direction : (3,) tuple, optional
        For Φ: the unit error direction ``e/‖e‖`` attaining it.
    """

    value: float
    x: Vec3
    q: Vec3
    direction: Vec3 | None = None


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
        Locations (x, q) of each extreme, with raw values.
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
        The box, e_max and IK branch.
    refined : bool
        Whether local refinement ran.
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
    notes: tuple[str, ...] = field(default_factory=tuple)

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
            lines.append(f"  lambda_min  = {self.lambda_min:.6g} kg" + _at(self.lambda_min_at))
        lines.append(f"  lambda_max  = {self.lambda_max:.6g} kg" + _at(self.lambda_max_at))
        lines.append(f"  phi         = {self.phi:.6g} kg" + _at(self.phi_at))
        if self.sigma_min_J is not None:
            lines.append(f"  sigma_min_J = {self.sigma_min_J:.4g} m/rad" + _at(self.sigma_min_J_at))
        if self.workspace is not None:
            w = self.workspace
            lines.append(
                f"  workspace   = {list(w.lower)} .. {list(w.upper)} m, e_max = {w.e_max:g} m, "
                f"branch {w.branch}; {self.samples} samples, {self.evaluations} evaluations"
            )
        lines.extend(f"  note: {n}" for n in self.notes)
        return "\n".join(lines)


def _at(e: Extremum | None) -> str:
    if e is None:
        return ""
    return f"   at x = {_fmt(e.x)} m, q = {_fmt(e.q)}"


def _fmt(v: Vec3) -> str:
    return "(" + ", ".join(f"{c:.4g}" for c in v) + ")"


# --------------------------------------------------------------------------- φ(x)
def _half_sphere(n: int) -> np.ndarray:
    """``n`` nearly uniform unit vectors on the half-sphere z >= 0 (Fibonacci lattice)."""
    i = np.arange(n) + 0.5
    z = 1.0 - i / n  # (0, 1]
    r = np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    t = math.pi * (3.0 - math.sqrt(5.0)) * i
    return np.stack([r * np.cos(t), r * np.sin(t), z], axis=1)


def phi_unit(D: np.ndarray, *, directions: int = DEFAULT_DIRECTIONS) -> tuple[np.ndarray, np.ndarray]:
    """``φ = max_{‖e‖=1} ‖Σ e_i D_i‖`` (spectral norm) for a stack of derivative tensors.

    Parameters
    ----------
    D : (n, 3, 3, 3) or (3, 3, 3) array
        ``D[p, i] = ∂B/∂x_i`` at point p (symmetric 3×3 each).
    directions : int
        Unit directions sampled before the ascent.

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
    dirs = _half_sphere(directions)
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


class _Evaluator:
    """Inverse kinematics + B, ∂B/∂x at points of the box, counting evaluations."""

    def __init__(self, robot: Robot, workspace: Workspace) -> None:
        self.robot = robot
        self.ws = workspace
        self.count = 0

    def ik(self, x: np.ndarray, q_guess: np.ndarray | None) -> np.ndarray:
        try:
            return self.robot.ik(x, branch=self.ws.branch, q_guess=q_guess)
        except RobotModelError:
            raise SingularWorkspaceError(
                f"workspace point x = {_fmt(tuple(x))} m is not reachable by {self.robot.name} on the "
                f"{self.ws.branch!r} branch within its joint limits; shrink or move the workspace box "
                "(or try another --branch)."
            ) from None

    def at(self, x: np.ndarray, q_guess: np.ndarray | None) -> _Point:
        """The quantities at ``x`` (IK seeded with ``q_guess``); refuses singular points."""
        self.count += 1
        q = self.ik(x, q_guess)
        J, _Jinv, B, dB, dJx = self.robot._point_data(q)
        U, s, Vt = np.linalg.svd(J)
        if s[-1] < tol.SIGMA_MIN_J_THRESHOLD:
            raise SingularWorkspaceError(
                f"{self.robot.name} is near a singularity in the workspace: sigma_min(J) = {s[-1]:.4g} m/rad "
                f"< threshold {tol.SIGMA_MIN_J_THRESHOLD:g} at x = {_fmt(tuple(x))} m, q = {_fmt(tuple(q))}; "
                "B(x) grows without bound there. Shrink the box or move it away from that point."
            )
        return _Point(q, B, dB, float(s[-1]), U[:, -1], Vt[-1], dJx)


def _structured_points(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Corners, edge midpoints, face centres and the centre of the box (27 points)."""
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
        The arm (:func:`lyapforce.robots.load_robot`).
    workspace : Workspace
        Box in the base frame (m), error radius ``e_max`` (m) and IK branch.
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
        ``kind = "sampled estimate"``.

    Raises
    ------
    SingularWorkspaceError
        If a point of the box is unreachable on the branch or has σ_min(J) below
        ``tolerances.SIGMA_MIN_J_THRESHOLD`` (the message names the point).
    SpecError
        For ``samples < 0``, ``safety_factor < 1`` or a workspace that is not a Workspace.
    """
    if not isinstance(workspace, Workspace):
        raise SpecError("workspace", f"expected a Workspace, got {type(workspace).__name__}.")
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 0:
        raise SpecError("samples", f"must be an integer >= 0, got {samples!r}.")
    sf = float(safety_factor)
    if not math.isfinite(sf) or sf < 1.0:
        raise SpecError("safety_factor", f"must be a finite number >= 1 (1 means none), got {safety_factor!r}.")
    lo = np.asarray(workspace.lower, dtype=float)
    hi = np.asarray(workspace.upper, dtype=float)
    pts = _structured_points(lo, hi)
    if samples > 0:
        from scipy.stats import qmc  # imported here: scipy.stats costs ~0.3 s at import

        sob = qmc.Sobol(d=3, scramble=True, seed=seed)
        m = int(math.ceil(math.log2(max(samples, 1))))
        u = sob.random_base2(m)[:samples]
        pts = np.vstack([pts, lo + (hi - lo) * u])
    pts = _unique_rows(pts)
    n = len(pts)
    ev = _Evaluator(robot, workspace)
    center = 0.5 * (lo + hi)
    refine_starts = 4 * _REFINE_STARTS if refine else 0

    Q = np.empty((n, 3))
    Bs = np.empty((n, 3, 3))
    Ds = np.empty((n, 3, 3, 3))
    sig = np.empty(n)
    with progress_bar(n + refine_starts, f"bounds {robot.name}", show=show_progress) as bar:
        q_c = ev.ik(center, None)
        # Continuation: visit the points outwards from the centre and seed each IK with the
        # solution at the nearest point already solved, so that Newton stays on the branch.
        order = np.argsort(np.linalg.norm((pts - center) / np.where(hi > lo, hi - lo, 1.0), axis=1))
        solved_x = np.empty((n + 1, 3))
        solved_q = np.empty((n + 1, 3))
        solved_x[0], solved_q[0] = center, q_c
        for k, p in enumerate(order, start=1):
            near = int(np.argmin(np.sum((solved_x[:k] - pts[p]) ** 2, axis=1)))
            pt = ev.at(pts[p], solved_q[near])
            Q[p], Bs[p], Ds[p], sig[p] = pt.q, pt.B, pt.dB, pt.sigma
            solved_x[k], solved_q[k] = pts[p], pt.q
            if k % 64 == 0:
                bar.advance(64)
        bar.advance(n % 64)
        lam = np.linalg.eigvalsh(Bs)
        phis, dirs = phi_unit(Ds)
        lam_min_v, lam_max_v = lam[:, 0], lam[:, -1]
        # (objective to minimise, sample values to rank starts)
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
                order = np.argsort(sign * vals)[:_REFINE_STARTS]
                for p0 in order:
                    cand = _refine(ev, key, pts[p0], Q[p0], lo, hi)
                    if cand is not None and sign * cand[0] < sign * best[key][0]:
                        best[key] = cand
                    bar.advance(1)

    lm, lM, ph, sg = best["lambda_min"], best["lambda_max"], best["phi"], best["sigma"]
    e_max = workspace.e_max

    def ext(b: tuple[float, np.ndarray, np.ndarray, np.ndarray | None], scale: float = 1.0) -> Extremum:
        d = None if b[3] is None else tuple(float(c) for c in b[3])
        return Extremum(
            value=float(b[0] * scale),
            x=tuple(float(c) for c in b[1]),  # type: ignore[arg-type]
            q=tuple(float(c) for c in b[2]),  # type: ignore[arg-type]
            direction=d,  # type: ignore[arg-type]
        )

    return BoundsResult(
        lambda_min=lm[0] / sf,
        lambda_max=lM[0] * sf,
        phi=ph[0] * e_max * sf,
        sigma_min_J=sg[0],
        kind=SAMPLED,
        robot=robot.name,
        workspace=workspace,
        safety_factor=sf,
        samples=n,
        evaluations=ev.count,
        refined=bool(refine),
        notes=(
            f"sampled estimate over {n} points of the box"
            + (" with local refinement of each extreme" if refine else "")
            + "; not a guaranteed bound (use safety_factor for margin)",
        ),
        lambda_min_at=ext(lm),
        lambda_max_at=ext(lM),
        phi_at=ext(ph, e_max),
        sigma_min_J_at=ext(sg),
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
    state = {"q": q0.copy()}

    def full(z: np.ndarray) -> np.ndarray:
        x = lo.copy()
        x[free] = lo[free] + z * span[free]
        return np.clip(x, lo, hi)

    def fun(z: np.ndarray) -> tuple[float, np.ndarray]:
        pt = ev.at(full(z), state["q"])
        state["q"] = pt.q
        if key == "phi":
            val = float(phi_unit(pt.dB)[0][0])
            return sign * val, np.zeros(int(free.sum()))  # gradient by finite differences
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
        res = minimize(lambda z: fun(z)[0], z0, method="L-BFGS-B", bounds=bounds,
                       options={"maxiter": 40, "eps": 1e-6})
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
        ``problem.workspace`` by :func:`compute_bounds` with default settings.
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
    robot = load_robot(problem.robot)
    return compute_bounds(robot, problem.workspace, show_progress=show_progress)
