/*
 * Compiled hot path of the IEAOB-N (estimation/ieaob.py) and the UD-IEAOB (estimation/ud.py).
 *
 * - ieaob_std_step: one step of the discrete IEAOB (3.27) in the standard form: F of (3.17b)
 *   from the model's linearization, the Euler prediction (3.27a), P~ = Phi P Phi^T +
 *   Gamma Q Gamma^T with Phi = I + F Ts, Gamma = (I + F Ts / 2) Ts (3.26), the update
 *   (3.27d)-(3.27g) with H = [I 0 ... 0]. Structure used: every row of F except the n rows of
 *   qd has at most one non-zero (a 1: q' = qd, T_e^(j)' = T_e^(j+1)), so Phi and Gamma are kept
 *   as "unit-sparse rows + n dense rows" and never multiplied densely.
 * - ieaob_ud_step: the same F and prediction, then the UD time update by modified weighted
 *   Gram-Schmidt (MWGS, (5.2)-(5.7), Theorem 5.1) and sequential scalar Bierman measurement
 *   updates ((5.8)-(5.11), Theorem 5.2), in place on U (unit upper triangular) and D.
 * - ud_step: the UD covariance step alone, given dense Phi and G (used by ud.UDStep).
 *
 * Built by the package build (setup.py's build_ext) into _ieaob_kernel.so, loaded by
 * eaob_teleop.native and called through ctypes by estimation/ieaob_native.py and ud.py.
 * ieaob.py and ud.py hold numpy implementations of the same algorithms: the reference the tests
 * compare this kernel against (to 1e-12), and the fallback when the library is missing.
 * All matrices are row-major doubles.
 */
#include <math.h>
#include <string.h>

/* P~ = W diag(dw) W^T with W = [Phi U, G] (nx x m, the first nA = nx columns being Phi U);
 * returns its U-D factors in U, D. (5.6)-(5.7). W is overwritten (rows orthogonalized in place).
 * Structure: each row of W is non-zero only from some column on in each of its two blocks
 * (Phi U: unit-sparse rows of Phi times the upper-triangular U; G: unit-sparse rows), and
 * w_i -= u w_j only extends row i's support by row j's. The supports are tracked (lo_a, lo_b:
 * first non-zero column per block), so the dot products and updates skip entries that are
 * exactly zero; the result is the same as the dense loop. iw: 2*nx ints. */
static void mwgs(int nx, int m, double *restrict W, const double *restrict dw, double *restrict U,
                 double *restrict D, double *restrict tmp, int *restrict iw)
{
    int *lo_a = iw, *lo_b = iw + nx;
    for (int i = 0; i < nx; ++i) {
        const double *wi = W + (size_t)i * m;
        int a = nx, b = m;
        for (int k = 0; k < nx; ++k) if (wi[k] != 0.0) { a = k; break; }
        for (int k = nx; k < m; ++k) if (wi[k] != 0.0) { b = k; break; }
        lo_a[i] = a;
        lo_b[i] = b;
    }
    memset(U, 0, sizeof(double) * (size_t)nx * nx);
    for (int j = nx - 1; j >= 0; --j) {
        const double *restrict wj = W + (size_t)j * m;
        const int a0 = lo_a[j], b0 = lo_b[j];
        double dj = 0.0;
        for (int k = a0; k < nx; ++k) { tmp[k] = dw[k] * wj[k]; dj += wj[k] * tmp[k]; }
        for (int k = b0; k < m; ++k) { tmp[k] = dw[k] * wj[k]; dj += wj[k] * tmp[k]; }
        D[j] = dj;                            /* (5.6): d_j = <w_j, w_j>_D~ */
        U[(size_t)j * nx + j] = 1.0;
        if (dj <= 0.0) {                      /* rank deficient: leave the column at e_j */
            continue;
        }
        const double inv = 1.0 / dj;
        for (int i = 0; i < j; ++i) {
            double *restrict wi = W + (size_t)i * m;
            double s = 0.0;
            for (int k = a0; k < nx; ++k) s += wi[k] * tmp[k];
            for (int k = b0; k < m; ++k) s += wi[k] * tmp[k];
            const double u = s * inv;         /* (5.7): u_ij = <w_i, w_j>_D~ / d_j */
            U[(size_t)i * nx + j] = u;
            if (u == 0.0) continue;
            for (int k = a0; k < nx; ++k) wi[k] -= u * wj[k];   /* w_i := w_i - u_ij w_j */
            for (int k = b0; k < m; ++k) wi[k] -= u * wj[k];
            if (a0 < lo_a[i]) lo_a[i] = a0;
            if (b0 < lo_b[i]) lo_b[i] = b0;
        }
    }
}

/* One scalar measurement z = h^T x + v, var(v) = r, with residual `resid` = z - h^T x.
 * Bierman's update (5.10)-(5.11) on U, D in place; x += K resid. Returns alpha_n = h^T P h + r. */
static double bierman(int nx, double *U, double *D, double *x, const double *h, double r,
                      double resid, double *f, double *v, double *b)
{
    /* f = U^T h, v = D f */
    for (int j = 0; j < nx; ++j) {
        double s = 0.0;
        for (int i = 0; i <= j; ++i) s += U[(size_t)i * nx + j] * h[i];
        f[j] = s;
        v[j] = D[j] * s;
    }
    double alpha = r + v[0] * f[0];           /* (5.10) */
    D[0] = D[0] * r / alpha;
    b[0] = v[0];
    for (int j = 1; j < nx; ++j) {            /* (5.11) */
        const double alpha_prev = alpha;
        alpha = alpha_prev + f[j] * v[j];
        D[j] = D[j] * alpha_prev / alpha;
        b[j] = v[j];
        const double p = -f[j] / alpha_prev;
        for (int i = 0; i < j; ++i) {
            double *uij = U + (size_t)i * nx + j;
            const double u_old = *uij;
            *uij = u_old + b[i] * p;
            b[i] += u_old * v[j];
        }
    }
    const double g = resid / alpha;           /* K = b / alpha_n */
    for (int i = 0; i < nx; ++i) x[i] += b[i] * g;
    return alpha;
}

