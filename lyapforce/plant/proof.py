r"""Proven plant bounds λ_m, λ_M, Φ and σ_min(J) over a workspace box, eqs. (28) and (37).

:func:`lyapforce.plant.bounds.compute_bounds` *estimates* the bounds the stability conditions
(41)-(43) need by sampling the box. :func:`proven_bounds` *proves* them: every number it
returns is a rigorous bound for every point of the box, obtained by branch and bound with
validated (ball) arithmetic — python-flint's ``arb``, which rounds outwards in every
operation. Samples only guide the search (where to split, when to stop) and give the
"sampled" values printed beside the proven ones; no proven number rests on a sample.

The proof, for a Pinocchio arm on one IK branch over the workspace box ``W``:

1. **The branch's image, enclosed.** A joint box ``Q0`` is built around the branch's IK
   solutions on a grid of ``W`` (:meth:`lyapforce.plant.robots.Robot.ik`, a guide only: grid
   points where it finds no solution are left out) and *proved* to contain the whole image
   ``q_b(W)``: it contains the branch solution ``q*`` at the centre of ``W``, and the
   forward kinematics of each of its six faces misses ``W`` (checked in ball arithmetic on
   face pieces, bisected until each one is excluded). The branch solution ``q_b`` is
   continuous on the connected ``W``, so it cannot cross a face and ``q_b(W) ⊂ Q0``.
   ``Q0`` is clipped to the joint limits, so the check also proves that the branch stays
   within them over the box.
2. **Plant quantities over joint boxes.** The search bisects ``Q0``. Each joint box is
   first shrunk to the configurations in it that can map into ``W`` (a preconditioned
   Gauss-Seidel step on the mean-value form of the forward kinematics); a box left empty,
   or whose forward-kinematics enclosure misses ``W``, holds no point of the image and is
   dropped.
   On the others, the whole computation — forward kinematics, ``J``, ``∂J/∂q``, ``B_Q``,
   ``∂B_Q/∂q`` from the Pinocchio model's own parameters (:mod:`lyapforce.plant.intervals`),
   then ``B = J^{-T} B_Q J^{-1}`` (3a) and ``D_i = ∂B/∂x_i`` (the formula of
   :mod:`lyapforce.plant.robots`) — runs in second-order forms about the box centre
   (:class:`lyapforce.plant.intervals.QMat`, a Taylor model): each quantity is its value,
   gradient and second-order coefficients at ``q_c``, exact up to rounding, plus a ball
   remainder of third order in the box size,
   ``F(q) ∈ F(q_c) + Σ_k ∂_kF(q_c) dq_k + Σ_{k≤n} P_kn dq_k dq_n + r_F``. Products put only
   third-order terms into the remainder, ``sin``/``cos`` their Lagrange remainders, and the
   inverse of J is expanded about ``J(q_c)^{-1}`` (``E = J(q_c)^{-1}(J − J(q_c))``,
   ``J^{-1} = (I − E + E² − E³(I + E)^{-1}) J(q_c)^{-1}``). Unlike the interval inverse of J
   over the box, whose every occurrence would vary independently, this keeps the
   cancellation between the large terms of ``D``: measured on UR5 joint boxes of half-width
   0.02 rad, the largest radius of an entry of ``D`` is 7.6 kg/m (the entries' actual
   half-spread: 5.5; the interval inverse gave 143, first-order forms 27) and of ``B``
   0.74 kg (0.6; 5.8 and 1.5). The linear part is kept apart for the eigenvalue bounds
   below (mean-value sets ``C + Σ_k L_k dq_k``, ``C`` = value, quadratic part and
   remainder). Boxes straddling the boundary of ``W`` also cover configurations just
   outside it, which only makes the bounds safer.
3. **Eigenvalues and norms, bounded.** For a ball matrix with midpoint ``S`` and radius
   ``R``, Weyl's inequality ``λ(S) − ‖R‖₂ ≤ λ(B) ≤ λ(S) + ‖R‖₂`` with
   ``‖R‖₂ ≤ min(‖R‖_F, max row sum)``; the midpoint's eigenvalues are computed in floating
   point and then *proved* by checking that ``μI − S`` (or ``S − νI``) is positive
   definite (Sylvester's criterion in ball arithmetic). Sharper: the mean-value form
   rotated into the midpoint's eigenvectors with scaled Gershgorin discs and Ostrowski's
   theorem, and for λ(B) the inverse-free test ``B_Q − μ JᵀJ ≻ 0 ⇔ λ_min(B) > μ``
   (``μ JᵀJ − B_Q ≻ 0 ⇔ λ_max(B) < μ``). σ_min(J) likewise, through the midpoint's SVD.
   For Φ, ``φ = max_{‖e‖=1} ‖Σ e_i D_i‖`` (the definition of :mod:`lyapforce.plant.bounds`,
   ``Φ = e_max φ``): first ``φ ≤ ‖[vec D_1, vec D_2, vec D_3]‖₂`` (a Frobenius bound), and
   when that is not tight enough, a covering of the unit sphere by cells of the cube's
   faces: if the maximiser ``e*`` lies in a cell of angular radius δ around the unit
   ``e_C``, then ``‖Σ e_{C,i} D_i‖ ≥ |v*ᵀ(Σ e_{C,i} D_i)v*| = φ cos∠(e_C, e*) ≥ φ cos δ``,
   so ``φ ≤ max_C ‖Σ e_{C,i} D_i‖ / cos δ_C`` — a bound of second order in the cell size,
   refined only in the cells that need it. In a cell whose direct bound is not enough, the
   norm is bounded through the linear part of the forms (``Σ e_{C,i} D_i`` in the mean-value
   set, rotated into the midpoint's eigenvectors, as for λ(B)), so that its excess over the
   centre's value is the first-order change of the eigenvalues rather than the entries' radii.

**Two engines, the same mathematics.** ``ProofSettings.engine = "arb"`` evaluates every joint
box's forms and bounds above in python-flint balls, box by box (the reference).
``"batched"`` (the default) splits up to :data:`BATCH` open boxes at once and evaluates their
children together in :mod:`lyapforce.plant.mrforms`: the same forms, ``B``, ``D_i``, the first
λ and σ_min(J) bounds, the pencil test, the Frobenius bound and the covering of the sphere, in
float64 midpoint-radius arithmetic whose rounding errors are all bounded (round to nearest;
that module's docstring), so each enclosure still holds for every configuration of its box.
A box whose batched evaluation fails (a value out of range, an inverse not proved) is
evaluated in arb, or left without an enclosure and split. The enclosures of the two engines
differ by rounding and the order of evaluation only, so their searches take nearly the same
boxes and prove nearly the same bounds.

The analytic :class:`~lyapforce.plant.robots.PointRobot` (``q = x``) is searched directly over
boxes of ``W``. Boxes are bisected, worst first, until on each box the proven bounds of
λ_m, λ_M and Φ are within ``tol`` (relative) of the best values actually attained (the
sampled estimate, or a box centre inside ``W`` when that is more extreme), or a budget runs
out; σ_min(J) has to be proved positive on every box (no singularity, and the covering
argument below) and is reported with its gap, but no box is split for σ alone. For the
worst case over branches, each branch is told the worst case's sampled extremes
(``attained``): a branch that does not set the worst case stops once its bounds are within
``tol`` of the worst case's — a stopping rule only, no bound rests on it — and the branches
run as one process each, so that those that stop early leave their CPU to the others.

**Reachability, proved.** That every point of ``W`` has an IK solution in ``Q0`` follows
from three hypotheses, each checked by the code (a failing one refuses the box with a
message naming it; there is no fallback):

(i) the faces of ``Q0`` map outside ``W`` (step 1; :class:`ProofCoverageError` otherwise);
(ii) σ_min(J) has a proved positive lower bound on every joint box the search keeps, and
     the boxes it drops (or cuts off by contraction) hold no configuration mapping into
     ``W`` (step 2 and 3; :class:`ProofSingularError` otherwise);
(iii) ``fk(q*)`` lies in the interior of ``W``, proved in ball arithmetic at the seed
      ``q*`` (the robot's IK at the centre; :class:`ProofCoverageError` otherwise).

Then ``f = fk`` restricted to ``U = int Q0 ∩ fk⁻¹(int W)`` is a local homeomorphism onto
an open subset of ``int W`` (inverse function theorem, by (ii)), and proper: for a compact
``K ⊂ int W``, ``fk⁻¹(K) ∩ Q0`` is closed in the compact ``Q0`` and misses its boundary
by (i), so it is a compact subset of ``U``. A proper map into a locally compact Hausdorff
space is closed, so ``f(U)`` is open and closed in the connected ``int W``, and non-empty
by (iii): ``f(U) = int W`` (``f`` is a covering map, and the branch is its lift through
``q*``). A point on the boundary of ``W`` is a limit of interior points whose solutions in
the compact ``Q0`` have a convergent subsequence, whose limit solves it by continuity. So
every point of the box is reachable with a solution in ``Q0`` — proved, not sampled.

What is proved, exactly: every point of the box has an IK solution inside ``Q0``; every
IK solution inside ``Q0`` of every point of the box satisfies the bounds; and the branch's
solution, continued from the robot's own IK at the box centre, stays inside ``Q0``. The
one modelling assumption is the meaning of a branch: a continuous IK solution over the
box. A box reaching a point where σ_min(J) is below
``tolerances.SIGMA_MIN_J_THRESHOLD`` while the proven lower bound there is not positive is
refused as touching (or nearing) a singularity, as the sampled search refuses it.

Scope. The bounds hold for the arm on the named branch over the box; the theorem's
``‖e‖ ≤ e_max`` must stay inside the box for them to apply along the motion, which
:func:`proven_bounds` checks when given the equilibrium ``x_inf``. For ``branch="worst"``
the set of branches is *chosen*, not proved complete: the branches the inverse kinematics
finds at the box centre, less those the sampled estimate finds without a solution at a
sampled point of the box. Each branch kept is proved to cover the box as above; a branch
that the IK misses at the centre is not bounded (the result's note says so).
"""

from __future__ import annotations

import dataclasses
import heapq
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from flint import arb, arb_mat

from lyapforce import tolerances as tol_mod
from lyapforce.errors import (
    ProofBudgetError,
    ProofCoverageError,
    ProofError,
    ProofSingularError,
    RobotModelError,
    SingularWorkspaceError,
    SpecError,
)
from lyapforce.plant import mrforms
from lyapforce.plant.bounds import BoundsResult, compute_bounds, phi_unit
from lyapforce.plant.intervals import (
    _PHI_CELLS,
    ChainEvaluator,
    QMat,
    _eig_bounds,
    _eig_bounds_mv,
    _intersect,
    _pencil_bounds,
    _phi_frobenius,
    _phi_mid,
    _phi_ub,
    _sigma_min_lb,
    _sigma_min_lb_mv,
    chain_from_pinocchio,
    down,
    hull,
    qmat_of_batch,
    up,
)
from lyapforce.plant.robots import PinocchioRobot, PointRobot, Robot
from lyapforce.runtime.forkmap import fork_map
from lyapforce.runtime.options import merged_options
from lyapforce.spec import PlantBounds, Workspace, to_dict
from lyapforce.status import BoundsKind

__all__ = [
    "ProofSettings",
    "PROVEN",
    "WORST",
    "ProvenBounds",
    "ProofError",
    "ProofBudgetError",
    "ProofCoverageError",
    "ProofSingularError",
    "proven_bounds",
    "DEFAULT_TOL",
    "DEFAULT_MAX_BOXES",
    "DEFAULT_TIME_LIMIT",
]

Vec3 = tuple[float, float, float]

#: ``kind`` of bounds proved by :func:`proven_bounds` (:class:`~lyapforce.status.BoundsKind`).
PROVEN = BoundsKind.PROVEN
#: ``branch`` value asking for the worst case over every branch reachable at the box centre.
WORST = "worst"
#: Default relative gap between each proven bound and the best attained value.
DEFAULT_TOL = 0.05
#: Default budget: boxes evaluated.
DEFAULT_MAX_BOXES = 20000
#: Default budget: wall-clock seconds.
DEFAULT_TIME_LIMIT = 120.0
#: Longest budget a proof accepts, s (ten days): a longer (or infinite) one is refused.
MAX_TIME_LIMIT = 864000.0

_MIN_WIDTH_RTOL = 1e-6  # boxes are not split below this fraction of the initial box's largest edge
_QUANTITIES = ("lambda_min", "lambda_max", "phi", "sigma_min_J")


