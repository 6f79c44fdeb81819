"""Where each of the paper's five claims holds: over reaction delay, thresholds, excitation period
and a population of drivers.

A claim of ``hmcacc reproduce`` (:func:`hm_controller.studies.reproduce.claims`) is measured at the
preset's tuned point. Its robustness is the same test (the predicates of this module, which the
nominal claims use too) repeated over

* the driver's **reaction delay** [s] (a grid);
* a **threshold** of the claim (hard braking [m/s²], safe gap [m], upstream speed deviation
  [m/s]), re-evaluated on the nominal runs;
* the Case 2 **excitation period** [s] (the analytic ``alpha*`` of the LTI model,
  :func:`hm_controller.verification.odd.alpha_star_point`, and the Case 2 runs);
* a **driver population**: true drivers apart from the machine's belief (docs/conventions.md,
  section 8.1), reaction delay uniform in ``delay_range`` and the weights ``q_v``, ``q_g``, ``r``
  log-normal around the preset's (median 1, ``sigma`` of the logarithm ``ln 1.5``: two thirds of
  the drivers within ×/÷ 1.5: "±50 %").

The runs over reaction delay and population are sweeps (:mod:`.sweep_spec`): every run is one
``hmcacc simulate``: through the API in this process (:func:`run_specs` without a client),
from ``hmcacc reproduce`` on a local Dask cluster with the tables committed under
``DIR/robustness_sweeps/`` as ``hmcacc sweep`` commits them (12 drivers by default, 200 with
``--robustness full``). Each dimension reports
the values, whether the claim holds at each, the fraction that holds, and the intervals where it
holds (``holds_on``).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..validation import ParameterError, check_int_range
from ..sim.measures import oscillation_duration, speed_deviation
from .sweep_spec import parse_spec

__all__ = ["ALPHA_STAR_RANGE", "MIN_ACCEL_RANGE_REDUCTION", "MIN_DURATION_REDUCTION", "RobustnessPlan",
           "SAFE_UP_TO", "PRESET_TARGETS", "preset_targets",
           "QUICK", "FULL", "smooth_holds", "odd_holds", "perceived_holds", "safety_holds", "traffic_holds",
           "dimension", "robustness_specs", "run_specs", "assess", "threshold_dimensions", "summary_line",
           "population_description", "expected_runs"]

log = logging.getLogger(__name__)

#: Calibration targets of the ``paper`` preset: what "holds" checks (docs/simulation.md).
ALPHA_STAR_RANGE = (0.30, 0.36)
MIN_ACCEL_RANGE_REDUCTION = 0.5
MIN_DURATION_REDUCTION = 0.6
#: Case 3 safety target of the ``paper`` preset: safe for every ``alpha_h`` up to this [-].
SAFE_UP_TO = 0.3
#: Targets of the presets whose string-stability and safety goals differ from the paper's: the
#: ``headway`` preset is calibrated for a band alpha* >= 0.5 with Case 3 safe up to there
#: (docs/simulation.md, "The headway preset"). Other presets use the paper's targets.
PRESET_TARGETS = {"headway": {"alpha_star_range": (0.5, 1.0), "safe_up_to": 0.5}}
#: ``alpha_h`` of the Case 3 runs that decide the actual-safety claim away from the tuned point.
SAFETY_ALPHAS = (0.0, 0.15, 0.3, 1.0)


def smooth_holds(min_direct: float, min_linear: float, hard_brake: float) -> bool:
    """Claim i: the direct takeover brakes harder than ``hard_brake`` [m/s²], the linear gradient not."""
    return bool(min_direct < hard_brake <= min_linear)


def preset_targets(name: str) -> tuple[tuple[float, float], float]:
    """The ``alpha*`` target range [-] and the Case 3 ``safe_up_to`` [-] of the preset ``name``
    (:data:`PRESET_TARGETS`, else the paper's :data:`ALPHA_STAR_RANGE` and :data:`SAFE_UP_TO`)."""
    targets = PRESET_TARGETS.get(name, {})
    return tuple(targets.get("alpha_star_range", ALPHA_STAR_RANGE)), targets.get("safe_up_to", SAFE_UP_TO)


def odd_holds(alpha_star, target: tuple[float, float] = ALPHA_STAR_RANGE) -> bool:
    """Claim ii: ``alpha*`` [-] within ``target`` (default :data:`ALPHA_STAR_RANGE`, around the
    paper's 0.327)."""
    return bool(alpha_star is not None and np.isfinite(alpha_star)
                and target[0] <= alpha_star <= target[1])


def perceived_holds(reduction) -> bool:
    """Claim iii: the CAVs' acceleration range at ``alpha_h = 0.3`` at least
    :data:`MIN_ACCEL_RANGE_REDUCTION` below that at ``alpha_h = 1``."""
    return bool(reduction is not None and np.isfinite(reduction) and reduction >= MIN_ACCEL_RANGE_REDUCTION)


def safety_holds(safe: dict, up_to: float = SAFE_UP_TO) -> bool:
    """Claim iv: ``{alpha_h: safe}`` safe for every ``alpha_h <= up_to`` [-] (default
    :data:`SAFE_UP_TO`) and unsafe at ``alpha_h = 1``."""
    return bool(all(ok for a, ok in safe.items() if a <= up_to + 1e-9) and not safe[1.0])


def traffic_holds(d_machine: float, d_human: float) -> bool:
    """Claim v: the upstream oscillation under machine control (``alpha_h = 0``) lasts at least
    :data:`MIN_DURATION_REDUCTION` less than under human control (``alpha_h = 1``) [s]."""
    return bool(d_human > 0 and 1.0 - d_machine / d_human >= MIN_DURATION_REDUCTION)


@dataclass(frozen=True)
class RobustnessPlan:
    """The ranges over which :func:`assess` tests the claims.

    Parameters
    ----------
    case1_delays : tuple of float
        Reaction delays [s] of the Case 1 runs.
    delays : tuple of float
        Reaction delays [s] of the Case 2, Case 3 and traffic runs and of the analytic ``alpha*``.
    periods : tuple of float
        Case 2 periods [s] of the analytic ``alpha*``.
    case2_periods : tuple of float
        Case 2 periods [s] of the simulated perceived-safety runs.
    hard_brakes, gap_safes, speed_thresholds : tuple of float
        Thresholds [m/s², m, m/s] re-evaluated on the nominal runs.
    population : int
        Number of drivers, >= 1 (the first ``m`` drivers of a population are those of a
        population of ``m``).
    seed : int
        Seed of the population.
    delay_range : (float, float)
        Reaction delay range [s] of the population (uniform).
    weight_sigma : float
        Standard deviation of the logarithm of the weight multipliers [-].
    """

    case1_delays: tuple = tuple(round(0.5 + 0.05 * i, 2) for i in range(15))
    delays: tuple = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2)
    periods: tuple = (10.0, 12.0, 15.0, 18.0, 21.0, 25.0, 30.0)
    case2_periods: tuple = (12.0, 15.0, 18.0, 21.0, 25.0)
    hard_brakes: tuple = (-2.0, -2.5, -3.0, -3.5, -4.0, -5.0)
    gap_safes: tuple = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0)
    speed_thresholds: tuple = (0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.5)
    population: int = 12
    seed: int = 2026
    delay_range: tuple = (0.5, 1.2)
    weight_sigma: float = math.log(1.5)

    def __post_init__(self):
        object.__setattr__(self, "population", check_int_range("population", self.population, 1))
        lo, hi = (float(x) for x in self.delay_range)
        if not 0.0 <= lo < hi:
            raise ParameterError(f"delay_range must be 0 <= low < high [s], got {self.delay_range!r}")
        if not self.weight_sigma > 0:
            raise ParameterError(f"weight_sigma must be > 0, got {self.weight_sigma!r}")


