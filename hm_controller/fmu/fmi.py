"""One Pythonic layer over fmpy's FMI 2 and FMI 3 co-simulation classes, for both versions.

:class:`Slave` loads an FMU (FMI 2.0 or 3.0), addresses variables by name (arrays as one name:
FMI 3 arrays, FMI 2 scalars ``name[1] .. name[n]``), captures the FMU's log messages in
:attr:`Slave.messages`, and raises :class:`FMUError` (naming the FMI function and the last logged
message) whenever a call returns ``Error`` or worse. The masters (:mod:`hm_controller.sim.engines.fmu`) and the tests use
it, so the FMI specifics live here only.
"""

from __future__ import annotations

import atexit
import copy
import logging
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException

__all__ = ["FMUError", "VarRef", "Slave", "Channel", "unpack"]

log = logging.getLogger(__name__)

_UNZIPPED: dict = {}
_DESCRIPTIONS: dict = {}
#: One loaded fmpy FMU object per (file, version): it keeps the shared library loaded for the
#: process; instances are shallow copies that share its bound functions (no re-binding per instance).
_TEMPLATES: dict = {}


_LIBC = []


def _libc():
    """The C library (its calloc/free are the FMI 2 memory callbacks); loaded once."""
    if not _LIBC:
        from ctypes import cdll, util
        _LIBC.append(cdll.LoadLibrary(util.find_library("c")))
    return _LIBC[0]


def _key(path: Path):
    path = Path(path).resolve()
    return (str(path), path.stat().st_mtime_ns)


def _description(path: Path):
    key = _key(path)
    md = _DESCRIPTIONS.get(key)
    if md is None:
        md = _DESCRIPTIONS[key] = read_model_description(str(path))
    return md


class FMUError(RuntimeError):
    """An FMI call returned Error (or Discard/Fatal); the message holds the FMU's own message."""

    def __init__(self, function: str, status: int, message: str):
        super().__init__(f"{function} returned status {status}: {message}")
        self.function = function
        self.status = status
        self.fmu_message = message


@dataclass(frozen=True)
class VarRef:
    """A variable of the model description, by name: type, value references, element count."""

    name: str
    type: str          # "Float64", "Int32", "Boolean" or "Enumeration" (an integer code)
    vrs: tuple         # FMI 2: one per element; FMI 3: the array's single reference
    count: int
    causality: str
    start: object


def unpack(fmu: Path):
    """Extract ``fmu`` once per process (cached by path and modification time); returns the dir."""
    fmu = Path(fmu).resolve()
    key = (str(fmu), fmu.stat().st_mtime_ns)
    hit = _UNZIPPED.get(key)
    if hit is None or not Path(hit).is_dir():
        if not _UNZIPPED:
            atexit.register(_cleanup_unpacked)
        hit = extract(str(fmu), unzipdir=tempfile.mkdtemp(prefix=f"hmc_{fmu.stem}_"))
        _UNZIPPED[key] = hit
    return hit


def _variables(md) -> dict:
    out = {}
    v2 = md.fmiVersion.startswith("2")
    groups: dict = {}
    for sv in md.modelVariables:
        t = {"Real": "Float64", "Integer": "Int32"}.get(sv.type, sv.type)
        if v2 and sv.name.endswith("]") and "[" in sv.name:
            base = sv.name[:sv.name.index("[")]
            groups.setdefault(base, []).append(sv)
            continue
        count = 1
        if getattr(sv, "dimensions", None):
            count = int(np.prod([int(d.start) for d in sv.dimensions]))
        out[sv.name] = VarRef(sv.name, t, (sv.valueReference,), count, sv.causality, sv.start)
    for base, items in groups.items():
        items.sort(key=lambda s: int(s.name[s.name.index("[") + 1:-1]))
        t = {"Real": "Float64", "Integer": "Int32"}.get(items[0].type, items[0].type)
        out[base] = VarRef(base, t, tuple(s.valueReference for s in items), len(items), items[0].causality,
                           [s.start for s in items])
    return out


