"""Regression tests of issue 12 (reliability): one test class per numbered finding.

No hang (warnings, runaway work, silent schedulers), no traceback (bad files and flags),
nothing half-written (atomic outputs), nothing left behind (interrupts).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from lyapforce.cli import app
from lyapforce.cli._common import BROKEN_PIPE, INTERRUPTED, guarded
from lyapforce.errors import SimulationError, SolverInaccurateWarning, SpecError, WorkLimitError
from lyapforce.runtime.io import OutputError, atomic_write, atomic_write_many, check_writable
from lyapforce.runtime.limits import (
    MAX_CAMPAIGN_RUNS,
    allow_large_work,
    check_campaign,
    check_samples,
    check_simulation,
)
from lyapforce.spec import (
    MAGNITUDE_MAX,
    MAX_FILE_BYTES,
    Environment,
    Gains,
    PlantBounds,
    RobotSpec,
    default_problem,
    load_problem,
    problem_json_schema,
    problem_schema_path,
    unit_vector,
)

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()
GAINS = ["--kp", "2000", "--kd", "200", "--kf", "1", "--ki", "5"]


def _cli(*args: str, timeout: float = 120.0, **kw: object) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")
    return subprocess.run([sys.executable, "-m", "lyapforce", *args], capture_output=True, text=True,
                          timeout=timeout, env=env, cwd=ROOT, **kw)


@contextlib.contextmanager
def watchdog(seconds: float):
    """Fail (instead of hanging the suite) when the block runs longer than ``seconds``."""

    def boom(signum, frame):  # noqa: ANN001
        raise TimeoutError(f"did not return within {seconds} s")

    old = signal.signal(signal.SIGALRM, boom)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def _app_with(body) -> typer.Typer:  # noqa: ANN001
    """A one-command app whose command body is ``body``, behind the CLI's own ``guarded``."""
    a = typer.Typer()

    @a.command()
    @guarded
    def run() -> None:
        body()

    @a.command()
    def other() -> None:  # a second command, so that typer keeps the name "run"
        pass

    return a


# ------------------------------------------------------------------ 1: warnings cannot loop
class TestWarningPolicy:
    def test_overflowing_rho_returns_within_seconds(self) -> None:
        t0 = time.perf_counter()
        r = _cli("check", *GAINS, "--lambda-max", "31.6", "--phi", "16.7", "--rho", "1e308", timeout=60)
        assert time.perf_counter() - t0 < 60
        assert r.returncode == 2, r.stderr
        assert "Traceback" not in r.stderr
        assert r.stderr.startswith("error: --rho:")

    def test_each_warning_printed_once_after_the_command(self) -> None:
        def body() -> None:
            for _ in range(10_000):  # the same numpy overflow, many times
                with np.errstate(over="warn"):
                    np.float64(1e308) * np.float64(10.0)
            warnings.warn("solver inaccurate; re-checked", SolverInaccurateWarning, stacklevel=1)
            warnings.warn("solver inaccurate; re-checked", SolverInaccurateWarning, stacklevel=1)
            warnings.warn("old API", DeprecationWarning, stacklevel=1)
            typer.echo("done")

        with watchdog(20):
            r = runner.invoke(_app_with(body), ["run"])
        assert r.exit_code == 0, r.output
        lines = r.stderr.splitlines()
        assert lines.count("warning: solver inaccurate; re-checked") == 1
        assert sum("overflow" in line for line in lines) == 1
        assert all(line.startswith("warning: ") for line in lines)
        assert not any("old API" in line for line in lines)  # deprecations are not the user's
        assert r.stdout.strip() == "done"

    def test_json_documents_carry_the_warnings_stderr_prints(self) -> None:
        from lyapforce.cli._common import emit_json

        def body() -> None:
            warnings.warn("solver inaccurate; re-checked", SolverInaccurateWarning, stacklevel=1)
            warnings.warn("solver inaccurate; re-checked", SolverInaccurateWarning, stacklevel=1)
            warnings.warn("first", RuntimeWarning, stacklevel=1)
            warnings.warn("old API", DeprecationWarning, stacklevel=1)
            emit_json({"answer": 1})

        r = runner.invoke(_app_with(body), ["run"])
        assert r.exit_code == 0, r.output
        doc = json.loads(r.stdout)
        assert doc == {"answer": 1, "warnings": ["solver inaccurate; re-checked", "first (RuntimeWarning)."]}
        assert [f"warning: {w}" for w in doc["warnings"]] == r.stderr.splitlines()

        def quiet() -> None:
            emit_json({"answer": 2})
            emit_json({"problem": 3}, with_warnings=False)  # validate's documents are data to read back

        r = runner.invoke(_app_with(quiet), ["run"])
        first, second = r.stdout.split("}\n{")
        assert json.loads(first + "}") == {"answer": 2, "warnings": []}
        assert json.loads("{" + second) == {"problem": 3}

    def test_warnings_print_before_the_error_line(self) -> None:
        def body() -> None:
            warnings.warn("first", RuntimeWarning, stacklevel=1)
            raise SpecError("gains.kp", "bad")

        r = runner.invoke(_app_with(body), ["run"])
        assert r.exit_code == 2
        assert r.stderr.splitlines() == ["warning: first (RuntimeWarning).", "error: gains.kp: bad"]


