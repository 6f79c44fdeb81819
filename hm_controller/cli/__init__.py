"""Command-line interface ``hmcacc``: a thin argparse layer, one library call per subcommand.

Subcommands of other areas live beside their code and register themselves through a function
``add_parser(subparsers)`` listed in :data:`SUBCOMMAND_MODULES`; a module that is absent (an area
not installed) is skipped. Exit codes: 0 success, 2 bad input (a message names the problem),
1 other failure, 130 interrupted (Ctrl-C); ``verify`` exits with the number of failed checks.
"""

from __future__ import annotations

import argparse
import importlib
import json
import logging
import sys

from ..validation import ParameterError

__all__ = ["main", "build_parser", "EXIT_BAD_INPUT", "EXIT_INTERRUPTED"]

EXIT_BAD_INPUT = 2
#: Exit code after Ctrl-C (128 + SIGINT, as a shell reports it).
EXIT_INTERRUPTED = 130

#: Modules that contribute subcommands: each has ``add_parser(subparsers)``, and the parser it adds
#: sets ``func`` (a callable taking the parsed args and returning an exit code).
SUBCOMMAND_MODULES = (
    "hm_controller.cli.studies",
    "hm_controller.cli.fmu",
    "hm_controller.verification.cli",
    "hm_controller.benchmarks.cli",
    "hm_controller.cli.baseline",
)


def _cmd_solve(args) -> int:
    from ..core.solve_io import solve_problem
    if args.input == "-":
        text = sys.stdin.read()
    else:
        try:
            with open(args.input, encoding="utf-8") as fh:
                text = fh.read()
        except (OSError, UnicodeDecodeError) as exc:
            raise ParameterError(f"input {args.input!r} cannot be read: "
                                 f"{getattr(exc, 'strerror', None) or exc}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ParameterError(f"input is not valid JSON: {exc}") from None
    out = solve_problem(data)
    json.dump(out, sys.stdout, indent=None if args.compact else 2, allow_nan=False)   # strict JSON
    sys.stdout.write("\n")
    return 0


def _unavailable(sub, module: str, exc: Exception) -> None:
    """Log that a subcommand module failed to import, so the other subcommands still work."""
    logging.getLogger(__name__).warning("subcommands of %s unavailable: %s", module, exc)


def build_parser() -> argparse.ArgumentParser:
    """The ``hmcacc`` argument parser with every available subcommand."""
    parser = argparse.ArgumentParser(prog="hmcacc", description=__doc__.splitlines()[0])
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more logging")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("solve", help="solve one GMPC problem given as JSON on stdin")
    p.add_argument("input", nargs="?", default="-", help="JSON file (default: stdin)")
    p.add_argument("--compact", action="store_true", help="single-line JSON output")
    p.set_defaults(func=_cmd_solve)
    for name in SUBCOMMAND_MODULES:
        try:
            mod = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name and name.startswith(exc.name):
                continue            # that area is not part of this installation
            _unavailable(sub, name, exc)
            continue
        except ImportError as exc:
            _unavailable(sub, name, exc)
            continue
        mod.add_parser(sub)
    return parser


def main(argv=None) -> int:
    """Entry point of the ``hmcacc`` console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING - 10 * min(args.verbose, 2),
                        format="%(levelname)s %(name)s: %(message)s")
    from ..perf import blas_single_thread
    try:
        with blas_single_thread():
            return int(args.func(args) or 0)
    except ParameterError as exc:
        sys.stderr.write(f"hmcacc {args.command}: error: {exc}\n")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        # files are committed whole (hm_controller.files): earlier results are intact and the
        # temporary files of this run are already removed
        sys.stderr.write(f"\nhmcacc {args.command}: interrupted; no output of this run was written\n")
        return EXIT_INTERRUPTED
