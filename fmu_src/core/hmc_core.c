/*
 * hmc_core.c -- the shared controller in C99 (see hmc_core.h): Theorem 1 (human reaction
 * function), Theorem 2 (condensed game-based MPC), the constrained QP with softening and
 * fallback (hm_controller/qp.py), and the step API (hm_controller/controller.py). hmc_step_alpha
 * is a sequence of static helpers named after their Python counterparts: check_step,
 * alpha_horizon, solver_for (cache_build), param_vector, gradient, solve (expand, violations,
 * hard_status, solve_soft), fuse, commit.
 */
#include "hmc_core.h"
#include "hmc_internal.h"

#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define INIT_MAGIC 0x484d4331  /* "HMC1" */

/* qp.py constants. */
#define ACTIVE_TOL 1e-10      /* a constraint counts as active when its multiplier exceeds this */
#define SLACK_QUAD 1.0        /* quadratic weight on the slacks of the softened problem */
#define FALLBACK_BRAKE (-9.0) /* fallback braking when u_min is unbounded [m/s^2] */
#define VIOLATION_TOL 1e-7    /* tolerance of qp.violated_names [row units] */
#define DROP_TOL 1e-13        /* rows with max |a_j| below this cannot be influenced: dropped */

enum { KIND_A = 0, KIND_GAP = 1, KIND_V = 2, KIND_BOUND = -1 };

/* ==== configuration ======================================================================= */

void hmc_config_default(hmc_config *cfg)
{
    if (!cfg) return;
    memset(cfg, 0, sizeof *cfg);
    cfg->dt = 0.1;
    cfg->horizon = 30;
    cfg->human = (hmc_weights){1.0, 0.1, 1.0, 20.0, 1.0, 0.1, 0.0, HMC_HEADWAY_PREDICTED};
    cfg->machine = (hmc_weights){1.0, 0.01, 1.0, 20.0, 1.0, 0.01, 0.0, HMC_HEADWAY_PREDICTED};
    cfg->cons = (hmc_constraints){-INFINITY, INFINITY, -INFINITY, INFINITY, -INFINITY, -INFINITY,
                                  INFINITY, 1.0e4};
    cfg->schedule.kind = HMC_SCHED_CONSTANT;
    cfg->schedule.inner_kind = HMC_SCHED_DIRECT;
    cfg->schedule.alpha_h = 0.0;
    cfg->schedule.ramp_time = 10.0;
    cfg->schedule.start = 0.0;
    cfg->schedule.end = 1.0;
    cfg->schedule.cap = 0.3;
    cfg->schedule.gap_threshold = 20.0;
    cfg->schedule.release_time = 5.0;
}

/* Weights.__post_init__: q >= 0, r > 0, gap_ref >= 0, all finite. */
static int check_weights(const char *who, const hmc_weights *w, char *msg, size_t len)
{
    char name[48];
    int rc;
    const struct { const char *key; double val; int positive; } f[] = {
        {"q_v", w->q_v, 0}, {"q_g", w->q_g, 0}, {"r", w->r, 1}, {"gap_ref", w->gap_ref, 0},
        {"q_v_terminal", w->q_v_terminal, 0}, {"q_g_terminal", w->q_g_terminal, 0}};
    for (size_t i = 0; i < sizeof f / sizeof f[0]; ++i) {
        snprintf(name, sizeof name, "%s.%s", who, f[i].key);
        if ((rc = hmc__check_range(name, f[i].val, 0.0, INFINITY, f[i].positive, 1, msg, len))) return rc;
    }
    snprintf(name, sizeof name, "%s.headway", who);
    if ((rc = hmc__check_range(name, w->headway, 0.0, HMC_MAX_HEADWAY, 0, 0, msg, len))) return rc;
    if (w->headway_form != HMC_HEADWAY_PREDICTED && w->headway_form != HMC_HEADWAY_FROZEN)
        return hmc__fail(HMC_ERR_PARAM, msg, len, "%s.headway_form must be %d (predicted) or %d (frozen), got %d",
                         who, HMC_HEADWAY_PREDICTED, HMC_HEADWAY_FROZEN, w->headway_form);
    return HMC_OK;
}

/* Constraints.__post_init__. */
static int check_constraints(const hmc_constraints *c, char *msg, size_t len)
{
    char b1[32], b2[32];
    const struct { const char *key; double val; int lower; } f[] = {
        {"u_min", c->u_min, 1}, {"u_max", c->u_max, 0}, {"a_min", c->a_min, 1}, {"a_max", c->a_max, 0},
        {"gap_min", c->gap_min, 1}, {"v_min", c->v_min, 1}, {"v_max", c->v_max, 0}};
    for (size_t i = 0; i < sizeof f / sizeof f[0]; ++i)
        if (isnan(f[i].val))
            return hmc__fail(HMC_ERR_PARAM, msg, len, "constraints.%s must be a real number or +-inf, got nan",
                             f[i].key);
    /* a lower bound is switched off by -inf, an upper bound by +inf; the wrong-signed infinity
     * could never hold: refuse it (Constraints.__post_init__, same message) */
    for (size_t i = 0; i < sizeof f / sizeof f[0]; ++i) {
        const int lower = f[i].lower;
        if (f[i].val == (lower ? INFINITY : -INFINITY))
            return hmc__fail(HMC_ERR_PARAM, msg, len, "constraints.%s must be %s, got %s (%s switches the bound off)",
                             f[i].key, lower ? "< inf" : "> -inf", lower ? "inf" : "-inf", lower ? "-inf" : "inf");
    }
    const struct { const char *lo, *hi; double l, h; } pairs[] = {
        {"u_min", "u_max", c->u_min, c->u_max}, {"a_min", "a_max", c->a_min, c->a_max},
        {"v_min", "v_max", c->v_min, c->v_max}};
    for (size_t i = 0; i < 3; ++i)
        if (pairs[i].l > pairs[i].h)
            return hmc__fail(HMC_ERR_PARAM, msg, len, "constraints.%s must be <= constraints.%s, got %s > %s",
                             pairs[i].lo, pairs[i].hi, hmc__repr(pairs[i].l, b1), hmc__repr(pairs[i].h, b2));
    if (c->u_min > 0 || c->u_max < 0)
        return hmc__fail(HMC_ERR_PARAM, msg, len, "constraints.[u_min, u_max] must contain 0, got [%s, %s]",
                         hmc__repr(c->u_min, b1), hmc__repr(c->u_max, b2));
    if (c->a_min > 0 || c->a_max < 0)
        return hmc__fail(HMC_ERR_PARAM, msg, len, "constraints.[a_min, a_max] must contain 0, got [%s, %s]",
                         hmc__repr(c->a_min, b1), hmc__repr(c->a_max, b2));
    return hmc__check_range("constraints.soft_penalty", c->soft_penalty, 0.0, INFINITY, 1, 1, msg, len);
}

static int check_horizon(int K, char *msg, size_t len)
{
    if (K < 2 || K > HMC_MAX_HORIZON)
        return hmc__fail(HMC_ERR_PARAM, msg, len, "horizon must be an integer in [2, %d], got %d",
                         HMC_MAX_HORIZON, K);
    return HMC_OK;
}

int hmc_config_check(const hmc_config *cfg, char *msg, size_t len)
{
    int rc;
    if (!cfg) return hmc__fail(HMC_ERR_STATE, msg, len, "config must not be NULL");
    if ((rc = hmc__check_range("dt", cfg->dt, 0.0, INFINITY, 1, 1, msg, len))) return rc;
    if ((rc = check_horizon(cfg->horizon, msg, len))) return rc;
    if ((rc = check_weights("human", &cfg->human, msg, len))) return rc;
    if ((rc = check_weights("machine", &cfg->machine, msg, len))) return rc;
    if (cfg->human.headway != 0.0) {
        char b1[32];
        return hmc__fail(HMC_ERR_PARAM, msg, len,
                         "human.headway must be 0 (Theorem 1 models a constant-spacing driver), got %s",
                         hmc__repr(cfg->human.headway, b1));
    }
    if ((rc = check_constraints(&cfg->cons, msg, len))) return rc;
    if (cfg->qp_max_iter < 0)
        return hmc__fail(HMC_ERR_PARAM, msg, len, "qp_max_iter must be an integer in [0, inf), got %d",
                         cfg->qp_max_iter);
    return hmc_schedule_check(&cfg->schedule, msg, len);
}

