"""Atomic output: a file is either its old self or completely new, never half-written.

Every file lyapforce writes goes through :func:`atomic_write` (or :func:`atomic_write_many`
for files that belong together, such as the HTML and PDF of one report): the bytes go to a
temporary file in the target's own folder (so that the final rename stays on one file
system), are flushed to disk, and only then replace the target with :func:`os.replace`.
A full disk, a file-size limit or an interrupt leaves the previous file untouched and no
temporary file behind; the error names the path.

Two writers of the same files (two ``tune --report DIR`` at once) never leave them mixed:
the renames of one unit run while its folders are locked (``flock`` on the folders
themselves, so no lock file is left behind), so the files end as one writer's whole set —
the one that renamed last. A writer waits up to :data:`LOCK_WAIT` seconds for the lock
(the other's renames take milliseconds), then refuses with a message.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path

__all__ = ["OutputError", "atomic_write", "atomic_write_many", "check_writable", "io_error", "missing_folder",
           "not_a_file"]

from lyapforce.errors import LyapforceError

#: Seconds a writer waits for the lock of a folder another writer is renaming into.
LOCK_WAIT = 30.0


class OutputError(LyapforceError, OSError):
    """An output file could not be written; the message names the path and the cause."""


def io_error(path: str | Path, exc: OSError, doing: str = "write") -> OutputError:
    """An :class:`OutputError` naming ``path`` for an ``OSError`` ``exc``.

    Parameters
    ----------
    path : str or Path
        The file concerned (the target, not the temporary file).
    exc : OSError
        The error raised.
    doing : str
        The verb for the message (``"write"``, ``"read"``).
    """
    cause = exc.strerror or str(exc) or type(exc).__name__
    return OutputError(f"cannot {doing} {str(path)!r}: {cause}. Free space or choose another path.")


def not_a_file(path: str | Path) -> str | None:
    """Why ``path`` cannot be read as a regular file, in words (None: it can be tried).

    Parameters
    ----------
    path : str or Path
        An input file (a problem file, a URDF).

    Returns
    -------
    str or None
        ``"not found"``, ``"is a folder"``, ``"is not a regular file (a device, pipe or
        socket)"`` or None for a regular file.
    """
    p = Path(path)
    try:
        if p.is_dir():
            return "is a folder"
        if not p.exists():
            return "not found"
        if not p.is_file():
            return "is not a regular file (a device, pipe or socket)"
    except OSError as exc:  # e.g. a path through a file ("/etc/passwd/x")
        return f"cannot be read ({exc.strerror or exc})"
    return None


def missing_folder(folder: str | Path) -> str:
    """The message for an output's folder that is not one: missing, or a file or device.

    Parameters
    ----------
    folder : str or Path
        The folder an output was to be written in.

    Returns
    -------
    str
        One sentence naming the cause and what to do.
    """
    f = Path(folder)
    above = f
    while not (above.exists() or above.is_symlink()) and above.parent != above:
        above = above.parent  # the nearest thing that exists on the way: a file there is the cause
    if (above.exists() or above.is_symlink()) and not above.is_dir():
        return f"{str(above)!r} is not a folder; choose another path."
    return f"folder {str(f)!r} does not exist; create it or choose another path."


def check_writable(path: str | Path, *, folder: bool = False) -> Path:
    """Check, before any work, that ``path`` can be written (or created, for ``folder``).

    Parameters
    ----------
    path : str or Path
        The output file, or with ``folder=True`` a folder that will be created if missing.
    folder : bool
        Whether ``path`` names a folder (``tune --report DIR``).

    Returns
    -------
    Path

    Raises
    ------
    OutputError
        When the path or the nearest existing folder above it is not writable.
    """
    p = Path(path)
    if folder:
        if p.exists() and not p.is_dir():
            raise OutputError(f"{str(p)!r} exists and is not a folder; choose another path.")
        probe = p
        while not probe.exists():
            if probe.parent == probe:
                break
            probe = probe.parent
        if probe != p and not probe.is_dir():  # --out /dev/null/x: no folder can go there
            raise OutputError(f"{str(probe)!r} is not a folder; choose another path.")
    else:
        if p.is_dir():
            raise OutputError(f"{str(p)!r} is a folder; give a file name.")
        _refuse_special(p)
        probe = p.parent if str(p.parent) else Path(".")
        if not probe.is_dir():
            raise OutputError(missing_folder(probe))
    if not os.access(probe, os.W_OK | os.X_OK) or not _can_create_in(probe):
        raise OutputError(f"folder {str(probe)!r} is not writable; choose another path.")
    if not folder and p.exists() and not os.access(p, os.W_OK):
        # os.replace would still succeed in a writable folder, but the user protected the file.
        raise OutputError(f"{str(p)!r} is read-only; choose another path or make it writable.")
    return p


def _can_create_in(folder: Path) -> bool:
    # os.access says yes to root even on a read-only mount: try it.
    try:
        fd, tmp = tempfile.mkstemp(prefix=".lyapforce-probe.", dir=folder)
    except OSError:
        return False
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(tmp)
    return True


def _refuse_special(p: Path) -> None:
    # Replacing a device (/dev/full), a pipe or a socket by a regular file would be wrong.
    if p.is_dir():
        raise OutputError(f"{str(p)!r} is a folder; give the path of a file.")
    if p.exists() and not p.is_file():
        raise OutputError(f"{str(p)!r} is not a regular file (a device, pipe or socket); "
                          "give the path of a file.")


def _write_temp(target: Path, data: bytes | Callable[[Path], None]) -> Path:
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    tmp_path = Path(tmp)
    try:
        if callable(data):
            os.close(fd)
            data(tmp_path)
            with open(tmp_path, "rb+") as fh:
                os.fsync(fh.fileno())
        else:
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
        # mkstemp creates 0600; give the file the permissions an ordinary write would.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp_path, 0o666 & ~umask)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp_path.unlink()
        raise
    return tmp_path


def atomic_write_many(files: Mapping[str | Path, bytes | str | Callable[[Path], None]]) -> list[Path]:
    """Write several files as one unit: all new, or (on any failure) all as they were.

    Parameters
    ----------
    files : mapping of path to content
        Bytes, text (written as UTF-8), or a function that writes the file at the
        temporary path it is given (e.g. ``lambda p: fig.savefig(p, format="png")``).
        Parent folders are created.

    Returns
    -------
    list of Path
        The paths written, in the order given.

    Raises
    ------
    OutputError
        Naming the path that failed; no target has been changed (targets already replaced
        when a later one fails are put back from a hard link kept beside them) and no
        temporary file is left.
    """
    temps: list[tuple[Path, Path]] = []
    backups: list[tuple[Path, Path | None]] = []  # (target, its old self kept aside, or None: new)
    try:
        for target, content in files.items():
            t = Path(target)
            _refuse_special(t)
            try:
                t.parent.mkdir(parents=True, exist_ok=True)
                data = content.encode("utf-8") if isinstance(content, str) else content
                temps.append((t, _write_temp(t, data)))
            except OutputError:
                raise
            except OSError as exc:
                raise io_error(t, exc) from None
        # All contents are on disk. Keep each old target aside (a hard link, so the target itself
        # stays in place until its own atomic rename), then rename; a failed rename puts back
        # every target already replaced. Another writer of the same folders waits meanwhile.
        with _folders_locked(sorted({t.parent.resolve() for t, _ in temps})):
            for t, tmp in temps:
                try:
                    backups.append((t, _keep_aside(t)))
                    os.replace(tmp, t)
                except OSError as exc:
                    _restore(backups)
                    raise io_error(t, exc) from None
                except BaseException:  # Ctrl-C or SIGTERM between two renames: all as they were
                    _restore(backups)
                    raise
    finally:
        for _, tmp in temps:
            with contextlib.suppress(OSError):
                tmp.unlink()  # already renamed: missing, which is fine
        for _, kept in backups:
            if kept is not None:
                with contextlib.suppress(OSError):
                    kept.unlink()  # restored: missing, which is fine
    return [t for t, _ in temps]


@contextlib.contextmanager
def _folders_locked(folders: list[Path], wait: float | None = None):  # noqa: ANN202 - a context manager
    """Hold an exclusive ``flock`` on each folder (in sorted order: no deadlock between two
    writers), waiting up to ``wait`` s (:data:`LOCK_WAIT`) for each. Where folders cannot be
    locked (no ``fcntl``, a file system without ``flock``) the block runs unlocked."""
    import time

    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        yield
        return
    limit = LOCK_WAIT if wait is None else wait
    fds: list[int] = []
    try:
        for folder in folders:
            try:
                fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0) | getattr(os, "O_CLOEXEC", 0))
            except OSError:
                continue
            fds.append(fd)
            deadline = time.monotonic() + limit
            while True:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    if time.monotonic() > deadline:
                        raise OutputError(
                            f"another process has been writing to the folder {str(folder)!r} for over {limit:g} s; "
                            "wait for it to finish, or choose another folder.") from None
                    time.sleep(0.01)
                except OSError:  # flock not supported here: unlocked
                    break
        yield
    finally:
        for fd in fds:
            with contextlib.suppress(OSError):
                os.close(fd)  # closing releases the lock


def _keep_aside(target: Path) -> Path | None:
    """A second name, in the target's folder, for the target's current contents (None: no target)."""
    if not os.path.lexists(target):
        return None
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".old", dir=target.parent)
    os.close(fd)
    kept = Path(tmp)
    try:
        os.unlink(kept)
        os.link(target, kept, follow_symlinks=False)
    except OSError:  # no hard links on this file system: a copy does as well
        with contextlib.suppress(OSError):
            kept.unlink()
        shutil.copy2(target, kept, follow_symlinks=False)
    return kept


def _restore(backups: list[tuple[Path, Path | None]]) -> None:
    """Undo the renames of :func:`atomic_write_many` done so far (the last one may not have run)."""
    for t, kept in reversed(backups):
        with contextlib.suppress(OSError):
            if kept is None:
                t.unlink()  # it did not exist before (missing if its rename did not run)
            else:
                os.replace(kept, t)


def atomic_write(path: str | Path, content: bytes | str | Callable[[Path], None]) -> Path:
    """Write one file atomically (see :func:`atomic_write_many`).

    Parameters
    ----------
    path : str or Path
        The target file.
    content : bytes, str or callable
        What to write (text as UTF-8), or a function writing to a given temporary path.

    Returns
    -------
    Path
    """
    return atomic_write_many({path: content})[0]
