/*
 * hmc_qp.c -- Goldfarb-Idnani dual active-set QP (see hmc_qp.h). C99, no allocation.
 */
#include "hmc_qp.h"
#include "hmc_internal.h"

#include <math.h>
#include <string.h>

/* A multiplier ratio step counts as blocking only for r_j above this (scaled by |r|). */
#define DUAL_RATIO_TOL 1e-14

int hmc_cholesky_upper(double *A, int n, int lda)
{
    /* right-looking: row j of R, then the trailing rows i > j lose R[j][i] R[j][i..]. Blocked
     * by panels of four rows: a panel row first takes the updates of the panel rows above it,
     * then the rows below the panel take the four updates at once (hmc__axpy4), with the
     * trailing rows loaded and stored once per panel instead of four times. */
    for (int j = 0; j < n;) {
        const int b = n - j >= 4 ? 4 : n - j;
        /* the panel rows unscaled first (u_r = sqrt(d_r) R_r; a later panel row loses
         * (u_s[r] / d_s) u_s), so that the next row waits for one division, not for a square
         * root, a division and the scaling; then the four square roots and scalings, off that
         * chain of dependent steps (1 / sqrt(d) = sqrt(d) / d) */
        double dinv[4];
        for (int r = j; r < j + b; ++r) {
            double *rr = A + (size_t)r * lda;
            for (int s = j; s < r; ++s) {
                const double *rs = A + (size_t)s * lda;
                hmc__axpy(rr + r, -(rs[r] * dinv[s - j]), rs + r, n - r);
            }
            const double d = rr[r];
            if (!(d > 0.0) || !isfinite(d)) return -1;
            dinv[r - j] = 1.0 / d;
        }
        for (int r = j; r < j + b; ++r) {
            double *rr = A + (size_t)r * lda;
            const double rjj = sqrt(rr[r]), inv = rjj * dinv[r - j];
            rr[r] = rjj;
            hmc__scal(rr + r + 1, inv, n - r - 1);
        }
        const double *r0 = A + (size_t)j * lda;
        int i = j + b;
        if (b == 4) {
            /* two trailing rows per pass: row i's diagonal entry alone, then rows i and i + 1
             * over the columns i + 1.. together (hmc__axpy4x2: the same sums) */
            const double *r1 = r0 + lda, *r2 = r1 + lda, *r3 = r2 + lda;
            for (; i + 2 <= n; i += 2) {
                double *ai = A + (size_t)i * lda + i, *ai1 = ai + lda + 1;
                const double a[4] = {-r0[i], -r1[i], -r2[i], -r3[i]};
                const double a1[4] = {-r0[i + 1], -r1[i + 1], -r2[i + 1], -r3[i + 1]};
                ai[0] = (((ai[0] + a[0] * r0[i]) + a[1] * r1[i]) + a[2] * r2[i]) + a[3] * r3[i];
                hmc__axpy4x2(ai + 1, ai1, a, a1, r0 + i + 1, r1 + i + 1, r2 + i + 1, r3 + i + 1, n - i - 1);
            }
        }
        for (; i < n; ++i) {
            double *ai = A + (size_t)i * lda + i;
            if (b == 4) {
                const double a[4] = {-r0[i], -r0[lda + i], -r0[2 * lda + i], -r0[3 * lda + i]};
                hmc__axpy4(ai, a, r0 + i, r0 + lda + i, r0 + 2 * lda + i, r0 + 3 * lda + i, n - i);
            } else {
                for (int s = 0; s < b; ++s) hmc__axpy(ai, -r0[s * lda + i], r0 + s * lda + i, n - i);
            }
        }
        j += b;
    }
    return 0;
}

/* ---- triangular solves with G = blockdiag(R^T R, w I), L = R^T --------------------------- */

/* v := L^{-1} v = R^{-T} v in place on the base part, starting at the first nonzero index. By
 * blocks of four unknowns: the 4 x 4 diagonal block solved, then the rest of v updated by the
 * four rows at once (hmc__axpy4), so that the chain of dependent steps is a quarter as long. */
static void fwd_solve(const hmc_qp_problem *P, double *v, int first)
{
    const int nb = P->nb;
    const size_t ld = (size_t)P->ldr;
    const double *R = P->R;
    int k = first;
    for (; k + 4 <= nb; k += 4) {
        const double *r0 = R + (size_t)k * ld, *r1 = r0 + ld, *r2 = r1 + ld, *r3 = r2 + ld;
        const double x0 = v[k] * (P->rinv ? P->rinv[k] : 1.0 / r0[k]);
        const double x1 = (v[k + 1] - x0 * r0[k + 1]) * (P->rinv ? P->rinv[k + 1] : 1.0 / r1[k + 1]);
        const double x2 = ((v[k + 2] - x0 * r0[k + 2]) - x1 * r1[k + 2]) *
                          (P->rinv ? P->rinv[k + 2] : 1.0 / r2[k + 2]);
        const double x3 = (((v[k + 3] - x0 * r0[k + 3]) - x1 * r1[k + 3]) - x2 * r2[k + 3]) *
                          (P->rinv ? P->rinv[k + 3] : 1.0 / r3[k + 3]);
        v[k] = x0;
        v[k + 1] = x1;
        v[k + 2] = x2;
        v[k + 3] = x3;
        if (x0 != 0.0 || x1 != 0.0 || x2 != 0.0 || x3 != 0.0) {
            const double a[4] = {-x0, -x1, -x2, -x3};
            const int o = k + 4;
            hmc__axpy4(v + o, a, r0 + o, r1 + o, r2 + o, r3 + o, nb - o);
        }
    }
    for (; k < nb; ++k) {
        const double *rk = R + (size_t)k * ld;
        const double xk = v[k] * (P->rinv ? P->rinv[k] : 1.0 / rk[k]);
        v[k] = xk;
        if (xk != 0.0) hmc__axpy(v + k + 1, -xk, rk + k + 1, nb - k - 1);
    }
    const double sw = sqrt(P->slack_w);
    for (int i = nb; i < nb + P->ns; ++i) v[i] /= sw;
}

