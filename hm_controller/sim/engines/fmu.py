"""Co-simulation master for a whole platoon of FMUs, built on fmpy's FMU classes.

The platoon of ``docs/simulation_loop.md``: a ``Leader`` FMU, per CAV a ``HumanDriver``, an
``HMController`` and a ``Vehicle`` FMU, and per upstream human-driven vehicle a ``HumanDriver``
(IDM) and a ``Vehicle``. Parameters, initial conditions and the scenario come from the same
objects as ``hmcacc simulate`` (:mod:`hm_controller.studies.scenarios`), and the result is a
:class:`hm_controller.sim.loop.SimResult`, so that the CSV and the measures are written by the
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
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...core.controller import shift_plan
from ..leader import SpeedProfile
from ..loop import CavStep, Engine, EngineOption, EngineSetup, Preview, Recorder, SimResult, run_platoon
from ..spec import PlatoonSpec
from ...validation import ParameterError
from ...fmu.build import MAX_HORIZON, ensure_built
from ...fmu.fmi import Channel, Slave
from ...fmu.foreign import ForeignAgent, bind_all, load_map
from ...fmu.ssp_import import import_ssp
from ...fmu.platoon import platoon_connections, platoon_instances

__all__ = ["COUPLINGS", "FOREIGN_ROLES", "FmuEngine", "foreign_setup", "cosimulate_platoon"]

log = logging.getLogger(__name__)

COUPLINGS = ("sequential", "jacobi")
#: The roles a user's own FMU can take (``--<role>-fmu``).
FOREIGN_ROLES = ("vehicle", "driver", "leader")


def foreign_setup(opts: dict, dt: float) -> EngineSetup:
    """Replace the foreign-FMU options (``vehicle_fmu``, ``driver_fmu``, ``leader_fmu``, ``fmu_map``,
    ``ssp``) of the FMU engine's keyword options by its ``foreign`` bindings, checked against the
    FMUs (:func:`hm_controller.fmu.foreign.bind_all`) before the run; an SSP also fixes the
    platoon's size (``n_cav``, ``n_upstream``). ``dt`` [s] is the control interval."""
    opts = dict(opts)
    fmus = {r: opts.pop(f"{r}_fmu", None) for r in FOREIGN_ROLES}
    map_path, ssp = opts.pop("fmu_map", None), opts.pop("ssp", None)
    if ssp is not None:
        if map_path is not None or any(fmus.values()):
            raise ParameterError("--ssp names its own FMUs and connections: it cannot be combined with "
                                 "--vehicle-fmu, --driver-fmu, --leader-fmu or --fmu-map")
        imp = import_ssp(ssp, dt)
        opts["foreign"] = imp.bindings
        return EngineSetup(opts, {"n_cav": imp.n_cav, "n_upstream": imp.n_upstream})
    if map_path is None and not any(fmus.values()):
        return EngineSetup(opts)
    if map_path is None:
        given = ", ".join(f"--{r}-fmu" for r, p in fmus.items() if p)
        raise ParameterError(f"{given} need{'s' if ',' not in given else ''} a variable map (--fmu-map MAP.toml)")
    opts["foreign"] = bind_all(fmus, load_map(map_path), dt)
    return EngineSetup(opts)


class _Active:
    """The ``u_valid`` of a foreign driver: its command is always active."""

    @staticmethod
    def read():
        return [True]


@dataclass
class _Agent:
    """The FMU instances of one vehicle and their pre-built channels (``None`` where absent)."""

    driver: Slave | None
    ctrl: Slave | None
    veh: Slave
    drv_in: Channel | None = None
    drv_plan_in: Channel | None = None
    drv_out: Channel | None = None
    drv_valid: Channel | None = None
    c_in: Channel | None = None
    c_in_b: Channel | None = None
    c_in_i: Channel | None = None
    c_out: Channel | None = None
    c_status: Channel | None = None
    v_in: Channel | None = None
    v_out: Channel | None = None


