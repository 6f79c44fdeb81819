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

#endif /* HMC_INTERNAL_H */
