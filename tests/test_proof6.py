"""Proven 6-DOF bounds (issue 21): the ball enclosures of :mod:`lyapforce.plant.proof6` and the search.

Containment is checked exactly (``arb.contains`` of the float value, no tolerance): the float
values of :class:`lyapforce.plant.operational.Arm6` differ from the exact ones by rounding
(and, for ∂B/∂x, by its central difference in φ, below 1e-10 relative), far below the
overestimation of any enclosure over a box.
"""

from __future__ import annotations

import numpy as np
import pytest
from flint import arb

from lyapforce.plant import proof6
from lyapforce.plant.operational import left_jacobian_inv, rotation_vector, ur5_arm6
from lyapforce.spec import OperationalCoordinates

R0 = (np.pi, 0.0, 0.0)  # tool pointing down, as examples/ur5_6dof.toml


@pytest.fixture(scope="module")
def arm():
    return ur5_arm6().with_coordinates(OperationalCoordinates(reference_orientation=R0, length_scale=0.1))


def _inside(ball, value: float) -> bool:
    return bool(ball.contains(arb(float(value))))


def _mat_inside(A, V: np.ndarray) -> bool:
    n, m = V.shape
    return all(_inside(A[i, j], V[i, j]) for i in range(n) for j in range(m))


def _rad(A) -> float:  # noqa: ANN001
    return max(float(A[i, j].rad()) for i in range(A.nrows()) for j in range(A.ncols()))


def _near(ball, value: float, atol: float = 1e-13) -> bool:
    """At a point (a thin ball) the float closed form itself carries rounding errors of ~1e-16:
    compared with a stated tolerance, 1e-13 absolute, instead of exact containment."""
    return abs(float(ball.mid()) - float(value)) <= float(ball.rad()) + atol


def test_series_of_the_left_jacobian_inverse_and_the_log_match_the_closed_forms():
    rng = np.random.default_rng(3)
    for _ in range(20):
        phi = rng.normal(size=3)
        phi *= rng.uniform(0.0, 1.4) / np.linalg.norm(phi)
        E = proof6.left_jacobian_inv_enclosure([arb(float(v)) for v in phi])
        Jli = left_jacobian_inv(phi)
        assert all(_near(E[i, j], Jli[i, j]) for i in range(3) for j in range(3))
        assert _rad(E) < 1e-12
        from lyapforce.plant.operational import _pin

        R = np.array(_pin().exp3(phi))
        from flint import arb_mat

        out = proof6.rotation_log(arb_mat(R.tolist()))
        assert out is not None
        got, _cos = out
        assert all(_near(got[i], rotation_vector(R)[i]) for i in range(3))


def test_log_refuses_a_rotation_whose_angle_is_not_proved_below_the_limit():
    from flint import arb_mat

    from lyapforce.plant.operational import _pin

    R = np.array(_pin().exp3(np.array([0.0, 1.6, 0.0])))  # θ = 1.6 rad: cos θ < 0
    assert proof6.rotation_log(arb_mat(R.tolist())) is None


@pytest.mark.parametrize("half", [0.004, 0.01], ids=["half-4mrad", "half-10mrad"])
def test_enclosures_hold_the_arm6_values_at_random_points_of_random_boxes(arm, half):
    rng = np.random.default_rng(7)
    pe = proof6.PoseEvaluator(arm)
    sols = arm.ik_solutions(np.array([0.4, 0.0, 0.15, 0.0, 0.0, 0.0]))
    checked = 0
    for b in range(5):
        q0 = sols[list(sols)[b % len(sols)]] + rng.uniform(-0.02, 0.02, 6)
        w = half * rng.uniform(0.5, 1.0, 6)
        lo, hi = q0 - w, q0 + w
        e = pe.enclose(lo, hi)
        assert e is not None
        for _ in range(10):
            q = lo + (hi - lo) * rng.random(6)
            st = arm.operational(q)
            dB = arm.dB_dx(q)
            phi = st.x[3:] / arm.L
            assert all(_inside(e.x[i], st.x[i]) for i in range(6))
            assert all(_inside(e.phi[i], phi[i]) for i in range(3))
            assert _mat_inside(e.T_inv, np.linalg.inv(st.T))
            assert _mat_inside(e.Jx, st.Jx)
            assert _mat_inside(e.B, st.B)
            for i in range(6):
                assert _mat_inside(e.D[i], dB[i])
            checked += 1
    assert checked >= 50


