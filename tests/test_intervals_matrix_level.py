"""The matrix-level evaluation of the chain in second-order forms against the entry-by-entry one.

:meth:`lyapforce.plant.intervals.ChainEvaluator.evaluate` runs an all-revolute chain's second-
order forms (:class:`~lyapforce.plant.intervals.QMat`) matrix by matrix
(``ChainEvaluator._evaluate_forms``); ``reference=True`` keeps the entry-by-entry evaluation
it replaced. Both enclose the same functions, evaluated in a different order, so neither
ball need contain the other; what must hold, and is checked here on random joint boxes of
three arms:

* every point value — Pinocchio's ``J``, ``∂J/∂q``, ``B_Q``, ``∂B_Q/∂q`` at points of the box
  (corners included) — lies inside the matrix-level enclosure, which also meets the
  reference's own ball at each such exact point (containment of that ball cannot be asked:
  where an entry is exactly zero, e.g. a row of ``∂J/∂q_0`` of an arm whose first axis is
  vertical, the matrix-level product is the exact 0 and the reference carries rounding);
* the two enclosures overlap, the Taylor coefficients (value, gradient, second-order) agree
  within their balls, and the matrix-level ones are no wider than the reference's (the
  reorganisation loses no tightness; slack ``WIDTH_RTOL``);
* the matrix-level remainders hold at points (corners included): ``F(q) − Taylor(q) ∈ r``,
  the third-order part that a value-only check would hide.
"""

from __future__ import annotations

import numpy as np
import pytest
from flint import arb

from lyapforce.plant.intervals import ChainEvaluator, QMat, chain_from_pinocchio, hull
from lyapforce.plant.robots import panda, puma560, ur5

#: Relative slack for float samples against enclosures (samples carry ~1e-13 rounding).
SAMPLE_RTOL = 1e-9
#: The matrix-level enclosure's radius may exceed the reference's by this fraction at most.
WIDTH_RTOL = 0.02
PAIRS = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


@pytest.fixture(scope="module", params=["ur5", "panda", "puma560"])
def arm(request):  # noqa: ANN001, ANN201
    robot = {"ur5": ur5, "panda": panda, "puma560": puma560}[request.param]()
    return robot, ChainEvaluator(chain_from_pinocchio(robot.model, robot.frame_id))


def _boxes(robot, n: int, seed: int):  # noqa: ANN001, ANN202
    rng = np.random.default_rng(seed)
    for _ in range(n):
        qc = robot.reference_q + rng.uniform(-0.6, 0.6, 3)
        h = rng.uniform(0.002, 0.04, 3)
        yield qc, qc - h, qc + h


def _forms(ev: ChainEvaluator, qc: np.ndarray, lo: np.ndarray, hi: np.ndarray, reference: bool):  # noqa: ANN202
    Q = [hull(float(lo[i]), float(hi[i])) for i in range(3)]
    Qc = [arb(float(v)) for v in qc]
    k = ev.evaluate(QMat.variables(Qc, Q), reference=reference)
    return [("J", k.J), ("M", k.M)] + [(f"dJ{m}", k.dJ[m]) for m in range(3)] + [
        (f"dM{m}", k.dM[m]) for m in range(3)
    ]


def _enc(F):  # noqa: ANN001, ANN202 - a form, or an exact zero matrix
    return F.enclosure() if isinstance(F, QMat) else F


def test_the_matrix_level_path_is_the_one_taken(arm):
    robot, ev = arm
    assert ev.matrix_level
    qc, lo, hi = next(_boxes(robot, 1, 0))
    Q = [hull(float(lo[i]), float(hi[i])) for i in range(3)]
    V = QMat.variables([arb(float(v)) for v in qc], Q)
    called = []
    orig = ev._evaluate_forms
    ev._evaluate_forms = lambda q: called.append(1) or orig(q)  # type: ignore[method-assign]
    try:
        ev.evaluate(V)
        assert called == [1]
        ev.evaluate(V, reference=True)
        ev.evaluate(Q)  # plain balls: the entry-by-entry evaluation
        assert called == [1]
    finally:
        del ev._evaluate_forms
    # the switch the benchmark's entry-by-entry peer uses
    assert not ChainEvaluator(ev.c, matrix_level=False).matrix_level


