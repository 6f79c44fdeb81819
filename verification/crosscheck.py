"""Cross-checks of the Stackelberg QP: production solver vs literal Theorem 2 vs cvxpy.

For random instances (horizon, interval, authority sequence, weights, state, speed, preview;
a third with active constraints):

* **production**: :func:`hm_controller.core.controller.solve_gmpc` (condensed QP, DAQP);
* **literal Theorem 2**: :func:`hm_controller.core.reference.theorem2_kkt`, the KKT system (61) over
  ``(X, U_m, lambda)`` (only where no constraint is active: it has no inequality constraints);
* **cvxpy**: the machine's problem (34)-(40) stated over ``(X, U_m, U_h, v)`` *without condensing*:
  dynamics (40) with the preview ``C a^p``, the human reaction (44) as an equality constraint
  (``u_{h,k} = K_{h,k} x_k + L_k U_m + g_h^ref ell_k`` from :func:`hm_controller.core.human.human_reaction`),
  the cost (38)-(39) and the constraints (36)-(37) and the fused-acceleration bounds; solved by
  Clarabel with tight tolerances and by OSQP (polished, tight ``eps``).

And the human's reaction function (Theorem 1) against a cvxpy solve of the human's LQ problem
(13)-(17) for a random ``U_m``: without preview all commands ``u_{h,1..K-1}`` coincide; with a
preview the feedback law along the machine's predicted states (Eq. (44)) is checked by the
principle of optimality: ``u_{h,k}`` equals the first command of the human's problem restarted
at step ``k`` from the predicted state ``x_k`` (docs/conventions.md, section 3.3).
"""

from __future__ import annotations

import logging
import math
import time
import warnings
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from hm_controller.core.controller import ControllerConfig, solve_gmpc
from hm_controller.core.human import human_reaction
from hm_controller.core.params import Constraints, Weights
from hm_controller.core.qp import STATUS_OPTIMAL
from hm_controller.core.reference import theorem2_kkt
from hm_controller.validation import check_int_range

__all__ = ["Instance", "random_instance", "cvxpy_machine", "cvxpy_human", "run_crosscheck",
           "CLARABEL_OPTS", "OSQP_OPTS", "TOL_U_M", "TOL_HUMAN"]

log = logging.getLogger(__name__)

#: Agreement required in ``U_m`` [m/s^2] (cvxpy against the condensed Theorem 2).
TOL_U_M = 1e-6
#: Agreement required of the human reaction [m/s^2].
TOL_HUMAN = 1e-8
#: Clarabel with tight tolerances (at 1e-10 a weakly active bound was left 7e-6 off).
CLARABEL_OPTS = dict(tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12, tol_ktratio=1e-14,
                     max_iter=500)
#: OSQP polished with tight eps (defaults loose: errors up to 1e-1 with active bounds). Polishing needs more
#: refinement steps and a smaller regularisation than the defaults on instances with many active
#: rows (measured: 6e-6 error with the default polish, 8e-13 with these); tighter eps than 1e-9
#: makes the ADMM stall before polishing.
OSQP_OPTS = dict(eps_abs=1e-9, eps_rel=1e-9, polishing=True, polish_refine_iter=20, delta=1e-9,
                 max_iter=100000)


@dataclass(frozen=True)
class Instance:
    """One random problem.

    Attributes
    ----------
    config : ControllerConfig
        ``dt`` [s], horizon, weights, constraints.
    alpha : ndarray (K-1,)
        Human authority sequence [-].
    state : ndarray (2,)
        ``[dv, g]`` [m/s, m].
    speed : float
        Own speed [m/s].
    preview : ndarray (K-1,) or None
        Predecessor accelerations [m/s^2].
    """

    config: ControllerConfig
    alpha: np.ndarray
    state: np.ndarray
    speed: float
    preview: np.ndarray | None


def _weights(rng, name):
    return Weights(q_v=rng.uniform(0.05, 3.0), q_g=rng.uniform(0.005, 1.0), r=rng.uniform(0.2, 3.0),
                   gap_ref=rng.uniform(5.0, 40.0), q_v_terminal=rng.uniform(0.05, 5.0),
                   q_g_terminal=rng.uniform(0.005, 2.0), name=name)