def test_enclosures_shrink_with_the_box(arm):
    pe = proof6.PoseEvaluator(arm)
    q0 = arm.ik(np.array([0.4, 0.0, 0.15, 0.0, 0.0, 0.0]), branch="left_up_noflip")
    widths = []
    for half in (0.008, 0.004, 0.002, 0.001):
        e = pe.enclose(q0 - half, q0 + half)
        assert e is not None
        widths.append((_rad(e.Jx), _rad(e.B), max(_rad(d) for d in e.D), max(float(v.rad()) for v in e.x)))
    W = np.array(widths)
    assert np.all(np.diff(W, axis=0) < 0), W
    # first order in the box size for x and J_x: halving the box at least about halves them
    assert np.all(W[-1, [0, 3]] < 0.6 * W[-2, [0, 3]]), W


def test_a_box_across_a_singularity_gives_no_enclosure(arm):
    pe = proof6.PoseEvaluator(arm)
    q0 = arm.ik(np.array([0.4, 0.0, 0.15, 0.0, 0.0, 0.0]), branch="left_up_noflip").copy()
    q0[4] = 0.0  # wrist singularity of the UR5: joint 5 at 0 (axes 4 and 6 parallel)
    assert arm.sigma_min(q0) < 1e-9
    assert pe.enclose(q0 - 0.001, q0 + 0.001) is None


# --------------------------------------------------------------------------- the search and the CLI
import json  # noqa: E402

from typer.testing import CliRunner  # noqa: E402

from lyapforce.cli import app  # noqa: E402
from lyapforce.cli.bounds import EXIT_PROOF_INCOMPLETE  # noqa: E402
from lyapforce.plant.bounds import phi_unit  # noqa: E402

runner = CliRunner()
BRANCH = "left_up_noflip"
#: A 1 cm UR5 cube round p = (0.4, 0, 0.15) × ±5 mrad around the tool pointing down.
POSE = ["--robot", "ur5", "--dof", "6", "--workspace", "0.395:0.405,-0.005:0.005,0.145:0.155",
        "--reference-orientation", "3.141592653589793,0,0", "--orientation-box=-0.005:0.005,-0.005:0.005,-0.005:0.005",
        "--length-scale", "0.1", "--e-max", "0.005", "--branch", BRANCH]


def _bounds(*extra: str) -> tuple[int, str, str]:
    r = runner.invoke(app, ["bounds", *POSE, *extra])
    return r.exit_code, r.stdout, r.stderr


@pytest.fixture(scope="module")
def proved6() -> tuple[dict, dict]:
    code, out, err = _bounds("--json")
    assert code == 0, err
    sampled = json.loads(out)
    code, out, err = _bounds("--proof", "--time-limit", "20", "--json")
    # within 20 s the gap target is not met on this box: exit 3 with the valid bounds so far
    assert code in (0, EXIT_PROOF_INCOMPLETE), err
    return sampled, json.loads(out)


def test_proven_6dof_bounds_enclose_the_sampled_ones(proved6):
    s, p = proved6
    assert p["kind"] == "proven" and p["branch"] == BRANCH and p["search_coordinates"] == "joint"
    assert p["complete"] in (True, False) and ("error" in p) == (not p["complete"])
    if p["lambda_min"] is not None:  # a partial λ_m that is not > 0 is reported as null
        assert p["lambda_min"] <= s["lambda_min"]
    assert p["lambda_max"] >= s["lambda_max"]
    assert p["phi"] >= s["phi"]
    assert 0 < p["sigma_min_J"] <= s["sigma_min_J"]
    # the sampled 6-DOF keys, with the same meaning of ``coordinates``
    for key in ("lambda_min", "lambda_max", "phi", "sigma_min_J", "branches", "coordinates", "workspace", "notes"):
        assert key in p
    assert p["coordinates"] == s["coordinates"]
    assert p["face_pieces"] > 0 and p["boxes"] > 0
    assert any("twelve faces" in n for n in p["notes"])


