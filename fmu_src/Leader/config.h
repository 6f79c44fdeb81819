/* Leader: the human-driven lead vehicle following a speed profile (docs/simulation_loop.md,
 * step 7): v_0(k) = profile(t_k), a_0(k) = (v_0(k+1) - v_0(k)) / dt, x_0(k+1) = x_0(k) + dt v_0(k).
 * Profiles (hm_controller.sim.leader): 0 constant (Case 1), 1 sinusoid (Case 2; optionally with
 * the lead-in half period v_c - (A/2) sin(2 pi s / T) of SinusoidSpeed), 2 hard brake
 * (Case 3), 3 table (linear interpolation, held beyond the ends).
 *
 * SPDX-License-Identifier: BSD-3-Clause
 */
#ifndef LEADER_CONFIG_H
#define LEADER_CONFIG_H

#include <stdbool.h>
#include <stdint.h>

#define MODEL_IDENTIFIER Leader
#define INSTANTIATION_TOKEN "{3f9a2c71-8e4d-4b06-a5c3-1d7e9b2f6a02}"

/* Largest number of table points. */
#define LEADER_TABLE_MAX 64

#define PROFILE_CONSTANT 0
#define PROFILE_SINUSOID 1
#define PROFILE_HARD_BRAKE 2
#define PROFILE_TABLE 3

typedef enum {
    vr_time = 0,
    vr_x = 1,
    vr_v = 2,
    vr_a = 3,
    vr_dt = 10,
    vr_profile = 11,
    vr_v_c = 12,
    vr_x0 = 13,
    vr_amplitude = 14,
    vr_period = 15,
    vr_t_start = 16,
    vr_n_periods = 17,
    vr_t_brake = 18,
    vr_decel = 19,
    vr_v_end = 20,
    vr_n_table = 21,
    vr_lead_in = 22,
    vr_table_time = 100,  /* FMI 2: 100 .. 163 */
    vr_table_speed = 200  /* FMI 2: 200 .. 263 */
} ValueReference;

typedef struct {
    double x, v, a;          /* outputs: position [m], speed [m/s], acceleration [m/s2] */
    double dt;               /* step [s] */
    int32_t profile;
    double v_c;              /* cruise / initial speed [m/s] */
    double x0;               /* initial position [m] */
    double amplitude, period, t_start, n_periods; /* sinusoid [m/s], [s], [s], [-] */
    double t_brake, decel, v_end;                 /* hard brake [s], [m/s2], [m/s] */
    int32_t n_table;
    bool lead_in;            /* sinusoid preceded by a half period of half amplitude */
    double table_time[LEADER_TABLE_MAX];  /* [s], strictly increasing */
    double table_speed[LEADER_TABLE_MAX]; /* [m/s], >= 0 */
} ModelData;

#endif
