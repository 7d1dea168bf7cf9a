r"""Compiled core of the batched approach runs of :mod:`lyapforce.simulation.approach`.

:func:`lyapforce.simulation.approach.approach_runs` advances a batch of linearised normal
loops (the point mass β along n, the digital law at T, the exact ZOH plant, the sensor chain,
the integral variant, the computation delay) one sample at a time; in numpy each sample costs
some thirty array operations on a batch of a few dozen runs, and the envelope and the main job
run tens of thousands of samples. :func:`advance` runs the same samples in one numba loop, run
by run, with the same operations in the same order as the numpy step
(:func:`lyapforce.simulation.approach._approach_step`, which stays the reference the tests
compare against): the law is the derivation's generated component form (``control_laws()``),
compiled, and the integral update is the compiled kernels' own step
(:func:`lyapforce.simulation.fastsim._integrate`: the generated rule, gated or clamped as the
variant says; its clamp scales back to the limit where the numpy step clips, the same value
to rounding).

The one thing the loop leaves to Python is the impact of a run: the sample in which a free
run reaches the surface (its exact instant within the sample, and the contact plant over the
rest of the sample, :func:`lyapforce.simulation.approach._contact_plant`, an exponential of
the analog filter's matrix). :func:`advance` returns at the end of such a sample with the runs
that hit; the caller finishes them and calls it again from the next sample. The runs of a
batch are independent, so this gives the numpy step's result run by run. The sums of the
matrix–vector products are taken in index order; numpy's BLAS may fuse or reorder them, so
the two agree to rounding (the tests bound the difference), not bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from lyapforce.simulation import fastsim as _fs
from lyapforce.spec import INTEGRAL_CODES

__all__ = ["advance", "Work", "is_available", "ensure_loaded"]

_njit, _njit_law = _fs._njit, _fs._njit_law
_component = _njit_law(_fs._CONTROL_LAWS.component)  # u_i of (16), one component
_integrate = _fs._integrate  # step 5 of a sample: the generated rule, as the variant says


@_fs._keyed_on_laws
@_njit
def _advance(j0, steps, T, f_dn, setpoint_depth, start_offset, kp, kd, kf, ki, ctrl, late,
             diverged_at, analog_c, As, bs, cs_row, ds, Pc, Gc, Pf, Gf, k_arr, v_arr,
             X, integ, S, w_prev, have_prev, contact, done, peak, lost, t_end, w_out, X_free, hits):  # noqa: ANN001, ANN202
    nb, nx = X.shape
    ns = S.shape[1]
    na = analog_c.shape[0]
    Snew = np.empty(ns)
    Xc = np.empty(nx)
    Xf = np.empty(nx)
    along = np.ones(1)  # the normal channel: n = 1, one component
    fd1 = np.full(1, f_dn)
    s1 = np.empty(1)
    m1 = np.empty(1)
    for j in range(j0, steps):
        t = j * T
        any_active = False
        for i in range(nb):
            if not done[i]:
                any_active = True
                break
        if not any_active:
            return j, -1
        nh = 0
        for i in range(nb):
            if done[i]:
                continue
            y = X[i, 0]
            v = X[i, 1]
            yr = min(-start_offset + v_arr[i] * t, setpoint_depth)
            # 1. sense
            if na == 0:
                r = k_arr[i] * y if contact[i] else 0.0
            else:
                r = 0.0
                for a in range(na):
                    r += X[i, 2 + a] * analog_c[a]
            # 2.-3. delay line and digital filter
            m = 0.0
            for a in range(ns):
                m += S[i, a] * cs_row[a]
            m = m + ds * r
            # 4. command from the integral before its update
            w = _component(kp, kd, kf, ki, y, v, yr, f_dn, m, integ[i], 0.0)
            # 5. integral update as the variant says (the 3- and 6-joint kernels' step)
            s1[0] = integ[i]
            m1[0] = m
            integ[i] = _integrate(ctrl, T, s1, fd1, m1, along)[0]
            for a in range(ns):
                acc = 0.0
                for b in range(ns):
                    acc += S[i, b] * As[a, b]
                Snew[a] = acc + r * bs[a]
            for a in range(ns):
                S[i, a] = Snew[a]
            # 6. computation delay: the previous sample's command is held (w_0 on the first)
            if late:
                held = w_prev[i] if have_prev else w
                w_prev[i] = w
                w = held
            w_out[i] = w
            # 7. plant over one period under the held command
            for a in range(nx):
                acc_c = 0.0
                acc_f = 0.0
                for b in range(nx):
                    acc_c += Pc[i, a, b] * X[i, b]
                    acc_f += Pf[i, a, b] * X[i, b]
                Xc[a] = acc_c + Gc[i, a] * w
                Xf[a] = acc_f + Gf[i, a] * w
            if not contact[i] and Xf[0] >= 0.0:  # 8. an impact: finished by the caller
                for a in range(nx):
                    X_free[i, a] = Xf[a]
                hits[nh] = i
                nh += 1
                continue
            was = contact[i]
            for a in range(nx):
                X[i, a] = Xc[a] if was else Xf[a]
            y_new = X[i, 0]
            if was and y_new < 0.0:
                lost[i] = True
            pk = k_arr[i] * y_new if contact[i] else 0.0
            peak[i] = max(peak[i], pk)
            div = not (abs(y_new) < diverged_at)
            if div:
                peak[i] = np.inf
            if lost[i] or div or (t + T >= t_end[i]):
                done[i] = True
        if late:
            have_prev = True
        if nh > 0:
            return j, nh
    return steps, 0


def is_available() -> bool:
    """Whether the compiled loop can run (numba is importable).

    Returns
    -------
    bool
    """
    return bool(_fs.HAVE_NUMBA)


def ensure_loaded() -> None:
    """Load (or compile, once per installation: a few seconds) the kernel into this process on a
    one-sample batch, so that forked workers inherit it.

    Returns
    -------
    None
    """
    if not is_available() or _advance.signatures:
        return
    z1 = np.zeros(1)
    z11 = np.zeros((1, 1))
    X = np.zeros((1, 2))
    X[0, 0] = -1.0
    P = np.zeros((1, 2, 2))
    P[0] = np.eye(2)
    _advance(0, 1, 1e-3, 1.0, 0.0, 1.0, 1.0, 1.0, 0.0, 1.0, (0, 0.0, np.inf, False), False, 1.0, np.zeros(0),
             z11, z1, z1, 0.0, P, np.zeros((1, 2)), P.copy(), np.zeros((1, 2)), z1 + 1.0, z1 + 1.0,
             X, z1.copy(), z11.copy(), z1.copy(), False, np.zeros(1, dtype=np.bool_), np.zeros(1, dtype=np.bool_),
             z1.copy(), np.zeros(1, dtype=np.bool_), z1 + 1.0, z1.copy(), np.zeros((1, 2)), np.zeros(1, dtype=np.int64))


@dataclass(frozen=True, eq=False)
class Work:
    """What :func:`advance` writes besides the batch's state, and the divergence limit.

    Attributes
    ----------
    diverged_at : float
        Penetration beyond which a run is called diverged, m.
    w_out : ndarray (N,)
        Each run's held command of the returned sample.
    X_free : ndarray (N, nx)
        For the runs that hit, their free-flight state at the end of the sample.
    hits : ndarray of int (N,)
        The runs that hit in the returned sample (the first ``n`` entries).
    """

    diverged_at: float
    w_out: np.ndarray
    X_free: np.ndarray
    hits: np.ndarray

    @classmethod
    def for_batch(cls, runs: int, nx: int, diverged_at: float) -> Work:
        """Buffers for a batch of ``runs`` runs of state size ``nx``."""
        return cls(float(diverged_at), np.zeros(runs), np.zeros((runs, nx)), np.zeros(runs, dtype=np.int64))


def advance(j0: int, steps: int, loop: Any, st: Any, task: Any, k_arr: np.ndarray, v_arr: np.ndarray,
            work: Work) -> tuple[int, int]:
    """Run samples ``j0 …`` of a batch until every run is done or some run hits the surface.

    Parameters
    ----------
    j0, steps : int
        First sample and the number of samples of the batch (a computation delay holds the
        previous sample's command from ``j0 > 0`` on).
    loop : _ApproachLoop
        The batch's fixed parts (:func:`lyapforce.simulation.approach._approach_loop`).
    st : _ApproachState
        The batch's state, updated in place (``X``, ``integ``, ``S``, ``w_prev``, ``contact``,
        ``done``, ``peak``, ``lost``).
    task : ApproachTask
        T, force, set-point depth, start offset.
    k_arr, v_arr : ndarray
        Each run's stiffness (N/m) and set-point speed (m/s).
    work : Work
        The divergence limit and the outputs beside the state.

    Returns
    -------
    (int, int)
        The sample reached and ``n``: ``n > 0`` runs hit in that sample (their impact is the
        caller's; the others have advanced through it), ``n = 0`` the samples ran out, ``n = -1``
        every run was done before that sample.
    """
    g = loop.gains
    analog_c = np.zeros(0) if loop.analog is None else np.ascontiguousarray(loop.analog[2][0], dtype=float)
    code = INTEGRAL_CODES[str(getattr(loop.variant, "value", loop.variant))]
    limit = float("inf") if loop.limit is None else float(loop.limit)
    ctrl = (code, float(loop.thr), limit, bool(loop.late))  # the kernels' (variant, threshold, limit, late)
    j, n = _advance(int(j0), int(steps), float(task.T), float(task.f_dn), float(task.setpoint_depth),
                    float(task.start_offset), float(g.kp), float(g.kd), float(g.kf), float(g.ki), ctrl,
                    bool(loop.late), work.diverged_at, analog_c,
                    np.ascontiguousarray(loop.As, dtype=float), np.ascontiguousarray(loop.bs, dtype=float),
                    np.ascontiguousarray(loop.cs_row, dtype=float), float(loop.ds),
                    loop.Pc, loop.Gc, loop.Pf, loop.Gf, k_arr, v_arr,
                    st.X, st.integ, st.S, st.w_prev, j0 > 0, st.contact, st.done, st.peak, st.lost,
                    st.t_end, work.w_out, work.X_free, work.hits)
    return int(j), int(n)
