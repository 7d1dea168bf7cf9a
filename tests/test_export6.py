"""The exported controller of a 6-DOF problem (m = 6): the header's lf_coordinates and lf_step, and
the Python module's, against Arm6, Pinocchio's log3 and the law (16) at m = 6.

Tolerances: the coordinates x and their rate against Arm6 (Pinocchio) relative 1e-12 on x and
1e-10 on ẋ (different operation orders; J_l⁻¹ and the Jacobian), the law against
:func:`lyapforce.simulation.arm6.law16_operational` 1e-12 relative (the same expression printed in
C and in Python).
"""

from __future__ import annotations

import ctypes
import importlib.util
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from typer.testing import CliRunner

from lyapforce.cli import app
from lyapforce.errors import SpecError
from lyapforce.export import registry
from lyapforce.export.c_header import c_header
from lyapforce.export.controller import controller_export
from lyapforce.export.python_module import python_module
from lyapforce.gains.workflow import design
from lyapforce.plant.operational import left_jacobian_inv, load_arm6
from lyapforce.simulation.arm6 import law16_operational
from lyapforce.spec import Gains, problem_from_dict

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "ur5_6dof.toml"
CC = shutil.which("cc") or shutil.which("gcc")
#: As tests/test_export.py: under LYAPFORCE_REQUIRE_CC=1 (CI, which installs gcc) a missing
#: compiler fails these tests instead of skipping them.
REQUIRE_CC = os.environ.get("LYAPFORCE_REQUIRE_CC") == "1"
needs_cc = pytest.mark.skipif(CC is None and not REQUIRE_CC, reason="no C compiler (cc): CI installs gcc")


def _digital_problem():
    d = tomllib.loads(EXAMPLE.read_text())
    d["simulation"]["sample_period"] = 0.001
    return problem_from_dict(d)


@pytest.fixture(scope="module")
def run6():
    return design(_digital_problem(), show_progress=False)


@pytest.fixture(scope="module")
def ctrl6(run6):
    return controller_export(run6)


@pytest.fixture(scope="module")
def arm(run6):
    p = run6.problem
    return load_arm6(p.robot, p.pose_box().coordinates)


@pytest.fixture(scope="module")
def lib(ctrl6, tmp_path_factory):
    assert CC is not None, "no C compiler (cc) although LYAPFORCE_REQUIRE_CC=1"
    tmp = tmp_path_factory.mktemp("c6")
    (tmp / "lyapforce_controller.h").write_text(c_header(ctrl6))
    (tmp / "w.c").write_text(
        '#include <stddef.h>\n#include "lyapforce_controller.h"\n'
        "size_t w_size(void) { return sizeof(lf_state); }\n"
        "void w_reset(void *s) { lf_reset((lf_state *)s); }\n"
        "void w_step(void *s, const double *x, const double *v, const double *f, const double *g, double *u)\n"
        "{ lf_step(lf_certified_params(), (lf_state *)s, x, v, f, g, u); }\n"
        "void w_coords(const double *R, const double *p, const double *tw, double *x, double *xd)\n"
        "{ lf_coordinates(R, p, tw, x, xd); }\n"
        # the run-time checks: a caller's lf_params with a limit, the status, the period check
        "size_t w_psize(void) { return sizeof(lf_params); }\n"
        "void w_params(void *p, const double *u_max)\n"
        "{ int i; *(lf_params *)p = *lf_certified_params(); for (i = 0; i < LF_M; ++i) ((lf_params *)p)->u_max[i] = u_max[i]; }\n"
        "int w_step_status(const void *p, void *s, const double *x, const double *v, const double *f, const double *g,\n"
        "                  double *u) { return lf_step((const lf_params *)p, (lf_state *)s, x, v, f, g, u); }\n"
        "int w_period_ok(const void *p, double dt) { return lf_period_ok((const lf_params *)p, dt); }\n"
    )
    so = tmp / "w.so"
    subprocess.run([CC, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-shared", "-fPIC",
                    str(tmp / "w.c"), "-o", str(so), "-lm"], check=True, capture_output=True, text=True)
    out = ctypes.CDLL(str(so))
    out.w_size.restype = out.w_psize.restype = ctypes.c_size_t
    out.w_period_ok.argtypes = [ctypes.c_void_p, ctypes.c_double]
    return out


