"""Closed-loop simulation of an arm pressing on an elastic plane; results as data.

The plant is the arm in joint space, eq. (1) with the contact force of eqs. (6)-(8)
on the right-hand side,

.. math::

    B_Q(q)\\ddot q + C_Q(q, \\dot q)\\dot q + g_Q(q) = \\tau - J^T(q) f, \\qquad
    f = k \\max(0, n^T(x - x_0))\\, n ,

with ``f`` the force the arm exerts on the environment (unilateral: the plane only
pushes while pressed). Two controllers act through ``tau = J^T u``, eq. (3d):

* ``"paper"`` -- the law (16), PD on position + gravity compensation + force
  feed-forward + PI on force:
  ``u = -k_D xdot + k_P (x_d - x) + g(x) + f_d + k_F (f_d - f) + k_I int(f_d - f)``.
  Because ``J^T g(x) = g_Q(q)`` (3c), ``tau = J^T (u - g) + g_Q``.
* ``"full"`` -- full dynamic compensation (9) with the new input (11):
  ``u = B M_d^{-1} u~ + C xdot + g + f`` with ``M_d = m_d I``. In joint space this is
  computed torque, ``tau = B_Q J^{-1}(u~/m_d - Jdot qdot) + C_Q qdot + g_Q + J^T f``,
  which gives ``M_d xddot = u~`` (10).

Both torques are the derivation's own (:func:`lyapforce.derivation.results.control_laws`, generated from
:mod:`lyapforce.derivation.symbolic`), in the Python loop and in the compiled core alike.

The controllers run digitally at a sample period ``T`` with zero-order hold (the
plant is integrated sample by sample with fixed-step RK4 or semi-implicit Euler), or
in continuous time (``T = 0``; the force integral is then a state of the ODE).

Digital runs follow the problem's ``[sensor]`` (noise, low-pass filter, delay of the force
signal: :class:`SensorModel`, the same filter as :func:`lyapforce.analysis.sampled.sensor_chain`).
Both kinds follow ``[controller]`` (:class:`lyapforce.spec.ControllerSpec`): the force integral
as printed (``always``), gated on contact (``in_contact``) or clamped (``clamped``), and an
optional speed limit on the set point (digital runs also its computation delay). In contact
the variants are the law (16); they differ in free space.

Each run returns a :class:`SimulationResult` holding the trajectories and
:class:`SimulationMetrics`, including the proof's Lyapunov function ``V(t)`` of eqs.
(29)-(30) evaluated along the run. A run that diverges (non-finite state, runaway) is
stopped at once and reported, with the reason and the time.

Imports flow one way: this module uses :mod:`lyapforce.spec`, :mod:`lyapforce.plant.robots`
and (for choosing gains) :mod:`lyapforce.analysis.conditions`, :mod:`lyapforce.gains.synthesis` and
:mod:`lyapforce.plant.bounds`; nothing here plots.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from lyapforce import tolerances as tol
from lyapforce.analysis.closedloop import (
    EquilibriumInputs,
    equilibrium,
    equilibrium_integral,
    lyapunov_values,
    plane_frame,
)
from lyapforce.derivation.results import control_laws
from lyapforce.errors import LyapforceError, SimulationError, SpecError
from lyapforce.plant.robots import Robot
from lyapforce.runtime.limits import check_simulation
from lyapforce.runtime.options import member, merged_options
from lyapforce.simulation.digital import (
    ContactPlant,
    SampleController,
    analog_period,
    sensor_filters,
)
from lyapforce.simulation.record import RunRecord
from lyapforce.spec import (
    Gains,
    IntegralVariant,
    Problem,
    RobotSpec,
    SensorSpec,
    check_delay_within_run,
    to_dict,
)
from lyapforce.status import Controller, Engine, Scenario

__all__ = [
    "CONTROLLERS",
    "SCENARIOS",
    "INTEGRATORS",
    "ENGINES",
    "SensorModel",
    "SimulationMetrics",
    "SimulationResult",
    "SimulationSummary",
    "equilibrium",
    "tangent_basis",
    "lyapunov_values",
    "simulation_problem",
    "run_metrics",
    "RunEnd",
    "POINT_MODEL_NOTE",
    "SimulationOptions",
    "simulate",
]

#: Controllers: the paper's law (16) and full compensation (9)+(11) (:class:`~lyapforce.status.Controller`).
CONTROLLERS = tuple(Controller)
#: Scenarios, see :func:`simulate` (:class:`~lyapforce.status.Scenario`).
SCENARIOS = tuple(Scenario)
#: Fixed-step integrators of the plant.
INTEGRATORS = ("rk4", "semi-implicit")
#: Simulation engines: the compiled core (:mod:`lyapforce.simulation.fastsim`) when it covers the
#: robot and its kernels are compiled ("auto"), always it ("compiled"), or the Python loop
#: (:class:`~lyapforce.status.Engine`).
ENGINES = tuple(Engine)

#: Integration step of continuous-time runs (``sample_period = 0``) when none is given, s.
DEFAULT_CONTINUOUS_STEP = 5.0e-4

Array = np.ndarray


# --------------------------------------------------------------------------- data
@dataclass(frozen=True)
class SensorModel(SensorSpec):
    """The force sensor of a digital run: the problem's ``[sensor]`` and the seed of its noise.

    A :class:`lyapforce.spec.SensorSpec` (cut-off, order, damping, delay, noise, where the
    filter acts: the one sensor the analysis and the simulation read) with the seed that makes
    a noisy run reproducible; the filter is that of
    :func:`lyapforce.analysis.sampled.sensor_chain` (digital) or
    :func:`lyapforce.analysis.sampled.filter_state_space` before the sampler (analog).

    Parameters
    ----------
    cutoff_hz, filter_order, damping, delay_samples, noise_std, filter
        As :class:`lyapforce.spec.SensorSpec`: cut-off f_c (Hz; None: no filter), 1 or 2,
        ζ, delay (samples: a shift register, before a digital filter and after an analog
        one), white noise per component (N), ``"digital"`` or ``"analog"``.
    seed : int
        Seed of the noise generator (runs are reproducible), >= 0.
    """

    seed: int = 0

    def __post_init__(self) -> None:
        super().__post_init__()
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise SpecError("seed", f"must be a whole number >= 0, got {self.seed!r}.")

    @classmethod
    def from_spec(cls, spec: SensorSpec, seed: int = 0) -> SensorModel:
        """The sensor of a problem's ``[sensor]`` table, with the noise seed ``seed``.

        Parameters
        ----------
        spec : SensorSpec
            Cut-off (Hz), filter order and damping, delay (samples), noise (N), filter kind.
        seed : int
            Seed of the noise generator.

        Returns
        -------
        SensorModel
        """
        return cls(**{f.name: getattr(spec, f.name) for f in fields(SensorSpec)}, seed=seed)

    @property
    def filter_time_constant(self) -> float:
        """Time constant ``τ_f = 1/(2π f_c)`` of the low-pass filter, s (0 without a filter)."""
        return 0.0 if self.cutoff_hz is None else 1.0 / (2.0 * math.pi * self.cutoff_hz)

    @property
    def active(self) -> bool:
        """Whether the sensor differs from an ideal one."""
        return self.noise_std > 0 or self.cutoff_hz is not None or self.delay_samples > 0


@dataclass(frozen=True)
class SimulationMetrics:
    """Scalar outcomes of one run (all in SI units).

    Attributes
    ----------
    final_force_error : float
        ``|n^T f(t_end) - f_dn|``, N (true contact force, not the measurement).
    final_force_rel_error : float or None
        The same divided by ``f_dn``; None when ``f_dn = 0``.
    final_tangential_error : float
        ``||(I - n n^T)(x_d - x(t_end))||``, m: should go to 0 (x_d is reachable
        along the plane).
    distance_to_equilibrium : float
        ``||x(t_end) - x_inf||`` with ``x_inf`` from eq. (12), m.
    force_overshoot : float
        ``max(0, max_t n^T f - f_dn)`` after the last set-point change, N.
    settling_time : float or None
        Time after the last set-point change (or the end of a set-point ramp) from which the
        normal force stays within
        ``max(SETTLING_FORCE_RTOL * f_dn, SETTLING_FORCE_ATOL)`` of ``f_dn``, s; None if
        it never settles within the run.
    contact_losses : int
        Transitions from contact (penetration > 0) to free space: bounces.
    max_penetration : float
        Largest ``n^T (x - x0)``, m.
    in_contact_at_end : bool
        Whether the run ends pressing on the plane.
    v_nonincreasing : bool or None
        Whether V(t) never grew by more than ``V_INCREASE_RTOL * max|V|`` between
        consecutive samples after the last set-point change, or after the end of a set-point
        ramp (a set-point change moves x_inf, so V jumps; a ramp moves it all along). Only evaluated where the proof applies: continuous-time run,
        the paper's controller, a certificate ρ, and contact throughout (penetration >=
        ``-CONTACT_DEPTH_ATOL`` at every sample). None otherwise.
    v_max_increase : float or None
        Largest increase of V between consecutive samples after the last set-point
        change, divided by ``max|V|`` there, for any run where V was computed.
    diverged : bool
        Whether the run was stopped because it diverged.
    divergence_reason : str or None
        Why ("non-finite state", "left the ... ball around x∞", "end-effector speed ...").
    divergence_time : float or None
        When, s.
    converged : bool
        Not diverged, ``|f_n - f_dn| <= FINAL_FORCE_RTOL * max(f_dn, 1 N)`` and
        ``||x - x_inf|| <= FINAL_POSITION_ATOL`` at the end of the run.
    peak_force : float
        Largest normal contact force ``max_t n^T f`` over the whole run, N (0 if never in
        contact).
    contact_loss_time : float
        Time spent out of contact after the first contact, s (0 when contact, once made, is
        never lost).
    """

    final_force_error: float
    final_force_rel_error: float | None
    final_tangential_error: float
    distance_to_equilibrium: float
    force_overshoot: float
    settling_time: float | None
    contact_losses: int
    max_penetration: float
    in_contact_at_end: bool
    v_nonincreasing: bool | None
    v_max_increase: float | None
    diverged: bool
    divergence_reason: str | None
    divergence_time: float | None
    converged: bool
    peak_force: float = 0.0
    contact_loss_time: float = 0.0


@dataclass(frozen=True)
class SimulationSummary:
    """Everything of a run but the trajectories (what ``lyapforce simulate --json`` prints).

    Attributes
    ----------
    scenario, controller, robot : str
        What was run.
    gains : Gains
        The gains used.
    rho : float or None
        The certificate's ρ used for V(t), 1/s.
    stiffness : float
        k of the run, N/m.
    normal, point : list of float
        The plane of the run.
    x_d : list of float
        Final position set point, m.
    f_d : list of float
        Force set point, N.
    x_inf, f_inf : list of float
        Predicted equilibrium, eqs. (12)-(13).
    x_final, f_final : list of float
        Position and contact force at the end of the run.
    duration : float
        Simulated time actually covered (shorter than asked when the run diverged), s.
    sample_period : float
        Controller period T, s (0: continuous time).
    step : float
        Integration step, s.
    integrator : str
        ``"rk4"`` or ``"semi-implicit"``.
    wall_time : float
        Wall-clock time of the integration loop, s (loading the compiled kernels from numba's
        cache, once per process, is not part of it).
    metrics : SimulationMetrics
        Outcomes.
    engine : Engine
        Which loop ran: ``"compiled"`` (a compiled core) or ``"python"``.
    core : str
        Which compiled core ran: ``"c"`` (:mod:`lyapforce.simulation.ccore`), ``"numba"``
        (:mod:`lyapforce.simulation.fastsim`), or ``""`` for the Python loop.
    """

    scenario: Scenario
    controller: Controller
    robot: str
    gains: Gains
    rho: float | None
    stiffness: float
    normal: list[float]
    point: list[float]
    x_d: list[float]
    f_d: list[float]
    x_inf: list[float]
    f_inf: list[float]
    x_final: list[float]
    f_final: list[float]
    duration: float
    sample_period: float
    step: float
    integrator: str
    wall_time: float
    metrics: SimulationMetrics
    engine: Engine = Engine.PYTHON
    core: str = ""


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Trajectories and metrics of one closed-loop run.

    Arrays have one row per recorded sample (control samples of a digital run,
    integration steps of a continuous one). Compare results by their fields, not
    with ``==`` (they hold arrays).

    Attributes
    ----------
    t : (N,) array
        Time, s.
    q, qd : (N, 3) arrays
        Joint positions and velocities.
    x, xdot : (N, 3) arrays
        Operational point position (m) and velocity (m/s).
    f : (N, 3) array
        True contact force on the environment, N.
    f_measured : (N, 3) array
        Force used by the controller (noise and filter applied), N.
    u : (N, 3) array
        Operational-space command ``u = J^{-T} tau``, eq. (3d), N (held over the next
        sample in a digital run).
    tau : (N, 3) array
        Joint torques, N m.
    force_integral : (N, 3) array
        ``int_0^t (f_d - f) dt`` as the controller holds it, N s.
    x_d : (N, 3) array
        Position set point in force at each sample, m.
    V : (N,) array or None
        Lyapunov function (29)-(30) with ``B = B(x)``, ``e = x_inf - x`` and ``s_n`` of
        eq. (22); None when no ρ was given. It is the proof's function only while in
        contact.
    x_inf, f_inf : (3,) arrays
        Predicted equilibrium, eqs. (12)-(13), for the final set point.
    summary : SimulationSummary
        Settings and metrics.
    """

    t: Array
    q: Array
    qd: Array
    x: Array
    xdot: Array
    f: Array
    f_measured: Array
    u: Array
    tau: Array
    force_integral: Array
    x_d: Array
    V: Array | None
    x_inf: Array
    f_inf: Array
    summary: SimulationSummary

    @property
    def metrics(self) -> SimulationMetrics:
        """The run's :class:`SimulationMetrics`."""
        return self.summary.metrics

    def to_dict(self, *, arrays: bool = False) -> dict[str, Any]:
        """JSON-ready form: the summary, and the trajectories when ``arrays`` is true.

        Parameters
        ----------
        arrays : bool
            Include the trajectories (large).
        """
        out = to_dict(self.summary)
        if arrays:
            for name in ("t", "q", "qd", "x", "xdot", "f", "f_measured", "u", "tau",
                         "force_integral", "x_d", "V"):
                out[name] = to_dict(getattr(self, name))
        return out


