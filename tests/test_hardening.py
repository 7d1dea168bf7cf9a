"""Issue 25 [hardening]: each reproducer of the issue, run from an empty folder, with the
message and exit code it must give now (clean error, exit 2; honest partial result, exit 3).

The robot model check (docs: robots page, 'robot model check'), the proof's scope and
reporting, the scheduler address, ``check``'s ±1e15 rule, long dotted keys, the disk
cache, SIGTERM, and two writers of one report folder.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from lyapforce.errors import RobotModelError
from lyapforce.plant.robots import UR5_LOCK, example_robot_data_dir, inertia_problem, load_urdf

ROOT = Path(__file__).resolve().parents[1]
GAINS = ["--kp", "2000", "--kd", "200", "--kf", "1", "--ki", "5"]
UR5_URDF = example_robot_data_dir() / "ur_description" / "urdf" / "ur5_robot.urdf"


def _env(**extra: str) -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1", **extra)


def _cli(cwd: Path, *args: str, timeout: float = 300.0, **env: str) -> subprocess.CompletedProcess[str]:
    """``lyapforce ARGS`` in the folder ``cwd`` (an empty tmp folder for each reproducer)."""
    return subprocess.run([sys.executable, "-m", "lyapforce", *args], capture_output=True, text=True,
                          timeout=timeout, env=_env(**env), cwd=cwd)


def _one_error(r: subprocess.CompletedProcess[str]) -> str:
    """The error line of a refused run: no traceback, one ``error:`` line."""
    assert "Traceback" not in r.stderr, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1, r.stderr
    return lines[0]


# ------------------------------------------------------------------ 1: the robot model check
def _urdf_problem(tmp_path: Path, urdf_text: str) -> Path:
    """The default problem with its robot replaced by the UR5 URDF ``urdf_text``."""
    (tmp_path / "arm.urdf").write_text(urdf_text)
    default = (ROOT / "examples" / "default.toml").read_text()
    robot = ('[robot]\nname = "urdf"\nurdf = "arm.urdf"\nframe = "tool0"\n'
             'lock = ["wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]\n')
    assert '[robot]\nname = "ur5"\n' in default
    p = tmp_path / "problem.toml"
    p.write_text(default.replace('[robot]\nname = "ur5"\n', robot))
    return p


_UR5 = UR5_URDF.read_text()
_UPPER_ARM_IXX = 'ixx="0.22689067591"'
_UPPER_ARM_MASS = '<mass value="8.393"/>'
assert _UPPER_ARM_IXX in _UR5 and _UPPER_ARM_MASS in _UR5
_ALL_ZERO = re.sub(r'i(xx|yy|zz)="[^"]*"', r'i\1="0"', re.sub(r'<mass value="[^"]*"/>', '<mass value="0"/>', _UR5))

#: (URDF text, what the one error line must say)
ROBOT_CASES = {
    "ixx_nan": (_UR5.replace(_UPPER_ARM_IXX, 'ixx="nan"'),
                r"link 'upper_arm_link' has an unreadable <inertia ixx> \('nan'; the URDF parser drops"),
    "ixx_inf": (_UR5.replace(_UPPER_ARM_IXX, 'ixx="inf"'), r"link 'upper_arm_link' has an unreadable <inertia ixx> \('inf'"),
    "mass_nan": (_UR5.replace(_UPPER_ARM_MASS, '<mass value="nan"/>'),
                 r"link 'upper_arm_link' has an unreadable <mass value> \('nan'"),
    "mass_negative": (_UR5.replace(_UPPER_ARM_MASS, '<mass value="-1e96"/>'),
                      r"link 'upper_arm_link': mass -1e\+96 kg is negative"),
    "mass_zero_with_inertia": (_UR5.replace(_UPPER_ARM_MASS, '<mass value="0"/>'),
                               r"link 'upper_arm_link': mass is 0 kg but the inertia is not zero"),
    "indefinite": (_UR5.replace(_UPPER_ARM_IXX, 'ixx="-0.5"'),
                   r"link 'upper_arm_link': inertia is not positive definite \(principal moments -0.5"),
    "triangle": (_UR5.replace('izz="0.0151074"', 'izz="0.9"'),
                 r"link 'upper_arm_link': inertia violates the triangle inequality"),
    "all_zero": (_ALL_ZERO, r"the inertia matrix B\(x\) is not positive definite at q = \(0, 0, 0\) \(x = \(0\.8173, "),
    "mimic": (_UR5.replace('<joint name="elbow_joint" type="revolute">',
                           '<joint name="elbow_joint" type="revolute">\n    <mimic joint="shoulder_lift_joint"/>'),
              r"joint 'elbow_joint' mimics joint 'shoulder_lift_joint' and 'elbow_joint' is one of the three "
              r"active joints; lyapforce models independent joints only: lock both"),
}


class TestRobotModelCheck:
    @pytest.mark.parametrize("case", list(ROBOT_CASES))
    def test_check_refuses_the_impossible_arm(self, tmp_path: Path, case: str) -> None:
        text, said = ROBOT_CASES[case]
        p = _urdf_problem(tmp_path, text)
        r = _cli(tmp_path, "check", p.name, *GAINS, LYAPFORCE_CACHE="off")
        assert r.returncode == 2, r.stdout + r.stderr
        line = _one_error(r)
        assert re.search(said, line), line
        assert "robot model check" in line  # says where the rule is written
        assert "CERTIFIED" not in r.stdout and "certified" not in r.stdout.lower()

    def test_the_unreadable_inertia_is_an_error_not_a_warning(self, tmp_path: Path) -> None:
        # Before: a warning, then λ_M = 2.52 kg (the real arm: 3.08 kg) and CERTIFIED.
        p = _urdf_problem(tmp_path, ROBOT_CASES["ixx_nan"][0])
        r = _cli(tmp_path, "bounds", p.name, LYAPFORCE_CACHE="off")
        assert r.returncode == 2
        assert "warning" not in r.stderr
        assert "lambda" not in r.stdout and "λ" not in r.stdout

    def test_the_shipped_urdfs_and_builtins_pass(self) -> None:
        # the same file untouched loads (the check refuses only what it must)
        r = load_urdf(UR5_URDF, "tool0", UR5_LOCK)
        assert r.mass_matrix(np.zeros(3)).shape == (3, 3)

    def test_mimic_between_locked_joints_is_accepted(self, tmp_path: Path) -> None:
        text = _UR5.replace('<joint name="wrist_2_joint" type="revolute">',
                            '<joint name="wrist_2_joint" type="revolute">\n    <mimic joint="wrist_1_joint"/>')
        assert text != _UR5
        (tmp_path / "a.urdf").write_text(text)
        load_urdf(tmp_path / "a.urdf", "tool0", UR5_LOCK)
        text = _UR5.replace('<joint name="wrist_1_joint" type="revolute">',
                            '<joint name="wrist_1_joint" type="revolute">\n    <mimic joint="elbow_joint"/>')
        (tmp_path / "b.urdf").write_text(text)
        with pytest.raises(RobotModelError, match="'elbow_joint' is one of the three active joints"):
            load_urdf(tmp_path / "b.urdf", "tool0", UR5_LOCK)

    @pytest.mark.parametrize(("mass", "moments", "ok"), [
        (1.0, (1.0, 1.0, 1.0), True),
        (1.0, (1.0, 1.0, 2.0), True),                # a flat plate: a + b = c, the limit
        (1.0, (1.0, 1.0, 2.0 * (1 + 1e-6)), False),  # just past it
        (1.0, (1.0, 1.0, 2.0 * (1 + 1e-12)), True),  # inside the 1e-9 rounding tolerance
        (1.0, (1e-3, 1.0, 1.0), True),
        (1.0, (0.0, 1.0, 1.0), False),               # a rod: semi-definite, refused
        (1.0, (-1e-3, 1.0, 1.0), False),
        (0.0, (0.0, 0.0, 0.0), True),                # a massless placeholder
        (0.0, (0.0, 1.0, 0.0), False),
        (-1.0, (1.0, 1.0, 1.0), False),
        (float("nan"), (1.0, 1.0, 1.0), False),
        (1.0, (float("inf"), 1.0, 1.0), False),
    ])
    def test_inertia_rule_on_both_sides_of_each_limit(self, mass: float, moments: tuple[float, ...], ok: bool,
                                                      rng: np.random.Generator) -> None:
        # in a random rotated frame: the rule is about principal moments, not the axes
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        I = Q @ np.diag(moments) @ Q.T if np.all(np.isfinite(moments)) else np.diag(moments)
        assert (inertia_problem(mass, I) is None) == ok, inertia_problem(mass, I)

    def test_asymmetric_inertia_refused(self) -> None:
        I = np.diag([1.0, 1.0, 1.0])
        I[0, 1] = 0.1
        assert inertia_problem(1.0, I) == "inertia is not symmetric"

    def test_bound_search_refuses_a_box_where_B_is_not_positive_definite(self, monkeypatch: pytest.MonkeyPatch) -> None:
        # The joint-space samples of the model check can miss a small bad region; the bound
        # search tests λ_min(B(x)) > 0 at every point of the box it samples.
        from lyapforce.plant import bounds as _bounds
        from lyapforce.plant.robots import ur5
        from lyapforce.spec import Workspace

        monkeypatch.setenv("LYAPFORCE_CACHE", "off")
        robot = ur5()
        real = type(robot).mass_matrix
        robot.mass_matrix = lambda q: -real(robot, q)  # type: ignore[method-assign]
        ws = Workspace(lower=(0.3, -0.1, 0.09), upper=(0.5, 0.1, 0.2), e_max=0.05, branch="left_up")
        with pytest.raises(RobotModelError, match=r"B\(x\) is not positive definite at x = \(.*\) m \(q = .*branch "
                                                  r"left_up; smallest eigenvalue -"):
            _bounds.compute_bounds(robot, ws, samples=16, refine=False)


# ------------------------------------------------------------------ 2: the proof's scope and reporting
class TestProofBudget:
    @pytest.mark.parametrize(("flag", "value", "said"), [
        ("--tol", "10", r"^error: --tol: a relative gap target of 10 \(100 % or more\) .* give a number in \(0, 1\)"),
        ("--tol", "1e308", r"^error: --tol: a relative gap target of 1e\+308 \(100 % or more\)"),
        ("--tol", "1", r"^error: --tol: a relative gap target of 1 \(100 % or more\)"),
        ("--tol", "nan", r"^error: --tol: the relative gap target must be a number > 0"),
        ("--time-limit", "inf", r"^error: --time-limit: inf s is not a budget: give a finite number of seconds up to 864000"),
        ("--time-limit", "1e308", r"^error: --time-limit: 1e\+308 s is not a budget"),
        ("--time-limit", "nan", r"^error: --time-limit: must be a number of seconds > 0, got nan"),
    ])
    def test_a_meaningless_budget_is_refused_before_any_work(self, tmp_path: Path, flag: str, value: str,
                                                            said: str) -> None:
        r = _cli(tmp_path, "bounds", "--proof", flag, value, timeout=60)
        assert r.returncode == 2, r.stderr
        assert re.search(said, _one_error(r)), r.stderr
        assert "proving bounds" not in r.stderr  # refused before the line announcing the work
        assert r.stdout == ""

    def test_tol_just_below_one_is_accepted_by_the_check(self) -> None:
        from lyapforce.errors import SpecError
        from lyapforce.plant.proof import MAX_TIME_LIMIT, check_budget

        check_budget(0.999999, MAX_TIME_LIMIT, 1)  # both limits, on the accepted side
        for kw in ({"tol": 1.0}, {"time_limit": MAX_TIME_LIMIT * (1 + 1e-12)}, {"max_boxes": 0}):
            with pytest.raises(SpecError):
                check_budget(**kw)  # type: ignore[arg-type]

    def test_single_branch_json_out_of_budget_prints_the_partial_document(self, tmp_path: Path) -> None:
        # The Panda has one branch in front of its base (front_up): `worst` proves it alone,
        # in-process. 400 boxes leave λ_m's lower bound below 0 (-9.7 kg before): "not yet bounded".
        r = _cli(tmp_path, "bounds", "--robot", "panda", "--proof", "--json", "--max-boxes", "400",
                 LYAPFORCE_CACHE="off")
        assert r.returncode == 3, r.stderr
        import json

        doc = json.loads(r.stdout)
        assert doc["complete"] is False
        assert doc["branch"] == "worst" and [b["name"] for b in doc["branches"]] == ["front_up"]
        assert doc["lambda_min"] is None and doc["lambda_min_bounded"] is False
        assert doc["branches"][0]["lambda_min"] is None and doc["branches"][0]["lambda_min_bounded"] is False
        assert doc["lambda_max"] > 0 and doc["phi"] > 0
        assert "λ_m not yet bounded away from 0" in doc["error"]
        assert not re.search(r"λ_m ≥ -", doc["error"] + r.stderr)  # never a negative "proven" inertia
        assert doc["workspace"]["method"] == "proven"
        # the note says how the branches were chosen, not that they are all
        note = doc["notes"][0]
        assert "finds at the box centre" in note and "no proof says that these are all the branches" in note
        assert "every branch that reaches the whole box" not in note

    def test_a_proven_document_says_its_workspace_method_is_proven(self, tmp_path: Path) -> None:
        r = _cli(tmp_path, "bounds", "--robot", "point", "--proof", "--json", LYAPFORCE_CACHE="off")
        assert r.returncode == 0, r.stderr
        import json

        doc = json.loads(r.stdout)
        assert doc["complete"] is True and doc["kind"] == "proven"
        assert doc["workspace"]["method"] == "proven"
        assert doc["lambda_min_bounded"] is True and doc["lambda_min"] > 0

    def test_the_gershgorin_scaling_ratio_is_a_ball_holding_the_exact_quotient(self) -> None:
        from fractions import Fraction

        from flint import arb

        from lyapforce.plant.intervals import _scale_ratio

        def exact(x: arb) -> tuple[Fraction, Fraction]:
            m, e = x.mid().man_exp()
            r, f = x.rad().man_exp()
            mid = Fraction(int(m)) * Fraction(2) ** int(e)
            rad = Fraction(int(r)) * Fraction(2) ** int(f)
            return mid - rad, mid + rad

        alphas = (1.0, 0.3, 0.1, 0.03, 0.01, 0.003)
        rounded_down = 0
        for a in alphas:
            for b in alphas:
                q = Fraction(a) / Fraction(b)  # the floats' exact quotient
                lo, hi = exact(_scale_ratio(a, b))
                assert lo <= q <= hi, (a, b)
                rounded_down += Fraction(a / b) < q  # what the float quotient would have given
        assert rounded_down > 0  # the float division does round some radius factor down

    def test_gershgorin_bound_encloses_the_eigenvalues(self, rng: np.random.Generator) -> None:
        from flint import arb, arb_mat

        from lyapforce.plant.intervals import _gershgorin

        for _ in range(20):
            A = rng.normal(size=(3, 3))
            A = A + A.T
            T = arb_mat([[arb(float(v)) for v in row] for row in A])
            w = np.linalg.eigvalsh(A)
            for k in range(3):
                assert _gershgorin(T, k, True) <= w[0] + 1e-12
                assert _gershgorin(T, k, False) >= w[-1] - 1e-12


# ------------------------------------------------------------------ 4: scheduler host names
class TestSchedulerHost:
    @pytest.mark.parametrize("address", ["tcp://a..b:1", "tcp://" + "a" * 64 + ".com:1", "." + ":8786",
                                         "tcp://" + ".".join(["abcdefgh"] * 30) + ":1"])
    def test_a_host_no_resolver_takes_is_a_clean_error(self, tmp_path: Path, address: str) -> None:
        r = _cli(tmp_path, "campaign", "--scheduler", address, "--runs", "2", *GAINS, timeout=60)
        assert r.returncode == 2, r.stderr
        line = _one_error(r)
        assert line.startswith("error: --scheduler: cannot resolve the host name "), line
        assert "UnicodeError" not in line

    def test_the_probe_turns_a_resolver_refusal_into_the_same_error(self, monkeypatch: pytest.MonkeyPatch) -> None:
        import socket

        from lyapforce.errors import SpecError
        from lyapforce.simulation.campaign import _probe_scheduler

        def refuse(*a: object, **k: object) -> None:
            raise UnicodeError("encoding with 'idna' codec failed (UnicodeError: label empty or too long)")

        monkeypatch.setattr(socket, "create_connection", refuse)
        with pytest.raises(SpecError, match="cannot resolve the host name 'x'"):
            _probe_scheduler("x", 1, 1.0)

    def test_valid_names_and_addresses_pass_the_check(self) -> None:
        from lyapforce.simulation.campaign import scheduler_address

        for host in ("127.0.0.1", "[::1]", "localhost", "a" * 63 + ".example", "sched-1.lab.example."):
            assert scheduler_address(f"tcp://{host}:8786")[2] == 8786


# ------------------------------------------------------------------ 5: check's ±1e15 rule without a file
class TestStiffnessFlags:
    BOUNDS = ["--lambda-max", "31.6", "--phi", "16.7"]

    @pytest.mark.parametrize(("kmin", "kmax", "said"), [
        ("1e3", "1e300", r"^error: --k-max: 1e\+300 is out of range: numbers must lie within ±1e\+15\.$"),
        ("1e3", "1e308", r"^error: --k-max: 1e\+308 is out of range"),
        ("1e3", "1.000001e15", r"^error: --k-max: 1e\+15 is out of range"),  # just past the limit
        ("1e3", "inf", r"^error: --k-max: must be a finite number, got inf\.$"),
        ("-1", "1e4", r"^error: --k-min: must be > 0 N/m, got -1\.0\.$"),
        ("0", "1e4", r"^error: --k-min: must be > 0 N/m, got 0\.0\.$"),
        ("1e5", "1e4", r"^error: --k-min: 100000 N/m exceeds --k-max 10000 N/m"),
    ])
    def test_bad_stiffness_flags_are_bad_input_not_a_verdict(self, tmp_path: Path, kmin: str, kmax: str,
                                                             said: str) -> None:
        r = _cli(tmp_path, "check", *GAINS, *self.BOUNDS, "--k-min", kmin, "--k-max", kmax, timeout=60)
        assert r.returncode == 2, r.stdout + r.stderr
        assert re.search(said, _one_error(r)), r.stderr
        assert "CERTIFIED" not in r.stdout and "UNSTABLE" not in r.stdout

    def test_the_limit_itself_is_accepted_and_matches_the_problem_file_rule(self, tmp_path: Path) -> None:
        r = _cli(tmp_path, "check", *GAINS, *self.BOUNDS, "--k-min", "1e3", "--k-max", "1e15", timeout=60)
        assert r.returncode == 0, r.stderr
        assert "UNSTABLE" not in r.stdout
        # the same value through a problem file's override path gives the same message
        (tmp_path / "p.toml").write_text((ROOT / "examples" / "point_mass.toml").read_text())
        a = _cli(tmp_path, "check", "p.toml", *GAINS, "--k-min", "1e3", "--k-max", "1e300", timeout=60)
        b = _cli(tmp_path, "check", *GAINS, *self.BOUNDS, "--k-min", "1e3", "--k-max", "1e300", timeout=60)
        assert a.returncode == b.returncode == 2
        assert _one_error(a) == _one_error(b)


# ------------------------------------------------------------------ 6: long dotted keys, before parsing
class TestLongDottedKeys:
    def test_the_600kB_reproducer_is_refused_before_tomllib(self, tmp_path: Path) -> None:
        # 300,000 parts in 600 kB: tomllib ran 347 s and 24 GB before. A timeout (not a timing
        # assertion) stops the test if the pre-scan were missing.
        (tmp_path / "big.toml").write_text("a." * 299_999 + "a = 1\n")
        assert (tmp_path / "big.toml").stat().st_size == 600_004
        r = _cli(tmp_path, "check", "big.toml", *GAINS, timeout=60)
        assert r.returncode == 2
        assert _one_error(r) == ("error: problem: 'big.toml' line 1: a dotted key of more than 32 parts; a problem "
                                 "file's keys have at most 3 (limits.kp.min): write the key as its table and name.")

    def test_validate_refuses_it_too_with_the_line(self, tmp_path: Path) -> None:
        body = (ROOT / "examples" / "point_mass.toml").read_text()
        lines = body.count("\n")
        (tmp_path / "p.toml").write_text(body + "\n[design]\n" + "x." * 40 + "y = 1\n")
        r = _cli(tmp_path, "validate", "p.toml", timeout=60)
        assert r.returncode == 2
        assert f"line {lines + 3}: a dotted key of more than 32 parts" in _one_error(r)

    @pytest.mark.parametrize(("text", "refused"), [
        ("a." * 31 + "a = 1", False),                      # 32 parts: the limit, accepted by the pre-scan
        ("a." * 32 + "a = 1", True),                       # 33 parts
        ("a . " * 32 + "a = 1", True),                     # spaces around the dots
        ('"a".' * 32 + "b = 1", True),                     # quoted parts count one each
        ('"a.b.c".' * 31 + "b = 1", False),                # dots inside quoted parts are not parts
        ("[" + "t." * 32 + "t]", True),                    # a table header
        ("x = {" + "k." * 32 + "k = 1}", True),            # an inline table
        ('s = "' + "a." * 100 + '"', False),               # a string's dots
        ("s = '" + "a." * 100 + "'", False),
        ('s = """\n' + "a." * 100 + '\\"""\n"""', False),  # multi-line, with an escaped quote
        ("s = '''\n" + "a." * 100 + "\n'''", False),
        ("# " + "a." * 100, False),                        # a comment's
        ('c = "#"\n' + "a." * 32 + "a = 1", True),         # a '#' inside a string is no comment
        ("x = [" + "1.5, " * 1000 + "]", False),           # numbers
    ])
    def test_the_pre_scan_counts_only_key_parts(self, text: str, refused: bool) -> None:
        from lyapforce.errors import SpecError
        from lyapforce.spec import _check_key_parts

        if refused:
            with pytest.raises(SpecError, match="a dotted key of more than 32 parts"):
                _check_key_parts(text, "'p.toml'")
        else:
            _check_key_parts(text, "'p.toml'")

    def test_shipped_examples_pass_the_pre_scan(self) -> None:
        from lyapforce.spec import load_problem

        for p in sorted((ROOT / "examples").glob("*.toml")):
            load_problem(p)


