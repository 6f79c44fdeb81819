"""Property-based tests (Hypothesis): every generated input gives either a clear rejection
(ParameterError, exit code 2) or a finite result; never a crash, a traceback or a NaN.

The number of examples is kept small for CI (``HMCACC_PROPERTY_EXAMPLES`` raises it).
"""

import json
import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from hm_controller import ConstantAuthority, ControllerConfig, LinearGradient, ParameterError, SharedController
from hm_controller.core.params import Constraints
from hm_controller.core.solve_io import solve_problem

N = int(os.environ.get("HMCACC_PROPERTY_EXAMPLES", "60"))
SETTINGS = settings(max_examples=N, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])

#: Numbers of every kind a user or a file may give: ordinary, huge, tiny, special, and things
#: that are not numbers at all.
wild_number = st.one_of(
    st.floats(-50, 50), st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**6, 10**6),
    st.sampled_from([0, 1, -1, 1e300, -1e300, 1e-300, 10**400, True, False, None, "0.3", [0.1]]))
sane_positive = st.floats(0.01, 20)


def _finite_tree(obj) -> bool:
    if isinstance(obj, dict):
        return all(_finite_tree(v) for v in obj.values())
    if isinstance(obj, (list, tuple)):
        return all(_finite_tree(v) for v in obj)
    if isinstance(obj, float):
        return math.isfinite(obj)
    return True


@st.composite
def problems(draw):
    """A ``hmcacc solve`` problem: mostly valid, with one or two fields made wild."""
    K = draw(st.integers(2, 12))
    w = lambda: {"q_v": draw(sane_positive), "q_g": draw(sane_positive), "r": draw(sane_positive),  # noqa: E731
                 "gap_ref": draw(st.floats(0, 30))}
    data = {"dt": draw(st.sampled_from([0.05, 0.1, 0.2])), "horizon": K,
            "alpha_h": draw(st.one_of(st.floats(0, 1), st.lists(st.floats(0, 1), min_size=K - 1, max_size=K - 1))),
            "human": w(), "machine": w(),
            "state": {"dv": draw(st.floats(-10, 10)), "gap": draw(st.floats(0.5, 60))},
            "speed": draw(st.floats(0, 40)),
            "preview": draw(st.one_of(st.none(), st.lists(st.floats(-8, 3), min_size=K - 1, max_size=K - 1))),
            "constraints": draw(st.fixed_dictionaries({}, optional={
                "u_min": st.floats(-9, -1), "u_max": st.floats(0.5, 4), "a_min": st.floats(-9, -1),
                "a_max": st.floats(0.5, 4), "gap_min": st.floats(0, 5), "v_min": st.just(0.0),
                "v_max": st.floats(20, 60)}))}
    for _ in range(draw(st.integers(0, 2))):
        where = draw(st.sampled_from(["dt", "horizon", "alpha_h", "speed", "human.q_v", "machine.r",
                                      "human.gap_ref", "state.dv", "state.gap", "constraints.u_min",
                                      "constraints.gap_min"]))
        node, key = (data, where) if "." not in where else (data[where.split(".")[0]], where.split(".")[1])
        node[key] = draw(wild_number)
    return data


@SETTINGS
@given(problems())
def test_solve_rejects_clearly_or_returns_finite_numbers(problem):
    try:
        out = solve_problem(problem)
    except ParameterError as exc:
        assert str(exc)          # a message naming the problem
        event("rejected")
        return
    event(f"solved: {out['status']}")
    assert _finite_tree(out), out
    json.dumps(out, allow_nan=False)
    K = problem["horizon"]
    assert len(out["u_m"]) == len(out["u_h"]) == len(out["u"]) == K - 1 and len(out["x"]) == K
    assert out["status"] in ("optimal", "softened", "fallback", "unenforceable")
    # a status never hides a violated bound (tests/test_statuses.py checks the residuals themselves)
    assert (out["status"] == "optimal") <= (out["violated"] == [])
    assert (out["status"] == "unenforceable") <= (out["violated"] != [])


@st.composite
def steps(draw):
    return dict(t=draw(st.one_of(st.floats(0, 100), wild_number)), speed=draw(st.one_of(st.floats(0, 40), wild_number)),
                pred_speed=draw(st.floats(0, 40)), gap=draw(st.one_of(st.floats(0.5, 60), wild_number)),
                u_driver=draw(st.one_of(st.none(), st.floats(-8, 3), wild_number)),
                preview=draw(st.one_of(st.none(), st.lists(st.floats(-8, 3), min_size=9, max_size=9),
                                       st.lists(wild_number, min_size=9, max_size=9))))


