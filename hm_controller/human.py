"""Human reaction function, Theorem 1, Eqs. (13)-(33), and its integrated form, Eq. (44).

The human solves the LQ problem (13)-(16) over the horizon with the dynamics
``x_{k+1} = A x_k + B_{h,k} u_{h,k} + B_{m,k} u_{m,k}`` (no preview, Section II.C), for a
machine sequence ``U_m`` announced by the machine (Stackelberg leader). Its optimal feedback law
(Eq. (18)) is ``u_{h,k} = K_{h,k} x_k + P_{h,k} u_{m,k} + S_{h,k}``, where ``S_{h,k}`` depends on
the whole of ``U_m`` through ``F_{k+1}``.

Following MATH.md section 3, ``F_k`` is carried backwards as an affine map
``F_k = Phi_k U_m + g_h^ref phi_k`` (the reference ``x_h^ref = [0, g_h^ref]`` enters linearly), so
``S_{h,k} = T_k (Phi_{k+1} U_m + g_h^ref phi_{k+1})`` with ``T_k = -H_{h,k} B_{h,k}^T``
(Eq. (47)). ``M_{h,k}`` of Eq. (24) vanishes identically; it is computed and kept for the check.

Indexing (MATH.md section 2): arrays are 0-based, index ``i`` is the paper's step ``k = i + 1``;
controls ``i = 0 .. K-2``, states ``i = 0 .. K-1``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.linalg import lapack

from .dynamics import PairModel
from .params import Weights
from .validation import ParameterError, check_array, check_int_range, check_range

__all__ = ["HumanReaction", "human_reaction", "human_reaction_reference", "alpha_sequence"]


def alpha_sequence(alpha_h, horizon: int) -> np.ndarray:
    """Validate an authority input and return ``alpha_{h,1..K-1}`` as an array.

    Parameters
    ----------
    alpha_h : float or array_like
        Human authority share [-], a number or ``horizon - 1`` numbers, each in [0, 1].
    horizon : int
        Horizon ``K`` (number of states), >= 2.
    """
    K = check_int_range("horizon", horizon, 2)
    if np.ndim(alpha_h) == 0:
        return np.full(K - 1, check_range("alpha_h", alpha_h, 0.0, 1.0))
    return check_array("alpha_h", alpha_h, K - 1, lo=0.0, hi=1.0)


@dataclass(frozen=True)
class HumanReaction:
    """Gains of Theorem 1 for one authority sequence, with ``F_k`` as an affine map of ``U_m``.

    Attributes (``n = K - 1``)
    ----------
    K_h : ndarray (n, 2)
        Feedback gains ``K_{h,k}`` (Eq. (20)) [1/s^2, 1/(s m)... per state unit].
    P_h : ndarray (n,)
        Gains ``P_{h,k}`` on ``u_{m,k}`` (Eq. (21)) [-].
    H_h : ndarray (n,)
        ``H_{h,k}`` (Eq. (19)).
    T_h : ndarray (n, 2)
        ``T_k = -H_{h,k} B_{h,k}^T`` (Eq. (47)), so that ``S_{h,k} = T_k F_{k+1}`` (Eq. (22)).
    D : ndarray (K, 2, 2)
        ``D_k`` (Eq. (25)); ``D_K = Q_{h,K}``.
    N : ndarray (n, 2, 2)
        ``N_k = A + B_{h,k} K_{h,k}`` (Eq. (23)).
    Phi : ndarray (K, 2, n)
        ``F_k = Phi_k U_m + g_h^ref phi_k`` (Eq. (26)); ``Phi_K = 0``.
    phi : ndarray (K, 2)
        Reference part of ``F_k`` per metre of ``g_h^ref``; ``phi_K = -Q_{h,K} [0, 1]^T``.
    L : ndarray (n, n)
        ``u_{h,k} = K_{h,k} x_k + L[k] @ U_m + g_h^ref ell[k]`` (Eqs. (18), (44)).
    ell : ndarray (n,)
        Reference part of ``S_{h,k}`` per metre of ``g_h^ref``.
    """

    model: PairModel
    alpha_h: np.ndarray
    weights: Weights
    K_h: np.ndarray
    P_h: np.ndarray
    H_h: np.ndarray
    T_h: np.ndarray
    D: np.ndarray
    N: np.ndarray
    Phi: np.ndarray
    phi: np.ndarray
    L: np.ndarray
    ell: np.ndarray

    @cached_property
    def transition(self) -> np.ndarray:
        """Block transition matrix ``(I - U_N)^{-1}``, shape (2K, 2K); see :func:`_transition`."""
        return _transition(self.N)

    @cached_property
    def M(self) -> np.ndarray:
        """``M_{h,k}`` of Eq. (24), shape (K-1, 2, 2); identically zero (MATH.md section 3).

        ``M_{h,k} = -(K_{h,k}^T R_{h,k} + N_k^T D_{k+1} B_{h,k}) H_{h,k} B_{h,k}^T``, evaluated from
        the stored gains (not used by the recursion, which takes ``M = 0``).
        """
        Bh = np.zeros((self.alpha_h.size, 2))
        Bh[:, 0] = self.alpha_h * self.model.B[0]
        left = self.K_h * self.weights.r + np.einsum("iba,ibc,ic->ia", self.N, self.D[1:], Bh)
        return -np.einsum("ia,ib->iab", left, self.H_h[:, None] * Bh)

    @property
    def horizon(self) -> int:
        """Horizon ``K``."""
        return self.alpha_h.size + 1

    def S_h(self, U_m, gap_ref: float | None = None) -> np.ndarray:
        """``S_{h,k}`` of Eq. (22) for a machine sequence ``U_m`` [m/s^2], shape (K-1,) [m/s^2]."""
        g = self.weights.gap_ref if gap_ref is None else gap_ref
        U_m = np.asarray(U_m, dtype=float)
        return np.einsum("ij,ijn,n->i", self.T_h, self.Phi[1:], U_m) + g * self.ell

    def F(self, U_m, gap_ref: float | None = None) -> np.ndarray:
        """``F_k`` of Eq. (26) for ``k = 1 .. K``, shape (K, 2)."""
        g = self.weights.gap_ref if gap_ref is None else gap_ref
        return self.Phi @ np.asarray(U_m, dtype=float) + g * self.phi

    def commands(self, X, U_m, gap_ref: float | None = None) -> np.ndarray:
        """Human commands ``u_{h,1..K-1}`` of Eq. (18) along states ``X`` (shape (>=K-1, 2)) [m/s^2]."""
        g = self.weights.gap_ref if gap_ref is None else gap_ref
        X = np.asarray(X, dtype=float)
        n = self.alpha_h.size
        return np.einsum("ij,ij->i", self.K_h, X[:n]) + self.L @ np.asarray(U_m, float) + g * self.ell

    def rollout(self, x1, U_m, gap_ref: float | None = None, a_p=None):
        """Closed-loop states and human commands under Eq. (18).

        Parameters
        ----------
        x1 : array_like (2,)
            Current state ``[dv, g]`` [m/s, m].
        U_m : array_like (K-1,)
            Machine sequence [m/s^2].
        gap_ref : float, optional
            Human gap reference [m]; defaults to ``weights.gap_ref``.
        a_p : array_like (K-1,), optional
            Predecessor accelerations [m/s^2] added to the dynamics (the machine's view, Eq. (40));
            ``None`` is the human's own model (no preview).

        Returns
        -------
        X : ndarray (K, 2)
            States [m/s, m].
        U_h : ndarray (K-1,)
            Human commands [m/s^2].
        """
        g = self.weights.gap_ref if gap_ref is None else gap_ref
        U_m = np.asarray(U_m, dtype=float)
        n = self.alpha_h.size
        a_p = np.zeros(n) if a_p is None else np.asarray(a_p, dtype=float)
        A, B, C = self.model.A, self.model.B, self.model.C
        X = np.empty((n + 1, 2))
        X[0] = x1
        U_h = np.empty(n)
        for i in range(n):
            U_h[i] = self.K_h[i] @ X[i] + self.L[i] @ U_m + g * self.ell[i]
            ah = self.alpha_h[i]
            X[i + 1] = A @ X[i] + B * (ah * U_h[i] + (1.0 - ah) * U_m[i]) + C * a_p[i]
        return X, U_h


def _checked_inputs(alpha_h, weights, horizon: int) -> np.ndarray:
    """Validated ``alpha_{h,1..K-1}``; raises if ``weights`` is not a :class:`Weights`."""
    alpha = alpha_sequence(alpha_h, horizon)
    if not isinstance(weights, Weights):
        raise ParameterError(f"human weights must be a Weights instance, got {type(weights).__name__}")
    return alpha


def human_reaction_reference(model: PairModel, alpha_h, weights: Weights, horizon: int) -> HumanReaction:
    """Backward recursion of Theorem 1, Eqs. (19)-(26), written with 2x2 matrices as printed.

    Reference implementation (kept for the tests): :func:`human_reaction` computes the same
    quantities with scalar arithmetic and one triangular solve; parameters and result as there.
    """
    alpha = _checked_inputs(alpha_h, weights, horizon)
    n = alpha.size
    A, B = model.A, model.B
    Q, QK, R = weights.Q, weights.Q_terminal, weights.r
    e_g = np.array([0.0, 1.0])

    K_h = np.zeros((n, 2))
    P_h = np.zeros(n)
    H_h = np.zeros(n)
    T_h = np.zeros((n, 2))
    D = np.zeros((n + 1, 2, 2))
    N = np.zeros((n, 2, 2))
    Phi = np.zeros((n + 1, 2, n))
    phi = np.zeros((n + 1, 2))
    D[n] = QK                                   # D_K = Q_{h,K}
    phi[n] = -QK @ e_g                          # F_K = -Q_{h,K} x_h^ref
    for i in range(n - 1, -1, -1):
        Bh = alpha[i] * B
        Bm = (1.0 - alpha[i]) * B
        Dn = D[i + 1]
        H = 1.0 / (R + Bh @ Dn @ Bh)                    # Eq. (19)
        Kh = -H * (Bh @ Dn @ A)                         # Eq. (20)
        P = -H * (Bh @ Dn @ Bm)                         # Eq. (21)
        Nk = A + np.outer(Bh, Kh)                       # Eq. (23)
        D[i] = Q + R * np.outer(Kh, Kh) + Nk.T @ Dn @ Nk  # Eq. (25)
        # Eq. (26) with M = 0: F_k = -Q x_ref + N^T (D_{k+1} B_m u_{m,k} + F_{k+1})
        G = Phi[i + 1].copy()
        G[:, i] += Dn @ Bm
        Phi[i] = Nk.T @ G
        phi[i] = -Q @ e_g + Nk.T @ phi[i + 1]
        K_h[i], P_h[i], H_h[i], T_h[i], N[i] = Kh, P, H, -H * Bh, Nk
    # S_{h,k} = T_k F_{k+1}  (Eq. (22)); u_{h,k} = K x + P u_{m,k} + S  (Eq. (18))
    L = np.einsum("ij,ijn->in", T_h, Phi[1:])
    L[np.arange(n), np.arange(n)] += P_h
    ell = np.einsum("ij,ij->i", T_h, phi[1:])
    return HumanReaction(model=model, alpha_h=alpha, weights=weights, K_h=K_h, P_h=P_h, H_h=H_h,
                         T_h=T_h, D=D, N=N, Phi=Phi, phi=phi, L=L, ell=ell)


def human_reaction(model: PairModel, alpha_h, weights: Weights, horizon: int) -> HumanReaction:
    """Backward recursion of Theorem 1, Eqs. (19)-(26), with ``F_k`` affine in ``U_m``.

    Production implementation. Because the state is 2-D and ``B = [-dt, 0]^T``, the Riccati
    recursion (19)-(25) is scalar arithmetic; the affine map of ``F_k`` (Eq. (26), ``M = 0``)
    ``Phi_k = N_k^T (Phi_{k+1} + D_{k+1} B_{m,k} e_k^T)`` is the block upper-bidiagonal system
    ``Phi_k - N_k^T Phi_{k+1} = N_k^T D_{k+1} B_{m,k} e_k^T``, solved by one triangular solve.
    Results equal :func:`human_reaction_reference` to rounding.

    Parameters
    ----------
    model : PairModel
        Discretised pair model (Eq. (12)), giving ``dt`` [s].
    alpha_h : float or array_like
        ``alpha_{h,1..K-1}`` [-] in [0, 1]; ``alpha_m = 1 - alpha_h``.
    weights : Weights
        Human weights ``q_h^v, q_h^g, R_h`` and reference ``g_h^ref`` [m].
    horizon : int
        ``K`` >= 2.

    Returns
    -------
    HumanReaction
    """
    alpha = _checked_inputs(alpha_h, weights, horizon)
    n = alpha.size
    dt = float(model.dt)
    r = float(weights.r)
    qv, qg = float(weights.q_v), float(weights.q_g)
    QK = weights.Q_terminal
    d00, d01, d11 = float(QK[0, 0]), 0.0, float(QK[1, 1])
    alist = alpha.tolist()
    Dl = [None] * (n + 1)
    Dl[n] = (d00, d01, d11)
    rows = [None] * n          # (k0, k1, P, H, n00, n01, c0, c1) per step
    for i in range(n - 1, -1, -1):
        a = alist[i]
        bh = -a * dt
        bm = -(1.0 - a) * dt
        H = 1.0 / (r + bh * bh * d00)                    # Eq. (19)
        k0 = -H * bh * (d00 + dt * d01)                  # Eq. (20): -H B_h^T D A
        k1 = -H * bh * d01
        P = -H * bh * bm * d00                           # Eq. (21)
        n00 = 1.0 + bh * k0                              # Eq. (23): N = A + B_h K
        n01 = bh * k1                                    # N = [[n00, n01], [dt, 1]]
        # c = N^T D B_m  (column added to Phi at step i, Eq. (26))
        c0 = n00 * d00 * bm + dt * d01 * bm
        c1 = n01 * d00 * bm + d01 * bm
        # Eq. (25): D = Q + r K^T K + N^T D N
        e00 = n00 * d00 + dt * d01
        e01 = n00 * d01 + dt * d11
        e10 = n01 * d00 + d01
        e11 = n01 * d01 + d11
        nd00 = qv + r * k0 * k0 + e00 * n00 + e01 * dt
        nd01 = r * k0 * k1 + e00 * n01 + e01
        nd11 = qg + r * k1 * k1 + e10 * n01 + e11
        d00, d01, d11 = nd00, nd01, nd11
        Dl[i] = (d00, d01, d11)
        rows[i] = (k0, k1, P, H, n00, n01, c0, c1)
    R = np.array(rows)
    Dv = np.array(Dl)
    K_h = R[:, 0:2].copy()
    P_h = R[:, 2].copy()
    H_h = R[:, 3].copy()
    N = np.empty((n, 2, 2))
    N[:, 0, 0], N[:, 0, 1], N[:, 1, 0], N[:, 1, 1] = R[:, 4], R[:, 5], dt, 1.0
    D = np.empty((n + 1, 2, 2))
    D[:, 0, 0], D[:, 0, 1], D[:, 1, 0], D[:, 1, 1] = Dv[:, 0], Dv[:, 1], Dv[:, 1], Dv[:, 2]
    Bh = np.zeros((n, 2))
    Bh[:, 0] = -alpha * dt
    T_h = -H_h[:, None] * Bh
    # Phi, phi: (I - U_N) [Phi_1; ...; Phi_K] = rhs, U_N with blocks N_k^T at (k, k+1)
    idx = np.arange(n)
    trans = _transition(N)
    # right-hand side: column k holds c_k = N_k^T D_{k+1} B_{m,k} in rows 2k, 2k+1 (Eq. (26));
    # the reference column holds -Q_k [0, 1]^T per metre of g_ref. It is sparse, so
    # trans @ rhs reduces to scaled columns of trans.
    even, odd = trans[:, 0::2], trans[:, 1::2]
    Phi = (even[:, :n] * R[:, 6] + odd[:, :n] * R[:, 7]).reshape(n + 1, 2, n)
    phi = (-qg * odd[:, :n].sum(axis=1) - QK[1, 1] * odd[:, n]).reshape(n + 1, 2)
    L = -(H_h * Bh[:, 0])[:, None] * Phi[1:, 0, :]
    L[idx, idx] += P_h
    ell = -(H_h * Bh[:, 0]) * phi[1:, 0]
    out = HumanReaction(model=model, alpha_h=alpha, weights=weights, K_h=K_h, P_h=P_h, H_h=H_h,
                        T_h=T_h, D=D, N=N, Phi=Phi, phi=phi, L=L, ell=ell)
    out.__dict__["transition"] = trans           # the cached_property, already computed
    return out


def _transition(N: np.ndarray) -> np.ndarray:
    """``(I - U_N)^{-1}`` with ``U_N`` holding ``N_k^T`` at block ``(k, k+1)`` (Eq. (23)).

    Block ``(i, j)``, ``j >= i``, is ``N_i^T N_{i+1}^T ... N_{j-1}^T``: the backward transition
    of the human's closed loop; its transpose propagates the states forward. Computed by one
    LAPACK triangular inversion (``dtrtri``) of the unit upper-triangular matrix.
    """
    n = N.shape[0]
    m = 2 * (n + 1)
    sys_t = np.eye(m)          # built as the transpose, i.e. Fortran order of the upper matrix
    idx = np.arange(n)
    sys_t.reshape(n + 1, 2, n + 1, 2)[idx + 1, :, idx, :] = -N
    inv_t, info = lapack.dtrtri(sys_t, lower=1, unitdiag=1)
    if info != 0:  # pragma: no cover - a unit triangular matrix is always invertible
        raise np.linalg.LinAlgError(f"dtrtri failed with info={info}")
    return inv_t.T
