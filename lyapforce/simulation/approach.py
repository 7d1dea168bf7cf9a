"""The approach to the surface: bounce-free set-point speeds and the impact map.

Runs of the point model (mass β on the plane of stiffness k, the digital law with its
integral variant and sensor) from a start offset in free space, through
:func:`lyapforce.simulation.simulate.simulate`: :func:`approach_runs` (a grid of runs),
:func:`approach_speed_max` (the largest set-point speed whose runs neither lose contact after
the impact nor exceed ``design.max_force``), :func:`confirm_approach` (a scan at one speed)
and :func:`impact_map` (peak force over speed × stiffness). Outside the theorem, which
assumes permanent contact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from lyapforce.analysis.closedloop import inertia_range
from lyapforce.analysis.sampled import discretize, filter_state_space, sensor_chain, spectral_radius
from lyapforce.analysis.stiffness import _normal_plant
from lyapforce.derivation.results import control_laws
from lyapforce.errors import SpecError
from lyapforce.spec import ControllerSpec, Gains, IntegralVariant, PlantBounds, Problem, to_dict
from lyapforce.status import EnvelopeStatus
from lyapforce.tolerances import SAMPLED_SPECTRAL_RTOL

__all__ = [
    "ApproachTask",
    "approach_task",
    "SPEED_RANGE",
    "FIGURE_STIFFNESS",
    "CONTINUOUS_APPROACH_PERIOD",
    "ApproachRuns",
    "approach_runs",
    "ApproachLimit",
    "ApproachAtSpeed",
    "approach_at_speed",
    "approach_speed_max",
    "ApproachCheck",
    "confirm_approach",
    "ImpactMap",
    "impact_map",
]


#: Set-point speeds scanned for the approach, m/s.
SPEED_RANGE = (5.0e-3, 2.0)


FIGURE_STIFFNESS = (1.0e3, 1.0e7)


#: Period of the digital loop standing in for a continuous-time controller (T = 0) in the
#: approach analysis, s.
CONTINUOUS_APPROACH_PERIOD = 1.0e-4


#: A run whose penetration or speed exceeds these is stopped as diverged (m, m/s).
_DIVERGED = 1.0


@dataclass(frozen=True)
class ApproachTask:
    """The loop and the task of an approach run: what :func:`approach_runs` simulates.

    Parameters
    ----------
    T : float
        Sample period, s.
    f_dn : float
        Desired normal force, N.
    setpoint_depth : float
        ``n^T(x_d - x_0)``, m (> 0: behind the surface).
    start_offset : float
        Distance of the start from the surface, m (> 0).
    settle : float
        Time simulated after each impact, s.
    sensor : SensorSpec, optional
        Filter and delay (noise is not part of the linear analysis).
    controller : ControllerSpec, optional
        The integral variant (default ``always``).
    """

    T: float
    f_dn: float
    setpoint_depth: float
    start_offset: float
    settle: float
    sensor: Any = None
    controller: ControllerSpec | None = None


@dataclass(frozen=True, eq=False)
class ApproachRuns:
    """Outcomes of the linearised normal loop for a batch of (β, k, speed) (arrays, one per run).

    Attributes
    ----------
    beta, stiffness, speed : ndarray
        Inertia (kg), stiffness (N/m) and set-point speed (m/s) of each run.
    peak_force : ndarray
        Largest normal force after the impact, N (at the samples; inf when diverged).
    lost_contact : ndarray of bool
        A sample after the impact with penetration < 0.
    impacted : ndarray of bool
        Whether the arm reached the surface within the run.
    impact_speed : ndarray
        Speed at the impact instant, m/s.
    impact_integral : ndarray
        The force integral held at the impact, N s.
    impact_time : ndarray
        Time from the start to the impact, s.
    max_force : float or None
        The force limit applied, N.
    """

    beta: np.ndarray
    stiffness: np.ndarray
    speed: np.ndarray
    peak_force: np.ndarray
    lost_contact: np.ndarray
    impacted: np.ndarray
    impact_speed: np.ndarray
    impact_integral: np.ndarray
    impact_time: np.ndarray
    max_force: float | None

    @property
    def ok(self) -> np.ndarray:
        """Runs that hit, never lost contact and stayed at or below ``max_force``."""
        good = self.impacted & ~self.lost_contact & np.isfinite(self.peak_force)
        if self.max_force is not None:
            good &= self.peak_force <= self.max_force
        return good


def approach_runs(
    gains: Gains,
    beta: Any,
    stiffness: Any,
    speed: Any,
    *,
    task: ApproachTask,
    max_force: float | None = None,
    engine: str = "auto",
) -> ApproachRuns:
    r"""The exact response of the linearised normal loop from rest in free space, batched.

    For each run: the point mass β starts at rest ``start_offset`` m before the plane
    (penetration ``y = -start_offset``), the set point starts there and moves into the
    surface at ``speed`` m/s up to the penetration ``setpoint_depth`` = ``n^T(x_d - x_0)``.
    The digital law at T, along n,

    .. math::

        u - g = -k_D v + k_P (y_r - y) + f_d + k_F (f_d - m) + k_I I,

    with ``m`` the measured force (sensor chain of :func:`lyapforce.analysis.sampled.sensor_chain` on
    ``f = k y`` after the impact, 0 before) and ``I`` updated as the variant says, drives the
    exact ZOH plant :func:`_normal_plant`. The impact instant within a sample is exact (free
    flight under the held command is a parabola); from it the held command acts on the
    spring for the rest of the sample. Each run continues ``settle`` s after its impact.

    Parameters
    ----------
    gains : Gains
        Controller gains.
    beta, stiffness, speed : array_like
        Broadcast together: inertia (kg), stiffness (N/m), set-point speed (m/s, > 0).
    task : ApproachTask
        The loop and the task of the runs: T, force, set-point depth, start offset,
        settling time, sensor and integral variant.
    max_force : float, optional
        Force limit of :attr:`ApproachRuns.ok`, N.
    engine : {"auto", "compiled", "numpy"}
        The sample loop: compiled (:mod:`lyapforce.simulation.fastapproach`; "auto" when numba is
        available) or the numpy step on the whole batch (the reference; they agree to rounding).

    Returns
    -------
    ApproachRuns
    """
    if engine not in ("auto", "compiled", "numpy"):
        raise SpecError("engine", f"unknown approach engine {engine!r}; use 'auto', 'compiled' or 'numpy'.")
    T, setpoint_depth = task.T, task.setpoint_depth
    start_offset, settle = task.start_offset, task.settle
    b_arr, k_arr, v_arr = (np.asarray(a, dtype=float).ravel() for a in
                           np.broadcast_arrays(beta, stiffness, speed))
    if start_offset <= 0:
        raise SpecError("simulation.start_offset", "the approach needs a start off the surface (> 0 m).")
    if np.any(v_arr <= 0):
        raise SpecError("speed", "set-point speeds must be > 0 m/s.")
    loop = _approach_loop(gains, b_arr, k_arr, task)
    st = _ApproachState.at_rest(loop, b_arr.size, start_offset)
    st.t_end = (start_offset + max(setpoint_depth, 0.0)) / v_arr + settle + 1.0
    steps = int(math.ceil(float(np.max(st.t_end)) / T)) + 1
    from lyapforce.simulation import fastapproach as _fa

    if engine == "compiled" or (engine == "auto" and _fa.is_available()):
        _compiled_runs(loop, st, steps, b_arr, k_arr, v_arr, task)
    else:
        for j in range(steps):
            if not _approach_step(loop, st, j, b_arr, k_arr, v_arr, task):
                break
    return ApproachRuns(b_arr, k_arr, v_arr, st.peak, st.lost, st.contact, st.v_imp, st.i_imp, st.t_imp,
                        max_force)


@dataclass(frozen=True, eq=False)
class _ApproachLoop:
    """The fixed parts of a batch of approach runs: sensor chain, plants per run, gains and law switches."""

    As: np.ndarray
    bs: np.ndarray
    cs_row: np.ndarray
    ds: float
    analog: tuple | None
    nx: int
    Pf: np.ndarray
    Gf: np.ndarray
    Pc: np.ndarray
    Gc: np.ndarray
    gains: Gains
    variant: IntegralVariant
    limit: float
    thr: float
    late: bool


def _contact_plant(bk: float, kk: float, t: float, analog: tuple | None, nx: int) -> tuple[np.ndarray, np.ndarray]:
    """The exact ZOH plant in contact over ``t`` s: (y, v), with the analog filter's state when there is one."""
    P2, G2 = _normal_plant(bk, kk, t)
    if analog is None:
        return P2, G2
    Af, Bf, _ = analog
    A = np.zeros((nx, nx))
    A[0, 1] = 1.0
    A[1, 0] = -kk / bk
    A[2:, 0] = Bf[:, 0] * kk
    A[2:, 2:] = Af
    Bc = np.zeros((nx, 1))
    Bc[1, 0] = 1.0 / bk
    P, G = discretize(A, Bc, t)
    return P, G[:, 0]


