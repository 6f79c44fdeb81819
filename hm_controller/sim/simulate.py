"""One ``hmcacc simulate`` run apart from its files: the options, their checks, the run and its measures.

``hmcacc simulate`` (:mod:`.cli`) and every run of ``hmcacc sweep`` (:mod:`.sweep`) go through
:func:`prepare_simulation` and :func:`run_simulation` with options parsed by
:func:`add_simulate_arguments`, so a sweep run is exactly a ``simulate`` run.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path

from .presets import PRESET_NAMES, get_preset
from ..schedules import SCHEDULE_NAMES
from ..validation import ParameterError
from .drivers import DRIVER_KINDS, SCALE_KEYS, parse_scales
from .loop import ENGINES
from .scenarios import CASE1_STRATEGIES, CASES, VEHICLE_KINDS

__all__ = ["ENGINE_NAMES", "add_simulate_arguments", "simulate_parser", "engine_options", "Simulation",
           "prepare_simulation", "run_simulation"]

ENGINE_NAMES = tuple(ENGINES)


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def add_simulate_arguments(p) -> None:
    """The options of one simulation (``hmcacc simulate`` without its output files); ``hmcacc
    sweep`` parses each of its runs with the same options (:func:`simulate_parser`)."""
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
    p.add_argument("--traffic", action="store_true",
                   help="case2: the finite burst of the traffic-influence evaluation (traffic_periods periods, "
                        "traffic_duration) instead of the continuous sinusoid")
    p.add_argument("--duration", type=_float, default=None, help="simulated time [s] (default: the case's)")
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


@dataclass(frozen=True)
class Simulation:
    """One ``hmcacc simulate`` run, checked and ready (:func:`prepare_simulation`): the arguments
    of :func:`~hm_controller.sim.scenarios.run_scenario` (its platoon overrides in ``overrides``)."""

    preset: object
    scenario: object
    engine: str
    engine_options: dict
    overrides: dict


def prepare_simulation(args, preset=None) -> Simulation:
    """Check the options of one simulation (parsed by :func:`add_simulate_arguments`) and build
    its scenario; raises :class:`ParameterError` naming a bad option. Nothing is simulated.

    ``preset`` (a :class:`~hm_controller.sim.presets.Preset`) replaces the named ``--preset``
    (for ``hmcacc reproduce`` with a modified preset)."""
    from .scenarios import build_spec, make_scenario
    opts = engine_options(args)
    preset = get_preset(args.preset) if preset is None else preset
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
    overrides = dict(n_cav=args.n_cav, n_upstream=args.n_upstream, driver=args.driver, driver_csv=args.driver_csv,
                     reaction_delay=args.reaction_delay, v2v_delay=args.v2v_delay,
                     packet_loss=args.packet_loss, vehicle=args.vehicle, actuator_lag=args.actuator_lag,
                     seed=args.seed, driver_scale=driver_scale, model_scale=model_scale)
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
    from .measures import eval_window, summarize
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


