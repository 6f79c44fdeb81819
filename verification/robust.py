"""The robust ``alpha*``: the largest authority string stable for every driver of a box around the
machine's belief, SAMPLED (driver corners and a frequency grid), with the worst driver as witness.

The true driver (docs/conventions.md, section 8.1) has weights ``q_v``, ``q_g`` of the belief times
multipliers and a reaction delay of its own; it commands the first element of its own Theorem 1
reaction to the machine's plan. Its follower is the midpoint of the ball chain
(:func:`verification.proofs.balls.ball_lti` with the driver's multipliers), a floating-point
``(A, B, C, D)`` (:func:`driver_lti`). For each ``alpha_h`` the corners of the box are evaluated
independently (a mapper may distribute them): ``rho(G(exp(j theta0)))`` at the Case 2 frequency
and the sampled band supremum of :func:`verification.bounds.band_sup`. ``alpha*`` is the first
failing ``alpha`` of a scan refined by bisection. This is a sampled result, not a proof: the
proofs for every ``alpha_h`` of an interval are in :mod:`verification.proofs`.

The gap reference (``gap_ref`` +- 20 % in the box) enters only the affine part of the law, not
``A, B, C, D``, so it cannot change the result.
"""

from __future__ import annotations

import math
import time

import numpy as np

from hm_controller.core.controller import ControllerConfig

from .bounds import band_sup
from .frequency import response_at
from .lti import FollowerLTI, LoopParams
from .proofs.balls import ball_lti
from .proofs.intervals import arb

__all__ = ["DRIVER_BOX", "driver_lti", "alpha_star_robust"]

#: The box of true drivers around the belief: reaction delay [s] and multipliers of the belief's
#: ``q_v`` and ``q_g`` (``r`` fixed, so these are ``q_v/r`` and ``q_g/r``) [-]. The gap reference
#: (``gap_ref`` +- 20 %) enters only the affine part of the law, not ``A, B, C, D``.
DRIVER_BOX = {"reaction_delay_s": (0.5, 1.0), "q_v_scale": (0.5, 2.0), "q_g_scale": (0.5, 2.0),
              "gap_ref_scale": (0.8, 1.2)}


def driver_lti(config: ControllerConfig, alpha_h: float, loop: LoopParams, q_v_scale: float = 1.0,
               q_g_scale: float = 1.0):
    """Float follower (midpoints of :func:`verification.proofs.balls.ball_lti`) with a true driver
    apart from the belief.

    The driver commands the first element of its own Theorem 1 reaction (weights ``q_v``, ``q_g``
    of the belief times the scales) to the machine's plan (docs/conventions.md, section 8.1).
    Returns a :class:`verification.lti.FollowerLTI` without monitor outputs (zeros).
    """
    b = ball_lti(config, alpha_h, loop, (arb(q_v_scale), arb(q_g_scale)))
    A, B, C, D = b.midpoints()
    ns, nw = A.shape[0], B.shape[1]
    return FollowerLTI(config=config, alpha_h=float(alpha_h), loop=loop, A=A, B=B, C=C, D=D,
                       e_x=np.zeros(ns), e_y=np.zeros(nw), Cm=np.zeros((6, ns)), Dm=np.zeros((6, nw)),
                       e_m=np.zeros(6), speed_index=b.speed_index)


def _corner_value(args):
    """Map function: ``(rho at theta0, sampled sup rho over the band, theta of the sup)`` of one driver."""
    config, loop, alpha_h, delay, sv, sg, theta0 = args
    sys = driver_lti(config, alpha_h, LoopParams(delay, loop.v2v_delay, loop.tau_a), sv, sg)
    r0 = float(np.max(np.abs(np.linalg.eigvals(response_at(sys, [theta0])[0]))))
    sup, where = band_sup(sys)
    return r0, sup, where


def alpha_star_robust(config: ControllerConfig, loop: LoopParams, theta0: float, box: dict | None = None,
                      scan_step: float = 0.05, tol: float = 5e-3, mapper=map) -> dict:
    """Largest ``alpha_h`` with every corner driver of ``box`` string stable (SAMPLED, a witness).

    Drivers: every reaction delay of the box in whole steps and the corners of the ``q_v``,
    ``q_g`` multipliers; for each ``alpha`` the corners are independent (``mapper``). Criteria:
    ``rho(G(exp(j theta0))) <= 1`` (Case 2 frequency) and the sampled band supremum
    (:func:`verification.bounds.band_sup`) ``<= 1``. The worst driver at the first failing
    ``alpha`` is the witness. This is a sampled result (corners, frequency grid), not a proof.
    """
    box = dict(DRIVER_BOX if box is None else box)
    dt = config.dt
    d0, d1 = box["reaction_delay_s"]
    delays = list(range(int(math.ceil(d0 / dt - 1e-9)), int(math.floor(d1 / dt + 1e-9)) + 1))
    corners = [(r, sv, sg) for r in delays for sv in box["q_v_scale"] for sg in box["q_g_scale"]]
    t0 = time.perf_counter()

    memo: dict = {}

    def worst(a):
        if a not in memo:     # both criteria come from the same evaluations
            memo[a] = list(mapper(_corner_value, [(config, loop, a, r, sv, sg, theta0) for r, sv, sg in corners]))
        vals = memo[a]
        i0 = int(np.argmax([v[0] for v in vals]))
        ib = int(np.argmax([v[1] for v in vals]))
        return vals, i0, ib

    out = {}
    for key, idx in (("theta0", 0), ("band", 1)):
        lo, hi, wit = None, None, None
        a = 0.0
        while a <= 1.0 + 1e-12:
            vals, i0, ib = worst(a)
            i = i0 if idx == 0 else ib
            if vals[i][idx] <= 1.0:
                lo = a
                a = round(a + scan_step, 10)
            else:
                hi = a
                break
        if lo is not None and hi is not None:
            while hi - lo > tol:
                m = 0.5 * (lo + hi)
                vals, i0, ib = worst(m)
                i = i0 if idx == 0 else ib
                if vals[i][idx] <= 1.0:
                    lo = m
                else:
                    hi = m
        if hi is not None:
            vals, i0, ib = worst(hi)
            i = i0 if idx == 0 else ib
            r, sv, sg = corners[i]
            wit = {"alpha_h": hi, "reaction_delay_s": r * dt, "q_v_scale": sv, "q_g_scale": sg,
                   "rho": vals[i][idx], "theta": theta0 if idx == 0 else vals[i][2]}
        out[key] = {"value": lo, "witness": wit}
    return {"box": box, "value": out["band"]["value"], "witness": out["band"]["witness"],
            "theta0": out["theta0"], "drivers": len(corners), "sampled": True,
            "method": "sampled: every reaction delay of the box (whole steps) x the q_v/q_g multiplier corners, "
                      "rho at the Case 2 frequency and the grid band supremum; the worst driver at the first "
                      "failing alpha_h is the witness; gap_ref does not enter A, B, C, D (affine part only)",
            "seconds": time.perf_counter() - t0}