/* Input arrays (hm_controller.validation.check_array): finite, optionally in [lo, hi]. */
static int check_array(const char *name, const double *a, int n, double lo, double hi, char *msg,
                       size_t len)
{
    char b1[32], b2[32], b3[32];
    if (!a) return hmc__fail(HMC_ERR_INPUT, msg, len, "%s must not be NULL", name);
    for (int i = 0; i < n; ++i) {
        if (!isfinite(a[i]))
            return hmc__fail(HMC_ERR_INPUT, msg, len, "%s must be finite, got %s at index %d", name,
                             hmc__repr(a[i], b1), i);
        if (a[i] < lo || a[i] > hi)
            return hmc__fail(HMC_ERR_INPUT, msg, len, "%s must lie in [%s, %s], got %s at index %d", name,
                             hmc__repr(lo, b1), hmc__repr(hi, b2), hmc__repr(a[i], b3), i);
    }
    return HMC_OK;
}

static int check_finite_input(const char *name, double x, char *msg, size_t len)
{
    char b[32];
    if (!isfinite(x))
        return hmc__fail(HMC_ERR_INPUT, msg, len, "%s must be a finite real number, got %s", name,
                         hmc__repr(x, b));
    return HMC_OK;
}

/* ==== Theorem 1 =========================================================================== */

/* Backward recursion of Theorem 1, Eqs. (19)-(26), in scalar form (the state is 2-D and
 * B = [-dt, 0]^T), as hm_controller.human.human_reaction. M_{h,k} of Eq. (24) vanishes
 * (docs/conventions.md, section 3), so Eq. (26) reads
 * F_k = -Q x_ref + N_k^T (D_{k+1} B_{m,k} u_{m,k} + F_{k+1}).
 * Returns 0, or -1 if a gain is not finite. */
/* The F-map pass of cache_build run inside gains_build's loop (the W rows and Phi of Eq. (26)):
 * the recursion of the gains is a chain of dependent scalar steps, the F-map row of the same
 * step independent vector work that fills the time the chain waits. */
typedef struct {
    double *W;                     /* w_i rows (ld n) */
    double *Phi0, *Phi1;           /* running F-map Phi_{i+1} (2 x n) */
} fmap_pass;

static void fmap_row(const fmap_pass *fm, const hmc_gains *g, int i);

static int gains_build(hmc_gains *g, double dt, int n, const double *alpha, const hmc_weights *w,
                       const fmap_pass *fm)
{
    const double r = w->r, qv = w->q_v, qg = w->q_g;
    double d00 = w->q_v_terminal, d01 = 0.0, d11 = w->q_g_terminal;   /* D_K = Q_{h,K} */
    double phi0 = 0.0, phi1 = -w->q_g_terminal;                        /* phi_K = -Q_{h,K} e_g */
    g->n = n;
    g->dt = dt;
    g->qg = qg;
    g->qg_terminal = w->q_g_terminal;
    for (int i = n - 1; i >= 0; --i) {
        const double a = alpha[i];
        const double bh = -a * dt, bm = -(1.0 - a) * dt;
        const double H = 1.0 / (r + bh * bh * d00);                    /* Eq. (19) */
        const double k0 = -H * bh * (d00 + dt * d01);                  /* Eq. (20): -H B_h^T D A */
        const double k1 = -H * bh * d01;
        const double P = -H * bh * bm * d00;                           /* Eq. (21) */
        const double n00 = 1.0 + bh * k0, n01 = bh * k1;               /* Eq. (23): N = A + B_h K */
        const double T = -H * bh;                                      /* Eq. (47): T = -H B_h^T */
        g->alpha[i] = a;
        g->k0[i] = k0;
        g->k1[i] = k1;
        g->P[i] = P;
        g->T[i] = T;
        g->n00[i] = n00;
        g->n01[i] = n01;
        g->c0[i] = n00 * d00 * bm + dt * d01 * bm;                     /* c = N^T D_{k+1} B_m */
        g->c1[i] = n01 * d00 * bm + d01 * bm;
        g->ell[i] = T * phi0;                                          /* S_h reference part */
        const double p0 = n00 * phi0 + dt * phi1, p1 = n01 * phi0 + phi1 - qg;
        phi0 = p0;
        phi1 = p1;
        /* Eq. (25): D_k = Q + R K^T K + N^T D_{k+1} N */
        const double e00 = n00 * d00 + dt * d01, e01 = n00 * d01 + dt * d11;
        const double e10 = n01 * d00 + d01, e11 = n01 * d01 + d11;
        const double nd00 = qv + r * k0 * k0 + e00 * n00 + e01 * dt;
        const double nd01 = r * k0 * k1 + e00 * n01 + e01;
        const double nd11 = qg + r * k1 * k1 + e10 * n01 + e11;
        d00 = nd00;
        d01 = nd01;
        d11 = nd11;
        if (!isfinite(H) || !isfinite(k0) || !isfinite(k1) || !isfinite(d00) || !isfinite(d01) ||
            !isfinite(d11) || !isfinite(phi0) || !isfinite(phi1))
            return -1;
        if (fm) fmap_row(fm, g, i);
    }
    return 0;
}

/* The human's commands of Eq. (18) (S_{h,k} = T_k F_{k+1} from the backward recursion (26)
 * evaluated for the given U_m), rolled out along x_{k+1} = A x_k + B (alpha_h u_h + alpha_m u_m)
 * + C a^p_k (Eq. (40); a_p NULL: no preview). Outputs U_h, Xd/Xg (K values, may be NULL) and
 * the fused accelerations (may be NULL). As HumanReaction.rollout. */
static void gains_rollout(const hmc_gains *g, double dv, double gap, const double *U, double g_h,
                          const double *a_p, double *U_h, double *Xd, double *Xg, double *fused)
{
    const int n = g->n;
    const double dt = g->dt;
    double F0 = 0.0, F1 = -g->qg_terminal * g_h;       /* F_K = -Q_{h,K} x_h^ref */
    for (int i = n - 1; i >= 0; --i) {
        U_h[i] = g->T[i] * F0;                         /* S_{h,k} = T_k F_{k+1}, Eq. (22) */
        const double f0 = g->n00[i] * F0 + dt * F1 + g->c0[i] * U[i];
        const double f1 = g->n01[i] * F0 + F1 + g->c1[i] * U[i] - g->qg * g_h;
        F0 = f0;
        F1 = f1;
    }
    double xd = dv, xg = gap;
    if (Xd) Xd[0] = xd;
    if (Xg) Xg[0] = xg;
    for (int i = 0; i < n; ++i) {
        const double a = g->alpha[i];
        const double uh = g->k0[i] * xd + g->k1[i] * xg + g->P[i] * U[i] + U_h[i];   /* Eq. (18) */
        const double f = a * uh + (1.0 - a) * U[i];                                   /* Eq. (6) */
        U_h[i] = uh;
        if (fused) fused[i] = f;
        const double nxd = xd - dt * f + (a_p ? dt * a_p[i] : 0.0);
        const double nxg = xg + dt * xd;
        xd = nxd;
        xg = nxg;
        if (Xd) Xd[i + 1] = xd;
        if (Xg) Xg[i + 1] = xg;
    }
}

static int all_finite(const double *a, int n)
{
    for (int i = 0; i < n; ++i)
        if (!isfinite(a[i])) return 0;
    return 1;
}

int hmc_human_rollout(double dt, int horizon, const hmc_weights *human, const double *alpha_h,
                      double dv, double gap, const double *U_m, double gap_ref, const double *a_p,
                      double *U_h, double *X, char *msg, size_t len)
{
    int rc;
    if (!human || !U_h) return hmc__fail(HMC_ERR_STATE, msg, len, "human and U_h must not be NULL");
    if ((rc = hmc__check_range("dt", dt, 0.0, INFINITY, 1, 1, msg, len))) return rc;
    if ((rc = check_horizon(horizon, msg, len))) return rc;
    if ((rc = check_weights("human", human, msg, len))) return rc;
    const int n = horizon - 1;
    if ((rc = check_array("alpha_h", alpha_h, n, 0.0, 1.0, msg, len))) return rc;
    if ((rc = check_finite_input("dv", dv, msg, len))) return rc;
    if ((rc = check_finite_input("gap", gap, msg, len))) return rc;
    if ((rc = check_array("U_m", U_m, n, -INFINITY, INFINITY, msg, len))) return rc;
    if ((rc = check_finite_input("gap_ref", gap_ref, msg, len))) return rc;
    if (a_p && (rc = check_array("a_p", a_p, n, -INFINITY, INFINITY, msg, len))) return rc;
    hmc_gains g;
    if (gains_build(&g, dt, n, alpha_h, human, NULL))
        return hmc__fail(HMC_ERR_NUMERIC, msg, len, "Theorem 1 gains are not finite (extreme weights or dt)");
    double Xd[HMC_MAX_HORIZON], Xg[HMC_MAX_HORIZON], Uh[HMC_MAX_N];
    gains_rollout(&g, dv, gap, U_m, gap_ref, a_p, Uh, Xd, Xg, NULL);
    if (!all_finite(Uh, n) || !all_finite(Xd, n + 1) || !all_finite(Xg, n + 1))
        return hmc__fail(HMC_ERR_NUMERIC, msg, len, "human reaction is not finite (extreme inputs)");
    for (int i = 0; i < n; ++i) U_h[i] = Uh[i];
    if (X)
        for (int i = 0; i <= n; ++i) {
            X[2 * i] = Xd[i];
            X[2 * i + 1] = Xg[i];
        }
    return HMC_OK;
}

