r"""The C simulation core: the 3-joint loops of :mod:`lyapforce.simulation.fastsim` in C99, loaded with ctypes.

``ccore.c`` (next to this module) is the digital loop (``fastsim._digital``: analog filter
before the sampler, sensor noise, delay line, digital filter, law, integral variant, computation
delay, zero-order hold over ``substeps`` plant steps, set-point ramp, divergence test) and the
continuous loop (``fastsim._continuous``), with the same dynamics (RNEA bias forces,
kinetic-energy ``B_Q``, ``g_Q``, ``J``, ``J̇ q̇`` of a chain of three revolute or prismatic
joints, or the point model), both integrators and the same order of floating-point operations.
The laws are not in that file: :func:`lyapforce.derivation.codegen.core_c_source` prints them
from the derivation (beside the Python laws the numba core compiles, with the same
subexpressions) into the shipped ``lyapforce/derivation/_derived.py`` (``C_CORE_LAWS``, read by
:func:`lyapforce.derivation.results.c_core_laws`), and :func:`build` puts that text before the
loops. ``tests/test_ccore.py`` holds this core to the numba core and to the
Python loop of :mod:`lyapforce.simulation.simulate`.

Building. The first use compiles the shared library with the system C compiler (``$CC``, else
``cc``; ``-std=c99 -O2``, about a second) into the disk cache
(:func:`lyapforce.runtime.cache.cache_dir`), named by the SHA-256 of the C text, the laws, the
compiler's ``--version``, the flags and the platform, written atomically (compiled to a
temporary file in the same folder, then renamed); later processes load it (a few ms). With
the cache off (``LYAPFORCE_CACHE=off``) the library is built into a temporary folder of this
process, removed at exit. A library that does not load (damaged) is rebuilt. Importing this
module, building and running never import numba.

Ctrl-C. A run goes in chunks of :data:`CHUNK` samples (the loop's state kept in a C struct
between calls; ctypes releases the GIL during each), so an interrupt stops it within one chunk
(a few tenths of a second at most).
"""

from __future__ import annotations

import atexit
import ctypes
import functools
import hashlib
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from lyapforce.errors import SimulationError
from lyapforce.simulation.coremodel import (
    _INTEGRAL_INDEX,
    _LAW_INDEX,
    QD_MAX6,
    CompiledModel,
    CompiledRun,
    FastRecord,
    Record6,
    Run6,
    _chain_arrays,
    _chain_of,
    _ramp,
    _ramp_of,
    chain_reason,
)
from lyapforce.simulation.coremodel import unsupported_reason as _model_reason

__all__ = ["CompilerError", "CHUNK", "FLAGS", "is_available", "unavailable_reason", "run_reason", "run6_reason",
           "build", "is_built", "prepare_for", "run", "run6", "dynamics", "pose6", "MAX_FILTER"]

#: Compiler flags. Measured on the UR5 digital RK4 run: ``-O3`` is within the noise of ``-O2``
#: (2.1 vs 2.2 µs a sample) and ``-march=native`` no faster (it would also tie the cached library
#: to one machine). ``-ffp-contract=off``: no fused multiply-adds (clang's default allows them),
#: so that the C core rounds as the numba core does.
FLAGS: tuple[str, ...] = ("-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-shared")
#: Samples per call into the library (the interrupt latency is one chunk).
CHUNK = 20_000
#: Longest wait for the compiler, s (it takes about a second; a compiler that hangs is an error).
COMPILE_TIMEOUT_S = 120.0
#: The largest filter order of the C structures (``LF_FMAX`` in ``ccore.c``).
MAX_FILTER = 4
_SOURCE = Path(__file__).resolve().with_name("ccore.c")
#: The 6-joint loops, compiled after ``ccore.c`` and its chain at six joints (:func:`_source`).
_SOURCE6 = Path(__file__).resolve().with_name("ccore6.c")
#: The markers of ``ccore.c``'s chain part (written in ``LF_N``), and the names it defines.
_CHAIN_PART = ("/* @chain-begin", "/* @chain-end */")
_CHAIN_NAMES = ("lf_model", "lf_ws", "lf_dyn", "lf_solve_in", "lf_solve", "lf_chain", "lf_point", "lf_dynamics",
                "lf_accel_force", "lf_rk4_hold", "lf_analog_hold")


