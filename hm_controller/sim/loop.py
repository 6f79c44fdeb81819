"""The one platoon loop: the per-step semantics of docs/simulation_loop.md, for every engine.

The loop owns everything that does not depend on how vehicles, drivers and controllers are
computed: the records (:class:`Recorder`), the V2V link with its delay, seeded losses and plan
ageing (:class:`V2VLink`), the collision rule (:class:`Collision`) and the result
(:class:`SimResult`). An :class:`Engine` supplies the agents: the leader's motion, each CAV's
driver and shared controller, the upstream drivers, and the move of all vehicles to the next
step. :class:`hm_controller.sim.engines.python.PythonEngine` computes them in Python,
:class:`hm_controller.sim.engines.fmu.FmuEngine` with FMUs, :class:`hm_controller.sim.engines.sumo.SumoEngine`
lets SUMO move the vehicles (docs/sumo.md); :mod:`hm_controller.sim.engines` names them. Each
engine declares its own command-line options (:class:`EngineOption`) and builds its keyword
options from them (:meth:`Engine.setup`), so that nothing generic knows any engine's options.

Per step ``k`` (``t_k = k dt``):

1. the leader's acceleration ``a_0(k)`` and the plan it broadcasts (if any);
2. V2V: deliver the plans broadcast at ``k - d`` that were not lost;
3. for each CAV ``i = 1 .. n``: its newest arrived plan of ``i - 1``, aligned by
   :func:`~hm_controller.core.controller.shift_plan` with its age, goes to the engine, which runs the
   driver and the controller (:meth:`Engine.cav_step`); the CAV's plan is broadcast, stamped ``k``;
4. the upstream drivers' commands (:meth:`Engine.upstream_commands`);
5. the engine moves every vehicle to step ``k + 1`` with the recorded commands
   (:meth:`Engine.advance`); a gap ``<= 0`` ends the run with a collision record.
"""

from __future__ import annotations

import logging
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..core.controller import shift_plan
from ..identify.identifier import IdentificationRecord
from ..validation import ParameterError, check_int_range
from .spec import PlatoonSpec

__all__ = ["STATUS_CODES", "Collision", "SimResult", "Preview", "CavStep", "Recorder", "V2VLink",
           "EngineOption", "EngineSetup", "Engine", "MAX_RECORD_VALUES", "check_run_size", "run_platoon"]

log = logging.getLogger(__name__)

#: Integer codes of the controller status stored per step.
STATUS_CODES = {"optimal": 0, "softened": 1, "fallback": 2, "unenforceable": 3}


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