def test_proven_6dof_bounds_hold_at_an_independent_dense_sample(arm, proved6):
    """Poses drawn uniformly in the box, solved by Newton from the branch's centre solution
    (independent of the search), evaluated with the float model."""
    _s, p = proved6
    rng = np.random.default_rng(11)
    lo = np.array([0.395, -0.005, 0.145, -0.0005, -0.0005, -0.0005])
    hi = np.array([0.405, 0.005, 0.155, 0.0005, 0.0005, 0.0005])
    q_c = arm.ik(0.5 * (lo + hi), branch=BRANCH)
    e_max = 0.005
    for _ in range(40):
        x = lo + (hi - lo) * rng.random(6)
        q = arm.ik(x, branch=BRANCH, q_guess=q_c)
        st = arm.operational(q)
        w = np.linalg.eigvalsh(st.B)
        if p["lambda_min"] is not None:
            assert p["lambda_min"] <= w[0]
        assert w[-1] <= p["lambda_max"]
        assert p["sigma_min_J"] <= st.sigma_min
        assert e_max * phi_unit(arm.dB_dx(q))[0][0] <= p["phi"]


@pytest.mark.parametrize(("extra", "flag"), [
    (["--orientation-box=-1.2:1.2,-1.2:1.2,-0.01:0.01"], "--orientation-box"),
    (["--time-limit", "0"], "--time-limit"),
    (["--tol", "1.5"], "--tol"),
    (["--max-boxes", "0"], "--max-boxes"),
    (["--x-inf", "0.4,0,0.15"], "--x-inf"),
], ids=["phi-beyond-proof-limit", "time-zero", "tol-above-one", "boxes-zero", "x-inf"])
def test_cli_proof6_bad_input_names_the_flag_and_exits_2(extra, flag):
    args = [a for a in POSE if not a.startswith("--orientation-box")] if extra[0].startswith("--orientation-box") else POSE
    r = runner.invoke(app, ["bounds", *args, "--proof", *extra])
    assert r.exit_code == 2, r.output
    assert f"{flag}:" in r.stderr, r.stderr
    assert "Traceback" not in r.output and "COS_THETA_MIN" not in r.stderr


def test_cli_proof6_a_singular_pose_box_is_refused_with_the_point(arm):
    """A pose box round a near-singular wrist of the UR5 (joint 5 at 1 mrad: axes 4 and 6 nearly
    parallel), R₀ its own orientation, on the branch of that configuration: exit 2 naming the
    pose and the configuration (the sampled estimate that guides the proof refuses it)."""
    from lyapforce.plant.operational import _pin

    q = arm.ik(np.array([0.4, 0.0, 0.15, 0.0, 0.0, 0.0]), branch=BRANCH).copy()
    q[4] = 0.001
    p, R = arm.pose(q)
    r0 = np.array(_pin().log3(R))
    ws = ",".join(f"{v - 0.002}:{v + 0.002}" for v in p)
    r = runner.invoke(app, ["bounds", "--robot", "ur5", "--dof", "6", "--workspace", ws,
                            "--reference-orientation", ",".join(f"{v}" for v in r0),
                            "--orientation-box=-0.002:0.002,-0.002:0.002,-0.002:0.002", "--e-max", "0.001",
                            "--branch", arm.branch_of(q), "--proof", "--time-limit", "30"])
    assert r.exit_code == 2, r.output
    assert "singularity" in r.stderr and "p = (" in r.stderr and "q = (" in r.stderr, r.stderr


