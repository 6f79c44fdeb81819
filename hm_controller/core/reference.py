"""Reference implementations: the paper's printed forms, kept to check the production code.

Each function here computes, step by step and with the paper's 2x2 matrices, what a production
module computes faster; the tests and :mod:`verification.crosscheck` require both to agree.

* :func:`human_reaction_reference`: Theorem 1, Eqs. (19)-(26), as printed (production:
  :func:`hm_controller.core.human.human_reaction`, scalar Riccati and one triangular inversion).
* :func:`human_M`: ``M_{h,k}`` of Eq. (24) from the gains, identically zero
  (docs/conventions.md, section 3.1).
* :func:`condensed_reference`: the condensed machine QP by step-by-step forward substitution
  of the shared dynamics (40) and the literal sums of the cost (34) (production:
  :class:`hm_controller.core.gmpc.CondensedGMPC`).
* :func:`theorem2_kkt`: the literal Theorem 2, the KKT system (61) over ``(X, U_m, lambda)``
  built from Eqs. (44)-(63).

Indexing (docs/conventions.md, section 2): index ``i`` is the paper's step ``k = i + 1``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .dynamics import PairModel, fuse
from .gmpc import P_AP, P_DV, P_GAP, P_GH, P_GM, P_V, param_vector
from .human import HumanReaction, checked_inputs
from .params import Weights

__all__ = ["ReferenceReaction", "human_reaction_reference", "human_M", "condensed_reference",
           "Theorem2Solution", "theorem2_kkt"]


@dataclass(frozen=True)
class ReferenceReaction:
    """Theorem 1's quantities from the printed recursion; names as in :class:`HumanReaction`.

    ``K_h`` (n, 2), ``P_h``, ``H_h`` (n,), ``T_h`` (n, 2), ``D`` (K, 2, 2), ``N`` (n, 2, 2),
    ``M`` (n, 2, 2) (Eq. (24)), ``Phi`` (K, 2, n), ``phi`` (K, 2), ``L`` (n, n), ``ell`` (n,).
    """

    alpha_h: np.ndarray
    K_h: np.ndarray
    P_h: np.ndarray
    H_h: np.ndarray
    T_h: np.ndarray
    D: np.ndarray
    N: np.ndarray
    M: np.ndarray
    Phi: np.ndarray
    phi: np.ndarray
    L: np.ndarray
    ell: np.ndarray


def human_reaction_reference(model: PairModel, alpha_h, weights: Weights, horizon: int) -> ReferenceReaction:
    """Backward recursion of Theorem 1, Eqs. (19)-(26), written with 2x2 matrices as printed.

    Parameters as :func:`hm_controller.core.human.human_reaction`; ``M_{h,k}`` (Eq. (24)) is
    evaluated from the gains and ``F_k`` propagated with ``M = 0``.
    """
    alpha = checked_inputs(alpha_h, weights, horizon)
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
    M = np.zeros((n, 2, 2))
    Phi = np.zeros((n + 1, 2, n))
    phi = np.zeros((n + 1, 2))
    D[n] = QK                                   # D_K = Q_{h,K}
    phi[n] = -QK @ e_g                          # F_K = -Q_{h,K} x_h^ref
    for i in range(n - 1, -1, -1):
        Bh = fuse(B, 0.0, alpha[i])             # B_{h,k} = alpha_h B
        Bm = fuse(0.0, B, alpha[i])             # B_{m,k} = alpha_m B
        Dn = D[i + 1]
        H = 1.0 / (R + Bh @ Dn @ Bh)                    # Eq. (19)
        Kh = -H * (Bh @ Dn @ A)                         # Eq. (20)
        P = -H * (Bh @ Dn @ Bm)                         # Eq. (21)
        Nk = A + np.outer(Bh, Kh)                       # Eq. (23)
        M[i] = -np.outer(Kh * R + Nk.T @ Dn @ Bh, H * Bh)   # Eq. (24)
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
    return ReferenceReaction(alpha_h=alpha, K_h=K_h, P_h=P_h, H_h=H_h, T_h=T_h, D=D, N=N, M=M, Phi=Phi,
                             phi=phi, L=L, ell=ell)


def human_M(react: HumanReaction) -> np.ndarray:
    """``M_{h,k}`` of Eq. (24) from the production gains, shape (K-1, 2, 2); identically zero.

    ``M_{h,k} = -(K_{h,k}^T R_{h,k} + N_k^T D_{k+1} B_{h,k}) H_{h,k} B_{h,k}^T``.
    """
    Bh = react.B_h
    left = react.K_h * react.weights.r + np.einsum("iba,ibc,ic->ia", react.N, react.D[1:], Bh)
    return -np.einsum("ia,ib->iab", left, react.H_h[:, None] * Bh)


def condensed_reference(model: PairModel, react: HumanReaction, machine: Weights) -> dict:
    """The condensed machine QP by step-by-step substitution (reference for ``CondensedGMPC``).

    The shared dynamics (40), ``x_{k+1} = A x_k + B fuse(u_h, u_m) + C a^p_k`` with the human
    reaction ``u_h = K_h x + L U + g_h ell`` (Eq. (44)), are rolled forward one step at a time as
    affine maps of ``(U, p)``; the speeds by ``v_{k+1} = v_k + dt u_k`` (Eq. (12)); the cost (34)
    term by term.

    Returns
    -------
    dict
        ``X_U`` (K, 2, n), ``X_p`` (K, 2, 5+n), ``Uh_U``, ``Uh_p``, ``Uf_U``, ``Uf_p``, ``V_U``
        (K, n), ``V_p`` (K, 5+n), ``H`` (n, n), ``Fp`` (n, 5+n): the names of ``CondensedGMPC``.
    """
    alpha = react.alpha_h
    n = alpha.size
    npar = P_AP + n
    A, B, C = model.A, model.B, model.C
    X_U = np.zeros((n + 1, 2, n))
    X_p = np.zeros((n + 1, 2, npar))
    X_p[0, 0, P_DV] = 1.0
    X_p[0, 1, P_GAP] = 1.0
    Uh_U = np.zeros((n, n))
    Uh_p = np.zeros((n, npar))
    Uf_U = np.zeros((n, n))
    Uf_p = np.zeros((n, npar))
    V_U = np.zeros((n + 1, n))
    V_p = np.zeros((n + 1, npar))
    V_p[0, P_V] = 1.0
    eye = np.eye(n)
    for i in range(n):
        # Eq. (18)/(44): u_h = K x + L U + g_h ell
        Uh_U[i] = react.K_h[i] @ X_U[i] + react.L[i]
        Uh_p[i] = react.K_h[i] @ X_p[i]
        Uh_p[i, P_GH] += react.ell[i]
        # Eq. (6): fused u = alpha_h u_h + alpha_m u_m
        Uf_U[i] = fuse(Uh_U[i], eye[i], alpha[i])
        Uf_p[i] = fuse(Uh_p[i], 0.0, alpha[i])
        # Eq. (40): x_{k+1} = A x + B u + C a^p
        X_U[i + 1] = A @ X_U[i] + np.outer(B, Uf_U[i])
        X_p[i + 1] = A @ X_p[i] + np.outer(B, Uf_p[i])
        X_p[i + 1, :, P_AP + i] += C
        V_U[i + 1] = V_U[i] + model.dt * Uf_U[i]
        V_p[i + 1] = V_p[i] + model.dt * Uf_p[i]
    # cost (34), (38)-(39) on x_2..x_K: sum_k 0.5 (x_k - x_ref)^T Q_k (x_k - x_ref) + 0.5 r |U|^2
    H = machine.r * np.eye(n)
    Fp = np.zeros((n, npar))
    for k in range(1, n + 1):
        Q = machine.Q_terminal if k == n else machine.Q
        Xr = X_p[k].copy()
        Xr[1, P_GM] -= 1.0                          # x - x_m^ref, x_m^ref = [0, g_m^ref]
        H += X_U[k].T @ Q @ X_U[k]
        Fp += X_U[k].T @ Q @ Xr
    return {"X_U": X_U, "X_p": X_p, "Uh_U": Uh_U, "Uh_p": Uh_p, "Uf_U": Uf_U, "Uf_p": Uf_p,
            "V_U": V_U, "V_p": V_p, "H": H, "Fp": Fp}


@dataclass(frozen=True)
class Theorem2Solution:
    """Solution of the KKT system (61): states, machine sequence and multipliers."""

    X: np.ndarray
    U_m: np.ndarray
    lam: np.ndarray
    U_h: np.ndarray


def theorem2_kkt(model: PairModel, alpha_h, human: Weights, machine: Weights, horizon: int,
                 state, preview=None) -> Theorem2Solution:
    """Literal Theorem 2: build Eqs. (44)-(63) and solve the KKT system (61).

    Parameters
    ----------
    model : PairModel
        Discretisation (``dt`` [s]).
    alpha_h : float or array_like
        ``alpha_{h,1..K-1}`` [-].
    human, machine : Weights
        Weights and gap references [m] of the two players.
    horizon : int
        ``K``.
    state : array_like (2,)
        ``x_1 = [dv, g]`` [m/s, m].
    preview : array_like (K-1,) or None
        ``a^p`` [m/s^2] (Eq. (58)).

    Returns
    -------
    Theorem2Solution
        ``X`` (K, 2) [m/s, m], ``U_m`` (K-1,) [m/s^2], ``lam`` (2K,), and the human commands
        ``U_h`` of Eq. (44) along ``X``.
    """
    p = param_vector(horizon, state, human.gap_ref, machine.gap_ref, preview)
    react = human_reaction_reference(model, alpha_h, human, horizon)
    alpha = react.alpha_h
    n = alpha.size
    K = n + 1
    A, B, C = model.A, model.B, model.C
    x1 = p[:2]
    a_p = p[P_AP:]
    xm_ref = np.array([0.0, machine.gap_ref])
    # Eq. (45)-(47): block-diagonal K_h (n x 2K), P_h (n x n), T_h (n x 2n)
    calK = np.zeros((n, 2 * K))
    calT = np.zeros((n, 2 * n))
    for i in range(n):
        calK[i, 2 * i:2 * i + 2] = react.K_h[i]
        calT[i, 2 * i:2 * i + 2] = react.T_h[i]
    calP = np.diag(react.P_h)
    # Eqs. (48)-(49) derived from the recursion (docs/conventions.md, section 3.2):
    # stacked F_{k+1} = S_h1 U + S_h2
    S_h1 = react.Phi[1:].reshape(2 * n, n)
    S_h2 = (human.gap_ref * react.phi[1:]).reshape(2 * n)
    # Eqs. (55)-(58)
    calA = np.zeros((2 * K, 2 * K))
    calBh = np.zeros((2 * K, n))
    calBm = np.zeros((2 * K, n))
    calCm = np.zeros(2 * K)
    calCm[:2] = x1
    for i in range(n):
        calA[2 * i + 2:2 * i + 4, 2 * i:2 * i + 2] = A
        calBh[2 * i + 2:2 * i + 4, i] = fuse(B, 0.0, alpha[i])      # B_{h,k} = alpha_h B
        calBm[2 * i + 2:2 * i + 4, i] = fuse(0.0, B, alpha[i])      # B_{m,k} = alpha_m B
        calCm[2 * i + 2:2 * i + 4] += C * a_p[i]
    # Eqs. (52)-(54), (59)-(60)
    Qm = np.zeros((2 * K, 2 * K))
    for i in range(K):
        Qm[2 * i:2 * i + 2, 2 * i:2 * i + 2] = machine.Q_terminal if i == K - 1 else machine.Q
    Rm = machine.r * np.eye(n)
    Xm_ref = np.tile(xm_ref, K)
    Dm = sla.block_diag(Qm, Rm)
    Fm = np.concatenate([-Qm @ Xm_ref, np.zeros(n)])
    # Eqs. (62)-(63)
    Wm = np.hstack([np.eye(2 * K) - calA - calBh @ calK,
                    -calBh @ calP - calBh @ calT @ S_h1 - calBm])
    Zm = calBh @ calT @ S_h2 + calCm
    # Eq. (61)
    nz = 2 * K + n
    KKT = np.zeros((nz + 2 * K, nz + 2 * K))
    KKT[:nz, :nz] = Dm
    KKT[:nz, nz:] = Wm.T
    KKT[nz:, :nz] = Wm
    sol = np.linalg.solve(KKT, np.concatenate([-Fm, Zm]))
    X = sol[:2 * K].reshape(K, 2)
    U_m = sol[2 * K:nz]
    lam = sol[nz:]
    U_h = calK @ X.reshape(-1) + (calP + calT @ S_h1) @ U_m + calT @ S_h2   # Eq. (44)
    return Theorem2Solution(X=X, U_m=U_m, lam=lam, U_h=U_h)
