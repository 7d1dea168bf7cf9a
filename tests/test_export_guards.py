"""The exported controllers' run-time checks: the non-finite-input guard, the output limit with
its anti-windup, the sample-period check and the start (the C header through ctypes and the
Python module, m = 3; tests/test_export6.py holds the same at m = 6).

Tolerances: C, Python and the reference (the derivation's law (16), ``control_laws().paper``,
evaluated on the export's own state before the step, then clipped to ``u_max``) agree to 1e-12
relative per step (‖Δu‖∞ <= 1e-12 ‖u‖∞), and so does the integral. A rejected sample leaves the
C state bit-identical (its bytes) and the Python state equal entry for entry (``float.hex``); the
run that goes on after it is then the run of a twin controller that never saw the sample, exactly.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from lyapforce.derivation.results import control_laws
from lyapforce.export.c_header import c_header
from lyapforce.export.controller import PERIOD_TOLERANCE, STATUS_CODES, controller_export
from lyapforce.export.python_module import python_module
from lyapforce.gains.workflow import design
from lyapforce.spec import ControllerSpec, load_problem

ROOT = Path(__file__).resolve().parents[1]
UR5_SENSOR = ROOT / "examples" / "ur5_sensor.toml"
CC = shutil.which("cc") or shutil.which("gcc")
CXX = shutil.which("c++") or shutil.which("g++")
#: As tests/test_export.py: CI installs the compilers and sets this, so that they never skip there.
REQUIRE_CC = os.environ.get("LYAPFORCE_REQUIRE_CC") == "1"
needs_cc = pytest.mark.skipif(CC is None and not REQUIRE_CC, reason="no C compiler (cc): CI installs gcc")
RTOL = 1e-12
OK, NONFINITE, SATURATED, BAD = (STATUS_CODES[k] for k in ("ok", "nonfinite_input", "saturated", "bad_params"))

#: Digital-loop variants: (name, [sensor] changes, [controller]).
VARIANTS = [
    ("always-ideal", dict(cutoff_hz=None, delay_samples=0), dict(integral="always")),
    ("in_contact-filter2-delay2", {}, dict(integral="in_contact")),
    ("clamped-filter1", dict(cutoff_hz=50.0, filter_order=1, delay_samples=0),
     dict(integral="clamped", integral_limit=0.004)),
    ("in_contact-ramp-filter1-delay1", dict(cutoff_hz=80.0, filter_order=1, delay_samples=1),
     dict(integral="in_contact", approach_speed_limit=0.02)),
    ("always-ramp-computation-delay1", dict(cutoff_hz=None, delay_samples=0),
     dict(integral="always", computation_delay=1, approach_speed_limit=0.02)),
]
IDS = [v[0] for v in VARIANTS]

_WRAPPER = """
#include <stddef.h>
#include "lyapforce_controller.h"
size_t w_size(void) { return sizeof(lf_state); }
size_t w_psize(void) { return sizeof(lf_params); }
void w_params(void *p, const double *u_max, double tol)
{
    int i;
    *(lf_params *)p = *lf_certified_params();
    for (i = 0; i < LF_M; ++i) ((lf_params *)p)->u_max[i] = u_max[i];
    ((lf_params *)p)->period_tolerance = tol;
}
void w_reset(void *s) { lf_reset((lf_state *)s); }
int w_step(const void *p, void *s, const double *x, const double *v, const double *f, const double *g, double *u)
{ return lf_step((const lf_params *)p, (lf_state *)s, x, v, f, g, u); }
int w_period_ok(const void *p, double dt) { return lf_period_ok((const lf_params *)p, dt); }
double w_w(const void *s, int i) { return ((const lf_state *)s)->w[i]; }
double w_certified_tolerance(void) { return lf_certified_params()->period_tolerance; }
double w_certified_limit(int i) { return lf_certified_params()->u_max[i]; }
"""


@pytest.fixture(scope="module")
def base():
    """The tuned design of examples/ur5_sensor.toml (as `tune` gives it)."""
    return design(load_problem(UR5_SENSOR), show_progress=False)


def _ctrl(base, sensor: dict, controller: dict):
    p = base.problem
    pv = replace(p, sensor=replace(p.sensor, noise_std=0.0, **sensor), controller=ControllerSpec(**controller))
    return controller_export(replace(base, problem=pv))


@pytest.fixture(scope="module")
def exports(base, tmp_path_factory):
    """Per variant: the controller, its compiled header (ctypes) and its Python module."""
    assert CC is not None or not REQUIRE_CC, "no C compiler (cc) although LYAPFORCE_REQUIRE_CC=1"
    out = {}
    for name, sensor, controller in VARIANTS:
        ctrl = _ctrl(base, sensor, controller)
        lib = None
        if CC is not None:
            tmp = tmp_path_factory.mktemp(name)
            (tmp / "lyapforce_controller.h").write_text(c_header(ctrl))
            (tmp / "w.c").write_text(_WRAPPER)
            so = tmp / "w.so"
            subprocess.run([CC, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-shared", "-fPIC",
                            str(tmp / "w.c"), "-o", str(so), "-lm"], check=True, capture_output=True, text=True)
            lib = ctypes.CDLL(str(so))
            lib.w_size.restype = lib.w_psize.restype = ctypes.c_size_t
            lib.w_w.restype = lib.w_certified_tolerance.restype = lib.w_certified_limit.restype = ctypes.c_double
            lib.w_params.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_double]
            lib.w_period_ok.argtypes = [ctypes.c_void_p, ctypes.c_double]
        ns: dict = {"__name__": name}
        exec(compile(python_module(ctrl), name, "exec"), ns)  # noqa: S102 - the module under test
        out[name] = (ctrl, lib, ns)
    return out


def _arr(values) -> ctypes.Array:
    return (ctypes.c_double * len(values))(*[float(v) for v in values])


class _C:
    """One C controller: its lf_params (certified, then u_max and the tolerance) and its state."""

    def __init__(self, lib, u_max=(0.0, 0.0, 0.0), tol: float = PERIOD_TOLERANCE) -> None:
        self.lib = lib
        self.p = ctypes.create_string_buffer(lib.w_psize())
        lib.w_params(self.p, _arr(u_max), tol)
        self.s = ctypes.create_string_buffer(lib.w_size())
        lib.w_reset(self.s)

    def step(self, x, xdot, f, g):
        u = (ctypes.c_double * 3)()
        status = self.lib.w_step(self.p, self.s, _arr(x), _arr(xdot), _arr(f), _arr(g), u)
        return status, np.array(list(u))

    def w(self) -> np.ndarray:
        return np.array([self.lib.w_w(self.s, i) for i in range(3)])


def _py_state(s) -> tuple:
    """The Python state, every float as its hex: equal means bit-identical."""
    def h(v):
        if isinstance(v, list):
            return tuple(h(e) for e in v)
        return float(v).hex() if isinstance(v, float) else v
    return tuple((k, h(getattr(s, k))) for k in type(s).__slots__)


def _inputs(rng):
    x = rng.normal([0.4, 0.0, 0.15], 0.05)
    return x, rng.normal(0, 0.3, 3), rng.normal([0, 0, -10], 5.0, 3), rng.normal(0, 20, 3)


def _rel(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def _reference_w(ctrl, w, fm, clipped):
    """The integral update (4) with the anti-windup: w_i holds where u_i was clipped."""
    w, fm, f_d, T = np.asarray(w), np.asarray(fm), np.asarray(ctrl.f_d), ctrl.sample_period
    new = np.where(clipped, w, w + T * (f_d - fm))
    if ctrl.integral == "in_contact":
        return new if float(np.asarray(ctrl.normal) @ fm) > ctrl.contact_threshold else w
    if ctrl.integral == "clamped" and np.linalg.norm(new) > ctrl.integral_limit:
        return new * (ctrl.integral_limit / np.linalg.norm(new))
    return new


# --------------------------------------------------------------------------- non-finite inputs
@needs_cc
@pytest.mark.parametrize("name", IDS)
def test_a_non_finite_input_leaves_the_state_bit_identical_and_holds_u(exports, name, rng):
    """NaN, +inf and -inf in each entry of each input: LF_NONFINITE_INPUT, the state's bytes (C)
    and entries (Python) unchanged, u the held command: the previous sample's u, or under a
    computation delay the command computed at the previous sample. The run then goes on exactly
    as a twin controller's that never saw the rejected samples."""
    ctrl, lib, mod = exports[name]
    c, twin = _C(lib), _C(lib)
    p, s = mod["certified_params"](), mod["State"]()
    step, law = mod["step_status"], control_laws().paper
    eye = np.eye(3).tolist()
    last_computed = None
    for j in range(60):
        x, xdot, f, g = _inputs(rng)
        if j >= 5 and j % 2:  # a rejected sample between valid ones, each input and entry in turn
            which, i = (j // 2) % 4, (j // 8) % 3
            bad = [v.copy() for v in (x, xdot, f, g)]
            bad[which][i] = (np.nan, np.inf, -np.inf)[j % 3]
            before_c, before_py = c.s.raw, _py_state(s)
            st_c, u_c = c.step(*bad)
            st_py, u_py = step(p, s, *(v.tolist() for v in bad))
            assert st_c == st_py == NONFINITE, (name, which, i)
            assert c.s.raw == before_c and _py_state(s) == before_py
            np.testing.assert_array_equal(u_c, last_computed)  # the held command, exactly
            np.testing.assert_array_equal(u_py, last_computed)
            continue
        w_before = list(s.w)
        st_c, u_c = c.step(x, xdot, f, g)
        st_t, u_t = twin.step(x, xdot, f, g)
        st_py, u_py = step(p, s, x.tolist(), xdot.tolist(), f.tolist(), g.tolist())
        assert st_c == st_t == st_py == OK
        assert c.s.raw == twin.s.raw  # the rejected samples changed nothing
        np.testing.assert_array_equal(u_c, u_t)
        computed = np.array(law(ctrl.kp, ctrl.kd, ctrl.kf, ctrl.ki, x.tolist(), xdot.tolist(), s.xd,
                                list(ctrl.f_d), s.fm, w_before, eye, g.tolist()))
        want = computed if not ctrl.software_delay or last_computed is None else last_computed
        assert _rel(u_c, want) <= RTOL and _rel(u_py, want) <= RTOL, name
        np.testing.assert_allclose(c.w(), s.w, rtol=RTOL, atol=1e-300)
        last_computed = np.array(u_c if not ctrl.software_delay else s.u_held)


@needs_cc
@pytest.mark.parametrize("name", ["in_contact-ramp-filter1-delay1", "always-ramp-computation-delay1"])
def test_a_non_finite_first_sample_outputs_g_and_the_start_waits_for_a_valid_one(exports, name):
    """Before any valid sample there is no command to hold: u = g (0 where g is not finite), the
    state stays the reset state, and the ramp and the sensor chain start at the first valid sample."""
    ctrl, lib, mod = exports[name]
    c = _C(lib)
    p, s = mod["certified_params"](), mod["State"]()
    reset_c, reset_py = c.s.raw, _py_state(s)
    x, xdot, f, g = [0.42, 0.01, 0.16], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, -2.0, 30.0]
    for bad_x, bad_g, want in (([np.nan, 0.01, 0.16], g, g), (x, [1.0, np.inf, 30.0], [1.0, 0.0, 30.0])):
        st_c, u_c = c.step(bad_x, xdot, f, bad_g)
        st_py, u_py = mod["step_status"](p, s, bad_x, xdot, f, bad_g)
        assert st_c == st_py == NONFINITE
        assert u_c.tolist() == u_py == want
        assert c.s.raw == reset_c and _py_state(s) == reset_py
    st_c, _ = c.step(x, xdot, f, g)
    st_py, _ = mod["step_status"](p, s, x, xdot, f, g)
    assert st_c == st_py == OK and s.started and s.x0 == x and s.xd == x  # the ramp starts at this x


