/* The C simulation core: the loops of lyapforce/simulation/fastsim.py (_digital, _continuous)
 * in C99, operation for operation (see lyapforce/simulation/ccore.py).
 *
 * Built by lyapforce.simulation.ccore.build(): the generated laws (lyapforce/derivation/_derived.py,
 * C_CORE_LAWS: lf_law_paper, lf_law_full, lf_law_integral, printed from the derivation by
 * lyapforce.derivation.codegen.core_c_source) are written before this text; nothing here retypes
 * an equation of the paper.
 *
 * Every function mirrors its numba namesake in fastsim.py, with the same order of floating-point
 * operations, so that the two cores agree to rounding (tests/test_ccore.py). The chain has
 * LF_N = 3 joints; the outputs are the caller's arrays; a run goes in chunks of samples
 * (lf_digital / lf_continuous return after i_end), its state kept in lf_state between calls.
 *
 * The part between @chain-begin and @chain-end (the chain's model, work arrays, dynamics, linear
 * solver and the held plant steps _accel_force, _rk4_hold, _analog_hold) is written in LF_N: ccore.py compiles it a second time at LF_N = 6, its names
 * lf6_*, for the 6-joint loops of ccore6.c (one text of the chain for both).
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#define LF_FMAX 4   /* the largest filter order (state rows) */

typedef struct {
    double q0[3], qd0[3], integral0[3], xd0[3], xd1[3];
    double nrm[3], c0, k, f_d[3], x_inf[3];
    double T, h, r2, v2max;
    double gains[4], md;
    int64_t i_switch, substeps, steps, rk4, law;
    /* sensor chain: delay (samples), digital filter (nf rows), analog filter (na rows) */
    int64_t delay, nf, na;
    double Pf[LF_FMAX][LF_FMAX], gf[LF_FMAX], cf[LF_FMAX], xrest[LF_FMAX];
    double Af[LF_FMAX][LF_FMAX], bfa[LF_FMAX], ca[LF_FMAX];
    /* integral variant (0 always, 1 in_contact, 2 clamped), threshold, limit, computation delay */
    int64_t variant, late;
    double threshold, limit;
    /* ramp: t_switch, speed, start, direction, length */
    double t_sw, speed, start[3], direction[3], length;
    const double *noise;        /* (steps + 1, 3) or NULL */
} lf_run;

typedef struct {
    double *t, *q, *qd, *x, *J, *xdot, *f, *fm, *tau, *integral, *xd;
} lf_out;

typedef struct {
    int64_t i, count, diverged, head;
    double q[3], qd[3], integral[3], x_d[3], tau_held[3];
    double x_div[3], xdot_div[3];
    double *line;               /* the delay line, max(delay, 1) rows of 3 (the caller's array) */
    double Xd[LF_FMAX][3], Xa[LF_FMAX][3];
} lf_state;

static double lf_dot3(const double *a, const double *b)
{
    double s = 0.0;
    s += a[0] * b[0];
    s += a[1] * b[1];
    s += a[2] * b[2];
    return s;
}

/* _mv: out[i] = 0; out[i] += A[i][j] v[j] */
static void lf_mv(const double A[3][3], const double *v, double *out)
{
    for (int i = 0; i < 3; i++) {
        double s = 0.0;
        for (int j = 0; j < 3; j++)
            s += A[i][j] * v[j];
        out[i] = s;
    }
}

/* _mtv: A^T v */
static void lf_mtv(const double A[3][3], const double *v, double *out)
{
    for (int i = 0; i < 3; i++) {
        double s = 0.0;
        for (int j = 0; j < 3; j++)
            s += A[j][i] * v[j];
        out[i] = s;
    }
}

static void lf_rotation(const double *a, double angle, double R[3][3])
{
    double c = cos(angle), s = sin(angle);
    double v = 1.0 - c;
    R[0][0] = c + a[0] * a[0] * v;
    R[1][1] = c + a[1] * a[1] * v;
    R[2][2] = c + a[2] * a[2] * v;
    R[0][1] = a[0] * a[1] * v - a[2] * s;
    R[1][0] = a[0] * a[1] * v + a[2] * s;
    R[0][2] = a[0] * a[2] * v + a[1] * s;
    R[2][0] = a[0] * a[2] * v - a[1] * s;
    R[1][2] = a[1] * a[2] * v - a[0] * s;
    R[2][1] = a[1] * a[2] * v + a[0] * s;
}

static void lf_rigid(double *out, const double *a0, const double *wd, const double *w, const double *r)
{
    double c0 = w[1] * r[2] - w[2] * r[1];
    double c1 = w[2] * r[0] - w[0] * r[2];
    double c2 = w[0] * r[1] - w[1] * r[0];
    out[0] = a0[0] + wd[1] * r[2] - wd[2] * r[1] + w[1] * c2 - w[2] * c1;
    out[1] = a0[1] + wd[2] * r[0] - wd[0] * r[2] + w[2] * c0 - w[0] * c2;
    out[2] = a0[2] + wd[0] * r[1] - wd[1] * r[0] + w[0] * c1 - w[1] * c0;
}

/* _affine_columns: A X + b f^T */
static void lf_affine_columns(const double A[LF_FMAX][LF_FMAX], const double *bf, const double X[LF_FMAX][3],
                              const double *f, int na, double out[LF_FMAX][3])
{
    for (int r = 0; r < na; r++)
        for (int c = 0; c < 3; c++) {
            double s = 0.0;
            for (int j = 0; j < na; j++)
                s += A[r][j] * X[j][c];
            out[r][c] = s + bf[r] * f[c];
        }
}

