"""``lyapforce campaign``: many runs over sampled uncertainty, on a Dask cluster.

A thin layer over :func:`lyapforce.campaign.run_campaign`. Gains are chosen as for
``lyapforce simulate`` (flags > ``[gains]`` > tuned), by the one workflow
(:func:`lyapforce.workflow.design`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from ..spec import to_dict
from ._common import emit_json, guarded, load_problem_arg, output_path
from .simulate import GAIN_FLAG_HELP, resolve_gains
from .simulate import _fmt as _g

__all__ = ["register", "print_campaign"]


def print_campaign(result: Any, choice: Any) -> None:
    """Print a campaign's summary as text.

    Parameters
    ----------
    result : CampaignResult
        The campaign.
    choice : Design
        Where the gains came from.
    """
    s = result.summary
    g = result.gains
    cert = "certified" if choice.certified else "NOT certified"
    where = result.scheduler if result.workers == 0 else f"{result.scheduler}, {result.workers} workers"
    rows = [
        ("runs", f"{s.runs} ({result.scenario}, {result.controller}, {result.duration:g} s each) on {where}"),
        ("gains", f"k_P = {g.kp:g}, k_D = {g.kd:g}, k_F = {g.kf:g}, k_I = {g.ki:g} ({choice.source}, {cert})"),
        ("varied", f"k log-uniform in [k_min, k_max], tilt <= {result.uncertainty.tilt_max_deg:g} deg, "
                   f"payload <= {result.uncertainty.payload_max:g} kg, start offset x "
                   f"{result.uncertainty.start_offset_range}"),
        ("success rate", f"{100 * s.success_rate:.1f}% ({s.successes}/{s.runs}); diverged {s.diverged}, errors {s.errors}"),
        ("criteria", s.criteria),
        ("worst final force error", _g(s.worst_final_force_error, "N")),
        ("worst distance to x_inf", _g(s.worst_distance_to_equilibrium, "m")),
        ("worst tangential error", _g(s.worst_final_tangential_error, "m")),
        ("worst force overshoot", _g(s.worst_force_overshoot, "N")),
        ("worst settling time", _g(s.worst_settling_time, "s") + (f" ({s.unsettled} never settled)" if s.unsettled else "")),
        ("most contact losses", str(s.max_contact_losses)),
        ("deepest penetration", _g(s.worst_max_penetration, "m")),
        ("wall time", _g(result.wall_time, "s")),
    ]
    width = max(len(r[0]) for r in rows)
    typer.echo("\n".join(f"{a.ljust(width)}  {b}" for a, b in rows))


def register(app: typer.Typer) -> None:
    """Add the ``campaign`` command to ``app``.

    Parameters
    ----------
    app : typer.Typer
        The CLI application.
    """

    @app.command("campaign")
    @guarded
    def campaign_cmd(
        problem: Annotated[
            Path | None, typer.Argument(help="TOML problem file; the built-in default (UR5 on a table) when omitted.")
        ] = None,
        runs: Annotated[int, typer.Option("--runs", min=1, help="Number of runs.")] = 100,
        scheduler: Annotated[
            str | None, typer.Option("--scheduler", help="Address of a Dask scheduler (default: local processes).")
        ] = None,
        workers: Annotated[
            int, typer.Option("--workers", min=0, help="Local worker processes (0: run in this process).")
        ] = 2,
        scenario: Annotated[str, typer.Option("--scenario", help="Scenario of every run.")] = "unplanned",
        controller: Annotated[str, typer.Option("--controller", help="paper or full.")] = "paper",
        duration: Annotated[float | None, typer.Option("--duration", help="Simulated time of each run, s.")] = None,
        seed: Annotated[int, typer.Option("--seed", min=0, help="Seed of the sampled uncertainty (>= 0).")] = 0,
        kp: Annotated[float | None, typer.Option("--kp", help=GAIN_FLAG_HELP["kp"])] = None,
        kd: Annotated[float | None, typer.Option("--kd", help=GAIN_FLAG_HELP["kd"])] = None,
        kf: Annotated[float | None, typer.Option("--kf", help=GAIN_FLAG_HELP["kf"])] = None,
        ki: Annotated[float | None, typer.Option("--ki", help=GAIN_FLAG_HELP["ki"])] = None,
        json_out: Annotated[bool, typer.Option("--json", help="Print the summary and every run as JSON.")] = False,
        plot: Annotated[Path | None, typer.Option("--plot", help="Save the campaign figure (.png or .svg).")] = None,
        quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bars or messages.")] = False,
    ) -> None:
        """Run many simulations over sampled stiffness, plane tilt, payload and start."""
        from ..campaign import run_campaign

        output_path(plot, "--plot", (".png", ".svg"))
        prob = load_problem_arg(problem)
        from ..simulate import simulation_problem

        prob, sim_note = simulation_problem(prob)
        if sim_note and not quiet:
            typer.echo(f"note: {sim_note}", err=True)
        from ..campaign import campaign_size, scheduler_address

        campaign_size(prob, runs, duration=duration)  # refuse runaway work before tuning
        if scheduler is not None:
            scheduler_address(scheduler)  # and a malformed --scheduler
        show = False if quiet else None
        choice = resolve_gains(prob, {"kp": kp, "kd": kd, "kf": kf, "ki": ki}, show_progress=show)
        res = run_campaign(
            prob, choice.gains, runs=runs, rho=choice.rho, scheduler=scheduler, workers=workers,
            seed=seed, scenario=scenario, controller=controller, duration=duration, show_progress=show,
        )
        if plot is not None:
            from ..plots import plot_campaign

            plot_campaign(res, plot)
        if json_out:
            out = to_dict(res)
            out["gain_source"] = choice.source
            out["certified"] = choice.certified
            out["bounds_kind"] = choice.bounds.kind
            out["sample_period_status"] = choice.sample_period
            emit_json(out)
            return
        print_campaign(res, choice)
