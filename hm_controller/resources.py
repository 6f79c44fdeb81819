"""Where the package's non-Python resources are: the C sources of the core and of the FMUs.

Every module that needs ``fmu_src/`` asks :func:`fmu_src_dir`, so that the location is decided in
one place. A wheel installs the repository's ``fmu_src/`` as package data, as ``fmu_src/`` inside
the ``hm_controller`` package (pyproject.toml maps ``hm_controller.fmu_src`` to it); an editable
install or a checkout on ``sys.path`` has no such copy and uses the repository's folder beside the
package.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

__all__ = ["fmu_src_dir", "core_dir"]


def fmu_src_dir() -> Path:
    """The ``fmu_src/`` tree: FMI glue, C core and one folder per FMU model.

    Returns
    -------
    Path
        ``hm_controller/fmu_src`` of an installed wheel if it exists, else ``fmu_src/`` of the
        source tree that holds the package (editable install or checkout).
    """
    package = Path(str(files(__package__))).resolve()   # a real directory: gcc needs file paths
    installed = package / "fmu_src"
    if installed.is_dir():
        return installed
    return package.parent / "fmu_src"


def core_dir() -> Path:
    """``fmu_src/core``: the controller's C core."""
    return fmu_src_dir() / "core"
