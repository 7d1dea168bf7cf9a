"""The C core's 6-joint loops (``ccore6.c``, :func:`lyapforce.simulation.ccore.run6`) against the
numba core (:mod:`lyapforce.simulation.fastsim6`), the Python loop of
:mod:`lyapforce.simulation.arm6`, and the engine choice.

Runs are the :class:`~lyapforce.simulation.coremodel.Run6` that ``simulate_arm6(...,
engine="compiled")`` builds (captured on its way to :func:`ccore.run6`), on the built-in UR5
6-DOF arm (``examples/ur5_6dof.toml``), run again on both compiled cores: every kept array and
every sample agree within ``CORE_RTOL`` = 1e-12 relative to the largest magnitude of the numba
one, and the counts (steps done, divergence, contact losses) exactly. Both cores compute the
same floating-point operations in the same order (``-ffp-contract=off``); on x86-64 with gcc
they agree to the last bit, which ``test_the_cores_agree_to_the_last_bit_here`` records for
the run of each loop (it does not hold the other cases to it). The Python loop is the
independent reference (``TRAJ_RTOL`` = 1e-9, as tests/test_fastsim6.py).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_fastsim6_digital import BRANCH, FAST, SHORT, T, _problem
from test_fastsim6_digital import CASES as DIGITAL_CASES

from lyapforce.errors import SpecError
from lyapforce.plant.operational import load_arm6
from lyapforce.simulation import arm6 as arm6_module
from lyapforce.simulation import ccore
from lyapforce.simulation.arm6 import simulate_arm6
from lyapforce.spec import Gains, load_problem
from lyapforce.status import Engine

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "ur5_6dof.toml"
#: C core against the numba core: the same operations, so rounding-level agreement.
CORE_RTOL = 1e-12
#: C core against the Python loop (as tests/test_fastsim6.py).
TRAJ_RTOL = 1e-9
GAINS = Gains(5000.0, 500.0, 0.0, 4.0)
ARRAYS = ("t", "q", "x", "f", "qd", "w", "x_d", "t_samples", "f_measured", "force_integral", "x_d_samples")

REQUIRE_CC = os.environ.get("LYAPFORCE_REQUIRE_CC") == "1"
pytestmark = pytest.mark.skipif(ccore.unavailable_reason() is not None and not REQUIRE_CC,
                                reason=f"no C compiler: {ccore.unavailable_reason()}")

#: id: (the problem's tables, the run's settings); the digital ones are tests/test_fastsim6_digital.py's
#: feature cases (delay, digital and analog filters, integral variants, ramp, computation delay,
#: combinations), each checked there to act in its run.
CASES = {
    "continuous": ({}, {"sample_period": 0.0, "duration": 0.3}),
    "continuous-unplanned": ({}, {"sample_period": 0.0, "scenario": "unplanned"}),
    "digital-plain-substeps": ({}, {"substeps": 3}),
    **{key: (tables, settings) for key, (tables, settings, _) in DIGITAL_CASES.items()},
}


@pytest.fixture(scope="module")
def arm():
    p = _problem()
    return load_arm6(p.robot, p.pose_box().coordinates)


def _captured(monkeypatch, p, arm, gains=FAST, **kw):
    """``simulate_arm6(engine="compiled")`` on the C core, and the (model, run) it handed to it."""
    seen = []
    real = ccore.run6

    def spy(model, run):
        seen.append((model, run))
        return real(model, run)

    monkeypatch.setattr(ccore, "run6", spy)
    settings = {"branch": BRANCH, "duration": SHORT, "sample_period": T, "record_every": 1, **kw}
    res = simulate_arm6(p, gains, arm=arm, engine="compiled", **settings)
    monkeypatch.setattr(ccore, "run6", real)
    assert (res.summary.engine, res.summary.core) == ("compiled", "c")
    assert len(seen) == 1
    return res, seen[0]


def _worst(a, b) -> float:
    """Largest difference over every array, relative to ``b``'s largest magnitude; the counts equal."""
    assert (a.steps_done, a.diverged, a.contact_losses) == (b.steps_done, b.diverged, b.contact_losses)
    worst = abs(a.max_penetration - b.max_penetration) / max(abs(b.max_penetration), 1e-300)
    for name in ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if y is None:
            continue
        x, y = np.asarray(x), np.asarray(y)
        assert x.shape == y.shape, name
        if y.size:
            worst = max(worst, float(np.max(np.abs(x - y))) / max(float(np.max(np.abs(y))), 1e-300))
    return worst


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_c_core_matches_the_numba_core(case, arm, monkeypatch):
    from lyapforce.simulation import fastsim6

    tables, settings = CASES[case]
    _, (model, run) = _captured(monkeypatch, _problem(**tables), arm, **settings)
    c, nb = ccore.run6(model, run), fastsim6.run6(model, run)
    assert c.steps_done == run.steps and not c.diverged
    assert (c.t_samples is not None) == run.digital
    assert _worst(c, nb) <= CORE_RTOL


