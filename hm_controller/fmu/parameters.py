"""The FMUs' parameters: the variable names of hmcacc's FMUs and the values they take from Python.

One place for what the ``HMController``, ``HumanDriver``, ``Vehicle`` and ``Leader`` FMUs call
their variables (``fmu_src/*/modelDescription.xml``): the parameter dicts of a controller
configuration (:func:`controller_params`, its schedule :func:`schedule_params`), of a driver
(:func:`driver_params`), of a vehicle (:func:`vehicle_params`) and of a leader profile
(:func:`leader_params`). The C struct fields behind them are :mod:`hm_controller.ccore.params`;
the FMUs also accept a negative terminal weight for "equal to the running weight" (their start
value); the dicts here always give the resolved value.

Infinite bounds (switched off, as in :class:`~hm_controller.core.params.Constraints`) become the
finite sentinels :data:`FMU_NO_BOUND` of the FMUs (:func:`fmu_bound`), whose model descriptions
carry no infinite start values; the FMUs map ``|value| >= FMU_NO_BOUND`` back to +-inf, so the C
controller sees exactly the Python bounds.
"""

from __future__ import annotations

import math

import numpy as np

from ..ccore.build import FMU_MAX_HORIZON
from ..ccore.params import schedule_fields, weight_fields
from ..core.params import Weights
from ..core.schedules import AuthoritySchedule
from ..sim.leader import ConstantSpeed, HardBrake, SinusoidSpeed, SpeedProfile, TableSpeed
from ..sim.vehicles import VehicleModel
from ..validation import ParameterError

__all__ = ["FMU_NO_BOUND", "FMU_SCHEDULE_NAMES", "DRIVER_KINDS", "HEADWAY_FIELDS", "fmu_bound", "schedule_params",
           "controller_params", "driver_params", "vehicle_params", "leader_params"]

#: ``HM_NO_BOUND`` of ``fmu_src/common/hm_fmu.h``: an FMU bound with ``|value| >= FMU_NO_BOUND`` is off.
FMU_NO_BOUND = 1e9

#: The ``hmc_weights`` fields of the gap policy: the ``HMController`` FMU has them for the machine
#: only (the human's headway is always 0), the ``HumanDriver`` FMU not at all.
HEADWAY_FIELDS = ("headway", "headway_form")

#: ``hmc_schedule_config`` field -> ``HMController`` variable, where the names differ.
FMU_SCHEDULE_NAMES = {"kind": "schedule", "inner_kind": "schedule_inner", "alpha_h": "alpha_h_const",
                      "start": "ramp_start", "end": "ramp_end"}

#: ``HumanDriver``'s ``kind`` parameter (``fmu_src/HumanDriver/config.h``).
DRIVER_KINDS = {"mpc": 0, "idm": 1}


def fmu_bound(value: float) -> float:
    """A bound for the FMUs: +-inf (no bound) as +-:data:`FMU_NO_BOUND`, finite values unchanged."""
    v = float(value)
    return math.copysign(FMU_NO_BOUND, v) if math.isinf(v) else v


def _prefixed(prefix: str, w: Weights, gap_policy: bool = False) -> dict:
    """FMU parameters ``prefix_*`` of one player's weights; the gap policy only if ``gap_policy``."""
    return {f"{prefix}_{k}": v for k, v in weight_fields(w).items() if gap_policy or k not in HEADWAY_FIELDS}


def schedule_params(sched: AuthoritySchedule) -> dict:
    """``HMController`` parameters of an authority schedule (:func:`schedule_fields` renamed)."""
    return {FMU_SCHEDULE_NAMES.get(k, k): v for k, v in schedule_fields(sched).items()}


