"""Every public function and class documents itself, numpydoc style (python-control's habit).

For each name in a module's ``__all__``: a docstring exists, and every parameter of a
public function (other than ``self``/``*args``/``**kwargs``) is named in it.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil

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


@pytest.mark.parametrize(("qualname", "obj"), OBJECTS, ids=[q for q, _ in OBJECTS])
def test_documented(qualname, obj):
    doc = inspect.getdoc(obj)
    assert doc, f"{qualname} has no docstring"
    if inspect.isfunction(obj):
        sig = inspect.signature(obj)
        for pname, p in sig.parameters.items():
            if pname in ("self", "cls") or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
                continue
            assert pname in doc, f"{qualname}: parameter {pname!r} is not documented"


#: Modules that hold only named constants (no functions or classes) need no ``__all__``.
CONSTANT_MODULES = {"lyapforce.tolerances"}


def test_every_module_declares_all():
    missing = [
        m
        for m in _public_modules()
        if m not in CONSTANT_MODULES and not hasattr(importlib.import_module(m), "__all__")
    ]
    assert not missing, f"modules without __all__: {missing}"
