"""Helpers shared by the CLI commands: error mapping, JSON output, problem loading."""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import inspect
import json
import os
import re
import signal
import sys
import threading
import typing
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, TypeVar

import numpy as np
import typer

from lyapforce.analysis.conditions import robustness_rho
from lyapforce.errors import (
    BoundsCoverageWarning,
    CacheWarning,
    InfeasibleError,
    LyapforceError,
    ProofBudgetError,
    SolverInaccurateWarning,
    SpecError,
    interrupted,
)
from lyapforce.runtime import interrupt as _interrupt
from lyapforce.runtime.io import OutputError, missing_folder
from lyapforce.runtime.numfmt import fmt, fmt_interval
from lyapforce.spec import (
    Gains,
    IntegralVariant,
    PlantBounds,
    Problem,
    default_problem,
    load_problem,
    positive_number,
    to_dict,
)
from lyapforce.status import BoundsKind, ErrorKind, solve_counts_text, solver_status_text

__all__ = [
    "guarded", "emit_json", "fail", "json_requested", "load_problem_arg", "output_path", "USAGE_ERROR", "INTERRUPTED",
    "TERMINATED", "EXIT_MET", "EXIT_NOT_MET", "EXIT_INCOMPLETE", "EXIT_TERMINATED", "EXIT_CODES_TEXT",
    "BROKEN_PIPE", "num", "ProblemArg", "GivenGainsProblemArg", "KpOpt", "KdOpt", "KfOpt", "KiOpt", "LambdaMaxOpt", "PhiOpt",
    "LambdaMinOpt", "KMinOpt", "KMaxOpt", "JsonFlag", "QuietFlag", "IntegralOpt", "IntegralLimitOpt",
    "ContactThresholdOpt", "INTEGRAL_HELP", "Overrides", "override_flags", "stage", "gains_text", "design_gains_text", "rows_text", "solver_lines",
    "bounds_text", "coverage_text", "rho_window_text", "robustness_rho", "robustness_text", "GAIN_TEXT",
    "CONTROLLER_FLAGS", "controller_flag_error", "FLAG_FIELDS", "flag_for",
]

from lyapforce.cli import _codes  # noqa: E402 - the codes and the ending state live there
from lyapforce.cli._codes import (  # noqa: E402
    BROKEN_PIPE,
    EXIT_CODES_TEXT,
    EXIT_INCOMPLETE,
    EXIT_MET,
    EXIT_NOT_MET,
    EXIT_TERMINATED,
    INTERRUPTED,
    TERMINATED,
    USAGE_ERROR,
    error_document,
    write_error_document,
)

F = TypeVar("F", bound=Callable[..., Any])


def num(value: float | int | bool | None, unit: str = "", sig: int = 6) -> str:
    """A number as the command line prints it: :func:`lyapforce.runtime.numfmt.fmt`, plain style.

    Parameters
    ----------
    value : float, int, bool or None
        The number.
    unit : str
        Appended after a space.
    sig : int
        Significant digits (6: a printed gain can be pasted back as a flag).

    Returns
    -------
    str
    """
    return fmt(value, sig, unit=unit, plain=True)


def fail(message: str, code: int = USAGE_ERROR, *, kind: str | None = None, field: str | None = None,
         file: str | None = None) -> None:
    """Print ``error: message`` on stderr and exit with ``code`` (no traceback).

    With ``--json`` given to a command that takes it, stdout gets the error document too
    (:func:`lyapforce.cli._codes.error_document`), unless the command already printed its own
    document (a proof out of budget prints its partial bounds, then ends here with exit 3).

    Parameters
    ----------
    message : str
        What is wrong and what to do.
    code : int
        The exit code (2: bad input).
    kind : str, optional
        The document's :class:`~lyapforce.status.ErrorKind` (default: ``incomplete`` for exit
        code 3, else ``input``).
    field : str, optional
        The flag or field at fault (default: a leading ``--flag:`` of ``message``).
    file : str, optional
        The file the value came from, or that could not be accessed.
    """
    _fail(message, code, kind=kind, field=field, file=file, run=_RUNS[-1] if _RUNS else None)


def _fail(message: str, code: int, *, kind: str | None, field: str | None, file: str | None,
          run: _Run | None) -> None:
    """:func:`fail` for the command ``run`` (None: none is running)."""
    typer.echo(f"error: {message}", err=True)
    if json_requested() and not (run is not None and run.json_printed):
        if kind is None:
            kind = ErrorKind.INCOMPLETE if code == EXIT_INCOMPLETE else ErrorKind.INPUT
        if field is None:
            lead = _LEADING_FLAG.match(message)
            field = None if lead is None else lead.group(1)
        write_error_document(error_document(message, code, kind=kind, field=field, file=file,
                                            warnings=_warning_texts(run.caught) if run is not None else []))
    raise typer.Exit(code)


#: A message that starts by naming its flag, ``--x-inf: expected ...``.
_LEADING_FLAG = re.compile(r"^(--[^\s:]+): ")


def json_requested() -> bool:
    """Whether the running command takes ``--json`` and was given it (False outside a command)."""
    ctx = _click_context()
    if ctx is None or ctx.command is None:
        return False
    name = next((p.name for p in ctx.command.params if "--json" in getattr(p, "opts", ())), None)
    return name is not None and bool(ctx.params.get(name))


