"""``lyapforce bounds``: λ_m, λ_M and Φ of an arm over a workspace box, eqs. (28), (37).

A thin layer over :func:`lyapforce.plant.bounds.compute_bounds`: it parses the flags into a
:class:`~lyapforce.spec.RobotSpec` and a :class:`~lyapforce.spec.Workspace`, runs the search
and prints the result (or its JSON). The optional PROBLEM file, as in the analysis commands,
gives the robot and the workspace (box, e_max, branch and method: ``method = "proven"`` proves);
the flags override them. Without it, defaults come from the built-in default problem.

``--branch`` (default ``worst``) picks the inverse-kinematics branch, defined geometrically
in :mod:`lyapforce.plant.robots` (:data:`BRANCH_HELP`): ``worst`` bounds every branch that reaches
the whole box and reports the worst case, with the branch of each extreme and one
``branches`` entry per branch in ``--json``.

``--proof`` proves the bounds instead (:func:`lyapforce.plant.proof.proven_bounds`): rigorous
λ_m, λ_M, Φ and σ_min(J) over the box on the branch(es), by branch and bound in validated
arithmetic, printed beside the sampled estimate with their relative gaps, the boxes and the
time (``--json``: ``kind = "proven"``). ``--x-inf X,Y,Z`` checks that the error ball
``‖x − x∞‖ ≤ e_max`` lies inside the box. Exit codes: 0 proven within ``--tol``; 2 bad input
(also an unreachable box, a singularity, an error ball leaving the box); 3
(:data:`EXIT_PROOF_INCOMPLETE`) a budget (``--time-limit``, ``--max-boxes``) ran out before
every gap was within ``--tol``: the best proven bounds so far are printed (valid bounds,
but looser than asked), never a sampled estimate in their place.

The point model's bounds are exact closed forms (``kind = "guaranteed"``); its J = I has no
σ_min(J) in m/rad to report.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import typer

from lyapforce.catalogue import ARM6_BRANCHES, builtin_names
from lyapforce.cli._common import emit_json, fail, flag_group, guarded, with_flag_groups
from lyapforce.errors import ProofBudgetError, SingularWorkspaceError, SpecError
from lyapforce.export.design_json import no_bounds_document, proven_bounds_document
from lyapforce.plant.bounds import DEFAULT_SAMPLES, compute_bounds
from lyapforce.plant.robots import (
    ARM_BRANCHES,
    SUGGESTED_WORKSPACES,
    WORST_BRANCH,
    Robot,
    load_robot,
)
from lyapforce.runtime.limits import check_samples
from lyapforce.spec import (
    Problem,
    RobotSpec,
    Workspace,
    default_problem,
    load_problem,
    validate_branch,
)

__all__ = [
    "register",
    "parse_workspace",
    "parse_names",
    "parse_floats",
    "bounds_command",
    "EXIT_PROOF_INCOMPLETE",
]

#: The built-in names ``--robot`` accepts (the one table, :data:`lyapforce.catalogue.BUILTIN_ROBOTS`).
ROBOTS = builtin_names()

#: Exit code of ``bounds --proof`` when a budget ran out before the gap target (the best
#: proven bounds so far are printed).
EXIT_PROOF_INCOMPLETE = 3

#: What ``--branch`` means (the geometric definition of :mod:`lyapforce.plant.robots`).
BRANCH_HELP = (
    f"IK branch: {WORST_BRANCH} (default: every branch that reaches the whole box, worst case) "
    f"or one of {', '.join(ARM_BRANCHES)}. Shoulder left: seen from above, looking from the "
    "waist (joint 1) axis towards the point, the plane in which joints 2-3 move the point lies "
    "to the left; elbow up: the elbow (joint 3) axis lies above the line from the shoulder "
    "(joint 2) axis to the point in that plane. The same test for built-ins and --urdf. An arm "
    "without lateral shoulder offset (panda) has front_up ... back_down, the point model single. "
    "Another --urdf arm (a SCARA, ...) has branches named by the signs of the joints that "
    "separate its IK solutions (e.g. q2+, q2-; revolute angles in [-pi, pi]), found at a few "
    "regular poses; worst bounds each one reached at the box centre, and the output names them. "
    f"With --dof 6 the wrist adds noflip/flip (the sign of (a4 x a5) . a6 of the last three axes): "
    f"{', '.join(ARM6_BRANCHES)} (a Panda made non-redundant: single)."
)


#: The components of φ, as messages name them (the problem file's errors too).
PHI_COMPONENTS = ("φ₁", "φ₂", "φ₃")


def parse_workspace(text: str, *, axes: tuple[str, str, str] = ("x", "y", "z"),
                    form: str = "XMIN:XMAX,YMIN:YMAX,ZMIN:ZMAX (metres)",
                    ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Parse ``XMIN:XMAX,YMIN:YMAX,ZMIN:ZMAX`` (metres) into ``(lower, upper)``.

    Nothing is evaluated: each bound must be a plain decimal number.

    Parameters
    ----------
    text : str
        The three intervals.
    axes : tuple of str
        The components' names in messages (``x``, ``y``, ``z`` of a position box).
    form : str
        The expected form, for a message about the number of intervals.

    Raises
    ------
    SpecError
        Naming ``--workspace`` and what is wrong (format, a non-number, an inverted interval).
    """
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 3:
        raise SpecError(
            "--workspace",
            f"expected three intervals {form}, got {len(parts)} in {text!r}.",
        )
    lo: list[float] = []
    hi: list[float] = []
    for axis, part in zip(axes, parts, strict=True):
        ends = part.split(":")
        if len(ends) != 2:
            raise SpecError("--workspace", f"interval for {axis} must be MIN:MAX, got {part!r}.")
        vals = []
        for end in ends:
            try:
                v = float(end)
            except ValueError:
                raise SpecError("--workspace", f"{end.strip()!r} in the {axis} interval is not a number.") from None
            if not math.isfinite(v):
                raise SpecError("--workspace", f"the {axis} interval must be finite, got {part!r}.")
            vals.append(v)
        if vals[0] > vals[1]:
            raise SpecError("--workspace", f"inverted {axis} interval {part!r}: MIN > MAX; swap them.")
        lo.append(vals[0])
        hi.append(vals[1])
    return (lo[0], lo[1], lo[2]), (hi[0], hi[1], hi[2])


