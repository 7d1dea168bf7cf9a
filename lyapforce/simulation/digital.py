r"""One sample of the digital loop, for m = 3 or m = 6 components: the sensor chain, the
integral variant and the computation delay.

Both Python loops of the simulation, the 3-coordinate one
(:func:`lyapforce.simulation.simulate._run_digital`) and the 6-joint one
(:func:`lyapforce.simulation.arm6.simulate_arm6`), take each sample's measured force, force
integral update and held command from :class:`SampleController`, in the order of
:mod:`lyapforce.analysis.digital_loop` (steps 1–3, 5 and 6; step 4, the law (16), is each
loop's own call of the derivation's generated law, and step 7 the loop's own plant). The
force is a vector of m components: the contact force ``f = k n nᵀ(x − x0)`` of (6)/(8), with
``n = (n_p, 0₃)`` at m = 6, so the moment components are zero and pass the chain as zeros.

The analog filter (``filter = "analog"``) acts in continuous time with the plant:
:func:`analog_period` integrates it beside the arm over one held period, for either loop.
"""

from __future__ import annotations

import collections
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from lyapforce.derivation.results import control_laws
from lyapforce.spec import IntegralVariant, SensorSpec

__all__ = ["ContactPlant", "SampleController", "analog_period", "sensor_filters"]

Array = np.ndarray


def sensor_filters(sensor: SensorSpec, T: float) -> tuple[tuple | None, tuple | None]:
    """The sensor's filter for a digital loop at ``T``: ``(analog, digital)``, at most one set.

    Parameters
    ----------
    sensor : SensorSpec
        Cut-off (Hz; None: no filter), order, damping and where the filter acts.
    T : float
        Sample period, s.

    Returns
    -------
    analog : tuple or None
        ``(A_f, B_f, C_f)``, acting before the sampler, in continuous time
        (:func:`lyapforce.analysis.sampled.filter_state_space`).
    digital : tuple or None
        ``(Φ_f, Γ_f, C_f)``, the ZOH equivalent on the samples (vectors ``Γ_f``, ``C_f``). The
        Python loops and the compiled 3-coordinate core read it.
    """
    from lyapforce.analysis.sampled import discretize, filter_state_space

    ss = filter_state_space(sensor) if sensor.cutoff_hz is not None else None
    if ss is None:
        return None, None
    if sensor.analog:
        return ss, None
    Pf, Gf = discretize(ss[0], ss[1], T)
    return None, (Pf, Gf[:, 0], ss[2][0])


class SampleController:
    r"""The controller's side of one sample (:mod:`lyapforce.analysis.digital_loop`, steps 1–3, 5, 6).

    One object per run; its state is the analog filter's (``analog_state``, advanced by the
    caller's plant with :func:`analog_period`), the delay line, the digital filter's and the
    command held by a computation delay.

    Parameters
    ----------
    sensor : SensorSpec
        The force sensor: filter (digital or analog; cut-off, order, damping), delay (samples).
    T : float
        Sample period, s (> 0).
    cspec : ControllerSpec or None
        The integral variant, its threshold and limit, and ``computation_delay``; None: the
        printed integral, no delay.
    n : (m,) array
        The plane's normal in the loop's coordinates (``(n_p, 0₃)`` at m = 6).
    f_d : (m,) array
        Force set point ``f_dn n``, N.
    f_dn : float
        Its normal component, N (the ``in_contact`` threshold is relative to it).
    noise : (steps + 1, m) array, optional
        The sensor noise of every sample, N (None: none).
    """

    def __init__(self, sensor: SensorSpec, T: float, cspec: Any, *, n: Array, f_d: Array, f_dn: float,
                 noise: Array | None = None) -> None:
        self.T = float(T)
        self.n, self.f_d, self.noise = n, f_d, noise
        self.analog, self.digital = sensor_filters(sensor, T)
        self.d = int(sensor.delay_samples)
        self.line: collections.deque[Array] | None = None  # the delay line: grows linearly in d
        self.Xd: Array | None = None  # digital filter state, one column per force component
        #: Analog filter state (continuous, one column per force component), None before the first sample.
        self.analog_state: Array | None = None
        self.late = bool(getattr(cspec, "computation_delay", 0)) if cspec is not None else False
        self.tau_held: Array | None = None
        self.variant = IntegralVariant.ALWAYS if cspec is None else cspec.integral
        self.limit = None if cspec is None else cspec.integral_limit
        self.threshold = 0.0 if cspec is None else cspec.threshold(f_dn)
        self._step = control_laws().integral  # w + T (f_d - m), generated from the derivation

    def sense(self, i: int, f: Array) -> Array:
        """Steps 1–3: the measured force ``m_i`` of sample ``i`` from the contact force ``f``.

        Parameters
        ----------
        i : int
            Sample index (selects the noise row).
        f : (m,) array
            Contact force at ``t_i``, N.

        Returns
        -------
        (m,) ndarray
            ``m_i``: through the analog filter (or raw), noise, the delay line and the digital
            filter, in that order.
        """
        # 1. sense: the contact force, or the analog filter's output (started at rest: its
        # steady state for the first force)
        analog, digital = self.analog, self.digital
        if analog is not None:
            if self.analog_state is None:
                self.analog_state = np.zeros((analog[0].shape[0], f.shape[0]))
                self.analog_state[0] = f
            fm = analog[2][0] @ self.analog_state
        else:
            fm = f
        if self.noise is not None:
            fm = fm + self.noise[i]
        # 2. delay line (before the first sample it holds the first sample)
        if self.d:
            if self.line is None:
                self.line = collections.deque([fm] * self.d)
            self.line.append(fm)
            fm = self.line.popleft()
        # 3. digital filter, updated with the current sample and read after the update
        if digital is not None:
            Pf, gf, cf = digital
            if self.Xd is None:  # at rest: the steady state of the first sample
                self.Xd = np.outer(np.linalg.solve(np.eye(Pf.shape[0]) - Pf, gf), fm)
            self.Xd = Pf @ self.Xd + np.outer(gf, fm)
            fm = cf @ self.Xd
        return fm

    def integrate(self, integral: Array, fm: Array) -> Array:
        """Step 5: ``σ_{j+1}`` from ``σ_j`` and the measured force, as the variant says.

        Parameters
        ----------
        integral : (m,) array
            ``σ_j = ∫(f_d − f)``, N·s, the one the command of this sample used.
        fm : (m,) array
            The sample's measured force ``m_j``, N.

        Returns
        -------
        (m,) ndarray
            ``σ_{j+1} = σ_j + T (f_d − m_j)`` (the derivation's rectangle rule): ``always``;
            ``in_contact``: only when ``nᵀ m_j`` exceeds the threshold (else ``σ_j``);
            ``clamped``: then scaled back to ``‖σ‖ <= integral_limit``.
        """
        if self.variant == IntegralVariant.ALWAYS:
            return self._step(self.T, integral, self.f_d, fm)
        if self.variant == IntegralVariant.IN_CONTACT:
            if float(self.n @ fm) > self.threshold:
                return self._step(self.T, integral, self.f_d, fm)
            return integral
        # clamped: anti-windup, ||integral|| <= limit
        integral = self._step(self.T, integral, self.f_d, fm)
        norm = float(np.linalg.norm(integral))
        if norm > self.limit:
            integral = integral * (self.limit / norm)
        return integral

    def hold(self, tau: Array) -> Array:
        """Step 6: the command held over the coming period.

        Parameters
        ----------
        tau : array
            The command computed at this sample (a joint torque).

        Returns
        -------
        array
            ``tau`` (``computation_delay = 0``), or the previous sample's command (``= 1``; the
            first sample holds its own).
        """
        if self.late:
            tau, self.tau_held = (tau if self.tau_held is None else self.tau_held), tau
        return tau


