"""ctypes binding of the C core of the shared controller (``fmu_src/core``).

Two layers, as in FMPy: a literal mirror of ``hmc_core.h`` (``HmcConfig``, ``HmcResult``, the
function prototypes in :func:`load_library`) and a Pythonic layer (:class:`CController`,
:func:`human_rollout`, :func:`human_first_command`) that takes the Python objects of
:mod:`hm_controller` and raises :class:`~hm_controller.validation.ParameterError` with the C
core's message on bad input. :class:`CController` is also the ``"c"`` backend of
:class:`hm_controller.core.controller.SharedController` (:meth:`CController.step_alpha`).

The library is compiled on first use by :func:`hm_controller.ccore.build.build_core_library`
(the project's flags, a cache named by a hash of sources and flags); the structures are laid
out for ``HMC_MAX_HORIZON`` as read from ``hmc_core.h``
(:data:`~hm_controller.ccore.build.MAX_HORIZON`), and :func:`load_library` checks that the
library was built with it (``hmc_max_horizon()``).
"""

from __future__ import annotations

import ctypes as ct
import logging
import math
import weakref
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from ..core.params import Constraints, ControllerConfig, Weights
from ..core.qp import STATUS_FALLBACK, STATUS_OPTIMAL, STATUS_SOFTENED, STATUS_UNENFORCEABLE
from ..core.schedules import AuthoritySchedule, ConstantAuthority
from ..core.step_result import StepResult
from ..validation import ParameterError, check_array, check_finite
from .build import MAX_HORIZON, BuildError, build_core_library, header_macros
from .params import schedule_fields, weight_fields

__all__ = ["MAX_HORIZON", "load_library", "CController", "CStepResult", "CoreError",
           "human_rollout", "human_first_command", "config_struct", "check_config", "STATUS_NAMES",
           "core_unavailable"]

log = logging.getLogger(__name__)

MAX_N = MAX_HORIZON - 1

_MACROS = header_macros()
#: hmc_result.status (``HMC_STATUS_*``) -> the names of hm_controller.core.qp.
STATUS_NAMES = {_MACROS["HMC_STATUS_OPTIMAL"]: STATUS_OPTIMAL, _MACROS["HMC_STATUS_SOFTENED"]: STATUS_SOFTENED,
                _MACROS["HMC_STATUS_FALLBACK"]: STATUS_FALLBACK,
                _MACROS["HMC_STATUS_UNENFORCEABLE"]: STATUS_UNENFORCEABLE}
_SOFTENED = _MACROS["HMC_STATUS_SOFTENED"]
_ERR_NAMES = {_MACROS[k]: k for k in ("HMC_ERR_PARAM", "HMC_ERR_INPUT", "HMC_ERR_NUMERIC", "HMC_ERR_STATE")}
_BAD_INPUT = (_MACROS["HMC_ERR_PARAM"], _MACROS["HMC_ERR_INPUT"])
MSG_LEN = _MACROS["HMC_MSG_LEN"]
_NAME_LEN = 32


class CoreError(RuntimeError):
    """The C core reported a numerical or state error (not a bad parameter)."""


# --- literal mirror of hmc_core.h ---------------------------------------------------------------
class HmcWeights(ct.Structure):
    """``hmc_weights``."""
    _fields_ = [("q_v", ct.c_double), ("q_g", ct.c_double), ("r", ct.c_double),
                ("gap_ref", ct.c_double), ("q_v_terminal", ct.c_double), ("q_g_terminal", ct.c_double),
                ("headway", ct.c_double), ("headway_form", ct.c_int)]


class HmcConstraints(ct.Structure):
    """``hmc_constraints``."""
    _fields_ = [(k, ct.c_double) for k in ("u_min", "u_max", "a_min", "a_max", "gap_min", "v_min",
                                            "v_max", "soft_penalty")]


class HmcScheduleConfig(ct.Structure):
    """``hmc_schedule_config``."""
    _fields_ = [("kind", ct.c_int), ("inner_kind", ct.c_int)] + [
        (k, ct.c_double) for k in ("alpha_h", "t_takeover", "ramp_time", "start", "end", "cap",
                                   "gap_threshold", "release_time")]


class HmcConfig(ct.Structure):
    """``hmc_config``."""
    _fields_ = [("dt", ct.c_double), ("horizon", ct.c_int), ("human", HmcWeights),
                ("machine", HmcWeights), ("cons", HmcConstraints), ("schedule", HmcScheduleConfig),
                ("qp_max_iter", ct.c_int)]