def _alpha(rng, n):
    kind = rng.integers(4)
    if kind == 0:
        return np.full(n, rng.uniform(0, 1))
    if kind == 1:
        return rng.uniform(0, 1, n)
    if kind == 2:
        a, b = sorted(rng.uniform(0, 1, 2))
        return np.linspace(a, b, n)
    return np.full(n, float(rng.integers(2)))          # the extremes 0 and 1


def random_instance(rng: np.random.Generator, constrained: bool = False, max_tries: int = 50) -> Instance:
    """A random instance; ``constrained``: bounds cut the unconstrained solution (so some are active).

    Parameters
    ----------
    rng : numpy.random.Generator
    constrained : bool
        Draw bounds from the unconstrained solution so that the production QP has active
        constraints and stays feasible (status ``optimal``).
    """
    for _ in range(max_tries):
        K = int(rng.integers(4, 31))
        n = K - 1
        cfg = ControllerConfig(dt=float(rng.uniform(0.05, 0.2)), horizon=K,
                               human=_weights(rng, "human"), machine=_weights(rng, "machine"))
        alpha = _alpha(rng, n)
        state = np.array([rng.uniform(-4, 4), rng.uniform(3, 60)])
        speed = float(rng.uniform(3, 30))
        preview = None if rng.random() < 0.25 else rng.normal(0, 1.0, n)
        inst = Instance(cfg, alpha, state, speed, preview)
        if not constrained:
            return inst
        qp, _, plan, X = solve_gmpc(cfg, alpha, state, preview, speed)
        U = qp.U_m
        V = speed + cfg.dt * np.concatenate([[0.0], np.cumsum(plan)])
        kw = {}
        which = rng.choice(4, size=int(rng.integers(1, 4)), replace=False)
        f = rng.uniform(0.3, 0.9)
        if 0 in which:
            kw.update(u_min=min(f * U.min(), 0.0), u_max=max(f * U.max(), 0.0))
        if 1 in which:
            kw.update(a_min=min(f * plan.min(), 0.0), a_max=max(f * plan.max(), 0.0))
        if 2 in which:              # x_2 is fixed by x_1: keep the bound below it
            g = X[1:, 1]
            kw.update(gap_min=min(g.min() + (1 - f) * (g.max() - g.min()) * 0.3, g[0] - 0.1))
        if 3 in which:
            kw.update(v_max=V[1:].max() - (1 - f) * np.ptp(V[1:]) * 0.5)
        try:
            cons = Constraints(**kw)
        except ValueError:
            continue
        cfg_c = ControllerConfig(dt=cfg.dt, horizon=K, human=cfg.human, machine=cfg.machine, constraints=cons)
        qp_c = solve_gmpc(cfg_c, alpha, state, preview, speed)[0]
        if qp_c.status == STATUS_OPTIMAL and qp_c.active and not qp_c.violated:
            return Instance(cfg_c, alpha, state, speed, preview)
    raise RuntimeError("could not draw a feasible constrained instance")


def _solve(prob: cp.Problem, solver: str) -> None:
    """Solve with the tight options; an "inaccurate" status is accepted (the errors are measured)."""
    opts = {"CLARABEL": CLARABEL_OPTS, "OSQP": OSQP_OPTS}.get(solver, {})
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Solution may be inaccurate")
        prob.solve(solver=solver, **opts)
    if prob.status != cp.OPTIMAL:
        log.debug("cvxpy/%s status %s", solver, prob.status)


