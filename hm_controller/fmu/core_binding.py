"""ctypes binding of the C core of the shared controller (``fmu_src/core``, the HMController FMU).

Two layers, as in FMPy: a literal mirror of ``hmc_core.h`` (``HmcConfig``, ``HmcResult``, the
function prototypes in :func:`load_library`) and a Pythonic layer (:class:`CController`,
:func:`human_rollout`, :func:`human_first_command`) that takes the Python objects of
:mod:`hm_controller` and raises :class:`~hm_controller.validation.ParameterError` with the C
core's message on bad input.

The library is compiled on first use with
``gcc -std=c99 -O2 -Wall -Wextra -Werror -fPIC -shared ... -lm`` into a cache directory
(``$HMCACC_CACHE_DIR`` or ``~/.cache/hmcacc``), named by a hash of the sources and flags, so an
unchanged source tree reuses the build.
"""

from __future__ import annotations

import ctypes as ct
import hashlib
import logging
import math
import os
import shutil
import subprocess
import tempfile
import weakref
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..controller import ControllerConfig, StepResult
from ..params import Constraints, Weights
from ..resources import core_dir
from ..schedules import (AuthoritySchedule, ConstantAuthority, DirectTakeover, GapAwareAuthority,
                         LinearGradient)
from ..validation import ParameterError

__all__ = ["CORE_DIR", "CFLAGS", "MAX_HORIZON", "build_library", "load_library", "CController",
           "CStepResult", "CoreError", "human_rollout", "human_first_command", "config_struct",
           "check_config", "STATUS_NAMES"]

log = logging.getLogger(__name__)

#: Directory of the C sources.
CORE_DIR = core_dir()
#: Compiler flags of the shared library (the project's C standard).
CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-fPIC", "-shared")
#: HMC_MAX_HORIZON the structures below are laid out for.
MAX_HORIZON = 128
MAX_N = MAX_HORIZON - 1
SOURCES = ("hmc_core.c", "hmc_qp.c", "hmc_schedule.c")
HEADERS = ("hmc_core.h", "hmc_qp.h", "hmc_internal.h")

#: hmc_result.status -> the names of hm_controller.qp.
STATUS_NAMES = {0: "optimal", 1: "softened", 2: "fallback"}
_ERR_NAMES = {-1: "HMC_ERR_PARAM", -2: "HMC_ERR_INPUT", -3: "HMC_ERR_NUMERIC", -4: "HMC_ERR_STATE"}
MSG_LEN = 256


class CoreError(RuntimeError):
    """The C core reported a numerical or state error (not a bad parameter)."""


# --- literal mirror of hmc_core.h ---------------------------------------------------------------
class HmcWeights(ct.Structure):
    """``hmc_weights``."""
    _fields_ = [("q_v", ct.c_double), ("q_g", ct.c_double), ("r", ct.c_double),
                ("gap_ref", ct.c_double), ("q_v_terminal", ct.c_double), ("q_g_terminal", ct.c_double)]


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


SCHED_CONSTANT, SCHED_DIRECT, SCHED_LINEAR, SCHED_GAP_AWARE = 0, 1, 2, 3


def _source_hash(flags) -> str:
    h = hashlib.sha256()
    for name in SOURCES + HEADERS:
        h.update(name.encode())
        h.update((CORE_DIR / name).read_bytes())
    h.update(" ".join(flags).encode())
    return h.hexdigest()[:16]


def _cache_dir() -> Path:
    env = os.environ.get("HMCACC_CACHE_DIR")
    return Path(env) if env else Path.home() / ".cache" / "hmcacc"


