"""The JSON documents of the commands' ``--json`` outputs, built from a design.

The provenance keys every command shares (:func:`design_json`, with :func:`bounds_json`),
``lyapforce tune --json``'s own document (:func:`tune_json`, :func:`requirement_json`),
``lyapforce check --json``'s (:func:`check_document`), ``repair``'s (:func:`repair_document`),
``envelope``'s (:func:`envelope_document`), ``simulate``'s (:func:`simulation_document`),
``campaign``'s (:func:`campaign_document`) and ``bounds --proof``'s
(:func:`proven_bounds_document`). The CLI only prints them; the documents are decided here,
beside ``report.json`` (:mod:`lyapforce.export.report_json`), and their JSON Schemas are in
:mod:`lyapforce.export.command_schemas`.
"""

from __future__ import annotations

from typing import Any

from lyapforce.spec import to_dict
from lyapforce.status import LINEAR_SEARCH_ANY_SPD

__all__ = ["design_json", "bounds_json", "requirement_json", "tune_json", "check_document", "repair_document",
           "envelope_document", "simulation_document", "campaign_document", "proven_bounds_document",
           "no_bounds_document"]


def design_json(run: Any) -> dict[str, Any]:
    """The provenance keys every command's JSON shares, built from a :class:`~lyapforce.gains.workflow.Design`.

    Keys: ``problem`` (its name), ``bounds`` (:func:`bounds_json`), ``gains``, ``gain_source``,
    ``gains_read_back`` (tuned gains read back from this installation's cache, their
    certificate and sample-period verdict computed again: :attr:`Design.stored`), ``rho``, ``certified``, ``scope`` (what the verdict covers, as in ``report.json``:
    :meth:`lyapforce.status.Scope.document`), ``sample_period_status``, ``sampled``.

    Parameters
    ----------
    run : Design
        The design.

    Returns
    -------
    dict
    """
    from lyapforce.status import theorem_scope

    return {
        "problem": run.problem.name,
        "bounds": bounds_json(run.bounds),
        "gains": to_dict(run.gains),
        "gain_source": str(run.source),
        "gains_read_back": bool(run.stored),
        "rho": run.rho,
        "certified": run.certified_at_T,
        "theorem_certified": run.certified,
        "scope": theorem_scope(run.bounds.kind, certified=run.certified).document(),
        "sample_period_status": str(run.sample_period),
        "sampled": None if run.sampled is None else to_dict(run.sampled),
        **_six_dof_json(run.bounds, run.gains.kp, run.gains.kd),
    }


def _six_dof_json(pb: Any, kp: float | None, kd: float | None = None) -> dict[str, Any]:
    """``{"six_dof": …}`` for a 6-DOF design (coordinates, L, R₀, k_P·L² in N·m/rad), else ``{}``."""
    coords = getattr(pb.result, "coordinates", None) if pb is not None else None
    if coords is None:
        return {}
    from lyapforce.plant.bounds import six_dof_document

    return {"six_dof": six_dof_document(coords, kp, kd)}


def bounds_json(pb: Any) -> dict[str, Any]:
    """The ``bounds`` block of ``check --json`` and ``tune --json``.

    λ_m, λ_M, Φ in kg and their ``source``; ``kind`` (the same as ``lyapforce bounds --json``)
    and ``proven`` (whether the kind is given, exact or proven, not an estimate);
    ``extreme_branches``, the IK branch each of ``lambda_min``, ``lambda_max``, ``phi`` and
    ``sigma_min_J`` comes from (null where the bounds have no branch: given bounds), and
    ``branches``, the branches the worst case was taken over; ``error_ball_outside``, the note
    saying that the theorem's error ball leaves the box the bounds were sampled over (null when
    it does not).

    Parameters
    ----------
    pb : ProblemBounds
        :func:`lyapforce.gains.workflow.problem_bounds`.

    Returns
    -------
    dict
    """
    keys = ("lambda_min", "lambda_max", "phi", "sigma_min_J")
    proof, res = getattr(pb, "proof", None), pb.result
    if proof is not None and proof.extreme_branches:  # the proof's own extremes, not the sample's
        where = {k: proof.extreme_branches.get(k) for k in keys}
        names = [b.branch for b in proof.branches] or [proof.branch]
    else:
        ats = {k: None if res is None else getattr(res, f"{k}_at") for k in keys}
        where = {k: None if at is None else at.branch for k, at in ats.items()}
        names = [] if res is None else [b.name for b in res.branches]
    out = {**to_dict(pb.plant), "kind": str(pb.kind), "proven": pb.kind.proved,
           "extreme_branches": where, "branches": names,
           # the theorem's error ball leaving the box the bounds cover (the certificate then
           # covers the motion only while it stays in the box): null when it does not
           "error_ball_outside": getattr(pb, "ball_outside", "") or None}
    if res is not None and getattr(res, "coordinates", None) is not None:  # 6-DOF: x = (p, L·φ), L, R₀
        out["coordinates"] = res.coordinates
    return out