# --------------------------------------------------------------------------- result
@dataclass(frozen=True)
class ProvenBounds:
    """Rigorous λ_m, λ_M (37), Φ (28) and σ_min(J) over a box, beside the sampled ones.

    Attributes
    ----------
    lambda_min, lambda_max : float
        Proven ``λ_m ≤ eig B(x) ≤ λ_M`` for every x in the box, kg.
    phi : float
        Proven ``Φ ≥ ‖Σ e_i ∂B/∂x_i‖`` for every x in the box and ``‖e‖ ≤ e_max``, kg.
    sigma_min_J : float
        Proven lower bound of σ_min(J) over the box, m/rad (> 0: no singularity).
    sampled_lambda_min, sampled_lambda_max, sampled_phi, sampled_sigma_min_J : float or None
        The sampled estimate of :func:`lyapforce.plant.bounds.compute_bounds` (None when it
        was not run or refused the box).
    attained_lambda_min, attained_lambda_max, attained_phi, attained_sigma_min_J : float
        The most extreme value actually found at a point of the box on this branch (the
        sampled estimate or a box centre of the proof), which the proven bound must bracket
        (for ``branch="worst"``, the worst over the branches).
    gap_lambda_min, gap_lambda_max, gap_phi, gap_sigma_min_J : float
        Relative gap between proven and attained values, ``|proven − attained| / attained``.
    kind : str
        ``"proven"``.
    robot, branch : str
        Model name and IK branch.
    workspace : Workspace
        The box (m); its ``e_max`` and ``branch`` are the ones used.
    e_max : float
        Error radius of (28), m.
    tol : float
        Relative gap target.
    boxes : int
        Boxes evaluated; ``leaves`` of them form the final partition.
    seconds : float
        Wall time, s.
    x_inf : (3,) tuple or None
        The equilibrium whose error ball was checked; ``error_ball_inside`` says whether
        ``‖x − x_inf‖ ≤ e_max`` lies inside the box (None: not checked).
    worst_boxes : dict
        For each quantity, the ``(lower, upper)`` corners of the box that sets it, in the
        search's coordinates (``coordinates``).
    extreme_branches : dict
        For each quantity (``lambda_min``, ``lambda_max``, ``phi``, ``sigma_min_J``), the IK
        branch whose box sets it (for ``branch="worst"``, the branch of the worst case).
    coordinates : str
        ``"joint"`` (rad or m: the search ran over joint boxes) or ``"operational"`` (m).
    face_pieces : int
        Pieces of the initial joint box's faces checked to prove it holds the branch.
    branches : tuple of ProvenBounds
        For ``branch="worst"``: the result on each branch, the top-level values being the
        worst case over them (empty otherwise).
    notes : tuple of str
    pose : dict or None
        6-DOF (:func:`lyapforce.plant.proof6.proven_pose_bounds`): the operational coordinates
        ``x = (p, L·φ)`` and the pose box, as the sampled 6-DOF result's ``coordinates``
        (:func:`lyapforce.plant.bounds.coordinates_document`); ``workspace`` is then the
        position box, ``worst_boxes`` are joint boxes (rad) and ``sigma_min_J`` is σ_min(J_x).
        None: 3-DOF.
    """

    lambda_min: float
    lambda_max: float
    phi: float
    sigma_min_J: float
    attained_lambda_min: float
    attained_lambda_max: float
    attained_phi: float
    attained_sigma_min_J: float
    gap_lambda_min: float
    gap_lambda_max: float
    gap_phi: float
    gap_sigma_min_J: float
    robot: str
    branch: str
    workspace: Workspace
    e_max: float
    tol: float
    boxes: int
    leaves: int
    seconds: float
    sampled_lambda_min: float | None = None
    sampled_lambda_max: float | None = None
    sampled_phi: float | None = None
    sampled_sigma_min_J: float | None = None
    x_inf: Vec3 | None = None
    error_ball_inside: bool | None = None
    kind: BoundsKind = PROVEN
    worst_boxes: dict[str, tuple[Vec3, Vec3]] = field(default_factory=dict)
    extreme_branches: dict[str, str] = field(default_factory=dict)
    coordinates: str = "joint"
    face_pieces: int = 0
    branches: tuple[ProvenBounds, ...] = ()
    notes: tuple[str, ...] = ()
    pose: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        # The box these bounds cover was bounded by the proof: its method is "proven",
        # whatever the workspace the caller passed said.
        if isinstance(self.workspace, Workspace) and self.workspace.method != PROVEN:
            object.__setattr__(self, "workspace", dataclasses.replace(self.workspace, method=str(PROVEN)))

    @property
    def lambda_min_bounded(self) -> bool:
        """Whether λ_m is bounded away from 0 (``lambda_min > 0``). A complete proof always
        is (``tol < 1``); a partial result of a budget that ran out may not be yet, and then
        its ``lambda_min`` bounds nothing (an inertia is positive anyway)."""
        return math.isfinite(self.lambda_min) and self.lambda_min > 0.0

    def document(self) -> dict:
        """The result as JSON-ready data (``bounds --proof --json``).

        The fields of :func:`~lyapforce.spec.to_dict`, each entry of ``branches`` also named
        by ``name`` (as the sampled :class:`~lyapforce.plant.bounds.BranchBounds` are), so that both
        kinds of bounds list their branches the same way. For a 6-DOF result ``coordinates`` is
        ``pose`` (the convention x = (p, L·φ), L, R₀ and the pose box, the key the sampled 6-DOF
        result uses) and ``search_coordinates`` is ``"joint"``; a 3-DOF one has no ``pose`` key.

        Returns
        -------
        dict
        """
        doc = to_dict(self)
        for entry in [doc, *doc["branches"]]:
            if entry.get("pose") is not None:
                # 6-DOF: ``coordinates`` means x = (p, L·φ), as in the sampled 6-DOF result;
                # the space the search ran in is ``search_coordinates``
                entry["search_coordinates"] = entry["coordinates"]
                entry["coordinates"] = entry.pop("pose")
            else:
                entry.pop("pose", None)
        for entry in doc["branches"]:
            entry["name"] = entry["branch"]
        for entry, part in zip([doc, *doc["branches"]], [self, *self.branches], strict=True):
            entry["lambda_min_bounded"] = part.lambda_min_bounded
            if not part.lambda_min_bounded:  # a non-positive "bound" on an inertia bounds nothing
                entry["lambda_min"] = None
                entry["gap_lambda_min"] = None
        return doc

    @property
    def within_tol(self) -> bool:
        """Whether the gaps of λ_m, λ_M and Φ are at most ``tol`` (σ_min(J) need only be > 0)."""
        return max(self.gap_lambda_min, self.gap_lambda_max, self.gap_phi) <= self.tol

    def to_plant_bounds(self) -> PlantBounds:
        """The bounds as a :class:`~lyapforce.spec.PlantBounds` (source names the proof)."""
        return PlantBounds(
            lambda_max=self.lambda_max,
            phi=self.phi,
            lambda_min=self.lambda_min,
            source=f"{PROVEN} ({self.robot}, branch {self.branch})",
        )

    def summary(self) -> str:
        """A few human-readable lines."""

        def row(name: str, unit: str, proven: float, sampled: float | None, gap: float, rel: str) -> str:
            s = "n/a" if sampled is None else f"{sampled:.6g}"
            return f"  {name:<12} {rel} {proven:.6g} {unit}   (sampled {s}, gap {100 * gap:.2f} %)"

        w = self.workspace
        if self.lambda_min_bounded:
            lam_row = row("λ_m", "kg", self.lambda_min, self.sampled_lambda_min, self.gap_lambda_min, ">=")
        else:
            s = "n/a" if self.sampled_lambda_min is None else f"{self.sampled_lambda_min:.6g}"
            lam_row = f"  {'λ_m':<12} not yet bounded away from 0   (sampled {s})"
        lines = [
            f"proven bounds for {self.robot}, branch {self.branch} ({self.boxes} boxes, "
            f"{self.seconds:.1f} s, tolerance {100 * self.tol:g} %)",
            lam_row,
            row("λ_M", "kg", self.lambda_max, self.sampled_lambda_max, self.gap_lambda_max, "<="),
            row("Φ", "kg", self.phi, self.sampled_phi, self.gap_phi, "<="),
            # J of a joint-space search is in m/rad; of the point model (q = x), dimensionless.
            row("σ_min(J)", "m/rad" if self.coordinates == "joint" else "m/m", self.sigma_min_J, self.sampled_sigma_min_J, self.gap_sigma_min_J, ">="),
            f"  workspace    {list(w.lower)} .. {list(w.upper)} m, e_max = {self.e_max:g} m",
        ]
        if self.error_ball_inside is None and self.pose is not None:
            lines.append("  error ball   not checked (the error-ball check is not offered for 6-DOF bounds yet: "
                         "keep e_max within the pose box yourself)")
        elif self.error_ball_inside is None:
            lines.append("  error ball   not checked (no equilibrium x∞ given)")
        else:
            lines.append(
                f"  error ball   ‖x − x∞‖ ≤ e_max around x∞ = {list(self.x_inf or ())} m "
                + ("lies inside the box" if self.error_ball_inside else "is NOT inside the box")
            )
        lines.extend(f"  note: {n}" for n in self.notes)
        return "\n".join(lines)


# --------------------------------------------------------------------------- search guides (floating point)
def _phi_ascent(dB: np.ndarray, e0: np.ndarray, iters: int = 10) -> tuple[float, np.ndarray]:
    """φ of one float tensor ``dB`` (3, 3, 3) by the alternating ascent of
    :func:`lyapforce.plant.bounds.phi_unit` from the unit direction ``e0`` (a guide, not a bound).

    Each value is attained: ``φ ≥ ‖Σ e'_i D_i‖ ≥ |vᵀ(Σ e'_i D_i)v| = ‖w‖`` for
    ``w_i = vᵀD_i v`` and ``e' = w/‖w‖``, so the result is a lower estimate of φ, as an
    attained value must be.
    """
    e, best, best_e = e0, 0.0, e0
    for _ in range(iters):
        lam, vec = np.linalg.eigh(np.tensordot(e, dB, 1))
        v = vec[:, int(np.argmax(np.abs(lam)))]
        w = (dB @ v) @ v
        nw = float(np.linalg.norm(w))
        if not nw > best * (1.0 + 1e-12):
            break
        best, best_e = nw, w / nw
        e = best_e
    return best, best_e


