"""SSP export of a platoon and its run with an independent master (libcosim, through libcosimpy).

:func:`export_ssp` writes the platoon of :func:`hm_controller.fmu.platoon.platoon_instances` and
:func:`~hm_controller.fmu.platoon.platoon_connections` as a System Structure Package (SSP 1.0):
``SystemStructure.ssd`` (components, connectors, inline parameter sets, connections, default
experiment) and the FMI 2.0 FMUs under ``resources/``; as a directory or a zipped ``.ssp``.

:func:`run_libcosim` runs it with libcosim's fixed-step algorithm. libcosim is FMI 2.0 only, and
its fixed-step algorithm steps every FMU in parallel and only then transfers outputs to inputs
(Jacobi); it has no way to order the calls within a step (controller before its vehicle), so it
runs the ``jacobi`` coupling of the fmpy master, not the simulator's ``sequential`` semantics. It
also has no master-side V2V channel: plans are direct connections (delay 1 step, no loss), and the
recorded driver (played by the fmpy master) cannot be expressed.

The system carries OpenModelica's annotation (``ssc:Annotation type="org.openmodelica"`` with an
``oms:FixedStepMaster`` of step ``dt``), without which OMSimulator does not load the SSD; libcosim
ignores it. The SSD validates against the SSP 1.0 XSD (the copy fmpy ships in ``fmpy/ssp/schema``;
checked by ``tests/test_fmu_ssp.py``).
"""

from __future__ import annotations

import logging
import math
import os
import shutil
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from ..sim.spec import PlatoonSpec
from ..validation import ParameterError
from .parameters import fmu_bound
from .build import ensure_built
from .fmi import Slave
from .platoon import platoon_connections, platoon_instances

__all__ = ["export_ssp", "run_libcosim", "libcosim_available"]

log = logging.getLogger(__name__)

_NS = ('xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
       'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
       'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
       'xmlns:oms="https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"')

#: Tolerances written into the OMSimulator annotation (its fixed-step master does not use them for
#: these fixed-step FMUs, but its SSD reader expects the attributes).
OMS_TOLERANCE = 1e-4


def _oms_annotation(dt: float, indent: str) -> list:
    """The system annotation OpenModelica's OMSimulator needs to load the SSD: its fixed-step
    master ("oms-ma") with the communication step ``dt`` [s]. Other importers ignore it (SSP 1.0
    annotations of a foreign ``type``)."""
    return [f"{indent}<ssd:Annotations>",
            f'{indent}  <ssc:Annotation type="org.openmodelica">',
            f"{indent}    <oms:Annotations>",
            f"{indent}      <oms:SimulationInformation>",
            f'{indent}        <oms:FixedStepMaster description="oms-ma" stepSize="{float(dt)!r}" '
            f'absoluteTolerance="{OMS_TOLERANCE!r}" relativeTolerance="{OMS_TOLERANCE!r}"/>',
            f"{indent}      </oms:SimulationInformation>",
            f"{indent}    </oms:Annotations>",
            f"{indent}  </ssc:Annotation>",
            f"{indent}</ssd:Annotations>"]
#: SSP type of each variable type; an enumeration's value is written as its integer code.
_SSC = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean", "Enumeration": "Integer"}


def libcosim_available() -> bool:
    """True if libcosimpy can be imported."""
    try:
        import libcosimpy.CosimExecution  # noqa: F401
    except ImportError:
        return False
    return True


def _fmt(ty: str, value) -> str:
    if ty == "Boolean":
        return "true" if value else "false"
    if ty in ("Int32", "Enumeration"):
        return str(int(value))
    return repr(float(value))


def _scalars(ref, value):
    """(name, type, value) of every FMI 2 scalar of a variable (arrays element by element)."""
    if ref.count > 1:
        vals = np.asarray(value, dtype=float).ravel()
        return [(f"{ref.name}[{i + 1}]", ref.type, vals[i]) for i in range(ref.count)]
    return [(ref.name, ref.type, value)]


