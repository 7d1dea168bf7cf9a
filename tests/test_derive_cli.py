"""``lyapforce derive``: text table, ``--latex``, the ``--json`` schema, usage errors."""

from __future__ import annotations

import json
import re

import pytest
from typer.testing import CliRunner

from lyapforce.cli import app

runner = CliRunner()
ALL_EQS = [str(i) for i in range(12, 44)]


@pytest.fixture(scope="module")
def doc() -> dict:
    result = runner.invoke(app, ["derive", "--json"])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def test_json_lists_every_equation_with_a_verdict(doc):
    assert [e["eq"] for e in doc["equations"]] == ALL_EQS
    for e in doc["equations"]:
        assert set(e) >= {"eq", "agrees", "printed", "derived", "note", "assumption"}
        assert isinstance(e["agrees"], bool)
        assert all(isinstance(e[k], str) for k in ("printed", "derived", "note", "assumption"))
        assert e["printed"] and e["derived"] and e["note"]


def test_json_conditions_and_window(doc):
    conds = doc["conditions"]
    assert set(conds) == {"41", "42", "43", "rho_window"}
    for eq in ("41", "42", "43"):
        assert set(conds[eq]) >= {"derived", "printed", "agrees"}
        assert " > " in conds[eq]["derived"]
    assert conds["41"]["agrees"] and conds["42"]["agrees"] and not conds["43"]["agrees"]
    assert conds["43"]["derived"] == "k_P > lambda_M*rho**2"
    assert conds["43"]["dimensionally_consistent"] == {"derived": True, "printed": False}
    window = conds["rho_window"]
    assert set(window["lower"]) == {"42"} and set(window["upper"]) == {"41", "43"}


@pytest.mark.parametrize(("eq", "agrees"), [("27", True), ("36", False), ("38", False), ("39", False), ("40", True), ("43", False)],
                         ids=lambda v: str(v))
def test_json_verdicts(doc, eq, agrees):
    by_eq = {e["eq"]: e for e in doc["equations"]}
    assert by_eq[eq]["agrees"] is agrees


def test_json_every_proof_holds(doc):
    assert doc["all_proofs_hold"] is True
    assert doc["proofs"] and all(p["holds"] and p["residual"] == "0" for p in doc["proofs"])


def test_text_table():
    result = runner.invoke(app, ["derive"])
    assert result.exit_code == 0, result.output
    out = result.stdout
    assert "errata" in out and "DIFFERS" in out
    assert "(43) k_P > λ_M ρ²" in out and "DIFFERS from print: k_P > λ_M² ρ²" in out
    for eq in ALL_EQS:
        assert f"({eq})" in out


#: Plain-text code of the derivation that a reader must not meet (the report's notation is used).
RAW_CODE = re.compile(r"\*\*|\bVdot\b|\bsdot|\^T\b|Q38|\blambda_[mM]\b|\brho\b|\bPhi\b|\w\*\w|\^-")


def test_text_is_in_the_reports_notation_and_json_keeps_sympy(doc):
    """Text mode writes the forms with prose (ρ, λ_M, k_D², dV/dt, nᵀ, (Q₃₈)₁₁); --json keeps sympy."""
    out = runner.invoke(app, ["derive"]).stdout
    assert not RAW_CODE.search(out), RAW_CODE.findall(out)
    assert "−Φ ρ/2 + k_D − λ_M ρ > k_D² ρ/(4 k_P)" in out  # (41)
    assert "(Q₃₈)₁₁" in out and "dV/dt ≤ 0" in out and "ṡₙ²" in out
    # the JSON is machine-readable: sympy strings under the same keys
    assert doc["conditions"]["41"]["derived"] == "-Phi*rho/2 + k_D - lambda_M*rho > k_D**2*rho/(4*k_P)"
    assert "Vdot" in doc["conditions"]["41"]["origin"]


def test_latex():
    result = runner.invoke(app, ["derive", "--latex"])
    assert result.exit_code == 0, result.output
    out = result.stdout
    assert out.count(r"\begin{align}") == 1 and out.count(r"\end{longtable}") == 1
    assert r"\tag{43}" in out and r"k_{P} > \lambda_{M} \rho^{2}" in out


def test_latex_and_json_together_is_a_usage_error():
    result = runner.invoke(app, ["derive", "--latex", "--json"])
    assert result.exit_code == 2
    assert "exclusive" in result.output
    assert "Traceback" not in result.output