def _phi_ascent_many(dB: np.ndarray, e0: np.ndarray, iters: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_phi_ascent` of a stack of tensors ``dB`` (N, 3, 3, 3) from ``e0`` (N, 3), at once.

    The same iteration, each box stopping when its value no longer grows; one stacked
    ``eigh`` a step instead of one call a box (a guide, not a bound, as the scalar one: every
    value returned is attained). The products may round in another order than the scalar
    function's, so the two agree to rounding, not bit for bit.
    """
    dB = np.asarray(dB, dtype=float)
    n = dB.shape[0]
    e = np.array(e0, dtype=float)
    best = np.zeros(n)
    best_e = e.copy()
    active = np.arange(n)
    for _ in range(iters):
        if active.size == 0:
            break
        D = dB[active]
        lam, vec = np.linalg.eigh(np.einsum("ni,nijk->njk", e[active], D))
        v = vec[np.arange(active.size), :, np.argmax(np.abs(lam), axis=1)]
        w = np.einsum("nijk,nk,nj->ni", D, v, v)
        nw = np.linalg.norm(w, axis=1)
        grew = nw > best[active] * (1.0 + 1e-12)
        idx = active[grew]
        best[idx] = nw[grew]
        best_e[idx] = w[grew] / nw[grew, None]
        e[idx] = best_e[idx]
        active = idx
    return best, best_e


# --------------------------------------------------------------------------- plants
@dataclass(frozen=True, eq=False)
class _Enclosure:
    """Ball enclosures over one workspace box (and at its centre)."""

    B: arb_mat
    D: tuple[arb_mat, arb_mat, arb_mat]
    J: arb_mat
    q_centre: np.ndarray  # float, for reports and attained values
    B_mv: tuple | None = None  # (centre, slopes, steps): B ∈ centre + Σ slopes_n steps_n
    J_mv: tuple | None = None
    pencil: tuple | None = None  # second-order forms (J, B_Q) for _pencil_bounds
    maps_inside: bool = False  # fk of the whole box is proved to lie in W
    D_mv: tuple | None = None  # (centres, slopes, steps): D_i ∈ centres_i + Σ slopes_i[n] steps_n
    lam_bounds: tuple[float, float] | None = None  # proven (λ_min, λ_max) of B, when the batch gave them
    sigma_lb: float | None = None  # proven lower bound of σ_min(J), when the batch gave it
    phi_frob: float | None = None  # proven Frobenius bound of φ, when the batch gave it


def _gauss_seidel_pass(A: arb_mat, b: list[arb], dq: list[arb], lo: np.ndarray, hi: np.ndarray,
                       qc: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """One Gauss-Seidel pass on ``A dq ∋ b`` over the box ``[lo, hi]`` (``dq = q − qc``, balls).

    Every ``dq`` of the box with ``A' dq = b'`` for some ``A' ∈ A``, ``b' ∈ b`` satisfies
    ``dq_k ∈ (b_k − Σ_{j≠k} A_kj dq_j) / A_kk`` whenever ``A_kk`` excludes 0; each ``dq_k`` is
    met with that in turn. Returns the box holding them, or None when it holds none.
    """
    n = len(dq)
    dq = list(dq)
    for k in range(n):
        if A[k, k].contains(0):
            continue
        rest = b[k]
        for j in range(n):
            if j != k:
                rest = rest - A[k, j] * dq[j]
        cand = rest / A[k, k]
        if not cand.overlaps(dq[k]):
            return None
        dq[k] = cand.intersection(dq[k])
    new_lo = np.array([max(lo[k], down(dq[k] + float(qc[k]))) for k in range(n)])
    new_hi = np.array([min(hi[k], up(dq[k] + float(qc[k]))) for k in range(n)])
    if np.any(new_lo > new_hi):
        return None
    return new_lo, new_hi


def _operational(J: arb_mat, M: arb_mat, dJ, dM) -> tuple[arb_mat, arb_mat, tuple[arb_mat, ...]]:  # noqa: ANN001
    """``J^{-1}``, ``B`` (3a) and ``∂B/∂x_i`` (the formula of :mod:`lyapforce.plant.robots`).

    The arguments are ball matrices, or second-order forms (:class:`lyapforce.plant.intervals.QMat`)
    over a joint box, as :meth:`_ChainPlant.enclose` passes them; the results are of the same
    kind. Raises ZeroDivisionError if some matrix in ``J`` may be singular.
    """
    Jinv = J.inv()
    Jit = Jinv.transpose()
    B = Jit * M * Jinv
    D = []
    for i in range(3):
        a0, a1, a2 = Jinv[0, i], Jinv[1, i], Jinv[2, i]  # each entry (and its form's parts) once
        dJx = dJ[0] * a0 + dJ[1] * a1 + dJ[2] * a2
        dMx = dM[0] * a0 + dM[1] * a1 + dM[2] * a2
        K = B * (dJx * Jinv)  # B's enclosure meets the product ∂J/∂x_i J⁻¹ (see mrforms6._forms6)
        D.append(Jit * dMx * Jinv - K - K.transpose())
    return Jinv, B, tuple(D)


class _ChainPlant:
    """A Pinocchio 3-joint arm on one IK branch, searched in joint space.

    The search runs over joint boxes inside ``Q0``, a box proved to contain the branch's
    whole image ``q_b(W)``: it holds the branch solution at the workspace centre, and the
    forward kinematics of its six faces misses the workspace (proved face piece by face
    piece), so the continuous ``q_b`` over the connected ``W`` cannot leave it. Joint boxes
    whose forward-kinematics enclosure misses the workspace are discarded; the others may
    include some configurations outside the workspace, which only makes the bounds safer.
    """

    coordinates = "joint"

    def __init__(self, robot: PinocchioRobot, branch: str, lo: np.ndarray, hi: np.ndarray,
                 batched: bool = True) -> None:
        self.robot = robot
        self.branch = branch
        self.ev = ChainEvaluator(chain_from_pinocchio(robot.model, robot.frame_id))
        # the forms of many boxes at once in numpy (lyapforce.plant.mrforms), where the chain allows
        self.batched = bool(batched) and self.ev.matrix_level
        self.w_lo, self.w_hi = lo, hi
        atol = tol_mod.JOINT_LIMIT_ATOL
        self.q_lo = robot.q_lower - atol
        self.q_hi = robot.q_upper + atol
        self.face_pieces = 0
        self.seed: np.ndarray | None = None  # q* of the reachability proof, set by root_boxes
        self.face_hit: tuple | None = None  # (joint, q, x) of the last face point found inside W

    # -- the initial joint box
    def _ik(self, x: np.ndarray, q_guess: np.ndarray | None) -> np.ndarray:
        try:
            return self.robot.ik(x, branch=self.branch, q_guess=q_guess)
        except RobotModelError as exc:
            raise ProofCoverageError(
                f"the box cannot be covered on the {self.branch!r} branch: {exc}"
            ) from None

    def _image_hull(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Hull of the branch's IK solutions on a 5×5×5 grid of the box (a guide only).

        Only the centre's solution is required (it is the seed ``q*`` of the reachability
        proof); a grid point where the IK finds no solution on the branch is left out of the
        hull, since whether the box is reachable is decided by the proof, not by the grid.
        """
        lo, hi = self.w_lo, self.w_hi
        centre = 0.5 * (lo + hi)
        q_c = self._ik(centre, None)
        axes = [np.linspace(lo[i], hi[i], 5) for i in range(3)]
        pts = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
        order = np.argsort(np.linalg.norm((pts - centre) / np.where(hi > lo, hi - lo, 1.0), axis=1))
        xs, qs = [centre], [q_c]
        for p in pts[order]:
            near = int(np.argmin(np.sum((np.array(xs) - p) ** 2, axis=1)))
            # Newton from the nearest solution only (no restarts from the branch's seeds,
            # which cost ~0.1 s a point where there is no solution)
            q = self.robot._newton(p, qs[near])
            q = None if q is None else self.robot._wrap(q)
            if q is None or not self.robot._branch_ok(q, self.branch):
                continue
            qs.append(q)
            xs.append(p)
        Qs = np.array(qs)
        return q_c, Qs.min(axis=0), Qs.max(axis=0)

    def seed_inside(self, q: np.ndarray) -> bool:
        """Hypothesis (iii) of the reachability proof: ``fk(q)`` lies in the interior of W
        (proved in ball arithmetic at the exact float ``q``)."""
        p = self.ev.fk([arb(float(v)) for v in q])
        return all(down(p[i]) > self.w_lo[i] and up(p[i]) < self.w_hi[i] for i in range(3))

    def _misses(self, Q: list[arb]) -> bool:
        """True if the forward kinematics of the joint box certainly misses the workspace."""
        p = self._position(Q)
        return any(
            not (up(p[i]) >= self.w_lo[i] and down(p[i]) <= self.w_hi[i]) for i in range(3)
        )

    def _position(self, Q: list[arb]) -> list[arb]:
        """fk over Q: the naive enclosure met with the mean-value form about the midpoint."""
        qt = [arb(float(v.mid())) for v in Q]
        kt = self.ev.evaluate(qt, derivatives=False, inertia=False)
        kq = self.ev.evaluate(Q, derivatives=False, inertia=False)
        dq = [Q[k] - qt[k] for k in range(3)]
        out = []
        for i in range(3):
            mv = kt.p[i] + kq.J[i, 0] * dq[0] + kq.J[i, 1] * dq[1] + kq.J[i, 2] * dq[2]
            out.append(mv.intersection(kq.p[i]) if mv.overlaps(kq.p[i]) else kq.p[i])
        return out

    def _face_clear(self, k: int, value: float, lo: np.ndarray, hi: np.ndarray, deadline: float) -> bool:
        """Prove that fk({q_k = value} × the other two ranges) misses the workspace."""
        stack = [(lo.copy(), hi.copy())]
        others = [i for i in range(3) if i != k]
        min_w = 1e-6 * float(np.max(hi - lo))
        while stack:
            a, b = stack.pop()
            a[k] = b[k] = value
            self.face_pieces += 1
            if self._misses([hull(a[i], b[i]) for i in range(3)]):
                continue
            # A piece whose centre maps into W disproves the face (up to rounding): stop
            # bisecting, a wider margin may still succeed.
            q_mid = 0.5 * (a + b)
            x_mid = self.robot.fk(q_mid)
            if np.all(x_mid > self.w_lo) and np.all(x_mid < self.w_hi):
                self.face_hit = (k, q_mid, x_mid)
                return False
            j = max(others, key=lambda i: b[i] - a[i])
            if b[j] - a[j] < min_w or time.perf_counter() > deadline:
                return False
            m = 0.5 * (a[j] + b[j])
            b1, a2 = b.copy(), a.copy()
            b1[j], a2[j] = m, m
            stack.append((a, b1))
            stack.append((a2, b))
        return True

    def root_boxes(self, deadline: float) -> list[tuple[np.ndarray, np.ndarray]]:
        """``[Q0]``: a joint box whose six faces map outside W (hypothesis (i) of the
        reachability proof), holding a seed ``q*`` with ``fk(q*)`` in the interior of W
        (hypothesis (iii)); see the module docstring."""
        q_c, qmin, qmax = self._image_hull()
        if not self.seed_inside(q_c):
            raise ProofCoverageError(
                f"{self.robot.name}: the {self.branch!r} branch's IK solution q = {_fmt(q_c)} at "
                "the box centre could not be proved (ball arithmetic) to map inside the box, so "
                "the box cannot be proved reachable on the branch. Check the box (is it flat, or "
                "the IK inaccurate there?)."
            )
        span = qmax - qmin
        for margin in (0.25, 0.6, 1.5):
            lo = np.maximum(qmin - margin * span - 0.02, self.q_lo)
            hi = np.minimum(qmax + margin * span + 0.02, self.q_hi)
            ok = True
            for k in range(3):
                for v in (lo[k], hi[k]):
                    if not self._face_clear(k, float(v), lo, hi, deadline):
                        ok = False
                        break
                if not ok:
                    break
            if ok and np.all(q_c >= lo) and np.all(q_c <= hi):
                self.seed = q_c
                return [(lo, hi)]
            if time.perf_counter() > deadline:
                break
        hit = ""
        if self.face_hit is not None:
            k, qh, xh = self.face_hit
            hit = (f" (the face of joint {k + 1} at q = {_fmt(qh)} maps to x = {_fmt(xh)} m, inside "
                   "the box)")
        raise ProofCoverageError(
            f"{self.robot.name}: could not prove a joint box around the {self.branch!r} branch's "
            f"solution q = {_fmt(q_c)} whose faces all map outside the box{hit}, so neither the "
            "branch's image nor the reachability of every point on the branch can be proved: part "
            "of the box may be out of the arm's reach on the branch, or the branch comes close to "
            "a joint limit or to another branch there. Shrink or move the box."
        )

    def centre(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        q = 0.5 * (lo + hi)
        x = self.robot.fk(q)
        inside = bool(np.all(x >= self.w_lo) and np.all(x <= self.w_hi))
        return q, x, inside

    def contract(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Shrink the joint box to a box holding all its configurations that map into W.

        One preconditioned Gauss-Seidel pass on ``fk(q) = fk(q_c) + J(ξ)(q − q_c) ∈ W``:
        with ``Y ≈ J(q_c)^{-1}``, ``A = Y J(Q)`` and ``b = Y (W − fk(q_c))``, every such q
        satisfies ``A' dq = b'`` for some ``A' ∈ A``, ``b' ∈ b`` (``dq = q − q_c``), so
        ``dq_k ∈ (b_k − Σ_{j≠k} A_kj dq_j) / A_kk`` whenever ``A_kk`` excludes 0.
        None when the box holds no such configuration.
        """
        Q = [hull(lo[i], hi[i]) for i in range(3)]
        qc = 0.5 * (lo + hi)
        kq = self.ev.evaluate(Q, derivatives=False, inertia=False)
        pc = self.ev.fk([arb(float(v)) for v in qc])
        Jm = np.array([[float(kq.J[i, j].mid()) for j in range(3)] for i in range(3)])
        try:
            Yf = np.linalg.inv(Jm)
        except np.linalg.LinAlgError:
            return lo, hi
        if not np.all(np.isfinite(Yf)):
            return lo, hi
        Y = arb_mat([[float(v) for v in row] for row in Yf])
        A = Y * kq.J
        r = [hull(self.w_lo[i], self.w_hi[i]) - pc[i] for i in range(3)]
        b = [Y[k, 0] * r[0] + Y[k, 1] * r[1] + Y[k, 2] * r[2] for k in range(3)]
        return _gauss_seidel_pass(A, b, [Q[k] - float(qc[k]) for k in range(3)], lo, hi, qc)

    def enclose(self, lo: np.ndarray, hi: np.ndarray) -> _Enclosure | str | None:
        """Enclosures over the joint box, ``"outside"`` if it misses the workspace, None if
        some Jacobian in it may be singular.

        Everything is evaluated in second-order forms over the box
        (:class:`lyapforce.plant.intervals.QMat`, see the module docstring): the enclosures of
        ``p``, ``J``, ``B``, ``D`` are those forms' ranges, and ``B_mv``/``J_mv`` keep their
        exact linear parts for the eigenvalue and singular-value bounds.
        """
        Q = [hull(lo[i], hi[i]) for i in range(3)]
        qc = 0.5 * (lo + hi)
        Qc = [arb(float(v)) for v in qc]
        kin = self.ev.evaluate(QMat.variables(Qc, Q))
        inside = True
        for i in range(3):
            p = kin.p[i].enclosure()
            if not (up(p) >= self.w_lo[i] and down(p) <= self.w_hi[i]):
                return "outside"
            inside = inside and down(p) >= self.w_lo[i] and up(p) <= self.w_hi[i]
        Jf, Mf = kin.J, kin.M
        try:
            Jinv, Bf, Df = _operational(Jf, Mf, kin.dJ, kin.dM)
        except ZeroDivisionError:
            return None
        dq = Jf.dq
        J = Jf.enclosure()
        pencil = (Jf, Mf)
        return _Enclosure(
            B=Bf.enclosure(), D=tuple(d.enclosure() for d in Df), J=J, q_centre=qc,
            maps_inside=inside, B_mv=(Bf.mv_centre(), Bf.l, dq), J_mv=(Jf.mv_centre(), Jf.l, dq),
            D_mv=(tuple(d.mv_centre() for d in Df), tuple(d.l for d in Df), dq),
            pencil=pencil,
        )

    def enclose_many(self, boxes: Sequence[tuple[np.ndarray, np.ndarray]]) -> list[_Enclosure | str | None]:
        """:meth:`enclose` of each box, the forms of all of them evaluated at once.

        With ``batched`` the chain's forms, ``B`` and ``D_i`` come from
        :func:`lyapforce.plant.mrforms.forms_batch` (midpoint-radius numpy arithmetic with
        proven rounding-error bounds, all boxes in one pass) instead of python-flint ball by
        ball; a box whose batched evaluation fails (a value out of range, an inverse not
        proved) is evaluated by :meth:`enclose`. The results mean the same: every enclosure
        holds its quantity for every configuration of its box.
        """
        if not self.batched or len(boxes) == 0:
            return [self.enclose(lo, hi) for lo, hi in boxes]
        lo = np.array([b[0] for b in boxes], dtype=float).T
        hi = np.array([b[1] for b in boxes], dtype=float).T
        qc = 0.5 * (lo + hi)
        h = mrforms.half_widths(lo, hi, qc)
        be = mrforms.BatchEnclosures(mrforms.forms_batch(self.ev, qc, h), qc, h)
        out: list[_Enclosure | str | None] = []
        for n in range(len(boxes)):
            if not be.good[n]:
                out.append(self._enclose_failed(be, n, boxes[n][0], boxes[n][1]))
                continue
            p = be.position(n)
            inside = True
            miss = False
            for i in range(3):
                if not (up(p[i]) >= self.w_lo[i] and down(p[i]) <= self.w_hi[i]):
                    miss = True
                    break
                inside = inside and down(p[i]) >= self.w_lo[i] and up(p[i]) <= self.w_hi[i]
            if miss:
                out.append("outside")
                continue
            e = be.enclosure(n)
            out.append(_Enclosure(
                B=e["B"], D=e["D"], J=e["J"], q_centre=qc[:, n].copy(), maps_inside=inside,
                B_mv=e["B_mv"], J_mv=e["J_mv"], D_mv=e["D_mv"], pencil=_LazyPencil(be, n),
            ))
        return out

    #: A box whose batched inverse of J failed with ``‖E‖ ≥`` this is not retried in arb (whose
    #: interval inverse then also fails, measured), unless σ_min(J) at its centre is small.
    #: (Measured with the former bound of ``E``, ``|Z||L|``; the signed ``|Z L_k|`` gives a smaller
    #: e, so a few more failed boxes are retried in arb. Not re-measured; the default-box
    #: benchmark row took 2.97 s afterwards.)
    _RETRY_E = 1.5

    def _enclose_failed(self, be: mrforms.BatchEnclosures, n: int, lo: np.ndarray, hi: np.ndarray
                        ) -> _Enclosure | str | None:
        """A box of a batch whose batched evaluation failed: ``"outside"`` when its (valid)
        position enclosure already misses W, None (no enclosure, the box is split) when the
        inverse of J was far from provable, else :meth:`enclose` in arb."""
        if be.position_ok[n]:
            p = be.position(n)
            if any(not (up(p[i]) >= self.w_lo[i] and down(p[i]) <= self.w_hi[i]) for i in range(3)):
                return "outside"
        if be.ctx.inv_e[n] >= self._RETRY_E:
            Jc = be.out["J"].m[:, :, 0, n]
            if np.all(np.isfinite(Jc)):
                sv = np.linalg.svd(Jc, compute_uv=False)
                if sv[-1] >= 2.0 * tol_mod.SIGMA_MIN_J_THRESHOLD:
                    return None
        return self.enclose(lo, hi)

    def split_weights(self, enc: _Enclosure | None, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Edge lengths weighted by how far each joint moves the operational point."""
        if enc is None:
            return hi - lo
        Jm = np.array([[float(enc.J[i, j].mid()) for j in range(3)] for i in range(3)])
        return (hi - lo) * (np.linalg.norm(Jm, axis=0) + 1e-3)


class _GroupPencil:
    """Box ``n`` of a batch ``be`` whose pencil test runs for many boxes at once
    (``be.sharpen_pencil(ns, lam_lo, lam_hi, targets)``, :func:`_pencil_many`)."""

    __slots__ = ("be", "n")

    def __init__(self, be: Any, n: int) -> None:
        self.be, self.n = be, n


class _LazyPencil(_GroupPencil):
    """The pencil test's forms ``(J, B_Q)`` of one box of a 3-joint batch
    (:class:`lyapforce.plant.mrforms.BatchEnclosures`), converted to arb when unpacked."""

    __slots__ = ()

    def __iter__(self):  # noqa: ANN204
        return iter((qmat_of_batch(self.be, "J", self.n), qmat_of_batch(self.be, "M", self.n)))


class _PointPlant:
    """The analytic point model (``q = x``, ``J = I``): enclosures directly in x."""

    coordinates = "operational"

    def __init__(self, robot: PointRobot, lo: np.ndarray, hi: np.ndarray) -> None:
        self.robot = robot
        self.m = [arb(float(v)) for v in robot.masses]
        self.w = robot.weights
        self.s = robot.center
        self.w_lo, self.w_hi = lo, hi
        self.face_pieces = 0

    def root_boxes(self, deadline: float) -> list[tuple[np.ndarray, np.ndarray]]:
        return [(self.w_lo.copy(), self.w_hi.copy())]

    def centre(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        x = 0.5 * (lo + hi)
        return x, x, True

    def split_weights(self, enc: _Enclosure | None, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        return hi - lo

    def contract(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return lo, hi

    def _B(self, t: list[arb], t2: list[arb]) -> arb_mat:
        B = arb_mat(3, 3)
        for j in range(3):
            B[j, j] = self.m[j] + sum((t2[i] * float(self.w[j, i]) for i in range(3)), arb(0))
        return B

    def enclose_many(self, boxes: Sequence[tuple[np.ndarray, np.ndarray]]) -> list[_Enclosure]:
        return [self.enclose(lo, hi) for lo, hi in boxes]

    def enclose(self, lo: np.ndarray, hi: np.ndarray) -> _Enclosure:
        t = [hull(lo[i], hi[i]) - float(self.s[i]) for i in range(3)]
        t2 = []
        for v in t:  # (x_i − s_i)² over the interval, without the dependency of v·v
            a, b = down(v), up(v)
            hi2 = arb(max(abs(a), abs(b))) * max(abs(a), abs(b))
            lo2 = arb(0) if a <= 0.0 <= b else arb(min(abs(a), abs(b))) * min(abs(a), abs(b))
            t2.append(lo2.union(hi2))
        D = []
        for i in range(3):
            Di = arb_mat(3, 3)
            for j in range(3):
                Di[j, j] = t[i] * (2.0 * float(self.w[j, i]))
            D.append(Di)
        xc = 0.5 * (lo + hi)
        tc = [arb(float(xc[i])) - float(self.s[i]) for i in range(3)]
        Bc = self._B(tc, [v * v for v in tc])
        B_mv = Bc
        for i in range(3):
            B_mv = B_mv + D[i] * (arb(float(lo[i])) - float(xc[i])).union(arb(float(hi[i])) - float(xc[i]))
        B = _intersect(self._B(t, t2), B_mv)
        J = arb_mat([[1, 0, 0], [0, 1, 0], [0, 0, 1]])
        steps = [(arb(float(lo[i])) - float(xc[i])).union(arb(float(hi[i])) - float(xc[i])) for i in range(3)]
        return _Enclosure(
            B=B, D=tuple(D), J=J, q_centre=xc, B_mv=(Bc, D, steps),  # type: ignore[arg-type]
        )


# --------------------------------------------------------------------------- branch and bound
@dataclass(eq=False)
class _Box:
    lo: np.ndarray
    hi: np.ndarray
    enc: _Enclosure | None = None
    lam_min: float = -math.inf
    lam_max: float = math.inf
    phi: float = math.inf  # per unit e (times e_max for Φ)
    sigma: float = -math.inf
    phi_centre: float = math.nan  # φ at the centre (floating point; a guide only)
    sigma_centre: float = math.nan  # σ_min(J) at the centre, when it maps into the workspace
    maps_inside: bool = False  # a parent's fk enclosure lies in W (so does this box's image)
    phi_dir: np.ndarray | None = None  # unit e maximising φ at the (parent's) centre, a guide
    centre_inside: bool = False  # the centre maps into the workspace
    dB_centre: np.ndarray | None = None  # ∂B/∂x at the centre (floating point), for phi_centre
    phi_guess: tuple[float, np.ndarray] | None = None  # the ascent from phi_dir, done in a batch


class _Attained:
    """The most extreme values found at actual points (sampled estimate and box centres)."""

    def __init__(self) -> None:
        self.lam_min = math.inf
        self.lam_max = 0.0
        self.phi = 0.0  # per unit e
        self.sigma = math.inf

    def update(self, lam_min: float, lam_max: float, phi: float, sigma: float) -> None:
        self.lam_min = min(self.lam_min, lam_min)
        self.lam_max = max(self.lam_max, lam_max)
        self.phi = max(self.phi, phi)
        self.sigma = min(self.sigma, sigma)

    @property
    def known(self) -> bool:
        return math.isfinite(self.lam_min) and self.lam_max > 0 and math.isfinite(self.sigma)


def _excess(b: _Box, a: _Attained, tol: float) -> float:
    """How far the box's bounds are from the tolerance (<= 0: done).

    The gap target applies to λ_m, λ_M and Φ, the plant bounds the certificate and the
    analyses use. σ_min(J) must be proved positive on the box (no singularity; the covering
    argument of reachability needs it), and its proven value is reported with its gap, but
    the search does not refine a box for σ alone.
    """
    if b.enc is None or b.sigma <= 0.0 or not a.known:
        return math.inf
    return max(
        (a.lam_min - b.lam_min) / a.lam_min,
        (b.lam_max - a.lam_max) / a.lam_max,
        (b.phi - a.phi) / a.phi if a.phi > 0 else (0.0 if b.phi <= 0 else math.inf),
    ) - tol


def _check_tol(tol: float) -> float:
    t = float(tol)
    if not math.isfinite(t) or t <= 0.0:
        raise SpecError("tol", f"the relative gap target must be a number > 0 (e.g. 0.05), got {tol!r}.")
    if t >= 1.0:
        # λ_m ≥ attained·(1 − tol) ≤ 0 would stop the search on a bound that says nothing.
        raise SpecError("tol", f"a relative gap target of {t:g} (100 % or more) lets λ_m be proved only "
                               "≥ 0 or below, which bounds nothing; give a number in (0, 1), e.g. 0.05.")
    return t


def check_budget(tol: float = DEFAULT_TOL, time_limit: float = DEFAULT_TIME_LIMIT,
                 max_boxes: int = DEFAULT_MAX_BOXES) -> None:
    """Refuse a proof budget that cannot mean anything, before any work.

    Parameters
    ----------
    tol : float
        In (0, 1).
    time_limit : float
        Seconds, finite, in (0, :data:`MAX_TIME_LIMIT`].
    max_boxes : int
        >= 1.

    Raises
    ------
    SpecError
        Field ``tol``, ``time_limit`` or ``max_boxes``.
    """
    _check_tol(tol)
    if isinstance(max_boxes, bool) or not isinstance(max_boxes, (int, np.integer)) or max_boxes < 1:
        raise SpecError("max_boxes", f"must be an integer >= 1, got {max_boxes!r}.")
    if isinstance(time_limit, bool) or not isinstance(time_limit, (int, float, np.floating)) or not time_limit > 0:
        raise SpecError("time_limit", f"must be a number of seconds > 0, got {time_limit!r}.")
    if not math.isfinite(time_limit) or time_limit > MAX_TIME_LIMIT:
        raise SpecError("time_limit", f"{time_limit!r} s is not a budget: give a finite number of seconds "
                                      f"up to {MAX_TIME_LIMIT:g} (ten days), e.g. 120.")


@dataclass(frozen=True)
class ProofSettings:
    """How the bounds are proved (gap target, budgets, workers): the settings of :func:`proven_bounds`, each with its default.

    Parameters
    ----------
    tol : float
        Relative gap target (> 0) between each proven bound of λ_m, λ_M and Φ and the best
        attained value; σ_min(J) is proved positive and reported with its gap, not refined to it.
    max_boxes : int
        Budget: boxes evaluated.
    time_limit : float
        Budget: wall-clock seconds (the sampled estimate included).
    run_sampled : bool
        Run the sampled estimate when none is given (it only guides the search).
    workers : int, optional
        For ``branch="worst"``: processes proving the branches side by side (forked from this
        one; default: one per branch; 1: one after the other here). Side by side, each branch
        gets ``workers / branches`` of the time budget and ``1 / branches`` of the box budget,
        and all end by the one deadline.
    engine : str
        How a Pinocchio arm's joint boxes are enclosed: ``"batched"`` (default) evaluates the
        second-order forms of :data:`BATCH` boxes at once in midpoint-radius numpy arithmetic
        with proven rounding-error bounds (:mod:`lyapforce.plant.mrforms`); ``"arb"``, the
        reference, one box at a time in python-flint balls. Both are rigorous; their
        enclosures differ only by rounding and the order of evaluation (the batched ones a
        few per cent wider), so the searches may take slightly different boxes.
    """

    tol: float = DEFAULT_TOL
    max_boxes: int = DEFAULT_MAX_BOXES
    time_limit: float = DEFAULT_TIME_LIMIT
    run_sampled: bool = True
    workers: int | None = None
    engine: str = "batched"


def proven_bounds(
    robot: Robot,
    workspace: Workspace,
    options: ProofSettings | None = None,
    *,
    branch: str | None = None,
    e_max: float | None = None,
    x_inf: Sequence[float] | None = None,
    sampled: BoundsResult | None = None,
    attained: Sequence[float] | None = None,
    **settings: Any,
) -> ProvenBounds:
    """Prove λ_m, λ_M (37), Φ (28) and a lower bound of σ_min(J) over ``workspace``.

    Parameters
    ----------
    robot : Robot
        A :class:`~lyapforce.plant.robots.PinocchioRobot` (any 3-joint model) or the analytic
        :class:`~lyapforce.plant.robots.PointRobot`.
    workspace : Workspace
        The box in the base frame, m.
    branch : str, optional
        IK branch, as :meth:`lyapforce.plant.robots.Robot.ik` names it (default
        ``workspace.branch``). ``"worst"`` proves the branches the IK finds at the box centre,
        less those the sampled estimate finds out of reach at a sampled point of the box (left
        out, and said so) — a chosen set, not one proved complete (module docstring, Scope) —
        each proved to reach every point of it, and returns the worst case
        (smallest λ_m and σ_min(J), largest λ_M and Φ), with the per-branch results (each with
        its own attained values and gaps) in ``branches``.
    e_max : float, optional
        Error radius of (28), m (default ``workspace.e_max``); ``Φ = e_max φ``.
    x_inf : (3,) array, optional
        Equilibrium position, m: checks that the error ball ``‖x − x_inf‖ ≤ e_max`` lies
        inside the box (the bounds only cover the motion while it does).
    sampled : BoundsResult, optional
        A sampled estimate on the same box and branch to compare with (computed with
        :func:`lyapforce.plant.bounds.compute_bounds` when omitted and ``run_sampled``).
    attained : sequence of 4 floats, optional
        ``(λ_m, λ_M, φ, σ_min(J))`` attained elsewhere (kg, kg, kg/m, m/rad; φ = Φ/e_max),
        which the search's stopping rule counts as attained: for ``branch="worst"`` each
        branch is given the worst case's sampled extremes, so that a branch that does not set
        the worst case stops as soon as its bounds are within ``tol`` of the worst case's
        (its own gaps may stay larger). Only the stopping rule uses them; no bound rests on them.
    options : ProofSettings, optional
        How the bounds are proved (gap target, budgets, workers); default ``ProofSettings()``.
    **settings
        Fields of :class:`ProofSettings`, each overriding ``options``.

    Returns
    -------
    ProvenBounds
        ``kind = "proven"``.

    Raises
    ------
    SpecError
        ``tol`` outside (0, 1), a bad budget (:func:`check_budget`), or an error ball that
        leaves the box.
    ProofCoverageError
        Part of the box is unreachable on the branch, or its image in joint space could
        not be enclosed (near a joint limit or another branch).
    ProofSingularError
        σ_min(J) cannot be bounded away from 0 (names the point and σ there).
    ProofBudgetError
        A budget ran out first; ``.partial`` holds the (valid) bounds proved so far.
    """
    _opts = merged_options(ProofSettings, options, settings, owner='proven_bounds')
    tol, max_boxes, time_limit, run_sampled = _opts.tol, _opts.max_boxes, _opts.time_limit, _opts.run_sampled
    engine = _check_engine(_opts.engine)
    t0 = time.perf_counter()
    ws, xi, ball_inside = _validated_inputs(workspace, branch, e_max, x_inf, tol, time_limit, max_boxes)
    tol = _check_tol(tol)
    if ws.branch == WORST and isinstance(robot, PinocchioRobot):
        return _worst_over_branches(
            robot, ws, em=ws.e_max, x_inf=x_inf, tol=tol, max_boxes=max_boxes, t0=t0,
            time_limit=float(time_limit), run_sampled=run_sampled, workers=_opts.workers, engine=engine,
            sampled=sampled,
        )
    plant = _plant_for(robot, ws, batched=engine == "batched")
    s = _Search(robot=robot, plant=plant, ws=ws, tol=tol, t0=t0, x_inf=xi, ball_inside=ball_inside,
                batch=BATCH if getattr(plant, "batched", False) else 1)
    _seed_attained(s, sampled, run_sampled, attained)
    done = _branch_and_bound(s, max_boxes, float(time_limit))
    return _assemble(s, done)


# --------------------------------------------------------------------------- the steps of proven_bounds
def _validated_inputs(
    workspace: Workspace, branch: str | None, e_max: float | None, x_inf: Sequence[float] | None,
    tol: float, time_limit: float, max_boxes: int,
) -> tuple[Workspace, Vec3 | None, bool | None]:
    """Step 1 of :func:`proven_bounds`: the budget, the box (with ``branch`` and ``e_max`` set) and ``x_inf``.

    Returns the box to prove over, ``x_inf`` as a tuple (or None) and whether the error ball
    lies inside the box (None without ``x_inf``; a ball leaving the box is refused).
    """
    check_budget(tol, time_limit, max_boxes)
    if not isinstance(workspace, Workspace):
        raise SpecError("workspace", f"expected a Workspace, got {type(workspace).__name__}.")
    br = workspace.branch if branch is None else str(branch)
    em = workspace.e_max if e_max is None else float(e_max)
    ws = dataclasses.replace(workspace, branch=br, e_max=em)
    if x_inf is None:
        return ws, None, None
    xv = np.asarray(x_inf, dtype=float)
    if xv.shape != (3,) or not np.all(np.isfinite(xv)):
        raise SpecError("x_inf", f"expected three finite coordinates (m), got {x_inf!r}.")
    xi: Vec3 = tuple(float(v) for v in xv)  # type: ignore[assignment]
    ball_inside = ws.ball_overshoot(xi) <= 0.0
    if not ball_inside:
        raise SpecError(
            "x_inf",
            f"the error ball ‖x − x∞‖ ≤ e_max = {em:g} m around x∞ = {list(xi)} m leaves "
            f"the box {list(ws.lower)} .. {list(ws.upper)} m, so bounds over the box do not cover "
            "the motion; enlarge the box or lower e_max.",
        )
    return ws, xi, ball_inside


#: Open boxes split together by the batched engine (their children enclosed in one pass): 64
#: (128 children) costs about 0.8 of 32 a box in the forms (measured, UR5), with the same boxes.
BATCH = 64
_ENGINES = ("batched", "arb")


def _check_engine(engine: str) -> str:
    if engine not in _ENGINES:
        raise SpecError("engine", f"must be one of {', '.join(_ENGINES)}, got {engine!r}.")
    return engine


def _plant_for(robot: Robot, ws: Workspace, batched: bool = True) -> _ChainPlant | _PointPlant:
    """Step 2: the searched plant for one branch (``ws.branch``) — joint boxes, or boxes of W for the point model."""
    lo = np.asarray(ws.lower, dtype=float)
    hi = np.asarray(ws.upper, dtype=float)
    if isinstance(robot, PointRobot):
        return _PointPlant(robot, lo, hi)
    if isinstance(robot, PinocchioRobot):
        return _ChainPlant(robot, ws.branch, lo, hi, batched=batched)
    raise RobotModelError(
        f"proven bounds need a Pinocchio model or the point model, got {type(robot).__name__}."
    )


@dataclass(eq=False)
class _Search:
    """One branch's branch-and-bound: what it searches and what it has found so far.

    ``att`` is what the stopping rule counts as attained (``attained`` included); ``own`` is
    what this branch itself attained (its sampled estimate and box centres), which the
    result reports with its gaps. ``count`` is the number of boxes evaluated.
    """

    robot: Robot
    plant: _ChainPlant | _PointPlant
    ws: Workspace
    tol: float
    t0: float
    x_inf: Vec3 | None
    ball_inside: bool | None
    att: _Attained = field(default_factory=lambda: _Attained())
    own: _Attained = field(default_factory=lambda: _Attained())
    sampled: BoundsResult | None = None
    notes: list[str] = field(default_factory=list)
    count: int = 0
    batch: int = 1  # open boxes split together (their children's enclosures computed at once)
    phi_pending: list = field(default_factory=list)  # (box, target) whose covering is deferred
    phi_pending_nd: list = field(default_factory=list)  # m ≠ 3: (box, target, (Dm, Dr)), likewise


def _seed_attained(
    s: _Search, sampled: BoundsResult | None, run_sampled: bool, attained: Sequence[float] | None
) -> None:
    """Step 3: the values attained before the search — the sampled estimate's and ``attained``."""
    if sampled is None and run_sampled:
        try:
            sampled = compute_bounds(s.robot, s.ws, show_progress=False)
        except SingularWorkspaceError as exc:
            s.notes.append(f"the sampled estimate refused the box ({exc}); compared with box centres only")
            sampled = None
    s.sampled = sampled
    if sampled is not None:
        # raw attained values (before any safety factor), φ per unit error
        s_em = sampled.workspace.e_max if sampled.workspace is not None else s.ws.e_max
        sf = sampled.safety_factor
        seen = (
            sampled.lambda_min_at.value if sampled.lambda_min_at is not None
            else (sampled.lambda_min * sf if sampled.lambda_min is not None else math.inf),
            sampled.lambda_max_at.value if sampled.lambda_max_at is not None else sampled.lambda_max / sf,
            (sampled.phi_at.value if sampled.phi_at is not None else sampled.phi / sf) / s_em,
            sampled.sigma_min_J if sampled.sigma_min_J is not None else math.inf,
        )
        s.att.update(*seen)
        s.own.update(*seen)
    if attained is not None:
        floor = [float(v) for v in attained]
        if len(floor) != 4 or not all(math.isfinite(v) and v > 0 for v in floor):
            raise SpecError("attained", f"expected four finite values > 0, got {attained!r}.")
        s.att.update(*floor)


def _attain(s: _Search, b: _Box) -> None:
    """Record the plant's values at the box centre (as attained when it lies in the workspace).

    φ at the centre (a 1 ms floating-point search) is left to :func:`_attain_phi`, which is
    called only when the box's φ bound exceeds the attained φ: otherwise the centre's φ
    (at most the bound) could not raise it.
    """
    q, _x, inside = s.plant.centre(b.lo, b.hi)
    try:
        J, _Ji, Bf, dB, _ = s.robot._point_data(q)
    except np.linalg.LinAlgError:
        return
    b.dB_centre = dB
    if inside:
        w = np.linalg.eigvalsh(Bf)
        sg = float(np.linalg.svd(J, compute_uv=False)[-1])
        b.sigma_centre = sg
        b.centre_inside = True
        s.att.update(float(w[0]), float(w[-1]), 0.0, sg)
        s.own.update(float(w[0]), float(w[-1]), 0.0, sg)


def _attain_phi(s: _Search, b: _Box) -> float:
    """φ at the box centre (computed once), recorded as attained when the centre is in W."""
    if math.isnan(b.phi_centre) and b.dB_centre is not None:
        if b.phi_dir is None:
            ph, e = phi_unit(b.dB_centre)
            b.phi_centre, b.phi_dir = float(ph[0]), e[0]
        elif b.phi_guess is not None:  # the batch's ascent (_ascend_many), the same iteration
            b.phi_centre, b.phi_dir = b.phi_guess
        else:  # ascent from the parent's maximising direction: ~15x cheaper
            b.phi_centre, b.phi_dir = _phi_ascent(b.dB_centre, b.phi_dir)
        if b.centre_inside:
            s.att.phi = max(s.att.phi, b.phi_centre)
            s.own.phi = max(s.own.phi, b.phi_centre)
    return b.phi_centre


def _evaluate(s: _Search, b: _Box) -> bool:
    """Bound the box; False when it certainly misses the workspace."""
    return _evaluate_many(s, [b])[0]


def _evaluate_many(s: _Search, boxes: Sequence[_Box]) -> list[bool]:
    """:func:`_evaluate` of each box, their enclosures computed together (``plant.enclose_many``)."""
    keep = []
    s.count += len(boxes)
    # (inside a box whose whole image lies in W, the contraction has nothing to cut)
    need = [b for b in boxes if not b.maps_inside]
    many_c = getattr(s.plant, "contract_many", None)
    shrunk = (many_c([(b.lo, b.hi) for b in need]) if many_c is not None
              else [s.plant.contract(b.lo, b.hi) for b in need])
    cut = {id(b): c for b, c in zip(need, shrunk, strict=True)}
    for b in boxes:
        if id(b) in cut:
            if cut[id(b)] is None:
                continue
            b.lo, b.hi = cut[id(b)]
        keep.append(b)
    many = getattr(s.plant, "enclose_many", None)
    encs = (many([(b.lo, b.hi) for b in keep]) if many is not None
            else [s.plant.enclose(b.lo, b.hi) for b in keep])
    ok: dict[int, bool] = {}
    pending = []
    for b, enc in zip(keep, encs, strict=True):
        first = _bound_box_first(s, b, enc)
        if first is None:
            pending.append(b)
        else:
            ok[id(b)] = first
    _pencil_many(s, pending)
    _ascend_many(pending)
    for b in pending:
        ok[id(b)] = _bound_box_rest(s, b)
    _phi_covers(s)
    return [ok.get(id(b), False) for b in boxes]


def _ascend_many(boxes: Sequence[_Box]) -> None:
    """φ's ascent at the centres of ``boxes`` that start from a parent's direction, all at once.

    :func:`_attain_phi` takes the result (``phi_guess``) when it is asked for a box's φ, and
    only then records it, as it would have computed it; a box it is never asked for keeps its
    parent's direction for its children, as before. (A guide: nothing proved depends on it.)
    """
    todo = [b for b in boxes if math.isnan(b.phi_centre) and b.dB_centre is not None
            and b.phi_dir is not None and b.phi_guess is None and b.dB_centre.shape == (3, 3, 3)]
    if len(todo) < 2:
        return
    best, best_e = _phi_ascent_many(np.stack([b.dB_centre for b in todo]), np.stack([b.phi_dir for b in todo]))
    for b, v, e in zip(todo, best.tolist(), best_e, strict=True):
        b.phi_guess = (v, e)


def _bound_box(s: _Search, b: _Box, enc: _Enclosure | str | None) -> bool:
    """The bounds of one box from its enclosure; False when it certainly misses the workspace."""
    first = _bound_box_first(s, b, enc)
    if first is not None:
        return first
    _pencil_many(s, [b])
    out = _bound_box_rest(s, b)
    _phi_covers(s)
    return out


def _bound_box_first(s: _Search, b: _Box, enc: _Enclosure | str | None) -> bool | None:
    """The first bounds of a box (λ from B, σ_min(J)): False (misses W), True (finished), or
    None when the pencil test (:func:`_pencil_many`) and :func:`_bound_box_rest` follow."""
    if isinstance(enc, str):
        return False
    b.enc = enc
    _attain(s, b)
    if enc is None:
        _sigma_check(s, b)
        return True
    if isinstance(enc.pencil, _LazyPencil):
        # the batch's bounds, all boxes at once (the pencil test sharpens λ next)
        lo, hi = enc.pencil.be.lambda_bounds()
        b.lam_min, b.lam_max = float(lo[enc.pencil.n]), float(hi[enc.pencil.n])
        b.sigma = float(enc.pencil.be.sigma_bounds()[enc.pencil.n])
    elif enc.lam_bounds is not None and enc.sigma_lb is not None:
        # the batch's bounds (lyapforce.plant.mrforms.form_eig_bounds, form_sigma_bounds)
        b.lam_min, b.lam_max = enc.lam_bounds
        b.sigma = enc.sigma_lb
    else:
        if enc.B_mv is not None:
            b.lam_min, b.lam_max = _eig_bounds_mv(enc.B, *enc.B_mv)
        else:
            b.lam_min, b.lam_max = _eig_bounds(enc.B)
        b.sigma = _sigma_min_lb_mv(enc.J, *enc.J_mv) if enc.J_mv is not None else _sigma_min_lb(enc.J)
    _sigma_check(s, b)
    return None


def _pencil_many(s: _Search, boxes: Sequence[_Box]) -> None:
    """Sharpen λ of the boxes by the inverse-free pencil test (:func:`~lyapforce.plant.intervals._pencil_bounds`).

    The sharper (costlier) bounds only where they can finish the box: a box whose σ_min(J) is
    not proved positive is split anyway, and keeps the direct bounds (valid, only looser).
    Boxes of one batch of the batched engine are tested together
    (:meth:`lyapforce.plant.mrforms.BatchEnclosures.sharpen_pencil`).
    """
    att, tol = s.att, s.tol
    targets = (att.lam_min * (1.0 - tol), att.lam_max * (1.0 + tol))
    groups: dict[int, list[_Box]] = {}
    for b in boxes:
        enc = b.enc
        if not (b.sigma > 0.0 and enc.pencil is not None and enc.B_mv is not None):
            continue
        if isinstance(enc.pencil, _GroupPencil):
            groups.setdefault(id(enc.pencil.be), []).append(b)
        else:
            b.lam_min, b.lam_max = _pencil_bounds(enc.pencil, b.lam_min, b.lam_max, enc.B_mv[0], targets)
    for group in groups.values():
        be = group[0].enc.pencil.be
        lo, hi = be.sharpen_pencil([b.enc.pencil.n for b in group], np.array([b.lam_min for b in group]),
                                   np.array([b.lam_max for b in group]), targets)
        for b, a, c in zip(group, lo.tolist(), hi.tolist(), strict=True):
            # never looser than the direct bounds (the batched test only proves, or keeps them)
            b.lam_min, b.lam_max = max(b.lam_min, a), min(b.lam_max, c)


def _bound_box_rest(s: _Search, b: _Box) -> bool:
    """Φ of a box after its λ and σ bounds (:func:`_bound_box_first`, :func:`_pencil_many`)."""
    att, tol = s.att, s.tol
    enc = b.enc
    if isinstance(enc.pencil, _LazyPencil):
        b.phi = float(enc.pencil.be.phi_frobenius()[enc.pencil.n])
    elif enc.phi_frob is not None:
        b.phi = enc.phi_frob  # the batch's (lyapforce.plant.mrforms.phi_frobenius_many)
    else:
        b.phi = _phi_frobenius(enc.D)
    if b.phi > att.phi:
        _attain_phi(s, b)
    target = att.phi * (1.0 + tol) if att.phi > 0 else 0.0
    if b.phi <= target or not att.known or b.sigma <= 0.0:
        return True
    # The covering pays off only on a box that is not split for λ anyway. For three joints σ's
    # gap counts here too (the shipped 3-joint proofs were made so). For six it does not: the
    # search does not refine for σ (_excess), σ_min(J_x)'s bound stays loose on the benchmark
    # box (76 %), and with the forms' tighter remainders the covering now closes the boxes near
    # Φ's maximum that the stacked bound's 6-15 % overestimate kept splitting — measured
    # 2026-12-25, back to back: 21 297 boxes in 227 s against 52 711 in 302 s with σ counted
    # (before the tighter remainders it was the other way round: 38 399 boxes in
    # 300 s, Φ 39 %, against 51 199 and 25 %).
    sigma_gap = (att.sigma - b.sigma) / att.sigma if len(enc.D) == 3 else -math.inf
    if max((att.lam_min - b.lam_min) / att.lam_min, (b.lam_max - att.lam_max) / att.lam_max, sigma_gap) > tol:
        return True
    guide = _attain_phi(s, b)
    if not math.isfinite(guide):
        guide = _phi_mid(enc.D)
    if len(enc.D) != 3:
        # m = 6: the covering of S⁵ (mrforms.phi_covering_nd) on the balls of D, when it can
        # pay off (_phi_cover_nd), deferred to _phi_covers: the batch's boxes at once
        balls = _phi_cover_nd(enc.D, target, guide, b.phi_dir)
        if balls is not None:
            s.phi_pending_nd.append((b, target, balls))
        return True
    if isinstance(enc.pencil, _LazyPencil):
        # the covering of the batch's boxes together (_phi_covers); the same pre-check as _phi_ub:
        # when φ of the centre plus half the radius already exceeds the target, it cannot pay off
        if guide + 0.5 * enc.pencil.be.phi_radius(enc.pencil.n) <= target:
            s.phi_pending.append((b, target))
        return True
    b.phi = min(b.phi, _phi_ub(enc.D, target, guide, enc.D_mv, batched=s.batch > 1))
    return True


#: Sphere cells evaluated at most per box for Φ in six dimensions (:func:`_phi_cover_nd`).
PHI_CELLS_ND = 1024


def _phi_cover_nd(D: Sequence[arb_mat], target: float, guide: float,
                  direction: np.ndarray | None) -> tuple[np.ndarray, np.ndarray] | None:
    """The float balls ``(Dm, Dr)`` (m, n, n) of the tensor ``D`` (m ≠ 3) for the covering of the
    sphere (:func:`lyapforce.plant.mrforms.phi_covering_nd`, run by :func:`_phi_covers` for a
    batch's boxes at once), or None when it cannot pay off.

    A cell's bound is at least its centre's norm plus the radius Weyl's inequality adds
    there, so when ``guide`` (φ at the box centre) plus ``‖Σ |e*_i| rad D_i‖₂`` at the centre's
    maximising direction ``e*`` (a guide, not a bound; the norm as in
    :func:`lyapforce.plant.mrforms.weyl_bounds_many`) exceeds ``target``, the box has to be
    split anyway and the covering is skipped (this only saves time)."""
    mr = [mrforms.mr_of(d) for d in D]
    Dm = np.array([a for a, _ in mr])
    Dr = np.array([r for _, r in mr])
    if direction is not None and np.all(np.isfinite(direction)):
        R = np.einsum("i,iab->ab", np.abs(direction), Dr)
        spread = min(float(np.linalg.norm(R)), float(R.sum(axis=1).max()))  # as weyl_bounds_many
    else:
        spread = 0.5 * float(np.sqrt(np.sum(Dr * Dr)))
    if not guide + spread <= target:
        return None
    return Dm, Dr


def _phi_covers(s: _Search) -> None:
    """The sphere coverings deferred by :func:`_bound_box_rest`, each batch's boxes at once."""
    groups: dict[int, list] = {}
    for b, target in s.phi_pending:
        groups.setdefault(id(b.enc.pencil.be), []).append((b, target))
    s.phi_pending.clear()
    if s.phi_pending_nd:
        # m ≠ 3: one covering call for all the boxes (each box's cells are refined and
        # stopped on their own, as in a call of its own)
        nd, s.phi_pending_nd = s.phi_pending_nd, []
        got = mrforms.phi_covering_nd(np.stack([d[2][0] for d in nd], axis=-1), np.stack([d[2][1] for d in nd], axis=-1),
                                      np.array([d[1] for d in nd]), PHI_CELLS_ND)
        for (b, _t, _d), v in zip(nd, got.tolist(), strict=True):
            b.phi = min(b.phi, v)
    for group in groups.values():
        be = group[0][0].enc.pencil.be
        got = be.phi_cover([b.enc.pencil.n for b, _ in group], np.array([t for _, t in group]), _PHI_CELLS)
        for (b, _), v in zip(group, got.tolist(), strict=True):
            b.phi = min(b.phi, v)


def _sigma_check(s: _Search, b: _Box) -> None:
    """Refuse a box that reaches into W where σ_min(J) is below the threshold, unproved positive."""
    # A box that reaches into the workspace at a point where σ_min(J) is below the
    # threshold every bound of lyapforce refuses (and whose proven lower bound is not
    # positive) touches or nears a singularity: refuse the box rather than search on.
    if (b.enc is None or b.sigma <= 0.0) and b.sigma_centre < tol_mod.SIGMA_MIN_J_THRESHOLD:
        raise _refuse_singular(s, b)


def _split(plant: _ChainPlant | _PointPlant, b: _Box) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The two halves ``(lo1, hi1, lo2, hi2)`` of ``b``, cut across the plant's chosen coordinate."""
    k = int(np.argmax(plant.split_weights(b.enc, b.lo, b.hi)))
    mid = 0.5 * (b.lo[k] + b.hi[k])
    hi1 = b.hi.copy()
    hi1[k] = mid
    lo2 = b.lo.copy()
    lo2[k] = mid
    return b.lo.copy(), hi1, lo2, b.hi.copy()


def _unbounded_text(boxes: list[_Box]) -> str:
    """Why a search out of budget has no bounds to give: the boxes still without an enclosure,
    or whose σ_min(J) is not yet proved positive (hypothesis (ii) of the reachability proof)."""
    open_ = sum(b.enc is None or not b.sigma > 0.0 for b in boxes)
    return (f", and no bound is proved yet: {open_} of its {len(boxes)} boxes still have no enclosure "
            "(too wide for the interval arithmetic, or a Jacobian that may be singular in them)")


def _partial(s: _Search, boxes: list[_Box]) -> ProvenBounds | None:
    """The valid bounds over ``boxes`` when a budget ends the search; None if some box is
    unbounded or its σ_min(J) is not proved positive (the reachability proof's hypothesis (ii)
    does not hold yet, so no bound is reported)."""
    if not boxes or any(b.enc is None or not b.sigma > 0.0 for b in boxes) or not s.att.known:
        return None
    return _assemble(s, boxes)


def _refuse_singular(s: _Search, b: _Box) -> ProofSingularError:
    """The error for a box where σ_min(J) cannot be bounded away from 0, naming its centre."""
    q, x, _ = s.plant.centre(b.lo, b.hi)
    try:
        sv = float(np.linalg.svd(s.robot.jacobian(q), compute_uv=False)[-1])
    except Exception:  # noqa: BLE001 - only for the message
        sv = float("nan")
    return ProofSingularError(
        f"{s.robot.name}: sigma_min(J) could not be bounded away from 0 near x = {_fmt(x)} m, "
        f"q = {_fmt(q)} (sigma_min(J) = {sv:.3g} m/rad there, proven lower bound "
        f"{b.sigma:.3g}): the box touches or nears a singularity, where B(x) is unbounded. "
        "Shrink the box or move it away from that point.",
        x=tuple(float(v) for v in x),  # type: ignore[arg-type]
        q=tuple(float(v) for v in q),  # type: ignore[arg-type]
        sigma=sv,
    )


def _branch_and_bound(s: _Search, max_boxes: int, time_limit: float) -> list[_Box]:
    """Step 4: bisect, worst first, until every box is within ``tol``; the finished boxes.

    Raises :class:`ProofBudgetError` (with the partial bounds) when a budget or the smallest
    box width runs out first, :class:`ProofCoverageError` when no box maps into W, and
    :class:`ProofSingularError` for a box where σ_min(J) is not proved positive.
    """
    att, tol, robot, plant = s.att, s.tol, s.robot, s.plant
    deadline = s.t0 + time_limit
    roots = plant.root_boxes(deadline)
    extent = np.max(np.abs(roots[0][1] - roots[0][0]))
    min_width = _MIN_WIDTH_RTOL * max(float(extent), 1e-3)
    heap: list[tuple[float, int, _Box]] = []
    serial = 0
    pending = [_Box(a, b) for a, b in roots]
    for b in pending:
        if _evaluate(s, b):
            heap.append((0.0, serial, b))
            serial += 1
    heap = [(-_excess(b, att, tol), i, b) for _, i, b in heap]
    heapq.heapify(heap)
    done: list[_Box] = []
    while heap:
        _, _, b = heapq.heappop(heap)
        ex = _excess(b, att, tol)
        if ex <= 0.0:
            done.append(b)
            continue
        if s.count >= max_boxes or time.perf_counter() > deadline:
            rest = done + [b] + [e[2] for e in heap]
            what = f"box budget ({max_boxes} boxes)" if s.count >= max_boxes else f"time limit ({time_limit:g} s)"
            partial = _partial(s, rest)
            raise ProofBudgetError(
                f"{robot.name}: the {what} ran out before every bound was within {100 * tol:g} % "
                f"of the attained value{_unbounded_text(rest) if partial is None else ''}; {BUDGET_HINT}.",
                partial=partial,
            )
        if float(np.max(b.hi - b.lo)) < min_width:
            if b.enc is None or b.sigma <= 0.0:
                raise _refuse_singular(s, b)
            rest = done + [b] + [e[2] for e in heap]
            raise ProofBudgetError(
                f"{robot.name}: boxes of {min_width:.2g} still leave a gap above {100 * tol:g} % "
                f"near x = {_fmt(plant.centre(b.lo, b.hi)[1])} m; loosen tol.",
                partial=_partial(s, rest),
            )
        # Split this box and, with it, up to BATCH - 1 more of the worst open boxes (each of
        # which would be split anyway): their children's enclosures are computed together.
        group = [b]
        room = max(1, min(s.batch, (max_boxes - s.count) // 2))
        while heap and len(group) < room:
            _, _, g = heapq.heappop(heap)
            if _excess(g, att, tol) <= 0.0:
                done.append(g)
                continue
            if float(np.max(g.hi - g.lo)) < min_width:
                heapq.heappush(heap, (-_excess(g, att, tol), serial, g))
                serial += 1
                break
            group.append(g)
        children = []
        for g in group:
            a1, b1, a2, b2 = _split(plant, g)
            for clo, chi in ((a1, b1), (a2, b2)):
                children.append(_Box(clo, chi, maps_inside=g.enc is not None and g.enc.maps_inside,
                                     phi_dir=g.phi_dir))
        for c, kept in zip(children, _evaluate_many(s, children), strict=True):
            if kept:
                serial += 1
                heapq.heappush(heap, (-_excess(c, att, tol), serial, c))
    if not done:
        raise ProofCoverageError(f"{robot.name}: no joint box maps into the workspace; check the box.")
    # Hypothesis (ii) of the reachability proof (module docstring): J is proved nonsingular on
    # every kept joint box; the dropped boxes and the parts cut off by the contraction hold no
    # configuration that maps into W. (A finished box always has σ > 0; checked, not assumed.)
    for b in done:
        if not (b.enc is not None and b.sigma > 0.0):
            raise _refuse_singular(s, b)
    return done


def _assemble(s: _Search, leaves: list[_Box]) -> ProvenBounds:
    """Step 5: the result over the boxes ``leaves``, with this branch's own attained values and gaps."""
    return _result(leaves, s.own, s.robot, s.ws.branch, s.ws, s.ws.e_max, s.tol, s.count, s.t0, s.sampled,
                   s.x_inf, s.ball_inside, s.notes, s.plant)


def _branches_at(robot: PinocchioRobot, x: np.ndarray) -> list[str]:
    """Named branches the robot's IK reaches at ``x``."""
    if hasattr(robot, "ik_solutions"):
        return list(robot.ik_solutions(x))
    from lyapforce.plant.robots import BRANCHES

    out = []
    for b in BRANCHES:
        if b in ("any", WORST):
            continue
        try:
            robot.ik(x, branch=b)
        except RobotModelError:
            continue
        out.append(b)
    return out


def _worst_over_branches(
    robot: PinocchioRobot,
    ws: Workspace,
    *,
    em: float,
    x_inf: Sequence[float] | None,
    tol: float,
    max_boxes: int,
    t0: float,
    time_limit: float,
    run_sampled: bool,
    workers: int | None = None,
    engine: str = "batched",
    sampled: BoundsResult | None = None,
) -> ProvenBounds:
    """``branch="worst"``: prove each branch reachable at the box centre, keep the worst case.

    Which branches: those :meth:`~lyapforce.plant.robots.Robot.ik_solutions` finds at the box
    centre, less those the sampled estimate (:func:`_worst_attained`) found without a
    solution at a sampled point of the box. That choice is not proved to be complete: each
    branch kept is proved to cover the whole box (the covering argument of the module
    docstring), but a branch the IK does not find at the centre is not bounded. The result's
    note says so.
    """
    centre = 0.5 * (np.asarray(ws.lower, dtype=float) + np.asarray(ws.upper, dtype=float))
    names = _branches_at(robot, centre)
    if not names:
        raise ProofCoverageError(
            f"{robot.name}: no IK branch reaches the centre {_fmt(centre)} m of the box; move the box."
        )
    parts: list[ProvenBounds] = []

    def not_proved(reason: str) -> ProofBudgetError:
        # The worst case needs every branch: bounds of the branches done so far do not bound
        # it, so no partial result is attached (the message lists them, by branch).
        done = "; ".join(
            f"{p.branch}: {_lam_min_text(p, '.6g')}, λ_M ≤ {p.lambda_max:.6g} kg, Φ ≤ {p.phi:.6g} kg"
            for p in parts
        ) or "none"
        return ProofBudgetError(
            f"{robot.name}: {reason} The worst case over the branches {', '.join(names)} is not "
            f"proved (branches proved: {done}); {BUDGET_HINT}."
        )

    floor, unreachable, estimate = _worst_attained(robot, ws, em, sampled) if run_sampled else (None, (), None)
    # each branch's own sampled estimate is part of the worst case's (the same points, the same
    # refinement): handed to the branch proofs instead of being sampled again in each
    per_branch = {b: _branch_estimate(estimate, b) for b in names} if estimate is not None else {}
    # The same branches as the sampled estimate's worst case: those found at the centre, less
    # those with a sampled point out of reach (left out, and said so). Chosen, not proved all.
    missed = [b for b in names if b in unreachable]
    names = [b for b in names if b not in unreachable]
    if not names:
        raise ProofCoverageError(
            f"{robot.name}: no IK branch reaches every point of the box {list(ws.lower)} .. "
            f"{list(ws.upper)} m ({', '.join(missed)} miss sampled points); shrink or move the box."
        )
    n_workers = _branch_workers(workers, len(names))
    budget_out: list[tuple[str, str, ProvenBounds | None]] = []
    if n_workers > 1:
        kw = {"e_max": em, "x_inf": x_inf, "tol": tol, "max_boxes": max(1, max_boxes // len(names)),
              "run_sampled": run_sampled, "attained": floor, "engine": engine}
        for b, out in zip(names, _prove_branches_forked(robot, ws, names, kw, t0 + time_limit, n_workers,
                                                        per_branch), strict=True):
            if isinstance(out, ProvenBounds):
                parts.append(out)
                continue
            kind, message, extra, partial = out
            if kind == "ProofBudgetError":
                budget_out.append((b, message, partial))
                continue
            raise (ProofSingularError(message, **extra) if kind == "ProofSingularError"
                   else ProofCoverageError(message))
        if budget_out:
            # Every branch ran to its end: when each one left valid bounds (proved, or the best
            # proven so far), their worst case bounds the worst case — reported as partial.
            partials = [p for _, _, p in budget_out]
            best = "; ".join(
                f"{b}: " + ("no proven bounds yet" if p is None else
                            f"{_lam_min_text(p, '.4g')}, λ_M ≤ {p.lambda_max:.4g} kg, Φ ≤ {p.phi:.4g} kg "
                            f"over {p.boxes} boxes")
                for b, _, p in budget_out
            )
            err = not_proved(
                f"the budget ran out on branch(es) {', '.join(b for b, _, _ in budget_out)} before every "
                f"bound was within {100 * tol:g} % of the attained value (best so far, {best})."
            )
            if all(p is not None for p in partials):
                combined = _worst_case(parts + partials, names, ws, t0, missed)  # type: ignore[operator]
                order = {b: k for k, b in enumerate(names)}
                combined = dataclasses.replace(
                    combined, branches=tuple(sorted(combined.branches, key=lambda p: order[p.branch]))
                )
                err = ProofBudgetError(str(err), partial=combined)
            raise err
    for b in names if n_workers <= 1 else ():
        left = time_limit - (time.perf_counter() - t0)
        used = sum(p.boxes for p in parts)
        if left <= 0 or used >= max_boxes:
            raise not_proved(f"the budget ran out before branch {b}.")
        try:
            parts.append(
                proven_bounds(
                    robot, ws, branch=b, e_max=em, x_inf=x_inf, tol=tol, max_boxes=max_boxes - used,
                    time_limit=left, run_sampled=run_sampled, attained=floor, engine=engine,
                    sampled=per_branch.get(b),
                )
            )
        except ProofBudgetError as exc:
            if exc.partial is not None and len(parts) == len(names) - 1:
                # The last branch (or the only one): with the branches proved before it, its best
                # proven bounds so far bound the worst case — reported as partial, as the forked
                # path does. (A branch not started leaves no bound, so none is attached then.)
                err = not_proved(f"the budget ran out on branch {b} before every bound was within "
                                 f"{100 * tol:g} % of the attained value.")
                raise ProofBudgetError(str(err), partial=_worst_case([*parts, exc.partial], names, ws, t0,
                                                                      missed)) from None
            raise not_proved(f"branch {b}: {exc}") from None

    return _worst_case(parts, names, ws, t0, missed)


def _worst_attained(
    robot: Robot, ws: Workspace, em: float, given: BoundsResult | None = None,
) -> tuple[tuple[float, float, float, float] | None, tuple[str, ...], BoundsResult | None]:
    """The worst case's sampled extremes ``(λ_m, λ_M, φ, σ_min)`` over every branch (None if refused).

    The extremes are only a stopping rule for the branch proofs (see :func:`proven_bounds`'
    ``attained``); second, the branches the estimate found not to reach the whole box; third,
    the estimate itself (None if refused). ``given``: the caller's estimate (``proven_bounds``'
    ``sampled``), used instead of sampling again when it is the worst case over the same box
    at the same e_max (:func:`_same_estimate`).
    """
    target = dataclasses.replace(ws, branch=WORST, e_max=em)
    try:
        s = given if _same_estimate(given, target) else compute_bounds(robot, target, show_progress=False)
    except SingularWorkspaceError:  # UnreachableWorkspaceError included: no branch reaches it
        return None, (), None
    vals = (s.lambda_min_at.value if s.lambda_min_at is not None else s.lambda_min,
            s.lambda_max_at.value if s.lambda_max_at is not None else s.lambda_max,
            (s.phi_at.value if s.phi_at is not None else s.phi) / em,
            s.sigma_min_J)
    if any(v is None or not (math.isfinite(v) and v > 0) for v in vals):
        return None, s.unreachable_branches, s
    return tuple(float(v) for v in vals), s.unreachable_branches, s  # type: ignore[return-value]


def _same_estimate(s: BoundsResult | None, ws: Workspace) -> bool:
    """Whether ``s`` is :func:`compute_bounds`' worst case on the box, branch and e_max of ``ws``
    (the default samples and refinement: ``compute_bounds(robot, ws)`` with its defaults)."""
    w = getattr(s, "workspace", None)
    return (s is not None and w is not None and w.branch == WORST and tuple(w.lower) == tuple(ws.lower)
            and tuple(w.upper) == tuple(ws.upper) and float(w.e_max) == float(ws.e_max)
            and bool(s.branches) and getattr(s, "samples", 0) > 0)


def _branch_estimate(s: BoundsResult, name: str) -> BoundsResult | None:
    """The sampled estimate on branch ``name`` alone, taken from the worst case's estimate ``s``
    (its entry in ``s.branches``: the values :func:`compute_bounds` gives on that branch alone,
    which a test checks); None when ``s`` has no such entry."""
    for bb in s.branches:
        if bb.name != name or s.workspace is None:
            continue
        return dataclasses.replace(
            s, lambda_min=bb.lambda_min, lambda_max=bb.lambda_max, phi=bb.phi, sigma_min_J=bb.sigma_min_J,
            workspace=dataclasses.replace(s.workspace, branch=name), evaluations=bb.evaluations,
            lambda_min_at=bb.lambda_min_at, lambda_max_at=bb.lambda_max_at, phi_at=bb.phi_at,
            sigma_min_J_at=bb.sigma_min_J_at, branches=(bb,), unreachable_branches=(),
        )
    return None


def _worst_case(
    parts: list[ProvenBounds], names: Sequence[str], ws: Workspace, t0: float,
    missed: Sequence[str] = (),
) -> ProvenBounds:
    """The worst case over the branch results ``parts`` (one per branch of ``names``).

    ``missed``: branches reached at the box centre that the sampled estimate found not to
    reach the whole box, left out (as :func:`lyapforce.plant.bounds.compute_bounds` leaves them out).
    """
    missed_notes = (
        [f"branches {', '.join(missed)} do not reach the whole box within the joint limits (a "
         "sampled point of the box has no inverse-kinematics solution on them) and are left out "
         "of the worst case"] if missed else []
    )

    def pick(key: str, worst: str) -> ProvenBounds:
        f = min if worst == "min" else max
        return f(parts, key=lambda p: getattr(p, key))

    pm, pM, pp, ps = (
        pick("lambda_min", "min"), pick("lambda_max", "max"), pick("phi", "max"), pick("sigma_min_J", "min")
    )

    def worst_sampled(key: str, f) -> float | None:  # noqa: ANN001
        vals = [getattr(p, key) for p in parts]
        return None if any(v is None for v in vals) else f(vals)

    att = (
        min(p.attained_lambda_min for p in parts), max(p.attained_lambda_max for p in parts),
        max(p.attained_phi for p in parts), min(p.attained_sigma_min_J for p in parts),
    )
    return dataclasses.replace(
        pm,
        lambda_min=pm.lambda_min, lambda_max=pM.lambda_max, phi=pp.phi, sigma_min_J=ps.sigma_min_J,
        attained_lambda_min=att[0], attained_lambda_max=att[1], attained_phi=att[2],
        attained_sigma_min_J=att[3],
        gap_lambda_min=abs(pm.lambda_min - att[0]) / att[0],
        gap_lambda_max=abs(pM.lambda_max - att[1]) / att[1],
        gap_phi=abs(pp.phi - att[2]) / att[2] if att[2] > 0 else 0.0,
        gap_sigma_min_J=abs(ps.sigma_min_J - att[3]) / att[3],
        sampled_lambda_min=worst_sampled("sampled_lambda_min", min),
        sampled_lambda_max=worst_sampled("sampled_lambda_max", max),
        sampled_phi=worst_sampled("sampled_phi", max),
        sampled_sigma_min_J=worst_sampled("sampled_sigma_min_J", min),
        branch=WORST,
        workspace=dataclasses.replace(ws, branch=WORST),
        boxes=sum(p.boxes for p in parts),
        leaves=sum(p.leaves for p in parts),
        seconds=time.perf_counter() - t0,
        worst_boxes={
            "lambda_min": pm.worst_boxes["lambda_min"], "lambda_max": pM.worst_boxes["lambda_max"],
            "phi": pp.worst_boxes["phi"], "sigma_min_J": ps.worst_boxes["sigma_min_J"],
        },
        extreme_branches={"lambda_min": pm.branch, "lambda_max": pM.branch, "phi": pp.branch,
                          "sigma_min_J": ps.branch},
        face_pieces=sum(p.face_pieces for p in parts),
        branches=tuple(parts),
        notes=(
            f"worst case over the branches {', '.join(names)}: the branches the inverse kinematics "
            "finds at the box centre, less those the sampled estimate found not to reach a sampled "
            "point of the box; each branch kept is proved to reach every point of the box, but no "
            "proof says that these are all the branches reaching it (a branch the inverse kinematics "
            f"misses at the centre is not bounded): λ_m from {pm.branch}, λ_M from {pM.branch}, Φ "
            f"from {pp.branch}, σ_min(J) from {ps.branch}",
            *missed_notes,
        ),
    )


def _branch_workers(workers: int | None, branches: int) -> int:
    """Processes for proving ``branches`` branches (see :func:`proven_bounds`'s ``workers``)."""
    import multiprocessing as mp

    if "fork" not in mp.get_all_start_methods():
        return 1
    if workers is None:  # one per branch: those that stop early leave their CPU to the others
        return max(1, branches)
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise SpecError("workers", f"must be an integer >= 1, got {workers!r}.")
    return min(int(workers), branches)


#: What to try when a proof runs out of budget (the command line names its flags instead).
BUDGET_HINT = "raise max_boxes or time_limit, loosen tol, or shrink the box"


def _prove_branch(
    robot: Robot, branch: str, ws: Workspace, kw: dict, deadline: float, share: float,
    sampled: BoundsResult | None = None,
) -> ProvenBounds | tuple:
    """One branch's proof in a worker: the result, or ``(error class, message, extra, partial)``."""
    left = min(deadline - time.perf_counter(), share)
    if left <= 0:
        return ("ProofBudgetError", "the time budget ran out before this branch started.", {}, None)
    try:
        return proven_bounds(robot, ws, branch=branch, time_limit=left, sampled=sampled, **kw)
    except ProofError as exc:
        extra = ({"x": exc.x, "q": exc.q, "sigma": exc.sigma}
                 if isinstance(exc, ProofSingularError) else {})
        return (type(exc).__name__, str(exc), extra, exc.partial)


def _prove_branches_forked(
    robot: Robot, ws: Workspace, names: Sequence[str], kw: dict, deadline: float, workers: int,
    sampled: dict | None = None,
) -> list[ProvenBounds | tuple]:
    """The branch proofs on ``workers`` forked processes (:mod:`lyapforce.runtime.forkmap`), in order."""
    # Each branch gets its share of the time (workers × budget / branches), so that every one
    # starts and, when the budget runs out, leaves its best bounds for the worst case. The
    # workers inherit the arm; only the branch name goes to them.
    share = (deadline - time.perf_counter()) * workers / len(names)
    by_branch = sampled or {}
    return fork_map(lambda b: _prove_branch(robot, b, ws, kw, deadline, share, by_branch.get(b)),
                    [(b,) for b in names], workers=workers)


def _lam_min_text(p: ProvenBounds, spec: str) -> str:
    """``λ_m ≥ … kg``, or that it is not yet bounded away from 0 (a partial result)."""
    return f"λ_m ≥ {p.lambda_min:{spec}} kg" if p.lambda_min_bounded else "λ_m not yet bounded away from 0"


def _fmt(v: np.ndarray | Sequence[float]) -> str:
    return "(" + ", ".join(f"{float(c):.4g}" for c in v) + ")"


def _result(
    leaves: list[_Box],
    att: _Attained,
    robot: Robot,
    branch: str,
    ws: Workspace,
    e_max: float,
    tol: float,
    count: int,
    t0: float,
    sampled: BoundsResult | None,
    x_inf: Vec3 | None,
    ball_inside: bool | None,
    notes: list[str],
    plant: _ChainPlant | _PointPlant,
) -> ProvenBounds:
    def corners(b: _Box) -> tuple[Vec3, Vec3]:
        return tuple(float(v) for v in b.lo), tuple(float(v) for v in b.hi)  # type: ignore[return-value]

    bm = min(leaves, key=lambda b: b.lam_min)
    bM = max(leaves, key=lambda b: b.lam_max)
    bp = max(leaves, key=lambda b: b.phi)
    bs = min(leaves, key=lambda b: b.sigma)
    lam_min, lam_max, phi_u, sig = bm.lam_min, bM.lam_max, bp.phi, bs.sigma
    phi = up(arb(phi_u) * e_max)
    att_phi = att.phi * e_max

    def rel(a: float, b: float) -> float:
        return abs(a - b) / abs(b) if b not in (0.0, math.inf) else math.inf

    return ProvenBounds(
        lambda_min=lam_min,
        lambda_max=lam_max,
        phi=phi,
        sigma_min_J=sig,
        attained_lambda_min=att.lam_min,
        attained_lambda_max=att.lam_max,
        attained_phi=att_phi,
        attained_sigma_min_J=att.sigma,
        gap_lambda_min=rel(lam_min, att.lam_min),
        gap_lambda_max=rel(lam_max, att.lam_max),
        gap_phi=rel(phi, att_phi) if att_phi > 0 else (0.0 if phi == 0 else math.inf),
        gap_sigma_min_J=rel(sig, att.sigma),
        robot=robot.name,
        branch=branch,
        workspace=ws,
        e_max=e_max,
        tol=tol,
        boxes=count,
        leaves=len(leaves),
        seconds=time.perf_counter() - t0,
        sampled_lambda_min=None if sampled is None else sampled.lambda_min,
        sampled_lambda_max=None if sampled is None else sampled.lambda_max,
        sampled_phi=None if sampled is None else sampled.phi,
        sampled_sigma_min_J=None if sampled is None else sampled.sigma_min_J,
        x_inf=x_inf,
        error_ball_inside=ball_inside,
        worst_boxes={
            "lambda_min": corners(bm),
            "lambda_max": corners(bM),
            "phi": corners(bp),
            "sigma_min_J": corners(bs),
        },
        extreme_branches={q: branch for q in ("lambda_min", "lambda_max", "phi", "sigma_min_J")},
        coordinates=plant.coordinates,
        face_pieces=plant.face_pieces,
        notes=tuple(notes),
    )
