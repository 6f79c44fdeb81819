/* HMController: variables, the states' start values and the control step on the C core (config.h).
 *
 * SPDX-License-Identifier: BSD-3-Clause
 */
#include <math.h>
#include <string.h>

#include "hm_fmu.h"

#define BIG 1e12 /* largest weight / penalty accepted */

#define P(name, lo, hi, flags) {vr_##name, #name, VT_FLOAT64, VK_PARAM, HM_FIELD(name), 1, lo, hi, flags}
#define IN(name, lo, hi) {vr_##name, #name, VT_FLOAT64, VK_INPUT, HM_FIELD(name), 1, lo, hi, 0}
#define OUT(name, type) {vr_##name, #name, type, VK_OUTPUT, HM_FIELD(name), 1, -INFINITY, INFINITY, 0}
#define ARR(name, kind, lo, hi) {vr_##name, #name, VT_FLOAT64, kind, HM_FIELD(name), HMC_MAX_N, lo, hi, 0}

const HmVar MODEL_VARS[] = {
    {vr_time, "time", VT_FLOAT64, VK_TIME, 0, 1, -INFINITY, INFINITY, 0},
    IN(speed, -1.0, 200.0),
    IN(pred_speed, -1.0, 200.0),
    IN(position, -1e9, 1e9),
    IN(pred_position, -1e9, 1e9),
    IN(u_driver, -1e3, 1e3),
    {vr_driver_active, "driver_active", VT_BOOL, VK_INPUT, HM_FIELD(driver_active), 1, 0, 1, 0},
    {vr_plan_valid, "plan_valid", VT_BOOL, VK_INPUT, HM_FIELD(plan_valid), 1, 0, 1, 0},
    {vr_plan_age, "plan_age", VT_INT32, VK_INPUT, HM_FIELD(plan_age), 1, 0, 1000000, 0},
    {vr_takeover_request, "takeover_request", VT_BOOL, VK_INPUT, HM_FIELD(takeover_request), 1, 0, 1, 0},
    OUT(u, VT_FLOAT64),
    OUT(u_m, VT_FLOAT64),
    OUT(u_h_pred, VT_FLOAT64),
    OUT(u_driver_used, VT_FLOAT64),
    OUT(alpha_h, VT_FLOAT64),
    OUT(gap, VT_FLOAT64),
    OUT(qp_status, VT_ENUM),
    OUT(n_active, VT_INT32),
    P(dt, 1e-6, 10.0, 0),
    {vr_horizon, "horizon", VT_INT32, VK_PARAM, HM_FIELD(horizon), 1, 2, HMC_MAX_HORIZON, 0},
    P(vehicle_length, 0.0, 100.0, 0),
    P(human_q_v, 0.0, BIG, 0),
    P(human_q_g, 0.0, BIG, 0),
    P(human_r, 1e-12, BIG, 0),
    P(human_gap_ref, 0.0, 1e6, 0),
    P(human_q_v_terminal, -1.0, BIG, 0),
    P(human_q_g_terminal, -1.0, BIG, 0),
    P(machine_q_v, 0.0, BIG, 0),
    P(machine_q_g, 0.0, BIG, 0),
    P(machine_r, 1e-12, BIG, 0),
    P(machine_gap_ref, 0.0, 1e6, 0),
    P(machine_q_v_terminal, -1.0, BIG, 0),
    P(machine_q_g_terminal, -1.0, BIG, 0),
    P(machine_headway, 0.0, HMC_MAX_HEADWAY, 0),
    {vr_machine_headway_form, "machine_headway_form", VT_INT32, VK_PARAM, HM_FIELD(machine_headway_form), 1,
     HMC_HEADWAY_PREDICTED, HMC_HEADWAY_FROZEN, 0},
    P(u_min, -INFINITY, 0.0, VF_ALLOW_INF),
    P(u_max, 0.0, INFINITY, VF_ALLOW_INF),
    P(a_min, -INFINITY, 0.0, VF_ALLOW_INF),
    P(a_max, 0.0, INFINITY, VF_ALLOW_INF),
    P(gap_min, -INFINITY, 1e6, VF_ALLOW_INF),
    P(v_min, -INFINITY, 200.0, VF_ALLOW_INF),
    P(v_max, -1.0, INFINITY, VF_ALLOW_INF),
    P(soft_penalty, 1e-12, BIG, 0),
    {vr_schedule, "schedule", VT_ENUM, VK_PARAM, HM_FIELD(schedule), 1, 0, 3, 0},
    {vr_schedule_inner, "schedule_inner", VT_ENUM, VK_PARAM, HM_FIELD(schedule_inner), 1, 0, 2, 0},
    P(alpha_h_const, 0.0, 1.0, 0),
    P(t_takeover, -1e9, 1e9, 0),
    P(ramp_time, 1e-15, 1e9, 0),
    P(ramp_start, 0.0, 1.0, 0),
    P(ramp_end, 0.0, 1.0, 0),
    P(cap, 0.0, 1.0, 0),
    P(gap_threshold, 0.0, 1e6, 0),
    P(release_time, 0.0, 1e9, 0),
    ARR(plan_in, VK_INPUT, -1e3, 1e3),
    ARR(plan_out, VK_OUTPUT, -INFINITY, INFINITY),
    ARR(machine_plan, VK_OUTPUT, -INFINITY, INFINITY),
    ARR(alpha_plan, VK_OUTPUT, -INFINITY, INFINITY),
    ARR(plan_init, VK_PARAM, -1e3, 1e3),
};
const size_t MODEL_NVARS = sizeof MODEL_VARS / sizeof MODEL_VARS[0];

