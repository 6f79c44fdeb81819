"""The shared controller's step API: Theorem 1 + Theorem 2 + constraints + fusion (Eq. (6)).

:class:`SharedController` is what the platoon simulator and the FMU wrapper use. At each control
step it

1. asks the authority schedule for ``alpha_{h,1..K-1}`` over the horizon,
2. builds (or reuses, while ``alpha`` is unchanged) the human reaction function (Theorem 1) and the
   condensed, constrained GMPC (Theorem 2 with Eqs. (36)-(37) enforced),
3. solves the machine QP for the measured state and the predecessor's previewed plan,
4. fuses the driver's actual command with the machine's first command (Eq. (6)), and
5. returns the plan to broadcast: the predicted fused accelerations ``u_1 .. u_{K-1}``.
"""

from __future__ import annotations

import logging
from collections import OrderedDict
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .dynamics import fuse
from .gmpc import CondensedGMPC, param_vector
from .human import alpha_sequence
from .params import ControllerConfig
from .qp import ConstrainedGMPC, QPResult
from .step_result import StepResult
from .schedules import AuthoritySchedule, ConstantAuthority
from ..validation import ParameterError, check_array, check_finite, check_int_range, check_range

__all__ = ["ControllerConfig", "StepResult", "SharedController", "BACKENDS", "Backend", "register_backend", "shift_plan", "condensed_cached",
           "solve_gmpc"]

log = logging.getLogger(__name__)

#: Number of condensed QPs kept in the process-wide cache (shared by all controllers).
CACHE_SIZE = 64


_CACHE: "OrderedDict[tuple, CondensedGMPC]" = OrderedDict()


def condensed_cached(cfg: ControllerConfig, alpha: np.ndarray) -> CondensedGMPC:
    """The condensed GMPC for ``alpha``, from a process-wide LRU cache keyed by config and alpha."""
    key = (cfg.dt, cfg.horizon, cfg.human, cfg.machine, np.asarray(alpha, float).tobytes())
    hit = _CACHE.get(key)
    if hit is not None:
        _CACHE.move_to_end(key)
        return hit
    cond = CondensedGMPC.build(cfg.model, alpha, cfg.human, cfg.machine, cfg.horizon)
    _CACHE[key] = cond
    if len(_CACHE) > CACHE_SIZE:
        _CACHE.popitem(last=False)
    return cond


def shift_plan(plan, age: int, n: int) -> np.ndarray | None:
    """Align a received plan with the current step (docs/conventions.md, section 6).

    A plan ``[a_1 .. a_m]`` computed ``age`` steps ago is shifted by ``age`` steps and padded to
    length ``n`` by holding its last value.

    Parameters
    ----------
    plan : array_like (m,) or None
        Predecessor's broadcast plan [m/s^2], finite, ``m >= 1`` (``None``: no plan).
    age : int
        Steps since the plan was computed, >= 0.
    n : int
        Required length ``K - 1``, >= 1.

    Raises
    ------
    ParameterError
        For a plan that is not a non-empty 1-D array of finite values, a negative age, or
        ``n < 1``.
    """
    if plan is None:
        return None
    plan = np.asarray(plan, dtype=float)
    if plan.ndim != 1 or plan.size == 0 or not np.all(np.isfinite(plan)):
        raise ParameterError(f"plan must be a non-empty 1-D array of finite accelerations [m/s^2], got "
                             f"shape {plan.shape}" + ("" if np.all(np.isfinite(plan)) else " with non-finite values"))
    age = check_int_range("age", age, 0)
    n = check_int_range("n", n, 1)
    out = np.empty(n)
    tail = plan[age:age + n]
    out[:tail.size] = tail
    out[tail.size:] = tail[-1] if tail.size else plan[-1]
    return out


def _expand(cond: CondensedGMPC, qp: QPResult, p: np.ndarray):
    """Predicted human commands, fused plan and states along the machine sequence."""
    if qp.predictions is not None:
        return qp.predictions
    U = qp.U_m
    return (cond.human_commands(U, p), cond.fused(U, p), cond.states(U, p))


def solve_gmpc(cfg: ControllerConfig, alpha_h, state, preview=None, speed: float = 0.0):
    """Solve one machine QP from scratch (no warm start): the ``hmcacc solve`` core.

    Returns
    -------
    (QPResult, U_h, plan, X)
        Machine result, predicted human commands, predicted fused plan [m/s^2] and states.
    """
    alpha = alpha_sequence(alpha_h, cfg.horizon)
    p = param_vector(cfg.horizon, state, cfg.human.gap_ref, cfg.machine.gap_ref, preview, speed)
    cond = condensed_cached(cfg, alpha)
    qp = ConstrainedGMPC(cond, cfg.constraints).solve(p)
    return (qp, *_expand(cond, qp, p))


