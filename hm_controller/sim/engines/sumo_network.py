"""SUMO on this machine, its networks and the platoon's route (docs/sumo.md).

* :func:`require_sumo`: the SUMO Python modules (``libsumo``, or ``traci`` with the ``sumo``
  binary), or a :class:`~hm_controller.validation.ParameterError` saying how to install them
  (``pip install 'hmcacc[sumo]'``).
* :func:`straight_road`: a generated single-lane straight road, written by ``netconvert`` from
  plain XML nodes and edges in a directory.
* :func:`platoon_route`: a user's network (``--sumo-net``) and the route of the platoon
  (``--sumo-route``), checked: every edge exists, the first has the platoon's lane, and that lane
  continues into each next edge by a connection (lane changes are off for the platoon).
"""

from __future__ import annotations

import atexit
import logging
import math
import shutil
import subprocess
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from ...validation import ParameterError

__all__ = ["SUMO_VERSION", "require_sumo", "sumo_binary", "straight_road", "cached_straight_road",
           "PlatoonRoute", "platoon_route", "read_route_edges"]

log = logging.getLogger(__name__)

#: The SUMO version hmcacc is tested with (the ``[sumo]`` extra pins it).
SUMO_VERSION = "1.28.0"

INSTALL_HINT = f"pip install 'hmcacc[sumo]' (eclipse-sumo, libsumo, traci, sumolib {SUMO_VERSION})"


def require_sumo(traci: bool = False):
    """The SUMO control module: ``libsumo`` (in process), or ``traci`` with ``traci=True``.

    Raises
    ------
    ParameterError
        If it (or ``sumolib``) is not installed.
    """
    name = "traci" if traci else "libsumo"
    try:
        import sumolib  # noqa: F401
        mod = __import__(name)
    except ImportError as exc:
        raise ParameterError(f"SUMO is not installed (cannot import {exc.name or name}): {INSTALL_HINT}") from None
    return mod


def sumo_binary(name: str) -> str:
    """Path of the SUMO program ``name`` (``sumo``, ``sumo-gui``, ``netconvert``) of the installation."""
    require_sumo()
    import sumolib
    path = sumolib.checkBinary(name)
    if not Path(path).is_file():
        raise ParameterError(f"the SUMO program {name!r} was not found (looked for {path!r}): {INSTALL_HINT}")
    return path


def straight_road(directory: Path, length: float, speed: float, edge: str = "road") -> Path:
    """Write a straight single-lane road ``edge`` of ``length`` [m] and speed limit ``speed`` [m/s]
    into ``directory`` with ``netconvert``; returns the ``.net.xml``."""
    d = Path(directory)
    (d / "road.nod.xml").write_text(
        f'<nodes>\n  <node id="start" x="0" y="0"/>\n  <node id="end" x="{length:.3f}" y="0"/>\n</nodes>\n')
    (d / "road.edg.xml").write_text(
        f'<edges>\n  <edge id="{edge}" from="start" to="end" numLanes="1" speed="{speed:.3f}"/>\n</edges>\n')
    net = d / "road.net.xml"
    proc = subprocess.run([sumo_binary("netconvert"), "--node-files", str(d / "road.nod.xml"),
                           "--edge-files", str(d / "road.edg.xml"), "--output-file", str(net),
                           "--no-turnarounds", "true", "--no-warnings", "true"],
                          capture_output=True, text=True, check=False)
    if proc.returncode != 0 or not net.is_file():
        raise RuntimeError(f"netconvert failed to write the road network: {proc.stderr.strip()}")
    return net


#: Lengths of the cached generated roads are multiples of this [m].
ROAD_LENGTH_QUANTUM = 2000.0

_road_cache: dict = {}
_road_dir: list = []


def _cleanup_roads() -> None:
    for d in _road_dir:
        shutil.rmtree(d, ignore_errors=True)


def cached_straight_road(length: float, speed: float) -> Path:
    """A :func:`straight_road` at least ``length`` [m] long (rounded up to a multiple of
    :data:`ROAD_LENGTH_QUANTUM`), built once per process in a temporary directory that is removed
    at exit: ``netconvert`` takes longer than a whole Case 1 run."""
    n = max(1, math.ceil(length / ROAD_LENGTH_QUANTUM))
    key = (n, round(float(speed), 3))
    net = _road_cache.get(key)
    if net is None or not net.is_file():
        if not _road_dir:
            _road_dir.append(Path(tempfile.mkdtemp(prefix="hmcacc-sumo-roads-")))
            atexit.register(_cleanup_roads)
        d = _road_dir[0] / f"road_{n}_{key[1]:g}"
        d.mkdir(exist_ok=True)
        net = _road_cache[key] = straight_road(d, n * ROAD_LENGTH_QUANTUM, speed)
    return net


