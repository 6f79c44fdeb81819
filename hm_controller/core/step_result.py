"""What one step of the shared controller returns (:class:`StepResult`), whatever its backend.

Kept apart from :mod:`hm_controller.core.controller` so that the backends (the Python modules and the
C core's binding, :mod:`hm_controller.ccore.binding`) build it without importing the controller
that chooses between them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["StepResult"]


@dataclass(frozen=True)
class StepResult:
    """Output of one controller step.

    Attributes
    ----------
    u_m : float
        Machine command ``u_{m,1}`` [m/s^2].
    u_h_pred : float
        Predicted human reaction ``u_{h,1}`` (Theorem 1) [m/s^2].
    u_driver : float
        Driver's command used in the fusion [m/s^2].
    u : float
        Fused command ``alpha_h u_driver + alpha_m u_m`` (Eq. (6)) [m/s^2].
    alpha_h : float
        Human share at this step [-].
    plan : ndarray (K-1,)
        Plan to broadcast: predicted fused accelerations [m/s^2].
    machine_plan, human_plan : ndarray (K-1,)
        Predicted ``U_m`` and ``U_h`` [m/s^2].
    states : ndarray (K, 2)
        Predicted ``[dv, g]`` [m/s, m].
    status : str
        QP status (``optimal``, ``unenforceable``, ``softened``, ``fallback``; their meaning is in
        :mod:`hm_controller.core.qp` and docs/controller.md).
    active, violated : tuple of str
        Active / violated constraint names.
    """

    u_m: float
    u_h_pred: float
    u_driver: float
    u: float
    alpha_h: float
    plan: np.ndarray
    machine_plan: np.ndarray
    human_plan: np.ndarray
    states: np.ndarray
    status: str
    active: tuple
    violated: tuple
    alphas: np.ndarray = field(repr=False, default=None)
