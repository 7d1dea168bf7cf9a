"""Ctrl-C that cannot be lost: a SIGINT is noted before it is raised.

Python raises ``KeyboardInterrupt`` wherever the interpreter happens to be when SIGINT
arrives. Inside a finaliser or a weak-reference callback (numba's compiler runs such
callbacks while it compiles) the exception is printed as "Exception ignored in …" and
dropped, and the work goes on. While :func:`noted` is active, SIGINT also sets a flag:
long loops call :func:`check` at their steps, and the command line's error wrapper ends
with exit code 130 when the flag is set, even if the exception itself was swallowed.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from typing import Any

__all__ = ["noted", "requested", "check"]

_SEEN = threading.Event()


def _handler(signum: int, frame: Any) -> None:
    _SEEN.set()
    raise KeyboardInterrupt


@contextlib.contextmanager
def noted() -> Iterator[None]:
    """Note every SIGINT while the block runs (and still raise ``KeyboardInterrupt``).

    Only in the main thread, and only when SIGINT has Python's default handler (a caller
    that installed its own keeps it).
    """
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        yield
        return
    _SEEN.clear()
    old = signal.signal(signal.SIGINT, _handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
        _SEEN.clear()  # a later block (or a library call outside one) starts afresh


def requested() -> bool:
    """Whether a SIGINT arrived inside the :func:`noted` block that is running."""
    return _SEEN.is_set()


def check() -> None:
    """Raise ``KeyboardInterrupt`` if a SIGINT was noted: call it at the steps of long loops."""
    if _SEEN.is_set():
        raise KeyboardInterrupt