# --------------------------------------------------------------------------- geometry
def tangent_basis(n: Array) -> tuple[Array, Array]:
    """Unit vectors ``(p1, p2)`` tangent to the plane with normal ``n``, eq. (7).

    The first two columns of :func:`lyapforce.analysis.closedloop.plane_frame` (the one frame of (7)),
    so ``R = (p1 p2 n)`` is a right-handed rotation.

    Parameters
    ----------
    n : (3,) array
        Normal of the plane (normalised here).
    """
    n = np.asarray(n, dtype=float)
    R = plane_frame(n / np.linalg.norm(n))
    return R[:, 0], R[:, 1]


# equilibrium (x_inf of (12)) and lyapunov_values (V of (29) along a run, with s_n of (22))
# are those of lyapforce.analysis.closedloop (lambdified from lyapforce.derivation.symbolic), imported above.


# --------------------------------------------------------------------------- setup
@dataclass(frozen=True)
class _Setup:
    q0: Array
    qd0: Array
    integral0: Array
    x_d0: Array
    x_d1: Array
    t_switch: float
    ramp_from: Array | None = None
    ramp_speed: float | None = None

    @property
    def still_from(self) -> float:
        """When x_d stops moving, s: ``t_switch`` for a step, the end of the ramp otherwise
        (settling and V(t) are judged from then on: before it x∞ moves with x_d)."""
        if self.ramp_speed is None or self.ramp_from is None:
            return self.t_switch
        return self.t_switch + float(np.linalg.norm(self.x_d1 - self.ramp_from)) / self.ramp_speed

    def setpoint(self, t: float) -> Array:
        """x_d at time t: stepped at ``t_switch``, or moved there at ``ramp_speed`` m/s."""
        if t < self.t_switch - 1e-12:
            return self.x_d0
        if self.ramp_speed is None or self.ramp_from is None:
            return self.x_d1
        d = self.x_d1 - self.ramp_from
        L = float(np.linalg.norm(d))
        if L == 0.0:
            return self.x_d1
        return self.ramp_from + min(1.0, self.ramp_speed * (t - self.t_switch) / L) * d