@pytest.mark.parametrize("sample_period", [0.0, T], ids=["continuous", "digital"])
def test_a_divergent_run_stops_where_the_numba_core_does(sample_period, arm, monkeypatch):
    from lyapforce.simulation import fastsim6

    bad = Gains(5.0e4, 0.1, 0.0, 4000.0)  # far outside (41)-(43): diverges within 0.35 s (0.11 s digital)
    _, (model, run) = _captured(monkeypatch, _problem(), arm, gains=bad, duration=1.0, stiffness=5e5,
                                sample_period=sample_period)
    c, nb = ccore.run6(model, run), fastsim6.run6(model, run)
    assert c.diverged and c.steps_done < run.steps
    assert _worst(c, nb) <= CORE_RTOL


def test_the_cores_agree_to_the_last_bit_here(arm, monkeypatch):
    """On this machine (x86-64, gcc) the C and numba cores give the very same numbers; recorded
    for one run of each loop (a compiler that rounds otherwise fails only this test)."""
    from lyapforce.simulation import fastsim6

    if not (sys.platform == "linux" and os.uname().machine == "x86_64"):
        pytest.skip("bit-identity recorded for x86-64 Linux only")
    tables, settings = CASES["combined-analog"]
    for p, kw in ((_problem(), CASES["continuous"][1]), (_problem(**tables), settings)):
        _, (model, run) = _captured(monkeypatch, p, arm, **kw)
        assert _worst(ccore.run6(model, run), fastsim6.run6(model, run)) == 0.0


def test_pose_matches_the_numba_core(arm):
    from lyapforce.simulation import fastsim6
    from lyapforce.simulation.coremodel import chain_model

    model = chain_model(arm.model, arm.frame_id, arm.name)
    rng = np.random.default_rng(5)
    for _ in range(10):
        q = arm.reference_q + rng.uniform(-1.0, 1.0, 6)
        a, b = ccore.pose6(model, q, arm.R0, arm.L), fastsim6.pose6(model, q, arm.R0, arm.L)
        for key in b:
            assert np.max(np.abs(a[key] - b[key])) <= CORE_RTOL * max(np.max(np.abs(b[key])), 1.0), key


@pytest.mark.parametrize("case", ["continuous", "combined-digital", "combined-analog"])
def test_c_core_matches_the_python_loop(case, arm):
    tables, settings = CASES[case]
    p = _problem(**tables)
    kw = {**dict(branch=BRANCH, duration=SHORT, sample_period=T, record_every=1, rho=1.0, arm=arm), **settings}
    py = simulate_arm6(p, FAST, engine="python", **kw)
    c = simulate_arm6(p, FAST, engine="auto", **kw)
    assert (py.summary.core, c.summary.core, c.summary.engine) == ("", "c", "compiled")
    assert c.to_dict()["core"] == "c"
    np.testing.assert_array_equal(py.t, c.t)
    names = ("q", "x", "f", "V") + (("f_measured", "force_integral", "x_d") if kw["sample_period"] else ())
    for name in names:
        a, b = getattr(py, name), getattr(c, name)
        assert a.shape == b.shape, name
        assert float(np.max(np.abs(a - b))) <= TRAJ_RTOL * max(float(np.max(np.abs(a))), 1e-300), name
    assert (py.summary.contact_losses, py.summary.diverged) == (c.summary.contact_losses, c.summary.diverged)