def test_cli_proof6_completes_on_a_tiny_box_within_ten_per_cent():
    """2 mm cube × ±0.5 mrad, the issue's tolerance of 10 %: the proof closes (exit 0,
    ``complete``), the gaps it targets (λ_m, λ_M, Φ) within it (the second-order forms of the
    batched engine and the covering of S⁵ for Φ), σ_min(J_x) proved positive (the search does
    not refine for σ: its gap is reported, 12 % here since the covering no longer waits for
    it), and its bounds bracket the sampled ones."""
    args = ["bounds", "--robot", "ur5", "--dof", "6", "--workspace", "0.399:0.401,-0.001:0.001,0.149:0.151",
            "--reference-orientation", "3.141592653589793,0,0",
            "--orientation-box=-0.0005:0.0005,-0.0005:0.0005,-0.0005:0.0005", "--length-scale", "0.1",
            "--e-max", "0.001", "--branch", BRANCH]
    r = runner.invoke(app, [*args, "--proof", "--tol", "0.1", "--time-limit", "60", "--json"])
    assert r.exit_code == 0, r.stderr
    p = json.loads(r.stdout)
    assert p["complete"] is True and p["lambda_min_bounded"] is True
    assert max(p["gap_lambda_min"], p["gap_lambda_max"], p["gap_phi"]) <= 0.1
    assert p["sampled_lambda_min"] >= p["lambda_min"] > 0
    assert p["sampled_lambda_max"] <= p["lambda_max"] <= 1.1 * p["sampled_lambda_max"]
    assert p["sampled_phi"] <= p["phi"] <= 1.1 * p["sampled_phi"]
    assert 0 < p["sigma_min_J"] <= p["sampled_sigma_min_J"]


def test_the_ball_engine_gives_valid_but_looser_6dof_bounds():
    """``engine="arb"`` (the first-order balls, no forms): the same box at a 90 % target closes
    too, its bounds bracket the sampled ones, and its Φ is looser than the batched engine's."""
    from lyapforce.plant.operational import ur5_arm6
    from lyapforce.plant.proof6 import proven_pose_bounds
    from lyapforce.spec import OperationalCoordinates, PoseBox, Workspace

    ws = Workspace(lower=(0.399, -0.001, 0.149), upper=(0.401, 0.001, 0.151), e_max=0.001, branch=BRANCH)
    box = PoseBox(ws, (-0.0005,) * 3, (0.0005,) * 3,
                  OperationalCoordinates(reference_orientation=(np.pi, 0.0, 0.0), length_scale=0.1))
    arm = ur5_arm6().with_coordinates(box.coordinates)
    ball = proven_pose_bounds(arm, box, tol=0.9, time_limit=60, engine="arb")
    forms = proven_pose_bounds(arm, box, tol=0.9, time_limit=60)
    for p in (ball, forms):
        assert p.within_tol
        assert 0 < p.lambda_min <= p.sampled_lambda_min and p.lambda_max >= p.sampled_lambda_max
        assert p.phi >= p.sampled_phi and 0 < p.sigma_min_J <= p.sampled_sigma_min_J
    assert ball.phi > forms.phi


