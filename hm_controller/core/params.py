"""Parameter sets of the shared controller, as frozen dataclasses validated on construction.

Conventions follow docs/conventions.md: state ``x = [dv, g]`` with ``dv = v_p - v`` [m/s] and
``g = x_p - x`` [m] (section 1); references ``x_h^ref = [0, g_h^ref]`` and ``x_m^ref = [0, g_m^ref]``
(section 5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .dynamics import PairModel
from ..validation import ParameterError, check_int_range, check_positive, check_range, check_real

__all__ = ["Weights", "Constraints", "ControllerConfig", "NO_CONSTRAINTS", "HUMAN_DEFAULT", "MACHINE_DEFAULT",
           "HEADWAY_FORMS"]


#: Limits of the parameters, checked on construction (before anything is allocated). They are
#: far beyond any physical use; beyond them the numbers overflow or the memory runs out.
#: Largest weight ``q_v``, ``q_g`` (and terminal), ``r`` [-].
MAX_WEIGHT = 1e6
#: Smallest command weight ``r`` [-] (the reaction's gains scale with 1/r).
MIN_R = 1e-6
#: Largest desired gap [m].
MAX_GAP_REF = 1e3
#: Largest time headway ``h`` of the machine's gap policy [s].
MAX_HEADWAY = 100.0
#: The forms of the time-headway gap policy (docs/conventions.md, section 8.3): the reference
#: ``g0 + h v_k`` along the predicted own speed, or ``g0 + h v_1`` with the measured speed held
#: over the horizon.
HEADWAY_FORMS = ("predicted", "frozen")
#: Largest control interval [s].
MAX_DT = 10.0
#: Largest horizon ``K`` of the Python controller (the C core's is ``HMC_MAX_HORIZON``).
MAX_HORIZON = 1000


@dataclass(frozen=True)
class Weights:
    """Quadratic weights and gap reference of one player's objective.

    Eqs. (15)-(16) for the human, (38)-(39) for the machine.

    Parameters
    ----------
    q_v : float
        Weight on the speed difference ``dv`` [1/(m/s)^2], in [0, :data:`MAX_WEIGHT`].
    q_g : float
        Weight on the gap error ``g - gap_ref`` [1/m^2], in [0, :data:`MAX_WEIGHT`].
    r : float
        Weight on the player's own acceleration command [1/(m/s^2)^2], in
        [:data:`MIN_R`, :data:`MAX_WEIGHT`].
    gap_ref : float
        Desired gap [m], in [0, :data:`MAX_GAP_REF`]; with a time headway ``h > 0`` the standstill
        gap ``g0`` of the reference ``g0 + h v``.
    q_v_terminal, q_g_terminal : float or None
        Terminal weights of ``x_K``; ``None`` means equal to the running weight.
    headway : float
        Time headway ``h`` [s] of the gap policy, in [0, :data:`MAX_HEADWAY`]: the gap error is
        ``g_k - gap_ref - h v_k`` (docs/conventions.md, sections 8.3 and 9). ``0`` (the default) is the
        paper's constant spacing. Only the machine's objective may have ``h > 0``
        (:class:`ControllerConfig`).
    headway_form : str
        ``"predicted"`` (default: ``v_k`` is the predicted own speed, linear in the machine's
        plan) or ``"frozen"`` (``v_k = v_1``, the measured speed held over the horizon); one of
        :data:`HEADWAY_FORMS`. Irrelevant when ``headway == 0``.
    name : str
        Name used in error messages (``"human"`` or ``"machine"``).
    """

    q_v: float
    q_g: float
    r: float
    gap_ref: float
    q_v_terminal: float | None = None
    q_g_terminal: float | None = None
    headway: float = 0.0
    headway_form: str = "predicted"
    name: str = "weights"

    def __post_init__(self):
        n = self.name
        object.__setattr__(self, "q_v", check_range(f"{n}.q_v", self.q_v, 0.0, MAX_WEIGHT))
        object.__setattr__(self, "q_g", check_range(f"{n}.q_g", self.q_g, 0.0, MAX_WEIGHT))
        object.__setattr__(self, "r", check_range(f"{n}.r", self.r, MIN_R, MAX_WEIGHT))
        object.__setattr__(self, "gap_ref", check_range(f"{n}.gap_ref", self.gap_ref, 0.0, MAX_GAP_REF))
        for key in ("q_v_terminal", "q_g_terminal"):
            val = getattr(self, key)
            if val is not None:
                object.__setattr__(self, key, check_range(f"{n}.{key}", val, 0.0, MAX_WEIGHT))
        object.__setattr__(self, "headway", check_range(f"{n}.headway", self.headway, 0.0, MAX_HEADWAY))
        if self.headway_form not in HEADWAY_FORMS:
            raise ParameterError(f"{n}.headway_form must be one of {', '.join(HEADWAY_FORMS)}, "
                                 f"got {self.headway_form!r}")
        # the weight matrices, built once and read-only (weights are shared by cached condensations)
        qv = self.q_v if self.q_v_terminal is None else self.q_v_terminal
        qg = self.q_g if self.q_g_terminal is None else self.q_g_terminal
        for key, diag in (("_Q", (self.q_v, self.q_g)), ("_Q_terminal", (qv, qg))):
            arr = np.diag(diag)
            arr.flags.writeable = False
            object.__setattr__(self, key, arr)

    @property
    def has_headway(self) -> bool:
        """True for a time-headway gap policy (``headway > 0``), False for constant spacing."""
        return self.headway > 0.0

    def gap_reference(self, speed: float) -> float:
        """The gap reference ``gap_ref + headway * speed`` [m] at an own speed [m/s]."""
        return self.gap_ref + self.headway * speed

    @property
    def Q(self) -> np.ndarray:
        """Running state weight ``diag(q_v, q_g)`` (read-only)."""
        return self._Q

    @property
    def Q_terminal(self) -> np.ndarray:
        """Terminal state weight ``diag(q_v^K, q_g^K)`` (read-only)."""
        return self._Q_terminal

    def with_gap_ref(self, gap_ref: float) -> "Weights":
        """Return a copy with another gap reference [m]."""
        from dataclasses import replace
        return replace(self, gap_ref=gap_ref)

    @classmethod
    def from_dict(cls, data: dict, name: str) -> "Weights":
        """Build from a mapping with keys ``q_v, q_g, r, gap_ref`` (+ optional terminals, ``headway``,
        ``headway_form``)."""
        if not isinstance(data, dict):
            raise ParameterError(f"{name} must be an object with q_v, q_g, r, gap_ref, got {data!r}")
        allowed = {"q_v", "q_g", "r", "gap_ref", "q_v_terminal", "q_g_terminal", "headway", "headway_form"}
        unknown = set(data) - allowed
        if unknown:
            raise ParameterError(f"{name} has unknown keys {sorted(unknown)}; allowed {sorted(allowed)}")
        missing = {"q_v", "q_g", "r", "gap_ref"} - set(data)
        if missing:
            raise ParameterError(f"{name} is missing keys {sorted(missing)}")
        return cls(name=name, **data)


#: The bounds of :class:`Constraints`, and those of them that are lower bounds (``-inf``: no
#: bound; the others are upper bounds, ``inf``: no bound).
_BOUNDS = ("u_min", "u_max", "a_min", "a_max", "gap_min", "v_min", "v_max")
_LOWER_BOUNDS = ("u_min", "a_min", "gap_min", "v_min")


@dataclass(frozen=True)
class Constraints:
    """Inequality constraints (36)-(37) of the machine's GMPC, made explicit.

    A bound is switched off by its infinity: ``-inf`` for a lower bound (``u_min``, ``a_min``,
    ``gap_min``, ``v_min``), ``inf`` for an upper bound (``u_max``, ``a_max``, ``v_max``). The
    wrong-signed infinities (a lower bound of ``inf``, an upper bound of ``-inf``: no value could
    meet them) and NaN are a :class:`~hm_controller.validation.ParameterError`, as in the C core's
    ``hmc_config_check``.

    Parameters
    ----------
    u_min, u_max : float
        Bounds on the machine command ``u_m`` [m/s^2] (Eq. (37)).
    a_min, a_max : float
        Bounds on the fused acceleration ``alpha_h u_h + alpha_m u_m`` [m/s^2], with ``u_h`` the
        predicted human reaction (Theorem 1).
    gap_min : float
        Minimum predicted gap [m] on ``x_2 .. x_K`` (Eq. (36)).
    v_min, v_max : float
        Bounds on the predicted own speed [m/s] on ``x_2 .. x_K`` (Eq. (36)).
    soft_penalty : float
        Exact-penalty weight [1/m] of the slack used when the state constraints are infeasible.
    """

    u_min: float = -math.inf
    u_max: float = math.inf
    a_min: float = -math.inf
    a_max: float = math.inf
    gap_min: float = -math.inf
    v_min: float = -math.inf
    v_max: float = math.inf
    soft_penalty: float = 1.0e4

    def __post_init__(self):
        for key in _BOUNDS:
            object.__setattr__(self, key, check_real(f"constraints.{key}", getattr(self, key)))
        for key in _BOUNDS:
            lower = key in _LOWER_BOUNDS
            if getattr(self, key) == (math.inf if lower else -math.inf):
                bound, got, off = ("< inf", "inf", "-inf") if lower else ("> -inf", "-inf", "inf")
                raise ParameterError(f"constraints.{key} must be {bound}, got {got} ({off} switches the bound off)")
        for lo, hi in (("u_min", "u_max"), ("a_min", "a_max"), ("v_min", "v_max")):
            if getattr(self, lo) > getattr(self, hi):
                raise ParameterError(
                    f"constraints.{lo} must be <= constraints.{hi}, got {getattr(self, lo)} > {getattr(self, hi)}")
        if self.u_min > 0 or self.u_max < 0:
            raise ParameterError(f"constraints.[u_min, u_max] must contain 0, got [{self.u_min}, {self.u_max}]")
        if self.a_min > 0 or self.a_max < 0:
            raise ParameterError(f"constraints.[a_min, a_max] must contain 0, got [{self.a_min}, {self.a_max}]")
        object.__setattr__(self, "soft_penalty", check_positive("constraints.soft_penalty", self.soft_penalty))

    @property
    def any_state(self) -> bool:
        """True if a gap or speed bound is set."""
        return (math.isfinite(self.gap_min) or math.isfinite(self.v_min)
                or math.isfinite(self.v_max))

    @property
    def any(self) -> bool:
        """True if any bound is finite."""
        return self.any_state or any(math.isfinite(getattr(self, k))
                                     for k in ("u_min", "u_max", "a_min", "a_max"))

    @classmethod
    def from_dict(cls, data: dict | None) -> "Constraints":
        """Build from a mapping; absent keys and ``null`` mean no bound (infinities as in the class)."""
        if data is None:
            return cls()
        if not isinstance(data, dict):
            raise ParameterError(f"constraints must be an object, got {data!r}")
        allowed = {"u_min", "u_max", "a_min", "a_max", "gap_min", "v_min", "v_max", "soft_penalty"}
        unknown = set(data) - allowed
        if unknown:
            raise ParameterError(f"constraints has unknown keys {sorted(unknown)}; allowed {sorted(allowed)}")
        vals = {k: (math.inf if v is None and k.endswith("max") else -math.inf if v is None else v)
                for k, v in data.items()}
        return cls(**vals)


NO_CONSTRAINTS = Constraints()

#: Default weights (the ``paper`` preset overrides them; see hm_controller.studies.presets).
HUMAN_DEFAULT = Weights(q_v=1.0, q_g=0.1, r=1.0, gap_ref=20.0, name="human")
MACHINE_DEFAULT = Weights(q_v=1.0, q_g=0.01, r=1.0, gap_ref=20.0, name="machine")


@dataclass(frozen=True)
class ControllerConfig:
    """Configuration of one shared controller.

    Parameters
    ----------
    dt : float
        Control interval [s], in (0, :data:`MAX_DT`].
    horizon : int
        ``K`` (number of predicted states), in [2, :data:`MAX_HORIZON`].
    human, machine : Weights
        Objectives of the human model (Theorem 1) and of the machine (Eq. (34)). Only the
        machine may have a time headway (``human.headway`` must be 0: Theorem 1 is the
        paper's constant-spacing reaction).
    constraints : Constraints
        Bounds of the machine QP.
    """

    dt: float = 0.1
    horizon: int = 30
    human: Weights = HUMAN_DEFAULT
    machine: Weights = MACHINE_DEFAULT
    constraints: Constraints = NO_CONSTRAINTS

    def __post_init__(self):
        object.__setattr__(self, "dt", check_range("dt", self.dt, 0.0, MAX_DT, lo_open=True))
        object.__setattr__(self, "horizon", check_int_range("horizon", self.horizon, 2, MAX_HORIZON))
        for nm in ("human", "machine"):
            if not isinstance(getattr(self, nm), Weights):
                raise ParameterError(f"{nm} must be a Weights instance, got {type(getattr(self, nm)).__name__}")
        if self.human.has_headway:
            raise ParameterError(f"human.headway must be 0 (Theorem 1 models a constant-spacing driver), "
                                 f"got {self.human.headway}")
        if not isinstance(self.constraints, Constraints):
            raise ParameterError(f"constraints must be a Constraints instance, got {type(self.constraints).__name__}")

    @property
    def model(self) -> PairModel:
        """The discretised pair model (Eq. (12))."""
        return PairModel(self.dt)
