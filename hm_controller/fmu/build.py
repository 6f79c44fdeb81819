"""Build the FMI 2.0 and FMI 3.0 co-simulation FMUs from the C sources in ``fmu_src/``.

Layout of ``fmu_src/`` (a model library in the manner of the Modelica Association's
Reference-FMUs):

* ``common/``: the one copy of the FMI glue (``hm_fmu.c`` and the FMI 2 / FMI 3 API files);
* ``core/``: the controller's numerics in C (used by ``HMController`` and ``HumanDriver``);
* one folder per model with ``config.h``, ``model.c`` and ``modelDescription.xml`` (FMI 3.0).
  The FMI 2.0 model description is derived from it by :func:`fmi2_description` (arrays become
  scalar variables ``name[i]`` with value references ``vr + i - 1``), so the two versions cannot
  drift apart. The build fills in ``version`` and ``fixedInternalStepSize``
  (:func:`stamp_description`).

Compilation: :func:`hm_controller.ccore.build.compile_c` (the project's flags, plus
``-D_POSIX_C_SOURCE=200809L -fvisibility=hidden`` for the FMUs and ``-DHMC_MAX_HORIZON`` = ``HMC_FMU_MAX_HORIZON`` of
``hmc_core.h`` for the models on the core) with the FMI headers of the fmpy wheel
(``fmpy/c-code/``; 2-Clause BSD licence of the Modelica Association, copied into each FMU's
``sources/``). FMI 3 source builds select the unprefixed names so that the exported
names are ``fmi3...`` (``FMI3_OVERRIDE_FUNCTION_PREFIX``, :data:`FMI3_PLAIN_NAMES`).

Platforms (:data:`PLATFORMS`, :func:`resolve_platforms`): by default the host gcc builds
``linux64`` / ``x86_64-linux``; ``platforms=`` cross-compiles with ``zig cc`` (PyPI ``ziglang``)
for Linux x86_64 and aarch64 against glibc 2.17, Windows x86_64 (``.dll``) and macOS x86_64 and
arm64 (``.dylib``), all into one archive.
"""

from __future__ import annotations

import logging
import os
import tempfile
import time
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path

from ..ccore import build as ccore_build
from ..ccore.build import (CORE_SOURCES, FMU_FLAGS, FMU_LIB_FLAGS, FMU_MAX_HORIZON, BuildError, compile_c,
                           horizon_define)
from ..resources import core_dir, fmu_src_dir
from ..validation import ParameterError

__all__ = ["MODELS", "FMU_SRC", "BuildError", "PLATFORM", "PLATFORMS", "Platform", "resolve_platforms",
           "FMI3_PLAIN_NAMES", "fmi_headers_dir", "stamp_description", "fmi2_description", "model_sources",
           "compile_library", "build_fmu", "build_all", "default_build_dir", "ensure_built", "EXAMPLES"]

log = logging.getLogger(__name__)

#: Source tree of the FMUs (:func:`hm_controller.resources.fmu_src_dir`).
FMU_SRC = fmu_src_dir()

#: The models, and whether each needs the C core (``fmu_src/core``).
MODELS = {"Vehicle": False, "Leader": False, "HumanDriver": True, "HMController": True}

#: Example models in ``fmu_src/examples/`` (not part of the platoon): a user's own FMUs that the
#: FMU engine drives through a variable map (:mod:`hm_controller.fmu.foreign`), with the name of
#: each one's step parameter (the FMU's fixed internal step).
EXAMPLES = {"NonlinearVehicle": "step_size"}

#: Largest horizon ``K`` of the FMUs (``HMC_FMU_MAX_HORIZON`` of ``hmc_core.h``; arrays hold ``K - 1``).
MAX_HORIZON = FMU_MAX_HORIZON

#: Platform folder names inside ``binaries/`` of the host build (gcc).
PLATFORM = {2: "linux64", 3: "x86_64-linux"}


@dataclass(frozen=True)
class Platform:
    """One platform of the FMUs' binaries, cross-compiled with ``zig cc``.

    Attributes
    ----------
    fmi2 : str or None
        Folder in ``binaries/`` of an FMI 2 FMU (None: FMI 2.0 defines no folder for it).
    fmi3 : str
        Folder in ``binaries/`` of an FMI 3 FMU (the FMI 3.0 platform tuple).
    target : str
        Zig target triple (Linux: glibc 2.17, so that the binary loads on RHEL 7 and later).
    suffix : str
        File name extension of the shared library.
    """

    fmi2: str | None
    fmi3: str
    target: str
    suffix: str


