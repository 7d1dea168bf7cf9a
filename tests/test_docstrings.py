"""Every public function and class documents itself, numpydoc style (python-control's habit).

For each name in a module's ``__all__``: a docstring exists, and every parameter of a
public function (other than ``self``/``*args``/``**kwargs``) has its own numpydoc entry in
the Parameters section: a line ``name : type`` (or ``a, b : type`` for several). Matching
the name anywhere in the text (as this test once did) lets ``k``, ``n`` or ``rho`` pass by
accident; python-control's ``docstrings_test.py`` matches ``\n name :`` lines the same way.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re

import pytest

import lyapforce


def _public_modules() -> list[str]:
    names = []
    for info in pkgutil.walk_packages(lyapforce.__path__, prefix="lyapforce."):
        if ".cli" in info.name or info.name.rsplit(".", 1)[-1].startswith("_"):
            continue
        names.append(info.name)
    return sorted(names)


def _public_objects():
    for modname in _public_modules():
        mod = importlib.import_module(modname)
        for name in getattr(mod, "__all__", ()):
            obj = getattr(mod, name, None)
            if inspect.isfunction(obj) or inspect.isclass(obj):
                if getattr(obj, "__module__", "").startswith(modname):
                    yield f"{modname}.{name}", obj


OBJECTS = list(_public_objects())

#: A numpydoc section header: a title line underlined with dashes.
_SECTION = re.compile(r"^(\w[\w ]*)\n-{3,}[ \t]*$", re.MULTILINE)
#: An entry line of a Parameters section: ``name : type`` or ``a, b : type`` (or a bare
#: ``name`` line, which numpydoc allows when no type is given), not indented.
_ENTRY = re.compile(r"^(\*{0,2}\w+(?:, \*{0,2}\w+)*)(?: :.*)?$")


def documented_parameters(doc: str) -> set[str]:
    """Names given an entry in the docstring's Parameters (and Other Parameters) sections."""
    heads = list(_SECTION.finditer(doc))
    names: set[str] = set()
    for i, h in enumerate(heads):
        if h.group(1).strip() not in ("Parameters", "Other Parameters"):
            continue
        end = heads[i + 1].start() if i + 1 < len(heads) else len(doc)
        for line in doc[h.end() : end].splitlines():
            m = _ENTRY.match(line)
            if m and not line.startswith(" "):
                names.update(n.lstrip("*") for n in m.group(1).split(", "))
    return names


@pytest.mark.parametrize(
    ("doc", "expected"),
    [
        ("Sum.\n\nParameters\n----------\nk : float\n    Stiffness k, N/m.\n", {"k"}),
        ("Sum.\n\nParameters\n----------\nbefore, after : Gains\n    Two sets.\n", {"before", "after"}),
        # named in the text, in another section, or in a description: not an entry
        ("Uses k and n.\n\nParameters\n----------\nx : float\n    With k : N/m.\n", {"x"}),
        ("Sum.\n\nReturns\n-------\nn : int\n    Count.\n", set()),
        ("Sum.\n\nParameters\n----------\nrho: float\n    Missing space.\n", set()),
    ],
    ids=["one", "two-on-a-line", "text-and-description", "returns-only", "no-space"],
)
def test_parameter_entries_are_read_from_the_parameters_section(doc, expected):
    assert documented_parameters(doc) == expected


@pytest.mark.parametrize(("qualname", "obj"), OBJECTS, ids=[q for q, _ in OBJECTS])
def test_documented(qualname, obj):
    doc = inspect.getdoc(obj)
    assert doc, f"{qualname} has no docstring"
    if inspect.isfunction(obj):
        sig = inspect.signature(obj)
        entries = documented_parameters(doc)
        missing = [
            pname
            for pname, p in sig.parameters.items()
            if pname not in ("self", "cls")
            and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
            and pname not in entries
        ]
        assert not missing, f"{qualname}: no 'name : type' entry under Parameters for {missing}"


#: Modules that hold only named constants (no functions or classes) need no ``__all__``.
CONSTANT_MODULES = {"lyapforce.tolerances"}


def test_every_module_declares_all():
    missing = [
        m
        for m in _public_modules()
        if m not in CONSTANT_MODULES and not hasattr(importlib.import_module(m), "__all__")
    ]
    assert not missing, f"modules without __all__: {missing}"
