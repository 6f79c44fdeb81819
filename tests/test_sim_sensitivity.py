"""Parameter perturbations of the sensitivity study (no simulation runs)."""

import pytest

from hm_controller.studies.presets import get_preset
from hm_controller.studies.sensitivity import PARAMETERS, markdown_table, perturb
from hm_controller.validation import ParameterError

P = get_preset()


def test_perturb_scales_only_the_named_parameter():
    Q = perturb(P, "human.q_g", 1.2)
    assert Q.controller.human.q_g == pytest.approx(1.2 * P.controller.human.q_g)
    assert Q.controller.human.q_v == P.controller.human.q_v and Q.controller.machine == P.controller.machine
    Q = perturb(P, "human_headway", 0.8)
    assert Q.controller.human.gap_ref == pytest.approx(P.standstill_gap + 0.8 * P.human_headway * P.cruise_speed)
    Q = perturb(P, "case2.period", 1.2)
    assert Q.case2.duration / Q.case2.period == pytest.approx(P.case2.duration / P.case2.period)
    for name in PARAMETERS:
        assert perturb(P, name, 1.0) == P
    with pytest.raises(ParameterError, match="parameter must be one of"):
        perturb(P, "nope", 1.0)


def test_markdown_table_marks_failing_claims():
    fig = {"smooth_takeover": (-5.0, -1.0, True), "alpha_star": (0.4, False),
           "accel_range_reduction": (0.6, True), "actual_safety": (3.0, 3.0, 1.0, True),
           "duration_reduction": (0.9, True)}
    text = markdown_table([("nominal", 1.0, fig)])
    assert "| nominal | 1 | -5.00 / -1.00 | 0.400 ✗ | 60.0 % |" in text
