"""The C simulation core against the numba core, the Python loop and its build cache.

Runs are the :class:`~lyapforce.simulation.coremodel.CompiledRun` that ``simulate(...,
engine="compiled")`` builds (captured on its way to :func:`lyapforce.simulation.ccore.run`),
run again on both compiled cores: every recorded array agrees within ``CORE_RTOL`` relative to
its largest magnitude (both cores compute the same floating-point operations in the same order;
on x86-64 with gcc they agree to the last bit, but the test does not require it). The Python
loop is the independent reference (``TRAJ_RTOL`` as in ``tests/test_fastsim.py``).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from lyapforce.plant.robots import PointRobot, load_robot
from lyapforce.simulation import ccore, coremodel
from lyapforce.simulation.simulate import SensorModel, simulate
from lyapforce.spec import ControllerSpec, Gains, default_problem

#: C core against the numba core: the same operations, so rounding-level agreement.
CORE_RTOL = 1e-12
#: C core against the Python loop (as tests/test_fastsim.py's compiled-vs-Python tolerance).
TRAJ_RTOL = 1e-9
GAINS = Gains(kp=5000.0, kd=500.0, kf=2.0, ki=10.0)
FIELDS = ("t", "q", "qd", "x", "J", "xdot", "f", "f_measured", "tau", "force_integral", "x_d")

REQUIRE_CC = os.environ.get("LYAPFORCE_REQUIRE_CC") == "1"
needs_cc = pytest.mark.skipif(ccore.unavailable_reason() is not None and not REQUIRE_CC,
                              reason=f"no C compiler: {ccore.unavailable_reason()}")
pytestmark = needs_cc

CASES = {
    "digital-no-filter": {},
    "digital-semi-implicit": {"integrator": "semi-implicit"},
    "digital-filter-1": {"sensor": SensorModel(cutoff_hz=60.0, filter_order=1)},
    "digital-filter-2-delay-noise": {"sensor": SensorModel(cutoff_hz=80.0, filter_order=2, damping=0.6,
                                                           delay_samples=3, noise_std=0.2, seed=1)},
    "analog-filter-2-substeps": {"sensor": SensorModel(cutoff_hz=50.0, filter="analog", filter_order=2,
                                                       damping=0.7, noise_std=0.1, delay_samples=1),
                                 "substeps": 2},
    "in-contact-ramp": {"controller_spec": ControllerSpec(integral="in_contact", contact_threshold=2.0,
                                                          approach_speed_limit=0.05)},
    "clamped-late-semi": {"controller_spec": ControllerSpec(integral="clamped", integral_limit=0.5,
                                                            computation_delay=1),
                          "integrator": "semi-implicit"},
    "setpoint-substeps-3": {"scenario": "setpoint", "substeps": 3},
    "full-unplanned": {"controller": "full", "scenario": "unplanned"},
    "continuous-rk4": {"sample_period": 0.0, "step": 1e-3},
    "continuous-full-semi": {"sample_period": 0.0, "step": 1e-3, "controller": "full",
                             "integrator": "semi-implicit"},
    "continuous-full-rk4": {"sample_period": 0.0, "step": 1e-3, "controller": "full"},
    "continuous-in-contact": {"sample_period": 0.0, "step": 1e-3,
                              "controller_spec": ControllerSpec(integral="in_contact")},
    "continuous-clamped-ramp": {"sample_period": 0.0, "step": 1e-3, "integrator": "semi-implicit",
                                "controller_spec": ControllerSpec(integral="clamped", integral_limit=0.5,
                                                                  approach_speed_limit=0.05)},
}


@pytest.fixture(scope="module")
def ur5_setup():
    problem = default_problem()
    return problem, load_robot(problem.robot)


def _captured(monkeypatch, problem, robot, **kw):
    """``simulate(engine="compiled")`` on the C core, and the (model, run) it handed to it."""
    seen = []
    real = ccore.run

    def spy(model, spec=None, **fields):
        seen.append((model, spec))
        return real(model, spec, **fields)

    monkeypatch.setattr(ccore, "run", spy)
    res = simulate(problem, GAINS, robot=robot, engine="compiled", **{"duration": 0.5, "sample_period": 1e-3,
                                                                      "compute_lyapunov": False, **kw})
    monkeypatch.setattr(ccore, "run", real)
    assert res.summary.engine == "compiled" and res.summary.core == "c"
    assert len(seen) == 1
    return res, seen[0]


def _worst(a, b, fields=FIELDS) -> float:
    worst = 0.0
    assert len(a.t) == len(b.t)
    for name in fields:
        x, y = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
        assert x.shape == y.shape, name
        scale = max(float(np.max(np.abs(y))) if y.size else 0.0, 1e-300)
        worst = max(worst, float(np.max(np.abs(x - y))) / scale if y.size else 0.0)
    if hasattr(b, "t_diverged"):
        assert (a.t_diverged, a.x_diverged is None) == (b.t_diverged, b.x_diverged is None)
    return worst


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_c_core_matches_the_numba_core(case: str, ur5_setup, monkeypatch) -> None:
    from lyapforce.simulation import fastsim

    problem, robot = ur5_setup
    _, (model, spec) = _captured(monkeypatch, problem, robot, **CASES[case])
    c, nb = ccore.run(model, spec), fastsim.run(model, spec)
    assert len(c.t) == spec.steps + 1
    assert _worst(c, nb) <= CORE_RTOL


@pytest.mark.parametrize("robot_name", ["point", "handmade-prismatic"])
@pytest.mark.parametrize("controller", ["paper", "full"])
def test_other_models_match_the_numba_core(robot_name: str, controller: str) -> None:
    from lyapforce.simulation import fastsim
    from tests.test_fastsim import _handmade

    robot = PointRobot() if robot_name == "point" else _handmade()
    model = coremodel.export_model(robot)
    rng = np.random.default_rng(3)
    for _ in range(5):  # the dynamics at random states
        q, qd = rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3)
        a, b = ccore.dynamics(model, q, qd), fastsim.dynamics(model, q, qd)
        for key in b:
            assert np.max(np.abs(a[key] - b[key])) <= CORE_RTOL * max(np.max(np.abs(b[key])), 1.0), key
    q0 = np.zeros(3) + 0.1 if robot_name == "point" else robot.reference_q + 0.2
    x0 = robot.fk(q0) if robot_name != "point" else q0
    n = np.array([0.0, 0.0, -1.0])
    x_d = x0 + np.array([0.01, 0.005, 0.002])
    z = np.zeros(3)
    common = dict(controller=controller, gains=GAINS, m_d=4.0, q0=q0, qd0=z, integral0=z, x_d0=x_d, x_d1=x_d,
                  n=n, x0=x0, k=1e4, f_d=5.0 * n, x_inf=x_d, steps=300, integrator="rk4", r2=1.0, v2max=100.0)
    for extra in (dict(T=1e-3, substeps=2, delay_samples=2), dict(h=5e-4, integrator="semi-implicit")):
        spec = coremodel.CompiledRun(**{**common, **extra})
        c, nb = ccore.run(model, spec), fastsim.run(model, spec)
        assert len(c.t) >= 2
        assert _worst(c, nb) <= CORE_RTOL


def test_a_divergent_run_stops_where_the_numba_core_does(ur5_setup, monkeypatch) -> None:
    from lyapforce import tolerances as tol
    from lyapforce.simulation import fastsim

    problem, robot = ur5_setup
    monkeypatch.setattr(tol, "DIVERGENCE_SPEED", 0.02)
    res, (model, spec) = _captured(monkeypatch, problem, robot)
    assert res.metrics.diverged
    c, nb = ccore.run(model, spec), fastsim.run(model, spec)
    assert c.t_diverged is not None and c.t_diverged == nb.t_diverged
    assert len(c.t) < spec.steps + 1
    np.testing.assert_allclose(c.x_diverged, nb.x_diverged, rtol=CORE_RTOL, atol=0)
    assert _worst(c, nb) <= CORE_RTOL


@pytest.mark.parametrize("kw", [{}, {"sample_period": 0.0, "step": 1e-3}], ids=["digital", "continuous"])
def test_c_core_matches_the_python_loop(kw, ur5_setup) -> None:
    problem, robot = ur5_setup
    common = {"duration": 0.5, "sample_period": 1e-3, "compute_lyapunov": False,
              "sensor": SensorModel(cutoff_hz=80.0, delay_samples=2), **kw}
    if kw:
        common.pop("sensor")
    py = simulate(problem, GAINS, robot=robot, engine="python", **common)
    c = simulate(problem, GAINS, robot=robot, engine="auto", **common)
    assert (py.summary.core, c.summary.core, c.summary.engine) == ("", "c", "compiled")
    assert c.to_dict()["core"] == "c"
    assert _worst(c, py, tuple(f for f in FIELDS if f != "J") + ("u",)) <= TRAJ_RTOL
    assert c.metrics.converged == py.metrics.converged


@pytest.mark.parametrize("case", ["digital-filter-2-delay-noise", "analog-filter-2-substeps", "clamped-late-semi",
                                  "continuous-clamped-ramp"])
def test_a_run_in_small_chunks_is_the_same_run(case: str, ur5_setup, monkeypatch) -> None:
    """The loop's state (delay line, filters, held torque, integral) carries across the calls of a
    chunked run (the chunks are what lets Ctrl-C in): 7-sample chunks give the very same run."""
    problem, robot = ur5_setup
    _, (model, spec) = _captured(monkeypatch, problem, robot, **CASES[case])
    whole = ccore.run(model, spec)
    monkeypatch.setattr(ccore, "CHUNK", 7)
    chunked = ccore.run(model, spec)
    assert _worst(chunked, whole) == 0.0


def test_bad_runs_are_refused_naming_the_field() -> None:
    model = coremodel.export_model(PointRobot())
    z = np.zeros(3)
    common = dict(controller="paper", gains=GAINS, m_d=None, q0=z, qd0=z, integral0=z, x_d0=z, x_d1=z,
                  n=np.array([0.0, 0.0, 1.0]), x0=z, k=1.0, f_d=z, x_inf=z, steps=10, integrator="rk4",
                  r2=1.0, v2max=1.0)
    with pytest.raises(ValueError, match="step h"):
        ccore.run(model, **common)
    with pytest.raises(ValueError, match="substeps"):
        ccore.run(model, T=1e-3, substeps=0, **common)
    with pytest.raises(ValueError, match="noise"):
        ccore.run(model, T=1e-3, noise=np.zeros((3, 3)), **common)


# --------------------------------------------------------------------------- the build cache
def _fresh(monkeypatch, tmp_path, **env):
    """The library forgotten by this process, the cache in ``tmp_path`` (or as ``env`` says)."""
    monkeypatch.setitem(ccore._LIB, "lib", None)
    monkeypatch.setitem(ccore._LIB, "path", None)
    monkeypatch.setenv("LYAPFORCE_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("LYAPFORCE_CACHE", raising=False)  # conftest turns the cache off
    for key, value in env.items():
        monkeypatch.setenv(key, value)


def _count_compiles(monkeypatch) -> list:
    calls = []
    real = ccore._compile
    monkeypatch.setattr(ccore, "_compile", lambda *a: (calls.append(a), real(*a))[1])
    return calls


def test_second_build_hits_the_cache_and_damage_is_rebuilt(monkeypatch, tmp_path) -> None:
    _fresh(monkeypatch, tmp_path)
    calls = _count_compiles(monkeypatch)
    path = ccore.build(show=False)
    assert path.parent == tmp_path / "ccore" and path.name.startswith("ccore-") and len(calls) == 1
    assert not [p for p in path.parent.iterdir() if p.name.startswith(".ccore-")]  # no temporaries left
    monkeypatch.setitem(ccore._LIB, "lib", None)
    assert ccore.is_built() and ccore.build(show=False) == path and len(calls) == 1  # no compiler call
    # damaged (a new file: this process maps the old one); a fresh process rebuilds it
    tmp = path.with_name("damaged")
    tmp.write_bytes(b"not a shared library")
    os.replace(tmp, path)
    code = ("from lyapforce.simulation import ccore\n"
            "p = ccore.build(show=False)\n"
            "print(ccore._LIB['builds'], p)\n")
    env = {**os.environ, "LYAPFORCE_CACHE_DIR": str(tmp_path)}
    env.pop("LYAPFORCE_CACHE", None)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["1", str(path)]
    assert path.read_bytes()[:4] == b"\x7fELF" or sys.platform != "linux"


def test_cache_off_builds_into_a_temporary_folder(monkeypatch, tmp_path) -> None:
    _fresh(monkeypatch, tmp_path, LYAPFORCE_CACHE="off")
    monkeypatch.setitem(ccore._TEMP, "dir", None)
    path = ccore.build(show=False)
    assert tmp_path not in path.parents and path.is_file()
    assert path.parent.name.startswith("lyapforce-ccore-")


def test_an_unwritable_cache_folder_builds_into_a_temporary_one(monkeypatch, tmp_path) -> None:
    blocked = tmp_path / "ro"
    blocked.mkdir()
    (blocked / "ccore").write_text("a file where the library folder would go")  # mkdir fails: not writable
    _fresh(monkeypatch, blocked)
    monkeypatch.setitem(ccore._TEMP, "dir", None)
    path = ccore.build(show=False)
    assert blocked not in path.parents and path.parent.name.startswith("lyapforce-ccore-") and path.is_file()


def test_missing_compiler_falls_back_or_is_an_error(monkeypatch, tmp_path, ur5_setup) -> None:
    from lyapforce.errors import SpecError

    _fresh(monkeypatch, tmp_path, CC="/nonexistent/cc")
    assert not ccore.is_available() and "/nonexistent/cc" in ccore.unavailable_reason()
    with pytest.raises(ccore.CompilerError, match="nonexistent"):
        ccore.build()
    problem, robot = ur5_setup
    kw = {"duration": 0.01, "sample_period": 1e-3, "compute_lyapunov": False}
    res = simulate(problem, GAINS, robot=robot, **kw)  # auto: the numba core if compiled, else Python
    assert res.summary.core in ("numba", "")
    import lyapforce.simulation.fastsim as fastsim

    monkeypatch.setattr(fastsim, "unsupported_reason", lambda robot: "numba is not installed")
    with pytest.raises(SpecError, match="engine.*nonexistent"):
        simulate(problem, GAINS, robot=robot, engine="compiled", **kw)


def test_compiler_failure_is_a_clear_error(monkeypatch, tmp_path) -> None:
    _fresh(monkeypatch, tmp_path)
    monkeypatch.setattr(ccore, "_source", lambda: "this is not C;\n")
    with pytest.raises(ccore.CompilerError, match="failed on the simulation core"):
        ccore.build(show=False)
    assert not list((tmp_path / "ccore").iterdir())  # nothing half-written


def test_the_c_path_never_imports_numba(tmp_path) -> None:
    code = (
        "import sys\n"
        "from lyapforce.simulation import ccore, coremodel\n"
        "from lyapforce.plant.robots import PointRobot\n"
        "from lyapforce.spec import Gains\n"
        "import numpy as np\n"
        "z = np.zeros(3)\n"
        "r = ccore.run(coremodel.export_model(PointRobot()), controller='paper', gains=Gains(1.0, 1.0, 0.0, 1.0),\n"
        "              m_d=None, q0=z, qd0=z, integral0=z, x_d0=z, x_d1=z, n=np.array([0.0, 0.0, 1.0]), x0=z,\n"
        "              k=1.0, f_d=z, x_inf=z, steps=5, integrator='rk4', r2=1.0, v2max=1.0, T=1e-3)\n"
        "assert len(r.t) == 6\n"
        "assert 'numba' not in sys.modules, 'numba was imported'\n"
    )
    env = {**os.environ, "LYAPFORCE_CACHE_DIR": str(tmp_path)}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr


def test_forked_workers_use_the_library() -> None:
    """A worker forked after the build runs the core (the loaded library is inherited)."""
    import multiprocessing as mp

    if "fork" not in mp.get_all_start_methods():  # pragma: no cover - Windows
        pytest.skip("no fork")
    ccore.build(show=False)
    with mp.get_context("fork").Pool(1) as pool:
        out = pool.apply(ccore.dynamics, (coremodel.export_model(PointRobot()), np.zeros(3), np.zeros(3)))
    np.testing.assert_array_equal(out["B_Q"], ccore.dynamics(coremodel.export_model(PointRobot()),
                                                            np.zeros(3), np.zeros(3))["B_Q"])


def test_compiler_is_found_through_cc(monkeypatch) -> None:
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no compiler")
    monkeypatch.setenv("CC", cc)
    assert ccore._compiler() == cc