# --------------------------------------------------------------------------- the output limit
@needs_cc
@pytest.mark.parametrize("name", IDS)
def test_the_output_limit_bounds_u_and_holds_the_clipped_integral(exports, name, rng):
    """u = clip(law (16)) per component, LF_SATURATED exactly when a component was clipped, |u_i| <=
    u_max[i] always, and the integral of a clipped component does not move (the others follow (4))."""
    ctrl, lib, mod = exports[name]
    u_max = [300.0, 400.0, 350.0]
    c = _C(lib, u_max)
    p, s = mod["certified_params"](), mod["State"]()
    p.u_max = list(u_max)
    law = control_laws().paper
    eye = np.eye(3).tolist()
    seen, prev = {"plus": False, "minus": False, "inside": False}, None
    for _ in range(300):
        x, xdot, f, g = _inputs(rng)
        w_before = np.array(s.w)
        st_c, u_c = c.step(x, xdot, f, g)
        st_py, u_py = mod["step_status"](p, s, x.tolist(), xdot.tolist(), f.tolist(), g.tolist())
        raw = np.array(law(ctrl.kp, ctrl.kd, ctrl.kf, ctrl.ki, x.tolist(), xdot.tolist(), s.xd, list(ctrl.f_d),
                           s.fm, w_before.tolist(), eye, g.tolist()))
        clipped = np.abs(raw) > np.array(u_max)
        computed = np.clip(raw, -np.array(u_max), np.array(u_max))
        want = computed if not ctrl.software_delay or prev is None else prev
        prev = computed
        assert st_c == st_py == (SATURATED if clipped.any() else OK)
        assert _rel(u_c, want) <= RTOL and _rel(u_py, want) <= RTOL, name
        assert np.all(np.abs(u_c) <= np.array(u_max)) and np.all(np.abs(np.array(u_py)) <= np.array(u_max))
        w_want = _reference_w(ctrl, w_before, s.fm, clipped)
        np.testing.assert_allclose(s.w, w_want, rtol=RTOL, atol=1e-300)
        np.testing.assert_allclose(c.w(), s.w, rtol=RTOL, atol=1e-300)
        if clipped.any() and ctrl.integral != "clamped":  # the clamp may scale a held entry down
            assert np.all(np.array(s.w)[clipped] == w_before[clipped])
        seen["plus"] |= bool((raw > np.array(u_max)).any())
        seen["minus"] |= bool((raw < -np.array(u_max)).any())
        seen["inside"] |= not clipped.any()
    assert all(seen.values()), seen  # both sides clipped, and samples inside the limits


