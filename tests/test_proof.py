"""Proven plant bounds (lyapforce.plant.proof) against independent floating-point evaluations.

The independent reference is Pinocchio itself: the IK of :meth:`Robot.ik`, ``B`` and the
exact ``∂B/∂x`` of :meth:`Robot.dB_dx` and σ_min(J) by numpy's SVD, at random points of
the box — none of it shares code with the ball arithmetic under test. Proven bounds must
bracket every such value (λ_m ≤ eig B ≤ λ_M, φ-estimate ≤ Φ, σ_min(J) ≥ proven), and be
within the requested gap of the attained value.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from flint import arb, arb_mat

from lyapforce import spec as _spec
from lyapforce.errors import LyapforceError, SingularWorkspaceError, SpecError
from lyapforce.plant import intervals, proof
from lyapforce.plant.bounds import compute_bounds, phi_unit
from lyapforce.plant.intervals import ChainEvaluator, QMat, chain_from_pinocchio, hull, jet
from lyapforce.plant.robots import BRANCHES, SUGGESTED_WORKSPACES, PointRobot, panda, puma560, ur5
from lyapforce.spec import Workspace

#: Relative slack for comparing floating-point samples with proven bounds (the samples carry
#: rounding errors of order 1e-13; the proofs are exact).
SAMPLE_RTOL = 1e-9


@pytest.fixture(scope="module")
def arms():
    return {"ur5": ur5(), "panda": panda(), "puma560": puma560()}


#: Named IK branches (whatever lyapforce.plant.robots calls them), not the catch-alls.
NAMED_BRANCHES = tuple(b for b in BRANCHES if b not in ("any", "worst"))
#: The UR5's own branches: shoulder × elbow where lyapforce names them so (issue 11).
UR5_BRANCHES = tuple(getattr(_spec, "ARM_BRANCHES", NAMED_BRANCHES))


def _reachable(robot, x) -> list[str]:  # noqa: ANN001
    """The named branches on which the robot's own IK reaches ``x``."""
    out = []
    for b in NAMED_BRANCHES:
        try:
            robot.ik(np.asarray(x, dtype=float), branch=b)
        except LyapforceError:
            continue
        out.append(b)
    return out


def _box(centre, half: float, branch: str = NAMED_BRANCHES[0], e_max: float = 0.05) -> Workspace:
    c = np.asarray(centre, dtype=float)
    return Workspace(tuple(c - half), tuple(c + half), e_max, branch)


def _centre(name: str, robot) -> np.ndarray:  # noqa: ANN001
    if name == "ur5":
        return np.array([0.4, 0.0, 0.15])
    if name == "puma560":
        return np.mean(np.array(SUGGESTED_WORKSPACES["puma560"]), axis=0)
    return robot.fk(robot.reference_q)


def _dense_sample(robot, ws: Workspace, n: int, seed: int = 1) -> dict[str, np.ndarray]:  # noqa: ANN001
    """λ_min, λ_max, φ·e_max, σ_min(J) at n random points, by Pinocchio and numpy only."""
    rng = np.random.default_rng(seed)
    lo, hi = np.array(ws.lower), np.array(ws.upper)
    pts = lo + (hi - lo) * rng.random((n, 3))
    out = {"lam_min": [], "lam_max": [], "phi": [], "sigma": []}
    q = None
    for x in pts:
        q = robot.ik(x, branch=ws.branch, q_guess=q)
        B = robot.operational(q).B
        w = np.linalg.eigvalsh(B)
        out["lam_min"].append(w[0])
        out["lam_max"].append(w[-1])
        out["phi"].append(phi_unit(robot.dB_dx(q))[0][0] * ws.e_max)
        out["sigma"].append(np.linalg.svd(robot.jacobian(q), compute_uv=False)[-1])
    return {k: np.array(v) for k, v in out.items()}


def _assert_encloses(p: proof.ProvenBounds, lam_min, lam_max, phi, sigma) -> None:  # noqa: ANN001
    assert p.lambda_min <= np.min(lam_min) * (1 + SAMPLE_RTOL)
    assert p.lambda_max >= np.max(lam_max) * (1 - SAMPLE_RTOL)
    assert p.phi >= np.max(phi) * (1 - SAMPLE_RTOL)
    assert p.sigma_min_J <= np.min(sigma) * (1 + SAMPLE_RTOL)
    assert p.sigma_min_J > 0.0  # the box is proved free of singularities


