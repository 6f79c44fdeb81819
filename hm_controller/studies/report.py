"""``REPORT.md`` of ``hmcacc reproduce``: the claims table and the definitions of the measures."""

from __future__ import annotations

import math

__all__ = ["claims_table", "robustness_markdown", "report_markdown"]


def _f(x, nd=3) -> str:
    if x is None:
        return "—"
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    return f"{x:.{nd}f}"


def claims_table(claims: dict) -> str:
    """Markdown table: claim, paper's figure, ours, holds."""
    c = claims
    s, o, p, a, t = (c["smooth_takeover"], c["string_stability_odd"], c["perceived_safety"],
                     c["actual_safety"], c["traffic_influence"])
    ok = {True: "yes", False: "**no**"}
    lo_t, hi_t = o.get("target_range", (0.30, 0.36))
    safe_to = a.get("target_safe_up_to", 0.3)
    rows = [
        ("i) smooth takeover (Case 1): no hard braking with the linear gradient, hard braking with the direct takeover",
         "qualitative (Figs. 3–4)",
         f"min accel: direct {_f(s['ours']['min_accel_direct'], 2)}, linear {_f(s['ours']['min_accel_linear'], 2)}, "
         f"constant 30 % {_f(s['ours']['min_accel_constant'], 2)} m/s² (threshold {s['ours']['threshold']})",
         ok[s["holds"]]),
        ("ii) string stability (Case 2): every Θ < 1 for α_h below α*",
         f"α* = {o['paper']}", f"α* = {_f(o['alpha_star_simulated'], 4)} (bracket {_f(o['bracket'][0], 4)}–"
         f"{_f(o['bracket'][1], 4)}); target {lo_t:.2f}–{hi_t:.2f}", ok[o["holds"]]),
        ("iii) perceived safety (Case 2): acceleration range reduced by the machine (α_h = 0.3 vs 1)",
         f"{100 * p['paper']:.2f} %", f"{100 * p['accel_range_reduction']:.2f} % (target ≥ 50 %)", ok[p["holds"]]),
        (f"iv) actual safety (Case 3): no collision, min gap above the threshold for α_h ≤ {safe_to:g}; violated at "
         "α_h = 1",
         f"safe for α_h < {a['paper']}", f"largest safe α_h on the grid: {_f(a['max_safe_alpha_h'], 2)}; "
         f"min gap at α_h = 0 / 0.3 / 1: {_f(a['min_gap']['0'], 2)} / {_f(a['min_gap']['0.3'], 2)} / "
         f"{_f(a['min_gap']['1'], 2)} m (threshold {a['gap_safe']} m)", ok[a["holds"]]),
        ("v) traffic influence (Case 2 burst): upstream oscillation shorter under machine control",
         f"{t['paper']['machine_s']:.0f} s vs {t['paper']['human_s']:.0f} s (−{100 * t['paper']['duration_reduction']:.0f} %)",
         f"{_f(t['duration_s']['0'], 1)} s vs {_f(t['duration_s']['1'], 1)} s "
         f"(−{100 * t['duration_reduction']:.1f} %; target ≥ 60 %)", ok[t["holds"]]),
    ]
    out = ["| claim | paper | ours | holds |", "| --- | --- | --- | --- |"]
    out += [f"| {a} | {b} | {c_} | {d} |" for a, b, c_, d in rows]
    return "\n".join(out)


