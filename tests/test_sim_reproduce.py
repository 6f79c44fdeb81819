"""The reproduce pipeline: bisection, claims, files (on a reduced preset to stay fast)."""

import dataclasses as dc
import json

import numpy as np
import pytest

from hm_controller.studies.presets import get_preset
from hm_controller.studies import reproduce as R
from hm_controller.validation import ParameterError


def test_bisection_finds_a_known_threshold_to_the_resolution():
    for thr in (0.327, 0.05, 0.9871):
        calls = []

        def stable(a):
            calls.append(a)
            return a < thr
        a, (lo, hi), trace = R.bisect_alpha_star(stable, 0.0, 1.0, tol=0.005)
        assert lo == a and lo < thr <= hi and hi - lo <= 0.005
        assert len(trace) == len(calls) == int(np.ceil(np.log2(1.0 / 0.005)))


def _small():
    P = get_preset()
    per = 6.0
    return dc.replace(P, n_cav=3, n_upstream=2,
                      case1=dc.replace(P.case1, duration=16.0),
                      case2=dc.replace(P.case2, period=per, duration=5 * per, eval_periods=2, t_start=1.0,
                                       traffic_duration=30.0, traffic_periods=1.0),
                      case3=dc.replace(P.case3, duration=12.0))


#: A reduced plan: few grid points, and Fig. 5 shows runs that exist.
SMALL_PLAN = R.EvaluationPlan(alpha_grid=(0.0, 0.3, 0.5, 1.0), case3_grid=(0.0, 0.3, 1.0),
                              fig5_alphas=(0.0, 0.3, 0.5, 1.0))


@pytest.fixture(scope="module")
def small_eval():
    return R.evaluate(_small(), SMALL_PLAN)


@pytest.mark.parametrize("field,value,message", [
    ("alpha_grid", (0.0, 0.5, 1.0), "must contain 0.3"),
    ("case3_grid", (0.0, 0.3), "must contain 1"),
    ("traffic_alphas", (0.3, 1.0), "must contain 0"),
    ("alpha_grid", (0.0, 1.0, 0.3), "increasing values in \\[0, 1\\]"),
    ("fig5_alphas", (0.0, 1.5), "increasing values"),
    ("bisection_tol", 0.0, "bisection_tol"),
])
def test_plan_is_validated(field, value, message):
    with pytest.raises(ParameterError, match=message):
        R.EvaluationPlan(**{field: value})


def test_claims_have_the_required_keys(small_eval):
    c = small_eval.claims
    assert set(c) == {"smooth_takeover", "string_stability_odd", "perceived_safety", "actual_safety",
                      "traffic_influence"}
    for entry in c.values():
        assert {"paper", "ours", "holds"} <= set(entry) and isinstance(entry["holds"], bool)
    assert "alpha_star_simulated" in c["string_stability_odd"]
    assert "accel_range_reduction" in c["perceived_safety"]
    assert "max_safe_alpha_h" in c["actual_safety"]
    assert "duration_reduction" in c["traffic_influence"]


def test_alpha_star_is_consistent_with_the_runs(small_eval):
    ev = small_eval
    a = ev.alpha_star
    lo, hi = ev.alpha_star_bracket
    if np.isfinite(a) and hi > lo:
        assert hi - lo <= ev.plan.bisection_tol
        assert R.case2_point(ev.preset, lo).stable
        assert not R.case2_point(ev.preset, hi).stable


def test_reproduce_writes_every_file(tmp_path):
    seen = []
    out = tmp_path / "res"
    summ = R.reproduce(_small(), out, plots=True, progress=seen.append, plan=SMALL_PLAN)
    names = {p.name for p in out.iterdir()}
    assert {"summary.json", "REPORT.md", "case2_odd.csv", "case3_safety.csv", "traffic_influence.csv",
            "fig3_takeover.png", "fig9_traffic.png"} <= names
    assert not [n for n in names if n.endswith(".tmp")]
    data = json.loads((out / "summary.json").read_text())
    assert data["claims"].keys() == summ["claims"].keys()
    assert "| claim | paper | ours | holds |" in (out / "REPORT.md").read_text()
    assert seen and seen[-1] == "figures"