#: Default of ``hmcacc reproduce`` (about a minute of runs on one core).
QUICK = RobustnessPlan()
#: ``hmcacc reproduce --robustness full``: the 200-driver population.
FULL = RobustnessPlan(population=200)


def _population(plan: RobustnessPlan) -> dict:
    lo, hi = plan.delay_range
    rnd = {"reaction_delay": {"dist": "uniform", "low": float(lo), "high": float(hi)}}
    for k in ("q_v", "q_g", "r"):
        rnd[f"driver_scale.{k}"] = {"dist": "lognormal", "median": 1.0, "sigma": float(plan.weight_sigma)}
    return rnd


def robustness_specs(plan: RobustnessPlan, preset: str) -> dict:
    """The sweeps of :func:`assess` by name (``case1_delay``, ``case1_population``, ...)."""
    base = {"preset": preset}
    delay = {"reaction_delay": list(plan.delays)}
    pop = _population(plan)
    head = {"seed": plan.seed}
    mc = {"seed": plan.seed, "samples": plan.population}
    defs = {
        "case1_delay": ({"case": "case1", "n_upstream": 0}, {"strategy": ["direct", "linear"],
                                                             "reaction_delay": list(plan.case1_delays)}, None),
        "case1_population": ({"case": "case1", "n_upstream": 0}, {"strategy": ["direct", "linear"]}, pop),
        "case2_delay": ({"case": "case2", "n_upstream": 0}, {"alpha_h": [0.3, 1.0], **delay}, None),
        "case2_population": ({"case": "case2", "n_upstream": 0}, {"alpha_h": [0.3, 1.0]}, pop),
        "case3_delay": ({"case": "case3", "n_upstream": 0}, {"alpha_h": list(SAFETY_ALPHAS), **delay}, None),
        "case3_population": ({"case": "case3", "n_upstream": 0}, {"alpha_h": list(SAFETY_ALPHAS)}, pop),
        "traffic_delay": ({"case": "case2", "traffic": True}, {"alpha_h": [0.0, 1.0], **delay}, None),
        "traffic_population": ({"case": "case2", "traffic": True}, {"alpha_h": [0.0, 1.0]}, pop),
    }
    specs = {}
    for name, (fixed, grid, rnd) in defs.items():
        data = {"sweep": mc if rnd else head, "fixed": {**base, **fixed}, "grid": grid}
        if rnd:
            data["random"] = rnd
        specs[name] = parse_spec(data)
    specs["alpha_star_period"] = parse_spec({"sweep": {"kind": "alpha_star"}, "fixed": base,
                                             "grid": {"period": list(plan.periods)}})
    specs["alpha_star_delay"] = parse_spec({"sweep": {"kind": "alpha_star"}, "fixed": base, "grid": delay})
    return specs