class CompilerError(SimulationError):
    """The C compiler is missing or failed on the C simulation core (its stderr is in the message)."""


# --------------------------------------------------------------------------- the C structures
_F, _I = "<f8", "<i8"


def _model_dtype(n: int) -> np.dtype:
    """``lf_model`` of ``ccore.c``'s chain part at ``LF_N = n`` joints."""
    return np.dtype([("ints", _I, (n, 3)), ("anc", _I, (n, n)), ("axis", _F, (n, 3)), ("rot", _F, (n, 3, 3)),
                     ("trans", _F, (n, 3)), ("mass", _F, (n,)), ("com", _F, (n, 3)), ("inertia", _F, (n, 3, 3)),
                     ("armature", _F, (n,)), ("frame", _F, (4,)), ("grav", _F, (3,)), ("masses", _F, (3,)),
                     ("weights", _F, (3, 3)), ("center", _F, (3,)), ("kind", _I)])


_MODEL = _model_dtype(3)
_RUN = np.dtype([("q0", _F, (3,)), ("qd0", _F, (3,)), ("integral0", _F, (3,)), ("xd0", _F, (3,)),
                 ("xd1", _F, (3,)), ("nrm", _F, (3,)), ("c0", _F), ("k", _F), ("f_d", _F, (3,)),
                 ("x_inf", _F, (3,)), ("T", _F), ("h", _F), ("r2", _F), ("v2max", _F), ("gains", _F, (4,)),
                 ("md", _F), ("i_switch", _I), ("substeps", _I), ("steps", _I), ("rk4", _I), ("law", _I),
                 ("delay", _I), ("nf", _I), ("na", _I), ("Pf", _F, (4, 4)), ("gf", _F, (4,)), ("cf", _F, (4,)),
                 ("xrest", _F, (4,)), ("Af", _F, (4, 4)), ("bfa", _F, (4,)), ("ca", _F, (4,)),
                 ("variant", _I), ("late", _I), ("threshold", _F), ("limit", _F), ("t_sw", _F), ("speed", _F),
                 ("start", _F, (3,)), ("direction", _F, (3,)), ("length", _F), ("noise", "<u8")])
_OUT_FIELDS = ("t", "q", "qd", "x", "J", "xdot", "f", "fm", "tau", "integral", "xd")
_OUT = np.dtype([(name, "<u8") for name in _OUT_FIELDS])
_STATE = np.dtype([("i", _I), ("count", _I), ("diverged", _I), ("head", _I), ("q", _F, (3,)), ("qd", _F, (3,)),
                   ("integral", _F, (3,)), ("x_d", _F, (3,)), ("tau_held", _F, (3,)), ("x_div", _F, (3,)),
                   ("xdot_div", _F, (3,)), ("line", "<u8"), ("Xd", _F, (MAX_FILTER, 3)),
                   ("Xa", _F, (MAX_FILTER, 3))])
# the 6-joint structures of ccore6.c
_MODEL6 = _model_dtype(6)
_RUN6 = np.dtype([("q0", _F, (6,)), ("x_d", _F, (6,)), ("f_d", _F, (6,)), ("R0T", _F, (3, 3)), ("frot", _F, (3, 3)), ("L", _F), ("gains", _F, (4,)), ("h", _F),
                  ("T", _F), ("qd_max", _F), ("steps", _I), ("substeps", _I), ("record_every", _I), ("t_sw", _F),
                  ("speed", _F), ("start", _F, (6,)), ("direction", _F, (6,)), ("length", _F), ("variant", _I),
                  ("late", _I), ("threshold", _F), ("limit", _F), ("base", _RUN)])
