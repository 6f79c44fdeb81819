"""The ``paper`` preset: stable names, plausible values, validation."""

import dataclasses as dc

import pytest

from hm_controller.studies.presets import Case2, get_preset
from hm_controller.validation import ParameterError


def test_unknown_preset_names_the_known_ones():
    with pytest.raises(ParameterError, match="preset must be one of paper, headway, got 'nope'"):
        get_preset("nope")


def test_paper_preset_is_physically_plausible():
    P = get_preset("paper")
    c = P.controller
    assert 0.5 <= P.reaction_delay <= 1.0
    assert P.cacc_headway == 0.5 and 1.2 <= P.human_headway <= 2.0
    assert c.machine.gap_ref == pytest.approx(P.cacc_gap)
    assert c.human.gap_ref == pytest.approx(P.human_gap) and P.human_gap > P.cacc_gap
    assert c.machine.q_g < c.human.q_g
    assert P.n_cav == 5 and P.n_upstream == 10 and P.case1.alpha_constant == 0.3
    assert P.case1.duration > P.case1.t_takeover + P.case1.ramp_time
    assert P.a_min_veh < P.case3.decel < P.hard_brake < 0
    assert 0.0 < P.idm.T and P.idm.equilibrium_gap(P.cruise_speed) > P.standstill_gap
    assert P.reaction_steps == round(P.reaction_delay / c.dt)


def test_preset_validation():
    P = get_preset()
    with pytest.raises(ParameterError, match="v2v_delay"):
        dc.replace(P, v2v_delay=0)
    with pytest.raises(ParameterError, match="case2.amplitude"):
        dc.replace(P, case2=dc.replace(P.case2, amplitude=20.0))
    with pytest.raises(ParameterError, match="eval_periods"):
        Case2(duration=30.0, period=10.0, eval_periods=4)


def test_preset_parts_must_have_their_types():
    import dataclasses as dc

    from hm_controller.validation import ParameterError
    for part in ("controller", "idm", "case1", "case2", "case3"):
        with pytest.raises(ParameterError, match=f"{part} must be a"):
            dc.replace(get_preset(), **{part: None})