def parse_names(text: str | None) -> tuple[str, ...]:
    """Comma-separated names (``J1,J2``) as a tuple, blanks dropped."""
    if not text:
        return ()
    return tuple(p.strip() for p in text.split(",") if p.strip())


def parse_floats(option: str, text: str | None) -> tuple[float, ...]:
    """Comma-separated numbers as a tuple of floats (no evaluation); an empty item is an error."""
    if text is None:
        return ()
    items = [p.strip() for p in text.split(",")]
    if any(not p for p in items):
        raise SpecError(option, f"{text!r} has an empty item; give numbers separated by commas, e.g. 0,1.57.")
    out = []
    for p in items:
        try:
            out.append(float(p))
        except ValueError:
            raise SpecError(option, f"{p!r} is not a number.") from None
    return tuple(out)


@flag_group
@dataclass(frozen=True)
class RobotFlags:
    """The arm: a built-in or a URDF, its frame, locked joints, payload and joint count."""
    robot: Annotated[str | None, typer.Option("--robot", help=f"Built-in model: {', '.join(ROBOTS)} (default: the problem's).")] = None
    urdf: Annotated[Path | None, typer.Option("--urdf", help="A URDF file instead of a built-in (needs --frame, --lock).")] = None
    frame: Annotated[str | None, typer.Option("--frame", help="Operational frame (overrides a built-in's).")] = None
    lock: Annotated[str | None, typer.Option("--lock", help="Joints to lock, comma-separated: J1,J2,...")] = None
    lock_values: Annotated[str | None, typer.Option("--lock-values", help="Values of the locked joints, rad (default 0).")] = None
    payload: Annotated[float | None, typer.Option("--payload", help="Point mass at the operational frame, kg (default: the problem's robot.payload, else 0).")] = None
    dof: Annotated[int | None, typer.Option("--dof", help="Active joints: 3 (position; the default) or 6 (position and orientation: ur5, "
        "puma560, or --urdf locked down to six joints).")] = None