@pytest.fixture(scope="module")
def py6(ctrl6, tmp_path_factory):
    path = tmp_path_factory.mktemp("py6") / "lyapforce_controller6.py"
    path.write_text(python_module(ctrl6))
    spec = importlib.util.spec_from_file_location("lyapforce_controller6", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _arr(values) -> ctypes.Array:
    a = np.ascontiguousarray(values, dtype=float)
    return (ctypes.c_double * a.size)(*a)


def _c_coords(lib, R, p, twist):
    x, xd = (ctypes.c_double * 6)(), (ctypes.c_double * 6)()
    lib.w_coords(_arr(np.asarray(R).ravel()), _arr(p), _arr(twist), x, xd)
    return np.array(x), np.array(xd)



def _plant6(arm, task):  # noqa: ANN001, ANN202 - the plane's force at x and q̈ = ABA(q, q̇, τ − J_xᵀ f)
    model, data = arm.model, arm.model.createData()
    n6 = np.concatenate([task.n_p, np.zeros(3)])

    def contact(x):
        pen = float(task.n_p @ (x[:3] - task.x0p))
        return task.k * pen * n6 if pen > 0.0 else np.zeros(6)

    def accel(q, qd, tau):
        Jx = arm.jacobian_x(q)
        return np.array(pin.aba(model, data, q, qd, tau - Jx.T @ contact(arm.coords(q))))

    return contact, accel


def _rk4(accel, q, qd, tau, h):  # noqa: ANN001, ANN202 - one RK4 step of q̈ = accel(q, q̇, τ), τ held
    a1 = accel(q, qd, tau)
    a2 = accel(q + 0.5 * h * qd, qd + 0.5 * h * a1, tau)
    a3 = accel(q + 0.5 * h * (qd + 0.5 * h * a1), qd + 0.5 * h * a2, tau)
    a4 = accel(q + h * (qd + 0.5 * h * a2), qd + h * a3, tau)
    v2, v3, v4 = qd + 0.5 * h * a1, qd + 0.5 * h * a2, qd + h * a3
    return q + h / 6 * (qd + 2 * v2 + 2 * v3 + v4), qd + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)

def test_the_export_is_six_dimensional(ctrl6, run6):
    box = run6.problem.pose_box()
    assert ctrl6.m == 6 and len(ctrl6.normal) == 6 and ctrl6.normal[3:] == (0.0, 0.0, 0.0)
    np.testing.assert_allclose(ctrl6.x_target, box.x_of(run6.problem.task.position, run6.problem.task.orientation))
    R0 = np.array(ctrl6.coordinates["R0"]).reshape(3, 3)
    np.testing.assert_allclose(R0, pin.exp3(np.array(box.coordinates.reference_orientation)), atol=1e-15)
    text = c_header(ctrl6)
    assert "#define LF_M 6" in text and "static inline void lf_coordinates(" in text
    assert "Coordinates (m = 6): x = (p, L phi)" in text