_OUT6_FIELDS = ("t", "q", "x", "f", "qd", "w", "xd", "ts", "fm", "ws", "xds")
_OUT6 = np.dtype([(name, "<u8") for name in _OUT6_FIELDS])
_STATE6 = np.dtype([("i", _I), ("rec", _I), ("smp", _I), ("done", _I), ("diverged", _I), ("losses", _I),
                    ("in_contact", _I), ("max_pen", _F), ("q", _F, (6,)), ("qd", _F, (6,)), ("w", _F, (6,)),
                    ("x_d", _F, (6,)), ("tau", _F, (6,)), ("tau_late", _F, (6,)), ("sense", _STATE)])


# --------------------------------------------------------------------------- compiler and build
def _compiler() -> str | None:
    """The compiler's path: ``$CC`` (a name or a path), else ``cc``; None when not found."""
    given = os.environ.get("CC", "").strip()
    return shutil.which(given or "cc")


def unavailable_reason() -> str | None:
    """Why the C core cannot be built here (no compiler found), or None.

    Returns
    -------
    str or None
    """
    if _LIB["lib"] is not None:
        return None
    if _compiler() is None:
        given = os.environ.get("CC", "").strip()
        return (f"the C compiler {given!r} (environment variable CC) was not found" if given
                else "no C compiler 'cc' was found (install gcc or clang, or set CC)")
    return None


def is_available() -> bool:
    """True when the C core is loaded or a compiler exists to build it.

    Returns
    -------
    bool
    """
    return unavailable_reason() is None


def run_reason(robot: Any) -> str | None:
    """Why the C core cannot run ``robot`` (None when it can): the model, or no compiler.

    Parameters
    ----------
    robot : Robot
        The arm model of the run.

    Returns
    -------
    str or None
    """
    why = _model_reason(robot)
    if why is None and getattr(robot, "model", None) is not None and robot.model.nv != 3:
        why = f"the C core runs three joints, not {robot.model.nv}"
    return why or unavailable_reason()


def run6_reason(arm: Any) -> str | None:
    """Why the C core cannot run the 6-joint ``arm`` (None when it can): a joint it does not model,
    not six joints, or no compiler.

    Parameters
    ----------
    arm : Arm6
        The arm (:class:`lyapforce.plant.operational.Arm6`).

    Returns
    -------
    str or None
    """
    why = chain_reason(arm.model)
    if why is None and (arm.model.nv != 6 or arm.model.njoints != 7):
        why = f"the C core's 6-joint loops run six joints, not {arm.model.nv}"
    return why or unavailable_reason()


def _chain_at_six(text: str) -> str:
    """``ccore.c``'s chain part (between its markers) again at ``LF_N = 6``, its names ``lf6_*``."""
    begin, end = (text.index(mark) for mark in _CHAIN_PART)
    names = [(name, "lf6_" + name.removeprefix("lf_")) for name in _CHAIN_NAMES]
    return ("#undef LF_N\n#define LF_N 6\n" + "".join(f"#define {a} {b}\n" for a, b in names)
            + text[begin:end] + "".join(f"#undef {a}\n" for a, _ in names) + "#undef LF_N\n#define LF_N 3\n")


def _source() -> str:
    """The C text compiled: the generated laws, ``ccore.c``, its chain part at six joints and ``ccore6.c``."""
    from lyapforce.derivation.results import c_core_laws

    text = _SOURCE.read_text(encoding="utf-8")
    return ("/* generated laws: lyapforce/derivation/_derived.py C_CORE_LAWS (python -m lyapforce.derivation.codegen) */\n"
            + c_core_laws() + "\n" + text + "\n/* the chain at six joints (ccore.py, _chain_at_six) */\n"
            + _chain_at_six(text) + "\n" + _SOURCE6.read_text(encoding="utf-8"))


def _key(cc: str, source: str) -> str:
    """SHA-256 of the C text, the compiler's ``--version``, the flags and the platform."""
    h = hashlib.sha256()
    for part in (source, _version(cc), " ".join(FLAGS), platform.machine(), platform.system(), sys.platform):
        h.update(part.encode("utf-8") + b"\0")
    return h.hexdigest()


@functools.lru_cache(maxsize=8)
def _version(cc: str) -> str:
    try:
        return subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30).stdout
    except (OSError, subprocess.SubprocessError) as exc:
        raise CompilerError(f"the C compiler {cc!r} does not run: {exc}") from None


