"""``--format c``: the digital controller as one header-only C99 file (compiles as C++17 too).

The law (16) is the derivation's, printed by sympy's C99 printer into the shipped
:mod:`lyapforce.export._law` (:mod:`lyapforce.export.lawgen`); the rest of one sample (set-point
ramp, sensor chain, integral variant) follows :data:`lyapforce.export.controller.STEP_CONVENTION`,
the order of :func:`lyapforce.simulation.simulate._run_digital` (the tests replay whole runs of it).

API: ``lf_params`` and ``lf_state`` (complete types), ``lf_certified_params()``, ``lf_reset()``,
``lf_step()`` (returns a status: ``LF_OK``, or the bit flags ``LF_NONFINITE_INPUT``,
``LF_SATURATED``, ``LF_BAD_PARAMS`` of :data:`lyapforce.export.controller.STATUS_CODES`),
``lf_period_ok()``, ``LF_M`` (and ``lf_coordinates()`` for m = 6); ``static inline`` everywhere,
no allocation, no global state, only ``<math.h>``; numeric literals are Python's ``repr`` of each
double (exact round trip), no ``M_PI``, no designated initialisers or compound literals. The
run-time checks around the law (the non-finite-input guard, the optional output limit ``u_max``
with its anti-windup, the period check, the start) are said in the header's comment block
(:func:`lyapforce.export.controller.runtime_lines`) and mirrored line for line by
:mod:`lyapforce.export.python_module`.
"""

from __future__ import annotations

from lyapforce.export._law import C_INTEGRAL, C_LAW, LAW_HASH
from lyapforce.export.controller import (
    INTEGRAL_CODES,
    PERIOD_TOLERANCE,
    STATUS_CODES,
    ControllerExport,
    ascii_text,
    header_lines,
    runtime_lines,
)

__all__ = ["FILE_NAME", "c_header"]

#: The file the C exporter writes.
FILE_NAME = "lyapforce_controller.h"

#: The comment after each ``LF_`` status code's ``#define``.
_STATUS_NOTES = {
    "ok": " /* the certified law (16) ran */",
    "nonfinite_input": " /* rejected: NaN or inf in x, xdot, f or g; state untouched, u held */",
    "saturated": " /* u_max clipped a component: NOT the certified law this sample */",
    "bad_params": " /* rejected: a u_max entry is negative or NaN; state untouched, u held */",
}


def _lit(v: float) -> str:
    text = repr(float(v))
    return text if any(c in text for c in ".eE") else text + ".0"


def _vec(values: tuple[float, ...]) -> str:
    return "{" + ", ".join(_lit(v) for v in values) + "}"


def _comment(lines: list[str], width: int = 96) -> list[str]:
    import textwrap

    out = ["/*"]
    for line in lines:
        text = ascii_text(line).replace("*/", "* /")
        if not text:
            out.append(" *")
            continue
        indent = "   " if text.startswith("- ") else ""
        for w in textwrap.wrap(text, width, subsequent_indent=indent, break_on_hyphens=False):
            out.append(f" * {w}")
    out.append(" */")
    return out


