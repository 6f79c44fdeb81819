/* HumanDriver: variables, the states' start values, the MPC human and IDM with reaction delay (config.h).
 *
 * SPDX-License-Identifier: BSD-3-Clause
 */
#include <math.h>
#include <stdio.h>

#include "hm_fmu.h"

/* Smallest gap [m] in the IDM's interaction term (hm_controller.sim.drivers.idm_acceleration). */
#define IDM_GAP_FLOOR 1e-3

const HmVar MODEL_VARS[] = {
    {vr_time, "time", VT_FLOAT64, VK_TIME, 0, 1, -INFINITY, INFINITY, 0},
    {vr_speed, "speed", VT_FLOAT64, VK_INPUT, HM_FIELD(speed), 1, -1.0, 200.0, 0},
    {vr_pred_speed, "pred_speed", VT_FLOAT64, VK_INPUT, HM_FIELD(pred_speed), 1, -1.0, 200.0, 0},
    {vr_position, "position", VT_FLOAT64, VK_INPUT, HM_FIELD(position), 1, -1e9, 1e9, 0},
    {vr_pred_position, "pred_position", VT_FLOAT64, VK_INPUT, HM_FIELD(pred_position), 1, -1e9, 1e9, 0},
    {vr_u, "u", VT_FLOAT64, VK_OUTPUT, HM_FIELD(u), 1, -INFINITY, INFINITY, 0},
    {vr_u_valid, "u_valid", VT_BOOL, VK_OUTPUT, HM_FIELD(u_valid), 1, 0, 1, 0},
    {vr_gap, "gap", VT_FLOAT64, VK_OUTPUT, HM_FIELD(gap), 1, -INFINITY, INFINITY, 0},
    {vr_dt, "dt", VT_FLOAT64, VK_PARAM, HM_FIELD(dt), 1, 1e-6, 10.0, 0},
    {vr_kind, "kind", VT_ENUM, VK_PARAM, HM_FIELD(kind), 1, 0, 1, 0},
    {vr_reaction_delay, "reaction_delay", VT_FLOAT64, VK_PARAM, HM_FIELD(reaction_delay), 1, 0.0, 100.0, 0},
    {vr_vehicle_length, "vehicle_length", VT_FLOAT64, VK_PARAM, HM_FIELD(vehicle_length), 1, 0.0, 100.0, 0},
    {vr_horizon, "horizon", VT_INT32, VK_PARAM, HM_FIELD(horizon), 1, 2, HMC_MAX_HORIZON, 0},
    {vr_human_q_v, "human_q_v", VT_FLOAT64, VK_PARAM, HM_FIELD(human_q_v), 1, 0.0, 1e12, 0},
    {vr_human_q_g, "human_q_g", VT_FLOAT64, VK_PARAM, HM_FIELD(human_q_g), 1, 0.0, 1e12, 0},
    {vr_human_r, "human_r", VT_FLOAT64, VK_PARAM, HM_FIELD(human_r), 1, 1e-12, 1e12, 0},
    {vr_human_gap_ref, "human_gap_ref", VT_FLOAT64, VK_PARAM, HM_FIELD(human_gap_ref), 1, 0.0, 1e6, 0},
    {vr_human_q_v_terminal, "human_q_v_terminal", VT_FLOAT64, VK_PARAM, HM_FIELD(human_q_v_terminal), 1, -1.0, 1e12, 0},
    {vr_human_q_g_terminal, "human_q_g_terminal", VT_FLOAT64, VK_PARAM, HM_FIELD(human_q_g_terminal), 1, -1.0, 1e12, 0},
    {vr_idm_v0, "idm_v0", VT_FLOAT64, VK_PARAM, HM_FIELD(idm_v0), 1, 1e-3, 200.0, 0},
    {vr_idm_T, "idm_T", VT_FLOAT64, VK_PARAM, HM_FIELD(idm_T), 1, 0.0, 100.0, 0},
    {vr_idm_a, "idm_a", VT_FLOAT64, VK_PARAM, HM_FIELD(idm_a), 1, 1e-6, 100.0, 0},
    {vr_idm_b, "idm_b", VT_FLOAT64, VK_PARAM, HM_FIELD(idm_b), 1, 1e-6, 100.0, 0},
    {vr_idm_s0, "idm_s0", VT_FLOAT64, VK_PARAM, HM_FIELD(idm_s0), 1, 0.0, 1e3, 0},
    {vr_idm_delta, "idm_delta", VT_FLOAT64, VK_PARAM, HM_FIELD(idm_delta), 1, 1e-3, 100.0, 0},
    {vr_machine_plan, "machine_plan", VT_FLOAT64, VK_INPUT, HM_FIELD(machine_plan), HMC_MAX_N, -1e3, 1e3, 0},
    {vr_alpha_plan, "alpha_plan", VT_FLOAT64, VK_INPUT, HM_FIELD(alpha_plan), HMC_MAX_N, 0.0, 1.0, 0},
};
const size_t MODEL_NVARS = sizeof MODEL_VARS / sizeof MODEL_VARS[0];


double model_dt(const ModelData *d) { return d->dt; }