@dataclass(frozen=True, eq=False)
class ContactPlant:
    """The arm on the elastic plane, as :func:`analog_period` integrates it (either loop's arm).

    Parameters
    ----------
    kin : callable
        ``q -> (x, J)``: the m coordinates and their Jacobian ``∂x/∂q``.
    aba : callable
        ``(q, q̇, τ) -> q̈``, the arm's forward dynamics.
    n : (m,) array
        The plane's normal (``(n_p, 0₃)`` at m = 6).
    c0 : float
        ``nᵀ x0``, m.
    k : float
        Stiffness, N/m.
    """

    kin: Callable[[Array], tuple[Array, Array]]
    aba: Callable[[Array, Array, Array], Array]
    n: Array
    c0: float
    k: float


def analog_period(q: Array, qd: Array, Xa: Array, tau: Array, h: float, substeps: int,
                  analog: tuple[Array, Array, Array], plant: ContactPlant) -> tuple[Array, Array, Array]:
    """One held period of the plant with the analog force filter integrated alongside (RK4).

    The filter ``Ẋ = A_f X + B_f fᵀ`` (one column per force component) takes the contact force
    ``f = k δ n`` of (6)/(8) at every stage, as the hardware filter does between samples.

    Parameters
    ----------
    q, qd : arrays
        Joint state at the start of the period (rad, rad/s).
    Xa : (states, m) array
        Analog filter state.
    tau : array
        Held joint torque, N·m.
    h : float
        RK4 step, s.
    substeps : int
        RK4 steps.
    analog : tuple
        ``(A_f, B_f, C_f)`` of :func:`sensor_filters`.
    plant : ContactPlant
        The arm's kinematics and dynamics and the plane.

    Returns
    -------
    q, qd, Xa : arrays
        At the end of the period.
    """
    Af, Bf, _ = analog
    bf = Bf[:, 0]
    kin, aba, n, c0, k = plant.kin, plant.aba, plant.n, plant.c0, plant.k
    zero = np.zeros(n.shape[0])

    def deriv(q: Array, qd: Array, X: Array) -> tuple[Array, Array]:
        x, J = kin(q)
        delta = float(n @ x) - c0
        f = (k * delta) * n if delta > 0.0 else zero
        tt = tau - J.T @ f if delta > 0.0 else tau
        return aba(q, qd, tt), Af @ X + np.outer(bf, f)

    for _ in range(substeps):
        a1, x1 = deriv(q, qd, Xa)
        v1 = qd
        v2 = qd + 0.5 * h * a1
        a2, x2 = deriv(q + 0.5 * h * v1, v2, Xa + 0.5 * h * x1)
        v3 = qd + 0.5 * h * a2
        a3, x3 = deriv(q + 0.5 * h * v2, v3, Xa + 0.5 * h * x2)
        v4 = qd + h * a3
        a4, x4 = deriv(q + h * v3, v4, Xa + h * x3)
        q = q + (h / 6.0) * (v1 + 2.0 * (v2 + v3) + v4)
        qd = qd + (h / 6.0) * (a1 + 2.0 * (a2 + a3) + a4)
        Xa = Xa + (h / 6.0) * (x1 + 2.0 * (x2 + x3) + x4)
    return q, qd, Xa