@flag_group
@dataclass(frozen=True)
class BoxFlags:
    """The box bounded: position box, error radius, IK branch and, for 6 DOF, the orientation box."""
    workspace: Annotated[str | None, typer.Option("--workspace", help="Box XMIN:XMAX,YMIN:YMAX,ZMIN:ZMAX in the base frame, m (default: the default problem's, or the robot's reachable box).")] = None
    e_max: Annotated[float | None, typer.Option("--e-max", help="Error radius e_max of (28), m (> 0).")] = None
    branch: Annotated[str | None, typer.Option("--branch", help=BRANCH_HELP)] = None
    reference_orientation: Annotated[str | None, typer.Option("--reference-orientation", help="--dof 6: R0, the nominal tool orientation as a rotation vector "
        "RX,RY,RZ in the base frame, rad, of norm <= pi (tool pointing down: 3.14159,0,0; default 0,0,0).")] = None
    orientation_box: Annotated[str | None, typer.Option("--orientation-box", help="--dof 6: box A0:A1,B0:B1,C0:C1 of the components of phi, rad, where "
        "R = exp([phi]x) R0 (default 0:0,0:0,0:0: the orientation held at R0); every phi of it must have "
        "|phi| < pi.")] = None
    length_scale: Annotated[float | None, typer.Option("--length-scale", help="--dof 6: L > 0, m, of the orientation coordinates L*phi (default 0.1); "
        "the 6x6 bounds depend on it.")] = None


@flag_group
@dataclass(frozen=True)
class SearchFlags:
    """The sampled search: samples, seed, safety factor, refinement."""
    samples: Annotated[int, typer.Option("--samples", min=0, help="Sobol points besides the 27 structured ones.")] = DEFAULT_SAMPLES
    seed: Annotated[int, typer.Option("--seed", min=0, help="Seed of the Sobol sequence (>= 0).")] = 0
    safety_factor: Annotated[float, typer.Option("--safety-factor", help=">= 1: multiplies λ_M and Φ, divides λ_m.")] = 1.0
    no_refine: Annotated[bool, typer.Option("--no-refine", help="Skip the local refinement of the extremes.")] = False


@flag_group
@dataclass(frozen=True)
class ProofFlags:
    """The proof: on or off, its gap target and budgets, the equilibrium whose error ball must fit."""
    proof: Annotated[bool, typer.Option("--proof", help="Prove the bounds (validated arithmetic) instead of estimating them.")] = False
    tol: Annotated[float | None, typer.Option("--tol", help="--proof: relative gap target between the proven and sampled λ_m, λ_M and Φ (in (0, 1); default 0.05); σ_min(J) is proved positive and reported.")] = None
    time_limit: Annotated[float | None, typer.Option("--time-limit", help="--proof: budget in seconds, the sampled estimate included (> 0, at most 864000 = ten days; default 120).")] = None
    max_boxes: Annotated[int | None, typer.Option("--max-boxes", help="--proof: budget in boxes evaluated (>= 1; default 20000).")] = None
    x_inf: Annotated[str | None, typer.Option("--x-inf", help="--proof: equilibrium X,Y,Z (m) whose error ball ‖x − x∞‖ ≤ e_max must lie inside the box.")] = None


