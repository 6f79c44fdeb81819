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
from .vehicles import POSITION_UPDATES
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
    p.add_argument("--drivers", default=None, metavar="FILE",
                   help="mpc driver: one true driver per CAV from a JSON or CSV file (keys q_v, q_g, r, "
                        "gap_ref as multipliers of the preset's human weights, or absolute with mode=absolute; "
                        "docs/identification.md); sets the number of CAVs unless --n-cav is given")
    p.add_argument("--identify", action="store_true",
                   help="identify each CAV's driver online (q_v/r, q_g/r, gap_ref, delay) and let the "
                        "controller adopt the estimate (docs/identification.md; Python engine)")
    p.add_argument("--v2v-delay", type=int, default=None, help="V2V delay [steps]")
    p.add_argument("--packet-loss", type=_float, default=None, help="packet-loss probability [-]")
    p.add_argument("--vehicle", default="limited", help=f"vehicle model: {', '.join(VEHICLE_KINDS)}")
    p.add_argument("--actuator-lag", type=_float, default=None, help="actuator time constant [s]")
    p.add_argument("--preset", default="paper", help=f"parameter preset: {', '.join(PRESET_NAMES)}")
    p.add_argument("--seed", type=int, default=0, help="seed of the packet-loss generator")
    p.add_argument("--engine", default="python", choices=ENGINE_NAMES,
                   help="engine of the platoon loop: python (default), fmu (the FMUs, fmpy master) or "
                        "sumo (SUMO moves the vehicles; needs the [sumo] extra)")
    p.add_argument("--position-update", default=None, choices=POSITION_UPDATES,
                   help="x(k+1) = x(k) + dt v(k) (euler, Eq. (12)), + dt v(k+1) (semi-implicit, SUMO's "
                        "default) or ballistic (default: semi-implicit on the sumo engine, else euler)")
    p.add_argument("--fmi", type=int, choices=(2, 3), default=None,
                   help="fmu engine: FMI version of the FMUs (default 2)")
    p.add_argument("--coupling", default=None, choices=("sequential", "jacobi"),
                   help="fmu engine: master algorithm (default sequential: the simulator's semantics)")
    p.add_argument("--fmu-dir", default=None, help="fmu engine: directory of the FMUs (built there if stale)")
    for role in ("vehicle", "driver", "leader"):
        p.add_argument(f"--{role}-fmu", default=None, metavar=f"{role.upper()}.fmu",
                       help=f"fmu engine: your own {role} FMU (FMI 2/3 co-simulation) in place of hmcacc's, "
                            f"its variables named by the [{role}] table of --fmu-map")
    p.add_argument("--fmu-map", default=None, metavar="MAP.toml",
                   help="fmu engine: the variable map of the --*-fmu FMUs (TOML, one table per role; README)")
    p.add_argument("--ssp", default=None, metavar="SYSTEM.ssp",
                   help="fmu engine: run a platoon SSP (the structure 'hmcacc fmu ssp' writes, with your own "
                        "FMUs substituted)")
    p.add_argument("--sumo-upstream", default=None, choices=("idm", "krauss"),
                   help="sumo engine: SUMO car-following model of the upstream vehicles (default idm)")
    p.add_argument("--sumo-net", default=None, metavar="FILE.net.xml",
                   help="sumo engine: a SUMO network to drive on (default: a generated single-lane road)")
    p.add_argument("--sumo-route", default=None, metavar="EDGES|FILE.rou.xml",
                   help="sumo engine: the platoon's route on --sumo-net (edge ids, or a file with a <route>)")
    p.add_argument("--sumo-lane", type=int, default=None, help="sumo engine: lane index of the platoon (default 0)")
    p.add_argument("--sumo-traci", action="store_true", help="sumo engine: drive SUMO through TraCI, not libsumo")
    p.add_argument("--sumo-gui", action="store_true", help="sumo engine: show the run in sumo-gui (TraCI)")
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
    q.set_defaults(func=cmd_reproduce)