def run_specs(specs: dict, *, preset=None, client=None, out=None,
              progress: Callable[[str], None] | None = None) -> dict:
    """Rows of every sweep, by name: in this process (with ``preset``, a :class:`Preset` object,
    in place of the named preset of the runs), or (``client``) on a Dask cluster with the
    sweeps committed under ``out/<name>/`` (:func:`hm_controller.studies.sweep.run_sweep`)."""
    from .sweep import execute_batch, run_sweep
    rows = {}
    for name, spec in specs.items():
        if client is None:
            got = []
            for r in spec.runs:
                got += execute_batch(spec.kind, [r], preset)
                if progress is not None:
                    progress(f"robustness {name} run {r.index}")
            rows[name] = got
        else:
            rows[name] = run_sweep(spec, out / name, client=client, progress=progress, plots=False).table.to_pylist()
        bad = [r for r in rows[name] if r["status"] != "ok"]
        if bad:
            log.warning("robustness %s: %d run(s) failed, e.g. %s", name, len(bad), bad[0]["error"])
    return rows


def _intervals(values, holds) -> list:
    """``[[lo, hi], ...]``: the runs of consecutive values (sorted) where the claim holds."""
    out, cur = [], None
    for v, h in sorted(zip(values, holds)):
        if h:
            cur = [v, v] if cur is None else [cur[0], v]
        elif cur is not None:
            out.append(cur)
            cur = None
    if cur is not None:
        out.append(cur)
    return out


def dimension(name: str, unit: str, values, holds, series: dict, reference=None, intervals: bool = True,
              **extra) -> dict:
    """One robustness dimension: ``values``, ``holds`` per value, the ``fraction`` that holds,
    ``holds_on`` (intervals), and the measure ``series`` ({label: [value per point]}) with the
    claim's ``reference`` line (a number or a ``[lo, hi]`` band) for the figure."""
    holds = [bool(h) for h in holds]
    d = {"parameter": name, "unit": unit, "values": list(values), "holds": holds,
         "fraction": float(np.mean(holds)) if holds else None, "n": len(holds),
         "series": {k: [None if v is None or not np.isfinite(v) else float(v) for v in vs] for k, vs in series.items()},
         "reference": reference}
    if intervals and values and all(isinstance(v, (int, float)) for v in values):
        d["holds_on"] = _intervals(list(values), holds)
        d["fails_on"] = _intervals(list(values), [not h for h in holds])
    d.update(extra)
    return d


