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

A digital run here is ZOH at T with an ideal force sensor and the printed integral, the command
applied at the sample it is computed from, x_d held: a loop with more (a filter, a sensor delay,
an integral variant, a set-point ramp, a computation delay;
:func:`lyapforce.simulation.arm6.compiled_core_lacks6`) runs in the Python loop, which takes each
sample from :class:`lyapforce.simulation.digital.SampleController`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from lyapforce.errors import interrupted
from lyapforce.simulation import fastsim as _fs

__all__ = ["Run6", "Record6", "arm6_model", "unsupported_reason6", "pose6", "run6", "is_ready6",
           "COMPILE_WORTH_STEPS6"]

#: Integration steps of 6-joint runs that repay compiling this core (``engine="auto"``): the
#: compile took 31 s on the 2-core machine and the Python loop 1.4 ms a step (0.7× real time at
#: 1 ms), so about 22,000 steps of the Python loop pay for it; compiled, a step costs 17 µs. The
#: compiled kernel is cached on disk, so the compile is paid once per installation.
COMPILE_WORTH_STEPS6 = 25_000

Array = np.ndarray

_njit, _njit_inline, _njit_law = _fs._njit, _fs._njit_inline, _fs._njit_law
_component = _njit_law(_fs._CONTROL_LAWS.component)  # u_i of (16), on arrays
_integral = _fs._integral  # the digital loop's w + T (f_d - f), generated

#: Largest joint speed before a run is called diverged, rad/s (as the Python loop).
QD_MAX = 1.0e3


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
@_njit
def _deriv(mdl, q, qd, w, tau, held, gains, x_d, f_d, nrm, c0, k, R0T, L, ws):  # noqa: ANN001, ANN202
    """``(q̇, q̈, ẇ)`` of the closed loop (the law at this state unless ``held``) and x, f."""
    x, Jx, M, b, g = _pose6(mdl, q, qd, ws, R0T, L)
    n = q.shape[0]
    pen = nrm[0] * x[0] + nrm[1] * x[1] + nrm[2] * x[2] - c0
    f = np.zeros(6)
    if pen > 0.0:
        for a in range(3):
            f[a] = k * pen * nrm[a]
    if not held:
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
    rhs = np.empty(n)
    for j in range(n):
        s = tau[j] - b[j]
        for a in range(3):
            s -= Jx[a, j] * f[a]
        rhs[j] = s
    return _fs._solve(M, rhs), f_d - f, tau, x, f, pen


@_fs._keyed_on_laws
@_njit
def _loop6(mdl, q0, x_d, f_d, nrm, c0, k, R0T, L, gains, h, n_steps, substeps, digital, record_every):  # noqa: ANN001, ANN202
    """RK4 on ``(q, q̇, w)``, the loop of ``arm6.simulate_arm6`` step for step. The state after a
    step is measured (contact, losses, record) by the next step's first stage, which evaluates
    the dynamics there anyway; at a sample of a digital run that stage also computes the torque
    held over the period."""
    n = q0.shape[0]
    n_rec = n_steps // record_every + 2
    t_o, q_o, x_o, f_o = np.empty(n_rec), np.empty((n_rec, n)), np.empty((n_rec, 6)), np.empty((n_rec, 6))
    qd_o, w_o = np.empty((n_rec, n)), np.empty((n_rec, 6))
    ws = _fs._workspace(n)
    q, qd, w = q0.copy(), np.zeros(n), np.zeros(6)
    tau = np.zeros(n)
    rec = 0
    max_pen, losses, in_contact, diverged, done = 0.0, 0, False, False, 0
    for i in range(n_steps + 1):
        held = digital and i % substeps != 0  # at a sample (or in continuous time) the law acts
        a1, w1, tau1, x, f, pen = _deriv(mdl, q, qd, w, tau, held, gains, x_d, f_d, nrm, c0, k, R0T, L, ws)
        w_kept = w  # the integral at this state, before a sample's update (as the Python loop keeps it)
        if digital:
            w1 = np.zeros(6)  # the integral is held with the sample ...
            if not held:  # ... and updated at it, after the command (rectangle rule)
                tau = tau1
                if i < n_steps:
                    w = _integral(h * substeps, w, f_d, f)
        # the state after step i - 1: contact, losses and the kept samples
        if i > 0:
            max_pen = max(max_pen, pen)
            if pen > 0.0:
                in_contact = True
            elif in_contact:
                losses += 1
                in_contact = False
        if i == 0 or i % record_every == 0 or i == n_steps:
            t_o[rec], q_o[rec], x_o[rec], f_o[rec] = i * h, q, x, f
            qd_o[rec], w_o[rec] = qd, w_kept
            rec += 1
        if i == n_steps:
            break
        hold = digital
        v1 = qd
        a2, w2, _, _, _, _ = _deriv(mdl, q + 0.5 * h * v1, qd + 0.5 * h * a1, w + 0.5 * h * w1, tau, hold,
                                    gains, x_d, f_d, nrm, c0, k, R0T, L, ws)
        v2 = qd + 0.5 * h * a1
        a3, w3, _, _, _, _ = _deriv(mdl, q + 0.5 * h * v2, qd + 0.5 * h * a2, w + 0.5 * h * w2, tau, hold,
                                    gains, x_d, f_d, nrm, c0, k, R0T, L, ws)
        v3 = qd + 0.5 * h * a2
        a4, w4, _, _, _, _ = _deriv(mdl, q + h * v3, qd + h * a3, w + h * w3, tau, hold,
                                    gains, x_d, f_d, nrm, c0, k, R0T, L, ws)
        v4 = qd + h * a3
        q = q + h / 6 * (v1 + 2 * v2 + 2 * v3 + v4)
        qd = qd + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        if not digital:
            w = w + h / 6 * (w1 + 2 * w2 + 2 * w3 + w4)
        done = i + 1
        bad = False
        for j in range(n):
            if not (math.isfinite(q[j]) and math.isfinite(qd[j])) or abs(qd[j]) > QD_MAX:
                bad = True
        if bad:
            diverged = True
            break
    return rec, done, diverged, max_pen, losses, t_o, q_o, x_o, f_o, qd_o, w_o


