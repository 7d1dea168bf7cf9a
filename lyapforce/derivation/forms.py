"""The derivation's numeric forms and report, loaded without sympy when the package ships them.

Every fresh process used to re-run the sympy derivation of :mod:`lyapforce.derivation.symbolic` (about
1.6 s) before it could evaluate one condition. The derivation's *results* — the Python
source of every lambdified form and the report of ``lyapforce derive`` (equations, errata
verdicts, LaTeX) — are therefore generated once, by :mod:`lyapforce.derivation.codegen` from a fresh
:func:`~lyapforce.derivation.symbolic.derive`, into the module ``lyapforce/derivation/_derived.py`` shipped with the
package. A test regenerates that module and requires it to equal the shipped text, so the
shipped results are the derivation's, verdict for verdict.

They are trusted only after two checks at load, both against what is on disk now:

* the SHA-256 of the derivation's source (:data:`DERIVATION_SOURCES`: ``symbolic.py``,
  ``paper.py``, ``codegen.py``, ``general.py``)
  must equal the hash recorded in the shipped module: an edited derivation is re-run, never
  answered from stale results;
* the SHA-256 of the shipped module's own body must equal the hash in its first line: a
  truncated or hand-edited file is ignored. The checked bytes are the bytes that run.

When either fails (or the file is missing), :func:`numeric_forms` and
:func:`derivation_report` fall back to running the derivation in this process (sympy), and
:func:`shipped_status` says why. Nothing is unpickled; the shipped module is plain source.

This module imports neither sympy nor anything that does, so ``lyapforce check`` stays fast.
"""

from __future__ import annotations

import functools
import hashlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from lyapforce.errors import SpecError

__all__ = [
    "ARRAY_ARGUMENTS",
    "STATE_SCALARS",
    "SCALAR_ARGUMENTS",
    "NumericForm",
    "NumericForms",
    "ControlLaws",
    "ShippedStatus",
    "shipped_status",
    "load_shipped",
    "shipped_forms",
    "source_hash",
    "body_hash",
    "header_line",
    "DERIVATION_SOURCES",
    "SHIPPED_MODULE",
]


@dataclass(frozen=True)
class EquationCheck:
    """Printed against derived, for one numbered equation (a plain record, no sympy: the main
    job reads the shipped derivation's rows into it; :mod:`lyapforce.derivation.symbolic` makes them).

    Attributes
    ----------
    eq : str
        Equation number.
    agrees : bool
        Whether the derivation reproduces the printed equation (after the OCR repairs
        stated in the note).
    printed : str
        Plain-text reading of the print (from :mod:`lyapforce.derivation.paper`).
    derived : str
        Plain-text form of what the derivation gives.
    note : str
        One line on the verdict.
    assumption : str
        An assumption the result needs and the paper does not state; empty if none.
    printed_latex : str
        The print as LaTeX (OCR).
    derived_latex : str
        The derived form as LaTeX.
    """

    eq: str
    agrees: bool
    printed: str
    derived: str
    note: str
    assumption: str = ""
    printed_latex: str = ""
    derived_latex: str = ""

#: Array arguments the numeric forms take besides the scalars of
#: :data:`lyapforce.derivation.symbolic.SYMBOLS`: name -> shape. ``B``, ``Binv`` (B⁻¹ written with its
#: own symbols, as in F (27)) and ``B6`` (the 6×6 B of the whole arm) are symmetric (only the
#: upper triangle is read); ``n`` must be a
#: unit vector (the forms are reduced with ``nᵀn = 1``); ``xdot``, ``e`` (m/s, m) and ``s_n``
#: (m·s) are the coordinates z of (25); ``x0``, ``x_d`` (m), ``f_dn`` (N) and
#: ``w = ∫₀ᵗ Δf dτ`` (N·s) are the plane, the set points and the force integral of (16).
ARRAY_ARGUMENTS: dict[str, tuple[int, ...]] = {
    "B": (3, 3),
    "B6": (6, 6),
    "Binv": (3, 3),
    "n": (3,),
    "xdot": (3,),
    "e": (3,),
    "x0": (3,),
    "x_d": (3,),
    "w": (3,),
}

#: Scalar arguments of the state and the task (not symbols of the conditions).
STATE_SCALARS: tuple[str, ...] = ("s_n", "f_dn")

