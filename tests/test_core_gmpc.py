"""Theorem 2: condensed vs literal KKT solution; the constrained QP's KKT conditions."""

import math

import numpy as np
import pytest
from conftest import random_weights

from hm_controller import CondensedGMPC, ConstrainedGMPC, Constraints, PairModel, param_vector
from hm_controller.core.reference import condensed_reference, theorem2_kkt


def instance(rng, K, varying=True):
    model = PairModel(rng.uniform(0.05, 0.3))
    hw, mw = random_weights(rng, "human"), random_weights(rng, "machine")
    alpha = rng.uniform(0, 1, K - 1) if varying else rng.uniform(0, 1)
    x1 = np.array([rng.normal(scale=2), rng.uniform(3, 40)])
    ap = rng.normal(scale=1.5, size=K - 1)
    return model, hw, mw, alpha, x1, ap


@pytest.mark.parametrize("K", [2, 3, 8, 30, 60])
def test_condensed_equals_theorem2(rng, K):
    for _ in range(6):
        model, hw, mw, alpha, x1, ap = instance(rng, K)
        lit = theorem2_kkt(model, alpha, hw, mw, K, x1, ap)
        cond = CondensedGMPC.build(model, alpha, hw, mw, K)
        p = param_vector(K, x1, hw.gap_ref, mw.gap_ref, ap)
        U = cond.solve_unconstrained(p)
        scale = max(1.0, np.max(np.abs(lit.U_m)))
        assert np.max(np.abs(U - lit.U_m)) < 1e-9 * scale
        assert np.max(np.abs(cond.states(U, p) - lit.X)) < 1e-9 * max(1.0, np.max(np.abs(lit.X)))
        assert np.max(np.abs(cond.human_commands(U, p) - lit.U_h)) < 1e-9 * scale


def test_condensed_prediction_is_the_rollout(rng):
    """States/commands of the condensation equal a rollout of Eq. (40) with the reaction function."""
    K = 20
    model, hw, mw, alpha, x1, ap = instance(rng, K)
    cond = CondensedGMPC.build(model, alpha, hw, mw, K)
    U = rng.normal(size=K - 1)
    p = param_vector(K, x1, hw.gap_ref, mw.gap_ref, ap, speed=17.0)
    X, U_h = cond.reaction.rollout(x1, U, a_p=ap)
    assert np.allclose(cond.states(U, p), X, atol=1e-11)
    assert np.allclose(cond.human_commands(U, p), U_h, atol=1e-11)
    u = alpha * U_h + (1 - alpha) * U
    assert np.allclose(cond.fused(U, p), u, atol=1e-12)
    assert np.allclose(cond.speeds(U, p), 17.0 + model.dt * np.concatenate([[0], np.cumsum(u)]), atol=1e-11)


def test_hessian_is_true_cost(rng):
    """0.5 U'HU + f'U differs from the machine cost (34) evaluated on the rollout by a constant."""
    K = 12
    model, hw, mw, alpha, x1, ap = instance(rng, K)
    cond = CondensedGMPC.build(model, alpha, hw, mw, K)
    p = param_vector(K, x1, hw.gap_ref, mw.gap_ref, ap)

    def J(U):
        X, _ = cond.reaction.rollout(x1, U, a_p=ap)
        xr = np.array([0, mw.gap_ref])
        c = sum(0.5 * (X[k] - xr) @ mw.Q @ (X[k] - xr) for k in range(1, K - 1))
        c += 0.5 * (X[-1] - xr) @ mw.Q_terminal @ (X[-1] - xr)
        return c + 0.5 * mw.r * U @ U
    U1, U2 = rng.normal(size=K - 1), rng.normal(size=K - 1)
    assert J(U1) - cond.cost(U1, p) == pytest.approx(J(U2) - cond.cost(U2, p), abs=1e-8)


def kkt_residuals(cond, cm, U, lam_b, lam_r, p):
    """Stationarity, primal feasibility, complementarity, dual sign of the constrained QP."""
    if lam_r.size == 0:              # no row multiplier reported: all zero
        lam_r = np.zeros(cm.m)
    grad = cond.H @ U + cond.Fp @ p
    stat = grad + lam_b + (cm.A.T @ lam_r if cm.m else 0.0)
    rows = cm.A @ U + cm.Ap @ p if cm.m else np.zeros(0)
    feas = max(0.0, np.max(cm.u_lo - U), np.max(U - cm.u_hi),
               np.max(cm.lo - rows, initial=0), np.max(rows - cm.hi, initial=0))
    comp = 0.0
    for lam, val, lo, hi in ((lam_b, U, cm.u_lo, cm.u_hi), (lam_r, rows, cm.lo, cm.hi)):
        for j in range(lam.size):
            if lam[j] > 0:
                comp = max(comp, lam[j] * abs(hi[j] - val[j]) if math.isfinite(hi[j]) else lam[j])
            elif lam[j] < 0:
                comp = max(comp, -lam[j] * abs(val[j] - lo[j]) if math.isfinite(lo[j]) else -lam[j])
    return np.max(np.abs(stat)), feas, comp


