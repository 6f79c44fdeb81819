"""The Python parameter objects translated to the C core, one function each.

* :func:`schedule_fields`: an authority schedule (:mod:`hm_controller.core.schedules`) as the fields of
  ``hmc_schedule_config`` (``fmu_src/core/hmc_core.h``);
* :func:`weight_fields`: a :class:`~hm_controller.core.params.Weights` as the fields of
  ``hmc_weights``, the terminal weights resolved (``None`` means "equal to the running weight",
  :attr:`Weights.Q_terminal`) and the headway form as its code (:data:`HEADWAY_FORM_CODES`).

Both fill the ctypes ``HmcConfig`` (:func:`hm_controller.ccore.binding.config_struct`); the FMUs'
parameters carry the same values under the names of :mod:`hm_controller.fmu.parameters`.

The schedule kinds :data:`SCHED_CONSTANT` .. :data:`SCHED_GAP_AWARE` are the ``HMC_SCHED_*``
macros of ``hmc_core.h``, read from the header.
"""

from __future__ import annotations

from ..core.params import Weights
from ..core.schedules import (TAKEOVER_TOL, AuthoritySchedule, ConstantAuthority, DirectTakeover, GapAwareAuthority,
                         LinearGradient, StepTakeover)
from ..validation import ParameterError
from .build import header_macros

__all__ = ["SCHED_CONSTANT", "SCHED_DIRECT", "SCHED_LINEAR", "SCHED_GAP_AWARE", "HEADWAY_FORM_CODES",
           "schedule_fields", "weight_fields"]

_MACROS = header_macros()
#: ``HMC_SCHED_*`` of ``hmc_core.h``: the schedule kinds of ``hmc_schedule_config.kind``.
SCHED_CONSTANT: int = _MACROS["HMC_SCHED_CONSTANT"]
SCHED_DIRECT: int = _MACROS["HMC_SCHED_DIRECT"]
SCHED_LINEAR: int = _MACROS["HMC_SCHED_LINEAR"]
SCHED_GAP_AWARE: int = _MACROS["HMC_SCHED_GAP_AWARE"]
#: ``HMC_HEADWAY_*`` of ``hmc_core.h``: the code of each ``Weights.headway_form``.
HEADWAY_FORM_CODES = {"predicted": _MACROS["HMC_HEADWAY_PREDICTED"], "frozen": _MACROS["HMC_HEADWAY_FROZEN"]}
#: Width [s] of the ramp that emulates a step of ``alpha_h`` with the linear schedule.
_STEP_RAMP = 1e-13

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
        (:mod:`hm_controller.core.schedules`; a linear ramp of 1e-13 s ending at the step), or a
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


