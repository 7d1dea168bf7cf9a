"""Ctrl-C that cannot be lost: a SIGINT is noted before it is raised.

Python raises ``KeyboardInterrupt`` wherever the interpreter happens to be when SIGINT
arrives. Inside a finaliser or a weak-reference callback (numba's compiler runs such
callbacks while it compiles, and llvmlite's object-cache hook is a ctypes callback) the
exception is dropped and the work goes on. While :func:`noted` is active, SIGINT also sets
a flag: long loops call :func:`check` at their steps, and the command line's error wrapper
ends with exit code 130 when the flag is set, even if the exception itself was swallowed.
Python would also print such a dropped interrupt as "Exception ignored in …" with a
traceback; :func:`noted` (and :func:`catch_sigterm`) install a ``sys.unraisablehook`` that
keeps quiet about a ``KeyboardInterrupt`` once the flag is set (the flag ends the command)
and hands every other unraisable exception to the hook that was there before.

SIGTERM (``kill PID``, a job scheduler's stop) is handled the same way once the command
line has called :func:`catch_sigterm`: it raises :class:`Terminated`, a
``KeyboardInterrupt``, so every clean-up written for Ctrl-C (ending a pool's workers)
runs for it too, and the command line ends with exit code 143 (128 + SIGTERM) and one
line. A second SIGTERM while ending is ignored, and so is a second SIGINT within
:data:`REPEAT_WINDOW_S` of the first.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Iterator
from typing import Any

__all__ = ["noted", "requested", "check", "Terminated", "catch_sigterm", "terminated"]

_SEEN = threading.Event()
_TERM = threading.Event()


class Terminated(KeyboardInterrupt):  # noqa: N818 - named after the signal's meaning
    """SIGTERM arrived (see :func:`catch_sigterm`): stop, as for Ctrl-C, and exit 143."""


def _term_handler(signum: int, frame: Any) -> None:
    _TERM.set()
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # once: a second one cannot cut the ending short
    raise Terminated


def _quiet_hook(previous: Any) -> Any:
    """A ``sys.unraisablehook`` that drops a noted interrupt and hands the rest to ``previous``."""

    def hook(unraisable: Any) -> None:
        try:
            quiet = isinstance(unraisable.exc_value, KeyboardInterrupt) and (_SEEN.is_set() or _TERM.is_set())
        except Exception:  # noqa: BLE001 - at interpreter shutdown the module's state may be gone
            quiet = False
        if quiet:
            return  # the flag is set: check() and the command line's wrapper end the command
        (previous if callable(previous) else sys.__unraisablehook__)(unraisable)

    hook._lyapforce_quiet = True  # type: ignore[attr-defined]
    return hook


def _install_quiet_hook() -> Any | None:
    """Put a quiet hook in front of the current one (each installation remembers its own
    predecessor, so a chain through other libraries' hooks cannot loop); return the hook it
    installed, or None when one of ours is already in place."""
    if getattr(sys.unraisablehook, "_lyapforce_quiet", False):
        return None
    sys.unraisablehook = hook = _quiet_hook(sys.unraisablehook)
    return hook


_TERM_CAUGHT = [False]  # catch_sigterm() ran: a quiet hook stays in place for the process


def catch_sigterm() -> None:
    """Turn SIGTERM into :class:`Terminated` in this process (main thread only; a caller that
    installed its own handler keeps it). Forked workers must put the default back
    (:func:`lyapforce.runtime.forkmap.worker_init` does). A ``Terminated`` dropped inside a
    callback is not printed (see the module's text)."""
    if (threading.current_thread() is threading.main_thread()
            and signal.getsignal(signal.SIGTERM) in (signal.SIG_DFL, None)):
        signal.signal(signal.SIGTERM, _term_handler)
        _TERM_CAUGHT[0] = True
        _install_quiet_hook()


def terminated() -> bool:
    """Whether a SIGTERM arrived since :func:`catch_sigterm`."""
    return _TERM.is_set()


#: A SIGINT this soon after the first (s) is only noted: the impatient double Ctrl-C. The first
#: one's ``KeyboardInterrupt`` is already ending the command; a second raised inside its clean-up
#: (a multiprocessing finaliser run by the garbage collector) printed "Exception ignored in …"
#: with a traceback. Later ones raise again (a user insisting: the flag is also checked).
REPEAT_WINDOW_S = 1.0
_FIRST: list[float] = []


def _handler(signum: int, frame: Any) -> None:
    import time

    now = time.monotonic()
    if _SEEN.is_set() and _FIRST and now - _FIRST[0] < REPEAT_WINDOW_S:
        return
    _SEEN.set()
    _FIRST[:] = [now]
    raise KeyboardInterrupt


@contextlib.contextmanager
def noted() -> Iterator[None]:
    """Note every SIGINT while the block runs (and still raise ``KeyboardInterrupt``).

    Only in the main thread, and only when SIGINT has Python's default handler (a caller
    that installed its own keeps it). While it runs, a noted interrupt that Python drops
    inside a callback is not printed (``sys.unraisablehook``; other exceptions still are).
    """
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        yield
        return
    _SEEN.clear()
    _FIRST.clear()
    old = signal.signal(signal.SIGINT, _handler)
    previous_hook = sys.unraisablehook
    ours = _install_quiet_hook()
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
        if ours is not None and sys.unraisablehook is ours and not _TERM_CAUGHT[0]:
            # only our own (a hook set inside the block stays), and not once catch_sigterm()
            # has run inside the block (the process keeps the quiet hook for Terminated)
            sys.unraisablehook = previous_hook
        _SEEN.clear()  # a later block (or a library call outside one) starts afresh


def requested() -> bool:
    """Whether a SIGINT arrived inside the :func:`noted` block that is running, or a SIGTERM."""
    return _SEEN.is_set() or _TERM.is_set()


def check() -> None:
    """Raise ``KeyboardInterrupt`` if a SIGINT was noted (:class:`Terminated` for a SIGTERM):
    call it at the steps of long loops."""
    if _TERM.is_set():
        raise Terminated
    if _SEEN.is_set():
        raise KeyboardInterrupt
