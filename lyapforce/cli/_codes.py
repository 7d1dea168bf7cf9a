"""The command line's exit codes and its ending state: what the console script needs before,
and without, importing any command (:func:`lyapforce.cli.main`, ``lyapforce --help``).

:mod:`lyapforce.cli._common` re-exports the codes; the commands use them from there.
"""

from __future__ import annotations

__all__ = [
    "USAGE_ERROR", "EXIT_MET", "EXIT_NOT_MET", "EXIT_INCOMPLETE", "EXIT_TERMINATED", "INTERRUPTED",
    "TERMINATED", "BROKEN_PIPE", "EXIT_CODES_TEXT", "SIGNAL_CODES_TEXT",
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
