"""Every ``--json`` output has a shipped JSON Schema, and what each command prints is valid against it.

The schemas are generated from the result types (:mod:`lyapforce.export.command_schemas`) and
shipped in ``lyapforce/data/commands``; these tests run each command on cheap inputs (the
point-mass example, short runs, ``--quiet``), validate what a user reads on stdout, and check
that a schema refuses a document with a required key removed.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import jsonschema
import pytest
import typer
from typer.testing import CliRunner

from lyapforce.cli import app
from lyapforce.export.command_schemas import COMMANDS, command_schema, schema_path

ROOT = Path(__file__).resolve().parents[1]
POINT = str(ROOT / "examples" / "point_mass.toml")
UR5_6DOF = str(ROOT / "examples" / "ur5_6dof.toml")
UR5_SENSOR = str(ROOT / "examples" / "ur5_sensor.toml")
GAINS = ["--kp", "400", "--kd", "60", "--kf", "1", "--ki", "5"]
GAINS6 = ["--kp", "5000", "--kd", "500", "--kf", "0", "--ki", "4"]
BOX6 = ["--robot", "ur5", "--dof", "6", "--workspace", "0.38:0.46,-0.05:0.05,0.12:0.18",
        "--reference-orientation", "3.141592653589793,0,0", "--orientation-box",
        "-0.05:0.05,-0.05:0.05,-0.05:0.05", "--length-scale", "0.1", "--e-max", "0.02", "--samples", "8",
        "--no-refine", "--branch", "left_up_noflip"]
PROOF = ["bounds", "--proof", "--robot", "point", "--workspace", "0.3:0.31,0:0.01,0.1:0.11", "--time-limit", "1"]

runner = CliRunner()


def _shipped(command: str) -> dict:
    return json.loads(schema_path(command).read_text(encoding="utf-8"))


def _printed(args: list[str], exit_code: int = 0) -> dict:
    """The JSON document a user reads on stdout."""
    r = runner.invoke(app, [*args, "--json"])
    assert r.exit_code == exit_code, r.output
    return json.loads(r.stdout)


def _valid(doc: dict, command: str) -> None:
    jsonschema.validate(doc, _shipped(command), cls=jsonschema.Draft202012Validator)


def test_every_command_with_json_has_a_schema() -> None:
    """A command that gains ``--json`` without a schema fails here (and one that loses it too)."""
    group = typer.main.get_command(app)
    assert len(group.commands) >= 10  # type: ignore[attr-defined]
    with_json = {name for name, cmd in group.commands.items()  # type: ignore[attr-defined]
                 if any("--json" in p.opts for p in cmd.params)}
    assert with_json == set(COMMANDS)


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_shipped_schema_is_the_generated_one(command: str) -> None:
    shipped = _shipped(command)
    assert shipped == json.loads(json.dumps(command_schema(command), ensure_ascii=False)), (
        f"{schema_path(command).relative_to(ROOT)} is stale: run `python -m lyapforce.export.command_schemas`"
    )
    jsonschema.Draft202012Validator.check_schema(shipped)
    assert shipped["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert shipped["$id"].endswith(f"/commands/{command}.schema.json")
    assert f"lyapforce {command} --json" in shipped["description"]


CASES = {
    "validate": (["validate", POINT], 0),
    "derive": (["derive"], 0),
    "bounds": (["bounds", "--robot", "point", "--samples", "16", "--quiet"], 0),
    "bounds-6dof": ([*["bounds"], *BOX6, "--quiet"], 0),
    "bounds-proof": ([*PROOF, "--max-boxes", "20", "--tol", "0.5", "--quiet"], 0),
    "bounds-proof-incomplete": ([*PROOF, "--max-boxes", "1", "--tol", "0.001", "--quiet"], 3),
    "check": (["check", POINT, *GAINS], 0),
    "check-not-certified": (["check", POINT, "--kp", "4000", "--kd", "5", "--kf", "1", "--ki", "5"], 1),
    # (41)-(43) hold, the digital loop at T (filter and delay in it) does not: exit 1, certified true
    "check-digital-violated": (["check", UR5_SENSOR, "--kp", "5000", "--kd", "500", "--kf", "5", "--ki", "40"], 1),
    "tune": (["tune", POINT, "--quiet"], 0),
    "repair": (["repair", POINT, "--kp", "4000", "--kd", "5", "--kf", "1", "--ki", "5"], 0),
    "envelope": (["envelope", POINT, *GAINS, "--no-confirm", "--quiet"], 0),
    # a variant other than the printed integral: the comparison case, with its runs at the set-point speed
    "envelope-comparison": (["envelope", "{CLAMPED}", *GAINS, "--no-confirm", "--quiet"], 0),
    "simulate": (["simulate", POINT, *GAINS, "--duration", "0.2", "--quiet"], 0),
    "campaign": (["campaign", POINT, *GAINS, "--runs", "2", "--workers", "0", "--duration", "0.2", "--quiet"], 0),
    "export": (["export", POINT, "--format", "python", "--sample-period", "0.001", "--out", "{OUT}", "--quiet"], 0),
}


@pytest.fixture(scope="module")
def printed(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict]:
    """Each case's document, printed once for the tests below."""
    clamped = tmp_path_factory.mktemp("schemas") / "clamped.toml"
    clamped.write_text(Path(POINT).read_text(encoding="utf-8")
                       + '\n[controller]\nintegral = "clamped"\nintegral_limit = 3.0\n', encoding="utf-8")
    out = tmp_path_factory.mktemp("schemas") / "exported"
    return {case: _printed([a.replace("{CLAMPED}", str(clamped)).replace("{OUT}", str(out)) for a in args], code)
            for case, (args, code) in CASES.items()}


