r"""The digital loop: one specification for every digital figure.

A controller running the law (16) on a computer has one loop: the force sensor's chain, the
sampler and zero-order hold at T, and the computation delay. :class:`DigitalLoop` holds it,
built once from a problem (:meth:`DigitalLoop.from_problem`), and every digital figure is
computed from it: the largest sample period and the spectral radius
(:func:`lyapforce.analysis.sampled.max_sample_period`,
:func:`lyapforce.analysis.sampled.sampled_verdict`), the stiffest stable surface
(:func:`lyapforce.analysis.stiffness.k_max_sampled`), the approach runs
(:func:`lyapforce.simulation.approach.approach_runs`), the simulation's digital loop
(:func:`lyapforce.simulation.simulate.simulate`, and for a 6-DOF problem
:func:`lyapforce.simulation.arm6.simulate_arm6`: both take each sample from
:class:`lyapforce.simulation.digital.SampleController`) and tune's sample-period constraint
(:class:`lyapforce.analysis.stiffness.SamplePeriodConstraint`). :meth:`DigitalLoop.describe`
says it in one sentence, shown wherever a digital figure is.

State-update convention (one sample, ``t_j = jT``; replayed by the analysis, the simulation
and an exported controller alike):

1. *Sense.* The contact force ``f(t)`` reaches the sampler either raw (``filter =
   "digital"`` or no filter) or through the analog low-pass filter, whose state ``x_a``
   evolves in continuous time with the plant (``filter = "analog"``); the sampler reads
   ``r_j = f(t_j)`` or ``r_j = C_a x_a(t_j)`` (plus noise in simulations).
2. *Delay.* The sample enters a shift register of ``d = sensor.delay_samples`` entries;
   out comes ``u_j = r_{j-d}`` (``u_j = r_j`` when d = 0). Before the first sample the
   register holds the first sample (the sensor at rest).
3. *Digital filter* (``filter = "digital"`` with a cut-off): ``x_j = Φ_f x_{j-1} + Γ_f u_j``,
   ``m_j = C_f x_j`` — updated with the current sample and read after the update (ZOH
   equivalent of ``ω_c/(s+ω_c)`` or ``ω_c²/(s²+2ζω_c s+ω_c²)``). Otherwise ``m_j = u_j``.
4. *Command.* ``w_j`` = the law (16) on the sample ``x_j, ẋ_j`` and the measured force
   ``m_j``, with the integral **before** its update, ``σ_j``.
5. *Integral update.* ``σ_{j+1} = σ_j + T (f_d − m_j)`` (forward Euler), as the variant says:
   ``always``; ``in_contact``: only when ``nᵀ m_j`` exceeds the threshold; ``clamped``:
   then scaled back to ``‖σ‖ <= integral_limit``.
6. *Computation delay and hold.* ``computation_delay = 0``: ``w_j`` is held on
   ``[t_j, t_{j+1})``; ``= 1``: ``w_{j-1}`` is held on ``[t_j, t_{j+1})`` and ``w_j`` waits one
   sample (the first interval holds ``w_0``).
7. *Plant.* The manipulator, the elastic contact (and the analog filter) run in continuous
   time over the interval under the held command.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

from lyapforce.errors import SpecError
from lyapforce.spec import ControllerSpec, IntegralVariant, Problem, SensorFilter, SensorSpec

__all__ = ["DigitalLoop", "STATE_UPDATE_ORDER"]

#: The order of one sample's updates (module docstring), as short names.
STATE_UPDATE_ORDER = ("sense (analog filter before the sampler)", "delay (shift register)",
                      "digital filter", "command from sigma_j", "integral update",
                      "computation delay", "zero-order hold over T")


def _hz(v: float) -> str:
    return f"{v:.4g}"


@dataclass(frozen=True)
class DigitalLoop:
    """The digital implementation of the law (16): ZOH at T, sensor chain, computation delay.

    Parameters
    ----------
    sample_period : float
        T, s (> 0).
    sensor : SensorSpec
        The force sensor: filter (``digital`` or ``analog``), cut-off, order, damping, delay in
        samples, noise (simulations only).
    computation_delay : int
        0 or 1 samples between sampling and applying the command.
    integral : IntegralVariant
        The force integral in free space (in contact every variant is the law (16)).
    controller : ControllerSpec
        The full ``[controller]`` table (threshold, clamp, set-point speed) the variant uses.
    """

    sample_period: float
    sensor: SensorSpec = field(default_factory=SensorSpec)
    computation_delay: int = 0
    integral: IntegralVariant = IntegralVariant.ALWAYS
    controller: ControllerSpec = field(default_factory=ControllerSpec)

    def __post_init__(self) -> None:
        t = self.sample_period
        if isinstance(t, bool) or not isinstance(t, int | float) or not (math.isfinite(t) and t > 0):
            raise SpecError("simulation.sample_period",
                            f"the digital loop needs a sample period > 0 s, got {t!r}.")
        object.__setattr__(self, "sample_period", float(t))
        if self.sensor is None:
            object.__setattr__(self, "sensor", SensorSpec())
        if self.computation_delay not in (0, 1) or isinstance(self.computation_delay, bool):
            raise SpecError("controller.computation_delay",
                            f"must be 0 or 1 samples, got {self.computation_delay!r}.")
        object.__setattr__(self, "integral", IntegralVariant(self.integral))
        self.sensor.check_period(self.sample_period)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_problem(cls, problem: Problem, sample_period: float | None = None,
                     sensor: SensorSpec | None = None) -> DigitalLoop:
        """The loop of a problem: ``simulation.sample_period``, ``[sensor]``, ``[controller]``.

        Parameters
        ----------
        problem : Problem
            Gives T, the sensor and the controller table.
        sample_period : float, optional
            Another T, s (a flag's).
        sensor : SensorSpec, optional
            Another sensor (a flag's).

        Returns
        -------
        DigitalLoop
        """
        c = problem.controller
        T = problem.simulation.sample_period if sample_period is None else sample_period
        return cls(T, problem.sensor if sensor is None else sensor, c.computation_delay, c.integral, c)

    @classmethod
    def of(cls, sample_period: float, sensor: SensorSpec | None = None,
           computation_delay: int | bool = 0) -> DigitalLoop:
        """A loop from its parts (the analysis functions' ``sensor=``/``delay=`` arguments).

        Parameters
        ----------
        sample_period : float
            T, s.
        sensor : SensorSpec, optional
            Default: an ideal sensor.
        computation_delay : int or bool
            0/False or 1/True.

        Returns
        -------
        DigitalLoop
        """
        return cls(sample_period, SensorSpec() if sensor is None else sensor, int(bool(computation_delay)))

    def at_period(self, sample_period: float) -> DigitalLoop:
        """The same loop at another T (the sample-period scan); the delay stays in samples."""
        return replace(self, sample_period=float(sample_period))

    # ------------------------------------------------------------------ properties
    @property
    def delay(self) -> bool:
        """Whether the command waits one sample (``computation_delay = 1``)."""
        return self.computation_delay == 1

    @property
    def analog_filter(self) -> bool:
        """Whether the force filter acts in continuous time before the sampler."""
        return self.sensor.cutoff_hz is not None and self.sensor.filter == SensorFilter.ANALOG

    @property
    def digital_filter(self) -> bool:
        """Whether the force filter acts on the samples."""
        return self.sensor.cutoff_hz is not None and not self.analog_filter

    @property
    def delay_samples(self) -> int:
        """The sensor's transport delay d, samples."""
        return int(self.sensor.delay_samples)

    # ------------------------------------------------------------------ words
    def sensor_words(self) -> str:
        """The sensor chain in words (the middle of :meth:`describe`)."""
        s = self.sensor
        parts = []
        if s.cutoff_hz is not None:
            kind = ("analog (continuous-time, before the sampler)" if self.analog_filter
                    else "digital (on the samples)")
            order = "first" if s.filter_order == 1 else f"second-order (ζ {s.damping:.3g})"
            order = "first-order" if s.filter_order == 1 else order
            parts.append(f"a {_hz(s.cutoff_hz)} Hz {order} {kind} low-pass filter")
        else:
            parts.append("no force filter")
        d = self.delay_samples
        if d:
            parts.append(f"a {d}-sample sensor delay ({d * self.sample_period * 1e3:.4g} ms)")
        return " and ".join(parts)

    def describe(self) -> str:
        """The loop in one sentence, shown beside every digital figure.

        Returns
        -------
        str
            e.g. ``digital loop: ZOH at T = 1 ms (1 kHz), a 100 Hz first-order analog
            (continuous-time, before the sampler) low-pass filter, command applied at the
            sample it is computed from.``
        """
        T = self.sample_period
        cmd = ("command applied one sample after it is computed (1-sample computation delay)"
               if self.delay else "command applied at the sample it is computed from")
        return (f"digital loop: ZOH at T = {T * 1e3:.4g} ms ({1.0 / T:.4g} Hz), "
                f"{self.sensor_words()}, {cmd}.")

    def document(self) -> dict[str, Any]:
        """The loop as JSON (for ``--json`` and report.json)."""
        s = self.sensor
        return {"sample_period": self.sample_period, "filter": s.filter.value if s.cutoff_hz else None,
                "cutoff_hz": s.cutoff_hz, "filter_order": s.filter_order, "damping": s.damping,
                "delay_samples": self.delay_samples, "computation_delay": self.computation_delay,
                "integral": self.integral.value, "description": self.describe()}
