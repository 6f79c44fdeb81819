"""The ODD map: the critical authority ``alpha*`` over the loop and driver parameters.

``alpha*`` (far-platoon amplification ``rho(G(exp(j theta0))) <= 1`` at the Case 2 excitation,
:func:`verification.bounds.alpha_star`) is computed while one parameter of the preset varies:

* ``reaction_delay``: the driver's reaction delay ``tau_r`` [s] (``r = round(tau_r/dt)`` steps);
* ``human_q_g``: the human's gap weight ``q_h^g`` [1/m^2];
* ``human_gap_ref``: the human's desired gap ``g_h^ref`` [m]. It enters the controller only
  through the affine part of ``p`` (Eq. (44), the references), not the gains, so ``alpha*`` must not
  depend on it; the map checks that numerically;
* ``v2v_delay``: the V2V delay ``d`` [steps];
* ``actuator_lag``: the actuator time constant ``tau_a`` [s].
"""

from __future__ import annotations

import logging
import time
from dataclasses import replace

import numpy as np

from hm_controller.studies.presets import Preset
from hm_controller.studies.sweep_spec import SweepKind
from hm_controller.validation import ParameterError

from .bounds import alpha_star
from .frequency import excitation_theta
from .lti import LoopParams, loop_from_preset

__all__ = ["ODD_GRIDS", "QUICK_GRIDS", "odd_map", "UNITS", "alpha_star_setup", "alpha_star_point", "ALPHA_STAR_KEYS",
           "ALPHA_STAR_KIND"]

log = logging.getLogger(__name__)

#: Parameter grids of the full map.
ODD_GRIDS = {
    "reaction_delay": (0.0, 0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.5),
    "human_q_g": (0.02, 0.05, 0.1, 0.2, 0.5, 1.0),
    "human_gap_ref": (8.0, 14.0, 20.0, 30.0),
    "v2v_delay": (1, 2, 3, 5, 8),
    "actuator_lag": (0.0, 0.1, 0.2, 0.3, 0.5),
}
#: Smaller grids for ``--quick``.
QUICK_GRIDS = {
    "reaction_delay": (0.4, 0.8, 1.2),
    "human_q_g": (0.05, 0.2),
    "human_gap_ref": (8.0, 30.0),
    "v2v_delay": (1, 3),
    "actuator_lag": (0.0, 0.3),
}
#: Units of the parameters.
UNITS = {"reaction_delay": "s", "human_q_g": "1/m^2", "human_gap_ref": "m", "v2v_delay": "steps",
         "actuator_lag": "s"}


def _variant(preset: Preset, name: str, value):
    """(ControllerConfig, LoopParams) of ``preset`` with one parameter changed."""
    cfg = preset.controller
    loop = loop_from_preset(preset)
    if name == "reaction_delay":
        loop = replace(loop, driver_delay=int(round(float(value) / cfg.dt)))
    elif name == "human_q_g":
        cfg = replace(cfg, human=replace(cfg.human, q_g=float(value)))
    elif name == "human_gap_ref":
        cfg = replace(cfg, human=replace(cfg.human, gap_ref=float(value)))
    elif name == "v2v_delay":
        loop = replace(loop, v2v_delay=int(value))
    elif name == "actuator_lag":
        loop = replace(loop, tau_a=float(value))
    else:
        raise ParameterError(f"ODD parameter must be one of {', '.join(ODD_GRIDS)}, got {name!r}")
    return cfg, LoopParams(loop.driver_delay, loop.v2v_delay, loop.tau_a)


def odd_map(preset: Preset, grids: dict | None = None, tol: float = 1e-3) -> dict:
    """``alpha*`` at the Case 2 frequency for each parameter value of ``grids``.

    Parameters
    ----------
    preset : Preset
        The base parameter set.
    grids : dict, optional
        ``{parameter: values}``; default :data:`ODD_GRIDS`.
    tol : float
        Bisection tolerance [-].

    Returns
    -------
    dict
        ``{parameter: {"unit", "base", "values", "alpha_star", "proven"}}``, plus
        ``gap_ref_invariance`` (the spread of ``alpha*`` over ``human_gap_ref`` [-]) and ``seconds``.
    """
    grids = ODD_GRIDS if grids is None else grids
    theta0 = excitation_theta(preset.case2.period, preset.dt)
    base = {"reaction_delay": preset.reaction_delay, "human_q_g": preset.controller.human.q_g,
            "human_gap_ref": preset.controller.human.gap_ref, "v2v_delay": preset.v2v_delay,
            "actuator_lag": preset.actuator_lag}
    t0 = time.perf_counter()
    out = {}
    for name, values in grids.items():
        stars, proven = [], []
        for v in values:
            cfg, loop = _variant(preset, name, v)
            r = alpha_star(cfg, loop, "theta0", theta0, tol=tol)
            stars.append(r.value)
            cert = r.certificate
            proven.append(all(c.get("proven", True) for c in cert.values() if isinstance(c, dict)))
        out[name] = {"unit": UNITS[name], "base": base[name], "values": [float(v) for v in values],
                     "alpha_star": stars, "proven": proven}
    g = [a for a in out.get("human_gap_ref", {}).get("alpha_star", []) if a is not None]
    out["gap_ref_invariance"] = float(np.ptp(g)) if g else None
    out["seconds"] = time.perf_counter() - t0
    return out


