"""The C core of the HMController FMU (fmu_src/core) against the Python controller.

Independent implementations compared step by step (C: structured condensation and a
Goldfarb-Idnani active-set QP; Python: dense condensation and DAQP), plus a KKT check of the
C solution built from the Python matrices, the schedules, Theorem 1 alone, bad input, state
snapshots, and a sanitizer build of the fuzz driver.
"""

import math
import shutil
import subprocess

import numpy as np
import pytest

from conftest import random_weights
from hm_controller import (ConstantAuthority, Constraints, ControllerConfig, DirectTakeover,
                           GapAwareAuthority, LinearGradient, SharedController, Weights)
from hm_controller.core.controller import condensed_cached
from hm_controller.core.dynamics import PairModel
from hm_controller.core.gmpc import param_vector
from hm_controller.core.human import human_reaction
from hm_controller.core.qp import ConstraintMatrices
from hm_controller.core.schedules import AuthoritySchedule
from hm_controller.validation import ParameterError

if shutil.which("gcc") is None:
    pytest.skip("gcc is not installed: the C core cannot be built", allow_module_level=True)

from hm_controller.ccore import binding as cb  # noqa: E402
from hm_controller.ccore.build import (CORE_PROGRAMS, CORE_SOURCES, SANITIZE_FLAGS, BuildError,  # noqa: E402
                                       build_core_program, tools_dir)
from hm_controller.resources import core_dir  # noqa: E402

TOL = 1e-9


class SequenceSchedule(AuthoritySchedule):
    """Test schedule: returns whatever authority sequence the test sets next."""

    def __init__(self):
        self.next = None

    def alpha_h(self, t):
        return float(self.next[0])

    def horizon(self, t, dt, n):
        return np.array(self.next, dtype=float)


def _diff(a, b):
    """Largest difference of the numerical outputs of two step results."""
    return max(np.max(np.abs(a.machine_plan - b.machine_plan)), np.max(np.abs(a.plan - b.plan)),
               np.max(np.abs(a.human_plan - b.human_plan)), np.max(np.abs(a.states - b.states)),
               abs(a.u - b.u), abs(a.u_m - b.u_m), abs(a.u_h_pred - b.u_h_pred))


def _constraints(rng, regime, gap0):
    if regime == "free":
        return Constraints()
    if regime == "rows":     # general rows (fused acceleration, gap, speed) active, u free
        return Constraints(u_min=-8.0, u_max=4.0, a_min=-rng.uniform(1.0, 2.0), a_max=rng.uniform(0.3, 0.8),
                           gap_min=gap0 - rng.uniform(0.5, 1.5), v_min=0.0, v_max=rng.uniform(20.5, 22.0))
    if regime == "active":   # binding but (mostly) feasible
        return Constraints(u_min=-rng.uniform(0.3, 1.0), u_max=rng.uniform(0.1, 0.5),
                           gap_min=gap0 - rng.uniform(2.0, 5.0), v_min=0.0, v_max=rng.uniform(22.0, 26.0),
                           soft_penalty=rng.uniform(1e2, 1e4))
    # infeasible: the predecessor brakes harder than u_min allows, the gap is near gap_min
    return Constraints(u_min=-rng.uniform(0.5, 1.5), u_max=2.0, a_min=-3.0, a_max=2.0,
                       gap_min=gap0 - rng.uniform(0.0, 0.5), v_min=0.0, v_max=30.0,
                       soft_penalty=rng.uniform(1e2, 1e4))


