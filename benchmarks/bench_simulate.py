"""Simulation speed: the UR5 contact scenario, 5 s at 1 kHz, and campaign throughput.

Rows:

* the default UR5 run (5 s, T = 1 ms zero-order hold, RK4, contact at 1e4 N/m, law (16))
  on the compiled core in C (:mod:`lyapforce.simulation.ccore`, what ``simulate`` picks by default
  when a C compiler exists), target >= 150x real time (issue 23, where a C++ Pinocchio RK4 loop
  of the same run does 165x; the first issue's target was 100x), with the numba core
  (:mod:`lyapforce.simulation.fastsim`) on the same run as a same-project row (trajectories
  within 1e-12 of the C core's), against three peers running the same law from the same state,
  each its own row with ratio = peer wall / compiled wall and the distance of its final
  position from the compiled run's in the note:

  - the Python loop around Pinocchio (``engine="python"``, the reference implementation;
    a row comparing the project with itself, labelled so), whose whole trajectories must
    match the compiled core's to 1e-9 (max norm relative to the Python trajectory);
  - ``scipy.integrate.solve_ivp`` (RK45) sample by sample over each hold interval (what a
    zero-order hold needs with scipy), with Pinocchio's dynamics;
  - MuJoCo (the optional ``bench`` extra; the row says so and is skipped when it is absent)
    with the same 3-DOF UR5 built from the parameters exported from the Pinocchio model,
    its own RK4 at 1 ms with the torque held over the step, the law in Python and the
    plane's force added at every RK4 stage by a passive-force callback; target: the
    compiled core >= 3x faster;
* the C core's first-use build (an empty cache: the compiler run and the load) and its load
  from the cache in a new process; the first-call compile time of the numba kernels (a fresh
  numba cache) and the load time of the cached kernels in a new process;
* the same digital run with semi-implicit Euler (compiled), peer the Python loop;
* our continuous-time run (RK4, h = 1 ms) against the peer -- the same continuous
  closed loop (law (16) on the joint-space plant with unilateral contact) integrated by
  :func:`scipy.integrate.solve_ivp` (RK45, rtol 1e-6, atol 1e-9) -- as a ratio
  peer wall / our wall, with the difference of the final positions in the note;
* the whole 6-joint UR5 in contact (``examples/ur5_6dof.toml``), 5 s: continuous RK4 at 1 ms, and
  the digital loop as the hardware has it (T = 1 ms, a second-order digital force filter, the
  ``in_contact`` integral, the set-point ramp, a one-sample computation delay), each on the
  engine a user gets (the C core, :func:`lyapforce.simulation.ccore.run6`, when a compiler
  exists; target >= 50x real time), with the numba core (:mod:`lyapforce.simulation.fastsim6`)
  on the same run as a same-project row (trajectories within 1e-12 of the C core's), against
  the Python loop of the same run (the project against itself, labelled so; trajectories
  within 1e-9);
* campaign throughput (100 runs, the campaign's default, of 5 s UR5, unplanned contact; with
  the C core a run takes about 20 ms, 13 of them the loop): the default local process pool
  of 2 workers (start-up included), target >= 30 runs/s, against the same campaign on a
  Dask LocalCluster of 2 workers measured after the cluster is up (ratio = pool / Dask),
  checking that both give the same runs; the pool's speed-up over the same campaign run
  serially in this process (``workers=0``; target >= 1.6x on a quiet machine, issue 23);
  and the LocalCluster of 1 worker.

Each timing is the best of a few repetitions.
"""

from __future__ import annotations

import os
import time

import numpy as np
from _row import Row
from scipy.integrate import solve_ivp

from lyapforce.plant.robots import load_robot
from lyapforce.simulation import fastsim as _fastsim
from lyapforce.simulation.simulate import equilibrium, simulate
from lyapforce.spec import Gains, default_problem

