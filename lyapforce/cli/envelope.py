"""``lyapforce envelope``: which surfaces a gain set can touch, and how fast it can approach.

A thin layer over :func:`lyapforce.gains.envelope.envelope`. Gains: ``--kp --kd --kf --ki`` override
the problem's ``[gains]`` (a partial set replaces only those), which override tuned gains,
through the one workflow (:func:`lyapforce.gains.workflow.design`). ``--integral``,
``--integral-limit`` and ``--contact-threshold`` override the problem's ``[controller]``.
It prints ``k_max_continuous``, ``k_max_sampled`` and ``approach_speed_max`` and the summary
line; ``--json`` prints :meth:`lyapforce.gains.envelope.Envelope.to_dict`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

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
    guarded,
    num,
    output_path,
    override_flags,
    rows_text,
    six_dof_line,
)
from lyapforce.cli._shared import controller_overrides, resolve_gains
from lyapforce.export.design_json import envelope_document

__all__ = ["register", "envelope_command"]


def _limit(value: float | None, unit: str, none: str) -> str:
    return none if value is None else num(value, unit, 4)


@guarded
@override_flags()
def envelope_command(
    problem: ProblemArg = None,
    flags: Overrides = Overrides(),  # noqa: B008 - the gain, bound and stiffness flags (override_flags)
    integral: IntegralOpt = None,
    integral_limit: IntegralLimitOpt = None,
    contact_threshold: ContactThresholdOpt = None,
    no_confirm: Annotated[
        bool, typer.Option("--no-confirm", help="Skip the nonlinear simulations either side of the approach limit.")
    ] = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print the envelope as JSON.")] = False,
    plot: Annotated[
        Path | None, typer.Option("--plot", help="Save peak force and overshoot vs speed and stiffness (.png or .svg).")
    ] = None,
    quiet: QuietFlag = False,
) -> None:
    """Stiffness and approach-speed limits of the gains with the problem's loop.

    Gains, bounds and stiffness range: the flags, else the problem's, as in check and tune.
    """
    from lyapforce.gains.envelope import envelope
    from lyapforce.status import EnvelopeStatus

    output_path(plot, "--plot", (".png", ".svg"))
    loaded = flags.load(problem)
    prob = controller_overrides(loaded, integral, integral_limit, contact_threshold, None)
    choice = resolve_gains(prob, flags, show_progress=False if quiet else None)
    env = envelope(prob, design=choice, confirm=not no_confirm, figure=plot is not None or json_out)
    if plot is not None:
        from lyapforce.presentation.plots import plot_envelope

        plot_envelope(env, plot)
    if json_out:
        emit_json(envelope_document(env, choice))
        return
    a = env.approach
    ks = env.k_max_sampled
    rows = [
        ("gains", design_gains_text(choice)),
        *([("model", six)] if (six := six_dof_line(choice.bounds.result, choice.gains.kp, choice.gains.kd)) else []),
        ("largest k, continuous loop", _limit(env.k_max_continuous, "N/m", "unbounded (stable at every k > 0)")),
        ("largest k, digital loop", _limit(ks.k_max, "N/m", ks.status.value)),
        ("  loop covered", env.k_max_sampled_scope()),
    ]
    if ks.method:
        rows.append(("  found by", ks.method))
    if a.unstable_loop is not None:
        rows.append(("largest approach speed", f"none: the loop is unstable in {a.unstable_loop}"))
    else:
        speed = _limit(a.speed_max, "m/s", a.status.value)
        if a.impact_speed is not None:
            speed += f" (impact at {num(a.impact_speed, 'm/s', 4)})"
        rows.append(("largest approach speed", speed))
    rows.append(("  meaning", env.approach_scope()))
    if a.failure:
        where = (f" (β = {num(a.worst_beta, 'kg', 4)}, k = {num(a.worst_stiffness, 'N/m', 4)})"
                 if a.unstable_loop is None else "")
        label = "above it" if a.status is EnvelopeStatus.BOUNDED else "why"
        rows.append((label, f"{a.failure}{where}"))
    for c in env.checks:
        rows.append((f"nonlinear run at {num(c.speed, 'm/s', 4)}",
                     f"peak {num(c.peak_force, 'N', 4)}, {c.contact_losses} contact loss(es); "
                     f"{'agrees' if c.agrees else 'DISAGREES'} with the analysis"))
    req = env.requirement
    if req is not None:
        want = [f"peak <= {num(req.max_force, 'N')}" if req.max_force is not None else "",
                f"up to {num(req.approach_speed, 'm/s')}" if req.approach_speed is not None else ""]
        rows.append(("design requirement", f"{'met' if req.met else 'NOT met'} "
                     f"({', '.join(w for w in want if w) or 'a bounce-free approach'})"
                     + (f"; narrowed {', '.join(req.changed_limits)}" if req.changed_limits else "")))
    lines = [rows_text(rows), env.summary()]
    lines += [f"note: {n}" for n in env.notes]
    typer.echo("\n".join(lines))
    if plot is not None and not quiet:
        typer.echo(f"figure written to {plot}")


def register(app: typer.Typer) -> None:
    """Add the ``envelope`` command to ``app``.

    Parameters
    ----------
    app : typer.Typer
        The CLI application.
    """
    app.command("envelope")(envelope_command)
