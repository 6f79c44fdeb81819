"""Pair model, Eqs. (1)-(12): the physics and the sign convention of docs/conventions.md, section 1."""

import numpy as np
import pytest

from hm_controller import PairModel, ParameterError


def test_faster_predecessor_opens_gap():
    m = PairModel(0.1)
    x = np.array([2.0, 10.0])          # predecessor 2 m/s faster
    X = m.simulate(x, np.zeros(20))
    assert np.all(np.diff(X[:, 1]) > 0)
    assert X[-1, 1] == pytest.approx(10.0 + 2.0 * 2.0)


def test_braking_predecessor_closes_gap():
    m = PairModel(0.1)
    X = m.simulate([0.0, 10.0], np.zeros(30), a_p=np.full(30, -3.0))
    assert X[-1, 0] < 0 and X[-1, 1] < 10.0
    assert np.all(np.diff(X[1:, 1]) < 0)


def test_ego_acceleration_reduces_dv():
    m = PairModel(0.2)
    x1 = m.step([0.0, 5.0], u=1.0)
    assert x1[0] == pytest.approx(-0.2)


def test_matches_positions_and_speeds():
    """The pair model is the difference of two forward-Euler double integrators."""
    dt, rng = 0.05, np.random.default_rng(1)
    u, ap = rng.normal(size=50), rng.normal(size=50)
    x, v, xp, vp = 0.0, 10.0, 20.0, 11.0
    X = PairModel(dt).simulate([vp - v, xp - x], u, ap)
    for k in range(50):
        x, v = x + dt * v, v + dt * u[k]
        xp, vp = xp + dt * vp, vp + dt * ap[k]
        assert X[k + 1] == pytest.approx([vp - v, xp - x], abs=1e-12)


@pytest.mark.parametrize("dt", [0.0, -0.1, float("nan"), float("inf")])
def test_bad_dt(dt):
    with pytest.raises(ParameterError, match="dt"):
        PairModel(dt)
