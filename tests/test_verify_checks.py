"""The steps of ``hmcacc verify`` one by one (verification/checks.py) and the index from each claim
to the function that establishes it and its tests (verification/claims.py, docs/proofs.md)."""

import ast
import importlib
import json
import re
from pathlib import Path

import pytest

from hm_controller.studies.presets import get_preset
from hm_controller.verification import checks as ck
from hm_controller.verification.claims import CLAIMS, claims_markdown
from hm_controller.verification.frequency import measures
from hm_controller.verification.lti import follower_lti

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def paper():
    return ck.VerifyInputs.of(get_preset("paper"), quick=True)


@pytest.fixture(scope="module")
def stars(paper):
    return ck.AlphaStars(ck.alpha_star_theta0(paper), ck.alpha_star_scalar(paper), ck.alpha_star_band_scan(paper))


def test_lti_check_reports_the_worst_row(paper):
    r = ck.check_lti_vs_simulator(paper)
    c = r.checks()["lti_vs_simulator"]
    assert c.passed and c.value == max(row["max"] for row in r.rows) <= ck.TOL_LTI
    assert r.findings() == {"lti_vs_simulator": r.rows}


def test_alpha_star_checks_are_certified(paper, stars):
    """The Case 2 bracket is proven and lies within its tolerance; the paper's band fails at 0
    with a proven witness (no alpha is band stable), which the band check accepts as proven."""
    c = stars.checks()
    assert c["alpha_star_certified"].passed and c["alpha_star_band_certified"].passed
    a0 = stars.theta0
    assert a0.alpha_lo == a0.value and a0.alpha_hi - a0.alpha_lo <= a0.tol
    assert a0.amplification_lo <= 1.0 < a0.amplification_hi
    f = stars.findings()
    assert list(f)[:3] == ["alpha_star_scalar_ideal_preview", "alpha_star_scalar_detail", "alpha_star_analytic"]
    assert f["alpha_star_analytic"] == a0.value and f["alpha_star_band"] is None


def test_frequency_check_and_the_strict_alpha_star(paper, stars):
    """The resolvent agrees with python-control; the strict alpha* is the largest tabled alpha with
    sampled sigma_max <= 1 (none for the paper preset: ||G||_inf > 1 everywhere)."""
    r = ck.check_frequency_responses(paper, stars.theta0.value)
    assert r.checks()["freq_vs_python_control"].passed and r.freq_err <= ck.TOL_FREQ
    alphas = [row["alpha_h"] for row in r.table]
    assert alphas == sorted(alphas) and stars.theta0.value in alphas
    strict = r.findings()["alpha_star_strict"]
    assert strict["value"] is None and strict["min_sigma_max_over_alpha"] > 1.0
    for row in r.table:
        sys = follower_lti(paper.config, row["alpha_h"], paper.loop)
        assert row["sigma_max_grid"] == pytest.approx(float(measures(sys, ck.default_grid(200)).sigma.max()))
    assert set(r.curves) <= set(alphas)


def test_hinf_check_brackets_the_norm(paper, stars):
    r = ck.check_hinf(paper, stars.theta0.value)
    (row,) = r.rows
    assert r.checks()["hinf_consistent"].passed
    assert row["sampled_max"] <= row["hinf"] * (1 + 1e-9) and row["certificate"] == "certified"
    assert ck.check_hinf(paper, None).checks()["hinf_consistent"].passed is False     # nothing checked


def test_far_theta_check_in_the_linear_regime(paper):
    r = ck.check_far_theta(paper, None)
    (row,) = r.grid["rows"]
    assert row["alpha_h"] == 0.2 and row["linear"] and r.preset_runs == []
    c = r.checks()["far_theta"]
    assert c.passed and c.value == pytest.approx(row["rel_error"]) and c.value <= c.tolerance


def test_simulated_check_compares_with_the_analytic_alpha_star(paper, tmp_path):
    """From a summary (no simulation): passed within TOL_ALPHA of the analytic value, failed beyond
    it or without an analytic value."""
    from hm_controller.verification.agreement import TOL_ALPHA, alpha_star_simulated
    f = tmp_path / "summary.json"
    f.write_text(json.dumps({"claims": {"string_stability_odd": {"alpha_star_simulated": 0.33}}}))
    sim = alpha_star_simulated(paper.preset, 0.0, f)
    assert ck.check_alpha_star_simulated(paper, 0.33 + 0.5 * TOL_ALPHA, sim).checks()["alpha_star_vs_simulated"].passed
    far = ck.check_alpha_star_simulated(paper, 0.33 + 2 * TOL_ALPHA, sim).checks()["alpha_star_vs_simulated"]
    assert not far.passed and far.value == pytest.approx(2 * TOL_ALPHA)
    assert not ck.check_alpha_star_simulated(paper, None, sim).checks()["alpha_star_vs_simulated"].passed


