"""The steps of ``hmcacc verify``, one function each, with a small typed result.

Each step computes one thing of ``verify.json`` and returns an :class:`Outcome`: its *findings*
(the entries of ``verify.json`` it writes) and its *checks* (:class:`Check`, statements that hold
or not; the exit code of ``hmcacc verify`` is the number that fail). :func:`verification.report.run_verify`
composes the steps in the order below and times each; :data:`verification.claims.CLAIMS` names,
for every claim of ``VERIFY.md``, the function that establishes it and the test that checks it.

* :func:`check_lti_vs_simulator` -> :class:`LtiAgreement`: check ``lti_vs_simulator``;
* :func:`alpha_star_theta0`, :func:`alpha_star_scalar`, :func:`alpha_star_band_scan` ->
  :class:`~verification.bounds.AlphaStar` each, joined by :class:`AlphaStars`: checks
  ``alpha_star_certified``, ``alpha_star_band_certified``;
* :func:`prove_band` -> :class:`BandProofFinding` (finding ``alpha_star_band_proof``);
* :func:`prove_theta0` -> :class:`Theta0ProofFinding` (finding, full run only);
* :func:`robust_alpha_star` -> :class:`RobustFinding` (finding, sampled, full run only);
* :func:`check_frequency_responses` -> :class:`FrequencyResponses`: check ``freq_vs_python_control``;
* :func:`check_hinf` -> :class:`HinfConsistency`: check ``hinf_consistent``;
* :func:`check_far_theta` -> :class:`FarTheta`: check ``far_theta``;
* :func:`check_alpha_star_simulated` -> :class:`SimulatedAlphaStar`: check ``alpha_star_vs_simulated``;
* :func:`check_odd` -> :class:`OddMap`: check ``odd_certified``;
* :func:`check_crosscheck` -> :class:`CrossChecks`: check ``crosscheck``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from hm_controller.core.controller import ControllerConfig
from hm_controller.studies.presets import Preset

from .agreement import (TOL_ALPHA, alpha_star_simulated, far_theta, far_theta_grid, loop_from_preset,
                        lti_vs_simulator_preset)
from .bounds import AlphaStar, alpha_star, band_certificate, band_sup, hinf_norm, rho_at
from .crosscheck import run_crosscheck
from .frequency import bode_data, default_grid, excitation_theta, measures, response_at
from .lti import LoopParams, follower_lti
from .odd import ODD_GRIDS, QUICK_GRIDS, odd_map
from .proofs.intervals import available as proofs_available
from .proofs.sweep import alpha_star_band_proof
from .robust import alpha_star_robust

__all__ = ["Check", "Outcome", "VerifyInputs", "LtiAgreement", "AlphaStars", "BandProofFinding",
           "Theta0ProofFinding", "RobustFinding", "FrequencyResponses", "HinfConsistency", "FarTheta",
           "SimulatedAlphaStar", "OddMap", "CrossChecks", "check_lti_vs_simulator", "alpha_star_theta0",
           "alpha_star_scalar", "alpha_star_band_scan", "prove_band", "prove_theta0", "robust_alpha_star",
           "check_frequency_responses", "check_hinf", "check_far_theta", "check_alpha_star_simulated",
           "check_odd", "check_crosscheck", "TOL_LTI", "TOL_FREQ", "ALPHA_GRID", "SCAN_STEP", "THETA_LO",
           "BALL_BUDGET_S", "THETA0_BUDGET_S", "ODD_INVARIANCE_TOL"]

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
#: Largest spread [-] of alpha* over the human's desired gap in the ODD map (it must not depend on it).
ODD_INVARIANCE_TOL = 1e-3
#: Level of the certified H-inf bound relative to ab13dd's norm [-].
HINF_LEVEL = 1.001


@dataclass(frozen=True)
class Check:
    """One statement of ``verify.json["checks"]``: it holds or not.

    Attributes
    ----------
    passed : bool
        Whether it holds.
    value : object
        The measured quantity (unit in ``note``).
    tolerance : float or None
        The bound it is compared with (``None``: none applies).
    note : str
        What ``value`` is, with its unit.
    """

    passed: bool
    value: object
    tolerance: float | None = None
    note: str = ""

    def to_dict(self) -> dict:
        """The JSON-ready mapping of ``verify.json``."""
        return {"passed": bool(self.passed), "value": self.value, "tolerance": self.tolerance, "note": self.note}


class Outcome:
    """What a step of ``hmcacc verify`` found: its ``verify.json`` entries and its checks."""

    def findings(self) -> dict:
        """Entries of ``verify.json`` (key -> JSON-ready value), in the order they are written."""
        return {}

    def checks(self) -> dict:
        """``{name: Check}`` of this step."""
        return {}


@dataclass(frozen=True)
class VerifyInputs:
    """What every step needs: the preset, the subset, the controller, the loop and the Case 2 frequency.

    Attributes
    ----------
    preset : Preset
        The parameter set.
    quick : bool
        The CI subset (fewer instances, grids and runs).
    config : ControllerConfig
        ``preset.controller``.
    loop : LoopParams
        Driver delay, V2V delay, actuator lag of the preset.
    theta0 : float
        The Case 2 excitation frequency [rad/sample].
    """

    preset: Preset
    quick: bool
    config: ControllerConfig
    loop: LoopParams
    theta0: float

    @classmethod
    def of(cls, preset: Preset, quick: bool = False) -> "VerifyInputs":
        """The inputs of ``preset``."""
        return cls(preset, bool(quick), preset.controller, loop_from_preset(preset),
                   excitation_theta(preset.case2.period, preset.dt))


# --- 1. the LTI model against the simulator -----------------------------------------------------

@dataclass(frozen=True)
class LtiAgreement(Outcome):
    """Rows of :func:`verification.agreement.lti_vs_simulator_preset` (one per ``alpha_h``)."""

    rows: list

    def findings(self) -> dict:
        return {"lti_vs_simulator": self.rows}

    def checks(self) -> dict:
        worst = max(r["max"] for r in self.rows)
        return {"lti_vs_simulator": Check(worst <= TOL_LTI, worst, TOL_LTI, "max abs(LTI - simulator) [m/s^2, m]")}


def check_lti_vs_simulator(inp: VerifyInputs) -> LtiAgreement:
    """The LTI follower against the simulator's follower, at ``alpha_h`` = 0.3 (quick) or 0, 0.3,
    0.7, 1 (:func:`verification.agreement.lti_vs_simulator_preset`)."""
    return LtiAgreement([lti_vs_simulator_preset(inp.preset, a, n_steps=200 if inp.quick else 400)
                         for a in ((0.3,) if inp.quick else (0.0, 0.3, 0.7, 1.0))])


# --- 2. alpha* by bisection ---------------------------------------------------------------------

def alpha_star_theta0(inp: VerifyInputs) -> AlphaStar:
    """``alpha*`` at the Case 2 frequency, scan step :data:`SCAN_STEP`, certified by Stein inertia
    (:func:`verification.bounds.alpha_star`, criterion ``"theta0"``)."""
    return alpha_star(inp.config, inp.loop, "theta0", inp.theta0, scan_step=SCAN_STEP)


def alpha_star_scalar(inp: VerifyInputs) -> AlphaStar:
    """``alpha*`` of the classical scalar criterion ``|T| <= 1`` at the Case 2 frequency (ideal
    preview; :func:`verification.bounds.alpha_star`, criterion ``"scalar"``)."""
    return alpha_star(inp.config, inp.loop, "scalar", inp.theta0, scan_step=SCAN_STEP)


def alpha_star_band_scan(inp: VerifyInputs) -> AlphaStar:
    """``alpha*`` over the band at scan points, each certified on ``[THETA_LO, pi]``
    (:func:`verification.bounds.alpha_star`, criterion ``"band"``)."""
    return alpha_star(inp.config, inp.loop, "band", theta_lo=THETA_LO)


def _all_proven(result: AlphaStar) -> bool:
    return all(c.get("proven", True) for c in result.certificate.values() if isinstance(c, dict))


@dataclass(frozen=True)
class AlphaStars(Outcome):
    """The three bisections: at the Case 2 frequency, the scalar criterion and over the band."""

    theta0: AlphaStar
    scalar: AlphaStar
    band: AlphaStar

    def findings(self) -> dict:
        return {"alpha_star_scalar_ideal_preview": self.scalar.value, "alpha_star_scalar_detail": self.scalar.to_dict(),
                "alpha_star_analytic": self.theta0.value, "alpha_star_band": self.band.value,
                "alpha_star_analytic_detail": self.theta0.to_dict(), "alpha_star_band_detail": self.band.to_dict()}

    def checks(self) -> dict:
        a0, ab = self.theta0, self.band
        return {"alpha_star_certified": Check(_all_proven(a0) and a0.value is not None, a0.value, a0.tol,
                                              "bracket ends proven by Stein inertia at the Case 2 frequency"),
                "alpha_star_band_certified": Check(_all_proven(ab), ab.value, ab.tol,
                                                   "witness of violation / certificate on [theta_lo, pi]")}


# --- 2b. proofs for every alpha of an interval, and the robust alpha* ---------------------------

@dataclass(frozen=True)
class BandProofFinding(Outcome):
    """``alpha_star_band_proof`` (:func:`verification.proofs.sweep.alpha_star_band_proof`) and the
    scan value it proves up to."""

    proof: dict
    scan_value: float | None

    def findings(self) -> dict:
        # the value proven for every alpha of [0, value]; the scan value (each scan alpha proven
        # separately, floating point, nothing between) is alpha_star_band_scan
        return {"alpha_star_band_proof": self.proof, "alpha_star_band": self.proof["value"],
                "alpha_star_band_scan": self.scan_value}


def prove_band(inp: VerifyInputs, alpha_scan: float | None, mapper=map, chunks: int = 1) -> BandProofFinding:
    """String stability over ``[THETA_LO, pi]`` proven for every ``alpha_h`` of ``[0, a]``, up to the
    scan value ``alpha_scan`` [-], within :data:`BALL_BUDGET_S` (Taylor models, ``chunks`` pieces
    through ``mapper``)."""
    if proofs_available():
        bpf = alpha_star_band_proof(inp.config, inp.loop, alpha_scan, THETA_LO, budget_s=BALL_BUDGET_S,
                                    chunks=chunks, mapper=mapper)
    else:
        bpf = {"alpha_range": None, "theta_range": [THETA_LO, float(np.pi)], "continuous_in_alpha": False,
               "method": "not run: python-flint is not installed", "value": None}
    return BandProofFinding(bpf, alpha_scan)


@dataclass(frozen=True)
class Theta0ProofFinding(Outcome):
    """``alpha_star_theta0_proof`` (:func:`verification.proofs.sweep.alpha_star_band_proof` at one frequency)."""

    proof: dict

    def findings(self) -> dict:
        return {"alpha_star_theta0_proof": self.proof}


def prove_theta0(inp: VerifyInputs, alpha0: float | None, mapper=map, chunks: int = 1) -> Theta0ProofFinding:
    """String stability at the Case 2 frequency proven for every ``alpha_h`` of ``[0, a]``, up to
    the bisection's ``alpha0`` [-], within :data:`THETA0_BUDGET_S` (pieces narrower towards it)."""
    return Theta0ProofFinding(alpha_star_band_proof(inp.config, inp.loop, alpha0, inp.theta0, inp.theta0,
                                                    budget_s=THETA0_BUDGET_S, chunks=chunks, mapper=mapper,
                                                    spacing="top"))