/* Agee-Turner rank-one update: U D U^T + c a a^T (c > 0) -> U D U^T, in place; a is destroyed.
 * Used for the Schmidt ("consider") correction of the frozen parameter states. */
static void agee_turner(int nx, double *U, double *D, double c, double *a)
{
    for (int j = nx - 1; j >= 1; --j) {
        const double s = a[j];
        if (s == 0.0) continue;
        const double dj = D[j] + c * s * s;
        const double b = c * s / dj;
        c = c * D[j] / dj;
        D[j] = dj;
        for (int i = 0; i < j; ++i) {
            a[i] -= s * U[(size_t)i * nx + j];
            U[(size_t)i * nx + j] += b * a[i];
        }
    }
    D[0] += c * a[0] * a[0];
}

/* Small dense Cholesky / solve, defined below. */
static int cholesky(int n, double *S);
static void chol_solve(int n, const double *L, double *b);

/*
 * Full UD step. Inputs: Phi (nx x nx), G (nx x ng) with process noise diag qd (ng) (the caller
 * factors a full Q into G Uq, Dq), measurement rows Hm (nz x nx) with independent variances r (nz)
 * (the caller decorrelates a full R), measurements z (nz). x (nx) holds the prediction on entry
 * and the posterior on exit. work: at least nx*(nx+ng) + 2*(nx+ng) + 3*nx doubles.
 * out: [0..nz) = prior innovation variances (H P~ H^T + r)_ii, [nz] = NIS of the innovation.
 * States [p0, p1) are frozen when p1 > p0 (Schmidt consider update): the optimal update by
 * Bierman, then x[p] restored and P += K_p S K_p^T added by Agee-Turner rank-one updates
 * (P_schmidt = P_opt + (K - K_c) S (K - K_c)^T, K_c = K with the rows p zeroed).
 * work: at least 2*nx*nx + 12*nx + nz*(2*nx + 2*nz + 1) doubles for ng = nx (mwgs keeps
 * 2*nx int support bounds in nx of them).
 */
void ud_step(int nx, int ng, int nz, double *U, double *D, double *x, const double *Phi,
             const double *G, const double *qd, const double *Hm, const double *r, const double *z,
             double *work, double *out, int p0, int p1)
{
    const int m = nx + ng;
    double *W = work;
    double *dw = W + (size_t)nx * m;
    double *tmp = dw + m;
    double *f = tmp + m;
    double *v = f + nx;
    double *b = v + nx;
    /* W = [Phi U, G] (5.3), dw = [D, q] (5.4) */
    for (int i = 0; i < nx; ++i) {            /* row i of Phi U = sum_k Phi_ik U_k (skip zeros: */
        const double *phi = Phi + (size_t)i * nx;  /* most rows of Phi have one or two entries) */
        double *restrict wi = W + (size_t)i * m;
        memset(wi, 0, sizeof(double) * (size_t)nx);
        for (int k = 0; k < nx; ++k) {
            const double p = phi[k];
            if (p == 0.0) continue;
            const double *restrict uk = U + (size_t)k * nx;
            for (int j = k; j < nx; ++j) wi[j] += p * uk[j];   /* U unit upper triangular */
        }
        memcpy(wi + nx, G + (size_t)i * ng, sizeof(double) * (size_t)ng);
    }
    memcpy(dw, D, sizeof(double) * (size_t)nx);
    memcpy(dw + nx, qd, sizeof(double) * (size_t)ng);
    mwgs(nx, m, W, dw, U, D, tmp, (int *)(b + nx));    /* (5.5)-(5.7); 2*nx ints after b */
    /* prior innovation variances and residuals of the batch (for NIS and the contact detector) */
    double nis = 0.0;
    for (int l = 0; l < nz; ++l) {
        const double *h = Hm + (size_t)l * nx;
        /* h^T U D U^T h */
        double s2 = 0.0;
        for (int j = 0; j < nx; ++j) {
            double s = 0.0;
            for (int i = 0; i <= j; ++i) s += U[(size_t)i * nx + j] * h[i];
            s2 += D[j] * s * s;
        }
        out[l] = s2 + r[l];
    }
    /* frozen states: K_p = P~[p, :] H^T S^-1 from the prior factors, before the updates */
    const int np_ = p1 - p0;
    double *Kp = b + 2 * nx;                   /* np x nz (after mwgs' int scratch) */
    double *Sm = Kp + (size_t)(np_ > 0 ? np_ : 0) * nz;  /* nz x nz */
    double *PH = Sm + (size_t)nz * nz;         /* nz x nx: rows P~ h_l */
    double *xfrz = PH + (size_t)nz * nx;       /* np: the prior x[p] */
    double *av = xfrz + (np_ > 0 ? np_ : 0);   /* nx */
    if (np_ > 0) {
        for (int l = 0; l < nz; ++l) {
            const double *h = Hm + (size_t)l * nx;
            for (int j = 0; j < nx; ++j) {     /* f = U^T h, then D f */
                double s = 0.0;
                for (int i = 0; i <= j; ++i) s += U[(size_t)i * nx + j] * h[i];
                f[j] = D[j] * s;
            }
            double *ph = PH + (size_t)l * nx;
            for (int i = 0; i < nx; ++i) {     /* P~ h = U (D U^T h) */
                double s = 0.0;
                for (int j = i; j < nx; ++j) s += U[(size_t)i * nx + j] * f[j];
                ph[i] = s;
            }
        }
        for (int l = 0; l < nz; ++l)
            for (int m2 = 0; m2 < nz; ++m2) {
                double s = (l == m2) ? r[l] : 0.0;
                for (int i = 0; i < nx; ++i) s += Hm[(size_t)m2 * nx + i] * PH[(size_t)l * nx + i];
                Sm[l * nz + m2] = s;
            }
        cholesky(nz, Sm);
        for (int k = 0; k < np_; ++k) {        /* row k of K_p solves S k = (P~ H^T)[p0+k, :] */
            double *kr = Kp + (size_t)k * nz;
            for (int l = 0; l < nz; ++l) kr[l] = PH[(size_t)l * nx + p0 + k];
            chol_solve(nz, Sm, kr);
        }
        for (int k = 0; k < np_; ++k) xfrz[k] = x[p0 + k];
    }
    /* sequential scalar updates; residual against the current (partially updated) x */
    for (int l = 0; l < nz; ++l) {
        const double *h = Hm + (size_t)l * nx;
        double hx = 0.0;
        for (int i = 0; i < nx; ++i) hx += h[i] * x[i];
        const double resid = z[l] - hx;
        const double alpha = bierman(nx, U, D, x, h, r[l], resid, f, v, b);
        nis += resid * resid / alpha;         /* sum of sequential NIS = e^T S^-1 e */
    }
    out[nz] = nis;
    if (np_ > 0) {
        for (int k = 0; k < np_; ++k) x[p0 + k] = xfrz[k];
        /* K_p S K_p^T = sum_l (K_p L e_l)(K_p L e_l)^T with S = L L^T (Sm holds L) */
        for (int l = 0; l < nz; ++l) {
            memset(av, 0, sizeof(double) * (size_t)nx);
            for (int k = 0; k < np_; ++k) {
                double s = 0.0;
                for (int m2 = l; m2 < nz; ++m2) s += Kp[(size_t)k * nz + m2] * Sm[m2 * nz + l];
                av[p0 + k] = s;
            }
            agee_turner(nx, U, D, 1.0, av);
        }
    }
}

