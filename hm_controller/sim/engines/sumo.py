"""The SUMO engine of the platoon loop: SUMO moves the vehicles, hmcacc drives the CAVs.

:class:`SumoEngine` is the engine ``sumo`` of :data:`hm_controller.sim.loop.ENGINES`
(``hmcacc simulate --engine sumo``). The leader and the upstream traffic are SUMO vehicles: the
leader follows its speed profile (commanded each step), the upstream vehicles drive with SUMO's
own car-following model (``IDM`` with the preset's :class:`~hm_controller.sim.drivers.IDMParams`,
or ``Krauss``). The CAVs are hmcacc agents: their drivers and shared controllers are those of the
Python engine (:class:`~hm_controller.sim.engines.python.PythonEngine`, steps 3-5 of
docs/simulation_loop.md) and their acceleration and speed follow the platoon's
:class:`~hm_controller.sim.vehicles.VehicleModel` (step 6); SUMO receives the new speed
(``setSpeed`` with speed mode 0, so that no SUMO model vetoes it) and moves every vehicle. The
positions recorded are SUMO's (odometer), so the gaps, the collision rule and the upstream
traffic are SUMO's. One SUMO step is one control step ``dt``.

SUMO moves a vehicle by ``x(k+1) = x(k) + dt v(k+1)`` (or ballistically with
``position_update="ballistic"``): the engine needs the spec's vehicle ``position_update`` to be
``semi-implicit`` or ``ballistic``; with the same update and IDM upstream the Python engine gives
the same trajectories (docs/sumo.md gives the parity and what remains different).

The road is a generated straight single-lane edge (in a temporary directory), or a user's network
(``net`` with ``route``, :func:`~hm_controller.sim.engines.sumo_network.platoon_route`): lane changes are off
for every vehicle of the platoon.
"""

from __future__ import annotations

import logging
import os
import shutil
import sys
import tempfile
from itertools import count
from pathlib import Path

import numpy as np

from ..loop import EngineOption
from .python import PythonEngine
from ..spec import PlatoonSpec
from ...validation import ParameterError
from .sumo_network import SUMO_VERSION, cached_straight_road, platoon_route, require_sumo, sumo_binary

__all__ = ["SumoEngine", "UPSTREAM_MODELS", "sumo_command"]

log = logging.getLogger(__name__)

#: SUMO car-following models of the upstream vehicles.
UPSTREAM_MODELS = ("idm", "krauss")

#: Margin behind the last vehicle at departure and ahead of the leader at the end [m].
ROAD_MARGIN = 50.0

_labels = count()


def sumo_command(binary: str, net: Path, routes: Path, dt: float, ballistic: bool, gui: bool = False) -> list:
    """Command line of a SUMO run stepping by ``dt`` [s]: no teleports, SUMO's collision check
    off (the platoon loop detects collisions by ``gap <= 0``), SUMO's log quiet."""
    cmd = [binary, "-n", str(net), "-r", str(routes), "--step-length", repr(float(dt)), "--begin", "0",
           "--no-step-log", "true", "--no-warnings", "true", "--collision.action", "none",
           "--collision.mingap-factor", "0", "--time-to-teleport", "-1", "--seed", "0",
           "--step-method.ballistic", "true" if ballistic else "false"]
    if gui:
        cmd += ["--start", "true", "--quit-on-end", "true"]
    return cmd


def vtype_xml(tid: str, model: str, length: float, *, accel: float, decel: float, emergency: float,
              min_gap: float, max_speed: float, tau: float = 1.0, extra: str = "") -> str:
    """A ``<vType>`` of a deterministic vehicle (no speed deviation, no driver imperfection)."""
    sigma = ' sigma="0"' if model == "Krauss" else ""
    return (f'  <vType id="{tid}" carFollowModel="{model}" length="{length!r}" minGap="{min_gap!r}" '
            f'accel="{accel!r}" decel="{decel!r}" emergencyDecel="{emergency!r}" maxSpeed="{max_speed!r}" '
            f'tau="{tau!r}" speedFactor="1" speedDev="0"{sigma}{extra}/>\n')


def traci_connect(traci, cmd: list):
    """Start ``cmd`` as a SUMO process serving TraCI on a free port and connect to it (polling every
    50 ms; traci's own messages about retries go to the debug log, not to stdout)."""
    import contextlib
    import io
    import subprocess

    import sumolib
    port = sumolib.miscutils.getFreeSocketPort()
    proc = subprocess.Popen(cmd + ["--remote-port", str(port)], stdout=subprocess.DEVNULL)
    buf = io.StringIO()
    try:
        with contextlib.redirect_stdout(buf):
            return traci.connect(port, numRetries=600, proc=proc, waitBetweenRetries=0.05,
                                 label=f"hmcacc-{next(_labels)}")
    except Exception:
        proc.kill()
        raise
    finally:
        if buf.getvalue():
            log.debug("traci: %s", buf.getvalue().strip())


