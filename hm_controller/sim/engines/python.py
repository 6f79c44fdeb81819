"""The Python engine of the platoon loop, and the simulator's entry points.

:class:`PythonEngine` computes every agent of docs/simulation_loop.md in Python: the leader from
its sampled speeds, each CAV's driver (MPC human, IDM or recorded, with its reaction delay) and
:class:`~hm_controller.core.controller.SharedController`, the upstream IDM drivers, and the vehicles
(:class:`~hm_controller.sim.vehicles.VehicleModel`). The loop itself, the V2V link, the records
and the collision rule are those of :mod:`hm_controller.sim.loop`, which every engine shares.

Drivers perceive with a reaction delay of ``r`` steps: at step ``k`` they act on step
``max(k - r, 0)`` (the step-0 value before step ``r``). The MPC human that is the machine's
belief (``DriverModel.weights is None``) commands the controller's own prediction ``u_h_pred`` of
step ``max(k - r, 0)``; at a step that is its own perception step the controller is passed
``u_driver=None`` and uses that prediction directly. A true MPC driver with its own weights
``W_d`` (docs/conventions.md, section 8.1) commands its own Theorem 1 reaction, with ``W_d``, to
the machine plan and authority sequence of step ``max(k - r, 0)`` on the state measured then:
the engine keeps the last ``r + 1`` of each controller's ``(machine_plan, alphas)``. At ``k = 0``
with ``r >= 1`` no plan has reached the driver yet and the controller's prediction stands in (as
in the ``HumanDriver`` FMU, which receives the plan one step later); with ``r = 0`` the driver
answers the plan of the same step, and the engine fuses that answer (Eq. (6)).
"""

from __future__ import annotations

import logging
from typing import Callable

import numpy as np

from ...core.controller import ControllerConfig, SharedController
from ...core.dynamics import fuse
from ...core.human import reaction_of
from ...identify.identifier import BeliefAdaptation, DriverIdentifier, IdentificationRecord
from ...core.schedules import AuthoritySchedule
from ...validation import ParameterError
from ..drivers import DriverModel, idm_acceleration
from ..leader import SpeedProfile
from ..loop import STATUS_CODES, CavStep, Collision, Engine, Preview, Recorder, SimResult, run_platoon
from ..spec import PlatoonSpec, initial_conditions
from ..vehicles import VehicleModel

__all__ = ["STATUS_CODES", "Collision", "PlatoonSpec", "SimResult", "PythonEngine", "initial_conditions",
           "simulate_platoon", "simulate_follower"]

log = logging.getLogger(__name__)


