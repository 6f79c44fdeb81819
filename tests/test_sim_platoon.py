"""The platoon loop follows docs/simulation_loop.md: invariants and independent re-computations."""

import dataclasses as dc

import numpy as np
import pytest

from hm_controller.core.controller import shift_plan
from hm_controller.studies.presets import get_preset
from hm_controller.core.schedules import ConstantAuthority
from hm_controller.sim.drivers import DriverModel, idm_acceleration
from hm_controller.sim.leader import ConstantSpeed, HardBrake
from hm_controller.sim.engines.python import PlatoonSpec, initial_conditions, simulate_follower, simulate_platoon
from hm_controller.sim.vehicles import VehicleModel
from hm_controller.validation import ParameterError

P = get_preset()
CFG = P.controller
DT = CFG.dt


def spec(alpha=0.3, n=3, driver=None, m=0, d=1, p_loss=0.0, vehicle=None, seed=0):
    return PlatoonSpec(config=CFG, n_cav=n, schedule=lambda: ConstantAuthority(alpha),
                       driver=driver or DriverModel("mpc", P.reaction_delay), vehicle=vehicle,
                       vehicle_length=P.vehicle_length, v2v_delay=d, packet_loss=p_loss, n_upstream=m,
                       idm=P.idm, seed=seed)


def run(sp, profile, T, alpha):
    N = int(round(T / DT))
    g, plans = initial_conditions(sp, alpha, float(profile.sample(DT, 0)[0]))
    return simulate_platoon(sp, profile.sample(DT, N), g, plans)


def test_equilibrium_is_kept_behind_a_constant_leader():
    for alpha in (0.0, 0.3, 1.0):
        sp = spec(alpha, n=3, m=2)
        r = run(sp, ConstantSpeed(10.0), 5.0, alpha)
        assert r.collision is None
        np.testing.assert_allclose(r.gap[:, 1:], np.broadcast_to(r.initial_gaps, r.gap[:, 1:].shape), atol=1e-9)
        np.testing.assert_allclose(r.v, 10.0, atol=1e-9)


def test_positions_and_gaps_are_consistent():
    sp = spec(0.3, n=3, m=2)
    r = run(sp, HardBrake(10.0, 1.0, -3.0, 5.0), 6.0, 0.3)
    np.testing.assert_allclose(r.gap[:, 1:], r.x[:, :-1] - r.x[:, 1:] - P.vehicle_length, atol=1e-12)
    # forward Euler of docs/simulation_loop.md step 6 (no lag here): x(k+1) = x(k) + dt v(k)
    np.testing.assert_allclose(r.x[1:], r.x[:-1] + DT * r.v[:-1], atol=1e-12)
    assert np.all(r.v >= 0.0)


def test_mpc_driver_is_the_delayed_predicted_reaction():
    sp = spec(0.3, n=2)
    r = run(sp, HardBrake(10.0, 0.5, -4.0, 6.0), 5.0, 0.3)
    k_r = P.reaction_steps
    assert k_r > 0
    cav = r.cav
    np.testing.assert_array_equal(r.u_driver[k_r:, cav], r.u_h_pred[:-k_r, cav])
    np.testing.assert_array_equal(r.u_driver[:k_r, cav], np.broadcast_to(r.u_h_pred[0, cav], (k_r, 2)))
    # fusion, Eq. (6)
    np.testing.assert_allclose(r.u[:, cav], 0.3 * r.u_driver[:, cav] + 0.7 * r.u_machine[:, cav], atol=1e-12)


def test_idm_driver_and_upstream_use_delayed_states():
    drv = DriverModel("idm", 0.5, idm=P.idm)
    sp = spec(0.5, n=2, driver=drv, m=2)
    r = run(sp, HardBrake(10.0, 0.5, -4.0, 6.0), 4.0, 0.5)
    kr = drv.steps(DT)
    kd = np.maximum(np.arange(r.u.shape[0]) - kr, 0)
    expect = idm_acceleration(r.v[kd, 1:3], r.v[kd, 0:2], r.gap[kd, 1:3], P.idm)
    np.testing.assert_allclose(r.u_driver[:, 1:3], expect, rtol=1e-12, atol=1e-12)
    # upstream IDM vehicles (no reaction delay in the preset)
    expect_up = idm_acceleration(r.v[:-1, 3:5], r.v[:-1, 2:4], r.gap[:-1, 3:5], P.idm)
    np.testing.assert_allclose(r.u[:, 3:5], expect_up, rtol=1e-12, atol=1e-12)


def test_idm_equilibrium_gap_gives_zero_acceleration():
    for v in (5.0, 10.0, 25.0):
        assert idm_acceleration(v, v, P.idm.equilibrium_gap(v), P.idm) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("d", [1, 3])