# Warnings a user cannot act on (library deprecations) are not recorded at all.
_IGNORED = (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning)


def _record_warnings() -> warnings.catch_warnings:
    """A ``catch_warnings`` that records each distinct warning once and never re-issues it."""
    return warnings.catch_warnings(record=True)


@dataclass
class _Run:
    """One running command (:func:`guarded`): the warnings it has recorded so far (for
    ``--json``) and whether its ``--json`` document is out (then an error prints no second one)."""

    caught: list[warnings.WarningMessage] = dataclasses.field(default_factory=list)
    json_printed: bool = False


#: The running commands (:func:`guarded`), innermost last.
_RUNS: list[_Run] = []


def _warning_texts(caught: list[warnings.WarningMessage]) -> list[str]:
    """Each distinct warning once, as printed after ``warning:``."""
    seen: set[tuple[str, str]] = set()
    out = []
    for w in caught:
        key = (w.category.__name__, str(w.message))
        if key in seen:
            continue
        seen.add(key)
        text = str(w.message).strip().splitlines()[0] if str(w.message).strip() else w.category.__name__
        if issubclass(w.category, (SolverInaccurateWarning, BoundsCoverageWarning, CacheWarning)):  # lyapforce's own
            out.append(text)
        else:
            out.append(f"{text} ({w.category.__name__}).")
    return out


def _print_warnings(caught: list[warnings.WarningMessage]) -> None:
    # Called after the recording block has closed: echoing here cannot add to ``caught``
    # (re-issuing inside the block was an endless loop, issue 12 finding 1).
    for text in _warning_texts(caught):
        typer.echo(f"warning: {text}", err=True)


def _silence_stdout() -> None:
    # After EPIPE, point stdout at /dev/null so that the interpreter's final flush is quiet.
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # not a real file (a test runner's buffer)
        pass


def _ending_on_interrupt(run: _Run | None = None) -> int:
    """Print the one line of an interrupt (Ctrl-C) or a SIGTERM; the exit code to end with.

    With ``--json`` (and no document of the command's own out yet), stdout gets the error
    document too, kind ``interrupted``, so that a script reading stdout is told why it is empty.
    """
    if _codes.IGNORE_SIGINT_WHEN_ENDING and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    _codes.interrupt_reported = True
    if _interrupt.terminated():
        message, code = "terminated.", TERMINATED
    else:
        message, code = "interrupted.", INTERRUPTED
    typer.echo(f"error: {message}", err=True)
    if json_requested() and not (run is not None and run.json_printed):
        write_error_document(error_document(
            message, code, kind=ErrorKind.INTERRUPTED,
            warnings=_warning_texts(run.caught) if run is not None and run.caught is not None else []))
    return code


#: The problem field each command-line flag sets, by the flag's parameter name: an error in
#: one of these fields names the flag (``--kp``, not ``gains.kp``) when the flag was given.
FLAG_FIELDS = {
    "gains.kp": "kp", "gains.kd": "kd", "gains.kf": "kf", "gains.ki": "ki",
    "bounds.lambda_max": "lambda_max", "bounds.phi": "phi", "bounds.lambda_min": "lambda_min",
    "stiffness.k_min": "k_min", "stiffness.k_max": "k_max",
    "environment.stiffness_min": "k_min", "environment.stiffness_max": "k_max",
    "simulation.duration": "duration", "simulation.sample_period": "sample_period",
    "sensor.noise_std": "noise", "sensor.delay_samples": "delay_samples",
    "robot.name": "robot", "robot.urdf": "urdf", "robot.frame": "frame", "robot.lock": "lock",
    "robot.lock_values": "lock_values", "robot.payload": "payload",
    "workspace.branch": "branch", "workspace.e_max": "e_max", "safety_factor": "safety_factor",
    "design.robustness_min": "robustness",
    "scenario": "scenario", "controller": "controller", "integrator": "integrator", "solver": "solver",
}


def _click_context() -> Any:
    """The running command's click context (typer's own click, vendored or not), or None."""
    import importlib

    package = typer.Context.__mro__[1].__module__.rsplit(".", 1)[0]  # "click" or "typer._click"
    return importlib.import_module(f"{package}.globals").get_current_context(silent=True)


def flag_for(field: str) -> str | None:
    """The flag that set ``field`` on this command line (``"--kp"`` for ``gains.kp``), or None.

    Parameters
    ----------
    field : str
        A problem field, as a :class:`~lyapforce.errors.SpecError` names it (an index such
        as ``robot.lock[0]`` counts as its list).

    Returns
    -------
    str or None
        None when no flag sets the field, or the flag was not given on the command line.
    """
    param = FLAG_FIELDS.get(field.split("[", 1)[0])
    ctx = _click_context()
    if param is None or ctx is None:
        return None
    option = next((p for p in ctx.command.params if p.name == param), None)
    source = ctx.get_parameter_source(param)
    if option is None or source is None or source.name != "COMMANDLINE":
        return None
    return max(option.opts, key=len)


def _error_field(exc: LyapforceError) -> tuple[str | None, str | None]:
    """The flag or field an error is about (the flag when a flag gave the value) and the file the
    value came from, for the ``--json`` error document; (None, None) when it names neither."""
    if not isinstance(exc, SpecError):
        return None, None
    path = getattr(exc, "path", None)
    flag = flag_for(exc.field) if path is None else None
    return flag or exc.field, path


