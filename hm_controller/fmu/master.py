"""Co-simulation master for a whole platoon of FMUs, built on fmpy's FMU classes.

The platoon of ``docs/simulation_loop.md``: a ``Leader`` FMU, per CAV a ``HumanDriver``, an
``HMController`` and a ``Vehicle`` FMU, and per upstream human-driven vehicle a ``HumanDriver``
(IDM) and a ``Vehicle``. Parameters, initial conditions and the scenario come from the same
objects as ``hmcacc simulate`` (:mod:`hm_controller.sim.scenarios`), and the result is a
:class:`hm_controller.sim.platoon.SimResult`, so that the CSV and the measures are written by the
same code.

Coupling schemes (each FMU's output after ``doStep(t_k)`` is computed from the inputs set at
``t_k``; no FMU has direct feedthrough):

``sequential`` (default; reproduces the simulator exactly)
    Jacobi between vehicles, Gauss–Seidel inside a CAV. At each communication point ``t_k``:

    1. read the outputs ``x, v, a`` of the leader and of every vehicle (the step-``k`` states);
    2. V2V: deliver the plans broadcast at ``k - d`` (seeded i.i.d. losses, as the simulator);
    3. for each CAV ``i = 1 .. n``: set the driver's inputs (step-``k`` states of ``i`` and
       ``i - 1``; for the MPC human the machine plan and authority sequence its controller
       announced at ``k - 1``), ``doStep`` the driver, read its command; set the controller's
       inputs (states, driver command, aligned preview: ``plan_in``, ``plan_age``,
       ``plan_valid``), ``doStep`` it, read its outputs; set the vehicle's command, ``doStep`` it;
    4. for each upstream vehicle: driver ``doStep`` then vehicle ``doStep`` likewise;
    5. ``doStep`` the leader; a gap ``<= 0`` ends the run with a collision record.

``jacobi`` (what a generic fixed-step master such as libcosim does)
    At each ``t_k`` every FMU's inputs are set from the outputs all FMUs had at ``t_k`` and then
    every FMU steps. Each connection then delays by one step (the controller acts on the states
    of ``k - 1``, the vehicle on the controller's command of ``k - 1``): a different discrete
    system, used to compare with the independent master (:mod:`.ssp`).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..ccore.params import controller_params, driver_params, schedule_params
from ..controller import ControllerConfig, shift_plan
from ..schedules import (AuthoritySchedule, ConstantAuthority, DirectTakeover, GapAwareAuthority,
                         LinearGradient)
from ..sim.drivers import DriverModel
from ..sim.leader import ConstantSpeed, HardBrake, SinusoidSpeed, SpeedProfile, TableSpeed
from ..sim.platoon import STATUS_CODES, Collision, PlatoonSpec, SimResult, initial_conditions
from ..sim.vehicles import VehicleModel
from ..validation import ParameterError, check_int_range
from .build import MAX_HORIZON, ensure_built
from .fmi import Slave

__all__ = ["COUPLINGS", "Instance", "platoon_instances", "platoon_connections", "schedule_params", "controller_params", "vehicle_params", "driver_params",
           "leader_params", "PlatoonCosim", "cosimulate_platoon", "run_cosim_scenario"]

log = logging.getLogger(__name__)

COUPLINGS = ("sequential", "jacobi")


def vehicle_params(veh: VehicleModel, x0: float, v0: float) -> dict:
    """``Vehicle`` parameters from a :class:`~hm_controller.sim.vehicles.VehicleModel`."""
    return {"dt": veh.dt, "tau_a": veh.tau_a, "a_min": veh.a_min, "a_max": veh.a_max, "x0": x0, "v0": v0,
            "a0": 0.0, "n_substeps": 1}


def leader_params(profile: SpeedProfile, dt: float) -> dict:
    """``Leader`` parameters of a speed profile (:mod:`hm_controller.sim.leader`)."""
    if isinstance(profile, ConstantSpeed):
        return {"dt": dt, "profile": 0, "v_c": profile.v}
    if isinstance(profile, SinusoidSpeed):
        return {"dt": dt, "profile": 1, "v_c": profile.v_c, "amplitude": profile.amplitude,
                "period": profile.period, "t_start": profile.t_start, "n_periods": float(profile.n_periods),
                "lead_in": bool(getattr(profile, "lead_in", False))}
    if isinstance(profile, HardBrake):
        return {"dt": dt, "profile": 2, "v_c": profile.v_c, "t_brake": profile.t_brake, "decel": profile.decel,
                "v_end": profile.v_end}
    if isinstance(profile, TableSpeed):
        n = len(profile.time)
        if n > 64:
            raise ParameterError(f"leader profile table must have at most 64 rows for the Leader FMU, got {n}")
        tt = np.full(64, float(profile.time[-1]) + 1.0) + np.arange(64)
        tv = np.full(64, float(profile.v[-1]))
        tt[:n], tv[:n] = profile.time, profile.v
        return {"dt": dt, "profile": 3, "n_table": n, "table_time": tt, "table_speed": tv,
                "v_c": float(profile.v[0])}
    raise ParameterError(f"leader profile {type(profile).__name__} has no FMU equivalent")


@dataclass(frozen=True)
class Instance:
    """One FMU instance of the platoon: name, model and its start values (parameters, inputs)."""

    name: str
    model: str
    params: dict


def platoon_instances(spec: PlatoonSpec, profile: SpeedProfile, gaps0, plans0) -> list:
    """The FMU instances of a platoon with their parameters and initial inputs.

    Names: ``leader``; per CAV ``i``: ``driver{i}`` (absent for the recorded driver, which the
    master plays), ``controller{i}``, ``vehicle{i}``; per upstream vehicle ``j``: ``driver{j}``
    (IDM) and ``vehicle{j}``. Vehicle ``i`` starts at ``x_i = -sum_{l<=i}(gap_l + L)`` [m] with
    the leader's initial speed; each controller's ``plan_out`` starts at its initial plan.
    """
    cfg, L, n, m = spec.config, spec.vehicle_length, spec.n_cav, spec.n_upstream
    dt = cfg.dt
    v0 = float(profile.speed(np.array([0.0]))[0])
    x0 = np.concatenate([[0.0], -np.cumsum(np.asarray(gaps0, dtype=float) + L)])
    state = lambda i: {"speed": v0, "pred_speed": v0, "position": float(x0[i]),  # noqa: E731
                       "pred_position": float(x0[i - 1])}
    out = [Instance("leader", "Leader", leader_params(profile, dt))]
    for i in range(1, n + 1):
        if spec.driver.kind in ("mpc", "idm"):
            p = driver_params(spec.driver.kind, spec.driver.reaction_delay, cfg, L, spec.driver.idm or spec.idm)
            out.append(Instance(f"driver{i}", "HumanDriver", {**p, **state(i)}))
        p = controller_params(cfg, spec.schedule(), L, plans0[i - 1])
        p.update(state(i), plan_valid=i >= 2, plan_age=1)
        out.append(Instance(f"controller{i}", "HMController", p))
        out.append(Instance(f"vehicle{i}", "Vehicle", vehicle_params(spec.vehicle, float(x0[i]), v0)))
    for j in range(n + 1, n + m + 1):
        p = driver_params("idm", spec.upstream_reaction_delay, cfg, L, spec.idm)
        out.append(Instance(f"driver{j}", "HumanDriver", {**p, **state(j)}))
        out.append(Instance(f"vehicle{j}", "Vehicle", vehicle_params(spec.vehicle, float(x0[j]), v0)))
    return out


def platoon_connections(spec: PlatoonSpec) -> list:
    """Direct connections ``(from instance, output, to instance, input)`` of the platoon.

    What a generic master (the ``jacobi`` coupling, the SSP export) uses: each vehicle's
    ``x, v`` feed its own and its follower's driver and controller; the driver's ``u`` and
    ``u_valid`` feed the controller; the controller's ``u`` feeds the vehicle and its
    ``machine_plan, alpha_plan`` the MPC driver; ``plan_out`` of CAV ``i - 1`` feeds ``plan_in``
    of CAV ``i`` (V2V delay of one step); an upstream driver's ``u`` feeds its vehicle.
    """
    if spec.driver.kind == "recorded":
        raise ParameterError("the recorded driver has no FMU: it needs the sequential coupling")
    n, m = spec.n_cav, spec.n_upstream
    veh = lambda i: "leader" if i == 0 else f"vehicle{i}"  # noqa: E731
    out = []
    for i in range(1, n + m + 1):
        targets = [f"driver{i}"] + ([f"controller{i}"] if i <= n else [])
        for tgt in targets:
            out += [(veh(i), "v", tgt, "speed"), (veh(i), "x", tgt, "position"),
                    (veh(i - 1), "v", tgt, "pred_speed"), (veh(i - 1), "x", tgt, "pred_position")]
        if i <= n:
            out += [(f"driver{i}", "u", f"controller{i}", "u_driver"),
                    (f"driver{i}", "u_valid", f"controller{i}", "driver_active"),
                    (f"controller{i}", "u", f"vehicle{i}", "u")]
            if spec.driver.kind == "mpc":
                out += [(f"controller{i}", "machine_plan", f"driver{i}", "machine_plan"),
                        (f"controller{i}", "alpha_plan", f"driver{i}", "alpha_plan")]
            if i >= 2:
                out.append((f"controller{i - 1}", "plan_out", f"controller{i}", "plan_in"))
        else:
            out.append((f"driver{i}", "u", f"vehicle{i}", "u"))
    return out


@dataclass
class _CAV:
    driver: Slave | None
    ctrl: Slave
    veh: Slave
    drv_in: object = None
    drv_plan_in: object = None
    drv_out_r: object = None
    drv_out_b: object = None
    c_in_r: object = None
    c_in_b: object = None
    c_in_i: object = None
    c_out_r: object = None
    c_out_i: object = None
    v_in: object = None
    v_out: object = None


class PlatoonCosim:
    """The FMUs of one platoon and the master loop (see the module docstring).

    Parameters
    ----------
    spec : PlatoonSpec
        The platoon (controller, drivers, vehicles, V2V, upstream traffic), as for the simulator.
    profile : SpeedProfile
        The leader's speed profile.
    initial_gaps : array_like (n + m,)
        Gaps at step 0 [m].
    initial_plans : array_like (n, K-1), optional
        Plans in the V2V queue before step 0 [m/s^2].
    fmi_version : int
        2 or 3.
    coupling : str
        ``"sequential"`` or ``"jacobi"``.
    fmu_dir : Path, optional
        Where the FMUs are (built there if missing or stale); default ``build/fmu``.
    """

    def __init__(self, spec: PlatoonSpec, profile: SpeedProfile, initial_gaps, initial_plans=None,
                 fmi_version: int = 2, coupling: str = "sequential", fmu_dir: Path | None = None):
        if coupling not in COUPLINGS:
            raise ParameterError(f"coupling must be one of {', '.join(COUPLINGS)}, got {coupling!r}")
        if fmi_version not in (2, 3):
            raise ParameterError(f"fmi version must be 2 or 3, got {fmi_version!r}")
        self.spec, self.profile, self.coupling, self.version = spec, profile, coupling, fmi_version
        cfg = spec.config
        self.dt, self.n_p = cfg.dt, cfg.horizon - 1
        n, m = spec.n_cav, spec.n_upstream
        self.gaps0 = np.asarray(initial_gaps, dtype=float)
        if self.gaps0.shape != (n + m,) or not np.all(np.isfinite(self.gaps0)) or np.any(self.gaps0 <= 0):
            raise ParameterError(f"initial_gaps must be {n + m} finite gaps > 0 m, got {self.gaps0!r}")
        self.plans0 = (np.zeros((n, self.n_p)) if initial_plans is None
                       else np.asarray(initial_plans, dtype=float))
        if self.plans0.shape != (n, self.n_p):
            raise ParameterError(f"initial_plans must have shape ({n}, {self.n_p}), got {self.plans0.shape}")
        if spec.driver.kind == "recorded" and coupling == "jacobi":
            raise ParameterError("the recorded driver needs the sequential coupling (the master plays it)")
        if coupling == "jacobi" and (spec.v2v_delay != 1 or spec.packet_loss > 0):
            raise ParameterError("the jacobi coupling connects plans directly: v2v_delay must be 1 and "
                                 "packet_loss 0")
        paths = {name: ensure_built(name, fmi_version, fmu_dir)
                 for name in ("Leader", "Vehicle", "HumanDriver", "HMController")}
        self.paths = paths
        self.instances = platoon_instances(spec, profile, self.gaps0, self.plans0)
        self.x0 = np.concatenate([[0.0], -np.cumsum(self.gaps0 + spec.vehicle_length)])
        slaves = {}
        for inst in self.instances:
            s = Slave(paths[inst.model], inst.name)
            s.initialize(inst.params)
            slaves[inst.name] = s
        self.by_name = slaves
        self.leader = slaves["leader"]
        self.cavs = [self._channels(_CAV(slaves.get(f"driver{i}"), slaves[f"controller{i}"], slaves[f"vehicle{i}"]))
                     for i in range(1, n + 1)]
        self.ups = [self._channels(_CAV(slaves[f"driver{j}"], None, slaves[f"vehicle{j}"]))
                    for j in range(n + 1, n + m + 1)]
        self.connections = ([(slaves[a], va, slaves[b], vb) for a, va, b, vb in platoon_connections(spec)]
                            if coupling == "jacobi" else [])
        self.l_out = self.leader.channel(["x", "v", "a"])

    def _channels(self, c: _CAV) -> _CAV:
        state = ["speed", "pred_speed", "position", "pred_position"]
        if c.driver is not None:
            c.drv_in = c.driver.channel(state, write=True)
            c.drv_plan_in = c.driver.channel(["machine_plan", "alpha_plan"], write=True)
            c.drv_out_r = c.driver.channel(["u"])
            c.drv_out_b = c.driver.channel(["u_valid"], "Boolean")
        if c.ctrl is not None:
            c.c_in_r = c.ctrl.channel(state + ["u_driver", "plan_in"], write=True)
            c.c_in_b = c.ctrl.channel(["driver_active", "plan_valid"], "Boolean", write=True)
            c.c_in_i = c.ctrl.channel(["plan_age"], "Int32", write=True)
            c.c_out_r = c.ctrl.channel(["u", "u_m", "u_h_pred", "u_driver_used", "alpha_h", "plan_out",
                                        "machine_plan", "alpha_plan"])
            c.c_out_i = c.ctrl.channel(["qp_status"], "Int32")
        c.v_in = c.veh.channel(["u"], write=True)
        c.v_out = c.veh.channel(["x", "v", "a"])
        return c

    def slaves(self) -> list:
        """Every FMU instance of the platoon."""
        out = [self.leader]
        for c in self.cavs + self.ups:
            out += [s for s in (c.driver, c.ctrl, c.veh) if s is not None]
        return out

    def free(self) -> None:
        """Free every instance."""
        for s in self.slaves():
            s.free()

    def run(self, n_steps: int) -> SimResult:
        """Run ``n_steps`` steps (fewer after a collision) and return the trajectories."""
        n_steps = check_int_range("n_steps", n_steps, 1)
        spec, dt, n_p = self.spec, self.dt, self.n_p
        n, m = spec.n_cav, spec.n_upstream
        nv, N, L, d = 1 + n + m, n_steps, spec.vehicle_length, spec.v2v_delay
        r = spec.driver.steps(dt)
        r_up = int(round(spec.upstream_reaction_delay / dt))
        if r >= N or (m and r_up >= N) or d >= N:
            raise ParameterError(f"reaction and V2V delays ({max(r, r_up, d)} steps) must be shorter than the "
                                 f"run ({N} steps)")
        X, V, A = np.empty((N + 1, nv)), np.empty((N + 1, nv)), np.zeros((N + 1, nv))
        G = np.full((N + 1, nv), np.nan)
        U, Ud, Um, Uhp, Al = (np.full((N, nv), np.nan) for _ in range(5))
        status = np.zeros((N, n), dtype=np.int8)
        plans = np.zeros((N, n, n_p))
        previews = np.zeros((N, n, n_p))
        X[0], V[0], A[0] = self.x0, self.leader.get("v"), 0.0
        G[0, 1:] = self.gaps0
        rng = np.random.default_rng(spec.seed)
        lost = (rng.random((N, n)) < spec.packet_loss) if spec.packet_loss > 0 else np.zeros((N, n), bool)
        recv_plan = [None] + [self.plans0[s] for s in range(n - 1)]
        recv_stamp = np.full(n, -d)
        rec = spec.driver.recorded
        Np = MAX_HORIZON - 1
        pad = np.zeros(Np)
        last_ctrl = [np.zeros(5 + 3 * Np) for _ in range(n)]  # controller outputs of the previous step
        for i, c in enumerate(self.cavs):
            last_ctrl[i][5:5 + Np] = c.ctrl.get("plan_out")
        collision, k_end = None, N
        slaves = self.slaves()
        for k in range(N):
            t = k * dt
            if self.coupling == "sequential":
                j = k - d
                if j >= 0:
                    for s in range(1, n):
                        if not lost[j, s]:
                            recv_plan[s] = plans[j, s - 1]
                            recv_stamp[s] = j
                for i, c in enumerate(self.cavs):
                    veh = i + 1
                    st = (V[k, veh], V[k, veh - 1], X[k, veh], X[k, veh - 1])
                    if c.driver is not None:
                        c.drv_in.write(st)
                        if spec.driver.kind == "mpc":
                            lc = last_ctrl[i]
                            c.drv_plan_in.write(np.concatenate([lc[5 + Np:5 + 2 * Np], lc[5 + 2 * Np:5 + 3 * Np]]))
                        c.driver.do_step(dt, t)
                        ud, active = c.drv_out_r.read()[0], bool(c.drv_out_b.read()[0])
                    else:
                        ud, active = float(rec.at(t, n)[i]), True
                    if recv_plan[i] is None:
                        valid, age, raw = False, 0, pad
                    else:
                        valid, age = True, int(k - recv_stamp[i])
                        raw = pad.copy()
                        raw[:n_p] = recv_plan[i]
                        previews[k, i] = shift_plan(recv_plan[i], age, n_p)
                    c.c_in_r.write((*st, ud, *raw))
                    c.c_in_b.write((active, valid))
                    c.c_in_i.write((age,))
                    c.ctrl.do_step(dt, t)
                    out = np.asarray(c.c_out_r.read())
                    last_ctrl[i] = out
                    self._record(k, i, out, c, U, Ud, Um, Uhp, Al, status, plans)
                    c.v_in.write((out[0],))
                    c.veh.do_step(dt, t)
                for jj, c in enumerate(self.ups):
                    veh = n + 1 + jj
                    c.drv_in.write((V[k, veh], V[k, veh - 1], X[k, veh], X[k, veh - 1]))
                    c.driver.do_step(dt, t)
                    u = c.drv_out_r.read()[0]
                    U[k, veh] = Ud[k, veh] = u
                    c.v_in.write((u,))
                    c.veh.do_step(dt, t)
                U[k, 0] = A[k, 0] = self.l_out.read()[2]
                self.leader.do_step(dt, t)
            else:
                self._jacobi_step(k, t, X, V, U, Ud, Um, Uhp, Al, status, plans, previews, last_ctrl, A)
                for s in slaves:
                    s.do_step(dt, t)
            X[k + 1, 0], V[k + 1, 0], _ = self.l_out.read()
            for i, c in enumerate(self.cavs + self.ups):
                X[k + 1, i + 1], V[k + 1, i + 1], A[k + 1, i + 1] = c.v_out.read()
            G[k + 1, 1:] = X[k + 1, :-1] - X[k + 1, 1:] - L
            collision = Collision.detect(k + 1, dt, G[k + 1], V[k + 1])
            if collision is not None:
                k_end = k + 1
                break
        A[k_end, 0] = A[k_end - 1, 0]
        s_, c_ = slice(0, k_end + 1), slice(0, k_end)
        return SimResult(t=np.arange(k_end + 1) * dt, x=X[s_], v=V[s_], a=A[s_], gap=G[s_], u=U[c_],
                         u_driver=Ud[c_], u_machine=Um[c_], u_h_pred=Uhp[c_], alpha_h=Al[c_],
                         status=status[c_], plans=plans[c_], previews=previews[c_], n_cav=n, n_upstream=m,
                         initial_gaps=self.gaps0.copy(), collision=collision, n_steps_planned=N,
                         meta={"fmi_version": self.version, "coupling": self.coupling, "master": "fmpy"})

    def _record(self, k, i, out, c, U, Ud, Um, Uhp, Al, status, plans):
        veh, n_p = i + 1, self.n_p
        U[k, veh], Um[k, veh], Uhp[k, veh], Ud[k, veh], Al[k, veh] = out[:5]
        plans[k, i] = out[5:5 + n_p]
        status[k, i] = int(c.c_out_i.read()[0])

    def _jacobi_step(self, k, t, X, V, U, Ud, Um, Uhp, Al, status, plans, previews, last_ctrl, A):
        """Set every input from the outputs all FMUs had at t_k (what a generic fixed-step master
        does), by the connection list that the SSP export writes too."""
        n_p = self.n_p
        for i, c in enumerate(self.cavs):
            out = np.asarray(c.c_out_r.read())
            self._record(k, i, out, c, U, Ud, Um, Uhp, Al, status, plans)
            if i >= 1:
                previews[k, i] = shift_plan(plans[k, i - 1], 1, n_p)
        for jj, c in enumerate(self.ups):
            veh = self.spec.n_cav + 1 + jj
            U[k, veh] = Ud[k, veh] = c.drv_out_r.read()[0]
        U[k, 0] = A[k, 0] = self.l_out.read()[2]
        values = [(dst, vd, src.get(vs)) for src, vs, dst, vd in self.connections]
        for dst, vd, val in values:
            dst.set(vd, val)


def cosimulate_platoon(spec: PlatoonSpec, profile: SpeedProfile, n_steps: int, initial_gaps,
                       initial_plans=None, fmi_version: int = 2, coupling: str = "sequential",
                       fmu_dir: Path | None = None) -> SimResult:
    """Build the platoon's FMUs, run ``n_steps`` and free them (see :class:`PlatoonCosim`)."""
    cos = PlatoonCosim(spec, profile, initial_gaps, initial_plans, fmi_version, coupling, fmu_dir)
    try:
        return cos.run(n_steps)
    finally:
        cos.free()


