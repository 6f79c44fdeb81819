"""Subcommands ``hmcacc simulate`` (one scenario) and ``hmcacc reproduce`` (the paper's evaluation).

Registered by :func:`add_parser` (see :data:`hm_controller.cli.SUBCOMMAND_MODULES`). Bad input
raises :class:`~hm_controller.validation.ParameterError`, which the main CLI maps to exit code 2;
all inputs are checked and the run completed before any file is written.
"""

from __future__ import annotations

import logging
import os
import sys

from ..studies.presets import PRESET_NAMES, get_preset
from ..validation import ParameterError
from ..studies.simulate import add_simulate_arguments, prepare_simulation, run_simulation

__all__ = ["add_parser", "cmd_simulate", "cmd_sweep", "cmd_reproduce", "ProgressBar"]

log = logging.getLogger(__name__)

def add_parser(subparsers) -> None:
    """Add ``simulate`` and ``reproduce`` to the ``hmcacc`` parser."""
    p = subparsers.add_parser("simulate", help="simulate one scenario: trajectories CSV + measures JSON",
                              description="Simulate one scenario of the platoon and write a CSV of all "
                                          "trajectories and a JSON of the measures of effectiveness.")
    add_simulate_arguments(p)
    p.add_argument("--csv", default="trajectories.csv", help="trajectory CSV to write")
    p.add_argument("--json", default="measures.json", help="measures JSON to write")
    p.set_defaults(func=cmd_simulate)

    q = subparsers.add_parser("reproduce", help="run the paper's five evaluations (figures, CSVs, REPORT.md)",
                              description="Reproduce Section III.D of the paper: Cases 1-3, the ODD "
                                          "bisection, figures, CSVs, summary.json and REPORT.md.")
    q.add_argument("--out", default="results", help="output directory (default results/)")
    q.add_argument("--preset", default="paper", help=f"parameter preset: {', '.join(PRESET_NAMES)}")
    q.add_argument("--no-plots", action="store_true", help="skip the figures")
    q.add_argument("--identify", action="store_true",
                   help="every run identifies its drivers online and adopts the estimate (docs/identification.md)")
    q.add_argument("--drivers-evaluation", action="store_true",
                   help="add the evaluation with drivers the machine did not model (believed, identified, "
                        "matched; REPORT.md section, drivers_evaluation.csv); several minutes")
    q.add_argument("--robustness", default="quick", choices=("quick", "full", "off"),
                   help="where each claim holds: quick (default; reaction delays, thresholds, periods and "
                        "12 drivers), full (200 drivers), both on a local Dask cluster as hmcacc sweep "
                        "runs them; off")
    q.add_argument("--workers", type=int, default=None,
                   help="worker processes of the robustness runs' local cluster (default: one per core)")
    q.set_defaults(func=cmd_reproduce)

    w = subparsers.add_parser("sweep", help="grid and Monte-Carlo sweeps of simulate runs on Dask (Parquet)",
                              description="Run every simulation of a sweep spec (TOML) on a Dask cluster "
                                          "and write one Parquet table (a row per run) and figures; run "
                                          "again after an interrupt to finish the missing runs.")
    w.add_argument("spec", help="sweep spec (TOML; see hm_controller.studies.sweep_spec)")
    w.add_argument("--out", required=True, help="output directory (results.parquet, parts/, figures/)")
    w.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="an existing Dask scheduler, e.g. tcp://host:8786 (default: a local cluster)")
    w.add_argument("--workers", type=int, default=None,
                   help="worker processes of the local cluster (default: one per core)")
    w.add_argument("--no-plots", action="store_true", help="skip the figures")
    w.set_defaults(func=cmd_sweep)


def cmd_simulate(args) -> int:
    """``hmcacc simulate``: check the destinations, run on the chosen engine, then write the CSV
    and the JSON together (:func:`hm_controller.files.commit_files`)."""
    from ..files import check_file_destination, commit_files
    from ..sim.output import json_text, trajectory_csv_text

    csv_path = check_file_destination("--csv", args.csv)
    json_path = check_file_destination("--json", args.json)
    if os.path.realpath(csv_path) == os.path.realpath(json_path):
        raise ParameterError(f"--csv and --json must be different files, got {args.csv!r} and {args.json!r}")
    sim = prepare_simulation(args)
    scen = sim.scenario
    res, meas = run_simulation(sim)
    # the options as given, then what the run resolved (engine facts such as the coupling in use)
    meta = {k: v for k, v in vars(args).items() if k != "func" and not callable(v)}
    meta.update(res.meta)
    out = {"scenario": meta, "measures": meas}
    if res.identification is not None:
        out["identification"] = res.identification.summary()
    commit_files({csv_path: trajectory_csv_text(res), json_path: json_text(out)})
    msg = f"{scen.name}: {res.t.size - 1} steps, Θ_max={meas['theta_max']}, min gap {meas['min_gap_cav']:.2f} m"
    if res.collision is not None:
        c = res.collision
        msg += f"; COLLISION at t={c.time:.2f} s (vehicle {c.follower} hit {c.follower - 1})"
    sys.stderr.write(msg + f"\nwrote {args.csv} and {args.json}\n")
    return 0