#: The platforms that ``hmcacc fmu build --platforms`` knows, by name. ``host`` (the default) is
#: the host gcc into ``linux64`` / ``x86_64-linux`` (:data:`PLATFORM`); ``all`` is every entry.
PLATFORMS = {
    "linux64": Platform("linux64", "x86_64-linux", "x86_64-linux-gnu.2.17", ".so"),
    "win64": Platform("win64", "x86_64-windows", "x86_64-windows-gnu", ".dll"),
    "darwin64": Platform("darwin64", "x86_64-darwin", "x86_64-macos", ".dylib"),
    "aarch64-darwin": Platform(None, "aarch64-darwin", "aarch64-macos", ".dylib"),
    "aarch64-linux": Platform(None, "aarch64-linux", "aarch64-linux-gnu.2.17", ".so"),
}


def resolve_platforms(names) -> tuple:
    """Platform names (``host``, ``all``, keys of :data:`PLATFORMS`) as a tuple without repeats.

    Parameters
    ----------
    names : str or iterable of str or None
        Comma-separated string or names; None means ``("host",)``.
    """
    if names is None:
        return ("host",)
    if isinstance(names, str):
        names = names.split(",")
    out = []
    for n in (x.strip() for x in names):
        if n == "all":
            out += list(PLATFORMS)
        elif n == "host" or n in PLATFORMS:
            out.append(n)
        else:
            raise ParameterError(f"platform must be host, all or one of {', '.join(PLATFORMS)}, got {n!r}")
    return tuple(dict.fromkeys(out))


@dataclass(frozen=True)
class ModelSources:
    """Files of one model's build: C sources and include directories."""

    name: str
    sources: tuple
    includes: tuple
    description: Path
    defines: tuple = ()
    step_parameter: str = "dt"


def fmi_headers_dir() -> Path:
    """Directory of the FMI 2 / FMI 3 C headers shipped in the fmpy wheel (``fmpy/c-code``)."""
    import fmpy
    path = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (path / "fmi3Functions.h").is_file():
        raise BuildError(f"FMI headers not found in {path} (is fmpy installed?)")
    return path


def default_build_dir() -> Path:
    """``build/fmu`` of the current directory, where FMUs go when no directory is given.

    Like the other outputs of ``hmcacc`` (``results/``, ``verify/``) it is relative to the current
    directory, not to the package: an installed package's own folder (site-packages) is often not
    writable. In a clone it is the git-ignored ``build/fmu`` when run from the clone's root.
    """
    return Path.cwd() / "build" / "fmu"


def model_sources(name: str, fmi_version: int) -> ModelSources:
    """C sources and includes of model ``name`` (a key of :data:`MODELS` or :data:`EXAMPLES`)
    for FMI ``fmi_version`` (2 or 3)."""
    if name not in MODELS and name not in EXAMPLES:
        raise ParameterError(f"model must be one of {', '.join([*MODELS, *EXAMPLES])}, got {name!r}")
    if fmi_version not in (2, 3):
        raise ParameterError(f"fmi version must be 2 or 3, got {fmi_version!r}")
    common = FMU_SRC / "common"
    if name in EXAMPLES:
        folder = FMU_SRC / "examples" / name
        return ModelSources(name, (common / "hm_fmu.c", common / f"fmi{fmi_version}Functions.c", folder / "model.c"),
                            (folder, common), folder / "modelDescription.xml", (), EXAMPLES[name])
    folder = FMU_SRC / name
    srcs = [common / "hm_fmu.c", common / f"fmi{fmi_version}Functions.c", folder / "model.c"]
    incs = [folder, common]
    if MODELS[name]:
        core = core_dir()
        if not (core / "hmc_core.h").is_file():
            raise BuildError(f"{name} needs the C core in {core} (hmc_core.h not found)")
        srcs += [core / s for s in CORE_SOURCES]  # the library only (its programs are in fmu_src/tools)
        incs.append(core)
    defines = (horizon_define(FMU_MAX_HORIZON),) if MODELS[name] else ()
    return ModelSources(name, tuple(srcs), tuple(incs), folder / "modelDescription.xml", defines)