def test_matrix_level_encloses_points_and_meets_the_reference_at_points(arm):
    robot, ev = arm
    rng = np.random.default_rng(7)
    for qc, lo, hi in _boxes(robot, 4, 1):
        got = dict(_forms(ev, qc, lo, hi, reference=False))
        pts = [lo + (hi - lo) * np.array(c) for c in np.ndindex(2, 2, 2)] + [
            lo + (hi - lo) * rng.random(3) for _ in range(6)
        ]
        for q in pts:
            dJ, dM = robot.joint_derivatives(q)
            ref_float = {"J": robot.jacobian(q), "M": robot.mass_matrix(q)}
            ref_float.update({f"dJ{m}": dJ[m] for m in range(3)})
            ref_float.update({f"dM{m}": dM[m] for m in range(3)})
            kp = ev.evaluate([arb(float(v)) for v in q])  # the reference, at the exact point
            ref_ball = {"J": kp.J, "M": kp.M}
            ref_ball.update({f"dJ{m}": kp.dJ[m] for m in range(3)})
            ref_ball.update({f"dM{m}": kp.dM[m] for m in range(3)})
            for name, F in got.items():
                E = _enc(F)
                scale = max(1.0, float(np.abs(ref_float[name]).max()))
                for a in range(3):
                    for b in range(3):
                        assert E[a, b].overlaps(ref_ball[name][a, b]), (name, a, b, q)
                        assert E[a, b].overlaps(arb(float(ref_float[name][a, b]), SAMPLE_RTOL * scale)), (name, a, b)


def test_matrix_level_agrees_with_the_reference_and_is_no_wider(arm):
    robot, ev = arm
    for qc, lo, hi in _boxes(robot, 4, 2):
        new = dict(_forms(ev, qc, lo, hi, reference=False))
        old = dict(_forms(ev, qc, lo, hi, reference=True))
        for name in new:
            A, B = _enc(new[name]), _enc(old[name])
            for a in range(3):
                for b in range(3):
                    assert A[a, b].overlaps(B[a, b]), name
                    ra, rb = float(A[a, b].rad()), float(B[a, b].rad())
                    assert ra <= rb * (1 + WIDTH_RTOL) + 1e-12, (name, a, b, ra, rb)
            if not (isinstance(new[name], QMat) and isinstance(old[name], QMat)):
                continue
            for X, Y in [(new[name].c, old[name].c)] + list(zip(new[name].l + new[name].p,
                                                                 old[name].l + old[name].p, strict=True)):
                for a in range(3):
                    for b in range(3):
                        assert X[a, b].overlaps(Y[a, b]), name


def test_matrix_level_remainders_hold_at_points(arm):
    robot, ev = arm
    rng = np.random.default_rng(9)
    for qc, lo, hi in _boxes(robot, 2, 3):
        got = dict(_forms(ev, qc, lo, hi, reference=False))
        pts = [lo + (hi - lo) * np.array(c) for c in np.ndindex(2, 2, 2)] + [
            lo + (hi - lo) * rng.random(3) for _ in range(4)
        ]
        for q in pts:
            dJ, dM = robot.joint_derivatives(q)
            ref = {"J": robot.jacobian(q), "M": robot.mass_matrix(q)}
            ref.update({f"dJ{m}": dJ[m] for m in range(3)})
            ref.update({f"dM{m}": dM[m] for m in range(3)})
            dq = q - qc
            for name, F in got.items():
                if not isinstance(F, QMat):
                    continue
                scale = max(1.0, float(np.abs(ref[name]).max()))
                for a in range(3):
                    for b in range(3):
                        taylor = (
                            float(F.c[a, b].mid())
                            + sum(float(F.l[k][a, b].mid()) * dq[k] for k in range(3))
                            + sum(float(F.p[j][a, b].mid()) * dq[k] * dq[n] for j, (k, n) in enumerate(PAIRS))
                        )
                        assert F.r[a, b].overlaps(arb(float(ref[name][a, b]) - taylor, SAMPLE_RTOL * scale)), (
                            name, a, b)
