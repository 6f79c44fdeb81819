"""The follower LTI model (verification.lti) against the platoon simulator (hm_controller.sim).

The simulator drives :class:`SharedController` step by step (schedule, cached condensed QP,
``shift_plan``, the driver's delay line, the actuator lag, forward Euler on absolute positions and
speeds), so it shares nothing with the LTI matrices but the controller itself.
"""

import numpy as np
import pytest

from hm_controller.core.controller import ControllerConfig, shift_plan
from hm_controller.core.equilibrium import equilibrium_gap
from hm_controller.core.params import Weights
from hm_controller.studies.presets import get_preset
from hm_controller.validation import ParameterError
from hm_controller.verification.agreement import lti_vs_simulator, lti_vs_simulator_preset
from hm_controller.verification.lti import LoopParams, follower_lti, shift_matrix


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
    out = lti_vs_simulator(CFG, alpha, loop, v, plans, n_cav)
    assert not out["collision"]
    assert out["max"] < 1e-9, out
    # the run is not trivial: the last gap moves by metres
    assert out["gap_ptp"] > 0.5


def test_lti_matches_simulator_on_preset():
    out = lti_vs_simulator_preset(get_preset("paper"), 0.3, n_steps=150)
    assert out["max"] < 1e-9, out


def test_a_wrong_model_is_detected():
    """The comparison can fail: the LTI model of another authority disagrees with the simulator."""
    loop = LoopParams(4, 1, 0.0)
    N = 80
    v = 20.0 + np.sin(np.arange(N + 1) * 0.05)
    good = lti_vs_simulator(CFG, 0.4, loop, v)
    assert good["max"] < 1e-9
    from hm_controller.verification import agreement
    real = agreement.follower_lti
    try:
        agreement.follower_lti = lambda cfg, a, lp: real(cfg, a + 0.05, lp)
        bad = lti_vs_simulator(CFG, 0.4, loop, v)
    finally:
        agreement.follower_lti = real
    assert bad["max"] > 1e-4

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
