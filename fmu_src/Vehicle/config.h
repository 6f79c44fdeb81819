/* Vehicle: longitudinal dynamics of one vehicle (docs/simulation_loop.md, step 6).
 *
 * First-order actuator lag with acceleration limits, forward Euler, speed clipped at 0, optional
 * aerodynamic drag and rolling resistance (off by default), integrated with n_substeps fixed
 * sub-steps per step dt. With the defaults (n_substeps = 1, no resistance) it reproduces the
 * simulator's vehicle update exactly; tau_a = 0 with infinite limits is the paper's double
 * integrator (Eq. (12)).
 *
 * SPDX-License-Identifier: BSD-3-Clause
 */
#ifndef VEHICLE_CONFIG_H
#define VEHICLE_CONFIG_H

#include <stdbool.h>
#include <stdint.h>

#define MODEL_IDENTIFIER Vehicle
#define INSTANTIATION_TOKEN "{7d0c1f6e-3b8a-4c51-9a2e-6f1d2b4c8e01}"

/* value references, in the order of the model description */
typedef enum {
    vr_time = 0,
    vr_u = 1,
    vr_x = 2,
    vr_v = 3,
    vr_a = 4,
    vr_dt = 10,
    vr_x0 = 11,
    vr_v0 = 12,
    vr_a0 = 13,
    vr_tau_a = 14,
    vr_a_min = 15,
    vr_a_max = 16,
    vr_n_substeps = 17,
    vr_c_drag = 18,
    vr_c_roll = 19
} ValueReference;

typedef struct {
    /* input */
    double u;        /* commanded acceleration [m/s2] */
    /* outputs (states) */
    double x;        /* position [m] */
    double v;        /* speed [m/s] */
    double a;        /* acceleration [m/s2] */
    /* parameters */
    double dt;       /* step [s] */
    double x0, v0, a0;
    double tau_a;    /* actuator time constant [s] */
    double a_min, a_max; /* acceleration limits [m/s2] */
    int32_t n_substeps;
    double c_drag;   /* drag coefficient 0.5 rho cd A / m [1/m] */
    double c_roll;   /* rolling resistance coefficient [-] */
} ModelData;

#endif
