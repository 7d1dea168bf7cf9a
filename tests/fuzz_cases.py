"""Hypothesis strategies for hostile CLI input, and the one runner that judges a case.

Used by ``tests/test_fuzz.py`` (bounded in the default suite, deep behind ``-m fuzz``) and
by ``benchmarks/bench_fuzz.py`` (cases per second and outcome counts).

A case is a list of CLI arguments (and, for problem files, the file's bytes). Only work
that ends in well under a second is generated: ``validate`` (reads a problem file),
``check`` (a closed-form certificate), ``tune`` and ``repair`` on raw bounds, ``bounds`` with
at most 16 samples and no refinement, ``bounds --proof`` on a small box with a budget under
a second, ``simulate`` with given gains and at most 0.02 s simulated, ``envelope`` without
its confirming simulations, ``campaign`` of at most three short runs in this process,
``report`` with an output refused before the job, and usage errors of every command. Flags
get plausible values, with at most one hostile value per case (:func:`flag_values`), so
that most cases get past the parser. The judgement (:func:`run_case`) is what issue 12 asks
for: no traceback, exit code in {0, 1, 2} (3 also for an incomplete ``--proof``), on exit 2
a message naming a field, an option or a path, and no NaN or infinity in any JSON output.
"""

from __future__ import annotations

import json
import math
import re
import string
from collections import Counter
from pathlib import Path
from typing import Any

from hypothesis import strategies as st
from typer.testing import CliRunner

from lyapforce.cli import app
from lyapforce.spec import Kind, problem_fields

runner = CliRunner()

# ----------------------------------------------------------------------------- values
_NUMERIC_TEXT = st.from_regex(r"\A-?[0-9]{1,4}(\.[0-9]{1,3})?(e-?[0-9]{1,3})?\Z")
_FLOATS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-1e4, max_value=1e4),
    st.sampled_from([0.0, -0.0, 1e-300, 1e300, 1e308, -1e308, 5e-324, 1e15, 1.0000001e15, math.nan,
                     math.inf, -math.inf]),
)
_INTS = st.one_of(st.integers(-10, 10**6), st.integers(min_value=-(10**400), max_value=10**400))
_TEXT = st.text(alphabet=st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=12)
_SCALARS = st.one_of(_FLOATS, _INTS, st.booleans(), _TEXT, _NUMERIC_TEXT)
HOSTILE = st.recursive(
    _SCALARS,
    lambda inner: st.one_of(st.lists(inner, max_size=4),
                            st.dictionaries(st.sampled_from(["a", "min", "max", "x"]), inner, max_size=3)),
    max_leaves=8,
)


def _plausible(kind: Kind) -> st.SearchStrategy[Any]:
    num = st.floats(min_value=-1e3, max_value=1e5, allow_nan=False)
    if kind is Kind.NUMBER:
        return st.one_of(num, st.floats(min_value=1e-3, max_value=100.0))
    if kind is Kind.TEXT:
        return st.one_of(st.sampled_from(["ur5", "panda", "point", "urdf", "elbow_up", "user"]), _TEXT)
    if kind is Kind.VEC3:
        return st.lists(num, min_size=2, max_size=4)
    if kind is Kind.NAMES:
        return st.lists(st.sampled_from(["j1", "wrist_1_joint", ""]), max_size=3)
    if kind is Kind.NUMBERS:
        return st.lists(num, max_size=3)
    if kind is Kind.BOX3:  # [[min, max]] * 3, sometimes malformed or reaching |φ| >= π
        small = st.floats(min_value=-4.0, max_value=4.0, allow_nan=False)
        return st.lists(st.lists(small, min_size=1, max_size=3), min_size=2, max_size=4)
    return st.one_of(st.fixed_dictionaries({}, optional={"min": num, "max": num}), st.lists(num, min_size=1,
                                                                                            max_size=3))


def _table(infos: tuple[Any, ...]) -> st.SearchStrategy[dict[str, Any]]:
    fields = {i.name: st.one_of(_plausible(i.kind), _plausible(i.kind), HOSTILE) for i in infos}
    # Required keys are usually there, optional ones sometimes; now and then an unknown key.
    return st.builds(
        lambda present, extra: {**present, **extra},
        st.fixed_dictionaries({}, optional=fields),
        st.dictionaries(st.sampled_from(["typo", "kpp", "Lambda_max"]), HOSTILE, max_size=1),
    )


def _limits() -> st.SearchStrategy[dict[str, Any]]:
    r = _plausible(Kind.RANGE)
    return st.fixed_dictionaries({}, optional={k: st.one_of(r, HOSTILE) for k in ("kp", "kd", "kf", "ki", "kz")})


_EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _valid_documents() -> list[dict[str, Any]]:
    import tomllib

    return [tomllib.loads(p.read_text(encoding="utf-8")) for p in sorted(_EXAMPLES.glob("*.toml"))]


