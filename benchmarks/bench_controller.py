"""Benchmark of one SharedController step per backend (C core, Python), with cvxpy and DAQP on the same QPs.

Cases, each at horizon ``K = 30`` and ``K = 100``, timed through :meth:`SharedController.step`
(so the Python wrapper of the C backend counts):

(a) ``alpha`` unchanged from the previous step (constant schedule), constraints configured but
    inactive: the cached factorisation / DAQP workspace is reused;
(b) a new ``alpha`` every step (linear gradient during the ramp): Theorem 1 recursion,
    condensation and QP set-up every step;
(c) constraints active (a braking predecessor close ahead), ``alpha`` unchanged.

For the first steps of (a)-(c) the same condensed QPs (each with its own authority sequence)
are also solved by cvxpy with Parameters (DPP, one compiled problem, Clarabel): the gradient and
bounds are Parameters, and in (b) the Hessian factor and constraint matrix as well,
and by a cold ``daqp.solve`` call, so the ratios compare like with like. Medians
over repeated steps; run it on a quiet machine, the ratios matter more than the absolute times.
``hmcacc bench`` (:mod:`benchmarks.cli`) runs it for one backend or both side by side.
"""

from __future__ import annotations

import logging
import math
import time

import numpy as np

from hm_controller import (ConstantAuthority, ConstrainedGMPC, Constraints, ControllerConfig,
                           LinearGradient, SharedController, Weights)
from hm_controller.core.controller import condensed_cached
from hm_controller.core.gmpc import param_vector

__all__ = ["run", "format_table", "format_ratios", "cases_json", "TARGETS_US", "C_TARGET_US"]

log = logging.getLogger(__name__)

#: Targets of the Python backend at K = 30 [us] and its minimum speed-up over cvxpy.
TARGETS_US = {"a": 30.0, "b": 300.0, "c": 100.0}
CVXPY_MIN_RATIO = 20.0
#: Target of the C backend at K = 30 in every case [us] (through SharedController.step).
C_TARGET_US = 30.0

HUMAN = Weights(q_v=0.5, q_g=0.1, r=1.0, gap_ref=25.0, name="human")
MACHINE = Weights(q_v=2.0, q_g=0.02, r=0.5, gap_ref=10.0, name="machine")
CONS = Constraints(u_min=-6.0, u_max=2.0, a_min=-6.0, a_max=2.0, gap_min=2.0, v_min=0.0, v_max=40.0)


def _scenario(case: str, k: int, n: int, rng):
    """Measured data of step ``k``: (t, v, v_p, gap, u_driver, preview)."""
    if case == "c":      # predecessor brakes close ahead: gap and fused-acceleration bounds active
        prev = np.where(np.arange(n) < 15, -4.0, 0.0)          # brakes for 1.5 s, then holds
        return 0.1 * k, 15.0, 14.0 + 0.01 * rng.normal(), 8.0, -1.0, prev
    return (0.1 * k, 15.0 + 0.1 * rng.normal(), 15.0 + 0.1 * rng.normal(), 10.0 + rng.normal(),
            0.1 * rng.normal(), 0.2 * rng.normal(size=n))


def _median_us(times) -> float:
    return float(np.median(times) * 1e6)


def _cvxpy_problem(cond, cm, vary: bool):
    """The condensed QP as one DPP cvxpy problem.

    With ``vary`` the Hessian factor and the constraint matrix are Parameters too (the authority
    changes every step); otherwise they are constants of the compiled problem (a constant
    authority, as a cvxpy user would write it).
    """
    import cvxpy as cp
    n, m = cond.n, cm.m
    u = cp.Variable(n)
    Lt = cp.Parameter((n, n)) if vary else np.linalg.cholesky(cond.H).T
    f = cp.Parameter(n)
    ulo, uhi = cp.Parameter(n), cp.Parameter(n)
    cons = [u >= ulo, u <= uhi]
    A = lo = hi = None
    if m:
        A = cp.Parameter((m, n)) if vary else cm.A
        lo, hi = cp.Parameter(m), cp.Parameter(m)
        cons += [A @ u >= lo, A @ u <= hi]
    prob = cp.Problem(cp.Minimize(0.5 * cp.sum_squares(Lt @ u) + f @ u), cons)
    return prob, u, (Lt, f, ulo, uhi, A, lo, hi)


