"""Every verdict carries its scope: counterexamples to what the polytopic certificate does not cover.

The polytopic SDP (:mod:`lyapforce.analysis.polytopic`) certifies the linearised loop for frozen isotropic
B = βI and frozen k. Two constructions refute any wider reading, and the tool's scope labels
must not claim what they refute:

1. an SPD inertia with the UR5's eigenvalues at x∞ (4.44, 11.1, 16.4 kg, inside [λ_m, λ_M]) in a
   rotated eigenbasis, for which the certificate's inequality FᵀP + PF + 2αP ≺ 0 fails at every
   β of the isotropic family (checked by the LMI's largest eigenvalue);
2. a periodic switching of the stiffness between two vertices of the box, each vertex certified,
   under which the state grows (the monodromy matrix has spectral radius > 1).

The gains and bounds are those of the UR5 default problem's report (k_P = 5000 N/m, k_D = 500
N·s/m, k_F = 0, k_I = 6.188 1/s; λ_m = 4.335, λ_M = 31.63, Φ = 16.71 kg; k ∈ [5e3, 5e4] N/m).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from lyapforce.analysis.linear import closed_loop_matrix
from lyapforce.analysis.polytopic import max_decay_rate
from lyapforce.spec import Gains, PlantBounds, to_dict
from lyapforce.status import (
    LINEAR_EXACT_ISOTROPIC,
    LINEAR_SEARCH_ANY_SPD,
    POLYTOPIC_ALIGNED,
    POLYTOPIC_ISOTROPIC,
    SAMPLED_DATA_ISOTROPIC,
    SIMULATED,
    BoundsKind,
    InertiaSet,
    Loop,
    Parameters,
    ScopeGroup,
    theorem_scope,
)

GAINS = Gains(kp=5000.0, kd=500.0, kf=0.0, ki=6.188)
BOUNDS = PlantBounds(lambda_max=31.63, phi=16.71, lambda_min=4.335)
STIFFNESS = (5.0e3, 5.0e4)
NORMAL = np.array([0.0, 0.0, -1.0])
#: Eigenvalues of the UR5's B(x∞) on the default table problem, kg.
UR5_EIGENVALUES = (4.44, 11.1, 16.4)


def _rotation(axis, angle: float) -> np.ndarray:
    """Rodrigues' formula: rotation by ``angle`` (rad) about ``axis``."""
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


@pytest.fixture(scope="module")
def certificate():
    pc = max_decay_rate(GAINS, BOUNDS, STIFFNESS, normal=NORMAL, rtol=1e-2)
    assert pc.certified and pc.alpha > 0 and pc.theta_names == ("beta", "k", "beta*k")
    return pc


def test_unaligned_inertia_within_bounds_fails_the_isotropic_certificate(certificate):
    """B = Q diag(4.44, 11.1, 16.4) Qᵀ, Q not aligned with n: inside [λ_m, λ_M], yet for every β
    of the certified family P(β, k) the LMI FᵀP + PF + 2αP has a positive eigenvalue."""
    Q = _rotation([1.0, 1.0, 0.0], 0.7)
    B = Q @ np.diag(UR5_EIGENVALUES) @ Q.T
    eig = np.linalg.eigvalsh(B)
    assert BOUNDS.lambda_min <= eig[0] and eig[-1] <= BOUNDS.lambda_max
    assert abs(Q[:, 2] @ NORMAL) < 0.99  # not aligned with n
    alpha = certificate.alpha
    for k in STIFFNESS:
        F = closed_loop_matrix(GAINS, B, k, NORMAL)
        worst = []
        for beta in np.geomspace(BOUNDS.lambda_min, BOUNDS.lambda_max, 200):
            P = certificate.lyapunov_matrix(beta, k)
            M = F.T @ P + P @ F + 2.0 * alpha * P
            ev = np.linalg.eigvalsh(0.5 * (M + M.T))
            worst.append(ev[-1] / np.max(np.abs(ev)))
        # Relative to the LMI's magnitude, its largest eigenvalue stays positive for every β
        # (the smallest found is ~2e-4 at k_max, ~6e-3 at k_min): far above rounding, 1e-12.
        assert min(worst) > 1e-5, (k, min(worst))
        # Isotropic control: at B = βI itself the certificate's inequality holds (< 0).
        P = certificate.lyapunov_matrix(BOUNDS.lambda_max, k)
        Fi = closed_loop_matrix(GAINS, BOUNDS.lambda_max, k, NORMAL)
        M = Fi.T @ P + P @ Fi + 2.0 * alpha * P
        assert np.linalg.eigvalsh(0.5 * (M + M.T))[-1] < 0