class SumoEngine(PythonEngine):
    """SUMO moves the vehicles; the CAVs' drivers and controllers are the Python engine's.

    Parameters
    ----------
    spec : PlatoonSpec
        The platoon; ``spec.vehicle.position_update`` must be ``semi-implicit`` (SUMO's default)
        or ``ballistic``; ``spec.upstream_reaction_delay`` must be 0 (SUMO's models have none).
    leader : SpeedProfile or array_like (N+1,)
        The leader's speed profile or speeds [m/s].
    n_steps : int
        Steps ``N``.
    upstream_model : str
        SUMO car-following model of the upstream vehicles: ``idm`` (the preset's IDM, as the
        Python engine's) or ``krauss`` (Krauss with ``sigma = 0``, ``tau = idm.T``).
    net : str or Path, optional
        A user's ``.net.xml`` (default: a generated straight single-lane road).
    route : str, optional
        The platoon's route on ``net`` (edge ids or a ``.rou.xml``); required with ``net``.
    lane : int
        Lane index of the platoon on ``net``.
    traci : bool
        Drive SUMO through TraCI (a ``sumo`` process) instead of libsumo (in process).
    gui : bool
        Run ``sumo-gui`` (through TraCI).
    leader_plans : array_like (N, K-1), optional
        As for the Python engine.

    Notes
    -----
    libsumo runs one simulation per process: two runs on libsumo cannot be interleaved (TraCI
    runs can, each in its own ``sumo`` process).
    """

    name = "sumo"
    #: SUMO moves vehicles by Euler on the new speed unless ballistic (docs/sumo.md).
    default_position_update = "semi-implicit"
    OPTIONS = (
        EngineOption("--sumo-upstream", "upstream_model", "sumo engine: SUMO car-following model of the upstream "
                     "vehicles (default idm)", choices=UPSTREAM_MODELS),
        EngineOption("--sumo-net", "net", "sumo engine: a SUMO network to drive on (default: a generated "
                     "single-lane road)", metavar="FILE.net.xml"),
        EngineOption("--sumo-route", "route", "sumo engine: the platoon's route on --sumo-net (edge ids, or a file "
                     "with a <route>)", metavar="EDGES|FILE.rou.xml"),
        EngineOption("--sumo-lane", "lane", "sumo engine: lane index of the platoon (default 0)", type=int),
        EngineOption("--sumo-traci", "traci", "sumo engine: drive SUMO through TraCI, not libsumo", switch=True),
        EngineOption("--sumo-gui", "gui", "sumo engine: show the run in sumo-gui (TraCI)", switch=True),
    )

    def __init__(self, spec: PlatoonSpec, leader, n_steps: int, upstream_model: str = "idm", net=None,
                 route: str | None = None, lane: int = 0, traci: bool = False, gui: bool = False,
                 leader_plans=None):
        if upstream_model not in UPSTREAM_MODELS:
            raise ParameterError(f"sumo upstream model must be one of {', '.join(UPSTREAM_MODELS)}, "
                                 f"got {upstream_model!r}")
        pu = spec.vehicle.position_update
        if pu not in ("semi-implicit", "ballistic"):
            raise ParameterError("SUMO moves vehicles by x(k+1) = x(k) + dt v(k+1) (or ballistically): "
                                 "position_update must be 'semi-implicit' or 'ballistic' on the sumo engine, "
                                 f"got {pu!r}")
        if spec.n_upstream and spec.upstream_reaction_delay != 0.0:
            raise ParameterError("SUMO's upstream car-following models have no reaction delay: "
                                 "upstream_reaction_delay must be 0 s on the sumo engine, got "
                                 f"{spec.upstream_reaction_delay}")
        if (net is None) != (route is None):
            raise ParameterError("--sumo-net and --sumo-route go together (a network and the platoon's route "
                                 f"on it), got net={net!r}, route={route!r}")
        if net is None and lane != 0:
            raise ParameterError(f"--sumo-lane applies to a user's network (--sumo-net) only, got lane {lane!r} "
                                 "on the generated single-lane road")
        super().__init__(spec, leader, n_steps, leader_plans)
        if spec.n_upstream and (spec.vehicle.tau_a > 0.0 or spec.vehicle.a_max < spec.idm.a):
            log.warning("SUMO's upstream vehicles have no actuator lag and no acceleration limit below idm.a: "
                        "they differ from the Python engine's (tau_a = %g s, a_max = %g m/s^2)",
                        spec.vehicle.tau_a, spec.vehicle.a_max)
        if gui and sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise ParameterError("--sumo-gui needs a display (DISPLAY or WAYLAND_DISPLAY is not set); "
                                 "run without it (--sumo-traci drives the headless sumo the same way)")
        self.traci = bool(traci or gui)
        self.gui = bool(gui)
        self.api = require_sumo(self.traci)
        self.binary = sumo_binary("sumo-gui" if gui else "sumo")
        self.upstream_model = upstream_model
        self.route = None if net is None else platoon_route(net, route, lane)
        self.n_steps = n_steps
        self._tmp = None
        self._conn = None
        self._k_done = -1

    # -- set-up -------------------------------------------------------------------------------
    def _routes_xml(self, edges, lane: int, depart_pos: np.ndarray, v_init: float) -> str:
        spec, L = self.spec, self.spec.vehicle_length
        idm = spec.idm
        veh = spec.vehicle
        # commanded vehicles (leader, CAVs): speed mode 0 ignores their bounds, but a Krauss follower
        # assumes its leader can brake at the leader's decel: the vehicle model's limit
        emergency = max(-veh.a_min if np.isfinite(veh.a_min) else 1e4, idm.b)
        accel = veh.a_max if np.isfinite(veh.a_max) else 1e4
        xml = ['<routes>\n',
               vtype_xml("leader", "Krauss", L, accel=accel, decel=emergency, emergency=emergency, min_gap=0.0,
                         max_speed=1e3),
               vtype_xml("cav", "Krauss", L, accel=accel, decel=emergency, emergency=emergency, min_gap=0.0,
                         max_speed=1e3)]
        if self.upstream_model == "idm":
            xml.append(vtype_xml("upstream", "IDM", L, accel=idm.a, decel=idm.b, emergency=emergency,
                                 min_gap=idm.s0, max_speed=idm.v0, tau=idm.T,
                                 extra=f' delta="{idm.delta!r}" stepping="{spec.config.dt!r}"'))
        else:
            xml.append(vtype_xml("upstream", "Krauss", L, accel=idm.a, decel=idm.b, emergency=emergency,
                                 min_gap=idm.s0, max_speed=idm.v0, tau=idm.T))
        xml.append(f'  <route id="platoon" edges="{" ".join(edges)}"/>\n')
        for j, pos in enumerate(depart_pos):
            tid = "leader" if j == 0 else ("cav" if j <= spec.n_cav else "upstream")
            xml.append(f'  <vehicle id="{self.ids[j]}" type="{tid}" route="platoon" depart="0" '
                       f'departPos="{float(pos)!r}" departSpeed="{v_init!r}" departLane="{lane}" '
                       f'insertionChecks="none"/>\n')
        xml.append('</routes>\n')
        return "".join(xml)

    def start(self, rec, initial_plans) -> None:
        super().start(rec, initial_plans)
        spec, n = self.spec, self.spec.n_cav
        nv = spec.n_vehicles
        self.ids = ["leader"] + [f"cav{i}" for i in range(1, n + 1)] + [f"up{j}" for j in range(1, spec.n_upstream + 1)]
        span = float(-rec.x[0, -1] + spec.vehicle_length)           # leader's front to the last back [m]
        travel = float(np.sum(self.v0[:-1])) * spec.config.dt         # the leader's distance [m]
        if self.route is None:
            lead_pos = span + ROAD_MARGIN
            speed = 10.0 * np.ceil((1.5 * max(spec.idm.v0, float(np.max(self.v0))) + 10.0) / 10.0)
            net = cached_straight_road(lead_pos + travel + 2 * ROAD_MARGIN, speed)
            edges, lane = ("road",), 0
        else:
            r = self.route
            lead_pos = span + 1.0
            if lead_pos > r.first_edge_length:
                raise ParameterError(f"--sumo-route: the platoon ({nv} vehicles, {span:.1f} m at departure) does "
                                     f"not fit on the first edge {r.edges[0]!r} ({r.first_edge_length:.1f} m)")
            if r.length - lead_pos < travel + ROAD_MARGIN:
                raise ParameterError(f"--sumo-route is {r.length:.1f} m long; the leader needs "
                                     f"{lead_pos + travel + ROAD_MARGIN:.1f} m for the run: give a longer route "
                                     "or a shorter duration")
            net, edges, lane = r.net, r.edges, r.lane
        self._tmp = Path(tempfile.mkdtemp(prefix="hmcacc-sumo-"))
        depart = lead_pos + rec.x[0]
        routes = self._tmp / "platoon.rou.xml"
        routes.write_text(self._routes_xml(edges, lane, depart, float(rec.v[0, 0])))
        cmd = sumo_command(self.binary, net, routes, spec.config.dt,
                           spec.vehicle.position_update == "ballistic", self.gui)
        log.info("starting SUMO: %s", " ".join(cmd))
        try:
            if self.traci:
                self._conn = traci_connect(self.api, cmd)
            else:
                self.api.start(cmd)
                self._conn = self.api
        except Exception as exc:     # libsumo/traci raise their own TraCIException
            if self.route is not None:
                raise ParameterError(f"SUMO cannot load --sumo-net {str(net)!r} with the platoon's route: "
                                     f"{str(exc).strip()}") from None
            raise RuntimeError(f"SUMO did not start: {exc}") from None
        c = self._conn
        c.simulationStep()                      # inserts every vehicle (depart 0): hmcacc's step 0
        present = set(c.vehicle.getIDList())
        missing = [i for i in self.ids if i not in present]
        if missing:
            raise ParameterError(f"SUMO did not insert the vehicles {missing[:5]} on the route {list(edges)[:5]}")
        for j, vid in enumerate(self.ids):
            c.vehicle.setLaneChangeMode(vid, 0)
            if j <= n:
                c.vehicle.setSpeedMode(vid, 0)
        self._speed_error = 0.0       # largest |SUMO's CAV speed - the commanded one| [m/s]
        self._x0 = rec.x[0].copy()
        self._odo0 = np.array([c.vehicle.getDistance(vid) for vid in self.ids])

    # -- the step -------------------------------------------------------------------------------
    def _step(self, k: int) -> None:
        """Command the leader and the CAVs for step ``k`` and let SUMO move everything to ``k + 1``."""
        if self._k_done == k:
            return
        rec, spec, c = self.rec, self.spec, self._conn
        n = spec.n_cav
        cav = slice(1, n + 1)
        _, v1, a1 = spec.vehicle.step(rec.x[k, cav], rec.v[k, cav], rec.a[k, cav], rec.u[k, cav])
        c.vehicle.setSpeed(self.ids[0], float(self.v0[k + 1]))
        for i in range(n):
            c.vehicle.setSpeed(self.ids[i + 1], float(v1[i]))
        c.simulationStep()
        try:
            odo = np.array([c.vehicle.getDistance(vid) for vid in self.ids])
            v = np.array([c.vehicle.getSpeed(vid) for vid in self.ids])
            a = np.zeros(len(self.ids))
            a[cav] = a1
            a[n + 1:] = [c.vehicle.getAcceleration(vid) for vid in self.ids[n + 1:]]
        except Exception as exc:   # libsumo/traci raise their own TraCIException
            raise RuntimeError(f"SUMO lost a vehicle of the platoon at step {k + 1} (it left the route or "
                               f"was removed): {exc}") from None
        self._x, self._v, self._a = self._x0 + (odo - self._odo0), v, a
        self._speed_error = max(self._speed_error, float(np.max(np.abs(v[cav] - v1), initial=0.0)))
        self._k_done = k

    def upstream_commands(self, k: int) -> np.ndarray:
        """The upstream vehicles' accelerations ``(v(k+1) - v(k)) / dt`` as SUMO's model chose them
        [m/s^2]: SUMO decides them while moving, so this steps SUMO (the CAVs' commands of step
        ``k`` are already recorded)."""
        self._step(k)
        return self._a[self.spec.n_cav + 1:].copy()

    def advance(self, k: int, u: np.ndarray) -> tuple:
        self._step(k)
        return self._x.copy(), self._v.copy(), self._a.copy()

    def close(self) -> None:
        if self._conn is not None:
            try:
                self._conn.close()
            except Exception as exc:  # a SUMO that already ended
                log.debug("closing SUMO: %s", exc)
            self._conn = None
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None

    def meta(self) -> dict:
        return {"engine": self.name, "sumo_version": SUMO_VERSION, "sumo_control": "traci" if self.traci else "libsumo",
                "sumo_upstream_model": self.upstream_model,
                "position_update": self.spec.vehicle.position_update,
                "sumo_cav_speed_error_max": getattr(self, "_speed_error", 0.0),
                "sumo_network": "generated straight road" if self.route is None else str(self.route.net),
                "sumo_route": None if self.route is None else list(self.route.edges)}
