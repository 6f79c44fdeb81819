"""The FMUs' start values: the paper preset, written once, and another preset baked in on request.

Invariants checked: the start values of every model description in ``fmu_src/`` are those that
``preset_start_values(get_preset("paper"))`` gives (the platoon ``hmcacc simulate`` runs by
default), and every parameter without a preset value is named here on purpose, so that a change
of the preset or of a description fails here until the other follows; the generated C table is
the description's (value references checked at compile time, doubles bit for bit); a build with
other start values changes the description and the binary together; ``hmcacc fmu build --preset``
bakes a preset in (``paper``: the same bytes as the sources' build) and says on stderr which
platforms it builds; bad start values are refused naming the variable, its range and the value.
"""

from __future__ import annotations

import math
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from hm_controller.cli.fmu import preset_start_values
from hm_controller.fmu.build import FMU_SRC, MODELS, available_platforms, build_fmu, stamp_description
from hm_controller.fmu.fmi import Slave
from hm_controller.fmu.parameters import controller_params
from hm_controller.fmu.starts import start_values_of, start_values_source, with_start_values
from hm_controller.studies.presets import get_preset
from hm_controller.studies.scenarios import make_scenario
from hm_controller.validation import ParameterError

#: Parameters of each model that no preset value determines (initial conditions of one instance,
#: a second table, effects the paper's model leaves out), with the reason.
NOT_IN_PRESET = {
    "HMController": {"plan_init"},                            # the equilibrium plan of one CAV
    "HumanDriver": set(),
    "Vehicle": {"c_drag", "c_roll"},                          # resistances: off in the paper's model
    "Leader": {"x0", "n_table", "table_time", "table_speed"},  # start position; profile 3's table
}


def _source_xml(model: str) -> str:
    return (FMU_SRC / model / "modelDescription.xml").read_text(encoding="utf-8")


def _parameters(xml: str) -> set:
    import xml.etree.ElementTree as ET
    return {v.get("name") for v in ET.fromstring(xml).find("ModelVariables") if v.get("causality") == "parameter"}


@pytest.mark.parametrize("model", list(MODELS))
def test_sources_start_at_the_paper_preset(model):
    want = preset_start_values(get_preset("paper"))[model]
    got = start_values_of(_source_xml(model))
    for name, value in want.items():
        assert np.array_equal(got[name], value), (model, name, got[name], value)
    assert _parameters(_source_xml(model)) - set(want) == NOT_IN_PRESET[model]


def test_controller_starts_as_hmcacc_simulate_runs():
    """The HMController's values are controller_params of the paper preset and the default scenario
    (Case 2, constant alpha_h = 0.3), the weights of ``get_preset("paper")`` among them."""
    p = get_preset("paper")
    got = start_values_of(_source_xml("HMController"))
    want = controller_params(p.controller, make_scenario(p, "case2").schedule(), p.vehicle_length)
    for name, value in want.items():
        if name.endswith("_terminal"):   # the preset's None: -1, "equal to the running weight"
            assert got[name] == -1.0 and value == want[name.removesuffix("_terminal")], name
        else:
            assert got[name] == value, name
    assert (got["machine_r"], got["machine_gap_ref"], got["human_gap_ref"]) == (8.0, 7.0, 14.0)
    assert got["schedule"] == 0 and got["alpha_h_const"] == 0.3


def test_generated_table_is_the_description():
    xml = stamp_description(_source_xml("HMController"))
    src = start_values_source(xml)
    assert "typedef char hm_vr_machine_r[vr_machine_r == 51 ? 1 : -1];" in src
    assert "static const double start_machine_r[] = {8.0};" in src
    assert "static const double start_plan_init[] = {" + ", ".join(["0.0"] * 63) + "};" in src
    assert "{vr_plan_init, 63, start_plan_init}," in src
    idm_v0 = get_preset("paper").idm.v0
    assert f"start_idm_v0[] = {{{idm_v0!r}}};" in start_values_source(stamp_description(_source_xml("HumanDriver")))