def _as_given(exc: LyapforceError) -> str:
    """The error's text, naming the flag rather than the field when a flag gave the value."""
    if isinstance(exc, SpecError) and getattr(exc, "path", None) is None:
        flag = flag_for(exc.field)
        if flag is not None:
            return f"{flag}: {exc.message}"
    return str(exc)


def guarded(fn: F) -> F:
    """Decorator for command bodies: errors, warnings and interrupts become one line each.

    - :class:`LyapforceError`: ``error: ...`` on stderr, exit 2.
    - ``OSError``: ``error: cannot access PATH: cause.``, exit 2.
    - Python warnings raised during the command are recorded (each distinct one once) and
      printed after it as one ``warning: ...`` line each; library deprecations are dropped.
    - Ctrl-C (``KeyboardInterrupt``): ``error: interrupted.``, exit 130. Commands that start
      worker processes shut them down before the interrupt reaches this point.
    - SIGTERM (once :func:`lyapforce.runtime.interrupt.catch_sigterm` is in place, as the
      console script does): the same clean-up, then ``error: terminated.``, exit 143.
    - A closed stdout (``| head -1``): nothing printed, exit 141.
    - With ``--json``, an error (exit 1, 2 or 3) also prints one JSON document on stdout,
      ``{"error": {"kind", "message", "field", "file"}, "exit_code", "warnings"}``
      (:func:`fail`), unless the command's own document is already out.
    """

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        run = _Run()
        try:
            try:
                with _record_warnings() as rec, _interrupt.noted():
                    run.caught = rec  # type: ignore[assignment]
                    _RUNS.append(run)
                    warnings.simplefilter("default")
                    for category in _IGNORED:
                        warnings.simplefilter("ignore", category)
                    try:
                        out = fn(*args, **kwargs)
                    except Exception as exc:
                        # A Ctrl-C can break a library half-way through without reaching us as
                        # KeyboardInterrupt (numba's compiler then fails with "no compiled object
                        # yet"): once a SIGINT was noted, whatever the command raises is the
                        # interrupt's doing.
                        if _interrupt.requested():
                            raise (_interrupt.Terminated if _interrupt.terminated() else KeyboardInterrupt) from exc
                        raise
                    # A Ctrl-C that a library swallowed (raised inside a finaliser) still ends here.
                    _interrupt.check()
                    _flush_stdout()  # a closed pipe or a full disk shows here, not at exit
                    return out
            finally:
                if _RUNS and _RUNS[-1] is run:
                    _RUNS.pop()
                _print_warnings(run.caught)
        except KeyboardInterrupt:  # Terminated (SIGTERM) included: exit 143
            raise typer.Exit(_ending_on_interrupt(run)) from None
        except BrokenPipeError:
            _silence_stdout()
            raise typer.Exit(BROKEN_PIPE) from None
        except InfeasibleError as exc:  # no gains meet the requirements: "not met", not bad input
            _fail(_as_given(exc), EXIT_NOT_MET, kind=ErrorKind.INFEASIBLE, field=None, file=None, run=run)
        except ProofBudgetError as exc:  # a budget ran out before the answer was complete
            _fail(_as_given(exc), EXIT_INCOMPLETE, kind=ErrorKind.INCOMPLETE, field=None, file=None, run=run)
        except LyapforceError as exc:
            field, file = _error_field(exc)
            _fail(_as_given(exc), USAGE_ERROR, kind=ErrorKind.INPUT, field=field, file=file, run=run)
        except (np.linalg.LinAlgError, FloatingPointError) as exc:
            # A safety net: extreme but admitted inputs can still break a factorisation.
            _fail(f"the computation broke down numerically ({exc}); the inputs are probably far "
                  "outside physical magnitudes: check their units.", 1, kind=ErrorKind.NUMERICAL, field=None,
                  file=None, run=run)
        except OSError as exc:  # a file that cannot be read or written: say which, no traceback
            name = getattr(exc, "filename", None)
            where = f" {str(name)!r}" if name else ""
            _fail(f"cannot access{where}: {exc.strerror or exc}.", USAGE_ERROR, kind=ErrorKind.FILE, field=None,
                  file=str(name) if name else None, run=run)
        except Exception as exc:  # a Ctrl-C wrapped by a library (numba: SystemError from it)
            if not interrupted(exc):
                raise
            raise typer.Exit(_ending_on_interrupt(run)) from None

    return wrapper  # type: ignore[return-value]


def _flush_stdout() -> None:
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        raise
    except OSError as exc:  # stdout redirected to a full disk: say so, it has no file name
        raise OutputError(f"cannot write to standard output: {exc.strerror or exc}.") from None


@contextlib.contextmanager
def stage(text: str, quiet: bool = False) -> Iterator[None]:
    """A progress bar naming one step that has no bar of its own (imports, a solve, one run).

    Parameters
    ----------
    text : str
        The stage, ``"command: what runs"`` (``"report: loading the libraries"``).
    quiet : bool
        No bar (``--quiet``); it is also off when stderr is not a terminal.
    """
    from lyapforce.runtime.progress import progress_bar

    with progress_bar(1, text, show=False if quiet else None) as bar:
        yield
        bar.advance()


