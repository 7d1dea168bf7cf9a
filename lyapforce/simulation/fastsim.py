r"""Compiled simulation core: the closed loop of :mod:`lyapforce.simulation.simulate` in one numba loop.

Its C twin, :mod:`lyapforce.simulation.ccore` (the same loops in C99, built with the system
compiler on first use), is what ``simulate`` runs first for a 3-joint arm; this core runs when no
C compiler is found, and its kernels serve the 6-joint core (:mod:`lyapforce.simulation.fastsim6`)
and the approach runs (:mod:`lyapforce.simulation.fastapproach`). The model export and the run's
fields, which both cores read, live in :mod:`lyapforce.simulation.coremodel` (re-exported here).

The plant is the joint-space model (1) of a chain of revolute and prismatic joints,

.. math::

    B_Q(q)\ddot q + C_Q(q, \dot q)\dot q + g_Q(q) = \tau - J^T(q) f, \qquad
    f = k \max(0, n^T(x - x_0))\, n ,

built from the Pinocchio model's own parameters (joint placements, axes, link inertias,
armature, gravity), exported once by :func:`export_model`; or the analytic point model
(:class:`lyapforce.plant.robots.PointRobot`, ``B = diag(b(x))``, ``J = I``). Pinocchio stays the
source of truth: ``tests/test_fastsim.py`` compares ``B_Q``, the bias forces, ``g_Q``,
``J`` and ``J̇ q̇`` of the exported model with Pinocchio's at random states, and whole runs
with the Python path of :func:`lyapforce.simulation.simulate.simulate`.

Dynamics, in the world frame (joint ``i`` with parent ``λ``, axis ``z_i``, origin ``p_i``):

* kinematics ``R_i = R_λ S_i X_i(q_i)`` with ``S_i`` the joint placement and ``X_i`` the
  joint's own motion (a rotation about, or a translation along, its axis);
* bias forces ``b = C_Q q̇ + g_Q`` by the recursive Newton-Euler algorithm (RNEA) with
  ``q̈ = 0`` and the base accelerating at ``-g``;
* ``B_Q = Σ_b (m_b J_{v,b}^T J_{v,b} + J_{ω,b}^T I_b J_{ω,b}) + diag(armature)``, the
  kinetic-energy form with each body's centre-of-mass Jacobians (for three joints it is
  as cheap as the composite-rigid-body algorithm and shares the Jacobians with ``g_Q``);
* ``g_Q = -Σ_b m_b J_{v,b}^T g``;
* ``J`` the translational Jacobian of the operational point and ``J̇ q̇`` its acceleration at
  ``q̈ = 0`` (from the same RNEA forward pass, with the gravity offset removed).

The loops are those of ``simulate._run_digital`` (the digital loop of
:mod:`lyapforce.analysis.digital_loop` in its order: analog filter before the sampler, sensor
noise, delay line, digital filter of order 1 or 2, command, the integral variant ``always`` /
``in_contact`` / ``clamped``, computation delay, zero-order hold at ``T`` over ``substeps``
plant steps, the set-point ramp) and ``simulate._run_continuous`` (the integral a state of the ODE), with
the law (16) or full compensation (9)+(11), the unilateral plane, RK4 or semi-implicit Euler
and the same divergence test. The loops are written twice on purpose: the Python loop is the
independent reference this core is tested against. The laws are not: both loops call the
functions generated from the derivation (:func:`lyapforce.derivation.results.control_laws`), compiled here
by numba. Kernels are compiled with ``cache=True``: the compile cost (half a minute to two
minutes on a busy 2-core machine) is paid once per installation (and after each change of this
file or of the generated laws: the cache of every kernel that runs a law is keyed on the laws'
source hash, since numba does not see a change in another file); later processes load the
machine code (about 0.4 s).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from lyapforce.derivation.results import control_laws
from lyapforce.errors import interrupted
from lyapforce.simulation import coremodel as _coremodel
from lyapforce.simulation.coremodel import (  # noqa: F401 - re-exported: fastsim6, fastapproach, campaign
    _CHAIN,
    _INTEGRAL_INDEX,
    _JOINTS,
    _LAW_INDEX,
    _POINT,
    _PRISMATIC,
    _REVOLUTE,
    CompiledModel,
    CompiledRun,
    FastRecord,
    _chain_arrays,
    _chain_of,
    _ramp,
    _ramp_of,
    _record,
    chain_model,
    export_model,
)

__all__ = [
    "CompiledRun",
    "CompiledModel",
    "FastRecord",
    "export_model",
    "chain_model",
    "chain_reason",
    "unsupported_reason",
    "dynamics",
    "run",
    "warm_up",
    "ensure_loaded",
    "kernel_ready",
]

#: The laws (16) and (9)+(11), generated from the derivation (plain Python functions).
_CONTROL_LAWS = control_laws()


def _kernel_key() -> str:
    """SHA-256 of the generated laws' source hash and the source of every module whose
    compiled kernels inline this module's helpers (this one, ``fastsim6``, ``fastapproach``)."""
    import hashlib
    from pathlib import Path

    h = hashlib.sha256(_CONTROL_LAWS.source_hash.encode())
    here = Path(__file__).resolve().parent
    for name in ("fastsim.py", "fastsim6.py", "fastapproach.py"):
        path = here / name
        h.update(name.encode() + (path.read_bytes() if path.is_file() else b""))
    return h.hexdigest()


#: The last element of every compiled kernel's cache key (:class:`_LawKeyedCache`).
_KERNEL_KEY = _kernel_key()

try:  # numba is a core dependency; this only keeps the module importable without it.
    import numba
    from numba.core.caching import FunctionCache

    _njit = numba.njit(cache=True, nogil=True, error_model="numpy")
    # Small helpers the loops share, inlined into them (as calls they cost the loops 1-3 %).
    _njit_inline = numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
    # The generated laws, inlined into the kernels (not cached themselves: the shipped module
    # is loaded from its verified text, and the kernels' cache holds their code).
    _njit_law = numba.njit(nogil=True, error_model="numpy", inline="always")
    HAVE_NUMBA = True

    class _LawKeyedCache(FunctionCache):
        """numba's function cache with :data:`_KERNEL_KEY` in every key.

        numba keys a cached function on its own file only; a kernel that inlines a law from
        the generated module, or a helper of this module (the 6-joint and approach kernels
        inline ``_chain``, ``_sense``, ``_integrate`` …), would otherwise load the machine code
        of an older law or helper.
        """

        def _index_key(self, sig, codegen):  # noqa: ANN001, ANN202 - numba's signature
            return (*super()._index_key(sig, codegen), _KERNEL_KEY)

except ImportError:  # pragma: no cover - numba is a core dependency
    HAVE_NUMBA = False

    def _njit(fn):  # type: ignore[no-redef]
        return fn

    _njit_inline = _njit_law = _njit


