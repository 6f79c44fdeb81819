"""Reproducible FMU archives and the macOS binaries' deployment targets and install names.

Invariants checked on every platform that zig builds, for ``HMController`` (the largest model,
with the C core) in FMI 3 and ``Vehicle`` in FMI 2 (its three folders): two builds of the same sources into two output directories give
byte-identical archives, every member with the one fixed timestamp; no binary holds a path of the
build (the staging directory, the source tree, the output directory); the macOS dylibs declare the
deployment target 10.13 (x86_64) or 11.0 (arm64), not zig's default (its newest macOS), and the
install name ``@rpath/<model>.dylib``, not the temporary path they were linked to. The Mach-O
header and load commands are read here with ``struct`` (GNU binutils cannot read Mach-O).
"""

from __future__ import annotations

import hashlib
import struct
import zipfile

import pytest

pytest.importorskip("ziglang", reason="cross builds need zig (pip install ziglang)")

from hm_controller.fmu.build import FMU_SRC, PLATFORMS, ZIP_TIME, build_fmu  # noqa: E402

#: The model built for each FMI version.
MODEL = {3: "HMController", 2: "Vehicle"}

MH_MAGIC_64 = 0xFEEDFACF
MH_DYLIB = 6
CPU_TYPE = {"x86_64": 0x01000007, "arm64": 0x0100000C}
LC_ID_DYLIB = 0x0D
LC_VERSION_MIN_MACOSX = 0x24
LC_BUILD_VERSION = 0x32
PLATFORM_MACOS = 1
#: The deployment target of each macOS folder: the first arm64 release for arm64.
MIN_MACOS = {"darwin64": (10, 13, 0), "x86_64-darwin": (10, 13, 0), "aarch64-darwin": (11, 0, 0)}
ARCH = {"darwin64": "x86_64", "x86_64-darwin": "x86_64", "aarch64-darwin": "arm64"}


def macho_load_commands(data: bytes):
    """``(cputype, filetype, [(cmd, bytes of the command)])`` of a 64-bit little-endian Mach-O."""
    magic, cputype, _sub, filetype, ncmds, _size, _flags, _reserved = struct.unpack_from("<IiiIIIII", data, 0)
    assert magic == MH_MAGIC_64, f"not a 64-bit Mach-O: magic {magic:#x}"
    cmds, off = [], 32
    for _ in range(ncmds):
        cmd, size = struct.unpack_from("<II", data, off)
        cmds.append((cmd, data[off:off + size]))
        off += size
    return cputype, filetype, cmds


def _version(v: int) -> tuple:
    """``X.Y.Z`` of a Mach-O version ``xxxx.yy.zz`` (nibbles)."""
    return v >> 16, (v >> 8) & 0xFF, v & 0xFF


def macos_min_version(cmds) -> tuple:
    """The deployment target: ``LC_BUILD_VERSION``'s ``minos`` (macOS), or ``LC_VERSION_MIN_MACOSX``."""
    for cmd, body in cmds:
        if cmd == LC_BUILD_VERSION:
            _c, _s, platform, minos, _sdk, _ntools = struct.unpack_from("<IIIIII", body, 0)
            assert platform == PLATFORM_MACOS, platform
            return _version(minos)
        if cmd == LC_VERSION_MIN_MACOSX:
            return _version(struct.unpack_from("<IIII", body, 0)[2])
    raise AssertionError("no LC_BUILD_VERSION or LC_VERSION_MIN_MACOSX load command")


def install_name(cmds) -> str:
    """The ``LC_ID_DYLIB`` name of a dylib."""
    for cmd, body in cmds:
        if cmd == LC_ID_DYLIB:
            offset = struct.unpack_from("<I", body, 8)[0]
            return body[offset:].split(b"\0", 1)[0].decode()
    raise AssertionError("no LC_ID_DYLIB load command")


@pytest.fixture(scope="module")
def builds(tmp_path_factory):
    """``{version: (first archive, second archive)}``: every platform, two output directories."""
    out = {}
    for version in (2, 3):
        out[version] = tuple(build_fmu(MODEL[version], version, tmp_path_factory.mktemp(f"build{k}"),
                                       platforms="all") for k in (1, 2))
    return out


@pytest.mark.parametrize("version", (2, 3))
def test_two_builds_give_byte_identical_archives(builds, version):
    first, second = builds[version]
    a, b = first.read_bytes(), second.read_bytes()
    assert hashlib.sha256(a).hexdigest() == hashlib.sha256(b).hexdigest()
    with zipfile.ZipFile(first) as zf:
        infos = zf.infolist()
        folders = {i.filename.split("/")[1] for i in infos if i.filename.startswith("binaries/")}
    assert folders == {getattr(p, f"fmi{version}") for p in PLATFORMS.values()} - {None}
    assert {i.date_time for i in infos} == {ZIP_TIME}
    assert "sources/start_values.c" in {i.filename for i in infos}


@pytest.mark.parametrize("version", (2, 3))
def test_no_path_of_the_build_in_a_binary(builds, version):
    first, _ = builds[version]
    needles = [b"hmc_" + MODEL[version].encode(), str(FMU_SRC).encode(), str(first.parent.parent).encode(), b"/tmp/"]
    with zipfile.ZipFile(first) as zf:
        for name in (n for n in zf.namelist() if n.startswith("binaries/")):
            data = zf.read(name)
            for needle in needles:
                assert needle not in data, (name, needle)


@pytest.mark.parametrize("version", (2, 3))
def test_macos_dylibs_target_10_13_and_11_0_and_install_at_rpath(builds, version):
    first, _ = builds[version]
    seen = set()
    with zipfile.ZipFile(first) as zf:
        for name in zf.namelist():
            folder = name.split("/")[1] if name.startswith("binaries/") else None
            if folder not in MIN_MACOS:
                continue
            cputype, filetype, cmds = macho_load_commands(zf.read(name))
            assert cputype == CPU_TYPE[ARCH[folder]] and filetype == MH_DYLIB, name
            assert macos_min_version(cmds) == MIN_MACOS[folder], name
            assert install_name(cmds) == f"@rpath/{MODEL[version]}.dylib", name
            seen.add(folder)
    assert seen == ({"darwin64"} if version == 2 else {"x86_64-darwin", "aarch64-darwin"})