def test_constrained_kkt(rng):
    K, n_active = 30, 0
    for trial in range(60):
        model, hw, mw, alpha, x1, ap = instance(rng, K)
        cons = Constraints(u_min=-rng.uniform(0.5, 4), u_max=rng.uniform(0.5, 3), a_min=-rng.uniform(1, 5),
                           a_max=rng.uniform(0.5, 3), gap_min=rng.uniform(0, 5), v_min=0.0, v_max=40.0)
        cond = CondensedGMPC.build(model, alpha, hw, mw, K)
        solver = ConstrainedGMPC(cond, cons)
        p = param_vector(K, x1, hw.gap_ref, mw.gap_ref, ap, speed=rng.uniform(5, 30))
        res = solver.solve(p)
        if res.status != "optimal":
            continue
        n_active += bool(res.active)
        stat, feas, comp = kkt_residuals(cond, solver.cm, res.U_m, res.lam_bounds, res.lam_rows, p)
        assert stat < 1e-8 and feas < 1e-8 and comp < 1e-8, (trial, stat, feas, comp)
    assert n_active >= 20


def test_unconstrained_equals_constrained_when_inactive(rng):
    K = 25
    model, hw, mw, alpha, x1, ap = instance(rng, K)
    cond = CondensedGMPC.build(model, alpha, hw, mw, K)
    p = param_vector(K, x1, hw.gap_ref, mw.gap_ref, ap, speed=20.0)
    U0 = cond.solve_unconstrained(p)
    loose = Constraints(u_min=-100, u_max=100, a_min=-100, a_max=100, gap_min=-1e3, v_min=-1e3, v_max=1e3)
    res = ConstrainedGMPC(cond, loose).solve(p)
    lit = theorem2_kkt(model, alpha, hw, mw, K, x1, ap)
    assert res.status == "optimal" and res.active == ()
    assert np.max(np.abs(res.U_m - U0)) < 1e-9
    assert np.max(np.abs(res.U_m - lit.U_m)) < 1e-9


def test_infeasible_gap_is_softened_never_nan():
    """Predecessor brakes at -8 m/s^2 from a short gap: the gap bound cannot hold."""
    K = 30
    from hm_controller import Weights
    model = PairModel(0.1)
    hw = Weights(1, 0.2, 1, 25, name="human")
    mw = Weights(2, 0.02, 0.5, 15, name="machine")
    cons = Constraints(u_min=-3, u_max=2, a_min=-4, a_max=2, gap_min=5)
    cond = CondensedGMPC.build(model, 0.3, hw, mw, K)
    p = param_vector(K, [-3.0, 8.0], hw.gap_ref, mw.gap_ref, np.full(K - 1, -8.0), speed=20.0)
    res = ConstrainedGMPC(cond, cons).solve(p)
    assert res.status == "softened"
    assert any(v.startswith("gap_min") for v in res.violated)
    assert np.all(np.isfinite(res.U_m))
    assert np.all(res.U_m >= -3 - 1e-9) and np.all(res.U_m <= 2 + 1e-9)


@pytest.mark.parametrize("K", [2, 4, 31, 90])
def test_fast_condensation_equals_reference(rng, K):
    model, hw, mw, alpha, x1, ap = instance(rng, K)
    from hm_controller import human_reaction
    react = human_reaction(model, alpha, hw, K)
    fast = CondensedGMPC.from_reaction(model, react, mw)
    ref = condensed_reference(model, react, mw)
    for name in ("X_U", "X_p", "Uh_U", "Uh_p", "Uf_U", "Uf_p", "V_U", "V_p", "H", "Fp"):
        a, b = getattr(fast, name), ref[name]
        assert np.max(np.abs(a - b)) <= 1e-10 * max(1.0, np.max(np.abs(b))), name


def test_infeasible_at_setup_is_softened():
    """A step whose hard QP DAQP already rejects while setting up (found by the C-core fuzz)."""
    import json
    from pathlib import Path

    from hm_controller import ConstrainedGMPC, Weights
    d = json.loads((Path(__file__).parent / "data" / "gmpc_daqp_setup_infeasible.json").read_text())
    hw, mw = Weights(**d["human"]), Weights(**d["machine"])
    cons = Constraints(**d["constraints"])
    model = PairModel(d["dt"])
    K = d["horizon"]
    cond = CondensedGMPC.build(model, d["alpha"], hw, mw, K)
    p = param_vector(K, (d["pred_speed"] - d["speed"], d["gap"]), hw.gap_ref, mw.gap_ref, d["preview"],
                     d["speed"])
    res = ConstrainedGMPC(cond, cons).solve(p)
    assert res.status == "softened"
    assert np.all(np.isfinite(res.U_m)) and res.violated
    assert all(n.split("[")[0] in {"a_min", "a_max", "gap_min", "v_min", "v_max"} for n in res.violated)


