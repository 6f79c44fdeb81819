"""Speed profiles of the human-driven leader (docs/simulation_loop.md, step 7).

A profile gives the leader's speed ``v_0(t)`` [m/s]; the simulator samples it at ``t_k = k dt`` and
derives ``a_0(k) = (v_0(k+1) - v_0(k)) / dt`` and ``x_0(k+1) = x_0(k) + dt v_0(k)``.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from ..validation import ParameterError, check_nonnegative, check_positive, check_range
from .drivers import read_numeric_csv

__all__ = ["SpeedProfile", "ConstantSpeed", "SinusoidSpeed", "HardBrake", "TableSpeed",
           "load_speed_profile"]


class SpeedProfile(ABC):
    """A leader speed profile ``v_0(t)`` [m/s], >= 0."""

    @abstractmethod
    def speed(self, t: np.ndarray) -> np.ndarray:
        """Speeds [m/s] at the times ``t`` [s] (vectorised)."""

    def sample(self, dt: float, n_steps: int) -> np.ndarray:
        """``v_0(k dt)`` for ``k = 0 .. n_steps`` [m/s] (integer step count times ``dt``)."""
        return np.asarray(self.speed(np.arange(n_steps + 1) * dt), dtype=float)


@dataclass(frozen=True)
class ConstantSpeed(SpeedProfile):
    """Constant speed ``v`` [m/s] (Case 1)."""

    v: float

    def __post_init__(self):
        object.__setattr__(self, "v", check_nonnegative("leader speed", self.v))

    def speed(self, t):
        return np.full(np.shape(t), self.v)


@dataclass(frozen=True)
class SinusoidSpeed(SpeedProfile):
    """Case 2: ``v_c + A sin(2 pi (t - t_start) / T)`` for ``t_start <= t < t_start + n T``, else ``v_c``.

    With ``lead_in`` the sinusoid is preceded by a half period ``v_c - (A/2) sin(2 pi s / T)``,
    ``0 <= s < T/2`` from ``t_start`` (the main sinusoid then starts at ``t_start + T/2``). A sine
    starting at phase 0 moves the leader's mean position ahead by ``A T / (2 pi)``, a step the
    platoon absorbs only slowly; the lead-in (whose distance deficit is exactly ``A T / (2 pi)``)
    makes the steady oscillation's mean displacement zero with a continuous speed.

    Parameters
    ----------
    v_c : float
        Cruise speed [m/s].
    amplitude : float
        ``A`` [m/s], ``< v_c``.
    period : float
        ``T`` [s].
    t_start : float
        Start [s].
    n_periods : float
        Number of periods ``n`` (``inf``: never ends).
    """

    v_c: float
    amplitude: float
    period: float
    t_start: float = 0.0
    n_periods: float = math.inf
    lead_in: bool = False

    def __post_init__(self):
        object.__setattr__(self, "v_c", check_positive("cruise_speed", self.v_c))
        object.__setattr__(self, "amplitude", check_range("amplitude", self.amplitude, 0.0, self.v_c))
        object.__setattr__(self, "period", check_positive("period", self.period))
        object.__setattr__(self, "t_start", check_nonnegative("t_start", self.t_start))
        if not float(self.n_periods) > 0:
            raise ParameterError(f"n_periods must lie in (0, inf], got {self.n_periods!r}")

    @property
    def omega(self) -> float:
        """Angular frequency [rad/s]."""
        return 2.0 * math.pi / self.period

    def speed(self, t):
        t = np.asarray(t, dtype=float)
        s = t - self.t_start
        out = np.full(t.shape, self.v_c)
        if self.lead_in:
            half = 0.5 * self.period
            pre = (s >= 0.0) & (s < half)
            out = np.where(pre, self.v_c - 0.5 * self.amplitude * np.sin(self.omega * s), out)
            s = s - half
        on = (s >= 0.0) & (s < self.n_periods * self.period)
        return np.where(on, self.v_c + self.amplitude * np.sin(self.omega * s), out)


@dataclass(frozen=True)
class HardBrake(SpeedProfile):
    """Case 3: cruise at ``v_c``, brake at ``decel`` from ``t_brake`` down to ``v_end``, then hold.

    Parameters
    ----------
    v_c : float
        Initial speed [m/s].
    t_brake : float
        Start of braking [s].
    decel : float
        Deceleration [m/s^2], < 0.
    v_end : float
        Final speed [m/s], in [0, v_c].
    """

    v_c: float
    t_brake: float
    decel: float
    v_end: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "v_c", check_positive("cruise_speed", self.v_c))
        object.__setattr__(self, "t_brake", check_nonnegative("t_brake", self.t_brake))
        object.__setattr__(self, "decel", check_range("decel", self.decel, -math.inf, 0.0, hi_open=True))
        object.__setattr__(self, "v_end", check_range("v_end", self.v_end, 0.0, self.v_c))

    def speed(self, t):
        t = np.asarray(t, dtype=float)
        return np.maximum(self.v_c + self.decel * np.maximum(t - self.t_brake, 0.0), self.v_end)


@dataclass(frozen=True)
class TableSpeed(SpeedProfile):
    """A tabulated profile: linear interpolation, held constant beyond the table's ends.

    Attributes
    ----------
    time : ndarray
        Strictly increasing times [s].
    v : ndarray
        Speeds [m/s], >= 0.
    """

    time: np.ndarray
    v: np.ndarray

    def speed(self, t):
        return np.interp(np.asarray(t, dtype=float), self.time, self.v)

    @property
    def duration(self) -> float:
        """Last time of the table [s]."""
        return float(self.time[-1])


#: Physical range of a tabulated leader speed [m/s] (360 km/h).
SPEED_RANGE = (0.0, 100.0)


def load_speed_profile(path) -> TableSpeed:
    """Load a leader profile from a CSV with header columns ``time`` [s] and ``speed`` [m/s].

    Raises
    ------
    ParameterError
        If the file is missing, has fewer than two rows, non-numeric or non-finite cells, a time
        column that is not strictly increasing, or a speed outside :data:`SPEED_RANGE`.
    """
    data = read_numeric_csv(path, ("time", "speed"), "leader profile", {"speed": SPEED_RANGE})
    return TableSpeed(time=data["time"], v=data["speed"])
