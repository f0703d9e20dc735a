/* Compiled plant step of eaob_teleop/sim/plant.py for the closed-form phantom_omni_3dof model
 * (built by the package build into _plant_kernel.so; called by sim/plant_native.py).
 *
 * One control period of Plant.step: `substeps` classical RK4 steps of
 *     M(q) qdd + C(q, qd) qd + g(q) + vc sign(qd) + vv qd = T_c - T_e(t, q, qd)      (3.9)
 * with T_c held and T_e re-evaluated at every stage, for the environments the scenarios use
 * (none, impedance hand joint/task space, task-space wall linear/Hunt-Crossley, joint spring
 * wall, joint Hunt-Crossley wall). Every other case stays on the Python reference path.
 *
 * Bit-for-bit the reference. The arithmetic repeats the Python expressions in the same order
 * (phantom_omni_3dof.py forward_dynamics/_trig/_terms/_inverse, environment.py, operator.py,
 * trajectory.py); contraction into FMA is switched off below so a*b+c stays two roundings.
 * The reference's numpy 3-vector products (J @ v, nu @ v, J.T @ v, run by numpy/OpenBLAS) round
 * as explicit fma chains: those are written with fma() here; eaob_teleop.native checks these
 * patterns against numpy at load (blas_patterns) and sim/plant_native.py the whole step against
 * Python per plant, falling back to Python on any mismatch.
 */
#pragma GCC optimize("fp-contract=off")
#include <math.h>

#define HALF_PI 1.5707963267948966
#define L1 0.13335
#define L2 0.13335
#define L3 0.02335
#define L4 0.16835

enum { ENV_NONE = 0, ENV_HAND_JOINT = 1, ENV_HAND_TASK = 2, ENV_TASK_WALL = 3, ENV_SPRING = 4,
       ENV_HUNT = 5 };

/* numpy (3x3 C-contiguous) @ (3,): y_i = fma(a_i2, v2, fma(a_i0, v0, a_i1 v1)) */
static inline double mv_row(const double *a, const double *v) {
    return fma(a[2], v[2], fma(a[0], v[0], a[1] * v[1]));
}
/* numpy (3,) @ (3,) and (3x3).T @ (3,): fma(a2, v2, fma(a1, v1, a0 v0)) */
static inline double dot3(double a0, double a1, double a2, const double *v) {
    return fma(a2, v[2], fma(a1, v[1], a0 * v[0]));
}

void blas_patterns(const double *J, const double *v, double *out) {
    for (int i = 0; i < 3; i++) out[i] = mv_row(J + 3 * i, v);
    for (int j = 0; j < 3; j++) out[3 + j] = dot3(J[j], J[3 + j], J[6 + j], v);
    out[6] = dot3(J[0], J[1], J[2], v);
}

static void fk3(const double *q, double *x) {
    double s1 = sin(q[0]), c1 = cos(q[0]);
    double reach = L2 * sin(q[2]) + L1 * cos(q[1]);
    x[0] = -s1 * reach;
    x[1] = -L2 * cos(q[2]) + L1 * sin(q[1]) + L3;
    x[2] = c1 * reach - L4;
}

static void jac3(const double *q, double *J) {
    double s1 = sin(q[0]), c1 = cos(q[0]), s2 = sin(q[1]), c2 = cos(q[1]);
    double s3 = sin(q[2]), c3 = cos(q[2]);
    double reach = L2 * s3 + L1 * c2;
    J[0] = -c1 * reach; J[1] = L1 * s1 * s2;  J[2] = -L2 * s1 * c3;
    J[3] = 0.0;         J[4] = L1 * c2;       J[5] = L2 * s3;
    J[6] = -s1 * reach; J[7] = -L1 * c1 * s2; J[8] = L2 * c1 * c3;
}

/* SumOfSines.evaluate (q, qd) per axis: offset + (amp s).sum(1), (amp freq c).sum(1);
 * numpy's row sum of m <= 7 terms is sequential, ((a0 + a1) + a2) + ... */