def _initial_conditions(
    robot: Robot,
    problem: Problem,
    scenario: Scenario,
    gains: Gains,
    *,
    k: float,
    n: Array,
    x0: Array,
    f_dn: float,
    tangential_offset: float,
    setpoint_step: float,
    duration: float,
    branch: str,
    q_guess: Array | None,
    approach_speed: float | None = None,
) -> _Setup:
    x_d = np.array(problem.task.position, dtype=float)
    p1, _ = tangent_basis(n)
    nn = np.outer(n, n)
    on_plane = nn @ x0 + (np.eye(3) - nn) @ x_d  # projection of x_d on the plane
    zero = np.zeros(3)
    if scenario == Scenario.CONTACT:
        # At rest on the undeformed plane (zero force), off x_d along the plane.
        x_start, integral0, x_d1, t_switch = on_plane + tangential_offset * p1, zero, x_d, 0.0
    elif scenario == Scenario.UNPLANNED:
        # In free space, start_offset off the plane along -n; x_d lies behind the plane.
        x_start = on_plane - problem.simulation.start_offset * n + tangential_offset * p1
        integral0, x_d1, t_switch = zero, x_d, 0.0
    elif scenario == Scenario.SETPOINT:
        # At the exact equilibrium (12) with the integral at its equilibrium value, then
        # x_d steps along the plane at a third of the run.
        x_start, _ = equilibrium(n, x0, k, x_d, f_dn)
        integral0 = equilibrium_integral(gains, n=n, x0=x0, k=k, x_d=x_d, f_dn=f_dn)
        x_d1, t_switch = x_d + setpoint_step * p1, duration / 3.0
    else:  # pragma: no cover - validated by the caller
        raise SpecError("scenario", f"unknown scenario {str(scenario)!r}.")
    try:
        q0 = np.asarray(robot.ik(x_start, branch=branch, q_guess=q_guess), dtype=float)
    except LyapforceError as exc:
        raise SimulationError(
            f"cannot place the arm at the start of the {str(scenario)!r} scenario, x = {x_start.round(4).tolist()}: "
            f"{exc}. Move task.position or environment.point inside the workspace."
        ) from None
    # The approach-speed limit moves x_d from the start (or the old set point) at that speed.
    ramp_from = x_start if scenario != Scenario.SETPOINT else x_d
    return _Setup(q0, np.zeros(3), integral0, x_d, x_d1, t_switch, ramp_from, approach_speed)


#: Said wherever a raw-bounds problem is simulated on the analytic point model.
POINT_MODEL_NOTE = (
    "The problem gives raw bounds and no [robot]: the simulations use the analytic point "
    "model (robot.name = \"point\")."
)


def simulation_problem(problem: Problem) -> tuple[Problem, str | None]:
    """The problem simulations run on: a raw-bounds problem gets the analytic point model.

    ``simulate``, ``campaign`` and the main job's report all use this, so a problem file
    with a ``[bounds]`` table and no ``[robot]`` is simulated the same way everywhere.

    Parameters
    ----------
    problem : Problem
        The design problem.

    Returns
    -------
    (Problem, str or None)
        The problem to simulate and, when the point model was substituted,
        :data:`POINT_MODEL_NOTE`.
    """
    if problem.robot is not None:
        return problem, None

    return replace(problem, robot=RobotSpec(name="point")), POINT_MODEL_NOTE


def _robot_for(problem: Problem) -> Robot:
    if problem.robot is None:
        raise SpecError(
            "robot",
            "a simulation needs an arm model: add a [robot] table (name = \"ur5\", or \"point\" "
            "for the analytic point model) and a [workspace].",
        )
    from lyapforce.plant.robots import load_robot

    return load_robot(problem.robot)


@dataclass(frozen=True)
class SimulationOptions:
    """How one run of :func:`simulate` is made; every default of a run lives here.

    Parameters
    ----------
    controller : Controller
        The law (16), or full compensation (9)+(11).
    scenario : Scenario
        ``"contact"``: from rest on the undeformed plane (zero force), ``tangential_offset``
        m from x_d along the plane; ``"unplanned"``: from rest in free space,
        ``problem.simulation.start_offset`` m off the plane along -n (x_d lies behind
        the plane, which the controller does not know); ``"setpoint"``: from the exact
        equilibrium (12) with the force integral at its equilibrium value, then x_d
        steps by ``setpoint_step`` m along the plane at a third of the run.
    duration : float, optional
        Simulated time, s; default ``problem.simulation.duration``.
    sample_period : float, optional
        Controller period T, s, with zero-order hold; 0 for continuous time. Default
        ``problem.simulation.sample_period``.
    step : float, optional
        Integration step of a continuous-time run, s (default
        :data:`DEFAULT_CONTINUOUS_STEP`). Digital runs integrate ``substeps`` steps per
        sample.
    substeps : int
        Plant integration steps per control sample (digital runs).
    integrator : {"rk4", "semi-implicit"}
        Fixed-step classical Runge-Kutta, or semi-implicit (symplectic) Euler.
    sensor : SensorModel, optional
        Force-sensor noise, filter and delay (digital runs only); default the problem's
        ``[sensor]`` (:meth:`SensorModel.from_spec`).
    desired_mass : float, optional
        m_d of the full-compensation law (9), kg. Default: the largest eigenvalue of
        B(x) at the start (so the compensated arm keeps its heaviest inertia).
    tangential_offset : float
        Start offset from x_d along the plane (contact and unplanned scenarios), m.
    setpoint_step : float
        Size of the set-point change of the ``"setpoint"`` scenario, m.
    q_guess : (3,) array, optional
        Initial guess for the inverse kinematics of the start.
    compute_lyapunov : bool
        Evaluate V(t) (needs ``rho``).
    engine : Engine
        ``"compiled"``: a compiled loop (Pinocchio arms with revolute/prismatic joints and the
        point model; the same trajectories as the Python loop to rounding): the C core of
        :mod:`lyapforce.simulation.ccore` when a C compiler exists (built on first use, about a
        second, then cached), else the numba core of :mod:`lyapforce.simulation.fastsim`;
        ``"python"``: the reference loop around the robot's methods; ``"auto"``: the C core
        when it covers the robot and a compiler exists, else the numba core when its kernels
        are compiled already (in this process or numba's disk cache;
        :func:`lyapforce.simulation.fastsim.prepare` compiles them when the work repays the
        one-off compile), else the Python loop. ``summary.engine`` says which loop ran and
        ``summary.core`` which compiled core.
    controller_spec : ControllerSpec, optional
        Integral variant and approach-speed limit of the set point; default
        ``problem.controller``. In contact every variant is the law (16) (same steady state
        (12)–(13)); they differ in free space. Non-``always`` variants need T > 0.
    """

    controller: Controller = Controller.PAPER
    scenario: Scenario = Scenario.CONTACT
    duration: float | None = None
    sample_period: float | None = None
    step: float | None = None
    substeps: int = 1
    integrator: str = "rk4"
    sensor: SensorModel | None = None
    desired_mass: float | None = None
    tangential_offset: float = 0.01
    setpoint_step: float = 0.05
    q_guess: Array | None = None
    compute_lyapunov: bool = True
    engine: Engine = Engine.AUTO
    controller_spec: Any = None

    def __post_init__(self) -> None:
        # a switch given as its string is taken as its member; an unknown one is refused by name
        object.__setattr__(self, "controller", member(Controller, self.controller, "controller", "controller"))
        object.__setattr__(self, "scenario", member(Scenario, self.scenario, "scenario", "scenario"))
        object.__setattr__(self, "engine", member(Engine, self.engine, "engine", "engine"))