def _get(row, key: str):
    return row["sample"] if key == "sample" else row[f"param.{key}"]


def _by(rows, *keys) -> dict:
    """Rows indexed by the tuple of their ``param.<key>`` values (``sample``: the sample number)."""
    return {tuple(_get(r, k) for k in keys): r for r in rows}


def _min_cav_accel(row) -> float:
    return float(min(row["min_accel"][1:])) if row["status"] == "ok" else float("nan")


def _reduction(row03, row1) -> float:
    if row03["status"] != "ok" or row1["status"] != "ok" or row03["collision"] or row1["collision"]:
        return float("nan")
    r03, r1 = np.mean(row03["accel_range"][1:]), np.mean(row1["accel_range"][1:])
    return float(1.0 - r03 / r1)


def _safe(row, gap_safe: float) -> bool:
    return bool(row["status"] == "ok" and row["collision"] is None and row["min_gap_cav"] >= gap_safe)


def _drivers(rows) -> list:
    """The population's drivers (sample order) as ``{key: value}`` of the drawn parameters."""
    seen = {}
    for r in sorted(rows, key=lambda r: r["sample"]):
        seen.setdefault(r["sample"], {k[6:]: v for k, v in r.items()
                                      if k == "param.reaction_delay" or k.startswith("param.driver_scale.")})
    return list(seen.values())


def _order(dim: str) -> str:
    return "sample" if dim == "driver_population" else "reaction_delay"


def _xs(rows, dim: str) -> list:
    """The x values of a dimension: the delays of the grid, or each driver's delay (sample order)."""
    if dim == "driver_population":
        return [d["reaction_delay"] for d in _drivers(rows)]
    return sorted({r["param.reaction_delay"] for r in rows})


def _pairs(rows, key: str, a, b, dim: str):
    """``[(x, row at key=a, row at key=b)]`` for each point of the dimension."""
    order = _order(dim)
    idx = _by(rows, key, order)
    ks = sorted({_get(r, order) for r in rows})
    return [(x, idx[(a, k)], idx[(b, k)]) for x, k in zip(_xs(rows, dim), ks)]


def _pop_extra(rows, dim: str) -> dict:
    """What a population dimension adds: no intervals (its delays are random), the drivers."""
    return {"intervals": False, "drivers": _drivers(rows)} if dim == "driver_population" else {}


def _nan_unless(ok: bool, value) -> float:
    """``value`` where a run counts, NaN where it does not."""
    return value if ok else float("nan")


def _assess_smooth_takeover(rows: dict, preset) -> dict:
    """i) Case 1: the linear takeover brakes less hard than the direct one, per dimension."""
    out, hb = {}, preset.hard_brake
    for dim, key in (("reaction_delay", "case1_delay"), ("driver_population", "case1_population")):
        pts = _pairs(rows[key], "strategy", "direct", "linear", dim)
        md = [_min_cav_accel(d) for _, d, _ in pts]
        ml = [_min_cav_accel(l_) for _, _, l_ in pts]
        holds = [smooth_holds(a, b, hb) for a, b in zip(md, ml)]
        out[dim] = dimension("reaction_delay", "s", [p[0] for p in pts], holds,
                             {"min accel direct [m/s²]": md, "min accel linear [m/s²]": ml}, hb,
                             **_pop_extra(rows[key], dim))
    return out


def _assess_string_stability(rows: dict, preset) -> dict:
    """ii) The analytic α* over period and delay, and the simulated Θ of the driver population."""
    out = {}
    for dim, key, par, unit in (("period", "alpha_star_period", "period", "s"),
                                ("reaction_delay", "alpha_star_delay", "reaction_delay", "s")):
        rs = sorted(rows[key], key=lambda r: r[f"param.{par}"])
        stars = [r["alpha_star"] if r["status"] == "ok" else None for r in rs]
        out[dim] = dimension(
            par, unit, [r[f"param.{par}"] for r in rs], [odd_holds(a) for a in stars],
            {"analytic α* [-]": [float("nan") if a is None else a for a in stars]}, list(ALPHA_STAR_RANGE),
            method="analytic alpha* of the LTI model at the excitation frequency (verification/odd.py)")
    pop2 = _by(rows["case2_population"], "alpha_h", "sample")
    xs = _xs(rows["case2_population"], "driver_population")
    r03 = [pop2[(0.3, j)] for j in range(len(xs))]
    ok = [r["status"] == "ok" for r in r03]
    stable = [g and r["collision"] is None and bool(r["string_stable"]) for r, g in zip(r03, ok)]
    out["driver_population"] = dimension(
        "reaction_delay", "s", xs, stable,
        {"Θ_max at α_h = 0.3 [-]": [_nan_unless(g and r["theta_max"] is not None, r["theta_max"])
                                    for r, g in zip(r03, ok)]}, 1.0,
        method="every Θ < 1 in the simulated Case 2 at α_h = 0.3 (below the paper's α* = 0.327)",
        **_pop_extra(rows["case2_population"], "driver_population"))
    return out


