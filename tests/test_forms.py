"""The derivation's results shipped with the package (lyapforce/derivation/_derived.py).

The shipped module must be exactly what a fresh derivation generates (text equality), its
forms must evaluate bit for bit like ``sympy.lambdify`` of the fresh derivation, and a damaged
or stale module must never be trusted.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import lyapforce
from lyapforce.cli import app
from lyapforce.derivation import forms as _forms
from lyapforce.derivation import results
from lyapforce.derivation.codegen import derived_forms, module_source, report_of, write_module
from lyapforce.derivation.symbolic import derive

PACKAGE = Path(_forms.__file__).resolve().parent
SHIPPED = PACKAGE / _forms.SHIPPED_MODULE
REGENERATE = "regenerate with `python -m lyapforce.derivation.codegen`"


def test_shipped_module_equals_a_fresh_derivation():
    assert module_source() == SHIPPED.read_text(encoding="utf-8"), f"stale {SHIPPED.name}: {REGENERATE}"
    status = _forms.shipped_status()
    assert status.usable, status.reason
    assert results.numeric_forms().source == "shipped"


def test_shipped_report_is_the_derivations():
    """Verdicts, conditions, proofs and LaTeX come from the derivation, not from a table."""
    report = results.derivation_report()
    doc = dict(report["document"])
    assert doc.pop("source") == "shipped" and doc.pop("seconds") >= 0
    fresh = report_of(derive())
    assert doc == fresh["document"] and report["latex"] == fresh["latex"]
    d = derive()
    assert [e["agrees"] for e in doc["equations"]] == [c.agrees for c in d.equations]
    assert doc["conditions"]["43"]["agrees"] is d.condition_checks["43"].agrees is False


def _random_arguments(rng: np.random.Generator, batch: tuple[int, ...]) -> dict[str, np.ndarray]:
    kw = {a: rng.uniform(0.2, 5.0, size=batch) for a in _forms.SCALAR_ARGUMENTS + _forms.STATE_SCALARS}
    for a, shape in _forms.ARRAY_ARGUMENTS.items():
        v = rng.uniform(-2.0, 2.0, size=batch + shape)
        if a == "n":
            v /= np.linalg.norm(v, axis=-1, keepdims=True)
        kw[a] = v
    return kw


@pytest.mark.parametrize("batch", [(), (40,)], ids=["one point", "batch of 40"])
def test_shipped_forms_equal_lambdified_derivation_bitwise(batch):
    """Same printed arithmetic as sympy.lambdify(..., cse=True): equal to the last bit."""
    shipped, fresh = results.numeric_forms(), derived_forms()
    assert shipped.source == "shipped" and fresh.source == "derived"
    assert list(shipped) == list(fresh)
    kw = _random_arguments(np.random.default_rng(7), batch)
    for key in fresh:
        assert (shipped[key].args, shipped[key].shape, shipped[key].kind) == (fresh[key].args, fresh[key].shape, fresh[key].kind)
        a, b = shipped[key](**kw), fresh[key](**kw)
        assert np.shape(a) == np.shape(b)
        assert np.array_equal(a, b), key


def test_symbolic_reexports_the_one_loader():
    from lyapforce.derivation import symbolic

    assert results.numeric_forms is lyapforce.numeric_forms
    assert tuple(symbolic.SYMBOLS) == _forms.SCALAR_ARGUMENTS


# --------------------------------------------------------------------------- validation
@pytest.fixture
def package_copy(tmp_path: Path) -> Path:
    for name in (*_forms.DERIVATION_SOURCES, _forms.SHIPPED_MODULE):
        shutil.copy(PACKAGE / name, tmp_path / name)
    return tmp_path


def test_intact_copy_is_usable(package_copy):
    status, mod = _forms.load_shipped(package_copy)
    assert status.usable and mod is not None and status.source_hash == _forms.source_hash()
    assert set(mod.FORMS) == set(results.numeric_forms())


def test_damaged_module_is_not_trusted(package_copy):
    path = package_copy / _forms.SHIPPED_MODULE
    text = path.read_text(encoding="utf-8")
    path.write_text(text.replace("a0", "a1", 1), encoding="utf-8")  # one changed character
    status, mod = _forms.load_shipped(package_copy)
    assert not status.usable and mod is None and "damaged" in status.reason


def test_truncated_module_is_not_trusted(package_copy):
    path = package_copy / _forms.SHIPPED_MODULE
    path.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 2])
    status, mod = _forms.load_shipped(package_copy)
    assert not status.usable and mod is None


def test_edited_derivation_is_re_derived(package_copy):
    with open(package_copy / "symbolic.py", "a", encoding="utf-8") as fh:
        fh.write("\n# an edit\n")
    status, mod = _forms.load_shipped(package_copy)
    assert not status.usable and mod is None and "source changed" in status.reason


def test_missing_module_and_failing_module(package_copy):
    path = package_copy / _forms.SHIPPED_MODULE
    path.unlink()
    assert not _forms.load_shipped(package_copy)[0].usable
    body = "raise RuntimeError('boom')\n"
    path.write_text(_forms.header_line(body) + body, encoding="utf-8")  # a valid hash, bad code
    status, mod = _forms.load_shipped(package_copy)
    assert not status.usable and mod is None and "does not load" in status.reason


def test_unusable_shipped_results_fall_back_to_the_derivation(monkeypatch):
    bad = _forms.ShippedStatus(False, "test", "")
    monkeypatch.setattr(results, "cached_shipped", lambda: (bad, None))
    forms = results.numeric_forms.__wrapped__()
    assert forms.source == "derived"
    assert bool(forms.conditions["42"](rho=1.0, kf=0.5, ki=1.0)) is True
    assert results.derivation_report()["document"]["source"] == "derived"


def test_write_module_is_atomic_and_readable(tmp_path):
    target = tmp_path / "_derived.py"
    target.write_text("old", encoding="utf-8")
    assert write_module(target) == target
    assert target.read_text(encoding="utf-8") == SHIPPED.read_text(encoding="utf-8")
    assert os.stat(target).st_mode & 0o777 == 0o644
    assert [p.name for p in tmp_path.iterdir()] == ["_derived.py"]  # no temporary file left


# --------------------------------------------------------------------------- the CLI
def test_derive_rebuild_runs_the_derivation_and_compares():
    result = CliRunner().invoke(app, ["derive", "--json", "--rebuild"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert doc["source"] == "derived"
    assert "shipped results equal this derivation" in result.stderr


_IMPORTS_SCRIPT = r"""
import json, sys
from lyapforce.cli import app
HEAVY = ("sympy", "cvxpy", "pinocchio", "control", "matplotlib", "dask")
out = {}
for name, argv in (("--help", ["--help"]),
                   ("check", ["check", "--kp", "400", "--kd", "120", "--kf", "0.5", "--ki", "2",
                              "--lambda-max", "20", "--phi", "8", "--k-min", "1e3", "--k-max", "1e4"]),
                   ("derive", ["derive", "--json"])):
    try:
        app(argv)
    except SystemExit as exc:
        code = exc.code
    out[name] = {"code": code, "loaded": [m for m in HEAVY if m in sys.modules]}