def compile_library(sources, includes, output: Path, fmi_version: int, extra_flags=(),
                    executable: bool = False, target: str | None = None) -> Path:
    """Compile FMU sources into a shared library (or an executable, e.g. a test harness).

    :func:`hm_controller.ccore.build.compile_c` with the FMI headers on the include path, the
    FMI 3 defines, :data:`~hm_controller.ccore.build.FMU_FLAGS`, and
    :data:`~hm_controller.ccore.build.FMU_LIB_FLAGS` for a shared library.

    Parameters
    ----------
    sources : iterable of Path
        C files.
    includes : iterable of Path
        Include directories (the FMI headers are added).
    output : Path
        Library or executable to write.
    fmi_version : int
        2 or 3 (FMI 3 builds use the plain names, :data:`FMI3_PLAIN_NAMES`).
    extra_flags : iterable of str
        More flags (for example ``-fsanitize=address,undefined -g``).
    executable : bool
        Link an executable instead of ``-shared``.
    target : str or None
        Zig target triple of a cross build (:attr:`Platform.target`); None: the host compiler.
    """
    flags = [*FMU_FLAGS, *(() if executable else FMU_LIB_FLAGS)]
    if fmi_version == 3:
        flags += [FMI3_PLAIN_NAMES]
    return compile_c(sources, output, includes=[fmi_headers_dir(), *includes], flags=[*flags, *extra_flags],
                     shared=not executable, target=target)


#: The FMI 3 define of the plain ``fmi3...`` names: with ``FMI3_OVERRIDE_FUNCTION_PREFIX`` the
#: header ``fmi3Functions.h`` uses no prefix and keeps its own ``FMI3_Export``
#: (``__declspec(dllexport)`` on Windows, default visibility under GCC and clang). An empty
#: ``FMI3_FUNCTION_PREFIX`` would empty ``FMI3_Export`` as well.
FMI3_PLAIN_NAMES = "-DFMI3_OVERRIDE_FUNCTION_PREFIX=1"


# ---- build-time attributes of the FMI 3 model description --------------------------------------

def stamp_description(fmi3_xml: str, step_parameter: str = "dt") -> str:
    """The FMI 3 model description with the attributes that the build fills in.

    * ``version``: the package version (``hm_controller.__version__``), so that an importer can
      tell builds apart;
    * ``fixedInternalStepSize`` of ``<CoSimulation>``: the start value of the parameter
      ``step_parameter`` (``dt``) [s] (the step the FMU takes; a communication step must be a
      multiple of the value set).

    The source files carry neither attribute (one place for each value).
    """
    import hm_controller
    root = ET.fromstring(fmi3_xml)
    name, cs = root.get("modelName"), root.find("CoSimulation")
    if cs is None:
        raise BuildError(f"{name}: the model description has no <CoSimulation> element")
    for key, el in (("version", root), ("fixedInternalStepSize", cs)):
        if el.get(key) is not None:
            raise BuildError(f"{name}: the source description must not set {key} (the build fills it in)")
    dt = next((v.get("start") for v in root.find("ModelVariables") if v.get("name") == step_parameter), None)
    if dt is None:
        raise BuildError(f"{name}: no parameter {step_parameter} with a start value")
    out = fmi3_xml.replace('fmiVersion="3.0"', f'fmiVersion="3.0"\n  version="{hm_controller.__version__}"', 1)
    return out.replace("<CoSimulation", f'<CoSimulation\n    fixedInternalStepSize="{float(dt)!r}"', 1)


# ---- FMI 3 -> FMI 2 model description ----------------------------------------------------------

# FMI 3 enumerations become FMI 2 Integers with the items' range: libcosim (the FMI Library) ignores
# FMI 2 Enumeration variables ("variable type not supported"), so that an SSP could not set them.
_TYPE2 = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean", "Enumeration": "Integer"}
_TYPE_ATTRS2 = {"Real": ("declaredType", "quantity", "unit", "displayUnit", "relativeQuantity", "min",
                         "max", "nominal", "unbounded", "start"),
                "Integer": ("declaredType", "quantity", "min", "max", "start"),
                "Boolean": ("declaredType", "start")}


def _enumeration_ranges(root3: ET.Element) -> dict:
    """``(min, max)`` of the item values of each FMI 3 ``<EnumerationType>``, by name."""
    out = {}
    for t in root3.findall("TypeDefinitions/EnumerationType"):
        values = [int(item.get("value")) for item in t.findall("Item")]
        if not values:
            raise BuildError(f"enumeration type {t.get('name')} has no items")
        out[t.get("name")] = (min(values), max(values))
    return out


