"""Cross-checks of the FMUs against independent implementations.

* HMController (C) vs :class:`hm_controller.SharedController` (Python), step by step on random
  inputs, with and without active constraints and with time-varying authority: 1e-9.
* HumanDriver's MPC human (Theorem 1 evaluated in the driver FMU) vs the controller's own
  prediction ``u_h_pred`` of the step it reacts to.
* Vehicle and Leader FMUs vs the simulator's vehicle update and leader profiles (bit-identical).
* The fmpy co-simulation vs ``hmcacc simulate`` on the same scenarios: trajectories to 1e-6.
"""

from __future__ import annotations

import csv
import json
import math
import zlib
import subprocess
import sys

import numpy as np
import pytest

from hm_controller.core.controller import ControllerConfig, SharedController
from hm_controller.fmu.build import MAX_HORIZON, ensure_built
from hm_controller.fmu.fmi import Slave
from hm_controller.fmu.parameters import controller_params, leader_params, vehicle_params
from hm_controller.core.params import Constraints, Weights
from hm_controller.sim.loop import STATUS_CODES
from hm_controller.studies.presets import get_preset
from hm_controller.core.schedules import ConstantAuthority, GapAwareAuthority, LinearGradient, DirectTakeover
from hm_controller.sim.leader import HardBrake, SinusoidSpeed, TableSpeed
from hm_controller.studies.scenarios import make_scenario, run_scenario
from hm_controller.sim.vehicles import VehicleModel

NP = MAX_HORIZON - 1
TOL_C = 1e-9
TOL_SIM = 1e-9


def _ctrl(version, cfg, sched, L=5.0):
    s = Slave(ensure_built("HMController", version), "ctrl")
    s.initialize(controller_params(cfg, sched, L))
    return s


CONFIGS = [
    ("unconstrained-const", ControllerConfig(dt=0.1, horizon=30), lambda: ConstantAuthority(0.3)),
    ("box-linear", ControllerConfig(dt=0.1, horizon=30, human=Weights(0.5, 0.05, 1.0, 17.0, name="human"),
                                    machine=Weights(1.0, 0.01, 0.5, 7.0, name="machine"),
                                    constraints=Constraints(u_min=-2.0, u_max=1.0, a_min=-3.0, a_max=1.5,
                                                            gap_min=3.0)),
     lambda: LinearGradient(0.5, 1.5)),
    ("speed-gapaware", ControllerConfig(dt=0.05, horizon=21, human=Weights(1.0, 0.2, 2.0, 25.0, 2.0, 0.5, name="human"),
                                        constraints=Constraints(v_min=0.0, v_max=13.0, gap_min=1.0)),
     lambda: GapAwareAuthority(DirectTakeover(0.3), cap=0.3, gap_threshold=18.0, release_time=0.5)),
    ("headway-predicted", ControllerConfig(dt=0.1, horizon=30,
                                           machine=Weights(0.5, 10.0, 8.0, 2.0, headway=0.9, headway_form="predicted",
                                                           name="machine"),
                                           constraints=Constraints(u_min=-2.0, u_max=1.5, gap_min=3.0)),
     lambda: LinearGradient(0.5, 1.5)),
]


