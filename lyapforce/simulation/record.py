"""The samples of one run of the arm's loop, as both engines return them.

The Python loops (:func:`lyapforce.simulation.simulate._run_digital`,
:func:`~lyapforce.simulation.simulate._run_continuous`) and the compiled core
(:func:`lyapforce.simulation.fastsim.run`) return the same :class:`RunRecord`, which
:func:`lyapforce.simulation.simulate.simulate` turns into its result. It lives apart from both
so that the Python loop does not import numba, and the compiled core nothing of the Python loop.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["RunRecord"]

Array = np.ndarray


class RunRecord(NamedTuple):
    """Trajectories of one run, trimmed to the samples recorded.

    ``t`` (N,), ``q``, ``qd``, ``x``, ``xdot``, ``f``, ``f_measured``, ``tau``,
    ``force_integral``, ``x_d`` (N, 3), ``J`` (N, 3, 3) as in ``simulate.SimulationResult``;
    when the run diverged, ``t_diverged`` is the time of the failing sample and ``x_diverged``,
    ``xdot_diverged`` its position and velocity (None otherwise).
    """

    t: Array
    q: Array
    qd: Array
    x: Array
    J: Array
    xdot: Array
    f: Array
    f_measured: Array
    tau: Array
    force_integral: Array
    x_d: Array
    t_diverged: float | None
    x_diverged: Array | None
    xdot_diverged: Array | None