def _approach_loop(gains: Gains, b_arr: np.ndarray, k_arr: np.ndarray, task: ApproachTask) -> _ApproachLoop:
    """Setup of :func:`approach_runs`: the sensor chain and one plant per distinct β (free) and (β, k) (contact)."""
    T, sensor = task.T, task.sensor
    cs = task.controller or ControllerSpec()
    As, Bs, Cs, Ds = sensor_chain(sensor, T)
    analog = filter_state_space(sensor) if (sensor is not None and getattr(sensor, "analog", False)) else None
    na = 0 if analog is None else analog[0].shape[0]
    nx = 2 + na  # (y, v) and the analog filter's state (its input: the force k y)
    nb = b_arr.size
    free_cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}
    cont_cache: dict[tuple[float, float], tuple[np.ndarray, np.ndarray]] = {}
    Pf = np.zeros((nb, nx, nx))
    Gf = np.zeros((nb, nx))
    Pc = np.empty((nb, nx, nx))
    Gc = np.empty((nb, nx))
    for i in range(nb):
        bk, kk = float(b_arr[i]), float(k_arr[i])
        if bk not in free_cache:
            free_cache[bk] = _normal_plant(bk, 0.0, T)
        if (bk, kk) not in cont_cache:
            cont_cache[(bk, kk)] = _contact_plant(bk, kk, T, analog, nx)
        Pf[i, :2, :2], Gf[i, :2] = free_cache[bk]  # free flight: no force, the filter at rest
        Pc[i], Gc[i] = cont_cache[(bk, kk)]
    return _ApproachLoop(
        As=As, bs=Bs[:, 0], cs_row=Cs[0], ds=float(Ds[0, 0]), analog=analog, nx=nx,
        Pf=Pf, Gf=Gf, Pc=Pc, Gc=Gc, gains=gains, variant=cs.integral, limit=cs.integral_limit,
        thr=cs.threshold(task.f_dn), late=cs.computation_delay == 1,
    )


