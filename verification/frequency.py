"""Frequency responses of the closed-loop follower and its string-stability measures.

For the follower ``w_i = G(z) w_{i-1}`` of :mod:`verification.lti` (input: the predecessor's
plan and acceleration; output: the own plan and acceleration), at a normalised frequency
``theta = omega dt`` [rad/sample], ``z = exp(j theta)``:

* **far-platoon amplification** ``rho(G(z))``, spectral radius (docs/conventions.md, section 7.2): far down
  a chain, ``w_N = G^N w_0`` grows by ``rho`` per vehicle at that frequency;
* **strict bound** ``sigma_max(G(z))``, the largest singular value: ``||w_i|| <= sigma_max
  ||w_{i-1}||`` for every vehicle; its supremum over the band is the H-infinity norm of ``G``;
* **classical scalar transfer** ``T(z) = a_i / a_{i-1}`` under *ideal preview*: the predecessor
  broadcasts its true future accelerations, ``P_{i-1}(k) = [a_{i-1}(k), .., a_{i-1}(k+n-1)]``
  (so ``P = [1, z, .., z^{n-1}]^T a``), passed through the real V2V delay and ``shift_plan``;
  ``T = G_{a,P} [1, z, .., z^{n-1}]^T + G_{a,a}``. This is the predecessor-to-follower acceleration
  transfer of the CACC literature (e.g. Ploeg et al. 2014) for comparison.

The response is computed by python-control (:func:`control.frequency_response`) for the Bode
data and, where many frequencies are needed, by a batched resolvent solve
:func:`response_at` (the two are compared in the tests).
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from hm_controller.validation import ParameterError, check_array

from .lti import FollowerLTI

__all__ = ["response_at", "FrequencyMeasures", "measures", "bode_data", "default_grid",
           "excitation_theta", "ideal_preview_vector"]


def default_grid(n: int = 600, theta_min: float = 1e-4) -> np.ndarray:
    """Normalised frequencies ``theta`` [rad/sample] on ``[theta_min, pi]``, log-spaced below 0.05.

    Parameters
    ----------
    n : int
        Number of points (about a third below 0.05 rad/sample).
    theta_min : float
        Lowest frequency [rad/sample], > 0.
    """
    lo = np.geomspace(theta_min, 0.05, n // 3, endpoint=False)
    hi = np.linspace(0.05, np.pi, n - n // 3)
    return np.concatenate([lo, hi])


def excitation_theta(period: float, dt: float) -> float:
    """Normalised frequency [rad/sample] of a sinusoid of ``period`` [s] sampled every ``dt`` [s]."""
    if not (period > 0 and dt > 0):
        raise ParameterError(f"period and dt must be > 0 s, got period={period!r}, dt={dt!r}")
    theta = 2.0 * np.pi * dt / period
    if theta > np.pi:
        raise ParameterError(f"period must be >= 2 dt = {2 * dt} s (Nyquist), got {period}")
    return float(theta)


def response_at(sys: FollowerLTI, theta) -> np.ndarray:
    """``G(exp(j theta))`` for each ``theta`` [rad/sample], shape (N, n+1, n+1), by resolvent solves."""
    theta = check_array("theta", theta, lo=0.0, hi=np.pi + 1e-12)
    z = np.exp(1j * theta)
    ns = sys.nstates
    M = z[:, None, None] * np.eye(ns)[None] - sys.A[None]
    X = np.linalg.solve(M, np.broadcast_to(sys.B.astype(complex), (z.size,) + sys.B.shape))
    return np.einsum("ij,njk->nik", sys.C, X) + sys.D[None]


def ideal_preview_vector(n: int, theta) -> np.ndarray:
    """``[1, z, .., z^{n-1}]`` for ``z = exp(j theta)``: the plan of a perfectly predicted signal, shape (N, n)."""
    theta = np.atleast_1d(np.asarray(theta, float))
    return np.exp(1j * theta[:, None] * np.arange(n)[None, :])


@dataclass(frozen=True)
class FrequencyMeasures:
    """String-stability measures of one follower over a frequency grid.

    Attributes
    ----------
    theta : ndarray (N,)
        Normalised frequencies [rad/sample]; ``omega = theta / dt`` [rad/s].
    rho : ndarray (N,)
        Spectral radius of ``G`` (far-platoon amplification per vehicle) [-].
    sigma : ndarray (N,)
        Largest singular value of ``G`` (strict bound) [-].
    T_ideal : ndarray (N,), complex
        Scalar acceleration transfer under ideal preview [-].
    dt : float
        Control interval [s].
    """

    theta: np.ndarray
    rho: np.ndarray
    sigma: np.ndarray
    T_ideal: np.ndarray
    dt: float

    @property
    def omega(self) -> np.ndarray:
        """Angular frequencies [rad/s]."""
        return self.theta / self.dt


def measures(sys: FollowerLTI, theta, G=None) -> FrequencyMeasures:
    """Spectral radius, largest singular value and ideal-preview scalar transfer at ``theta``.

    Parameters
    ----------
    sys : FollowerLTI
        The closed-loop follower.
    theta : array_like
        Normalised frequencies [rad/sample] in ``[0, pi]``.
    G : ndarray (N, n+1, n+1), optional
        The response at ``theta`` if already computed (:func:`response_at`).
    """
    theta = np.atleast_1d(np.asarray(theta, float))
    G = response_at(sys, theta) if G is None else G
    n = sys.n
    rho = np.max(np.abs(np.linalg.eigvals(G)), axis=1)
    sigma = np.linalg.norm(G, ord=2, axis=(1, 2))
    T = np.einsum("nj,nj->n", G[:, n, :n], ideal_preview_vector(n, theta)) + G[:, n, n]
    return FrequencyMeasures(theta=theta, rho=rho, sigma=sigma, T_ideal=T, dt=sys.dt)


def bode_data(sys: FollowerLTI, theta):
    """Bode magnitudes from python-control: ``|G_{a,a}|``, ``|G_{plan_0,a}|`` and ``sigma_max``.

    Uses :func:`control.frequency_response` on the follower's ``control.StateSpace``.

    Returns
    -------
    omega : ndarray (N,)
        Angular frequencies [rad/s].
    mag : ndarray (n+1, n+1, N)
        ``|G_ij(exp(j omega dt))|`` [-].
    """
    theta = np.atleast_1d(np.asarray(theta, float))
    omega = theta / sys.dt
    resp = control.frequency_response(sys.statespace(), omega)
    return omega, np.abs(resp.complex)
