/*
 * hmc_schedule.h -- authority schedules of the fusion, Eq. (6): u = alpha_h u_h + alpha_m u_m with
 * alpha_m = 1 - alpha_h (hm_controller/schedules.py: ConstantAuthority, DirectTakeover,
 * LinearGradient, GapAwareAuthority). Public, included by hmc_core.h; depends on nothing of the
 * controller (hmc_core.c uses the schedules, never the other way round). The kinds and the
 * takeover strategies they stand for: docs/conventions.md, section "Authority and fusion".
 */
#ifndef HMC_SCHEDULE_H
#define HMC_SCHEDULE_H

#include <stddef.h>

#include "hmc_error.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Authority schedule kinds (hm_controller.schedules). */
#define HMC_SCHED_CONSTANT 0  /* alpha_h = alpha_h (ConstantAuthority) */
#define HMC_SCHED_DIRECT 1    /* alpha_h = 1 if t >= t_takeover - 1e-12 else 0 (DirectTakeover) */
#define HMC_SCHED_LINEAR 2    /* start -> end linearly over ramp_time from t_takeover (LinearGradient) */
#define HMC_SCHED_GAP_AWARE 3 /* min(inner(t), cap(t)); cap latched released when gap >= gap_threshold,
                                 then rising linearly to 1 over release_time (GapAwareAuthority) */

/* Authority schedule parameters. Fields not used by `kind` are ignored (but must not be NaN
 * when used). For HMC_SCHED_GAP_AWARE the inner schedule is `inner_kind` (one of CONSTANT,
 * DIRECT, LINEAR) with the same alpha_h / t_takeover / ramp_time / start / end fields;
 * hm_controller.schedules.make_schedule("gap-aware", ...) uses inner_kind = HMC_SCHED_DIRECT. */
typedef struct {
    int kind;            /* HMC_SCHED_* */
    int inner_kind;      /* inner schedule of GAP_AWARE: HMC_SCHED_CONSTANT/DIRECT/LINEAR */
    double alpha_h;      /* CONSTANT: human share [-] in [0, 1] */
    double t_takeover;   /* DIRECT, LINEAR: takeover request time [s], finite */
    double ramp_time;    /* LINEAR: ramp duration [s], finite, > 0 */
    double start, end;   /* LINEAR: alpha_h before / after the ramp [-], each in [0, 1] */
    double cap;          /* GAP_AWARE: alpha_h cap before release [-] in [0, 1] */
    double gap_threshold;/* GAP_AWARE: gap that releases the cap [m], finite, >= 0 */
    double release_time; /* GAP_AWARE: time for the cap to rise to 1 after release [s], >= 0 */
} hmc_schedule_config;

/* Schedule with its state (the gap-aware latch). Plain data; copy freely. */
typedef struct {
    hmc_schedule_config cfg;
    int released;        /* GAP_AWARE: 1 once the gap reached gap_threshold */
    double t_release;    /* GAP_AWARE: time of the release [s] (valid if released) */
} hmc_schedule;

/* Check schedule parameters (HMC_ERR_PARAM with a message naming the parameter). */
int hmc_schedule_check(const hmc_schedule_config *cfg, char *msg, size_t len);
/* Initialise a schedule from its parameters (checked; HMC_ERR_PARAM with message). */
int hmc_schedule_init(hmc_schedule *s, const hmc_schedule_config *cfg, char *msg, size_t len);
/* Forget the latch (AuthoritySchedule.reset). */
void hmc_schedule_reset(hmc_schedule *s);
/* Observe the measured gap [m] at time t [s] (AuthoritySchedule.update; latches GAP_AWARE).
 * Returns HMC_ERR_INPUT if t or gap is not finite (state unchanged). */
int hmc_schedule_update(hmc_schedule *s, double t, double gap);
/* alpha_h [-] at time t [s] (AuthoritySchedule.alpha_h); t must be finite (0 if s is NULL). */
double hmc_schedule_alpha(const hmc_schedule *s, double t);
/* alpha_{h,1..n} at times t, t + dt, ..., t + (n-1) dt (AuthoritySchedule.horizon) into
 * alpha[0..n-1] (n values, n >= 1). Returns HMC_OK, HMC_ERR_STATE (NULL) or HMC_ERR_INPUT
 * (t or dt not finite, n < 1, or an alpha_h outside [0, 1]). */
int hmc_schedule_horizon(const hmc_schedule *s, double t, double dt, int n, double *alpha);

#ifdef __cplusplus
}
#endif
#endif /* HMC_SCHEDULE_H */
