r"""Compiled core of the 6-joint contact run of :mod:`lyapforce.simulation.arm6`.

The same closed loop as :func:`lyapforce.simulation.arm6.simulate_arm6` — the arm in the
coordinates ``x = (p, L·φ)``, ``φ = log(R R₀ᵀ)``, the frictionless plane on the tool frame's
origin, the law (16) per component with the joint torque ``τ = J_xᵀ (u − g) + g_Q``, RK4 on
``(q, q̇, w)`` — in one numba loop. The chain's dynamics (``B_Q``, ``C_Q q̇ + g_Q``, ``g_Q``, the
frame's origin and translational Jacobian) are those of :mod:`lyapforce.simulation.fastsim`
(checked there against Pinocchio); this module adds the frame's orientation and angular
Jacobian, the rotation vector and ``J_x = blockdiag(I₃, L J_l(φ)⁻¹) J`` (checked against
:class:`lyapforce.plant.operational.Arm6` in ``tests/test_fastsim6.py``), and the loop. The law
is the derivation's generated component form (``control_laws().component``), compiled; the
Python loop of :mod:`lyapforce.simulation.arm6` stays the independent reference the tests
compare whole runs against.

The digital loop (T > 0) is that of the Python loop, which takes each sample from
:class:`lyapforce.simulation.digital.SampleController`, in the order of
:mod:`lyapforce.analysis.digital_loop`: the set point (moved from the start's x on a straight line
in x = (p, L·φ) at ``controller.approach_speed_limit``, or held), the sensor chain (an analog
filter of order 1 or 2 integrated with the plant before the sampler, or a digital one on the
samples; the delay line), the command from the integral before its update, the integral update
as its variant says (``always``, ``in_contact``, ``clamped``), the computation delay and the
torque held over ``substeps`` RK4 steps. The kernel, :func:`_digital6`, takes that loop's pieces
from the 3-joint core :mod:`lyapforce.simulation.fastsim` rather than retyping them: the chain
and ramp tuples (``_chain_of``, ``_ramp_of``, built from the run's ``SampleController``), the set
point (``_setpoint``), the sample's sensor chain and integral variant (``_sense``,
``_integrate``, around the derivation's generated rectangle rule ``_integral``) and the held
plant steps (``_rk4_hold``; ``_analog_hold`` with the analog filter). Sensor noise is not modelled at m = 6 (in
either loop). The compiled runs keep what the Python loop keeps, every sample included
(``tests/test_fastsim6_digital.py`` compares them feature by feature).

The continuous-time loop (:func:`_loop6`) and the digital one are two kernels, each compiled on
first use and cached on disk apart (:func:`is_ready6`). Their C twin,
:func:`lyapforce.simulation.ccore.run6` (``ccore6.c``: the same loops, operation for operation),
is what :func:`lyapforce.simulation.arm6.simulate_arm6` runs first; this core runs when no C
compiler is found. The run and its record (:class:`Run6`, :class:`Record6`) live in
:mod:`lyapforce.simulation.coremodel`, which both cores read.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any

import numpy as np

from lyapforce.simulation import fastsim as _fs
from lyapforce.simulation.coremodel import QD_MAX6 as QD_MAX  # the kernels' divergence speed
from lyapforce.simulation.coremodel import Record6, Run6  # re-exported: the C core shares them

__all__ = ["Run6", "Record6", "arm6_model", "unsupported_reason6", "pose6", "run6", "is_ready6", "ensure_loaded6",
           "COMPILE_WORTH_STEPS6"]

#: Integration steps of 6-joint runs that repay compiling this core (``engine="auto"``): the
#: compile took 31 s on the 2-core machine (35 s for the digital loop's kernel) and the Python
#: loop 1.4 ms a step (0.7× real time at 1 ms), so about 22,000 steps of the Python loop pay for
#: it; compiled, a step costs 15-17 µs. Each kernel is cached on disk, so its compile is paid
#: once per installation.
COMPILE_WORTH_STEPS6 = 25_000

Array = np.ndarray

_njit, _njit_inline, _njit_law = _fs._njit, _fs._njit_inline, _fs._njit_law
_component = _njit_law(_fs._CONTROL_LAWS.component)  # u_i of (16), on arrays

def unsupported_reason6(arm: Any) -> str | None:
    """Why the compiled 6-joint core cannot run ``arm`` (None when it can):
    :func:`lyapforce.simulation.fastsim.chain_reason` of its model.

    Parameters
    ----------
    arm : Arm6
        The arm.
    """
    return _fs.chain_reason(arm.model)


def arm6_model(arm: Any) -> _fs.CompiledModel:
    """The kernels' copy of a 6-joint arm's chain and tool frame (ValueError: a joint the
    compiled core does not model).

    Parameters
    ----------
    arm : Arm6
    """
    reason = unsupported_reason6(arm)
    if reason is not None:
        raise ValueError(reason)
    return _fs.chain_model(arm.model, arm.frame_id, arm.name)


# --------------------------------------------------------------------------- SO(3)
@_njit_inline
def _log3(R: Array) -> Array:
    """The rotation vector φ of ``R`` (``R = exp([φ]×)``, ‖φ‖ <= π)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    c = 0.5 * (tr - 1.0)
    v = np.empty(3)
    v[0], v[1], v[2] = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]
    s2 = 0.5 * math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])  # sin θ
    th = math.atan2(s2, c)  # well conditioned for every θ in [0, π]
    if th < 1e-4:  # θ/(2 sin θ) = 1/2 + θ²/12 + O(θ⁴)
        return (0.5 + th * th / 12.0) * v
    if math.pi - th > 0.1:
        return (th / (2.0 * s2)) * v
    c = min(1.0, max(-1.0, c))
    # near π: the axis from R + Rᵀ = 2 (c I + (1 - c) a aᵀ), its sign from the skew part
    k = 0
    if R[1, 1] > R[k, k]:
        k = 1
    if R[2, 2] > R[k, k]:
        k = 2
    a = np.empty(3)
    d = math.sqrt(max((R[k, k] - c) / (1.0 - c), 0.0))
    for i in range(3):
        a[i] = (0.5 * (R[i, k] + R[k, i]) / (1.0 - c)) / d if i != k else d
    if a[0] * v[0] + a[1] * v[1] + a[2] * v[2] < 0.0:
        a = -a
    return th * a


