"""Measures of effectiveness of Section III.C, computed from a :class:`~hm_controller.sim.loop.SimResult`.

All functions take plain arrays (rows: steps, columns: vehicles) so that they can be tested on
constructed signals; :func:`summarize` applies them to a run.

Definitions
-----------
* **Θ** (Eq. (67); docs/conventions.md, section 7.1): for CAV ``i = 2 .. n``,
  ``Θ_i = ‖g̃_i‖₂ / ‖g̃_{i−1}‖₂`` over an evaluation window, with ``g̃_i = g_i − g_i^eq`` the gap's
  deviation from its equilibrium ``g_i^eq``: the gap the CAV settles at under the authority of
  ``t = 0``. That is the run's initial gap when the simulated driver is the machine's belief (the
  run starts at the machine's equilibrium), and the equilibrium of the true driver/belief pair
  when the driver has weights of its own (:func:`hm_controller.core.equilibrium.platoon_equilibrium`
  with ``driver_weights``; ``SimResult.meta["gap_equilibrium"]``, set by
  :func:`hm_controller.studies.scenarios.run_scenario`). ``Θ_i < 1``: the oscillation shrinks from
  CAV ``i−1`` to CAV ``i``.
* **Acceleration range** (perceived safety): ``max_k a_i(k) − min_k a_i(k)`` over the window [m/s²].
* **Minimum gap** [m] per vehicle; **minimum time-to-collision**: ``TTC_i(k) = g_i(k) / (v_i(k) −
  v_{i−1}(k))`` when closing (``v_i > v_{i−1}``), ``inf`` otherwise; the minimum over the run [s].
* **Hard-braking events**: the number of times a vehicle's acceleration enters
  ``a < threshold`` (default −3 m/s²) from ``a >= threshold`` (a run starting below counts once).
* **Oscillation duration** (traffic influence): over the upstream vehicles, the time between the
  first and the last step at which any of them deviates from the reference speed by more than a
  threshold, ``t_last − t_first + dt`` [s] (0 if none does); its **amplitude**: the peak and the RMS
  of the upstream vehicles' deviation from the reference speed over the run [m/s].
"""

from __future__ import annotations

import numpy as np

from ..validation import ParameterError

__all__ = ["theta", "theta_pairs", "accel_range", "min_gap", "ttc", "min_ttc", "hard_braking_events",
           "oscillation_duration", "speed_deviation", "eval_window", "summarize"]


def theta(dev_follower, dev_predecessor) -> float:
    """Eq. (67) for one pair: ``‖g̃_i‖₂ / ‖g̃_{i−1}‖₂`` of two deviation signals [-].

    Returns ``inf`` if the predecessor's deviation is identically zero and the follower's is not,
    ``nan`` if both are zero.
    """
    num = float(np.linalg.norm(np.asarray(dev_follower, dtype=float)))
    den = float(np.linalg.norm(np.asarray(dev_predecessor, dtype=float)))
    if den == 0.0:
        return float("nan") if num == 0.0 else float("inf")
    return num / den


def theta_pairs(gaps, gaps_eq) -> np.ndarray:
    """Θ of Eq. (67) for consecutive columns: ``Θ[j] = Θ(column j+1, column j)`` [-].

    Parameters
    ----------
    gaps : ndarray (T, n)
        Gaps of ``n`` consecutive CAVs over the evaluation window [m].
    gaps_eq : array_like (n,)
        Their equilibrium gaps [m].
    """
    g = np.asarray(gaps, dtype=float)
    if g.ndim != 2 or g.shape[1] < 2:
        raise ParameterError(f"gaps must have shape (T, n) with n >= 2, got {g.shape}")
    dev = g - np.asarray(gaps_eq, dtype=float)[None, :]
    return np.array([theta(dev[:, j + 1], dev[:, j]) for j in range(g.shape[1] - 1)])


def accel_range(a) -> np.ndarray:
    """Per-column ``max − min`` of accelerations [m/s²] (perceived safety)."""
    a = np.asarray(a, dtype=float)
    return np.nanmax(a, axis=0) - np.nanmin(a, axis=0)


def min_gap(gaps) -> np.ndarray:
    """Per-column minimum gap [m]."""
    return np.nanmin(np.asarray(gaps, dtype=float), axis=0)


def ttc(gaps, v, v_pred) -> np.ndarray:
    """Time-to-collision [s]: ``gap / (v − v_pred)`` where closing, ``inf`` elsewhere (element-wise)."""
    g = np.asarray(gaps, dtype=float)
    closing = np.asarray(v, dtype=float) - np.asarray(v_pred, dtype=float)
    out = np.full(np.broadcast(g, closing).shape, np.inf)
    mask = closing > 0
    np.divide(g, closing, out=out, where=mask)
    return out


def min_ttc(gaps, v, v_pred) -> np.ndarray:
    """Per-column minimum TTC [s] (``inf`` if never closing)."""
    return np.min(ttc(gaps, v, v_pred), axis=0)


def hard_braking_events(a, threshold: float = -3.0) -> np.ndarray:
    """Per-column number of entries into ``a < threshold`` [m/s²] (an episode counts once)."""
    below = np.asarray(a, dtype=float) < threshold
    if below.ndim == 1:
        below = below[:, None]
    starts = below[1:] & ~below[:-1]
    return starts.sum(axis=0) + below[0]


