"""Speed of the FMUs (prints figures and ratios; not a test).

1. ``HMController`` ``doStep`` at horizon 30 with a new authority every step (a linear gradient
   over the whole run) and constraints active: median over many steps, through fmpy and through
   the raw ctypes symbol, minus the bare-call cost of each path (the same call on the ``Vehicle``
   FMU, whose step is a few floating-point operations); and its ratio to the Python controller's
   step (:meth:`hm_controller.SharedController.step`) on the same inputs.
2. The fmpy co-simulation (sequential coupling) of the ``paper`` preset's platoon (5 CAVs, 10
   upstream IDM vehicles), Case 2: simulated time / wall time.

Run: ``python -m hm_controller.benchmarks.bench_fmu`` (``--quick`` for fewer repetitions).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np

from hm_controller.core.controller import SharedController
from hm_controller.fmu.build import MAX_HORIZON, ensure_built
from hm_controller.fmu.fmi import Slave
from hm_controller.fmu.parameters import controller_params
from hm_controller.studies.presets import get_preset
from hm_controller.core.schedules import LinearGradient
from hm_controller.studies.scenarios import make_scenario, run_scenario

NP = MAX_HORIZON - 1
#: Target of the HMController doStep (K = 30, new alpha every step, constraints active) [us].
DOSTEP_TARGET_US = 12.0


def _median_us(fn, n: int) -> float:
    ts = []
    for _ in range(n):
        t0 = time.perf_counter_ns()
        fn()
        ts.append(time.perf_counter_ns() - t0)
    return statistics.median(ts) / 1e3


def bench_controller(n_steps: int, version: int = 2) -> dict:
    """Median doStep of HMController (K = 30, new alpha every step, constraints active)."""
    preset = get_preset("paper")
    cfg = preset.controller
    dt = cfg.dt
    # alpha_h rises by 3e-6 per step: a new authority sequence (a new condensation) at every step,
    # while the state stays where the bounds bind
    sched = lambda: LinearGradient(0.0, 1e5 * dt * 0.3, 0.0, 0.3)  # noqa: E731
    ctrl = Slave(ensure_built("HMController", version), "bench")
    ctrl.initialize(controller_params(cfg, sched(), preset.vehicle_length))
    veh = Slave(ensure_built("Vehicle", version), "bare")
    veh.initialize()
    # the Python controller gets its own ramp (other alpha values: no hit in its condensation cache)
    py = SharedController(cfg, LinearGradient(5000.0, 1e5 * dt * 0.3, 0.0, 0.3), backend="python")
    # the predecessor brakes hard in its plan: the gap and command bounds bind
    plan = np.r_[np.full(15, -7.0), np.zeros(NP - 15)]
    inputs = {"speed": 12.0, "pred_speed": 10.0, "position": -12.0, "pred_position": 0.0, "plan_valid": True,
              "plan_age": 1, "plan_in": plan, "driver_active": True, "u_driver": -1.0}
    ctrl.set_many(inputs)
    t = [0.0]

    def step_fmpy():
        ctrl.do_step(dt, t[0])
        t[0] += dt
    tv = [0.0]

    def bare_fmpy():
        veh.do_step(dt, tv[0])
        tv[0] += dt
    raw_c, raw_v = ctrl.fmu, veh.fmu
    f_c = raw_c.dll.fmi2DoStep if version == 2 else raw_c.dll.fmi3DoStep
    f_v = raw_v.dll.fmi2DoStep if version == 2 else raw_v.dll.fmi3DoStep
    from ctypes import c_double, c_int, c_void_p
    if version == 2:
        f_c.argtypes = f_v.argtypes = [c_void_p, c_double, c_double, c_int]
        extra = (1,)
    else:
        from ctypes import POINTER, c_bool
        f_c.argtypes = f_v.argtypes = [c_void_p, c_double, c_double, c_bool, POINTER(c_bool), POINTER(c_bool),
                                       POINTER(c_bool), POINTER(c_double)]
        extra = (True, None, None, None, None)

    def step_raw():
        f_c(raw_c.component, t[0], dt, *extra)
        t[0] += dt

    def bare_raw():
        f_v(raw_v.component, tv[0], dt, *extra)
        tv[0] += dt
    res = {}
    for _ in range(20):  # warm-up
        step_fmpy()
        bare_fmpy()
    res["fmpy_step_us"] = _median_us(step_fmpy, n_steps)
    res["fmpy_bare_us"] = _median_us(bare_fmpy, n_steps)
    res["raw_step_us"] = _median_us(step_raw, n_steps)
    res["raw_bare_us"] = _median_us(bare_raw, n_steps)
    res["n_active"] = int(ctrl.get("n_active"))
    res["qp_status"] = int(ctrl.get("qp_status"))
    res["alpha_h_last"] = float(ctrl.get("alpha_h"))
    tp = [5000.0]

    def step_py():
        py.step(tp[0], 12.0, 10.0, 7.0, -1.0, plan[:cfg.horizon - 1])
        tp[0] += dt
    for _ in range(5):
        step_py()
    res["python_step_us"] = _median_us(step_py, max(n_steps // 10, 50))
    ctrl.free()
    veh.free()
    res["c_step_us"] = res["raw_step_us"] - res["raw_bare_us"]
    res["c_step_us_via_fmpy"] = res["fmpy_step_us"] - res["fmpy_bare_us"]
    res["ratio_python_over_c"] = res["python_step_us"] / max(res["c_step_us"], 1e-9)
    return res


def bench_platoon(version: int, duration: float) -> dict:
    """Real-time factor of the fmpy co-simulation of the paper's platoon (Case 2)."""
    preset = get_preset("paper")
    sc = make_scenario(preset, "case2", alpha_h=0.3, duration=duration)
    for name in ("Leader", "Vehicle", "HumanDriver", "HMController"):
        ensure_built(name, version)  # a stale FMU is rebuilt before the clock starts
    t0 = time.perf_counter()
    res = run_scenario(preset, sc, engine="fmu", engine_options={"fmi_version": version})
    wall = time.perf_counter() - t0
    t1 = time.perf_counter()
    ref = run_scenario(preset, sc)
    wall_sim = time.perf_counter() - t1
    err = max(float(np.nanmax(np.abs(getattr(ref, f) - getattr(res, f)))) for f in ("x", "v", "a", "u"))
    return {"vehicles": 1 + res.n_cav + res.n_upstream, "simulated_s": float(res.t[-1]), "wall_s": wall,
            "real_time_factor": float(res.t[-1]) / wall, "python_sim_wall_s": wall_sim, "max_err_vs_simulate": err}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions")
    args = ap.parse_args(argv)
    n = 500 if args.quick else 5000
    dur = 30.0 if args.quick else 120.0
    out = sys.stdout
    for v in (2, 3):
        r = bench_controller(n, v)
        out.write(f"FMI {v} HMController doStep, K=30, new alpha every step, {r['n_active']} constraints active:\n"
                  f"  raw ctypes call {r['raw_step_us']:.2f} us - bare call {r['raw_bare_us']:.2f} us = "
                  f"{r['c_step_us']:.2f} us (target <= {DOSTEP_TARGET_US:g} us)\n"
                  f"  via fmpy       {r['fmpy_step_us']:.2f} us - bare call {r['fmpy_bare_us']:.2f} us = "
                  f"{r['c_step_us_via_fmpy']:.2f} us\n"
                  f"  Python SharedController.step {r['python_step_us']:.1f} us: ratio Python / C = "
                  f"{r['ratio_python_over_c']:.1f}\n")
    for v in (2, 3):
        p = bench_platoon(v, dur)
        out.write(f"FMI {v} fmpy co-simulation, {p['vehicles']} vehicles (5 CAVs), {p['simulated_s']:.0f} s simulated "
                  f"in {p['wall_s']:.2f} s: {p['real_time_factor']:.0f}x real time (target >= 100x); "
                  f"hmcacc simulate {p['python_sim_wall_s']:.2f} s; max |cosim - simulate| = "
                  f"{p['max_err_vs_simulate']:.2e}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