class HmcResult(ct.Structure):
    """``hmc_result``."""
    _fields_ = [("n", ct.c_int), ("u_m", ct.c_double), ("u_h_pred", ct.c_double),
                ("u_driver", ct.c_double), ("u", ct.c_double), ("alpha_h", ct.c_double),
                ("plan", ct.c_double * MAX_N), ("machine_plan", ct.c_double * MAX_N),
                ("human_plan", ct.c_double * MAX_N), ("alphas", ct.c_double * MAX_N),
                ("states_dv", ct.c_double * MAX_HORIZON), ("states_gap", ct.c_double * MAX_HORIZON),
                ("status", ct.c_int), ("n_active", ct.c_int), ("n_violated", ct.c_int),
                ("iterations", ct.c_int), ("slack_a", ct.c_double), ("slack_gap", ct.c_double),
                ("slack_v", ct.c_double)]


def _declare(lib: ct.CDLL) -> ct.CDLL:
    """Declare the prototypes of ``hmc_core.h`` on a loaded library."""
    D, I, P = ct.c_double, ct.c_int, ct.POINTER
    dp, cp, sz = P(D), ct.c_char_p, ct.c_size_t
    lib.hmc_max_horizon.restype = I
    lib.hmc_controller_size.restype = sz
    lib.hmc_config_default.argtypes = [P(HmcConfig)]
    lib.hmc_config_check.argtypes = [P(HmcConfig), cp, sz]
    lib.hmc_controller_create.argtypes = [P(HmcConfig), cp, sz]
    lib.hmc_controller_create.restype = ct.c_void_p
    lib.hmc_controller_destroy.argtypes = [ct.c_void_p]
    lib.hmc_controller_reset.argtypes = [ct.c_void_p]
    lib.hmc_controller_copy.argtypes = [ct.c_void_p, ct.c_void_p]
    lib.hmc_step.argtypes = [ct.c_void_p, D, D, D, D, D, I, dp, P(HmcResult)]
    lib.hmc_step_alpha.argtypes = [ct.c_void_p, D, D, D, D, D, I, dp, dp, P(HmcResult)]
    lib.hmc_last_error.argtypes = [ct.c_void_p]
    lib.hmc_last_error.restype = cp
    lib.hmc_active_count.argtypes = [ct.c_void_p]
    lib.hmc_active_name.argtypes = [ct.c_void_p, I, cp, sz]
    lib.hmc_violated_count.argtypes = [ct.c_void_p]
    lib.hmc_violated_name.argtypes = [ct.c_void_p, I, cp, sz]
    lib.hmc_human_rollout.argtypes = [D, I, P(HmcWeights), dp, D, D, dp, D, dp, dp, dp, cp, sz]
    lib.hmc_human_first_command.argtypes = [D, I, P(HmcWeights), dp, D, D, dp, D, dp, cp, sz]
    return lib


@lru_cache(maxsize=None)
def load_library(path: str | None = None) -> ct.CDLL:
    """Load (building if needed) the core and declare its prototypes.

    Raises
    ------
    BuildError
        If there is no compiler or the compilation fails.
    CoreError
        If the library was built with another ``HMC_MAX_HORIZON`` than the header's.
    """
    lib = _declare(ct.CDLL(str(path or build_core_library())))
    if lib.hmc_max_horizon() != MAX_HORIZON:
        raise CoreError(f"C core built with HMC_MAX_HORIZON={lib.hmc_max_horizon()}, hmc_core.h says {MAX_HORIZON}")
    return lib


@lru_cache(maxsize=None)
def core_unavailable() -> str | None:
    """Why the C core cannot be used in this process (``None`` if it builds and loads).

    Tried once per process; the reason is e.g. a missing compiler or a failed build.
    """
    try:
        load_library()
    except (BuildError, CoreError, OSError) as err:
        return f"{type(err).__name__}: {str(err).splitlines()[0]}"
    return None


# --- Pythonic layer -------------------------------------------------------------------------------
def _raise(rc: int, msg: str, where: str):
    if rc in _BAD_INPUT:
        raise ParameterError(msg)
    raise CoreError(f"{where}: {_ERR_NAMES.get(rc, rc)}: {msg}")


