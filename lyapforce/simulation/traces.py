"""Down-sampled time series of a simulation, small enough for a report or a JSON document.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np  # noqa: E402

from lyapforce.status import Controller

__all__ = [
    "Trace",
    "trace_of",
    "trace_of6",
]


@dataclass(frozen=True, eq=False)
class Trace:
    """The time series of one run that a simulation figure draws (down-sampled when asked).

    Parameters
    ----------
    t : ndarray
        Time, s.
    force : ndarray
        Normal contact force nᵀf, N.
    force_desired : float
        f_dn, N.
    normal_error : ndarray
        nᵀ(x − x∞), m (x∞ of (12)).
    tangential_error : ndarray
        ‖(I − nnᵀ)(x − x_d)‖, m.
    lyapunov : ndarray, optional
        V(t) of (29)–(30), J (None without a certificate ρ).
    in_contact : ndarray of bool
        Whether the end effector presses on the plane (penetration > 0).
    penetration : ndarray, optional
        nᵀ(x − x0), m.
    force_measured : ndarray, optional
        The controller's force measurement nᵀf_measured, N, when it differs from the true force.
    controller : Controller
        ``"paper"`` or ``"full"`` (colour and legend).
    rho : float, optional
        The ρ of V, 1/s.
    divergence : str, optional
        Why the run was stopped, with ``divergence_time``.
    divergence_time : float, optional
        When, s.
    sample_period : float
        The controller period T of the run, s (0: continuous time, where V is the proof's
        function while in contact; for a digital loop it is drawn for reference only).
    orientation_error : ndarray, optional
        ‖φ − φ_d‖, rad, of a 6-DOF run (x = (p, L·φ)); None for the 3-coordinate arm.
    """

    t: np.ndarray
    force: np.ndarray
    force_desired: float
    normal_error: np.ndarray
    tangential_error: np.ndarray
    lyapunov: np.ndarray | None
    in_contact: np.ndarray
    penetration: np.ndarray | None = None
    force_measured: np.ndarray | None = None
    controller: Controller = Controller.PAPER
    rho: float | None = None
    divergence: str | None = None
    divergence_time: float | None = None
    sample_period: float = 0.0
    orientation_error: np.ndarray | None = None


def _kept(n: int, points: int | None) -> np.ndarray:
    """Indices of about ``points`` evenly spaced samples of ``n`` (all of them when None)."""
    if points is None:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, min(int(points), n)).round().astype(int))


def trace_of(result: Any, points: int | None = None) -> Trace:
    """The :class:`Trace` of a :class:`lyapforce.simulation.simulate.SimulationResult`.

    Parameters
    ----------
    result : SimulationResult
        The run.
    points : int, optional
        Keep about this many evenly spaced samples (default: all).

    Returns
    -------
    Trace
    """
    s = result.summary
    t = np.asarray(result.t, dtype=float)
    idx = _kept(len(t), points)
    n = np.asarray(s.normal, dtype=float)
    x0 = np.asarray(s.point, dtype=float)
    x = np.asarray(result.x, dtype=float)[idx]
    f = np.asarray(result.f, dtype=float)[idx]
    fm = np.asarray(result.f_measured, dtype=float)[idx]
    x_d = np.asarray(result.x_d, dtype=float)
    x_d = x_d[idx] if x_d.ndim == 2 else np.broadcast_to(x_d, x.shape)
    tangential = (x - x_d) - np.outer((x - x_d) @ n, n)
    delta = x @ n - float(n @ x0)
    m = s.metrics
    return Trace(
        t=t[idx],
        force=f @ n,
        force_desired=float(np.asarray(s.f_d, dtype=float) @ n),
        normal_error=(x - np.asarray(result.x_inf, dtype=float)) @ n,
        tangential_error=np.linalg.norm(tangential, axis=1),
        lyapunov=None if result.V is None else np.asarray(result.V, dtype=float)[idx],
        in_contact=delta > 0.0,
        penetration=delta,
        force_measured=None if np.allclose(fm, f) else fm @ n,
        controller=Controller(s.controller),
        rho=s.rho,
        divergence=m.divergence_reason if m.diverged else None,
        divergence_time=m.divergence_time if m.diverged else None,
        sample_period=float(s.sample_period),
    )


def trace_of6(result: Any, points: int | None = None) -> Trace:
    """The :class:`Trace` of a 6-DOF run (:class:`lyapforce.simulation.arm6.Arm6Result`).

    The position part of x = (p, L·φ) gives the force, normal and tangential errors as for the
    3-coordinate arm; ``orientation_error`` is ‖φ − φ_d‖; ``lyapunov`` is the run's V(t) at m = 6
    (None when the run was not given ρ).

    Parameters
    ----------
    result : Arm6Result
        The run.
    points : int, optional
        Keep about this many evenly spaced samples (default: all).

    Returns
    -------
    Trace
    """
    s = result.summary
    t = np.asarray(result.t, dtype=float)
    idx = _kept(len(t), points)
    x = np.asarray(result.x, dtype=float)[idx]
    f = np.asarray(result.f, dtype=float)[idx, :3]
    n, x0 = np.asarray(s.normal, dtype=float), np.asarray(s.point, dtype=float)
    p, p_inf = x[:, :3], np.asarray(s.x_inf, dtype=float)[:3]
    L = float(s.coordinates["length_scale"])
    e = p - p_inf  # x∞ and x_d share their tangential part (12)
    tangential = e - np.outer(e @ n, n)
    pen = p @ n - float(n @ x0)
    m = s.metrics
    return Trace(
        t=t[idx],
        force=f @ n,
        force_desired=float(np.asarray(s.f_inf, dtype=float)[:3] @ n),
        normal_error=(p - p_inf) @ n,
        tangential_error=np.linalg.norm(tangential, axis=1),
        lyapunov=None if result.V is None else np.asarray(result.V, dtype=float)[idx],
        in_contact=pen > 0.0,
        penetration=pen,
        controller=Controller(s.controller),
        rho=result.rho,
        divergence=None if m is None or not m.diverged else m.divergence_reason,
        divergence_time=None if m is None or not m.diverged else m.divergence_time,
        sample_period=float(s.sample_period),
        orientation_error=np.linalg.norm(x[:, 3:] / L - np.asarray(s.phi_d, dtype=float), axis=1),
    )
