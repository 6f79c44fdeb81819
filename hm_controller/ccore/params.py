"""The Python parameter objects translated to the C core, one function each.

* :func:`schedule_fields`: an authority schedule (:mod:`hm_controller.schedules`) as the fields of
  ``hmc_schedule_config`` (``fmu_src/core/hmc_core.h``);
* :func:`weight_fields`: a :class:`~hm_controller.params.Weights` as the fields of
  ``hmc_weights``, the terminal weights resolved (``None`` means "equal to the running weight",
  :attr:`Weights.Q_terminal`) and the headway form as its code (:data:`HEADWAY_FORM_CODES`).

Both fill the ctypes ``HmcConfig`` (:func:`hm_controller.ccore.binding.config_struct`) and the
parameter dicts of the ``HMController`` and ``HumanDriver`` FMUs (:func:`controller_params`,
:func:`driver_params`), whose variables carry the same values under the names of
:data:`FMU_SCHEDULE_NAMES`. The FMUs also accept a negative terminal weight for "equal to the
running weight" (their start value); the dicts here always give the resolved value.

Infinite bounds (switched off, as in :class:`~hm_controller.params.Constraints`) become the finite
sentinels :data:`FMU_NO_BOUND` of the FMUs (:func:`fmu_bound`), whose model descriptions carry no
infinite start values; the FMUs map ``|value| >= FMU_NO_BOUND`` back to +-inf, so the C controller
sees exactly the Python bounds.

The schedule kinds :data:`SCHED_CONSTANT` .. :data:`SCHED_GAP_AWARE` are the ``HMC_SCHED_*``
macros of ``hmc_core.h``, read from the header.
"""

from __future__ import annotations

import math

import numpy as np

from ..params import Weights
from ..schedules import (TAKEOVER_TOL, AuthoritySchedule, ConstantAuthority, DirectTakeover, GapAwareAuthority,
                         LinearGradient, StepTakeover)
from ..validation import ParameterError
from .build import FMU_MAX_HORIZON, header_macros

__all__ = ["SCHED_CONSTANT", "SCHED_DIRECT", "SCHED_LINEAR", "SCHED_GAP_AWARE", "FMU_SCHEDULE_NAMES", "HEADWAY_FORM_CODES",
           "DRIVER_KINDS", "FMU_NO_BOUND", "fmu_bound", "schedule_fields", "weight_fields", "schedule_params", "controller_params",
           "driver_params"]

_MACROS = header_macros()
#: ``HMC_SCHED_*`` of ``hmc_core.h``: the schedule kinds of ``hmc_schedule_config.kind``.
SCHED_CONSTANT: int = _MACROS["HMC_SCHED_CONSTANT"]
SCHED_DIRECT: int = _MACROS["HMC_SCHED_DIRECT"]
SCHED_LINEAR: int = _MACROS["HMC_SCHED_LINEAR"]
SCHED_GAP_AWARE: int = _MACROS["HMC_SCHED_GAP_AWARE"]
#: ``HMC_HEADWAY_*`` of ``hmc_core.h``: the code of each ``Weights.headway_form``.
HEADWAY_FORM_CODES = {"predicted": _MACROS["HMC_HEADWAY_PREDICTED"], "frozen": _MACROS["HMC_HEADWAY_FROZEN"]}
#: The ``hmc_weights`` fields of the gap policy: the ``HMController`` FMU has them for the machine
#: only (the human's headway is always 0), the ``HumanDriver`` FMU not at all.
HEADWAY_FIELDS = ("headway", "headway_form")

#: ``HM_NO_BOUND`` of ``fmu_src/common/hm_fmu.h``: an FMU bound with ``|value| >= FMU_NO_BOUND`` is off.
FMU_NO_BOUND = 1e9

#: Width [s] of the ramp that emulates a step of ``alpha_h`` with the linear schedule.
_STEP_RAMP = 1e-13

#: ``hmc_schedule_config`` field -> ``HMController`` variable, where the names differ.
FMU_SCHEDULE_NAMES = {"kind": "schedule", "inner_kind": "schedule_inner", "alpha_h": "alpha_h_const",
                      "start": "ramp_start", "end": "ramp_end"}

