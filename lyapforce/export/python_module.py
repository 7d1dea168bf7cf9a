"""``--format python``: the digital controller as one dependency-free Python module.

The reference for the C header (:mod:`lyapforce.export.c_header`): the same parameters, the
same state and the same order of updates (:data:`lyapforce.export.controller.STEP_CONVENTION`),
the law (16) printed from the derivation by sympy's Python printer (:mod:`lyapforce.export._law`),
and the same run-time checks (:func:`lyapforce.export.controller.runtime_lines`): ``step_status``
returns the C ``lf_step``'s status with u (``step`` returns u alone, as before), ``period_ok`` is
``lf_period_ok``. Where C can only return a code, the module raises ``ValueError`` naming the
argument or field and what to pass: a vector of the wrong length or with an entry that is not a
number, a ``Params.u_max`` entry that is negative or NaN (C: ``LF_BAD_PARAMS``), a ``dt`` that is
not a number, a ``Params.period_tolerance`` that is not a number >= 0, a ``Params`` field missing
or unknown. The module imports only :mod:`math`.
"""

from __future__ import annotations

from lyapforce.export._law import LAW_HASH, PYTHON_INTEGRAL, PYTHON_LAW
from lyapforce.export.controller import (
    INTEGRAL_CODES,
    PERIOD_TOLERANCE,
    STATUS_CODES,
    ControllerExport,
    header_lines,
    runtime_lines,
)

__all__ = ["FILE_NAME", "python_module"]

#: The file the Python exporter writes.
FILE_NAME = "lyapforce_controller.py"