@_njit_inline
def _jl_inv(phi: Array) -> Array:
    """``J_l(φ)⁻¹ = I − ½[φ]× + (1/θ² − (1 + cos θ)/(2θ sin θ)) [φ]×²`` (as
    :func:`lyapforce.plant.operational.left_jacobian_inv`)."""
    th = math.sqrt(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2])
    if th < 1e-6:
        c = 1.0 / 12.0 + th * th / 720.0
    else:
        c = 1.0 / (th * th) - (1.0 + math.cos(th)) / (2.0 * th * math.sin(th))
    S = np.zeros((3, 3))
    S[0, 1], S[0, 2], S[1, 2] = -phi[2], phi[1], -phi[0]
    S[1, 0], S[2, 0], S[2, 1] = phi[2], -phi[1], phi[0]
    out = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            s2 = S[i, 0] * S[0, j] + S[i, 1] * S[1, j] + S[i, 2] * S[2, j]
            out[i, j] = (1.0 if i == j else 0.0) - 0.5 * S[i, j] + c * s2
    return out


@_njit
def _pose6(mdl, q: Array, qd: Array, ws, R0T: Array, L: float):  # noqa: ANN001, ANN202 - numba tuple
    """``(x, J_x, B_Q, b, g_Q)`` of a 6-joint chain: ``x = (p, L·φ)``, ``J_x = ∂x/∂q``."""
    p, J3, _, M, b, g = _fs._chain(mdl, q, qd, ws)
    R, z = ws[0], ws[2]
    ints, anc, frame, frot = mdl[0], mdl[1], mdl[9], mdl[15]
    n = ints.shape[0]
    jf = int(frame[0]) + 1
    Rt = np.zeros((3, 3))  # the tool frame's orientation R = R_parent R_placement
    for a in range(3):
        for c in range(3):
            Rt[a, c] = R[jf, a, 0] * frot[0, c] + R[jf, a, 1] * frot[1, c] + R[jf, a, 2] * frot[2, c]
    Rr = np.zeros((3, 3))  # R R₀ᵀ
    for a in range(3):
        for c in range(3):
            Rr[a, c] = Rt[a, 0] * R0T[0, c] + Rt[a, 1] * R0T[1, c] + Rt[a, 2] * R0T[2, c]
    phi = _log3(Rr)
    Jli = _jl_inv(phi)
    Jw = np.zeros((3, n))  # angular Jacobian of the tool frame, base axes
    for j in range(n):
        if anc[jf - 1, j] == 1 and ints[j, 1] == 0:
            vj = ints[j, 2]
            for a in range(3):
                Jw[a, vj] = z[j, a]
    x = np.empty(6)
    Jx = np.empty((6, n))
    for a in range(3):
        x[a] = p[a]
        x[3 + a] = L * phi[a]
        for j in range(n):
            Jx[a, j] = J3[a, j]
            Jx[3 + a, j] = L * (Jli[a, 0] * Jw[0, j] + Jli[a, 1] * Jw[1, j] + Jli[a, 2] * Jw[2, j])
    return x, Jx, M, b, g