static void lf_row_times(const double *c, const double X[LF_FMAX][3], int nr, double *out)
{
    out[0] = out[1] = out[2] = 0.0;
    for (int j = 0; j < nr; j++)
        for (int i = 0; i < 3; i++)
            out[i] += c[j] * X[j][i];
}

#define LF_N 3
/* @chain-begin: the chain at LF_N joints: its model, work arrays, dynamics, solver and the held
 * plant steps. ccore.py builds this part a second time at LF_N = 6 (names lf6_*) for the 6-joint
 * loops of ccore6.c. */
typedef struct {
    int64_t ints[LF_N][3];      /* parent, joint kind (0 revolute, 1 prismatic), velocity index */
    int64_t anc[LF_N][LF_N];
    double axis[LF_N][3];
    double rot[LF_N][3][3];
    double trans[LF_N][3];
    double mass[LF_N];
    double com[LF_N][3];
    double inertia[LF_N][3][3];
    double armature[LF_N];
    double frame[4];
    double grav[3];
    double masses[3];
    double weights[3][3];
    double center[3];
    int64_t kind;               /* 0 chain, 1 point model */
} lf_model;

/* the work arrays of _chain (fastsim._workspace), rows 0 the base */
typedef struct {
    double R[LF_N + 1][3][3], p[LF_N + 1][3], z[LF_N][3], w[LF_N + 1][3], wd[LF_N + 1][3], acc[LF_N + 1][3];
    double c[LF_N][3], Iw[LF_N][3][3], RS[3][3], X[3][3], r[3], f[LF_N][3], mom[LF_N][3];
    double Jv[3][LF_N], Jw[3][LF_N], IJw[3][LF_N];
} lf_ws;

/* what _dyn returns */
typedef struct {
    double x[3], J[3][LF_N], jdqd[3], M[LF_N][LF_N], b[LF_N], g[LF_N];
} lf_dyn;

/* _solve_in: M^{-1} x in place, Gaussian elimination with partial pivoting */
static void lf_solve_in(double M[LF_N][LF_N], double *x)
{
    const int n = LF_N;
    for (int c = 0; c < n; c++) {
        int p = c;
        for (int r = c + 1; r < n; r++)
            if (fabs(M[r][c]) > fabs(M[p][c]))
                p = r;
        if (p != c) {
            for (int j = 0; j < n; j++) {
                double t = M[c][j];
                M[c][j] = M[p][j];
                M[p][j] = t;
            }
            double t = x[c];
            x[c] = x[p];
            x[p] = t;
        }
        for (int r = c + 1; r < n; r++) {
            double fct = M[r][c] / M[c][c];
            for (int j = c; j < n; j++)
                M[r][j] -= fct * M[c][j];
            x[r] -= fct * x[c];
        }
    }
    for (int c = n - 1; c >= 0; c--) {
        double s = x[c];
        for (int j = c + 1; j < n; j++)
            s -= M[c][j] * x[j];
        x[c] = s / M[c][c];
    }
}

/* _solve: A^{-1} b without touching A */
static void lf_solve(const double A[LF_N][LF_N], const double *b, double *out)
{
    double M[LF_N][LF_N];
    memcpy(M, A, sizeof M);
    memcpy(out, b, LF_N * sizeof(double));
    lf_solve_in(M, out);
}

