/*
 * hmc_core.h -- numerical core of the human-machine shared controller (HMController FMU).
 *
 * A C99 port of hm_controller/ (human.py, gmpc.py, qp.py, schedules.py, controller.py):
 *   - Theorem 1 (human reaction function, Eqs. (19)-(26), with F_k affine in U_m, Eq. (44)),
 *   - Theorem 2 (the machine's game-based MPC, Eqs. (34)-(51)) in condensed form,
 *   - the constraints (36)-(37) (bounds on u_m, on the fused acceleration, minimum gap, speed
 *     bounds) enforced by a dual active-set QP solver (Goldfarb-Idnani, hmc_qp.h), softened with
 *     one slack per constraint kind when infeasible, full braking as the last resort,
 *   - the authority schedules and the fusion of Eq. (6).
 * Conventions (docs/conventions.md, sections 1-2): state x = [dv, g] with dv = v_p - v [m/s] and
 * g = x_p - x [m]; forward Euler, A = [[1, 0], [dt, 1]], B = [-dt, 0]^T, C = [dt, 0]^T (Eq. (12));
 * horizon K (states x_1..x_K, controls u_1..u_{K-1}); arrays are 0-based, index i is the paper's
 * k = i + 1.
 *
 * Semantics are those of hm_controller.controller.SharedController.step (documented in
 * docs/simulation_loop.md); the test tests/test_c_core.py checks agreement to 1e-9.
 *
 * Sources: hmc_core.c, hmc_qp.c, hmc_schedule.c; compile with -std=c99 -Wall -Wextra -Werror and
 * link -lm. fmu_src/tools/bench_core.c (timing) and fmu_src/tools/fuzz_core.c (sanitizer /
 * valgrind driver) are stand-alone programs with their own main(), apart from the library. Headers, each self-contained, included one way only:
 *   hmc_core.h -> hmc_error.h (return codes), hmc_qp.h (the QP solver), hmc_schedule.h
 *   (authority schedules); hmc_schedule.h -> hmc_error.h; hmc_internal.h (private, header-only
 *   message helpers and vector kernels) -> hmc_error.h. hmc_schedule.c and hmc_qp.c know nothing
 *   of the controller.
 *
 * Design rules:
 *   - no global state: everything lives in the structs below, which contain NO pointers, so a
 *     controller can be copied with memcpy (FMU get/set/serialise state) -- see hmc_controller_copy;
 *   - no malloc in the step path. hmc_controller holds fixed-size arrays dimensioned by
 *     HMC_MAX_HORIZON: with the default 128, sizeof(hmc_controller) is about 1.25 MB (a handful
 *     of (K-1)x(K-1) matrices). Allocate it on the heap once per FMU instance
 *     (hmc_controller_create, or your own allocator + hmc_controller_init), never on the stack.
 *     hmc_result is about 6 kB;
 *   - every function returns an error code (HMC_OK = 0) and, where a message buffer is passed
 *     (or via hmc_last_error), a message naming the parameter, the expected range and the value
 *     given, e.g. "alpha_h must lie in [0, 1], got 1.3". Nothing returns NaN: non-finite inputs
 *     and parameters are rejected, and a non-finite result is reported as HMC_ERR_NUMERIC.
 *   - an invalid call (bad input: HMC_ERR_INPUT / HMC_ERR_STATE) leaves the controller's state
 *     unchanged bit for bit, but for the message. After HMC_ERR_NUMERIC (non-finite
 *     intermediate results from absurd inputs) the schedule latch and warm-start set are
 *     unchanged, but the condensation cache and QP workspace may hold this step's values; later
 *     results can then differ from an error-free history by rounding only.
 *
 * Units: SI throughout; each field says its unit.
 */
#ifndef HMC_CORE_H
#define HMC_CORE_H

#include <stddef.h>