@needs_cc
def test_the_limit_acts_just_outside_and_not_just_inside_on_both_sides(exports):
    """At 1 - 1e-9 of |u_i| the limit clips u_i to exactly ±u_max[i] (the sign of u_i); at 1 + 1e-9
    it leaves u the certified law's, status LF_OK; 0 is off."""
    ctrl, lib, mod = exports["always-ideal"]
    x, xdot, f, g = [0.38, 0.02, 0.14], [0.1, -0.2, 0.05], [0.0, 0.0, -12.0], [3.0, -40.0, 5.0]
    st, free = _C(lib).step(x, xdot, f, g)
    assert st == OK and free[0] > 0 > free[1]  # one positive, one negative component
    for scale, clips in ((1.0 - 1e-9, True), (1.0 + 1e-9, False)):
        u_max = [abs(v) * scale for v in free]
        st_c, u_c = _C(lib, u_max).step(x, xdot, f, g)
        p, s = mod["certified_params"](), mod["State"]()
        p.u_max = u_max
        st_py, u_py = mod["step_status"](p, s, x, xdot, f, g)
        assert st_c == st_py == (SATURATED if clips else OK)
        want = np.sign(free) * np.array(u_max) if clips else free
        np.testing.assert_array_equal(u_c, want)
        np.testing.assert_array_equal(u_py, want)
        if clips:
            assert s.w == [0.0, 0.0, 0.0]  # every component clipped: no integration
        else:
            assert s.w != [0.0, 0.0, 0.0]
    # a limit on one component only: the others are the law's and integrate
    u_max = [abs(free[0]) / 2, 0.0, 0.0]
    st_c, u_c = _C(lib, u_max).step(x, xdot, f, g)
    assert st_c == SATURATED and u_c[0] == u_max[0] and u_c[1:].tolist() == free[1:].tolist()
    assert lib.w_certified_limit(0) == lib.w_certified_limit(1) == lib.w_certified_limit(2) == 0.0  # off


