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
1 ms) in continuous time (the printed integral, a stepped set point, no sensor chain); with a
sample period T > 0 the digital loop of :mod:`lyapforce.analysis.digital_loop`, one sample in
its order: the contact force through the sensor chain (a digital filter on the samples, or an
analog one integrated with the plant before the sampler; the delay line), the command from the
integral before its update, the integral ``σ_{j+1} = σ_j + T (f_d − m_j)`` as the variant says
(``always``, ``in_contact``, ``clamped``), the computation delay, and the joint torque held
over the period (zero-order hold), the plant integrated with ``substeps`` RK4 steps per period.
That sample is the 3-coordinate loop's own code,
:class:`lyapforce.simulation.digital.SampleController`, on six components (the moment
components of ``f`` are zero). With ``controller.approach_speed_limit`` the set point moves
from the start's x to x_d on a straight line in x = (p, L·φ) at that speed (the orientation
part included), as the exported controller does. Sensor noise is not modelled at m = 6.

The compiled cores (``engine``) run the continuous-time loop and the whole digital loop above
(sensor chain, integral variants, ramp, computation delay) under the law (16): the C core
(:func:`lyapforce.simulation.ccore.run6`, built with the system compiler on first use) when a
C compiler exists, else the numba core :mod:`lyapforce.simulation.fastsim6` (the same loops,
the same floating-point operations); full compensation runs here only (``engine =
"compiled"`` is refused, naming it). This Python loop is their reference.
"""

from __future__ import annotations

import dataclasses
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
from lyapforce.simulation.digital import ContactPlant, SampleController, analog_period
from lyapforce.simulation.simulate import RunEnd, SimulationMetrics, _pick_core, _Setup, run_metrics
from lyapforce.spec import (
    ControllerSpec,
    Gains,
    IntegralVariant,
    Problem,
    SensorSpec,
    check_delay_within_run,
)
from lyapforce.status import Controller, Engine, Scenario

__all__ = ["Arm6Summary", "Arm6Result", "simulate_arm6", "compiled_core_lacks6", "law16_operational", "equilibrium6", "CONTROLLERS6", "SCENARIOS6", "prepare6",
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
        ``"compiled"`` (a compiled core) or ``"python"``: which loop ran.
    normal, point : list of float
        The plane: its normal n_p and a point x0 of it, m.
    desired_mass : float, optional
        m_d of a full-compensation run, kg (None for the law (16)).
    digital_loop : dict, optional
        A digital run's loop (:meth:`lyapforce.analysis.digital_loop.DigitalLoop.document`: T,
        the sensor chain, the integral variant, the computation delay, in words too); None in
        continuous time.
    core : str
        Which compiled core ran: ``"c"`` (:func:`lyapforce.simulation.ccore.run6`), ``"numba"``
        (:mod:`lyapforce.simulation.fastsim6`), or ``""`` for the Python loop (as a 3-coordinate
        run's ``summary.core``).
    metrics : SimulationMetrics, optional
        The outcomes the 3-coordinate runs report (:func:`lyapforce.simulation.simulate.run_metrics`
        on the kept samples): force error, overshoot, settling, peak force, contact losses, and
        ``converged`` with ``distance_to_equilibrium`` in x = (p, L·φ); V(t)'s judgement (non-
        increasing, in continuous time under the law (16)) when the run was given ρ.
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
    core: str = ""
    normal: list[float] = field(default_factory=list)
    point: list[float] = field(default_factory=list)
    metrics: SimulationMetrics | None = None
    desired_mass: float | None = None
    digital_loop: dict[str, Any] | None = None


@dataclass(frozen=True, eq=False)
class Arm6Result:
    """A 6-DOF run: its summary and trajectories (``t`` (N,), ``q`` (N, 6), ``x`` (N, 6), ``f`` (N, 6)).

    ``V`` (N,): V(t) = ½ zᵀPz of (29)-(30) at m = 6 with the certificate's ``rho`` at every kept
    sample (None when no ρ was given, or the run diverged).

    A digital run (either loop) also keeps, at every sample ``t_j`` (``t_samples``, (S,)),
    what the controller saw and held: the measured force ``m_j`` after the sensor chain
    (``f_measured``, (S, 6), N), the integral ``σ_j`` the command used (``force_integral``, (S,
    6), N·s) and the set point (``x_d``, (S, 6)); None for a continuous-time run.
    """

    summary: Arm6Summary
    t: Array
    q: Array
    x: Array
    f: Array
    t_samples: Array | None = None
    f_measured: Array | None = None
    force_integral: Array | None = None
    x_d: Array | None = None
    V: Array | None = None
    rho: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """The summary as JSON-ready data (``lyapforce simulate --json``).

        The summary's fields at the top level, as a 3-coordinate run's
        (:meth:`lyapforce.simulation.simulate.SimulationResult.to_dict`), so that one script reads
        ``metrics``, ``engine``, ``x_final`` … of both; the same fields again under ``summary``
        (the 6-DOF document's earlier shape, kept); ``dof`` = 6.
        """
        from lyapforce.spec import to_dict

        summary = to_dict(self.summary)
        return {**summary, "summary": summary, "dof": 6}


@dataclass(frozen=True)
class Arm6RunOptions:
    """How a 6-DOF run is made: the settings of :func:`simulate_arm6`, each with its default.

    Parameters
    ----------
    duration : float, optional
        s (default ``problem.simulation.duration``).
    step : float
        RK4 step of a continuous run, s.
    sample_period : float, optional
        T, s (default ``problem.simulation.sample_period``); 0 for continuous time, else the
        law's torque is held over each period.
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
        ``compiled``: a compiled core, the law (16) only: the C core
        (:func:`lyapforce.simulation.ccore.run6`) when a C compiler exists (built on first use,
        about a second, then cached), else the numba loop of
        :mod:`lyapforce.simulation.fastsim6` (compiled on first use, then cached on disk, a
        kernel for continuous time and one for the digital loop);
        ``python``: the reference loop here; ``auto``: the C core when a compiler exists, else
        the numba core when its kernel (continuous or digital) is already compiled or cached, or
        the run is long enough to repay the compile
        (:data:`lyapforce.simulation.fastsim6.COMPILE_WORTH_STEPS6` steps), else the Python loop.
        ``summary.core`` says which compiled core ran.
    sensor : SensorSpec, optional
        The force sensor of a digital run (filter, delay; default the problem's ``[sensor]``).
        Noise is not modelled at m = 6 (refused).
    controller_spec : ControllerSpec, optional
        Integral variant, set-point ramp and computation delay (default the problem's
        ``[controller]``); a continuous-time run takes the printed integral and no ramp only.
    rho : float, optional
        ρ of the certificate, 1/s: V(t) = ½ zᵀPz of (29)-(30) at m = 6 is evaluated along the
        run (:func:`lyapforce.analysis.closedloop.lyapunov_values`); None: not evaluated.
    """

    duration: float | None = None
    step: float = DEFAULT_STEP
    sample_period: float | None = None
    substeps: int = 1
    stiffness: float | None = None
    tangential_offset: float = DEFAULT_TANGENTIAL_OFFSET
    orientation_offset: tuple[float, float, float] = DEFAULT_ORIENTATION_OFFSET
    record_every: int = 1
    scenario: Scenario = Scenario.CONTACT
    controller: Controller = Controller.PAPER
    desired_mass: float | None = None
    engine: Engine = Engine.AUTO
    sensor: SensorSpec | None = None
    controller_spec: ControllerSpec | None = None
    rho: float | None = None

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
    if _opts.sample_period is None:  # the problem's T, as duration defaults to the problem's
        _opts = dataclasses.replace(_opts, sample_period=float(problem.simulation.sample_period))
    sensor = problem.sensor if _opts.sensor is None else _opts.sensor
    cspec = problem.controller if _opts.controller_spec is None else _opts.controller_spec
    _validated6(problem, _opts)
    T_end = float(problem.simulation.duration if _opts.duration is None else _opts.duration)
    _validated_loop6(_opts, sensor, cspec, T_end)
    box = problem.pose_box()
    if arm is None:
        assert problem.robot is not None
        arm = load_arm6(problem.robot, box.coordinates)
    elif arm.coordinates != box.coordinates:
        arm = arm.with_coordinates(box.coordinates)
    if branch is None:
        from lyapforce.plant.bounds import simulation_branch

        branch = simulation_branch(problem, arm)  # type: ignore[arg-type]
    task = _task6(problem, arm, str(branch), _opts, cspec)
    digital = _opts.sample_period > 0.0
    h = _opts.sample_period / _opts.substeps if digital else _opts.step
    n_steps = max(1, int(round(T_end / h)))
    beyond = compiled_core_lacks6(sensor, cspec) if digital else ()
    if beyond and _opts.engine == Engine.COMPILED:
        raise SpecError("engine", f"the compiled 6-joint core does not model {', '.join(beyond)}: use engine = "
                        "'python' (or 'auto', which picks the Python loop for it).")
    engine, core = ((Engine.PYTHON, "") if _opts.controller == Controller.FULL or beyond
                    else _engine6(_opts.engine, arm, n_steps, digital))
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
                  core=core, normal=task.n_p.tolist(), point=task.x0p.tolist())
    timing = dict(h=h, steps=n_steps, substeps=_opts.substeps, digital=digital, record_every=_opts.record_every)
    if digital:
        from lyapforce.analysis.digital_loop import DigitalLoop

        common["digital_loop"] = DigitalLoop(float(_opts.sample_period), sensor, cspec.computation_delay,
                                             cspec.integral, cspec).document()
    ctl = None  # a digital run's sample: the 3-coordinate loop's code (lyapforce.simulation.digital)
    if digital:
        ctl = SampleController(sensor, float(_opts.sample_period), cspec, n=task.n6, f_d=task.f_d,
                               f_dn=float(problem.task.force))
    lyapunov = _lyapunov6(arm, gains, _opts.rho, task, _opts.controller, digital)
    if engine == Engine.COMPILED:
        from lyapforce.simulation.coremodel import Run6, chain_model

        setup = task.setup
        model = chain_model(arm.model, arm.frame_id, arm.name)
        run = Run6(
            q0=task.q0, x_d=task.x_d, f_d=task.f_d, n=task.n_p, x0=task.x0p, k=task.k, R0=arm.R0, L=L,
            gains=gains, sample=ctl, ramp_from=None if setup is None else setup.ramp_from,
            ramp_speed=None if setup is None else setup.ramp_speed, **timing)
        r6, wall = _run_compiled6(core, model, run)
        samples = None
        if digital:
            samples = {"t": r6.t_samples, "f_measured": r6.f_measured, "force_integral": r6.force_integral,
                       "x_d": r6.x_d_samples}
        return _result(common, r6.t, r6.q, r6.x, r6.f, wall=wall, task=task, L=L, max_pen=r6.max_penetration,
                       losses=r6.contact_losses, diverged=r6.diverged, samples=samples,
                       states={"qd": r6.qd, "w": r6.w, "x_d": r6.x_d}, lyapunov=lyapunov)
    m_d = None
    if _opts.controller == Controller.FULL:
        m_d = (float(np.linalg.eigvalsh(arm.operational(task.q0).B)[-1]) if _opts.desired_mass is None
               else float(_opts.desired_mass))
    common["desired_mass"] = m_d
    return _python_loop6(arm, gains, task, common, m_d=m_d, ctl=ctl, lyapunov=lyapunov, **timing)


def compiled_core_lacks6(sensor: SensorSpec, cspec: ControllerSpec) -> tuple[str, ...]:
    """What a digital loop has beyond the compiled 6-joint core's, by field name; empty when the
    core runs it.

    The core runs the whole digital loop of the Python loop (the sensor chain: digital or analog
    filter of order 1 or 2, the sensor delay; the integral variants; the set-point ramp; the
    computation delay) except sensor noise, which the 6-joint simulation does not model in
    either loop (:func:`simulate_arm6` refuses it by name before choosing one).

    Parameters
    ----------
    sensor : SensorSpec
        The force sensor.
    cspec : ControllerSpec
        The ``[controller]`` table (every key of it runs compiled).

    Returns
    -------
    tuple of str
        ``("sensor.noise_std",)`` for a noisy sensor, else ``()``.
    """
    del cspec  # every [controller] key runs compiled
    return ("sensor.noise_std",) if sensor.noise_std else ()


def _validated_loop6(o: Arm6RunOptions, sensor: SensorSpec, cspec: ControllerSpec, duration: float) -> None:
    """Refuse a sensor or controller table the 6-joint loop does not model, by name, before any work.

    Noise is not modelled at m = 6; a continuous-time run has no sampler, so no sensor chain,
    and it integrates the printed integral with a stepped set point (the variants and the ramp
    are the digital loop's).
    """
    T = float(o.sample_period)
    if sensor.noise_std:
        raise SpecError("sensor.noise_std", "sensor noise is not modelled in the 6-joint simulation (what noise "
                        "on the moment components of f means is not defined for it); remove sensor.noise_std.")
    if T == 0.0:
        asked = [name for name, v in (
            ("sensor", sensor.cutoff_hz is not None or bool(sensor.delay_samples)),
            ("controller.integral", cspec.integral != IntegralVariant.ALWAYS),
            ("controller.approach_speed_limit", cspec.approach_speed_limit is not None)) if v]
        if asked:
            raise SpecError(asked[0], "a continuous-time 6-joint run (sample_period = 0) has no sampled sensor, "
                            "integral variant or set-point ramp: those are the digital loop's; give a sample "
                            f"period T > 0 or remove {', '.join(asked)}.")
        return
    check_delay_within_run(sensor.delay_samples, T, duration)
    if sensor.cutoff_hz is not None:
        sensor.check_period(T, "sample_period")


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
    setup: _Setup | None = None

    @property
    def n6(self) -> Array:
        """The plane's normal in x = (p, L·φ): ``(n_p, 0₃)``."""
        return np.concatenate([self.n_p, np.zeros(3)])


def _task6(problem: Problem, arm: Arm6, branch: str, o: Arm6RunOptions,
           cspec: ControllerSpec | None = None) -> _Task6:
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
    # the set point (the 3-coordinate loop's _Setup): x_d, or with controller.approach_speed_limit
    # moved from the start to x_d along a straight line in x = (p, L·φ) at that speed, as the
    # exported controller does (its ramp starts at the x of the first sample)
    z6 = np.zeros(6)
    speed = None if cspec is None else cspec.approach_speed_limit
    setup = _Setup(q, z6, z6, x_d, x_d, 0.0, np.asarray(arm.coords(q), dtype=float), speed)
    return _Task6(q, x_d, f_d, n_p, x0p, k, x_inf, f_inf, phi_d, setup)


def _python_loop6(arm: Arm6, gains: Gains, task: _Task6, common: dict[str, Any], *, h: float, steps: int,
                  substeps: int, digital: bool, record_every: int, m_d: float | None = None,
                  ctl: SampleController | None = None, lyapunov: _Lyapunov6 | None = None) -> Arm6Result:
    """The reference loop: RK4 on ``(q, q̇, w)`` with Pinocchio's ABA (the module docstring);
    ``m_d`` given: full compensation (9)+(11) instead of the law (16). A digital run (``ctl``,
    :class:`lyapforce.simulation.digital.SampleController`) takes each sample's measured force,
    integral update and held command from the same code as the 3-coordinate loop."""
    import pinocchio as pin

    model, data = arm.model, arm.model.createData()
    f_d, n_p, x0p, k = task.f_d, task.n_p, task.x0p, task.k
    n6 = task.n6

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

    def torque_at(q: Array, qd: Array, w: Array, Jx: Array, x: Array, f: Array, x_d: Array) -> Array:
        if m_d is None:  # the law's joint torque τ = J_xᵀ (u − g) + g_Q (3c)-(3d)
            return Jx.T @ law16_operational(gains, x, Jx @ qd, x_d, f_d, f, w) + arm.gravity(q)
        # full compensation (9)+(11) in joint space: B_Q J_x⁻¹ (ũ/m_d − J̇_x q̇) + b_Q + J_xᵀ f
        ut = np.asarray(law_11(kp, kd, kf, ki, x, Jx @ qd, x_d, f_d, f, w), dtype=float)
        a = ut / m_d - arm.jacobian_x_dot_qd(q, qd)
        return arm.mass_matrix(q) @ np.linalg.solve(Jx, a) + arm.nonlinear_effects(q, qd) + Jx.T @ f

    def deriv(q: Array, qd: Array, w: Array, tau: Array | None) -> tuple[Array, Array, Array]:
        Jx, x = kinematics(q)
        f, _ = contact(x)
        if tau is None:  # continuous time: the law at this state, the integral a state of the ODE
            tau = torque_at(q, qd, w, Jx, x, f, task.x_d)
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

    def kin_x(q: Array) -> tuple[Array, Array]:  # (x, J_x), the order analog_period takes
        Jx, x = kinematics(q)
        return x, Jx

    def aba(q: Array, qd: Array, tau: Array) -> Array:
        return np.array(pin.aba(model, data, q, qd, tau))

    zero6 = np.zeros(6)
    T = h * substeps
    assert ctl is not None or not digital
    c0 = float(n6[:3] @ x0p)
    plant = ContactPlant(kin_x, aba, n6, c0, k)
    setup = task.setup
    ramp = digital and setup is not None and setup.ramp_speed is not None
    q, qd, w = task.q0.copy(), np.zeros(6), np.zeros(6)
    ts, qs, xs, fs = [0.0], [q.copy()], [arm.coords(q)], [contact(arm.coords(q))[0]]
    kept: dict[str, list[Array]] = {"qd": [qd.copy()], "w": [w.copy()], "x_d": [np.asarray(task.x_d, dtype=float)]}
    samples: dict[str, list[Any]] = {"t": [], "f_measured": [], "force_integral": [], "x_d": []}
    max_pen, losses, in_contact, diverged = 0.0, 0, False, False
    tau_held: Array | None = None
    x_d = task.x_d
    t0 = time.perf_counter()
    for i in range(steps):
        if digital and i % substeps == 0:
            # one sample of the digital loop (lyapforce.analysis.digital_loop): the set point,
            # the sensor chain, the command from the integral before its update, the integral
            # update, the computation delay (SampleController, the 3-coordinate loop's own)
            j = i // substeps
            if ramp:
                x_d = setup.setpoint(j * T)
            Jx, x = kinematics(q)
            f, _ = contact(x)
            fm = ctl.sense(j, f)
            tau = torque_at(q, qd, w, Jx, x, fm, x_d)
            samples["t"].append(j * T)
            samples["f_measured"].append(fm)
            samples["force_integral"].append(w)
            samples["x_d"].append(x_d)
            w = np.asarray(ctl.integrate(w, fm), dtype=float)
            tau_held = ctl.hold(tau)
        if digital and ctl.analog is not None:
            # the analog filter integrated with the plant over the step (the 3-coordinate loop's)
            q, qd, ctl.analog_state = analog_period(q, qd, ctl.analog_state, tau_held, h, 1, ctl.analog, plant)
        else:
            q, qd, w = rk4(q, qd, w, tau_held if digital else None)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))) or float(np.max(np.abs(qd))) > _QD_MAX:
            diverged = True
            break
        x = arm.coords(q)
        f, pen = contact(x)
        # contact, losses and the kept samples (fastsim6._contact_count counts them the same way)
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
            kept["qd"].append(qd.copy())
            kept["w"].append(np.array(w, dtype=float))
            kept["x_d"].append(np.asarray(x_d, dtype=float))
    wall = time.perf_counter() - t0
    sampled = {key: np.array(v) for key, v in samples.items()} if digital else None
    return _result(common, np.array(ts), np.array(qs), np.array(xs), np.array(fs), wall=wall, task=task,
                   L=arm.L, max_pen=max_pen, losses=losses, diverged=diverged, samples=sampled,
                   states={key: np.array(v) for key, v in kept.items()}, lyapunov=lyapunov)


