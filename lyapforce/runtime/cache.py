"""A disk cache of deterministic results: the sampled inertia bounds of an arm over a box.

The sampled bounds search (:func:`lyapforce.plant.bounds.compute_bounds`, and
:func:`lyapforce.plant.bounds.compute_pose_bounds` over a 6-DOF pose box) costs one to a few
seconds and is repeated, with the same answer, by every ``check PROBLEM``, ``tune``,
``simulate`` (which needs the branch of the worst λ_M) and ``report`` of a problem. Its
result depends only on the arm model, the box and the search settings, so it is kept on
disk, in the user's cache folder (:func:`platformdirs.user_cache_dir`), once per
installation, and read back by the next process.

What makes a cached answer trustworthy:

* The key is a SHA-256 of everything the result depends on: the arm model itself (its
  whole serialised Pinocchio model, operational frame, IK seeds and reference pose, via
  :meth:`lyapforce.plant.robots.Robot.fingerprint`, so an edited URDF is a new key), the box, the
  search settings, the versions of lyapforce, numpy, scipy and Pinocchio, and the source of
  the modules that compute it. A model without a fingerprint is never cached.
* An entry is JSON (never pickle), written atomically (:mod:`lyapforce.runtime.io`), and holds its
  own key and a SHA-256 checksum of its value (canonical JSON); on load the key and the
  checksum must match and the result must rebuild into the exact result types with every
  field typed as declared, every number finite (a NaN or an integer beyond the float range
  is a mismatch), and then pass the caller's range check, as user input would (bounds:
  ``0 < λ_m ≤ λ_M``, ``Φ ≥ 0``). Anything else (a corrupt, truncated, damaged or foreign
  file) is a miss: the result is computed again and the entry rewritten, never printed.
  The checksum finds damage; a deliberate tamper that recomputes it is out of scope (the
  range check still refuses an impossible value).
* Only a regular file is read, opened without blocking (``O_NONBLOCK``, then ``fstat``): a
  FIFO, a device or a folder in place of an entry is a miss, and so is one larger than
  :data:`MAX_ENTRY_BYTES`.
* Errors are never cached: a search that fails is run, and fails, again.

``LYAPFORCE_CACHE_DIR`` moves the folder; ``LYAPFORCE_CACHE=off`` turns the cache off.
A cache that cannot be written (read-only home) is skipped silently: it only saves time. A
cache folder that is a file is skipped too, with one :class:`~lyapforce.errors.CacheWarning`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import hashlib
import json
import math
import os
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["cache_dir", "cache_key", "checksum", "load", "store", "from_dict", "source_digest", "package_modules"]

#: Environment variable naming the cache folder (default: the platform's user cache folder).
ENV_DIR = "LYAPFORCE_CACHE_DIR"
#: Environment variable that turns the cache off when set to ``off``, ``0`` or ``no``.
ENV_SWITCH = "LYAPFORCE_CACHE"
#: Layout version of an entry; bumped when the entry format changes (2: the checksum).
FORMAT = 2
#: Largest entry read, bytes (a bounds entry is a few kB).
MAX_ENTRY_BYTES = 1_000_000

_PACKAGE = Path(__file__).resolve().parents[1]  # the lyapforce package folder


def cache_dir() -> Path | None:
    """The cache folder, or None when the cache is off.

    Returns
    -------
    Path or None
    """
    if os.environ.get(ENV_SWITCH, "").strip().lower() in ("off", "0", "no", "false"):
        return None
    given = os.environ.get(ENV_DIR)
    if given:
        folder = Path(given)
    else:
        import platformdirs

        folder = Path(platformdirs.user_cache_dir("lyapforce", appauthor=False))
    if folder.exists() and not folder.is_dir():  # said once: the cache is off, not broken
        if str(folder) not in _WARNED:
            _WARNED.add(str(folder))
            import warnings

            from lyapforce.errors import CacheWarning

            where = f"{ENV_DIR} = {given!r}" if given else f"the cache folder {str(folder)!r}"
            warnings.warn(f"{where} is a file, not a folder: nothing is cached (point {ENV_DIR} at a "
                          f"folder, or set {ENV_SWITCH}=off to say so).", CacheWarning, stacklevel=2)
        return None
    return folder


#: Cache folders already said to be files (:func:`cache_dir` warns once per process).
_WARNED: set[str] = set()


def source_digest(*modules: str) -> str:
    """SHA-256 of the source files of ``modules`` (dotted names inside lyapforce, e.g. ``"plant.bounds"``).

    Parameters
    ----------
    *modules : str
        Module names inside the package, relative to it.

    Returns
    -------
    str
    """
    h = hashlib.sha256()
    for name in sorted(modules):
        h.update(name.encode())
        h.update((_PACKAGE / f"{name.replace('.', '/')}.py").read_bytes())
    return h.hexdigest()


def package_modules(*packages: str) -> list[str]:
    """The dotted names of every module below ``packages`` (inside lyapforce), for :func:`source_digest`.

    Parameters
    ----------
    *packages : str
        Package names inside lyapforce, e.g. ``"gains"``.

    Returns
    -------
    list of str
    """
    return [str(p.relative_to(_PACKAGE).with_suffix("")).replace("/", ".")
            for pkg in packages for p in sorted((_PACKAGE / pkg).rglob("*.py"))]


def cache_key(parts: Mapping[str, Any]) -> str:
    """The key of an entry: SHA-256 of ``parts`` as canonical JSON.

    Parameters
    ----------
    parts : mapping
        JSON-ready description of everything the result depends on.

    Returns
    -------
    str
    """
    text = json.dumps(parts, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def checksum(value: Any) -> str:
    """SHA-256 of ``value`` as canonical JSON (sorted keys, no spaces): an entry's checksum.

    Parameters
    ----------
    value : object
        JSON-ready value.

    Returns
    -------
    str
    """
    text = json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _refuse_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")  # NaN, Infinity: never stored


def _read_regular(path: Path) -> bytes | None:
    """The bytes of ``path`` if it is a regular file of at most :data:`MAX_ENTRY_BYTES`, else None.

    Opened with ``O_NONBLOCK`` (a FIFO in its place does not wait for a writer) and checked
    with ``fstat`` on the open descriptor (no race between the test and the read)."""
    import stat

    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except OSError:
        return None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode) or st.st_size > MAX_ENTRY_BYTES:
            return None
        chunks, left = [], MAX_ENTRY_BYTES + 1
        while left > 0:
            chunk = os.read(fd, min(left, 1 << 16))
            if not chunk:
                break
            chunks.append(chunk)
            left -= len(chunk)
        data = b"".join(chunks)
        return None if len(data) > MAX_ENTRY_BYTES else data
    except OSError:
        return None
    finally:
        os.close(fd)


def _path(kind: str, key: str) -> Path | None:
    root = cache_dir()
    return None if root is None else root / kind / f"{key}.json"


def load(kind: str, key: str) -> dict[str, Any] | None:
    """The value stored under ``key``, or None (missing, off, unreadable or not this key).

    Parameters
    ----------
    kind : str
        The kind of result (a sub-folder, e.g. ``"bounds"``).
    key : str
        :func:`cache_key` of the result's inputs.

    Returns
    -------
    dict or None
        None also for an entry that is not a regular file, is larger than
        :data:`MAX_ENTRY_BYTES`, holds NaN or Infinity, or whose checksum does not match.
    """
    path = _path(kind, key)
    if path is None:
        return None
    raw = _read_regular(path)
    if raw is None:
        return None
    try:
        entry = json.loads(raw.decode("utf-8"), parse_constant=_refuse_constant)
    except (ValueError, RecursionError):  # UnicodeDecodeError and JSONDecodeError included
        return None
    if (not isinstance(entry, dict) or entry.get("format") != FORMAT or entry.get("key") != key
            or not isinstance(entry.get("value"), dict) or not isinstance(entry.get("sha256"), str)):
        return None
    try:
        if checksum(entry["value"]) != entry["sha256"]:
            return None
    except (TypeError, ValueError, OverflowError, RecursionError):
        return None
    return entry["value"]


def store(kind: str, key: str, value: Mapping[str, Any]) -> None:
    """Store ``value`` under ``key`` (atomically); a folder that cannot be written is skipped.

    Parameters
    ----------
    kind : str
        The kind of result.
    key : str
        :func:`cache_key` of the result's inputs.
    value : mapping
        JSON-ready value (no NaN or infinity).
    """
    path = _path(kind, key)
    if path is None:
        return
    from lyapforce.errors import LyapforceError
    from lyapforce.runtime.io import atomic_write

    try:
        text = json.dumps({"format": FORMAT, "key": key, "value": value, "sha256": checksum(value)},
                          allow_nan=False)
    except (TypeError, ValueError):
        return  # not JSON-ready (a non-finite number): not cached
    with contextlib.suppress(OSError, LyapforceError):
        import stat

        # A FIFO, socket or device in place of an entry (atomic_write refuses to replace one):
        # the cache's own file name, so it is removed, and the entry written in its place.
        with contextlib.suppress(FileNotFoundError):
            mode = os.lstat(path).st_mode
            if not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):
                os.unlink(path)
        atomic_write(path, text)


class _Mismatch(ValueError):
    """A stored value does not rebuild into the declared type."""


def from_dict(cls: type, data: Any) -> Any:
    """Rebuild a frozen dataclass from :func:`lyapforce.spec.to_dict` output, strictly.

    Every field must be present and of its declared type (floats, ints, strings, booleans,
    string enumerations, nested dataclasses, ``X | None``, ``tuple[X, ...]`` and fixed
    tuples); anything else raises.

    Parameters
    ----------
    cls : type
        The dataclass.
    data : object
        Its JSON form.

    Returns
    -------
    object
        An instance of ``cls``.

    Raises
    ------
    ValueError
        When ``data`` does not match ``cls``.
    """
    return _build(cls, data)


def _build(tp: Any, v: Any) -> Any:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if v is None and type(None) in args:
            return None
        for arg in args:
            if arg is type(None):
                continue
            with contextlib.suppress(_Mismatch):
                return _build(arg, v)
        raise _Mismatch(f"a {type(v).__name__} is none of {args}")
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(v, list):
            raise _Mismatch(f"expected a list, got {type(v).__name__}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_build(args[0], x) for x in v)
        if len(args) != len(v):
            raise _Mismatch(f"expected {len(args)} items, got {len(v)}")
        return tuple(_build(a, x) for a, x in zip(args, v, strict=True))
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        if not isinstance(v, dict):
            raise _Mismatch(f"expected an object for {tp.__name__}")
        hints = typing.get_type_hints(tp)
        fields = [f for f in dataclasses.fields(tp) if f.init]
        # a field the serialiser leaves out while None (spec.OMIT_NONE) may be absent: it is None
        optional = {f.name for f in fields if f.metadata.get("omit_if_none")}
        names = [f.name for f in fields]
        if not set(names) - optional <= set(v) <= set(names):
            raise _Mismatch(f"fields of {tp.__name__} differ")
        return tp(**{n: _build(hints[n], v[n]) for n in names if n in v})
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        try:
            return tp(v)
        except ValueError as exc:
            raise _Mismatch(str(exc)) from None
    if tp is float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise _Mismatch(f"expected a number, got {type(v).__name__}")
        try:
            f = float(v)
        except OverflowError:  # an integer beyond the float range (a damaged entry)
            raise _Mismatch("a number beyond the float range") from None
        if not math.isfinite(f):
            raise _Mismatch("a non-finite number")
        return f
    if tp in (int, str, bool):
        if type(v) is not tp:
            raise _Mismatch(f"expected {tp.__name__}, got {type(v).__name__}")
        if tp is int and abs(v) > 2**63:
            raise _Mismatch("an integer beyond 64 bits")
        return v
    raise _Mismatch(f"type {tp!r} is not supported")
