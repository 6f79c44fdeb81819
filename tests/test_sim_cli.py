"""``hmcacc simulate`` and ``hmcacc reproduce`` from the command line: outputs and bad inputs."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from hm_controller.cli import main

DATA = Path(__file__).parent / "data"


def _sim(tmp_path, *extra):
    return main(["simulate", "--csv", str(tmp_path / "t.csv"), "--json", str(tmp_path / "m.json"), *extra])


def test_simulate_writes_csv_and_json(tmp_path):
    assert _sim(tmp_path, "--case", "case3", "--alpha-h", "0.3", "--duration", "8", "--n-upstream", "2") == 0
    meas = json.loads((tmp_path / "m.json").read_text())
    assert meas["measures"]["collision"] is None and meas["scenario"]["case"] == "case3"
    lines = (tmp_path / "t.csv").read_text().splitlines()
    assert lines[0].split(",")[:6] == ["time", "vehicle", "kind", "position", "speed", "acceleration"]
    assert len(lines) == 1 + 80 * (1 + 5 + 2)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.json", "t.csv"]


def test_simulate_csv_profile_and_recorded_driver(tmp_path):
    rec = tmp_path / "rec.csv"
    rec.write_text("time,u\n0,0\n10,-0.5\n")
    assert _sim(tmp_path, "--case", "csv", "--profile", str(DATA / "sim_leader_profile.csv"),
                "--schedule", "linear", "--driver", "recorded", "--driver-csv", str(rec), "--n-cav", "2",
                "--n-upstream", "0", "--duration", "10") == 0
    assert json.loads((tmp_path / "m.json").read_text())["measures"]["steps"] == 100


@pytest.mark.parametrize("args, message", [
    (["--case", "case9"], "case must be one of"),
    (["--preset", "nope"], "preset must be one of"),
    (["--case", "csv", "--profile", str(DATA / "sim_profile_bad_text.csv")], "must be a number"),
    (["--case", "csv", "--profile", str(DATA / "sim_profile_bad_time.csv")], "strictly increasing"),
    (["--n-cav", "-1"], "n_cav must be an integer in [1, inf], got -1"),
    (["--case", "case3", "--duration", "0.5"], "reaction delay (8 steps) must be shorter than the run (5 steps)"),
    (["--case", "case3", "--duration", "2", "--v2v-delay", "40"], "v2v_delay (40 steps) must be shorter"),
    (["--schedule", "sometimes"], "schedule must be one of"),
    (["--driver", "robot"], "driver must be one of"),
    (["--alpha-h", "1.5"], "alpha_h must lie in [0.0, 1.0], got 1.5"),
    # options that would be ignored are refused
    (["--case", "case2", "--strategy", "direct"], "strategy does not apply to case2"),
    (["--case", "case2", "--profile", "x.csv"], "profile does not apply to case2"),
    (["--case", "case3", "--t-takeover", "3"], "t_takeover does not apply to case3"),
    (["--case", "case1", "--alpha-h", "0.5"], "alpha_h does not apply to case1"),
    (["--case", "case1", "--strategy", "direct", "--ramp-time", "4"], "ramp_time does not apply"),
    (["--case", "case2", "--schedule", "direct", "--ramp-time", "4"], "ramp_time does not apply"),
    (["--vehicle", "double-integrator", "--actuator-lag", "0.3"], "actuator_lag applies to the limited vehicle"),
    (["--driver", "idm", "--driver-csv", "x.csv"], "driver_csv applies to the recorded driver"),
    # resource limits and seeds, before anything is allocated
    (["--seed", "-1"], "seed must be an integer >= 0"),
    (["--duration", "1e12"], "at most 2e+08"),
    (["--n-upstream", "10000000"], "at most 2e+08"),
    # the Case 2 excitation
    (["--case", "case3", "--period", "30"], "--period applies to --case case2 only"),
    (["--case", "case1", "--period", "30", "--amplitude", "0.1"], "--period and --amplitude apply to --case case2"),
    (["--period", "-3"], "case2.period must lie in (0.0, inf), got -3.0"),
    (["--amplitude", "12"], "case2.amplitude must be < cruise_speed"),
    (["--period", "40", "--duration", "60"], "case2.eval_periods * case2.period must be <="),
])
def test_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, args, message):
    assert _sim(tmp_path, *args) == 2
    err = capsys.readouterr().err
    assert message in err
    assert list(tmp_path.iterdir()) == []


def test_simulate_case2_with_another_excitation(tmp_path):
    """--period and --amplitude set the leader's sinusoid; the duration keeps the number of periods."""
    import numpy as np
    from hm_controller.studies.presets import get_preset
    c2 = get_preset("headway").case2
    period, amp = 7.0, 0.3
    assert _sim(tmp_path, "--preset", "headway", "--period", str(period), "--amplitude", str(amp), "--n-cav", "1",
                "--n-upstream", "0") == 0
    rows = [ln.split(",") for ln in (tmp_path / "t.csv").read_text().splitlines()[1:]]
    lead = np.array([[float(r[0]), float(r[4])] for r in rows if r[2] == "leader"])
    t, v = lead[:, 0], lead[:, 1]
    assert t[-1] == pytest.approx(c2.duration * period / c2.period, abs=0.11)
    late = t > c2.t_start + 2 * period                 # past the lead-in half period
    v0 = get_preset("headway").cruise_speed
    assert np.max(np.abs(v[late] - v0)) == pytest.approx(amp, rel=0.02)
    # one period later the leader's speed repeats
    k = int(round(period / (t[1] - t[0])))
    idx = np.flatnonzero(late)[:-k]
    assert np.max(np.abs(v[idx + k] - v[idx])) < 1e-9


def test_console_script_exit_code(tmp_path):
    out = subprocess.run([sys.executable, "-m", "hm_controller.cli", "simulate", "--case", "nope",
                          "--csv", str(tmp_path / "a.csv"), "--json", str(tmp_path / "b.json")],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "case must be one of" in out.stderr
    assert list(tmp_path.iterdir()) == []


def test_reproduce_unknown_preset_writes_nothing(tmp_path, capsys):
    assert main(["reproduce", "--preset", "nope", "--out", str(tmp_path / "res")]) == 2
    assert not (tmp_path / "res").exists()
