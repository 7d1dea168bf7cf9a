"""A rich progress bar that is off when stderr is not a TTY or when asked to be quiet."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Protocol

__all__ = ["Progress", "progress_bar"]


class Progress(Protocol):
    """What long-running functions call to report progress."""

    def advance(self, steps: int = 1) -> None:  # pragma: no cover - protocol
        """Mark ``steps`` more units of work as done."""


class _Null:
    def advance(self, steps: int = 1) -> None:
        return None


class _Rich:
    def __init__(self, bar, task) -> None:  # noqa: ANN001 - rich objects
        self._bar = bar
        self._task = task

    def advance(self, steps: int = 1) -> None:
        self._bar.advance(self._task, steps)


@contextmanager
def progress_bar(total: int, description: str, *, show: bool | None = None) -> Iterator[Progress]:
    """Context manager yielding a :class:`Progress`.

    Parameters
    ----------
    total : int
        Units of work.
    description : str
        Label shown left of the bar.
    show : bool, optional
        ``None`` (default) shows the bar only when stderr is a terminal; ``False`` never
        (``--quiet``); ``True`` always.
    """
    enabled = sys.stderr.isatty() if show is None else bool(show)
    if not enabled:
        yield _Null()
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, TimeElapsedColumn
    from rich.progress import Progress as RichProgress

    with RichProgress(
        "[progress.description]{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=Console(stderr=True),
        transient=True,
    ) as bar:
        task = bar.add_task(description, total=total)
        yield _Rich(bar, task)