def cvxpy_machine(inst: Instance, solver: str = "CLARABEL") -> np.ndarray:
    """The machine's QP (34)-(40) over ``(X, U_m, U_h, v)`` in cvxpy; returns ``U_m`` [m/s^2].

    The human's reaction enters as the affine equality of Eq. (44) (Theorem 1's gains); nothing
    is condensed.
    """
    cfg = inst.config
    K, n, dt = cfg.horizon, cfg.horizon - 1, cfg.dt
    model = cfg.model
    A, B, C = model.A, model.B, model.C
    react = human_reaction(model, inst.alpha, cfg.human, K)
    a_p = np.zeros(n) if inst.preview is None else inst.preview
    alpha = inst.alpha
    X = cp.Variable((K, 2))
    Um = cp.Variable(n)
    Uh = cp.Variable(n)
    V = cp.Variable(K)
    fused = cp.multiply(alpha, Uh) + cp.multiply(1.0 - alpha, Um)
    cons = [X[0] == inst.state,
            X[1:] == X[:-1] @ A.T + cp.reshape(fused, (n, 1), order="C") @ B[None, :] + np.outer(a_p, C),
            Uh == cp.sum(cp.multiply(react.K_h, X[:-1]), axis=1) + react.L @ Um + cfg.human.gap_ref * react.ell,
            V[0] == inst.speed, V[1:] == V[:-1] + dt * fused]
    c = cfg.constraints
    if math.isfinite(c.u_min):
        cons.append(Um >= c.u_min)
    if math.isfinite(c.u_max):
        cons.append(Um <= c.u_max)
    if math.isfinite(c.a_min):
        cons.append(fused >= c.a_min)
    if math.isfinite(c.a_max):
        cons.append(fused <= c.a_max)
    if math.isfinite(c.gap_min):
        cons.append(X[1:, 1] >= c.gap_min)
    if math.isfinite(c.v_min):
        cons.append(V[1:] >= c.v_min)
    if math.isfinite(c.v_max):
        cons.append(V[1:] <= c.v_max)
    m = cfg.machine
    ref = np.array([0.0, m.gap_ref])
    E = X[1:-1] - ref[None, :]
    EK = X[-1] - ref
    cost = 0.5 * (m.q_v * cp.sum_squares(E[:, 0]) + m.q_g * cp.sum_squares(E[:, 1])
                  + m.Q_terminal[0, 0] * cp.square(EK[0]) + m.Q_terminal[1, 1] * cp.square(EK[1])
                  + m.r * cp.sum_squares(Um))
    prob = cp.Problem(cp.Minimize(cost), cons)
    _solve(prob, solver)
    if Um.value is None:
        raise RuntimeError(f"cvxpy/{solver} failed: {prob.status}")
    return np.asarray(Um.value, float)


def cvxpy_human(model, alpha, weights: Weights, x1, U_m, solver: str = "CLARABEL") -> np.ndarray:
    """The human's LQ problem (13)-(17) (no preview) solved directly in cvxpy; returns ``U_h`` [m/s^2].

    Parameters
    ----------
    model : PairModel
    alpha : ndarray (n,)
        ``alpha_{h,k}`` of the steps of this (possibly tail) problem [-].
    weights : Weights
        The human's weights and gap reference [m].
    x1 : array_like (2,)
        Initial state [m/s, m].
    U_m : array_like (n,)
        Announced machine sequence [m/s^2].
    """
    alpha = np.asarray(alpha, float)
    U_m = np.asarray(U_m, float)
    n = alpha.size
    A, B = model.A, model.B
    X = cp.Variable((n + 1, 2))
    Uh = cp.Variable(n)
    fused = cp.multiply(alpha, Uh) + (1.0 - alpha) * U_m
    cons = [X[0] == np.asarray(x1, float),
            X[1:] == X[:-1] @ A.T + cp.reshape(fused, (n, 1), order="C") @ B[None, :]]
    ref = np.array([0.0, weights.gap_ref])
    E = X[:-1] - ref[None, :]
    EK = X[-1] - ref
    QK = weights.Q_terminal
    cost = 0.5 * (weights.q_v * cp.sum_squares(E[:, 0]) + weights.q_g * cp.sum_squares(E[:, 1])
                  + QK[0, 0] * cp.square(EK[0]) + QK[1, 1] * cp.square(EK[1]) + weights.r * cp.sum_squares(Uh))
    prob = cp.Problem(cp.Minimize(cost), cons)
    _solve(prob, solver)
    if Uh.value is None:
        raise RuntimeError(f"cvxpy/{solver} failed on the human QP: {prob.status}")
    return np.asarray(Uh.value, float)


