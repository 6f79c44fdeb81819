"""A user's own FMUs in the platoon by a variable map (hm_controller.fmu.foreign), SSP import.

Fixtures no hmcacc code wrote: a vehicle and a driver FMU built here by pythonfmu (PyPI; km/h and
g outputs), and the NonlinearVehicle example (fmu_src/examples, own names, FMI 2 and 3). Parity:
a foreign FMU with the simulator's vehicle dynamics reproduces the simulator's run.
"""

import json
import re
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hm_controller.cli import main
from hm_controller.fmu.build import ensure_built
from hm_controller.fmu.foreign import bind, bind_all, load_map, parse_map
from hm_controller.studies.mismatch import EXAMPLE_MAP
from hm_controller.studies.presets import get_preset
from hm_controller.studies.scenarios import build_spec, make_scenario, run_scenario
from hm_controller.sim.spec import initial_conditions
from hm_controller.validation import ParameterError

FIXTURES = Path(__file__).parent / "fixtures"
TOL = 1e-9
G, KMH = 9.80665, 1.0 / 3.6


@pytest.fixture(scope="module")
def pyfmus(tmp_path_factory):
    """The pythonfmu vehicle and driver FMUs, built into a temporary directory."""
    pytest.importorskip("pythonfmu")
    from pythonfmu.builder import FmuBuilder
    out = tmp_path_factory.mktemp("pyfmu")
    return {name: FmuBuilder.build_FMU(FIXTURES / f"pyfmu_{name}.py", dest=out,
                                       project_files=[FIXTURES / "pyfmu_units.py"],
                                       canHandleVariableCommunicationStepSize=False)
            for name in ("vehicle", "driver")}


@pytest.fixture(scope="module", params=[2, 3], ids=["fmi2", "fmi3"])
def nonlinear(request):
    return request.param, ensure_built("NonlinearVehicle", request.param)


PRESET = get_preset("paper")


def _py_vehicle_map(lag, **extra):
    return parse_map({"vehicle": {"u": "accel_cmd", "position": "pos", "speed": "v_kmh", "acceleration": "accel_g",
                                  "position_start": "pos0", "speed_start": "v0_kmh", **extra.pop("signals", {}),
                                  "start": {"tau": lag, "a_lo": PRESET.a_min_veh, "a_hi": PRESET.a_max_veh,
                                            **extra.pop("start", {})}, **extra}})


def _nonlinear_map(lag, **start):
    rm = load_map(EXAMPLE_MAP)["vehicle"]
    flat = {**rm.start, "cd_area": 0.0, "c_rr": 0.0, "grade": 0.0, "power_max": 1e9, "tau_pt": lag,
            "a_brake_max": -PRESET.a_min_veh, "a_trac_max": PRESET.a_max_veh, "step_size": PRESET.dt, **start}
    return replace(rm, start=flat)


def _compare(res, ref):
    assert res.collision == ref.collision and res.t.shape == ref.t.shape
    err = max(float(np.max(np.abs(getattr(res, k) - getattr(ref, k)))) for k in ("x", "v", "a", "gap", "u"))
    assert err <= TOL, err
    return err


CASES = [("case3", {"alpha_h": 0.3, "duration": 12.0}, 0.3), ("case1", {"strategy": "direct", "duration": 20.0}, 0.0)]


@pytest.mark.parametrize("case, kw, lag", CASES, ids=["case3-lag", "case1-direct"])
def test_pythonfmu_vehicle_in_kmh_and_g_reproduces_the_simulator(pyfmus, case, kw, lag):
    sc = make_scenario(PRESET, case, **kw)
    ref = run_scenario(PRESET, sc, actuator_lag=lag, n_upstream=1)
    b = bind_all({"vehicle": pyfmus["vehicle"]}, _py_vehicle_map(lag), PRESET.dt)
    assert b["vehicle"].conversions["speed"].factor == pytest.approx(KMH, rel=1e-15)
    assert b["vehicle"].conversions["acceleration"].factor == G
    res = run_scenario(PRESET, sc, actuator_lag=lag, n_upstream=1, engine="fmu", engine_options={"foreign": b})
    _compare(res, ref)
    assert res.meta["foreign_fmus"] == {"vehicle": str(pyfmus["vehicle"])}