def requirement_json(run: Any) -> dict | None:
    """The ``requirement`` object of ``tune --json``: met, narrowed limits, envelope numbers.

    Parameters
    ----------
    run : Design
        The design.

    Returns
    -------
    dict or None
        None when the problem sets neither ``design.max_force`` nor ``design.approach_speed``.
    """
    req = run.envelope_requirement
    if req is None:
        return None
    a = req.approach
    narrowed = {}
    if run.tuned is not None:
        for key in ("kp", "kd", "kf", "ki"):
            mine, used = getattr(run.problem.limits, key), getattr(run.tuned.limits, key)
            if (used.lo, used.hi) != (mine.lo, mine.hi):
                narrowed[key] = {"min": used.lo, "max": used.hi}
    return {
        "met": req.met,
        "max_force": req.max_force,
        "approach_speed": req.approach_speed,
        "changed_limits": list(req.changed_limits),
        "narrowed_limits": narrowed,
        "tries": req.tries,
        "approach_speed_max": a.speed_max,
        "approach_status": a.status.value,
        "peak_force": a.peak_force,
        "impact_speed": a.impact_speed,
        "failure": a.failure,
        "integral": a.integral,
    }


def tune_json(run: Any) -> dict:
    """The JSON document of ``lyapforce tune --json`` for a tuned design.

    The keys of :func:`design_json` (``bounds.kind`` says how the
    bounds were obtained), then the design's own: the guaranteed region of V (29) in the error
    ball (``guaranteed_region``: its ``empty`` says when it holds no initial condition; null when there is
    no certificate), rates, margins, limits, objective, solver statistics and the certificate
    checks.

    Parameters
    ----------
    run : Design
        The design (``run.tuned`` set).

    Returns
    -------
    dict
    """
    from lyapforce.gains.region import guaranteed_region

    r = run.tuned
    assert r is not None, "tune_json shows a tuned design"
    region = guaranteed_region(run)
    return {
        **design_json(run),
        # the initial conditions V (29) guarantees in the ball ‖e‖ <= e_max (``empty`` says when none)
        "guaranteed_region": None if region is None else {**to_dict(region[0]), "empty": bool(region[0].empty)},
        "decay_rate_scope": LINEAR_SEARCH_ANY_SPD.document(),
        "force_rate": r.force_rate,
        "force_rate_max": r.force_rate_max,
        "margins": to_dict(r.check.margins),
        "decay_rate": to_dict(r.decay_rate),
        "active_limits": list(r.active_limits),
        "objective": r.objective,
        "robustness_required": r.robustness_required,
        "stats": to_dict(r.stats),
        "inaccurate": r.inaccurate,
        "check": to_dict(r.check),
        "robust_check": to_dict(r.robust_check),
        "limits": to_dict(run.problem.limits),
        "limits_used": to_dict(r.limits),
        "requirement": requirement_json(run),
    }