def _coordinates_function() -> list[str]:
    """``lf_coordinates`` (m = 6): x = (p, L phi), phi = log(R R_0^T), and xdot = (v, L J_l(phi)^-1 omega).

    The rotation vector as :func:`lyapforce.simulation.fastsim6._log3` computes it (atan2 for
    the angle, the symmetric part near pi) and ``J_l^-1`` as
    :func:`lyapforce.plant.operational.left_jacobian_inv`; the tests compare all three.
    """
    return [
        "/* m = 6: the coordinates x = (p, L phi), phi = log(R R_0^T) (|phi| < pi), and their rate",
        " * xdot = (v, L J_l(phi)^-1 omega), from the tool frame's rotation R (row by row), origin p",
        " * and twist (v, omega) in base axes (LOCAL_WORLD_ALIGNED). */",
        "static inline void lf_coordinates(const double R[9], const double p[3], const double twist[6],",
        "                                  double x[6], double xdot[6])",
        "{",
        "    const lf_params *c = lf_certified_params();",
        "    double Rr[9];",
        "    double v[3];",
        "    double phi[3];",
        "    double S[9];",
        "    double cth;",
        "    double s2;",
        "    double th;",
        "    double q;",
        "    int i;",
        "    int j;",
        "    int l;",
        "    for (i = 0; i < 3; ++i) {",
        "        for (j = 0; j < 3; ++j) {",
        "            double acc = 0.0;",
        "            for (l = 0; l < 3; ++l) {",
        "                acc += R[3 * i + l] * c->R0[3 * j + l];",
        "            }",
        "            Rr[3 * i + j] = acc;",
        "        }",
        "    }",
        "    cth = 0.5 * (Rr[0] + Rr[4] + Rr[8] - 1.0);",
        "    v[0] = Rr[7] - Rr[5];",
        "    v[1] = Rr[2] - Rr[6];",
        "    v[2] = Rr[3] - Rr[1];",
        "    s2 = 0.5 * sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);",
        "    th = atan2(s2, cth);",
        "    if (th < 1e-4) {",
        "        q = 0.5 + th * th / 12.0;",
        "        for (i = 0; i < 3; ++i) {",
        "            phi[i] = q * v[i];",
        "        }",
        "    } else if (3.141592653589793 - th > 0.1) {",
        "        q = th / (2.0 * s2);",
        "        for (i = 0; i < 3; ++i) {",
        "            phi[i] = q * v[i];",
        "        }",
        "    } else { /* near pi: the axis from R + R^T, its sign from the skew part */",
        "        int k = 0;",
        "        double d;",
        "        double dot = 0.0;",
        "        if (cth > 1.0) {",
        "            cth = 1.0;",
        "        }",
        "        if (cth < -1.0) {",
        "            cth = -1.0;",
        "        }",
        "        if (Rr[4] > Rr[4 * k]) {",
        "            k = 1;",
        "        }",
        "        if (Rr[8] > Rr[4 * k]) {",
        "            k = 2;",
        "        }",
        "        d = (Rr[4 * k] - cth) / (1.0 - cth);",
        "        d = sqrt(d > 0.0 ? d : 0.0);",
        "        for (i = 0; i < 3; ++i) {",
        "            phi[i] = i == k ? d : (0.5 * (Rr[3 * i + k] + Rr[3 * k + i]) / (1.0 - cth)) / d;",
        "            dot += phi[i] * v[i];",
        "        }",
        "        for (i = 0; i < 3; ++i) {",
        "            phi[i] = (dot < 0.0 ? -th : th) * phi[i];",
        "        }",
        "    }",
        "    th = sqrt(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2]);",
        "    q = th < 1e-6 ? 1.0 / 12.0 + th * th / 720.0",
        "                  : 1.0 / (th * th) - (1.0 + cos(th)) / (2.0 * th * sin(th));",
        "    S[0] = 0.0;",
        "    S[1] = -phi[2];",
        "    S[2] = phi[1];",
        "    S[3] = phi[2];",
        "    S[4] = 0.0;",
        "    S[5] = -phi[0];",
        "    S[6] = -phi[1];",
        "    S[7] = phi[0];",
        "    S[8] = 0.0;",
        "    for (i = 0; i < 3; ++i) {",
        "        double acc = 0.0;",
        "        x[i] = p[i];",
        "        x[3 + i] = c->L * phi[i];",
        "        xdot[i] = twist[i];",
        "        for (j = 0; j < 3; ++j) { /* J_l^-1 = I - S/2 + q S^2 */",
        "            double s2ij = S[3 * i] * S[j] + S[3 * i + 1] * S[3 + j] + S[3 * i + 2] * S[6 + j];",
        "            double jl = (i == j ? 1.0 : 0.0) - 0.5 * S[3 * i + j] + q * s2ij;",
        "            acc += jl * twist[3 + j];",
        "        }",
        "        xdot[3 + i] = c->L * acc;",
        "    }",
        "}",
        "",
    ]