#include "hmc_error.h"
#include "hmc_qp.h"
#include "hmc_schedule.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Largest horizon K (number of predicted states). May be overridden at compile time with
 * -DHMC_MAX_HORIZON=..., identically for every translation unit (struct sizes depend on it). */
#ifndef HMC_MAX_HORIZON
#define HMC_MAX_HORIZON 128
#endif
/* Largest number of controls K - 1 (HMC_MAX_HORIZON is also set by hmc_qp.h). */
#define HMC_MAX_N (HMC_MAX_HORIZON - 1)
/* HMC_MAX_HORIZON of the FMU builds (HMController, HumanDriver): their modelDescription.xml
 * arrays hold HMC_FMU_MAX_HORIZON - 1 values, and hm_controller/ccore/build.py compiles them
 * with -DHMC_MAX_HORIZON=HMC_FMU_MAX_HORIZON. */
#define HMC_FMU_MAX_HORIZON 64

/* Return codes HMC_OK, HMC_ERR_PARAM, HMC_ERR_INPUT, HMC_ERR_NUMERIC, HMC_ERR_STATE: hmc_error.h. */

/* ---- QP status (hmc_result.status), as hm_controller.qp.STATUS_* ----------------------- */
/* Chosen from the predicted violations (hmc_violated_count), as qp.hard_status: a step with
 * violations is never OPTIMAL. */
#define HMC_STATUS_OPTIMAL 0  /* the hard constrained QP was solved; no bound is violated */
#define HMC_STATUS_SOFTENED 1 /* hard QP infeasible: general rows softened (exact L1 penalty); the
                                 violations (possibly none) are what the slacks relaxed and the
                                 bounds the machine cannot influence */
#define HMC_STATUS_FALLBACK 2 /* softened QP failed too: full braking u_m = u_min (or -9 m/s^2) */
#define HMC_STATUS_UNENFORCEABLE 3 /* the hard QP was solved, but the prediction violates bounds
                                      that no U_m can change (rows whose coefficients in U_m
                                      vanish, e.g. alpha_h = 1 over the horizon): the violations name only those */

/* Length of message buffers that always suffice. */
#define HMC_MSG_LEN 256

/* ---- parameters ------------------------------------------------------------------------ */

/* Forms of the machine's time-headway gap policy (hmc_weights.headway_form,
 * hm_controller.params.HEADWAY_FORMS; docs/conventions.md, section 9): the gap error
 * g_k - gap_ref - headway v_k along the predicted own speed, or with v_1 held over the horizon. */
#define HMC_HEADWAY_PREDICTED 0
#define HMC_HEADWAY_FROZEN 1
/* Largest time headway [s] (hm_controller.params.MAX_HEADWAY). */
#define HMC_MAX_HEADWAY 100.0

/* Quadratic weights and gap reference of one player (Eqs. (15)-(16) human, (38)-(39) machine).
 * The terminal weights apply to x_K; set them equal to q_v, q_g for "same as running"
 * (hm_controller.params.Weights with q_*_terminal = None). */
typedef struct {
    double q_v;          /* weight on dv [1/(m/s)^2], finite, >= 0 */
    double q_g;          /* weight on g - gap_ref [1/m^2], finite, >= 0 */
    double r;            /* weight on the player's own command [1/(m/s^2)^2], finite, > 0 */
    double gap_ref;      /* desired gap [m], finite, >= 0 (with headway > 0: the standstill gap) */
    double q_v_terminal; /* terminal weight on dv [1/(m/s)^2], finite, >= 0 */
    double q_g_terminal; /* terminal weight on the gap error [1/m^2], finite, >= 0 */
    double headway;      /* time headway h [s] in [0, HMC_MAX_HEADWAY]: gap error g - gap_ref - h v
                            (docs/conventions.md, section 9); 0: constant spacing. Machine only:
                            the human's must be 0 */
    int headway_form;    /* HMC_HEADWAY_PREDICTED or HMC_HEADWAY_FROZEN */
} hmc_weights;

