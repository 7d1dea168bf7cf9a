"""Options objects: a frozen dataclass of settings with documented defaults, and keyword overrides.

A function with many settings takes them as one options object (``simulate(problem, gains,
SimulationOptions(...))``) and also accepts any of its fields as keywords, which override the
object (``simulate(problem, gains, controller="full")``). :func:`merged_options` is the one rule
for that: the defaults live in the dataclass, an unknown keyword is refused naming the function
and the settings it has. A switch is typed as its enumeration (:class:`lyapforce.status.Controller`,
...); :func:`member` takes a given string as its member in an options object's ``__post_init__``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import fields, is_dataclass, replace
from enum import StrEnum
from typing import Any, TypeVar

from lyapforce.errors import SpecError

__all__ = ["merged_options", "member"]

O = TypeVar("O")
E = TypeVar("E", bound=StrEnum)


def member(cls: type[E], value: Any, field: str, noun: str, choices: Iterable[E] | None = None) -> E:
    """``value`` (a member of ``cls``, or its string) as the member of ``cls``.

    Parameters
    ----------
    cls : type
        A str-valued enumeration (:class:`lyapforce.status.Controller`, ...).
    value : object
        The setting given.
    field : str
        The setting's name, for the error.
    noun : str
        What the setting is (``"controller"``), for the error.
    choices : iterable of members, optional
        The members admitted here (default: every member of ``cls``).

    Returns
    -------
    member of cls

    Raises
    ------
    SpecError
        Naming ``field``, the value and the choices, for a value that is not one of ``choices``.
    """
    admitted = tuple(cls) if choices is None else tuple(choices)
    if not isinstance(value, str) or value not in admitted:
        given = repr(str(value)) if isinstance(value, str) else repr(value)  # a member as its string
        raise SpecError(field, f"unknown {noun} {given}; choose one of {', '.join(admitted)}.")
    return cls(value)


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