/* v := L^{-T} v = R^{-1} v in place. By blocks of four unknowns from the bottom: the four rows'
 * products with the solved part at once (hmc__dot4), then the 4 x 4 diagonal block. */
static void bwd_solve(const hmc_qp_problem *P, double *v)
{
    const int nb = P->nb;
    const size_t ld = (size_t)P->ldr;
    const double *R = P->R;
    int i = nb - 1;
    for (; i >= 3; i -= 4) {
        const double *r0 = R + (size_t)(i - 3) * ld, *r1 = r0 + ld, *r2 = r1 + ld, *r3 = r2 + ld;
        double s[4];
        const int o = i + 1;
        hmc__dot4(r0 + o, r1 + o, r2 + o, r3 + o, v + o, nb - o, s);
        const double x3 = (v[i] - s[3]) * (P->rinv ? P->rinv[i] : 1.0 / r3[i]);
        const double x2 = (v[i - 1] - (s[2] + r2[i] * x3)) * (P->rinv ? P->rinv[i - 1] : 1.0 / r2[i - 1]);
        const double x1 = (v[i - 2] - ((s[1] + r1[i] * x3) + r1[i - 1] * x2)) *
                          (P->rinv ? P->rinv[i - 2] : 1.0 / r1[i - 2]);
        const double x0 = (v[i - 3] - (((s[0] + r0[i] * x3) + r0[i - 1] * x2) + r0[i - 2] * x1)) *
                          (P->rinv ? P->rinv[i - 3] : 1.0 / r0[i - 3]);
        v[i] = x3;
        v[i - 1] = x2;
        v[i - 2] = x1;
        v[i - 3] = x0;
    }
    for (; i >= 0; --i) {
        const double *ri = R + (size_t)i * ld;
        v[i] = (v[i] - hmc__dot(ri + i + 1, v + i + 1, nb - i - 1)) * (P->rinv ? P->rinv[i] : 1.0 / ri[i]);
    }
    const double sw = sqrt(P->slack_w);
    for (int i2 = nb; i2 < nb + P->ns; ++i2) v[i2] /= sw;
}

/* ---- constraints ------------------------------------------------------------------------ */

static int nvars(const hmc_qp_problem *P) { return P->nb + P->ns; }

/* Right-hand side b of constraint `code` in the form n^T z >= b. */
static double con_rhs(const hmc_qp_problem *P, int code)
{
    const int k = code >> 1, side = code & 1, nv = nvars(P);
    if (k < nv) return side ? -P->ub[k] : P->lb[k];
    return side ? -P->hi[k - nv] : P->lo[k - nv];
}

/* Is constraint `code` present (finite bound)? */
static int con_exists(const hmc_qp_problem *P, int code)
{
    const int k = code >> 1, nv = nvars(P);
    if (code < 0 || k >= nv + P->m) return 0;
    return isfinite(con_rhs(P, code));
}

/* n^T z for constraint `code`; rowv is a_j^T z_b when known (else NAN to compute it). */
static double con_dot(const hmc_qp_problem *P, int code, const double *z, double rowv)
{
    const int k = code >> 1, side = code & 1, nv = nvars(P);
    if (k < nv) return side ? -z[k] : z[k];
    const int j = k - nv;
    if (isnan(rowv)) rowv = hmc__dot(P->rows[j], z, P->nb);
    double s = side ? -rowv : rowv;
    if (P->row_slack) s += z[P->nb + P->row_slack[j]];
    return s;
}

/* v := L^{-1} n for constraint `code` (full nv vector). */
static void con_solve(const hmc_qp_problem *P, int code, double *v)
{
    const int k = code >> 1, side = code & 1, nv = nvars(P);
    const double sg = side ? -1.0 : 1.0;
    memset(v, 0, sizeof(double) * (size_t)nv);
    if (k < nv) {
        v[k] = sg;
        fwd_solve(P, v, k < P->nb ? k : P->nb);
        return;
    }
    const int j = k - nv;
    const double *a = P->rows[j];
    int first = P->nb;
    for (int i = 0; i < P->nb; ++i) {
        v[i] = sg * a[i];
        if (first == P->nb && a[i] != 0.0) first = i;
    }
    if (P->row_slack) v[P->nb + P->row_slack[j]] = 1.0;
    fwd_solve(P, v, first);
}

