"""The one bridge between Python and the C core (``fmu_src/core``) and the FMUs' C sources.

* :mod:`.build`: the compiler driver and flags of every C build, and the limits read from
  ``hmc_core.h`` (:data:`~.build.MAX_HORIZON`, :data:`~.build.FMU_MAX_HORIZON`);
* :mod:`.params`: the Python schedules and weights as the core's fields, and the FMUs'
  parameter dicts;
* :mod:`.binding`: the ctypes mirror of ``hmc_core.h`` and :class:`~.binding.CController`, the
  ``"c"`` backend of :class:`hm_controller.core.controller.SharedController`.
"""

from ..core.controller import Backend, register_backend
from ..validation import ParameterError
from .build import FMU_MAX_HORIZON, MAX_HORIZON, BuildError

__all__ = ["MAX_HORIZON", "FMU_MAX_HORIZON", "BuildError"]


def _unavailable():
    from .binding import core_unavailable
    return core_unavailable()


def _create(config):
    if config.horizon > MAX_HORIZON:
        raise ParameterError(f"horizon must be at most {MAX_HORIZON} for backend 'c' "
                             f"(HMC_MAX_HORIZON of fmu_src/core/hmc_core.h), got {config.horizon}")
    from .binding import CController
    return CController(config)


register_backend(Backend("c", _unavailable, _create))
