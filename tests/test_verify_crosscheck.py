"""cvxpy cross-checks of the Stackelberg QP and of the human reaction (verification.crosscheck)."""

import numpy as np
import pytest

from hm_controller.core.controller import solve_gmpc
from hm_controller.verification.crosscheck import (TOL_HUMAN, TOL_U_M, cvxpy_human, cvxpy_machine,
                                                   random_instance, run_crosscheck)


def test_crosscheck_small_run_agrees():
    out = run_crosscheck(n_instances=9, seed=11, n_tail=1)
    assert out["n_constrained"] == 3
    assert out["n_with_active_constraints"] >= 3
    for key, err in out["max_error"].items():
        assert err <= out["tolerance"][key], (key, err)
    assert all(out["passed"].values())


def test_constrained_instances_really_bind(rng):
    inst = random_instance(rng, constrained=True)
    qp = solve_gmpc(inst.config, inst.alpha, inst.state, inst.preview, inst.speed)[0]
    assert qp.active and not qp.violated
    # dropping the constraints changes the cvxpy solution: they matter
    from dataclasses import replace
    from hm_controller.core.params import NO_CONSTRAINTS
    free = replace(inst, config=replace(inst.config, constraints=NO_CONSTRAINTS))
    u_free = cvxpy_machine(free)
    u_con = cvxpy_machine(inst)
    assert np.max(np.abs(u_con - qp.U_m)) < TOL_U_M
    assert np.max(np.abs(u_free - u_con)) > 1e-4


def test_human_qp_detects_a_wrong_reaction(rng):
    """The human cross-check can fail: a reaction computed for another authority disagrees."""
    from hm_controller.core.human import human_reaction
    inst = random_instance(rng)
    cfg = inst.config
    U_m = rng.normal(size=cfg.horizon - 1)
    ref = cvxpy_human(cfg.model, inst.alpha, cfg.human, inst.state, U_m)
    _, uh = human_reaction(cfg.model, inst.alpha, cfg.human, cfg.horizon).rollout(inst.state, U_m)
    assert np.max(np.abs(ref - uh)) < TOL_HUMAN
    other = np.clip(inst.alpha + 0.2, 0.0, 1.0) if np.all(inst.alpha < 0.8) else inst.alpha * 0.5
    _, wrong = human_reaction(cfg.model, other, cfg.human, cfg.horizon).rollout(inst.state, U_m)
    assert np.max(np.abs(ref - wrong)) > 1e3 * TOL_HUMAN


def test_bad_instance_count():
    from hm_controller.validation import ParameterError
    with pytest.raises(ParameterError, match="n_instances"):
        run_crosscheck(n_instances=1)