int hmc_human_first_command(double dt, int horizon, const hmc_weights *human,
                            const double *alpha_h, double dv, double gap, const double *U_m,
                            double gap_ref, double *u_h1, char *msg, size_t len)
{
    double Uh[HMC_MAX_N];
    if (!u_h1) return hmc__fail(HMC_ERR_STATE, msg, len, "u_h1 must not be NULL");
    int rc = hmc_human_rollout(dt, horizon, human, alpha_h, dv, gap, U_m, gap_ref, NULL, Uh, NULL,
                               msg, len);
    if (rc == HMC_OK) *u_h1 = Uh[0];
    return rc;
}

/* ==== controller ========================================================================== */

size_t hmc_controller_size(void) { return sizeof(hmc_controller); }
int hmc_max_horizon(void) { return HMC_MAX_HORIZON; }

/* Forget the cached condensation, the warm starts and the last step's constraint lists. */
static void clear_runtime(hmc_controller *c)
{
    c->have_cache = 0;
    c->qp_factor_valid = 0;
    c->have_prev = 0;
    c->n_warm = 0;
    c->n_soft_warm = 0;
    c->n_last_active = 0;
    c->n_last_violated = 0;
    c->msg[0] = '\0';
}

int hmc_controller_init(hmc_controller *c, const hmc_config *cfg, char *msg, size_t len)
{
    if (!c) return hmc__fail(HMC_ERR_STATE, msg, len, "controller must not be NULL");
    c->initialised = 0;
    int rc = hmc_config_check(cfg, c->msg, sizeof c->msg);
    if (rc) {
        if (msg && len) snprintf(msg, len, "%s", c->msg);
        return rc;
    }
    c->cfg = *cfg;
    c->n = cfg->horizon - 1;
    hmc_schedule_init(&c->sched, &cfg->schedule, NULL, 0);
    clear_runtime(c);
    c->initialised = INIT_MAGIC;
    return HMC_OK;
}

hmc_controller *hmc_controller_create(const hmc_config *cfg, char *msg, size_t len)
{
    int rc = hmc_config_check(cfg, msg, len);
    if (rc) return NULL;
    hmc_controller *c = malloc(sizeof *c);
    if (!c) {
        hmc__fail(HMC_ERR_STATE, msg, len, "out of memory allocating %zu bytes", sizeof *c);
        return NULL;
    }
    memset(c, 0, sizeof *c);
    if (hmc_controller_init(c, cfg, msg, len)) {
        free(c);
        return NULL;
    }
    return c;
}

void hmc_controller_destroy(hmc_controller *c) { free(c); }

void hmc_controller_reset(hmc_controller *c)
{
    if (!c || c->initialised != INIT_MAGIC) return;
    hmc_schedule_reset(&c->sched);
    clear_runtime(c);
}

void hmc_controller_copy(hmc_controller *dst, const hmc_controller *src)
{
    if (dst && src && dst != src) memcpy(dst, src, sizeof *dst);
}

int hmc_controller_set_takeover(hmc_controller *c, double t_takeover)
{
    if (!c || c->initialised != INIT_MAGIC) return HMC_ERR_STATE;
    if (!isfinite(t_takeover)) {
        char b[32];
        return hmc__fail(HMC_ERR_INPUT, c->msg, sizeof c->msg, "t_takeover must be a finite real number, got %s",
                         hmc__repr(t_takeover, b));
    }
    c->cfg.schedule.t_takeover = t_takeover;
    c->sched.cfg.t_takeover = t_takeover;
    return HMC_OK;
}

const char *hmc_last_error(const hmc_controller *c) { return c ? c->msg : "controller is NULL"; }

/* Pointer to the coefficients (n values) of constraint row (kind, step). */
static const double *row_ptr(const hmc_controller *c, int kind, int step)
{
    const int n = c->n;
    if (kind == KIND_A) return c->Uf + (size_t)step * n;
    if (kind == KIND_GAP) return c->XUg + (size_t)(step + 1) * n;
    return c->XUv + (size_t)(step + 1) * n;
}

/* The three O(n^2) passes of cache_build go row by row through helpers over the columns
 * j < n whose rows do not overlap (restrict parameters). gcc -O2 (its "very cheap" vectoriser
 * cost model) packs a loop into 16-byte vectors only when no scalar epilogue is needed: each
 * pass runs over an even number of columns, then over the odd last one (HMC_ROW_SPLIT),
 * computing the same values as one loop. */
#define HMC_ROW_SPLIT(fn, n, ...)                 \
    do {                                          \
        const int n2_ = 2 * ((n) / 2);            \
        fn(0, n2_, __VA_ARGS__);                  \
        if (n2_ < (n)) fn(n2_, (n), __VA_ARGS__); \
    } while (0)

/* Forward pass, columns j0 <= j < j1: Uf_U[s] = alpha_h K_h[s] X_U[s] + w_s,
 * X_U[s+1] = A X_U[s] + B Uf_U[s], with the speed-difference row dv = -v. */
static void forward_cols(int j0, int j1, double ak0, double ak1, double dt, const double *restrict xg,
                         const double *restrict xv, const double *restrict ws, double *restrict uf,
                         double *restrict xg1, double *restrict xv1)
{
    for (int j = j0; j < j1; ++j) {
        const double f = (ak1 * xg[j] - ak0 * xv[j]) + ws[j];
        uf[j] = f;
        xg1[j] = xg[j] - dt * xv[j];
        xv1[j] = xv[j] + dt * f;
    }
}

/* Adjoint pass, columns j0 <= j < j1: Z_s = Q_s X_U[s] + N_s^T Z_{s+1} in place of (z0, z1),
 * with dv = -v (n00 = n01 = 0 and Z = 0 for s = n), and V_{s-1} = -dt Z_s[0] into vrow. */
static void adjoint_cols(int j0, int j1, double qv, double qg, double n00, double n01, double dt,
                         const double *restrict xv, const double *restrict xe, double *restrict z0,
                         double *restrict z1, double *restrict vrow)
{
    for (int j = j0; j < j1; ++j) {
        const double a0 = z0[j], a1 = z1[j];
        const double y0 = (n00 * a0 - qv * xv[j]) + dt * a1;
        z0[j] = y0;
        z1[j] = qg * xe[j] + n01 * a0 + a1;
        vrow[j] = -dt * y0;
    }
}

/* Backward pass of the F-map, columns j0 <= j < j1 (of the pointers, which start at column
 * i + 1): w_i[j] = alpha_h T_i Phi_{i+1}[0, j] (Eq. (44)), Phi_i = N_i^T Phi_{i+1} (Eq. (26))
 * in place. */
static void fmap_cols(int j0, int j1, double aT, double n00, double n01, double dt, double *restrict wi,
                      double *restrict phi0, double *restrict phi1)
{
    for (int j = j0; j < j1; ++j) {
        const double p0 = phi0[j], p1 = phi1[j];
        wi[j] = aT * p0;
        phi0[j] = n00 * p0 + dt * p1;
        phi1[j] = n01 * p0 + p1;
    }
}

/* Row i of the F-map pass: L_i = T_i Phi_{i+1}[0, :] + P_i e_i (Eq. (44)); w_i = alpha_h L_i +
 * alpha_m e_i, and Phi_i = N_i^T Phi_{i+1} + c_i e_i^T (Eq. (26)), in one pass (fmap_cols), from
 * the gains of step i (gains_build calls it once they are set). */