# --------------------------------------------------------------------------- building blocks
@pytest.mark.parametrize("name", ["ur5", "panda", "puma560"])
def test_interval_model_matches_pinocchio(arms, name):
    """The ball-arithmetic model, at exact points, reproduces Pinocchio's J, ∂J, B_Q, ∂B_Q."""
    robot = arms[name]
    ev = ChainEvaluator(chain_from_pinocchio(robot.model, robot.frame_id))
    rng = np.random.default_rng(3)

    def f(A):  # noqa: ANN001, ANN202
        return np.array([[float(A[i, j].mid()) for j in range(3)] for i in range(3)])

    for _ in range(3):
        q = robot.reference_q + rng.uniform(-0.3, 0.3, 3)
        k = ev.evaluate([arb(float(v)) for v in q])
        dJ, dM = robot.joint_derivatives(q)
        scale = max(1.0, np.abs(robot.mass_matrix(q)).max())
        assert np.allclose([float(v.mid()) for v in k.p], robot.fk(q), atol=1e-13)
        assert np.allclose(f(k.J), robot.jacobian(q), atol=1e-13)
        assert np.allclose(f(k.M), robot.mass_matrix(q), atol=1e-12 * scale)
        for m in range(3):
            assert np.allclose(f(k.dJ[m]), dJ[m], atol=1e-12)
            assert np.allclose(f(k.dM[m]), dM[m], atol=1e-12 * scale)


def test_jets_give_second_derivatives(arms):
    """Jets of ∂J/∂q_k and ∂B_Q/∂q_k match central differences of Pinocchio's first derivatives."""
    robot = arms["ur5"]
    ev = ChainEvaluator(chain_from_pinocchio(robot.model, robot.frame_id))
    q = np.array([-0.4, -1.2, 1.9])
    k = ev.evaluate(jet([arb(float(v)) for v in q]))
    h = 1e-6
    for n in range(3):
        e = np.zeros(3)
        e[n] = h
        dJp, dMp = robot.joint_derivatives(q + e)
        dJm, dMm = robot.joint_derivatives(q - e)
        for m in range(3):
            fdJ = (dJp[m] - dJm[m]) / (2 * h)
            fdM = (dMp[m] - dMm[m]) / (2 * h)
            got_J = np.array([[float(k.dJ[m].d[n][i, j].mid()) for j in range(3)] for i in range(3)])
            got_M = np.array([[float(k.dM[m].d[n][i, j].mid()) for j in range(3)] for i in range(3)])
            assert np.allclose(got_J, fdJ, atol=1e-7)  # central differences: O(h²) + rounding/h
            assert np.allclose(got_M, fdM, atol=1e-6)


def test_interval_model_encloses_points_of_a_box(arms):
    """Over a joint box, every enclosure contains Pinocchio's values at points inside it."""
    robot = arms["ur5"]
    ev = ChainEvaluator(chain_from_pinocchio(robot.model, robot.frame_id))
    q0 = np.array([-0.4, -1.2, 1.9])
    Q = [arb(float(v), 0.02) for v in q0]
    k = ev.evaluate(Q)
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = q0 + rng.uniform(-0.02, 0.02, 3)
        dJ, dM = robot.joint_derivatives(q)
        for A, ref in [(k.J, robot.jacobian(q)), (k.M, robot.mass_matrix(q))] + [
            (k.dJ[m], dJ[m]) for m in range(3)
        ] + [(k.dM[m], dM[m]) for m in range(3)]:
            for i in range(3):
                for j in range(3):
                    assert A[i, j].contains(arb(float(ref[i, j])))


#: Relative tolerance of the central differences (step 1e-6 rad) that check the float ∂B/∂x.
FD_RTOL = 1e-5
#: Relative tolerance of the central differences (step 1e-4 rad) that check the forms'
#: first and second Taylor coefficients.
FD2_RTOL = 1e-5


def _ball_rad(A) -> np.ndarray:  # noqa: ANN001
    return np.array([[float(A[i, j].rad()) for j in range(3)] for i in range(3)])