#: Gains certified for the UR5 default (checked in tests/test_simulate.py).
GAINS = Gains(kp=5000.0, kd=500.0, kf=2.0, ki=10.0)
DURATION = 5.0
#: Issue 23's steady target on the UR5 (a C++ Pinocchio RK4 loop of the same run: 165x).
TARGET_RTF = 150.0
#: The compiled core against MuJoCo running the same law.
TARGET_MUJOCO = 3.0
#: Trajectories of the compiled core and the Python loop (max norm, relative).
TRAJ_RTOL = 1e-9
TRAJECTORIES = ("q", "qd", "x", "xdot", "f", "u", "tau", "force_integral")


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
    """The continuous closed loop through solve_ivp (independent of lyapforce.simulation.simulate)."""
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


def _mujoco_xml(model: _fastsim.CompiledModel) -> str:
    """MJCF of a chain from the parameters exported from Pinocchio (same bodies, axes, inertias)."""
    import mujoco

    ints, _, axis, rot, trans, mass, com, inertia, armature, frame, grav = model.arrays[:11]
    n = ints.shape[0]

    def v(*xs) -> str:  # noqa: ANN002
        return " ".join(f"{float(x):.17g}" for x in np.ravel(xs))

    def body(i: int) -> str:
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rot[i]).ravel())
        I = inertia[i]
        kind = "hinge" if ints[i, 1] == 0 else "slide"
        kids = "".join(body(j) for j in range(n) if ints[j, 0] == i)
        site = (f'<site name="op" pos="{v(frame[1:4])}"/>'
                if int(frame[0]) == i else "")
        return (
            f'<body name="b{i}" pos="{v(trans[i])}" quat="{v(quat)}">'
            f'<joint name="j{i}" type="{kind}" axis="{v(axis[i])}" '
            f'armature="{v(armature[i])}" damping="0" limited="false"/>'
            f'<inertial pos="{v(com[i])}" mass="{v(mass[i])}" '
            f'fullinertia="{v(I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])}"/>'
            f"{site}{kids}</body>"
        )

    roots = "".join(body(i) for i in range(n) if ints[i, 0] < 0)
    return (
        f'<mujoco><option timestep="1e-3" integrator="RK4" gravity="{v(grav)}">'
        '<flag contact="disable"/></option>'
        f"<worldbody>{roots}</worldbody></mujoco>"
    )


def _peer_mujoco(problem, robot, q0: np.ndarray, T: float = 1e-3) -> tuple[float, np.ndarray]:
    """Law (16) with ZOH on MuJoCo's RK4; the plane's force by a passive-force callback."""
    import mujoco

    env, g = problem.environment, GAINS
    n, x0, k = env.n, env.x0, env.stiffness
    c0 = float(n @ x0)
    f_d = problem.task.force * n
    x_d = np.array(problem.task.position)
    m = mujoco.MjModel.from_xml_string(_mujoco_xml(_fastsim.export_model(robot)))
    m.opt.timestep = T
    d, dg = mujoco.MjData(m), mujoco.MjData(m)  # dg: q̇ = 0, for g(q)
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "op")
    jac_cb = np.zeros((3, m.nv))

    def passive(m, d) -> None:  # every RK4 stage: f = k max(0, n^T(x - x0)) n on the plane
        delta = float(n @ d.site_xpos[sid]) - c0
        if delta > 0.0:
            mujoco.mj_jacSite(m, d, jac_cb, None, sid)
            d.qfrc_passive[:] -= (k * delta) * (jac_cb.T @ n)

    jac, grav = np.zeros((3, m.nv)), np.zeros(m.nv)
    integ = np.zeros(3)
    d.qpos[:] = q0
    d.qvel[:] = 0.0
    mujoco.set_mjcb_passive(passive)
    try:
        t0 = time.perf_counter()
        for _ in range(int(round(DURATION / T))):
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            x = d.site_xpos[sid].copy()
            mujoco.mj_jacSite(m, d, jac, None, sid)
            xdot = jac @ d.qvel
            delta = float(n @ x) - c0
            f = (k * delta) * n if delta > 0.0 else np.zeros(3)
            dg.qpos[:] = d.qpos
            mujoco.mj_kinematics(m, dg)
            mujoco.mj_comPos(m, dg)
            mujoco.mj_comVel(m, dg)
            mujoco.mj_rne(m, dg, 0, grav)
            v = g.kp * (x_d - x) - g.kd * xdot + (1.0 + g.kf) * f_d - g.kf * f + g.ki * integ
            d.qfrc_applied[:] = jac.T @ v + grav
            integ = integ + T * (f_d - f)
            mujoco.mj_step(m, d)
        wall = time.perf_counter() - t0
    finally:
        mujoco.set_mjcb_passive(None)
    mujoco.mj_kinematics(m, d)
    return wall, d.site_xpos[sid].copy()