def _array_state(obj):
    """Copies of the array attributes of a dataclass instance, and its attribute names."""
    return {k: np.array(v) for k, v in vars(obj).items() if isinstance(v, np.ndarray)}, set(vars(obj))


def test_cached_condensation_is_immutable_under_solves(rng):
    """The condensation shared through condensed_cached is read-only, and solving with it (first
    solve, warm explicit law, DAQP with active constraints, softened) leaves it unchanged."""
    import dataclasses

    from hm_controller import ControllerConfig, Weights
    from hm_controller.core.controller import condensed_cached
    K = 30
    hw = Weights(1, 0.2, 1, 25, name="human")
    mw = Weights(2, 0.02, 0.5, 15, name="machine")
    cons = Constraints(u_min=-3, u_max=2, a_min=-4, a_max=2, gap_min=5, v_min=0.0, v_max=40.0)
    cfg = ControllerConfig(dt=0.1, horizon=K, human=hw, machine=mw, constraints=cons)
    alpha = rng.uniform(0.1, 0.5, K - 1)
    cond = condensed_cached(cfg, alpha)
    before = [_array_state(cond), _array_state(cond.reaction), _array_state(cond.machine)]
    for obj in (cond, cond.reaction):
        for name, value in vars(obj).items():
            if isinstance(value, np.ndarray):
                assert not value.flags.writeable, name
    ps = [param_vector(K, [0.2, 20.0], hw.gap_ref, mw.gap_ref, rng.normal(scale=0.2, size=K - 1), 20.0),
          param_vector(K, [-1.0, 10.0], hw.gap_ref, mw.gap_ref,
                       np.where(np.arange(K - 1) < 15, -2.0, 0.0), 15.0),
          param_vector(K, [-3.0, 8.0], hw.gap_ref, mw.gap_ref, np.full(K - 1, -8.0), 20.0)]
    statuses = set()
    for _ in range(2):
        solver = ConstrainedGMPC(condensed_cached(cfg, alpha), cons)
        for p in ps + ps:
            res = solver.solve(p)
            statuses.add((res.status, bool(res.active)))
    assert {("optimal", False), ("optimal", True), ("softened", True)} <= statuses
    assert condensed_cached(cfg, alpha) is cond
    after = [_array_state(cond), _array_state(cond.reaction), _array_state(cond.machine)]
    for (arr_b, names_b), (arr_a, names_a) in zip(before, after):
        assert names_a == names_b                      # nothing cached on the instance
        for k in arr_b:
            assert np.array_equal(arr_a[k], arr_b[k]), k
    with pytest.raises(ValueError):
        cond.M[0, 0] = 1.0
    with pytest.raises(ValueError):
        cond.reaction.L[0, 0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        cond.H = np.eye(K - 1)


def test_residuals_agree_with_constraint_rows(rng):
    """The residuals of the predictions (qp.residuals) equal those of the assembled QP rows."""
    from hm_controller.core.qp import RESIDUAL_NAMES, ConstraintMatrices, residuals, violated_names
    K = 20
    model, hw, mw, alpha, x1, ap = instance(rng, K)
    cons = Constraints(u_min=-2.0, u_max=1.0, a_min=-3.0, a_max=1.5, gap_min=x1[1] - 1.0,
                       v_min=14.0, v_max=16.0)
    cond = CondensedGMPC.build(model, alpha, hw, mw, K)
    cm = ConstraintMatrices.build(cond, cons)
    p = param_vector(K, x1, hw.gap_ref, mw.gap_ref, ap, speed=15.0)
    U = rng.normal(scale=2.0, size=K - 1)
    r = residuals(cons, cond.predict(U, p))
    assert r.shape == (7, K - 1)
    assert np.allclose(r[0], cons.u_min - U) and np.allclose(r[1], U - cons.u_max)
    rows = cm.A @ U + cm.Ap @ p
    lower = {"a": "a_min", "gap_min": "gap_min", "v": "v_min"}
    upper = {"a": "a_max", "v": "v_max"}
    for j, name in enumerate(cm.names):
        label, i = name.split("[")[0], int(name.split("[")[1][:-1])
        assert r[RESIDUAL_NAMES.index(lower[label]), i] == pytest.approx(cm.lo[j] - rows[j], abs=1e-9)
        if label in upper:
            assert r[RESIDUAL_NAMES.index(upper[label]), i] == pytest.approx(rows[j] - cm.hi[j], abs=1e-9)
    names = violated_names(r)
    assert names and len(names) == int((r > 1e-7).sum())
    assert all(r[RESIDUAL_NAMES.index(nm.split("[")[0]), int(nm.split("[")[1][:-1])] > 1e-7 for nm in names)
