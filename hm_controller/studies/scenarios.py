"""The paper's test scenarios (Section III.B) built from a :class:`~hm_controller.studies.presets.Preset`.

* Case 1: leader at the cruise speed (paper: 10 m/s); takeover at ``t_takeover`` by a linear
  gradient, a constant 30 % human share, or a direct takeover. The platoon starts at the CACC gap
  (the equilibrium of ``alpha_h = 0``).
* Case 2: sinusoidal leader speed; constant ``alpha_h``, platoon at its equilibrium.
* Case 3: hard brake of the leader; constant ``alpha_h``, platoon at its equilibrium.
* ``csv``: any leader speed profile from a CSV (``time``, ``speed``), with any schedule.

Every CAV starts at the equilibrium gap of the authority in use at ``t = 0``
(:func:`~hm_controller.sim.spec.initial_conditions`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable

from .presets import Preset
from ..core.equilibrium import platoon_equilibrium
from ..identify.identifier import IdentifierConfig
from ..core.schedules import (AuthoritySchedule, ConstantAuthority, DirectTakeover, LinearGradient, StepTakeover,
                         make_schedule)
from ..validation import ParameterError, check_range
from ..sim.drivers import DriverModel, load_driver_population, load_recorded_commands, scale_weights
from ..sim.leader import ConstantSpeed, HardBrake, SinusoidSpeed, SpeedProfile, load_speed_profile
from ..sim.engines import engine_class, make_engine
from ..sim.loop import SimResult, check_run_size, run_platoon
from ..sim.spec import PlatoonSpec, initial_conditions
from ..sim.vehicles import VehicleModel

__all__ = ["CASES", "CASE1_STRATEGIES", "VEHICLE_KINDS", "Scenario", "case1",
           "case2", "case3", "csv_case", "build_spec", "run_scenario", "run_spec", "make_scenario"]

CASES = ("case1", "case2", "case3", "csv")
CASE1_STRATEGIES = ("linear", "constant", "direct")
VEHICLE_KINDS = ("limited", "double-integrator")


@dataclass(frozen=True)
class Scenario:
    """A leader profile, a duration and an authority schedule.

    Attributes
    ----------
    name : str
        Label (e.g. ``"case2 alpha_h=0.3"``).
    case : str
        One of :data:`CASES`.
    leader : SpeedProfile
        Leader speed profile.
    duration : float
        Simulated time [s].
    schedule : callable () -> AuthoritySchedule
        Factory of each CAV's schedule.
    """

    name: str
    case: str
    leader: SpeedProfile
    duration: float
    schedule: Callable[[], AuthoritySchedule]

    @property
    def alpha_init(self) -> float:
        """``alpha_h`` at ``t = 0`` [-] (fixes the initial equilibrium)."""
        return float(self.schedule().alpha_h(0.0))


def case1(preset: Preset, strategy: str, t_takeover: float | None = None,
          ramp_time: float | None = None) -> Scenario:
    """Case 1 with one takeover ``strategy`` (``linear``, ``constant``, ``direct``).

    ``t_takeover`` [s] and, for ``linear``, ``ramp_time`` [s] override the preset's.
    """
    c = preset.case1
    tt = c.t_takeover if t_takeover is None else t_takeover
    rt = c.ramp_time if ramp_time is None else ramp_time
    if strategy != "linear" and ramp_time is not None:
        raise ParameterError(f"ramp_time applies to the linear strategy only, got strategy {strategy!r}")
    if strategy == "linear":
        LinearGradient(tt, rt)                                        # validate now
        factory = lambda: LinearGradient(tt, rt)  # noqa: E731
    elif strategy == "constant":
        StepTakeover(tt, c.alpha_constant)
        factory = lambda: StepTakeover(tt, c.alpha_constant)  # noqa: E731
    elif strategy == "direct":
        DirectTakeover(tt)
        factory = lambda: DirectTakeover(tt)  # noqa: E731
    else:
        raise ParameterError(f"case1 strategy must be one of {', '.join(CASE1_STRATEGIES)}, got {strategy!r}")
    return Scenario(f"case1 {strategy}", "case1", ConstantSpeed(preset.cruise_speed), c.duration, factory)


def _const(alpha_h: float):
    a = check_range("alpha_h", alpha_h, 0.0, 1.0)
    return lambda: ConstantAuthority(a)


def case2(preset: Preset, alpha_h: float, traffic: bool = False) -> Scenario:
    """Case 2 at a constant ``alpha_h``: the continuous sinusoid, or (``traffic``) the finite burst."""
    c = preset.case2
    n_per = c.traffic_periods if traffic else c.n_periods
    dur = c.traffic_duration if traffic else c.duration
    prof = SinusoidSpeed(preset.cruise_speed, c.amplitude, c.period, c.t_start, n_per,
                         lead_in=bool(c.lead_in and not traffic))
    return Scenario(f"case2{' traffic' if traffic else ''} alpha_h={alpha_h:g}", "case2", prof, dur,
                    _const(alpha_h))


def case3(preset: Preset, alpha_h: float) -> Scenario:
    """Case 3 (hard brake) at a constant ``alpha_h``."""
    c = preset.case3
    prof = HardBrake(preset.cruise_speed, c.t_brake, c.decel, min(c.v_end, preset.cruise_speed))
    return Scenario(f"case3 alpha_h={alpha_h:g}", "case3", prof, c.duration, _const(alpha_h))


def csv_case(path, schedule: Callable[[], AuthoritySchedule], duration: float | None = None) -> Scenario:
    """A leader profile from a CSV; ``duration`` defaults to the table's last time [s]."""
    prof = load_speed_profile(path)
    dur = prof.duration if duration is None else duration
    if not dur > 0:
        raise ParameterError(f"duration must be > 0 s, got {dur}")
    return Scenario(f"csv {path}", "csv", prof, dur, schedule)


