"""The ranges a problem file admits are stated once (field metadata) and enforced, shipped and
documented from there: the loader, the JSON schema and the problem-file reference agree."""

from __future__ import annotations

import copy
import json
import math
import sys
from pathlib import Path

import pytest

from lyapforce.errors import SpecError
from lyapforce.spec import (
    MAGNITUDE_MAX,
    problem_fields,
    problem_from_dict,
    problem_json_schema,
    problem_schema_path,
)

ROOT = Path(__file__).resolve().parents[1]

#: A valid problem with every table present, so that each key can be set on its own.
BASE = {
    "bounds": {"lambda_max": 10.0, "phi": 1.0},
    "gains": {"kp": 2000.0, "kd": 200.0, "kf": 1.0, "ki": 5.0},
    "robot": {}, "workspace": {}, "environment": {}, "task": {}, "limits": {}, "design": {},
    "simulation": {}, "sensor": {}, "controller": {},
}

#: Keys tied to another by a cross-field rule; the companions are set with them so that only
#: the key's own range decides (k_min <= k <= k_max; max_force > task.force; min <= max).
COMPANIONS = {
    ("environment", "stiffness_max"): [("environment", "stiffness")],
    ("environment", "stiffness"): [("environment", "stiffness_min"), ("environment", "stiffness_max")],
}


def _ranged_keys() -> list[tuple[str, str, str, float, bool]]:
    """(table, key, keyword, limit, integer) for every range limit of the schema but ±MAGNITUDE_MAX."""
    schema = problem_json_schema()
    out = []
    for table, tschema in schema["properties"].items():
        for key, entry in tschema.get("properties", {}).items():
            if table == "limits":
                for end, sub in entry["oneOf"][0]["properties"].items():
                    out += [(table, f"{key}.{end}", kw, sub[kw], False) for kw in ("minimum", "exclusiveMinimum")
                            if kw in sub]
                continue
            for kw in ("minimum", "exclusiveMinimum", "maximum"):
                if kw in entry and abs(entry[kw]) != MAGNITUDE_MAX:
                    out.append((table, key, kw, entry[kw], entry["type"] == "integer"))
    return out


RANGED = _ranged_keys()


def _doc_with(table: str, key: str, value: float, *, companions: bool = True) -> dict:
    doc = copy.deepcopy(BASE)
    if table == "limits":
        gain, end = key.split(".")
        doc["limits"][gain] = {"min": value, "max": max(value, 1.0)} if end == "min" else {"min": 0.0, "max": value}
        return doc
    doc[table][key] = value
    for t, k in COMPANIONS.get((table, key), []) if companions else []:
        doc[t][k] = value
    if (table, key) == ("design", "max_force"):
        doc["task"]["force"] = 0.0  # max_force must exceed the desired force
    if table == "workspace" and key in ("length_scale",):
        # a 6-DOF key needs a 6-DOF problem: six joints, bounds from the pose box, continuous time
        doc["robot"]["dof"] = 6
        doc.pop("bounds")
        doc["simulation"]["sample_period"] = 0.0
    return doc


def _outside_inside(kw: str, limit: float, integer: bool) -> tuple[list[float], float]:
    if integer:
        return ([limit - 1] if kw == "minimum" else [limit + 1]), limit
    if kw == "exclusiveMinimum":
        return [limit, math.nextafter(limit, -math.inf)], math.nextafter(limit, math.inf)
    if kw == "minimum":
        return [math.nextafter(limit, -math.inf)], limit
    return [math.nextafter(limit, math.inf)], limit


def test_every_positive_quantity_has_a_range():
    """The audit's cases: the schema says > 0 for λ_M, Φ >= 0, stiffness, duration ..."""
    by = {(t, k): (kw, lim) for t, k, kw, lim, _ in RANGED}
    for key in [("bounds", "lambda_max"), ("environment", "stiffness"), ("simulation", "duration"),
                ("workspace", "e_max"), ("gains", "kp"), ("gains", "ki"), ("design", "rho")]:
        assert by[key] == ("exclusiveMinimum", 0.0), key
    assert by[("bounds", "phi")] == ("minimum", 0.0)
    assert by[("design", "robustness_min")] == ("minimum", 1.0)
    order = [(kw, lim) for t, k, kw, lim, _ in RANGED if (t, k) == ("sensor", "filter_order")]
    assert order == [("minimum", 1), ("maximum", 2)]
    assert len(RANGED) >= 30


@pytest.mark.parametrize(("table", "key", "kw", "limit", "integer"), RANGED,
                         ids=[f"{t}.{k}-{kw}" for t, k, kw, _, _ in RANGED])
def test_a_value_just_outside_the_range_is_refused_and_just_inside_accepted(table, key, kw, limit, integer):
    outside, inside = _outside_inside(kw, limit, integer)
    for value in outside:
        with pytest.raises(SpecError) as err:
            problem_from_dict(_doc_with(table, key, value, companions=False))
        assert err.value.field == f"{table}.{key}", (value, str(err.value))
    problem_from_dict(_doc_with(table, key, inside))  # accepted


def test_the_refusal_states_the_range_the_schema_ships():
    with pytest.raises(SpecError, match=r"bounds\.lambda_max: must be > 0 kg, got -1\.0"):
        problem_from_dict(_doc_with("bounds", "lambda_max", -1.0))
    with pytest.raises(SpecError, match=r"must be >= 1 \(1 means no margin\)"):
        problem_from_dict(_doc_with("design", "robustness_min", 0.5))


def test_the_shipped_schema_is_the_generated_one():
    shipped = json.loads(problem_schema_path().read_text(encoding="utf-8"))
    assert shipped == json.loads(json.dumps(problem_json_schema()))


def test_field_info_carries_the_range_of_the_field():
    infos = {(i.table, i.name): i for t in problem_fields().values() for i in t}
    rng = infos[("bounds", "lambda_max")].range
    assert rng is not None and rng.minimum == 0.0 and rng.exclusive
    assert infos[("robot", "name")].range is None


def test_the_problem_file_reference_shows_each_range():
    pytest.importorskip("numpydoc")
    sys.path.insert(0, str(ROOT / "docs" / "_ext"))
    import lyapforce_docs

    rows = {(t["title"].strip("[]"), r["key"]): r for t in lyapforce_docs.problem_file_tables() for r in t["rows"]}
    for table, key, kw, limit, _ in RANGED:
        if table == "limits":
            text = rows[("limits", key.split(".")[0])]["range"]
            end = key.split(".")[1]
            assert f"{end} {'>' if kw == 'exclusiveMinimum' else '>='} {limit:g}" in text, (key, text)
            continue
        text = rows[(table, key)]["range"]
        want = {"exclusiveMinimum": f"> {limit:g}", "minimum": f"{limit:g}", "maximum": f"{limit:g}"}[kw]
        assert want in text, (table, key, text)
    assert rows[("bounds", "lambda_max")]["range"] == "> 0"
