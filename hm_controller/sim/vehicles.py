"""Longitudinal vehicle dynamics, vectorised over vehicles (docs/simulation_loop.md, step 6).

The paper's double integrator (Eq. (12)) and a first-order actuator lag with acceleration limits:

``a(k+1) = a(k) + (dt / tau_a) (clip(u, a_min, a_max) - a(k))`` (``tau_a = 0``: ``a(k+1) = clip(u)``),
``v(k+1) = max(v(k) + dt a(k+1), 0)`` and a position update (:data:`POSITION_UPDATES`):

* ``euler`` (default, Eq. (12)): ``x(k+1) = x(k) + dt v(k)``;
* ``semi-implicit``: ``x(k+1) = x(k) + dt v(k+1)``, Euler on the new speed, SUMO's default update;
* ``ballistic``: ``x(k+1) = x(k) + dt (v(k) + (v(k+1) - v(k)) / 2)``, constant acceleration over
  the step, SUMO's ``--step-method.ballistic`` (a stop inside the step is covered by the clipped
  ``v(k+1) = 0``, SUMO's ``v(k)/2 dt`` as well).

docs/sumo.md gives the correspondence with SUMO and what remains different.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..validation import ParameterError, check_positive, check_range

__all__ = ["VehicleModel", "POSITION_UPDATES"]

#: Position updates of :meth:`VehicleModel.displacement`.
POSITION_UPDATES = ("euler", "semi-implicit", "ballistic")


#: Largest actuator time constant [s] (the ``Vehicle`` FMU's ``tau_a`` range is [0, 100] s too).
MAX_ACTUATOR_LAG = 100.0


@dataclass(frozen=True)
class VehicleModel:
    """First-order-lag vehicle with acceleration limits; speed never negative.

    Parameters
    ----------
    dt : float
        Step [s], > 0.
    tau_a : float
        Actuator time constant [s] in [0, :data:`MAX_ACTUATOR_LAG`] (0: the command acts in the same
        step). Stable forward Euler requires ``tau_a == 0`` or ``tau_a >= dt``.
    a_min, a_max : float
        Acceleration limits [m/s^2] (``-inf``/``inf``: none).
    position_update : str
        One of :data:`POSITION_UPDATES` (default ``euler``, the paper's Eq. (12)).
    """

    dt: float
    tau_a: float = 0.0
    a_min: float = -math.inf
    a_max: float = math.inf
    position_update: str = "euler"

    def __post_init__(self):
        object.__setattr__(self, "dt", check_positive("dt", self.dt))
        object.__setattr__(self, "tau_a", check_range("actuator_lag", self.tau_a, 0.0, MAX_ACTUATOR_LAG))
        if 0.0 < self.tau_a < self.dt:
            raise ParameterError(f"actuator_lag must be 0 or >= dt = {self.dt} s, got {self.tau_a}")
        lo, hi = float(self.a_min), float(self.a_max)
        if math.isnan(lo) or math.isnan(hi) or not lo <= 0.0 <= hi:
            raise ParameterError(f"vehicle acceleration limits must satisfy a_min <= 0 <= a_max, got [{lo}, {hi}]")
        object.__setattr__(self, "a_min", lo)
        object.__setattr__(self, "a_max", hi)
        if self.position_update not in POSITION_UPDATES:
            raise ParameterError(f"position_update must be one of {', '.join(POSITION_UPDATES)}, "
                                 f"got {self.position_update!r}")

    @classmethod
    def double_integrator(cls, dt: float, position_update: str = "euler") -> "VehicleModel":
        """The paper's double integrator: no lag, no limits (Eq. (12))."""
        return cls(dt=dt, position_update=position_update)

    def displacement(self, v, v1):
        """Distance covered in one step [m] from the speeds ``v = v(k)`` and ``v1 = v(k+1)`` [m/s]
        (the :attr:`position_update`; for the leader too)."""
        if self.position_update == "euler":
            return self.dt * v
        if self.position_update == "semi-implicit":
            return self.dt * v1
        return self.dt * (v + 0.5 * (v1 - v))

    def step(self, x: np.ndarray, v: np.ndarray, a: np.ndarray, u: np.ndarray):
        """Advance all vehicles by one step.

        Parameters
        ----------
        x, v, a : ndarray
            Positions [m], speeds [m/s] and accelerations [m/s^2] at step ``k``.
        u : ndarray
            Commanded accelerations [m/s^2] at step ``k``.

        Returns
        -------
        (x1, v1, a1) : tuple of ndarray
            The same quantities at step ``k + 1``.
        """
        uc = np.clip(u, self.a_min, self.a_max)
        a1 = uc if self.tau_a == 0.0 else a + (self.dt / self.tau_a) * (uc - a)
        v1 = np.maximum(v + self.dt * a1, 0.0)
        return x + self.displacement(v, v1), v1, a1
