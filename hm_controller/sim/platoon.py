"""The platoon loop: leader, ``n`` CAVs in predecessor-following topology, ``m`` IDM vehicles upstream.

Implements exactly the per-step semantics of ``docs/simulation_loop.md`` (Jacobi: every vehicle
uses the step-``k`` values of the others). Vehicle ``0`` is the leader, CAVs are ``1 .. n``,
human-driven IDM vehicles ``n+1 .. n+m``; ``gap_i = x_{i-1} - x_i - L``.

Per step ``k`` and CAV ``i``: measure; take the newest arrived plan of ``i-1`` (broadcast at ``j``,
arrives at ``j + d``, lost i.i.d. with probability ``p_loss``) aligned by
:func:`~hm_controller.controller.shift_plan` with age ``k - j``; the driver's delayed command;
:meth:`SharedController.step`; broadcast the plan; then all vehicles move (``VehicleModel``). The
leader follows its sampled speed. A gap ``<= 0`` after a step is a collision: the run ends there
and :attr:`SimResult.collision` records it (no exception).

Before the run the V2V queue of every sender holds its ``initial_plans`` entry (stamped
``-d .. -1``, so at step ``k < d`` a plan of age ``d`` is used) and the driver delay lines hold the
step-0 values.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..controller import ControllerConfig, SharedController, shift_plan
from ..equilibrium import platoon_equilibrium
from ..presets import IDMParams
from ..schedules import AuthoritySchedule
from ..validation import ParameterError, check_int_range, check_nonnegative
from .drivers import DriverModel, idm_acceleration
from .vehicles import VehicleModel

__all__ = ["STATUS_CODES", "Collision", "PlatoonSpec", "SimResult", "initial_conditions",
           "simulate_platoon", "simulate_follower"]

log = logging.getLogger(__name__)

#: Integer codes of the controller status stored per step.
STATUS_CODES = {"optimal": 0, "softened": 1, "fallback": 2}


@dataclass(frozen=True)
class Collision:
    """Record of a collision that ended a run.

    Attributes
    ----------
    step : int
        Step ``k`` of the first state with a gap <= 0.
    time : float
        Its time [s].
    follower : int
        Index of the vehicle that hit its predecessor (``follower - 1``).
    gap : float
        The gap at that step [m] (<= 0: overlap).
    closing_speed : float
        ``v_follower - v_predecessor`` at that step [m/s].
    """

    step: int
    time: float
    follower: int
    gap: float
    closing_speed: float

    @classmethod
    def detect(cls, step: int, dt: float, gaps, speeds) -> "Collision | None":
        """The collision at ``step`` if any gap of vehicles ``1..`` is <= 0, else ``None``.

        Parameters
        ----------
        step : int
            Step of the state examined; its time is ``step * dt`` [s].
        gaps, speeds : ndarray
            Gaps [m] (index 0, the leader, is ignored) and speeds [m/s] of all vehicles.
        """
        bad = np.flatnonzero(gaps[1:] <= 0.0)
        if bad.size == 0:
            return None
        hit = int(bad[0]) + 1
        c = cls(step=step, time=step * dt, follower=hit, gap=float(gaps[hit]),
                closing_speed=float(speeds[hit] - speeds[hit - 1]))
        log.info("collision at t=%.2f s: vehicle %d hit vehicle %d", c.time, hit, hit - 1)
        return c

    def to_dict(self) -> dict:
        """JSON-ready mapping."""
        return {"step": self.step, "time": self.time, "follower": self.follower,
                "predecessor": self.follower - 1, "gap": self.gap, "closing_speed": self.closing_speed}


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
        if not callable(self.schedule):
            raise ParameterError("schedule must be a callable returning an AuthoritySchedule")

    @property
    def n_vehicles(self) -> int:
        """Leader + CAVs + upstream vehicles."""
        return 1 + self.n_cav + self.n_upstream


@dataclass
class SimResult:
    """Trajectories of one run (``N`` = steps run; rows are steps, columns vehicles ``0 .. n+m``).

    Attributes
    ----------
    t : ndarray (N+1,)
        Times ``k dt`` [s].
    x, v, a : ndarray (N+1, nv)
        Positions [m], speeds [m/s], accelerations [m/s^2] (the leader's ``a_0(k)``).
    gap : ndarray (N+1, nv)
        ``x_{i-1} - x_i - L`` [m] (NaN for the leader).
    u : ndarray (N, nv)
        Applied command [m/s^2]: the leader's ``a_0(k)``, the CAVs' fused command, the IDM command.
    u_driver, u_machine, u_h_pred, alpha_h : ndarray (N, nv)
        Driver command, machine command ``u_{m,1}``, predicted human reaction ``u_{h,1}`` [m/s^2]
        and human share [-] (NaN for vehicles without a shared controller).
    status : ndarray (N, n) of int
        Controller status per CAV (:data:`STATUS_CODES`).
    plans : ndarray (N, n, K-1)
        Plan broadcast by each CAV at each step [m/s^2].
    previews : ndarray (N, n, K-1)
        Aligned preview used by each CAV (zeros when its predecessor sent nothing) [m/s^2].
    n_cav, n_upstream : int
        Platoon composition.
    initial_gaps : ndarray (n + m,)
        Gaps at step 0 (the equilibrium the run started from) [m].
    collision : Collision or None
        The collision that ended the run.
    n_steps_planned : int
        Steps requested (``N`` is smaller after a collision).
    """

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    gap: np.ndarray
    u: np.ndarray
    u_driver: np.ndarray
    u_machine: np.ndarray
    u_h_pred: np.ndarray
    alpha_h: np.ndarray
    status: np.ndarray
    plans: np.ndarray
    previews: np.ndarray
    n_cav: int
    n_upstream: int
    initial_gaps: np.ndarray
    collision: Collision | None
    n_steps_planned: int
    meta: dict = field(default_factory=dict)

    @property
    def dt(self) -> float:
        """Step [s]."""
        return float(self.t[1] - self.t[0]) if self.t.size > 1 else float("nan")

    @property
    def cav(self) -> slice:
        """Column slice of the CAVs."""
        return slice(1, 1 + self.n_cav)

    @property
    def upstream(self) -> slice:
        """Column slice of the upstream IDM vehicles."""
        return slice(1 + self.n_cav, 1 + self.n_cav + self.n_upstream)

    @property
    def kinds(self) -> list:
        """Kind of each vehicle: ``leader``, ``cav``, ``idm``."""
        return ["leader"] + ["cav"] * self.n_cav + ["idm"] * self.n_upstream


def initial_conditions(spec: PlatoonSpec, alpha_h: float, speed: float):
    """Equilibrium gaps and plans for a platoon at a common ``speed`` [m/s].

    CAVs: :func:`~hm_controller.equilibrium.platoon_equilibrium` for the constant authority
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


def simulate_platoon(spec: PlatoonSpec, leader_speed, initial_gaps, initial_plans=None,
                     leader_plans=None) -> SimResult:
    """Run the platoon loop of ``docs/simulation_loop.md``.

    Parameters
    ----------
    spec : PlatoonSpec
        The platoon.
    leader_speed : array_like (N+1,)
        Leader speed ``v_0(k)`` at every step [m/s] (``N`` steps are run).
    initial_gaps : array_like (n + m,)
        Gaps of vehicles ``1 .. n+m`` at step 0 [m]; every vehicle starts at ``leader_speed[0]``
        with zero acceleration, the leader at position 0.
    initial_plans : array_like (n, K-1), optional
        Plans in the V2V queue before step 0 (default zeros).
    leader_plans : array_like (N, K-1), optional
        Plans broadcast by the leader at each step [m/s^2] (default: the leader sends nothing and
        its follower uses ``preview=None``). Before step 0 its queue holds ``leader_plans[0]``.

    Returns
    -------
    SimResult
    """
    cfg = spec.config
    dt, n_p = cfg.dt, cfg.horizon - 1
    n, m = spec.n_cav, spec.n_upstream
    nv = spec.n_vehicles
    L = spec.vehicle_length
    d = spec.v2v_delay
    v0 = np.asarray(leader_speed, dtype=float)
    if v0.ndim != 1 or v0.size < 2 or not np.all(np.isfinite(v0)) or np.any(v0 < 0):
        raise ParameterError(f"leader_speed must be a 1-D array of >= 2 finite speeds >= 0 m/s, got shape {v0.shape}")
    N = v0.size - 1
    gaps0 = np.asarray(initial_gaps, dtype=float)
    if gaps0.shape != (n + m,) or not np.all(np.isfinite(gaps0)) or np.any(gaps0 <= 0):
        raise ParameterError(f"initial_gaps must be {n + m} finite gaps > 0 m, got {gaps0!r}")
    plans0 = np.zeros((n, n_p)) if initial_plans is None else np.asarray(initial_plans, dtype=float)
    if plans0.shape != (n, n_p):
        raise ParameterError(f"initial_plans must have shape ({n}, {n_p}), got {plans0.shape}")
    lplans = None
    if leader_plans is not None:
        lplans = np.asarray(leader_plans, dtype=float)
        if lplans.shape != (N, n_p) or not np.all(np.isfinite(lplans)):
            raise ParameterError(f"leader_plans must be finite with shape ({N}, {n_p}), got {lplans.shape}")
    r = spec.driver.steps(dt)
    r_up = int(round(spec.upstream_reaction_delay / dt))
    if r >= N or (m and r_up >= N):
        raise ParameterError(f"reaction delay ({max(r, r_up)} steps) must be shorter than the run ({N} steps)")
    if d >= N:
        raise ParameterError(f"v2v_delay ({d} steps) must be shorter than the run ({N} steps)")

    # --- state and records -----------------------------------------------------------------
    X = np.empty((N + 1, nv))
    V = np.empty((N + 1, nv))
    A = np.zeros((N + 1, nv))
    G = np.full((N + 1, nv), np.nan)
    X[0, 0] = 0.0
    X[0, 1:] = -np.cumsum(gaps0 + L)
    V[0] = v0[0]
    G[0, 1:] = gaps0
    U = np.full((N, nv), np.nan)
    Ud = np.full((N, nv), np.nan)
    Um = np.full((N, nv), np.nan)
    Uhp = np.full((N, nv), np.nan)
    Al = np.full((N, nv), np.nan)
    status = np.zeros((N, n), dtype=np.int8)
    plans = np.zeros((N, n, n_p))
    previews = np.zeros((N, n, n_p))
    a0 = np.diff(v0) / dt

    ctrls = [SharedController(cfg, spec.schedule()) for _ in range(n)]
    rng = np.random.default_rng(spec.seed)
    lost = (rng.random((N, n)) < spec.packet_loss) if spec.packet_loss > 0 else np.zeros((N, n), bool)
    # V2V queue state per sender 0 .. n-1 (sender s feeds CAV s+1): newest arrived plan and stamp
    recv_plan = [None if lplans is None else lplans[0]] + [plans0[s] for s in range(n - 1)]
    recv_stamp = np.full(n, -d)
    drv = spec.driver
    rec = drv.recorded
    cav = slice(1, n + 1)
    up = slice(n + 1, nv)
    collision = None
    k_end = N
    for k in range(N):
        t = k * dt
        # 2. preview: deliver the plan broadcast at j = k - d (if not lost)
        j = k - d
        if j >= 0:
            for s in range(n):
                if lost[j, s]:
                    continue
                if s == 0:
                    if lplans is not None:
                        recv_plan[0] = lplans[j]
                        recv_stamp[0] = j
                else:
                    recv_plan[s] = plans[j, s - 1]
                    recv_stamp[s] = j
        # 3. driver commands (delayed perception; step-0 value before step r)
        kd = k - r if k >= r else 0
        if drv.kind == "idm":
            u_drv = idm_acceleration(V[kd, cav], V[kd, 0:n], G[kd, cav], drv.idm)
        elif drv.kind == "recorded":
            u_drv = rec.at(t, n)
        for i in range(n):
            veh = i + 1
            prev = None if recv_plan[i] is None else shift_plan(recv_plan[i], k - int(recv_stamp[i]), n_p)
            if drv.kind == "mpc":
                ud = None if kd == k else Uhp[kd, veh]
            else:
                ud = float(u_drv[i])
            res = ctrls[i].step(t, V[k, veh], V[k, veh - 1], G[k, veh], ud, prev)
            U[k, veh] = res.u
            Ud[k, veh] = res.u_driver
            Um[k, veh] = res.u_m
            Uhp[k, veh] = res.u_h_pred
            Al[k, veh] = res.alpha_h
            status[k, i] = STATUS_CODES.get(res.status, 2)
            plans[k, i] = res.plan
            if prev is not None:
                previews[k, i] = prev
        # upstream IDM vehicles
        if m:
            kd_up = k - r_up if k >= r_up else 0
            U[k, up] = idm_acceleration(V[kd_up, up], V[kd_up, n:nv - 1], G[kd_up, up], spec.idm)
            Ud[k, up] = U[k, up]
        # 6.-7. move
        U[k, 0] = a0[k]
        A[k, 0] = a0[k]
        X[k + 1, 0] = X[k, 0] + dt * v0[k]
        V[k + 1, 0] = v0[k + 1]
        X[k + 1, 1:], V[k + 1, 1:], A[k + 1, 1:] = spec.vehicle.step(X[k, 1:], V[k, 1:], A[k, 1:], U[k, 1:])
        G[k + 1, 1:] = X[k + 1, :-1] - X[k + 1, 1:] - L
        collision = Collision.detect(k + 1, dt, G[k + 1], V[k + 1])
        if collision is not None:
            k_end = k + 1
            break
    A[k_end, 0] = a0[k_end - 1]
    s_, c_ = slice(0, k_end + 1), slice(0, k_end)
    return SimResult(t=np.arange(k_end + 1) * dt, x=X[s_], v=V[s_], a=A[s_], gap=G[s_], u=U[c_],
                     u_driver=Ud[c_], u_machine=Um[c_], u_h_pred=Uhp[c_], alpha_h=Al[c_],
                     status=status[c_], plans=plans[c_], previews=previews[c_], n_cav=n, n_upstream=m,
                     initial_gaps=gaps0.copy(), collision=collision, n_steps_planned=N)


def simulate_follower(config: ControllerConfig, pred_speed, pred_plans=None, n_cav: int = 1, *,
                      schedule: Callable[[], AuthoritySchedule], driver: DriverModel | None = None,
                      vehicle: VehicleModel | None = None, vehicle_length: float = 5.0,
                      v2v_delay: int = 1, packet_loss: float = 0.0, initial_gaps=None,
                      initial_plans=None, alpha_init: float | None = None, seed: int | None = 0) -> SimResult:
    """Drive one CAV (or a chain of ``n_cav``) behind a synthetic predecessor.

    The predecessor (vehicle 0) moves with the given speeds and broadcasts the given plans; the
    CAVs run exactly the loop of :func:`simulate_platoon` (the same code). For the verification
    of the LTI model and of the FMU co-simulation.

    Parameters
    ----------
    config : ControllerConfig
        Shared controller of the CAVs.
    pred_speed : array_like (N+1,)
        Predecessor speed ``v_0(k)`` [m/s], ``k = 0 .. N``; its acceleration is
        ``(v_0(k+1) - v_0(k)) / dt``.
    pred_plans : array_like (N, K-1) or None
        Plan broadcast by the predecessor at step ``k`` [m/s^2] (delivered with ``v2v_delay`` and
        aligned by ``shift_plan``); ``None``: it sends nothing (``preview=None``).
    n_cav : int
        Number of CAVs behind it.
    schedule : callable () -> AuthoritySchedule
        Factory of the authority schedule.
    driver : DriverModel, optional
        Default: the MPC human with 0.8 s reaction delay.
    vehicle : VehicleModel, optional
        Default: the double integrator.
    vehicle_length : float
        ``L`` [m].
    v2v_delay, packet_loss, seed
        V2V delay [steps], loss probability [-], generator seed.
    initial_gaps : array_like (n_cav,), optional
        Gaps at step 0 [m]. Default: the equilibrium of ``alpha_init`` (default the schedule's
        ``alpha_h(0)``) at ``pred_speed[0]`` behind a predecessor that sends nothing.
    initial_plans : array_like (n_cav, K-1), optional
        V2V queue of the CAVs before step 0 [m/s^2] (default: the equilibrium plans with
        ``initial_gaps`` defaulted, zeros otherwise).

    Returns
    -------
    SimResult
        ``t`` (N+1,), ``x, v, a, gap`` (N+1, 1+n_cav), ``u, u_driver, u_machine, u_h_pred,
        alpha_h`` (N, 1+n_cav), ``plans, previews`` (N, n_cav, K-1), ``status``, ``collision``.
    """
    spec = PlatoonSpec(config=config, n_cav=n_cav, schedule=schedule,
                       driver=DriverModel() if driver is None else driver, vehicle=vehicle,
                       vehicle_length=vehicle_length, v2v_delay=v2v_delay, packet_loss=packet_loss,
                       n_upstream=0, seed=seed)
    v = np.asarray(pred_speed, dtype=float)
    if initial_gaps is None:
        a0 = schedule().alpha_h(0.0) if alpha_init is None else alpha_init
        initial_gaps, eq_plans = initial_conditions(spec, a0, float(v[0]))
        if initial_plans is None:
            initial_plans = eq_plans
    return simulate_platoon(spec, v, initial_gaps, initial_plans, pred_plans)