def test_cli_proof6_text_says_the_error_ball_is_not_checked_and_why_nothing_is_proved():
    """The text output says the 6-DOF error-ball check is not offered (not that x∞ was not
    given: it cannot be), and a budget that ends before every box has an enclosure says that no
    bound is proved yet, with the count of boxes still open (exit 3)."""
    tiny = ["bounds", "--robot", "ur5", "--dof", "6", "--workspace", "0.399:0.401,-0.001:0.001,0.149:0.151",
            "--reference-orientation", "3.141592653589793,0,0",
            "--orientation-box=-0.0005:0.0005,-0.0005:0.0005,-0.0005:0.0005", "--length-scale", "0.1",
            "--e-max", "0.001", "--branch", BRANCH, "--proof", "--tol", "0.9", "--time-limit", "60"]
    r = runner.invoke(app, tiny)
    assert r.exit_code == 0, r.stderr
    assert "not offered for 6-DOF bounds" in r.stdout and "no equilibrium x∞ given" not in r.stdout
    wide = ["bounds", "--robot", "ur5", "--dof", "6", "--workspace", "0.39:0.41,-0.01:0.01,0.14:0.16",
            "--reference-orientation", "3.141592653589793,0,0",
            "--orientation-box=-0.01:0.01,-0.01:0.01,-0.01:0.01", "--length-scale", "0.1",
            "--branch", BRANCH, "--proof", "--tol", "0.9", "--max-boxes", "3"]
    r = runner.invoke(app, wide)
    assert r.exit_code == EXIT_PROOF_INCOMPLETE, r.output
    assert "no bound is proved yet" in r.stderr and "still have no enclosure" in r.stderr, r.stderr


def test_sylvester_test_and_eigenvalue_bounds_hold_beyond_three_by_three():
    """Two negative eigenvalues past the third row: the first two leading minors and the full
    determinant are positive (the three the 3×3 test checked), the matrix is not definite."""
    from flint import arb_mat

    from lyapforce.plant.intervals import _eig_bounds, _eig_bounds_mv, _pd

    A = [[arb(float(v)) for v in row] for row in np.diag([1.0, 1.0, -1.0, -1.0, 1.0, 1.0])]
    assert not _pd(A)
    rng = np.random.default_rng(5)
    for _ in range(10):
        G = rng.normal(size=(6, 6))
        S = G @ G.T - 3.0 * np.eye(6)
        w = np.linalg.eigvalsh(S)
        B = arb_mat(S.tolist())
        lo, hi = _eig_bounds(B)
        assert lo <= w[0] and w[-1] <= hi
        lo2, hi2 = _eig_bounds_mv(B, B, [], [])
        assert lo2 <= w[0] and w[-1] <= hi2
        assert _pd([[arb(float(v)) for v in row] for row in (S - (w[0] - 1e-6) * np.eye(6))])


def test_cli_proof6_json_says_no_bound_is_proved_yet_when_the_budget_ends_first():
    """New-user trial: with --json a budget that ran out before any bound printed nothing on
    stdout. The document now says so (``complete`` and ``bounds_proved`` false, the reason), it is
    valid against the shipped schema, and the exit code stays 3."""
    import jsonschema

    from lyapforce.export.command_schemas import schema_path

    wide = ["bounds", "--robot", "ur5", "--dof", "6", "--workspace", "0.39:0.41,-0.01:0.01,0.14:0.16",
            "--reference-orientation", "3.141592653589793,0,0",
            "--orientation-box=-0.01:0.01,-0.01:0.01,-0.01:0.01", "--length-scale", "0.1",
            "--branch", BRANCH, "--proof", "--tol", "0.9", "--max-boxes", "3", "--json"]
    r = runner.invoke(app, wide)
    assert r.exit_code == EXIT_PROOF_INCOMPLETE, r.output
    doc = json.loads(r.stdout)
    assert doc["complete"] is False and doc["bounds_proved"] is False
    assert "no bound is proved yet" in doc["error"] and "--max-boxes" in doc["error"]
    assert "lambda_max" not in doc
    schema = json.loads(schema_path("bounds").read_text())
    jsonschema.validate(doc, schema, cls=jsonschema.Draft202012Validator)
    with pytest.raises(jsonschema.ValidationError):  # the shape is closed: no bounds slip in
        jsonschema.validate({**doc, "lambda_max": 1.0}, schema, cls=jsonschema.Draft202012Validator)