def _closed_loop(rng, K, regime, steps):
    """Yield (cfg, Python result, C result, alpha, p-inputs) over a random closed loop."""
    hw, mw = random_weights(rng, "human"), random_weights(rng, "machine")
    gap = rng.uniform(10.0, 30.0)
    if regime == "rows":     # the machine wants a gap below gap_min
        mw, gap_c = mw.with_gap_ref(max(gap - 6.0, 0.0)), gap
    else:
        gap_c = min(gap, hw.gap_ref, mw.gap_ref)
    cfg = ControllerConfig(dt=rng.uniform(0.05, 0.2), horizon=K, human=hw, machine=mw,
                           constraints=_constraints(rng, regime, gap_c))
    sched = SequenceSchedule()
    py, c = SharedController(cfg, sched, backend="python"), cb.CController(cfg)
    v = rng.uniform(15.0, 22.0)
    vp = v + rng.normal()
    for k in range(steps):
        if k % 3 == 0:
            alpha = np.full(K - 1, rng.uniform())               # constant: cached condensation
        elif k % 5 == 4:                                        # the human has taken over: no machine
            alpha = np.ones(K - 1)                              # authority, every row is dropped
        else:
            alpha = rng.uniform(0.0, 1.0, K - 1)                # time-varying sequence
        sched.next = alpha
        scale = {"free": 2.0, "active": 0.3, "rows": 0.5, "infeasible": 6.0}[regime]
        preview = -np.abs(rng.normal(size=K - 1)) * scale if regime == "infeasible" else \
            rng.normal(size=K - 1) * scale
        u_drv = rng.normal() if k % 2 else None
        t = k * cfg.dt
        a = py.step(t, v, vp, gap, u_drv, preview)
        b = c.step(t, v, vp, gap, u_drv, preview, alpha=alpha)
        yield cfg, a, b, alpha, (v, vp, gap, preview)
        gap += cfg.dt * (vp - v)
        v = max(v + cfg.dt * a.u, 0.0)
        vp = max(vp + cfg.dt * preview[0], 0.0)


@pytest.mark.parametrize("K", [2, 3, 30, 100])
def test_step_matches_python(rng, K):
    """U_m, u_h, plan, states, status, active set and violations equal Python's to 1e-9.

    Including steps where the machine has no authority over the horizon (alpha_h = 1), so that
    the status ``unenforceable`` occurs."""
    seen = {"optimal_active": 0, "softened": 0, "unenforceable": 0, "free": 0, "rows": set()}
    trials, steps = (3, 10) if K < 100 else (1, 8)
    for regime in ("free", "active", "rows", "infeasible"):
        for _ in range(trials):
            for cfg, a, b, alpha, _inp in _closed_loop(rng, K, regime, steps):
                assert b.status == a.status, (regime, a.status, b.status)
                assert set(b.active) == set(a.active)
                assert set(b.violated) == set(a.violated)
                assert b.alpha_h == a.alpha_h and np.array_equal(b.alphas, alpha)
                assert _diff(a, b) < TOL
                seen["softened"] += a.status == "softened"
                seen["unenforceable"] += a.status == "unenforceable"
                seen["optimal_active"] += a.status == "optimal" and len(a.active) > 0
                seen["free"] += regime == "free"
                if a.status == "optimal":
                    seen["rows"] |= {nm.split("[")[0] for nm in a.active if not nm.startswith("u_")}
    if K > 2:   # every regime really occurred
        assert seen["optimal_active"] > 0 and seen["softened"] > 0 and seen["free"] > 0, seen
    assert seen["unenforceable"] > 0, seen     # bounds the machine had no authority over were violated
    if K >= 30:  # general rows, not only bounds, were active in hard-optimal solutions
        assert len(seen["rows"]) >= 2, seen



def test_held_inputs_keep_the_active_set_unshifted(rng):
    """A master that holds the inputs while the authority moves (bench_fmu's scenario): the last
    active set, met unshifted, is the optimum again (no QP iterations after the first step), and
    every step still equals Python's."""
    cfg = ControllerConfig(dt=0.1, horizon=30, human=Weights(1.0, 0.1, 1.0, 14.0, name="human"),
                           machine=Weights(0.5, 0.01, 8.0, 7.0, name="machine"),
                           constraints=Constraints(u_min=-8.0, u_max=4.0, a_min=-8.0, a_max=4.0, gap_min=4.0))
    sched = SequenceSchedule()
    py, c = SharedController(cfg, sched, backend="python"), cb.CController(cfg)
    preview = np.r_[np.full(14, -7.0), np.zeros(15)]
    base = rng.uniform(0.0, 0.2)
    for k in range(8):
        alpha = np.full(29, base + 1e-4 * k) + 1e-5 * np.arange(29)    # a new authority every step
        sched.next = alpha
        a = py.step(0.1 * k, 12.0, 10.0, 7.0, -1.0, preview)
        b = c.step(0.1 * k, 12.0, 10.0, 7.0, -1.0, preview, alpha=alpha)
        assert b.status == a.status == "optimal" and len(a.active) > 0
        assert set(b.active) == set(a.active) and _diff(a, b) < TOL
        if k > 0:
            assert b.iterations == 0, (k, b.iterations)

