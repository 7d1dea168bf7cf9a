"""Simulation speed: the UR5 contact scenario, 5 s at 1 kHz, and campaign throughput.

Rows:

* our digital run (zero-order hold, T = 1 ms, fixed-step RK4 and semi-implicit Euler):
  wall time and real-time factor (simulated / wall), target >= 50x; the peer for the
  digital loop is the same controller with the plant integrated by ``solve_ivp`` (RK45)
  sample by sample over each hold interval (what a zero-order hold needs with scipy),
  ratio = peer wall / our wall;
* our continuous-time run (RK4, h = 1 ms) against the peer -- the same continuous
  closed loop (law (16) on the joint-space plant with unilateral contact) integrated by
  :func:`scipy.integrate.solve_ivp` (RK45, rtol 1e-6, atol 1e-9) -- as a ratio
  peer wall / our wall, with the difference of the final positions in the note;
* campaign throughput (runs of 5 s, unplanned contact) on a LocalCluster of 1 and of 2
  worker processes, measured after the cluster is up; ratio = 2-worker / 1-worker.

Each timing is the best of a few repetitions.
"""

from __future__ import annotations

import time

import numpy as np
from _row import Row
from scipy.integrate import solve_ivp

from lyapforce.robots import load_robot
from lyapforce.simulate import equilibrium, simulate
from lyapforce.spec import Gains, default_problem

#: Gains certified for the UR5 default (checked in tests/test_simulate.py).
GAINS = Gains(kp=5000.0, kd=500.0, kf=2.0, ki=10.0)
DURATION = 5.0
TARGET_RTF = 50.0


#: Best CPU time of this process seen by the last :func:`_best` call, s (the machine is
#: shared: CPU time is less sensitive than wall time to other processes' load).
_LAST_CPU = [float("nan")]


