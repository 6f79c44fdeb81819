/* NonlinearVehicle: variables, the states' start values and the step (see config.h).
 *
 * SPDX-License-Identifier: BSD-3-Clause
 */
#include <math.h>

#include "hm_fmu.h"

/* Standard gravity [m/s2]. */
#define GRAVITY 9.80665

const HmVar MODEL_VARS[] = {
    {vr_time, "time", VT_FLOAT64, VK_TIME, 0, 1, -INFINITY, INFINITY, 0},
    {vr_accel_request, "accel_request", VT_FLOAT64, VK_INPUT, HM_FIELD(accel_request), 1, -1e3, 1e3, 0},
    {vr_s, "s", VT_FLOAT64, VK_OUTPUT, HM_FIELD(s), 1, -INFINITY, INFINITY, 0},
    {vr_vel, "vel", VT_FLOAT64, VK_OUTPUT, HM_FIELD(vel), 1, -INFINITY, INFINITY, 0},
    {vr_acc_long, "acc_long", VT_FLOAT64, VK_OUTPUT, HM_FIELD(acc_long), 1, -INFINITY, INFINITY, 0},
    {vr_step_size, "step_size", VT_FLOAT64, VK_PARAM, HM_FIELD(step_size), 1, 1e-6, 10.0, 0},
    {vr_s_init, "s_init", VT_FLOAT64, VK_PARAM, HM_FIELD(s_init), 1, -1e9, 1e9, 0},
    {vr_vel_init, "vel_init", VT_FLOAT64, VK_PARAM, HM_FIELD(vel_init), 1, 0.0, 200.0, 0},
    {vr_mass, "mass", VT_FLOAT64, VK_PARAM, HM_FIELD(mass), 1, 1.0, 1e6, 0},
    {vr_cd_area, "cd_area", VT_FLOAT64, VK_PARAM, HM_FIELD(cd_area), 1, 0.0, 100.0, 0},
    {vr_air_density, "air_density", VT_FLOAT64, VK_PARAM, HM_FIELD(air_density), 1, 0.0, 10.0, 0},
    {vr_c_rr, "c_rr", VT_FLOAT64, VK_PARAM, HM_FIELD(c_rr), 1, 0.0, 1.0, 0},
    {vr_tau_pt, "tau_pt", VT_FLOAT64, VK_PARAM, HM_FIELD(tau_pt), 1, 0.0, 100.0, 0},
    {vr_a_brake_max, "a_brake_max", VT_FLOAT64, VK_PARAM, HM_FIELD(a_brake_max), 1, 1e-3, 1e3, 0},
    {vr_a_trac_max, "a_trac_max", VT_FLOAT64, VK_PARAM, HM_FIELD(a_trac_max), 1, 1e-3, 1e3, 0},
    {vr_power_max, "power_max", VT_FLOAT64, VK_PARAM, HM_FIELD(power_max), 1, 1.0, INFINITY, VF_ALLOW_INF},
    {vr_grade, "grade", VT_FLOAT64, VK_PARAM, HM_FIELD(grade), 1, -0.5, 0.5, 0},
};
const size_t MODEL_NVARS = sizeof MODEL_VARS / sizeof MODEL_VARS[0];

/* Parameters and inputs start at the description's values (MODEL_STARTS); the states at the
 * initial state they give. */
void model_start_values(ModelData *d) {
    d->s = d->s_init;
    d->vel = d->vel_init;
    d->acc_long = 0.0;
    d->a_pt = 0.0;
}

double model_dt(const ModelData *d) { return d->step_size; }

HmStatus model_check(ModelInstance *comp) {
    const ModelData *d = &comp->d;
    if (d->tau_pt > 0.0 && d->tau_pt < d->step_size) {
        hm_log(comp, HM_ERROR, "logStatusError",
               "tau_pt must be 0 or >= step_size = %g s (stable forward Euler), got %g", d->step_size, d->tau_pt);
        return HM_ERROR;
    }
    return HM_OK;
}

/* Deceleration of the road loads at speed v [m/s]: drag and rolling resistance while moving, and
 * the grade's share of gravity [m/s2]. */
static double road_load(const ModelData *d, double v) {
    const double theta = atan(d->grade);
    double load = GRAVITY * sin(theta);
    if (v > 0.0) {
        load += 0.5 * d->air_density * d->cd_area * v * v / d->mass + d->c_rr * GRAVITY * cos(theta);
    }
    return load;
}

void model_initialize(ModelInstance *comp) {
    ModelData *d = &comp->d;
    d->s = d->s_init;
    d->vel = d->vel_init;
    /* the powertrain starts holding the speed: its state balances the road load */
    d->a_pt = d->vel > 0.0 ? road_load(d, d->vel) : 0.0;
    d->acc_long = d->a_pt - road_load(d, d->vel);
}

HmStatus model_outputs(ModelInstance *comp) {
    (void)comp; /* outputs are states: no direct feedthrough */
    return HM_OK;
}

HmStatus model_step(ModelInstance *comp) {
    ModelData *d = &comp->d;
    const double h = d->step_size;
    double a_cmd = fmin(fmax(d->accel_request, -d->a_brake_max), d->a_trac_max);
    const double p_max = hm_bound(d->power_max);
    if (isfinite(p_max) && d->vel > 0.0) {
        a_cmd = fmin(a_cmd, p_max / (d->mass * d->vel)); /* traction power limit */
    }
    d->a_pt = d->tau_pt == 0.0 ? a_cmd : d->a_pt + (h / d->tau_pt) * (a_cmd - d->a_pt);
    d->acc_long = d->a_pt - road_load(d, d->vel);
    d->s = d->s + h * d->vel;
    d->vel = fmax(d->vel + h * d->acc_long, 0.0); /* the brakes hold a stopped vehicle */
    if (!(isfinite(d->s) && isfinite(d->vel) && isfinite(d->acc_long))) {
        hm_log(comp, HM_ERROR, "logStatusError", "state is no longer finite (s = %g m, vel = %g m/s)", d->s,
               d->vel);
        return HM_ERROR;
    }
    return HM_OK;
}
