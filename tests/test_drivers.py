"""The simulated MPC driver apart from the machine's belief (docs/conventions.md, section 8.1)."""

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from hm_controller.fmu.parameters import driver_params
from hm_controller.core.equilibrium import platoon_equilibrium
from hm_controller.core.human import human_reaction
from hm_controller.sim.drivers import DriverModel, parse_scales, scale_weights
from hm_controller.sim.leader import ConstantSpeed
from hm_controller.sim.loop import run_platoon
from hm_controller.sim.measures import summarize
from hm_controller.sim.engines.python import PythonEngine
from hm_controller.sim.drivers import IDMParams
from hm_controller.studies.presets import get_preset
from hm_controller.studies.scenarios import Scenario, build_spec, make_scenario, run_scenario
from hm_controller.sim.spec import initial_conditions
from hm_controller.validation import ParameterError

PRESET = get_preset("paper")
FIELDS = ("x", "v", "a", "gap", "u", "u_driver", "u_machine", "u_h_pred", "alpha_h", "plans", "previews")
#: The mismatched drivers of the engine comparison: multipliers of the preset's human weights.
MISMATCHED = ({"q_v": 0.3}, {"r": 3.0}, {"gap_ref": 1.2})


def _run(spec, scenario, n_steps=None, engine_cls=PythonEngine):
    n = int(round(scenario.duration / spec.config.dt)) if n_steps is None else n_steps
    gaps, plans = initial_conditions(spec, scenario.alpha_init, 10.0)
    return run_platoon(spec, engine_cls(spec, scenario.leader, n), n, gaps, plans)


def _with_driver(spec, weights):
    return dataclasses.replace(spec, driver=dataclasses.replace(spec.driver, weights=weights))


def _max_diff(a, b, fields=FIELDS):
    return max(float(np.nanmax(np.abs(getattr(a, f) - getattr(b, f)))) for f in fields)


def test_first_command_is_the_rollouts_first_command():
    rng = np.random.default_rng(3)
    cfg = PRESET.controller
    for _ in range(5):
        alpha = rng.uniform(0, 1, cfg.horizon - 1)
        w = scale_weights(cfg.human, {"q_v": rng.uniform(0.2, 3), "r": rng.uniform(0.2, 3), "gap_ref": 1.3})
        rx = human_reaction(cfg.model, alpha, w, cfg.horizon)
        x, U = rng.normal(size=2) * [1, 5], rng.normal(size=cfg.horizon - 1)
        assert abs(rx.first_command(x, U) - rx.rollout(x, U)[1][0]) <= 1e-12


@pytest.mark.parametrize("backend", ("python", "c"))
@pytest.mark.parametrize("reaction_delay", (0.0, 0.3, 0.8))
def test_true_driver_equal_to_the_belief_is_todays_driver(backend, reaction_delay):
    """W_d = belief answers the recorded plans with its own Theorem 1 code and must give the
    controller's own prediction u_h_pred(k - r); so must W_d with q_v, q_g, r scaled by one factor
    (the reaction is unchanged, docs/conventions.md, section 8.2)."""
    sc = make_scenario(PRESET, "case2", alpha_h=0.3, duration=30.0)
    spec = build_spec(PRESET, schedule=sc.schedule, backend=backend, reaction_delay=reaction_delay,
                      n_cav=3, n_upstream=1)
    today = _run(spec, sc)
    belief = spec.config.human
    for w in (belief, scale_weights(belief, {"q_v": 2.5, "q_g": 2.5, "r": 2.5})):
        other = _run(_with_driver(spec, w), sc)
        assert _max_diff(today, other, ("u_driver", "u", "u_machine", "plans")) <= 1e-12
        assert _max_diff(today, other) <= 1e-11                # positions of hundreds of metres
        assert np.array_equal(today.status, other.status)


class _Spy(PythonEngine):
    """The Python engine with a log of each controller's (state, machine plan, alphas) per step."""

    def start(self, rec, plans0):
        super().start(rec, plans0)
        self.log = {}
        for i, c in enumerate(self.ctrls):
            def step(t, v, vp, g, ud, pv, _step=c.step, _i=i):
                res = _step(t, v, vp, g, ud, pv)
                self.log[(round(t / self.spec.config.dt), _i)] = ((vp - v, g), res.machine_plan.copy(),
                                                                  res.alphas.copy())
                return res
            c.step = step