static void fmap_row(const fmap_pass *fm, const hmc_gains *g, int i)
{
    const int n = g->n;
    double *restrict wi = fm->W + (size_t)i * n;
    double *restrict Phi0 = fm->Phi0, *restrict Phi1 = fm->Phi1;
    const double a = g->alpha[i], aT = a * g->T[i];
    wi[i] = a * g->P[i] + (1.0 - a);
    HMC_ROW_SPLIT(fmap_cols, n - i - 1, aT, g->n00[i], g->n01[i], g->dt, wi + i + 1, Phi0 + i + 1, Phi1 + i + 1);
    Phi0[i] = g->c0[i];
    Phi1[i] = g->c1[i];
}

/* ---- cache_build, one phase per helper ------------------------------------------------------ */

/* Rows V_i = B^T Z_{i+1} of the adjoint pass (ld n), in the condensation temporaries. */
static double *adjoint_rows(hmc_controller *c) { return c->scratch + (size_t)(c->n + 1) * c->n; }

/* Theorem 1's gains for alpha (Eqs. (19)-(26), gains_build) and, in the same backward loop, the
 * F-map rows W (fmap_row: w_i = alpha_h L_i + alpha_m e_i, Eq. (44)). 0, or -1 if a gain is not
 * finite. */
static int condense_gains(hmc_controller *c, const double *alpha)
{
    const int n = c->n;
    const fmap_pass fm = {c->W, c->sw.zy, c->sw.fused};
    for (int j = 0; j < n; ++j) fm.Phi0[j] = fm.Phi1[j] = 0.0;
    return gains_build(&c->g, c->cfg.dt, n, alpha, &c->cfg.human, &fm);
}

/* Forward pass of the shared dynamics (40) from X_U[0] = 0: Uf_U[s] = alpha_h K_h[s] X_U[s] +
 * w_s; X_U[s+1] = A X_U[s] + B Uf_U[s]; the gap rows XUg and the speed rows XUv (the
 * speed-difference row is the negated speed row, dv_{s+1} = dv_s - dt u_s and
 * v_{s+1} = v_s + dt u_s, exactly in floating point: only V_U is kept, dv = -v). 0, or -1 if a
 * row is not finite. */
static int forward_pass(hmc_controller *c, const double *alpha)
{
    const int n = c->n;
    const double dt = c->cfg.dt;
    const hmc_gains *g = &c->g;
    double *XUg = c->XUg, *XUv = c->XUv, *Uf = c->Uf;
    const double *W = c->W;
    for (int j = 0; j < n; ++j) XUg[j] = XUv[j] = 0.0;
    for (int s = 0; s < n; ++s) {
        const double ak0 = alpha[s] * g->k0[s], ak1 = alpha[s] * g->k1[s];
        const double *restrict xg = XUg + (size_t)s * n;
        const double *restrict xv = XUv + (size_t)s * n, *restrict ws = W + (size_t)s * n;
        double *restrict uf = Uf + (size_t)s * n;
        double *restrict xg1 = XUg + (size_t)(s + 1) * n, *restrict xv1 = XUv + (size_t)(s + 1) * n;
        HMC_ROW_SPLIT(forward_cols, n, ak0, ak1, dt, xg, xv, ws, uf, xg1, xv1);
    }
    /* every row finite: a non-finite entry of Uf_U[s] or V_U[s] stays non-finite in V_U[n] and
     * in the gap rows after it, so the last speed and gap rows decide (IEEE: +, - and the
     * products by dt keep inf and nan) */
    if (!all_finite(XUv + (size_t)n * n, n) || !all_finite(XUg + (size_t)n * n, n)) return -1;
    return 0;
}

/* Adjoint pass of the machine cost (38)-(39) along the forward rows: Z_s = Q_s X_U[s] +
 * N_s^T Z_{s+1}, s = n..1, and V_{s-1} = B^T Z_s = -dt Z_s[0] into adjoint_rows. Predicted
 * headway h (docs/conventions.md, section 9): the gap error is e = g - h v, and the speed
 * v_{s+1} = v_s + dt u_s is a third state; its adjoint folded into Z_s[0] adds h q_g e_s there
 * (h = 0: the paper's cost). The frozen form leaves the Hessian unchanged. */
static void adjoint_pass(hmc_controller *c)
{
    const int n = c->n;
    const double dt = c->cfg.dt;
    const hmc_gains *g = &c->g;
    const hmc_weights *mw = &c->cfg.machine;
    const double hp = mw->headway_form == HMC_HEADWAY_PREDICTED ? mw->headway : 0.0;
    double *V = adjoint_rows(c);
    double *z0 = c->sw.zy, *z1 = c->sw.fused;
    double *erow = V + (size_t)n * n;                  /* gap-error row g - h v (headway only) */
    for (int j = 0; j < n; ++j) z0[j] = z1[j] = 0.0;   /* Z_{n+1} = 0: s = n is one more step */
    for (int s = n; s >= 1; --s) {
        const double qv = s == n ? mw->q_v_terminal : mw->q_v;
        const double qg = s == n ? mw->q_g_terminal : mw->q_g;
        /* the speed-difference row dv = -v (see forward_pass): q_v dv = -(q_v v) */
        const double *restrict xv = c->XUv + (size_t)s * n, *xe = c->XUg + (size_t)s * n;
        double *restrict vrow = V + (size_t)(s - 1) * n;
        if (hp != 0.0) {
            for (int j = 0; j < n; ++j) erow[j] = xe[j] - hp * xv[j];
            xe = erow;
        }
        const double n00 = s < n ? g->n00[s] : 0.0, n01 = s < n ? g->n01[s] : 0.0;
        HMC_ROW_SPLIT(adjoint_cols, n, qv, qg, n00, n01, dt, xv, xe, z0, z1, vrow);
        if (hp != 0.0) {                                /* the speed adjoint, folded into Z_s[0] */
            const double hq = hp * qg;
            for (int j = 0; j < n; ++j) {
                z0[j] += hq * erow[j];
                vrow[j] = -dt * z0[j];
            }
        }
    }
}

/* The upper triangle of the condensed Hessian H = R_m I + W^T V (W upper triangular, V the
 * adjoint rows) into c->Lh, then its Cholesky factor H = R^T R in place and 1 / R_kk. Rows m
 * and m + 1 of H, H[r][k] = sum_{i <= r} W[i][r] V[i][k] for k >= r, as 2 x 4 blocks held in
 * registers over i <= m (hmc__atb2x4; hmc__atb2x1 at the edge), row m + 1 then taking its term
 * i = m + 1 (W's strict lower triangle is not read). 0, or -1 if H is not positive definite. */
static int hessian_factor(hmc_controller *c)
{
    const int n = c->n;
    const double *W = c->W, *V = adjoint_rows(c);
    double *H = c->Lh;
    for (int m = 0; m < n; m += 2) {
        double *h0 = H + (size_t)m * n;
        if (m + 1 == n) {                        /* the last row alone: its diagonal entry */
            double sum = 0.0;
            for (int i = 0; i <= m; ++i) sum += W[(size_t)i * n + m] * V[(size_t)i * n + m];
            h0[m] = sum;
            break;
        }
        double *h1 = h0 + n;
        const double w11 = W[(size_t)(m + 1) * n + m + 1], *v1 = V + (size_t)(m + 1) * n;
        int k = m;
        for (; k + 4 <= n; k += 4) {
            double s0[4], s1[4];
            hmc__atb2x4(W + m, (size_t)n, V + k, (size_t)n, m + 1, s0, s1);
            for (int q = 0; q < 4; ++q) h0[k + q] = s0[q];
            for (int q = k > m ? 0 : 1; q < 4; ++q) h1[k + q] = s1[q] + w11 * v1[k + q];
        }
        for (; k < n; ++k) {
            double s2[2];
            hmc__atb2x1(W + m, (size_t)n, V + k, (size_t)n, m + 1, s2);
            h0[k] = s2[0];
            if (k > m) h1[k] = s2[1] + w11 * v1[k];
        }
    }
    for (int mcol = 0; mcol < n; ++mcol) H[(size_t)mcol * n + mcol] += c->cfg.machine.r;
    if (hmc_cholesky_upper(H, n, n)) return -1;
    for (int k = 0; k < n; ++k) c->Lh_inv[k] = 1.0 / H[(size_t)k * n + k];
    return 0;
}

/* Is the constraint row a (n coefficients) one the machine can influence: max |a_j| >=
 * DROP_TOL (the scan stops at the first larger entry)? */