@dataclass(frozen=True)
class PlatoonRoute:
    """A checked route of the platoon on a network.

    Attributes
    ----------
    net : Path
        The ``.net.xml``.
    edges : tuple of str
        Edge ids of the route, in driving order.
    lane : int
        Lane index the platoon drives on, on every edge.
    length : float
        Driving length of the route from the start of its first edge to the end of its last
        (internal junction lanes included) [m].
    first_edge_length : float
        Length of the first edge's lane [m] (the platoon departs on it).
    speed_limit : float
        Lowest speed limit of the route's lanes [m/s].
    lanes : tuple of int
        Lane index of the platoon on each edge (its lane's connections decide it).
    """

    net: Path
    edges: tuple
    lane: int
    length: float
    first_edge_length: float
    speed_limit: float
    lanes: tuple = ()


def read_route_edges(route: str) -> tuple:
    """Edge ids of ``route``: a ``.rou.xml`` file (its first ``<route edges=...>``, also inside a
    ``<vehicle>``) or the ids separated by spaces or commas."""
    if not isinstance(route, str) or not route.strip():
        raise ParameterError(f"--sumo-route must be edge ids or a .rou.xml file, got {route!r}")
    p = Path(route)
    if route.endswith(".xml") or p.is_file():
        if not p.is_file():
            raise ParameterError(f"--sumo-route file {route!r} does not exist")
        try:
            root = ET.parse(p).getroot()
        except (ET.ParseError, OSError) as exc:
            raise ParameterError(f"--sumo-route file {route!r} is not readable XML: {exc}") from None
        node = root.find(".//route")
        if node is None or not node.get("edges", "").split():
            raise ParameterError(f"--sumo-route file {route!r} holds no <route edges=...>")
        return tuple(node.get("edges").split())
    return tuple(e for e in route.replace(",", " ").split() if e)


def platoon_route(net_file, route: str, lane: int = 0) -> PlatoonRoute:
    """Check a user's network and the platoon's route on it.

    Parameters
    ----------
    net_file : str or Path
        SUMO network ``.net.xml``.
    route : str
        The route (:func:`read_route_edges`).
    lane : int
        Lane index of the platoon, >= 0.

    Raises
    ------
    ParameterError
        Naming the network file that cannot be read, an edge it lacks, an edge without the lane,
        or two consecutive edges that the lane does not connect.
    """
    require_sumo()
    import sumolib
    path = Path(net_file)
    if not path.is_file():
        raise ParameterError(f"--sumo-net {str(path)!r} does not exist or is not a file")
    if isinstance(lane, bool) or not isinstance(lane, int) or lane < 0:
        raise ParameterError(f"--sumo-lane must be an integer >= 0, got {lane!r}")
    try:
        net = sumolib.net.readNet(str(path), withInternal=True)
    except Exception as exc:   # sumolib raises whatever its XML parser raises
        raise ParameterError(f"--sumo-net {str(path)!r} is not a readable SUMO network: {exc}") from None
    edges = read_route_edges(route)
    for eid in edges:
        if not net.hasEdge(eid):
            raise ParameterError(f"--sumo-route: edge {eid!r} is not in the network {str(path)!r}")
    length, speed, lanes = 0.0, math.inf, []
    cur = lane
    for j, eid in enumerate(edges):
        e = net.getEdge(eid)
        if cur >= e.getLaneNumber():
            raise ParameterError(f"--sumo-route: edge {eid!r} has {e.getLaneNumber()} lane(s), "
                                 f"not the platoon's lane {cur}")
        ln = e.getLane(cur)
        if not ln.allows("passenger"):
            raise ParameterError(f"--sumo-route: lane {ln.getID()!r} (the platoon's lane) does not allow passenger cars")
        lanes.append(cur)
        length += ln.getLength()
        speed = min(speed, ln.getSpeed())
        if j + 1 < len(edges):
            nxt = edges[j + 1]
            conns = [c for c in ln.getOutgoing() if c.getToLane().getEdge().getID() == nxt]
            if not conns:
                raise ParameterError(f"--sumo-route: the platoon's lane {ln.getID()!r} of edge {eid!r} does not "
                                     f"lead to edge {nxt!r} (lane changes are off for the platoon)")
            # the connection the platoon follows: onto the same lane index if there is one
            conn = min(conns, key=lambda c: abs(c.getToLane().getIndex() - cur))
            via = conn.getViaLaneID()
            while via:
                vl = net.getLane(via)
                length += vl.getLength()
                nxt_via = [c.getViaLaneID() for c in vl.getOutgoing() if c.getViaLaneID()]
                via = nxt_via[0] if nxt_via else ""
            cur = conn.getToLane().getIndex()
    first = net.getEdge(edges[0]).getLane(lane).getLength()
    return PlatoonRoute(net=path, edges=edges, lane=lane, length=length, first_edge_length=first,
                        speed_limit=speed, lanes=tuple(lanes))