def _compile_times() -> tuple[float, float]:
    """Seconds to compile the kernels with an empty numba cache, and to load them from it."""
    import os
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    code = "from lyapforce.simulation import fastsim; print(fastsim.warm_up())"
    root = str(Path(__file__).resolve().parent.parent)
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache,
               "PYTHONPATH": os.pathsep.join([root, os.environ.get("PYTHONPATH", "")])}
        times = [float(subprocess.run([sys.executable, "-c", code], env=env, check=True,
                                      capture_output=True, text=True).stdout.split()[-1])
                 for _ in range(2)]
    return times[0], times[1]


def _c_build_times() -> tuple[float, float]:
    """Seconds to build the C core with an empty cache (in a new process), and to load it from there."""
    import os
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    code = ("import time; t = time.perf_counter(); from lyapforce.simulation import ccore; "
            "ccore.build(show=False); print(time.perf_counter() - t)")
    root = str(Path(__file__).resolve().parent.parent)
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "LYAPFORCE_CACHE_DIR": cache,
               "PYTHONPATH": os.pathsep.join([root, os.environ.get("PYTHONPATH", "")])}
        env.pop("LYAPFORCE_CACHE", None)
        times = [float(subprocess.run([sys.executable, "-c", code], env=env, check=True,
                                      capture_output=True, text=True).stdout.split()[-1])
                 for _ in range(2)]
    return times[0], times[1]


class _NumbaOnly:
    """Within it, engine "compiled" runs the numba core (the C core set aside, 3 and 6 joints)."""

    def __enter__(self):
        from lyapforce.simulation import ccore

        self._saved = ccore.run_reason, ccore.run6_reason
        ccore.run_reason = lambda robot: "set aside by the benchmark"
        ccore.run6_reason = lambda arm: "set aside by the benchmark"
        return self

    def __exit__(self, *exc):
        from lyapforce.simulation import ccore

        ccore.run_reason, ccore.run6_reason = self._saved


def _max_rel(a, b) -> float:
    worst = 0.0
    for name in TRAJECTORIES:
        x, y = getattr(a, name), getattr(b, name)
        worst = max(worst, float(np.max(np.abs(x - y)) / max(np.max(np.abs(x)), 1e-300)))
    return worst


_LAST_CAMPAIGN: list = [None]


def _campaign_rate(problem, workers: int, runs: int) -> float:
    from dask.distributed import LocalCluster

    from lyapforce.simulation.campaign import run_campaign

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
    _LAST_CAMPAIGN[0] = res
    return runs / wall