#: ``HumanDriver``'s ``kind`` parameter (``fmu_src/HumanDriver/config.h``).
DRIVER_KINDS = {"mpc": 0, "idm": 1}


def fmu_bound(value: float) -> float:
    """A bound for the FMUs: +-inf (no bound) as +-:data:`FMU_NO_BOUND`, finite values unchanged."""
    v = float(value)
    return math.copysign(FMU_NO_BOUND, v) if math.isinf(v) else v


def _base_fields(sched: AuthoritySchedule, where: str) -> dict:
    """Fields of a constant, direct or linear schedule, or of Case 1's step (a tiny ramp)."""
    if isinstance(sched, ConstantAuthority):
        return {"kind": SCHED_CONSTANT, "alpha_h": sched.value}
    if isinstance(sched, DirectTakeover):
        return {"kind": SCHED_DIRECT, "t_takeover": sched.t_takeover}
    if isinstance(sched, LinearGradient):
        return {"kind": SCHED_LINEAR, "t_takeover": sched.t_takeover, "ramp_time": sched.ramp_time,
                "start": sched.start, "end": sched.end}
    if isinstance(sched, StepTakeover):
        # alpha_h = value for t >= t_takeover - 1e-12, else 0: a ramp that ends exactly there
        return {"kind": SCHED_LINEAR, "t_takeover": sched.t_takeover - TAKEOVER_TOL - _STEP_RAMP, "ramp_time": _STEP_RAMP,
                "start": 0.0, "end": sched.value}
    raise ParameterError(f"{where} must be ConstantAuthority, DirectTakeover, LinearGradient or Case 1's "
                         f"StepTakeover for the C core (or GapAwareAuthority around one), got {sched!r}")


def schedule_fields(sched: AuthoritySchedule) -> dict:
    """The ``hmc_schedule_config`` fields of an authority schedule (those its kind uses).

    Parameters
    ----------
    sched : AuthoritySchedule
        ``ConstantAuthority``, ``DirectTakeover``, ``LinearGradient``, Case 1's ``StepTakeover``
        (:mod:`hm_controller.schedules`; a linear ramp of 1e-13 s ending at the step), or a
        ``GapAwareAuthority`` around one of those.

    Returns
    -------
    dict
        Field name -> value: ``kind`` (``SCHED_*``), ``alpha_h`` [-], ``t_takeover`` [s],
        ``ramp_time`` [s], ``start``, ``end`` [-]; for the gap-aware schedule also
        ``inner_kind``, ``cap`` [-], ``gap_threshold`` [m], ``release_time`` [s].

    Raises
    ------
    ParameterError
        For any other schedule (a user-defined one has no C equivalent).
    """
    if isinstance(sched, GapAwareAuthority):
        inner = _base_fields(sched.inner, "the inner schedule of GapAwareAuthority")
        return {**inner, "kind": SCHED_GAP_AWARE, "inner_kind": inner["kind"], "cap": sched.cap,
                "gap_threshold": sched.gap_threshold, "release_time": sched.release_time}
    return _base_fields(sched, "schedule")


def weight_fields(w: Weights) -> dict:
    """The ``hmc_weights`` fields of one player's weights, terminal weights resolved.

    Returns
    -------
    dict
        ``q_v`` [1/(m/s)^2], ``q_g`` [1/m^2], ``r`` [1/(m/s^2)^2], ``gap_ref`` [m],
        ``q_v_terminal``, ``q_g_terminal`` (the diagonal of :attr:`Weights.Q_terminal`),
        ``headway`` [s], ``headway_form`` (``HMC_HEADWAY_*`` code).
    """
    if not isinstance(w, Weights):
        raise ParameterError(f"weights must be a Weights instance, got {type(w).__name__}")
    qK = w.Q_terminal
    return {"q_v": w.q_v, "q_g": w.q_g, "r": w.r, "gap_ref": w.gap_ref, "q_v_terminal": float(qK[0, 0]),
            "q_g_terminal": float(qK[1, 1]), "headway": w.headway,
            "headway_form": HEADWAY_FORM_CODES[w.headway_form]}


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
