"""``report.json``: the main job's machine-readable document and its JSON Schema.

:func:`job_document` turns a :class:`lyapforce.job.JobResult` into the document written
beside the HTML and PDF reports; :func:`job_document_schema` derives its schema from the
result types (with :mod:`lyapforce.export.schema`, the machinery every shipped schema uses), and :func:`write_document_schema` writes it to :data:`SCHEMA_PATH` (shipped
in ``lyapforce/data``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from lyapforce.analysis.conditions import ConditionResult, Margins
from lyapforce.analysis.linear import LinearizedVerdict
from lyapforce.analysis.stiffness import SampledStiffnessLimit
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
from lyapforce.job import JobResult, envelope_scope_text, simulation_scope
from lyapforce.plant.bounds import BoundsResult, six_dof_document
from lyapforce.simulation.approach import ApproachCheck, ApproachLimit
from lyapforce.simulation.arm6 import Arm6Summary
from lyapforce.simulation.campaign import CampaignSummary
from lyapforce.simulation.campaign6 import Campaign6Summary
from lyapforce.simulation.simulate import SimulationMetrics
from lyapforce.spec import Gains, to_dict
from lyapforce.status import GainSource, Scope, Verdict

__all__ = [
    "DOCUMENT_VERSION",
    "job_document",
    "job_document_schema",
    "SCHEMA_PATH",
    "write_document_schema",
]


# --------------------------------------------------------------------------- machine-readable result
#: Version of the ``report.json`` layout (:func:`job_document`); bumped when a key changes meaning.
DOCUMENT_VERSION = "1"


def _scope_doc(scope: Scope | None) -> dict[str, Any] | None:
    return None if scope is None else scope.document()


def job_document(job: JobResult, answers: dict[str, Any] | None = None) -> dict[str, Any]:
    """The machine-readable job result written as ``report.json`` (schema: :func:`job_document_schema`).

    Keys: ``schema_version``, ``dof`` (3, or 6 for the whole arm in x = (p, L·φ)), ``six_dof`` (a
    6-DOF problem's coordinates, L, R₀, rotational stiffness k_P·L² and its line; null for 3),
    ``problem`` (the problem as loaded), ``source``, ``command``,
    ``created``, ``quick``, ``bounds`` (:class:`lyapforce.plant.bounds.BoundsResult`: λ_m, λ_M, Φ in
    kg, kind, where each extreme occurs, and IK ``branches`` when the bounds have them),
    ``gains``, ``gain_source``, ``rho`` and ``rho_interval`` (1/s), ``verdict`` (``certified``,
    ``verdict``, ``scope`` — the theorem's), ``conditions``, ``margins``, ``certificate``,
    ``simulations`` (per run: scenario, controller, converged, lost_contact, the simulation's
    ``metrics`` including ``peak_force`` in N, ``scope``, the IK ``branch`` it ran on, and
    ``six_dof``, the 6-joint run's summary, or null),
    ``campaign`` (the campaign's summary — a 6-DOF problem's
    :class:`lyapforce.simulation.campaign6.Campaign6Summary` —, ``peak_force``, ``scope``, ``branch``; null when none ran), ``linearised`` (each beyond-the-paper
    result with its ``scope``), ``region_of_attraction`` (with its scope), ``envelope`` (the
    three numbers ``k_max_continuous``, ``k_max_sampled`` in N/m and ``approach_speed_max`` in
    m/s, the summary line, the details and the nonlinear checks, with its ``scope``; null when
    it could not be computed), ``versions``, ``notes``, and ``answers``: the first block of the
    report and of the command line (its headline, whether every answer passes, ``ok``, and
    whether every answer the problem requires does, ``met``, which sets the exit code; each
    answer's question, ✓/✗ mark, ``ok``, text and ``required``), or null when not given.

    Parameters
    ----------
    job : JobResult
        The computed job.
    answers : dict, optional
        :func:`lyapforce.report.wording.first_block` of the job (the report layer's, given by
        the writer of the report folder).

    Returns
    -------
    dict
        JSON-ready (``json.dumps(..., allow_nan=False)`` works).
    """
    d, b, c = job.design, job.beyond, job.campaign
    chk = d.check
    sims = [
        {
            "scenario": r.scenario,
            "controller": r.controller,
            "converged": r.converged,
            "lost_contact": r.lost_contact,
            "metrics": to_dict(r.metrics),
            "scope": _scope_doc(r.scope),
            "branch": job.simulation_branch,
            # a 6-DOF run: the whole 6-joint arm's summary (orientation, 6-D equilibrium, engine)
            "six_dof": to_dict(r.summary) if r.six_dof else None,
        }
        for r in job.runs
    ]
    campaign = None
    if c is not None:
        campaign = {
            "summary": to_dict(c.summary),
            "peak_force": job.campaign_peak_force,
            "scope": _scope_doc(simulation_scope(c.sample_period)),
            "branch": job.simulation_branch,
        }
    linearised = roa = None
    if b is not None:
        rc, pc = b.comparison, b.polytopic
        linearised = {
            "exact_region": {
                "grid_points": rc.grid.size, "stable_count": rc.stable_count,
                "certified_count": rc.certified_count, "certified_share": rc.certified_share,
                "certified_linear_share": rc.certified_linear_share,
                "certified_unstable": rc.certified_unstable, "scope": _scope_doc(b.exact_scope),
            },
            "eigenvalue_verdict": {**to_dict(b.linearized), "scope": _scope_doc(b.linearized_scope)},
            "polytopic": {
                "feasible": None if pc is None else pc.certified,
                "decay_rate": None if pc is None or not pc.certified else pc.alpha,
                "vertices": None if pc is None else pc.vertices,
                "status": None if pc is None else pc.status,
                "scope": _scope_doc(b.polytopic_scope),
            },
            "sample_period": {
                "period": b.sample_period,
                "max_period": None if b.period_limit is None else b.period_limit.max_period,
                "max_period_delay": None if b.period_limit_delay is None else b.period_limit_delay.max_period,
                # the spectral radius the terminal prints (tune's sample-period verdict at T)
                "spectral_radius": None if d.sampled is None else d.sampled.spectral_radius,
                "digital_loop": None if b.digital_loop is None else b.digital_loop.document(),
                "scope": _scope_doc(b.sampled_scope),
            },
        }
        a = b.attraction
        roa = {
            "e_max": b.e_max, "e_max_assumed": b.e_max_assumed,
            "region": None if a is None else {
                k: v for k, v in to_dict(a).items()
                if k in ("rho", "level", "guaranteed_error", "guaranteed_error_tangential", "guaranteed_speed")
            },
            "scope": _scope_doc(b.attraction_scope),
        }
    envelope = None
    if job.envelope is not None:
        e = job.envelope
        envelope = {
            "k_max_continuous": e.k_max_continuous,
            "k_max_sampled": e.k_max_sampled.k_max,
            "approach_speed_max": e.approach.speed_max,
            "summary": e.summary(),
            "sample_period": e.sample_period,
            # the loop k_max_sampled and the approach speed are of (the sentence every digital
            # figure names)
            "digital_loop": None if e.sample_period <= 0 else e.loop.document(),
            "k_max_sampled_detail": to_dict(e.k_max_sampled),
            "approach": to_dict(e.approach),
            "checks": [to_dict(c) for c in e.checks],
            "notes": list(e.notes),
            "scope": {**_scope_doc(job.envelope_scope), "text": envelope_scope_text(e, job.envelope_scope)},
        }
    coords = getattr(d.bounds.result, "coordinates", None)
    doc = {
        "schema_version": DOCUMENT_VERSION,
        "dof": 6 if coords is not None else 3,
        # the coordinates x = (p, L·φ), L, R₀, the rotational stiffness k_P·L² and the line every
        # 6-DOF output carries; null for the 3-coordinate model
        "six_dof": None if coords is None else six_dof_document(coords, d.gains.kp, d.gains.kd),
        "problem": to_dict(job.problem),
        "source": job.source,
        "command": job.command,
        "created": job.created,
        "quick": job.quick,
        "bounds": to_dict(d.bounds.result),
        "gains": to_dict(d.gains),
        "gain_source": str(d.source),
        "rho": d.rho,
        "rho_interval": None if chk.rho_interval is None else list(chk.rho_interval),
        "verdict": {
            "certified": job.certified,
            "verdict": str(Verdict.CERTIFIED if job.certified else Verdict.NOT_CERTIFIED),
            "scope": _scope_doc(job.scope),
        },
        "conditions": {str(eq): to_dict(c) for eq, c in chk.conditions.items()},
        "margins": {**to_dict(chk.margins), "robustness_min": float(job.problem.design.robustness_min),
                    "force_rate": job.force_rate,
                    # the largest certified force-loop rate ω* that tune found (None: gains given)
                    "force_rate_max": None if d.tuned is None else d.tuned.force_rate_max,
                    # the worst-case linearised decay rate tune prints, with its sample count
                    "decay_rate": None if job.decay_rate is None else job.decay_rate.rate,
                    "decay_rate_samples": None if job.decay_rate is None else job.decay_rate.samples},
        "certificate": {"verified": not job.certificate_failures, "failures": list(job.certificate_failures)},
        "simulations": sims,
        "campaign": campaign,
        "linearised": linearised,
        "region_of_attraction": roa,
        "envelope": envelope,
        "versions": dict(job.versions),
        "notes": list(job.notes),
        "answers": None if answers is None else {
            "headline": answers["headline"], "ok": bool(answers["ok"]), "met": bool(answers["met"]),
            "model": answers.get("model") or "",
            "lines": [{"question": ln["question"], "mark": ln["mark"], "ok": ln["ok"], "answer": ln["answer"],
                       "required": bool(ln["required"])} for ln in answers["lines"]]},
    }
    return to_dict(doc)


def job_document_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of :func:`job_document`, generated from the result types.

    Shipped as ``lyapforce/data/report.schema.json``; a test checks the file is this schema.

    Returns
    -------
    dict
    """
    num = NUMBER
    scope = scope_schema()
    run = obj({
        "scenario": {"type": "string"}, "controller": {"type": "string"},
        "converged": {"type": "boolean"}, "lost_contact": {"type": "boolean"},
        "metrics": dataclass_schema(SimulationMetrics), "scope": scope,
        "branch": {"type": ["string", "null"]},
        "six_dof": {"anyOf": [arm6_summary_schema(), {"type": "null"}]},
    })
    campaign = obj({"summary": {"anyOf": [dataclass_schema(CampaignSummary), dataclass_schema(Campaign6Summary)]},
                    "peak_force": num, "scope": scope, "branch": {"type": ["string", "null"]}})
    linearised = obj({
        "exact_region": obj({
            "grid_points": {"type": "integer"}, "stable_count": {"type": "integer"},
            "certified_count": {"type": "integer"}, "certified_share": num,
            "certified_linear_share": num, "certified_unstable": {"type": "integer"}, "scope": scope,
        }),
        "eigenvalue_verdict": obj({**dataclass_schema(LinearizedVerdict)["properties"], "scope": scope}),
        "polytopic": obj({
            "feasible": {"type": ["boolean", "null"]}, "decay_rate": num,
            "vertices": {"type": ["string", "null"]}, "status": {"type": ["string", "null"]},
            "scope": scope,
        }),
        "sample_period": obj({"period": num, "max_period": num, "max_period_delay": num,
                              "spectral_radius": num,
                              "digital_loop": {"type": ["object", "null"]}, "scope": scope}),
    })
    region = obj({"rho": num, "level": num, "guaranteed_error": num,
                  "guaranteed_error_tangential": num, "guaranteed_speed": num})
    roa = obj({"e_max": num, "e_max_assumed": {"type": "boolean"},
               "region": {"anyOf": [region, {"type": "null"}]}, "scope": scope})
    envelope = obj({
        "k_max_continuous": num, "k_max_sampled": num, "approach_speed_max": num,
        "summary": {"type": "string"}, "sample_period": num,
        "digital_loop": {"type": ["object", "null"]},
        "k_max_sampled_detail": dataclass_schema(SampledStiffnessLimit),
        "approach": dataclass_schema(ApproachLimit),
        "checks": {"type": "array", "items": dataclass_schema(ApproachCheck)},
        "notes": {"type": "array", "items": {"type": "string"}}, "scope": scope,
    })
    schema = obj({
        "schema_version": {"const": DOCUMENT_VERSION},
        "dof": {"enum": [3, 6]},
        "six_dof": nullable(six_dof_schema()),
        "problem": {"type": "object"},
        "source": {"type": "string"},
        "command": {"type": "string"},
        "created": {"type": "string"},
        "quick": {"type": "boolean"},
        "bounds": dataclass_schema(BoundsResult),
        "gains": dataclass_schema(Gains),
        "gain_source": {"enum": [str(v) for v in GainSource]},
        "rho": num,
        "rho_interval": {"anyOf": [{"type": "array", "items": num, "minItems": 2, "maxItems": 2},
                                   {"type": "null"}]},
        "verdict": obj({"certified": {"type": "boolean"},
                        "verdict": {"enum": [str(v) for v in Verdict]}, "scope": scope}),
        "conditions": {"type": "object", "additionalProperties": dataclass_schema(ConditionResult)},
        "margins": obj({**dataclass_schema(Margins)["properties"], "robustness_min": num, "force_rate": num,
                        "force_rate_max": num, "decay_rate": num,
                        "decay_rate_samples": {"type": ["integer", "null"]}}),
        "certificate": obj({"verified": {"type": "boolean"},
                            "failures": {"type": "array", "items": {"type": "string"}}}),
        "simulations": {"type": "array", "items": run},
        "campaign": {"anyOf": [campaign, {"type": "null"}]},
        "linearised": {"anyOf": [linearised, {"type": "null"}]},
        "region_of_attraction": {"anyOf": [roa, {"type": "null"}]},
        "envelope": {"anyOf": [envelope, {"type": "null"}]},
        "versions": {"type": "object", "additionalProperties": {"type": "string"}},
        "notes": {"type": "array", "items": {"type": "string"}},
        "answers": nullable(obj({
            "headline": {"type": "string"}, "ok": {"type": "boolean"}, "met": {"type": "boolean"},
            "model": {"type": "string"},
            "lines": {"type": "array", "items": obj({
                "question": {"type": "string"}, "mark": {"type": "string"}, "ok": {"type": ["boolean", "null"]},
                "answer": {"type": "string"}, "required": {"type": "boolean"}})}})),
    })
    return {
        "$schema": DRAFT,
        "title": "lyapforce job result (report.json)",
        "description": "Written by `lyapforce tune --report DIR` as DIR/report.json; generated by "
        "lyapforce.export.report_json.job_document_schema. Forces in N, lengths in m, inertias in kg, rates in "
        "1/s. Each verdict carries its scope: what loop, which inertias B, whether B and k may "
        "vary in time, and how strong the evidence is.",
        **schema,
    }


def arm6_summary_schema() -> dict[str, Any]:
    """The schema of a 6-DOF run's summary (:class:`lyapforce.simulation.arm6.Arm6Summary`), in
    ``report.json`` and ``simulate --json``: a digital run's ``digital_loop`` is
    :meth:`lyapforce.analysis.digital_loop.DigitalLoop.document` (null in continuous time).

    Returns
    -------
    dict
    """
    return with_properties(dataclass_schema(Arm6Summary), digital_loop={"type": ["object", "null"]})


#: Where the shipped schema of ``report.json`` lives.
SCHEMA_PATH = Path(__file__).resolve().parents[1] / "data" / "report.schema.json"


def write_document_schema(path: Path = SCHEMA_PATH) -> Path:
    """Write :func:`job_document_schema` to ``path`` (the shipped ``report.schema.json``).

    Run after changing a result type that ``report.json`` contains; a test fails until the
    shipped file matches the code.

    Parameters
    ----------
    path : Path
        Target file (default: the package's ``data/report.schema.json``).

    Returns
    -------
    Path
    """
    import json

    path.write_text(json.dumps(job_document_schema(), indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
    return path
