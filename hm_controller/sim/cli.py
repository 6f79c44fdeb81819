"""Subcommands ``hmcacc simulate`` (one scenario) and ``hmcacc reproduce`` (the paper's evaluation).

Registered by :func:`add_parser` (see :data:`hm_controller.cli.SUBCOMMAND_MODULES`). Bad input
raises :class:`~hm_controller.validation.ParameterError`, which the main CLI maps to exit code 2;
all inputs are checked and the run completed before any file is written.
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import logging
import math
import os
import sys
from pathlib import Path

from .presets import PRESET_NAMES, get_preset
from ..schedules import SCHEDULE_NAMES
from ..validation import ParameterError, check_positive
from .drivers import DRIVER_KINDS, SCALE_KEYS, parse_scales
from .loop import ENGINES
from .scenarios import CASE1_STRATEGIES, CASES, VEHICLE_KINDS

__all__ = ["add_parser", "cmd_simulate", "cmd_reproduce"]

log = logging.getLogger(__name__)

ENGINE_NAMES = tuple(ENGINES)


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def add_parser(subparsers) -> None:
    """Add ``simulate`` and ``reproduce`` to the ``hmcacc`` parser."""
    p = subparsers.add_parser("simulate", help="simulate one scenario: trajectories CSV + measures JSON",
                              description="Simulate one scenario of the platoon and write a CSV of all "
                                          "trajectories and a JSON of the measures of effectiveness.")
    p.add_argument("--case", default="case2", help=f"scenario: {', '.join(CASES)} (default case2)")
    p.add_argument("--strategy", default=None,
                   help=f"case1 takeover strategy: {', '.join(CASE1_STRATEGIES)} (default linear)")
    p.add_argument("--schedule", default=None,
                   help=f"authority schedule: {', '.join(SCHEDULE_NAMES)} (default: the case's own; "
                        "case1 uses --strategy)")
    p.add_argument("--alpha-h", type=_float, default=None,
                   help="human share of 'constant' (cap of 'gap-aware') [-] (default 0.3)")
    p.add_argument("--t-takeover", type=_float, default=None, help="takeover request time [s]")
    p.add_argument("--ramp-time", type=_float, default=None, help="linear-gradient ramp time [s]")
    p.add_argument("--profile", default=None, help="leader speed CSV (columns time,speed) for --case csv")
    p.add_argument("--duration", type=_float, default=None, help="simulated time [s] (default: the case's)")
    p.add_argument("--period", type=_float, default=None,
                   help="case2: period of the leader's speed oscillation [s] (default: the preset's); without "
                        "--duration the run keeps the preset's number of periods")
    p.add_argument("--amplitude", type=_float, default=None,
                   help="case2: speed amplitude of the leader's oscillation [m/s] (default: the preset's)")
    p.add_argument("--n-cav", type=int, default=None, help="number of CAVs (default: preset)")
    p.add_argument("--n-upstream", type=int, default=None, help="number of upstream IDM vehicles (default: preset)")
    p.add_argument("--driver", default="mpc", help=f"driver model of the CAVs: {', '.join(DRIVER_KINDS)}")
    p.add_argument("--driver-csv", default=None, help="recorded commands CSV (columns time,u or u1..un)")
    p.add_argument("--reaction-delay", type=_float, default=None, help="driver reaction delay [s]")
    p.add_argument("--driver-scale", default=None, metavar="KEY=X[,KEY=X...]",
                   help=f"mpc driver: the true driver's weights as multipliers of the preset's human "
                        f"weights (keys {', '.join(SCALE_KEYS)}), e.g. q_v=0.3,gap_ref=1.2 "
                        "(default: the driver is the machine's belief)")
    p.add_argument("--model-scale", default=None, metavar="KEY=X[,KEY=X...]",
                   help="the machine's belief about its driver (the controller's human weights) as "
                        "multipliers of the preset's human weights, same keys")
    p.add_argument("--v2v-delay", type=int, default=None, help="V2V delay [steps]")
    p.add_argument("--packet-loss", type=_float, default=None, help="packet-loss probability [-]")
    p.add_argument("--vehicle", default="limited", help=f"vehicle model: {', '.join(VEHICLE_KINDS)}")
    p.add_argument("--actuator-lag", type=_float, default=None, help="actuator time constant [s]")
    p.add_argument("--preset", default="paper", help=f"parameter preset: {', '.join(PRESET_NAMES)}")
    p.add_argument("--seed", type=int, default=0, help="seed of the packet-loss generator")
    p.add_argument("--engine", default="python", choices=ENGINE_NAMES,
                   help="engine of the platoon loop: python (default) or fmu (the FMUs, fmpy master)")
    p.add_argument("--fmi", type=int, choices=(2, 3), default=None,
                   help="fmu engine: FMI version of the FMUs (default 2)")
    p.add_argument("--coupling", default=None, choices=("sequential", "jacobi"),
                   help="fmu engine: master algorithm (default sequential: the simulator's semantics)")
    p.add_argument("--fmu-dir", default=None, help="fmu engine: directory of the FMUs (built there if stale)")
    p.add_argument("--csv", default="trajectories.csv", help="trajectory CSV to write")
    p.add_argument("--json", default="measures.json", help="measures JSON to write")
    p.set_defaults(func=cmd_simulate)

    q = subparsers.add_parser("reproduce", help="run the paper's five evaluations (figures, CSVs, REPORT.md)",
                              description="Reproduce Section III.D of the paper: Cases 1-3, the ODD "
                                          "bisection, figures, CSVs, summary.json and REPORT.md.")
    q.add_argument("--out", default="results", help="output directory (default results/)")
    q.add_argument("--preset", default="paper", help=f"parameter preset: {', '.join(PRESET_NAMES)}")
    q.add_argument("--no-plots", action="store_true", help="skip the figures")
    q.set_defaults(func=cmd_reproduce)


def engine_options(args) -> dict:
    """The ``--engine`` and its options from the parsed arguments; options of another engine are
    refused (they would be ignored silently)."""
    fmu_opts = {"fmi_version": args.fmi, "coupling": args.coupling, "fmu_dir": args.fmu_dir}
    given = {k: v for k, v in fmu_opts.items() if v is not None}
    if args.engine != "fmu":
        if given:
            flags = ", ".join("--" + {"fmi_version": "fmi", "fmu_dir": "fmu-dir"}.get(k, k) for k in given)
            raise ParameterError(f"{flags} apply to --engine fmu only, got --engine {args.engine}")
        return {}
    if "fmu_dir" in given:
        d = Path(given["fmu_dir"])
        if d.exists() and not d.is_dir():
            raise ParameterError(f"--fmu-dir must be a directory, got the file {str(d)!r}")
        given["fmu_dir"] = d
    return given


def case2_excitation(preset, case: str, period: float | None, amplitude: float | None,
                     duration: float | None = None):
    """The preset with Case 2's excitation replaced (``--period`` [s], ``--amplitude`` [m/s]).

    Only ``case2`` uses them (any other case refuses them). A new period without a ``duration``
    [s] scales the preset's Case 2 duration, so the run keeps its number of periods (and the
    evaluation window of ``eval_periods`` periods fits).
    """
    given = [f for f, v in (("--period", period), ("--amplitude", amplitude)) if v is not None]
    if not given:
        return preset
    if case != "case2":
        raise ParameterError(f"{' and '.join(given)} appl{'y' if len(given) > 1 else 'ies'} to --case case2 only, "
                             f"got --case {case}")
    c2 = preset.case2
    changes = {}
    if amplitude is not None:
        changes["amplitude"] = amplitude
    if period is not None:
        changes["period"] = period = check_positive("case2.period", period)
        changes["duration"] = c2.duration * period / c2.period if duration is None else duration
    elif duration is not None:
        changes["duration"] = duration
    return dc.replace(preset, case2=dc.replace(c2, **changes))


def cmd_simulate(args) -> int:
    """``hmcacc simulate``: check the destinations, run on the chosen engine, then write the CSV
    and the JSON together (:func:`hm_controller.files.commit_files`)."""
    from ..files import check_file_destination, commit_files
    from .measures import eval_window, summarize
    from .output import json_text, trajectory_csv_text
    from .scenarios import make_scenario, run_scenario

    csv_path = check_file_destination("--csv", args.csv)
    json_path = check_file_destination("--json", args.json)
    if os.path.realpath(csv_path) == os.path.realpath(json_path):
        raise ParameterError(f"--csv and --json must be different files, got {args.csv!r} and {args.json!r}")
    opts = engine_options(args)
    preset = get_preset(args.preset)
    if args.case not in CASES:
        raise ParameterError(f"case must be one of {', '.join(CASES)}, got {args.case!r}")
    preset = case2_excitation(preset, args.case, args.period, args.amplitude, args.duration)
    if args.case == "csv" and args.profile is None:
        raise ParameterError("case csv needs a leader profile CSV (--profile)")
    if args.driver == "recorded" and args.driver_csv is None:
        raise ParameterError("driver 'recorded' needs a CSV of commands (--driver-csv)")
    driver_scale = None if args.driver_scale is None else parse_scales(args.driver_scale, "--driver-scale")
    model_scale = None if args.model_scale is None else parse_scales(args.model_scale, "--model-scale")
    if driver_scale is not None and args.driver != "mpc":
        raise ParameterError(f"--driver-scale applies to --driver mpc only, got --driver {args.driver} "
                             "(it would be ignored)")
    scen = make_scenario(preset, args.case, schedule=args.schedule, alpha_h=args.alpha_h,
                         strategy=args.strategy, profile=args.profile, duration=args.duration,
                         t_takeover=args.t_takeover, ramp_time=args.ramp_time)
    res = run_scenario(preset, scen, engine=args.engine, engine_options=opts, n_cav=args.n_cav,
                       n_upstream=args.n_upstream, driver=args.driver, driver_csv=args.driver_csv,
                       reaction_delay=args.reaction_delay, v2v_delay=args.v2v_delay,
                       packet_loss=args.packet_loss, vehicle=args.vehicle, actuator_lag=args.actuator_lag,
                       seed=args.seed, driver_scale=driver_scale, model_scale=model_scale)
    window = None
    c2 = preset.case2
    if args.case == "case2" and math.isinf(c2.n_periods) and res.collision is None:
        window = eval_window(res.t, res.t[-1], min(c2.eval_periods * c2.period, res.t[-1]))
    meas = summarize(res, window=window, gap_safe=preset.gap_safe, hard_brake=preset.hard_brake,
                     ttc_threshold=preset.ttc_threshold, v_ref=float(res.v[0, 0]),
                     speed_threshold=c2.speed_threshold)
    # the options as given, then what the run resolved (engine facts such as the coupling in use)
    meta = {k: v for k, v in vars(args).items() if k != "func" and not callable(v)}
    meta.update(res.meta)
    out = {"scenario": meta, "measures": meas}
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


def cmd_reproduce(args) -> int:
    """``hmcacc reproduce``: all five evaluations into ``--out``."""
    from ..files import check_dir_destination
    from .reproduce import EvaluationPlan, expected_runs, reproduce
    out = check_dir_destination("--out", args.out)
    preset = get_preset(args.preset)
    plan = EvaluationPlan()
    bar = ProgressBar(expected_runs(plan, plots=not args.no_plots))
    try:
        summary = reproduce(preset, out, plots=not args.no_plots, progress=bar, plan=plan)
    finally:
        bar.close()
    held = sum(1 for c in summary["claims"].values() if c["holds"])
    sys.stderr.write(f"{held}/{len(summary['claims'])} claims hold; wrote {args.out}/REPORT.md "
                     f"and summary.json in {summary['runtime_s']:.1f} s\n")
    return 0