# --------------------------------------------------------------------------- simulate
def simulate(
    problem: Problem,
    gains: Gains,
    options: SimulationOptions | None = None,
    *,
    rho: float | None = None,
    robot: Robot | None = None,
    **settings: Any,
) -> SimulationResult:
    """Simulate the arm of ``problem`` under a force/position controller.

    How the run is made (controller, scenario, duration, period, integrator, sensor, engine,
    ...) is a :class:`SimulationOptions`; its fields may also be given as keywords, which
    override ``options`` (``simulate(problem, gains, controller="full")``).

    Parameters
    ----------
    problem : Problem
        Robot, plane (``normal``, ``point``, nominal ``stiffness``), task (x_d, f_dn)
        and simulation settings (duration, sample period, start offset).
    gains : Gains
        k_P, k_D, k_F, k_I.
    rho : float, optional
        ρ of the gains' certificate, used for V(t). None: V is not computed.
    robot : Robot, optional
        A loaded arm model (saves loading it again); default ``load_robot(problem.robot)``.
    options : SimulationOptions, optional
        How the run is made; default ``SimulationOptions()``.
    **settings
        Fields of :class:`SimulationOptions`, each overriding ``options``.

    Returns
    -------
    SimulationResult

    Raises
    ------
    SpecError
        For an unknown controller, scenario, integrator or engine, bad settings, or
        ``engine="compiled"`` for a robot the compiled core does not cover.
    SimulationError
        If the start configuration cannot be reached.
    """
    opts = merged_options(SimulationOptions, options, settings, owner="simulate")
    controller, scenario, duration = opts.controller, opts.scenario, opts.duration
    sample_period, step, substeps, integrator = opts.sample_period, opts.step, opts.substeps, opts.integrator
    sensor, desired_mass, q_guess, engine = opts.sensor, opts.desired_mass, opts.q_guess, opts.engine
    tangential_offset, setpoint_step = opts.tangential_offset, opts.setpoint_step
    compute_lyapunov, controller_spec = opts.compute_lyapunov, opts.controller_spec
    if problem.six_dof:  # [six-dof] hook: the 6-joint arm has its own simulation
        raise SpecError("robot.dof", "this simulation runs the 3-coordinate model; a 6-DOF problem ([robot] dof = 6) "
                                     "is simulated by lyapforce.simulation.arm6.simulate_arm6 (`lyapforce simulate`).")
    if integrator not in INTEGRATORS:
        raise SpecError("integrator", f"unknown integrator {integrator!r}; choose one of {', '.join(INTEGRATORS)}.")
    if rho is not None and not (math.isfinite(rho) and rho > 0):
        raise SpecError("rho", f"must be a positive number (1/s), got {rho!r}.")
    plan = _validated_timing(problem, duration, sample_period, step, substeps, sensor, controller_spec)
    robot = _robot_for(problem) if robot is None else robot
    ctx = _run_setup(problem, robot, gains, plan, scenario=scenario, controller=controller,
                     tangential_offset=tangential_offset, setpoint_step=setpoint_step, q_guess=q_guess,
                     desired_mass=desired_mass)
    law = _make_law(robot, controller, gains, ctx.f_d, ctx.m_d)
    engine, core = _choose_engine(engine, robot)  # every loop runs every digital-loop feature: the arm decides
    if core == "numba":  # the kernels' load from numba's cache is not the run's time (the C path skips numba)
        from lyapforce.simulation.fastsim import ensure_loaded

        ensure_loaded(digital=plan.T > 0)
    t0 = time.perf_counter()
    rec = _run(robot, controller, gains, law, ctx, plan, engine=engine, integrator=integrator, core=core)
    wall = time.perf_counter() - t0
    return _assemble(
        robot, problem, rec, gains=gains, rho=rho, controller=controller, scenario=scenario,
        n=ctx.n, x0=ctx.x0, k=ctx.k, f_dn=ctx.f_dn, x_inf=ctx.x_inf, f_inf=ctx.f_inf, T=plan.T, h=plan.h,
        integrator=integrator, wall=wall, t_event=ctx.setup.t_switch, t_still=ctx.setup.still_from,
        compute_lyapunov=compute_lyapunov,
        engine=engine, core=core,
    )


@dataclass(frozen=True, eq=False)
class _Timing:
    """A run's validated timing, sensor and controller variant (step 1 of :func:`simulate`).

    ``T`` is the sample period (0: continuous time), ``h`` the integration step, ``sensor``
    the :class:`SensorModel` and ``cspec`` the controller specification the run uses.
    """

    duration: float
    T: float
    h: float
    substeps: int
    sensor: SensorModel
    cspec: Any


def _validated_timing(
    problem: Problem, duration: float | None, sample_period: float | None, step: float | None,
    substeps: int, sensor: SensorModel | None, controller_spec: Any,
) -> _Timing:
    """Validate the run's duration, period, steps, sensor and integral variant, before any work."""
    sim = problem.simulation
    duration = sim.duration if duration is None else float(duration)
    if not (math.isfinite(duration) and duration > 0):
        raise SpecError("simulation.duration", f"must be > 0 s, got {duration!r}.")
    T = sim.sample_period if sample_period is None else float(sample_period)
    if not (math.isfinite(T) and T >= 0):
        raise SpecError("simulation.sample_period", f"must be >= 0 s (0: continuous time), got {T!r}.")
    if T > duration:
        raise SpecError("simulation.sample_period", f"T = {T!r} s exceeds the duration {duration!r} s.")
    if int(substeps) < 1:
        raise SpecError("substeps", f"must be >= 1, got {substeps!r}.")
    sensor = SensorModel.from_spec(problem.sensor) if sensor is None else sensor
    cspec = problem.controller if controller_spec is None else controller_spec
    if T == 0 and sensor.active:
        raise SpecError("sensor", "noise and filter model a sampled sensor: give a sample period T > 0.")
    if T > 0:  # a delay longer than this run never delivers a sample: refused, with its length
        check_delay_within_run(sensor.delay_samples, T, duration)
    if T > 0 and sensor.cutoff_hz is not None:  # the load-time check, at the period of this run
        sensor.check_period(
            T, "simulation.sample_period" if sample_period is None else "sample_period")
    if T > 0:
        h = T / int(substeps)
    else:
        h = DEFAULT_CONTINUOUS_STEP if step is None else float(step)
        if not (math.isfinite(h) and 0 < h <= duration):
            raise SpecError("step", f"must be in (0, duration] s, got {step!r}.")
    check_simulation(duration, h)  # refuse runaway work (--sample-period 1e-9) before it starts
    return _Timing(duration=duration, T=T, h=h, substeps=int(substeps), sensor=sensor, cspec=cspec)


@dataclass(frozen=True, eq=False)
class _RunContext:
    """The plane, the force set point, the start (``setup``), the equilibrium and m_d of a run (step 2)."""

    n: Array
    x0: Array
    k: float
    f_dn: float
    f_d: Array
    setup: _Setup
    x_inf: Array
    f_inf: Any
    m_d: float | None


