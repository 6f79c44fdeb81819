/*
 * fuzz_core.c -- random-input and random-call-sequence driver for the C core, meant to run
 * under -fsanitize=address,undefined and under valgrind.
 *
 * Usage: fuzz_core [iterations] [seed]
 * Each iteration draws a configuration (valid or with one parameter broken: NaN, inf, out of
 * range), creates a controller, and performs a random sequence of calls (step, step with an
 * explicit alpha, reset, copy, set_takeover, active names, the human functions) with inputs that
 * are normal, extreme (1e300), NaN or infinite. It checks the contract: an error code comes with
 * a non-empty message; HMC_OK results are finite; statuses and counts are in range; a result
 * that is OPTIMAL violates nothing, one that is UNENFORCEABLE violates something.
 * Exit code: number of contract violations (0 = clean). Prints a summary line.
 * Build: hm_controller.ccore.build.build_core_program("fuzz_core.c", ...) (the core's sources and
 * flags, -I../core), with the sanitizer flags of hm_controller.ccore.build.SANITIZE_FLAGS.
 */
#include "hmc_core.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static uint64_t rng_state = 88172645463325252ull;

static uint64_t next_u64(void)   /* xorshift64* */
{
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return rng_state * 2685821657736338717ull;
}

static double unif(double lo, double hi) { return lo + (hi - lo) * (double)(next_u64() >> 11) * 0x1.0p-53; }
static int pick(int n) { return (int)(next_u64() % (uint64_t)n); }

/* A value that is usually ordinary, sometimes extreme or not finite. */
static double wild(double lo, double hi)
{
    switch (pick(40)) {
    case 0: return NAN;
    case 1: return INFINITY;
    case 2: return -INFINITY;
    case 3: return 1e300;
    case 4: return -1e300;
    case 5: return 0.0;
    default: return unif(lo, hi);
    }
}

static int violations = 0;
static void fail(const char *what, int it)
{
    violations++;
    if (violations < 20) fprintf(stderr, "contract violation at iteration %d: %s\n", it, what);
}

static int finite_arr(const double *a, int n)
{
    for (int i = 0; i < n; ++i)
        if (!isfinite(a[i])) return 0;
    return 1;
}

static void random_config(hmc_config *c)
{
    hmc_config_default(c);
    c->dt = unif(0.02, 0.3);
    c->horizon = pick(4) == 0 ? 2 + pick(3) : 2 + pick(60);
    hmc_weights *w[2] = {&c->human, &c->machine};
    for (int i = 0; i < 2; ++i) {
        w[i]->q_v = unif(0, 3);
        w[i]->q_g = unif(0, 1);
        w[i]->r = unif(0.1, 3);
        w[i]->gap_ref = unif(5, 40);
        w[i]->q_v_terminal = unif(0, 5);
        w[i]->q_g_terminal = unif(0, 2);
    }
    c->machine.headway = pick(2) ? unif(0, 2) : 0.0;   /* time-headway gap policy, either form */
    c->machine.headway_form = pick(2) ? HMC_HEADWAY_FROZEN : HMC_HEADWAY_PREDICTED;
    if (pick(2)) {
        c->cons.u_min = -unif(0, 5);
        c->cons.u_max = unif(0, 3);
        c->cons.a_min = pick(2) ? -unif(0, 5) : -INFINITY;
        c->cons.a_max = pick(2) ? unif(0, 3) : INFINITY;
        c->cons.gap_min = pick(2) ? unif(0, 30) : -INFINITY;
        c->cons.v_min = pick(2) ? unif(0, 10) : -INFINITY;
        c->cons.v_max = pick(2) ? unif(15, 40) : INFINITY;
        c->cons.soft_penalty = unif(1, 1e5);
    }
    c->schedule.kind = pick(4);
    c->schedule.inner_kind = pick(3);
    c->schedule.alpha_h = unif(0, 1);
    c->schedule.t_takeover = unif(-1, 5);
    c->schedule.ramp_time = unif(0.1, 10);
    c->schedule.start = unif(0, 1);
    c->schedule.end = unif(0, 1);
    c->schedule.cap = unif(0, 1);
    c->schedule.gap_threshold = unif(0, 40);
    c->schedule.release_time = pick(3) ? unif(0, 5) : 0.0;
    if (pick(8) == 0) c->qp_max_iter = 1 + pick(4);   /* forces softened / fallback paths */
    if (pick(4) == 0) {   /* break one parameter */
        double *fields[] = {&c->dt, &c->human.q_v, &c->human.r, &c->machine.q_g, &c->machine.gap_ref,
                            &c->cons.u_min, &c->cons.a_max, &c->cons.soft_penalty, &c->schedule.alpha_h,
                            &c->schedule.ramp_time, &c->schedule.cap, &c->human.q_g_terminal,
                            &c->cons.gap_min, &c->cons.v_min, &c->cons.v_max};
        const int nf = (int)(sizeof fields / sizeof fields[0]);
        const double bad[] = {NAN, INFINITY, -INFINITY, -1.0, 2.0, 1e300, 0.0};
        *fields[pick(nf)] = bad[pick(7)];
        if (pick(5) == 0) c->horizon = pick(2) ? -3 + pick(5) : HMC_MAX_HORIZON + 1 + pick(5);
        if (pick(8) == 0) c->schedule.kind = 7;
        if (pick(8) == 0) c->qp_max_iter = -1 - pick(3);
    }
}

