"""Benchmark of the C core's step (the HMController FMU's doStep) and its ratio to Python.

Three scenarios, each a closed loop of one follower behind a predecessor that brakes in
periodic pulses (previewed over the horizon), with the controller configuration of
``fmu_src/tools/bench_core.c`` (Python defaults, plus bounds on ``u_m``, the fused acceleration,
the gap and the speed):

* ``new_alpha_active``: a linear-gradient takeover, so the authority sequence changes every step
  (Theorem 1 recursion, condensation, Cholesky factor every step), with constraints active. The
  target: median <= 10 us at ``K = 30`` (it was 20 us).
* ``new_alpha_mild``: the same with milder braking (about one active constraint).
* ``same_alpha_active``: constant ``alpha_h = 0.3`` (cached condensation), constraints active.
* ``new_alpha_free``: linear gradient, no constraint.

Measured three ways:

1. ``C``: ``bench_core.c`` compiled with the core's flags (``-O2``,
   :func:`hm_controller.ccore.build.build_core_program`), timing ``hmc_step`` alone;
2. ``C via ctypes``: :class:`hm_controller.ccore.binding.CController.step_raw` on the inputs
   of the same closed loop, interleaved with the Python step (so with the caches the Python step
   leaves behind) and back to back (adds only the ctypes call cost, about what fmpy adds to an
   FMU call);
3. ``Python``: :meth:`hm_controller.core.controller.SharedController.step` (``backend="python"``) on
   the same inputs.

Medians; the C-only run is repeated (``--repeat``) and the smallest median per scenario is
kept, since other processes on a shared machine only ever add time. The ratios (measured side
by side) matter more than the absolute figures. Run
``python -m hm_controller.benchmarks.bench_c_core [--horizons 30 100] [--steps N]``.
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from hm_controller import (ConstantAuthority, Constraints, ControllerConfig, LinearGradient,
                           SharedController, Weights)
from hm_controller.ccore import binding as cb
from hm_controller.ccore.build import build_core_program

__all__ = ["run_c_bench", "closed_loop_inputs", "time_python_and_ctypes", "main", "TARGET_US"]

#: Target for the median step at K = 30, new alpha every step, constraints active [us].
TARGET_US = 10.0
BRAKE = {"new_alpha_active": -2.5, "new_alpha_mild": -1.6, "same_alpha_active": -2.5, "new_alpha_free": -0.5}


def _config(K: int, scenario: str):
    """Configuration and schedule factory of ``bench_core.c``'s scenario."""
    human = Weights(1.0, 0.1, 1.0, 20.0, name="human")
    machine = Weights(1.0, 0.01, 1.0, 20.0, name="machine")
    cons = Constraints() if scenario == "new_alpha_free" else Constraints(
        u_min=-1.5, u_max=1.0, a_min=-1.8, a_max=0.8, gap_min=17.0, v_min=0.0, v_max=21.0)
    cfg = ControllerConfig(dt=0.1, horizon=K, human=human, machine=machine, constraints=cons)
    if scenario == "same_alpha_active":
        return cfg, (lambda: ConstantAuthority(0.3))
    return cfg, (lambda: LinearGradient(0.0, 1.0e6, 0.0, 1.0))


def run_c_bench(K: int, steps: int) -> str:
    """Compile and run ``bench_core.c``; return its output."""
    with tempfile.TemporaryDirectory() as tmp:
        exe = build_core_program("bench_core.c", Path(tmp) / "bench_core")
        out = subprocess.run([str(exe), str(K), str(steps)], check=True, capture_output=True, text=True)
    return out.stdout


def closed_loop_inputs(K: int, scenario: str, steps: int):
    """Inputs ``(t, v, v_p, gap, preview)`` of the closed loop of ``bench_core.c`` (run with the C core)."""
    cfg, make = _config(K, scenario)
    ctrl = cb.CController(cfg, make())
    n, dt, brake = K - 1, cfg.dt, BRAKE[scenario]
    v, vp, gap = 20.0, 20.0, cfg.human.gap_ref - 1.0
    out = []
    for k in range(steps):
        t = k * dt
        ti = t + np.arange(n) * dt
        preview = np.where(np.fmod(ti, 8.0) < 3.0, brake, -brake * 0.6)
        out.append((t, v, vp, gap, preview))
        r = ctrl.step_raw(t, v, vp, gap, None, preview)
        gap += dt * (vp - v)
        v = max(v + dt * r.u, 0.0)
        vp = max(vp + dt * preview[0], 0.0)
    return cfg, make, out