@needs_cc
def test_a_negative_or_nan_limit_is_refused(exports):
    """C: LF_BAD_PARAMS, the sample rejected (state bytes unchanged, g out); Python: ValueError
    naming the entry and what to give."""
    ctrl, lib, mod = exports["always-ideal"]
    x, z, g = [0.4, 0.0, 0.15], [0.0, 0.0, 0.0], [0.0, 0.0, 9.0]
    for bad in (-1.0, float("nan")):
        c = _C(lib, [10.0, bad, 10.0])
        before = c.s.raw
        st, u = c.step(x, z, z, g)
        assert st == BAD and c.s.raw == before and u.tolist() == g
        p, s = mod["certified_params"](), mod["State"]()
        p.u_max = [10.0, bad, 10.0]
        with pytest.raises(ValueError, match=r"Params\.u_max\[1\] = .*must be >= 0 N.*or 0 for none"):
            mod["step_status"](p, s, x, z, z, g)
    c = _C(lib, [10.0, 10.0, -1.0])
    assert c.step([np.nan, 0, 0], z, z, g)[0] == NONFINITE | BAD


# --------------------------------------------------------------------------- the period
@needs_cc
def test_the_period_check_flags_both_sides_and_rescales_nothing(exports):
    ctrl, lib, mod = exports["always-ideal"]
    T = ctrl.sample_period
    assert lib.w_certified_tolerance() == PERIOD_TOLERANCE == mod["PERIOD_TOLERANCE"]
    for tol in (PERIOD_TOLERANCE, 0.02):
        c = _C(lib, tol=tol)
        p = mod["certified_params"]()
        p.period_tolerance = tol
        before = c.p.raw
        cases = [(T, True), (T * (1 + 0.999 * tol), True), (T * (1 - 0.999 * tol), True),
                 (T * (1 + 1.001 * tol), False), (T * (1 - 1.001 * tol), False), (2 * T, False),
                 # exactly at the tolerance (new-user trial: 0.0011 at T = 1 ms, tol 0.1, was refused by
                 # rounding), and a hair beyond it
                 (T + tol * T, True), (T * (1 + tol), True), (T * (1 + tol * (1 + 1e-9)), False),
                 (0.0, False), (-T, False), (float("nan"), False), (float("inf"), False)]
        for dt, ok in cases:
            assert bool(lib.w_period_ok(c.p, dt)) is ok, (tol, dt)
            assert mod["period_ok"](p, dt) is ok, (tol, dt)
        assert c.p.raw == before and p.T == T and p.kp == ctrl.kp  # nothing rescaled
    with pytest.raises(ValueError, match="dt = 'fast' is not a number; pass the measured sample period in s"):
        mod["period_ok"](p, "fast")
    for bad in (-0.1, float("nan"), "10%"):
        p.period_tolerance = bad
        with pytest.raises(ValueError, match=r"Params\.period_tolerance = .*: give the accepted \|dt - T\| / T"):
            mod["period_ok"](p, T)