@dataclass(frozen=True)
class RobustFinding(Outcome):
    """``alpha_star_robust`` (:func:`verification.robust.alpha_star_robust`, sampled)."""

    result: dict

    def findings(self) -> dict:
        return {"alpha_star_robust": self.result}


def robust_alpha_star(inp: VerifyInputs, mapper=map) -> RobustFinding:
    """The sampled robust ``alpha*`` over the box of true drivers (its drivers through ``mapper``)."""
    return RobustFinding(alpha_star_robust(inp.config, inp.loop, inp.theta0, mapper=mapper))


# --- 3. frequency responses, measures over alpha, H-inf -----------------------------------------

def _measure_row(a: float, sys, th, G, theta0: float, dt: float) -> tuple:
    """One row of ``measures_over_alpha`` at ``alpha_h = a`` and the frequency measures on the grid ``th``."""
    fm = measures(sys, th, G)
    r0, _ = rho_at(sys, theta0)
    T0 = measures(sys, [theta0]).T_ideal[0]
    sup, where = band_sup(sys, th, rho=fm.rho)
    return {"alpha_h": float(a), "rho_theta0": r0, "sup_rho": sup,
            "sup_rho_f_hz": where / (2 * np.pi * dt), "sigma_max_grid": float(fm.sigma.max()),
            "abs_T_theta0": float(abs(T0)), "sup_abs_T": float(np.max(np.abs(fm.T_ideal))),
            "max_pole": float(np.max(np.abs(sys.poles())))}, fm