def _run_setup(
    problem: Problem, robot: Robot, gains: Gains, plan: _Timing, *, scenario: Scenario, controller: Controller,
    tangential_offset: float, setpoint_step: float, q_guess: Any, desired_mass: float | None,
) -> _RunContext:
    """The run's start configuration, equilibrium and (for ``"full"``) desired mass m_d."""
    env = problem.environment
    n, x0, k = env.n, env.x0, float(env.stiffness)
    f_dn = float(problem.task.force)
    f_d = f_dn * n
    from lyapforce.plant.bounds import simulation_branch  # "worst": the branch of the largest λ_M

    branch = simulation_branch(problem, robot)
    setup = _initial_conditions(
        robot, problem, scenario, gains, k=k, n=n, x0=x0, f_dn=f_dn,
        tangential_offset=float(tangential_offset), setpoint_step=float(setpoint_step),
        duration=plan.duration, branch=branch, q_guess=q_guess,
        approach_speed=plan.cspec.approach_speed_limit,
    )
    x_inf, f_inf = equilibrium(n, x0, k, setup.x_d1, f_dn)
    m_d = None
    if controller == Controller.FULL:
        if desired_mass is None:
            Jq = robot.jacobian(setup.q0)
            Jinv = np.linalg.inv(Jq)
            m_d = float(np.linalg.eigvalsh(Jinv.T @ robot.mass_matrix(setup.q0) @ Jinv)[-1])
        else:
            m_d = float(desired_mass)
            if not (math.isfinite(m_d) and m_d > 0):
                raise SpecError("desired_mass", f"must be > 0 kg, got {desired_mass!r}.")
    return _RunContext(n=n, x0=x0, k=k, f_dn=f_dn, f_d=f_d, setup=setup, x_inf=x_inf, f_inf=f_inf, m_d=m_d)


def _run(
    robot: Robot, controller: str, gains: Gains, law: Law, ctx: _RunContext, plan: _Timing, *,
    engine: Engine, integrator: str, core: str = "numba",
) -> RunRecord:
    """Step 3 of :func:`simulate`: the run on its engine — compiled core (``core`` "c" or
    "numba"), digital loop or continuous loop."""
    n, x0, k, f_d, x_inf, setup = ctx.n, ctx.x0, ctx.k, ctx.f_d, ctx.x_inf, ctx.setup
    if engine == Engine.COMPILED:
        return _run_compiled(
            robot, controller, gains, ctx.m_d, setup, n=n, x0=x0, k=k, f_d=f_d, x_inf=x_inf, T=plan.T,
            h=plan.h, substeps=plan.substeps, duration=plan.duration, integrator=integrator,
            sensor=plan.sensor, cspec=plan.cspec, f_dn=ctx.f_dn, core=core,
        )
    if plan.T > 0:
        return _run_digital(
            robot, law, setup, n=n, x0=x0, k=k, f_d=f_d, x_inf=x_inf, T=plan.T,
            substeps=plan.substeps, duration=plan.duration, integrator=integrator, sensor=plan.sensor,
            cspec=plan.cspec, f_dn=ctx.f_dn,
        )
    return _run_continuous(
        robot, law, setup, n=n, x0=x0, k=k, f_d=f_d, x_inf=x_inf, h=plan.h,
        duration=plan.duration, integrator=integrator, cspec=plan.cspec, f_dn=ctx.f_dn,
    )


# The control law as a function of the sampled measurements. Returns the joint torque.
Law = Callable[[Array, Array, Array, Array, Array, Array, Array], Array]


def _make_law(robot: Robot, controller: str, gains: Gains, f_d: Array, m_d: float | None) -> Law:
    """The law of ``controller`` as a function of one sample's measurements, returning the torque.

    The torque itself is the derivation's (:func:`lyapforce.derivation.results.control_laws`, generated from
    :mod:`lyapforce.derivation.symbolic`; the compiled core runs the same functions): here the robot only
    supplies ``J``, ``g_Q`` (and for full compensation ``B_Q``, ``C_Q q̇ + g_Q``, ``J̇ q̇``).
    """
    laws = control_laws()
    kp, kd, kf, ki = gains.kp, gains.kd, gains.kf, gains.ki
    gravity = robot.gravity
    fd = [float(v) for v in f_d]
    if controller == Controller.PAPER:
        law_16 = laws.paper

        def paper(q: Array, qd: Array, x: Array, J: Array, xdot: Array, f: Array, integral: Array,
                  x_d: Array) -> Array:
            # (16) through tau = J^T (u - g) + g_Q (3c)-(3d); Python floats, not numpy scalars
            return np.array(law_16(kp, kd, kf, ki, x.tolist(), xdot.tolist(), x_d.tolist(), fd,
                                   f.tolist(), integral.tolist(), J.tolist(), gravity(q).tolist()))

        return paper

    mass, coriolis, jdot = robot.mass_matrix, robot.coriolis_matrix, robot.jacobian_dot
    law_9, md = laws.full, float(m_d)  # type: ignore[arg-type]

    def full(q: Array, qd: Array, x: Array, J: Array, xdot: Array, f: Array, integral: Array,
             x_d: Array) -> Array:
        # (9) with the input (11) in joint space: B_Q J^-1 (u~/m_d - Jdot qdot) + C_Q qdot + g_Q + J^T f
        bias = coriolis(q, qd) @ qd + gravity(q)
        return np.array(law_9(kp, kd, kf, ki, md, x.tolist(), xdot.tolist(), x_d.tolist(), fd,
                              f.tolist(), integral.tolist(), J.tolist(), mass(q).tolist(),
                              bias.tolist(), (jdot(q, qd) @ qd).tolist()))

    return full


@dataclass
class _Record:
    """The Python loops' samples as they are taken; :meth:`finish` gives the run's :class:`RunRecord`."""

    t: list[float] = field(default_factory=list)
    q: list[Array] = field(default_factory=list)
    qd: list[Array] = field(default_factory=list)
    x: list[Array] = field(default_factory=list)
    J: list[Array] = field(default_factory=list)
    xdot: list[Array] = field(default_factory=list)
    f: list[Array] = field(default_factory=list)
    fm: list[Array] = field(default_factory=list)
    tau: list[Array] = field(default_factory=list)
    integral: list[Array] = field(default_factory=list)
    xd: list[Array] = field(default_factory=list)
    t_diverged: float | None = None
    x_diverged: Array | None = None
    xdot_diverged: Array | None = None

    def add(self, t: float, q: Array, qd: Array, x: Array, J: Array, xdot: Array, f: Array,
            fm: Array, tau: Array, integral: Array, x_d: Array) -> None:
        """Record one sample of both loops (the state the law acted on, and its output)."""
        self.t.append(t)
        self.q.append(q)
        self.qd.append(qd)
        self.x.append(x)
        self.J.append(J)
        self.xdot.append(xdot)
        self.f.append(f)
        self.fm.append(fm)
        self.tau.append(tau)
        self.integral.append(integral)
        self.xd.append(x_d)

    def diverges(self, t: float, x: Array, xdot: Array, x_inf: Array, r2: float,
                 v2max: float) -> bool:
        """Whether the sample at ``t`` fails the divergence test (recording where, when it does)."""
        ex = x - x_inf
        if ex @ ex < r2 and xdot @ xdot < v2max:  # False for NaN too
            return False
        self.t_diverged, self.x_diverged, self.xdot_diverged = t, x, xdot
        return True

    def finish(self) -> RunRecord:
        """The samples as arrays: the record the compiled core returns too."""
        return RunRecord(
            np.asarray(self.t), np.array(self.q), np.array(self.qd), np.array(self.x), np.array(self.J),
            np.array(self.xdot), np.array(self.f), np.array(self.fm), np.array(self.tau),
            np.array(self.integral), np.array(self.xd), self.t_diverged, self.x_diverged, self.xdot_diverged,
        )


def _divergence_reason(rec: RunRecord, x_inf: Array) -> str | None:
    """Why the run stopped early (None when it did not)."""
    if rec.t_diverged is None:
        return None
    return _divergence(rec.x_diverged, rec.xdot_diverged, x_inf)


