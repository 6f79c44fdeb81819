"""Agreement of the analytic amplification with the platoon simulator (docs/conventions.md, section 7.2).

Two comparisons, both on Case 2 (the leader's sinusoidal speed) of a :class:`~hm_controller.studies.presets.Preset`:

* **far-platoon Θ**: the simulator (:func:`hm_controller.studies.scenarios.run_scenario`) runs a long
  platoon (``n_cav >= 10``) and Θ of Eq. (67) on gap deviations
  (:func:`hm_controller.sim.measures.theta_pairs`, over the last ``eval_periods`` periods) of the
  farthest pairs is compared with ``rho(G(exp(j theta0)))``. Two conditions of the LTI model are
  enforced and recorded: the run is long enough for the start-up transient to have decayed
  (:func:`settle_duration`: with the preset's own duration the far pairs of a 12-CAV platoon
  still carry the slowly decaying start-up transient, which the amplification above 1 at other
  frequencies makes *grow* along the platoon), and no constraint is active (the amplitude is scaled down to
  ``amplitude`` [m/s]; the LTI model is amplitude-free, so any amplitude in the linear regime
  gives the same Θ).
* **alpha***: the largest ``alpha_h`` with every Θ < 1 in the preset's own Case 2 platoon, as
  ``hmcacc reproduce`` computes it (``alpha_star_simulated``, read from its ``summary.json`` or
  recomputed with :func:`hm_controller.studies.reproduce.case2_point`), against the analytic ``alpha*``
  at the excitation frequency.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from hm_controller.studies.presets import Preset
from hm_controller.sim.measures import eval_window, theta_pairs
from hm_controller.studies.scenarios import case2, run_scenario
from hm_controller.validation import ParameterError, check_int_range, check_positive

from .bounds import band_sup, rho_at
from .frequency import excitation_theta
from .lti import MONITORS, LoopParams, follower_lti, loop_from_preset

__all__ = ["lti_vs_simulator", "lti_vs_simulator_preset", "loop_from_preset", "far_theta", "far_theta_grid", "alpha_star_simulated", "TOL_THETA",
           "TOL_ALPHA", "LINEAR_AMPLITUDE", "settle_duration"]

log = logging.getLogger(__name__)

#: Relative agreement required of far-pair Θ (Eq. (67)) and the spectral radius.
TOL_THETA = 0.03
#: Agreement required of the analytic and simulated alpha* [-].
TOL_ALPHA = 0.01
#: Speed amplitude [m/s] of the linear-regime runs (no constraint active).
LINEAR_AMPLITUDE = 0.05
#: Relative size of the start-up transient left at the far pairs (see :func:`settle_duration`).
SETTLE_REL = 1e-4
#: Factor on the settling steps: the pole-decay estimate ignores non-normal transients.
SETTLE_SAFETY = 2.0
#: Longest far-platoon run [s].
MAX_DURATION = 1500.0
#: Statuses of the simulator that mean "QP solved with no softening" (hm_controller.sim STATUS_CODES).
_OPTIMAL = 0


def lti_vs_simulator(config, alpha_h: float, loop: LoopParams, pred_speed, pred_plans=None,
                     n_cav: int = 3) -> dict:
    """Drive the simulator and the LTI model with the same predecessor; the largest differences.

    The simulator is :func:`hm_controller.sim.engines.python.simulate_follower` (the code of
    ``simulate_platoon``) with the MPC human, an unsaturated vehicle with lag ``loop.tau_a``, and a
    chain of ``n_cav`` CAVs starting at their equilibrium; the LTI model is
    :func:`verification.lti.follower_lti` chained ``n_cav`` times.

    Parameters
    ----------
    config : ControllerConfig
    alpha_h : float
        Constant human share [-].
    loop : LoopParams
    pred_speed : array_like (N+1,)
        Predecessor speeds [m/s].
    pred_plans : array_like (N, K-1), optional
        Predecessor's broadcast plans [m/s^2].
    n_cav : int
        Chain length.

    Returns
    -------
    dict
        ``plan``, ``accel``, ``gap``: max absolute differences [m/s^2, m/s^2, m] over the chain;
        ``max``: the largest of them; ``gap_ptp``: the last CAV's gap excursion [m].
    """
    from hm_controller.core.equilibrium import platoon_equilibrium
    from hm_controller.core.schedules import ConstantAuthority
    from hm_controller.sim.drivers import DriverModel
    from hm_controller.sim.engines.python import simulate_follower
    from hm_controller.sim.vehicles import VehicleModel

    dt = config.dt
    v = np.asarray(pred_speed, float)
    res = simulate_follower(config, v, pred_plans, n_cav, schedule=lambda: ConstantAuthority(alpha_h),
                            driver=DriverModel("mpc", reaction_delay=loop.driver_delay * dt),
                            vehicle=VehicleModel(dt, loop.tau_a), v2v_delay=loop.v2v_delay)
    m = follower_lti(config, alpha_h, loop)
    n, N = m.n, v.size - 1
    W = np.zeros((N, n + 1))
    W[:, n] = np.diff(v) / dt
    plan0 = None
    if pred_plans is not None:
        W[:, :n] = pred_plans
        plan0 = np.asarray(pred_plans, float)[0]
    _, eq_plans = platoon_equilibrium(config, alpha_h, float(v[0]), n_cav, loop.v2v_delay)
    e_p = e_a = e_g = 0.0
    for i in range(n_cav):
        Y, M, _ = m.simulate(m.initial_state(0.0, res.initial_gaps[i], 0.0, plan0, speed=float(v[0])), W)
        e_p = max(e_p, float(np.max(np.abs(Y[:, :n] - res.plans[:, i]))))
        e_a = max(e_a, float(np.max(np.abs(Y[:, n] - res.a[1:, i + 1]))))
        e_g = max(e_g, float(np.max(np.abs(M[:, MONITORS.index("gap")] - res.gap[:-1, i + 1]))))
        W, plan0 = Y, eq_plans[i]          # the next CAV's queue starts with this CAV's equilibrium plan
    return {"plan": e_p, "accel": e_a, "gap": e_g, "max": max(e_p, e_a, e_g),
            "gap_ptp": float(np.ptp(res.gap[:, -1])), "collision": res.collision is not None}


def lti_vs_simulator_preset(preset: Preset, alpha_h: float, n_steps: int = 300, n_cav: int = 3,
                            seed: int = 0) -> dict:
    """:func:`lti_vs_simulator` on the preset's controller and loop, with a Case-2-like predecessor.

    The predecessor's speed is the preset's cruise speed plus the Case 2 sinusoid and a step in
    acceleration; it broadcasts random plans (standard deviation 0.3 m/s^2, seeded), so that every
    input channel of the LTI model is exercised.
    """
    dt = preset.dt
    t = np.arange(n_steps + 1) * dt
    c2 = preset.case2
    v = (preset.cruise_speed + c2.amplitude * np.sin(2 * np.pi * t / c2.period)
         + 0.2 * np.maximum(t - 0.3 * t[-1], 0.0))
    plans = 0.3 * np.random.default_rng(seed).normal(size=(n_steps, preset.controller.horizon - 1))
    out = lti_vs_simulator(preset.controller, alpha_h, loop_from_preset(preset), v, plans, n_cav)
    out.update(alpha_h=float(alpha_h), n_steps=n_steps, n_cav=n_cav)
    return out


def settle_duration(preset: Preset, alpha_h: float, n_cav: int, rel: float = SETTLE_REL,
                    cap: float = MAX_DURATION) -> float:
    """Run length [s] after which the start-up transient is negligible at the platoon's end.

    The transient is excited over the whole band at the onset of the sinusoid, grows along the
    platoon at most like ``rho_band^n`` and decays in time like ``|p_max|^N`` (slowest pole); the
    steady oscillation at the far end is ``rho(theta0)^n``. ``N`` is chosen so that
    ``|p_max|^(N/SETTLE_SAFETY) (rho_band / rho(theta0))^n <= rel``; the duration is the preset's ``t_start``, plus
    ``N dt``, plus the evaluation window, at least the preset's duration and at most ``cap`` [s].
    """
    c2 = preset.case2
    sys = follower_lti(preset.controller, alpha_h, loop_from_preset(preset))
    theta0 = excitation_theta(c2.period, preset.dt)
    r0, _ = rho_at(sys, theta0)
    rb, _ = band_sup(sys)
    pmax = float(np.max(np.abs(sys.poles())))
    if not pmax < 1.0:
        raise ParameterError(f"the closed loop is unstable at alpha_h={alpha_h} (pole modulus {pmax:.6f})")
    growth = n_cav * max(np.log(max(rb, r0) / r0), 0.0)
    n_steps = SETTLE_SAFETY * (np.log(rel) - growth) / np.log(pmax)
    dur = c2.t_start + n_steps * preset.dt + c2.eval_periods * c2.period
    return float(min(max(dur, c2.duration), cap))


def far_theta(preset: Preset, alpha_h: float, n_cav: int = 12, n_pairs: int = 2,
              amplitude: float | None = LINEAR_AMPLITUDE, duration: float | None = None) -> dict:
    """Simulated Θ of the farthest pairs of a long platoon vs the analytic amplification.

    Parameters
    ----------
    preset : Preset
    alpha_h : float
        Constant human share [-].
    n_cav : int
        Platoon length (>= 10 for far pairs whose Θ approaches ρ, docs/conventions.md, section 7.2).
    n_pairs : int
        Number of farthest pairs compared.
    amplitude : float or None
        Leader speed amplitude [m/s]; ``None`` keeps the preset's.
    duration : float or None
        Run length [s]; ``None``: :func:`settle_duration`.

    Returns
    -------
    dict
        ``theta_far`` (list), ``rho``, ``rel_error`` (max over the far pairs), ``linear`` (no
        softened/fallback step and no saturation), ``theta_all``, run settings.
    """
    n_cav = check_int_range("n_cav", n_cav, 2)
    n_pairs = check_int_range("n_pairs", n_pairs, 1, n_cav - 1)
    c2 = preset.case2
    dur = settle_duration(preset, alpha_h, n_cav) if duration is None else check_positive("duration", duration)
    c2 = replace(c2, amplitude=c2.amplitude if amplitude is None else check_positive("amplitude", amplitude),
                 duration=dur)
    p = replace(preset, case2=c2)
    res = run_scenario(p, case2(p, alpha_h), n_cav=n_cav, n_upstream=0)
    w = eval_window(res.t, res.t[-1], c2.eval_periods * c2.period)
    th = theta_pairs(res.gap[w, res.cav], res.initial_gaps[:n_cav])
    theta0 = excitation_theta(c2.period, preset.dt)
    rho, _ = rho_at(follower_lti(preset.controller, alpha_h, loop_from_preset(preset)), theta0)
    far = th[-n_pairs:]
    # linear regime over the evaluation window (the steady state is unique once linear)
    a = res.a[w][:, res.cav]
    cons = preset.controller.constraints
    limits = [abs(x) for x in (preset.a_min_veh, preset.a_max_veh, cons.u_min, cons.u_max, cons.a_min, cons.a_max)]
    linear = bool(res.collision is None and np.all(res.status[w[:-1]] == _OPTIMAL)
                  and np.max(np.abs(a)) < 0.5 * min(limits)
                  and np.min(res.gap[w][:, res.cav]) > cons.gap_min + 1.0)
    return {"alpha_h": float(alpha_h), "n_cav": n_cav, "amplitude": c2.amplitude, "duration": c2.duration,
            "theta_far": [float(x) for x in far], "rho": float(rho),
            "rel_error": float(np.max(np.abs(far - rho)) / rho), "linear": linear,
            "theta_all": [float(x) for x in th]}


def far_theta_grid(preset: Preset, alphas, **kw) -> dict:
    """:func:`far_theta` over a grid of ``alpha_h``; the largest relative error and the rows."""
    t0 = time.perf_counter()
    rows = [far_theta(preset, float(a), **kw) for a in alphas]
    worst = max(r["rel_error"] for r in rows) if rows else float("nan")
    return {"rows": rows, "max_rel_error": float(worst), "tolerance": TOL_THETA,
            "all_linear": all(r["linear"] for r in rows),
            "passed": bool(rows and worst <= TOL_THETA and all(r["linear"] for r in rows)),
            "seconds": time.perf_counter() - t0}


def alpha_star_simulated(preset: Preset, guess: float, summary_path=None, span: float = 0.05) -> dict:
    """``alpha_star_simulated`` of ``hmcacc reproduce``: from its ``summary.json`` or recomputed.

    Recomputation uses the reproduce module's own Case 2 measure and bisection
    (:func:`hm_controller.studies.reproduce.case2_point`, :func:`~hm_controller.studies.reproduce.bisect_alpha_star`)
    on a bracket around ``guess`` (widened until stable below, unstable above).

    Parameters
    ----------
    preset : Preset
    guess : float
        Starting point [-] (the analytic alpha*).
    summary_path : path, optional
        ``summary.json`` of ``hmcacc reproduce``.
    span : float
        Initial half-width [-] of the bracket.

    Returns
    -------
    dict
        ``value``, ``source`` (``"summary"`` or ``"recomputed"``), ``bracket``, ``seconds``.
    """
    t0 = time.perf_counter()
    if summary_path is not None:
        path = Path(summary_path)
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            val = data["claims"]["string_stability_odd"]["alpha_star_simulated"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ParameterError(f"summary must be a reproduce summary.json with "
                                 f"claims.string_stability_odd.alpha_star_simulated, got {path} ({exc})") from None
        if isinstance(val, bool) or not isinstance(val, (int, float)) or not 0.0 <= val <= 1.0:
            raise ParameterError(f"summary {path}: claims.string_stability_odd.alpha_star_simulated must be a "
                                 f"number in [0, 1], got {val!r}")
        return {"value": float(val), "source": f"summary {path}", "bracket": None,
                "seconds": time.perf_counter() - t0}
    from hm_controller.studies.reproduce import BISECTION_TOL, bisect_alpha_star, case2_point

    def stable(a):
        return case2_point(preset, float(a)).stable

    lo, hi = max(guess - span, 0.0), min(guess + span, 1.0)
    while lo > 0.0 and not stable(lo):
        lo = max(lo - 2 * span, 0.0)
    if lo == 0.0 and not stable(0.0):
        return {"value": None, "source": "recomputed", "bracket": [None, 0.0],
                "seconds": time.perf_counter() - t0}
    while hi < 1.0 and stable(hi):
        hi = min(hi + 2 * span, 1.0)
    if hi == 1.0 and stable(1.0):
        return {"value": 1.0, "source": "recomputed", "bracket": [1.0, None],
                "seconds": time.perf_counter() - t0}
    val, bracket, _ = bisect_alpha_star(stable, lo, hi, BISECTION_TOL)
    return {"value": float(val), "source": "recomputed", "bracket": [float(x) for x in bracket],
            "resolution": BISECTION_TOL, "seconds": time.perf_counter() - t0}
