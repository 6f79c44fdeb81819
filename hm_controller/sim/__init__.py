"""The platoon and its one loop (docs/simulation_loop.md), apart from how the agents are computed.

Modules: :mod:`.loop` (the one platoon loop and the engine contract), :mod:`.spec` (the
platoon), :mod:`.vehicles` (longitudinal dynamics), :mod:`.drivers` (MPC human, IDM, recorded),
:mod:`.leader` (speed profiles), :mod:`.measures` (measures of effectiveness) and :mod:`.output`
(the trajectory CSV and JSON texts). The engines that compute the agents are
:mod:`hm_controller.sim.engines`; the studies built on the loop, :mod:`hm_controller.studies`.
"""

from .loop import Collision, Engine, SimResult, run_platoon
from .spec import PlatoonSpec, initial_conditions

__all__ = ["Collision", "Engine", "PlatoonSpec", "SimResult", "initial_conditions", "run_platoon"]
