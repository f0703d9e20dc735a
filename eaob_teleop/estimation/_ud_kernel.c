/*
 * UD-IEAOB kernel, thesis 5.2: one covariance time update by modified weighted Gram-Schmidt
 * (MWGS, (5.2)-(5.7), Theorem 5.1) and sequential scalar Bierman measurement updates
 * ((5.8)-(5.11), Theorem 5.2), in place on U (unit upper triangular, row-major) and D.
 *
 * Built by scripts/setup.sh into _ud_kernel.so and called through ctypes from ud.py; ud.py has
 * a numpy implementation of the same algorithm, used when this library is missing and by the
 * tests as the reference. All matrices are row-major doubles.
 */
#include <math.h>
#include <string.h>

/* P~ = W diag(dw) W^T with W = [Phi U, G] (nx x m); returns its U-D factors in U, D. (5.6)-(5.7)
 * W is overwritten (its rows are orthogonalized in place). */
static void mwgs(int nx, int m, double *W, const double *dw, double *U, double *D, double *tmp)
{
    memset(U, 0, sizeof(double) * (size_t)nx * nx);
    for (int j = nx - 1; j >= 0; --j) {
        double *wj = W + (size_t)j * m;
        double dj = 0.0;
        for (int k = 0; k < m; ++k) {
            tmp[k] = dw[k] * wj[k];           /* D~ w_j */
            dj += wj[k] * tmp[k];             /* (5.6): d_j = <w_j, w_j>_D~ */
        }
        D[j] = dj;
        U[(size_t)j * nx + j] = 1.0;
        if (dj <= 0.0) {                      /* rank deficient: leave the column at e_j */
            continue;
        }
        const double inv = 1.0 / dj;
        for (int i = 0; i < j; ++i) {
            double *wi = W + (size_t)i * m;
            double s = 0.0;
            for (int k = 0; k < m; ++k) s += wi[k] * tmp[k];
            const double u = s * inv;         /* (5.7): u_ij = <w_i, w_j>_D~ / d_j */
            U[(size_t)i * nx + j] = u;
            for (int k = 0; k < m; ++k) wi[k] -= u * wj[k];  /* w_i := w_i - u_ij w_j */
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

/*
 * Full UD step. Inputs: Phi (nx x nx), G (nx x ng) with process noise diag qd (ng) (the caller
 * factors a full Q into G Uq, Dq), measurement rows Hm (nz x nx) with independent variances r (nz)
 * (the caller decorrelates a full R), measurements z (nz). x (nx) holds the prediction on entry
 * and the posterior on exit. work: at least nx*(nx+ng) + 2*(nx+ng) + 3*nx doubles.
 * out: [0..nz) = prior innovation variances (H P~ H^T + r)_ii, [nz] = NIS of the innovation.
 */
void ud_step(int nx, int ng, int nz, double *U, double *D, double *x, const double *Phi,
             const double *G, const double *qd, const double *Hm, const double *r, const double *z,
             double *work, double *out)
{
    const int m = nx + ng;
    double *W = work;
    double *dw = W + (size_t)nx * m;
    double *tmp = dw + m;
    double *f = tmp + m;
    double *v = f + nx;
    double *b = v + nx;
    /* W = [Phi U, G] (5.3), dw = [D, q] (5.4) */
    for (int i = 0; i < nx; ++i) {
        const double *phi = Phi + (size_t)i * nx;
        double *wi = W + (size_t)i * m;
        for (int j = 0; j < nx; ++j) {
            double s = 0.0;
            for (int k = 0; k <= j; ++k) s += phi[k] * U[(size_t)k * nx + j];
            wi[j] = s;
        }
        memcpy(wi + nx, G + (size_t)i * ng, sizeof(double) * (size_t)ng);
    }
    memcpy(dw, D, sizeof(double) * (size_t)nx);
    memcpy(dw + nx, qd, sizeof(double) * (size_t)ng);
    mwgs(nx, m, W, dw, U, D, tmp);            /* (5.5)-(5.7) */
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
}