/* Columns c = 0..cnt-1 of the row-major nv x cnt matrix X := L^{-1} [n_0 ... n_{cnt-1}] for the
 * constraints codes[0..cnt-1]: con_solve for all of them in one pass over L, with the same
 * operations on every element in the same order (X_i += (-R_ki) X_k instead of
 * v_i += (-x_k) R_ki, an exact reordering of one product; updates by x_k = 0, which con_solve
 * skips, add zeros), so each column equals con_solve's result. */
static void con_solve_batch(const hmc_qp_problem *P, const int *codes, int cnt, double *X)
{
    const int nv = nvars(P), nb = P->nb;
    int first = nb;
    memset(X, 0, sizeof(double) * (size_t)nv * (size_t)cnt);
    for (int c = 0; c < cnt; ++c) {
        const int k = codes[c] >> 1, sg = (codes[c] & 1) ? -1 : 1;
        if (k < nv) {
            X[(size_t)k * cnt + c] = sg;
            if (k < first) first = k;
            continue;
        }
        const int j = k - nv;
        const double *a = P->rows[j];
        for (int i = 0; i < nb; ++i) X[(size_t)i * cnt + c] = sg * a[i];
        for (int i = 0; i < first && i < nb; ++i)
            if (a[i] != 0.0) { first = i; break; }
        if (P->row_slack) X[(size_t)(nb + P->row_slack[j]) * cnt + c] = 1.0;
    }
    /* row i of X takes the updates of the rows k < i in increasing k (the order of con_solve),
     * four at a time (hmc__axpy4), then the division by R_ii */
    const double *R = P->R;
    const size_t ld = (size_t)P->ldr;
    for (int i = first; i < nb; ++i) {
        double *xi = X + (size_t)i * cnt;
        int k = first;
        for (; k + 4 <= i; k += 4) {
            const double a[4] = {-R[k * ld + i], -R[(k + 1) * ld + i], -R[(k + 2) * ld + i],
                                 -R[(k + 3) * ld + i]};
            hmc__axpy4(xi, a, X + (size_t)k * cnt, X + (size_t)(k + 1) * cnt, X + (size_t)(k + 2) * cnt,
                       X + (size_t)(k + 3) * cnt, cnt);
        }
        for (; k < i; ++k) hmc__axpy(xi, -R[k * ld + i], X + (size_t)k * cnt, cnt);
        const double inv = P->rinv ? P->rinv[i] : 1.0 / R[i * ld + i];   /* as fwd_solve */
        hmc__scal(xi, inv, cnt);
    }
    const double sw = sqrt(P->slack_w);
    for (size_t e = (size_t)nb * cnt; e < (size_t)nv * cnt; ++e) X[e] /= sw;
}

/* d = Q1^T v, y = v - Q1 d (classical Gram-Schmidt), repeated once when |y| < |v| / sqrt(2)
 * (the Daniel-Gragg-Kaufman-Stewart criterion: "twice is enough"). Returns |y|^2, and |v|^2
 * in *vv (the callers' dependence test). */
static double project(hmc_qp_work *w, int nv, const double *v, double *vv_out)
{
    const int q = w->q;
    const double vv = hmc__dot(v, v, nv);
    double yy = vv;
    *vv_out = vv;
    memcpy(w->y, v, sizeof(double) * (size_t)nv);
    if (q == 0) return yy;
    for (int pass = 0; pass < 2; ++pass) {
        /* four columns per pass over y (hmc__dot4, hmc__axpy4: the same sums as one at a time);
         * the first pass's coefficients go straight into d, the second's into t, added to d */
        double *t = pass ? w->t : w->d;
        int j = 0;
        for (; j + 4 <= q; j += 4) {
            const double *qj = w->Q + (size_t)j * nv;
            hmc__dot4(qj, qj + nv, qj + 2 * nv, qj + 3 * nv, w->y, nv, t + j);
        }
        for (; j < q; ++j) t[j] = hmc__dot(w->Q + (size_t)j * nv, w->y, nv);
        if (pass)
            for (j = 0; j < q; ++j) w->d[j] += t[j];
        for (j = 0; j + 4 <= q; j += 4) {
            const double *qj = w->Q + (size_t)j * nv;
            const double a[4] = {-t[j], -t[j + 1], -t[j + 2], -t[j + 3]};
            hmc__axpy4(w->y, a, qj, qj + nv, qj + 2 * nv, qj + 3 * nv, nv);
        }
        for (; j < q; ++j) hmc__axpy(w->y, -t[j], w->Q + (size_t)j * nv, nv);
        yy = hmc__dot(w->y, w->y, nv);
        if (2.0 * yy > vv) break;
    }
    return yy;
}

/* r = R^{-1} d (upper triangular back substitution, q x q). */
static void r_solve(const hmc_qp_work *w, int nv, const double *d, double *r)
{
    for (int i = w->q - 1; i >= 0; --i) {
        double s = d[i];
        for (int j = i + 1; j < w->q; ++j) s -= w->R[(size_t)j * nv + i] * r[j];
        r[i] = s / w->R[(size_t)i * nv + i];
    }
}

/* t = R^{-T} b (forward substitution). */
static void rt_solve(const hmc_qp_work *w, int nv, const double *b, double *t)
{
    for (int i = 0; i < w->q; ++i) {
        const double *ri = w->R + (size_t)i * nv;   /* column i */
        double s = b[i];
        for (int j = 0; j < i; ++j) s -= ri[j] * t[j];
        t[i] = s / ri[i];
    }
}

