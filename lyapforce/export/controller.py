"""The digital controller a certificate covers, as data every exporter writes out.

:func:`controller_export` turns a :class:`lyapforce.gains.workflow.Design` into a
:class:`ControllerExport`: the gains of the law (16), the task (x_d, f_d = f_dn n), the
sample period T, the integral variant of ``[controller]``, the set-point ramp, the force
sensor chain as the analysis models it (the discrete matrices of
:func:`lyapforce.analysis.sampled.sensor_chain`), and what the certificate covers (bounds,
box, IK branches, stiffness range, T, what it does not cover), with the lyapforce version and
the SHA-256 of the canonical problem JSON (:func:`problem_hash`).

The loop it describes is the digital loop of :func:`lyapforce.simulation.simulate._run_digital`
(at m = 6, of :func:`lyapforce.simulation.arm6.simulate_arm6`; both run
:class:`lyapforce.simulation.digital.SampleController`), sample ``j`` (``t_j = j T``), in this order (:data:`STEP_CONVENTION`, stated in every exported
file and replayed against the simulator in the tests):

1. set point: ``x_d(t_j) = x_0 + min(1, v t_j / L) (x_target - x_0)``, ``L = ‖x_target - x_0‖``,
   with ``x_0`` the ``x`` of the first step after a reset (``x_d = x_target`` without a ramp);
2. sensor chain: ``m_j = C s_j + D r_j``, ``s_{j+1} = A s_j + B r_j`` per force component, the
   state starting at the steady state of the first raw sample ``r_0`` (``s_0 = (I - A)^-1 B r_0``);
3. the law (16): ``u_j = -k_D ẋ_j + k_P (x_d - x_j) + g_j + f_d + k_F (f_d - m_j) + k_I w_j``;
4. the integral: ``w_{j+1} = w_j + T (f_d - m_j)`` (``always``); only when ``nᵀ m_j >
   threshold`` (``in_contact``); then scaled back to ``‖w‖ <= limit`` (``clamped``);
   ``w_0 = 0``.

``u_j`` is held over ``[t_j, t_{j+1})`` (zero-order hold).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from lyapforce.errors import SpecError
from lyapforce.spec import INTEGRAL_CODES, IntegralVariant, Problem, SensorFilter, to_dict
from lyapforce.status import SamplePeriodStatus, theorem_scope

# INTEGRAL_CODES (re-exported): each integral variant's code in the exported controllers
# (LF_INTEGRAL_*) and the compiled core, defined once beside lyapforce.spec.IntegralVariant.
__all__ = [
    "INTEGRAL_CODES",
    "STEP_CONVENTION",
    "SIGN_CONVENTION",
    "STATUS_CODES",
    "PERIOD_TOLERANCE",
    "runtime_lines",
    "ControllerExport",
    "SensorChain",
    "controller_export",
    "problem_document",
    "canonical_problem_json",
    "problem_hash",
    "header_lines",
    "ascii_text",
    "ExportedFile",
    "ExportSummary",
    "export_summary",
]

#: The sign convention of f, said in the first lines of every exported file.
SIGN_CONVENTION = (
    "f is the paper's f: the force the manipulator exerts on the environment, in base axes. "
    "A wrist force/torque sensor reads the reaction, -f: negate (and rotate to base axes) its "
    "reading before passing it."
)

#: The order of one sample's updates (module docstring), said in every exported file.
STEP_CONVENTION = (
    "One call = one sample j (t_j = j T), in this order, exactly as lyapforce's digital loop: "
    "(1) set point x_d = x0 + min(1, v t_j / D) (x_target - x0), D = |x_target - x0|, x0 = the x "
    "of the first step after a reset (x_d = x_target when no approach speed limit is set); "
    "(2) sensor chain on the raw force r_j = f: m_j = C s_j + D r_j, then s_{j+1} = A s_j + B r_j "
    "(per component; delay line then filter; s starts at the steady state of the first sample); "
    "(3) law (16): u = -k_D xdot + k_P (x_d - x) + g + f_d + k_F (f_d - m) + k_I w; "
    "(4) integral w += T (f_d - m) (always; in_contact: only when n.m > threshold; clamped: then "
    "w scaled back to |w| <= limit), w = 0 after a reset; u is held until the next sample (ZOH). "
    "With a computation delay of one sample, the u returned at sample j is the one computed at "
    "j - 1 (the first sample after a reset returns its own)."
)



#: The status one step of an exported controller returns (C: ``LF_OK``, ``LF_NONFINITE_INPUT``, ...;
#: Python: ``OK``, ``NONFINITE_INPUT``, ...): 0, or a sum of these bit flags (:func:`runtime_lines`).
STATUS_CODES = {"ok": 0, "nonfinite_input": 1, "saturated": 2, "bad_params": 4}

#: The default relative tolerance of the exported period check (``lf_period_ok``, ``period_ok``):
#: ``|dt - T| <= 0.1 T`` passes scheduling jitter and flags a missed cycle (``dt ~ 2 T``).
PERIOD_TOLERANCE = 0.1


@dataclass(frozen=True)
class SensorChain:
    """The force sensor's delay line and filter as ``m_j = C s_j + D r_j``, ``s_{j+1} = A s_j + B r_j``.

    Attributes
    ----------
    A : tuple of tuple of float
        ns x ns.
    B, C : tuple of float
        ns.
    D : float
    steady : tuple of float
        ``(I - A)^-1 B``: the state at rest under a unit raw sample (the start).
    cutoff_hz : float or None
        Cut-off of the filter, Hz (None: no filter).
    filter_order : int
    damping : float
    delay_samples : int
    filter : SensorFilter
        ``"digital"``: the filter runs in the controller (in ``A, B, C, D``); ``"analog"``
        ([digital-loop]): the hardware filters before sampling, the chain holds the delay only.
    """

    A: tuple[tuple[float, ...], ...]
    B: tuple[float, ...]
    C: tuple[float, ...]
    D: float
    steady: tuple[float, ...]
    cutoff_hz: float | None
    filter_order: int
    damping: float
    delay_samples: int
    filter: SensorFilter = SensorFilter.DIGITAL

    @property
    def states(self) -> int:
        """ns, the length of the chain's state per force component."""
        return len(self.B)