/* ----------------------------------------------------------------------------------------- */
/* IEAOB-N state layout (see StateLayout in ieaob.py). lay = {n, m_est, nx, order, o_theta,
 * est_theta, est_fric, o_vv, o_vc, o_te}. */
enum { L_N, L_M, L_NX, L_ORDER, L_OTHETA, L_ETHETA, L_EFRIC, L_OVV, L_OVC, L_OTE };

/* Build the n dense rows of F (the qd rows) and the sparse map of the other rows, and the
 * Euler prediction. lin = [qdd (n), Minv (n*n), dtau_dq (n*n), dtau_dqd (n*n), Y^T (m*n)]
 * (Linearization.flat: Y column by column), with m the model's n_theta. fixed = [vv (n), vc (n)] used when friction is not estimated.
 * Fqd: out (n x nx). unit: out (nx): for a row r outside the qd block, the column of its single
 * 1 in F, or -1 if the row of F is zero. xp: out, the prediction (3.27a). */
static void build_F(const int *lay, double dt, const double *x, const double *lin, int m,
                    const double *fixed, double *Fqd, int *unit, double *xp, double *A)
{
    const int n = lay[L_N], nx = lay[L_NX], order = lay[L_ORDER];
    const double *qdd = lin, *Minv = lin + n, *dq = Minv + n * n, *dqd = dq + n * n, *Yt = dqd + n * n;
    const double *qd = x + n;
    const double *vv = lay[L_EFRIC] ? x + lay[L_OVV] : fixed;
    memset(A, 0, sizeof(double) * (size_t)n * nx);
    for (int i = 0; i < n; ++i) {
        double *a = A + (size_t)i * nx;
        const double s = (qd[i] > 0.0) - (qd[i] < 0.0);
        for (int j = 0; j < n; ++j) {
            a[j] = dq[i * n + j];                               /* F1: d tau / dq */
            a[n + j] = dqd[i * n + j];                          /* F2: d(C qd)/dqd ... */
        }
        a[n + i] += vv[i];                                      /* ... + dT_f/dqd */
        if (lay[L_ETHETA])
            for (int j = 0; j < m; ++j) a[lay[L_OTHETA] + j] = Yt[j * n + i];  /* F3 */
        if (lay[L_EFRIC]) {
            a[lay[L_OVV] + i] = qd[i];                          /* F4 */
            a[lay[L_OVC] + i] = s;                              /* F5 */
        }
        a[lay[L_OTE] + i] = 1.0;                                /* F6 */
    }
    for (int i = 0; i < n; ++i)                                 /* Fqd = -Minv A */
        for (int c = 0; c < nx; ++c) {
            double acc = 0.0;
            for (int k = 0; k < n; ++k) acc += Minv[i * n + k] * A[(size_t)k * nx + c];
            Fqd[(size_t)i * nx + c] = -acc;
        }
    for (int r = 0; r < nx; ++r) unit[r] = -1;
    for (int i = 0; i < n; ++i) unit[i] = n + i;                /* q' = qd */
    for (int j = 0; j + 1 < order; ++j)
        for (int i = 0; i < n; ++i) unit[lay[L_OTE] + j * n + i] = lay[L_OTE] + (j + 1) * n + i;
    /* (3.27a): X_k+1/k = X_k + f(X_k, T_c) Ts */
    for (int r = 0; r < nx; ++r) xp[r] = x[r] + (unit[r] >= 0 ? x[unit[r]] * dt : 0.0);
    for (int i = 0; i < n; ++i) xp[n + i] = x[n + i] + qdd[i] * dt;
}