/* Constraints of the machine QP (hm_controller.params.Constraints). Any bound may be
 * -INFINITY/+INFINITY (switched off); NaN is rejected. [u_min, u_max] and [a_min, a_max] must
 * contain 0; lower <= upper. */
typedef struct {
    double u_min, u_max;  /* bounds on the machine command u_{m,k} [m/s^2] (Eq. (37)) */
    double a_min, a_max;  /* bounds on the fused acceleration alpha_h u_h + alpha_m u_m [m/s^2] */
    double gap_min;       /* minimum predicted gap on x_2..x_K [m] (Eq. (36)) */
    double v_min, v_max;  /* bounds on the predicted own speed on x_2..x_K [m/s] (Eq. (36)) */
    double soft_penalty;  /* L1 penalty rho on the slacks when softened [per slack unit], > 0 */
} hmc_constraints;

/* Authority schedules (kinds HMC_SCHED_*, hmc_schedule_config, hmc_schedule and their
 * functions): hmc_schedule.h. */

/* Configuration of one shared controller (hm_controller.controller.ControllerConfig). */
typedef struct {
    double dt;           /* control interval [s], finite, > 0 */
    int horizon;         /* K, number of predicted states, in [2, HMC_MAX_HORIZON] */
    hmc_weights human;   /* human model of Theorem 1 */
    hmc_weights machine; /* machine objective, Eq. (34) */
    hmc_constraints cons;
    hmc_schedule_config schedule;
    int qp_max_iter;     /* active-set iteration limit per QP, >= 0 (0: 10 (variables + rows) + 100);
                            a small limit forces the softened / fallback paths (tests) */
} hmc_config;

/* Fill `cfg` with the Python defaults: dt = 0.1 s, K = 30, human (q_v 1, q_g 0.1, r 1,
 * gap_ref 20 m), machine (q_v 1, q_g 0.01, r 1, gap_ref 20 m), terminals equal to running
 * weights, no constraints (all bounds infinite, soft_penalty 1e4), constant alpha_h = 0. */
void hmc_config_default(hmc_config *cfg);

/* Check a configuration. Returns HMC_OK, or HMC_ERR_PARAM with a message in msg (if msg is not
 * NULL and len > 0) naming the parameter, the expected range and the value, e.g.
 * "human.r must lie in (0, inf), got -1". */
int hmc_config_check(const hmc_config *cfg, char *msg, size_t len);

/* ---- Theorem 1 on its own: the human's reaction (for the HumanDriver FMU) --------------- */

/* The human's commands u_{h,1..K-1} of Eq. (18)/(44) (Theorem 1, Eqs. (19)-(26)) answering the
 * machine plan U_m, rolled out from x_1 = [dv, gap] along the dynamics
 * x_{k+1} = A x_k + B (alpha_h u_h + alpha_m u_m) + C a^p_k (hm_controller.human.HumanReaction.rollout).
 *   dt [s] > 0; horizon K in [2, HMC_MAX_HORIZON]; human: weights (gap_ref ignored, see gap_ref);
 *   alpha_h[0..K-2] in [0, 1]; dv [m/s], gap [m] finite; U_m[0..K-2] [m/s^2] finite;
 *   gap_ref [m] finite: the human's gap reference g_h^ref;
 *   a_p[0..K-2] [m/s^2]: predecessor accelerations, or NULL for the human's own model (no preview);
 *   U_h[0..K-2] (out) [m/s^2]; X (out, may be NULL): 2K values [dv_1, g_1, dv_2, g_2, ...].
 * Returns HMC_OK, HMC_ERR_PARAM / HMC_ERR_INPUT (message), or HMC_ERR_NUMERIC. */
int hmc_human_rollout(double dt, int horizon, const hmc_weights *human, const double *alpha_h,
                      double dv, double gap, const double *U_m, double gap_ref, const double *a_p,
                      double *U_h, double *X, char *msg, size_t len);

