"""The ``lyapforce`` command line: a thin typer layer over the library.

Each command lives in its own module of this package and registers itself through a
``register(app)`` function; this module only assembles them and maps errors to exit
codes (0 success, 2 usage or input error, 1 for an unexpected failure).
"""

from __future__ import annotations

import importlib

import typer

__all__ = ["app", "main"]

#: Command modules, in the order their commands appear in ``--help``.
COMMAND_MODULES = (
    "derive", "check", "tune", "repair", "bounds", "simulate", "envelope", "campaign", "report"
)

app = typer.Typer(
    name="lyapforce",
    help="Certified gains for the Chiaverini-Siciliano force/position controller.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

for _name in COMMAND_MODULES:
    importlib.import_module(f"{__name__}.{_name}").register(app)


@app.callback(invoke_without_command=True)
def _root(
    version: bool = typer.Option(False, "--version", help="Print the version and exit.", is_eager=True),
) -> None:
    """Certified gains for the Chiaverini-Siciliano force/position controller."""
    if version:
        from .. import __version__

        typer.echo(__version__)
        raise typer.Exit(0)


def main() -> None:
    """Entry point of the ``lyapforce`` console script."""
    app()