/* Append constraint `code` with projection (w->d, w->y, |y| = ny) and multiplier u. */
static void add_active(hmc_qp_work *w, int nv, int code, double ny, double u)
{
    const int q = w->q;
    double *qc = w->Q + (size_t)q * nv;
    hmc__scal_copy(qc, 1.0 / ny, w->y, nv);
    double *rc = w->R + (size_t)q * nv;
    memcpy(rc, w->d, sizeof(double) * (size_t)q);
    rc[q] = ny;
    w->active[q] = code;
    w->u[q] = u;
    w->state[code >> 1] = (signed char)(1 + (code & 1));
    w->q = q + 1;
}

/* Remove the active constraint at position l, restoring V = Q1 R by Givens rotations. */
static void drop_active(hmc_qp_work *w, int nv, int l)
{
    const int q = w->q;
    w->state[w->active[l] >> 1] = 0;
    for (int j = l; j < q - 1; ++j) {
        memcpy(w->R + (size_t)j * nv, w->R + (size_t)(j + 1) * nv, sizeof(double) * (size_t)(j + 2));
        w->active[j] = w->active[j + 1];
        w->u[j] = w->u[j + 1];
    }
    for (int j = l; j < q - 1; ++j) {
        double a = w->R[(size_t)j * nv + j], b = w->R[(size_t)j * nv + j + 1];
        double h = hypot(a, b);
        double c = h > 0.0 ? a / h : 1.0, s = h > 0.0 ? b / h : 0.0;
        w->R[(size_t)j * nv + j] = h;
        w->R[(size_t)j * nv + j + 1] = 0.0;
        for (int col = j + 1; col < q - 1; ++col) {
            double *rc = w->R + (size_t)col * nv;
            double r1 = rc[j], r2 = rc[j + 1];
            rc[j] = c * r1 + s * r2;
            rc[j + 1] = -s * r1 + c * r2;
        }
        double *qa = w->Q + (size_t)j * nv, *qb = w->Q + (size_t)(j + 1) * nv;
        for (int i = 0; i < nv; ++i) {
            double p1 = qa[i], p2 = qb[i];
            qa[i] = c * p1 + s * p2;
            qb[i] = -s * p1 + c * p2;
        }
    }
    w->q = q - 1;
}

/* Equality-constrained minimiser on the current active set: multipliers into w->u and
 * x = x0 + L^{-T} Q1 R^{-T} (b - N^T x0). */
static void solve_on_active(const hmc_qp_problem *P, hmc_qp_work *w)
{
    const int nv = nvars(P), q = w->q;
    for (int j = 0; j < q; ++j)
        w->v[j] = con_rhs(P, w->active[j]) - con_dot(P, w->active[j], w->x0, NAN);
    rt_solve(w, nv, w->v, w->t);
    r_solve(w, nv, w->t, w->u);
    memset(w->y, 0, sizeof(double) * (size_t)nv);
    for (int j = 0; j < q; ++j) {
        const double *qj = w->Q + (size_t)j * nv;
        hmc__axpy(w->y, w->t[j], qj, nv);
    }
    bwd_solve(P, w->y);
    for (int i = 0; i < nv; ++i) w->x[i] = w->x0[i] + w->y[i];
}

/* One step of iterative refinement of the KKT system on the final active set,
 *   G x + c = N u,  N^T x = b,
 * from the residuals g = G x + c - N u and e = b - N^T x, reusing the factors
 * (L^{-1} N = Q1 R): du = R^{-1} (R^{-T} e + Q1^T L^{-1} g), dx = L^{-T} (Q1 (R du) - L^{-1} g).
 * Large multipliers (the penalty rho of the softened problem) otherwise cost digits in x. */
static void refine(const hmc_qp_problem *P, hmc_qp_work *w)
{
    const int nv = nvars(P), nb = P->nb, q = w->q;
    double *g = w->y, *h = w->z, *tq = w->t, *e = w->d;
    /* g = G x: R^T (R x) on the base part, slack_w x on the slacks */
    for (int i = 0; i < nb; ++i) {
        const double *ri = P->R + (size_t)i * P->ldr;
        h[i] = hmc__dot(ri + i, w->x + i, nb - i);
        g[i] = 0.0;
    }
    for (int k = 0; k < nb; ++k) hmc__axpy(g + k, h[k], P->R + (size_t)k * P->ldr + k, nb - k);
    for (int i = nb; i < nv; ++i) g[i] = P->slack_w * w->x[i];
    for (int i = 0; i < nv; ++i) g[i] += P->c[i];
    for (int j = 0; j < q; ++j) {
        const int code = w->active[j], k = code >> 1, sg = (code & 1) ? -1 : 1;
        if (k < nv) {
            g[k] -= sg * w->u[j];
        } else {
            hmc__axpy(g, -sg * w->u[j], P->rows[k - nv], nb);
            if (P->row_slack) g[nb + P->row_slack[k - nv]] -= w->u[j];
        }
        e[j] = con_rhs(P, code) - con_dot(P, code, w->x, NAN);
    }
    memcpy(h, g, sizeof(double) * (size_t)nv);
    fwd_solve(P, h, 0);                          /* h = L^{-1} g */
    rt_solve(w, nv, e, tq);                      /* tq = R^{-T} e */
    for (int j = 0; j < q; ++j) tq[j] += hmc__dot(w->Q + (size_t)j * nv, h, nv);
    r_solve(w, nv, tq, w->r);                    /* du */
    for (int j = 0; j < q; ++j) w->u[j] += w->r[j];
    for (int i = 0; i < nv; ++i) g[i] = -h[i];
    for (int j = 0; j < q; ++j) hmc__axpy(g, tq[j], w->Q + (size_t)j * nv, nv);
    bwd_solve(P, g);                             /* dx */
    for (int i = 0; i < nv; ++i) w->x[i] += g[i];
}