/* Parameters and inputs start at the description's values (MODEL_STARTS); the takeover request
 * is not latched yet. */
void model_start_values(ModelData *d) {
    d->takeover_latched = false;
}

double model_dt(const ModelData *d) { return d->dt; }

static hmc_weights weights(double qv, double qg, double r, double gref, double qvt, double qgt, double h,
                           int form) {
    hmc_weights w;
    w.q_v = qv;
    w.q_g = qg;
    w.r = r;
    w.gap_ref = gref;
    w.q_v_terminal = qvt < 0.0 ? qv : qvt; /* negative: equal to the running weight */
    w.q_g_terminal = qgt < 0.0 ? qg : qgt;
    w.headway = h; /* time-headway gap policy (docs/conventions.md, section 9) */
    w.headway_form = form;
    return w;
}

static void make_config(const ModelData *d, hmc_config *cfg) {
    hmc_config_default(cfg);
    cfg->dt = d->dt;
    cfg->horizon = d->horizon;
    cfg->human = weights(d->human_q_v, d->human_q_g, d->human_r, d->human_gap_ref, d->human_q_v_terminal,
                         d->human_q_g_terminal, 0.0, HMC_HEADWAY_PREDICTED);
    cfg->machine = weights(d->machine_q_v, d->machine_q_g, d->machine_r, d->machine_gap_ref,
                           d->machine_q_v_terminal, d->machine_q_g_terminal, d->machine_headway,
                           d->machine_headway_form);
    cfg->cons.u_min = hm_bound(d->u_min);
    cfg->cons.u_max = hm_bound(d->u_max);
    cfg->cons.a_min = hm_bound(d->a_min);
    cfg->cons.a_max = hm_bound(d->a_max);
    cfg->cons.gap_min = hm_bound(d->gap_min);
    cfg->cons.v_min = hm_bound(d->v_min);
    cfg->cons.v_max = hm_bound(d->v_max);
    cfg->cons.soft_penalty = d->soft_penalty;
    cfg->schedule.kind = d->schedule;
    cfg->schedule.inner_kind = d->schedule_inner;
    cfg->schedule.alpha_h = d->alpha_h_const;
    cfg->schedule.t_takeover = d->t_takeover;
    cfg->schedule.ramp_time = d->ramp_time;
    cfg->schedule.start = d->ramp_start;
    cfg->schedule.end = d->ramp_end;
    cfg->schedule.cap = d->cap;
    cfg->schedule.gap_threshold = d->gap_threshold;
    cfg->schedule.release_time = d->release_time;
}