@dataclass(frozen=True)
class ControllerExport:
    """Everything an exported controller holds, and what its certificate covers.

    Attributes
    ----------
    m : int
        Operational dimension (3).
    kp, kd, kf, ki : float
        Gains of (16): N/m, N·s/m, dimensionless, 1/s.
    sample_period : float
        T, s.
    f_d, normal, x_target : tuple of float
        f_d = f_dn n (N), the plane's normal n (into the environment), x_d (m).
    f_dn : float
        Desired normal force, N.
    integral : IntegralVariant
        ``always``, ``in_contact`` or ``clamped``.
    integral_limit, contact_threshold : float
        N s (0 when not clamped) and N (the ``in_contact`` threshold).
    approach_speed : float
        Speed of the set-point ramp, m/s; 0: no ramp (x_d steps to x_target).
    sensor : SensorChain
    computation_delay : int
        Samples between measuring and applying u in the loop analysed and simulated
        (``[controller] computation_delay``: 0 or 1).
    delay_in_interface : bool
        The loop's computation delay is the robot interface's (it applies a returned u one
        cycle later): the exported step returns its u at once (:attr:`software_delay` 0). Else
        the step reproduces the delay itself, returning at sample j the u of sample j − 1.
    certified : bool
        Whether the gains are certified for this problem (the theorem's re-check and, at T,
        the sampled-data loop); :attr:`forced` when exported without.
    forced : bool
        Exported with ``--force`` although not certified.
    theorem_certified : bool
        The theorem's verdict alone (conditions (41)-(43) re-checked: ``lyapforce check``'s).
    verdict : str
        The verdict in one line.
    scope : tuple of str
        What the certificate covers and does not cover, one statement per entry.
    rho : float or None
        ρ of the certificate, 1/s.
    bounds : dict
        λ_m, λ_M, Φ (kg) and how they were obtained.
    problem : dict
        :func:`problem_document` of the problem.
    problem_name, problem_sha256, version : str
    coordinates : dict or None
        m = 6: ``length_scale`` L (m), ``reference_orientation`` (R₀ as a rotation vector, rad)
        and ``R0`` (R₀ row by row, 9 floats) of the coordinates x = (p, L·φ),
        R = exp([φ]×) R₀; None for m = 3.
    """

    m: int
    kp: float
    kd: float
    kf: float
    ki: float
    sample_period: float
    f_d: tuple[float, ...]
    normal: tuple[float, ...]
    x_target: tuple[float, ...]
    f_dn: float
    integral: IntegralVariant
    integral_limit: float
    contact_threshold: float
    approach_speed: float
    sensor: SensorChain
    certified: bool
    forced: bool
    verdict: str
    scope: tuple[str, ...]
    rho: float | None
    bounds: dict[str, Any]
    problem: dict[str, Any]
    problem_name: str
    problem_sha256: str
    version: str
    computation_delay: int = 0
    theorem_certified: bool = False
    gain_source: str = "tuned"
    stiffness_range: tuple[float | None, float | None] = (None, None)
    notes: tuple[str, ...] = field(default=())
    coordinates: dict[str, Any] | None = None
    delay_in_interface: bool = False

    @property
    def software_delay(self) -> int:
        """Samples the exported step itself holds u back: the computation delay, unless the
        interface applies it (:attr:`delay_in_interface`)."""
        return 0 if self.delay_in_interface else int(self.computation_delay)

    @property
    def gains(self) -> dict[str, float]:
        """``{"kp": ..., "kd": ..., "kf": ..., "ki": ...}``."""
        return {"kp": self.kp, "kd": self.kd, "kf": self.kf, "ki": self.ki}

    @property
    def banner(self) -> str:
        """The line every file carries when the gains are exported without a certificate."""
        if self.certified:
            return ""
        return ("NOT CERTIFIED: exported with --force; these gains fail the certificate "
                f"({self.verdict}). Nothing below is covered by it.")