def config_struct(config: ControllerConfig, schedule: AuthoritySchedule | None = None) -> HmcConfig:
    """The ``hmc_config`` of a Python configuration and schedule (default constant ``alpha_h = 0``).

    Weights and schedule are translated by :func:`hm_controller.ccore.params.weight_fields` and
    :func:`~hm_controller.ccore.params.schedule_fields`.
    """
    if not isinstance(config, ControllerConfig):
        raise ParameterError(f"config must be a ControllerConfig, got {type(config).__name__}")
    cfg = HmcConfig()
    load_library().hmc_config_default(ct.byref(cfg))
    cfg.dt, cfg.horizon = config.dt, config.horizon
    cfg.human, cfg.machine = HmcWeights(**weight_fields(config.human)), HmcWeights(**weight_fields(config.machine))
    c: Constraints = config.constraints
    cfg.cons = HmcConstraints(c.u_min, c.u_max, c.a_min, c.a_max, c.gap_min, c.v_min, c.v_max, c.soft_penalty)
    for key, value in schedule_fields(ConstantAuthority(0.0) if schedule is None else schedule).items():
        setattr(cfg.schedule, key, value)
    return cfg


def check_config(cfg: HmcConfig) -> None:
    """Run ``hmc_config_check``; raise :class:`ParameterError` with its message."""
    buf = ct.create_string_buffer(MSG_LEN)
    rc = load_library().hmc_config_check(ct.byref(cfg), buf, MSG_LEN)
    if rc:
        _raise(rc, buf.value.decode(), "hmc_config_check")


@dataclass(frozen=True)
class CStepResult(StepResult):
    """One step of the C controller: :class:`~hm_controller.core.step_result.StepResult` plus the
    QP's iteration count and, when softened, the slack of each constraint kind
    (``{"a": m/s^2, "gap": m, "v": m/s}``)."""

    iterations: int = 0
    slacks: dict = field(default_factory=dict)


def _dptr(a: np.ndarray):
    return a.ctypes.data_as(ct.POINTER(ct.c_double))


def _vector(name: str, value, n: int) -> np.ndarray:
    """``value`` as a contiguous float vector of length ``n`` (finiteness is the caller's check)."""
    arr = np.ascontiguousarray(np.asarray(value, dtype=float).reshape(-1))
    if arr.size != n:
        raise ParameterError(f"{name} must have length {n}, got length {arr.size}")
    return arr


_F64 = np.dtype(np.float64)