@dataclass
class SimResult:
    """Trajectories of one run (``N`` = steps run; rows are steps, columns vehicles ``0, ..., n+m``).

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
    meta : dict
        Facts about the run and its engine (JSON-ready: numbers, strings, lists).
    identification : IdentificationRecord or None
        What online identification of the drivers did (``None``: it was off), from the engine
        (:meth:`Engine.identification`).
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
    identification: IdentificationRecord | None = None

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
    def gap_equilibrium(self) -> np.ndarray:
        """Gaps the CAVs settle at [m] (``meta["gap_equilibrium"]`` when the run computed it for
        a true driver apart from the belief, else the initial gaps): what Θ and the gap
        deviations are measured from (docs/conventions.md, section 7.1)."""
        return np.asarray(self.meta.get("gap_equilibrium", self.initial_gaps[:self.n_cav]), dtype=float)

    @property
    def kinds(self) -> list:
        """Kind of each vehicle: ``leader``, ``cav``, ``idm``."""
        return ["leader"] + ["cav"] * self.n_cav + ["idm"] * self.n_upstream


@dataclass(frozen=True)
class Preview:
    """The predecessor's plan as a CAV receives it at one step.

    Attributes
    ----------
    plan : ndarray (K-1,) or None
        The newest arrived plan as broadcast [m/s^2] (``None``: the predecessor sent nothing).
    age : int
        Steps since it was broadcast (0 when there is no plan).
    aligned : ndarray (K-1,) or None
        ``shift_plan(plan, age, K-1)``: the preview the controller uses [m/s^2].
    """

    plan: np.ndarray | None
    age: int
    aligned: np.ndarray | None


@dataclass(frozen=True)
class CavStep:
    """What one CAV's driver and controller did at one step (recorded by :class:`Recorder`).

    Attributes
    ----------
    u, u_driver, u_m, u_h_pred : float
        Fused command, driver command, machine command ``u_{m,1}`` and predicted human reaction
        ``u_{h,1}`` [m/s^2].
    alpha_h : float
        Human share [-].
    status : int
        Controller status (:data:`STATUS_CODES`).
    plan : ndarray (K-1,)
        Plan broadcast by the CAV [m/s^2].
    preview : ndarray (K-1,) or None
        Preview the controller used [m/s^2] (``None``: none).
    """

    u: float
    u_driver: float
    u_m: float
    u_h_pred: float
    alpha_h: float
    status: int
    plan: np.ndarray
    preview: np.ndarray | None


class Recorder:
    """Trajectories of a run as they are produced; read by engines for delayed perception.

    Parameters
    ----------
    n_steps : int
        Steps planned ``N``.
    spec : PlatoonSpec
        The platoon.
    initial_gaps : ndarray (n + m,)
        Gaps at step 0 [m].
    initial_speed : float
        Speed of every vehicle at step 0 [m/s].

    Attributes
    ----------
    x, v, a, gap : ndarray (N+1, nv)
        Positions [m], speeds [m/s], accelerations [m/s^2], gaps [m] (NaN for the leader).
    u, u_driver, u_machine, u_h_pred, alpha_h : ndarray (N, nv)
        Commands [m/s^2] and human share [-] (NaN where a vehicle has none).
    status : ndarray (N, n) of int8
    plans, previews : ndarray (N, n, K-1)
        Broadcast plans and the previews used [m/s^2].
    """

    def __init__(self, n_steps: int, spec: PlatoonSpec, initial_gaps: np.ndarray, initial_speed: float):
        N, n, m, n_p = n_steps, spec.n_cav, spec.n_upstream, spec.config.horizon - 1
        nv = spec.n_vehicles
        self.n_steps, self.n_cav, self.n_upstream = N, n, m
        self.length = spec.vehicle_length
        self.dt = spec.config.dt
        self.initial_gaps = np.array(initial_gaps, dtype=float)
        self.x = np.empty((N + 1, nv))
        self.v = np.empty((N + 1, nv))
        self.a = np.zeros((N + 1, nv))
        self.gap = np.full((N + 1, nv), np.nan)
        self.x[0, 0] = 0.0
        self.x[0, 1:] = -np.cumsum(self.initial_gaps + self.length)
        self.v[0] = initial_speed
        self.gap[0, 1:] = self.initial_gaps
        self.u, self.u_driver, self.u_machine, self.u_h_pred, self.alpha_h = (
            np.full((N, nv), np.nan) for _ in range(5))
        self.status = np.zeros((N, n), dtype=np.int8)
        self.plans = np.zeros((N, n, n_p))
        self.previews = np.zeros((N, n, n_p))

    def cav(self, k: int, i: int, s: CavStep) -> None:
        """Record CAV ``i`` (0-based; vehicle ``i + 1``) at step ``k``."""
        veh = i + 1
        self.u[k, veh], self.u_driver[k, veh], self.u_machine[k, veh] = s.u, s.u_driver, s.u_m
        self.u_h_pred[k, veh], self.alpha_h[k, veh] = s.u_h_pred, s.alpha_h
        self.status[k, i] = s.status
        self.plans[k, i] = s.plan
        if s.preview is not None:
            self.previews[k, i] = s.preview

    def upstream(self, k: int, u: np.ndarray) -> None:
        """Record the upstream vehicles' commands (their driver's command is the applied one)."""
        cols = slice(1 + self.n_cav, 1 + self.n_cav + self.n_upstream)
        self.u[k, cols] = u
        self.u_driver[k, cols] = u

    def leader(self, k: int, a0: float) -> None:
        """Record the leader's acceleration ``a_0(k)`` [m/s^2]."""
        self.u[k, 0] = self.a[k, 0] = a0

    def state(self, k: int, x: np.ndarray, v: np.ndarray, a: np.ndarray) -> None:
        """Record the state of every vehicle at step ``k`` and its gaps."""
        self.x[k], self.v[k], self.a[k, 1:] = x, v, a[1:]
        self.gap[k, 1:] = x[:-1] - x[1:] - self.length

    def result(self, k_end: int, collision: Collision | None, meta: dict,
               identification: IdentificationRecord | None = None) -> SimResult:
        """The first ``k_end`` steps as a :class:`SimResult`."""
        self.a[k_end, 0] = self.a[k_end - 1, 0]
        s_, c_ = slice(0, k_end + 1), slice(0, k_end)
        return SimResult(t=np.arange(k_end + 1) * self.dt, x=self.x[s_], v=self.v[s_], a=self.a[s_],
                         gap=self.gap[s_], u=self.u[c_], u_driver=self.u_driver[c_],
                         u_machine=self.u_machine[c_], u_h_pred=self.u_h_pred[c_],
                         alpha_h=self.alpha_h[c_], status=self.status[c_], plans=self.plans[c_],
                         previews=self.previews[c_], n_cav=self.n_cav, n_upstream=self.n_upstream,
                         initial_gaps=self.initial_gaps.copy(), collision=collision,
                         n_steps_planned=self.n_steps, meta=dict(meta), identification=identification)