@pytest.mark.parametrize("name", ["ur5", "panda", "puma560"])
def test_taylor_forms_enclose_dB_dx_and_beat_the_interval_inverse(arms, name):
    """Over joint boxes, the second-order forms' ``B`` and ``D_i = ∂B/∂x_i`` contain Pinocchio's
    values at random points of the box (checked against central differences of B), and ``D``
    is tighter than the direct ball evaluation with the interval inverse of J."""
    robot = arms[name]
    centre = _centre(name, robot)
    branch = _reachable(robot, centre)[0]
    q_c = robot.ik(centre, branch=branch)
    plant = proof._ChainPlant(robot, branch, centre - 0.05, centre + 0.05)
    rng = np.random.default_rng(11)
    for h in (0.003, 0.01, 0.02):
        lo, hi = q_c - h, q_c + h
        enc = plant.enclose(lo, hi)
        assert isinstance(enc, proof._Enclosure)
        for _ in range(15):
            q = lo + (hi - lo) * rng.random(3)
            _J, Jinv, B, dB, _ = robot._point_data(q)
            # the reference itself: ∂B/∂x_i = Σ_k ∂B/∂q_k (J⁻¹)_ki by central differences
            eps = 1e-6
            dBq = [(robot.operational(q + eps * e).B - robot.operational(q - eps * e).B) / (2 * eps)
                   for e in np.eye(3)]
            fd = np.einsum("kab,ki->iab", np.array(dBq), Jinv)
            assert np.allclose(fd, dB, rtol=0, atol=FD_RTOL * np.abs(dB).max())
            for i in range(3):
                for a in range(3):
                    for b in range(3):
                        tol = SAMPLE_RTOL * abs(dB).max()
                        assert enc.D[i][a, b].overlaps(arb(float(dB[i, a, b]), tol))
                        if i == 0:
                            assert enc.B[a, b].overlaps(arb(float(B[a, b]), SAMPLE_RTOL * abs(B).max()))
        # the former enclosure: balls over the box, then the interval inverse of J
        k = plant.ev.evaluate([hull(float(lo[i]), float(hi[i])) for i in range(3)])
        try:
            _, _, D_old = proof._operational(k.J, k.M, k.dJ, k.dM)
        except ZeroDivisionError:
            continue  # the interval inverse fails outright: nothing to compare
        for i in range(3):
            new, old = _ball_rad(enc.D[i]), _ball_rad(D_old[i])
            assert new.max() <= old.max() and new.sum() <= old.sum()


