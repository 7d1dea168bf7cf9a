"""Helpers shared by the CLI commands: error mapping, JSON output, problem loading."""

from __future__ import annotations

import functools
import json
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import typer

from ..errors import LyapforceError, SolverInaccurateWarning
from ..spec import Problem, default_problem, load_problem, to_dict

__all__ = ["guarded", "emit_json", "fail", "load_problem_arg", "output_path", "USAGE_ERROR"]

#: Exit code for usage and input errors (bad flags, bad values, bad files).
USAGE_ERROR = 2

F = TypeVar("F", bound=Callable[..., Any])


def fail(message: str, code: int = USAGE_ERROR) -> None:
    """Print ``error: message`` on stderr and exit with ``code`` (no traceback)."""
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code)


def guarded(fn: F) -> F:
    """Decorator for command bodies: a :class:`LyapforceError` becomes a message and exit code 2."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            # lyapforce's own warnings (an inaccurate solve) become one "warning: ..." line on
            # stderr instead of Python's file:line dump.
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", SolverInaccurateWarning)
                try:
                    return fn(*args, **kwargs)
                finally:
                    for w in caught:
                        if issubclass(w.category, SolverInaccurateWarning):
                            typer.echo(f"warning: {w.message}", err=True)
                        else:
                            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        except LyapforceError as exc:
            fail(str(exc))
        except OSError as exc:  # a file that cannot be read or written: say which, no traceback
            where = f" {exc.filename!r}" if getattr(exc, "filename", None) else ""
            fail(f"cannot access{where}: {exc.strerror or exc}.")

    return wrapper  # type: ignore[return-value]


def emit_json(obj: Any) -> None:
    """Write ``obj`` (a dataclass, dict or list) as indented JSON on stdout."""
    sys.stdout.write(json.dumps(to_dict(obj), indent=2, allow_nan=False))
    sys.stdout.write("\n")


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
    import os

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
    return path
