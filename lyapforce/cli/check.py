"""``lyapforce check``: are these gains certified? The ρ window, each condition's slack, margins.

A thin layer over :func:`lyapforce.analysis.conditions.check`. On a problem with a sample period
(a digital controller) the digital loop at T is judged too, as ``tune`` judges given gains
(:func:`lyapforce.gains.workflow.sample_period_verdict`): conditions (41)-(43) are those of the
continuous-time theorem and say nothing of it. Exit codes, for scripts: 0 when the gains are
certified (and the digital loop, if any, stable on its scan), 1 when they are valid input but not
certified or the digital loop is unstable, 2 for bad input (a message on stderr, no traceback).
"""

from __future__ import annotations

import shlex
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from lyapforce.cli._common import (
    JsonFlag,
    Overrides,
    QuietFlag,
    bounds_text,
    coverage_text,
    emit_json,
    gains_text,
    guarded,
    num,
    override_flags,
    rho_window_text,
    robustness_text,
    stage,
)
from lyapforce.export.design_json import check_document
from lyapforce.gains.workflow import problem_bounds, sample_period_verdict
from lyapforce.presentation.format import (
    certificate_block_name,
    gain_flags_text,
    linearized_verdict_text,
    prose,
    sampled_verdict_text,
)
from lyapforce.spec import positive_number
from lyapforce.status import LINEAR_SEARCH_ANY_SPD, BoundsKind, SamplePeriodStatus, theorem_scope

if TYPE_CHECKING:  # the conditions are imported when the command runs, not for --help
    from lyapforce.analysis.conditions import CheckResult

__all__ = ["register", "check_command", "render_check", "render_headline", "verdict_text", "exit_code",
           "repair_command_line", "EXIT_CERTIFIED", "EXIT_NOT_CERTIFIED", "DIGITAL_EVIDENCE"]

#: Exit code of ``check`` when the gains are certified.
EXIT_CERTIFIED = 0
#: Exit code of ``check`` when the gains are valid input but not certified (2 is bad input).
EXIT_NOT_CERTIFIED = 1

#: The problem argument of check: a TOML problem file or an exported parameter file.
CheckProblemArg = Annotated[
    Path | None,
    typer.Argument(
        help="TOML problem file (gains, bounds or robot, stiffness range, limits), or a parameter file "
        "written by `lyapforce export --format json|yaml` (its problem and gains). Without it no "
        "problem is assumed: give the four gains and both --lambda-max and --phi.",
        show_default=False,
    ),
]

#: What each condition says, for the text output.
CONDITION_TEXT = {
    "41": "k_D − ρλ_M − ρΦ/2 > ρk_D²/(4k_P)  (−V̇ bound, (38))",
    "42": "ρ(1 + k_F) > k_I  (V > 0, (40) s-block)",
    "43": "k_P > ρ²λ_M  (V > 0, (40) ẋ/e block; the print has ρ²λ_M²)",
}

#: Said when no stiffness range is given: which k the k-scaled blocks were checked at, and why.
PER_UNIT_STIFFNESS_NOTE = (
    "no stiffness range given: the k-scaled blocks are checked at k = 1 N/m; k > 0 only scales "
    "them (and (41)-(43) do not involve k), so their verdict holds for every k > 0."
)

#: Units of each condition's slack.
SLACK_UNITS = {"41": "N·s/m", "42": "1/s", "43": "N/m"}



