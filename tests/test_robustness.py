"""Robustness of the claims in ``hmcacc reproduce``: its sweeps agree with the nominal runs at the
preset's own point, and the report says where each claim holds (on a reduced preset)."""

import dataclasses as dc
import json

import numpy as np
import pytest

pytest.importorskip("pyarrow")

from hm_controller.studies import reproduce as R  # noqa: E402
from hm_controller.studies.robustness import (RobustnessPlan, dimension, expected_runs, robustness_specs,  # noqa: E402
                                          summary_line)
from hm_controller.validation import ParameterError  # noqa: E402
from test_sim_reproduce import _small  # noqa: E402  (the reduced preset of the reproduce tests)


PLAN = R.EvaluationPlan(alpha_grid=(0.0, 0.3, 0.5, 1.0), case3_grid=(0.0, 0.15, 0.3, 1.0),
                        fig5_alphas=(0.0, 0.3, 0.5, 1.0))
#: The preset's reaction delay (0.8 s) is on both grids: the sweeps must reproduce the nominal runs there.
RPLAN = RobustnessPlan(case1_delays=(0.6, 0.8), delays=(0.8, 1.0), periods=(12.0, 18.0),
                       case2_periods=(6.0, 15.0), population=2)


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("rob")
    seen = []
    summ = R.reproduce(_small(), out, plots=False, progress=seen.append, plan=PLAN, robustness=RPLAN)
    return out, summ, seen


def test_every_claim_reports_its_robustness(result):
    out, summ, seen = result
    on_disk = json.loads((out / "summary.json").read_text())
    skipped = on_disk["claims"]["perceived_safety"]["robustness"]["period"]["skipped"]
    assert sum(s.startswith("robustness") for s in seen) == expected_runs(RPLAN) - 2 * len(skipped)
    for name, claim in on_disk["claims"].items():
        rob = claim["robustness"]
        assert rob["figure"] == f"robustness_{name}.png"
        dims = {k: d for k, d in rob.items() if isinstance(d, dict) and "holds" in d}
        assert "driver_population" in dims and len(dims) >= 2, name
        for d in dims.values():
            assert d["n"] == len(d["values"]) == len(d["holds"])
            assert d["fraction"] == pytest.approx(np.mean(d["holds"]))
            for ys in d["series"].values():
                assert len(ys) == d["n"]
        assert rob["summary"] == summary_line(rob)
    assert on_disk["claims"]["perceived_safety"]["robustness"]["period"]["skipped"] == [15.0]
    report = (out / "REPORT.md").read_text()
    assert "## Robustness: where each claim holds" in report and "Where the claims fail" in report
    amp = on_disk["claims"]["traffic_influence"]["robustness"]["amplitude"]
    assert amp["by_alpha_h"]["0"]["peak"] >= amp["by_alpha_h"]["0"]["rms"] > 0


def _at(d, x):
    return d["values"].index(x)


