"""Subcommands ``hmcacc fmu build`` and ``hmcacc cosim``.

``hmcacc fmu build [--fmi 2|3] [--out DIR] [--platforms host|all|linux64,win64,...]`` compiles the
four FMUs from ``fmu_src/`` (both FMI versions by default) into ``DIR/fmi2/*.fmu`` and
``DIR/fmi3/*.fmu`` (default ``build/fmu``); the binaries of every platform go into one archive
(:data:`.build.PLATFORMS`; default the host gcc build only).

``hmcacc cosim`` is an alias of ``hmcacc simulate --engine fmu``: the same parser and command,
with the FMU engine (:class:`~hm_controller.sim.engines.fmu.FmuEngine`) as default.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["add_parser", "cmd_fmu_build"]


def _simulate_parser():
    """The parser of ``hmcacc simulate`` (options shared with ``cosim``), or None if absent."""
    try:
        from . import studies as sim_cli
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
                   help="build only this model (repeatable): Vehicle, Leader, HumanDriver, HMController, or "
                        "the example NonlinearVehicle (a vehicle of your own, driven by a variable map)")
    b.add_argument("--platforms", default=None,
                   help="comma-separated binaries to build: host (default, gcc), all, or of "
                        "linux64, win64, darwin64, aarch64-linux, aarch64-darwin (zig cc, PyPI ziglang; "
                        "Linux against glibc 2.17)")
    b.set_defaults(func=cmd_fmu_build)

    parent = _simulate_parser()
    if parent is not None:
        c = subparsers.add_parser("cosim", parents=[parent], conflict_handler="resolve",
                                  help="alias of 'hmcacc simulate --engine fmu'",
                                  description="'hmcacc simulate' with the FMU engine by default (FMUs driven "
                                              "by the fmpy master); every option of simulate applies.")
        c.set_defaults(func=parent.get_default("func"), engine="fmu")


def cmd_fmu_build(args) -> int:
    """``hmcacc fmu build``."""
    from ..fmu.build import EXAMPLES, MODELS, build_all, resolve_platforms
    from ..validation import ParameterError
    for m in args.model or ():
        if m not in MODELS and m not in EXAMPLES:
            raise ParameterError(f"--model must be one of {', '.join([*MODELS, *EXAMPLES])}, got {m!r}")
    platforms = resolve_platforms(args.platforms)
    versions = (2, 3) if args.fmi is None else (args.fmi,)
    for path in build_all(versions, Path(args.out) if args.out else None, args.model, platforms):
        sys.stdout.write(f"{path}\n")
    return 0
