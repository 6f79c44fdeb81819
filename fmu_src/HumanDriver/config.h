/* HumanDriver: the simulated driver of a CAV or of an upstream vehicle (docs/simulation_loop.md,
 * step 3), with a reaction delay of r = round(reaction_delay / dt) steps (half to even, as
 * Python's round):
 *   kind 0, MPC human (the paper's driver, the Stackelberg follower): u(k) = u_h(k - r), the
 *     first command of Theorem 1's reaction function (hmc_human_first_command) on the state
 *     perceived at step k - r and the machine plan and authority sequence the controller
 *     announced at that step (inputs machine_plan, alpha_plan; they arrive one step later, so
 *     r >= 1 is needed for a value; with r = 0, or before any plan arrived, u_valid is false and
 *     the controller uses its own predicted reaction, which is the same number);
 *   kind 1, IDM (Treiber) on the speed, predecessor speed and gap perceived at step k - r.
 * Before step r it acts on step 0. The output after doStep(t_k) is the command for step k,
 * computed from the inputs set at t_k (no direct feedthrough): a master steps the driver before
 * the controller it feeds.
 *
 * SPDX-License-Identifier: BSD-3-Clause
 */
#ifndef HUMANDRIVER_CONFIG_H
#define HUMANDRIVER_CONFIG_H

#include <stdbool.h>
#include <stdint.h>

#include "hmc_core.h"

#define MODEL_IDENTIFIER HumanDriver
#define INSTANTIATION_TOKEN "{b52e8d40-6c1f-4e7a-9d38-2a0f5c7e1b03}"

/* Length of the perception ring buffers: the largest reaction delay is HD_RING - 2 steps. */
#define HD_RING 256

#define DRIVER_MPC 0
#define DRIVER_IDM 1

typedef enum {
    vr_time = 0,
    vr_speed = 1,
    vr_pred_speed = 2,
    vr_position = 3,
    vr_pred_position = 4,
    vr_u = 20,
    vr_u_valid = 21,
    vr_gap = 22,
    vr_dt = 40,
    vr_kind = 41,
    vr_reaction_delay = 42,
    vr_vehicle_length = 43,
    vr_horizon = 44,
    vr_human_q_v = 45,
    vr_human_q_g = 46,
    vr_human_r = 47,
    vr_human_gap_ref = 48,
    vr_human_q_v_terminal = 49,
    vr_human_q_g_terminal = 50,
    vr_idm_v0 = 51,
    vr_idm_T = 52,
    vr_idm_a = 53,
    vr_idm_b = 54,
    vr_idm_s0 = 55,
    vr_idm_delta = 56,
    vr_machine_plan = 1000, /* FMI 2: 1000 .. 1000 + HMC_MAX_N - 1 */
    vr_alpha_plan = 1100    /* FMI 2: 1100 .. 1100 + HMC_MAX_N - 1 */
} ValueReference;

typedef struct {
    /* inputs */
    double speed, pred_speed;       /* [m/s] */
    double position, pred_position; /* [m] */
    double machine_plan[HMC_MAX_N]; /* machine plan U_m announced at the previous step [m/s2] */
    double alpha_plan[HMC_MAX_N];   /* authority sequence announced with it [-] */
    /* outputs */
    double u;                       /* driver command [m/s2] */
    bool u_valid;
    double gap;                     /* gap perceived now [m] */
    /* parameters */
    double dt, reaction_delay, vehicle_length;
    int32_t kind, horizon;
    double human_q_v, human_q_g, human_r, human_gap_ref, human_q_v_terminal, human_q_g_terminal;
    double idm_v0, idm_T, idm_a, idm_b, idm_s0, idm_delta;
    /* states: perceived history and computed reactions, indexed by step modulo HD_RING */
    int32_t r;
    double hist_v[HD_RING], hist_vp[HD_RING], hist_gap[HD_RING];
    double hist_uh[HD_RING];
} ModelData;

#endif