@pytest.mark.parametrize("case", sorted(CASES))
def test_printed_document_is_valid_against_its_schema(case: str, printed: dict[str, dict]) -> None:
    _valid(printed[case], case.split("-")[0])


def test_the_cases_print_what_they_are_for(printed: dict[str, dict]) -> None:
    """The cases cover the documents' shapes: each would pass the test above for the wrong reason otherwise."""
    assert printed["check"]["certified"] is True and "repair_command" not in printed["check"]
    assert printed["check-not-certified"]["certified"] is False
    assert printed["check-not-certified"]["repair_command"].startswith("lyapforce repair")
    # one meaning of `certified` (as the exported parameter set): (41)-(43) hold, the loop at T does not
    assert printed["check-digital-violated"]["theorem_certified"] is True
    assert printed["check-digital-violated"]["certified"] is False
    assert printed["check"]["theorem_certified"] is True
    assert printed["check-digital-violated"]["sample_period_status"] == "violated"
    assert printed["check-digital-violated"]["sampled"]["stable"] is False
    assert printed["bounds-proof"]["complete"] is True and "error" not in printed["bounds-proof"]
    assert printed["bounds-proof-incomplete"]["complete"] is False and printed["bounds-proof-incomplete"]["error"]
    assert printed["bounds-6dof"]["coordinates"] is not None and printed["bounds"]["coordinates"] is None
    assert printed["simulate"]["metrics"] and len(printed["campaign"]["runs"]) == 2
    assert printed["envelope"]["comparison"] is None
    assert printed["envelope-comparison"]["comparison"]["integral"] == "always"
    # export --json names each file it wrote with the hash of what is on disk
    (f,) = printed["export"]["files"]
    data = Path(f["path"]).read_bytes()
    assert Path(f["path"]).name == "lyapforce_controller.py" and f["bytes"] == len(data)
    assert f["sha256"] == hashlib.sha256(data).hexdigest()
    assert printed["export"]["certified"] is True and printed["export"]["sample_period"] == 0.001


@pytest.mark.parametrize("case", sorted(CASES))
def test_schema_refuses_a_document_without_a_required_key(case: str, printed: dict[str, dict]) -> None:
    doc, command = printed[case], case.split("-")[0]
    schema = _shipped(command)["else"]  # the command's own document (`then`: the error document)
    branches = schema.get("anyOf", [schema])
    required = set.intersection(*(set(b["required"]) for b in branches))
    for key in sorted(required)[:3]:
        bad = {k: v for k, v in doc.items() if k != key}
        with pytest.raises(jsonschema.ValidationError):
            _valid(bad, command)
    bad = {k: v for k, v in doc.items() if k != "certified"} if "certified" in doc else None
    if bad is not None:
        with pytest.raises(jsonschema.ValidationError):
            _valid(bad, command)


def test_schema_refuses_a_wrong_type_and_the_conditional_keys(printed: dict[str, dict]) -> None:
    """A wrong type is refused, and so are the keys a state requires: a failed check without its
    repair command, an incomplete proof without the reason."""
    with pytest.raises(jsonschema.ValidationError, match="'yes' is not of type 'boolean'"):
        _valid({**printed["tune"], "certified": "yes"}, "tune")
    with pytest.raises(jsonschema.ValidationError):  # one of two shapes: neither takes it
        _valid({**printed["simulate"], "certified": "yes"}, "simulate")
    failed = {k: v for k, v in printed["check-not-certified"].items() if k != "repair_command"}
    with pytest.raises(jsonschema.ValidationError, match="repair_command"):
        _valid(failed, "check")
    partial = {k: v for k, v in printed["bounds-proof-incomplete"].items() if k != "error"}
    with pytest.raises(jsonschema.ValidationError):
        _valid(partial, "bounds")
    with pytest.raises(jsonschema.ValidationError, match="gains"):
        _valid({**printed["tune"], "gains": {"kp": 1.0}}, "tune")