print(json.dumps(out), file=sys.stderr)
"""


def test_help_check_and_derive_load_no_heavy_dependency():
    """`--help`, `check` and `derive` run without sympy, cvxpy, Pinocchio, control, matplotlib, dask."""
    env = {**os.environ, "PYTHONPATH": str(PACKAGE.parent)}
    proc = subprocess.run([sys.executable, "-c", _IMPORTS_SCRIPT], capture_output=True, text=True, env=env,
                          timeout=120, check=False)
    out = json.loads(proc.stderr.strip().splitlines()[-1])
    for name, got in out.items():
        assert got["code"] == 0, (name, proc.stderr[-2000:])
        assert got["loaded"] == [], f"{name} imported {got['loaded']}"


def test_report_stage_of_the_job_is_the_derivations():
    """The main job's derivation stage (from the shipped report) equals one built from derive()."""
    import sympy

    from lyapforce.job import _derivation_stage

    d = derive()
    got = _derivation_stage()
    assert got.conditions == tuple((eq, sympy.latex(rel)) for eq, rel in sorted(d.conditions.items()))
    assert got.rho_window == tuple(
        (side, str(eq), sympy.latex(expr))
        for side in ("lower", "upper") for eq, expr in sorted(getattr(d.rho_window, side).items())
    )
    assert [(r.eq, r.agrees, r.printed, r.derived, r.note, r.assumption, r.printed_latex, r.derived_latex)
            for r in got.equations] == [
        (c.eq, c.agrees, c.printed, c.derived, c.note, c.assumption, c.printed_latex, c.derived_latex)
        for c in d.equations
    ]