class CController:
    """The shared controller of :mod:`hm_controller.core.controller` running in the C core.

    Parameters
    ----------
    config : ControllerConfig
        Weights, horizon ``K`` (<= :data:`MAX_HORIZON`), interval [s] and constraints.
    schedule : AuthoritySchedule, optional
        The schedule of :meth:`step` (run by the C core): see
        :func:`hm_controller.ccore.params.schedule_fields`. :meth:`step_alpha` takes the
        authority sequence instead.
    qp_max_iter : int
        Active-set iteration limit per QP (0: the default; small values force the softened and
        fallback paths).
    """

    def __init__(self, config: ControllerConfig, schedule: AuthoritySchedule | None = None, *,
                 qp_max_iter: int = 0):
        self._lib = lib = load_library()
        self.config = config
        self.n = n = config.horizon - 1
        self._cfg = config_struct(config, schedule)
        self._cfg.qp_max_iter = int(qp_max_iter)
        buf = ct.create_string_buffer(MSG_LEN)
        ptr = lib.hmc_controller_create(ct.byref(self._cfg), buf, MSG_LEN)
        if not ptr:
            raise ParameterError(buf.value.decode())
        self._ptr = ptr
        self._finalizer = weakref.finalize(self, lib.hmc_controller_destroy, ptr)
        self._res = res = HmcResult()
        self._res_ref = ct.byref(res)
        self._step_fn = lib.hmc_step_alpha
        # input buffers with their pointers made once (ctypes' data_as costs microseconds)
        self._pv, self._av = np.empty(n), np.empty(n)
        self._pv_ptr, self._av_ptr = _dptr(self._pv), _dptr(self._av)
        self._name_buf = ct.create_string_buffer(_NAME_LEN)
        # one view of the result's arrays (plan .. states_gap are consecutive doubles)
        first, last = HmcResult.plan.offset, HmcResult.states_gap.offset + HmcResult.states_gap.size
        self._arrays = np.ctypeslib.as_array((ct.c_double * ((last - first) // 8)).from_buffer(res, first))
        at = (lambda f: (f.offset - first) // 8)  # noqa: E731
        self._at = (at(HmcResult.plan), at(HmcResult.machine_plan), at(HmcResult.human_plan),
                    at(HmcResult.states_dv))

    def reset(self) -> None:
        """Forget warm start, cache and the schedule's latch."""
        self._lib.hmc_controller_reset(self._ptr)

    def snapshot(self) -> bytes:
        """The whole controller state as bytes (what the FMU's get-state copies)."""
        return ct.string_at(self._ptr, self._lib.hmc_controller_size())

    def restore(self, state: bytes) -> None:
        """Restore a :meth:`snapshot` (bit-identical continuation)."""
        size = self._lib.hmc_controller_size()
        if not isinstance(state, (bytes, bytearray)) or len(state) != size:
            raise ParameterError(f"state must be {size} bytes from snapshot(), got {type(state).__name__} "
                                 f"of length {len(state) if hasattr(state, '__len__') else '?'}")
        ct.memmove(self._ptr, bytes(state), size)

    def _names(self, count: int, name) -> tuple:
        buf, ptr = self._name_buf, self._ptr
        out = []
        for i in range(count):
            name(ptr, i, buf, _NAME_LEN)
            out.append(buf.value.decode())
        return tuple(out)

    def _load(self, buf: np.ndarray, ptr, value, name: str):
        """Copy an input vector into its buffer and return the buffer's pointer.

        A float vector of length ``n`` is copied as it is (the core then checks that it is finite,
        with the message of :func:`~hm_controller.validation.check_array`); anything else goes
        through :func:`~hm_controller.validation.check_array` first.
        """
        if value is None:
            return None
        if type(value) is not np.ndarray or value.dtype != _F64 or value.shape != buf.shape:
            value = check_array(name, value, self.n)
        buf[:] = value
        return ptr

    def step_raw(self, t, speed, pred_speed, gap, u_driver=None, preview=None, alpha=None) -> HmcResult:
        """One step returning the raw ``hmc_result`` (no copies; overwritten by the next step).

        ``alpha`` (K-1 values in [0, 1]) overrides the schedule (``hmc_step_alpha``). The scalar
        inputs must be real numbers (the core refuses non-finite ones).
        """
        pv = self._load(self._pv, self._pv_ptr, preview, "preview")
        return self._call(t, speed, pred_speed, gap, u_driver, pv, self._load(self._av, self._av_ptr, alpha, "alpha_h"))

    def _call(self, t, speed, pred_speed, gap, u_driver, pv, av) -> HmcResult:
        """``hmc_step_alpha`` on the loaded input buffers (``pv``, ``av``: their pointers or ``None``)."""
        have = u_driver is not None
        rc = self._step_fn(self._ptr, t, speed, pred_speed, gap, u_driver if have else 0.0, have, pv, av,
                           self._res_ref)
        if rc:
            _raise(rc, self._lib.hmc_last_error(self._ptr).decode(), "hmc_step")
        return self._res

    def _result(self, alphas=None) -> CStepResult:
        """The last step's :class:`CStepResult` (copies of the result arrays)."""
        r, n, lib = self._res, self.n, self._lib
        block = self._arrays.copy()
        i_plan, i_um, i_uh, i_dv = self._at
        states = block[i_dv:i_dv + 2 * MAX_HORIZON].reshape(2, MAX_HORIZON)[:, :n + 1].T
        status = r.status
        return CStepResult(
            u_m=r.u_m, u_h_pred=r.u_h_pred, u_driver=r.u_driver, u=r.u, alpha_h=r.alpha_h,
            plan=block[i_plan:i_plan + n], machine_plan=block[i_um:i_um + n],
            human_plan=block[i_uh:i_uh + n], states=states, status=STATUS_NAMES[status],
            active=self._names(r.n_active, lib.hmc_active_name) if r.n_active else (),
            violated=self._names(r.n_violated, lib.hmc_violated_name) if r.n_violated else (),
            alphas=np.array(np.ctypeslib.as_array(r.alphas)[:n]) if alphas is None else alphas,
            iterations=r.iterations,
            slacks={"a": r.slack_a, "gap": r.slack_gap, "v": r.slack_v} if status == _SOFTENED else {})

    def step(self, t: float, speed: float, pred_speed: float, gap: float, u_driver: float | None = None,
             preview=None, alpha=None) -> CStepResult:
        """One control step; arguments as :meth:`hm_controller.core.controller.SharedController.step`.

        ``alpha`` (K-1 values [-]) replaces the schedule's authority sequence for this step.
        """
        t, speed = check_finite("t", t), check_finite("speed", speed)
        pred_speed, gap = check_finite("pred_speed", pred_speed), check_finite("gap", gap)
        u_driver = None if u_driver is None else check_finite("u_driver", u_driver)
        self.step_raw(t, speed, pred_speed, gap, u_driver, preview, alpha)
        return self._result()

    def step_alpha(self, t: float, speed: float, pred_speed: float, gap: float, u_driver: float | None,
                   preview, alpha: np.ndarray) -> CStepResult:
        """One step with the authority sequence ``alpha`` [-] (K-1 values in [0, 1]).

        The ``"c"`` backend of :class:`hm_controller.core.controller.SharedController`, whose Python
        schedule gives ``alpha``: ``t``, ``speed``, ``pred_speed`` and ``gap`` are finite floats
        already (the core checks them again); ``alpha`` is returned as the result's ``alphas``.
        Bad inputs raise the errors of the Python backend, in its order (``preview`` before
        ``u_driver``).
        """
        pv = self._load(self._pv, self._pv_ptr, preview, "preview")
        if u_driver is not None:
            try:
                u_driver = check_finite("u_driver", u_driver)
            except ParameterError:
                if pv is not None:
                    check_array("preview", self._pv, self.n)
                raise
        self._call(t, speed, pred_speed, gap, u_driver, pv, self._load(self._av, self._av_ptr, alpha, "alpha_h"))
        return self._result(alpha)


def _human_args(dt, horizon, weights: Weights, alpha_h, U_m):
    if not isinstance(weights, Weights):
        raise ParameterError(f"human weights must be a Weights instance, got {type(weights).__name__}")
    try:
        K = int(horizon)
    except (TypeError, ValueError):
        raise ParameterError(f"horizon must be an integer in [2, {MAX_HORIZON}], got {horizon!r}") from None
    if K != horizon or not 2 <= K <= MAX_HORIZON:
        raise ParameterError(f"horizon must be an integer in [2, {MAX_HORIZON}], got {horizon!r}")
    n = K - 1
    a = np.asarray(alpha_h, dtype=float)
    alpha = np.full(n, float(a)) if a.ndim == 0 else _vector("alpha_h", a, n)
    return float(dt), K, HmcWeights(**weight_fields(weights)), np.ascontiguousarray(alpha), _vector("U_m", U_m, n)


def human_rollout(dt: float, horizon: int, weights: Weights, alpha_h, state, U_m, gap_ref: float | None = None,
                  a_p=None):
    """Theorem 1's commands along the rollout, in C (as :meth:`HumanReaction.rollout`).

    Parameters
    ----------
    dt : float
        Interval [s].
    horizon : int
        ``K`` in [2, :data:`MAX_HORIZON`].
    weights : Weights
        Human weights; ``gap_ref`` [m] is used unless ``gap_ref`` is given.
    alpha_h : float or array_like (K-1,)
        Human authority [-].
    state : array_like (2,)
        ``[dv, g]`` [m/s, m].
    U_m : array_like (K-1,)
        Machine plan [m/s^2].
    a_p : array_like (K-1,), optional
        Predecessor accelerations [m/s^2] (``None``: the human's own model).

    Returns
    -------
    X : ndarray (K, 2)
        States [m/s, m].
    U_h : ndarray (K-1,)
        Human commands [m/s^2].
    """
    dt, K, w, alpha, U = _human_args(dt, horizon, weights, alpha_h, U_m)
    n = K - 1
    g = weights.gap_ref if gap_ref is None else float(gap_ref)
    x = np.asarray(state, dtype=float).reshape(-1)
    if x.size != 2:
        raise ParameterError(f"state must have length 2, got length {x.size}")
    ap = None if a_p is None else _vector("a_p", a_p, n)
    U_h = np.empty(n)
    X = np.empty(2 * K)
    buf = ct.create_string_buffer(MSG_LEN)
    rc = load_library().hmc_human_rollout(dt, K, ct.byref(w), _dptr(alpha), float(x[0]), float(x[1]), _dptr(U),
                                          g, None if ap is None else _dptr(ap), _dptr(U_h), _dptr(X), buf, MSG_LEN)
    if rc:
        _raise(rc, buf.value.decode(), "hmc_human_rollout")
    return X.reshape(K, 2), U_h


def human_first_command(dt: float, horizon: int, weights: Weights, alpha_h, state, U_m,
                        gap_ref: float | None = None) -> float:
    """Theorem 1's ``u_{h,1}`` [m/s^2] answering the machine plan ``U_m``, in C (no preview)."""
    dt, K, w, alpha, U = _human_args(dt, horizon, weights, alpha_h, U_m)
    g = weights.gap_ref if gap_ref is None else float(gap_ref)
    x = np.asarray(state, dtype=float).reshape(-1)
    if x.size != 2:
        raise ParameterError(f"state must have length 2, got length {x.size}")
    out = ct.c_double(math.nan)
    buf = ct.create_string_buffer(MSG_LEN)
    rc = load_library().hmc_human_first_command(dt, K, ct.byref(w), _dptr(alpha), float(x[0]), float(x[1]),
                                                _dptr(U), g, ct.byref(out), buf, MSG_LEN)
    if rc:
        _raise(rc, buf.value.decode(), "hmc_human_first_command")
    return out.value