def prepare6(problem: Problem, gains: Gains, arm: Arm6, steps: int, branch: str | None = None) -> bool:
    """Load the compiled 6-joint core into this process (forked workers inherit it): the C core
    (built on first use, about a second) when a compiler exists, else the numba kernel, compiled
    first when ``steps`` of 6-joint runs to come repay its compile.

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
        Whether a compiled core of the problem's loop is loaded (the C library, or the numba
        kernel of the continuous loop, or of the digital one when ``simulation.sample_period >
        0``: ``engine="auto"`` will use it); False, with nothing compiled, when the problem's
        digital loop has more than the cores run (:func:`compiled_core_lacks6`).
    """
    from lyapforce.simulation import ccore
    from lyapforce.simulation.coremodel import chain_reason

    if chain_reason(arm.model) is not None:
        return False
    T = float(problem.simulation.sample_period)
    if T > 0 and compiled_core_lacks6(problem.sensor, problem.controller):
        return False  # the problem's digital loop runs in the Python loop: nothing to compile for it
    if ccore.run6_reason(arm) is None:
        try:
            ccore.build()
            return True
        except ccore.CompilerError:
            pass  # the numba core next (the runs warn that the C core is not available)
    from lyapforce.simulation import fastsim6

    if fastsim6.unsupported_reason6(arm) is not None:
        return False
    if not (fastsim6.is_ready6(T > 0) or int(steps) >= fastsim6.COMPILE_WORTH_STEPS6):
        return False
    # one step (one sample of a digital loop, any sensor chain and variant: the kernel is the same
    # machine code for all) on the compiled engine loads, or compiles, the run's kernel into this process
    plain = dict(sensor=SensorSpec(), controller_spec=ControllerSpec()) if T > 0 else {}
    try:
        simulate_arm6(problem, gains, arm=arm, branch=branch, duration=T if T > 0 else DEFAULT_STEP,
                      sample_period=T, engine="compiled", **plain)
    except LyapforceError:  # a start the arm cannot reach is left to the runs, which report it
        return fastsim6.is_ready6(T > 0)
    return True


