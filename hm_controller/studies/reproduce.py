"""The paper's five evaluations (Section III.D) with one preset: runs, claims, files.

1. Smooth takeover (Case 1): linear gradient, constant 30 %, direct takeover.
2. String stability and ODD (Case 2): Θ (Eq. (67)) over a grid of ``alpha_h`` and
   ``alpha_star_simulated``, the largest ``alpha_h`` with every Θ < 1, by bisection to 0.005.
3. Perceived safety (Case 2): acceleration ranges; reduction at ``alpha_h = 0.3`` against 1.
4. Actual safety (Case 3): minimum gaps and collisions over ``alpha_h``.
5. Traffic influence (Case 2 burst): duration of the oscillation in the upstream IDM traffic.

:func:`evaluate` computes everything into an :class:`Evaluation`; :func:`reproduce` also writes
the CSVs, figures (:mod:`hm_controller.studies.plots`), ``summary.json`` and ``REPORT.md`` (:mod:`hm_controller.studies.report`), and,
beyond the paper, the vehicle-mismatch study (:mod:`hm_controller.studies.mismatch`:
``vehicle_mismatch.md``, a section of ``REPORT.md`` and ``summary.json``).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .presets import Preset, get_preset
from ..validation import ParameterError, check_positive
from ..sim.measures import (accel_range, eval_window, hard_braking_events, min_gap, oscillation_duration,
                       theta_pairs)
from ..files import commit_files
from ..sim.output import json_text
from .scenarios import CASE1_STRATEGIES, case1, case2, case3, run_scenario
from .robustness import (ALPHA_STAR_RANGE, MIN_ACCEL_RANGE_REDUCTION, MIN_DURATION_REDUCTION,  # noqa: F401
                         PRESET_TARGETS, SAFE_UP_TO, RobustnessPlan, odd_holds, perceived_holds, preset_targets,
                         safety_holds, smooth_holds, traffic_holds)

__all__ = ["PAPER", "BISECTION_TOL", "EvaluationPlan", "Case2Point", "Evaluation", "expected_runs",
           "case2_point", "bisect_alpha_star", "evaluate", "claims", "reproduce"]

log = logging.getLogger(__name__)

#: The paper's figures (Section III.D; docs/conventions.md, section 7.3).
PAPER = {"alpha_star": 0.327, "accel_range_reduction": 0.5323, "max_safe_alpha_h": 0.4,
         "duration_machine": 40.0, "duration_human": 100.0, "duration_reduction": 0.6}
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
    vehicle_mismatch : bool
        Also run the vehicle-mismatch study (:mod:`hm_controller.studies.mismatch`; its FMUs are
        built with gcc into the cache, :func:`~hm_controller.studies.mismatch.study_fmu_dir`).
    identify : bool
        Every run identifies its drivers online and adopts the estimate (docs/identification.md;
        the drivers are the belief, so nothing should change).
    """

    alpha_grid: tuple = tuple(round(0.1 * i, 1) for i in range(11))
    case3_grid: tuple = tuple(round(0.05 * i, 2) for i in range(21))
    traffic_alphas: tuple = (0.0, 0.3, 0.5, 1.0)
    bisection_tol: float = BISECTION_TOL
    fig5_alphas: tuple = (0.0, 0.2, 0.4, 0.6)
    fig7_alphas: tuple = (0.0, 0.3, 0.7, 1.0)
    fig8_alphas: tuple = (0.0, 0.3, 0.6, 1.0)
    fig9_alphas: tuple = (0.0, 0.3, 1.0)
    vehicle_mismatch: bool = True
    identify: bool = False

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
    robustness: dict = field(default_factory=dict)


def case2_point(preset: Preset, alpha_h: float, identify: bool = False) -> Case2Point:
    """Run Case 2 at ``alpha_h`` (without upstream traffic) and take its measures.

    Θ, acceleration range (leader and CAVs) and gap range (CAVs) over the last
    ``case2.eval_periods`` periods.
    """
    res = run_scenario(preset, case2(preset, alpha_h), n_upstream=0, identify=identify)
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