def pose6(model: _fs.CompiledModel, q: Array, R0: Array, L: float) -> dict[str, Array]:
    """The compiled 6-joint quantities at ``q`` (for tests and peers).

    Parameters
    ----------
    model : CompiledModel
        :func:`arm6_model`.
    q : (6,) array
        Joint positions.
    R0 : (3, 3) array
        The nominal orientation R₀.
    L : float
        The length scale, m.

    Returns
    -------
    dict
        ``x`` (6,), ``Jx`` (6, 6), ``B_Q``, ``gravity``.
    """
    q = np.asarray(q, dtype=float)
    out = _fs._call(_pose6, model.arrays, q, np.zeros_like(q), _fs._workspace(q.shape[0]),
                    np.ascontiguousarray(np.asarray(R0, dtype=float).T), float(L))
    x, Jx, M, _, g = out
    return {"x": x.copy(), "Jx": Jx.copy(), "B_Q": M.copy(), "gravity": g.copy()}


# --------------------------------------------------------------------------- the loop
@_njit_inline
def _bad(q: Array, qd: Array) -> bool:
    """The divergence test of the Python loop: a non-finite state or a joint speed above QD_MAX."""
    for j in range(q.shape[0]):
        if not (math.isfinite(q[j]) and math.isfinite(qd[j])) or abs(qd[j]) > QD_MAX:
            return True
    return False


@_njit_inline
def _torque(gains, x, Jx, qd, x_d, f_d, f, w, g):  # noqa: ANN001, ANN202
    """The law's joint torque ``τ = J_xᵀ (u − g) + g_Q`` (3c)-(3d), ``u − g`` the generated
    component form of (16) on the six components (``g = 0``), at ``ẋ = J_x q̇``."""
    n = qd.shape[0]
    xdot = np.zeros(6)
    for a in range(6):
        for j in range(n):
            xdot[a] += Jx[a, j] * qd[j]
    u = _component(gains[0], gains[1], gains[2], gains[3], x, xdot, x_d, f_d, f, w, 0.0)
    tau = np.empty(n)
    for j in range(n):
        s = g[j]
        for a in range(6):
            s += Jx[a, j] * u[a]
        tau[j] = s
    return tau


@_njit
def _deriv(mdl, q, qd, w, gains, x_d, f_d, nrm, c0, k, R0T, L, ws):  # noqa: ANN001, ANN202
    """``(q̈, ẇ)`` of the continuous closed loop (the law at this state) and x, f, the penetration."""
    x, Jx, M, b, g = _pose6(mdl, q, qd, ws, R0T, L)
    n = q.shape[0]
    pen = nrm[0] * x[0] + nrm[1] * x[1] + nrm[2] * x[2] - c0
    f = np.zeros(6)
    if pen > 0.0:
        for a in range(3):
            f[a] = k * pen * nrm[a]
    tau = _torque(gains, x, Jx, qd, x_d, f_d, f, w, g)
    rhs = np.empty(n)
    for j in range(n):
        s = tau[j] - b[j]
        for a in range(3):
            s -= Jx[a, j] * f[a]
        rhs[j] = s
    return _fs._solve(M, rhs), f_d - f, x, f, pen


@_fs._njit_inline
def _contact_count(pen: float, max_pen: float, in_contact: bool, losses: int):  # noqa: ANN202 - numba tuple
    """After a step at penetration ``pen``: the largest penetration, whether the arm is in
    contact and the losses of contact so far (``arm6._python_loop6`` counts them the same way)."""
    max_pen = max(max_pen, pen)
    if pen > 0.0:
        in_contact = True
    elif in_contact:
        losses += 1
        in_contact = False
    return max_pen, in_contact, losses