def _engine6(engine: Engine, arm: Arm6, steps: int, digital: bool = False) -> tuple[Engine, str]:
    """The loop a 6-DOF run uses and its compiled core (``"c"``, ``"numba"`` or ``""``, see
    :class:`Arm6RunOptions`), chosen as a 3-coordinate run's
    (:func:`lyapforce.simulation.simulate._pick_core`): the C core when a compiler exists, then
    the numba core (for "auto" when its kernel is ready or ``steps`` repay its compile;
    ``digital``: the run's kernel is the digital loop's, compiled and cached apart from the
    continuous one), then the Python loop."""
    if engine == Engine.PYTHON:
        return Engine.PYTHON, ""
    from lyapforce.simulation import ccore
    from lyapforce.simulation.coremodel import chain_reason

    def numba() -> tuple[str | None, bool]:  # imported only now: the C path never loads numba
        from lyapforce.simulation import fastsim6

        ready = fastsim6.is_ready6(digital) or steps >= fastsim6.COMPILE_WORTH_STEPS6
        return fastsim6.unsupported_reason6(arm), ready

    reason = chain_reason(arm.model)
    return _pick_core(engine, reason, ccore.run6_reason(arm) if reason is None else None, numba)


def _run_compiled6(core: str, model: Any, run: Any) -> tuple[Any, float]:
    """A 6-joint run on the compiled ``core`` (``"c"`` or ``"numba"``): its record and the loop's
    wall time (the numba kernel's load from its cache is not the run's time)."""
    if core == "c":
        from lyapforce.simulation import ccore

        t0 = time.perf_counter()
        return ccore.run6(model, run), time.perf_counter() - t0
    from lyapforce.simulation import fastsim6

    fastsim6.ensure_loaded6(model, run)
    t0 = time.perf_counter()
    r6 = fastsim6.run6(model, run)
    return r6, time.perf_counter() - t0


