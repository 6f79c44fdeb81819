"""The machine's time-headway gap policy (docs/conventions.md, section 8.3): condensation, LTI model.

Checks by independent routes: the condensed QP's minimiser against the cost (34) evaluated on
the human reaction's own rollout (Theorem 1) with the speeds integrated from the fused plan; the
frozen form against constant spacing with the reference moved to ``g0 + h v_1``; the LTI follower
against the step-by-step simulator.
"""

from dataclasses import replace

import numpy as np
import pytest
from conftest import random_weights

from hm_controller import CondensedGMPC, PairModel, param_vector
from hm_controller.core.controller import ControllerConfig
from hm_controller.core.equilibrium import equilibrium_gap
from hm_controller.core.params import Weights
from hm_controller.studies.presets import get_preset
from hm_controller.validation import ParameterError
from hm_controller.verification.agreement import lti_vs_simulator_preset
from hm_controller.verification.lti import follower_lti


def headway_machine(rng, form, h=None):
    w = random_weights(rng, "machine")
    return replace(w, q_g=rng.uniform(0.5, 10.0), gap_ref=rng.uniform(1.0, 5.0),
                   headway=rng.uniform(0.3, 2.0) if h is None else h, headway_form=form)


def rollout_cost(cond, mw, x1, v1, ap, U):
    """Machine cost (34) on x_2..x_K from the reaction's rollout and the integrated speeds."""
    dt = cond.model.dt
    X, U_h = cond.reaction.rollout(x1, U, a_p=ap)
    u = cond.alpha_h * U_h + (1 - cond.alpha_h) * U
    v = v1 + dt * np.concatenate([[0.0], np.cumsum(u)])
    s = v if mw.headway_form == "predicted" else np.full(v.size, v1)
    e = X[:, 1] - mw.gap_ref - mw.headway * s
    qv = np.full(v.size, mw.q_v)
    qg = np.full(v.size, mw.q_g)
    qv[-1], qg[-1] = mw.Q_terminal[0, 0], mw.Q_terminal[1, 1]
    return 0.5 * (np.sum(qv[1:] * X[1:, 0] ** 2) + np.sum(qg[1:] * e[1:] ** 2) + mw.r * U @ U)


@pytest.mark.parametrize("form", ["predicted", "frozen"])
@pytest.mark.parametrize("K", [2, 5, 20])
def test_minimiser_is_stationary_for_the_true_cost(rng, form, K):
    for _ in range(3):
        model = PairModel(rng.uniform(0.05, 0.3))
        hw, mw = random_weights(rng, "human"), headway_machine(rng, form)
        alpha = rng.uniform(0, 1, K - 1)
        x1 = np.array([rng.normal(scale=2), rng.uniform(3, 40)])
        v1 = rng.uniform(0.0, 30.0)
        ap = rng.normal(scale=1.5, size=K - 1)
        cond = CondensedGMPC.build(model, alpha, hw, mw, K)
        p = param_vector(K, x1, hw.gap_ref, mw.gap_ref, ap, speed=v1)
        U = cond.solve_unconstrained(p)
        # the cost is quadratic: central differences are exact up to rounding
        eps = 1e-4
        E = np.eye(K - 1) * eps
        grad = np.array([rollout_cost(cond, mw, x1, v1, ap, U + E[i]) - rollout_cost(cond, mw, x1, v1, ap, U - E[i])
                         for i in range(K - 1)]) / (2 * eps)
        scale = 1.0 + abs(rollout_cost(cond, mw, x1, v1, ap, U))
        assert np.max(np.abs(grad)) < 1e-6 * scale
        # and the condensed cost differs from the true one by a constant only
        V = rng.normal(size=K - 1)
        d_true = rollout_cost(cond, mw, x1, v1, ap, V) - rollout_cost(cond, mw, x1, v1, ap, U)
        assert abs((cond.cost(V, p) - cond.cost(U, p)) - d_true) < 1e-8 * scale


def test_frozen_headway_is_constant_spacing_at_the_moved_reference(rng):
    K = 15
    model = PairModel(0.1)
    hw, mw = random_weights(rng, "human"), headway_machine(rng, "frozen")
    cs = replace(mw, headway=0.0)
    alpha = rng.uniform(0, 1, K - 1)
    hwy = CondensedGMPC.build(model, alpha, hw, mw, K)
    const = CondensedGMPC.build(model, alpha, hw, cs, K)
    for v1 in (0.0, 7.5, 25.0):
        x1 = np.array([rng.normal(), rng.uniform(3, 30)])
        ap = rng.normal(size=K - 1)
        U1 = hwy.solve_unconstrained(param_vector(K, x1, hw.gap_ref, mw.gap_ref, ap, speed=v1))
        U2 = const.solve_unconstrained(param_vector(K, x1, hw.gap_ref, mw.gap_reference(v1), ap, speed=v1))
        assert np.max(np.abs(U1 - U2)) < 1e-10 * max(1.0, np.max(np.abs(U2)))