/* Small symmetric positive definite solve by Cholesky: S (n x n) -> L in place; returns 0 if
 * S is not positive definite. */
static int cholesky(int n, double *S)
{
    for (int j = 0; j < n; ++j) {
        double d = S[j * n + j];
        for (int k = 0; k < j; ++k) d -= S[j * n + k] * S[j * n + k];
        if (!(d > 0.0)) return 0;
        d = sqrt(d);
        S[j * n + j] = d;
        for (int i = j + 1; i < n; ++i) {
            double v = S[i * n + j];
            for (int k = 0; k < j; ++k) v -= S[i * n + k] * S[j * n + k];
            S[i * n + j] = v / d;
        }
    }
    return 1;
}

/* Solve L L^T z = b in place (L from cholesky). */
static void chol_solve(int n, const double *L, double *b)
{
    for (int i = 0; i < n; ++i) {
        double v = b[i];
        for (int k = 0; k < i; ++k) v -= L[i * n + k] * b[k];
        b[i] = v / L[i * n + i];
    }
    for (int i = n - 1; i >= 0; --i) {
        double v = b[i];
        for (int k = i + 1; k < n; ++k) v -= L[k * n + i] * b[k];
        b[i] = v / L[i * n + i];
    }
}

/*
 * One standard-form IEAOB step. x (nx): posterior in, posterior out. P (nx x nx) in place.
 * qdiag (nx): diagonal Q. R (n x n). y (n). out: [S_ii (n), NIS, x_pred (nx)... not stored],
 * e (n): out, the innovation. work: >= n*nx*2 + nx*nx + 2*nx + 2*n*n + n*nx doubles;
 * unit (iwork): 2*nx ints.
 * Returns 1, 0 if S was not positive definite (x, P then hold the prediction), or -1 if the
 * posterior x is not finite.
 */
