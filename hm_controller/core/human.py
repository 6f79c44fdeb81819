"""Human reaction function, Theorem 1, Eqs. (13)-(33), and its integrated form, Eq. (44).

The human solves the LQ problem (13)-(16) over the horizon with the dynamics
``x_{k+1} = A x_k + B_{h,k} u_{h,k} + B_{m,k} u_{m,k}`` (no preview, Section II.C), for a
machine sequence ``U_m`` announced by the machine (Stackelberg leader). Its optimal feedback law
(Eq. (18)) is ``u_{h,k} = K_{h,k} x_k + P_{h,k} u_{m,k} + S_{h,k}``, where ``S_{h,k}`` depends on
the whole of ``U_m`` through ``F_{k+1}``.

Following docs/conventions.md, section 3.2, ``F_k`` is carried backwards as an affine map
``F_k = Phi_k U_m + g_h^ref phi_k`` (the reference ``x_h^ref = [0, g_h^ref]`` enters linearly), so
``S_{h,k} = T_k (Phi_{k+1} U_m + g_h^ref phi_{k+1})`` with ``T_k = -H_{h,k} B_{h,k}^T``
(Eq. (47)). ``M_{h,k}`` of Eq. (24) vanishes identically (the check is
:func:`hm_controller.core.reference.human_M`).

Indexing (docs/conventions.md, section 2): arrays are 0-based, index ``i`` is the paper's step
``k = i + 1``; controls ``i = 0 .. K-2``, states ``i = 0 .. K-1``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from .dynamics import PairModel, fuse
from .params import Weights
from ..validation import ParameterError, check_array, check_int_range, check_range

__all__ = ["HumanReaction", "human_reaction", "alpha_sequence", "gap_integrator"]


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

    Immutable: every array is read-only (the reaction is shared through the condensed GMPC's
    process-wide cache); ``D``, ``N``, ``T_h`` and ``B_h`` are computed on access. In the shapes
    below, ``n = K - 1``.

    Attributes
    ----------
    b : ndarray (2, n)
        First entries of ``B_{h,k} = alpha_{h,k} B`` and ``B_{m,k} = alpha_{m,k} B`` [s] (the
        second entries are zero).
    K_h : ndarray (n, 2)
        Feedback gains ``K_{h,k}`` (Eq. (20)) [1/s, 1/s^2].
    P_h : ndarray (n,)
        Gains ``P_{h,k}`` on ``u_{m,k}`` (Eq. (21)) [-].
    H_h : ndarray (n,)
        ``H_{h,k}`` (Eq. (19)).
    d : ndarray (K, 3)
        ``D_k`` (Eq. (25)) as ``(d00, d01, d11)`` of the symmetric 2x2 matrix; ``D_K = Q_{h,K}``.
    transition : ndarray (K, K)
        Speed-difference response of the human's closed loop ``x_{k+1} = N_k x_k`` (Eq. (23)):
        ``transition[j, i]`` is ``dv`` at state ``j`` after a unit ``dv`` at state ``i``
        (lower triangular, unit diagonal); the gap follows as ``g_j = dt sum_{l<j} dv_l``.
    L : ndarray (n, n)
        ``u_{h,k} = K_{h,k} x_k + L[k] @ U_m + g_h^ref ell[k]`` (Eqs. (18), (44)).
    ell : ndarray (n,)
        Reference part of ``S_{h,k}`` per metre of ``g_h^ref``.
    """

    model: PairModel
    alpha_h: np.ndarray
    weights: Weights
    b: np.ndarray
    K_h: np.ndarray
    P_h: np.ndarray
    H_h: np.ndarray
    d: np.ndarray
    transition: np.ndarray
    L: np.ndarray
    ell: np.ndarray

    @property
    def horizon(self) -> int:
        """Horizon ``K``."""
        return self.alpha_h.size + 1

    @property
    def B_h(self) -> np.ndarray:
        """``B_{h,k} = alpha_{h,k} B`` (Eq. (12) with the fusion (6)), shape (n, 2) [s]."""
        return np.outer(self.b[0], [1.0, 0.0])

    @property
    def D(self) -> np.ndarray:
        """``D_k`` of Eq. (25), ``k = 1 .. K``, shape (K, 2, 2)."""
        return self.d[:, [0, 1, 1, 2]].reshape(-1, 2, 2)

    @property
    def N(self) -> np.ndarray:
        """``N_k = A + B_{h,k} K_{h,k}`` of Eq. (23), shape (n, 2, 2)."""
        return self.model.A + np.einsum("ia,ib->iab", self.B_h, self.K_h)

    @property
    def T_h(self) -> np.ndarray:
        """``T_k = -H_{h,k} B_{h,k}^T`` (Eq. (47)), so that ``S_{h,k} = T_k F_{k+1}`` (Eq. (22))."""
        return -self.H_h[:, None] * self.B_h

    def first_command(self, x1, U_m, gap_ref: float | None = None) -> float:
        """The applied command ``u_{h,1} = K_{h,1} x_1 + L_1 U_m + g_h^ref ell_1`` [m/s^2] (Eqs. (18), (44)).

        The first element of :meth:`rollout`'s ``U_h`` without the rollout (it does not depend on
        the preview); ``x1`` [m/s, m], ``U_m`` [m/s^2] and ``gap_ref`` [m] as there.
        """
        g = self.weights.gap_ref if gap_ref is None else gap_ref
        return float(self.K_h[0] @ np.asarray(x1, dtype=float) + self.L[0] @ np.asarray(U_m, dtype=float)
                     + g * self.ell[0])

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
            X[i + 1] = A @ X[i] + B * fuse(U_h[i], U_m[i], self.alpha_h[i]) + C * a_p[i]
        return X, U_h