def build_spec(preset: Preset, *, n_cav: int | None = None, n_upstream: int | None = None,
               driver: str = "mpc", driver_csv=None, reaction_delay: float | None = None,
               v2v_delay: int | None = None, packet_loss: float | None = None,
               vehicle: str = "limited", actuator_lag: float | None = None, seed: int | None = 0,
               schedule: Callable[[], AuthoritySchedule] | None = None,
               backend: str | None = None, driver_scale: dict | None = None,
               model_scale: dict | None = None, position_update: str = "euler",
               identify: IdentifierConfig | bool | None = None, drivers=None) -> PlatoonSpec:
    """A :class:`PlatoonSpec` from a preset, with optional overrides (``None``: the preset's value).

    ``driver_scale`` and ``model_scale`` (docs/conventions.md, section 8.1) are multipliers of
    the preset's ``human`` weights (keys :data:`~hm_controller.sim.drivers.SCALE_KEYS`, e.g.
    ``{"q_v": 0.3, "gap_ref": 1.2}``): ``driver_scale`` gives the true MPC driver's own weights
    (:attr:`DriverModel.weights`; the MPC driver only), ``model_scale`` the machine's belief,
    i.e. the controller's ``human`` weights. Without ``driver_scale`` the driver is the belief.
    ``position_update`` is that of the vehicles and the leader
    (:data:`~hm_controller.sim.vehicles.POSITION_UPDATES`; ``euler`` is Eq. (12)).
    ``identify`` (``True`` for the defaults, or an
    :class:`~hm_controller.identify.identifier.IdentifierConfig`) identifies each CAV's driver online and
    adapts the belief (docs/identification.md). ``drivers`` (a JSON or CSV file, or a sequence of
    :class:`~hm_controller.core.params.Weights`) gives each CAV its own true driver
    (:func:`~hm_controller.sim.drivers.load_driver_population`); it excludes ``driver_scale``.
    """
    drv = _driver_model(preset, driver, driver_csv, reaction_delay, driver_scale, drivers)
    base = preset.controller.human
    config = (replace(preset.controller, human=scale_weights(base, model_scale, "model_scale"))
              if model_scale else preset.controller)
    veh = _vehicle_model(preset, vehicle, actuator_lag, position_update)
    population = drv.population
    return PlatoonSpec(config=config,
                       n_cav=(len(population) if population else preset.n_cav) if n_cav is None else n_cav,
                       schedule=schedule if schedule is not None else (lambda: ConstantAuthority(0.0)),
                       driver=drv, vehicle=veh, vehicle_length=preset.vehicle_length,
                       v2v_delay=preset.v2v_delay if v2v_delay is None else v2v_delay,
                       packet_loss=preset.packet_loss if packet_loss is None else packet_loss,
                       n_upstream=preset.n_upstream if n_upstream is None else n_upstream,
                       idm=preset.idm, upstream_reaction_delay=preset.upstream_reaction_delay, seed=seed,
                       backend=backend,
                       identify=IdentifierConfig() if identify is True else (identify or None))