/* _chain: (x, J, J̇q̇, B_Q, b, g_Q) of the chain at (q, q̇) */
static void lf_chain(const lf_model *m, const double *q, const double *qd, lf_ws *ws, lf_dyn *d)
{
    const int n = LF_N;
    double (*R)[3][3] = ws->R, (*p)[3] = ws->p, (*z)[3] = ws->z, (*w)[3] = ws->w, (*wd)[3] = ws->wd;
    double (*acc)[3] = ws->acc, (*c)[3] = ws->c, (*Iw)[3][3] = ws->Iw;
    double (*RS)[3] = ws->RS, (*X)[3] = ws->X;
    for (int a = 0; a < 3; a++) {
        for (int b_ = 0; b_ < 3; b_++)
            R[0][a][b_] = a == b_ ? 1.0 : 0.0;
        p[0][a] = 0.0;
        w[0][a] = 0.0;
        wd[0][a] = 0.0;
        acc[0][a] = -m->grav[a];
    }
    for (int i = 0; i < n; i++) {
        int lam = (int)m->ints[i][0] + 1, kind = (int)m->ints[i][1], vi = (int)m->ints[i][2];
        int k = i + 1;
        for (int a = 0; a < 3; a++)
            for (int b_ = 0; b_ < 3; b_++)
                RS[a][b_] = R[lam][a][0] * m->rot[i][0][b_] + R[lam][a][1] * m->rot[i][1][b_]
                            + R[lam][a][2] * m->rot[i][2][b_];
        for (int a = 0; a < 3; a++) {
            z[i][a] = RS[a][0] * m->axis[i][0] + RS[a][1] * m->axis[i][1] + RS[a][2] * m->axis[i][2];
            p[k][a] = p[lam][a] + R[lam][a][0] * m->trans[i][0] + R[lam][a][1] * m->trans[i][1]
                      + R[lam][a][2] * m->trans[i][2];
        }
        double qi = q[vi], qdi = qd[vi];
        if (kind == 0) {
            lf_rotation(m->axis[i], qi, X);
            for (int a = 0; a < 3; a++)
                for (int b_ = 0; b_ < 3; b_++)
                    R[k][a][b_] = RS[a][0] * X[0][b_] + RS[a][1] * X[1][b_] + RS[a][2] * X[2][b_];
        } else {
            for (int a = 0; a < 3; a++) {
                p[k][a] += z[i][a] * qi;
                for (int b_ = 0; b_ < 3; b_++)
                    R[k][a][b_] = RS[a][b_];
            }
        }
        double r0 = p[k][0] - p[lam][0], r1 = p[k][1] - p[lam][1], r2 = p[k][2] - p[lam][2];
        double w0 = w[lam][0], w1 = w[lam][1], w2 = w[lam][2];
        double e0 = wd[lam][0], e1 = wd[lam][1], e2 = wd[lam][2];
        double c0 = w1 * r2 - w2 * r1;
        double c1 = w2 * r0 - w0 * r2;
        double c2 = w0 * r1 - w1 * r0;
        acc[k][0] = acc[lam][0] + e1 * r2 - e2 * r1 + w1 * c2 - w2 * c1;
        acc[k][1] = acc[lam][1] + e2 * r0 - e0 * r2 + w2 * c0 - w0 * c2;
        acc[k][2] = acc[lam][2] + e0 * r1 - e1 * r0 + w0 * c1 - w1 * c0;
        double zq0 = z[i][0] * qdi, zq1 = z[i][1] * qdi, zq2 = z[i][2] * qdi;
        double cx0 = w1 * zq2 - w2 * zq1;
        double cx1 = w2 * zq0 - w0 * zq2;
        double cx2 = w0 * zq1 - w1 * zq0;
        if (kind == 0) {
            w[k][0] = w0 + zq0;
            w[k][1] = w1 + zq1;
            w[k][2] = w2 + zq2;
            wd[k][0] = e0 + cx0;
            wd[k][1] = e1 + cx1;
            wd[k][2] = e2 + cx2;
        } else {
            w[k][0] = w0;
            w[k][1] = w1;
            w[k][2] = w2;
            wd[k][0] = e0;
            wd[k][1] = e1;
            wd[k][2] = e2;
            acc[k][0] += 2.0 * cx0;
            acc[k][1] += 2.0 * cx1;
            acc[k][2] += 2.0 * cx2;
        }
        for (int a = 0; a < 3; a++) {
            c[i][a] = p[k][a] + R[k][a][0] * m->com[i][0] + R[k][a][1] * m->com[i][1] + R[k][a][2] * m->com[i][2];
            for (int b_ = 0; b_ < 3; b_++)
                X[a][b_] = (R[k][a][0] * m->inertia[i][0][b_] + R[k][a][1] * m->inertia[i][1][b_]
                            + R[k][a][2] * m->inertia[i][2][b_]);
        }
        for (int a = 0; a < 3; a++)
            for (int b_ = 0; b_ < 3; b_++)
                Iw[i][a][b_] = X[a][0] * R[k][b_][0] + X[a][1] * R[k][b_][1] + X[a][2] * R[k][b_][2];
    }
    /* backward pass (RNEA) */
    double (*f)[3] = ws->f, (*mom)[3] = ws->mom;
    double *b = d->b;
    for (int i = 0; i < n; i++)
        for (int a = 0; a < 3; a++) {
            f[i][a] = 0.0;
            mom[i][a] = 0.0;
        }
    for (int i = n - 1; i >= 0; i--) {
        int k = i + 1;
        double r0 = c[i][0] - p[k][0], r1 = c[i][1] - p[k][1], r2 = c[i][2] - p[k][2];
        double w0 = w[k][0], w1 = w[k][1], w2 = w[k][2];
        double e0 = wd[k][0], e1 = wd[k][1], e2 = wd[k][2];
        double c0 = w1 * r2 - w2 * r1;
        double c1 = w2 * r0 - w0 * r2;
        double c2 = w0 * r1 - w1 * r0;
        double mi = m->mass[i];
        double F0 = mi * (acc[k][0] + e1 * r2 - e2 * r1 + w1 * c2 - w2 * c1);
        double F1 = mi * (acc[k][1] + e2 * r0 - e0 * r2 + w2 * c0 - w0 * c2);
        double F2 = mi * (acc[k][2] + e0 * r1 - e1 * r0 + w0 * c1 - w1 * c0);
        double I00 = Iw[i][0][0], I01 = Iw[i][0][1], I02 = Iw[i][0][2];
        double I10 = Iw[i][1][0], I11 = Iw[i][1][1], I12 = Iw[i][1][2];
        double I20 = Iw[i][2][0], I21 = Iw[i][2][1], I22 = Iw[i][2][2];
        double h0 = I00 * w0 + I01 * w1 + I02 * w2;
        double h1 = I10 * w0 + I11 * w1 + I12 * w2;
        double h2 = I20 * w0 + I21 * w1 + I22 * w2;
        f[i][0] += F0;
        f[i][1] += F1;
        f[i][2] += F2;
        mom[i][0] += I00 * e0 + I01 * e1 + I02 * e2 + w1 * h2 - w2 * h1 + r1 * F2 - r2 * F1;
        mom[i][1] += I10 * e0 + I11 * e1 + I12 * e2 + w2 * h0 - w0 * h2 + r2 * F0 - r0 * F2;
        mom[i][2] += I20 * e0 + I21 * e1 + I22 * e2 + w0 * h1 - w1 * h0 + r0 * F1 - r1 * F0;
        int vi = (int)m->ints[i][2];
        if (m->ints[i][1] == 0)
            b[vi] = z[i][0] * mom[i][0] + z[i][1] * mom[i][1] + z[i][2] * mom[i][2];
        else
            b[vi] = z[i][0] * f[i][0] + z[i][1] * f[i][1] + z[i][2] * f[i][2];
        int lam = (int)m->ints[i][0];
        if (lam >= 0) {
            double d0 = p[k][0] - p[lam + 1][0], d1 = p[k][1] - p[lam + 1][1], d2 = p[k][2] - p[lam + 1][2];
            double fi0 = f[i][0], fi1 = f[i][1], fi2 = f[i][2];
            f[lam][0] += fi0;
            f[lam][1] += fi1;
            f[lam][2] += fi2;
            mom[lam][0] += mom[i][0] + d1 * fi2 - d2 * fi1;
            mom[lam][1] += mom[i][1] + d2 * fi0 - d0 * fi2;
            mom[lam][2] += mom[i][2] + d0 * fi1 - d1 * fi0;
        }
    }
    /* B_Q and g_Q from the bodies' centre-of-mass Jacobians */
    double (*M)[LF_N] = d->M, *g = d->g;
    double (*Jv)[LF_N] = ws->Jv, (*Jw)[LF_N] = ws->Jw, (*IJw)[LF_N] = ws->IJw;
    for (int j = 0; j < n; j++) {
        g[j] = 0.0;
        for (int mm = 0; mm < n; mm++)
            M[j][mm] = 0.0;
    }
    for (int bd = 0; bd < n; bd++) {
        for (int j = 0; j < n; j++) {
            int vj = (int)m->ints[j][2];
            for (int a = 0; a < 3; a++) {
                Jv[a][vj] = 0.0;
                Jw[a][vj] = 0.0;
            }
            if (m->anc[bd][j] == 1) {
                if (m->ints[j][1] == 0) {
                    double r0 = c[bd][0] - p[j + 1][0], r1 = c[bd][1] - p[j + 1][1], r2 = c[bd][2] - p[j + 1][2];
                    Jv[0][vj] = z[j][1] * r2 - z[j][2] * r1;
                    Jv[1][vj] = z[j][2] * r0 - z[j][0] * r2;
                    Jv[2][vj] = z[j][0] * r1 - z[j][1] * r0;
                    for (int a = 0; a < 3; a++)
                        Jw[a][vj] = z[j][a];
                } else {
                    for (int a = 0; a < 3; a++)
                        Jv[a][vj] = z[j][a];
                }
            }
        }
        for (int a = 0; a < 3; a++)
            for (int j = 0; j < n; j++)
                IJw[a][j] = Iw[bd][a][0] * Jw[0][j] + Iw[bd][a][1] * Jw[1][j] + Iw[bd][a][2] * Jw[2][j];
        double mb = m->mass[bd];
        for (int j = 0; j < n; j++) {
            g[j] -= mb * (Jv[0][j] * m->grav[0] + Jv[1][j] * m->grav[1] + Jv[2][j] * m->grav[2]);
            for (int mm = 0; mm < n; mm++) {
                double s = 0.0;
                for (int a = 0; a < 3; a++)
                    s += mb * Jv[a][j] * Jv[a][mm] + Jw[a][j] * IJw[a][mm];
                M[j][mm] += s;
            }
        }
    }
    for (int i = 0; i < n; i++)
        M[m->ints[i][2]][m->ints[i][2]] += m->armature[i];
    /* the operational point */
    int jf = (int)m->frame[0] + 1;
    double *x = d->x, (*J)[LF_N] = d->J, *r = ws->r;
    for (int a = 0; a < 3; a++) {
        x[a] = p[jf][a] + R[jf][a][0] * m->frame[1] + R[jf][a][1] * m->frame[2] + R[jf][a][2] * m->frame[3];
        for (int j = 0; j < n; j++)
            J[a][j] = 0.0;
    }
    for (int j = 0; j < n; j++) {
        if (m->anc[jf - 1][j] == 1) {
            int vj = (int)m->ints[j][2];
            if (m->ints[j][1] == 0) {
                double r0 = x[0] - p[j + 1][0], r1 = x[1] - p[j + 1][1], r2 = x[2] - p[j + 1][2];
                J[0][vj] = z[j][1] * r2 - z[j][2] * r1;
                J[1][vj] = z[j][2] * r0 - z[j][0] * r2;
                J[2][vj] = z[j][0] * r1 - z[j][1] * r0;
            } else {
                for (int a = 0; a < 3; a++)
                    J[a][vj] = z[j][a];
            }
        }
    }
    for (int a = 0; a < 3; a++)
        r[a] = x[a] - p[jf][a];
    lf_rigid(d->jdqd, acc[jf], wd[jf], w[jf], r);
    for (int a = 0; a < 3; a++)
        d->jdqd[a] += m->grav[a];
}

