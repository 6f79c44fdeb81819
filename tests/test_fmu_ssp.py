"""SSP export and an independent master: libcosim (libcosimpy) equals the fmpy master to 1e-9.

libcosim's fixed-step algorithm is Jacobi (every FMU steps, then outputs go to inputs), so it is
compared with the fmpy master's ``jacobi`` coupling on the same exported platoon. The exported
``SystemStructure.ssd`` validates against the SSP 1.0 XSD that fmpy ships (``fmpy/ssp/schema``),
with lxml (no network). ``hmcacc fmu ssp`` (run as a subprocess) writes the API's export of the
scenario it names, which ``import_ssp`` loads back; bad options exit with 2 naming them.
"""

from __future__ import annotations

import subprocess
import sys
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


# ---- hmcacc fmu ssp ---------------------------------------------------------------------------

def _fmu_ssp(*args):
    return subprocess.run([sys.executable, "-m", "hm_controller.cli", "fmu", "ssp", *args], capture_output=True,
                          text=True, timeout=600)


def test_cli_ssp_is_the_api_export_and_loads_back(tmp_path):
    """``hmcacc fmu ssp`` writes what export_ssp writes for the same scenario, and import_ssp reads
    its platoon back (hmcacc's own FMUs: no foreign role)."""
    from hm_controller.fmu.ssp_import import import_ssp
    out = tmp_path / "platoon.ssp"
    proc = _fmu_ssp("--out", str(out), "--case", "case3", "--alpha-h", "0.2", "--n-cav", "2", "--n-upstream", "1",
                    "--duration", "12")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == str(out) and "2 CAVs, 1 upstream" in proc.stderr
    p, sc, spec, gaps, plans = _setup("case3", alpha_h=0.2)
    ref = export_ssp(spec, sc.leader, gaps, plans, tmp_path / "api.ssp", duration=sc.duration)
    with zipfile.ZipFile(out) as a, zipfile.ZipFile(ref) as b:
        assert a.read("SystemStructure.ssd") == b.read("SystemStructure.ssd")
        assert sorted(a.namelist()) == sorted(b.namelist())
    imp = import_ssp(out, p.dt)
    assert (imp.n_cav, imp.n_upstream, imp.bindings) == (2, 1, {})


def test_cli_ssp_directory_output(tmp_path):
    out = tmp_path / "platoon"
    proc = _fmu_ssp("--out", str(out), "--case", "case1", "--driver", "idm", "--n-cav", "1", "--n-upstream", "0")
    assert proc.returncode == 0, proc.stderr
    assert (out / "SystemStructure.ssd").is_file() and (out / "resources" / "HMController.fmu").is_file()
    root = ET.parse(out / "SystemStructure.ssd").getroot()
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}
    assert {c.get("name") for c in root.iterfind(".//ssd:Component", ns)} == {"leader", "driver1", "controller1",
                                                                             "vehicle1"}


@pytest.mark.parametrize("args, message", [
    (("--n-cav", "0"), "n_cav must be an integer in [1, inf], got 0"),
    (("--fmi", "3"), "--fmi must be 2 (SSP 1.0 references FMI 2.0 co-simulation FMUs), got 3"),
    (("--alpha-h", "1.5"), "alpha_h must lie in [0.0, 1.0], got 1.5"),
    (("--duration", "-1"), "duration must be a finite number > 0 s, got -1.0"),
    (("--case", "case9"), "case must be one of case1, case2, case3, csv, got 'case9'"),
    (("--driver", "recorded"), "argument --driver: invalid choice: 'recorded'"),
    (("--preset", "nope"), "preset must be one of paper, headway, got 'nope'"),
])
def test_cli_ssp_bad_input_exits_2_naming_it(tmp_path, args, message):
    out = tmp_path / "x.ssp"
    proc = _fmu_ssp("--out", str(out), *args)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr
    assert not out.exists()
