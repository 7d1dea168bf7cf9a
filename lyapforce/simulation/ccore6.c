/* The 6-joint C core: the loops of lyapforce/simulation/fastsim6.py (_loop6, the continuous-time
 * loop, and _digital6, the digital one) in C99, operation for operation (see
 * lyapforce/simulation/ccore.py).
 *
 * Built after ccore.c in one translation unit: the chain of six joints (lf6_model, lf6_ws,
 * lf6_dyn, lf6_chain, lf6_solve_in, lf6_solve) and the held plant steps (lf6_accel_force,
 * lf6_rk4_hold, lf6_analog_hold: fastsim's _accel_force, _rk4_hold, _analog_hold) are ccore.c's
 * chain part compiled again at LF_N = 6, and the sensor chain (lf_sense, the lf_run / lf_state
 * fields of the delay line and the filters) is ccore.c's own. The law is the derivation's printed
 * u_i of (16) (lf_law_component, C_CORE_LAWS) on the six components with g = 0, as fastsim6's
 * _torque evaluates the generated component form; nothing here retypes an equation of the paper.
 *
 * Every function mirrors its numba namesake in fastsim6.py (or in fastsim.py: _integrate and
 * _setpoint on six components), with the same
 * order of floating-point operations, so that the two cores agree to rounding
 * (tests/test_ccore6.py). A run goes in chunks of steps (lf6_loop / lf6_digital return after
 * i_end), its state kept in lf6_state between calls.
 */

#define LF6_PI 3.141592653589793 /* math.pi */

typedef struct {
    double q0[6], x_d[6], f_d[6];
    double R0T[3][3], frot[3][3], L;  /* R0^T, the tool frame's rotation in its joint, the length scale */
    double gains[4], h, T, qd_max;
    int64_t steps, substeps, record_every;
    /* ramp in x = (p, L phi): t_switch, speed, start, direction, length */
    double t_sw, speed, start[6], direction[6], length;
    /* integral variant (0 always, 1 in_contact, 2 clamped), threshold, limit, computation delay */
    int64_t variant, late;
    double threshold, limit;
    /* what the shared stages read (lf_sense, lf6_accel_force, lf6_rk4_hold, lf6_analog_hold): the
     * plane (nrm, c0, k) and the sensor chain (delay, nf, na, Pf, gf, cf, xrest, Af, bfa, ca) */
    lf_run base;
} lf6_run;

typedef struct {
    double *t, *q, *x, *f, *qd, *w, *xd;   /* the kept steps (xd NULL: not kept) */
    double *ts, *fm, *ws, *xds;            /* every sample of a digital run */
} lf6_out;

typedef struct {
    int64_t i, rec, smp, done, diverged, losses, in_contact;
    double max_pen;
    double q[6], qd[6], w[6], x_d[6], tau[6], tau_late[6];
    lf_state sense;                   /* the sensor chain's state (delay line, filters) */
} lf6_state;

/* _log3: the rotation vector of R */
static void lf6_log3(const double R[3][3], double *out)
{
    double tr = R[0][0] + R[1][1] + R[2][2];
    double c = 0.5 * (tr - 1.0);
    double v[3];
    v[0] = R[2][1] - R[1][2];
    v[1] = R[0][2] - R[2][0];
    v[2] = R[1][0] - R[0][1];
    double s2 = 0.5 * sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    double th = atan2(s2, c);
    if (th < 1e-4) {
        double s = 0.5 + th * th / 12.0;
        for (int i = 0; i < 3; i++)
            out[i] = s * v[i];
        return;
    }
    if (LF6_PI - th > 0.1) {
        double s = th / (2.0 * s2);
        for (int i = 0; i < 3; i++)
            out[i] = s * v[i];
        return;
    }
    c = c > -1.0 ? c : -1.0; /* max(-1.0, c): -1.0 unless c is larger */
    c = c < 1.0 ? c : 1.0;   /* min(1.0, c): 1.0 unless c is smaller */
    int k = 0;
    if (R[1][1] > R[k][k])
        k = 1;
    if (R[2][2] > R[k][k])
        k = 2;
    double a[3];
    double e = (R[k][k] - c) / (1.0 - c);
    double d = sqrt(0.0 > e ? 0.0 : e); /* max(e, 0.0): e unless 0.0 is larger */
    for (int i = 0; i < 3; i++)
        a[i] = i != k ? (0.5 * (R[i][k] + R[k][i]) / (1.0 - c)) / d : d;
    if (a[0] * v[0] + a[1] * v[1] + a[2] * v[2] < 0.0)
        for (int i = 0; i < 3; i++)
            a[i] = -a[i];
    for (int i = 0; i < 3; i++)
        out[i] = th * a[i];
}