# ------------------------------------------------------------------ 2: interrupts
class TestInterrupts:
    def test_a_second_sigint_within_the_window_is_only_noted(self, monkeypatch: pytest.MonkeyPatch) -> None:
        """Both sides of the window: a repeat within it is noted (no second ``KeyboardInterrupt``
        inside the first one's clean-up); one after it raises again."""
        from lyapforce.runtime import interrupt as _int

        clock = [100.0]
        monkeypatch.setattr(time, "monotonic", lambda: clock[0])
        with _int.noted():
            handler = signal.getsignal(signal.SIGINT)
            with pytest.raises(KeyboardInterrupt):
                handler(signal.SIGINT, None)
            clock[0] += 0.999 * _int.REPEAT_WINDOW_S
            assert handler(signal.SIGINT, None) is None  # noted, not raised
            assert _int.requested()
            clock[0] += 0.002 * _int.REPEAT_WINDOW_S  # past the window (from the first)
            with pytest.raises(KeyboardInterrupt):
                handler(signal.SIGINT, None)
        with _int.noted():  # a new block starts afresh: its first SIGINT raises
            with pytest.raises(KeyboardInterrupt):
                signal.getsignal(signal.SIGINT)(signal.SIGINT, None)

    # A SIGINT that lands inside a ctypes callback (llvmlite's object-cache hook while numba
    # compiles): Python drops the exception there and used to print its traceback.
    _IN_CALLBACK = (
        "import ctypes, os, signal, sys, time\n"
        "from lyapforce.runtime import interrupt\n"
        "CB = ctypes.CFUNCTYPE(None)\n"
        "def hit():\n"
        "    os.kill(os.getpid(), signal.SIGINT)\n"
        "    t = time.monotonic()\n"
        "    while time.monotonic() - t < 0.2: pass\n"
        "def other():\n"
        "    raise ValueError('not an interrupt')\n"
        "before = sys.unraisablehook\n"
        "with interrupt.noted():\n"
        "    CB(hit)()\n"
        "    print('after the callback', interrupt.requested())\n"
        "    CB(other)()\n"
        "print('hook put back', sys.unraisablehook is before)\n"
    )

    def test_an_interrupt_dropped_in_a_callback_is_noted_and_not_printed(self) -> None:
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        r = subprocess.run([sys.executable, "-c", self._IN_CALLBACK], capture_output=True, text=True,
                           env=env, cwd=ROOT, timeout=60)
        assert r.returncode == 0, r.stderr
        assert r.stdout.splitlines() == ["after the callback True", "hook put back True"]
        assert "KeyboardInterrupt" not in r.stderr  # the noted interrupt is quiet …
        assert "ValueError: not an interrupt" in r.stderr  # … any other exception still shows

    def test_the_quiet_hooks_chain_through_another_librarys_hook_once(self) -> None:
        """Our hook, then a library's hook that calls the one before it, then ``noted()``'s: an
        unraisable ValueError goes down the chain once (each quiet hook remembers its own
        predecessor; one shared slot made the chain loop), and the block puts the library's
        hook back."""
        import gc

        from lyapforce.runtime import interrupt as _int

        got: list[str] = []
        lib_calls: list[int] = []

        class Boom:
            def __del__(self) -> None:
                raise ValueError("from a finaliser")

        saved = sys.unraisablehook
        try:
            sys.unraisablehook = lambda u: got.append(type(u.exc_value).__name__)
            assert _int._install_quiet_hook() is not None
            before_lib = sys.unraisablehook

            def lib(u: object) -> None:
                lib_calls.append(1)
                before_lib(u)

            sys.unraisablehook = lib
            with _int.noted():
                assert sys.unraisablehook is not lib  # a quiet hook in front of the library's
                Boom()
                gc.collect()
            assert sys.unraisablehook is lib
        finally:
            sys.unraisablehook = saved
        assert got == ["ValueError"] and lib_calls == [1]

    def test_without_the_note_python_prints_the_dropped_interrupt(self) -> None:
        """The other side: outside :func:`noted` the callback's interrupt is printed as before
        (so the test above sees the hook's effect, not a Python that never prints)."""
        src = self._IN_CALLBACK.replace("with interrupt.noted():", "if True:")
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        r = subprocess.run([sys.executable, "-c", src], capture_output=True, text=True, env=env,
                           cwd=ROOT, timeout=60)
        assert "KeyboardInterrupt" in r.stderr, r.stderr

    def test_keyboard_interrupt_is_one_line_and_exit_130(self) -> None:
        def body() -> None:
            raise KeyboardInterrupt

        r = runner.invoke(_app_with(body), ["run"])
        assert r.exit_code == INTERRUPTED == 130
        assert r.stderr == "error: interrupted.\n"

    def test_deferred_sigint_is_raised_after_the_block(self) -> None:
        from lyapforce.simulation.campaign import _sigint_deferred

        reached_end = False
        with pytest.raises(KeyboardInterrupt):
            with _sigint_deferred():
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.05)
                reached_end = True  # the block was not cut short
        assert reached_end
        # and, for a shutdown, swallowed:
        with _sigint_deferred(reraise=False):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)

    @staticmethod
    def _interrupt_campaign(extra: list[str], wait_children: int,
                            gap: float | None = None) -> tuple[int, float, str, list[int]]:
        return TestInterrupts._interrupt(
            ["campaign", "--runs", "100000", "--duration", "0.01", "--quiet", *GAINS, *extra], wait_children,
            gap,
        )

    @staticmethod
    def _interrupt(args: list[str], wait_children: int,
                   gap: float | None = None) -> tuple[int, float, str, list[int]]:
        """Start ``lyapforce ARGS``, Ctrl-C its process group once it works; (rc, s to exit, stderr, left).

        With ``gap``, a second Ctrl-C follows the first after ``gap`` s (a double press)."""
        import psutil

        env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")
        cmd = [sys.executable, "-m", "lyapforce", *args]
        p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
                             env=env, cwd=ROOT)
        pg = os.getpgid(p.pid)
        try:
            proc = psutil.Process(p.pid)
            t0 = time.time()
            # "Started working": its workers exist (cluster) or it has run for a while (in-process).
            while time.time() - t0 < 150:
                if p.poll() is not None:
                    break
                if wait_children and len(proc.children(recursive=True)) >= wait_children:
                    time.sleep(2.0)
                    break
                if not wait_children and time.time() - t0 > 20:
                    break
                time.sleep(0.2)
            assert p.poll() is None, p.stderr.read().decode()
            os.killpg(pg, signal.SIGINT)  # what a terminal's Ctrl-C does: the whole group
            t1 = time.time()
            if gap is not None:
                time.sleep(gap)
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(pg, signal.SIGINT)
            _, err = p.communicate(timeout=30)
            took = time.time() - t1
            time.sleep(0.3)
            left = [q.pid for q in psutil.process_iter(["pid"]) if _pgid(q.pid) == pg
                    and q.status() != psutil.STATUS_ZOMBIE]
            return p.returncode, took, err.decode(), left
        finally:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(pg, signal.SIGKILL)

    @pytest.mark.slow
    def test_ctrl_c_stops_a_process_pool_campaign_and_leaves_nothing(self) -> None:
        # The default executor with workers: a pool of 2 local processes (they ignore SIGINT;
        # the parent cancels the queue and terminates them).
        rc, took, err, left = self._interrupt_campaign(["--workers", "2"], wait_children=2)
        assert rc == 130, err
        assert err == "error: interrupted.\n"
        assert took < 2.5, took  # 2 s, plus the test's own polling
        assert left == []

    def test_an_interrupt_inside_a_compiled_kernel_is_an_interrupt(self) -> None:
        # numba calls back into Python (to unpickle cached code or build an exception); a
        # SIGINT there surfaces as SystemError caused by KeyboardInterrupt (seen in CI).
        from lyapforce.errors import interrupted
        from lyapforce.simulation import fastsim as _fastsim

        def kernel() -> None:
            try:
                raise KeyboardInterrupt
            except KeyboardInterrupt as k:
                raise SystemError("returned a result with an exception set") from k

        with pytest.raises(KeyboardInterrupt):
            _fastsim._call(kernel)
        with pytest.raises(SystemError):  # a SystemError of another cause is not hidden
            _fastsim._call(lambda: (_ for _ in ()).throw(SystemError("other")))
        assert not interrupted(SystemError("other"))

    def test_the_cli_reports_a_wrapped_interrupt_as_interrupted(self) -> None:
        import typer
        from typer.testing import CliRunner

        from lyapforce.cli._common import guarded

        @guarded
        def body() -> None:
            try:
                raise KeyboardInterrupt
            except KeyboardInterrupt as k:
                raise SystemError("wrapped") from k

        app = typer.Typer()
        app.command()(body)
        res = CliRunner().invoke(app, [])
        assert res.exit_code == 130
        assert "error: interrupted." in res.output

    @pytest.mark.slow
    def test_ctrl_c_stops_a_proof_over_branches_and_leaves_nothing(self) -> None:
        # bounds --proof on the worst case proves the branches in forked processes (they
        # ignore SIGINT; the parent ends them): the default UR5 box runs for its whole budget.
        rc, took, err, left = self._interrupt(["bounds", "--robot", "ur5", "--proof", "--quiet"], wait_children=2)
        assert rc == 130, err
        assert err.strip().endswith("error: interrupted."), err
        assert took < 5.0, took
        assert left == []

    # A command that takes a Ctrl-C, with a second one sent at a chosen point of the ending.
    _DOUBLE = (
        "import os, signal, sys, time, typer\n"
        "import lyapforce.cli as cli\n"
        "from lyapforce.cli import app, main\n"
        "from lyapforce.cli._common import guarded\n"
        "def again():\n"
        "    os.kill(os.getpid(), signal.SIGINT); time.sleep(0.05)\n"
        "@app.command('boom')\n"
        "@guarded\n"
        "def boom():\n"
        "    os.kill(os.getpid(), signal.SIGINT); time.sleep(5)\n"
        "real_end, real_echo = cli._end_helpers, typer.echo\n"
        "def end(timeout=0.5):\n"
        "    if WHERE == 'helpers': again()\n"
        "    real_end(timeout)\n"
        "def echo(*a, **k):\n"
        "    if WHERE == 'line': again()\n"
        "    real_echo(*a, **k)\n"
        "cli._end_helpers, typer.echo = end, echo\n"
        "sys.argv = ['lyapforce', 'boom']\n"
        "main()\n"
    )

    @pytest.mark.parametrize("where", ["line", "helpers"])
    def test_a_second_ctrl_c_while_ending_is_ignored(self, where: str) -> None:
        env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")
        r = subprocess.run([sys.executable, "-c", f"WHERE = {where!r}\n" + self._DOUBLE], capture_output=True,
                           text=True, env=env, cwd=ROOT, timeout=60)
        assert r.returncode == 130, r.stderr
        assert r.stderr == "error: interrupted.\n"

    @pytest.mark.slow
    @pytest.mark.parametrize("gap", [0.005, 0.01, 0.02], ids=["5ms", "10ms", "20ms"])
    def test_double_ctrl_c_stops_a_campaign_with_one_line(self, gap: float) -> None:
        rc, took, err, left = self._interrupt_campaign(["--workers", "2"], wait_children=2, gap=gap)
        assert rc == 130, err
        assert err == "error: interrupted.\n"  # no traceback
        assert left == []

    @pytest.mark.slow
    def test_ctrl_c_stops_an_in_process_campaign(self) -> None:
        rc, took, err, left = self._interrupt_campaign(["--workers", "0"], wait_children=0)
        assert rc == 130, err
        assert err == "error: interrupted.\n"
        assert took < 2.5, took
        assert left == []


