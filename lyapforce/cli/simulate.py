"""``lyapforce simulate``: one closed-loop run of a problem, printed or as JSON.

A thin layer over :func:`lyapforce.simulate.simulate`. Gains: the ``--kp --kd --kf
--ki`` flags override the problem's ``[gains]`` (a partial set replaces only the gains
given), which override gains tuned for the problem; all three through the one workflow,
:func:`lyapforce.workflow.design`, so a run uses the gains ``lyapforce tune`` prints.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from ..spec import Gains, Problem
from ._common import emit_json, guarded, load_problem_arg, output_path

if TYPE_CHECKING:  # the workflow (synthesis, bounds) is imported when a command runs, not for --help
    from ..workflow import Design

__all__ = ["register", "resolve_gains", "GAIN_FLAG_HELP", "INTEGRAL_HELP", "controller_overrides"]

GAIN_FLAG_HELP = {
    "kp": "Position gain k_P, N/m (overrides the problem's [gains] / tuned gains).",
    "kd": "Damping k_D, N s/m.",
    "kf": "Proportional force gain k_F (dimensionless).",
    "ki": "Integral force gain k_I, 1/s.",
}


INTEGRAL_HELP = (
    "Force integral in free space: always (as printed in (16)), in_contact (only while the "
    "measured force exceeds the threshold), clamped (|integral| <= --integral-limit). In "
    "contact all three are the law (16): the steady state (12)-(13) is unchanged."
)


def controller_overrides(
    problem: Problem,
    integral: str | None,
    integral_limit: float | None,
    contact_threshold: float | None,
    approach_speed: float | None,
) -> Problem:
    """The problem with the ``[controller]`` flags applied (validated as the table is).

    Parameters
    ----------
    problem : Problem
        The problem.
    integral : str or None
        ``--integral``.
    integral_limit : float or None
        ``--integral-limit``, N s.
    contact_threshold : float or None
        ``--contact-threshold``, N.
    approach_speed : float or None
        ``--approach-speed-limit``, m/s.

    Returns
    -------
    Problem
    """
    from ..spec import ControllerSpec

    c = problem.controller
    given = {
        "integral": integral, "integral_limit": integral_limit,
        "contact_threshold": contact_threshold, "approach_speed_limit": approach_speed,
    }
    given = {k: v for k, v in given.items() if v is not None}
    if not given:
        return problem
    base = {f: getattr(c, f) for f in ("integral", "integral_limit", "contact_threshold",
                                        "approach_speed_limit")}
    return replace(problem, controller=ControllerSpec(**{**base, **given}))


def resolve_gains(problem: Problem, flags: dict[str, float | None], *, show_progress: bool | None = None) -> Design:
    """The design a run uses (:func:`lyapforce.workflow.design`): flags > ``[gains]`` > tuned.

    A partial set of flags replaces only the gains given; the others are the problem's
    ``[gains]`` or the tuned ones, exactly as ``lyapforce tune`` prints them.

    Parameters
    ----------
    problem : Problem
        The problem.
    flags : dict
        ``{"kp": value or None, ...}`` from the command line.
    show_progress : bool, optional
        Progress bar of the bounds computation.

    Returns
    -------
    Design
    """
    given = {k: float(v) for k, v in flags.items() if v is not None}
    from ..workflow import GAIN_NAMES, design

    gains = Gains(**given) if len(given) == len(GAIN_NAMES) else (given or None)
    return design(problem, gains, show_progress=show_progress)


def _fmt_vec(v: Any) -> str:
    return "[" + ", ".join(f"{float(x):.6g}" for x in v) + "]"


def _fmt(v: Any, unit: str = "") -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}{(' ' + unit) if unit else ''}"
    return f"{v}{(' ' + unit) if unit else ''}"


def print_summary(summary: Any, choice: Any) -> None:
    """Print a run's summary as aligned text.

    Parameters
    ----------
    summary : SimulationSummary
        The run.
    choice : Design
        Where the gains came from.
    """
    g = summary.gains
    m = summary.metrics
    cert = "certified" if choice.certified else "NOT certified"
    lines = [
        f"{summary.scenario} scenario, {summary.controller} controller, robot {summary.robot}, "
        f"k = {summary.stiffness:g} N/m, T = {summary.sample_period:g} s ({summary.integrator})",
        f"gains ({choice.source}, {cert}): k_P = {g.kp:g} N/m, k_D = {g.kd:g} N s/m, "
        f"k_F = {g.kf:g}, k_I = {g.ki:g} 1/s; rho = {_fmt(summary.rho, '1/s')}",
        f"predicted x_inf (12)   {_fmt_vec(summary.x_inf)} m",
        f"final x                {_fmt_vec(summary.x_final)} m",
        f"f_d = f_inf (13)       {_fmt_vec(summary.f_inf)} N",
        f"final f                {_fmt_vec(summary.f_final)} N",
    ]
    rows = [
        ("final force error", _fmt(m.final_force_error, "N")),
        ("final tangential error", _fmt(m.final_tangential_error, "m")),
        ("distance to x_inf", _fmt(m.distance_to_equilibrium, "m")),
        ("force overshoot", _fmt(m.force_overshoot, "N")),
        ("settling time", _fmt(m.settling_time, "s")),
        ("contact losses", _fmt(m.contact_losses)),
        ("largest penetration", _fmt(m.max_penetration, "m")),
        ("V non-increasing", _fmt(m.v_nonincreasing) if m.v_nonincreasing is not None else "n/a"),
        ("converged", _fmt(m.converged)),
        ("diverged", f"yes, at t = {m.divergence_time:.4g} s: {m.divergence_reason}" if m.diverged else "no"),
        ("simulated / wall time", f"{summary.duration:.4g} s / {summary.wall_time:.3g} s"),
    ]
    width = max(len(r[0]) for r in rows)
    lines += [f"{name.ljust(width)}  {value}" for name, value in rows]
    if choice.note:
        lines.append(f"note: {choice.note}")
    typer.echo("\n".join(lines))


def register(app: typer.Typer) -> None:
    """Add the ``simulate`` command to ``app``.

    Parameters
    ----------
    app : typer.Typer
        The CLI application.
    """

    @app.command("simulate")
    @guarded
    def simulate_cmd(
        problem: Annotated[
            Path | None, typer.Argument(help="TOML problem file; the built-in default (UR5 on a table) when omitted.")
        ] = None,
        controller: Annotated[
            str, typer.Option("--controller", help="paper: law (16); full: full compensation (9)+(11).")
        ] = "paper",
        scenario: Annotated[
            str,
            typer.Option("--scenario", help="contact (from rest on the plane), unplanned (from free space), setpoint (x_d steps along the plane)."),
        ] = "contact",
        kp: Annotated[float | None, typer.Option("--kp", help=GAIN_FLAG_HELP["kp"])] = None,
        kd: Annotated[float | None, typer.Option("--kd", help=GAIN_FLAG_HELP["kd"])] = None,
        kf: Annotated[float | None, typer.Option("--kf", help=GAIN_FLAG_HELP["kf"])] = None,
        ki: Annotated[float | None, typer.Option("--ki", help=GAIN_FLAG_HELP["ki"])] = None,
        duration: Annotated[float | None, typer.Option("--duration", help="Simulated time, s (default: the problem's).")] = None,
        sample_period: Annotated[
            float | None, typer.Option("--sample-period", help="Controller period T, s; 0 for continuous time.")
        ] = None,
        integrator: Annotated[str, typer.Option("--integrator", help="rk4 or semi-implicit.")] = "rk4",
        noise: Annotated[
            float | None, typer.Option("--noise", help="Force-sensor noise std, N (digital runs; default the problem's [sensor]).")
        ] = None,
        sensor_filter: Annotated[
            float | None, typer.Option("--filter", help="Force-sensor filter time constant 1/(2π f_c), s (0: none).")
        ] = None,
        delay_samples: Annotated[
            int | None, typer.Option("--delay-samples", help="Force-signal delay, samples (default the problem's).")
        ] = None,
        integral: Annotated[str | None, typer.Option("--integral", help=INTEGRAL_HELP)] = None,
        integral_limit: Annotated[
            float | None, typer.Option("--integral-limit", help="Clamp of the integral, N s (integral = clamped).")
        ] = None,
        contact_threshold: Annotated[
            float | None, typer.Option("--contact-threshold", help="Force threshold of in_contact, N (default f_d/10).")
        ] = None,
        approach_speed_limit: Annotated[
            float | None,
            typer.Option("--approach-speed-limit", help="Largest speed of the position set point, m/s (default: step)."),
        ] = None,
        seed: Annotated[int, typer.Option("--seed", min=0, help="Seed of the sensor noise (>= 0).")] = 0,
        json_out: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
        plot: Annotated[Path | None, typer.Option("--plot", help="Save the run's figure (.png or .svg).")] = None,
        quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bars or messages.")] = False,
    ) -> None:
        """Simulate the arm in contact under the designed (or given) gains."""
        from ..simulate import SensorModel, simulate

        output_path(plot, "--plot", (".png", ".svg"))
        prob = load_problem_arg(problem)
        prob = controller_overrides(prob, integral, integral_limit, contact_threshold,
                                    approach_speed_limit)
        from ..simulate import simulation_problem

        # The sensor flags override the problem's [sensor]; checked before any tuning.
        base = SensorModel.from_spec(prob.sensor, seed)
        sensor = replace(
            base,
            noise_std=base.noise_std if noise is None else noise,
            filter_time_constant=base.filter_time_constant if sensor_filter is None else sensor_filter,
            delay_samples=base.delay_samples if delay_samples is None else delay_samples,
        )
        prob, sim_note = simulation_problem(prob)
        if sim_note and not quiet:
            typer.echo(f"note: {sim_note}", err=True)
        from ..limits import check_planned_simulation
        from ..simulate import DEFAULT_CONTINUOUS_STEP

        check_planned_simulation(  # refuse runaway work before tuning
            prob.simulation.duration if duration is None else duration,
            prob.simulation.sample_period if sample_period is None else sample_period,
            continuous_step=DEFAULT_CONTINUOUS_STEP,
        )
        choice = resolve_gains(prob, {"kp": kp, "kd": kd, "kf": kf, "ki": ki},
                               show_progress=False if quiet else None)
        T = prob.simulation.sample_period
        if sample_period is not None and sample_period != T and not quiet:
            typer.echo(
                f"note: the gains were chosen and checked for the problem's sample period "
                f"T = {T:g} s; this run uses T = {sample_period:g} s.",
                err=True,
            )
        res = simulate(
            prob, choice.gains, controller=controller, scenario=scenario, rho=choice.rho,
            duration=duration, sample_period=sample_period, integrator=integrator, sensor=sensor,
        )
        if plot is not None:
            from ..plots import plot_simulation

            plot_simulation(res, plot)
        if json_out:
            out = res.to_dict()
            out["gain_source"] = choice.source
            out["certified"] = choice.certified
            out["bounds_kind"] = choice.bounds.kind
            out["sample_period_status"] = choice.sample_period
            if choice.note:
                out["note"] = choice.note
            emit_json(out)
            return
        print_summary(res.summary, choice)
        if plot is not None and not quiet:
            typer.echo(f"figure written to {plot}")
