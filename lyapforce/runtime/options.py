"""Options objects: a frozen dataclass of settings with documented defaults, and keyword overrides.

A function with many settings takes them as one options object (``simulate(problem, gains,
SimulationOptions(...))``) and also accepts any of its fields as keywords, which override the
object (``simulate(problem, gains, controller="full")``). :func:`merged_options` is the one rule
for that: the defaults live in the dataclass, an unknown keyword is refused naming the function
and the settings it has.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import fields, is_dataclass, replace
from typing import Any, TypeVar

from lyapforce.errors import SpecError

__all__ = ["merged_options"]

O = TypeVar("O")


def merged_options(cls: type[O], options: O | None, settings: Mapping[str, Any], *, owner: str) -> O:
    """``options`` (default ``cls()``) with ``settings`` replacing its fields.

    Parameters
    ----------
    cls : type
        The options dataclass.
    options : cls or None
        The options given, or None for the defaults.
    settings : mapping of str to object
        Keyword overrides; each must be a field of ``cls``.
    owner : str
        The function taking the options, for the error message.

    Returns
    -------
    cls
        The merged options.

    Raises
    ------
    SpecError
        When ``options`` is not a ``cls`` or a setting is not one of its fields.
    """
    assert is_dataclass(cls)
    if options is not None and not isinstance(options, cls):
        raise SpecError(owner, f"options must be a {cls.__name__}, got {type(options).__name__}.")
    opts = cls() if options is None else options
    known = sorted(f.name for f in fields(cls))
    unknown = sorted(set(settings) - set(known))
    if unknown:
        raise SpecError(owner, f"unknown setting {unknown[0]!r}; the settings are {', '.join(known)}.")
    return replace(opts, **settings) if settings else opts