def _pgid(pid: int) -> int | None:
    try:
        return os.getpgid(pid)
    except (ProcessLookupError, PermissionError):
        return None


# ------------------------------------------------------------------ 3, 4: the strict loader
def _write(tmp_path: Path, text: str | bytes, name: str = "p.toml") -> Path:
    p = tmp_path / name
    if isinstance(text, bytes):
        p.write_bytes(text)
    else:
        p.write_text(text, encoding="utf-8")
    return p


BOUNDS = "[bounds]\nlambda_max = 30.0\nphi = 10.0\n"
BAD_FILES = {
    "not-utf8": (b"name = \"\xff\xfe\"\n" + BOUNDS.encode(), "problem", "not UTF-8"),
    "deep-tables": ("x = " + "[" * 600 + "]" * 600 + "\n" + BOUNDS, "problem", "nest"),
    # 300 parts: refused before parsing (issue 25); 20 (under the 32-part cap): by the nesting rule
    "deep-dotted": ("[" + ".".join(["a"] * 300) + "]\n" + BOUNDS, "problem", "dotted key of more than 32 parts"),
    "deep-dotted-20": ("[" + ".".join(["a"] * 20) + "]\n" + BOUNDS, "problem", "nested"),
    "int-beyond-float": ("[bounds]\nlambda_max = " + "9" * 400 + "\nphi = 1.0\n", "bounds.lambda_max",
                         "finite"),
    "bounds-without-phi": ("[bounds]\nlambda_max = 30.0\n", "bounds.phi", r"missing key phi in \[bounds\]"),
    "partial-gains": (BOUNDS + "[gains]\nkp = 2000.0\nkf = 1.0\n", "gains.kd", r"kd, ki in \[gains\]"),
    "lock-is-a-number": (BOUNDS + "[robot]\nname = \"ur5\"\nlock = 5\n", "robot.lock", "list of names"),
    "lock-values-text": (BOUNDS + "[robot]\nlock_values = \"\"\n", "robot.lock_values", "list of numbers"),
    "lock-values-table": (BOUNDS + "[robot]\nlock_values = {a = 1}\n", "robot.lock_values", "list of numbers"),
    "frame-numbers": (BOUNDS + "[robot]\nframe = [1, 2]\n", "robot.frame", "text"),
    "frame-empty-list": (BOUNDS + "[robot]\nframe = []\n", "robot.frame", "text"),
    "frame-empty": (BOUNDS + "[robot]\nframe = \"\"\n", "robot.frame", "empty"),
    "bool-number": ("[bounds]\nlambda_max = 30.0\nphi = 10.0\nlambda_min = true\n", "bounds.lambda_min",
                    "expected a number"),
    "quoted-number": (BOUNDS + "[gains]\nkp = 1.0\nkd = 1.0\nki = 1.0\nkf = \"1e3\"\n", "gains.kf",
                      "without quotes"),
    "name-not-text": ("name = 5\n" + BOUNDS, "name", "text"),
    "branch-not-text": (BOUNDS + "[robot]\n[workspace]\nbranch = 3\n", "workspace.branch", "text"),
    "normal-short": (BOUNDS + "[environment]\nnormal = [0, 1]\n", "environment.normal", "three numbers"),
    "normal-text": (BOUNDS + "[environment]\nnormal = [0, 0, \"1\"]\n", "environment.normal", "number"),
    "limit-text": (BOUNDS + "[limits]\nkp = [\"1\", 2]\n", "limits.kp.min", "number"),
    "table-is-value": ("bounds = 3\n", "bounds", "table"),
    "unknown-key": (BOUNDS + "[task]\nforc = 3\n", "task.forc", "unknown key"),
    "huge-value": ("[bounds]\nlambda_max = 1e300\nphi = 1.0\n", "bounds.lambda_max", "out of range"),
}


class TestStrictLoader:
    @pytest.mark.parametrize("case", sorted(BAD_FILES), ids=sorted(BAD_FILES))
    def test_bad_file_names_field_and_file(self, tmp_path: Path, case: str) -> None:
        text, field, what = BAD_FILES[case]
        path = _write(tmp_path, text)
        with pytest.raises(SpecError, match=what) as info:
            load_problem(path)
        assert info.value.field == field or info.value.field.startswith(field + "[")
        assert str(path) in str(info.value)

    @pytest.mark.parametrize("case", ["not-utf8", "deep-tables", "partial-gains", "frame-numbers"])
    def test_cli_exit_2_one_line(self, tmp_path: Path, case: str) -> None:
        path = _write(tmp_path, BAD_FILES[case][0])
        r = runner.invoke(app, ["validate", str(path)])
        assert r.exit_code == 2, r.output
        assert r.exception is None or isinstance(r.exception, SystemExit)
        lines = r.stderr.splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: ") and str(path) in lines[0]

    @pytest.mark.parametrize("robot, field, what", [
        ('name = "urdf"\nurdf = "/dev/zero"\n', "robot.frame", "needs the name of its operational frame"),
        ('name = "urdf"\nurdf = "/dev/zero"\nframe = "tool0"\n', "robot.urdf", "not a regular file"),
        ('name = "urdf"\nurdf = "/nonexistent/arm.urdf"\nframe = "tool0"\n', "robot.urdf", "not found"),
        ('name = "panda"\nlock = ["panda_joint1"]\n', "robot.lock", "fixes its own locked joints"),
        ('name = "ur5"\nlock = ["a", "b"]\nlock_values = [0.0, 0.0]\n', "robot.lock_values", "three"),
        ('name = "point"\nframe = "tool0"\n', "robot.frame", "only frame is 'tool'"),
    ], ids=["urdf-no-frame", "urdf-device", "urdf-missing", "builtin-lock", "ur5-two-values", "point-frame"])
    def test_validate_refuses_what_the_commands_refuse(self, tmp_path: Path, robot: str, field: str,
                                                       what: str) -> None:
        path = _write(tmp_path, BOUNDS + "[robot]\n" + robot)
        with pytest.raises(SpecError, match=what) as info:
            load_problem(path)
        assert info.value.field == field
        r = runner.invoke(app, ["validate", str(path)])
        assert r.exit_code == 2 and r.stderr.startswith(f"error: {field}:"), r.output

    @pytest.mark.parametrize("kind", ["folder", "device", "fifo"])
    def test_a_problem_file_that_is_not_a_file_is_named_as_such(self, tmp_path: Path, kind: str) -> None:
        path, what = _special_paths(tmp_path)[kind]
        with watchdog(20), pytest.raises(SpecError, match=what) as info:  # a FIFO is never opened
            load_problem(path)
        assert "not found" not in str(info.value) and str(path) in str(info.value)

    @pytest.mark.parametrize("args", [["report", "--out", "/dev/null/x"], ["tune", "--report", "/dev/null/x/y"],
                                      ["simulate", "--plot", "/dev/null/x.png"]], ids=["out", "report", "plot"])
    def test_an_output_under_a_file_says_it_is_not_a_folder(self, args: list[str]) -> None:
        r = runner.invoke(app, args)
        assert r.exit_code == 2, r.output
        assert "'/dev/null' is not a folder" in r.stderr and "writable" not in r.stderr

    def test_file_size_limit(self, tmp_path: Path) -> None:
        path = _write(tmp_path, BOUNDS + "#" * (MAX_FILE_BYTES + 1) + "\n")
        with pytest.raises(SpecError, match="larger than"):
            load_problem(path)

    @pytest.mark.parametrize("value", [True, "1.0", None, [1.0]], ids=["bool", "text", "none", "list"])
    def test_dataclasses_take_exact_types(self, value: object) -> None:
        with pytest.raises(SpecError, match="gains.kp"):
            Gains(kp=value, kd=1.0, kf=1.0, ki=1.0)  # type: ignore[arg-type]

    def test_text_fields_refuse_non_text(self) -> None:
        with pytest.raises(SpecError, match="bounds.source"):
            PlantBounds(lambda_max=1.0, phi=1.0, source=3)  # type: ignore[arg-type]
        with pytest.raises(SpecError, match="robot.lock"):
            RobotSpec(lock=5)  # type: ignore[arg-type]

    def test_valid_examples_still_load(self) -> None:
        for path in sorted((ROOT / "examples").glob("*.toml")):
            assert load_problem(path).name