def run_cosim_scenario(preset, scenario, fmi_version: int = 2, coupling: str = "sequential",
                       fmu_dir: Path | None = None, **overrides) -> SimResult:
    """The FMU co-simulation of a scenario, set up exactly as
    :func:`hm_controller.sim.scenarios.run_scenario` (same spec, initial equilibrium, leader)."""
    from ..sim.scenarios import build_spec
    spec = build_spec(preset, schedule=scenario.schedule, **overrides)
    n_steps = int(round(scenario.duration / preset.dt))
    if n_steps < 2:
        raise ParameterError(f"duration must be at least 2 steps ({2 * preset.dt} s), got {scenario.duration}")
    v0 = scenario.leader.sample(preset.dt, 1)
    if not v0[0] > 0:
        raise ParameterError(f"the leader's initial speed must be > 0 m/s, got {v0[0]}")
    if spec.n_upstream and v0[0] >= spec.idm.v0:
        raise ParameterError(f"the leader's initial speed must be below idm.v0 = {spec.idm.v0} m/s, got {v0[0]}")
    gaps, plans = initial_conditions(spec, scenario.alpha_init, float(v0[0]))
    res = cosimulate_platoon(spec, scenario.leader, n_steps, gaps, plans, fmi_version, coupling, fmu_dir)
    res.meta.update(scenario=scenario.name, case=scenario.case, preset=preset.name,
                    cruise_speed=float(v0[0]), alpha_init=scenario.alpha_init)
    return res
