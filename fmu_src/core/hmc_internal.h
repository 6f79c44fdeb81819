/*
 * hmc_internal.h -- helpers shared by the C core's translation units (not public API): the
 * error messages ("<name> must lie in [lo, hi], got x", Python's wording) and two vector
 * kernels. Header-only (static inline), so that hmc_core.c, hmc_qp.c and hmc_schedule.c share
 * them without depending on one another.
 */
#ifndef HMC_INTERNAL_H
#define HMC_INTERNAL_H

#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hmc_error.h"

/* Write msg (printf format) into buf[len] if buf is not NULL; returns `code`. */
static inline int hmc__fail(int code, char *buf, size_t len, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

static inline int hmc__fail(int code, char *buf, size_t len, const char *fmt, ...)
{
    if (buf && len > 0) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(buf, len, fmt, ap);
        va_end(ap);
    }
    return code;
}

/* Format x like Python's repr(float) ("1.3", "-1.0", "nan", "inf", "1e+16") into buf[32]. */
static inline const char *hmc__repr(double x, char buf[32])
{
    if (isnan(x)) { snprintf(buf, 32, "nan"); return buf; }
    if (isinf(x)) { snprintf(buf, 32, x > 0 ? "inf" : "-inf"); return buf; }
    /* shortest round-tripping significand, then Python's layout: fixed notation for decimal
     * exponents in [-4, 16), else exponent notation */
    int p = 1;
    for (; p < 17; ++p) {
        snprintf(buf, 32, "%.*e", p - 1, x);
        if (strtod(buf, NULL) == x) break;
    }
    snprintf(buf, 32, "%.*e", p - 1, x);
    const int e10 = atoi(strchr(buf, 'e') + 1);
    if (e10 >= -4 && e10 < 16) {
        const int decimals = p - 1 - e10 > 0 ? p - 1 - e10 : 0;
        snprintf(buf, 32, "%.*f", decimals, x);
        if (!strchr(buf, '.')) {
            size_t l = strlen(buf);
            if (l + 2 < 32) { buf[l] = '.'; buf[l + 1] = '0'; buf[l + 2] = '\0'; }
        }
    }
    return buf;
}

/* Check lo (<|<=) x (<|<=) hi and finiteness; on failure write
 * "<name> must lie in [lo, hi], got x" (brackets per openness) and return HMC_ERR_PARAM. */
static inline int hmc__check_range(const char *name, double x, double lo, double hi, int lo_open,
                                   int hi_open, char *msg, size_t len)
{
    char bx[32], bl[32], bh[32];
    if (!isfinite(x))
        return hmc__fail(HMC_ERR_PARAM, msg, len, "%s must be a finite real number, got %s", name,
                         hmc__repr(x, bx));
    int bad_lo = lo_open ? x <= lo : x < lo;
    int bad_hi = hi_open ? x >= hi : x > hi;
    if (bad_lo || bad_hi)
        return hmc__fail(HMC_ERR_PARAM, msg, len, "%s must lie in %s%s, %s%s, got %s", name,
                         lo_open ? "(" : "[", hmc__repr(lo, bl), hmc__repr(hi, bh), hi_open ? ")" : "]",
                         hmc__repr(x, bx));
    return HMC_OK;
}

/* Dot product with four partial sums (vectorisable without reassociation flags). The
 * summation order is fixed, so results are deterministic. */
static inline double hmc__dot(const double *a, const double *b, int n)
{
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
    int i = 0;
    for (; i + 4 <= n; i += 4) {
        s0 += a[i] * b[i];
        s1 += a[i + 1] * b[i + 1];
        s2 += a[i + 2] * b[i + 2];
        s3 += a[i + 3] * b[i + 3];
    }
    for (; i < n; ++i) s0 += a[i] * b[i];
    return (s0 + s1) + (s2 + s3);
}

/* out[r] = hmc__dot(a_r, b, n) for r = 0..3, bit for bit (the same partial sums), with b loaded
 * once for the four products. */
