"""The JSON Schemas of the commands' ``--json`` outputs, derived from the result types.

One schema per command that prints ``--json`` (:data:`COMMANDS`), each a draft 2020-12 schema
with its ``$id``, built from the dataclasses whose :func:`lyapforce.spec.to_dict` the document
holds (:mod:`lyapforce.export.schema`) and the keys :mod:`lyapforce.export.design_json` adds
(``derive``'s document, the derivation's sympy strings, is described key by key). Each schema
also takes the one error document every such command prints instead when it ends without its
answer (:func:`error_schema`: ``if`` the document has an ``error`` object, ``then`` that shape,
``else`` the command's own). They are shipped as ``lyapforce/data/commands/COMMAND.schema.json`` (:func:`schema_path`);
``python -m lyapforce.export.command_schemas`` regenerates them, and a test fails until the
shipped files equal this module's output.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from lyapforce.export.schema import (
    DRAFT,
    NUMBER,
    dataclass_schema,
    nullable,
    obj,
    scope_schema,
    six_dof_schema,
    with_properties,
)

__all__ = ["COMMANDS", "SCHEMA_DIR", "ERROR_TEXT", "command_schema", "error_schema", "schema_path",
           "write_command_schemas", "main"]

#: Where the shipped schemas live: one ``COMMAND.schema.json`` per command.
SCHEMA_DIR = Path(__file__).resolve().parents[1] / "data" / "commands"

_STRINGS = {"type": "array", "items": {"type": "string"}}
_PAIR = {"type": "array", "items": NUMBER, "minItems": 2, "maxItems": 2}
_EXTREMES = ("lambda_min", "lambda_max", "phi", "sigma_min_J")


def _enum(values: Any) -> dict[str, Any]:
    return {"enum": [str(v) for v in values]}


def _bounds_block(*, full: bool = True) -> dict[str, Any]:
    """The ``bounds`` block of check/tune/simulate/campaign (``full``) or of repair: λ_m, λ_M, Φ with
    their source and kind (``full``: also ``proven``, the branches and each extreme's branch)."""
    from lyapforce.spec import PlantBounds
    from lyapforce.status import BoundsKind

    extra: dict[str, Any] = {"kind": _enum(BoundsKind), "coordinates": {"type": "object"}}
    if full:
        extra.update(proven={"type": "boolean"}, branches=_STRINGS,
                     extreme_branches=obj({k: {"type": ["string", "null"]} for k in _EXTREMES}),
                     error_ball_outside={"type": ["string", "null"],
                                         "description": "why the theorem's error ball around the task's "
                                                        "equilibrium leaves the box the bounds cover; null "
                                                        "when it does not"})
    return with_properties(dataclass_schema(PlantBounds), optional=("coordinates", "error_ball_outside"),
                           **extra)


#: ``certified`` in every command's document: the meaning the exported parameter set gives it.
_CERTIFIED = {"type": "boolean", "description": (
    "the gains are certified for the controller that runs them: conditions (41)-(43) hold (see "
    "theorem_certified) and, for a digital controller (simulation.sample_period > 0), its loop at T is "
    "stable on the sampled-data scan (sample_period_status is not violated)")}
#: ``theorem_certified``: (41)-(43) alone, for continuous time.
_THEOREM_CERTIFIED = {"type": "boolean", "description": (
    "conditions (41)-(43) of the continuous-time theorem hold for these gains and bounds (the verdict "
    "of the certificate alone, whatever the digital loop does)")}


def _design() -> dict[str, Any]:
    """The provenance keys every design's document shares (:func:`~lyapforce.export.design_json.design_json`)."""
    from lyapforce.analysis.sampled import SampledVerdict
    from lyapforce.spec import Gains
    from lyapforce.status import GainSource, SamplePeriodStatus

    return with_properties(obj({
        "problem": {"type": "string"}, "bounds": _bounds_block(), "gains": dataclass_schema(Gains),
        "gain_source": _enum(GainSource), "gains_read_back": {"type": "boolean"}, "rho": NUMBER,
        "certified": _CERTIFIED, "theorem_certified": _THEOREM_CERTIFIED, "scope": scope_schema(),
        "sample_period_status": _enum(SamplePeriodStatus),
        "sampled": nullable(dataclass_schema(SampledVerdict)),
    }), optional=("six_dof",), six_dof=six_dof_schema())


def _merged(*schemas: dict[str, Any], optional: tuple[str, ...] = (), **extra: Any) -> dict[str, Any]:
    """One object with the properties of ``schemas`` (later ones win) and ``extra``."""
    props: dict[str, Any] = {}
    required: set[str] = set()
    for s in schemas:
        props.update(s["properties"])
        required |= set(s.get("required", ()))
    return with_properties({"properties": props, "required": sorted(required)}, optional=optional, **extra)


def _validate() -> dict[str, Any]:
    from lyapforce.spec import Problem

    return dataclass_schema(Problem)


def _derive() -> dict[str, Any]:
    text = {"type": "string"}
    condition = obj({"derived": text, "printed": text, "agrees": {"type": "boolean"}, "origin": text,
                     "derived_latex": text, "printed_latex": text,
                     "dimensionally_consistent": obj({"derived": {"type": "boolean"},
                                                      "printed": {"type": "boolean"}})})
    bound = {"type": "object", "additionalProperties": text}
    claim = obj({"name": text, "eqs": _STRINGS, "statement": text, "holds": {"type": "boolean"}, "residual": text})
    return obj({
        "equations": {"type": "array", "items": obj({
            "eq": text, "agrees": {"type": "boolean"}, "printed": text, "derived": text, "note": text,
            "assumption": {"type": ["string", "null"]}})},
        "conditions": obj({"41": condition, "42": condition, "43": condition,
                           "rho_window": obj({"lower": bound, "upper": bound, "text": text})}),
        "blocks": {"type": "object", "additionalProperties": text},
        "sdot_coefficient": text,
        "proofs": {"type": "array", "items": claim},
        "comparisons": {"type": "array", "items": claim},
        "all_proofs_hold": {"type": "boolean"},
        "seconds": NUMBER,
        "source": {"enum": ["shipped", "derived"]},
    })


def _bounds() -> dict[str, Any]:
    from lyapforce.plant.bounds import BoundsResult
    from lyapforce.plant.proof import ProvenBounds

    proven = dataclass_schema(ProvenBounds)
    # ProvenBounds.document: a 6-DOF result's ``pose`` is written as ``coordinates`` (the object
    # the sampled 6-DOF result has) and the searched space as ``search_coordinates``; a 3-DOF
    # result keeps ``coordinates`` as the searched space and has neither of the others
    proven = dict(proven, properties={k: v for k, v in proven["properties"].items() if k != "pose"},
                  required=[k for k in proven.get("required", ()) if k != "pose"])
    proven = with_properties(proven, optional=("search_coordinates",),
                             coordinates={"anyOf": [proven["properties"]["coordinates"], {"type": "object"}]},
                             search_coordinates=proven["properties"]["coordinates"])
    branch = with_properties(proven, name={"type": "string"}, lambda_min_bounded={"type": "boolean"})
    branch["properties"]["branches"] = {"type": "array"}
    proof = with_properties(proven, optional=("error",), branches={"type": "array", "items": branch},
                            lambda_min_bounded={"type": "boolean"}, complete={"type": "boolean"},
                            error={"type": "string"})
    proof["if"] = {"properties": {"complete": {"const": False}}}
    proof["then"] = {"required": ["error"]}
    # a proof whose budget ran out before any bound was proved (no_bounds_document)
    none_yet = {"type": "object", "required": ["complete", "bounds_proved", "error"],
                "properties": {"complete": {"const": False}, "bounds_proved": {"const": False},
                               "error": {"type": "string"}}, "additionalProperties": False}
    return {"anyOf": [dataclass_schema(BoundsResult), proof, none_yet]}


def _check() -> dict[str, Any]:
    from lyapforce.analysis.conditions import CheckResult
    from lyapforce.analysis.linear import LinearizedVerdict
    from lyapforce.analysis.sampled import SampledVerdict
    from lyapforce.status import SamplePeriodStatus

    schema = _merged(
        dataclass_schema(CheckResult), optional=("six_dof", "repair_command"),
        bounds=_bounds_block(), six_dof=six_dof_schema(), linearized=nullable(dataclass_schema(LinearizedVerdict)),
        scope=scope_schema(), robustness_rho=NUMBER, linearized_scope=nullable(scope_schema()),
        repair_command={"type": ["string", "null"]},
        sample_period_status=dict(_enum(SamplePeriodStatus), description=(
            "the digital loop at the problem's T (simulation.sample_period, with its [sensor] and computation "
            "delay), as tune --json states it: continuous when T = 0 (or no problem file); met or violated on "
            "the sampled-data scan. `theorem_certified` is the verdict of (41)-(43), for continuous time; "
            "`certified` is false and the command exits 1 when this is violated")),
        sampled=nullable(dataclass_schema(SampledVerdict)),
        certified=_CERTIFIED, theorem_certified=_THEOREM_CERTIFIED,
    )
    schema["if"] = {"properties": {"theorem_certified": {"const": False}}}
    schema["then"] = {"required": ["repair_command"]}
    return schema


def _requirement() -> dict[str, Any]:
    """``tune --json``'s ``requirement`` (:func:`~lyapforce.export.design_json.requirement_json`)."""
    from lyapforce.gains.requirement import EnvelopeRequirement
    from lyapforce.simulation.approach import ApproachLimit
    from lyapforce.status import EnvelopeStatus

    req, a = dataclass_schema(EnvelopeRequirement)["properties"], dataclass_schema(ApproachLimit)["properties"]
    return nullable(obj({
        "met": req["met"], "max_force": req["max_force"], "approach_speed": req["approach_speed"],
        "changed_limits": _STRINGS, "tries": req["tries"],
        "narrowed_limits": {"type": "object", "additionalProperties": obj({"min": NUMBER, "max": NUMBER})},
        "approach_speed_max": a["speed_max"], "approach_status": _enum(EnvelopeStatus),
        "peak_force": a["peak_force"], "impact_speed": a["impact_speed"], "failure": a["failure"],
        "integral": {"type": "string"},
    }))


def _tune() -> dict[str, Any]:
    from lyapforce.analysis.attraction import RegionOfAttraction
    from lyapforce.analysis.conditions import Margins
    from lyapforce.gains.synthesis import TuneResult
    from lyapforce.spec import GainLimits

    t = dataclass_schema(TuneResult)["properties"]
    region = nullable(with_properties(dataclass_schema(RegionOfAttraction), empty={"type": "boolean"}))
    return _merged(_design(), obj({
        "guaranteed_region": region,
        "decay_rate_scope": scope_schema(), "margins": dataclass_schema(Margins),
        "limits": dataclass_schema(GainLimits), "limits_used": dataclass_schema(GainLimits),
        "requirement": _requirement(),
        **{k: t[k] for k in ("force_rate", "force_rate_max", "decay_rate", "active_limits", "objective",
                             "robustness_required", "stats", "inaccurate", "check", "robust_check")},
    }))


def _repair() -> dict[str, Any]:
    from lyapforce.gains.synthesis import RepairResult

    return _merged(dataclass_schema(RepairResult), optional=("coordinates_text",),
                   distance_definition={"type": "string"}, bounds=_bounds_block(full=False),
                   coordinates_text={"type": "string"})


def _envelope() -> dict[str, Any]:
    from lyapforce.analysis.stiffness import SampledStiffnessLimit
    from lyapforce.gains.envelope import Envelope
    from lyapforce.gains.requirement import EnvelopeRequirement
    from lyapforce.simulation.approach import ApproachAtSpeed, ApproachCheck, ApproachLimit
    from lyapforce.spec import ControllerSpec, Gains, SensorSpec
    from lyapforce.status import EnvelopeStatus, GainSource

    e = dataclass_schema(Envelope)["properties"]
    text = {"type": "string"}
    requirement = dataclass_schema(EnvelopeRequirement)["properties"]
    return with_properties(obj({
        "k_max_continuous": NUMBER, "k_max_sampled": NUMBER, "approach_speed_max": NUMBER, "summary": text,
        "scope": scope_schema(k_scanned=obj({"approach": _PAIR, "k_max_sampled": _PAIR})),
        "gains": dataclass_schema(Gains), "lambda_min": NUMBER, "lambda_max": NUMBER, "stiffness_range": _PAIR,
        "sample_period": NUMBER, "sensor": dataclass_schema(SensorSpec), "controller": dataclass_schema(ControllerSpec),
        "k_max_sampled_detail": with_properties(dataclass_schema(SampledStiffnessLimit), status=_enum(EnvelopeStatus),
                                                scope=text, k_scanned=_PAIR),
        "digital_loop": {"type": ["object", "null"]},
        "comparison": nullable(obj({"integral": text, "approach_speed_max": NUMBER, "peak_force": NUMBER,
                                    "at_speed": nullable(dataclass_schema(ApproachAtSpeed)),
                                    "own_at_speed": nullable(dataclass_schema(ApproachAtSpeed)), "text": text})),
        "approach": with_properties(dataclass_schema(ApproachLimit), status=_enum(EnvelopeStatus), scope=text,
                                    method=text),
        "checks": {"type": "array", "items": dataclass_schema(ApproachCheck)},
        "integral_at_equilibrium": e["integral_at_equilibrium"],
        "impact_map": nullable(obj({"stiffness": {"type": "array"}, "speed": {"type": "array"},
                                    "peak_force": {"type": "array"}, "lost_contact": {"type": "array"},
                                    "f_dn": NUMBER, "beta": NUMBER})),
        "notes": _STRINGS,
        "requirement": nullable(obj({k: requirement[k] for k in ("met", "max_force", "approach_speed", "tries")}
                                    | {"changed_limits": _STRINGS})),
        "gain_source": _enum(GainSource), "certified": _CERTIFIED, "theorem_certified": _THEOREM_CERTIFIED,
    }), optional=("six_dof",), six_dof=six_dof_schema())


def _simulate() -> dict[str, Any]:
    from lyapforce.export.report_json import arm6_summary_schema
    from lyapforce.simulation.simulate import SimulationSummary

    three = _merged(_design(), dataclass_schema(SimulationSummary), optional=("note",), note={"type": "string"},
                    dof={"const": 3})
    six = _merged(_design(), arm6_summary_schema(), optional=("note",), summary=arm6_summary_schema(),
                  dof={"const": 6}, coordinates_text={"type": "string"}, note={"type": "string"})
    return {"anyOf": [three, six]}


def _campaign() -> dict[str, Any]:
    from lyapforce.simulation.campaign import CampaignResult
    from lyapforce.simulation.campaign6 import Campaign6Result

    return {"anyOf": [_merged(_design(), dataclass_schema(CampaignResult)),
                      _merged(_design(), dataclass_schema(Campaign6Result))]}


def _export() -> dict[str, Any]:
    from lyapforce.export.controller import ExportSummary

    return dataclass_schema(ExportSummary)


#: Each command with ``--json``: (its schema's body, what the document is).
COMMANDS: dict[str, tuple[Callable[[], dict[str, Any]], str]] = {
    "validate": (_validate, "the problem as read, every default filled in (the problem file's own schema is "
                            "problem.schema.json)"),
    "derive": (_derive, "the symbolic rebuild of the paper's proof: equations printed vs derived, conditions "
                        "(41)-(43), the proof's blocks and checks"),
    "bounds": (_bounds, "the plant bounds λ_m, λ_M, Φ (kg) of an arm over a workspace box: the sampled estimate "
                        "(3 or 6 coordinates), or with --proof the proven bounds and whether the proof is complete"),
    "check": (_check, "the check of gains against conditions (41)-(43): verdict, ρ window, slacks, margins, "
                      "certificate, the linearised verdict and the scope of each"),
    "tune": (_tune, "the designed gains with their provenance, rates, margins, limits, solver statistics and "
                    "certificate checks"),
    "repair": (_repair, "the nearest certified gains, each change, and the checks before and after"),
    "envelope": (_envelope, "the stiffness and approach-speed limits of the gains with the problem's loop"),
    "simulate": (_simulate, "one closed-loop run: the gains' provenance and the run's settings and metrics "
                            "(a 6-DOF problem: the 6-joint run's summary)"),
    "campaign": (_campaign, "many runs over sampled uncertainty: the gains' provenance, every run and the summary"),
    "export": (_export, "the files written (path, SHA-256, size) and the exported gains' certificate and scope"),
}


def schema_path(command: str) -> Path:
    """The shipped schema of ``lyapforce COMMAND --json``.

    Parameters
    ----------
    command : str
        A key of :data:`COMMANDS`.

    Returns
    -------
    Path
    """
    return SCHEMA_DIR / f"{command}.schema.json"


def command_schema(command: str) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of ``lyapforce COMMAND --json``.

    Parameters
    ----------
    command : str
        A key of :data:`COMMANDS`.

    Returns
    -------
    dict
    """
    body, what = COMMANDS[command]
    doc = body() if command in _WITHOUT_WARNINGS else _with_warnings(body())
    return {
        "$schema": DRAFT,
        "$id": f"https://lyapforce.invalid/commands/{command}.schema.json",
        "title": f"lyapforce {command} --json",
        "description": f"Printed by `lyapforce {command} --json`: {what}. Generated from the result types by "
        "`python -m lyapforce.export.command_schemas`. Forces in N, lengths in m, inertias in kg, rates in 1/s; "
        "a float that is not finite is written as null."
        + ("" if command in _WITHOUT_WARNINGS else
           " `warnings`: each warning the command raised (a solver inaccurate, bounds not covering the ball, ...), "
           "once, as stderr prints it after `warning:`.")
        + f" {ERROR_TEXT}",
        # an error document (its `error` an object) is checked against the error's shape, any other
        # document against the command's own
        "if": {"required": ["error"], "properties": {"error": {"type": "object"}}},
        "then": error_schema(),
        "else": doc,
    }


#: What every command schema says of the error document.
ERROR_TEXT = ("When the command ends without its answer (bad input, exit code 2; no feasible gains or a "
              "numerical breakdown, 1; a budget out, 3) it prints instead the error document "
              "{\"error\": {\"kind\", \"message\", \"field\", \"file\"}, \"exit_code\", \"warnings\"} "
              "(`then` below; the command's own document is `else`), with the message stderr prints after "
              "`error:`.")


def error_schema() -> dict[str, Any]:
    """The error document every command with ``--json`` prints when it ends without its answer
    (:func:`lyapforce.cli._codes.error_document`).

    Returns
    -------
    dict
        A closed object schema: ``error`` (``kind``, ``message``, ``field``, ``file``),
        ``exit_code`` and ``warnings``.
    """
    from lyapforce.status import ErrorKind

    maybe = {"type": ["string", "null"]}
    error = obj({
        "kind": {"enum": [str(k) for k in ErrorKind],
                 "description": "; ".join(f"{k}: {k.meaning}" for k in ErrorKind) + "."},
        "message": {"type": "string", "description": "the message stderr prints after `error:`"},
        "field": dict(maybe, description="the flag (when a flag gave the value) or the problem-file field at "
                                         "fault, e.g. `--kp` or `gains.kp`; null when the error names neither"),
        "file": dict(maybe, description="the file the offending value came from, or that could not be read or "
                                        "written; null when none"),
    })
    doc = obj({"error": dict(error, additionalProperties=False),
               "exit_code": {"enum": [1, 2, 3, 130, 143],
                             "description": "the command's exit code (130: Ctrl-C, 143: SIGTERM)"},
               "warnings": _STRINGS})
    return dict(doc, additionalProperties=False)


#: Commands whose document is data to read back (the problem as read), without ``warnings``.
_WITHOUT_WARNINGS = ("validate",)


def _with_warnings(body: dict[str, Any]) -> dict[str, Any]:
    """``body`` (an object, or ``anyOf`` objects) with the required ``warnings`` list of
    :func:`lyapforce.cli._common.emit_json`."""
    if "anyOf" in body:
        return {**body, "anyOf": [_with_warnings(b) for b in body["anyOf"]]}
    return {**body, "properties": {**body["properties"], "warnings": {"type": "array", "items": {"type": "string"}}},
            "required": sorted({*body.get("required", ()), "warnings"})}


def write_command_schemas(folder: Path = SCHEMA_DIR) -> list[Path]:
    """Write every command's schema into ``folder`` (the shipped ``lyapforce/data/commands``).

    Run after changing a result type that a ``--json`` document contains; a test fails until
    the shipped files match the code.

    Parameters
    ----------
    folder : Path
        Target folder (default: :data:`SCHEMA_DIR`).

    Returns
    -------
    list of Path
    """
    from lyapforce.runtime.io import atomic_write_many

    texts = {Path(folder) / f"{c}.schema.json": json.dumps(command_schema(c), indent=2, ensure_ascii=False) + "\n"
             for c in COMMANDS}
    Path(folder).mkdir(parents=True, exist_ok=True)
    return atomic_write_many(texts)


def main() -> None:
    """``python -m lyapforce.export.command_schemas``: regenerate the shipped schemas."""
    for path in write_command_schemas():
        print(path)


if __name__ == "__main__":
    main()
