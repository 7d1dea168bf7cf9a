"""``--format json`` / ``--format yaml``: the exported parameter set, its JSON Schema, and its reader.

:func:`parameter_document` is the parameter set of a :class:`ControllerExport` with units and
descriptions, the scope, the lyapforce version and the problem's hash (and the problem itself,
so that ``lyapforce check FILE`` can judge the gains again: :func:`load_parameter_file`).
:func:`parameter_schema` is its JSON Schema, shipped as :data:`SCHEMA_PATH`.

Reading never evaluates anything: ``json.loads`` or ``yaml.safe_load``, then every field is
checked against its expected type, and the problem is rebuilt by the strict problem loader
(:func:`lyapforce.spec.problem_from_dict`) and must hash to the recorded SHA-256.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lyapforce.errors import SpecError
from lyapforce.export.controller import (
    SIGN_CONVENTION,
    STEP_CONVENTION,
    ControllerExport,
    header_lines,
    problem_hash,
)
from lyapforce.spec import Gains, Problem, problem_from_dict

__all__ = [
    "FORMAT_NAME", "FORMAT_VERSION", "SCHEMA_PATH", "PARAMETERS", "parameter_document",
    "parameter_schema", "write_parameter_schema", "json_text", "yaml_text", "ExportedParameters",
    "load_parameter_file", "parse_parameter_document",
]

#: The ``format`` key of an exported parameter file.
FORMAT_NAME = "lyapforce-controller-parameters"
#: Its layout version; bumped when a key changes meaning.
FORMAT_VERSION = "1"
#: The shipped JSON Schema of the parameter file.
SCHEMA_PATH = Path(__file__).resolve().parents[1] / "data" / "controller-parameters.schema.json"
#: Largest parameter file read, bytes.
MAX_FILE_BYTES = 1_000_000

#: Each exported parameter: name -> (unit, kind, description). Kinds: "number", "vector",
#: "integer", "text", "number-or-null", "boolean".
PARAMETERS: dict[str, tuple[str, str, str]] = {
    "kp": ("N/m", "number", "position gain k_P of (16)"),
    "kd": ("N s/m", "number", "damping gain k_D of (16)"),
    "kf": ("1", "number", "proportional force gain k_F of (16), dimensionless"),
    "ki": ("1/s", "number", "integral force gain k_I of (16)"),
    "sample_period": ("s", "number", "controller sample period T (zero-order hold); 0: continuous time"),
    "f_d": ("N", "vector", "force set point f_d = f_dn n, base axes, the force the arm exerts"),
    "f_dn": ("N", "number", "desired normal force f_dn"),
    "normal": ("1", "vector", "unit normal n of the plane, pointing into the environment"),
    "x_target": ("m", "vector", "position set point x_d, base axes"),
    "integral": ("", "text", "force integral variant: always, in_contact or clamped"),
    "integral_limit": ("N s", "number", "clamp of |w| (clamped); 0 when not clamped"),
    "contact_threshold": ("N", "number", "n.m above which the in_contact integral runs"),
    "approach_speed": ("m/s", "number", "speed of the set-point ramp from the start; 0: no ramp"),
    "sensor_filter": ("", "text", "digital: the filter runs in the controller; analog: the hardware's"),
    "sensor_cutoff_hz": ("Hz", "number-or-null", "cut-off of the force filter; null: no filter"),
    "sensor_filter_order": ("1", "integer", "order of the force filter, 1 or 2"),
    "sensor_damping": ("1", "number", "damping ratio of the second-order force filter"),
    "sensor_delay_samples": ("samples", "integer", "transport delay of the force signal"),
    "computation_delay": ("samples", "integer", "samples between measuring and applying u (the loop analysed)"),
    "delay_in_interface": ("", "boolean", "true: the robot's interface applies the computation delay; the "
                           "controller's step returns u at once"),
}


#: Parameters added to layout 1 after its first release, with the value a file without them
#: means (``delay_in_interface``: the exported step applied the computation delay itself).
_ADDED_LATER: dict[str, Any] = {"delay_in_interface": False}


def _values(ctrl: ControllerExport) -> dict[str, Any]:
    s = ctrl.sensor
    return {
        "kp": ctrl.kp, "kd": ctrl.kd, "kf": ctrl.kf, "ki": ctrl.ki, "sample_period": ctrl.sample_period,
        "f_d": list(ctrl.f_d), "f_dn": ctrl.f_dn, "normal": list(ctrl.normal),
        "x_target": list(ctrl.x_target), "integral": ctrl.integral.value, "integral_limit": ctrl.integral_limit,
        "contact_threshold": ctrl.contact_threshold, "approach_speed": ctrl.approach_speed,
        "sensor_filter": s.filter.value, "sensor_cutoff_hz": s.cutoff_hz, "sensor_filter_order": s.filter_order,
        "sensor_damping": s.damping, "sensor_delay_samples": s.delay_samples,
        "computation_delay": ctrl.computation_delay,
        "delay_in_interface": ctrl.delay_in_interface,
    }


def parameter_document(ctrl: ControllerExport) -> dict[str, Any]:
    """The exported parameter set as JSON-ready data (schema: :func:`parameter_schema`).

    Parameters
    ----------
    ctrl : ControllerExport

    Returns
    -------
    dict
        ``format``, ``format_version``, ``notice`` (the comment block's lines),
        ``sign_convention``, ``step_convention``, ``lyapforce_version``, ``problem_name``,
        ``problem_sha256``, ``certified`` (gains certified for this controller: the theorem and,
        at T, the sampled-data loop), ``theorem_certified`` (the verdict of ``lyapforce check``),
        ``forced``, ``verdict``, ``rho``, ``bounds``, ``scope``, ``m``, ``parameters`` (name ->
        ``{value, unit, description}``) and ``problem`` (the problem file as data).
    """
    values = _values(ctrl)
    return {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "notice": header_lines(ctrl),
        "sign_convention": SIGN_CONVENTION,
        "step_convention": STEP_CONVENTION,
        "lyapforce_version": ctrl.version,
        "problem_name": ctrl.problem_name,
        "problem_sha256": ctrl.problem_sha256,
        "certified": ctrl.certified,
        "theorem_certified": ctrl.theorem_certified,
        "forced": ctrl.forced,
        "verdict": ctrl.verdict,
        "rho": ctrl.rho,
        "bounds": dict(ctrl.bounds),
        "scope": list(ctrl.scope),
        "m": ctrl.m,
        "parameters": {k: {"value": values[k], "unit": u,
                           "description": _SIX_DOF_DESCRIPTIONS.get(k, d) if ctrl.m == 6 else d}
                       for k, (u, _, d) in PARAMETERS.items()},
        "problem": ctrl.problem,
        **({} if ctrl.coordinates is None else {"coordinates": dict(ctrl.coordinates)}),
    }


#: What the vectors of an m = 6 controller hold (x = (p, L·φ); the units stay those of PARAMETERS).
_SIX_DOF_DESCRIPTIONS = {
    "f_d": "force set point f_d = f_dn (n_p, 0), the force the arm exerts at the tool frame's origin (no moment)",
    "normal": "n = (n_p, 0): the plane's unit normal n_p (into the environment), no orientation part",
    "x_target": "set point x_d = (p_d, L phi_d) of the coordinates x = (p, L phi), m",
}


def json_text(ctrl: ControllerExport) -> str:
    """``lyapforce_parameters.json``: :func:`parameter_document`, indented.

    Parameters
    ----------
    ctrl : ControllerExport

    Returns
    -------
    str
    """
    return json.dumps(parameter_document(ctrl), indent=2, allow_nan=False, ensure_ascii=False) + "\n"


def yaml_text(ctrl: ControllerExport) -> str:
    """``lyapforce_parameters.yaml``: the comment block, then :func:`parameter_document` (safe YAML).

    Parameters
    ----------
    ctrl : ControllerExport

    Returns
    -------
    str
    """
    import yaml

    head = "".join(f"# {line}\n" if line else "#\n" for line in header_lines(ctrl))
    return head + yaml.safe_dump(parameter_document(ctrl), sort_keys=False, allow_unicode=True, width=100)


# --------------------------------------------------------------------------- schema
_KIND_SCHEMA = {
    "number": {"type": "number"},
    "vector": {"type": "array", "items": {"type": "number"}, "minItems": 1},
    "integer": {"type": "integer", "minimum": 0},
    "text": {"type": "string"},
    "number-or-null": {"type": ["number", "null"]},
    "boolean": {"type": "boolean"},
}


def parameter_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of an exported parameter file (JSON or YAML).

    Returns
    -------
    dict
    """
    params = {
        k: {"type": "object", "description": d, "required": ["value", "unit", "description"],
            "additionalProperties": False,
            "properties": {"value": _KIND_SCHEMA[kind], "unit": {"const": u}, "description": {"type": "string"}}}
        for k, (u, kind, d) in PARAMETERS.items()
    }
    text = {"type": "string"}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://lyapforce.invalid/controller-parameters.schema.json",
        "title": "lyapforce exported controller parameters",
        "description": "The parameter set of one exported controller (law (16), digital loop), its scope and provenance.",
        "type": "object",
        "additionalProperties": False,
        "required": ["format", "format_version", "notice", "sign_convention", "step_convention",
                     "lyapforce_version", "problem_name", "problem_sha256", "certified",
                     "theorem_certified", "forced", "verdict", "rho", "bounds", "scope", "m",
                     "parameters", "problem"],
        "properties": {
            "format": {"const": FORMAT_NAME},
            "format_version": {"const": FORMAT_VERSION},
            "notice": {"type": "array", "items": text},
            "sign_convention": text,
            "step_convention": text,
            "lyapforce_version": text,
            "problem_name": text,
            "problem_sha256": {"type": "string", "pattern": "^[0-9a-f]{64}$"},
            "certified": {"type": "boolean"},
            "theorem_certified": {"type": "boolean"},
            "forced": {"type": "boolean"},
            "verdict": text,
            "rho": {"type": ["number", "null"], "description": "rho of the certificate, 1/s"},
            "bounds": {"type": "object", "description": "lambda_min, lambda_max, phi (kg) and their kind",
                       "properties": {"lambda_min": {"type": ["number", "null"]}, "lambda_max": {"type": "number"},
                                      "phi": {"type": "number"}, "kind": text},
                       "required": ["lambda_min", "lambda_max", "phi", "kind"], "additionalProperties": False},
            "scope": {"type": "array", "items": text},
            "m": {"type": "integer", "minimum": 1},
            "parameters": {"type": "object", "properties": params, "required": [k for k in PARAMETERS if k not in _ADDED_LATER],
                           "additionalProperties": False},
            "problem": {"type": "object", "description": "the problem file as data (lyapforce/data/problem.schema.json)"},
            "coordinates": {
                "type": "object", "additionalProperties": False,
                "description": "m = 6 only: the coordinates x = (p, L phi), R = exp([phi]x) R0",
                "required": ["length_scale", "reference_orientation", "R0"],
                "properties": {
                    "length_scale": {"type": "number", "exclusiveMinimum": 0, "description": "L, m"},
                    "reference_orientation": {"type": "array", "items": {"type": "number"}, "minItems": 3,
                                              "maxItems": 3, "description": "R0 as a rotation vector, rad"},
                    "R0": {"type": "array", "items": {"type": "number"}, "minItems": 9, "maxItems": 9,
                           "description": "R0 row by row"},
                },
            },
        },
    }


