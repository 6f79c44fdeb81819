"""Frequency responses, string-stability measures, alpha* and its certificates (verification)."""

import control
import numpy as np
import pytest

from hm_controller.core.controller import ControllerConfig
from hm_controller.core.params import Weights
from hm_controller.validation import ParameterError
from hm_controller.verification.bounds import (alpha_star, band_certificate, band_sup, hinf_norm, rho_at,
                                               stein_certificate)
from hm_controller.verification.frequency import (bode_data, excitation_theta, ideal_preview_vector,
                                                  measures, response_at)
from hm_controller.verification.lti import LoopParams, follower_lti

CFG = ControllerConfig(dt=0.1, horizon=15, human=Weights(1.0, 0.1, 1.0, 14.0, name="human"),
                       machine=Weights(0.5, 0.01, 8.0, 7.0, name="machine"))
LOOP = LoopParams(driver_delay=8, v2v_delay=1, tau_a=0.0)


@pytest.fixture(scope="module")
def sys03():
    return follower_lti(CFG, 0.3, LOOP)


def test_response_matches_python_control(sys03):
    th = np.array([1e-3, 0.03, 0.5, 2.0, np.pi])
    G = response_at(sys03, th)
    _, mag = bode_data(sys03, th)
    assert np.max(np.abs(np.abs(G).transpose(1, 2, 0) - mag)) < 1e-10
    resp = control.frequency_response(sys03.statespace(), th / CFG.dt)
    assert np.max(np.abs(resp.complex.transpose(2, 0, 1) - G)) < 1e-10


def _chain_amplitudes(sys, theta, n_veh, n_steps):
    """Steady-state gap amplitudes along a chain of LTI followers behind a sinusoidal leader."""
    n = sys.n
    k = np.arange(n_steps)
    W = np.zeros((n_steps, n + 1))
    W[:, n] = np.sin(theta * k)
    amps = []
    for _ in range(n_veh):
        Y, M, _ = sys.simulate(np.zeros(sys.nstates), W)
        Y, M = Y - sys.e_y, M          # deviations: remove the affine output offset
        g = M[-int(4 * 2 * np.pi / theta):, 0]
        amps.append(np.sqrt(np.mean((g - g.mean()) ** 2)))
        W = Y
    return np.array(amps)


def test_far_platoon_ratio_is_spectral_radius():
    """Independent of the eigenvalue computation: a long chain simulated in the time domain.

    At the band's peak frequency the steady oscillation dominates every transient far down.
    """
    sys = follower_lti(CFG, 0.8, LoopParams(driver_delay=4, v2v_delay=1, tau_a=0.0))
    _, theta = band_sup(sys)
    amps = _chain_amplitudes(sys, theta, 20, 3000)
    rho, _ = rho_at(sys, theta)
    ratio = amps[-1] / amps[-2]
    assert abs(ratio - rho) < 1e-3 * rho
    # the strict bound is a different number: the check separates rho from sigma_max
    assert measures(sys, [theta]).sigma[0] > 1.1 * rho


def test_ideal_preview_transfer_is_one_at_dc_and_matches_time_domain(sys03):
    fm = measures(sys03, np.array([1e-6]))
    assert abs(fm.T_ideal[0] - 1.0) < 1e-4
    theta = 0.2
    n = sys03.n
    N = 1500
    k = np.arange(N + n)
    a = np.sin(theta * k)
    W = np.zeros((N, n + 1))
    W[:, n] = a[:N]
    W[:, :n] = np.array([a[j:j + n] for j in range(N)])     # the true future accelerations
    Y, _, _ = sys03.simulate(np.zeros(sys03.nstates), W)
    y = Y[-300:, n] - sys03.e_y[n]
    T = measures(sys03, np.array([theta])).T_ideal[0]
    assert abs(np.sqrt(2 * np.mean(y ** 2)) - abs(T)) < 2e-3
    assert np.allclose(ideal_preview_vector(3, [0.0]), 1.0)


def test_spectral_radius_below_largest_singular_value(sys03):
    fm = measures(sys03, np.linspace(1e-3, np.pi, 50))
    assert np.all(fm.rho <= fm.sigma * (1 + 1e-12))


def test_stein_certificate_counts_eigenvalues_outside():
    rng = np.random.default_rng(3)
    for _ in range(20):
        G = rng.normal(size=(6, 6)) + 1j * rng.normal(size=(6, 6))
        ev = np.abs(np.linalg.eigvals(G))
        level = float(np.median(ev)) * 1.01
        c = stein_certificate(G, level)
        if c["valid"]:
            assert c["n_outside"] == int(np.sum(ev > level))


def test_alpha_star_bracket_and_certificate():
    th0 = excitation_theta(18.0, CFG.dt)
    r = alpha_star(CFG, LOOP, "theta0", th0, tol=1e-3)
    assert r.alpha_hi is not None and 0 < r.alpha_hi - r.alpha_lo <= 1e-3
    assert r.amplification_lo <= 1.0 < r.amplification_hi
    assert r.certificate["violation"]["proven"] and r.certificate["satisfaction"]["proven"]
    # independent: a plain eigenvalue evaluation on both sides
    for a, side in ((r.alpha_lo - 0.01, -1), (r.alpha_hi + 0.01, 1)):
        rho, _ = rho_at(follower_lti(CFG, a, LOOP), th0)
        assert np.sign(rho - 1.0) == side


def test_band_certificate_sigma_brackets_ab13dd(sys03):
    h, th_peak = hinf_norm(sys03)
    _, mag = bode_data(sys03, np.linspace(1e-3, np.pi, 400))
    assert h >= np.max(np.linalg.norm(response_at(sys03, np.linspace(1e-3, np.pi, 400)), 2, axis=(1, 2))) - 1e-9
    above = band_certificate(sys03, h * 1.01, theta_lo=1e-3, quantity="sigma")
    below = band_certificate(sys03, h * 0.99, theta_lo=1e-3, quantity="sigma")
    assert above.status == "certified"
    assert below.status == "violated" and below.max_sampled > h * 0.99


def test_band_rho_certificate_and_witness():
    sys = follower_lti(CFG, 0.0, LOOP)
    sup, where = band_sup(sys)
    assert sup > 1.0                       # this controller amplifies slow oscillations
    w = band_certificate(sys, 1.0, theta_lo=1e-3)
    assert w.status == "violated" and rho_at(sys, w.witness_theta)[0] > 1.0
    hi = band_certificate(sys, 1.0, theta_lo=0.05)
    assert hi.status == "certified"
    assert np.max(measures(sys, np.linspace(0.05, np.pi, 300)).rho) < 1.0


def test_bad_inputs():
    with pytest.raises(ParameterError, match="criterion"):
        alpha_star(CFG, LOOP, "nope")
    with pytest.raises(ParameterError, match="theta0"):
        alpha_star(CFG, LOOP, "theta0", 4.0)
    with pytest.raises(ParameterError, match="period"):
        excitation_theta(0.1, 0.1)


def test_alpha_star_scalar_criterion():
    th0 = excitation_theta(18.0, CFG.dt)
    r = alpha_star(CFG, LOOP, "scalar", th0)
    assert r.alpha_hi - r.alpha_lo <= 1e-3
    for a, side in ((r.alpha_lo, -1), (r.alpha_hi, 1)):
        T = measures(follower_lti(CFG, a, LOOP), [th0]).T_ideal[0]
        assert np.sign(abs(T) - 1.0) == side
    assert r.certificate["violation"]["proven"] and r.certificate["satisfaction"]["proven"]
