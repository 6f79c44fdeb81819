"""Vehicle-mismatch study: the controller plans with its own vehicle model while a nonlinear vehicle drives.

The shared controller predicts with the double integrator of Eq. (12) (docs/conventions.md),
and the simulator's vehicle (docs/simulation_loop.md, step 6) adds only the preset's actuator lag
and limits. Here every CAV is the ``NonlinearVehicle`` example FMU instead (``fmu_src/examples/``:
powertrain/brake lag, traction, power and brake limits, aerodynamic drag, rolling resistance, road
grade), driven through its variable map (:mod:`hm_controller.fmu.foreign`) by the FMU engine, with
nothing of it known to the controller. The measures are those of the paper's evaluation
(:mod:`hm_controller.studies.reproduce`):

* Case 1: the CAVs' minimum acceleration [m/s²] for the direct and the linear takeover;
* Case 2 at ``alpha_h = 0.3``: the largest Θ (Eq. (67)) over consecutive CAV pairs in the
  evaluation window, with the gap deviations measured from each gap's mean over the window
  (a mismatched vehicle settles at another gap than the controller's equilibrium; that offset is
  reported apart, as the largest difference of a window mean from ``SimResult.gap_equilibrium``);
* Case 3 at ``alpha_h = 0.3``: the CAVs' minimum gap [m] (and whether a collision happened).

Rows: the simulator's own vehicle (the reference, Python engine) and the nonlinear vehicle on a
flat road and on a grade, each without and with the powertrain lag.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..ccore.build import cache_dir
from ..resources import fmu_src_dir
from ..sim.measures import eval_window, min_gap, theta_pairs
from .presets import Preset
from .scenarios import case1, case2, case3, run_scenario
from ..validation import ParameterError, check_range
from ..fmu.build import ensure_built
from ..fmu.foreign import bind, load_map

__all__ = ["Variant", "default_variants", "mismatch_table", "table_markdown", "mismatch_markdown", "json_rows",
           "study_fmu_dir", "EXAMPLE_MAP", "RUNS_PER_VARIANT"]

log = logging.getLogger(__name__)

#: The variable map of the ``NonlinearVehicle`` example (its start values are the study's vehicle).
EXAMPLE_MAP = fmu_src_dir() / "examples" / "NonlinearVehicle" / "map.toml"

#: Human authority of the Case 2 and Case 3 columns [-].
ALPHA_H = 0.3

#: Runs per row of the table (Case 1 direct and linear, Case 2, Case 3).
RUNS_PER_VARIANT = 4


def study_fmu_dir() -> Path:
    """Where the study's FMUs are built by default: ``fmu/`` in the cache of the compiled core
    (``$HMCACC_CACHE_DIR`` or ``~/.cache/hmcacc``), so that ``reproduce`` writes nothing beside
    its output directory and compiles the FMUs once, not per run."""
    return cache_dir() / "fmu"


@dataclass(frozen=True)
class Variant:
    """One row of the study: the vehicle the CAVs drive.

    Attributes
    ----------
    name : str
        Label of the row.
    grade : float or None
        Road grade rise/run [-] of the nonlinear vehicle; None: the simulator's own vehicle.
    lag : float
        Powertrain/brake time constant ``tau_pt`` [s] of the nonlinear vehicle, or the actuator
        lag of the simulator's own vehicle (0: none, the preset's).
    """

    name: str
    grade: float | None = None
    lag: float = 0.0

    def __post_init__(self):
        if self.grade is not None:
            check_range("grade", self.grade, -0.5, 0.5)
        check_range("lag", self.lag, 0.0, 10.0)


def default_variants(grade: float = 0.04, lag: float = 0.5) -> tuple:
    """The study's rows: the reference, the simulator's vehicle with ``lag`` [s] (the lag alone),
    then the nonlinear vehicle flat / on ``grade`` without and with ``lag``."""
    pct = f"{100 * grade:g} % grade"
    return (Variant("controller's own vehicle model (reference)"),
            Variant(f"simulator's vehicle, lag {lag:g} s", None, lag),
            Variant("nonlinear, flat, no lag", 0.0, 0.0), Variant(f"nonlinear, flat, lag {lag:g} s", 0.0, lag),
            Variant(f"nonlinear, {pct}, no lag", grade, 0.0), Variant(f"nonlinear, {pct}, lag {lag:g} s", grade, lag))


def _engine(preset: Preset, variant: Variant, fmi_version: int, fmu_dir) -> tuple:
    """``(engine, engine_options, platoon overrides)`` of a row for :func:`run_scenario`."""
    if variant.grade is None:
        return "python", {}, ({"actuator_lag": variant.lag} if variant.lag > 0 else {})
    rm = load_map(EXAMPLE_MAP)["vehicle"]
    start = {**rm.start, "grade": float(variant.grade), "tau_pt": float(variant.lag)}
    fmu = ensure_built("NonlinearVehicle", fmi_version, fmu_dir)
    b = bind("vehicle", fmu, replace(rm, start=start), preset.dt)
    return "fmu", {"foreign": {"vehicle": b}, "fmi_version": fmi_version, "fmu_dir": fmu_dir}, {}


def _run(preset, scenario, variant, fmi_version, fmu_dir):
    engine, opts, overrides = _engine(preset, variant, fmi_version, fmu_dir)
    return run_scenario(preset, scenario, engine=engine, engine_options=opts, n_upstream=0, **overrides)


def mismatch_table(preset: Preset, variants=None, fmi_version: int = 2, fmu_dir: Path | None = None,
                   progress=None) -> list:
    """Run the study (module docstring): one dict per variant.

    Parameters
    ----------
    preset : Preset
        Parameters (controller, cases, vehicle limits of the reference).
    variants : sequence of Variant, optional
        Rows; default :func:`default_variants`.
    fmi_version : int
        FMI version of the nonlinear vehicle FMU (2 or 3).
    fmu_dir : Path, optional
        Where the FMUs are built (default :func:`study_fmu_dir`).
    progress : callable, optional
        Called with a label after each run.

    Returns
    -------
    list of dict
        Keys ``variant``, ``grade``, ``lag`` [s], ``case1_min_accel_direct``,
        ``case1_min_accel_linear`` [m/s²], ``case2_theta_max`` [-], ``case2_gap_offset`` [m],
        ``case3_min_gap`` [m], ``collisions`` (names of the runs that collided).
    """
    if fmi_version not in (2, 3):
        raise ParameterError(f"fmi_version must be 2 or 3, got {fmi_version!r}")
    variants = default_variants() if variants is None else tuple(variants)
    fmu_dir = study_fmu_dir() if fmu_dir is None else Path(fmu_dir)
    rows = []
    c2 = preset.case2
    for var in variants:
        row = {"variant": var.name, "grade": var.grade, "lag": var.lag, "collisions": []}
        for strategy in ("direct", "linear"):
            res = _run(preset, case1(preset, strategy), var, fmi_version, fmu_dir)
            row[f"case1_min_accel_{strategy}"] = float(np.min(res.a[:, res.cav]))
            if res.collision is not None:
                row["collisions"].append(f"case1 {strategy}")
            progress and progress(f"{var.name}: case1 {strategy}")
        res = _run(preset, case2(preset, ALPHA_H), var, fmi_version, fmu_dir)
        if res.collision is None:
            gw = res.gap[eval_window(res.t, res.t[-1], c2.eval_periods * c2.period)][:, res.cav]
            mean = gw.mean(axis=0)
            row["case2_theta_max"] = float(np.max(theta_pairs(gw, mean)))
            row["case2_gap_offset"] = float(np.max(np.abs(mean - res.gap_equilibrium)))
        else:
            row["case2_theta_max"], row["case2_gap_offset"] = math.inf, math.nan
            row["collisions"].append("case2")
        progress and progress(f"{var.name}: case2")
        res = _run(preset, case3(preset, ALPHA_H), var, fmi_version, fmu_dir)
        row["case3_min_gap"] = float(np.min(min_gap(res.gap[:, res.cav])))
        if res.collision is not None:
            row["collisions"].append("case3")
        progress and progress(f"{var.name}: case3")
        rows.append(row)
    return rows


def table_markdown(rows) -> str:
    """The study's table as Markdown (the layout of docs/simulation.md)."""
    out = ["| vehicle | Case 1 min accel, direct [m/s²] | Case 1 min accel, linear [m/s²] | "
           f"Case 2 Θ max, α_h {ALPHA_H:g} | Case 2 gap offset [m] | Case 3 min gap, α_h {ALPHA_H:g} [m] |",
           "| --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        col = f" (collision: {', '.join(r['collisions'])})" if r["collisions"] else ""
        out.append(f"| {r['variant']}{col} | {r['case1_min_accel_direct']:.2f} | {r['case1_min_accel_linear']:.2f} | "
                   f"{r['case2_theta_max']:.3f} | {r['case2_gap_offset']:.2f} | {r['case3_min_gap']:.2f} |")
    return "\n".join(out) + "\n"


def json_rows(rows) -> list:
    """The rows with non-finite numbers as None (strict JSON)."""
    fix = lambda v: None if isinstance(v, float) and not math.isfinite(v) else v  # noqa: E731
    return [{k: fix(v) for k, v in r.items()} for r in rows]


def mismatch_markdown(rows, level: int = 1) -> str:
    """A Markdown section with the study's table and what its rows are (``vehicle_mismatch.md``)."""
    start = load_map(EXAMPLE_MAP)["vehicle"].start
    units = {"mass": "kg", "cd_area": "m²", "air_density": "kg/m³", "a_brake_max": "m/s²",
             "a_trac_max": "m/s²", "power_max": "W", "step_size": "s"}
    desc = ", ".join(f"{k} = {v:g} {units.get(k, '')}".rstrip() for k, v in start.items()
                     if k not in ("grade", "tau_pt"))
    return ("#" * level + " Vehicle mismatch: the controller's model against a nonlinear vehicle\n\n"
            "Every CAV is the NonlinearVehicle example FMU (powertrain/brake lag tau_pt, traction, power and "
            f"brake limits, drag, rolling resistance, grade; {desc}), driven by the FMU engine through its "
            "variable map; the controller plans with its own model. Case 2 Θ from each gap's mean over the "
            "evaluation window; the gap offset is the largest distance of that mean from the controller's "
            "equilibrium gap.\n\n" + table_markdown(rows))
