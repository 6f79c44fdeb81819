"""SSP import: a user's platoon SSP, run with the platoon's loop (``hmcacc simulate --ssp``).

The SSP has the structure that :func:`hm_controller.fmu.ssp.export_ssp` writes (components
``leader``, ``controller{i}``, ``driver{i}``, ``vehicle{i}``; connections by connector name;
inline parameter sets) in which the user substituted FMUs of their own for some roles: a
component whose FMU is not one of hmcacc's (its model description's ``generationTool`` is not
``hmcacc fmu build``) is *foreign*. For every foreign role the variable map of
:mod:`hm_controller.fmu.foreign` is read off the connections of the first CAV:

* vehicle: ``controller1.u -> vehicle1.<u>``; ``vehicle1.<position>`` and ``vehicle1.<speed>``
  connected to ``controller1.position`` and ``controller1.speed`` (or those of ``driver1``);
* driver: ``driver1.<u> -> controller1.u_driver``; its inputs from ``vehicle1`` / ``leader``
  (``speed``, ``pred_speed``, ``position``, ``pred_position``);
* leader: ``leader.<position>`` and ``leader.<speed>`` connected to ``controller1.pred_position``
  and ``controller1.pred_speed`` (or ``driver1``'s).

The start values of a foreign role are the parameters that all its components' parameter sets
give the same value; parameters that differ between the components (the vehicles' initial
positions) are left to the loop, which shifts each FMU's positions to its own frame (the foreign
map without ``position_start``). The SSP has no connection of an acceleration, so the recorded
acceleration of a foreign vehicle or leader is the change of speed over the step divided by ``dt``.
The platoon's size (CAVs and upstream vehicles) comes from the SSP; the controllers, hmcacc's own
drivers and vehicles take their parameters from the preset and the options, as with
``--engine fmu`` (the parameter sets that the export wrote come from the same preset), and run
hmcacc's own build of their FMUs.
"""

from __future__ import annotations

import logging
import re
import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path

from ..validation import ParameterError
from .fmi import _description
from .foreign import RoleMap, bind

__all__ = ["SspImport", "import_ssp", "HMCACC_TOOL"]

log = logging.getLogger(__name__)

#: ``generationTool`` of hmcacc's own FMUs (:mod:`hm_controller.fmu.build`).
HMCACC_TOOL = "hmcacc fmu build"

_SSD = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"
_SSV = "{http://ssp-standard.org/SSP1/SystemStructureParameterValues}"
_NAME = re.compile(r"^(controller|driver|vehicle)(\d+)$")


@dataclass(frozen=True)
class SspImport:
    """What an SSP gives the FMU engine.

    Attributes
    ----------
    bindings : dict
        Role -> :class:`~hm_controller.fmu.foreign.Binding` of the foreign roles.
    n_cav, n_upstream : int
        CAVs and upstream vehicles of the SSP.
    directory : Path
        Where the SSP's files are (a temporary copy for a zipped ``.ssp``).
    """

    bindings: dict
    n_cav: int
    n_upstream: int
    directory: Path


def _unpack(path: Path) -> Path:
    if path.is_dir():
        return path
    if not zipfile.is_zipfile(path):
        raise ParameterError(f"--ssp {str(path)!r} is neither a directory nor a zipped .ssp")
    out = Path(tempfile.mkdtemp(prefix="hmc_ssp_"))
    with zipfile.ZipFile(path) as zf:
        for member in zf.namelist():
            target = (out / member).resolve()
            if not str(target).startswith(str(out.resolve())):
                shutil.rmtree(out, ignore_errors=True)
                raise ParameterError(f"--ssp {str(path)!r}: entry {member!r} lies outside the archive")
        zf.extractall(out)
    return out


def _value(el):
    """The value of an ``ssv:Parameter``'s typed child (Real, Integer, Boolean)."""
    for child in el:
        kind, value = child.tag.split("}")[-1], child.get("value")
        if value is None:
            continue
        if kind == "Real":
            return float(value)
        if kind in ("Integer", "Enumeration"):
            return int(value)
        if kind == "Boolean":
            return value.strip().lower() in ("true", "1")
    return None


def _components(root, base: Path, source: str) -> dict:
    out = {}
    system = root.find(f"{_SSD}System")
    if system is None:
        raise ParameterError(f"--ssp {source}: SystemStructure.ssd has no ssd:System")
    for comp in system.iter(f"{_SSD}Component"):
        name, src = comp.get("name"), comp.get("source")
        if not name or not src:
            raise ParameterError(f"--ssp {source}: a component without name or source")
        fmu = base / src
        if not fmu.is_file():
            raise ParameterError(f"--ssp {source}: component {name}: FMU {src!r} not found")
        params = {}
        for p in comp.iter(f"{_SSV}Parameter"):
            v = _value(p)
            if v is not None:
                params[p.get("name")] = v
        out[name] = (fmu, params)
    return out


def _is_foreign(fmu: Path) -> bool:
    try:
        md = _description(fmu)
    except Exception as exc:  # fmpy raises plain exceptions for bad archives
        raise ParameterError(f"--ssp: {fmu.name} is not a readable FMU: {exc}") from None
    return (md.generationTool or "") != HMCACC_TOOL


def _common_starts(role: str, comps: list) -> dict:
    """Parameters with one value in every component of a role (the others stay with the loop)."""
    first = comps[0][1]
    out = {}
    for k, v in first.items():
        if all(c[1].get(k) == v for c in comps[1:]):
            out[k] = v
        else:
            log.info("ssp: %s parameter %s differs between components; the loop sets the initial state", role, k)
    return out