def _keyed_on_laws(kernel: Any) -> Any:
    """Key ``kernel``'s disk cache on the laws' source hash (:class:`_LawKeyedCache`)."""
    if HAVE_NUMBA:
        kernel._cache = _LawKeyedCache(kernel.py_func)
    return kernel


Array = np.ndarray


def unsupported_reason(robot: Any) -> str | None:
    """Why the numba core cannot run ``robot`` (None when it can): numba missing, or
    :func:`lyapforce.simulation.coremodel.unsupported_reason`.

    Parameters
    ----------
    robot : Robot
        The arm model of the run.
    """
    if not HAVE_NUMBA:  # pragma: no cover - numba is a core dependency
        return "numba is not installed"
    return _coremodel.unsupported_reason(robot)


def chain_reason(m: Any) -> str | None:
    """Why the kernels cannot run the Pinocchio chain ``m`` (numba missing, or
    :func:`lyapforce.simulation.coremodel.chain_reason`), or None.

    Parameters
    ----------
    m : pinocchio.Model
    """
    if not HAVE_NUMBA:  # pragma: no cover - numba is a core dependency
        return "numba is not installed"
    return _coremodel.chain_reason(m)


# --------------------------------------------------------------------------- small algebra
@_njit
def _cross(a: Array, b: Array) -> Array:
    out = np.empty(3)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


@_njit
def _dot(a: Array, b: Array) -> float:
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


@_njit
def _mv(A: Array, v: Array) -> Array:
    """``A v`` (loops: BLAS calls on 3×3 operands cost more than the arithmetic)."""
    out = np.zeros(A.shape[0])
    for i in range(A.shape[0]):
        for j in range(A.shape[1]):
            out[i] += A[i, j] * v[j]
    return out


@_njit
def _mtv(A: Array, v: Array) -> Array:
    """``A^T v`` (summed in the same order as a loop over the rows of ``A``)."""
    return _mv(A.T, v)


@_njit
def _mm(A: Array, B: Array) -> Array:
    """``A B``."""
    out = np.zeros((A.shape[0], B.shape[1]))
    for i in range(A.shape[0]):
        for k in range(A.shape[1]):
            a = A[i, k]
            for j in range(B.shape[1]):
                out[i, j] += a * B[k, j]
    return out


@_njit
def _rirt(R: Array, inertia: Array) -> Array:
    """``R I R^T``: a body's rotational inertia in the world frame."""
    RI = _mm(R, inertia)
    out = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            for k in range(3):
                out[i, j] += RI[i, k] * R[j, k]
    return out


@_njit
def _solve(A: Array, b: Array) -> Array:
    """``A^{-1} b`` by Gaussian elimination with partial pivoting (small dense ``A``)."""
    return _solve_in(A.copy(), b.copy())


@_njit
def _solve_in(M: Array, x: Array) -> Array:
    """``M^{-1} x`` in place: ``M`` is overwritten, ``x`` becomes the solution."""
    n = x.shape[0]
    for c in range(n):
        p = c
        for r in range(c + 1, n):
            if abs(M[r, c]) > abs(M[p, c]):
                p = r
        if p != c:
            for j in range(n):
                M[c, j], M[p, j] = M[p, j], M[c, j]
            x[c], x[p] = x[p], x[c]
        for r in range(c + 1, n):
            fct = M[r, c] / M[c, c]
            for j in range(c, n):
                M[r, j] -= fct * M[c, j]
            x[r] -= fct * x[c]
    for c in range(n - 1, -1, -1):
        s = x[c]
        for j in range(c + 1, n):
            s -= M[c, j] * x[j]
        x[c] = s / M[c, c]
    return x


@_njit
def _rotation(a: Array, angle: float, R: Array) -> Array:
    """Rotation by ``angle`` about the unit axis ``a`` (Rodrigues), written into ``R``."""
    c, s = np.cos(angle), np.sin(angle)
    v = 1.0 - c
    R[0, 0] = c + a[0] * a[0] * v
    R[1, 1] = c + a[1] * a[1] * v
    R[2, 2] = c + a[2] * a[2] * v
    R[0, 1] = a[0] * a[1] * v - a[2] * s
    R[1, 0] = a[0] * a[1] * v + a[2] * s
    R[0, 2] = a[0] * a[2] * v + a[1] * s
    R[2, 0] = a[0] * a[2] * v - a[1] * s
    R[1, 2] = a[1] * a[2] * v - a[0] * s
    R[2, 1] = a[1] * a[2] * v + a[0] * s
    return R


# --------------------------------------------------------------------------- dynamics
@_njit
def _rigid(out: Array, a0: Array, wd: Array, w: Array, r: Array) -> None:
    """``out = a0 + ω̇ × r + ω × (ω × r)``: acceleration of a point of a rigid body."""
    c0 = w[1] * r[2] - w[2] * r[1]
    c1 = w[2] * r[0] - w[0] * r[2]
    c2 = w[0] * r[1] - w[1] * r[0]
    out[0] = a0[0] + wd[1] * r[2] - wd[2] * r[1] + w[1] * c2 - w[2] * c1
    out[1] = a0[1] + wd[2] * r[0] - wd[0] * r[2] + w[2] * c0 - w[0] * c2
    out[2] = a0[2] + wd[0] * r[1] - wd[1] * r[0] + w[0] * c1 - w[1] * c0


@_njit
def _workspace(n: int):  # noqa: ANN202 - numba tuple
    """Work arrays of :func:`_chain` for ``n`` joints, allocated once per run.

    Placements, velocities and accelerations have ``n + 1`` rows: row 0 is the base.
    """
    return (np.empty((n + 1, 3, 3)), np.empty((n + 1, 3)), np.empty((n, 3)), np.empty((n + 1, 3)),
            np.empty((n + 1, 3)), np.empty((n + 1, 3)), np.empty((n, 3)), np.empty((n, 3, 3)),
            np.empty((3, 3)), np.empty((3, 3)), np.empty(3), np.empty((n, 3)), np.empty((n, 3)),
            np.empty(n), np.empty(3), np.empty((n, n)), np.empty(n), np.empty((3, n)),
            np.empty((3, n)), np.empty((3, n)), np.empty(3), np.empty((3, n)), np.empty(3),
            np.empty((n, n)))