def test_nonlinear_vehicle_without_road_loads_reproduces_the_simulator(nonlinear):
    version, fmu = nonlinear
    sc = make_scenario(PRESET, "case3", alpha_h=0.3, duration=12.0)
    ref = run_scenario(PRESET, sc, actuator_lag=0.3, n_upstream=1)
    b = {"vehicle": bind("vehicle", fmu, _nonlinear_map(0.3), PRESET.dt)}
    res = run_scenario(PRESET, sc, actuator_lag=0.3, n_upstream=1, engine="fmu",
                       engine_options={"foreign": b, "fmi_version": version})
    _compare(res, ref)


def test_master_substeps_an_fmu_with_a_smaller_step(pyfmus):
    """h = dt / 5: five doSteps per interval, the command held; equal to an Euler replay at h."""
    h, lag = PRESET.dt / 5, 0.3
    sc = make_scenario(PRESET, "case3", alpha_h=0.3, duration=6.0)
    b = bind_all({"vehicle": pyfmus["vehicle"]}, _py_vehicle_map(lag, step=h, start={"h": h}), PRESET.dt)
    assert (b["vehicle"].substeps, b["vehicle"].every) == (5, 1)
    res = run_scenario(PRESET, sc, n_upstream=0, engine="fmu", engine_options={"foreign": b})
    cav = res.cav
    x, v, a = res.x[0, cav].copy(), res.v[0, cav].copy(), np.zeros(res.n_cav)
    err = 0.0
    for k in range(res.t.size - 1):
        uc = np.clip(res.u[k, cav], PRESET.a_min_veh, PRESET.a_max_veh)
        for _ in range(5):
            a = a + (h / lag) * (uc - a)
            x = x + h * v
            v = np.maximum(v + h * a, 0.0)
        err = max(err, np.max(np.abs(x - res.x[k + 1, cav])), np.max(np.abs(v - res.v[k + 1, cav])),
                  np.max(np.abs(a - res.a[k + 1, cav])))
    assert err <= TOL
    # and the same run without the sub-steps differs: the step matters
    ref = run_scenario(PRESET, sc, n_upstream=0, actuator_lag=lag)
    assert np.max(np.abs(ref.x - res.x)) > 1e-4


def test_a_coarser_fmu_steps_every_other_interval(nonlinear):
    version, fmu = nonlinear
    sc = make_scenario(PRESET, "case3", alpha_h=0.3, duration=4.0)
    rm = replace(_nonlinear_map(0.0), step=2 * PRESET.dt)
    b = {"vehicle": bind("vehicle", fmu, rm, PRESET.dt)}
    assert (b["vehicle"].substeps, b["vehicle"].every) == (1, 2)
    res = run_scenario(PRESET, sc, n_upstream=0, engine="fmu", engine_options={"foreign": b, "fmi_version": version})
    cav = res.cav
    odd = np.arange(1, res.t.size - 2, 2)
    assert np.array_equal(res.x[odd, cav], res.x[odd + 1, cav])      # held between its steps
    assert np.all(res.x[odd + 2, cav] > res.x[odd + 1, cav])         # and moving at each
    # without an acceleration signal: the change of speed over the FMU's own step of 2 dt
    rm = replace(rm, signals={k: v for k, v in rm.signals.items() if k != "acceleration"})
    b = {"vehicle": bind("vehicle", fmu, rm, PRESET.dt)}
    res2 = run_scenario(PRESET, sc, n_upstream=0, engine="fmu", engine_options={"foreign": b, "fmi_version": version})
    assert np.array_equal(res2.v, res.v)
    fd = (res.v[odd, cav] - res.v[odd - 1, cav]) / (2 * PRESET.dt)
    assert np.max(np.abs(res2.a[odd, cav] - fd)) <= 1e-12 and np.array_equal(res2.a[odd + 1, cav], res2.a[odd, cav])


