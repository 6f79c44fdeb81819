"""``hmcacc verify``: run every verification, write ``verify.json``, ``VERIFY.md`` and the plots.

Each *check* is a statement that either holds or not (its value, its tolerance, ``passed``);
the exit code of ``hmcacc verify`` is the number of failed checks. *Findings* (``alpha*`` values,
amplifications, the ODD map) are reported with their certificates but are not pass/fail.

Checks
------
``lti_vs_simulator``      LTI follower vs :func:`hm_controller.sim.engines.python.simulate_follower`, <= 1e-9
``freq_vs_python_control`` resolvent frequency response vs :func:`control.frequency_response`, <= 1e-9 (relative)
``alpha_star_certified``  both ends of the ``alpha*`` bracket at the Case 2 frequency proven (Stein inertia)
``alpha_star_band_certified`` the band result is proven (a witness, or a certificate on ``[theta_lo, pi]``)
``hinf_consistent``       grid samples <= ab13dd H-inf norm, and the branch-and-bound certifies 1.001 x it
                          (infinite, and passed as structural, only for a time-headway follower)
``alpha_star_vs_simulated`` ``|alpha*_analytic - alpha_star_simulated| <= 0.01``
``far_theta``             far-pair Θ of a 12-CAV platoon within 3 % of ``rho``, in the linear regime
``crosscheck``            every cross-check error within its tolerance (``U_m`` 1e-6, human 1e-8)
``odd_certified``         every ``alpha*`` of the ODD map proven; ``alpha*`` independent of ``g_h^ref``

Findings of :mod:`verification.proofs.sweep` and :mod:`verification.robust`: ``alpha_star_band`` with ``alpha_star_band_proof``
(every ``alpha_h`` of an interval, over ``[theta_lo, pi]``; also with ``--quick``),
``alpha_star_theta0_proof`` (the same at the Case 2 frequency) and the sampled
``alpha_star_robust`` over the driver box (full run only).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Callable

import numpy as np

from hm_controller.studies.presets import Preset
from hm_controller.files import commit_files
from hm_controller.sim.output import json_text

from .agreement import (TOL_ALPHA, alpha_star_simulated, far_theta, far_theta_grid, loop_from_preset,
                        lti_vs_simulator_preset)
from .bounds import alpha_star, band_certificate, band_sup, hinf_norm, rho_at
from .crosscheck import run_crosscheck
from .frequency import bode_data, default_grid, excitation_theta, measures, response_at
from .lti import follower_lti
from .odd import ODD_GRIDS, QUICK_GRIDS, odd_map
from .proofs.intervals import available as proofs_available
from .proofs.sweep import alpha_star_band_proof
from .robust import alpha_star_robust

__all__ = ["run_verify", "write_outputs", "verify_markdown", "TOL_LTI", "TOL_FREQ"]

log = logging.getLogger(__name__)

#: LTI model vs simulator [m/s^2, m].
TOL_LTI = 1e-9
#: Resolvent vs python-control frequency response (relative) [-].
TOL_FREQ = 1e-9
#: Alpha grid of the tables and plots.
ALPHA_GRID = tuple(round(0.1 * i, 1) for i in range(11))
#: Scan step [-] in alpha of the reported alpha* (the ODD map uses 0.05).
SCAN_STEP = 0.01
#: Band lower edge certified [rad/sample] (below it only samples: rho(G(1)) = 1 structurally).
THETA_LO = 3e-2
#: Time budgets [s] of the proofs over an alpha interval, over the band (each piece) and at the
#: Case 2 frequency (full run only); what was proven in time is reported.
BALL_BUDGET_S = 60.0
THETA0_BUDGET_S = 180.0


def _check(passed: bool, value, tolerance=None, note: str = "") -> dict:
    return {"passed": bool(passed), "value": value, "tolerance": tolerance, "note": note}


def run_verify(preset: Preset, quick: bool = False, summary_path=None,
               progress: Callable[[str], None] | None = None, mapper=map, chunks: int = 1,
               band_chunks: int = 1) -> dict:
    """Run all verifications on ``preset``.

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
        Pieces of ``[0, alpha*]`` for the Case 2 frequency proof (:func:`verification.proofs.sweep.prove_alpha_range`);
        a few per worker balance the narrow boxes near ``alpha*`` against the wide ones below.
    band_chunks : int
        Pieces of ``[0, alpha*_band]`` for the band proof (Taylor models, about equal cost per
        ``alpha``), through ``mapper``.

    Returns
    -------
    dict
        The content of ``verify.json`` (``checks``, findings, timings).
    """
    say = progress or (lambda s: None)
    t_all = time.perf_counter()
    cfg = preset.controller
    loop = loop_from_preset(preset)
    theta0 = excitation_theta(preset.case2.period, preset.dt)
    timings, checks, out = {}, {}, {}
    # bad input first: a summary that cannot be read fails before any computation
    sim_from_summary = None if summary_path is None else alpha_star_simulated(preset, 0.0, summary_path)

    def timed(name):
        class _T:
            def __enter__(self):
                say(name)
                self.t = time.perf_counter()

            def __exit__(self, *a):
                timings[name] = time.perf_counter() - self.t
        return _T()

    # 1. LTI vs simulator
    with timed("lti_vs_simulator"):
        rows = [lti_vs_simulator_preset(preset, a, n_steps=200 if quick else 400)
                for a in ((0.3,) if quick else (0.0, 0.3, 0.7, 1.0))]
        worst = max(r["max"] for r in rows)
        out["lti_vs_simulator"] = rows
        checks["lti_vs_simulator"] = _check(worst <= TOL_LTI, worst, TOL_LTI, "max abs(LTI - simulator) [m/s^2, m]")

    # 2. analytic alpha* at theta0 and over the band
    with timed("alpha_star_analytic"):
        a0 = alpha_star(cfg, loop, "theta0", theta0, scan_step=SCAN_STEP)
    with timed("alpha_star_scalar"):
        asc = alpha_star(cfg, loop, "scalar", theta0, scan_step=SCAN_STEP)
    out["alpha_star_scalar_ideal_preview"] = asc.value
    out["alpha_star_scalar_detail"] = asc.to_dict()
    with timed("alpha_star_band"):
        ab = alpha_star(cfg, loop, "band", theta_lo=THETA_LO)
    out["alpha_star_analytic"] = a0.value
    out["alpha_star_band"] = ab.value
    out["alpha_star_analytic_detail"] = a0.to_dict()
    out["alpha_star_band_detail"] = ab.to_dict()
    cert_ok = all(c.get("proven", True) for c in a0.certificate.values() if isinstance(c, dict))
    checks["alpha_star_certified"] = _check(cert_ok and a0.value is not None, a0.value, a0.tol,
                                            "bracket ends proven by Stein inertia at the Case 2 frequency")
    # 2b. proofs for every alpha of an interval (Taylor models in alpha), and the robust alpha*
    with timed("alpha_star_band_proof"):
        if proofs_available():
            bpf = alpha_star_band_proof(cfg, loop, ab.value, THETA_LO, budget_s=BALL_BUDGET_S,
                                                  chunks=band_chunks, mapper=mapper)
        else:
            bpf = {"alpha_range": None, "theta_range": [THETA_LO, float(np.pi)], "continuous_in_alpha": False,
                   "method": "not run: python-flint is not installed", "value": None}
        out["alpha_star_band_proof"] = bpf
        # the value proven for every alpha of [0, value]; the scan value (each scan alpha proven
        # separately, floating point, nothing between) is alpha_star_band_scan
        out["alpha_star_band"] = bpf["value"]
        out["alpha_star_band_scan"] = ab.value
    if not quick and proofs_available():
        with timed("alpha_star_theta0_proof"):
            out["alpha_star_theta0_proof"] = alpha_star_band_proof(
                cfg, loop, a0.value, theta0, theta0, budget_s=THETA0_BUDGET_S, chunks=chunks, mapper=mapper,
                spacing="top")
        with timed("alpha_star_robust"):
            out["alpha_star_robust"] = alpha_star_robust(cfg, loop, theta0, mapper=mapper)
    band_ok = all(c.get("proven", True) for c in ab.certificate.values() if isinstance(c, dict))
    checks["alpha_star_band_certified"] = _check(band_ok, ab.value, ab.tol,
                                                 "witness of violation / certificate on [theta_lo, pi]")

    # 3. measures over alpha, frequency responses, H-inf
    with timed("frequency_responses"):
        th = default_grid(200 if quick else 600)
        table, curves, freq_err = [], {}, 0.0
        plot_alphas = ((0.0, 0.3, 0.6, 1.0) if quick else (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)) + \
            ((a0.value,) if a0.value is not None else ())
        alphas = plot_alphas if quick else tuple(set(ALPHA_GRID) | set(plot_alphas))
        for a in sorted(alphas):
            sys = follower_lti(cfg, a, loop)
            G = response_at(sys, th)
            fm = measures(sys, th, G)
            r0, _ = rho_at(sys, theta0)
            T0 = measures(sys, [theta0]).T_ideal[0]
            sup, where = band_sup(sys, th, rho=fm.rho)
            table.append({"alpha_h": float(a), "rho_theta0": r0, "sup_rho": sup,
                          "sup_rho_f_hz": where / (2 * np.pi * preset.dt), "sigma_max_grid": float(fm.sigma.max()),
                          "abs_T_theta0": float(abs(T0)), "sup_abs_T": float(np.max(np.abs(fm.T_ideal))),
                          "max_pole": float(np.max(np.abs(sys.poles())))})
            if a in plot_alphas:      # Bode data by python-control, compared with the resolvent
                _, mag = bode_data(sys, th)
                freq_err = max(freq_err, float(np.max(np.abs(np.abs(G).transpose(1, 2, 0) - mag))
                                                 / max(1.0, float(np.max(mag)))))
                n = sys.n
                curves[float(a)] = {"f": th / (2 * np.pi * preset.dt), "G_aa": mag[n, n], "rho": fm.rho,
                                    "sigma": fm.sigma, "T": np.abs(fm.T_ideal)}
        out["measures_over_alpha"] = table
        # strict bound: a sampled sigma_max > 1 is a witness (singular values are perfectly conditioned)
        strict_ok = [r["alpha_h"] for r in table if r["sigma_max_grid"] <= 1.0]
        out["alpha_star_strict"] = {
            "value": max(strict_ok) if strict_ok else None,
            "min_sigma_max_over_alpha": min(r["sigma_max_grid"] for r in table),
            "note": "largest alpha_h of the table with sampled sigma_max <= 1; None: every alpha of the table "
                    "has a frequency with sigma_max > 1 (a witness that ||G||_inf > 1)"}
        checks["freq_vs_python_control"] = _check(freq_err <= TOL_FREQ, freq_err, TOL_FREQ,
                                                  "max relative difference of abs(G) over the grid")
    with timed("hinf"):
        hin = []
        for a in ((a0.value,) if quick else (0.0, a0.value, 1.0)):
            if a is None:
                continue
            sys = follower_lti(cfg, a, loop)
            h, th_pk = hinf_norm(sys)
            sampled = float(np.max(measures(sys, default_grid(300)).sigma))
            if not np.isfinite(h):
                # a time-headway follower: A has the cruise-speed mode on the unit circle (its
                # eigenvalue 1), where ab13dd reports an infinite norm; for alpha_h > 0 the plan
                # output observes it and sigma_max grows like 1/theta at low frequency
                # (docs/conventions.md, section 9.3). Expected only with the speed state.
                hin.append({"alpha_h": float(a), "hinf": h, "sampled_max": sampled, "certificate": "not applicable",
                            "structural": sys.speed_index is not None,
                            "note": "infinite: the cruise-speed mode (eigenvalue 1) of a time-headway follower"})
                continue
            bc = band_certificate(sys, 1.001 * h, theta_lo=0.0, quantity="sigma")
            hin.append({"alpha_h": float(a), "hinf": h, "f_peak_hz": th_pk / (2 * np.pi * preset.dt),
                        "sampled_max": sampled, "certified_level": 1.001 * h, "certificate": bc.status,
                        "evaluations": bc.evaluations})
        out["hinf"] = hin
        ok = all(r.get("structural", False) or (r["sampled_max"] <= r["hinf"] * (1 + 1e-9)
                                                 and r["certificate"] == "certified") for r in hin)
        checks["hinf_consistent"] = _check(ok and bool(hin), [r["hinf"] for r in hin], None,
                                           "grid samples <= ab13dd <= certified 1.001 x ab13dd")

    # 4. agreement with simulation
    with timed("far_theta"):
        grid = ((0.2, a0.value) if quick else ALPHA_GRID + (a0.value,))
        ft = far_theta_grid(preset, [a for a in grid if a is not None], n_cav=10 if quick else 12)
        out["far_theta"] = ft
        # finding, not a check: the preset's own Case 2 run (amplitude, duration) in the same platoon
        out["far_theta_preset_run"] = [] if quick else [
            far_theta(preset, a, n_cav=12, amplitude=None, duration=preset.case2.duration)
            for a in (0.2, a0.value) if a is not None]
        checks["far_theta"] = _check(ft["passed"], ft["max_rel_error"], ft["tolerance"],
                                     "relative abs(Theta_far - rho(theta0)), linear regime")
    with timed("alpha_star_simulated"):
        sim = sim_from_summary or alpha_star_simulated(preset, a0.value if a0.value is not None else 0.0)
        out["alpha_star_simulated"] = sim
        diff = None if (sim["value"] is None or a0.value is None) else abs(sim["value"] - a0.value)
        checks["alpha_star_vs_simulated"] = _check(diff is not None and diff <= TOL_ALPHA, diff, TOL_ALPHA,
                                                   f"abs(alpha*_analytic - alpha_star_simulated) ({sim['source']})")

    # 5. ODD map
    with timed("odd"):
        odd = odd_map(preset, QUICK_GRIDS if quick else ODD_GRIDS)
        out["odd"] = odd
        proven = all(all(v["proven"]) for v in odd.values() if isinstance(v, dict))
        inv = odd["gap_ref_invariance"]
        checks["odd_certified"] = _check(proven and inv is not None and inv <= 1e-3, inv, 1e-3,
                                         "all alpha* proven; spread of alpha* over g_h^ref")

    # 6. cross-checks
    with timed("crosscheck"):
        cc = run_crosscheck(n_instances=45 if quick else 210, n_tail=2 if quick else 5)
        out["crosscheck"] = cc
        checks["crosscheck"] = _check(all(cc["passed"].values()), max(cc["max_error"].values()), None,
                                      "largest error over all comparisons [m/s^2]")

    out["certificate"] = {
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
                          "whole chain (verification/proofs/taylor.py, on the chain of verification/proofs/chain.py), proven "
                          "for every alpha_h of alpha_range and every theta of theta_range (linear regime, no active "
                          "constraint); alpha_star_band is that proven value",
        "robust": "alpha_star_robust is sampled (driver corners x delays, frequency grid), with the worst driver "
                  "as witness; not a proof",
        "theta_lo": THETA_LO,
    }
    out["excitation"] = {"period_s": preset.case2.period, "theta0": theta0, "dt": preset.dt,
                         "f0_hz": 1.0 / preset.case2.period}
    out["preset"] = preset.name
    out["quick"] = bool(quick)
    out["checks"] = checks
    out["n_failed"] = sum(1 for c in checks.values() if not c["passed"])
    timings["total"] = time.perf_counter() - t_all
    out["timings_s"] = timings
    out["_curves"] = curves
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