@pytest.mark.parametrize("version", (2, 3))
@pytest.mark.parametrize("name,cfg,sched", CONFIGS, ids=[c[0] for c in CONFIGS])
def test_c_controller_equals_python_controller_step_by_step(name, cfg, sched, version):
    rng = np.random.default_rng(zlib.crc32(name.encode()))  # stable across processes
    py = SharedController(cfg, sched(), backend="python")   # the independent implementation
    fmu = _ctrl(version, cfg, sched())
    n = cfg.horizon - 1
    worst, active_steps, statuses = 0.0, 0, set()
    try:
        for k in range(80):
            t = k * cfg.dt
            vp = rng.uniform(5, 15)
            v = vp + rng.uniform(0, 6) if k % 2 else rng.uniform(5, 15)  # closing in: bounds bind
            gap = rng.uniform(2, 12) if k % 2 else rng.uniform(2, 30)
            x = rng.uniform(-100, 0)
            prev = rng.normal(0, 1.5, n) if k % 3 else None
            age = int(rng.integers(0, 4))
            raw = rng.normal(0, 1.5, n)
            ud = rng.normal(0, 1) if k % 2 else None
            if prev is not None:
                from hm_controller.core.controller import shift_plan
                prev = shift_plan(raw, age, n)
            res = py.step(t, v, vp, gap, ud, prev)
            buf = np.zeros(NP)
            buf[:n] = raw
            fmu.set_many({"speed": v, "pred_speed": vp, "position": x, "pred_position": x + gap + 5.0,
                          "u_driver": 0.0 if ud is None else ud, "driver_active": ud is not None,
                          "plan_valid": prev is not None, "plan_age": age, "plan_in": buf})
            fmu.do_step(cfg.dt)
            got = np.r_[fmu.get("u"), fmu.get("u_m"), fmu.get("u_h_pred"), fmu.get("alpha_h"),
                        fmu.get("plan_out")[:n], fmu.get("machine_plan")[:n], fmu.get("alpha_plan")[:n]]
            want = np.r_[res.u, res.u_m, res.u_h_pred, res.alpha_h, res.plan, res.machine_plan, res.alphas]
            worst = max(worst, float(np.max(np.abs(got - want))))
            assert fmu.get("qp_status") == STATUS_CODES[res.status]
            active_steps += bool(res.active)
            statuses.add(res.status)
    finally:
        fmu.free()
    assert worst <= TOL_C, worst
    if name != "unconstrained-const":
        assert active_steps >= 5, f"this configuration is meant to activate constraints ({active_steps} steps)"
    if name == "box-linear":    # alpha_h reaches 1: the bounds the machine cannot influence are violated
        assert "unenforceable" in statuses, statuses


@pytest.mark.parametrize("version", (2, 3))
def test_vehicle_fmu_equals_simulator_update_bitwise(version):
    rng = np.random.default_rng(1)
    for model in (VehicleModel(0.1), VehicleModel(0.1, 0.4, -6.0, 2.5)):
        s = Slave(ensure_built("Vehicle", version), "veh")
        s.initialize(vehicle_params(model, -30.0, 3.0))
        x, v, a = np.array([-30.0]), np.array([3.0]), np.array([0.0])
        try:
            for k in range(120):
                u = rng.normal(-0.5, 3.0)
                x, v, a = model.step(x, v, a, np.array([u]))
                s.set("u", u)
                s.do_step(0.1)
                assert (s.get("x"), s.get("v"), s.get("a")) == (x[0], v[0], a[0])
        finally:
            s.free()


@pytest.mark.parametrize("version", (2, 3))
def test_vehicle_substeps_and_resistance_physics(version):
    """Sub-stepping converges (first order) to the exact lag response; drag slows a coasting car."""
    tau, u, T = 0.5, 1.0, 2.0
    a_exact = u * (1.0 - math.exp(-T / tau))
    errs = []
    for nsub in (1, 4, 16):
        s = Slave(ensure_built("Vehicle", version), "sub")
        s.initialize({"tau_a": tau, "n_substeps": nsub})
        s.set("u", u)
        for _ in range(20):
            s.do_step(0.1)
        errs.append(abs(s.get("a") - a_exact))
        s.free()
    assert errs[0] > errs[1] > errs[2] and errs[1] / errs[2] > 3.0
    s = Slave(ensure_built("Vehicle", version), "drag")
    s.initialize({"c_drag": 5e-4, "c_roll": 0.012, "v0": 30.0})
    speeds = []
    for _ in range(50):
        s.do_step(0.1)
        speeds.append(s.get("v"))
    s.free()
    assert np.all(np.diff(speeds) < 0) and speeds[-1] > 0