/* Theorem 1's first command u_{h,1} [m/s^2] (Eq. (18): K_{h,1} x_1 + P_{h,1} u_{m,1} + S_{h,1})
 * for the authority sequence alpha_h[0..K-2], state (dv [m/s], gap [m]), machine plan
 * U_m[0..K-2] [m/s^2] and gap reference gap_ref [m]: what the MPC human driver answers the
 * machine's announced plan with (docs/simulation_loop.md step 3). No preview. Output in *u_h1. */
int hmc_human_first_command(double dt, int horizon, const hmc_weights *human,
                            const double *alpha_h, double dv, double gap, const double *U_m,
                            double gap_ref, double *u_h1, char *msg, size_t len);

/* ---- the shared controller ------------------------------------------------------------- */

/* Result of one step (hm_controller.controller.StepResult). Arrays hold n = K - 1 values
 * (states K values); entries beyond are unspecified. */
typedef struct {
    int n;                       /* K - 1 */
    double u_m;                  /* machine command u_{m,1} [m/s^2] */
    double u_h_pred;             /* predicted human reaction u_{h,1} (Theorem 1) [m/s^2] */
    double u_driver;             /* driver command used in the fusion [m/s^2] */
    double u;                    /* fused command alpha_h u_driver + (1 - alpha_h) u_m, Eq. (6) [m/s^2] */
    double alpha_h;              /* human share at this step [-] */
    double plan[HMC_MAX_N];      /* plan to broadcast: predicted fused accelerations u_1..u_{K-1} [m/s^2] */
    double machine_plan[HMC_MAX_N]; /* U_m = u_{m,1..K-1} [m/s^2] */
    double human_plan[HMC_MAX_N];   /* predicted u_{h,1..K-1} (Eq. (44)) [m/s^2] */
    double alphas[HMC_MAX_N];    /* alpha_{h,1..K-1} used [-] */
    double states_dv[HMC_MAX_HORIZON];  /* predicted dv_1..dv_K [m/s] */
    double states_gap[HMC_MAX_HORIZON]; /* predicted g_1..g_K [m] */
    int status;                  /* HMC_STATUS_* */
    int n_active;                /* number of active constraints (|multiplier| > 1e-10; when
                                    softened only the bounds on u_m count, as in qp.py) */
    int n_violated;              /* predicted constraint violations beyond 1e-7 (qp.violated_names);
                                    0 if and only if OPTIMAL, or SOFTENED / FALLBACK meeting every bound */
    int iterations;              /* active-set iterations of the last QP solved */
    double slack_a, slack_gap, slack_v; /* slacks when softened [m/s^2], [m], [m/s]; else 0 */
} hmc_result;

/* Theorem 1 gains for one authority sequence (scalar form, B = [-dt, 0]^T): per step i,
 * K_h = [k0, k1] (Eq. (20)), P_h (Eq. (21)), T = -H_h B_h[0] (Eq. (47), S_h = T F_{k+1}[0]),
 * N = [[n00, n01], [dt, 1]] (Eq. (23)), c = N^T D_{k+1} B_m (the column added to F, Eq. (26)),
 * ell = T phi_{k+1}[0] (reference part of S_h per metre of g_h^ref). Private. */
typedef struct {
    int n;
    double dt, qg, qg_terminal;
    double alpha[HMC_MAX_N];
    double k0[HMC_MAX_N], k1[HMC_MAX_N], P[HMC_MAX_N], T[HMC_MAX_N];
    double n00[HMC_MAX_N], n01[HMC_MAX_N], c0[HMC_MAX_N], c1[HMC_MAX_N], ell[HMC_MAX_N];
} hmc_gains;