class ProgressBar:
    """A one-line progress bar on stderr (redrawn on a TTY, one line per 10 % otherwise)."""

    WIDTH = 30

    def __init__(self, total: int, stream=None):
        self.total = max(int(total), 1)
        self.stream = sys.stderr if stream is None else stream
        self.done = 0
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_decile = -1

    def __call__(self, label: str) -> None:
        self.done = min(self.done + 1, self.total)
        frac = self.done / self.total
        bar = "#" * int(round(frac * self.WIDTH))
        line = f"[{bar:<{self.WIDTH}}] {self.done:3d}/{self.total} {label}"
        if self.tty:
            self.stream.write("\r" + line[:100].ljust(100))
            if self.done == self.total:
                self.stream.write("\n")
        else:
            decile = int(frac * 10)
            if decile != self._last_decile:
                self._last_decile = decile
                self.stream.write(line + "\n")
        self.stream.flush()

    def close(self) -> None:
        """End the line on a TTY."""
        if self.tty and self.done < self.total:
            self.stream.write("\n")
            self.stream.flush()


def cmd_sweep(args) -> int:
    """``hmcacc sweep``: check the whole spec and the output directory, then run what is missing."""
    from ..files import check_dir_destination
    from ..parallel import make_client
    from ..studies.sweep import open_sweep, run_sweep
    from ..studies.sweep_spec import load_spec
    spec = load_spec(args.spec)
    out = check_dir_destination("--out", args.out)
    if args.workers is not None and (args.scheduler is not None or args.workers < 1):
        raise ParameterError(f"--workers must be an integer >= 1 and applies to a local cluster only, got "
                             f"--workers {args.workers}" + (f" with --scheduler {args.scheduler}" if args.scheduler else ""))
    _, todo = open_sweep(spec, out)
    client = make_client(args.scheduler, args.workers)
    bar = ProgressBar(len(todo))
    try:
        sys.stderr.write(f"dashboard: {client.dashboard_link}\n")
        outcome = run_sweep(spec, out, client=client, progress=bar, plots=not args.no_plots)
    except KeyboardInterrupt:
        sys.stderr.write(f"\nhmcacc sweep: interrupted; the runs finished so far are committed in "
                         f"{args.out}/parts; run the same command again to finish the others\n")
        return 130
    finally:
        bar.close()
        cluster = getattr(client, "cluster", None)
        client.close()
        if cluster is not None and args.scheduler is None:
            cluster.close()
    sys.stderr.write(f"{outcome.n_runs} runs ({outcome.n_done_before} done before, {outcome.n_errors} with "
                     f"an error) in {outcome.seconds:.1f} s; wrote {args.out}/results.parquet"
                     + (f" and {len(outcome.figures)} figure(s)" if outcome.figures else "") + "\n")
    return 0


def cmd_reproduce(args) -> int:
    """``hmcacc reproduce``: all five evaluations into ``--out``."""
    from ..files import check_dir_destination
    from ..studies.reproduce import EvaluationPlan, expected_runs, reproduce
    from ..studies.robustness import FULL, QUICK
    out = check_dir_destination("--out", args.out)
    preset = get_preset(args.preset)
    plan = EvaluationPlan(identify=bool(args.identify))
    drv = bool(args.drivers_evaluation)
    rplan = {"quick": QUICK, "full": FULL, "off": None}[args.robustness]
    if args.workers is not None and (rplan is None or args.workers < 1):
        raise ParameterError(f"--workers must be >= 1 and needs the robustness runs, got --workers {args.workers} "
                             f"with --robustness {args.robustness}")
    client = None
    if rplan is not None:
        from ..parallel import make_client
        client = make_client(None, args.workers)
        sys.stderr.write(f"dashboard: {client.dashboard_link}\n")
    total = expected_runs(plan, plots=not args.no_plots, robustness=rplan)
    if drv:
        from ..studies.driver_evaluation import expected_driver_runs
        total += expected_driver_runs()
    bar = ProgressBar(total)
    try:
        summary = reproduce(preset, out, plots=not args.no_plots, progress=bar, plan=plan, robustness=rplan,
                            client=client, drivers_evaluation=drv)
    except KeyboardInterrupt:
        if client is None:
            raise
        sys.stderr.write(f"\nhmcacc reproduce: interrupted; no report was written, the robustness runs finished "
                         f"so far are committed in {args.out}/robustness_sweeps; the same command resumes them\n")
        return 130
    finally:
        bar.close()
        if client is not None:
            cluster = client.cluster
            client.close()
            cluster.close()
    held = sum(1 for c in summary["claims"].values() if c["holds"])
    sys.stderr.write(f"{held}/{len(summary['claims'])} claims hold; wrote {args.out}/REPORT.md "
                     f"and summary.json in {summary['runtime_s']:.1f} s\n")
    return 0