def test_switching_between_certified_vertices_grows(certificate):
    """k switching between k_min and k_max every τ = 51 ms at β = λ_M: each frozen vertex decays at
    rate ≥ α, the switched loop grows (monodromy spectral radius > 1; a simulated state too)."""
    Fa = closed_loop_matrix(GAINS, BOUNDS.lambda_max, STIFFNESS[0], NORMAL)
    Fb = closed_loop_matrix(GAINS, BOUNDS.lambda_max, STIFFNESS[1], NORMAL)
    for F in (Fa, Fb):
        assert -np.max(np.linalg.eigvals(F).real) >= certificate.alpha * (1 - 1e-9)
    tau = 0.0514
    Ea, Eb = expm(Fa * tau), expm(Fb * tau)
    radius = np.max(np.abs(np.linalg.eigvals(Eb @ Ea)))
    assert radius > 1.2  # growth rate log(radius)/(2τ) ≈ 2 1/s
    z = np.ones(7)
    norms = [np.linalg.norm(z)]
    for _ in range(40):  # 4.1 s of switching
        z = Eb @ (Ea @ z)
        norms.append(np.linalg.norm(z))
    assert norms[-1] > 100.0 * norms[0]
    # Frozen at either vertex the same start decays.
    assert np.linalg.norm(expm(Fa * 40 * 2 * tau) @ np.ones(7)) < norms[0]


def test_scopes_do_not_claim_what_the_counterexamples_refute():
    """The polytopic result's scope: linearised loop, isotropic (or aligned) B only, B and k frozen;
    never the robot. Its JSON says so; only the theorem covers the robot's inertia set."""
    for scope in (POLYTOPIC_ISOTROPIC, POLYTOPIC_ALIGNED, LINEAR_EXACT_ISOTROPIC,
                  LINEAR_SEARCH_ANY_SPD, SAMPLED_DATA_ISOTROPIC):
        assert scope.loop is Loop.LINEARISED and scope.parameters is Parameters.FROZEN
        assert not scope.covers_robot and scope.group is ScopeGroup.LINEARISED
        text = scope.describe()
        assert "B and k constant in time" in text and "not valid for B, k that vary" in text
    assert POLYTOPIC_ISOTROPIC.inertia is InertiaSet.ISOTROPIC
    assert "only B = βI" in POLYTOPIC_ISOTROPIC.describe()
    doc = to_dict(POLYTOPIC_ISOTROPIC)
    assert doc["loop"] == "linearised" and doc["inertia"] == "isotropic" and doc["parameters"] == "frozen"
    assert not SIMULATED.covers_robot and SIMULATED.group is ScopeGroup.SIMULATION
    for kind, phrase in ((BoundsKind.GIVEN, "for the bounds given"),
                         (BoundsKind.SAMPLED, "sampled estimate"),
                         (BoundsKind.GUARANTEED, "proved over the workspace")):
        th = theorem_scope(kind)
        assert th.covers_robot and th.group is ScopeGroup.THEOREM and phrase in th.describe()


def test_report_wording_labels_the_polytopic_rate_as_frozen_and_isotropic():
    from lyapforce.report.wording import POLYTOPIC_RATE_LABEL

    for vertices, label in POLYTOPIC_RATE_LABEL.items():
        assert "linearised loop with frozen" in label and "not a rate for the robot" in label
        assert "certified" not in label, vertices


def test_a_failed_theorem_check_claims_nothing_proved():
    """``theorem_scope(kind, certified=False)``: the same loop, inertias and bounds, evidence "not
    proved"; it never covers the robot, and its sentence does not open with "proved"."""
    from lyapforce.status import Evidence

    for kind in BoundsKind:
        ok, failed = theorem_scope(kind), theorem_scope(kind, certified=False)
        assert ok.evidence is Evidence.PROVEN and failed.evidence is Evidence.NOT_PROVED
        assert (failed.loop, failed.inertia, failed.bounds) == (ok.loop, ok.inertia, ok.bounds)
        assert ok.covers_robot and not failed.covers_robot
        assert ok.describe().startswith("proved:")
        assert failed.describe().startswith("checked, nothing proved") and kind.scope_phrase in failed.describe()
        assert to_dict(failed)["evidence"] == "not proved"
