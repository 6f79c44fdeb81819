"""One ``hmcacc simulate`` run apart from its files: the options, their checks, the run and its measures.

``hmcacc simulate`` (:mod:`hm_controller.cli.studies`) and every run of ``hmcacc sweep`` (:mod:`hm_controller.studies.sweep`) go through
:func:`prepare_simulation` and :func:`run_simulation` with options parsed by
:func:`add_simulate_arguments`, so a sweep run is exactly a ``simulate`` run.
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import math
from dataclasses import dataclass

from .presets import PRESET_NAMES, get_preset
from ..core.schedules import SCHEDULE_NAMES
from ..validation import ParameterError, check_positive, number_argument
from ..sim.drivers import DRIVER_KINDS, SCALE_KEYS, parse_scales
from ..sim.engines import ENGINE_NAMES, add_engine_arguments, engine_class, engine_setup
from ..sim.vehicles import POSITION_UPDATES
from .scenarios import CASE1_STRATEGIES, CASES, VEHICLE_KINDS

__all__ = ["ENGINE_NAMES", "add_simulate_arguments", "simulate_parser", "position_update", "case2_excitation",
           "Simulation", "prepare_simulation", "run_simulation"]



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
    p.add_argument("--position-update", default=None, choices=POSITION_UPDATES,
                   help="x(k+1) = x(k) + dt v(k) (euler, Eq. (12)), + dt v(k+1) (semi-implicit, SUMO's "
                        "default) or ballistic (default: the engine's own: semi-implicit on sumo, else euler)")
    add_engine_arguments(p)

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


def position_update(args) -> str:
    """``--position-update``, by default the engine's own (:attr:`Engine.default_position_update
    <hm_controller.sim.loop.Engine.default_position_update>`: SUMO's semi-implicit Euler on
    ``sumo``)."""
    pu = getattr(args, "position_update", None)
    return engine_class(args.engine).default_position_update if pu is None else pu


@dataclass(frozen=True)
class Simulation:
    """One ``hmcacc simulate`` run, checked and ready (:func:`prepare_simulation`): the arguments
    of :func:`~hm_controller.studies.scenarios.run_spec`, the platoon built once.

    Attributes
    ----------
    preset : Preset
        The parameters (with the run's Case 2 excitation).
    scenario : Scenario
        Leader, duration and schedule.
    spec : PlatoonSpec
        The platoon.
    engine : str
        The engine's name.
    engine_options : dict
        Its keyword options (:func:`hm_controller.sim.engines.engine_setup`).
    labels : dict
        Facts recorded with the run (the weight scales as given).
    """

    preset: object
    scenario: object
    spec: object
    engine: str
    engine_options: dict
    labels: dict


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
    """Check the options of one simulation (parsed by :func:`add_simulate_arguments`), build its
    scenario and its platoon; raises :class:`ParameterError` naming a bad option. Nothing is
    simulated.

    ``preset`` (a :class:`~hm_controller.studies.presets.Preset`) replaces the named ``--preset``
    (for ``hmcacc reproduce`` with a modified preset)."""
    from .scenarios import build_spec, make_scenario
    preset = get_preset(args.preset) if preset is None else preset
    preset = case2_excitation(preset, args.case, args.period, args.amplitude, args.duration)
    setup = engine_setup(args, preset.dt)
    _check_scenario_options(args)
    scen = make_scenario(preset, args.case, schedule=args.schedule, alpha_h=args.alpha_h,
                         strategy=args.strategy, profile=args.profile, duration=args.duration,
                         t_takeover=args.t_takeover, ramp_time=args.ramp_time, traffic=args.traffic)
    overrides = _platoon_overrides(args, setup.platoon)
    spec = build_spec(preset, schedule=scen.schedule, **overrides)
    labels = {k: dict(overrides[k] or {}) for k in ("driver_scale", "model_scale")}
    return Simulation(preset, scen, spec, args.engine, setup.options, labels)


def _check_scenario_options(args) -> None:
    """Refuse options that the chosen case or driver would need or ignore."""
    if args.case not in CASES:
        raise ParameterError(f"case must be one of {', '.join(CASES)}, got {args.case!r}")
    if args.case == "csv" and args.profile is None:
        raise ParameterError("case csv needs a leader profile CSV (--profile)")
    if args.driver == "recorded" and args.driver_csv is None:
        raise ParameterError("driver 'recorded' needs a CSV of commands (--driver-csv)")
    if args.driver_scale is not None and args.driver != "mpc":
        raise ParameterError(f"--driver-scale applies to --driver mpc only, got --driver {args.driver} "
                             "(it would be ignored)")
    if args.traffic and args.case != "case2":
        raise ParameterError(f"--traffic applies to case2 only, got --case {args.case} (it would be ignored)")


def _platoon_overrides(args, fixed: dict) -> dict:
    """The keyword overrides of :func:`~hm_controller.studies.scenarios.build_spec` from the options;
    ``fixed`` holds what the engine's options fix (an SSP's ``n_cav``, ``n_upstream``), which a
    different option value contradicts."""
    for key, value in fixed.items():
        given = getattr(args, key)
        if given is not None and given != value:
            raise ParameterError(f"--{key.replace('_', '-')} {given} differs from the SSP's {value}")
    scales = {k: None if getattr(args, k) is None else parse_scales(getattr(args, k), "--" + k.replace("_", "-"))
              for k in ("driver_scale", "model_scale")}
    return dict(n_cav=fixed.get("n_cav", args.n_cav), n_upstream=fixed.get("n_upstream", args.n_upstream),
                driver=args.driver, driver_csv=args.driver_csv, reaction_delay=args.reaction_delay,
                v2v_delay=args.v2v_delay, packet_loss=args.packet_loss, vehicle=args.vehicle,
                actuator_lag=args.actuator_lag, seed=args.seed, position_update=position_update(args),
                identify=bool(args.identify), drivers=args.drivers, **scales)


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
    from .scenarios import run_spec
    preset = sim.preset
    res = run_spec(preset, sim.scenario, sim.spec, engine=sim.engine, engine_options=sim.engine_options,
                   labels=sim.labels)
    window = None
    c2 = preset.case2
    if sim.scenario.case == "case2" and math.isinf(c2.n_periods) and res.collision is None:
        window = eval_window(res.t, res.t[-1], min(c2.eval_periods * c2.period, res.t[-1]))
    meas = summarize(res, window=window, gap_safe=preset.gap_safe, hard_brake=preset.hard_brake,
                     ttc_threshold=preset.ttc_threshold, v_ref=float(res.v[0, 0]),
                     speed_threshold=c2.speed_threshold)
    return res, meas