class V2VLink:
    """The V2V channel of docs/simulation_loop.md, step 2.

    Sender ``s`` (vehicle ``s``: the leader is 0, CAV ``i`` is ``i``) feeds vehicle ``s + 1``. A
    plan broadcast at step ``j`` arrives at ``j + d`` unless lost (i.i.d. with probability
    ``packet_loss``, drawn once for the run from ``numpy.random.default_rng(seed)`` as an
    ``(N, n)`` array, so a seed gives the same losses on every engine). Before step 0 each
    sender's queue holds its initial plan stamped ``-d`` (never lost).

    Parameters
    ----------
    n_steps : int
        Steps ``N``.
    initial : list of (ndarray (K-1,) or None)
        Initial plan of each sender ``0 .. n-1`` [m/s^2].
    delay : int
        ``d`` [steps], >= 1.
    packet_loss : float
        Loss probability [-].
    seed : int or None
        Seed of the loss draw.
    """

    def __init__(self, n_steps: int, initial: list, delay: int, packet_loss: float, seed):
        n = len(initial)
        self.d = delay
        rng = np.random.default_rng(seed)
        self.lost = (rng.random((n_steps, n)) < packet_loss) if packet_loss > 0 else np.zeros((n_steps, n), bool)
        self.sent: list[list] = [[None] * n for _ in range(n_steps)]
        self.recv = [None if p is None else np.asarray(p, dtype=float) for p in initial]
        self.stamp = np.full(n, -delay)

    def broadcast(self, k: int, sender: int, plan) -> None:
        """Sender ``sender`` broadcasts ``plan`` [m/s^2] at step ``k`` (``None``: nothing)."""
        self.sent[k][sender] = plan

    def deliver(self, k: int) -> None:
        """Deliver the plans broadcast at ``k - d`` that were not lost."""
        j = k - self.d
        if j < 0:
            return
        for s, plan in enumerate(self.sent[j]):
            if plan is not None and not self.lost[j, s]:
                self.recv[s] = plan
                self.stamp[s] = j

    def preview(self, sender: int, k: int, n: int) -> Preview:
        """The newest plan of ``sender`` at step ``k``, aligned to length ``n = K - 1``."""
        plan = self.recv[sender]
        if plan is None:
            return Preview(None, 0, None)
        age = int(k - self.stamp[sender])
        return Preview(plan, age, shift_plan(plan, age, n))


@dataclass(frozen=True)
class EngineOption:
    """One command-line option of an engine (``hmcacc simulate``), and the keyword option it sets.

    Parameters
    ----------
    flag : str
        The option, ``--<name>`` (an engine's own options carry its name, e.g. ``--sumo-net``).
    key : str
        The engine's keyword option it gives (its constructor's parameter).
    help : str
        The help text.
    type : callable, optional
        Converts the text (``None``: the string itself).
    choices : tuple, optional
        The admissible values.
    switch : bool
        A flag without a value (``True`` when given).
    metavar : str, optional
        The value's name in the help.
    """

    flag: str
    key: str
    help: str
    type: Callable | None = None
    choices: tuple | None = None
    switch: bool = False
    metavar: str | None = None

    @property
    def dest(self) -> str:
        """The attribute of the parsed arguments."""
        return self.flag.lstrip("-").replace("-", "_")

    def add_to(self, parser) -> None:
        """Add the option to an :class:`argparse.ArgumentParser` (default: not given)."""
        if self.switch:
            parser.add_argument(self.flag, action="store_true", default=None, help=self.help)
            return
        parser.add_argument(self.flag, type=self.type, choices=self.choices, default=None, metavar=self.metavar,
                            help=self.help)

    def value(self, args):
        """The value given in ``args`` (``None``: not given)."""
        v = getattr(args, self.dest, None)
        return None if v is None or v is False else v