@guarded
@with_flag_groups
def bounds_command(
    problem: Path | None = typer.Argument(  # noqa: B008 - typer idiom
        None, help="TOML problem file whose [robot] and [workspace] (box, e_max, branch, method) are "
        "bounded; the flags override them. Without it: the built-in default problem's robot and box.",
        show_default=False,
    ),  # noqa: B008 - typer idiom
    *,
    arm: RobotFlags,
    box: BoxFlags,
    search: SearchFlags,
    proving: ProofFlags,
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
) -> None:
    """λ_m, λ_M and Φ of an arm over a workspace box, eqs. (28), (37).

    A sampled estimate by default (exact closed forms for the point model); with --proof (or
    workspace.method = "proven" in PROBLEM), proven bounds beside the sampled ones. By default
    every IK branch that reaches the box is bounded and the worst case reported. Exit code 3:
    --proof ran out of budget before the gap target (the best proven bounds so far are printed).
    """
    check_samples(search.samples)
    prob = None if problem is None else load_problem(problem)
    if prob is not None and prob.robot is None and arm.robot is None and arm.urdf is None:
        fail(f"{str(problem)!r} gives its bounds as numbers ([bounds]) and has no [robot] table to bound; "
             "add [robot] and [workspace] tables, or name a model with --robot or --urdf.")
    proof, budget, centre = _proof_request(prob, proving, search)
    default = default_problem()
    spec = _robot_spec(arm, box, prob, default)
    ws, dws = _workspace(box, prob, spec, default, quiet=quiet or as_json)
    six = _six_dof_flags(box, dws, arm.dof, spec)
    if six is not None:
        if centre is not None:
            fail("--x-inf: the error-ball check is not offered with --dof 6 yet (the ball lives in "
                 "x = (p, L·φ), six coordinates); drop --x-inf and check that the 6-D ball around the "
                 "equilibrium fits the pose box.")
        _bounds6(spec, arm.dof, ws, six, search, (proof, budget), as_json, quiet)
        return
    model = load_robot(spec)
    if proof:
        _prove(model, ws, spec, box.workspace, centre, budget, as_json, quiet)
        return
    try:
        result = compute_bounds(
            model, ws, samples=search.samples, seed=search.seed, refine=not search.no_refine,
            safety_factor=search.safety_factor, show_progress=False if (quiet or as_json) else None,
        )
    except SingularWorkspaceError as exc:
        fail(f"{exc}{_box_hint(spec, box.workspace)}")
        return
    if as_json:
        emit_json(result)
    else:
        typer.echo(result.summary())


def _proof_request(prob: Problem | None, proving: ProofFlags,
                   search: SearchFlags) -> tuple[bool, dict[str, float], tuple[float, ...] | None]:
    """Whether to prove (the flag, or ``workspace.method = "proven"``), its budget and ``--x-inf``;
    refuses proof flags without a proof and a safety factor with one."""
    proof = proving.proof
    if prob is not None and prob.workspace is not None and prob.workspace.method == "proven":
        proof = True  # workspace.method = "proven": the problem asks for proven bounds
    if proof and search.safety_factor != 1.0:
        fail("--safety-factor is a margin for a sampled estimate; proven bounds need none (drop it or --proof).")
    budget = {k: v for k, v in (("tol", proving.tol), ("time_limit", proving.time_limit),
                                ("max_boxes", proving.max_boxes)) if v is not None}
    x_inf = proving.x_inf
    if not proof and (x_inf is not None or budget):
        given = ", ".join(f"--{k.replace('_', '-')}" for k in ([*budget] + (["x_inf"] if x_inf else [])))
        fail(f"{given} only appl{'ies' if ',' not in given else 'y'} to --proof; add --proof (or drop {given}).")
    centre = parse_floats("--x-inf", x_inf) if x_inf is not None else None
    if centre is not None and len(centre) != 3:
        fail(f"--x-inf: expected three coordinates X,Y,Z (m), got {len(centre)}.")
    return proof, budget, centre


