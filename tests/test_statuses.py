"""Honest statuses: a result that violates a bound is never ``optimal``.

The status and the ``violated`` list of a solve are checked against residuals computed here from
the returned prediction alone (not by hm_controller.core.qp.residuals), and ``unenforceable`` against
Theorem 1's closed-loop rollout (hm_controller.core.human, not the condensation): the violated bounds
of such a result do not move when ``U_m`` does. The C core must give the same statuses and
violated sets. Wrong-signed infinite bounds are refused alike by the API, ``hmcacc solve`` and the
C core's ``hmc_config_check``.
"""

import json
import math
import shutil
import subprocess
import sys

import numpy as np
import pytest

from hm_controller import Constraints, ControllerConfig, PairModel, human_reaction
from hm_controller.core.controller import condensed_cached
from hm_controller.core.human import alpha_sequence
from hm_controller.core.qp import STATUSES, VIOLATION_TOL, ConstraintMatrices, hard_status
from hm_controller.sim.loop import STATUS_CODES
from hm_controller.core.solve_io import parse_problem, solve_problem
from hm_controller.validation import ParameterError

#: The residuals of this file and of the library differ by rounding only [m/s^2, m, m/s].
ROUND = 1e-9
#: A violated bound the machine cannot influence moves by less than this when U_m changes.
NO_AUTHORITY = 1e-9
#: Agreement of the C core with the Python solver on the plans (relative) [m/s^2, m].
TOL_C = 1e-7

BOUNDS = ("u_min", "u_max", "a_min", "a_max", "gap_min", "v_min", "v_max")
LOWER = ("u_min", "a_min", "gap_min", "v_min")


def braking_problem(alpha_h=1.0):
    """The machine has no authority (alpha_h = 1) while the predecessor brakes hard."""
    K = 30
    return {"dt": 0.1, "horizon": K, "alpha_h": alpha_h,
            "human": {"q_v": 1.0, "q_g": 0.1, "r": 1.0, "gap_ref": 20.0},
            "machine": {"q_v": 1.0, "q_g": 0.01, "r": 1.0, "gap_ref": 20.0},
            "state": {"dv": 0.0, "gap": 18.0}, "speed": 20.0, "preview": [-5.0] * (K - 1),
            "constraints": {"u_min": -3.0, "u_max": 2.0, "a_min": -2.0, "a_max": 2.0, "gap_min": 15.0}}


def random_problem(rng):
    """A problem as an adversarial user writes them: any horizon, constant or time-varying alpha
    (including 1 on all or part of the horizon), braking previews, large weights, tight bounds."""
    K = int(rng.choice([2, 3, 5, 12, 30]))
    n = K - 1
    kind = rng.integers(5)
    alpha = [float(rng.uniform()), 1.0, rng.uniform(0, 1, n).tolist(), None, 0.0][kind]
    if kind == 3:                       # the human takes over somewhere in the horizon
        a = rng.uniform(0, 1, n)
        a[int(rng.integers(n)):] = 1.0
        alpha = a.tolist()

    def weights():
        scale = 10.0 ** rng.uniform(2, 5.5) if rng.uniform() < 0.2 else 1.0     # q <= 1e6
        return {"q_v": scale * rng.uniform(0.1, 3), "q_g": scale * rng.uniform(0.01, 1),
                "r": float(rng.uniform(0.2, 3)), "gap_ref": float(rng.uniform(5, 40))}

    u = rng.uniform()
    preview = ((-np.abs(rng.normal(size=n)) * rng.uniform(1, 8)).tolist() if u < 0.4
               else rng.normal(size=n).tolist() if u < 0.7 else None)
    speed, gap = float(rng.uniform(0, 30)), float(rng.uniform(2, 40))
    dv = float((speed + rng.normal(0, 2)) - speed)     # as the C core forms it from the two speeds
    cons = {}
    if rng.uniform() < 0.7:
        cons.update(u_min=-rng.uniform(0.5, 5), u_max=rng.uniform(0.2, 3))
    if rng.uniform() < 0.6:
        cons.update(a_min=-rng.uniform(0.5, 5), a_max=rng.uniform(0.2, 3))
    if rng.uniform() < 0.6:
        cons["gap_min"] = gap - rng.uniform(-1, 8)
    if rng.uniform() < 0.4:
        cons.update(v_min=max(speed - rng.uniform(0, 5), 0.0), v_max=speed + rng.uniform(0, 5))
    return {"dt": float(rng.uniform(0.05, 0.3)), "horizon": K, "alpha_h": alpha, "human": weights(),
            "machine": weights(), "state": {"dv": dv, "gap": gap}, "speed": speed, "preview": preview,
            "constraints": {k: float(v) for k, v in cons.items()}}


