"""Subcommand ``hmcacc baseline sumo-toc``: SUMO's CACC + ToC device against hmcacc (docs/sumo.md).

Registered by :func:`add_parser` (see :data:`hm_controller.cli.SUBCOMMAND_MODULES`). Without SUMO
installed the command exits with code 2 naming the missing package.
"""

from __future__ import annotations

import sys

from ..validation import number_argument

__all__ = ["add_parser", "cmd_sumo_toc", "BASELINE_FILES"]

#: Files written into ``--out``.
BASELINE_FILES = ("sumo_toc.md", "sumo_toc.csv", "sumo_toc.json")


def add_parser(subparsers) -> None:
    """Add ``baseline`` (with ``sumo-toc``) to the ``hmcacc`` parser."""
    from ..studies.presets import PRESET_NAMES
    b = subparsers.add_parser("baseline", help="baselines from other tools, side by side with hmcacc",
                              description="Run a baseline model and hmcacc's takeover strategies on the same "
                                          "scenarios and write a side-by-side table.")
    sub = b.add_subparsers(dest="baseline", required=True)
    p = sub.add_parser("sumo-toc", help="SUMO's CACC + ToC device vs hmcacc's direct, constant, linear (needs SUMO)",
                       description="SUMO's CACC car-following model with its transition-of-control device on "
                                   "Case 1 and Case 3's hard brake, against hmcacc's takeover strategies on the "
                                   "sumo engine, with the same measures. Writes " + ", ".join(BASELINE_FILES) + ".")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--preset", default="paper", help=f"parameter preset: {', '.join(PRESET_NAMES)}")
    p.add_argument("--response-time", type=number_argument, default=None,
                   help="ToC responseTime [s] (default: the preset's reaction delay)")
    p.add_argument("--lead-time", type=number_argument, default=10.0, help="ToC timeTillMRM of the request [s] (default 10)")
    p.add_argument("--awareness", type=number_argument, default=1.0, help="ToC initialAwareness [-] (default 1)")
    p.add_argument("--recovery-rate", type=number_argument, default=0.1, help="ToC recoveryRate [1/s] (default 0.1)")
    p.add_argument("--mrm-decel", type=number_argument, default=1.5, help="ToC mrmDecel [m/s^2] (default 1.5)")
    p.add_argument("--open-gap", type=number_argument, default=None, metavar="HEADWAY",
                   help="ToC ogNewTimeHeadway [s]: open the gap before the takeover (default: off)")
    p.set_defaults(func=cmd_sumo_toc)


def cmd_sumo_toc(args) -> int:
    """``hmcacc baseline sumo-toc``: check everything, run, then write the three files together."""
    import json
    from pathlib import Path

    from ..files import check_dir_destination, commit_files
    from ..studies.presets import get_preset
    from ..sim.engines.sumo_network import require_sumo
    from ..studies.sumo_toc import TocParams, baseline, baseline_csv, baseline_markdown
    out = check_dir_destination("--out", args.out)
    preset = get_preset(args.preset)
    toc = TocParams(response_time=preset.reaction_delay if args.response_time is None else args.response_time,
                    lead_time=args.lead_time, initial_awareness=args.awareness, recovery_rate=args.recovery_rate,
                    mrm_decel=args.mrm_decel, open_gap_headway=args.open_gap)
    require_sumo()
    res = baseline(preset, toc)
    commit_files({Path(out) / "sumo_toc.md": baseline_markdown(res, preset) + "\n",
                  Path(out) / "sumo_toc.csv": baseline_csv(res),
                  Path(out) / "sumo_toc.json": json.dumps(res, indent=2, allow_nan=False) + "\n"})
    sys.stdout.write(baseline_markdown(res, preset) + "\n")
    sys.stderr.write(f"wrote {', '.join(BASELINE_FILES)} into {args.out} in {res['runtime_s']:.1f} s\n")
    return 0