def write_parameter_schema(path: Path | None = None) -> Path:
    """Write :func:`parameter_schema` to ``path`` (default :data:`SCHEMA_PATH`), atomically.

    Parameters
    ----------
    path : Path, optional
        The file; default :data:`SCHEMA_PATH`.

    Returns
    -------
    Path
    """
    from lyapforce.runtime.io import atomic_write

    target = SCHEMA_PATH if path is None else Path(path)
    return atomic_write(target, json.dumps(parameter_schema(), indent=2, ensure_ascii=False) + "\n")


# --------------------------------------------------------------------------- reading
@dataclass(frozen=True)
class ExportedParameters:
    """An exported parameter file, read and checked.

    Attributes
    ----------
    problem : Problem
        The problem it was exported from (rebuilt, hash checked).
    gains : Gains
        Its gains.
    document : dict
        The document as read.
    """

    problem: Problem
    gains: Gains
    document: dict[str, Any]


def _need(doc: Any, key: str, kinds: tuple[type, ...], where: str) -> Any:
    if not isinstance(doc, dict) or key not in doc:
        raise SpecError(f"{where}{key}", "missing: this is not a complete lyapforce parameter file; export it again.")
    v = doc[key]
    if isinstance(v, bool) and bool not in kinds:
        raise SpecError(f"{where}{key}", f"expected {kinds[0].__name__}, got a boolean.")
    if not isinstance(v, kinds):
        raise SpecError(f"{where}{key}", f"expected {' or '.join(k.__name__ for k in kinds)}, got {type(v).__name__}.")
    return v