@pytest.mark.parametrize("version", (2, 3))
def test_leader_fmu_equals_profiles(version):
    profiles = [SinusoidSpeed(10.0, 1.0, 18.0, 2.0, 2.0, lead_in=True), SinusoidSpeed(12.0, 2.0, 5.0, 0.5),
                HardBrake(10.0, 1.0, -6.0, 2.0), TableSpeed(np.array([0.0, 1.0, 2.5, 4.0]), np.array([8.0, 9.0, 5.0, 5.0]))]
    for prof in profiles:
        s = Slave(ensure_built("Leader", version), "lead")
        s.initialize(leader_params(prof, 0.1))
        want = prof.sample(0.1, 80)
        try:
            x = 0.0
            for k in range(80):
                assert s.get("v") == pytest.approx(want[k], abs=1e-12)
                assert s.get("a") == pytest.approx((want[k + 1] - want[k]) / 0.1, abs=1e-9)
                assert s.get("x") == pytest.approx(x, abs=1e-9)
                x += 0.1 * want[k]
                s.do_step(0.1)
        finally:
            s.free()


SCENARIOS = [
    ("case1", dict(strategy="linear"), dict(), 2),
    ("case1", dict(strategy="constant"), dict(driver="idm"), 3),
    ("case1", dict(strategy="direct"), dict(reaction_delay=0.3, actuator_lag=0.2), 2),
    ("case2", dict(alpha_h=0.3), dict(v2v_delay=2, packet_loss=0.25, seed=4), 3),
    ("case3", dict(alpha_h=0.4), dict(vehicle="double-integrator"), 2),
    ("case2", dict(schedule="gap-aware", alpha_h=0.2), dict(), 3),
]


@pytest.mark.parametrize("case,skw,rkw,version", SCENARIOS,
                         ids=[f"{c}-{'-'.join(map(str, s.values()))}-{'-'.join(r)}-fmi{v}" for c, s, r, v in SCENARIOS])
def test_cosim_equals_simulate(case, skw, rkw, version):
    _cosim_vs_simulate(get_preset("paper"), case, skw, rkw, version)


@pytest.mark.parametrize("case,skw", [("case3", dict(alpha_h=0.5)), ("case2", dict(alpha_h=0.3))])
def test_cosim_equals_simulate_headway_preset(case, skw):
    """The time-headway machine (HMController's machine_headway parameters) in the co-simulation."""
    _cosim_vs_simulate(get_preset("headway"), case, skw, {}, 3)


def _cosim_vs_simulate(preset, case, skw, rkw, version):
    duration = {"case1": 16.0, "case2": 20.0, "case3": 12.0}[case]
    sc = make_scenario(preset, case, duration=duration, **skw)
    kw = dict(n_cav=3, n_upstream=2, **rkw)
    a = run_scenario(preset, sc, backend="python", **kw)  # the independent implementation
    b = run_scenario(preset, sc, engine="fmu", engine_options={"fmi_version": version}, **kw)
    assert a.t.shape == b.t.shape
    for f in ("x", "v", "a", "gap", "u", "u_driver", "u_machine", "u_h_pred", "alpha_h", "plans", "previews"):
        A, B = getattr(a, f), getattr(b, f)
        assert A.shape == B.shape, f
        assert np.array_equal(np.isnan(A), np.isnan(B)), f
        err = np.nanmax(np.abs(A - B)) if np.any(~np.isnan(A)) else 0.0
        assert err <= TOL_SIM, (f, err)
    assert np.array_equal(a.status, b.status)
    assert (a.collision is None) == (b.collision is None)


def test_mpc_driver_fmu_answers_as_the_controller_predicted():
    """The driver FMU's Theorem 1 reaction equals the controller's u_h_pred of step k - r."""
    preset = get_preset("paper")
    sc = make_scenario(preset, "case2", alpha_h=0.3, duration=15.0)
    res = run_scenario(preset, sc, engine="fmu", n_cav=2, n_upstream=0, reaction_delay=0.5)
    r = 5
    ud, uhp = res.u_driver[:, 1:3], res.u_h_pred[:, 1:3]
    assert np.max(np.abs(ud[r:] - uhp[:-r])) <= 1e-12
    assert np.max(np.abs(ud[1:r] - uhp[0])) <= 1e-12