def _read_ssd(path: Path) -> tuple:
    """``(directory, root element)`` of the SSP's ``SystemStructure.ssd`` (a zipped ``.ssp`` is
    unpacked to a temporary directory)."""
    if not path.exists():
        raise ParameterError(f"--ssp {str(path)!r} does not exist")
    base = _unpack(path)
    try:
        root = ET.parse(base / "SystemStructure.ssd").getroot()
    except (OSError, ET.ParseError) as exc:
        raise ParameterError(f"--ssp {str(path)!r}: SystemStructure.ssd cannot be read: {exc}") from None
    return base, root


def _platoon_size(comps: dict, source: str) -> tuple:
    """``(n_cav, n_vehicles)`` from the component names: a ``leader``, ``controller1..N`` and
    ``vehicle1..M`` with ``M >= N`` (the CAVs first, then the upstream vehicles)."""
    if "leader" not in comps:
        raise ParameterError(f"--ssp {source!r}: no component named 'leader'")
    idx = {"controller": set(), "driver": set(), "vehicle": set()}
    for name in comps:
        m = _NAME.match(name)
        if m:
            idx[m.group(1)].add(int(m.group(2)))
    n, n_all = len(idx["controller"]), len(idx["vehicle"])
    if n < 1 or idx["controller"] != set(range(1, n + 1)) or idx["vehicle"] != set(range(1, n_all + 1)) \
            or n_all < n:
        raise ParameterError(f"--ssp {source!r}: expected components controller1..controllerN and "
                             f"vehicle1..vehicleM (M >= N), got controllers {sorted(idx['controller'])} and "
                             f"vehicles {sorted(idx['vehicle'])}")
    return n, n_all


def _connections(root) -> list:
    """Every connection ``(start element, start connector, end element, end connector)``."""
    return [(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
            for c in root.iter(f"{_SSD}Connection")]


def _feeding(conns: list, dst: str, dst_var: str, src: str):
    """The connector of ``src`` connected to ``dst.dst_var`` (None if absent)."""
    return next((sv for se, sv, de, dv in conns if se == src and de == dst and dv == dst_var), None)


def _fed_by(conns: list, src: str, src_var: str, dst: str):
    """The connector of ``dst`` that ``src.src_var`` feeds (None if absent)."""
    return next((dv for se, sv, de, dv in conns if se == src and sv == src_var and de == dst), None)


#: The components whose inputs name the signals of the first CAV's vehicle and of the leader.
_READERS = ("controller1", "driver1")


def _read_by(conns: list, var: str, src: str):
    """The connector of ``src`` that feeds ``var`` of the first of :data:`_READERS` it feeds."""
    return next((_feeding(conns, r, var, src) for r in _READERS if _feeding(conns, r, var, src)), None)


def _role_signals(role: str, conns: list) -> dict:
    """The variable map of a foreign role read off the connections of the first CAV (module
    docstring); a signal without a connection maps to None."""
    if role == "vehicle":
        return {"u": _fed_by(conns, "controller1", "u", "vehicle1"),
                **{sig: _read_by(conns, sig, "vehicle1") for sig in ("position", "speed")}}
    if role == "leader":
        return {sig: _read_by(conns, f"pred_{sig}", "leader") for sig in ("position", "speed")}
    signals = {"u": _feeding(conns, "controller1", "u_driver", "driver1")}
    # an input of driver1 is the signal that the same source feeds into controller1
    for se, sv, de, dv in conns:
        if de == "driver1" and se in ("vehicle1", "leader"):
            sig = _fed_by(conns, se, sv, "controller1")
            if sig in ("speed", "position", "pred_speed", "pred_position"):
                signals[sig] = dv
    return signals


def _bind_role(role: str, names: list, comps: dict, conns: list, source: str, dt: float):
    """The :class:`~hm_controller.fmu.foreign.Binding` of a role whose components run an FMU of
    the user's own (one FMU for all of them), or None if they run hmcacc's."""
    foreign = [nm for nm in names if _is_foreign(comps[nm][0])]
    if not foreign:
        return None
    if len(foreign) != len(names) or len({comps[nm][0].resolve() for nm in names}) != 1:
        raise ParameterError(f"--ssp {source!r}: the {role} components must all use one FMU of your own "
                             f"(got {', '.join(f'{nm}: {comps[nm][0].name}' for nm in names)})")
    signals = _role_signals(role, conns)
    missing = [s for s, v in signals.items() if v is None]
    if missing:
        raise ParameterError(f"--ssp {source!r}: no connection gives the {role} signal"
                             f"{'s' if len(missing) > 1 else ''} {', '.join(missing)}")
    rm = RoleMap(role, signals, _common_starts(role, [comps[nm] for nm in names]))
    binding = bind(role, comps[names[0]][0], rm, dt)
    log.info("ssp: %s is %s with map %s", role, comps[names[0]][0].name, signals)
    return binding


def import_ssp(path, dt: float) -> SspImport:
    """Read a platoon SSP (module docstring) for the controller step ``dt`` [s].

    Raises :class:`~hm_controller.validation.ParameterError` for an SSP that is not of that
    structure, and (through :func:`~hm_controller.fmu.foreign.bind`) for a foreign FMU whose
    connected variables are missing, ill-typed, of the wrong causality or of incompatible units.
    """
    path = Path(path)
    source = str(path)
    base, root = _read_ssd(path)
    comps = _components(root, base, source)
    n, n_all = _platoon_size(comps, source)
    conns = _connections(root)
    roles = {"vehicle": [f"vehicle{i}" for i in range(1, n_all + 1)],
             "driver": [f"driver{i}" for i in range(1, n + 1) if f"driver{i}" in comps],
             "leader": ["leader"]}
    bindings = {}
    for role, names in roles.items():
        b = _bind_role(role, names, comps, conns, source, dt)
        if b is not None:
            bindings[role] = b
    return SspImport(bindings, n, n_all - n, base)
