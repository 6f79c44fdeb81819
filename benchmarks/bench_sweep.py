"""Throughput of ``hmcacc sweep``: Case 2 runs per second on a local Dask cluster, and the CPU time
of one run.

The run is the paper preset's Case 2 (5 CAVs, 10 upstream IDM vehicles, 144 s) as ``hmcacc
simulate --case case2`` makes it: one sweep run (:func:`hm_controller.studies.sweep.execute_run`).

* seconds of one core per run (``time.process_time`` of this process, median) with each
  controller backend (the C core is the default of every run);
* runs per second of a sweep of ``--runs`` such runs (``alpha_h`` spread over [0, 1]) on a
  :class:`distributed.LocalCluster` with 1 and 2 single-threaded worker processes (wall time from
  the first submission to the last result, the cluster started beforehand), and the speed-up.

Targets (the sweep's design figures): at most :data:`TARGET_CPU_S` of one core per run with the C
backend, and a 2-worker speed-up of at least :data:`TARGET_SPEEDUP` on a 2-core machine that
nothing else loads. On a shared machine the speed-up measures the load as much as the sweep.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

__all__ = ["TARGET_CPU_S", "TARGET_SPEEDUP", "cpu_per_run", "throughput", "main"]

#: Target CPU time of one Case 2 run with the C backend [s].
TARGET_CPU_S = 0.5
#: Target speed-up of 2 workers over 1 [-].
TARGET_SPEEDUP = 1.7


def _spec(n_runs: int, backend: str | None = None):
    from hm_controller.studies.sweep_spec import parse_spec
    grid = {"alpha_h": [round(i / max(n_runs - 1, 1), 6) for i in range(n_runs)]}
    return parse_spec({"sweep": {"seed": 1}, "fixed": {"case": "case2"}, "grid": grid})


def cpu_per_run(repeat: int = 3) -> dict:
    """Median CPU seconds of one core per Case 2 run, by backend (``c``, ``python``)."""
    from hm_controller.perf import blas_single_thread
    from hm_controller.studies.presets import get_preset
    from hm_controller.studies.simulate import prepare_simulation, run_simulation, simulate_parser
    from dataclasses import replace

    from hm_controller.studies.scenarios import run_spec
    spec = _spec(1)
    run = spec.runs[0]
    out = {}
    with blas_single_thread():
        sim = prepare_simulation(simulate_parser().parse_args(list(run.argv)))
        times = []
        for _ in range(repeat):
            t0 = time.process_time()
            run_simulation(sim)
            times.append(time.process_time() - t0)
        out["default (sweep run)"] = statistics.median(times)
        P = get_preset("paper")
        for backend in ("c", "python"):
            times = []
            for _ in range(repeat if backend == "c" else 1):
                t0 = time.process_time()
                run_spec(P, sim.scenario, replace(sim.spec, backend=backend))
                times.append(time.process_time() - t0)
            out[backend] = statistics.median(times)
    return out


def timed_batch(kind: str, runs: list) -> tuple:
    """:func:`~hm_controller.studies.sweep.execute_batch` and the worker's CPU seconds for it."""
    from hm_controller.studies.sweep import execute_batch
    t0 = time.process_time()
    rows = execute_batch(kind, runs)
    return rows, time.process_time() - t0


def throughput(n_runs: int = 8, workers=(1, 2)) -> dict:
    """Runs per second of a sweep of ``n_runs`` Case 2 runs with each number of ``workers``, and
    the CPU seconds the workers spent (their ratio to the wall time shows how much of the cores
    the sweep had)."""
    from distributed import as_completed
    from hm_controller.parallel import make_client
    from hm_controller.studies.sweep_spec import parse_spec
    spec = _spec(n_runs)
    warm = parse_spec({"fixed": {"case": "case2", "duration": 3.0}}).runs[0]
    out = {}
    for n in workers:
        client = make_client(None, n)
        try:
            client.wait_for_workers(n)
            # warm each worker (imports, the C core) outside the timing
            client.run(timed_batch, spec.kind, [warm])
            t0 = time.perf_counter()
            futs = [client.submit(timed_batch, spec.kind, [r], pure=False) for r in spec.runs]
            got = [f.result() for f in as_completed(futs)]
            dt = time.perf_counter() - t0
        finally:
            cluster = client.cluster
            client.close()
            cluster.close()
        bad = [r["error"] for rows, _ in got for r in rows if r["status"] != "ok"]
        if bad:
            raise RuntimeError(f"benchmark run failed: {bad[0]}")
        cpu = sum(c for _, c in got)
        out[n] = {"runs": n_runs, "seconds": dt, "runs_per_s": n_runs / dt, "worker_cpu_s": cpu,
                  "cores_used": cpu / dt}
    return out


def main(argv=None) -> int:
    """``python -m hm_controller.benchmarks.bench_sweep`` (and ``hmcacc bench --suite sweep``)."""
    ap = argparse.ArgumentParser(prog="bench_sweep", description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=8, help="Case 2 runs per sweep (default 8)")
    ap.add_argument("--repeat", type=int, default=3, help="repetitions of the CPU timing (median)")
    ap.add_argument("--json", default=None, help="also write the figures to this JSON file")
    args = ap.parse_args(argv)
    cpu = cpu_per_run(args.repeat)
    print("Case 2 (5 CAVs, 10 upstream, 144 s), CPU seconds of one core per run:")
    for k, v in cpu.items():
        print(f"  {k:<22s} {v:7.3f} s")
    print(f"  C backend target <= {TARGET_CPU_S} s: {'met' if cpu['c'] <= TARGET_CPU_S else 'NOT met'}; "
          f"python/c ratio {cpu['python'] / cpu['c']:.1f}")
    tp = throughput(args.runs)
    print(f"sweep of {args.runs} runs on a LocalCluster ({os.cpu_count()} cores here):")
    for n, r in tp.items():
        print(f"  {n} worker(s): {r['runs_per_s']:.2f} runs/s ({r['seconds']:.1f} s; workers used "
              f"{r['worker_cpu_s']:.1f} CPU s = {r['cores_used']:.2f} cores)")
    speedup = tp[2]["runs_per_s"] / tp[1]["runs_per_s"]
    cpu_ratio = (tp[1]["worker_cpu_s"] / tp[1]["runs"]) / (tp[2]["worker_cpu_s"] / tp[2]["runs"])
    print(f"  speed-up 2 vs 1 workers: {speedup:.2f} (target >= {TARGET_SPEEDUP}; load average now "
          f"{os.getloadavg()[0]:.1f}); per-run CPU 1 worker / 2 workers {cpu_ratio:.2f} (1: no overhead "
          f"from running two at once); cores the sweep got: {tp[1]['cores_used']:.2f} and {tp[2]['cores_used']:.2f}")
    if args.json:
        from hm_controller.files import commit_files
        commit_files({args.json: json.dumps({"cpu_s_per_run": cpu, "throughput": tp, "speedup": speedup,
                                             "loadavg": os.getloadavg()[0]}, indent=2) + "\n"})
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