def _csv_rows(path):
    with open(path, newline="") as fh:
        return list(csv.reader(fh))


def test_cli_cosim_writes_the_same_files_as_simulate(tmp_path):
    args = ["--case", "case3", "--alpha-h", "0.3", "--duration", "8", "--n-cav", "2", "--n-upstream", "1"]
    run = lambda cmd, stem: subprocess.run(  # noqa: E731
        [sys.executable, "-m", "hm_controller.cli", cmd, *args, "--csv", str(tmp_path / f"{stem}.csv"),
         "--json", str(tmp_path / f"{stem}.json")], capture_output=True, text=True)
    p1, p2 = run("simulate", "s"), run("cosim", "c")
    assert p1.returncode == 0, p1.stderr
    assert p2.returncode == 0, p2.stderr
    rs, rc = _csv_rows(tmp_path / "s.csv"), _csv_rows(tmp_path / "c.csv")
    assert rs[0] == rc[0] and len(rs) == len(rc)
    for x, y in zip(rs[1:], rc[1:]):
        for u, v in zip(x, y):
            if u == v:
                continue
            assert abs(float(u) - float(v)) <= TOL_SIM, (u, v)
    js, jc = json.loads((tmp_path / "s.json").read_text()), json.loads((tmp_path / "c.json").read_text())
    assert set(js["measures"]) == set(jc["measures"])
    assert jc["scenario"]["coupling"] == "sequential"


def test_cli_cosim_bad_input_exits_2(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "hm_controller.cli", "cosim", "--case", "case9",
                           "--csv", str(tmp_path / "a.csv"), "--json", str(tmp_path / "a.json")],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "case9" in proc.stderr
    assert not (tmp_path / "a.csv").exists()


@pytest.mark.parametrize("version", (2, 3))
def test_takeover_request_input_equals_a_scheduled_takeover(version):
    """A rising takeover_request at t = 0.5 s: before it the controller plans without a takeover
    (it is not known in advance), from it on as DirectTakeover(0.5)."""
    cfg = ControllerConfig(dt=0.1, horizon=20)
    before = SharedController(cfg, DirectTakeover(1e6), backend="python")
    after = SharedController(cfg, DirectTakeover(0.5), backend="python")
    fmu = _ctrl(version, cfg, DirectTakeover(1e6))
    try:
        for k in range(12):
            res = (after if k >= 5 else before).step(k * 0.1, 10.0, 10.5, 15.0, -0.5)
            fmu.set_many({"speed": 10.0, "pred_speed": 10.5, "position": -20.0, "pred_position": 0.0,
                          "u_driver": -0.5, "driver_active": True, "takeover_request": k >= 5})
            fmu.do_step(0.1)
            assert fmu.get("alpha_h") == res.alpha_h == (1.0 if k >= 5 else 0.0)
            assert abs(fmu.get("u") - res.u) <= TOL_C
    finally:
        fmu.free()


def test_cosim_with_recorded_driver_equals_simulate(tmp_path):
    csv_path = tmp_path / "drv.csv"
    csv_path.write_text("time,u\n0,0\n3,-1.5\n6,0.5\n20,0\n")
    preset = get_preset("paper")
    sc = make_scenario(preset, "case1", strategy="linear", duration=10.0)
    kw = dict(n_cav=2, n_upstream=1, driver="recorded", driver_csv=str(csv_path))
    a = run_scenario(preset, sc, backend="python", **kw)
    b = run_scenario(preset, sc, engine="fmu", engine_options={"fmi_version": 2}, **kw)
    for f in ("x", "v", "u", "u_driver"):
        assert np.nanmax(np.abs(getattr(a, f) - getattr(b, f))) <= TOL_SIM, f