static int32_t reaction_steps(const ModelData *d) {
    return (int32_t)nearbyint(d->reaction_delay / d->dt); /* half to even, as Python's round */
}

static double perceived_gap(const ModelData *d) {
    return d->pred_position - d->position - d->vehicle_length;
}

/* Parameters and inputs start at the description's values (MODEL_STARTS); no command yet, the
 * perceived gap of the start positions, an empty perception history. */
void model_start_values(ModelData *d) {
    d->u = 0.0;
    d->u_valid = false;
    d->gap = perceived_gap(d);
    d->r = 0;
}

static hmc_weights weights(const ModelData *d) {
    hmc_weights w;
    w.q_v = d->human_q_v;
    w.q_g = d->human_q_g;
    w.r = d->human_r;
    w.gap_ref = d->human_gap_ref;
    w.q_v_terminal = d->human_q_v_terminal < 0.0 ? d->human_q_v : d->human_q_v_terminal;
    w.q_g_terminal = d->human_q_g_terminal < 0.0 ? d->human_q_g : d->human_q_g_terminal;
    w.headway = 0.0; /* Theorem 1 keeps constant spacing (docs/conventions.md, section 9) */
    w.headway_form = HMC_HEADWAY_PREDICTED;
    return w;
}

HmStatus model_check(ModelInstance *comp) {
    const ModelData *d = &comp->d;
    int32_t r = reaction_steps(d);
    if (r > HD_RING - 2) {
        hm_log(comp, HM_ERROR, "logStatusError",
               "reaction_delay / dt must be at most %d steps, got %d (reaction_delay = %g s, dt = %g s)",
               HD_RING - 2, (int)r, d->reaction_delay, d->dt);
        return HM_ERROR;
    }
    return HM_OK;
}

void model_initialize(ModelInstance *comp) {
    ModelData *d = &comp->d;
    int i;
    d->r = reaction_steps(d);
    if (d->r > HD_RING - 2) d->r = HD_RING - 2; /* refused at exitInitializationMode */
    for (i = 0; i < HD_RING; i++) {
        d->hist_v[i] = d->speed;
        d->hist_vp[i] = d->pred_speed;
        d->hist_gap[i] = perceived_gap(d);
        d->hist_uh[i] = 0.0;
    }
    d->gap = perceived_gap(d);
    d->u = 0.0;
    d->u_valid = false;
}

HmStatus model_outputs(ModelInstance *comp) {
    (void)comp; /* outputs are computed in the step (no direct feedthrough) */
    return HM_OK;
}

/* IDM acceleration [m/s2] (Treiber, Hennecke, Helbing 2000), as hm_controller.sim.drivers. */
static double idm(const ModelData *d, double v, double vp, double gap) {
    double s = fmax(gap, IDM_GAP_FLOOR);
    double s_star = d->idm_s0 + fmax(0.0, v * d->idm_T + v * (v - vp) / (2.0 * sqrt(d->idm_a * d->idm_b)));
    double ratio = s_star / s;
    return d->idm_a * (1.0 - pow(fmax(v, 0.0) / d->idm_v0, d->idm_delta) - ratio * ratio);
}

HmStatus model_step(ModelInstance *comp) {
    ModelData *d = &comp->d;
    const int64_t k = comp->nSteps;
    const int64_t kd = k >= d->r ? k - d->r : 0;
    const int slot = (int)(k % HD_RING);
    char msg[HMC_MSG_LEN];
    d->gap = perceived_gap(d);
    d->hist_v[slot] = d->speed;
    d->hist_vp[slot] = d->pred_speed;
    d->hist_gap[slot] = d->gap;
    if (d->kind == DRIVER_IDM) {
        int j = (int)(kd % HD_RING);
        d->u = idm(d, d->hist_v[j], d->hist_vp[j], d->hist_gap[j]);
        d->u_valid = true;
    } else {
        if (k >= 1) {
            /* the plan announced at step k - 1 answers the state perceived then */
            int p = (int)((k - 1) % HD_RING);
            hmc_weights w = weights(d);
            double uh;
            int rc = hmc_human_first_command(d->dt, d->horizon, &w, d->alpha_plan, d->hist_vp[p] - d->hist_v[p],
                                             d->hist_gap[p], d->machine_plan, d->human_gap_ref, &uh, msg,
                                             sizeof msg);
            if (rc != HMC_OK) {
                hm_log(comp, HM_ERROR, "logStatusError", "human reaction at step %lld: %s", (long long)(k - 1), msg);
                return HM_ERROR;
            }
            d->hist_uh[p] = uh;
        }
        if (d->r == 0 || k == 0) {
            d->u_valid = false; /* u(k) = u_h(k): the controller's own prediction */
            d->u = 0.0;
        } else {
            d->u = d->hist_uh[(int)(kd % HD_RING)];
            d->u_valid = true;
        }
    }
    if (!isfinite(d->u)) {
        hm_log(comp, HM_ERROR, "logStatusError", "driver command is not finite at step %lld", (long long)k);
        return HM_ERROR;
    }
    return HM_OK;
}