class Slave:
    """One instance of a co-simulation FMU (FMI 2.0 or 3.0) driven through fmpy.

    Parameters
    ----------
    fmu : str or Path
        The ``.fmu`` file.
    instance_name : str
        Name of the instance (in log messages).
    logging_on : bool
        Ask the FMU for debug messages too.
    """

    def __init__(self, fmu, instance_name: str = "instance", logging_on: bool = False):
        from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
        from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE
        from fmpy.fmi3 import FMU3Slave
        self.path = Path(fmu)
        self.md = _description(self.path)
        self.version = 3 if self.md.fmiVersion.startswith("3") else 2
        self.name = instance_name
        self.vars = _variables(self.md)
        self.messages: list = []
        unzipdir = unpack(self.path)
        ident = self.md.coSimulation.modelIdentifier
        kw = dict(guid=self.md.guid, unzipDirectory=unzipdir, modelIdentifier=ident, instanceName="template")
        tkey = _key(self.path)
        if tkey not in _TEMPLATES:
            _TEMPLATES[tkey] = (FMU2Slave if self.version == 2 else FMU3Slave)(**kw)
        if self.version == 2:
            libc = _libc()
            cb = fmi2CallbackFunctions()
            cb.logger = fmi2CallbackLoggerTYPE(self._log2)
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(libc.calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(libc.free)
            # no fmpy logger proxy (it keeps one process-wide pointer to the last Python logger):
            # the messages of these FMUs are plain text with '%' escaped as '%%'
            self._callbacks = cb
            self.fmu = copy.copy(_TEMPLATES[tkey])
            self.fmu.instanceName = instance_name
            self._call(self.fmu.instantiate, "fmi2Instantiate", callbacks=cb, loggingOn=logging_on)
        else:
            self.fmu = copy.copy(_TEMPLATES[tkey])
            self.fmu.instanceName = instance_name
            self._call(self.fmu.instantiate, "fmi3InstantiateCoSimulation", loggingOn=logging_on,
                       logMessage=self._log3)
        if not self.fmu.component:
            self.fmu = None
            raise FMUError("instantiate", 3, self.last_message() or "instantiation returned NULL")
        self._raw_step = getattr(self.fmu.dll, f"fmi{self.version}DoStep")
        self._raw_step_extra = (1,) if self.version == 2 else (True, None, None, None, None)
        self.time = 0.0
        self._getters, self._setters = self._bind()

    # -- logging ------------------------------------------------------------------------------
    def _log2(self, env, instance_name, status, category, message):
        msg = message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message)
        self._record(status, category, msg.replace("%%", "%"))

    def _log3(self, env, status, category, message):
        self._record(status, category, message)

    def _record(self, status, category, message):
        msg = message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message)
        self.messages.append((int(status), msg))
        log.debug("%s [%s] %s", self.name, int(status), msg)

    def last_message(self) -> str:
        """The last message the FMU logged ("" if none)."""
        return self.messages[-1][1] if self.messages else ""

    def _call(self, fn, fname, *args, **kwargs):
        try:
            out = fn(*args, **kwargs)
        except FMICallException as exc:
            raise FMUError(exc.function, exc.status, self.last_message()) from None
        except Exception as exc:  # fmpy raises plain exceptions when instantiate returns NULL
            raise FMUError(fname, 3, self.last_message() or str(exc)) from None
        return out

    # -- variable access ----------------------------------------------------------------------
    def _bind(self):
        f = self.fmu
        if self.version == 2:
            get = {"Float64": f.getReal, "Int32": f.getInteger, "Boolean": f.getBoolean,
                   "Enumeration": f.getInteger}
            put = {"Float64": f.setReal, "Int32": f.setInteger, "Boolean": f.setBoolean,
                   "Enumeration": f.setInteger}
        else:  # FMI 3 enumerations are accessed as Int64
            get = {"Float64": f.getFloat64, "Int32": f.getInt32, "Boolean": f.getBoolean,
                   "Enumeration": f.getInt64}
            put = {"Float64": f.setFloat64, "Int32": f.setInt32, "Boolean": f.setBoolean,
                   "Enumeration": f.setInt64}
        return get, put

    def ref(self, name: str) -> VarRef:
        """The variable ``name`` (KeyError naming the model if absent)."""
        try:
            return self.vars[name]
        except KeyError:
            raise KeyError(f"{self.md.modelName} has no variable {name!r}") from None

    def get(self, name: str):
        """Value of ``name``: a float/int/bool, or an ndarray for an array variable."""
        r = self.ref(name)
        if self.version == 3 and r.count > 1:
            vals = self._call(self._getters[r.type], "get", list(r.vrs), r.count)
        else:
            vals = self._call(self._getters[r.type], "get", list(r.vrs))
        if r.count > 1:
            return np.asarray(vals, dtype=float if r.type == "Float64" else int)
        return vals[0]

    def set(self, name: str, value) -> None:
        """Set ``name`` (a scalar, or a sequence of ``count`` values for an array)."""
        r = self.ref(name)
        if r.count > 1:
            vals = list(np.asarray(value, dtype=float if r.type == "Float64" else int).ravel())
            if len(vals) != r.count:
                raise ValueError(f"{name} needs {r.count} values, got {len(vals)}")
        else:
            vals = [value]
        if r.type == "Boolean":
            vals = [bool(v) for v in vals]
        elif r.type in ("Int32", "Enumeration"):
            vals = [int(v) for v in vals]
        else:
            vals = [float(v) for v in vals]
        self._call(self._setters[r.type], "set", list(r.vrs), vals)

    def channel(self, names, kind: str = "Float64", write: bool = False) -> "Channel":
        """A reusable batch accessor of several variables of one type (one FMI call per use).

        Parameters
        ----------
        names : sequence of str
            Variables (arrays count all their elements), in this order.
        kind : str
            ``"Float64"``, ``"Int32"`` or ``"Boolean"``; ``"Int32"`` also reads and writes
            enumerations (integer codes; FMI 3 accesses them as Int64).
        write : bool
            A setter (``Channel.write(values)``) instead of a getter (``Channel.read()``).
        """
        return Channel(self, [self.ref(n) for n in names], kind, write)

    def set_many(self, values: dict) -> None:
        """Set several variables (a dict name -> value)."""
        for k, v in values.items():
            self.set(k, v)

    # -- life cycle -----------------------------------------------------------------------------
    def enter_init(self, start_time: float = 0.0, stop_time: float | None = None) -> None:
        """setupExperiment (FMI 2) and enterInitializationMode at ``start_time`` [s].

        ``stop_time`` [s], when given, is passed as the defined stop time: the FMU then refuses a
        doStep that would pass it.
        """
        self.time = float(start_time)
        if self.version == 2:
            self._call(self.fmu.setupExperiment, "fmi2SetupExperiment", startTime=start_time, stopTime=stop_time)
            self._call(self.fmu.enterInitializationMode, "fmi2EnterInitializationMode")
        else:
            self._call(self.fmu.enterInitializationMode, "fmi3EnterInitializationMode", startTime=start_time,
                       stopTime=stop_time)

    def exit_init(self) -> None:
        """exitInitializationMode."""
        self._call(self.fmu.exitInitializationMode, "exitInitializationMode")

    def initialize(self, params: dict | None = None, start_time: float = 0.0) -> None:
        """Set parameters, then enter and exit initialisation."""
        self.enter_init(start_time)
        if params:
            self.set_many(params)
        self.exit_init()

    def do_step(self, h: float, t: float | None = None) -> None:
        """doStep from ``t`` (default: the current time) over ``h`` [s] (the raw symbol: fast)."""
        t = self.time if t is None else t
        status = self._raw_step(self.fmu.component, t, h, *self._raw_step_extra)
        if status > 1:
            raise FMUError(f"fmi{self.version}DoStep", status, self.last_message())
        self.time = t + h

    def get_state(self):
        """A copy of the FMU state (getFMUstate)."""
        return self._call(self.fmu.getFMUState if self.version == 3 else self.fmu.getFMUstate, "getFMUState")

    def set_state(self, state) -> None:
        """Restore an FMU state (setFMUstate) and the master-side time."""
        self._call(self.fmu.setFMUState if self.version == 3 else self.fmu.setFMUstate, "setFMUState", state)
        try:
            if self.version == 3:
                self.time = float(self.get("time"))
            else:  # FMI 2 descriptions have no independent variable
                from fmpy.fmi2 import fmi2LastSuccessfulTime
                self.time = float(self._call(self.fmu.getRealStatus, "fmi2GetRealStatus", fmi2LastSuccessfulTime))
        except FMUError:  # a state saved before initialisation: time not readable yet
            self.time = 0.0

    def free_state(self, state) -> None:
        """Free an FMU state."""
        self._call(self.fmu.freeFMUState if self.version == 3 else self.fmu.freeFMUstate, "freeFMUState", state)

    def serialize(self, state) -> bytes:
        """Serialise an FMU state to bytes."""
        f = self.fmu.serializeFMUState if self.version == 3 else self.fmu.serializeFMUstate
        return bytes(self._call(f, "serializeFMUState", state))

    def deserialize(self, data: bytes):
        """An FMU state from serialised bytes."""
        f = self.fmu.deserializeFMUState if self.version == 3 else self.fmu.deSerializeFMUstate
        return self._call(f, "deserializeFMUState", bytes(data))

    def reset(self) -> None:
        """reset: back to the instantiated state with start values."""
        self._call(self.fmu.reset, "reset")
        self.time = 0.0

    def terminate(self) -> None:
        """terminate."""
        self._call(self.fmu.terminate, "terminate")

    def free(self) -> None:
        """freeInstance (safe to call twice); the shared library stays loaded for other instances."""
        if getattr(self, "fmu", None) is not None:
            try:
                getattr(self.fmu, f"fmi{self.version}FreeInstance")(self.fmu.component)
            finally:
                self.fmu = None