def rows() -> list[Row]:
    problem = default_problem()
    robot = load_robot(problem.robot)
    out: list[Row] = []

    def run(engine: str, integrator: str = "rk4"):
        return simulate(problem, GAINS, scenario="contact", robot=robot, duration=DURATION,
                        sample_period=1e-3, integrator=integrator, compute_lyapunov=False,
                        engine=engine)

    run("compiled")  # build (C) or load the kernels before timing
    wall_c, res_c = _best(lambda: run("compiled"), repeat=7)
    cpu_c = _LAST_CPU[0]
    assert res_c.summary.engine == "compiled"
    core = {"c": "compiled core in C", "numba": "compiled core in numba"}[res_c.summary.core]
    q0, x_c = res_c.q[0], res_c.x[-1]
    rtf = DURATION / wall_c
    out.append(Row(
        f"simulate UR5 contact 5 s, T=1 ms ZOH, RK4, {core}", rtf, "x real time",
        target=f">= {TARGET_RTF:g}x", met=rtf >= TARGET_RTF,
        note=(f"wall {wall_c * 1e3:.1f} ms (CPU {cpu_c * 1e3:.1f} ms: {DURATION / cpu_c:.0f}x on CPU "
              f"time) for {int(DURATION / 1e-3)} samples; converged={res_c.metrics.converged}; "
              "a C++ Pinocchio RK4 loop of this run does 165x (issue 23)"),
    ))
    if res_c.summary.core == "c":
        with _NumbaOnly():
            run("compiled")  # numba's kernels loaded before timing
            wall_nb, res_nb = _best(lambda: run("compiled"), repeat=5)
        assert res_nb.summary.core == "numba"
        err_nb = _max_rel(res_nb, res_c)
        out.append(Row(
            "  same project: the compiled core in numba, same run", DURATION / wall_nb, "x real time",
            target="trajectories within 1e-12", met=err_nb <= 1e-12, ratio=wall_nb / wall_c, self_peer=True,
            note=(f"ratio = numba wall / C ({wall_nb * 1e3:.1f} ms / {wall_c * 1e3:.1f} ms); "
                  f"max |numba - C| / max|numba| = {err_nb:.1e}"),
        ))
    wall_py, res_py = _best(lambda: run("python"), repeat=3)
    err = _max_rel(res_py, res_c)
    out.append(Row(
        "  peer: the Python loop around Pinocchio (project vs itself)", DURATION / wall_py,
        "x real time", target=f"trajectories within {TRAJ_RTOL:g}", met=err <= TRAJ_RTOL,
        ratio=wall_py / wall_c, self_peer=True,
        note=(f"ratio = Python wall / compiled ({wall_py * 1e3:.0f} ms / {wall_c * 1e3:.1f} ms); "
              f"max over samples and trajectories of |python - compiled| / max|python| = {err:.1e}"),
    ))
    wall_pd, x_pd = _peer_digital(problem, robot, q0)
    out.append(Row(
        "  peer: solve_ivp RK45 sample by sample (Pinocchio dynamics)", DURATION / wall_pd,
        "x real time", ratio=wall_pd / wall_c,
        note=(f"ratio = solve_ivp wall / compiled ({wall_pd * 1e3:.0f} ms / {wall_c * 1e3:.1f} ms); "
              f"|x_end compiled - peer| = {np.linalg.norm(x_c - x_pd):.1e} m (RK45 rtol 1e-6)"),
    ))
    try:
        import mujoco
    except ImportError:
        out.append(Row("  peer: MuJoCo, same law (skipped)", float("nan"), "x real time",
                       note="mujoco not installed: pip install 'lyapforce[bench]'"))
    else:
        wall_mj, x_mj = min((_peer_mujoco(problem, robot, q0) for _ in range(3)), key=lambda r: r[0])
        ratio = wall_mj / wall_c
        out.append(Row(
            f"  peer: MuJoCo {mujoco.__version__} RK4, same law in Python", DURATION / wall_mj,
            "x real time", target=f"compiled >= {TARGET_MUJOCO:g}x", met=ratio >= TARGET_MUJOCO,
            ratio=ratio,
            note=(f"ratio = MuJoCo wall / compiled ({wall_mj * 1e3:.0f} ms / {wall_c * 1e3:.1f} ms); "
                  f"|x_end compiled - MuJoCo| = {np.linalg.norm(x_c - x_mj):.1e} m; model built "
                  "from the parameters exported from Pinocchio"),
        ))
    t_build, t_cload = _c_build_times()
    out.append(Row(
        "C core: first-use build (empty cache)", t_build, "s",
        note=f"the system C compiler once per installation (-O2), then cached; loading the cached "
             f"library in a new process: {t_cload:.3f} s (import included)",
    ))
    t_compile, t_load = _compile_times()
    out.append(Row(
        "numba core: first-call compile (empty numba cache)", t_compile, "s",
        note=f"paid once per installation (cache=True); loading the cached kernels in a new "
             f"process: {t_load:.2f} s",
    ))
    wall_si, res_si = _best(lambda: run("compiled", "semi-implicit"), repeat=5)
    wall_si_py, _ = _best(lambda: run("python", "semi-implicit"), repeat=3)
    out.append(Row(
        "simulate UR5 contact 5 s, T=1 ms ZOH, semi-implicit, compiled core", DURATION / wall_si,
        "x real time", ratio=wall_si_py / wall_si, self_peer=True,
        note=(f"ratio = Python loop wall / compiled ({wall_si_py * 1e3:.0f} ms / {wall_si * 1e3:.1f} ms; "
              f"project vs itself); converged={res_si.metrics.converged}"),
    ))

    out += _rows_6dof()
    out += _rows_6dof_digital()

    # Continuous time: ours (fixed-step RK4, h = 1 ms) against solve_ivp on the same loop.
    wall_c, res_c = _best(lambda: simulate(
        problem, GAINS, scenario="contact", robot=robot, duration=DURATION, sample_period=0.0,
        step=1e-3, compute_lyapunov=False))
    wall_p, x_peer = min((_peer(problem, robot, q0) for _ in range(2)), key=lambda r: r[0])
    x_inf, _ = equilibrium(problem.environment.n, problem.environment.x0, problem.environment.stiffness,
                           np.array(problem.task.position), problem.task.force)
    out.append(Row(
        f"simulate UR5 contact 5 s, continuous, RK4 h=1 ms, {res_c.summary.engine}", DURATION / wall_c,
        "x real time",
        ratio=wall_p / wall_c,
        note=(f"ratio = solve_ivp RK45 wall / ours ({wall_p * 1e3:.0f} ms / {wall_c * 1e3:.0f} ms); "
              f"|x_end ours - peer| = {np.linalg.norm(res_c.x[-1] - x_peer):.1e} m, "
              f"|x_end - x_inf| = {np.linalg.norm(res_c.x[-1] - x_inf):.1e} m"),
    ))

    from lyapforce.simulation.campaign import run_campaign

    runs = 100  # the campaign's default size (a 30-run campaign is half a second: pool start-up weighs)
    run_campaign(problem, GAINS, runs=2, workers=2, duration=0.1, show_progress=False)
    t0 = time.perf_counter()
    pool = run_campaign(problem, GAINS, runs=runs, workers=2, duration=DURATION, show_progress=False)
    rate_pool = runs / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    serial = run_campaign(problem, GAINS, runs=runs, workers=0, duration=DURATION, show_progress=False)
    rate_serial = runs / (time.perf_counter() - t0)
    rates = {w: _campaign_rate(problem, w, runs=runs) for w in (1, 2)}
    dask_runs = _LAST_CAMPAIGN[0]
    same = [r.metrics for r in pool.runs] == [r.metrics for r in dask_runs.runs]
    out.append(Row(
        f"campaign throughput, local process pool of 2 ({runs} runs x 5 s UR5)", rate_pool, "runs/s",
        target=">= 30 runs/s", met=rate_pool >= 30, ratio=rate_pool / rates[2],
        note=(f"pool start-up included; ratio = pool / Dask LocalCluster of 2 (already up, "
              f"{rates[2]:.3g} runs/s); same runs as on Dask: {same}"),
    ))
    out.append(Row(
        f"campaign speed-up, local pool of 2 over serial ({runs} runs x 5 s UR5)", rate_pool / rate_serial, "x",
        target=">= 1.6x (issue 23)", met=rate_pool / rate_serial >= 1.6, ratio=rate_pool / rate_serial,
        note=(f"the project against itself: workers=2 ({rate_pool:.3g} runs/s, pool start-up included) / "
              f"workers=0, in this process ({rate_serial:.3g} runs/s); same runs: "
              f"{[r.metrics for r in serial.runs] == [r.metrics for r in pool.runs]}; 1-min load {os.getloadavg()[0]:.1f}"),
    ))
    out.append(Row(
        f"campaign throughput, Dask LocalCluster of 1 ({runs} runs x 5 s)", rates[1], "runs/s",
        note="LocalCluster already up",
    ))
    return out


