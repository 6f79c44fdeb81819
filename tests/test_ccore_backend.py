"""SharedController's two backends (the C core via hm_controller.ccore, the Python modules) agree.

Two independent implementations driven by the same Python schedule over random closed loops:
configurations, states, previews, constraint regimes (free, active, infeasible), every built-in
schedule, Case 1's step and user-defined schedules. Plus identical input validation, the backend
selection, and the bridge's single sources (header limits, schedule kinds, parameter dicts).
"""

import logging
import math
import shutil

import numpy as np
import pytest

from conftest import random_weights
from hm_controller import (ConstantAuthority, Constraints, ControllerConfig, DirectTakeover,
                           GapAwareAuthority, LinearGradient, SharedController, Weights)
from hm_controller.core import controller as controller_mod
from hm_controller.core.schedules import AuthoritySchedule
from hm_controller.sim.drivers import IDMParams
from hm_controller.core.schedules import StepTakeover
from hm_controller.validation import ParameterError

if shutil.which("gcc") is None:
    pytest.skip("gcc is not installed: the C backend cannot be built", allow_module_level=True)

from hm_controller.ccore import binding as cb  # noqa: E402
from hm_controller.ccore import build as cbuild  # noqa: E402
from hm_controller.ccore import params as cparams  # noqa: E402
from hm_controller.fmu import parameters as fparams  # noqa: E402

#: Agreement of the two backends: |difference| <= TOL (1 + |value|) for every output.
TOL = 1e-12


class Sinusoid(AuthoritySchedule):
    """User-defined schedule (only alpha_h): a slow oscillation of the authority."""

    def alpha_h(self, t):
        return 0.5 + 0.4 * math.sin(0.7 * t)


class Latching(AuthoritySchedule):
    """User-defined stateful schedule: 0.2 until the gap first falls below 18 m, then 0.8 (update/reset)."""

    def __init__(self):
        self.closed = False

    def update(self, t, gap):
        self.closed |= gap < 18.0

    def reset(self):
        self.closed = False

    def alpha_h(self, t):
        return 0.8 if self.closed else 0.2


SCHEDULES = {
    "constant": lambda: ConstantAuthority(0.3),
    "direct": lambda: DirectTakeover(0.45),
    "linear": lambda: LinearGradient(0.2, 1.5, 0.1, 0.9),
    "gap-aware direct": lambda: GapAwareAuthority(DirectTakeover(0.1), cap=0.25, gap_threshold=20.0,
                                                  release_time=0.6),
    "gap-aware linear": lambda: GapAwareAuthority(LinearGradient(0.0, 2.0), cap=0.3, gap_threshold=20.0,
                                                  release_time=0.0),
    "case 1 step": lambda: StepTakeover(0.35, 0.3),
    "user sinusoid": Sinusoid,
    "user latching": Latching,
}


def _constraints(rng, regime, gap):
    if regime == "free":
        return Constraints()
    if regime == "active":
        return Constraints(u_min=-rng.uniform(0.3, 1.0), u_max=rng.uniform(0.1, 0.5), a_min=-rng.uniform(1.0, 2.0),
                           a_max=rng.uniform(0.3, 0.8), gap_min=gap - rng.uniform(2.0, 5.0), v_min=0.0,
                           v_max=rng.uniform(20.5, 24.0), soft_penalty=rng.uniform(1e2, 1e4))
    return Constraints(u_min=-rng.uniform(0.5, 1.5), u_max=2.0, a_min=-3.0, a_max=2.0,      # infeasible
                       gap_min=gap - rng.uniform(0.0, 0.5), v_min=0.0, v_max=30.0, soft_penalty=rng.uniform(1e2, 1e4))


def _assert_same(a, b, where):
    """Every output of the two results agrees (status and sets exactly)."""
    assert b.status == a.status, where
    assert set(b.active) == set(a.active), where
    assert set(b.violated) == set(a.violated), where
    assert np.array_equal(b.alphas, a.alphas) and b.alpha_h == a.alpha_h, where
    for key in ("plan", "machine_plan", "human_plan", "states", "u", "u_m", "u_h_pred", "u_driver"):
        x, y = np.asarray(getattr(a, key)), np.asarray(getattr(b, key))
        assert x.shape == y.shape, (where, key)
        assert np.all(np.abs(x - y) <= TOL * (1.0 + np.abs(x))), (where, key, float(np.max(np.abs(x - y))))