def oscillation_duration(t, v, v_ref: float, threshold: float) -> float:
    """Traffic influence: time span [s] during which any vehicle deviates from ``v_ref`` by > ``threshold``.

    Parameters
    ----------
    t : ndarray (T,)
        Times [s], equally spaced.
    v : ndarray (T, m)
        Speeds of the upstream vehicles [m/s].
    v_ref : float
        Undisturbed speed [m/s].
    threshold : float
        Speed deviation [m/s] counted as oscillating.

    Returns
    -------
    float
        ``t_last − t_first + dt`` over the steps with any deviation above the threshold; 0 if none.
    """
    t = np.asarray(t, dtype=float)
    v = np.asarray(v, dtype=float)
    if v.ndim == 1:
        v = v[:, None]
    if v.shape[1] == 0:
        return 0.0
    osc = np.any(np.abs(v - v_ref) > threshold, axis=1)
    idx = np.flatnonzero(osc)
    if idx.size == 0:
        return 0.0
    dt = t[1] - t[0] if t.size > 1 else 0.0
    return float(t[idx[-1]] - t[idx[0]] + dt)


def speed_deviation(v, v_ref: float) -> tuple:
    """Amplitude of a traffic disturbance: ``(peak, rms)`` of ``v - v_ref`` [m/s] over every step
    and vehicle of ``v`` (steps x vehicles), the traffic-influence amplitude beside its
    :func:`oscillation_duration`."""
    d = np.asarray(v, float) - v_ref
    return float(np.max(np.abs(d))), float(np.sqrt(np.mean(d * d)))


def eval_window(t, t_end: float, length: float) -> np.ndarray:
    """Boolean mask of the window ``(t_end − length, t_end]`` on the time grid ``t`` [s]."""
    t = np.asarray(t, dtype=float)
    return (t > t_end - length + 1e-9) & (t <= t_end + 1e-9)


def summarize(res, *, window=None, gap_safe: float = 2.0, hard_brake: float = -3.0,
              ttc_threshold: float = 3.0, v_ref: float | None = None,
              speed_threshold: float = 0.1, gaps_eq=None) -> dict:
    """All measures of a run as a JSON-ready dict (per-vehicle lists indexed by vehicle).

    Parameters
    ----------
    res : SimResult
        The run.
    window : ndarray of bool (N+1,), optional
        Steps over which Θ and the acceleration ranges are taken (default: the whole run).
    gap_safe : float
        Safety threshold of the minimum gap [m].
    hard_brake : float
        Hard-braking threshold [m/s²].
    ttc_threshold : float
        TTC [s] below which a step counts as critical.
    v_ref, speed_threshold : float
        Reference speed [m/s] (default the initial speed) and threshold [m/s] of the traffic
        influence.
    gaps_eq : array_like (n,), optional
        Equilibrium gaps of the CAVs [m] for Θ; default ``res.meta["gap_equilibrium"]`` if the run
        has it, else the initial gaps (see the module docstring).
    """
    n = res.n_cav
    w = np.ones(res.t.size, bool) if window is None else np.asarray(window, bool)
    cav = res.cav
    if gaps_eq is None:
        gaps_eq = res.gap_equilibrium
    eq = np.asarray(gaps_eq, dtype=float)
    if eq.shape != (n,) or not np.all(np.isfinite(eq)):
        raise ParameterError(f"gaps_eq must be {n} finite gaps [m], got {gaps_eq!r}")
    th = theta_pairs(res.gap[w, cav], eq) if n >= 2 else np.zeros(0)
    followers = slice(1, res.x.shape[1])
    ttc_all = ttc(res.gap[:, followers], res.v[:, followers], res.v[:, :-1])
    mg = min_gap(res.gap[:, followers])
    v_ref = float(res.v[0, 0]) if v_ref is None else v_ref
    peak_dev, rms_dev = (speed_deviation(res.v[:, res.upstream], v_ref) if res.n_upstream else (None, None))
    out = {
        "steps": int(res.t.size - 1),
        "duration": float(res.t[-1]),
        "theta": [float(x) for x in th],
        "theta_max": float(np.max(th)) if th.size else None,
        "gap_equilibrium": [float(x) for x in eq],
        "string_stable": bool(th.size and np.all(th < 1.0)),
        "accel_range": [float(x) for x in accel_range(res.a[w])],
        "min_accel": [float(x) for x in np.min(res.a, axis=0)],
        "min_gap": [None] + [float(x) for x in mg],
        "min_gap_cav": float(np.min(mg[:n])),
        "gap_safe": gap_safe,
        "gap_safe_violated": bool(np.min(mg) < gap_safe),
        "min_ttc": [None] + [float(x) if np.isfinite(x) else None for x in np.min(ttc_all, axis=0)],
        "critical_ttc_steps": int(np.sum(ttc_all < ttc_threshold)),
        "hard_braking_events": [int(x) for x in hard_braking_events(res.a, hard_brake)],
        "hard_braking_total_cav": int(np.sum(hard_braking_events(res.a[:, cav], hard_brake))),
        "collision": None if res.collision is None else res.collision.to_dict(),
        "oscillation_duration": (oscillation_duration(res.t, res.v[:, res.upstream], v_ref, speed_threshold)
                                 if res.n_upstream else None),
        "upstream_speed_dev_peak": peak_dev,
        "upstream_speed_dev_rms": rms_dev,
    }
    return out
