"""The ``lyapforce`` command line: a thin typer layer over the library.

Each command lives in its own module of this package and registers itself through a
``register(app)`` function; this module only assembles them and maps errors to exit
codes (0 success, 2 usage or input error, 1 for an unexpected failure, 130 interrupted,
143 stopped by SIGTERM).
``lyapforce --force COMMAND`` lifts the work caps of :mod:`lyapforce.runtime.limits`. A usage error
found by the parser (an unknown option, a value that is not a number) is one line
``error: ...`` on stderr with exit code 2, as every other input error is.
"""

from __future__ import annotations

import contextlib
import importlib
from collections.abc import Iterator
from typing import Any

import typer
from typer.core import TyperGroup

__all__ = ["app", "main"]

#: Command modules, in the order their commands appear in ``--help``.
COMMAND_MODULES = (
    "derive", "check", "tune", "repair", "bounds", "simulate", "envelope", "campaign", "report", "export",
    "validate",
)


#: click's ``UsageError`` as defined by the click that typer runs on (recent typers vendor their
#: own copy, so ``import click`` may name another class): the base of the public
#: ``typer.BadParameter``.
_UsageError = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "UsageError")


class _PlainUsageError(_UsageError):
    """A parser's usage error shown as one line, ``error: ...`` (exit code 2, click's own)."""

    def show(self, file: Any = None) -> None:
        text = " ".join(self.format_message().split()).rstrip(".")
        text = text[:1].lower() + text[1:]
        hint = f" (see '{self.ctx.command_path} --help')" if self.ctx is not None else ""
        typer.echo(f"error: {text}{hint}.", file=file, err=True)


#: (command, option) -> what to do instead, for an option a user may expect a command to take.
_OPTION_HINTS = {
    **{("tune", flag): "tune designs the gains and takes none; check given gains with `lyapforce check "
       "--kp … --kd … --kf … --ki …`, or narrow the search with the problem's [limits] table"
       for flag in ("--kp", "--kd", "--kf", "--ki")},
}


def _usage_message(exc: Any) -> str:
    """Click's message, or for an option a command does not take but a user may expect, what to do."""
    if type(exc).__name__ == "NoSuchOption" and exc.ctx is not None:
        hint = _OPTION_HINTS.get((exc.ctx.command.name, getattr(exc, "option_name", "")))
        if hint is not None:
            return f"no such option: {exc.option_name}: {hint}"
    return str(exc.format_message())


@contextlib.contextmanager
def _plain_usage_errors() -> Iterator[None]:
    try:
        yield
    except _UsageError as exc:
        # A bare `lyapforce` raises NoArgsIsHelpError to print the help page: left as it is.
        if isinstance(exc, _PlainUsageError) or type(exc).__name__ == "NoArgsIsHelpError":
            raise
        raise _PlainUsageError(_usage_message(exc), exc.ctx) from None


class _Group(TyperGroup):
    """The command group: usage errors of the group and of every command, as one line.

    Click raises them while parsing the group's arguments (:meth:`make_context`) and, for a
    command, inside :meth:`invoke`; both are wrapped.
    """

    def make_context(self, info_name: str | None, args: list[str], parent: Any = None,
                     **extra: Any) -> Any:
        with _plain_usage_errors():
            return super().make_context(info_name, args, parent, **extra)

    def invoke(self, ctx: Any) -> Any:
        with _plain_usage_errors():
            return super().invoke(ctx)


app = typer.Typer(
    name="lyapforce",
    cls=_Group,
    help="Certified gains for the Chiaverini-Siciliano force/position controller.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # Plain click help: typer's rich help prints a flag as `--json <bool>`; click's shows it as a flag.
    rich_markup_mode=None,
)

for _name in COMMAND_MODULES:
    importlib.import_module(f"{__name__}.{_name}").register(app)

# One statement of the exit codes, at the foot of every command's --help (and docs/cli.rst).
from lyapforce.cli._common import EXIT_CODES_TEXT as _EXIT_CODES_TEXT  # noqa: E402

for _cmd in app.registered_commands:
    _cmd.epilog = _EXIT_CODES_TEXT if not _cmd.epilog else f"{_cmd.epilog}\n\n{_EXIT_CODES_TEXT}"
app.info.epilog = _EXIT_CODES_TEXT


@app.callback(invoke_without_command=True)
def _root(
    ctx: typer.Context,
    version: bool = typer.Option(False, "--version", help="Print the version and exit.", is_eager=True),
    force: bool = typer.Option(
        False, "--force", help="Run work above the size caps (steps, runs, memory) instead of refusing it."
    ),
) -> None:
    """Certified gains for the Chiaverini-Siciliano force/position controller."""
    from lyapforce.runtime.limits import allow_large_work

    ctx.with_resource(allow_large_work(force))
    if version:
        from lyapforce import __version__

        typer.echo(__version__)
        raise typer.Exit(0)


def main() -> None:
    """Entry point of the ``lyapforce`` console script.

    A Ctrl-C before a command's body runs (while its modules import) exits 130 with one
    line, as inside a command (:func:`lyapforce.cli._common.guarded`). Once a command ends
    on an interrupt, further Ctrl-Cs are ignored (a double press cannot cut the ending
    short or print a traceback): the helpers this process started are ended, the output
    flushed, and the process ends at once (``os._exit``): the command has already shut
    down what it started, and waiting for library threads to wind down at interpreter exit
    could take seconds.
    """
    import os
    import signal
    import sys

    from lyapforce.cli import _common
    from lyapforce.runtime import interrupt as _interrupt

    _common.IGNORE_SIGINT_WHEN_ENDING = True
    _interrupt.catch_sigterm()  # SIGTERM: the clean-up of a Ctrl-C, then exit 143
    try:
        try:
            app()
            return
        except KeyboardInterrupt:  # outside a command's body
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        except SystemExit as exc:
            if exc.code not in (_common.INTERRUPTED, _common.TERMINATED):
                raise
    except KeyboardInterrupt:  # a second Ctrl-C in the first one's handling: that was enough
        pass
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    term = _interrupt.terminated()
    if not _common.interrupt_reported:  # typer turns an interrupt outside the body into exit 130
        sys.stderr.write("error: terminated.\n" if term else "error: interrupted.\n")
    _end_helpers()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(_common.TERMINATED if term else _common.INTERRUPTED)


def _end_helpers(timeout: float = 0.5) -> None:
    """End (and reap) the helper processes this process started, e.g. multiprocessing's fork
    server and resource tracker after a campaign, so that an interrupt leaves none behind."""
    try:
        import psutil
    except ImportError:  # pragma: no cover - psutil comes with dask
        return
    try:
        kids = psutil.Process().children()
        for p in kids:
            p.terminate()
        _, alive = psutil.wait_procs(kids, timeout=timeout)
        for p in alive:
            p.kill()
        psutil.wait_procs(alive, timeout=timeout)
    except psutil.Error:
        pass
