r"""A less conservative certificate: Lyapunov SDPs over the inertia/stiffness polytope.

The paper fixes the shape of its Lyapunov matrix P (30) and bounds V̇ with λ_M and Φ,
which leaves (41)–(43). For the linearised loop ``ż = F_0(B, k) z``
(:func:`lyapforce.analysis.linear.closed_loop_matrix`) this module instead searches, by
semidefinite programming (cvxpy + Clarabel), a Lyapunov matrix with

.. math:: F_v^T P_v + P_v F_v \preceq -2\alpha P_v, \quad P_v \succ 0
          \qquad \text{for every vertex } v,

two families of P being available:

* ``lyapunov="parameter"`` (default): ``P(B, k) = [[τB, B W], [Wᵀ B, S(B, k)]]`` with a free
  scale ``τ > 0``, a free ``W`` (3x4) and ``S`` multi-affine in the vertex parameters
  (affine in each of β (or b_1, b_2, b_n) and k, with the products ``b·k``). Because
  ``F_0 = F_c + E_1 B⁻¹ H(k)`` (``E_1 = [I; 0; 0]``,
  ``H(k) = [-k_D I, k_P I + k'_F k n nᵀ, k_I k n]``), the ``B⁻¹`` cancels:
  ``P F_0 = P F_c + [τI; Wᵀ] H(k)``, like (32). Both LMIs are then multi-affine in the
  parameters, so for every z their quadratic forms take their extremes over the box at
  its vertices: holding at the vertices implies holding everywhere in it. The paper's P
  (30) is the member ``τ = 1``, ``W = [-ρI, 0]``, so at ``Φ = 0`` this certifies everything
  (41)–(43) certify, and more. It proves stability for every *constant* B and k in the
  box (the linearised loop has constant B = B(x∞)).
* ``lyapunov="common"``: one constant ``X``. It must hold at the vertices of F's own
  polytope, so it also covers B and k varying arbitrarily in time; it is much more
  conservative (for a wide inertia range it is typically infeasible).

Vertex sets (``vertices=``):

* ``"isotropic"``: ``B = βI``, β ∈ [λ_m, λ_M], k ∈ [k_min, k_max]: 4 vertices. (For the
  common X: ``F_0`` is affine in ``(μ, μk)``, ``μ = 1/β``, and the image of the box under
  ``(μ, k) ↦ (μ, μk)`` is the trapezoid spanned by the images of its corners.)
* ``"aligned"``: ``B = R diag(b_1, b_2, b_n) Rᵀ`` in the plane frame (7), each ``b_i`` in
  [λ_m, λ_M]: 16 vertices (for the common X: affine in ``(μ_1, μ_2, μ_n, μ_n k)``).
* ``"full"``: any B with ``λ_m I ⪯ B ⪯ λ_M I`` in any orientation (a spectrahedron, not a
  polytope), common X only. ``B⁻¹ = μ_c I + δΔ`` with ``||Δ|| <= 1``; for each
  ``k ∈ {k_min, k_max}`` (the LMI is affine in k for fixed Δ) Petersen's lemma with a
  multiplier ``τ_k > 0`` gives the sufficient LMI

  .. math:: \begin{pmatrix} \Psi_k & X G & \tau_k \delta \tilde H_k^T \\
            G^T X & -\tau_k I & 0 \\ \tau_k \delta \tilde H_k & 0 & -\tau_k I
            \end{pmatrix} \preceq 0, \quad
            \Psi_k = \mathrm{He}(X F_0(I/\mu_c, k)) + 2\alpha X.

The SDP maximises the LMI margin γ (``LMI ⪯ -γ ||F|| I``) under ``I ⪯ P ⪯
POLYTOPIC_COND_MAX I``, in balanced coordinates ``z = D w``
(``scipy.linalg.matrix_balance``). Every certificate is re-checked in numpy (eigenvalues
of each ``P_v`` and of each LMI, with ``F_v`` recomputed from eq. (27)) before
``certified`` is set; the matrix returned is in the original coordinates.

This certificate is for the linearised loop (local exponential stability at the
equilibrium, robust to B and k in the set); the paper's (41)–(43) additionally cover the
nonlinear loop over ``||e|| <= e_max`` through Φ. The fair comparison is with (41)–(43)
at ``Φ = 0`` (:func:`lyapforce.analysis.linear.paper_certified`); both are reported.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from typing import Any, Literal

import cvxpy as cp
import numpy as np
import scipy.linalg

from lyapforce.analysis.closedloop import (
    StiffnessLike,
    closed_loop_matrix,
    inertia_range,
    loop_rows,
    plane_frame,
    stiffness_range,
    unit_normal,
)
from lyapforce.analysis.grid import GainGrid
from lyapforce.analysis.linear import bool_grid, grid_verdicts
from lyapforce.errors import CertificateError, SolverInaccurateWarning, SpecError
from lyapforce.spec import Gains, PlantBounds
from lyapforce.tolerances import (
    POLYTOPIC_COND_MAX,
    POLYTOPIC_LMI_MARGIN,
    POLYTOPIC_RECHECK_RTOL,
    POLYTOPIC_SCS_EPS,
    SOLVER_FEAS_TOL,
)

__all__ = [
    "VertexMode",
    "LyapunovMode",
    "PolytopicCertificate",
    "PolytopicRegion",
    "polytope_vertices",
    "PolytopicProblem",
    "polytopic_certificate",
    "max_decay_rate",
    "polytopic_region",
]

#: Which inertia set the common Lyapunov function must cover (see the module docstring).
VertexMode = Literal["isotropic", "aligned", "full"]
_MODES = ("isotropic", "aligned", "full")


def polytope_vertices(
    bounds: PlantBounds,
    stiffness: StiffnessLike,
    *,
    vertices: VertexMode = "isotropic",
    normal: Any = None,
) -> list[tuple[np.ndarray, float]]:
    """The ``(B, k)`` vertices of the inertia/stiffness polytope.

    Parameters
    ----------
    bounds : PlantBounds
        λ_m and λ_M of (37), kg (a missing λ_m is replaced as in
        :func:`lyapforce.analysis.closedloop.inertia_range`).
    stiffness : Environment, (float, float) or float
        Stiffness range, N/m.
    vertices : {"isotropic", "aligned"}
        4 isotropic vertices or 16 vertices aligned with the plane frame. (``"full"`` has
        no vertices; :class:`PolytopicProblem` treats it with a multiplier.)
    normal : (3,) array, optional
        Plane normal; default the environment's or ``(0, 0, 1)``.

    Returns
    -------
    list of ((3, 3) ndarray, float)
        Inertia (kg) and stiffness (N/m) at each vertex.
    """
    if vertices not in ("isotropic", "aligned"):
        raise SpecError("vertices", f"expected 'isotropic' or 'aligned', got {vertices!r}.")
    lam_min, lam_max, _ = inertia_range(bounds)
    k_min, k_max = stiffness_range(stiffness)
    ks = sorted({k_min, k_max})
    out: list[tuple[np.ndarray, float]] = []
    if vertices == "isotropic":
        for b in sorted({lam_min, lam_max}):
            for k in ks:
                out.append((b * np.eye(3), float(k)))
        return out
    R = plane_frame(unit_normal(normal, stiffness))
    lams = sorted({lam_min, lam_max})
    for b1 in lams:
        for b2 in lams:
            for bn in lams:
                for k in ks:
                    out.append((R @ np.diag([b1, b2, bn]) @ R.T, float(k)))
    return out


#: Which Lyapunov function is searched: ``"parameter"`` (affine in the vertex parameters,
#: the family that contains the paper's P (30)) or ``"common"`` (one constant X).
LyapunovMode = Literal["parameter", "common"]
_LYAP = ("parameter", "common")


@dataclass(frozen=True)
class PolytopicCertificate:
    """Result of the polytopic Lyapunov SDP, re-checked in numpy.

    The Lyapunov matrix, in the original coordinates ``z = (ẋ, e, s_n)``, is
    ``P(θ) = P0 + Σ_i θ_i P_i`` with θ named by ``theta_names`` (empty for a common X).

    Attributes
    ----------
    certified : bool
        The solver found a Lyapunov matrix and the numpy re-check passed: the linearised
        loop is exponentially stable with rate α for every inertia and stiffness of the set.
    alpha : float
        Decay rate α (``V̇ <= -2αV``), 1/s.
    vertices : str
        ``"isotropic"``, ``"aligned"`` or ``"full"``.
    lyapunov : str
        ``"parameter"`` or ``"common"``.
    n_constraints : int
        Number of vertex LMIs.
    status : str
        Solver status (``"optimal"``, ``"infeasible"``, ``"solver_error"``, ...).
    solver : str
        cvxpy solver name.
    solve_time_s : float
        Wall time of the solve, s.
    recheck_min_eig_P : float
        Smallest eigenvalue of P over its largest, worst vertex (balanced coordinates).
    recheck_max_eig_lmi : float
        Largest eigenvalue of any LMI as posed over its largest absolute eigenvalue (< 0).
    condition_number : float
        Largest ``cond(P_v)`` over the vertices (balanced coordinates).
    theta_names : tuple of str
        Parameters of P: ``("beta", "k", "beta*k")`` (isotropic),
        ``("b1", "b2", "bn", "k", "b1*k", "b2*k", "bn*k")`` (aligned; eigenvalues of B in
        the plane frame (7)), ``()`` (common).
    P0 : tuple of tuple of float
        Constant part of P (``()`` when not certified).
    P_coeffs : tuple
        One 7x7 matrix per θ.
    frame : tuple of tuple of float
        The plane frame ``R = (p_1 p_2 n)`` of eq. (7).
    lambda_min_assumed : bool
        λ_m was not given: the inertia set is ``[λ_M/100, λ_M]``
        (:func:`~lyapforce.analysis.closedloop.assumed_lambda_min`), so the proof covers the true
        inertias only if their λ_m is at least that.
    """

    certified: bool
    alpha: float
    vertices: str
    lyapunov: str
    n_constraints: int
    status: str
    solver: str
    solve_time_s: float
    recheck_min_eig_P: float
    recheck_max_eig_lmi: float
    condition_number: float
    theta_names: tuple[str, ...] = ()
    P0: tuple[tuple[float, ...], ...] = ()
    P_coeffs: tuple[tuple[tuple[float, ...], ...], ...] = ()
    frame: tuple[tuple[float, ...], ...] = ()
    lambda_min_assumed: bool = False

    def lyapunov_matrix(self, B: Any, stiffness: float) -> np.ndarray:
        """Evaluate the certified ``P`` at an inertia and a stiffness of the set.

        Parameters
        ----------
        B : float or (3, 3) array
            Inertia, kg (isotropic: ``βI``; aligned: diagonal in the plane frame).
        stiffness : float
            k, N/m.

        Returns
        -------
        (7, 7) ndarray
            ``V = ½ zᵀ P z`` up to the factor; ``P ≻ 0``.
        """
        if not self.certified:
            raise CertificateError("no Lyapunov matrix: the SDP did not certify these gains.")
        P = np.array(self.P0, dtype=float)
        if not self.theta_names:
            return P
        Bm = np.asarray(B, dtype=float)
        Bm = float(Bm) * np.eye(3) if Bm.ndim == 0 else Bm
        if self.theta_names[0] == "beta":
            theta = _theta((float(np.trace(Bm)) / 3.0,), float(stiffness))
        else:
            R = np.array(self.frame)
            theta = _theta(tuple(np.diag(R.T @ Bm @ R)), float(stiffness))
        for t, Pi in zip(theta, self.P_coeffs, strict=True):
            P = P + t * np.array(Pi)
        return P


def _theta(b: tuple[float, ...], k: float) -> tuple[float, ...]:
    """Parameters of P: the inertia eigenvalue(s) b, the stiffness k, and each product b·k."""
    b = tuple(float(v) for v in b)
    return (*b, float(k), *(v * float(k) for v in b))


def _mat(a: np.ndarray) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(float(v) for v in row) for row in a)


class PolytopicProblem:
    """The polytopic Lyapunov SDP, built with cvxpy parameters and re-solved.

    Gains and α only change parameter values (DPP), so a grid of gains is solved
    without recompiling; the problem is rebuilt only when the balancing scaling D (powers
    of two) changes. See ``/work/shared/NOTES.md``.

    Parameters
    ----------
    bounds : PlantBounds
        λ_m, λ_M (kg).
    stiffness : Environment, (float, float) or float
        Stiffness range, N/m.
    vertices : {"isotropic", "aligned", "full"}
        Inertia set covered (module docstring).
    lyapunov : {"parameter", "common"}
        Lyapunov function searched; ``"full"`` needs ``"common"``.
    normal : (3,) array, optional
        Plane normal; default the environment's or ``(0, 0, 1)``.
    solver : str
        cvxpy solver name, ``"CLARABEL"`` (default) or ``"SCS"``.
    """

    def __init__(
        self,
        bounds: PlantBounds,
        stiffness: StiffnessLike,
        *,
        vertices: VertexMode = "isotropic",
        lyapunov: LyapunovMode = "parameter",
        normal: Any = None,
        solver: str = "CLARABEL",
    ) -> None:
        if vertices not in _MODES:
            raise SpecError("vertices", f"expected one of {', '.join(_MODES)}, got {vertices!r}.")
        if lyapunov not in _LYAP:
            raise SpecError("lyapunov", f"expected 'parameter' or 'common', got {lyapunov!r}.")
        if vertices == "full" and lyapunov != "common":
            raise SpecError(
                "lyapunov",
                "vertices='full' (any orientation of B) is only implemented with lyapunov='common'.",
            )
        self.bounds = bounds
        self.vertices = vertices
        self.lyapunov = lyapunov
        self.normal = unit_normal(normal, stiffness)
        self.frame = plane_frame(self.normal)
        self.k_range = stiffness_range(stiffness)
        lam = inertia_range(bounds)
        self.lambda_range = (lam.lambda_min, lam.lambda_max)
        self.lambda_min_assumed = lam.assumed
        self.solver = str(solver).upper()
        lam_min, lam_max = self.lambda_range
        if vertices == "full":
            mu_c = 0.5 * (1.0 / lam_min + 1.0 / lam_max)
            self._points = [(np.eye(3) / mu_c, k) for k in sorted(set(self.k_range))]
            self._thetas: list[tuple[float, ...]] = [() for _ in self._points]
            self.theta_names: tuple[str, ...] = ()
        else:
            self._points = polytope_vertices(
                bounds, stiffness, vertices=vertices, normal=self.normal
            )
            R = self.frame
            if vertices == "isotropic":
                self._thetas = [_theta((float(B[0, 0]),), k) for B, k in self._points]
                self.theta_names = ("beta", "k", "beta*k")
            else:
                self._thetas = [_theta(tuple(np.diag(R.T @ B @ R)), k) for B, k in self._points]
                self.theta_names = ("b1", "b2", "bn", "k", "b1*k", "b2*k", "bn*k")
            if lyapunov == "common":
                self.theta_names = ()
        self._D: np.ndarray | None = None
        self._cache: dict[bytes, dict[str, Any]] = {}

    # ------------------------------------------------------------------ numbers
    def _H(self, gains: Gains, k: float) -> np.ndarray:
        """``H(k) = [-k_D I, k_P I + k'_F k n nᵀ, k_I k n]`` so that ``F_0 = F_c + E_1 B⁻¹ H``."""
        return loop_rows(gains.kp, gains.kd, gains.kf, gains.ki, k, self.normal)

    def _balanced(self, gains: Gains) -> tuple[np.ndarray, list[np.ndarray]]:
        mats = [closed_loop_matrix(gains, B, k, self.normal) for B, k in self._points]
        D = _balance(sum(mats))
        return D, [(1.0 / D)[:, None] * F * D[None, :] for F in mats]

    # ------------------------------------------------------------------ construction
    _BUILT = (
        "_D",
        "_alpha",
        "_margin",
        "_t",
        "_Hp",
        "_X",
        "_W",
        "_S",
        "_Ps",
        "_lmis",
        "_tau",
        "_problem",
    )

    def _build(self, D: np.ndarray) -> None:
        key = D.tobytes()
        if key in self._cache:  # D is made of powers of two: grids revisit the same few
            self.__dict__.update(self._cache[key])
            return
        self._build_new(D)
        self._cache[key] = {n: self.__dict__[n] for n in self._BUILT if n in self.__dict__}

    def _build_new(self, D: np.ndarray) -> None:
        nz = 7
        d1 = D[:3]
        Dinv = 1.0 / D
        self._D = D.copy()
        self._alpha = cp.Parameter(nonneg=True)
        self._margin = cp.Parameter(nonneg=True)
        self._t = cp.Variable()
        self._Hp = [cp.Parameter((3, nz)) for _ in self._points]
        cons: list[cp.Constraint] = []
        I7 = np.eye(nz)
        if self.lyapunov == "common":
            X = cp.Variable((nz, nz), symmetric=True)
            self._X = X
            Ps = [X for _ in self._points]
        else:
            self._W = cp.Variable((3, 4))
            # P11 = τ B: the scale τ > 0 is free, so that the normalisation P ⪰ I does not
            # fix the size of B (P F's first block row is then τ H, still affine).
            self._scale = cp.Variable(nonneg=True)
            self._S = [
                cp.Variable((4, 4), symmetric=True) for _ in range(len(self.theta_names) + 1)
            ]
            Ps = []
            for (B, _k), theta in zip(self._points, self._thetas, strict=True):
                Bw = d1[:, None] * B * d1[None, :]
                S = self._S[0] + sum(t * Si for t, Si in zip(theta, self._S[1:], strict=True))
                P = cp.bmat([[self._scale * Bw, Bw @ self._W], [self._W.T @ Bw, S]])
                Ps.append((P + P.T) / 2)
        self._Ps = Ps
        Fc = np.zeros((nz, nz))
        Fc[3:6, :3] = -np.eye(3)
        Fc[6, 3:6] = self.normal
        Fcw = Dinv[:, None] * Fc * D[None, :]
        E1 = np.zeros((nz, 3))
        E1[:3] = np.eye(3)
        self._lmis = []
        if self.vertices == "full":
            lam_min, lam_max = self.lambda_range
            mu_c = 0.5 * (1.0 / lam_min + 1.0 / lam_max)
            delta = 0.5 * (1.0 / lam_min - 1.0 / lam_max)
            # D⁻¹ F D = F_cw + (D⁻¹ E_1)(μ_c I + δΔ)(H D), ||Δ|| <= 1: here the H
            # parameters hold H D (not d1 H D), so that Δ stays unscaled.
            E1d = Dinv[:, None] * E1
            self._tau = cp.Variable(len(self._points), nonneg=True)
            X = self._X
            for j in range(len(self._points)):
                Hw = self._Hp[j]  # H D
                Fmid = Fcw + mu_c * (E1d @ Hw)
                psi = Fmid.T @ X + X @ Fmid + 2 * self._alpha * X
                off = X @ E1d
                tH = self._tau[j] * (delta * Hw)
                Z33 = np.zeros((3, 3))
                M = cp.bmat(
                    [
                        [psi, off, tH.T],
                        [off.T, -self._tau[j] * np.eye(3), Z33],
                        [tH, Z33, -self._tau[j] * np.eye(3)],
                    ]
                )
                Ms = (M + M.T) / 2
                self._lmis.append(Ms)
                cons.append(Ms << -(self._margin * self._t) * np.eye(nz + 6))
        else:
            for (B, _k), P, Hw in zip(self._points, Ps, self._Hp, strict=True):
                Bw = d1[:, None] * B * d1[None, :]
                if self.lyapunov == "common":
                    Fw = Fcw + E1 @ np.linalg.inv(Bw) @ Hw
                    L = Fw.T @ P + P @ Fw
                else:
                    # P F = P F_c + [I; Wᵀ] H: the B⁻¹ of F cancels against P's first block column
                    PF = P @ Fcw + cp.vstack([self._scale * Hw, self._W.T @ Hw])
                    L = PF + PF.T
                L = L + 2 * self._alpha * P
                Ls = (L + L.T) / 2
                self._lmis.append(Ls)
                cons.append(Ls << -(self._margin * self._t) * I7)
        for P in Ps if self.lyapunov == "parameter" else Ps[:1]:
            cons += [P >> I7, P << POLYTOPIC_COND_MAX * I7]
        # Maximise the LMI margin γ (in units of ||F||): a certificate well inside the
        # feasible set survives the numpy re-check; minimising cond(P) instead drives
        # the LMIs onto their boundary.
        cons.append(self._t <= 1.0)
        self._problem = cp.Problem(cp.Maximize(self._t), cons)

    # ------------------------------------------------------------------ solve
    def solve(self, gains: Gains, *, alpha: float = 0.0) -> PolytopicCertificate:
        """Search a Lyapunov matrix for ``gains`` with decay rate ``alpha``.

        Parameters
        ----------
        gains : Gains
            Controller gains.
        alpha : float
            Required decay rate α >= 0, 1/s.

        Returns
        -------
        PolytopicCertificate
            ``certified`` is True only after the numpy re-check.
        """
        a = float(alpha)
        if not np.isfinite(a) or a < 0:
            raise SpecError("alpha", f"the decay rate must be finite and >= 0 1/s, got {alpha!r}.")
        D, Fb = self._balanced(gains)
        if self._D is None or not np.array_equal(D, self._D):
            self._build(D)
        d1 = D[:3]
        left = np.ones(3) if self.vertices == "full" else d1
        for par, (_B, k) in zip(self._Hp, self._points, strict=True):
            par.value = left[:, None] * self._H(gains, k) * D[None, :]
        self._alpha.value = a
        self._margin.value = max(np.linalg.norm(F, 2) for F in Fb)
        kwargs: dict[str, Any] = {}
        if self.solver == "CLARABEL":
            kwargs = {
                "tol_feas": SOLVER_FEAS_TOL,
                "tol_gap_abs": SOLVER_FEAS_TOL,
                "tol_gap_rel": SOLVER_FEAS_TOL,
            }
        elif self.solver == "SCS":
            kwargs = {
                "eps_abs": POLYTOPIC_SCS_EPS,
                "eps_rel": POLYTOPIC_SCS_EPS,
                "max_iters": 20000,
            }
        t0 = time.perf_counter()
        try:
            self._problem.solve(solver=self.solver, **kwargs)
            status = str(self._problem.status)
        except cp.SolverError:
            status = "solver_error"
        dt = time.perf_counter() - t0
        if status.endswith("inaccurate"):
            warnings.warn(
                f"{self.solver} returned {status!r}; the certificate is re-checked in numpy.",
                SolverInaccurateWarning,
                stacklevel=2,
            )
        common = {
            "alpha": a,
            "vertices": self.vertices,
            "lyapunov": self.lyapunov,
            "n_constraints": len(self._points),
            "status": status,
            "solver": self.solver,
            "solve_time_s": dt,
            "lambda_min_assumed": self.lambda_min_assumed,
        }
        if (
            status not in ("optimal", "optimal_inaccurate")
            or self._t.value is None
            or float(self._t.value) <= POLYTOPIC_LMI_MARGIN
        ):
            nan = float("nan")
            return PolytopicCertificate(
                certified=False,
                recheck_min_eig_P=nan,
                recheck_max_eig_lmi=nan,
                condition_number=nan,
                **common,
            )
        Pv = self._numeric_P(D)
        min_p, max_lmi, cond = self._recheck(Pv, Fb, a, D)
        ok = min_p > POLYTOPIC_RECHECK_RTOL and max_lmi < -POLYTOPIC_RECHECK_RTOL
        extra: dict[str, Any] = {}
        if ok:
            P0, coeffs = self._original_terms(D)
            extra = {
                "theta_names": self.theta_names,
                "P0": _mat(P0),
                "P_coeffs": tuple(_mat(c) for c in coeffs),
                "frame": _mat(self.frame),
            }
        return PolytopicCertificate(
            certified=bool(ok),
            recheck_min_eig_P=min_p,
            recheck_max_eig_lmi=max_lmi,
            condition_number=cond,
            **common,
            **extra,
        )

    def _numeric_P(self, D: np.ndarray) -> list[np.ndarray]:
        """The vertex Lyapunov matrices, rebuilt in numpy from the solver's variables."""
        if self.lyapunov == "common":
            X = 0.5 * (self._X.value + self._X.value.T)
            return [X for _ in self._points]
        d1 = D[:3]
        W = self._W.value
        S = [0.5 * (s.value + s.value.T) for s in self._S]
        out = []
        for (B, _k), theta in zip(self._points, self._thetas, strict=True):
            Bw = d1[:, None] * B * d1[None, :]
            Sv = S[0] + sum(t * Si for t, Si in zip(theta, S[1:], strict=True))
            out.append(np.block([[self._scale.value * Bw, Bw @ W], [W.T @ Bw, Sv]]))
        return out

    def _recheck(
        self, Pv: list[np.ndarray], Fb: list[np.ndarray], alpha: float, D: np.ndarray
    ) -> tuple[float, float, float]:
        """Eigenvalues, in numpy, of each P_v and of each LMI evaluated with F_v from eq. (27)."""
        min_p, worst, cond = np.inf, -np.inf, 0.0
        for P in Pv:
            ev = np.linalg.eigvalsh(P)
            min_p = min(min_p, float(ev[0] / np.max(np.abs(ev))))
            cond = max(cond, float(ev[-1] / ev[0]) if ev[0] > 0 else float("inf"))
        if self.vertices == "full":
            X = Pv[0]
            lam_min, lam_max = self.lambda_range
            delta = 0.5 * (1.0 / lam_min - 1.0 / lam_max)
            Dinv = 1.0 / D
            E1 = np.zeros((7, 3))
            E1[:3] = np.eye(3)
            E1d = Dinv[:, None] * E1
            for j, (F, Hp) in enumerate(zip(Fb, self._Hp, strict=True)):
                tau = float(self._tau.value[j])
                Hw = Hp.value
                psi = F.T @ X + X @ F + 2 * alpha * X  # F = F_0(I/μ_c, k_j), balanced
                off = X @ E1d
                tH = tau * delta * Hw
                M = np.block(
                    [
                        [psi, off, tH.T],
                        [off.T, -tau * np.eye(3), np.zeros((3, 3))],
                        [tH, np.zeros((3, 3)), -tau * np.eye(3)],
                    ]
                )
                ev = np.linalg.eigvalsh(0.5 * (M + M.T))
                worst = max(worst, float(ev[-1] / np.max(np.abs(ev))))
        else:
            for P, F in zip(Pv, Fb, strict=True):
                L = F.T @ P + P @ F + 2 * alpha * P
                ev = np.linalg.eigvalsh(0.5 * (L + L.T))
                worst = max(worst, float(ev[-1] / np.max(np.abs(ev))))
        return float(min_p), float(worst), float(cond)

    def _original_terms(self, D: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
        """``P(θ) = P0 + Σ θ_i P_i`` in the original coordinates (``P_z = D⁻¹ P_w D⁻¹``)."""
        Dinv = 1.0 / D

        def back(Pw: np.ndarray) -> np.ndarray:
            return Dinv[:, None] * Pw * Dinv[None, :]

        if self.lyapunov == "common":
            return back(0.5 * (self._X.value + self._X.value.T)), []
        d1 = D[:3]
        W = self._W.value
        S = [0.5 * (s.value + s.value.T) for s in self._S]
        Z3, Z34 = np.zeros((3, 3)), np.zeros((3, 4))
        P0 = back(np.block([[Z3, Z34], [Z34.T, S[0]]]))
        R = self.frame
        if self.theta_names[0] == "beta":
            dirs = [np.eye(3)]
        else:
            dirs = [np.outer(R[:, i], R[:, i]) for i in range(3)]
        coeffs = []
        for Bdir, Si in zip(dirs, S[1 : 1 + len(dirs)], strict=True):
            Bw = d1[:, None] * Bdir * d1[None, :]
            coeffs.append(back(np.block([[self._scale.value * Bw, Bw @ W], [W.T @ Bw, Si]])))
        for Si in S[1 + len(dirs) :]:  # k and the products b·k: S block only
            coeffs.append(back(np.block([[Z3, Z34], [Z34.T, Si]])))
        return P0, coeffs


def _balance(F: np.ndarray) -> np.ndarray:
    """Diagonal scaling ``D`` (vector) such that ``D⁻¹ F D`` is balanced (powers of 2)."""
    _, (scale, _perm) = scipy.linalg.matrix_balance(F, permute=False, separate=True)
    return np.asarray(scale, dtype=float)


def polytopic_certificate(
    gains: Gains,
    bounds: PlantBounds,
    stiffness: StiffnessLike,
    *,
    alpha: float = 0.0,
    vertices: VertexMode = "isotropic",
    lyapunov: LyapunovMode = "parameter",
    normal: Any = None,
    solver: str = "CLARABEL",
) -> PolytopicCertificate:
    """Quadratic Lyapunov function of the linearised loop over the polytope.

    Parameters
    ----------
    gains : Gains
        Controller gains.
    bounds : PlantBounds
        λ_m, λ_M, kg.
    stiffness : Environment, (float, float) or float
        Stiffness range, N/m.
    alpha : float
        Required decay rate, 1/s.
    vertices : {"isotropic", "aligned", "full"}
        Inertia set covered (module docstring).
    lyapunov : {"parameter", "common"}
        Parameter-dependent P (default) or one common X.
    normal : (3,) array, optional
        Plane normal.
    solver : str
        ``"CLARABEL"`` or ``"SCS"``.

    Returns
    -------
    PolytopicCertificate
    """
    prob = PolytopicProblem(
        bounds, stiffness, vertices=vertices, lyapunov=lyapunov, normal=normal, solver=solver
    )
    return prob.solve(gains, alpha=alpha)


def max_decay_rate(
    gains: Gains,
    bounds: PlantBounds,
    stiffness: StiffnessLike,
    *,
    vertices: VertexMode = "isotropic",
    lyapunov: LyapunovMode = "parameter",
    normal: Any = None,
    rtol: float = 1e-3,
    solver: str = "CLARABEL",
) -> PolytopicCertificate:
    """The largest certified decay rate α, by bisection on the (quasi-convex) SDP.

    α cannot exceed the slowest vertex's ``-max Re λ(F_v)``, which is the upper end of
    the bisection.

    Parameters
    ----------
    gains : Gains
        Controller gains.
    bounds : PlantBounds
        λ_m, λ_M, kg.
    stiffness : Environment, (float, float) or float
        Stiffness range, N/m.
    vertices : {"isotropic", "aligned", "full"}
        Inertia set covered.
    lyapunov : {"parameter", "common"}
        Lyapunov function searched.
    normal : (3,) array, optional
        Plane normal.
    rtol : float
        Relative width of the final α bracket.
    solver : str
        cvxpy solver.

    Returns
    -------
    PolytopicCertificate
        The certificate at the largest certified α (``certified`` False with α = 0 when
        not even α = 0 is certified).
    """
    prob = PolytopicProblem(
        bounds, stiffness, vertices=vertices, lyapunov=lyapunov, normal=normal, solver=solver
    )
    best = prob.solve(gains, alpha=0.0)
    if not best.certified:
        return best
    pts = polytope_vertices(bounds, stiffness, normal=prob.normal)
    hi = min(
        -float(np.max(np.linalg.eigvals(closed_loop_matrix(gains, B, k, prob.normal)).real))
        for B, k in pts
    )
    lo = 0.0
    while hi - lo > rtol * max(hi, 1e-12):
        mid = 0.5 * (lo + hi)
        c = prob.solve(gains, alpha=mid)
        if c.certified:
            lo, best = mid, c
        else:
            hi = mid
    return best


@dataclass(frozen=True)
class PolytopicRegion:
    """SDP-certified gains against (41)–(43) and the exact region on a (k_P, k_D) grid.

    Attributes
    ----------
    grid : GainGrid
        The grid: k_P (N/m, columns), k_D (N s/m, rows), the fixed k_F and k_I.
    alpha : float
        The decay rate required of the SDP, 1/s.
    vertices : str
        Inertia set covered by the SDP.
    lyapunov : str
        Lyapunov function searched by the SDP.
    stable : tuple of tuple of bool
        Exact isotropic stability (Routh–Hurwitz) at λ_M, k_max.
    sdp_certified : tuple of tuple of bool
        The SDP certifies the point (re-checked).
    paper_certified : tuple of tuple of bool
        (41)–(43) with the bounds' Φ.
    paper_certified_linear : tuple of tuple of bool
        (41)–(43) with Φ = 0 (their verdict on the linearised loop).
    sdp_only : tuple of (float, float)
        ``(k_P, k_D)`` certified by the SDP but not by (41)–(43) at Φ = 0.
    counts : dict
        Sizes of each set and of their differences.
    solve_time_s : float
        Total SDP time, s.
    """

    grid: GainGrid
    alpha: float
    vertices: str
    lyapunov: str
    stable: tuple[tuple[bool, ...], ...]
    sdp_certified: tuple[tuple[bool, ...], ...]
    paper_certified: tuple[tuple[bool, ...], ...]
    paper_certified_linear: tuple[tuple[bool, ...], ...]
    sdp_only: tuple[tuple[float, float], ...]
    counts: dict[str, int]
    solve_time_s: float


def polytopic_region(
    bounds: PlantBounds,
    stiffness: StiffnessLike,
    grid: GainGrid,
    *,
    alpha: float = 0.0,
    vertices: VertexMode = "isotropic",
    lyapunov: LyapunovMode = "parameter",
    normal: Any = None,
    solver: str = "CLARABEL",
    show_progress: bool | None = None,
) -> PolytopicRegion:
    """Which grid gains the SDP certifies, beside (41)–(43) and the exact region.

    Parameters
    ----------
    bounds : PlantBounds
        λ_m, λ_M, Φ.
    stiffness : Environment, (float, float) or float
        Stiffness range, N/m.
    grid : GainGrid
        The (k_P, k_D) grid at fixed k_F (1) and k_I (1/s).
    alpha : float
        Decay rate required of the SDP, 1/s.
    vertices : {"isotropic", "aligned", "full"}
        Inertia set covered by the SDP.
    lyapunov : {"parameter", "common"}
        Lyapunov function searched.
    normal : (3,) array, optional
        Plane normal.
    solver : str
        ``"CLARABEL"`` (default) or ``"SCS"`` (several times faster on this small SDP;
        every certificate is re-checked either way).
    show_progress : bool, optional
        Progress bar (default: when stderr is a terminal).

    Returns
    -------
    PolytopicRegion
    """
    from lyapforce.runtime.progress import progress_bar

    v = grid_verdicts(bounds, stiffness, grid)
    stable, pap, pap0 = v.stable, v.certified, v.certified_linear
    prob = PolytopicProblem(
        bounds, stiffness, vertices=vertices, lyapunov=lyapunov, normal=normal, solver=solver
    )
    sdp = np.zeros_like(stable)
    total = 0.0
    with progress_bar(grid.size, "polytopic SDP grid", show=show_progress) as bar:
        for i, j in np.ndindex(*grid.shape):
            if stable[i, j]:  # an unstable vertex cannot have a Lyapunov function
                c = prob.solve(grid.gains(i, j), alpha=alpha)
                sdp[i, j] = c.certified
                total += c.solve_time_s
            bar.advance()
    only = sdp & ~pap0
    counts = {
        "points": int(stable.size),
        "stable": int(stable.sum()),
        "sdp_certified": int(sdp.sum()),
        "paper_certified": int(pap.sum()),
        "paper_certified_linear": int(pap0.sum()),
        "sdp_only": int(only.sum()),
        "paper_only": int((pap0 & ~sdp).sum()),
        "sdp_unstable": int((sdp & ~stable).sum()),
    }
    return PolytopicRegion(
        grid=grid,
        alpha=float(alpha),
        vertices=vertices,
        lyapunov=lyapunov,
        stable=bool_grid(stable),
        sdp_certified=bool_grid(sdp),
        paper_certified=bool_grid(pap),
        paper_certified_linear=bool_grid(pap0),
        sdp_only=grid.points(only),
        counts=counts,
        solve_time_s=total,
    )