def checked_inputs(alpha_h, weights, horizon: int) -> np.ndarray:
    """Validated ``alpha_{h,1..K-1}``; raises if ``weights`` is not a :class:`Weights`."""
    alpha = alpha_sequence(alpha_h, horizon)
    if not isinstance(weights, Weights):
        raise ParameterError(f"human weights must be a Weights instance, got {type(weights).__name__}")
    return alpha


def human_reaction(model: PairModel, alpha_h, weights: Weights, horizon: int) -> HumanReaction:
    """Backward recursion of Theorem 1, Eqs. (19)-(26), with ``F_k`` affine in ``U_m``.

    Because the state is 2-D and ``B = [-dt, 0]^T``, the Riccati recursion (19)-(25) is three
    scalars per step, and the gains follow for all steps at once. The affine map of ``F_k``
    (Eq. (26), ``M = 0``), ``Phi_k = N_k^T (Phi_{k+1} + D_{k+1} B_{m,k} e_k^T)``, enters
    ``S_{h,k} = T_k F_{k+1}`` only through its speed-difference row, i.e. through the responses
    of the closed loop ``x_{k+1} = N_k x_k``; with ``g_j = g_i + dt sum_{i<=l<j} dv_l`` these are
    one unit lower-triangular ``K x K`` system in ``dv`` (one LAPACK inversion), and ``L``,
    ``ell`` follow from one matrix product. Results equal
    :func:`hm_controller.core.reference.human_reaction_reference` (the printed 2x2 form) to rounding.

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
    return reaction_of(model, checked_inputs(alpha_h, weights, horizon), weights)


def reaction_of(model: PairModel, alpha: np.ndarray, weights: Weights) -> HumanReaction:
    """:func:`human_reaction` for an already validated authority sequence ``alpha`` (shape (n,))."""
    alpha = alpha.copy()                               # owned, so that it can be read-only
    n = alpha.size
    K = n + 1
    dt = model.dt
    r, qv, qg = weights.r, weights.q_v, weights.q_g
    qgK = weights.Q_terminal[1, 1]
    # Riccati recursion (19)-(25) in the form D_k = Q + A^T D A - s w w^T with w = A^T D e_1
    # and s = b_h^2 / (r + b_h^2 d00) (B_{h,k} = [b_h, 0]^T): three scalars per step.
    tm = _templates(n, float(dt))
    b = fuse(tm.B_h, tm.B_m, alpha)                    # first entries of B_{h,k}, B_{m,k} (Eq. (6))
    bh, bm = b
    bh2 = bh * bh
    d00, d01, d11 = float(weights.Q_terminal[0, 0]), 0.0, float(qgK)
    l00, l01, l11 = [d00], [d01], [d11]                # D_K, D_{K-1}, ..., D_1
    for b2 in bh2.tolist()[::-1]:
        w0 = d00 + dt * d01
        t1 = d01 + dt * d11
        s = b2 / (r + b2 * d00)
        sw = s * w0
        d00, d01, d11 = qv + w0 + dt * t1 - sw * w0, t1 - sw * d01, qg + d11 - s * d01 * d01
        l00.append(d00)
        l01.append(d01)
        l11.append(d11)
    d = np.array((l00[::-1], l01[::-1], l11[::-1])).T
    # gains from D_{k+1}, all steps at once
    dn = d[1:]
    H = 1.0 / (r + bh2 * dn[:, 0])                     # Eq. (19)
    t = -(H * bh)                                      # T_k = -H_{h,k} B_{h,k}^T = [t, 0] (Eq. (47))
    w = dn @ tm.DA                                     # w = D_{k+1} A e_1 = [d00 + dt d01, d01]
    K_h = w * t[:, None]                               # Eq. (20): K = -H B_h^T D A
    P = t * bm * dn[:, 0]                              # Eq. (21)
    nk = bh[:, None] * K_h                             # N_k = [[1 + nk0, nk1], [dt, 1]] (Eq. (23))
    c = (nk * dn[:, 0:1] + w) * bm[:, None]            # c_k = N_k^T D_{k+1} B_{m,k} (Eq. (26))
    T = _dv_transition(tm, nk)
    # S_{h,k} = T_k F_{k+1} reads the dv-row of F_{k+1} = Phi_{k+1} U_m + g_h^ref phi_{k+1}:
    # Phi_{k+1}[0, j] = T[j, k+1] c0_j + G[j, k+1] c1_j and phi_{k+1}[0] = q^T G[:, k+1] with
    # G = dt L_1 T the gap response (L_1 strictly lower ones) and q = -[q_g, ..., q_g, q_g^K]:
    # Y = (C T[:, 1:])^T with C = [diag(c0) + diag(c1) dt L_1; q^T dt L_1]
    C = np.empty((K, K))
    np.multiply(c[:, 1:2], gap_integrator(n, float(dt))[:n], out=C[:n])
    C.flat[tm.diag_nK] += c[:, 0]
    np.multiply(-qg, tm.cnt, out=C[n])
    C[n] += -qgK * tm.ind
    Y = T[:, 1:].T @ C.T                               # [Phi_{k+1}[0, :] | phi_{k+1}[0]] per step k
    Y *= t[:, None]                                    # S_{h,k} = T_k F_{k+1} (Eq. (22))
    Y.flat[tm.diag_nK] += P                            # u_h = K x + P u_m + S (Eq. (18))
    for a in (alpha, b, K_h, P, H, d, T, Y):
        a.flags.writeable = False
    return HumanReaction(model=model, alpha_h=alpha, weights=weights, b=b, K_h=K_h, P_h=P, H_h=H, d=d,
                         transition=T, L=Y[:, :n], ell=Y[:, n])


class _Templates:
    """Constant arrays of the recursion for ``n`` steps and interval ``dt`` [s] (read-only)."""

    def __init__(self, n: int, dt: float):
        K = n + 1
        self.B_h = np.array([[-dt], [0.0]])                         # fused with alpha_h: B_{h,k}[0]
        self.B_m = np.array([[0.0], [-dt]])                         # ... and B_{m,k}[0]
        self.DA = np.array([[1.0, 0.0], [dt, 1.0], [0.0, 0.0]])     # (d00, d01, d11) -> D A e_1
        self.lower2 = -dt * np.tri(K, k=-2)[1:]                      # rows 1.., -dt for l <= j-2
        self.cnt = np.concatenate([dt * np.arange(n - 1, -1, -1.0), [0.0]])   # dt #{j < n : j > l}
        self.ind = np.concatenate([np.full(n, dt), [0.0]])                   # dt [l < n]
        self.diag_nK = np.arange(n) * (K + 1)                        # (i, i) of an (., K) array
        self.sub = np.arange(n) * (K + 1) + K                        # (i + 1, i) of a (K, K) array
        for a in vars(self).values():
            if isinstance(a, np.ndarray):
                a.flags.writeable = False


@functools.lru_cache(maxsize=32)
def _templates(n: int, dt: float) -> _Templates:
    return _Templates(n, dt)


@functools.lru_cache(maxsize=32)
def gap_integrator(n: int, dt: float) -> np.ndarray:
    """``dt`` times the strictly lower-triangular ones, shape (n+1, n+1) (read-only, cached).

    Maps the speed differences ``dv_1..dv_K`` to the gap changes ``g_j - g_1 = dt sum_{l<j} dv_l``
    (Eq. (12)).
    """
    out = dt * np.tri(n + 1, k=-1)
    out.flags.writeable = False
    return out


def _dv_transition(tm: _Templates, nk: np.ndarray) -> np.ndarray:
    """Speed-difference response ``(K, K)`` of ``x_{k+1} = N_k x_k``, ``N_k = [[1 + nk0, nk1], [dt, 1]]``.

    With ``g_j = g_i + dt sum_{i<=l<j} dv_l`` the closed loop is the unit lower-triangular
    system ``dv_{k+1} - (1 + nk0_k) dv_k - nk1_k dt sum_{l<k} dv_l = r_{k+1}`` in ``dv`` alone;
    its inverse (one LAPACK ``dtrtri``) maps the increments ``r`` to the responses.
    """
    K = nk.shape[0] + 1
    S = np.empty((K, K))                           # the unit diagonal is implied (not stored)
    S[0] = 0.0
    np.multiply(nk[:, 1:2], tm.lower2, out=S[1:])
    S.flat[tm.sub] = -1.0 - nk[:, 0]
    inv, info = _DTRTRI(S, lower=1, unitdiag=1)
    if info != 0:  # pragma: no cover - a unit triangular matrix is always invertible
        raise np.linalg.LinAlgError(f"dtrtri failed with info={info}")
    inv.flat[::K + 1] = 1.0
    return inv


_DTRTRI = lapack.dtrtri