def _closed_loop(rng, K, regime, make, steps, headway_form=None):
    """Run both backends side by side on one random closed loop; yield both results.

    ``headway_form``: a time-headway machine (docs/conventions.md, section 9) of that form."""
    hw, mw = random_weights(rng, "human"), random_weights(rng, "machine")
    if headway_form is not None:
        mw = Weights(q_v=mw.q_v, q_g=rng.uniform(0.5, 10.0), r=mw.r, gap_ref=rng.uniform(1.0, 4.0),
                     q_v_terminal=mw.q_v_terminal, q_g_terminal=mw.q_g_terminal, headway=rng.uniform(0.5, 1.5),
                     headway_form=headway_form, name="machine")
    gap = rng.uniform(17.0, 24.0)
    cfg = ControllerConfig(dt=rng.uniform(0.05, 0.2), horizon=K, human=hw, machine=mw,
                           constraints=_constraints(rng, regime, min(gap, hw.gap_ref, mw.gap_ref)))
    py, c = SharedController(cfg, make(), backend="python"), SharedController(cfg, make(), backend="c")
    assert (py.backend, c.backend) == ("python", "c")
    v = rng.uniform(15.0, 22.0)
    vp = v + rng.normal()
    scale = {"free": 2.0, "active": 0.4, "infeasible": 6.0}[regime]
    for k in range(steps):
        preview = None if k % 4 == 3 else rng.normal(size=K - 1) * scale - (scale if regime == "infeasible" else 0.0)
        u_drv = rng.normal() if k % 2 else None
        t = k * cfg.dt
        a = py.step(t, v, vp, gap, u_drv, preview)
        b = c.step(t, v, vp, gap, u_drv, preview)
        yield a, b
        gap += cfg.dt * (vp - v)
        v = max(v + cfg.dt * a.u, 0.0)
        vp = max(vp + cfg.dt * (0.0 if preview is None else preview[0]), 0.0)


@pytest.mark.parametrize("name", list(SCHEDULES))
def test_backends_agree_over_random_closed_loops(rng, name):
    """Plans, predictions and commands to 1e-12; status, active and violated sets identical."""
    seen = set()
    for K in (2, 3, 12, 30, 60):
        for regime in ("free", "active", "infeasible"):
            for k, (a, b) in enumerate(_closed_loop(rng, K, regime, SCHEDULES[name], 12)):
                _assert_same(a, b, (name, K, regime, k))
                seen |= {a.status, "active" if a.active else "inactive"}
                seen.add("varying" if np.ptp(a.alphas) > 0 else "flat")
    assert {"optimal", "active", "softened"} <= seen, seen
    if name == "direct":    # alpha_h = 1 after the takeover: violated bounds the machine cannot influence
        assert "unenforceable" in seen, seen
    if name in ("linear", "user sinusoid"):
        assert "varying" in seen               # time-varying authority over the horizon was exercised


@pytest.mark.parametrize("form", ["predicted", "frozen"])
def test_backends_agree_with_time_headway(rng, form):
    """The time-headway gap policy: the same plans, statuses and sets from both backends."""
    seen = set()
    for K in (2, 3, 12, 30):
        for regime in ("free", "active", "infeasible"):
            for k, (a, b) in enumerate(_closed_loop(rng, K, regime, SCHEDULES["linear"], 12, headway_form=form)):
                _assert_same(a, b, (form, K, regime, k))
                seen.add(a.status)
    assert {"optimal", "softened"} <= seen, seen


