"""Schedules, fusion (Eq. (6)) and the SharedController step API."""

import numpy as np
import pytest

from hm_controller import (ConstantAuthority, Constraints, ControllerConfig, DirectTakeover,
                           GapAwareAuthority, LinearGradient, SharedController, Weights, shift_plan,
                           solve_gmpc)
from hm_controller.core.equilibrium import platoon_equilibrium
from hm_controller.core.dynamics import fuse
from hm_controller.core.schedules import AuthoritySchedule

CFG = ControllerConfig(dt=0.1, horizon=20, human=Weights(1, 0.2, 1, 25, name="human"),
                       machine=Weights(2, 0.02, 0.5, 15, name="machine"))


def test_schedules_sum_to_one_and_shapes():
    lin = LinearGradient(t_takeover=2.0, ramp_time=4.0)
    a = lin.horizon(0.0, 0.5, 20)
    assert a[0] == 0.0 and a[-1] == 1.0 and np.all(np.diff(a) >= 0)
    assert lin.alpha_h(4.0) == pytest.approx(0.5)
    d = DirectTakeover(1.0)
    assert d.alpha_h(0.99) == 0.0 and d.alpha_h(1.0) == 1.0
    assert fuse(2.0, -1.0, 0.25) == pytest.approx(0.25 * 2.0 + 0.75 * -1.0)


def test_gap_aware_holds_until_gap_large():
    s = GapAwareAuthority(DirectTakeover(0.0), cap=0.3, gap_threshold=20.0, release_time=2.0)
    s.update(0.0, 10.0)
    assert s.alpha_h(0.0) == 0.3 and s.alpha_h(100.0) == 0.3
    s.update(5.0, 21.0)
    assert s.alpha_h(5.0) == pytest.approx(0.3)
    assert s.alpha_h(6.0) == pytest.approx(0.65)
    assert s.alpha_h(7.0) == 1.0
    s.reset()
    assert s.alpha_h(7.0) == 0.3


def test_user_schedule():
    class Step(AuthoritySchedule):
        def alpha_h(self, t):
            return 0.2 if t < 1 else 0.4
    c = SharedController(CFG, Step())
    r = c.step(0.95, 10, 10, 18, 0.0)
    assert r.alphas[0] == 0.2 and r.alphas[-1] == 0.4


def test_step_fuses_driver_command():
    c = SharedController(CFG, ConstantAuthority(0.3))
    r = c.step(0.0, 10.0, 10.5, 18.0, u_driver=-1.0)
    assert r.u == pytest.approx(0.3 * -1.0 + 0.7 * r.u_m)
    assert r.plan.shape == (CFG.horizon - 1,)
    # the plan is the predicted fused sequence alpha U_h + alpha_m U_m
    assert np.allclose(r.plan, 0.3 * r.human_plan + 0.7 * r.machine_plan)
    r2 = c.step(0.1, 10.0, 10.5, 18.0)
    assert r2.u_driver == r2.u_h_pred


def test_step_equals_one_shot_solve():
    cfg = ControllerConfig(dt=0.1, horizon=20, human=CFG.human, machine=CFG.machine,
                           constraints=Constraints(u_min=-2, u_max=1, a_min=-3, a_max=1.5, gap_min=4))
    c = SharedController(cfg, LinearGradient(0.0, 3.0))
    rng = np.random.default_rng(3)
    for k in range(40):
        v, vp, g = 10 + rng.normal(), 10 + rng.normal(), rng.uniform(5, 30)
        prev = rng.normal(size=19)
        r = c.step(0.1 * k, v, vp, g, None, prev)
        qp, U_h, plan, X = solve_gmpc(cfg, r.alphas, (vp - v, g), prev, v)
        assert np.max(np.abs(qp.U_m - r.machine_plan)) < 1e-9
        assert qp.status == r.status


def test_shift_plan():
    p = np.arange(5.0)
    assert np.array_equal(shift_plan(p, 1, 5), [1, 2, 3, 4, 4])
    assert np.array_equal(shift_plan(p, 0, 3), [0, 1, 2])
    assert np.array_equal(shift_plan(p, 7, 3), [4, 4, 4])
    assert shift_plan(None, 1, 5) is None


@pytest.mark.parametrize("alpha", [0.0, 0.3, 0.7, 1.0])
def test_equilibrium_is_stationary(alpha):
    gaps, plans = platoon_equilibrium(CFG, alpha, 10.0, 3)
    assert CFG.machine.gap_ref - 1e-9 <= gaps[0] <= CFG.human.gap_ref + 1e-9
    preview = None
    for g, plan in zip(gaps, plans):
        c = SharedController(CFG, ConstantAuthority(alpha))
        r = c.step(0.0, 10.0, 10.0, g, None, preview)
        assert abs(r.u) < 1e-10
        preview = shift_plan(plan, 1, CFG.horizon - 1)