@dataclass(eq=False)
class _ApproachState:
    """The batch's state between samples and what has been read from it so far (arrays, one per run)."""

    X: np.ndarray
    integ: np.ndarray
    S: np.ndarray
    w_prev: np.ndarray | None
    contact: np.ndarray
    done: np.ndarray
    peak: np.ndarray
    lost: np.ndarray
    t_imp: np.ndarray
    v_imp: np.ndarray
    i_imp: np.ndarray
    t_end: np.ndarray

    @classmethod
    def at_rest(cls, loop: _ApproachLoop, nb: int, start_offset: float) -> _ApproachState:
        X = np.zeros((nb, loop.nx))
        X[:, 0] = -float(start_offset)
        return cls(
            X=X, integ=np.zeros(nb), S=np.zeros((nb, loop.As.shape[0])), w_prev=None,
            contact=np.zeros(nb, dtype=bool), done=np.zeros(nb, dtype=bool), peak=np.zeros(nb),
            lost=np.zeros(nb, dtype=bool), t_imp=np.full(nb, np.nan), v_imp=np.full(nb, np.nan),
            i_imp=np.full(nb, np.nan), t_end=np.zeros(nb),
        )


def _approach_step(
    loop: _ApproachLoop, st: _ApproachState, j: int, b_arr: np.ndarray, k_arr: np.ndarray,
    v_arr: np.ndarray, task: ApproachTask,
) -> bool:
    """Sample ``j`` of :func:`approach_runs` on every active run; False when none is left active."""
    T, f_dn, setpoint_depth, start_offset = task.T, task.f_dn, task.setpoint_depth, task.start_offset
    kp, kd, kf, ki = loop.gains.kp, loop.gains.kd, loop.gains.kf, loop.gains.ki
    laws = control_laws()  # cached
    analog, contact = loop.analog, st.contact
    t = j * T
    active = ~st.done
    if not active.any():
        return False
    X = st.X
    y, v = X[:, 0], X[:, 1]
    yr = np.minimum(-start_offset + v_arr * t, setpoint_depth)
    # 1. sense: the force k y, or the analog filter's output (its state is 0 in free space)
    if analog is None:
        r = np.where(contact, k_arr * y, 0.0)
    else:
        r = X[:, 2:] @ analog[2][0]
    # 2.-3. delay line and digital filter
    m = st.S @ loop.cs_row + loop.ds * r
    # 4. command from the integral before its update: u_i of (16) along n (the point mass has
    # no gravity term), the derivation's component form on every run at once
    w = laws.component(kp, kd, kf, ki, y, v, yr, f_dn, m, st.integ, 0.0)
    # 5. integral update, the derivation's rectangle rule, as the variant says
    stepped = laws.integral(T, st.integ, f_dn, m)
    if loop.variant == IntegralVariant.ALWAYS:
        st.integ = stepped
    elif loop.variant == IntegralVariant.IN_CONTACT:
        st.integ = np.where(m > loop.thr, stepped, st.integ)
    else:
        st.integ = np.clip(stepped, -loop.limit, loop.limit)
    st.S = st.S @ loop.As.T + np.outer(r, loop.bs)
    # 6. computation delay: the command of the previous sample is held (w_0 on the first)
    if loop.late:
        w, st.w_prev = (w if st.w_prev is None else st.w_prev), w
    # 7. plant over one period under the held command
    X_c = np.einsum("nij,nj->ni", loop.Pc, X) + loop.Gc * w[:, None]
    X_f = np.einsum("nij,nj->ni", loop.Pf, X) + loop.Gf * w[:, None]
    X_new = np.where(contact[:, None], X_c, X_f)
    hit = active & ~contact & (X_f[:, 0] >= 0.0)
    for i in np.nonzero(hit)[0]:
        X_new[i] = _impact(loop, st, int(i), t, float(y[i]), float(v[i]), float(w[i]), b_arr, k_arr, task)
    # 8. reading: contact runs (including those that just hit) after this step
    y_new = X_new[:, 0]
    was = contact & active
    st.lost |= was & (y_new < 0.0)
    st.contact = contact | hit
    pk = np.where(st.contact & active, k_arr * y_new, 0.0)
    st.peak = np.maximum(st.peak, pk)
    diverged = active & ~(np.abs(y_new) < _DIVERGED)
    st.peak[diverged] = np.inf
    st.X = np.where(active[:, None], X_new, X)
    st.done |= st.lost | diverged | (t + T >= st.t_end)
    return True


