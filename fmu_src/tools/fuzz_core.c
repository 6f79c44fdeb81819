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

/* Counts of the run's outcomes (the summary line). */
typedef struct {
    long calls, ok, errors, softened, fallback, unenforceable, bad_cfg;
} tally;

/* The state of one controller's random call sequence: its configuration, the plant it drives
 * (own speed v, predecessor speed vp [m/s], gap [m]) and the inputs of the current call. */
typedef struct {
    hmc_config cfg;
    hmc_controller *c, *spare;
    hmc_result *res;
    int n, it;
    double v, vp, gap;
    double preview[HMC_MAX_N], alpha[HMC_MAX_N];
} session;

/* hmc_controller_create on a random configuration; NULL if refused, after checking that the
 * refusal was right (an invalid config, with a message). */
static hmc_controller *create_checked(const hmc_config *cfg, int it, tally *t)
{
    char msg[HMC_MSG_LEN];
    msg[0] = '\0';
    hmc_controller *c = hmc_controller_create(cfg, msg, sizeof msg);
    t->calls++;
    if (!c) {
        t->bad_cfg++;
        if (hmc_config_check(cfg, NULL, 0) == HMC_OK) fail("create failed on a valid config", it);
        if (msg[0] == '\0') fail("create failed without a message", it);
        return NULL;
    }
    if (hmc_config_check(cfg, msg, sizeof msg) != HMC_OK) fail("created from an invalid config", it);
    return c;
}

/* Whole arrays of preview and alpha (the human functions are also called with a wrong horizon):
 * mostly ordinary, sometimes wild, sometimes the machine without authority over a tail. */
static void draw_inputs(session *s)
{
    for (int i = 0; i < HMC_MAX_N; ++i) s->preview[i] = pick(50) ? unif(-8, 3) : wild(-8, 3);
    for (int i = 0; i < HMC_MAX_N; ++i) s->alpha[i] = pick(60) ? unif(0, 1) : wild(-0.5, 1.5);
    if (pick(4) == 0)   /* the machine without authority over part of the horizon */
        for (int i = pick(HMC_MAX_N); i < HMC_MAX_N; ++i) s->alpha[i] = 1.0;
}

/* The contract of a successful step: finite outputs, fields in range, the status consistent
 * with the violations. */
static void check_step(const session *s, tally *t)
{
    const hmc_result *res = s->res;
    const int n = s->n, it = s->it;
    t->ok++;
    if (!isfinite(res->u) || !isfinite(res->u_m) || !isfinite(res->u_h_pred) || !finite_arr(res->plan, n) ||
        !finite_arr(res->machine_plan, n) || !finite_arr(res->human_plan, n) || !finite_arr(res->states_gap, n + 1))
        fail("HMC_OK with a non-finite output", it);
    if (res->status < HMC_STATUS_OPTIMAL || res->status > HMC_STATUS_UNENFORCEABLE || res->n_active < 0 ||
        res->n_active > n + 3 || res->alpha_h < 0 || res->alpha_h > 1)
        fail("result field out of range", it);
    if ((res->status == HMC_STATUS_OPTIMAL && res->n_violated != 0) ||
        (res->status == HMC_STATUS_UNENFORCEABLE && res->n_violated == 0))
        fail("optimal with violations, or unenforceable without", it);
    if (res->n_violated != hmc_violated_count(s->c)) fail("violation count differs", it);
    t->softened += res->status == HMC_STATUS_SOFTENED;
    t->fallback += res->status == HMC_STATUS_FALLBACK;
    t->unenforceable += res->status == HMC_STATUS_UNENFORCEABLE;
}

/* The plant moves on by the fused command (Eq. (12)), reset to ordinary values if it ran away. */
static void advance_plant(session *s)
{
    const double dt = s->cfg.dt;
    s->gap += dt * (s->vp - s->v);
    s->v = fmax(s->v + dt * s->res->u, 0.0);
    s->vp = fmax(s->vp + dt * s->preview[0], 0.0);
    if (!isfinite(s->gap) || fabs(s->gap) > 1e6) s->gap = 20.0;
    if (!isfinite(s->v) || s->v > 1e4) s->v = 20.0;
    if (!isfinite(s->vp) || s->vp > 1e4) s->vp = 20.0;
}

/* A step (action 0..5: hmc_step with occasionally wild scalars; 6: hmc_step_alpha), checked. */
static void call_step(session *s, int action, double t, tally *tl)
{
    int rc;
    if (action <= 5) {
        rc = hmc_step(s->c, pick(30) ? t : wild(0, 10), pick(30) ? s->v : wild(0, 30), pick(30) ? s->vp : wild(0, 30),
                      pick(30) ? s->gap : wild(0, 40), wild(-3, 3), pick(2), pick(3) ? s->preview : NULL, s->res);
    } else {
        rc = hmc_step_alpha(s->c, t, s->v, s->vp, s->gap, 0.0, 0, s->preview, s->alpha, s->res);
    }
    if (rc == HMC_OK) {
        check_step(s, tl);
        advance_plant(s);
    } else {
        tl->errors++;
        if (hmc_last_error(s->c)[0] == '\0') fail("step error without message", s->it);
    }
}

