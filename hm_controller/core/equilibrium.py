"""Equilibrium gaps of the shared controller for a constant authority.

With constant ``alpha_h``, no active constraint and a predecessor at constant speed, a follower
is at rest relative to its predecessor (``dv = 0``) when the fused command ``u_1`` of the
receding-horizon controller is zero. The gap references of the human and the machine differ,
so the equilibrium gap lies between them and depends on ``alpha_h``. Because the
finite-horizon plan at that state need not be zero, a follower's equilibrium also depends on the
plan its predecessor broadcasts: :func:`platoon_equilibrium` chains the computation down the
platoon (docs/simulation_loop.md).

With a simulated driver apart from the machine's belief (its own weights ``W_d``,
docs/conventions.md, section 8.1) the applied command is ``alpha_h u_d + (1 - alpha_h) u_{m,1}``
with ``u_d`` the first command of ``W_d``'s Theorem 1 reaction to the machine plan: the pair
settles where that is zero (``driver_weights``); the reaction delay does not move a steady state.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .controller import ControllerConfig, condensed_cached, shift_plan
from .gmpc import P_AP, P_DV, P_GAP, P_GH, P_GM, P_V
from .human import alpha_sequence, reaction_of
from .params import Weights
from ..validation import ParameterError, check_int_range

__all__ = ["equilibrium_gap", "platoon_equilibrium"]


def equilibrium_gap(cfg: ControllerConfig, alpha_h: float, speed: float, preview=None,
                    driver_weights: Weights | None = None):
    """Gap [m] at which the fused command is zero for ``dv = 0``, and the plan broadcast there.

    Parameters
    ----------
    cfg : ControllerConfig
        Controller configuration (constraints are assumed inactive).
    alpha_h : float
        Constant human share [-].
    speed : float
        Common speed [m/s]: moves the equilibrium of a time-headway machine (its reference
        ``g0 + h v``, docs/conventions.md, section 9); without a headway it does not matter.
    preview : array_like (K-1,) or None
        Predecessor's aligned plan [m/s^2].
    driver_weights : Weights or None
        The true driver's own weights (``None``: the driver is the belief ``cfg.human``).

    Returns
    -------
    gap : float
        Equilibrium gap [m].
    plan : ndarray (K-1,)
        Predicted fused accelerations at that state [m/s^2].
    """
    alpha = alpha_sequence(float(alpha_h), cfg.horizon)
    cond = condensed_cached(cfg, alpha)
    n = cond.n
    p = np.zeros(P_AP + n)
    p[P_V] = speed
    p[P_GH] = cfg.human.gap_ref
    p[P_GM] = cfg.machine.gap_ref
    if preview is not None:
        p[P_AP:] = preview
    # fused u_1 = (Uf_U G + Uf_p)[0] @ p, linear in the gap entry of p
    G = cond.gain
    const = 0.0
    if driver_weights is None:
        row = cond.Uf_U[0] @ G + cond.Uf_p[0]
    else:
        # u_d = K_d x_1 + L_d U_m + g_d ell_d (Eq. (18)) with U_m = G p and x_1 = p[[P_DV, P_GAP]]
        rx = reaction_of(cfg.model, alpha, driver_weights)
        row_d = rx.L[0] @ G
        row_d[[P_DV, P_GAP]] += rx.K_h[0]
        row = alpha[0] * row_d + (1.0 - alpha[0]) * G[0]
        const = alpha[0] * driver_weights.gap_ref * rx.ell[0]
    slope = row[P_GAP]
    if abs(slope) < 1e-14:
        raise ParameterError(f"no equilibrium gap: the fused command does not depend on the gap "
                             f"(alpha_h={alpha_h}, human.q_g={cfg.human.q_g}, machine.q_g={cfg.machine.q_g})")
    p[P_GAP] = 0.0
    p[P_GAP] = -(row @ p + const) / slope
    return float(p[P_GAP]), cond.fused(G @ p, p)


def platoon_equilibrium(cfg: ControllerConfig, alpha_h: float, speed: float, n_cav: int,
                        v2v_delay: int = 1, driver_weights=None, beliefs=None):
    """Equilibrium gaps [m] of ``n_cav`` CAVs behind a leader that broadcasts nothing.

    Parameters
    ----------
    v2v_delay : int
        Age [steps] of the predecessor's plan when it is used (>= 1).
    driver_weights : Weights, sequence of (Weights or None), or None
        The true drivers' own weights (:func:`equilibrium_gap`): one for all CAVs, or one per
        CAV.
    beliefs : sequence of Weights, optional
        Per CAV, the controller's ``human`` weights if they differ from ``cfg.human`` (a belief
        adapted by identification, docs/identification.md).

    Returns
    -------
    gaps : ndarray (n_cav,)
        Equilibrium gap of each CAV [m].
    plans : list of ndarray
        The plan each CAV broadcasts at equilibrium [m/s^2].
    """
    n_cav = check_int_range("n_cav", n_cav, 0)
    d = check_int_range("v2v_delay", v2v_delay, 0)
    gaps, plans = [], []
    preview = None
    per_cav = isinstance(driver_weights, (list, tuple))
    for i in range(n_cav):
        cfg_i = cfg if beliefs is None else replace(cfg, human=beliefs[i])
        g, plan = equilibrium_gap(cfg_i, alpha_h, speed, preview, driver_weights[i] if per_cav else driver_weights)
        gaps.append(g)
        plans.append(plan)
        preview = shift_plan(plan, d, cfg.horizon - 1)
    return np.array(gaps), plans
