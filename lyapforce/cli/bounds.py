"""``lyapforce bounds``: λ_m, λ_M and Φ of an arm over a workspace box, eqs. (28), (37).

A thin layer over :func:`lyapforce.bounds.compute_bounds`: it parses the flags into a
:class:`~lyapforce.spec.RobotSpec` and a :class:`~lyapforce.spec.Workspace`, runs the search
and prints the result (or its JSON). Defaults come from the built-in default problem.

``--branch`` (default ``worst``) picks the inverse-kinematics branch, defined geometrically
in :mod:`lyapforce.robots` (:data:`BRANCH_HELP`): ``worst`` bounds every branch that reaches
the whole box and reports the worst case, with the branch of each extreme and one
``branches`` entry per branch in ``--json``.
"""

from __future__ import annotations

import math
from pathlib import Path

import typer

from ..bounds import DEFAULT_SAMPLES, compute_bounds
from ..errors import SingularWorkspaceError, SpecError
from ..limits import check_samples
from ..robots import ARM_BRANCHES, SUGGESTED_WORKSPACES, WORST_BRANCH, load_robot
from ..spec import RobotSpec, Workspace, default_problem, validate_branch
from ._common import emit_json, fail, guarded

__all__ = ["register", "parse_workspace", "parse_names", "parse_floats", "bounds_command"]

ROBOTS = ("ur5", "panda", "puma560", "point")

#: What ``--branch`` means (the geometric definition of :mod:`lyapforce.robots`).
BRANCH_HELP = (
    f"IK branch: {WORST_BRANCH} (default: every branch that reaches the whole box, worst case) "
    f"or one of {', '.join(ARM_BRANCHES)}. Shoulder left: seen from above, looking from the "
    "waist (joint 1) axis towards the point, the plane in which joints 2-3 move the point lies "
    "to the left; elbow up: the elbow (joint 3) axis lies above the line from the shoulder "
    "(joint 2) axis to the point in that plane. The same test for built-ins and --urdf. An arm "
    "without lateral shoulder offset (panda) has front_up ... back_down, the point model single."
)


def parse_workspace(text: str) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Parse ``XMIN:XMAX,YMIN:YMAX,ZMIN:ZMAX`` (metres) into ``(lower, upper)``.

    Nothing is evaluated: each bound must be a plain decimal number.

    Raises
    ------
    SpecError
        Naming ``--workspace`` and what is wrong (format, a non-number, an inverted interval).
    """
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 3:
        raise SpecError(
            "--workspace",
            f"expected three intervals XMIN:XMAX,YMIN:YMAX,ZMIN:ZMAX (metres), got {len(parts)} in {text!r}.",
        )
    lo: list[float] = []
    hi: list[float] = []
    for axis, part in zip("xyz", parts, strict=True):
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


@guarded
def bounds_command(
    robot: str | None = typer.Option(
        None, "--robot", help="Built-in model: ur5, panda, puma560 or point (default: the default problem's)."
    ),
    urdf: Path | None = typer.Option(  # noqa: B008 - typer idiom
        None, "--urdf", help="A URDF file instead of a built-in (needs --frame, --lock)."
    ),
    frame: str | None = typer.Option(None, "--frame", help="Operational frame (overrides a built-in's)."),
    lock: str | None = typer.Option(None, "--lock", help="Joints to lock, comma-separated: J1,J2,..."),
    lock_values: str | None = typer.Option(None, "--lock-values", help="Values of the locked joints, rad (default 0)."),
    payload: float = typer.Option(0.0, "--payload", help="Point mass at the operational frame, kg."),
    workspace: str | None = typer.Option(
        None, "--workspace", help="Box XMIN:XMAX,YMIN:YMAX,ZMIN:ZMAX in the base frame, m (default: the default problem's, or the robot's reachable box)."
    ),
    e_max: float | None = typer.Option(None, "--e-max", help="Error radius e_max of (28), m (> 0)."),
    branch: str | None = typer.Option(None, "--branch", help=BRANCH_HELP),
    samples: int = typer.Option(DEFAULT_SAMPLES, "--samples", min=0, help="Sobol points besides the 27 structured ones."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of the Sobol sequence (>= 0)."),
    safety_factor: float = typer.Option(1.0, "--safety-factor", help=">= 1: multiplies λ_M and Φ, divides λ_m."),
    no_refine: bool = typer.Option(False, "--no-refine", help="Skip the local refinement of the extremes."),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
) -> None:
    """λ_m, λ_M and Φ of an arm over a workspace box (a sampled estimate), eqs. (28), (37).

    By default every IK branch that reaches the box is bounded and the worst case reported.
    """
    check_samples(samples)
    default = default_problem()
    if robot is not None and urdf is not None:
        fail("give either --robot or --urdf, not both.")
    if robot is not None and robot.lower() not in ROBOTS:
        fail(f"--robot: unknown robot {robot!r}; choose one of {', '.join(ROBOTS)} (or --urdf PATH).")
    if urdf is not None:
        if not frame:
            fail("--urdf needs --frame F (the operational frame).")
        spec = RobotSpec(
            name="urdf",
            urdf=str(urdf),
            frame=frame,
            lock=parse_names(lock),
            lock_values=parse_floats("--lock-values", lock_values),
            payload=payload,
        )
    else:
        name = (robot or (default.robot.name if default.robot else "ur5")).lower()
        spec = RobotSpec(
            name=name,
            frame=frame,
            lock=parse_names(lock),
            lock_values=parse_floats("--lock-values", lock_values),
            payload=payload,
        )
    dws = default.workspace or Workspace()
    suggested = workspace is None and spec.name in SUGGESTED_WORKSPACES
    if workspace is not None:
        lower, upper = parse_workspace(workspace)
    elif suggested:
        # The default problem's box does not fit this built-in (robots.SUGGESTED_WORKSPACES).
        lower, upper = SUGGESTED_WORKSPACES[spec.name]
        if not (quiet or as_json):
            box = ",".join(f"{a:g}:{b:g}" for a, b in zip(lower, upper, strict=True))
            typer.echo(f"note: no --workspace given; using {spec.name}'s reachable box {box}.", err=True)
    else:
        lower, upper = dws.lower, dws.upper
    if branch is not None:
        validate_branch("--branch", branch)
    ws = Workspace(
        lower=lower,
        upper=upper,
        e_max=dws.e_max if e_max is None else e_max,
        branch=dws.branch if branch is None else branch,
    )
    model = load_robot(spec)
    try:
        result = compute_bounds(
            model,
            ws,
            samples=samples,
            seed=seed,
            refine=not no_refine,
            safety_factor=safety_factor,
            show_progress=False if (quiet or as_json) else None,
        )
    except SingularWorkspaceError as exc:
        hint = ""
        if workspace is not None and spec.name in SUGGESTED_WORKSPACES:
            lo, hi = SUGGESTED_WORKSPACES[spec.name]
            box = ",".join(f"{a:g}:{b:g}" for a, b in zip(lo, hi, strict=True))
            hint = f" For {spec.name}, a reachable box is --workspace {box}."
        fail(f"{exc}{hint}")
        return
    if as_json:
        emit_json(result)
    else:
        typer.echo(result.summary())


def register(app: typer.Typer) -> None:
    """Add the ``bounds`` command to ``app``."""
    app.command(
        "bounds",
        help="λ_m, λ_M and Φ of an arm over a workspace box (sampled estimate), eqs. (28), (37).",
    )(bounds_command)