def _runs6(run, keys: tuple[str, ...]) -> tuple[object, str, list[Row]]:
    """A 6-joint run (``run(engine, duration)``) on the engine a user gets, best of 5 by the loop's
    wall time, its core's name, and, when that core is the C one, the same-project row of the
    numba core on the same run (best of 5; trajectories ``keys`` within 1e-12 of the C core's)."""
    run("compiled", 0.01)  # build (C) or load the kernel before timing
    res_c = min((run("compiled") for _ in range(5)), key=lambda r: r.summary.wall_time)
    core = {"c": "compiled core in C", "numba": "compiled core in numba"}[res_c.summary.core]
    if res_c.summary.core != "c":
        return res_c, core, []
    with _NumbaOnly():
        run("compiled", 0.01)  # numba's kernel loaded (or compiled) before timing
        res_nb = min((run("compiled") for _ in range(5)), key=lambda r: r.summary.wall_time)
    assert res_nb.summary.core == "numba"
    err = max(float(np.max(np.abs(getattr(res_nb, k) - getattr(res_c, k))))
              / max(float(np.max(np.abs(getattr(res_nb, k)))), 1e-300) for k in keys)
    wall_c, wall_nb = res_c.summary.wall_time, res_nb.summary.wall_time
    return res_c, core, [Row(
        "  same project: the compiled core in numba, same run", DURATION / wall_nb, "x real time",
        target="trajectories within 1e-12", met=err <= 1e-12, ratio=wall_nb / wall_c, self_peer=True,
        note=(f"ratio = numba wall / C ({wall_nb * 1e3:.0f} ms / {wall_c * 1e3:.0f} ms, best of 5 each); "
              f"max |numba - C| / max|numba| = {err:.1e}"))]