def test_reset_and_last_for_both_backends(rng):
    """reset() forgets warm start, cache and schedule state: the run repeats."""
    cfg = ControllerConfig(dt=0.1, horizon=15, human=random_weights(rng, "human"),
                           machine=random_weights(rng, "machine"),
                           constraints=Constraints(u_min=-1.0, u_max=0.5, a_min=-1.5, a_max=0.5, gap_min=15.0))
    previews = rng.normal(size=(10, 14))
    for backend in ("c", "python"):
        ctl = SharedController(cfg, GapAwareAuthority(LinearGradient(0.0, 1.0), cap=0.3, gap_threshold=18.5,
                                                      release_time=0.5), backend=backend)
        assert ctl.last is None
        runs = []
        for _ in range(2):
            out = [ctl.step(0.1 * k, 20.0, 19.5 + 0.2 * k, 18.0 + 0.1 * k, None, previews[k]) for k in range(10)]
            assert ctl.last is out[-1]
            assert ctl.schedule.t_release is not None       # the latch was set ...
            runs.append(out)
            ctl.reset()
            assert ctl.last is None and ctl.schedule.t_release is None     # ... and forgotten
        for k, (a, b) in enumerate(zip(*runs)):
            if backend == "c":              # the core's whole state is reset: bit for bit
                assert np.array_equal(a.plan, b.plan) and a.u == b.u and a.active == b.active
            else:                           # Python keeps its process-wide condensation cache
                _assert_same(a, b, k)


GOOD = dict(t=0.3, speed=20.0, pred_speed=21.0, gap=18.0, u_driver=0.1, preview=np.zeros(7))
BAD = [dict(t=math.nan), dict(speed=math.inf), dict(pred_speed=-math.inf), dict(gap=math.nan), dict(gap="far"),
       dict(u_driver=math.nan), dict(u_driver=math.inf), dict(u_driver="x"),
       dict(preview=np.array([0, 0, 0, math.nan, 0, 0, 0.0])), dict(preview=np.array([0, math.inf, 0, 0, 0, 0, 0.0])),
       dict(preview=[0.0, 0.0, -math.inf, 0.0, 0.0, 0.0, 0.0]), dict(preview=np.zeros(5)),
       dict(preview=np.zeros((7, 1))), dict(preview=["a"] * 7), dict(preview=np.zeros(7, dtype=np.float32) + np.nan),
       dict(preview=np.array([0, 0, math.nan, 0, 0, 0, 0.0]), u_driver=math.nan),     # preview is reported first
       dict(gap=math.nan, preview=np.zeros(5))]


@pytest.mark.parametrize("bad", BAD, ids=[str(sorted(b)) for b in BAD])
def test_input_validation_identical(bad):
    """The same bad input gives the same ParameterError message with either backend."""
    cfg = ControllerConfig(dt=0.1, horizon=8, constraints=Constraints(u_min=-2, u_max=1, gap_min=15))
    messages = []
    for backend in ("python", "c"):
        ctl = SharedController(cfg, LinearGradient(0.0, 1.0), backend=backend)
        ctl.step(**{**GOOD, "t": 0.2})
        with pytest.raises(ParameterError) as err:
            ctl.step(**{**GOOD, **bad})
        messages.append(str(err.value))
        assert np.isfinite(ctl.step(**GOOD).u)              # still usable afterwards
    assert messages[0] == messages[1]


def test_backend_selection(monkeypatch, caplog):
    """Default "c" when the core loads; "python" beyond HMC_MAX_HORIZON with one warning per process."""
    assert SharedController(ControllerConfig()).backend == "c"
    with pytest.raises(ParameterError, match="backend must be one of c, python or None, got 'fortran'"):
        SharedController(ControllerConfig(), backend="fortran")
    big = ControllerConfig(horizon=cb.MAX_HORIZON + 1)
    with pytest.raises(ParameterError, match=rf"horizon must be at most {cb.MAX_HORIZON} for backend 'c'"):
        SharedController(big, backend="c")
    monkeypatch.setattr(controller_mod, "_fallback_noticed", False)
    with caplog.at_level(logging.WARNING, logger="hm_controller.core.controller"):
        assert SharedController(big).backend == "python"
        assert SharedController(big).backend == "python"
    notices = [r for r in caplog.records if "Python backend" in r.getMessage()]
    assert len(notices) == 1 and "HMC_MAX_HORIZON" in notices[0].getMessage()


def test_unavailable_core_falls_back_or_raises(monkeypatch, caplog):
    """Without a loadable core (e.g. no compiler): default falls back, explicit "c" raises."""
    monkeypatch.setattr(cb, "core_unavailable", lambda: "BuildError: C compiler 'gcc' not found")
    monkeypatch.setattr(controller_mod, "_fallback_noticed", False)
    with pytest.raises(ParameterError, match="backend 'c' is unavailable here .*gcc"):
        SharedController(ControllerConfig(), backend="c")
    with caplog.at_level(logging.WARNING, logger="hm_controller.core.controller"):
        assert SharedController(ControllerConfig()).backend == "python"
    assert any("gcc" in r.getMessage() for r in caplog.records)