def c_header(ctrl: ControllerExport, *, m: int | None = None) -> str:
    """The header ``lyapforce_controller.h`` of one exported controller.

    Parameters
    ----------
    ctrl : ControllerExport
        The controller (:func:`lyapforce.export.controller.controller_export`).
    m : int, optional
        ``LF_M``, the operational dimension; default ``ctrl.m``. Every vector of ``ctrl``
        must have that length.

    Returns
    -------
    str
    """
    m = ctrl.m if m is None else int(m)
    for name in ("f_d", "normal", "x_target"):
        if len(getattr(ctrl, name)) != m:
            raise ValueError(f"{name} has {len(getattr(ctrl, name))} entries, not LF_M = {m}")
    s = ctrl.sensor
    ns = s.states
    delay = int(ctrl.software_delay)  # what lf_step holds back itself (0 when the interface delays)
    if delay not in (0, 1):
        raise ValueError("computation_delay must be 0 or 1 sample")
    L: list[str] = []
    L += _comment([
        "lyapforce_controller.h - the certified digital force/position controller, law (16) of "
        "Chiaverini & Siciliano's parallel control, exactly as lyapforce analysed it.",
        "", *header_lines(ctrl), "",
        "API: lf_certified_params() gives the exported parameters (copy them to set u_max or "
        "period_tolerance: lf_params p = *lf_certified_params();); lf_reset(&s) before the first "
        "sample; status = lf_step(p, &s, x, xdot, f, g, u) once per sample period T, all arrays of "
        "length LF_M; lf_period_ok(p, dt) for the measured period. No allocation, no global state; "
        "only <math.h>.",
        "", *runtime_lines(ctrl, c=True), "",
        f"Law text sha256 {LAW_HASH} (printed from the derivation by sympy's C99 printer).",
    ])
    L += [
        "#ifndef LYAPFORCE_CONTROLLER_H",
        "#define LYAPFORCE_CONTROLLER_H",
        "",
        "#include <math.h>",
        "",
        "#if defined(__FINITE_MATH_ONLY__) && __FINITE_MATH_ONLY__",
        "#error \"lyapforce_controller.h: compiled with -ffast-math or -ffinite-math-only, which remove "
        "lf_step's guard against NaN and inf inputs; compile this file without them\"",
        "#endif",
        "",
        f"#define LF_M {m}",
        f"#define LF_NS {ns} /* sensor chain states per force component (delay line, then filter) */",
        f"#define LF_COMPUTATION_DELAY {delay}",
        f"#define LF_CERTIFIED {1 if ctrl.certified else 0}",
        *(f"#define LF_INTEGRAL_{k.upper()} {v}" for k, v in INTEGRAL_CODES.items()),
        "/* lf_step's status: LF_OK, or a sum of the bit flags below (the comment above says each policy) */",
        *(f"#define LF_{k.upper()} {v}{_STATUS_NOTES[k]}" for k, v in STATUS_CODES.items()),
        f"#define LF_PERIOD_TOLERANCE {_lit(PERIOD_TOLERANCE)} /* lf_period_ok: |dt - T| <= this * T by default */",
        "",
        "typedef struct lf_params lf_params;",
        "typedef struct lf_state lf_state;",
        "",
        "struct lf_params {",
        "    double kp;                 /* k_P, N/m */",
        "    double kd;                 /* k_D, N s/m */",
        "    double kf;                 /* k_F, dimensionless */",
        "    double ki;                 /* k_I, 1/s */",
        "    double T;                  /* sample period, s */",
        "    double f_d[LF_M];          /* force set point f_d = f_dn n, N */",
        "    double n[LF_M];            /* plane normal n, into the environment */",
        "    double x_target[LF_M];     /* position set point x_d, m */",
        "    int integral;              /* LF_INTEGRAL_ALWAYS, _IN_CONTACT or _CLAMPED */",
        "    double integral_limit;     /* clamp of |w|, N s (LF_INTEGRAL_CLAMPED) */",
        "    double contact_threshold;  /* n.m above which the integral runs, N (LF_INTEGRAL_IN_CONTACT) */",
        "    double approach_speed;     /* speed of the set point ramp, m/s; 0: no ramp */",
    ]
    if ns:
        L += [
            "    double sensor_A[LF_NS][LF_NS]; /* s_{j+1} = A s_j + B r_j */",
            "    double sensor_B[LF_NS];",
            "    double sensor_C[LF_NS];        /* m_j = C s_j + D r_j */",
            "    double sensor_steady[LF_NS];   /* (I - A)^-1 B: the start at the first sample */",
        ]
    six = ctrl.m == 6
    L += ["    double sensor_D;               /* the chain's feed-through: m_j = C s_j + D r_j */"]
    if six:
        L += [
            "    double R0[9];              /* R_0 of x = (p, L phi), R = exp([phi]x) R_0, row by row */",
            "    double L;                  /* the length scale L of the orientation coordinates, m */",
        ]
    L += [
        "    double u_max[LF_M];        /* |u_i| <= u_max[i], N; 0: no limit (the certified law (16)) */",
        "    double period_tolerance;   /* lf_period_ok: |dt - T| <= period_tolerance T */",
        "};",
        "",
        "struct lf_state {",
        "    unsigned long j;           /* samples since the reset */",
        "    int started;               /* 0 until the first lf_step after a reset */",
        "    double x0[LF_M];           /* x of the first step: the start of the set point ramp, m */",
        "    double w[LF_M];            /* force integral w, N s */",
        "    double fm[LF_M];           /* the last step's force after the sensor chain, N (for logging) */",
        "    double xd[LF_M];           /* the last step's set point x_d, m (for logging) */",
    ]
    if ns:
        L.append("    double sensor[LF_NS][LF_M]; /* sensor chain state, one column per force component */")
    L.append("    double u_held[LF_M];       /* the last command computed (after u_max), N: "
             + ("returned at the next sample, and " if delay else "") + "output on a rejected sample */")
    L += ["};", ""]

    init = [_lit(ctrl.kp), _lit(ctrl.kd), _lit(ctrl.kf), _lit(ctrl.ki), _lit(ctrl.sample_period),
            _vec(ctrl.f_d), _vec(ctrl.normal), _vec(ctrl.x_target), str(INTEGRAL_CODES[ctrl.integral]),
            _lit(ctrl.integral_limit), _lit(ctrl.contact_threshold), _lit(ctrl.approach_speed)]
    if ns:
        init += ["{" + ", ".join(_vec(row) for row in s.A) + "}", _vec(s.B), _vec(s.C), _vec(s.steady)]
    init.append(_lit(s.D))
    if six:
        assert ctrl.coordinates is not None
        init += [_vec(tuple(ctrl.coordinates["R0"])), _lit(ctrl.coordinates["length_scale"])]
    init += [_vec((0.0,) * m), "LF_PERIOD_TOLERANCE"]  # no output limit: the certified law
    L += [
        "/* The exported gains, task and settings (positional initialiser: valid C99 and C++). */",
        "static inline const lf_params *lf_certified_params(void)",
        "{",
        "    static const lf_params params = {",
        *(f"        {v}," for v in init[:-1]),
        f"        {init[-1]}",
        "    };",
        "    return &params;",
        "}",
        "",
        *(_coordinates_function() if six else []),
        "/* Start again: w = 0, the ramp starts from the x of the next lf_step, the sensor chain from its sample. */",
        "static inline void lf_reset(lf_state *s)",
        "{",
        "    int i;",
        "    s->j = 0;",
        "    s->started = 0;",
        "    for (i = 0; i < LF_M; ++i) {",
        "        s->x0[i] = 0.0;",
        "        s->w[i] = 0.0;",
        "        s->fm[i] = 0.0;",
        "        s->xd[i] = 0.0;",
        "        s->u_held[i] = 0.0;",
        "    }",
    ]
    if ns:
        L += [
            "    {",
            "        int k;",
            "        for (k = 0; k < LF_NS; ++k) {",
            "            for (i = 0; i < LF_M; ++i) {",
            "                s->sensor[k][i] = 0.0;",
            "            }",
            "        }",
            "    }",
        ]
    L += [
        "}",
        "",
        "/* 1 when the measured sample period dt (s) is within p->period_tolerance of T, else 0 (also for",
        " * a NaN, infinite or non-positive dt; a negative or NaN period_tolerance flags every dt); the bound",
        " * |dt - T| <= period_tolerance T holds to 1e-12 relative, so that dt = (1 + tol) T passes despite",
        " * rounding. It only reports: nothing rescales the gains. */",
        "static inline int lf_period_ok(const lf_params *p, double dt)",
        "{",
        "    return isfinite(dt) && dt > 0.0 && fabs(dt - p->T) <= p->period_tolerance * p->T * (1.0 + 1e-12);",
        "}",
        "",
        "/* One sample: x, xdot (m, m/s), f the raw contact force the arm exerts (N), g = g(x) (N) -> u (N).",
        " * Returns LF_OK or a sum of LF_NONFINITE_INPUT, LF_SATURATED, LF_BAD_PARAMS (the comment above). */",
        "static inline int lf_step(const lf_params *p, lf_state *s, const double x[], const double xdot[],",
        "                          const double f[], const double g[], double u[])",
        "{",
        "    double xd[LF_M];",
        "    double fm[LF_M];",
        "    double un[LF_M];",
        "    int clipped[LF_M];",
        "    int status = LF_OK;",
        "    int bad = 0;",
        "    int i;",
        *(["    int k;", "    int l;"] if ns else []),
        "    /* (0) the guard: a sample with a non-finite input (or a negative or NaN limit) is rejected, the",
        "     * state untouched; the output is the held command (g alone before any valid sample) */",
        "    for (i = 0; i < LF_M; ++i) {",
        "        if (!(isfinite(x[i]) && isfinite(xdot[i]) && isfinite(f[i]) && isfinite(g[i]))) {",
        "            bad |= LF_NONFINITE_INPUT;",
        "        }",
        "        if (!(p->u_max[i] >= 0.0)) {",
        "            bad |= LF_BAD_PARAMS;",
        "        }",
        "    }",
        "    if (bad) {",
        "        for (i = 0; i < LF_M; ++i) {",
        "            u[i] = s->started ? s->u_held[i] : (isfinite(g[i]) ? g[i] : 0.0);",
        "        }",
        "        return bad;",
        "    }",
        "    if (!s->started) {",
        "        for (i = 0; i < LF_M; ++i) {",
        "            s->x0[i] = x[i];",
        "        }",
    ]
    if ns:
        L += [
            "        for (k = 0; k < LF_NS; ++k) {",
            "            for (i = 0; i < LF_M; ++i) {",
            "                s->sensor[k][i] = p->sensor_steady[k] * f[i];",
            "            }",
            "        }",
        ]
    L += [
        "        s->started = 1;",
        "    }",
        "    /* (1) set point */",
        "    if (p->approach_speed > 0.0) {",
        "        double l2 = 0.0;",
        "        double len;",
        "        for (i = 0; i < LF_M; ++i) {",
        "            double d = p->x_target[i] - s->x0[i];",
        "            l2 += d * d;",
        "        }",
        "        len = sqrt(l2);",
        "        if (len == 0.0) {",
        "            for (i = 0; i < LF_M; ++i) {",
        "                xd[i] = p->x_target[i];",
        "            }",
        "        } else {",
        "            double a = p->approach_speed * ((double)s->j * p->T) / len;",
        "            if (a > 1.0) {",
        "                a = 1.0;",
        "            }",
        "            for (i = 0; i < LF_M; ++i) {",
        "                xd[i] = s->x0[i] + a * (p->x_target[i] - s->x0[i]);",
        "            }",
        "        }",
        "    } else {",
        "        for (i = 0; i < LF_M; ++i) {",
        "            xd[i] = p->x_target[i];",
        "        }",
        "    }",
        "    /* (2) sensor chain: m = C s + D r, then s = A s + B r */",
    ]
    if ns:
        L += [
            "    {",
            "        double next[LF_NS][LF_M];",
            "        for (i = 0; i < LF_M; ++i) {",
            "            double acc = 0.0;",
            "            for (k = 0; k < LF_NS; ++k) {",
            "                acc += p->sensor_C[k] * s->sensor[k][i];",
            "            }",
            "            fm[i] = acc + p->sensor_D * f[i];",
            "            for (k = 0; k < LF_NS; ++k) {",
            "                double a = 0.0;",
            "                for (l = 0; l < LF_NS; ++l) {",
            "                    a += p->sensor_A[k][l] * s->sensor[l][i];",
            "                }",
            "                next[k][i] = a + p->sensor_B[k] * f[i];",
            "            }",
            "        }",
            "        for (k = 0; k < LF_NS; ++k) {",
            "            for (i = 0; i < LF_M; ++i) {",
            "                s->sensor[k][i] = next[k][i];",
            "            }",
            "        }",
            "    }",
        ]
    else:
        L += [
            "    for (i = 0; i < LF_M; ++i) {",
            "        fm[i] = f[i];",
            "    }",
        ]
    L += [
        "    /* (3) the law (16), generated from the derivation; then the optional limit |u_i| <= u_max[i]",
        "     * (not the certified law where it acts) */",
        "    for (i = 0; i < LF_M; ++i) {",
        f"        un[i] = {C_LAW};",
        "        clipped[i] = 0;",
        "        if (p->u_max[i] > 0.0) {",
        "            if (un[i] > p->u_max[i]) {",
        "                un[i] = p->u_max[i];",
        "                clipped[i] = 1;",
        "            } else if (un[i] < -p->u_max[i]) {",
        "                un[i] = -p->u_max[i];",
        "                clipped[i] = 1;",
        "            }",
        "        }",
        "        if (clipped[i]) {",
        "            status |= LF_SATURATED;",
        "        }",
        "    }",
    ]
    # [digital-loop] computation delay: apply the u of the previous sample (the first sample after
    # a reset applies its own, as the simulator's digital loop does); u_held is also the command a
    # rejected sample outputs
    L += [
        "    for (i = 0; i < LF_M; ++i) {",
        "        u[i] = s->j == 0 ? un[i] : s->u_held[i];" if delay else "        u[i] = un[i];",
        "        s->u_held[i] = un[i];",
        "    }",
    ]
    if delay:  # the held command was clipped by the limit of its own sample: clip it by today's too
        L += [
            "    for (i = 0; i < LF_M; ++i) {",
            "        if (p->u_max[i] > 0.0 && (u[i] > p->u_max[i] || u[i] < -p->u_max[i])) {",
            "            u[i] = u[i] > 0.0 ? p->u_max[i] : -p->u_max[i];",
            "            status |= LF_SATURATED;",
            "        }",
            "    }",
        ]
    L += [
        "    for (i = 0; i < LF_M; ++i) {",
        "        s->fm[i] = fm[i];",
        "        s->xd[i] = xd[i];",
        "    }",
        "    /* (4) the force integral, held with the sample (rectangle rule, from the derivation); a clipped",
        "     * component's holds (anti-windup) */",
        "    if (p->integral == LF_INTEGRAL_IN_CONTACT) {",
        "        double nm = 0.0;",
        "        for (i = 0; i < LF_M; ++i) {",
        "            nm += p->n[i] * fm[i];",
        "        }",
        "        if (nm > p->contact_threshold) {",
        "            for (i = 0; i < LF_M; ++i) {",
        "                if (!clipped[i]) {",
        f"                    s->w[i] = {C_INTEGRAL};",
        "                }",
        "            }",
        "        }",
        "    } else {",
        "        for (i = 0; i < LF_M; ++i) {",
        "            if (!clipped[i]) {",
        f"                s->w[i] = {C_INTEGRAL};",
        "            }",
        "        }",
        "        if (p->integral == LF_INTEGRAL_CLAMPED) {",
        "            double w2 = 0.0;",
        "            double norm;",
        "            for (i = 0; i < LF_M; ++i) {",
        "                w2 += s->w[i] * s->w[i];",
        "            }",
        "            norm = sqrt(w2);",
        "            if (norm > p->integral_limit) {",
        "                for (i = 0; i < LF_M; ++i) {",
        "                    s->w[i] = s->w[i] * (p->integral_limit / norm);",
        "                }",
        "            }",
        "        }",
        "    }",
        "    s->j += 1;",
        "    return status;",
        "}",
        "",
        "#endif /* LYAPFORCE_CONTROLLER_H */",
        "",
    ]
    return "\n".join(L)