def expected_runs(plan: EvaluationPlan, plots: bool = True, robustness: RobustnessPlan | None = None) -> int:
    """Number of progress steps of :func:`reproduce` (bisection steps estimated for the largest
    spacing of the Case 2 grid)."""
    from .robustness import expected_runs as robustness_runs
    spacing = max(np.diff(plan.alpha_grid), default=1.0)
    n_bis = max(int(np.ceil(np.log2(spacing / plan.bisection_tol))), 0)
    mismatch = 0
    if plan.vehicle_mismatch:
        from .mismatch import RUNS_PER_VARIANT, default_variants
        mismatch = RUNS_PER_VARIANT * len(default_variants())
    from .sumo_toc import sumo_available
    return (len(CASE1_STRATEGIES) + len(plan.alpha_grid) + n_bis + len(plan.case3_grid)
            + len(plan.traffic_alphas) + mismatch + (1 if plots else 0) + (1 if sumo_available() else 0)
            + (robustness_runs(robustness) if robustness is not None else 0))


def _notify(progress, label):
    if progress is not None:
        progress(label)


def evaluate(preset: Preset, plan: EvaluationPlan | None = None,
             progress: Callable[[str], None] | None = None, robustness: RobustnessPlan | None = None,
             client=None, sweep_dir=None) -> Evaluation:
    """Run all five evaluations with ``preset``.

    Parameters
    ----------
    preset : Preset
        Parameters.
    plan : EvaluationPlan, optional
        Grids and figure selections (default :class:`EvaluationPlan`).
    progress : callable(str), optional
        Called once per simulation run with a label (for a progress bar).
    robustness : RobustnessPlan, optional
        Also test each claim over these ranges (:func:`assess_robustness`); ``None``: not.
    client : distributed.Client, optional
        Run the robustness sweeps there, committed under ``sweep_dir`` (else in this process).
    """
    plan = EvaluationPlan() if plan is None else plan
    grid = plan.alpha_grid
    t0 = time.perf_counter()
    timings = {}
    # 1. Case 1
    c1 = {}
    for s in CASE1_STRATEGIES:
        _notify(progress, f"case1 {s}")
        c1[s] = run_scenario(preset, case1(preset, s), n_upstream=0, identify=plan.identify)
    timings["case1"] = time.perf_counter() - t0
    # 2.-3. Case 2 grid and bisection
    t1 = time.perf_counter()
    c2 = {}
    for a in grid:
        _notify(progress, f"case2 alpha_h={a:g}")
        c2[a] = case2_point(preset, a, plan.identify)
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
            pt = case2_point(preset, a, plan.identify)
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
        c3[a] = run_scenario(preset, case3(preset, a), n_upstream=0, identify=plan.identify)
    rows3 = {a: _case3_row(preset, r) for a, r in c3.items()}
    timings["case3"] = time.perf_counter() - t1
    # 5. traffic influence
    t1 = time.perf_counter()
    tr = {}
    for a in plan.traffic_alphas:
        _notify(progress, f"traffic alpha_h={a:g}")
        tr[a] = run_scenario(preset, case2(preset, a, traffic=True), identify=plan.identify)
    dur = {a: _duration(preset, r) for a, r in tr.items()}
    timings["traffic"] = time.perf_counter() - t1
    ev = Evaluation(preset=preset, plan=plan, case1=c1, case2=c2, bisection=trace, alpha_star=alpha_star,
                    alpha_star_bracket=bracket, case3=c3, case3_rows=rows3, traffic=tr, traffic_duration=dur,
                    claims={}, timings=timings)
    ev.claims = claims(ev)
    if robustness is not None:
        t1 = time.perf_counter()
        ev.robustness = assess_robustness(ev, robustness, client=client, sweep_dir=sweep_dir, progress=progress)
        for name, rob in ev.robustness["claims"].items():
            ev.claims[name]["robustness"] = rob
        timings["robustness"] = time.perf_counter() - t1
    ev.runtime_s = time.perf_counter() - t0
    return ev