@dataclass(frozen=True)
class ExportedFile:
    """One file ``lyapforce export`` wrote.

    Attributes
    ----------
    path : str
        Where it was written.
    sha256 : str
        SHA-256 of its bytes (hex), to pin the file a controller build used.
    bytes : int
        Its size.
    """

    path: str
    sha256: str
    bytes: int


@dataclass(frozen=True)
class ExportSummary:
    """What ``lyapforce export --json`` prints: the files written and what their gains are.

    Attributes
    ----------
    format : str
        The ``--format`` written.
    files : tuple of ExportedFile
    dof : int
        Operational dimension m (3 or 6).
    gains : dict
        k_P (N/m), k_D (N·s/m), k_F, k_I (1/s) as exported.
    gain_source : str
        ``tuned`` (the problem's design) or the flags that replaced gains.
    sample_period : float
        T, s (0: continuous-time parameters only).
    certified : bool
        The gains are certified for the problem (theorem re-check and, at T > 0, the
        sampled-data loop).
    theorem_certified : bool
        Conditions (41)-(43) alone.
    forced : bool
        Exported with ``--force`` although not certified (every file says so).
    verdict : str
    rho : float or None
        ρ of the certificate, 1/s.
    scope : tuple of str
        What the certificate covers and does not cover, as the files state it.
    problem_name, problem_sha256, version : str
    """

    format: str
    files: tuple[ExportedFile, ...]
    dof: int
    gains: dict[str, float]
    gain_source: str
    sample_period: float
    certified: bool
    theorem_certified: bool
    forced: bool
    verdict: str
    rho: float | None
    scope: tuple[str, ...]
    problem_name: str
    problem_sha256: str
    version: str


def export_summary(ctrl: ControllerExport, fmt: str, paths: list) -> ExportSummary:
    """The :class:`ExportSummary` of the files ``paths`` written for ``ctrl`` in format ``fmt``.

    Parameters
    ----------
    ctrl : ControllerExport
        What the files hold.
    fmt : str
        The format's name (``--format``).
    paths : list of Path
        The files written (each is read back to hash it).

    Returns
    -------
    ExportSummary
    """
    from pathlib import Path

    files = []
    for p in paths:
        data = Path(p).read_bytes()
        files.append(ExportedFile(path=str(p), sha256=hashlib.sha256(data).hexdigest(), bytes=len(data)))
    return ExportSummary(
        format=fmt, files=tuple(files), dof=int(ctrl.m), gains=dict(ctrl.gains), gain_source=str(ctrl.gain_source),
        sample_period=float(ctrl.sample_period), certified=bool(ctrl.certified),
        theorem_certified=bool(ctrl.theorem_certified), forced=bool(ctrl.forced), verdict=ctrl.verdict,
        rho=None if ctrl.rho is None else float(ctrl.rho), scope=tuple(ctrl.scope), problem_name=ctrl.problem_name,
        problem_sha256=ctrl.problem_sha256, version=ctrl.version,
    )


# --------------------------------------------------------------------------- the problem
def problem_document(problem: Problem) -> dict[str, Any]:
    """The problem as a problem-file document: what :func:`lyapforce.spec.problem_from_dict` reads.

    Values that are not set are left out (TOML has no null); gain limits are ``{min, max}``.

    Parameters
    ----------
    problem : Problem

    Returns
    -------
    dict
        ``problem_from_dict(problem_document(p)) == p``.
    """
    def strip(v: Any) -> Any:
        if isinstance(v, dict):
            return {k: strip(x) for k, x in v.items() if x is not None}
        return v

    doc = strip(to_dict(problem))
    doc["limits"] = {k: {"min": r["lo"], "max": r["hi"]} for k, r in doc["limits"].items()}
    return doc


def canonical_problem_json(problem: Problem) -> str:
    """The canonical JSON of a problem: :func:`problem_document`, sorted keys, no spaces.

    Parameters
    ----------
    problem : Problem

    Returns
    -------
    str
    """
    return json.dumps(problem_document(problem), sort_keys=True, separators=(",", ":"),
                      ensure_ascii=False, allow_nan=False)


