"""Exceptions raised by lyapforce.

Every error lyapforce raises on purpose subclasses :class:`LyapforceError`.
Where a built-in exception has the same meaning the error subclasses it too
(the python-control convention), so callers may catch either.
"""

from __future__ import annotations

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
    "WorkLimitError",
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


class WorkLimitError(SpecError):
    """Requested work (steps, runs, memory) exceeds a stated cap; the message gives the
    estimate and the flag that overrides the cap (:mod:`lyapforce.limits`)."""