#if LF_N == 3 /* the point model (three coordinates) */
/* _point: B = diag(b(x)), Christoffel C */
static void lf_point(const lf_model *m, const double *q, const double *qd, lf_dyn *d)
{
    double dd[3], d2[3], v[3], G[3][3], C[3][3], Cq[3];
    for (int i = 0; i < 3; i++) {
        dd[i] = q[i] - m->center[i];
        d2[i] = dd[i] * dd[i];
    }
    double wd2[3];
    lf_mv(m->weights, d2, wd2);
    for (int j = 0; j < 3; j++)
        for (int i = 0; i < 3; i++)
            G[j][i] = 2.0 * m->weights[j][i] * dd[i];
    lf_mv((const double (*)[3])G, qd, v);
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            C[i][j] = ((i == j ? 0.5 * v[i] : 0.0) + 0.5 * G[i][j] * qd[i]) - 0.5 * G[j][i] * qd[j];
    lf_mv((const double (*)[3])C, qd, Cq);
    for (int i = 0; i < 3; i++) {
        d->x[i] = q[i];
        d->jdqd[i] = 0.0;
        d->g[i] = m->grav[i];
        d->b[i] = Cq[i] + m->grav[i];
        for (int j = 0; j < 3; j++) {
            d->J[i][j] = i == j ? 1.0 : 0.0;
            d->M[i][j] = i == j ? m->masses[i] + wd2[i] : 0.0;
        }
    }
}