@_njit
def _chain(mdl, q: Array, qd: Array, ws):  # noqa: ANN001, ANN202 - numba tuple
    """``(x, J, J̇q̇, B_Q, b, g_Q)`` of a chain at ``(q, q̇)``, see the module docstring.

    Written with scalar loops into the work arrays ``ws`` (:func:`_workspace`), which also
    hold the results: allocating the small temporaries of vector expressions, or even
    taking views of rows, costs more than the arithmetic.
    """
    ints, anc, axis, rot, trans = mdl[0], mdl[1], mdl[2], mdl[3], mdl[4]
    mass, com, inertia, armature, frame, grav = mdl[5], mdl[6], mdl[7], mdl[8], mdl[9], mdl[10]
    n = ints.shape[0]
    # R, p, w, wd, acc: row 0 the base, row i + 1 joint i
    R, p, z, w, wd, acc, c, Iw = ws[0], ws[1], ws[2], ws[3], ws[4], ws[5], ws[6], ws[7]
    RS, X, r = ws[8], ws[9], ws[10]
    for a in range(3):
        for b_ in range(3):
            R[0, a, b_] = 1.0 if a == b_ else 0.0
        p[0, a] = 0.0
        w[0, a] = 0.0
        wd[0, a] = 0.0
        acc[0, a] = -grav[a]
    # forward pass: placements, axes, velocities and accelerations at q̈ = 0, base at -g
    for i in range(n):
        lam, kind, vi = ints[i, 0] + 1, ints[i, 1], ints[i, 2]
        k = i + 1
        for a in range(3):
            for b_ in range(3):
                RS[a, b_] = R[lam, a, 0] * rot[i, 0, b_] + R[lam, a, 1] * rot[i, 1, b_] + R[lam, a, 2] * rot[i, 2, b_]
        for a in range(3):
            z[i, a] = RS[a, 0] * axis[i, 0] + RS[a, 1] * axis[i, 1] + RS[a, 2] * axis[i, 2]
            p[k, a] = p[lam, a] + R[lam, a, 0] * trans[i, 0] + R[lam, a, 1] * trans[i, 1] + R[lam, a, 2] * trans[i, 2]
        qi, qdi = q[vi], qd[vi]
        if kind == 0:
            _rotation(axis[i], qi, X)
            for a in range(3):
                for b_ in range(3):
                    R[k, a, b_] = RS[a, 0] * X[0, b_] + RS[a, 1] * X[1, b_] + RS[a, 2] * X[2, b_]
        else:
            for a in range(3):
                p[k, a] += z[i, a] * qi
                for b_ in range(3):
                    R[k, a, b_] = RS[a, b_]
        r0, r1, r2 = p[k, 0] - p[lam, 0], p[k, 1] - p[lam, 1], p[k, 2] - p[lam, 2]
        w0, w1, w2 = w[lam, 0], w[lam, 1], w[lam, 2]
        e0, e1, e2 = wd[lam, 0], wd[lam, 1], wd[lam, 2]
        c0 = w1 * r2 - w2 * r1  # ω_λ × r
        c1 = w2 * r0 - w0 * r2
        c2 = w0 * r1 - w1 * r0
        acc[k, 0] = acc[lam, 0] + e1 * r2 - e2 * r1 + w1 * c2 - w2 * c1
        acc[k, 1] = acc[lam, 1] + e2 * r0 - e0 * r2 + w2 * c0 - w0 * c2
        acc[k, 2] = acc[lam, 2] + e0 * r1 - e1 * r0 + w0 * c1 - w1 * c0
        zq0, zq1, zq2 = z[i, 0] * qdi, z[i, 1] * qdi, z[i, 2] * qdi
        cx0 = w1 * zq2 - w2 * zq1  # ω_λ × z_i q̇_i
        cx1 = w2 * zq0 - w0 * zq2
        cx2 = w0 * zq1 - w1 * zq0
        if kind == 0:
            w[k, 0], w[k, 1], w[k, 2] = w0 + zq0, w1 + zq1, w2 + zq2
            wd[k, 0], wd[k, 1], wd[k, 2] = e0 + cx0, e1 + cx1, e2 + cx2
        else:
            w[k, 0], w[k, 1], w[k, 2] = w0, w1, w2
            wd[k, 0], wd[k, 1], wd[k, 2] = e0, e1, e2
            acc[k, 0] += 2.0 * cx0
            acc[k, 1] += 2.0 * cx1
            acc[k, 2] += 2.0 * cx2
        for a in range(3):
            c[i, a] = p[k, a] + R[k, a, 0] * com[i, 0] + R[k, a, 1] * com[i, 1] + R[k, a, 2] * com[i, 2]
            for b_ in range(3):  # X = R I (scratch), then Iw = R I R^T
                X[a, b_] = (R[k, a, 0] * inertia[i, 0, b_] + R[k, a, 1] * inertia[i, 1, b_]
                            + R[k, a, 2] * inertia[i, 2, b_])
        for a in range(3):
            for b_ in range(3):
                Iw[i, a, b_] = X[a, 0] * R[k, b_, 0] + X[a, 1] * R[k, b_, 1] + X[a, 2] * R[k, b_, 2]
    # backward pass (RNEA): forces and moments about the joint origins, then b = C_Q q̇ + g_Q
    f, mom, b = ws[11], ws[12], ws[13]
    for i in range(n):
        for a in range(3):
            f[i, a] = 0.0
            mom[i, a] = 0.0
    for i in range(n - 1, -1, -1):
        k = i + 1
        r0, r1, r2 = c[i, 0] - p[k, 0], c[i, 1] - p[k, 1], c[i, 2] - p[k, 2]
        w0, w1, w2 = w[k, 0], w[k, 1], w[k, 2]
        e0, e1, e2 = wd[k, 0], wd[k, 1], wd[k, 2]
        c0 = w1 * r2 - w2 * r1
        c1 = w2 * r0 - w0 * r2
        c2 = w0 * r1 - w1 * r0
        mi = mass[i]
        F0 = mi * (acc[k, 0] + e1 * r2 - e2 * r1 + w1 * c2 - w2 * c1)
        F1 = mi * (acc[k, 1] + e2 * r0 - e0 * r2 + w2 * c0 - w0 * c2)
        F2 = mi * (acc[k, 2] + e0 * r1 - e1 * r0 + w0 * c1 - w1 * c0)
        I00, I01, I02 = Iw[i, 0, 0], Iw[i, 0, 1], Iw[i, 0, 2]
        I10, I11, I12 = Iw[i, 1, 0], Iw[i, 1, 1], Iw[i, 1, 2]
        I20, I21, I22 = Iw[i, 2, 0], Iw[i, 2, 1], Iw[i, 2, 2]
        h0 = I00 * w0 + I01 * w1 + I02 * w2  # I ω
        h1 = I10 * w0 + I11 * w1 + I12 * w2
        h2 = I20 * w0 + I21 * w1 + I22 * w2
        f[i, 0] += F0
        f[i, 1] += F1
        f[i, 2] += F2
        # N = I ω̇ + ω × I ω, plus r × F to move it to the joint origin
        mom[i, 0] += I00 * e0 + I01 * e1 + I02 * e2 + w1 * h2 - w2 * h1 + r1 * F2 - r2 * F1
        mom[i, 1] += I10 * e0 + I11 * e1 + I12 * e2 + w2 * h0 - w0 * h2 + r2 * F0 - r0 * F2
        mom[i, 2] += I20 * e0 + I21 * e1 + I22 * e2 + w0 * h1 - w1 * h0 + r0 * F1 - r1 * F0
        vi = ints[i, 2]
        if ints[i, 1] == 0:
            b[vi] = z[i, 0] * mom[i, 0] + z[i, 1] * mom[i, 1] + z[i, 2] * mom[i, 2]
        else:
            b[vi] = z[i, 0] * f[i, 0] + z[i, 1] * f[i, 1] + z[i, 2] * f[i, 2]
        lam = ints[i, 0]
        if lam >= 0:
            d0, d1, d2 = p[k, 0] - p[lam + 1, 0], p[k, 1] - p[lam + 1, 1], p[k, 2] - p[lam + 1, 2]
            fi0, fi1, fi2 = f[i, 0], f[i, 1], f[i, 2]
            f[lam, 0] += fi0
            f[lam, 1] += fi1
            f[lam, 2] += fi2
            mom[lam, 0] += mom[i, 0] + d1 * fi2 - d2 * fi1
            mom[lam, 1] += mom[i, 1] + d2 * fi0 - d0 * fi2
            mom[lam, 2] += mom[i, 2] + d0 * fi1 - d1 * fi0
    # B_Q and g_Q from the bodies' centre-of-mass Jacobians
    M, g, Jv, Jw, IJw = ws[15], ws[16], ws[17], ws[18], ws[19]
    for j in range(n):
        g[j] = 0.0
        for m in range(n):
            M[j, m] = 0.0
    for bd in range(n):
        for j in range(n):
            vj = ints[j, 2]
            for a in range(3):
                Jv[a, vj] = 0.0
                Jw[a, vj] = 0.0
            if anc[bd, j] == 1:
                if ints[j, 1] == 0:
                    r0, r1, r2 = c[bd, 0] - p[j + 1, 0], c[bd, 1] - p[j + 1, 1], c[bd, 2] - p[j + 1, 2]
                    Jv[0, vj] = z[j, 1] * r2 - z[j, 2] * r1
                    Jv[1, vj] = z[j, 2] * r0 - z[j, 0] * r2
                    Jv[2, vj] = z[j, 0] * r1 - z[j, 1] * r0
                    for a in range(3):
                        Jw[a, vj] = z[j, a]
                else:
                    for a in range(3):
                        Jv[a, vj] = z[j, a]
        for a in range(3):
            for j in range(n):
                IJw[a, j] = Iw[bd, a, 0] * Jw[0, j] + Iw[bd, a, 1] * Jw[1, j] + Iw[bd, a, 2] * Jw[2, j]
        mb = mass[bd]
        for j in range(n):
            g[j] -= mb * (Jv[0, j] * grav[0] + Jv[1, j] * grav[1] + Jv[2, j] * grav[2])
            for m in range(n):
                s = 0.0
                for a in range(3):
                    s += mb * Jv[a, j] * Jv[a, m] + Jw[a, j] * IJw[a, m]
                M[j, m] += s
    for i in range(n):
        M[ints[i, 2], ints[i, 2]] += armature[i]
    # the operational point: x, J and J̇ q̇ (its acceleration at q̈ = 0, gravity offset removed)
    jf = int(frame[0]) + 1
    x, J, jdqd = ws[20], ws[21], ws[22]
    for a in range(3):
        x[a] = p[jf, a] + R[jf, a, 0] * frame[1] + R[jf, a, 1] * frame[2] + R[jf, a, 2] * frame[3]
        for j in range(n):
            J[a, j] = 0.0
    for j in range(n):
        if anc[jf - 1, j] == 1:
            vj = ints[j, 2]
            if ints[j, 1] == 0:
                r0, r1, r2 = x[0] - p[j + 1, 0], x[1] - p[j + 1, 1], x[2] - p[j + 1, 2]
                J[0, vj] = z[j, 1] * r2 - z[j, 2] * r1
                J[1, vj] = z[j, 2] * r0 - z[j, 0] * r2
                J[2, vj] = z[j, 0] * r1 - z[j, 1] * r0
            else:
                for a in range(3):
                    J[a, vj] = z[j, a]
    for a in range(3):
        r[a] = x[a] - p[jf, a]
    _rigid(jdqd, acc[jf], wd[jf], w[jf], r)
    for a in range(3):
        jdqd[a] += grav[a]
    return x, J, jdqd, M, b, g