int ieaob_std_step(const int *lay, int m, double dt, double *x, double *P, const double *qdiag,
                   const double *R, const double *y, const double *lin, const double *fixed,
                   double *out, double *e, double *work, int *unit, int p0, int p1)
{
    const int n = lay[L_N], nx = lay[L_NX];
    double *Fqd = work;                        /* n x nx */
    double *A = Fqd + (size_t)n * nx;          /* n x nx */
    double *T = A + (size_t)n * nx;            /* nx x nx */
    double *xp = T + (size_t)nx * nx;          /* nx */
    double *col = xp + nx;                     /* nx */
    double *S = col + nx;                      /* n x n */
    double *K = S + n * n;                     /* nx x n (row-major) */
    build_F(lay, dt, x, lin, m, fixed, Fqd, unit, xp, A);

    /* T = Phi P, Phi = I + dt F: unit rows add dt P[unit], dense rows add dt Fqd P (3.26a) */
    for (int r = 0; r < nx; ++r) {
        double *restrict t = T + (size_t)r * nx;
        memcpy(t, P + (size_t)r * nx, sizeof(double) * (size_t)nx);
        if (r >= n && r < 2 * n) {
            const double *f = Fqd + (size_t)(r - n) * nx;
            for (int k = 0; k < nx; ++k) {
                const double fk = dt * f[k];
                if (fk == 0.0) continue;
                const double *restrict pk = P + (size_t)k * nx;
                for (int c = 0; c < nx; ++c) t[c] += fk * pk[c];
            }
        } else if (unit[r] >= 0) {
            const double *pu = P + (size_t)unit[r] * nx;
            for (int c = 0; c < nx; ++c) t[c] += dt * pu[c];
        }
    }
    /* P~ = T Phi^T, upper triangle only (P~ is symmetric): P~[r, c] = T[r, c] + dt T[r, :] . F[c, :]
     * for c >= r; the dense (qd) columns need a dot product only for the rows r < 2n. */
    for (int r = 0; r < nx; ++r) {
        const double *restrict t = T + (size_t)r * nx;
        double *restrict pr = P + (size_t)r * nx;
        for (int c = r; c < nx; ++c) {
            double v = t[c];
            if (c >= n && c < 2 * n) {
                const double *restrict f = Fqd + (size_t)(c - n) * nx;
                double acc = 0.0;
                for (int k = 0; k < nx; ++k) acc += t[k] * f[k];
                v += dt * acc;
            } else if (unit[c] >= 0) {
                v += dt * t[unit[c]];
            }
            pr[c] = v;
        }
    }
    /* ... + Gamma Q Gamma^T = sum_k q_k g_k g_k^T over the columns g_k of Gamma = dt I + h F:
     * g_k is non-zero at k, at the row whose unit entry is k, and at the n dense (qd) rows. */
    const double h = 0.5 * dt * dt;
    int idx[64];
    double val[64];
    int *owner = unit + nx;                    /* owner[k]: the sparse row whose unit entry is k */
    for (int k = 0; k < nx; ++k) owner[k] = -1;
    for (int a = 0; a < nx; ++a)
        if (unit[a] >= 0 && !(a >= n && a < 2 * n)) owner[unit[a]] = a;
    for (int k = 0; k < nx; ++k) {
        const double qk = qdiag[k];
        if (qk == 0.0) continue;
        int cnt = 0;
        for (int d = 0; d < n; ++d) {          /* dense rows n..2n-1 */
            const int row = n + d;
            double g = h * Fqd[(size_t)d * nx + k] + (row == k ? dt : 0.0);
            if (g != 0.0) { idx[cnt] = row; val[cnt++] = g; }
        }
        if (k < n || k >= 2 * n) { idx[cnt] = k; val[cnt++] = dt; }
        if (owner[k] >= 0) { idx[cnt] = owner[k]; val[cnt++] = h; }
        for (int i = 0; i < cnt; ++i) {
            const double gi = qk * val[i];
            double *pr = P + (size_t)idx[i] * nx;
            for (int j = 0; j < cnt; ++j)
                if (idx[j] >= idx[i]) pr[idx[j]] += gi * val[j];
        }
    }
    /* mirror the upper triangle: P~ exactly symmetric (the numpy reference symmetrizes too) */
    for (int a = 1; a < nx; ++a)
        for (int b = 0; b < a; ++b) P[(size_t)a * nx + b] = P[(size_t)b * nx + a];
    /* update (3.27d)-(3.27g): S = P~[q, q] + R, K = P~[:, q] S^-1 */
    for (int i = 0; i < n; ++i) {
        e[i] = y[i] - xp[i];
        for (int j = 0; j < n; ++j) S[i * n + j] = P[(size_t)i * nx + j] + R[i * n + j];
        out[i] = S[i * n + i];
    }
    if (!cholesky(n, S)) {
        memcpy(x, xp, sizeof(double) * (size_t)nx);
        out[n] = 0.0;
        return 0;
    }
    double *Si = K + (size_t)nx * n;           /* S^-1 (n x n), after K */
    for (int j = 0; j < n; ++j) {              /* columns of S^-1 */
        for (int i = 0; i < n; ++i) Si[j * n + i] = (i == j) ? 1.0 : 0.0;
        chol_solve(n, S, Si + j * n);
    }
    for (int r = 0; r < nx; ++r) {             /* K[r, :] = S^-1 P~[q, r] (S^-1 symmetric) */
        double *k = K + (size_t)r * n;
        for (int i = 0; i < n; ++i) {
            double acc = 0.0;
            for (int j = 0; j < n; ++j) acc += Si[i * n + j] * P[(size_t)j * nx + r];
            k[i] = acc;
        }
    }
    for (int i = 0; i < n; ++i) col[i] = e[i];
    chol_solve(n, S, col);
    double nis = 0.0;
    for (int i = 0; i < n; ++i) nis += e[i] * col[i];
    out[n] = nis;
    for (int r = 0; r < nx; ++r) {
        double acc = 0.0;
        for (int i = 0; i < n; ++i) acc += K[(size_t)r * n + i] * e[i];
        x[r] = xp[r] + ((r >= p0 && r < p1) ? 0.0 : acc);   /* (3.27b), (3.27c); frozen: no correction */
    }
    /* P = P~ - K P~[q, :]  (3.27g); T holds a copy of the first n rows */
    memcpy(T, P, sizeof(double) * (size_t)n * nx);
    for (int r = 0; r < nx; ++r) {            /* upper triangle, then mirrored */
        double *restrict pr = P + (size_t)r * nx;
        for (int i = 0; i < n; ++i) {
            const double kri = K[(size_t)r * n + i];
            const double *restrict ti = T + (size_t)i * nx;
            for (int c = r; c < nx; ++c) pr[c] -= kri * ti[c];
        }
    }
    for (int a = 1; a < nx; ++a)
        for (int b = 0; b < a; ++b) P[(size_t)a * nx + b] = P[(size_t)b * nx + a];
    int ok = 1;
    for (int r = 0; r < nx; ++r)
        if (!isfinite(x[r])) ok = -1;
    /* frozen states [p0, p1): Schmidt update P = P_opt + K_p S K_p^T, with S = L L^T (S holds L) */
    for (int a = p0; a < p1; ++a)
        for (int b2 = p0; b2 < p1; ++b2) {
            double acc = 0.0;
            for (int l = 0; l < n; ++l) {
                double ka = 0.0, kb = 0.0;
                for (int m2 = l; m2 < n; ++m2) {
                    ka += K[(size_t)a * n + m2] * S[m2 * n + l];
                    kb += K[(size_t)b2 * n + m2] * S[m2 * n + l];
                }
                acc += ka * kb;
            }
            P[(size_t)a * nx + b2] += acc;
        }
    return ok;
}

/*
 * One UD-form IEAOB step: F and prediction as above, dense Phi and Gamma, then ud_step.
 * U, D in place; x posterior in/out; qdiag (nx) diagonal Q (a full Q goes through ud.UDStep);
 * r (n): diagonal R; y (n). out: [S_ii (n), NIS]. work: >= 2*n*nx + 2*nx*nx + nx + ud work.
 */
void ieaob_ud_step(const int *lay, int m, double dt, double *x, double *U, double *D,
                   const double *qdiag, const double *r, const double *y, const double *lin,
                   const double *fixed, double *out, double *work, int *unit, int p0, int p1)
{
    const int n = lay[L_N], nx = lay[L_NX];
    double *Fqd = work;
    double *A = Fqd + (size_t)n * nx;
    double *Phi = A + (size_t)n * nx;
    double *G = Phi + (size_t)nx * nx;
    double *xp = G + (size_t)nx * nx;
    double *Hm = xp + nx;                      /* n x nx */
    double *udw = Hm + (size_t)n * nx;
    build_F(lay, dt, x, lin, m, fixed, Fqd, unit, xp, A);
    const double h = 0.5 * dt * dt;
    memset(Phi, 0, sizeof(double) * (size_t)nx * nx);
    memset(G, 0, sizeof(double) * (size_t)nx * nx);
    for (int a = 0; a < nx; ++a) {
        double *pa = Phi + (size_t)a * nx, *ga = G + (size_t)a * nx;
        if (a >= n && a < 2 * n) {
            const double *f = Fqd + (size_t)(a - n) * nx;
            for (int k = 0; k < nx; ++k) { pa[k] = dt * f[k]; ga[k] = h * f[k]; }
        } else if (unit[a] >= 0) {
            pa[unit[a]] = dt;
            ga[unit[a]] = h;
        }
        pa[a] += 1.0;
        ga[a] += dt;
    }
    memset(Hm, 0, sizeof(double) * (size_t)n * nx);
    for (int i = 0; i < n; ++i) Hm[(size_t)i * nx + i] = 1.0;
    memcpy(x, xp, sizeof(double) * (size_t)nx);
    ud_step(nx, nx, n, U, D, x, Phi, G, qdiag, Hm, r, y, udw, out, p0, p1);
}

