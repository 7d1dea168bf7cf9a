"""The ``lyapforce`` command line: a thin typer layer over the library.

Each command lives in its own module of this package and registers itself through a
``register(app)`` function; this module only assembles them and maps errors to exit
codes (0 success, 2 usage or input error, 1 for an unexpected failure, 130 interrupted).
``lyapforce --force COMMAND`` lifts the work caps of :mod:`lyapforce.limits`.
"""

from __future__ import annotations

import importlib

import typer

__all__ = ["app", "main"]

#: Command modules, in the order their commands appear in ``--help``.
COMMAND_MODULES = (
    "derive", "check", "tune", "repair", "bounds", "simulate", "envelope", "campaign", "report", "validate",
)

app = typer.Typer(
    name="lyapforce",
    help="Certified gains for the Chiaverini-Siciliano force/position controller.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # Plain click help: typer's rich help prints a flag as `--json <bool>`; click's shows it as a flag.
    rich_markup_mode=None,
)

for _name in COMMAND_MODULES:
    importlib.import_module(f"{__name__}.{_name}").register(app)


@app.callback(invoke_without_command=True)
def _root(
    ctx: typer.Context,
    version: bool = typer.Option(False, "--version", help="Print the version and exit.", is_eager=True),
    force: bool = typer.Option(
        False, "--force", help="Run work above the size caps (steps, runs, memory) instead of refusing it."
    ),
) -> None:
    """Certified gains for the Chiaverini-Siciliano force/position controller."""
    from ..limits import allow_large_work

    ctx.with_resource(allow_large_work(force))
    if version:
        from .. import __version__

        typer.echo(__version__)
        raise typer.Exit(0)


def main() -> None:
    """Entry point of the ``lyapforce`` console script.

    A Ctrl-C before a command's body runs (while its modules import) exits 130 with one
    line, as inside a command (:func:`lyapforce.cli._common.guarded`). After an interrupt
    the process ends at once (``os._exit``) once its output is flushed: the command has
    already shut down what it started, and waiting for library threads to wind down at
    interpreter exit could take seconds.
    """
    import os
    import sys

    try:
        app()
        return
    except KeyboardInterrupt:
        sys.stderr.write("error: interrupted.\n")
    except SystemExit as exc:
        if exc.code != 130:
            raise
    _end_helpers()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(130)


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
