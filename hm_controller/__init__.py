"""hmcacc: human-machine shared control for the takeover of CACC (Wang, Li, Eichberger, Hu).

Public API: the pair model (Eq. (12)), the human reaction function (Theorem 1), the machine's
game-based MPC (Theorem 2, condensed and constrained), authority schedules and the
:class:`SharedController` step API. Conventions: ``docs/conventions.md``.
"""

from .core.controller import ControllerConfig, SharedController, StepResult, shift_plan, solve_gmpc
from .core.dynamics import PairModel
from .core.gmpc import CondensedGMPC, param_vector
from .core.human import HumanReaction, human_reaction
from .core.params import Constraints, Weights
from .core.qp import ConstrainedGMPC, QPResult
from .core.reference import theorem2_kkt
from .core.schedules import (AuthoritySchedule, ConstantAuthority, DirectTakeover, GapAwareAuthority,
                        LinearGradient, make_schedule)
from .validation import ParameterError
from . import ccore  # noqa: F401  (registers the C backend of SharedController)

__all__ = ["ControllerConfig", "SharedController", "StepResult", "shift_plan", "solve_gmpc",
           "PairModel", "CondensedGMPC", "param_vector", "theorem2_kkt", "HumanReaction",
           "human_reaction", "Constraints", "Weights", "ConstrainedGMPC", "QPResult",
           "AuthoritySchedule", "ConstantAuthority", "DirectTakeover", "GapAwareAuthority",
           "LinearGradient", "make_schedule", "ParameterError"]

__version__ = "0.1.0"
