"""``lyapforce simulate``: one closed-loop run of a problem, printed or as JSON.

A thin layer over :func:`lyapforce.simulation.simulate.simulate`. Gains: the ``--kp --kd --kf
--ki`` flags override the problem's ``[gains]`` (a partial set replaces only the gains
given), which override gains tuned for the problem; all three through the one workflow,
:func:`lyapforce.gains.workflow.design`, so a run uses the gains ``lyapforce tune`` prints.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import typer

from lyapforce.cli._common import (
    ContactThresholdOpt,
    IntegralLimitOpt,
    IntegralOpt,
    Overrides,
    ProblemArg,
    QuietFlag,
    design_gains_text,
    emit_json,
    fail,
    flag_group,
    guarded,
    num,
    output_path,
    override_flags,
    rows_text,
    stage,
    with_flag_groups,
)
from lyapforce.cli._shared import (
    controller_overrides,
    force_text,
    length_text,
    resolve_gains,
    simulated_problem,
)
from lyapforce.export.design_json import simulation_document
from lyapforce.runtime.numfmt import fmt_vec
from lyapforce.spec import Problem
from lyapforce.status import Controller, Engine, Scenario

__all__ = ["register", "simulate_command", "V_NOT_EVALUATED"]


#: The sensor flags and the ``[sensor]`` keys they stand for.
SENSOR_FLAGS = {"cutoff_hz": "--cutoff-hz", "filter_order": "--filter-order",
                "delay_samples": "--delay-samples", "noise_std": "--noise"}


def sensor_overrides(
    problem: Problem,
    cutoff_hz: float | None,
    filter_order: int | None,
    delay_samples: int | None,
    noise: float | None,
    sample_period: float | None,
) -> Any:
    """The problem's ``[sensor]`` with the sensor flags applied, checked at the run's period.

    Validated as the table is; an error names the flag when the value came from one (and the
    key when it came from the file), and the cut-off is checked against the Nyquist frequency
    of the period the run uses (``--sample-period`` or ``simulation.sample_period``), naming
    both.

    Parameters
    ----------
    problem : Problem
        The problem.
    cutoff_hz : float or None
        ``--cutoff-hz``, Hz (0: no filter).
    filter_order : int or None
        ``--filter-order``.
    delay_samples : int or None
        ``--delay-samples``.
    noise : float or None
        ``--noise``, N.
    sample_period : float or None
        ``--sample-period``, s.

    Returns
    -------
    SensorSpec
    """
    from lyapforce.errors import SpecError
    from lyapforce.spec import SensorSpec

    s = problem.sensor
    given = {"cutoff_hz": cutoff_hz, "filter_order": filter_order,
             "delay_samples": delay_samples, "noise_std": noise}
    given = {k: v for k, v in given.items() if v is not None}
    if given.get("cutoff_hz") == 0:  # --cutoff-hz 0: no filter
        given["cutoff_hz"] = None
    base = {"cutoff_hz": s.cutoff_hz, "filter_order": s.filter_order, "damping": s.damping,
            "delay_samples": s.delay_samples, "noise_std": s.noise_std}
    try:
        spec = SensorSpec(**{**base, **given})
    except SpecError as exc:
        name = exc.field.removeprefix("sensor.")
        if name in given:
            raise SpecError(SENSOR_FLAGS[name], exc.message) from None
        raise
    T = problem.simulation.sample_period if sample_period is None else sample_period
    flag = next((SENSOR_FLAGS[k] for k in ("cutoff_hz", "delay_samples") if given.get(k)), None)
    if T <= 0 and flag is not None:  # the flag asked for a sampled sensor on a continuous-time run
        where = "--sample-period" if sample_period is not None else "simulation.sample_period"
        raise SpecError(flag, f"a filter and a delay in samples model a digital sensor; this run is continuous-time: "
                              f"give {where} > 0 (e.g. --sample-period 0.001), or drop {flag}.")
    spec.check_period(
        T,
        "--sample-period" if sample_period is not None else "simulation.sample_period",
        "--cutoff-hz" if "cutoff_hz" in given else "sensor.cutoff_hz",
    )
    return spec


#: Why V of (29) was not followed along a run (the metric is None).
V_NOT_EVALUATED = (
    "not evaluated: V (29) is the proof's function only for certified gains, the paper's law, "
    "a continuous-time controller and contact throughout"
)


def _vec(v: Any) -> str:
    return fmt_vec(v, 6, plain=True, brackets="[]")


def print_summary(summary: Any, choice: Any, loop_text: str | None = None) -> None:
    """Print a run's summary as aligned text.

    Parameters
    ----------
    summary : SimulationSummary
        The run.
    choice : Design
        Where the gains came from.
    loop_text : str, optional
        The run's digital loop in one sentence (:meth:`DigitalLoop.describe`).
    """
    m = summary.metrics
    lines = [
        f"{summary.scenario} scenario, {summary.controller} controller, robot {summary.robot}, "
        f"k = {num(summary.stiffness)} N/m, T = {num(summary.sample_period)} s ({summary.integrator})",
        *([loop_text] if loop_text else []),
        f"gains: {design_gains_text(choice)}; ρ = {num(summary.rho, '1/s')}",
        rows_text([
            ("predicted x∞ (12)", f"{_vec(summary.x_inf)} m"),
            ("final x", f"{_vec(summary.x_final)} m"),
            ("f_d = f∞ (13)", f"{_vec(summary.f_inf)} N"),
            ("final f", f"{_vec(summary.f_final)} N"),
        ]),
    ]
    rows = [
        ("final force error", force_text(m.final_force_error)),
        ("final tangential error", length_text(m.final_tangential_error)),
        ("distance to x∞ (12)", length_text(m.distance_to_equilibrium)),
        ("peak normal force", num(m.peak_force, "N", 4)),  # as the 6-DOF run prints it
        ("force overshoot", num(m.force_overshoot, "N", 4)),
        ("settling time (from x_d at rest)", num(m.settling_time, "s", 4)),
        ("contact losses", num(m.contact_losses)),
        ("largest penetration", length_text(m.max_penetration)),
        ("V (29) non-increasing (x_d at rest)",
         num(m.v_nonincreasing) if m.v_nonincreasing is not None else V_NOT_EVALUATED),
        ("converged", num(m.converged)),
        ("diverged", f"yes, at t = {m.divergence_time:.4g} s: {m.divergence_reason}" if m.diverged else "no"),
        ("simulated / wall time", f"{summary.duration:.4g} s / {summary.wall_time:.3g} s ({_engine_text(summary)})"),
    ]
    lines.append(rows_text(rows))
    if choice.note:
        lines.append(f"note: {choice.note}")
    typer.echo("\n".join(lines))


@flag_group
@dataclass(frozen=True)
class RunFlags:
    """The run: controller, scenario, duration, period, integrator, surface stiffness, noise seed."""

    controller: Annotated[
        str, typer.Option("--controller", help=Controller.choices_text() + ".")
    ] = Controller.PAPER.value
    scenario: Annotated[
        str,
        typer.Option("--scenario", help=Scenario.choices_text() + "."),
    ] = Scenario.CONTACT.value
    duration: Annotated[float | None, typer.Option("--duration", help="Simulated time, s (default: the problem's).")] = None
    sample_period: Annotated[
        float | None, typer.Option("--sample-period", help="Controller period T, s; 0 for continuous time.")
    ] = None
    integrator: Annotated[str, typer.Option("--integrator", help="rk4 or semi-implicit.")] = "rk4"
    stiffness: Annotated[
        float | None,
        typer.Option("--stiffness", help="Stiffness of the simulated surface, N/m (environment.stiffness), "
                     "within the problem's range [k_min, k_max] (--k-min/--k-max widen it)."),
    ] = None
    seed: Annotated[int, typer.Option("--seed", min=0, help="Seed of the sensor noise (>= 0).")] = 0

@flag_group
@dataclass(frozen=True)
class SensorFlags:
    """The force sensor: noise, filter and delay (override the problem's [sensor])."""

    noise: Annotated[
        float | None, typer.Option("--noise", help="Force-sensor noise std, N (digital runs; default the problem's [sensor]).")
    ] = None
    cutoff_hz: Annotated[
        float | None, typer.Option("--cutoff-hz", help="Force-filter cut-off f_c, Hz, below 1/(2T) (sensor.cutoff_hz; 0: no filter).")
    ] = None
    filter_order: Annotated[
        int | None, typer.Option("--filter-order", help="Force-filter order, 1 or 2 (sensor.filter_order).")
    ] = None
    delay_samples: Annotated[
        int | None, typer.Option("--delay-samples", help="Force-signal delay, samples (sensor.delay_samples).")
    ] = None

@flag_group
@dataclass(frozen=True)
class LawFlags:
    """The integral variant and the set-point ramp (override the problem's [controller])."""

    integral: IntegralOpt = None
    integral_limit: IntegralLimitOpt = None
    contact_threshold: ContactThresholdOpt = None
    approach_speed_limit: Annotated[
        float | None,
        typer.Option("--approach-speed-limit", help="Largest speed of the position set point, m/s (default: step)."),
    ] = None


@guarded
@override_flags()
@with_flag_groups
def simulate_command(
    problem: ProblemArg = None,
    *,
    run: RunFlags,
    sensor_flags: SensorFlags,
    law: LawFlags,
    flags: Overrides = Overrides(),  # noqa: B008 - the override flags (override_flags)
    json_out: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
    plot: Annotated[Path | None, typer.Option("--plot", help="Save the run's figure (.png or .svg).")] = None,
    quiet: QuietFlag = False,
) -> None:
    """Simulate the arm in contact under the designed (or given) gains."""
    controller, scenario, duration, sample_period = run.controller, run.scenario, run.duration, run.sample_period
    integrator, stiffness, seed = run.integrator, run.stiffness, run.seed
    noise, cutoff_hz, filter_order, delay_samples = sensor_flags.noise, sensor_flags.cutoff_hz, sensor_flags.filter_order, sensor_flags.delay_samples
    integral, integral_limit, contact_threshold, approach_speed_limit = law.integral, law.integral_limit, law.contact_threshold, law.approach_speed_limit
    with stage("simulate: loading the libraries", quiet):
        from lyapforce.simulation.simulate import SensorModel, simulate

    output_path(plot, "--plot", (".png", ".svg"))
    prob = controller_overrides(flags.load(problem), integral, integral_limit, contact_threshold,
                                approach_speed_limit)
    if prob.six_dof:  # [six-dof] hook: the whole 6-joint arm (lyapforce.simulation.arm6)
        given = {f"--scenario {scenario}": scenario not in (Scenario.CONTACT, Scenario.UNPLANNED),
                 "--integrator": integrator != "rk4", "--noise": bool(noise)}
        if stiffness is not None:
            prob = with_stiffness(prob, stiffness)
        refused = [k for k, v in given.items() if v]
        spec6 = None if refused else sensor_overrides(prob, cutoff_hz, filter_order, delay_samples, noise,
                                                      sample_period)
        _simulate_six_dof(prob, flags, refused, _SixDofRun(controller, scenario, duration, sample_period, plot, spec6),
                          json_out, quiet)
        return
    if stiffness is not None:
        prob = with_stiffness(prob, stiffness)
    # The sensor flags override the problem's [sensor]; checked at the run's period before any
    # tuning.
    spec = sensor_overrides(prob, cutoff_hz, filter_order, delay_samples, noise, sample_period)
    sensor = SensorModel.from_spec(spec, seed)
    prob = simulated_problem(prob, quiet)
    from lyapforce.runtime.limits import check_planned_simulation
    from lyapforce.simulation.simulate import DEFAULT_CONTINUOUS_STEP

    check_planned_simulation(  # refuse runaway work before tuning
        prob.simulation.duration if duration is None else duration,
        prob.simulation.sample_period if sample_period is None else sample_period,
        continuous_step=DEFAULT_CONTINUOUS_STEP,
    )
    choice = resolve_gains(prob, flags, show_progress=False if quiet else None)
    T = prob.simulation.sample_period
    if sample_period is not None and not sample_period >= 0:  # refused before the note about it
        fail(f"--sample-period: must be >= 0 s (0: continuous time), got {sample_period!r}.")
    if sample_period is not None and sample_period != T and not quiet:
        typer.echo(
            f"note: the gains were chosen and checked for the problem's sample period "
            f"T = {num(T)} s; this run uses T = {num(sample_period)} s.",
            err=True,
        )
    _build_c_core(quiet)
    with stage(f"simulate: {scenario} run, {controller} controller", quiet):
        res = simulate(
            prob, choice.gains, controller=controller, scenario=scenario, rho=choice.rho,
            duration=duration, sample_period=sample_period, integrator=integrator, sensor=sensor,
        )
    if plot is not None:
        from lyapforce.presentation.plots import plot_simulation

        plot_simulation(res, plot)
    if json_out:
        emit_json(simulation_document(choice, res))
        _exit_if_diverged(res.summary.metrics is not None and res.summary.metrics.diverged)
        return
    loop_text = None
    T_run = T if sample_period is None else sample_period
    if T_run > 0:
        from lyapforce.analysis.digital_loop import DigitalLoop

        loop_text = DigitalLoop.from_problem(prob, T_run, spec).describe() + _law_line(prob, controller)
    print_summary(res.summary, choice, loop_text)
    if plot is not None and not quiet:
        typer.echo(f"figure written to {plot}")
    _exit_if_diverged(res.summary.metrics is not None and res.summary.metrics.diverged)


#: Exit code of ``simulate`` when the run diverged (the output is printed first).
EXIT_DIVERGED = 1


def _exit_if_diverged(diverged: bool) -> None:
    """Exit 1 after the output when the run diverged: the run did not meet what it was run for
    (the exit codes' "not met"); a script reading only the code learns it."""
    if diverged:
        raise typer.Exit(EXIT_DIVERGED)


def _law_line(prob: Any, controller: Any) -> str:
    """A digital run's integral variant and set point, as a second line (empty for full compensation)."""
    if str(controller) != str(Controller.PAPER):
        return ""
    c = prob.controller
    ramp = (f"set point moved to task.position at {num(c.approach_speed_limit)} m/s "
            "(controller.approach_speed_limit)" if c.approach_speed_limit else "set point at task.position from the start")
    return f"\nintegral: {c.free_space_note(prob.task.force).rstrip('.')}; {ramp}."


def with_stiffness(problem: Any, k: float) -> Any:
    """``problem`` with the simulated surface's stiffness ``--stiffness`` (N/m) in place.

    The surface must lie in the stiffness range the gains are certified and analysed for.

    Raises
    ------
    SpecError
        Naming ``--stiffness`` for a value that is not a finite k > 0 inside [k_min, k_max].
    """
    import dataclasses
    import math

    from lyapforce.errors import SpecError

    env = problem.environment
    if not (isinstance(k, int | float) and math.isfinite(k) and k > 0):
        raise SpecError("--stiffness", f"must be a stiffness > 0 in N/m, got {k!r}.")
    lo, hi = env.stiffness_min, env.stiffness_max
    if not lo <= k <= hi:
        raise SpecError(
            "--stiffness",
            f"{k:g} N/m lies outside the problem's stiffness range [{lo:g}, {hi:g}] N/m, the range "
            "the gains are certified for; widen it with --k-min and --k-max.",
        )
    return dataclasses.replace(problem, environment=dataclasses.replace(env, stiffness=float(k)))


@dataclass(frozen=True)
class _SixDofRun:
    """The flags of a 6-DOF run: ``--controller``, ``--scenario``, ``--duration``, ``--sample-period``,
    ``--plot``, and the sensor the sensor flags make of the problem's ``[sensor]``."""

    controller: str
    scenario: str
    duration: float | None
    sample_period: float | None
    plot: Path | None
    sensor: Any = None


def _engine_text(summary: Any) -> str:
    """Which loop ran, for the text output: the C or numba compiled core, or the Python loop."""
    if summary.engine != Engine.COMPILED:
        return "the Python loop"
    return {"c": "the compiled core in C", "numba": "the compiled core in numba"}.get(summary.core,
                                                                                   "the compiled core")


def _build_c_core(quiet: bool) -> None:
    """Build the C simulation core before the run's own progress bar, with its one-line status
    (first use only; a compiler that fails is reported by the run, which then falls back)."""
    from lyapforce.simulation import ccore

    if ccore.is_available():
        try:
            ccore.build(show=False if quiet else None)
        except ccore.CompilerError:
            pass


def _simulate_six_dof(prob: Problem, flags: Overrides, refused: list[str], run: _SixDofRun,
                      json_out: bool, quiet: bool) -> None:
    """``simulate`` on a 6-DOF problem: the contact run of :func:`lyapforce.simulation.arm6.simulate_arm6`."""
    from lyapforce.cli._common import fail, six_dof_line
    from lyapforce.simulation.arm6 import simulate_arm6
    from lyapforce.spec import positive_number

    duration, sample_period, controller = run.duration, run.sample_period, run.controller
    if refused:
        fail(f"{', '.join(refused)}: not offered for a 6-DOF problem yet (the 6-joint simulation runs the "
             "paper's law (16) or full compensation (9)+(11), the contact or unplanned scenario, RK4, its "
             "digital loop with a filtered and delayed force sensor but no sensor noise); "
             f"drop {'it' if len(refused) == 1 else 'them'}.", field=refused[0].split()[0])
    if duration is not None:
        duration = positive_number("--duration", duration, unit="s")
    T = prob.simulation.sample_period if sample_period is None else sample_period
    if T < 0 or T != T:
        fail(f"--sample-period: must be >= 0 s, got {sample_period!r}.")
    sensor = prob.sensor if run.sensor is None else run.sensor
    if T == 0 and (sensor.cutoff_hz is not None or sensor.delay_samples):
        fail("--sample-period: the force filter and the sensor delay model a sampled sensor: give a sample "
             "period T > 0 (or drop --cutoff-hz/--delay-samples and the problem's [sensor] filter and delay).")
    from lyapforce.spec import check_delay_within_run

    # a delay longer than the run is refused before any design (as the 3-coordinate path does)
    check_delay_within_run(sensor.delay_samples, T, prob.simulation.duration if duration is None else duration,
                           "--delay-samples" if run.sensor is not None and run.sensor.delay_samples != prob.sensor.delay_samples
                           else "sensor.delay_samples")
    choice = resolve_gains(prob, flags, show_progress=False if quiet else None)
    loop_text = None
    if T > 0:
        from lyapforce.analysis.digital_loop import DigitalLoop

        loop_text = DigitalLoop.from_problem(prob, T, sensor).describe()
    if T > 0 and T != prob.simulation.sample_period and not quiet:
        typer.echo(f"note: the gains were checked at the problem's T = {num(prob.simulation.sample_period)} s; "
                   f"this run holds the law's torque over T = {num(T)} s ({loop_text})", err=True)
    _build_c_core(quiet)
    with stage(f"simulate: 6-DOF {run.scenario} run, {controller} controller", quiet):
        res = simulate_arm6(prob, choice.gains, duration=duration, sample_period=T, substeps=1,
                            controller=controller, scenario=run.scenario, sensor=sensor, rho=choice.rho)
    if run.plot is not None:
        from lyapforce.presentation.plots import save_figure, simulation_figure
        from lyapforce.simulation.traces import trace_of6

        save_figure(simulation_figure([trace_of6(res)], title=f"6-DOF {run.scenario} run, {controller} controller"),
                    run.plot)
    line = six_dof_line(choice.bounds.result, choice.gains.kp, choice.gains.kd)
    if loop_text:
        loop_text += _law_line(prob, controller)
    if json_out:
        emit_json(simulation_document(choice, res))
        _exit_if_diverged(res.summary.diverged)
        return
    s = res.summary
    typer.echo("\n".join([
        f"{s.scenario} scenario, {'paper controller (16)' if s.controller == Controller.PAPER else 'full compensation (9)+(11)'}, "
        f"robot {s.robot} (six joints, branch {s.branch}), "
        f"k = {num(s.stiffness)} N/m, T = {num(s.sample_period)} s (rk4, step {num(s.step)} s)",
        line,
        *([loop_text] if loop_text else []),
        f"gains: {design_gains_text(choice)}; ρ = {num(choice.rho, '1/s')}",
        rows_text([
            ("predicted x∞ (12), orientation at φ_d", f"{_vec(s.x_inf)} m"),
            ("final x = (p, L·φ)", f"{_vec(s.x_final)} m"),
            ("f_d = f∞ (13)", f"{_vec(s.f_inf)} N"),
            ("final f", f"{_vec(s.f_final)} N"),
            ("distance to x∞", length_text(s.distance_to_equilibrium)),
            ("orientation error ‖φ − φ_d‖", f"{s.orientation_error:.4g} rad"),
            ("final force error", force_text(s.final_force_error)),
            ("peak normal force", num(s.metrics.peak_force if s.metrics else None, "N", 4)),
            ("force settling time", num(s.metrics.settling_time if s.metrics else None, "s", 4)),
            ("largest penetration", length_text(s.max_penetration)),
            ("contact losses", num(s.contact_losses)),
            ("V (29) at m = 6 non-increasing",
             num(s.metrics.v_nonincreasing) if s.metrics and s.metrics.v_nonincreasing is not None
             else V_NOT_EVALUATED),
            ("converged", "yes" if s.metrics is not None and s.metrics.converged else "no"),
            ("diverged", "yes" if s.diverged else "no"),
            ("simulated / wall time", f"{s.duration:.4g} s / {s.wall_time:.3g} s "
                                      f"(real-time factor {s.real_time_factor:.3g}, "
                                      f"{_engine_text(s)})"),
        ]),
    ]))
    if choice.note:
        typer.echo(f"note: {choice.note}")
    if run.plot is not None and not quiet:
        typer.echo(f"figure written to {run.plot}")
    _exit_if_diverged(s.diverged)


def register(app: typer.Typer) -> None:
    """Add the ``simulate`` command to ``app``."""
    app.command("simulate")(simulate_command)