def test_v2v_delay_and_shift(d):
    sp = spec(0.2, n=3, d=d)
    r = run(sp, HardBrake(10.0, 0.3, -4.0, 7.0), 3.0, 0.2)
    n_p = CFG.horizon - 1
    for k in range(d, r.u.shape[0]):
        for i in (1, 2):        # CAV i+1 uses the plan of CAV i broadcast at k - d
            np.testing.assert_array_equal(r.previews[k, i], shift_plan(r.plans[k - d, i - 1], d, n_p))
    assert not np.any(r.previews[:, 0])     # behind the leader: no preview


def test_packet_loss_uses_the_newest_arrived_plan_and_is_seeded():
    d = 1
    sp = spec(0.2, n=2, d=d, p_loss=0.4, seed=7)
    prof = HardBrake(10.0, 0.3, -4.0, 7.0)
    r = run(sp, prof, 4.0, 0.2)
    r2 = run(spec(0.2, n=2, d=d, p_loss=0.4, seed=7), prof, 4.0, 0.2)
    np.testing.assert_array_equal(r.plans, r2.plans)
    n_p = CFG.horizon - 1
    ages = []
    for k in range(5, r.u.shape[0]):
        cands = [j for j in range(max(k - 15, 0), k - d + 1)
                 if np.array_equal(r.previews[k, 1], shift_plan(r.plans[j, 0], k - j, n_p))]
        assert cands, f"preview at step {k} is no shifted plan of the predecessor"
        ages.append(k - max(cands))
    assert max(ages) > d            # some packets were lost
    assert min(ages) == d
    r3 = run(spec(0.2, n=2, d=d, p_loss=0.4, seed=8), prof, 4.0, 0.2)
    assert not np.array_equal(r.plans, r3.plans)


def test_collision_is_detected_and_ends_the_run():
    # the leader stops dead within one step; a human-driven follower 3 m behind cannot stop
    sp = spec(1.0, n=2)
    N = 60
    v0 = np.full(N + 1, 10.0)
    v0[11:] = 0.0
    r = simulate_platoon(sp, v0, np.array([3.0, 14.0]))
    c = r.collision
    assert c is not None and c.follower == 1
    assert r.t.size - 1 == c.step < N and r.n_steps_planned == N
    assert r.gap[-1, 1] == c.gap <= 0.0
    assert np.all(r.gap[:-1, 1:] > 0.0)
    assert c.closing_speed > 0
    assert c.to_dict()["predecessor"] == 0


def test_vehicle_lag_limits_and_no_reverse():
    veh = VehicleModel(0.1, 0.5, -6.0, 2.0)
    x, v, a = np.zeros(3), np.array([0.05, 5.0, 5.0]), np.zeros(3)
    x1, v1, a1 = veh.step(x, v, a, np.array([-9.0, 5.0, 1.0]))
    np.testing.assert_allclose(a1, [0.2 * -6.0, 0.2 * 2.0, 0.2 * 1.0])
    assert v1[0] == 0.0 and v1[1] == pytest.approx(5.0 + 0.1 * 0.4)
    with pytest.raises(ParameterError, match="actuator_lag"):
        VehicleModel(0.1, 0.05)


def test_simulate_follower_with_a_synthetic_predecessor():
    N = 80
    t = np.arange(N + 1) * DT
    vp = 10.0 + 0.5 * np.sin(0.6 * t)
    plans = 0.3 * np.cos(0.6 * (t[:N, None] + DT * np.arange(CFG.horizon - 1)[None, :]))
    r = simulate_follower(CFG, vp, plans, n_cav=2, schedule=lambda: ConstantAuthority(0.2), v2v_delay=2)
    n_p = CFG.horizon - 1
    for k in range(2, N):
        np.testing.assert_array_equal(r.previews[k, 0], shift_plan(plans[k - 2], 2, n_p))
    np.testing.assert_array_equal(r.previews[0, 0], shift_plan(plans[0], 2, n_p))   # pre-filled queue
    np.testing.assert_array_equal(r.v[:, 0], vp)
    assert r.x.shape == (N + 1, 3) and r.plans.shape == (N, 2, n_p)


def test_bad_inputs():
    sp = spec(0.3, n=2)
    with pytest.raises(ParameterError, match="initial_gaps"):
        simulate_platoon(sp, np.full(30, 10.0), np.array([5.0]))
    with pytest.raises(ParameterError, match="reaction delay"):
        simulate_platoon(sp, np.full(5, 10.0), np.array([5.0, 5.0]))
    with pytest.raises(ParameterError, match="n_cav"):
        dc.replace(sp, n_cav=-1)
    with pytest.raises(ParameterError, match="packet_loss"):
        dc.replace(sp, packet_loss=1.0)


def test_actuator_lag_has_the_fmu_range():
    from hm_controller.sim.vehicles import MAX_ACTUATOR_LAG, VehicleModel
    VehicleModel(0.1, MAX_ACTUATOR_LAG)
    with pytest.raises(ParameterError, match=r"actuator_lag must lie in \[0.0, 100.0\], got 1000000000.0"):
        VehicleModel(0.1, 1e9)
