/* NonlinearVehicle: an example of a user's own vehicle model, with its own variable names.
 *
 * A nonlinear longitudinal vehicle: powertrain/brake lag of the requested acceleration, traction
 * (acceleration and power) and brake limits, aerodynamic drag, rolling resistance and a road
 * grade, integrated by forward Euler with the fixed internal step step_size. It is not one of the
 * four FMUs of the platoon: hmcacc drives it as a foreign vehicle through a variable map
 * (hm_controller.fmu.foreign; examples/nonlinear_vehicle.toml), and the vehicle-mismatch study
 * (hm_controller.fmu.mismatch) runs it. With no resistance, no grade, no power limit and
 * step_size equal to the controller's step it is the simulator's vehicle update
 * (docs/simulation_loop.md, step 6).
 *
 * SPDX-License-Identifier: BSD-3-Clause
 */
#ifndef NONLINEAR_VEHICLE_CONFIG_H
#define NONLINEAR_VEHICLE_CONFIG_H

#include <stdbool.h>
#include <stdint.h>

#define MODEL_IDENTIFIER NonlinearVehicle
#define INSTANTIATION_TOKEN "{3f6b2a91-8c4d-4e7a-b1f0-5d9e2c7a4b63}"

/* value references, in the order of the model description */
typedef enum {
    vr_time = 0,
    vr_accel_request = 1,
    vr_s = 2,
    vr_vel = 3,
    vr_acc_long = 4,
    vr_step_size = 10,
    vr_s_init = 11,
    vr_vel_init = 12,
    vr_mass = 13,
    vr_cd_area = 14,
    vr_air_density = 15,
    vr_c_rr = 16,
    vr_tau_pt = 17,
    vr_a_brake_max = 18,
    vr_a_trac_max = 19,
    vr_power_max = 20,
    vr_grade = 21
} ValueReference;

typedef struct {
    /* input */
    double accel_request; /* requested acceleration [m/s2] */
    /* outputs (states) */
    double s;             /* travelled distance [m] */
    double vel;           /* speed [m/s] */
    double acc_long;      /* longitudinal acceleration [m/s2] (net of resistances) */
    double a_pt;          /* powertrain/brake acceleration state [m/s2] (local) */
    /* parameters */
    double step_size;     /* internal step [s] */
    double s_init, vel_init;
    double mass;          /* [kg] */
    double cd_area;       /* drag coefficient times frontal area [m2] */
    double air_density;   /* [kg/m3] */
    double c_rr;          /* rolling resistance coefficient [-] */
    double tau_pt;        /* powertrain/brake time constant [s] */
    double a_brake_max;   /* largest braking deceleration [m/s2] (> 0) */
    double a_trac_max;    /* largest traction acceleration [m/s2] (> 0) */
    double power_max;     /* largest traction power [W] (1e9 or above: none) */
    double grade;         /* road grade rise/run [-] (0.04: 4 % uphill) */
} ModelData;

#endif
