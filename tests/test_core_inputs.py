"""Bad input: a ParameterError (ValueError) naming the parameter, the range and the value."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from hm_controller import (ConstantAuthority, ControllerConfig, DirectTakeover, GapAwareAuthority, LinearGradient, PairModel, ParameterError,
                           SharedController, Weights, human_reaction, param_vector)
from hm_controller.core.solve_io import solve_problem

H = Weights(1, 0.2, 1, 25, name="human")


def problem(**over):
    base = {"dt": 0.1, "horizon": 6, "alpha_h": 0.3,
            "human": {"q_v": 1, "q_g": 0.2, "r": 1, "gap_ref": 25},
            "machine": {"q_v": 2, "q_g": 0.02, "r": 0.5, "gap_ref": 15},
            "state": {"dv": 0.5, "gap": 18}}
    base.update(over)
    return base


@pytest.mark.parametrize("alpha", [1.3, -0.1, math.nan])
def test_alpha_out_of_range(alpha):
    with pytest.raises(ParameterError, match=r"alpha_h must lie in \[0(\.0)?, 1(\.0)?\], got"):
        human_reaction(PairModel(0.1), alpha, H, 5)
    with pytest.raises(ValueError, match="alpha_h"):
        ConstantAuthority(alpha)


def test_alpha_sequence_entry_named():
    with pytest.raises(ParameterError, match=r"alpha_h .*got 1.5 at index 2"):
        human_reaction(PairModel(0.1), [0.1, 0.2, 1.5, 0.3], H, 5)


@pytest.mark.parametrize("K", [1, 0, -3, 2.5, 1001, 1e300, 10**400, True])
def test_horizon_outside_its_range(K):
    with pytest.raises(ParameterError, match=r"horizon must be an integer in \[2, 1000\], got"):
        ControllerConfig(horizon=K)


@pytest.mark.parametrize("dt", [0.0, -0.1])
def test_dt_nonpositive(dt):
    with pytest.raises(ParameterError, match=r"dt must lie in \(0(\.0)?, 10(\.0)?\], got"):
        ControllerConfig(dt=dt)


@pytest.mark.parametrize("r", [0.0, -1.0])
def test_r_nonpositive(r):
    with pytest.raises(ParameterError, match=r"machine\.r must lie in \[1e-06, 1000000(\.0)?\], got"):
        Weights(1, 1, r, 10, name="machine")


@pytest.mark.parametrize("key", ["q_v", "q_g"])
def test_q_negative(key):
    kw = dict(q_v=1.0, q_g=1.0, r=1.0, gap_ref=10.0, name="human")
    kw[key] = -0.5
    with pytest.raises(ParameterError, match=rf"human\.{key} must lie in \[0(\.0)?, 1000000(\.0)?\], got -0.5"):
        Weights(**kw)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_nonfinite_state(bad):
    with pytest.raises(ParameterError, match="state must be finite, got"):
        param_vector(5, [bad, 10.0], 10, 10)
    c = SharedController(ControllerConfig(horizon=5, human=H), ConstantAuthority(0.3))
    with pytest.raises(ParameterError, match=r"gap must lie in \[-10000(\.0)?, 10000(\.0)?\], got"):
        c.step(0.0, 10.0, 10.0, bad)


def test_preview_wrong_length():
    with pytest.raises(ParameterError, match="preview must have length 4, got length 3"):
        param_vector(5, [0.0, 10.0], 10, 10, preview=[0.0, 0.0, 0.0])


def test_schedule_names_parameter():
    with pytest.raises(ParameterError, match=r"ramp_time must lie in \(0(\.0)?, inf\), got -1"):
        LinearGradient(0.0, -1.0)


def test_solve_problem_errors():
    with pytest.raises(ParameterError, match="alpha_h"):
        solve_problem(problem(alpha_h=2.0))
    with pytest.raises(ParameterError, match="preview must have length 5"):
        solve_problem(problem(preview=[0.0] * 3))
    with pytest.raises(ParameterError, match="unknown keys"):
        solve_problem(problem(foo=1))


def run_cli(payload: str):
    return subprocess.run([sys.executable, "-m", "hm_controller.cli", "solve"], input=payload,
                          capture_output=True, text=True, timeout=60)


def test_cli_solve_roundtrip():
    res = run_cli(json.dumps(problem(preview=[0.1] * 5, constraints={"u_min": -1, "gap_min": 2})))
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert len(out["u_m"]) == 5 and len(out["u_h"]) == 5 and len(out["x"]) == 6
    assert out["status"] == "optimal"
    assert np.all(np.isfinite(out["u_m"]))


@pytest.mark.parametrize("payload,needle", [
    ("not json", "not valid JSON"),
    (json.dumps(problem(dt=-1)), "dt must lie in"),
    (json.dumps(problem(horizon=1)), "horizon must be an integer"),
    (json.dumps(problem(state={"dv": "x", "gap": 1})), "state.dv"),
])
def test_cli_solve_bad_input_exit_2(payload, needle):
    res = run_cli(payload)
    assert res.returncode == 2
    assert needle in res.stderr
    assert res.stdout == ""


@pytest.mark.parametrize("field, value", [("dt", 1e100), ("dt", True), ("dt", "0.1")])
def test_config_numbers_are_numbers_in_range(field, value):
    with pytest.raises(ParameterError, match=field):
        ControllerConfig(**{field: value})


@pytest.mark.parametrize("key, value", [("q_v", 1e300), ("r", 1e-300), ("gap_ref", 1e9), ("q_g", True),
                                        ("r", "1")])
def test_weights_have_limits(key, value):
    kw = dict(q_v=1.0, q_g=1.0, r=1.0, gap_ref=10.0, name="human")
    kw[key] = value
    with pytest.raises(ParameterError, match=rf"human\.{key} must lie in"):
        Weights(**kw)


@pytest.mark.parametrize("arg, value", [("speed", 1e6), ("pred_speed", -1e6), ("gap", 10**400),
                                        ("t", math.nan), ("u_driver", 1e3)])
def test_step_inputs_have_physical_ranges(arg, value):
    c = SharedController(ControllerConfig(horizon=5, human=H), ConstantAuthority(0.3))
    kw = dict(t=0.0, speed=10.0, pred_speed=10.0, gap=10.0, u_driver=0.0)
    kw[arg] = value
    with pytest.raises(ParameterError, match=rf"{arg} must lie in"):
        c.step(**kw)
    with pytest.raises(ParameterError, match=r"preview must lie in"):
        c.step(0.0, 10.0, 10.0, 10.0, preview=[0.0, 0.0, 1e9, 0.0])


_BASE = {"dt": 0.1, "horizon": 3, "alpha_h": 0, "human": {"q_v": 1, "q_g": 1, "r": 1, "gap_ref": 1},
         "machine": {"q_v": 1, "q_g": 1, "r": 1, "gap_ref": 1}, "state": {"dv": 0, "gap": 1}}


@pytest.mark.parametrize("path, value, message", [
    (("dt",), 1e100, "dt must lie in"),
    (("alpha_h",), True, "alpha_h must lie in"),
    (("alpha_h",), "0.3", "alpha_h must lie in"),
    (("horizon",), 1e300, "horizon must be an integer in [2, 1000]"),
    (("horizon",), 10**30, "horizon must be an integer in [2, 1000]"),
    (("horizon",), 1_000_000_000, "horizon must be an integer in [2, 1000]"),
    (("human", "q_v"), 1e300, "human.q_v must lie in"),
    (("machine", "r"), True, "machine.r must lie in"),
    (("state", "gap"), 10**400, "state.gap must lie in"),
    (("state", "dv"), False, "state.dv must lie in"),
    (("speed",), "20", "speed must lie in"),
    (("preview",), [0.0, True], "preview must be a sequence of real numbers"),
])
def test_solve_refuses_numbers_that_are_not_numbers_or_out_of_range(path, value, message):
    import copy
    import json
    import subprocess
    import sys
    data = copy.deepcopy(_BASE)
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    proc = subprocess.run([sys.executable, "-m", "hm_controller.cli", "solve", "--compact"],
                          input=json.dumps(data), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert message in proc.stderr and "Traceback" not in proc.stderr and proc.stdout == ""


def test_solve_output_is_strict_json():
    import json
    import subprocess
    import sys
    proc = subprocess.run([sys.executable, "-m", "hm_controller.cli", "solve", "--compact"],
                          input=json.dumps(_BASE), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout, parse_constant=lambda c: pytest.fail(f"non-strict JSON constant {c}"))
    assert len(out["u_m"]) == 2 and out["status"] == "optimal"


@pytest.mark.parametrize("call, message", [
    (lambda: LinearGradient().alpha_h(math.nan), "t must be a finite"),
    (lambda: ConstantAuthority(0.3).horizon(0.0, 0.1, -1), "n must be an integer"),
    (lambda: DirectTakeover(1.0).horizon(0.0, -0.1, 3), "dt must lie in"),
    (lambda: GapAwareAuthority(DirectTakeover(0.0)).update(math.inf, 5.0), "t must be a finite"),
])
def test_schedules_check_their_arguments(call, message):
    with pytest.raises(ParameterError, match=message):
        call()