def problem_hash(problem: Problem) -> str:
    """SHA-256 (hex) of :func:`canonical_problem_json` (UTF-8).

    Parameters
    ----------
    problem : Problem

    Returns
    -------
    str
    """
    return hashlib.sha256(canonical_problem_json(problem).encode("utf-8")).hexdigest()


# --------------------------------------------------------------------------- the export
def _sensor_chain(problem: Problem, T: float) -> SensorChain:
    """The chain of :func:`lyapforce.analysis.sampled.sensor_chain`, as :func:`_run_digital` starts it."""
    spec = problem.sensor
    # [digital-loop]: with `[sensor] filter = "analog"` the filter is the hardware's (before the
    # sampler): the exported chain is the delay line alone, and every file states the filter the
    # hardware must provide (cut-off, order, damping: the fields kept below).
    kind = spec.filter
    chain_spec = spec if kind == SensorFilter.DIGITAL else replace(spec, cutoff_hz=None)
    if chain_spec.cutoff_hz is None and chain_spec.delay_samples == 0:
        A = np.zeros((0, 0))
        B = np.zeros(0)
        C = np.zeros(0)
        D = 1.0
        ss = np.zeros(0)
    else:
        from lyapforce.analysis.sampled import sensor_chain

        As, Bs, Cs, Ds = sensor_chain(chain_spec, T)
        ss = np.linalg.solve(np.eye(As.shape[0]) - As, Bs)[:, 0]
        A, B, C, D = As, Bs[:, 0], Cs[0], float(Ds[0, 0])
    return SensorChain(
        A=tuple(tuple(float(v) for v in row) for row in A), B=tuple(float(v) for v in B),
        C=tuple(float(v) for v in C), D=float(D), steady=tuple(float(v) for v in ss),
        cutoff_hz=spec.cutoff_hz, filter_order=int(spec.filter_order), damping=float(spec.damping),
        delay_samples=int(spec.delay_samples), filter=kind,
    )


def _scope_lines(design: Any, T: float) -> tuple[str, ...]:
    """What the certificate covers for the exported controller, and what it does not."""
    problem = design.problem
    kind = design.bounds.kind
    b = design.plant
    env = problem.environment
    scope = theorem_scope(kind, certified=design.certified)
    lines = [f"theorem: {scope.describe()}"]
    lm = "unbounded below" if b.lambda_min is None else f"lambda_m = {b.lambda_min:.6g} kg"
    lines.append(f"bounds ({kind}): lambda_M = {b.lambda_max:.6g} kg, Phi = {b.phi:.6g} kg, {lm}")
    res = design.bounds.result
    ws = getattr(res, "workspace", None)
    if ws is not None and problem.robot is not None:
        box = ", ".join(f"{c} in [{lo:.6g}, {hi:.6g}]" for c, lo, hi in zip("xyz", ws.lower, ws.upper, strict=True))
        branches = [br.name for br in getattr(res, "branches", ())] or [ws.branch]
        lines.append(f"arm {problem.robot.name} over the box {box} m, |e| <= {ws.e_max:.6g} m, "
                     f"IK branch(es) {', '.join(branches)}")
    coords = getattr(res, "coordinates", None)
    if coords is not None:
        from lyapforce.plant.bounds import six_dof_text

        lines.append(six_dof_text(coords, float(design.gains.kp), float(design.gains.kd)))
    if env.stiffness_min is not None:
        lines.append(f"environment stiffness k in [{env.stiffness_min:.6g}, {env.stiffness_max:.6g}] N/m "
                     f"(plane normal n = {list(env.normal)}, through {list(env.point)})")
    lines.append(f"sample period T = {T:.6g} s: {_sampled_scope(design)}")
    region = _region_line(design)
    if region:
        lines.append(region)
    lines.append(
        "not covered: contact losses and the impact (the theorem assumes permanent contact), "
        "noise, actuator limits and torque-rate saturation, a different T, filter or delay, "
        "a model of B outside the bounds, and any change to this law (a different controller "
        "with these numbers is not certified)."
    )
    return tuple(lines)


