"""Where the package's non-Python resources are: the C sources of the core and of the FMUs.

Every module that needs ``fmu_src/`` asks :func:`fmu_src_dir`, so that the location is decided in
one place (the source tree of an editable install, or the copy installed as package data).
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["fmu_src_dir", "core_dir"]


def fmu_src_dir() -> Path:
    """The ``fmu_src/`` tree: FMI glue, C core and one folder per FMU model."""
    return Path(__file__).resolve().parents[1] / "fmu_src"


def core_dir() -> Path:
    """``fmu_src/core``: the controller's C core."""
    return fmu_src_dir() / "core"