/* ----------------------------------------------------------------------------------------- */
/* Fused step for the closed-form models: the model's linearization computed here instead of in
 * Python, then the standard step above. Bit-for-bit the Python reference of the linearization:
 * the expressions repeat phantom_omni_3dof.py (_trig, _terms, _inverse, _partials,
 * _regressor_columns, linearization) operation by operation, and contraction into FMA is off
 * for them, so a*b+c stays two roundings as in Python; ieaob.py checks the result against the
 * Python model per observer and keeps the Python linearization on any difference. */
#pragma GCC push_options
#pragma GCC optimize("fp-contract=off")

enum { MODEL_NONE = 0, MODEL_PHANTOM3 = 1 };

#define HALF_PI_ 1.5707963267948966

/* np.sign */
static inline double sgn(double v) { return v > 0.0 ? 1.0 : (v < 0.0 ? -1.0 : (v == 0.0 ? 0.0 : v)); }

/* PhantomOmni3Dof.linearization(q, w, r, th) into lin = [u, Minv, dq, dqd, Y columns] (60) */
__attribute__((noinline)) static void phantom3_lin(const double *q, const double *w,
                                                   const double *r, const double *th, double *lin)
{
    const double q2 = q[1], q3 = q[2];
    const double s2 = sin(q2), c2 = cos(q2), s3 = sin(q3), c3 = cos(q3);
    const double S22 = 2.0 * s2 * c2, C22 = c2 * c2 - s2 * s2;
    const double S23 = 2.0 * s3 * c3, C23 = c3 * c3 - s3 * s3;
    const double sd = s2 * c3 - c2 * s3, cd = c2 * c3 + s2 * s3;
    const double t1 = th[0], t2 = th[1], t3 = th[2], t4 = th[3], t5 = th[4];
    const double t6 = th[5], t7 = th[6], t8 = th[7], t9 = th[8], t10 = th[9];
    /* _terms */
    const double m11 = t1 + t2 * C22 + t3 * C23 + t4 * c2 * s3;
    const double m12 = t5 * s2;
    const double m22 = t6;
    const double m23 = -0.5 * t4 * sd;
    const double m33 = t7;
    const double a = -2.0 * t2 * S22 - t4 * s2 * s3;
    const double b = -2.0 * t3 * S23 + t4 * c2 * c3;
    const double e = t5 * c2;
    const double f = 0.5 * t4 * cd;
    const double g2 = t8 * c2 + t10 * (q2 - HALF_PI_);
    const double g3 = t9 * s3;
    const double w1 = w[0], w2 = w[1], w3 = w[2];
    double r1 = r[0], r2 = r[1], r3 = r[2];
    const double w11 = w1 * w1;
    r1 -= (a * w2 + b * w3) * w1 + e * w2 * w2;
    r2 -= -0.5 * a * w11 + f * w3 * w3 + g2;
    r3 -= -0.5 * b * w11 - f * w2 * w2 + g3;
    /* _inverse */
    double k11 = m22 * m33 - m23 * m23;
    double k12 = -m12 * m33;
    double k13 = m12 * m23;
    double k22 = m11 * m33;
    double k23 = -m11 * m23;
    double k33 = m11 * m22 - m12 * m12;
    const double inv = 1.0 / (m11 * k11 + m12 * k12);
    k11 = k11 * inv; k12 = k12 * inv; k13 = k13 * inv;
    k22 = k22 * inv; k23 = k23 * inv; k33 = k33 * inv;
    const double u1 = k11 * r1 + k12 * r2 + k13 * r3;
    const double u2 = k12 * r1 + k22 * r2 + k23 * r3;
    const double u3 = k13 * r1 + k23 * r2 + k33 * r3;
    double *o = lin;
    o[0] = u1; o[1] = u2; o[2] = u3;
    o[3] = k11; o[4] = k12; o[5] = k13;
    o[6] = k12; o[7] = k22; o[8] = k23;
    o[9] = k13; o[10] = k23; o[11] = k33;
    /* _partials (w = qd, u = qdd) */
    const double a_2 = -4.0 * t2 * C22 - t4 * c2 * s3;
    const double a_3 = -t4 * s2 * c3;
    const double b_3 = -4.0 * t3 * C23 - t4 * c2 * s3;
    const double e_2 = -t5 * s2;
    const double f_2 = m23;
    const double w12 = w1 * w2, w13 = w1 * w3, w22 = w2 * w2, w33 = w3 * w3;
    double *dq = o + 12;
    dq[0] = 0.0;
    dq[1] = a * u1 + e * u2 + a_2 * w12 + a_3 * w13 + e_2 * w22;
    dq[2] = b * u1 + a_3 * w12 + b_3 * w13;
    dq[3] = 0.0;
    dq[4] = e * u1 - f * u3 - 0.5 * a_2 * w11 + f_2 * w33 + t10 - t8 * s2;
    dq[5] = f * u3 - 0.5 * a_3 * w11 - f_2 * w33;
    dq[6] = 0.0;
    dq[7] = -f * u2 - 0.5 * a_3 * w11 - f_2 * w22;
    dq[8] = f * u2 - 0.5 * b_3 * w11 + f_2 * w22 + t9 * c3;
    double *dqd = o + 21;
    dqd[0] = a * w2 + b * w3; dqd[1] = a * w1 + 2.0 * e * w2; dqd[2] = b * w1;
    dqd[3] = -a * w1; dqd[4] = 0.0; dqd[5] = 2.0 * f * w3;
    dqd[6] = -b * w1; dqd[7] = -2.0 * f * w2; dqd[8] = 0.0;
    /* _regressor_columns(tr, q2, w, u) */
    double *Y = o + 30;
    Y[0] = u1; Y[1] = 0.0; Y[2] = 0.0;
    Y[3] = C22 * u1 - 2.0 * S22 * w12; Y[4] = S22 * w11; Y[5] = 0.0;
    Y[6] = C23 * u1 - 2.0 * S23 * w13; Y[7] = 0.0; Y[8] = S23 * w11;
    Y[9] = c2 * s3 * u1 - s2 * s3 * w12 + c2 * c3 * w13;
    Y[10] = -0.5 * sd * u3 + 0.5 * s2 * s3 * w11 + 0.5 * cd * w3 * w3;
    Y[11] = -0.5 * sd * u2 - 0.5 * c2 * c3 * w11 - 0.5 * cd * w2 * w2;
    Y[12] = s2 * u2 + c2 * w2 * w2; Y[13] = s2 * u1; Y[14] = 0.0;
    Y[15] = 0.0; Y[16] = u2; Y[17] = 0.0;
    Y[18] = 0.0; Y[19] = 0.0; Y[20] = u3;
    Y[21] = 0.0; Y[22] = c2; Y[23] = 0.0;
    Y[24] = 0.0; Y[25] = 0.0; Y[26] = s3;
    Y[27] = 0.0; Y[28] = q2 - HALF_PI_; Y[29] = 0.0;
}

