"""The one compiler driver of the C sources (``fmu_src/``) and the limits read from the C header.

Everything that compiles C goes through :func:`compile_c`: the ctypes library of the core
(:func:`build_core_library`), the FMUs (:mod:`hm_controller.fmu.build`), the sanitizer and
valgrind harnesses (:mod:`hm_controller.fmu.checks`, :func:`build_core_program`) and the
benchmarks. The core's stand-alone programs (``bench_core.c``, ``fuzz_core.c``) live apart from
its library sources, in ``fmu_src/tools/`` (:func:`tools_dir`). The flags are the project's C standard, :data:`CFLAGS`
(``-std=c99 -Wall -Wextra -Werror -O2 -fPIC``); the FMUs' sources add :data:`FMU_FLAGS` and their
shared libraries :data:`FMU_LIB_FLAGS`. The host compiler is ``$CC`` or gcc; a ``target`` triple
cross-compiles with ``zig cc`` (PyPI ``ziglang``, :func:`zig_command`) for the FMUs' other
platforms (:data:`hm_controller.fmu.build.PLATFORMS`).

The limits are defined once, in ``fmu_src/core/hmc_core.h``, and parsed from there
(:func:`header_macros`): :data:`MAX_HORIZON` (``HMC_MAX_HORIZON``, the ctypes library) and
:data:`FMU_MAX_HORIZON` (``HMC_FMU_MAX_HORIZON``, the FMUs, whose ``modelDescription.xml`` arrays
hold ``FMU_MAX_HORIZON - 1`` values). Every build passes its value as ``-DHMC_MAX_HORIZON=...``
(:func:`horizon_define`), so that all translation units agree whatever the headers' fallbacks.

Where the sources are: :func:`hm_controller.resources.core_dir`,
:func:`~hm_controller.resources.fmu_src_dir` and :func:`tools_dir`.
"""

from __future__ import annotations

import hashlib
import importlib.util
import logging
import os
import re
import shutil
import subprocess
import sys
import tempfile
from functools import lru_cache
from pathlib import Path

from ..resources import core_dir, fmu_src_dir

__all__ = ["BuildError", "CFLAGS", "ZIG_FLAGS", "FMU_FLAGS", "FMU_LIB_FLAGS", "SANITIZE_FLAGS", "CORE_SOURCES",
           "CORE_HEADERS", "CORE_PROGRAMS", "MAX_HORIZON", "FMU_MAX_HORIZON", "header_macros", "horizon_define",
           "compiler", "zig_available", "zig_command", "compile_c", "cache_dir", "build_core_library", "tools_dir",
           "build_core_program"]

log = logging.getLogger(__name__)

#: Compiler flags of every build: the project's C standard.
CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", "-fPIC")
#: Added for every build of the FMUs' sources (the FMI glue and harnesses use POSIX functions).
FMU_FLAGS = ("-D_POSIX_C_SOURCE=200809L",)
#: Added for the FMUs' shared libraries: only the ``fmi2``/``fmi3`` entry points are exported.
FMU_LIB_FLAGS = ("-fvisibility=hidden",)
#: Added for the sanitizer builds of the fuzz drivers (any report aborts the run).
SANITIZE_FLAGS = ("-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer", "-g",
                  "-O1")

#: The core's library sources in ``fmu_src/core/`` (every build of the core compiles exactly these).
CORE_SOURCES = ("hmc_core.c", "hmc_qp.c", "hmc_schedule.c")
CORE_HEADERS = ("hmc_core.h", "hmc_error.h", "hmc_qp.h", "hmc_schedule.h", "hmc_internal.h")
#: The core's stand-alone programs in ``fmu_src/tools/`` (:func:`tools_dir`), each with its own
#: ``main()``: the timing of ``hmc_step`` and the sanitizer / valgrind fuzz driver.
CORE_PROGRAMS = ("bench_core.c", "fuzz_core.c")

