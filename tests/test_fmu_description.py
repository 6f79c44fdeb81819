"""Model descriptions that independent importers accept: finite start values, version, types.

Invariants checked on every built FMU (FMI 2 and 3): no start value is infinite (importers log
``getReal returned +/-inf`` and libcosim's SSP parser cannot read them); a bound switched off is the
finite sentinel ``FMU_NO_BOUND`` of :mod:`hm_controller.ccore.params`, which the binary treats
exactly as +-inf (same outputs as a bound set to +-inf); ``version`` is the package version and
``fixedInternalStepSize`` the start value of ``dt``; speeds are declared non-negative; the mode
codes are FMI 3 enumerations whose items are the C codes (FMI 2: Integers over the same range),
accessed through Int64 in FMI 3.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest

from hm_controller.fmu.parameters import FMU_NO_BOUND, fmu_bound
from hm_controller.fmu.build import FMU_SRC, ensure_built
from hm_controller.fmu.fmi import Slave

VERSIONS = (2, 3)


def description(path) -> ET.Element:
    with zipfile.ZipFile(path) as zf:
        return ET.fromstring(zf.read("modelDescription.xml"))


def variables(root):
    """(name, element carrying the type attributes) of every variable, FMI 2 or 3."""
    if root.get("fmiVersion") == "2.0":
        return [(sv.get("name"), sv[0]) for sv in root.find("ModelVariables")]
    return [(v.get("name"), v) for v in root.find("ModelVariables")]


def test_no_start_value_is_infinite(fmu):
    name, version, path = fmu
    for vname, el in variables(description(path)):
        for tok in (el.get("start") or "").split():
            if tok not in ("true", "false"):
                assert math.isfinite(float(tok)), f"{name}.{vname} start = {tok}"


def test_bound_sentinel_is_the_description_start_value():
    """A bound switched off starts at the sentinel (the paper preset bounds u, a and the gap, not
    the speed)."""
    root = description(ensure_built("HMController", 3))
    starts = {n: float(el.get("start")) for n, el in variables(root) if n in ("v_min", "v_max")}
    assert starts["v_min"] == -FMU_NO_BOUND and starts["v_max"] == FMU_NO_BOUND
    assert fmu_bound(-math.inf) == -FMU_NO_BOUND and fmu_bound(math.inf) == FMU_NO_BOUND
    assert fmu_bound(-3.0) == -3.0


@pytest.mark.parametrize("version", VERSIONS)
def test_sentinel_bounds_act_as_infinite_bounds(version):
    """The sentinels (the start values of the bounds switched off) and +-inf give bit-identical runs."""
    runs = []
    keys = ("u_min", "u_max", "a_min", "a_max", "gap_min", "v_min", "v_max")
    for off in (FMU_NO_BOUND, math.inf):
        bounds = {k: -off if k.endswith("min") else off for k in keys}
        s = Slave(ensure_built("HMController", version), "bounds")
        v = Slave(ensure_built("Vehicle", version), "veh")
        ld = Slave(ensure_built("Leader", version), "lead")
        try:
            s.initialize({"machine_gap_ref": 30.0, **bounds})
            v.initialize({"a_min": -off, "a_max": off})
            ld.initialize({"profile": 1, "n_periods": off})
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
        from hm_controller.fmu.build import EXAMPLES
        step = EXAMPLES.get(name, "dt")   # the parameter of the FMU's fixed step
        assert float(root.find("CoSimulation").get("fixedInternalStepSize")) == float(starts[step])


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("model", ["Vehicle", "Leader"])
def test_speed_outputs_are_declared_non_negative(model, version):
    els = dict(variables(description(ensure_built(model, version))))
    assert els["v"].get("min") == "0"


def _codes():
    """(model, variable, enumeration type, {item name: C code}) of every mode code."""
    from hm_controller.ccore.build import header_macros
    from hm_controller.fmu.parameters import DRIVER_KINDS
    m = header_macros()
    sched = {n: m[f"HMC_SCHED_{n.upper()}"] for n in ("constant", "direct", "linear", "gap_aware")}
    status = {n: m[f"HMC_STATUS_{n.upper()}"] for n in ("optimal", "softened", "fallback", "unenforceable")}
    leader = {}
    for line in (FMU_SRC / "Leader" / "config.h").read_text().splitlines():
        if line.startswith("#define PROFILE_"):
            _, key, val = line.split()[:3]
            leader[key[len("PROFILE_"):].lower()] = int(val)
    return [("HMController", "schedule", "Schedule", sched), ("HMController", "schedule_inner", "Schedule", sched),
            ("HMController", "qp_status", "QPStatus", status), ("HumanDriver", "kind", "DriverKind", DRIVER_KINDS),
            ("Leader", "profile", "Profile", leader)]


@pytest.mark.parametrize("model,var,type_name,codes", _codes(), ids=lambda x: x if isinstance(x, str) else "")
def test_mode_codes_are_enumerations_whose_items_are_the_c_codes(model, var, type_name, codes):
    root3 = description(ensure_built(model, 3))
    el = dict(variables(root3))[var]
    assert el.tag == "Enumeration" and el.get("declaredType") == type_name
    items = {i.get("name"): int(i.get("value"))
             for t in root3.findall("TypeDefinitions/EnumerationType") if t.get("name") == type_name
             for i in t.findall("Item")}
    assert items == codes
    # FMI 2: an Integer over the items' range (libcosim ignores FMI 2 enumerations)
    el2 = dict(variables(description(ensure_built(model, 2))))[var]
    assert el2.tag == "Integer" and el2.get("declaredType") is None
    assert int(el2.get("min")) == min(codes.values())
    assert int(el2.get("max")) == int(el.get("max", max(codes.values())))


@pytest.mark.parametrize("version", VERSIONS)
def test_enumerations_are_accessed_as_int64_in_fmi3_and_integer_in_fmi2(version):
    from hm_controller.fmu.fmi import FMUError
    s = Slave(ensure_built("Leader", version), "enum")
    try:
        s.enter_init()
        assert s.ref("profile").type == ("Enumeration" if version == 3 else "Int32")
        s.set("profile", 2)
        assert s.get("profile") == 2
        with pytest.raises(FMUError) as exc:
            s.set("profile", 1 << 40 if version == 3 else 4)   # an Int64 beyond every code
        assert "profile must be an integer in [0, 3] (an enumeration code)" in exc.value.fmu_message
        if version == 3:  # the Int32 functions do not address an enumeration
            s.reset()
            s.enter_init()
            with pytest.raises(Exception):
                s.fmu.getInt32([s.ref("profile").vrs[0]])
            assert "is of type Enumeration" in s.last_message()
        # the batched accessor reads an enumeration as an integer code
        s.reset()
        s.enter_init()
        s.set("profile", 3)
        assert s.channel(["profile"], "Int32").read() == [3]
    finally:
        s.free()