class Channel:
    """Pre-built ctypes buffers for one batched get or set (see :meth:`Slave.channel`)."""

    def __init__(self, slave: Slave, refs, kind: str, write: bool):
        from ctypes import c_bool, c_double, c_int, c_int32, c_int64, c_uint
        if kind == "Int32" and refs and all(r.type == "Enumeration" for r in refs):
            kind = "Enumeration"  # integer codes too, through their own FMI functions
        for r in refs:
            if r.type != kind:
                raise TypeError(f"{r.name} is {r.type}, not {kind}")
        self.slave = slave
        vrs = [vr for r in refs for vr in r.vrs]
        self.n_values = sum(r.count for r in refs)
        #: Where each variable's values are in :meth:`read`'s result (name -> slice), so that
        #: callers read by name, never by offset.
        self.slices = {}
        pos = 0
        for r in refs:
            self.slices[r.name] = slice(pos, pos + r.count)
            pos += r.count
        ctype = {"Float64": c_double, "Int32": c_int32 if slave.version == 3 else c_int,
                 "Enumeration": c_int64 if slave.version == 3 else c_int,
                 "Boolean": c_bool if slave.version == 3 else c_int}[kind]
        self._vr = (c_uint * len(vrs))(*vrs)
        self._nvr = len(vrs)
        self._buf = (ctype * self.n_values)()
        f = slave.fmu
        self._double = kind == "Float64"
        self._view = np.ctypeslib.as_array(self._buf) if self._double else None
        self._name = None
        if slave.version == 2:
            self._fn = {("Float64", False): f.fmi2GetReal, ("Float64", True): f.fmi2SetReal,
                        ("Int32", False): f.fmi2GetInteger, ("Int32", True): f.fmi2SetInteger,
                        ("Enumeration", False): f.fmi2GetInteger, ("Enumeration", True): f.fmi2SetInteger,
                        ("Boolean", False): f.fmi2GetBoolean, ("Boolean", True): f.fmi2SetBoolean}[(kind, write)]
            self._args = (f.component, self._vr, self._nvr, self._buf)
        else:
            self._fn = {("Float64", False): f.fmi3GetFloat64, ("Float64", True): f.fmi3SetFloat64,
                        ("Int32", False): f.fmi3GetInt32, ("Int32", True): f.fmi3SetInt32,
                        ("Enumeration", False): f.fmi3GetInt64, ("Enumeration", True): f.fmi3SetInt64,
                        ("Boolean", False): f.fmi3GetBoolean, ("Boolean", True): f.fmi3SetBoolean}[(kind, write)]
            self._args = (f.component, self._vr, self._nvr, self._buf, self.n_values)
        # the raw ctypes symbol that fmpy bound (argtypes set): no per-call Python wrapper
        self._name = self._fn.__name__
        self._raw = getattr(f.dll, self._name)

    def _call(self):
        status = self._raw(*self._args)
        if status > 1:
            raise FMUError(self._name, status, self.slave.last_message())

    def write(self, values) -> None:
        """Set the variables to ``values`` (a flat sequence of ``n_values`` numbers)."""
        if self._double:
            self._view[:] = values
        else:
            self._buf[:] = values
        self._call()

    def read(self):
        """Current values: an ndarray copy for Float64, else a list."""
        self._call()
        return self._view.copy() if self._double else self._buf[:]


def _cleanup_unpacked() -> None:
    """Remove the extracted FMUs of this process (at exit)."""
    for d in list(_UNZIPPED.values()):
        shutil.rmtree(d, ignore_errors=True)
    _UNZIPPED.clear()