#endif

static void lf_dynamics(const lf_model *m, const double *q, const double *qd, lf_ws *ws, lf_dyn *d)
{
#if LF_N == 3
    if (m->kind != 0) {
        lf_point(m, q, qd, d);
        return;
    }
#endif
    lf_chain(m, q, qd, ws, d);
}

/* _accel_force: joint accelerations of (1) and the plane's force */
static void lf_accel_force(const lf_model *m, const lf_run *r, const double *q, const double *qd, const double *tau,
                           lf_ws *ws, double *acc, double *f)
{
    lf_dyn d;
    lf_dynamics(m, q, qd, ws, &d);
    double kd = r->k * (lf_dot3(r->nrm, d.x) - r->c0);
    for (int i = 0; i < LF_N; i++) {
        acc[i] = tau[i] - d.b[i];
        if (kd > 0.0)
            acc[i] -= kd * (d.J[0][i] * r->nrm[0] + d.J[1][i] * r->nrm[1] + d.J[2][i] * r->nrm[2]);
    }
    if (f != NULL) {
        for (int a = 0; a < 3; a++)
            f[a] = kd > 0.0 ? kd * r->nrm[a] : 0.0;
    }
    lf_solve_in(d.M, acc);
}

/* _rk4_hold: one RK4 step with tau held */
static void lf_rk4_hold(const lf_model *m, const lf_run *r, double *q, double *qd, const double *a1,
                        const double *tau, double h, lf_ws *wk)
{
    double qs[LF_N], v2[LF_N], v3[LF_N], v4[LF_N], a2[LF_N], a3[LF_N], a4[LF_N];
    for (int j = 0; j < LF_N; j++) {
        v2[j] = qd[j] + (0.5 * h) * a1[j];
        qs[j] = q[j] + (0.5 * h) * qd[j];
    }
    lf_accel_force(m, r, qs, v2, tau, wk, a2, NULL);
    for (int j = 0; j < LF_N; j++) {
        v3[j] = qd[j] + (0.5 * h) * a2[j];
        qs[j] = q[j] + (0.5 * h) * v2[j];
    }
    lf_accel_force(m, r, qs, v3, tau, wk, a3, NULL);
    for (int j = 0; j < LF_N; j++) {
        v4[j] = qd[j] + h * a3[j];
        qs[j] = q[j] + h * v3[j];
    }
    lf_accel_force(m, r, qs, v4, tau, wk, a4, NULL);
    for (int j = 0; j < LF_N; j++) {
        q[j] = q[j] + (h / 6.0) * (qd[j] + 2.0 * (v2[j] + v3[j]) + v4[j]);
        qd[j] = qd[j] + (h / 6.0) * (a1[j] + 2.0 * (a2[j] + a3[j]) + a4[j]);
    }
}

/* _analog_hold: substeps held plant steps with the analog filter alongside, RK4 */
static void lf_analog_hold(const lf_model *m, const lf_run *r, double *q, double *qd, double Xa[LF_FMAX][3],
                           const double *tau, double h, int64_t substeps, lf_ws *wk)
{
    int na = (int)r->na;
    double a1[LF_N], a2[LF_N], a3[LF_N], a4[LF_N], v2[LF_N], v3[LF_N], v4[LF_N], qs[LF_N];
    double f1[3], f2[3], f3[3], f4[3];
    double x1[LF_FMAX][3], x2[LF_FMAX][3], x3[LF_FMAX][3], x4[LF_FMAX][3], Xs[LF_FMAX][3];
    for (int sub = 0; sub < substeps; sub++) {
        lf_accel_force(m, r, q, qd, tau, wk, a1, f1);
        lf_affine_columns(r->Af, r->bfa, (const double (*)[3])Xa, f1, na, x1);
        for (int j = 0; j < LF_N; j++) {
            v2[j] = qd[j] + (0.5 * h) * a1[j];
            qs[j] = q[j] + (0.5 * h) * qd[j];
        }
        lf_accel_force(m, r, qs, v2, tau, wk, a2, f2);
        for (int rr = 0; rr < na; rr++)
            for (int c = 0; c < 3; c++)
                Xs[rr][c] = Xa[rr][c] + (0.5 * h) * x1[rr][c];
        lf_affine_columns(r->Af, r->bfa, (const double (*)[3])Xs, f2, na, x2);
        for (int j = 0; j < LF_N; j++) {
            v3[j] = qd[j] + (0.5 * h) * a2[j];
            qs[j] = q[j] + (0.5 * h) * v2[j];
        }
        lf_accel_force(m, r, qs, v3, tau, wk, a3, f3);
        for (int rr = 0; rr < na; rr++)
            for (int c = 0; c < 3; c++)
                Xs[rr][c] = Xa[rr][c] + (0.5 * h) * x2[rr][c];
        lf_affine_columns(r->Af, r->bfa, (const double (*)[3])Xs, f3, na, x3);
        for (int j = 0; j < LF_N; j++) {
            v4[j] = qd[j] + h * a3[j];
            qs[j] = q[j] + h * v3[j];
        }
        lf_accel_force(m, r, qs, v4, tau, wk, a4, f4);
        for (int rr = 0; rr < na; rr++)
            for (int c = 0; c < 3; c++)
                Xs[rr][c] = Xa[rr][c] + h * x3[rr][c];
        lf_affine_columns(r->Af, r->bfa, (const double (*)[3])Xs, f4, na, x4);
        for (int j = 0; j < LF_N; j++) {
            q[j] = q[j] + (h / 6.0) * (qd[j] + 2.0 * (v2[j] + v3[j]) + v4[j]);
            qd[j] = qd[j] + (h / 6.0) * (a1[j] + 2.0 * (a2[j] + a3[j]) + a4[j]);
        }
        for (int rr = 0; rr < na; rr++)
            for (int c = 0; c < 3; c++)
                Xa[rr][c] = Xa[rr][c] + (h / 6.0) * (x1[rr][c] + 2.0 * (x2[rr][c] + x3[rr][c]) + x4[rr][c]);
    }
}