def test_true_driver_answers_the_plan_of_k_minus_r_with_its_own_weights():
    """Independently of the engine's ring: u_driver(k) is W_d's rollout on the state, plan and
    alphas logged at k - r (step 0 before r, the controller's prediction at k = 0)."""
    cfg = PRESET.controller
    sc = make_scenario(PRESET, "case1", strategy="linear", duration=12.0)
    w = scale_weights(cfg.human, {"q_v": 0.3, "gap_ref": 1.2})
    spec = _with_driver(build_spec(PRESET, schedule=sc.schedule, backend="python", n_cav=2, n_upstream=0), w)
    r = spec.driver.steps(cfg.dt)
    n = int(round(sc.duration / cfg.dt))
    gaps, plans = initial_conditions(spec, sc.alpha_init, 10.0)
    eng = _Spy(spec, sc.leader, n)
    res = run_platoon(spec, eng, n, gaps, plans)
    assert r == 8
    for i in range(2):
        veh = i + 1
        assert res.u_driver[0, veh] == res.u_h_pred[0, veh]
        for k in range(1, n):
            x, U, alpha = eng.log[(max(k - r, 0), i)]
            want = human_reaction(cfg.model, alpha, w, cfg.horizon).rollout(x, U)[1][0]
            assert abs(res.u_driver[k, veh] - want) <= 1e-12, (k, veh)
        mismatch = np.abs(res.u_driver[r:, veh] - res.u_h_pred[:-r, veh])
        assert mismatch.max() > 0.05                   # the belief does predict it wrongly


def test_todays_driver_never_runs_the_true_drivers_code(monkeypatch):
    """Without weights the engine takes the path it took before they existed."""
    def boom(*a, **k):
        raise AssertionError("the belief driver must not compute a reaction of its own")
    monkeypatch.setattr(PythonEngine, "_true_command", boom)
    sc = make_scenario(PRESET, "case3", alpha_h=0.3, duration=5.0)
    for rd in (0.0, 0.8):
        _run(build_spec(PRESET, schedule=sc.schedule, reaction_delay=rd, n_cav=2, n_upstream=0), sc)


@pytest.mark.parametrize("version", (2, 3))
@pytest.mark.parametrize("case,skw,dur", [("case1", dict(strategy="linear"), 14.0),
                                           ("case2", dict(alpha_h=0.3), 16.0),
                                           ("case3", dict(alpha_h=0.6), 10.0)], ids=("case1", "case2", "case3"))
def test_fmu_engine_equals_python_engine_for_mismatched_drivers(case, skw, dur, version):
    """The HumanDriver FMU with the true driver's weights and the Python engine's true driver:
    every record to 1e-9, same statuses (the Python engine runs the Python controller)."""
    sc = make_scenario(PRESET, case, duration=dur, **skw)
    for ds in MISMATCHED:
        kw = dict(n_cav=3, n_upstream=1, driver_scale=ds)
        a = run_scenario(PRESET, sc, backend="python", **kw)
        b = run_scenario(PRESET, sc, engine="fmu", engine_options={"fmi_version": version}, **kw)
        assert b.meta["engine"] == "fmu" and a.t.shape == b.t.shape
        for f in FIELDS:
            A, B = getattr(a, f), getattr(b, f)
            assert np.array_equal(np.isnan(A), np.isnan(B)), f
            assert np.nanmax(np.abs(A - B)) <= 1e-9, (ds, f)
        assert np.array_equal(a.status, b.status)
        today = run_scenario(PRESET, sc, backend="python", n_cav=3, n_upstream=1)
        assert np.nanmax(np.abs(a.u_driver - today.u_driver)) > 0.05, ds   # the driver did change


def test_fmu_engine_refuses_a_mismatched_driver_without_delay():
    sc = make_scenario(PRESET, "case2", alpha_h=0.3, duration=3.0)
    with pytest.raises(ParameterError, match="reaction_delay"):
        run_scenario(PRESET, sc, engine="fmu", reaction_delay=0.0, driver_scale={"r": 3.0})


def test_driver_params_take_the_true_drivers_weights():
    cfg = PRESET.controller
    w = scale_weights(cfg.human, {"q_v": 0.3, "gap_ref": 1.2})
    p = driver_params("mpc", 0.8, cfg, 5.0, IDMParams(), w)
    assert p["human_q_v"] == pytest.approx(0.3 * cfg.human.q_v) and p["human_gap_ref"] == pytest.approx(
        1.2 * cfg.human.gap_ref)
    assert driver_params("mpc", 0.8, cfg, 5.0, IDMParams())["human_q_v"] == cfg.human.q_v


@pytest.mark.parametrize("scales", MISMATCHED)
def test_pair_equilibrium_is_where_the_run_settles(scales):
    """The equilibrium of the true driver/belief pair (the reference of Θ) against a long run at
    constant speed that starts at the machine's equilibrium; for W_d = belief it is that one."""
    cfg = PRESET.controller
    w = scale_weights(cfg.human, scales)
    g_belief, _ = platoon_equilibrium(cfg, 0.3, 10.0, 3, 1)
    g_same, _ = platoon_equilibrium(cfg, 0.3, 10.0, 3, 1, driver_weights=cfg.human)
    assert np.max(np.abs(g_same - g_belief)) <= 1e-12
    sc = Scenario("constant", "case2", ConstantSpeed(10.0), 400.0, make_scenario(PRESET, "case2").schedule)
    res = run_scenario(PRESET, sc, n_cav=3, n_upstream=0, driver_scale=scales)
    g_pair = np.array(res.meta["gap_equilibrium"])
    assert np.max(np.abs(g_pair - platoon_equilibrium(cfg, 0.3, 10.0, 3, 1, driver_weights=w)[0])) == 0.0
    assert np.max(np.abs(res.gap[-1, 1:4] - g_pair)) <= 1e-6
    assert np.max(np.abs(res.initial_gaps[:3] - g_pair)) > 1e-3       # it did move
    meas = summarize(res)
    assert meas["gap_equilibrium"] == list(g_pair)


