"""The position updates of the vehicle model (docs/sumo.md): exact solutions they must reproduce."""

import numpy as np
import pytest

from hm_controller.studies.presets import get_preset
from hm_controller.studies.scenarios import case1, run_scenario
from hm_controller.sim.vehicles import POSITION_UPDATES, VehicleModel
from hm_controller.validation import ParameterError

DT = 0.1


def _drive(pu, u, n=50, v0=10.0):
    veh = VehicleModel.double_integrator(DT, pu)
    x, v, a = np.zeros(1), np.full(1, v0), np.zeros(1)
    xs, vs = [0.0], [v0]
    for k in range(n):
        x, v, a = veh.step(x, v, a, np.array([u[k]]))
        xs.append(float(x[0]))
        vs.append(float(v[0]))
    return np.array(xs), np.array(vs)


def test_ballistic_is_exact_for_constant_acceleration():
    # piecewise-constant acceleration, no stop: x(t) = x0 + v0 t + a t^2 / 2 on each step
    u = np.r_[np.full(20, 0.7), np.full(30, -1.3)]
    x, v = _drive("ballistic", u)
    xe, ve = [0.0], [10.0]
    for uk in u:
        xe.append(xe[-1] + ve[-1] * DT + 0.5 * uk * DT ** 2)
        ve.append(ve[-1] + uk * DT)
    assert np.max(np.abs(x - xe)) < 1e-11 and np.max(np.abs(v - ve)) < 1e-12


def test_euler_updates_are_the_riemann_sums_of_the_speeds():
    u = np.sin(np.arange(50) * 0.3)
    xe, v = _drive("euler", u)
    xs, v2 = _drive("semi-implicit", u)
    assert np.array_equal(v, v2)                       # the speed update is the same
    assert np.allclose(xe[1:], DT * np.cumsum(v[:-1]), atol=1e-12)   # left sums: dt v(k)
    assert np.allclose(xs[1:], DT * np.cumsum(v[1:]), atol=1e-12)    # right sums: dt v(k+1)
    xb, _ = _drive("ballistic", u)
    assert np.allclose(xb, 0.5 * (xe + xs), atol=1e-12)             # the trapezoid between them


def test_a_stop_inside_the_step_is_covered_by_the_clipped_speed():
    # from 0.5 m/s at -10 m/s^2 the vehicle stops after 0.05 s; ballistic covers v/2 dt with v(k+1) = 0
    x, v = _drive("ballistic", np.full(3, -10.0), n=3, v0=0.5)
    assert v[1] == 0.0 and x[1] == pytest.approx(0.5 * 0.5 * DT) and x[2] == x[1]


def test_the_leader_moves_with_the_same_update():
    P = get_preset()
    for pu in POSITION_UPDATES:
        r = run_scenario(P, case1(P, "linear", t_takeover=1.0, ramp_time=1.0), n_upstream=0, position_update=pu)
        v0 = r.v[:, 0]
        d = {"euler": v0[:-1], "semi-implicit": v0[1:], "ballistic": 0.5 * (v0[:-1] + v0[1:])}[pu]
        assert np.allclose(np.diff(r.x[:, 0]), DT * d, atol=1e-12)


def test_unknown_position_update_is_refused():
    with pytest.raises(ParameterError, match="position_update must be one of"):
        VehicleModel(DT, position_update="trapezoid")


def test_fmu_engine_refuses_other_updates():
    pytest.importorskip("fmpy")
    P = get_preset()
    with pytest.raises(ParameterError, match="position_update must be 'euler' on the FMU engine"):
        run_scenario(P, case1(P, "linear"), engine="fmu", n_upstream=0, position_update="ballistic")