static void intended(const double *p, double t, double *xi, double *xdi) {
    int m = (int)p[0];
    const double *off = p + 1, *amp = p + 4, *freq = amp + 3 * m, *ph = freq + 3 * m;
    for (int i = 0; i < 3; i++) {
        double sq = 0.0, sd = 0.0;
        for (int j = 0; j < m; j++) {
            int k = i * m + j;
            double arg = freq[k] * t + ph[k];
            double s = amp[k] * sin(arg);
            double d = amp[k] * freq[k] * cos(arg);
            if (j == 0) { sq = s; sd = d; }
            else { sq += s; sd += d; }
        }
        xi[i] = off[i] + sq;
        xdi[i] = sd;
    }
}

/* T_e (sign of (3.9)) at (t, q, qd) */
static void env_te(int type, const double *p, double t, const double *q, const double *qd,
                   double *te) {
    te[0] = te[1] = te[2] = 0.0;
    if (type == ENV_NONE) return;
    if (type == ENV_HAND_JOINT || type == ENV_HAND_TASK) {
        int m = (int)p[0];
        const double *K = p + 4 + 9 * m, *B = K + 3, *lim = B + 4;
        int has_lim = B[3] != 0.0;
        double xi[3], xdi[3], x[3], xd[3], f[3], J[9];
        intended(p, t, xi, xdi);
        if (type == ENV_HAND_JOINT) {
            for (int i = 0; i < 3; i++) { x[i] = q[i]; xd[i] = qd[i]; }
        } else {
            fk3(q, x);
            jac3(q, J);
            for (int i = 0; i < 3; i++) xd[i] = mv_row(J + 3 * i, qd);
        }
        for (int i = 0; i < 3; i++) {
            double v = K[i] * (xi[i] - x[i]) + B[i] * (xdi[i] - xd[i]);
            if (has_lim) {
                if (v < -lim[i]) v = -lim[i];
                if (v > lim[i]) v = lim[i];
            }
            f[i] = v;
        }
        if (type == ENV_HAND_JOINT) {
            for (int i = 0; i < 3; i++) te[i] = -f[i];
        } else {
            for (int j = 0; j < 3; j++) te[j] = -dot3(J[j], J[3 + j], J[6 + j], f);
        }
        return;
    }
    if (type == ENV_TASK_WALL) {
        const double *nu = p, *pt = p + 3;
        double k = p[6], b = p[7], hc = p[8], e = p[9];
        double x[3], d[3], J[9], Jqd[3];
        fk3(q, x);
        for (int i = 0; i < 3; i++) d[i] = x[i] - pt[i];
        double delta = dot3(nu[0], nu[1], nu[2], d);
        if (delta <= 0.0) return;
        jac3(q, J);
        for (int i = 0; i < 3; i++) Jqd[i] = mv_row(J + 3 * i, qd);
        double rate = dot3(nu[0], nu[1], nu[2], Jqd);
        double f;
        if (hc == 0.0) {
            f = k * delta + b * rate;
        } else {
            double de = pow(delta, e);
            f = k * de + b * de * rate;
        }
        if (0.0 > f) f = 0.0;
        double fe[3] = {f * nu[0], f * nu[1], f * nu[2]};
        if (fe[0] == 0.0 && fe[1] == 0.0 && fe[2] == 0.0) return;
        for (int j = 0; j < 3; j++) te[j] = dot3(J[j], J[3 + j], J[6 + j], fe);
        return;
    }
    if (type == ENV_SPRING) {   /* rows (k, q0, b, d, active) */
        for (int i = 0; i < 3; i++) {
            const double *r = p + 5 * i;
            double pen = q[i] - r[1];
            if (r[4] != 0.0 && r[3] * pen > 0.0) {
                double v = r[0] * pen + r[2] * qd[i];
                te[i] = r[3] * v > 0.0 ? v : 0.0;
            }
        }
        return;
    }
    if (type == ENV_HUNT) {     /* rows (k, q0, e, lambda, d) */
        for (int i = 0; i < 3; i++) {
            const double *r = p + 5 * i;
            double x = r[4] * (q[i] - r[1]);
            if (x > 0.0 && (r[0] > 0.0 || r[3] > 0.0)) {
                double xe = pow(x, r[2]);
                double f = r[0] * xe + r[3] * xe * r[4] * qd[i];
                te[i] = f > 0.0 ? r[4] * f : 0.0;
            }
        }
    }
}

static inline double sgn(double v) { return v > 0.0 ? 1.0 : (v < 0.0 ? -1.0 : 0.0); }

