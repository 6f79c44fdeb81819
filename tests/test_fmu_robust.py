"""Robustness of the FMUs: bad values, illegal call sequences, FMU states, instances, reset.

Each bad value or call must return Error with a logged message that names the variable (or the
function) -- never crash; an FMU state saved and restored re-runs a step bit-identically (also for
the controller with constraints active and a time-varying authority); several instances in one
process do not interfere; reset returns to the start values.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hm_controller.fmu.build import MAX_HORIZON, ensure_built
from hm_controller.fmu.fmi import FMUError, Slave

VERSIONS = (2, 3)
NP = MAX_HORIZON - 1


def make(name, version, params=None, inputs=None, instance="x"):
    s = Slave(ensure_built(name, version), instance)
    s.enter_init()
    if params:
        s.set_many(params)
    if inputs:
        s.set_many(inputs)
    s.exit_init()
    return s


def controller_params(constrained=True):
    p = {"horizon": 30, "human_gap_ref": 17.0, "machine_gap_ref": 7.0, "machine_r": 0.5, "human_q_v": 0.5,
         "human_q_g": 0.05, "schedule": 2, "t_takeover": 0.2, "ramp_time": 2.0}
    if constrained:
        p.update(u_min=-3.0, u_max=1.0, a_min=-4.0, a_max=2.0, gap_min=2.0)
    return p


CTRL_IN = {"speed": 12.0, "pred_speed": 9.0, "position": -12.0, "pred_position": 0.0, "plan_valid": True,
           "plan_age": 1, "plan_in": np.r_[np.full(10, -5.0), np.zeros(NP - 10)]}

# (model, variable, bad value, expected fragment of the message)
BAD_VALUES = [
    ("Vehicle", "u", math.nan, "u must be a finite"),
    ("Vehicle", "u", math.inf, "u must be a finite"),
    ("Vehicle", "u", 5e3, "u must lie in"),
    ("Vehicle", "tau_a", -1.0, "tau_a must lie in [0, 100]"),
    ("Vehicle", "dt", 0.0, "dt must lie in"),
    ("Vehicle", "n_substeps", 0, "n_substeps must be an integer in [1, 10000]"),
    ("Leader", "profile", 7, "profile must be an integer in [0, 3]"),
    ("Leader", "period", math.nan, "period must be a finite"),
    ("HumanDriver", "speed", math.nan, "speed must be a finite"),
    ("HumanDriver", "kind", 2, "kind must be an integer in [0, 1]"),
    ("HMController", "gap_min", math.nan, "gap_min must be a finite"),
    ("HMController", "human_r", 0.0, "human_r must lie in"),
    ("HMController", "horizon", MAX_HORIZON + 1, f"horizon must be an integer in [2, {MAX_HORIZON}]"),
    ("HMController", "alpha_h_const", 1.3, "alpha_h_const must lie in [0, 1]"),
    ("HMController", "pred_speed", -math.inf, "pred_speed must be a finite"),
]


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("model,var,value,fragment", BAD_VALUES)
def test_bad_value_is_refused_with_a_message(model, var, value, fragment, version):
    s = Slave(ensure_built(model, version), "bad")
    try:
        s.enter_init()
        with pytest.raises(FMUError) as exc:
            s.set(var, value)
        assert exc.value.status == 3
        assert fragment in exc.value.fmu_message
        # the instance is now in the error state: stepping is refused, reset recovers
        with pytest.raises(FMUError):
            s.exit_init()
        s.reset()
        s.initialize()
        s.do_step(0.1)
    finally:
        s.free()


@pytest.mark.parametrize("version", VERSIONS)
def test_bad_array_element_names_the_element(version):
    s = Slave(ensure_built("HMController", version), "arr")
    try:
        s.enter_init()
        bad = np.zeros(NP)
        bad[4] = math.nan
        with pytest.raises(FMUError) as exc:
            s.set("plan_in", bad)
        assert "plan_in[5]" in exc.value.fmu_message
    finally:
        s.free()


@pytest.mark.parametrize("version", VERSIONS)
def test_inconsistent_parameters_refused_at_exit_init(version):
    cases = [("Vehicle", {"tau_a": 0.05}, "tau_a must be 0 or >= dt/n_substeps"),
             ("Leader", {"profile": 1, "amplitude": 12.0}, "amplitude must lie in [0, v_c"),
             ("Leader", {"profile": 3, "n_table": 3, "table_time": np.r_[0.0, 2.0, 1.0, np.arange(3, 64.0)]},
              "table_time must be strictly increasing"),
             ("HMController", {"u_min": -1.0, "u_max": 0.0, "a_min": -2.0, "v_min": 5.0, "v_max": 1.0}, "v_min"),
             ("HumanDriver", {"reaction_delay": 60.0}, "reaction_delay / dt must be at most")]
    for model, params, fragment in cases:
        s = Slave(ensure_built(model, version), "inc")
        try:
            s.enter_init()
            s.set_many(params)
            with pytest.raises(FMUError) as exc:
                s.exit_init()
            assert fragment in exc.value.fmu_message, (model, exc.value.fmu_message)
        finally:
            s.free()


@pytest.mark.parametrize("version", VERSIONS)
def test_illegal_call_sequences_are_refused(version):
    fn = f"fmi{version}"
    s = Slave(ensure_built("Vehicle", version), "seq")
    try:
        with pytest.raises(FMUError) as exc:
            s.do_step(0.1)                      # before initialisation
        assert "DoStep must not be called in state Instantiated" in exc.value.fmu_message
        with pytest.raises(FMUError):
            s.exit_init()                       # exit without enter
        assert "ExitInitializationMode must not be called in state Instantiated" in s.last_message()
        with pytest.raises(FMUError):
            s.get("x")                          # get before initialisation mode
        s.initialize()
        with pytest.raises(FMUError) as exc:
            s.set("dt", 0.2)                    # a fixed parameter after initialisation
        assert "dt is a fixed parameter" in exc.value.fmu_message
        s.reset()
        s.initialize()
        with pytest.raises(FMUError) as exc:
            s.set("x", 1.0)                     # an output
        assert "x is an output" in exc.value.fmu_message
        s.reset()
        s.initialize()
        with pytest.raises(FMUError) as exc:
            s.do_step(0.1, t=0.3)               # wrong communication point
        assert "currentCommunicationPoint must be t0 + n*dt" in exc.value.fmu_message
        s.reset()
        s.initialize()
        with pytest.raises(FMUError) as exc:
            s.do_step(0.15)                     # not a multiple of dt
        assert "positive multiple of dt" in exc.value.fmu_message
        s.reset()
        s.initialize()
        s.do_step(0.1)
        s.terminate()
        with pytest.raises(FMUError):
            s.do_step(0.1)                      # after terminate
        assert f"{fn}DoStep must not be called in state Terminated" in s.last_message()
        assert s.get("x") == pytest.approx(1.0)  # getters stay allowed
        s.reset()
        s.initialize()
        s.do_step(0.3)                          # a multiple of dt: three internal steps
        assert s.get("x") == pytest.approx(3.0)  # three internal steps of 0.1 s at 10 m/s
    finally:
        s.free()


@pytest.mark.parametrize("version", VERSIONS)
def test_wrong_guid_and_type_are_refused(version):
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave
    from hm_controller.fmu.fmi import unpack
    path = ensure_built("Vehicle", version)
    cls = FMU2Slave if version == 2 else FMU3Slave
    fmu = cls(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=unpack(path),
              modelIdentifier="Vehicle", instanceName="g")
    with pytest.raises(Exception):
        fmu.instantiate()
    # (no freeLibrary: the library is shared with the other instances of this process)


def _run(s: Slave, steps, inputs_fn, outputs):
    out = []
    for k in range(steps):
        s.set_many(inputs_fn(k))
        s.do_step(0.1)
        out.append([np.atleast_1d(s.get(o)).copy() for o in outputs])
    return out


MODELS_STATE = [
    ("Vehicle", {"tau_a": 0.3, "a_min": -6.0, "a_max": 2.0, "c_drag": 2e-4, "c_roll": 0.01, "n_substeps": 4},
     lambda k: {"u": 3.0 * math.sin(0.7 * k)}, ["x", "v", "a"]),
    ("Leader", {"profile": 1, "lead_in": True, "t_start": 0.2, "period": 3.0}, lambda k: {}, ["x", "v", "a"]),
    ("HumanDriver", {"kind": 1, "reaction_delay": 0.3},
     lambda k: {"speed": 10.0 + 0.1 * k, "pred_speed": 10.0, "position": -20.0 + k, "pred_position": 0.5 * k},
     ["u", "u_valid"]),
    ("HumanDriver", {"kind": 0, "reaction_delay": 0.2},
     lambda k: {"speed": 10.0, "pred_speed": 9.0 + 0.2 * k, "position": -20.0, "pred_position": 0.0,
                "machine_plan": np.full(NP, -0.1 * k), "alpha_plan": np.full(NP, 0.3)},
     ["u", "u_valid"]),
    ("HMController", controller_params(),
     lambda k: dict(CTRL_IN, speed=12.0 - 0.2 * k, u_driver=-1.0, driver_active=k % 2 == 0),
     ["u", "u_m", "u_h_pred", "qp_status", "n_active", "plan_out", "machine_plan", "alpha_plan"]),
]


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("model,params,inputs,outputs", MODELS_STATE, ids=[m[0] + str(i) for i, m in enumerate(MODELS_STATE)])
def test_state_rollback_and_serialisation_rerun_bit_identically(model, params, inputs, outputs, version):
    s = make(model, version, params)
    try:
        _run(s, 5, inputs, outputs)
        st = s.get_state()
        blob = s.serialize(st)
        ref = _run(s, 6, lambda k: inputs(k + 5), outputs)
        s.set_state(st)
        again = _run(s, 6, lambda k: inputs(k + 5), outputs)
        st2 = s.deserialize(blob)
        s.set_state(st2)
        third = _run(s, 6, lambda k: inputs(k + 5), outputs)
        for a, b, c in zip(ref, again, third):
            for x, y, z in zip(a, b, c):
                assert np.array_equal(x, y) and np.array_equal(x, z)   # bit-identical
        if model == "HMController":
            assert any(r[4][0] > 0 for r in ref), "constraints should be active in this test"
        # a corrupted serialised state is refused, never loaded
        bad = bytearray(blob)
        bad[len(bad) // 2] ^= 0xFF
        with pytest.raises(FMUError) as exc:
            s.deserialize(bytes(bad))
        assert "not a state of this FMU" in exc.value.fmu_message
        with pytest.raises(FMUError):
            s.deserialize(blob[:-1])
        s.free_state(st)
        s.free_state(st2)
    finally:
        s.free()


def _fnv1a(data: bytes, h: int = 1469598103934665603) -> int:
    for b in data:
        h = ((h ^ b) * 1099511628211) & 0xFFFFFFFFFFFFFFFF
    return h


@pytest.mark.parametrize("version", VERSIONS)
def test_state_of_another_build_is_refused_naming_it(version):
    """A serialised state whose checksum holds but whose layout id (bytes 16-23, after magic, size
    and checksum) is another build's is refused with a message saying so; the genuine one loads."""
    import sys
    model, params, inputs, outputs = MODELS_STATE[-1]
    s = make(model, version, params)
    try:
        _run(s, 3, inputs, outputs)
        st = s.get_state()
        blob = bytearray(s.serialize(st))
        order = sys.byteorder
        blob[16:24] = (int.from_bytes(blob[16:24], order) ^ 1).to_bytes(8, order)
        blob[8:16] = _fnv1a(bytes(blob[:8]) + bytes(blob[16:])).to_bytes(8, order)
        with pytest.raises(FMUError) as exc:
            s.deserialize(bytes(blob))
        assert "another build of this FMU" in exc.value.fmu_message
        st2 = s.deserialize(s.serialize(st))
        s.free_state(st2)
        s.free_state(st)
    finally:
        s.free()