# --------------------------------------------------------------------------- the start
@needs_cc
@pytest.mark.parametrize("name", ["in_contact-ramp-filter1-delay1", "always-ramp-computation-delay1"])
def test_the_start_is_bumpless(exports, name):
    """With the ramp, the first sample's set point is its own x (no k_P step), the sensor chain
    outputs the raw force from the first sample (steady start, under a constant force: m = f to
    1e-12 for 20 samples), u_0 = g − k_D ẋ + f_d + k_F (f_d − f) to 1e-12 (the computation delay's
    first sample returns its own command, not 0), and x_d then moves at most v T per sample."""
    ctrl, lib, mod = exports[name]
    assert ctrl.approach_speed > 0
    c = _C(lib)
    p, s = mod["certified_params"](), mod["State"]()
    x, xdot, f, g = [0.43, 0.01, 0.17], [0.0, 0.02, -0.01], [0.0, 0.0, -3.0], [0.5, -1.0, 20.0]
    kd, kf = ctrl.kd, ctrl.kf
    first = np.array([g[i] - kd * xdot[i] + ctrl.f_d[i] + kf * (ctrl.f_d[i] - f[i]) for i in range(3)])
    xd_prev = None
    for j in range(20):
        st_c, u_c = c.step(x, xdot, f, g)
        st_py, u_py = mod["step_status"](p, s, x, xdot, f, g)
        assert st_c == st_py == OK
        np.testing.assert_allclose(s.fm, f, rtol=1e-12, atol=1e-12)
        if j == 0:
            assert s.xd == x
            assert _rel(u_c, first) <= RTOL and _rel(u_py, first) <= RTOL
        else:
            assert np.linalg.norm(np.array(s.xd) - xd_prev) <= ctrl.approach_speed * ctrl.sample_period * (1 + 1e-9)
        xd_prev = np.array(s.xd)