def assess_robustness(ev: Evaluation, rplan: RobustnessPlan, *, client=None, sweep_dir=None,
                      progress: Callable[[str], None] | None = None) -> dict:
    """Where each claim holds (:mod:`.robustness`): the sweeps over reaction delay and the driver
    population, the thresholds on the nominal runs, and Case 2 over the excitation period.

    Returns
    -------
    dict
        ``{"plan": ..., "population": ..., "claims": {name: robustness}}``; each robustness has
        one entry per dimension, ``summary`` (one sentence) and ``figure`` (its file name).
    """
    from dataclasses import asdict, replace
    from .robustness import (assess, dimension, population_description, robustness_specs, run_specs,
                             summary_line, threshold_dimensions)
    P = ev.preset
    if client is not None and get_preset(P.name) != P:
        raise ParameterError(f"robustness on a cluster needs the named preset {P.name!r} unchanged "
                             "(its runs are hmcacc simulate runs with --preset)")
    specs = robustness_specs(rplan, P.name)
    rows = run_specs(specs, preset=None if client is not None else P, client=client, out=sweep_dir,
                     progress=progress)
    dims = assess(rows, P)
    thr = threshold_dimensions(ev, rplan)
    for name in ("smooth_takeover", "actual_safety", "traffic_influence"):
        dims[name]["threshold"] = thr[name]
    dims["traffic_influence"]["amplitude"] = thr["traffic_amplitude"]
    # perceived safety over the excitation period: Case 2 of the preset with another period
    periods, reds, skipped = [], [], []
    for per in rplan.case2_periods:
        try:
            Pp = replace(P, case2=replace(P.case2, period=float(per)))
        except ParameterError:
            skipped.append(per)           # the evaluation window does not fit the run
            continue
        pts = {}
        for a in (0.3, 1.0):
            _notify(progress, f"robustness case2 period={per:g} alpha_h={a:g}")
            pts[a] = case2_point(Pp, a)
        ok = all(p.result.collision is None for p in pts.values())
        periods.append(float(per))
        reds.append(1.0 - float(np.mean(pts[0.3].accel_range[1:])) / float(np.mean(pts[1.0].accel_range[1:]))
                    if ok else float("nan"))
    dims["perceived_safety"]["period"] = dimension("period", "s", periods, [perceived_holds(r) for r in reds],
                                                   {"accel-range reduction 0.3 vs 1 [-]": reds},
                                                   MIN_ACCEL_RANGE_REDUCTION, skipped=skipped)
    out = {}
    for name, d in dims.items():
        out[name] = {**d, "summary": summary_line(d), "figure": f"robustness_{name}.png"}
    return {"plan": {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(rplan).items()},
            "population": population_description(rplan), "claims": out}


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
              "holds": smooth_holds(mins["direct"], mins["linear"], hb)}
    # 2. string stability ODD
    (lo_t, hi_t), safe_up_to = preset_targets(P.name)
    a_star = ev.alpha_star
    odd = {"paper": PAPER["alpha_star"], "ours": a_star, "alpha_star_simulated": a_star,
           "bracket": list(ev.alpha_star_bracket), "resolution": ev.plan.bisection_tol,
           "theta_max_grid": {f"{a:g}": float(np.max(ev.case2[a].theta)) for a in grid},
           "target_range": [lo_t, hi_t], "holds": odd_holds(a_star, (lo_t, hi_t))}
    # 3. perceived safety: mean acceleration range of the CAVs, alpha_h = 0.3 vs 1
    mean_range = {a: float(np.mean(ev.case2[a].accel_range[1:])) for a in grid}
    red = {f"{a:g}": 1.0 - mean_range[a] / mean_range[1.0] for a in grid if a < 1.0}
    perceived = {"paper": PAPER["accel_range_reduction"], "ours": red["0.3"],
                 "accel_range_reduction": red["0.3"], "reduction_vs_alpha_1": red,
                 "mean_accel_range": {f"{a:g}": v for a, v in mean_range.items()},
                 "holds": perceived_holds(red["0.3"])}
    # 4. actual safety
    rows = ev.case3_rows
    max_safe = None
    for a in grid3:
        if not rows[a]["safe"]:
            break
        max_safe = a
    actual = {"paper": PAPER["max_safe_alpha_h"], "ours": max_safe, "max_safe_alpha_h": max_safe,
              "gap_safe": P.gap_safe, "target_safe_up_to": safe_up_to,
              "min_gap": {f"{a:g}": rows[a]["min_gap_all"] for a in grid3},
              "collisions": [a for a in grid3 if rows[a]["collision"] is not None],
              "holds": safety_holds({a: rows[a]["safe"] for a in grid3}, safe_up_to)}
    # 5. traffic influence
    dur = ev.traffic_duration
    d_red = 1.0 - dur[0.0] / dur[1.0] if dur[1.0] > 0 else float("nan")
    traffic = {"paper": {"machine_s": PAPER["duration_machine"], "human_s": PAPER["duration_human"],
                         "duration_reduction": PAPER["duration_reduction"]},
               "ours": d_red, "duration_reduction": d_red,
               "duration_s": {f"{a:g}": v for a, v in dur.items()},
               "speed_threshold": P.case2.speed_threshold,
               "holds": traffic_holds(dur[0.0], dur[1.0])}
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
    from ..sim.output import trajectory_csv_text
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
    out = {"preset": ev.preset.name, "claims": ev.claims, "runtime_s": ev.runtime_s,
           "timings_s": ev.timings, "alpha_star_bisection": [[a, ok] for a, ok in ev.bisection]}
    if ev.robustness:
        out["robustness"] = {"plan": ev.robustness["plan"], "population": ev.robustness["population"]}
    return out