/* IEAOB._linearize: the model's linearization at x with the net torque
 * tau - vc sign(qd) - vv qd - te (numpy's order: ((tau - vc s) - vv qd) - te). Returns 0 for a
 * model this file does not implement. theta_fixed / fixed = [vv, vc] when not estimated. */
__attribute__((noinline)) static int model_lin(int model, const int *lay, const double *x,
                                               const double *tau, const double *theta_fixed,
                                               const double *fixed, double *lin)
{
    const int n = lay[L_N];
    const double *qd = x + n;
    const double *th = lay[L_ETHETA] ? x + lay[L_OTHETA] : theta_fixed;
    const double *vv = lay[L_EFRIC] ? x + lay[L_OVV] : fixed;
    const double *vc = lay[L_EFRIC] ? x + lay[L_OVC] : fixed + n;
    const double *te = x + lay[L_OTE];
    double net[8];
    if (model != MODEL_PHANTOM3 || n != 3) return 0;
    for (int i = 0; i < n; ++i) {
        const double t1 = vc[i] * sgn(qd[i]);
        const double t2 = vv[i] * qd[i];
        net[i] = ((tau[i] - t1) - t2) - te[i];
    }
    phantom3_lin(x, qd, net, th, lin);
    return 1;
}

/* Estimate.tf = vc sign(qd) + vv qd (3.18) of the posterior */
__attribute__((noinline)) static void friction_est(const int *lay, const double *x,
                                                   const double *fixed, double *tf)
{
    const int n = lay[L_N];
    const double *qd = x + n;
    const double *vv = lay[L_EFRIC] ? x + lay[L_OVV] : fixed;
    const double *vc = lay[L_EFRIC] ? x + lay[L_OVC] : fixed + n;
    for (int i = 0; i < n; ++i) {
        const double t1 = vc[i] * sgn(qd[i]);
        const double t2 = vv[i] * qd[i];
        tf[i] = t1 + t2;
    }
}
#pragma GCC pop_options

/* The linearization alone (tests, and ieaob.py's check against the Python model). */
int ieaob_model_lin(int model, const int *lay, const double *x, const double *tau,
                    const double *theta_fixed, const double *fixed, double *lin)
{
    return model_lin(model, lay, x, tau, theta_fixed, fixed, lin);
}

/* Slots of the pointer table of ieaob_fused_step (one int64 address each, set once). */
enum { F_LAY, F_X, F_P, F_Q, F_R, F_Y, F_TAU, F_THETA, F_FIXED, F_OUT, F_E, F_WORK, F_UNIT,
       F_LIN, F_EST, F_COUNT };

/*
 * One standard-form IEAOB step with the model's linearization computed here (model: MODEL_*).
 * ptr: the buffer table (F_*). y, tau: this step's measurement and applied torque. After the
 * step est = [x (nx), qdd (n), tf (n), diag P (nx), e (n), S_ii (n), NIS]: everything the
 * Estimate and the contact detector need, in one buffer. Returns ieaob_std_step's code, or -2
 * for a model this file does not implement (nothing changed).
 */