@pytest.mark.parametrize("version", (2, 3))
def test_other_start_values_reach_description_and_binary(tmp_path, version):
    values = {"machine_r": 3.0, "horizon": 20, "driver_active": True, "schedule": 2,
              "plan_init": np.linspace(-1.0, 1.0, 63)}
    fmu = build_fmu("HMController", version, tmp_path, start_values=values)
    s = Slave(fmu, "baked")
    try:
        s.enter_init()
        assert s.get("machine_r") == 3.0 and s.get("horizon") == 20 and bool(s.get("driver_active"))
        assert s.get("schedule") == 2
        np.testing.assert_array_equal(s.get("plan_init"), values["plan_init"])
    finally:
        s.free()
    with zipfile.ZipFile(fmu) as zf:
        assert "start_machine_r[] = {3.0};" in zf.read("sources/start_values.c").decode()


@pytest.mark.parametrize("values, match", [
    ({"machine_r": -1.0}, r"start value of HMController.machine_r must lie in \[1e-12, 1000000000000.0\], got -1.0"),
    ({"machine_r": math.inf}, "machine_r must be finite"),
    ({"machine_r": True}, "machine_r must be a real number, got True"),
    ({"horizon": 2.5}, "horizon must be an integer, got 2.5"),
    ({"horizon": 65}, r"horizon must lie in \[2, 64\], got 65"),
    ({"schedule": 4}, r"schedule must be one of \[0, 1, 2, 3\], got 4"),
    ({"driver_active": 1}, "driver_active must be a boolean, got 1"),
    ({"plan_init": [0.0, 1.0]}, "plan_init must have 63 values, got 2"),
    ({"u": 1.0}, "HMController has no variable 'u' with a start value"),
])
def test_bad_start_values_are_refused(values, match):
    with pytest.raises(ParameterError, match=match):
        with_start_values(_source_xml("HMController"), values)


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "hm_controller.cli", "fmu", "build", *args],
                          capture_output=True, text=True, timeout=600)


def test_cli_bakes_a_preset_and_paper_is_the_sources(tmp_path):
    common = ("--fmi", "3", "--model", "HMController", "--platforms", "host")
    runs = {}
    for preset in (None, "paper", "headway"):
        out = tmp_path / str(preset)
        proc = _cli(*common, "--out", str(out), *(("--preset", preset) if preset else ()))
        assert proc.returncode == 0, proc.stderr
        said = f"start values of the {preset} preset" if preset else "start values of the sources"
        assert said in proc.stderr, proc.stderr
        runs[preset] = out / "fmi3" / "HMController.fmu"
    assert runs["paper"].read_bytes() == runs[None].read_bytes()
    md = start_values_of(zipfile.ZipFile(runs["headway"]).read("modelDescription.xml").decode())
    hw = get_preset("headway").controller.machine
    assert (md["machine_q_g"], md["machine_headway"], md["machine_headway_form"]) == (hw.q_g, hw.headway, 1)
    s = Slave(runs["headway"], "headway")
    try:
        s.enter_init()
        assert s.get("machine_headway") == hw.headway and s.get("machine_q_g") == hw.q_g
    finally:
        s.free()


def test_cli_default_platforms_are_those_the_toolchain_builds(tmp_path):
    proc = _cli("--fmi", "3", "--model", "Vehicle", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    line = proc.stderr.strip().splitlines()[-1]
    expected = available_platforms()
    assert line.startswith("hmcacc fmu build: platforms ")
    for p in expected:
        assert p in line, line
    folders = {n.split("/")[1] for n in zipfile.ZipFile(tmp_path / "fmi3" / "Vehicle.fmu").namelist()
               if n.startswith("binaries/")}
    assert len(folders) == len(expected)


def test_cli_unknown_preset_exits_2(tmp_path):
    proc = _cli("--preset", "nope", "--model", "Vehicle", "--platforms", "host", "--out", str(tmp_path))
    assert proc.returncode == 2
    assert "preset must be one of paper, headway, got 'nope'" in proc.stderr