@_njit
def _point(mdl, q: Array, qd: Array, ws):  # noqa: ANN001, ANN202 - numba tuple
    """``(x, J, J̇q̇, B_Q, b, g_Q)`` of the point model: ``B = diag(b(x))``, Christoffel ``C``."""
    grav, masses, weights, center = mdl[10], mdl[11], mdl[12], mdl[13]
    d = q - center
    bdiag = masses + _mv(weights, d * d)
    G = 2.0 * weights * d.reshape(1, 3)  # G[j, i] = ∂b_j/∂x_i
    C = 0.5 * np.diag(_mv(G, qd)) + 0.5 * G * qd.reshape(3, 1) - 0.5 * G.T * qd.reshape(1, 3)
    g = grav.copy()
    return q.copy(), np.eye(3), np.zeros(3), np.diag(bdiag), _mv(C, qd) + g, g


@_njit
def _dyn(mdl, q: Array, qd: Array, ws):  # noqa: ANN001, ANN202 - numba tuple
    """``(x, J, J̇q̇, B_Q, b, g_Q)``; for a chain the arrays are views into ``ws``."""
    if mdl[14] == 0:
        return _chain(mdl, q, qd, ws)
    return _point(mdl, q, qd, ws)


def dynamics(model: CompiledModel, q: Array, qd: Array) -> dict[str, Array]:
    """The compiled model's quantities at ``(q, q̇)`` (for tests and peers).

    Parameters
    ----------
    model : CompiledModel
        From :func:`export_model`.
    q, qd : (n,) arrays
        Joint positions and velocities.

    Returns
    -------
    dict
        ``x`` (3,), ``J`` (3, n), ``Jdot_qd`` = ``J̇ q̇`` (3,), ``B_Q`` (n, n), ``bias`` =
        ``C_Q q̇ + g_Q`` (n,), ``gravity`` = ``g_Q`` (n,).
    """
    q = np.asarray(q, dtype=float)
    out = _call(_dyn, model.arrays, q, np.asarray(qd, dtype=float), _workspace(q.shape[0]))
    return dict(zip(("x", "J", "Jdot_qd", "B_Q", "bias", "gravity"), [a.copy() for a in out],
                    strict=True))


