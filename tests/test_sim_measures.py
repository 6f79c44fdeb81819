"""Measures of effectiveness on constructed signals with known answers."""

import math

import numpy as np
import pytest

from hm_controller.sim import measures as M


def test_theta_of_exactly_scaled_signal():
    rng = np.random.default_rng(1)
    s = rng.normal(size=500)
    for c in (0.3, 1.0, 2.7):
        assert M.theta(c * s, s) == pytest.approx(c, rel=1e-12)
    # sign and time shift (a circular shift keeps the 2-norm) do not matter
    assert M.theta(-0.5 * np.roll(s, 17), s) == pytest.approx(0.5, rel=1e-12)


def test_theta_pairs_uses_deviation_from_equilibrium():
    t = np.linspace(0, 20, 401)
    base = np.sin(t)
    eq = np.array([10.0, 12.0, 15.0])
    gaps = eq + np.column_stack([base, 0.8 * base, 0.8 * 0.5 * base])
    th = M.theta_pairs(gaps, eq)
    np.testing.assert_allclose(th, [0.8, 0.5], rtol=1e-12)
    # on the raw gap the ratio would be about the ratio of equilibria, not the propagation rate
    assert abs(M.theta(gaps[:, 1], gaps[:, 0]) - 0.8) > 0.1


def test_theta_degenerate():
    assert math.isnan(M.theta(np.zeros(3), np.zeros(3)))
    assert M.theta(np.ones(3), np.zeros(3)) == math.inf


def test_accel_range_and_min_gap():
    a = np.array([[0.0, 1.0], [-2.0, 3.0], [1.5, -1.0]])
    np.testing.assert_allclose(M.accel_range(a), [3.5, 4.0])
    np.testing.assert_allclose(M.min_gap(a), [-2.0, -1.0])


def test_hard_braking_events_counts_episodes():
    a = np.array([0, -1, -3.5, -4, -2, -3.1, -3.1, 0, -5])
    assert M.hard_braking_events(a, -3.0).tolist() == [3]
    assert M.hard_braking_events(np.array([-4.0, -4.0, 0.0]), -3.0).tolist() == [1]   # starts below
    assert M.hard_braking_events(np.array([-3.0, -2.0]), -3.0).tolist() == [0]         # strict
    two = np.column_stack([a, np.zeros_like(a)])
    assert M.hard_braking_events(two).tolist() == [3, 0]


def test_ttc_of_constructed_case():
    # 20 m gap, follower 15 m/s, predecessor 10 m/s: TTC = 4 s; opening or equal speeds: inf
    assert M.ttc(20.0, 15.0, 10.0) == pytest.approx(4.0)
    assert M.ttc(20.0, 10.0, 15.0) == math.inf
    assert M.ttc(20.0, 10.0, 10.0) == math.inf
    g = np.array([[30.0], [20.0], [10.0]])
    v = np.array([[12.0], [15.0], [11.0]])
    vp = np.array([[10.0], [10.0], [12.0]])
    assert M.min_ttc(g, v, vp).tolist() == [4.0]


def test_oscillation_duration():
    t = np.arange(0, 100.0, 0.5)
    v = np.full((t.size, 3), 10.0)
    v[(t >= 20) & (t < 30), 0] = 10.5      # first vehicle disturbed 20 .. 29.5
    v[(t >= 40) & (t < 45), 2] = 9.0       # last vehicle 40 .. 44.5
    assert M.oscillation_duration(t, v, 10.0, 0.25) == pytest.approx(44.5 - 20 + 0.5)
    assert M.oscillation_duration(t, v, 10.0, 2.0) == 0.0
    assert M.oscillation_duration(t, v[:, :0], 10.0, 0.1) == 0.0


def test_eval_window_covers_whole_periods():
    t = np.arange(0, 1201) * 0.1
    w = M.eval_window(t, t[-1], 40.0)
    assert w.sum() == 400 and w[-1] and not w[-401]