def _sense(kin: Callable[[Array], tuple[Array, Array]], q: Array, qd: Array, n: Array, c0: float,
           k: float, zero: Array) -> tuple[Array, Array, Array, float, Array]:
    """What a sample measures: x, J, ``ẋ = J q̇``, the penetration ``δ = nᵀx − nᵀx₀`` and the
    contact force ``f = k δ n`` of (6)/(8) (zero off the plane)."""
    x, J = kin(q)
    delta = float(n @ x) - c0
    return x, J, J @ qd, delta, (k * delta) * n if delta > 0.0 else zero


def _divergence(x: Array, xdot: Array, x_inf: Array) -> str:
    """Why a sample failed the divergence test of the loops."""
    ex = x - x_inf
    d2 = float(ex @ ex)
    v2 = float(xdot @ xdot)
    if not (math.isfinite(d2) and math.isfinite(v2)):
        return "non-finite state"
    if d2 >= tol.DIVERGENCE_DISTANCE**2:
        return f"left the {tol.DIVERGENCE_DISTANCE:g} m ball around x∞"
    return f"end-effector speed above {tol.DIVERGENCE_SPEED:g} m/s"


def _samples(setup: _Setup, sensor: SensorModel, T: float,
             duration: float) -> tuple[int, int, Array | None]:
    """The sample grid of a digital run (Python and compiled loops alike): the number of
    periods, the first sample at or after the set-point change, and the seeded sensor noise of
    every sample (None without noise)."""
    steps = int(round(duration / T))
    i_switch = int(math.ceil(setup.t_switch / T - 1e-9)) if setup.t_switch > 0 else 0
    noise = None
    if sensor.noise_std > 0:
        noise = np.random.default_rng(sensor.seed).normal(0.0, sensor.noise_std, size=(steps + 1, 3))
    return steps, i_switch, noise


def _run_digital(
    robot: Robot, law: Law, setup: _Setup, *, n: Array, x0: Array, k: float, f_d: Array,
    x_inf: Array, T: float, substeps: int, duration: float, integrator: str, sensor: SensorModel,
    cspec: Any = None, f_dn: float = 0.0,
) -> RunRecord:
    """Sample-by-sample loop: measure, control, hold tau over T, integrate the plant.

    One sample is :class:`lyapforce.simulation.digital.SampleController`'s (the 6-joint loop's
    too): the measurement through the sensor's delay and filter
    (:func:`lyapforce.analysis.sampled.sensor_chain`, the analysis' own), the force integral as
    ``cspec.integral`` says (:class:`lyapforce.spec.ControllerSpec`: ``always`` as printed in
    (16), ``in_contact`` held while the measured normal force is at or below the threshold,
    ``clamped`` to ``‖∫‖ <= integral_limit``) and the computation delay; the law (16) (or full
    compensation) between them is ``law``.
    """
    kin = robot.kinematics  # (x, J) in one pass (one Pinocchio call for Pinocchio arms)
    aba = robot.forward_dynamics
    c0 = float(n @ x0)
    zero = np.zeros(3)
    steps, i_switch, noise = _samples(setup, sensor, T, duration)
    h = T / substeps
    # The digital loop's state-update convention (lyapforce.analysis.digital_loop): analog
    # filter before the sampler, delay line, digital filter, command from the integral before
    # its update, integral update, computation delay, hold.
    ctl = SampleController(sensor, T, cspec, n=n, f_d=f_d, f_dn=f_dn, noise=noise)
    analog = ctl.analog
    plant = ContactPlant(kin, aba, n, c0, k)
    ramp = setup.ramp_speed is not None
    rec = _Record()
    q, qd = setup.q0.copy(), setup.qd0.copy()
    integral = setup.integral0.copy()
    x_d = setup.x_d0 if i_switch > 0 else setup.x_d1
    rk4 = integrator == "rk4"
    r2, v2max = tol.DIVERGENCE_DISTANCE**2, tol.DIVERGENCE_SPEED**2

    def accel(q: Array, qd: Array, tau: Array) -> Array:
        x, J = kin(q)
        delta = float(n @ x) - c0
        if delta > 0.0:
            tau = tau - (k * delta) * (J.T @ n)
        return aba(q, qd, tau)

    for i in range(steps + 1):
        t = i * T
        if ramp:
            x_d = setup.setpoint(t)
        elif i == i_switch:
            x_d = setup.x_d1
        x, J, xdot, delta, f = _sense(kin, q, qd, n, c0, k, zero)
        if rec.diverges(t, x, xdot, x_inf, r2, v2max):
            break
        # 1.-3. sense (analog filter), noise, delay line, digital filter
        fm = ctl.sense(i, f)
        # 4. command from the integral before its update
        tau = law(q, qd, x, J, xdot, fm, integral, x_d)
        rec.add(t, q, qd, x, J, xdot, f, fm, tau, integral, x_d)
        if i == steps:
            break
        # 5. the digital integral of the force error, as the variant says
        integral = ctl.integrate(integral, fm)
        # 6. computation delay: hold the previous sample's command (the first's on the first)
        tau = ctl.hold(tau)
        # 7. plant over one period with tau held (zero-order hold).
        if analog is not None:
            q, qd, ctl.analog_state = analog_period(q, qd, ctl.analog_state, tau, h, substeps, analog, plant)
            continue
        for s in range(substeps):
            if rk4:
                if s == 0:  # first stage at the sample: reuse the measured kinematics
                    a1 = aba(q, qd, tau - (J.T @ f) if delta > 0.0 else tau)
                else:
                    a1 = accel(q, qd, tau)
                v1 = qd
                v2 = qd + (0.5 * h) * a1
                a2 = accel(q + (0.5 * h) * v1, v2, tau)
                v3 = qd + (0.5 * h) * a2
                a3 = accel(q + (0.5 * h) * v2, v3, tau)
                v4 = qd + h * a3
                a4 = accel(q + h * v3, v4, tau)
                q = q + (h / 6.0) * (v1 + 2.0 * (v2 + v3) + v4)
                qd = qd + (h / 6.0) * (a1 + 2.0 * (a2 + a3) + a4)
            else:
                if s == 0:
                    a1 = aba(q, qd, tau - (J.T @ f) if delta > 0.0 else tau)
                else:
                    a1 = accel(q, qd, tau)
                qd = qd + h * a1
                q = q + h * qd
    return rec.finish()