def emit_json(obj: Any, *, with_warnings: bool = True) -> None:
    """Write ``obj`` (a dataclass, dict or list) as indented JSON on stdout.

    With ``with_warnings``, a document (an object) gets ``warnings``: every warning the
    command raised before it, each once, as stderr prints it after ``warning:`` (an empty list
    when none), so that a script reading ``--json`` sees a solver's inaccuracy too. ``validate``
    prints data to read back (the problem, its schema) without it.
    """
    doc = to_dict(obj)
    if with_warnings and isinstance(doc, dict):
        doc = {**doc, "warnings": _warning_texts(_RUNS[-1].caught) if _RUNS else []}
    text = json.dumps(doc, indent=2, allow_nan=False) + "\n"
    if _RUNS:  # from here on an error prints no second document (stdout holds one)
        _RUNS[-1].json_printed = True
    try:
        sys.stdout.write(text)
    except BrokenPipeError:
        raise
    except OSError as exc:
        raise OutputError(f"cannot write to standard output: {exc.strerror or exc}.") from None


def load_problem_arg(path: Path | None) -> Problem:
    """The problem named on the command line, or the built-in default when ``path`` is None."""
    return default_problem() if path is None else load_problem(path)


def output_path(path: Path | None, field: str, suffixes: tuple[str, ...]) -> Path | None:
    """Check an output file named on the command line *before* any work is done.

    Parameters
    ----------
    path : Path or None
        The file (None: no output requested).
    field : str
        The option's name for messages (``"--plot"``).
    suffixes : tuple of str
        Accepted suffixes, lower case with the dot (``(".png", ".svg")``).

    Returns
    -------
    Path or None
        ``path`` unchanged.

    Raises
    ------
    SpecError
        If the suffix is not accepted, the folder does not exist, or it is not writable.
    """
    if path is None:
        return None
    if path.suffix.lower() not in suffixes:
        raise SpecError(field, f"cannot write {str(path)!r}: use a file name ending in {' or '.join(suffixes)}.")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise SpecError(field, missing_folder(parent))
    if not os.access(parent, os.W_OK):
        raise SpecError(field, f"folder {str(parent)!r} is not writable; choose another path.")
    if path.is_dir():
        raise SpecError(field, f"{str(path)!r} is a folder; give a file name.")
    from lyapforce.runtime.io import check_writable

    try:
        check_writable(path)
    except OutputError as exc:
        raise SpecError(field, str(exc)) from None
    return path


# --- The one grammar of the analysis commands -------------------------------------------------
# check, tune, repair, simulate, campaign and report take the same optional PROBLEM argument and
# the same gain and bound overrides, declared once here so that their names and help cannot drift.

#: The optional problem file, the first argument of every analysis command.
ProblemArg = Annotated[
    Path | None,
    typer.Argument(
        help="TOML problem file; the built-in default (UR5 on a table) when omitted.", show_default=False,
    ),
]
#: The problem file of check and repair, which judge given gains: without it they use no problem
#: (not the built-in default), so the flags must give the gains and the bounds.
GivenGainsProblemArg = Annotated[
    Path | None,
    typer.Argument(
        help="TOML problem file (gains, bounds or robot, stiffness range, limits). Without it no "
        "problem is assumed: give the four gains and both --lambda-max and --phi.",
        show_default=False,
    ),
]
KpOpt = Annotated[float | None, typer.Option("--kp", help="Position gain k_P, N/m (overrides the problem's gains).")]
KdOpt = Annotated[float | None, typer.Option("--kd", help="Damping k_D, N·s/m (overrides the problem's gains).")]
KfOpt = Annotated[float | None, typer.Option("--kf", help="Force gain k_F, dimensionless (overrides the problem's gains).")]
KiOpt = Annotated[float | None, typer.Option("--ki", help="Integral force gain k_I, 1/s (overrides the problem's gains).")]
LambdaMaxOpt = Annotated[
    float | None, typer.Option("--lambda-max", help="λ_M, largest eigenvalue bound of B, kg (overrides the problem's bounds)."),
]
PhiOpt = Annotated[float | None, typer.Option("--phi", help="Φ of (28), kg (overrides the problem's bounds).")]
LambdaMinOpt = Annotated[
    float | None, typer.Option("--lambda-min", help="λ_m, smallest eigenvalue bound of B, kg (overrides the problem's bounds)."),
]
KMinOpt = Annotated[float | None, typer.Option("--k-min", help="Smallest environment stiffness, N/m (with --k-max).")]
KMaxOpt = Annotated[float | None, typer.Option("--k-max", help="Largest environment stiffness, N/m (with --k-min).")]
JsonFlag = Annotated[bool, typer.Option("--json", help="Print the result as JSON.")]
QuietFlag = Annotated[bool, typer.Option("--quiet", "-q", help="No progress bars or notes.")]

# The [controller] flags of simulate and envelope.
INTEGRAL_HELP = (
    "Force integral in free space: always (as printed in (16)), in_contact (only while the "
    "measured force exceeds the threshold), clamped (|integral| <= --integral-limit). In "
    "contact all three are the law (16): the steady state (12)-(13) is unchanged."
)
IntegralOpt = Annotated[str | None, typer.Option("--integral", help=INTEGRAL_HELP)]
IntegralLimitOpt = Annotated[
    float | None, typer.Option("--integral-limit", help="Clamp of the integral, N s (integral = clamped).")
]
ContactThresholdOpt = Annotated[
    float | None, typer.Option("--contact-threshold", help="Force threshold of in_contact, N (default f_d/10).")
]