CASES6 = {
    "check": ["check", UR5_6DOF, *GAINS6],
    "repair": ["repair", UR5_6DOF, "--kp", "5000", "--kd", "5", "--kf", "0", "--ki", "4"],
    "envelope": ["envelope", UR5_6DOF, *GAINS6, "--no-confirm", "--quiet"],
    "simulate": ["simulate", UR5_6DOF, *GAINS6, "--duration", "0.2", "--quiet"],
    "campaign": ["campaign", UR5_6DOF, *GAINS6, "--runs", "2", "--workers", "0", "--duration", "0.2", "--quiet"],
}


@pytest.mark.slow  # the example's 6-DOF bounds (about 8 s once, then cached)
@pytest.mark.parametrize("command", sorted(CASES6))
def test_six_dof_documents_are_valid_against_the_same_schemas(command: str) -> None:
    doc = _printed(CASES6[command])
    _valid(doc, command)
    six = doc.get("six_dof") or doc["bounds"].get("coordinates")
    assert six is not None  # the 6-DOF shape, not the 3-coordinate one
    with pytest.raises(jsonschema.ValidationError):
        _valid({k: v for k, v in doc.items() if k != "gains"}, command)


@pytest.mark.slow  # a proof over a 2 mm × ±0.5 mrad pose box on one branch (about 20 s)
def test_six_dof_proof_document_is_valid_against_the_bounds_schema() -> None:
    """``bounds --dof 6 --proof --json`` writes the pose convention as ``coordinates`` (an object,
    as the sampled 6-DOF result) and the searched space as ``search_coordinates``: the bounds
    schema takes that shape, and still refuses it without ``complete``."""
    doc = _printed(["bounds", "--robot", "ur5", "--dof", "6",
                    "--workspace", "0.399:0.401,-0.001:0.001,0.149:0.151",
                    "--reference-orientation", "3.141592653589793,0,0",
                    "--orientation-box=-0.0005:0.0005,-0.0005:0.0005,-0.0005:0.0005",
                    "--length-scale", "0.1", "--branch", "left_up_noflip", "--proof", "--tol", "0.9",
                    "--time-limit", "120", "--quiet"])
    assert isinstance(doc["coordinates"], dict) and doc["search_coordinates"] == "joint"
    assert doc["complete"] is True
    _valid(doc, "bounds")
    with pytest.raises(jsonschema.ValidationError):
        _valid({k: v for k, v in doc.items() if k != "complete"}, "bounds")


@pytest.mark.slow  # the example's 6-DOF bounds (about 8 s once, then cached)
def test_one_reader_reads_the_3_and_6_dof_simulate_documents(printed: dict[str, dict]) -> None:
    """The run's fields sit at the top level of both ``simulate --json`` documents, with ``dof``:
    a script reading ``metrics``, ``engine``, ``x_final``, ``f_final`` needs no branch on the arm
    (the 6-DOF document keeps its ``summary`` too, the same values)."""
    six = _printed(CASES6["simulate"])
    for doc, dof in ((printed["simulate"], 3), (six, 6)):
        assert doc["dof"] == dof
        assert doc["engine"] in ("compiled", "python")
        assert len(doc["x_final"]) == dof and len(doc["f_final"]) == dof
        assert doc["metrics"]["peak_force"] > 0
    assert {k: six[k] for k in six["summary"]} == six["summary"]


@pytest.mark.parametrize("example", ["point_mass.toml", "ur5_6dof.toml"])
def test_tune_json_says_whether_the_guaranteed_region_is_empty(example):
    """New-user trial: the 6-DOF examples' region of V (29) is empty (only the text said so);
    `tune --json` now carries the region, and ``empty`` agrees with its numbers on both sides."""
    doc = _printed(["tune", str(Path(POINT).parent / example), "--quiet"])
    _valid(doc, "tune")
    r = doc["guaranteed_region"]
    assert r is not None and r["e_max"] > 0
    if example == "ur5_6dof.toml":  # e_max = 0.01 m: the integral state alone is above c*
        assert r["empty"] is True and r["rest_value"] >= r["level"] and r["guaranteed_error"] == 0.0
    else:
        assert r["empty"] is False and r["rest_value"] < r["level"] and r["guaranteed_error"] > 0.0