/* _jl_inv: J_l(phi)^-1 */
static void lf6_jl_inv(const double *phi, double out[3][3])
{
    double th = sqrt(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2]);
    double c;
    if (th < 1e-6)
        c = 1.0 / 12.0 + th * th / 720.0;
    else
        c = 1.0 / (th * th) - (1.0 + cos(th)) / (2.0 * th * sin(th));
    double S[3][3] = {{0.0, 0.0, 0.0}, {0.0, 0.0, 0.0}, {0.0, 0.0, 0.0}};
    S[0][1] = -phi[2];
    S[0][2] = phi[1];
    S[1][2] = -phi[0];
    S[1][0] = phi[2];
    S[2][0] = -phi[1];
    S[2][1] = phi[0];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double s2 = S[i][0] * S[0][j] + S[i][1] * S[1][j] + S[i][2] * S[2][j];
            out[i][j] = ((i == j ? 1.0 : 0.0) - 0.5 * S[i][j]) + c * s2;
        }
}

/* _pose6: x = (p, L phi), J_x, and the chain's B_Q, b, g_Q (in d) */
static void lf6_pose6(const lf6_model *m, const lf6_run *r, const double *q, const double *qd, lf6_ws *ws,
                      lf6_dyn *d, double *x, double Jx[6][6])
{
    lf6_chain(m, q, qd, ws, d);
    double (*R)[3][3] = ws->R, (*z)[3] = ws->z;
    int jf = (int)m->frame[0] + 1;
    double Rt[3][3], Rr[3][3], phi[3], Jli[3][3], Jw[3][6];
    for (int a = 0; a < 3; a++)
        for (int c = 0; c < 3; c++)
            Rt[a][c] = R[jf][a][0] * r->frot[0][c] + R[jf][a][1] * r->frot[1][c] + R[jf][a][2] * r->frot[2][c];
    for (int a = 0; a < 3; a++)
        for (int c = 0; c < 3; c++)
            Rr[a][c] = Rt[a][0] * r->R0T[0][c] + Rt[a][1] * r->R0T[1][c] + Rt[a][2] * r->R0T[2][c];
    lf6_log3((const double (*)[3])Rr, phi);
    lf6_jl_inv(phi, Jli);
    for (int a = 0; a < 3; a++)
        for (int j = 0; j < 6; j++)
            Jw[a][j] = 0.0;
    for (int j = 0; j < 6; j++)
        if (m->anc[jf - 1][j] == 1 && m->ints[j][1] == 0) {
            int vj = (int)m->ints[j][2];
            for (int a = 0; a < 3; a++)
                Jw[a][vj] = z[j][a];
        }
    for (int a = 0; a < 3; a++) {
        x[a] = d->x[a];
        x[3 + a] = r->L * phi[a];
        for (int j = 0; j < 6; j++) {
            Jx[a][j] = d->J[a][j];
            Jx[3 + a][j] = r->L * (Jli[a][0] * Jw[0][j] + Jli[a][1] * Jw[1][j] + Jli[a][2] * Jw[2][j]);
        }
    }
}

/* _torque: tau = J_x^T (u - g) + g_Q, u - g the printed u_i of (16) on the six components (g = 0) */
static void lf6_torque(const lf6_run *r, const double *x, const double Jx[6][6], const double *qd,
                       const double *x_d, const double *fm, const double *w, const double *g, double *tau)
{
    const double *gn = r->gains;
    double xdot[6], u[6];
    for (int a = 0; a < 6; a++) {
        double s = 0.0;
        for (int j = 0; j < 6; j++)
            s += Jx[a][j] * qd[j];
        xdot[a] = s;
    }
    for (int a = 0; a < 6; a++)
        u[a] = lf_law_component(gn[0], gn[1], gn[2], gn[3], x[a], xdot[a], x_d[a], r->f_d[a], fm[a], w[a], 0.0);
    for (int j = 0; j < 6; j++) {
        double s = g[j];
        for (int a = 0; a < 6; a++)
            s += Jx[a][j] * u[a];
        tau[j] = s;
    }
}