def test_odd_check_is_proven_and_gap_ref_invariant(paper):
    r = ck.check_odd(paper)
    c = r.checks()["odd_certified"]
    assert c.passed and c.value <= ck.ODD_INVARIANCE_TOL
    assert set(r.odd) >= set(ck.QUICK_GRIDS)


def test_failed_comparisons_fail_their_checks():
    """The checks' own logic: any failed comparison fails the check (crosscheck), a spread of
    alpha* over g_h^ref or an unproven alpha* fails the ODD check."""
    cc = ck.CrossChecks({"passed": {"a": True, "b": False}, "max_error": {"a": 1e-9, "b": 2e-5}})
    assert cc.checks()["crosscheck"] == ck.Check(False, 2e-5, None, "largest error over all comparisons [m/s^2]")
    base = {"reaction_delay": {"proven": [True, True]}, "gap_ref_invariance": 0.0}
    assert ck.OddMap(base).checks()["odd_certified"].passed
    assert not ck.OddMap({**base, "gap_ref_invariance": 2e-3}).checks()["odd_certified"].passed
    assert not ck.OddMap({**base, "reaction_delay": {"proven": [True, False]}}).checks()["odd_certified"].passed
    assert not ck.OddMap({**base, "gap_ref_invariance": None}).checks()["odd_certified"].passed


def test_every_claim_names_a_function_and_tests_that_exist():
    """The index does not rot: functions import, tests are defined in the files named."""
    keys = [c.key for c in CLAIMS]
    assert len(keys) == len(set(keys))
    for c in CLAIMS:
        assert c.kind in ("check", "finding")
        for dotted in (c.function, c.step):
            mod, _, name = dotted.rpartition(".")
            assert callable(getattr(importlib.import_module(f"hm_controller.verification.{mod}"), name)), dotted
        assert c.tests
        for t in c.tests:
            path, _, name = t.partition("::")
            tree = ast.parse((ROOT / path).read_text(encoding="utf-8"))
            assert name in {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}, t


def test_the_checks_of_the_steps_are_the_claimed_checks(paper, stars):
    """Every check a step returns has a claim of kind "check" and the same step, and back."""
    claimed = {c.key: c.step for c in CLAIMS if c.kind == "check"}
    produced = {}
    fake = {
        "checks.check_lti_vs_simulator": ck.LtiAgreement([{"max": 0.0}]),
        "checks.check_frequency_responses": ck.FrequencyResponses([{"alpha_h": 0.0, "sigma_max_grid": 2.0}], {}, 0.0),
        "checks.check_hinf": ck.HinfConsistency([]),
        "checks.check_far_theta": ck.FarTheta({"passed": True, "max_rel_error": 0.0, "tolerance": 0.03}, []),
        "checks.check_alpha_star_simulated": ck.SimulatedAlphaStar({"value": 0.3, "source": "summary"}, 0.3),
        "checks.check_odd": ck.OddMap({"gap_ref_invariance": 0.0}),
        "checks.check_crosscheck": ck.CrossChecks({"passed": {"a": True}, "max_error": {"a": 0.0}}),
    }
    for step, outcome in fake.items():
        produced.update({name: step for name in outcome.checks()})
    for name in stars.checks():
        produced[name] = claimed[name]           # the three bisections share one outcome
    assert produced == claimed
    assert claimed["alpha_star_certified"] == "checks.alpha_star_theta0"


def test_docs_hold_the_index_and_verify_md_lists_the_claims_of_its_run():
    doc = (ROOT / "docs" / "proofs.md").read_text(encoding="utf-8")
    assert "\n".join(claims_markdown()) in doc
    quick = {"checks": {"crosscheck": {}}, "alpha_star_band_proof": {"value": None}, "alpha_star_theta0_proof": None,
             "far_theta_preset_run": []}
    rows = claims_markdown(quick)[2:]
    assert [r.split("`")[1] for r in rows] == ["crosscheck", "alpha_star_band_proof"]
    assert all(len(re.findall(r"(?<!\\)\|", r)) == 6 for r in claims_markdown())     # pipes escaped in cells
