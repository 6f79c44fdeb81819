/*
 * hmc_internal.h -- helpers shared by the C core's translation units (not public API).
 */
#ifndef HMC_INTERNAL_H
#define HMC_INTERNAL_H

#include <stddef.h>

/* Write msg (printf format) into buf[len] if buf is not NULL; returns `code`. */
int hmc__fail(int code, char *buf, size_t len, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

/* Format x like Python's repr(float) ("1.3", "-1.0", "nan", "inf", "1e+16") into buf[32]. */
const char *hmc__repr(double x, char buf[32]);

/* Check lo (<|<=) x (<|<=) hi and finiteness; on failure write
 * "<name> must lie in [lo, hi], got x" (brackets per openness) and return HMC_ERR_PARAM. */
int hmc__check_range(const char *name, double x, double lo, double hi, int lo_open, int hi_open,
                     char *msg, size_t len);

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

#endif /* HMC_INTERNAL_H */