#: Backends of :class:`SharedController`: the C core (``fmu_src/core``, registered by
#: :mod:`hm_controller.ccore`) and the Python modules (:mod:`.gmpc`, :mod:`.qp`).
BACKENDS = ("c", "python")


@dataclass(frozen=True)
class Backend:
    """A compiled implementation of steps 2-4 of :meth:`SharedController.step`, registered by name.

    The core package knows no compiled code: a bridge (the C core's, :mod:`hm_controller.ccore`)
    registers itself with :func:`register_backend`.

    Parameters
    ----------
    name : str
        One of :data:`BACKENDS` other than ``"python"``.
    unavailable : callable () -> str or None
        Why the backend cannot run on this machine (no compiler, the library does not load), or
        ``None``.
    create : callable (ControllerConfig) -> object
        A new controller core for a configuration, with ``step_alpha(t, speed, pred_speed, gap,
        u_driver, preview, alpha) -> StepResult`` and ``reset()``; raises
        :class:`~hm_controller.validation.ParameterError` for a configuration it refuses (a
        horizon beyond its limit, say), naming the parameter.
    """

    name: str
    unavailable: Callable[[], "str | None"]
    create: Callable[[ControllerConfig], object]


_COMPILED: dict[str, Backend] = {}


def register_backend(backend: Backend) -> None:
    """Make a compiled backend available to :class:`SharedController` (``backend=name``)."""
    if not isinstance(backend, Backend) or backend.name not in BACKENDS or backend.name == "python":
        raise ParameterError(f"backend must be a Backend named one of {', '.join(b for b in BACKENDS if b != 'python')}, "
                             f"got {backend!r}")
    _COMPILED[backend.name] = backend


_fallback_noticed = False


def _c_core(config: ControllerConfig, backend: str | None):
    """The C core of a controller (``None``: run the Python backend); see :class:`SharedController`."""
    global _fallback_noticed
    if backend not in (None, *BACKENDS):
        raise ParameterError(f"backend must be one of {', '.join(BACKENDS)} or None, got {backend!r}")
    if backend == "python":
        return None
    compiled = _COMPILED.get("c")
    why = "no C backend is registered" if compiled is None else compiled.unavailable()
    if why is None:
        try:
            return compiled.create(config)
        except ParameterError as err:
            if backend == "c":
                raise
            why = f"the C core refuses the configuration: {err}"
    if backend == "c":
        raise ParameterError(f"backend 'c' is unavailable here ({why}); use backend='python'")
    if not _fallback_noticed:
        _fallback_noticed = True
        log.warning("SharedController runs the Python backend (%s); this notice is given once", why)
    return None


#: Ranges of the measured inputs of :meth:`SharedController.step` (checked before either
#: backend runs, so both refuse the same inputs): far beyond road traffic, within which the
#: QP's numbers stay finite. Time [s], speeds [m/s], gap [m], accelerations [m/s^2].
MAX_TIME = 1e9
MAX_SPEED = 150.0
MAX_GAP = 1e4
MAX_ACCEL = 100.0


