"""The index from each claim of ``hmcacc verify`` to the function that establishes it and the tests
that check that function.

A *claim* is a check of ``verify.json["checks"]`` (it holds or not; the exit code counts the
failures) or a finding of ``verify.json`` (a value with its certificate, not pass/fail). Each
:class:`Claim` names the function that establishes it (``module.function``, below
``hm_controller.verification``), the step of :mod:`verification.checks` that runs it in
``hmcacc verify``, and the tests (pytest node ids) that check that function. ``VERIFY.md`` lists
the claims of its run (:func:`claims_markdown`) and ``docs/proofs.md`` holds the whole index;
``tests/test_verify_checks.py`` checks that every function and test named here exists and that
``docs/proofs.md`` holds this index.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Claim", "CLAIMS", "claims_markdown", "claim_rows"]


@dataclass(frozen=True)
class Claim:
    """One claim of ``hmcacc verify``.

    Attributes
    ----------
    key : str
        Its name: a key of ``verify.json["checks"]`` (``kind="check"``) or of ``verify.json``.
    kind : str
        ``"check"`` or ``"finding"``.
    statement : str
        What it says.
    function : str
        ``module.function`` (below ``hm_controller.verification``) that establishes it.
    step : str
        ``module.function`` of the ``hmcacc verify`` step that runs it (:mod:`verification.checks`).
    tests : tuple of str
        pytest node ids (``tests/file.py::test``) of the tests that check ``function`` and ``step``.
    """

    key: str
    kind: str
    statement: str
    function: str
    step: str
    tests: tuple


#: Every claim of ``hmcacc verify``: the checks in the order they run, then the findings.
CLAIMS = (
    Claim("lti_vs_simulator", "check",
          "the LTI follower and the simulator's follower agree within 1e-9 [m/s^2, m]",
          "agreement.lti_vs_simulator", "checks.check_lti_vs_simulator",
          ("tests/test_verify_lti.py::test_lti_matches_simulator",
           "tests/test_verify_lti.py::test_a_wrong_model_is_detected",
           "tests/test_verify_checks.py::test_lti_check_reports_the_worst_row")),
    Claim("alpha_star_certified", "check",
          "both ends of the alpha* bracket at the Case 2 frequency are proven (Stein inertia)",
          "bounds.alpha_star", "checks.alpha_star_theta0",
          ("tests/test_verify_bounds.py::test_alpha_star_bracket_and_certificate",
           "tests/test_verify_bounds.py::test_stein_certificate_counts_eigenvalues_outside",
           "tests/test_verify_checks.py::test_alpha_star_checks_are_certified")),
    Claim("alpha_star_band_certified", "check",
          "the band alpha* at scan points is proven: a witness, or a certificate on [theta_lo, pi]",
          "bounds.band_certificate", "checks.alpha_star_band_scan",
          ("tests/test_verify_bounds.py::test_band_rho_certificate_and_witness",
           "tests/test_verify_checks.py::test_alpha_star_checks_are_certified")),
    Claim("freq_vs_python_control", "check",
          "the batched resolvent response equals python-control's within 1e-9 (relative)",
          "frequency.response_at", "checks.check_frequency_responses",
          ("tests/test_verify_bounds.py::test_response_matches_python_control",
           "tests/test_verify_checks.py::test_frequency_check_and_the_strict_alpha_star")),
    Claim("hinf_consistent", "check",
          "grid samples <= the ab13dd H-inf norm <= a certified 1.001 x it (infinite, structural, with "
          "a time-headway follower)",
          "bounds.hinf_norm", "checks.check_hinf",
          ("tests/test_verify_bounds.py::test_band_certificate_sigma_brackets_ab13dd",
           "tests/test_verify_checks.py::test_hinf_check_brackets_the_norm")),
    Claim("far_theta", "check",
          "far-pair Theta (Eq. (67)) of a long simulated platoon is within 3 % of rho(theta0), linear regime",
          "agreement.far_theta_grid", "checks.check_far_theta",
          ("tests/test_headway.py::test_far_platoon_theta_brackets_the_band_alpha",
           "tests/test_verify_bounds.py::test_far_platoon_ratio_is_spectral_radius",
           "tests/test_verify_checks.py::test_far_theta_check_in_the_linear_regime")),
    Claim("alpha_star_vs_simulated", "check",
          "the simulated alpha* of hmcacc reproduce is within 0.01 of the analytic alpha*",
          "agreement.alpha_star_simulated", "checks.check_alpha_star_simulated",
          ("tests/test_verify_checks.py::test_simulated_check_compares_with_the_analytic_alpha_star",
           "tests/test_files.py::test_verify_refuses_a_bad_summary_before_computing",
           "tests/test_verify_cli.py::test_verify_quick_passes_on_paper_preset")),
    Claim("odd_certified", "check",
          "every alpha* of the ODD map is proven, and alpha* does not depend on g_h^ref (spread <= 1e-3)",
          "odd.odd_map", "checks.check_odd",
          ("tests/test_sweep.py::test_alpha_star_kind_agrees_with_the_odd_map",
           "tests/test_verify_checks.py::test_odd_check_is_proven_and_gap_ref_invariant")),
    Claim("crosscheck", "check",
          "cvxpy (Clarabel, OSQP) agrees with the production QP and Theorems 1 and 2 (U_m 1e-6, human 1e-8)",
          "crosscheck.run_crosscheck", "checks.check_crosscheck",
          ("tests/test_verify_crosscheck.py::test_crosscheck_small_run_agrees",
           "tests/test_verify_crosscheck.py::test_human_qp_detects_a_wrong_reaction",
           "tests/test_verify_checks.py::test_failed_comparisons_fail_their_checks")),
    Claim("alpha_star_band_proof", "finding",
          "rho(G) < 1 on [theta_lo, pi] and internal stability, proven for every alpha_h of [0, alpha_star_band] "
          "(Taylor models in alpha_h)",
          "proofs.sweep.alpha_star_band_proof", "checks.prove_band",
          ("tests/test_verify_taylor.py::test_headway_band_box_is_proven_and_agrees_with_the_dense_grid",
           "tests/test_verify_proofs.py::test_reported_range_is_what_was_proven",
           "tests/test_verify_enclosure.py::test_both_enclosures_keep_the_contract_on_the_same_box",
           "tests/test_verify_enclosure.py::test_ball_enclosure_contains_the_taylor_model_values")),
    Claim("alpha_star_theta0_proof", "finding",
          "rho(G) < 1 at the Case 2 frequency and internal stability, proven for every alpha_h of an interval",
          "proofs.sweep.alpha_star_band_proof", "checks.prove_theta0",
          ("tests/test_verify_taylor.py::test_a_box_across_alpha_star_is_not_proven",
           "tests/test_verify_proofs.py::test_unstable_alpha_interval_not_certified",
           "tests/test_verify_cli.py::test_proof_pieces_on_a_local_dask_cluster_give_the_serial_claim")),
    Claim("alpha_star_robust", "finding",
          "the largest alpha_h string stable for every sampled driver of the box (SAMPLED, worst driver as "
          "witness)",
          "robust.alpha_star_robust", "checks.robust_alpha_star",
          ("tests/test_verify_proofs.py::test_robust_alpha_star_of_the_belief_alone_is_the_float_alpha_star",
           "tests/test_verify_proofs.py::test_true_driver_equal_to_belief_reproduces_the_belief_model")),
    Claim("alpha_star_strict", "finding",
          "the largest alpha_h of the table with sampled sigma_max <= 1 (the strict bound ||G||_inf <= 1)",
          "frequency.measures", "checks.check_frequency_responses",
          ("tests/test_verify_bounds.py::test_spectral_radius_below_largest_singular_value",
           "tests/test_verify_checks.py::test_frequency_check_and_the_strict_alpha_star")),
    Claim("alpha_star_scalar_ideal_preview", "finding",
          "alpha* of the classical scalar criterion |T| <= 1 at the Case 2 frequency (ideal preview)",
          "bounds.alpha_star", "checks.alpha_star_scalar",
          ("tests/test_verify_bounds.py::test_alpha_star_scalar_criterion",)),
    Claim("measures_over_alpha", "finding",
          "rho, sigma_max, |T| and the slowest pole of the follower over alpha_h",
          "frequency.measures", "checks.check_frequency_responses",
          ("tests/test_verify_bounds.py::test_far_platoon_ratio_is_spectral_radius",
           "tests/test_verify_bounds.py::test_ideal_preview_transfer_is_one_at_dc_and_matches_time_domain")),
    Claim("far_theta_preset_run", "finding",
          "far-pair Theta with the preset's own Case 2 run (start-up transients included; not a check)",
          "agreement.far_theta", "checks.check_far_theta",
          ("tests/test_headway.py::test_far_platoon_theta_brackets_the_band_alpha",)),
)


def claim_rows(claims=CLAIMS) -> list:
    """Markdown table lines of ``claims``: claim, statement, function, step, tests."""
    out = ["| claim | what it states | established by | step of `hmcacc verify` | tests |",
           "| --- | --- | --- | --- | --- |"]
    for c in claims:
        tests = "<br>".join(f"`{t}`" for t in c.tests)
        statement = c.statement.replace("|", "\\|").replace("*", "\\*")   # a pipe ends the cell, * emphasises
        out.append(f"| `{c.key}` ({c.kind}) | {statement} | `verification.{c.function}` | "
                   f"`verification.{c.step}` | {tests} |")
    return out


def claims_markdown(result: dict | None = None) -> list:
    """The index as Markdown lines; with ``result`` (``verify.json``) only the claims it reports.

    Parameters
    ----------
    result : dict, optional
        The content of ``verify.json``: a check is reported if it is in ``result["checks"]``, a
        finding if its key is in ``result`` and neither ``None`` nor empty (not run).
    """
    if result is None:
        return claim_rows(CLAIMS)
    checks = result.get("checks", {})

    def reported(c: Claim) -> bool:
        if c.kind == "check":
            return c.key in checks
        v = result.get(c.key)
        return v is not None and v != []
    return claim_rows(tuple(c for c in CLAIMS if reported(c)))