_CFG = ControllerConfig(horizon=10, constraints=Constraints(u_min=-6.0, u_max=2.0, a_min=-6.0, a_max=2.0,
                                                           gap_min=2.0, v_min=0.0))


@pytest.mark.parametrize("backend", ["c", "python"])
@SETTINGS
@given(st.lists(steps(), min_size=1, max_size=6), st.booleans())
def test_controller_step_rejects_clearly_or_returns_finite_numbers(backend, seq, ramp):
    ctl = SharedController(_CFG, LinearGradient(1.0, 5.0) if ramp else ConstantAuthority(0.3), backend=backend)
    for kw in seq:
        try:
            res = ctl.step(**kw)
        except ParameterError as exc:
            assert str(exc)
            event("a step rejected")
            continue
        event(f"a step solved: {res.status}")
        for arr in (res.plan, res.machine_plan, res.human_plan, res.states):
            assert np.all(np.isfinite(arr))
        assert all(math.isfinite(x) for x in (res.u, res.u_m, res.u_h_pred, res.u_driver, res.alpha_h))


@SETTINGS
@given(st.lists(st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr),
                                   st.text(max_size=6), st.integers(-5, 5).map(str)), min_size=1, max_size=3),
                max_size=6),
       st.sampled_from(["time,speed", "time,u", "\ufefftime,speed", "time", "speed,time"]))
def test_csv_tables_reject_clearly_or_load(tmp_path_factory, rows, header):
    from hm_controller.sim.drivers import load_recorded_commands
    from hm_controller.sim.leader import load_speed_profile
    f = tmp_path_factory.mktemp("csv") / "t.csv"
    f.write_text(header + "\n" + "\n".join(",".join(r) for r in rows) + "\n", encoding="utf-8")
    for load in (load_speed_profile, load_recorded_commands):
        try:
            table = load(f)
        except ParameterError as exc:
            assert str(f) in str(exc)
            event("rejected")
            continue
        event("loaded")
        arrays = [table.time, table.v] if hasattr(table, "v") else [table.time, table.u]
        assert all(np.all(np.isfinite(a)) for a in arrays) and np.all(np.diff(table.time) > 0)


CLI_OPTIONS = {
    "--case": st.sampled_from(["case1", "case2", "case3", "case9"]),
    "--alpha-h": st.sampled_from(["0.3", "1.5", "-1", "nan", "x"]),
    "--n-cav": st.sampled_from(["1", "2", "0", "-1", "2.5"]),
    "--n-upstream": st.sampled_from(["0", "1", "-2"]),
    "--reaction-delay": st.sampled_from(["0", "0.5", "-1", "inf", "1e9"]),
    "--v2v-delay": st.sampled_from(["1", "2", "0"]),
    "--packet-loss": st.sampled_from(["0", "0.3", "1", "nan"]),
    "--vehicle": st.sampled_from(["limited", "double-integrator", "boat"]),
    "--actuator-lag": st.sampled_from(["0", "0.5", "0.05", "1e9"]),
    "--driver": st.sampled_from(["mpc", "idm", "robot"]),
    "--seed": st.sampled_from(["0", "7", "-1"]),
    "--strategy": st.sampled_from(["linear", "direct", "sideways"]),
    "--t-takeover": st.sampled_from(["1", "-1", "nan"]),
}


@settings(max_examples=max(N // 3, 10), deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(st.dictionaries(st.sampled_from(sorted(CLI_OPTIONS)), st.just(None), max_size=5).flatmap(
    lambda d: st.fixed_dictionaries({k: CLI_OPTIONS[k] for k in d})))
def test_simulate_options_exit_0_or_2(tmp_path, capsys, options):
    import tempfile
    from hm_controller.cli import main
    d = __import__("pathlib").Path(tempfile.mkdtemp(dir=tmp_path))      # one folder per example
    out = d / "o"
    argv = ["simulate", "--duration", "3", *[x for kv in options.items() for x in kv],
            "--csv", str(out) + ".csv", "--json", str(out) + ".json"]
    try:
        rc = main(argv)
    except SystemExit as exc:          # argparse rejects a malformed value (exit code 2)
        rc = exc.code
    err = capsys.readouterr().err
    assert rc in (0, 2), (argv, err)
    event(f"exit {rc}")
    if rc == 0:
        meas = json.loads((d / "o.json").read_text())["measures"]
        assert meas["steps"] >= 1
    else:
        assert err and not (d / "o.csv").exists()
