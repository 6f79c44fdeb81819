"""Heavy checks, reduced for CI: ASan/UBSan fuzzing of every model and valgrind on a C co-simulation.

Full size (docs/fmu.md, "Checks"): ``run_fuzz(model, seed, 50000)`` per model and
``run_valgrind(300)``; here 4000 operations per model and 60 steps.
"""

from __future__ import annotations

import shutil
import subprocess

import pytest

from hm_controller.fmu.build import MODELS
from hm_controller.fmu.checks import run_fuzz, run_valgrind


def _asan_works() -> bool:
    import tempfile
    from pathlib import Path
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "t.c"
        src.write_text("int main(void) { return 0; }\n")
        proc = subprocess.run(["gcc", "-fsanitize=address,undefined", str(src), "-o", str(Path(tmp) / "t")],
                              capture_output=True)
        return proc.returncode == 0


@pytest.mark.skipif(shutil.which("gcc") is None or not _asan_works(), reason="gcc with ASan/UBSan not available")
@pytest.mark.parametrize("model", list(MODELS))
def test_fuzz_with_sanitizers_finds_nothing(model):
    res = run_fuzz(model, seed=2026, operations=4000)
    assert res.clean, res.stderr[-4000:]
    assert "successful steps" in res.summary
    steps = int(res.summary.split("(")[1].split()[0])
    assert steps > 20, res.summary  # the fuzzer reached the step function


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind not installed")
def test_cosimulation_under_valgrind_is_clean():
    res = run_valgrind(steps=60)
    assert res.errors == 0, res.log[-4000:]
    assert res.definitely_lost == 0, res.log[-4000:]
    assert res.returncode == 0, res.summary + res.log[-2000:]
    assert "failures 0" in res.summary