int ieaob_fused_step(const long long *ptr, int model, double dt, int p0, int p1)
{
    const int *lay = (const int *)ptr[F_LAY];
    const int n = lay[L_N], nx = lay[L_NX];
    double *x = (double *)ptr[F_X], *P = (double *)ptr[F_P], *lin = (double *)ptr[F_LIN];
    double *out = (double *)ptr[F_OUT], *e = (double *)ptr[F_E], *est = (double *)ptr[F_EST];
    const double *fixed = (const double *)ptr[F_FIXED];
    if (!model_lin(model, lay, x, (const double *)ptr[F_TAU], (const double *)ptr[F_THETA], fixed,
                   lin))
        return -2;
    const int ok = ieaob_std_step(lay, lay[L_M], dt, x, P, (const double *)ptr[F_Q],
                                  (const double *)ptr[F_R], (const double *)ptr[F_Y], lin, fixed,
                                  out, e, (double *)ptr[F_WORK], (int *)ptr[F_UNIT], p0, p1);
    double *o = est;
    memcpy(o, x, sizeof(double) * (size_t)nx);
    o += nx;
    memcpy(o, lin, sizeof(double) * (size_t)n);        /* qdd at the prior */
    o += n;
    friction_est(lay, x, fixed, o);
    o += n;
    for (int i = 0; i < nx; ++i) o[i] = P[(size_t)i * nx + i];
    o += nx;
    memcpy(o, e, sizeof(double) * (size_t)n);
    o += n;
    memcpy(o, out, sizeof(double) * (size_t)(n + 1)); /* S_ii, NIS */
    return ok;
}

/* Slots of the pointer table of ieaob_fused_ud_step. */
enum { U_LAY, U_X, U_U, U_D, U_Q, U_R, U_Y, U_TAU, U_THETA, U_FIXED, U_OUT, U_WORK, U_UNIT,
       U_LIN, U_EST, U_COUNT };

#pragma GCC push_options
#pragma GCC optimize("fp-contract=off")
/* ieaob.py's UD innovation against the prediction, y - (q + qd dt) (numpy's order) */
__attribute__((noinline)) static void ud_innovation(int n, const double *x, const double *y,
                                                    double dt, double *e)
{
    for (int i = 0; i < n; ++i) {
        const double t = x[n + i] * dt;
        const double p = x[i] + t;
        e[i] = y[i] - p;
    }
}

/* diag(U D U^T)_i = sum_j U_ij D_j U_ij (numpy's einsum("ij,j,ij->i"): (U_ij D_j) U_ij, j
 * ascending; U is unit upper triangular, so the terms j < i are exact zeros and left out) */
__attribute__((noinline)) static void ud_pdiag(int nx, const double *U, const double *D, double *p)
{
    for (int i = 0; i < nx; ++i) {
        const double *u = U + (size_t)i * nx;
        double s = 0.0;
        for (int j = i; j < nx; ++j) s += (u[j] * D[j]) * u[j];
        p[i] = s;
    }
}

/* numpy's float64 sum of a contiguous vector (pairwise summation, 8 accumulators per block of
 * up to 128, as numpy's pairwise_sum): the UD kernel path's health test sums x this way */
static double np_sum(const double *a, int n)
{
    if (n < 8) {
        double res = 0.0;
        for (int i = 0; i < n; ++i) res += a[i];
        return res;
    }
    if (n <= 128) {
        double r[8];
        int i;
        for (int j = 0; j < 8; ++j) r[j] = a[j];
        for (i = 8; i < n - (n % 8); i += 8)
            for (int j = 0; j < 8; ++j) r[j] += a[i + j];
        double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for (; i < n; ++i) res += a[i];
        return res;
    }
    int n2 = n / 2;
    n2 -= n2 % 8;
    return np_sum(a, n2) + np_sum(a + n2, n - n2);
}
#pragma GCC pop_options

double ieaob_np_sum(const double *a, int n) { return np_sum(a, n); }

/*
 * One UD-form IEAOB step with the model's linearization computed here: the innovation against
 * the prediction, model_lin into lin, then ieaob_ud_step on the table's buffers (x, U, D in
 * place; out = [S_ii (n), NIS]). est as ieaob_fused_step's, with diag P = diag(U D U^T).
 * Returns 1 if healthy (the kernel path's test: numpy's sum of x finite and every S_ii > 0),
 * 0 if not, or -2 for a model this file does not implement (nothing changed).
 */
int ieaob_fused_ud_step(const long long *ptr, int model, double dt, int p0, int p1)
{
    const int *lay = (const int *)ptr[U_LAY];
    const int n = lay[L_N], nx = lay[L_NX];
    double *x = (double *)ptr[U_X], *lin = (double *)ptr[U_LIN], *est = (double *)ptr[U_EST];
    double *U = (double *)ptr[U_U], *D = (double *)ptr[U_D], *out = (double *)ptr[U_OUT];
    const double *fixed = (const double *)ptr[U_FIXED], *y = (const double *)ptr[U_Y];
    if (!model_lin(model, lay, x, (const double *)ptr[U_TAU], (const double *)ptr[U_THETA], fixed,
                   lin))
        return -2;
    double *e = est + 2 * nx + 2 * n;
    ud_innovation(n, x, y, dt, e);
    ieaob_ud_step(lay, lay[L_M], dt, x, U, D, (const double *)ptr[U_Q], (const double *)ptr[U_R],
                  y, lin, fixed, out, (double *)ptr[U_WORK], (int *)ptr[U_UNIT], p0, p1);
    memcpy(est, x, sizeof(double) * (size_t)nx);
    memcpy(est + nx, lin, sizeof(double) * (size_t)n);
    friction_est(lay, x, fixed, est + nx + n);
    ud_pdiag(nx, U, D, est + nx + 2 * n);
    memcpy(est + 2 * nx + 3 * n, out, sizeof(double) * (size_t)(n + 1));
    int ok = isfinite(np_sum(x, nx));
    for (int i = 0; i < n; ++i)
        if (!(out[i] > 0.0)) ok = 0;               /* S.min() > 0 (a NaN fails it too) */
    return ok;
}