# ------------------------------------------------------------------ 7: the disk cache
class TestDamagedCache:
    ARGS = ("bounds", "--robot", "ur5", "--workspace", "0.38:0.42,-0.02:0.02,0.12:0.14", "--samples", "16", "--json")

    def _run(self, tmp_path: Path) -> dict:
        import json

        r = _cli(tmp_path, *self.ARGS, timeout=120, LYAPFORCE_CACHE="on", LYAPFORCE_CACHE_DIR=str(tmp_path / "cache"))
        assert r.returncode == 0, r.stderr
        assert "Traceback" not in r.stderr
        return json.loads(r.stdout)

    @staticmethod
    def _entry(tmp_path: Path) -> Path:
        (path,) = sorted((tmp_path / "cache" / "bounds").glob("*.json"))
        return path

    @pytest.mark.parametrize("damage", ["tamper", "tamper_resealed", "nan", "huge_int", "huge_int_resealed",
                                        "negative_phi_resealed", "zero_phi_resealed", "fifo"])
    def test_a_damaged_entry_is_computed_again_never_printed(self, tmp_path: Path, damage: str,
                                                             monkeypatch: pytest.MonkeyPatch) -> None:
        import json

        from lyapforce.runtime import cache as _cache

        good = self._run(tmp_path)
        path = self._entry(tmp_path)
        entry = json.loads(path.read_text())
        assert entry["sha256"] == _cache.checksum(entry["value"])  # the checksum is of the content
        original = json.loads(json.dumps(entry["value"]))
        value = entry["value"]
        if damage == "fifo":
            path.unlink()
            os.mkfifo(path)  # an open() without O_NONBLOCK would wait for a writer forever
        else:
            if damage.startswith("tamper"):
                value["lambda_max"] = 1e-3  # well typed, impossible (< λ_m)
            elif damage.startswith("negative_phi"):
                value["phi"] = -1.0
            elif damage.startswith("zero_phi"):  # in range, but not the worst over the branches
                value["phi"] = 0.0
            elif damage.startswith("huge_int"):
                value["lambda_max"] = 10**400
            if damage.endswith("_resealed"):
                entry["sha256"] = _cache.checksum(value)  # the checksum passes: the range check must not
            text = json.dumps(entry)
            if damage == "nan":
                text = text.replace(json.dumps(value["lambda_max"]), "NaN", 1)
                assert "NaN" in text
            path.write_text(text)
        again = self._run(tmp_path)  # (the _cli timeout fails the test if the FIFO blocked)
        assert again == good
        assert again["lambda_max"] > 1.0 and again["phi"] >= 0
        assert path.is_file()  # rewritten whole (the FIFO too: replaced by a regular file)
        monkeypatch.setenv(_cache.ENV_SWITCH, "on")
        monkeypatch.setenv(_cache.ENV_DIR, str(tmp_path / "cache"))
        assert _cache.load("bounds", path.stem) == original

    def test_load_refuses_what_is_not_a_regular_file_without_blocking(self, tmp_path: Path,
                                                                     monkeypatch: pytest.MonkeyPatch) -> None:
        from lyapforce.runtime import cache as _cache

        monkeypatch.setenv(_cache.ENV_SWITCH, "on")
        monkeypatch.setenv(_cache.ENV_DIR, str(tmp_path))
        (tmp_path / "bounds").mkdir()
        os.mkfifo(tmp_path / "bounds" / "k1.json")
        (tmp_path / "bounds" / "k2.json").mkdir()
        big = tmp_path / "bounds" / "k3.json"
        big.write_bytes(b" " * (_cache.MAX_ENTRY_BYTES + 1))
        for k in ("k1", "k2", "k3"):
            assert _cache.load("bounds", k) is None
        _cache.store("bounds", "k4", {"a": 1.5})
        assert _cache.load("bounds", "k4") == {"a": 1.5}

    def test_from_dict_turns_an_overflow_into_a_mismatch(self) -> None:
        from lyapforce.plant.bounds import BoundsResult, compute_bounds
        from lyapforce.plant.robots import PointRobot
        from lyapforce.runtime import cache as _cache
        from lyapforce.spec import Workspace, to_dict

        data = to_dict(compute_bounds(PointRobot(), Workspace((0.38, -0.02, 0.12), (0.42, 0.02, 0.14)), samples=4))
        for bad in (10**400, float("nan"), float("inf")):
            with pytest.raises(ValueError):
                _cache.from_dict(BoundsResult, {**data, "lambda_max": bad})
        with pytest.raises(ValueError):
            _cache.from_dict(BoundsResult, {**data, "samples": 10**400})


