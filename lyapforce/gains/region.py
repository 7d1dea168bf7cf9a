"""The guaranteed region of initial errors and speeds of a design (from V (29)).

Which region a command states for its gains: the region of attraction of
:func:`lyapforce.analysis.attraction.region_of_attraction` over the problem's workspace radius
e_max, or None when the gains have no ρ window under the bounds.
"""

from __future__ import annotations

from typing import Any

__all__ = ["problem_region", "guaranteed_region"]


def problem_region(problem, gains, plant):  # noqa: ANN001, ANN201 - Problem, Gains, PlantBounds
    """The region of attraction of ``gains`` on ``problem`` under ``plant``, or None.

    None when the gains have no ρ window (not certified) under the bounds.

    Parameters
    ----------
    problem : Problem
        Its environment (stiffness range), task and workspace (e_max).
    gains : Gains
        The gains.
    plant : PlantBounds
        λ_M and Φ, kg.

    Returns
    -------
    (RegionOfAttraction, float) or None
        The region and the e_max (m) it was computed for.
    """
    import dataclasses

    from lyapforce.analysis.attraction import region_of_attraction
    from lyapforce.errors import LyapforceError
    from lyapforce.spec import Workspace

    ws = problem.workspace
    e_max = float(next(f.default for f in dataclasses.fields(Workspace) if f.name == "e_max")) if ws is None else float(ws.e_max)
    try:
        return region_of_attraction(gains, plant, problem.environment, e_max, task=problem.task), e_max
    except LyapforceError:
        return None


def guaranteed_region(run: Any):  # noqa: ANN201 - RegionOfAttraction or None
    """The region of attraction of a certified design, or None (not certified, or no ρ window).

    Parameters
    ----------
    run : Design
        The design.

    Returns
    -------
    (RegionOfAttraction, float) or None
        The region and the e_max (m) it was computed for (:func:`problem_region`).
    """
    return problem_region(run.problem, run.gains, run.plant)