_BODY = '''
import math

M = {m}
NS = {ns}
COMPUTATION_DELAY = {delay}
CERTIFIED = {certified}
INTEGRAL_ALWAYS, INTEGRAL_IN_CONTACT, INTEGRAL_CLAMPED = {codes}
OK, NONFINITE_INPUT, SATURATED, BAD_PARAMS = {status}  # step_status's status: 0 or a sum of bit flags
PERIOD_TOLERANCE = {tolerance!r}  # period_ok: |dt - T| <= PERIOD_TOLERANCE T by default

_OPTIONAL = {{"u_max": [0.0] * M, "period_tolerance": PERIOD_TOLERANCE}}  # off: the certified law


class Params:
    """The exported gains, task and settings (SI units; see the comment above).

    u_max (N, one per component; 0: no limit, the default) and period_tolerance may be given or
    set; every other field is required."""

    __slots__ = ("kp", "kd", "kf", "ki", "T", "f_d", "n", "x_target", "integral", "integral_limit",
                 "contact_threshold", "approach_speed", "sensor_A", "sensor_B", "sensor_C",
                 "sensor_steady", "sensor_D", "u_max", "period_tolerance")

    def __init__(self, **values):
        unknown = sorted(set(values) - set(self.__slots__))
        if unknown:
            raise ValueError(f"Params: unknown field(s) {{', '.join(unknown)}}; the fields are "
                             f"{{', '.join(self.__slots__)}}")
        for key in self.__slots__:
            if key in values:
                value = values[key]
            elif key in _OPTIONAL:
                value = _OPTIONAL[key]
            else:
                raise ValueError(f"Params: the field {{key}} is missing; start from certified_params() "
                                 "and change only what you mean to")
            setattr(self, key, list(value) if isinstance(value, (list, tuple)) else value)


class State:
    """The controller's state: samples since the reset, the ramp start x0, the integral w, the sensor
    chain, the held command u_held (the last one computed)."""

    __slots__ = ("j", "started", "x0", "w", "sensor", "u_held", "fm", "xd")

    def __init__(self):
        reset(self)


def certified_params():
    """The exported parameters (a new object each call), without an output limit."""
    return Params(
        kp={kp!r}, kd={kd!r}, kf={kf!r}, ki={ki!r}, T={T!r},
        f_d={f_d!r}, n={n!r}, x_target={x_target!r},
        integral={integral!r}, integral_limit={integral_limit!r},
        contact_threshold={contact_threshold!r}, approach_speed={approach_speed!r},
        sensor_A={A!r}, sensor_B={B!r}, sensor_C={C!r}, sensor_steady={steady!r}, sensor_D={D!r},
    )


def reset(s):
    """Start again: w = 0; the ramp starts from the x of the next step, the sensor chain from its sample."""
    s.j = 0
    s.started = False
    s.x0 = [0.0] * M
    s.w = [0.0] * M
    s.sensor = [[0.0] * M for _ in range(NS)]
    s.u_held = [0.0] * M  # the last command computed (after u_max): output on a rejected sample
    s.fm = [0.0] * M  # the last step's force after the sensor chain (for logging)
    s.xd = [0.0] * M  # the last step's set point (for logging)


def _vector(name, values):
    """values as M floats; ValueError naming the argument when they are not M numbers."""
    try:
        n = len(values)
    except TypeError:
        raise ValueError(f"{{name}} must be a sequence of M = {{M}} numbers, not "
                         f"{{type(values).__name__}}") from None
    if n != M:
        raise ValueError(f"{{name}} has {{n}} entries; pass M = {{M}} numbers (one per operational coordinate)")
    out = []
    for i in range(M):
        try:
            out.append(float(values[i]))
        except (TypeError, ValueError):
            raise ValueError(f"{{name}}[{{i}}] = {{values[i]!r}} is not a number; pass M = {{M}} numbers") from None
    return out


def _limits(p):
    """p.u_max as M floats: the C header's LF_BAD_PARAMS is a ValueError here, naming the entry."""
    u_max = _vector("Params.u_max", p.u_max)
    for i, v in enumerate(u_max):
        if not v >= 0.0:
            raise ValueError(f"Params.u_max[{{i}}] = {{v!r}}: a limit on |u_{{i}}| must be >= 0 N; give a "
                             "positive limit in N, or 0 for none (the certified law)")
    return u_max


def period_ok(p, dt):
    """True when the measured sample period dt (s) is within p.period_tolerance of T, |dt - T| <=
    p.period_tolerance T (to 1e-12 relative, so that dt = (1 + tol) T passes despite rounding); False
    otherwise (also for a NaN, infinite or non-positive dt). It only reports: nothing rescales the gains."""
    try:
        dt = float(dt)
    except (TypeError, ValueError):
        raise ValueError(f"dt = {{dt!r}} is not a number; pass the measured sample period in s") from None
    tol = p.period_tolerance
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not (math.isfinite(tol) and tol >= 0.0):
        raise ValueError(f"Params.period_tolerance = {{tol!r}}: give the accepted |dt - T| / T as a number "
                         f">= 0 (PERIOD_TOLERANCE = {{PERIOD_TOLERANCE!r}} by default)")
    return math.isfinite(dt) and dt > 0.0 and abs(dt - p.T) <= tol * p.T * (1.0 + 1e-12)


def step(p, s, x, xdot, f, g):
    """One sample: x, xdot (m, m/s), f the raw contact force the arm exerts (N), g = g(x) (N); returns u (N).

    step_status without the status (see it for the checks)."""
    return step_status(p, s, x, xdot, f, g)[1]


def step_status(p, s, x, xdot, f, g):
    """One sample, as the C lf_step: returns (status, u); status is OK, NONFINITE_INPUT (NaN or inf
    in an input: the state is left as it was and u is the held command) or SATURATED."""
    x, xdot, f, g = _vector("x", x), _vector("xdot", xdot), _vector("f", f), _vector("g", g)
    u_max = _limits(p)
    # (0) the guard: a sample with a non-finite input is rejected, the state untouched; the output
    # is the held command (g alone before any valid sample)
    if not all(math.isfinite(v) for v in x + xdot + f + g):
        held = list(s.u_held) if s.started else [v if math.isfinite(v) else 0.0 for v in g]
        return NONFINITE_INPUT, held
    if not s.started:
        s.x0 = list(x)
        s.sensor = [[p.sensor_steady[k] * f[i] for i in range(M)] for k in range(NS)]
        s.started = True
    # (1) set point
    if p.approach_speed > 0.0:
        l2 = 0.0
        for i in range(M):
            d = p.x_target[i] - s.x0[i]
            l2 += d * d
        length = math.sqrt(l2)
        if length == 0.0:
            xd = list(p.x_target)
        else:
            a = min(1.0, p.approach_speed * (s.j * p.T) / length)
            xd = [s.x0[i] + a * (p.x_target[i] - s.x0[i]) for i in range(M)]
    else:
        xd = list(p.x_target)
    # (2) sensor chain: m = C s + D r, then s = A s + B r
    if NS:
        fm = [0.0] * M
        nxt = [[0.0] * M for _ in range(NS)]
        for i in range(M):
            acc = 0.0
            for k in range(NS):
                acc += p.sensor_C[k] * s.sensor[k][i]
            fm[i] = acc + p.sensor_D * f[i]
            for k in range(NS):
                a = 0.0
                for l in range(NS):
                    a += p.sensor_A[k][l] * s.sensor[l][i]
                nxt[k][i] = a + p.sensor_B[k] * f[i]
        s.sensor = nxt
    else:
        fm = list(f)
    # (3) the law (16), generated from the derivation; then the optional limit |u_i| <= u_max[i]
    # (not the certified law where it acts)
    un = [{law} for i in range(M)]
    clipped = [False] * M
    for i in range(M):
        if u_max[i] > 0.0:
            if un[i] > u_max[i]:
                un[i], clipped[i] = u_max[i], True
            elif un[i] < -u_max[i]:
                un[i], clipped[i] = -u_max[i], True
    status = SATURATED if any(clipped) else OK
    # under a computation delay apply the u of the previous sample (the first sample its own)
    u = un if not COMPUTATION_DELAY or s.j == 0 else s.u_held
    s.u_held = un
    if COMPUTATION_DELAY:  # the held command was clipped by its own sample's limit: clip by today's too
        u = list(u)
        for i in range(M):
            if u_max[i] > 0.0 and (u[i] > u_max[i] or u[i] < -u_max[i]):
                u[i] = u_max[i] if u[i] > 0.0 else -u_max[i]
                status = SATURATED
    s.fm, s.xd = fm, xd
    # (4) the force integral, held with the sample (rectangle rule, from the derivation); a clipped
    # component's holds (anti-windup)
    if p.integral == INTEGRAL_IN_CONTACT:
        nm = 0.0
        for i in range(M):
            nm += p.n[i] * fm[i]
        if nm > p.contact_threshold:
            s.w = [s.w[i] if clipped[i] else {integral_update} for i in range(M)]
    else:
        s.w = [s.w[i] if clipped[i] else {integral_update} for i in range(M)]
        if p.integral == INTEGRAL_CLAMPED:
            w2 = 0.0
            for i in range(M):
                w2 += s.w[i] * s.w[i]
            norm = math.sqrt(w2)
            if norm > p.integral_limit:
                s.w = [s.w[i] * (p.integral_limit / norm) for i in range(M)]
    s.j += 1
    return status, list(u)
'''