def _best(fn, repeat: int = 3) -> tuple[float, object]:
    best, cpu, out = float("inf"), float("inf"), None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        best = min(best, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    _LAST_CPU[0] = cpu
    return best, out


def _peer(problem, robot, q0: np.ndarray) -> tuple[float, np.ndarray]:
    """The continuous closed loop through solve_ivp (independent of lyapforce.simulate)."""
    env, g = problem.environment, GAINS
    n, x0, k = env.n, env.x0, env.stiffness
    f_d = problem.task.force * n
    x_d = np.array(problem.task.position)

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        q, qd, integ = y[:3], y[3:6], y[6:]
        x, J = robot.fk(q), robot.jacobian(q)
        xdot = J @ qd
        delta = n @ (x - x0)
        f = k * delta * n if delta > 0 else np.zeros(3)
        u_minus_g = -g.kd * xdot + g.kp * (x_d - x) + f_d + g.kf * (f_d - f) + g.ki * integ
        tau = J.T @ u_minus_g + robot.gravity(q)
        qdd = robot.forward_dynamics(q, qd, tau - J.T @ f)
        return np.concatenate([qd, qdd, f_d - f])

    y0 = np.concatenate([q0, np.zeros(6)])
    t0 = time.perf_counter()
    sol = solve_ivp(rhs, (0.0, DURATION), y0, method="RK45", rtol=1e-6, atol=1e-9)
    wall = time.perf_counter() - t0
    return wall, robot.fk(sol.y[:3, -1])


def _peer_digital(problem, robot, q0: np.ndarray, T: float = 1e-3) -> tuple[float, np.ndarray]:
    """Digital law (16) with ZOH; the plant through solve_ivp over each sample interval."""
    env, g = problem.environment, GAINS
    n, x0, k = env.n, env.x0, env.stiffness
    f_d = problem.task.force * n
    x_d = np.array(problem.task.position)

    def contact(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x, J = robot.fk(q), robot.jacobian(q)
        delta = n @ (x - x0)
        return x, J, (k * delta * n if delta > 0 else np.zeros(3))

    def plant(t: float, y: np.ndarray, tau: np.ndarray) -> np.ndarray:
        q, qd = y[:3], y[3:]
        _, J, f = contact(q)
        return np.concatenate([qd, robot.forward_dynamics(q, qd, tau - J.T @ f)])

    y = np.concatenate([q0, np.zeros(3)])
    integ = np.zeros(3)
    t0 = time.perf_counter()
    for i in range(int(round(DURATION / T))):
        q, qd = y[:3], y[3:]
        x, J, f = contact(q)
        xdot = J @ qd
        tau = J.T @ (-g.kd * xdot + g.kp * (x_d - x) + f_d + g.kf * (f_d - f) + g.ki * integ) + robot.gravity(q)
        integ = integ + T * (f_d - f)
        sol = solve_ivp(plant, (i * T, (i + 1) * T), y, method="RK45", rtol=1e-6, atol=1e-9, args=(tau,))
        y = sol.y[:, -1]
    wall = time.perf_counter() - t0
    return wall, robot.fk(y[:3])


def _campaign_rate(problem, workers: int, runs: int) -> float:
    from dask.distributed import LocalCluster

    from lyapforce.campaign import run_campaign

    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=":0", silence_logs=50) as cluster:
        # Warm the workers (imports, robot model) before timing.
        run_campaign(problem, GAINS, runs=workers, scheduler=cluster.scheduler_address,
                     duration=0.1, show_progress=False)
        t0 = time.perf_counter()
        res = run_campaign(problem, GAINS, runs=runs, scheduler=cluster.scheduler_address,
                           duration=DURATION, show_progress=False)
        wall = time.perf_counter() - t0
    assert res.summary.runs == runs
    return runs / wall


def rows() -> list[Row]:
    problem = default_problem()
    robot = load_robot(problem.robot)
    out: list[Row] = []

    results, cpus = {}, {}
    for integ in ("rk4", "semi-implicit"):
        results[integ] = _best(lambda integ=integ: simulate(
            problem, GAINS, scenario="contact", robot=robot, duration=DURATION,
            sample_period=1e-3, integrator=integ, compute_lyapunov=False), repeat=5)
        cpus[integ] = _LAST_CPU[0]
    res = results["rk4"][1]
    wall_pd, x_pd = _peer_digital(problem, robot, res.q[0])
    for integ, (wall, r) in results.items():
        rtf = DURATION / wall
        note = (f"wall {wall * 1e3:.0f} ms (CPU {cpus[integ] * 1e3:.0f} ms: {DURATION / cpus[integ]:.0f}x on CPU "
                f"time) for {int(DURATION / 1e-3)} samples; converged={r.metrics.converged}")
        if integ == "rk4":
            note += (f"; ratio = solve_ivp-per-sample wall / ours ({wall_pd * 1e3:.0f} ms / {wall * 1e3:.0f} ms), "
                     f"|x_end ours - peer| = {np.linalg.norm(r.x[-1] - x_pd):.1e} m")
        out.append(Row(
            f"simulate UR5 contact 5 s, T=1 ms ZOH, {integ}", rtf, "x real time",
            target=f">= {TARGET_RTF:g}x", met=rtf >= TARGET_RTF,
            ratio=wall_pd / wall if integ == "rk4" else None, note=note,
        ))

    # Continuous time: ours (fixed-step RK4, h = 1 ms) against solve_ivp on the same loop.
    wall_c, res_c = _best(lambda: simulate(
        problem, GAINS, scenario="contact", robot=robot, duration=DURATION, sample_period=0.0,
        step=1e-3, compute_lyapunov=False))
    q0 = res_c.q[0]
    wall_p, x_peer = min((_peer(problem, robot, q0) for _ in range(2)), key=lambda r: r[0])
    x_inf, _ = equilibrium(problem.environment.n, problem.environment.x0, problem.environment.stiffness,
                           np.array(problem.task.position), problem.task.force)
    out.append(Row(
        "simulate UR5 contact 5 s, continuous, RK4 h=1 ms", DURATION / wall_c, "x real time",
        ratio=wall_p / wall_c,
        note=(f"ratio = solve_ivp RK45 wall / ours ({wall_p * 1e3:.0f} ms / {wall_c * 1e3:.0f} ms); "
              f"|x_end ours - peer| = {np.linalg.norm(res_c.x[-1] - x_peer):.1e} m, "
              f"|x_end - x_inf| = {np.linalg.norm(res_c.x[-1] - x_inf):.1e} m"),
    ))

    rates = {w: _campaign_rate(problem, w, runs=8) for w in (1, 2)}
    for w, rate in rates.items():
        out.append(Row(
            f"campaign throughput, {w} worker{'s' if w > 1 else ''} (8 runs x 5 s)", rate, "runs/s",
            ratio=None if w == 1 else rate / rates[1],
            note="LocalCluster already up; " + ("ratio = 2 workers / 1 worker (2 cores shared)" if w > 1 else ""),
        ))
    return out


if __name__ == "__main__":  # pragma: no cover
    for r in rows():
        print(r)