DEFINITIONS = """\
## Measures (definitions)

- **Θ** (Eq. (67)), per CAV pair `i = 2..n`: `‖g̃_i‖₂ / ‖g̃_{i−1}‖₂` over the last
  `eval_periods` periods of the continuous sinusoid, with `g̃_i` the gap's deviation from its
  equilibrium (the initial gap; docs/conventions.md, section 7.1). `α*` is the largest `α_h` with every Θ < 1,
  found by a grid (step 0.1) and a bisection to 0.005; we report the largest value found stable.
- **Acceleration range** (perceived safety): `max a − min a` per vehicle over the same window;
  the reduction is `1 − mean_CAV range(α_h) / mean_CAV range(α_h = 1)`.
- **Minimum gap** and **collision** (actual safety, Case 3): the smallest gap of any CAV over the
  run; a gap ≤ 0 is a collision and ends the run. "Safe" = no collision and minimum gap ≥ `gap_safe`.
- **Hard braking**: acceleration below `hard_brake` (−3 m/s²); an episode counts once.
- **Oscillation duration** (traffic influence): over the upstream IDM vehicles, the time between
  the first and the last step at which any of them deviates from the cruise speed by more than
  `speed_threshold`; the leader's burst is `traffic_periods` periods of the Case 2 sinusoid.
  Machine control is `α_h = 0`, human control `α_h = 1`.
"""


_CLAIM_TITLES = {"smooth_takeover": "i) smooth takeover", "string_stability_odd": "ii) string stability (α*)",
                 "perceived_safety": "iii) perceived safety", "actual_safety": "iv) actual safety",
                 "traffic_influence": "v) traffic influence"}
_DIM_NAMES = {"reaction_delay": "reaction delay", "driver_population": "driver population",
              "period": "excitation period", "threshold": "threshold"}


def _intervals(iv, unit) -> str:
    return ", ".join(f"{lo:g}–{hi:g}" if lo != hi else f"{lo:g}" for lo, hi in iv) + f" {unit}"


def _robustness_row(name: str, key: str, d: dict) -> str:
    """One row of the robustness table: a claim over one dimension."""
    k = sum(d["holds"])
    if "holds_on" in d:
        where = _intervals(d["holds_on"], d["unit"]) if d["holds_on"] else "—"
        fails = _intervals(d["fails_on"], d["unit"]) if d["fails_on"] else "—"
    else:
        where = fails = "drivers: see the figure"
    n_und = sum(d.get("undecided", []))
    if n_und:
        fails += f" ({n_und} with a collision: not shown, counted as failing)"
    dim = f"threshold `{d['parameter']}`" if key == "threshold" else _DIM_NAMES.get(key, key)
    return (f"| {_CLAIM_TITLES.get(name, name)} | {dim} | {k}/{d['n']} ({100 * k / max(d['n'], 1):.0f} %) "
            f"| {where} | {fails} |")


def _dimensions(rob: dict):
    """``(claim, dimension, record)`` of every assessed dimension."""
    for name, r in rob["claims"].items():
        for key, d in r.items():
            if isinstance(d, dict) and "holds" in d:
                yield name, key, d


def _traffic_amplitude_lines(t: dict) -> list:
    """The traffic claim's amplitudes and its durations by speed threshold."""
    amp = t.get("amplitude")
    if not amp:
        return []
    a0, a1 = amp["by_alpha_h"]["0"], amp["by_alpha_h"]["1"]
    lines = [f"Traffic influence, amplitude of the upstream speed deviation: peak {a0['peak']:.2f} m/s under "
             f"machine control vs {a1['peak']:.2f} m/s under human control (−{100 * amp['peak_reduction']:.0f} %), "
             f"RMS {a0['rms']:.3f} vs {a1['rms']:.3f} m/s (−{100 * amp['rms_reduction']:.0f} %); "
             "other α_h: " + ", ".join(f"{a}: peak {v['peak']:.2f}, RMS {v['rms']:.3f}"
                                       for a, v in amp["by_alpha_h"].items() if a not in ("0", "1")) + " m/s.", ""]
    th = t.get("threshold")
    if th:
        lines += ["Oscillation duration [s] by speed threshold:", "",
                  "| threshold [m/s] | " + " | ".join(k.split(" [")[0] for k in th["series"]) + " | holds |",
                  "| --- |" + " --- |" * (len(th["series"]) + 1)]
        for i, v in enumerate(th["values"]):
            lines.append(f"| {v:g} | " + " | ".join(f"{ys[i]:.1f}" for ys in th["series"].values())
                         + f" | {'yes' if th['holds'][i] else '**no**'} |")
        lines.append("")
    return lines