def render_check(res: CheckResult, *, per_unit_stiffness: bool = False, m: int = 3, digital: bool = False) -> str:
    """Human-readable summary of a :class:`~lyapforce.analysis.conditions.CheckResult`.

    Parameters
    ----------
    res : CheckResult
        The result.
    per_unit_stiffness : bool
        No stiffness range was given: the k-scaled blocks were checked at k = 1 N/m, which
        the text says with why that covers every k > 0.
    m : int
        The operational coordinates' number (6 for the whole arm): the −V̇ bound is
        ``Q₃₈ ⊗ I_m``, whose eigenvalues are Q₃₈'s whatever m.
    digital : bool
        The problem's controller is digital: a line gives the verdict of (41)-(43), for
        continuous time (the headline gives the digital loop's). Without a digital loop the
        headline's verdict is that of (41)-(43), and it is not repeated here.

    Returns
    -------
    str
    """
    g, b = res.gains, res.bounds
    lines = [
        f"gains: {gains_text(g)}",
        f"bounds: {bounds_text(b)}",
        "",
        *([f"conditions (41)-(43), continuous time: {'CERTIFIED' if res.certified else 'NOT certified'}"]
          if digital else []),
        f"ρ window: {rho_window_text(res.rho_interval)}",
        f"ρ used: {num(res.rho)} 1/s ({res.rho_rule})",
        "",
        "eq    holds  slack                relative  condition",
    ]
    for eq, c in res.conditions.items():
        lines.append(
            f"({eq})  {'yes' if c.holds else 'NO':<6} {num(c.slack) + ' ' + SLACK_UNITS[eq]:<20} "
            f"{c.relative_slack:<9.4g} {CONDITION_TEXT[eq]}"
        )
    m_coords = m
    m = res.margins
    lines += [
        "",
        f"dissipation margin μ = λ_min(Q₃₈ ⊗ I{'₆' if m_coords == 6 else '₃'}) = {num(m.dissipation)} (mixed units)",
        f"scaled dissipation μ_s = λ_min(D⁻¹Q₃₈D⁻¹), D = diag(1, ρ): {num(m.dissipation_scaled)} N·s/m",
        f"robustness γ* = {robustness_text(res)}",
        *_robustness_at_rho_used(res),
        "",
        f"certificate (numpy eigvalsh; passes when λ_min(D^(−1/2) M D^(−1/2)) ≥ {num(res.certificate.rtol)}, "
        "D = diag(M)):",
    ]
    if m_coords == 6:
        lines.append("  (at m = 6 each (ẋ, e) block below is ⊗ I₆, 12×12: the eigenvalues of the 6×6 block "
                     "⊗ I₃, each twice as often)")
    if per_unit_stiffness:
        lines.append(f"  {PER_UNIT_STIFFNESS_NOTE}")
    scaled = res.certificate.scaled_eigenvalues
    for name, ev in res.certificate.eigenvalues.items():
        se = scaled.get(name)
        tail = f", scaled λ_min = {num(se[0])}" if se is not None and len(se) else ", diagonal not > 0"
        lines.append(f"  {certificate_block_name(name, m_coords):<40} λ_min = {num(ev[0])}, λ_max = {num(ev[-1])}{tail}")
    for name, c in res.certificate.sdot_coefficient.items():
        lines.append(f"  ṡ_n² coefficient at {name}: {num(c)}")
    if res.reason:
        lines += ["", f"why not certified: {prose(res.reason)}"]
    return "\n".join(lines)


def _robustness_at_rho_used(res: CheckResult) -> list[str]:
    """When the gains fail at the ρ used: that γ* is not a margin there, and (a ρ given) what to do."""
    if res.certified or res.rho_interval is None:  # an empty window: γ* < 1 says it all
        return []
    failing = [f"({eq})" for eq, c in res.conditions.items() if not c.holds]
    what = f"{' and '.join(failing)} fail" if failing else "the re-check of the certificate fails"
    lines = [f"  at the ρ used ({num(res.rho)} 1/s) {what}: γ* is not a margin at that ρ."]
    if res.rho_rule == "user":
        lines.append(f"  choose ρ inside the window {rho_window_text(res.rho_interval)}, or let check "
                     "pick it (no --rho, no design.rho).")
    return lines


