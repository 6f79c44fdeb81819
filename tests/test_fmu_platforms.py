"""FMU binaries for other platforms, cross-compiled with ``zig cc`` (``hmcacc fmu build --platforms``).

Invariants checked, without running the foreign binaries: every platform's binary is in one
archive under its FMI folder; the Linux binaries (x86_64 and aarch64) need no glibc symbol version
newer than 2.17; the Windows DLL's export table and the Mach-O external symbols are exactly the
FMI entry points that the FMI headers declare. The zig-built x86_64 Linux binary loads in fmpy and
gives the same trajectories as the host gcc build (two compilers, one source).

Where Wine is installed (Debian ``wine64``), the C platoon co-simulation
``fmu_src/common/harness/cosim_main.c``, built for Windows, runs the four win64 DLLs and must
print the speeds of the same program built with gcc on the linux64 binaries. Where qemu-user and an
aarch64 glibc are installed (Debian ``qemu-user``, ``libc6-arm64-cross``), the same harness built
for FMI 3 and aarch64-linux (dynamically linked, so that it can ``dlopen``) runs the four
aarch64-linux binaries under ``qemu-aarch64 -L /usr/aarch64-linux-gnu`` and must give the speeds
of the linux64 and x86_64-linux builds to 1e-12.

The PE and Mach-O readers are minimal on purpose (export directory, ``LC_SYMTAB``): GNU binutils
here cannot read Mach-O, and zig ships no ``nm``.
"""

from __future__ import annotations

import os
import re
import shutil
import struct
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("ziglang", reason="cross builds need zig (pip install ziglang)")

from fmpy import simulate_fmu  # noqa: E402

from fmpy import read_model_description  # noqa: E402

from hm_controller.fmu.build import FMU_SRC, PLATFORMS, build_fmu, compile_library, fmi_headers_dir  # noqa: E402

MODELS = ("HMController", "Vehicle")
GLIBC_MAX = (2, 17)
#: Symbols that Apple's linker (and zig's) defines in every dylib.
MACHO_LINKER_SYMBOLS = {"__dso_handle", "_mh_dylib_header"}


def declared_entry_points(fmi_version: int) -> set:
    """The function names that ``fmi<v>Functions.h`` declares with ``FMI<v>_Export``."""
    text = (fmi_headers_dir() / f"fmi{fmi_version}Functions.h").read_text(encoding="utf-8")
    names = set(re.findall(rf"FMI{fmi_version}_Export\s+fmi{fmi_version}\w+TYPE\s+(fmi{fmi_version}\w+)\s*;", text))
    assert len(names) > 20, names
    return names


def glibc_versions(elf: bytes) -> set:
    """``GLIBC_x.y[.z]`` version names in an ELF file (the version-needed strings of ``.dynstr``)."""
    assert elf[:4] == b"\x7fELF"
    return {tuple(int(x) for x in m.groups() if x is not None)
            for m in re.finditer(rb"GLIBC_(\d+)\.(\d+)(?:\.(\d+))?", elf)}


def pe_exports(dll: bytes) -> set:
    """Names in the export directory of a PE32+ DLL."""
    assert dll[:2] == b"MZ"
    pe = struct.unpack_from("<I", dll, 0x3C)[0]
    assert dll[pe:pe + 4] == b"PE\0\0"
    n_sections, opt_size = struct.unpack_from("<H", dll, pe + 6)[0], struct.unpack_from("<H", dll, pe + 20)[0]
    opt = pe + 24
    assert struct.unpack_from("<H", dll, opt)[0] == 0x20B, "not PE32+"
    export_rva = struct.unpack_from("<I", dll, opt + 112)[0]  # data directory 0 of a PE32+ header
    sections = [struct.unpack_from("<IIII", dll, opt + opt_size + 40 * i + 8) for i in range(n_sections)]

    def offset(rva):
        for vsize, vaddr, rawsize, rawptr in sections:
            if vaddr <= rva < vaddr + max(vsize, rawsize):
                return rva - vaddr + rawptr
        raise AssertionError(f"RVA {rva:#x} in no section")

    exp = offset(export_rva)
    n_names, _, names_rva = struct.unpack_from("<III", dll, exp + 24)
    table = offset(names_rva)
    out = set()
    for i in range(n_names):
        start = offset(struct.unpack_from("<I", dll, table + 4 * i)[0])
        out.add(dll[start:dll.index(b"\0", start)].decode())
    return out