def _driver_model(preset: Preset, driver: str, driver_csv, reaction_delay: float | None,
                  driver_scale: dict | None, drivers) -> DriverModel:
    """The CAVs' driver of :func:`build_spec`: its kind, delay [s], true weights or population."""
    if driver_csv is not None and driver != "recorded":
        raise ParameterError(f"driver_csv applies to the recorded driver only, got driver {driver!r}")
    if driver_scale and driver != "mpc":
        raise ParameterError(f"driver_scale applies to the mpc driver only, got driver {driver!r} "
                             "(it would be ignored)")
    base = preset.controller.human
    true_w = scale_weights(base, driver_scale, "driver_scale") if driver_scale else None
    population = None
    if drivers is not None:
        if driver != "mpc" or driver_scale:
            raise ParameterError(f"drivers (a population file) applies to the mpc driver without driver_scale, "
                                 f"got driver {driver!r}" + (" with driver_scale" if driver_scale else ""))
        population = (tuple(drivers) if isinstance(drivers, (list, tuple))
                      else load_driver_population(drivers, base))
    rd = preset.reaction_delay if reaction_delay is None else reaction_delay
    rec = load_recorded_commands(driver_csv) if driver == "recorded" and driver_csv is not None else None
    return DriverModel(kind=driver, reaction_delay=rd, idm=preset.idm, recorded=rec, weights=true_w,
                       population=population)


def _vehicle_model(preset: Preset, vehicle: str, actuator_lag: float | None, position_update: str) -> VehicleModel:
    """The vehicles of :func:`build_spec`: the preset's limited vehicle or the double integrator."""
    if actuator_lag is not None and vehicle != "limited":
        raise ParameterError(f"actuator_lag applies to the limited vehicle only, got vehicle {vehicle!r}")
    if vehicle == "limited":
        lag = preset.actuator_lag if actuator_lag is None else actuator_lag
        return VehicleModel(preset.dt, lag, preset.a_min_veh, preset.a_max_veh, position_update)
    if vehicle == "double-integrator":
        return VehicleModel.double_integrator(preset.dt, position_update)
    raise ParameterError(f"vehicle must be one of {', '.join(VEHICLE_KINDS)}, got {vehicle!r}")


def run_scenario(preset: Preset, scenario: Scenario, *, engine: str = "python",
                 engine_options: dict | None = None, **overrides) -> SimResult:
    """Run ``scenario`` with the platoon of ``preset`` (and ``overrides``) on an engine of the loop.

    :func:`build_spec` with the overrides, then :func:`run_spec`; the vehicles' ``position_update``
    defaults to the engine's own (:attr:`~hm_controller.sim.loop.Engine.default_position_update`).

    Parameters
    ----------
    preset : Preset
        Parameters.
    scenario : Scenario
        Leader, duration and schedule.
    engine : str
        A name of :data:`hm_controller.sim.engines.ENGINES` (``python``, ``fmu``, ``sumo``).
    engine_options : dict, optional
        Keyword options of that engine (for ``fmu``: ``fmi_version``, ``coupling``, ``fmu_dir``,
        ``foreign``; for ``sumo``: ``upstream_model``, ``net``, ``route``, ``lane``, ``traci``,
        ``gui``).
    **overrides
        Platoon overrides, as in :func:`build_spec`.
    """
    overrides.setdefault("position_update", engine_class(engine).default_position_update)
    spec = build_spec(preset, schedule=scenario.schedule, **overrides)
    labels = {k: dict(overrides.get(k) or {}) for k in ("driver_scale", "model_scale")}
    return run_spec(preset, scenario, spec, engine=engine, engine_options=engine_options, labels=labels)