#: The keyword names of the conditions' scalar symbols (the keys of
#: :data:`lyapforce.derivation.symbolic.SYMBOLS`, which the derivation checks against this tuple).
SCALAR_ARGUMENTS: tuple[str, ...] = (
    "kp", "kd", "kf", "ki", "rho", "lambda_max", "lambda_min", "phi", "beta", "k",
)

#: The files whose content *is* the derivation (relative to the package): the shipped
#: results are valid only for the exact bytes they were generated from.
DERIVATION_SOURCES: tuple[str, ...] = ("symbolic.py", "paper.py", "codegen.py", "general.py")

#: The generated module holding the shipped results (relative to the package).
SHIPPED_MODULE = "_derived.py"

_PACKAGE = Path(__file__).resolve().parent
_HEADER = "# lyapforce-derived sha256="


class NumericForm:
    """A lambdified (numpy) form of a derived expression, called with keyword arguments.

    Keywords are the names of :data:`SCALAR_ARGUMENTS`, of :data:`ARRAY_ARGUMENTS` (arrays
    whose trailing axes have the stated shape) and of :data:`STATE_SCALARS`; extra keywords
    are ignored; leading axes broadcast. The compiled function (one function of all the
    expression's entries, common subexpressions eliminated) is built on the first call.

    Parameters
    ----------
    name : str
        What the form computes (for messages).
    kind : str
        ``"value"`` (float array), ``"condition"`` (bool array, ``expr > 0``) or ``"matrix"``.
    where : tuple of (str, tuple of int)
        For each positional argument of the function: the keyword it is read from and the
        index into that keyword's array (``()`` for a scalar).
    shape : tuple of int
        ``()`` for a scalar form, else the matrix shape (a column vector gives ``(rows,)``).
    build : callable
        ``build() -> function``; called once, on the first evaluation.
    """

    def __init__(
        self,
        name: str,
        kind: str,
        where: tuple[tuple[str, tuple[int, ...]], ...],
        shape: tuple[int, ...],
        build: Callable[[], Callable[..., Any]],
    ) -> None:
        self.name = name
        self.kind = kind
        self._where = tuple((a, tuple(i)) for a, i in where)
        #: The keyword arguments the form needs, sorted.
        self.args: tuple[str, ...] = tuple(sorted({w[0] for w in self._where}))
        self.shape: tuple[int, ...] = tuple(shape)
        self._build = build
        self._compiled: Any = None

    @property
    def _fn(self) -> Any:
        """The compiled function, built on first use (once): a process that never evaluates
        a form does not pay for building it."""
        if self._compiled is None:
            self._compiled = self._build()
        return self._compiled

    def __repr__(self) -> str:
        return f"NumericForm({self.name!r}, args={self.args}, kind={self.kind!r})"

    def __call__(self, **kwargs: Any) -> np.ndarray:
        """Evaluate at the given keyword values (see :data:`ARRAY_ARGUMENTS`)."""
        missing = [a for a in self.args if a not in kwargs]
        if missing:
            raise SpecError(missing[0], f"{self.name} needs keyword arguments {list(self.args)}; missing {missing}.")
        arrays: dict[str, np.ndarray] = {}
        batch: list[tuple[int, ...]] = []
        for a in self.args:
            v = np.asarray(kwargs[a], dtype=float)
            tail = ARRAY_ARGUMENTS.get(a, ())
            if tail and v.shape[v.ndim - len(tail):] != tail:
                raise SpecError(a, f"{self.name}: {a} must have trailing shape {tail}, got {v.shape}.")
            arrays[a] = v
            batch.append(v.shape[: v.ndim - len(tail)])
        shape = np.broadcast_shapes(*batch) if batch else ()
        vals = [arrays[a][(..., *idx)] if idx else arrays[a] for a, idx in self._where]
        if shape == ():  # one point: Python floats (numpy scalar arithmetic is several times slower)
            try:
                flat = np.array(self._fn(*(float(v) for v in vals)), dtype=float)
            except ArithmeticError:  # overflow or 1/0: numpy's inf/nan semantics instead
                flat = np.array(self._fn(*vals), dtype=float)
            if self.kind == "matrix":
                return flat.reshape(self.shape)
            return flat[0] > 0 if self.kind == "condition" else flat[0]
        outs = [np.broadcast_to(np.asarray(o, dtype=float), shape) for o in self._fn(*vals)]
        if self.kind == "matrix":
            return np.stack(outs, axis=-1).reshape(shape + self.shape)
        out = np.array(outs[0], dtype=float)
        return out > 0 if self.kind == "condition" else out