def _expand(fmi3_root: ET.Element):
    """FMI 3 variables as FMI 2 scalars: list of (elem, element index or None, name, vr)."""
    out = []
    for var in fmi3_root.find("ModelVariables"):
        if var.get("causality") == "independent":
            # FMI 2 does not need the independent variable, and the FMI Library (libcosim's
            # importer) reports an error for one without a start value, which FMI 2 forbids
            continue
        dims = var.findall("Dimension")
        vr = int(var.get("valueReference"))
        if not dims:
            out.append((var, None, var.get("name"), vr))
            continue
        if len(dims) != 1 or dims[0].get("start") is None:
            raise BuildError(f"variable {var.get('name')}: only 1-D arrays of fixed size are supported")
        n = int(dims[0].get("start"))
        out += [(var, i, f"{var.get('name')}[{i + 1}]", vr + i) for i in range(n)]
    return out


def _fmi2_header(root3: ET.Element, sources) -> ET.Element:
    """The FMI 2 root with the model's attributes (``instantiationToken`` as the ``guid``), its
    ``<CoSimulation>`` (with the ``<SourceFiles>``), units, log categories and experiment."""
    root2 = ET.Element("fmiModelDescription")
    root2.set("fmiVersion", "2.0")
    for key in ("modelName", "description", "author", "version", "license", "generationTool"):
        if root3.get(key) is not None:
            root2.set(key, root3.get(key))
    root2.set("guid", root3.get("instantiationToken"))
    root2.set("variableNamingConvention", "structured")
    root2.set("numberOfEventIndicators", "0")
    cs3 = root3.find("CoSimulation")
    cs2 = ET.SubElement(root2, "CoSimulation")
    cs2.set("modelIdentifier", cs3.get("modelIdentifier"))
    cs2.set("canHandleVariableCommunicationStepSize", cs3.get("canHandleVariableCommunicationStepSize", "false"))
    cs2.set("canGetAndSetFMUstate", cs3.get("canGetAndSetFMUState", "false"))
    cs2.set("canSerializeFMUstate", cs3.get("canSerializeFMUState", "false"))
    cs2.set("canNotUseMemoryManagementFunctions", "true")
    if sources:
        sf = ET.SubElement(cs2, "SourceFiles")
        for s in sources:
            ET.SubElement(sf, "File").set("name", s)
    for tag in ("UnitDefinitions", "LogCategories", "DefaultExperiment"):
        el = root3.find(tag)
        if el is not None:
            root2.append(el)
    return root2


def _fmi2_type_attributes(te: ET.Element, var: ET.Element, i, t2: str, enum_ranges: dict) -> None:
    """The type element's attributes of FMI 2 type ``t2`` from the FMI 3 variable ``var``: an
    enumeration becomes an Integer with the range of its items, element ``i`` of an array takes
    its own start value (or the one start value of all)."""
    for key in _TYPE_ATTRS2[t2]:
        val = var.get(key)
        if var.tag == "Enumeration" and key in ("declaredType", "min", "max"):
            if key == "declaredType":
                continue  # an Integer: the range of the items instead of the type
            val = val if val is not None else str(enum_ranges[var.get("declaredType")][key == "max"])
        if val is None:
            continue
        if key == "start" and i is not None:
            parts = val.split()
            val = parts[i] if len(parts) > 1 else parts[0]
        te.set(key, val)


def _fmi2_variables(root3: ET.Element, root2: ET.Element) -> dict:
    """The FMI 2 ``<ModelVariables>`` (one ``ScalarVariable`` per scalar and array element,
    :func:`_expand`); returns the FMI 3 value reference -> FMI 2 indices (1-based) of its scalars."""
    enum_ranges = _enumeration_ranges(root3)
    mv = ET.SubElement(root2, "ModelVariables")
    index_of_vr = {}
    for idx, (var, i, name, vr) in enumerate(_expand(root3), start=1):
        t2 = _TYPE2.get(var.tag)
        if t2 is None:
            raise BuildError(f"variable {var.get('name')}: type {var.tag} has no FMI 2 equivalent here")
        sv = ET.SubElement(mv, "ScalarVariable")
        sv.set("name", name)
        sv.set("valueReference", str(vr))
        if var.get("description"):
            sv.set("description", var.get("description"))
        caus = var.get("causality", "local")
        sv.set("causality", "parameter" if caus == "structuralParameter" else caus)
        for key in ("variability", "initial"):
            if var.get(key):
                sv.set(key, var.get(key))
        _fmi2_type_attributes(ET.SubElement(sv, t2), var, i, t2, enum_ranges)
        index_of_vr.setdefault(int(var.get("valueReference")), []).append(idx)
    return index_of_vr