def _call(kernel: Any, *args: Any) -> Any:
    """Call a compiled kernel; a Ctrl-C during the call is re-raised as ``KeyboardInterrupt``.

    numba calls back into Python to load its cached code and to build exceptions; a SIGINT
    landing there surfaces as a ``SystemError`` caused by the interrupt, which is not an
    error of the run (:func:`lyapforce.errors.interrupted`).
    """
    try:
        return kernel(*args)
    except SystemError as exc:
        if interrupted(exc):
            raise KeyboardInterrupt from None
        raise


# --------------------------------------------------------------------------- law and loops
_law_16 = _njit_law(_CONTROL_LAWS.paper)
_law_9 = _njit_law(_CONTROL_LAWS.full)
_integral = _njit_law(_CONTROL_LAWS.integral)  # w + T (f_d - m), per component (arrays broadcast)


@_keyed_on_laws
@_njit
def _law(law: int, gains: Array, f_d: Array, m_d: float, x: Array, J: Array, xdot: Array,
         fm: Array, integral: Array, x_d: Array, jdqd: Array, M: Array, b: Array, g: Array) -> Array:
    """The joint torque of the law (16) (``law == 0``) or of (9)+(11): the generated functions."""
    kp, kd, kf, ki = gains[0], gains[1], gains[2], gains[3]
    if law == 0:
        t = _law_16(kp, kd, kf, ki, x, xdot, x_d, f_d, fm, integral, J, g)
    else:
        t = _law_9(kp, kd, kf, ki, m_d, x, xdot, x_d, f_d, fm, integral, J, M, b, jdqd)
    tau = np.empty(3)
    tau[0], tau[1], tau[2] = t[0], t[1], t[2]
    return tau


@_njit_inline
def _contact(nrm: Array, x: Array, c0: float, k: float) -> tuple[float, Array]:
    """Penetration ``δ = nᵀx − nᵀx₀`` and the plane's force ``f = k δ n`` of (6)/(8) (zero off
    the plane), as ``simulate._sense`` measures them."""
    delta = _dot(nrm, x) - c0
    return delta, (k * delta) * nrm if delta > 0.0 else np.zeros(3)


@_njit_inline
def _inside(x: Array, xdot: Array, x_inf: Array, r2: float, v2max: float) -> bool:
    """The divergence test of ``simulate._Record.diverges`` passes (False for NaN too)."""
    ex = x - x_inf
    return _dot(ex, ex) < r2 and _dot(xdot, xdot) < v2max


@_njit
def _accel(mdl, q: Array, qd: Array, tau: Array, nrm: Array, c0: float, k: float, ws) -> Array:  # noqa: ANN001
    """Joint accelerations of the plant with the plane's force, eq. (1)."""
    return _accel_force(mdl, q, qd, tau, nrm, c0, k, ws)[0]


@_njit
def _accel_force(mdl, q: Array, qd: Array, tau: Array, nrm: Array, c0: float, k: float, ws):  # noqa: ANN001, ANN202
    """Joint accelerations of (1) and the plane's force ``f = k δ n`` at ``q``."""
    x, J, jdqd, M, b, g = _dyn(mdl, q, qd, ws)
    n = b.shape[0]
    Mw = ws[23]
    rhs = np.empty(n)
    kd = k * (_dot(nrm, x) - c0)
    for i in range(n):
        rhs[i] = tau[i] - b[i]
        if kd > 0.0:
            rhs[i] -= kd * (J[0, i] * nrm[0] + J[1, i] * nrm[1] + J[2, i] * nrm[2])
        for j in range(n):
            Mw[i, j] = M[i, j]
    f = kd * nrm if kd > 0.0 else np.zeros(3)
    return _solve_in(Mw, rhs), f


@_njit
def _rk4_hold(mdl, q, qd, a1, tau, h, nrm, c0, k, wk, stage) -> None:  # noqa: ANN001
    """One classical RK4 step of the plant with ``tau`` held, updating ``q, q̇`` in place.

    ``v1 = q̇, v2 = q̇ + h/2 a1, v3 = q̇ + h/2 a2, v4 = q̇ + h a3`` with ``a_i`` the
    accelerations at ``(q + c_i h v_{i-1}, v_i)``, as ``simulate._run_digital`` writes it.
    """
    nv = q.shape[0]
    qs, v2, v3, v4 = stage[0], stage[1], stage[2], stage[3]
    for j in range(nv):
        v2[j] = qd[j] + (0.5 * h) * a1[j]
        qs[j] = q[j] + (0.5 * h) * qd[j]
    a2 = _accel(mdl, qs, v2, tau, nrm, c0, k, wk)
    for j in range(nv):
        v3[j] = qd[j] + (0.5 * h) * a2[j]
        qs[j] = q[j] + (0.5 * h) * v2[j]
    a3 = _accel(mdl, qs, v3, tau, nrm, c0, k, wk)
    for j in range(nv):
        v4[j] = qd[j] + h * a3[j]
        qs[j] = q[j] + h * v3[j]
    a4 = _accel(mdl, qs, v4, tau, nrm, c0, k, wk)
    for j in range(nv):
        q[j] = q[j] + (h / 6.0) * (qd[j] + 2.0 * (v2[j] + v3[j]) + v4[j])
        qd[j] = qd[j] + (h / 6.0) * (a1[j] + 2.0 * (a2[j] + a3[j]) + a4[j])


@_njit_inline
def _setpoint(t: float, xd0: Array, xd1: Array, ramp) -> Array:  # noqa: ANN001
    """x_d at ``t`` of a ramped set point (``simulate._Setup.setpoint``, the same operations).

    ``ramp = (t_switch, speed, start, direction, length)``: before ``t_switch`` x_d0; then
    ``start + min(1, speed (t - t_switch) / length) direction`` (x_d1 when ``length`` is 0).
    """
    t_sw, speed, start, direction, length = ramp
    if t < t_sw - 1e-12:
        return xd0
    if length == 0.0:
        return xd1
    return start + min(1.0, speed * (t - t_sw) / length) * direction


@_njit
def _analog_hold(mdl, q, qd, Xa, tau, h, substeps, Af, bf, nrm, c0, k, wk):  # noqa: ANN001, ANN202
    """One held period of the plant with the analog force filter alongside, RK4
    (``simulate._analog_period``): the filter ``Ẋ = A_f X + b_f fᵀ`` takes every stage's force."""
    na = Af.shape[0]
    for _ in range(substeps):
        a1, f1 = _accel_force(mdl, q, qd, tau, nrm, c0, k, wk)
        x1 = _affine_columns(Af, bf, Xa, f1, na)
        v2 = qd + (0.5 * h) * a1
        a2, f2 = _accel_force(mdl, q + (0.5 * h) * qd, v2, tau, nrm, c0, k, wk)
        x2 = _affine_columns(Af, bf, Xa + (0.5 * h) * x1, f2, na)
        v3 = qd + (0.5 * h) * a2
        a3, f3 = _accel_force(mdl, q + (0.5 * h) * v2, v3, tau, nrm, c0, k, wk)
        x3 = _affine_columns(Af, bf, Xa + (0.5 * h) * x2, f3, na)
        v4 = qd + h * a3
        a4, f4 = _accel_force(mdl, q + h * v3, v4, tau, nrm, c0, k, wk)
        x4 = _affine_columns(Af, bf, Xa + h * x3, f4, na)
        q = q + (h / 6.0) * (qd + 2.0 * (v2 + v3) + v4)
        qd = qd + (h / 6.0) * (a1 + 2.0 * (a2 + a3) + a4)
        Xa = Xa + (h / 6.0) * (x1 + 2.0 * (x2 + x3) + x4)
    return q, qd, Xa