#: The library of this process, and its path.
_LIB: dict[str, Any] = {"lib": None, "path": None, "builds": 0, "pid": None}
_TEMP: dict[str, Path | None] = {"dir": None}


def _folder() -> Path:
    from lyapforce.runtime.cache import cache_dir

    base = cache_dir()
    if base is not None:
        return base / "ccore"
    return _temp_folder()


def _temp_folder() -> Path:
    """This process's temporary folder for the library (removed at exit)."""
    if _TEMP["dir"] is None or not _TEMP["dir"].is_dir():
        _TEMP["dir"] = Path(tempfile.mkdtemp(prefix="lyapforce-ccore-"))
        atexit.register(shutil.rmtree, _TEMP["dir"], True)
    return _TEMP["dir"]


def _load(path: Path) -> ctypes.CDLL | None:
    """The library at ``path`` with its functions typed, or None when it does not load or its
    structures differ from this module's."""
    try:
        lib = ctypes.CDLL(str(path))
        lib.lf_sizes.restype = ctypes.c_int64
        lib.lf_sizes.argtypes = [ctypes.c_int64]
        lib.lf6_sizes.restype = ctypes.c_int64
        lib.lf6_sizes.argtypes = [ctypes.c_int64]
        sizes = [lib.lf_sizes(i) for i in range(4)] + [lib.lf6_sizes(i) for i in range(4)]
    except (OSError, AttributeError):
        return None
    if sizes != [d.itemsize for d in (_MODEL, _RUN, _OUT, _STATE, _MODEL6, _RUN6, _OUT6, _STATE6)]:
        return None
    vp = ctypes.c_void_p
    for name in ("lf_digital", "lf_continuous", "lf6_digital", "lf6_loop"):
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = ctypes.c_int, [vp, vp, vp, vp, ctypes.c_int64]
    for name in ("lf_start", "lf6_start"):
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = ctypes.c_int, [vp, vp, vp]
    for name in ("lf_dyn_of", "lf6_pose_of"):
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = None, [vp, vp, vp, vp]
    return lib


def _compile(cc: str, source: str, target: Path) -> None:
    """Compile ``source`` into ``target`` atomically (temporary files beside it, then a rename)."""
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=".ccore-", suffix=".so", dir=target.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    src = tmp.with_suffix(".c")
    try:
        src.write_text(source, encoding="utf-8")
        try:
            r = subprocess.run([cc, *FLAGS, "-o", str(tmp), str(src), "-lm"], capture_output=True, text=True,
                               timeout=COMPILE_TIMEOUT_S)
        except (OSError, subprocess.SubprocessError) as exc:
            raise CompilerError(f"the C compiler {cc!r} did not run: {exc}"
                                + (f" (no result after {COMPILE_TIMEOUT_S:g} s)" if isinstance(exc, subprocess.TimeoutExpired)
                                   else "")) from None
        if r.returncode != 0:
            raise CompilerError(f"the C compiler {cc!r} failed on the simulation core (exit {r.returncode}):\n"
                                f"{r.stderr.strip()}")
        os.replace(tmp, target)
    finally:
        for p in (tmp, src):
            p.unlink(missing_ok=True)


def is_built() -> bool:
    """True when this process has loaded the library, or the cache holds one for this source
    and compiler (no compile needed).

    Returns
    -------
    bool
    """
    if _LIB["lib"] is not None and _LIB["pid"] == os.getpid():
        return True
    cc = _compiler()
    if cc is None:
        return False
    return (_folder() / f"ccore-{_key(cc, _source())}.so").is_file()


