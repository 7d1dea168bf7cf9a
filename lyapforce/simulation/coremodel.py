r"""What the compiled simulation cores share, in plain numpy: the model export and the run.

The numba core (:mod:`lyapforce.simulation.fastsim`) and the C core
(:mod:`lyapforce.simulation.ccore`) run the same loops on the same inputs: the arm as flat
arrays (:class:`CompiledModel`, :func:`export_model`, :func:`chain_model`), one run's fields
(:class:`CompiledRun`), the set-point ramp and sensor-chain tuples (:func:`_ramp_of`,
:func:`_chain_of`), and the record both return (:data:`FastRecord`); for the 6-joint arm, the run
(:class:`Run6`) and its record (:class:`Record6`). This module imports neither numba nor a
compiler, so that the C path never loads numba.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from lyapforce.simulation.record import RunRecord
from lyapforce.spec import INTEGRAL_CODES

__all__ = ["CompiledModel", "CompiledRun", "FastRecord", "Run6", "Record6", "QD_MAX6", "export_model", "chain_model",
           "chain_reason", "unsupported_reason"]

Array = np.ndarray

#: Model kinds of the kernels.
_CHAIN, _POINT = 0, 1
#: Joint kinds of a chain.
_REVOLUTE, _PRISMATIC = 0, 1
#: Pinocchio joint models the compiled chain reproduces: name -> (kind, fixed axis or None).
_JOINTS: dict[str, tuple[int, tuple[float, float, float] | None]] = {
    "JointModelRX": (_REVOLUTE, (1.0, 0.0, 0.0)),
    "JointModelRY": (_REVOLUTE, (0.0, 1.0, 0.0)),
    "JointModelRZ": (_REVOLUTE, (0.0, 0.0, 1.0)),
    "JointModelRevoluteUnaligned": (_REVOLUTE, None),
    "JointModelPX": (_PRISMATIC, (1.0, 0.0, 0.0)),
    "JointModelPY": (_PRISMATIC, (0.0, 1.0, 0.0)),
    "JointModelPZ": (_PRISMATIC, (0.0, 0.0, 1.0)),
    "JointModelPrismaticUnaligned": (_PRISMATIC, None),
}
#: Laws of the kernels, in the order of ``simulate.CONTROLLERS``.
_LAW_INDEX = {"paper": 0, "full": 1}


# --------------------------------------------------------------------------- model export
@dataclass(frozen=True, eq=False)
class CompiledModel:
    """An arm's kinematic and inertial parameters as flat arrays for the kernels.

    Attributes
    ----------
    kind : int
        0: a Pinocchio chain; 1: the analytic point model.
    name : str
        The robot's name.
    arrays : tuple
        What the kernels read, in this order: ``ints (n, 3)`` rows ``(parent, joint kind,
        velocity index)``; ``ancestors (n, n)`` (``[b, j] = 1`` when joint ``j`` moves body
        ``b``); ``axis (n, 3)`` in the joint frame; joint placement rotations ``(n, 3, 3)``
        and translations ``(n, 3)`` in the parent joint's frame; body masses ``(n,)``, kg;
        centres of mass ``(n, 3)``, m, and rotational inertias about them ``(n, 3, 3)``,
        kg m², in the joint frame; armature ``(n,)``; ``frame (4,)`` = parent joint of the
        operational frame and the frame origin in that joint's frame, m; gravity ``(3,)``,
        m/s²; point model ``masses (3,)``, ``weights (3, 3)``, ``center (3,)``; model kind;
        the operational frame's rotation in its parent joint's frame ``(3, 3)``.
    """

    kind: int
    name: str
    arrays: tuple


def unsupported_reason(robot: Any) -> str | None:
    """Why the compiled core cannot run ``robot`` (None when it can).

    Covered: :class:`~lyapforce.plant.robots.PinocchioRobot` whose three joints are revolute or
    prismatic (aligned or not) and :class:`~lyapforce.plant.robots.PointRobot`, exactly those
    classes (a subclass may change the dynamics). Anything else runs on the Python path.

    Parameters
    ----------
    robot : Robot
        The arm model of the run.
    """
    from lyapforce.plant.robots import PinocchioRobot, PointRobot

    if type(robot) is PointRobot:
        return None
    if type(robot) is not PinocchioRobot:
        return f"the compiled core models Pinocchio arms and the point model, not {type(robot).__name__}"
    return chain_reason(robot.model)


def chain_reason(m: Any) -> str | None:
    """Why the kernels cannot run the Pinocchio chain ``m`` (a joint that is neither revolute nor
    prismatic), or None.

    Parameters
    ----------
    m : pinocchio.Model
    """
    for i in range(1, m.njoints):
        short = m.joints[i].shortname()
        if short not in _JOINTS:
            return f"joint {m.names[i]!r} is a {short}; the compiled core has revolute and prismatic joints"
    return None


def export_model(robot: Any) -> CompiledModel:
    """The kernels' copy of ``robot``'s parameters (see :class:`CompiledModel`).

    Parameters
    ----------
    robot : PinocchioRobot or PointRobot
        A model :func:`unsupported_reason` accepts.

    Raises
    ------
    ValueError
        For a model the compiled core does not cover.
    """
    reason = unsupported_reason(robot)
    if reason is not None:
        raise ValueError(reason)
    from lyapforce.plant.robots import GRAVITY, PointRobot

    if isinstance(robot, PointRobot):
        n = 3
        z3, z33 = np.zeros((n, 3)), np.zeros((n, 3, 3))
        point = (np.array(robot.masses, dtype=float), np.array(robot.weights, dtype=float),
                 np.array(robot.center, dtype=float))
        gravity = np.array([0.0, 0.0, robot.gravity_mass * GRAVITY])
        arrays = (np.zeros((n, 3), np.int64), np.zeros((n, n), np.int64), z3, z33, z3,
                  np.zeros(n), z3, z33, np.zeros(n), np.zeros(4), gravity, *point, _POINT, np.eye(3))
        return CompiledModel(_POINT, robot.name, arrays)
    return chain_model(robot.model, robot.frame_id, robot.name)


def chain_model(m: Any, frame_id: int, name: str) -> CompiledModel:
    """The kernels' copy of a Pinocchio chain of revolute and prismatic joints and its frame.

    Shared by :func:`export_model` (3-joint arms) and :mod:`lyapforce.simulation.fastsim6`
    (6-joint arms, :class:`lyapforce.plant.operational.Arm6`).

    Parameters
    ----------
    m : pinocchio.Model
        Joints of :data:`_JOINTS` only (the caller checks).
    frame_id : int
        The operational frame.
    name : str
        The model's name.

    Returns
    -------
    CompiledModel
    """
    n = m.njoints - 1
    ints = np.zeros((n, 3), np.int64)
    anc = np.zeros((n, n), np.int64)
    axis = np.zeros((n, 3))
    rot = np.zeros((n, 3, 3))
    trans = np.zeros((n, 3))
    mass, com, inertia = np.zeros(n), np.zeros((n, 3)), np.zeros((n, 3, 3))
    armature = np.zeros(n)
    for i in range(1, m.njoints):
        jm = m.joints[i]
        kind, fixed = _JOINTS[jm.shortname()]
        a = np.array(fixed if fixed is not None else jm.extract().axis, dtype=float)
        j = i - 1
        ints[j] = (int(m.parents[i]) - 1, kind, int(jm.idx_v))
        axis[j] = a / np.linalg.norm(a)
        rot[j] = m.jointPlacements[i].rotation
        trans[j] = m.jointPlacements[i].translation
        inert = m.inertias[i]
        mass[j], com[j], inertia[j] = inert.mass, inert.lever, inert.inertia
        armature[j] = m.armature[jm.idx_v]
        k = i
        while k > 0:  # Pinocchio orders joints so that parents come first
            anc[j, k - 1] = 1
            k = int(m.parents[k])
    fr = m.frames[frame_id]
    parent = int(fr.parentJoint)
    frame = np.array([parent - 1, *fr.placement.translation], dtype=float)
    gravity = np.array(m.gravity.linear, dtype=float)
    arrays = (ints, anc, axis, rot, trans, mass, com, inertia, armature, frame, gravity,
              np.ones(3), np.zeros((3, 3)), np.zeros(3), _CHAIN,
              np.ascontiguousarray(fr.placement.rotation, dtype=float))
    return CompiledModel(_CHAIN, name, arrays)


# --------------------------------------------------------------------------- Python front
#: The record of a compiled run: the one type both loops return (:mod:`lyapforce.simulation.record`).
FastRecord = RunRecord


def _record(out: tuple, dt: float) -> FastRecord:
    count, diverged, x_div, xdot_div = out[:4]
    arrays = [a[:count] for a in out[4:]]
    t_div = float(count * dt) if diverged else None
    return FastRecord(*arrays, t_div, x_div if diverged else None, xdot_div if diverged else None)


@dataclass(frozen=True)
class CompiledRun:
    """One run of the compiled loop: start, plane, law, integrator and timing (:func:`run`).

    Parameters
    ----------
    controller : {"paper", "full"}
        Law (16) or full compensation (9)+(11).
    gains : Gains
        k_P, k_D, k_F, k_I.
    m_d : float or None
        Desired mass of the full law, kg.
    q0, qd0, integral0 : (3,) arrays
        Initial joint state and force integral.
    x_d0, x_d1 : (3,) arrays
        Position set point before and after the change (sample ``i_switch``, or time
        ``t_switch``), m.
    n, x0 : (3,) arrays
        Plane normal and point.
    k : float
        Stiffness, N/m.
    f_d : (3,) array
        Force set point, N.
    x_inf : (3,) array
        Predicted equilibrium (the divergence test's centre), m.
    steps : int
        Number of sample periods (digital) or integration steps (continuous).
    integrator : {"rk4", "semi-implicit"}
        Plant integrator.
    r2, v2max : float
        Squared divergence distance (m²) and speed (m²/s²).
    T : float
        Sample period, s, with zero-order hold; 0 for the continuous-time loop.
    i_switch : int
        Digital: sample of the set-point change.
    substeps : int
        Digital: plant steps per sample.
    noise : (steps + 1, 3) array or None
        Digital: sensor noise per sample, N.
    delay_samples : int
        Digital: the force sensor's delay, samples.
    digital_filter : tuple or None
        Digital: ``(Φ_f, Γ_f, C_f)`` of the filter on the samples (ZOH equivalent, updated with
        the current sample and read after the update); None without one.
    analog_filter : tuple or None
        Digital: ``(A_f, B_f, C_f)`` of the filter acting before the sampler, integrated with
        the plant; None without one.
    integral : {"always", "in_contact", "clamped"}
        Digital: the force integral's variant (:class:`lyapforce.spec.IntegralVariant`).
    threshold : float
        Digital, ``in_contact``: the normal force above which the integral runs, N.
    integral_limit : float
        Digital, ``clamped``: the bound of ``‖∫‖``, N s.
    computation_delay : int
        Digital: 0 or 1 samples between sampling and applying the command.
    ramp_from : (3,) array or None
        Start of the set-point ramp (None: x_d steps to ``x_d1``), m.
    ramp_speed : float or None
        Speed of the set-point ramp from ``t_switch`` on, m/s.
    h : float
        Continuous: integration step, s.
    t_switch : float
        Time of the set-point change, s (continuous), and the start of a ramp (both loops).
    """

    controller: str
    gains: Any
    m_d: float | None
    q0: Array
    qd0: Array
    integral0: Array
    x_d0: Array
    x_d1: Array
    n: Array
    x0: Array
    k: float
    f_d: Array
    x_inf: Array
    steps: int
    integrator: str
    r2: float
    v2max: float
    T: float = 0.0
    i_switch: int = 0
    substeps: int = 1
    noise: Array | None = None
    delay_samples: int = 0
    digital_filter: tuple | None = None
    analog_filter: tuple | None = None
    integral: str = "always"
    threshold: float = 0.0
    integral_limit: float = float("inf")
    computation_delay: int = 0
    h: float | None = None
    t_switch: float = 0.0
    ramp_from: Array | None = None
    ramp_speed: float | None = None


#: Integral variants of the kernels: their codes in :data:`lyapforce.spec.INTEGRAL_CODES` (the
#: order of :class:`lyapforce.spec.IntegralVariant`), which the exported controllers use too.
_INTEGRAL_INDEX = INTEGRAL_CODES


def _ramp(r: CompiledRun) -> tuple:
    """The kernels' ramp tuple of :func:`_setpoint` (speed 0: x_d steps at ``t_switch``)."""
    return _ramp_of(r.t_switch, r.ramp_speed, r.ramp_from, r.x_d1)


def _ramp_of(t_switch: float, speed: float | None, start: Array | None, target: Array) -> tuple:
    """The ramp tuple of :func:`_setpoint` for a set point of any dimension (3 here, 6 in
    :mod:`lyapforce.simulation.fastsim6`): from ``start`` to ``target`` at ``speed`` from
    ``t_switch`` on; no speed or start: a step at ``t_switch``."""
    if speed is None or start is None:
        z = np.zeros(np.shape(target))
        return (float(t_switch), 0.0, z, z, 0.0)
    start = np.array(start, dtype=float)
    direction = np.array(target, dtype=float) - start
    return (float(t_switch), float(speed), start, direction, float(np.linalg.norm(direction)))


def _chain_arrays(r: CompiledRun) -> tuple:
    """The kernels' sensor chain tuple (see :func:`_digital`): empty filters have no rows."""
    return _chain_of(r.delay_samples, r.digital_filter, r.analog_filter)


def _chain_of(delay_samples: int, digital_filter: tuple | None, analog_filter: tuple | None) -> tuple:
    """The sensor chain tuple of :func:`_digital` (and of :mod:`lyapforce.simulation.fastsim6`)
    from the delay (samples) and the filters of :func:`lyapforce.simulation.digital.sensor_filters`."""
    none = (np.zeros((0, 0)), np.zeros(0), np.zeros(0))
    if digital_filter is None:
        Pf, gf, cf, rest = *none, np.zeros(0)
    else:
        Pf = np.ascontiguousarray(digital_filter[0], dtype=float)
        gf = np.ascontiguousarray(np.asarray(digital_filter[1], dtype=float).reshape(-1))
        cf = np.ascontiguousarray(np.asarray(digital_filter[2], dtype=float).reshape(-1))
        rest = np.linalg.solve(np.eye(Pf.shape[0]) - Pf, gf)
    if analog_filter is None:
        Af, bf, ca = none
    else:
        Af = np.ascontiguousarray(analog_filter[0], dtype=float)
        bf = np.ascontiguousarray(np.asarray(analog_filter[1], dtype=float).reshape(-1))
        ca = np.ascontiguousarray(np.asarray(analog_filter[2], dtype=float).reshape(-1))
    return (int(delay_samples), Pf, gf, cf, rest, Af, bf, ca)


# --------------------------------------------------------------------------- 6-joint runs
#: Largest joint speed before a 6-joint run is called diverged, rad/s (as the Python loop of
#: :mod:`lyapforce.simulation.arm6`; both compiled 6-joint cores).
QD_MAX6 = 1.0e3


@dataclass(frozen=True)
class Run6:
    """One compiled 6-joint run (:func:`lyapforce.simulation.fastsim6.run6`, and
    :func:`lyapforce.simulation.ccore.run6` the same): start, task, plane, gains, timing and, for
    a digital run, its sample.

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
        The digital loop (needs ``sample``); else continuous time, the law at every stage.
    record_every : int
        Keep every this many steps.
    sample : SampleController, optional
        A digital run's sample (:class:`lyapforce.simulation.digital.SampleController`, the
        Python loop's): its period T, sensor chain (filters, delay), integral variant (threshold,
        limit) and computation delay are what the kernel runs. Its own state is not touched.
    ramp_from : (6,) array, optional
        Start of the set-point ramp in x = (p, L·φ), m (None: x_d held).
    ramp_speed : float, optional
        Its speed, m/s (``controller.approach_speed_limit``).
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
    sample: Any = None
    ramp_from: Array | None = None
    ramp_speed: float | None = None


@dataclass(frozen=True)
class Record6:
    """What a compiled 6-joint run returns (either core): the kept samples (``qd`` the joint speeds, ``w`` the
    force integral, ``x_d`` the set point, for V(t)) and the step-by-step counts; a digital run
    also keeps every sample ``t_samples`` with its measured force ``f_measured``, the integral
    ``force_integral`` the command used and the set point ``x_d_samples`` (as the Python loop's
    :class:`lyapforce.simulation.arm6.Arm6Result`)."""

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
    x_d: Array | None = None
    t_samples: Array | None = None
    f_measured: Array | None = None
    force_integral: Array | None = None
    x_d_samples: Array | None = None