def _run_continuous(
    robot: Robot, law: Law, setup: _Setup, *, n: Array, x0: Array, k: float, f_d: Array,
    x_inf: Array, h: float, duration: float, integrator: str, cspec: Any = None, f_dn: float = 0.0,
) -> RunRecord:
    """Continuous-time controller: the force integral is a state; the law acts at every stage.

    The integral's variant (``cspec.integral``) in continuous time: ``always`` integrates
    ``f_d - f``; ``in_contact`` integrates it only while ``nᵀf`` exceeds the threshold (its rate is
    0 otherwise, at every stage); ``clamped`` projects the integral back onto ``‖∫‖ <= limit``
    after each step.

    :func:`lyapforce.simulation.fastsim.run` repeats this loop (and :func:`_run_digital`), compiled, on
    purpose: this one is the independent reference it is tested against. The law is not
    repeated: both call the generated :func:`lyapforce.derivation.results.control_laws`.
    """
    kin = robot.kinematics  # (x, J) in one pass (one Pinocchio call for Pinocchio arms)
    aba = robot.forward_dynamics
    c0 = float(n @ x0)
    zero = np.zeros(3)
    steps = int(round(duration / h))
    rec = _Record()
    q, qd, integral = setup.q0.copy(), setup.qd0.copy(), setup.integral0.copy()
    rk4 = integrator == "rk4"
    r2, v2max = tol.DIVERGENCE_DISTANCE**2, tol.DIVERGENCE_SPEED**2
    variant = IntegralVariant.ALWAYS if cspec is None else cspec.integral
    gated = variant == IntegralVariant.IN_CONTACT
    threshold = 0.0 if cspec is None else cspec.threshold(f_dn)
    limit = cspec.integral_limit if variant == IntegralVariant.CLAMPED else None

    def rate(f: Array) -> Array:
        # the integral's rate: f_d - f; in_contact: 0 while n.f is at or below the threshold
        return zero if gated and float(n @ f) <= threshold else f_d - f

    def deriv(q: Array, qd: Array, integral: Array, x_d: Array) -> tuple[Array, Array]:
        x, J, xdot, _, f = _sense(kin, q, qd, n, c0, k, zero)
        tau = law(q, qd, x, J, xdot, f, integral, x_d)
        return aba(q, qd, tau - J.T @ f), rate(f)

    for i in range(steps + 1):
        t = i * h
        x_d = setup.setpoint(t)
        x, J, xdot, _, f = _sense(kin, q, qd, n, c0, k, zero)
        if rec.diverges(t, x, xdot, x_inf, r2, v2max):
            break
        tau = law(q, qd, x, J, xdot, f, integral, x_d)
        rec.add(t, q, qd, x, J, xdot, f, f, tau, integral, x_d)
        if i == steps:
            break
        a1, i1 = aba(q, qd, tau - J.T @ f), rate(f)
        # _fastsim._continuous writes this step again, compiled: this loop is its reference
        if rk4:
            v1 = qd
            v2 = qd + (0.5 * h) * a1
            a2, i2 = deriv(q + (0.5 * h) * v1, v2, integral + (0.5 * h) * i1, x_d)
            v3 = qd + (0.5 * h) * a2
            a3, i3 = deriv(q + (0.5 * h) * v2, v3, integral + (0.5 * h) * i2, x_d)
            v4 = qd + h * a3
            a4, i4 = deriv(q + h * v3, v4, integral + h * i3, x_d)
            q = q + (h / 6.0) * (v1 + 2.0 * (v2 + v3) + v4)
            qd = qd + (h / 6.0) * (a1 + 2.0 * (a2 + a3) + a4)
            integral = integral + (h / 6.0) * (i1 + 2.0 * (i2 + i3) + i4)
        else:
            qd = qd + h * a1
            q = q + h * qd
            integral = integral + h * i1
        if limit is not None:  # clamped: projected back onto ||integral|| <= limit after the step
            norm = float(np.linalg.norm(integral))
            if norm > limit:
                integral = integral * (limit / norm)
    return rec.finish()


def _choose_engine(engine: Engine, robot: Robot) -> tuple[Engine, str]:
    """The engine a run uses and its compiled core (``"c"``, ``"numba"`` or ``""``).

    ``"python"``: the Python loop. ``"auto"`` and ``"compiled"``: the C core when it covers
    ``robot`` and a C compiler exists (built here, on first use, so that the build is not the
    run's time); else the numba core, for "auto" only when its kernels are already compiled
    (in this process or numba's disk cache: a short first run does not pay the one-off compile,
    see :func:`lyapforce.simulation.fastsim.prepare`); else the Python loop (:func:`_pick_core`)."""
    if engine == Engine.PYTHON:
        return engine, ""
    from lyapforce.simulation import ccore
    from lyapforce.simulation.coremodel import unsupported_reason

    def numba() -> tuple[str | None, bool]:  # imported only now: the C path never loads numba
        from lyapforce.simulation.fastsim import is_ready
        from lyapforce.simulation.fastsim import unsupported_reason as numba_reason

        return numba_reason(robot), is_ready()

    reason = unsupported_reason(robot)
    return _pick_core(engine, reason, ccore.run_reason(robot) if reason is None else None, numba)


def _pick_core(engine: Engine, reason: str | None, c_why: str | None,
              numba: Callable[[], tuple[str | None, bool]]) -> tuple[Engine, str]:
    """The compiled core a run on ``engine`` ("auto" or "compiled") uses, for 3 and 6 joints alike.

    The C core first when it runs the arm (``c_why`` None; built here, so that the build is not
    the run's time), then the numba core (for "auto" only when ``numba()`` says it is ready),
    then the Python loop. A compiler that fails is a warning when another engine runs, and for
    "compiled" without the numba core an error naming both reasons.

    Parameters
    ----------
    engine : Engine
        ``auto`` or ``compiled``.
    reason : str or None
        Why no compiled core models the arm (None: one may): the Python loop, or for
        "compiled" an error.
    c_why : str or None
        Why the C core cannot run it (None: it can).
    numba : callable
        ``() -> (why the numba core cannot run it or None, whether "auto" may use it)``; called
        only when the C core does not run (it imports numba).

    Returns
    -------
    tuple
        ``(Engine.COMPILED, "c")``, ``(Engine.COMPILED, "numba")`` or ``(Engine.PYTHON, "")``.

    Raises
    ------
    SpecError
        ``engine`` "compiled" and no compiled core runs the arm.
    """
    from lyapforce.simulation import ccore

    if reason is not None:
        if engine == Engine.COMPILED:
            raise SpecError("engine", f"{reason}; use engine = 'python' (or 'auto').")
        return Engine.PYTHON, ""
    failed = None
    if c_why is None:
        try:
            ccore.build()
            return Engine.COMPILED, "c"
        except ccore.CompilerError as exc:
            c_why = failed = str(exc)
    numba_why, ready = numba()
    if numba_why is None and (engine == Engine.COMPILED or ready):
        chosen = (Engine.COMPILED, "numba")
    elif engine != Engine.COMPILED:
        chosen = (Engine.PYTHON, "")
    else:
        raise SpecError("engine", f"{numba_why} and {c_why}; use engine = 'python' (or 'auto').")
    if failed is not None:
        warnings.warn(f"the C simulation core is not available ({failed}); using the next engine",
                      RuntimeWarning, stacklevel=4)
    return chosen


def _run_compiled(
    robot: Robot, controller: str, gains: Gains, m_d: float | None, setup: _Setup, *, n: Array,
    x0: Array, k: float, f_d: Array, x_inf: Array, T: float, h: float, substeps: int,
    duration: float, integrator: str, sensor: SensorModel, cspec: Any = None, f_dn: float = 0.0,
    core: str = "numba",
) -> RunRecord:
    """The loop of :func:`_run_digital` (T > 0) or :func:`_run_continuous`, compiled: the same
    sensor chain, integral variant, computation delay and set-point ramp, on the C core
    (``core="c"``) or the numba core."""
    from lyapforce.simulation import coremodel

    model = coremodel.export_model(robot)
    common = dict(controller=controller, gains=gains, m_d=m_d, q0=setup.q0, qd0=setup.qd0,
                  integral0=setup.integral0, x_d0=setup.x_d0, x_d1=setup.x_d1, n=n, x0=x0, k=k,
                  f_d=f_d, x_inf=x_inf, integrator=integrator, r2=tol.DIVERGENCE_DISTANCE**2,
                  v2max=tol.DIVERGENCE_SPEED**2)
    ramp = dict(t_switch=setup.t_switch, ramp_from=setup.ramp_from, ramp_speed=setup.ramp_speed)
    variant = dict(integral=IntegralVariant.ALWAYS) if cspec is None else dict(
        integral=cspec.integral, threshold=cspec.threshold(f_dn),
        integral_limit=float("inf") if cspec.integral_limit is None else cspec.integral_limit)
    if T > 0:
        steps, i_switch, noise = _samples(setup, sensor, T, duration)
        analog, digital = sensor_filters(sensor, T)
        spec = coremodel.CompiledRun(
            i_switch=i_switch, T=T, substeps=substeps, steps=steps, noise=noise,
            delay_samples=sensor.delay_samples, digital_filter=digital, analog_filter=analog,
            computation_delay=0 if cspec is None else cspec.computation_delay,
            **variant, **ramp, **common,
        )
    else:
        spec = coremodel.CompiledRun(h=h, steps=int(round(duration / h)), **variant, **ramp, **common)
    if core == "c":
        from lyapforce.simulation import ccore

        return ccore.run(model, spec)
    from lyapforce.simulation import fastsim as _fastsim

    return _fastsim.run(model, spec)