@_fs._keyed_on_laws
@_njit
def _loop6(mdl, q0, x_d, f_d, nrm, c0, k, R0T, L, gains, h, n_steps, record_every):  # noqa: ANN001, ANN202
    """RK4 on ``(q, q̇, w)`` in continuous time, the loop of ``arm6.simulate_arm6`` step for step.
    The state after a step is measured (contact, losses, record) by the next step's first stage,
    which evaluates the dynamics there anyway."""
    n = q0.shape[0]
    n_rec = n_steps // record_every + 2
    t_o, q_o, x_o, f_o = np.empty(n_rec), np.empty((n_rec, n)), np.empty((n_rec, 6)), np.empty((n_rec, 6))
    qd_o, w_o = np.empty((n_rec, n)), np.empty((n_rec, 6))
    ws = _fs._workspace(n)
    q, qd, w = q0.copy(), np.zeros(n), np.zeros(6)
    rec = 0
    max_pen, losses, in_contact, diverged, done = 0.0, 0, False, False, 0
    for i in range(n_steps + 1):
        a1, w1, x, f, pen = _deriv(mdl, q, qd, w, gains, x_d, f_d, nrm, c0, k, R0T, L, ws)
        # the state after step i - 1: contact, losses and the kept samples
        if i > 0:
            max_pen, in_contact, losses = _contact_count(pen, max_pen, in_contact, losses)
        if i == 0 or i % record_every == 0 or i == n_steps:
            t_o[rec], q_o[rec], x_o[rec], f_o[rec] = i * h, q, x, f
            qd_o[rec], w_o[rec] = qd, w
            rec += 1
        if i == n_steps:
            break
        v1 = qd
        a2, w2, _, _, _ = _deriv(mdl, q + 0.5 * h * v1, qd + 0.5 * h * a1, w + 0.5 * h * w1,
                              gains, x_d, f_d, nrm, c0, k, R0T, L, ws)
        v2 = qd + 0.5 * h * a1
        a3, w3, _, _, _ = _deriv(mdl, q + 0.5 * h * v2, qd + 0.5 * h * a2, w + 0.5 * h * w2,
                              gains, x_d, f_d, nrm, c0, k, R0T, L, ws)
        v3 = qd + 0.5 * h * a2
        a4, w4, _, _, _ = _deriv(mdl, q + h * v3, qd + h * a3, w + h * w3,
                              gains, x_d, f_d, nrm, c0, k, R0T, L, ws)
        v4 = qd + h * a3
        q = q + h / 6 * (v1 + 2 * v2 + 2 * v3 + v4)
        qd = qd + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        w = w + h / 6 * (w1 + 2 * w2 + 2 * w3 + w4)
        done = i + 1
        if _bad(q, qd):
            diverged = True
            break
    return rec, done, diverged, max_pen, losses, t_o, q_o, x_o, f_o, qd_o, w_o