static int row_influenced(const double *a, int n)
{
    int j = 0;
    while (j < n && fabs(a[j]) < DROP_TOL) ++j;
    return j < n;
}

/* The constraint rows of the QP (ConstraintMatrices.build): fused acceleration, gap, speed, for
 * each kind with a finite bound, dropping the rows the machine cannot influence
 * (row_influenced); row_of, row_kind, row_step, m, and one slack per kind present. */
static void constraint_rows(hmc_controller *c)
{
    const int n = c->n;
    const hmc_constraints *cn = &c->cfg.cons;
    c->kind_on[KIND_A] = isfinite(cn->a_min) || isfinite(cn->a_max);
    c->kind_on[KIND_GAP] = isfinite(cn->gap_min);
    c->kind_on[KIND_V] = isfinite(cn->v_min) || isfinite(cn->v_max);
    c->m = 0;
    c->n_kinds = 0;
    for (int k = 0; k < 3; ++k) {
        int live_rows = 0;
        for (int i = 0; i < n; ++i) {
            c->row_of[k][i] = -1;
            if (!c->kind_on[k] || !row_influenced(row_ptr(c, k, i), n)) continue;
            c->row_of[k][i] = c->m;
            c->row_kind[c->m] = k;
            c->row_step[c->m] = i;
            c->m++;
            live_rows++;
        }
        c->kind_slack[k] = live_rows ? c->n_kinds++ : -1;
    }
}

/* Condensation of the GMPC for one authority sequence (CondensedGMPC.from_reaction,
 * Eqs. (34)-(51) with X eliminated), exploiting the structure: with w_i = alpha_h L_i +
 * alpha_m e_i (W upper triangular, L from Eq. (44)), the shared dynamics (40) give
 * X_U[s+1] = N_s X_U[s] + B w_s, hence the machine cost's Hessian
 * H = R_m I + sum_s X_U[s]^T Q_s X_U[s] = R_m I + W^T V with V_i = B^T Z_{i+1} and the adjoint
 * Z_s = Q_s X_U[s] + N_s^T Z_{s+1} (O(n^2)); W^T V costs n^3/6. The phases: Theorem 1's gains
 * with the F-map (condense_gains), the forward rows (forward_pass), the adjoint rows
 * (adjoint_pass), the Hessian and its Cholesky factor (hessian_factor), the constraint rows of
 * qp.py (constraint_rows). Returns 0 or -1 (non-finite / not positive definite). */
static int cache_build(hmc_controller *c, const double *alpha)
{
    c->have_cache = 0;
    c->qp_factor_valid = 0;
    if (condense_gains(c, alpha) || forward_pass(c, alpha)) return -1;
    adjoint_pass(c);
    if (hessian_factor(c)) return -1;
    constraint_rows(c);
    memcpy(c->g.alpha, alpha, sizeof(double) * (size_t)c->n);
    c->have_cache = 1;
    return 0;
}

/* Linear part of all QP rows at U (hmc_qp_rowval_fn): the fused accelerations Uf_U U, four rows
 * per pass over U (hmc__dot4: independent sums, no chain of dependent steps as in Theorem 1's
 * recursion), then the pair dynamics (12) from zero for the gap and speed rows (O(n^2) instead of
 * O(m n)). */
static void rowval(const void *ctx, const double *U, double *val)
{
    const hmc_controller *c = ctx;
    const int n = c->n;
    const double dt = c->cfg.dt;
    double f[HMC_MAX_N];
    int s = 0;
    for (; s + 4 <= n; s += 4) {
        const double *u0 = c->Uf + (size_t)s * n;
        hmc__dot4(u0, u0 + n, u0 + 2 * n, u0 + 3 * n, U, n, f + s);
    }
    for (; s < n; ++s) f[s] = hmc__dot(c->Uf + (size_t)s * n, U, n);
    double dv = 0.0, gp = 0.0, v = 0.0;
    for (s = 0; s < n; ++s) {
        gp += dt * dv;
        dv -= dt * f[s];
        v += dt * f[s];
        int j;
        if ((j = c->row_of[KIND_A][s]) >= 0) val[j] = f[s];
        if ((j = c->row_of[KIND_GAP][s]) >= 0) val[j] = gp;
        if ((j = c->row_of[KIND_V][s]) >= 0) val[j] = v;
    }
}

/* Active-set code helpers: ((kind + 1) HMC_MAX_N + step) 2 + side. */
static int sem_code(int kind, int step, int side) { return ((kind + 1) * HMC_MAX_N + step) * 2 + side; }
static void sem_decode(int code, int *kind, int *step, int *side)
{
    *side = code & 1;
    *kind = (code >> 1) / HMC_MAX_N - 1;
    *step = (code >> 1) % HMC_MAX_N;
}

/* Sort codes[0..count-1] ascending by insertion (the active sets are short and come nearly
 * sorted from the QP: cheaper than qsort's calls of a comparison function). */
static void sort_codes(int *codes, int count)
{
    for (int i = 1; i < count; ++i) {
        const int x = codes[i];
        int j = i - 1;
        for (; j >= 0 && codes[j] > x; --j) codes[j + 1] = codes[j];
        codes[j + 1] = x;
    }
}

/* ConstrainedGMPC.shifted_sense: step i takes the flag of step i + 1 (in place; returns count). */
static int shift_codes(int *codes, int count)
{
    int k = 0;
    for (int i = 0; i < count; ++i) {
        int kind, step, side;
        sem_decode(codes[i], &kind, &step, &side);
        if (step >= 1) codes[k++] = sem_code(kind, step - 1, side);
    }
    return k;
}

/* Semantic codes -> QP constraint codes for a problem with ns slacks (rows absent now skipped). */
static int codes_to_qp(const hmc_controller *c, const int *codes, int count, int ns, int *out)
{
    int k = 0;
    for (int i = 0; i < count; ++i) {
        int kind, step, side;
        sem_decode(codes[i], &kind, &step, &side);
        if (kind == KIND_BOUND) out[k++] = HMC_QP_CODE(step, side);
        else if (c->row_of[kind][step] >= 0) out[k++] = HMC_QP_CODE(c->n + ns + c->row_of[kind][step], side);
    }
    return k;
}

/* QP constraint code (problem with ns slacks) -> semantic code, or -1 for a slack bound. */
static int qp_to_code(const hmc_controller *c, int qcode, int ns)
{
    const int k = qcode >> 1, side = qcode & 1, n = c->n;
    if (k < n) return sem_code(KIND_BOUND, k, side);
    if (k < n + ns) return -1;
    return sem_code(c->row_kind[k - n - ns], c->row_step[k - n - ns], side);
}

/* ==== one step (SharedController.step), in the order of docs/simulation_loop.md step 4 ====== */

/* Outcome of the constrained QP of one step (qp.QPResult): the status, the active set as
 * semantic codes in sw->act, the softened solve's active set in sw->soft_new, the slacks. */
typedef struct {
    int status;      /* HMC_STATUS_* */
    int n_act;       /* active constraints (sw->act) */
    int n_soft;      /* active set of the softened solve (sw->soft_new); 0 unless softened */
    double slack[3]; /* slack of each row kind when softened [m/s^2], [m], [m/s]; else 0 */
} qp_outcome;

/* Every input of a step checked before the state is touched (SharedController.step's
 * check_finite; the lengths of the preview and of alpha_h are K - 1). Message in c->msg. */
static int check_step(hmc_controller *c, double t, double speed, double pred_speed, double gap,
                      double u_driver, int have_driver, const double *preview, const double *alpha_in)
{
    char *msg = c->msg;
    const size_t len = sizeof c->msg;
    const int n = c->n;
    int rc;
    if ((rc = check_finite_input("t", t, msg, len))) return rc;
    if ((rc = check_finite_input("speed", speed, msg, len))) return rc;
    if ((rc = check_finite_input("pred_speed", pred_speed, msg, len))) return rc;
    if ((rc = check_finite_input("gap", gap, msg, len))) return rc;
    if (have_driver && (rc = check_finite_input("u_driver", u_driver, msg, len))) return rc;
    if (preview && (rc = check_array("preview", preview, n, -INFINITY, INFINITY, msg, len))) return rc;
    if (alpha_in && (rc = check_array("alpha_h", alpha_in, n, 0.0, 1.0, msg, len))) return rc;
    return HMC_OK;
}

