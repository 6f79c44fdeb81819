"""Evaluation of the shared controller with drivers it did not model (docs/identification.md, section 7).

For true drivers whose ``q_v``, ``q_g`` and ``r`` are each the preset's × 0.3 and × 3, whose
``gap_ref`` is × 0.6 and × 1.4, and for an IDM driver (outside Theorem 1's model class), three
machines are compared:

* ``believed``: the machine keeps the preset's belief about its driver;
* ``identified``: it identifies the driver online and adopts the estimate (``identify=True``,
  :mod:`hm_controller.identify.identifier`);
* ``matched``: its belief is the true driver's weights (``model_scale = driver_scale``; none for
  IDM).

Measures: Case 1 minimum acceleration of the CAVs [m/s^2] for the direct and the linear takeover;
Case 3 minimum gap of the CAVs [m] at ``alpha_h`` 0, 0.3 and 1 (``None`` with a collision); Case 2
Θ_max at ``alpha_h = 0.3`` over the last ``eval_periods`` periods of a run of
:data:`CASE2_DURATION` seconds (the preset's 144 s is too short for a mismatched driver to
settle, docs/conventions.md, section 7.1).
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from ..sim.measures import eval_window, theta_pairs
from .presets import Preset
from .scenarios import make_scenario, run_scenario

__all__ = ["EVAL_DRIVERS", "CONDITIONS", "CASE2_DURATION", "evaluate_drivers", "expected_driver_runs",
           "drivers_table", "drivers_section", "drivers_csv"]

#: The true drivers: label -> ``driver_scale`` (``"idm"``: the IDM driver).
EVAL_DRIVERS = {"q_v × 0.3": {"q_v": 0.3}, "q_v × 3": {"q_v": 3.0}, "q_g × 0.3": {"q_g": 0.3},
                "q_g × 3": {"q_g": 3.0}, "r × 0.3": {"r": 0.3}, "r × 3": {"r": 3.0},
                "gap_ref × 0.6": {"gap_ref": 0.6}, "gap_ref × 1.4": {"gap_ref": 1.4}, "IDM": "idm"}
#: The machines compared.
CONDITIONS = ("believed", "identified", "matched")
#: Duration of the Case 2 runs [s].
CASE2_DURATION = 216.0
#: The measures of one row, in table order.
MEASURES = ("case1_min_accel_direct", "case1_min_accel_linear", "case3_min_gap_0", "case3_min_gap_0.3",
            "case3_min_gap_1", "case2_theta_max")


def _kw(driver, condition: str) -> dict | None:
    if driver == "idm":
        if condition == "matched":
            return None
        kw = {"driver": "idm"}
    else:
        kw = {"driver_scale": driver}
        if condition == "matched":
            kw["model_scale"] = driver
    if condition == "identified":
        kw["identify"] = True
    return kw


def _row(preset: Preset, kw: dict, progress, case2_duration: float) -> dict:
    out = {}
    for strat in ("direct", "linear"):
        res = run_scenario(preset, make_scenario(preset, "case1", strategy=strat), **kw)
        out[f"case1_min_accel_{strat}"] = float(np.min(res.a[:, res.cav]))
        progress(f"drivers case1 {strat}")
    for a in (0.0, 0.3, 1.0):
        res = run_scenario(preset, make_scenario(preset, "case3", alpha_h=a), **kw)
        out[f"case3_min_gap_{a:g}"] = None if res.collision is not None else float(np.min(res.gap[:, res.cav]))
        progress(f"drivers case3 alpha_h={a:g}")
    res = run_scenario(preset, make_scenario(preset, "case2", alpha_h=0.3, duration=case2_duration), **kw)
    c2 = preset.case2
    w = eval_window(res.t, res.t[-1], min(c2.eval_periods * c2.period, res.t[-1]))
    th = theta_pairs(res.gap[w, res.cav], res.gap_equilibrium) if res.collision is None else np.zeros(0)
    out["case2_theta_max"] = float(np.max(th)) if th.size else None
    progress("drivers case2")
    return out


def evaluate_drivers(preset: Preset, drivers: dict | None = None,
                     progress: Callable[[str], None] | None = None, case2_duration: float | None = None) -> list:
    """Run the evaluation of the module docstring.

    Parameters
    ----------
    preset : Preset
        Parameters (its human weights are the belief and the base of the multipliers).
    drivers : dict, optional
        ``{label: driver_scale or "idm"}`` (default :data:`EVAL_DRIVERS`).
    progress : callable(str), optional
        Called once per simulation run.
    case2_duration : float, optional
        Duration of the Case 2 runs [s] (default :data:`CASE2_DURATION`).

    Returns
    -------
    list of dict
        One row per driver and condition: ``driver``, ``condition`` and the :data:`MEASURES`
        (``None`` where the condition does not apply or a run collided).
    """
    prog = progress or (lambda label: None)
    dur = CASE2_DURATION if case2_duration is None else case2_duration
    rows = []
    for label, drv in (EVAL_DRIVERS if drivers is None else drivers).items():
        for cond in CONDITIONS:
            kw = _kw(drv, cond)
            vals = dict.fromkeys(MEASURES) if kw is None else _row(preset, kw, prog, dur)
            rows.append({"driver": label, "condition": cond, **vals})
    return rows


def expected_driver_runs(drivers: dict | None = None) -> int:
    """Number of progress calls of :func:`evaluate_drivers`."""
    d = EVAL_DRIVERS if drivers is None else drivers
    return sum(6 * sum(_kw(v, c) is not None for c in CONDITIONS) for v in d.values())


def _fmt(v, nd: int) -> str:
    if v is None:
        return "—"
    return f"{v:.{nd}f}" if math.isfinite(v) else str(v)


def drivers_table(rows: list) -> str:
    """The rows of :func:`evaluate_drivers` as a Markdown table."""
    out = ["| true driver | machine | Case 1 min accel, direct [m/s²] | linear [m/s²] | Case 3 min gap, "
           "α_h = 0 [m] | α_h = 0.3 [m] | α_h = 1 [m] | Case 2 Θ_max, α_h = 0.3 |",
           "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        out.append(f"| {r['driver']} | {r['condition']} | {_fmt(r['case1_min_accel_direct'], 2)} | "
                   f"{_fmt(r['case1_min_accel_linear'], 2)} | {_fmt(r['case3_min_gap_0'], 2)} | "
                   f"{_fmt(r['case3_min_gap_0.3'], 2)} | {_fmt(r['case3_min_gap_1'], 2)} | "
                   f"{_fmt(r['case2_theta_max'], 3)} |")
    return "\n".join(out)


def drivers_section(rows: list, case2_duration: float = CASE2_DURATION) -> str:
    """The ``REPORT.md`` section of the evaluation: what was run, and the table."""
    return ("## Drivers the machine did not model\n\n"
            "True drivers with the preset's human weights scaled as given (IDM: the Intelligent Driver "
            "Model, outside the machine's model class); the machine keeps the preset's belief (believed), "
            "identifies its driver online and adopts the estimate (identified), or plans with the true "
            "weights (matched). Case 2 runs for "
            f"{case2_duration:g} s, Θ_max over the last periods around the equilibrium of the true driver "
            "and the final belief (docs/identification.md, section 7). — : no collision-free value "
            "(Case 3) or not applicable (IDM, matched).\n\n" + drivers_table(rows) + "\n")


def drivers_csv(rows: list) -> str:
    """The rows of :func:`evaluate_drivers` as CSV."""
    lines = [",".join(("driver", "condition") + MEASURES)]
    for r in rows:
        lines.append(",".join([r["driver"], r["condition"]]
                              + ["" if r[m] is None else repr(round(r[m], 10)) for m in MEASURES]))
    return "\n".join(lines) + "\n"
