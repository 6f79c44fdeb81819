"""Sensitivity of the reproduced claims to the key parameters of a preset.

Each key parameter is scaled by a factor (default 0.8 and 1.2) and the five evaluations of
:func:`hm_controller.studies.reproduce.evaluate` are run again; the figure of every claim is collected.
Run ``python -m hm_controller.studies.sensitivity`` to print the Markdown table (a few minutes).
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import sys

from .presets import Preset, get_preset
from ..validation import ParameterError
from .reproduce import evaluate

__all__ = ["PARAMETERS", "perturb", "claim_figures", "sensitivity", "markdown_table", "main"]

#: Key parameters: name -> description (with unit).
PARAMETERS = {
    "reaction_delay": "driver reaction delay [s]",
    "human.q_g": "human gap weight [1/m^2]",
    "human.q_v": "human speed-difference weight [1/(m/s)^2]",
    "machine.r": "machine control weight [1/(m/s^2)^2]",
    "human_headway": "human's desired time headway [s]",
    "case2.period": "Case 2 oscillation period [s]",
    "case3.decel": "Case 3 leader deceleration [m/s^2]",
}


def perturb(preset: Preset, name: str, factor: float) -> Preset:
    """Copy of ``preset`` with parameter ``name`` (a key of :data:`PARAMETERS`) scaled by ``factor``."""
    P = preset
    c = P.controller
    if name == "reaction_delay":
        return dc.replace(P, reaction_delay=P.reaction_delay * factor)
    if name in ("human.q_g", "human.q_v"):
        key = name.split(".")[1]
        return P.with_controller(human=dc.replace(c.human, **{key: getattr(c.human, key) * factor}))
    if name == "machine.r":
        return P.with_controller(machine=dc.replace(c.machine, r=c.machine.r * factor))
    if name == "human_headway":
        Q = dc.replace(P, human_headway=P.human_headway * factor)
        return Q.with_controller(human=dc.replace(c.human, gap_ref=Q.human_gap))
    if name == "case2.period":
        per = P.case2.period * factor
        n = P.case2.duration / P.case2.period
        return dc.replace(P, case2=dc.replace(P.case2, period=per, duration=n * per))
    if name == "case3.decel":
        return dc.replace(P, case3=dc.replace(P.case3, decel=P.case3.decel * factor))
    raise ParameterError(f"parameter must be one of {', '.join(PARAMETERS)}, got {name!r}")


def claim_figures(claims: dict) -> dict:
    """The headline figure of each claim and whether it holds."""
    c = claims
    return {
        "smooth_takeover": (c["smooth_takeover"]["ours"]["min_accel_direct"],
                            c["smooth_takeover"]["ours"]["min_accel_linear"], c["smooth_takeover"]["holds"]),
        "alpha_star": (c["string_stability_odd"]["alpha_star_simulated"], c["string_stability_odd"]["holds"]),
        "accel_range_reduction": (c["perceived_safety"]["accel_range_reduction"], c["perceived_safety"]["holds"]),
        "actual_safety": (c["actual_safety"]["min_gap"]["0"], c["actual_safety"]["min_gap"]["0.3"],
                          c["actual_safety"]["min_gap"]["1"], c["actual_safety"]["holds"]),
        "duration_reduction": (c["traffic_influence"]["duration_reduction"], c["traffic_influence"]["holds"]),
    }


def sensitivity(preset: Preset, names=tuple(PARAMETERS), factors=(0.8, 1.2), progress=None) -> list:
    """Rows ``(name, factor, claim_figures)``, the nominal preset first (factor 1)."""
    rows = [("nominal", 1.0, claim_figures(evaluate(preset).claims))]
    for name in names:
        for f in factors:
            if progress is not None:
                progress(f"{name} x{f}")
            rows.append((name, f, claim_figures(evaluate(perturb(preset, name, f)).claims)))
    return rows


def _yn(b):
    return "" if b else " ✗"


def markdown_table(rows) -> str:
    """Markdown table of :func:`sensitivity` rows (✗ marks a claim that does not hold)."""
    out = ["| parameter | factor | direct / linear min accel [m/s²] | α* | accel-range reduction | "
           "Case 3 min gap α_h = 0 / 0.3 / 1 [m] | duration reduction |",
           "| --- | --- | --- | --- | --- | --- | --- |"]
    for name, f, fig in rows:
        s, a, p, g, t = (fig["smooth_takeover"], fig["alpha_star"], fig["accel_range_reduction"],
                         fig["actual_safety"], fig["duration_reduction"])
        out.append(f"| {name} | {f:g} | {s[0]:.2f} / {s[1]:.2f}{_yn(s[2])} | {a[0]:.3f}{_yn(a[1])} | "
                   f"{100 * p[0]:.1f} %{_yn(p[1])} | {g[0]:.2f} / {g[1]:.2f} / {g[2]:.2f}{_yn(g[3])} | "
                   f"{100 * t[0]:.1f} %{_yn(t[1])} |")
    return "\n".join(out)


def main(argv=None) -> int:
    """Print the sensitivity table of a preset as Markdown on stdout."""
    ap = argparse.ArgumentParser(prog="python -m hm_controller.studies.sensitivity", description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="paper")
    ap.add_argument("--factors", type=float, nargs="+", default=[0.8, 1.2])
    ap.add_argument("--params", nargs="+", default=list(PARAMETERS))
    args = ap.parse_args(argv)
    try:
        rows = sensitivity(get_preset(args.preset), args.params, args.factors,
                           progress=lambda s: sys.stderr.write(s + "\n"))
    except ParameterError as exc:
        sys.stderr.write(f"error: {exc}\n")
        return 2
    sys.stdout.write(markdown_table(rows) + "\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