def test_c_solution_satisfies_kkt_of_python_qp(rng):
    """Independent of DAQP: the C solution is the KKT point of the Python-built condensed QP.

    Given the active set reported by C, solve the equality-constrained QP with numpy and check
    equality with C's U_m, the multipliers' signs, and primal feasibility of every constraint.
    """
    checked, kinds = 0, set()
    for K, regime in ((3, "active"), (30, "active"), (30, "rows"), (60, "rows")):
        for _ in range(3):
            for cfg, _a, b, alpha, (v, vp, gap, preview) in _closed_loop(rng, K, regime, 8):
                if b.status != "optimal":
                    continue
                cond = condensed_cached(cfg, alpha)
                p = param_vector(K, (vp - v, gap), cfg.human.gap_ref, cfg.machine.gap_ref, preview, v)
                cm = ConstraintMatrices.build(cond, cfg.constraints)
                rows, rhs, sign = [], [], []
                for name in b.active:
                    label, idx = name[:-1].split("[")
                    i = int(idx)
                    if label in ("u_min", "u_max"):
                        e = np.zeros(K - 1)
                        e[i] = 1.0
                        rows.append(e)
                        rhs.append(getattr(cfg.constraints, label))
                    else:
                        kind = {"a": "a", "gap": "gap", "v": "v"}[label.split("_")[0]]
                        j = [jj for jj, (kk, nm) in enumerate(zip(cm.kinds, cm.names))
                             if kk == kind and nm.endswith(f"[{i}]")][0]
                        rows.append(cm.A[j])
                        bound = cm.hi[j] if label.endswith("max") else cm.lo[j]
                        rhs.append(bound - cm.Ap[j] @ p)
                    sign.append(1.0 if label.endswith("max") else -1.0)
                    kinds.add(label)
                n, q = K - 1, len(rows)
                A = np.array(rows).reshape(q, n)
                kkt = np.block([[cond.H, A.T], [A, np.zeros((q, q))]])
                sol = np.linalg.solve(kkt, np.concatenate([-cond.Fp @ p, rhs]))
                U, lam = sol[:n], sol[n:]
                assert np.max(np.abs(U - b.machine_plan)) < TOL
                # H U + f + A^T lam = 0 with lam = sign * mu, mu >= 0
                assert np.all(np.asarray(sign) * lam >= -1e-8)
                assert np.all(U >= cfg.constraints.u_min - 1e-8) and np.all(U <= cfg.constraints.u_max + 1e-8)
                if cm.m:
                    val = cm.A @ U + cm.Ap @ p
                    assert np.all(val >= cm.lo - 1e-8) and np.all(val <= cm.hi + 1e-8)
                checked += 1
    assert checked > 10 and {"u_min", "a_max", "gap_min"} <= kinds, (checked, kinds)


@pytest.mark.parametrize("make", [
    lambda: ConstantAuthority(0.3),
    lambda: DirectTakeover(0.55),
    lambda: LinearGradient(0.3, 1.2, 0.1, 0.9),
    lambda: GapAwareAuthority(DirectTakeover(0.2), cap=0.25, gap_threshold=20.5, release_time=0.7),
    lambda: GapAwareAuthority(LinearGradient(0.0, 2.0), cap=0.3, gap_threshold=20.5, release_time=0.0),
])
def test_schedules_match_python(make):
    """The authority sequences are bitwise equal (incl. the gap-aware latch) and results agree."""
    cfg = ControllerConfig(dt=0.1, horizon=12, human=Weights(1.0, 0.3, 1.0, 25.0, name="human"),
                           machine=Weights(1.0, 0.05, 1.0, 18.0, name="machine"),
                           constraints=Constraints(u_min=-3.0, u_max=1.5))
    py, c = SharedController(cfg, make(), backend="python"), cb.CController(cfg, make())
    v, vp, gap = 20.0, 21.0, 19.0
    latched = False
    for k in range(40):
        a = py.step(k * 0.1, v, vp, gap)
        b = c.step(k * 0.1, v, vp, gap)
        assert np.array_equal(a.alphas, b.alphas), k
        assert _diff(a, b) < TOL
        latched |= getattr(py.schedule, "t_release", None) is not None
        gap += 0.1 * (vp - v)
        v += 0.1 * a.u
    if isinstance(py.schedule, GapAwareAuthority):
        assert latched     # the closed loop crossed the threshold: the latch was exercised


