/* Vehicle: variables, the states' start values and the step (see config.h).
 *
 * SPDX-License-Identifier: BSD-3-Clause
 */
#include <math.h>

#include "hm_fmu.h"

/* Standard gravity [m/s2] for the rolling resistance. */
#define GRAVITY 9.80665

const HmVar MODEL_VARS[] = {
    {vr_time, "time", VT_FLOAT64, VK_TIME, 0, 1, -INFINITY, INFINITY, 0},
    {vr_u, "u", VT_FLOAT64, VK_INPUT, HM_FIELD(u), 1, -1e3, 1e3, 0},
    {vr_x, "x", VT_FLOAT64, VK_OUTPUT, HM_FIELD(x), 1, -INFINITY, INFINITY, 0},
    {vr_v, "v", VT_FLOAT64, VK_OUTPUT, HM_FIELD(v), 1, -INFINITY, INFINITY, 0},
    {vr_a, "a", VT_FLOAT64, VK_OUTPUT, HM_FIELD(a), 1, -INFINITY, INFINITY, 0},
    {vr_dt, "dt", VT_FLOAT64, VK_PARAM, HM_FIELD(dt), 1, 1e-6, 10.0, 0},
    {vr_x0, "x0", VT_FLOAT64, VK_PARAM, HM_FIELD(x0), 1, -1e9, 1e9, 0},
    {vr_v0, "v0", VT_FLOAT64, VK_PARAM, HM_FIELD(v0), 1, 0.0, 200.0, 0},
    {vr_a0, "a0", VT_FLOAT64, VK_PARAM, HM_FIELD(a0), 1, -1e3, 1e3, 0},
    {vr_tau_a, "tau_a", VT_FLOAT64, VK_PARAM, HM_FIELD(tau_a), 1, 0.0, 100.0, 0},
    {vr_a_min, "a_min", VT_FLOAT64, VK_PARAM, HM_FIELD(a_min), 1, -INFINITY, 0.0, VF_ALLOW_INF},
    {vr_a_max, "a_max", VT_FLOAT64, VK_PARAM, HM_FIELD(a_max), 1, 0.0, INFINITY, VF_ALLOW_INF},
    {vr_n_substeps, "n_substeps", VT_INT32, VK_PARAM, HM_FIELD(n_substeps), 1, 1, 10000, 0},
    {vr_c_drag, "c_drag", VT_FLOAT64, VK_PARAM, HM_FIELD(c_drag), 1, 0.0, 1.0, 0},
    {vr_c_roll, "c_roll", VT_FLOAT64, VK_PARAM, HM_FIELD(c_roll), 1, 0.0, 1.0, 0},
};
const size_t MODEL_NVARS = sizeof MODEL_VARS / sizeof MODEL_VARS[0];

/* Parameters and inputs start at the description's values (MODEL_STARTS); the states at the
 * initial state they give. */
void model_start_values(ModelData *d) {
    d->x = d->x0;
    d->v = d->v0;
    d->a = d->a0;
}

double model_dt(const ModelData *d) { return d->dt; }

HmStatus model_check(ModelInstance *comp) {
    const ModelData *d = &comp->d;
    double h = d->dt / d->n_substeps;
    if (d->tau_a > 0.0 && d->tau_a < h) {
        hm_log(comp, HM_ERROR, "logStatusError",
               "tau_a must be 0 or >= dt/n_substeps = %g s (stable forward Euler), got %g", h, d->tau_a);
        return HM_ERROR;
    }
    return HM_OK;
}

void model_initialize(ModelInstance *comp) {
    ModelData *d = &comp->d;
    d->x = d->x0;
    d->v = d->v0;
    d->a = d->a0;
}

HmStatus model_outputs(ModelInstance *comp) {
    (void)comp; /* outputs are states: no direct feedthrough */
    return HM_OK;
}

HmStatus model_step(ModelInstance *comp) {
    ModelData *d = &comp->d;
    const double h = d->dt / d->n_substeps;
    const double uc = fmin(fmax(d->u, hm_bound(d->a_min)), hm_bound(d->a_max));
    int32_t i;
    for (i = 0; i < d->n_substeps; i++) {
        double resist = d->v > 0.0 ? d->c_drag * d->v * d->v + d->c_roll * GRAVITY : 0.0;
        d->a = d->tau_a == 0.0 ? uc : d->a + (h / d->tau_a) * (uc - d->a);
        d->x = d->x + h * d->v;
        d->v = fmax(d->v + h * (d->a - resist), 0.0);
    }
    if (!(isfinite(d->x) && isfinite(d->v) && isfinite(d->a))) {
        hm_log(comp, HM_ERROR, "logStatusError", "state is no longer finite (x = %g m, v = %g m/s)", d->x, d->v);
        return HM_ERROR;
    }
    return HM_OK;
}
