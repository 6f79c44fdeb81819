"""The follower LTI model (verification.lti) against a literal run of docs/simulation_loop.md.

The reference below drives :class:`SharedController` step by step (the nonlinear code path:
schedule, cached condensed QP, ``shift_plan``, the driver's delay line, the actuator lag, forward
Euler on absolute positions and speeds), so it shares nothing with the LTI matrices but the
controller itself.
"""

import numpy as np
import pytest

from hm_controller.controller import ControllerConfig, SharedController, shift_plan
from hm_controller.equilibrium import equilibrium_gap
from hm_controller.params import Weights
from hm_controller.schedules import ConstantAuthority
from hm_controller.validation import ParameterError
from verification.lti import MONITORS, LoopParams, follower_lti, shift_matrix


def literal_platoon(cfg, alpha, loop, a_lead, n_cav, v0=20.0):
    """Literal per-step loop; returns plans (N, n_cav, K-1), accelerations and gaps (N, n_cav)."""
    dt, n = cfg.dt, cfg.horizon - 1
    r, d = loop.driver_delay, loop.v2v_delay
    beta = 1.0 if loop.tau_a == 0 else dt / loop.tau_a
    ctrls = [SharedController(cfg, ConstantAuthority(alpha)) for _ in range(n_cav)]
    gaps0, prev = [], None
    for _ in range(n_cav):
        g, plan = equilibrium_gap(cfg, alpha, v0, prev)
        gaps0.append(g)
        prev = shift_plan(plan, d, n)
    x = -np.concatenate([[0.0], np.cumsum(gaps0)])
    v = np.full(n_cav + 1, v0)
    a = np.zeros(n_cav + 1)
    plans = [[] for _ in range(n_cav + 1)]
    uh = [[] for _ in range(n_cav + 1)]
    N = len(a_lead)
    out_p, out_a, out_g = np.zeros((N, n_cav, n)), np.zeros((N, n_cav)), np.zeros((N, n_cav))
    for k in range(N):
        a_new = a.copy()
        for i in range(1, n_cav + 1):
            gap = x[i - 1] - x[i]
            pv = None if i == 1 else shift_plan(plans[i - 1][max(k - d, 0)], d, n)
            ud = None if r == 0 else (uh[i][k - r] if k >= r else (uh[i][0] if k else None))
            res = ctrls[i - 1].step(k * dt, v[i], v[i - 1], gap, ud, pv)
            if r and k == 0:          # the driver's step-0 value is the step-0 prediction
                res = ctrls[i - 1].step(0.0, v[i], v[i - 1], gap, res.u_h_pred, pv)
            uh[i].append(res.u_h_pred)
            plans[i].append(res.plan)
            a_new[i] = a[i] + beta * (res.u - a[i])
            out_p[k, i - 1], out_a[k, i - 1], out_g[k, i - 1] = res.plan, a_new[i], gap
        x = x + dt * v
        v = v + dt * np.concatenate([[a_lead[k]], a_new[1:]])
        a = a_new
    return out_p, out_a, out_g, np.array(gaps0)


@pytest.mark.parametrize("alpha,loop", [
    (0.3, LoopParams(driver_delay=8, v2v_delay=1, tau_a=0.3)),
    (0.7, LoopParams(driver_delay=3, v2v_delay=2, tau_a=0.0)),
    (0.0, LoopParams(driver_delay=0, v2v_delay=1, tau_a=0.5)),
])
def test_lti_matches_literal_loop(alpha, loop):
    cfg = ControllerConfig(dt=0.1, horizon=12,
                           human=Weights(1.0, 0.2, 1.0, 25.0, name="human"),
                           machine=Weights(1.0, 0.05, 0.5, 15.0, name="machine"))
    N, n_cav = 120, 3
    t = np.arange(N) * cfg.dt
    a_lead = 0.8 * np.sin(2 * np.pi * 0.25 * t) + 0.3 * (t > 4.0)
    P, Aa, Gp, gaps0 = literal_platoon(cfg, alpha, loop, a_lead, n_cav)
    m = follower_lti(cfg, alpha, loop)
    n = m.n
    W = np.zeros((N, n + 1))
    W[:, n] = a_lead
    plan0 = None
    for i in range(n_cav):
        Y, M, _ = m.simulate(m.initial_state(0.0, gaps0[i], 0.0, plan0), W)
        scale = 1.0 + np.max(np.abs(Gp[:, i]))
        assert np.max(np.abs(Y[:, :n] - P[:, i])) < 1e-9
        assert np.max(np.abs(Y[:, n] - Aa[:, i])) < 1e-9
        assert np.max(np.abs(M[:, MONITORS.index("gap")] - Gp[:, i])) < 1e-9 * scale
        W, plan0 = Y, Y[0, :n]
    # the run is not trivial: the gaps move by metres
    assert np.ptp(Gp[:, -1]) > 0.5


def test_shift_matrix_is_shift_plan():
    rng = np.random.default_rng(1)
    plan = rng.normal(size=9)
    for age in range(0, 12):
        assert np.array_equal(shift_matrix(9, age) @ plan, shift_plan(plan, age, 9))


def test_equilibrium_is_fixed_point():
    """At the equilibrium gap with a constant leader the affine model stays put."""
    cfg = ControllerConfig(horizon=15)
    loop = LoopParams(5, 1, 0.2)
    m = follower_lti(cfg, 0.4, loop)
    g, _ = equilibrium_gap(cfg, 0.4, 20.0)
    s0 = m.initial_state(0.0, g)
    s1, y = m.step(s0, np.zeros(m.n + 1))
    assert abs(y[-1]) < 1e-12
    assert np.allclose(s1[:3], s0[:3], atol=1e-12)


def test_bad_input():
    with pytest.raises(ParameterError, match="alpha_h"):
        follower_lti(ControllerConfig(), 1.2)
    with pytest.raises(ParameterError, match="driver_delay"):
        LoopParams(driver_delay=-1)
    with pytest.raises(ParameterError, match="tau_a"):
        LoopParams(tau_a=float("nan"))