def engine_options(args) -> dict:
    """The ``--engine`` and its options from the parsed arguments; options of another engine are
    refused (they would be ignored silently)."""
    sumo_opts = {"upstream_model": getattr(args, "sumo_upstream", None), "net": getattr(args, "sumo_net", None),
                 "route": getattr(args, "sumo_route", None), "lane": getattr(args, "sumo_lane", None),
                 "traci": getattr(args, "sumo_traci", False) or None, "gui": getattr(args, "sumo_gui", False) or None}
    sumo_given = {k: v for k, v in sumo_opts.items() if v is not None}
    if args.engine == "sumo":
        fmu_given = [k for k in ("fmi", "coupling", "fmu_dir") if getattr(args, k) is not None]
        if fmu_given:
            raise ParameterError(f"{', '.join('--' + k.replace('_', '-') for k in fmu_given)} apply to --engine fmu "
                                 "only, got --engine sumo")
        return sumo_given
    if sumo_given:
        flags = ", ".join("--sumo-" + {"upstream_model": "upstream"}.get(k, k) for k in sumo_given)
        raise ParameterError(f"{flags} apply to --engine sumo only, got --engine {args.engine}")
    fmu_opts = {"fmi_version": args.fmi, "coupling": args.coupling, "fmu_dir": args.fmu_dir}
    foreign_args = {"vehicle_fmu": getattr(args, "vehicle_fmu", None), "driver_fmu": getattr(args, "driver_fmu", None),
                    "leader_fmu": getattr(args, "leader_fmu", None), "fmu_map": getattr(args, "fmu_map", None),
                    "ssp": getattr(args, "ssp", None)}
    fmu_opts.update({k: v for k, v in foreign_args.items() if v is not None})
    given = {k: v for k, v in fmu_opts.items() if v is not None}
    if args.engine != "fmu":
        if given:
            flags = ", ".join("--" + {"fmi_version": "fmi"}.get(k, k.replace("_", "-")) for k in given)
            raise ParameterError(f"{flags} apply to --engine fmu only, got --engine {args.engine}")
        return {}
    if "fmu_dir" in given:
        d = Path(given["fmu_dir"])
        if d.exists() and not d.is_dir():
            raise ParameterError(f"--fmu-dir must be a directory, got the file {str(d)!r}")
        given["fmu_dir"] = d
    return given


def foreign_bindings(opts: dict, dt: float) -> dict:
    """Replace the foreign-FMU options (``--vehicle-fmu``, ``--driver-fmu``, ``--leader-fmu``,
    ``--fmu-map``, ``--ssp``) of :func:`engine_options` by the engine's ``foreign`` bindings,
    checked against the FMUs (:func:`hm_controller.fmu.foreign.bind_all`) before the run; with
    ``--ssp`` also the platoon's size (``n_cav``, ``n_upstream``) from the SSP, returned as
    overrides."""
    fmus = {r: opts.pop(f"{r}_fmu", None) for r in ("vehicle", "driver", "leader")}
    map_path, ssp = opts.pop("fmu_map", None), opts.pop("ssp", None)
    overrides = {}
    if ssp is not None:
        if map_path is not None or any(fmus.values()):
            raise ParameterError("--ssp names its own FMUs and connections: it cannot be combined with "
                                 "--vehicle-fmu, --driver-fmu, --leader-fmu or --fmu-map")
        from ..fmu.ssp_import import import_ssp
        imp = import_ssp(ssp, dt)
        opts["foreign"] = imp.bindings
        overrides.update(n_cav=imp.n_cav, n_upstream=imp.n_upstream)
        return overrides
    if map_path is None and not any(fmus.values()):
        return overrides
    if map_path is None:
        given = ", ".join(f"--{r}-fmu" for r, p in fmus.items() if p)
        raise ParameterError(f"{given} need{'s' if ',' not in given else ''} a variable map (--fmu-map MAP.toml)")
    from ..fmu.foreign import bind_all, load_map
    opts["foreign"] = bind_all(fmus, load_map(map_path), dt)
    return overrides


def position_update(args) -> str:
    """``--position-update``, by default the engine's own (SUMO's semi-implicit Euler on ``sumo``)."""
    pu = getattr(args, "position_update", None)
    if pu is None:
        return "semi-implicit" if args.engine == "sumo" else "euler"
    return pu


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
    sizes = foreign_bindings(opts, preset.dt)
    for key, value in sizes.items():
        given = getattr(args, key)
        if given is not None and given != value:
            raise ParameterError(f"--{key.replace('_', '-')} {given} differs from the SSP's {value}")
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
    res = run_scenario(preset, scen, engine=args.engine, engine_options=opts,
                       n_cav=sizes.get("n_cav", args.n_cav), n_upstream=sizes.get("n_upstream", args.n_upstream),
                       driver=args.driver, driver_csv=args.driver_csv,
                       reaction_delay=args.reaction_delay, v2v_delay=args.v2v_delay,
                       packet_loss=args.packet_loss, vehicle=args.vehicle, actuator_lag=args.actuator_lag,
                       seed=args.seed, driver_scale=driver_scale, model_scale=model_scale,
                       position_update=position_update(args),
                       identify=bool(getattr(args, "identify", False)), drivers=getattr(args, "drivers", None))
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
    ident = meta.pop("identification", None)
    out = {"scenario": meta, "measures": meas}
    if ident is not None:
        out["identification"] = ident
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
    plan = EvaluationPlan(identify=bool(getattr(args, "identify", False)))
    drv = bool(getattr(args, "drivers_evaluation", False))
    total = expected_runs(plan, plots=not args.no_plots)
    if drv:
        from .driver_evaluation import expected_driver_runs
        total += expected_driver_runs()
    bar = ProgressBar(total)
    try:
        summary = reproduce(preset, out, plots=not args.no_plots, progress=bar, plan=plan, drivers_evaluation=drv)
    finally:
        bar.close()
    held = sum(1 for c in summary["claims"].values() if c["holds"])
    sys.stderr.write(f"{held}/{len(summary['claims'])} claims hold; wrote {args.out}/REPORT.md "
                     f"and summary.json in {summary['runtime_s']:.1f} s\n")
    return 0