def _robot_spec(arm: RobotFlags, box: BoxFlags, prob: Problem | None, default: Problem) -> RobotSpec:
    """The arm bounded: ``--urdf``, the problem's robot with the flags in place of its values, or
    a built-in (``--robot``, else the default problem's)."""
    robot, urdf, frame, lock, lock_values, payload = (
        arm.robot, arm.urdf, arm.frame, arm.lock, arm.lock_values, arm.payload)
    if robot is not None and urdf is not None:
        fail("give either --robot or --urdf, not both.")
    if robot is not None and robot.lower() not in ROBOTS:
        fail(f"--robot: unknown robot {robot!r}; choose one of {', '.join(ROBOTS)} (or --urdf PATH).")
    if urdf is not None:
        if not frame:
            fail("--urdf needs --frame F (the operational frame).", field="--frame")
        if box.workspace is None and (prob is None or prob.workspace is None):
            fail(
                "--urdf needs --workspace XMIN:XMAX,YMIN:YMAX,ZMIN:ZMAX (m, in the arm's base frame): "
                "the default problem's box belongs to the UR5 and says nothing about another arm.",
                field="--workspace",
            )
        return RobotSpec(
            name="urdf",
            urdf=str(urdf),
            frame=frame,
            lock=parse_names(lock),
            lock_values=parse_floats("--lock-values", lock_values),
            payload=0.0 if payload is None else payload,
        )
    if robot is None and prob is not None and prob.robot is not None:
        # the problem's robot, with the flags given put in place of its own values
        base = prob.robot
        return RobotSpec(
            name=base.name,
            urdf=base.urdf,
            frame=base.frame if frame is None else frame,
            lock=base.lock if lock is None else parse_names(lock),
            lock_values=base.lock_values if lock_values is None and lock is None
            else parse_floats("--lock-values", lock_values),
            payload=base.payload if payload is None else payload,
            dof=base.dof,
        )
    name = (robot or (default.robot.name if default.robot else "ur5")).lower()
    return RobotSpec(
        name=name,
        frame=frame,
        lock=parse_names(lock),
        lock_values=parse_floats("--lock-values", lock_values),
        payload=0.0 if payload is None else payload,
    )


def _workspace(box: BoxFlags, prob: Problem | None, spec: RobotSpec, default: Problem, *,
               quiet: bool) -> tuple[Workspace, Workspace]:
    """The position box bounded (``--workspace``, the problem's, a built-in's reachable box, or the
    default problem's) with its error radius and branch, and the workspace it came from."""
    own_box = prob is not None and prob.workspace is not None
    # a problem's own box is its workspace; the built-in default's box fits only the UR5
    dws = prob.workspace if own_box else (default.workspace or Workspace())  # type: ignore[union-attr]
    suggested = box.workspace is None and not own_box and spec.name in SUGGESTED_WORKSPACES
    if box.workspace is not None:
        lower, upper = parse_workspace(box.workspace)
    elif suggested:
        # The default problem's box does not fit this built-in (robots.SUGGESTED_WORKSPACES).
        lower, upper = SUGGESTED_WORKSPACES[spec.name]
        if not quiet:
            text = ",".join(f"{a:g}:{b:g}" for a, b in zip(lower, upper, strict=True))
            typer.echo(f"note: no --workspace given; using {spec.name}'s reachable box {text}.", err=True)
    else:
        lower, upper = dws.lower, dws.upper
    if box.branch is not None:
        validate_branch("--branch", box.branch)
    ws = Workspace(
        lower=lower,
        upper=upper,
        e_max=dws.e_max if box.e_max is None else box.e_max,
        branch=dws.branch if box.branch is None else box.branch,
    )
    return ws, dws


