"""``hmcacc bench``: run the controller benchmark and print the table (and optionally JSON)."""

from __future__ import annotations

import json

__all__ = ["add_parser"]


def _cmd(args) -> int:
    from . import bench_controller
    res = bench_controller.run(horizons=tuple(args.horizon), steps=args.steps)
    print(bench_controller.format_table(res))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({str(k): v for k, v in res.items()}, fh, indent=2)
    return 0


def add_parser(sub) -> None:
    """Register ``bench``."""
    p = sub.add_parser("bench", help="benchmark one controller step against cvxpy and DAQP")
    p.add_argument("--horizon", type=int, nargs="+", default=[30, 100], help="horizons K")
    p.add_argument("--steps", type=int, default=300, help="steps per case")
    p.add_argument("--json", help="also write the figures to this JSON file")
    p.set_defaults(func=_cmd)