/* Copy, reset, copy back, then a (possibly wild) takeover time: an error needs a message. */
static void call_copy_takeover(session *s, tally *t)
{
    hmc_controller_copy(s->spare, s->c);
    hmc_controller_reset(s->c);
    hmc_controller_copy(s->c, s->spare);
    if (hmc_controller_set_takeover(s->c, wild(0, 5))) {
        t->errors++;
        if (hmc_last_error(s->c)[0] == '\0') fail("set_takeover error without message", s->it);
    }
}

/* The human functions (Theorem 1) with wild plans, weights and horizons: finite on success, a
 * message on error. */
static void call_human(session *s, tally *t)
{
    double U[HMC_MAX_N], Uh[HMC_MAX_N], X[2 * HMC_MAX_HORIZON];
    char msg[HMC_MSG_LEN];
    const hmc_config *cfg = &s->cfg;
    for (int i = 0; i < HMC_MAX_N; ++i) U[i] = pick(40) ? unif(-4, 2) : wild(-4, 2);
    hmc_weights w = cfg->human;
    if (pick(6) == 0) w.r = wild(-1, 1);
    double u1 = NAN;
    msg[0] = '\0';
    int rc = hmc_human_first_command(cfg->dt, pick(20) ? cfg->horizon : pick(HMC_MAX_HORIZON + 50) - 50, &w,
                                     s->alpha, wild(-3, 3), wild(0, 40), U, wild(0, 40), &u1, msg, sizeof msg);
    if (rc == HMC_OK && !isfinite(u1)) fail("human first command not finite", s->it);
    if (rc != HMC_OK && msg[0] == '\0') fail("human error without message", s->it);
    rc = hmc_human_rollout(cfg->dt, cfg->horizon, &w, s->alpha, 0.5, s->gap, U, 20.0, pick(2) ? s->preview : NULL,
                           Uh, X, msg, sizeof msg);
    if (rc == HMC_OK && (!finite_arr(Uh, s->n) || !finite_arr(X, 2 * cfg->horizon)))
        fail("human rollout not finite", s->it);
    rc == HMC_OK ? t->ok++ : t->errors++;
}

/* The names of the active constraints, one index beyond each end included. */
static void call_names(const session *s)
{
    char name[40];
    const int na = hmc_active_count(s->c);
    for (int i = -1; i <= na; ++i) hmc_active_name(s->c, i, name, sizeof name);
}

/* One controller's random call sequence of 1..12 calls on a random configuration. */
static void run_session(int it, hmc_result *res, hmc_controller *spare, tally *t)
{
    session s = {.res = res, .spare = spare, .it = it};
    random_config(&s.cfg);
    s.c = create_checked(&s.cfg, it, t);
    if (!s.c) return;
    s.n = s.cfg.horizon - 1;
    s.v = unif(0, 30);
    s.vp = s.v + unif(-3, 3);
    s.gap = unif(2, 40);
    const int nsteps = 1 + pick(12);
    for (int k = 0; k < nsteps; ++k) {
        draw_inputs(&s);
        const int action = pick(10);
        t->calls++;
        if (action <= 6) call_step(&s, action, k * s.cfg.dt, t);
        else if (action == 7) call_copy_takeover(&s, t);
        else if (action == 8) call_human(&s, t);
        else call_names(&s);
    }
    hmc_controller_destroy(s.c);
}

/* NULL and uninitialised handles are refused. */
static void check_bad_handles(hmc_result *res, hmc_controller *spare)
{
    if (hmc_step(NULL, 0, 0, 0, 0, 0, 0, NULL, res) != HMC_ERR_STATE) fail("NULL controller accepted", -1);
    memset(spare, 0, sizeof *spare);
    if (hmc_step(spare, 0, 0, 0, 0, 0, 0, NULL, res) != HMC_ERR_STATE) fail("uninitialised controller accepted", -1);
    if (hmc_config_check(NULL, NULL, 0) == HMC_OK) fail("NULL config accepted", -1);
}

int main(int argc, char **argv)
{
    const int iterations = argc > 1 ? atoi(argv[1]) : 2000;
    if (argc > 2) rng_state ^= (uint64_t)strtoull(argv[2], NULL, 10) * 0x9E3779B97F4A7C15ull;
    hmc_result *res = malloc(sizeof *res);
    hmc_controller *spare = malloc(sizeof *spare);
    if (!res || !spare) return 1;
    tally t = {0};
    for (int it = 0; it < iterations; ++it) run_session(it, res, spare, &t);
    check_bad_handles(res, spare);
    printf("fuzz_core: %d iterations, %ld calls: %ld ok, %ld errors reported, %ld invalid configs refused, "
           "%ld softened, %ld fallback, %ld unenforceable, %d contract violations\n",
           iterations, t.calls, t.ok, t.errors, t.bad_cfg, t.softened, t.fallback, t.unenforceable, violations);
    free(res);
    free(spare);
    return violations;
}
