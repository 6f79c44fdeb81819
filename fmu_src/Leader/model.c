/* Leader: variables, the states' start values, the speed profiles and the step (see config.h).
 *
 * SPDX-License-Identifier: BSD-3-Clause
 */
#include <math.h>

#include "hm_fmu.h"

#define PI 3.14159265358979323846

const HmVar MODEL_VARS[] = {
    {vr_time, "time", VT_FLOAT64, VK_TIME, 0, 1, -INFINITY, INFINITY, 0},
    {vr_x, "x", VT_FLOAT64, VK_OUTPUT, HM_FIELD(x), 1, -INFINITY, INFINITY, 0},
    {vr_v, "v", VT_FLOAT64, VK_OUTPUT, HM_FIELD(v), 1, -INFINITY, INFINITY, 0},
    {vr_a, "a", VT_FLOAT64, VK_OUTPUT, HM_FIELD(a), 1, -INFINITY, INFINITY, 0},
    {vr_dt, "dt", VT_FLOAT64, VK_PARAM, HM_FIELD(dt), 1, 1e-6, 10.0, 0},
    {vr_profile, "profile", VT_ENUM, VK_PARAM, HM_FIELD(profile), 1, 0, 3, 0},
    {vr_v_c, "v_c", VT_FLOAT64, VK_PARAM, HM_FIELD(v_c), 1, 0.0, 200.0, 0},
    {vr_x0, "x0", VT_FLOAT64, VK_PARAM, HM_FIELD(x0), 1, -1e9, 1e9, 0},
    {vr_amplitude, "amplitude", VT_FLOAT64, VK_PARAM, HM_FIELD(amplitude), 1, 0.0, 200.0, 0},
    {vr_period, "period", VT_FLOAT64, VK_PARAM, HM_FIELD(period), 1, 1e-3, 1e6, 0},
    {vr_t_start, "t_start", VT_FLOAT64, VK_PARAM, HM_FIELD(t_start), 1, 0.0, 1e9, 0},
    {vr_n_periods, "n_periods", VT_FLOAT64, VK_PARAM, HM_FIELD(n_periods), 1, 1e-9, INFINITY, VF_ALLOW_INF},
    {vr_t_brake, "t_brake", VT_FLOAT64, VK_PARAM, HM_FIELD(t_brake), 1, 0.0, 1e9, 0},
    {vr_decel, "decel", VT_FLOAT64, VK_PARAM, HM_FIELD(decel), 1, -100.0, -1e-9, 0},
    {vr_v_end, "v_end", VT_FLOAT64, VK_PARAM, HM_FIELD(v_end), 1, 0.0, 200.0, 0},
    {vr_n_table, "n_table", VT_INT32, VK_PARAM, HM_FIELD(n_table), 1, 2, LEADER_TABLE_MAX, 0},
    {vr_lead_in, "lead_in", VT_BOOL, VK_PARAM, HM_FIELD(lead_in), 1, 0, 1, 0},
    {vr_table_time, "table_time", VT_FLOAT64, VK_PARAM, HM_FIELD(table_time), LEADER_TABLE_MAX, -1e9, 1e9, 0},
    {vr_table_speed, "table_speed", VT_FLOAT64, VK_PARAM, HM_FIELD(table_speed), LEADER_TABLE_MAX, 0.0, 200.0, 0},
};
const size_t MODEL_NVARS = sizeof MODEL_VARS / sizeof MODEL_VARS[0];

/* Parameters start at the description's values (MODEL_STARTS); the outputs at the initial
 * position and cruise speed. */
void model_start_values(ModelData *d) {
    d->x = d->x0;
    d->v = d->v_c;
    d->a = 0.0;
}

double model_dt(const ModelData *d) { return d->dt; }

/* Speed [m/s] of the profile at time t [s] (hm_controller.sim.leader's profiles). */
static double speed_at(const ModelData *d, double t) {
    switch (d->profile) {
    case PROFILE_SINUSOID: {
        const double omega = 2.0 * PI / d->period;
        double s = t - d->t_start, out = d->v_c;
        if (d->lead_in) {
            const double half = 0.5 * d->period;
            if (s >= 0.0 && s < half) out = d->v_c - 0.5 * d->amplitude * sin(omega * s);
            s = s - half;
        }
        if (s >= 0.0 && s < hm_bound(d->n_periods) * d->period) return d->v_c + d->amplitude * sin(omega * s);
        return out;
    }
    case PROFILE_HARD_BRAKE:
        return fmax(d->v_c + d->decel * fmax(t - d->t_brake, 0.0), d->v_end);
    case PROFILE_TABLE: {
        int n = d->n_table, i;
        if (t <= d->table_time[0]) return d->table_speed[0];
        if (t >= d->table_time[n - 1]) return d->table_speed[n - 1];
        for (i = 1; i < n - 1 && d->table_time[i] < t; i++) {
        }
        /* table_time[i-1] < t <= table_time[i] */
        return d->table_speed[i - 1] + (d->table_speed[i] - d->table_speed[i - 1]) *
                                           (t - d->table_time[i - 1]) / (d->table_time[i] - d->table_time[i - 1]);
    }
    default:
        return d->v_c;
    }
}

HmStatus model_check(ModelInstance *comp) {
    const ModelData *d = &comp->d;
    int i;
    if (d->profile == PROFILE_SINUSOID && d->amplitude > d->v_c) {
        hm_log(comp, HM_ERROR, "logStatusError", "amplitude must lie in [0, v_c = %g] m/s, got %g", d->v_c,
               d->amplitude);
        return HM_ERROR;
    }
    if (d->profile == PROFILE_HARD_BRAKE && d->v_end > d->v_c) {
        hm_log(comp, HM_ERROR, "logStatusError", "v_end must lie in [0, v_c = %g] m/s, got %g", d->v_c, d->v_end);
        return HM_ERROR;
    }
    if (d->profile == PROFILE_TABLE) {
        for (i = 1; i < d->n_table; i++) {
            if (!(d->table_time[i] > d->table_time[i - 1])) {
                hm_log(comp, HM_ERROR, "logStatusError",
                       "table_time must be strictly increasing, got table_time[%d] = %g after table_time[%d] = %g",
                       i + 1, d->table_time[i], i, d->table_time[i - 1]);
                return HM_ERROR;
            }
        }
    }
    return HM_OK;
}

static void outputs_at(ModelInstance *comp, int64_t k) {
    ModelData *d = &comp->d;
    d->v = speed_at(d, hm_time_at(comp, k));
    d->a = (speed_at(d, hm_time_at(comp, k + 1)) - d->v) / d->dt;
}

void model_initialize(ModelInstance *comp) {
    /* safe for an unsorted table too: speed_at divides only by positive time differences */
    comp->d.x = comp->d.x0;
    outputs_at(comp, 0);
}

HmStatus model_outputs(ModelInstance *comp) {
    (void)comp; /* no inputs */
    return HM_OK;
}

HmStatus model_step(ModelInstance *comp) {
    ModelData *d = &comp->d;
    d->x = d->x + d->dt * d->v;
    outputs_at(comp, comp->nSteps + 1);
    return HM_OK;
}