#: Finite stand-in for absent bounds in cvxpy (a Parameter cannot be infinite).
_BIG = 1e6


def _time_cvxpy(qps, vary: bool, solver="CLARABEL"):
    m = qps[0][1].m
    prob, u, (Lt, f, ulo, uhi, A, lo, hi) = _cvxpy_problem(qps[0][0], qps[0][1], vary)
    times, sols = [], []
    for cond, cm, p in qps:
        if vary:
            Lt.value = np.linalg.cholesky(cond.H).T
        f.value = cond.Fp @ p
        ulo.value, uhi.value = np.clip(cm.u_lo, -_BIG, _BIG), np.clip(cm.u_hi, -_BIG, _BIG)
        if m:
            shift = cm.Ap @ p
            if vary:
                A.value = cm.A
            lo.value = np.clip(cm.lo - shift, -_BIG, _BIG)
            hi.value = np.clip(cm.hi - shift, -_BIG, _BIG)
        t0 = time.perf_counter()
        prob.solve(solver=solver)
        times.append(time.perf_counter() - t0)
        sols.append(None if u.value is None or prob.status != "optimal" else np.array(u.value))
    return times[1:] or times, sols


def _time_daqp(qps):
    import daqp
    times, sols = [], []
    for cond, cm, p in qps:
        A = cm.A if cm.m else np.zeros((0, cond.n))
        H = np.array(cond.H)            # DAQP needs a writable Hessian; the condensation is read-only
        t0 = time.perf_counter()
        f = cond.Fp @ p
        bu, bl = cm.bounds(p)
        x, _, flag, _ = daqp.solve(H, f, A, bu, bl, np.zeros(cond.n + cm.m, dtype=np.int32))
        times.append(time.perf_counter() - t0)
        sols.append(np.asarray(x) if flag == 1 else None)     # infeasible hard QP: no solution
    return times, sols


def run(horizons=(30, 100), steps: int = 300, cvxpy_steps: int = 40, seed: int = 0, backend: str = "python",
        compare: bool = True) -> dict:
    """Measure the three cases for each horizon with one backend.

    Parameters
    ----------
    horizons : tuple of int
        Horizons ``K``.
    steps : int
        Timed steps per case (after one warm-up step).
    cvxpy_steps : int
        Steps whose QPs are also solved by cvxpy and DAQP.
    seed : int
        Seed of the measured data.
    backend : {"python", "c"}
        :class:`SharedController`'s backend.
    compare : bool
        Time cvxpy and DAQP on the same QPs (their figures are ``nan`` otherwise).

    Returns
    -------
    dict
        ``{K: {case: {"step_us": median [us], ...}}}``.
    """
    out = {}
    for K in horizons:
        cfg = ControllerConfig(dt=0.1, horizon=K, human=HUMAN, machine=MACHINE, constraints=CONS)
        n = K - 1
        row = {}
        for case in ("a", "b", "c"):
            rng = np.random.default_rng(seed)
            if case == "b":
                sched = LinearGradient(t_takeover=0.0, ramp_time=2.0 * steps * cfg.dt)   # new alpha every step
            else:
                sched = ConstantAuthority(0.3)
            ctl = SharedController(cfg, sched, backend=backend)
            data = [_scenario(case, k, n, rng) for k in range(steps + 1)]
            ctl.step(*data[0][:5], preview=data[0][5])        # warm-up (builds the first factorisation)
            times, statuses, actives, ps, alphas, ours = [], [], 0, [], [], []
            for k in range(1, steps + 1):
                t, v, vp, g, ud, prev = data[k]
                t0 = time.perf_counter()
                res = ctl.step(t, v, vp, g, ud, prev)
                times.append(time.perf_counter() - t0)
                statuses.append(res.status)
                actives += bool(res.active)
                if k <= cvxpy_steps:
                    ps.append(param_vector(K, (vp - v, g), HUMAN.gap_ref, MACHINE.gap_ref, prev, v))
                    alphas.append(res.alphas)
                    ours.append(res.machine_plan)
            step_us = _median_us(times)
            softened = sum(s == "softened" for s in statuses)
            r = {"step_us": step_us, "backend": backend, "steps_with_active": actives, "steps": steps,
                 "steps_softened": softened, "status": max(set(statuses), key=statuses.count),
                 "cvxpy_us": math.nan, "daqp_cold_us": math.nan, "ratio_cvxpy": math.nan, "ratio_daqp": math.nan,
                 "max_diff_cvxpy": math.nan, "max_diff_daqp": math.nan}
            if compare:
                # the same per-step QPs (each with its own alpha) for cvxpy and DAQP
                qps = []
                for alpha, p in zip(alphas, ps):
                    solver = ConstrainedGMPC(condensed_cached(cfg, alpha), cfg.constraints)
                    qps.append((solver.cond, solver.cm, p))
                cv_t, cv_sol = _time_cvxpy(qps, vary=(case == "b"))
                dq_t, dq_sol = _time_daqp(qps)
                r.update(cvxpy_us=_median_us(cv_t), daqp_cold_us=_median_us(dq_t),
                         ratio_cvxpy=_median_us(cv_t) / step_us, ratio_daqp=_median_us(dq_t) / step_us,
                         max_diff_cvxpy=_max_diff(ours, cv_sol), max_diff_daqp=_max_diff(ours, dq_sol))
            row[case] = r
        out[K] = row
    return out