/* Does the final active set need the refinement step? Always for the softened form (the
 * exact penalty rho makes the multipliers large) and for multipliers above REFINE_U; else only
 * if an active constraint is off its bound by more than REFINE_TOL (1 + |b|): the row values
 * are those of the last most_violated call (at the final x), so the check is free. */
#define REFINE_U 1e3
#define REFINE_TOL 1e-13
static int needs_refine(const hmc_qp_problem *P, const hmc_qp_work *w)
{
    const int nv = nvars(P);
    if (P->ns > 0) return 1;
    for (int j = 0; j < w->q; ++j) {
        const int code = w->active[j], k = code >> 1, side = code & 1;
        if (!(w->u[j] <= REFINE_U)) return 1;
        const double b = con_rhs(P, code);
        const double val = k < nv ? w->x[k] : w->val[k - nv];
        if (!(fabs((side ? -val : val) - b) <= REFINE_TOL * (1.0 + fabs(b)))) return 1;
    }
    return 0;
}

/* Evaluate all constraints not active at w->x; return the code of the most violated one
 * (largest normalised violation) or -1 if none is violated beyond tolerance. */
static int most_violated(const hmc_qp_problem *P, hmc_qp_work *w, double *slack)
{
    const int nv = nvars(P);
    int best = -1;
    double worst = 0.0;
    for (int k = 0; k < nv; ++k) {
        if (w->state[k]) continue;
        for (int side = 0; side < 2; ++side) {
            /* an infinite b never counts (s = +inf, or s = -inf against a threshold of -inf,
             * or nan): no isfinite test needed */
            const double b = side ? -P->ub[k] : P->lb[k];
            const double s = (side ? -w->x[k] : w->x[k]) - b;
            if (s < -HMC_QP_FEAS_TOL * (1.0 + fabs(b)) && s < worst) {
                worst = s;
                best = HMC_QP_CODE(k, side);
                *slack = s;
            }
        }
    }
    if (P->m == 0) return best;
    if (P->rowval) {
        P->rowval(P->ctx, w->x, w->val);
    } else {
        for (int j = 0; j < P->m; ++j) w->val[j] = hmc__dot(P->rows[j], w->x, P->nb);
    }
    for (int j = 0; j < P->m; ++j) {
        if (w->state[nv + j]) continue;
        const double sl = P->row_slack ? w->x[P->nb + P->row_slack[j]] : 0.0;
        for (int side = 0; side < 2; ++side) {
            const double b = side ? -P->hi[j] : P->lo[j];   /* infinite: never counts (above) */
            const double s = (side ? -w->val[j] : w->val[j]) + sl - b;
            if (!(s < -HMC_QP_FEAS_TOL * (1.0 + fabs(b)))) continue;
            /* the norm of the row (with its slack) only for a violated row */
            const double rn2 = P->row_norm ? P->row_norm[j] * P->row_norm[j]
                                           : hmc__dot(P->rows[j], P->rows[j], P->nb);
            const double nrm = sqrt(P->row_slack ? rn2 + 1.0 : rn2);
            if (s / nrm < worst) {
                worst = s / nrm;
                best = HMC_QP_CODE(nv + j, side);
                *slack = s;
            }
        }
    }
    return best;
}

/* Position of the most negative of u[0..q-1] (the first one on ties), or -1 if none is < 0:
 * the multiplier whose constraint leaves the active set first. */
static int most_negative(const double *u, int q)
{
    int l = -1;
    double umin = 0.0;
    for (int a = 0; a < q; ++a)
        if (u[a] < umin) { umin = u[a]; l = a; }
    return l;
}

/* Tolerance of the direct warm start: each warm constraint's L^{-1} n keeps at least this share
 * of its squared norm off the span of the others (the Gram pivot over the diagonal entry), so
 * that the Gram matrix (condition number squared) loses few digits. */
#define DIRECT_PIVOT_TOL 1e-4

/* ---- direct warm start (warm_direct), one phase per helper --------------------------------- */

/* Mark the warm constraints cand[0..cnt-1] active in w->state; 0 if two of them constrain the
 * same variable or row (the classic path skips the duplicate, the direct one cannot). */
static int mark_distinct(hmc_qp_work *w, const int *cand, int cnt)
{
    for (int i = 0; i < cnt; ++i) {
        const int k = cand[i] >> 1;
        const int fresh = !w->state[k];
        w->state[k] = (signed char)(1 + (cand[i] & 1));
        if (!fresh) return 0;
    }
    return 1;
}

/* The upper triangle of the Gram matrix G = V^T V (cnt x cnt, ld cnt) of the columns of V (nv x
 * cnt, row-major, ld cnt): 2 x 4 blocks held in registers over the nv rows (hmc__atb2x4;
 * hmc__atb2x1 at the edge). */