def _impact(loop: _ApproachLoop, st: _ApproachState, i: int, t: float, y: float, v: float, w: float,
            b_arr: np.ndarray, k_arr: np.ndarray, task: ApproachTask) -> np.ndarray:
    """Run ``i`` reaches the surface in the sample from ``t`` (state ``y``, ``v`` at ``t``, held
    command ``w``): its state at ``t + T`` (the exact instant of the impact, then the contact
    plant over the rest of the sample); its impact time, speed, integral and end are recorded."""
    T, nx = task.T, loop.nx
    a = w / b_arr[i]
    # y + v τ + a τ²/2 = 0 on (0, T]: the first crossing of the free parabola.
    tau = _first_root(y, v, a, T)
    vi = v + a * tau
    if T - tau > 0:
        P, G = _contact_plant(float(b_arr[i]), float(k_arr[i]), T - tau, loop.analog, nx)
    else:
        P, G = np.eye(nx), np.zeros(nx)
    x0 = np.zeros(nx)
    x0[1] = vi
    st.t_imp[i], st.v_imp[i], st.i_imp[i] = t + tau, vi, st.integ[i]
    st.t_end[i] = t + tau + task.settle
    return P @ x0 + G * w


def _compiled_runs(loop: _ApproachLoop, st: _ApproachState, steps: int, b_arr: np.ndarray, k_arr: np.ndarray,
                   v_arr: np.ndarray, task: ApproachTask) -> None:
    """The samples of :func:`approach_runs` on the compiled loop (:mod:`lyapforce.simulation.fastapproach`),
    the impacts here (:func:`_impact`) and their sample's reading as :func:`_approach_step` does it."""
    from lyapforce.simulation import fastapproach as _fa

    _fa.ensure_loaded()
    nb, T = b_arr.size, task.T
    if st.w_prev is None:
        st.w_prev = np.zeros(nb)
    work = _fa.Work.for_batch(nb, loop.nx, _DIVERGED)
    j = 0
    while j < steps:
        j, n = _fa.advance(j, steps, loop, st, task, k_arr, v_arr, work)
        if n <= 0:
            return
        t = j * T
        for i in (int(h) for h in work.hits[:n]):
            x_new = _impact(loop, st, i, t, float(st.X[i, 0]), float(st.X[i, 1]), float(work.w_out[i]), b_arr, k_arr,
                            task)
            st.contact[i] = True
            y_new = float(x_new[0])
            st.peak[i] = max(st.peak[i], k_arr[i] * y_new)
            diverged = not abs(y_new) < _DIVERGED
            if diverged:
                st.peak[i] = np.inf
            st.X[i] = x_new
            st.done[i] = bool(st.lost[i]) or diverged or (t + T >= st.t_end[i])
        j += 1


def _first_root(y: float, v: float, a: float, T: float) -> float:
    """Smallest τ in (0, T] with ``y + v τ + a τ²/2 = 0`` (y < 0 <= the value at T)."""
    if abs(a) * T < 1e-12 * max(abs(v), 1e-300):
        return min(T, max(0.0, -y / v))
    disc = max(v * v - 2.0 * a * y, 0.0)
    roots = [(-v + s * math.sqrt(disc)) / a for s in (1.0, -1.0)]
    cands = [r for r in roots if 0.0 <= r <= T * (1 + 1e-12)]
    return min(cands) if cands else T


@dataclass(frozen=True)
class ApproachLimit:
    """The largest set-point approach speed with no bounce and peak force within the limit.

    Attributes
    ----------
    speed_max : float or None
        m/s: every scanned speed up to it passes for every (β, k) of the grid; None when the
        slowest speed scanned already fails.
    status : EnvelopeStatus
        bounded, fails at the slowest speed, or passes at every speed scanned.
    bracket : (float, float)
        Last passing and first failing speed, m/s.
    worst_beta, worst_stiffness : float or None
        The (β, k) that fails first above ``speed_max`` (kg, N/m).
    failure : str or None
        Why it fails there ("loses contact", "peak force … N above design.max_force").
    peak_force : float or None
        Worst peak force over the grid at ``speed_max``, N.
    impact_speed : float or None
        Worst impact speed over the grid at ``speed_max``, m/s.
    integral : IntegralVariant
        The integral variant analysed.
    max_force : float or None
        The force limit applied, N (None: only loss of contact counts).
    betas, stiffnesses : tuple of float
        The grid, kg and N/m.
    speeds : tuple of float
        The speeds of the first scan, m/s.
    scan_ok : tuple of bool
        Whether each of them passed.
    sample_period : float
        T of the analysis, s.
    unstable_loop : str or None
        ``"free space"`` when the digital loop is unstable before contact (the free mass under
        sampled PD), ``"contact"`` when it is unstable in contact at every (β, k) of the grid;
        then ``failure`` says so and no speed can pass. None otherwise.
    start_offset : float
        Distance of the start from the surface, m: the speed is that of the set point moving
        from there into the surface (the arm starts at rest, so it hits at ``impact_speed``).
    """

    speed_max: float | None
    status: EnvelopeStatus
    bracket: tuple[float, float]
    worst_beta: float | None
    worst_stiffness: float | None
    failure: str | None
    peak_force: float | None
    impact_speed: float | None
    integral: IntegralVariant
    max_force: float | None
    betas: tuple[float, ...]
    stiffnesses: tuple[float, ...]
    speeds: tuple[float, ...]
    scan_ok: tuple[bool, ...]
    sample_period: float
    unstable_loop: str | None = None
    start_offset: float = 0.0


