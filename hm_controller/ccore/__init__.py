"""The one bridge between Python and the C core (``fmu_src/core``) and the FMUs' C sources.

* :mod:`.build`: the compiler driver and flags of every C build, and the limits read from
  ``hmc_core.h`` (:data:`~.build.MAX_HORIZON`, :data:`~.build.FMU_MAX_HORIZON`);
* :mod:`.params`: the Python schedules and weights as the core's fields, and the FMUs'
  parameter dicts;
* :mod:`.binding`: the ctypes mirror of ``hmc_core.h`` and :class:`~.binding.CController`, the
  ``"c"`` backend of :class:`hm_controller.controller.SharedController`.
"""

from .build import FMU_MAX_HORIZON, MAX_HORIZON, BuildError

__all__ = ["MAX_HORIZON", "FMU_MAX_HORIZON", "BuildError"]
