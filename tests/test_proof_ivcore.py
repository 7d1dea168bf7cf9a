"""The compiled interval kernel (lyapforce._ivcore) against the arb path and Pinocchio.

Both the kernel (float intervals, outward rounding by Rump et al.'s successor bounds) and
``ChainEvaluator.evaluate`` (python-flint arb balls) enclose the same exact values, so:

* at a point (a degenerate joint box) their enclosures must overlap (both hold the exact
  value), and the kernel's must contain the arb midpoint within the arb radius;
* over a joint box, the kernel's enclosures must contain Pinocchio's floating-point values
  at 30 random points of the box (tolerance: none beyond the enclosure itself; Pinocchio's
  own rounding, ~1e-15 relative, is far below the box's widths), and be no wider than
  1.05 × the arb enclosures (the same formulas, so no tightness may be lost).

Slow: the kernel's cold compile takes 10-40 s (cached afterwards).
"""

from __future__ import annotations

import numpy as np
import pytest

from lyapforce._intervals import ChainEvaluator, chain_from_pinocchio, down, hull, up
from lyapforce.robots import panda, puma560, ur5

pytestmark = pytest.mark.slow


def _sc(Q):  # noqa: ANN001, ANN202 - the arb enclosures of sin, cos and the joints, as intervals
    sc, qv = np.zeros((3, 2, 2)), np.zeros((3, 2))
    for i in range(3):
        s, c = Q[i].sin_cos()
        sc[i, 0] = down(s), up(s)
        sc[i, 1] = down(c), up(c)
        qv[i] = down(Q[i]), up(Q[i])
    return sc, qv


def _pairs(out, k):  # noqa: ANN001, ANN202 - (kernel interval, arb ball) for every entry
    p, J, dJ, M, dM = out
    yield from ((p[i], k.p[i]) for i in range(3))
    for i in range(3):
        for j in range(3):
            yield J[i, j], k.J[i, j]
            yield M[i, j], k.M[i, j]
            for m in range(3):
                yield dJ[m, i, j], k.dJ[m][i, j]
                yield dM[m, i, j], k.dM[m][i, j]


@pytest.mark.parametrize("make", [ur5, panda, puma560], ids=["ur5", "panda", "puma560"])
def test_kernel_encloses_what_arb_and_pinocchio_give(make):
    from lyapforce._ivcore import ChainKernel

    robot = make()
    chain = chain_from_pinocchio(robot.model, robot.frame_id)
    ev, ker = ChainEvaluator(chain), ChainKernel(chain)
    rng = np.random.default_rng(11)
    for _ in range(3):
        q0 = robot.reference_q + rng.uniform(-0.3, 0.3, 3)
        # a point: both enclose the exact value
        Q = [hull(float(v), float(v)) for v in q0]
        for (lo, hi), a in _pairs(ker.evaluate(*_sc(Q)), ev.evaluate(Q)):
            assert lo <= hi and not (hi < down(a) or lo > up(a))
            m, r = float(a.mid()), float(a.rad())
            assert lo - r <= m <= hi + r
        # a box of half-width 0.01 rad
        Q = [hull(float(v) - 0.01, float(v) + 0.01) for v in q0]
        out = ker.evaluate(*_sc(Q))
        for (lo, hi), a in _pairs(out, ev.evaluate(Q)):
            assert hi - lo <= 1.05 * (up(a) - down(a)) + 1e-15
        p, J, dJ, M, dM = out
        for q in q0 + rng.uniform(-0.01, 0.01, (30, 3)):
            dJf, dMf = robot.joint_derivatives(q)
            for iv, ref in ((p, robot.fk(q)), (J, robot.jacobian(q)), (M, robot.mass_matrix(q)),
                            (dJ, dJf), (dM, dMf)):
                assert np.all(iv[..., 0] <= ref) and np.all(ref <= iv[..., 1])
