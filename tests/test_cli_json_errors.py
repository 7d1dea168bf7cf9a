"""With ``--json``, an error is one JSON document on stdout too (new-user trial: a script parsing
stdout got nothing when the input was bad).

Every command that takes ``--json`` is run with a problem file that does not exist, one with a
bad field, and a bad flag value (refused by the parser or by the library): stdout parses as one
JSON object ``{"error": {"kind", "message", "field", "file"}, "exit_code", "warnings"}``, valid
against the command's shipped schema, the human message stays on stderr, the exit code is 2 and
no traceback is printed. Exit-1 and exit-3 endings keep their one document.
"""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest
import typer
from typer.testing import CliRunner

from lyapforce.cli import app
from lyapforce.cli._common import guarded
from lyapforce.export.command_schemas import COMMANDS, error_schema, schema_path
from lyapforce.status import ErrorKind

ROOT = Path(__file__).resolve().parents[1]
POINT = ROOT / "examples" / "point_mass.toml"
GAINS = ["--kp", "400", "--kd", "60", "--kf", "1", "--ki", "5"]

runner = CliRunner()


@pytest.fixture(scope="module")
def bad_field(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The point-mass example with a negative force set point (task.force)."""
    text = POINT.read_text(encoding="utf-8")
    assert "\nforce = 5.0\n" in text
    path = tmp_path_factory.mktemp("json-errors") / "bad_force.toml"
    path.write_text(text.replace("\nforce = 5.0\n", "\nforce = -5.0\n"), encoding="utf-8")
    return path


def _error_doc(args: list[str], command: str, code: int = 2) -> dict:
    """The error document printed on stdout, checked against the stderr line and the schema."""
    r = runner.invoke(app, [*args, "--json"])
    assert r.exit_code == code, r.output
    assert "Traceback" not in r.output
    doc = json.loads(r.stdout)  # one object, nothing else on stdout
    assert set(doc) == {"error", "exit_code", "warnings"}
    assert doc["exit_code"] == code
    err = doc["error"]
    assert err["kind"] in {str(k) for k in ErrorKind}
    # the human message is still on stderr, the same words
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("error: ")]
    assert lines == [f"error: {err['message']}"], r.stderr
    schema = json.loads(schema_path(command).read_text(encoding="utf-8"))
    jsonschema.validate(doc, schema, cls=jsonschema.Draft202012Validator)
    return doc


def _problem_args(command: str, path: Path) -> list[str]:
    # export needs its format and (new) output folder before it reads the problem
    export = ["export", str(path), "--format", "json", "--out", str(path.parent / "exported")]
    return {"derive": ["derive", str(path)], "export": export}.get(command, [command, str(path)])


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_missing_problem_file_is_a_json_error(command: str, tmp_path: Path) -> None:
    missing = tmp_path / "missing.toml"
    doc = _error_doc(_problem_args(command, missing), command)
    err = doc["error"]
    if command == "derive":  # derive takes no problem: the path is an extra argument
        assert err["kind"] == "usage" and str(missing) in err["message"]
        return
    assert err["kind"] == "input"
    assert err["field"] == "problem" and err["file"] == str(missing)
    assert "not found" in err["message"]


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_bad_field_is_a_json_error_naming_it_and_its_file(command: str, bad_field: Path) -> None:
    if command == "derive":  # no problem file: its bad input is an unknown option
        err = _error_doc(["derive", "--rebuilt"], command)["error"]
        assert err["kind"] == "usage" and err["field"] == "--rebuilt"
        return
    err = _error_doc(_problem_args(command, bad_field), command)["error"]
    assert err["kind"] == "input"
    assert err["field"] == "task.force" and err["file"] == str(bad_field)
    assert err["message"].startswith("task.force: must be >= 0 N")


#: A bad flag value of each command: (arguments, kind, field).
BAD_FLAGS = {
    "validate": (["validate", str(POINT), "--quiet=yes"], "usage", "--quiet"),
    "derive": (["derive", "--latex=yes"], "usage", "--latex"),
    "bounds": (["bounds", "--robot", "point", "--dof", "5"], "input", "--dof"),
    "bounds-parse": (["bounds", "--samples", "abc"], "usage", "--samples"),
    "check": (["check", str(POINT), *GAINS[:-1], "-1"], "input", "--ki"),
    "check-parse": (["check", str(POINT), "--kp", "abc"], "usage", "--kp"),
    "tune": (["tune", str(POINT), "--solver", "NOPE"], "input", "--solver"),
    "repair": (["repair", str(POINT), "--kp", "-1", *GAINS[2:]], "input", "--kp"),
    "envelope": (["envelope", str(POINT), *GAINS, "--integral", "clamped"], "input", "--integral"),
    "simulate": (["simulate", str(POINT), *GAINS, "--duration", "-1"], "input", "--duration"),
    "simulate-parse": (["simulate", str(POINT), *GAINS, "--seed", "-1"], "usage", "--seed"),
    "campaign": (["campaign", str(POINT), *GAINS, "--runs", "0"], "usage", "--runs"),
    "export": (["export", str(POINT), "--format", "nope", "--out", "unused"], "input", "--format"),
    "export-period": (["export", str(POINT), "--format", "c", "--out", "unused-folder", "--sample-period", "-1"],
                      "input", "--sample-period"),
}


def test_every_command_has_a_bad_flag_case() -> None:
    assert {case.split("-")[0] for case in BAD_FLAGS} == set(COMMANDS)


@pytest.mark.parametrize("case", sorted(BAD_FLAGS))
def test_a_bad_flag_value_is_a_json_error_naming_the_flag(case: str) -> None:
    args, kind, field = BAD_FLAGS[case]
    err = _error_doc(args, case.split("-")[0])["error"]
    assert (err["kind"], err["field"], err["file"]) == (kind, field, None)
    assert field in err["message"]


def test_without_json_stdout_stays_empty_on_an_error(bad_field: Path) -> None:
    r = runner.invoke(app, ["check", str(bad_field)])
    assert r.exit_code == 2 and r.stdout == ""
    assert r.stderr.startswith("error: task.force:")
    r = runner.invoke(app, ["check", str(POINT), "--kp", "abc"])
    assert r.exit_code == 2 and r.stdout == ""


def test_json_after_an_end_of_options_marker_is_not_the_flag() -> None:
    """``--`` ends the options: a ``--json`` after it is an operand, not the flag."""
    r = runner.invoke(app, ["check", "--kp", "abc", "--", "--json"])
    assert r.exit_code == 2 and r.stdout == ""


def test_infeasible_requirements_print_the_error_document_with_exit_1(tmp_path: Path) -> None:
    """No gains within the limits: exit 1 (not met, not bad input) with kind ``infeasible``."""
    text = POINT.read_text(encoding="utf-8")
    tight = tmp_path / "tight.toml"
    tight.write_text(text.replace("ki = { min = 0.5, max = 50.0 }", "ki = { min = 45.0, max = 50.0 }")
                     .replace("kd = { min = 5.0, max = 400.0 }", "kd = { min = 5.0, max = 6.0 }"), encoding="utf-8")
    err = _error_doc(["tune", str(tight), "--quiet"], "tune", code=1)["error"]
    assert err["kind"] == "infeasible" and "Relax one of" in err["message"]


def test_a_proof_out_of_budget_keeps_its_one_document() -> None:
    """Exit 3 of ``bounds --proof`` prints its partial bounds, and no error document after them."""
    r = runner.invoke(app, ["bounds", "--proof", "--robot", "point", "--workspace", "0.3:0.31,0:0.01,0.1:0.11",
                            "--time-limit", "1", "--max-boxes", "1", "--tol", "0.001", "--quiet", "--json"])
    assert r.exit_code == 3, r.output
    doc = json.loads(r.stdout)  # would fail with "Extra data" on a second document
    assert doc["complete"] is False and "exit_code" not in doc
    assert r.stderr.count("error: ") == 1


def test_a_not_certified_check_keeps_its_document() -> None:
    r = runner.invoke(app, ["check", str(POINT), "--kp", "4000", "--kd", "5", "--kf", "1", "--ki", "5", "--json"])
    assert r.exit_code == 1
    doc = json.loads(r.stdout)
    assert doc["certified"] is False and "error" not in doc


def _toy(exc: BaseException) -> typer.Typer:
    """A one-command app whose body raises ``exc`` under :func:`guarded`."""
    toy = typer.Typer(add_completion=False, pretty_exceptions_enable=False)

    @toy.command()
    @guarded
    def run(as_json: bool = typer.Option(False, "--json")) -> None:  # noqa: ARG001 - read from the context
        import warnings

        warnings.warn("a warning before the error", UserWarning, stacklevel=1)
        raise exc

    return toy


@pytest.mark.parametrize(
    ("exc", "code", "kind", "file"),
    [
        (OSError(13, "Permission denied", "/no/such/place.csv"), 2, "file", "/no/such/place.csv"),
        (FloatingPointError("overflow"), 1, "numerical", None),
    ],
    ids=["file", "numerical"],
)
def test_the_other_endings_of_guarded_are_error_documents(exc: BaseException, code: int, kind: str,
                                                          file: str | None) -> None:
    r = runner.invoke(_toy(exc), ["--json"])
    assert r.exit_code == code, r.output
    doc = json.loads(r.stdout)
    jsonschema.validate(doc, error_schema(), cls=jsonschema.Draft202012Validator)
    assert doc["error"]["kind"] == kind and doc["error"]["file"] == file
    assert doc["warnings"] == ["a warning before the error (UserWarning)."]
    assert r.stderr.count("error: ") == 1 and "warning: a warning before the error" in r.stderr
    r = runner.invoke(_toy(exc), [])
    assert r.exit_code == code and r.stdout == ""


def test_the_schemas_refuse_a_malformed_error_document() -> None:
    good = {"error": {"kind": "input", "message": "x", "field": None, "file": None}, "exit_code": 2,
            "warnings": []}
    schema = json.loads(schema_path("check").read_text(encoding="utf-8"))
    jsonschema.validate(good, schema, cls=jsonschema.Draft202012Validator)
    for bad in ({**good, "exit_code": 0},
                {**good, "error": {**good["error"], "kind": "oops"}},
                {**good, "error": {k: v for k, v in good["error"].items() if k != "message"}},
                {**good, "certified": True},
                {k: v for k, v in good.items() if k != "warnings"}):
        with pytest.raises(jsonschema.ValidationError):
            jsonschema.validate(bad, schema, cls=jsonschema.Draft202012Validator)


def test_ctrl_c_with_json_prints_the_interrupted_document(monkeypatch: pytest.MonkeyPatch) -> None:
    """A Ctrl-C during ``check --json`` (raised inside the library's check): exit 130, the one
    ``error: interrupted.`` line on stderr, and on stdout the error document of kind
    ``interrupted``, valid against the command's schema; without ``--json`` stdout stays empty."""
    import lyapforce.analysis.conditions as cond

    def interrupted(*_a: object, **_k: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(cond, "check", interrupted)
    args = ["check", *GAINS, "--lambda-max", "31.6", "--phi", "16.7", "--k-min", "1e3", "--k-max", "1e4"]
    doc = _error_doc(args, "check", code=130)
    assert doc["error"]["kind"] == str(ErrorKind.INTERRUPTED) == "interrupted"
    assert doc["error"]["message"] == "interrupted." and doc["error"]["field"] is None
    r = runner.invoke(app, args)
    assert r.exit_code == 130 and r.stdout == "" and r.stderr == "error: interrupted.\n"