@_njit_inline
def _affine_columns(Af: Array, bf: Array, X: Array, f: Array, na: int) -> Array:
    """``A X + b fᵀ`` (one column per force component): the analog filter's rate and the
    digital filter's update."""
    out = np.zeros((na, 3))
    for r in range(na):
        for c in range(3):
            s = 0.0
            for j in range(na):
                s += Af[r, j] * X[j, c]
            out[r, c] = s + bf[r] * f[c]
    return out


@_njit_inline
def _row_times(c: Array, X: Array) -> Array:
    """``c X`` for a row ``c`` (the filter's output, one value per force component)."""
    out = np.zeros(3)
    for j in range(c.shape[0]):
        for i in range(3):
            out[i] += c[j] * X[j, i]
    return out


@_njit_inline
def _sense(first: bool, f: Array, noise: Array, chain, Xa: Array, line: Array, head: int, Xd: Array):  # noqa: ANN001, ANN202
    """Steps 1-3 of one sample (:meth:`lyapforce.simulation.digital.SampleController.sense`):
    the measured force from the contact force ``f``, with the chain's state updated.

    ``chain`` is :func:`_chain_of`'s tuple; ``Xa`` the analog filter's state (its first row set
    to ``f`` at the ``first`` sample: at rest), ``line`` the delay line (a ring buffer read and
    written at ``head``, filled with the first sample), ``Xd`` the digital filter's state;
    ``noise`` the sample's noise (no entries: none). Returns ``(m, head, Xd)``.
    """
    delay, Pf, gf, cf, xrest, Af, _, ca = chain
    nf, na = Pf.shape[0], Af.shape[0]
    # 1. sense: the contact force, or the analog filter's output (at rest on the first force)
    if na > 0:
        if first:
            Xa[0] = f
        fm = _row_times(ca, Xa)
    else:
        fm = f
    if noise.shape[0] > 0:
        fm = fm + noise
    # 2. delay line (before the first sample it holds the first sample)
    if delay > 0:
        if first:
            for j in range(delay):
                line[j] = fm
        out = line[head].copy()
        line[head] = fm
        head = (head + 1) % delay
        fm = out
    # 3. digital filter, updated with the current sample and read after the update
    if nf > 0:
        if first:  # at rest: the steady state of the first sample
            for r in range(nf):
                Xd[r] = xrest[r] * fm
        Xd = _affine_columns(Pf, gf, Xd, fm, nf)  # Φ_f X + Γ_f mᵀ
        fm = _row_times(cf, Xd)
    return fm, head, Xd


@_njit_inline
def _integrate(ctrl, T: float, integral: Array, f_d: Array, fm: Array, nrm: Array) -> Array:  # noqa: ANN001
    """Step 5 of one sample (:meth:`lyapforce.simulation.digital.SampleController.integrate`):
    ``σ_{j+1}`` by the generated rectangle rule :data:`_integral`, as ``ctrl``'s variant says
    (0 always; 1 in_contact: only when ``nᵀm`` exceeds the threshold; 2 clamped: then scaled back
    to ``‖σ‖ <= limit``). ``nrm`` may be shorter than ``fm`` (``n_p`` of ``n = (n_p, 0)``)."""
    variant, threshold, limit = ctrl[0], ctrl[1], ctrl[2]
    if variant == 1 and not _dot(nrm, fm) > threshold:
        return integral
    integral = _integral(T, integral, f_d, fm)
    if variant == 2:  # clamped: anti-windup, ||integral|| <= limit
        norm = np.sqrt(_dot(integral, integral))
        if norm > limit:
            integral = integral * (limit / norm)
    return integral


@_keyed_on_laws
@_njit
def _digital(mdl, q0, qd0, integral0, xd0, xd1, i_switch, nrm, c0, k, f_d, x_inf, T, substeps,  # noqa: ANN001, ANN202
             steps, rk4, law, gains, md, noise, r2, v2max, chain, ctrl, ramp):
    """The loop of ``simulate._run_digital``, step for step (see its numbered comments).

    ``chain = (delay, Φ_f, Γ_f, C_f, x_rest, A_a, b_a, C_a)``: the sensor's delay in samples,
    the digital filter (no rows: none; ``x_rest`` its state at rest per unit input) and the
    analog filter (no rows: none). ``ctrl = (variant, threshold, limit, late)``: the integral
    (0 always, 1 in_contact, 2 clamped), the in_contact threshold (N), the clamp (N s) and the
    one-sample computation delay. ``ramp``: see :func:`_setpoint` (speed <= 0: a step at
    ``i_switch``).
    """
    delay, Pf, _, _, _, Af, bfa, _ = chain
    late = ctrl[3]
    ramped = ramp[1] > 0.0
    nf, na = Pf.shape[0], Af.shape[0]
    nv = q0.shape[0]
    N = steps + 1
    t_o = np.empty(N)
    q_o, qd_o, tau_o = np.empty((N, nv)), np.empty((N, nv)), np.empty((N, nv))
    x_o, xdot_o, f_o, fm_o = np.empty((N, 3)), np.empty((N, 3)), np.empty((N, 3)), np.empty((N, 3))
    J_o, int_o, xd_o = np.empty((N, 3, nv)), np.empty((N, 3)), np.empty((N, 3))
    q, qd, integral = q0.copy(), qd0.copy(), integral0.copy()
    x_d = xd0 if i_switch > 0 else xd1
    line = np.zeros((max(delay, 1), 3))  # the delay line, a ring buffer of d samples
    head = 0
    Xd = np.zeros((nf, 3))
    Xa = np.zeros((na, 3))
    tau_held = np.zeros(nv)
    h = T / substeps
    has_noise = noise.shape[0] > 0
    no_noise = np.zeros(0)
    count, diverged = 0, False
    x_div, xdot_div = np.zeros(3), np.zeros(3)
    ws, wk = _workspace(nv), _workspace(nv)  # the sample's and the stages' work arrays
    stage = np.empty((4, nv))
    for i in range(steps + 1):
        t = i * T
        if ramped:
            x_d = _setpoint(t, xd0, xd1, ramp)
        elif i == i_switch:
            x_d = xd1
        x, J, jdqd, M, b, g = _dyn(mdl, q, qd, ws)
        xdot = _mv(J, qd)
        delta, f = _contact(nrm, x, c0, k)
        if not _inside(x, xdot, x_inf, r2, v2max):
            diverged, x_div, xdot_div = True, x.copy(), xdot
            break
        # 1-3. sense, delay line, digital filter
        fm, head, Xd = _sense(i == 0, f, noise[i] if has_noise else no_noise, chain, Xa, line, head, Xd)
        # 4. command from the integral before its update
        tau = _law(law, gains, f_d, md, x, J, xdot, fm, integral, x_d, jdqd, M, b, g)
        t_o[i] = t
        q_o[i], qd_o[i], x_o[i], J_o[i], xdot_o[i] = q, qd, x, J, xdot
        f_o[i], fm_o[i], tau_o[i], int_o[i], xd_o[i] = f, fm, tau, integral, x_d
        count = i + 1
        if i == steps:
            break
        # 5. integral update (rectangle rule, held with the sample), as the variant says
        integral = _integrate(ctrl, T, integral, f_d, fm, nrm)
        # 6. computation delay: hold the previous sample's command (the first's on the first)
        if late:
            if i == 0:
                tau_held[:] = tau
            tau, tau_held = tau_held, tau
        # 7. the plant over one period with tau held (zero-order hold)
        if na > 0:
            q, qd, Xa = _analog_hold(mdl, q, qd, Xa, tau, h, substeps, Af, bfa, nrm, c0, k, wk)
            continue
        for s in range(substeps):
            if s == 0:  # first stage at the sample: reuse the measured kinematics
                a1 = _solve(M, (tau - _mtv(J, f) if delta > 0.0 else tau) - b)
            else:
                a1 = _accel(mdl, q, qd, tau, nrm, c0, k, wk)
            if rk4:
                _rk4_hold(mdl, q, qd, a1, tau, h, nrm, c0, k, wk, stage)
            else:
                for j in range(nv):
                    qd[j] += h * a1[j]
                    q[j] += h * qd[j]
    return (count, diverged, x_div, xdot_div, t_o, q_o, qd_o, x_o, J_o, xdot_o, f_o, fm_o,
            tau_o, int_o, xd_o)