def build(*, show: bool | None = None) -> Path:
    """Load the C core into this process, compiling it first when no cached library fits.

    Parameters
    ----------
    show : bool, optional
        The one-line progress while compiling: ``None`` when stderr is a terminal, ``False``
        never (``--quiet``), ``True`` always.

    Returns
    -------
    Path
        The shared library loaded.

    Raises
    ------
    CompilerError
        No compiler, or the compiler failed (its stderr in the message).
    """
    if _LIB["lib"] is not None:
        return _LIB["path"]
    cc = _compiler()
    if cc is None:
        raise CompilerError(unavailable_reason() or "no C compiler")
    source = _source()
    target = _folder() / f"ccore-{_key(cc, source)}.so"
    lib = _load(target) if target.is_file() else None
    if lib is None:  # not built yet, or damaged: (re)build
        try:
            _with_status(show, lambda: _compile(cc, source, target))
        except OSError:  # the cache folder cannot be written (read-only home): this process's own
            target = _temp_folder() / target.name
            _with_status(show, lambda: _compile(cc, source, target))
        _LIB["builds"] += 1
        lib = _load(target)
        if lib is None:
            raise CompilerError(f"the compiled simulation core {target} does not load")
    _LIB.update(lib=lib, path=target, pid=os.getpid())
    return target


def prepare_for(robot: Any) -> bool:
    """Build (or load) the C core when it can run ``robot``; False when it cannot (no compiler,
    a model it does not cover, or a compiler that fails): the caller then uses the numba core.

    Parameters
    ----------
    robot : Robot or None
        The arm model (None: not known, False).

    Returns
    -------
    bool
    """
    if robot is None or run_reason(robot) is not None:
        return False
    try:
        build()
    except CompilerError:
        return False
    return True


def _with_status(show: bool | None, work: Any) -> None:
    """``work()`` under a one-line status on stderr (off when stderr is not a terminal, or ``show`` False)."""
    enabled = sys.stderr.isatty() if show is None else bool(show)
    if not enabled:
        work()
        return
    from rich.console import Console
    from rich.errors import LiveError

    try:
        with Console(stderr=True).status("compiling the C simulation core (once per installation)"):
            work()
    except LiveError:  # another live display is on: compile without the line
        work()


# --------------------------------------------------------------------------- runs
def _model_struct(model: CompiledModel, dtype: np.dtype = _MODEL) -> np.ndarray:
    """``lf_model`` (three joints) or ``lf6_model`` (``dtype`` :data:`_MODEL6`) of ``model``."""
    m = np.zeros((), dtype)
    if m["ints"].shape[0] != np.shape(model.arrays[0])[0]:  # checked by run_reason / run6_reason
        raise ValueError(f"the C core's loops here run {m['ints'].shape[0]} joints, not "
                         f"{np.shape(model.arrays[0])[0]}")
    for name, value in zip(dtype.names, model.arrays[:15], strict=True):
        m[name] = value
    return m


def _fill_chain(s: np.ndarray, chain: tuple) -> None:
    """The sensor chain's fields of an ``lf_run`` from :func:`lyapforce.simulation.coremodel._chain_of`'s tuple."""
    delay, Pf, gf, cf, rest, Af, bf, ca = chain
    if Pf.shape[0] > MAX_FILTER or Af.shape[0] > MAX_FILTER:
        raise ValueError(f"the C core holds sensor filters of order at most {MAX_FILTER}")
    nf, na = Pf.shape[0], Af.shape[0]
    s["delay"], s["nf"], s["na"] = delay, nf, na
    s["Pf"][:nf, :nf], s["gf"][:nf], s["cf"][:nf], s["xrest"][:nf] = Pf, gf, cf, rest
    s["Af"][:na, :na], s["bfa"][:na], s["ca"][:na] = Af, bf, ca