def _region_line(design: Any) -> str:
    """The starts the theorem guarantees to converge (from V (29)), or that none is, or ``""``.

    The controller's reset starts the force integral at zero, which is the region's own
    assumption (:func:`lyapforce.gains.region.guaranteed_region`); the new-user trial found the
    header silent where ``tune`` says the region is empty.
    """
    from lyapforce.gains.region import guaranteed_region

    out = guaranteed_region(design) if design.certified else None
    if out is None:
        return ""
    r, e_max = out
    head = f"guaranteed region (from V (29), |e| <= e_max = {e_max:.6g} m, the force integral starting at zero as the reset sets it): "
    if r.empty:
        return head + (
            f"EMPTY: the integral state alone gives V = {r.rest_value:.6g} J at zero error and zero velocity, at or "
            f"above the largest level set of V inside the error ball (c* = {r.level:.6g} J), so no start is "
            "guaranteed to converge; the verdict above is about the equilibrium, not about a start (a larger "
            "workspace.e_max, with bounds over a box that contains the ball, may give a region)")
    return head + (
        f"|e(0)| <= {r.guaranteed_error:.6g} m at rest (in the plane <= {r.guaranteed_error_tangential:.6g} m), "
        f"|xdot(0)| <= {r.guaranteed_speed:.6g} m/s at zero error")


def _sampled_scope(design: Any) -> str:
    """The sample-period line of the scope: the loop's one sentence, then what its scan found."""
    v = design.sampled
    if v is None:
        return design.sample_period.describe()
    loop = getattr(v, "loop", None)
    head = "" if loop is None else loop.describe() + " "
    method = getattr(v, "method", "")
    loss = getattr(v, "first_loss", None)
    if v.stable:
        found = (f"The sampled-data loop is stable on a scan of {v.samples} (β, k) points, largest spectral "
                 f"radius {v.spectral_radius:.6g}")
    else:
        where = ("" if loss is None else
                 f": already unstable at the range's k_min = {loss[1]:.4g} N/m" if not loss[0] else
                 f": stability is first lost at k = {loss[0]:.4g} N/m")
        found = f"The sampled-data loop is UNSTABLE{where} (spectral radius {v.spectral_radius:.6g})"
    return (f"{head}{found}" + (f" ({method})" if method else "")
            + ": the linearised sampled-data loop, B and k frozen; evidence for the digital loop, "
            "outside the theorem, which is continuous-time.")


def controller_export(design: Any, *, forced: bool = False, m: int | None = None,
                      digital: bool = True, delay_in_interface: bool = False) -> ControllerExport:
    """The controller of a design, as every exporter writes it.

    Parameters
    ----------
    design : Design
        :func:`lyapforce.gains.workflow.design` of the problem (tuned or given gains).
    forced : bool
        The caller exports gains that are not certified (every file then says so).
    m : int, optional
        Operational dimension: 3 (position) or, for a 6-DOF problem, 6 (x = (p, L·φ)); default
        the problem's.
    digital : bool
        The export is a digital controller (C, Python): the problem must give T > 0. Parameter
        files accept T = 0 (a continuous-time design).
    delay_in_interface : bool
        The problem's computation delay is applied by the robot's interface, not by the
        exported step (:attr:`ControllerExport.delay_in_interface`); needs a problem with
        ``[controller] computation_delay = 1``.

    Returns
    -------
    ControllerExport

    Raises
    ------
    SpecError
        No sample period (the controller is digital), or an m that is not the problem's.
    """
    from lyapforce import __version__

    problem = design.problem
    own = 6 if problem.six_dof else 3
    m = own if m is None else int(m)
    if m != own:
        raise SpecError("m", f"the problem is {'6-DOF' if own == 6 else 'a 3-coordinate one'}: "
                        f"its controller has m = {own}, not {m}.")
    T = float(problem.simulation.sample_period)
    if digital and not (T > 0 and math.isfinite(T)):
        raise SpecError(
            "simulation.sample_period",
            "the exported controller is digital: give the controller's sample period T > 0 s "
            "(simulation.sample_period in the problem file, e.g. 0.001 for 1 kHz).",
        )
    env, task, cspec = problem.environment, problem.task, problem.controller
    if delay_in_interface and not getattr(cspec, "computation_delay", 0):
        raise SpecError(
            "--delay-in-interface",
            "the problem's loop has no computation delay ([controller] computation_delay = 0), so there "
            "is none for the interface to apply; set computation_delay = 1 when the robot applies a "
            "returned command one cycle later, or drop the flag.",
        )
    n = tuple(float(v) for v in env.n)
    x_target = tuple(float(v) for v in task.position)
    coordinates = None
    if m == 6:
        import pinocchio as pin

        box = problem.pose_box()
        c = box.coordinates
        n = n + (0.0, 0.0, 0.0)  # the plane acts on position only: n = (n_p, 0)
        x_target = tuple(float(v) for v in box.x_of(task.position, task.orientation or (0.0, 0.0, 0.0)))
        R0 = pin.exp3(np.asarray(c.reference_orientation, dtype=float))
        coordinates = {"length_scale": float(c.length_scale),
                       "reference_orientation": [float(v) for v in c.reference_orientation],
                       "R0": [float(v) for v in np.asarray(R0).ravel()]}
    f_dn = float(task.force)
    certified = bool(design.certified) and design.sample_period is not SamplePeriodStatus.VIOLATED
    if certified or not design.certified:
        verdict = ("CERTIFIED" if certified else "NOT certified") + " by the theorem's conditions (41)-(43)"
        verdict += f"; sample period {design.sample_period}"
    else:  # the conditions hold, the digital loop at T does not: one verdict, not two that disagree
        verdict = (f"NOT certified for this digital loop: the sample period is {design.sample_period} "
                   "(the theorem's conditions (41)-(43) hold, for continuous time)")
    b = design.plant
    return ControllerExport(
        m=m, kp=float(design.gains.kp), kd=float(design.gains.kd), kf=float(design.gains.kf),
        ki=float(design.gains.ki), sample_period=T, f_d=tuple(f_dn * v for v in n), normal=n,
        x_target=x_target, f_dn=f_dn, integral=cspec.integral,
        integral_limit=float(cspec.integral_limit or 0.0), contact_threshold=float(cspec.threshold(f_dn)),
        approach_speed=float(cspec.approach_speed_limit or 0.0), sensor=_sensor_chain(problem, T),
        computation_delay=int(getattr(cspec, "computation_delay", 0)),
        theorem_certified=bool(design.certified),
        certified=certified, forced=bool(forced and not certified), verdict=verdict,
        scope=_scope_lines(design, T), rho=design.rho,
        bounds={"lambda_min": b.lambda_min, "lambda_max": b.lambda_max, "phi": b.phi,
                "kind": str(design.bounds.kind)},
        problem=problem_document(problem), problem_name=problem.name,
        problem_sha256=problem_hash(problem), version=__version__, gain_source=str(design.source),
        stiffness_range=(env.stiffness_min, env.stiffness_max), coordinates=coordinates,
        delay_in_interface=bool(delay_in_interface),
    )