@pytest.mark.parametrize("version", VERSIONS)
def test_several_instances_do_not_interfere(version):
    """Two controllers and two vehicles stepped interleaved equal the same ones run alone."""
    def alone(params, inputs, model, outputs):
        s = make(model, version, params)
        try:
            return _run(s, 8, inputs, outputs)
        finally:
            s.free()
    cases = [("HMController", controller_params(), lambda k: dict(CTRL_IN, speed=11.0 + 0.1 * k), ["u", "plan_out"]),
             ("HMController", controller_params(False), lambda k: dict(CTRL_IN, pred_speed=8.0), ["u", "plan_out"]),
             ("Vehicle", {"tau_a": 0.5}, lambda k: {"u": 1.0}, ["x", "v"]),
             ("Vehicle", {}, lambda k: {"u": -2.0}, ["x", "v"])]
    ref = [alone(p, f, m, o) for m, p, f, o in cases]
    inst = [make(m, version, p, instance=f"i{j}") for j, (m, p, f, o) in enumerate(cases)]
    try:
        got = [[] for _ in cases]
        for k in range(8):
            for j, (m, p, f, o) in enumerate(cases):
                inst[j].set_many(f(k))
                inst[j].do_step(0.1)
                got[j].append([np.atleast_1d(inst[j].get(v)).copy() for v in o])
        for r, g in zip(ref, got):
            for a, b in zip(r, g):
                for x, y in zip(a, b):
                    assert np.array_equal(x, y)
    finally:
        for s in inst:
            s.free()