#: The groups of :class:`NumericForms`: attribute -> prefix of the forms' names.
_GROUPS: dict[str, str] = {
    "conditions": "condition ",
    "slack": "slack ",
    "rho_lower": "rho_lower ",
    "rho_upper": "rho_upper ",
    "blocks": "block ",
}


@dataclass(frozen=True)
class NumericForms(Mapping[str, NumericForm]):
    """Every lambdified form of the derivation, by name (see :func:`numeric_forms`).

    A mapping ``name -> NumericForm``, so that the forms can be listed, cached or compiled
    without knowing their names. The names:

    * ``"condition 41"``, ``"condition 42"``, ``"condition 43"``: bool arrays (the strict
      inequality of (41)–(43) holds); ``"slack 41"`` ...: ``lhs − rhs`` of the derived
      ``lhs > rhs`` (units of that condition).
    * ``"rho_lower 42"``, ``"rho_upper 41"``, ``"rho_upper 43"``: the ends of the ρ window, 1/s.
    * ``"block Q38"``, ``"block P40_xe"``, ``"block P40_s"``: 2×2 blocks of (38) and (40).
    * ``"sdot_coefficient"``: ``k (ρ k'_F − k_I)`` of (36)/(38).
    * ``"F0"``: the 7×7 closed-loop matrix F of (27) at ``ẋ = 0`` (``C = 0``), in ``Binv``.
    * ``"P"``: the 7×7 Lyapunov matrix of (30), in ``B``.
    * ``"P6"``: the 13×13 Lyapunov matrix of (30) at m = 6 (the whole arm, x = (p, L·φ), the
      normal ``n = (n_p, 0)``; :func:`lyapforce.derivation.general.derive_general`), in ``B6``
      (6×6) and ``n`` (the three components of n_p), on ``z = (ẋ, e, s_n)`` of 13 coordinates.
    * ``"V"``: ``V = ½ zᵀ P z`` of (29) (= (39) with ``ṡ_n = nᵀe``), in ``xdot``, ``e``, ``s_n``.
    * ``"x_inf"``: the equilibrium (12), in ``n``, ``x0``, ``x_d``, ``f_dn``, ``k``.
    * ``"s_n"``: the integral coordinate of (22) from the force integral ``w`` (19), (22).
    * ``"omega_inf"``: ω∞, the force integral ``w = n ω`` at the equilibrium (12), N·s.
    * ``"affine Q38"``, ``"affine P40_xe"``, ``"affine P40_s"``, ``"affine Q38_scaled"``:
      the blocks split as ``c_0 + c_kp k_P + c_kd k_D + c_kf k_F + c_ki k_I``, the five 2×2
      parts stacked (10×2), in ρ, λ_M, Φ, β only (see :func:`lyapforce.derivation.codegen.affine_parts`).
    * ``"charpoly normal"``, ``"charpoly tangential"``: the characteristic polynomials of the
      normal (cubic, (4,)) and tangential (quadratic, (3,)) channels of F₀ at ``B = βI``,
      coefficients highest power of s first (``det(sI − F₀) = normal · tangential² / β³``);
      ``"hurwitz normal"``, ``"hurwitz tangential"``: their Hurwitz determinants ``Δ_1 … Δ_m``;
      ``"routh_margin normal"``: ``Δ_2 / (Δ_1 a_2)``; ``"routh_k_limit"``: the root in k of the
      normal channel's ``Δ_2`` at ``β = λ_M``, N/m, a bound iff ``"routh_k_slope"``
      (``dΔ_2/dk`` there) is negative (see :func:`lyapforce.derivation.symbolic._isotropic_channels`).

    Attributes
    ----------
    forms : dict of str to NumericForm
        All forms, by the names above.
    source : str
        ``"shipped"`` (generated from this derivation's source and shipped with the package)
        or ``"derived"`` (the derivation ran in this process).
    """

    forms: dict[str, NumericForm]
    source: str = "derived"

    def __getitem__(self, name: str) -> NumericForm:
        return self.forms[name]

    def __iter__(self) -> Any:
        return iter(self.forms)

    def __len__(self) -> int:
        return len(self.forms)

    def _group(self, attr: str) -> dict[str, NumericForm]:
        prefix = _GROUPS[attr]
        return {k[len(prefix):]: f for k, f in self.forms.items() if k.startswith(prefix)}

    @functools.cached_property
    def conditions(self) -> dict[str, NumericForm]:
        """``"41"``, ``"42"``, ``"43"`` -> bool array (the strict inequality holds)."""
        return self._group("conditions")

    @functools.cached_property
    def slack(self) -> dict[str, NumericForm]:
        """Same keys -> ``lhs - rhs`` of the derived ``lhs > rhs``."""
        return self._group("slack")

    @functools.cached_property
    def rho_lower(self) -> dict[str, NumericForm]:
        """Lower ends of the ρ window keyed by condition (``"42"``), 1/s."""
        return self._group("rho_lower")

    @functools.cached_property
    def rho_upper(self) -> dict[str, NumericForm]:
        """Upper ends of the ρ window keyed by condition (``"41"``, ``"43"``), 1/s."""
        return self._group("rho_upper")

    @functools.cached_property
    def blocks(self) -> dict[str, NumericForm]:
        """``"Q38"``, ``"P40_xe"``, ``"P40_s"`` -> arrays of shape ``broadcast + (2, 2)``."""
        return self._group("blocks")

    @property
    def sdot_coefficient(self) -> NumericForm:
        """``k (ρ k'_F − k_I)``."""
        return self.forms["sdot_coefficient"]


