"""``hmcacc bench``: run the benchmarks and print their tables.

Without ``--suite`` only the Python controller benchmark runs (issue 2); ``--suite all`` also runs
the C core (``benchmarks.bench_c_core``), the FMUs (``benchmarks.bench_fmu``) and the analytic
alpha* timing (``verification.bench``), each with its defaults.
"""

from __future__ import annotations

import importlib
import json
import sys

__all__ = ["add_parser"]

#: Other suites: name -> module with ``main(argv) -> int``.
SUITES = {"c-core": "benchmarks.bench_c_core", "fmu": "benchmarks.bench_fmu", "alpha-star": "verification.bench"}


def _cmd(args) -> int:
    from . import bench_controller
    res = bench_controller.run(horizons=tuple(args.horizon), steps=args.steps)
    print(bench_controller.format_table(res))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({str(k): v for k, v in res.items()}, fh, indent=2)
    names = list(SUITES) if args.suite == ["all"] else (args.suite or [])
    rc = 0
    for name in names:
        print(f"\n== {name} ({SUITES[name]}) ==")
        sys.stdout.flush()
        rc |= int(importlib.import_module(SUITES[name]).main([]) or 0)
    return rc


def add_parser(sub) -> None:
    """Register ``bench``."""
    p = sub.add_parser("bench", help="benchmark one controller step against cvxpy and DAQP (and more)")
    p.add_argument("--horizon", type=int, nargs="+", default=[30, 100], help="horizons K")
    p.add_argument("--steps", type=int, default=300, help="steps per case")
    p.add_argument("--json", help="also write the controller figures to this JSON file")
    p.add_argument("--suite", nargs="+", choices=["all", *SUITES], help="also run these benchmark suites")
    p.set_defaults(func=_cmd)
