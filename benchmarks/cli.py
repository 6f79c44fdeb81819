"""``hmcacc bench``: run the benchmarks and print their tables.

Without ``--suite`` only the controller benchmark runs
(:mod:`hm_controller.benchmarks.bench_controller`): for the backend given by ``--backend``, or for
both backends with their ratio side by side;
``--suite all`` also runs the C core (``hm_controller.benchmarks.bench_c_core``), the FMUs
(``hm_controller.benchmarks.bench_fmu``), the sweep throughput
(``hm_controller.benchmarks.bench_sweep``), the analytic alpha* timing
(``hm_controller.verification.bench``) and the interval proofs
(``hm_controller.benchmarks.bench_proofs``), each with its defaults.
"""

from __future__ import annotations

import importlib
import json
import sys

__all__ = ["add_parser"]

#: Other suites: name -> module with ``main(argv) -> int``.
SUITES = {"c-core": "hm_controller.benchmarks.bench_c_core", "fmu": "hm_controller.benchmarks.bench_fmu",
          "alpha-star": "hm_controller.verification.bench", "sumo": "hm_controller.benchmarks.bench_sumo",
          "identify": "hm_controller.benchmarks.bench_identify",
          "sweep": "hm_controller.benchmarks.bench_sweep",
          "proofs": "hm_controller.benchmarks.bench_proofs"}


def _cmd(args) -> int:
    from hm_controller.ccore.build import MAX_HORIZON
    from hm_controller.core.controller import BACKENDS
    from hm_controller.files import check_file_destination, commit_files
    from hm_controller.validation import check_int_range

    from . import bench_controller
    check_int_range("--steps", args.steps, 1)
    for k in args.horizon:
        check_int_range("--horizon", k, 2, MAX_HORIZON)
    out = check_file_destination("--json", args.json) if args.json else None
    backends = [args.backend] if args.backend else list(BACKENDS)
    results = {}
    for backend in backends:
        # cvxpy and DAQP solve the same QPs whatever the backend: time them once
        compare = backend == backends[-1]
        results[backend] = bench_controller.run(horizons=tuple(args.horizon), steps=args.steps, backend=backend,
                                                compare=compare)
        print(bench_controller.format_table(results[backend]))
        print()
    if len(backends) == 2:
        print(bench_controller.format_ratios(results["c"], results["python"]))
    if out is not None:
        commit_files({out: json.dumps(bench_controller.cases_json(results.values()), indent=2) + "\n"})
    names = list(SUITES) if args.suite == ["all"] else (args.suite or [])
    rc = 0
    for name in names:
        print(f"\n== {name} ({SUITES[name]}) ==")
        sys.stdout.flush()
        rc |= int(importlib.import_module(SUITES[name]).main([]) or 0)
    return rc


def add_parser(sub) -> None:
    """Register ``bench``."""
    p = sub.add_parser("bench", help="benchmark one controller step (C and Python backends) against cvxpy and DAQP")
    p.add_argument("--horizon", type=int, nargs="+", default=[30, 100], help="horizons K")
    p.add_argument("--steps", type=int, default=300, help="steps per case")
    p.add_argument("--backend", choices=["c", "python"],
                   help="SharedController backend (default: both, with their ratio)")
    p.add_argument("--json", help="also write the controller figures to this JSON file ({'cases': [...]})")
    p.add_argument("--suite", nargs="+", choices=["all", *SUITES], help="also run these benchmark suites")
    p.set_defaults(func=_cmd)