def _run_struct(r: CompiledRun) -> tuple[np.ndarray, np.ndarray | None]:
    s = np.zeros((), _RUN)
    for name, value in (("q0", r.q0), ("qd0", r.qd0), ("integral0", r.integral0), ("xd0", r.x_d0),
                        ("xd1", r.x_d1), ("nrm", r.n), ("f_d", r.f_d), ("x_inf", r.x_inf)):
        s[name] = np.asarray(value, dtype=float).reshape(3)
    nrm = np.asarray(r.n, dtype=float)
    s["c0"] = float(nrm @ np.asarray(r.x0, dtype=float))
    s["k"], s["T"], s["r2"], s["v2max"] = float(r.k), float(r.T), float(r.r2), float(r.v2max)
    s["h"] = 0.0 if r.h is None else float(r.h)
    s["gains"] = [r.gains.kp, r.gains.kd, r.gains.kf, r.gains.ki]
    s["md"] = 1.0 if r.m_d is None else float(r.m_d)
    s["i_switch"], s["substeps"], s["steps"] = int(r.i_switch), int(r.substeps), int(r.steps)
    s["rk4"], s["law"] = int(r.integrator == "rk4"), _LAW_INDEX[r.controller]
    _fill_chain(s, _chain_arrays(r))
    s["variant"], s["late"] = _INTEGRAL_INDEX[r.integral], int(bool(r.computation_delay))
    s["threshold"], s["limit"] = float(r.threshold), float(r.integral_limit)
    t_sw, speed, start, direction, length = _ramp(r)
    s["t_sw"], s["speed"], s["start"], s["direction"], s["length"] = t_sw, speed, start, direction, length
    noise = None
    if r.T > 0 and r.noise is not None:
        noise = np.ascontiguousarray(r.noise, dtype=float)
        if noise.shape != (int(r.steps) + 1, 3):
            raise ValueError(f"noise must have shape (steps + 1, 3) = ({int(r.steps) + 1}, 3), got {noise.shape}")
        s["noise"] = noise.ctypes.data
    return s, noise


def run(model: CompiledModel, spec: CompiledRun | None = None, **fields: Any) -> FastRecord:
    """The loop of ``fastsim._digital`` (``T > 0``) or ``fastsim._continuous``, in C.

    Same signature and results as :func:`lyapforce.simulation.fastsim.run`; builds the library
    on first use (:func:`build`).

    Parameters
    ----------
    model : CompiledModel
        The arm (three joints, or the point model).
    spec : CompiledRun, optional
        The run; its fields may also be given as keywords (they replace ``spec``'s).
    **fields
        Fields of :class:`~lyapforce.simulation.coremodel.CompiledRun`.

    Returns
    -------
    FastRecord

    Raises
    ------
    ValueError
        A continuous run without its step or with a sensor chain; a filter beyond the C sizes.
    CompilerError
        When the library cannot be built.
    """
    r = CompiledRun(**fields) if spec is None else replace(spec, **fields)
    digital = r.T > 0
    if not digital:
        if r.h is None:
            raise ValueError("a continuous-time run needs its step h")
        if r.computation_delay or r.delay_samples or r.digital_filter is not None or r.analog_filter is not None:
            raise ValueError("a continuous-time run has no sensor chain or computation delay")
    if int(r.steps) < 0:
        raise ValueError(f"steps must be >= 0, got {r.steps}")
    if digital and int(r.substeps) < 1:
        raise ValueError(f"substeps must be >= 1, got {r.substeps}")
    build()
    lib = _LIB["lib"]
    m = _model_struct(model)
    s, noise = _run_struct(r)
    N = int(r.steps) + 1
    arrays = {"t": np.empty(N), "J": np.empty((N, 3, 3))}
    for name in ("q", "qd", "x", "xdot", "f", "tau", "integral", "xd"):
        arrays[name] = np.empty((N, 3))
    arrays["fm"] = np.empty((N, 3)) if digital else arrays["f"]
    out = np.zeros((), _OUT)
    for name in _OUT_FIELDS:
        out[name] = arrays[name].ctypes.data
    state = np.zeros((), _STATE)
    ptr = [a.ctypes.data for a in (m, s, state, out)]
    line = np.zeros((max(int(r.delay_samples), 1), 3))
    if lib.lf_start(ptr[1], ptr[2], line.ctypes.data) != 0:  # pragma: no cover - checked above
        raise ValueError("the run's sensor chain exceeds the C core's sizes")
    step = lib.lf_digital if digital else lib.lf_continuous
    i = 0
    while not step(*ptr, i + CHUNK):  # chunks: a Ctrl-C lands between calls
        i += CHUNK
    del noise, line  # kept alive until the loop has read them
    count, diverged = int(state["count"]), bool(state["diverged"])
    rec = [arrays[name][:count] for name in ("t", "q", "qd", "x", "J", "xdot", "f", "fm", "tau", "integral", "xd")]
    dt = float(r.T) if digital else float(r.h)
    return FastRecord(*rec, float(count * dt) if diverged else None,
                      state["x_div"].copy() if diverged else None, state["xdot_div"].copy() if diverged else None)


