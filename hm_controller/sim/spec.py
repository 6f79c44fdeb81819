"""What a platoon is, apart from how it is simulated: :class:`PlatoonSpec` and its initial state.

Every engine of the platoon loop (:mod:`hm_controller.sim.loop`) takes the same spec, so the
Python simulator and the FMU co-simulation are set up from one object. Vehicle ``0`` is the
leader, CAVs are ``1 .. n``, human-driven IDM vehicles ``n+1 .. n+m``;
``gap_i = x_{i-1} - x_i - L`` (docs/simulation_loop.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..core.controller import ControllerConfig
from ..core.equilibrium import platoon_equilibrium
from ..identify.identifier import IdentifierConfig
from ..core.schedules import AuthoritySchedule
from ..validation import ParameterError, check_int_range, check_nonnegative
from .drivers import DriverModel, IDMParams
from .vehicles import VehicleModel

__all__ = ["PlatoonSpec", "initial_conditions"]


@dataclass(frozen=True)
class PlatoonSpec:
    """Everything about the platoon except the leader's motion.

    Parameters
    ----------
    config : ControllerConfig
        The shared controller of every CAV (``dt`` [s] is the simulation step).
    n_cav : int
        Number of CAVs, >= 1.
    schedule : callable () -> AuthoritySchedule
        Factory of the authority schedule (one fresh object per CAV).
    driver : DriverModel
        Driver of the CAVs (kind and reaction delay [s]).
    vehicle : VehicleModel
        Dynamics of every vehicle except the leader.
    vehicle_length : float
        ``L`` [m].
    v2v_delay : int
        ``d`` [steps], >= 1.
    packet_loss : float
        Probability [-] that a plan is lost, in [0, 1).
    n_upstream : int
        Number of IDM vehicles behind the last CAV, >= 0.
    idm : IDMParams
        Their IDM parameters.
    upstream_reaction_delay : float
        Their reaction delay [s].
    seed : int or None
        Seed of the packet-loss generator (``numpy.random.default_rng``).
    backend : {"c", "python"} or None
        Backend of the CAVs' :class:`~hm_controller.core.controller.SharedController` in the Python
        engine (``None``: its default).
    identify : IdentifierConfig or None
        Online identification of each CAV's driver and adaptation of the controller's belief
        (:mod:`hm_controller.identify.identifier`, docs/identification.md); ``None`` (default): off.
    """

    config: ControllerConfig
    n_cav: int
    schedule: Callable[[], AuthoritySchedule]
    driver: DriverModel = field(default_factory=DriverModel)
    vehicle: VehicleModel | None = None
    vehicle_length: float = 5.0
    v2v_delay: int = 1
    packet_loss: float = 0.0
    n_upstream: int = 0
    idm: IDMParams = field(default_factory=IDMParams)
    upstream_reaction_delay: float = 0.0
    seed: int | None = 0
    backend: str | None = None
    identify: IdentifierConfig | None = None

    def __post_init__(self):
        if not isinstance(self.config, ControllerConfig):
            raise ParameterError(f"config must be a ControllerConfig, got {type(self.config).__name__}")
        object.__setattr__(self, "n_cav", check_int_range("n_cav", self.n_cav, 1))
        object.__setattr__(self, "n_upstream", check_int_range("n_upstream", self.n_upstream, 0))
        object.__setattr__(self, "v2v_delay", check_int_range("v2v_delay", self.v2v_delay, 1))
        p = float(self.packet_loss)
        if not 0.0 <= p < 1.0:
            raise ParameterError(f"packet_loss must lie in [0, 1), got {self.packet_loss!r}")
        object.__setattr__(self, "packet_loss", p)
        object.__setattr__(self, "vehicle_length", check_nonnegative("vehicle_length", self.vehicle_length))
        object.__setattr__(self, "upstream_reaction_delay",
                           check_nonnegative("upstream_reaction_delay", self.upstream_reaction_delay))
        if self.vehicle is None:
            object.__setattr__(self, "vehicle", VehicleModel.double_integrator(self.config.dt))
        elif abs(self.vehicle.dt - self.config.dt) > 1e-12:
            raise ParameterError(f"vehicle.dt must equal the controller's dt = {self.config.dt} s, "
                                 f"got {self.vehicle.dt}")
        if self.seed is not None and (isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer))
                                      or self.seed < 0):
            raise ParameterError(f"seed must be an integer >= 0 or None, got {self.seed!r}")
        if self.backend not in (None, "c", "python"):
            raise ParameterError(f"backend must be 'c', 'python' or None, got {self.backend!r}")
        if self.driver.population is not None and len(self.driver.population) != self.n_cav:
            raise ParameterError(f"the driver population has {len(self.driver.population)} drivers, one per CAV "
                                 f"is needed: n_cav = {self.n_cav}")
        if self.identify is not None and not isinstance(self.identify, IdentifierConfig):
            raise ParameterError(f"identify must be an IdentifierConfig or None, got {type(self.identify).__name__}")
        if not callable(self.schedule):
            raise ParameterError("schedule must be a callable returning an AuthoritySchedule")

    @property
    def n_vehicles(self) -> int:
        """Leader + CAVs + upstream vehicles."""
        return 1 + self.n_cav + self.n_upstream



def initial_conditions(spec: PlatoonSpec, alpha_h: float, speed: float):
    """Equilibrium gaps and plans for a platoon at a common ``speed`` [m/s].

    CAVs: :func:`~hm_controller.core.equilibrium.platoon_equilibrium` for the constant authority
    ``alpha_h`` [-] behind a leader that broadcasts nothing. Upstream IDM vehicles: the IDM
    equilibrium gap.

    Returns
    -------
    gaps : ndarray (n + m,)
        Initial gaps [m].
    plans : ndarray (n, K-1)
        Initial plans of the CAVs [m/s^2] (to fill the V2V queue).
    """
    g, plans = platoon_equilibrium(spec.config, alpha_h, speed, spec.n_cav, spec.v2v_delay)
    gu = np.full(spec.n_upstream, spec.idm.equilibrium_gap(speed)) if spec.n_upstream else np.zeros(0)
    return np.concatenate([g, gu]), np.array(plans)