# ------------------------------------------------------------------ URDF inputs
URDF_ARGS = ["--frame", "tool0", "--lock", "", "--workspace", "0.3:0.5,-0.1:0.1,0.1:0.2"]


def _special_paths(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    """A folder, a device and a named pipe, with what the message should call them."""
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    folder = tmp_path / "folder.toml"
    folder.mkdir()
    return {"folder": (folder, "is a folder"), "device": (Path("/dev/zero"), "not a regular file"),
            "fifo": (fifo, "not a regular file")}


class TestUrdfInput:
    def test_parser_lines_go_into_the_one_error_line(self) -> None:
        r = _cli("bounds", "--urdf", "/etc/passwd", *URDF_ARGS, timeout=60)
        assert r.returncode == 2, r.stderr
        lines = r.stderr.splitlines()
        assert len(lines) == 1, r.stderr  # urdfdom's own lines are not printed before ours
        assert lines[0].startswith("error: ") and "/etc/passwd" in lines[0]
        assert "the URDF parser said: " in lines[0] and "XML_ERROR" in lines[0]

    def test_parser_output_is_held_and_truncated(self, capfd: pytest.CaptureFixture[str]) -> None:
        from lyapforce.errors import RobotModelError
        from lyapforce.plant.robots import PARSER_SAYS_MAX, load_urdf

        with pytest.raises(RobotModelError, match="the URDF parser said") as info:
            load_urdf("/etc/passwd", "tool0")
        assert capfd.readouterr().err == ""  # nothing reached file descriptor 2
        said = str(info.value).split("the URDF parser said: ", 1)[1]
        assert "\n" not in said and len(said) <= PARSER_SAYS_MAX + 2
        os.write(2, b"after\n")  # and file descriptor 2 is ours again
        assert capfd.readouterr().err == "after\n"

    @pytest.mark.parametrize("kind", ["folder", "device", "fifo"])
    def test_a_urdf_that_is_not_a_file_is_named_as_such(self, tmp_path: Path, kind: str) -> None:
        path, what = _special_paths(tmp_path)[kind]
        with watchdog(20):  # a FIFO must not be opened (it would block)
            r = runner.invoke(app, ["bounds", "--urdf", str(path), *URDF_ARGS])
        assert r.exit_code == 2, r.output
        assert what in r.stderr and "not found" not in r.stderr and str(path) in r.stderr


# ------------------------------------------------------------------ 5: normals, scaled first
class TestNormals:
    @pytest.mark.parametrize("v, expect", [([0, 0, -1e200], (0.0, 0.0, -1.0)), ([0, 0, 1e-200], (0.0, 0.0, 1.0)),
                                           ([3e-300, 4e-300, 0], (0.6, 0.8, 0.0)),
                                           ([-1e308, 1e308, 0], (-math.sqrt(0.5), math.sqrt(0.5), 0.0))],
                             ids=["overflow", "underflow", "tiny-345", "huge-diag"])
    def test_extreme_sizes_keep_the_direction(self, v: list[float], expect: tuple[float, ...]) -> None:
        n = Environment(normal=v).normal
        np.testing.assert_allclose(n, expect, rtol=0, atol=1e-15)

    def test_against_numpy_at_random_vectors(self, rng: np.random.Generator) -> None:
        for _ in range(200):
            v = rng.normal(size=3) * 10.0 ** rng.uniform(-5, 5)
            n = np.array(unit_vector("n", list(v)))
            assert abs(np.linalg.norm(n) - 1.0) < 1e-15 * 4  # unit length, residual
            np.testing.assert_allclose(n, v / np.linalg.norm(v), rtol=0, atol=1e-15)

    def test_zero_refused(self) -> None:
        with pytest.raises(SpecError, match="non-zero"):
            Environment(normal=[0.0, 0.0, 0.0])
        with pytest.raises(SpecError, match="non-zero"):
            Environment(normal=[0.0, -0.0, 0.0])


# ------------------------------------------------------------------ 4: lenient flags
class TestFlags:
    @pytest.mark.parametrize("cmd", [["bounds"], ["simulate"], ["campaign"]], ids=["bounds", "simulate", "campaign"])
    def test_negative_seed_refused_at_parse(self, cmd: list[str]) -> None:
        r = runner.invoke(app, [*cmd, "--seed", "-1"])
        assert r.exit_code == 2
        assert "--seed" in r.output

    def test_empty_lock_values_items_refused(self) -> None:
        r = runner.invoke(app, ["bounds", "--lock-values", ",,,"])
        assert r.exit_code == 2
        assert r.stderr.startswith("error: --lock-values:")

    def test_huge_samples_refused_with_estimate_and_flag(self) -> None:
        r = runner.invoke(app, ["bounds", "--samples", "100000000000000000000"])
        assert r.exit_code == 2
        assert "--samples" in r.stderr and "--force" in r.stderr and "years" in r.stderr


# ------------------------------------------------------------------ wording of messages
BOUNDS_FLAGS = ["--lambda-max", "31.6", "--phi", "16.7"]


class TestWording:
    @pytest.mark.parametrize("args, flag", [
        (["check", "--kp", "-1", "--kd", "200", "--kf", "1", "--ki", "5", *BOUNDS_FLAGS], "--kp"),
        (["check", *GAINS, "--lambda-max", "0", "--phi", "16.7"], "--lambda-max"),
        (["simulate", *GAINS, "--duration", "0"], "--duration"),
        (["simulate", str(ROOT / "examples" / "point_mass.toml"), "--duration", "0"], "--duration"),
        (["bounds", "--payload", "-1"], "--payload"),
    ], ids=["kp", "lambda-max", "duration", "duration-over-a-file", "payload"])
    def test_an_error_in_a_flag_names_the_flag(self, args: list[str], flag: str) -> None:
        r = runner.invoke(app, args)
        assert r.exit_code == 2, r.output
        assert r.stderr.splitlines()[-1].startswith(f"error: {flag}: "), r.stderr  # after any note

    def test_an_error_in_the_file_names_the_field(self, tmp_path: Path) -> None:
        text = (ROOT / "examples" / "point_mass.toml").read_text(encoding="utf-8")
        path = _write(tmp_path, text + "\n[simulation]\nduration = 0.0\n")
        r = runner.invoke(app, ["simulate", str(path), "--kp", "2000"])  # a flag, but not the culprit
        assert r.exit_code == 2, r.output
        last = r.stderr.splitlines()[-1]
        assert last.startswith("error: simulation.duration: ") and str(path) in last

    def test_the_mapping_names_real_flags(self) -> None:
        from lyapforce.cli._common import FLAG_FIELDS

        cmd = typer.main.get_command(app)
        params = {p.name for c in cmd.commands.values() for p in c.params}
        assert set(FLAG_FIELDS.values()) <= params  # a renamed flag cannot leave a stale entry

    @pytest.mark.parametrize("value, text", [
        (True, "true (a boolean)"), (False, "false (a boolean)"), (5, "5 (an integer)"),
        (1.5, "1.5 (a number)"), ("", "'' (text)"), ("1e3", "'1e3' (text)"), ([1, 2], "[1, 2] (a list)"),
        ({"a": 1}, '{"a": 1} (a table)'), (None, "nothing"),
    ], ids=["true", "false", "int", "float", "empty-text", "text", "list", "table", "none"])
    def test_got_in_plain_words(self, value: object, text: str) -> None:
        from lyapforce.spec import got

        assert got(value) == text

    @pytest.mark.parametrize("toml, field, text", [
        (BOUNDS.replace("phi = 10.0", "phi = 10.0\nlambda_min = true"), "bounds.lambda_min", "got true (a boolean)"),
        (BOUNDS + '[robot]\nframe = 5\n', "robot.frame", "got 5 (an integer)"),
        (BOUNDS + '[gains]\nkp = 1.0\nkd = 1.0\nki = 1.0\nkf = ""\n', "gains.kf", "got '' (text)"),
    ], ids=["bool", "int", "empty-text"])
    def test_loader_says_what_it_got_in_plain_words(self, tmp_path: Path, toml: str, field: str,
                                                    text: str) -> None:
        with pytest.raises(SpecError, match=re.escape(text)) as info:
            load_problem(_write(tmp_path, toml))
        assert info.value.field == field
        assert "bool True" not in str(info.value) and "int 5" not in str(info.value)

    def test_long_values_are_cut_in_messages(self, tmp_path: Path) -> None:
        from lyapforce.spec import SHOWN_MAX, shown

        assert len(shown(10**399)) < SHOWN_MAX + 20 and "400 characters" in shown(10**399)
        assert shown("x" * (SHOWN_MAX - 2)) == "'" + "x" * (SHOWN_MAX - 2) + "'"  # at the limit: whole
        assert "characters" in shown("x" * (SHOWN_MAX - 1))  # one more: cut
        path = _write(tmp_path, "[bounds]\nlambda_max = " + "9" * 400 + "\nphi = 1.0\n")
        with pytest.raises(SpecError) as info:
            load_problem(path)
        assert "9" * 100 not in str(info.value) and "400 characters" in str(info.value)
        path = _write(tmp_path, BOUNDS + "[robot]\nname = \"" + "r" * 5000 + "\"\n")
        with pytest.raises(SpecError, match="robot.name") as info:
            load_problem(path)
        assert len(str(info.value)) < 400

    def test_a_urdf_without_joints_names_the_flag_and_lists_nothing(self, tmp_path: Path) -> None:
        urdf = tmp_path / "tiny.urdf"
        urdf.write_text('<?xml version="1.0"?>\n<robot name="tiny"><link name="base"/></robot>\n')
        r = runner.invoke(app, ["bounds", "--urdf", str(urdf), "--frame", "base", "--lock", "",
                                "--workspace", "0.3:0.5,-0.1:0.1,0.1:0.2"])
        assert r.exit_code == 2, r.output
        assert r.stderr.startswith("error: --urdf: ") and "0 movable joint" in r.stderr
        assert ": ;" not in r.stderr and "()" not in r.stderr

    def test_repair_of_a_huge_gain_does_not_blame_a_limit_never_given(self) -> None:
        r = runner.invoke(app, ["repair", "--kp", "1e15", "--kd", "1", "--kf", "1", "--ki", "1", *BOUNDS_FLAGS])
        assert "limits.kp.max" not in r.output and "1e+18" not in r.output
        assert r.exit_code in (0, 2), r.output


# ------------------------------------------------------------------ 6: scheduler addresses
@contextlib.contextmanager
def _server(reply: bytes | None):
    """A TCP server on localhost that sends ``reply`` on connect (None: stays silent)."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(4)
    stop = threading.Event()
    conns: list[socket.socket] = []

    def serve() -> None:
        srv.settimeout(0.1)
        while not stop.is_set():
            try:
                c, _ = srv.accept()
            except OSError:
                continue
            conns.append(c)
            if reply is not None:
                with contextlib.suppress(OSError):
                    c.sendall(reply)

    t = threading.Thread(target=serve, daemon=True)
    t.start()
    try:
        yield srv.getsockname()[1]
    finally:
        stop.set()
        t.join(2)
        for c in conns:
            c.close()
        srv.close()


class TestScheduler:
    @pytest.mark.parametrize("address", ["tls://127.0.0.1:8786", "ucx://127.0.0.1:8786", "inproc://x",
                                         "127.0.0.1", "tcp://:8786", "tcp://h:99999", "tcp://h:abc", ""],
                             ids=["tls", "ucx", "inproc", "no-port", "no-host", "port-range", "port-text",
                                  "empty"])
    def test_bad_addresses_refused_before_connecting(self, address: str) -> None:
        from lyapforce.simulation.campaign import scheduler_address

        with pytest.raises(SpecError, match="--scheduler"):
            scheduler_address(address)

    def test_cli_refuses_a_tls_address_before_choosing_gains(self) -> None:
        t0 = time.perf_counter()
        r = runner.invoke(app, ["campaign", "--scheduler", "tls://127.0.0.1:8786"])
        assert r.exit_code == 2 and r.stderr.startswith("error: --scheduler: the tls:// protocol")
        assert time.perf_counter() - t0 < 10.0

    def test_plain_host_port_is_tcp(self) -> None:
        from lyapforce.simulation.campaign import scheduler_address

        assert scheduler_address("localhost:8786") == ("tcp://localhost:8786", "localhost", 8786)

    def test_silent_peer_times_out(self) -> None:
        from lyapforce.simulation.campaign import DaskSession

        with _server(None) as port:
            t0 = time.perf_counter()
            with pytest.raises(SimulationError, match="did not answer within 0.5 s"):
                DaskSession(f"tcp://127.0.0.1:{port}", 0, connect_timeout=0.5).__enter__()
            assert time.perf_counter() - t0 < 3.0

    @pytest.mark.parametrize("reply", [b"HTTP/1.1 400 Bad Request\r\n\r\n", b"\xff" * 8, b"\x00" * 8],
                             ids=["http", "huge-length", "zero-length"])
    def test_non_dask_service_refused_without_allocating(self, reply: bytes) -> None:
        from lyapforce.simulation.campaign import DaskSession

        with _server(reply) as port:
            with pytest.raises(SimulationError, match="does not speak the Dask protocol"):
                DaskSession(f"tcp://127.0.0.1:{port}", 0, connect_timeout=2.0).__enter__()

    def test_closed_port(self) -> None:
        from lyapforce.simulation.campaign import DaskSession

        with _server(None) as port:
            pass  # closed again: nothing listens there now
        with pytest.raises(SimulationError, match="cannot reach"):
            DaskSession(f"tcp://127.0.0.1:{port}", 0, connect_timeout=1.0).__enter__()


# ------------------------------------------------------------------ 7: work caps
class TestCaps:
    def test_tiny_sample_period_refused_before_any_work(self) -> None:
        from lyapforce.simulation.simulate import simulate

        t0 = time.perf_counter()
        with pytest.raises(WorkLimitError, match="--force") as info:
            simulate(default_problem(), Gains(2000.0, 200.0, 1.0, 5.0), sample_period=1e-9)
        assert time.perf_counter() - t0 < 2.0
        assert "5e+09 integration steps" in str(info.value)

    def test_long_duration_refused(self) -> None:
        with pytest.raises(WorkLimitError, match="days|years"):
            check_simulation(1e9, 1e-3)

    def test_a_refusal_gives_the_time_of_both_loops(self) -> None:
        """The estimate names the Python loop's time and the compiled core's (the C core runs the
        default run at hundreds of times real time: one figure at the Python loop's rate alone
        overstated the wait 40-fold)."""
        from lyapforce.runtime.limits import COMPILED_STEPS_PER_SECOND, STEPS_PER_SECOND

        with pytest.raises(WorkLimitError) as info:
            check_simulation(3000.0, 1e-3)
        text = str(info.value)
        python_min = 3e6 / STEPS_PER_SECOND / 60
        compiled_s = 3e6 / COMPILED_STEPS_PER_SECOND
        assert f"{python_min:.3g} min on one core with the Python loop, at most {compiled_s:.3g} s with the " \
               "compiled core" in text

    def test_caps_are_limits_on_both_sides(self) -> None:
        assert check_simulation(1000.0, 1e-3).steps == 1_000_000  # at the cap: allowed
        with pytest.raises(WorkLimitError):
            check_simulation(1000.001, 1e-3)
        check_campaign(MAX_CAMPAIGN_RUNS, 10)
        with pytest.raises(WorkLimitError, match="--runs"):
            check_campaign(MAX_CAMPAIGN_RUNS + 1, 10)
        with pytest.raises(WorkLimitError):
            check_campaign(10**23, 5000)
        with pytest.raises(WorkLimitError):
            check_samples(10**7)

    def test_override_is_scoped(self) -> None:
        # just above the step cap (and far below any machine's memory)
        with allow_large_work():
            assert check_simulation(1001.0, 1e-3).steps == 1_001_000
        with pytest.raises(WorkLimitError):
            check_simulation(1001.0, 1e-3)

    def test_force_does_not_lift_the_memory_limit(self, monkeypatch: pytest.MonkeyPatch) -> None:
        import lyapforce.runtime.limits as limits

        monkeypatch.setattr(limits, "physical_memory", lambda: 1e9)  # a 1 GB machine
        with allow_large_work():
            n = int(1e9 / limits.BYTES_PER_CAMPAIGN_RUN)
            assert check_campaign(n, 10).memory_bytes <= 1e9  # at the limit: allowed
            with pytest.raises(WorkLimitError, match="memory.*--force does not lift") as info:
                check_campaign(n + 1, 10)
            assert info.value.field == "--runs" and "1 GB" in str(info.value)
            with pytest.raises(WorkLimitError, match="memory"):
                check_simulation(1e9, 1e-3)

    def test_forced_runaway_campaign_refused_at_once(self) -> None:
        t0 = time.perf_counter()
        r = runner.invoke(app, ["--force", "campaign", "--runs", "1" + "0" * 23])
        assert r.exit_code == 2, r.output
        assert r.stderr.startswith("error: --runs:") and "memory" in r.stderr
        assert len(r.stderr.splitlines()) == 1 and time.perf_counter() - t0 < 10.0

    def test_workers_cap_on_both_sides(self) -> None:
        from lyapforce.runtime.limits import (
            HARD_WORKERS_PER_CPU,
            WORKERS_PER_CPU,
            check_workers,
            cpu_count,
        )

        cap, hard = WORKERS_PER_CPU * cpu_count(), HARD_WORKERS_PER_CPU * cpu_count()
        assert check_workers(cap) == cap
        assert check_workers(cap, runs=3) == min(cap, 3)  # no more processes than runs
        assert check_workers(0, runs=3) == 0
        with pytest.raises(WorkLimitError, match=f"on {cpu_count()} CPU.*--force") as info:
            check_workers(cap + 1)
        assert info.value.field == "--workers"
        with allow_large_work():
            assert check_workers(hard) == hard
            with pytest.raises(WorkLimitError, match=f"--force allows at most {hard}") as info:
                check_workers(hard + 1)
            assert f"{hard + 1} worker processes" in str(info.value)  # the number as given, not 1e+04

    @pytest.mark.parametrize("force", [[], ["--force"]], ids=["plain", "forced"])
    def test_fork_bomb_refused_before_choosing_gains(self, force: list[str]) -> None:
        t0 = time.perf_counter()
        r = runner.invoke(app, [*force, "campaign", "--runs", "3", "--workers", "100000"])
        assert r.exit_code == 2, r.output
        assert r.stderr.startswith("error: --workers:") and "CPU" in r.stderr
        assert time.perf_counter() - t0 < 10.0

    def test_pool_is_no_larger_than_the_runs(self, monkeypatch: pytest.MonkeyPatch) -> None:
        import lyapforce.simulation.campaign as campaign
        from lyapforce.runtime.limits import WORKERS_PER_CPU, cpu_count
        from lyapforce.simulation.campaign import run_campaign

        started: list[int] = []

        def pool(problem, gains, samples, kwargs, workers, bar, results):  # noqa: ANN001
            started.append(workers)  # the pool's size, instead of forking it
            return "processes", workers

        monkeypatch.setattr(campaign, "_run_pool", pool)
        asked = min(4, WORKERS_PER_CPU * cpu_count())
        res = run_campaign(default_problem(), Gains(2000.0, 200.0, 1.0, 5.0), runs=2, workers=asked,
                           duration=0.01)
        assert started == [2] and res.workers == 2
        with pytest.raises(WorkLimitError, match="--workers"):
            run_campaign(default_problem(), Gains(2000.0, 200.0, 1.0, 5.0), runs=2, workers=100_000)

    def test_force_flag_lifts_the_cap(self) -> None:
        refused = runner.invoke(app, ["bounds", "--samples", "2000000", "--robot", "nosuch"])
        assert refused.exit_code == 2 and "--samples" in refused.stderr
        forced = runner.invoke(app, ["--force", "bounds", "--samples", "2000000", "--robot", "nosuch"])
        assert forced.exit_code == 2 and "--robot" in forced.stderr  # past the cap, to the next check
        again = runner.invoke(app, ["bounds", "--samples", "2000000", "--robot", "nosuch"])
        assert "--samples" in again.stderr  # not left lifted for the next command

    @pytest.mark.parametrize("args", [["simulate", "--sample-period", "1e-9"], ["simulate", "--duration", "1e9"],
                                      ["campaign", "--runs", str(10**23)],
                                      ["campaign", "--runs", "1000", "--duration", "1e5"]],
                             ids=["period", "duration", "runs", "runs-x-steps"])
    def test_cli_refuses_before_choosing_gains(self, args: list[str]) -> None:
        t0 = time.perf_counter()
        r = runner.invoke(app, args)  # no gains given: tuning would come next
        assert r.exit_code == 2, r.output
        assert "--force" in r.stderr and "steps" in r.stderr
        assert time.perf_counter() - t0 < 10.0

    def test_campaign_refuses_runaway_runs(self) -> None:
        from lyapforce.simulation.campaign import run_campaign

        with pytest.raises(WorkLimitError, match="runs"):
            run_campaign(default_problem(), Gains(2000.0, 200.0, 1.0, 5.0), runs=10**23, workers=0)


# ------------------------------------------------------------------ 8: atomic outputs
class TestAtomicOutput:
    def test_failure_of_either_file_keeps_the_old_pair(self, tmp_path: Path) -> None:
        html, pdf = tmp_path / "report.html", tmp_path / "report.pdf"
        html.write_text("old html")
        pdf.write_bytes(b"old pdf")

        def full_disk(p: Path) -> None:
            p.write_bytes(b"partial")
            raise OSError(28, "No space left on device")

        with pytest.raises(OutputError, match=r"report\.pdf.*No space left"):
            atomic_write_many({html: "new html", pdf: full_disk})
        assert html.read_text() == "old html" and pdf.read_bytes() == b"old pdf"
        assert sorted(p.name for p in tmp_path.iterdir()) == ["report.html", "report.pdf"]  # no temp left
        atomic_write_many({html: "new html", pdf: b"new pdf"})
        assert html.read_text() == "new html" and pdf.read_bytes() == b"new pdf"

    def test_a_failed_rename_puts_back_the_targets_already_replaced(self, tmp_path: Path,
                                                                      monkeypatch: pytest.MonkeyPatch) -> None:
        import lyapforce.runtime.io as io

        old = {"report.html": b"old html", "report.pdf": b"old pdf", "report.json": b"old json"}
        for name, data in old.items():
            (tmp_path / name).write_bytes(data)
        real_replace = os.replace

        def replace(src, dst):  # noqa: ANN001 - the last of the three renames fails
            if Path(dst).name == "report.json":
                raise OSError(1, "Operation not permitted")
            real_replace(src, dst)

        monkeypatch.setattr(io.os, "replace", replace)
        new = {tmp_path / name: b"new " + name.encode() for name in old}
        with pytest.raises(OutputError, match=r"report\.json.*not permitted"):
            atomic_write_many(new)
        monkeypatch.setattr(io.os, "replace", real_replace)
        assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == old  # and no temp or backup left
        # a target that did not exist before is removed again
        (tmp_path / "report.html").unlink()
        monkeypatch.setattr(io.os, "replace", replace)
        with pytest.raises(OutputError):
            atomic_write_many(new)
        monkeypatch.setattr(io.os, "replace", real_replace)
        assert sorted(p.name for p in tmp_path.iterdir()) == ["report.json", "report.pdf"]
        assert (tmp_path / "report.pdf").read_bytes() == b"old pdf"
        atomic_write_many(new)  # and the ordinary case still replaces all three
        assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == {p.name: d for p, d in new.items()}

    @staticmethod
    def _old_folder(folder: Path) -> dict[str, bytes]:
        folder.mkdir()
        (folder / "report.html").write_bytes(b"<p>old</p>")
        (folder / "report.pdf").write_bytes(b"%PDF old")
        return {"report.html": b"<p>old</p>", "report.pdf": b"%PDF old"}

    def test_report_json_is_part_of_the_unit(self, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
        import lyapforce.export.report_json
        import lyapforce.job
        import lyapforce.report
        from lyapforce.cli._shared import write_job_folder

        # cheap stand-ins for the renderers: the unit, not the rendering, is under test
        monkeypatch.setattr(lyapforce.report, "report_figures", lambda job: [])
        monkeypatch.setattr(lyapforce.report, "render_html", lambda job, figures: "<p>new</p>")
        monkeypatch.setattr(lyapforce.report, "render_pdf", lambda job, figures: b"%PDF new")
        import lyapforce.report.wording

        monkeypatch.setattr(lyapforce.report.wording, "first_block", lambda job: None)
        monkeypatch.setattr(lyapforce.export.report_json, "job_document", lambda job, answers=None: {"new": True})
        folder = tmp_path / "out"
        old = self._old_folder(folder)
        (folder / "report.json").mkdir()  # the third file cannot be written
        with pytest.raises(OutputError, match=r"report\.json.*is a folder"):
            write_job_folder(object(), folder)
        assert {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()} == old
        (folder / "report.json").rmdir()
        paths = write_job_folder(object(), folder)
        assert [p.name for p in paths] == ["report.html", "report.pdf", "report.json"]
        assert json.loads((folder / "report.json").read_text()) == {"new": True}
        assert (folder / "report.pdf").read_bytes() == b"%PDF new"

    def test_report_refuses_a_folder_named_report_json_before_work(self, tmp_path: Path) -> None:
        folder = tmp_path / "out"
        old = self._old_folder(folder)
        (folder / "report.json").mkdir()
        t0 = time.perf_counter()
        r = runner.invoke(app, ["report", "--out", str(folder)])
        assert r.exit_code == 2, r.output
        assert time.perf_counter() - t0 < 10
        assert r.stderr.startswith("error: --out:") and str(folder / "report.json") in r.stderr
        assert len(r.stderr.splitlines()) == 1
        assert {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()} == old

    def test_tune_refuses_an_immutable_report_json_before_work(self, tmp_path: Path) -> None:
        folder = tmp_path / "out"
        old = self._old_folder(folder)
        js = folder / "report.json"
        js.write_bytes(b"{}")
        if subprocess.run(["chattr", "+i", str(js)], capture_output=True).returncode != 0:
            js.chmod(0o444)  # no immutable flag here (not root, or not ext4): a read-only file
            if os.geteuid() == 0:
                pytest.skip("cannot protect a file from root here")
        try:
            r = runner.invoke(app, ["tune", "--report", str(folder)])
        finally:
            subprocess.run(["chattr", "-i", str(js)], capture_output=True)
            js.chmod(0o644)
        assert r.exit_code == 2, r.output
        assert r.stderr.startswith("error: --report:") and str(js) in r.stderr
        assert {p.name: p.read_bytes() for p in folder.iterdir()} == {**old, "report.json": b"{}"}

    def test_report_folder_message_names_the_three_files(self, tmp_path: Path) -> None:
        f = tmp_path / "file"
        f.write_text("x")
        r = runner.invoke(app, ["report", "--out", str(f)])
        assert r.exit_code == 2 and "report.html, report.pdf and report.json" in r.stderr

    def test_file_size_limit_keeps_the_old_file(self, tmp_path: Path) -> None:
        target = tmp_path / "report.html"
        target.write_text("old and good")
        code = (
            "import resource, sys\n"
            "from lyapforce.runtime.io import atomic_write, OutputError\n"
            "resource.setrlimit(resource.RLIMIT_FSIZE, (1000, 1000))\n"
            "try:\n"
            f"    atomic_write({str(target)!r}, 'x' * 100000)\n"
            "except OutputError as e:\n"
            "    print(e); sys.exit(3)\n"
        )
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=60)
        assert r.returncode == 3, r.stderr
        assert str(target) in r.stdout and "too large" in r.stdout.lower()
        assert target.read_text() == "old and good"
        assert [p.name for p in tmp_path.iterdir()] == ["report.html"]

    def test_devices_are_not_replaced(self) -> None:
        with pytest.raises(OutputError, match="not a regular file"):
            atomic_write("/dev/full", b"x")
        with pytest.raises(OutputError, match="not a regular file"):
            check_writable("/dev/full")
        assert Path("/dev/full").is_char_device()

    def test_report_cli_checks_pdf_before_work(self, tmp_path: Path) -> None:
        html = tmp_path / "r.html"
        html.write_text("old")
        t0 = time.perf_counter()
        r = runner.invoke(app, ["report", "--html", str(html), "--pdf", "/dev/full"])
        assert r.exit_code == 2
        assert "/dev/full" in r.stderr and time.perf_counter() - t0 < 10
        assert html.read_text() == "old"

    def test_tune_report_into_a_file_or_missing_folder_fails_first(self, tmp_path: Path) -> None:
        f = tmp_path / "file"
        f.write_text("x")
        for target in (f, tmp_path / "no" / "such" / "dir"):
            t0 = time.perf_counter()
            r = runner.invoke(app, ["tune", "--report", str(target)])
            assert r.exit_code == 2, r.output
            assert r.stderr.startswith("error: --report:") and time.perf_counter() - t0 < 10

    @pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
    def test_tune_report_into_a_read_only_folder_fails_first(self, tmp_path: Path) -> None:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        try:
            r = runner.invoke(app, ["tune", "--report", str(ro)])
            assert r.exit_code == 2 and "not writable" in r.stderr
        finally:
            ro.chmod(0o700)

    def test_new_file_has_ordinary_permissions(self, tmp_path: Path) -> None:
        p = atomic_write(tmp_path / "a.svg", "<svg/>")
        umask = os.umask(0)
        os.umask(umask)
        assert p.stat().st_mode & 0o777 == 0o666 & ~umask

    def test_io_error_names_the_path(self, tmp_path: Path) -> None:
        def body() -> None:
            atomic_write_many({tmp_path / "x.html": lambda p: (_ for _ in ()).throw(OSError(27, "File too large"))})

        r = runner.invoke(_app_with(body), ["run"])
        assert r.exit_code == 2
        assert str(tmp_path / "x.html") in r.stderr and "File too large" in r.stderr


# ------------------------------------------------------------------ 9: broken pipe
class TestBrokenPipe:
    def test_full_disk_on_stdout_is_named(self) -> None:
        with open("/dev/full", "w") as full:
            env = dict(os.environ, PYTHONPATH=str(ROOT))
            r = subprocess.run([sys.executable, "-m", "lyapforce", "validate", "--schema"], stdout=full,
                               stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT, timeout=60)
        assert r.returncode == 2
        assert r.stderr == "error: cannot write to standard output: No space left on device.\n"

    def test_closed_stdout_is_silent(self) -> None:
        env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")
        p = subprocess.Popen([sys.executable, "-m", "lyapforce", "validate", "--schema"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, cwd=ROOT)
        p.stdout.close()  # the reader went away before the first byte, like `| head -0`
        err = p.stderr.read().decode()
        assert p.wait(timeout=60) == BROKEN_PIPE
        assert err == ""

    def test_head_1(self) -> None:
        r = subprocess.run(f"{sys.executable} -m lyapforce validate --schema | head -1", shell=True,
                           capture_output=True, text=True, timeout=60,
                           env=dict(os.environ, PYTHONPATH=str(ROOT)), cwd=ROOT)
        assert r.stdout == "{\n"
        assert r.stderr == ""


# ------------------------------------------------------------------ the shipped schema
class TestSchema:
    def test_shipped_schema_is_the_generated_one(self) -> None:
        shipped = json.loads(problem_schema_path().read_text(encoding="utf-8"))
        assert shipped == problem_json_schema(), (
            "regenerate lyapforce/data/problem.schema.json from lyapforce.spec.problem_json_schema()"
        )

    def test_schema_accepts_the_examples_and_refuses_what_the_loader_refuses(self, tmp_path: Path) -> None:
        jsonschema = pytest.importorskip("jsonschema")
        import tomllib

        schema = problem_json_schema()
        for path in sorted((ROOT / "examples").glob("*.toml")):
            jsonschema.validate(tomllib.loads(path.read_text(encoding="utf-8")), schema)
        for case in ("bool-number", "quoted-number", "frame-numbers", "lock-is-a-number", "bounds-without-phi",
                     "partial-gains", "unknown-key", "huge-value", "normal-short"):
            doc = tomllib.loads(BAD_FILES[case][0])
            with pytest.raises(jsonschema.ValidationError):
                jsonschema.validate(doc, schema)

    def test_number_range_matches_the_loader(self) -> None:
        num = problem_json_schema()["properties"]["gains"]["properties"]["kp"]
        assert num["maximum"] == MAGNITUDE_MAX


# ------------------------------------------------------------------ what the docs must say
class TestDocs:
    def test_scheduler_trust_is_in_the_help_and_the_docs(self) -> None:
        r = runner.invoke(app, ["campaign", "--help"])
        flat = " ".join(r.stdout.split())
        assert "trusted" in flat and "pickle" in flat
        docs = " ".join((ROOT / "docs" / "cli.rst").read_text(encoding="utf-8").split())
        assert "Dask scheduler is trusted" in docs and "pickle" in docs

    def test_the_problem_file_page_says_where_the_schema_is_and_how_editors_use_it(self,
                                                                                  tmp_path: Path) -> None:
        page = (ROOT / "docs" / "problem-file.rst").read_text(encoding="utf-8")
        assert "lyapforce/data/problem.schema.json" in page and "lyapforce validate --schema" in page
        assert "#:schema ./problem.schema.json" in page
        assert problem_schema_path().name == "problem.schema.json"
        assert problem_schema_path().parent.name == "data" and problem_schema_path().parent.parent.name == "lyapforce"
        # the page's example, directive included, is a valid problem file
        block = page.split(".. code-block:: toml", 1)[1].split("\n\n", 2)[1]
        path = _write(tmp_path, "\n".join(line[3:] for line in block.splitlines()) + "\n")
        assert load_problem(path).bounds is not None


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_a_ctrl_c_swallowed_by_a_library_still_ends_the_command():
    """A SIGINT raised inside a finaliser is printed as "Exception ignored" and dropped by
    Python (seen once during numba's compile in a campaign); the flag it set ends the command
    with exit 130 at its next step, and the campaign loop stops at its next run."""
    import gc
    import signal as _signal

    import typer
    from typer.testing import CliRunner

    from lyapforce.cli._common import guarded
    from lyapforce.runtime import interrupt as _interrupt

    steps: list[int] = []

    class Swallows:
        def __del__(self) -> None:  # the interrupt lands here and Python drops it
            os.kill(os.getpid(), _signal.SIGINT)
            time.sleep(0.05)

    @guarded
    def body() -> None:
        Swallows()
        gc.collect()
        for i in range(3):  # a long loop with steps
            _interrupt.check()
            steps.append(i)

    app = typer.Typer()
    app.command()(body)
    res = CliRunner().invoke(app, [])
    assert res.exit_code == 130, res.output
    assert "error: interrupted." in res.output
    assert steps == []  # stopped at the first step after the swallowed interrupt
    # the handler is Python's again, and the flag does not outlive the command
    assert _signal.getsignal(_signal.SIGINT) is _signal.default_int_handler
    assert not _interrupt.requested()
    _interrupt.check()


def test_a_library_broken_by_a_ctrl_c_ends_the_command_as_an_interrupt():
    """A SIGINT during numba's first compile can leave the compiler failing with a RuntimeError
    ("no compiled object yet") instead of raising KeyboardInterrupt (seen in a fresh-install
    trial, 2 in 10 tries): once the interrupt was noted, the command ends with exit 130 and one
    line, not a traceback. Without a Ctrl-C the same error is not taken for one."""
    import signal as _signal

    import typer
    from typer.testing import CliRunner

    from lyapforce.cli._common import guarded

    def compile_step(interrupt: bool) -> None:
        if interrupt:
            try:
                os.kill(os.getpid(), _signal.SIGINT)
                time.sleep(0.05)
            except KeyboardInterrupt:
                pass  # the library catches it somewhere inside ...
        raise RuntimeError("no compiled object yet for <Library '_accel'>")  # ... and breaks

    for interrupt, code in ((True, 130), (False, 1)):
        app = typer.Typer()
        app.command()(guarded(lambda interrupt=interrupt: compile_step(interrupt)))
        res = CliRunner().invoke(app, [])
        assert res.exit_code == code, res.output
        if interrupt:
            assert res.output.strip() == "error: interrupted."
        else:
            assert isinstance(res.exception, RuntimeError)