def _fmi2_structure(root3: ET.Element, root2: ET.Element, index_of_vr: dict) -> None:
    """The FMI 2 ``<ModelStructure>``: the FMI 3 outputs and initial unknowns by scalar index,
    their dependencies re-indexed (an array's value reference stands for all its elements)."""
    ms3 = root3.find("ModelStructure")
    ms2 = ET.SubElement(root2, "ModelStructure")

    def deps(el):
        d = el.get("dependencies")
        if d is None:
            return None
        return " ".join(str(j) for v in d.split() for j in index_of_vr[int(v)])

    for tag3, tag2 in (("Output", "Outputs"), ("InitialUnknown", "InitialUnknowns")):
        items = ms3.findall(tag3)
        if not items:
            continue
        group = ET.SubElement(ms2, tag2)
        unknowns = sorted((j, deps(el)) for el in items for j in index_of_vr[int(el.get("valueReference"))])
        for j, d in unknowns:
            u = ET.SubElement(group, "Unknown")
            u.set("index", str(j))
            if d is not None:
                u.set("dependencies", d)


def fmi2_description(fmi3_xml: str, sources=()) -> str:
    """Derive the FMI 2.0 co-simulation model description from an FMI 3.0 one.

    Arrays (one ``<Dimension start="n"/>``) become scalars ``name[1] .. name[n]`` with value
    references ``vr .. vr + n - 1``; ``instantiationToken`` becomes the ``guid``; enumeration types
    become Integers with the range of their items (libcosim ignores FMI 2 enumerations); the
    ``ModelStructure`` is re-indexed.

    Parameters
    ----------
    fmi3_xml : str
        The FMI 3.0 model description.
    sources : iterable of str
        Names of the C files listed under ``<SourceFiles>``.
    """
    root3 = ET.fromstring(fmi3_xml)
    if root3.get("fmiVersion") != "3.0":
        raise BuildError("the model description must be FMI 3.0")
    root2 = _fmi2_header(root3, sources)
    index_of_vr = _fmi2_variables(root3, root2)
    _fmi2_structure(root3, root2, index_of_vr)
    ET.indent(root2, "  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root2, encoding="unicode") + "\n"


def _build_description3(ms: ModelSources, rel_sources) -> str:
    """``sources/buildDescription.xml`` of an FMI 3 FMU."""
    files = "\n".join(f'      <SourceFile name="{s}"/>' for s in rel_sources)
    defs = "".join(f'      <PreprocessorDefinition name="{d[2:].split("=")[0]}" value="{d.split("=", 1)[1]}"/>\n'
                   for d in ms.defines)
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<fmiBuildDescription fmiVersion="3.0">\n'
            f'  <BuildConfiguration modelIdentifier="{ms.name}">\n'
            '    <SourceFileSet language="C99">\n'
            f"{files}\n"
            f"{defs}"
            '      <PreprocessorDefinition name="FMI3_OVERRIDE_FUNCTION_PREFIX" value="1"/>\n'
            '      <IncludeDirectory name="."/>\n'
            "    </SourceFileSet>\n"
            '    <Library name="m"/>\n'
            "  </BuildConfiguration>\n</fmiBuildDescription>\n")


def _binaries(ms: ModelSources, fmi_version: int, platforms, tmp: Path, extra_flags) -> list:
    """Compile ``ms`` for each platform into ``tmp``: list of (file, path in the archive)."""
    out = []
    for p in platforms:
        if p == "host":
            folder, target, suffix = PLATFORM[fmi_version], None, ".so"
        else:
            plat = PLATFORMS[p]
            folder, target, suffix = (plat.fmi2 if fmi_version == 2 else plat.fmi3), plat.target, plat.suffix
            if folder is None:
                log.info("%s: FMI 2.0 defines no binaries folder for %s, skipped", ms.name, p)
                continue
        lib = tmp / folder / f"{ms.name}{suffix}"
        started = time.perf_counter()
        compile_library(ms.sources, ms.includes, lib, fmi_version, (*ms.defines, *extra_flags), target=target)
        log.info("%s FMI %d %s: %.1f s", ms.name, fmi_version, folder, time.perf_counter() - started)
        out.append((lib, f"binaries/{folder}/{ms.name}{suffix}"))
    if not out:
        raise BuildError(f"{ms.name}: no FMI {fmi_version} binary for platforms {', '.join(platforms)}")
    return out