@dataclass(frozen=True)
class EngineSetup:
    """What an engine's command-line options amount to (:meth:`Engine.setup`).

    Attributes
    ----------
    options : dict
        Keyword options of the engine's constructor.
    platoon : dict
        Platoon settings the options fix (e.g. the number of CAVs of an SSP file): ``n_cav``,
        ``n_upstream``; a different value given by the user is refused.
    """

    options: dict = field(default_factory=dict)
    platoon: dict = field(default_factory=dict)


class Engine(ABC):
    """How the agents of the platoon are computed: the contract of an engine of :func:`run_platoon`.

    The loop calls, once, :meth:`start`; then per step ``k`` :meth:`leader`, :meth:`cav_step` for
    every CAV in order, :meth:`upstream_commands`, :meth:`advance`; finally :meth:`close` (also
    after an error). The engine reads the history it needs (delayed perception) from the
    :class:`Recorder` it was started with; it must not write to it.

    Parameters of a concrete engine's constructor: ``(spec, leader, n_steps, **options)``, with
    ``leader`` a :class:`~hm_controller.sim.leader.SpeedProfile` (see
    :func:`hm_controller.sim.engines.make_engine`). Its command-line options are
    :attr:`OPTIONS`; :meth:`setup` turns the given ones into the keyword options.
    """

    #: Name of the engine (``--engine``).
    name = "?"
    #: Its command-line options (``hmcacc simulate``); refused with any other engine.
    OPTIONS: tuple = ()
    #: The position update (:data:`~hm_controller.sim.vehicles.POSITION_UPDATES`) of the vehicles
    #: when the user names none: the one the engine moves them with.
    default_position_update = "euler"

    @classmethod
    def given_options(cls, args) -> dict:
        """``{EngineOption: value}`` of the options of this engine that ``args`` sets."""
        return {o: o.value(args) for o in cls.OPTIONS if o.value(args) is not None}

    @classmethod
    def setup(cls, given: dict, dt: float) -> EngineSetup:
        """The keyword options (and the platoon settings they fix) of the given options.

        Parameters
        ----------
        given : dict
            ``{EngineOption: value}`` (:meth:`given_options`).
        dt : float
            Control interval [s] of the run.

        Raises
        ------
        ParameterError
            For a combination of options the engine cannot run, naming them.
        """
        return EngineSetup(options={o.key: v for o, v in given.items()})

    @property
    @abstractmethod
    def initial_speed(self) -> float:
        """Speed of every vehicle at step 0 [m/s] (the leader's initial speed)."""

    @abstractmethod
    def start(self, rec: Recorder, initial_plans: np.ndarray) -> None:
        """Set up the agents; ``rec`` holds the step-0 state, ``initial_plans`` (n, K-1) the CAVs'
        plans in the V2V queue before step 0 [m/s^2]."""

    @abstractmethod
    def leader(self, k: int) -> tuple:
        """``(a_0(k) [m/s^2], plan broadcast by the leader at k or None)``."""

    @abstractmethod
    def cav_step(self, k: int, i: int, preview: Preview) -> CavStep:
        """Driver and controller of CAV ``i`` (0-based; vehicle ``i + 1``) at step ``k``."""

    @abstractmethod
    def upstream_commands(self, k: int) -> np.ndarray:
        """Commands of the ``m`` upstream vehicles at step ``k`` [m/s^2]."""

    @abstractmethod
    def advance(self, k: int, u: np.ndarray) -> tuple:
        """Move every vehicle from step ``k`` to ``k + 1``.

        ``u`` (nv,) holds the commands recorded at step ``k`` (index 0: the leader's ``a_0(k)``).
        Returns ``(x, v, a)`` of all ``nv`` vehicles at ``k + 1`` (``a[0]`` is ignored).
        """

    def close(self) -> None:
        """Release what :meth:`start` acquired."""

    def meta(self) -> dict:
        """Facts about the engine recorded in :attr:`SimResult.meta`."""
        return {"engine": self.name}

    def identification(self) -> IdentificationRecord | None:
        """What online identification did (:attr:`SimResult.identification`); ``None``: it was off."""
        return None


#: Largest number of values a run may record (``check_run_size``): 2e8 doubles, 1.6 GB.
MAX_RECORD_VALUES = 200_000_000