@dataclass(frozen=True, eq=False)
class _Lyapunov6:
    """What V(t) of a run needs besides its states: the arm, gains, ρ and whether the proof may
    apply (continuous time and the law (16), as for the 3-coordinate runs)."""

    arm: Arm6
    gains: Gains
    rho: float
    proof_may_apply: bool

    def along(self, task: _Task6, q: Array, x: Array, states: dict[str, Array]) -> Array:
        """V(t) = ½ zᵀPz (29)-(30) at m = 6 at every kept sample,
        :func:`lyapforce.analysis.closedloop.lyapunov_values` with B(x) and ẋ from
        :meth:`lyapforce.plant.operational.Arm6.inertias_x`."""
        from lyapforce.analysis.closedloop import EquilibriumInputs, lyapunov_values

        B, xdot = self.arm.inertias_x(q, states["qd"])
        at = EquilibriumInputs(task.n_p, task.x0p, task.k, states["x_d"], float(task.f_d[:3] @ task.n_p))
        return lyapunov_values(B, xdot, x, states["w"], gains=self.gains, rho=self.rho, at=at)


def _lyapunov6(arm: Arm6, gains: Gains, rho: float | None, task: _Task6, controller: Controller,
               digital: bool) -> _Lyapunov6 | None:
    """V(t)'s inputs when ρ is given (a certificate's), else None (not evaluated)."""
    if rho is None:
        return None
    return _Lyapunov6(arm, gains, float(rho), proof_may_apply=not digital and controller == Controller.PAPER)


def _result(common: dict[str, Any], t: Array, q: Array, x: Array, f: Array, *, wall: float, task: _Task6,
            L: float, max_pen: float, losses: int, diverged: bool,
            samples: dict[str, Array] | None = None, states: dict[str, Array] | None = None,
            lyapunov: _Lyapunov6 | None = None) -> Arm6Result:
    """The run's :class:`Arm6Result` from its kept samples (both loops); V(t) when ``lyapunov``."""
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
    V = None
    if lyapunov is not None and states is not None and not diverged:
        V = lyapunov.along(task, q, x, states)
    metrics = run_metrics(t, fn, delta, f_dn=float(task.f_d[:3] @ task.n_p), end=end, t_event=0.0, t_still=None,
                          V=V, proof_may_apply=lyapunov is not None and lyapunov.proof_may_apply)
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
    s = samples or {}
    return Arm6Result(summary=summary, t=t, q=q, x=x, f=f, t_samples=s.get("t"), f_measured=s.get("f_measured"),
                      force_integral=s.get("force_integral"), x_d=s.get("x_d"), V=V,
                      rho=None if lyapunov is None else lyapunov.rho)