/* The authority alpha_{h,1..K-1} over the horizon (AuthoritySchedule.update, then .horizon) for
 * the shares of Eq. (12), B_{h,k} = alpha_{h,k} B and B_{m,k} = (1 - alpha_{h,k}) B
 * (docs/conventions.md, section 2). The schedule is advanced on the copy `sched`, committed
 * only when the step succeeds; alpha_in (if not NULL) replaces the schedule. */
static int alpha_horizon(hmc_controller *c, double t, double gap, const double *alpha_in,
                         hmc_schedule *sched, double *alpha)
{
    *sched = c->sched;
    if (alpha_in) {
        memcpy(alpha, alpha_in, sizeof(double) * (size_t)c->n);
        return HMC_OK;
    }
    hmc_schedule_update(sched, t, gap);
    if (hmc_schedule_horizon(sched, t, c->cfg.dt, c->n, alpha))
        return hmc__fail(HMC_ERR_NUMERIC, c->msg, sizeof c->msg,
                         "schedule gave alpha_h outside [0, 1] at t = %g", t);
    return HMC_OK;
}

/* Has the state x = (dv, gap, speed) advanced along the last step's prediction? The shift of
 * the warm start (ConstrainedGMPC.shifted_sense) assumes that the plan moved on by one step; a
 * master that holds its inputs (the state did not move, e.g. at a standstill) meets the last
 * active set unshifted. Decided by the nearer of the last measured state and its one-step
 * prediction (ties and the first step: shifted). Only the QP's starting point depends on it. */
static int state_advanced(const hmc_controller *c, double dv, double gap, double speed)
{
    if (!c->have_prev) return 1;
    const double x[3] = {dv, gap, speed};
    double d_same = 0.0, d_pred = 0.0;
    for (int i = 0; i < 3; ++i) {
        d_same += fabs(x[i] - c->prev_x[i]);
        d_pred += fabs(x[i] - c->pred_x[i]);
    }
    return d_pred <= d_same;
}

/* SharedController.solver_for: the condensation for alpha (Theorem 1, Eqs. (19)-(26), and the
 * condensed Theorem 2, Eqs. (34)-(51); cache_build), rebuilt only when alpha changed, and the
 * warm starts of the hard and the softened QP copied into sw->warm_new / sw->soft_new, shifted
 * by one step when alpha changed (ConstrainedGMPC.shifted_sense) unless the state did not
 * advance (state_advanced). Message in c->msg. */
static int solver_for(hmc_controller *c, const double *alpha, int advanced, int *n_warm, int *n_soft)
{
    hmc_step_work *sw = &c->sw;
    const int n = c->n;
    *n_warm = c->n_warm;
    *n_soft = c->n_soft_warm;
    memcpy(sw->warm_new, c->warm, sizeof(int) * (size_t)*n_warm);
    memcpy(sw->soft_new, c->soft_warm, sizeof(int) * (size_t)*n_soft);
    sw->rebuilt = 0;
    if (!c->have_cache || memcmp(alpha, c->g.alpha, sizeof(double) * (size_t)n) != 0) {
        sw->rebuilt = 1;
        if (cache_build(c, alpha))
            return hmc__fail(HMC_ERR_NUMERIC, c->msg, sizeof c->msg,
                             "condensed GMPC is not finite or not positive definite (extreme parameters)");
        if (advanced) {
            *n_warm = shift_codes(sw->warm_new, *n_warm);
            *n_soft = shift_codes(sw->soft_new, *n_soft);
        }
    }
    return HMC_OK;
}

/* gmpc.param_vector and the part of every prediction that does not depend on U_m (X_p p,
 * Uf_p p, V_p p of CondensedGMPC): the shared dynamics (40) rolled out with U_m = 0 from
 * x_1 = [v_p - v, g] (dv = v_p - v, docs/conventions.md, section 1), own speed v_1 = v, the
 * human's gap reference g_h^ref (docs/conventions.md, section 5) and the preview a^p
 * (C a^p_k of Eq. (12); NULL: zeros, docs/conventions.md, section 6). Writes sw->x0d, sw->x0g
 * (states x_1..x_K), sw->v0 (speeds v_1..v_K) and sw->fused0 (fused accelerations, Eq. (6)). */
static void param_vector(hmc_controller *c, const double *alpha, double speed, double pred_speed,
                         double gap, const double *preview)
{
    const hmc_gains *g = &c->g;
    const int n = c->n;
    const double dt = c->cfg.dt, g_h = c->cfg.human.gap_ref;
    hmc_step_work *sw = &c->sw;
    double *x0d = sw->x0d, *x0g = sw->x0g, *v0 = sw->v0, *fused0 = sw->fused0;
    x0d[0] = pred_speed - speed;
    x0g[0] = gap;
    v0[0] = speed;
    for (int i = 0; i < n; ++i) {
        const double uh0 = g->k0[i] * x0d[i] + g->k1[i] * x0g[i] + g_h * g->ell[i];   /* Eq. (18) */
        const double f0 = alpha[i] * uh0;                                               /* Eq. (6) */
        fused0[i] = f0;
        x0d[i + 1] = x0d[i] - dt * f0 + (preview ? dt * preview[i] : 0.0);             /* Eq. (12) */
        x0g[i + 1] = x0g[i] + dt * x0d[i];
        v0[i + 1] = v0[i] + dt * f0;
    }
}

/* CondensedGMPC.gradient: the linear term f = Fp p of the condensed machine QP (Eq. (50) with X
 * eliminated) into sw->c. f = W^T y with y_i = B^T z_{i+1} and the adjoint
 * z_s = Q_{m,s} (x0_s - x_m^ref) + N_s^T z_{s+1} of the machine costs (38)-(39) along the U = 0
 * prediction of param_vector, x_m^ref = [0, g_m^ref] (docs/conventions.md, section 5). */
static void gradient(hmc_controller *c)
{
    const hmc_gains *g = &c->g;
    const hmc_weights *mw = &c->cfg.machine;
    const int n = c->n;
    const double dt = c->cfg.dt, g_m = mw->gap_ref;
    hmc_step_work *sw = &c->sw;
    const double *x0d = sw->x0d, *x0g = sw->x0g, *v0 = sw->v0;
    /* time headway (docs/conventions.md, section 9): gap error g - g_m - h v_s along the U = 0
     * prediction (predicted form; hp also weights the speed adjoint, as in cache_build) or
     * g - g_m - h v_1 (frozen form) */
    const int predicted = mw->headway_form == HMC_HEADWAY_PREDICTED;
    const double h = mw->headway, hp = predicted ? h : 0.0;
    double *y = sw->zy, *f = sw->c;
    double z0 = 0.0, z1 = 0.0;
    for (int s = n; s >= 1; --s) {
        const double qv = s == n ? mw->q_v_terminal : mw->q_v;
        const double qg = s == n ? mw->q_g_terminal : mw->q_g;
        const double ed = x0d[s];
        const double eg = h != 0.0 ? x0g[s] - g_m - h * (predicted ? v0[s] : v0[0]) : x0g[s] - g_m;
        if (s == n) {
            z0 = qv * ed + hp * qg * eg;
            z1 = qg * eg;
        } else {
            const double a0 = z0, a1 = z1;
            z0 = qv * ed + hp * qg * eg + g->n00[s] * a0 + dt * a1;
            z1 = qg * eg + g->n01[s] * a0 + a1;
        }
        y[s - 1] = -dt * z0;
    }
    for (int j = 0; j < n; ++j) f[j] = 0.0;
    for (int i = 0; i < n; ++i) {
        const double *wi = c->W + (size_t)i * n;
        const double yi = y[i];
        hmc__axpy(f + i, yi, wi + i, n - i);
    }
}

/* Lower and upper bounds of the three row kinds (KIND_A fused acceleration [m/s^2], KIND_GAP
 * gap [m], KIND_V own speed [m/s]): the constraints (36) that the code adds to Theorem 2
 * (docs/conventions.md, section 4). */
static void kind_limits(const hmc_constraints *cn, double lo[3], double hi[3])
{
    lo[KIND_A] = cn->a_min;
    lo[KIND_GAP] = cn->gap_min;
    lo[KIND_V] = cn->v_min;
    hi[KIND_A] = cn->a_max;
    hi[KIND_GAP] = INFINITY;
    hi[KIND_V] = cn->v_max;
}

/* controller._expand: along the machine plan out->machine_plan, the predicted human commands
 * (Theorem 1's law (18) on the predicted states, i.e. Eq. (44) with F_k affine in U_m,
 * docs/conventions.md, section 3), the states x_1..x_K of the shared dynamics (40) with the
 * preview, and the fused plan u_1..u_{K-1} of Eq. (6) that the vehicle broadcasts. */