def check_document(res: Any, kind: Any, pb: Any = None, lin: Any = None, *,
                   repair_command: str | None = None, sample_period: Any = None, sampled: Any = None) -> dict:
    """The JSON document of ``lyapforce check --json``.

    Keys: those of the :class:`~lyapforce.analysis.conditions.CheckResult` (``certified``,
    ``rho_interval`` (null when empty), ``rho``, ``rho_rule``, ``conditions`` (per equation:
    ``holds``, ``slack``, ``relative_slack``), ``margins`` (``dissipation``,
    ``dissipation_scaled``, ``robustness``: γ* is a supremum over ρ, attained as ρ → ρ_42, not a
    value at ``rho``), ``gains``, ``bounds``, ``certificate`` (matrices, eigenvalues, ṡ_n²
    coefficients, rtol), ``reason``); ``bounds`` also carries ``kind``, ``proven``, the
    ``branches`` and each extreme's branch (as ``tune --json``); then ``six_dof`` for a 6-DOF
    problem, ``linearized`` and ``linearized_scope`` (null without a stiffness range),
    ``scope``, ``robustness_rho``, ``sample_period_status`` and ``sampled`` (the digital loop at
    the problem's T, as ``tune --json`` has them: ``continuous`` and null when T = 0),
    ``theorem_certified`` (the verdict of (41)-(43)) and ``certified`` (that verdict, and the
    digital loop not ``violated``: the command's exit code, and the meaning ``certified`` has in
    every document) and, when (41)-(43) fail, ``repair_command``.

    Parameters
    ----------
    res : CheckResult
        :func:`lyapforce.analysis.conditions.check`.
    kind : BoundsKind
        How the bounds were obtained.
    pb : ProblemBounds, optional
        The problem's bounds (None: bounds given by flags).
    lin : LinearizedVerdict, optional
        :func:`lyapforce.analysis.linear.linearized_verdict` over the stiffness range.
    repair_command : str, optional
        The command that finds the nearest certified gains (used when not certified).
    sample_period : SamplePeriodStatus, optional
        The sample-period rule's status (:func:`lyapforce.gains.workflow.sample_period_verdict`;
        default ``continuous``).
    sampled : SampledVerdict, optional
        Its verdict (None when T = 0).

    Returns
    -------
    dict
    """
    from lyapforce.analysis.conditions import robustness_rho
    from lyapforce.status import SamplePeriodStatus, theorem_scope

    doc = to_dict(res)
    doc["bounds"]["kind"] = str(kind)
    if pb is not None:  # the same block as tune --json: kind, proven, branch of each extreme
        doc["bounds"].update({k: v for k, v in bounds_json(pb).items() if k not in doc["bounds"]})
    else:
        doc["bounds"].update(proven=kind.proved, branches=[], extreme_branches=dict.fromkeys(
            ("lambda_min", "lambda_max", "phi", "sigma_min_J")))
    doc.update(_six_dof_json(pb, res.gains.kp, res.gains.kd))  # 6-DOF: coordinates, k_P·L² N·m/rad
    doc["linearized"] = None if lin is None else to_dict(lin)
    doc["scope"] = theorem_scope(kind, certified=res.certified).document()
    doc["robustness_rho"] = robustness_rho(res)
    doc["linearized_scope"] = None if lin is None else LINEAR_SEARCH_ANY_SPD.document()
    status = SamplePeriodStatus.CONTINUOUS if sample_period is None else sample_period
    doc["sample_period_status"] = str(status)
    doc["sampled"] = None if sampled is None else to_dict(sampled)
    # one meaning of `certified` in every document (and the exported parameter set): (41)-(43)
    # and, for a digital controller, its loop at T; (41)-(43) alone is `theorem_certified`
    doc["theorem_certified"] = bool(res.certified)
    doc["certified"] = bool(res.certified) and status.ok
    if not res.certified:
        doc["repair_command"] = repair_command
    return doc


def repair_document(res: Any, bounds: Any, kind: Any, pb: Any = None) -> dict:
    """The JSON document of ``lyapforce repair --json``.

    The fields of the :class:`~lyapforce.gains.synthesis.RepairResult`, then
    ``distance_definition`` (how the distance is measured) and ``bounds`` (the bounds certified
    against, with their ``kind``, as ``check --json`` and ``tune --json``); for a 6-DOF problem
    ``bounds.coordinates`` and ``coordinates_text``, the coordinates the repaired gains are in.

    Parameters
    ----------
    res : RepairResult
        :func:`lyapforce.gains.synthesis.repair`.
    bounds : PlantBounds
        The bounds certified against.
    kind : BoundsKind
        How they were obtained.
    pb : ProblemBounds, optional
        The problem's bounds (None: bounds given by flags).

    Returns
    -------
    dict
    """
    from lyapforce.gains.synthesis import REPAIR_DISTANCE
    from lyapforce.plant.bounds import six_dof_text

    doc = to_dict(res)
    doc["distance_definition"] = REPAIR_DISTANCE
    doc["bounds"] = {**to_dict(bounds), "kind": str(kind)}  # as check --json and tune --json
    coords = None if pb is None else getattr(pb.result, "coordinates", None)
    if coords is not None:  # 6-DOF: the coordinates the bounds (and so the repaired gains) are in
        doc["bounds"]["coordinates"] = coords
        doc["coordinates_text"] = six_dof_text(coords, res.gains.kp, res.gains.kd)
    return doc