def test_pythonfmu_vehicle_as_the_leader_is_a_constant_speed_leader(pyfmus):
    sc = make_scenario(PRESET, "case1", strategy="linear", duration=15.0)
    ref = run_scenario(PRESET, sc, n_upstream=0)
    m = parse_map({"leader": {"position": "pos", "speed": "v_kmh", "acceleration": "accel_g",
                              "start": {"v0_kmh": PRESET.cruise_speed / KMH}}})
    b = bind_all({"leader": pyfmus["vehicle"]}, m, PRESET.dt)
    res = run_scenario(PRESET, sc, n_upstream=0, engine="fmu", engine_options={"foreign": b})
    _compare(res, ref)


def test_pythonfmu_driver_commands_follow_its_law(pyfmus):
    """The driver FMU's command at step k is its law of the step-k states (km/h input converted)."""
    m = parse_map({"driver": {"u": "accel", "speed": "own_speed", "pred_speed": "lead_speed", "gap": "clearance"}})
    b = bind_all({"driver": pyfmus["driver"]}, m, PRESET.dt)
    sc = make_scenario(PRESET, "case1", strategy="direct", duration=15.0)
    res = run_scenario(PRESET, sc, n_upstream=0, engine="fmu", engine_options={"foreign": b})
    assert res.collision is None
    n = res.n_cav
    law = 0.2 * (res.gap[:, 1:n + 1] - 5.0 - res.v[:, 1:n + 1]) + 0.5 * (res.v[:, :n] - res.v[:, 1:n + 1])
    law = law[:res.u.shape[0]]        # the commands of steps 0 .. N-1
    ud = res.u_driver[:, 1:n + 1]
    assert np.max(np.abs(ud - law)) <= 1e-9
    # after the direct takeover the fused command is the driver's
    k = int(np.searchsorted(res.t, PRESET.case1.t_takeover + 1.0))
    assert np.max(np.abs(res.u[k:, 1:n + 1] - law[k:])) <= 1e-9


# ---- bad maps: exit 2 naming the variable, before the run ---------------------------------------

def _vehicle_toml(**over):
    table = {"u": "accel_request", "position": "s", "speed": "vel", "acceleration": "acc_long",
             "position_start": "s_init", "speed_start": "vel_init", **over}
    return "[vehicle]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in table.items() if v is not None)


BAD_MAPS = [
    (_vehicle_toml(speed="v_kmh"), "speed = 'v_kmh': NonlinearVehicle has no variable 'v_kmh'"),
    (_vehicle_toml(speed="s"), "speed = 's': unit 'm' is not a speed"),
    (_vehicle_toml(position="accel_request"), "causality is 'input', expected 'output'"),
    (_vehicle_toml(u="vel"), "u = 'vel': the variable's causality is 'output', expected 'input'"),
    (_vehicle_toml(u="time"), "u = 'time'"),
    (_vehicle_toml(speed=None), "[vehicle] needs the signal speed"),
    (_vehicle_toml(velocity="vel"), "velocity: not a signal of the vehicle role"),
    (_vehicle_toml(step=0.03), "step must divide the controller's step"),
    (_vehicle_toml() + "[vehicle.start]\nwheel_radius = 0.3\n", "[vehicle.start] wheel_radius"),
    (_vehicle_toml() + "[vehicle.start]\nvel = 3.0\n", "[vehicle.start] vel"),
    ("[truck]\nu = 'a'\n", "table [truck] is not a role"),
    ("[vehicle\n", "is not valid TOML"),
    (_vehicle_toml() + "[driver]\nu = 'x'\n", "the map's [driver] table needs --driver-fmu"),
]