def _start_values(ref):
    """The model description's start value(s) of a variable, as numbers."""
    st = ref.start
    if ref.count > 1:
        vals = st if isinstance(st, list) else str(st).split()
        vals = [float(v) for v in vals]
        return np.full(ref.count, vals[0]) if len(vals) == 1 else np.asarray(vals)
    if ref.type == "Boolean":
        return str(st).lower() in ("true", "1")
    return float(st) if st is not None else math.nan


def export_ssp(spec: PlatoonSpec, profile, initial_gaps, initial_plans, path, duration: float,
               fmu_dir: Path | None = None) -> Path:
    """Write the platoon as an SSP (a directory, or a zip if ``path`` ends in ``.ssp``).

    Parameters
    ----------
    spec, profile, initial_gaps, initial_plans
        As for :class:`~hm_controller.sim.engines.fmu.FmuEngine`.
    path : str or Path
        Output directory or ``.ssp`` file.
    duration : float
        Stop time of the default experiment [s].

    Returns
    -------
    Path
        The directory or archive written.
    """
    if spec.v2v_delay != 1 or spec.packet_loss > 0:
        raise ParameterError("an SSP connects plans directly: v2v_delay must be 1 and packet_loss 0, got "
                             f"{spec.v2v_delay} and {spec.packet_loss}")
    path = Path(path)
    insts = platoon_instances(spec, profile, initial_gaps, initial_plans)
    conns = platoon_connections(spec)
    fmus = {i.model: ensure_built(i.model, 2, fmu_dir) for i in insts}
    refs = {}
    for model, fmu in fmus.items():
        probe = Slave(fmu, "probe")
        refs[model] = probe.vars
        probe.free()
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<ssd:SystemStructureDescription {_NS} name="platoon" version="1.0">',
             '  <ssd:System name="platoon">', "    <ssd:Elements>"]
    used = {}
    for a, va, b, vb in conns:
        used.setdefault(a, set()).add(va)
        used.setdefault(b, set()).add(vb)
    for inst in insts:
        vars_ = refs[inst.model]
        lines.append(f'      <ssd:Component name="{inst.name}" source="resources/{inst.model}.fmu">')
        lines.append("        <ssd:Connectors>")
        for vname in sorted(used.get(inst.name, ())):
            ref = vars_[vname]
            kind = "output" if ref.causality == "output" else "input"
            for sname, ty, _ in _scalars(ref, np.zeros(ref.count) if ref.count > 1 else 0.0):
                lines.append(f'          <ssd:Connector name={quoteattr(sname)} kind="{kind}"><ssc:{_SSC[ty]}/></ssd:Connector>')
        lines.append("        </ssd:Connectors>")
        lines += ["        <ssd:ParameterBindings>", "          <ssd:ParameterBinding>",
                  "            <ssd:ParameterValues>",
                  f'              <ssv:ParameterSet version="1.0" name="{inst.name}_start">',
                  "                <ssv:Parameters>"]
        for vname, value in inst.params.items():
            ref = vars_[vname]
            starts = _scalars(ref, _start_values(ref))
            for (sname, ty, val), (_, _, start) in zip(_scalars(ref, value), starts):
                if ty == "Float64":
                    val = fmu_bound(val)  # a bound switched off: the FMUs' finite sentinel
                if ty == "Float64" and float(val) == float(start):
                    continue  # write only what differs from the start value
                lines.append(f'                  <ssv:Parameter name={quoteattr(sname)}><ssv:{_SSC[ty]} '
                             f'value="{_fmt(ty, val)}"/></ssv:Parameter>')
        lines += ["                </ssv:Parameters>", "              </ssv:ParameterSet>",
                  "            </ssd:ParameterValues>", "          </ssd:ParameterBinding>",
                  "        </ssd:ParameterBindings>", "      </ssd:Component>"]
    lines += ["    </ssd:Elements>", "    <ssd:Connections>"]
    for a, va, b, vb in conns:
        ra, rb = refs[next(i.model for i in insts if i.name == a)][va], refs[next(i.model for i in insts if i.name == b)][vb]
        for (sa, _, _), (sb, _, _) in zip(_scalars(ra, np.zeros(ra.count)), _scalars(rb, np.zeros(rb.count))):
            lines.append(f'      <ssd:Connection startElement="{a}" startConnector={quoteattr(sa)} '
                         f'endElement="{b}" endConnector={quoteattr(sb)}/>')
    lines.append("    </ssd:Connections>")
    lines += _oms_annotation(spec.config.dt, "    ")
    lines += ["  </ssd:System>",
              f'  <ssd:DefaultExperiment startTime="0" stopTime="{float(duration)!r}"/>',
              "</ssd:SystemStructureDescription>", ""]
    ssd = "\n".join(lines)
    if path.suffix == ".ssp":
        path.parent.mkdir(parents=True, exist_ok=True)
        part = path.with_name(f".{path.name}.{os.getpid()}.part")
        with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("SystemStructure.ssd", ssd)
            for model, fmu in fmus.items():
                zf.write(fmu, f"resources/{model}.fmu")
        os.replace(part, path)  # whole or not at all
    else:
        (path / "resources").mkdir(parents=True, exist_ok=True)
        (path / "SystemStructure.ssd").write_text(ssd, encoding="utf-8")
        for model, fmu in fmus.items():
            shutil.copyfile(fmu, path / "resources" / f"{model}.fmu")
    return path