def _free_space_radius(gains: Gains, beta: float, T: float, delay: bool = False) -> float:
    """Spectral radius of the normal channel before contact: the free mass β under sampled PD.

    In free space the measured force is 0, so the integral is an open-loop input whatever the
    variant, and the loop on ``(y, v)`` is the ZOH plant :func:`_normal_plant` at ``k = 0``
    with ``w = -k_P y - k_D v`` (the tangential channels are the same loop).
    """
    P, G = _normal_plant(beta, 0.0, T)
    K = np.array([-gains.kp, -gains.kd])
    if delay:  # the command of sample j held over [t_{j+1}, t_{j+2}): state (y, v, w_{j-1})
        M = np.zeros((3, 3))
        M[:2, :2], M[:2, 2], M[2, :2] = P, G, K
        return float(np.max(np.abs(np.linalg.eigvals(M))))
    return float(np.max(np.abs(np.linalg.eigvals(P + np.outer(G, K)))))


def _grid(lo: float, hi: float, n: int) -> np.ndarray:
    return np.unique(np.geomspace(lo, hi, n)) if hi > lo else np.array([lo])


def approach_speed_max(
    gains: Gains,
    bounds: PlantBounds,
    stiffness: tuple[float, float],
    *,
    task: ApproachTask,
    max_force: float | None = None,
    speeds: tuple[float, float] = SPEED_RANGE,
    n_scan: int = 16,
    n_refine: int = 8,
    rounds: int = 2,
) -> ApproachLimit:
    """Largest set-point speed passing :func:`approach_runs` for every (β, k) of a 3 × 3 grid.

    Speeds are scanned geometrically over ``speeds``; the bracket between the last speed that
    passes (all lower ones passing too) and the first that fails is refined ``rounds`` times
    with ``n_refine`` interior speeds.

    Parameters
    ----------
    gains : Gains
        Controller gains.
    bounds : PlantBounds
        λ_m, λ_M, kg.
    stiffness : (float, float)
        ``(k_min, k_max)``, N/m.
    task : ApproachTask
        The loop and the task of the runs: T, force, set-point depth, start offset,
        settling time, sensor and integral variant.
    max_force : float, optional
        Force limit, N.
    speeds : (float, float)
        Scan range, m/s.
    n_scan, n_refine, rounds : int
        Scan points, refinement points per round, rounds.

    Returns
    -------
    ApproachLimit
    """
    T, start_offset, sensor, controller = task.T, task.start_offset, task.sensor, task.controller
    cs = controller or ControllerSpec()
    betas, ks, BB, KK = _approach_grid(bounds, stiffness)
    ng = BB.size

    def run(vs: np.ndarray) -> tuple[ApproachRuns, np.ndarray]:
        V = np.repeat(vs, ng)
        res = approach_runs(
            gains, np.tile(BB, vs.size), np.tile(KK, vs.size), V,
            task=replace(task, controller=cs), max_force=max_force,
        )
        return res, res.ok.reshape(vs.size, ng).all(axis=1)

    scan = np.geomspace(speeds[0], speeds[1], n_scan)
    stable_below = 1.0 - SAMPLED_SPECTRAL_RTOL
    free = [_free_space_radius(gains, float(b), T, cs.computation_delay == 1) for b in betas]
    if max(free) >= stable_below:  # no speed can pass: say why, not what the runs show
        i = int(np.argmax(free))
        common = dict(integral=cs.integral, max_force=max_force, betas=tuple(map(float, betas)),
                      stiffnesses=tuple(map(float, ks)), speeds=tuple(map(float, scan)),
                      scan_ok=(False,) * scan.size, sample_period=float(T),
                      start_offset=float(start_offset))
        why = (f"the digital loop is unstable in free space, before contact (spectral radius "
               f"{free[i]:.4g} at β = {betas[i]:.4g} kg): lower k_D or the sample period")
        return ApproachLimit(None, EnvelopeStatus.FAILS_SLOWEST, (0.0, float(scan[0])),
                             float(betas[i]), None, why, None, None, **common,
                             unstable_loop="free space")
    radius = np.array([spectral_radius(gains, float(b), float(k), T, sensor=sensor,
                                       delay=cs.computation_delay == 1)
                       for b, k in zip(BB, KK, strict=True)])
    res, ok = run(scan)
    scan_ok = tuple(bool(o) for o in ok)
    common = dict(integral=cs.integral, max_force=max_force, betas=tuple(map(float, betas)),
                  stiffnesses=tuple(map(float, ks)), speeds=tuple(map(float, scan)),
                  scan_ok=scan_ok, sample_period=float(T), start_offset=float(start_offset))
    if np.all(radius >= stable_below):
        i = int(np.argmin(radius))
        why = (f"the digital loop is unstable in contact at every stiffness of the problem "
               f"(spectral radius {radius[i]:.4g} or more, k from {ks[0]:.4g} to {ks[-1]:.4g} "
               f"N/m): lower the gains or the sample period")
        return ApproachLimit(None, EnvelopeStatus.FAILS_SLOWEST, (0.0, float(scan[0])),
                             float(BB[i]), float(KK[i]), why, None, None, **common,
                             unstable_loop="contact")
    if not ok[0]:
        wb, wk, why = _first_failure(res, 0, ng, max_force, radius)
        return ApproachLimit(None, EnvelopeStatus.FAILS_SLOWEST, (0.0, float(scan[0])), wb, wk,
                             why, None, None, **common)
    i_fail = int(np.argmin(ok)) if not ok.all() else None
    if i_fail is None:
        pk, vi = _worst_at(res, n_scan - 1, ng)
        return ApproachLimit(float(scan[-1]), EnvelopeStatus.ABOVE_RANGE,
                             (float(scan[-1]), float(scan[-1])), None, None, None, pk, vi, **common)
    good, bad = float(scan[i_fail - 1]), float(scan[i_fail])
    good_res, good_i = res, i_fail - 1
    bad_res, bad_i = res, i_fail
    for _ in range(rounds):
        mid = np.geomspace(good, bad, n_refine + 2)[1:-1]
        r2, ok2 = run(mid)
        if ok2.all():
            good, good_res, good_i = float(mid[-1]), r2, mid.size - 1
            continue
        f = int(np.argmin(ok2))
        if f > 0:
            good, good_res, good_i = float(mid[f - 1]), r2, f - 1
        bad, bad_res, bad_i = float(mid[f]), r2, f
    wb, wk, why = _first_failure(bad_res, bad_i, ng, max_force, radius)
    pk, vi = _worst_at(good_res, good_i, ng)
    return ApproachLimit(good, EnvelopeStatus.BOUNDED, (good, bad), wb, wk, why, pk, vi, **common)


