"""Online identification of the driver (hm_controller/identify.py, docs/identification.md)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from hm_controller.core.dynamics import PairModel
from hm_controller.core.human import reaction_of
from hm_controller.identify.identifier import (BeliefAdaptation, DriverIdentifier, IdentifierConfig, identifiable,
                                    weights_from)
from hm_controller.core.params import Weights
from hm_controller.validation import ParameterError

DT, K = 0.1, 30
BELIEF = Weights(q_v=1.0, q_g=0.1, r=1.0, gap_ref=14.0, name="human")


def synthetic(true: Weights, delay: int, n_steps: int, alpha: float = 0.3, seed: int = 1):
    """Random states and plans, and the true driver's Theorem 1 command to the plan of ``k - delay``."""
    rng = np.random.default_rng(seed)
    n = K - 1
    alphas = np.full(n, alpha)
    rx = reaction_of(PairModel(DT), alphas, true)
    X = np.column_stack([rng.normal(0, 0.5, n_steps), true.gap_ref + rng.normal(0, 2, n_steps)])
    U = np.cumsum(rng.normal(0, 0.05, (n_steps, n)), axis=1)
    y = np.array([rx.first_command(X[max(k - delay, 0)], U[max(k - delay, 0)]) for k in range(n_steps)])
    return X, U, alphas, y


def run(idf, X, U, alphas, y):
    for k in range(y.size):
        idf.observe(X[k], U[k], alphas, float(y[k]))
    return idf.estimate


def rel_errors(est, true):
    tv = identifiable(true)
    return {k: abs(getattr(est, k) / tv[k] - 1.0) for k in tv}