def run_spec(preset: Preset, scenario: Scenario, spec: PlatoonSpec, *, engine: str = "python",
             engine_options: dict | None = None, labels: dict | None = None) -> SimResult:
    """Run ``scenario`` with the platoon ``spec`` (built from ``preset``) on an engine of the loop.

    The platoon starts at the equilibrium of ``scenario.alpha_init`` at the leader's initial speed
    (docs/simulation_loop.md, initial conditions), the machine's equilibrium. The gaps the CAVs
    settle at, ``meta["gap_equilibrium"]`` [m] (the deviations of Θ, docs/conventions.md,
    section 7.1), are those initial gaps when the driver is the belief, and otherwise the
    equilibrium of the true driver/belief pair at the same authority
    (:func:`~hm_controller.core.equilibrium.platoon_equilibrium` with ``driver_weights``; with
    identification, the beliefs the run ended with).

    Parameters
    ----------
    preset : Preset
        The preset ``spec`` was built from (its ``dt`` [s] and name).
    scenario : Scenario
        Leader, duration and schedule.
    spec : PlatoonSpec
        The platoon (:func:`build_spec`).
    engine, engine_options
        As in :func:`run_scenario`.
    labels : dict, optional
        Facts recorded in :attr:`SimResult.meta <hm_controller.sim.loop.SimResult.meta>` besides
        the scenario's (``driver_scale``, ``model_scale`` as given).
    """
    n_steps = int(round(scenario.duration / preset.dt))
    if n_steps < 2:
        raise ParameterError(f"duration must be at least 2 steps ({2 * preset.dt} s), got {scenario.duration}")
    check_run_size(spec, n_steps)
    eng = make_engine(engine, spec, scenario.leader, n_steps, **(engine_options or {}))
    v0 = eng.initial_speed
    if not v0 > 0:
        raise ParameterError(f"the leader's initial speed must be > 0 m/s, got {v0}")
    if spec.n_upstream and v0 >= spec.idm.v0:
        raise ParameterError(f"the leader's initial speed must be below idm.v0 = {spec.idm.v0} m/s, got {v0}")
    gaps, plans = initial_conditions(spec, scenario.alpha_init, v0)
    res = run_platoon(spec, eng, n_steps, gaps, plans)
    res.meta.update(scenario=scenario.name, case=scenario.case, preset=preset.name,
                    cruise_speed=v0, alpha_init=scenario.alpha_init, **(labels or {}),
                    gap_equilibrium=[float(g) for g in _settled_gaps(spec, scenario, v0, gaps, res)])
    return res


def _settled_gaps(spec: PlatoonSpec, scenario: Scenario, v0: float, gaps, res: SimResult):
    """The gaps [m] the CAVs settle at: the initial ones when every driver is the belief, else the
    equilibrium of each true driver/belief pair (docs/conventions.md, section 7.1)."""
    if spec.driver.kind != "mpc":
        return gaps[:spec.n_cav]
    ident = res.identification
    if ident is not None:
        trues, beliefs = list(ident.true), list(ident.beliefs)
    else:
        trues, beliefs = [spec.driver.weights_of(i) for i in range(spec.n_cav)], None
        if all(w is None for w in trues):
            return gaps[:spec.n_cav]
    g, _ = platoon_equilibrium(spec.config, scenario.alpha_init, v0, spec.n_cav, spec.v2v_delay, trues, beliefs)
    return g


def _refuse_unused(case: str, schedule: str | None, strategy: str | None, given: set) -> None:
    """Refuse the options of :func:`make_scenario` that the case and schedule would not use."""
    if case == "case1" and schedule is None:
        uses = {"strategy", "t_takeover"} | ({"ramp_time"} if strategy == "linear" else set())
        what = f"case1 with the {strategy!r} strategy"
    elif schedule is None or schedule == "constant":
        uses, what = {"alpha_h"}, f"{case} with the constant schedule"
    else:
        uses, what = set(_SCHEDULE_USES.get(schedule, given)), f"{case} with the {schedule!r} schedule"
    if case == "csv":
        uses = uses | {"profile"}
    unused = sorted(given - uses)
    if unused:
        raise ParameterError(f"{', '.join(unused)} do{'es' if len(unused) == 1 else ''} not apply to {what} "
                             f"(it would be ignored)")


