"""The control laws (16) and (9)+(11): generated from the derivation, run by both loops.

The simulation's laws are the functions :mod:`lyapforce.derivation.codegen` generates from
:func:`lyapforce.derivation.symbolic.derive` (``results.control_laws``). They are checked here against a
direct sympy evaluation of the derivation's expressions, against an independent numpy
evaluation of the paper's operational-space laws pulled back with (3a)-(3d), by the residual of
(10), and compiled (numba) against the same functions run by Python.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lyapforce.derivation import results
from lyapforce.derivation.codegen import derived_laws
from lyapforce.derivation.symbolic import derive
from lyapforce.simulation import fastsim as _fastsim

#: The generated functions against sympy's evaluation of the same expression (both in double
#: precision; the orders of the operations differ).
SYMPY_RTOL = 1e-12
#: Against the independent numpy evaluation, which inverts J and B: cond(J)^2 eps with the
#: well-conditioned J below.
INDEPENDENT_RTOL = 1e-10
#: numba compiles the same arithmetic in the same order.
COMPILED_RTOL = 1e-15


def _point(rng: np.random.Generator) -> dict:
    """A random state, set point, measurement and arm (J well conditioned, B_Q SPD)."""
    v = {name: rng.uniform(-2.0, 2.0, 3) for name in ("x", "xdot", "x_d", "f_d", "f", "w", "g_Q", "b_Q",
                                                      "Jdot_qd")}
    v.update(kp=rng.uniform(100, 5000), kd=rng.uniform(10, 500), kf=rng.uniform(0.1, 3),
             ki=rng.uniform(1, 50), m_d=rng.uniform(1, 20))
    v["J"] = np.eye(3) + 0.3 * rng.uniform(-1, 1, (3, 3))
    A = rng.uniform(-1, 1, (3, 3))
    v["B_Q"] = A @ A.T + np.eye(3)
    return v


def _call(law, params: tuple[str, ...], v: dict, *, lists: bool) -> np.ndarray:
    args = [v[p].tolist() if lists and isinstance(v[p], np.ndarray) else v[p] for p in params]
    return np.array(law(*args), dtype=float)


def _sympy(expr, v: dict, d) -> np.ndarray:
    sub = {}
    for name, value in v.items():
        sym = d.symbols[name]
        if hasattr(sym, "shape"):
            for idx in np.ndindex(np.shape(value)):
                sub[sym[idx if len(idx) == 2 else (idx[0], 0)]] = float(value[idx])
        else:
            sub[sym] = float(value)
    out = expr.xreplace(sub)
    assert not out.free_symbols
    return np.array(out.evalf(30), dtype=float).reshape(-1)


@pytest.mark.parametrize("key,obj", [("paper", "tau_16"), ("full", "tau_9")], ids=["16", "9+11"])
def test_generated_laws_equal_the_derivation_at_random_points(rng, key: str, obj: str) -> None:
    laws, d = results.control_laws(), derive()
    law, params = getattr(laws, key), laws.parameters[key]
    for _ in range(5):
        v = _point(rng)
        ref = _sympy(d.objects[obj], v, d)
        for lists in (True, False):  # Python floats (the Python loop) and numpy arrays
            got = _call(law, params, v, lists=lists)
            np.testing.assert_allclose(got, ref, rtol=SYMPY_RTOL, atol=0.0)


@pytest.mark.parametrize("key,obj", [("component", "law_16"), ("integral", "integral_16")],
                         ids=["u_i of 16", "integral update"])
def test_component_laws_equal_each_row_of_the_derivation(rng, key: str, obj: str) -> None:
    """The per-component laws give every row of the derived 3x1 law, on floats and on arrays."""
    laws, d = results.control_laws(), derive()
    law, params = getattr(laws, key), laws.parameters[key]
    for _ in range(5):
        v = _point(rng)
        v.update(g=rng.uniform(-2.0, 2.0, 3), T=rng.uniform(1e-4, 1e-2))
        sym = {name: v[name] for name in params}
        ref = _sympy(d.objects[obj], sym, d)
        vectors = [p for p in params if np.ndim(v[p]) == 1]
        for i in range(3):  # floats, component by component
            got = law(*[float(v[p][i]) if p in vectors else v[p] for p in params])
            assert got == pytest.approx(ref[i], rel=SYMPY_RTOL, abs=SYMPY_RTOL * np.abs(ref).max())
        np.testing.assert_allclose(law(*[v[p] for p in params]), ref, rtol=SYMPY_RTOL,
                                   atol=SYMPY_RTOL * np.abs(ref).max())  # arrays broadcast


def test_integral_update_is_the_rectangle_rule(rng) -> None:
    """Independently: w + T (f_d - f), and the integral enters (16) as k_I w."""
    laws = results.control_laws()
    for _ in range(10):
        v = _point(rng)
        T = rng.uniform(1e-4, 1e-2)
        np.testing.assert_allclose(laws.integral(T, v["w"], v["f_d"], v["f"]), v["w"] + T * (v["f_d"] - v["f"]),
                                   rtol=1e-15, atol=1e-15)
        base = laws.component(v["kp"], v["kd"], v["kf"], v["ki"], v["x"], v["xdot"], v["x_d"], v["f_d"], v["f"],
                              v["w"], 0.0)
        moved = laws.component(v["kp"], v["kd"], v["kf"], v["ki"], v["x"], v["xdot"], v["x_d"], v["f_d"], v["f"],
                               v["w"] + 1.0, 0.0)
        np.testing.assert_allclose(moved - base, v["ki"], rtol=1e-12)


def test_paper_law_is_J_transpose_u_of_16(rng) -> None:
    """tau = J^T u with u of (16) as printed and g = J^-T g_Q (3c), evaluated with numpy."""
    laws = results.control_laws()
    for _ in range(10):
        v = _point(rng)
        g = np.linalg.solve(v["J"].T, v["g_Q"])
        u = (-v["kd"] * v["xdot"] + v["kp"] * (v["x_d"] - v["x"]) + g + v["f_d"]
             + v["kf"] * (v["f_d"] - v["f"]) + v["ki"] * v["w"])
        np.testing.assert_allclose(_call(laws.paper, laws.parameters["paper"], v, lists=True), v["J"].T @ u,
                                   rtol=INDEPENDENT_RTOL, atol=0.0)


def test_full_law_is_J_transpose_u_of_9_and_gives_10(rng) -> None:
    """tau = J^T u of (9) with (3a)-(3c), and the plant (1) under it obeys M_d xddot = u~ (10)."""
    laws, d = results.control_laws(), derive()
    for _ in range(10):
        v = _point(rng)
        J, BQ = v["J"], v["B_Q"]
        tau = _call(laws.full, laws.parameters["full"], v, lists=True)
        # (3a)-(3c) in numbers, and the derivation's operational-space (9) evaluated at them
        Jinv = np.linalg.inv(J)
        B = Jinv.T @ BQ @ Jinv
        g = Jinv.T @ v["g_Q"]
        Cxdot = Jinv.T @ (v["b_Q"] - v["g_Q"]) - B @ v["Jdot_qd"]  # (3b) for xdot = J qdot
        C = np.outer(Cxdot, v["xdot"]) / (v["xdot"] @ v["xdot"])  # any C with C xdot = Cxdot
        ops = {**{k: v[k] for k in ("kp", "kd", "kf", "ki", "m_d", "x", "xdot", "x_d", "f_d", "f", "w")},
               "B": B, "C": C, "g": g}
        u9 = _sympy(d.objects["law_9"], ops, d)
        np.testing.assert_allclose(tau, J.T @ u9, rtol=INDEPENDENT_RTOL, atol=0.0)
        # (10) by residual: B_Q qddot = tau - b_Q - J^T f, xddot = J qddot + Jdot qdot
        xddot = J @ np.linalg.solve(BQ, tau - v["b_Q"] - J.T @ v["f"]) + v["Jdot_qd"]
        ut = (-v["kd"] * v["xdot"] + v["kp"] * (v["x_d"] - v["x"]) + v["kf"] * (v["f_d"] - v["f"])
              + v["ki"] * v["w"])
        np.testing.assert_allclose(v["m_d"] * xddot, ut, rtol=INDEPENDENT_RTOL, atol=1e-9 * np.abs(ut).max())


def test_laws_derived_in_process_are_the_shipped_ones(rng) -> None:
    """The fallback (no usable shipped module) generates the same source, hence the same numbers."""
    shipped = results.control_laws()
    assert shipped.source == "shipped"
    laws, digest = derived_laws()
    assert digest == shipped.source_hash
    for key in ("paper", "full"):
        assert laws[key][1] == shipped.parameters[key]
        v = _point(rng)
        a = _call(laws[key][2], laws[key][1], v, lists=True)
        b = _call(getattr(shipped, key), shipped.parameters[key], v, lists=True)
        assert np.array_equal(a, b)


@pytest.mark.parametrize("law", [0, 1], ids=["16", "9+11"])
def test_compiled_law_is_the_generated_function(rng, law: int) -> None:
    """The kernels' law (numba) returns what the Python loop's law returns, to rounding."""
    laws = results.control_laws()
    fn, key = (laws.paper, "paper") if law == 0 else (laws.full, "full")
    for _ in range(5):
        v = _point(rng)
        gains = np.array([v["kp"], v["kd"], v["kf"], v["ki"]])
        tau = _fastsim._law(law, gains, v["f_d"], v["m_d"], v["x"], v["J"], v["xdot"], v["f"], v["w"],
                            v["x_d"], v["Jdot_qd"], v["B_Q"], v["b_Q"], v["g_Q"])
        ref = _call(fn, laws.parameters[key], v, lists=True)
        np.testing.assert_allclose(tau, ref, rtol=COMPILED_RTOL, atol=COMPILED_RTOL * np.abs(ref).max())


def test_compiled_kernels_are_cached_per_law_and_kernel_source(monkeypatch) -> None:
    """numba sees only a kernel's own file: every kernel keys its disk cache on the laws' source
    hash and on the source of the modules whose helpers the kernels inline (fastsim, fastsim6,
    fastapproach), so new laws or an edited helper never load the old machine code."""
    from pathlib import Path

    from lyapforce.simulation import fastapproach as _fastapproach
    from lyapforce.simulation import fastsim6 as _fastsim6

    laws = results.control_laws()
    _fastsim.warm_up()
    assert _fastsim._KERNEL_KEY == _fastsim._kernel_key()
    for kernel in (_fastsim._law, _fastsim._cont_deriv, _fastsim._digital, _fastsim._continuous):
        if not kernel.signatures:  # _law and _cont_deriv compile inside the loops
            continue
        sig, codegen = kernel.signatures[0], kernel.targetctx.codegen()
        key = kernel._cache._index_key(sig, codegen)
        assert key[-1] == _fastsim._KERNEL_KEY
        monkeypatch.setattr(_fastsim, "_KERNEL_KEY", "0" * 64)
        assert kernel._cache._index_key(sig, codegen) != key
        monkeypatch.undo()
    monkeypatch.setattr(_fastsim, "_CONTROL_LAWS", dataclasses.replace(laws, source_hash="0" * 64))
    assert _fastsim._kernel_key() != _fastsim._KERNEL_KEY  # other laws: another key
    monkeypatch.undo()
    real = Path.read_bytes
    for name in ("fastsim.py", "fastsim6.py", "fastapproach.py"):  # an edit of any of them: another key
        monkeypatch.setattr(Path, "read_bytes", lambda self, name=name: real(self) + (b"#" if self.name == name else b""))
        assert _fastsim._kernel_key() != _fastsim._KERNEL_KEY, name
        monkeypatch.undo()
    for kernel in (_fastsim._law, _fastsim._cont_deriv, _fastsim._digital, _fastsim._continuous,
                   _fastsim6._digital6, _fastsim6._loop6, _fastapproach._advance):
        assert isinstance(kernel._cache, _fastsim._LawKeyedCache), kernel.py_func.__name__


def test_kernels_compiled_for_other_laws_are_not_ready() -> None:
    """``engine="auto"`` must not take code compiled for other laws as ready (a fresh process)."""
    import subprocess
    import sys

    code = (
        "import dataclasses\n"
        "from lyapforce.derivation import results\n"
        "real = results.control_laws()\n"
        "results.control_laws = lambda: dataclasses.replace(real, source_hash='0' * 64)\n"
        "from lyapforce.simulation import fastsim as _fastsim\n"
        "print(_fastsim.is_ready())\n"
    )
    _fastsim.warm_up()  # the kernels of the shipped laws are on disk
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split()[-1] == "False"
    assert _fastsim.is_ready()