HmStatus model_check(ModelInstance *comp) {
    hmc_config cfg;
    char msg[HMC_MSG_LEN];
    make_config(&comp->d, &cfg);
    if (hmc_config_check(&cfg, msg, sizeof msg) != HMC_OK) {
        hm_log(comp, HM_ERROR, "logStatusError", "%s", msg);
        return HM_ERROR;
    }
    return HM_OK;
}

static void copy_plan(double *dst, const double *src, int n) {
    int i;
    for (i = 0; i < HMC_MAX_N; i++) dst[i] = i < n ? src[i] : 0.0;
}

void model_initialize(ModelInstance *comp) {
    ModelData *d = &comp->d;
    hmc_config cfg;
    int n = d->horizon - 1;
    make_config(d, &cfg);
    /* an invalid configuration leaves the controller uninitialised; exitInitializationMode
     * refuses it with the message (model_check) */
    hmc_controller_init(&d->ctrl, &cfg, NULL, 0);
    d->takeover_latched = false;
    d->u = d->u_m = d->u_h_pred = d->u_driver_used = 0.0;
    d->alpha_h = 0.0;
    d->gap = d->pred_position - d->position - d->vehicle_length;
    d->qp_status = HMC_STATUS_OPTIMAL;
    d->n_active = 0;
    copy_plan(d->plan_out, d->plan_init, n);
    copy_plan(d->machine_plan, d->plan_init, 0);
    copy_plan(d->alpha_plan, d->plan_init, 0);
}

HmStatus model_outputs(ModelInstance *comp) {
    (void)comp; /* outputs are computed in the step (no direct feedthrough) */
    return HM_OK;
}

/* hm_controller.controller.shift_plan: plan[age .. age + n - 1], the tail held at its last value. */
static void shift_plan(const double *plan, int age, int n, double *out) {
    int i;
    for (i = 0; i < n; i++) out[i] = (age + i < n) ? plan[age + i] : plan[n - 1];
}

HmStatus model_step(ModelInstance *comp) {
    ModelData *d = &comp->d;
    hmc_result *res = &d->res;
    const double t = hm_time_at(comp, comp->nSteps);
    const int n = d->horizon - 1;
    int rc;
    d->gap = d->pred_position - d->position - d->vehicle_length;
    if (d->takeover_request && !d->takeover_latched) {
        if (hmc_controller_set_takeover(&d->ctrl, t) != HMC_OK) {
            hm_log(comp, HM_ERROR, "logStatusError", "takeover request: %s", hmc_last_error(&d->ctrl));
            return HM_ERROR;
        }
        d->takeover_latched = true;
    }
    if (d->plan_valid) shift_plan(d->plan_in, d->plan_age, n, d->preview);
    rc = hmc_step(&d->ctrl, t, d->speed, d->pred_speed, d->gap, d->u_driver, d->driver_active ? 1 : 0,
                  d->plan_valid ? d->preview : NULL, res);
    if (rc != HMC_OK) {
        hm_log(comp, HM_ERROR, "logStatusError", "control step at t = %g s: %s", t, hmc_last_error(&d->ctrl));
        return HM_ERROR;
    }
    d->u = res->u;
    d->u_m = res->u_m;
    d->u_h_pred = res->u_h_pred;
    d->u_driver_used = res->u_driver;
    d->alpha_h = res->alpha_h;
    d->qp_status = res->status;
    d->n_active = res->n_active;
    copy_plan(d->plan_out, res->plan, n);
    copy_plan(d->machine_plan, res->machine_plan, n);
    copy_plan(d->alpha_plan, res->alphas, n);
    return HM_OK;
}