#: The command-line flag of each [controller] field (simulate, envelope).
CONTROLLER_FLAGS = {
    "integral": "--integral", "integral_limit": "--integral-limit",
    "contact_threshold": "--contact-threshold", "approach_speed_limit": "--approach-speed-limit",
}


def controller_flag_error(exc: SpecError, given: dict[str, Any]) -> SpecError:
    """A ``[controller]`` error named by the flag it came from when the value came from one.

    Parameters
    ----------
    exc : SpecError
        The error of :class:`~lyapforce.spec.ControllerSpec` (``field`` ``controller.NAME``).
    given : dict
        The fields given on the command line (name to value).

    Returns
    -------
    SpecError
        ``exc`` itself when the offending value came from the problem file.
    """
    name = exc.field.removeprefix("controller.")
    if name in given and name in CONTROLLER_FLAGS:
        return SpecError(CONTROLLER_FLAGS[name], exc.message)
    if name == "integral_limit" and given.get("integral") == IntegralVariant.CLAMPED:
        return SpecError("--integral", "clamped needs a limit: give --integral-limit (> 0, in N s), or "
                                       "controller.integral_limit in the problem file.")
    return exc


#: Each gain's key, printed name and unit.
GAIN_TEXT = (("kp", "k_P", "N/m"), ("kd", "k_D", "N·s/m"), ("kf", "k_F", ""), ("ki", "k_I", "1/s"))

#: The gain flags, in ``--help`` order: (parameter name, declaration).
_GAIN_FLAGS = (("kp", KpOpt), ("kd", KdOpt), ("kf", KfOpt), ("ki", KiOpt))
#: The bound and stiffness flags, in ``--help`` order.
_BOUND_FLAGS = (
    ("lambda_max", LambdaMaxOpt), ("phi", PhiOpt), ("lambda_min", LambdaMinOpt),
    ("k_min", KMinOpt), ("k_max", KMaxOpt),
)


@dataclass(frozen=True)
class Overrides:
    """The gain, bound and stiffness flags of one command line (None: not given).

    A command declares one parameter ``flags: Overrides`` and the :func:`override_flags`
    decorator gives it the flags themselves, so that every analysis command has the same
    names, help and rules for them.

    Parameters
    ----------
    kp, kd, kf, ki : float, optional
        ``--kp``, ``--kd`` (N·s/m), ``--kf``, ``--ki`` (1/s); ``kp`` in N/m.
    lambda_max, phi, lambda_min : float, optional
        ``--lambda-max``, ``--phi``, ``--lambda-min``, kg.
    k_min, k_max : float, optional
        ``--k-min``, ``--k-max``, N/m.
    """

    kp: float | None = None
    kd: float | None = None
    kf: float | None = None
    ki: float | None = None
    lambda_max: float | None = None
    phi: float | None = None
    lambda_min: float | None = None
    k_min: float | None = None
    k_max: float | None = None

    def gains(self) -> dict[str, float]:
        """The gains given, ``{"kp": ...}`` for those present.

        Returns
        -------
        dict of str to float
        """
        return {k: float(getattr(self, k)) for k, _ in _GAIN_FLAGS if getattr(self, k) is not None}

    def gains_over(self, table: Gains | None, purpose: str) -> Gains:
        """A full gain set: the flags given, the rest from ``table`` (a problem's ``[gains]``).

        Parameters
        ----------
        table : Gains, optional
            The gains the flags complete (None: the flags must give all four).
        purpose : str
            What the gains are for, for the message (``"the gains to check"``).

        Returns
        -------
        Gains

        Raises
        ------
        SpecError
            When a gain is in neither, naming the missing flags.
        """
        given = {**({} if table is None else to_dict(table)), **self.gains()}
        missing = [f"--{k}" for k, _ in _GAIN_FLAGS if k not in given]
        if missing:
            raise SpecError("gains", f"give {', '.join(missing)} (or a problem file with a [gains] table): {purpose}.")
        return Gains(**given)

    def bounds_given(self) -> bool:
        """Whether any bound flag (``--lambda-max``, ``--phi``, ``--lambda-min``) was given.

        Returns
        -------
        bool
        """
        return any(v is not None for v in (self.lambda_max, self.phi, self.lambda_min))

    def stiffness(self) -> tuple[float, float] | None:
        """The ``--k-min``/``--k-max`` range, N/m (None: neither given).

        Returns
        -------
        (float, float) or None

        Raises
        ------
        SpecError
            When only one of them is given, or one is not a number in (0, 1e15] N/m (the rule
            of a problem file's ``environment.stiffness_min/max``), or ``--k-min > --k-max``.
        """
        if (self.k_min is None) != (self.k_max is None):
            raise SpecError(
                "stiffness range",
                "give both --k-min and --k-max (N/m); for a single stiffness give the same value twice.",
            )
        if self.k_min is None:
            return None
        kmin = positive_number("--k-min", self.k_min, unit="N/m")
        kmax = positive_number("--k-max", self.k_max, unit="N/m")
        if kmin > kmax:
            raise SpecError("--k-min", f"{kmin:g} N/m exceeds --k-max {kmax:g} N/m; give --k-min <= --k-max.")
        return kmin, kmax

    def plant_bounds(self) -> PlantBounds:
        """The bounds given by the flags alone (no problem file), validated.

        Returns
        -------
        PlantBounds

        Raises
        ------
        SpecError
            When ``--lambda-max`` or ``--phi`` is missing.
        """
        if self.lambda_max is None or self.phi is None:
            raise SpecError("plant bounds", "give a PROBLEM.toml or both --lambda-max and --phi (kg).")
        return PlantBounds(lambda_max=self.lambda_max, phi=self.phi, lambda_min=self.lambda_min)

    def apply(self, problem: Problem) -> Problem:
        """The problem with the bound and stiffness flags put in place of its own values.

        Bound flags replace the problem's ``[bounds]`` table (the robot, if any, is then only
        simulated, not bounded); a bound not given is taken from the table, and without a table
        both ``--lambda-max`` and ``--phi`` are needed. ``--k-min``/``--k-max`` replace the
        environment's stiffness range and come together. The gain flags are not applied:
        each command says how they combine with the problem's ``[gains]``.

        Parameters
        ----------
        problem : Problem
            The problem as read.

        Returns
        -------
        Problem
            Validated again by its constructor (a bad value names its flag's field).

        Raises
        ------
        SpecError
            Half a stiffness range, or bounds missing λ_M or Φ.
        """
        from dataclasses import replace

        stiffness = self.stiffness()
        if stiffness is not None:
            env = replace(problem.environment, stiffness_min=stiffness[0], stiffness_max=stiffness[1])
            problem = replace(problem, environment=env)
        if self.bounds_given():
            table = problem.bounds

            def pick(flag: float | None, name: str) -> float | None:
                return flag if flag is not None else (None if table is None else getattr(table, name))

            # a given value is judged first: `--lambda-max -1` is a bad value, not a missing --phi
            for flag, value in (("--lambda-max", self.lambda_max), ("--lambda-min", self.lambda_min)):
                if value is not None:
                    positive_number(flag, value, unit="kg")
            if self.phi is not None and not self.phi >= 0:  # Φ = 0 is a constant inertia
                raise SpecError("--phi", f"must be >= 0 kg, got {self.phi!r}.")
            lm, ph = pick(self.lambda_max, "lambda_max"), pick(self.phi, "phi")
            if lm is None or ph is None:
                raise SpecError(
                    "--lambda-max/--phi", "give both (or a problem file with a [bounds] table to take the other from)."
                )
            bounds = PlantBounds(lambda_max=lm, phi=ph, lambda_min=pick(self.lambda_min, "lambda_min"),
                                 source="command line")
            problem = replace(problem, bounds=bounds)
        return problem

    def load(self, path: Path | None) -> Problem:
        """The problem named on the command line (:func:`load_problem_arg`) with :meth:`apply`.

        Parameters
        ----------
        path : Path, optional
            The problem file (None: the built-in default).

        Returns
        -------
        Problem
        """
        return self.apply(load_problem_arg(path))


