"""The package's public surface: every re-exported name resolves, and importing is cheap."""

from __future__ import annotations

import subprocess
import sys

import lyapforce


def test_every_public_name_resolves():
    missing = [name for name in lyapforce.__all__ if not hasattr(lyapforce, name)]
    assert not missing


def test_import_loads_no_heavy_dependency():
    code = (
        "import sys, lyapforce; "
        "heavy = [m for m in ('sympy', 'cvxpy', 'pinocchio', 'control', 'matplotlib') if m in sys.modules]; "
        "print(','.join(heavy))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"'import lyapforce' loaded: {out.stdout.strip()}"


def test_unknown_attribute_is_an_attribute_error():
    try:
        lyapforce.no_such_name  # noqa: B018
    except AttributeError as exc:
        assert "no_such_name" in str(exc)
    else:  # pragma: no cover - the assertion below documents the failure
        raise AssertionError("lyapforce.no_such_name did not raise")