def _rows_6dof() -> list[Row]:
    """The whole 6-joint UR5 (examples/ur5_6dof.toml) in contact, 5 s continuous RK4 at 1 ms:
    the engine a user gets (the C core when a compiler exists), the numba core on the same run
    (same project), and the Python loop of :mod:`lyapforce.simulation.arm6` (the project against
    itself, labelled so), whose kept trajectories must agree to 1e-9."""
    from pathlib import Path

    from lyapforce.plant.operational import load_arm6
    from lyapforce.simulation.arm6 import simulate_arm6
    from lyapforce.spec import load_problem

    problem = load_problem(Path(__file__).resolve().parents[1] / "examples" / "ur5_6dof.toml")
    arm = load_arm6(problem.robot, problem.pose_box().coordinates)
    gains = Gains(5000.0, 500.0, 0.0, 4.0)

    from lyapforce.plant.bounds import simulation_branch

    branch = simulation_branch(problem, arm)  # once: the runs time the loop, not the set-up

    def run(engine: str, duration: float = DURATION):
        return simulate_arm6(problem, gains, arm=arm, branch=branch, duration=duration, engine=engine,
                             record_every=10)

    res_c, core, numba_rows = _runs6(run, ("q", "x", "f"))
    wall_c = res_c.summary.wall_time
    _best(lambda: run("compiled"), repeat=1)
    cpu_c = _LAST_CPU[0]  # the whole call, set-up included
    rtf = DURATION / wall_c
    res_py = run("python", 1.0)
    wall_py = res_py.summary.wall_time
    short_c = run("compiled", 1.0)
    err = max(float(np.max(np.abs(getattr(res_py, k) - getattr(short_c, k))))
              / max(float(np.max(np.abs(getattr(res_py, k)))), 1e-300) for k in ("q", "x", "f"))
    rtf_py = 1.0 / wall_py
    return [
        Row(f"simulate 6-joint UR5 contact 5 s, x = (p, L phi), continuous RK4 h=1 ms, {core}", rtf,
            "x real time", target=">= 50x", met=rtf >= 50.0,
            note=(f"the loop's wall {wall_c * 1e3:.0f} ms (best of 5; the whole call with IK and set-up "
                  f"{cpu_c * 1e3:.0f} ms CPU); |x_end - x_inf| = {res_c.summary.distance_to_equilibrium:.1e} m; "
                  f"1-min load {os.getloadavg()[0]:.1f}")),
        *numba_rows,
        Row("  peer: the Python loop of arm6 around Pinocchio (project vs itself)", rtf_py, "x real time",
            target=f"trajectories within {TRAJ_RTOL:g}", met=err <= TRAJ_RTOL, ratio=rtf / rtf_py, self_peer=True,
            note=(f"1 s of the same run (loop {wall_py * 1e3:.0f} ms); ratio = real-time factors compiled / Python; "
                  f"max |python - compiled| / max|python| over q, x, f = {err:.1e}")),
    ]