def override_flags(*, gains: bool = True, bounds: bool = True) -> Callable[[F], F]:
    """Give a command the shared override flags in place of its ``flags: Overrides`` parameter.

    The flags take the place of that parameter in the command's signature (and so in its
    ``--help``); the command receives them as one :class:`Overrides`.

    Parameters
    ----------
    gains : bool
        Declare ``--kp --kd --kf --ki``.
    bounds : bool
        Declare ``--lambda-max --phi --lambda-min --k-min --k-max``.

    Returns
    -------
    callable
        The decorator.
    """
    declared = (_GAIN_FLAGS if gains else ()) + (_BOUND_FLAGS if bounds else ())

    def decorate(fn: F) -> F:
        sig = inspect.signature(fn, eval_str=True)
        if "flags" not in sig.parameters:
            raise TypeError(f"{fn.__name__} has no `flags: Overrides` parameter")
        flag_params = [
            inspect.Parameter(name, inspect.Parameter.POSITIONAL_OR_KEYWORD, default=None, annotation=ann)
            for name, ann in declared
        ]
        params: list[inspect.Parameter] = []
        for p in sig.parameters.values():
            params.extend(flag_params if p.name == "flags" else [p])

        @functools.wraps(fn)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            given = {name: kwargs.pop(name, None) for name, _ in declared}
            return fn(*args, flags=Overrides(**given), **kwargs)

        wrapper.__signature__ = sig.replace(parameters=params)  # type: ignore[attr-defined]
        wrapper.__annotations__ = {p.name: p.annotation for p in params if p.annotation is not p.empty}
        if sig.return_annotation is not sig.empty:
            wrapper.__annotations__["return"] = sig.return_annotation
        return wrapper  # type: ignore[return-value]

    return decorate


def flag_group(cls: type) -> type:
    """Mark a frozen dataclass as a group of command-line flags for :func:`with_flag_groups`.

    Each field is annotated ``Annotated[T, typer.Option("--name", help=...)]`` and has a
    default; the group's defaults are the library's (a command takes them from there, not from
    its own literals).

    Parameters
    ----------
    cls : type
        A frozen dataclass.

    Returns
    -------
    type
        The same class, marked.
    """
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls.__name__} is not a dataclass")
    cls.__flag_group__ = True  # type: ignore[attr-defined]
    return cls