@st.composite
def mutated_documents(draw: Any) -> dict[str, Any]:
    """A valid example with zero to two changes: a value replaced, a key dropped or added."""
    import copy

    doc = copy.deepcopy(draw(st.sampled_from(_valid_documents())))
    tables = problem_fields()
    for _ in range(draw(st.integers(0, 2))):
        table = draw(st.sampled_from(sorted(k for k in tables if k and k != "limits")))
        infos = tables[table]
        if not infos:
            continue
        info = draw(st.sampled_from(infos))
        target = doc.setdefault(table, {})
        if not isinstance(target, dict):
            continue
        action = draw(st.integers(0, 3))
        if action == 0:
            target.pop(info.name, None)
        elif action == 1:
            target["typo_" + info.name] = draw(HOSTILE)
        else:
            target[info.name] = draw(st.one_of(_plausible(info.kind), HOSTILE))
    return doc


@st.composite
def free_documents(draw: Any) -> dict[str, Any]:
    """A problem document (a dict) built freely near the spec, with hostile values mixed in."""
    tables = problem_fields()
    doc: dict[str, Any] = {}
    if draw(st.booleans()):
        doc["name"] = draw(st.one_of(_TEXT, HOSTILE))
    # Keep a plant more often than not, so that deeper validation is reached.
    plant = draw(st.sampled_from(["bounds", "robot", "both", "none"]))
    if plant in ("bounds", "both"):
        doc["bounds"] = draw(_table(tables["bounds"]))
    if plant in ("robot", "both"):
        doc["robot"] = draw(_table(tables["robot"]))
        doc["workspace"] = draw(_table(tables["workspace"]))
    for name in ("environment", "task", "design", "simulation", "gains"):
        if draw(st.integers(0, 2)) == 0:
            doc[name] = draw(_table(tables[name]))
    if draw(st.integers(0, 3)) == 0:
        doc["limits"] = draw(_limits())
    if draw(st.integers(0, 9)) == 0:
        doc[draw(st.sampled_from(["boundz", "extra", "gains"]))] = draw(HOSTILE)
    return doc


# ----------------------------------------------------------------------------- TOML writer
_BARE = re.compile(r"\A[A-Za-z0-9_-]+\Z")


def _key(k: str) -> str:
    return k if _BARE.match(k) else json.dumps(k)