@pytest.mark.parametrize("K", [2, 3, 30, 100])
def test_human_reaction_matches_python(rng, K):
    """Theorem 1 in C (rollout with and without preview, first command) equals Python to 1e-12."""
    model = PairModel(0.1)
    for _ in range(5):
        hw = random_weights(rng, "human")
        alpha = rng.uniform(0, 1, K - 1)
        U = rng.normal(size=K - 1)
        x1 = np.array([rng.normal(), rng.uniform(5, 40)])
        react = human_reaction(model, alpha, hw, K)
        for a_p in (None, rng.normal(size=K - 1)):
            X, Uh = react.rollout(x1, U, a_p=a_p)
            Xc, Uhc = cb.human_rollout(0.1, K, hw, alpha, x1, U, a_p=a_p)
            assert np.max(np.abs(Uh - Uhc)) < 1e-12 and np.max(np.abs(X - Xc)) < 1e-12
        u1 = cb.human_first_command(0.1, K, hw, alpha, x1, U, gap_ref=hw.gap_ref + 3.0)
        assert abs(u1 - react.rollout(x1, U, gap_ref=hw.gap_ref + 3.0)[1][0]) < 1e-12


def test_machine_without_authority(rng):
    """alpha_h = 1 on the whole horizon: every row is uninfluenceable and dropped, as in Python."""
    cfg = ControllerConfig(dt=0.1, horizon=15, human=random_weights(rng, "human"),
                           machine=random_weights(rng, "machine"),
                           constraints=Constraints(u_min=-2, u_max=1, a_min=-2, a_max=1, gap_min=5.0))
    py, c = SharedController(cfg, ConstantAuthority(1.0), backend="python"), cb.CController(cfg, ConstantAuthority(1.0))
    a, b = py.step(0.0, 20, 19, 4.0, 0.3), c.step(0.0, 20, 19, 4.0, 0.3)
    assert a.status == b.status and _diff(a, b) < TOL and b.u == 0.3
    assert set(b.violated) == set(a.violated) and len(b.violated) > 0


def test_fallback_full_braking():
    """When even the softened QP fails (iteration limit forced to 1), the machine brakes at u_min."""
    cfg = ControllerConfig(dt=0.1, horizon=20, constraints=Constraints(u_min=-1.0, u_max=1.0, gap_min=19.5))
    c = cb.CController(cfg, qp_max_iter=1)
    r = c.step(0.0, 20.0, 20.0, 20.0, None, np.full(19, -6.0))
    assert r.status == "fallback" and np.all(r.machine_plan == -1.0) and len(r.violated) > 0
    assert np.all(np.isfinite(r.plan)) and np.all(np.isfinite(r.states))


def _struct(cfg=None):
    return cb.config_struct(cfg or ControllerConfig(dt=0.1, horizon=10))


@pytest.mark.parametrize("field,value,expected", [
    ("dt", -1.0, "dt must lie in (0.0, inf), got -1.0"),
    ("dt", math.nan, "dt must be a finite real number, got nan"),
    ("horizon", 1, f"horizon must be an integer in [2, {cb.MAX_HORIZON}], got 1"),
    ("horizon", cb.MAX_HORIZON + 1, f"horizon must be an integer in [2, {cb.MAX_HORIZON}], got {cb.MAX_HORIZON + 1}"),
    ("human.r", 0.0, "human.r must lie in (0.0, inf), got 0.0"),
    ("human.q_v", -0.5, "human.q_v must lie in [0.0, inf), got -0.5"),
    ("machine.q_g_terminal", math.inf, "machine.q_g_terminal must be a finite real number, got inf"),
    ("machine.gap_ref", -2.0, "machine.gap_ref must lie in [0.0, inf), got -2.0"),
    ("cons.u_min", math.nan, "constraints.u_min must be a real number or +-inf, got nan"),
    ("cons.a_min", 0.5, "constraints.[a_min, a_max] must contain 0, got [0.5, inf]"),
    ("cons.u_max", -0.5, "constraints.[u_min, u_max] must contain 0, got [-inf, -0.5]"),
    ("cons.v_max", -math.inf, "constraints.v_max must be > -inf, got -inf"),
    ("cons.gap_min", math.inf, "constraints.gap_min must be < inf, got inf"),
    ("cons.soft_penalty", 0.0, "constraints.soft_penalty must lie in (0.0, inf), got 0.0"),
    ("schedule.alpha_h", 1.3, "schedule.alpha_h must lie in [0.0, 1.0], got 1.3"),
    ("schedule.kind", 9, "schedule.kind must be one of"),
    ("qp_max_iter", -1, "qp_max_iter must be an integer in [0, inf), got -1"),
])
def test_bad_parameters_named(field, value, expected):
    """Each bad parameter is refused with its name, the expected range and the value."""
    s = _struct()
    obj, key = (s, field) if "." not in field else (getattr(s, field.split(".")[0]), field.split(".")[1])
    setattr(obj, key, value)
    with pytest.raises(ParameterError) as err:
        cb.check_config(s)
    assert expected in str(err.value)


