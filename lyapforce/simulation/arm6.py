r"""Simulation of a whole 6-joint arm in contact under the law (16), in x = (p, L·φ) (issue 21).

The arm is :class:`lyapforce.plant.operational.Arm6` (coordinates ``x = (p, L·φ)``, ``J_x =
∂x/∂q``, ``g(x) = J_x⁻ᵀ g_Q``); the plane is the paper's frictionless elastic plane acting on
position at the tool frame's origin (the TCP):

.. math::

    f = k\, n\, n^T (x - x_0) \ \text{while}\ n^T(x - x_0) > 0 \ (\text{else } 0),\qquad
    n = (n_p, 0_3),

so the contact exerts no moment and enters the joints as ``−J_xᵀ f = −J_vᵀ f_p``. The law (16)
acts per component with scalar gains,

.. math:: u = -k_D \dot x + k_P (x_d - x) + g(x) + f_d + k_F (f_d - f) + k_I \int_0^t (f_d - f)\,dt,

and is not retyped here: it is the derivation's generated component form ``u_i`` of (16)
(:func:`lyapforce.derivation.results.control_laws`, ``component``), evaluated on all six
components at once with ``g = 0``, which gives ``u − g``; the generator checks on the derivation
that every row of (16) is row 0 in its own components
(:func:`lyapforce.derivation.codegen.law_component`), which is what makes this exact at m = 6. The joint
torque is ``τ = J_xᵀ (u − g) + g_Q`` (3c)-(3d), and the dynamics are Pinocchio's ABA:
``q̈ = aba(q, q̇, τ − J_xᵀ f)``. The set points are ``x_d = (task.position, L·φ_d)`` and ``f_d
= f_dn n``.

The equilibrium (12)-(13) in 6-D (proven at m = 6 by :mod:`lyapforce.derivation.general`,
``12_orientation``: with ``n = (n_p, 0)`` the last three coordinates of x∞ are x_d's) is
``x∞ = (x∞,p, L·φ_d)`` with ``x∞,p`` of (12) (:func:`lyapforce.analysis.closedloop.equilibrium`)
and ``f∞ = f_d``.

Integration: classic RK4 on ``(q, q̇, w)`` with ``w = ∫(f_d − f)``, at a fixed step (default
1 ms) in continuous time; with a sample period T > 0 the digital loop of
:mod:`lyapforce.analysis.digital_loop` with an ideal sensor: the joint torque of the law is held
over each period (zero-order hold), the integral updated at each sample by the rectangle rule
``w + T (f_d − f)`` after the command is computed, and the plant integrated with ``substeps``
RK4 steps per period. The same loop is compiled by
:mod:`lyapforce.simulation.fastsim6` (``engine``); this Python loop is its reference.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lyapforce.analysis.closedloop import equilibrium
from lyapforce.derivation.results import control_laws
from lyapforce.errors import LyapforceError, SimulationError, SpecError
from lyapforce.plant.operational import Arm6, load_arm6
from lyapforce.runtime.options import member, merged_options
from lyapforce.simulation.simulate import RunEnd, SimulationMetrics, run_metrics
from lyapforce.spec import Gains, Problem
from lyapforce.status import Controller, Engine, Scenario

__all__ = ["Arm6Summary", "Arm6Result", "simulate_arm6", "law16_operational", "equilibrium6", "CONTROLLERS6", "SCENARIOS6", "prepare6",
           "DEFAULT_STEP", "DEFAULT_TANGENTIAL_OFFSET", "DEFAULT_ORIENTATION_OFFSET"]

#: RK4 step of a continuous-time run, s (1 kHz).
DEFAULT_STEP = 1.0e-3
#: Start of the contact run: this far from x_d along the plane, m (as the 3-coordinate simulation).
DEFAULT_TANGENTIAL_OFFSET = 0.01
#: Start of the contact run: φ − φ_d, rad (so that the run shows the orientation regulated to φ_d).
DEFAULT_ORIENTATION_OFFSET = (0.03, -0.02, 0.02)
#: The laws a 6-joint run can apply: the paper's (16) and full compensation (9)+(11), every
#: :class:`~lyapforce.status.Controller`.
CONTROLLERS6 = tuple(Controller)
#: Where a 6-joint run starts: on the plane (contact) or in free space off it (unplanned);
#: the set-point change of :class:`~lyapforce.status.Scenario` is not offered.
SCENARIOS6 = (Scenario.CONTACT, Scenario.UNPLANNED)
#: Largest joint speed before a run is called diverged, rad/s.
_QD_MAX = 1.0e3

Array = np.ndarray


def law16_operational(gains: Gains, x: Array, xdot: Array, x_d: Array, f_d: Array, f: Array,
                      w: Array) -> Array:
    """``u − g`` of the law (16) at m = 6, from the derivation's generated component form.

    ``u_i`` of (16) (scalar gains act per component) on the six components at once, with
    ``g = 0``.

    Parameters
    ----------
    gains : Gains
        k_P, k_D, k_F, k_I.
    x, xdot, x_d, f_d, f, w : (6,) arrays
        Coordinates (m), their rates (m/s), set point (m), force set point, force (N), force
        integral ∫(f_d − f) (N·s).

    Returns
    -------
    (6,) ndarray
        ``u − g(x)``, N.
    """
    law = control_laws().component  # u_i of (16), per component: g = 0 gives u - g
    out = law(gains.kp, gains.kd, gains.kf, gains.ki, np.asarray(x, dtype=float), np.asarray(xdot, dtype=float),
              np.asarray(x_d, dtype=float), np.asarray(f_d, dtype=float), np.asarray(f, dtype=float),
              np.asarray(w, dtype=float), 0.0)
    return np.asarray(out, dtype=float)


def equilibrium6(problem: Problem, k: float) -> tuple[Array, Array]:
    """The 6-D equilibrium (12)-(13): ``x∞ = (x∞,p, L·φ_d)``, ``f∞ = (f_dn n_p, 0)``.

    Parameters
    ----------
    problem : Problem
        A 6-DOF problem (its plane, task and pose box).
    k : float
        Stiffness, N/m.

    Returns
    -------
    x_inf : (6,) ndarray
        m.
    f_inf : (6,) ndarray
        N.
    """
    env, task = problem.environment, problem.task
    xp, fp = equilibrium(env.n, env.x0, k, np.array(task.position), task.force)
    box = problem.pose_box()
    phi_d = task.orientation or (0.0, 0.0, 0.0)
    return np.array(box.x_of(xp, phi_d)), np.concatenate([np.asarray(fp, dtype=float), np.zeros(3)])


@dataclass(frozen=True)
class Arm6Summary:
    """A 6-DOF contact run: the equilibrium it should reach, where it ended, how fast it ran.

    Attributes
    ----------
    robot, branch : str
        The arm and its IK branch at the start.
    scenario, controller, integrator : str
        ``"contact"``, ``"paper"`` (law (16)) or ``"full"`` (full compensation (9)+(11)), ``"rk4"``.
    stiffness : float
        k, N/m.
    sample_period : float
        T, s (0: continuous time).
    step : float
        RK4 step, s.
    duration : float
        Simulated time, s.
    x_inf, f_inf : list of float
        The 6-D equilibrium (12)-(13): m and N.
    x_final, f_final : list of float
        The run's last coordinates (m) and contact force (N).
    phi_d, phi_final : list of float
        Desired and final orientation φ (rad, relative to R₀).
    distance_to_equilibrium : float
        ‖x_final − x∞‖ in x = (p, L·φ), m.
    position_error : float
        ‖p_final − x∞,p‖, m.
    orientation_error : float
        ‖φ_final − φ_d‖, rad.
    final_force_error : float
        ‖f_final − f_d‖, N.
    max_penetration : float
        Largest nᵀ(x − x0), m.
    contact_losses : int
        Times the contact opened after being made.
    diverged : bool
        Joint speeds beyond 1000 rad/s or a non-finite state.
    wall_time : float
        s.
    real_time_factor : float
        Simulated / wall time.
    coordinates : dict
        The convention, L, R₀ and the rotational stiffness k_P·L² (N·m/rad).
    engine : str
        ``"compiled"`` (:mod:`lyapforce.simulation.fastsim6`) or ``"python"``: which loop ran.
    normal, point : list of float
        The plane: its normal n_p and a point x0 of it, m.
    desired_mass : float, optional
        m_d of a full-compensation run, kg (None for the law (16)).
    metrics : SimulationMetrics, optional
        The outcomes the 3-coordinate runs report (:func:`lyapforce.simulation.simulate.run_metrics`
        on the kept samples): force error, overshoot, settling, peak force, contact losses, and
        ``converged`` with ``distance_to_equilibrium`` in x = (p, L·φ); V(t) is not evaluated.
    """

    robot: str
    branch: str
    scenario: Scenario
    controller: Controller
    integrator: str
    stiffness: float
    sample_period: float
    step: float
    duration: float
    x_inf: list[float]
    f_inf: list[float]
    x_final: list[float]
    f_final: list[float]
    phi_d: list[float]
    phi_final: list[float]
    distance_to_equilibrium: float
    position_error: float
    orientation_error: float
    final_force_error: float
    max_penetration: float
    contact_losses: int
    diverged: bool
    wall_time: float
    real_time_factor: float
    coordinates: dict[str, Any] = field(default_factory=dict)
    engine: Engine = Engine.PYTHON
    normal: list[float] = field(default_factory=list)
    point: list[float] = field(default_factory=list)
    metrics: SimulationMetrics | None = None
    desired_mass: float | None = None


@dataclass(frozen=True, eq=False)
class Arm6Result:
    """A 6-DOF run: its summary and trajectories (``t`` (N,), ``q`` (N, 6), ``x`` (N, 6), ``f`` (N, 6))."""

    summary: Arm6Summary
    t: Array
    q: Array
    x: Array
    f: Array

    def to_dict(self) -> dict[str, Any]:
        """The summary as JSON-ready data (``lyapforce simulate --json``)."""
        from lyapforce.spec import to_dict

        return {"summary": to_dict(self.summary), "dof": 6}


@dataclass(frozen=True)
class Arm6RunOptions:
    """How a 6-DOF run is made: the settings of :func:`simulate_arm6`, each with its default.

    Parameters
    ----------
    duration : float, optional
        s (default ``problem.simulation.duration``).
    step : float
        RK4 step of a continuous run, s.
    sample_period : float
        T, s; 0 for continuous time, else the law's torque is held over each period.
    substeps : int
        RK4 steps per period when T > 0.
    stiffness : float, optional
        k, N/m (default the plane's nominal).
    tangential_offset : float
        m.
    orientation_offset : (3,) float
        rad.
    record_every : int
        Keep every this many steps in the trajectories (default 1: every step, so that the
        peak force, overshoot and penetration of the metrics are those of every step, as the
        summary's own counts are).
    scenario : Scenario
        ``contact``: the start at rest on the undeformed plane; ``unplanned``: at rest in free
        space, ``simulation.start_offset`` off the plane along −n (x_d lies behind it), as the
        3-coordinate simulation's unplanned-contact scenario.
    controller : Controller
        ``paper``: the law (16); ``full``: full compensation (9) with the input (11),
        ``τ = B_Q J_x⁻¹ (ũ/m_d − J̇_x q̇) + b_Q + J_xᵀ f`` (the joint-space form of (9), (3a)-(3d), with
        ``b_Q = C_Q q̇ + g_Q``), the Python loop only.
    desired_mass : float, optional
        m_d of full compensation, kg (default: the largest eigenvalue of B(x) at the start, as
        the 3-coordinate simulation).
    engine : Engine
        ``compiled``: the numba loop of :mod:`lyapforce.simulation.fastsim6` (compiled on first
        use, then cached on disk); ``python``: the reference loop here; ``auto``: compiled when
        its kernel is already compiled or cached, or when the run is long enough to repay the
        compile (:data:`lyapforce.simulation.fastsim6.COMPILE_WORTH_STEPS6` steps).
    """

    duration: float | None = None
    step: float = DEFAULT_STEP
    sample_period: float = 0.0
    substeps: int = 1
    stiffness: float | None = None
    tangential_offset: float = DEFAULT_TANGENTIAL_OFFSET
    orientation_offset: tuple[float, float, float] = DEFAULT_ORIENTATION_OFFSET
    record_every: int = 1
    scenario: Scenario = Scenario.CONTACT
    controller: Controller = Controller.PAPER
    desired_mass: float | None = None
    engine: Engine = Engine.AUTO

    def __post_init__(self) -> None:
        # a switch given as its string is taken as its member; an unknown one is refused by name
        object.__setattr__(self, "engine", member(Engine, self.engine, "engine", "engine"))
        object.__setattr__(self, "scenario", member(Scenario, self.scenario, "scenario", "scenario", SCENARIOS6))
        object.__setattr__(self, "controller", member(Controller, self.controller, "controller", "controller",
                                                      CONTROLLERS6))


def simulate_arm6(
    problem: Problem,
    gains: Gains,
    options: Arm6RunOptions | None = None,
    *,
    arm: Arm6 | None = None,
    branch: str | None = None,
    **settings: Any,
) -> Arm6Result:
    """Simulate a 6-DOF problem's arm in contact under the law (16) (module docstring).

    The run starts at rest on the undeformed plane (zero force), ``tangential_offset`` m from
    x_d along the plane, with φ = φ_d + ``orientation_offset``, on ``branch``.

    Parameters
    ----------
    problem : Problem
        A 6-DOF problem (``[robot] dof = 6``).
    gains : Gains
        k_P, k_D, k_F, k_I.
    arm : Arm6, optional
        The arm (default: :func:`lyapforce.plant.operational.load_arm6` of the problem's robot in
        its coordinates).
    branch : str, optional
        IK branch at the start (default: that of the largest λ_M of the problem's bounds).
    options : Arm6RunOptions, optional
        How a 6-DOF run is made; default ``Arm6RunOptions()``.
    **settings
        Fields of :class:`Arm6RunOptions`, each overriding ``options``.

    Returns
    -------
    Arm6Result

    Raises
    ------
    SpecError
        A problem that is not 6-DOF, or a non-positive step / negative period.
    SimulationError
        The start pose cannot be reached on the branch.
    """
    _opts = merged_options(Arm6RunOptions, options, settings, owner='simulate_arm6')
    _validated6(problem, _opts)
    box = problem.pose_box()
    if arm is None:
        assert problem.robot is not None
        arm = load_arm6(problem.robot, box.coordinates)
    elif arm.coordinates != box.coordinates:
        arm = arm.with_coordinates(box.coordinates)
    if branch is None:
        from lyapforce.plant.bounds import simulation_branch

        branch = simulation_branch(problem, arm)  # type: ignore[arg-type]
    task = _task6(problem, arm, str(branch), _opts)
    digital = _opts.sample_period > 0.0
    h = _opts.sample_period / _opts.substeps if digital else _opts.step
    T_end = float(problem.simulation.duration if _opts.duration is None else _opts.duration)
    n_steps = max(1, int(round(T_end / h)))
    engine = Engine.PYTHON if _opts.controller == Controller.FULL else _engine6(_opts.engine, arm, n_steps)
    L = arm.L
    c = {
        "convention": "x = (p, L·φ), R = exp([φ]×) R₀",
        "length_scale": L,
        "reference_orientation": [float(v) for v in box.coordinates.reference_orientation],
        "rotational_stiffness": gains.kp * L * L,
        "rotational_stiffness_unit": "N·m/rad",
    }
    common = dict(robot=arm.name, branch=str(branch), scenario=_opts.scenario, controller=_opts.controller, integrator="rk4",
                  stiffness=task.k, sample_period=float(_opts.sample_period), step=h, x_inf=task.x_inf.tolist(),
                  f_inf=task.f_inf.tolist(), phi_d=task.phi_d.tolist(), coordinates=c, engine=engine,
                  normal=task.n_p.tolist(), point=task.x0p.tolist())
    timing = dict(h=h, steps=n_steps, substeps=_opts.substeps, digital=digital, record_every=_opts.record_every)
    if engine == Engine.COMPILED:
        from lyapforce.simulation import fastsim6

        t0 = time.perf_counter()
        r6 = fastsim6.run6(fastsim6.arm6_model(arm), fastsim6.Run6(
            q0=task.q0, x_d=task.x_d, f_d=task.f_d, n=task.n_p, x0=task.x0p, k=task.k, R0=arm.R0, L=L,
            gains=gains, **timing))
        wall = time.perf_counter() - t0
        return _result(common, r6.t, r6.q, r6.x, r6.f, wall=wall, task=task, L=L, max_pen=r6.max_penetration,
                       losses=r6.contact_losses, diverged=r6.diverged)
    m_d = None
    if _opts.controller == Controller.FULL:
        m_d = (float(np.linalg.eigvalsh(arm.operational(task.q0).B)[-1]) if _opts.desired_mass is None
               else float(_opts.desired_mass))
    common["desired_mass"] = m_d
    return _python_loop6(arm, gains, task, common, m_d=m_d, **timing)


def _validated6(problem: Problem, o: Arm6RunOptions) -> None:
    """Refuse a run that is not 6-DOF or whose settings are out of range, before any work."""
    if not problem.six_dof:
        raise SpecError("robot.dof", "the 6-DOF simulation needs a 6-DOF problem ([robot] dof = 6).")
    if not (math.isfinite(o.step) and o.step > 0):
        raise SpecError("step", f"must be a finite number > 0 s, got {o.step!r}.")
    if not (math.isfinite(o.sample_period) and o.sample_period >= 0):
        raise SpecError("sample_period", f"must be >= 0 s, got {o.sample_period!r}.")
    for name in ("substeps", "record_every"):
        v = getattr(o, name)
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise SpecError(name, f"must be an integer >= 1, got {v!r}.")
    if o.controller == Controller.FULL and o.engine == Engine.COMPILED:
        raise SpecError("engine", "the compiled 6-joint core runs the law (16) only; full compensation "
                        "runs in the Python loop: use engine = 'python' (or 'auto').")
    if o.desired_mass is not None and not (math.isfinite(o.desired_mass) and o.desired_mass > 0):
        raise SpecError("desired_mass", f"must be a finite number > 0 kg, got {o.desired_mass!r}.")


@dataclass(frozen=True, eq=False)
class _Task6:
    """A 6-DOF run's start (at rest, joint angles ``q0``), set points, plane and equilibrium."""

    q0: Array
    x_d: Array
    f_d: Array
    n_p: Array
    x0p: Array
    k: float
    x_inf: Array
    f_inf: Array
    phi_d: Array


def _task6(problem: Problem, arm: Arm6, branch: str, o: Arm6RunOptions) -> _Task6:
    """The start on the undeformed plane (``unplanned``: ``simulation.start_offset`` off it, in
    free space), ``tangential_offset`` off x_d along it and ``orientation_offset`` off φ_d, on
    ``branch``; the set points and the equilibrium (12)-(13)."""
    box = problem.pose_box()
    env, task = problem.environment, problem.task
    k = float(env.stiffness if o.stiffness is None else o.stiffness)
    n_p, x0p = env.n, env.x0
    phi_d = np.asarray(task.orientation or (0.0, 0.0, 0.0), dtype=float)
    x_d = np.array(box.x_of(task.position, phi_d))
    f_d = task.force * np.concatenate([n_p, np.zeros(3)])
    x_inf, f_inf = equilibrium6(problem, k)
    nn = np.outer(n_p, n_p)
    on_plane = nn @ x0p + (np.eye(3) - nn) @ np.asarray(task.position, dtype=float)
    t1 = np.cross(n_p, [1.0, 0.0, 0.0] if abs(n_p[0]) < 0.9 else [0.0, 1.0, 0.0])
    t1 /= np.linalg.norm(t1)
    p_start = on_plane + o.tangential_offset * t1
    if o.scenario == Scenario.UNPLANNED:  # in free space, start_offset off the plane along −n
        p_start = p_start - problem.simulation.start_offset * n_p
    x_start = np.array(box.x_of(p_start, phi_d + np.asarray(o.orientation_offset)))
    try:
        q = np.asarray(arm.ik(x_start, branch=branch), dtype=float)
    except LyapforceError as exc:
        raise SimulationError(
            f"cannot place the arm at the start of the {o.scenario} run, x = {x_start.round(4).tolist()}: {exc}. "
            "Move task.position or environment.point inside the workspace."
        ) from None
    return _Task6(q, x_d, f_d, n_p, x0p, k, x_inf, f_inf, phi_d)


def _python_loop6(arm: Arm6, gains: Gains, task: _Task6, common: dict[str, Any], *, h: float, steps: int,
                  substeps: int, digital: bool, record_every: int, m_d: float | None = None) -> Arm6Result:
    """The reference loop: RK4 on ``(q, q̇, w)`` with Pinocchio's ABA (the module docstring);
    ``m_d`` given: full compensation (9)+(11) instead of the law (16)."""
    import pinocchio as pin

    model, data = arm.model, arm.model.createData()
    x_d, f_d, n_p, x0p, k = task.x_d, task.f_d, task.n_p, task.x0p, task.k
    n6 = np.concatenate([n_p, np.zeros(3)])

    def contact(x: Array) -> tuple[Array, float]:
        pen = float(n_p @ (x[:3] - x0p))
        return (k * pen * n6 if pen > 0.0 else np.zeros(6)), pen

    fid = arm.frame_id

    def kinematics(q: Array) -> tuple[Array, Array]:
        # J_x = T(x)⁻¹ J and x = (p, L·φ) from one kinematics pass (what Arm6.jacobian_x does)
        J = arm.jacobian(q)
        M = arm.data.oMf[fid]
        x = arm.x_of_pose(M.translation, M.rotation)
        return arm.T_inv(x) @ J, x

    law_11 = control_laws().input  # ũ_i of (11), generated
    kp, kd, kf, ki = gains.kp, gains.kd, gains.kf, gains.ki

    def torque_at(q: Array, qd: Array, w: Array, Jx: Array, x: Array, f: Array) -> Array:
        if m_d is None:  # the law's joint torque τ = J_xᵀ (u − g) + g_Q (3c)-(3d)
            return Jx.T @ law16_operational(gains, x, Jx @ qd, x_d, f_d, f, w) + arm.gravity(q)
        # full compensation (9)+(11) in joint space: B_Q J_x⁻¹ (ũ/m_d − J̇_x q̇) + b_Q + J_xᵀ f
        ut = np.asarray(law_11(kp, kd, kf, ki, x, Jx @ qd, x_d, f_d, f, w), dtype=float)
        a = ut / m_d - arm.jacobian_x_dot_qd(q, qd)
        return arm.mass_matrix(q) @ np.linalg.solve(Jx, a) + arm.nonlinear_effects(q, qd) + Jx.T @ f

    def torque(q: Array, qd: Array, w: Array) -> Array:
        Jx, x = kinematics(q)
        f, _ = contact(x)
        return torque_at(q, qd, w, Jx, x, f)

    def deriv(q: Array, qd: Array, w: Array, tau: Array | None) -> tuple[Array, Array, Array]:
        Jx, x = kinematics(q)
        f, _ = contact(x)
        if tau is None:  # continuous time: the law at this state, the integral a state of the ODE
            tau = torque_at(q, qd, w, Jx, x, f)
            return qd, np.array(pin.aba(model, data, q, qd, tau - Jx.T @ f)), f_d - f
        # digital: the torque held, the integral held with the sample (updated at the samples)
        return qd, np.array(pin.aba(model, data, q, qd, tau - Jx.T @ f)), zero6

    def rk4(q: Array, qd: Array, w: Array, tau: Array | None) -> tuple[Array, Array, Array]:
        k1 = deriv(q, qd, w, tau)
        k2 = deriv(q + 0.5 * h * k1[0], qd + 0.5 * h * k1[1], w + 0.5 * h * k1[2], tau)
        k3 = deriv(q + 0.5 * h * k2[0], qd + 0.5 * h * k2[1], w + 0.5 * h * k2[2], tau)
        k4 = deriv(q + h * k3[0], qd + h * k3[1], w + h * k3[2], tau)
        return (q + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]),
                qd + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]),
                w + h / 6 * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2]))

    step_integral = control_laws().integral  # w + T (f_d - f), the digital loop's (generated)
    zero6 = np.zeros(6)
    q, qd, w = task.q0.copy(), np.zeros(6), np.zeros(6)
    ts, qs, xs, fs = [0.0], [q.copy()], [arm.coords(q)], [contact(arm.coords(q))[0]]
    max_pen, losses, in_contact, diverged = 0.0, 0, False, False
    tau_held: Array | None = None
    t0 = time.perf_counter()
    for i in range(steps):
        if digital and i % substeps == 0:
            # the command from the integral before its update, then the rectangle rule on the
            # sample's force (the digital loop of lyapforce.analysis.digital_loop, ideal sensor)
            tau_held = torque(q, qd, w)
            w = np.asarray(step_integral(h * substeps, w, f_d, contact(arm.coords(q))[0]), dtype=float)
        q, qd, w = rk4(q, qd, w, tau_held if digital else None)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))) or float(np.max(np.abs(qd))) > _QD_MAX:
            diverged = True
            break
        x = arm.coords(q)
        f, pen = contact(x)
        # contact, losses and the kept samples (fastsim6._loop6 counts them the same way)
        max_pen = max(max_pen, pen)
        if pen > 0.0:
            in_contact = True
        elif in_contact:
            losses += 1
            in_contact = False
        if (i + 1) % record_every == 0 or i == steps - 1:
            ts.append((i + 1) * h)
            qs.append(q.copy())
            xs.append(x)
            fs.append(f)
    wall = time.perf_counter() - t0
    return _result(common, np.array(ts), np.array(qs), np.array(xs), np.array(fs), wall=wall, task=task,
                   L=arm.L, max_pen=max_pen, losses=losses, diverged=diverged)