class SharedController:
    """Human-machine shared controller of one CAV (Section II).

    Parameters
    ----------
    config : ControllerConfig
        Weights, horizon, interval and constraints.
    schedule : AuthoritySchedule, optional
        Authority schedule; default a constant ``alpha_h = 0``.
    backend : {"c", "python"} or None
        Where steps 2-4 of the module docstring run: ``"c"`` the C core (``fmu_src/core``, via
        :class:`hm_controller.ccore.binding.CController`), ``"python"`` :mod:`.gmpc` and
        :mod:`.qp`. ``None`` (default): ``"c"`` if the core builds and loads and ``K`` is within
        its ``HMC_MAX_HORIZON``, else ``"python"`` (with one logged warning per process). Both
        give the same results (to rounding, ``tests/test_ccore_backend.py``); the schedule is
        always the Python object, which gives the C core its authority sequence.

    Raises
    ------
    ParameterError
        For ``backend="c"`` where the C core cannot run (no compiler, ``K`` too large).
    """

    def __init__(self, config: ControllerConfig, schedule: AuthoritySchedule | None = None,
                 backend: str | None = None):
        if not isinstance(config, ControllerConfig):
            raise ParameterError(f"config must be a ControllerConfig, got {type(config).__name__}")
        self.config = config
        self.schedule = ConstantAuthority(0.0) if schedule is None else schedule
        if not isinstance(self.schedule, AuthoritySchedule):
            raise ParameterError(f"schedule must be an AuthoritySchedule, got {type(schedule).__name__}")
        self.n = config.horizon - 1
        self._core = _c_core(config, backend)
        #: The backend in use, ``"c"`` or ``"python"``.
        self.backend = "python" if self._core is None else "c"
        self._solver: ConstrainedGMPC | None = None
        self._alpha_key: bytes | None = None
        self.last: StepResult | None = None

    def reset(self) -> None:
        """Forget the warm start and the schedule's state."""
        self._solver = None
        self._alpha_key = None
        self.last = None
        if self._core is not None:
            self._core.reset()
        self.schedule.reset()

    def set_human(self, human) -> None:
        """Replace the machine's belief about its driver (the ``human`` weights of Theorem 1).

        The condensation depends on the belief, so the next step builds (or finds in
        :func:`condensed_cached`, whose key holds the weights) the QP for the new weights; the
        warm start is dropped. The C core holds the weights in its configuration: it is rebuilt
        with the new one (docs/identification.md, section 3). The schedule keeps its state.

        Parameters
        ----------
        human : Weights
            The new belief.
        """
        from dataclasses import replace
        cfg = replace(self.config, human=human)          # validated by ControllerConfig
        self.config = cfg
        self._solver = None
        self._alpha_key = None
        if self._core is not None:
            self._core = _COMPILED["c"].create(cfg)

    def solver_for(self, alpha: np.ndarray) -> ConstrainedGMPC:
        """The constrained solver for ``alpha``; reused (warm) while ``alpha`` is unchanged (Python backend)."""
        key = alpha.tobytes()
        if self._solver is None or key != self._alpha_key:
            warm = self._solver.shifted_sense() if self._solver is not None else None
            self._solver = ConstrainedGMPC(condensed_cached(self.config, alpha), self.config.constraints, warm)
            self._alpha_key = key
        return self._solver

    def step(self, t: float, speed: float, pred_speed: float, gap: float, u_driver: float | None = None,
             preview=None) -> StepResult:
        """One control step.

        Parameters
        ----------
        t : float
            Time [s], ``|t| <=`` :data:`MAX_TIME`.
        speed, pred_speed : float
            Own and predecessor speeds [m/s], ``|v| <=`` :data:`MAX_SPEED`.
        gap : float
            Gap to the predecessor [m], ``|gap| <=`` :data:`MAX_GAP`.
        u_driver : float or None
            Driver's current command [m/s^2], ``|u| <=`` :data:`MAX_ACCEL`; ``None`` uses the
            predicted reaction ``u_{h,1}``.
        preview : array_like (K-1,) or None
            Predecessor's plan aligned with this step (see :func:`shift_plan`) [m/s^2], each
            ``|a| <=`` :data:`MAX_ACCEL`.

        Returns
        -------
        StepResult
        """
        cfg = self.config
        t = check_range("t", t, -MAX_TIME, MAX_TIME)
        v = check_range("speed", speed, -MAX_SPEED, MAX_SPEED)
        vp = check_range("pred_speed", pred_speed, -MAX_SPEED, MAX_SPEED)
        g = check_range("gap", gap, -MAX_GAP, MAX_GAP)
        if u_driver is not None:
            u_driver = check_range("u_driver", u_driver, -MAX_ACCEL, MAX_ACCEL)
        if preview is not None:
            preview = check_array("preview", preview, self.n, lo=-MAX_ACCEL, hi=MAX_ACCEL)
        self.schedule.update(t, g)
        alpha = self.schedule.horizon(t, cfg.dt, self.n)
        if self._core is not None:
            self.last = self._core.step_alpha(t, v, vp, g, u_driver, preview, alpha)
            return self.last
        p = param_vector(cfg.horizon, (vp - v, g), cfg.human.gap_ref, cfg.machine.gap_ref, preview, v)
        solver = self.solver_for(alpha)
        qp = solver.solve(p)
        U_h, plan, X = _expand(solver.cond, qp, p)
        u_m = float(qp.U_m[0])
        u_hp = float(U_h[0])
        ud = u_hp if u_driver is None else check_finite("u_driver", u_driver)
        a = float(alpha[0])
        res = StepResult(u_m=u_m, u_h_pred=u_hp, u_driver=ud, u=fuse(ud, u_m, a), alpha_h=a,
                         plan=plan, machine_plan=qp.U_m, human_plan=U_h, states=X, status=qp.status,
                         active=qp.active, violated=qp.violated, alphas=alpha)
        self.last = res
        return res