@pytest.mark.slow
def test_a_face_that_cannot_be_enclosed_is_not_said_to_map_inside_the_box() -> None:
    """New-user trial: on the 6-DOF example's pose box the joint box's faces reach the elbow's
    straight configuration (q_3 = π, J_x singular), where the first-order balls fail; the
    refusal said the face point "maps to x = …, inside the box" for a point outside it. With
    the ball engine (``engine="arb"``; the second-order forms of the default engine prove those
    faces) the refusal names a point, and says inside only for a point inside the box."""
    import re

    from lyapforce.errors import ProofCoverageError
    from lyapforce.plant.operational import ur5_arm6
    from lyapforce.plant.proof6 import proven_pose_bounds
    from lyapforce.spec import OperationalCoordinates, PoseBox, Workspace

    ws = Workspace(lower=(0.35, -0.05, 0.12), upper=(0.45, 0.05, 0.18), e_max=0.01, branch="left_up_noflip")
    box = PoseBox(ws, (-0.15,) * 3, (0.15,) * 3,
                  OperationalCoordinates(reference_orientation=(np.pi, 0.0, 0.0), length_scale=0.1))
    arm = ur5_arm6().with_coordinates(box.coordinates)
    with pytest.raises(ProofCoverageError) as ei:
        proven_pose_bounds(arm, box, tol=0.5, time_limit=120, engine="arb")
    text = str(ei.value)
    m = re.search(r"maps to x = \(([^)]*)\) m", text)
    assert m, text
    x = np.array([float(v) for v in m.group(1).split(",")])
    lo = np.array([0.35, -0.05, 0.12, -0.015, -0.015, -0.015])  # L = 0.1 m: L·φ in ±0.015 m
    hi = np.array([0.45, 0.05, 0.18, 0.015, 0.015, 0.015])
    inside = bool(np.all(x >= lo) and np.all(x <= hi))
    assert ("inside the box" in text.split("maps to x")[1][:120]) == inside
    if not inside:
        assert "could not be enclosed" in text


def test_batched_contraction_keeps_every_configuration_that_maps_into_the_pose_box(arm):
    """:meth:`_Arm6Plant.contract_many` (Gauss-Seidel on the second-order x forms): for joint
    boxes round IK solutions of random poses of the box, every sampled configuration of a box
    whose x lies in the pose box stays in the contracted box (1e-12 rad slack for the float
    model), and the contraction cuts at least as much as the ball one on most boxes."""
    from lyapforce.plant.proof6 import _Arm6Plant
    from lyapforce.spec import OperationalCoordinates, PoseBox, Workspace

    ws = Workspace(lower=(0.39, -0.01, 0.14), upper=(0.41, 0.01, 0.16), e_max=0.01, branch=BRANCH)
    box = PoseBox(ws, (-0.02,) * 3, (0.02,) * 3,
                  OperationalCoordinates(reference_orientation=(np.pi, 0.0, 0.0), length_scale=0.1))
    arm6 = arm.with_coordinates(box.coordinates)
    plant = _Arm6Plant(arm6, BRANCH, box)
    rng = np.random.default_rng(21)
    lo_x, hi_x = plant.w_lo, plant.w_hi
    q_c = arm6.ik(0.5 * (lo_x + hi_x), branch=BRANCH)
    boxes = []
    for _ in range(24):
        x = lo_x + (hi_x - lo_x) * rng.uniform(-0.2, 1.2, 6)  # some poses outside the box too
        q = arm6.ik(x, branch=BRANCH, q_guess=q_c)
        w = rng.uniform(0.002, 0.03, 6)
        boxes.append((q - w, q + w))
    new = plant.contract_many(boxes)
    old = [plant.contract(a, b) for a, b in boxes]
    inside_points = 0
    tighter = 0
    for (a, b), nw, od in zip(boxes, new, old, strict=True):
        if nw is not None and od is not None:
            tighter += bool(np.prod(nw[1] - nw[0]) <= np.prod(od[1] - od[0]) * (1 + 1e-9))
        for _ in range(200):
            q = a + (b - a) * rng.random(6)
            x = arm6.coords(q)
            if np.all(x >= lo_x) and np.all(x <= hi_x):
                inside_points += 1
                assert nw is not None
                assert np.all(q >= nw[0] - 1e-12) and np.all(q <= nw[1] + 1e-12)
    assert inside_points > 100
    assert tighter >= len([1 for nw, od in zip(new, old, strict=True) if nw is not None and od is not None]) // 2