def _six_dof_flags(box: BoxFlags, dws: Workspace, dof: int | None,
                   spec: RobotSpec) -> dict[str, Any] | None:
    """The orientation flags of a 6-DOF run (a 6-DOF problem's own pose box, the flags given in
    its place), or None for a 3-DOF run, which refuses them."""
    six = {"--reference-orientation": box.reference_orientation, "--orientation-box": box.orientation_box,
           "--length-scale": box.length_scale}
    if dof is not None and dof not in (3, 6):
        fail(f"--dof: {dof} active joints is not offered; use 3 (position) or 6 (position and orientation).")
    if (dof or spec.dof) == 6:
        if dws.six_dof_keys:
            fmt = ",".join
            six = {
                "--reference-orientation": box.reference_orientation
                or fmt(repr(v) for v in dws.reference_orientation),  # type: ignore[union-attr]
                "--orientation-box": box.orientation_box
                or fmt(f"{a!r}:{b!r}" for a, b in dws.orientation_box),  # type: ignore[union-attr]
                "--length-scale": dws.length_scale if box.length_scale is None else box.length_scale,
            }
        return six
    given6 = [k for k, v in six.items() if v is not None]
    if given6:
        fail(f"{', '.join(given6)} only appl{'ies' if len(given6) == 1 else 'y'} to --dof 6 (position and "
             "orientation); add --dof 6 or drop them.")
    return None


def parse_intervals(option: str, text: str) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """``A0:A1,B0:B1,C0:C1`` (rad, the components φ₁, φ₂, φ₃ of φ) into ``(lower, upper)``;
    errors name ``option`` and the component."""
    try:
        return parse_workspace(text, axes=PHI_COMPONENTS, form="A0:A1,B0:B1,C0:C1 (rad)")
    except SpecError as exc:
        raise SpecError(option, exc.message) from None


def _bounds6(
    spec: RobotSpec, dof: int | None, ws: Workspace, six: dict, search: SearchFlags,
    proving: tuple[bool, dict[str, float]], as_json: bool, quiet: bool,
) -> None:
    """``bounds --dof 6``: the 6×6 B over a pose box (:func:`lyapforce.plant.bounds.compute_pose_bounds`,
    or with ``--proof`` :func:`lyapforce.plant.proof6.proven_pose_bounds`)."""
    import dataclasses

    from lyapforce.plant.bounds import compute_pose_bounds
    from lyapforce.plant.operational import load_arm6
    from lyapforce.spec import OperationalCoordinates, PoseBox

    proof, budget = proving
    try:
        spec6 = dataclasses.replace(spec, dof=6)
    except SpecError as exc:
        fail(f"--dof: {exc.message}")
        return
    r0 = (0.0, 0.0, 0.0)
    if six["--reference-orientation"] is not None:
        vals = parse_floats("--reference-orientation", six["--reference-orientation"])
        if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
            fail(f"--reference-orientation: expected three finite numbers RX,RY,RZ (rad), got {six['--reference-orientation']!r}.")
        r0 = (vals[0], vals[1], vals[2])
    lo, hi = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    if six["--orientation-box"] is not None:
        lo, hi = parse_intervals("--orientation-box", six["--orientation-box"])
    flags = {"workspace.length_scale": "--length-scale", "workspace.orientation_box": "--orientation-box",
             "workspace.reference_orientation": "--reference-orientation"}
    try:
        L = six["--length-scale"]
        coords = OperationalCoordinates(r0, 0.1 if L is None else L)
        box = PoseBox(ws, lo, hi, coords)
    except SpecError as exc:
        fail(f"{flags.get(exc.field, exc.field)}: {exc.message}")
        return
    arm = load_arm6(spec6, coords)
    if proof:
        _prove6(arm, box, budget, as_json, quiet)
        return
    result = compute_pose_bounds(
        arm, box, samples=search.samples, seed=search.seed, refine=not search.no_refine,
        safety_factor=search.safety_factor,
        show_progress=False if (quiet or as_json) else None,
    )
    if as_json:
        emit_json(result)
    else:
        typer.echo(result.summary())


def _box_hint(spec: RobotSpec, workspace: str | None) -> str:
    """A reachable box to suggest after a refused one, for a built-in with one."""
    if workspace is None or spec.name not in SUGGESTED_WORKSPACES:
        return ""
    lo, hi = SUGGESTED_WORKSPACES[spec.name]
    box = ",".join(f"{a:g}:{b:g}" for a, b in zip(lo, hi, strict=True))
    return f" For {spec.name}, a reachable box is --workspace {box}."