def repair_command_line(
    res: CheckResult, stiffness: tuple[float, float] | None = None, problem: Path | None = None
) -> str:
    """The ``lyapforce repair`` command that finds the nearest certified gains to ``res.gains``.

    Parameters
    ----------
    res : CheckResult
        The check of the gains.
    stiffness : (float, float), optional
        The stiffness range given to ``check``, N/m.
    problem : Path, optional
        The problem file given to ``check``: the command names it (its bounds, limits and
        stiffness range then come from it) instead of spelling out the bounds.

    Returns
    -------
    str
    """
    g, b = res.gains, res.bounds
    gains = gain_flags_text(g)
    if problem is not None:
        return f"lyapforce repair {shlex.quote(str(problem))} {gains}"
    line = f"lyapforce repair {gains} --lambda-max {num(b.lambda_max)} --phi {num(b.phi)}"
    if b.lambda_min is not None:
        line += f" --lambda-min {num(b.lambda_min)}"
    if stiffness is not None:
        line += f" --k-min {num(stiffness[0])} --k-max {num(stiffness[1])}"
    return line


def render_headline(  # noqa: ANN001 - lazily imported types
    res: CheckResult, lin=None, stiffness=None, *, kind: BoundsKind = BoundsKind.GIVEN, problem: Path | None = None,
    region=None, covers: str | None = None, sample_period: SamplePeriodStatus = SamplePeriodStatus.CONTINUOUS,
    sampled=None,
) -> str:
    """The verdict with its scope and, when not certified, what the linearised loop does and how to repair.

    Parameters
    ----------
    res : CheckResult
        The check.
    lin : LinearizedVerdict, optional
        The linearised verdict over the ranges (None when no stiffness range was given: then
        :func:`render_linearized` alone says how to get it).
    stiffness : (float, float), optional
        The stiffness range, N/m.
    kind : BoundsKind
        How the bounds were obtained (the verdict's scope depends on it).
    problem : Path, optional
        The problem file given to ``check`` (for the repair command).
    region : (RegionOfAttraction, float), optional
        The guaranteed region of initial conditions and its e_max, m
        (:func:`lyapforce.gains.region.problem_region`), shown when certified.
    covers : str, optional
        Which arm, box and IK branches the bounds cover (:func:`lyapforce.cli._common.coverage_text`).
    sample_period : SamplePeriodStatus
        The digital loop's status at the problem's T (``continuous``: no digital loop).
    sampled : SampledVerdict, optional
        Its verdict (:func:`lyapforce.gains.workflow.sample_period_verdict`).

    Returns
    -------
    str
    """
    lines = [
        f"verdict: {verdict_text(res, sample_period, sampled)}",
        f"  scope: {theorem_scope(kind, certified=res.certified).describe()}",
    ]
    if sampled is not None:
        lines.append(f"  {sampled_verdict_text(sampled, plain=True)}; {DIGITAL_EVIDENCE}")
        if sample_period is SamplePeriodStatus.VIOLATED:
            lines.append(f"  what to do: {sample_period.hint}")
    if covers is not None:
        lines.append(f"  covers: {covers}")
    if res.certified and region is not None:
        from lyapforce.cli._shared import region_line

        lines.append(region_line(*region))  # (region, e_max, whether e_max is assumed)
    if not res.certified:
        if lin is not None:  # without a stiffness range, the linearised paragraph says how to get it
            lines.append(
                f"  linearised loop over the ranges: {linearized_verdict_text(lin, LINEAR_SEARCH_ANY_SPD.short(), plain=True)}"
            )
        lines.append(f"  nearest certified gains, found by running: {repair_command_line(res, stiffness, problem)}")
    return "\n".join(lines)


#: What the digital loop's verdict rests on, after it on the headline.
DIGITAL_EVIDENCE = ("the linearised sampled-data loop, B and k frozen: evidence for the digital controller, "
                    "not a proof (the theorem of (41)-(43) is continuous-time)")


def exit_code(res: CheckResult, sample_period: SamplePeriodStatus = SamplePeriodStatus.CONTINUOUS) -> int:
    """``check``'s exit code: 0 when the gains are certified and a digital loop is not unstable, else 1.

    Parameters
    ----------
    res : CheckResult
        The check of (41)-(43).
    sample_period : SamplePeriodStatus
        The digital loop's status at the problem's T.

    Returns
    -------
    int
    """
    return EXIT_CERTIFIED if res.certified and sample_period.ok else EXIT_NOT_CERTIFIED