def test_limits_come_from_the_header():
    """The binding's limit is the library's hmc_max_horizon(), the FMUs' that of the FMU XML."""
    from hm_controller.fmu import build as fmu_build
    assert cb.load_library().hmc_max_horizon() == cbuild.MAX_HORIZON == cbuild.header_macros()["HMC_MAX_HORIZON"]
    # hmc_qp.h's fallback must not disagree with hmc_core.h's value (every build passes -D anyway)
    assert cbuild.header_macros("hmc_qp.h")["HMC_MAX_HORIZON"] == cbuild.MAX_HORIZON
    assert fmu_build.MAX_HORIZON == cbuild.FMU_MAX_HORIZON
    xml = (fmu_build.FMU_SRC / "HMController" / "modelDescription.xml").read_text()
    assert f'<Dimension start="{cbuild.FMU_MAX_HORIZON - 1}"/>' in xml


def test_schedule_kinds_are_the_c_values():
    """Each SCHED_* makes the C core's own schedule follow the Python schedule of that kind."""
    cfg = ControllerConfig(dt=0.1, horizon=6)
    cases = {cparams.SCHED_CONSTANT: ConstantAuthority(0.4), cparams.SCHED_DIRECT: DirectTakeover(0.25),
             cparams.SCHED_LINEAR: LinearGradient(0.1, 0.6, 0.2, 0.7),
             cparams.SCHED_GAP_AWARE: GapAwareAuthority(DirectTakeover(0.0), cap=0.2, gap_threshold=19.0)}
    assert len(set(cases)) == 4
    for kind, sched in cases.items():
        s = cb.config_struct(cfg, sched)
        assert s.schedule.kind == kind
        c = cb.CController(cfg, sched)
        for k in range(10):
            gap = 18.0 + 0.2 * k
            sched.update(0.1 * k, gap)
            assert np.array_equal(c.step(0.1 * k, 20.0, 20.0, gap).alphas, sched.horizon(0.1 * k, 0.1, 5))


def test_one_translation_for_the_library_and_the_fmus(rng):
    """config_struct and the FMU parameter dicts carry the same values; terminals are resolved."""
    cfg = ControllerConfig(dt=0.1, horizon=20, human=Weights(1.0, 0.2, 1.5, 22.0, name="human"),
                           machine=random_weights(rng, "machine"))
    for make in SCHEDULES.values():
        sched = make()
        if isinstance(sched, (Sinusoid, Latching)):
            with pytest.raises(ParameterError, match="for the C core"):
                cparams.schedule_fields(sched)
            continue
        s = cb.config_struct(cfg, sched)
        p = fparams.controller_params(cfg, sched, 5.0)
        for key, value in cparams.schedule_fields(sched).items():
            assert getattr(s.schedule, key) == value == p[fparams.FMU_SCHEDULE_NAMES.get(key, key)]
    hp = fparams.driver_params("mpc", 0.0, cfg, 5.0, IDMParams())
    assert hp["human_q_v_terminal"] == 1.0 and hp["human_q_g_terminal"] == 0.2     # None -> running weight
    assert cb.config_struct(cfg).human.q_g_terminal == 0.2
    with pytest.raises(ParameterError, match=f"at most {cbuild.FMU_MAX_HORIZON} for the FMUs"):
        fparams.controller_params(ControllerConfig(horizon=cbuild.FMU_MAX_HORIZON + 1), ConstantAuthority(0.0), 5.0)


def test_bench_cli_writes_cases_json(tmp_path):
    """``hmcacc bench --backend c --json F`` writes one entry per case and horizon (figures not checked)."""
    import json
    import subprocess
    import sys
    out = tmp_path / "bench.json"
    proc = subprocess.run([sys.executable, "-m", "hm_controller.cli", "bench", "--backend", "c", "--horizon", "5",
                           "--steps", "5", "--json", str(out)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    cases = json.loads(out.read_text())["cases"]
    assert [(c["case"], c["horizon"], c["backend"]) for c in cases] == [("a", 5, "c"), ("b", 5, "c"), ("c", 5, "c")]
    assert all(c["median_us"] > 0 for c in cases)