int main(int argc, char **argv)
{
    const int iterations = argc > 1 ? atoi(argv[1]) : 2000;
    if (argc > 2) rng_state ^= (uint64_t)strtoull(argv[2], NULL, 10) * 0x9E3779B97F4A7C15ull;
    hmc_result *res = malloc(sizeof *res);
    hmc_controller *spare = malloc(sizeof *spare);
    if (!res || !spare) return 1;
    long calls = 0, ok = 0, errors = 0, softened = 0, fallback = 0, unenforceable = 0, bad_cfg = 0;
    char msg[HMC_MSG_LEN];
    for (int it = 0; it < iterations; ++it) {
        hmc_config cfg;
        random_config(&cfg);
        msg[0] = '\0';
        hmc_controller *c = hmc_controller_create(&cfg, msg, sizeof msg);
        calls++;
        if (!c) {
            bad_cfg++;
            if (hmc_config_check(&cfg, NULL, 0) == HMC_OK) fail("create failed on a valid config", it);
            if (msg[0] == '\0') fail("create failed without a message", it);
            continue;
        }
        if (hmc_config_check(&cfg, msg, sizeof msg) != HMC_OK) fail("created from an invalid config", it);
        const int n = cfg.horizon - 1;
        double preview[HMC_MAX_N], alpha[HMC_MAX_N], U[HMC_MAX_N], Uh[HMC_MAX_N], X[2 * HMC_MAX_HORIZON];
        double v = unif(0, 30), vp = v + unif(-3, 3), gap = unif(2, 40);
        const int nsteps = 1 + pick(12);
        for (int s = 0; s < nsteps; ++s) {
            const double t = s * cfg.dt;
            /* fill whole arrays: the human functions are also called with a wrong horizon */
            for (int i = 0; i < HMC_MAX_N; ++i) preview[i] = pick(50) ? unif(-8, 3) : wild(-8, 3);
            for (int i = 0; i < HMC_MAX_N; ++i) alpha[i] = pick(60) ? unif(0, 1) : wild(-0.5, 1.5);
            if (pick(4) == 0)   /* the machine without authority over part of the horizon */
                for (int i = pick(HMC_MAX_N); i < HMC_MAX_N; ++i) alpha[i] = 1.0;
            const int action = pick(10);
            int rc = HMC_OK;
            calls++;
            if (action <= 5) {
                rc = hmc_step(c, pick(30) ? t : wild(0, 10), pick(30) ? v : wild(0, 30), pick(30) ? vp : wild(0, 30),
                              pick(30) ? gap : wild(0, 40), wild(-3, 3), pick(2), pick(3) ? preview : NULL, res);
            } else if (action == 6) {
                rc = hmc_step_alpha(c, t, v, vp, gap, 0.0, 0, preview, alpha, res);
            } else if (action == 7) {
                hmc_controller_copy(spare, c);
                hmc_controller_reset(c);
                hmc_controller_copy(c, spare);
                rc = hmc_controller_set_takeover(c, wild(0, 5));
                if (rc) {
                    errors++;
                    if (hmc_last_error(c)[0] == '\0') fail("set_takeover error without message", it);
                }
                continue;
            } else if (action == 8) {
                for (int i = 0; i < HMC_MAX_N; ++i) U[i] = pick(40) ? unif(-4, 2) : wild(-4, 2);
                hmc_weights w = cfg.human;
                if (pick(6) == 0) w.r = wild(-1, 1);
                double u1 = NAN;
                msg[0] = '\0';
                rc = hmc_human_first_command(cfg.dt, pick(20) ? cfg.horizon : pick(HMC_MAX_HORIZON + 50) - 50, &w, alpha,
                                             wild(-3, 3), wild(0, 40), U, wild(0, 40), &u1, msg, sizeof msg);
                if (rc == HMC_OK && !isfinite(u1)) fail("human first command not finite", it);
                if (rc != HMC_OK && msg[0] == '\0') fail("human error without message", it);
                rc = hmc_human_rollout(cfg.dt, cfg.horizon, &w, alpha, 0.5, gap, U, 20.0, pick(2) ? preview : NULL,
                                       Uh, X, msg, sizeof msg);
                if (rc == HMC_OK && (!finite_arr(Uh, n) || !finite_arr(X, 2 * cfg.horizon)))
                    fail("human rollout not finite", it);
                rc == HMC_OK ? ok++ : errors++;
                continue;
            } else {
                char name[40];
                const int na = hmc_active_count(c);
                for (int i = -1; i <= na; ++i) hmc_active_name(c, i, name, sizeof name);
                continue;
            }
            if (rc == HMC_OK) {
                ok++;
                if (!isfinite(res->u) || !isfinite(res->u_m) || !isfinite(res->u_h_pred) ||
                    !finite_arr(res->plan, n) || !finite_arr(res->machine_plan, n) ||
                    !finite_arr(res->human_plan, n) || !finite_arr(res->states_gap, n + 1))
                    fail("HMC_OK with a non-finite output", it);
                if (res->status < HMC_STATUS_OPTIMAL || res->status > HMC_STATUS_UNENFORCEABLE ||
                    res->n_active < 0 || res->n_active > n + 3 || res->alpha_h < 0 || res->alpha_h > 1)
                    fail("result field out of range", it);
                if ((res->status == HMC_STATUS_OPTIMAL && res->n_violated != 0) ||
                    (res->status == HMC_STATUS_UNENFORCEABLE && res->n_violated == 0))
                    fail("optimal with violations, or unenforceable without", it);
                if (res->n_violated != hmc_violated_count(c)) fail("violation count differs", it);
                softened += res->status == HMC_STATUS_SOFTENED;
                fallback += res->status == HMC_STATUS_FALLBACK;
                unenforceable += res->status == HMC_STATUS_UNENFORCEABLE;
                /* plant */
                gap += cfg.dt * (vp - v);
                v = fmax(v + cfg.dt * res->u, 0.0);
                vp = fmax(vp + cfg.dt * preview[0], 0.0);
                if (!isfinite(gap) || fabs(gap) > 1e6) gap = 20.0;
                if (!isfinite(v) || v > 1e4) v = 20.0;
                if (!isfinite(vp) || vp > 1e4) vp = 20.0;
            } else {
                errors++;
                if (hmc_last_error(c)[0] == '\0') fail("step error without message", it);
            }
        }
        hmc_controller_destroy(c);
    }
    /* NULL and uninitialised handles */
    if (hmc_step(NULL, 0, 0, 0, 0, 0, 0, NULL, res) != HMC_ERR_STATE) fail("NULL controller accepted", -1);
    memset(spare, 0, sizeof *spare);
    if (hmc_step(spare, 0, 0, 0, 0, 0, 0, NULL, res) != HMC_ERR_STATE) fail("uninitialised controller accepted", -1);
    if (hmc_config_check(NULL, NULL, 0) == HMC_OK) fail("NULL config accepted", -1);
    printf("fuzz_core: %d iterations, %ld calls: %ld ok, %ld errors reported, %ld invalid configs refused, "
           "%ld softened, %ld fallback, %ld unenforceable, %d contract violations\n",
           iterations, calls, ok, errors, bad_cfg, softened, fallback, unenforceable, violations);
    free(res);
    free(spare);
    return violations;
}