def _rows_6dof_digital() -> list[Row]:
    """The 6-joint UR5's digital loop as the hardware has it, 5 s at T = 1 ms (substeps 1): a
    50 Hz second-order digital force filter, the ``in_contact`` integral, the set-point ramp
    (0.05 m/s, a straight line in x = (p, L·φ)) and a one-sample computation delay, on the engine
    a user gets (the C core's digital loop when a compiler exists), the numba core's
    (``fastsim6._digital6``, same project) and the Python loop of :mod:`lyapforce.simulation.arm6`
    (the project against itself, labelled so), whose kept trajectories and samples must agree to 1e-9."""
    import tomllib
    from pathlib import Path

    from lyapforce.plant.bounds import simulation_branch
    from lyapforce.plant.operational import load_arm6
    from lyapforce.simulation.arm6 import simulate_arm6
    from lyapforce.spec import problem_from_dict

    T = 1e-3
    d = tomllib.loads((Path(__file__).resolve().parents[1] / "examples" / "ur5_6dof.toml").read_text())
    d["simulation"]["sample_period"] = T
    d["sensor"] = {"cutoff_hz": 50.0, "filter_order": 2}
    d["controller"] = {"integral": "in_contact", "approach_speed_limit": 0.05, "computation_delay": 1}
    problem = problem_from_dict(d)
    arm = load_arm6(problem.robot, problem.pose_box().coordinates)
    gains = Gains(5000.0, 500.0, 0.0, 4.0)
    branch = simulation_branch(problem, arm)  # once: the runs time the loop, not the set-up

    def run(engine: str, duration: float = DURATION):
        return simulate_arm6(problem, gains, arm=arm, branch=branch, duration=duration, sample_period=T,
                             engine=engine, record_every=10)

    keys = ("q", "x", "f", "f_measured", "force_integral", "x_d")
    res_c, core, numba_rows = _runs6(run, keys)
    wall_c = res_c.summary.wall_time
    rtf = DURATION / wall_c
    res_py = run("python", 1.0)
    short_c = run("compiled", 1.0)
    err = max(float(np.max(np.abs(getattr(res_py, k) - getattr(short_c, k))))
              / max(float(np.max(np.abs(getattr(res_py, k)))), 1e-300) for k in keys)
    rtf_py = 1.0 / res_py.summary.wall_time
    m = res_c.summary.metrics
    return [
        Row("simulate 6-joint UR5 contact 5 s, digital T=1 ms (2nd-order filter, in_contact, ramp, "
            f"computation delay 1), {core}", rtf, "x real time", target=">= 50x", met=rtf >= 50.0,
            note=(f"the loop's wall {wall_c * 1e3:.0f} ms (best of 5); |x_end - x_inf| = "
                  f"{res_c.summary.distance_to_equilibrium:.1e} m; peak force {m.peak_force:.1f} N; "
                  f"1-min load {os.getloadavg()[0]:.1f}")),
        *numba_rows,
        Row("  peer: the Python loop of arm6, same digital loop (project vs itself)", rtf_py, "x real time",
            target=f"trajectories within {TRAJ_RTOL:g}", met=err <= TRAJ_RTOL, ratio=rtf / rtf_py, self_peer=True,
            note=(f"1 s of the same run (loop {res_py.summary.wall_time * 1e3:.0f} ms); ratio = real-time factors "
                  f"compiled / Python; max |python - compiled| / max|python| over q, x, f and the samples' "
                  f"measured force, integral and set point = {err:.1e}")),
    ]


if __name__ == "__main__":  # pragma: no cover
    for r in rows():
        print(r)