def verdict_text(res: CheckResult, sample_period: SamplePeriodStatus = SamplePeriodStatus.CONTINUOUS,
                 sampled=None) -> str:  # noqa: ANN001 - SampledVerdict, imported lazily
    """The headline's verdict with the exit code: CERTIFIED or not, and for a digital
    controller what the word covers (the conditions are the continuous-time theorem's).

    Parameters
    ----------
    res : CheckResult
        The check of (41)-(43).
    sample_period : SamplePeriodStatus
        The digital loop's status at the problem's T (``continuous``: no digital loop).
    sampled : SampledVerdict, optional
        Its verdict.

    Returns
    -------
    str
        ``"CERTIFIED (exit code 0)"``; for a digital controller, e.g. ``"CERTIFIED (exit code 0):
        conditions (41)-(43), for continuous time; the digital loop at T = 0.001 s is stable on its
        scan (below)"``.
    """
    code = f"(exit code {exit_code(res, sample_period)})"
    if sampled is None:
        return f"{'CERTIFIED' if res.certified else 'NOT certified'} {code}"
    loop = f"the digital loop at T = {num(sampled.sample_period, 's', 4)}"
    if not res.certified:
        return (f"NOT certified {code}: conditions (41)-(43) fail; {loop} is "
                f"{'stable' if sampled.stable else 'UNSTABLE'} on its scan (below)")
    if sample_period is SamplePeriodStatus.VIOLATED:
        return (f"NOT certified for this digital loop {code}: {loop} is UNSTABLE (below); conditions "
                "(41)-(43) hold, for continuous time only")
    return f"CERTIFIED {code}: conditions (41)-(43), for continuous time; {loop} is stable on its scan (below)"


@guarded
@override_flags()
def check_command(
    problem: CheckProblemArg = None,
    flags: Overrides = Overrides(),  # noqa: B008 - the override flags (override_flags)
    rho: Annotated[float | None, typer.Option("--rho", help="Use this ρ (1/s) instead of the rule.")] = None,
    as_json: JsonFlag = False,
    quiet: QuietFlag = False,
) -> None:
    """Check gains against the derived conditions (41)-(43): verdict, ρ window, slacks, margins.

    Gains: the flags, else the problem's [gains]. Bounds: --lambda-max/--phi, else the
    problem's [bounds] or those computed from its robot and workspace. Stiffness range:
    --k-min/--k-max, else a given problem file's. Without PROBLEM the built-in default problem
    is not used: the flags must give the gains and both --lambda-max and --phi.

    A problem with a sample period T > 0 (a digital controller, with its [sensor] and
    computation delay) has its digital loop judged too, as `lyapforce tune` judges given gains:
    the sampled-data loop at T on a scan of (β, k) over [λ_m, λ_M] × [k_min, k_max], evidence
    rather than a proof; (41)-(43) are the continuous-time theorem's. `lyapforce envelope` gives
    the loop's largest stable stiffness.

    Exit code: 0 when the gains are certified, 1 when they are valid input but not certified
    (also when the digital loop is unstable on its scan), 2 on bad input.
    """
    pb = None
    if problem is None:
        bounds, kind, stiffness, table = flags.plant_bounds(), BoundsKind.GIVEN, flags.stiffness(), None
    else:
        prob = _load_checked_problem(problem, flags)
        # no gains: refused before the bounds' work, pointing to the command that designs them
        flags.gains_over(prob.gains, f"the gains to check, or `lyapforce tune {problem}` to design them")
        pb = problem_bounds(prob, show_progress=False if (quiet or as_json) else None)
        bounds, kind, table = pb.plant, pb.kind, prob.gains
        stiffness = (prob.environment.stiffness_min, prob.environment.stiffness_max)
        if rho is None:
            rho = prob.design.rho
    gains = flags.gains_over(table, "the gains to check")
    rho = None if rho is None else positive_number("--rho", rho, unit="1/s")
    from lyapforce.analysis.conditions import (
        check,  # imported when the command runs, not for --help
    )

    res = check(gains, bounds, rho=rho, stiffness=stiffness)
    # The conditions are the continuous-time theorem's: a digital controller's loop at T is
    # judged as tune judges given gains (about 0.1-0.3 s).
    status, sampled = SamplePeriodStatus.CONTINUOUS, None
    if problem is not None and float(prob.simulation.sample_period) > 0:
        with stage("check: the digital loop at T (sampled-data scan)", quiet or as_json):
            status, sampled = sample_period_verdict(prob, bounds, gains)
    # Beside the certificate, the eigenvalue verdict of the linearised loop (27) over
    # the inertia bounds and the stiffness range; it needs the range, so only when one is given.
    lin = None
    if stiffness is not None:
        from lyapforce.analysis.linear import linearized_verdict

        lin = linearized_verdict(gains, bounds, stiffness)
    if as_json:
        emit_json(check_document(res, kind, pb, lin, repair_command=None if res.certified
                                 else repair_command_line(res, stiffness, problem),
                                 sample_period=status, sampled=sampled))
    else:
        region = None
        if problem is not None and res.certified and status.ok:  # the problem file gives the task and e_max
            from lyapforce.gains.region import problem_region

            found = problem_region(prob, gains, bounds)
            region = None if found is None else (*found, prob.workspace is None)
        covers = None if pb is None else coverage_text(pb.result, gains.kp, pb.ball_outside, kd=gains.kd)
        typer.echo(render_headline(res, lin, stiffness, kind=kind, problem=problem, region=region, covers=covers,
                                   sample_period=status, sampled=sampled))
        typer.echo("")
        six = pb is not None and pb.result.coordinates is not None
        typer.echo(render_check(res, per_unit_stiffness=stiffness is None, m=6 if six else 3,
                                digital=sampled is not None))
        typer.echo("")
        typer.echo(render_linearized(lin))
    code = exit_code(res, status)
    if code != EXIT_CERTIFIED:
        raise typer.Exit(code)