def with_flag_groups(fn: F) -> F:
    """Give a command the flags of each :func:`flag_group` parameter in place of the parameter.

    A command ``def cmd(problem: Path, robot: RobotFlags, out: OutputFlags)`` shows, in its
    signature and its ``--help``, every field of ``RobotFlags`` and ``OutputFlags`` as a flag,
    and receives one instance of each: commands keep short signatures and share flag groups.

    Parameters
    ----------
    fn : callable
        The command.

    Returns
    -------
    callable
        The command with the expanded signature.
    """
    sig = inspect.signature(fn, eval_str=True)
    params: list[inspect.Parameter] = []
    groups: dict[str, tuple[type, tuple[str, ...]]] = {}
    seen: set[str] = set(sig.parameters)
    for p in sig.parameters.values():
        ann = p.annotation
        if not (isinstance(ann, type) and getattr(ann, "__flag_group__", False)):
            params.append(p)
            continue
        hints = typing.get_type_hints(ann, include_extras=True)
        names = []
        for f in dataclasses.fields(ann):
            if f.name in seen and f.name != p.name:
                raise TypeError(f"{fn.__name__}: flag {f.name!r} of {ann.__name__} is declared twice")
            seen.add(f.name)
            default = f.default if f.default is not dataclasses.MISSING else None
            params.append(inspect.Parameter(f.name, inspect.Parameter.POSITIONAL_OR_KEYWORD, default=default,
                                            annotation=hints[f.name]))
            names.append(f.name)
        groups[p.name] = (ann, tuple(names))

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        for pname, (cls, names) in groups.items():
            kwargs[pname] = cls(**{n: kwargs.pop(n) for n in names if n in kwargs})
        return fn(*args, **kwargs)

    wrapper.__signature__ = sig.replace(parameters=params)  # type: ignore[attr-defined]
    wrapper.__annotations__ = {p.name: p.annotation for p in params if p.annotation is not p.empty}
    if sig.return_annotation is not sig.empty:
        wrapper.__annotations__["return"] = sig.return_annotation
    return wrapper  # type: ignore[return-value]


def gains_text(gains: Gains) -> str:
    """A gain set as the command line prints it: ``k_P = 2000 N/m, k_D = 200 N·s/m, k_F = 1, k_I = 5 1/s``.

    Parameters
    ----------
    gains : Gains
        The gains.

    Returns
    -------
    str
    """
    return ", ".join(f"{name} = {num(getattr(gains, key), unit)}" for key, name, unit in GAIN_TEXT)


def design_gains_text(run: Any, certified: bool | None = None) -> str:
    """A design's gains with where they came from and the verdict: ``k_P = … 1/s (tuned, certified)``.

    Parameters
    ----------
    run : Design
        The design (:func:`lyapforce.gains.workflow.design`).
    certified : bool, optional
        The verdict to state (default: the design's own; the main job's also counts the
        certificate's numpy re-check).

    Returns
    -------
    str
    """
    ok = run.certified if certified is None else certified
    done = getattr(run, "completed_from", ())
    source = str(run.source)
    if done:  # a partial set of flags: say which gains were not given and where they come from
        symbol = {key: sym for key, sym, _ in GAIN_TEXT}
        names = ", ".join(symbol.get(k, k) for k, _ in done)
        source = f"given, with {names} from the {done[0][1]} design"
    status = getattr(run, "sample_period", None)
    digital_bad = ok and status is not None and not status.ok
    if getattr(run, "stored", False):  # read back from the disk cache (lyapforce.gains.stored)
        verdict = "certified; read back from an earlier run, certificate re-checked" if ok else "NOT certified"
    else:
        verdict = "certified" if ok else "NOT certified"
    if digital_bad:  # (41)-(43) hold, but the controller that runs them is digital and unstable at T
        verdict = ("certified by (41)-(43) for continuous time, NOT certified for this digital loop: "
                   "unstable at T")
    return f"{gains_text(run.gains)} ({source}, {verdict})"


def solver_lines(stats: Any, inaccurate: bool, what: str) -> list[str]:
    """How the solver reached a design or a repair: solver, statuses, times, and its notes.

    Parameters
    ----------
    stats : SolveStats
        :class:`lyapforce.gains.synthesis.SolveStats` of the result.
    inaccurate : bool
        Whether the result rests on inaccurate or unresolved solves (a WARNING line).
    what : str
        ``"design"`` or ``"repair"``, for that line.

    Returns
    -------
    list of str
    """
    if not stats.solves:  # e.g. repair of gains that are already certified
        return [f"solver: none needed (no SDP solved; wall {stats.wall_time:.3g} s)"] + [
            f"  note: {n}" for n in stats.notes]
    lines = [
        f"solver: {stats.solver}, {stats.solves} SDPs"
        + (f" ({stats.inaccurate} inaccurate)" if stats.inaccurate else "")
        + f", the last {solver_status_text(stats.status)}"
        + f", solver time {stats.solver_time:.3g} s, wall {stats.wall_time:.3g} s",
    ]
    if stats.status_counts:
        lines.append(f"solves: {solve_counts_text(stats.status_counts)}")
    if inaccurate:
        lines.append(f"WARNING: the {what} rests on inaccurate or unresolved solves (it is still certified):")
    return lines + [f"  note: {n}" for n in stats.notes]