def test_predicted_headway_differs_from_frozen(rng):
    """The two forms are different laws (the predicted speed reacts to the plan itself)."""
    K = 15
    model = PairModel(0.1)
    hw = random_weights(rng, "human")
    mp = headway_machine(rng, "predicted", h=1.0)
    mf = replace(mp, headway_form="frozen")
    alpha = np.full(K - 1, 0.3)
    p = param_vector(K, [0.5, 12.0], hw.gap_ref, mp.gap_ref, None, speed=10.0)
    Up = CondensedGMPC.build(model, alpha, hw, mp, K).solve_unconstrained(p)
    Uf = CondensedGMPC.build(model, alpha, hw, mf, K).solve_unconstrained(p)
    assert np.max(np.abs(Up - Uf)) > 1e-3


def test_equilibrium_gap_follows_the_headway():
    """At alpha_h = 0 the machine alone keeps g0 + h v: the equilibrium gap grows by h per m/s."""
    P = get_preset("headway")
    cfg = P.controller
    m = cfg.machine
    g10, _ = equilibrium_gap(cfg, 0.0, 10.0)
    g20, _ = equilibrium_gap(cfg, 0.0, 20.0)
    assert abs(g10 - m.gap_reference(10.0)) < 1e-9
    assert abs((g20 - g10) - 10.0 * m.headway) < 1e-9
    # with the human's share it lies between the two references
    g, _ = equilibrium_gap(cfg, 0.5, 10.0)
    lo, hi = sorted((m.gap_reference(10.0), cfg.human.gap_ref))
    assert lo < g < hi


@pytest.mark.parametrize("bad", [dict(headway=-0.1), dict(headway=float("nan")), dict(headway=1e3),
                                 dict(headway_form="sometimes"), dict(headway_form=None)])
def test_bad_headway_is_refused(bad):
    with pytest.raises(ParameterError, match="headway"):
        Weights(q_v=1.0, q_g=1.0, r=1.0, gap_ref=2.0, name="machine", **bad)


def test_human_headway_is_refused():
    hw = Weights(q_v=1.0, q_g=1.0, r=1.0, gap_ref=2.0, headway=1.0, name="human")
    with pytest.raises(ParameterError, match="human.headway"):
        ControllerConfig(human=hw)


def test_weights_from_dict_reads_the_headway():
    w = Weights.from_dict({"q_v": 1, "q_g": 2, "r": 3, "gap_ref": 2.0, "headway": 0.75, "headway_form": "frozen"},
                          "machine")
    assert (w.headway, w.headway_form) == (0.75, "frozen")
    assert w.gap_reference(10.0) == 9.5


@pytest.mark.parametrize("form", ["frozen", "predicted"])
@pytest.mark.parametrize("alpha", [0.0, 0.5])
def test_lti_with_speed_state_matches_simulator(form, alpha):
    P = get_preset("headway")
    P = P.with_controller(machine=replace(P.controller.machine, headway_form=form))
    out = lti_vs_simulator_preset(P, alpha, n_steps=200, n_cav=3)
    assert not out["collision"]
    assert out["max"] < 1e-9, out
    assert out["gap_ptp"] > 0.5


def test_lti_speed_state_and_cruise_mode():
    """The speed is the last state; A has the eigenvalues of poles() plus one exact 1."""
    P = get_preset("headway")
    from hm_controller.verification.agreement import loop_from_preset
    sys = follower_lti(P.controller, 0.3, loop_from_preset(P))
    assert sys.speed_index == sys.nstates - 1
    ev = np.linalg.eigvals(sys.A)
    po = sys.poles()
    assert po.size == ev.size - 1
    assert np.min(np.abs(ev - 1.0)) < 1e-12
    # every pole of poles() is an eigenvalue of A, and what is left out is the 1
    rest = list(ev)
    for z in po:
        rest.pop(int(np.argmin(np.abs(np.array(rest) - z))))
    assert abs(rest[0] - 1.0) < 1e-9
    assert sys.is_stable()
    # a paper (constant-spacing) machine has no speed state
    assert follower_lti(get_preset("paper").controller, 0.3, loop_from_preset(P)).speed_index is None


# --- the `headway` preset: its calibration targets and the agreement with simulation ---------