def parse_parameter_document(doc: Any, where: str = "parameter file") -> ExportedParameters:
    """Check a parsed parameter document field by field and rebuild its problem and gains.

    Parameters
    ----------
    doc : object
        What ``json.loads`` / ``yaml.safe_load`` returned.
    where : str
        The file, for messages.

    Returns
    -------
    ExportedParameters

    Raises
    ------
    SpecError
        Not a parameter file, a field missing or of the wrong type, a number that is not
        finite, a problem that does not load, or a problem whose SHA-256 differs from the
        recorded one (the file was edited).
    """
    if not isinstance(doc, dict):
        raise SpecError("parameter file", f"{where} does not hold a mapping at top level.")
    if doc.get("format") != FORMAT_NAME:
        raise SpecError("format", f"{where} is not a lyapforce parameter file (format must be {FORMAT_NAME!r}).")
    if doc.get("format_version") != FORMAT_VERSION:
        raise SpecError("format_version", f"{where} has layout {doc.get('format_version')!r}; this lyapforce reads "
                                          f"{FORMAT_VERSION!r}: export it again.")
    for key in ("lyapforce_version", "problem_name", "problem_sha256", "verdict"):
        _need(doc, key, (str,), "")
    for key in ("certified", "theorem_certified", "forced"):
        _need(doc, key, (bool,), "")
    params = _need(doc, "parameters", (dict,), "")
    values: dict[str, Any] = {}
    for name, (_, kind, _) in PARAMETERS.items():
        if name in _ADDED_LATER and name not in params:  # a file exported before the key existed
            values[name] = _ADDED_LATER[name]
            continue
        entry = _need(params, name, (dict,), "parameters.")
        v = entry.get("value") if isinstance(entry, dict) else None
        field_name = f"parameters.{name}.value"
        if kind == "vector":
            if not isinstance(v, list) or not all(isinstance(c, int | float) and not isinstance(c, bool) for c in v):
                raise SpecError(field_name, "expected a list of numbers.")
            if not all(math.isfinite(float(c)) for c in v):
                raise SpecError(field_name, "must be finite.")
        elif kind in ("number", "number-or-null"):
            if v is None and kind == "number-or-null":
                pass
            elif isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(float(v)):
                raise SpecError(field_name, "expected a finite number.")
        elif kind == "integer":
            if isinstance(v, bool) or not isinstance(v, int):
                raise SpecError(field_name, "expected a whole number.")
        elif kind == "boolean":
            if not isinstance(v, bool):
                raise SpecError(field_name, "expected true or false.")
        elif not isinstance(v, str):
            raise SpecError(field_name, "expected text.")
        values[name] = v
    problem_doc = _need(doc, "problem", (dict,), "")
    try:
        problem = problem_from_dict(problem_doc)
    except SpecError as exc:
        raise SpecError(f"problem.{exc.field}", f"{exc.message} (in {where})") from None
    digest = problem_hash(problem)
    if digest != doc["problem_sha256"]:
        raise SpecError("problem_sha256", f"the problem in {where} does not hash to the recorded sha256: the file "
                                          "was edited after the export; export it again.")
    gains = Gains(kp=float(values["kp"]), kd=float(values["kd"]), kf=float(values["kf"]), ki=float(values["ki"]))
    return ExportedParameters(problem, gains, doc)


