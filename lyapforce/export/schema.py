"""JSON Schema pieces derived from the result types: the one machinery of every shipped schema.

:func:`type_schema` turns an annotated field type into its schema and :func:`dataclass_schema`
a dataclass into the schema of its :func:`lyapforce.spec.to_dict`; :func:`scope_schema` is the
one scope object every verdict carries (:meth:`lyapforce.status.Scope.document`). The documents
of ``report.json`` (:mod:`lyapforce.export.report_json`) and of the commands' ``--json``
outputs (:mod:`lyapforce.export.command_schemas`) are built from them.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from typing import Any

__all__ = ["DRAFT", "NUMBER", "type_schema", "dataclass_schema", "obj", "nullable", "with_properties",
           "scope_schema", "six_dof_schema"]

#: The JSON Schema dialect of every shipped schema.
DRAFT = "https://json-schema.org/draft/2020-12/schema"

#: A float of a document: a number, or null where it is not finite (:func:`lyapforce.spec.to_dict`).
NUMBER: dict[str, Any] = {"type": ["number", "null"]}


def type_schema(tp: Any) -> dict[str, Any]:
    """JSON Schema of one annotated field type (the subset the documents use).

    Parameters
    ----------
    tp : type
        A field's annotation, resolved (:func:`typing.get_type_hints`).

    Returns
    -------
    dict
        The schema; ``{}`` (anything) for a type it cannot describe.
    """
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) > 1:  # one of several shapes (e.g. a point of 3 or of 6 coordinates)
            options = [type_schema(a) for a in args]
            if all(options):
                nullable_ = len(args) < len(typing.get_args(tp))
                return {"anyOf": options + ([{"type": "null"}] if nullable_ else [])}
            return {}
        inner = type_schema(args[0])
        if "type" in inner:
            t = inner["type"]
            types_ = [*(t if isinstance(t, list) else [t])]
            inner = {**inner, "type": types_ if "null" in types_ else [*types_, "null"]}
        return inner
    if isinstance(tp, type) and issubclass(tp, bool):
        return {"type": "boolean"}
    if isinstance(tp, type) and issubclass(tp, str):
        return {"type": "string"}
    if isinstance(tp, type) and issubclass(tp, int):
        return {"type": "integer"}
    if tp is float:
        return dict(NUMBER)  # non-finite floats are written as null
    if origin in (tuple, list) or tp in (tuple, list):
        # tuple[X, ...] and list[X]: items X; tuple[X, Y, Z]: exactly those items
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis or origin is list and len(args) == 1:
            item = type_schema(args[0])
            return {"type": "array", "items": item} if item else {"type": "array"}
        if args:
            return {"type": "array", "prefixItems": [type_schema(a) for a in args],
                    "minItems": len(args), "maxItems": len(args)}
        return {"type": "array"}
    if dataclasses.is_dataclass(tp):
        return dataclass_schema(tp)  # type: ignore[arg-type]
    return {}


#: The dataclasses whose schema is being built (a recursive field stops at the type itself).
_OPEN: list[type] = []


def dataclass_schema(cls: type) -> dict[str, Any]:
    """JSON Schema of ``to_dict`` of a dataclass: typed from the annotations, every field required
    but those ``to_dict`` leaves out while None (:data:`lyapforce.spec.OMIT_NONE`).

    Parameters
    ----------
    cls : type
        A dataclass.

    Returns
    -------
    dict
    """
    from lyapforce.spec import OMIT_NONE

    if cls in _OPEN:  # a field of the type itself (a proof's branches are proofs): any object
        return {"type": "object"}
    _OPEN.append(cls)
    try:
        hints = typing.get_type_hints(cls)
        fields = dataclasses.fields(cls)
        props = {f.name: type_schema(hints[f.name]) for f in fields}
    finally:
        _OPEN.pop()
    required = sorted(f.name for f in fields if not f.metadata.get(OMIT_NONE))
    return {"type": "object", "properties": props, "required": required}


def obj(props: dict[str, Any]) -> dict[str, Any]:
    """An object schema whose properties are all required.

    Parameters
    ----------
    props : dict
        Property name -> schema.

    Returns
    -------
    dict
    """
    return {"type": "object", "properties": props, "required": sorted(props)}


def nullable(schema: dict[str, Any]) -> dict[str, Any]:
    """``schema`` or null.

    Parameters
    ----------
    schema : dict

    Returns
    -------
    dict
    """
    return {"anyOf": [schema, {"type": "null"}]}


def with_properties(schema: dict[str, Any], *, optional: tuple[str, ...] = (), **extra: Any) -> dict[str, Any]:
    """``schema`` (an object) with further properties, all required but those named ``optional``.

    Parameters
    ----------
    schema : dict
        An object schema (:func:`dataclass_schema`, :func:`obj`).
    optional : tuple of str
        Properties of ``extra`` a document may leave out.
    **extra
        Property name -> schema; a name already in ``schema`` is replaced.

    Returns
    -------
    dict
    """
    props = dict(schema["properties"], **extra)
    required = (set(schema.get("required", ())) | set(extra)) - set(optional)
    return {"type": "object", "properties": props, "required": sorted(required)}


def scope_schema(**extra: Any) -> dict[str, Any]:
    """The scope object of a verdict (:meth:`lyapforce.status.Scope.document`), all keys required.

    Parameters
    ----------
    **extra
        Further required keys of this document's scope (e.g. the envelope's ``k_scanned``).

    Returns
    -------
    dict
    """
    from lyapforce.status import Scope

    scope = dataclass_schema(Scope)
    scope["properties"].update(
        group={"enum": ["theorem", "linearised", "simulation"]},
        covers_robot={"type": "boolean"},
        bounds_proven={"type": ["boolean", "null"]},
        text={"type": "string"},
        **extra,
    )
    scope["required"] = sorted(scope["properties"])
    return scope


def six_dof_schema() -> dict[str, Any]:
    """The ``six_dof`` object of a 6-DOF problem's documents (:func:`lyapforce.plant.bounds.six_dof_document`):
    the coordinates x = (p, L·φ), L, R₀ and the line every 6-DOF output carries.

    Returns
    -------
    dict
    """
    return {"type": "object", "required": ["text", "length_scale", "reference_orientation"]}
