"""What several commands share: the helpers one command used to import from another.

Commands import only from here and from :mod:`lyapforce.cli._common`, never from each other
(pyproject's import-linter ``independence`` contract over the command modules): the report
folder (:func:`check_report_dir`, :func:`write_job_folder`) of ``tune --report`` and
``report``, the region line of ``tune`` and ``check``, and the gains, simulated problem,
``[controller]`` flags and lengths/forces of ``simulate``, ``campaign`` and ``envelope``.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import typer

from lyapforce.cli._common import Overrides, controller_flag_error, num
from lyapforce.gains.workflow import GAIN_NAMES, Design, design
from lyapforce.presentation.format import guaranteed_region_text
from lyapforce.runtime.numfmt import fmt_below
from lyapforce.spec import Gains, Problem
from lyapforce.tolerances import DISPLAY_FORCE_ATOL, DISPLAY_LENGTH_ATOL

__all__ = ["REPORT_JSON", "REPORT_FILES", "check_report_dir", "write_job_folder", "region_line", "controller_overrides",
           "resolve_gains", "simulated_problem", "length_text", "force_text"]

#: File name of the machine-readable job result written beside the HTML and PDF reports.
REPORT_JSON = "report.json"


#: The files a report folder holds (:func:`write_job_folder`).
REPORT_FILES = ("report.html", "report.pdf", "report.json")


def _previous_report(path: Path) -> bool:
    """Whether ``path``/report.json is a report.json lyapforce wrote (read as JSON, never run)."""
    import json

    try:
        with open(path / REPORT_JSON, "rb") as fh:
            doc = json.loads(fh.read(50_000_000))
    except (OSError, ValueError, RecursionError):
        return False
    return isinstance(doc, dict) and {"schema_version", "versions", "verdict"} <= set(doc)


def check_report_dir(path: Path, option: str = "--report", *, overwrite: bool = False) -> None:
    """Refuse a report folder that cannot or should not be written, before any work is done.

    A new or empty folder, or one that holds a previous report (its three files, with a
    report.json lyapforce wrote), is written; a folder with anything else is refused unless
    ``overwrite`` (as ``lyapforce export --out`` refuses one): the report would land among
    files that are not its own and replace any named like its files.

    Parameters
    ----------
    path : Path
        The folder (created later when missing; its parent must exist).
    option : str
        The option that named it, for messages.
    overwrite : bool
        Write into a folder that holds other files (``--overwrite``).

    Raises
    ------
    SpecError
        A file where the folder should be, a missing parent, a read-only place, or (without
        ``overwrite``) a folder holding files that are not a previous report.
    """
    from lyapforce.errors import SpecError

    if path.exists() and not path.is_dir():
        raise SpecError(option, f"{str(path)!r} is a file; give a folder for report.html, "
                                   "report.pdf and report.json.")
    parent = path if path.exists() else path.parent
    from lyapforce.runtime.io import OutputError, check_writable, missing_folder

    if not parent.is_dir():
        raise SpecError(option, missing_folder(parent))

    try:  # a read-only folder fails now, not after the work
        for name in ("report.html", "report.pdf", REPORT_JSON):
            check_writable(path / name) if path.is_dir() else check_writable(path, folder=True)
    except OutputError as exc:
        raise SpecError(option, str(exc)) from None
    if path.is_dir() and not overwrite:
        names = sorted(p.name for p in path.iterdir())
        other = [n for n in names if n not in REPORT_FILES]
        if other or (names and not _previous_report(path)):
            shown = ", ".join(other[:3] or names[:3]) + (" …" if len(other or names) > 3 else "")
            raise SpecError(option, f"folder {str(path)!r} already holds files that are not a lyapforce report "
                                    f"({shown}); give an empty or new folder, or --overwrite to write report.html, "
                                    "report.pdf and report.json into it (files of those names are replaced, the "
                                    "others left alone).")


def write_job_folder(job, out_dir: Path) -> list[Path]:  # noqa: ANN001 - JobResult, imported lazily
    """Write a main job's ``report.html``, ``report.pdf`` and ``report.json`` to ``out_dir``.

    The one writer of a report folder, for ``lyapforce tune --report DIR`` and
    ``lyapforce report``.

    Parameters
    ----------
    job : JobResult
        The main job's result.
    out_dir : Path
        The folder (created when missing).

    Returns
    -------
    list of Path
        The files written.
    """
    import json

    from lyapforce.export.report_json import job_document
    from lyapforce.report import write_reports
    from lyapforce.report.wording import first_block

    # The JSON is built first and written with the HTML and PDF as one unit: a failure of
    # any of the three keeps the old folder's three files as they were.
    doc = json.dumps(job_document(job, first_block(job)), indent=2, allow_nan=False, ensure_ascii=False)
    files = write_reports(job, out_dir, extra={REPORT_JSON: doc + "\n"})
    return [files.html, files.pdf, Path(out_dir) / REPORT_JSON]


def region_line(roa, e_max: float | None, assumed: bool = False) -> str:  # noqa: ANN001 - RegionOfAttraction
    """The headline's line on the guaranteed region of initial errors and speeds (tune, check).

    Parameters
    ----------
    roa : RegionOfAttraction
        :func:`lyapforce.analysis.attraction.region_of_attraction`.
    e_max : float
        The error radius over which Φ holds, m.
    assumed : bool
        e_max is the default, not the problem's: raw bounds and no workspace (said on the line,
        as the report says it).

    Returns
    -------
    str
    """
    note = " (assumed: the problem gives raw bounds, no workspace)" if assumed else ""
    return (
        f"  guaranteed region (from V (29), ‖e‖ ≤ e_max = {num(e_max)} m{note}): "
        + guaranteed_region_text(roa, plain=True)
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
    from lyapforce.errors import SpecError
    from lyapforce.spec import ControllerSpec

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
    try:
        return replace(problem, controller=ControllerSpec(**{**base, **given}))
    except SpecError as exc:  # name the flag when the value came from one
        raise controller_flag_error(exc, given) from None


def resolve_gains(problem: Problem, flags: Overrides, *, show_progress: bool | None = None) -> Design:
    """The design a run uses (:func:`lyapforce.gains.workflow.design`): flags > ``[gains]`` > tuned.

    A partial set of flags replaces only the gains given; the others are the problem's
    ``[gains]`` or the tuned ones, exactly as ``lyapforce tune`` prints them. Tuned gains are
    read back when this installation tuned them before (``design(..., reuse=True)``: the
    certificate and the sample-period verdict are computed again), since these commands run
    the gains and do not show the tuning's record.

    Parameters
    ----------
    problem : Problem
        The problem.
    flags : Overrides
        The command line's flags (its gains are used here).
    show_progress : bool, optional
        Progress bar of the bounds computation.

    Returns
    -------
    Design
    """
    given = flags.gains()
    gains = Gains(**given) if len(given) == len(GAIN_NAMES) else (given or None)
    return design(problem, gains, show_progress=show_progress, reuse=True)


def simulated_problem(problem: Problem, quiet: bool) -> Problem:
    """The problem as the simulator runs it (:func:`lyapforce.simulation.simulate.simulation_problem`).

    What was put in place (e.g. the analytic point model for a problem without a robot) is
    said on stderr as one ``note:`` line, unless ``quiet``.

    Parameters
    ----------
    problem : Problem
        The problem.
    quiet : bool
        No note.

    Returns
    -------
    Problem
    """
    from lyapforce.simulation.simulate import simulation_problem

    prob, note = simulation_problem(problem)
    if note and not quiet:
        typer.echo(f"note: {note}", err=True)
    return prob


def length_text(value: float | None) -> str:
    """A length in m; at most DISPLAY_LENGTH_ATOL (integrator noise) it prints as 0, saying so."""
    return fmt_below(value, DISPLAY_LENGTH_ATOL, 4, unit="m", plain=True)


def force_text(value: float | None) -> str:
    """A force in N; at most DISPLAY_FORCE_ATOL it prints as 0, saying so."""
    return fmt_below(value, DISPLAY_FORCE_ATOL, 4, unit="N", plain=True)