_DEFINE = re.compile(r"^\s*#\s*define\s+(HMC_\w+)\s+\(?\s*(-?\d+)\s*\)?\s*(?:/\*.*)?$")
_INCLUDE = re.compile(r'^\s*#\s*include\s+"(hmc_\w+\.h)"')


class BuildError(RuntimeError):
    """The C compiler is missing or failed (the message holds its command and output)."""


@lru_cache(maxsize=None)
def header_macros(header: str = "hmc_core.h") -> dict:
    """The integer macros ``#define HMC_<NAME> <int>`` of a header of the core and of the core's
    headers it includes (``#include "hmc_*.h"``, read where the preprocessor reads them).

    Parameters
    ----------
    header : str
        File name in :func:`hm_controller.resources.core_dir`.

    Returns
    -------
    dict
        Macro name -> value (the first definition of each name, e.g. the default of an
        ``#ifndef`` block).
    """
    out: dict = {}
    _read_macros(header, out, set())
    return out


def _read_macros(header: str, out: dict, seen: set) -> None:
    if header in seen:  # include guard
        return
    seen.add(header)
    for line in (core_dir() / header).read_text(encoding="utf-8").splitlines():
        inc = _INCLUDE.match(line)
        if inc:
            _read_macros(inc.group(1), out, seen)
            continue
        m = _DEFINE.match(line)
        if m:
            out.setdefault(m.group(1), int(m.group(2)))


#: Largest horizon ``K`` of the ctypes library (``HMC_MAX_HORIZON`` of ``hmc_core.h``).
MAX_HORIZON: int = header_macros()["HMC_MAX_HORIZON"]
#: Largest horizon ``K`` of the FMUs (``HMC_FMU_MAX_HORIZON`` of ``hmc_core.h``).
FMU_MAX_HORIZON: int = header_macros()["HMC_FMU_MAX_HORIZON"]


def horizon_define(max_horizon: int = MAX_HORIZON) -> str:
    """The ``-DHMC_MAX_HORIZON=<n>`` flag of a build (identical for every translation unit)."""
    return f"-DHMC_MAX_HORIZON={int(max_horizon)}"


def compiler() -> str:
    """Path of the C compiler (``$CC`` or ``gcc``); :class:`BuildError` if there is none."""
    cc = os.environ.get("CC", "gcc")
    path = shutil.which(cc)
    if path is None:
        raise BuildError(f"C compiler {cc!r} not found (set CC or install gcc)")
    return path


def zig_available() -> bool:
    """True if ``zig cc`` can be run (the PyPI package ``ziglang`` is installed)."""
    return importlib.util.find_spec("ziglang") is not None


def zig_command(target: str) -> list:
    """The ``zig cc -target <target>`` command of a cross build (PyPI package ``ziglang``).

    Parameters
    ----------
    target : str
        Zig target triple, e.g. ``x86_64-linux-gnu.2.17`` (glibc 2.17), ``x86_64-windows-gnu``,
        ``aarch64-macos``.

    Raises
    ------
    BuildError
        If ``ziglang`` is not installed.
    """
    if not zig_available():
        raise BuildError(f"cross compilation for {target} needs zig: pip install ziglang")
    return [sys.executable, "-m", "ziglang", "cc", "-target", target]


#: Flags of every ``zig cc`` build, before the caller's: no debug information. zig cc emits DWARF by
#: default, with the build directory and zig's own install path in it, so that two builds of the
#: same sources in two directories would differ.
ZIG_FLAGS = ("-g0",)