@pytest.fixture(scope="module")
def band_alpha():
    """The sampled alpha*_band of the headway preset (dense grid, bisection to 2e-3)."""
    from hm_controller.verification.agreement import loop_from_preset
    from hm_controller.verification.bounds import alpha_star
    P = get_preset("headway")
    r = alpha_star(P.controller, loop_from_preset(P), criterion="band", certify=False, tol=2e-3, scan_step=0.1)
    return P, r.value


def test_headway_preset_is_band_stable_beyond_one_half(band_alpha):
    _, a = band_alpha
    assert a is not None and a >= 0.5


def test_headway_preset_case1_contrast_and_case3_safety(band_alpha):
    """Direct takeover brakes hard, the linear ramp does not; Case 3 keeps gap_safe up to alpha*_band."""
    from hm_controller.sim.measures import min_gap
    from hm_controller.studies.scenarios import case1, case3, run_scenario
    P, a_star = band_alpha
    mins = {}
    for s in ("direct", "linear"):
        r = run_scenario(P, case1(P, s), n_upstream=0)
        mins[s] = float(np.min(r.a[:, r.cav]))
    assert mins["direct"] < P.hard_brake <= mins["linear"], mins
    for a in (0.0, 0.3, a_star):
        r = run_scenario(P, case3(P, a), n_upstream=0)
        assert r.collision is None, a
        assert float(np.min(min_gap(r.gap[:, r.cav]))) >= P.gap_safe, a


def test_far_platoon_theta_brackets_the_band_alpha(band_alpha):
    """At the witness frequency (the band peak of rho at alpha*_band + 0.05), the far pairs of a
    12-CAV platoon shrink the oscillation at alpha*_band - 0.02 and grow it at alpha*_band + 0.05,
    within 3 % of the analytic rho (docs/conventions.md, section 7.2)."""
    from hm_controller.verification.agreement import TOL_THETA, far_theta, loop_from_preset
    from hm_controller.verification.bounds import band_sup
    P, a_star = band_alpha
    hi, lo = a_star + 0.05, a_star - 0.02
    _, theta_w = band_sup(follower_lti(P.controller, hi, loop_from_preset(P)))
    period = 2 * np.pi * P.dt / theta_w
    c2 = P.case2
    Q = replace(P, case2=replace(c2, period=period, duration=max(c2.duration, c2.t_start + (c2.eval_periods + 2) * period)))
    rows = {a: far_theta(Q, a, n_cav=12) for a in (lo, hi)}
    for a, r in rows.items():
        assert r["linear"], r
        assert r["rel_error"] <= TOL_THETA, r
    assert max(rows[lo]["theta_far"]) < 1.0 < min(rows[hi]["theta_far"]), rows


@pytest.mark.parametrize("who,field,value", [("machine", "headway", 100.5), ("machine", "headway", -1.0),
                                             ("machine", "headway", -2.5e-4), ("human", "headway", 1.0)])
def test_c_core_refuses_the_same_headways_with_the_same_message(who, field, value):
    """hmc_config_check and the Python parameters name the parameter, the range and the value alike."""
    import shutil
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed: the C core cannot be built")
    from hm_controller.ccore import binding as cb
    cfg = cb.config_struct(ControllerConfig())
    setattr(getattr(cfg, who), field, value)
    with pytest.raises(ParameterError) as c_err:
        cb.check_config(cfg)
    with pytest.raises(ParameterError) as py_err:
        w = Weights(q_v=1.0, q_g=1.0, r=1.0, gap_ref=2.0, name=who, **{field: value})
        ControllerConfig(**{who: w})
    assert str(c_err.value) == str(py_err.value)


def test_c_core_refuses_an_unknown_headway_form():
    import shutil
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed: the C core cannot be built")
    from hm_controller.ccore import binding as cb
    from hm_controller.ccore.params import HEADWAY_FORM_CODES
    cfg = cb.config_struct(ControllerConfig())
    cfg.machine.headway_form = max(HEADWAY_FORM_CODES.values()) + 1
    with pytest.raises(ParameterError, match="machine.headway_form must be"):
        cb.check_config(cfg)


def test_headway_preset_names_its_cruise_gap():
    """The preset's CACC gap is the machine's reference at the cruise speed; the rest is `paper`."""
    P, paper = get_preset("headway"), get_preset("paper")
    m = P.controller.machine
    assert m.has_headway and m.gap_ref == P.standstill_gap
    assert P.cacc_gap == pytest.approx(m.gap_reference(P.cruise_speed))
    assert P.controller.human == paper.controller.human
    assert replace(P, name="paper", controller=paper.controller, cacc_headway=paper.cacc_headway) == paper