@_keyed_on_laws
@_njit
def _cont_deriv(mdl, q, qd, integral, x_d, nrm, c0, k, f_d, law, gains, md, ws, gate):  # noqa: ANN001, ANN202
    x, J, jdqd, M, b, g = _dyn(mdl, q, qd, ws)
    _, f = _contact(nrm, x, c0, k)
    tau = _law(law, gains, f_d, md, x, J, _mv(J, qd), f, integral, x_d, jdqd, M, b, g)
    return _solve(M, tau - _mtv(J, f) - b), _rate(f_d, f, nrm, gate)


@_njit_inline
def _rate(f_d: Array, f: Array, nrm: Array, gate: float) -> Array:
    """The continuous integral's rate ``f_d - f`` (0 while ``nᵀf <= gate``; gate -inf: never)."""
    if _dot(nrm, f) <= gate:
        return np.zeros(3)
    return f_d - f


@_keyed_on_laws
@_njit
def _continuous(mdl, q0, qd0, integral0, xd0, xd1, nrm, c0, k, f_d, x_inf, h, steps,  # noqa: ANN001, ANN202
                rk4, law, gains, md, r2, v2max, ramp, ctrl):
    """The loop of ``simulate._run_continuous``; ``ctrl = (variant, threshold, limit)`` as in
    :func:`_digital` (in_contact: the integral's rate is 0 while ``nᵀf`` is at or below the
    threshold; clamped: projected back onto the ball after each step)."""
    variant, threshold, limit = ctrl
    gate = threshold if variant == 1 else -np.inf
    nv = q0.shape[0]
    N = steps + 1
    t_o = np.empty(N)
    q_o, qd_o, tau_o = np.empty((N, nv)), np.empty((N, nv)), np.empty((N, nv))
    x_o, xdot_o, f_o = np.empty((N, 3)), np.empty((N, 3)), np.empty((N, 3))
    J_o, int_o, xd_o = np.empty((N, 3, nv)), np.empty((N, 3)), np.empty((N, 3))
    q, qd, integral = q0.copy(), qd0.copy(), integral0.copy()
    count, diverged = 0, False
    x_div, xdot_div = np.zeros(3), np.zeros(3)
    ws, wk = _workspace(nv), _workspace(nv)  # the sample's and the stages' work arrays
    for i in range(steps + 1):
        t = i * h
        x_d = _setpoint(t, xd0, xd1, ramp)
        x, J, jdqd, M, b, g = _dyn(mdl, q, qd, ws)
        xdot = _mv(J, qd)
        _, f = _contact(nrm, x, c0, k)
        if not _inside(x, xdot, x_inf, r2, v2max):
            diverged, x_div, xdot_div = True, x.copy(), xdot
            break
        tau = _law(law, gains, f_d, md, x, J, xdot, f, integral, x_d, jdqd, M, b, g)
        t_o[i] = t
        q_o[i], qd_o[i], x_o[i], J_o[i], xdot_o[i] = q, qd, x, J, xdot
        f_o[i], tau_o[i], int_o[i], xd_o[i] = f, tau, integral, x_d
        count = i + 1
        if i == steps:
            break
        a1, i1 = _solve(M, tau - _mtv(J, f) - b), _rate(f_d, f, nrm, gate)
        # the step of simulate._run_continuous, line for line: that Python loop is the
        # independent reference this kernel is tested against, so the pair stays written twice
        if rk4:
            v1 = qd
            v2 = qd + (0.5 * h) * a1
            a2, i2 = _cont_deriv(mdl, q + (0.5 * h) * v1, v2, integral + (0.5 * h) * i1, x_d,
                                 nrm, c0, k, f_d, law, gains, md, wk, gate)
            v3 = qd + (0.5 * h) * a2
            a3, i3 = _cont_deriv(mdl, q + (0.5 * h) * v2, v3, integral + (0.5 * h) * i2, x_d,
                                 nrm, c0, k, f_d, law, gains, md, wk, gate)
            v4 = qd + h * a3
            a4, i4 = _cont_deriv(mdl, q + h * v3, v4, integral + h * i3, x_d,
                                 nrm, c0, k, f_d, law, gains, md, wk, gate)
            q = q + (h / 6.0) * (v1 + 2.0 * (v2 + v3) + v4)
            qd = qd + (h / 6.0) * (a1 + 2.0 * (a2 + a3) + a4)
            integral = integral + (h / 6.0) * (i1 + 2.0 * (i2 + i3) + i4)
        else:
            qd = qd + h * a1
            q = q + h * qd
            integral = integral + h * i1
        if variant == 2:  # clamped: projected back onto ||integral|| <= limit after the step
            norm = np.sqrt(_dot(integral, integral))
            if norm > limit:
                integral = integral * (limit / norm)
    return (count, diverged, x_div, xdot_div, t_o, q_o, qd_o, x_o, J_o, xdot_o, f_o, f_o,
            tau_o, int_o, xd_o)


