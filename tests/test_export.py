"""lyapforce export: the C header, the Python module and the simulator's digital loop agree.

Tolerances: the exported controllers and the simulator's own law (16) give the same u to 1e-12
relative per step (‖Δu‖∞ <= 1e-12 ‖u‖∞), on random inputs and on every sample of whole
digital contact runs replayed step by step (every integral variant, the filter and the delay on
and off, the set-point ramp). The C and Python exports run the same operations in the same
order; the simulator's law is the derivation's generated function, evaluated on the
simulator's own recorded set point, filtered force and integral.
"""

from __future__ import annotations

import ctypes
import json
import os
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from lyapforce.cli import app
from lyapforce.derivation.results import control_laws
from lyapforce.export import registry
from lyapforce.export.c_header import c_header
from lyapforce.export.controller import controller_export, problem_document, problem_hash
from lyapforce.export.parameters import (
    SCHEMA_PATH,
    load_parameter_file,
    parameter_document,
    parameter_schema,
    parse_parameter_document,
)
from lyapforce.export.python_module import python_module
from lyapforce.gains.workflow import design
from lyapforce.spec import ControllerSpec, SensorSpec, load_problem, problem_from_dict

ROOT = Path(__file__).resolve().parents[1]
UR5_SENSOR = ROOT / "examples" / "ur5_sensor.toml"
CC, CXX = shutil.which("cc"), shutil.which("c++")
#: CI installs the compilers and sets this: there a missing compiler fails instead of skipping.
REQUIRE_CC = os.environ.get("LYAPFORCE_REQUIRE_CC") == "1"
needs_cc = pytest.mark.skipif(CC is None and not REQUIRE_CC,
                              reason="no C compiler (cc) on this machine: CI installs gcc")
needs_cxx = pytest.mark.skipif(CXX is None and not REQUIRE_CC,
                               reason="no C++ compiler (c++) on this machine: CI installs g++")
RTOL = 1e-12
runner = CliRunner()


# --------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def base():
    """The tuned design of examples/ur5_sensor.toml (as `tune` gives it)."""
    return design(load_problem(UR5_SENSOR), show_progress=False)


#: Digital-loop variants: (name, [sensor] changes, [controller] changes).
VARIANTS = [
    ("always-ideal", dict(cutoff_hz=None, delay_samples=0), dict(integral="always")),
    ("in_contact-filter2-delay2", {}, dict(integral="in_contact")),
    ("clamped-filter1", dict(cutoff_hz=50.0, filter_order=1, delay_samples=0),
     dict(integral="clamped", integral_limit=0.004)),
    ("always-delay1", dict(cutoff_hz=None, delay_samples=1), dict(integral="always")),
    ("in_contact-ramp-filter1-delay1", dict(cutoff_hz=80.0, filter_order=1, delay_samples=1),
     dict(integral="in_contact", approach_speed_limit=0.02)),
    # [digital-loop] the command computed at sample j applied at j + 1
    ("always-computation-delay1", dict(cutoff_hz=None, delay_samples=0),
     dict(integral="always", computation_delay=1)),
    ("in_contact-filter2-delay2-computation-delay1", {},
     dict(integral="in_contact", computation_delay=1)),
]


def _variant_design(base, sensor: dict, controller: dict):
    p = base.problem
    pv = replace(p, sensor=replace(p.sensor, noise_std=0.0, **sensor),
                 controller=ControllerSpec(**controller))
    return replace(base, problem=pv)


def _build_so(tmp: Path, header: str, name: str) -> ctypes.CDLL:
    (tmp / "lyapforce_controller.h").write_text(header)
    src = tmp / f"{name}.c"
    src.write_text(
        '#include <stddef.h>\n#include "lyapforce_controller.h"\n'
        "size_t w_size(void) { return sizeof(lf_state); }\n"
        "void w_reset(void *s) { lf_reset((lf_state *)s); }\n"
        "void w_step(void *s, const double *x, const double *v, const double *f, const double *g, double *u)\n"
        "{ lf_step(lf_certified_params(), (lf_state *)s, x, v, f, g, u); }\n"
        "double w_w(void *s, int i) { return ((lf_state *)s)->w[i]; }\n"
    )
    so = tmp / f"{name}.so"
    subprocess.run([CC, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-shared", "-fPIC",
                    str(src), "-o", str(so), "-lm"], check=True, capture_output=True, text=True)
    lib = ctypes.CDLL(str(so))
    lib.w_size.restype = ctypes.c_size_t
    lib.w_w.restype = ctypes.c_double
    return lib


class _CController:
    def __init__(self, lib: ctypes.CDLL) -> None:
        self.lib = lib
        self.state = ctypes.create_string_buffer(lib.w_size())
        lib.w_reset(self.state)

    def step(self, x, xdot, f, g) -> np.ndarray:
        arr = ctypes.c_double * 3
        u = arr()
        self.lib.w_step(self.state, arr(*x), arr(*xdot), arr(*f), arr(*g), u)
        return np.array(list(u))


def _py_module(text: str, name: str):
    ns: dict = {"__name__": name}
    exec(compile(text, name, "exec"), ns)  # noqa: S102 - the module under test, generated here
    return ns


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