def load_parameter_file(path: str | Path) -> ExportedParameters:
    """Read an exported ``.json`` / ``.yaml`` / ``.yml`` parameter file (nothing in it is executed).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    ExportedParameters

    Raises
    ------
    SpecError
        Unreadable, too large, not UTF-8, not JSON/YAML, or not a valid parameter file.
    """
    from lyapforce.runtime.io import not_a_file

    p = Path(path)
    where = repr(str(p))
    why = not_a_file(p)
    if why is not None:
        raise SpecError("parameter file", f"file {where} {why}.")
    try:
        raw = p.read_bytes()[: MAX_FILE_BYTES + 1]
    except OSError as exc:
        raise SpecError("parameter file", f"cannot read {where}: {exc.strerror or exc}.") from None
    if len(raw) > MAX_FILE_BYTES:
        raise SpecError("parameter file", f"{where} is larger than {MAX_FILE_BYTES} bytes.")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise SpecError("parameter file", f"{where} is not UTF-8 text.") from None
    if p.suffix.lower() == ".json":
        try:
            doc = json.loads(text)
        except (json.JSONDecodeError, RecursionError) as exc:
            raise SpecError("parameter file", f"{where} is not valid JSON: {exc}.") from None
    else:
        import yaml

        try:
            doc = yaml.safe_load(text)
        except (yaml.YAMLError, RecursionError) as exc:
            raise SpecError("parameter file", f"{where} is not valid YAML: {exc}.") from None
    return parse_parameter_document(doc, where)