# ------------------------------------------------------------------ 8: SIGTERM
def _pgid(pid: int) -> int | None:
    try:
        return os.getpgid(pid)
    except (ProcessLookupError, PermissionError):
        return None


def _terminate(tmp_path: Path, args: list[str], wait_children: int) -> tuple[int, float, str, list[int], list[int]]:
    """Start ``lyapforce ARGS`` in its own group, SIGTERM the process itself once its workers
    exist (what ``kill PID`` does); (rc, s to exit, stderr, workers seen, processes left).

    As the SIGINT tests of test_reliability.py, but the signal goes to the parent alone: the
    workers, which used to be re-parented to PID 1, must be ended by it (or by the kernel
    when it dies). What is left is looked up by process group, which re-parenting keeps."""
    import psutil

    p = subprocess.Popen([sys.executable, "-m", "lyapforce", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         start_new_session=True, env=_env(LYAPFORCE_CACHE="off"), cwd=tmp_path)
    pg = os.getpgid(p.pid)
    try:
        proc = psutil.Process(p.pid)
        t0 = time.time()
        kids: list[int] = []
        while time.time() - t0 < 150 and p.poll() is None:
            kids = [k.pid for k in proc.children(recursive=True)]
            if len(kids) >= wait_children:
                # workers at work, not a fork that is ending: the same workers still there 0.4 and
                # 0.8 s later, else look again (the main job's forked stages now last two to three
                # seconds, so a longer wait can miss them all)
                first = set(kids)
                time.sleep(0.4)
                second = {k.pid for k in proc.children(recursive=True)}
                if len(first & second) >= wait_children:
                    time.sleep(0.4)  # working
                    kids = [k.pid for k in proc.children(recursive=True)]
                    if len(first & set(kids)) >= wait_children:
                        break
                kids = []
            time.sleep(0.2)
        assert p.poll() is None, p.stderr.read().decode()  # type: ignore[union-attr]
        os.kill(p.pid, signal.SIGTERM)
        t1 = time.time()
        _, err = p.communicate(timeout=30)
        took = time.time() - t1
        time.sleep(0.5)
        left = [q.pid for q in psutil.process_iter(["pid"]) if _pgid(q.pid) == pg
                and q.status() != psutil.STATUS_ZOMBIE]
        return p.returncode, took, err.decode(), kids, left
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(pg, signal.SIGKILL)


class TestSigterm:
    @pytest.mark.slow
    @pytest.mark.parametrize(("args", "children"), [
        (["campaign", "--runs", "100000", "--duration", "0.01", "--quiet", *GAINS, "--workers", "2"], 2),
        (["bounds", "--robot", "ur5", "--proof", "--quiet"], 4),  # one forked worker per branch
        (["tune", "--report", "out", "--quiet"], 2),               # the report's figures, forked
    ], ids=["campaign", "bounds-proof", "tune-report"])
    def test_sigterm_exits_143_with_one_line_and_leaves_nothing(self, tmp_path: Path, args: list[str],
                                                                children: int) -> None:
        rc, took, err, kids, left = _terminate(tmp_path, args, children)
        assert len(kids) >= 2, kids  # it had workers to leave behind
        assert rc == 143, err
        assert err == "error: terminated.\n"
        assert took < 5.0, took
        assert left == []
        assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())  # no half report

    @pytest.mark.slow
    def test_workers_die_with_a_parent_killed_outright(self, tmp_path: Path) -> None:
        # SIGKILL cannot be handled: the workers watch their parent (PR_SET_PDEATHSIG on Linux).
        import psutil

        script = ("import time\nfrom lyapforce.runtime.forkmap import fork_map\n"
                  "fork_map(lambda s: time.sleep(s), [(60,), (60,)], workers=2)\n")
        p = subprocess.Popen([sys.executable, "-c", script], start_new_session=True, env=_env(), cwd=tmp_path)
        pg = os.getpgid(p.pid)
        try:
            proc = psutil.Process(p.pid)
            t0 = time.time()
            while len(proc.children()) < 2 and time.time() - t0 < 60:
                time.sleep(0.1)
            kids = proc.children()
            assert len(kids) == 2
            time.sleep(0.5)  # the workers are in their task
            os.kill(p.pid, signal.SIGKILL)
            p.wait(timeout=10)
            gone, alive = psutil.wait_procs(kids, timeout=5)
            assert alive == [], [k.pid for k in alive]
        finally:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(pg, signal.SIGKILL)

    def test_a_worker_takes_sigterm_default_and_exits_when_its_parent_is_gone(self) -> None:
        # worker_init in a child whose "parent" pid is not its parent: it exits at once, code 1.
        from lyapforce.runtime.forkmap import worker_init

        def in_child(parent: int) -> int:
            pid = os.fork()
            if pid == 0:  # pragma: no cover - the child
                try:
                    signal.signal(signal.SIGTERM, lambda *a: None)  # as the parent's Terminated handler
                    worker_init(parent)
                    ok = (signal.getsignal(signal.SIGTERM) == signal.SIG_DFL
                          and signal.getsignal(signal.SIGINT) == signal.SIG_IGN)
                    os._exit(0 if ok else 3)
                except BaseException:
                    os._exit(4)
            _, status = os.waitpid(pid, 0)
            return os.waitstatus_to_exitcode(status)

        assert in_child(os.getpid()) == 0   # its parent: SIGTERM default, SIGINT ignored
        assert in_child(-1) == 1            # not its parent (already gone): exits at once


