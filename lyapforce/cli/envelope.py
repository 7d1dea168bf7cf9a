"""``lyapforce envelope``: which surfaces a gain set can touch, and how fast it can approach.

A thin layer over :func:`lyapforce.envelope.envelope`. Gains: ``--kp --kd --kf --ki`` override
the problem's ``[gains]`` (a partial set replaces only those), which override tuned gains,
through the one workflow (:func:`lyapforce.workflow.design`). ``--integral``,
``--integral-limit`` and ``--contact-threshold`` override the problem's ``[controller]``.
It prints ``k_max_continuous``, ``k_max_sampled`` and ``approach_speed_max`` and the summary
line; ``--json`` prints :meth:`lyapforce.envelope.Envelope.to_dict`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ._common import emit_json, guarded, load_problem_arg, output_path
from .simulate import GAIN_FLAG_HELP, INTEGRAL_HELP, controller_overrides, resolve_gains

__all__ = ["register"]

def _fmt(v: float | None, unit: str, none: str) -> str:
    return none if v is None else f"{v:.4g} {unit}"


def register(app: typer.Typer) -> None:
    """Add the ``envelope`` command to ``app``.

    Parameters
    ----------
    app : typer.Typer
        The CLI application.
    """

    @app.command("envelope")
    @guarded
    def envelope_cmd(
        problem: Annotated[
            Path | None, typer.Argument(help="TOML problem file; the built-in default when omitted.")
        ] = None,
        kp: Annotated[float | None, typer.Option("--kp", help=GAIN_FLAG_HELP["kp"])] = None,
        kd: Annotated[float | None, typer.Option("--kd", help=GAIN_FLAG_HELP["kd"])] = None,
        kf: Annotated[float | None, typer.Option("--kf", help=GAIN_FLAG_HELP["kf"])] = None,
        ki: Annotated[float | None, typer.Option("--ki", help=GAIN_FLAG_HELP["ki"])] = None,
        integral: Annotated[str | None, typer.Option("--integral", help=INTEGRAL_HELP)] = None,
        integral_limit: Annotated[
            float | None, typer.Option("--integral-limit", help="Clamp of the integral, N s.")
        ] = None,
        contact_threshold: Annotated[
            float | None,
            typer.Option("--contact-threshold", help="Force threshold of in_contact, N (default f_d/10)."),
        ] = None,
        no_confirm: Annotated[
            bool, typer.Option("--no-confirm", help="Skip the nonlinear simulations either side of the approach limit.")
        ] = False,
        json_out: Annotated[bool, typer.Option("--json", help="Print the envelope as JSON.")] = False,
        plot: Annotated[
            Path | None, typer.Option("--plot", help="Save peak force and overshoot vs speed and stiffness (.png or .svg).")
        ] = None,
        quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bars or messages.")] = False,
    ) -> None:
        """Stiffness and approach-speed limits of the gains with the problem's loop."""
        from ..envelope import envelope

        output_path(plot, "--plot", (".png", ".svg"))
        prob = load_problem_arg(problem)
        prob = controller_overrides(prob, integral, integral_limit, contact_threshold, None)
        choice = resolve_gains(prob, {"kp": kp, "kd": kd, "kf": kf, "ki": ki},
                               show_progress=False if quiet else None)
        env = envelope(prob, design=choice, confirm=not no_confirm, figure=plot is not None or json_out)
        if plot is not None:
            from ..plots import plot_envelope

            plot_envelope(env, plot)
        if json_out:
            out = env.to_dict()
            out["gain_source"] = choice.source
            out["certified"] = choice.certified
            emit_json(out)
            return
        g = env.gains
        a = env.approach
        rows = [
            ("gains", f"k_P = {g.kp:g} N/m, k_D = {g.kd:g} N s/m, k_F = {g.kf:g}, k_I = {g.ki:g} 1/s "
                      f"({choice.source})"),
            ("k_max continuous", _fmt(env.k_max_continuous, "N/m", "unbounded (stable at every k > 0)")),
            ("k_max sampled", _fmt(env.k_max_sampled.k_max, "N/m", env.k_max_sampled.status.value)),
            ("approach speed max", _fmt(a.speed_max, "m/s", a.status.value)
             + f" ({a.integral} integral)"),
        ]
        if a.failure:
            rows.append(("above it", f"{a.failure} (β = {a.worst_beta:.4g} kg, k = {a.worst_stiffness:.4g} N/m)"))
        for c in env.checks:
            rows.append((f"nonlinear run at {c.speed:.4g} m/s",
                         f"peak {c.peak_force:.4g} N, {c.contact_losses} contact loss(es); "
                         f"{'agrees' if c.agrees else 'DISAGREES'} with the analysis"))
        req = env.requirement
        if req is not None:
            want = [f"peak <= {req.max_force:g} N" if req.max_force is not None else "",
                    f"up to {req.approach_speed:g} m/s" if req.approach_speed is not None else ""]
            rows.append(("design requirement", f"{'met' if req.met else 'NOT met'} "
                         f"({', '.join(w for w in want if w) or 'a bounce-free approach'})"
                         + (f"; narrowed {', '.join(req.changed_limits)}" if req.changed_limits else "")))
        width = max(len(r[0]) for r in rows)
        lines = [f"{n.ljust(width)}  {v}" for n, v in rows]
        lines.append(env.summary())
        lines += [f"note: {n}" for n in env.notes]
        typer.echo("\n".join(lines))
        if plot is not None and not quiet:
            typer.echo(f"figure written to {plot}")