def own_residuals(cons: Constraints, dt, speed, U_m, u, X) -> dict:
    """``{"a_max[3]": residual, ...}`` from a prediction: machine plan, fused plan, states
    ``[dv, gap]`` x K; own speed ``v_{k+1} = v_k + dt u_k`` from ``v_1 = speed`` (Eq. (12));
    positive where the bound is violated [m/s^2, m, m/s]."""
    U_m, u, X = np.asarray(U_m), np.asarray(u), np.asarray(X)
    v = speed + dt * np.cumsum(u)
    values = {"u_min": U_m, "u_max": U_m, "a_min": u, "a_max": u, "gap_min": X[1:, 1], "v_min": v, "v_max": v}
    out = {}
    for key in BOUNDS:
        bound = getattr(cons, key)
        if math.isinf(bound):
            continue
        r = bound - values[key] if key in LOWER else values[key] - bound
        out.update({f"{key}[{i}]": float(x) for i, x in enumerate(r)})
    return out


def assert_consistent(status, violated, active, res: dict, U_m, cons: Constraints):
    """The status and ``violated`` agree with the residuals ``res`` (module docstring)."""
    assert status in STATUSES
    assert len(violated) == len(set(violated)), violated      # each bound named once
    violated = set(violated)
    assert violated <= set(res), violated - set(res)
    assert all(res[nm] > VIOLATION_TOL - ROUND for nm in violated), {nm: res[nm] for nm in violated}
    assert {nm for nm, r in res.items() if r > VIOLATION_TOL + ROUND} <= violated
    if status == "optimal":
        assert not violated and max(res.values(), default=-1.0) <= VIOLATION_TOL
    if status == "unenforceable":
        assert violated
    if status != "fallback":     # the bounds (37) on u_m are hard in every QP solved
        assert not {nm for nm in violated if nm.startswith("u_")}
    else:
        brake = cons.u_min if math.isfinite(cons.u_min) else -9.0
        assert np.all(np.asarray(U_m) == brake) and not active


def no_authority(pb: dict, U_m, names) -> None:
    """Each bound in ``names`` is one no ``U_m`` can change: Theorem 1's closed loop (human.py),
    rolled out along U_m and along random other plans, gives it the same value."""
    cfg, alpha, (dv, gap), preview, speed = parse_problem(pb)
    K, dt = cfg.horizon, cfg.dt
    react = human_reaction(PairModel(dt), alpha, cfg.human, K)
    alpha = react.alpha_h

    def quantities(U):
        X, U_h = react.rollout(np.array([dv, gap]), U, a_p=preview)
        u = alpha * U_h + (1.0 - alpha) * U
        return {"a": u, "gap": X[1:, 1], "v": speed + dt * np.cumsum(u)}

    base = quantities(np.asarray(U_m))
    rng = np.random.default_rng(7)
    for _ in range(3):
        other = quantities(np.asarray(U_m) + rng.normal(0.0, 3.0, K - 1))
        for nm in names:
            label, i = nm[:-1].split("[")
            kind = label.split("_")[0]
            assert kind != "u", nm
            x, y = base[kind][int(i)], other[kind][int(i)]
            assert abs(x - y) <= NO_AUTHORITY * (1.0 + abs(x)), (nm, x, y)


def check_solution(pb: dict, out: dict) -> None:
    """Every assertion of the module docstring on one ``hmcacc solve`` output."""
    cfg, *_ = parse_problem(pb)
    flat = [out["cost"], *out["u_m"], *out["u_h"], *out["u"], *np.ravel(out["x"])]
    assert all(isinstance(x, float) and math.isfinite(x) for x in flat), "non-finite value in the result"
    res = own_residuals(cfg.constraints, cfg.dt, pb.get("speed", 0.0), out["u_m"], out["u"], out["x"])
    assert_consistent(out["status"], out["violated"], out["active"], res, out["u_m"], cfg.constraints)
    if out["status"] == "unenforceable":
        no_authority(pb, out["u_m"], out["violated"])


# --- the case that was reported "optimal" ------------------------------------------------------

def test_no_authority_braking_preview_is_unenforceable():
    """alpha_h = 1, predecessor braking at 5 m/s^2: the fused-acceleration and gap bounds are
    violated whatever U_m is. Status ``unenforceable``, not ``optimal``."""
    pb = braking_problem()
    out = solve_problem(pb)
    assert out["status"] == "unenforceable"
    kinds = {nm.split("[")[0] for nm in out["violated"]}
    assert {"a_min", "gap_min"} <= kinds, out["violated"]
    check_solution(pb, out)


