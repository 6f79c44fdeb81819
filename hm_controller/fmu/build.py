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

Start values: written once, in each model's ``modelDescription.xml``; the build generates the C
table of the same values (:mod:`hm_controller.fmu.starts`), and ``start_values=`` bakes other
values into both (``hmcacc fmu build --preset``).

Platforms (:data:`PLATFORMS`, :func:`resolve_platforms`): by default the host gcc builds
``linux64`` / ``x86_64-linux``; ``platforms=`` cross-compiles with ``zig cc`` (PyPI ``ziglang``)
for Linux x86_64 and aarch64 against glibc 2.17, Windows x86_64 (``.dll``) and macOS x86_64 (10.13
and later) and arm64 (11.0 and later) (``.dylib``, install name ``@rpath/<model>.dylib``), all into
one archive; :func:`available_platforms` lists what this installation can build.

Reproducible: the sources are compiled from a flat copy (the archive's ``sources/``, with relative
paths), zig builds carry no debug information and Windows DLLs no PDB, and every archive member has
one fixed timestamp (:data:`ZIP_TIME`), so that two builds of the same sources give byte-identical
archives.
"""

from __future__ import annotations

import logging
import os
import shutil
import tempfile
import time
import xml.etree.ElementTree as ET
import zipfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from ..ccore import build as ccore_build
from ..ccore.build import (CORE_SOURCES, FMU_FLAGS, FMU_LIB_FLAGS, FMU_MAX_HORIZON, BuildError, compile_c,
                           horizon_define)
from ..resources import core_dir, fmu_src_dir
from ..validation import ParameterError
from . import starts
from .starts import START_VALUES_FILE, start_values_source, with_start_values

__all__ = ["MODELS", "FMU_SRC", "BuildError", "PLATFORM", "PLATFORMS", "Platform", "resolve_platforms",
           "available_platforms", "FMI3_PLAIN_NAMES", "ZIP_TIME", "fmi_headers_dir", "stamp_description",
           "fmi2_description", "model_sources", "StagedSources", "stage_sources", "compile_library", "build_fmu",
           "build_all", "default_build_dir", "ensure_built", "EXAMPLES"]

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
        Zig target triple (Linux: glibc 2.17, so that the binary loads on RHEL 7 and later;
        macOS: the deployment target, 10.13 for x86_64 and 11.0, the first arm64 release, for
        arm64: without one, zig targets its newest macOS, 15.0).
    suffix : str
        File name extension of the shared library.
    """

    fmi2: str | None
    fmi3: str
    target: str
    suffix: str

    def link_flags(self, model: str) -> tuple:
        """Flags of this platform's build of ``model``: a macOS library is installed as
        ``@rpath/<model>.dylib`` (else its install name is the temporary path it was linked to);
        a Windows DLL is stripped, so that it names no PDB (whose GUID would differ per build)."""
        if self.suffix == ".dylib":
            return (f"-Wl,-install_name,@rpath/{model}.dylib",)
        if self.suffix == ".dll":
            return ("-s",)
        return ()


#: The platforms that ``hmcacc fmu build --platforms`` knows, by name. ``host`` is the host gcc
#: into ``linux64`` / ``x86_64-linux`` (:data:`PLATFORM`); ``all`` is every entry.
PLATFORMS = {
    "linux64": Platform("linux64", "x86_64-linux", "x86_64-linux-gnu.2.17", ".so"),
    "win64": Platform("win64", "x86_64-windows", "x86_64-windows-gnu", ".dll"),
    "darwin64": Platform("darwin64", "x86_64-darwin", "x86_64-macos.10.13", ".dylib"),
    "aarch64-darwin": Platform(None, "aarch64-darwin", "aarch64-macos.11.0", ".dylib"),
    "aarch64-linux": Platform(None, "aarch64-linux", "aarch64-linux-gnu.2.17", ".so"),
}


def available_platforms() -> tuple:
    """Every platform this installation can build: all of :data:`PLATFORMS` when zig is installed
    (PyPI ``ziglang``), else ``("host",)``, the host compiler's ``linux64`` / ``x86_64-linux``."""
    return tuple(PLATFORMS) if ccore_build.zig_available() else ("host",)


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
                    executable: bool = False, target: str | None = None, cwd: Path | None = None) -> Path:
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
    cwd : Path or None
        Directory to compile in (relative sources and includes are relative to it).
    """
    flags = [*FMU_FLAGS, *(() if executable else FMU_LIB_FLAGS)]
    if fmi_version == 3:
        flags += [FMI3_PLAIN_NAMES]
    return compile_c(sources, output, includes=[fmi_headers_dir(), *includes], flags=[*flags, *extra_flags],
                     shared=not executable, target=target, cwd=cwd)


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


@dataclass(frozen=True)
class StagedSources:
    """One model's sources copied flat into a build directory, as the archive's ``sources/`` holds
    them, with the generated start values (:data:`~hm_controller.fmu.starts.START_VALUES_FILE`).

    Attributes
    ----------
    name : str
        The model.
    directory : Path
        Where the copies are.
    sources : tuple of str
        The C files, in compile order (the generated start values last).
    headers : tuple of str
        The headers (the model's, the glue's, the core's, then the FMI version's FMI headers).
    defines : tuple of str
        The model's ``-D`` flags.
    description : str
        Its FMI 3 model description, stamped (:func:`stamp_description`) and with the start values
        of the build.
    """

    name: str
    directory: Path
    sources: tuple
    headers: tuple
    defines: tuple
    description: str

    @property
    def files(self) -> list:
        """Every file, in the order of the archive's ``sources/``."""
        return [self.directory / f for f in (*self.sources, *self.headers)]