@pytest.mark.parametrize("case", ["continuous", "combined-digital", "combined-analog"])
def test_a_run_in_small_chunks_is_the_same_run(case, arm, monkeypatch):
    """The loop's state (delay line, filters, held torque, integral, counts, kept rows) carries
    across the calls of a chunked run (the chunks are what lets Ctrl-C in): 7-step chunks,
    boundaries inside samples of 2 steps too, give the very same run."""
    tables, settings = CASES[case]
    _, (model, run) = _captured(monkeypatch, _problem(**tables), arm, **{**settings, "record_every": 3})
    whole = ccore.run6(model, run)
    monkeypatch.setattr(ccore, "CHUNK", 7)
    chunked = ccore.run6(model, run)
    assert _worst(chunked, whole) == 0.0


def test_auto_and_compiled_run_the_c_core_and_say_so(arm):
    from lyapforce.cli.simulate import _engine_text

    p = load_problem(EXAMPLE)
    for kw in ({}, {"sample_period": T}):
        for engine in ("auto", "compiled"):
            s = simulate_arm6(p, GAINS, arm=arm, branch=BRANCH, duration=0.01, engine=engine, **kw).summary
            assert (s.engine, s.core) == ("compiled", "c")
            assert _engine_text(s) == "the compiled core in C"
    s = simulate_arm6(p, GAINS, arm=arm, branch=BRANCH, duration=0.01, engine="python").summary
    assert (s.engine, s.core) == ("python", "") and _engine_text(s) == "the Python loop"
    # full compensation runs in the Python loop only, whatever the compiler
    s = simulate_arm6(p, GAINS, arm=arm, branch=BRANCH, duration=0.01, controller="full").summary
    assert (s.engine, s.core) == ("python", "")


def test_without_the_c_core_the_numba_core_runs(arm, monkeypatch):
    from lyapforce.cli.simulate import _engine_text
    from lyapforce.simulation import fastsim6

    p = load_problem(EXAMPLE)
    monkeypatch.setattr(ccore, "run6_reason", lambda arm: "no C compiler (set aside by the test)")
    s = simulate_arm6(p, GAINS, arm=arm, branch=BRANCH, duration=0.01, engine="compiled").summary
    assert (s.engine, s.core) == ("compiled", "numba") and _engine_text(s) == "the compiled core in numba"
    # auto: numba when its kernel is ready (it is now), else the Python loop for a short run
    assert simulate_arm6(p, GAINS, arm=arm, branch=BRANCH, duration=0.01).summary.core == "numba"
    monkeypatch.setattr(fastsim6, "is_ready6", lambda digital=False: False)
    assert arm6_module._engine6(Engine.AUTO, arm, 10) == (Engine.PYTHON, "")
    assert arm6_module._engine6(Engine.AUTO, arm, fastsim6.COMPILE_WORTH_STEPS6) == (Engine.COMPILED, "numba")
    # neither compiled core: "compiled" is an error naming both reasons
    monkeypatch.setattr(fastsim6, "unsupported_reason6", lambda arm: "numba is not installed")
    with pytest.raises(SpecError, match="numba is not installed and no C compiler") as info:
        simulate_arm6(p, GAINS, arm=arm, branch=BRANCH, duration=0.01, engine="compiled")
    assert info.value.field == "engine"
    assert arm6_module._engine6(Engine.AUTO, arm, fastsim6.COMPILE_WORTH_STEPS6) == (Engine.PYTHON, "")