static void gram_upper(const double *V, int nv, int cnt, double *G)
{
    const size_t lv = (size_t)cnt;
    for (int i = 0; i < cnt; i += 2) {
        double *m0 = G + (size_t)i * cnt;
        if (i + 1 == cnt) {                  /* the last column alone: its squared norm */
            double sum = 0.0;
            for (int r = 0; r < nv; ++r) sum += V[(size_t)r * cnt + i] * V[(size_t)r * cnt + i];
            m0[i] = sum;
            break;
        }
        double *m1 = m0 + cnt;
        int j = i;
        for (; j + 4 <= cnt; j += 4) {
            double s0[4], s1[4];
            hmc__atb2x4(V + i, lv, V + j, lv, nv, s0, s1);
            for (int c = 0; c < 4; ++c) m0[j + c] = s0[c];
            for (int c = j > i ? 0 : 1; c < 4; ++c) m1[j + c] = s1[c];
        }
        for (; j < cnt; ++j) {
            double s2[2];
            hmc__atb2x1(V + i, lv, V + j, lv, nv, s2);
            m0[j] = s2[0];
            if (j > i) m1[j] = s2[1];
        }
    }
}

/* The Cholesky factor M (q x q, ld q) of the Gram matrix of the kept constraints keep[0..q-1]
 * (rows and columns of G, ld cnt), with their diagonal entries in dg; 0 if it is not positive
 * definite or a pivot keeps less than DIRECT_PIVOT_TOL of its diagonal entry. */
static int factor_kept_gram(const double *G, int cnt, const int *keep, int q, double *M, double *dg)
{
    for (int a = 0; a < q; ++a) {
        const double *ga = G + (size_t)keep[a] * cnt;
        for (int b2 = a; b2 < q; ++b2) M[(size_t)a * q + b2] = ga[keep[b2]];
        dg[a] = M[(size_t)a * q + a];
    }
    if (hmc_cholesky_upper(M, q, q)) return 0;
    for (int a = 0; a < q; ++a) {
        const double raa = M[(size_t)a * q + a];
        if (!(raa * raa >= DIRECT_PIVOT_TOL * dg[a])) return 0;
    }
    return 1;
}

/* The multipliers u of the kept constraints: M^T M u = e[keep] by R^T t = e, R u = t, the
 * blocked triangular solves of the QP's own factor (fwd_solve, bwd_solve) on a problem whose
 * factor is M, with its 1 / R_aa in rinv. 0 if a multiplier is nan. */
static int solve_kept_gram(const double *M, int q, const double *e, const int *keep, double *rinv, double *u)
{
    for (int a = 0; a < q; ++a) {
        rinv[a] = 1.0 / M[(size_t)a * q + a];
        u[a] = e[keep[a]];
    }
    const hmc_qp_problem Pm = {.nb = q, .R = M, .ldr = q, .rinv = rinv, .slack_w = 1.0};
    fwd_solve(&Pm, u, 0);
    bwd_solve(&Pm, u);
    for (int a = 0; a < q; ++a)
        if (isnan(u[a])) return 0;
    return 1;
}

/* The warm constraints' multipliers, the most negative one dropped and the rest solved again
 * (the Gram matrix of the kept ones factorised anew) until all are >= 0, as on the classic path.
 * keep[0..*q-1] (in w->active) are the kept positions in cand, the multipliers in w->u; 0 if a
 * Gram matrix is unusable (factor_kept_gram, solve_kept_gram). */
static int gram_dual_feasible(hmc_qp_work *w, const int *cand, int cnt, int *q_io)
{
    const double *G = w->Q;
    double *M = w->R, *e = w->v, *u = w->u, *dg = w->z;
    int *keep = w->active, q = *q_io;
    while (q > 0) {
        if (!factor_kept_gram(G, cnt, keep, q, M, dg) || !solve_kept_gram(M, q, e, keep, w->d, u)) return 0;
        const int l = most_negative(u, q);
        if (l < 0) break;
        w->state[cand[keep[l]] >> 1] = 0;                   /* drop it, solve the rest again */
        for (int a = l; a < q - 1; ++a) keep[a] = keep[a + 1];
        --q;
    }
    *q_io = q;
    return 1;
}

/* The end point x = x0 + L^{-T} V u of the kept constraints (u scattered into all cnt columns)
 * as the solution with its active set; 1 if it is the optimum: no constraint violated, no
 * refinement needed (the active constraints hold to REFINE_TOL). */
static int direct_end_point(const hmc_qp_problem *P, hmc_qp_work *w, const int *cand, int cnt, int q)
{
    const int nv = nvars(P);
    double *y = w->y, *uf = w->r;
    int *keep = w->active;
    for (int i = 0; i < cnt; ++i) uf[i] = 0.0;
    for (int a = 0; a < q; ++a) uf[keep[a]] = w->u[a];
    for (int i = 0; i < nv; ++i) y[i] = hmc__dot(w->Vw + (size_t)i * cnt, uf, cnt);
    bwd_solve(P, y);
    for (int i = 0; i < nv; ++i) w->x[i] = w->x0[i] + y[i];
    for (int a = 0; a < q; ++a) w->active[a] = cand[keep[a]];
    w->q = q;
    double sp = 0.0;
    return most_violated(P, w, &sp) < 0 && !needs_refine(P, w);
}