/* Plant._acc for phantom_omni_3dof: qdd of (3.9) at (t, q, qd) with T_c held */
static void acc(const double *th, const double *vv, const double *vc, int et, const double *ep,
                double t, const double *q, const double *qd, const double *tc, double *out) {
    double te[3];
    env_te(et, ep, t, q, qd, te);
    double r1 = tc[0] - te[0] - (vc[0] * sgn(qd[0]) + vv[0] * qd[0]);
    double r2 = tc[1] - te[1] - (vc[1] * sgn(qd[1]) + vv[1] * qd[1]);
    double r3 = tc[2] - te[2] - (vc[2] * sgn(qd[2]) + vv[2] * qd[2]);
    double q2 = q[1], q3 = q[2], w1 = qd[0], w2 = qd[1], w3 = qd[2];
    /* _trig */
    double s2 = sin(q2), c2 = cos(q2), s3 = sin(q3), c3 = cos(q3);
    double S22 = 2.0 * s2 * c2, C22 = c2 * c2 - s2 * s2;
    double S23 = 2.0 * s3 * c3, C23 = c3 * c3 - s3 * s3;
    double sd = s2 * c3 - c2 * s3, cd = c2 * c3 + s2 * s3;
    /* _terms */
    double t1 = th[0], t2 = th[1], t3 = th[2], t4 = th[3], t5 = th[4], t6 = th[5], t7 = th[6];
    double t8 = th[7], t9 = th[8], t10 = th[9];
    double m11 = t1 + t2 * C22 + t3 * C23 + t4 * c2 * s3;
    double m12 = t5 * s2, m22 = t6;
    double m23 = -0.5 * t4 * sd, m33 = t7;
    double a = -2.0 * t2 * S22 - t4 * s2 * s3;
    double b = -2.0 * t3 * S23 + t4 * c2 * c3;
    double e = t5 * c2;
    double f = 0.5 * t4 * cd;
    double g2 = t8 * c2 + t10 * (q2 - HALF_PI);
    double g3 = t9 * s3;
    double w11 = w1 * w1;
    r1 -= (a * w2 + b * w3) * w1 + e * w2 * w2;
    r2 -= -0.5 * a * w11 + f * w3 * w3 + g2;
    r3 -= -0.5 * b * w11 - f * w2 * w2 + g3;
    /* _inverse */
    double k11 = m22 * m33 - m23 * m23, k12 = -m12 * m33, k13 = m12 * m23;
    double k22 = m11 * m33, k23 = -m11 * m23, k33 = m11 * m22 - m12 * m12;
    double inv = 1.0 / (m11 * k11 + m12 * k12);
    k11 *= inv; k12 *= inv; k13 *= inv; k22 *= inv; k23 *= inv; k33 *= inv;
    out[0] = k11 * r1 + k12 * r2 + k13 * r3;
    out[1] = k12 * r1 + k22 * r2 + k23 * r3;
    out[2] = k13 * r1 + k23 * r2 + k33 * r3;
}

/* buf: q(3) qd(3) tau_c(3), state updated in place; par: theta(10) vv(3) vc(3) */
void phantom3_step(double *buf, const double *par, double t, double dt, int substeps, int et,
                   const double *ep) {
    const double *th = par, *vv = par + 10, *vc = par + 13, *tc = buf + 6;
    double q[3], qd[3], q2[3], v2[3], q3[3], v3[3], q4[3], v4[3];
    double a1[3], a2[3], a3[3], a4[3];
    for (int i = 0; i < 3; i++) { q[i] = buf[i]; qd[i] = buf[3 + i]; }
    double h = dt / substeps, h2 = 0.5 * h, h6 = h / 6.0;
    for (int s = 0; s < substeps; s++) {
        double ts = t + s * h;
        acc(th, vv, vc, et, ep, ts, q, qd, tc, a1);
        for (int i = 0; i < 3; i++) { q2[i] = q[i] + h2 * qd[i]; v2[i] = qd[i] + h2 * a1[i]; }
        acc(th, vv, vc, et, ep, ts + h2, q2, v2, tc, a2);
        for (int i = 0; i < 3; i++) { q3[i] = q[i] + h2 * v2[i]; v3[i] = qd[i] + h2 * a2[i]; }
        acc(th, vv, vc, et, ep, ts + h2, q3, v3, tc, a3);
        for (int i = 0; i < 3; i++) { q4[i] = q[i] + h * v3[i]; v4[i] = qd[i] + h * a3[i]; }
        acc(th, vv, vc, et, ep, ts + h, q4, v4, tc, a4);
        for (int i = 0; i < 3; i++) {
            double nq = q[i] + h6 * (qd[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
            double nv = qd[i] + h6 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]);
            q[i] = nq;
            qd[i] = nv;
        }
    }
    for (int i = 0; i < 3; i++) { buf[i] = q[i]; buf[3 + i] = qd[i]; }
}

