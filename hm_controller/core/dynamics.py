"""Vehicle-pair model of the shared controller, Eqs. (1)-(12) (signs: docs/conventions.md, section 1).

State ``x = [dv, g]`` with ``dv = v_p - v`` [m/s] (predecessor minus ego) and ``g = x_p - x`` [m].
Continuous model (Eq. (11)): ``dx/dt = A' x + B' u + C' a_p`` with
``A' = [[0, 0], [1, 0]]``, ``B' = [-1, 0]^T``, ``C' = [1, 0]^T``.
Forward-Euler discretisation (Eq. (12)): ``A = I + A' dt``, ``B = B' dt``, ``C = C' dt``.

The ego acceleration is the fusion of Eq. (6), :func:`fuse`: ``u = alpha_h u_h + alpha_m u_m``
with ``alpha_m = 1 - alpha_h`` (docs/conventions.md, section 2.3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..validation import check_positive

__all__ = ["PairModel", "fuse", "A_CONT", "B_CONT", "C_CONT"]

A_CONT = np.array([[0.0, 0.0], [1.0, 0.0]])
B_CONT = np.array([-1.0, 0.0])
C_CONT = np.array([1.0, 0.0])


def fuse(u_h, u_m, alpha_h):
    """Fused command of Eq. (6), ``alpha_h u_h + (1 - alpha_h) u_m`` [m/s^2].

    Elementwise, with numpy broadcasting: scalars, sequences over the horizon, or matrices
    (e.g. ``alpha_h`` of shape (n, 1) fuses the rows of affine maps of ``U_m``). The caller
    validates ``alpha_h`` in [0, 1] (:func:`hm_controller.core.human.alpha_sequence`, the schedules).

    Parameters
    ----------
    u_h : float or array_like
        Human command(s) [m/s^2] (or any quantity linear in them).
    u_m : float or array_like
        Machine command(s) [m/s^2].
    alpha_h : float or array_like
        Human authority share(s) [-] in [0, 1]; ``alpha_m = 1 - alpha_h``.

    Returns
    -------
    float or ndarray
        The fused command(s) [m/s^2]; a float when all inputs are scalars.
    """
    return alpha_h * u_h + (1.0 - alpha_h) * u_m


@dataclass(frozen=True)
class PairModel:
    """Discrete ego/predecessor pair model, Eq. (12).

    Parameters
    ----------
    dt : float
        Control interval [s], > 0.
    """

    dt: float

    def __post_init__(self):
        object.__setattr__(self, "dt", check_positive("dt", self.dt))

    @property
    def A(self) -> np.ndarray:
        """``A = I + A' dt`` (Eq. (12))."""
        return np.eye(2) + A_CONT * self.dt

    @property
    def B(self) -> np.ndarray:
        """``B = B' dt`` [s] (Eq. (12)), shape (2,)."""
        return B_CONT * self.dt

    @property
    def C(self) -> np.ndarray:
        """``C = C' dt`` [s] (Eq. (12)), shape (2,)."""
        return C_CONT * self.dt

    def step(self, x, u: float, a_p: float = 0.0) -> np.ndarray:
        """One step of Eq. (12) with the fused command ``u`` [m/s^2] and ``a_p`` [m/s^2].

        Parameters
        ----------
        x : array_like, shape (2,)
            ``[dv, g]`` [m/s, m].
        u : float
            Fused ego acceleration, Eq. (6) [m/s^2].
        a_p : float
            Predecessor acceleration [m/s^2].

        Returns
        -------
        numpy.ndarray
            ``x_{k+1}`` [m/s, m].
        """
        x = np.asarray(x, dtype=float)
        return self.A @ x + self.B * u + self.C * a_p

    def simulate(self, x1, u, a_p=None) -> np.ndarray:
        """States ``x_1 .. x_K`` for commands ``u_1 .. u_{K-1}`` (Eq. (12)), shape (K, 2)."""
        u = np.asarray(u, dtype=float)
        a_p = np.zeros_like(u) if a_p is None else np.asarray(a_p, dtype=float)
        X = np.empty((u.size + 1, 2))
        X[0] = x1
        for k in range(u.size):
            X[k + 1] = self.step(X[k], u[k], a_p[k])
        return X