def macho_exports(lib: bytes) -> set:
    """External defined symbols of a 64-bit Mach-O file (without the leading underscore)."""
    magic, _, _, _, ncmds, _, _, _ = struct.unpack_from("<IiiIIIII", lib, 0)
    assert magic == 0xFEEDFACF, "not a 64-bit little-endian Mach-O"
    pos, out = 32, set()
    for _ in range(ncmds):
        cmd, size = struct.unpack_from("<II", lib, pos)
        if cmd == 0x2:  # LC_SYMTAB
            symoff, nsyms, stroff, _ = struct.unpack_from("<IIII", lib, pos + 8)
            for i in range(nsyms):
                strx, n_type, _, _, _ = struct.unpack_from("<IBBHQ", lib, symoff + 16 * i)
                if n_type & 0xE0:  # a debugging (stab) entry
                    continue
                if n_type & 0x01 and (n_type & 0x0E) == 0x0E:  # N_EXT and N_SECT: defined here
                    start = stroff + strx
                    out.add(lib[start:lib.index(b"\0", start)].decode().removeprefix("_"))
        pos += size
    return out


@pytest.fixture(scope="module")
def archives(tmp_path_factory):
    """(model, version) -> ``.fmu`` built for every platform, and the host gcc builds."""
    out = {}
    for kind, platforms in (("all", "all"), ("host", None), ("zig-linux", "linux64")):
        d = tmp_path_factory.mktemp(kind)
        for name in MODELS:
            for v in (2, 3):
                out[kind, name, v] = build_fmu(name, v, d, platforms=platforms)
    return out


def _members(path) -> dict:
    with zipfile.ZipFile(path) as zf:
        return {n: zf.read(n) for n in zf.namelist() if n.startswith("binaries/")}


@pytest.mark.parametrize("version", (2, 3))
@pytest.mark.parametrize("name", MODELS)
def test_every_platform_binary_is_in_the_archive(archives, name, version):
    want = {f"binaries/{getattr(p, f'fmi{version}')}/{name}{p.suffix}" for p in PLATFORMS.values()
            if getattr(p, f"fmi{version}") is not None}
    assert len(want) == (3 if version == 2 else 5)
    assert set(_members(archives["all", name, version])) == want


@pytest.mark.parametrize("version", (2, 3))
@pytest.mark.parametrize("name", MODELS)
def test_linux_binaries_need_glibc_2_17_at_most(archives, name, version):
    elves = {k: b for k, b in _members(archives["all", name, version]).items() if k.endswith(".so")}
    assert len(elves) == (1 if version == 2 else 2)
    for member, data in elves.items():
        found = glibc_versions(data)
        assert found, member  # they link libc and libm: a scan that finds nothing is broken
        assert max(found) <= GLIBC_MAX, (member, sorted(found))
    # the same scan on the host gcc build finds versions as well (the reader sees them)
    host = _members(archives["host", name, version])
    assert all(glibc_versions(b) for b in host.values())


@pytest.mark.parametrize("version", (2, 3))
@pytest.mark.parametrize("name", MODELS)
def test_windows_and_macos_binaries_export_exactly_the_fmi_entry_points(archives, name, version):
    want = declared_entry_points(version)
    members = _members(archives["all", name, version])
    dlls = [b for k, b in members.items() if k.endswith(".dll")]
    dylibs = [b for k, b in members.items() if k.endswith(".dylib")]
    assert len(dlls) == 1 and len(dylibs) == (1 if version == 2 else 2)
    for data in dlls:
        assert pe_exports(data) == want
    for data in dylibs:
        assert macho_exports(data) - MACHO_LINKER_SYMBOLS == want