def test_the_files_state_the_policies(exports):
    """Each file says the status codes, the held command and why, that a limited sample is not the
    certified law, the period's tolerance, and (for a controller without a ramp) the first step."""
    ctrl, _, mod = exports["always-ideal"]
    header, module = c_header(ctrl), python_module(ctrl)
    for text, names in ((header, ("LF_OK (0)", "LF_NONFINITE_INPUT (1)", "LF_SATURATED (2)", "lf_period_ok(p, dt)",
                                  "#define LF_PERIOD_TOLERANCE 0.1", "#define LF_BAD_PARAMS 4")),
                        (module, ("OK (0)", "NONFINITE_INPUT (1)", "SATURATED (2)", "period_ok(p, dt)",
                                  "PERIOD_TOLERANCE = 0.1", "def step_status("))):
        flat = " ".join(text.replace("*", " ").split())
        for words in (*names, "the previous sample's u", "Why the held command and not gravity compensation alone",
                      "WHILE THE LIMIT ACTS THE RUNNING LAW IS NOT THE CERTIFIED (16)",
                      "the certificate does not cover those samples", "Nothing rescales the gains",
                      "THIS controller has none (approach speed 0)", "the first u steps by k_P (x_target - x)",
                      "k_I w_0 / k_P"):
            assert words in flat, words
    delayed = " ".join(c_header(exports["always-ramp-computation-delay1"][0]).replace("*", " ").split())
    assert "which the one-sample computation delay makes due now" in delayed
    assert "x_d = x at the first sample (no position step), then moves towards x_target at 0.02 m/s" in delayed


@needs_cc
def test_fast_math_is_refused_at_compile_time(exports, tmp_path):
    """-ffast-math would let the compiler drop the isfinite guard: the header stops the build, saying why."""
    ctrl, _, _ = exports["always-ideal"]
    (tmp_path / "lyapforce_controller.h").write_text(c_header(ctrl))
    (tmp_path / "use.c").write_text('#include "lyapforce_controller.h"\nint main(void) { return 0; }\n')
    r = subprocess.run([CC, "-std=c99", "-ffast-math", "-c", str(tmp_path / "use.c"), "-o", str(tmp_path / "use.o")],
                       capture_output=True, text=True)
    assert r.returncode != 0 and "compile this file without them" in r.stderr