# --------------------------------------------------------------------------- validation
@dataclass(frozen=True)
class ShippedStatus:
    """Whether the shipped results of the derivation may be used, and why not.

    Attributes
    ----------
    usable : bool
        True when the shipped module exists, its body hash checks and it was generated from
        the derivation source now on disk.
    reason : str
        Why not (empty when usable), in words, with what to do.
    source_hash : str
        SHA-256 of the derivation's source now on disk (empty if it cannot be read).
    """

    usable: bool
    reason: str
    source_hash: str


def source_hash(package: Path | None = None) -> str:
    """SHA-256 (hex) of the derivation's source files :data:`DERIVATION_SOURCES`.

    Parameters
    ----------
    package : Path, optional
        The package folder; defaults to this module's.

    Returns
    -------
    str
        The hex digest; each file contributes its name, its length and its bytes.

    Raises
    ------
    OSError
        If a source file cannot be read.
    """
    root = _PACKAGE if package is None else package
    h = hashlib.sha256()
    for name in DERIVATION_SOURCES:
        data = (root / name).read_bytes()
        h.update(f"{name}\0{len(data)}\0".encode())
        h.update(data)
    return h.hexdigest()


def body_hash(body: str) -> str:
    """SHA-256 (hex) of the generated module's text after its first line.

    Parameters
    ----------
    body : str
        The text following the header line.
    """
    return hashlib.sha256(body.encode("utf-8")).hexdigest()


def header_line(body: str) -> str:
    """The first line of the generated module: its body hash (see :func:`body_hash`).

    Parameters
    ----------
    body : str
        The text following the header line.
    """
    return f"{_HEADER}{body_hash(body)}\n"


def load_shipped(package: Path | None = None) -> tuple[ShippedStatus, ModuleType | None]:
    """Read, verify and execute the shipped module of ``package`` (see the module docstring).

    Parameters
    ----------
    package : Path, optional
        The package folder (holding :data:`DERIVATION_SOURCES` and :data:`SHIPPED_MODULE`);
        defaults to this module's.

    Returns
    -------
    (ShippedStatus, module or None)
        The module only when the status is usable; never raises.
    """
    root = _PACKAGE if package is None else package
    try:
        current = source_hash(root)
    except OSError as exc:
        return ShippedStatus(False, f"the derivation's source cannot be read ({exc}); derived in process.", ""), None
    path = root / SHIPPED_MODULE
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        return ShippedStatus(False, f"no readable shipped results ({exc}); derived in process.", current), None
    first, sep, body = text.partition("\n")
    if not sep or not first.startswith(_HEADER) or first[len(_HEADER):] != body_hash(body):
        return ShippedStatus(
            False, f"{SHIPPED_MODULE} is damaged (its hash does not match); regenerate it with "
            "`python -m lyapforce.derivation.codegen`.", current
        ), None
    mod = ModuleType("lyapforce.derivation._derived")
    mod.__file__ = str(path)
    try:
        exec(compile(text, str(path), "exec"), mod.__dict__)  # noqa: S102 - the verified bytes, plain source
    except Exception as exc:  # noqa: BLE001 - any failure means: do not trust it
        return ShippedStatus(False, f"{SHIPPED_MODULE} does not load ({exc!r}); derived in process.", current), None
    if getattr(mod, "SOURCE_HASH", None) != current:
        return ShippedStatus(
            False, "the derivation's source changed since the shipped results were generated; they are "
            "re-derived in process (regenerate them with `python -m lyapforce.derivation.codegen`).", current
        ), None
    return ShippedStatus(True, "", current), mod


