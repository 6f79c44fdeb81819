"""Named parameter sets of the whole evaluation: controller, drivers, vehicles, traffic and cases.

The seed paper gives no parameter values (Section III). The ``paper`` preset (the default) holds
physically plausible values, calibrated so that the paper's claims can be checked with one set
for all three cases (the calibration and its targets are recorded in docs/simulation.md,
"The paper preset"). Other areas (verification, FMUs) import :func:`get_preset`; the attribute names are
stable, calibration changes values only.

Conventions: SI units, ``docs/conventions.md``; per-step semantics: ``docs/simulation_loop.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from ..core.controller import ControllerConfig
from ..core.params import Constraints, Weights
from ..validation import (
    ParameterError,
    check_finite,
    check_int_range,
    check_nonnegative,
    check_positive,
    check_range,
)
from ..sim.drivers import IDMParams
from ..sim.vehicles import MAX_ACTUATOR_LAG

__all__ = ["IDMParams", "Case1", "Case2", "Case3", "Preset", "get_preset", "PRESET_NAMES"]


@dataclass(frozen=True)
class Case1:
    """Case 1: leader cruising at constant speed; takeover strategies (Section III.B).

    Parameters
    ----------
    duration : float
        Simulated time [s].
    t_takeover : float
        Takeover request [s] (start of the ramp / the jump of ``alpha_h``).
    ramp_time : float
        Duration [s] of the linear-gradient takeover from ``alpha_h = 0`` to 1.
    alpha_constant : float
        Human share [-] of the constant-allocation strategy (paper: 0.3).
    """

    duration: float = 40.0
    t_takeover: float = 2.0
    ramp_time: float = 10.0
    alpha_constant: float = 0.3

    def __post_init__(self):
        object.__setattr__(self, "duration", check_positive("case1.duration", self.duration))
        object.__setattr__(self, "t_takeover", check_nonnegative("case1.t_takeover", self.t_takeover))
        object.__setattr__(self, "ramp_time", check_positive("case1.ramp_time", self.ramp_time))
        object.__setattr__(self, "alpha_constant", check_range("case1.alpha_constant", self.alpha_constant, 0.0, 1.0))


@dataclass(frozen=True)
class Case2:
    """Case 2: sinusoidal speed oscillation of the leader (Section III.B).

    The leader's speed is ``v_c + amplitude sin(2 pi (t - t_start) / period)`` for
    ``t_start <= t < t_start + n_periods period`` and ``v_c`` otherwise.

    Parameters
    ----------
    duration : float
        Simulated time [s] of the string-stability and perceived-safety runs.
    amplitude : float
        Speed amplitude [m/s], > 0 (must stay below the cruise speed).
    period : float
        Oscillation period [s], > 0.
    t_start : float
        Start of the oscillation [s], >= 0.
    n_periods : float
        Number of periods of the oscillation in those runs (``inf``: until the end).
    eval_periods : int
        Θ (Eq. (67)) and the acceleration range are taken over the last ``eval_periods`` whole
        periods before the end of the run (steady state).
    traffic_duration : float
        Simulated time [s] of the traffic-influence run.
    traffic_periods : float
        Number of periods of the oscillation burst in the traffic-influence run.
    speed_threshold : float
        Speed deviation [m/s] from the cruise speed above which an upstream vehicle counts as
        oscillating (traffic influence).
    lead_in : bool
        Precede the continuous sinusoid by a half period of half amplitude with the opposite
        sign, so that its mean displacement is zero (see ``hm_controller.sim.leader.SinusoidSpeed``);
        not used for the traffic burst.
    """

    duration: float = 120.0
    amplitude: float = 1.0
    period: float = 10.0
    t_start: float = 5.0
    n_periods: float = math.inf
    eval_periods: int = 4
    traffic_duration: float = 200.0
    traffic_periods: float = 2.0
    speed_threshold: float = 0.1
    lead_in: bool = True

    def __post_init__(self):
        object.__setattr__(self, "duration", check_positive("case2.duration", self.duration))
        object.__setattr__(self, "amplitude", check_positive("case2.amplitude", self.amplitude))
        object.__setattr__(self, "period", check_positive("case2.period", self.period))
        object.__setattr__(self, "t_start", check_nonnegative("case2.t_start", self.t_start))
        n = float(self.n_periods)
        if math.isnan(n) or n <= 0:
            raise ParameterError(f"case2.n_periods must lie in (0, inf], got {self.n_periods!r}")
        object.__setattr__(self, "n_periods", n)
        object.__setattr__(self, "eval_periods", check_int_range("case2.eval_periods", self.eval_periods, 1))
        object.__setattr__(self, "traffic_duration", check_positive("case2.traffic_duration", self.traffic_duration))
        object.__setattr__(self, "traffic_periods", check_positive("case2.traffic_periods", self.traffic_periods))
        object.__setattr__(self, "speed_threshold", check_positive("case2.speed_threshold", self.speed_threshold))
        if self.eval_periods * self.period > self.duration - self.t_start:
            raise ParameterError(f"case2.eval_periods * case2.period must be <= duration - t_start = "
                                 f"{self.duration - self.t_start}, got {self.eval_periods * self.period}")


@dataclass(frozen=True)
class Case3:
    """Case 3: hard brake of the leader (Section III.B).

    The leader brakes at ``decel`` from ``t_brake`` until its speed reaches ``v_end``, then holds it.

    Parameters
    ----------
    duration : float
        Simulated time [s].
    t_brake : float
        Start of the braking [s], >= 0.
    decel : float
        Leader deceleration [m/s^2], < 0.
    v_end : float
        Speed [m/s] reached at the end of the braking, >= 0.
    """

    duration: float = 40.0
    t_brake: float = 5.0
    decel: float = -6.0
    v_end: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "duration", check_positive("case3.duration", self.duration))
        object.__setattr__(self, "t_brake", check_nonnegative("case3.t_brake", self.t_brake))
        object.__setattr__(self, "decel", check_range("case3.decel", self.decel, -math.inf, 0.0, hi_open=True))
        object.__setattr__(self, "v_end", check_nonnegative("case3.v_end", self.v_end))


@dataclass(frozen=True)
class Preset:
    """Every parameter of a simulated evaluation.

    Parameters
    ----------
    name : str
        Preset name.
    controller : ControllerConfig
        Shared controller: ``dt`` [s], horizon ``K``, human and machine ``Weights``, ``Constraints``.
    reaction_delay : float
        Driver reaction delay ``tau_r`` [s], >= 0 (docs/simulation_loop.md step 3).
    v2v_delay : int
        V2V delay ``d`` [steps], >= 1.
    packet_loss : float
        Probability [-] that a broadcast plan is lost, in [0, 1).
    actuator_lag : float
        First-order actuator time constant ``tau_a`` [s], >= 0.
    a_min_veh, a_max_veh : float
        Vehicle acceleration limits [m/s^2].
    vehicle_length : float
        Vehicle length ``L`` [m], >= 0.
    idm : IDMParams
        IDM of the human-driven upstream vehicles (and of the IDM driver model).
    upstream_reaction_delay : float
        Reaction delay [s] of the upstream IDM drivers, >= 0.
    n_cav : int
        Number of CAVs in the platoon (>= 1).
    n_upstream : int
        Number of human-driven IDM vehicles behind the platoon (>= 0).
    cruise_speed : float
        Initial and cruise speed of the leader [m/s], > 0.
    standstill_gap : float
        Gap at zero speed of the constant-headway references [m].
    cacc_headway, human_headway : float
        Time headways [s] of the CACC gap (machine reference) and the human's desired gap.
    gap_safe : float
        Safety threshold of the minimum gap [m] (actual safety, Case 3).
    hard_brake : float
        Acceleration [m/s^2] below which braking counts as hard (< 0).
    ttc_threshold : float
        Time-to-collision [s] below which a situation counts as critical.
    case1, case2, case3 : Case1, Case2, Case3
        The scenario definitions.
    """

    name: str
    controller: ControllerConfig
    reaction_delay: float = 0.8
    v2v_delay: int = 1
    packet_loss: float = 0.0
    actuator_lag: float = 0.0
    a_min_veh: float = -8.0
    a_max_veh: float = 4.0
    vehicle_length: float = 5.0
    idm: IDMParams = field(default_factory=IDMParams)
    upstream_reaction_delay: float = 0.0
    n_cav: int = 5
    n_upstream: int = 10
    cruise_speed: float = 10.0
    standstill_gap: float = 2.0
    cacc_headway: float = 0.5
    human_headway: float = 1.5
    gap_safe: float = 2.0
    hard_brake: float = -3.0
    ttc_threshold: float = 3.0
    case1: Case1 = field(default_factory=Case1)
    case2: Case2 = field(default_factory=Case2)
    case3: Case3 = field(default_factory=Case3)

    def __post_init__(self):
        for name, cls in (("controller", ControllerConfig), ("idm", IDMParams), ("case1", Case1),
                          ("case2", Case2), ("case3", Case3)):
            if not isinstance(getattr(self, name), cls):
                raise ParameterError(f"{name} must be a {cls.__name__}, got {type(getattr(self, name)).__name__}")
        object.__setattr__(self, "reaction_delay", check_nonnegative("reaction_delay", self.reaction_delay))
        object.__setattr__(self, "v2v_delay", check_int_range("v2v_delay", self.v2v_delay, 1))
        p = check_finite("packet_loss", self.packet_loss)
        if not 0.0 <= p < 1.0:
            raise ParameterError(f"packet_loss must lie in [0, 1), got {p!r}")
        object.__setattr__(self, "packet_loss", p)
        object.__setattr__(self, "actuator_lag", check_range("actuator_lag", self.actuator_lag, 0.0, MAX_ACTUATOR_LAG))
        lo = check_range("a_min_veh", self.a_min_veh, -math.inf, 0.0, hi_open=True)
        hi = check_range("a_max_veh", self.a_max_veh, 0.0, math.inf, lo_open=True)
        object.__setattr__(self, "a_min_veh", lo)
        object.__setattr__(self, "a_max_veh", hi)
        object.__setattr__(self, "vehicle_length", check_nonnegative("vehicle_length", self.vehicle_length))
        object.__setattr__(self, "upstream_reaction_delay",
                           check_nonnegative("upstream_reaction_delay", self.upstream_reaction_delay))
        object.__setattr__(self, "n_cav", check_int_range("n_cav", self.n_cav, 1))
        object.__setattr__(self, "n_upstream", check_int_range("n_upstream", self.n_upstream, 0))
        object.__setattr__(self, "cruise_speed", check_positive("cruise_speed", self.cruise_speed))
        object.__setattr__(self, "standstill_gap", check_nonnegative("standstill_gap", self.standstill_gap))
        object.__setattr__(self, "cacc_headway", check_nonnegative("cacc_headway", self.cacc_headway))
        object.__setattr__(self, "human_headway", check_nonnegative("human_headway", self.human_headway))
        object.__setattr__(self, "gap_safe", check_nonnegative("gap_safe", self.gap_safe))
        object.__setattr__(self, "hard_brake", check_range("hard_brake", self.hard_brake, -math.inf, 0.0,
                                                           hi_open=True))
        object.__setattr__(self, "ttc_threshold", check_positive("ttc_threshold", self.ttc_threshold))
        if self.case2.amplitude >= self.cruise_speed:
            raise ParameterError(f"case2.amplitude must be < cruise_speed = {self.cruise_speed} m/s, "
                                 f"got {self.case2.amplitude}")

    @property
    def dt(self) -> float:
        """Control interval [s] (the controller's)."""
        return self.controller.dt

    @property
    def reaction_steps(self) -> int:
        """Driver reaction delay in steps, ``r = round(tau_r / dt)``."""
        return int(round(self.reaction_delay / self.controller.dt))

    @property
    def cacc_gap(self) -> float:
        """CACC gap at the cruise speed, ``standstill_gap + cacc_headway v_c`` [m]."""
        return self.standstill_gap + self.cacc_headway * self.cruise_speed

    @property
    def human_gap(self) -> float:
        """Human's desired gap at the cruise speed, ``standstill_gap + human_headway v_c`` [m]."""
        return self.standstill_gap + self.human_headway * self.cruise_speed

    def with_controller(self, **changes) -> "Preset":
        """Copy with fields of the ``ControllerConfig`` replaced."""
        return replace(self, controller=replace(self.controller, **changes))


def _paper() -> Preset:
    """The ``paper`` preset (its calibration: docs/simulation.md, "The paper preset")."""
    v_c, s0 = 10.0, 2.0
    h_cacc, h_human = 0.5, 1.2
    human = Weights(q_v=1.0, q_g=0.1, r=1.0, gap_ref=s0 + h_human * v_c, name="human")
    machine = Weights(q_v=0.5, q_g=0.01, r=8.0, gap_ref=s0 + h_cacc * v_c, name="machine")
    cons = Constraints(u_min=-8.0, u_max=4.0, a_min=-8.0, a_max=4.0, gap_min=4.0)
    ctrl = ControllerConfig(dt=0.1, horizon=30, human=human, machine=machine, constraints=cons)
    period = 18.0
    case2 = Case2(duration=8 * period, amplitude=1.0, period=period, t_start=5.0, n_periods=math.inf,
                  eval_periods=4, traffic_duration=200.0, traffic_periods=2.0, speed_threshold=0.25,
                  lead_in=True)
    return Preset(name="paper", controller=ctrl, reaction_delay=0.8, v2v_delay=1, packet_loss=0.0,
                  actuator_lag=0.0, a_min_veh=-8.0, a_max_veh=4.0, vehicle_length=5.0,
                  idm=IDMParams(v0=120.0 / 3.6, T=1.5, a=1.0, b=2.0, s0=s0, delta=4.0),
                  upstream_reaction_delay=0.0, n_cav=5, n_upstream=10, cruise_speed=v_c,
                  standstill_gap=s0, cacc_headway=h_cacc, human_headway=h_human, gap_safe=2.0,
                  hard_brake=-3.0, ttc_threshold=3.0,
                  case1=Case1(duration=40.0, t_takeover=2.0, ramp_time=10.0, alpha_constant=0.3),
                  case2=case2,
                  case3=Case3(duration=40.0, t_brake=5.0, decel=-6.0, v_end=0.0))


def _headway() -> Preset:
    """The ``headway`` preset: the ``paper`` preset with a stiff time-headway machine.

    The machine's gap reference is ``g0 + h v_1`` (docs/conventions.md, section 9, frozen form)
    with ``g0 = 2 m`` and ``h = 0.9 s`` (11 m at the cruise speed of 10 m/s) and a gap weight
    1000 times the ``paper`` machine's; everything else is the ``paper`` preset. The calibration
    (what was searched and against which targets) is in docs/simulation.md, "The headway preset".
    """
    base = _paper()
    h = 0.9
    machine = Weights(q_v=0.5, q_g=10.0, r=8.0, gap_ref=base.standstill_gap, headway=h, headway_form="frozen",
                      name="machine")
    return replace(base, name="headway", controller=replace(base.controller, machine=machine), cacc_headway=h)


_PRESETS = {"paper": _paper, "headway": _headway}
PRESET_NAMES = tuple(_PRESETS)


def get_preset(name: str = "paper") -> Preset:
    """The preset called ``name``.

    Raises
    ------
    ParameterError
        If no preset has that name (the message lists the known presets).
    """
    try:
        factory = _PRESETS[name]
    except (KeyError, TypeError):
        raise ParameterError(f"preset must be one of {', '.join(PRESET_NAMES)}, got {name!r}") from None
    return factory()