def _prove(
    model: Robot,
    ws: Workspace,
    spec: RobotSpec,
    workspace: str | None,
    centre: tuple[float, ...] | None,
    budget: dict[str, float],
    as_json: bool,
    quiet: bool,
) -> None:
    """``bounds --proof``: proven bounds beside the sampled ones, or the best proven so far."""
    from lyapforce.plant.proof import proven_bounds  # only when proving

    def spec_error(exc: SpecError) -> None:
        if exc.field in ("x_inf", "tol", "time_limit", "max_boxes"):
            fail(f"--{exc.field.replace('_', '-')}: {exc.message}")
        raise exc

    _run_proof(lambda: proven_bounds(model, ws, x_inf=centre, **budget),  # type: ignore[arg-type]
               f"proving bounds for {model.name} over the box", budget, as_json, quiet,
               spec_error=spec_error, singular=lambda exc: f"{exc}{_box_hint(spec, workspace)}")


def _prove6(arm: Any, box: Any, budget: dict[str, float], as_json: bool, quiet: bool) -> None:
    """``bounds --dof 6 --proof``: proven 6×6 bounds over the pose box, or the best proven so far."""
    from lyapforce.plant.proof6 import proven_pose_bounds

    flags = {"workspace.orientation_box": "--orientation-box", "workspace": "--workspace",
             "tol": "--tol", "time_limit": "--time-limit", "max_boxes": "--max-boxes"}
    _run_proof(lambda: proven_pose_bounds(arm, box, **budget),  # type: ignore[arg-type]
               f"proving 6-DOF bounds for {arm.name} over the pose box", budget, as_json, quiet,
               spec_error=lambda exc: fail(f"{flags.get(exc.field, exc.field)}: {exc.message}"),
               singular=str)


def _run_proof(prove: Callable[[], Any], label: str, budget: dict[str, float], as_json: bool, quiet: bool,
               *, spec_error: Callable[[SpecError], None], singular: Callable[[Exception], str]) -> None:
    """Check the budget, announce, run ``prove`` and print its result (both arm models' proofs).

    A proof out of budget prints its valid, looser bounds (``complete: false`` with ``--json``)
    and exits :data:`EXIT_PROOF_INCOMPLETE`; a budget refused before any work names its flag.
    """
    from lyapforce.plant.proof import (
        BUDGET_HINT,
        DEFAULT_MAX_BOXES,
        DEFAULT_TIME_LIMIT,
        check_budget,
    )

    try:  # before any work (and before the line announcing it)
        check_budget(**budget)  # type: ignore[arg-type]
    except SpecError as exc:
        fail(f"--{exc.field.replace('_', '-')}: {exc.message}")
    if not (quiet or as_json):
        typer.echo(
            f"{label} (budget {budget.get('time_limit', DEFAULT_TIME_LIMIT):g} s, "
            f"{budget.get('max_boxes', DEFAULT_MAX_BOXES):d} boxes)...",
            err=True,
        )
    try:
        result = prove()
    except SpecError as exc:
        spec_error(exc)
        return
    except SingularWorkspaceError as exc:
        fail(singular(exc))
        return
    except ProofBudgetError as exc:
        # Valid proven bounds, looser than asked: reported as such, never as a full proof.
        text = str(exc).replace(BUDGET_HINT, "raise --time-limit or --max-boxes, loosen --tol, or shrink the box")
        if as_json:  # the best bounds proved so far, or a document saying there are none yet
            emit_json(proven_bounds_document(exc.partial, complete=False, error=str(exc))
                      if exc.partial is not None else no_bounds_document(text))
        fail(text, EXIT_PROOF_INCOMPLETE)
        return
    if as_json:
        emit_json(proven_bounds_document(result, complete=True))
    else:
        typer.echo(result.summary())


def register(app: typer.Typer) -> None:
    """Add the ``bounds`` command to ``app``."""
    app.command(
        "bounds",
        help="λ_m, λ_M and Φ of an arm over a workspace box (sampled estimate, or proven with "
        "--proof), eqs. (28), (37).",
    )(bounds_command)