def _inputs(name, stop):
    """A moving input: the Vehicle's command u [m/s2], the controller's predecessor speed [m/s]."""
    t = np.arange(0.0, stop + 1e-9, 0.05)
    col, values = ("u", 1.5 * np.sin(2.0 * t)) if name == "Vehicle" else ("pred_speed", 10.0 + 2.0 * np.sin(t))
    return np.array(list(zip(t, values)), dtype=[("time", float), (col, float)])


@pytest.mark.parametrize("version", (2, 3))
@pytest.mark.parametrize("name", MODELS)
def test_zig_linux_binary_runs_in_fmpy_like_the_gcc_one(archives, name, version):
    stop = 3.0
    runs = [simulate_fmu(str(archives[kind, name, version]), stop_time=stop, output_interval=0.1,
                         input=_inputs(name, stop)) for kind in ("host", "zig-linux")]
    gcc, zig = runs
    assert gcc.dtype.names == zig.dtype.names and len(gcc) == len(zig) > 10
    moving = 0
    for col in gcc.dtype.names:
        a, b = np.asarray(gcc[col], float), np.asarray(zig[col], float)
        np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-12, err_msg=col)
        moving += col != "time" and np.ptp(a) > 0
    assert moving >= 1  # the comparison covers a trajectory that moves


#: ``dlfcn.h`` for a Windows build of ``cosim_main.c``: its three calls on the Win32 loader.
DLFCN_SHIM = """#include <stdint.h>
#include <windows.h>
#define RTLD_NOW 0
#define RTLD_LOCAL 0
static void *dlopen(const char *file, int mode) { (void)mode; return (void *)LoadLibraryA(file); }
static void *dlsym(void *lib, const char *name) { return (void *)(uintptr_t)GetProcAddress((HMODULE)lib, name); }
static int dlclose(void *lib) { return FreeLibrary((HMODULE)lib) ? 0 : -1; }
static const char *dlerror(void) { return "LoadLibrary failed"; }
"""


def _wine():
    return shutil.which("wine64") or shutil.which("wine") or (
        "/usr/lib/wine/wine64" if os.access("/usr/lib/wine/wine64", os.X_OK) else None)


def _speeds(stdout: str) -> list:
    m = re.search(r"last speeds ([-\d.]+) ([-\d.]+) ([-\d.]+), failures 0", stdout)
    assert m, stdout
    return [float(x) for x in m.groups()]


@pytest.mark.skipif(_wine() is None, reason="Wine is not installed (Debian wine64)")
def test_win64_dlls_run_a_platoon_under_wine_like_the_linux_binaries(tmp_path):
    harness = [FMU_SRC / "common" / "harness" / "cosim_main.c"]
    (tmp_path / "shim").mkdir()
    (tmp_path / "shim" / "dlfcn.h").write_text(DLFCN_SHIM, encoding="utf-8")
    exe_win = compile_library(harness, [tmp_path / "shim"], tmp_path / "cosim_main.exe", 2, executable=True,
                              target=PLATFORMS["win64"].target)
    exe_linux = compile_library(harness, [], tmp_path / "cosim_main", 2, ("-ldl",), executable=True)
    args_win, args_linux = [], []
    for name in ("Leader", "Vehicle", "HumanDriver", "HMController"):
        fmu = build_fmu(name, 2, tmp_path / "fmu", platforms="host,win64")
        zipfile.ZipFile(fmu).extractall(tmp_path / name)
        guid = read_model_description(str(fmu)).guid
        args_win += ["Z:" + str(tmp_path / name / "binaries" / "win64" / f"{name}.dll").replace("/", "\\"), guid]
        args_linux += [str(tmp_path / name / "binaries" / "linux64" / f"{name}.so"), guid]
    env = {**os.environ, "WINEDEBUG": "-all", "WINEPREFIX": str(tmp_path / "wineprefix")}
    win = subprocess.run([_wine(), str(exe_win), "100", *args_win], capture_output=True, text=True, env=env,
                         timeout=300)
    linux = subprocess.run([str(exe_linux), "100", *args_linux], capture_output=True, text=True, timeout=300)
    assert linux.returncode == 0, linux.stderr
    assert win.returncode == 0, win.stdout + win.stderr
    # cosim_main prints 6 decimals [m/s]: the two builds agree to that resolution
    np.testing.assert_allclose(_speeds(win.stdout), _speeds(linux.stdout), rtol=0, atol=1.5e-6)