# --------------------------------------------------------------------------- the law text
def test_shipped_law_is_regenerated_from_the_derivation():
    from lyapforce.export import _law, lawgen

    assert (Path(_law.__file__).read_text()) == lawgen.module_source()


def test_law_component_rejects_a_coupled_law():
    import sympy as sp

    from lyapforce.derivation.symbolic import _make_symbols
    from lyapforce.export.lawgen import law_component

    S = _make_symbols()
    good = sp.Matrix([S.kp * (S.x_d[i] - S.x[i]) for i in range(3)])
    assert law_component(good, S) == S.kp * (S.x_d[0] - S.x[0])
    coupled = sp.Matrix([S.kp * S.x[0], S.kp * S.x[0], S.kp * S.x[2]])
    with pytest.raises(ValueError, match="row 1"):
        law_component(coupled, S)


# --------------------------------------------------------------------------- compile
@needs_cc
def test_header_compiles_c99_pedantic(base, tmp_path):
    (tmp_path / "lyapforce_controller.h").write_text(c_header(controller_export(base)))
    # uses only lf_step and lf_certified_params (no lf_reset): static inline keeps -Werror quiet
    src = tmp_path / "only_step.c"
    src.write_text('#include "lyapforce_controller.h"\nint main(void) {\n  lf_state s = {0};\n'
                   "  double x[LF_M] = {0.0}, u[LF_M];\n  lf_step(lf_certified_params(), &s, x, x, x, x, u);\n"
                   "  return u[0] == u[0] ? 0 : 1;\n}\n")
    r = subprocess.run([CC, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", str(src), "-o",
                        str(tmp_path / "a.out"), "-lm"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert subprocess.run([str(tmp_path / "a.out")]).returncode == 0
    header = (tmp_path / "lyapforce_controller.h").read_text()
    assert "M_PI" not in header and ".kp =" not in header
    assert header.startswith("/*") and "force the manipulator exerts on the environment" in header[:600]


@needs_cxx
def test_header_compiles_cpp17(base, tmp_path):
    (tmp_path / "lyapforce_controller.h").write_text(c_header(controller_export(base)))
    src = tmp_path / "use.cpp"
    src.write_text('#include "lyapforce_controller.h"\nint main() {\n  lf_state s;\n  lf_reset(&s);\n'
                   "  double x[LF_M] = {0.0}, u[LF_M];\n  lf_step(lf_certified_params(), &s, x, x, x, x, u);\n"
                   "  return 0;\n}\n")
    r = subprocess.run([CXX, "-std=c++17", "-Wall", "-Wextra", "-Werror", "-pedantic", "-c", str(src), "-o",
                        str(tmp_path / "use.o")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


@needs_cc
def test_generator_takes_m_and_the_computation_delay(base, tmp_path):
    ctrl = controller_export(base)
    six = replace(ctrl, m=6, f_d=ctrl.f_d * 2, normal=ctrl.normal * 2, x_target=ctrl.x_target * 2,
                  computation_delay=1, coordinates={"length_scale": 0.1, "reference_orientation": [0.0, 0.0, 0.0],
                                                    "R0": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]})
    (tmp_path / "lyapforce_controller.h").write_text(c_header(six))
    src = tmp_path / "six.c"
    src.write_text('#include "lyapforce_controller.h"\n#if LF_M != 6\n#error LF_M\n#endif\n'
                   "int main(void) { lf_state s; double x[LF_M] = {0.0}, u1[LF_M], u2[LF_M]; int i;\n"
                   "  lf_reset(&s); lf_step(lf_certified_params(), &s, x, x, x, x, u1);\n"
                   "  x[0] = 0.1; lf_step(lf_certified_params(), &s, x, x, x, x, u2);\n"
                   "  for (i = 0; i < LF_M; ++i) if (u2[i] != u1[i]) return 1;\n"
                   "  return u1[0] == 0.0 ? 2 : 0; }\n")
    r = subprocess.run([CC, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", str(src), "-o",
                        str(tmp_path / "six"), "-lm"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    # with the computation delay the second sample returns the first's command (the first its own)
    assert subprocess.run([str(tmp_path / "six")]).returncode == 0
    with pytest.raises(ValueError, match="LF_M"):
        c_header(ctrl, m=6)


# --------------------------------------------------------------------------- same u
@needs_cc
def test_random_inputs_same_u(base, tmp_path, rng):
    """C, Python export and the simulator's law on random inputs (the law on the export's own state)."""
    law = control_laws().paper
    eye = np.eye(3).tolist()
    for name, sensor, controller in VARIANTS:
        ctrl = controller_export(_variant_design(base, sensor, controller))
        lib = _build_so(tmp_path, c_header(ctrl), name)
        c = _CController(lib)
        mod = _py_module(python_module(ctrl), name)
        p, s = mod["certified_params"](), mod["State"]()
        prev = None
        for _ in range(300):
            x = rng.normal([0.4, 0.0, 0.15], 0.05)
            xdot, f, g = rng.normal(0, 0.3, 3), rng.normal([0, 0, -10], 5.0, 3), rng.normal(0, 20, 3)
            w_before = list(s.w)
            u_py = np.array(mod["step"](p, s, x.tolist(), xdot.tolist(), f.tolist(), g.tolist()))
            u_c = c.step(x, xdot, f, g)
            u_sim = np.array(law(ctrl.kp, ctrl.kd, ctrl.kf, ctrl.ki, x.tolist(), xdot.tolist(), s.xd,
                                 list(ctrl.f_d), s.fm, w_before, eye, g.tolist()))
            # with a computation delay the command returned is the previous sample's (the first
            # sample's own on the first)
            expected = u_sim if not ctrl.computation_delay or prev is None else prev
            prev = u_sim
            assert _rel(u_c, expected) <= RTOL, name
            assert _rel(u_py, expected) <= RTOL, name
            assert np.allclose([lib.w_w(c.state, i) for i in range(3)], s.w, rtol=RTOL, atol=1e-300)


def _replay(ctrl, rec, robot, lib, mod):
    law = control_laws().paper
    eye = np.eye(3).tolist()
    c = _CController(lib)
    p, s = mod["certified_params"](), mod["State"]()
    worst, prev = 0.0, None
    for i in range(len(rec.t)):
        x, xdot, f = rec.x[i], rec.xdot[i], rec.f[i]
        g = np.linalg.solve(rec.J[i].T, robot.gravity(rec.q[i]))  # g(x) = J^-T g_Q (3c)
        u_c = c.step(x, xdot, f, g)
        u_py = np.array(mod["step"](p, s, x.tolist(), xdot.tolist(), f.tolist(), g.tolist()))
        # the simulator's own law on the simulator's recorded set point, filtered force, integral
        u_sim = np.array(law(ctrl.kp, ctrl.kd, ctrl.kf, ctrl.ki, x.tolist(), xdot.tolist(), rec.xd[i].tolist(),
                             list(ctrl.f_d), rec.fm[i].tolist(), rec.integral[i].tolist(), eye, g.tolist()))
        # with a computation delay the command returned is the previous sample's
        expected = u_sim if not ctrl.computation_delay or i == 0 else prev
        prev = u_sim
        worst = max(worst, _rel(u_c, expected), _rel(u_py, expected))
        assert np.allclose(s.fm, rec.fm[i], rtol=RTOL, atol=1e-12), i
        assert np.allclose(s.xd, rec.xd[i], rtol=RTOL, atol=0.0), i
    return worst


@needs_cc
@pytest.mark.parametrize("name,sensor,controller", VARIANTS, ids=[v[0] for v in VARIANTS])
def test_replay_of_a_digital_contact_run(base, tmp_path, name, sensor, controller):
    """A whole digital contact run of the simulator, replayed step by step through both exports."""
    from lyapforce.simulation import simulate as sim

    dv = _variant_design(base, sensor, controller)
    ctrl = controller_export(dv)
    robot = sim._robot_for(dv.problem)
    res = sim.simulate(dv.problem, dv.gains, scenario="contact", duration=0.6, engine="python", robot=robot,
                       compute_lyapunov=False)
    rec = _record_of(res, robot)
    assert len(rec.t) == 601  # the whole run: no divergence
    if controller["integral"] == "in_contact":  # the gate opens during the run: both branches run
        nm = rec.fm @ np.array(ctrl.normal)
        assert (nm > ctrl.contact_threshold).any() and (nm <= ctrl.contact_threshold).any()
    if controller["integral"] == "clamped":  # the clamp is active in the run
        assert np.isclose(np.linalg.norm(rec.integral, axis=1).max(), ctrl.integral_limit, rtol=1e-12)
    lib = _build_so(tmp_path, c_header(ctrl), name)
    worst = _replay(ctrl, rec, robot, lib, _py_module(python_module(ctrl), name))
    assert worst <= RTOL


class _Rec:
    """The samples of a run: what the law acted on (J from the robot's kinematics, as the loop has it)."""

    def __init__(self, res, robot) -> None:
        self.t = np.asarray(res.t)
        self.q, self.x, self.xdot = np.asarray(res.q), np.asarray(res.x), np.asarray(res.xdot)
        self.J = np.array([robot.kinematics(q)[1] for q in self.q])
        self.f, self.fm = np.asarray(res.f), np.asarray(res.f_measured)
        self.integral, self.xd = np.asarray(res.force_integral), np.asarray(res.x_d)


def _record_of(res, robot) -> _Rec:
    return _Rec(res, robot)


# --------------------------------------------------------------------------- closed loop
def _closed_loop(problem, robot, step, q0, duration: float):
    """The arm under an exported controller: ZOH at T, RK4 of the plant, the contact force (6)-(8)."""
    T = problem.simulation.sample_period
    env = problem.environment
    n, k = np.asarray(env.n), float(env.stiffness)
    c0 = float(n @ np.asarray(env.x0))
    q, qd = q0.copy(), np.zeros(3)

    def force(q):
        x, J = robot.kinematics(q)
        d = float(n @ x) - c0
        return x, J, (k * d) * n if d > 0 else np.zeros(3)

    def acc(q, qd, tau):
        _, J, f = force(q)
        return robot.forward_dynamics(q, qd, tau - J.T @ f)

    for _ in range(int(round(duration / T))):
        x, J, f = force(q)
        gq = robot.gravity(q)
        u = np.asarray(step(x, J @ qd, f, np.linalg.solve(J.T, gq)))
        tau = J.T @ u  # tau = J^T u (3d)
        a1 = acc(q, qd, tau)
        v2 = qd + 0.5 * T * a1
        a2 = acc(q + 0.5 * T * qd, v2, tau)
        v3 = qd + 0.5 * T * a2
        a3 = acc(q + 0.5 * T * v2, v3, tau)
        v4 = qd + T * a3
        a4 = acc(q + T * v3, v4, tau)
        q, qd = q + T / 6 * (qd + 2 * (v2 + v3) + v4), qd + T / 6 * (a1 + 2 * (a2 + a3) + a4)
    x, J, f = force(q)
    return x, f


def test_closed_loop_with_the_export_reaches_the_equilibrium(base):
    from lyapforce.analysis.closedloop import equilibrium
    from lyapforce.simulation import simulate as sim

    dv = _variant_design(base, {}, dict(integral="in_contact"))
    ctrl = controller_export(dv)
    mod = _py_module(python_module(ctrl), "closed")
    p, s = mod["certified_params"](), mod["State"]()
    problem = dv.problem
    robot = sim._robot_for(problem)
    res = sim.simulate(problem, dv.gains, scenario="contact", duration=4.0, engine="python", robot=robot,
                       compute_lyapunov=False)
    rec = _record_of(res, robot)
    x, f = _closed_loop(problem, robot, lambda x, v, f, g: mod["step"](p, s, x.tolist(), v.tolist(), f.tolist(),
                                                                       g.tolist()), rec.q[0], 4.0)
    env = problem.environment
    x_inf, f_inf = equilibrium(env.n, env.x0, float(env.stiffness), np.asarray(problem.task.position),
                               float(problem.task.force))
    # (12)-(13): within 0.1 mm and 0.05 N after 4 s (force-loop rate k_I/(1+k_F) ~ 4.8 1/s)
    assert np.linalg.norm(x - x_inf) < 1e-4
    assert np.linalg.norm(f - np.asarray(f_inf)) < 5e-2
    # the simulator's closed loop ends at the same state (the same loop: to rounding)
    assert np.linalg.norm(x - rec.x[-1]) < 1e-9


# --------------------------------------------------------------------------- JSON / YAML / check
def test_problem_document_round_trip(base):
    p = base.problem
    assert problem_from_dict(problem_document(p)) == p
    assert problem_hash(problem_from_dict(problem_document(p))) == problem_hash(p)


def test_parameter_files_round_trip_and_schema(base, tmp_path):
    import jsonschema
    import yaml

    ctrl = controller_export(base)
    doc = parameter_document(ctrl)
    assert json.loads(SCHEMA_PATH.read_text()) == parameter_schema()  # shipped schema is current
    jsonschema.validate(doc, parameter_schema())
    for name in ("json", "yaml"):
        files = registry.export_files(name, ctrl)
        (fname, text), = files.items()
        path = tmp_path / fname
        path.write_text(text)
        back = json.loads(text) if name == "json" else yaml.safe_load(text)
        assert back == json.loads(json.dumps(doc))
        got = load_parameter_file(path)
        assert got.problem == base.problem and got.gains == base.gains
        assert got.document["parameters"]["kp"] == {"value": ctrl.kp, "unit": "N/m",
                                                    "description": "position gain k_P of (16)"}
    # an edited problem is refused (its hash no longer matches); a bad value names its field
    edited = json.loads(json.dumps(doc))
    edited["problem"]["task"]["force"] = 20.0
    with pytest.raises(Exception, match="problem_sha256"):
        parse_parameter_document(edited)
    bad = json.loads(json.dumps(doc))
    bad["parameters"]["kd"]["value"] = "500"
    with pytest.raises(Exception, match="parameters.kd.value"):
        parse_parameter_document(bad)


def test_yaml_is_read_safely(tmp_path):
    path = tmp_path / "evil.yaml"
    path.write_text("!!python/object/apply:os.system ['echo hacked']\n")
    r = runner.invoke(app, ["check", str(path)])
    assert r.exit_code == 2 and "not valid YAML" in r.output


# --------------------------------------------------------------------------- the command
@needs_cc
def test_cli_export_c_done_when(base, tmp_path):
    """`lyapforce export examples/ur5_sensor.toml --format c --out DIR`: compiles, reproduces the loop."""
    from lyapforce.simulation import simulate as sim

    out = tmp_path / "out"
    r = runner.invoke(app, ["export", str(UR5_SENSOR), "--format", "c", "--out", str(out), "-q"])
    assert r.exit_code == 0, r.output
    header = (out / "lyapforce_controller.h").read_text()
    assert header == c_header(controller_export(base))
    dv = replace(base, problem=replace(base.problem, sensor=replace(base.problem.sensor, noise_std=0.0)))
    robot = sim._robot_for(dv.problem)
    res = sim.simulate(dv.problem, dv.gains, scenario="contact", duration=0.5, engine="python", robot=robot,
                       compute_lyapunov=False)
    lib = _build_so(tmp_path, header, "cli")
    ctrl = controller_export(base)
    assert _replay(ctrl, _record_of(res, robot), robot, lib, _py_module(python_module(ctrl), "cli")) <= RTOL


def test_cli_export_check_round_trip_and_errors(tmp_path):
    out = tmp_path / "j"
    r = runner.invoke(app, ["export", str(UR5_SENSOR), "--format", "json", "--out", str(out), "-q"])
    assert r.exit_code == 0, r.output
    doc = json.loads((out / "lyapforce_parameters.json").read_text())
    chk = runner.invoke(app, ["check", str(out / "lyapforce_parameters.json"), "--json"])
    assert chk.exit_code == 0 and json.loads(chk.stdout)["certified"] is doc["theorem_certified"] is True
    # the same verdict as check on the problem file with the same gains
    g = doc["parameters"]
    direct = runner.invoke(app, ["check", str(UR5_SENSOR), "--json", *(a for k in ("kp", "kd", "kf", "ki")
                                 for a in (f"--{k}", repr(g[k]["value"])))])
    assert json.loads(direct.stdout)["certified"] == json.loads(chk.stdout)["certified"]
    # existing non-empty folder without --overwrite: exit 2; with it: written
    again = runner.invoke(app, ["export", str(UR5_SENSOR), "--format", "json", "--out", str(out), "-q"])
    assert again.exit_code == 2 and "--overwrite" in again.output
    assert runner.invoke(app, ["export", str(UR5_SENSOR), "--format", "yaml", "--out", str(out), "-q",
                               "--overwrite"]).exit_code == 0
    # unknown format, refused target: exit 2 with the reason
    r = runner.invoke(app, ["export", str(UR5_SENSOR), "--format", "matlab", "--out", str(tmp_path / "m")])
    assert r.exit_code == 2 and "unknown format 'matlab'" in r.output
    r = runner.invoke(app, ["export", str(UR5_SENSOR), "--format", "ur-force-mode", "--out", str(tmp_path / "u")])
    assert r.exit_code == 2 and "not exposed" in r.output
    # uncertified gains: exit 1 with the verdict; with --force every file says so, check says 1
    r = runner.invoke(app, ["export", str(UR5_SENSOR), "--format", "yaml", "--out", str(tmp_path / "k"), "--kd", "10"])
    assert r.exit_code == 1 and "not certified" in r.output and not (tmp_path / "k").exists()
    r = runner.invoke(app, ["export", str(UR5_SENSOR), "--format", "yaml", "--out", str(tmp_path / "k"), "--kd", "10",
                            "--force", "-q"])
    assert r.exit_code == 0
    text = (tmp_path / "k" / "lyapforce_parameters.yaml").read_text()
    assert text.startswith("# f is the paper's f") and "NOT CERTIFIED: exported with --force" in text
    assert runner.invoke(app, ["check", str(tmp_path / "k" / "lyapforce_parameters.yaml")]).exit_code == 1


def test_cli_export_needs_a_sample_period(tmp_path):
    src = UR5_SENSOR.read_text().replace("sample_period = 0.001", "sample_period = 0.0")
    src = src.split("[sensor]")[0]  # a continuous problem has no digital sensor
    prob = tmp_path / "cont.toml"
    prob.write_text(src)
    r = runner.invoke(app, ["export", str(prob), "--format", "c", "--out", str(tmp_path / "c")])
    assert r.exit_code == 2 and "sample period" in r.output and "simulation.sample_period" in r.output


def test_vendor_files_state_their_scope(base):
    ctrl = controller_export(base)
    franka = registry.export_files("franka", ctrl)["franka_cartesian_impedance.yaml"]
    assert franka.startswith("#") and "What the certificate covers for this controller" in franka
    assert f"translational_stiffness: {ctrl.kp!r}" in franka
    assert repr(2.0 * ctrl.kp ** 0.5) in franka  # the k_D the example's 2 sqrt(K) implies
    adm = registry.export_files("ros2-admittance", ctrl)["ros2_admittance_controller.yaml"]
    import yaml

    a = yaml.safe_load(adm)["admittance_controller"]["ros__parameters"]["admittance"]
    M, S, z = a["mass"][0], a["stiffness"][0], a["damping_ratio"][0]
    assert S == ctrl.kp and np.isclose(z * 2 * np.sqrt(M * S), ctrl.kd, rtol=1e-14)  # ζ = D / (2 sqrt(M S))
    fzi = registry.export_files("fzi-compliance", ctrl)["fzi_cartesian_compliance.yaml"]
    assert yaml.safe_load(fzi)["my_cartesian_compliance_controller"]["stiffness"]["trans_z"] == ctrl.kp
    with pytest.raises(Exception, match="refused"):
        registry.export_files("ur-force-mode", ctrl)


@pytest.mark.parametrize(("sensor", "expected"), [
    (dict(cutoff_hz=None, delay_samples=0), "none"),
    (dict(cutoff_hz=50.0, filter_order=1, delay_samples=0), "first-order"),
    (dict(cutoff_hz=50.0, filter_order=1, delay_samples=1), None),
    ({}, None),  # the example's second-order filter and 2-sample delay
    (dict(cutoff_hz=50.0, filter_order=1, delay_samples=0, filter="analog"), None),
], ids=["ideal", "filter1", "filter1-delay1", "filter2-delay2", "analog1"])
def test_ros2_filter_coefficient_is_the_analysed_filter_or_left_out(base, sensor, expected):
    """ros2's exponential smoothing w_j = a r_j + (1 - a) w_(j-1) receives the first-order digital
    filter exactly: replayed on random samples it gives the analysis' own chain to 1e-14."""
    import yaml

    from lyapforce.analysis.sampled import sensor_chain
    from lyapforce.export.vendors import ros2_filter_coefficient

    variant = _variant_design(base, sensor, {"integral": "in_contact"})
    ctrl = controller_export(variant)
    alpha, sentence = ros2_filter_coefficient(ctrl)
    doc = yaml.safe_load(registry.export_files("ros2-admittance", ctrl)["ros2_admittance_controller.yaml"])
    params = doc["admittance_controller"]["ros__parameters"]
    if expected is None:
        assert alpha is None and "ft_sensor" not in params and "Not mappable" in sentence
        return
    assert params["ft_sensor"]["filter_coefficient"] == alpha
    T = ctrl.sample_period
    if expected == "none":
        assert alpha == 1.0
        return
    assert alpha == pytest.approx(1.0 - np.exp(-2.0 * np.pi * 50.0 * T), rel=1e-13)
    A, B, C, D = sensor_chain(variant.problem.sensor, T)
    r = np.random.default_rng(5).normal(size=200)
    s, w = np.zeros(A.shape[0]), 0.0
    for rj in r:
        m = float(np.ravel(C @ s)[0] + np.ravel(D)[0] * rj)
        s = A @ s + np.ravel(B) * rj
        w = alpha * rj + (1.0 - alpha) * w  # control_toolbox filters::exponentialSmoothing
        assert w == pytest.approx(m, rel=1e-12, abs=1e-14)


def test_python_export_is_dependency_free(base, tmp_path):
    path = tmp_path / "lyapforce_controller.py"
    path.write_text(python_module(controller_export(base)))
    code = ("import sys; sys.modules['numpy'] = None; import lyapforce_controller as m; "
            "p = m.certified_params(); s = m.State(); print(m.step(p, s, [0.4, 0, 0.15], [0, 0, 0], [0, 0, 0], [0, 0, 0]))")
    r = subprocess.run([sys.executable, "-S", "-c", code], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


# --------------------------------------------------------------------------- deployment example
@needs_cxx
def test_deploy_example_compiles_against_the_header_alone(base, tmp_path):
    (tmp_path / "lyapforce_controller.h").write_text(c_header(controller_export(base)))
    src = ROOT / "examples" / "deploy" / "control_callback.cpp"
    r = subprocess.run([CXX, "-std=c++17", "-Wall", "-Wextra", "-Werror", "-I", str(tmp_path), str(src), "-o",
                        str(tmp_path / "deploy")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    run = subprocess.run([str(tmp_path / "deploy")], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr


def test_sensor_spec_unchanged_fields():
    # the export reads these [sensor] and [controller] fields; a rename must fail here first
    assert {"cutoff_hz", "filter_order", "damping", "delay_samples"} <= set(SensorSpec.__dataclass_fields__)
    assert {"integral", "integral_limit", "approach_speed_limit"} <= set(ControllerSpec.__dataclass_fields__)


def test_cli_export_uses_the_tuned_design_not_a_gains_table(base, tmp_path):
    prob = tmp_path / "with_gains.toml"
    prob.write_text(UR5_SENSOR.read_text() + "\n[gains]\nkp = 1000.0\nkd = 100.0\nkf = 0.5\nki = 2.0\n")
    r = runner.invoke(app, ["export", str(prob), "--format", "json", "--out", str(tmp_path / "o")])
    assert r.exit_code == 0, r.output
    assert "[gains] are not used by export" in r.output
    doc = json.loads((tmp_path / "o" / "lyapforce_parameters.json").read_text())
    assert {k: doc["parameters"][k]["value"] for k in ("kp", "kd", "kf", "ki")} == {
        "kp": base.gains.kp, "kd": base.gains.kd, "kf": base.gains.kf, "ki": base.gains.ki}


def test_an_analog_filter_is_stated_not_implemented(base):
    """With the filter in the hardware the files say what it must be; the chain is the delay alone."""
    from lyapforce.export.controller import header_lines

    p = base.problem
    analog = controller_export(replace(base, problem=replace(p, sensor=replace(p.sensor, filter="analog"))))
    digital = controller_export(base)
    assert analog.sensor.states == p.sensor.delay_samples  # no filter states: the delay line only
    assert digital.sensor.states == p.sensor.delay_samples + p.sensor.filter_order
    text = " ".join(header_lines(analog))
    assert (f"NOT implemented here. The hardware must provide an analog second-order low-pass filter "
            f"with cut-off {p.sensor.cutoff_hz!r} Hz") in text
    assert "must provide" in c_header(analog) and "must provide" not in c_header(digital)


def test_cli_export_refuses_a_file_as_out_folder_before_any_work(tmp_path):
    target = tmp_path / "a_file"
    target.write_text("x")
    r = runner.invoke(app, ["export", str(UR5_SENSOR), "--format", "c", "--out", str(target)])
    assert r.exit_code == 2 and "is a file" in r.output
    r = runner.invoke(app, ["export", str(UR5_SENSOR), "--out", str(tmp_path / "o")])
    assert r.exit_code == 2 and "--format" in r.output and "ros2-admittance" in r.output
    assert target.read_text() == "x" and not (tmp_path / "o").exists()


def test_scope_names_the_digital_loop_and_its_scan(base):
    """The sample-period line of every file is the loop's one sentence and the scan tune ran
    (never "vertices"); a computation delay is said as the code runs it (the first sample after a
    reset applies its own u); a loop unstable at k_min says so, not "first lost at k = 0"."""
    from lyapforce.analysis.digital_loop import DigitalLoop
    from lyapforce.export.controller import header_lines

    text = " ".join(header_lines(controller_export(base)))
    assert DigitalLoop.from_problem(base.problem).describe() in text
    assert "stable on a scan of 275 (β, k) points" in text and "vertices" not in text
    assert "zeta 0.707" in c_header(controller_export(base))  # ASCII in the C header
    delayed = controller_export(_variant_design(base, {}, dict(integral="in_contact", computation_delay=1)))
    line, = (t for t in header_lines(delayed) if t.startswith("Computation delay"))
    assert "returns its own" in line and "u = 0" not in line and "within the same sample" in line
    bad = design(base.problem, {"kp": 400.0, "kd": 10.0, "kf": 1.0, "ki": 5.0}, bounds=base.bounds,
                 show_progress=False)
    text = " ".join(header_lines(controller_export(bad, forced=True)))
    assert "UNSTABLE: already unstable at the range's k_min = 5000 N/m" in text and "k = 0 N/m" not in text


def test_a_delay_in_the_interface_is_not_added_again(base, tmp_path):
    """``--delay-in-interface``: the loop analysed keeps its one-sample computation delay (the
    certificate's scan, the files' words), but the exported step returns each u at once, so that
    a robot interface that applies a returned u one cycle later closes the loop analysed.
    Replayed: the step with the flag, its u applied one sample later by the caller, gives the
    u sequence the simulator's delayed loop applies (1e-12 relative); without the flag the step
    is the delayed one itself. A problem without a delay refuses the flag, naming it."""
    from lyapforce.errors import SpecError
    from lyapforce.export.controller import header_lines
    from lyapforce.export.parameters import json_text, parse_parameter_document

    variant = _variant_design(base, {}, dict(integral="in_contact", computation_delay=1))
    own = controller_export(variant)
    hw = controller_export(variant, delay_in_interface=True)
    assert (own.software_delay, hw.software_delay, hw.computation_delay) == (1, 0, 1)
    assert hw.verdict == own.verdict and hw.scope == own.scope  # the same loop is analysed
    line, = (t for t in header_lines(hw) if t.startswith("Computation delay"))
    assert "by the robot's interface" in line and "do not delay it again" in line
    assert "#define LF_COMPUTATION_DELAY 0" in c_header(hw) and "#define LF_COMPUTATION_DELAY 1" in c_header(own)
    m_own, m_hw = _py_module(python_module(own), "own"), _py_module(python_module(hw), "hw")
    p_own, p_hw = m_own["certified_params"](), m_hw["certified_params"]()
    s_own, s_hw = m_own["State"](), m_hw["State"]()
    rng = np.random.default_rng(3)
    late = None
    for _ in range(40):
        x, xdot = rng.normal([0.4, 0.0, 0.15], 0.05).tolist(), rng.normal(0, 0.3, 3).tolist()
        f, g = rng.normal([0, 0, -10], 5.0, 3).tolist(), rng.normal(0, 20, 3).tolist()
        u_own = np.array(m_own["step"](p_own, s_own, x, xdot, f, g))
        u_now = np.array(m_hw["step"](p_hw, s_hw, x, xdot, f, g))
        applied = u_now if late is None else late  # the interface applies the previous u
        assert _rel(u_own, applied) <= RTOL
        late = u_now
    doc = parse_parameter_document(json.loads(json_text(hw))).document
    assert doc["parameters"]["delay_in_interface"]["value"] is True
    old = json.loads(json_text(own))
    del old["parameters"]["delay_in_interface"]  # a file exported before the key existed still loads
    assert parse_parameter_document(old).gains == own_gains(own)
    with pytest.raises(SpecError, match="--delay-in-interface"):
        controller_export(base, delay_in_interface=True)


def own_gains(ctrl):
    from lyapforce.spec import Gains

    return Gains(kp=ctrl.kp, kd=ctrl.kd, kf=ctrl.kf, ki=ctrl.ki)


def test_cli_delay_in_interface_on_a_loop_without_a_delay_is_refused(tmp_path):
    from typer.testing import CliRunner

    from lyapforce.cli import app

    sensor = Path(__file__).resolve().parents[1] / "examples" / "ur5_sensor.toml"
    r = CliRunner().invoke(app, ["export", str(sensor), "--format", "c", "--out", str(tmp_path / "o"),
                                 "--delay-in-interface", "-q"])
    assert r.exit_code == 2, r.output
    assert r.output.strip().splitlines()[-1].startswith("error: --delay-in-interface: the problem's loop has no "
                                                        "computation delay")


_T_VIOLATED = """
name = "t-violated"
[bounds]
lambda_min = 2.0
lambda_max = 6.0
phi = 4.0
[environment]
normal = [0.0, 0.0, -1.0]
point = [0.0, 0.0, 0.0]
stiffness = 2.0e5
stiffness_min = 1.0e5
stiffness_max = 3.0e5
[task]
position = [0.0, 0.0, -0.01]
force = 5.0
[simulation]
sample_period = 0.002
[sensor]
cutoff_hz = 50.0
filter_order = 2
delay_samples = 3
"""


def test_gains_whose_digital_loop_fails_are_refused_with_one_verdict_and_the_command_that_shows_why(tmp_path):
    """New-user trial: the refusal sent the user to `check`, which did not check the digital loop
    then (it does now, so the refusal points to it; a later trial found `envelope` does not give the
    largest stable T), and a forced export said NOT CERTIFIED two lines above 'Verdict: CERTIFIED …'."""
    prob = tmp_path / "p.toml"
    prob.write_text(_T_VIOLATED)
    gains = ["--kp", "4000", "--kd", "300", "--kf", "0.5", "--ki", "20"]
    r = runner.invoke(app, ["export", str(prob), *gains, "--format", "c", "--out", str(tmp_path / "a")])
    assert r.exit_code == 1, r.output
    assert "NOT certified for this digital loop" in r.output
    text = " ".join(r.output.split())
    assert "`lyapforce check` with the same gains shows the digital loop's scan at T" in text
    assert "`lyapforce tune` designs gains with T as a constraint" in text and "`lyapforce envelope`" not in text
    r = runner.invoke(app, ["export", str(prob), *gains, "--format", "c", "--out", str(tmp_path / "b"), "--force"])
    assert r.exit_code == 0, r.output
    header = (tmp_path / "b" / "lyapforce_controller.h").read_text()
    assert "#define LF_CERTIFIED 0" in header
    assert "Verdict: CERTIFIED" not in header and "Verdict: NOT certified for this digital loop" in header


def test_a_ramp_faster_than_the_gains_approach_is_not_promised_by_tune_nor_exported(tmp_path):
    """New-user trial: with controller.approach_speed_limit = 0.05 m/s, above the default design's
    bounce-free 0.0405 m/s, plain tune exited 0 and export shipped 0.05 m/s in a CERTIFIED header.
    Now tune says the requirement is not met (exit 1), export refuses it (exit 1) unless --force,
    and the default (0.02 m/s) exports as before."""
    text = (ROOT / "examples" / "default.toml").read_text()
    assert "approach_speed_limit = 0.02" in text
    fast = tmp_path / "fast.toml"
    fast.write_text(text.replace("approach_speed_limit = 0.02", "approach_speed_limit = 0.05", 1))
    r = runner.invoke(app, ["tune", str(fast)])
    assert r.exit_code == 1, r.output
    assert "design requirement NOT met: the set point's ramp at 0.05 m/s (controller.approach_speed_limit)" in r.stdout
    r = runner.invoke(app, ["export", str(fast), "--format", "c", "--out", str(tmp_path / "a")])
    assert r.exit_code == 1 and "not bounce-free" in r.output and not (tmp_path / "a").exists()
    r = runner.invoke(app, ["export", str(fast), "--format", "c", "--out", str(tmp_path / "b"), "--force"])
    assert r.exit_code == 0 and "exported with --force although" in r.output
    ok = runner.invoke(app, ["export", str(ROOT / "examples" / "default.toml"), "--format", "c",
                             "--out", str(tmp_path / "c")])
    assert ok.exit_code == 0, ok.output


def test_franka_parameters_from_another_arm_say_they_cover_no_panda(base):
    """New-user trial: `export --format franka` on the UR5 problem said nothing of the arm. A
    problem whose robot is not the Panda gets the line; one whose robot is the Panda does not."""
    from lyapforce.export.vendors import franka_impedance

    ctrl = controller_export(base)
    assert ctrl.problem["robot"]["name"] == "ur5"
    text = franka_impedance(ctrl)
    assert "those of the 'ur5' arm, not of a Franka Panda: on a Panda they cover nothing" in " ".join(
        ln.lstrip("# ") for ln in text.splitlines())
    panda = replace(ctrl, problem={**ctrl.problem, "robot": {**ctrl.problem["robot"], "name": "panda"}})
    assert "not of a Franka Panda" not in franka_impedance(panda).replace("\n# ", " ")


def test_the_exported_scope_states_the_guaranteed_region_or_that_it_is_empty(base):
    """New-user trial: the header said CERTIFIED and nothing of the starts, where tune says the
    6-DOF examples' region is empty. Both sides: the base design's region (its numbers, from
    gains.region independently of the export), and the same design with a 1 mm error ball,
    whose level set c* (∝ e_max²) falls below V of the integral's start: EMPTY."""
    from lyapforce.gains.region import guaranteed_region

    reg, e_max = guaranteed_region(base)
    assert not reg.empty
    (line,) = [ln for ln in controller_export(base).scope if ln.startswith("guaranteed region")]
    assert f"e_max = {e_max:.6g} m" in line and f"|e(0)| <= {reg.guaranteed_error:.6g} m at rest" in line
    assert f"|xdot(0)| <= {reg.guaranteed_speed:.6g} m/s" in line
    ws = base.problem.workspace
    small = replace(base, problem=replace(base.problem, workspace=replace(ws, e_max=0.001)))
    reg_s, _ = guaranteed_region(small)
    assert reg_s.empty and reg_s.rest_value >= reg_s.level
    (line,) = [ln for ln in controller_export(small).scope if ln.startswith("guaranteed region")]
    assert "EMPTY" in line and f"V = {reg_s.rest_value:.6g} J" in line and "no start is guaranteed" in line
    header = c_header(controller_export(small))
    assert "EMPTY: the integral state alone" in " ".join(ln.lstrip(" *") for ln in header.splitlines())