#: Inputs of a driver or controller that carry the step-``k`` states, in this order.
_STATE_IN = ("speed", "pred_speed", "position", "pred_position")
#: Outputs of the controller that the loop records.
_CTRL_OUT = ("u", "u_m", "u_h_pred", "u_driver_used", "alpha_h", "plan_out", "machine_plan", "alpha_plan")


class FmuEngine(Engine):
    """The agents as FMUs, driven by fmpy (the module docstring gives both couplings).

    Parameters
    ----------
    spec : PlatoonSpec
        The platoon (controller, drivers, vehicles, V2V, upstream traffic), as for the simulator.
    leader : SpeedProfile
        The leader's speed profile (the ``Leader`` FMU implements it).
    n_steps : int
        Steps to run.
    fmi_version : int
        2 or 3.
    coupling : str
        ``"sequential"`` or ``"jacobi"``.
    fmu_dir : Path, optional
        Where the FMUs are (built there if missing or stale); default
        :func:`~hm_controller.fmu.build.default_build_dir`.
    foreign : dict, optional
        A user's own FMUs: role (``vehicle``, ``driver``, ``leader``) -> a
        :class:`~hm_controller.fmu.foreign.Binding` (:func:`~hm_controller.fmu.foreign.bind_all`);
        they replace hmcacc's FMU of that role (:mod:`hm_controller.fmu.foreign`). Sequential
        coupling only.
    """

    name = "fmu"
    OPTIONS = (
        EngineOption("--fmi", "fmi_version", "fmu engine: FMI version of the FMUs (default 2)", type=int, choices=(2, 3)),
        EngineOption("--coupling", "coupling", "fmu engine: master algorithm (default sequential: the simulator's "
                     "semantics)", choices=COUPLINGS),
        EngineOption("--fmu-dir", "fmu_dir", "fmu engine: directory of the FMUs (built there if stale)"),
        *(EngineOption(f"--{role}-fmu", f"{role}_fmu", f"fmu engine: your own {role} FMU (FMI 2/3 co-simulation) in "
                       f"place of hmcacc's, its variables named by the [{role}] table of --fmu-map",
                       metavar=f"{role.upper()}.fmu") for role in FOREIGN_ROLES),
        EngineOption("--fmu-map", "fmu_map", "fmu engine: the variable map of the --*-fmu FMUs (TOML, one table per "
                     "role; docs/fmu.md)", metavar="MAP.toml"),
        EngineOption("--ssp", "ssp", "fmu engine: run a platoon SSP (the structure 'hmcacc fmu ssp' writes, with your "
                     "own FMUs substituted)", metavar="SYSTEM.ssp"),
    )

    @classmethod
    def setup(cls, given: dict, dt: float) -> EngineSetup:
        """The keyword options of the FMU engine: ``--fmu-dir`` as a directory, and the foreign FMUs
        (``--vehicle-fmu``, ``--driver-fmu``, ``--leader-fmu`` with ``--fmu-map``, or ``--ssp``) bound
        and checked against the FMUs before the run (:func:`foreign_setup`)."""
        opts = {o.key: v for o, v in given.items()}
        if "fmu_dir" in opts:
            d = Path(opts["fmu_dir"])
            if d.exists() and not d.is_dir():
                raise ParameterError(f"--fmu-dir must be a directory, got the file {str(d)!r}")
            opts["fmu_dir"] = d
        return foreign_setup(opts, dt)

    def __init__(self, spec: PlatoonSpec, leader: SpeedProfile, n_steps: int, fmi_version: int = 2,
                 coupling: str = "sequential", fmu_dir: Path | None = None, foreign: dict | None = None):
        if coupling not in COUPLINGS:
            raise ParameterError(f"coupling must be one of {', '.join(COUPLINGS)}, got {coupling!r}")
        if fmi_version not in (2, 3):
            raise ParameterError(f"fmi version must be 2 or 3, got {fmi_version!r}")
        if not isinstance(leader, SpeedProfile):
            raise ParameterError(f"the FMU engine needs a leader SpeedProfile, got {type(leader).__name__}")
        if spec.vehicle.position_update != "euler":
            raise ParameterError("the Vehicle and Leader FMUs move with x(k+1) = x(k) + dt v(k) only: "
                                 f"position_update must be 'euler' on the FMU engine, got "
                                 f"{spec.vehicle.position_update!r}")
        if spec.identify is not None:
            raise ParameterError("identification (--identify) runs on the Python engine only: the HMController "
                                 "FMU has no identifier (docs/identification.md, section 5)")
        drv = spec.driver
        own = [drv.weights_of(i) for i in range(spec.n_cav)] if drv.kind == "mpc" else []
        if any(w is not None and w != spec.config.human for w in own) and drv.steps(spec.config.dt) == 0:
            raise ParameterError("a true MPC driver apart from the belief needs a reaction delay of at least one "
                                 "step (round(reaction_delay / dt) >= 1) on the FMU engine: the HumanDriver FMU "
                                 "receives the machine plan one step later, so with no delay it cannot answer it "
                                 f"(got reaction_delay = {drv.reaction_delay} s, dt = {spec.config.dt} s)")
        if spec.driver.kind == "recorded" and coupling == "jacobi":
            raise ParameterError("the recorded driver needs the sequential coupling (the master plays it)")
        if coupling == "jacobi" and (spec.v2v_delay != 1 or spec.packet_loss > 0):
            raise ParameterError("the jacobi coupling connects plans directly: v2v_delay must be 1 and "
                                 f"packet_loss 0, got {spec.v2v_delay} and {spec.packet_loss}")
        self.foreign = dict(foreign or {})
        if self.foreign:
            if coupling != "sequential":
                raise ParameterError(f"foreign FMUs need the sequential coupling, got {coupling!r}")
            if "driver" in self.foreign and spec.driver.kind == "recorded":
                raise ParameterError("a driver FMU replaces the CAVs' drivers: it cannot be combined with the "
                                     "recorded driver")
            for role, b in self.foreign.items():
                if b.map.role != role:
                    raise ParameterError(f"the {role} FMU is bound to the map's [{b.map.role}] table")
        self.spec, self.profile, self.coupling, self.version = spec, leader, coupling, fmi_version
        self.fmu_dir = fmu_dir
        self.n_p = spec.config.horizon - 1
        self._slaves: list = []
        self._foreign_leader = None

    def _leader_agent(self) -> ForeignAgent:
        """The foreign leader, instantiated and initialised once (its speed at ``t = 0`` is the
        platoon's initial speed)."""
        if self._foreign_leader is None:
            self._foreign_leader = ForeignAgent(self.foreign["leader"], "leader",
                                                outputs=("position", "speed", "acceleration"), x0=0.0)
            self._slaves.append(self._foreign_leader)
        return self._foreign_leader

    @property
    def initial_speed(self) -> float:
        if "leader" in self.foreign:
            return float(self._leader_agent().read()[1])
        return float(self.profile.speed(np.array([0.0]))[0])

    def start(self, rec: Recorder, initial_plans: np.ndarray) -> None:
        spec, n, m = self.spec, self.spec.n_cav, self.spec.n_upstream
        self.rec = rec
        foreign = self.foreign
        insts = platoon_instances(spec, self.profile, rec.initial_gaps, initial_plans)
        cav_drivers = {f"driver{i}" for i in range(1, n + 1)}
        replaced = lambda inst: ((inst.model == "Vehicle" and "vehicle" in foreign)  # noqa: E731
                                 or (inst.name in cav_drivers and "driver" in foreign)
                                 or (inst.model == "Leader" and "leader" in foreign))
        paths = {name: ensure_built(name, self.version, self.fmu_dir)
                 for name in sorted({inst.model for inst in insts if not replaced(inst)})}
        slaves = {}
        v0 = rec.v[0, 0]
        for inst in insts:
            if replaced(inst):
                if inst.model == "Vehicle":
                    s = ForeignAgent(foreign["vehicle"], inst.name, inputs=("u",),
                                     outputs=("position", "speed", "acceleration"), x0=inst.params["x0"], v0=v0)
                elif inst.model == "Leader":
                    slaves[inst.name] = self._leader_agent()
                    continue
                else:
                    s = ForeignAgent(foreign["driver"], inst.name,
                                     inputs=(*_STATE_IN, "gap"), outputs=("u",))
                self._slaves.append(s)
            else:
                s = Slave(paths[inst.model], inst.name)
                self._slaves.append(s)
                s.initialize(inst.params)
            slaves[inst.name] = s
        self.leader_fmu = slaves["leader"]
        self.l_out = (self.leader_fmu if "leader" in foreign else self.leader_fmu.channel(["x", "v", "a"]))
        self.cavs = [self._channels(_Agent(slaves.get(f"driver{i}"), slaves[f"controller{i}"], slaves[f"vehicle{i}"]))
                     for i in range(1, n + 1)]
        self.ups = [self._channels(_Agent(slaves[f"driver{j}"], None, slaves[f"vehicle{j}"]))
                    for j in range(n + 1, n + m + 1)]
        self.connections = ([(slaves[a], va, slaves[b], vb) for a, va, b, vb in platoon_connections(spec)]
                            if self.coupling == "jacobi" else [])
        # controller outputs of the previous step (the MPC driver answers the announced plan)
        self.last_out = [np.zeros(c.c_out.n_values) for c in self.cavs]
        self._pad = np.zeros(MAX_HORIZON - 1)

    @staticmethod
    def _channels(c: _Agent) -> _Agent:
        if isinstance(c.driver, ForeignAgent):
            c.drv_in, c.drv_out, c.drv_valid = c.driver, c.driver, _Active()
        elif c.driver is not None:
            c.drv_in = c.driver.channel(_STATE_IN, write=True)
            c.drv_plan_in = c.driver.channel(["machine_plan", "alpha_plan"], write=True)
            c.drv_out = c.driver.channel(["u"])
            c.drv_valid = c.driver.channel(["u_valid"], "Boolean")
        if c.ctrl is not None:
            c.c_in = c.ctrl.channel([*_STATE_IN, "u_driver", "plan_in"], write=True)
            c.c_in_b = c.ctrl.channel(["driver_active", "plan_valid"], "Boolean", write=True)
            c.c_in_i = c.ctrl.channel(["plan_age"], "Int32", write=True)
            c.c_out = c.ctrl.channel(_CTRL_OUT)
            c.c_status = c.ctrl.channel(["qp_status"], "Int32")
        if isinstance(c.veh, ForeignAgent):
            c.v_in = c.v_out = c.veh
        else:
            c.v_in = c.veh.channel(["u"], write=True)
            c.v_out = c.veh.channel(["x", "v", "a"])
        return c

    def close(self) -> None:
        for s in self._slaves:
            s.free()
        self._slaves = []
        self._foreign_leader = None

    def meta(self) -> dict:
        out = {"engine": self.name, "fmi_version": self.version, "coupling": self.coupling, "master": "fmpy"}
        if self.foreign:
            out["foreign_fmus"] = {role: str(b.path) for role, b in self.foreign.items()}
        return out

    def leader(self, k: int) -> tuple:
        return float(self.l_out.read()[2]), None

    def _states(self, k: int, veh: int) -> tuple:
        rec = self.rec
        return rec.v[k, veh], rec.v[k, veh - 1], rec.x[k, veh], rec.x[k, veh - 1]

    def _step_of(self, c: _Agent, out: np.ndarray, preview) -> CavStep:
        sl = c.c_out.slices
        return CavStep(u=float(out[sl["u"]][0]), u_driver=float(out[sl["u_driver_used"]][0]),
                       u_m=float(out[sl["u_m"]][0]), u_h_pred=float(out[sl["u_h_pred"]][0]),
                       alpha_h=float(out[sl["alpha_h"]][0]), status=int(c.c_status.read()[0]),
                       plan=out[sl["plan_out"]][:self.n_p].copy(), preview=preview)

    def cav_step(self, k: int, i: int, preview: Preview) -> CavStep:
        c = self.cavs[i]
        if self.coupling == "jacobi":
            # the outputs computed at k - 1 from the inputs set then; the inputs of step k are set
            # by advance() from the outputs every FMU has now
            prev = None
            if i >= 1:
                sl = self.cavs[i - 1].c_out.slices["plan_out"]
                prev = shift_plan(self.cavs[i - 1].c_out.read()[sl][:self.n_p], 1, self.n_p)
            return self._step_of(c, c.c_out.read(), prev)
        t, st = k * self.spec.config.dt, self._states(k, i + 1)
        if isinstance(c.driver, ForeignAgent):
            c.driver.write((*st, st[3] - st[2] - self.spec.vehicle_length))
            c.driver.do_step(self.spec.config.dt, t)
            ud, active = float(c.driver.read()[0]), True
        elif c.driver is not None:
            c.drv_in.write(st)
            if self.spec.driver.kind == "mpc":
                lo, sl = self.last_out[i], c.c_out.slices
                c.drv_plan_in.write(np.concatenate([lo[sl["machine_plan"]], lo[sl["alpha_plan"]]]))
            c.driver.do_step(self.spec.config.dt, t)
            ud, active = float(c.drv_out.read()[0]), bool(c.drv_valid.read()[0])
        else:
            ud, active = float(self.spec.driver.recorded.at(t, self.spec.n_cav)[i]), True
        raw = self._pad
        if preview.plan is not None:
            raw = self._pad.copy()
            raw[:self.n_p] = preview.plan
        c.c_in.write((*st, ud, *raw))
        c.c_in_b.write((active, preview.plan is not None))
        c.c_in_i.write((preview.age,))
        c.ctrl.do_step(self.spec.config.dt, t)
        out = c.c_out.read()
        self.last_out[i] = out
        return self._step_of(c, out, preview.aligned)

    def upstream_commands(self, k: int) -> np.ndarray:
        n, dt = self.spec.n_cav, self.spec.config.dt
        u = np.empty(len(self.ups))
        for jj, c in enumerate(self.ups):
            if self.coupling == "sequential":
                c.drv_in.write(self._states(k, n + 1 + jj))
                c.driver.do_step(dt, k * dt)
            u[jj] = c.drv_out.read()[0]
        return u

    def advance(self, k: int, u: np.ndarray) -> tuple:
        dt, t = self.spec.config.dt, k * self.spec.config.dt
        agents = self.cavs + self.ups
        if self.coupling == "jacobi":
            values = [(dst, vd, src.get(vs)) for src, vs, dst, vd in self.connections]
            for dst, vd, val in values:
                dst.set(vd, val)
            for c in agents:
                for s in (c.driver, c.ctrl):
                    if s is not None:
                        s.do_step(dt, t)
        else:
            for veh, c in enumerate(agents, start=1):
                c.v_in.write((u[veh],))
        for c in agents:
            c.veh.do_step(dt, t)
        self.leader_fmu.do_step(dt, t)
        nv = self.spec.n_vehicles
        x, v, a = np.empty(nv), np.empty(nv), np.zeros(nv)
        x[0], v[0], _ = self.l_out.read()
        for veh, c in enumerate(agents, start=1):
            x[veh], v[veh], a[veh] = c.v_out.read()
        return x, v, a


def cosimulate_platoon(spec: PlatoonSpec, profile: SpeedProfile, n_steps: int, initial_gaps,
                       initial_plans=None, fmi_version: int = 2, coupling: str = "sequential",
                       fmu_dir: Path | None = None, foreign: dict | None = None) -> SimResult:
    """The platoon loop (:func:`~hm_controller.sim.loop.run_platoon`) with the FMU engine."""
    engine = FmuEngine(spec, profile, n_steps, fmi_version, coupling, fmu_dir, foreign)
    return run_platoon(spec, engine, n_steps, initial_gaps, initial_plans)
