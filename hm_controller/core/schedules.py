"""Authority schedules for the fusion of Eq. (6): ``u = alpha_h u_h + alpha_m u_m``.

The fusion itself is :func:`hm_controller.core.dynamics.fuse`.

A schedule gives the human's share ``alpha_h`` in [0, 1] at a time [s] (and, for the gap-aware
schedule, a gap [m]); ``alpha_m = 1 - alpha_h`` always. The controller asks a schedule for the
whole horizon ``alpha_{h,1..K-1}`` (:meth:`AuthoritySchedule.horizon`), so a ramp is planned
with its future values (time-varying ``alpha`` in Theorems 1 and 2).

Users write their own schedule by subclassing :class:`AuthoritySchedule` and implementing
:meth:`~AuthoritySchedule.alpha_h`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from functools import lru_cache

import numpy as np

from ..validation import ParameterError, check_finite, check_int_range, check_nonnegative, check_positive, check_range

__all__ = ["TAKEOVER_TOL", "AuthoritySchedule", "ConstantAuthority", "DirectTakeover", "StepTakeover", "LinearGradient",
           "GapAwareAuthority", "make_schedule", "SCHEDULE_NAMES"]


@lru_cache(maxsize=16)
def _steps(n: int) -> np.ndarray:
    """``0, 1, .., n-1`` as a read-only float array (built once per horizon length)."""
    out = np.arange(float(n))
    out.flags.writeable = False
    return out


def _horizon_args(t, dt, n) -> tuple:
    """``(t [s], dt [s], n)`` of :meth:`AuthoritySchedule.horizon`, checked."""
    return check_finite("t", t), check_positive("dt", dt), check_int_range("n", n, 1)


class AuthoritySchedule(ABC):
    """Base class: the human's authority share over time.

    Implementers provide :meth:`alpha_h`; stateful schedules also override :meth:`update`
    (called once per control step with the measured gap) and :meth:`reset`.
    """

    @abstractmethod
    def alpha_h(self, t: float) -> float:
        """Human share ``alpha_h`` [-] in [0, 1] at time ``t`` [s]."""

    def update(self, t: float, gap: float) -> None:  # noqa: B027 - optional hook
        """Observe the measured gap [m] at time ``t`` [s] (stateful schedules only)."""

    def reset(self) -> None:  # noqa: B027 - optional hook
        """Return to the initial state."""

    def horizon(self, t: float, dt: float, n: int) -> np.ndarray:
        """``alpha_{h,1..n}`` at times ``t, t + dt, ..., t + (n-1) dt`` [-] (``dt > 0`` [s],
        ``n >= 1``)."""
        t, dt, n = _horizon_args(t, dt, n)
        out = np.array([self.alpha_h(t + i * dt) for i in range(n)], dtype=float)
        if np.any(~np.isfinite(out)) or np.any(out < 0.0) or np.any(out > 1.0):
            bad = out[(~np.isfinite(out)) | (out < 0) | (out > 1)][0]
            raise ParameterError(f"{type(self).__name__}.alpha_h must lie in [0, 1], got {bad}")
        return out


class ConstantAuthority(AuthoritySchedule):
    """Constant human share ``alpha_h`` [-]."""

    def __init__(self, alpha_h: float):
        self.value = check_range("alpha_h", alpha_h, 0.0, 1.0)

    def alpha_h(self, t: float) -> float:
        return self.value

    def horizon(self, t: float, dt: float, n: int) -> np.ndarray:
        t, dt, n = _horizon_args(t, dt, n)
        return np.full(n, self.value)

    def __repr__(self):
        return f"ConstantAuthority({self.value})"


#: A takeover at ``t_takeover`` [s] counts from ``t_takeover - TAKEOVER_TOL`` on, so that a
#: request on a step's time ``k dt`` acts at that step despite rounding.
TAKEOVER_TOL = 1e-12


class DirectTakeover(AuthoritySchedule):
    """``alpha_h`` jumps from 0 to 1 at the takeover request ``t_takeover`` [s]."""

    def __init__(self, t_takeover: float = 0.0):
        self.t_takeover = check_finite("t_takeover", t_takeover)

    def alpha_h(self, t: float) -> float:
        return 1.0 if check_finite("t", t) >= self.t_takeover - TAKEOVER_TOL else 0.0

    def horizon(self, t: float, dt: float, n: int) -> np.ndarray:
        t, dt, n = _horizon_args(t, dt, n)
        return np.where(t + dt * _steps(n) >= self.t_takeover - TAKEOVER_TOL, 1.0, 0.0)

    def __repr__(self):
        return f"DirectTakeover(t_takeover={self.t_takeover})"


class StepTakeover(AuthoritySchedule):
    """``alpha_h = 0`` before the takeover request ``t_takeover`` [s], ``value`` [-] after.

    Case 1's constant allocation (``value = 0.3``); ``value = 1`` is :class:`DirectTakeover`.
    """

    def __init__(self, t_takeover: float, value: float):
        self._direct = DirectTakeover(t_takeover)
        self.value = check_range("alpha_h", value, 0.0, 1.0)

    @property
    def t_takeover(self) -> float:
        """The takeover request [s]."""
        return self._direct.t_takeover

    def alpha_h(self, t: float) -> float:
        return self.value * self._direct.alpha_h(t)

    def __repr__(self):
        return f"StepTakeover(t_takeover={self.t_takeover}, value={self.value})"


class LinearGradient(AuthoritySchedule):
    """``alpha_h`` rises linearly from ``start`` to ``end`` over ``ramp_time`` [s] from ``t_takeover``."""

    def __init__(self, t_takeover: float = 0.0, ramp_time: float = 10.0, start: float = 0.0,
                 end: float = 1.0):
        self.t_takeover = check_finite("t_takeover", t_takeover)
        self.ramp_time = check_range("ramp_time", ramp_time, 0.0, math.inf, lo_open=True, hi_open=True)
        self.start = check_range("start", start, 0.0, 1.0)
        self.end = check_range("end", end, 0.0, 1.0)

    def alpha_h(self, t: float) -> float:
        s = (check_finite("t", t) - self.t_takeover) / self.ramp_time
        s = min(max(s, 0.0), 1.0)
        return self.start + (self.end - self.start) * s

    def horizon(self, t: float, dt: float, n: int) -> np.ndarray:
        t, dt, n = _horizon_args(t, dt, n)
        s = t + dt * _steps(n)         # the operations of alpha_h(t + i dt), in its order
        s -= self.t_takeover
        s /= self.ramp_time
        np.minimum(s, 1.0, out=s)      # a clip to [0, 1] (np.clip costs more than these two)
        np.maximum(s, 0.0, out=s)
        return self.start + (self.end - self.start) * s

    def __repr__(self):
        return (f"LinearGradient(t_takeover={self.t_takeover}, ramp_time={self.ramp_time}, "
                f"start={self.start}, end={self.end})")


class GapAwareAuthority(AuthoritySchedule):
    """Hold ``alpha_h`` at most ``cap`` until the gap exceeds ``gap_threshold``, then release.

    The paper's conclusion: "human control authority should be set below 0.3 until the
    following gap is sufficiently large". Before release ``alpha_h = min(inner(t), cap)``; once the
    measured gap first reaches ``gap_threshold`` [m] (latched), the cap rises linearly to 1 over
    ``release_time`` [s], so the authority never jumps.

    Parameters
    ----------
    inner : AuthoritySchedule
        The schedule followed once released (e.g. a direct takeover or a ramp).
    cap : float
        Maximum ``alpha_h`` [-] before release, in [0, 1].
    gap_threshold : float
        Gap [m] that releases the cap.
    release_time : float
        Time [s] over which the cap rises from ``cap`` to 1 after release, >= 0.
    """

    def __init__(self, inner: AuthoritySchedule, cap: float = 0.3, gap_threshold: float = 20.0,
                 release_time: float = 5.0):
        if not isinstance(inner, AuthoritySchedule):
            raise ParameterError(f"inner must be an AuthoritySchedule, got {type(inner).__name__}")
        self.inner = inner
        self.cap = check_range("cap", cap, 0.0, 1.0)
        self.gap_threshold = check_nonnegative("gap_threshold", gap_threshold)
        self.release_time = check_nonnegative("release_time", release_time)
        self.t_release: float | None = None

    def reset(self) -> None:
        self.t_release = None
        self.inner.reset()

    def update(self, t: float, gap: float) -> None:
        t = check_finite("t", t)
        self.inner.update(t, gap)
        if self.t_release is None and check_finite("gap", gap) >= self.gap_threshold:
            self.t_release = t

    def current_cap(self, t: float) -> float:
        """Cap on ``alpha_h`` at time ``t`` [s] given the release state."""
        if self.t_release is None:
            return self.cap
        if self.release_time == 0.0:
            return 1.0
        return min(1.0, self.cap + (1.0 - self.cap) * max(t - self.t_release, 0.0) / self.release_time)

    def alpha_h(self, t: float) -> float:
        return min(self.inner.alpha_h(t), self.current_cap(check_finite("t", t)))

    def __repr__(self):
        return (f"GapAwareAuthority({self.inner!r}, cap={self.cap}, gap_threshold={self.gap_threshold}, "
                f"release_time={self.release_time})")


SCHEDULE_NAMES = ("direct", "constant", "linear", "gap-aware")


def make_schedule(name: str, *, alpha_h: float = 0.3, t_takeover: float = 0.0, ramp_time: float = 10.0,
                  cap: float = 0.3, gap_threshold: float = 20.0, release_time: float = 5.0) -> AuthoritySchedule:
    """Build a schedule by name (``direct``, ``constant``, ``linear``, ``gap-aware``)."""
    if name == "direct":
        return DirectTakeover(t_takeover)
    if name == "constant":
        return ConstantAuthority(alpha_h)
    if name == "linear":
        return LinearGradient(t_takeover, ramp_time)
    if name == "gap-aware":
        return GapAwareAuthority(DirectTakeover(t_takeover), cap, gap_threshold, release_time)
    raise ParameterError(f"schedule must be one of {', '.join(SCHEDULE_NAMES)}, got {name!r}")