def test_theta_reference_is_the_initial_gap_for_todays_driver():
    sc = make_scenario(PRESET, "case2", alpha_h=0.3, duration=30.0)
    res = run_scenario(PRESET, sc, n_cav=3, n_upstream=0)
    assert res.meta["gap_equilibrium"] == list(res.initial_gaps[:3])
    assert summarize(res)["theta"] == summarize(res, gaps_eq=res.initial_gaps[:3])["theta"]
    with pytest.raises(ParameterError, match="gaps_eq"):
        summarize(res, gaps_eq=[1.0, np.nan, 2.0])


def test_model_scale_is_the_controllers_belief():
    spec = build_spec(PRESET, driver_scale={"q_v": 0.3}, model_scale={"q_v": 0.3, "r": 3})
    h = PRESET.controller.human
    assert spec.config.human.q_v == pytest.approx(0.3 * h.q_v) and spec.config.human.r == pytest.approx(3 * h.r)
    assert spec.driver.weights.q_v == pytest.approx(0.3 * h.q_v) and spec.driver.weights.r == h.r
    assert spec.config.machine == PRESET.controller.machine
    assert build_spec(PRESET).driver.weights is None and build_spec(PRESET).config == PRESET.controller


@pytest.mark.parametrize("text,message", [
    ("q_x=2", "unknown key 'q_x'"), ("q_v=0", "finite and > 0"), ("q_v=-1", "finite and > 0"),
    ("q_v=inf", "finite and > 0"), ("q_v=nan", "finite and > 0"), ("q_v=abc", "must be a number"),
    ("q_v", "KEY=MULTIPLIER"), ("q_v=1,,r=2", "KEY=MULTIPLIER"), ("q_v=1,q_v=2", "given twice"),
    ("", "KEY=MULTIPLIER")])
def test_parse_scales_refuses_what_it_cannot_read(text, message):
    with pytest.raises(ParameterError, match=message):
        parse_scales(text)


def test_scales_and_driver_weights_are_refused_where_they_would_be_ignored():
    assert parse_scales(" q_v = 0.3 , gap_ref=1.2") == {"q_v": 0.3, "gap_ref": 1.2}
    with pytest.raises(ParameterError, match="q_v_terminal is not set"):
        scale_weights(PRESET.controller.human, {"q_v_terminal": 2.0})
    with pytest.raises(ParameterError, match="finite and > 0"):
        scale_weights(PRESET.controller.human, {"r": float("inf")})
    with pytest.raises(ParameterError, match="mpc driver only"):
        DriverModel(kind="idm", weights=PRESET.controller.human)
    with pytest.raises(ParameterError, match="Weights instance"):
        DriverModel(weights={"q_v": 1.0})
    with pytest.raises(ParameterError, match="driver_scale applies to the mpc driver only"):
        build_spec(PRESET, driver="idm", driver_scale={"q_v": 2.0})
    with pytest.raises(ParameterError, match="human.gap_ref"):
        build_spec(PRESET, model_scale={"gap_ref": 1e9})


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "hm_controller.cli", *args], capture_output=True, text=True)


def test_cli_driver_and_model_scale(tmp_path):
    out = ["--csv", str(tmp_path / "t.csv"), "--json", str(tmp_path / "m.json")]
    common = ["--case", "case3", "--alpha-h", "0.3", "--duration", "4", "--n-cav", "2", "--n-upstream", "0"]
    p = _cli("simulate", *common, "--driver-scale", "q_v=0.3,r=3,gap_ref=1.2", "--model-scale", "r=3", *out)
    assert p.returncode == 0, p.stderr
    sc = json.loads((tmp_path / "m.json").read_text())["scenario"]
    assert sc["driver_scale"] == {"q_v": 0.3, "r": 3.0, "gap_ref": 1.2} and sc["model_scale"] == {"r": 3.0}
    assert len(sc["gap_equilibrium"]) == 2
    for bad, what in ((["--driver-scale", "speed=2"], "unknown key 'speed'"),
                      (["--model-scale", "r=-3"], "--model-scale"),
                      (["--driver-scale", "r=3", "--driver", "idm"], "--driver mpc only")):
        (tmp_path / "m.json").unlink(missing_ok=True)
        p = _cli("simulate", *common, *bad, *out)
        assert p.returncode == 2 and what in p.stderr, p.stderr
        assert not (tmp_path / "m.json").exists()
