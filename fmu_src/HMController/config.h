/* HMController: the human-machine shared controller of one CAV (hm_controller.SharedController,
 * ported to C in fmu_src/core): Theorem 1 (human reaction function), the condensed game-based
 * MPC of Theorem 2 with the constraints (36)-(37) solved by the core's active-set QP, the
 * authority schedules and the fusion of Eq. (6).
 *
 * One doStep from t_k = t0 + k dt is one control step on the inputs set at t_k
 * (docs/simulation_loop.md steps 1-5); its outputs (fused command, plan to broadcast, ...) are
 * those of step k and are read after the step (no direct feedthrough). The gap is computed from
 * the two positions, gap = pred_position - position - vehicle_length, so that a master needs
 * only direct connections. The predecessor's plan arrives in plan_in with its age in steps
 * (plan_age; aligned as hm_controller.controller.shift_plan) or is absent (plan_valid false).
 *
 * SPDX-License-Identifier: BSD-3-Clause
 */
#ifndef HMCONTROLLER_CONFIG_H
#define HMCONTROLLER_CONFIG_H

#include <stdbool.h>
#include <stdint.h>

#include "hmc_core.h"

#define MODEL_IDENTIFIER HMController
#define INSTANTIATION_TOKEN "{e1a47c93-0b5d-4f28-8c6e-9d3b7a1f2c04}"

typedef enum {
    vr_time = 0,
    /* inputs */
    vr_speed = 1,
    vr_pred_speed = 2,
    vr_position = 3,
    vr_pred_position = 4,
    vr_u_driver = 5,
    vr_driver_active = 6,
    vr_plan_valid = 7,
    vr_plan_age = 8,
    vr_takeover_request = 9,
    /* outputs */
    vr_u = 20,
    vr_u_m = 21,
    vr_u_h_pred = 22,
    vr_u_driver_used = 23,
    vr_alpha_h = 24,
    vr_gap = 25,
    vr_qp_status = 26,
    vr_n_active = 27,
    /* parameters */
    vr_dt = 40,
    vr_horizon = 41,
    vr_vehicle_length = 42,
    vr_human_q_v = 43,
    vr_human_q_g = 44,
    vr_human_r = 45,
    vr_human_gap_ref = 46,
    vr_human_q_v_terminal = 47,
    vr_human_q_g_terminal = 48,
    vr_machine_q_v = 49,
    vr_machine_q_g = 50,
    vr_machine_r = 51,
    vr_machine_gap_ref = 52,
    vr_machine_q_v_terminal = 53,
    vr_machine_q_g_terminal = 54,
    vr_u_min = 55,
    vr_u_max = 56,
    vr_a_min = 57,
    vr_a_max = 58,
    vr_gap_min = 59,
    vr_v_min = 60,
    vr_v_max = 61,
    vr_soft_penalty = 62,
    vr_schedule = 63,
    vr_schedule_inner = 64,
    vr_alpha_h_const = 65,
    vr_t_takeover = 66,
    vr_ramp_time = 67,
    vr_ramp_start = 68,
    vr_ramp_end = 69,
    vr_cap = 70,
    vr_gap_threshold = 71,
    vr_release_time = 72,
    vr_machine_headway = 73,
    vr_machine_headway_form = 74,
    /* arrays (FMI 2: vr .. vr + HMC_MAX_N - 1) */
    vr_plan_in = 1000,
    vr_plan_out = 1100,
    vr_machine_plan = 1200,
    vr_alpha_plan = 1300,
    vr_plan_init = 1400
} ValueReference;

typedef struct {
    /* inputs */
    double speed, pred_speed, position, pred_position, u_driver;
    bool driver_active, plan_valid, takeover_request;
    int32_t plan_age;
    double plan_in[HMC_MAX_N];
    /* outputs */
    double u, u_m, u_h_pred, u_driver_used, alpha_h, gap;
    int32_t qp_status, n_active;
    double plan_out[HMC_MAX_N], machine_plan[HMC_MAX_N], alpha_plan[HMC_MAX_N];
    /* parameters */
    double dt, vehicle_length;
    int32_t horizon, schedule, schedule_inner;
    double human_q_v, human_q_g, human_r, human_gap_ref, human_q_v_terminal, human_q_g_terminal;
    double machine_q_v, machine_q_g, machine_r, machine_gap_ref, machine_q_v_terminal, machine_q_g_terminal;
    double machine_headway;
    int32_t machine_headway_form;
    double u_min, u_max, a_min, a_max, gap_min, v_min, v_max, soft_penalty;
    double alpha_h_const, t_takeover, ramp_time, ramp_start, ramp_end, cap, gap_threshold, release_time;
    double plan_init[HMC_MAX_N];
    /* states */
    bool takeover_latched;
    double preview[HMC_MAX_N];
    hmc_result res;
    hmc_controller ctrl; /* plain data (no pointers): FMU states are copies */
} ModelData;

#endif
