"""The follower LTI model (verification.lti) against the platoon simulator (hm_controller.sim).

The simulator drives :class:`SharedController` step by step (schedule, cached condensed QP,
``shift_plan``, the driver's delay line, the actuator lag, forward Euler on absolute positions and
speeds), so it shares nothing with the LTI matrices but the controller itself.
"""

import numpy as np
import pytest

from hm_controller.controller import ControllerConfig, shift_plan
from hm_controller.equilibrium import equilibrium_gap
from hm_controller.params import Weights
from hm_controller.schedules import ConstantAuthority
from hm_controller.sim.drivers import DriverModel
from hm_controller.sim.platoon import simulate_follower
from hm_controller.sim.vehicles import VehicleModel
from hm_controller.validation import ParameterError
from verification.lti import MONITORS, LoopParams, follower_lti, shift_matrix


def run_both(cfg, alpha, loop, pred_speed, pred_plans, n_cav):
    """Simulator (hm_controller.sim.simulate_follower) and LTI model on the same input."""
    dt = cfg.dt
    res = simulate_follower(cfg, pred_speed, pred_plans, n_cav, schedule=lambda: ConstantAuthority(alpha),
                            driver=DriverModel("mpc", reaction_delay=loop.driver_delay * dt),
                            vehicle=VehicleModel(dt, loop.tau_a), v2v_delay=loop.v2v_delay)
    m = follower_lti(cfg, alpha, loop)
    n, N = m.n, len(pred_speed) - 1
    W = np.zeros((N, n + 1))
    W[:, n] = np.diff(pred_speed) / dt
    plan0 = None
    if pred_plans is not None:
        W[:, :n] = pred_plans
        plan0 = pred_plans[0]
    errs = []
    for i in range(n_cav):
        Y, M, _ = m.simulate(m.initial_state(0.0, res.initial_gaps[i], 0.0, plan0), W)
        errs.append((np.max(np.abs(Y[:, :n] - res.plans[:, i])),
                     np.max(np.abs(Y[:, n] - res.a[1:, i + 1])),
                     np.max(np.abs(M[:, MONITORS.index("gap")] - res.gap[:-1, i + 1]))))
        W = Y
        # the next CAV's queue starts with this CAV's equilibrium plan (simulate_follower's default)
        plan0 = _eq_plan(cfg, alpha, res, i, loop)
    return res, np.array(errs)


def _eq_plan(cfg, alpha, res, i, loop):
    from hm_controller.equilibrium import platoon_equilibrium
    _, plans = platoon_equilibrium(cfg, alpha, float(res.v[0, 0]), i + 1, loop.v2v_delay)
    return plans[i]


CFG = ControllerConfig(dt=0.1, horizon=12, human=Weights(1.0, 0.2, 1.0, 25.0, name="human"),
                       machine=Weights(1.0, 0.05, 0.5, 15.0, name="machine"))


@pytest.mark.parametrize("alpha,loop,with_plans", [
    (0.3, LoopParams(driver_delay=8, v2v_delay=1, tau_a=0.3), False),
    (0.7, LoopParams(driver_delay=3, v2v_delay=2, tau_a=0.0), True),
    (0.0, LoopParams(driver_delay=0, v2v_delay=1, tau_a=0.5), True),
])
def test_lti_matches_simulator(alpha, loop, with_plans):
    N, n_cav = 120, 3
    t = np.arange(N + 1) * CFG.dt
    v = 20.0 + 1.5 * np.sin(2 * np.pi * 0.25 * t) + 0.3 * np.maximum(t - 4.0, 0.0)
    plans = None
    if with_plans:
        rng = np.random.default_rng(7)
        plans = 0.5 * rng.normal(size=(N, CFG.horizon - 1))
    res, errs = run_both(CFG, alpha, loop, v, plans, n_cav)
    assert res.collision is None
    assert np.max(errs) < 1e-9, errs
    # the run is not trivial: the last gap moves by metres
    assert np.ptp(res.gap[:, -1]) > 0.5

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