@_fs._keyed_on_laws
@_njit
def _digital6(mdl, q0, x_d1, f_d, nrm, c0, k, R0T, L, gains, h, T, n_steps, substeps, record_every,  # noqa: ANN001, ANN202
              chain, ctrl, ramp):
    """The digital loop of ``arm6.simulate_arm6`` step for step: at every ``substeps``-th RK4 step
    one sample in the order of :mod:`lyapforce.analysis.digital_loop` (the numbered comments,
    those of ``fastsim._digital`` and of :class:`lyapforce.simulation.digital.SampleController`),
    then the plant over the step with the torque held (zero-order hold).

    ``chain``, ``ctrl`` and ``ramp`` are the 3-joint kernel's (``fastsim._chain_of``, its
    ``ctrl`` tuple, ``fastsim._ramp_of`` in x = (p, L·φ)). The sensor chain runs on the plane's
    force ``f_p`` (3 components): with ``n = (n_p, 0)`` the moment components of f are zero and
    a linear filter and a delay line keep them zero, which is what the Python loop's chain on six
    components gives them; the law and the integral take ``m = (m_p, 0)``. The state after a step
    is measured (contact, losses, record) at the start of the next, whose first RK4 stage and,
    at a sample, whose command use the same kinematics.
    """
    delay, Pf, _, _, _, Af, bfa, _ = chain
    late = ctrl[3]
    ramped = ramp[1] > 0.0
    nf, na = Pf.shape[0], Af.shape[0]
    n = q0.shape[0]
    t_smp = h * substeps  # the samples' clock, t_j = j h substeps (the Python loop's; T steps the integral)
    n_rec = n_steps // record_every + 2
    n_smp = (n_steps + substeps - 1) // substeps
    t_o, q_o, x_o, f_o = np.empty(n_rec), np.empty((n_rec, n)), np.empty((n_rec, 6)), np.empty((n_rec, 6))
    qd_o, w_o, xd_o = np.empty((n_rec, n)), np.empty((n_rec, 6)), np.empty((n_rec, 6))
    ts_o, fm_o, ws_o, xds_o = np.empty(n_smp), np.empty((n_smp, 6)), np.empty((n_smp, 6)), np.empty((n_smp, 6))
    ws, wk = _fs._workspace(n), _fs._workspace(n)  # the step start's and the stages' work arrays
    stage = np.empty((4, n))
    q, qd, w = q0.copy(), np.zeros(n), np.zeros(6)
    x_d = x_d1
    line = np.zeros((max(delay, 1), 3))  # the delay line, a ring buffer of d samples
    head = 0
    Xd = np.zeros((nf, 3))
    Xa = np.zeros((na, 3))
    tau, tau_late = np.zeros(n), np.zeros(n)
    no_noise = np.zeros(0)  # not modelled at m = 6
    rec, smp = 0, 0
    max_pen, losses, in_contact, diverged, done = 0.0, 0, False, False, 0
    for i in range(n_steps + 1):
        x, Jx, M, b, g = _pose6(mdl, q, qd, ws, R0T, L)
        pen = nrm[0] * x[0] + nrm[1] * x[1] + nrm[2] * x[2] - c0
        fp = (k * pen) * nrm if pen > 0.0 else np.zeros(3)
        f = np.zeros(6)
        f[0], f[1], f[2] = fp[0], fp[1], fp[2]
        # the state after step i - 1: contact, losses and the kept samples
        if i > 0:
            max_pen, in_contact, losses = _contact_count(pen, max_pen, in_contact, losses)
        if i == 0 or i % record_every == 0 or i == n_steps:
            t_o[rec], q_o[rec], x_o[rec], f_o[rec] = i * h, q, x, f
            qd_o[rec], w_o[rec], xd_o[rec] = qd, w, x_d
            rec += 1
        if i == n_steps:
            break
        if i % substeps == 0:
            j = i // substeps
            if ramped:
                x_d = _fs._setpoint(j * t_smp, x_d1, x_d1, ramp)
            # 1-3. sense, delay line, digital filter (on f_p)
            m3, head, Xd = _fs._sense(j == 0, fp, no_noise, chain, Xa, line, head, Xd)
            fm = np.zeros(6)
            fm[0], fm[1], fm[2] = m3[0], m3[1], m3[2]
            # 4. command from the integral before its update: τ = J_xᵀ (u − g) + g_Q, u_i of (16)
            tau = _torque(gains, x, Jx, qd, x_d, f_d, fm, w, g)
            ts_o[smp], fm_o[smp], ws_o[smp], xds_o[smp] = j * t_smp, fm, w, x_d
            smp += 1
            # 5. integral update (rectangle rule, held with the sample), as the variant says
            w = _fs._integrate(ctrl, T, w, f_d, fm, nrm)  # nᵀm = n_pᵀm_p
            # 6. computation delay: hold the previous sample's command (the first's on the first)
            if late:
                if j == 0:
                    tau_late[:] = tau
                tau, tau_late = tau_late, tau
        # 7. the plant over the step with tau held (the analog filter integrated alongside)
        if na > 0:
            q, qd, Xa = _fs._analog_hold(mdl, q, qd, Xa, tau, h, 1, Af, bfa, nrm, c0, k, wk)
        else:
            rhs = np.empty(n)
            for c in range(n):
                rhs[c] = tau[c] - b[c] - (Jx[0, c] * fp[0] + Jx[1, c] * fp[1] + Jx[2, c] * fp[2])
            a1 = _fs._solve(M, rhs)
            _fs._rk4_hold(mdl, q, qd, a1, tau, h, nrm, c0, k, wk, stage)
        done = i + 1
        if _bad(q, qd):
            diverged = True
            break
    return (rec, done, diverged, max_pen, losses, t_o, q_o, x_o, f_o, qd_o, w_o, xd_o,
            smp, ts_o, fm_o, ws_o, xds_o)