@dataclass(frozen=True)
class ApproachAtSpeed:
    """The approach runs at one set-point speed over :func:`approach_speed_max`'s 3 x 3 grid.

    Attributes
    ----------
    speed : float
        Set-point speed, m/s.
    peak_force : float
        Worst peak normal force after the impact over the grid, N (inf: a run diverged).
    lost_contact : int
        Runs of the grid that lose contact after the impact.
    runs : int
        Runs of the grid (9).
    worst_beta, worst_stiffness : float
        The (β, k) of the worst peak, kg and N/m.
    """

    speed: float
    peak_force: float
    lost_contact: int
    runs: int
    worst_beta: float
    worst_stiffness: float


def approach_at_speed(
    gains: Gains,
    bounds: PlantBounds,
    stiffness: tuple[float, float],
    speed: float,
    *,
    task: ApproachTask,
) -> ApproachAtSpeed:
    """Peak force and contact losses of the approach at one set-point speed (the grid of
    :func:`approach_speed_max`): what a variant does at the speed a problem's set point moves.

    Parameters
    ----------
    gains : Gains
        Controller gains.
    bounds : PlantBounds
        λ_m, λ_M, kg.
    stiffness : (float, float)
        ``(k_min, k_max)``, N/m.
    speed : float
        Set-point speed, m/s.
    task : ApproachTask
        The loop and the task of the runs (its controller gives the integral variant).

    Returns
    -------
    ApproachAtSpeed
    """
    _, _, BB, KK = _approach_grid(bounds, stiffness)
    res = approach_runs(gains, BB, KK, np.full(BB.size, float(speed)),
                        task=replace(task, controller=task.controller or ControllerSpec()))
    pk = np.where(np.isfinite(res.peak_force), res.peak_force, np.inf)
    j = int(np.argmax(pk))
    return ApproachAtSpeed(float(speed), float(pk[j]), int(np.sum(res.lost_contact)), int(BB.size),
                           float(BB[j]), float(KK[j]))


def _approach_grid(bounds: PlantBounds, stiffness: tuple[float, float]) -> tuple[np.ndarray, ...]:
    """The 3 × 3 (β, k) grid of the approach runs: its axes and the flattened pairs ``BB, KK``."""
    lam_min, lam_max, _ = inertia_range(bounds)
    betas = _grid(lam_min, lam_max, 3)
    ks = _grid(float(stiffness[0]), float(stiffness[1]), 3)
    BB, KK = (a.ravel() for a in np.meshgrid(betas, ks, indexing="ij"))
    return betas, ks, BB, KK


def _block(res: ApproachRuns, i: int, ng: int) -> slice:
    return slice(i * ng, (i + 1) * ng)


def _worst_at(res: ApproachRuns, i: int, ng: int) -> tuple[float, float]:
    s = _block(res, i, ng)
    return float(np.max(res.peak_force[s])), float(np.nanmax(res.impact_speed[s]))


def _distinct(a: float, b: float, sig: int = 4) -> tuple[str, str]:
    """``a`` and ``b`` with enough significant digits (from ``sig``, up to 15) to differ."""
    for n in range(sig, 16):
        sa, sb = f"{a:.{n}g}", f"{b:.{n}g}"
        if sa != sb:
            break
    return sa, sb