/* @chain-end */

/* _law: the generated torque laws */
static void lf_law(const lf_run *r, const double *x, const lf_dyn *d, const double *xdot, const double *fm,
                   const double *integral, const double *x_d, double *tau)
{
    const double *gn = r->gains;
    if (r->law == 0)
        lf_law_paper(gn[0], gn[1], gn[2], gn[3], x, xdot, x_d, r->f_d, fm, integral,
                     (const double (*)[3])d->J, d->g, tau);
    else
        lf_law_full(gn[0], gn[1], gn[2], gn[3], r->md, x, xdot, x_d, r->f_d, fm, integral,
                    (const double (*)[3])d->J, (const double (*)[3])d->M, d->b, d->jdqd, tau);
}

/* _contact: penetration and the plane's force */
static double lf_contact(const lf_run *r, const double *x, double *f)
{
    double delta = lf_dot3(r->nrm, x) - r->c0;
    if (delta > 0.0) {
        double kd = r->k * delta;
        for (int a = 0; a < 3; a++)
            f[a] = kd * r->nrm[a];
    } else {
        f[0] = f[1] = f[2] = 0.0;
    }
    return delta;
}

static int lf_inside(const lf_run *r, const double *x, const double *xdot)
{
    double ex[3];
    for (int a = 0; a < 3; a++)
        ex[a] = x[a] - r->x_inf[a];
    return lf_dot3(ex, ex) < r->r2 && lf_dot3(xdot, xdot) < r->v2max;
}

static void lf_setpoint(const lf_run *r, double t, double *x_d)
{
    if (t < r->t_sw - 1e-12) {
        memcpy(x_d, r->xd0, 3 * sizeof(double));
        return;
    }
    if (r->length == 0.0) {
        memcpy(x_d, r->xd1, 3 * sizeof(double));
        return;
    }
    double s = r->speed * (t - r->t_sw) / r->length;
    s = s < 1.0 ? s : 1.0; /* min(1.0, s) */
    for (int a = 0; a < 3; a++)
        x_d[a] = r->start[a] + s * r->direction[a];
}

/* _sense: steps 1-3 of one sample, the measured force fm from the contact force f */
static void lf_sense(const lf_run *r, lf_state *s, int first, const double *f, const double *noise, double *fm)
{
    int nf = (int)r->nf, na = (int)r->na, delay = (int)r->delay;
    if (na > 0) {
        if (first)
            memcpy(s->Xa[0], f, 3 * sizeof(double));
        lf_row_times(r->ca, (const double (*)[3])s->Xa, na, fm);
    } else {
        memcpy(fm, f, 3 * sizeof(double));
    }
    if (noise != NULL)
        for (int a = 0; a < 3; a++)
            fm[a] = fm[a] + noise[a];
    if (delay > 0) {
        if (first)
            for (int j = 0; j < delay; j++)
                memcpy(s->line + 3 * j, fm, 3 * sizeof(double));
        double out[3];
        memcpy(out, s->line + 3 * s->head, sizeof out);
        memcpy(s->line + 3 * s->head, fm, 3 * sizeof(double));
        s->head = (s->head + 1) % delay;
        memcpy(fm, out, sizeof out);
    }
    if (nf > 0) {
        if (first)
            for (int rr = 0; rr < nf; rr++)
                for (int a = 0; a < 3; a++)
                    s->Xd[rr][a] = r->xrest[rr] * fm[a];
        double Xn[LF_FMAX][3];
        lf_affine_columns(r->Pf, r->gf, (const double (*)[3])s->Xd, fm, nf, Xn);
        memcpy(s->Xd, Xn, sizeof Xn);
        lf_row_times(r->cf, (const double (*)[3])s->Xd, nf, fm);
    }
}

/* _integrate: step 5, the generated rectangle rule as the variant says */
static void lf_integrate(const lf_run *r, double *integral, const double *fm)
{
    if (r->variant == 1 && !(lf_dot3(r->nrm, fm) > r->threshold))
        return;
    for (int a = 0; a < 3; a++)
        integral[a] = lf_law_integral(r->T, integral[a], r->f_d[a], fm[a]);
    if (r->variant == 2) {
        double norm = sqrt(lf_dot3(integral, integral));
        if (norm > r->limit)
            for (int a = 0; a < 3; a++)
                integral[a] = integral[a] * (r->limit / norm);
    }
}