def _assess_perceived_safety(rows: dict, preset) -> dict:
    """iii) Case 2: the acceleration range at α_h 0.3 against 1, per dimension."""
    out = {}
    for dim, key in (("reaction_delay", "case2_delay"), ("driver_population", "case2_population")):
        pts = _pairs(rows[key], "alpha_h", 0.3, 1.0, dim)
        red = [_reduction(a, b) for _, a, b in pts]
        extra = _pop_extra(rows[key], dim)
        extra["undecided"] = [not np.isfinite(r) for r in red]          # a run collided or failed
        out[dim] = dimension("reaction_delay", "s", [p[0] for p in pts], [perceived_holds(r) for r in red],
                             {"accel-range reduction 0.3 vs 1 [-]": red}, MIN_ACCEL_RANGE_REDUCTION, **extra)
    return out


def _assess_actual_safety(rows: dict, preset) -> dict:
    """iv) Case 3: no collision and the minimum gap above the safety threshold, per dimension."""
    out, gs = {}, preset.gap_safe
    for dim, key in (("reaction_delay", "case3_delay"), ("driver_population", "case3_population")):
        idx = _by(rows[key], "alpha_h", _order(dim))
        ks = sorted({k[1] for k in idx})
        holds = [safety_holds({a: _safe(idx[(a, k)], gs) for a in SAFETY_ALPHAS}) for k in ks]
        series = {f"min gap α_h = {a:g} [m]": [_nan_unless(idx[(a, k)]["status"] == "ok", idx[(a, k)]["min_gap_cav"])
                                              for k in ks] for a in (0.3, 1.0)}
        out[dim] = dimension("reaction_delay", "s", _xs(rows[key], dim), holds, series, gs,
                             alphas=list(SAFETY_ALPHAS), **_pop_extra(rows[key], dim))
    return out


def _assess_traffic_influence(rows: dict, preset) -> dict:
    """v) The upstream oscillation lasts shorter with the machine than with humans, per dimension."""
    out = {}
    for dim, key in (("reaction_delay", "traffic_delay"), ("driver_population", "traffic_population")):
        pts = _pairs(rows[key], "alpha_h", 0.0, 1.0, dim)
        # a collision ends a run: its duration says nothing, the claim is not shown there
        ok = [all(r["status"] == "ok" and r["collision"] is None for r in (m, h)) for _, m, h in pts]
        series = {}
        for label, col in (("duration", "oscillation_duration"), ("peak dev", "upstream_speed_dev_peak")):
            unit = "s" if label == "duration" else "m/s"
            for j, a in ((1, 0), (2, 1)):
                series[f"{label} α_h = {a} [{unit}]"] = [_nan_unless(g, p[j][col]) for p, g in zip(pts, ok)]
        d0, d1 = series["duration α_h = 0 [s]"], series["duration α_h = 1 [s]"]
        extra = _pop_extra(rows[key], dim)
        extra["undecided"] = [not g for g in ok]          # a run collided or failed
        out[dim] = dimension("reaction_delay", "s", [p[0] for p in pts],
                             [g and traffic_holds(a, b) for a, b, g in zip(d0, d1, ok)], series, None, **extra)
    return out


#: The claims and the function that assesses each over its dimensions.
_ASSESSMENTS = {"smooth_takeover": _assess_smooth_takeover, "string_stability_odd": _assess_string_stability,
                "perceived_safety": _assess_perceived_safety, "actual_safety": _assess_actual_safety,
                "traffic_influence": _assess_traffic_influence}


def assess(rows: dict, preset) -> dict:
    """Robustness dimensions of each claim from the rows of :func:`run_specs` (thresholds and the
    simulated periods are added by the caller, :func:`threshold_dimensions`)."""
    return {claim: f(rows, preset) for claim, f in _ASSESSMENTS.items()}