def test_a_failing_compiler_warns_and_the_next_engine_runs(arm, monkeypatch, tmp_path):
    monkeypatch.setitem(ccore._LIB, "lib", None)
    monkeypatch.setitem(ccore._LIB, "path", None)
    monkeypatch.setenv("LYAPFORCE_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("LYAPFORCE_CACHE", raising=False)
    monkeypatch.setattr(ccore, "_source", lambda: "this is not C;\n")
    p = load_problem(EXAMPLE)
    with pytest.warns(RuntimeWarning, match="C simulation core is not available"):
        s = simulate_arm6(p, GAINS, arm=arm, branch=BRANCH, duration=0.01, engine="compiled").summary
    assert (s.engine, s.core) == ("compiled", "numba")
    with pytest.warns(RuntimeWarning, match="C simulation core is not available"):
        assert arm6_module.prepare6(p, GAINS, arm, 10)  # the numba kernel (loaded by the run above)
    assert ccore._LIB["lib"] is None


def test_prepare6_builds_the_c_core(arm):
    assert arm6_module.prepare6(load_problem(EXAMPLE), GAINS, arm, 10)
    assert ccore.is_built()


def test_bad_runs_are_refused_naming_the_field(arm):
    from lyapforce.simulation.coremodel import Run6, chain_model
    from lyapforce.simulation.digital import SampleController

    p = _problem()
    model = chain_model(arm.model, arm.frame_id, arm.name)
    z6 = np.zeros(6)
    run = Run6(q0=arm.reference_q, x_d=z6, f_d=z6, n=p.environment.n, x0=np.asarray(p.environment.x0), k=1e4,
               R0=arm.R0, L=arm.L, gains=FAST, h=T, steps=1, digital=True)
    with pytest.raises(ValueError, match="sample"):
        ccore.run6(model, run)
    n6 = np.concatenate([p.environment.n, np.zeros(3)])
    noisy = SampleController(p.sensor, T, p.controller, n=n6, f_d=z6, f_dn=0.0, noise=np.zeros((2, 6)))
    with pytest.raises(ValueError, match="noise"):
        ccore.run6(model, Run6(**{**run.__dict__, "sample": noisy}))
    with pytest.raises(ValueError, match="record_every"):
        ccore.run6(model, Run6(**{**run.__dict__, "digital": False, "record_every": 0}))
    from lyapforce.plant.robots import load_robot
    from lyapforce.simulation.coremodel import export_model
    from lyapforce.spec import default_problem

    three = export_model(load_robot(default_problem().robot))  # the 3-joint UR5
    with pytest.raises(ValueError, match="6 joints, not 3"):
        ccore.run6(three, Run6(**{**run.__dict__, "digital": False}))


def test_the_6_joint_c_path_never_imports_numba(tmp_path):
    code = (
        "import sys\n"
        "import numpy as np\n"
        "from pathlib import Path\n"
        "from lyapforce.plant.operational import load_arm6\n"
        "from lyapforce.simulation import ccore\n"
        "from lyapforce.simulation.coremodel import Run6, chain_model\n"
        "from lyapforce.spec import Gains, load_problem\n"
        f"p = load_problem(Path({str(EXAMPLE)!r}))\n"
        "arm = load_arm6(p.robot, p.pose_box().coordinates)\n"
        "z6 = np.zeros(6)\n"
        "run = Run6(q0=arm.reference_q, x_d=z6, f_d=z6, n=p.environment.n, x0=np.asarray(p.environment.x0),\n"
        "           k=1e4, R0=arm.R0, L=arm.L, gains=Gains(1.0, 1.0, 0.0, 1.0), h=1e-3, steps=5, record_every=1)\n"
        "r = ccore.run6(chain_model(arm.model, arm.frame_id, arm.name), run)\n"
        "assert len(r.t) == 6 and r.steps_done == 5\n"
        "assert 'numba' not in sys.modules, 'numba was imported'\n"
    )
    env = {**os.environ, "LYAPFORCE_CACHE_DIR": str(tmp_path)}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