def test_sweeps_reproduce_the_nominal_runs_at_the_presets_point(result):
    """Two code paths: the nominal runs (run_scenario) and the sweep runs (one hmcacc simulate each)."""
    _, summ, _ = result
    c = summ["claims"]
    delay = _small().reaction_delay
    s = c["smooth_takeover"]["robustness"]["reaction_delay"]
    i = _at(s, delay)
    assert s["series"]["min accel direct [m/s²]"][i] == pytest.approx(c["smooth_takeover"]["ours"]["min_accel_direct"], abs=1e-12)
    assert s["series"]["min accel linear [m/s²]"][i] == pytest.approx(c["smooth_takeover"]["ours"]["min_accel_linear"], abs=1e-12)
    assert s["holds"][i] == c["smooth_takeover"]["holds"]
    p = c["perceived_safety"]["robustness"]["reaction_delay"]
    assert p["series"]["accel-range reduction 0.3 vs 1 [-]"][_at(p, delay)] == pytest.approx(
        c["perceived_safety"]["accel_range_reduction"], abs=1e-12)
    pp = c["perceived_safety"]["robustness"]["period"]
    assert pp["series"]["accel-range reduction 0.3 vs 1 [-]"][_at(pp, 6.0)] == pytest.approx(
        c["perceived_safety"]["accel_range_reduction"], abs=1e-12)
    a = c["actual_safety"]["robustness"]["reaction_delay"]
    for alpha in ("0.3", "1"):
        assert a["series"][f"min gap α_h = {alpha} [m]"][_at(a, delay)] == pytest.approx(
            c["actual_safety"]["min_gap"][alpha], abs=1e-12)
    assert a["holds"][_at(a, delay)] == c["actual_safety"]["holds"]
    th = c["actual_safety"]["robustness"]["threshold"]
    assert th["holds"][_at(th, _small().gap_safe)] == c["actual_safety"]["holds"]
    t = c["traffic_influence"]["robustness"]["reaction_delay"]
    for alpha in ("0", "1"):
        assert t["series"][f"duration α_h = {alpha} [s]"][_at(t, delay)] == pytest.approx(
            c["traffic_influence"]["duration_s"][alpha], abs=1e-12)
    tt = c["traffic_influence"]["robustness"]["threshold"]
    assert tt["holds"][_at(tt, _small().case2.speed_threshold)] == c["traffic_influence"]["holds"]


def test_population_is_a_prefix_and_the_same_for_every_grid_point():
    small, large = (robustness_specs(dc.replace(RPLAN, population=n), "paper")["case1_population"] for n in (2, 3))
    assert [r.params for r in small.runs if r.sample < 2] == [r.params for r in large.runs if r.sample < 2]
    direct = [r.params["driver_scale.q_g"] for r in large.runs if r.params["strategy"] == "direct"]
    linear = [r.params["driver_scale.q_g"] for r in large.runs if r.params["strategy"] == "linear"]
    assert direct == linear and len(set(direct)) == 3
    assert expected_runs(RPLAN) == sum(len(s.runs) for s in robustness_specs(RPLAN, "paper").values()) + 4


def test_dimension_intervals_and_plan_checks():
    d = dimension("reaction_delay", "s", [0.5, 0.6, 0.7, 0.8, 0.9], [False, True, True, False, True], {}, None)
    assert d["holds_on"] == [[0.6, 0.7], [0.9, 0.9]] and d["fails_on"] == [[0.5, 0.5], [0.8, 0.8]]
    assert d["fraction"] == 0.6
    with pytest.raises(ParameterError, match="population"):
        RobustnessPlan(population=0)
    with pytest.raises(ParameterError, match="delay_range"):
        RobustnessPlan(delay_range=(1.2, 0.5))


def test_robustness_figure(result):
    from hm_controller.studies.plots import fig_robustness
    png = fig_robustness("traffic_influence", result[1]["claims"]["traffic_influence"]["robustness"])
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


def test_speed_deviation_of_a_sinusoid():
    from hm_controller.sim.measures import speed_deviation
    t = np.arange(0.0, 40.0, 0.01)                       # 4 whole periods of 10 s
    v = 10.0 + np.column_stack([0.5 * np.sin(2 * np.pi * t / 10.0), 0.3 * np.cos(2 * np.pi * t / 10.0)])
    peak, rms = speed_deviation(v, 10.0)
    assert peak == pytest.approx(0.5, abs=1e-6)
    assert rms == pytest.approx(np.sqrt((0.5 ** 2 + 0.3 ** 2) / 4), rel=1e-9)   # mean of A²/2 over the two


def test_simulate_traffic_flag(tmp_path, capsys):
    from hm_controller.cli import main
    args = ["simulate", "--csv", str(tmp_path / "t.csv"), "--json", str(tmp_path / "m.json")]
    assert main(args + ["--case", "case3", "--traffic"]) == 2
    assert "--traffic applies to case2 only" in capsys.readouterr().err
