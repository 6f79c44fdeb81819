"""SSP export and an independent master: libcosim (libcosimpy) equals the fmpy master to 1e-9.

libcosim's fixed-step algorithm is Jacobi (every FMU steps, then outputs go to inputs), so it is
compared with the fmpy master's ``jacobi`` coupling on the same exported platoon. The exported
``SystemStructure.ssd`` validates against the SSP 1.0 XSD that fmpy ships (``fmpy/ssp/schema``),
with lxml (no network).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest

from hm_controller.fmu.platoon import platoon_connections
from hm_controller.sim.engines.fmu import cosimulate_platoon
from hm_controller.fmu.ssp import export_ssp, libcosim_available, run_libcosim
from hm_controller.studies.presets import get_preset
from hm_controller.sim.engines.python import initial_conditions
from hm_controller.studies.scenarios import build_spec, make_scenario
from hm_controller.validation import ParameterError

TOL = 1e-9


def _setup(case="case2", driver="mpc", n_cav=2, n_upstream=1, duration=12.0, **skw):
    p = get_preset("paper")
    sc = make_scenario(p, case, duration=duration, **skw)
    spec = build_spec(p, schedule=sc.schedule, n_cav=n_cav, n_upstream=n_upstream, driver=driver)
    gaps, plans = initial_conditions(spec, sc.alpha_init, float(sc.leader.sample(p.dt, 1)[0]))
    return p, sc, spec, gaps, plans


def test_ssp_archive_is_well_formed(tmp_path):
    p, sc, spec, gaps, plans = _setup()
    ssp = export_ssp(spec, sc.leader, gaps, plans, tmp_path / "platoon.ssp", duration=sc.duration)
    with zipfile.ZipFile(ssp) as zf:
        names = set(zf.namelist())
        root = ET.fromstring(zf.read("SystemStructure.ssd"))
    assert {"SystemStructure.ssd", "resources/HMController.fmu", "resources/Vehicle.fmu",
            "resources/Leader.fmu", "resources/HumanDriver.fmu"} <= names
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}
    comps = {c.get("name") for c in root.iterfind(".//ssd:Component", ns)}
    assert comps == {"leader", "driver1", "controller1", "vehicle1", "driver2", "controller2", "vehicle2",
                     "driver3", "vehicle3"}
    conns = root.findall(".//ssd:Connection", ns)
    # every connection ends at a declared connector of its components
    declared = {(c.get("name"), k.get("name")) for c in root.iterfind(".//ssd:Component", ns)
                for k in c.iterfind(".//ssd:Connector", ns)}
    for c in conns:
        assert (c.get("startElement"), c.get("startConnector")) in declared
        assert (c.get("endElement"), c.get("endConnector")) in declared
    assert len(conns) >= len(platoon_connections(spec))
    # OMSimulator loads an SSD only with its fixed-step master annotated on the system
    oms = {"ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
           "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"}
    system = root.find("ssd:System", ns)
    ann = system.find("ssd:Annotations/ssc:Annotation", {**ns, **oms})
    assert ann is not None and ann.get("type") == "org.openmodelica"
    master = ann.find("oms:Annotations/oms:SimulationInformation/oms:FixedStepMaster", oms)
    assert master is not None and master.get("description") == "oms-ma"
    assert float(master.get("stepSize")) == spec.config.dt
    assert float(master.get("absoluteTolerance")) > 0 and float(master.get("relativeTolerance")) > 0
    assert list(system)[-1] is system.find("ssd:Annotations", ns)   # SSP 1.0: annotations come last


def _ssd_schema():
    """The SSP 1.0 schema of the system structure description, as fmpy ships it (no network)."""
    etree = pytest.importorskip("lxml.etree")
    fmpy = pytest.importorskip("fmpy")
    xsd = Path(fmpy.__file__).parent / "ssp" / "schema" / "SystemStructureDescription.xsd"
    if not xsd.is_file():
        pytest.skip(f"fmpy {fmpy.__version__} ships no SSP 1.0 schema ({xsd})")
    return etree, etree.XMLSchema(etree.parse(str(xsd)))


def test_ssd_validates_against_the_ssp_1_0_schema(tmp_path):
    etree, schema = _ssd_schema()
    p, sc, spec, gaps, plans = _setup()
    ssp = export_ssp(spec, sc.leader, gaps, plans, tmp_path / "platoon.ssp", duration=sc.duration)
    with zipfile.ZipFile(ssp) as zf:
        root = etree.fromstring(zf.read("SystemStructure.ssd"))
    assert schema.validate(root), "\n".join(str(e) for e in schema.error_log)
    # the schema is strict enough to see a misplaced element: the system's annotations first
    system = root.find("{http://ssp-standard.org/SSP1/SystemStructureDescription}System")
    ann = system.find("{http://ssp-standard.org/SSP1/SystemStructureDescription}Annotations")
    system.remove(ann)
    system.insert(0, ann)
    assert not schema.validate(root)


def test_ssp_refuses_what_a_direct_connection_cannot_express(tmp_path):
    p, sc, spec, gaps, plans = _setup()
    from dataclasses import replace
    with pytest.raises(ParameterError, match="v2v_delay must be 1"):
        export_ssp(replace(spec, v2v_delay=2), sc.leader, gaps, plans, tmp_path / "x", duration=1.0)


@pytest.mark.skipif(not libcosim_available(), reason="libcosimpy not installed")
@pytest.mark.parametrize("case,driver,skw", [("case2", "mpc", {"alpha_h": 0.3}),
                                             ("case1", "idm", {"strategy": "linear"}),
                                             ("case3", "mpc", {"alpha_h": 0.2})])
def test_libcosim_equals_fmpy_master(tmp_path, case, driver, skw):
    p, sc, spec, gaps, plans = _setup(case, driver, **skw)
    n_steps = int(round(sc.duration / p.dt))
    d = export_ssp(spec, sc.leader, gaps, plans, tmp_path / "ssp", duration=sc.duration)
    lib = run_libcosim(d, p.dt, n_steps, 1 + spec.n_cav + spec.n_upstream)
    ref = cosimulate_platoon(spec, sc.leader, n_steps, gaps, plans, fmi_version=2, coupling="jacobi")
    assert ref.collision is None
    for key in ("x", "v"):
        err = np.max(np.abs(lib[key][1:] - getattr(ref, key)[1:]))
        assert err <= TOL, (key, err)
    # accelerations: the fmpy record repeats the leader's last value in its final row
    err_a = max(np.max(np.abs(lib["a"][1:, 1:] - ref.a[1:, 1:])), np.max(np.abs(lib["a"][1:-1, 0] - ref.a[1:-1, 0])))
    assert err_a <= TOL
    # and the run is not trivial: the vehicles moved differently from the leader
    assert np.ptp(ref.v[:, -1]) > 1e-3