static void lf_store(const lf_out *o, int64_t i, double t, const lf_state *s, const lf_dyn *d, const double *xdot,
                     const double *f, const double *fm, const double *tau, const double *x_d)
{
    o->t[i] = t;
    memcpy(o->q + 3 * i, s->q, 3 * sizeof(double));
    memcpy(o->qd + 3 * i, s->qd, 3 * sizeof(double));
    memcpy(o->x + 3 * i, d->x, 3 * sizeof(double));
    memcpy(o->J + 9 * i, d->J, 9 * sizeof(double));
    memcpy(o->xdot + 3 * i, xdot, 3 * sizeof(double));
    memcpy(o->f + 3 * i, f, 3 * sizeof(double));
    memcpy(o->fm + 3 * i, fm, 3 * sizeof(double));
    memcpy(o->tau + 3 * i, tau, 3 * sizeof(double));
    memcpy(o->integral + 3 * i, s->integral, 3 * sizeof(double));
    memcpy(o->xd + 3 * i, x_d, 3 * sizeof(double));
}

/* The start of a run (state before sample 0); line: the delay line, max(delay, 1) rows of 3. */
int lf_start(const lf_run *r, lf_state *s, double *line)
{
    if (r->nf > LF_FMAX || r->na > LF_FMAX || r->delay < 0 || r->nf < 0 || r->na < 0 || r->substeps < 1)
        return -1;
    memset(s, 0, sizeof *s);
    s->line = line;
    memcpy(s->q, r->q0, sizeof s->q);
    memcpy(s->qd, r->qd0, sizeof s->qd);
    memcpy(s->integral, r->integral0, sizeof s->integral);
    memcpy(s->x_d, r->i_switch > 0 ? r->xd0 : r->xd1, sizeof s->x_d);
    return 0;
}

/* _digital: samples s->i .. i_end - 1 of the digital loop; returns 1 when the run ended. */
int lf_digital(const lf_model *m, const lf_run *r, lf_state *s, const lf_out *o, int64_t i_end)
{
    lf_ws ws, wk;
    lf_dyn d;
    const int ramped = r->speed > 0.0;
    const double T = r->T, h = T / (double)r->substeps;
    if (i_end > r->steps + 1)
        i_end = r->steps + 1;
    for (int64_t i = s->i; i < i_end; i++) {
        double t = (double)i * T;
        double xdot[3], f[3], fm[3], tau[3];
        if (ramped)
            lf_setpoint(r, t, s->x_d);
        else if (i == r->i_switch)
            memcpy(s->x_d, r->xd1, sizeof s->x_d);
        lf_dynamics(m, s->q, s->qd, &ws, &d);
        lf_mv((const double (*)[3])d.J, s->qd, xdot);
        double delta = lf_contact(r, d.x, f);
        if (!lf_inside(r, d.x, xdot)) {
            s->diverged = 1;
            memcpy(s->x_div, d.x, sizeof s->x_div);
            memcpy(s->xdot_div, xdot, sizeof s->xdot_div);
            s->i = i;
            return 1;
        }
        lf_sense(r, s, i == 0, f, r->noise != NULL ? r->noise + 3 * i : NULL, fm);
        lf_law(r, d.x, &d, xdot, fm, s->integral, s->x_d, tau);
        lf_store(o, i, t, s, &d, xdot, f, fm, tau, s->x_d);
        s->count = i + 1;
        if (i == r->steps) {
            s->i = i + 1;
            return 1;
        }
        lf_integrate(r, s->integral, fm);
        if (r->late) {
            if (i == 0)
                memcpy(s->tau_held, tau, sizeof tau);
            double now[3];
            memcpy(now, tau, sizeof now);
            memcpy(tau, s->tau_held, sizeof tau);
            memcpy(s->tau_held, now, sizeof now);
        }
        if (r->na > 0) {
            lf_analog_hold(m, r, s->q, s->qd, s->Xa, tau, h, r->substeps, &wk);
            continue;
        }
        for (int64_t sub = 0; sub < r->substeps; sub++) {
            double a1[3];
            if (sub == 0) {
                double rhs[3], jf[3];
                if (delta > 0.0) {
                    lf_mtv((const double (*)[3])d.J, f, jf);
                    for (int a = 0; a < 3; a++)
                        rhs[a] = (tau[a] - jf[a]) - d.b[a];
                } else {
                    for (int a = 0; a < 3; a++)
                        rhs[a] = tau[a] - d.b[a];
                }
                lf_solve((const double (*)[3])d.M, rhs, a1);
            } else {
                lf_accel_force(m, r, s->q, s->qd, tau, &wk, a1, NULL);
            }
            if (r->rk4) {
                lf_rk4_hold(m, r, s->q, s->qd, a1, tau, h, &wk);
            } else {
                for (int j = 0; j < 3; j++) {
                    s->qd[j] += h * a1[j];
                    s->q[j] += h * s->qd[j];
                }
            }
        }
    }
    s->i = i_end;
    return 0;
}

/* _rate: the continuous integral's rate */
static void lf_rate(const lf_run *r, const double *f, double gate, double *out)
{
    if (lf_dot3(r->nrm, f) <= gate) {
        out[0] = out[1] = out[2] = 0.0;
        return;
    }
    for (int a = 0; a < 3; a++)
        out[a] = r->f_d[a] - f[a];
}

/* a1 = B^{-1} (tau - J^T f - b) */
static void lf_free_accel(const lf_dyn *d, const double *tau, const double *f, double *acc)
{
    double jf[3], rhs[3];
    lf_mtv((const double (*)[3])d->J, f, jf);
    for (int a = 0; a < 3; a++)
        rhs[a] = (tau[a] - jf[a]) - d->b[a];
    lf_solve((const double (*)[3])d->M, rhs, acc);
}