def check_run_size(spec: PlatoonSpec, n_steps) -> int:
    """Check ``n_steps`` [-] and the memory the records of a run need, before anything is allocated.

    The records hold ``(N+1) nv`` values of 4 state arrays, ``N nv`` of 5 command arrays and
    ``N n (2 (K-1) + 1)`` of the plans, previews and statuses; their total must not exceed
    :data:`MAX_RECORD_VALUES`.

    Returns
    -------
    int
        ``n_steps`` as an int.
    """
    N = check_int_range("n_steps", n_steps, 1)
    nv, n, n_p = spec.n_vehicles, spec.n_cav, spec.config.horizon - 1
    values = 4 * (N + 1) * nv + 5 * N * nv + N * n * (2 * n_p + 1) + N * n
    if values > MAX_RECORD_VALUES:
        raise ParameterError(f"the run would record {values:.3g} values ({N} steps x {nv} vehicles, horizon "
                             f"{n_p + 1}); at most {MAX_RECORD_VALUES:.3g} (about "
                             f"{8 * MAX_RECORD_VALUES / 1e9:.1f} GB) are allowed: shorten the duration or the platoon")
    return N


def run_platoon(spec: PlatoonSpec, engine: Engine, n_steps: int, initial_gaps,
                initial_plans=None) -> SimResult:
    """Run the loop of docs/simulation_loop.md for ``n_steps`` steps (fewer after a collision).

    Parameters
    ----------
    spec : PlatoonSpec
        The platoon.
    engine : Engine
        Computes the agents (not yet started; the loop starts and closes it).
    n_steps : int
        Steps ``N`` to run, >= 1.
    initial_gaps : array_like (n + m,)
        Gaps of vehicles ``1 .. n+m`` at step 0 [m]; all vehicles start at the engine's
        initial speed with zero acceleration, the leader at position 0.
    initial_plans : array_like (n, K-1), optional
        The CAVs' plans in the V2V queue before step 0 [m/s^2] (default zeros).

    Returns
    -------
    SimResult
    """
    N = check_run_size(spec, n_steps)
    cfg = spec.config
    dt, n_p = cfg.dt, cfg.horizon - 1
    n, m = spec.n_cav, spec.n_upstream
    gaps0 = np.asarray(initial_gaps, dtype=float)
    if gaps0.shape != (n + m,) or not np.all(np.isfinite(gaps0)) or np.any(gaps0 <= 0):
        raise ParameterError(f"initial_gaps must be {n + m} finite gaps > 0 m, got {gaps0!r}")
    plans0 = np.zeros((n, n_p)) if initial_plans is None else np.asarray(initial_plans, dtype=float)
    if plans0.shape != (n, n_p) or not np.all(np.isfinite(plans0)):
        raise ParameterError(f"initial_plans must be finite with shape ({n}, {n_p}), got {plans0.shape}")
    r = spec.driver.steps(dt)
    r_up = int(round(spec.upstream_reaction_delay / dt))
    if r >= N or (m and r_up >= N):
        raise ParameterError(f"reaction delay ({max(r, r_up)} steps) must be shorter than the run ({N} steps)")
    if spec.v2v_delay >= N:
        raise ParameterError(f"v2v_delay ({spec.v2v_delay} steps) must be shorter than the run ({N} steps)")
    rec = Recorder(N, spec, gaps0, float(engine.initial_speed))
    collision, k_end = None, N
    try:
        engine.start(rec, plans0)
        _, lplan0 = engine.leader(0)
        link = V2VLink(N, [lplan0] + [plans0[s] for s in range(n - 1)], spec.v2v_delay,
                       spec.packet_loss, spec.seed)
        for k in range(N):
            a0, lplan = engine.leader(k)
            link.broadcast(k, 0, lplan)
            link.deliver(k)
            for i in range(n):
                step = engine.cav_step(k, i, link.preview(i, k, n_p))
                rec.cav(k, i, step)
                if i + 1 < n:
                    link.broadcast(k, i + 1, rec.plans[k, i])
            if m:
                rec.upstream(k, engine.upstream_commands(k))
            rec.leader(k, a0)
            x, v, a = engine.advance(k, rec.u[k])
            rec.state(k + 1, x, v, a)
            collision = Collision.detect(k + 1, dt, rec.gap[k + 1], rec.v[k + 1])
            if collision is not None:
                k_end = k + 1
                break
        meta, ident = engine.meta(), engine.identification()
    finally:
        engine.close()
    return rec.result(k_end, collision, meta, ident)
