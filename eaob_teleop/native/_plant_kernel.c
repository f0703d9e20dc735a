/* Compiled plant step of eaob_teleop/sim/plant.py for the closed-form Phantom Omni models,
 * phantom_omni_3dof (3.40)-(3.44) and phantom_omni_2dof (5.13) (built by the package build into
 * _plant_kernel.so; called by sim/plant_native.py).
 *
 * One control period of Plant.step: `substeps` classical RK4 steps of
 *     M(q) qdd + C(q, qd) qd + g(q) + vc sign(qd) + vv qd = T_c - T_e(t, q, qd)      (3.9)
 * with T_c held and T_e re-evaluated at every stage, for the environments the scenarios use
 * (none, impedance hand joint/task space, task-space wall linear/Hunt-Crossley, joint spring
 * wall, joint Hunt-Crossley wall). Every other case stays on the Python reference path.
 *
 * The arithmetic repeats the Python expressions in the same order (phantom_omni_3dof.py /
 * phantom_omni_2dof.py forward_dynamics, fk, jacobian; environment.py, operator.py,
 * trajectory.py); contraction into FMA is switched off below so a*b+c stays two roundings. The
 * reference's numpy small products (J @ v, nu @ v, J.T @ v) are written as the fma chains
 * OpenBLAS rounds them with on the machines this was built on (KIN3 / KIN2 below); another
 * BLAS build may round them otherwise, which is why the tests hold the kernel to the reference
 * by a tolerance, and why the graph and the offline runner, which run this same code, stay
 * bit-identical to each other whatever the BLAS.
 *
 * Model ids: 3 = phantom_omni_3dof, 2 = phantom_omni_2dof (joints 1 and 3, joint 2 at 0).
 */
#pragma GCC optimize("fp-contract=off")
#include <math.h>

#define HALF_PI 1.5707963267948966
#define L1 0.13335
#define L2 0.13335
#define L3 0.02335
#define L4 0.16835
#define NMAX 3

enum { ENV_NONE = 0, ENV_HAND_JOINT = 1, ENV_HAND_TASK = 2, ENV_TASK_WALL = 3, ENV_SPRING = 4,
       ENV_HUNT = 5 };

/* --- the two models: forward kinematics, jacobian (3 x n, row-major), numpy's products ------ */