static void expand(const hmc_controller *c, double gap, const double *preview, hmc_result *out)
{
    gains_rollout(&c->g, c->sw.x0d[0], gap, out->machine_plan, c->cfg.human.gap_ref, preview,
                  out->human_plan, out->states_dv, out->states_gap, out->plan);
}

/* qp.residuals / qp.violated_names: the predicted rows (36) -- fused acceleration, gap on
 * x_2..x_K, speed on x_2..x_K from v_1 = speed -- outside their bounds by more than
 * VIOLATION_TOL, as semantic codes in row-block order into viol; returns their number. The
 * bounds (37) on u_m hold by construction (hard in every QP, u_min or -9 in the fallback). */
static int violations(const hmc_controller *c, double speed, const hmc_result *out, int *viol)
{
    const int n = c->n;
    const double dt = c->cfg.dt;
    double klo[3], khi[3];
    kind_limits(&c->cfg.cons, klo, khi);
    int n_viol = 0;
    double v = speed;
    for (int k = 0; k < 3; ++k) {
        if (!c->kind_on[k]) continue;
        v = speed;
        for (int i = 0; i < n; ++i) {
            const double fu = out->plan[i];
            v += dt * fu;
            const double val = k == KIND_A ? fu : k == KIND_GAP ? out->states_gap[i + 1] : v;
            if (val < klo[k] - VIOLATION_TOL || val > khi[k] + VIOLATION_TOL)
                viol[n_viol++] = sem_code(k, i, val > khi[k] + VIOLATION_TOL);
        }
    }
    return n_viol;
}

/* ConstrainedGMPC._solve_soft: the hard QP P was infeasible (or failed). The general rows are
 * relaxed with one slack per row kind, penalised by soft_penalty (exact L1) plus SLACK_QUAD
 * (quadratic); the bounds (37) on u_m stay hard (docs/conventions.md, section 4). Warm start:
 * the last softened solve's active set (soft_sem[0..n_soft-1]) if any, else the hard solver's
 * last active set. Sets o->status to SOFTENED or, if this fails too, FALLBACK. */
static void solve_soft(hmc_controller *c, hmc_qp_problem *P, int n_soft, qp_outcome *o)
{
    hmc_step_work *sw = &c->sw;
    hmc_qp_work *qp = &c->qp;
    const hmc_constraints *cn = &c->cfg.cons;
    const int n = c->n, ns = c->n_kinds;
    int *soft_sem = sw->soft_new, *act = sw->act;
    double *f = sw->c;
    o->status = HMC_STATUS_SOFTENED;
    for (int k = 0; k < ns; ++k) {
        f[n + k] = cn->soft_penalty;
        sw->lb[n + k] = 0.0;
        sw->ub[n + k] = INFINITY;
    }
    P->ns = ns;
    P->row_slack = sw->row_slack;
    P->keep_factor = 0;
    int nsw;
    if (n_soft > 0) {
        nsw = codes_to_qp(c, soft_sem, n_soft, ns, sw->warm_qp);
    } else {
        nsw = 0;
        for (int j = 0; j < qp->q; ++j) {
            const int code = qp_to_code(c, qp->active[j], 0);
            if (code >= 0) soft_sem[nsw++] = code;
        }
        nsw = codes_to_qp(c, soft_sem, nsw, ns, sw->warm_qp);
    }
    hmc_qp_solve(P, qp, sw->warm_qp, nsw);
    o->n_soft = 0;
    if (qp->status == HMC_QP_OPTIMAL && all_finite(qp->x, n + ns)) {
        for (int j = 0; j < qp->q; ++j) {
            const int code = qp_to_code(c, qp->active[j], ns);
            if (code < 0) continue;
            if (qp->u[j] > ACTIVE_TOL) soft_sem[o->n_soft++] = code;
            if ((qp->active[j] >> 1) < n && qp->u[j] > ACTIVE_TOL) act[o->n_act++] = code;
        }
        for (int k = 0; k < 3; ++k)
            if (c->kind_slack[k] >= 0) o->slack[k] = qp->x[n + c->kind_slack[k]];
    } else {
        o->status = HMC_STATUS_FALLBACK;
    }
}

/* qp.hard_status: the status of a solved hard QP from the n_viol violations viol[] of its
 * prediction -- OPTIMAL if none, UNENFORCEABLE if only bounds of rows left out of the QP (the
 * machine cannot influence them, cache_build), -1 if a row of the QP itself is violated (the
 * solve failed: the caller softens). */
static int hard_status(const hmc_controller *c, const int *viol, int n_viol)
{
    if (n_viol == 0) return HMC_STATUS_OPTIMAL;
    for (int j = 0; j < n_viol; ++j) {
        int kind, step, side;
        sem_decode(viol[j], &kind, &step, &side);
        if (kind == KIND_BOUND || c->row_of[kind][step] >= 0) return -1;
    }
    return HMC_STATUS_UNENFORCEABLE;
}

/* ConstrainedGMPC.solve: the condensed machine QP (Theorem 2, Eqs. (50)-(51) with X eliminated)
 * with the bounds (37) on u_m and the rows (36) -- fused acceleration, minimum gap, speed --
 * that the paper states but Theorem 2 leaves out (docs/conventions.md, section 4). The hard QP
 * is warm-started from the previous active set (warm_sem[0..n_warm-1], or the factorised set
 * kept from the last solve while alpha is unchanged); its status follows from the violations of
 * its prediction (hard_status). If it fails, solve_soft; if that fails too, full braking at
 * u_min (FALLBACK_BRAKE when u_min is unbounded). Writes U_m and its predictions (expand) to
 * out, the violations (state x_1 = [v_p - v, gap], own speed v_1 = speed) to sw->viol, and
 * returns their number. */
static int solve(hmc_controller *c, int n_warm, int n_soft, double speed, double gap,
                 const double *preview, hmc_result *out, qp_outcome *o)
{
    const hmc_config *cfg = &c->cfg;
    const hmc_constraints *cn = &cfg->cons;
    const int n = c->n;
    hmc_step_work *sw = &c->sw;
    hmc_qp_work *qp = &c->qp;
    double klo[3], khi[3];
    kind_limits(cn, klo, khi);
    const double *rows[HMC_QP_MAX_M];
    for (int j = 0; j < c->m; ++j) {
        const int k = c->row_kind[j], i = c->row_step[j];
        const double shift = k == KIND_A ? sw->fused0[i] : k == KIND_GAP ? sw->x0g[i + 1] : sw->v0[i + 1];
        sw->lo[j] = klo[k] - shift;
        sw->hi[j] = khi[k] - shift;
        sw->row_slack[j] = c->kind_slack[k];
        rows[j] = row_ptr(c, k, i);
    }
    for (int i = 0; i < n + 3; ++i) {
        sw->lb[i] = cn->u_min;
        sw->ub[i] = cn->u_max;
    }
    hmc_qp_problem P = {0};
    P.nb = n;
    P.ns = 0;
    P.R = c->Lh;
    P.ldr = n;
    P.rinv = c->Lh_inv;
    P.slack_w = SLACK_QUAD;
    P.c = sw->c;
    P.lb = sw->lb;
    P.ub = sw->ub;
    P.m = c->m;
    P.rows = rows;
    P.row_norm = NULL;          /* |a_j| only for the violated rows (most_violated) */
    P.lo = sw->lo;
    P.hi = sw->hi;
    P.row_slack = NULL;
    P.rowval = rowval;
    P.ctx = c;
    P.max_iter = cfg->qp_max_iter;
    const int nq = codes_to_qp(c, sw->warm_new, n_warm, 0, sw->warm_qp);
    /* alpha unchanged and the last hard solve optimal: its factorised active set is the warm
     * start (DAQP's workspace update in qp.py), else the (shifted) active-set list */
    P.keep_factor = c->qp_factor_valid;
    /* a new condensation: the direct warm start (Gram matrix) may end the solve; alpha
     * unchanged: the Gram-Schmidt factors, kept for the next step */
    P.direct_warm = sw->rebuilt && qp->iterations == 0;
    hmc_qp_solve(&P, qp, sw->warm_qp, nq);
    c->qp_factor_valid = qp->status == HMC_QP_OPTIMAL && qp->factor_ok;
    o->n_act = 0;
    o->n_soft = 0;
    o->slack[0] = o->slack[1] = o->slack[2] = 0.0;
    double *U = out->machine_plan;
    if (qp->status == HMC_QP_OPTIMAL) {
        memcpy(U, qp->x, sizeof(double) * (size_t)n);
        expand(c, gap, preview, out);
        const int n_viol = violations(c, speed, out, sw->viol);
        o->status = hard_status(c, sw->viol, n_viol);
        if (o->status >= 0) {
            for (int j = 0; j < qp->q; ++j)
                if (qp->u[j] > ACTIVE_TOL) sw->act[o->n_act++] = qp_to_code(c, qp->active[j], 0);
            return n_viol;
        }
        c->qp_factor_valid = 0;     /* the solution violates its own rows: not a warm start */
    }
    solve_soft(c, &P, n_soft, o);
    if (o->status == HMC_STATUS_FALLBACK) {
        const double brake = isfinite(cn->u_min) ? cn->u_min : FALLBACK_BRAKE;
        for (int i = 0; i < n; ++i) U[i] = brake;
    } else {
        memcpy(U, qp->x, sizeof(double) * (size_t)n);
    }
    expand(c, gap, preview, out);
    return violations(c, speed, out, sw->viol);
}

