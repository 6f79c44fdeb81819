"""Heavy checks of the C sources: a sanitizer fuzz run and a co-simulation under valgrind.

* :func:`run_fuzz` compiles ``fmu_src/common/harness/fuzz.c`` with one model, ``hm_fmu.c`` and
  both API files, with :data:`hm_controller.ccore.build.SANITIZE_FLAGS`
  (``-fsanitize=address,undefined -fno-sanitize-recover=all``), and drives it
  with random call sequences and values (NaN, inf, out-of-range, wrong value references and
  counts, wrong communication points, corrupted serialised states, reset, terminate). Any
  sanitizer report aborts the process.
* :func:`run_valgrind` compiles ``cosim_main.c`` (a stand-alone C master that ``dlopen``\\ s the
  FMI 2.0 binaries of the built FMUs) and runs a small platoon under
  ``valgrind --leak-check=full``; it returns valgrind's error count and the bytes definitely lost.
"""

from __future__ import annotations

import logging
import re
import shutil
import subprocess
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

from fmpy import read_model_description

from ..ccore.build import SANITIZE_FLAGS
from .build import FMU_SRC, MODELS, compile_library, default_build_dir, ensure_built, stage_sources

__all__ = ["FuzzResult", "ValgrindResult", "build_fuzzer", "run_fuzz", "run_valgrind"]

log = logging.getLogger(__name__)

HARNESS = FMU_SRC / "common" / "harness"


@dataclass(frozen=True)
class FuzzResult:
    """Outcome of one fuzz run: exit code, the harness's summary line, stderr (sanitizer report)."""

    model: str
    returncode: int
    summary: str
    stderr: str

    @property
    def clean(self) -> bool:
        """No sanitizer report and a normal exit."""
        return self.returncode == 0 and "runtime error" not in self.stderr and "ERROR: AddressSanitizer" not in self.stderr


@dataclass(frozen=True)
class ValgrindResult:
    """Outcome of the valgrind run."""

    returncode: int
    errors: int
    definitely_lost: int
    summary: str
    log: str


def build_fuzzer(model: str, out_dir: Path | None = None) -> Path:
    """Compile the sanitizer fuzz binary of ``model`` (both FMI versions in one binary) from the
    sources an FMU of it holds (:func:`~hm_controller.fmu.build.stage_sources`, beside the binary)."""
    if model not in MODELS:
        raise ValueError(f"model must be one of {', '.join(MODELS)}, got {model!r}")
    out = (Path(out_dir) if out_dir else default_build_dir() / "checks") / f"fuzz_{model}"
    st = stage_sources(model, 2, out.parent / f"fuzz_{model}.sources")
    srcs = [st.directory / s for s in st.sources if s != "fmi2Functions.c"]
    srcs += [FMU_SRC / "common" / "fmi2Functions.c", FMU_SRC / "common" / "fmi3Functions.c", HARNESS / "fuzz.c"]
    return compile_library(srcs, [st.directory], out, 3, (*st.defines, *SANITIZE_FLAGS), executable=True)


def run_fuzz(model: str, seed: int = 1, operations: int = 3000, out_dir: Path | None = None) -> FuzzResult:
    """Build and run the fuzzer of ``model`` for about ``operations`` random calls."""
    exe = build_fuzzer(model, out_dir)
    env = {"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0", "UBSAN_OPTIONS": "print_stacktrace=1"}
    proc = subprocess.run([str(exe), str(seed), str(operations)], capture_output=True, text=True, env=env,
                          timeout=600)
    return FuzzResult(model, proc.returncode, proc.stdout.strip(), proc.stderr)


def run_valgrind(steps: int = 100, out_dir: Path | None = None) -> ValgrindResult:
    """Run the C platoon co-simulation (FMI 2 binaries) under valgrind's memcheck."""
    if shutil.which("valgrind") is None:
        raise FileNotFoundError("valgrind is not installed")
    out = Path(out_dir) if out_dir else default_build_dir() / "checks"
    exe = compile_library([HARNESS / "cosim_main.c"], [], out / "cosim_main", 2, ("-g", "-O1", "-ldl"),
                          executable=True)
    args = []
    with tempfile.TemporaryDirectory(prefix="hmc_vg_") as tmp:
        for name in ("Leader", "Vehicle", "HumanDriver", "HMController"):
            fmu = ensure_built(name, 2)
            zipfile.ZipFile(fmu).extractall(Path(tmp) / name)
            args += [str(Path(tmp) / name / "binaries" / "linux64" / f"{name}.so"),
                     read_model_description(str(fmu)).guid]
        proc = subprocess.run(["valgrind", "--leak-check=full", "--error-exitcode=99", str(exe), str(steps), *args],
                              capture_output=True, text=True, timeout=900)
    text = proc.stderr
    m = re.search(r"ERROR SUMMARY: (\d+) errors", text)
    errors = int(m.group(1)) if m else -1
    m = re.search(r"definitely lost: ([\d,]+) bytes", text)
    lost = int(m.group(1).replace(",", "")) if m else 0
    return ValgrindResult(proc.returncode, errors, lost, proc.stdout.strip(), text)