def controller_params(cfg, sched: AuthoritySchedule, vehicle_length: float, plan_init=None) -> dict:
    """``HMController`` parameters: ``dt`` [s], horizon, weights, constraints, schedule, ``L`` [m].

    Parameters
    ----------
    cfg : ControllerConfig
        Horizon at most :data:`~hm_controller.ccore.build.FMU_MAX_HORIZON`.
    sched : AuthoritySchedule
        See :func:`schedule_fields`.
    vehicle_length : float
        ``L`` [m] (gap = predecessor position - position - L).
    plan_init : array_like (K-1,), optional
        Initial ``plan_out`` [m/s^2].
    """
    if cfg.horizon > FMU_MAX_HORIZON:
        raise ParameterError(f"horizon must be at most {FMU_MAX_HORIZON} for the FMUs, got {cfg.horizon}")
    c = cfg.constraints
    bounds = {"u_min": c.u_min, "u_max": c.u_max, "a_min": c.a_min, "a_max": c.a_max, "gap_min": c.gap_min,
              "v_min": c.v_min, "v_max": c.v_max}
    p = {"dt": cfg.dt, "horizon": cfg.horizon, "vehicle_length": vehicle_length,
         **{k: fmu_bound(v) for k, v in bounds.items()}, "soft_penalty": c.soft_penalty}
    p.update(_prefixed("human", cfg.human))
    p.update(_prefixed("machine", cfg.machine, gap_policy=True))
    p.update(schedule_params(sched))
    if plan_init is not None:
        buf = np.zeros(FMU_MAX_HORIZON - 1)
        buf[:cfg.horizon - 1] = plan_init
        p["plan_init"] = buf
    return p


def driver_params(kind: str, reaction_delay: float, cfg, vehicle_length: float, idm,
                  weights: Weights | None = None) -> dict:
    """``HumanDriver`` parameters (``kind`` ``"mpc"`` or ``"idm"``; ``reaction_delay`` [s], ``L`` [m]).

    ``weights``: the MPC driver's own Theorem 1 weights and desired gap (the true driver,
    docs/conventions.md, section 8.1) as its ``human_*`` parameters; ``None``: the controller's
    ``human`` weights (the machine's belief).
    """
    if kind not in DRIVER_KINDS:
        raise ParameterError(f"driver kind must be mpc or idm for the HumanDriver FMU, got {kind!r}")
    p = {"dt": cfg.dt, "kind": DRIVER_KINDS[kind], "reaction_delay": reaction_delay,
         "vehicle_length": vehicle_length, "horizon": cfg.horizon,
         "idm_v0": idm.v0, "idm_T": idm.T, "idm_a": idm.a, "idm_b": idm.b, "idm_s0": idm.s0,
         "idm_delta": idm.delta}
    p.update(_prefixed("human", cfg.human if weights is None else weights))
    return p


def vehicle_params(veh: VehicleModel, x0: float, v0: float) -> dict:
    """``Vehicle`` parameters from a :class:`~hm_controller.sim.vehicles.VehicleModel`."""
    return {"dt": veh.dt, "tau_a": veh.tau_a, "a_min": veh.a_min, "a_max": veh.a_max, "x0": x0, "v0": v0,
            "a0": 0.0, "n_substeps": 1}


def leader_params(profile: SpeedProfile, dt: float) -> dict:
    """``Leader`` parameters of a speed profile (:mod:`hm_controller.sim.leader`)."""
    if isinstance(profile, ConstantSpeed):
        return {"dt": dt, "profile": 0, "v_c": profile.v}
    if isinstance(profile, SinusoidSpeed):
        return {"dt": dt, "profile": 1, "v_c": profile.v_c, "amplitude": profile.amplitude,
                "period": profile.period, "t_start": profile.t_start, "n_periods": float(profile.n_periods),
                "lead_in": bool(getattr(profile, "lead_in", False))}
    if isinstance(profile, HardBrake):
        return {"dt": dt, "profile": 2, "v_c": profile.v_c, "t_brake": profile.t_brake, "decel": profile.decel,
                "v_end": profile.v_end}
    if isinstance(profile, TableSpeed):
        n = len(profile.time)
        if n > 64:
            raise ParameterError(f"leader profile table must have at most 64 rows for the Leader FMU, got {n}")
        tt = np.full(64, float(profile.time[-1]) + 1.0) + np.arange(64)
        tv = np.full(64, float(profile.v[-1]))
        tt[:n], tv[:n] = profile.time, profile.v
        return {"dt": dt, "profile": 3, "n_table": n, "table_time": tt, "table_speed": tv,
                "v_c": float(profile.v[0])}
    raise ParameterError(f"leader profile {type(profile).__name__} has no FMU equivalent")
