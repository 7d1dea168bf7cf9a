"""Helpers shared by the CLI commands: error mapping, JSON output, problem loading."""

from __future__ import annotations

import contextlib
import functools
import json
import os
import sys
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Annotated, Any, TypeVar

import numpy as np
import typer

from .._io import OutputError
from ..errors import LyapforceError, SolverInaccurateWarning, interrupted
from ..format import fmt
from ..spec import Problem, default_problem, load_problem, to_dict

__all__ = [
    "guarded", "emit_json", "fail", "load_problem_arg", "output_path", "USAGE_ERROR", "INTERRUPTED",
    "BROKEN_PIPE", "num", "ProblemArg", "KpOpt", "KdOpt", "KfOpt", "KiOpt", "LambdaMaxOpt", "PhiOpt",
    "LambdaMinOpt", "KMinOpt", "KMaxOpt", "JsonFlag", "QuietFlag", "gain_flags", "with_overrides",
    "bound_flags_given", "design_json", "stage",
]

#: Exit code for usage and input errors (bad flags, bad values, bad files).
USAGE_ERROR = 2

F = TypeVar("F", bound=Callable[..., Any])


def num(value: float | int | bool | None, unit: str = "", sig: int = 6) -> str:
    """A number as the command line prints it: :func:`lyapforce.format.fmt`, plain style.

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


def fail(message: str, code: int = USAGE_ERROR) -> None:
    """Print ``error: message`` on stderr and exit with ``code`` (no traceback)."""
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code)


#: Exit code of an interrupted command (128 + SIGINT, as shells report it).
INTERRUPTED = 130
#: Exit code when stdout is closed early (``lyapforce check --json | head -1``): 128 + SIGPIPE,
#: what a Unix tool killed by the signal reports; nothing is printed.
BROKEN_PIPE = 141

# Warnings a user cannot act on (library deprecations) are not recorded at all.
_IGNORED = (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning)


def _record_warnings() -> warnings.catch_warnings:
    """A ``catch_warnings`` that records each distinct warning once and never re-issues it."""
    return warnings.catch_warnings(record=True)


def _print_warnings(caught: list[warnings.WarningMessage]) -> None:
    # Called after the recording block has closed: echoing here cannot add to ``caught``
    # (re-issuing inside the block was an endless loop, issue 12 finding 1).
    seen: set[tuple[str, str]] = set()
    for w in caught:
        key = (w.category.__name__, str(w.message))
        if key in seen:
            continue
        seen.add(key)
        text = str(w.message).strip().splitlines()[0] if str(w.message).strip() else w.category.__name__
        if issubclass(w.category, SolverInaccurateWarning):
            typer.echo(f"warning: {text}", err=True)
        else:
            typer.echo(f"warning: {text} ({w.category.__name__}).", err=True)


def _silence_stdout() -> None:
    # After EPIPE, point stdout at /dev/null so that the interpreter's final flush is quiet.
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # not a real file (a test runner's buffer)
        pass


def guarded(fn: F) -> F:
    """Decorator for command bodies: errors, warnings and interrupts become one line each.

    - :class:`LyapforceError`: ``error: ...`` on stderr, exit 2.
    - ``OSError``: ``error: cannot access PATH: cause.``, exit 2.
    - Python warnings raised during the command are recorded (each distinct one once) and
      printed after it as one ``warning: ...`` line each; library deprecations are dropped.
    - Ctrl-C (``KeyboardInterrupt``): ``error: interrupted.``, exit 130. Commands that start
      worker processes shut them down before the interrupt reaches this point.
    - A closed stdout (``| head -1``): nothing printed, exit 141.
    """

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        caught: list[warnings.WarningMessage] = []
        try:
            try:
                with _record_warnings() as rec:
                    caught = rec  # type: ignore[assignment]
                    warnings.simplefilter("default")
                    for category in _IGNORED:
                        warnings.simplefilter("ignore", category)
                    out = fn(*args, **kwargs)
                    _flush_stdout()  # a closed pipe or a full disk shows here, not at exit
                    return out
            finally:
                _print_warnings(caught)
        except KeyboardInterrupt:
            typer.echo("error: interrupted.", err=True)
            raise typer.Exit(INTERRUPTED) from None
        except BrokenPipeError:
            _silence_stdout()
            raise typer.Exit(BROKEN_PIPE) from None
        except LyapforceError as exc:
            fail(str(exc))
        except (np.linalg.LinAlgError, FloatingPointError) as exc:
            # A safety net: extreme but admitted inputs can still break a factorisation.
            fail(f"the computation broke down numerically ({exc}); the inputs are probably far "
                 "outside physical magnitudes: check their units.", code=1)
        except OSError as exc:  # a file that cannot be read or written: say which, no traceback
            where = f" {str(exc.filename)!r}" if getattr(exc, "filename", None) else ""
            fail(f"cannot access{where}: {exc.strerror or exc}.")
        except Exception as exc:  # a Ctrl-C wrapped by a library (numba: SystemError from it)
            if not interrupted(exc):
                raise
            typer.echo("error: interrupted.", err=True)
            raise typer.Exit(INTERRUPTED) from None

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
    from .._progress import progress_bar

    with progress_bar(1, text, show=False if quiet else None) as bar:
        yield
        bar.advance()


def emit_json(obj: Any) -> None:
    """Write ``obj`` (a dataclass, dict or list) as indented JSON on stdout."""
    text = json.dumps(to_dict(obj), indent=2, allow_nan=False) + "\n"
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
    from ..errors import SpecError

    if path.suffix.lower() not in suffixes:
        raise SpecError(field, f"cannot write {str(path)!r}: use a file name ending in {' or '.join(suffixes)}.")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise SpecError(field, f"folder {str(parent)!r} does not exist; create it or choose another path.")
    if not os.access(parent, os.W_OK):
        raise SpecError(field, f"folder {str(parent)!r} is not writable; choose another path.")
    if path.is_dir():
        raise SpecError(field, f"{str(path)!r} is a folder; give a file name.")
    from .._io import check_writable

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


def gain_flags(kp: float | None, kd: float | None, kf: float | None, ki: float | None) -> dict[str, float]:
    """The gains given on the command line, ``{"kp": ...}`` for those present.

    Parameters
    ----------
    kp, kd, kf, ki : float or None
        The ``--kp``, ``--kd``, ``--kf``, ``--ki`` flags (None: not given).

    Returns
    -------
    dict of str to float
    """
    return {k: float(v) for k, v in (("kp", kp), ("kd", kd), ("kf", kf), ("ki", ki)) if v is not None}


def bound_flags_given(lambda_max: float | None, phi: float | None, lambda_min: float | None) -> bool:
    """Whether any bound override was given.

    Parameters
    ----------
    lambda_max, phi, lambda_min : float or None
        The ``--lambda-max``, ``--phi``, ``--lambda-min`` flags (None: not given).

    Returns
    -------
    bool
    """
    return any(v is not None for v in (lambda_max, phi, lambda_min))


def with_overrides(
    problem: Problem,
    *,
    lambda_max: float | None = None,
    phi: float | None = None,
    lambda_min: float | None = None,
    k_min: float | None = None,
    k_max: float | None = None,
) -> Problem:
    """The problem with the bound and stiffness flags put in place of its own values.

    Bound flags replace the problem's ``[bounds]`` table (the robot, if any, is then only
    simulated, not bounded); a bound not given is taken from the table, and without a table
    both ``--lambda-max`` and ``--phi`` are needed. ``--k-min``/``--k-max`` replace the
    environment's stiffness range and come together.

    Parameters
    ----------
    problem : Problem
        The problem as read.
    lambda_max, phi, lambda_min : float, optional
        Bound flags, kg.
    k_min, k_max : float, optional
        Stiffness range flags, N/m.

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

    from ..errors import SpecError
    from ..spec import PlantBounds

    if (k_min is None) != (k_max is None):
        raise SpecError(
            "--k-min/--k-max",
            "give both (the stiffness range, N/m); for a single stiffness give the same value twice.",
        )
    if k_min is not None:
        problem = replace(problem, environment=replace(problem.environment, stiffness_min=k_min, stiffness_max=k_max))
    if bound_flags_given(lambda_max, phi, lambda_min):
        table = problem.bounds
        lm = lambda_max if lambda_max is not None else (None if table is None else table.lambda_max)
        ph = phi if phi is not None else (None if table is None else table.phi)
        if lm is None or ph is None:
            raise SpecError(
                "--lambda-max/--phi", "give both (or a problem file with a [bounds] table to take the other from)."
            )
        lmin = lambda_min if lambda_min is not None else (None if table is None else table.lambda_min)
        problem = replace(problem, bounds=PlantBounds(lambda_max=lm, phi=ph, lambda_min=lmin, source="command line"))
    return problem


def design_json(run: Any) -> dict[str, Any]:
    """The provenance keys every command's JSON shares, built from a :class:`~lyapforce.workflow.Design`.

    Keys: ``problem`` (its name), ``bounds`` (λ_m, λ_M, Φ in kg, their ``source`` and ``kind``,
    the same ``kind`` as ``lyapforce bounds --json``), ``gains``, ``gain_source``, ``rho``,
    ``certified``, ``scope`` (what the verdict covers), ``sample_period_status``, ``sampled``.

    Parameters
    ----------
    run : Design
        The design.

    Returns
    -------
    dict
    """
    from ..status import theorem_scope

    return {
        "problem": run.problem.name,
        "bounds": {**to_dict(run.plant), "kind": str(run.bounds.kind)},
        "gains": to_dict(run.gains),
        "gain_source": str(run.source),
        "rho": run.rho,
        "certified": run.certified,
        "scope": to_dict(theorem_scope(run.bounds.kind)),
        "sample_period_status": str(run.sample_period),
        "sampled": None if run.sampled is None else to_dict(run.sampled),
    }
