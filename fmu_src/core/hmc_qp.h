/*
 * hmc_qp.h -- dense strictly convex QP by the Goldfarb-Idnani dual active-set method.
 *
 *   min_z 0.5 z^T G z + c^T z   s.t.  lb <= z <= ub,   lo_j <= a_j^T z_b (+ s_{k(j)}) ... see below
 *
 * with z = [z_b; z_s] (nb base variables, ns >= 0 slack variables), G = blockdiag(R^T R, w I)
 * (R the upper Cholesky factor of the base Hessian; L = R^T below; w > 0), and general rows over
 * the base variables. In the hard form (ns = 0, row_slack = NULL) row j is
 * lo_j <= a_j^T z_b <= hi_j. In the softened form (hm_controller.qp.ConstrainedGMPC._solve_soft)
 * each row j owns the slack s = z_s[row_slack[j]]: a_j^T z_b + s >= lo_j and a_j^T z_b - s <= hi_j.
 *
 * Method (Goldfarb & Idnani, Math. Prog. 27 (1983) 1-33), in range-space form: with
 * V = L^{-1} N_act = Q1 T (Q1 orthonormal columns, kept explicitly with re-orthogonalisation;
 * T upper triangular, w->R in the workspace), the primal step is z = L^{-T} (v - Q1 Q1^T v) and
 * the dual step r = T^{-1} Q1^T v for the violated constraint's v = L^{-1} n+. Cost per iteration
 * O(nv^2 + nv q) plus one evaluation of all rows (a callback can make it cheaper than m nb).
 * Warm start: the constraints of a previous active set are factorised first (or the previous
 * factors are kept, keep_factor), their multipliers computed, negative ones dropped until dual
 * feasible, then the dual iterations start there. The solves L^{-1} n of the warm constraints
 * are done together (one pass over L for all right-hand sides). With a new L (direct_warm),
 * the warm constraints are first solved through the Cholesky factor of their Gram matrix
 * N^T G^{-1} N, negative multipliers dropped one at a time; that ends the solve when its end
 * point is the optimum (nothing violated, no refinement needed), without Q1 and T. At the end
 * the solution is corrected by one step of iterative refinement of the KKT system on the final
 * active set when it can matter: in the softened form, for multipliers above 1e3, or when an
 * active constraint is off its bound by more than 1e-13 (1 + |b|).
 *
 * Bounds may be +-INFINITY. No allocation: the workspace is a fixed-size struct.
 */
#ifndef HMC_QP_H
#define HMC_QP_H

#ifndef HMC_MAX_HORIZON
#define HMC_MAX_HORIZON 128
#endif
/* Largest number of variables (K - 1 controls + 3 slacks) and of general rows (3 (K - 1)). */
#define HMC_QP_MAX_NV (HMC_MAX_HORIZON + 2)
#define HMC_QP_MAX_M (3 * (HMC_MAX_HORIZON - 1))

/* Solver status. */
#define HMC_QP_OPTIMAL 0
#define HMC_QP_INFEASIBLE 1
#define HMC_QP_MAXITER 2   /* iteration limit or numerical breakdown */

/* Relative feasibility tolerance: constraint n^T z >= b counts as violated when
 * n^T z - b < -HMC_QP_FEAS_TOL (1 + |b|). */
#define HMC_QP_FEAS_TOL 1e-11
/* A constraint is linearly dependent on the active ones when |(I - Q1 Q1^T) v| <= this |v|. */
#define HMC_QP_DEP_TOL 1e-10

/* Constraint codes: code = 2 k + side; k < nv: bound on variable k; k >= nv: row k - nv;
 * side 0: lower bound (>= lo), side 1: upper bound (<= hi). */
#define HMC_QP_CODE(k, side) (2 * (k) + (side))

/* Values of all rows at base point zb: val[j] = a_j^T zb, j = 0..m-1. */
typedef void (*hmc_qp_rowval_fn)(const void *ctx, const double *zb, double *val);

