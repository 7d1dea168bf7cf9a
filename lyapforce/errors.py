"""Exceptions raised by lyapforce.

Every error lyapforce raises on purpose subclasses :class:`LyapforceError`.
Where a built-in exception has the same meaning the error subclasses it too
(the python-control convention), so callers may catch either.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "LyapforceError",
    "SpecError",
    "RobotModelError",
    "SingularWorkspaceError",
    "UnreachableWorkspaceError",
    "SolverError",
    "InfeasibleError",
    "CertificateError",
    "SimulationError",
    "SolverInaccurateWarning",
    "BoundsCoverageWarning",
    "CacheWarning",
    "WorkLimitError",
    "ProofError",
    "ProofBudgetError",
    "ProofCoverageError",
    "ProofSingularError",
]


class LyapforceError(Exception):
    """Base class of every error raised by lyapforce."""


class SpecError(LyapforceError, ValueError):
    """Invalid user input: a gain, a bound, a problem-file field.

    Parameters
    ----------
    field : str
        Dotted name of the offending field (``"gains.kp"``, ``"limits.ki"``).
    message : str
        What is wrong and what to do about it.
    """

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}")


class RobotModelError(LyapforceError, ValueError):
    """A robot model cannot be built or queried (unknown frame or joint, bad URDF)."""


class SingularWorkspaceError(RobotModelError):
    """The workspace reaches a (near-)singular configuration, where B(x) is unbounded."""


class UnreachableWorkspaceError(SingularWorkspaceError):
    """A point of the workspace box is out of reach on the requested IK branch."""


class SolverError(LyapforceError, RuntimeError):
    """A convex solver failed or returned a status lyapforce cannot use."""


class InfeasibleError(SolverError):
    """No gains within the limits satisfy the certificate.

    Parameters
    ----------
    message : str
        Human-readable explanation.
    blocking : tuple of str
        The limits or requirements that block feasibility (e.g. ``("limits.kd.max",)``).
    suggestion : str
        What to relax.
    """

    def __init__(self, message: str, *, blocking: tuple[str, ...] = (), suggestion: str = "") -> None:
        self.blocking = tuple(blocking)
        self.suggestion = suggestion
        text = message
        if suggestion:
            text = f"{message} {suggestion}"
        super().__init__(text)


class CertificateError(LyapforceError):
    """A certificate did not pass its numeric re-check."""


class SimulationError(LyapforceError, RuntimeError):
    """A simulation could not be set up or run."""


class SolverInaccurateWarning(UserWarning):
    """A solver returned an ``*_inaccurate`` status; results are re-checked but flagged."""


class CacheWarning(UserWarning):
    """The disk cache cannot be used (its folder is a file): results are computed, not kept."""


class BoundsCoverageWarning(UserWarning):
    """The plant bounds do not cover the whole motion the certificate allows.

    Raised when the error ball ``‖x − x∞‖ ≤ e_max`` of the theorem leaves the workspace box
    the bounds were computed over: enlarge the box or lower ``workspace.e_max``.
    """


class WorkLimitError(SpecError):
    """Requested work (steps, runs, memory) exceeds a stated cap; the message gives the
    estimate and the flag that overrides the cap (:mod:`lyapforce.runtime.limits`)."""


class ProofError(LyapforceError):
    """The plant bounds could not be proved as asked (:func:`lyapforce.plant.proof.proven_bounds`).

    Parameters
    ----------
    message : str
        What failed and what to try.
    partial : ProvenBounds, optional
        The best proven bounds reached before the failure (valid bounds, but not within the
        requested gap); the message then quotes them.

    Attributes
    ----------
    partial : ProvenBounds or None
        As given.
    """

    def __init__(self, message: str, *, partial: Any = None) -> None:
        self.partial = partial
        if partial is not None:
            names = (("lambda_min", "λ_m"), ("lambda_max", "λ_M"), ("phi", "Φ"), ("sigma_min_J", "σ_min(J)"))
            # A partial λ_m that is not > 0 bounds nothing (an inertia is positive anyway).
            bounded = partial.lambda_min > 0
            gaps = ", ".join(f"{sym} {100 * getattr(partial, 'gap_' + k):.3g} %" for k, sym in names
                             if bounded or k != "lambda_min")
            # J of the point model (q = x) is dimensionless; of an arm, m/rad.
            unit = "" if getattr(partial, "robot", "") == "point" else " m/rad"
            lam = f"λ_m ≥ {partial.lambda_min:.6g} kg" if bounded else "λ_m not yet bounded away from 0"
            message = (
                f"{message} Best proven so far on branch {getattr(partial, 'branch', '?')} over "
                f"{partial.boxes} boxes: "
                f"{lam}, λ_M ≤ {partial.lambda_max:.6g} kg, "
                f"Φ ≤ {partial.phi:.6g} kg, σ_min(J) ≥ {partial.sigma_min_J:.4g}{unit} "
                f"(gaps to the sampled values: {gaps})."
            )
        super().__init__(message)


class ProofBudgetError(ProofError, RuntimeError):
    """The box or time budget ran out before every bound was within the tolerance."""


class ProofCoverageError(ProofError, RobotModelError):
    """Part of the box is not reachable on the branch (or within the joint limits)."""


class ProofSingularError(ProofError, SingularWorkspaceError):
    """σ_min(J) could not be bounded away from 0: the box touches or nears a singularity.

    Parameters
    ----------
    message : str
        What failed and what to try.
    x, q : (3,) tuple
        The point (m) and configuration where it could not.
    sigma : float
        σ_min(J) there (floating point).
    """

    def __init__(self, message: str, *, x: Any, q: Any, sigma: float) -> None:
        self.x, self.q, self.sigma = x, q, sigma
        super().__init__(message)


def interrupted(exc: BaseException) -> bool:
    """Whether ``exc`` is, or was caused by, a Ctrl-C (``KeyboardInterrupt``).

    A Ctrl-C that lands while a compiled (numba) kernel calls back into Python (numba
    unpickles its cached code and its exceptions that way) comes out as a ``SystemError``
    whose cause chain holds the ``KeyboardInterrupt``; callers treat both alike.
    """
    seen: set[int] = set()
    cur: BaseException | None = exc
    while cur is not None and id(cur) not in seen:
        if isinstance(cur, KeyboardInterrupt):
            return True
        seen.add(id(cur))
        cur = cur.__cause__ or cur.__context__
    return False