@pytest.mark.skipif(CXX is None and not REQUIRE_CC, reason="no C++ compiler (c++): CI installs g++")
def test_cpp17_callers_use_the_status_and_the_old_void_style_call_still_compiles(exports, tmp_path):
    ctrl, _, _ = exports["always-ideal"]
    (tmp_path / "lyapforce_controller.h").write_text(c_header(ctrl))
    (tmp_path / "use.cpp").write_text(
        '#include "lyapforce_controller.h"\n#include <cmath>\n'
        "int main() {\n  lf_params p = *lf_certified_params();\n  lf_state s;\n  lf_reset(&s);\n"
        "  double x[LF_M] = {0.4, 0.0, 0.15}, z[LF_M] = {0.0}, u[LF_M];\n"
        "  lf_step(&p, &s, x, z, z, z, u);  // the old call, status ignored\n"
        "  p.u_max[2] = 1e-3;\n  int st = lf_step(&p, &s, x, z, z, z, u);\n"
        "  if (!(st & LF_SATURATED) || std::fabs(u[2]) > 1e-3) return 1;\n"
        "  x[1] = NAN;\n  if (lf_step(&p, &s, x, z, z, z, u) != LF_NONFINITE_INPUT) return 2;\n"
        "  return lf_period_ok(&p, 2 * p.T) ? 3 : 0;\n}\n")
    r = subprocess.run([CXX, "-std=c++17", "-Wall", "-Wextra", "-Werror", "-pedantic", str(tmp_path / "use.cpp"),
                        "-o", str(tmp_path / "use")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert subprocess.run([str(tmp_path / "use")]).returncode == 0


# --------------------------------------------------------------------------- the Python API's errors
def test_python_inputs_of_the_wrong_shape_are_named(exports):
    _, _, mod = exports["always-ideal"]
    p, s = mod["certified_params"](), mod["State"]()
    z = [0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match=r"^xdot has 2 entries; pass M = 3 numbers"):
        mod["step"](p, s, z, [0.0, 0.0], z, z)
    with pytest.raises(ValueError, match=r"^f\[2\] = 'a' is not a number; pass M = 3 numbers"):
        mod["step_status"](p, s, z, z, [0.0, 0.0, "a"], z)
    with pytest.raises(ValueError, match=r"^g must be a sequence of M = 3 numbers, not float"):
        mod["step"](p, s, z, z, z, 9.81)
    assert _py_state(s) == _py_state(mod["State"]())  # refused before anything changed
    with pytest.raises(ValueError, match="unknown field.*u_limit.*the fields are"):
        mod["Params"](u_limit=[1.0] * 3)
    with pytest.raises(ValueError, match="the field kp is missing; start from certified_params()"):
        mod["Params"]()


@needs_cc
def test_a_held_command_is_clipped_by_the_limit_in_force_when_it_is_output(exports, rng):
    """New-user trial: with a computation delay, lowering u_max between samples let the held
    command (computed under the old limit) out with |u| > u_max while the status said SATURATED.
    Both sides: a limit below the held command clips the output to it and sets LF_SATURATED; a
    limit above it leaves the output the held command bit for bit, with no flag from the output."""
    ctrl, lib, mod = exports["always-ramp-computation-delay1"]
    assert ctrl.software_delay
    for lowered in (True, False):
        c = _C(lib, (0.0, 0.0, 0.0))
        p, s = mod["certified_params"](), mod["State"]()
        for _ in range(5):  # no limit: the held command is the law's
            x, xdot, f, g = _inputs(rng)
            c.step(x, xdot, f, g)
            mod["step_status"](p, s, x.tolist(), xdot.tolist(), f.tolist(), g.tolist())
        held = np.array(s.u_held)
        limit = 0.5 * np.abs(held).max() if lowered else 10.0 * np.abs(held).max()
        lib.w_params(c.p, _arr([limit] * 3), PERIOD_TOLERANCE)
        p.u_max = [limit] * 3
        x, xdot, f, g = _inputs(rng)
        st_c, u_c = c.step(x, xdot, f, g)
        st_py, u_py = mod["step_status"](p, s, x.tolist(), xdot.tolist(), f.tolist(), g.tolist())
        assert np.allclose(u_c, u_py, rtol=RTOL, atol=0.0)
        if lowered:
            assert st_c & SATURATED and st_py & SATURATED
            assert np.all(np.abs(u_c) <= limit) and np.all(np.abs(np.array(u_py)) <= limit)
            np.testing.assert_allclose(u_c, np.clip(held, -limit, limit), rtol=RTOL, atol=0.0)
        else:
            assert np.array_equal(np.array(u_py), held)
            np.testing.assert_allclose(u_c, held, rtol=RTOL, atol=0.0)