class PythonEngine(Engine):
    """Every agent computed in Python.

    Parameters
    ----------
    spec : PlatoonSpec
        The platoon.
    leader : SpeedProfile or array_like (N+1,)
        The leader's speed profile, or its speeds ``v_0(k)`` at every step [m/s].
    n_steps : int
        Steps ``N`` (the profile is sampled at ``k dt``, ``k = 0 .. N``).
    leader_plans : array_like (N, K-1), optional
        Plans broadcast by the leader at each step [m/s^2] (default: it sends nothing).
    """

    name = "python"

    def __init__(self, spec: PlatoonSpec, leader, n_steps: int, leader_plans=None):
        self.spec = spec
        dt, n_p = spec.config.dt, spec.config.horizon - 1
        v0 = (leader.sample(dt, n_steps) if isinstance(leader, SpeedProfile)
              else np.asarray(leader, dtype=float))
        if (v0.ndim != 1 or v0.size != n_steps + 1 or not np.all(np.isfinite(v0)) or np.any(v0 < 0)):
            raise ParameterError(f"leader speeds must be {n_steps + 1} finite speeds >= 0 m/s, "
                                 f"got shape {v0.shape}")
        self.v0 = v0
        self.a0 = np.diff(v0) / dt
        self.lplans = None
        if leader_plans is not None:
            lp = np.asarray(leader_plans, dtype=float)
            if lp.shape != (n_steps, n_p) or not np.all(np.isfinite(lp)):
                raise ParameterError(f"leader_plans must be finite with shape ({n_steps}, {n_p}), got {lp.shape}")
            self.lplans = lp
        self.r = spec.driver.steps(dt)
        self.r_up = int(round(spec.upstream_reaction_delay / dt))
        self._drv_k, self._drv_u = -1, None
        self.n_steps = n_steps
        #: per CAV, the true MPC driver's own weights (``None``: the belief, the controller's
        #: prediction)
        mpc = spec.driver.kind == "mpc"
        self.w_true = [spec.driver.weights_of(i) if mpc else None for i in range(spec.n_cav)]
        if spec.identify is not None and mpc:
            # the driver stays the initial belief while identification changes the belief
            self.w_true = [spec.config.human if w is None else w for w in self.w_true]
        self.own = any(w is not None for w in self.w_true)
        self.idents = None

    @property
    def initial_speed(self) -> float:
        return float(self.v0[0])

    def start(self, rec: Recorder, initial_plans: np.ndarray) -> None:
        self.rec = rec
        spec = self.spec
        self.ctrls = [SharedController(spec.config, spec.schedule(), backend=spec.backend) for _ in range(spec.n_cav)]
        if self.own:
            # per CAV, (machine_plan, alphas) of the last r + 1 steps, slot k % (r + 1)
            self._seen = [[None] * (self.r + 1) for _ in range(spec.n_cav)]
            self._reactions: dict = {}
        if spec.identify is not None:
            cfg = spec.config
            self.idents = [DriverIdentifier(cfg.dt, cfg.horizon, cfg.human, spec.identify) for _ in range(spec.n_cav)]
            self.adapts = [BeliefAdaptation(spec.identify) for _ in range(spec.n_cav)]
            #: per step and CAV: ratio_v, ratio_g, gap_ref, delay [steps], max std of the estimate
            self.id_trace = np.full((self.n_steps, spec.n_cav, 5), np.nan)

    def leader(self, k: int) -> tuple:
        return float(self.a0[k]), (None if self.lplans is None else self.lplans[k])

    def _driver_commands(self, k: int):
        """IDM or recorded commands of all CAVs at step ``k`` (``None`` for the MPC human)."""
        if self._drv_k != k:
            drv, rec, n = self.spec.driver, self.rec, self.spec.n_cav
            kd = k - self.r if k >= self.r else 0
            cav = slice(1, n + 1)
            if drv.kind == "idm":
                self._drv_u = idm_acceleration(rec.v[kd, cav], rec.v[kd, 0:n], rec.gap[kd, cav], drv.idm)
            elif drv.kind == "recorded":
                self._drv_u = drv.recorded.at(k * self.spec.config.dt, n)
            self._drv_k = k
        return self._drv_u

    def _true_command(self, i: int, j: int) -> float:
        """The true driver's first Theorem 1 command (weights ``W_d``) for CAV ``i`` on step ``j``:
        its reaction to the machine plan and authority sequence computed at ``j``, on the state
        measured at ``j`` (docs/conventions.md, section 8.1) [m/s^2]."""
        rec, veh, cfg = self.rec, i + 1, self.spec.config
        U_m, alphas = self._seen[i][j % (self.r + 1)]
        x = (rec.v[j, veh - 1] - rec.v[j, veh], rec.gap[j, veh])
        if self.ctrls[i].backend == "c":
            from ...ccore.binding import human_first_command
            return human_first_command(cfg.dt, cfg.horizon, self.w_true[i], alphas, x, U_m)
        key = (self.w_true[i], alphas.tobytes())
        rx = self._reactions.get(key)
        if rx is None:
            if len(self._reactions) >= 64:
                self._reactions.clear()
            rx = self._reactions[key] = reaction_of(cfg.model, alphas, self.w_true[i])
        return rx.first_command(x, U_m)

    def cav_step(self, k: int, i: int, preview: Preview) -> CavStep:
        rec, veh = self.rec, i + 1
        kd = k - self.r if k >= self.r else 0
        if self.spec.driver.kind != "mpc":
            ud = float(self._driver_commands(k)[i])
        elif kd == k:
            ud = None
        elif self.w_true[i] is None:
            ud = rec.u_h_pred[kd, veh]
        else:
            ud = self._true_command(i, kd)
        res = self.ctrls[i].step(k * self.spec.config.dt, rec.v[k, veh], rec.v[k, veh - 1], rec.gap[k, veh],
                                 ud, preview.aligned)
        u, u_drv = res.u, res.u_driver
        if self.w_true[i] is not None:
            self._seen[i][k % (self.r + 1)] = (np.array(res.machine_plan, dtype=float),
                                               np.array(res.alphas, dtype=float))
            if self.r == 0:
                # the driver answers the plan of this very step; the machine's U_m does not depend
                # on the driver's command, only the fusion does (docs/conventions.md, section 2.3)
                u_drv = self._true_command(i, k)
                u = fuse(u_drv, res.u_m, res.alpha_h)
        if self.idents is not None:
            self._identify(k, i, res, u_drv)
        return CavStep(u=u, u_driver=u_drv, u_m=res.u_m, u_h_pred=res.u_h_pred,
                       alpha_h=res.alpha_h, status=STATUS_CODES.get(res.status, 2), plan=res.plan,
                       preview=preview.aligned)

    def _identify(self, k: int, i: int, res, u_drv: float) -> None:
        """Feed CAV ``i``'s identifier with step ``k`` and let its controller adopt the estimate
        (docs/identification.md, section 3)."""
        rec, veh, ctrl = self.rec, i + 1, self.ctrls[i]
        idf = self.idents[i]
        idf.observe((rec.v[k, veh - 1] - rec.v[k, veh], rec.gap[k, veh]), res.machine_plan, res.alphas, u_drv)
        est = idf.estimate
        self.id_trace[k, i] = (est.ratio_v, est.ratio_g, est.gap_ref, est.delay_steps, max(est.std))
        new = self.adapts[i].propose(k * self.spec.config.dt, est, ctrl.config.human)
        if new is not None:
            ctrl.set_human(new)

    def identification(self) -> IdentificationRecord | None:
        if self.idents is None:
            return None
        mpc = self.spec.driver.kind == "mpc"
        return IdentificationRecord(trace=self.id_trace, dt=self.spec.config.dt,
                                    true=tuple(self.w_true) if mpc else None, true_delay=self.r if mpc else None,
                                    beliefs=tuple(c.config.human for c in self.ctrls),
                                    belief_updates=tuple(a.count for a in self.adapts),
                                    first_adoption=tuple(a.first_at for a in self.adapts))

    def upstream_commands(self, k: int) -> np.ndarray:
        rec, n, nv = self.rec, self.spec.n_cav, self.spec.n_vehicles
        kd = k - self.r_up if k >= self.r_up else 0
        up = slice(n + 1, nv)
        return idm_acceleration(rec.v[kd, up], rec.v[kd, n:nv - 1], rec.gap[kd, up], self.spec.idm)

    def advance(self, k: int, u: np.ndarray) -> tuple:
        rec = self.rec
        x, v, a = np.empty_like(rec.x[k]), np.empty_like(rec.v[k]), np.zeros_like(rec.a[k])
        x[0] = rec.x[k, 0] + self.spec.vehicle.displacement(self.v0[k], self.v0[k + 1])
        v[0] = self.v0[k + 1]
        x[1:], v[1:], a[1:] = self.spec.vehicle.step(rec.x[k, 1:], rec.v[k, 1:], rec.a[k, 1:], u[1:])
        return x, v, a


def simulate_platoon(spec: PlatoonSpec, leader_speed, initial_gaps, initial_plans=None,
                     leader_plans=None) -> SimResult:
    """Run the platoon loop of docs/simulation_loop.md with the Python engine.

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
    v0 = np.asarray(leader_speed, dtype=float)
    if v0.ndim != 1 or v0.size < 2:
        raise ParameterError(f"leader_speed must be a 1-D array of >= 2 finite speeds >= 0 m/s, got shape {v0.shape}")
    engine = PythonEngine(spec, v0, v0.size - 1, leader_plans)
    return run_platoon(spec, engine, v0.size - 1, initial_gaps, initial_plans)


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