def prepare6(problem: Problem, gains: Gains, arm: Arm6, steps: int, branch: str | None = None) -> bool:
    """Load the compiled 6-joint core into this process (forked workers inherit it), compiling it
    first when ``steps`` of 6-joint runs to come repay the compile.

    Parameters
    ----------
    problem, gains, arm
        A 6-DOF problem, gains and its arm (one step of a run loads the kernel).
    steps : int
        Integration steps of the runs the caller is about to make, all together.
    branch : str, optional
        IK branch of that step's start (default: the problem's simulation branch).

    Returns
    -------
    bool
        Whether the compiled core is loaded (``engine="auto"`` will use it).
    """
    from lyapforce.simulation import fastsim6

    if fastsim6.unsupported_reason6(arm) is not None:
        return False
    if not (fastsim6.is_ready6() or int(steps) >= fastsim6.COMPILE_WORTH_STEPS6):
        return False
    try:  # one step on the compiled engine loads (or compiles) the kernel into this process
        simulate_arm6(problem, gains, arm=arm, branch=branch, duration=DEFAULT_STEP, sample_period=0.0,
                      engine="compiled")
    except LyapforceError:  # a start the arm cannot reach is left to the runs, which report it
        return fastsim6.is_ready6()
    return True


def _engine6(engine: Engine, arm: Arm6, steps: int) -> Engine:
    """The loop a 6-DOF run uses (see :class:`Arm6RunOptions`)."""
    from lyapforce.simulation import fastsim6

    if engine == Engine.PYTHON:
        return Engine.PYTHON
    reason = fastsim6.unsupported_reason6(arm)
    if reason is not None:
        if engine == Engine.COMPILED:
            raise SpecError("engine", f"{reason}; use engine = 'python' (or 'auto').")
        return Engine.PYTHON
    if engine == Engine.COMPILED or fastsim6.is_ready6() or steps >= fastsim6.COMPILE_WORTH_STEPS6:
        return Engine.COMPILED
    return Engine.PYTHON


