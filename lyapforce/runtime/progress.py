"""A rich progress bar that names its stage; off when stderr is not a TTY or when asked to be quiet.

Every bar carries a stage text from the moment it opens (``"main job: bounds"``,
``"bounds: branch right_down"``, ``"campaign"``), and long work updates it as it moves on
(:meth:`Progress.stage`), so that a person sees what is running, not only how far it is.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Protocol

__all__ = ["Progress", "progress_bar", "SILENT"]


class Progress(Protocol):
    """What long-running functions call to report progress."""

    def advance(self, steps: int = 1) -> None:  # pragma: no cover - protocol
        """Mark ``steps`` more units of work as done."""

    def stage(self, text: str) -> None:  # pragma: no cover - protocol
        """Name the stage now running (shown left of the bar)."""


class _Null:
    def advance(self, steps: int = 1) -> None:
        return None

    def stage(self, text: str) -> None:
        return None


#: A progress that shows nothing (for work running where no bar is, e.g. a forked worker).
SILENT: Progress = _Null()


class _Rich:
    def __init__(self, bar, task) -> None:  # noqa: ANN001 - rich objects
        self._bar = bar
        self._task = task

    def advance(self, steps: int = 1) -> None:
        self._bar.advance(self._task, steps)

    def stage(self, text: str) -> None:
        self._bar.update(self._task, description=text)


@contextmanager
def progress_bar(total: int, description: str, *, show: bool | None = None) -> Iterator[Progress]:
    """Context manager yielding a :class:`Progress`.

    Parameters
    ----------
    total : int
        Units of work.
    description : str
        The stage text shown left of the bar until :meth:`Progress.stage` changes it; it
        must name the work (an empty text is refused).
    show : bool, optional
        ``None`` (default) shows the bar only when stderr is a terminal; ``False`` never
        (``--quiet``); ``True`` always.

    Raises
    ------
    ValueError
        If ``description`` is blank.
    """
    if not description.strip():
        raise ValueError("a progress bar needs a stage name")
    enabled = sys.stderr.isatty() if show is None else bool(show)
    if not enabled:
        yield _Null()
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, SpinnerColumn, TimeElapsedColumn
    from rich.progress import Progress as RichProgress

    with RichProgress(
        SpinnerColumn(),
        "[progress.description]{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=Console(stderr=True),
        transient=True,
        refresh_per_second=4,
    ) as bar:
        task = bar.add_task(description, total=total)
        yield _Rich(bar, task)