def _max_diff(ours, theirs) -> float:
    return max((float(np.max(np.abs(a - b))) for a, b in zip(ours, theirs) if b is not None), default=math.nan)


def cases_json(results) -> dict:
    """``{"cases": [{"case", "horizon", "backend", "median_us", ...}, ...]}`` of :func:`run` results.

    Parameters
    ----------
    results : iterable of dict
        Results of :func:`run` (one per backend).
    """
    cases = []
    for res in results:
        for K, row in res.items():
            for case, r in row.items():
                extra = {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()
                         if k not in ("step_us", "backend")}
                cases.append({"case": case, "horizon": K, "backend": r["backend"], "median_us": r["step_us"],
                              **extra})
    return {"cases": cases}


def format_ratios(res_c: dict, res_py: dict) -> str:
    """Side-by-side table of the C and Python backends' medians and their ratio."""
    lines = ["case  K    C[us]  target  Python[us]  Python/C", "-" * 46]
    for K, row in res_c.items():
        for case, r in row.items():
            py = res_py[K][case]["step_us"]
            tgt = f"{C_TARGET_US:6.0f}" if K == 30 else "     -"
            lines.append(f"({case})  {K:<4d} {r['step_us']:6.1f}  {tgt}  {py:10.1f}  {py / r['step_us']:8.1f}")
    lines.append(f"Target of the C backend at K=30: <= {C_TARGET_US:.0f} us in every case "
                 "(through SharedController.step).")
    return "\n".join(lines)


def format_table(res: dict) -> str:
    """Human-readable table of one :func:`run` result, with the targets of its backend."""
    backend = next(iter(next(iter(res.values())).values()))["backend"]
    targets = {c: C_TARGET_US for c in "abc"} if backend == "c" else TARGETS_US
    lines = [f"backend {backend}",
             "case  K    step[us]  target  cvxpy[us]  x-cvxpy  daqp-cold[us]  x-daqp  active/steps  soft  |dU| cvxpy  |dU| daqp",
             "-" * 118]
    for K, row in res.items():
        for case, r in row.items():
            tgt = f"{targets[case]:6.0f}" if K == 30 else "     -"
            lines.append(f"({case})  {K:<4d} {r['step_us']:8.1f}  {tgt}  {r['cvxpy_us']:9.1f}  {r['ratio_cvxpy']:7.1f}"
                         f"  {r['daqp_cold_us']:13.1f}  {r['ratio_daqp']:6.2f}  {r['steps_with_active']:5d}/{r['steps']:<6d}"
                         f"  {r['steps_softened']:4d}"
                         f"  {r['max_diff_cvxpy']:10.1e}  {r['max_diff_daqp']:9.1e}")
    lines.append("(a) alpha unchanged, constraints inactive; (b) new alpha every step; (c) constraints active.")
    lines.append("soft: steps whose hard QP was infeasible (softened); cvxpy/DAQP errors exclude those steps.")
    lines.append(f"Targets at K=30: (a) <= {targets['a']:.0f} us, (b) <= {targets['b']:.0f} us, "
                 f"(c) <= {targets['c']:.0f} us; >= {CVXPY_MIN_RATIO:.0f}x faster than cvxpy (Clarabel, DPP).")
    return "\n".join(lines)