def compile_c(sources, output: Path, *, includes=(), flags=(), shared: bool = True, libs=("m",),
              target: str | None = None, cwd: Path | None = None) -> Path:
    """Compile ``sources`` with :data:`CFLAGS` into a shared library (or an executable).

    Parameters
    ----------
    sources : iterable of path-like
        C files.
    output : Path
        Library or executable to write (its directory is created).
    includes : iterable of path-like
        Include directories.
    flags : iterable of str
        More flags after :data:`CFLAGS` (defines, sanitizers, ``-O1``: later flags win).
    shared : bool
        Link with ``-shared`` (else an executable).
    libs : iterable of str
        Libraries to link (``-l``), after the sources.
    target : str or None
        None: the host compiler (:func:`compiler`). Else a zig target triple (:func:`zig_command`):
        the same flags, without ``-fPIC`` for Windows (PE code is position independent), after
        :data:`ZIG_FLAGS`.
    cwd : Path or None
        Directory to compile in (relative ``sources`` and includes are relative to it); None: the
        current directory. ``output`` may be relative to it too.

    Raises
    ------
    BuildError
        If there is no compiler or the compilation fails.
    """
    output = Path(output)
    if target is None:
        cmd = [compiler(), *CFLAGS]
    else:
        cmd = [*zig_command(target), *(f for f in CFLAGS if not (f == "-fPIC" and "windows" in target)), *ZIG_FLAGS]
    cmd += [*flags, *(["-shared"] if shared else [])]
    cmd += [f"-I{p}" for p in includes] + [str(s) for s in sources]
    cmd += ["-o", str(output)] + [f"-l{lib}" for lib in libs]
    (Path(cwd) / output if cwd is not None else output).parent.mkdir(parents=True, exist_ok=True)
    log.debug("compiling: %s", " ".join(cmd))
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd)
    if proc.returncode != 0:
        raise BuildError(f"compilation of {output.name} failed:\n{' '.join(cmd)}\n{proc.stderr}")
    return output


def cache_dir() -> Path:
    """Cache of the compiled core: ``$HMCACC_CACHE_DIR`` or ``~/.cache/hmcacc``."""
    env = os.environ.get("HMCACC_CACHE_DIR")
    return Path(env) if env else Path.home() / ".cache" / "hmcacc"


def _source_hash(flags) -> str:
    h = hashlib.sha256()
    src = core_dir()
    for name in CORE_SOURCES + CORE_HEADERS:
        h.update(name.encode())
        h.update((src / name).read_bytes())
    h.update(" ".join((*CFLAGS, *flags)).encode())
    return h.hexdigest()[:16]


def build_core_library(extra_flags=(), force: bool = False) -> Path:
    """Compile the core into the cache as ``libhmc_core-<hash>.so`` and return its path.

    The name hashes the sources, headers and flags, so an unchanged tree reuses the build; the
    library is written to a temporary file and renamed (atomic: concurrent builders never see a
    partial file).

    Parameters
    ----------
    extra_flags : sequence of str
        More compiler flags (e.g. ``-fsanitize=address``); they enter the hash.
    force : bool
        Rebuild even if the library exists.
    """
    flags = (horizon_define(MAX_HORIZON), *extra_flags)
    out_dir = cache_dir()
    out = out_dir / f"libhmc_core-{_source_hash(flags)}.so"
    if out.exists() and not force:
        return out
    out_dir.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=out.stem + ".", suffix=".tmp", dir=out_dir)
    os.close(fd)
    try:
        compile_c([core_dir() / s for s in CORE_SOURCES], Path(tmp), flags=flags)
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    log.info("built %s", out)
    return out


def tools_dir() -> Path:
    """``fmu_src/tools``: the core's stand-alone programs (:data:`CORE_PROGRAMS`), beside, not
    inside, its library sources."""
    return fmu_src_dir() / "tools"


def build_core_program(main: str, output: Path, extra_flags=()) -> Path:
    """Compile one of the core's stand-alone programs (:data:`CORE_PROGRAMS`) with the core.

    Parameters
    ----------
    main : str
        File name in :func:`tools_dir` holding ``main()`` (``fuzz_core.c``, ``bench_core.c``).
    output : Path
        Executable to write.
    extra_flags : sequence of str
        More flags (sanitizers, ``-g``, ``-O1``).
    """
    if main not in CORE_PROGRAMS:
        raise BuildError(f"main must be one of {', '.join(CORE_PROGRAMS)}, got {main!r}")
    src = core_dir()
    return compile_c([tools_dir() / main, *(src / s for s in CORE_SOURCES)], output, includes=[src],
                     flags=(horizon_define(MAX_HORIZON), *extra_flags), shared=False)
