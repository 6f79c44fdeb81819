/*
 * hmc_schedule.c -- authority schedules for the fusion of Eq. (6), u = alpha_h u_h + alpha_m u_m,
 * exactly as hm_controller/schedules.py (ConstantAuthority, DirectTakeover, LinearGradient,
 * GapAwareAuthority). alpha_m = 1 - alpha_h always. Depends only on hmc_schedule.h and the
 * message helpers of hmc_internal.h, not on the controller.
 */
#include "hmc_schedule.h"
#include "hmc_internal.h"

#include <math.h>
#include <stdio.h>

/* DirectTakeover's tolerance on the takeover time [s] (TAKEOVER_TOL of schedules.py). */
#define DIRECT_TIME_TOL 1e-12

static int is_base_kind(int k)
{
    return k == HMC_SCHED_CONSTANT || k == HMC_SCHED_DIRECT || k == HMC_SCHED_LINEAR;
}

/* Check the parameters of a base (non gap-aware) schedule of kind `kind`. */
static int check_base(int kind, const hmc_schedule_config *c, char *msg, size_t len)
{
    int rc = HMC_OK;
    switch (kind) {
    case HMC_SCHED_CONSTANT:
        rc = hmc__check_range("schedule.alpha_h", c->alpha_h, 0.0, 1.0, 0, 0, msg, len);
        break;
    case HMC_SCHED_DIRECT:
        rc = hmc__check_range("schedule.t_takeover", c->t_takeover, -INFINITY, INFINITY, 1, 1, msg, len);
        break;
    case HMC_SCHED_LINEAR:
        if ((rc = hmc__check_range("schedule.t_takeover", c->t_takeover, -INFINITY, INFINITY, 1, 1, msg, len)))
            break;
        if ((rc = hmc__check_range("schedule.ramp_time", c->ramp_time, 0.0, INFINITY, 1, 1, msg, len)))
            break;
        if ((rc = hmc__check_range("schedule.start", c->start, 0.0, 1.0, 0, 0, msg, len))) break;
        rc = hmc__check_range("schedule.end", c->end, 0.0, 1.0, 0, 0, msg, len);
        break;
    default:
        rc = HMC_ERR_PARAM;
        break;
    }
    return rc;
}

int hmc_schedule_check(const hmc_schedule_config *c, char *msg, size_t len)
{
    if (!c) return hmc__fail(HMC_ERR_STATE, msg, len, "schedule must not be NULL");
    if (c->kind == HMC_SCHED_GAP_AWARE) {
        if (!is_base_kind(c->inner_kind))
            return hmc__fail(HMC_ERR_PARAM, msg, len,
                             "schedule.inner_kind must be one of 0 (constant), 1 (direct), 2 (linear), got %d",
                             c->inner_kind);
        int rc = check_base(c->inner_kind, c, msg, len);
        if (rc) return rc;
        if ((rc = hmc__check_range("schedule.cap", c->cap, 0.0, 1.0, 0, 0, msg, len))) return rc;
        if ((rc = hmc__check_range("schedule.gap_threshold", c->gap_threshold, 0.0, INFINITY, 0, 1, msg, len)))
            return rc;
        return hmc__check_range("schedule.release_time", c->release_time, 0.0, INFINITY, 0, 1, msg, len);
    }
    if (!is_base_kind(c->kind))
        return hmc__fail(HMC_ERR_PARAM, msg, len,
                         "schedule.kind must be one of 0 (constant), 1 (direct), 2 (linear), 3 (gap-aware), got %d",
                         c->kind);
    return check_base(c->kind, c, msg, len);
}

int hmc_schedule_init(hmc_schedule *s, const hmc_schedule_config *cfg, char *msg, size_t len)
{
    if (!s) return hmc__fail(HMC_ERR_STATE, msg, len, "schedule must not be NULL");
    int rc = hmc_schedule_check(cfg, msg, len);
    if (rc) return rc;
    s->cfg = *cfg;
    hmc_schedule_reset(s);
    return HMC_OK;
}

void hmc_schedule_reset(hmc_schedule *s)
{
    if (!s) return;
    s->released = 0;
    s->t_release = 0.0;
}

int hmc_schedule_update(hmc_schedule *s, double t, double gap)
{
    if (!s) return HMC_ERR_STATE;
    if (!isfinite(t) || !isfinite(gap)) return HMC_ERR_INPUT;
    /* GapAwareAuthority.update: latch the release time when the gap first reaches the threshold */
    if (s->cfg.kind == HMC_SCHED_GAP_AWARE && !s->released && gap >= s->cfg.gap_threshold) {
        s->released = 1;
        s->t_release = t;
    }
    return HMC_OK;
}

/* alpha_h of a base schedule at time t [s]. */
static double base_alpha(int kind, const hmc_schedule_config *c, double t)
{
    switch (kind) {
    case HMC_SCHED_DIRECT:
        return t >= c->t_takeover - DIRECT_TIME_TOL ? 1.0 : 0.0;
    case HMC_SCHED_LINEAR: {
        double sfrac = (t - c->t_takeover) / c->ramp_time;
        /* fmin(fmax(sfrac, 0), 1) (nan: 0) without the two library calls per alpha */
        if (!(sfrac > 0.0)) sfrac = 0.0;
        else if (sfrac > 1.0) sfrac = 1.0;
        return c->start + (c->end - c->start) * sfrac;
    }
    case HMC_SCHED_CONSTANT:
    default:
        return c->alpha_h;
    }
}

double hmc_schedule_alpha(const hmc_schedule *s, double t)
{
    if (!s) return 0.0;
    const hmc_schedule_config *c = &s->cfg;
    if (c->kind != HMC_SCHED_GAP_AWARE) return base_alpha(c->kind, c, t);
    /* GapAwareAuthority.current_cap */
    double cap;
    if (!s->released) cap = c->cap;
    else if (c->release_time == 0.0) cap = 1.0;
    else cap = fmin(1.0, c->cap + (1.0 - c->cap) * fmax(t - s->t_release, 0.0) / c->release_time);
    return fmin(base_alpha(c->inner_kind, c, t), cap);
}

int hmc_schedule_horizon(const hmc_schedule *s, double t, double dt, int n, double *alpha)
{
    if (!s || !alpha) return HMC_ERR_STATE;
    if (!isfinite(t) || !isfinite(dt) || n < 1) return HMC_ERR_INPUT;
    for (int i = 0; i < n; ++i) {
        double a = hmc_schedule_alpha(s, t + (double)i * dt);
        if (!(a >= 0.0 && a <= 1.0)) return HMC_ERR_INPUT;
        alpha[i] = a;
    }
    return HMC_OK;
}