_ASCII = {"λ": "lambda", "Φ": "Phi", "ρ": "rho", "‖": "|", "⪯": "<=", "≤": "<=", "≥": ">=", "∈": "in",
          "—": "-", "–": "-", "ẋ": "xdot", "ᵀ": "^T", "⁻¹": "^-1", "·": " ", "√": "sqrt", "×": "x",
          "’": "'", "“": '"', "”": '"', "→": "->", "∫": "integral", "φ": "phi", "β": "beta",
          "ω": "omega", "ζ": "zeta", "π": "pi", "θ": "theta", "σ": "sigma", "₀": "0", "₁": "1", "₂": "2", "₃": "3",
          "₆": "6", "²": "^2", "³": "^3", "⊗": "(x)", "≈": "~", "…": "...", "−": "-",
          "ṡ": "sdot", "ₙ": "_n", "ₚ": "_p", "ₘ": "_m", "ᴹ": "_M"}


def ascii_text(text: str) -> str:
    """``text`` in ASCII (the C header's comments): Greek letters and symbols spelled out.

    Parameters
    ----------
    text : str

    Returns
    -------
    str
    """
    for k, v in _ASCII.items():
        text = text.replace(k, v)
    return text.encode("ascii", "replace").decode("ascii")


def header_lines(ctrl: ControllerExport) -> list[str]:
    """The comment block every exported file starts with, as plain lines (no comment marks).

    The sign convention of f first, then the banner of an uncertified export, provenance
    (lyapforce version, problem and its SHA-256), units, the update convention of one sample,
    the sensor (and, for an analog filter, what the hardware must provide), and the scope.

    Parameters
    ----------
    ctrl : ControllerExport

    Returns
    -------
    list of str
    """
    s = ctrl.sensor
    lines = [SIGN_CONVENTION, ""]
    if ctrl.banner:
        lines += [ctrl.banner, ""]
    lines += [
        f"Generated by lyapforce {ctrl.version} from the problem {ctrl.problem_name!r}, "
        f"sha256 of its canonical JSON {ctrl.problem_sha256}.",
        f"Verdict: {ctrl.verdict}."
        + ("" if ctrl.rho is None else f" rho = {ctrl.rho!r} 1/s."),
        "",
        f"Law (16), m = {ctrl.m}: k_P = {ctrl.kp!r} N/m, k_D = {ctrl.kd!r} N s/m, k_F = {ctrl.kf!r}, "
        f"k_I = {ctrl.ki!r} 1/s; f_d = f_dn n with f_dn = {ctrl.f_dn!r} N; T = {ctrl.sample_period!r} s.",
        "Units: SI. x in m, xdot in m/s, f, g and u in N, the integral w in N s, T in s.",
        *([] if ctrl.coordinates is None else [
            f"Coordinates (m = 6): x = (p, L phi), R = exp([phi]x) R0, L = {ctrl.coordinates['length_scale']!r} m, "
            f"R0 = rotation vector {ctrl.coordinates['reference_orientation']!r} rad; xdot = (v, L J_l(phi)^-1 omega) "
            "for the twist (v, omega) of the tool frame in base axes; lf_coordinates forms both from a pose and a "
            "twist. The plane acts on position at the tool frame's origin: n = (n_p, 0), no moment, so pass "
            "f = (f_p, 0, 0, 0). The orientation set point is L phi_d; the rotational stiffness is k_P L^2 "
            "N m/rad near phi_d. u is the force of the coordinates x, N: apply tau = J_x^T u with "
            "J_x = dx/dq = T(x)^-1 J, T = blockdiag(I, J_l(phi)/L) and J the geometric Jacobian of the tool "
            "frame in base axes (not J itself); the wrench it commands is (u[0:3] N, L J_l(phi)^-T u[3:6] "
            "N m)."]),
        "Inputs: x, xdot the operational coordinates and velocity; f the raw measured contact "
        "force (the sensor chain runs inside); g = g(x), gravity in operational space (a caller "
        "that compensates gravity in joint space passes g = 0 and adds g_Q itself). Output: u, "
        "the commanded operational force of (2); apply tau = J_x^T u.",
        "",
        STEP_CONVENTION,
        "",
        f"Integral variant: {ctrl.integral}"
        + (f" (threshold n.m > {ctrl.contact_threshold!r} N)" if ctrl.integral == IntegralVariant.IN_CONTACT else "")
        + (f" (limit {ctrl.integral_limit!r} N s)" if ctrl.integral == IntegralVariant.CLAMPED else "") + ". "
        + ("Set point ramp at " + repr(ctrl.approach_speed) + " m/s." if ctrl.approach_speed > 0
           else "No set point ramp: x_d = x_target from the first sample."),
    ]
    if s.filter == SensorFilter.ANALOG:
        damping = "" if s.filter_order == 1 else f", damping ratio {s.damping!r}"
        order = "first" if s.filter_order == 1 else "second"
        lines.append(
            f"Force filter: NOT implemented here. The hardware must provide an analog {order}-order "
            f"low-pass filter with cut-off {s.cutoff_hz!r} Hz{damping}, before the sampler; the "
            f"controller implements the delay of {s.delay_samples} sample(s) only.")
    elif s.cutoff_hz is not None:
        order = "first order" if s.filter_order == 1 else f"second order, damping {s.damping!r}"
        lines.append(f"Force filter: digital, {order}, cut-off {s.cutoff_hz!r} Hz (ZOH equivalent at T), "
                     f"after a delay of {s.delay_samples} sample(s).")
    else:
        lines.append(f"Force sensor: no filter, delay {s.delay_samples} sample(s).")
    if ctrl.computation_delay and ctrl.delay_in_interface:
        lines.append(f"Computation delay: the u computed at sample j is applied at sample j + "
                     f"{ctrl.computation_delay} by the robot's interface, as analysed; this step returns "
                     f"its u at once: do not delay it again.")
    elif ctrl.computation_delay:
        lines.append(f"Computation delay: the u computed at sample j is applied at sample j + "
                     f"{ctrl.computation_delay}: this step returns the u of the previous sample (the first "
                     f"sample after a reset returns its own); use it on an interface that applies the "
                     f"returned u within the same sample.")
    lines += ["", "What the certificate covers (and does not):", *(f"- {t}" for t in ctrl.scope)]
    return lines