def toml_value(v: Any) -> str:
    """TOML text of a value (inline tables and arrays; nan and inf as TOML spells them)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def to_toml(doc: dict[str, Any]) -> str:
    """TOML text of a document: scalars first, then one ``[table]`` per dict value."""
    head = [f"{_key(k)} = {toml_value(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    body = []
    for k, v in doc.items():
        if isinstance(v, dict):
            body.append(f"[{_key(k)}]")
            body.extend(f"{_key(a)} = {toml_value(b)}" for a, b in v.items())
    return "\n".join(head + body) + "\n"


@st.composite
def problem_files(draw: Any) -> bytes:
    """Bytes of a problem file: TOML of a mutated example or a free document, sometimes damaged."""
    text = to_toml(draw(st.one_of(mutated_documents(), mutated_documents(), free_documents()))).encode("utf-8")
    damage = draw(st.integers(0, 9))
    if damage == 0:  # raw bytes spliced in (often not UTF-8, often not TOML)
        at = draw(st.integers(0, len(text)))
        text = text[:at] + draw(st.binary(min_size=1, max_size=6)) + text[at:]
    elif damage == 1:  # pathological nesting
        depth = draw(st.integers(5, 1500))
        text += b"deep = " + b"[" * depth + b"]" * depth + b"\n"
    elif damage == 2:  # truncated
        text = text[: draw(st.integers(0, len(text)))]
    return text


# ----------------------------------------------------------------------------- CLI arguments
_FLAG_TEXT = st.one_of(
    _NUMERIC_TEXT,
    st.sampled_from(["nan", "inf", "-inf", "1e308", "-1", "0", "1e-320", "true", "", " ", "1,2", "0x10",
                     "1_000", "9" * 400]),
    st.text(alphabet=string.printable, max_size=8),
)
_POS = st.floats(min_value=0.01, max_value=1e4).map(lambda x: f"{x:.6g}")


def _opt(flag: str, value: st.SearchStrategy[str]) -> st.SearchStrategy[list[str]]:
    return st.one_of(st.just([]), value.map(lambda v: [flag, v]))


def _maybe(v: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
    return st.one_of(v, v, v, _FLAG_TEXT)  # mostly plausible, sometimes hostile


#: Values near a certified design (the point-mass example's scale), so that deep paths run.
_NEAR = {
    "--kp": st.floats(500.0, 5000.0), "--kd": st.floats(50.0, 500.0), "--kf": st.floats(0.1, 5.0),
    "--ki": st.floats(1.0, 20.0), "--lambda-max": st.floats(5.0, 50.0), "--phi": st.floats(1.0, 30.0),
    "--lambda-min": st.floats(0.5, 5.0), "--k-min": st.floats(1e3, 2e4), "--k-max": st.floats(2e4, 1e5),
}
POINT_FILE = str(_EXAMPLES / "point_mass.toml")


def _plain(flag: str) -> st.SearchStrategy[str]:
    near = _NEAR.get(flag)
    near_text = _POS if near is None else near.map(lambda x: f"{x:.6g}")
    return st.one_of(near_text, near_text, near_text, _POS)


@st.composite
def flag_values(draw: Any, flags: list[tuple[Any, ...]]) -> list[str]:
    """The flags with plausible values; in about half of the cases one of them is hostile.

    Each entry is ``(flag, plausible values, required)`` or ``(flag, plausible values,
    required, hostile values)``: a required flag is rarely left out, an optional one is
    given half of the time. One hostile value at most per case keeps most cases past the
    parser, so that the commands' own checks and work are exercised. The hostile values
    default to any flag text; a flag whose stray value could start long work (``--runs
    999``) names its own.
    """
    # Hypothesis starts from small draws (0, False): the rare choices sit at the top of each
    # range, so that the early, simple cases are the plausible ones.
    bad = draw(st.integers(0, 2 * len(flags) - 1)) - len(flags)  # negative: none hostile
    out: list[str] = []
    for i, (flag, good, required, *hostile) in enumerate(flags):
        if i == bad:
            out += [flag, draw(hostile[0] if hostile else _FLAG_TEXT)]
        elif (draw(st.integers(0, 39)) < 39) if required else draw(st.booleans()):
            out += [flag, draw(good)]
    return out


def _gain_flags(required: bool = True) -> list[tuple[str, st.SearchStrategy[str], bool]]:
    return [(f, _plain(f), required) for f in ("--kp", "--kd", "--kf", "--ki")]


def _bound_flags(required: bool = True) -> list[tuple[str, st.SearchStrategy[str], bool]]:
    return [("--lambda-max", _plain("--lambda-max"), required), ("--phi", _plain("--phi"), required),
            ("--lambda-min", _plain("--lambda-min"), False)]


@st.composite
def stiffness_flags(draw: Any) -> list[str]:
    """``--k-min``/``--k-max``: none, or both (around the point-mass example's k = 2e4 N/m);
    now and then one alone, swapped, or one hostile."""
    kind = draw(st.integers(0, 9))
    if kind < 5:
        return []
    lo, hi = draw(_plain("--k-min")), draw(_plain("--k-max"))
    if kind == 5:
        return draw(st.sampled_from([["--k-min", lo], ["--k-max", hi]]))
    if kind == 6:
        return ["--k-min", hi, "--k-max", lo]
    if kind == 7:
        return ["--k-min", draw(_FLAG_TEXT), "--k-max", hi]
    return ["--k-min", lo, "--k-max", hi]


def _json(draw: Any) -> list[str]:
    return ["--json"] if draw(st.booleans()) else []


@st.composite
def check_args(draw: Any) -> list[str]:
    """``lyapforce check`` with plausible or hostile numbers for every flag."""
    flags = [*_gain_flags(), *_bound_flags(), ("--rho", _POS, False)]
    return ["check", *draw(flag_values(flags)), *draw(stiffness_flags()), *_json(draw)]


@st.composite
def tune_args(draw: Any) -> list[str]:
    """``lyapforce tune`` on raw bounds (flags or the point-mass file): no robot to bound."""
    if draw(st.booleans()):
        args = ["tune", POINT_FILE, *draw(flag_values(_bound_flags(False)))]
    else:
        args = ["tune", *draw(flag_values(_bound_flags()))]
        if "--lambda-max" not in args or "--phi" not in args:  # else the default UR5 problem
            args = ["tune", "--lambda-max", "30", "--phi", "10", *args[1:]]
    args += draw(stiffness_flags())
    args += draw(_opt("--solver", st.sampled_from(["CLARABEL", "CLARABEL", "SCS", "clarabel", "mosek"])))
    if draw(st.integers(0, 4)) == 4:
        args.append("--continuous")
    if draw(st.integers(0, 9)) == 9:  # only paths refused before the work (a report runs a job)
        args += ["--report", draw(st.sampled_from(["/dev/null/x", "/nonexistent/dir/r", POINT_FILE]))]
    return [*args, "--quiet", *_json(draw)]


@st.composite
def repair_args(draw: Any) -> list[str]:
    """``lyapforce repair`` of given gains, on raw bounds (flags or the point-mass file)."""
    head = ["repair", POINT_FILE] if draw(st.booleans()) else ["repair"]
    flags = [*_gain_flags(), *_bound_flags(required=len(head) == 1),
             ("--robustness", st.floats(1.0, 3.0).map(lambda x: f"{x:.3g}"), False),
             ("--norm", st.sampled_from(["l1", "l2", "linf", "L2", "max"]), False)]
    return [*head, *draw(flag_values(flags)), *draw(stiffness_flags()), "--quiet", *_json(draw)]


@st.composite
def campaign_args(draw: Any) -> list[str]:
    """``lyapforce campaign``: one to three short runs of the point model, in this process."""
    flags = [*_gain_flags(),
             ("--runs", st.integers(1, 3).map(str), True,
              st.sampled_from(["0", "-1", "1.5", "abc", str(10**23), "9" * 400, ""])),
             ("--duration", st.floats(0.002, 0.01).map(lambda x: f"{x:.3g}"), True,
              st.sampled_from(["0", "-1", "nan", "inf", "1e9", "1e-320", "x"])),
             ("--workers", st.just("0"), True, st.sampled_from(["100000", "-1", "x", "1e3", "9" * 400])),
             ("--seed", st.integers(0, 2**40).map(str), False),
             ("--scenario", st.sampled_from(["unplanned", "contact", "setpoint", "bounce"]), False),
             ("--controller", st.sampled_from(["paper", "full", "pid"]), False),
             ("--scheduler", st.sampled_from(["tls://127.0.0.1:8786", "127.0.0.1", "tcp://h:99999", ""]), False)]
    args = ["campaign", POINT_FILE, *draw(flag_values(flags))]
    if "--workers" not in args:  # a pool is never forked inside the fuzz run
        args += ["--workers", "0"]
    if "--scheduler" not in args and "--duration" not in args:
        args += ["--duration", "0.005"]
    return [*args, "--quiet", *_json(draw)]


@st.composite
def report_args(draw: Any) -> list[str]:
    """``lyapforce report`` with at least one bad output, so that it stops before the job."""
    bad_out = draw(st.sampled_from([
        ["--out", "/dev/null/x"], ["--out", POINT_FILE], ["--html", "r.txt"], ["--pdf", "/dev/full"],
        ["--html", "/nonexistent/dir/r.html"], ["--out", "d", "--html", "r.html"], ["--pdf", "/dev/null/r.pdf"],
    ]))
    head = ["report", POINT_FILE] if draw(st.booleans()) else ["report"]
    return [*head, *draw(flag_values(_gain_flags(False))), *bad_out, "--quick", "--quiet"]


@st.composite
def envelope_args(draw: Any) -> list[str]:
    """``lyapforce envelope`` of the point-mass example, without the confirming simulations."""
    flags = [*_gain_flags(False),
             ("--integral", st.sampled_from(["always", "in_contact", "clamped", "sometimes"]), False),
             ("--integral-limit", st.floats(0.1, 100.0).map(lambda x: f"{x:.3g}"), False),
             ("--contact-threshold", st.floats(0.1, 10.0).map(lambda x: f"{x:.3g}"), False)]
    return ["envelope", POINT_FILE, *draw(flag_values(flags)), "--no-confirm", "--quiet", *_json(draw)]


_SMALL_BOX = st.sampled_from(["0.3:0.31,0:0.01,0.1:0.11", "0.3:0.32,-0.01:0.01,0.1:0.12", "0.31:0.3,0:1,0:1"])


@st.composite
def proof_args(draw: Any) -> list[str]:
    """``lyapforce bounds --proof`` on a small box with a budget under a second."""
    flags = [("--workspace", _SMALL_BOX, True),
             ("--time-limit", st.sampled_from(["0.2", "0.5", "1"]), True,
              st.sampled_from(["0", "-1", "nan", "inf", "1e-320", "x"])),
             ("--max-boxes", st.integers(1, 40).map(str), True, st.sampled_from(["0", "-1", "1.5", "x"])),
             ("--tol", st.sampled_from(["0.05", "0.5", "1e-9"]), False),
             ("--x-inf", st.sampled_from(["0.305,0.005,0.105", "1,2", "9,9,9"]), False)]
    robot = draw(st.sampled_from(["point", "point", "point", "ur5"]))
    args = ["bounds", "--proof", "--robot", robot, "--no-refine", *draw(flag_values(flags))]
    for flag, default in (("--time-limit", "0.5"), ("--max-boxes", "20"), ("--workspace", "0.3:0.31,0:0.01,0.1:0.11")):
        if flag not in args:  # never the default budget (120 s) or box
            args += [flag, default]
    return [*args, "--quiet", *_json(draw)]


@st.composite
def bounds_args(draw: Any) -> list[str]:
    """``lyapforce bounds`` kept small (<= 16 samples, no refinement)."""
    args = ["bounds", "--no-refine", "--samples", str(draw(st.integers(0, 16))), "--quiet"]
    flags = [
        ("--robot", st.sampled_from(["ur5", "point", "panda", "point", "nosuch", "UR5"]), False),
        ("--seed", st.integers(0, 2**70).map(str), False),
        ("--e-max", st.floats(0.001, 0.1).map(str), False),
        ("--safety-factor", st.floats(1.0, 3.0).map(str), False),
        ("--lock-values", st.sampled_from([",,,", "0,1", "nan", "", "1e400", "0,0,0"]), False),
        ("--workspace", st.sampled_from(["0.3:0.5,-0.1:0.1,0.1:0.2", "0.5:0.3,0:1,0:1", "1:2", "a:b,c:d,e:f",
                                         "0:0,0:0,0:0", "nan:1,0:1,0:1", "-1e308:1e308,0:1,0:1"]), False),
    ]
    return [*args, *draw(flag_values(flags)), *_json(draw)]


@st.composite
def simulate_args(draw: Any) -> list[str]:
    """``lyapforce simulate`` with given gains and at most 0.02 s simulated."""
    args = ["simulate", "--kp", "2000", "--kd", "200", "--kf", "1", "--ki", "5", "--quiet"]
    flags = [("--duration", st.floats(0.001, 0.02).map(str), True,
              st.sampled_from(["0", "-1", "nan", "inf", "1e9", "1e-320", "x", "9" * 400])),
             ("--sample-period", st.one_of(st.floats(1e-4, 0.01).map(str),
                                           st.sampled_from(["1e-12", "0", "-1", "nan"])), False),
             ("--seed", st.integers(0, 10).map(str), False)]
    args += draw(flag_values(flags))
    if "--duration" not in args:  # never the default 5 s
        args += ["--duration", "0.01"]
    return [*args, *_json(draw)]


COMMANDS = ("derive", "check", "tune", "repair", "bounds", "simulate", "envelope", "campaign", "report",
            "export", "validate")


@st.composite
def usage_error_args(draw: Any) -> list[str]:
    """Any command with an unknown option, a stray argument or a bad file path (parse-time errors)."""
    cmd = draw(st.sampled_from(COMMANDS))
    kind = draw(st.integers(0, 2))
    if kind == 0:
        return [cmd, "--" + draw(st.text(alphabet=string.ascii_lowercase, min_size=1, max_size=8)) + "-x", "1"]
    if kind == 1:
        return [cmd, "--json", "--json", "--no-such-flag"]
    return [cmd, "/nonexistent/" + draw(st.text(alphabet=string.ascii_letters, min_size=1, max_size=6)) + ".toml"]


#: Every generator of CLI arguments, by command.
ARGUMENT_STRATEGIES = {
    "check": check_args(), "tune": tune_args(), "repair": repair_args(), "bounds": bounds_args(),
    "bounds --proof": proof_args(), "simulate": simulate_args(), "envelope": envelope_args(),
    "campaign": campaign_args(), "report": report_args(), "usage": usage_error_args(),
}
CLI_ARGS = st.one_of(*ARGUMENT_STRATEGIES.values())
#: The default suite's mix: no simulations of a robot (their first run loads and certifies one).
CLI_ARGS_FAST = st.one_of(*(v for k, v in ARGUMENT_STRATEGIES.items() if k != "simulate"))


# ----------------------------------------------------------------------------- the judgement
def _no_nan(text: str) -> Any:
    def refuse(name: str) -> Any:
        raise AssertionError(f"JSON output holds {name}")

    return json.loads(text, parse_constant=refuse)


_FIELD = re.compile(r"^error: ([A-Za-z_][\w.\[\]-]*|--[\w-]+)( [^:]*)?:")
# Or, inside the message: an option (--workspace) or a problem-file table (workspace, robot).
_NAMES_A_FIELD = re.compile(r"--[a-z][\w-]*|\b(" + "|".join(k for k in problem_fields() if k) + r")\b")


# A parse error ends with the hint `(see 'lyapforce CMD --help').`; before it, it names the option
# or argument concerned (or says what was unexpected).
_PARSE_HINT = re.compile(r" \(see '[^']*--help'\)\.$")
_NAMES_PARSED = re.compile(
    r"'--?[\w-]+'|'[A-Za-z_]+'|no such option|got unexpected extra|invalid value|does not exist", re.IGNORECASE,
)


def run_case(args: list[str], *, file_bytes: bytes | None = None, tmp: Path | None = None) -> str:
    """Run one case in-process and assert the contract; return its outcome label.

    Parameters
    ----------
    args : list of str
        The arguments (``"{file}"`` is replaced by the problem file's path).
    file_bytes : bytes, optional
        The problem file to write first.
    tmp : Path, optional
        Folder for the problem file.

    Returns
    -------
    str
        ``"ok"``, ``"input error"``, ``"usage error"``, ``"failure"`` (exit 1, one line),
        ``"not certified"`` (``check``'s exit 1, the verdict printed) or ``"proof
        incomplete"`` (exit 3 of ``bounds --proof``: a budget ran out).
    """
    path = None
    if file_bytes is not None:
        assert tmp is not None
        path = tmp / "fuzz.toml"
        path.write_bytes(file_bytes)
        args = [str(path) if a == "{file}" else a for a in args]
    return judge(args, runner.invoke(app, args), path)


def judge(args: list[str], r: Any, path: Path | None = None) -> str:
    """The contract of :func:`run_case` on the result ``r`` of ``runner.invoke(app, args)``."""
    assert r.exception is None or isinstance(r.exception, SystemExit), (
        f"{args}: traceback {type(r.exception).__name__}: {r.exception}"
    )
    proof = "--proof" in args
    assert r.exit_code in ((0, 1, 2, 3) if proof else (0, 1, 2)), f"{args}: exit {r.exit_code}"
    assert "Traceback" not in r.output, f"{args}: {r.output[-500:]}"
    err = [line for line in r.stderr.splitlines() if not line.startswith("warning: ")]
    if r.exit_code == 0:
        if "--json" in args:
            _no_nan(r.stdout)
        return "ok"
    ours = [line for line in err if line.startswith("error: ")]
    if ours:  # lyapforce's own error: exactly one line, naming a field, option or path
        assert len(ours) == 1, f"{args}: {err}"
        line = ours[0]
        _json_error_contract(args, r, line)
        hint = _PARSE_HINT.search(line)
        if hint:  # a parse error of the command line (click's), printed as one line too
            assert r.exit_code == 2, f"{args}: exit {r.exit_code}: {line}"
            assert _NAMES_PARSED.search(line[:hint.start()]), f"{args}: {line}"  # not just the --help hint
            return "usage error"
        named = (bool(_FIELD.match(line)) or bool(_NAMES_A_FIELD.search(line))
                 or (path is not None and str(path) in line))
        assert named or r.exit_code in (1, 3), f"{args}: names no field or path: {line}"
        return {2: "input error", 3: "proof incomplete"}.get(r.exit_code, "failure")
    if r.exit_code == 1 and args[0] == "check":  # valid input, gains not certified: the verdict says so
        if "--json" in args:  # (41)-(43) fail, or a digital loop at the problem's T is unstable
            doc = _no_nan(r.stdout)
            assert doc["certified"] is False or doc["sample_period_status"] == "violated", f"{args}: {r.stdout[-300:]}"
        else:
            head = r.stdout.splitlines()[0] if r.stdout else ""
            assert head.startswith("verdict: NOT certified") and "(exit code 1)" in head, f"{args}: {r.stdout[-300:]}"
        return "not certified"
    # Without an `error:` line, only the help page of a bare `lyapforce` (exit 2, click's rule).
    assert r.exit_code == 2, f"{args}: exit {r.exit_code} without a message: {r.output[-300:]}"
    assert r.output.startswith("Usage:") and "Commands:" in r.output, f"{args}: {r.output[-400:]}"
    return "usage error"


#: The commands that take ``--json`` (each has a schema of its document).
_JSON_COMMANDS = ("validate", "derive", "bounds", "check", "tune", "repair", "envelope", "simulate", "campaign",
                  "export")


def _json_error_contract(args: list[str], r: Any, line: str) -> None:
    """With ``--json``, an error leaves one JSON document on stdout: the error's (its message the
    stderr line's), or the command's own when it was printed before the error (a proof out of
    budget, a report that failed after the design)."""
    asked = "--json" in (args[: args.index("--")] if "--" in args else args)
    if not (asked and args and args[0] in _JSON_COMMANDS):
        return
    doc = _no_nan(r.stdout)
    if isinstance(doc.get("error"), dict):
        assert doc["error"]["message"].startswith(line.removeprefix("error: ")), f"{args}: {doc['error']} vs {line}"
        assert doc["exit_code"] == r.exit_code, f"{args}: {doc}"


def tally() -> Counter[str]:
    """A fresh outcome counter."""
    return Counter()


# ----------------------------------------------------------------------------- issue 25: hardening
# Cases whose verdict is known in advance: each generator returns a :class:`Case` saying whether
# the input must be refused (exit 2, with a message matching ``said``) or accepted; judged by
# :func:`run_expected`, which counts an accepted bad input as a failure of the contract.
from dataclasses import dataclass, field  # noqa: E402


@dataclass(frozen=True)
class Case:
    """A CLI case with files to write first (``{dir}`` in ``args`` is their folder) and its
    expected verdict: ``refused`` True (exit 2, one error line matching ``said``), False
    (accepted: exit 0, 1 or 3) or None (either, judged by :func:`run_case` alone)."""

    kind: str
    args: list[str]
    files: dict[str, bytes] = field(default_factory=dict)
    refused: bool | None = None
    said: str = ""


_UR5_URDF_TEXT: list[str] = []


def _ur5_urdf() -> str:
    if not _UR5_URDF_TEXT:
        from lyapforce.plant.robots import example_robot_data_dir

        _UR5_URDF_TEXT.append((example_robot_data_dir() / "ur_description" / "urdf" / "ur5_robot.urdf").read_text())
    return _UR5_URDF_TEXT[0]


_INERTIAL = re.compile(r'(<link name="(shoulder_link|upper_arm_link|forearm_link|wrist_1_link)">'
                       r'(?:(?!</link>)[\s\S])*?<inertial>\s*'
                       r'<mass value=")([^"]*)("/>\s*<origin[^>]*/>\s*<inertia )([^/]*)(/>)')
_MOVING_LINKS = ("shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link")
_ACTIVE = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint")
_LOCKED = ("wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
_UNREADABLE = st.sampled_from(["nan", "inf", "-inf", "NaN", "1e999", "abc", "", "0x10", "1,5"])


def _with_inertial(text: str, link: str, mass: str | None, moments: dict[str, str]) -> str:
    def repl(m: re.Match[str]) -> str:
        if m.group(2) != link:
            return m.group(0)
        attrs = dict(re.findall(r'(\w+)="([^"]*)"', m.group(5)))
        attrs.update(moments)
        body = " ".join(f'{k}="{v}"' for k, v in attrs.items())
        return f"{m.group(1)}{m.group(3) if mass is None else mass}{m.group(4)}{body} {m.group(6)}"

    out = _INERTIAL.sub(repl, text)
    assert out != text or (mass is None and not moments), link
    return out


@st.composite
def urdf_cases(draw: Any) -> Case:
    """A UR5 URDF with one link's inertial element unreadable, physically impossible or valid,
    or a mimic joint, bounded over a small box (4 samples): bad ones must be refused."""
    text = _ur5_urdf()
    link = draw(st.sampled_from(_MOVING_LINKS))
    kind = draw(st.sampled_from(["unreadable mass", "unreadable inertia", "negative mass", "zero mass",
                                 "indefinite", "triangle", "valid", "mimic active", "mimic locked"]))
    refused, said = True, ""
    if kind == "unreadable mass":
        text, said = _with_inertial(text, link, draw(_UNREADABLE), {}), rf"link '{link}' has an unreadable <mass"
    elif kind == "unreadable inertia":
        k = draw(st.sampled_from(["ixx", "ixy", "iyy", "izz"]))
        text, said = _with_inertial(text, link, None, {k: draw(_UNREADABLE)}), rf"link '{link}' has an unreadable <inertia {k}>"
    elif kind == "negative mass":
        m = draw(st.floats(min_value=1e-6, max_value=1e300)) * -1
        text, said = _with_inertial(text, link, repr(m), {}), rf"link '{link}': mass .* is negative"
    elif kind == "zero mass":
        text, said = _with_inertial(text, link, draw(st.sampled_from(["0", "0.0", "-0"])), {}), \
            rf"link '{link}': mass is 0 kg but the inertia is not zero"
    elif kind == "indefinite":
        v = -draw(st.floats(min_value=1e-6, max_value=10.0))
        text, said = _with_inertial(text, link, None, {"iyy": repr(v)}), rf"link '{link}': inertia is not positive definite"
    elif kind == "triangle":
        text, said = _with_inertial(text, link, None, {"ixx": "0.01", "iyy": "0.01", "izz": "0.5"}), \
            rf"link '{link}': inertia violates the triangle inequality"
    elif kind == "valid":  # a physical change: the check must let it through
        scale = draw(st.floats(min_value=0.5, max_value=2.0))
        text = _with_inertial(text, link, f"{3.0 * scale:.6g}", {"ixx": "0.02", "iyy": "0.02", "izz": "0.01"})
        refused = False
    elif kind == "mimic active":
        j, lead = draw(st.sampled_from(_ACTIVE)), draw(st.sampled_from(_ACTIVE + _LOCKED))
        text = text.replace(f'<joint name="{j}" type="revolute">', f'<joint name="{j}" type="revolute">'
                                                                   f'<mimic joint="{lead}"/>', 1)
        said = rf"joint '{j}' mimics joint '{lead}'"
    else:  # a mimic between two locked joints: locked at their values, it moves nothing
        j = draw(st.sampled_from(_LOCKED[1:]))
        text = text.replace(f'<joint name="{j}" type="revolute">', f'<joint name="{j}" type="revolute">'
                                                                   '<mimic joint="wrist_1_joint"/>', 1)
        refused = False
    args = ["bounds", "--urdf", "{dir}/arm.urdf", "--frame", "tool0", "--lock", ",".join(_LOCKED),
            "--workspace", "0.38:0.42,-0.02:0.02,0.12:0.14", "--samples", "4", "--no-refine", "--quiet", "--json"]
    return Case(f"urdf {kind}", args, {"arm.urdf": text.encode()}, refused, said)


@st.composite
def budget_cases(draw: Any) -> Case:
    """``bounds --proof`` with a gap target or time budget that proves nothing (refused before any
    work), or a meaningful one on the point model's small box (accepted)."""
    box = ["--robot", "point", "--workspace", "0.3:0.31,0:0.01,0.1:0.11", "--max-boxes", "20", "--quiet"]
    kind = draw(st.sampled_from(["tol", "time", "good"]))
    if kind == "tol":
        v = draw(st.one_of(st.sampled_from(["1", "10", "1e308", "nan", "inf", "-inf", "0", "-1", "1.0000001"]),
                           st.floats(min_value=1.0, max_value=1e300).map(repr)))
        return Case("proof tol", ["bounds", "--proof", "--tol", v, "--time-limit", "0.5", *box], refused=True,
                    said=r"^error: --tol: ")
    if kind == "time":
        v = draw(st.one_of(st.sampled_from(["inf", "1e308", "nan", "-inf", "0", "-1", "864001"]),
                           st.floats(min_value=864000.5, max_value=1e308).map(repr)))
        return Case("proof time", ["bounds", "--proof", "--time-limit", v, *box], refused=True,
                    said=r"^error: --time-limit: ")
    tol = draw(st.sampled_from(["0.05", "0.5", "0.999"]))
    return Case("proof good", ["bounds", "--proof", "--tol", tol, "--time-limit", "1", *box, *_json(draw)],
                refused=False)


_LABEL = st.text(alphabet=string.ascii_lowercase + string.digits, min_size=1, max_size=8)


@st.composite
def scheduler_cases(draw: Any) -> Case:
    """``campaign --scheduler`` with a host name no resolver takes (refused before any network)."""
    kind = draw(st.integers(0, 3))
    if kind == 0:  # an empty label, first or between two (a trailing dot is a valid absolute name)
        labels = draw(st.lists(_LABEL, min_size=1, max_size=3))
        at = draw(st.integers(0, len(labels) - 1))
        host = ".".join(labels[:at] + [""] + labels[at:])
    elif kind == 1:  # a label of 64 to 200 characters
        host = draw(_LABEL) + "." + "a" * draw(st.integers(64, 200)) + ".com"
    elif kind == 2:  # more than 253 characters in all
        host = ".".join(["abcdefghij"] * draw(st.integers(24, 60)))
    else:
        host = draw(st.sampled_from(["a..b", ".", "..", "x..", "." * 5]))
    port = draw(st.integers(1, 65535))
    return Case("scheduler host", ["campaign", POINT_FILE, "--scheduler", f"tcp://{host}:{port}", "--runs", "2",
                                   "--kp", "2000", "--kd", "200", "--kf", "1", "--ki", "5", "--quiet"],
                refused=True, said=r"^error: --scheduler: cannot resolve the host name ")


@st.composite
def dotted_key_cases(draw: Any) -> Case:
    """The point-mass example with one dotted key of 2 to 40,000 parts added (as a table header,
    a key or inside an inline table, bare or quoted parts): more than 32 refused, with its line."""
    base = Path(POINT_FILE).read_text()
    parts = draw(st.one_of(st.integers(2, 40), st.integers(33, 40_000)))
    quoted = draw(st.booleans())
    part = '"p.q"' if quoted else "p"
    key = ".".join([part] * parts)
    where = draw(st.sampled_from(["header", "key", "inline"]))
    line = {"header": f"[{key}]\nx = 1", "key": f"{key} = 1", "inline": f"zz = {{ {key} = 1 }}"}[where]
    text = base + "\n" + line + "\n"
    n = base.count("\n") + 2
    refused = parts > 32
    said = rf"line {n}: a dotted key of more than 32 parts" if refused else ""
    # 32 parts or fewer: past the pre-scan, refused later as an unknown key (judged by run_case)
    return Case(f"dotted key {where}", ["validate", "{dir}/p.toml"], {"p.toml": text.encode()},
                True if refused else None, said)


#: The generators of issue 25's inputs, by kind (the damaged cache entries have their own
#: test: they need a cache folder; huge sensor delays belong to the sensor chain's own work).
HARDENING_CASES = st.one_of(urdf_cases(), budget_cases(), scheduler_cases(), dotted_key_cases())


def run_expected(case: Case, tmp: Path) -> str:
    """Write the case's files into ``tmp``, run it (:func:`run_case`), and check its verdict.

    Returns
    -------
    str
        The outcome label of :func:`run_case`.

    Raises
    ------
    AssertionError
        A bad input accepted (exit other than 2), a good one refused, or the message not
        matching ``said``.
    """
    for name, data in case.files.items():
        (tmp / name).write_bytes(data)
    args = [a.replace("{dir}", str(tmp)) for a in case.args]
    r = runner.invoke(app, args)
    outcome = judge(args, r)
    if case.refused is True:
        assert r.exit_code == 2, f"accepted bad input ({case.kind}): {args}: exit {r.exit_code}: {r.output[-300:]}"
        line = next(ln for ln in r.stderr.splitlines() if ln.startswith("error: "))
        assert re.search(case.said, line), f"{case.kind}: {args}: {line}"
    elif case.refused is False:
        assert r.exit_code != 2, f"refused good input ({case.kind}): {args}: {r.stderr[-300:]}"
    return outcome