def run_libcosim(ssp_dir, dt: float, n_steps: int, n_vehicles: int) -> dict:
    """Run an exported platoon with libcosim's fixed-step algorithm.

    Parameters
    ----------
    ssp_dir : Path
        Directory written by :func:`export_ssp`.
    dt : float
        Base step [s] (a whole number of nanoseconds).
    n_steps : int
        Steps to run.
    n_vehicles : int
        Leader plus followers (``leader``, ``vehicle1`` .. ``vehicle{n_vehicles-1}``).

    Returns
    -------
    dict
        ``x``, ``v``, ``a``: arrays (n_steps + 1, n_vehicles) of positions [m], speeds [m/s],
        accelerations [m/s^2] after each step (row 0: the initial values).

    Raises
    ------
    ImportError
        If libcosimpy is not installed (:func:`libcosim_available`).
    """
    if not libcosim_available():
        raise ImportError("run_libcosim needs libcosim's Python binding: pip install libcosimpy (the cosim extra)")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    step_ns = int(round(dt * 1e9))
    if abs(step_ns * 1e-9 - dt) > 1e-15:
        raise ParameterError(f"dt must be a whole number of nanoseconds for libcosim, got {dt}")
    ex = CosimExecution.from_ssp_file(str(ssp_dir), step_ns)
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    names = ["leader"] + [f"vehicle{i}" for i in range(1, n_vehicles)]
    idx = [ex.slave_index_from_instance_name(nm) for nm in names]
    vrefs = {}
    for j, si in zip(names, idx):
        table = {v.name.decode() if isinstance(v.name, bytes) else v.name: v.reference for v in ex.slave_variables(si)}
        vrefs[j] = [table["x"], table["v"], table["a"]]
    out = {k: np.full((n_steps + 1, n_vehicles), np.nan) for k in ("x", "v", "a")}
    for k in range(n_steps + 1):
        if k > 0 and not ex.step(1):
            raise RuntimeError(f"libcosim step {k} failed")
        if k == 0:
            # the observer reports after the first step only; row 0 is filled by the caller
            continue
        for col, (nm, si) in enumerate(zip(names, idx)):
            x, v, a = obs.last_real_values(si, vrefs[nm])
            out["x"][k, col], out["v"][k, col], out["a"][k, col] = x, v, a
    return out