def _scheduled_case(preset: Preset, case: str, name: str, alpha_h: float, t_takeover, ramp_time, traffic: bool,
                    profile, duration) -> Scenario:
    """A case's leader with any named schedule (the general branch of :func:`make_scenario`)."""
    c1 = preset.case1
    tt = c1.t_takeover if t_takeover is None else t_takeover
    rt = c1.ramp_time if ramp_time is None else ramp_time
    make_schedule(name, alpha_h=alpha_h, t_takeover=tt, ramp_time=rt, cap=min(alpha_h, 1.0))  # validate
    factory = lambda: make_schedule(name, alpha_h=alpha_h, t_takeover=tt, ramp_time=rt,  # noqa: E731
                                    cap=alpha_h, gap_threshold=preset.human_gap)
    if case == "csv":
        if profile is None:
            raise ParameterError("case csv needs a leader profile CSV (--profile)")
        return csv_case(profile, factory, duration)
    base = {"case1": lambda: case1(preset, "linear"), "case2": lambda: case2(preset, alpha_h, traffic),
            "case3": lambda: case3(preset, alpha_h)}[case]()
    return Scenario(f"{case} {name}", case, base.leader, base.duration, factory)


#: The options of :func:`make_scenario` that each schedule of the general branch uses.
_SCHEDULE_USES = {"direct": {"t_takeover"}, "constant": {"alpha_h"}, "linear": {"t_takeover", "ramp_time"},
                  "gap-aware": {"t_takeover", "alpha_h"}}


def make_scenario(preset: Preset, case: str, *, schedule: str | None = None, alpha_h: float | None = None,
                  strategy: str | None = None, profile=None, duration: float | None = None,
                  traffic: bool = False, t_takeover: float | None = None,
                  ramp_time: float | None = None) -> Scenario:
    """Scenario by name, as the ``simulate`` command builds it.

    An option that the chosen case and schedule would not use is refused (a
    :class:`~hm_controller.validation.ParameterError` naming it), never ignored.

    Parameters
    ----------
    case : str
        ``case1``, ``case2``, ``case3`` or ``csv``.
    schedule : str or None
        A schedule name of :func:`~hm_controller.core.schedules.make_schedule`; default: for
        ``case1`` the ``strategy``, otherwise ``constant``.
    alpha_h : float or None
        Human share [-] of the ``constant`` schedule (and the cap of ``gap-aware``); default 0.3.
    strategy : str or None
        Case 1 takeover strategy (``linear`` by default); only without ``schedule``.
    profile : path
        The leader CSV for ``csv`` (and only there).
    duration : float or None
        Override of the case's duration [s].
    t_takeover, ramp_time : float or None
        Takeover request time and ramp time [s] of the schedules that have them.
    """
    if case not in CASES:
        raise ParameterError(f"case must be one of {', '.join(CASES)}, got {case!r}")
    given = {k for k, v in (("alpha_h", alpha_h), ("strategy", strategy), ("profile", profile),
                            ("t_takeover", t_takeover), ("ramp_time", ramp_time)) if v is not None}
    if case == "case1" and schedule is None:
        strategy = "linear" if strategy is None else strategy
    _refuse_unused(case, schedule, strategy, given)
    alpha_h = 0.3 if alpha_h is None else alpha_h
    if case == "case1" and schedule is None:
        sc = case1(preset, strategy, t_takeover, ramp_time)
    elif case in ("case2", "case3") and schedule in (None, "constant"):
        sc = case2(preset, alpha_h, traffic) if case == "case2" else case3(preset, alpha_h)
    else:
        sc = _scheduled_case(preset, case, schedule or "constant", alpha_h, t_takeover, ramp_time, traffic,
                             profile, duration)
        if case == "csv":
            return sc
    if duration is not None:
        if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
            raise ParameterError(f"duration must be a finite number > 0 s, got {duration!r}")
        sc = Scenario(sc.name, sc.case, sc.leader, float(duration), sc.schedule)
    return sc