#: Suffixes of an exported parameter file (``lyapforce export --format json|yaml``).
EXPORTED_SUFFIXES = (".json", ".yaml", ".yml")


def _load_checked_problem(path: Path, flags: Overrides):  # noqa: ANN202 - Problem
    """The problem of a TOML file, or of an exported parameter file with its gains as ``[gains]``.

    An exported file (``.json``, ``.yaml``, ``.yml``) is read without evaluating anything
    (:func:`lyapforce.export.parameters.load_parameter_file`): its problem, hash-checked, and
    its gains; the override flags apply as to a problem file.
    """
    if Path(path).suffix.lower() not in EXPORTED_SUFFIXES:
        return flags.load(path)
    from dataclasses import replace

    from lyapforce.export.parameters import load_parameter_file

    exported = load_parameter_file(path)
    return flags.apply(replace(exported.problem, gains=exported.gains))


def render_linearized(lin) -> str:  # noqa: ANN001 - LinearizedVerdict or None
    """One paragraph on the linearised loop's eigenvalues (or how to get them).

    Parameters
    ----------
    lin : LinearizedVerdict or None
        The verdict, or None when no stiffness range was given.

    Returns
    -------
    str
    """
    if lin is None:
        return "linearised verdict: give --k-min/--k-max (and --lambda-min) to compute it."
    lm, lM = lin.lambda_range
    km, kM = lin.stiffness_range
    text = (
        f"linearised loop (27) at the equilibrium, B in [{num(lm)}, {num(lM)}] kg, k in [{num(km)}, {num(kM)}] N/m: "
        + linearized_verdict_text(lin, f"{lin.samples} sampled (B, k) pairs{', refined' if lin.refined else ''}; "
                                  "a search, not a proof, for anisotropic B", plain=True)
    )
    if lin.lambda_min_assumed:
        from lyapforce.analysis.closedloop import LAMBDA_MIN_ASSUMED_NOTE

        text += f"\n  {LAMBDA_MIN_ASSUMED_NOTE} (give --lambda-min for the true inertia range)."
    return text


def register(app: typer.Typer) -> None:
    """Add the ``check`` command to ``app``."""
    app.command("check")(check_command)