def _result(common: dict[str, Any], t: Array, q: Array, x: Array, f: Array, *, wall: float, task: _Task6,
            L: float, max_pen: float, losses: int, diverged: bool) -> Arm6Result:
    """The run's :class:`Arm6Result` from its kept samples (both loops)."""
    x_inf, f_d, phi_d = task.x_inf, task.f_d, task.phi_d
    x_final, f_final = x[-1], f[-1]
    phi_final = x_final[3:] / L
    simulated = float(t[-1])
    fn = f[:, :3] @ task.n_p
    delta = x[:, :3] @ task.n_p - float(task.n_p @ task.x0p)
    dist = float(np.linalg.norm(x_final - x_inf))
    nn = np.outer(task.n_p, task.n_p)
    end = RunEnd(distance=dist, tangential=float(np.linalg.norm((np.eye(3) - nn) @ (task.x_d[:3] - x_final[:3]))),
                 reason=f"joint speed above {_QD_MAX:g} rad/s or a non-finite state" if diverged else None,
                 divergence_time=simulated if diverged else None)
    metrics = run_metrics(t, fn, delta, f_dn=float(task.f_d[:3] @ task.n_p), end=end, t_event=0.0, t_still=None)
    summary = Arm6Summary(
        **common, duration=simulated, x_final=x_final.tolist(), f_final=f_final.tolist(),
        phi_final=phi_final.tolist(),
        distance_to_equilibrium=dist,
        position_error=float(np.linalg.norm(x_final[:3] - x_inf[:3])),
        orientation_error=float(np.linalg.norm(phi_final - phi_d)),
        final_force_error=float(np.linalg.norm(f_final - f_d)),
        max_penetration=float(max_pen), contact_losses=int(losses), diverged=bool(diverged),
        wall_time=wall, real_time_factor=simulated / wall if wall > 0 else math.inf, metrics=metrics,
    )
    return Arm6Result(summary=summary, t=t, q=q, x=x, f=f)