static inline void hmc__dot4(const double *a0, const double *a1, const double *a2, const double *a3,
                             const double *b, int n, double out[4])
{
    /* sixteen named accumulators (kept in registers; pairs packed by the SLP vectoriser) */
    double s00 = 0.0, s01 = 0.0, s02 = 0.0, s03 = 0.0, s10 = 0.0, s11 = 0.0, s12 = 0.0, s13 = 0.0;
    double s20 = 0.0, s21 = 0.0, s22 = 0.0, s23 = 0.0, s30 = 0.0, s31 = 0.0, s32 = 0.0, s33 = 0.0;
    int i = 0;
    for (; i + 4 <= n; i += 4) {
        const double b0 = b[i], b1 = b[i + 1], b2 = b[i + 2], b3 = b[i + 3];
        s00 += a0[i] * b0;
        s01 += a0[i + 1] * b1;
        s02 += a0[i + 2] * b2;
        s03 += a0[i + 3] * b3;
        s10 += a1[i] * b0;
        s11 += a1[i + 1] * b1;
        s12 += a1[i + 2] * b2;
        s13 += a1[i + 3] * b3;
        s20 += a2[i] * b0;
        s21 += a2[i + 1] * b1;
        s22 += a2[i + 2] * b2;
        s23 += a2[i + 3] * b3;
        s30 += a3[i] * b0;
        s31 += a3[i + 1] * b1;
        s32 += a3[i + 2] * b2;
        s33 += a3[i + 3] * b3;
    }
    for (; i < n; ++i) {
        s00 += a0[i] * b[i];
        s10 += a1[i] * b[i];
        s20 += a2[i] * b[i];
        s30 += a3[i] * b[i];
    }
    out[0] = (s00 + s01) + (s02 + s03);
    out[1] = (s10 + s11) + (s12 + s13);
    out[2] = (s20 + s21) + (s22 + s23);
    out[3] = (s30 + s31) + (s32 + s33);
}

/* y += a x, unrolled by four (vectorised by the SLP pass at -O2). */
static inline void hmc__axpy(double *y, double a, const double *x, int n)
{
    int i = 0;
    for (; i + 4 <= n; i += 4) {
        y[i] += a * x[i];
        y[i + 1] += a * x[i + 1];
        y[i + 2] += a * x[i + 2];
        y[i + 3] += a * x[i + 3];
    }
    for (; i < n; ++i) y[i] += a * x[i];
}

/* y = a x (y and x do not overlap), unrolled by two (vectorised by the SLP pass at -O2). */
static inline void hmc__scal_copy(double *restrict y, double a, const double *restrict x, int n)
{
    int i = 0;
    for (; i + 2 <= n; i += 2) {
        y[i] = a * x[i];
        y[i + 1] = a * x[i + 1];
    }
    if (i < n) y[i] = a * x[i];
}

/* y = a y in place, unrolled by two (vectorised by the SLP pass at -O2). */
static inline void hmc__scal(double *y, double a, int n)
{
    int i = 0;
    for (; i + 2 <= n; i += 2) {
        y[i] *= a;
        y[i + 1] *= a;
    }
    if (i < n) y[i] *= a;
}

/* y += a0 x0 + a1 x1 + a2 x2 + a3 x3, evaluated per element as (((y + a0 x0) + a1 x1) + a2 x2)
 * + a3 x3: bit for bit four hmc__axpy calls in that order, with y loaded and stored once
 * instead of four times (the register blocking of the rank-k updates of a Cholesky
 * factorisation or a matrix product). */
static inline void hmc__axpy4(double *restrict y, const double a[4], const double *restrict x0,
                              const double *restrict x1, const double *restrict x2,
                              const double *restrict x3, int n)
{
    const double a0 = a[0], a1 = a[1], a2 = a[2], a3 = a[3];
    int i = 0;
    for (; i + 2 <= n; i += 2) {
        y[i] = (((y[i] + a0 * x0[i]) + a1 * x1[i]) + a2 * x2[i]) + a3 * x3[i];
        y[i + 1] = (((y[i + 1] + a0 * x0[i + 1]) + a1 * x1[i + 1]) + a2 * x2[i + 1]) + a3 * x3[i + 1];
    }
    for (; i < n; ++i) y[i] = (((y[i] + a0 * x0[i]) + a1 * x1[i]) + a2 * x2[i]) + a3 * x3[i];
}