# ------------------------------------------------------------------ 9: two writers of one report folder
_NAMES = ("report.html", "report.pdf", "report.json")


def _two_writers(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> dict[str, str]:
    """Two threads write the three files of one folder, their renames forced to interleave as
    the issue found them: both reach the rename phase together (a barrier), A's renames take
    100 ms each and B starts renaming 50 ms after A (unlocked: B's three land between A's
    first and second, leaving B's HTML beside A's PDF and JSON)."""
    import threading

    from lyapforce.runtime import io as _io

    real_replace = os.replace
    barrier = threading.Barrier(2, timeout=30)
    real_locked = _io._folders_locked

    def slow_replace(src, dst):  # noqa: ANN001, ANN202
        real_replace(src, dst)
        if threading.current_thread().name == "A":
            time.sleep(0.1)

    @contextlib.contextmanager
    def locked_after_barrier(folders, wait=None):  # noqa: ANN001, ANN202
        barrier.wait()  # both writers have their files on disk and are about to rename
        if threading.current_thread().name == "B":
            time.sleep(0.05)
        with real_locked(folders, wait):
            yield

    monkeypatch.setattr(_io.os, "replace", slow_replace)
    monkeypatch.setattr(_io, "_folders_locked", locked_after_barrier)
    out = tmp_path / "out"
    errors: list[BaseException] = []

    def writer(tag: str) -> None:
        try:
            _io.atomic_write_many({out / n: f"{tag}:{n}" for n in _NAMES})
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=writer, args=(t,), name=t) for t in ("A", "B")]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert errors == []
    return {n: (out / n).read_text() for n in _NAMES}