@dataclass(frozen=True)
class FrequencyResponses(Outcome):
    """Measures over ``alpha_h``, the Bode curves and the largest difference to python-control."""

    table: list
    curves: dict = field(repr=False)
    freq_err: float = 0.0

    def findings(self) -> dict:
        # strict bound: a sampled sigma_max > 1 is a witness (singular values are perfectly conditioned)
        strict_ok = [r["alpha_h"] for r in self.table if r["sigma_max_grid"] <= 1.0]
        return {"measures_over_alpha": self.table, "alpha_star_strict": {
            "value": max(strict_ok) if strict_ok else None,
            "min_sigma_max_over_alpha": min(r["sigma_max_grid"] for r in self.table),
            "note": "largest alpha_h of the table with sampled sigma_max <= 1; None: every alpha of the table "
                    "has a frequency with sigma_max > 1 (a witness that ||G||_inf > 1)"}}

    def checks(self) -> dict:
        return {"freq_vs_python_control": Check(self.freq_err <= TOL_FREQ, self.freq_err, TOL_FREQ,
                                                "max relative difference of abs(G) over the grid")}


def check_frequency_responses(inp: VerifyInputs, alpha0: float | None) -> FrequencyResponses:
    """Frequency measures of the follower over ``alpha_h`` (the table), and the batched resolvent
    response against :func:`control.frequency_response` at the plotted ``alpha_h`` (with ``alpha0``)."""
    dt = inp.preset.dt
    th = default_grid(200 if inp.quick else 600)
    table, curves, freq_err = [], {}, 0.0
    plot_alphas = ((0.0, 0.3, 0.6, 1.0) if inp.quick else (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)) + \
        ((alpha0,) if alpha0 is not None else ())
    alphas = plot_alphas if inp.quick else tuple(set(ALPHA_GRID) | set(plot_alphas))
    for a in sorted(alphas):
        sys = follower_lti(inp.config, a, inp.loop)
        G = response_at(sys, th)
        row, fm = _measure_row(a, sys, th, G, inp.theta0, dt)
        table.append(row)
        if a in plot_alphas:      # Bode data by python-control, compared with the resolvent
            _, mag = bode_data(sys, th)
            freq_err = max(freq_err, float(np.max(np.abs(np.abs(G).transpose(1, 2, 0) - mag))
                                             / max(1.0, float(np.max(mag)))))
            n = sys.n
            curves[float(a)] = {"f": th / (2 * np.pi * dt), "G_aa": mag[n, n], "rho": fm.rho,
                                "sigma": fm.sigma, "T": np.abs(fm.T_ideal)}
    return FrequencyResponses(table, curves, freq_err)


