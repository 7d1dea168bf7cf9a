"""The ``lyapforce`` command line: a thin typer layer over the library.

Each command lives in its own module of this package and registers itself through a
``register(app)`` function; this module only assembles them and maps errors to exit
codes (0 success, 2 usage or input error, 1 for an unexpected failure, 130 interrupted,
143 stopped by SIGTERM).

A command's module is imported the first time the command is looked up (:class:`_Commands`),
so that ``lyapforce --help`` imports none of them and ``lyapforce check`` only ``check``'s:
the command list of ``--help`` is printed from :data:`COMMANDS`, the one home of each
command's one-line summary (the command's own ``--help`` shows its whole docstring).
``lyapforce --force COMMAND`` lifts the work caps of :mod:`lyapforce.runtime.limits`. A usage error
found by the parser (an unknown option, a value that is not a number) is one line
``error: ...`` on stderr with exit code 2, as every other input error is.
"""

from __future__ import annotations

import contextlib
import importlib
from collections.abc import Iterator, MutableMapping
from typing import Any

import typer
from typer.core import TyperGroup

from lyapforce.cli._codes import EXIT_CODES_TEXT as _EXIT_CODES_TEXT
from lyapforce.cli._codes import SIGNAL_CODES_TEXT as _SIGNAL_CODES_TEXT

__all__ = ["app", "main"]

#: Each command's one-line summary (what ``lyapforce --help`` lists), in the order they appear
#: there; the command of that name is in the module of that name in this package.
COMMANDS = {
    "derive": "Rebuild the paper's proof symbolically; print the errata table.",
    "check": "Check gains against the derived conditions (41)-(43).",
    "tune": "Design certified gains (force-loop rate, then dissipation margin).",
    "repair": "The nearest certified gains to given ones.",
    "bounds": "λ_m, λ_M and Φ of an arm over a workspace box (28), (37).",
    "simulate": "Simulate the arm in contact under the designed or given gains.",
    "envelope": "Stiffness and approach-speed limits of the gains and loop.",
    "campaign": "Run many simulations over stiffness, tilt, payload and start.",
    "report": "Run the main job and write its report (HTML, PDF, report.json).",
    "export": "Export the certified controller (C, Python) or its parameters.",
    "validate": "Check a problem file without running anything.",
}

#: Command modules, in the order their commands appear in ``--help``.
COMMAND_MODULES = tuple(COMMANDS)


#: click's ``UsageError`` as defined by the click that typer runs on (recent typers vendor their
#: own copy, so ``import click`` may name another class): the base of the public
#: ``typer.BadParameter``.
_UsageError = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "UsageError")


class _PlainUsageError(_UsageError):
    """A parser's usage error shown as one line, ``error: ...`` (exit code 2, click's own).

    When the command takes ``--json`` and it was given, the error is also the one JSON document
    on stdout (:func:`lyapforce.cli._codes.error_document`, kind ``usage``), as every other error
    of such a command is; ``field`` names the option or argument when click says which.
    """

    field: str | None = None
    json: bool = False

    def show(self, file: Any = None) -> None:
        text = " ".join(self.format_message().split()).rstrip(".")
        text = text[:1].lower() + text[1:]
        hint = f" (see '{self.ctx.command_path} --help')" if self.ctx is not None else ""
        typer.echo(f"error: {text}{hint}.", file=file, err=True)
        if self.json:
            from lyapforce.cli._codes import error_document, write_error_document
            from lyapforce.status import ErrorKind

            write_error_document(error_document(f"{text}{hint}.", self.exit_code, kind=ErrorKind.USAGE,
                                                field=self.field))


#: Key of the click context's ``meta`` under which the command being run is kept (a parser
#: error raised without a context, e.g. a value given to a flag, still knows its command).
_COMMAND_KEY = "lyapforce.cli.command"


def _json_wanted(ctx: Any, group_ctx: Any = None) -> bool:
    """Whether the command of the error's context ``ctx`` (without one: the command the group
    ``group_ctx`` resolved) takes ``--json`` and the command line gave it."""
    from lyapforce.cli._codes import JSON_ARGS_KEY, json_asked

    where = ctx if ctx is not None else group_ctx
    if where is None:
        return False
    command = ctx.command if ctx is not None else group_ctx.meta.get(_COMMAND_KEY)
    takes = command is not None and any("--json" in getattr(p, "opts", ()) for p in command.params)
    return takes and json_asked(where.meta.get(JSON_ARGS_KEY, ()))


