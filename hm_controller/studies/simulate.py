"""One ``hmcacc simulate`` run apart from its files: the options, their checks, the run and its measures.

``hmcacc simulate`` (:mod:`.cli`) and every run of ``hmcacc sweep`` (:mod:`.sweep`) go through
:func:`prepare_simulation` and :func:`run_simulation` with options parsed by
:func:`add_simulate_arguments`, so a sweep run is exactly a ``simulate`` run.
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import math
from dataclasses import dataclass
from pathlib import Path

from .presets import PRESET_NAMES, get_preset
from ..core.schedules import SCHEDULE_NAMES
from ..validation import ParameterError, check_positive, number_argument
from ..sim.drivers import DRIVER_KINDS, SCALE_KEYS, parse_scales
from ..sim.loop import ENGINES
from ..sim.vehicles import POSITION_UPDATES
from .scenarios import CASE1_STRATEGIES, CASES, VEHICLE_KINDS

__all__ = ["ENGINE_NAMES", "add_simulate_arguments", "simulate_parser", "engine_options", "foreign_bindings",
           "position_update", "case2_excitation", "Simulation",
           "prepare_simulation", "run_simulation"]

ENGINE_NAMES = tuple(ENGINES)



def add_simulate_arguments(p) -> None:
    """The options of one simulation (``hmcacc simulate`` without its output files); ``hmcacc
    sweep`` parses each of its runs with the same options (:func:`simulate_parser`)."""
    p.add_argument("--case", default="case2", help=f"scenario: {', '.join(CASES)} (default case2)")
    p.add_argument("--strategy", default=None,
                   help=f"case1 takeover strategy: {', '.join(CASE1_STRATEGIES)} (default linear)")
    p.add_argument("--schedule", default=None,
                   help=f"authority schedule: {', '.join(SCHEDULE_NAMES)} (default: the case's own; "
                        "case1 uses --strategy)")
    p.add_argument("--alpha-h", type=number_argument, default=None,
                   help="human share of 'constant' (cap of 'gap-aware') [-] (default 0.3)")
    p.add_argument("--t-takeover", type=number_argument, default=None, help="takeover request time [s]")
    p.add_argument("--ramp-time", type=number_argument, default=None, help="linear-gradient ramp time [s]")
    p.add_argument("--profile", default=None, help="leader speed CSV (columns time,speed) for --case csv")
    p.add_argument("--traffic", action="store_true",
                   help="case2: the finite burst of the traffic-influence evaluation (traffic_periods periods, "
                        "traffic_duration) instead of the continuous sinusoid")
    p.add_argument("--duration", type=number_argument, default=None, help="simulated time [s] (default: the case's)")
    p.add_argument("--period", type=number_argument, default=None,
                   help="case2: period of the leader's speed oscillation [s] (default: the preset's); without "
                        "--duration the run keeps the preset's number of periods")
    p.add_argument("--amplitude", type=number_argument, default=None,
                   help="case2: speed amplitude of the leader's oscillation [m/s] (default: the preset's)")
    p.add_argument("--n-cav", type=int, default=None, help="number of CAVs (default: preset)")
    p.add_argument("--n-upstream", type=int, default=None, help="number of upstream IDM vehicles (default: preset)")
    p.add_argument("--driver", default="mpc", help=f"driver model of the CAVs: {', '.join(DRIVER_KINDS)}")
    p.add_argument("--driver-csv", default=None, help="recorded commands CSV (columns time,u or u1..un)")
    p.add_argument("--reaction-delay", type=number_argument, default=None, help="driver reaction delay [s]")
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
    p.add_argument("--packet-loss", type=number_argument, default=None, help="packet-loss probability [-]")
    p.add_argument("--vehicle", default="limited", help=f"vehicle model: {', '.join(VEHICLE_KINDS)}")
    p.add_argument("--actuator-lag", type=number_argument, default=None, help="actuator time constant [s]")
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


class _RaisingParser(argparse.ArgumentParser):
    """An argument parser that raises :class:`ParameterError` instead of exiting."""

    def error(self, message):
        raise ParameterError(message)


def simulate_parser() -> argparse.ArgumentParser:
    """A parser of the options of one simulation alone (:func:`add_simulate_arguments`): bad
    options raise :class:`ParameterError` instead of exiting."""
    p = _RaisingParser(prog="hmcacc simulate", add_help=False)
    add_simulate_arguments(p)
    return p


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


@dataclass(frozen=True)
class Simulation:
    """One ``hmcacc simulate`` run, checked and ready (:func:`prepare_simulation`): the arguments
    of :func:`~hm_controller.studies.scenarios.run_scenario` (its platoon overrides in ``overrides``)."""

    preset: object
    scenario: object
    engine: str
    engine_options: dict
    overrides: dict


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


def prepare_simulation(args, preset=None) -> Simulation:
    """Check the options of one simulation (parsed by :func:`add_simulate_arguments`) and build
    its scenario; raises :class:`ParameterError` naming a bad option. Nothing is simulated.

    ``preset`` (a :class:`~hm_controller.studies.presets.Preset`) replaces the named ``--preset``
    (for ``hmcacc reproduce`` with a modified preset)."""
    from .scenarios import build_spec, make_scenario
    opts = engine_options(args)
    preset = get_preset(args.preset) if preset is None else preset
    preset = case2_excitation(preset, args.case, args.period, args.amplitude, args.duration)
    sizes = foreign_bindings(opts, preset.dt)
    for key, value in sizes.items():
        given = getattr(args, key)
        if given is not None and given != value:
            raise ParameterError(f"--{key.replace('_', '-')} {given} differs from the SSP's {value}")
    if args.case not in CASES:
        raise ParameterError(f"case must be one of {', '.join(CASES)}, got {args.case!r}")
    if args.case == "csv" and args.profile is None:
        raise ParameterError("case csv needs a leader profile CSV (--profile)")
    if args.driver == "recorded" and args.driver_csv is None:
        raise ParameterError("driver 'recorded' needs a CSV of commands (--driver-csv)")
    driver_scale = None if args.driver_scale is None else parse_scales(args.driver_scale, "--driver-scale")
    model_scale = None if args.model_scale is None else parse_scales(args.model_scale, "--model-scale")
    if driver_scale is not None and args.driver != "mpc":
        raise ParameterError(f"--driver-scale applies to --driver mpc only, got --driver {args.driver} "
                             "(it would be ignored)")
    if args.traffic and args.case != "case2":
        raise ParameterError(f"--traffic applies to case2 only, got --case {args.case} (it would be ignored)")
    scen = make_scenario(preset, args.case, schedule=args.schedule, alpha_h=args.alpha_h,
                         strategy=args.strategy, profile=args.profile, duration=args.duration,
                         t_takeover=args.t_takeover, ramp_time=args.ramp_time, traffic=args.traffic)
    overrides = dict(n_cav=sizes.get("n_cav", args.n_cav), n_upstream=sizes.get("n_upstream", args.n_upstream),
                     driver=args.driver, driver_csv=args.driver_csv,
                     reaction_delay=args.reaction_delay, v2v_delay=args.v2v_delay,
                     packet_loss=args.packet_loss, vehicle=args.vehicle, actuator_lag=args.actuator_lag,
                     seed=args.seed, driver_scale=driver_scale, model_scale=model_scale,
                     position_update=position_update(args),
                     identify=bool(args.identify), drivers=args.drivers)
    build_spec(preset, schedule=scen.schedule, **overrides)       # every platoon option checked now
    return Simulation(preset, scen, args.engine, opts, overrides)


def run_simulation(sim: Simulation):
    """Run a :class:`Simulation` and take its measures, as ``hmcacc simulate`` reports them.

    Returns
    -------
    (SimResult, dict)
        The run and :func:`~hm_controller.sim.measures.summarize` of it (Case 2 with the
        continuous sinusoid: Θ and the acceleration ranges over the last ``eval_periods``
        periods).
    """
    from ..sim.measures import eval_window, summarize
    from .scenarios import run_scenario
    preset = sim.preset
    res = run_scenario(preset, sim.scenario, engine=sim.engine, engine_options=sim.engine_options,
                       **sim.overrides)
    window = None
    c2 = preset.case2
    if sim.scenario.case == "case2" and math.isinf(c2.n_periods) and res.collision is None:
        window = eval_window(res.t, res.t[-1], min(c2.eval_periods * c2.period, res.t[-1]))
    meas = summarize(res, window=window, gap_safe=preset.gap_safe, hard_brake=preset.hard_brake,
                     ttc_threshold=preset.ttc_threshold, v_ref=float(res.v[0, 0]),
                     speed_threshold=c2.speed_threshold)
    return res, meas


