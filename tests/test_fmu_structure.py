"""The ``ModelStructure`` of every FMU is exact: declared non-dependencies hold in the binary.

An importer that sorts the initialisation (OMSimulator, libcosim) reads a missing
``dependencies`` attribute as "depends on every known" and then sees algebraic loops (driver <->
controller) that do not exist. Invariants checked, FMI 2 and 3:

* every ``Output`` and ``InitialUnknown`` carries a ``dependencies`` attribute;
* ``gap`` (HMController, HumanDriver) depends at initialisation on exactly ``position``,
  ``pred_position`` and ``vehicle_length`` (by name, through the FMI 2 re-indexing too);
* behaviour: in initialisation mode, perturbing any input or parameter that an initial unknown
  does not list leaves that unknown unchanged; in step mode (no FMU has direct feedthrough, so
  every output lists ``dependencies=""``) perturbing any input after a step leaves every output
  unchanged.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest

from hm_controller.fmu.build import ensure_built
from hm_controller.fmu.fmi import Slave

VERSIONS = (2, 3)


def _base(name: str) -> str:
    return name[:name.index("[")] if name.endswith("]") else name


def structure(path):
    """Bounds by variable name and the ModelStructure as {unknown: set of knowns} by base name.

    Returns
    -------
    bounds : dict
        name -> (min, max) (``-inf``/``inf`` where absent).
    outputs, initial : dict
        unknown name -> set of names, or None where ``dependencies`` is absent.
    """
    with zipfile.ZipFile(path) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
    bounds, by_vr, by_index = {}, {}, {}
    if root.get("fmiVersion") == "2.0":
        for idx, sv in enumerate(root.find("ModelVariables"), start=1):
            te = sv[0] if len(sv) else sv
            by_index[str(idx)] = _base(sv.get("name"))
            bounds[_base(sv.get("name"))] = (float(te.get("min", "-inf")), float(te.get("max", "inf")))
        key, resolve = "index", by_index
        groups = {"Output": root.findall("ModelStructure/Outputs/Unknown"),
                  "InitialUnknown": root.findall("ModelStructure/InitialUnknowns/Unknown")}
    else:
        for var in root.find("ModelVariables"):
            by_vr[var.get("valueReference")] = var.get("name")
            bounds[var.get("name")] = (float(var.get("min", "-inf")), float(var.get("max", "inf")))
        key, resolve = "valueReference", by_vr
        groups = {tag: root.findall(f"ModelStructure/{tag}") for tag in ("Output", "InitialUnknown")}
    out = {}
    for tag, items in groups.items():
        table = out[tag] = {}
        for el in items:
            name = resolve[el.get(key)]
            deps = el.get("dependencies")
            found = None if deps is None else {resolve[d] for d in deps.split()}
            if name in table and table[name] is not None and found is not None:
                found |= table[name]  # FMI 2: the union over an array's elements
            table[name] = found
    return bounds, out["Output"], out["InitialUnknown"]


def perturbed(value, lo, hi):
    """A value different from ``value`` inside [lo, hi] (elementwise for arrays)."""
    if isinstance(value, (bool, np.bool_)):
        return not value
    if isinstance(value, np.ndarray):
        return np.array([perturbed(float(x), lo, hi) for x in value])
    if isinstance(value, int):
        return value + 1 if value + 1 <= hi else value - 1
    if not math.isfinite(value):  # a bound switched off: switch it on
        return -1.0 if value < 0 else 1.0
    return value + 0.5 if value + 0.5 <= hi else value - 0.5


def read_all(s, names):
    return {n: np.array(s.get(n), dtype=float) for n in names}


def test_every_unknown_declares_its_dependencies(fmu):
    name, version, path = fmu
    _, outputs, initial = structure(path)
    assert outputs and initial
    for table in (outputs, initial):
        missing = [n for n, d in table.items() if d is None]
        assert not missing, f"{name} FMI {version}: no dependencies on {missing}"
    # no direct feedthrough: outputs after doStep(t_k) come from the inputs set at t_k
    assert all(d == set() for d in outputs.values()), outputs


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("model", ["HMController", "HumanDriver"])
def test_gap_depends_on_the_positions_and_the_length_only(model, version):
    _, _, initial = structure(ensure_built(model, version))
    assert initial["gap"] == {"position", "pred_position", "vehicle_length"}


def test_declared_non_dependencies_hold_at_initialisation(fmu):
    name, version, path = fmu
    bounds, _, initial = structure(path)
    s = Slave(path, "deps")
    try:
        s.enter_init()
        knowns = [n for n, r in s.vars.items() if r.causality in ("input", "parameter")]
        base = read_all(s, initial)
        checked = 0
        for k in knowns:
            old = s.get(k)
            s.set(k, perturbed(old, *bounds[k]))
            now = read_all(s, initial)
            for u, deps in initial.items():
                if k not in deps:
                    assert np.array_equal(now[u], base[u]), f"{name}: {u} changed with {k} (not listed)"
                    checked += 1
            s.set(k, old)
        assert checked > 0
        # the listed dependency is real (the check above can fail)
        if "gap" in initial:
            s.set("position", s.get("position") + 1.0)
            assert s.get("gap") == pytest.approx(float(base["gap"]) - 1.0)
    finally:
        s.free()


def test_no_output_feeds_an_input_through_in_step_mode(fmu):
    name, version, path = fmu
    bounds, outputs, _ = structure(path)
    s = Slave(path, "feedthrough")
    try:
        s.enter_init()
        s.exit_init()
        s.do_step(0.1)
        base = read_all(s, outputs)
        inputs = [n for n, r in s.vars.items() if r.causality == "input"]
        for k in inputs:
            s.set(k, perturbed(s.get(k), *bounds[k]))
            now = read_all(s, outputs)
            for u in outputs:
                assert np.array_equal(now[u], base[u]), f"{name}: {u} changed with input {k} in step mode"
    finally:
        s.free()
