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
    r = runner.invoke(app, args)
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
        if "--json" in args:
            assert _no_nan(r.stdout)["certified"] is False, f"{args}: {r.stdout[-300:]}"
        else:
            assert "NOT certified (exit code 1)" in r.stdout, f"{args}: {r.stdout[-300:]}"
        return "not certified"
    # Without an `error:` line, only the help page of a bare `lyapforce` (exit 2, click's rule).
    assert r.exit_code == 2, f"{args}: exit {r.exit_code} without a message: {r.output[-300:]}"
    assert r.output.startswith("Usage:") and "Commands:" in r.output, f"{args}: {r.output[-400:]}"
    return "usage error"


def tally() -> Counter[str]:
    """A fresh outcome counter."""
    return Counter()