/* _cont_deriv */
static void lf_cont_deriv(const lf_model *m, const lf_run *r, const double *q, const double *qd,
                          const double *integral, const double *x_d, double gate, lf_ws *ws, double *acc, double *rate)
{
    lf_dyn d;
    double f[3], xdot[3], tau[3];
    lf_dynamics(m, q, qd, ws, &d);
    lf_contact(r, d.x, f);
    lf_mv((const double (*)[3])d.J, qd, xdot);
    lf_law(r, d.x, &d, xdot, f, integral, x_d, tau);
    lf_free_accel(&d, tau, f, acc);
    lf_rate(r, f, gate, rate);
}

/* _continuous: steps s->i .. i_end - 1 of the continuous-time loop; returns 1 when the run ended. */
int lf_continuous(const lf_model *m, const lf_run *r, lf_state *s, const lf_out *o, int64_t i_end)
{
    lf_ws ws, wk;
    lf_dyn d;
    const double h = r->h;
    const double gate = r->variant == 1 ? r->threshold : -INFINITY;
    double *q = s->q, *qd = s->qd, *in = s->integral;
    if (i_end > r->steps + 1)
        i_end = r->steps + 1;
    for (int64_t i = s->i; i < i_end; i++) {
        double t = (double)i * h;
        double xdot[3], f[3], tau[3], a1[3], i1[3];
        lf_setpoint(r, t, s->x_d);
        lf_dynamics(m, q, qd, &ws, &d);
        lf_mv((const double (*)[3])d.J, qd, xdot);
        lf_contact(r, d.x, f);
        if (!lf_inside(r, d.x, xdot)) {
            s->diverged = 1;
            memcpy(s->x_div, d.x, sizeof s->x_div);
            memcpy(s->xdot_div, xdot, sizeof s->xdot_div);
            s->i = i;
            return 1;
        }
        lf_law(r, d.x, &d, xdot, f, in, s->x_d, tau);
        lf_store(o, i, t, s, &d, xdot, f, f, tau, s->x_d);
        s->count = i + 1;
        if (i == r->steps) {
            s->i = i + 1;
            return 1;
        }
        lf_free_accel(&d, tau, f, a1);
        lf_rate(r, f, gate, i1);
        if (r->rk4) {
            double v2[3], v3[3], v4[3], a2[3], a3[3], a4[3], i2[3], i3[3], i4[3], qs[3], is[3];
            for (int j = 0; j < 3; j++) {
                v2[j] = qd[j] + (0.5 * h) * a1[j];
                qs[j] = q[j] + (0.5 * h) * qd[j];
                is[j] = in[j] + (0.5 * h) * i1[j];
            }
            lf_cont_deriv(m, r, qs, v2, is, s->x_d, gate, &wk, a2, i2);
            for (int j = 0; j < 3; j++) {
                v3[j] = qd[j] + (0.5 * h) * a2[j];
                qs[j] = q[j] + (0.5 * h) * v2[j];
                is[j] = in[j] + (0.5 * h) * i2[j];
            }
            lf_cont_deriv(m, r, qs, v3, is, s->x_d, gate, &wk, a3, i3);
            for (int j = 0; j < 3; j++) {
                v4[j] = qd[j] + h * a3[j];
                qs[j] = q[j] + h * v3[j];
                is[j] = in[j] + h * i3[j];
            }
            lf_cont_deriv(m, r, qs, v4, is, s->x_d, gate, &wk, a4, i4);
            for (int j = 0; j < 3; j++) {
                double v1 = qd[j];
                q[j] = q[j] + (h / 6.0) * (v1 + 2.0 * (v2[j] + v3[j]) + v4[j]);
                qd[j] = qd[j] + (h / 6.0) * (a1[j] + 2.0 * (a2[j] + a3[j]) + a4[j]);
                in[j] = in[j] + (h / 6.0) * (i1[j] + 2.0 * (i2[j] + i3[j]) + i4[j]);
            }
        } else {
            for (int j = 0; j < 3; j++) {
                qd[j] = qd[j] + h * a1[j];
                q[j] = q[j] + h * qd[j];
                in[j] = in[j] + h * i1[j];
            }
        }
        if (r->variant == 2) {
            double norm = sqrt(lf_dot3(in, in));
            if (norm > r->limit)
                for (int j = 0; j < 3; j++)
                    in[j] = in[j] * (r->limit / norm);
        }
    }
    s->i = i_end;
    return 0;
}

/* _dyn for tests: (x, J, J̇q̇, B_Q, b, g_Q) into out[3 + 9 + 3 + 9 + 3 + 3] */
void lf_dyn_of(const lf_model *m, const double *q, const double *qd, double *out)
{
    lf_ws ws;
    lf_dyn d;
    lf_dynamics(m, q, qd, &ws, &d);
    memcpy(out, d.x, 3 * sizeof(double));
    memcpy(out + 3, d.J, 9 * sizeof(double));
    memcpy(out + 12, d.jdqd, 3 * sizeof(double));
    memcpy(out + 15, d.M, 9 * sizeof(double));
    memcpy(out + 24, d.b, 3 * sizeof(double));
    memcpy(out + 27, d.g, 3 * sizeof(double));
}

/* sizes of the structures, checked against the ctypes mirror at load */
int64_t lf_sizes(int64_t which)
{
    switch (which) {
    case 0: return (int64_t)sizeof(lf_model);
    case 1: return (int64_t)sizeof(lf_run);
    case 2: return (int64_t)sizeof(lf_out);
    case 3: return (int64_t)sizeof(lf_state);
    default: return -1;
    }
}