/* Direct warm start for a problem whose factors are not kept (a new Hessian): when the warm
 * constraints cand[0..cnt-1] (V = L^{-1} N in w->Vw, row-major nv x cnt) are distinct and well
 * separated, their equality-constrained minimiser follows from the Cholesky factor of the Gram
 * matrix M = V^T V = N^T G^{-1} N: M u = b - N^T x0, x = x0 + L^{-T} V u (the Schur complement
 * form of solve_on_active, without the Gram-Schmidt factorisation). As on the classic path, the
 * most negative multiplier's constraint is dropped and the rest solved again (the Gram matrix of
 * the kept constraints factorised anew) until all are >= 0. Accepted only where the result is
 * the optimum -- no constraint violated (no iteration), no refinement needed (the active
 * constraints hold to REFINE_TOL, which also bounds the error of the Gram solve) -- and then
 * the solve is OPTIMAL without the Q1, R factors (w->factor_ok = 0). Otherwise returns 0 with
 * the workspace as before (the caller factorises the warm constraints from w->Vw as usual).
 * Workspace: G in w->Q (ld cnt), M in w->R (ld q), the right-hand sides b - N^T x0 in w->v. */
static int warm_direct(const hmc_qp_problem *P, hmc_qp_work *w, const int *cand, int cnt)
{
    const int nv = nvars(P);
    if (cnt > nv) return 0;
    int q = cnt;
    int ok = mark_distinct(w, cand, cnt);
    if (ok) {
        gram_upper(w->Vw, nv, cnt, w->Q);
        for (int i = 0; i < cnt; ++i) {
            w->v[i] = con_rhs(P, cand[i]) - con_dot(P, cand[i], w->x0, NAN);
            w->active[i] = i;
        }
        ok = gram_dual_feasible(w, cand, cnt, &q) && direct_end_point(P, w, cand, cnt, q);
    }
    if (ok) {
        w->factor_ok = 0;
        w->status = HMC_QP_OPTIMAL;
        return 1;
    }
    memset(w->state, 0, (size_t)(nv + P->m));
    w->q = 0;
    memcpy(w->x, w->x0, sizeof(double) * (size_t)nv);
    return 0;
}

/* ---- hmc_qp_solve, one phase per helper ------------------------------------------------------ */

/* The workspace at the start of a solve: no iterations, and either no active constraint or
 * (keep_factor) the last solve's active set marked in w->state. */
static void begin_solve(const hmc_qp_problem *P, hmc_qp_work *w)
{
    w->iterations = 0;
    w->factor_ok = 1;
    memset(w->state, 0, (size_t)(nvars(P) + P->m));
    if (P->keep_factor) {
        for (int j = 0; j < w->q; ++j) w->state[w->active[j] >> 1] = (signed char)(1 + (w->active[j] & 1));
    } else {
        w->q = 0;
    }
}

/* The unconstrained minimiser x0 = -G^{-1} c = -L^{-T} L^{-1} c, also the starting point x. */
static void unconstrained_minimiser(const hmc_qp_problem *P, hmc_qp_work *w)
{
    const int nv = nvars(P);
    for (int i = 0; i < nv; ++i) w->x0[i] = P->c[i];
    fwd_solve(P, w->x0, 0);
    for (int i = 0; i < nv; ++i) w->x0[i] = -w->x0[i];
    bwd_solve(P, w->x0);
    memcpy(w->x, w->x0, sizeof(double) * (size_t)nv);
}

/* Add the warm constraints cand[0..n_cand-1] (V = L^{-1} N in w->Vw) to the Gram-Schmidt
 * factors one by one with multiplier 0, skipping duplicates and dependent ones. */
static void factorise_warm(const hmc_qp_problem *P, hmc_qp_work *w, const int *cand, int n_cand)
{
    const int nv = nvars(P);
    for (int i = 0; i < n_cand; ++i) {
        const int code = cand[i];
        if (w->state[code >> 1] || w->q >= nv) continue;
        for (int e = 0; e < nv; ++e) w->v[e] = w->Vw[(size_t)e * n_cand + i];
        double vv;
        const double ny = sqrt(project(w, nv, w->v, &vv)), nvv = sqrt(vv);
        if (!(ny > HMC_QP_DEP_TOL * nvv)) continue;
        add_active(w, nv, code, ny, 0.0);
    }
}

/* Warm start from the codes warm[0..n_warm-1]: the present ones solved L^{-1} n in batches of at
 * most HMC_QP_MAX_NV (con_solve_batch), then either the direct warm start ends the solve (all
 * codes present, one batch; returns 1) or they are factorised (factorise_warm; returns 0). */
static int warm_start(const hmc_qp_problem *P, hmc_qp_work *w, const int *warm, int n_warm)
{
    for (int i0 = 0; warm && i0 < n_warm;) {
        int cand[HMC_QP_MAX_NV], n_cand = 0;
        for (; i0 < n_warm && n_cand < HMC_QP_MAX_NV; ++i0)
            if (con_exists(P, warm[i0])) cand[n_cand++] = warm[i0];
        if (n_cand > 0) con_solve_batch(P, cand, n_cand, w->Vw);
        const int whole = n_cand > 0 && n_cand == i0 && i0 == n_warm;
        if (P->direct_warm && P->ns == 0 && whole && warm_direct(P, w, cand, n_cand)) return 1;
        factorise_warm(P, w, cand, n_cand);
    }
    return 0;
}