def _first_failure(res: ApproachRuns, i: int, ng: int, max_force: float | None,
                   radius: np.ndarray) -> tuple[float, float, str]:
    """The first failing run of speed block ``i`` and why (``radius``: contact loop per run)."""
    s = _block(res, i, ng)
    ok = res.ok[s]
    j = int(np.argmin(ok))
    b, k = float(res.beta[s][j]), float(res.stiffness[s][j])
    if radius[j] >= 1.0 - SAMPLED_SPECTRAL_RTOL:
        why = (f"the digital loop is unstable in contact at this stiffness (spectral radius "
               f"{radius[j]:.4g})")
    elif not res.impacted[s][j]:
        why = "never reaches the surface"
    elif not np.isfinite(res.peak_force[s][j]):
        why = "diverges after the impact"
    elif res.lost_contact[s][j]:
        why = "loses contact after the impact"
    else:
        pk, mf = _distinct(float(res.peak_force[s][j]), float(max_force))  # type: ignore[arg-type]
        why = f"peak force {pk} N above design.max_force = {mf} N"
    return b, k, why


# --------------------------------------------------------------------------- nonlinear check
@dataclass(frozen=True)
class ApproachCheck:
    """A nonlinear simulation at one set-point speed, against the envelope's prediction.

    Attributes
    ----------
    speed : float
        Set-point speed, m/s.
    predicted_ok : bool
        What the linearised analysis predicts (pass below ``speed_max``, fail above).
    peak_force : float
        Largest normal force after the impact, N.
    contact_losses : int
        Bounces.
    ok : bool
        No bounce and peak within ``design.max_force``.
    agrees : bool
        ``ok == predicted_ok``.
    """

    speed: float
    predicted_ok: bool
    peak_force: float
    contact_losses: int
    ok: bool
    agrees: bool


def confirm_approach(
    problem: Problem,
    gains: Gains,
    limit: ApproachLimit,
    *,
    margin: float = 0.05,
    settle: float | None = None,
) -> tuple[ApproachCheck, ...]:
    """Nonlinear simulations just below and just above ``limit.speed_max``.

    Runs :func:`lyapforce.simulation.simulate.simulate` (``unplanned`` scenario, no tangential offset)
    on the point model with constant isotropic inertia ``worst_beta`` and the stiffness
    ``worst_stiffness`` of the limit, with unilateral contact and the problem's sensor and
    integral variant, at ``(1 ∓ margin) speed_max``. For a 6-DOF problem these are its position
    channels (the envelope's B = βI, n = (n_p, 0)): the point model takes the problem without its
    pose keys.

    Parameters
    ----------
    problem : Problem
        The problem (plane, task, T, sensor, controller, design.max_force).
    gains : Gains
        The gains.
    limit : ApproachLimit
        A bounded limit (others return no checks).
    margin : float
        Relative distance of the two speeds from the limit.
    settle : float, optional
        Time after the impact, s; default ``problem.simulation.duration``.

    Returns
    -------
    tuple of ApproachCheck
        Below, then above (empty when the limit is not bounded).
    """
    if limit.status is not EnvelopeStatus.BOUNDED or limit.speed_max is None:
        return ()
    from lyapforce.plant.robots import PointRobot
    from lyapforce.simulation.simulate import SensorModel, simulate
    from lyapforce.spec import RobotSpec

    beta, k = float(limit.worst_beta), float(limit.worst_stiffness)  # type: ignore[arg-type]
    env = replace(problem.environment, stiffness=k, stiffness_min=k, stiffness_max=k)
    robot = PointRobot(masses=(beta, beta, beta), weights=np.zeros((3, 3)))
    settle = problem.simulation.duration if settle is None else float(settle)
    depth = _setpoint_depth(problem)
    three: dict[str, Any] = {}
    if problem.six_dof:  # the point model runs the position channels: a 6-DOF problem's pose keys do not apply
        ws = problem.workspace
        three = {"workspace": replace(ws, **dict.fromkeys(ws.six_dof_keys)),
                 "task": replace(problem.task, orientation=None)}
    out = []
    for factor, predicted in ((1.0 - margin, True), (1.0 + margin, False)):
        speed = limit.speed_max * factor
        cspec = replace(problem.controller, approach_speed_limit=speed)
        prob = replace(problem, robot=RobotSpec(name="point"), environment=env, controller=cspec, **three)
        duration = (problem.simulation.start_offset + max(depth, 0.0)) / speed + settle
        T = limit.sample_period
        res = simulate(prob, gains, scenario="unplanned", robot=robot, duration=duration,
                       sample_period=T, tangential_offset=0.0, compute_lyapunov=False,
                       sensor=SensorModel.from_spec(replace(problem.sensor, noise_std=0.0)))
        m = res.metrics
        peak = float(m.force_overshoot + problem.task.force)
        ok = m.contact_losses == 0 and not m.diverged and (
            limit.max_force is None or peak <= limit.max_force
        )
        out.append(ApproachCheck(float(speed), predicted, peak, int(m.contact_losses), bool(ok),
                                 bool(ok) == predicted))
    return tuple(out)


def _setpoint_depth(problem: Problem) -> float:
    env = problem.environment
    return float(env.n @ (np.asarray(problem.task.position) - env.x0))


