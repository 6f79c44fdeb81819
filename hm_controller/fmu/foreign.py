"""A user's own vehicle, driver and leader FMUs in the platoon, by a variable map.

The FMU engine (:class:`hm_controller.sim.engines.fmu.FmuEngine`) runs hmcacc's own ``Vehicle``,
``HumanDriver`` and ``Leader`` FMUs unless a role is given a *foreign* FMU: an FMI 2.0 or 3.0
co-simulation FMU exported by another tool, with its own variable names, units and step. The map
(a TOML file, one table per role) names, for each signal the loop needs, the FMU's variable::

    [vehicle]                      # one table per role: vehicle, driver, leader
    u = "accel_cmd"                # the loop's signal = the FMU's variable
    position = "x"
    speed = "v_kmh"                # unit taken from the FMU's declaration (km/h) and converted
    acceleration = "a"
    position_start = "x0"          # parameters that take the loop's initial state
    speed_start = "v0"
    [vehicle.start]                # optional start values / parameters, by the FMU's names
    mass = 1500.0

The signals of each role are :data:`SIGNALS`; besides them a role table may hold ``start`` (the
table above) and ``step``, the FMU's own communication step [s] when it differs from the
controller's ``dt``: a divisor of ``dt`` (the master steps the FMU ``dt / step`` times per
control interval, the inputs held) or a whole multiple of it (the FMU steps once every
``step / dt`` intervals, its outputs held in between). Without ``step`` the FMU makes one
``doStep`` of ``dt`` per interval.

Every signal is converted to SI with the ``BaseUnit`` factor and offset of the unit the FMU
declares (``value_SI = factor * value + offset``; a variable without a unit is taken as SI). A
unit of another dimension than the signal's (a length where a speed is expected), a missing
variable, a variable that is not a real number, and a wrong causality are refused, naming the
variable, when the map is bound to the FMU (:func:`bind`), before any FMU is instantiated.

Roles: ``vehicle`` replaces the ``Vehicle`` FMU of every follower (CAVs and upstream vehicles);
``driver`` replaces the ``HumanDriver`` of every CAV (the upstream IDM drivers stay), and its
command is always active; ``leader`` replaces the ``Leader`` FMU (the scenario's speed profile is
then not used: the FMU defines the leader's motion). Without ``position_start`` the master shifts
the FMU's positions to the loop's frame (the leader at ``x = 0``, docs/simulation_loop.md,
initial conditions); without ``speed_start`` the FMU's initial speed must be the loop's.
Without ``acceleration`` the recorded acceleration is the change of speed over the FMU's last
step divided by that step.
"""

from __future__ import annotations

import logging
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..validation import ParameterError
from .fmi import Slave, _description

__all__ = ["ROLES", "SIGNALS", "RoleMap", "Conversion", "Binding", "load_map", "parse_map", "bind",
           "bind_all", "ForeignAgent"]

log = logging.getLogger(__name__)

ROLES = ("vehicle", "driver", "leader")

#: SI dimensions as ``BaseUnit`` exponents (kg, m, s).
LENGTH, SPEED, ACCELERATION = (0, 1, 0), (0, 1, -1), (0, 1, -2)
_DIM_NAMES = {LENGTH: "a length [m]", SPEED: "a speed [m/s]", ACCELERATION: "an acceleration [m/s2]"}

#: The signals of each role: name -> (causality the FMU's variable must have, dimension, required).
SIGNALS = {
    "vehicle": {"u": ("input", ACCELERATION, True), "position": ("output", LENGTH, True),
                "speed": ("output", SPEED, True), "acceleration": ("output", ACCELERATION, False),
                "position_start": ("parameter", LENGTH, False), "speed_start": ("parameter", SPEED, False)},
    "driver": {"u": ("output", ACCELERATION, True), "speed": ("input", SPEED, False),
               "pred_speed": ("input", SPEED, False), "position": ("input", LENGTH, False),
               "pred_position": ("input", LENGTH, False), "gap": ("input", LENGTH, False)},
    "leader": {"position": ("output", LENGTH, True), "speed": ("output", SPEED, True),
               "acceleration": ("output", ACCELERATION, False), "position_start": ("parameter", LENGTH, False)},
}
#: Keys of a role table that are not signals.
_OTHER_KEYS = ("start", "step")