/* The command applied now: the fusion of Eq. (6) at k = 1, u = alpha_{h,1} u_driver +
 * alpha_{m,1} u_{m,1}, with the driver's command if there is one, else the predicted reaction
 * u_{h,1} (docs/conventions.md, section 2); and the rest of the StepResult. */
static void fuse(const hmc_controller *c, const double *alpha, double u_driver, int have_driver,
                 const qp_outcome *o, int n_viol, hmc_result *out)
{
    const int n = c->n;
    out->n = n;
    memcpy(out->alphas, alpha, sizeof(double) * (size_t)n);
    out->u_m = out->machine_plan[0];
    out->u_h_pred = out->human_plan[0];
    out->u_driver = have_driver ? u_driver : out->u_h_pred;
    out->alpha_h = alpha[0];
    out->u = alpha[0] * out->u_driver + (1.0 - alpha[0]) * out->u_m;
    out->status = o->status;
    out->n_active = o->n_act;
    out->n_violated = n_viol;
    out->iterations = c->qp.iterations;
    out->slack_a = o->slack[KIND_A];
    out->slack_gap = o->slack[KIND_GAP];
    out->slack_v = o->slack[KIND_V];
}

/* 1 if every output of the step is finite (nothing returns NaN). */
static int result_finite(const hmc_result *out)
{
    const int n = out->n;
    return isfinite(out->u) && all_finite(out->machine_plan, n) && all_finite(out->plan, n) &&
           all_finite(out->human_plan, n) && all_finite(out->states_dv, n + 1) &&
           all_finite(out->states_gap, n + 1);
}

/* *dst = *src for the entries a step sets (hmc_result: entries beyond n are unspecified), not
 * the whole HMC_MAX_HORIZON-sized arrays. */
static void result_copy(hmc_result *dst, const hmc_result *src)
{
    const size_t n = (size_t)src->n, b = sizeof(double);
    /* the scalars before the arrays and after them, then the entries set of each array */
    memcpy(dst, src, offsetof(hmc_result, plan));
    memcpy(&dst->status, &src->status, sizeof *dst - offsetof(hmc_result, status));
    memcpy(dst->plan, src->plan, n * b);
    memcpy(dst->machine_plan, src->machine_plan, n * b);
    memcpy(dst->human_plan, src->human_plan, n * b);
    memcpy(dst->alphas, src->alphas, n * b);
    memcpy(dst->states_dv, src->states_dv, (n + 1) * b);
    memcpy(dst->states_gap, src->states_gap, (n + 1) * b);
}

/* Commit a successful step: the schedule's latch, the warm starts of the next step (qp.py
 * resets the hard working set after a failed hard solve), the active and violated lists. */
static void commit(hmc_controller *c, const hmc_schedule *sched, const qp_outcome *o, int n_viol)
{
    hmc_step_work *sw = &c->sw;
    int *act = sw->act;
    sort_codes(act, o->n_act);
    c->sched = *sched;
    if (o->status == HMC_STATUS_OPTIMAL || o->status == HMC_STATUS_UNENFORCEABLE) {
        memcpy(c->warm, act, sizeof(int) * (size_t)o->n_act);
        c->n_warm = o->n_act;
    } else {
        c->n_warm = 0;
    }
    memcpy(c->soft_warm, sw->soft_new, sizeof(int) * (size_t)o->n_soft);
    c->n_soft_warm = o->n_soft;
    memcpy(c->last_active, act, sizeof(int) * (size_t)o->n_act);
    c->n_last_active = o->n_act;
    memcpy(c->last_violated, sw->viol, sizeof(int) * (size_t)n_viol);
    c->n_last_violated = n_viol;
    c->msg[0] = '\0';
}

int hmc_step(hmc_controller *c, double t, double speed, double pred_speed, double gap,
             double u_driver, int have_driver, const double *preview, hmc_result *res)
{
    return hmc_step_alpha(c, t, speed, pred_speed, gap, u_driver, have_driver, preview, NULL, res);
}

int hmc_step_alpha(hmc_controller *c, double t, double speed, double pred_speed, double gap,
                   double u_driver, int have_driver, const double *preview, const double *alpha_in,
                   hmc_result *res)
{
    if (!c || c->initialised != INIT_MAGIC) return HMC_ERR_STATE;
    if (!res) return hmc__fail(HMC_ERR_STATE, c->msg, sizeof c->msg, "result must not be NULL");
    int rc, n_warm, n_soft;
    if ((rc = check_step(c, t, speed, pred_speed, gap, u_driver, have_driver, preview, alpha_in)))
        return rc;
    hmc_schedule sched;
    double alpha[HMC_MAX_N];
    if ((rc = alpha_horizon(c, t, gap, alpha_in, &sched, alpha))) return rc;
    if ((rc = solver_for(c, alpha, state_advanced(c, pred_speed - speed, gap, speed), &n_warm, &n_soft)))
        return rc;
    param_vector(c, alpha, speed, pred_speed, gap, preview);
    gradient(c);
    hmc_result out;           /* every field and the first n (n + 1) entries of the arrays set */
    qp_outcome o;
    const int n_viol = solve(c, n_warm, n_soft, speed, gap, preview, &out, &o);
    fuse(c, alpha, u_driver, have_driver, &o, n_viol, &out);
    if (!result_finite(&out))
        return hmc__fail(HMC_ERR_NUMERIC, c->msg, sizeof c->msg,
                         "controller output is not finite (extreme inputs)");
    commit(c, &sched, &o, n_viol);
    c->have_prev = 1;
    c->prev_x[0] = pred_speed - speed;
    c->prev_x[1] = gap;
    c->prev_x[2] = speed;
    c->pred_x[0] = out.states_dv[1];
    c->pred_x[1] = out.states_gap[1];
    c->pred_x[2] = speed + c->cfg.dt * out.plan[0];
    result_copy(res, &out);
    return HMC_OK;
}

/* Name of entry i of a list of constraint codes, active or violated ("u_max[3]", "a_min[0]",
 * "gap_min[4]", "v_max[2]"), as hm_controller.qp names them. */
static int code_name(const hmc_controller *c, const int *codes, int count, int i, char *buf, size_t len)
{
    if (!c || c->initialised != INIT_MAGIC || !buf || len == 0) return HMC_ERR_STATE;
    if (i < 0 || i >= count) {
        buf[0] = '\0';
        return HMC_ERR_INPUT;
    }
    int kind, step, side;
    sem_decode(codes[i], &kind, &step, &side);
    static const char *const label[4] = {"u", "a", "gap", "v"};
    if (kind == KIND_GAP) snprintf(buf, len, "gap_min[%d]", step);
    else snprintf(buf, len, "%s_%s[%d]", label[kind + 1], side ? "max" : "min", step);
    return HMC_OK;
}

int hmc_active_count(const hmc_controller *c)
{
    return (c && c->initialised == INIT_MAGIC) ? c->n_last_active : 0;
}

int hmc_active_name(const hmc_controller *c, int i, char *buf, size_t len)
{
    return code_name(c, c ? c->last_active : NULL, c ? c->n_last_active : 0, i, buf, len);
}

int hmc_violated_count(const hmc_controller *c)
{
    return (c && c->initialised == INIT_MAGIC) ? c->n_last_violated : 0;
}

int hmc_violated_name(const hmc_controller *c, int i, char *buf, size_t len)
{
    return code_name(c, c ? c->last_violated : NULL, c ? c->n_last_violated : 0, i, buf, len);
}