def test_taylor_form_remainders_hold_at_points(arms):
    """Each second-order form's remainder contains ``F(q) − F(q_c) − Σ_k L_k dq_k −
    Σ_{k≤n} P_kn dq_k dq_n`` at points of the box (corners included) for F = J⁻¹, B and
    ∂B/∂x_i: the third-order part, which a value-only check would hide inside the range."""
    robot = arms["ur5"]
    q_c = np.array([-0.4, -1.2, 1.9])
    plant = proof._ChainPlant(robot, NAMED_BRANCHES[0], np.zeros(3), np.ones(3))
    h = 0.03
    Q = [hull(float(v - h), float(v + h)) for v in q_c]
    Qc = [arb(float(v)) for v in q_c]
    kin = plant.ev.evaluate(QMat.variables(Qc, Q))
    Jinv, B, D = proof._operational(kin.J, kin.M, kin.dJ, kin.dM)
    rng = np.random.default_rng(13)
    pts = [q_c + h * (2 * np.array(c) - 1) for c in np.ndindex(2, 2, 2)] + [
        q_c + h * (2 * rng.random(3) - 1) for _ in range(10)
    ]
    pairs = [(k, n) for k in range(3) for n in range(k, 3)]
    # the Taylor coefficients of ∂B/∂x_i are the derivatives at q_c (central differences of
    # Pinocchio's ∂B/∂x, step 1e-4 rad: error O(1e-8) + rounding/1e-8, relative FD2_RTOL)
    e, eye = 1e-4, np.eye(3)

    def dB(q):  # noqa: ANN001, ANN202
        return robot._point_data(q)[3]

    def mid(A):  # noqa: ANN001, ANN202
        return np.array([[float(A[a, b].mid()) for b in range(3)] for a in range(3)])

    for k in range(3):
        fd = (dB(q_c + e * eye[k]) - dB(q_c - e * eye[k])) / (2 * e)
        for i in range(3):
            assert np.allclose(mid(D[i].l[k]), fd[i], rtol=0, atol=FD2_RTOL * np.abs(fd[i]).max())
    for j, (k, n) in enumerate(pairs):
        fd = (dB(q_c + e * (eye[k] + eye[n])) - dB(q_c + e * (eye[k] - eye[n]))
              - dB(q_c - e * (eye[k] - eye[n])) + dB(q_c - e * (eye[k] + eye[n]))) / (4 * e * e)
        fd = fd / 2 if k == n else fd
        for i in range(3):
            assert np.allclose(mid(D[i].p[j]), fd[i], rtol=0, atol=FD2_RTOL * np.abs(fd[i]).max())
    for q in pts:
        _J, Jinv_f, B_f, dB_f, _ = robot._point_data(q)
        dq = q - q_c
        for F, ref in [(Jinv, Jinv_f), (B, B_f)] + [(D[i], dB_f[i]) for i in range(3)]:
            for a in range(3):
                for b in range(3):
                    taylor = (
                        float(F.c[a, b].mid())
                        + sum(float(F.l[k][a, b].mid()) * dq[k] for k in range(3))
                        + sum(float(F.p[j][a, b].mid()) * dq[k] * dq[n] for j, (k, n) in enumerate(pairs))
                    )
                    slack = SAMPLE_RTOL * max(1.0, abs(float(ref[a, b])))
                    assert F.r[a, b].overlaps(arb(float(ref[a, b]) - taylor, slack)), (a, b)


def test_eigenvalue_and_phi_bounds_enclose_members():
    """Weyl/Sylvester eigenvalue bounds and the Φ covering bound hold for matrices in the ball."""
    rng = np.random.default_rng(7)
    for _ in range(5):
        D = [rng.normal(size=(3, 3)) for _ in range(3)]
        D = [0.5 * (a + a.T) for a in D]
        rad = 1e-3
        Db = [arb_mat([[arb(float(a[i, j]), rad) for j in range(3)] for i in range(3)]) for a in D]
        lo, hi = intervals._eig_bounds(Db[0])
        for _ in range(20):
            P = D[0] + rng.uniform(-rad, rad, (3, 3))
            P = 0.5 * (P + P.T)
            w = np.linalg.eigvalsh(P)
            assert lo <= w[0] and w[-1] <= hi
        exact = phi_unit(np.array(D))[0][0]
        bound = intervals._phi_ub(Db, exact * 1.01)
        assert exact <= bound
        assert bound <= exact * 1.05 + 10 * rad  # the covering is tight, not just valid


# --------------------------------------------------------------------------- the point model
def test_point_model_reproduces_closed_forms_from_outside():
    robot = PointRobot()
    ws = Workspace()
    lam_min, lam_max, phi = robot.exact_bounds(ws)
    p = proof.proven_bounds(robot, ws, tol=0.01)
    assert p.kind == proof.PROVEN == "proven"
    assert p.lambda_min <= lam_min and p.lambda_max >= lam_max and p.phi >= phi
    assert (lam_min - p.lambda_min) / lam_min <= 0.01
    assert (p.lambda_max - lam_max) / lam_max <= 0.01
    assert (p.phi - phi) / phi <= 0.02  # tol is met against the attained value, a lower estimate
    assert 0.99 <= p.sigma_min_J <= 1.0  # J = I


def test_budget_exhausted_carries_best_proven_bounds():
    robot = PointRobot()
    ws = Workspace()
    lam_min, lam_max, phi = robot.exact_bounds(ws)
    with pytest.raises(proof.ProofBudgetError, match="Best proven so far") as info:
        proof.proven_bounds(robot, ws, tol=1e-6, max_boxes=3, run_sampled=False)
    part = info.value.partial
    assert part is not None and not part.within_tol
    assert part.lambda_min <= lam_min and part.lambda_max >= lam_max and part.phi >= phi


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"tol": 0.0}, "tol"), ({"tol": -0.1}, "tol"), ({"max_boxes": 0}, "max_boxes"),
     ({"time_limit": 0}, "time_limit")],
    ids=["tol-zero", "tol-negative", "no-boxes", "no-time"],
)
def test_bad_settings_are_refused(kwargs, field):
    with pytest.raises(SpecError, match=field):
        proof.proven_bounds(PointRobot(), Workspace(), **kwargs)