typedef struct {
    int nb, ns;                 /* base and slack variables; nv = nb + ns <= HMC_QP_MAX_NV */
    const double *R;            /* upper Cholesky factor of the base Hessian (H = R^T R), row-major */
    int ldr;                    /* leading dimension of R */
    const double *rinv;         /* 1 / R_kk, nb values, or NULL (then computed where needed) */
    double slack_w;             /* Hessian diagonal of the slacks, > 0 */
    const double *c;            /* linear term, nv */
    const double *lb, *ub;      /* simple bounds, nv (may be infinite) */
    int m;                      /* general rows, <= HMC_QP_MAX_M */
    const double *const *rows;  /* rows[j] points at a_j (nb values) */
    const double *row_norm;     /* |a_j|, m; or NULL: computed for the violated rows only */
    const double *lo, *hi;      /* row bounds, m (may be infinite) */
    const int *row_slack;       /* slack index of each row (softened form) or NULL */
    hmc_qp_rowval_fn rowval;    /* fast evaluation of all rows, or NULL (dense product) */
    const void *ctx;            /* context of rowval */
    int max_iter;               /* iteration limit (<= 0: default 10 (nv + m) + 100) */
    int keep_factor;            /* nonzero: the workspace's active set and factors (w->q, w->active,
                                   w->Q, w->R) come from the last solve of a problem with the same
                                   nb, ns, L and rows: start from them (the warm list is ignored) */
    int direct_warm;            /* nonzero (hard form, a new L): try the direct warm start (Gram
                                   matrix of the warm constraints); a solve that ends there keeps
                                   no Q1, R factors (w->factor_ok = 0) */
} hmc_qp_problem;

/* Workspace and solution (fixed size, no pointers: copyable). */
typedef struct {
    double x[HMC_QP_MAX_NV];                  /* solution z */
    double u[HMC_QP_MAX_NV];                  /* multipliers of the active constraints (>= 0) */
    int active[HMC_QP_MAX_NV];                /* codes of the active constraints */
    int q;                                    /* number of active constraints */
    int iterations;
    int status;                               /* HMC_QP_* */
    int factor_ok;                            /* Q, R factorise the final active set (a start
                                                 for keep_factor); 0 after a direct warm start */
    double Q[HMC_QP_MAX_NV * HMC_QP_MAX_NV];  /* Q1 columns (column-major, ld nv) */
    double R[HMC_QP_MAX_NV * HMC_QP_MAX_NV];  /* R (column-major, ld nv) */
    double x0[HMC_QP_MAX_NV], v[HMC_QP_MAX_NV], y[HMC_QP_MAX_NV], z[HMC_QP_MAX_NV];
    double d[HMC_QP_MAX_NV], r[HMC_QP_MAX_NV], t[HMC_QP_MAX_NV];
    double val[HMC_QP_MAX_M];
    double Vw[HMC_QP_MAX_NV * HMC_QP_MAX_NV]; /* warm start: L^{-1} n of the warm constraints
                                                 (row-major, one column per constraint) */
    signed char state[HMC_QP_MAX_NV + HMC_QP_MAX_M]; /* 0 inactive, 1 lower, 2 upper active */
} hmc_qp_work;

/* Solve; warm[0..n_warm-1] are constraint codes to start from (may be NULL / 0; invalid or
 * dependent codes are skipped). Returns the status (also in w->status). */
int hmc_qp_solve(const hmc_qp_problem *P, hmc_qp_work *w, const int *warm, int n_warm);

/* Cholesky factorisation A = R^T R in place of the symmetric positive definite n x n matrix A
 * (row-major, leading dimension lda; the upper triangle is read and overwritten with R, the
 * strict lower triangle is neither read nor written). Returns 0, or -1 if not positive definite / not finite. */
int hmc_cholesky_upper(double *A, int n, int lda);

#endif /* HMC_QP_H */