def approach_task(problem: Problem) -> ApproachTask:
    """The loop and task of the approach runs for a problem.

    T, or :data:`CONTINUOUS_APPROACH_PERIOD` with an ideal sensor standing in for a
    continuous-time controller (T = 0); the task's force and set-point depth; the start offset
    and settling time of ``[simulation]``; ``[sensor]`` and ``[controller]``.

    Parameters
    ----------
    problem : Problem
        The problem.

    Returns
    -------
    ApproachTask
    """
    T = float(problem.simulation.sample_period)
    return ApproachTask(T=T if T > 0 else CONTINUOUS_APPROACH_PERIOD, f_dn=float(problem.task.force),
                        setpoint_depth=_setpoint_depth(problem),
                        start_offset=float(problem.simulation.start_offset),
                        settle=float(problem.simulation.duration),
                        sensor=problem.sensor if T > 0 else None, controller=problem.controller)


def envelope_approach(problem: Problem, gains: Gains, plant: PlantBounds) -> ApproachLimit:
    """The one answer to "how fast may the set point approach?" for a problem's gains.

    :func:`approach_speed_max` over the problem's stiffness range and ``[λ_m, λ_M]``, with its
    digital loop (:func:`approach_task`) and ``design.max_force``, at the scan's default
    settings. The envelope reports it and the design requirement (``design.approach_speed``) is
    judged on it, so tune and the envelope cannot disagree. It is a scan: speeds below the
    result passed on the scan's points, not necessarily at every speed between them.

    Parameters
    ----------
    problem : Problem
        Stiffness range, task, T, ``[sensor]``, ``[controller]``, ``design.max_force``.
    gains : Gains
        The gains.
    plant : PlantBounds
        λ_m, λ_M, kg.

    Returns
    -------
    ApproachLimit
    """
    from lyapforce.analysis.closedloop import stiffness_range

    task = approach_task(problem)
    if task.start_offset <= 0:
        raise SpecError("simulation.start_offset", "the envelope's approach starts off the "
                        "surface: give a start offset > 0 m.")
    key = (problem, gains, plant)
    last = _LAST_APPROACH[0]
    if last is not None and _same(last[0], key):
        return last[1]  # the design's requirement and the envelope ask it for the same gains in one job
    out = approach_speed_max(gains, plant, tuple(stiffness_range(problem.environment)), task=task,
                             max_force=problem.design.max_force)
    _LAST_APPROACH[0] = (key, out)
    return out


#: The last :func:`envelope_approach` answer, with its (problem, gains, plant): a frozen result,
#: asked again by the envelope for the gains the design's requirement just judged.
_LAST_APPROACH: list = [None]


def _same(a: tuple, b: tuple) -> bool:
    """Frozen specs equal field by field (False when a comparison is not a plain bool)."""
    try:
        return all(bool(x == y) for x, y in zip(a, b, strict=True))
    except (TypeError, ValueError):
        return False


# --------------------------------------------------------------------------- the figure's data
@dataclass(frozen=True, eq=False)
class ImpactMap:
    """Peak force and overshoot over set-point speed × stiffness, at β = λ_M.

    Attributes
    ----------
    stiffness : ndarray
        N/m (log grid, foam to steel).
    speed : ndarray
        m/s.
    peak_force : ndarray
        (speed, stiffness) largest force after the impact, N; nan where the loop is unstable.
    lost_contact : ndarray of bool
        (speed, stiffness).
    f_dn : float
        Desired force, N (overshoot ratio = peak / f_dn).
    beta : float
        Inertia used, kg.
    """

    stiffness: np.ndarray
    speed: np.ndarray
    peak_force: np.ndarray
    lost_contact: np.ndarray
    f_dn: float
    beta: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return to_dict({"stiffness": self.stiffness, "speed": self.speed,
                        "peak_force": self.peak_force, "lost_contact": self.lost_contact,
                        "f_dn": self.f_dn, "beta": self.beta})


def impact_map(
    gains: Gains,
    beta: float,
    *,
    task: ApproachTask,
    k_stable: float | None = None,
    stiffness: tuple[float, float] = FIGURE_STIFFNESS,
    speeds: tuple[float, float] = SPEED_RANGE,
    n_k: int = 17,
    n_v: int = 12,
) -> ImpactMap:
    """:func:`approach_runs` over a speed × stiffness grid (the envelope's figure).

    Parameters
    ----------
    gains : Gains
        Controller gains.
    beta : float
        Inertia, kg.
    task : ApproachTask
        The loop and the task of the runs: T, force, set-point depth, start offset,
        settling time, sensor and integral variant.
    k_stable : float, optional
        Stiffness above which the digital loop is unstable (left nan), N/m.
    stiffness, speeds : (float, float)
        Ranges, N/m and m/s.
    n_k, n_v : int
        Grid sizes.

    Returns
    -------
    ImpactMap
    """
    f_dn = task.f_dn
    ks = np.geomspace(stiffness[0], stiffness[1], n_k)
    vs = np.geomspace(speeds[0], speeds[1], n_v)
    V, K = np.meshgrid(vs, ks, indexing="ij")
    stable = np.ones_like(K, dtype=bool) if k_stable is None else K < k_stable
    peak = np.full(K.shape, np.nan)
    lost = np.zeros(K.shape, dtype=bool)
    if stable.any():
        res = approach_runs(gains, beta, K[stable], V[stable], task=task)
        pf = np.where(np.isfinite(res.peak_force), res.peak_force, np.nan)
        peak[stable] = pf
        lost[stable] = res.lost_contact
    return ImpactMap(ks, vs, peak, lost, float(f_dn), float(beta))
