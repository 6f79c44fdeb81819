"""Model descriptions that independent importers accept: finite start values, version, types.

Invariants checked on every built FMU (FMI 2 and 3): no start value is infinite (importers log
``getReal returned +/-inf`` and libcosim's SSP parser cannot read them); a bound switched off is the
finite sentinel ``FMU_NO_BOUND`` of :mod:`hm_controller.ccore.params`, which the binary treats
exactly as +-inf (same outputs as a bound set to +-inf).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest

from hm_controller.ccore.params import FMU_NO_BOUND, fmu_bound
from hm_controller.fmu.build import MODELS, ensure_built
from hm_controller.fmu.fmi import Slave

VERSIONS = (2, 3)
CASES = [(m, v) for v in VERSIONS for m in MODELS]


def description(path) -> ET.Element:
    with zipfile.ZipFile(path) as zf:
        return ET.fromstring(zf.read("modelDescription.xml"))


def variables(root):
    """(name, element carrying the type attributes) of every variable, FMI 2 or 3."""
    if root.get("fmiVersion") == "2.0":
        return [(sv.get("name"), sv[0]) for sv in root.find("ModelVariables")]
    return [(v.get("name"), v) for v in root.find("ModelVariables")]


@pytest.fixture(scope="module", params=CASES, ids=[f"{m}-fmi{v}" for m, v in CASES])
def fmu(request):
    name, version = request.param
    return name, version, ensure_built(name, version)


def test_no_start_value_is_infinite(fmu):
    name, version, path = fmu
    for vname, el in variables(description(path)):
        for tok in (el.get("start") or "").split():
            if tok not in ("true", "false"):
                assert math.isfinite(float(tok)), f"{name}.{vname} start = {tok}"


def test_bound_sentinel_is_the_description_start_value():
    root = description(ensure_built("HMController", 3))
    starts = {n: float(el.get("start")) for n, el in variables(root) if n in ("u_min", "v_max")}
    assert starts["u_min"] == -FMU_NO_BOUND and starts["v_max"] == FMU_NO_BOUND
    assert fmu_bound(-math.inf) == -FMU_NO_BOUND and fmu_bound(math.inf) == FMU_NO_BOUND
    assert fmu_bound(-3.0) == -3.0


@pytest.mark.parametrize("version", VERSIONS)
def test_sentinel_bounds_act_as_infinite_bounds(version):
    """The start values (sentinels) and +-inf set explicitly give bit-identical runs."""
    runs = []
    for bounds in ({}, {"u_min": -math.inf, "u_max": math.inf, "a_min": -math.inf, "a_max": math.inf,
                        "gap_min": -math.inf, "v_min": -math.inf, "v_max": math.inf}):
        s = Slave(ensure_built("HMController", version), "bounds")
        v = Slave(ensure_built("Vehicle", version), "veh")
        ld = Slave(ensure_built("Leader", version), "lead")
        try:
            s.initialize({"machine_gap_ref": 30.0, **bounds})
            v.initialize({"a_min": -math.inf, "a_max": math.inf} if bounds else {})
            ld.initialize({"profile": 1, "n_periods": math.inf} if bounds else {"profile": 1})
            out = []
            for k in range(20):
                s.set_many({"speed": 10.0 + 0.1 * k, "position": -25.0 + k})
                s.do_step(0.1)
                v.set("u", s.get("u"))
                v.do_step(0.1)
                ld.do_step(0.1)
                out.append((s.get("u"), *s.get("plan_out"), v.get("x"), v.get("v"), ld.get("v")))
            runs.append(np.array(out))
        finally:
            for x in (s, v, ld):
                x.free()
    assert np.array_equal(runs[0], runs[1])


def test_version_and_internal_step_are_filled_in_at_build_time(fmu):
    import hm_controller
    name, version, path = fmu
    root = description(path)
    assert root.get("version") == hm_controller.__version__
    starts = {n: el.get("start") for n, el in variables(root)}
    if version == 3:
        assert float(root.find("CoSimulation").get("fixedInternalStepSize")) == float(starts["dt"])


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("model", ["Vehicle", "Leader"])
def test_speed_outputs_are_declared_non_negative(model, version):
    els = dict(variables(description(ensure_built(model, version))))
    assert els["v"].get("min") == "0"