/* Per-step workspace of the controller (private). */
typedef struct {
    double x0d[HMC_MAX_HORIZON], x0g[HMC_MAX_HORIZON], v0[HMC_MAX_HORIZON]; /* U = 0 part */
    double fused0[HMC_MAX_N], zy[HMC_MAX_N], fused[HMC_MAX_N];
    double c[HMC_QP_MAX_NV], lb[HMC_QP_MAX_NV], ub[HMC_QP_MAX_NV];
    double lo[HMC_QP_MAX_M], hi[HMC_QP_MAX_M];
    int row_slack[HMC_QP_MAX_M];
    int warm_qp[HMC_QP_MAX_NV];
    int warm_new[HMC_QP_MAX_NV];
    int soft_new[HMC_QP_MAX_NV];
    int viol[HMC_QP_MAX_M];
    int act[HMC_QP_MAX_NV];
    int rebuilt;                 /* this step rebuilt the condensation (a new alpha) */
} hmc_step_work;

/* The controller: configuration, schedule state, the condensation cached for the last alpha
 * sequence (Theorem 1 gains, Hessian factor, constraint rows), the previous active set (warm
 * start) and the QP workspace. Plain data without pointers: copyable with memcpy. Treat the
 * fields as private; they are here only so that the size is known at compile time. */
typedef struct {
    int initialised;             /* magic value once hmc_controller_init succeeded */
    hmc_config cfg;
    hmc_schedule sched;
    int n;                       /* K - 1 */
    /* --- cache for one alpha sequence (rebuilt when alpha changes) --- */
    int have_cache;
    hmc_gains g;
    double W[HMC_MAX_N * HMC_MAX_N];      /* w_i = alpha_h L_i + alpha_m e_i (row-major, ld n;
                                             upper triangular: the strict lower part is not set) */
    double Lh[HMC_MAX_N * HMC_MAX_N];     /* Cholesky factor R of the condensed Hessian, H = R^T R (upper) */
    double Lh_inv[HMC_MAX_N];             /* 1 / R_kk (the QP's triangular solves multiply) */
    double Uf[HMC_MAX_N * HMC_MAX_N];     /* fused-acceleration rows Uf_U (row-major, ld n) */
    double XUg[HMC_MAX_HORIZON * HMC_MAX_N]; /* gap rows X_U[s][1], s = 0..n (ld n) */
    double XUv[HMC_MAX_HORIZON * HMC_MAX_N]; /* speed rows V_U[s], s = 0..n (ld n) */
    double scratch[2 * HMC_MAX_HORIZON * HMC_MAX_N]; /* condensation temporaries */
    int m;                       /* number of general QP rows */
    int row_kind[HMC_QP_MAX_M];  /* 0 fused accel, 1 gap, 2 speed */
    int row_step[HMC_QP_MAX_M];  /* step index i (control i, or state i + 1) */
    int row_of[3][HMC_MAX_N];    /* QP row of (kind, step), or -1 if dropped / absent */
    int kind_on[3];              /* kind has a finite bound */
    int n_kinds;                 /* number of distinct row kinds present (slacks when softened) */
    int kind_slack[3];           /* slack index of each kind or -1 */
    /* --- warm start: previous active set as codes ((kind + 1) HMC_MAX_N + step) 2 + side --- */
    int n_warm;
    int warm[HMC_QP_MAX_NV];
    int n_soft_warm;             /* active set of the last softened solve (same codes) */
    int soft_warm[HMC_QP_MAX_NV];
    int n_last_active;           /* active constraints of the last step (same codes) */
    int last_active[HMC_QP_MAX_NV];
    int n_last_violated;         /* violated constraints of the last step (same codes) */
    int last_violated[HMC_QP_MAX_M];
    int qp_factor_valid;         /* qp's active set and factors belong to the cached condensation */
    int have_prev;               /* the last step succeeded: prev_x, pred_x are set */
    double prev_x[3];            /* its measured dv = v_p - v [m/s], gap [m], speed v [m/s] */
    double pred_x[3];            /* and its prediction of them one step ahead */
    hmc_step_work sw;
    hmc_qp_work qp;
    char msg[HMC_MSG_LEN];       /* last error message */
} hmc_controller;