def envelope_document(env: Any, choice: Any) -> dict:
    """The JSON document of ``lyapforce envelope --json``.

    :meth:`lyapforce.gains.envelope.Envelope.to_dict` (the three numbers first, then the
    details), then ``gain_source`` and ``certified`` of the gains, and ``six_dof`` for a 6-DOF
    problem (coordinates, L, R₀, k_P·L² in N·m/rad).

    Parameters
    ----------
    env : Envelope
        :func:`lyapforce.gains.envelope.envelope`.
    choice : Design
        Where the gains came from.

    Returns
    -------
    dict
    """
    out = env.to_dict()
    out["gain_source"] = choice.source
    out["certified"] = choice.certified_at_T
    out["theorem_certified"] = choice.certified
    out.update(_six_dof_json(choice.bounds, choice.gains.kp, choice.gains.kd))
    return out


def simulation_document(choice: Any, res: Any) -> dict:
    """The JSON document of ``lyapforce simulate --json``.

    The keys of :func:`design_json`, then the run's own (its keys win):
    :meth:`lyapforce.simulation.simulate.SimulationResult.to_dict` (the settings and
    ``metrics``) or, for a 6-DOF problem, :meth:`lyapforce.simulation.arm6.Arm6Result.to_dict`
    (the summary's fields at the top level as for a 3-coordinate run, again under ``summary``,
    and ``dof``) with ``coordinates_text``; ``dof`` (3 or 6) in both; ``note`` when the design
    has one.

    Parameters
    ----------
    choice : Design
        Where the gains came from.
    res : SimulationResult or Arm6Result
        The run.

    Returns
    -------
    dict
    """
    run = res.to_dict()
    out = {**design_json(choice), **run}  # the result's own keys win
    out.setdefault("dof", 3)  # a 3-coordinate run's document says it too
    if run.get("dof") == 6:  # the 6-joint run: the coordinates its x = (p, L·φ) is in
        from lyapforce.plant.bounds import six_dof_text

        coords = getattr(choice.bounds.result, "coordinates", None)
        out["coordinates_text"] = "" if coords is None else six_dof_text(coords, choice.gains.kp, choice.gains.kd)
    if choice.note:
        out["note"] = choice.note
    return out


def campaign_document(choice: Any, res: Any) -> dict:
    """The JSON document of ``lyapforce campaign --json``.

    The keys of :func:`design_json`, then the fields of the
    :class:`~lyapforce.simulation.campaign.CampaignResult` (or, for a 6-DOF problem, the
    :class:`~lyapforce.simulation.campaign6.Campaign6Result`): settings, every run, the summary
    (the result's keys win).

    Parameters
    ----------
    choice : Design
        Where the gains came from.
    res : CampaignResult or Campaign6Result
        The campaign.

    Returns
    -------
    dict
    """
    return {**design_json(choice), **to_dict(res)}


def no_bounds_document(error: str) -> dict:
    """The JSON document of ``lyapforce bounds --proof --json`` whose budget ran out before any
    bound was proved (no partial result): ``complete`` and ``bounds_proved`` false, and why.

    Parameters
    ----------
    error : str
        The budget error's message.

    Returns
    -------
    dict
    """
    return {"complete": False, "bounds_proved": False, "error": error}


def proven_bounds_document(result: Any, *, complete: bool, error: str | None = None) -> dict:
    """The JSON document of ``lyapforce bounds --proof --json``.

    :meth:`lyapforce.plant.proof.ProvenBounds.document`, then ``complete`` (whether the gap
    target was met within the budget) and, for a proof that ran out of budget, ``error`` (why;
    the bounds are then valid but looser than asked).

    Parameters
    ----------
    result : ProvenBounds
        The proven bounds (the best so far when not complete).
    complete : bool
        Whether the proof met its gap target.
    error : str, optional
        The budget error's message (an incomplete proof).

    Returns
    -------
    dict
    """
    doc = result.document()
    doc["complete"] = complete
    if error is not None:
        doc["error"] = error
    return doc