def dynamics(model: CompiledModel, q: Any, qd: Any) -> dict[str, np.ndarray]:
    """The C core's model quantities at ``(q, q̇)`` (as :func:`lyapforce.simulation.fastsim.dynamics`).

    Parameters
    ----------
    model : CompiledModel
        Three joints or the point model.
    q, qd : (3,) arrays
        Joint positions and velocities.

    Returns
    -------
    dict
        ``x``, ``J``, ``Jdot_qd``, ``B_Q``, ``bias``, ``gravity``.
    """
    build()
    m = _model_struct(model)
    qa, qda = np.ascontiguousarray(q, dtype=float), np.ascontiguousarray(qd, dtype=float)
    out = np.empty(30)
    _LIB["lib"].lf_dyn_of(m.ctypes.data, qa.ctypes.data, qda.ctypes.data, out.ctypes.data)
    return {"x": out[0:3], "J": out[3:12].reshape(3, 3), "Jdot_qd": out[12:15], "B_Q": out[15:24].reshape(3, 3),
            "bias": out[24:27], "gravity": out[27:30]}


# --------------------------------------------------------------------------- 6-joint runs
def _run6_struct(model: CompiledModel, run: Run6) -> tuple[np.ndarray, np.ndarray]:
    """``lf6_run`` of ``run`` and its delay line (the arguments of ``fastsim6.run6``'s kernels)."""
    s = np.zeros((), _RUN6)
    nrm = np.asarray(run.n, dtype=float)
    x_d = np.asarray(run.x_d, dtype=float)
    s["q0"], s["x_d"], s["f_d"] = np.asarray(run.q0, dtype=float), x_d, np.asarray(run.f_d, dtype=float)
    base = s["base"]  # the plane and the sensor chain, read by the stages shared with the 3-joint loops
    base["nrm"], base["c0"], base["k"] = nrm, float(nrm @ np.asarray(run.x0, dtype=float)), float(run.k)
    s["R0T"], s["frot"], s["L"] = np.asarray(run.R0, dtype=float).T, model.arrays[15], float(run.L)
    g = run.gains
    s["gains"], s["h"], s["qd_max"] = [g.kp, g.kd, g.kf, g.ki], float(run.h), QD_MAX6
    s["steps"], s["substeps"], s["record_every"] = int(run.steps), int(run.substeps), int(run.record_every)
    delay = 0
    if run.digital:
        ctl = run.sample
        if ctl is None:
            raise ValueError("a digital run needs its sample (a SampleController)")
        if ctl.noise is not None:
            raise ValueError("the compiled 6-joint core has no sensor noise (it is not modelled at m = 6)")
        delay = int(ctl.d)
        _fill_chain(base, _chain_of(ctl.d, ctl.digital, ctl.analog))
        s["T"], s["variant"], s["late"] = float(ctl.T), _INTEGRAL_INDEX[ctl.variant], int(bool(ctl.late))
        s["threshold"] = float(ctl.threshold)
        s["limit"] = float("inf") if ctl.limit is None else float(ctl.limit)
        t_sw, speed, start, direction, length = _ramp_of(0.0, run.ramp_speed, run.ramp_from, x_d)
        s["t_sw"], s["speed"], s["start"], s["direction"], s["length"] = t_sw, speed, start, direction, length
    return s, np.zeros((max(delay, 1), 3))