def build_library(extra_flags=(), force: bool = False) -> Path:
    """Compile the core into a shared library in the cache directory and return its path.

    Parameters
    ----------
    extra_flags : sequence of str
        More compiler flags (e.g. ``-fsanitize=address``); they enter the cache key.
    force : bool
        Rebuild even if a library for these sources and flags exists.

    Raises
    ------
    CoreError
        If gcc is missing or the compilation fails (its output is in the message).
    """
    flags = tuple(CFLAGS) + tuple(extra_flags)
    out_dir = _cache_dir()
    out = out_dir / f"libhmc_core-{_source_hash(flags)}.so"
    if out.exists() and not force:
        return out
    gcc = shutil.which("gcc")
    if gcc is None:
        raise CoreError("gcc not found: the C core cannot be compiled")
    out_dir.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=out.stem + ".", suffix=".tmp", dir=out_dir)
    os.close(fd)
    cmd = [gcc, *flags, "-o", tmp, *(str(CORE_DIR / s) for s in SOURCES), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        os.unlink(tmp)
        raise CoreError(f"compiling the C core failed ({' '.join(cmd)}):\n{proc.stderr}")
    os.replace(tmp, out)          # atomic: concurrent builders never see a partial file
    log.info("built %s", out)
    return out


@lru_cache(maxsize=None)
def load_library(path: str | None = None) -> ct.CDLL:
    """Load (building if needed) the core and declare its prototypes."""
    lib = ct.CDLL(str(path or build_library()))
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
    lib.hmc_controller_set_takeover.argtypes = [ct.c_void_p, D]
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
    if lib.hmc_max_horizon() != MAX_HORIZON:
        raise CoreError(f"C core built with HMC_MAX_HORIZON={lib.hmc_max_horizon()}, binding expects {MAX_HORIZON}")
    return lib


# --- Pythonic layer -------------------------------------------------------------------------------
def _raise(rc: int, msg: str, where: str):
    if rc in (-1, -2):
        raise ParameterError(msg)
    raise CoreError(f"{where}: {_ERR_NAMES.get(rc, rc)}: {msg}")


def _weights(w: Weights) -> HmcWeights:
    qvK = w.q_v if w.q_v_terminal is None else w.q_v_terminal
    qgK = w.q_g if w.q_g_terminal is None else w.q_g_terminal
    return HmcWeights(w.q_v, w.q_g, w.r, w.gap_ref, qvK, qgK)


def _base_schedule(s: AuthoritySchedule, sc: HmcScheduleConfig, inner: bool) -> int:
    if isinstance(s, ConstantAuthority):
        sc.alpha_h = s.value
        return SCHED_CONSTANT
    if isinstance(s, DirectTakeover):
        sc.t_takeover = s.t_takeover
        return SCHED_DIRECT
    if isinstance(s, LinearGradient):
        sc.t_takeover, sc.ramp_time, sc.start, sc.end = s.t_takeover, s.ramp_time, s.start, s.end
        return SCHED_LINEAR
    where = "the inner schedule of GapAwareAuthority" if inner else "schedule"
    raise ParameterError(f"{where} must be ConstantAuthority, DirectTakeover or LinearGradient for the "
                         f"C core, got {type(s).__name__}")


def config_struct(config: ControllerConfig, schedule: AuthoritySchedule | None = None) -> HmcConfig:
    """The ``hmc_config`` of a Python configuration and schedule (default constant ``alpha_h = 0``)."""
    if not isinstance(config, ControllerConfig):
        raise ParameterError(f"config must be a ControllerConfig, got {type(config).__name__}")
    cfg = HmcConfig()
    load_library().hmc_config_default(ct.byref(cfg))
    cfg.dt, cfg.horizon = config.dt, config.horizon
    cfg.human, cfg.machine = _weights(config.human), _weights(config.machine)
    c: Constraints = config.constraints
    cfg.cons = HmcConstraints(c.u_min, c.u_max, c.a_min, c.a_max, c.gap_min, c.v_min, c.v_max, c.soft_penalty)
    sched = ConstantAuthority(0.0) if schedule is None else schedule
    sc = cfg.schedule
    if isinstance(sched, GapAwareAuthority):
        sc.kind = SCHED_GAP_AWARE
        sc.inner_kind = _base_schedule(sched.inner, sc, True)
        sc.cap, sc.gap_threshold, sc.release_time = sched.cap, sched.gap_threshold, sched.release_time
    else:
        sc.kind = _base_schedule(sched, sc, False)
    return cfg


def check_config(cfg: HmcConfig) -> None:
    """Run ``hmc_config_check``; raise :class:`ParameterError` with its message."""
    buf = ct.create_string_buffer(MSG_LEN)
    rc = load_library().hmc_config_check(ct.byref(cfg), buf, MSG_LEN)
    if rc:
        _raise(rc, buf.value.decode(), "hmc_config_check")


@dataclass(frozen=True)
class CStepResult(StepResult):
    """One step of the C controller: :class:`~hm_controller.controller.StepResult` plus the
    QP's iteration count and, when softened, the slack of each constraint kind
    (``{"a": m/s^2, "gap": m, "v": m/s}``)."""

    iterations: int = 0
    slacks: dict = field(default_factory=dict)


def _dptr(a: np.ndarray):
    return a.ctypes.data_as(ct.POINTER(ct.c_double))


def _vector(name: str, value, n: int) -> np.ndarray:
    arr = np.ascontiguousarray(np.asarray(value, dtype=float).reshape(-1))
    if arr.size != n:
        raise ParameterError(f"{name} must have length {n}, got length {arr.size}")
    return arr


class CController:
    """The shared controller of :mod:`hm_controller.controller` running in the C core.

    Parameters
    ----------
    config : ControllerConfig
        Weights, horizon ``K`` (<= 128), interval [s] and constraints.
    schedule : AuthoritySchedule, optional
        A constant, direct, linear or gap-aware (around one of those) schedule.
    qp_max_iter : int
        Active-set iteration limit per QP (0: the default; small values force the softened and
        fallback paths).
    """

    def __init__(self, config: ControllerConfig, schedule: AuthoritySchedule | None = None, *,
                 qp_max_iter: int = 0):
        self._lib = lib = load_library()
        self.config = config
        self.n = config.horizon - 1
        self._cfg = config_struct(config, schedule)
        self._cfg.qp_max_iter = int(qp_max_iter)
        buf = ct.create_string_buffer(MSG_LEN)
        ptr = lib.hmc_controller_create(ct.byref(self._cfg), buf, MSG_LEN)
        if not ptr:
            raise ParameterError(buf.value.decode())
        self._ptr = ptr
        self._finalizer = weakref.finalize(self, lib.hmc_controller_destroy, ptr)
        self._res = HmcResult()
        self._res_ref = ct.byref(self._res)
        # input buffers with their pointers made once (ctypes' data_as costs microseconds)
        self._pv, self._av = np.empty(self.n), np.empty(self.n)
        self._pv_ptr, self._av_ptr = _dptr(self._pv), _dptr(self._av)

    def reset(self) -> None:
        """Forget warm start, cache and the schedule's latch."""
        self._lib.hmc_controller_reset(self._ptr)

    def set_takeover(self, t_takeover: float) -> None:
        """Move the schedule's takeover time [s]."""
        rc = self._lib.hmc_controller_set_takeover(self._ptr, float(t_takeover))
        if rc:
            _raise(rc, self._lib.hmc_last_error(self._ptr).decode(), "hmc_controller_set_takeover")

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

    def _names(self, count, name) -> tuple:
        buf = ct.create_string_buffer(32)
        out = []
        for i in range(count(self._ptr)):
            name(self._ptr, i, buf, 32)
            out.append(buf.value.decode())
        return tuple(out)

    def active_names(self) -> tuple:
        """Names of the constraints active at the last step (as ``hm_controller.qp``)."""
        return self._names(self._lib.hmc_active_count, self._lib.hmc_active_name)

    def violated_names(self) -> tuple:
        """Names of the constraints the last step's prediction violates (beyond 1e-7)."""
        return self._names(self._lib.hmc_violated_count, self._lib.hmc_violated_name)

    def step_raw(self, t, speed, pred_speed, gap, u_driver=None, preview=None, alpha=None) -> HmcResult:
        """One step returning the raw ``hmc_result`` (no copies; for benchmarks).

        ``alpha`` (K-1 values in [0, 1]) overrides the schedule (``hmc_step_alpha``).
        """
        pv = av = None
        if preview is not None:
            self._pv[:] = _vector("preview", preview, self.n)
            pv = self._pv_ptr
        if alpha is not None:
            self._av[:] = _vector("alpha_h", alpha, self.n)
            av = self._av_ptr
        have = u_driver is not None
        rc = self._lib.hmc_step_alpha(self._ptr, float(t), float(speed), float(pred_speed), float(gap),
                                      float(u_driver) if have else 0.0, int(have), pv, av, self._res_ref)
        if rc:
            _raise(rc, self._lib.hmc_last_error(self._ptr).decode(), "hmc_step")
        return self._res

    def step(self, t: float, speed: float, pred_speed: float, gap: float, u_driver: float | None = None,
             preview=None, alpha=None) -> CStepResult:
        """One control step; arguments as :meth:`hm_controller.controller.SharedController.step`.

        ``alpha`` (K-1 values [-]) replaces the schedule's authority sequence for this step.
        """
        r = self.step_raw(t, speed, pred_speed, gap, u_driver, preview, alpha)
        n = self.n
        states = np.column_stack([np.ctypeslib.as_array(r.states_dv)[:n + 1],
                                  np.ctypeslib.as_array(r.states_gap)[:n + 1]])
        arr = (lambda a: np.array(np.ctypeslib.as_array(a)[:n]))
        slacks = {"a": r.slack_a, "gap": r.slack_gap, "v": r.slack_v} if r.status == 1 else {}
        return CStepResult(u_m=r.u_m, u_h_pred=r.u_h_pred, u_driver=r.u_driver, u=r.u, alpha_h=r.alpha_h,
                           plan=arr(r.plan), machine_plan=arr(r.machine_plan), human_plan=arr(r.human_plan),
                           states=states, status=STATUS_NAMES[r.status], active=self.active_names(),
                           violated=self.violated_names(), alphas=arr(r.alphas), iterations=r.iterations,
                           slacks=slacks)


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
    return float(dt), K, _weights(weights), np.ascontiguousarray(alpha), _vector("U_m", U_m, n)


def human_rollout(dt: float, horizon: int, weights: Weights, alpha_h, state, U_m, gap_ref: float | None = None,
                  a_p=None):
    """Theorem 1's commands along the rollout, in C (as :meth:`HumanReaction.rollout`).

    Parameters
    ----------
    dt : float
        Interval [s].
    horizon : int
        ``K`` in [2, 128].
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