def _loss_time(t: Array, in_contact: Array) -> float:
    """Time out of contact after the first contact, s (sample-and-hold over the time grid)."""
    first = np.flatnonzero(in_contact)
    if first.size == 0:
        return 0.0
    i0 = int(first[0])
    dt = np.diff(t[i0:])
    return float(np.sum(dt[~in_contact[i0:-1]]))


@dataclass(frozen=True)
class RunEnd:
    """How a run ended, for :func:`run_metrics`.

    Parameters
    ----------
    distance : float
        ``‖x(t_end) − x∞‖``, m (in the run's coordinates: x = (p, L·φ) for a 6-DOF arm).
    tangential : float
        ``‖(I − n nᵀ)(x_d − x(t_end))‖`` of the position, m.
    reason : str, optional
        Why the run was stopped as diverged (None: it was not).
    divergence_time : float, optional
        When, s.
    """

    distance: float
    tangential: float
    reason: str | None = None
    divergence_time: float | None = None


def run_metrics(
    t: Array, fn: Array, delta: Array, *, f_dn: float, end: RunEnd, t_event: float, t_still: float | None,
    V: Array | None = None, proof_may_apply: bool = False,
) -> SimulationMetrics:
    """The :class:`SimulationMetrics` of a run from its kept samples (the 3- and 6-coordinate arms).

    Parameters
    ----------
    t : (N,) array
        Sample times, s.
    fn : (N,) array
        Normal contact force ``nᵀ f``, N.
    delta : (N,) array
        Penetration ``nᵀ (x − x0)``, m (> 0: in contact).
    f_dn : float
        Desired normal force, N.
    end : RunEnd
        Where the run ended against x∞, and why it stopped if it diverged.
    t_event : float
        The last set-point change, s (the overshoot is measured from it).
    t_still : float or None
        When x_d stops moving (the end of a ramp), s; settling and V(t) are judged from it
        (None: ``t_event``).
    V : (N,) array, optional
        V(t) of (29) (None: not computed).
    proof_may_apply : bool
        Continuous time and the paper's law: V(t) is judged non-increasing when, besides, the
        run stays in contact from ``t_still`` on.

    Returns
    -------
    SimulationMetrics
    """
    reason, distance = end.reason, end.distance
    in_contact = delta > 0.0
    after = t >= t_event - 1e-12
    t_still = t_event if t_still is None else t_still
    still = t >= t_still - 1e-12
    err = np.abs(fn - f_dn)
    band = max(tol.SETTLING_FORCE_RTOL * f_dn, tol.SETTLING_FORCE_ATOL)
    outside = np.nonzero(still & (err > band))[0]
    if reason is not None:
        settling = None
    elif outside.size == 0:
        settling = 0.0
    elif outside[-1] == len(t) - 1:
        settling = None
    else:
        settling = float(t[outside[-1] + 1] - t_still)
    ferr = float(err[-1])
    v_nonincreasing = v_max_increase = None
    Va = None if V is None else V[still]  # after a set-point change x_inf jumps (and moves with a ramp)
    if Va is not None and Va.size > 1:
        scale = max(float(np.max(np.abs(Va))), np.finfo(float).tiny)
        v_max_increase = float(max(np.max(np.diff(Va)), 0.0) / scale)
        if proof_may_apply and reason is None and bool(np.all(delta[still] >= -tol.CONTACT_DEPTH_ATOL)):
            v_nonincreasing = v_max_increase <= tol.V_INCREASE_RTOL
    diverged = reason is not None
    converged = (
        not diverged
        and ferr <= tol.FINAL_FORCE_RTOL * max(f_dn, 1.0)
        and distance <= tol.FINAL_POSITION_ATOL
    )
    return SimulationMetrics(
        final_force_error=ferr,
        final_force_rel_error=(ferr / f_dn) if f_dn > 0 else None,
        final_tangential_error=end.tangential,
        distance_to_equilibrium=distance,
        force_overshoot=float(max(0.0, np.max(fn[after]) - f_dn)) if after.any() else 0.0,
        settling_time=settling,
        contact_losses=int(np.count_nonzero(in_contact[:-1] & ~in_contact[1:])),
        max_penetration=float(max(0.0, np.max(delta))),
        in_contact_at_end=bool(in_contact[-1]),
        v_nonincreasing=v_nonincreasing,
        v_max_increase=v_max_increase,
        diverged=diverged,
        divergence_reason=reason,
        divergence_time=end.divergence_time,
        converged=bool(converged),
        peak_force=float(max(0.0, np.max(fn))),
        contact_loss_time=_loss_time(t, in_contact),
    )


def _operational_inertia(robot: Robot, q: Array, J: Array) -> Array:
    """B = J^{-T} B_Q J^{-1}, eq. (3a), for a stack of configurations."""
    M = robot.mass_matrices(q)
    Jinv = np.linalg.inv(J)
    B = np.einsum("nji,njk,nkl->nil", Jinv, M, Jinv)
    return 0.5 * (B + np.swapaxes(B, 1, 2))


def _assemble(
    robot: Robot, problem: Problem, rec: RunRecord, *, gains: Gains, rho: float | None,
    controller: Controller, scenario: Scenario, n: Array, x0: Array, k: float, f_dn: float, x_inf: Array,
    f_inf: Array, T: float, h: float, integrator: str, wall: float, t_event: float,
    compute_lyapunov: bool, engine: Engine = Engine.PYTHON, t_still: float | None = None, core: str = "",
) -> SimulationResult:
    # t_event: the set-point change (the overshoot is measured from it); t_still: when x_d stops
    # moving (the end of a ramp; settling and V(t) are judged from it)
    reason = _divergence_reason(rec, x_inf)
    if not len(rec.t):
        raise SimulationError(
            f"the run diverged at its first sample ({reason}); check the start configuration."
        )
    t, q, qd, x, xdot, J = rec.t, rec.q, rec.qd, rec.x, rec.xdot, rec.J
    f, fm, tau, integral, x_d = rec.f, rec.f_measured, rec.tau, rec.force_integral, rec.x_d
    u = np.linalg.solve(np.swapaxes(J, 1, 2), tau[..., None])[..., 0]  # u = J^{-T} tau (3d)

    V = None
    if compute_lyapunov and rho is not None:
        B = _operational_inertia(robot, q, J)
        V = lyapunov_values(B, xdot, x, integral, gains=gains, rho=rho,
                            at=EquilibriumInputs(n, x0, k, x_d, f_dn))

    delta = x @ n - float(n @ x0)
    nn = np.outer(n, n)
    end = RunEnd(distance=float(np.linalg.norm(x[-1] - x_inf)),
                 tangential=float(np.linalg.norm((np.eye(3) - nn) @ (x_d[-1] - x[-1]))),
                 reason=reason, divergence_time=rec.t_diverged)
    metrics = run_metrics(t, f @ n, delta, f_dn=f_dn, end=end, t_event=t_event, t_still=t_still,
                          V=V, proof_may_apply=(T == 0 and controller == Controller.PAPER))
    env = problem.environment
    summary = SimulationSummary(
        scenario=scenario,
        controller=controller,
        robot=str(getattr(robot, "name", "robot")),
        gains=gains,
        rho=rho,
        stiffness=k,
        normal=[float(v) for v in env.normal],
        point=[float(v) for v in env.point],
        x_d=x_d[-1].tolist(),
        f_d=(f_dn * n).tolist(),
        x_inf=x_inf.tolist(),
        f_inf=f_inf.tolist(),
        x_final=x[-1].tolist(),
        f_final=f[-1].tolist(),
        duration=float(t[-1]),
        sample_period=T,
        step=h,
        integrator=integrator,
        wall_time=wall,
        metrics=metrics,
        engine=engine,
        core=core if engine == Engine.COMPILED else "",
    )
    return SimulationResult(
        t=t, q=q, qd=qd, x=x, xdot=xdot, f=f, f_measured=fm, u=u, tau=tau,
        force_integral=integral, x_d=x_d, V=V, x_inf=x_inf, f_inf=f_inf, summary=summary,
    )