@functools.lru_cache(maxsize=1)
def cached_shipped() -> tuple[ShippedStatus, ModuleType | None]:
    """:func:`load_shipped` of this package, once per process."""
    return load_shipped()


def shipped_status() -> ShippedStatus:
    """Whether this process answers from the shipped results (and if not, why).

    Returns
    -------
    ShippedStatus
        Computed once per process.
    """
    return cached_shipped()[0]




def shipped_forms(mod: Any) -> NumericForms:
    """The :class:`NumericForms` of a generated module (its ``FORMS`` table).

    Parameters
    ----------
    mod : module
        The generated module (``lyapforce/derivation/_derived.py`` as loaded by this module).

    Returns
    -------
    NumericForms
    """
    forms = {
        key: NumericForm(name, kind, where, shape, functools.partial(_identity, fn))
        for key, (name, kind, where, shape, fn) in mod.FORMS.items()
    }
    return NumericForms(forms, source="shipped")


def _identity(fn: Callable[..., Any]) -> Callable[..., Any]:
    return fn


@dataclass(frozen=True)
class ControlLaws:
    """The control laws the simulation runs, generated from the derivation (plain functions).

    Both loops of :mod:`lyapforce.simulation.simulate` call these functions, and the compiled core
    (:mod:`lyapforce.simulation.fastsim`) compiles the very same functions with numba: the laws are
    written once, by :mod:`lyapforce.derivation.codegen` from :func:`lyapforce.derivation.symbolic.derive`.

    Attributes
    ----------
    paper : callable
        ``paper(kp, kd, kf, ki, x, xdot, x_d, f_d, f, w, J, g_Q) -> tau``: the joint torque
        ``J^T (u - g) + g_Q`` of the law (16) (``J^T g = g_Q``, (3c)), with ``f`` the measured
        force and ``w`` the force integral ``∫(f_d − f)``.
    full : callable
        ``full(kp, kd, kf, ki, m_d, x, xdot, x_d, f_d, f, w, J, B_Q, b_Q, Jdot_qd) -> tau``: the
        joint torque ``B_Q J^-1 (ũ/m_d − J̇ q̇) + b_Q + J^T f`` of full compensation (9) with the
        input ũ of (11), ``b_Q = C_Q q̇ + g_Q``.
    component : callable
        ``component(kp, kd, kf, ki, x, xdot, x_d, f_d, f, w, g) -> u_i``: one component of u of
        the law (16) (scalar gains act per component), on floats or numpy arrays alike (it
        broadcasts): the 6-coordinate arm and the vectorised approach runs call it.
    integral : callable
        ``integral(T, w, f_d, f) -> w+``: the digital loop's update of the force integral,
        ``w + T (f_d − f)`` per component (the rectangle rule over a sample period T, step 5 of
        :mod:`lyapforce.analysis.digital_loop`), on floats or arrays; the variants gate or
        clamp around it.
    input : callable
        ``input(kp, kd, kf, ki, x, xdot, x_d, f_d, f, w) -> ũ_i``: one component of the input ũ
        of (11) (the law (16) without gravity compensation and force feed-forward), on floats or
        arrays: the 6-joint arm's full compensation (9)+(11) calls it.
    parameters : dict of str to tuple of str
        ``"paper"``, ``"full"``, ``"component"``, ``"integral"``, ``"input"`` -> the parameter names in call order (see
        :data:`lyapforce.derivation.codegen.LAW_TABLE`: vectors are sequences of 3 floats, ``J`` and
        ``B_Q`` 3x3, read as ``J[i][j]``). Each function returns a tuple of 3 floats, N m.
    source_hash : str
        SHA-256 of the laws' generated source.
    source : str
        ``"shipped"`` or ``"derived"`` (as :attr:`NumericForms.source`).
    """

    paper: Callable[..., tuple[float, float, float]]
    full: Callable[..., tuple[float, float, float]]
    component: Callable[..., Any]
    integral: Callable[..., Any]
    input: Callable[..., Any]
    parameters: dict[str, tuple[str, ...]]
    source_hash: str
    source: str = "derived"




