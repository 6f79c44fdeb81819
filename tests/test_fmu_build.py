"""FMU build, the two validators, and every FMU loaded and run (the validators do not read binaries).

Invariants checked: ``fmpy validate`` and ``fmutool -check`` report no problem for each FMU, FMI 2
and 3; the archive carries its sources; the start values that the binary reports equal those of
the model description (so the C variable table and the XML agree); the FMI 2 description derived
from the FMI 3 one has one scalar per array element.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from hm_controller.fmu.build import MAX_HORIZON, MODELS, fmi2_description, FMU_SRC
from hm_controller.fmu.fmi import Slave



def test_fmpy_validate_reports_no_problem(fmu):
    name, version, path = fmu
    assert validate_fmu(str(path)) == []


@pytest.mark.skipif(shutil.which("fmutool") is None, reason="fmu-manipulation-toolbox not installed")
def test_fmutool_check_reports_no_problem(fmu):
    name, version, path = fmu
    proc = subprocess.run(["fmutool", "-input", str(path), "-check"], capture_output=True, text=True)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out
    assert f"compliant with FMI-{version}.0" in out, out
    assert f"No semantic error against the FMI-{version} standard" in out, out
    assert "ERROR" not in out.upper().replace("NO SEMANTIC ERROR", ""), out


def test_archive_carries_sources_and_binary(fmu):
    name, version, path = fmu
    names = set(zipfile.ZipFile(path).namelist())
    plat = "linux64" if version == 2 else "x86_64-linux"
    assert f"binaries/{plat}/{name}.so" in names
    for f in ("sources/model.c", "sources/config.h", "sources/hm_fmu.c", f"sources/fmi{version}Functions.c",
              "sources/LICENSE-FMI-HEADERS.txt", f"sources/fmi{version}Functions.h"):
        assert f in names
    if MODELS.get(name):  # the example models (EXAMPLES) do not use the C core
        assert "sources/hmc_core.c" in names
    if version == 3:
        assert "sources/buildDescription.xml" in names


def test_binary_start_values_equal_the_model_description(fmu):
    """Every parameter and input reads back, after initialisation, as its XML start value."""
    name, version, path = fmu
    md = read_model_description(str(path))
    s = Slave(path, "start")
    try:
        s.enter_init()
        checked = 0
        for ref in s.vars.values():
            if ref.causality not in ("parameter", "input") or ref.start is None:
                continue
            got = s.get(ref.name)
            if ref.count > 1:
                want = np.array([float(x) for x in (ref.start if isinstance(ref.start, list) else ref.start.split())])
                if want.size == 1:
                    want = np.full(ref.count, want[0])
                np.testing.assert_array_equal(got, want, err_msg=ref.name)
            elif ref.type == "Boolean":
                assert bool(got) == (str(ref.start).lower() in ("true", "1")), ref.name
            else:
                assert float(got) == float(ref.start), ref.name
            checked += 1
        assert checked >= 1
        assert md.coSimulation.modelIdentifier == name
    finally:
        s.free()


def test_every_fmu_runs_with_fmpy(fmu):
    """The validators do not load the binary: simulate each FMU for 2 s with fmpy."""
    name, version, path = fmu
    res = simulate_fmu(str(path), stop_time=2.0, output_interval=0.1)
    assert res["time"][-1] == pytest.approx(2.0)
    for col in res.dtype.names:
        assert np.all(np.isfinite(res[col].astype(float))), col


def test_fmi2_description_expands_arrays():
    xml3 = (FMU_SRC / "HMController" / "modelDescription.xml").read_text()
    xml2 = fmi2_description(xml3, ["model.c"])
    n = MAX_HORIZON - 1
    for base, vr in (("plan_in", 1000), ("plan_out", 1100), ("machine_plan", 1200), ("alpha_plan", 1300)):
        assert f'name="{base}[1]" valueReference="{vr}"' in xml2
        assert f'name="{base}[{n}]" valueReference="{vr + n - 1}"' in xml2
        assert f'name="{base}[{n + 1}]"' not in xml2
    assert 'guid="{e1a47c93-0b5d-4f28-8c6e-9d3b7a1f2c04}"' in xml2


def test_cli_fmu_build_writes_fmus(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "hm_controller.cli", "fmu", "build", "--fmi", "3",
                           "--model", "Vehicle", "--out", str(tmp_path)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "fmi3" / "Vehicle.fmu"
    assert out.is_file() and str(out) in proc.stdout
    assert validate_fmu(str(out)) == []


def test_cli_fmu_build_bad_model_exits_2(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "hm_controller.cli", "fmu", "build", "--model", "Bicycle",
                           "--out", str(tmp_path)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Bicycle" in proc.stderr and "Vehicle" in proc.stderr