def test_bad_bound_order_named():
    """Crossed bounds name both parameters and both values."""
    s = _struct()
    s.cons.v_min, s.cons.v_max = 30.0, 10.0
    with pytest.raises(ParameterError, match=r"constraints.v_min must be <= constraints.v_max, got 30.0 > 10.0"):
        cb.check_config(s)


def test_bad_schedule_parameters():
    """Schedule parameters are checked per kind (linear ramp, gap-aware cap and inner kind)."""
    for kind, key, value, expected in [(2, "ramp_time", 0.0, "schedule.ramp_time must lie in (0.0, inf), got 0.0"),
                                       (2, "end", -0.1, "schedule.end must lie in [0.0, 1.0], got -0.1"),
                                       (3, "cap", 2.0, "schedule.cap must lie in [0.0, 1.0], got 2.0"),
                                       (3, "inner_kind", 3, "schedule.inner_kind must be one of"),
                                       (1, "t_takeover", math.inf, "schedule.t_takeover must be a finite")]:
        s = _struct()
        s.schedule.kind = kind
        setattr(s.schedule, key, value)
        with pytest.raises(ParameterError, match=None) as err:
            cb.check_config(s)
        assert expected in str(err.value)


def test_bad_step_inputs_refused_and_state_unchanged():
    """NaN/inf inputs give a ParameterError naming the input; the controller state is unchanged."""
    cfg = ControllerConfig(dt=0.1, horizon=8, constraints=Constraints(u_min=-2, u_max=1, gap_min=15))
    c, ref = cb.CController(cfg, LinearGradient(0.0, 1.0)), cb.CController(cfg, LinearGradient(0.0, 1.0))
    good = dict(t=0.0, speed=20.0, pred_speed=21.0, gap=18.0, u_driver=0.1, preview=np.zeros(7))
    c.step(**good), ref.step(**good)
    before = c.snapshot()
    bad = [("t", math.nan, "t must be a finite real number, got nan"),
           ("speed", math.inf, "speed must be a finite real number, got inf"),
           ("pred_speed", -math.inf, "pred_speed must be a finite real number, got -inf"),
           ("gap", math.nan, "gap must be a finite real number"),
           ("u_driver", math.nan, "u_driver must be a finite real number"),
           ("preview", np.array([0, 0, 0, math.nan, 0, 0, 0.0]), "preview must be finite, got nan at index 3"),
           ("preview", np.zeros(5), "preview must have length 7, got length 5")]
    for key, value, expected in bad:
        with pytest.raises(ParameterError) as err:
            c.step(**{**good, "t": 0.1, key: value})
        assert expected in str(err.value)
    with pytest.raises(ParameterError, match=r"alpha_h must lie in \[0.0, 1.0\], got 1.5 at index 2"):
        c.step(**{**good, "t": 0.1}, alpha=np.array([0, 0, 1.5, 0, 0, 0, 0.0]))
    msg_at = cb.load_library().hmc_controller_size() - cb.MSG_LEN      # the message is the last field
    after = c.snapshot()
    assert after[:msg_at] == before[:msg_at]              # all state but the message untouched
    a, b = c.step(**{**good, "t": 0.1}), ref.step(**{**good, "t": 0.1})
    assert np.array_equal(a.machine_plan, b.machine_plan) and a.u == b.u