def rows_text(rows: list[tuple[str, str]]) -> str:
    """``name  value`` lines, the values aligned in one column.

    Parameters
    ----------
    rows : list of (str, str)
        Names and values.

    Returns
    -------
    str
    """
    width = max(len(name) for name, _ in rows)
    return "\n".join(f"{name.ljust(width)}  {value}" for name, value in rows)


def bounds_text(bounds: PlantBounds) -> str:
    """Plant bounds as the command line prints them: ``λ_M = 6 kg, Φ = 4 kg, λ_m = 2 kg``.

    Parameters
    ----------
    bounds : PlantBounds
        The bounds (λ_m printed when known).

    Returns
    -------
    str
    """
    text = f"λ_M = {num(bounds.lambda_max, 'kg')}, Φ = {num(bounds.phi, 'kg')}"
    return text if bounds.lambda_min is None else f"{text}, λ_m = {num(bounds.lambda_min, 'kg')}"


def coverage_text(result: Any, kp: float | None = None, ball_outside: str = "",
                  kd: float | None = None) -> str | None:
    """Which arm, box and IK branches a robot's bounds (and so the verdict) cover, in one line.

    Parameters
    ----------
    result : BoundsResult
        :attr:`lyapforce.gains.workflow.ProblemBounds.result`.
    ball_outside : str, optional
        :attr:`lyapforce.gains.workflow.ProblemBounds.ball_outside`: when the error ball leaves
        the box, the line says that only motions staying in the box are covered.

    Returns
    -------
    str or None
        ``"ur5 over the box x ∈ [0.3, 0.5], … m, ‖e‖ ≤ 0.05 m, IK branches left_up, … (worst
        case; λ_M on right_down)"``; None for bounds given in the problem file (no arm). A
        6-DOF result adds its orientation box and the line of
        :func:`lyapforce.plant.bounds.six_dof_text` (with the rotational stiffness when ``kp``,
        N/m, is given).
    """
    ws = getattr(result, "workspace", None)
    if ws is None or result.kind is BoundsKind.GIVEN:
        return None
    box = ", ".join(f"{c} ∈ [{num(lo)}, {num(hi)}]" for c, lo, hi in zip("xyz", ws.lower, ws.upper, strict=True))
    names = [b.name for b in result.branches] or [ws.branch]
    text = f"{result.robot} over the box {box} m, ‖e‖ ≤ {num(ws.e_max)} m, IK branch{'es' if len(names) > 1 else ''} {', '.join(names)}"
    if len(names) > 1 and result.lambda_max_at is not None and result.lambda_max_at.branch:
        text += f" (worst case; λ_M on {result.lambda_max_at.branch})"
    if result.unreachable_branches:
        text += f"; {', '.join(result.unreachable_branches)} left out (do not reach the whole box)"
    coords = getattr(result, "coordinates", None)
    if coords is not None:
        from lyapforce.plant.bounds import six_dof_text

        text += f"; {six_dof_text(coords, kp, kd)}"
    if ball_outside:
        text += ("; only motions that stay inside the box are covered: the error ball ‖e‖ ≤ e_max "
                 "leaves it (the warning says by how much)")
    return text


def six_dof_line(result: Any, kp: float | None = None, kd: float | None = None) -> str:
    """The "6-DOF: position and orientation, coordinates …" line of a 6-DOF result, else ``""``.

    Parameters
    ----------
    result : BoundsResult
        :attr:`lyapforce.gains.workflow.ProblemBounds.result`.
    kp : float, optional
        k_P, N/m (adds the rotational stiffness k_P·L², N·m/rad).
    kd : float, optional
        k_D, N·s/m (adds the rotational damping k_D·L², N·m·s/rad).

    Returns
    -------
    str
    """
    coords = getattr(result, "coordinates", None)
    if coords is None:
        return ""
    from lyapforce.plant.bounds import six_dof_text

    return six_dof_text(coords, kp, kd)


def rho_window_text(interval: tuple[float, float] | None) -> str:
    """The ρ window of (41)–(43) as the command line prints it: ``(0.5, 12) 1/s`` or ``empty``.

    Parameters
    ----------
    interval : (float, float) or None
        The open window, 1/s (None: empty).

    Returns
    -------
    str
    """
    return fmt_interval(interval, 6, unit="1/s", plain=True)


def robustness_text(res: Any) -> str:
    """γ* of a check with what it means and where it is attained, e.g. ``2.1 (λ_M and Φ may …)``.

    Parameters
    ----------
    res : CheckResult
        The check (:func:`lyapforce.analysis.conditions.check`).

    Returns
    -------
    str
    """
    gamma = res.margins.robustness
    lo = num(robustness_rho(res), "1/s")
    if gamma >= 1.0:
        meaning = ("λ_M and Φ may both grow by this factor if ρ is chosen anew: the best over the window, "
                   f"attained as ρ → ρ_42 = {lo}, not a value at the ρ used")
    elif gamma > 0.0:
        meaning = ("< 1: the ρ window opens only if λ_M and Φ shrink to this fraction of their values; "
                   f"it opens at ρ_42 = {lo}")
    else:
        meaning = "no scaling of λ_M and Φ opens the ρ window"
    return f"{num(gamma)} ({meaning})"