def alpha_star_setup(preset="paper", period: float | None = None, reaction_delay: float | None = None,
                     v2v_delay: int | None = None, actuator_lag: float | None = None, **scales):
    """Controller, loop and excitation frequency of one analytic ``alpha*`` evaluation.

    ``preset`` is a preset name or a :class:`~hm_controller.studies.presets.Preset`. The options are
    those of ``hmcacc simulate`` (``None``: the preset's value): the Case 2
    ``period`` [s], the driver's ``reaction_delay`` [s], the ``v2v_delay`` [steps], the
    ``actuator_lag`` [s] and ``model_scale.<weight>`` multipliers of the machine's belief about its
    driver (the controller's human weights, :func:`hm_controller.sim.drivers.scale_weights`).

    Returns
    -------
    (ControllerConfig, LoopParams, float)
        The controller, the loop and ``theta0`` [rad/sample].
    """
    from hm_controller.sim.drivers import scale_weights
    from hm_controller.studies.presets import get_preset
    from hm_controller.validation import check_int_range, check_nonnegative, check_positive
    p = preset if isinstance(preset, Preset) else get_preset(preset)
    cfg = p.controller
    model_scale = {}
    for k, v in scales.items():
        base, _, sub = k.partition(".")
        if base != "model_scale" or not sub:
            raise ParameterError(f"alpha_star: unknown option {k!r}; expected model_scale.<weight>")
        model_scale[sub] = v
    if model_scale:
        cfg = replace(cfg, human=scale_weights(cfg.human, model_scale, "model_scale"))
    loop = loop_from_preset(p)
    if reaction_delay is not None:
        loop = replace(loop, driver_delay=int(round(check_nonnegative("reaction_delay", reaction_delay) / cfg.dt)))
    if v2v_delay is not None:
        loop = replace(loop, v2v_delay=check_int_range("v2v_delay", v2v_delay, 1))
    if actuator_lag is not None:
        loop = replace(loop, tau_a=check_nonnegative("actuator_lag", actuator_lag))
    per = p.case2.period if period is None else check_positive("period", period)
    return cfg, LoopParams(loop.driver_delay, loop.v2v_delay, loop.tau_a), excitation_theta(per, p.dt)


def alpha_star_point(tol: float = 1e-3, **options) -> dict:
    """``alpha*`` at one point (:func:`alpha_star_setup` options): the measures of a sweep run of
    kind ``alpha_star``.

    Returns
    -------
    dict
        ``alpha_star`` [-] (``None`` if it fails at ``alpha_h = 0``), the bracket ``alpha_lo`` and
        ``alpha_hi`` [-], ``proven`` (every certificate valid) and ``theta0`` [rad/sample].
    """
    cfg, loop, theta0 = alpha_star_setup(**options)
    r = alpha_star(cfg, loop, "theta0", theta0, tol=tol)
    proven = all(c.get("proven", True) for c in r.certificate.values() if isinstance(c, dict))
    return {"alpha_star": r.value, "alpha_lo": r.alpha_lo, "alpha_hi": r.alpha_hi, "proven": bool(proven),
            "theta0": float(theta0)}


#: Keys of the analytic ``alpha_star`` sweep kind (``model_scale.<weight>`` besides).
ALPHA_STAR_KEYS = ("preset", "period", "reaction_delay", "v2v_delay", "actuator_lag")


def _alpha_star_run(preset=None, **params) -> dict:
    return alpha_star_point(**params) if preset is None else alpha_star_point(preset=preset, **params)


#: The sweep kind ``alpha_star`` (entry point of ``hmcacc.sweep_kinds``): one :func:`alpha_star_point`
#: per run, its options checked by :func:`alpha_star_setup`.
ALPHA_STAR_KIND = SweepKind("alpha_star", ALPHA_STAR_KEYS, check=alpha_star_setup, run=_alpha_star_run,
                            grouped=("model_scale",))
