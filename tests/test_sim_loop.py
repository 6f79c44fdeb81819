"""The one platoon loop (hm_controller.sim.loop): V2V link, engine contract, engines that agree."""

import json
import subprocess
import sys

import numpy as np
import pytest

from hm_controller.studies.presets import get_preset
from hm_controller.sim.engines import ENGINES, make_engine
from hm_controller.sim.loop import Engine, V2VLink, run_platoon
from hm_controller.sim.engines.python import PythonEngine
from hm_controller.studies.scenarios import build_spec, make_scenario, run_scenario
from hm_controller.sim.spec import initial_conditions
from hm_controller.validation import ParameterError


def test_link_delivers_after_the_delay_and_ages_the_plan():
    n_p, d = 4, 3
    link = V2VLink(20, [None, np.zeros(n_p)], d, 0.0, 0)
    for k in range(10):
        link.broadcast(k, 0, np.full(n_p, float(k)))
        link.broadcast(k, 1, np.arange(n_p) + 10.0 * k)
        link.deliver(k)
        p0, p1 = link.preview(0, k, n_p), link.preview(1, k, n_p)
        if k < d:
            assert p0.plan is None and p0.aligned is None        # the leader's queue starts empty
            assert p1.age == d + k and np.all(p1.aligned == 0.0)  # the initial plan, stamped -d
        else:
            assert p0.age == d and p0.plan[0] == k - d
            # aligned: shifted by its age, padded with the last value
            raw = np.arange(n_p) + 10.0 * (k - d)
            assert np.array_equal(p1.aligned, np.r_[raw[d:], np.repeat(raw[-1], d)])


def test_link_loss_keeps_the_newest_arrived_plan_and_is_seeded():
    n_p = 2
    a = V2VLink(200, [np.zeros(n_p)], 1, 0.4, 7)
    b = V2VLink(200, [np.zeros(n_p)], 1, 0.4, 7)
    assert np.array_equal(a.lost, b.lost) and 0.25 < a.lost.mean() < 0.55
    last = -1
    for k in range(200):
        a.broadcast(k, 0, np.full(n_p, float(k)))
        a.deliver(k)
        if k >= 1 and not a.lost[k - 1, 0]:
            last = k - 1
        p = a.preview(0, k, n_p)
        assert p.age == k - last and (last < 0 or p.plan[0] == last)


class _Failing(PythonEngine):
    """A Python engine whose controller breaks at step 3 (the loop must still close it)."""

    closed = False

    def cav_step(self, k, i, preview):
        if k == 3:
            raise RuntimeError("broken agent")
        return super().cav_step(k, i, preview)

    def close(self):
        type(self).closed = True


def test_loop_closes_the_engine_after_an_error():
    p = get_preset("paper")
    spec = build_spec(p, n_cav=2, n_upstream=0)
    gaps, plans = initial_conditions(spec, 0.0, 10.0)
    eng = _Failing(spec, np.full(11, 10.0), 10)
    with pytest.raises(RuntimeError, match="broken agent"):
        run_platoon(spec, eng, 10, gaps, plans)
    assert _Failing.closed


def test_a_new_engine_only_implements_the_contract():
    """Every abstract method of Engine is what an engine must supply; the loop does the rest."""
    missing = {m for m in Engine.__abstractmethods__}
    assert missing == {"initial_speed", "start", "leader", "cav_step", "upstream_commands", "advance"}
    with pytest.raises(ParameterError, match="engine must be one of"):
        make_engine("sumo?", build_spec(get_preset("paper")), None, 10)
    assert set(ENGINES) >= {"python", "fmu"}


CASES = [("case1", dict(strategy="direct"), dict(reaction_delay=0.3)),
         ("case2", dict(alpha_h=0.3), dict(v2v_delay=2, packet_loss=0.3, seed=11)),
         ("case3", dict(alpha_h=0.6), dict(driver="idm"))]