/* Dual feasibility of the starting active set: the minimiser on it (solve_on_active), the most
 * negative multiplier's constraint dropped, until all multipliers are >= 0. */
static void drop_negative_multipliers(const hmc_qp_problem *P, hmc_qp_work *w)
{
    const int nv = nvars(P);
    while (w->q > 0) {
        solve_on_active(P, w);
        const int l = most_negative(w->u, w->q);
        if (l < 0) break;
        drop_active(w, nv, l);
        if (w->q == 0) memcpy(w->x, w->x0, sizeof(double) * (size_t)nv);
    }
}

/* The dual step length t1 = min u_j / r_j over the active constraints with r_j above
 * DUAL_RATIO_TOL max |r| (w->r: the dual step direction), and in *l the blocking one
 * (-1 and +inf if none blocks). */
static double dual_step_length(const hmc_qp_work *w, int *l)
{
    double rmax = 0.0;
    for (int j = 0; j < w->q; ++j) rmax = fmax(rmax, fabs(w->r[j]));
    double t1 = INFINITY;
    *l = -1;
    for (int j = 0; j < w->q; ++j) {
        if (w->r[j] > DUAL_RATIO_TOL * rmax && w->r[j] > 0.0) {
            const double ratio = w->u[j] / w->r[j];
            if (ratio < t1) { t1 = ratio; *l = j; }
        }
    }
    return t1;
}

/* The primal step direction z = L^{-T} y into w->z and the step length t2 >= 0 that makes the
 * violated constraint p hold, with |y|^2 = ny2. */
static double primal_step_length(const hmc_qp_problem *P, hmc_qp_work *w, int p, double ny2)
{
    memcpy(w->z, w->y, sizeof(double) * (size_t)nvars(P));
    bwd_solve(P, w->z);
    const double sp = con_dot(P, p, w->x, NAN) - con_rhs(P, p);
    const double t2 = -sp / ny2;
    return t2 < 0.0 ? 0.0 : t2;
}

/* add_violated's outcome when p joined the active set (else an HMC_QP_* failure status). */
#define P_ADDED (-1)

/* Goldfarb-Idnani steps towards the violated constraint p: full steps make p active (P_ADDED),
 * partial steps drop the blocking constraint and continue, dual-only steps (p dependent on the
 * active set) drop it. HMC_QP_MAXITER beyond max_iter iterations, HMC_QP_INFEASIBLE if no step
 * is finite. */
static int add_violated(const hmc_qp_problem *P, hmc_qp_work *w, int p, int max_iter)
{
    const int nv = nvars(P);
    con_solve(P, p, w->v);
    double up = 0.0;
    for (;;) {
        if (++w->iterations > max_iter) return HMC_QP_MAXITER;
        double vv;
        const double ny2 = project(w, nv, w->v, &vv);
        r_solve(w, nv, w->d, w->r);
        int l;
        const double t1 = dual_step_length(w, &l);
        const int dependent = !(sqrt(ny2) > HMC_QP_DEP_TOL * sqrt(vv));
        const double t2 = dependent ? INFINITY : primal_step_length(P, w, p, ny2);
        const double t = fmin(t1, t2);
        if (!isfinite(t)) return HMC_QP_INFEASIBLE;
        for (int j = 0; j < w->q; ++j) w->u[j] -= t * w->r[j];
        up += t;
        if (dependent) {        /* dual step only */
            drop_active(w, nv, l);
            continue;
        }
        for (int i = 0; i < nv; ++i) w->x[i] += t * w->z[i];
        if (t2 <= t1) {         /* full step: p becomes active */
            add_active(w, nv, p, sqrt(ny2), up);
            return P_ADDED;
        }
        drop_active(w, nv, l);  /* partial step: the blocking constraint leaves */
    }
}

/* The dual iterations from a dual feasible active set: the most violated constraint added
 * (add_violated) until none is violated, then one step of iterative refinement on the final
 * active set where it matters (needs_refine: it removes the rounding accumulated by the steps
 * x += t z, e.g. with the exact penalty rho of the softened problem). Returns the status. */
static int dual_iterations(const hmc_qp_problem *P, hmc_qp_work *w, int max_iter)
{
    for (;;) {
        double sp = 0.0;
        const int p = most_violated(P, w, &sp);
        if (p < 0) {
            if (w->q > 0 && needs_refine(P, w)) refine(P, w);
            return HMC_QP_OPTIMAL;
        }
        const int st = add_violated(P, w, p, max_iter);
        if (st != P_ADDED) return st;
    }
}

int hmc_qp_solve(const hmc_qp_problem *P, hmc_qp_work *w, const int *warm, int n_warm)
{
    const int max_iter = P->max_iter > 0 ? P->max_iter : 10 * (nvars(P) + P->m) + 100;
    begin_solve(P, w);
    unconstrained_minimiser(P, w);
    /* kept factors: the last active set is the start (the warm list is ignored) */
    if (!P->keep_factor && warm_start(P, w, warm, n_warm)) return w->status;
    drop_negative_multipliers(P, w);
    w->status = dual_iterations(P, w, max_iter);
    return w->status;
}