def test_no_authority_cli():
    """The same problem through ``hmcacc solve`` (a subprocess)."""
    run = subprocess.run([sys.executable, "-m", "hm_controller.cli", "solve"], input=json.dumps(braking_problem()),
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    assert out["status"] == "unenforceable" and out["violated"]
    assert out["violated"] == solve_problem(braking_problem())["violated"]


def test_with_authority_the_same_bounds_are_enforced():
    """With some machine authority (alpha_h = 0.5) the QP can brake harder: the bounds the
    human alone violated are met (optimal) or relaxed by the slacks (softened) -- never
    ``unenforceable``, which needs rows without authority."""
    pb = braking_problem(alpha_h=0.5)
    out = solve_problem(pb)
    assert out["status"] in ("optimal", "softened")
    check_solution(pb, out)


def test_hard_status_only_dropped_rows_are_unenforceable():
    """A solved hard QP is ``unenforceable`` only when the violated bounds are rows left out of it;
    a violated row of the QP itself (or a bound on u_m) means the solve failed (``None``)."""
    cfg = ControllerConfig(dt=0.1, horizon=6, constraints=Constraints(u_min=-2, a_min=-1, a_max=1, gap_min=5))
    n = cfg.horizon - 1
    cm_none = ConstraintMatrices.build(condensed_cached(cfg, np.ones(n)), cfg.constraints)
    every = {f"{b}[{i}]" for b in ("a_min", "a_max", "gap_min") for i in range(n)}
    assert cm_none.dropped == every and cm_none.m == 0          # no authority: no row is left
    # authority first, none later: the machine still moves the later fused accelerations (through
    # the state) and the human anticipates its plan (Theorem 1); only the gap of x_2 is fixed by x_1
    cm = ConstraintMatrices.build(condensed_cached(cfg, np.array([0.2, 0.4, 1.0, 1.0, 1.0])), cfg.constraints)
    assert cm.dropped == {"gap_min[0]"}
    assert hard_status((), cm) == "optimal"
    assert hard_status(("gap_min[0]",), cm) == "unenforceable"
    assert hard_status(("a_min[2]", "gap_min[0]"), cm_none) == "unenforceable"
    for live in ("a_min[2]", "gap_min[3]", "u_min[0]"):
        assert hard_status(("gap_min[0]", live), cm) is None


# --- wrong-signed infinities --------------------------------------------------------------------

WRONG = [(k, math.inf if k in LOWER else -math.inf) for k in BOUNDS]


def _wrong_message(key):
    if key in LOWER:
        return f"constraints.{key} must be < inf, got inf (-inf switches the bound off)"
    return f"constraints.{key} must be > -inf, got -inf (inf switches the bound off)"


@pytest.mark.parametrize("key,value", WRONG, ids=[k for k, _ in WRONG])
def test_wrong_signed_infinity_refused(key, value):
    """A lower bound of +inf or an upper bound of -inf is a ParameterError naming the field, the
    range and the value -- from the class, from a mapping and from ``hmcacc solve``."""
    with pytest.raises(ParameterError) as err:
        Constraints(**{key: value})
    assert str(err.value) == _wrong_message(key)
    with pytest.raises(ParameterError, match=rf"constraints\.{key} must be"):
        Constraints.from_dict({key: value})
    pb = braking_problem()
    pb["constraints"] = {key: value}
    with pytest.raises(ParameterError, match=rf"constraints\.{key} must be"):
        solve_problem(pb)
    run = subprocess.run([sys.executable, "-m", "hm_controller.cli", "solve"], input=json.dumps(pb),
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 2 and f"constraints.{key} must be" in run.stderr and run.stdout == ""


@pytest.mark.parametrize("key", BOUNDS)
def test_right_signed_infinity_is_no_bound(key):
    """``-inf`` lower and ``+inf`` upper bounds mean no bound: the same as leaving the key out."""
    value = -math.inf if key in LOWER else math.inf
    assert Constraints(**{key: value}) == Constraints() == Constraints.from_dict({key: value})
    pb = braking_problem(alpha_h=0.3)
    with_inf = dict(pb, constraints={**pb["constraints"], key: value})
    without = dict(pb, constraints={k: v for k, v in pb["constraints"].items() if k != key})
    assert solve_problem(with_inf) == solve_problem(without)


# --- many random problems -------------------------------------------------------------------------

def test_random_problems_statuses_honest(rng):
    """Over many random problems: optimal => nothing violated and every residual within the
    tolerance; unenforceable => violated non-empty, only bounds without machine authority;
    softened / fallback => violated is exactly what the residuals say; no NaN anywhere."""
    seen = {s: 0 for s in STATUSES}
    for _ in range(600):
        pb = random_problem(rng)
        out = solve_problem(pb)
        check_solution(pb, out)
        seen[out["status"]] += 1
    assert seen["optimal"] > 50 and seen["unenforceable"] > 20 and seen["softened"] > 20, seen


def test_status_codes_are_the_c_values():
    """The simulator's codes, the binding's names and the FMU's qp_status range are the C macros."""
    from hm_controller.ccore.build import header_macros
    from hm_controller.fmu.build import FMU_SRC
    macros = header_macros()
    assert set(STATUS_CODES) == set(STATUSES)
    for name, code in STATUS_CODES.items():
        assert macros[f"HMC_STATUS_{name.upper()}"] == code
    xml = (FMU_SRC / "HMController" / "modelDescription.xml").read_text()
    line = next(ln for ln in xml.splitlines() if 'name="qp_status"' in ln)
    assert f'min="{min(STATUS_CODES.values())}" max="{max(STATUS_CODES.values())}"' in line
    assert all(f"{code} {name}" in line for name, code in STATUS_CODES.items())


# --- the C core agrees ----------------------------------------------------------------------------

needs_gcc = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed: no C core")


def _c_step(pb: dict, qp_max_iter: int = 0):
    """The problem solved by the C core from a cold start (explicit alpha, no driver command)."""
    from hm_controller.ccore import binding as cb
    cfg, alpha, (dv, gap), preview, speed = parse_problem(pb)
    c = cb.CController(cfg, qp_max_iter=qp_max_iter)
    return cfg, c.step(0.0, speed, speed + dv, gap, None, preview, alpha=alpha_sequence(alpha, cfg.horizon))


def _check_c(pb, cfg, r):
    """The assertions of :func:`check_solution` on a C result."""
    vals = [r.u, r.u_m, r.u_h_pred, *r.plan, *r.machine_plan, *r.human_plan, *np.ravel(r.states)]
    assert np.all(np.isfinite(vals))
    res = own_residuals(cfg.constraints, cfg.dt, pb["speed"], r.machine_plan, r.plan, r.states)
    assert_consistent(r.status, r.violated, r.active, res, r.machine_plan, cfg.constraints)
    if r.status == "unenforceable":
        no_authority(pb, r.machine_plan, r.violated)


@needs_gcc
@pytest.mark.parametrize("key,value", WRONG, ids=[k for k, _ in WRONG])
def test_c_core_refuses_wrong_signed_infinity_alike(key, value):
    """hmc_config_check refuses the same bounds with the same message as Constraints."""
    from hm_controller.ccore import binding as cb
    s = cb.config_struct(ControllerConfig(dt=0.1, horizon=10))
    setattr(s.cons, key, value)
    with pytest.raises(ParameterError) as err:
        cb.check_config(s)
    assert str(err.value) == _wrong_message(key)
    setattr(s.cons, key, -value)        # the right-signed infinity: no bound, accepted
    cb.check_config(s)


@needs_gcc
def test_c_core_no_authority_braking_preview():
    """The C core calls the reported case ``unenforceable`` too, with the same violated bounds."""
    pb = braking_problem()
    cfg, r = _c_step(pb)
    out = solve_problem(pb)
    assert r.status == out["status"] == "unenforceable"
    assert set(r.violated) == set(out["violated"])
    _check_c(pb, cfg, r)


@needs_gcc
def test_c_core_random_problems_same_statuses(rng):
    """The random problems through the C core: the same status and violated set as Python, the
    same plan, and the same honesty (a forced iteration limit reaches the fallback)."""
    seen = {s: 0 for s in STATUSES}
    for k in range(300):
        pb = random_problem(rng)
        out = solve_problem(pb)
        cfg, r = _c_step(pb)
        assert r.status == out["status"], (k, r.status, out["status"])
        assert set(r.violated) == set(out["violated"]), k
        assert set(r.active) == set(out["active"]), k
        for got, want in ((r.machine_plan, out["u_m"]), (r.plan, out["u"]), (r.states, out["x"])):
            want = np.asarray(want)
            assert np.all(np.abs(got - want) <= TOL_C * (1.0 + np.abs(want))), k
        _check_c(pb, cfg, r)
        seen[r.status] += 1
        if k % 10 == 0:     # the softened and fallback paths of the C core (no DAQP counterpart)
            cfg1, r1 = _c_step(pb, qp_max_iter=1)
            _check_c(pb, cfg1, r1)
            seen[r1.status] += 1
    assert seen["unenforceable"] > 10 and seen["softened"] > 10 and seen["optimal"] > 20, seen