@pytest.mark.parametrize("version", VERSIONS)
def test_reset_restores_start_values_and_reruns_identically(version):
    s = make("HMController", version, controller_params())
    try:
        first = _run(s, 4, lambda k: CTRL_IN, ["u", "plan_out"])
        s.reset()
        s.enter_init()
        start = {r.name: r.start for r in s.vars.values()}
        assert s.get("horizon") == int(start["horizon"]) and s.get("gap_min") == float(start["gap_min"])
        s.set_many(controller_params())
        s.exit_init()
        again = _run(s, 4, lambda k: CTRL_IN, ["u", "plan_out"])
        for a, b in zip(first, again):
            for x, y in zip(a, b):
                assert np.array_equal(x, y)
    finally:
        s.free()


@pytest.mark.parametrize("version", VERSIONS)
def test_extreme_inputs_never_give_nan(version):
    """Inputs at the edges of their ranges: the step returns finite outputs or a logged error."""
    s = make("HMController", version, controller_params())
    rng = np.random.default_rng(5)
    try:
        for k in range(40):
            inp = dict(CTRL_IN, speed=rng.uniform(-1, 200), pred_speed=rng.uniform(-1, 200),
                       position=rng.uniform(-1e6, 0), pred_position=rng.uniform(-1e6, 1e6),
                       plan_in=rng.uniform(-1e3, 1e3, NP), u_driver=rng.uniform(-1e3, 1e3),
                       driver_active=bool(k % 2), plan_age=int(rng.integers(0, 100)))
            s.set_many(inp)
            try:
                s.do_step(0.1)
            except FMUError as exc:
                assert exc.fmu_message, "an error must come with a message"
                s.reset()
                s.initialize(controller_params())
                continue
            vals = np.r_[s.get("u"), s.get("u_m"), s.get("plan_out")]
            assert np.all(np.isfinite(vals))
    finally:
        s.free()