@pytest.mark.parametrize("version", (2, 3))
@pytest.mark.parametrize("case,skw,rkw", CASES, ids=[c[0] for c in CASES])
def test_fmu_engine_equals_python_engine(case, skw, rkw, version):
    """Cases 1-3 on both engines through the one loop: every record to 1e-9, same statuses. The
    Python engine runs the Python controller, so two implementations are compared."""
    preset = get_preset("paper")
    sc = make_scenario(preset, case, duration={"case1": 14.0, "case2": 16.0, "case3": 10.0}[case], **skw)
    kw = dict(n_cav=3, n_upstream=2, **rkw)
    a = run_scenario(preset, sc, backend="python", **kw)
    b = run_scenario(preset, sc, engine="fmu", engine_options={"fmi_version": version}, **kw)
    assert a.meta["engine"] == "python" and b.meta["engine"] == "fmu" and b.meta["fmi_version"] == version
    assert a.t.shape == b.t.shape
    for f in ("x", "v", "a", "gap", "u", "u_driver", "u_machine", "u_h_pred", "alpha_h", "plans", "previews"):
        A, B = getattr(a, f), getattr(b, f)
        assert np.array_equal(np.isnan(A), np.isnan(B)), f
        assert np.nanmax(np.abs(A - B)) <= 1e-9, f
    assert np.array_equal(a.status, b.status)


def test_jacobi_coupling_refuses_what_it_cannot_model():
    preset = get_preset("paper")
    sc = make_scenario(preset, "case2", alpha_h=0.3, duration=5.0)
    with pytest.raises(ParameterError, match="v2v_delay must be 1"):
        run_scenario(preset, sc, engine="fmu", engine_options={"coupling": "jacobi"}, v2v_delay=2)


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "hm_controller.cli", *args], capture_output=True, text=True)


def test_cli_engine_option(tmp_path):
    common = ["--case", "case3", "--alpha-h", "0.3", "--duration", "6", "--n-cav", "2", "--n-upstream", "1"]
    out = {}
    for eng in ("python", "fmu"):
        p = _cli("simulate", *common, "--engine", eng, "--csv", str(tmp_path / f"{eng}.csv"),
                 "--json", str(tmp_path / f"{eng}.json"))
        assert p.returncode == 0, p.stderr
        out[eng] = json.loads((tmp_path / f"{eng}.json").read_text())
    assert out["fmu"]["scenario"]["engine"] == "fmu" and out["python"]["scenario"]["engine"] == "python"
    for key, val in out["python"]["measures"].items():
        if isinstance(val, float):
            assert abs(val - out["fmu"]["measures"][key]) <= 1e-9 * max(1.0, abs(val)), key
    # FMU options with the Python engine would be ignored: refused, nothing written
    p = _cli("simulate", *common, "--fmi", "3", "--csv", str(tmp_path / "x.csv"), "--json", str(tmp_path / "x.json"))
    assert p.returncode == 2 and "--fmi" in p.stderr and "--engine fmu" in p.stderr
    assert not (tmp_path / "x.csv").exists()
    p = _cli("simulate", *common, "--engine", "fmu", "--fmu-dir", str(tmp_path / "python.csv"),
             "--csv", str(tmp_path / "y.csv"), "--json", str(tmp_path / "y.json"))
    assert p.returncode == 2 and "--fmu-dir" in p.stderr


@pytest.mark.parametrize("plan, age, n, message", [
    ([1.0, 2.0], 0, -1, "n must be an integer"),
    (np.ones((2, 2)), 0, 3, "1-D array"),
    ([1.0, np.nan], 0, 2, "non-finite"),
    ([], 0, 2, "non-empty"),
    ([1.0], -1, 2, "age must be an integer"),
])
def test_shift_plan_refuses_what_it_cannot_align(plan, age, n, message):
    from hm_controller.core.controller import shift_plan
    with pytest.raises(ParameterError, match=message):
        shift_plan(plan, age, n)