/* _deriv: (q'', w') of the continuous closed loop, x and f; returns the penetration */
static double lf6_deriv(const lf6_model *m, const lf6_run *r, const double *q, const double *qd, const double *w,
                        lf6_ws *ws, double *acc, double *wdot, double *x, double *f)
{
    lf6_dyn d;
    double Jx[6][6], tau[6], rhs[6];
    lf6_pose6(m, r, q, qd, ws, &d, x, Jx);
    double pen = r->base.nrm[0] * x[0] + r->base.nrm[1] * x[1] + r->base.nrm[2] * x[2] - r->base.c0;
    for (int a = 0; a < 6; a++)
        f[a] = 0.0;
    if (pen > 0.0)
        for (int a = 0; a < 3; a++)
            f[a] = r->base.k * pen * r->base.nrm[a];
    lf6_torque(r, x, (const double (*)[6])Jx, qd, r->x_d, f, w, d.g, tau);
    for (int j = 0; j < 6; j++) {
        double s = tau[j] - d.b[j];
        for (int a = 0; a < 3; a++)
            s -= Jx[a][j] * f[a];
        rhs[j] = s;
    }
    lf6_solve((const double (*)[6])d.M, rhs, acc);
    for (int a = 0; a < 6; a++)
        wdot[a] = r->f_d[a] - f[a];
    return pen;
}

/* _contact_count */
static void lf6_contact_count(lf6_state *s, double pen)
{
    s->max_pen = pen > s->max_pen ? pen : s->max_pen; /* max(max_pen, pen) */
    if (pen > 0.0) {
        s->in_contact = 1;
    } else if (s->in_contact) {
        s->losses += 1;
        s->in_contact = 0;
    }
}

/* _bad: a non-finite state or a joint speed above qd_max */
static int lf6_bad(const double *q, const double *qd, double qd_max)
{
    for (int j = 0; j < 6; j++)
        if (!(isfinite(q[j]) && isfinite(qd[j])) || fabs(qd[j]) > qd_max)
            return 1;
    return 0;
}

/* one kept step */
static void lf6_keep(const lf6_out *o, lf6_state *s, double t, const double *x, const double *f)
{
    int64_t k = s->rec;
    o->t[k] = t;
    memcpy(o->q + 6 * k, s->q, 6 * sizeof(double));
    memcpy(o->x + 6 * k, x, 6 * sizeof(double));
    memcpy(o->f + 6 * k, f, 6 * sizeof(double));
    memcpy(o->qd + 6 * k, s->qd, 6 * sizeof(double));
    memcpy(o->w + 6 * k, s->w, 6 * sizeof(double));
    if (o->xd != NULL)
        memcpy(o->xd + 6 * k, s->x_d, 6 * sizeof(double));
    s->rec = k + 1;
}

/* The state after step i - 1, measured at step i (contact, losses, the kept row); 1 when i is the last step. */
static int lf6_measured(const lf6_out *o, lf6_state *s, const lf6_run *r, int64_t i, const double *x, const double *f,
                        double pen)
{
    if (i > 0)
        lf6_contact_count(s, pen);
    if (i == 0 || i % r->record_every == 0 || i == r->steps)
        lf6_keep(o, s, (double)i * r->h, x, f);
    if (i == r->steps) {
        s->i = i + 1;
        return 1;
    }
    return 0;
}

/* After step i: its count and the divergence test; 1 when the run ends there. */
static int lf6_stepped(lf6_state *s, int64_t i, double qd_max)
{
    s->done = i + 1;
    if (!lf6_bad(s->q, s->qd, qd_max))
        return 0;
    s->diverged = 1;
    s->i = i + 1;
    return 1;
}

/* The start of a run (state before step 0); line: the delay line, max(delay, 1) rows of 3. */
int lf6_start(const lf6_run *r, lf6_state *s, double *line)
{
    const lf_run *c = &r->base;
    if (c->nf > LF_FMAX || c->na > LF_FMAX || c->delay < 0 || c->nf < 0 || c->na < 0 || r->substeps < 1
        || r->record_every < 1 || r->steps < 0)
        return -1;
    memset(s, 0, sizeof *s);
    s->sense.line = line;
    memcpy(s->q, r->q0, sizeof s->q);
    memcpy(s->x_d, r->x_d, sizeof s->x_d);
    return 0;
}

