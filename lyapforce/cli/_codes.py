"""The command line's exit codes and its ending state: what the console script needs before,
and without, importing any command (:func:`lyapforce.cli.main`, ``lyapforce --help``).

:mod:`lyapforce.cli._common` re-exports the codes; the commands use them from there. With
``--json``, an error is also one JSON document on stdout (:func:`error_document`), written here
for a usage error the parser finds before any command runs.
"""

from __future__ import annotations

import sys

__all__ = [
    "USAGE_ERROR", "EXIT_MET", "EXIT_NOT_MET", "EXIT_INCOMPLETE", "EXIT_TERMINATED", "INTERRUPTED",
    "TERMINATED", "BROKEN_PIPE", "EXIT_CODES_TEXT", "SIGNAL_CODES_TEXT", "JSON_ARGS_KEY", "json_asked",
    "error_document", "write_error_document",
]

#: Exit code for usage and input errors (bad flags, bad values, bad files).
USAGE_ERROR = 2
#: Exit codes, the same for every command: 0 met/certified, 1 not met or not certified
#: (including requirements that no gains satisfy), 2 bad input, 3 incomplete (a budget ran
#: out), 130 interrupted (Ctrl-C), 143 terminated (SIGTERM).
EXIT_MET = 0
EXIT_NOT_MET = 1
EXIT_INCOMPLETE = 3
EXIT_TERMINATED = 143
#: Exit code of an interrupted command (128 + SIGINT, as shells report it).
INTERRUPTED = 130
#: Exit code of a command stopped by SIGTERM (128 + SIGTERM, as shells report it).
TERMINATED = 143
#: Exit code when stdout is closed early (``lyapforce check --json | head -1``): 128 + SIGPIPE,
#: what a Unix tool killed by the signal reports; nothing is printed.
BROKEN_PIPE = 141
#: The exit codes in words, for every command's ``--help`` epilog and docs/cli.rst.
EXIT_CODES_TEXT = ("Exit codes: 0 met / certified; 1 not met or not certified (also when no gains "
                   "within the limits meet the requirements); 2 bad input; 3 incomplete (a budget "
                   "ran out); 130 interrupted; 143 terminated.")
#: The foot of a command whose own help states the codes it returns: the signals' codes only.
SIGNAL_CODES_TEXT = "Also: 130 interrupted; 143 terminated."

#: Set by the console script (:func:`lyapforce.cli.main`): once a command ends on an interrupt,
#: the process exits next, so a second Ctrl-C is ignored rather than cutting the ending short.
#: Off in-process (tests, notebooks), where the handler is left as it was.
IGNORE_SIGINT_WHEN_ENDING = False
#: Whether the line ``error: interrupted.`` has been printed (so that it is printed once).
interrupt_reported = False


#: Key of the click context's ``meta`` under which the console's arguments are kept
#: (:class:`lyapforce.cli._Group`), so that a usage error can tell whether ``--json`` was asked.
JSON_ARGS_KEY = "lyapforce.cli.args"


def json_asked(args: list[str] | tuple[str, ...]) -> bool:
    """Whether ``--json`` is among command-line arguments (those after ``--`` are operands)."""
    for a in args:
        if a == "--":
            return False
        if a == "--json":
            return True
    return False


def error_document(message: str, exit_code: int, *, kind: str, field: str | None = None,
                   file: str | None = None, warnings: list[str] | tuple[str, ...] = ()) -> dict:
    """The one JSON document ``--json`` prints on stdout when a command ends without its answer.

    Parameters
    ----------
    message : str
        What stderr prints after ``error:``.
    exit_code : int
        The command's exit code (2 bad input, 1 infeasible or a numerical breakdown, 3 a budget).
    kind : str
        A :class:`lyapforce.status.ErrorKind` value.
    field : str, optional
        The problem field or flag at fault (``"gains.kp"``, ``"--kp"``), when known.
    file : str, optional
        The file the offending value came from, or that could not be read or written.
    warnings : list of str
        The warnings the command raised before the error, as stderr prints them.

    Returns
    -------
    dict
        ``{"error": {"kind", "message", "field", "file"}, "exit_code", "warnings"}``.
    """
    return {"error": {"kind": str(kind), "message": message, "field": field, "file": file},
            "exit_code": int(exit_code), "warnings": list(warnings)}


def write_error_document(doc: dict) -> None:
    """Write :func:`error_document` on stdout; a closed or full stdout is left unsaid (the
    command is already ending on the error, stated on stderr)."""
    import json

    try:
        sys.stdout.write(json.dumps(doc, indent=2, allow_nan=False) + "\n")
        sys.stdout.flush()
    except (OSError, ValueError):
        pass
