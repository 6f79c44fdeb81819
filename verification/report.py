"""``hmcacc verify``: run every verification, write ``verify.json``, ``VERIFY.md`` and the plots.

Each *check* is a statement that either holds or not (its value, its tolerance, ``passed``);
the exit code of ``hmcacc verify`` is the number of failed checks. *Findings* (``alpha*`` values,
amplifications, the ODD map) are reported with their certificates but are not pass/fail.
:func:`run_verify` composes the steps of :mod:`verification.checks`, one function per check or
finding, and times each; :data:`verification.claims.CLAIMS` names the function that establishes
each claim and the tests that check it (a section of ``VERIFY.md``; docs/proofs.md).

The checks::

    lti_vs_simulator      LTI follower vs simulate_follower, <= 1e-9
    freq_vs_python_control resolvent frequency response vs control.frequency_response, <= 1e-9 (relative)
    alpha_star_certified  both ends of the alpha* bracket at the Case 2 frequency proven (Stein inertia)
    alpha_star_band_certified the band result is proven (a witness, or a certificate on [theta_lo, pi])
    hinf_consistent       grid samples <= ab13dd H-inf norm, and the branch-and-bound certifies 1.001 x it
                              (infinite, and passed as structural, only for a time-headway follower)
    alpha_star_vs_simulated |alpha*_analytic - alpha_star_simulated| <= 0.01
    far_theta             far-pair Θ of a 12-CAV platoon within 3 % of rho, in the linear regime
    crosscheck            every cross-check error within its tolerance (U_m 1e-6, human 1e-8)
    odd_certified         every alpha* of the ODD map proven; alpha* independent of g_h^ref

Findings of :mod:`verification.proofs.sweep` and :mod:`verification.robust`: ``alpha_star_band``
with ``alpha_star_band_proof`` (every ``alpha_h`` of an interval, over ``[theta_lo, pi]``; also with
``--quick``), ``alpha_star_theta0_proof`` (the same at the Case 2 frequency) and the sampled
``alpha_star_robust`` over the driver box (full run only).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Callable

import numpy as np

from hm_controller.files import commit_files
from hm_controller.sim.output import json_text
from hm_controller.studies.presets import Preset

from .agreement import alpha_star_simulated
from .checks import (SCAN_STEP, THETA_LO, TOL_FREQ, TOL_LTI, AlphaStars, VerifyInputs, alpha_star_band_scan,
                     alpha_star_scalar, alpha_star_theta0, check_alpha_star_simulated, check_crosscheck,
                     check_far_theta, check_frequency_responses, check_hinf, check_lti_vs_simulator, check_odd,
                     prove_band, prove_theta0, robust_alpha_star)
from .claims import claims_markdown
from .proofs.intervals import available as proofs_available

__all__ = ["run_verify", "write_outputs", "verify_markdown", "certificate_statements", "TOL_LTI", "TOL_FREQ",
           "THETA_LO"]

log = logging.getLogger(__name__)


class _Stages:
    """Runs the steps of :func:`run_verify`: announces each (``progress``) and times it [s]."""

    def __init__(self, progress: Callable[[str], None] | None):
        self.say = progress or (lambda s: None)
        self.timings: dict = {}

    def __call__(self, name: str, step, *args):
        self.say(name)
        t = time.perf_counter()
        try:
            return step(*args)
        finally:
            self.timings[name] = time.perf_counter() - t


def certificate_statements() -> dict:
    """``verify.json["certificate"]``: what proves each kind of result, in words."""
    return {
        "theta0": "Stein inertia at the Case 2 frequency: at alpha_lo P > 0 and P - M^H P M > 0 "
                  "(rho < 1); at alpha_hi P has a negative eigenvalue (rho > 1); rounding bounds included",
        "band": "violation: a witness frequency with the Stein inertia certificate; satisfaction: branch "
                "and bound on [theta_lo, pi] with the resolvent perturbation bound and a per-interval "
                "Lyapunov certificate (below theta_lo sampled only, rho(G(1)) = 1 structurally)",
        "strict_bound": "H-inf norm by slycot ab13dd (control.linfnorm, tol 1e-10), bracketed by grid "
                        "samples and a certified branch-and-bound upper bound",
        "alpha": f"alpha* is the first crossing on a scan grid of step {SCAN_STEP} (0.05 in the ODD map) "
                 "refined by bisection to 1e-3; between scan points nothing is claimed",
        "alpha_interval": "alpha_star_band_proof / alpha_star_theta0_proof: Taylor models in alpha_h through the "
                          "whole chain (verification/proofs/taylor.py, on the chain of verification/proofs/chain.py), "
                          "proven for every alpha_h of alpha_range and every theta of theta_range (linear regime, no "
                          "active constraint); alpha_star_band is that proven value",
        "robust": "alpha_star_robust is sampled (driver corners x delays, frequency grid), with the worst driver "
                  "as witness; not a proof",
        "theta_lo": THETA_LO,
    }


def run_verify(preset: Preset, quick: bool = False, summary_path=None,
               progress: Callable[[str], None] | None = None, mapper=map, chunks: int = 1,
               band_chunks: int = 1) -> dict:
    """Run all verifications on ``preset`` (the steps of :mod:`verification.checks`, in order).

    Parameters
    ----------
    preset : Preset
    quick : bool
        The CI subset (fewer instances, grids and runs).
    summary_path : path, optional
        ``summary.json`` of ``hmcacc reproduce`` (its ``alpha_star_simulated``); otherwise that
        value is recomputed with the reproduce module's Case 2 measure.
    progress : callable(str), optional
        Called with a label before each stage.
    mapper : callable, optional
        ``map`` (default: in this process) or a distributed map with its signature (e.g. over a
        Dask client): the independent pieces of the Case 2 frequency proof (``chunks`` of
        ``[0, alpha*]``) and the drivers of the robust ``alpha*`` go through it.
    chunks : int
        Pieces of ``[0, alpha*]`` for the Case 2 frequency proof
        (:func:`verification.proofs.sweep.prove_alpha_range`); a few per worker balance the narrow
        boxes near ``alpha*`` against the wide ones below.
    band_chunks : int
        Pieces of ``[0, alpha*_band]`` for the band proof (Taylor models, about equal cost per
        ``alpha``), through ``mapper``.

    Returns
    -------
    dict
        The content of ``verify.json`` (``checks``, findings, timings).
    """
    t_all = time.perf_counter()
    inp = VerifyInputs.of(preset, quick)
    # bad input first: a summary that cannot be read fails before any computation
    sim_from_summary = None if summary_path is None else alpha_star_simulated(preset, 0.0, summary_path)
    stage = _Stages(progress)
    outcomes = [stage("lti_vs_simulator", check_lti_vs_simulator, inp)]
    a0 = stage("alpha_star_analytic", alpha_star_theta0, inp)
    asc = stage("alpha_star_scalar", alpha_star_scalar, inp)
    ab = stage("alpha_star_band", alpha_star_band_scan, inp)
    outcomes += [AlphaStars(a0, asc, ab),
                 stage("alpha_star_band_proof", prove_band, inp, ab.value, mapper, band_chunks)]
    if not quick and proofs_available():
        outcomes += [stage("alpha_star_theta0_proof", prove_theta0, inp, a0.value, mapper, chunks),
                     stage("alpha_star_robust", robust_alpha_star, inp, mapper)]
    freq = stage("frequency_responses", check_frequency_responses, inp, a0.value)
    outcomes += [freq, stage("hinf", check_hinf, inp, a0.value), stage("far_theta", check_far_theta, inp, a0.value),
                 stage("alpha_star_simulated", check_alpha_star_simulated, inp, a0.value, sim_from_summary),
                 stage("odd", check_odd, inp), stage("crosscheck", check_crosscheck, inp)]
    out, checks = {}, {}
    for o in outcomes:
        out.update(o.findings())
        checks.update((name, c.to_dict()) for name, c in o.checks().items())
    out["certificate"] = certificate_statements()
    out["excitation"] = {"period_s": preset.case2.period, "theta0": inp.theta0, "dt": preset.dt,
                         "f0_hz": 1.0 / preset.case2.period}
    out["preset"] = preset.name
    out["quick"] = bool(quick)
    out["checks"] = checks
    out["n_failed"] = sum(1 for c in checks.values() if not c["passed"])
    stage.timings["total"] = time.perf_counter() - t_all
    out["timings_s"] = stage.timings
    out["_curves"] = freq.curves
    return out


def _fmt(x, nd=4):
    if x is None:
        return "none"
    if isinstance(x, (list, tuple)):
        return ", ".join(_fmt(v, nd) for v in x)
    if isinstance(x, float):
        return f"{x:.{nd}g}"
    return str(x)


def _table(header, rows) -> list:
    """Markdown table lines from a header and rows of cells."""
    out = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    return out + ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]


def _proof_line(what: str, pf) -> str:
    """One VERIFY.md line for an ``alpha_star_*_proof`` of :mod:`verification.proofs.sweep`."""
    if pf is None:
        return f"- alpha\\* {what}: not run (quick subset)."
    th = pf["theta_range"]
    if pf["alpha_range"] is None:
        return (f"- alpha\\* {what}: **none proven** on theta in [{_fmt(th[0])}, {_fmt(th[1])}] rad/sample "
                f"({pf['method']}).")
    return (f"- alpha\\* {what}: **{_fmt(pf['alpha_range'][1])}** — rho(G) < 1 and internal stability proven for "
            f"every alpha_h in [{_fmt(pf['alpha_range'][0])}, {_fmt(pf['alpha_range'][1])}] and theta in "
            f"[{_fmt(th[0])}, {_fmt(th[1])}] rad/sample (continuous in alpha: {pf['continuous_in_alpha']}; "
            f"{pf['method']}; linear regime, no active constraint, chain outputs plan and acceleration).")


def _robust_line(rb) -> str:
    """VERIFY.md line for ``alpha_star_robust``."""
    if rb is None:
        return "- robust alpha\\* over the driver box: not run (quick subset)."
    w = rb["witness"]
    wt = "none (every sampled alpha_h holds)" if w is None else (
        f"delay {w['reaction_delay_s']:.2g} s, q_v x {w['q_v_scale']:g}, q_g x {w['q_g_scale']:g} at alpha_h = "
        f"{_fmt(w['alpha_h'])} (rho = {_fmt(w['rho'], 6)} at {_fmt(w['theta'])} rad/sample)")
    return (f"- **robust alpha\\*** (SAMPLED, {rb['drivers']} drivers of the box {rb['box']}): band "
            f"{_fmt(rb['value'])}, Case 2 frequency {_fmt(rb['theta0']['value'])}; worst driver (witness): {wt}.")


def verify_markdown(res: dict) -> str:
    """The short ``VERIFY.md`` report."""
    a0 = res["alpha_star_analytic_detail"]
    ab = res["alpha_star_band_detail"]
    sim = res["alpha_star_simulated"]
    dt = res["excitation"]["dt"]
    L = ["# Verification report (`hmcacc verify`)", "",
         f"Preset `{res['preset']}`{' (quick subset)' if res['quick'] else ''}; "
         f"{res['n_failed']} failed check(s); total {res['timings_s']['total']:.1f} s.", "",
         "## Critical human authority", "",
         f"- **alpha\\* at the Case 2 frequency** ({res['excitation']['f0_hz']:.4g} Hz): "
         f"**{_fmt(a0['value'])}** (bracket [{_fmt(a0['alpha_lo'])}, {_fmt(a0['alpha_hi'])}], "
         f"rho = {_fmt(a0['amplification_lo'], 6)} / {_fmt(a0['amplification_hi'], 6)}), "
         f"{a0['evaluations']} evaluations in {a0['seconds']:.2f} s.",
         f"- **alpha\\* over the whole band at scan points** (each alpha proven separately, nothing between): **{_fmt(ab['value'])}**"
         + (f" — already at alpha_h = {_fmt(ab['alpha_hi'])} the amplification is {_fmt(ab['amplification_hi'], 6)} "
            f"at {_fmt(ab['witness_theta'])} rad/sample ({_fmt(ab['witness_theta'] / (2 * np.pi * dt))} Hz, "
            "a proven witness): some slower oscillations grow along a long platoon for every authority."
            if ab["value"] is None else f" (bracket [{_fmt(ab['alpha_lo'])}, {_fmt(ab['alpha_hi'])}])."),
         _proof_line("over the band, proven for every alpha_h of an interval", res.get("alpha_star_band_proof")),
         _proof_line("at the Case 2 frequency, proven for every alpha_h of an interval",
                     res.get("alpha_star_theta0_proof")),
         _robust_line(res.get("alpha_star_robust")),
         f"- strict bound ||G||_inf <= 1: alpha* = {_fmt(res['alpha_star_strict']['value'])} (smallest "
         f"sampled max sigma over alpha_h: {_fmt(res['alpha_star_strict']['min_sigma_max_over_alpha'])}).",
         f"- classical scalar criterion |T| <= 1 at the Case 2 frequency (ideal preview): alpha* = "
         f"{_fmt(res['alpha_star_scalar_ideal_preview'])}.",
         f"- **alpha_star_simulated** ({sim['source']}): {_fmt(sim['value'])}; difference to the analytic "
         f"value {_fmt(res['checks']['alpha_star_vs_simulated']['value'])} (tolerance 0.01).",
         "", "Certificates:", ""]
    for k, v in res["certificate"].items():
        L.append(f"- *{k}*: {v}")
    L += ["", "## Checks", ""] + _table(
        ("check", "value", "tolerance", "passed", "note"),
        [(f"`{k}`", _fmt(c["value"]), _fmt(c["tolerance"]), "yes" if c["passed"] else "**NO**", c["note"])
         for k, c in res["checks"].items()])
    L += ["", "## Claims, the functions that establish them and their tests", "",
          "Each claim of this report, the function that establishes it (below `hm_controller.verification`), "
          "the step of `hmcacc verify` that runs it and the tests that check them (docs/proofs.md has the "
          "whole index and the mathematics of each proof).", ""] + claims_markdown(res)
    L += ["", "## Amplification over alpha_h", ""] + _table(
        ("alpha_h", "rho(theta0)", "sup rho (at Hz)", "max sigma", "abs T(theta0)", "sup abs T", "slowest pole"),
        [(f"{r['alpha_h']:.4g}", f"{r['rho_theta0']:.4f}", f"{r['sup_rho']:.4f} ({r['sup_rho_f_hz']:.3g})",
          f"{r['sigma_max_grid']:.3f}", f"{r['abs_T_theta0']:.4f}", f"{r['sup_abs_T']:.4f}", f"{r['max_pole']:.5f}")
         for r in res["measures_over_alpha"]])
    ft = res["far_theta"]
    L += ["", "## Far-platoon Θ (simulator) vs rho (analytic)", ""] + _table(
        ("alpha_h", "CAVs", "Θ farthest pairs", "rho(theta0)", "rel. error", "run [s]"),
        [(f"{r['alpha_h']:.4g}", r["n_cav"], _fmt(r["theta_far"], 6), f"{r['rho']:.6f}", f"{r['rel_error']:.2e}",
          f"{r['duration']:.0f}") for r in ft["rows"]])
    pr = res.get("far_theta_preset_run", [])
    if pr:
        L += ["", "With the preset's own Case 2 run (amplitude and duration) in the same 12-CAV platoon, the "
              "far pairs still carry start-up transient content at frequencies where rho > 1, which grows "
              "along the platoon (finding, not a check):", ""]
        L += _table(("alpha_h", "Θ of pairs 2..12", "rho(theta0)"),
                    [(f"{r['alpha_h']:.4g}", _fmt(r["theta_all"], 3), f"{r['rho']:.4f}") for r in pr])
    cc = res["crosscheck"]
    L += ["", f"## Cross-checks ({cc['n_instances']} instances, {cc['n_with_active_constraints']} with active "
          "constraints)", ""] + _table(("comparison", "largest error", "tolerance"),
                                       [(k, f"{e:.2e}", f"{cc['tolerance'][k]:.0e}") for k, e in cc["max_error"].items()])
    odd = res["odd"]
    L += ["", "## ODD map (alpha\\* at the Case 2 frequency)", ""]
    for k, v in odd.items():
        if isinstance(v, dict):
            pairs = ", ".join(f"{x:g} → {_fmt(a)}" for x, a in zip(v["values"], v["alpha_star"]))
            L.append(f"- {k} [{v['unit']}] (preset {v['base']:g}): {pairs}")
    L += ["", "## Timings [s]", "", ", ".join(f"{k} {v:.1f}" for k, v in res["timings_s"].items()), ""]
    return "\n".join(L)


def write_outputs(res: dict, out_dir, plots: bool = True) -> list:
    """Write ``verify.json``, ``VERIFY.md`` and (optionally) the PNGs into ``out_dir``, all or
    none (:func:`hm_controller.files.commit_files`); returns the paths."""
    from .plots import plot_amplification, plot_bode, plot_odd
    out = Path(out_dir)
    curves = res.pop("_curves", {})
    files = {}
    if plots and curves:
        files[out / "bode.png"] = plot_bode(curves, res["excitation"]["f0_hz"])
        tab = res["measures_over_alpha"]
        files[out / "amplification.png"] = plot_amplification(
            [r["alpha_h"] for r in tab], [r["rho_theta0"] for r in tab], res["far_theta"]["rows"],
            res["alpha_star_analytic"], res["alpha_star_simulated"]["value"])
        pf, rb = res.get("alpha_star_band_proof") or {}, res.get("alpha_star_robust")
        note = (f"alpha*_band proven for every alpha in {pf.get('alpha_range')} on theta in "
                f"{[round(t, 4) for t in pf.get('theta_range', [])]} rad/sample; robust alpha* (sampled) "
                f"{'not run' if rb is None else rb['value']}")
        files[out / "odd.png"] = plot_odd(res["odd"], note)
    files[out / "verify.json"] = json_text(res)
    files[out / "VERIFY.md"] = verify_markdown(res)
    commit_files(files)
    return list(files)