def test_error_ball_must_lie_inside_the_box():
    ws = Workspace()
    inside = proof.proven_bounds(PointRobot(), ws, x_inf=(0.4, 0.0, 0.15), tol=0.05)
    assert inside.error_ball_inside is True and inside.x_inf == (0.4, 0.0, 0.15)
    with pytest.raises(SpecError, match="x_inf.*leaves"):
        proof.proven_bounds(PointRobot(), ws, x_inf=(0.32, 0.0, 0.15))  # 0.02 m from a face
    assert proof.proven_bounds(PointRobot(), ws, tol=0.05).error_ball_inside is None


# --------------------------------------------------------------------------- real arms
@pytest.mark.parametrize(
    ("name", "which"),
    [("ur5", i) for i in range(len(UR5_BRANCHES))] + [("panda", 0), ("puma560", 0)],
    ids=[f"ur5-{b}" for b in UR5_BRANCHES] + ["panda", "puma560"],
)
def test_proven_bounds_enclose_sampled_and_dense_independent_sample(arms, name, which):
    """UR5 on every branch it reaches at the box; Panda and Puma 560 on their first one."""
    robot = arms[name]
    centre = _centre(name, robot)
    reachable = _reachable(robot, centre)
    assert reachable, f"{name} reaches {centre} on no branch"
    branch = UR5_BRANCHES[which] if name == "ur5" else reachable[0]
    assert branch in reachable, f"{name} does not reach the test box on {branch!r}"
    ws = _box(centre, 0.0015, branch)
    sampled = compute_bounds(robot, ws, samples=32, show_progress=False)
    p = proof.proven_bounds(robot, ws, tol=0.1, sampled=sampled, time_limit=60)
    assert p.within_tol and p.branch == branch
    # every sampled value ...
    _assert_encloses(p, sampled.lambda_min, sampled.lambda_max, sampled.phi, sampled.sigma_min_J)
    assert p.sampled_lambda_max == sampled.lambda_max and p.sampled_phi == sampled.phi
    # ... and a dense sample computed independently of the interval code
    dense = _dense_sample(robot, ws, 150)
    _assert_encloses(p, dense["lam_min"], dense["lam_max"], dense["phi"], dense["sigma"])
    assert p.gap_lambda_max <= 0.1 and p.gap_phi <= 0.1


def test_narrow_box_gives_nearly_equal_proven_and_sampled(arms):
    robot = arms["ur5"]
    ws = _box((0.42, 0.05, 0.2), 0.0002, _reachable(robot, (0.42, 0.05, 0.2))[0])
    p = proof.proven_bounds(robot, ws, tol=0.01, time_limit=60)
    for q in proof._QUANTITIES:
        assert getattr(p, f"gap_{q}") <= 0.01
    assert abs(p.lambda_max - p.sampled_lambda_max) <= 0.01 * p.sampled_lambda_max
    assert abs(p.phi - p.sampled_phi) <= 0.01 * p.sampled_phi
    assert abs(p.lambda_min - p.sampled_lambda_min) <= 0.01 * p.sampled_lambda_min


def test_box_touching_a_singularity_is_refused(arms):
    """UR5 shoulder singularity: the tool point on the cylinder r_xy = d (lateral offset).

    The box lies on the reachable side (r_xy ≥ d) and touches the cylinder along a segment.
    """
    robot = arms["ur5"]
    d = abs(robot.fk(np.array([0.0, -1.5, 1.0]))[1])  # q1 = 0: y is the constant offset
    branch = _reachable(robot, (0.0007, d + 0.002, 0.5))[0]
    ws = Workspace((-0.0013, d, 0.498), (0.0027, d + 0.004, 0.502), 0.05, branch)
    with pytest.raises(proof.ProofSingularError, match="could not be bounded away from 0") as info:
        proof.proven_bounds(robot, ws, tol=0.1, time_limit=60)
    err = info.value
    assert isinstance(err, SingularWorkspaceError) and isinstance(err, LyapforceError)
    assert err.sigma < 0.02 and math.hypot(err.x[0], err.x[1]) >= d - 1e-9
    assert np.all(np.array(err.x) >= np.array(ws.lower) - 1e-3)
    assert np.all(np.array(err.x) <= np.array(ws.upper) + 1e-3)


