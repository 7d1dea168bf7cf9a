"""``lyapforce export``: write the certified controller, or its parameters, in one format.

A thin layer over :mod:`lyapforce.export.registry`: the gains are the problem's design as
``tune`` gives it (:func:`lyapforce.gains.workflow.design`), or the gain flags; the chosen
exporter writes its files atomically into ``--out``. Exit codes: 0 written, 1 the gains are not
certified (refused unless ``--force``), 2 bad input (unknown format, a folder with other files
without ``--overwrite``, no sample period for a digital controller, a refused target).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from lyapforce.cli._common import (
    JsonFlag,
    Overrides,
    ProblemArg,
    QuietFlag,
    emit_json,
    fail,
    guarded,
    override_flags,
    stage,
)

__all__ = ["register", "export_command", "EXIT_NOT_CERTIFIED"]

#: Exit code when the gains are not certified and --force was not given.
EXIT_NOT_CERTIFIED = 1


def _formats_help() -> str:
    from lyapforce.export.registry import EXPORTERS

    return "; ".join(f"{e.name}: {e.description}" for e in EXPORTERS.values())


def check_out_folder(out: Path, overwrite: bool) -> None:
    """Refuse an output folder that is a file, or that holds files, before any work.

    Parameters
    ----------
    out : Path
        The ``--out`` folder.
    overwrite : bool
        ``--overwrite`` given.

    Raises
    ------
    SpecError
    """
    from lyapforce.errors import SpecError
    from lyapforce.runtime.io import missing_folder

    if out.exists() and not out.is_dir():
        raise SpecError("--out", f"{str(out)!r} is a file; give a folder for the exported files.")
    if out.is_dir():
        if any(out.iterdir()) and not overwrite:
            raise SpecError("--out", f"folder {str(out)!r} already holds files; give an empty or new "
                                     "folder, or --overwrite to replace the exported files in it.")
    elif not out.parent.is_dir():
        raise SpecError("--out", missing_folder(out.parent))


@guarded
@override_flags()
def export_command(
    problem: ProblemArg = None,
    flags: Overrides = Overrides(),  # noqa: B008 - the gain and bound flags (override_flags)
    fmt: Annotated[str, typer.Option("--format", help="What to write. " + _formats_help() + ".",
                                     show_default=False)] = "",
    out: Annotated[Path | None, typer.Option("--out", help="Folder for the exported files (created when missing; its parent folder must exist).",
                                             show_default=False)] = None,
    force: Annotated[bool, typer.Option("--force", help="Export gains that are not certified; every file then "
                                                        "says so.")] = False,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="Write into a folder that already holds files.")] = False,
    delay_in_interface: Annotated[bool, typer.Option(
        "--delay-in-interface",
        help="The problem's computation delay ([controller] computation_delay = 1) is your robot interface's "
             "(it applies a returned command one cycle later): the exported step returns u at once instead of "
             "delaying it again.")] = False,
    sample_period: Annotated[float | None, typer.Option(
        "--sample-period",
        help="The controller's period T, s (> 0): the gains are designed and checked at it, as if the "
             "problem's simulation.sample_period were T (default: the problem's).", show_default=False)] = None,
    quiet: QuietFlag = False,
    as_json: JsonFlag = False,
) -> None:
    """Export the certified controller (C header, Python module) or its parameters (JSON, YAML, vendor files).

    Gains: the problem's design as `lyapforce tune` gives it; the gain flags replace some or all
    of them (then checked). Gains that are not certified are refused (exit code 1) unless
    --force, and every file then says so.
    """
    from lyapforce.errors import SpecError
    from lyapforce.export.controller import controller_export
    from lyapforce.export.registry import exporter
    from lyapforce.gains.workflow import design

    if not fmt:
        raise SpecError("--format", "give the format to write: " + _formats_help() + ".")
    exp = exporter(fmt)
    if exp.refused is not None:
        raise SpecError("--format", f"{exp.name} is refused: {exp.refused}")
    if out is None:
        raise SpecError("--out", "give the folder to write the exported files to.")
    check_out_folder(out, overwrite)
    prob = flags.load(problem)
    m = 6 if prob.six_dof else 3
    if m not in exp.dimensions:  # before any work: the vendor mappings are translational
        raise SpecError("--format", f"{exp.name} maps the translational law (m = 3) only; for a 6-DOF problem "
                        "export the controller itself (--format c or python) or its parameters (json, yaml).")
    if prob.gains is not None:
        # as `tune`: the default gains are the design's; a [gains] table is what it replaces
        from dataclasses import replace

        prob = replace(prob, gains=None)
        if not quiet:
            typer.echo("note: the problem's [gains] are not used by export; it exports the tuned design "
                       "(give --kp/--kd/--kf/--ki to export other gains).", err=True)
    if sample_period is not None:  # the period the controller runs at: the design is made for it
        from dataclasses import replace

        from lyapforce.spec import positive_number

        T = positive_number("--sample-period", sample_period, unit="s")
        prob = replace(prob, simulation=replace(prob.simulation, sample_period=T))
    if exp.digital and not prob.simulation.sample_period > 0:
        raise SpecError("simulation.sample_period", "the exported controller is digital: give its sample period "
                        "T > 0 s (--sample-period, or simulation.sample_period in the problem file, e.g. 0.001 "
                        "for 1 kHz).")
    given = flags.gains()
    quiet = quiet or as_json  # stdout holds the document only
    with stage("export: bounds and design of the gains", quiet):
        run = design(prob, given or None, show_progress=False if quiet else None)
    ctrl = controller_export(run, forced=force, digital=exp.digital, delay_in_interface=delay_in_interface)
    if not ctrl.certified and not force:
        why = ("`lyapforce check` with the same gains shows the digital loop's scan at T (where it loses "
               "stability), and `lyapforce tune` designs gains with T as a constraint"
               if ctrl.theorem_certified else "Run `lyapforce check` with the same gains for why")
        fail(f"not exported: the gains are not certified ({ctrl.verdict}). {why}; "
             "`lyapforce tune` gives certified gains, or give --force to export them marked as not "
             "certified in every file.", code=EXIT_NOT_CERTIFIED)
    req = run.envelope_requirement
    if req is not None and not req.met:
        # the law moves x_d at the ramp speed it is exported with: the envelope says it bounces there
        a = req.approach
        upto = ("no bounce-free approach" if a.speed_max is None else f"bounce-free only up to {a.speed_max:.4g} m/s"
                + ("" if not a.failure else f"; above it: {a.failure}"))
        what = (f"the approach at {req.approach_speed:g} m/s is not bounce-free for these gains ({upto}, "
                f"{a.integral} integral, on the envelope's scan)" if req.approach_speed is not None else
                f"no approach keeps the peak force within design.max_force = {req.max_force:g} N ({upto})")
        if not force:
            fail(f"not exported: {what}. Lower controller.approach_speed_limit (the set point's ramp speed the "
                 "exported law uses), let `lyapforce tune` design for it (design.approach_speed), or give "
                 "--force.", code=EXIT_NOT_CERTIFIED)
        typer.echo(f"warning: exported with --force although {what}.", err=True)
    paths = exp.write(ctrl, out)
    if not ctrl.certified:
        typer.echo("warning: exported NOT certified gains (--force); every file says so.", err=True)
    if as_json:
        from lyapforce.export.controller import export_summary

        emit_json(export_summary(ctrl, exp.name, paths))
        return
    for p in paths:
        typer.echo(str(p))


def register(app: typer.Typer) -> None:
    """Add the ``export`` command to ``app``."""
    app.command("export")(export_command)
