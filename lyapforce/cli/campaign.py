"""``lyapforce campaign``: many runs over sampled uncertainty, on a Dask cluster.

A thin layer over :func:`lyapforce.simulation.campaign.run_campaign` (the 3-coordinate model)
and, for a 6-DOF problem, :func:`lyapforce.simulation.campaign6.run_campaign6` (the six-joint
arm, contact runs of the paper's law (16)). Gains are chosen as for ``lyapforce simulate``
(flags > ``[gains]`` > tuned), by the one workflow (:func:`lyapforce.gains.workflow.design`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import typer

from lyapforce.cli._common import (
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
from lyapforce.cli._shared import force_text, length_text, resolve_gains, simulated_problem
from lyapforce.export.design_json import campaign_document
from lyapforce.runtime.limits import WORKERS_PER_CPU
from lyapforce.status import Controller, Scenario

__all__ = ["register", "campaign_command", "print_campaign", "print_campaign6"]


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
    where = result.scheduler if result.workers == 0 else f"{result.scheduler}, {result.workers} workers"
    rows = [
        ("runs", f"{s.runs} ({result.scenario}, {result.controller}, {num(result.duration)} s each) on {where}"),
        ("gains", design_gains_text(choice)),
        ("varied", f"k log-uniform in [k_min, k_max], tilt <= {num(result.uncertainty.tilt_max_deg)} deg, "
                   f"payload <= {num(result.uncertainty.payload_max)} kg, start offset x "
                   f"{result.uncertainty.start_offset_range}"),
        ("success rate", f"{100 * s.success_rate:.1f}% ({s.successes}/{s.runs}); diverged {s.diverged}, errors {s.errors}"),
        ("criteria", s.criteria),
        ("worst final force error", force_text(s.worst_final_force_error)),
        ("worst distance to x∞ (12)", length_text(s.worst_distance_to_equilibrium)),
        ("worst tangential error", length_text(s.worst_final_tangential_error)),
        ("worst force overshoot", num(s.worst_force_overshoot, "N", 4)),
        ("worst settling time", num(s.worst_settling_time, "s", 4) + (f" ({s.unsettled} never settled)" if s.unsettled else "")),
        ("most contact losses", str(s.max_contact_losses)),
        ("runs that lost contact", f"{s.runs_lost_contact} of {s.runs} (at least once)"),
        ("deepest penetration", length_text(s.worst_max_penetration)),
        ("wall time", num(result.wall_time, "s", 4)),
    ]
    typer.echo(rows_text(rows))


def print_campaign6(result: Any, choice: Any) -> None:
    """Print a 6-DOF campaign's summary as text.

    Parameters
    ----------
    result : Campaign6Result
        The campaign.
    choice : Design
        Where the gains came from.
    """
    s, u = result.summary, result.uncertainty
    where = result.scheduler if result.workers == 0 else f"{result.scheduler}, {result.workers} workers"
    period = "continuous time" if result.sample_period == 0 else f"T = {num(result.sample_period)} s"
    rows = [
        ("runs", f"{s.runs} of the 6-DOF arm {result.robot} (six joints, branch {result.branch}; "
                 f"{result.scenario}, {result.controller} (16), {period}, {num(result.duration)} s each) on {where}"),
        ("gains", design_gains_text(choice)),
        ("varied", f"k log-uniform in [k_min, k_max], plane tilt <= {num(u.tilt_max_deg)} deg (n = (n_p, 0)), "
                   f"start offset along the plane <= {num(u.tangential_offset_max)} m, |φ_i − φ_d,i| <= "
                   f"{num(u.orientation_offset_max)} rad at the start; no payload (the 6-joint model takes none)"),
        ("success rate", f"{100 * s.success_rate:.1f}% ({s.successes}/{s.runs}); diverged {s.diverged}, errors {s.errors}"),
        ("criteria", s.criteria),
        ("worst final force error", force_text(s.worst_final_force_error)),
        ("worst distance to x∞ (12)", length_text(s.worst_distance_to_equilibrium)),
        ("worst position error", length_text(s.worst_position_error)),
        ("worst orientation error ‖φ − φ_d‖", num(s.worst_orientation_error, "rad", 4)),
        ("worst peak force", num(s.worst_peak_force, "N", 4)),
        ("most contact losses", str(s.max_contact_losses)),
        ("runs that lost contact", f"{s.runs_lost_contact} of {s.runs} (at least once)"),
        ("deepest penetration", length_text(s.worst_max_penetration)),
        ("wall time", num(result.wall_time, "s", 4)),
    ]
    typer.echo("\n".join([s.coordinates, rows_text(rows)]))


@flag_group
@dataclass(frozen=True)
class CampaignFlags:
    """The campaign: how many runs, where they run, what each simulates, the sampling seed."""

    runs: Annotated[int, typer.Option("--runs", min=1, help="Number of runs.")] = 100
    scheduler: Annotated[
        str | None, typer.Option("--scheduler", help="Address of a Dask scheduler, tcp://host:port (default: "
                                 "local processes). The scheduler is trusted: Dask uses pickle, so it can "
                                 "run code in this process; give only one you control.")
    ] = None
    workers: Annotated[
        int, typer.Option("--workers", min=0, help=f"Local worker processes (0: run in this process; at "
                          f"most {WORKERS_PER_CPU} per CPU; no more are started than --runs).")
    ] = 2
    scenario: Annotated[
        str | None, typer.Option("--scenario", help="Scenario of every run: " + Scenario.choices_text()
                                 + f" (default {Scenario.UNPLANNED.value}; a 6-DOF problem runs "
                                 f"{Scenario.CONTACT.value} only).")
    ] = None
    controller: Annotated[str, typer.Option("--controller", help=Controller.choices_text()
                                            + f" (a 6-DOF problem: {Controller.PAPER.value} only).")] = Controller.PAPER.value
    duration: Annotated[float | None, typer.Option("--duration", help="Simulated time of each run, s.")] = None
    seed: Annotated[int, typer.Option("--seed", min=0, help="Seed of the sampled uncertainty (>= 0).")] = 0


@guarded
@override_flags()
@with_flag_groups
def campaign_command(
    problem: ProblemArg = None,
    *,
    campaign: CampaignFlags,
    flags: Overrides = Overrides(),  # noqa: B008 - the override flags (override_flags)
    json_out: Annotated[bool, typer.Option("--json", help="Print the summary and every run as JSON.")] = False,
    plot: Annotated[Path | None, typer.Option("--plot", help="Save the campaign figure (.png or .svg).")] = None,
    quiet: QuietFlag = False,
) -> None:
    """Run many simulations over sampled stiffness, plane tilt, payload and start.

    On a 6-DOF problem: contact runs of the six-joint arm over sampled stiffness, plane tilt and
    start (position along the plane and orientation); no payload.
    """
    runs, scheduler, workers = campaign.runs, campaign.scheduler, campaign.workers
    controller, duration, seed = campaign.controller, campaign.duration, campaign.seed
    with stage("campaign: loading the libraries", quiet):
        from lyapforce.simulation.campaign import run_campaign

    output_path(plot, "--plot", (".png", ".svg"))
    loaded = flags.load(problem)
    if loaded.six_dof:  # [six-dof] hook: the whole 6-joint arm (lyapforce.simulation.campaign6)
        _campaign_six_dof(loaded, flags, campaign, json_out, plot, quiet)
        return
    scenario = Scenario.UNPLANNED.value if campaign.scenario is None else campaign.scenario
    prob = simulated_problem(loaded, quiet)
    from lyapforce.simulation.campaign import campaign_size, scheduler_address

    campaign_size(prob, runs, duration=duration,  # refuse runaway work before tuning
                  workers=None if scheduler is not None else workers)
    if scheduler is not None:
        scheduler_address(scheduler)  # and a malformed --scheduler
    show = False if quiet else None
    choice = resolve_gains(prob, flags, show_progress=show)
    res = run_campaign(
        prob, choice.gains, runs=runs, rho=choice.rho, scheduler=scheduler, workers=workers,
        seed=seed, scenario=scenario, controller=controller, duration=duration, show_progress=show,
    )
    if plot is not None:
        from lyapforce.presentation.plots import plot_campaign

        plot_campaign(res, plot)
    if json_out:
        emit_json(campaign_document(choice, res))
        return
    print_campaign(res, choice)


def _campaign_six_dof(prob: Any, flags: Overrides, campaign: CampaignFlags, json_out: bool,
                      plot: Path | None, quiet: bool) -> None:
    """``campaign`` on a 6-DOF problem: :func:`lyapforce.simulation.campaign6.run_campaign6`.

    What the 6-joint simulation does not model is refused, naming the flag, before any work.
    """
    refused = []
    if campaign.scenario not in (None, Scenario.CONTACT):
        refused.append(f"--scenario {campaign.scenario}: a 6-DOF campaign runs the {Scenario.CONTACT.value} "
                       f"scenario only (its runs start at rest on the plane); drop it or give "
                       f"--scenario {Scenario.CONTACT.value}")
    if campaign.controller != Controller.PAPER:
        refused.append(f"--controller {campaign.controller}: a 6-DOF campaign runs the paper's law (16) only; "
                       f"drop it or give --controller {Controller.PAPER.value}")
    if refused:
        fail("; ".join(refused) + ".")
    from lyapforce.simulation.campaign import campaign_size, scheduler_address
    from lyapforce.simulation.campaign6 import run_campaign6

    campaign_size(prob, campaign.runs, duration=campaign.duration,  # refuse runaway work before tuning
                  workers=None if campaign.scheduler is not None else campaign.workers)
    if campaign.scheduler is not None:
        scheduler_address(campaign.scheduler)
    show = False if quiet else None
    choice = resolve_gains(prob, flags, show_progress=show)
    res = run_campaign6(prob, choice.gains, runs=campaign.runs, rho=choice.rho, scheduler=campaign.scheduler,
                        workers=campaign.workers, seed=campaign.seed, duration=campaign.duration,
                        show_progress=show)
    if plot is not None:
        from lyapforce.presentation.plots import plot_campaign

        plot_campaign(res, plot, force_desired=float(prob.task.force))
    if json_out:
        emit_json(campaign_document(choice, res))
        return
    print_campaign6(res, choice)
    if choice.note:
        typer.echo(f"note: {choice.note}")


def register(app: typer.Typer) -> None:
    """Add the ``campaign`` command to ``app``."""
    app.command("campaign")(campaign_command)