#: Unit names taken as SI when the FMU declares no definition for them.
_SI_NAMES = {"m": LENGTH, "m/s": SPEED, "m/s2": ACCELERATION, "m/s^2": ACCELERATION, "m.s-1": SPEED,
             "m.s-2": ACCELERATION}

#: Relative tolerance of a step that must divide, or be a multiple of, the controller's step.
_STEP_RTOL = 1e-9


@dataclass(frozen=True)
class RoleMap:
    """One table of the map: the FMU's variable of each signal, start values and the step.

    Attributes
    ----------
    role : str
        ``vehicle``, ``driver`` or ``leader``.
    signals : dict
        Signal name (a key of ``SIGNALS[role]``) -> the FMU's variable name.
    start : dict
        The FMU's variable name -> start value (number or bool), set before initialisation.
    step : float or None
        The FMU's communication step [s]; None: the controller's step.
    """

    role: str
    signals: dict
    start: dict = field(default_factory=dict)
    step: float | None = None

    def __post_init__(self):
        if self.role not in ROLES:
            raise ParameterError(f"map role must be one of {', '.join(ROLES)}, got {self.role!r}")
        known = SIGNALS[self.role]
        for sig, var in self.signals.items():
            if sig not in known:
                raise ParameterError(f"[{self.role}] {sig}: not a signal of the {self.role} role (expected one "
                                     f"of {', '.join([*known, *_OTHER_KEYS])})")
            if not isinstance(var, str) or not var:
                raise ParameterError(f"[{self.role}] {sig} must name an FMU variable (a string), got {var!r}")
        missing = [s for s, (_, _, req) in known.items() if req and s not in self.signals]
        if missing:
            raise ParameterError(f"[{self.role}] needs the signal{'s' if len(missing) > 1 else ''} "
                                 f"{', '.join(missing)} (got {', '.join(self.signals) or 'none'})")
        for name, value in self.start.items():
            if isinstance(value, bool) or (isinstance(value, (int, float)) and math.isfinite(value)):
                continue
            raise ParameterError(f"[{self.role}.start] {name} must be a finite number or a boolean, got {value!r}")
        if self.step is not None and not (isinstance(self.step, (int, float)) and not isinstance(self.step, bool)
                                          and math.isfinite(self.step) and self.step > 0):
            raise ParameterError(f"[{self.role}] step must be a number > 0 s, got {self.step!r}")


def parse_map(data: dict, source: str = "map") -> dict:
    """The role tables of a parsed map (a dict as :mod:`tomllib` returns it): role -> RoleMap."""
    if not isinstance(data, dict) or not data:
        raise ParameterError(f"{source}: the map needs at least one table of {', '.join(ROLES)}")
    out = {}
    for role, table in data.items():
        if role not in ROLES:
            raise ParameterError(f"{source}: table [{role}] is not a role (expected {', '.join(ROLES)})")
        if not isinstance(table, dict):
            raise ParameterError(f"{source}: [{role}] must be a table, got {table!r}")
        start = table.get("start", {})
        if not isinstance(start, dict):
            raise ParameterError(f"{source}: [{role}.start] must be a table, got {start!r}")
        signals = {k: v for k, v in table.items() if k not in _OTHER_KEYS}
        out[role] = RoleMap(role, signals, dict(start), table.get("step"))
    return out