@pytest.mark.parametrize("toml, message", BAD_MAPS)
def test_bad_map_exits_2_naming_the_variable(tmp_path, capsys, toml, message):
    fmu = ensure_built("NonlinearVehicle", 2)
    (tmp_path / "map.toml").write_text(toml)
    rc = main(["simulate", "--engine", "fmu", "--case", "case3", "--duration", "2", "--csv", str(tmp_path / "t.csv"),
               "--json", str(tmp_path / "m.json"), "--vehicle-fmu", str(fmu), "--fmu-map", str(tmp_path / "map.toml")])
    assert rc == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "t.csv").exists()


def test_console_script_exits_2_on_a_bad_map(tmp_path):
    import subprocess
    import sys
    (tmp_path / "map.toml").write_text(_vehicle_toml(speed="s"))
    proc = subprocess.run([sys.executable, "-m", "hm_controller.cli", "simulate", "--engine", "fmu", "--case", "case3",
                           "--vehicle-fmu", str(ensure_built("NonlinearVehicle", 3)),
                           "--fmu-map", str(tmp_path / "map.toml"), "--csv", str(tmp_path / "t.csv"),
                           "--json", str(tmp_path / "m.json")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "[vehicle] speed = 's': unit 'm' is not a speed [m/s]" in proc.stderr


def test_an_integer_variable_is_refused_as_a_signal(tmp_path, capsys):
    fmu = ensure_built("Vehicle", 3)   # hmcacc's own Vehicle, mapped as if it were foreign
    m = parse_map({"vehicle": {"u": "n_substeps", "position": "x", "speed": "v"}})
    with pytest.raises(ParameterError, match=r"u = 'n_substeps': the variable is Int32, expected a real"):
        bind("vehicle", fmu, m["vehicle"], PRESET.dt)


@pytest.mark.parametrize("args, message", [
    (["--engine", "fmu", "--vehicle-fmu", "car.fmu"], "--vehicle-fmu needs a variable map"),
    (["--vehicle-fmu", "car.fmu"], "apply to --engine fmu only"),
    (["--engine", "fmu", "--ssp", "x.ssp", "--fmu-map", "m.toml"], "--ssp names its own FMUs"),
    (["--engine", "fmu", "--ssp", "nowhere.ssp"], "does not exist"),
])
def test_foreign_options_refused(tmp_path, capsys, args, message):
    rc = main(["simulate", "--case", "case3", "--duration", "2", "--csv", str(tmp_path / "t.csv"),
               "--json", str(tmp_path / "m.json"), *args])
    assert rc == 2 and message in capsys.readouterr().err


def test_speed_mismatch_without_speed_start_is_refused(pyfmus):
    m = _py_vehicle_map(0.0)
    rm = replace(m["vehicle"], signals={k: v for k, v in m["vehicle"].signals.items() if k != "speed_start"},
                 start={**m["vehicle"].start, "v0_kmh": 50.0})
    b = {"vehicle": bind("vehicle", pyfmus["vehicle"], rm, PRESET.dt)}
    sc = make_scenario(PRESET, "case3", alpha_h=0.3, duration=2.0)
    with pytest.raises(ParameterError, match=r"speed = 'v_kmh': the FMU starts at 13.88"):
        run_scenario(PRESET, sc, n_upstream=0, engine="fmu", engine_options={"foreign": b})


def test_cli_runs_a_foreign_vehicle_and_records_it(tmp_path, nonlinear):
    version, fmu = nonlinear
    mp = EXAMPLE_MAP
    rc = main(["simulate", "--engine", "fmu", "--fmi", str(version), "--case", "case3", "--duration", "5",
               "--n-upstream", "0", "--csv", str(tmp_path / "t.csv"), "--json", str(tmp_path / "m.json"),
               "--vehicle-fmu", str(fmu), "--fmu-map", str(mp)])
    assert rc == 0
    meta = json.loads((tmp_path / "m.json").read_text())["scenario"]
    assert meta["foreign_fmus"]["vehicle"] == str(fmu)


# ---- SSP import ---------------------------------------------------------------------------------

def _substitute_vehicle(ssp_dir: Path, fmu: Path, lag: float):
    """The exported SSP with the pythonfmu vehicle in place of every Vehicle (its own names)."""
    (ssp_dir / "resources" / fmu.name).write_bytes(fmu.read_bytes())
    text = (ssp_dir / "SystemStructure.ssd").read_text()
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
    for prefix, uri in (("ssc", "http://ssp-standard.org/SSP1/SystemStructureCommon"), *ns.items(),
                        ("oms", "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd")):
        ET.register_namespace(prefix, uri)
    root = ET.fromstring(text)
    rename = {"u": "accel_cmd", "x": "pos", "v": "v_kmh"}
    vehicles = set()
    for comp in root.iter(f"{{{ns['ssd']}}}Component"):
        if not re.fullmatch(r"vehicle\d+", comp.get("name")):
            continue
        vehicles.add(comp.get("name"))
        comp.set("source", f"resources/{fmu.name}")
        for c in comp.iter(f"{{{ns['ssd']}}}Connector"):
            c.set("name", rename.get(c.get("name"), c.get("name")))
        params = comp.find(".//ssv:Parameters", ns)
        for p in list(params):
            params.remove(p)
        x0 = -1.0 * (len(vehicles) * 20)  # any position: the loop shifts it to its own frame
        for name, value in (("pos0", x0), ("v0_kmh", PRESET.cruise_speed / KMH), ("tau", lag),
                            ("a_lo", PRESET.a_min_veh), ("a_hi", PRESET.a_max_veh)):
            el = ET.SubElement(params, f"{{{ns['ssv']}}}Parameter", {"name": name})
            ET.SubElement(el, f"{{{ns['ssv']}}}Real", {"value": repr(float(value))})
    for c in root.iter(f"{{{ns['ssd']}}}Connection"):
        if c.get("startElement") in vehicles:
            c.set("startConnector", rename.get(c.get("startConnector"), c.get("startConnector")))
        if c.get("endElement") in vehicles:
            c.set("endConnector", rename.get(c.get("endConnector"), c.get("endConnector")))
    (ssp_dir / "SystemStructure.ssd").write_text(ET.tostring(root, encoding="unicode"))


def test_ssp_with_a_foreign_vehicle_reproduces_the_simulator(tmp_path, pyfmus):
    from hm_controller.fmu.ssp import export_ssp
    lag = 0.3
    sc = make_scenario(PRESET, "case3", alpha_h=0.3, duration=8.0)
    spec = build_spec(PRESET, schedule=sc.schedule, n_cav=3, n_upstream=1, actuator_lag=lag)
    gaps, plans = initial_conditions(spec, sc.alpha_init, PRESET.cruise_speed)
    d = export_ssp(spec, sc.leader, gaps, plans, tmp_path / "ssp", duration=sc.duration)
    _substitute_vehicle(d, Path(pyfmus["vehicle"]), lag)
    archive = tmp_path / "mine.ssp"
    with zipfile.ZipFile(archive, "w") as zf:
        for f in d.rglob("*"):
            if f.is_file():
                zf.write(f, f.relative_to(d).as_posix())
    rc = main(["simulate", "--engine", "fmu", "--case", "case3", "--alpha-h", "0.3", "--duration", "8",
               "--actuator-lag", str(lag), "--ssp", str(archive),
               "--csv", str(tmp_path / "t.csv"), "--json", str(tmp_path / "m.json")])
    assert rc == 0
    out = json.loads((tmp_path / "m.json").read_text())
    assert out["scenario"]["foreign_fmus"]["vehicle"].endswith("PyVehicle.fmu")
    from hm_controller.fmu.ssp_import import import_ssp
    imp = import_ssp(archive, PRESET.dt)
    assert (imp.n_cav, imp.n_upstream) == (3, 1)
    assert imp.bindings["vehicle"].map.signals == {"u": "accel_cmd", "position": "pos", "speed": "v_kmh"}
    assert "pos0" not in imp.bindings["vehicle"].map.start        # differs per vehicle: the loop's
    ref = run_scenario(PRESET, sc, n_cav=3, n_upstream=1, actuator_lag=lag)
    res = run_scenario(PRESET, sc, n_cav=3, n_upstream=1, actuator_lag=lag, engine="fmu",
                       engine_options={"foreign": imp.bindings})
    err = max(float(np.max(np.abs(getattr(res, k) - getattr(ref, k)))) for k in ("x", "v", "gap", "u"))
    assert err <= TOL
    # no acceleration is connected in an SSP: the change of speed over the step instead, which is
    # the simulator's acceleration while the vehicle moves (stopped, its actuator state stays)
    moving = ref.v[1:, res.cav] > 0
    assert np.max(np.abs(res.a[1:, res.cav] - ref.a[1:, res.cav])[moving]) <= 1e-9


def test_ssp_missing_connection_is_refused(tmp_path, pyfmus):
    from hm_controller.fmu.ssp import export_ssp
    from hm_controller.fmu.ssp_import import import_ssp
    sc = make_scenario(PRESET, "case3", alpha_h=0.3, duration=4.0)
    spec = build_spec(PRESET, schedule=sc.schedule, n_cav=2, n_upstream=0)
    gaps, plans = initial_conditions(spec, sc.alpha_init, PRESET.cruise_speed)
    d = export_ssp(spec, sc.leader, gaps, plans, tmp_path / "ssp", duration=sc.duration)
    _substitute_vehicle(d, Path(pyfmus["vehicle"]), 0.0)
    ssd = d / "SystemStructure.ssd"
    ssd.write_text(re.sub(r'<ssd:Connection startElement="controller1" startConnector="u"[^>]*/>', "",
                          ssd.read_text()))
    with pytest.raises(ParameterError, match="no connection gives the vehicle signal u"):
        import_ssp(d, PRESET.dt)


def _with_units(src: Path, dst: Path) -> Path:
    """A copy of the NonlinearVehicle FMU whose description declares ``acc_long`` in g and ``s`` in
    a length unit with an offset of 100 m (the binary is unchanged)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                xml = data.decode()
                xml = xml.replace("<UnitDefinitions>", '<UnitDefinitions>\n    <Unit name="g_n"><BaseUnit m="1" s="-2" '
                                  'factor="9.80665"/></Unit>\n    <Unit name="m_from_100"><BaseUnit m="1" offset="100"/>'
                                  "</Unit>", 1)
                for var, old, new in (("acc_long", "m/s2", "g_n"), ("s", "m", "m_from_100"),
                                      ("s_init", "m", "m_from_100")):
                    # FMI 3: the unit on the variable's element; FMI 2: on its <Real> child
                    for pat in (rf'(name="{var}"[^>]*?)unit="{old}"', rf'(name="{var}"[^>]*>\s*<Real\b[^>]*?)unit="{old}"'):
                        xml = re.sub(pat, rf'\1unit="{new}"', xml)
                data = xml.encode()
            zout.writestr(item, data)
    return dst


def test_factor_and_offset_of_the_declared_units_are_applied(tmp_path, nonlinear):
    """acc_long declared in g: the recorded acceleration is 9.80665 times the binary's value; the
    position with an offset of 100 m: the start value and the output convert back, same run."""
    version, fmu = nonlinear
    edited = _with_units(fmu, tmp_path / "NonlinearVehicle.fmu")
    sc = make_scenario(PRESET, "case3", alpha_h=0.3, duration=6.0)
    runs = []
    for path in (fmu, edited):
        b = {"vehicle": bind("vehicle", path, _nonlinear_map(0.3, cd_area=0.7, c_rr=0.01), PRESET.dt)}
        runs.append(run_scenario(PRESET, sc, n_upstream=0, engine="fmu",
                                 engine_options={"foreign": b, "fmi_version": version}))
    assert b["vehicle"].conversions["position"].offset == 100.0
    ref, res = runs
    assert np.max(np.abs(res.x - ref.x)) <= TOL and np.max(np.abs(res.v - ref.v)) <= TOL
    assert np.max(np.abs(res.a[:, res.cav] - G * ref.a[:, res.cav])) <= TOL


def test_ssp_with_a_foreign_driver(tmp_path, pyfmus):
    """The drivers of an exported (IDM) platoon replaced by the pythonfmu driver: its map comes
    from the connections, its commands follow its law (clearance unconnected: its start value)."""
    from hm_controller.fmu.ssp import export_ssp
    from hm_controller.fmu.ssp_import import import_ssp
    sc = make_scenario(PRESET, "case1", strategy="direct", duration=10.0)
    spec = build_spec(PRESET, schedule=sc.schedule, n_cav=2, n_upstream=0, driver="idm")
    gaps, plans = initial_conditions(spec, sc.alpha_init, PRESET.cruise_speed)
    d = export_ssp(spec, sc.leader, gaps, plans, tmp_path / "ssp", duration=sc.duration)
    fmu = Path(pyfmus["driver"])
    (d / "resources" / fmu.name).write_bytes(fmu.read_bytes())
    ssd = (d / "SystemStructure.ssd").read_text()
    ssd = re.sub(r'(<ssd:Component name="driver\d+" source=")resources/HumanDriver.fmu', rf"\1resources/{fmu.name}", ssd)
    rename = {"speed": "own_speed", "pred_speed": "lead_speed", "u": "accel"}
    ssd = re.sub(r'<ssd:Connection [^>]*endElement="driver\d+" endConnector="(position|pred_position)"/>', "", ssd)
    ssd = re.sub(r'<ssd:Connection startElement="driver\d+" startConnector="u_valid"[^>]*/>', "", ssd)
    ssd = re.sub(r'(endElement="driver\d+" endConnector=")(speed|pred_speed)"', lambda m: m[1] + rename[m[2]] + '"',
                 ssd)
    ssd = re.sub(r'(startElement="driver\d+" startConnector=")u"', r'\1accel"', ssd)
    # the driver components' parameter sets are the HumanDriver's: none of them exists in PyDriver
    ssd = re.sub(r'(<ssd:Component name="driver\d+".*?<ssv:Parameters>).*?(</ssv:Parameters>)', r"\1\2", ssd,
                 flags=re.S)
    (d / "SystemStructure.ssd").write_text(ssd)
    imp = import_ssp(d, PRESET.dt)
    assert imp.bindings["driver"].map.signals == {"u": "accel", "speed": "own_speed", "pred_speed": "lead_speed"}
    res = run_scenario(PRESET, sc, n_cav=2, n_upstream=0, driver="idm", engine="fmu",
                       engine_options={"foreign": imp.bindings})
    n = res.n_cav
    law = 0.2 * (10.0 - 5.0 - res.v[:, 1:n + 1]) + 0.5 * (res.v[:, :n] - res.v[:, 1:n + 1])
    assert np.max(np.abs(res.u_driver[:, 1:n + 1] - law[:res.u.shape[0]])) <= 1e-9


def test_mismatch_table_rows():
    """The study's library function: an unmodelled 4 % grade is a constant disturbance that the
    controller answers with a gap offset (the reference has none: its equilibrium is the model's)."""
    import dataclasses as dc
    from hm_controller.studies.mismatch import Variant, json_rows, mismatch_table, table_markdown
    per = 6.0
    small = dc.replace(PRESET, n_cav=3, case1=dc.replace(PRESET.case1, duration=14.0),
                       case2=dc.replace(PRESET.case2, period=per, duration=6 * per, eval_periods=2, t_start=1.0),
                       case3=dc.replace(PRESET.case3, duration=10.0))
    rows = mismatch_table(small, [Variant("ref"), Variant("grade", 0.04, 0.0)])
    ref, grade = rows
    assert ref["case2_gap_offset"] < 0.1 < 1.0 < grade["case2_gap_offset"]
    assert all(np.isfinite(r[k]) for r in rows for k in ("case1_min_accel_direct", "case1_min_accel_linear",
                                                          "case2_theta_max", "case3_min_gap"))
    assert json.loads(json.dumps(json_rows(rows), allow_nan=False))[1]["grade"] == 0.04
    assert "| grade |" in table_markdown(rows)