def test_unreachable_box_is_refused(arms):
    b = NAMED_BRANCHES[0]
    with pytest.raises(proof.ProofCoverageError, match=f"cannot be covered on the '{b}' branch"):
        proof.proven_bounds(arms["ur5"], _box((1.5, 0.0, 0.2), 0.01, b), tol=0.1, run_sampled=False)


def test_result_converts_to_plant_bounds():
    p = proof.proven_bounds(PointRobot(), Workspace(), tol=0.05)
    pb = p.to_plant_bounds()
    assert (pb.lambda_min, pb.lambda_max, pb.phi) == (p.lambda_min, p.lambda_max, p.phi)
    assert pb.source.startswith("proven")
    assert "proven bounds" in p.summary() and "gap" in p.summary()


@pytest.mark.slow
def test_larger_ur5_box_on_every_branch(arms):
    for branch in _reachable(arms["ur5"], (0.4, 0.0, 0.15)):
        ws = _box((0.4, 0.0, 0.15), 0.005, branch)
        p = proof.proven_bounds(arms["ur5"], ws, tol=0.05, time_limit=120)
        dense = _dense_sample(arms["ur5"], ws, 400, seed=2)
        _assert_encloses(p, dense["lam_min"], dense["lam_max"], dense["phi"], dense["sigma"])


def test_worst_branch_dominates_every_branch(arms):
    """``branch="worst"``: one proof per branch reached at the centre, the worst case on top."""
    robot = arms["ur5"]
    ws = _box((0.4, 0.0, 0.15), 0.001)
    p = proof.proven_bounds(robot, ws, branch=proof.WORST, tol=0.1, time_limit=120)
    assert p.branch == proof.WORST and len(p.branches) == len(_reachable(robot, (0.4, 0.0, 0.15)))
    assert len(p.branches) >= 2
    assert p.lambda_min == min(b.lambda_min for b in p.branches)
    assert p.lambda_max == max(b.lambda_max for b in p.branches)
    assert p.phi == max(b.phi for b in p.branches)
    assert p.sigma_min_J == min(b.sigma_min_J for b in p.branches)
    for b in p.branches:
        dense = _dense_sample(robot, dataclasses.replace(ws, branch=b.branch), 40)
        _assert_encloses(p, dense["lam_min"], dense["lam_max"], dense["phi"], dense["sigma"])
        # each branch carries what it attained itself, which its own proof must bracket (the
        # worst case's attained values, copied in, once showed a proven λ_m above "attained")
        assert b.lambda_min <= b.attained_lambda_min and b.lambda_max >= b.attained_lambda_max
        assert b.phi >= b.attained_phi and b.sigma_min_J <= b.attained_sigma_min_J
        assert b.gap_lambda_min == pytest.approx((b.attained_lambda_min - b.lambda_min) / b.attained_lambda_min)
        assert b.gap_lambda_max == pytest.approx((b.lambda_max - b.attained_lambda_max) / b.attained_lambda_max)
        assert set(b.extreme_branches.values()) == {b.branch}
        # the corners of the box setting each extreme hold a configuration of this branch
        for lo_q, hi_q in b.worst_boxes.values():
            assert robot.branch_of(0.5 * (np.asarray(lo_q) + np.asarray(hi_q))) == b.branch
    assert p.attained_lambda_min == min(b.attained_lambda_min for b in p.branches)
    assert p.attained_lambda_max == max(b.attained_lambda_max for b in p.branches)
    by = {b.branch: b for b in p.branches}
    for key in ("lambda_min", "lambda_max", "phi", "sigma_min_J"):
        assert getattr(by[p.extreme_branches[key]], key) == getattr(p, key)
        assert p.worst_boxes[key] == by[p.extreme_branches[key]].worst_boxes[key]
    note = p.notes[0]
    assert "λ_m from" in note and "σ_min(J) from" in note and "lambda_min" not in note
    # the note says how the branches were chosen (issue 25), not that they are all
    assert "the branches the inverse kinematics finds at the box centre" in note
    assert "no proof says that these are all the branches reaching it" in note
    assert "every branch that reaches the whole box" not in note
    doc = p.document()
    assert [e["name"] for e in doc["branches"]] == [b.branch for b in p.branches]
    assert [e["attained_lambda_min"] for e in doc["branches"]] == [b.attained_lambda_min for b in p.branches]