class TestOneWriterAtATime:
    def test_two_writers_leave_one_whole_set(self, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
        files = _two_writers(tmp_path, monkeypatch)
        # B waited for A's lock and renamed last: all three are B's
        assert files == {n: f"B:{n}" for n in _NAMES}, files
        assert not [p.name for p in (tmp_path / "out").iterdir() if p.name not in _NAMES]  # no temporary left

    def test_without_the_lock_the_same_timing_mixes_them(self, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
        # The forced timing does interleave the renames: without the lock the folder is mixed
        # (what the issue found), so the test above can fail.
        from lyapforce.runtime import io as _io

        @contextlib.contextmanager
        def unlocked(folders, wait=None):  # noqa: ANN001, ANN202
            yield

        monkeypatch.setattr(_io, "_folders_locked", unlocked)
        files = _two_writers(tmp_path, monkeypatch)
        assert files == {"report.html": "B:report.html", "report.pdf": "A:report.pdf", "report.json": "A:report.json"}

    def test_a_writer_that_cannot_get_the_lock_refuses_with_a_message(self, tmp_path: Path,
                                                                      monkeypatch: pytest.MonkeyPatch) -> None:
        import fcntl

        from lyapforce.runtime import io as _io
        from lyapforce.runtime.io import OutputError

        out = tmp_path / "out"
        out.mkdir()
        (out / "report.html").write_text("old")
        monkeypatch.setattr(_io, "LOCK_WAIT", 0.2)
        fd = os.open(out, os.O_RDONLY)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)  # another writer, renaming
            with pytest.raises(OutputError, match=r"another process has been writing to the folder .*out' for over "
                                                  r"0\.2 s; wait for it to finish, or choose another folder\."):
                _io.atomic_write_many({out / "report.html": "new", out / "report.pdf": "new"})
        finally:
            os.close(fd)
        assert (out / "report.html").read_text() == "old"  # untouched
        assert sorted(p.name for p in out.iterdir()) == ["report.html"]  # no temporary left

    # Two `tune --report SAME_DIR` processes, the renames forced to overlap as in the issue:
    # each waits at a file barrier before its rename phase; A's renames take 1 s each and B
    # starts 0.5 s after A (unlocked, B's three files would land between A's first two).
    _FORCED = (
        "import contextlib, os, sys, time, shutil\n"
        "import lyapforce.runtime.io as io\n"
        "from lyapforce.cli import main\n"
        "TAG, BARRIER = sys.argv[1], sys.argv[2]\n"
        "real_replace, real_locked = os.replace, io._folders_locked\n"
        "def slow_replace(src, dst):\n"
        "    shutil.copyfile(src, os.path.join(BARRIER, TAG + '-' + os.path.basename(dst)))\n"
        "    real_replace(src, dst); time.sleep(1.0 if TAG == 'A' else 0.0)\n"
        "@contextlib.contextmanager\n"
        "def locked(folders, wait=None):\n"
        "    open(os.path.join(BARRIER, 'ready-' + TAG), 'w').close()\n"
        "    t0 = time.time()\n"
        "    while len([n for n in os.listdir(BARRIER) if n.startswith('ready-')]) < 2 and time.time() - t0 < 300:\n"
        "        time.sleep(0.05)\n"
        "    time.sleep(0.5 if TAG == 'B' else 0.0)\n"
        "    with real_locked(folders, wait):\n"
        "        yield\n"
        "io.os.replace, io._folders_locked = slow_replace, locked\n"
        "sys.argv = ['lyapforce', 'tune', TAG + '.toml', '--report', 'same']\n"
        "main()\n"
    )

    @pytest.mark.slow
    def test_two_tune_reports_into_one_folder_at_once(self, tmp_path: Path) -> None:
        barrier = tmp_path / "barrier"
        barrier.mkdir()
        default = (ROOT / "examples" / "default.toml").read_text()
        assert 'name = "ur5-table"' in default
        for tag in ("A", "B"):  # two problems differing in their name only: every file tells its writer
            (tmp_path / f"{tag}.toml").write_text(default.replace('name = "ur5-table"', f'name = "run-{tag}"'))
        procs = [subprocess.Popen([sys.executable, "-c", self._FORCED, tag, str(barrier)], stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True, env=_env(LYAPFORCE_CACHE="off"), cwd=tmp_path)
                 for tag in ("A", "B")]
        outs = [p.communicate(timeout=600) for p in procs]
        for p, (out, err) in zip(procs, outs, strict=True):
            assert p.returncode == 0, err
            assert "report written to same/report.html, same/report.pdf and same/report.json" in out + err
        assert sorted(n for n in os.listdir(barrier) if n.startswith("ready-")) == ["ready-A", "ready-B"]
        final = {n: (tmp_path / "same" / n).read_bytes() for n in _NAMES}
        writers = set()
        for n, data in final.items():
            who = [t for t in ("A", "B") if (barrier / f"{t}-{n}").read_bytes() == data]
            assert len(who) == 1, n  # the two runs' files differ (the problem's name), so each has one writer
            writers.add(who[0])
        assert writers == {"B"}, writers  # one run's HTML, PDF and JSON (B waited, then renamed), never a mix

    def test_an_interrupt_between_two_renames_puts_the_old_files_back(self, tmp_path: Path,
                                                                     monkeypatch: pytest.MonkeyPatch) -> None:
        from lyapforce.runtime import io as _io
        from lyapforce.runtime.interrupt import Terminated

        out = tmp_path / "out"
        out.mkdir()
        for n in _NAMES:
            (out / n).write_text(f"old:{n}")
        real_replace, calls = os.replace, []

        def replace_then_signal(src, dst):  # noqa: ANN001, ANN202
            calls.append(dst)
            real_replace(src, dst)
            if len(calls) == 2:
                raise Terminated  # what the SIGTERM handler raises, after the second rename

        monkeypatch.setattr(_io.os, "replace", replace_then_signal)
        with pytest.raises(Terminated):
            _io.atomic_write_many({out / n: f"new:{n}" for n in _NAMES})
        assert {n: (out / n).read_text() for n in _NAMES} == {n: f"old:{n}" for n in _NAMES}
        assert sorted(p.name for p in out.iterdir()) == sorted(_NAMES)  # no temporary or kept copy left
