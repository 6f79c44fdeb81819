"""The paper's five evaluations (Section III.D) with one preset: runs, claims, files.

1. Smooth takeover (Case 1): linear gradient, constant 30 %, direct takeover.
2. String stability and ODD (Case 2): Θ (Eq. (67)) over a grid of ``alpha_h`` and
   ``alpha_star_simulated``, the largest ``alpha_h`` with every Θ < 1, by bisection to 0.005.
3. Perceived safety (Case 2): acceleration ranges; reduction at ``alpha_h = 0.3`` against 1.
4. Actual safety (Case 3): minimum gaps and collisions over ``alpha_h``.
5. Traffic influence (Case 2 burst): duration of the oscillation in the upstream IDM traffic.

:func:`evaluate` computes everything into an :class:`Evaluation`; :func:`reproduce` also writes
the CSVs, figures (:mod:`.plots`), ``summary.json`` and ``REPORT.md`` (:mod:`.report`).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .presets import Preset
from ..validation import ParameterError, check_positive
from .measures import (accel_range, eval_window, hard_braking_events, min_gap, oscillation_duration,
                       theta_pairs)
from ..files import commit_files
from .output import json_text
from .scenarios import CASE1_STRATEGIES, case1, case2, case3, run_scenario

__all__ = ["PAPER", "BISECTION_TOL", "EvaluationPlan", "Case2Point", "Evaluation", "expected_runs",
           "case2_point", "bisect_alpha_star", "evaluate", "claims", "reproduce"]

log = logging.getLogger(__name__)

#: The paper's figures (Section III.D; docs/conventions.md, section 7.3).
PAPER = {"alpha_star": 0.327, "accel_range_reduction": 0.5323, "max_safe_alpha_h": 0.4,
         "duration_machine": 40.0, "duration_human": 100.0, "duration_reduction": 0.6}
#: Calibration targets of the ``paper`` preset: what "holds" checks (README, simulation section).
ALPHA_STAR_RANGE = (0.30, 0.36)
MIN_ACCEL_RANGE_REDUCTION = 0.5
MIN_DURATION_REDUCTION = 0.6
#: Case 3 safety target of the ``paper`` preset: safe for every ``alpha_h`` up to this [-].
SAFE_UP_TO = 0.3
#: Targets of the presets whose string-stability and safety goals differ from the paper's: the
#: ``headway`` preset is calibrated for a band alpha* >= 0.5 with Case 3 safe up to there
#: (README, section on the gap policies). Other presets use the paper's targets.
PRESET_TARGETS = {"headway": {"alpha_star_range": (0.5, 1.0), "safe_up_to": 0.5}}
#: Resolution of ``alpha_star_simulated`` [-] (default of :attr:`EvaluationPlan.bisection_tol`).
BISECTION_TOL = 0.005


def _grid(name: str, values, required=()) -> tuple:
    vals = tuple(float(v) for v in values)
    if not vals or any(not 0.0 <= v <= 1.0 for v in vals) or list(vals) != sorted(set(vals)):
        raise ParameterError(f"{name} must be increasing values in [0, 1], got {values!r}")
    for r in required:
        if r not in vals:
            raise ParameterError(f"{name} must contain {r:g} (a claim compares it), got {values!r}")
    return vals


@dataclass(frozen=True)
class EvaluationPlan:
    """Which runs :func:`evaluate` makes and which of them the figures show.

    Parameters
    ----------
    alpha_grid : tuple of float
        Case 2 grid of ``alpha_h`` [-] (must contain 0.3 and 1: the perceived-safety claim compares
        them), refined by bisection.
    case3_grid : tuple of float
        Case 3 grid of ``alpha_h`` [-] (must contain 1).
    traffic_alphas : tuple of float
        ``alpha_h`` of the traffic-influence runs [-] (must contain 0 and 1).
    bisection_tol : float
        Resolution of ``alpha_star_simulated`` [-], > 0.
    fig5_alphas, fig7_alphas, fig8_alphas, fig9_alphas : tuple of float
        The runs shown in Figs. 5, 7, 8 and 9 (those that were run).
    """

    alpha_grid: tuple = tuple(round(0.1 * i, 1) for i in range(11))
    case3_grid: tuple = tuple(round(0.05 * i, 2) for i in range(21))
    traffic_alphas: tuple = (0.0, 0.3, 0.5, 1.0)
    bisection_tol: float = BISECTION_TOL
    fig5_alphas: tuple = (0.0, 0.2, 0.4, 0.6)
    fig7_alphas: tuple = (0.0, 0.3, 0.7, 1.0)
    fig8_alphas: tuple = (0.0, 0.3, 0.6, 1.0)
    fig9_alphas: tuple = (0.0, 0.3, 1.0)

    def __post_init__(self):
        object.__setattr__(self, "alpha_grid", _grid("alpha_grid", self.alpha_grid, (0.3, 1.0)))
        object.__setattr__(self, "case3_grid", _grid("case3_grid", self.case3_grid, (1.0,)))
        object.__setattr__(self, "traffic_alphas", _grid("traffic_alphas", self.traffic_alphas, (0.0, 1.0)))
        for f in ("fig5_alphas", "fig7_alphas", "fig8_alphas", "fig9_alphas"):
            object.__setattr__(self, f, _grid(f, getattr(self, f)))
        object.__setattr__(self, "bisection_tol", check_positive("bisection_tol", self.bisection_tol))


@dataclass
class Case2Point:
    """Case 2 at one ``alpha_h``: the run and its measures over the evaluation window."""

    alpha_h: float
    result: object
    theta: np.ndarray
    accel_range: np.ndarray
    gap_range: np.ndarray

    @property
    def stable(self) -> bool:
        """Every Θ < 1 and no collision."""
        return self.result.collision is None and bool(np.all(self.theta < 1.0))


@dataclass
class Evaluation:
    """Everything :func:`evaluate` computed."""

    preset: Preset
    plan: EvaluationPlan
    case1: dict
    case2: dict
    bisection: list
    alpha_star: float
    alpha_star_bracket: tuple
    case3: dict
    case3_rows: dict
    traffic: dict
    traffic_duration: dict
    claims: dict
    runtime_s: float = 0.0
    timings: dict = field(default_factory=dict)


def case2_point(preset: Preset, alpha_h: float) -> Case2Point:
    """Run Case 2 at ``alpha_h`` (without upstream traffic) and take its measures.

    Θ, acceleration range (leader and CAVs) and gap range (CAVs) over the last
    ``case2.eval_periods`` periods.
    """
    res = run_scenario(preset, case2(preset, alpha_h), n_upstream=0)
    c = preset.case2
    n = res.n_cav
    if res.collision is not None:
        return Case2Point(alpha_h, res, np.full(max(n - 1, 0), np.inf), np.full(n + 1, np.nan),
                          np.full(n, np.nan))
    w = eval_window(res.t, res.t[-1], c.eval_periods * c.period)
    gw = res.gap[w, res.cav]
    return Case2Point(alpha_h, res, theta_pairs(gw, res.gap_equilibrium) if n >= 2 else np.zeros(0),
                      accel_range(res.a[w, :n + 1]), gw.max(axis=0) - gw.min(axis=0))


def bisect_alpha_star(stable: Callable[[float], bool], lo: float, hi: float, tol: float = BISECTION_TOL):
    """Bisection for the boundary between a stable ``lo`` and an unstable ``hi``.

    Returns
    -------
    (alpha, bracket, trace)
        ``alpha`` is the largest value known stable, ``bracket = (lo, hi)`` with
        ``hi - lo <= tol``, ``trace`` the list of ``(alpha, stable)`` evaluated.
    """
    trace = []
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        ok = stable(mid)
        trace.append((mid, ok))
        if ok:
            lo = mid
        else:
            hi = mid
    return lo, (lo, hi), trace


def expected_runs(plan: EvaluationPlan, plots: bool = True) -> int:
    """Number of progress steps of :func:`reproduce` (bisection steps estimated for the largest
    spacing of the Case 2 grid)."""
    spacing = max(np.diff(plan.alpha_grid), default=1.0)
    n_bis = max(int(np.ceil(np.log2(spacing / plan.bisection_tol))), 0)
    return (len(CASE1_STRATEGIES) + len(plan.alpha_grid) + n_bis + len(plan.case3_grid)
            + len(plan.traffic_alphas) + (1 if plots else 0))


def _notify(progress, label):
    if progress is not None:
        progress(label)


def evaluate(preset: Preset, plan: EvaluationPlan | None = None,
             progress: Callable[[str], None] | None = None) -> Evaluation:
    """Run all five evaluations with ``preset``.

    Parameters
    ----------
    preset : Preset
        Parameters.
    plan : EvaluationPlan, optional
        Grids and figure selections (default :class:`EvaluationPlan`).
    progress : callable(str), optional
        Called once per simulation run with a label (for a progress bar).
    """
    plan = EvaluationPlan() if plan is None else plan
    grid = plan.alpha_grid
    t0 = time.perf_counter()
    timings = {}
    # 1. Case 1
    c1 = {}
    for s in CASE1_STRATEGIES:
        _notify(progress, f"case1 {s}")
        c1[s] = run_scenario(preset, case1(preset, s), n_upstream=0)
    timings["case1"] = time.perf_counter() - t0
    # 2.-3. Case 2 grid and bisection
    t1 = time.perf_counter()
    c2 = {}
    for a in grid:
        _notify(progress, f"case2 alpha_h={a:g}")
        c2[a] = case2_point(preset, a)
    stable_grid = [a for a in grid if c2[a].stable]
    lo = 0.0
    for a in grid:                    # the first crossing: every grid value below is stable
        if not c2[a].stable:
            break
        lo = a
    unstable_above = [a for a in grid if a > lo and not c2[a].stable]
    if not c2[grid[0]].stable:
        alpha_star, bracket, trace = float("nan"), (float("nan"), 0.0), []
        log.warning("Case 2 is string unstable already at alpha_h = 0")
    elif not unstable_above:
        alpha_star, bracket, trace = 1.0, (1.0, 1.0), []
    else:
        def stable(a):
            _notify(progress, f"case2 bisection alpha_h={a:.4f}")
            pt = case2_point(preset, a)
            c2.setdefault(round(a, 6), pt)
            return pt.stable
        alpha_star, bracket, trace = bisect_alpha_star(stable, lo, unstable_above[0], plan.bisection_tol)
    timings["case2"] = time.perf_counter() - t1
    log.info("alpha_star_simulated = %.4f (stable grid points %s)", alpha_star, stable_grid)
    # 4. Case 3
    t1 = time.perf_counter()
    c3 = {}
    for a in plan.case3_grid:
        _notify(progress, f"case3 alpha_h={a:g}")
        c3[a] = run_scenario(preset, case3(preset, a), n_upstream=0)
    rows3 = {a: _case3_row(preset, r) for a, r in c3.items()}
    timings["case3"] = time.perf_counter() - t1
    # 5. traffic influence
    t1 = time.perf_counter()
    tr = {}
    for a in plan.traffic_alphas:
        _notify(progress, f"traffic alpha_h={a:g}")
        tr[a] = run_scenario(preset, case2(preset, a, traffic=True))
    dur = {a: _duration(preset, r) for a, r in tr.items()}
    timings["traffic"] = time.perf_counter() - t1
    ev = Evaluation(preset=preset, plan=plan, case1=c1, case2=c2, bisection=trace, alpha_star=alpha_star,
                    alpha_star_bracket=bracket, case3=c3, case3_rows=rows3, traffic=tr, traffic_duration=dur,
                    claims={}, timings=timings)
    ev.claims = claims(ev)
    ev.runtime_s = time.perf_counter() - t0
    return ev


def _case3_row(preset: Preset, res) -> dict:
    n = res.n_cav
    mg = min_gap(res.gap[:, res.cav])
    return {"min_gap": [float(x) for x in mg], "min_gap_all": float(np.min(mg)),
            "collision": None if res.collision is None else res.collision.to_dict(),
            "safe": bool(res.collision is None and np.min(mg) >= preset.gap_safe),
            "min_accel": float(np.min(res.a[:, 1:n + 1]))}


def _duration(preset: Preset, res) -> float:
    return oscillation_duration(res.t, res.v[:, res.upstream], preset.cruise_speed,
                                preset.case2.speed_threshold)


def claims(ev: Evaluation) -> dict:
    """The paper's claims with the paper's figure, ours, and whether it holds (``summary.json``)."""
    P = ev.preset
    grid, grid3 = ev.plan.alpha_grid, ev.plan.case3_grid
    hb = P.hard_brake
    # 1. smooth takeover
    mins = {s: float(np.min(r.a[:, r.cav])) for s, r in ev.case1.items()}
    events = {s: int(np.sum(hard_braking_events(r.a[:, r.cav], hb))) for s, r in ev.case1.items()}
    smooth = {"paper": "hard braking (< -3 m/s^2) with the direct takeover, none with the linear gradient",
              "ours": {"min_accel_direct": mins["direct"], "min_accel_linear": mins["linear"],
                       "min_accel_constant": mins["constant"], "hard_braking_events": events,
                       "threshold": hb},
              "holds": bool(mins["direct"] < hb <= mins["linear"])}
    # 2. string stability ODD
    targets = PRESET_TARGETS.get(P.name, {})
    lo_t, hi_t = targets.get("alpha_star_range", ALPHA_STAR_RANGE)
    safe_up_to = targets.get("safe_up_to", SAFE_UP_TO)
    a_star = ev.alpha_star
    odd = {"paper": PAPER["alpha_star"], "ours": a_star, "alpha_star_simulated": a_star,
           "bracket": list(ev.alpha_star_bracket), "resolution": ev.plan.bisection_tol,
           "theta_max_grid": {f"{a:g}": float(np.max(ev.case2[a].theta)) for a in grid},
           "target_range": [lo_t, hi_t], "holds": bool(np.isfinite(a_star) and lo_t <= a_star <= hi_t)}
    # 3. perceived safety: mean acceleration range of the CAVs, alpha_h = 0.3 vs 1
    mean_range = {a: float(np.mean(ev.case2[a].accel_range[1:])) for a in grid}
    red = {f"{a:g}": 1.0 - mean_range[a] / mean_range[1.0] for a in grid if a < 1.0}
    perceived = {"paper": PAPER["accel_range_reduction"], "ours": red["0.3"],
                 "accel_range_reduction": red["0.3"], "reduction_vs_alpha_1": red,
                 "mean_accel_range": {f"{a:g}": v for a, v in mean_range.items()},
                 "holds": bool(red["0.3"] >= MIN_ACCEL_RANGE_REDUCTION)}
    # 4. actual safety
    rows = ev.case3_rows
    max_safe = None
    for a in grid3:
        if not rows[a]["safe"]:
            break
        max_safe = a
    low_ok = all(rows[a]["safe"] for a in grid3 if a <= safe_up_to + 1e-9)
    actual = {"paper": PAPER["max_safe_alpha_h"], "ours": max_safe, "max_safe_alpha_h": max_safe,
              "gap_safe": P.gap_safe, "target_safe_up_to": safe_up_to,
              "min_gap": {f"{a:g}": rows[a]["min_gap_all"] for a in grid3},
              "collisions": [a for a in grid3 if rows[a]["collision"] is not None],
              "holds": bool(low_ok and not rows[1.0]["safe"])}
    # 5. traffic influence
    dur = ev.traffic_duration
    d_red = 1.0 - dur[0.0] / dur[1.0] if dur[1.0] > 0 else float("nan")
    traffic = {"paper": {"machine_s": PAPER["duration_machine"], "human_s": PAPER["duration_human"],
                         "duration_reduction": PAPER["duration_reduction"]},
               "ours": d_red, "duration_reduction": d_red,
               "duration_s": {f"{a:g}": v for a, v in dur.items()},
               "speed_threshold": P.case2.speed_threshold,
               "holds": bool(np.isfinite(d_red) and d_red >= MIN_DURATION_REDUCTION)}
    return {"smooth_takeover": smooth, "string_stability_odd": odd, "perceived_safety": perceived,
            "actual_safety": actual, "traffic_influence": traffic}


def _csv(header, rows) -> str:
    lines = [",".join(header)]
    for r in rows:
        lines.append(",".join("" if v is None else (repr(round(float(v), 10)) if not isinstance(v, str) else v)
                              for v in r))
    return "\n".join(lines) + "\n"


def tables(ev: Evaluation) -> dict:
    """CSV texts of the sweeps and the Case 1 trajectories, by file name."""
    from .output import trajectory_csv_text
    P = ev.preset
    n = P.n_cav
    out = {}
    for s, r in ev.case1.items():
        out[f"case1_{s}_trajectories.csv"] = trajectory_csv_text(r)
    pts = sorted(ev.case2.values(), key=lambda p: p.alpha_h)
    hdr = (["alpha_h", "stable"] + [f"theta_{i}_{i - 1}" for i in range(2, n + 1)]
           + [f"accel_range_{i}" for i in range(0, n + 1)] + [f"gap_range_{i}" for i in range(1, n + 1)])
    out["case2_odd.csv"] = _csv(hdr, [[p.alpha_h, str(p.stable).lower(), *p.theta, *p.accel_range, *p.gap_range]
                                      for p in pts])
    hdr3 = ["alpha_h", "safe", "collision_time"] + [f"min_gap_{i}" for i in range(1, n + 1)]
    rows3 = []
    for a, r in ev.case3.items():
        row = ev.case3_rows[a]
        rows3.append([a, str(row["safe"]).lower(), None if r.collision is None else r.collision.time,
                      *row["min_gap"]])
    out["case3_safety.csv"] = _csv(hdr3, rows3)
    out["traffic_influence.csv"] = _csv(["alpha_h", "duration_s", "max_upstream_speed_deviation"],
                                        [[a, ev.traffic_duration[a],
                                          float(np.max(np.abs(r.v[:, r.upstream] - P.cruise_speed)))]
                                         for a, r in ev.traffic.items()])
    return out


def summary(ev: Evaluation) -> dict:
    """The content of ``summary.json``."""
    return {"preset": ev.preset.name, "claims": ev.claims, "runtime_s": ev.runtime_s,
            "timings_s": ev.timings, "alpha_star_bisection": [[a, ok] for a, ok in ev.bisection]}


def reproduce(preset: Preset, out: Path, plots: bool = True,
              progress: Callable[[str], None] | None = None, plan: EvaluationPlan | None = None) -> dict:
    """Run :func:`evaluate` and write every file into ``out``; returns the summary.

    All files are rendered in memory first and then written atomically (nothing half-written).
    """
    from .report import report_markdown
    t0 = time.perf_counter()
    ev = evaluate(preset, plan, progress)
    files = {Path(out) / name: text for name, text in tables(ev).items()}
    if plots:
        from .plots import render_all
        _notify(progress, "figures")
        for name, png in render_all(ev).items():
            files[Path(out) / name] = png
    ev.runtime_s = time.perf_counter() - t0
    summ = summary(ev)
    files[Path(out) / "summary.json"] = json_text(summ)
    files[Path(out) / "REPORT.md"] = report_markdown(ev, figures=plots)
    commit_files(files)
    return summ
