"""``lyapforce validate``: check a problem file strictly, or print its JSON Schema.

A thin layer over :func:`lyapforce.spec.load_problem` (the one strict loader every command
uses) and :func:`lyapforce.spec.problem_json_schema`. It does no work beyond reading the
file, so it is safe in editors, pre-commit hooks and CI.
"""

from __future__ import annotations

from pathlib import Path

import typer

from lyapforce.cli._common import emit_json, guarded, load_problem_arg
from lyapforce.spec import Problem, problem_json_schema

__all__ = ["register", "validate_command"]


@guarded
def validate_command(
    problem: Path | None = typer.Argument(  # noqa: B008 - typer idiom
        None, help="TOML problem file; the built-in default when omitted."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the problem as read (defaults filled in) as JSON."),
    schema: bool = typer.Option(False, "--schema", help="Print the JSON Schema of problem files and exit."),
    quiet: bool = typer.Option(
        False, "--quiet", "-q", help="Print nothing when the file is valid (the exit code says it: 0, or 2 with "
        "the error on stderr)."
    ),
) -> None:
    """Check a problem file (types, keys, values) without running anything; exit 2 naming the field."""
    if schema:
        emit_json(problem_json_schema(), with_warnings=False)
        return
    prob = load_problem_arg(problem)
    if as_json:
        emit_json(prob, with_warnings=False)
    elif not quiet:
        typer.echo(f"{'the built-in default' if problem is None else str(problem)}: a valid problem ({prob.name}).")
        if prob.six_dof:  # the coordinates every 6-DOF output states, from the problem alone
            typer.echo(_six_dof_line(prob))


def _six_dof_line(prob: Problem) -> str:
    """The "6-DOF: position and orientation, coordinates …" line of a 6-DOF problem as read
    (:func:`lyapforce.plant.bounds.six_dof_text` on its pose box; no bounds are computed)."""
    from lyapforce.plant.bounds import six_dof_text

    box = prob.workspace.pose_box()
    return six_dof_text({
        "length_scale": box.coordinates.length_scale,
        "reference_orientation": box.coordinates.reference_orientation,
        "orientation_box": {"lower": box.orientation_lower, "upper": box.orientation_upper},
    })


def register(app: typer.Typer) -> None:
    """Add the ``validate`` command to ``app``.

    Parameters
    ----------
    app : typer.Typer
        The CLI application.
    """
    app.command("validate")(validate_command)