def test_worst_case_budget_out_claims_no_bounds(arms):
    # The worst case over branches needs every branch: when the budget runs out on one, no
    # partial result may stand for "worst" (one branch's bounds would understate it: a bench
    # run saw a "proven" λ_M below the sampled worst case that way).
    # One after the other, the search stops at the first branch out of budget: no partial.
    # Side by side, every branch runs to its end; a partial is then the worst case over all
    # of them (each branch's best proven bounds), which must bound the sampled worst case.
    robot = arms["ur5"]
    ws = _box((0.42, 0.05, 0.2), 0.002, "worst")
    with pytest.raises(proof.ProofBudgetError) as err:
        proof.proven_bounds(robot, ws, tol=1e-6, max_boxes=4, time_limit=60, workers=1)
    assert err.value.partial is None
    assert "is not proved" in str(err.value)
    with pytest.raises(proof.ProofBudgetError) as err:
        proof.proven_bounds(robot, ws, tol=1e-6, max_boxes=4, time_limit=60, workers=2)
    assert "is not proved" in str(err.value)
    part = err.value.partial
    if part is not None:
        assert part.branch == proof.WORST and not part.within_tol
        assert sorted(b.branch for b in part.branches) == sorted(_reachable(robot, (0.42, 0.05, 0.2)))
        assert part.lambda_max == max(b.lambda_max for b in part.branches)
        assert part.phi == max(b.phi for b in part.branches)
        assert part.lambda_min == min(b.lambda_min for b in part.branches)
        worst = compute_bounds(robot, ws, samples=32, show_progress=False)
        _assert_encloses(part, worst.lambda_min, worst.lambda_max, worst.phi, worst.sigma_min_J)


# --------------------------------------------------------------------------- reachability
def test_box_partly_beyond_reach_is_refused_naming_the_failed_hypothesis(arms):
    """A box whose centre is reachable but whose far side (x > 0.8505 m) is beyond the UR5's
    reach: reachability is proved, not sampled, so the proof must refuse the box and say
    which hypothesis failed (a face of the joint box maps into the box)."""
    robot = arms["ur5"]
    branch = _reachable(robot, (0.849, 0.0, 0.1))[0]
    with pytest.raises(LyapforceError):  # the far side is out of reach indeed
        robot.ik(np.array([0.852, 0.0, 0.1]), branch=branch)
    ws = Workspace((0.846, -0.002, 0.098), (0.852, 0.002, 0.102), 0.001, branch)
    with pytest.raises(proof.ProofCoverageError, match="faces all map outside the box") as info:
        proof.proven_bounds(robot, ws, tol=0.1, time_limit=30, run_sampled=False)
    assert "reachability of every point on the branch can be proved" in str(info.value)
    assert "maps to x = " in str(info.value)  # the face point found inside the box


def test_reachability_seed_is_proved_inside_the_box(arms):
    """Hypothesis (iii): fk of the seed lies in the interior of W, in ball arithmetic."""
    robot = arms["ur5"]
    c = np.array([0.4, 0.0, 0.15])
    branch = _reachable(robot, c)[0]
    lo, hi = c - 0.01, c + 0.01
    plant = proof._ChainPlant(robot, branch, lo, hi)
    assert plant.seed_inside(robot.ik(c, branch=branch))
    assert not plant.seed_inside(robot.ik(c + np.array([0.0, 0.0, 0.0101]), branch=branch))
    q_lo, q_hi = plant.root_boxes(deadline=math.inf)[0]
    assert plant.seed is not None and np.all(plant.seed >= q_lo) and np.all(plant.seed <= q_hi)