def build_fmu(name: str, fmi_version: int = 2, out_dir: Path | None = None, extra_flags=(),
              platforms=None) -> Path:
    """Compile model ``name`` and zip it as ``<out_dir>/fmi<v>/<name>.fmu``.

    The archive holds ``modelDescription.xml``, ``binaries/<platform>/<name>.<so|dll|dylib>`` for
    each platform and ``sources/`` (every C file and header of the build, the FMI headers with
    their licence, and for FMI 3 a ``buildDescription.xml``), so that an importer can rebuild it.

    Parameters
    ----------
    name : str
        Model (a key of :data:`MODELS` or :data:`EXAMPLES`).
    fmi_version : int
        2 or 3.
    out_dir : Path or None
        Output directory (default :func:`default_build_dir`).
    extra_flags : iterable of str
        More compiler flags.
    platforms : str or iterable of str or None
        :func:`resolve_platforms`: None is the host gcc build only; platforms that FMI 2.0 has no
        folder for (``aarch64-*``) are skipped in FMI 2 archives.

    Returns
    -------
    Path
        The ``.fmu`` file.
    """
    ms = model_sources(name, fmi_version)
    platforms = resolve_platforms(platforms)
    out_dir = Path(out_dir) if out_dir is not None else default_build_dir()
    dest = out_dir / f"fmi{fmi_version}"
    dest.mkdir(parents=True, exist_ok=True)
    headers = fmi_headers_dir()
    with tempfile.TemporaryDirectory(prefix=f"hmc_{name}_") as tmp:
        libs = _binaries(ms, fmi_version, platforms, Path(tmp), extra_flags)
        src_files = list(ms.sources)
        hdrs = sorted({h for inc in ms.includes for h in Path(inc).glob("*.h")})
        fmi_hdrs = sorted(headers.glob(f"fmi{fmi_version}*.h"))
        rel_c = [s.name for s in src_files]
        if len(set(rel_c)) != len(rel_c):
            raise BuildError(f"{name}: two source files share a name: {rel_c}")
        xml3 = stamp_description(ms.description.read_text(encoding="utf-8"), ms.step_parameter)
        xml = xml3 if fmi_version == 3 else fmi2_description(xml3, rel_c)
        fmu = dest / f"{name}.fmu"
        part = dest / f".{name}.fmu.{os.getpid()}.part"
        with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("modelDescription.xml", xml)
            for lib, arcname in libs:
                zf.write(lib, arcname)
            for f in src_files + hdrs + fmi_hdrs:
                zf.write(f, f"sources/{f.name}")
            zf.writestr("sources/LICENSE-FMI-HEADERS.txt",
                        "The fmi2*.h / fmi3*.h headers are those of the FMI standard (Modelica Association "
                        "Project FMI), as shipped in the fmpy wheel, under the 2-Clause BSD License stated "
                        "in each header. The other sources are hmcacc's, BSD-3-Clause.\n")
            if fmi_version == 3:
                zf.writestr("sources/buildDescription.xml", _build_description3(ms, rel_c))
        os.replace(part, fmu)  # atomic: concurrent builds never expose a half-written archive
    log.info("built %s", fmu)
    return fmu


def build_all(fmi_versions=(2, 3), out_dir: Path | None = None, models=None, platforms=None) -> list:
    """Build every model (or ``models``) for each FMI version and the ``platforms``
    (:func:`resolve_platforms`); returns the ``.fmu`` paths."""
    names = list(MODELS) if models is None else list(models)
    return [build_fmu(n, v, out_dir, platforms=platforms) for v in fmi_versions for n in names]


def ensure_built(name: str, fmi_version: int = 2, out_dir: Path | None = None) -> Path:
    """The FMU of ``name``, rebuilt if any of its sources is newer than the archive."""
    ms = model_sources(name, fmi_version)
    out_dir = Path(out_dir) if out_dir is not None else default_build_dir()
    fmu = out_dir / f"fmi{fmi_version}" / f"{name}.fmu"
    deps = list(ms.sources) + [ms.description] + [h for inc in ms.includes for h in Path(inc).glob("*.h")]
    deps += [Path(__file__), Path(ccore_build.__file__)]   # the flags live there
    if not fmu.is_file() or fmu.stat().st_mtime < max(p.stat().st_mtime for p in deps):
        build_fmu(name, fmi_version, out_dir)
    return fmu