/* _loop6: steps s->i .. i_end - 1 of the continuous-time loop (RK4 on (q, q', w)); returns 1 when the run ended. */
int lf6_loop(const lf6_model *m, const lf6_run *r, lf6_state *s, const lf6_out *o, int64_t i_end)
{
    lf6_ws ws;
    const double h = r->h;
    double *q = s->q, *qd = s->qd, *w = s->w;
    if (i_end > r->steps + 1)
        i_end = r->steps + 1;
    for (int64_t i = s->i; i < i_end; i++) {
        double a1[6], a2[6], a3[6], a4[6], w1[6], w2[6], w3[6], w4[6], x[6], f[6], xs[6], fs[6];
        double v1[6], v2[6], v3[6], v4[6], qs[6], vs[6], is[6];
        double pen = lf6_deriv(m, r, q, qd, w, &ws, a1, w1, x, f);
        if (lf6_measured(o, s, r, i, x, f, pen))  /* the state after step i - 1 */
            return 1;
        for (int j = 0; j < 6; j++) {
            v1[j] = qd[j];
            qs[j] = q[j] + 0.5 * h * v1[j];
            vs[j] = qd[j] + 0.5 * h * a1[j];
            is[j] = w[j] + 0.5 * h * w1[j];
        }
        lf6_deriv(m, r, qs, vs, is, &ws, a2, w2, xs, fs);
        for (int j = 0; j < 6; j++) {
            v2[j] = qd[j] + 0.5 * h * a1[j];
            qs[j] = q[j] + 0.5 * h * v2[j];
            vs[j] = qd[j] + 0.5 * h * a2[j];
            is[j] = w[j] + 0.5 * h * w2[j];
        }
        lf6_deriv(m, r, qs, vs, is, &ws, a3, w3, xs, fs);
        for (int j = 0; j < 6; j++) {
            v3[j] = qd[j] + 0.5 * h * a2[j];
            qs[j] = q[j] + h * v3[j];
            vs[j] = qd[j] + h * a3[j];
            is[j] = w[j] + h * w3[j];
        }
        lf6_deriv(m, r, qs, vs, is, &ws, a4, w4, xs, fs);
        for (int j = 0; j < 6; j++) {
            v4[j] = qd[j] + h * a3[j];
            q[j] = q[j] + h / 6 * (v1[j] + 2 * v2[j] + 2 * v3[j] + v4[j]);
            qd[j] = qd[j] + h / 6 * (a1[j] + 2 * a2[j] + 2 * a3[j] + a4[j]);
            w[j] = w[j] + h / 6 * (w1[j] + 2 * w2[j] + 2 * w3[j] + w4[j]);
        }
        if (lf6_stepped(s, i, r->qd_max))
            return 1;
    }
    s->i = i_end;
    return 0;
}

/* fastsim._setpoint on six components */
static void lf6_setpoint(const lf6_run *r, double t, double *x_d)
{
    if (t < r->t_sw - 1e-12 || r->length == 0.0) {
        memcpy(x_d, r->x_d, 6 * sizeof(double));
        return;
    }
    double s = r->speed * (t - r->t_sw) / r->length;
    s = s < 1.0 ? s : 1.0; /* min(1.0, s) */
    for (int a = 0; a < 6; a++)
        x_d[a] = r->start[a] + s * r->direction[a];
}

/* fastsim._integrate on six components (n^T m over n_p, the position components) */
static void lf6_integrate(const lf6_run *r, double *w, const double *fm)
{
    if (r->variant == 1 && !(lf_dot3(r->base.nrm, fm) > r->threshold))
        return;
    for (int a = 0; a < 6; a++)
        w[a] = lf_law_integral(r->T, w[a], r->f_d[a], fm[a]);
    if (r->variant == 2) {
        double s = 0.0;
        for (int a = 0; a < 6; a++)
            s += w[a] * w[a];
        double norm = sqrt(s);
        if (norm > r->limit)
            for (int a = 0; a < 6; a++)
                w[a] = w[a] * (r->limit / norm);
    }
}

