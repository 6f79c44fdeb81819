"""Speed of the interval proofs over alpha intervals (verification/proofs/), printed as ratios.

``python -m hm_controller.benchmarks.bench_proofs [--preset headway]`` times, on one preset: the
band proof (``alpha_star_band_proof``, target 60 s), the continuous-in-alpha proof at the Case 2
frequency on ``[0, alpha*]``, and the sampled robust ``alpha*`` over the driver box (target 600 s,
``--robust``), in this process and (``--workers``, default one per core) on a local Dask cluster as
``hmcacc verify`` runs them, side by side. A ratio below 1 meets the target. Each runs once (they
take seconds to minutes).
"""

from __future__ import annotations

import argparse
import sys
import time

__all__ = ["main", "TARGETS"]

#: Targets [s].
TARGETS = {"band_proof": 60.0, "theta0_proof": 60.0, "robust": 600.0}


def main(argv=None) -> int:
    """Print ``name: time [s] / target [s] = ratio`` and what was proven; exit 0."""
    ap = argparse.ArgumentParser(prog="python -m hm_controller.benchmarks.bench_proofs",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="headway")
    ap.add_argument("--robust", action="store_true", help="also time the robust alpha* (minutes)")
    ap.add_argument("--budget", type=float, default=None, help="time budget of each proof [s]")
    ap.add_argument("--workers", type=int, default=0,
                    help="also time the Case 2 frequency proof and the robust alpha* on a local Dask cluster "
                         "of this many workers, as 'hmcacc verify' runs them (0: one per core; 1: skip)")
    args = ap.parse_args(argv)
    from hm_controller.studies.presets import get_preset
    from hm_controller.verification.proofs.sweep import alpha_star_band_proof
    from hm_controller.verification.robust import alpha_star_robust
    from hm_controller.verification.agreement import loop_from_preset
    from hm_controller.verification.bounds import alpha_star
    from hm_controller.verification.frequency import excitation_theta
    from hm_controller.verification.report import THETA_LO
    p = get_preset(args.preset)
    cfg, loop = p.controller, loop_from_preset(p)
    th0 = excitation_theta(p.case2.period, p.dt)
    rows = {}
    t = time.perf_counter()
    a_band = alpha_star(cfg, loop, "band", certify=False).value
    r = alpha_star_band_proof(cfg, loop, a_band, THETA_LO, budget_s=args.budget)
    rows["band_proof"] = (time.perf_counter() - t, r["alpha_range"], r["theta_range"])
    t = time.perf_counter()
    a0 = alpha_star(cfg, loop, "theta0", th0).value
    r = alpha_star_band_proof(cfg, loop, a0, th0, th0, budget_s=args.budget)
    rows["theta0_proof"] = (time.perf_counter() - t, r["alpha_range"], r["theta_range"])
    if args.robust:
        t = time.perf_counter()
        rb = alpha_star_robust(cfg, loop, th0)
        rows["robust"] = (time.perf_counter() - t, rb["value"], rb["witness"])
    if args.workers != 1:
        from hm_controller.parallel import LazyClient
        from hm_controller.verification.cli import BAND_CHUNKS_PER_WORKER, CHUNKS_PER_WORKER
        cluster = LazyClient(None, args.workers or None)
        try:
            n, mapper = cluster.workers(), cluster.map
            t = time.perf_counter()
            r = alpha_star_band_proof(cfg, loop, a_band, THETA_LO, budget_s=args.budget,
                                      chunks=BAND_CHUNKS_PER_WORKER * n, mapper=mapper)
            rows[f"band_proof_{n}_workers"] = (time.perf_counter() - t, r["alpha_range"], r["theta_range"])
            t = time.perf_counter()
            r = alpha_star_band_proof(cfg, loop, a0, th0, th0, budget_s=args.budget,
                                      chunks=CHUNKS_PER_WORKER * n, mapper=mapper, spacing="top")
            rows[f"theta0_proof_{n}_workers"] = (time.perf_counter() - t, r["alpha_range"], r["theta_range"])
            if args.robust:
                t = time.perf_counter()
                rb = alpha_star_robust(cfg, loop, th0, mapper=mapper)
                rows[f"robust_{n}_workers"] = (time.perf_counter() - t, rb["value"], rb["witness"])
        finally:
            cluster.close()
    for name, (sec, what, where) in rows.items():
        tgt = TARGETS[name.split("_workers")[0].rsplit("_", 1)[0] if name.endswith("_workers") else name]
        sys.stdout.write(f"{name} ({args.preset}): {sec:.1f} s / {tgt:.0f} s = {sec / tgt:.3f}; result {what} "
                         f"({where})\n")
    for base in ("band_proof", "theta0_proof", "robust"):
        par = [k for k in rows if k.startswith(base + "_") and k.endswith("_workers")]
        if base in rows and par:
            sys.stdout.write(f"{base}: speed-up on the cluster {rows[base][0] / rows[par[0]][0]:.2f} "
                             f"(results: {rows[base][1]} in one process, {rows[par[0]][1]} on the cluster; the "
                             f"pieces' edges move the last box)\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