def run6(model: _fs.CompiledModel, run: Run6) -> Record6:
    """The loop of :func:`lyapforce.simulation.arm6.simulate_arm6`, compiled: continuous time, or
    the digital loop of ``run.sample``.

    Parameters
    ----------
    model : CompiledModel
        :func:`arm6_model`.
    run : Run6

    Returns
    -------
    Record6
    """
    g = run.gains
    nrm = np.asarray(run.n, dtype=float)
    x_d = np.asarray(run.x_d, dtype=float)
    common = (model.arrays, np.asarray(run.q0, dtype=float), x_d, np.asarray(run.f_d, dtype=float), nrm,
              float(nrm @ np.asarray(run.x0, dtype=float)), float(run.k),
              np.ascontiguousarray(np.asarray(run.R0, dtype=float).T), float(run.L),
              np.array([g.kp, g.kd, g.kf, g.ki], dtype=float), float(run.h))
    if not run.digital:
        rec, done, diverged, max_pen, losses, t, q, x, f, qd, w = _fs._call(
            _loop6, *common, int(run.steps), int(run.record_every))
        xd = np.broadcast_to(x_d, (rec, 6))
        return Record6(t[:rec].copy(), q[:rec].copy(), x[:rec].copy(), f[:rec].copy(), int(done), bool(diverged),
                       float(max_pen), int(losses), qd[:rec].copy(), w[:rec].copy(), xd)
    ctl = run.sample
    if ctl is None:
        raise ValueError("a digital run needs its sample (a SampleController)")
    if ctl.noise is not None:
        raise ValueError("the compiled 6-joint core has no sensor noise (it is not modelled at m = 6)")
    chain = _fs._chain_of(ctl.d, ctl.digital, ctl.analog)
    ctrl = (_fs._INTEGRAL_INDEX[ctl.variant], float(ctl.threshold),
            float("inf") if ctl.limit is None else float(ctl.limit), bool(ctl.late))
    ramp = _fs._ramp_of(0.0, run.ramp_speed, run.ramp_from, x_d)
    out = _fs._call(_digital6, *common, float(ctl.T), int(run.steps), int(run.substeps), int(run.record_every),
                    chain, ctrl, ramp)
    rec, done, diverged, max_pen, losses, t, q, x, f, qd, w, xd, smp, ts, fm, wsm, xds = out
    return Record6(t[:rec].copy(), q[:rec].copy(), x[:rec].copy(), f[:rec].copy(), int(done), bool(diverged),
                   float(max_pen), int(losses), qd[:rec].copy(), w[:rec].copy(), xd[:rec].copy(),
                   ts[:smp].copy(), fm[:smp].copy(), wsm[:smp].copy(), xds[:smp].copy())


def is_ready6(digital: bool = False) -> bool:
    """True when the 6-joint kernel of a continuous (or a ``digital``) run is compiled in this
    process or in numba's disk cache (:func:`lyapforce.simulation.fastsim.kernel_ready`).

    Parameters
    ----------
    digital : bool
        The kernel of the digital loop (T > 0) instead of the continuous-time one.

    Returns
    -------
    bool
    """
    return _fs.kernel_ready(_digital6 if digital else _loop6)


def ensure_loaded6(model: _fs.CompiledModel, run: Run6) -> float:
    """Load the kernel of ``run`` (continuous or digital) into this process once, on one step of
    it (from numba's disk cache, or compiling it), so that the run's timing is the loop's (as
    :func:`lyapforce.simulation.fastsim.ensure_loaded` does for the 3-joint core).

    Parameters
    ----------
    model : CompiledModel
        :func:`arm6_model`.
    run : Run6
        The run to come (one step of it is made).

    Returns
    -------
    float
        Seconds spent (0 once the kernel is loaded).
    """
    kernel = _digital6 if run.digital else _loop6
    if not _fs.HAVE_NUMBA or kernel.signatures:
        return 0.0
    t0 = time.perf_counter()
    run6(model, replace(run, steps=1, record_every=1))
    return time.perf_counter() - t0