def reproduce(preset: Preset, out: Path, plots: bool = True,
              progress: Callable[[str], None] | None = None, plan: EvaluationPlan | None = None,
              drivers_evaluation: bool = False, robustness: RobustnessPlan | None = None,
              client=None) -> dict:
    """Run :func:`evaluate` and write every file into ``out``; returns the summary.

    ``drivers_evaluation`` adds the evaluation with drivers the machine did not model
    (:mod:`hm_controller.studies.driver_evaluation`): a section of ``REPORT.md``,
    ``drivers_evaluation.csv`` and the key ``drivers_evaluation`` of ``summary.json``. All files
    are rendered in memory first and then written atomically (nothing half-written);
    the robustness sweeps on a ``client`` commit their own tables under ``out/robustness_sweeps/``
    as they go (:func:`hm_controller.studies.sweep.run_sweep`: an interrupted run resumes there).
    """
    from .report import report_markdown
    t0 = time.perf_counter()
    plan = EvaluationPlan() if plan is None else plan
    ev = evaluate(preset, plan, progress, robustness=robustness, client=client,
                  sweep_dir=Path(out) / "robustness_sweeps")
    drv_rows = None
    if drivers_evaluation:
        from .driver_evaluation import evaluate_drivers
        t1 = time.perf_counter()
        drv_rows = evaluate_drivers(preset, progress=progress)
        ev.timings["drivers evaluation"] = time.perf_counter() - t1
    files = {Path(out) / name: text for name, text in tables(ev).items()}
    mismatch = None
    if plan.vehicle_mismatch:
        from .mismatch import mismatch_markdown, mismatch_table
        t1 = time.perf_counter()
        mismatch = mismatch_table(preset, progress=progress)
        ev.timings["vehicle_mismatch"] = time.perf_counter() - t1
        files[Path(out) / "vehicle_mismatch.md"] = mismatch_markdown(mismatch)
    # SUMO's CACC + ToC beside hmcacc's strategies, when SUMO is installed (docs/sumo.md)
    from .sumo_toc import reproduce_section, sumo_available
    if sumo_available():
        _notify(progress, "sumo-toc baseline")
    base_files, base_md, base = reproduce_section(preset)
    files.update({Path(out) / name: text for name, text in base_files.items()})
    if plots:
        from .plots import fig_robustness, render_all
        _notify(progress, "figures")
        for name, png in render_all(ev).items():
            files[Path(out) / name] = png
        for name, rob in (ev.robustness.get("claims", {}) if ev.robustness else {}).items():
            files[Path(out) / rob["figure"]] = fig_robustness(name, rob)
    ev.runtime_s = time.perf_counter() - t0
    summ = summary(ev)
    sections = [report_markdown(ev, figures=plots)]      # REPORT.md: the evaluation, then the extras
    if mismatch is not None:
        from .mismatch import json_rows
        summ["vehicle_mismatch"] = json_rows(mismatch)
        sections.append(mismatch_markdown(mismatch, level=2))
    if base is not None:
        summ["sumo_toc_baseline"] = base
        sections.append(base_md)
    if ev.plan.identify:
        summ["identify"] = True
        sections.append("Every run identified its drivers online and let the controller adopt the estimate "
                        "(`--identify`, docs/identification.md).")
    if drv_rows is not None:
        from .driver_evaluation import drivers_csv, drivers_section
        summ["drivers_evaluation"] = drv_rows
        files[Path(out) / "drivers_evaluation.csv"] = drivers_csv(drv_rows)
        sections.append(drivers_section(drv_rows))
    files[Path(out) / "summary.json"] = json_text(summ)
    files[Path(out) / "REPORT.md"] = "\n\n".join(sec.strip("\n") for sec in sections) + "\n"
    commit_files(files)
    return summ
