"""JSON problem format of ``hmcacc solve``: parse a problem, solve it, serialise the solution.

Input (one JSON object)::

    {"dt": 0.1, "horizon": 30, "alpha_h": 0.3 | [K-1 numbers],
     "human":   {"q_v": .., "q_g": .., "r": .., "gap_ref": .., ["q_v_terminal", "q_g_terminal"]},
     "machine": {... same keys ...},
     "state": {"dv": .., "gap": ..},            # dv = v_p - v [m/s], gap [m]
     "speed": 20.0,                            # optional own speed [m/s] (for v_min/v_max)
     "preview": [K-1 numbers] | null,          # predecessor accelerations [m/s^2]
     "constraints": {"u_min", "u_max", "a_min", "a_max", "gap_min", "v_min", "v_max"}}

Constraint bounds may be infinite to switch them off: ``-inf`` (JSON ``-Infinity``) for
``u_min``, ``a_min``, ``gap_min``, ``v_min`` and ``inf`` for ``u_max``, ``a_max``, ``v_max``, the same
as leaving the key out or ``null``; the wrong-signed infinities are a ParameterError
(:class:`~hm_controller.core.params.Constraints`).

Output: ``{"u_m": [K-1], "u_h": [K-1], "u": [K-1], "x": [[dv, gap] x K], "status": str,
"active": [names], "violated": [names], "cost": float}`` -- machine plan, predicted human
commands and fused plan [m/s^2], predicted states [m/s, m]. ``status`` is chosen from the
residuals of that prediction (:func:`hm_controller.core.qp.residuals`), so a solution that violates a
bound is never ``"optimal"``:

* ``"optimal"``: the QP over ``U_m`` was solved and every bound holds; ``violated`` is empty.
* ``"unenforceable"``: the QP was solved, but the prediction violates bounds no ``U_m`` can
  change (rows with vanishing coefficients in ``U_m``, e.g. ``alpha_h = 1`` over the horizon
  with a braking preview); ``violated`` is non-empty and lists only those.
* ``"softened"``: the hard QP was infeasible; the general rows were relaxed with slacks.
  ``violated`` lists what the slacks relaxed (and any bound the machine cannot influence); it
  may be empty. ``active`` holds only bounds on ``u_m``.
* ``"fallback"``: the softened QP failed too; full braking at ``u_min``. ``active`` is empty.

``active`` names the constraints with a non-zero multiplier in the QP solved and ``violated``
the bounds violated by more than 1e-7, e.g. ``"u_min[0]"``, ``"gap_min[4]"`` (index ``i`` is the
control step ``i + 1``, the state ``i + 2``). See :mod:`hm_controller.core.qp`.
"""

from __future__ import annotations

import math

import numpy as np

from .controller import MAX_ACCEL, MAX_GAP, MAX_SPEED, ControllerConfig, condensed_cached, solve_gmpc
from .gmpc import param_vector
from .human import alpha_sequence
from .params import Constraints, Weights
from ..validation import ParameterError, check_array, check_range

__all__ = ["parse_problem", "solve_problem"]

_KEYS = {"dt", "horizon", "alpha_h", "human", "machine", "state", "preview", "constraints", "speed"}


def parse_problem(data: dict):
    """Validate a problem mapping; return ``(config, alpha_h, state, preview, speed)``."""
    if not isinstance(data, dict):
        raise ParameterError(f"problem must be a JSON object, got {type(data).__name__}")
    unknown = set(data) - _KEYS
    if unknown:
        raise ParameterError(f"problem has unknown keys {sorted(unknown)}; allowed {sorted(_KEYS)}")
    for key in ("dt", "horizon", "alpha_h", "human", "machine", "state"):
        if key not in data:
            raise ParameterError(f"problem is missing the key {key!r}")
    st = data["state"]
    if not isinstance(st, dict) or set(st) != {"dv", "gap"}:
        raise ParameterError(f"state must be an object with keys dv and gap, got {st!r}")
    state = (check_range("state.dv", st["dv"], -2 * MAX_SPEED, 2 * MAX_SPEED),
             check_range("state.gap", st["gap"], -MAX_GAP, MAX_GAP))
    cfg = ControllerConfig(dt=data["dt"], horizon=data["horizon"],
                           human=Weights.from_dict(data["human"], "human"),
                           machine=Weights.from_dict(data["machine"], "machine"),
                           constraints=Constraints.from_dict(data.get("constraints")))
    speed = check_range("speed", data.get("speed", 0.0), -MAX_SPEED, MAX_SPEED)
    preview = data.get("preview")
    if preview is not None:
        preview = check_array("preview", preview, cfg.horizon - 1, lo=-MAX_ACCEL, hi=MAX_ACCEL)
    return cfg, data["alpha_h"], state, preview, speed


def _jsonable(x: float):
    return float(x) if math.isfinite(x) else None


def solve_problem(data: dict) -> dict:
    """Solve one JSON problem (see module docstring) and return the solution mapping."""
    cfg, alpha, state, preview, speed = parse_problem(data)
    qp, U_h, plan, X = solve_gmpc(cfg, alpha, state, preview, speed)
    p = param_vector(cfg.horizon, state, cfg.human.gap_ref, cfg.machine.gap_ref, preview, speed)
    cost = condensed_cached(cfg, alpha_sequence(alpha, cfg.horizon)).cost(qp.U_m, p)
    for name, arr in (("u_m", qp.U_m), ("u_h", U_h), ("u", plan), ("x", X)):
        if not np.all(np.isfinite(arr)):
            # the input ranges keep every number finite; reaching this is a defect, not bad input
            raise FloatingPointError(f"solve produced a non-finite {name}; please report the problem")
    return {"u_m": [float(v) for v in qp.U_m], "u_h": [float(v) for v in U_h],
            "u": [float(v) for v in plan], "x": np.asarray(X).tolist(), "status": qp.status,
            "active": list(qp.active), "violated": list(qp.violated), "cost": _jsonable(cost)}