def test_extreme_inputs_never_nan():
    """Finite but absurd inputs either give finite outputs or a CoreError, never NaN."""
    cfg = ControllerConfig(dt=0.1, horizon=10, constraints=Constraints(u_min=-3, u_max=2, gap_min=2.0))
    c = cb.CController(cfg)
    for speed, gap, prev in [(1e300, 20.0, None), (20.0, -1e300, None), (20.0, 20.0, np.full(9, 1e308)),
                             (1e150, 1e150, np.full(9, -1e150))]:
        try:
            r = c.step(0.0, speed, 20.0, gap, None, prev)
        except cb.CoreError as err:
            assert "not finite" in str(err)
        else:
            assert np.all(np.isfinite(r.plan)) and np.isfinite(r.u)
    # and the controller still works afterwards
    assert np.isfinite(c.step(0.1, 20.0, 20.0, 20.0).u)


def test_snapshot_restore_is_bit_identical(rng):
    """Rolling back the state (what FMU get/set state does) re-runs a step bit-identically."""
    cfg = ControllerConfig(dt=0.1, horizon=20, human=random_weights(rng, "human"),
                           machine=random_weights(rng, "machine"),
                           constraints=Constraints(u_min=-1.0, u_max=0.5, a_min=-1.5, a_max=0.5, gap_min=12.0))
    sched = GapAwareAuthority(LinearGradient(0.0, 3.0), cap=0.3, gap_threshold=19.0, release_time=1.0)
    c = cb.CController(cfg, sched)
    for k in range(5):
        c.step(k * 0.1, 20.0, 19.0 + 0.5 * k, 18.0 + k * 0.3, None, rng.normal(size=19))
    state = c.snapshot()
    prev = rng.normal(size=19) * 3
    first = c.step(0.5, 20.0, 22.0, 19.5, 0.2, prev)
    c.step(0.6, 21.0, 22.0, 19.6, 0.2, prev)
    c.restore(state)
    again = c.step(0.5, 20.0, 22.0, 19.5, 0.2, prev)
    assert np.array_equal(first.machine_plan, again.machine_plan) and first.u == again.u
    assert np.array_equal(first.plan, again.plan) and first.active == again.active
    with pytest.raises(ParameterError):
        c.restore(b"short")


def test_fuzz_under_sanitizers(tmp_path):
    """The fuzz driver (random configs, inputs, call sequences) is clean under ASan and UBSan."""
    exe = tmp_path / "fuzz_core"
    try:
        build_core_program("fuzz_core.c", exe, SANITIZE_FLAGS)
    except BuildError as err:
        pytest.skip(f"gcc cannot build with -fsanitize=address,undefined here: {str(err)[-300:]}")
    run = subprocess.run([str(exe), "1000", "12"], capture_output=True, text=True, timeout=120,
                         env={"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0", "PATH": "/usr/bin:/bin"})
    if run.returncode != 0 and "LeakSanitizer does not work under ptrace" in run.stderr:
        pytest.skip("LeakSanitizer cannot run under ptrace here")
    assert run.returncode == 0, run.stderr[-2000:]
    assert "runtime error" not in run.stderr and "ERROR: AddressSanitizer" not in run.stderr
    assert "0 contract violations" in run.stdout


def test_fuzz_under_valgrind(tmp_path):
    """A shorter fuzz run under valgrind: 0 errors, 0 bytes definitely lost."""
    if shutil.which("valgrind") is None:
        pytest.skip("valgrind is not installed")
    exe = build_core_program("fuzz_core.c", tmp_path / "fuzz_core", ["-g"])
    run = subprocess.run(["valgrind", "--leak-check=full", "--error-exitcode=99", str(exe), "150", "5"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    assert "ERROR SUMMARY: 0 errors" in run.stderr
    assert "definitely lost" not in run.stderr or "definitely lost: 0 bytes" in run.stderr
    assert "0 contract violations" in run.stdout


def test_core_folder_holds_the_library_only():
    """fmu_src/core/ holds the library sources that every build compiles; the programs with a
    main() (benchmark, fuzz driver) are in fmu_src/tools/."""
    assert sorted(p.name for p in core_dir().glob("*.c")) == sorted(CORE_SOURCES)
    assert sorted(p.name for p in tools_dir().glob("*.c")) == sorted(CORE_PROGRAMS)
    for src in CORE_SOURCES:
        assert "main(" not in (core_dir() / src).read_text(encoding="utf-8"), src
    with pytest.raises(BuildError, match="main must be one of"):
        build_core_program("hmc_core.c", core_dir() / "never_written")

