"""``hmcacc verify``: the verification suite as a subcommand (registered by ``hm_controller.cli``).

Exit code: the number of failed checks (0: all hold); 2 is also the code of bad input (a
message names the parameter).
"""

from __future__ import annotations

import sys

__all__ = ["add_parser", "cmd_verify", "CHUNKS_PER_WORKER", "BAND_CHUNKS_PER_WORKER"]

#: Pieces of ``[0, alpha*]`` per worker for the Case 2 frequency proof: the boxes near ``alpha*``
#: are narrower and slower, so a few pieces per worker keep both cores busy to the end.
CHUNKS_PER_WORKER = 3
#: Pieces of ``[0, alpha*_band]`` per worker for the band proof (Taylor models: similar cost per alpha).
BAND_CHUNKS_PER_WORKER = 2


def cmd_verify(args) -> int:
    """Run :func:`verification.report.run_verify` and write its outputs into ``--out``."""
    from hm_controller.files import check_dir_destination
    from hm_controller.studies.presets import get_preset
    from hm_controller.validation import ParameterError

    from .report import run_verify, write_outputs
    out = check_dir_destination("--out", args.out)
    preset = get_preset(args.preset)
    if args.summary is not None:
        from .agreement import alpha_star_simulated
        alpha_star_simulated(preset, 0.0, args.summary)     # a bad summary is refused before the work

    def progress(label):
        sys.stderr.write(f"verify: {label} ...\n")
        sys.stderr.flush()

    if args.workers < 0:
        raise ParameterError(f"--workers must be an integer >= 0 (0: one per core), got {args.workers}")
    from hm_controller.parallel import LazyClient
    cluster = None if args.workers == 1 and args.scheduler is None else LazyClient(args.scheduler, args.workers)
    try:
        if cluster is None:
            res = run_verify(preset, quick=args.quick, summary_path=args.summary, progress=progress)
        else:
            n = cluster.workers()
            res = run_verify(preset, quick=args.quick, summary_path=args.summary, progress=progress,
                             mapper=cluster.map, chunks=CHUNKS_PER_WORKER * n, band_chunks=BAND_CHUNKS_PER_WORKER * n)
    finally:
        if cluster is not None:
            cluster.close()
    paths = write_outputs(res, out, plots=not args.no_plots)
    for name, c in res["checks"].items():
        sys.stderr.write(f"  {'ok  ' if c['passed'] else 'FAIL'} {name}: {c['value']}\n")
    sys.stderr.write(f"alpha* (Case 2 frequency) = {res['alpha_star_analytic']}, alpha* (band, proven for every "
                     f"alpha of [0, value]) = {res['alpha_star_band']} (at scan points: "
                     f"{res.get('alpha_star_band_scan')}); {res['n_failed']} failed check(s) in "
                     f"{res['timings_s']['total']:.1f} s; wrote {', '.join(str(p) for p in paths)}\n")
    return int(res["n_failed"])


def add_parser(subparsers) -> None:
    """Add the ``verify`` subcommand."""
    p = subparsers.add_parser("verify", help="analytic string-stability bounds over alpha_h and solver "
                                             "cross-checks; exit code = number of failed checks")
    p.add_argument("--out", default="verify", help="output directory (default: verify/)")
    p.add_argument("--quick", action="store_true", help="the CI subset (under 2 minutes)")
    p.add_argument("--preset", default="paper", help="parameter preset (default: paper)")
    p.add_argument("--summary", default=None,
                   help="summary.json of 'hmcacc reproduce' to take alpha_star_simulated from "
                        "(default: recompute it)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.add_argument("--workers", type=int, default=0,
                   help="worker processes of a local Dask cluster for the proofs over the band and at the "
                        "Case 2 frequency and the robust alpha* (default 0: one per core; 1: in this process); "
                        "started only when there is such work")
    p.add_argument("--scheduler", default=None,
                   help="address of a running Dask scheduler (tcp://host:port) to send that work to")
    p.set_defaults(func=cmd_verify)

