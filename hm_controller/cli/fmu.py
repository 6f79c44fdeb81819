"""Subcommands ``hmcacc fmu build``, ``hmcacc fmu ssp`` and ``hmcacc cosim``.

``hmcacc fmu build [--fmi 2|3] [--out DIR] [--model M ...] [--platforms LIST] [--preset NAME]``
compiles the four FMUs from ``fmu_src/`` (both FMI versions by default) into ``DIR/fmi2/*.fmu`` and
``DIR/fmi3/*.fmu`` (default ``build/fmu``); the binaries of every platform go into one archive
(:data:`hm_controller.fmu.build.PLATFORMS`; by default every platform the installed toolchain
builds, :func:`~hm_controller.fmu.build.available_platforms`, said on stderr). The start values
are those of the sources, the ``paper`` preset; ``--preset`` bakes another preset's values into
them (:func:`preset_start_values`).

``hmcacc fmu ssp --out FILE.ssp [--preset] [--case] [--n-cav] ...`` writes the platoon of one
scenario as an SSP 1.0 (:func:`hm_controller.fmu.ssp.export_ssp`): the structure that
``hmcacc simulate --engine fmu --ssp`` reads back, with the FMI 2.0 FMUs inside.

``hmcacc cosim`` is an alias of ``hmcacc simulate --engine fmu``: the same parser and command,
with the FMU engine (:class:`~hm_controller.sim.engines.fmu.FmuEngine`) as default.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from ..validation import ParameterError, number_argument

__all__ = ["add_parser", "cmd_fmu_build", "cmd_fmu_ssp", "preset_start_values", "SSP_FMI_VERSION"]

#: FMI version of the FMUs of an SSP: SSP 1.0 predates FMI 3.0 (its successor SSP 2.0 adds it),
#: and libcosim, the independent master that runs the export, is FMI 2.0 only.
SSP_FMI_VERSION = 2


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


def _add_build_parser(sub) -> None:
    b = sub.add_parser("build", help="compile and zip the FMUs (gcc or zig cc, FMI headers of the fmpy wheel)",
                       description="Compile and zip the FMUs; two builds of the same sources give the same bytes.")
    b.add_argument("--fmi", type=int, choices=(2, 3), default=None, help="FMI version (default: both)")
    b.add_argument("--out", default=None, help="output directory (default build/fmu)")
    b.add_argument("--model", action="append", default=None,
                   help="build only this model (repeatable): Vehicle, Leader, HumanDriver, HMController, or "
                        "the example NonlinearVehicle (a vehicle of your own, driven by a variable map)")
    b.add_argument("--platforms", default=None,
                   help="comma-separated binaries to build: all, host (gcc: linux64 / x86_64-linux), or of "
                        "linux64, win64, darwin64 (macOS 10.13+), aarch64-linux, aarch64-darwin (macOS 11+) "
                        "(zig cc, PyPI ziglang; Linux against glibc 2.17). Default: every platform the "
                        "installed toolchain builds (all five with zig, else host)")
    b.add_argument("--preset", default=None,
                   help="bake this parameter preset's values into the start values (default: the sources' "
                        "values, the paper preset)")
    b.set_defaults(func=cmd_fmu_build)


def _add_ssp_parser(sub) -> None:
    s = sub.add_parser("ssp", help="write a scenario's platoon as an SSP 1.0 (FMI 2.0 FMUs inside)",
                       description="Write the platoon of one scenario as a System Structure Package (SSP 1.0): "
                                   "components, connections, parameter sets and the FMUs, the structure "
                                   "'hmcacc simulate --engine fmu --ssp' reads. Plans are direct connections "
                                   "(V2V delay 1 step, no packet loss).")
    s.add_argument("--out", required=True, metavar="FILE.ssp",
                   help="the SSP to write: a zipped FILE.ssp, or a directory for any other name")
    s.add_argument("--preset", default="paper", help="parameter preset (default paper)")
    s.add_argument("--case", default="case2", help="scenario: case1, case2, case3 or csv (default case2)")
    s.add_argument("--strategy", default=None, help="case1 takeover strategy: linear, constant, direct")
    s.add_argument("--schedule", default=None,
                   help="authority schedule: direct, constant, linear, gap-aware (default: the case's own)")
    s.add_argument("--alpha-h", type=number_argument, default=None,
                   help="human share of 'constant' (cap of 'gap-aware') [-] (default 0.3)")
    s.add_argument("--t-takeover", type=number_argument, default=None, help="takeover request time [s]")
    s.add_argument("--ramp-time", type=number_argument, default=None, help="linear-gradient ramp time [s]")
    s.add_argument("--profile", default=None, help="leader speed CSV (columns time,speed) for --case csv")
    s.add_argument("--traffic", action="store_true", help="case2: the finite burst of the traffic evaluation")
    s.add_argument("--duration", type=number_argument, default=None,
                   help="stop time of the default experiment [s] (default: the case's)")
    s.add_argument("--period", type=number_argument, default=None, help="case2: oscillation period [s]")
    s.add_argument("--amplitude", type=number_argument, default=None, help="case2: speed amplitude [m/s]")
    s.add_argument("--n-cav", type=int, default=None, help="number of CAVs (default: the preset's)")
    s.add_argument("--n-upstream", type=int, default=None,
                   help="number of upstream IDM vehicles (default: the preset's)")
    s.add_argument("--driver", default="mpc", choices=("mpc", "idm"),
                   help="driver model of the CAVs (an SSP cannot hold the recorded one)")
    s.add_argument("--reaction-delay", type=number_argument, default=None, help="driver reaction delay [s]")
    s.add_argument("--vehicle", default="limited", help="vehicle model: limited, double-integrator")
    s.add_argument("--actuator-lag", type=number_argument, default=None, help="actuator time constant [s]")
    s.add_argument("--fmi", type=int, default=SSP_FMI_VERSION,
                   help=f"FMI version of the FMUs: {SSP_FMI_VERSION} (SSP 1.0 predates FMI 3.0)")
    s.add_argument("--fmu-dir", default=None,
                   help="directory of the FMUs to pack (built there if stale; default build/fmu)")
    s.set_defaults(func=cmd_fmu_ssp)


def add_parser(subparsers) -> None:
    """Add ``fmu`` (with ``build`` and ``ssp``) and ``cosim`` to the ``hmcacc`` parser."""
    p = subparsers.add_parser("fmu", help="FMUs of the controller, driver, vehicle and leader",
                              description="Build the FMI 2.0 / 3.0 co-simulation FMUs from fmu_src/, and "
                                          "export a platoon of them as an SSP.")
    sub = p.add_subparsers(dest="fmu_command", required=True)
    _add_build_parser(sub)
    _add_ssp_parser(sub)

    parent = _simulate_parser()
    if parent is not None:
        c = subparsers.add_parser("cosim", parents=[parent], conflict_handler="resolve",
                                  help="alias of 'hmcacc simulate --engine fmu'",
                                  description="'hmcacc simulate' with the FMU engine by default (FMUs driven "
                                              "by the fmpy master); every option of simulate applies.")
        c.set_defaults(func=parent.get_default("func"), engine="fmu")


# ---- the start values of a preset -----------------------------------------------------------

def _terminal_as_running(params: dict, prefix: str, weights) -> dict:
    """A terminal weight that the preset leaves equal to the running weight (None) as the FMUs'
    -1 ("equal to the running weight", the sources' start value), so that it follows the running
    weight when a user changes that."""
    for key in ("q_v_terminal", "q_g_terminal"):
        if getattr(weights, key) is None:
            params[f"{prefix}_{key}"] = -1.0
    return params


def _finite(params: dict) -> dict:
    """Every scalar number with +-inf (a bound or count switched off) as the FMUs' sentinel."""
    from ..fmu.parameters import fmu_bound
    return {k: fmu_bound(v) if isinstance(v, float) and math.isinf(v) else v for k, v in params.items()}


def _controller_start_values(preset, spec) -> dict:
    """The HMController's: the controller, schedule and vehicle length of ``spec``; the schedule
    parameters that its kind does not use from the preset's scenarios that use them (the takeover
    time and ramp of Case 1's linear gradient, the cap and gap threshold of the gap-aware
    schedule, as ``hmcacc simulate --schedule`` builds them)."""
    from ..fmu.parameters import controller_params, schedule_params
    from ..studies.scenarios import make_scenario
    sched = {}
    for case, schedule in (("case2", "gap-aware"), ("case1", None)):
        sched.update(schedule_params(make_scenario(preset, case, schedule=schedule).schedule()))
    p = controller_params(spec.config, spec.schedule(), spec.vehicle_length)
    p = {**sched, **p}
    _terminal_as_running(p, "human", spec.config.human)
    return _terminal_as_running(p, "machine", spec.config.machine)


def _leader_start_values(preset, leader, dt: float) -> dict:
    """The Leader's: the profile of the default scenario, the hard brake of Case 3 beside it."""
    from ..fmu.parameters import leader_params
    from ..studies.scenarios import make_scenario
    return {**leader_params(make_scenario(preset, "case3").leader, dt), **leader_params(leader, dt)}


def preset_start_values(preset) -> dict:
    """The FMUs' start values of a preset: the platoon that ``hmcacc simulate --preset`` runs by
    default (Case 2 at the constant schedule, MPC drivers, the limited vehicle), one CAV of it.

    Parameters
    ----------
    preset : hm_controller.studies.presets.Preset
        The parameters.

    Returns
    -------
    dict
        Model -> {variable name -> start value} for ``HMController``, ``HumanDriver``,
        ``Vehicle`` and ``Leader`` (SI units; a bound switched off as the FMUs' sentinel
        :data:`~hm_controller.fmu.parameters.FMU_NO_BOUND`), for
        :func:`hm_controller.fmu.build.build_all`'s ``start_values``.
    """
    import numpy as np

    from ..fmu.parameters import driver_params, vehicle_params
    from ..studies.simulate import prepare_simulation, simulate_parser
    sim = prepare_simulation(simulate_parser().parse_args(["--preset", preset.name]), preset=preset)
    spec = sim.spec
    cfg, L, dt = spec.config, spec.vehicle_length, spec.config.dt
    v0 = float(sim.scenario.leader.speed(np.array([0.0]))[0])
    drv = spec.driver
    driver = driver_params(drv.kind, drv.reaction_delay, cfg, L, drv.idm or spec.idm, drv.weights_of(0))
    _terminal_as_running(driver, "human", drv.weights_of(0) or cfg.human)
    return {"HMController": _finite(_controller_start_values(sim.preset, spec)),
            "HumanDriver": _finite(driver),
            "Vehicle": _finite(vehicle_params(spec.vehicle, 0.0, v0)),
            "Leader": _finite(_leader_start_values(sim.preset, sim.scenario.leader, dt))}


# ---- the commands -----------------------------------------------------------------------------

def _platforms_line(platforms, default: bool, known: dict, preset) -> str:
    """The one line on stderr that says what ``hmcacc fmu build`` builds."""
    parts = [f"{'host (gcc: linux64 / x86_64-linux)' if p == 'host' else p}" for p in platforms]
    line = f"hmcacc fmu build: platforms {', '.join(parts)}"
    if default and platforms == ("host",):
        line += f" (zig, PyPI ziglang, would build {', '.join(known)})"
    elif any(p in known for p in platforms):
        line += " (zig cc; FMI 2 archives have no aarch64 folder)"
    return line + (f"; start values of the {preset} preset" if preset else "; start values of the sources")


def cmd_fmu_build(args) -> int:
    """``hmcacc fmu build``."""
    from ..fmu.build import EXAMPLES, MODELS, PLATFORMS, available_platforms, build_all, resolve_platforms
    for m in args.model or ():
        if m not in MODELS and m not in EXAMPLES:
            raise ParameterError(f"--model must be one of {', '.join([*MODELS, *EXAMPLES])}, got {m!r}")
    platforms = resolve_platforms(args.platforms if args.platforms is not None else available_platforms())
    start_values = None
    if args.preset is not None:
        from ..studies.presets import get_preset
        start_values = preset_start_values(get_preset(args.preset))
    versions = (2, 3) if args.fmi is None else (args.fmi,)
    sys.stderr.write(_platforms_line(platforms, args.platforms is None, PLATFORMS, args.preset) + "\n")
    for path in build_all(versions, Path(args.out) if args.out else None, args.model, platforms, start_values):
        sys.stdout.write(f"{path}\n")
    return 0


def cmd_fmu_ssp(args) -> int:
    """``hmcacc fmu ssp``: check every option, then write the SSP of the scenario's platoon."""
    import numpy as np

    from ..files import check_dir_destination, check_file_destination
    from ..fmu.ssp import export_ssp
    from ..sim.engines.python import initial_conditions
    from ..studies.presets import get_preset
    from ..studies.scenarios import build_spec, make_scenario
    from ..studies.simulate import case2_excitation
    if args.fmi != SSP_FMI_VERSION:
        raise ParameterError(f"--fmi must be {SSP_FMI_VERSION} (SSP 1.0 references FMI 2.0 co-simulation FMUs), "
                             f"got {args.fmi}")
    out = Path(args.out)
    (check_file_destination if out.suffix == ".ssp" else check_dir_destination)("--out", out)
    preset = case2_excitation(get_preset(args.preset), args.case, args.period, args.amplitude, args.duration)
    sc = make_scenario(preset, args.case, schedule=args.schedule, alpha_h=args.alpha_h, strategy=args.strategy,
                       profile=args.profile, duration=args.duration, t_takeover=args.t_takeover,
                       ramp_time=args.ramp_time, traffic=args.traffic)
    spec = build_spec(preset, schedule=sc.schedule, n_cav=args.n_cav, n_upstream=args.n_upstream,
                      driver=args.driver, reaction_delay=args.reaction_delay, vehicle=args.vehicle,
                      actuator_lag=args.actuator_lag)
    v0 = float(sc.leader.speed(np.array([0.0]))[0])
    if not v0 > 0:
        raise ParameterError(f"the leader's initial speed must be > 0 m/s, got {v0}")
    gaps, plans = initial_conditions(spec, sc.alpha_init, v0)
    path = export_ssp(spec, sc.leader, gaps, plans, out, duration=sc.duration,
                      fmu_dir=Path(args.fmu_dir) if args.fmu_dir else None)
    sys.stderr.write(f"{sc.name}: leader, {spec.n_cav} CAVs, {spec.n_upstream} upstream vehicles, "
                     f"{sc.duration:g} s; wrote {path}\n")
    sys.stdout.write(f"{path}\n")
    return 0
