/*
 * bench_core.c -- timing of hmc_step (the HMController FMU's doStep core).
 *
 * Usage: bench_core [horizon] [steps] [scenario]   (scenario: run only the one of that name)
 * Prints, for each scenario, the median / 10th / 90th percentile time of one hmc_step [us], the
 * mean number of active constraints and QP iterations:
 *   new_alpha_active  : linear-gradient takeover (a new alpha sequence every step), predecessor
 *                       braking in the preview, bounds on u_m, fused acceleration, gap and speed
 *                       that bind (target: median <= 10 us at K = 30);
 *   new_alpha_mild    : the same with milder braking (fewer active constraints);
 *   same_alpha_active : the same as new_alpha_active with a constant alpha_h = 0.3 (condensation
 *                       cached);
 *   new_alpha_free    : linear gradient, no constraint active.
 * Build (from fmu_src/): gcc -std=c99 -O2 -Wall -Wextra -Werror -Icore tools/bench_core.c
 *   core/hmc_core.c core/hmc_qp.c core/hmc_schedule.c -lm
 * (or hm_controller.ccore.build.build_core_program("bench_core.c", ...), the project's flags).
 */
#define _POSIX_C_SOURCE 199309L
#include "hmc_core.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static const char *only = NULL;

static double now_us(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e6 + (double)ts.tv_nsec * 1e-3;
}

static int cmp_dbl(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Closed loop of one follower behind a braking-and-recovering predecessor; times each step. */
static int run(const char *name, const hmc_config *cfg, int steps, double brake)
{
    char msg[HMC_MSG_LEN];
    if (only && strcmp(only, name) != 0) return 0;
    hmc_controller *c = hmc_controller_create(cfg, msg, sizeof msg);
    if (!c) {
        fprintf(stderr, "%s: %s\n", name, msg);
        return 1;
    }
    hmc_result *res = malloc(sizeof *res);
    double *times = malloc(sizeof(double) * (size_t)steps);
    if (!res || !times) return 1;
    const int n = cfg->horizon - 1;
    double preview[HMC_MAX_N];
    double v = 20.0, vp = 20.0, gap = cfg->human.gap_ref - 1.0, active = 0.0, iters = 0.0;
    int optimal = 0;
    for (int k = 0; k < steps; ++k) {
        const double t = k * cfg->dt;
        /* predecessor: periodic braking pulses, previewed over the horizon */
        for (int i = 0; i < n; ++i) {
            const double ti = t + i * cfg->dt;
            preview[i] = fmod(ti, 8.0) < 3.0 ? brake : -brake * 0.6;
        }
        const double ap = preview[0];
        const double t0 = now_us();
        int rc = hmc_step(c, t, v, vp, gap, 0.0, 0, preview, res);
        times[k] = now_us() - t0;
        if (rc) {
            fprintf(stderr, "%s: step %d: %s\n", name, k, hmc_last_error(c));
            return 1;
        }
        active += res->n_active;
        iters += res->iterations;
        optimal += res->status == HMC_STATUS_OPTIMAL;
        /* plant: double integrator, Eq. (12) */
        gap += cfg->dt * (vp - v);
        v += cfg->dt * res->u;
        vp += cfg->dt * ap;
        if (v < 0.0) v = 0.0;
        if (vp < 0.0) vp = 0.0;
    }
    qsort(times, (size_t)steps, sizeof(double), cmp_dbl);
    printf("%-18s K=%3d median %7.2f us  p10 %7.2f  p90 %7.2f  active %.2f  iterations %.2f  optimal %d/%d\n",
           name, cfg->horizon, times[steps / 2], times[steps / 10], times[(9 * steps) / 10],
           active / steps, iters / steps, optimal, steps);
    free(times);
    free(res);
    hmc_controller_destroy(c);
    return 0;
}

int main(int argc, char **argv)
{
    const int K = argc > 1 ? atoi(argv[1]) : 30;
    const int steps = argc > 2 ? atoi(argv[2]) : 2000;
    only = argc > 3 ? argv[3] : NULL;
    if (K < 2 || K > HMC_MAX_HORIZON || steps < 10) {
        fprintf(stderr, "usage: bench_core [horizon in 2..%d] [steps >= 10]\n", HMC_MAX_HORIZON);
        return 2;
    }
    hmc_config cfg;
    hmc_config_default(&cfg);
    cfg.horizon = K;
    cfg.cons.u_min = -1.5;
    cfg.cons.u_max = 1.0;
    cfg.cons.a_min = -1.8;
    cfg.cons.a_max = 0.8;
    cfg.cons.gap_min = 17.0;
    cfg.cons.v_min = 0.0;
    cfg.cons.v_max = 21.0;
    int rc = 0;
    cfg.schedule.kind = HMC_SCHED_LINEAR;
    cfg.schedule.t_takeover = 0.0;
    cfg.schedule.ramp_time = 1.0e6;   /* alpha changes every step throughout the run */
    cfg.schedule.start = 0.0;
    cfg.schedule.end = 1.0;
    rc |= run("new_alpha_active", &cfg, steps, -2.5);
    rc |= run("new_alpha_mild", &cfg, steps, -1.6);
    hmc_config same = cfg;
    same.schedule.kind = HMC_SCHED_CONSTANT;
    same.schedule.alpha_h = 0.3;
    rc |= run("same_alpha_active", &same, steps, -2.5);
    hmc_config freec = cfg;
    freec.cons.u_min = freec.cons.a_min = freec.cons.gap_min = freec.cons.v_min = -INFINITY;
    freec.cons.u_max = freec.cons.a_max = freec.cons.v_max = INFINITY;
    rc |= run("new_alpha_free", &freec, steps, -0.5);
    return rc;
}