def stage_sources(name: str, fmi_version: int, directory: Path, start_values: dict | None = None) -> StagedSources:
    """Copy model ``name``'s sources for FMI ``fmi_version`` flat into ``directory`` and generate
    its start values there (from the description, with ``start_values`` applied:
    :func:`~hm_controller.fmu.starts.with_start_values`)."""
    ms = model_sources(name, fmi_version)
    xml3 = stamp_description(ms.description.read_text(encoding="utf-8"), ms.step_parameter)
    if start_values:
        xml3 = with_start_values(xml3, start_values)
    headers = sorted({h for inc in ms.includes for h in Path(inc).glob("*.h")})
    headers += sorted(fmi_headers_dir().glob(f"fmi{fmi_version}*.h"))
    files = [*ms.sources, *headers]
    names = [f.name for f in files] + [START_VALUES_FILE]
    if len(set(names)) != len(names):
        raise BuildError(f"{name}: two source files share a name: {names}")
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    for f in files:
        shutil.copyfile(f, directory / f.name)
    (directory / START_VALUES_FILE).write_bytes(start_values_source(xml3).encode("utf-8"))
    return StagedSources(name, directory, (*(s.name for s in ms.sources), START_VALUES_FILE),
                         tuple(h.name for h in headers), ms.defines, xml3)


def _build_description3(st: StagedSources) -> str:
    """``sources/buildDescription.xml`` of an FMI 3 FMU."""
    files = "\n".join(f'      <SourceFile name="{s}"/>' for s in st.sources)
    defs = "".join(f'      <PreprocessorDefinition name="{d[2:].split("=")[0]}" value="{d.split("=", 1)[1]}"/>\n'
                   for d in st.defines)
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<fmiBuildDescription fmiVersion="3.0">\n'
            f'  <BuildConfiguration modelIdentifier="{st.name}">\n'
            '    <SourceFileSet language="C99">\n'
            f"{files}\n"
            f"{defs}"
            '      <PreprocessorDefinition name="FMI3_OVERRIDE_FUNCTION_PREFIX" value="1"/>\n'
            '      <IncludeDirectory name="."/>\n'
            "    </SourceFileSet>\n"
            '    <Library name="m"/>\n'
            "  </BuildConfiguration>\n</fmiBuildDescription>\n")


def _binary_jobs(st: StagedSources, fmi_version: int, platforms) -> list:
    """``(folder, zig target or None, suffix, flags)`` of each platform with an FMI
    ``fmi_version`` folder, in the order of ``platforms``."""
    jobs = []
    for p in platforms:
        if p == "host":
            jobs.append((PLATFORM[fmi_version], None, ".so", ()))
            continue
        plat = PLATFORMS[p]
        folder = plat.fmi2 if fmi_version == 2 else plat.fmi3
        if folder is None:
            log.info("%s: FMI 2.0 defines no binaries folder for %s, skipped", st.name, p)
            continue
        jobs.append((folder, plat.target, plat.suffix, plat.link_flags(st.name)))
    if not jobs:
        raise BuildError(f"{st.name}: no FMI {fmi_version} binary for platforms {', '.join(platforms)}")
    return jobs


def _binaries(st: StagedSources, fmi_version: int, platforms, out: Path, extra_flags) -> list:
    """Compile the staged sources for each platform into ``out``: list of (file, path in the
    archive), in the order of ``platforms``. The compiler runs in the staging directory on
    relative paths, so that no path of this build enters a binary; the platforms are compiled
    side by side (independent processes, one output folder each)."""
    def compile_one(job):
        folder, target, suffix, flags = job
        lib = out / folder / f"{st.name}{suffix}"
        started = time.perf_counter()
        compile_library(st.sources, ["."], lib.resolve(), fmi_version, (*st.defines, *flags, *extra_flags),
                        target=target, cwd=st.directory)
        log.info("%s FMI %d %s: %.1f s", st.name, fmi_version, folder, time.perf_counter() - started)
        return lib, f"binaries/{folder}/{st.name}{suffix}"

    jobs = _binary_jobs(st, fmi_version, platforms)
    with ThreadPoolExecutor(max_workers=min(len(jobs), os.cpu_count() or 1)) as pool:
        return list(pool.map(compile_one, jobs))