def load_map(path) -> dict:
    """Read a map file (TOML, the module docstring): role -> :class:`RoleMap`."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except OSError as exc:
        raise ParameterError(f"--fmu-map {str(path)!r} cannot be read: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"--fmu-map {str(path)!r} is not valid TOML: {exc}") from None
    return parse_map(data, str(path))


@dataclass(frozen=True)
class Conversion:
    """``value_SI = factor * value + offset`` of one variable (its unit's ``BaseUnit``).

    :class:`ForeignAgent` applies the factors and offsets of all its outputs at once (arrays);
    :meth:`from_si` converts the loop's initial state to the FMU's units.
    """

    factor: float = 1.0
    offset: float = 0.0

    def from_si(self, value):
        """The FMU's value of the SI value ``value``: ``(value - offset) / factor``."""
        return (value - self.offset) / self.factor


@dataclass(frozen=True)
class Binding:
    """A map bound to an FMU and checked against its model description.

    Attributes
    ----------
    role : str
        The role.
    path : Path
        The ``.fmu``.
    map : RoleMap
        The map's table of the role.
    conversions : dict
        Signal -> :class:`Conversion` to SI.
    substeps : int
        ``doStep`` calls per control interval (``dt / step``; 1 without ``step``).
    every : int
        Control intervals per ``doStep`` (``step / dt``; 1 without ``step``).
    """

    role: str
    path: Path
    map: RoleMap
    conversions: dict
    substeps: int = 1
    every: int = 1

    def var(self, signal: str) -> str | None:
        """The FMU's variable of ``signal`` (None if the map does not give it)."""
        return self.map.signals.get(signal)


def _unit_of(sv):
    unit = getattr(sv, "unit", None)
    if unit is None and getattr(sv, "declaredType", None) is not None:
        unit = getattr(sv.declaredType, "unit", None)
    return unit


def _conversion(md, sv, role: str, signal: str, dim) -> Conversion:
    """The SI conversion of variable ``sv`` for a signal of dimension ``dim`` (ParameterError if
    the units are incompatible)."""
    unit = _unit_of(sv)
    if unit is None:
        log.info("%s: variable %s has no unit, taken as SI", role, sv.name)
        return Conversion()
    defs = {u.name: u for u in (md.unitDefinitions or [])}
    where = f"[{role}] {signal} = {sv.name!r}"
    if unit in defs and defs[unit].baseUnit is not None:
        bu = defs[unit].baseUnit
        exps = (bu.kg, bu.m, bu.s)
        others = {k: getattr(bu, k) for k in ("A", "K", "mol", "cd", "rad") if getattr(bu, k)}
        if exps != dim or others:
            raise ParameterError(f"{where}: unit {unit!r} is not {_DIM_NAMES[dim]} (its base unit is kg^{bu.kg} "
                                 f"m^{bu.m} s^{bu.s}{''.join(f' {k}^{e}' for k, e in others.items())})")
        factor, offset = float(bu.factor), float(bu.offset)
        if not (math.isfinite(factor) and factor != 0 and math.isfinite(offset)):
            raise ParameterError(f"{where}: unit {unit!r} has an unusable factor {factor} / offset {offset}")
        return Conversion(factor, offset)
    if _SI_NAMES.get(unit) == dim:
        return Conversion()
    if unit in _SI_NAMES:
        raise ParameterError(f"{where}: unit {unit!r} is not {_DIM_NAMES[dim]}")
    raise ParameterError(f"{where}: unit {unit!r} has no base-unit definition in the model description "
                         f"(expected {_DIM_NAMES[dim]})")


def _steps(role: str, step: float | None, dt: float) -> tuple:
    """``(substeps, every)`` of an FMU step ``step`` [s] for the controller step ``dt`` [s]."""
    if step is None:
        return 1, 1
    if step <= dt:
        n = round(dt / step)
        if n >= 1 and abs(n * step - dt) <= _STEP_RTOL * dt:
            return n, 1
    else:
        m = round(step / dt)
        if abs(m * dt - step) <= _STEP_RTOL * step:
            return 1, m
    raise ParameterError(f"[{role}] step must divide the controller's step dt = {dt} s or be a whole multiple "
                         f"of it, got {step} s")


def bind(role: str, fmu, role_map: RoleMap, dt: float) -> Binding:
    """Check ``role_map`` against the model description of ``fmu`` and return the binding.

    Raises :class:`~hm_controller.validation.ParameterError` naming the variable for a missing
    variable, a variable that is not a real number, a wrong causality or an incompatible unit;
    and for a start value of a missing, non-settable or differently typed variable.
    """
    path = Path(fmu)
    if not path.is_file():
        raise ParameterError(f"--{role}-fmu {str(path)!r} is not a file")
    try:
        md = _description(path)
    except Exception as exc:  # fmpy raises plain exceptions for a bad archive or XML
        raise ParameterError(f"--{role}-fmu {str(path)!r} is not a readable FMU: {exc}") from None
    if md.coSimulation is None:
        raise ParameterError(f"--{role}-fmu {str(path)!r} has no co-simulation interface (FMI 2/3 CS needed)")
    svs = {sv.name: sv for sv in md.modelVariables}
    conv = {}
    for signal, var in role_map.signals.items():
        caus, dim, _ = SIGNALS[role][signal]
        where = f"[{role}] {signal} = {var!r}"
        sv = svs.get(var)
        if sv is None:
            raise ParameterError(f"{where}: {md.modelName} has no variable {var!r}")
        if sv.type not in ("Real", "Float64"):
            raise ParameterError(f"{where}: the variable is {sv.type}, expected a real number (Real/Float64)")
        if getattr(sv, "dimensions", None):
            raise ParameterError(f"{where}: the variable is an array, expected a scalar")
        if sv.causality != caus:
            raise ParameterError(f"{where}: the variable's causality is {sv.causality!r}, expected {caus!r}")
        if caus == "parameter" and sv.variability not in ("fixed", "tunable"):
            raise ParameterError(f"{where}: the parameter is {sv.variability}, it cannot be set")
        conv[signal] = _conversion(md, sv, role, signal, dim)
    mapped = set(role_map.signals.values())
    for name, value in role_map.start.items():
        where = f"[{role}.start] {name}"
        sv = svs.get(name)
        if sv is None:
            raise ParameterError(f"{where}: {md.modelName} has no variable {name!r}")
        if name in mapped:
            raise ParameterError(f"{where}: the variable is mapped to a signal, the loop sets it")
        if sv.causality not in ("parameter", "input") or sv.variability == "constant":
            raise ParameterError(f"{where}: the variable ({sv.causality}, {sv.variability}) cannot be set")
        if sv.type == "Boolean" and not isinstance(value, bool):
            raise ParameterError(f"{where}: the variable is Boolean, got {value!r}")
        if sv.type in ("Integer", "Int32", "Int64", "Enumeration") and not (isinstance(value, int)
                                                                             and not isinstance(value, bool)):
            raise ParameterError(f"{where}: the variable is {sv.type}, expected an integer, got {value!r}")
        if sv.type in ("Real", "Float64") and isinstance(value, bool):
            raise ParameterError(f"{where}: the variable is {sv.type}, expected a number, got {value!r}")
        if sv.type not in ("Real", "Float64", "Boolean", "Integer", "Int32", "Int64", "Enumeration"):
            raise ParameterError(f"{where}: variables of type {sv.type} cannot be set by the map")
    n, m = _steps(role, role_map.step, dt)
    return Binding(role, path, role_map, conv, n, m)


def bind_all(fmus: dict, fmu_map: dict, dt: float) -> dict:
    """Bind each role's FMU (role -> path) to its table of ``fmu_map``: role -> :class:`Binding`.

    Every FMU needs its table, and every table its FMU (a table without an FMU would be ignored).
    """
    fmus = {r: p for r, p in fmus.items() if p is not None}
    for role in fmus:
        if role not in fmu_map:
            raise ParameterError(f"--{role}-fmu needs a [{role}] table in the map, which has "
                                 f"{', '.join(f'[{r}]' for r in fmu_map) or 'none'}")
    for role in fmu_map:
        if role not in fmus:
            raise ParameterError(f"the map's [{role}] table needs --{role}-fmu (it would be ignored)")
    return {role: bind(role, fmus[role], fmu_map[role], dt) for role in fmus}


class ForeignAgent:
    """One instance of a foreign FMU in the loop, in SI units and the loop's position frame.

    ``write(values)`` sets the inputs (``inputs`` order, SI), ``do_step(dt, t)`` advances one
    control interval (sub-steps or multi-rate, :class:`Binding`), ``read()`` returns the outputs
    (``outputs`` order, SI; positions shifted to the loop's frame; a missing acceleration is the
    change of speed over the FMU's last step divided by its length). The names mirror
    :class:`~hm_controller.fmu.fmi.Slave` and :class:`~hm_controller.fmu.fmi.Channel`, so that
    the engine drives both alike.

    Parameters
    ----------
    binding : Binding
        The checked map.
    name : str
        Instance name.
    inputs : sequence of str
        Input signals in the order of :meth:`write` (those the map does not give are dropped).
    outputs : sequence of str
        Output signals in the order of :meth:`read`.
    x0, v0 : float or None
        The loop's initial position [m] and speed [m/s] of this agent (None: not checked).
    """

    def __init__(self, binding: Binding, name: str, inputs=(), outputs=(), x0=None, v0=None):
        self.binding = binding
        self.slave = Slave(binding.path, name)
        self._inputs = [s for s in inputs if binding.var(s) is not None]
        self._in_pos = [i for i, s in enumerate(inputs) if binding.var(s) is not None]
        self._outputs = list(outputs)
        self._offset = 0.0
        self._a_fd = 0.0   # the change of speed over the FMU's last step / its length
        self._k = 0
        self._initialise(x0, v0)
        self._open_channels()
        self._cache = self._raw()
        self._align(x0, v0)

    def _initialise(self, x0, v0) -> None:
        """Initialisation mode: the map's start values, and the loop's initial position [m] and
        speed [m/s] where the map names parameters for them (``position_start``,
        ``speed_start``); the instance is freed if the FMU refuses a value."""
        b, s = self.binding, self.slave
        conv = b.conversions
        try:
            s.enter_init(0.0)
            s.set_many(b.map.start)
            for value, signal in ((x0, "position_start"), (v0, "speed_start")):
                if value is not None and b.var(signal):
                    s.set(b.var(signal), conv[signal].from_si(value))
            s.exit_init()
        except Exception:
            s.free()
            raise

    def _open_channels(self) -> None:
        """The input and output channels of the mapped signals, with their SI factors and offsets."""
        b, s = self.binding, self.slave
        conv = b.conversions
        self._in = s.channel([b.var(x) for x in self._inputs], write=True) if self._inputs else None
        self._in_f = np.array([conv[x].factor for x in self._inputs])
        self._in_o = np.array([conv[x].offset for x in self._inputs])
        have = [x for x in self._outputs if b.var(x) is not None]
        self._out = s.channel([b.var(x) for x in have])
        self._out_idx = {x: j for j, x in enumerate(have)}
        self._out_f = np.array([conv[x].factor for x in have])
        self._out_o = np.array([conv[x].offset for x in have])

    def _align(self, x0, v0) -> None:
        """The FMU's initial state against the loop's: without ``position_start`` its positions
        are shifted to the loop's frame; its initial speed must be the loop's ``v0`` [m/s]
        (:class:`~hm_controller.validation.ParameterError` naming the variable otherwise)."""
        b = self.binding
        if "position" in self._out_idx and x0 is not None and not b.var("position_start"):
            self._offset = x0 - self._cache[self._out_idx["position"]]
        if "speed" not in self._out_idx or v0 is None:
            return
        v_fmu = self._cache[self._out_idx["speed"]]
        if abs(v_fmu - v0) > 1e-9 * max(1.0, abs(v0)):
            self.free()
            how = ("" if b.var("speed_start") else
                   "; map speed_start to the FMU's initial-speed parameter, or set it in the start table")
            raise ParameterError(f"[{b.role}] speed = {b.var('speed')!r}: the FMU starts at "
                                 f"{float(v_fmu)!r} m/s, the loop at {float(v0)!r} m/s{how}")

    def _raw(self) -> np.ndarray:
        return self._out_f * self._out.read() + self._out_o

    def write(self, values) -> None:
        """Set the inputs (SI values in the order of ``inputs``)."""
        if self._in is not None:
            vals = np.asarray(values, dtype=float)[self._in_pos]
            self._in.write((vals - self._in_o) / self._in_f)

    def do_step(self, dt: float, t: float) -> None:
        """Advance the control interval ``[t, t + dt]`` [s]."""
        b = self.binding
        k, self._k = self._k, self._k + 1
        if b.every > 1:
            if k % b.every:
                return            # between the FMU's steps its outputs are held
            self.slave.do_step(b.every * dt, t)
        else:
            h = dt / b.substeps
            for j in range(b.substeps):
                self.slave.do_step(h, t + j * h)
        new = self._raw()
        if "speed" in self._out_idx:
            i = self._out_idx["speed"]
            self._a_fd = (new[i] - self._cache[i]) / (b.every * dt)
        self._cache = new

    def read(self) -> np.ndarray:
        """The outputs (SI, in the order of ``outputs``)."""
        out = np.empty(len(self._outputs))
        for j, sig in enumerate(self._outputs):
            i = self._out_idx.get(sig)
            if i is not None:
                out[j] = self._cache[i] + (self._offset if sig == "position" else 0.0)
            elif sig == "acceleration":
                out[j] = self._a_fd
            else:
                out[j] = 0.0
        return out

    def free(self) -> None:
        """freeInstance."""
        self.slave.free()