def time_python_and_ctypes(K: int, scenario: str, steps: int) -> dict:
    """Median step times [us] of Python and of the C core via ctypes on identical inputs."""
    cfg, make, inputs = closed_loop_inputs(K, scenario, steps)
    py, c = SharedController(cfg, make(), backend="python"), cb.CController(cfg, make())
    tp, tc, active, worst = [], [], [], 0.0
    for t, v, vp, gap, prev in inputs:
        t0 = time.perf_counter()
        a = py.step(t, v, vp, gap, None, prev)
        t1 = time.perf_counter()
        r = c.step_raw(t, v, vp, gap, None, prev)
        t2 = time.perf_counter()
        tp.append(t1 - t0)
        tc.append(t2 - t1)
        active.append(r.n_active)
        worst = max(worst, float(np.max(np.abs(a.machine_plan - np.ctypeslib.as_array(r.machine_plan)[:K - 1]))))
    c2, tb = cb.CController(cfg, make()), []        # the C core alone, back to back (warm caches)
    for t, v, vp, gap, prev in inputs:
        t0 = time.perf_counter()
        c2.step_raw(t, v, vp, gap, None, prev)
        tb.append(time.perf_counter() - t0)
    return {"python_us": float(np.median(tp) * 1e6), "ctypes_us": float(np.median(tc) * 1e6),
            "ctypes_b2b_us": float(np.median(tb) * 1e6), "active": float(np.mean(active)), "max_dU": worst}


def main(argv=None) -> int:
    """Print the C benchmark, the Python comparison and the ratios; exit 1 if the K = 30 target is missed."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizons", type=int, nargs="+", default=[30, 100])
    ap.add_argument("--steps", type=int, default=2000, help="steps of the C-only benchmark")
    ap.add_argument("--py-steps", type=int, default=300, help="steps of the Python comparison")
    ap.add_argument("--repeat", type=int, default=3, help="runs of the C-only benchmark (best median kept)")
    args = ap.parse_args(argv)
    missed = False
    for K in args.horizons:
        c_median, best_line = {}, {}
        for _ in range(max(args.repeat, 1)):
            text = run_c_bench(K, args.steps if K <= 30 else max(args.steps // 4, 50))
            for line in text.splitlines():
                parts = line.split()
                med = float(parts[parts.index("median") + 1])
                if med < c_median.get(parts[0], math.inf):
                    c_median[parts[0]], best_line[parts[0]] = med, line
        print(f"--- C core, hmc_step alone (bench_core.c, -O2), K = {K}, best of {args.repeat} runs")
        for line in best_line.values():
            print(line)
        same = {}        # C alone on the same first py_steps steps as the Python comparison
        for _ in range(max(args.repeat, 1)):
            for line in run_c_bench(K, args.py_steps).splitlines():
                parts = line.split()
                same[parts[0]] = min(same.get(parts[0], math.inf), float(parts[parts.index("median") + 1]))
        print(f"--- the first {args.py_steps} steps of the same closed loops: Python SharedController.step vs C")
        for sc in BRAKE:
            r = time_python_and_ctypes(K, sc, args.py_steps)
            print(f"{sc:18s} K={K:3d} Python {r['python_us']:9.1f} us | C via ctypes {r['ctypes_us']:7.2f} us "
                  f"(x{r['python_us'] / r['ctypes_us']:6.1f}; back to back {r['ctypes_b2b_us']:6.2f} us) "
                  f"| C alone {same[sc]:7.2f} us (x{r['python_us'] / same[sc]:6.1f}) "
                  f"| active {r['active']:.1f} | max |dU_m| {r['max_dU']:.1e}")
        if K == 30:
            ok = c_median["new_alpha_active"] <= TARGET_US
            missed |= not ok
            print(f"target: median hmc_step, K = 30, new alpha every step, constraints active <= {TARGET_US} us: "
                  f"{c_median['new_alpha_active']:.2f} us -> {'met' if ok else 'MISSED'}")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