def run6(model: CompiledModel, run: Run6) -> Record6:
    """The loops of :func:`lyapforce.simulation.fastsim6.run6` (``_loop6``, ``_digital6``), in C.

    Same arguments and results as the numba core's; builds the library on first use
    (:func:`build`) and runs in chunks of :data:`CHUNK` steps (a Ctrl-C lands between them).

    Parameters
    ----------
    model : CompiledModel
        The 6-joint chain and its tool frame (:func:`lyapforce.simulation.coremodel.chain_model`).
    run : Run6
        The run: continuous time, or the digital loop of ``run.sample``.

    Returns
    -------
    Record6

    Raises
    ------
    ValueError
        A digital run without its sample, with sensor noise or a filter beyond the C sizes; a
        model that is not six joints.
    CompilerError
        When the library cannot be built.
    """
    if int(run.steps) < 0 or int(run.substeps) < 1 or int(run.record_every) < 1:
        raise ValueError(f"steps >= 0, substeps >= 1 and record_every >= 1, got {run.steps}, {run.substeps}, "
                         f"{run.record_every}")
    build()
    lib = _LIB["lib"]
    m = _model_struct(model, _MODEL6)
    s, line = _run6_struct(model, run)
    steps, sub, every = int(run.steps), int(run.substeps), int(run.record_every)
    n_rec = steps // every + 2
    n_smp = (steps + sub - 1) // sub if run.digital else 0
    arrays = {"t": np.empty(n_rec), "ts": np.empty(n_smp)}
    for name in ("q", "x", "f", "qd", "w", "xd"):
        arrays[name] = np.empty((n_rec, 6))
    for name in ("fm", "ws", "xds"):
        arrays[name] = np.empty((n_smp, 6))
    out = np.zeros((), _OUT6)
    for name in _OUT6_FIELDS:
        out[name] = arrays[name].ctypes.data if run.digital or name in ("t", "q", "x", "f", "qd", "w") else 0
    state = np.zeros((), _STATE6)
    ptr = [a.ctypes.data for a in (m, s, state, out)]
    if lib.lf6_start(ptr[1], ptr[2], line.ctypes.data) != 0:  # pragma: no cover - checked above
        raise ValueError("the run's sensor chain exceeds the C core's sizes")
    step = lib.lf6_digital if run.digital else lib.lf6_loop
    i = 0
    while not step(*ptr, i + CHUNK):  # chunks: a Ctrl-C lands between calls
        i += CHUNK
    del line  # kept alive until the loop has read it
    rec, smp = int(state["rec"]), int(state["smp"])
    kept = [arrays[name][:rec] for name in ("t", "q", "x", "f")]
    counts = (int(state["done"]), bool(state["diverged"]), float(state["max_pen"]), int(state["losses"]))
    qd, w = arrays["qd"][:rec], arrays["w"][:rec]
    if not run.digital:
        return Record6(*kept, *counts, qd, w, np.broadcast_to(np.asarray(run.x_d, dtype=float), (rec, 6)))
    return Record6(*kept, *counts, qd, w, arrays["xd"][:rec], arrays["ts"][:smp], arrays["fm"][:smp],
                   arrays["ws"][:smp], arrays["xds"][:smp])


def pose6(model: CompiledModel, q: Any, R0: Any, L: float) -> dict[str, np.ndarray]:
    """The C core's 6-joint quantities at ``q``, for tests and peers.

    Parameters
    ----------
    model, q, R0, L
        As :func:`lyapforce.simulation.fastsim6.pose6`: the 6-joint chain and its tool frame,
        the joint positions (6,), R₀ and the length scale (m).

    Returns
    -------
    dict
        As that function's: ``x`` (6,), ``Jx`` (6, 6), ``B_Q`` and ``gravity`` at ``q`` (at rest).
    """
    build()
    m = _model_struct(model, _MODEL6)
    s = np.zeros((), _RUN6)
    s["R0T"], s["frot"], s["L"] = np.asarray(R0, dtype=float).T, model.arrays[15], float(L)
    qa = np.ascontiguousarray(q, dtype=float)
    out = np.empty(84)
    _LIB["lib"].lf6_pose_of(m.ctypes.data, s.ctypes.data, qa.ctypes.data, out.ctypes.data)
    return {"x": out[0:6], "Jx": out[6:42].reshape(6, 6), "B_Q": out[42:78].reshape(6, 6), "gravity": out[78:84]}