# ---- communication steps: multiples of dt, round-off remainders, the stop time ------------------

@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("model", ["Vehicle", "Leader", "HumanDriver", "HMController"])
def test_roundoff_step_is_a_noop_and_near_multiples_are_accepted(model, version):
    """A step within 1e-9 (relative) of 2 dt does two model steps; |h| < 1e-9 dt does none."""
    a, b = make(model, version, instance="a"), make(model, version, instance="b")
    outs = [n for n, r in a.vars.items() if r.causality == "output"]
    try:
        a.do_step(0.1)
        a.do_step(0.1)
        b.do_step(0.2 * (1.0 + 5e-10))             # a sum of doubles near 2 dt
        b.do_step(1.95e-14, t=0.2)                 # the remainder of 10.0 - sum of 100 x 0.1
        b.do_step(-1e-15, t=0.2)                   # round-off either side of zero
        for n in outs:
            assert np.array_equal(np.asarray(a.get(n)), np.asarray(b.get(n))), n
        if version == 3:
            assert b.get("time") == pytest.approx(0.2, abs=1e-15)   # time unchanged by the no-op
        b.do_step(0.1, t=0.2)                      # the next step starts where the last ended
        a.do_step(0.1)
        for n in outs:
            assert np.array_equal(np.asarray(a.get(n)), np.asarray(b.get(n))), n
        for bad in (0.1 * (1.0 + 1e-6), 1e-8, -0.1):   # neither a multiple nor round-off
            with pytest.raises(FMUError) as exc:
                a.do_step(bad)
            assert "positive multiple of dt" in exc.value.fmu_message
            a.reset()
            a.initialize()
    finally:
        a.free()
        b.free()


@pytest.mark.parametrize("version", VERSIONS)
def test_step_past_a_defined_stop_time_is_refused(version):
    s = Slave(ensure_built("Vehicle", version), "stop")
    try:
        s.enter_init(stop_time=0.3)
        s.exit_init()
        s.do_step(0.2)
        s.do_step(0.1 * (1.0 + 1e-12))              # ends at the stop time up to round-off
        assert s.get("x") == pytest.approx(3.0)
        with pytest.raises(FMUError) as exc:
            s.do_step(0.1)
        msg = exc.value.fmu_message
        assert "after stopTime = 0.29999999999999999 s" in msg or "after stopTime = 0.3" in msg, msg
        assert "would end at 0.4" in msg, msg
        # no stop time defined (reset clears it): stepping on is fine
        s.reset()
        s.enter_init()
        s.exit_init()
        s.do_step(1.0)
        assert s.get("x") == pytest.approx(10.0)
        # a stop time before the start time is refused at setup
        s.reset()
        with pytest.raises(FMUError) as exc:
            s.enter_init(start_time=1.0, stop_time=0.5)
        assert "stopTime must be a finite number >= startTime" in exc.value.fmu_message
    finally:
        s.free()
