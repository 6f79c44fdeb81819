"""Subcommands ``hmcacc fmu build`` and ``hmcacc cosim``.

``hmcacc fmu build [--fmi 2|3] [--out DIR]`` compiles the four FMUs from ``fmu_src/`` (both FMI
versions by default) into ``DIR/fmi2/*.fmu`` and ``DIR/fmi3/*.fmu`` (default ``build/fmu``).

``hmcacc cosim`` takes every option of ``hmcacc simulate`` (the same parser), plus ``--fmi``,
``--coupling`` and ``--fmu-dir``, runs the scenario as an FMU co-simulation with the fmpy master
(:mod:`.master`) and writes the CSV and the measures with the simulator's own writer, so both
commands produce files of one format.
"""

from __future__ import annotations

import argparse
import sys
from functools import partial
from pathlib import Path

__all__ = ["add_parser", "cmd_fmu_build", "cmd_cosim"]


def _simulate_parser():
    """The parser of ``hmcacc simulate`` (options shared with ``cosim``), or None if absent."""
    try:
        from ..sim import cli as sim_cli
    except ImportError:  # pragma: no cover - the simulator is part of the package
        return None
    holder = argparse.ArgumentParser(add_help=False)
    sub = holder.add_subparsers()
    sim_cli.add_parser(sub)
    return sub.choices["simulate"]


def add_parser(subparsers) -> None:
    """Add ``fmu`` (with ``build``) and ``cosim`` to the ``hmcacc`` parser."""
    p = subparsers.add_parser("fmu", help="FMUs of the controller, driver, vehicle and leader",
                              description="Build the FMI 2.0 / 3.0 co-simulation FMUs from fmu_src/.")
    sub = p.add_subparsers(dest="fmu_command", required=True)
    b = sub.add_parser("build", help="compile and zip the FMUs (gcc, FMI headers of the fmpy wheel)")
    b.add_argument("--fmi", type=int, choices=(2, 3), default=None, help="FMI version (default: both)")
    b.add_argument("--out", default=None, help="output directory (default build/fmu)")
    b.add_argument("--model", action="append", default=None,
                   help="build only this model (repeatable): Vehicle, Leader, HumanDriver, HMController")
    b.set_defaults(func=cmd_fmu_build)

    parent = _simulate_parser()
    kw = {"parents": [parent], "conflict_handler": "resolve"} if parent is not None else {}
    c = subparsers.add_parser("cosim", help="run a scenario as an FMU co-simulation (fmpy master)",
                              description="Co-simulate one scenario with the FMUs (fmpy master) and write "
                                          "the same CSV and measures JSON as 'hmcacc simulate'.", **kw)
    c.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version of the FMUs (default 2)")
    c.add_argument("--coupling", default="sequential", choices=("sequential", "jacobi"),
                   help="master algorithm (default sequential: the simulator's semantics)")
    c.add_argument("--fmu-dir", default=None, help="directory of the FMUs (built there if stale)")
    c.set_defaults(func=cmd_cosim)


def cmd_fmu_build(args) -> int:
    """``hmcacc fmu build``."""
    from .build import MODELS, build_all
    from ..validation import ParameterError
    for m in args.model or ():
        if m not in MODELS:
            raise ParameterError(f"--model must be one of {', '.join(MODELS)}, got {m!r}")
    versions = (2, 3) if args.fmi is None else (args.fmi,)
    for path in build_all(versions, Path(args.out) if args.out else None, args.model):
        sys.stdout.write(f"{path}\n")
    return 0


def cmd_cosim(args) -> int:
    """``hmcacc cosim``: the simulate command with the FMU co-simulation as its engine."""
    from ..sim.cli import cmd_simulate
    from ..validation import ParameterError
    from .master import run_cosim_scenario
    if args.fmi not in (2, 3):
        raise ParameterError(f"--fmi must be 2 or 3, got {args.fmi!r}")
    runner = partial(run_cosim_scenario, fmi_version=args.fmi, coupling=args.coupling,
                     fmu_dir=Path(args.fmu_dir) if args.fmu_dir else None)
    return cmd_simulate(args, runner=runner)