/* hmc__axpy4 on two rows y (coefficients a) and z (coefficients b) over the same x0..x3: each
 * row bit for bit as hmc__axpy4 alone, with the x loaded once for both rows (the register
 * blocking of two trailing rows of a factorisation or a triangular solve). */
static inline void hmc__axpy4x2(double *restrict y, double *restrict z, const double a[4],
                                const double b[4], const double *restrict x0,
                                const double *restrict x1, const double *restrict x2,
                                const double *restrict x3, int n)
{
    const double a0 = a[0], a1 = a[1], a2 = a[2], a3 = a[3];
    const double b0 = b[0], b1 = b[1], b2 = b[2], b3 = b[3];
    int i = 0;
    for (; i + 2 <= n; i += 2) {
        const double p0 = x0[i], p1 = x1[i], p2 = x2[i], p3 = x3[i];
        const double q0 = x0[i + 1], q1 = x1[i + 1], q2 = x2[i + 1], q3 = x3[i + 1];
        y[i] = (((y[i] + a0 * p0) + a1 * p1) + a2 * p2) + a3 * p3;
        y[i + 1] = (((y[i + 1] + a0 * q0) + a1 * q1) + a2 * q2) + a3 * q3;
        z[i] = (((z[i] + b0 * p0) + b1 * p1) + b2 * p2) + b3 * p3;
        z[i + 1] = (((z[i + 1] + b0 * q0) + b1 * q1) + b2 * q2) + b3 * q3;
    }
    if (i < n) {
        y[i] = (((y[i] + a0 * x0[i]) + a1 * x1[i]) + a2 * x2[i]) + a3 * x3[i];
        z[i] = (((z[i] + b0 * x0[i]) + b1 * x1[i]) + b2 * x2[i]) + b3 * x3[i];
    }
}

/* The 2 x 4 block of A^T B for the columns m, m + 1 of A and k..k + 3 of B (row-major, leading
 * dimensions lda, ldb; a = &A[0][m], b = &B[0][k]) over the rows i < ni:
 * out0[c] = sum_i A[i][m] B[i][k + c], out1[c] = sum_i A[i][m + 1] B[i][k + c], in increasing i.
 * The eight sums stay in registers over the whole loop (packed in pairs by the SLP vectoriser):
 * the micro-kernel of the Hessian product and of the left-looking Cholesky factorisation. */
static inline void hmc__atb2x4(const double *a, size_t lda, const double *b, size_t ldb, int ni,
                               double out0[4], double out1[4])
{
    double s00 = 0.0, s01 = 0.0, s02 = 0.0, s03 = 0.0, s10 = 0.0, s11 = 0.0, s12 = 0.0, s13 = 0.0;
    for (int i = 0; i < ni; ++i) {
        const double *ai = a + (size_t)i * lda, *bi = b + (size_t)i * ldb;
        const double a0 = ai[0], a1 = ai[1], b0 = bi[0], b1 = bi[1], b2 = bi[2], b3 = bi[3];
        s00 += a0 * b0;
        s01 += a0 * b1;
        s02 += a0 * b2;
        s03 += a0 * b3;
        s10 += a1 * b0;
        s11 += a1 * b1;
        s12 += a1 * b2;
        s13 += a1 * b3;
    }
    out0[0] = s00;
    out0[1] = s01;
    out0[2] = s02;
    out0[3] = s03;
    out1[0] = s10;
    out1[1] = s11;
    out1[2] = s12;
    out1[3] = s13;
}

/* As hmc__atb2x4 for one column k of B (the edge of a block row): out[r] = sum_{i < ni}
 * A[i][m + r] B[i][k], r = 0, 1. */
static inline void hmc__atb2x1(const double *a, size_t lda, const double *b, size_t ldb, int ni,
                               double out[2])
{
    double s0 = 0.0, s1 = 0.0;
    for (int i = 0; i < ni; ++i) {
        const double bi = b[(size_t)i * ldb];
        s0 += a[(size_t)i * lda] * bi;
        s1 += a[(size_t)i * lda + 1] * bi;
    }
    out[0] = s0;
    out[1] = s1;
}

#endif /* HMC_INTERNAL_H */
