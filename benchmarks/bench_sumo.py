"""Speed of the sumo engine (prints figures and ratios; not a test).

Case 1 of the ``paper`` preset (5 CAVs, 10 upstream IDM vehicles, 40 s, direct takeover) with the
C backend of the controller: simulated time / wall time of the ``sumo`` engine through libsumo
(and through TraCI), side by side with the Python engine on the same scenario, medians of
interleaved runs (the generated road is built once per process, before the timed runs). Then the
wall time of ``hmcacc baseline sumo-toc``'s computation.

Run: ``python -m hm_controller.benchmarks.bench_sumo`` (``--quick`` for fewer repetitions).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

from hm_controller.studies.presets import get_preset
from hm_controller.studies.scenarios import case1, run_scenario


def bench_case1(repeats: int, traci: bool = True) -> dict:
    """Median wall times [s] of Case 1 on the python and sumo engines (and TraCI), interleaved."""
    from hm_controller.sim.engines.sumo_network import require_sumo
    require_sumo()
    preset = get_preset("paper")
    sc = case1(preset, "direct")
    runs = {"python": dict(), "sumo": dict(engine="sumo")}
    if traci:
        runs["sumo-traci"] = dict(engine="sumo", engine_options={"traci": True})
    for kw in runs.values():                      # warm-up: imports, the C core, the generated road
        run_scenario(preset, sc, backend="c", position_update="semi-implicit", **kw)
    times = {k: [] for k in runs}
    for _ in range(repeats):
        for name, kw in runs.items():
            t0 = time.perf_counter()
            run_scenario(preset, sc, backend="c", position_update="semi-implicit", **kw)
            times[name].append(time.perf_counter() - t0)
    med = {k: statistics.median(v) for k, v in times.items()}
    out = {"simulated_s": sc.duration, "wall_s": med,
           "real_time_factor": {k: sc.duration / v for k, v in med.items()},
           "sumo_over_python": med["sumo"] / med["python"]}
    if traci:
        out["traci_over_libsumo"] = med["sumo-traci"] / med["sumo"]
    return out


def bench_baseline() -> float:
    """Wall time [s] of the sumo-toc baseline (both cases, 8 runs)."""
    from hm_controller.studies.sumo_toc import baseline
    return baseline(get_preset("paper"))["runtime_s"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions")
    args = ap.parse_args(argv)
    from hm_controller.studies.sumo_toc import sumo_available
    if not sumo_available():
        sys.stdout.write("skipped: SUMO is not installed (pip install 'hmcacc[sumo]')\n")
        return 0
    r = bench_case1(3 if args.quick else 7)
    out = sys.stdout
    out.write(f"Case 1 (5 CAVs, 10 upstream, {r['simulated_s']:.0f} s simulated, C backend), median wall time:\n")
    for k, w in r["wall_s"].items():
        out.write(f"  {k:<11} {w:.3f} s: {r['real_time_factor'][k]:.0f}x real time"
                  + (" (target >= 200x)" if k == "sumo" else "") + "\n")
    out.write(f"  sumo / python = {r['sumo_over_python']:.2f}; traci / libsumo = {r['traci_over_libsumo']:.2f}\n")
    out.write(f"hmcacc baseline sumo-toc (8 runs): {bench_baseline():.2f} s (target < 30 s)\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