def run_crosscheck(n_instances: int = 210, seed: int = 4, solvers=("CLARABEL", "OSQP"),
                   n_tail: int = 5) -> dict:
    """Run all cross-checks on ``n_instances`` random instances (a third constrained).

    Parameters
    ----------
    n_instances : int
        Number of machine-QP instances (also human-QP instances), >= 3.
    seed : int
        Generator seed.
    solvers : tuple of str
        cvxpy solvers for the machine and the human QPs.
    n_tail : int
        Instances (with preview) on which the feedback law is checked by restarted tail problems.

    Returns
    -------
    dict
        Largest errors [m/s^2] per comparison, the counts, the tolerances, pass flags, time [s].
    """
    n_instances = check_int_range("n_instances", n_instances, 3)
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    err = {f"production_vs_{s.lower()}": 0.0 for s in solvers}
    err["production_vs_theorem2"] = 0.0
    err.update({f"human_vs_{s.lower()}": 0.0 for s in solvers})
    err["human_first_with_preview"] = 0.0
    err["human_feedback_law_tail"] = 0.0
    n_con = n_instances // 3
    n_active = 0
    worst = {}
    for i in range(n_instances):
        constrained = i < n_con
        inst = random_instance(rng, constrained)
        cfg = inst.config
        qp = solve_gmpc(cfg, inst.alpha, inst.state, inst.preview, inst.speed)[0]
        n_active += bool(qp.active)
        for s in solvers:
            e = float(np.max(np.abs(cvxpy_machine(inst, s) - qp.U_m)))
            key = f"production_vs_{s.lower()}"
            if e > err[key]:
                err[key], worst[key] = e, i
        if not qp.active:
            t2 = theorem2_kkt(cfg.model, inst.alpha, cfg.human, cfg.machine, cfg.horizon, inst.state, inst.preview)
            e = float(np.max(np.abs(t2.U_m - qp.U_m)))
            if e > err["production_vs_theorem2"]:
                err["production_vs_theorem2"], worst["production_vs_theorem2"] = e, i
        # human reaction: random announced U_m
        react = human_reaction(cfg.model, inst.alpha, cfg.human, cfg.horizon)
        U_m = rng.normal(0, 1.5, cfg.horizon - 1)
        _, Uh = react.rollout(inst.state, U_m)
        for s in solvers:
            e = float(np.max(np.abs(cvxpy_human(cfg.model, inst.alpha, cfg.human, inst.state, U_m, s) - Uh)))
            key = f"human_vs_{s.lower()}"
            if e > err[key]:
                err[key], worst[key] = e, i
        a_p = rng.normal(0, 1.0, cfg.horizon - 1)
        Xp, Uhp = react.rollout(inst.state, U_m, a_p=a_p)
        ref = cvxpy_human(cfg.model, inst.alpha, cfg.human, inst.state, U_m, solvers[0])
        err["human_first_with_preview"] = max(err["human_first_with_preview"], abs(float(ref[0] - Uhp[0])))
        if i < n_tail:
            for k in range(1, cfg.horizon - 1):
                tail = cvxpy_human(cfg.model, inst.alpha[k:], cfg.human, Xp[k], U_m[k:], solvers[0])
                err["human_feedback_law_tail"] = max(err["human_feedback_law_tail"], abs(float(tail[0] - Uhp[k])))
    tol = {k: (TOL_HUMAN if k.startswith("human") else TOL_U_M) for k in err}
    passed = {k: bool(err[k] <= tol[k]) for k in err}
    out = {"n_instances": n_instances, "n_constrained": n_con, "n_with_active_constraints": int(n_active),
           "n_tail_instances": min(n_tail, n_instances), "solvers": list(solvers), "max_error": err,
           "tolerance": tol, "passed": passed, "worst_instance": worst, "seed": seed,
           "seconds": time.perf_counter() - t0}
    log.info("cross-check: %s", err)
    return out