def _param_name(exc: Any) -> str | None:
    """The option (its longest spelling) or argument a click usage error is about, if it says."""
    if getattr(exc, "option_name", None):  # NoSuchOption, BadOptionUsage
        return str(exc.option_name)
    param = getattr(exc, "param", None)
    if param is None:
        return None
    opts = [o for o in getattr(param, "opts", ()) if o.startswith("-")]
    return max(opts, key=len) if opts else getattr(param, "name", None)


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
def _plain_usage_errors(group_ctx: Any = None) -> Iterator[None]:
    try:
        yield
    except _UsageError as exc:
        # A bare `lyapforce` raises NoArgsIsHelpError to print the help page: left as it is.
        if isinstance(exc, _PlainUsageError) or type(exc).__name__ == "NoArgsIsHelpError":
            raise
        plain = _PlainUsageError(_usage_message(exc), exc.ctx)
        plain.field = _param_name(exc)
        plain.json = _json_wanted(exc.ctx, group_ctx)
        raise plain from None


class _Commands(MutableMapping):
    """The group's ``name -> click command`` table; a command is built, and its module imported,
    the first time it is looked up (click's ``get_command``, or any access to its entry)."""

    def __init__(self, loaded: dict[str, Any]) -> None:
        self._loaded = dict(loaded)

    def __getitem__(self, name: str) -> Any:
        if name not in self._loaded:
            if name not in COMMANDS:
                raise KeyError(name)
            self._loaded[name] = _build_command(name)
        return self._loaded[name]

    def __setitem__(self, name: str, cmd: Any) -> None:
        self._loaded[name] = cmd

    def __delitem__(self, name: str) -> None:
        del self._loaded[name]

    def __iter__(self) -> Iterator[str]:
        yield from COMMANDS
        yield from (name for name in self._loaded if name not in COMMANDS)

    def __len__(self) -> int:
        return len(COMMANDS) + sum(name not in COMMANDS for name in self._loaded)

    def __contains__(self, name: object) -> bool:
        return name in COMMANDS or name in self._loaded


def _build_command(name: str) -> Any:
    """The click command ``name``, from its module's ``register`` (the exit codes at its foot;
    only the signals' codes when its own help states the codes it returns)."""
    import typer.main

    sub = typer.Typer(add_completion=False, pretty_exceptions_enable=False, rich_markup_mode=None)
    importlib.import_module(f"{__name__}.{name}").register(sub)
    (info,) = sub.registered_commands
    own = "Exit code" in (info.help or getattr(info.callback, "__doc__", None) or "")
    foot = _SIGNAL_CODES_TEXT if own else _EXIT_CODES_TEXT  # a command stating its codes: not twice
    info.epilog = foot if not info.epilog else f"{info.epilog}\n\n{foot}"
    info.short_help = COMMANDS[name]
    return typer.main.get_command_from_info(info, pretty_exceptions_short=app.pretty_exceptions_short,
                                            rich_markup_mode=None)


class _Group(TyperGroup):
    """The command group: usage errors of the group and of every command, as one line.

    Click raises them while parsing the group's arguments (:meth:`make_context`) and, for a
    command, inside :meth:`invoke`; both are wrapped. Its commands are built when looked up
    (:class:`_Commands`), and its help lists them from :data:`COMMANDS` without building them.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.commands = _Commands(self.commands)  # type: ignore[assignment]

    def format_commands(self, ctx: Any, formatter: Any) -> None:
        with formatter.section("Commands"):
            formatter.write_dl(list(COMMANDS.items()))

    def make_context(self, info_name: str | None, args: list[str], parent: Any = None,
                     **extra: Any) -> Any:
        from lyapforce.cli._codes import JSON_ARGS_KEY

        given = list(args)
        with _plain_usage_errors():
            ctx = super().make_context(info_name, args, parent, **extra)
        ctx.meta[JSON_ARGS_KEY] = given  # shared with the command's context: was --json asked?
        return ctx

    def invoke(self, ctx: Any) -> Any:
        with _plain_usage_errors(ctx):
            return super().invoke(ctx)

    def resolve_command(self, ctx: Any, args: list[str]) -> Any:
        name, cmd, rest = super().resolve_command(ctx, args)
        ctx.meta[_COMMAND_KEY] = cmd  # for a usage error raised without a context (_json_wanted)
        return name, cmd, rest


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

# One statement of the exit codes, at the foot of every command's --help (and docs/cli.rst).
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

    from lyapforce.cli import _codes
    from lyapforce.runtime import interrupt as _interrupt

    _codes.IGNORE_SIGINT_WHEN_ENDING = True
    _interrupt.catch_sigterm()  # SIGTERM: the clean-up of a Ctrl-C, then exit 143
    try:
        try:
            app()
            return
        except KeyboardInterrupt:  # outside a command's body
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        except SystemExit as exc:
            if exc.code not in (_codes.INTERRUPTED, _codes.TERMINATED):
                raise
    except KeyboardInterrupt:  # a second Ctrl-C in the first one's handling: that was enough
        pass
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    term = _interrupt.terminated()
    if not _codes.interrupt_reported:  # typer turns an interrupt outside the body into exit 130
        sys.stderr.write("error: terminated.\n" if term else "error: interrupted.\n")
    _end_helpers()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(_codes.TERMINATED if term else _codes.INTERRUPTED)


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