/* numpy (3x3 C-contiguous) @ (3,): y_i = fma(a_i2, v2, fma(a_i0, v0, a_i1 v1)) */
static inline double mv_row(const double *a, const double *v) {
    return fma(a[2], v[2], fma(a[0], v[0], a[1] * v[1]));
}
/* numpy (3,) @ (3,) and (3x3).T @ (3,): fma(a2, v2, fma(a1, v1, a0 v0)) */
static inline double dot3(double a0, double a1, double a2, const double *v) {
    return fma(a2, v[2], fma(a1, v[1], a0 * v[0]));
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

/* J @ v, row i, and (J.T @ f)_j of the 3-DOF jacobian */
static double jv3(const double *J, int i, const double *v) { return mv_row(J + 3 * i, v); }
static double jtf3(const double *J, int j, const double *f) { return dot3(J[j], J[3 + j], J[6 + j], f); }

/* phantom_omni_2dof.fk / jacobian at q = [q1, q3] */
static void fk2(const double *q, double *x) {
    double reach = L2 * sin(q[1]) + L1;
    x[0] = -sin(q[0]) * reach;
    x[1] = -L2 * cos(q[1]) + L3;
    x[2] = cos(q[0]) * reach - L4;
}

static void jac2(const double *q, double *J) {
    double s1 = sin(q[0]), c1 = cos(q[0]), c3 = cos(q[1]);
    double reach = L2 * sin(q[1]) + L1;
    J[0] = -c1 * reach; J[1] = -L2 * s1 * c3;
    J[2] = 0.0;         J[3] = L2 * sin(q[1]);
    J[4] = -s1 * reach; J[5] = L2 * c1 * c3;
}

/* numpy (3x2 C-contiguous) @ (2,): fma(a_i0, v0, a_i1 v1); (3x2).T @ (3,): plain, left to right */
static double jv2(const double *J, int i, const double *v) { return fma(J[2 * i], v[0], J[2 * i + 1] * v[1]); }
static double jtf2(const double *J, int j, const double *f) {
    return J[j] * f[0] + J[2 + j] * f[1] + J[4 + j] * f[2];
}

/* numpy (3,) @ (3,) in task space: dot3 for the 3-DOF model's walls (as measured where that
 * kernel was written), plain left to right for the 2-DOF model's (as measured here, 2026-12-17:
 * 100 % of 20000 random products) */
static double nu3(const double *a, const double *v) { return dot3(a[0], a[1], a[2], v); }
static double nu2(const double *a, const double *v) { return a[0] * v[0] + a[1] * v[1] + a[2] * v[2]; }

typedef struct {
    int n;
    void (*fk)(const double *q, double *x);
    void (*jac)(const double *q, double *J);
    double (*jv)(const double *J, int i, const double *v);
    double (*jtf)(const double *J, int j, const double *f);
    double (*dot)(const double *a, const double *v);
} Kin;

static const Kin KIN3 = {3, fk3, jac3, jv3, jtf3, nu3};
static const Kin KIN2 = {2, fk2, jac2, jv2, jtf2, nu2};

static const Kin *kin_of(int model) { return model == 2 ? &KIN2 : &KIN3; }

/* --- the environments ------------------------------------------------------------------------ */

/* SumOfSines.evaluate (q, qd) per axis: offset + (amp s).sum(1), (amp freq c).sum(1);
 * numpy's row sum of m <= 7 terms is sequential, ((a0 + a1) + a2) + ...
 * p = {m, axes, offset(axes), amp(axes m), freq(axes m), phase(axes m), ...} */
static void intended(const double *p, double t, double *xi, double *xdi) {
    int m = (int)p[0], ax = (int)p[1];
    const double *off = p + 2, *amp = off + ax, *freq = amp + ax * m, *ph = freq + ax * m;
    for (int i = 0; i < ax; i++) {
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
static void env_te(const Kin *kin, int type, const double *p, double t, const double *q,
                   const double *qd, double *te) {
    int n = kin->n;
    for (int i = 0; i < n; i++) te[i] = 0.0;
    if (type == ENV_NONE) return;
    if (type == ENV_HAND_JOINT || type == ENV_HAND_TASK) {
        int m = (int)p[0], ax = (int)p[1];
        const double *K = p + 2 + ax * (1 + 3 * m), *B = K + ax, *lim = B + ax + 1;
        int has_lim = B[ax] != 0.0;
        double xi[NMAX], xdi[NMAX], x[NMAX], xd[NMAX], f[NMAX] = {0.0, 0.0, 0.0}, J[3 * NMAX];
        intended(p, t, xi, xdi);
        if (type == ENV_HAND_JOINT) {
            for (int i = 0; i < n; i++) { x[i] = q[i]; xd[i] = qd[i]; }
        } else {
            kin->fk(q, x);
            kin->jac(q, J);
            for (int i = 0; i < 3; i++) xd[i] = kin->jv(J, i, qd);
        }
        for (int i = 0; i < ax; i++) {
            double v = K[i] * (xi[i] - x[i]) + B[i] * (xdi[i] - xd[i]);
            if (has_lim) {
                if (v < -lim[i]) v = -lim[i];
                if (v > lim[i]) v = lim[i];
            }
            f[i] = v;
        }
        if (type == ENV_HAND_JOINT) {
            for (int i = 0; i < n; i++) te[i] = -f[i];
        } else {
            for (int j = 0; j < n; j++) te[j] = -kin->jtf(J, j, f);
        }
        return;
    }
    if (type == ENV_TASK_WALL) {
        const double *nu = p, *pt = p + 3;
        double k = p[6], b = p[7], hc = p[8], e = p[9];
        double x[3], d[3], J[3 * NMAX], Jqd[3];
        kin->fk(q, x);
        for (int i = 0; i < 3; i++) d[i] = x[i] - pt[i];
        double delta = kin->dot(nu, d);
        if (delta <= 0.0) return;
        kin->jac(q, J);
        for (int i = 0; i < 3; i++) Jqd[i] = kin->jv(J, i, qd);
        double rate = kin->dot(nu, Jqd);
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
        for (int j = 0; j < n; j++) te[j] = kin->jtf(J, j, fe);
        return;
    }
    if (type == ENV_SPRING) {   /* rows (k, q0, b, d, active) */
        for (int i = 0; i < n; i++) {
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
        for (int i = 0; i < n; i++) {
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

/* Truth contact flag of joint i at (q, qd): the environment's _contact (Python), per type.
 * Operators (the impedance hand) and no environment are never in contact. */
static void env_contact(const Kin *kin, int type, const double *p, const double *q, unsigned char *c) {
    int n = kin->n;
    for (int i = 0; i < n; i++) c[i] = 0;
    if (type == ENV_TASK_WALL) {  /* every joint while delta = nu . (fk(q) - p) > 0 */
        const double *nu = p, *pt = p + 3;
        double x[3], d[3];
        kin->fk(q, x);
        for (int i = 0; i < 3; i++) d[i] = x[i] - pt[i];
        double delta = kin->dot(nu, d);
        for (int i = 0; i < n; i++) c[i] = delta > 0.0;
    } else if (type == ENV_SPRING) {  /* rows (k, q0, b, d, active): active and d (q - q0) > 0 */
        for (int i = 0; i < n; i++) {
            const double *r = p + 5 * i;
            c[i] = r[4] != 0.0 && r[3] * (q[i] - r[1]) > 0.0;
        }
    } else if (type == ENV_HUNT) {  /* rows (k, q0, e, lambda, d): (k > 0 or lambda > 0) and d (q - q0) > 0 */
        for (int i = 0; i < n; i++) {
            const double *r = p + 5 * i;
            c[i] = (r[0] > 0.0 || r[3] > 0.0) && r[4] * (q[i] - r[1]) > 0.0;
        }
    }
}

/* --- the dynamics ----------------------------------------------------------------------------- */

static inline double sgn(double v) { return v > 0.0 ? 1.0 : (v < 0.0 ? -1.0 : 0.0); }

/* the right-hand side of (3.9) before C qd + g: T_c - T_e - (vc sign(qd) + vv qd), per joint
 * (Plant._acc's list comprehension, in its order) */
static void net_torque(const Kin *kin, const double *vv, const double *vc, int et, const double *ep,
                       double t, const double *q, const double *qd, const double *tc, double *r) {
    double te[NMAX];
    env_te(kin, et, ep, t, q, qd, te);
    for (int i = 0; i < kin->n; i++) r[i] = tc[i] - te[i] - (vc[i] * sgn(qd[i]) + vv[i] * qd[i]);
}

/* Plant._acc for phantom_omni_3dof: qdd of (3.9) at (t, q, qd) with T_c held */
static void acc3(const double *th, const double *vv, const double *vc, int et, const double *ep,
                 double t, const double *q, const double *qd, const double *tc, double *out) {
    double r[3];
    net_torque(&KIN3, vv, vc, et, ep, t, q, qd, tc, r);
    double r1 = r[0], r2 = r[1], r3 = r[2];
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

/* Plant._acc for phantom_omni_2dof: (5.13) with M diagonal, qdd = (tau - C qd - g) / diag(M)
 * (PhantomOmni2Dof.forward_dynamics and _terms, operation by operation) */
static void acc2(const double *th, const double *vv, const double *vc, int et, const double *ep,
                 double t, const double *q, const double *qd, const double *tc, double *out) {
    double r[2];
    net_torque(&KIN2, vv, vc, et, ep, t, q, qd, tc, r);
    double r1 = r[0], r3 = r[1];
    double w1 = qd[0], w3 = qd[1];
    double t1 = th[0], t2 = th[1], t3 = th[2], t4 = th[3], t5 = th[4];
    double s = sin(q[1]), c = cos(q[1]);
    double S2 = 2.0 * s * c, C2 = c * c - s * s;
    double m11 = t1 + t2 * C2 + t3 * S2 + t4 * s + t5 * c;        /* (5.13b) */
    double dm = -2.0 * t2 * S2 + 2.0 * t3 * C2 + t4 * c - t5 * s;
    out[0] = (r1 - dm * w1 * w3) / m11;
    out[1] = (r3 + 0.5 * dm * w1 * w1 - th[6] * s - th[7] * c) / th[5];
}

typedef void (*AccFn)(const double *, const double *, const double *, int, const double *,
                      double, const double *, const double *, const double *, double *);

/* par: theta(n_theta) vv(n) vc(n) */
static void split_par(int model, const double *par, const double **vv, const double **vc) {
    int n_theta = model == 2 ? 8 : 10, n = model == 2 ? 2 : 3;
    *vv = par + n_theta;
    *vc = par + n_theta + n;
}

/* buf: q(n) qd(n) tau_c(n), state updated in place */
static void plant_step(int model, double *buf, const double *par, double t, double dt,
                       int substeps, int et, const double *ep) {
    int n = model == 2 ? 2 : 3;
    AccFn acc = model == 2 ? acc2 : acc3;
    const double *th = par, *vv, *vc, *tc = buf + 2 * n;
    split_par(model, par, &vv, &vc);
    double q[NMAX], qd[NMAX], q2[NMAX], v2[NMAX], q3[NMAX], v3[NMAX], q4[NMAX], v4[NMAX];
    double a1[NMAX], a2[NMAX], a3[NMAX], a4[NMAX];
    for (int i = 0; i < n; i++) { q[i] = buf[i]; qd[i] = buf[n + i]; }
    double h = dt / substeps, h2 = 0.5 * h, h6 = h / 6.0;
    for (int s = 0; s < substeps; s++) {
        double ts = t + s * h;
        acc(th, vv, vc, et, ep, ts, q, qd, tc, a1);
        for (int i = 0; i < n; i++) { q2[i] = q[i] + h2 * qd[i]; v2[i] = qd[i] + h2 * a1[i]; }
        acc(th, vv, vc, et, ep, ts + h2, q2, v2, tc, a2);
        for (int i = 0; i < n; i++) { q3[i] = q[i] + h2 * v2[i]; v3[i] = qd[i] + h2 * a2[i]; }
        acc(th, vv, vc, et, ep, ts + h2, q3, v3, tc, a3);
        for (int i = 0; i < n; i++) { q4[i] = q[i] + h * v3[i]; v4[i] = qd[i] + h * a3[i]; }
        acc(th, vv, vc, et, ep, ts + h, q4, v4, tc, a4);
        for (int i = 0; i < n; i++) {
            double nq = q[i] + h6 * (qd[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
            double nv = qd[i] + h6 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]);
            q[i] = nq;
            qd[i] = nv;
        }
    }
    for (int i = 0; i < n; i++) { buf[i] = q[i]; buf[n + i] = qd[i]; }
}

/* --- the exported entry points (model = 3 or 2) ----------------------------------------------- */

/* one control period: buf q(n) qd(n) tau_c(n) updated in place */
void plant_step_model(int model, double *buf, const double *par, double t, double dt,
                      int substeps, int et, const double *ep) {
    plant_step(model, buf, par, t, dt, substeps, et, ep);
}

/* one stage acceleration (for the checks): buf q(n) qd(n) tau_c(n) -> out(n) */
void plant_acc(int model, const double *buf, const double *par, double t, int et,
               const double *ep, double *out) {
    int n = model == 2 ? 2 : 3;
    const double *vv, *vc;
    split_par(model, par, &vv, &vc);
    (model == 2 ? acc2 : acc3)(par, vv, vc, et, ep, t, buf, buf + n, buf + 2 * n, out);
}

/* T_e of the environment at (t, q, qd): buf q(n) qd(n) -> out(n) */
void plant_env_te(int model, const double *buf, double t, int et, const double *ep, double *out) {
    env_te(kin_of(model), et, ep, t, buf, buf + kin_of(model)->n, out);
}

/* T_e (rows of n) and the truth contact flags (rows of n bytes, 0/1; may be NULL) at N samples
 * (t_k, q_k, qd_k): env_te / env_contact row by row, for recording the truth after a run. */
void plant_env_series(int model, int N, const double *t, const double *q, const double *qd,
                      int et, const double *ep, double *te, unsigned char *contact) {
    const Kin *kin = kin_of(model);
    int n = kin->n;
    for (int k = 0; k < N; k++) {
        env_te(kin, et, ep, t[k], q + n * k, qd + n * k, te + n * k);
        if (contact) env_contact(kin, et, ep, q + n * k, contact + n * k);
    }
}

/* plant_step with its arguments in one table (a single ctypes argument: the call's own cost
 * is most of a step's Python overhead). tbl = {buf, par, ep, et, substeps, model} (int64),
 * buf = q(n) qd(n) tau_c(n) t dt (3n + 2 doubles; the state is updated in place). */
void plant_step_tbl(const long long *tbl) {
    double *buf = (double *)tbl[0];
    int model = (int)tbl[5], n = model == 2 ? 2 : 3;
    plant_step(model, buf, (const double *)tbl[1], buf[3 * n], buf[3 * n + 1], (int)tbl[4],
               (int)tbl[3], (const double *)tbl[2]);
}

/* the model's fk at N joint vectors (rows of n) -> tool points (rows of 3): the runner's
 * recorded x = fk(q) after a run (the same expressions as the Python fk) */
void plant_fk_series(int model, int N, const double *q, double *x) {
    const Kin *kin = kin_of(model);
    for (int k = 0; k < N; k++) kin->fk(q + kin->n * k, x + 3 * k);
}