/* one stage acceleration (for the checks): buf q(3) qd(3) tau_c(3) -> out(3) */
void phantom3_acc(const double *buf, const double *par, double t, int et, const double *ep,
                  double *out) {
    acc(par, par + 10, par + 13, et, ep, t, buf, buf + 3, buf + 6, out);
}

/* T_e of the environment at (t, q, qd): buf q(3) qd(3) -> out(3) */
void phantom3_env_te(const double *buf, double t, int et, const double *ep, double *out) {
    env_te(et, ep, t, buf, buf + 3, out);
}

/* Truth contact flag of joint i at (q, qd): the environment's _contact (Python), per type.
 * Operators (the impedance hand) and no environment are never in contact. */
static void env_contact(int type, const double *p, const double *q, unsigned char *c) {
    c[0] = c[1] = c[2] = 0;
    if (type == ENV_TASK_WALL) {  /* every joint while delta = nu . (fk(q) - p) > 0 */
        const double *nu = p, *pt = p + 3;
        double x[3], d[3];
        fk3(q, x);
        for (int i = 0; i < 3; i++) d[i] = x[i] - pt[i];
        double delta = dot3(nu[0], nu[1], nu[2], d);
        c[0] = c[1] = c[2] = delta > 0.0;
    } else if (type == ENV_SPRING) {  /* rows (k, q0, b, d, active): active and d (q - q0) > 0 */
        for (int i = 0; i < 3; i++) {
            const double *r = p + 5 * i;
            c[i] = r[4] != 0.0 && r[3] * (q[i] - r[1]) > 0.0;
        }
    } else if (type == ENV_HUNT) {  /* rows (k, q0, e, lambda, d): (k > 0 or lambda > 0) and d (q - q0) > 0 */
        for (int i = 0; i < 3; i++) {
            const double *r = p + 5 * i;
            c[i] = (r[0] > 0.0 || r[3] > 0.0) && r[4] * (q[i] - r[1]) > 0.0;
        }
    }
}

/* T_e (rows of 3) and the truth contact flags (rows of 3 bytes, 0/1; may be NULL) at N samples
 * (t_k, q_k, qd_k): env_te / env_contact row by row, for recording the truth after a run. */
void phantom3_env_series(int N, const double *t, const double *q, const double *qd, int et,
                         const double *ep, double *te, unsigned char *contact) {
    for (int k = 0; k < N; k++) {
        env_te(et, ep, t[k], q + 3 * k, qd + 3 * k, te + 3 * k);
        if (contact) env_contact(et, ep, q + 3 * k, contact + 3 * k);
    }
}

/* phantom3_step with its arguments in one table (a single ctypes argument: the call's own cost
 * is most of a step's Python overhead). tbl = {buf, par, ep, et, substeps} (int64), buf = q(3)
 * qd(3) tau_c(3) t dt (11 doubles; the state is updated in place as phantom3_step does). */
void phantom3_step_tbl(const long long *tbl) {
    double *buf = (double *)tbl[0];
    phantom3_step(buf, (const double *)tbl[1], buf[9], buf[10], (int)tbl[4], (int)tbl[3],
                  (const double *)tbl[2]);
}

/* PhantomOmni3Dof.fk at N joint vectors (rows of 3) -> tool points (rows of 3): the runner's
 * recorded x = fk(q) after a run (the same expressions as the Python fk, see fk3). */
void phantom3_fk_series(int N, const double *q, double *x) {
    for (int k = 0; k < N; k++) fk3(q + 3 * k, x + 3 * k);
}