def python_module(ctrl: ControllerExport) -> str:
    """The module ``lyapforce_controller.py`` of one exported controller.

    Parameters
    ----------
    ctrl : ControllerExport

    Returns
    -------
    str
    """
    s = ctrl.sensor
    head = ["lyapforce_controller - the certified digital force/position controller, law (16), "
            "exactly as lyapforce analysed it (the reference of the C header).", "",
            *header_lines(ctrl), "",
            "API: certified_params(), State() (reset on creation), reset(state), "
            "step_status(params, state, x, xdot, f, g) -> (status, u) once per sample period T "
            "(step(...) -> u: the same without the status), period_ok(params, dt) for the measured "
            "period" + ("; coordinates(R, p, twist) -> (x, xdot) for m = 6" if ctrl.m == 6 else "")
            + ". Only `math`.", "", *runtime_lines(ctrl, c=False), "",
            f"Law text sha256 {LAW_HASH} (printed from the derivation by sympy's Python printer)."]
    doc = "\n".join(head).replace("\\", "\\\\").replace('"""', "'''")
    body = _BODY.format(
        m=ctrl.m, ns=s.states, delay=int(ctrl.software_delay), certified=bool(ctrl.certified),
        codes=", ".join(str(INTEGRAL_CODES[k]) for k in ("always", "in_contact", "clamped")),
        kp=ctrl.kp, kd=ctrl.kd, kf=ctrl.kf, ki=ctrl.ki, T=ctrl.sample_period,
        f_d=list(ctrl.f_d), n=list(ctrl.normal), x_target=list(ctrl.x_target),
        integral=INTEGRAL_CODES[ctrl.integral], integral_limit=ctrl.integral_limit,
        contact_threshold=ctrl.contact_threshold, approach_speed=ctrl.approach_speed,
        A=[list(r) for r in s.A], B=list(s.B), C=list(s.C), steady=list(s.steady), D=s.D,
        law=PYTHON_LAW, integral_update=PYTHON_INTEGRAL, tolerance=PERIOD_TOLERANCE,
        status=", ".join(str(STATUS_CODES[k]) for k in ("ok", "nonfinite_input", "saturated", "bad_params")),
    )
    if ctrl.m == 6:
        assert ctrl.coordinates is not None
        body += (f"\nR0 = {list(ctrl.coordinates['R0'])!r}  # R_0 row by row\n"
                 f"L = {float(ctrl.coordinates['length_scale'])!r}  # m\n" + _COORDINATES)
    return '"""' + doc + '\n"""\n' + body