#: Date and time of every archive member (the earliest a zip can hold): an archive depends on its
#: contents only, not on when or where it was built.
ZIP_TIME = (1980, 1, 1, 0, 0, 0)

_LICENSE_NOTE = ("The fmi2*.h / fmi3*.h headers are those of the FMI standard (Modelica Association Project "
                 "FMI), as shipped in the fmpy wheel, under the 2-Clause BSD License stated in each header. "
                 "The other sources are hmcacc's, BSD-3-Clause.\n")


def _write_archive(path: Path, members) -> None:
    """Zip ``members`` (``(name in the archive, bytes)``, in that order) into ``path``, each with
    :data:`ZIP_TIME`, mode 0644 and the Unix host system whatever the building one."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for arcname, data in members:
            info = zipfile.ZipInfo(arcname, date_time=ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.create_system = 3
            info.external_attr = 0o644 << 16
            zf.writestr(info, data)


def build_fmu(name: str, fmi_version: int = 2, out_dir: Path | None = None, extra_flags=(),
              platforms=None, start_values: dict | None = None) -> Path:
    """Compile model ``name`` and zip it as ``<out_dir>/fmi<v>/<name>.fmu``.

    The archive holds ``modelDescription.xml``, ``binaries/<platform>/<name>.<so|dll|dylib>`` for
    each platform and ``sources/`` (every C file and header the binaries were compiled from, with
    the generated start values, the FMI headers with their licence, and for FMI 3 a
    ``buildDescription.xml``), so that an importer can rebuild it. Two builds of the same sources,
    flags and start values give the same bytes.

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
    start_values : dict or None
        Variable name -> start value in place of the description's, in both the description and
        the binary (:func:`~hm_controller.fmu.starts.with_start_values`; e.g. the parameters of
        :func:`~hm_controller.fmu.parameters.controller_params`). None: the sources' values.

    Returns
    -------
    Path
        The ``.fmu`` file.
    """
    platforms = resolve_platforms(platforms)
    out_dir = Path(out_dir) if out_dir is not None else default_build_dir()
    dest = out_dir / f"fmi{fmi_version}"
    dest.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"hmc_{name}_") as tmp:
        st = stage_sources(name, fmi_version, Path(tmp) / "sources", start_values)
        libs = _binaries(st, fmi_version, platforms, Path(tmp) / "binaries", extra_flags)
        xml = st.description if fmi_version == 3 else fmi2_description(st.description, st.sources)
        members = [("modelDescription.xml", xml.encode("utf-8"))]
        members += [(arcname, lib.read_bytes()) for lib, arcname in libs]
        members += [(f"sources/{f.name}", f.read_bytes()) for f in st.files]
        members.append(("sources/LICENSE-FMI-HEADERS.txt", _LICENSE_NOTE.encode("utf-8")))
        if fmi_version == 3:
            members.append(("sources/buildDescription.xml", _build_description3(st).encode("utf-8")))
        fmu = dest / f"{name}.fmu"
        part = dest / f".{name}.fmu.{os.getpid()}.part"
        _write_archive(part, members)
        os.replace(part, fmu)  # atomic: concurrent builds never expose a half-written archive
    log.info("built %s", fmu)
    return fmu


def build_all(fmi_versions=(2, 3), out_dir: Path | None = None, models=None, platforms=None,
              start_values: dict | None = None) -> list:
    """Build every model (or ``models``) for each FMI version and the ``platforms``
    (:func:`resolve_platforms`); returns the ``.fmu`` paths.

    ``start_values``: model name -> its start values (:func:`build_fmu`); a model not in it keeps
    the sources' values.
    """
    names = list(MODELS) if models is None else list(models)
    sv = start_values or {}
    unknown = sorted(set(sv) - set(MODELS) - set(EXAMPLES))
    if unknown:
        raise ParameterError(f"start values must be given for models of {', '.join([*MODELS, *EXAMPLES])}, "
                             f"got {', '.join(unknown)}")
    return [build_fmu(n, v, out_dir, platforms=platforms, start_values=sv.get(n)) for v in fmi_versions
            for n in names]


def ensure_built(name: str, fmi_version: int = 2, out_dir: Path | None = None) -> Path:
    """The FMU of ``name``, rebuilt if any of its sources is newer than the archive."""
    ms = model_sources(name, fmi_version)
    out_dir = Path(out_dir) if out_dir is not None else default_build_dir()
    fmu = out_dir / f"fmi{fmi_version}" / f"{name}.fmu"
    deps = list(ms.sources) + [ms.description] + [h for inc in ms.includes for h in Path(inc).glob("*.h")]
    deps += [Path(__file__), Path(ccore_build.__file__), Path(starts.__file__)]   # the flags and the generator
    if not fmu.is_file() or fmu.stat().st_mtime < max(p.stat().st_mtime for p in deps):
        build_fmu(name, fmi_version, out_dir)
    return fmu