@dataclass(frozen=True)
class HinfConsistency(Outcome):
    """H-inf norms by ab13dd against grid samples and a certified upper bound, one row per ``alpha_h``."""

    rows: list

    def findings(self) -> dict:
        return {"hinf": self.rows}

    def checks(self) -> dict:
        ok = all(r.get("structural", False) or (r["sampled_max"] <= r["hinf"] * (1 + 1e-9)
                                                 and r["certificate"] == "certified") for r in self.rows)
        return {"hinf_consistent": Check(ok and bool(self.rows), [r["hinf"] for r in self.rows], None,
                                         "grid samples <= ab13dd <= certified 1.001 x ab13dd")}


def _hinf_row(inp: VerifyInputs, a: float) -> dict:
    sys = follower_lti(inp.config, a, inp.loop)
    h, th_pk = hinf_norm(sys)
    sampled = float(np.max(measures(sys, default_grid(300)).sigma))
    if not np.isfinite(h):
        # a time-headway follower: A has the cruise-speed mode on the unit circle (its
        # eigenvalue 1), where ab13dd reports an infinite norm; for alpha_h > 0 the plan
        # output observes it and sigma_max grows like 1/theta at low frequency
        # (docs/conventions.md, section 9.3). Expected only with the speed state.
        return {"alpha_h": float(a), "hinf": h, "sampled_max": sampled, "certificate": "not applicable",
                "structural": sys.speed_index is not None,
                "note": "infinite: the cruise-speed mode (eigenvalue 1) of a time-headway follower"}
    bc = band_certificate(sys, HINF_LEVEL * h, theta_lo=0.0, quantity="sigma")
    return {"alpha_h": float(a), "hinf": h, "f_peak_hz": th_pk / (2 * np.pi * inp.preset.dt),
            "sampled_max": sampled, "certified_level": HINF_LEVEL * h, "certificate": bc.status,
            "evaluations": bc.evaluations}


def check_hinf(inp: VerifyInputs, alpha0: float | None) -> HinfConsistency:
    """``||G||_inf`` by slycot ab13dd, bracketed by grid samples and the branch-and-bound
    certificate of :func:`verification.bounds.band_certificate` at ``1.001`` times it."""
    return HinfConsistency([_hinf_row(inp, a) for a in ((alpha0,) if inp.quick else (0.0, alpha0, 1.0))
                            if a is not None])