@dataclass(frozen=True)
class Run6:
    """One compiled 6-joint run (:func:`run6`): start, task, plane, gains and timing.

    Parameters
    ----------
    q0 : (6,) array
        Start, at rest; the force integral starts at 0.
    x_d, f_d : (6,) arrays
        Set points ``(task.position, L·φ_d)`` (m) and ``f_dn (n_p, 0)`` (N).
    n, x0 : (3,) arrays
        The plane's normal and point.
    k : float
        Stiffness, N/m.
    R0 : (3, 3) array
        The nominal orientation R₀.
    L : float
        The length scale, m.
    gains : Gains
        k_P, k_D, k_F, k_I.
    h : float
        RK4 step, s (``T / substeps`` of a digital run).
    steps : int
        RK4 steps.
    substeps : int
        Steps per sample period of a digital run (the torque held over them).
    digital : bool
        Zero-order hold of the law's torque at each sample (else the law at every stage).
    record_every : int
        Keep every this many steps.
    """

    q0: Array
    x_d: Array
    f_d: Array
    n: Array
    x0: Array
    k: float
    R0: Array
    L: float
    gains: Any
    h: float
    steps: int
    substeps: int = 1
    digital: bool = False
    record_every: int = 10


@dataclass(frozen=True)
class Record6:
    """What a compiled 6-joint run returns: the kept samples (``qd`` the joint speeds, ``w`` the
    force integral, for V(t)) and the step-by-step counts."""

    t: Array
    q: Array
    x: Array
    f: Array
    steps_done: int
    diverged: bool
    max_penetration: float
    contact_losses: int
    qd: Array | None = None
    w: Array | None = None


def run6(model: _fs.CompiledModel, run: Run6) -> Record6:
    """The loop of :func:`lyapforce.simulation.arm6.simulate_arm6`, compiled.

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
    args = (model.arrays, np.asarray(run.q0, dtype=float), np.asarray(run.x_d, dtype=float),
            np.asarray(run.f_d, dtype=float), nrm, float(nrm @ np.asarray(run.x0, dtype=float)), float(run.k),
            np.ascontiguousarray(np.asarray(run.R0, dtype=float).T), float(run.L),
            np.array([g.kp, g.kd, g.kf, g.ki], dtype=float), float(run.h), int(run.steps), int(run.substeps),
            bool(run.digital), int(run.record_every))
    try:
        rec, done, diverged, max_pen, losses, t, q, x, f, qd, w = _loop6(*args)
    except SystemError as exc:
        if interrupted(exc):
            raise KeyboardInterrupt from None
        raise
    return Record6(t[:rec].copy(), q[:rec].copy(), x[:rec].copy(), f[:rec].copy(), int(done), bool(diverged),
                   float(max_pen), int(losses), qd[:rec].copy(), w[:rec].copy())


def is_ready6() -> bool:
    """True when the 6-joint kernel is compiled in this process or in numba's disk cache
    (:func:`lyapforce.simulation.fastsim.kernel_ready`)."""
    return _fs.kernel_ready(_loop6)