def test_scaling_all_weights_leaves_the_reaction_unchanged():
    """The identifiable parameters are the ratios: Eqs. (19)-(25) are invariant to one common factor."""
    alphas = np.full(K - 1, 0.4)
    a = reaction_of(PairModel(DT), alphas, Weights(0.7, 0.2, 1.3, 12.0))
    b = reaction_of(PairModel(DT), alphas, Weights(0.7 * 5, 0.2 * 5, 1.3 * 5, 12.0))
    np.testing.assert_allclose(b.K_h, a.K_h, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(b.L, a.L, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(b.ell, a.ell, rtol=1e-10, atol=1e-14)


def test_coefficients_give_the_first_command():
    """c(theta) . [dv, g, U_m, 1] is Theorem 1's u_{h,1} (Eqs. (18), (44)), by an independent rollout."""
    idf = DriverIdentifier(DT, K, BELIEF)
    true = Weights(0.3, 0.05, 2.0, 16.0)
    alphas = np.linspace(0.2, 0.6, K - 1)
    th = np.log(list(identifiable(true).values()))
    c = idf.coefficients(th, alphas)[0]
    rng = np.random.default_rng(3)
    x, U = np.array([0.3, 15.0]), rng.normal(0, 0.2, K - 1)
    _, U_h = reaction_of(PairModel(DT), alphas, true).rollout(x, U)
    assert c @ np.concatenate([x, U, [1.0]]) == pytest.approx(U_h[0], rel=1e-10, abs=1e-12)


@pytest.mark.parametrize("K_,dt", [(2, 0.1), (3, 0.2), (30, 0.1), (100, 0.05)])
def test_batched_first_row_equals_the_reaction(K_, dt):
    """first_command_coefficients (batched, first row only) against reaction_of (the full
    recursion), terminal weights included, for several parameter sets at once."""
    from hm_controller.identify.identifier import first_command_coefficients
    rng = np.random.default_rng(K_)
    al = rng.uniform(0, 1, K_ - 1)
    # the same ratios 0.7, 0.3 with three different r: the rows must be equal too
    ws = [Weights(0.7 * r, 0.3 * r, r, rng.uniform(5, 30), q_v_terminal=2.0 * 0.7 * r, q_g_terminal=0.5 * 0.3 * r)
          for r in (0.5, 1.0, 4.0)]
    c = first_command_coefficients(dt, al, [0.7] * 3, [0.3] * 3, [w.gap_ref for w in ws], terminal=(2.0, 0.5))
    for j, w in enumerate(ws):
        rx = reaction_of(PairModel(dt), al, w)
        ref = np.concatenate([rx.K_h[0], rx.L[0], [w.gap_ref * rx.ell[0]]])
        np.testing.assert_allclose(c[j], ref, rtol=1e-11, atol=1e-13)


@pytest.mark.parametrize("scale,delay", [({"q_v": 0.3}, 8), ({"r": 3.0}, 5), ({"q_g": 3.0, "gap_ref": 1.4}, 0)])
def test_recovers_known_parameters_without_noise(scale, delay):
    true = Weights(BELIEF.q_v * scale.get("q_v", 1), BELIEF.q_g * scale.get("q_g", 1), BELIEF.r * scale.get("r", 1),
                   BELIEF.gap_ref * scale.get("gap_ref", 1))
    est = run(DriverIdentifier(DT, K, BELIEF), *synthetic(true, delay, 3000))
    assert est.delay_steps == delay
    assert max(rel_errors(est, true).values()) < 1e-6


def test_within_target_with_noise():
    true = Weights(0.3, 0.1, 1.0, 14.0)
    X, U, alphas, y = synthetic(true, 8, 1500)
    y = y + np.random.default_rng(7).normal(0, 0.05, y.size)
    est = run(DriverIdentifier(DT, K, BELIEF), X, U, alphas, y)
    assert est.delay_steps == 8
    assert max(rel_errors(est, true).values()) < 0.1
    # the reported uncertainty covers the error (3 sigma)
    err = np.log([est.ratio_v / 0.3, est.ratio_g / 0.1, est.gap_ref / 14.0])
    assert np.all(np.abs(err) <= 3 * np.array(est.std) + 1e-12)


def test_no_update_without_excitation():
    """At alpha_h = 0 the reaction's first command does not depend on the parameters: nothing changes."""
    X, U, alphas, y = synthetic(Weights(0.3, 0.1, 1.0, 14.0), 8, 300, alpha=0.0)
    idf = DriverIdentifier(DT, K, BELIEF)
    P0 = idf.P.copy()
    est = run(idf, X, U, alphas, y + 1.0)
    assert est.updates == 0
    np.testing.assert_array_equal(idf.P, P0)
    assert (est.ratio_v, est.ratio_g, est.gap_ref) == pytest.approx((1.0, 0.1, 14.0), rel=1e-12)


def test_non_finite_inputs():
    X, U, alphas, y = synthetic(Weights(0.3, 0.1, 1.0, 14.0), 2, 100)
    idf = DriverIdentifier(DT, K, BELIEF, IdentifierConfig(max_delay_steps=3))
    for k in range(100):
        idf.observe(X[k], U[k], alphas, float(y[k]) if k % 7 else float("nan"))
    est = idf.estimate
    with pytest.raises(ParameterError, match="finite"):
        idf.observe((np.nan, 14.0), U[0], alphas, 0.0)
    with pytest.raises(ParameterError, match="finite"):
        idf.observe(X[0], np.full(K - 1, np.inf), alphas, 0.0)
    assert idf.estimate == est and np.all(np.isfinite(idf.theta)) and np.all(np.isfinite(idf.P))


def test_estimate_stays_in_the_ranges_on_garbage():
    cfg = IdentifierConfig()
    rng = np.random.default_rng(5)
    X, U, alphas, _ = synthetic(BELIEF, 3, 600)
    idf = DriverIdentifier(DT, K, BELIEF, cfg)
    for k in range(600):
        idf.observe(X[k], U[k], alphas, float(rng.normal(0, 30)))
        e = idf.estimate
        assert cfg.ratio_v_range[0] <= e.ratio_v <= cfg.ratio_v_range[1]
        assert cfg.ratio_g_range[0] <= e.ratio_g <= cfg.ratio_g_range[1]
        assert cfg.gap_ref_range[0] <= e.gap_ref <= cfg.gap_ref_range[1]
        assert np.all(np.isfinite(e.std)) and max(e.std) <= max(cfg.prior_std) + 1e-12


@pytest.mark.parametrize("kw", [{"forgetting": 1.5}, {"forgetting": 0.5}, {"max_delay_steps": -1},
                                {"prior_std": (1, 0, 1)}, {"ratio_v_range": (2, 1)}, {"adopt_std": 0},
                                {"noise_std": -1}, {"relinearize_max_steps": 1, "relinearize_min_steps": 5}])
def test_config_validated(kw):
    with pytest.raises(ParameterError, match="identify"):
        IdentifierConfig(**kw)


def test_adoption_rule():
    cfg = IdentifierConfig(adopt_std=0.05, adopt_interval=10.0, adopt_min_change=0.02)
    ad = BeliefAdaptation(cfg)
    from hm_controller.identify.identifier import DriverEstimate
    good = DriverEstimate(0.3, 0.1, 14.0, 8, (0.01, 0.01, 0.01), 0.01, 100)
    assert ad.propose(0.0, DriverEstimate(0.3, 0.1, 14.0, 8, (0.1, 0.01, 0.01), 0.01, 100), BELIEF) is None
    new = ad.propose(1.0, good, BELIEF)
    assert new is not None and new.r == BELIEF.r and new.q_v == pytest.approx(0.3)
    assert ad.propose(5.0, DriverEstimate(0.6, 0.1, 14.0, 8, (0.01,) * 3, 0.01, 100), new) is None   # too soon
    assert ad.propose(20.0, good, new) is None                                                     # no change
    assert ad.count == 1 and ad.first_at == 1.0


def test_weights_from_keeps_terminal_ratio():
    base = Weights(1.0, 0.1, 2.0, 14.0, q_v_terminal=3.0)
    w = weights_from(base, 0.25, 0.05, 10.0)
    assert (w.q_v, w.q_g, w.r, w.gap_ref, w.q_v_terminal) == pytest.approx((0.5, 0.1, 2.0, 10.0, 1.5))


# -- in the platoon ---------------------------------------------------------------------------------

def _case2(**kw):
    from hm_controller.sim.measures import eval_window, theta_pairs
    from hm_controller.studies.presets import get_preset
    from hm_controller.studies.scenarios import make_scenario, run_scenario
    p = get_preset("paper")
    res = run_scenario(p, make_scenario(p, "case2", alpha_h=0.3), **kw)
    c2 = p.case2
    w = eval_window(res.t, res.t[-1], c2.eval_periods * c2.period)
    return res, float(np.max(theta_pairs(res.gap[w, res.cav], res.gap_equilibrium)))


def test_identification_keeps_a_matched_run():
    res0, th0 = _case2()
    res1, th1 = _case2(identify=True)
    idn = res1.identification.summary()
    assert th1 <= th0 + 0.01
    assert max(max(v) for k, v in idn["rel_error"].items() if k != "delay_steps") < 1e-6
    assert all(idn["rel_error"]["delay_steps"])


def test_identification_of_a_mismatched_driver():
    _, th_believed = _case2(driver_scale={"r": 3.0})
    _, th_matched = _case2(driver_scale={"r": 3.0}, model_scale={"r": 3.0})
    res, th = _case2(driver_scale={"r": 3.0}, identify=True)
    idn = res.identification.summary()
    assert abs(th - th_matched) < abs(th_believed - th_matched)
    assert abs(th - th_matched) <= 0.03                           # the target of docs/identification.md
    assert sum(idn["belief_updates"]) >= 1
    assert all(idn["rel_error"]["delay_steps"])                  # the delay found exactly, every CAV
    assert all(c is not None and c <= 60.0 for c in idn["converged_at"])   # within 10 % after 60 s
    assert np.all(np.isfinite(res.gap[:, 1:]))


def test_cli_identify(tmp_path):
    out = tmp_path / "m.json"
    cmd = [sys.executable, "-m", "hm_controller.cli", "simulate", "--case", "case3", "--alpha-h", "0.3",
           "--driver", "idm", "--identify", "--n-upstream", "0", "--csv", str(tmp_path / "t.csv"), "--json", str(out)]
    subprocess.run(cmd, check=True, capture_output=True)
    data = json.loads(out.read_text())
    idn = data["identification"]
    assert idn["true"] is None and len(idn["estimate"]["ratio_v"]) == 5
    assert data["measures"]["collision"] is None
    bad = subprocess.run(cmd[:-4] + ["--engine", "fmu", "--csv", str(tmp_path / "t2.csv"), "--json",
                                     str(tmp_path / "m2.json")], capture_output=True, text=True)
    assert bad.returncode == 2 and "identify" in bad.stderr


# -- the evaluation with drivers the machine did not model -------------------------------------------

def test_driver_evaluation_rows():
    from hm_controller.studies import driver_evaluation as E
    from test_sim_reproduce import _small
    P = _small()
    rows = E.evaluate_drivers(P, {"r × 3": {"r": 3.0}}, case2_duration=P.case2.duration)
    assert [r["condition"] for r in rows] == list(E.CONDITIONS)
    by = {r["condition"]: r for r in rows}
    # at alpha_h = 0 the driver's command carries no information: identification changes nothing
    assert by["identified"]["case3_min_gap_0"] == by["believed"]["case3_min_gap_0"]
    assert by["matched"]["case2_theta_max"] != by["believed"]["case2_theta_max"]
    assert all(by[c][m] is None or np.isfinite(by[c][m]) for c in E.CONDITIONS for m in E.MEASURES)
    assert all(by[c]["case2_theta_max"] is not None for c in E.CONDITIONS)
    assert E._kw("idm", "matched") is None and E._kw("idm", "identified") == {"driver": "idm", "identify": True}
    table = E.drivers_table(rows + [{"driver": "IDM", "condition": "matched", **dict.fromkeys(E.MEASURES)}])
    assert "| r × 3 | identified |" in table and "| IDM | matched | — |" in table
    assert len(E.drivers_csv(rows).splitlines()) == 4
    assert E.expected_driver_runs({"r × 3": {"r": 3.0}, "IDM": "idm"}) == 30


def test_reproduce_writes_the_drivers_evaluation(tmp_path, monkeypatch):
    from hm_controller.studies import driver_evaluation as E
    from hm_controller.studies import reproduce as R
    from test_sim_reproduce import SMALL_PLAN, _small
    P = _small()
    monkeypatch.setattr(E, "EVAL_DRIVERS", {"r × 3": {"r": 3.0}})
    monkeypatch.setattr(E, "CASE2_DURATION", P.case2.duration)
    R.reproduce(P, tmp_path, plots=False, plan=SMALL_PLAN, drivers_evaluation=True)
    assert "## Drivers the machine did not model" in (tmp_path / "REPORT.md").read_text()
    assert len(json.loads((tmp_path / "summary.json").read_text())["drivers_evaluation"]) == 3
    assert (tmp_path / "drivers_evaluation.csv").exists()


@pytest.mark.parametrize("backend", ("python", "c"))
def test_set_human_equals_a_controller_built_with_the_new_belief(backend):
    """A changed belief reaches the condensation (Python: the cache key; C: the rebuilt core)."""
    from hm_controller.core.controller import ControllerConfig, SharedController
    from hm_controller.core.schedules import ConstantAuthority
    cfg = ControllerConfig(human=BELIEF)
    new = weights_from(BELIEF, 0.3, 0.05, 16.0)
    a = SharedController(cfg, ConstantAuthority(0.3), backend=backend)
    b = SharedController(ControllerConfig(human=new), ConstantAuthority(0.3), backend=backend)
    pv = np.linspace(-0.5, 0.2, K - 1)
    before = a.step(0.0, 10.0, 10.5, 15.0, None, pv)
    a.set_human(new)
    after, ref = a.step(0.1, 10.0, 10.5, 15.0, None, pv), b.step(0.1, 10.0, 10.5, 15.0, None, pv)
    assert a.config.human == new and a.backend == backend
    np.testing.assert_allclose(after.plan, ref.plan, rtol=1e-12, atol=1e-12)
    assert after.u_h_pred == pytest.approx(ref.u_h_pred, rel=1e-12, abs=1e-12)
    assert np.max(np.abs(after.plan - before.plan)) > 1e-3          # the belief did change the plan


def test_identification_is_the_same_on_both_backends():
    from hm_controller.studies.presets import get_preset
    from hm_controller.studies.scenarios import make_scenario, run_scenario
    p = get_preset("paper")
    sc = make_scenario(p, "case2", alpha_h=0.3, duration=50.0)
    kw = dict(n_cav=2, n_upstream=0, driver_scale={"q_v": 0.3}, identify=IdentifierConfig(adopt_interval=5.0))
    a = run_scenario(p, sc, backend="python", **kw)
    b = run_scenario(p, sc, backend="c", **kw)
    assert a.identification.belief_updates == b.identification.belief_updates
    assert sum(a.identification.belief_updates) >= 2
    for f in ("gap", "u", "u_driver", "u_machine"):
        assert np.nanmax(np.abs(getattr(a, f) - getattr(b, f))) <= 1e-9, f


def test_reproduce_with_identification_keeps_the_claims(tmp_path):
    """The paper's drivers are the belief: identifying them must not move any claim."""
    from hm_controller.studies import reproduce as R
    from test_sim_reproduce import SMALL_PLAN, _small
    import dataclasses
    P = _small()
    a = R.evaluate(P, SMALL_PLAN)
    b = R.evaluate(P, dataclasses.replace(SMALL_PLAN, identify=True))

    def flat(x, path=""):
        if isinstance(x, dict):
            for k, v in x.items():
                yield from flat(v, f"{path}.{k}")
        elif isinstance(x, (list, tuple)):
            for i, v in enumerate(x):
                yield from flat(v, f"{path}[{i}]")
        else:
            yield path, x

    fa, fb = dict(flat(a.claims)), dict(flat(b.claims))
    assert fa.keys() == fb.keys()
    for k, va in fa.items():
        if isinstance(va, float):
            assert fb[k] == pytest.approx(va, rel=1e-9, abs=1e-9, nan_ok=True), k
        else:
            assert fb[k] == va, k