#: Sysroot of an aarch64 glibc for qemu-user's ``-L`` (Debian ``libc6-arm64-cross``).
AARCH64_SYSROOT = Path(os.environ.get("QEMU_LD_PREFIX", "/usr/aarch64-linux-gnu"))


def _exact_speeds(stdout: str) -> list:
    m = re.search(r"exact speeds (\S+) (\S+) (\S+)", stdout)
    assert m, stdout
    return [float(x) for x in m.groups()]


@pytest.mark.skipif(shutil.which("qemu-aarch64") is None
                    or not (AARCH64_SYSROOT / "lib" / "ld-linux-aarch64.so.1").exists(),
                    reason="qemu-user (qemu-aarch64) or an aarch64 glibc sysroot (libc6-arm64-cross) missing")
def test_aarch64_linux_binaries_run_a_platoon_under_qemu_like_the_linux_ones(tmp_path):
    """The FMI 3 aarch64-linux binaries, driven by the C platoon co-simulation built for aarch64
    (dynamically linked against glibc 2.17, so that it can dlopen them) and run by qemu-user,
    give the speeds of the x86_64-linux FMI 3 binaries and of the linux64 FMI 2 ones (the same
    harness built for FMI 2) to 1e-12 m/s. (Rounding may differ: clang contracts a * b + c into
    fused multiply-adds on aarch64.)"""
    harness = [FMU_SRC / "common" / "harness" / "cosim_main.c"]
    fmi3 = ("-ldl", "-DCOSIM_FMI=3")
    exe_arm = compile_library(harness, [], tmp_path / "cosim3_aarch64", 3, fmi3, executable=True,
                              target=PLATFORMS["aarch64-linux"].target)
    exe3 = compile_library(harness, [], tmp_path / "cosim3", 3, fmi3, executable=True)
    exe2 = compile_library(harness, [], tmp_path / "cosim2", 2, ("-ldl",), executable=True)
    args = {"arm": [], "x86_64": [], "fmi2": []}
    for name in ("Leader", "Vehicle", "HumanDriver", "HMController"):
        for v, platforms in ((3, "host,aarch64-linux"), (2, "host")):
            fmu = build_fmu(name, v, tmp_path / f"fmu{v}", platforms=platforms)
            folder = tmp_path / f"{name}{v}"
            zipfile.ZipFile(fmu).extractall(folder)
            token = read_model_description(str(fmu)).guid
            if v == 3:
                args["arm"] += [str(folder / "binaries" / "aarch64-linux" / f"{name}.so"), token]
                args["x86_64"] += [str(folder / "binaries" / "x86_64-linux" / f"{name}.so"), token]
            else:
                args["fmi2"] += [str(folder / "binaries" / "linux64" / f"{name}.so"), token]
    arm = subprocess.run(["qemu-aarch64", "-L", str(AARCH64_SYSROOT), str(exe_arm), "100", *args["arm"]],
                         capture_output=True, text=True, timeout=300)
    x86 = subprocess.run([str(exe3), "100", *args["x86_64"]], capture_output=True, text=True, timeout=300)
    fmi2 = subprocess.run([str(exe2), "100", *args["fmi2"]], capture_output=True, text=True, timeout=300)
    for run in (arm, x86, fmi2):
        assert run.returncode == 0, run.stdout + run.stderr
    ref = _exact_speeds(fmi2.stdout)
    assert min(ref) > 1.0   # the platoon moves: a comparison of something
    np.testing.assert_allclose(_exact_speeds(x86.stdout), ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(_exact_speeds(arm.stdout), ref, rtol=0, atol=1e-12)
