"""Per-CAV true drivers from a file (hm_controller.sim.drivers.load_driver_population)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from hm_controller.sim.drivers import load_driver_population, scale_weights
from hm_controller.studies.presets import get_preset
from hm_controller.studies.scenarios import make_scenario, run_scenario
from hm_controller.validation import ParameterError

PRESET = get_preset("paper")
BASE = PRESET.controller.human


def test_csv_and_json_give_the_same_population(tmp_path):
    (tmp_path / "p.csv").write_text("cav,q_v,r,gap_ref,mode\n1,0.3,,,\n2,,3,,\n3,0.5,2,16,absolute\n")
    (tmp_path / "p.json").write_text(json.dumps({"drivers": [{"q_v": 0.3}, {"r": 3}, {"q_v": 0.5, "r": 2,
                                                                                     "gap_ref": 16,
                                                                                     "mode": "absolute"}]}))
    a = load_driver_population(tmp_path / "p.csv", BASE)
    b = load_driver_population(tmp_path / "p.json", BASE)
    assert a == b
    assert a[0] == scale_weights(BASE, {"q_v": 0.3}) and a[1] == scale_weights(BASE, {"r": 3.0})
    assert (a[2].q_v, a[2].q_g, a[2].r, a[2].gap_ref) == (0.5, BASE.q_g, 2.0, 16.0)


@pytest.mark.parametrize("name,text,match", [
    ("a.json", '[{"q_v": 0.3}, {"x": 1}]', "row 2: unknown key 'x'"),
    ("a.json", '[{"q_v": -1}]', "row 1: multiplier of q_v must be finite and > 0"),
    ("a.json", '[{"q_v": true}]', "row 1: key 'q_v' must be a finite number"),
    ("a.json", '[{"r": 0, "mode": "absolute"}]', "row 1: .*r must lie in"),
    ("a.json", '[{"q_v": 1, "mode": "relative"}]', "row 1: key 'mode'"),
    ("a.json", '{"q_v": 1}', "non-empty list"),
    ("a.json", "{", "not valid JSON"),
    ("a.csv", "cav,q_v\n1,abc\n", "row 1: key 'q_v' must be a number"),
    ("a.csv", "cav,q_v\n2,1\n", "row 1: key 'cav' must be 1"),
    ("a.csv", "cav,q_v\n1,1,3\n", "row 1: expected 2 fields"),
    ("a.txt", "q_v\n1\n", "must end in .json or .csv"),
])
def test_malformed_files_name_file_row_and_key(tmp_path, name, text, match):
    f = tmp_path / name
    f.write_text(text)
    with pytest.raises(ParameterError, match=match) as err:
        load_driver_population(f, BASE)
    assert str(f) in str(err.value)


def test_population_drives_each_cav_with_its_own_weights(tmp_path):
    """A population of equal rows is the single true driver; rows that differ change only their CAV."""
    sc = make_scenario(PRESET, "case2", alpha_h=0.3, duration=12.0)
    one = run_scenario(PRESET, sc, n_cav=3, n_upstream=0, driver_scale={"r": 3.0})
    w = scale_weights(BASE, {"r": 3.0})
    same = run_scenario(PRESET, sc, n_upstream=0, drivers=(w, w, w))
    np.testing.assert_allclose(same.u_driver, one.u_driver, atol=1e-12, equal_nan=True)
    mixed = run_scenario(PRESET, sc, n_upstream=0, drivers=(w, BASE, w))
    np.testing.assert_allclose(mixed.u_driver[:, 1], one.u_driver[:, 1], atol=1e-12)
    assert np.max(np.abs(mixed.u_driver[:, 2] - one.u_driver[:, 2])) > 1e-3
    assert mixed.meta["gap_equilibrium"][0] == pytest.approx(one.meta["gap_equilibrium"][0], abs=1e-12)


def test_fmu_engine_equals_python_engine_for_a_population():
    sc = make_scenario(PRESET, "case2", alpha_h=0.3, duration=8.0)
    pop = (scale_weights(BASE, {"q_v": 0.3}), scale_weights(BASE, {"r": 3.0}))
    a = run_scenario(PRESET, sc, backend="python", n_upstream=0, drivers=pop)
    b = run_scenario(PRESET, sc, engine="fmu", n_upstream=0, drivers=pop)
    for f in ("x", "v", "gap", "u", "u_driver", "u_machine"):
        A, B = getattr(a, f), getattr(b, f)
        assert np.nanmax(np.abs(A - B)) <= 1e-9, f


def test_cli_drivers_file(tmp_path):
    f = tmp_path / "pop.csv"
    f.write_text("q_v,r\n0.3,1\n1,3\n")
    out = tmp_path / "m.json"
    cmd = [sys.executable, "-m", "hm_controller.cli", "simulate", "--case", "case2", "--duration", "5",
           "--drivers", str(f), "--csv", str(tmp_path / "t.csv"), "--json", str(out)]
    subprocess.run(cmd, check=True, capture_output=True)
    assert len(json.loads(out.read_text())["measures"]["theta"]) == 1        # 2 CAVs, one pair
    f.write_text("q_v,r\n0.3,0\n")
    bad = subprocess.run(cmd, capture_output=True, text=True)
    assert bad.returncode == 2 and str(f) in bad.stderr and "row 1" in bad.stderr and "r" in bad.stderr
    bad = subprocess.run(cmd + ["--driver-scale", "q_v=0.3"], capture_output=True, text=True)
    assert bad.returncode == 2 and "driver_scale" in bad.stderr
