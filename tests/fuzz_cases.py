"""Hypothesis strategies for hostile CLI input, and the one runner that judges a case.

Used by ``tests/test_fuzz.py`` (bounded in the default suite, deep behind ``-m fuzz``) and
by ``benchmarks/bench_fuzz.py`` (cases per second and outcome counts).

A case is a list of CLI arguments (and, for problem files, the file's bytes). Only
commands that cannot start long work are generated: ``validate`` (reads a problem file),
``check`` (a closed-form certificate), ``bounds`` with at most 16 samples and no
refinement, ``simulate`` with given gains and at most 0.02 s of simulated time, and
usage errors of every command. The judgement (:func:`run_case`) is what issue 12 asks for:
no traceback, exit code in {0, 1, 2}, on exit 2 a message naming a field, an option or a
path, and no NaN or infinity in any JSON output.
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


@st.composite
def check_args(draw: Any) -> list[str]:
    """``lyapforce check`` with plausible or hostile numbers for every flag."""
    args = ["check"]
    for flag in ("--kp", "--kd", "--kf", "--ki", "--lambda-max", "--phi"):
        if draw(st.integers(0, 39)):  # a required flag is rarely left out
            args += [flag, draw(_maybe(_POS))]
    for flag in ("--lambda-min", "--rho", "--k-min", "--k-max"):
        args += draw(_opt(flag, _maybe(_POS)))
    if draw(st.booleans()):
        args.append("--json")
    return args


@st.composite
def bounds_args(draw: Any) -> list[str]:
    """``lyapforce bounds`` kept small (<= 16 samples, no refinement)."""
    args = ["bounds", "--no-refine", "--samples", str(draw(st.integers(0, 16))), "--quiet"]
    args += draw(_opt("--robot", st.sampled_from(["ur5", "point", "panda", "nosuch", "UR5"])))
    args += draw(_opt("--seed", st.one_of(st.integers(-5, 2**70).map(str), _FLAG_TEXT)))
    args += draw(_opt("--e-max", _maybe(st.floats(0.001, 0.1).map(str))))
    args += draw(_opt("--safety-factor", _maybe(st.floats(0.5, 3.0).map(str))))
    args += draw(_opt("--lock-values", st.sampled_from([",,,", "0,1", "nan", "", "1e400"])))
    args += draw(_opt("--workspace", st.one_of(
        st.sampled_from(["0.3:0.5,-0.1:0.1,0.1:0.2", "0.5:0.3,0:1,0:1", "1:2", "a:b,c:d,e:f",
                         "0:0,0:0,0:0", "nan:1,0:1,0:1", "-1e308:1e308,0:1,0:1"]), _FLAG_TEXT)))
    if draw(st.booleans()):
        args.append("--json")
    return args


@st.composite
def simulate_args(draw: Any) -> list[str]:
    """``lyapforce simulate`` with given gains and at most 0.02 s simulated."""
    args = ["simulate", "--kp", "2000", "--kd", "200", "--kf", "1", "--ki", "5", "--quiet"]
    args += ["--duration", draw(st.one_of(st.floats(0.001, 0.02).map(str), _FLAG_TEXT))]
    args += draw(_opt("--sample-period", st.one_of(st.floats(1e-4, 0.01).map(str),
                                                   st.sampled_from(["1e-12", "0", "-1", "nan"]))))
    args += draw(_opt("--seed", st.one_of(st.integers(-3, 10).map(str), _FLAG_TEXT)))
    if draw(st.booleans()):
        args.append("--json")
    return args


COMMANDS = ("derive", "check", "tune", "repair", "bounds", "simulate", "campaign", "report", "validate")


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


CLI_ARGS = st.one_of(check_args(), bounds_args(), simulate_args(), usage_error_args())
#: The default suite's mix: no simulations (their first run loads and certifies a robot).
CLI_ARGS_FAST = st.one_of(check_args(), bounds_args(), usage_error_args())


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
        ``"ok"``, ``"input error"``, ``"usage error"`` or ``"failure"`` (exit 1, one line).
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
    assert r.exit_code in (0, 1, 2), f"{args}: exit {r.exit_code}"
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
        assert named or r.exit_code == 1, f"{args}: names no field or path: {line}"
        return "input error" if r.exit_code == 2 else "failure"
    # Without an `error:` line, only the help page of a bare `lyapforce` (exit 2, click's rule).
    assert r.exit_code == 2, f"{args}: exit {r.exit_code} without a message: {r.output[-300:]}"
    assert r.output.startswith("Usage:") and "Commands:" in r.output, f"{args}: {r.output[-400:]}"
    return "usage error"


def tally() -> Counter[str]:
    """A fresh outcome counter."""
    return Counter()