def threshold_dimensions(ev, plan: RobustnessPlan) -> dict:
    """The thresholds of claims i, iv and v re-evaluated on the nominal runs of an
    :class:`~hm_controller.studies.reproduce.Evaluation`, and the traffic amplitude."""
    P = ev.preset
    out = {}
    md = float(np.min(ev.case1["direct"].a[:, ev.case1["direct"].cav]))
    ml = float(np.min(ev.case1["linear"].a[:, ev.case1["linear"].cav]))
    out["smooth_takeover"] = dimension("hard_brake", "m/s²", list(plan.hard_brakes),
                                       [smooth_holds(md, ml, t) for t in plan.hard_brakes],
                                       {"min accel direct [m/s²]": [md] * len(plan.hard_brakes),
                                        "min accel linear [m/s²]": [ml] * len(plan.hard_brakes),
                                        "threshold [m/s²]": list(plan.hard_brakes)},
                                       None)
    rows = ev.case3_rows
    holds, max_safe = [], []
    for g in plan.gap_safes:
        safe = {a: bool(r["collision"] is None and r["min_gap_all"] >= g) for a, r in rows.items()}
        holds.append(safety_holds(safe))
        ms = None
        for a in sorted(safe):
            if not safe[a]:
                break
            ms = a
        max_safe.append(ms)
    out["actual_safety"] = dimension("gap_safe", "m", list(plan.gap_safes), holds,
                                     {"largest safe α_h [-]": [float("nan") if m is None else m for m in max_safe]},
                                     None)
    tr = ev.traffic
    dur = {a: [oscillation_duration(r.t, r.v[:, r.upstream], P.cruise_speed, th) for th in plan.speed_thresholds]
           for a, r in tr.items()}
    out["traffic_influence"] = dimension(
        "speed_threshold", "m/s", list(plan.speed_thresholds),
        [traffic_holds(d0, d1) for d0, d1 in zip(dur[0.0], dur[1.0])],
        {f"duration α_h = {a:g} [s]": v for a, v in dur.items()}, None)
    amp = {}
    for a, r in tr.items():
        peak, rms = speed_deviation(r.v[:, r.upstream], P.cruise_speed)
        amp[f"{a:g}"] = {"peak": peak, "rms": rms}
    out["traffic_amplitude"] = {"by_alpha_h": amp, "unit": "m/s",
                                "peak_reduction": 1.0 - amp["0"]["peak"] / amp["1"]["peak"],
                                "rms_reduction": 1.0 - amp["0"]["rms"] / amp["1"]["rms"]}
    return out


def summary_line(rob: dict) -> str:
    """One sentence: the fraction of each dimension where a claim holds, with its intervals."""
    parts = []
    for dim, d in rob.items():
        if not isinstance(d, dict) or "holds" not in d:
            continue
        k = sum(d["holds"])
        s = f"{dim.replace('_', ' ')} {k}/{d['n']}"
        if "holds_on" in d:
            def fmt(iv):
                return ", ".join(f"{lo:g}–{hi:g}" if lo != hi else f"{lo:g}" for lo, hi in iv) + f" {d['unit']}"
            s += f" (holds on {fmt(d['holds_on'])}" if d["holds_on"] else " (holds nowhere"
            s += f"; fails on {fmt(d['fails_on'])})" if d["fails_on"] else ")"
        parts.append(s)
    return "; ".join(parts)


def expected_runs(plan: RobustnessPlan) -> int:
    """Number of runs of :func:`robustness_specs` and of the Case 2 period runs."""
    n, d = plan.population, len(plan.delays)
    return (2 * (len(plan.case1_delays) + n) + 2 * (d + n) + len(SAFETY_ALPHAS) * (d + n) + 2 * (d + n)
            + len(plan.periods) + d + 2 * len(plan.case2_periods))


def population_description(plan: RobustnessPlan) -> dict:
    """The population as written in ``summary.json``."""
    return {"drivers": plan.population, "seed": plan.seed, "reaction_delay_uniform_s": list(plan.delay_range),
            "weights": "q_v, q_g, r multipliers log-normal, median 1, sigma of the log "
                       f"{plan.weight_sigma:.4f} (ln 1.5: two thirds within x/÷ 1.5)",
            "belief": "the preset's human weights (the machine does not know the true driver)"}