/* Bytes of one hmc_controller (the binding and the FMU may allocate by this). */
size_t hmc_controller_size(void);
/* HMC_MAX_HORIZON of this build. */
int hmc_max_horizon(void);

/* Initialise a controller (user-allocated, e.g. by the FMU's allocator) from a configuration.
 * Returns HMC_OK or HMC_ERR_PARAM with the message in msg (and in c->msg). */
int hmc_controller_init(hmc_controller *c, const hmc_config *cfg, char *msg, size_t len);
/* Convenience: malloc + init; NULL on failure (message in msg). Free with hmc_controller_destroy. */
hmc_controller *hmc_controller_create(const hmc_config *cfg, char *msg, size_t len);
void hmc_controller_destroy(hmc_controller *c);
/* Forget the warm start, the cache and the schedule's latch (SharedController.reset). */
void hmc_controller_reset(hmc_controller *c);
/* Copy the whole state (FMU get/set state): memcpy of sizeof(hmc_controller). */
void hmc_controller_copy(hmc_controller *dst, const hmc_controller *src);
/* Change the schedule's takeover time t_takeover [s] (the FMU's takeover request), for the
 * DIRECT and LINEAR schedules and the inner schedule of GAP_AWARE. Returns HMC_ERR_INPUT if
 * not finite. The condensation cache is keyed by the alpha values, so this is always safe. */
int hmc_controller_set_takeover(hmc_controller *c, double t_takeover);

/* One control step (SharedController.step):
 *   t [s], speed v [m/s], pred_speed v_p [m/s], gap [m]: finite;
 *   u_driver [m/s^2]: the driver's current command, used if have_driver != 0 (finite); else the
 *     predicted reaction u_{h,1} is used;
 *   preview: the predecessor's plan aligned with this step, K - 1 values [m/s^2], or NULL (zeros);
 *   res (out).
 * Updates the schedule (gap-aware latch), rebuilds the condensation if alpha changed, solves the
 * constrained QP warm-started from the previous active set, fuses (Eq. (6)).
 * Returns HMC_OK, or HMC_ERR_INPUT / HMC_ERR_NUMERIC / HMC_ERR_STATE with a message available
 * from hmc_last_error(c); on error *res is not written (state: see the design rules above). */
int hmc_step(hmc_controller *c, double t, double speed, double pred_speed, double gap,
             double u_driver, int have_driver, const double *preview, hmc_result *res);

/* As hmc_step, but with the authority sequence alpha_{h,1..K-1} given explicitly in
 * alpha[0..K-2] (each in [0, 1]) instead of asking the schedule (whose latch is then not
 * updated); alpha == NULL is hmc_step. For tests and for masters that own the schedule. */
int hmc_step_alpha(hmc_controller *c, double t, double speed, double pred_speed, double gap,
                   double u_driver, int have_driver, const double *preview, const double *alpha,
                   hmc_result *res);

/* Last error message of this controller ("" if none). */
const char *hmc_last_error(const hmc_controller *c);

/* Number of active constraints of the last step and the name of the i-th one, as in
 * hm_controller.qp ("u_max[3]", "a_min[0]", "gap_min[4]", "v_max[2]"; index i is the control
 * step i + 1 for u and a, the state i + 2 for gap and v). Returns HMC_OK or HMC_ERR_INPUT. */
int hmc_active_count(const hmc_controller *c);
int hmc_active_name(const hmc_controller *c, int i, char *buf, size_t len);
/* The same for the predicted violations beyond 1e-7 of the last step, named as
 * hm_controller.qp.violated_names ("a_max[0]", "gap_min[4]", "v_min[2]"). */
int hmc_violated_count(const hmc_controller *c);
int hmc_violated_name(const hmc_controller *c, int i, char *buf, size_t len);

#ifdef __cplusplus
}
#endif
#endif /* HMC_CORE_H */
