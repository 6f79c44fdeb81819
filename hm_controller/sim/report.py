"""``REPORT.md`` of ``hmcacc reproduce``: the claims table and the definitions of the measures."""

from __future__ import annotations

import math

__all__ = ["claims_table", "report_markdown"]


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


def report_markdown(ev, figures: bool = True) -> str:
    """The text of ``REPORT.md`` for an :class:`~hm_controller.sim.reproduce.Evaluation`."""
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


#: Figure files written by :func:`hm_controller.sim.plots.render_all`.
FIGURE_NAMES = ("fig3_takeover.png", "fig4_composition.png", "fig5_gaps_alpha.png", "fig6_odd.png",
                "fig7_accel_range.png", "fig8_gap_distribution.png", "fig9_traffic.png")