def robustness_markdown(rob: dict, figures: bool = True) -> str:
    """The robustness section of ``REPORT.md``: per claim, where it holds and where it fails."""
    pop = rob["population"]
    lines = ["## Robustness: where each claim holds", "",
             f"Each claim's test repeated over the driver's reaction delay, the claim's threshold (on the "
             f"nominal runs), the Case 2 excitation period and a population of {pop['drivers']} true drivers "
             f"apart from the machine's belief: reaction delay uniform in {pop['reaction_delay_uniform_s']} s, "
             f"{pop['weights']} (seed {pop['seed']}). α* over period and delay is the analytic α* of the LTI "
             "model; everything else is simulated (one `hmcacc simulate` run per point; "
             "`hmcacc reproduce --robustness full` runs 200 drivers on a Dask cluster).", ""]
    lines += ["| claim | dimension | holds | where it holds | where it fails |", "| --- | --- | --- | --- | --- |"]
    lines += [_robustness_row(name, key, d) for name, key, d in _dimensions(rob)]
    lines.append("")
    lines += _traffic_amplitude_lines(rob["claims"].get("traffic_influence", {}))
    fails = [f"{_CLAIM_TITLES.get(n, n)} ({_DIM_NAMES.get(k, k)} {sum(d['holds'])}/{d['n']})"
             for n, k, d in _dimensions(rob) if d["n"] and sum(d["holds"]) < d["n"]]
    if fails:
        lines += ["Where the claims fail: " + "; ".join(fails) + ".", ""]
    if figures:
        lines += [f"![{r['figure']}]({r['figure']})" for r in rob["claims"].values()] + [""]
    return "\n".join(lines)


def report_markdown(ev, figures: bool = True) -> str:
    """The text of ``REPORT.md`` for an :class:`~hm_controller.studies.reproduce.Evaluation`."""
    P = ev.preset
    ctrl = P.controller
    lines = [f"# Reproduction of the paper's evaluation (preset `{P.name}`)", "",
             f"Run time: {ev.runtime_s:.1f} s ("
             + ", ".join(f"{k} {v:.1f} s" for k, v in ev.timings.items()) + ").", "",
             claims_table(ev.claims), "",
             "Other authority pairs (acceleration-range reduction against α_h = 1): "
             + ", ".join(f"α_h = {a}: {100 * v:.1f} %" for a, v in ev.claims["perceived_safety"]["reduction_vs_alpha_1"].items())
             + ".", "",
             "Upstream oscillation duration over α_h: "
             + ", ".join(f"{a}: {v:.1f} s" for a, v in ev.claims["traffic_influence"]["duration_s"].items()) + ".", "",
             *([robustness_markdown(ev.robustness, figures), ""] if getattr(ev, "robustness", None) else []),
             DEFINITIONS, "## Parameters", "",
             f"- controller: dt = {ctrl.dt} s, K = {ctrl.horizon}; human {ctrl.human}; machine {ctrl.machine}; "
             f"constraints {ctrl.constraints}",
             f"- driver reaction delay {P.reaction_delay} s, V2V delay {P.v2v_delay} step(s), packet loss {P.packet_loss}, "
             f"actuator lag {P.actuator_lag} s, vehicle limits [{P.a_min_veh}, {P.a_max_veh}] m/s², length {P.vehicle_length} m",
             f"- {P.n_cav} CAVs, {P.n_upstream} upstream IDM vehicles {P.idm}; cruise speed {P.cruise_speed} m/s",
             f"- cases: {P.case1}; {P.case2}; {P.case3}", ""]
    if figures:
        lines += ["## Figures", ""] + [f"![{name}]({name})" for name in FIGURE_NAMES] + [""]
    return "\n".join(lines)


#: Figure files written by :func:`hm_controller.studies.plots.render_all`.
FIGURE_NAMES = ("fig3_takeover.png", "fig4_composition.png", "fig5_gaps_alpha.png", "fig6_odd.png",
                "fig7_accel_range.png", "fig8_gap_distribution.png", "fig9_traffic.png")