/* _digital6: steps s->i .. i_end - 1 of the digital loop; returns 1 when the run ended. */
int lf6_digital(const lf6_model *m, const lf6_run *r, lf6_state *s, const lf6_out *o, int64_t i_end)
{
    lf6_ws ws, wk;
    lf6_dyn d;
    const int ramped = r->speed > 0.0;
    const double h = r->h, t_smp = h * (double)r->substeps;
    const int64_t sub = r->substeps;
    double *q = s->q, *qd = s->qd, *w = s->w;
    if (i_end > r->steps + 1)
        i_end = r->steps + 1;
    for (int64_t i = s->i; i < i_end; i++) {
        double x[6], Jx[6][6], fp[3], f[6];
        lf6_pose6(m, r, q, qd, &ws, &d, x, Jx);
        double pen = r->base.nrm[0] * x[0] + r->base.nrm[1] * x[1] + r->base.nrm[2] * x[2] - r->base.c0;
        if (pen > 0.0) {
            double kp = r->base.k * pen;
            for (int a = 0; a < 3; a++)
                fp[a] = kp * r->base.nrm[a];
        } else {
            fp[0] = fp[1] = fp[2] = 0.0;
        }
        for (int a = 0; a < 6; a++)
            f[a] = a < 3 ? fp[a] : 0.0;
        if (lf6_measured(o, s, r, i, x, f, pen))  /* the state after step i - 1 */
            return 1;
        if (i % sub == 0) {
            int64_t j = i / sub, k = s->smp;
            double m3[3], fm[6];
            if (ramped)
                lf6_setpoint(r, (double)j * t_smp, s->x_d);
            /* 1-3. sense, delay line, digital filter (on f_p) */
            lf_sense(&r->base, &s->sense, j == 0, fp, NULL, m3);
            for (int a = 0; a < 6; a++)
                fm[a] = a < 3 ? m3[a] : 0.0;
            /* 4. command from the integral before its update */
            lf6_torque(r, x, (const double (*)[6])Jx, qd, s->x_d, fm, w, d.g, s->tau);
            o->ts[k] = (double)j * t_smp;
            memcpy(o->fm + 6 * k, fm, sizeof fm);
            memcpy(o->ws + 6 * k, w, 6 * sizeof(double));
            memcpy(o->xds + 6 * k, s->x_d, 6 * sizeof(double));
            s->smp = k + 1;
            /* 5. integral update, as the variant says */
            lf6_integrate(r, w, fm);
            /* 6. computation delay: hold the previous sample's command (the first's on the first) */
            if (r->late) {
                double now[6];
                if (j == 0)
                    memcpy(s->tau_late, s->tau, sizeof now);
                memcpy(now, s->tau, sizeof now);
                memcpy(s->tau, s->tau_late, sizeof now);
                memcpy(s->tau_late, now, sizeof now);
            }
        }
        /* 7. the plant over the step with tau held (the analog filter integrated alongside) */
        if (r->base.na > 0) {
            lf6_analog_hold(m, &r->base, q, qd, s->sense.Xa, s->tau, h, 1, &wk);
        } else {
            double rhs[6], a1[6];
            for (int c = 0; c < 6; c++)
                rhs[c] = s->tau[c] - d.b[c] - (Jx[0][c] * fp[0] + Jx[1][c] * fp[1] + Jx[2][c] * fp[2]);
            lf6_solve((const double (*)[6])d.M, rhs, a1);
            lf6_rk4_hold(m, &r->base, q, qd, a1, s->tau, h, &wk);
        }
        if (lf6_stepped(s, i, r->qd_max))
            return 1;
    }
    s->i = i_end;
    return 0;
}

/* _pose6 for tests: x (6), J_x (36), B_Q (36), g_Q (6) into out[84] */
void lf6_pose_of(const lf6_model *m, const lf6_run *r, const double *q, double *out)
{
    lf6_ws ws;
    lf6_dyn d;
    double x[6], Jx[6][6], qd[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    lf6_pose6(m, r, q, qd, &ws, &d, x, Jx);
    memcpy(out, x, sizeof x);
    memcpy(out + 6, Jx, sizeof Jx);
    memcpy(out + 42, d.M, 36 * sizeof(double));
    memcpy(out + 78, d.g, 6 * sizeof(double));
}

/* sizes of the 6-joint structures, checked against the ctypes mirror at load */
int64_t lf6_sizes(int64_t which)
{
    switch (which) {
    case 0: return (int64_t)sizeof(lf6_model);
    case 1: return (int64_t)sizeof(lf6_run);
    case 2: return (int64_t)sizeof(lf6_out);
    case 3: return (int64_t)sizeof(lf6_state);
    default: return -1;
    }
}