def runtime_lines(ctrl: ControllerExport, *, c: bool) -> list[str]:
    """What the exported step does outside the law (16): status, guards, limit, period, start.

    The same policy in the C header and the Python module, each with its own names: the
    non-finite-input guard (the state is left as it was, the held command is output), the
    optional output limit with its anti-windup (the certificate does not cover a sample where
    it acts), the sample-period check (gains are never rescaled) and what makes the start
    bumpless.

    Parameters
    ----------
    ctrl : ControllerExport
        The controller (its ramp and computation delay are described).
    c : bool
        Name the C API (``lf_step``, ``LF_OK``, ``lf_params.u_max``) rather than the Python one
        (``step_status``, ``OK``, ``Params.u_max``).

    Returns
    -------
    list of str
        Lines without comment marks; ``- `` starts an item.
    """
    pre, step, ok = ("LF_", "lf_step", "lf_period_ok") if c else ("", "step_status", "period_ok")
    par = "lf_params" if c else "Params"
    code = {k: f"{pre}{k.upper()} ({v})" for k, v in STATUS_CODES.items()}
    held = ("the command computed at the previous sample (after the output limit), which the one-sample "
            "computation delay makes due now" if ctrl.software_delay else
            "the previous sample's u (after the output limit)")
    first = ("g - k_D xdot + f_d + k_F (f_d - f)" if ctrl.approach_speed > 0 else
             "g - k_D xdot + f_d + k_F (f_d - f) + k_P (x_target - x)")
    ramp = (f"x_d = x at the first sample (no position step), then moves towards x_target at "
            f"{ctrl.approach_speed!r} m/s" if ctrl.approach_speed > 0 else
            "x_d = x at the first sample when there is a ramp. THIS controller has none (approach speed 0): "
            "x_d = x_target from the first sample, so the first u steps by k_P (x_target - x), as in the loop "
            "analysed; start at x_target, or export with controller.approach_speed_limit set (the ramp is "
            "what the simulations and the envelope's approach scan run; the theorem itself holds for a fixed set "
            "point in permanent contact, so neither the ramp nor the impact it leads to is covered by the "
            "certificate)")
    lines = [
        "Run-time checks (around the law (16), not part of it):",
        f"- Status: {step} returns {code['ok']} or a sum of bit flags: {code['nonfinite_input']} the sample "
        f"was rejected; {code['saturated']} the output limit clipped a component; "
        + (f"{code['bad_params']} an lf_params.u_max entry is negative or NaN (the sample is rejected as for a "
           "non-finite input)." if c else
           f"{code['bad_params']} is the C header's code for a negative or NaN Params.u_max entry, for which "
           f"{step} raises ValueError naming the entry (as for a vector of the wrong length or an entry that "
           f"is not a number). step(...) is {step} without the status: it returns u alone."),
        f"- Non-finite input: if any entry of x, xdot, f or g is NaN or +-inf, {step} leaves the state exactly "
        "as it was (integral, sensor chain, set point ramp, sample count: the sample is skipped, so the ramp "
        f"pauses) and outputs the held command: the last command computed from valid inputs, {held}; "
        "before any valid sample since the reset, g alone (0 for an entry of g that is not finite). Why "
        "the held command and not gravity compensation alone: a single bad sample (a dropped or corrupt "
        "sensor packet) then costs what a lost packet costs, one more sample of zero-order hold, with no "
        "step in u; g alone would drop the contact force and the position stiffness at once, a step of the "
        "whole force term in u while the tool is on the surface. Holding is safe for a few samples only: "
        f"count consecutive {pre}NONFINITE_INPUT and stop the robot (your fault reaction) when they persist.",
        f"- Output limit: {par}.u_max[i] > 0 bounds |u_i| <= u_max[i] (N); 0, the exported default, switches "
        "it off, and the law is then exactly the certified (16). A clipped component sets "
        f"{pre}SATURATED and its integral w_i holds for that sample (anti-windup by conditional integration: "
        "the force error of a clipped component is not integrated; the clamped variant's bound on |w| "
        "still applies); the other components run as usual. With a computation delay the limit acts on "
        "the command when it is computed, and again on the held command when it is output (so that "
        "|u_i| <= u_max[i] holds for every output even when u_max is lowered between samples). WHILE THE LIMIT ACTS THE RUNNING LAW IS NOT THE CERTIFIED (16): "
        "the certificate does not cover those samples, nor the transient they start.",
        f"- Sample period: the certificate is for T = {ctrl.sample_period!r} s only. {ok}(p, dt) returns "
        f"{'1' if c else 'True'} when the measured period dt satisfies |dt - T| <= {par}.period_tolerance T "
        f"({'LF_' if c else ''}PERIOD_TOLERANCE = {PERIOD_TOLERANCE!r} by default: it passes scheduling "
        "jitter and flags a missed cycle, dt ~ 2 T, or a loop at another rate), "
        f"{'0' if c else 'False'} otherwise (also for a NaN, infinite or non-positive dt). A period within "
        "the tolerance is still not T: jitter is not analysed. Nothing rescales the gains: for another "
        "period, export again at that period (lyapforce export --sample-period) so that it is checked there.",
        f"- Bumpless start: after a reset the first valid sample starts the set point ramp from its own x, "
        f"so {ramp}; the sensor chain starts at the steady state of the first raw f (its output m = f, no "
        "filter transient); w = 0; with a computation delay the first sample returns its own command. The "
        f"first u is {first}: the law's own start, the one the analysis and the simulation run. The "
        "integral is not preloaded to match a previous controller's command: w acts on every component and the force error off the normal is zero (the contact "
        "force is along n), so a preload would never unwind there and would move the equilibrium by "
        "k_I w_0 / k_P. Call the reset only when (re)starting: it drops w, a step of k_I w in u.",
    ]
    if c:
        lines.append("- Compile without -ffast-math or -ffinite-math-only: they let the compiler assume "
                     "that no value is NaN or inf and remove the guard; this header refuses to compile "
                     "under them.")
    return lines