def test_pencil_test_sharpens_the_6dof_eigenvalue_bounds_and_keeps_every_sampled_value(arm):
    """The batch's eigenvalue, σ_min(J_x) and φ bounds hold at sampled configurations, and the batched pencil test on 6×6 forms (``B_Q − μ J_xᵀJ_x ≻ 0`` iff ``λ_min(B) > μ``): from the
    trivial bounds (0, 10⁶ kg) it raises λ_min and lowers λ_max on every box of the batch, and the
    eigenvalues of B at 50 random configurations of each box stay within the sharpened bounds
    (the float model's eigenvalues, 1e-9 relative slack for their rounding)."""
    from lyapforce.plant.intervals import _phi_frobenius
    from lyapforce.plant.proof import _GroupPencil
    from lyapforce.plant.proof6 import _Arm6Plant
    from lyapforce.spec import PoseBox, Workspace

    ws = Workspace(lower=(0.39, -0.01, 0.14), upper=(0.41, 0.01, 0.16), e_max=0.01, branch=BRANCH)
    box = PoseBox(ws, (-0.02,) * 3, (0.02,) * 3, arm.coordinates)
    plant = _Arm6Plant(arm, BRANCH, box)
    q_c = arm.ik(0.5 * (plant.w_lo + plant.w_hi), branch=BRANCH)
    rng = np.random.default_rng(5)
    boxes = [(q_c + d - 0.003, q_c + d + 0.003) for d in rng.uniform(-0.004, 0.004, (6, 6))]
    encs = plant.enclose_many(boxes)
    assert all(isinstance(e.pencil, _GroupPencil) for e in encs), encs
    be = encs[0].pencil.be
    ns = [e.pencil.n for e in encs]
    lo0, hi0 = np.zeros(len(ns)), np.full(len(ns), 1e6)
    lo, hi = lo0, hi0
    for _ in range(6):  # each call: the target, then three bisection steps a side
        lo, hi = be.sharpen_pencil(ns, lo, hi, (np.inf, 0.0))
    assert np.all(lo > 1.6) and np.all(hi < 40.0)  # sampled here: λ_min ≈ 1.71 kg, λ_max ≈ 32.5 kg
    for (a, b), l_lo, l_hi, e in zip(boxes, lo, hi, encs, strict=True):
        # the batch's own bounds (form_eig_bounds, form_sigma_bounds), before any pencil test
        assert 0.0 < e.lam_bounds[0] < e.lam_bounds[1] and e.sigma_lb > 0.0
        # the batch's bound of φ: the smaller of the Frobenius one (the ball one of
        # intervals._phi_frobenius, to rounding) and ‖[D_1 … D_6]‖₂ (mrforms.phi_stack_many)
        assert e.phi_frob <= _phi_frobenius(e.D) * (1 + 1e-9)
        for _ in range(50):
            q = a + (b - a) * rng.random(6)
            Jx, _Ji, B = arm._point_data(q)[:3]
            w = np.linalg.eigvalsh(B)
            assert w[0] >= l_lo * (1 - 1e-9) and w[-1] <= l_hi * (1 + 1e-9)
            assert w[0] >= e.lam_bounds[0] * (1 - 1e-9) and w[-1] <= e.lam_bounds[1] * (1 + 1e-9)
            assert np.linalg.svd(Jx, compute_uv=False)[-1] >= e.sigma_lb * (1 - 1e-9)
            dB = arm._point_data(q)[3]  # ∂B/∂x_i, (6, 6, 6): both relaxations bound φ from above
            fro = np.linalg.norm(dB.reshape(6, -1), 2)
            stack = np.sqrt(np.linalg.eigvalsh(sum(d @ d.T for d in dB)).max())
            assert min(fro, stack) <= e.phi_frob * (1 + 1e-9)
