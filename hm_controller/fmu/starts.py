"""The FMUs' start values: written once, in the model description, and compiled from there.

Every start value of an FMU is written in one place, the ``start`` attributes of its model's
``fmu_src/<model>/modelDescription.xml`` (FMI 3 form; the FMI 2 description is derived from it).
The build generates the C table ``MODEL_STARTS`` from the same description
(:func:`start_values_source`, the file :data:`START_VALUES_FILE` among the FMU's sources), and the
FMI glue (``fmu_src/common/hm_fmu.c``) sets it on instantiation and reset before the model's own
``model_start_values`` fills in the states: the binary starts exactly where its description says.
A build with other start values (``hmcacc fmu build --preset``) rewrites the description's
``start`` attributes first (:func:`with_start_values`), so that the description and the binary
change together.

The values in the sources are those of the ``paper`` preset, the platoon that ``hmcacc simulate``
runs by default; ``tests/test_fmu_start_values.py`` compares them with the preset, so that they
cannot drift apart.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET

import numpy as np

from ..validation import ParameterError

__all__ = ["START_VALUES_FILE", "start_values_of", "with_start_values", "start_values_source"]

#: Name of the generated C file among the FMU's sources.
START_VALUES_FILE = "start_values.c"

#: Variable types of the FMI 3 descriptions and how their start values read.
_TYPES = ("Float64", "Int32", "Enumeration", "Boolean")


def _variables(root: ET.Element) -> dict:
    """name -> element of every variable of the description that has a start value."""
    mv = root.find("ModelVariables")
    return {v.get("name"): v for v in (mv if mv is not None else ()) if v.get("start") is not None}


def _length(var: ET.Element):
    """Element count of an array variable, None for a scalar."""
    dims = var.findall("Dimension")
    return int(dims[0].get("start")) if dims else None


def _parse(var: ET.Element, token: str):
    if var.tag == "Boolean":
        return token.strip().lower() in ("true", "1")
    if var.tag in ("Int32", "Enumeration"):
        return int(token)
    return float(token)


def start_values_of(fmi3_xml: str) -> dict:
    """The start values of a model description.

    Returns
    -------
    dict
        Variable name -> value: ``float`` (Float64), ``int`` (Int32, Enumeration), ``bool``
        (Boolean), or an ndarray for an array (every element, a single start value repeated).
    """
    out = {}
    for name, var in _variables(ET.fromstring(fmi3_xml)).items():
        tokens = var.get("start").split()
        n = _length(var)
        if n is None:
            out[name] = _parse(var, tokens[0])
        else:
            vals = [_parse(var, t) for t in tokens]
            out[name] = np.array(vals * n if len(vals) == 1 else vals)
    return out


def _enum_values(root: ET.Element, var: ET.Element) -> list:
    t = root.find(f"TypeDefinitions/EnumerationType[@name='{var.get('declaredType')}']")
    return [] if t is None else sorted(int(item.get("value")) for item in t.findall("Item"))


def _format(var: ET.Element, value, where: str) -> str:
    """One start value as the description writes it, checked against the variable's type."""
    if var.tag == "Boolean":
        if not isinstance(value, (bool, np.bool_)):
            raise ParameterError(f"{where} must be a boolean, got {value!r}")
        return "true" if value else "false"
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(f"{where} must be a real number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise ParameterError(f"{where} must be finite (a bound switched off is the FMUs' sentinel, "
                             f"hm_controller.fmu.parameters.fmu_bound), got {value!r}")
    if var.tag in ("Int32", "Enumeration"):
        if not x.is_integer():
            raise ParameterError(f"{where} must be an integer, got {value!r}")
        return str(int(x))
    return repr(x)


def _check_range(root: ET.Element, var: ET.Element, text: str, where: str) -> None:
    """The variable's ``min`` / ``max`` (an enumeration: its items) hold for the start value."""
    if var.tag == "Boolean":
        return
    x = float(text)
    if var.tag == "Enumeration":
        items = _enum_values(root, var)
        if int(x) not in items:
            raise ParameterError(f"{where} must be one of {items}, got {int(x)}")
        return
    lo, hi = float(var.get("min", "-inf")), float(var.get("max", "inf"))
    if not lo <= x <= hi:
        raise ParameterError(f"{where} must lie in [{var.get('min', '-inf')}, {var.get('max', 'inf')}], "
                             f"got {text}")


def _start_text(root: ET.Element, var: ET.Element, value, where: str) -> str:
    """The ``start`` attribute of a variable for ``value`` (a scalar, or every element of an array)."""
    n = _length(var)
    if n is None:
        if np.ndim(value) != 0:
            raise ParameterError(f"{where} must be a scalar, got an array of shape {np.shape(value)}")
        items = [value]
    else:
        items = list(np.asarray(value).ravel()) if np.ndim(value) else []
        if len(items) != n:
            raise ParameterError(f"{where} must have {n} values, got {np.size(value)}")
    texts = [_format(var, v, where) for v in items]
    for t in texts:
        _check_range(root, var, t, where)
    return " ".join(texts)


def with_start_values(fmi3_xml: str, values: dict) -> str:
    """The model description with other start values, the rest of the text unchanged.

    Parameters
    ----------
    fmi3_xml : str
        An FMI 3 model description of ``fmu_src/`` (one variable element per line).
    values : dict
        Variable name -> new start value: a number (Float64 [the variable's unit], Int32 and
        Enumeration as integers), a bool (Boolean), or the whole array of an array variable.

    Raises
    ------
    ParameterError
        Naming the variable, for a name without a start value (outputs have none), a value of
        the wrong type or length, not finite (a bound switched off is the FMUs' sentinel), or
        outside the variable's ``min`` / ``max`` (an enumeration: its items).
    """
    root = ET.fromstring(fmi3_xml)
    model = root.get("modelName")
    known = _variables(root)
    out = fmi3_xml
    for name, value in values.items():
        where = f"start value of {model}.{name}"
        var = known.get(name)
        if var is None:
            raise ParameterError(f"{model} has no variable {name!r} with a start value (its parameters and "
                                 f"inputs: {', '.join(known)})")
        text = _start_text(root, var, value, where)
        pattern = re.compile(rf'(<{var.tag}\s[^>]*?\bname="{re.escape(name)}"[^>]*?\bstart=")[^"]*(")')
        out, count = pattern.subn(lambda m: m.group(1) + text + m.group(2), out)
        if count != 1:
            raise ParameterError(f"{where}: the description must have the variable on one element with "
                                 f"name before start, found {count}")
    return out


def start_values_source(fmi3_xml: str) -> str:
    """The C source of the table ``MODEL_STARTS`` (``fmu_src/common/hm_fmu.h``) of a description.

    One entry per variable with a start value, by the value-reference names of the model's
    ``config.h`` (``vr_<name>``), each checked at compile time against the description's value
    reference; Booleans as 0 / 1. Doubles are written with Python's shortest round-trip repr, so
    the compiled values equal the description's bit for bit.
    """
    root = ET.fromstring(fmi3_xml)
    model = root.get("modelName")
    checks, arrays, entries = [], [], []
    for name, var in _variables(root).items():
        if var.tag not in _TYPES:
            raise ParameterError(f"{model}.{name}: start values of type {var.tag} are not supported")
        values = [_parse(var, t) for t in var.get("start").split()]
        n = _length(var)
        if n is not None and len(values) not in (1, n):
            raise ParameterError(f"{model}.{name}: {len(values)} start values for an array of {n}")
        cname = re.sub(r"\W", "_", name)
        checks.append(f"typedef char hm_vr_{cname}[vr_{cname} == {int(var.get('valueReference'))} ? 1 : -1];")
        literals = ", ".join(repr(float(v)) for v in values)
        arrays.append(f"static const double start_{cname}[] = {{{literals}}};")
        entries.append(f"    {{vr_{cname}, {len(values)}, start_{cname}}},")
    return "\n".join([
        f"/* {START_VALUES_FILE} -- the start values of {model}'s modelDescription.xml, generated by",
        " * hm_controller.fmu.starts when the FMU is built (do not edit: the description is the one place",
        " * of these values). The FMI glue sets them on instantiation and reset (hm_fmu.h, MODEL_STARTS).",
        " *",
        " * SPDX-License-Identifier: BSD-3-Clause",
        " */",
        '#include "hm_fmu.h"',
        "",
        "/* the value references of the description: one that differs from config.h does not compile */",
        *checks,
        "",
        *arrays,
        "",
        "const HmStart MODEL_STARTS[] = {",
        *entries,
        "};",
        "const size_t MODEL_NSTARTS = sizeof MODEL_STARTS / sizeof MODEL_STARTS[0];",
        "",
    ])