def run(model: CompiledModel, spec: CompiledRun | None = None, **fields: Any) -> FastRecord:
    """The loop of ``simulate._run_digital`` (``T > 0``) or ``simulate._run_continuous``, compiled.

    Parameters
    ----------
    model : CompiledModel
        The arm.
    spec : CompiledRun, optional
        The run; its fields may also be given as keywords (they replace ``spec``'s).
    **fields
        Fields of :class:`CompiledRun`.

    Returns
    -------
    FastRecord
    """
    r = CompiledRun(**fields) if spec is None else replace(spec, **fields)
    gv = np.array([r.gains.kp, r.gains.kd, r.gains.kf, r.gains.ki], dtype=float)
    md = 1.0 if r.m_d is None else float(r.m_d)  # the paper's law does not read it
    nrm = np.asarray(r.n, dtype=float)
    start = [model.arrays] + [np.array(a, dtype=float) for a in (r.q0, r.qd0, r.integral0, r.x_d0, r.x_d1)]
    plane = (nrm, float(nrm @ np.asarray(r.x0, dtype=float)), float(r.k), np.asarray(r.f_d, dtype=float),
             np.array(r.x_inf, dtype=float))
    law = (r.integrator == "rk4", _LAW_INDEX[r.controller], gv, md)
    ramp = _ramp(r)
    if r.T > 0:
        nz = np.zeros((0, 3)) if r.noise is None else np.ascontiguousarray(r.noise, dtype=float)
        ctrl = (_INTEGRAL_INDEX[r.integral], float(r.threshold), float(r.integral_limit),
                bool(r.computation_delay))
        out = _call(_digital, *start, int(r.i_switch), *plane, float(r.T), int(r.substeps), int(r.steps),
                    *law, nz, float(r.r2), float(r.v2max), _chain_arrays(r), ctrl, ramp)
        return _record(out, float(r.T))
    if r.h is None:
        raise ValueError("a continuous-time run needs its step h")
    if r.computation_delay or r.delay_samples or r.digital_filter is not None or r.analog_filter is not None:
        raise ValueError("a continuous-time run has no sensor chain or computation delay")
    ctrl = (_INTEGRAL_INDEX[r.integral], float(r.threshold), float(r.integral_limit))
    out = _call(_continuous, *start, *plane, float(r.h), int(r.steps), *law, float(r.r2), float(r.v2max), ramp,
                ctrl)
    return _record(out, float(r.h))



#: Integration samples above which compiling the kernels pays for itself. A cold compile costs
#: about 40 s of CPU once per installation (numba then caches it on disk); the Python loop runs
#: about 15 000 samples/s on a UR5, so compiling first pays off beyond about 6e5 samples.
COMPILE_WORTH_SAMPLES = 600_000


def is_ready() -> bool:
    """True when the kernels are compiled in this process or found in numba's disk cache.

    ``engine="auto"`` uses the compiled core only then, so that a short first run does not
    pay the one-off compile; :func:`prepare` compiles when the work repays it.
    """
    return all(kernel_ready(kernel) for kernel in (_digital, _continuous))


def kernel_ready(kernel: Any) -> bool:
    """True when ``kernel`` (keyed on the laws, :func:`_keyed_on_laws`) is compiled in this
    process or its code for this source and these laws is in numba's disk cache.

    Parameters
    ----------
    kernel : numba dispatcher
    """
    if not HAVE_NUMBA:  # pragma: no cover - numba is a core dependency
        return False
    if kernel.signatures:
        return True
    try:  # numba's on-disk cache index of this kernel (written by the first compile) ...
        index = kernel._cache._cache_file._load_index()
    except (AttributeError, OSError, ValueError):  # pragma: no cover - another numba layout
        return False
    # ... holding code for these sources and laws (the last element of every key)
    return any(key[-1] == _KERNEL_KEY for key in index)


def prepare(samples: int) -> bool:
    """Load the kernels, compiling them first when ``samples`` of work repay the compile.

    Parameters
    ----------
    samples : int
        Integration samples the caller is about to run (all runs together).

    Returns
    -------
    bool
        Whether the compiled core is ready (and ``engine="auto"`` will use it).
    """
    if not HAVE_NUMBA:  # pragma: no cover - numba is a core dependency
        return False
    if is_ready() or int(samples) >= COMPILE_WORTH_SAMPLES:
        warm_up()
        return True
    return False


#: The kernels loaded into this process (:func:`ensure_loaded`): the digital loop (T > 0) and
#: the continuous one.
_LOADED = {"digital": False, "continuous": False}


def ensure_loaded(digital: bool | None = None) -> float:
    """Load the kernels into this process once (compiling them when no cache holds them), so
    that a run's timing is the loop's; returns the seconds spent (0 once loaded).

    Parameters
    ----------
    digital : bool, optional
        Only the kernel of a digital run (True: T > 0) or of a continuous one (False); both
        when None. Each kernel costs about a quarter of a second to load from numba's cache,
        so a single run loads only its own.
    """
    if not HAVE_NUMBA:
        return 0.0
    kinds = ("digital", "continuous") if digital is None else ("digital" if digital else "continuous",)
    todo = tuple(k for k in kinds if not _LOADED[k])
    if not todo:
        return 0.0
    return warm_up(todo)  # it marks what it loaded


def warm_up(kernels: tuple[str, ...] = ("digital", "continuous")) -> float:
    """Compile (or load from the cache) the kernels on a tiny run; returns the seconds spent.

    Parameters
    ----------
    kernels : tuple of str
        ``"digital"`` (the loop at a sample period T) and/or ``"continuous"``.
    """
    import time

    from lyapforce.plant.robots import PointRobot

    t0 = time.perf_counter()
    model = export_model(PointRobot())

    class _G:
        kp, kd, kf, ki = 1.0, 1.0, 0.0, 1.0

    z = np.zeros(3)
    e = np.array([0.0, 0.0, 1.0])
    common = dict(gains=_G, m_d=1.0, q0=z, qd0=z, integral0=z, x_d0=z, x_d1=z, n=e, x0=z,
                  k=1.0, f_d=z, x_inf=z, steps=1, r2=1.0, v2max=1.0)
    for integ in ("rk4", "semi-implicit"):
        if "digital" in kernels:
            run(model, controller="paper", T=1e-3, integrator=integ, **common)
        if "continuous" in kernels:
            run(model, controller="full", h=1e-3, integrator=integ, **common)
    for k in kernels:
        _LOADED[k] = True
    return time.perf_counter() - t0