# --- 4. agreement with simulation ---------------------------------------------------------------

@dataclass(frozen=True)
class FarTheta(Outcome):
    """Far-pair Θ of a long platoon against ``rho`` (linear regime) and the preset's own runs."""

    grid: dict
    preset_runs: list

    def findings(self) -> dict:
        # finding, not a check: the preset's own Case 2 run (amplitude, duration) in the same platoon
        return {"far_theta": self.grid, "far_theta_preset_run": self.preset_runs}

    def checks(self) -> dict:
        g = self.grid
        return {"far_theta": Check(g["passed"], g["max_rel_error"], g["tolerance"],
                                   "relative abs(Theta_far - rho(theta0)), linear regime")}


def check_far_theta(inp: VerifyInputs, alpha0: float | None) -> FarTheta:
    """Θ (Eq. (67)) of the farthest pairs of a 10- (quick) or 12-CAV platoon against
    ``rho(G(exp(j theta0)))`` (:func:`verification.agreement.far_theta_grid`)."""
    p = inp.preset
    grid = ((0.2, alpha0) if inp.quick else ALPHA_GRID + (alpha0,))
    ft = far_theta_grid(p, [a for a in grid if a is not None], n_cav=10 if inp.quick else 12)
    runs = [] if inp.quick else [far_theta(p, a, n_cav=12, amplitude=None, duration=p.case2.duration)
                                 for a in (0.2, alpha0) if a is not None]
    return FarTheta(ft, runs)


@dataclass(frozen=True)
class SimulatedAlphaStar(Outcome):
    """``alpha_star_simulated`` and its distance to the analytic ``alpha*``."""

    simulated: dict
    analytic: float | None

    def findings(self) -> dict:
        return {"alpha_star_simulated": self.simulated}

    def checks(self) -> dict:
        sim, a0 = self.simulated, self.analytic
        diff = None if (sim["value"] is None or a0 is None) else abs(sim["value"] - a0)
        return {"alpha_star_vs_simulated": Check(diff is not None and diff <= TOL_ALPHA, diff, TOL_ALPHA,
                                                 f"abs(alpha*_analytic - alpha_star_simulated) ({sim['source']})")}


def check_alpha_star_simulated(inp: VerifyInputs, alpha0: float | None, from_summary: dict | None = None
                               ) -> SimulatedAlphaStar:
    """The simulated ``alpha*`` of ``hmcacc reproduce`` (``from_summary``, read beforehand, or
    recomputed around ``alpha0``; :func:`verification.agreement.alpha_star_simulated`) against ``alpha0``."""
    sim = from_summary or alpha_star_simulated(inp.preset, alpha0 if alpha0 is not None else 0.0)
    return SimulatedAlphaStar(sim, alpha0)


# --- 5. the ODD map -----------------------------------------------------------------------------

@dataclass(frozen=True)
class OddMap(Outcome):
    """:func:`verification.odd.odd_map`."""

    odd: dict

    def findings(self) -> dict:
        return {"odd": self.odd}

    def checks(self) -> dict:
        proven = all(all(v["proven"]) for v in self.odd.values() if isinstance(v, dict))
        inv = self.odd["gap_ref_invariance"]
        return {"odd_certified": Check(proven and inv is not None and inv <= ODD_INVARIANCE_TOL, inv,
                                       ODD_INVARIANCE_TOL, "all alpha* proven; spread of alpha* over g_h^ref")}


def check_odd(inp: VerifyInputs) -> OddMap:
    """``alpha*`` at the Case 2 frequency over the loop and driver parameters (quick or full grids)."""
    return OddMap(odd_map(inp.preset, QUICK_GRIDS if inp.quick else ODD_GRIDS))


# --- 6. cross-checks ----------------------------------------------------------------------------

@dataclass(frozen=True)
class CrossChecks(Outcome):
    """:func:`verification.crosscheck.run_crosscheck`."""

    result: dict

    def findings(self) -> dict:
        return {"crosscheck": self.result}

    def checks(self) -> dict:
        cc = self.result
        return {"crosscheck": Check(all(cc["passed"].values()), max(cc["max_error"].values()), None,
                                    "largest error over all comparisons [m/s^2]")}


def check_crosscheck(inp: VerifyInputs) -> CrossChecks:
    """cvxpy cross-checks of Theorems 1 and 2 and the constrained QP (45 or 210 random instances)."""
    return CrossChecks(run_crosscheck(n_instances=45 if inp.quick else 210, n_tail=2 if inp.quick else 5))