#: ``coordinates`` of an m = 6 module: the C header's ``lf_coordinates`` line for line.
_COORDINATES = '''

def coordinates(R, p, twist):
    """m = 6: x = (p, L phi), phi = log(R R0^T), and xdot = (v, L J_l(phi)^-1 omega) from the tool
    frame's rotation R (row by row, 9 numbers, or 3 rows of 3), origin p and twist (v, omega) in base axes."""
    R = [float(v) for row in R for v in row] if len(R) == 3 else [float(v) for v in R]
    if len(R) != 9 or len(p) != 3 or len(twist) != 6:
        raise ValueError("coordinates: R must be 9 numbers row by row (or 3 rows of 3), p 3 and twist 6 numbers")
    Rr = [sum(R[3 * i + l] * R0[3 * j + l] for l in range(3)) for i in range(3) for j in range(3)]
    cth = 0.5 * (Rr[0] + Rr[4] + Rr[8] - 1.0)
    v = [Rr[7] - Rr[5], Rr[2] - Rr[6], Rr[3] - Rr[1]]
    s2 = 0.5 * math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    th = math.atan2(s2, cth)
    if th < 1e-4:
        phi = [(0.5 + th * th / 12.0) * vi for vi in v]
    elif math.pi - th > 0.1:
        phi = [th / (2.0 * s2) * vi for vi in v]
    else:  # near pi: the axis from R + R^T, its sign from the skew part
        cth = min(1.0, max(-1.0, cth))
        k = max(range(3), key=lambda i: (Rr[4 * i], -i))
        d = math.sqrt(max((Rr[4 * k] - cth) / (1.0 - cth), 0.0))
        a = [d if i == k else (0.5 * (Rr[3 * i + k] + Rr[3 * k + i]) / (1.0 - cth)) / d for i in range(3)]
        sign = -1.0 if sum(a[i] * v[i] for i in range(3)) < 0.0 else 1.0
        phi = [sign * th * ai for ai in a]
    th = math.sqrt(sum(c * c for c in phi))
    q = 1.0 / 12.0 + th * th / 720.0 if th < 1e-6 else 1.0 / (th * th) - (1.0 + math.cos(th)) / (2.0 * th * math.sin(th))
    S = [0.0, -phi[2], phi[1], phi[2], 0.0, -phi[0], -phi[1], phi[0], 0.0]
    x = [p[0], p[1], p[2]] + [L * c for c in phi]
    xdot = [twist[0], twist[1], twist[2]]
    for i in range(3):
        acc = 0.0
        for j in range(3):
            s2ij = S[3 * i] * S[j] + S[3 * i + 1] * S[3 + j] + S[3 * i + 2] * S[6 + j]
            acc += ((1.0 if i == j else 0.0) - 0.5 * S[3 * i + j] + q * s2ij) * twist[3 + j]
        xdot.append(L * acc)
    return x, xdot
'''