def test_worst_case_branches_side_by_side_match_one_after_the_other(arms):
    """``workers``: the branch proofs run in forked processes give the very same bounds."""
    robot = arms["ur5"]
    ws = _box((0.4, 0.0, 0.15), 0.0005)
    seq = proof.proven_bounds(robot, ws, branch=proof.WORST, tol=0.1, workers=1, run_sampled=False)
    par = proof.proven_bounds(robot, ws, branch=proof.WORST, tol=0.1, workers=2, run_sampled=False)
    assert [b.branch for b in par.branches] == [b.branch for b in seq.branches]
    for q in proof._QUANTITIES:
        assert getattr(par, q) == getattr(seq, q)
    assert par.boxes == seq.boxes
    with pytest.raises(SpecError, match="workers"):
        proof.proven_bounds(robot, ws, branch=proof.WORST, workers=0, run_sampled=False)


def test_values_attained_elsewhere_only_stop_the_search_sooner(arms):
    """``attained`` (the worst case's extremes, given to each branch of ``branch="worst"``) is
    a stopping rule only: a branch told of larger extremes than its own finishes in no more
    boxes, and its bounds still enclose its own sampled values (rigour does not rest on it)."""
    robot = arms["ur5"]
    x = (0.42, 0.05, 0.2)
    ws = _box(x, 0.01, _reachable(robot, x)[0])
    own = proof.proven_bounds(robot, ws, tol=0.01, time_limit=60)
    phi_own = own.sampled_phi / ws.e_max
    floor = (0.5 * own.sampled_lambda_min, 1.5 * own.sampled_lambda_max, 1.5 * phi_own,
             0.5 * own.sampled_sigma_min_J)
    told = proof.proven_bounds(robot, ws, tol=0.01, time_limit=60, attained=floor)
    assert told.boxes <= own.boxes
    assert told.lambda_min <= own.sampled_lambda_min and told.lambda_max >= own.sampled_lambda_max
    assert told.phi >= own.sampled_phi and 0 < told.sigma_min_J <= own.sampled_sigma_min_J
    # within 1 % of the values it was told of (λ_M: 1.5 × its own)
    assert told.lambda_max <= 1.01 * floor[1] and told.phi <= 1.01 * floor[2] * ws.e_max
    for bad in ((1.0, 2.0, 3.0), (1.0, float("nan"), 1.0, 1.0), (1.0, 2.0, -1.0, 1.0)):
        with pytest.raises(SpecError, match="attained"):
            proof.proven_bounds(robot, ws, attained=bad)


def test_the_gap_target_is_for_the_plant_bounds_and_sigma_need_only_be_positive(arms):
    """``tol`` applies to λ_m, λ_M, Φ; σ_min(J) is proved positive and reported with its gap."""
    robot = arms["ur5"]
    x = (0.42, 0.05, 0.2)
    ws = _box(x, 0.02, _reachable(robot, x)[0])
    p = proof.proven_bounds(robot, ws, tol=0.05, time_limit=60)
    assert p.within_tol == (max(p.gap_lambda_min, p.gap_lambda_max, p.gap_phi) <= p.tol)
    assert p.within_tol and p.sigma_min_J > 0 and p.gap_sigma_min_J >= 0


def test_batched_phi_ascent_matches_the_scalar_one_and_is_attained():
    """The batch's φ ascent (a guide) equals the scalar ascent to rounding (rel 1e-12) at 300
    random symmetric tensors, and each value is attained: ‖Σ e_i D_i‖₂ at the returned unit e
    is at least the value (to 1e-12 relative), so it never exceeds φ = max over unit e."""
    rng = np.random.default_rng(7)
    D = rng.normal(size=(300, 3, 3, 3))
    D = D + D.transpose(0, 1, 3, 2)
    e0 = rng.normal(size=(300, 3))
    e0 /= np.linalg.norm(e0, axis=1)[:, None]
    best, best_e = proof._phi_ascent_many(D, e0)
    for i in range(300):
        v, e = proof._phi_ascent(D[i], e0[i])
        assert best[i] == pytest.approx(v, rel=1e-12)
        assert np.linalg.norm(best_e[i]) == pytest.approx(1.0, rel=1e-12)
        assert np.linalg.norm(np.tensordot(best_e[i], D[i], 1), 2) >= best[i] * (1 - 1e-12)