@needs_cc
def test_lf_coordinates_are_arm6s_coordinates_and_rates(lib, py6, arm):
    rng = np.random.default_rng(11)
    for _ in range(25):
        q = arm.reference_q + rng.uniform(-0.5, 0.5, 6)
        qd = rng.uniform(-1.0, 1.0, 6)
        p, R = arm.pose(q)
        twist = arm.jacobian(q) @ qd
        want_x, want_xd = arm.coords(q), arm.jacobian_x(q) @ qd
        for x, xd in (_c_coords(lib, R, p, twist), tuple(map(np.array, py6.coordinates(R.ravel().tolist(),
                                                                                        p.tolist(), twist.tolist())))):
            np.testing.assert_allclose(x, want_x, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(xd, want_xd, rtol=1e-10, atol=1e-10 * np.abs(want_xd).max())


@needs_cc
@pytest.mark.parametrize("angle", [0.0, 1e-7, 0.4, 2.5, np.pi - 0.05, np.pi - 1e-4])
def test_lf_coordinates_on_every_branch_of_the_rotation_vector(lib, py6, ctrl6, angle):
    R0 = np.array(ctrl6.coordinates["R0"]).reshape(3, 3)
    L = ctrl6.coordinates["length_scale"]
    rng = np.random.default_rng(int(angle * 1e4))
    for _ in range(5):
        a = rng.normal(size=3)
        phi = angle * a / np.linalg.norm(a)
        R = pin.exp3(phi) @ R0
        p, twist = rng.normal(size=3), rng.normal(size=6)
        want_xd = np.concatenate([twist[:3], L * left_jacobian_inv(phi) @ twist[3:]])
        for x, xd in (_c_coords(lib, R, p, twist),
                      tuple(map(np.array, py6.coordinates(R.ravel().tolist(), p.tolist(), twist.tolist())))):
            np.testing.assert_allclose(x[:3], p, rtol=0, atol=0)
            np.testing.assert_allclose(x[3:] / L, phi, rtol=0, atol=1e-9)  # φ near π: O(eps/(π-θ))
            np.testing.assert_allclose(pin.exp3(x[3:] / L) @ R0, R, rtol=0, atol=1e-13)
            np.testing.assert_allclose(xd, want_xd, rtol=1e-7, atol=1e-9)


@needs_cc
def test_lf_step_is_the_law_at_m6(lib, py6, ctrl6):
    g6 = Gains(ctrl6.kp, ctrl6.kd, ctrl6.kf, ctrl6.ki)
    T = ctrl6.sample_period
    f_d, x_d = np.array(ctrl6.f_d), np.array(ctrl6.x_target)
    rng = np.random.default_rng(2)
    state = ctypes.create_string_buffer(lib.w_size())
    lib.w_reset(state)
    ps = py6.State()
    params = py6.certified_params()
    w = np.zeros(6)
    for _ in range(5):
        x, xdot, f, g = (rng.normal(size=6) for _ in range(4))
        want = law16_operational(g6, x, xdot, x_d, f_d, f, w) + g
        u = (ctypes.c_double * 6)()
        lib.w_step(state, _arr(x), _arr(xdot), _arr(f), _arr(g), u)
        np.testing.assert_allclose(np.array(u), want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
        u_py = py6.step(params, ps, x.tolist(), xdot.tolist(), f.tolist(), g.tolist())
        np.testing.assert_allclose(np.array(u_py), want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
        w = w + T * (f_d - f)  # the printed integral, rectangle rule


@needs_cc
def test_the_run_time_checks_at_m6(lib, py6, ctrl6):
    """At m = 6 as at m = 3 (tests/test_export_guards.py): with a limit on every component, u is the
    law (16) at m = 6 clipped (C and Python, 1e-12 relative), LF_SATURATED exactly when a component
    was clipped, and the integral of a clipped component holds; NaN or inf in any entry of any input
    returns LF_NONFINITE_INPUT, leaves the C state's bytes and the Python state unchanged and outputs
    the previous u; the period check flags both sides of its tolerance."""
    from lyapforce.export.controller import PERIOD_TOLERANCE, STATUS_CODES

    ok, nonfinite, saturated = STATUS_CODES["ok"], STATUS_CODES["nonfinite_input"], STATUS_CODES["saturated"]
    g6 = Gains(ctrl6.kp, ctrl6.kd, ctrl6.kf, ctrl6.ki)
    T = ctrl6.sample_period
    f_d, x_d = np.array(ctrl6.f_d), np.array(ctrl6.x_target)
    u_max = np.array([180.0, 200.0, 190.0, 210.0, 200.0, 190.0])
    params = ctypes.create_string_buffer(lib.w_psize())
    lib.w_params(params, _arr(u_max))
    state = ctypes.create_string_buffer(lib.w_size())
    lib.w_reset(state)
    pp, ps = py6.certified_params(), py6.State()
    pp.u_max = u_max.tolist()
    rng = np.random.default_rng(6)
    w, prev, seen = np.zeros(6), None, set()
    for j in range(120):
        x, xdot, f, g = (rng.normal(size=6) * 0.02 + np.asarray(ctrl6.x_target), rng.normal(size=6) * 0.1,
                         rng.normal(size=6) * 5.0, rng.normal(size=6) * 5.0)
        u = (ctypes.c_double * 6)()
        if j > 3 and j % 3 == 0:  # a rejected sample: entry j % 6 of input (j // 3) % 4
            bad = [x.copy(), xdot.copy(), f.copy(), g.copy()]
            bad[(j // 3) % 4][j % 6] = (np.nan, np.inf, -np.inf)[(j // 12) % 3]
            before, before_py = state.raw, (list(ps.w), list(ps.u_held), ps.j, list(ps.x0))
            assert lib.w_step_status(params, state, *map(_arr, bad), u) == nonfinite
            status, u_py = py6.step_status(pp, ps, *(v.tolist() for v in bad))
            assert status == nonfinite and state.raw == before
            assert (list(ps.w), list(ps.u_held), ps.j, list(ps.x0)) == before_py
            np.testing.assert_array_equal(np.array(u), prev)
            np.testing.assert_array_equal(np.array(u_py), prev)
            continue
        raw = law16_operational(g6, x, xdot, x_d, f_d, f, w) + g
        clipped = np.abs(raw) > u_max
        want = np.clip(raw, -u_max, u_max)
        status = lib.w_step_status(params, state, _arr(x), _arr(xdot), _arr(f), _arr(g), u)
        status_py, u_py = py6.step_status(pp, ps, x.tolist(), xdot.tolist(), f.tolist(), g.tolist())
        assert status == status_py == (saturated if clipped.any() else ok)
        np.testing.assert_allclose(np.array(u), want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
        np.testing.assert_allclose(np.array(u_py), want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
        assert np.all(np.abs(np.array(u)) <= u_max)
        w = np.where(clipped, w, w + T * (f_d - f))  # the printed integral, held where u was clipped
        np.testing.assert_allclose(ps.w, w, rtol=1e-12, atol=1e-15)
        prev = np.array(u)
        seen |= {"clipped"} if clipped.any() else {"inside"}
    assert seen == {"clipped", "inside"}
    for dt, want_ok in ((T * (1 + 0.999 * PERIOD_TOLERANCE), 1), (T * (1 - 0.999 * PERIOD_TOLERANCE), 1),
                        (T * (1 + 1.001 * PERIOD_TOLERANCE), 0), (T * (1 - 1.001 * PERIOD_TOLERANCE), 0)):
        assert lib.w_period_ok(params, dt) == want_ok and py6.period_ok(pp, dt) is bool(want_ok)


def test_the_header_comments_are_ascii_without_lost_symbols(ctrl6):
    """Every symbol of the comment block is spelled out (phi, R0, L^2, beta), none lost to '?'."""
    text = c_header(ctrl6)
    comments = text[:text.index("#ifndef")]
    assert text.isascii() and "?" not in comments
    for words in ("x = (p, L phi)", "R = exp([phi]x) R0", "k_P L^2", "J_x = dx/dq = T(x)^-1 J",
                  "f = (f_p, 0, 0, 0)", "B = betaI"):
        assert words in comments, words


def test_python_coordinates_take_rows_or_a_flat_list_and_refuse_other_shapes(py6):
    R = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]
    flat = [v for row in R for v in row]
    p, tw = [0.4, 0.0, 0.15], [0.0] * 6
    assert py6.coordinates(R, p, tw) == py6.coordinates(flat, p, tw)
    assert py6.coordinates(np.array(R), p, tw) == py6.coordinates(flat, p, tw)
    with pytest.raises(ValueError, match="9 numbers"):
        py6.coordinates(flat[:8], p, tw)


def test_vendor_files_refuse_a_six_dof_controller(ctrl6):
    for name in ("franka", "ros2-admittance", "fzi-compliance"):
        with pytest.raises(SpecError, match="translational"):
            registry.export_files(name, ctrl6)


def test_cli_exports_a_six_dof_controller(tmp_path):
    src = EXAMPLE.read_text().replace("sample_period = 0.0 ", "sample_period = 0.001 ", 1)
    prob = tmp_path / "u6.toml"
    prob.write_text(src)
    runner = CliRunner()
    r = runner.invoke(app, ["export", str(prob), "--format", "python", "--out", str(tmp_path / "py"), "-q"])
    assert r.exit_code == 0, r.output
    text = (tmp_path / "py" / "lyapforce_controller.py").read_text()
    assert "M = 6" in text and "def coordinates(R, p, twist):" in text
    import time

    t0 = time.perf_counter()
    r = runner.invoke(app, ["export", str(prob), "--format", "franka", "--out", str(tmp_path / "fr"), "-q"])
    assert r.exit_code == 2 and "translational" in r.output
    assert r.output.count("\n") == 1 and time.perf_counter() - t0 < 5.0  # one line, before any tuning
    r = runner.invoke(app, ["export", str(EXAMPLE), "--format", "c", "--out", str(tmp_path / "c"), "-q"])
    assert r.exit_code == 2 and "sample period" in r.output  # the example is continuous-time
    assert "--sample-period" in r.output  # ... and the error says how to give one
    # --sample-period T designs and exports it at T, as a problem with simulation.sample_period = T
    r = runner.invoke(app, ["export", str(EXAMPLE), "--format", "python", "--out", str(tmp_path / "pyT"), "-q",
                            "--sample-period", "0.001"])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "pyT" / "lyapforce_controller.py").read_text() == text
    for bad in ("0", "-0.001", "nan"):
        r = runner.invoke(app, ["export", str(EXAMPLE), "--format", "c", "--out", str(tmp_path / "bad"), "-q",
                                "--sample-period", bad])
        assert r.exit_code == 2 and "--sample-period" in r.output and "Traceback" not in r.output
    code = f"import sys; sys.path.insert(0, {str(tmp_path / 'py')!r}); import lyapforce_controller as m; " \
           "print(m.coordinates([1,0,0,0,-1,0,0,0,-1], [0.4,0,0.15], [0,0,0,0,0,0]))"
    out = subprocess.run([sys.executable, "-S", "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr


def test_six_dof_parameter_file_validates_and_check_reproduces_the_verdict(ctrl6, tmp_path):
    import json

    import jsonschema

    from lyapforce.export.parameters import SCHEMA_PATH, json_text

    doc = json.loads(json_text(ctrl6))
    jsonschema.validate(doc, json.loads(SCHEMA_PATH.read_text()))
    assert doc["m"] == 6 and doc["coordinates"]["length_scale"] == ctrl6.coordinates["length_scale"]
    assert "L phi_d" in doc["parameters"]["x_target"]["description"]
    path = tmp_path / "p6.json"
    path.write_text(json.dumps(doc))
    r = CliRunner().invoke(app, ["check", str(path)])
    assert r.exit_code == 0 and "CERTIFIED" in r.output and "6-DOF" in r.output


@needs_cc
def test_the_exported_controller_closes_the_loop_of_the_six_joint_arm(lib, run6, arm):
    """The header drives the 6-joint arm (Pinocchio's ABA, RK4, the torque held over T): the run is
    the digital run of simulate_arm6 (the trajectories agree to 1e-9) and reaches the 6-D
    equilibrium (12)-(13)."""
    from lyapforce.simulation.arm6 import Arm6RunOptions, _task6, equilibrium6, simulate_arm6

    problem = run6.problem
    T, duration = problem.simulation.sample_period, 6.0
    ref = simulate_arm6(problem, run6.gains, arm=arm, engine="python", duration=duration, sample_period=T,
                        record_every=1)
    task = _task6(problem, arm, ref.summary.branch, Arm6RunOptions())
    contact, accel = _plant6(arm, task)

    state = ctypes.create_string_buffer(lib.w_size())
    lib.w_reset(state)
    q, qd = task.q0.copy(), np.zeros(6)
    qs = [q.copy()]
    for _ in range(int(round(duration / T))):
        p, R = arm.pose(q)
        x, xdot = _c_coords(lib, R, p, arm.jacobian(q) @ qd)
        u = (ctypes.c_double * 6)()
        lib.w_step(state, _arr(x), _arr(xdot), _arr(contact(x)), _arr(np.zeros(6)), u)
        tau = arm.jacobian_x(q).T @ np.array(u) + arm.gravity(q)
        q, qd = _rk4(accel, q, qd, tau, T)
        qs.append(q.copy())
    qs = np.array(qs)
    assert qs.shape == ref.q.shape
    assert float(np.max(np.abs(qs - ref.q))) <= 1e-9 * float(np.max(np.abs(ref.q)))
    x_inf, _ = equilibrium6(problem, task.k)
    assert np.linalg.norm(arm.coords(q) - x_inf) < 1e-6


@needs_cc
def test_the_six_dof_header_compiles_as_cpp17(ctrl6, tmp_path):
    cxx = shutil.which("c++") or shutil.which("g++")
    if cxx is None and not REQUIRE_CC:
        pytest.skip("no C++ compiler (c++): CI installs g++")
    assert cxx is not None, "no C++ compiler (c++) although LYAPFORCE_REQUIRE_CC=1"
    (tmp_path / "lyapforce_controller.h").write_text(c_header(ctrl6))
    (tmp_path / "use.cpp").write_text('#include "lyapforce_controller.h"\n'
                                      "int main() { double R[9] = {1, 0, 0, 0, -1, 0, 0, 0, -1}, p[3] = {0.4, 0, 0.15};\n"
                                      "  double tw[6] = {0}, x[6], xd[6]; lf_coordinates(R, p, tw, x, xd); return 0; }\n")
    r = subprocess.run([cxx, "-std=c++17", "-Wall", "-Wextra", "-Werror", str(tmp_path / "use.cpp"), "-o",
                        str(tmp_path / "use")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


@pytest.mark.slow  # a design at the example's bounds (no new bounds) and 1.5 s of the 6-joint arm, twice
@pytest.mark.parametrize("late", [0, 1], ids=["no-computation-delay", "computation-delay"])
def test_the_exported_python_controller_replays_the_six_joint_digital_loop(run6, arm, tmp_path, late):
    """The exported Python module with a filtered, delayed sensor, the in_contact integral and a
    set-point ramp drives the 6-joint arm (Pinocchio's ABA, RK4, the torque held over T) through
    the unplanned contact: the run is simulate_arm6's digital loop (the joint trajectories agree
    to 1e-9 relative, as the C replay above), and the exported state's measured force, set point
    and integral are the simulation's at every sample (1e-9 N, 1e-12 m, 1e-9 N·s).

    With a one-sample computation delay the simulation holds the joint torque computed at the
    previous sample, ``τ_{j-1} = J_x(q_{j-1})ᵀ u_{j-1} + g_Q(q_{j-1})`` (the digital loop's step 6
    delays the command as computed); the export returns ``u_{j-1}``, so the replay maps it through
    the previous sample's ``J_x`` and ``g_Q`` to drive the same loop (mapping it through the
    current sample's differs by O(q̇ T): about 4e-5 rad in this run)."""
    import dataclasses

    from lyapforce.simulation.arm6 import Arm6RunOptions, _task6, simulate_arm6
    from lyapforce.spec import SensorSpec

    base = run6.problem
    problem = dataclasses.replace(
        base, sensor=SensorSpec(cutoff_hz=40.0, delay_samples=2),
        controller=dataclasses.replace(base.controller, integral="in_contact", approach_speed_limit=0.1,
                                       computation_delay=late))
    gains = Gains(5000.0, 500.0, 0.0, 20.0)
    ctrl = controller_export(design(problem, gains, bounds=run6.bounds, show_progress=False), forced=True)
    assert ctrl.sensor.states > 0 and ctrl.computation_delay == late and ctrl.approach_speed == 0.1
    path = tmp_path / f"lyapforce_controller6_chain{late}.py"
    path.write_text(python_module(ctrl))
    spec = importlib.util.spec_from_file_location(f"lyapforce_controller6_chain{late}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)

    T, duration = problem.simulation.sample_period, 1.5
    ref = simulate_arm6(problem, gains, arm=arm, engine="python", duration=duration, sample_period=T,
                        record_every=1, scenario="unplanned")
    task = _task6(problem, arm, ref.summary.branch, Arm6RunOptions(scenario="unplanned"), problem.controller)
    contact, accel = _plant6(arm, task)

    params, state = mod.certified_params(), mod.State()
    q, qd = task.q0.copy(), np.zeros(6)
    qs, fms, xds, ws = [q.copy()], [], [], []
    q_map = q  # the sample whose J_x and g_Q map the returned u (the previous one under the delay)
    for j in range(int(round(duration / T))):
        p, R = arm.pose(q)
        x, xdot = mod.coordinates(R.ravel().tolist(), p.tolist(), (arm.jacobian(q) @ qd).tolist())
        ws.append(list(state.w))
        u = mod.step(params, state, x, xdot, contact(np.array(x)).tolist(), [0.0] * 6)
        fms.append(state.fm)
        xds.append(state.xd)
        q_at = q_map if late and j > 0 else q
        tau = arm.jacobian_x(q_at).T @ np.array(u) + arm.gravity(q_at)
        q_map = q
        q, qd = _rk4(accel, q, qd, tau, T)
        qs.append(q.copy())
    qs = np.array(qs)
    assert qs.shape == ref.q.shape
    assert float(np.max(np.abs(qs - ref.q))) <= 1e-9 * float(np.max(np.abs(ref.q)))
    np.testing.assert_allclose(np.array(fms), ref.f_measured, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.array(xds), ref.x_d, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.array(ws), ref.force_integral, rtol=0, atol=1e-9)
    # the run touched the plane after free space, so the gate and the ramp were both exercised
    fn = ref.f_measured @ np.concatenate([task.n_p, np.zeros(3)])
    assert fn[0] == 0.0 and fn.max() > 1.0
    assert float(np.linalg.norm(ref.x_d[0] - ref.x_d[-1])) > 0.01


CXX = shutil.which("c++") or shutil.which("g++")


@pytest.mark.skipif(CXX is None and not REQUIRE_CC, reason="no C++ compiler (c++): CI installs g++")
def test_the_3_coordinate_deploy_example_refuses_a_6_dof_header(ctrl6, tmp_path):
    """New-user trial: examples/deploy/control_callback.cpp compiled cleanly against a 6-DOF header
    and read past its 3-element arrays (AddressSanitizer); it now stops at compile time, naming why."""
    assert CXX is not None, "no C++ compiler (c++) although LYAPFORCE_REQUIRE_CC=1"
    (tmp_path / "lyapforce_controller.h").write_text(c_header(ctrl6))
    src = ROOT / "examples" / "deploy" / "control_callback.cpp"
    r = subprocess.run([CXX, "-std=c++17", "-fsyntax-only", "-I", str(tmp_path), str(src)],
                       capture_output=True, text=True)
    assert r.returncode != 0
    assert "3-coordinate example (LF_M = 3)" in r.stderr
