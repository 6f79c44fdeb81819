"""The machine's game-based MPC (GMPC), Eqs. (34)-(66).

:class:`CondensedGMPC` eliminates ``X`` from the machine's QP by forward substitution of the
shared dynamics (40) (the human reaction function substituted into Eq. (12)), giving a dense QP
in ``U_m`` alone. Everything that depends only on the authority sequence and the weights
(Hessian, its Cholesky factor, the affine maps from the measured data to the gradient and to
every predicted quantity) is built once per authority sequence, and is immutable afterwards; a
step then costs a few matrix-vector products. The literal Theorem 2 (the KKT system (61) over
``(X, U_m, lambda)``) is :func:`hm_controller.core.reference.theorem2_kkt`.

The data of one step is the parameter vector (``n = K - 1``)::

    p = [dv_1, g_1, v_1, g_h^ref, g_m^ref, a^p_1, ..., a^p_n]

with the current state ``x_1 = [dv_1, g_1]`` [m/s, m], the own speed ``v_1`` [m/s] (used by the
speed bounds and by a time-headway gap policy, docs/conventions.md, section 8.3), the two gap
references [m] (for a time headway, the machine's is the standstill gap ``g0``) and the predecessor's previewed accelerations
[m/s^2] (Eq. (58)). Every predicted quantity is affine in ``(U_m, p)``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.linalg import lapack

from .dynamics import PairModel, fuse
from .human import HumanReaction, checked_inputs, gap_integrator, reaction_of
from .params import Weights
from ..validation import ParameterError, check_array, check_finite, check_int_range

__all__ = ["P_DV", "P_GAP", "P_V", "P_GH", "P_GM", "P_AP", "param_vector", "CondensedGMPC",
           "Predictions"]

# Layout of the parameter vector p.
P_DV, P_GAP, P_V, P_GH, P_GM, P_AP = 0, 1, 2, 3, 4, 5


def param_vector(horizon: int, state, gap_ref_h: float, gap_ref_m: float, preview=None,
                 speed: float = 0.0) -> np.ndarray:
    """Assemble and validate the parameter vector ``p`` of one GMPC step.

    Parameters
    ----------
    horizon : int
        ``K`` >= 2.
    state : array_like (2,)
        ``[dv, g]`` [m/s, m], finite.
    gap_ref_h, gap_ref_m : float
        Human and machine gap references [m].
    preview : array_like (K-1,) or None
        Predecessor accelerations ``a^p_1 .. a^p_{K-1}`` [m/s^2]; ``None`` means zero.
    speed : float
        Own speed ``v_1`` [m/s].
    """
    K = check_int_range("horizon", horizon, 2)
    n = K - 1
    x = check_array("state", state, 2)
    p = np.empty(5 + n)
    p[P_DV], p[P_GAP] = x
    p[P_V] = check_finite("speed", speed)
    p[P_GH] = check_finite("human.gap_ref", gap_ref_h)
    p[P_GM] = check_finite("machine.gap_ref", gap_ref_m)
    p[P_AP:] = 0.0 if preview is None else check_array("preview", preview, n)
    return p


class Predictions(NamedTuple):
    """Predicted quantities along one machine sequence ``U_m`` (all affine in ``(U_m, p)``).

    Attributes
    ----------
    U_m : ndarray (K-1,)
        Machine sequence [m/s^2].
    U_h : ndarray (K-1,)
        Human commands of Eq. (44) [m/s^2].
    u : ndarray (K-1,)
        Fused accelerations (Eq. (6)) [m/s^2]: the plan to broadcast.
    X : ndarray (K, 2)
        States ``x_1 .. x_K`` [m/s, m].
    v : ndarray (K,)
        Own speeds ``v_1 .. v_K`` [m/s].
    """

    U_m: np.ndarray
    U_h: np.ndarray
    u: np.ndarray
    X: np.ndarray
    v: np.ndarray


@dataclass(frozen=True)
class CondensedGMPC:
    """Condensed machine QP for one authority sequence (Eqs. (34)-(51) with ``X`` eliminated).

    ``min_U 0.5 U^T H U + (Fp p)^T U`` with predicted quantities, ``z = [U; p]``,

    * human commands ``u_h = Uh z`` (Eq. (44) along the predicted states),
    * states ``x_k = X_U[k] U + X_p[k] p`` for ``k = 1 .. K`` (shape (K, 2, n) and (K, 2, 5+n)),
    * own speeds ``v_k = V_U[k] U + V_p[k] p`` for ``k = 1 .. K``,

    stacked as the rows of one matrix ``M`` (``[Uh; dv_1..dv_K; g_1..g_K; V]``, shape
    ``(n + 3K, n + 5 + n)``); the fused accelerations (Eq. (6)) follow from ``u_h`` and ``U``.
    Immutable: every array is read-only and built in :meth:`build`, so one instance is shared
    through the process-wide cache (:func:`hm_controller.core.controller.condensed_cached`).
    """

    model: PairModel
    reaction: HumanReaction
    machine: Weights
    M: np.ndarray
    H: np.ndarray
    Fp: np.ndarray
    chol: np.ndarray

    @property
    def n(self) -> int:
        """Number of decision variables ``K - 1``."""
        return self.H.shape[0]

    @property
    def alpha_h(self) -> np.ndarray:
        """Human authority sequence ``alpha_{h,1..K-1}``."""
        return self.reaction.alpha_h

    # --- the blocks of M ----------------------------------------------------------------------
    @property
    def Uh_U(self) -> np.ndarray:
        """``u_h = Uh_U U + Uh_p p`` (Eq. (44)), shape (n, n)."""
        return self.M[:self.n, :self.n]

    @property
    def Uh_p(self) -> np.ndarray:
        """Shape (n, 5+n)."""
        return self.M[:self.n, self.n:]

    @property
    def Uf_U(self) -> np.ndarray:
        """``u = Uf_U U + Uf_p p`` (Eq. (6)), shape (n, n); computed on access."""
        return fuse(self.Uh_U, np.eye(self.n), self.alpha_h[:, None])

    @property
    def Uf_p(self) -> np.ndarray:
        """Shape (n, 5+n); computed on access."""
        return fuse(self.Uh_p, 0.0, self.alpha_h[:, None])

    @property
    def X_U(self) -> np.ndarray:
        """``x_k = X_U[k] U + X_p[k] p``, shape (K, 2, n)."""
        n = self.n
        return self.M[n:3 * n + 2, :n].reshape(2, n + 1, n).transpose(1, 0, 2)

    @property
    def X_p(self) -> np.ndarray:
        """Shape (K, 2, 5+n)."""
        n = self.n
        return self.M[n:3 * n + 2, n:].reshape(2, n + 1, -1).transpose(1, 0, 2)

    @property
    def V_U(self) -> np.ndarray:
        """``v_k = V_U[k] U + V_p[k] p``, shape (K, n)."""
        n = self.n
        return self.M[3 * n + 2:, :n]

    @property
    def V_p(self) -> np.ndarray:
        """Shape (K, 5+n)."""
        n = self.n
        return self.M[3 * n + 2:, n:]

    @classmethod
    def build(cls, model: PairModel, alpha_h, human: Weights, machine: Weights,
              horizon: int) -> "CondensedGMPC":
        """Condense the GMPC for one authority sequence.

        Parameters
        ----------
        model : PairModel
            Discretisation (``dt`` [s]).
        alpha_h : float or array_like
            ``alpha_{h,1..K-1}`` in [0, 1].
        human, machine : Weights
            The players' weights; the gap references [m] are taken from ``p`` at solve time.
        horizon : int
            ``K`` >= 2.
        """
        return cls.from_reaction(model, reaction_of(model, checked_inputs(alpha_h, human, horizon), human),
                                 machine)

    @classmethod
    def from_reaction(cls, model: PairModel, react: HumanReaction, machine: Weights) -> "CondensedGMPC":
        """Condense the GMPC given the human reaction function of Theorem 1.

        The shared dynamics (40), ``x_{k+1} - N_k x_k = (B_{h,k} L_k + B_{m,k} e_k^T) U
        + B_{h,k} ell_k g_h + C a^p_k`` with ``N_k = A + B_{h,k} K_{h,k}`` (Eq. (23)): ``B_{h,k}``,
        ``B_{m,k}`` and ``C`` have a zero second entry, so the right-hand side is a sequence of
        speed-difference increments, mapped to the speed differences by the human's transition
        (:attr:`HumanReaction.transition`, one matrix product) and summed to the gaps. Equals the
        step-by-step substitution :func:`hm_controller.core.reference.condensed_reference` to rounding.
        """
        if not isinstance(machine, Weights):
            raise ParameterError(f"machine weights must be a Weights instance, got {type(machine).__name__}")
        alpha = react.alpha_h
        n = alpha.size
        K = n + 1
        dt = model.dt
        R0, sub, V0 = _templates(n, float(dt))
        ncol = V0.shape[1]
        T = react.transition                        # dv-response of the human's closed loop
        bh, bm = react.b                            # first entries of B_{h,k}, B_{m,k}
        # dv-increments of the states per unit of z = [U; p] (rows x_1 .. x_K)
        R = R0.copy()                               # x_1 from p; C a^p, C = [dt, 0]^T (Eq. (12))
        np.multiply(bh[:, None], react.L, out=R[1:, :n])
        R.flat[sub] += bm                           # B_{m,k} e_k^T
        R[1:, n + P_GAP] = bh * react.K_h[:, 1]     # g_1 enters dv through N_k
        R[1:, n + P_GH] = bh * react.ell
        M = np.empty((n + 3 * K, ncol))
        Z = M[n:n + 2 * K]                          # [dv_1..dv_K; g_1..g_K] rows
        Zdv, Zg = Z[:K], Z[K:]
        np.matmul(T, R, out=Zdv)
        np.matmul(gap_integrator(n, float(dt)), Zdv, out=Zg)   # g_j = g_1 + dt sum_{l<j} dv_l
        Zg[:, n + P_GAP] += 1.0
        # Eq. (44) along the predicted states: u_h = K_h x + L U + g_h ell
        Uh = M[:n]
        np.multiply(react.K_h[:, 0:1], Zdv[:n], out=Uh)
        Uh += react.K_h[:, 1:2] * Zg[:n]
        Uh[:, :n] += react.L
        Uh[:, n + P_GH] += react.ell
        # speeds: v_{k+1} = v_k + dt u_k and dv_{k+1} = dv_k + dt (a^p_k - u_k) (Eq. (12)) give
        # v_k = v_1 + dv_1 - dv_k + dt sum_{j<k} a^p_j
        np.subtract(V0, Zdv, out=M[n + 2 * K:])
        # Machine cost (34), (38)-(39) on x_2..x_K (x_1 does not depend on U: its rows of Z have
        # zero U-part, so its weight is irrelevant). Q_m is diagonal:
        # 0.5 sum_k (x_k - x_ref)^T Q (x_k - x_ref) = 0.5 |W (X - X_ref)|^2, x_m^ref = [0, g_m^ref]
        # With a time headway h the gap error is g_k - g_m^ref - h v_k (docs/conventions.md,
        # section 8.3): the weighted gap rows become g_k - h v_k, with v_k the speed rows
        # (predicted form) or v_1 (frozen form); g_m^ref is then the standstill gap g0.
        q = _state_weights(machine, K)
        Y = _cost_rows(Z, M[n + 2 * K:], machine, n)
        Yq = q * Y
        Yq[K:, n + P_GM] -= q[K:, 0]
        G = Y[:, :n].T @ Yq                         # [X_U^T Q X_U | X_U^T Q (X_p - X_ref)]
        H = np.ascontiguousarray(G[:, :n])
        H.flat[::n + 1] += machine.r                # symmetric by construction
        Fp = G[:, n:]
        chol, info = _DPOTRF(H, lower=1)
        if info != 0:  # pragma: no cover - H = X_U^T Q X_U + r I with r > 0 is positive definite
            raise np.linalg.LinAlgError(f"Cholesky factorisation of the GMPC Hessian failed (info={info})")
        for a in (M, H, G, Fp, chol):
            a.flags.writeable = False
        return cls(model=model, reaction=react, machine=machine, M=M, H=H, Fp=Fp, chol=chol)

    # --- solutions ----------------------------------------------------------------------------
    def solve_unconstrained(self, p: np.ndarray) -> np.ndarray:
        """Minimiser of the condensed QP without inequality constraints [m/s^2] (Cholesky solve)."""
        x, _ = _DPOTRS(self.chol, self.Fp @ p, lower=1)
        return -x

    @property
    def gain(self) -> np.ndarray:
        """Explicit unconstrained law ``U_m = gain @ p``, ``gain = -H^{-1} Fp`` (shape (n, 5+n)).

        Computed on each access.
        """
        x, _ = _DPOTRS(self.chol, self.Fp, lower=1)
        return -x

    def explicit_law(self) -> np.ndarray:
        """Stacked explicit law ``E``: ``[U_m; M [U_m; p]; u] = E @ p`` for the unconstrained
        minimiser, ``u`` its fused plan (Eq. (6)).

        Shape ``(2n + M.shape[0], 5 + n)``; :meth:`split` turns ``E @ p`` into the predictions.
        Computed on each call: the caller keeps it while the authority is unchanged.
        """
        n = self.n
        m = self.M.shape[0]
        G = self.gain
        E = np.empty((2 * n + m, G.shape[1]))
        E[:n] = G
        np.matmul(self.M[:, :n], G, out=E[n:n + m])
        E[n:n + m] += self.M[:, n:]
        E[n + m:] = fuse(E[n:2 * n], G, self.reaction.alpha_h[:, None])
        return E

    def predict(self, U, p) -> Predictions:
        """All predicted quantities along ``U`` for parameter vector ``p`` (one matrix-vector product)."""
        U = np.asarray(U, dtype=float)
        return self.split(U, self.M @ np.concatenate((U, p)))

    def split(self, U: np.ndarray, y: np.ndarray, u: np.ndarray | None = None) -> Predictions:
        """:class:`Predictions` from ``U`` and ``y = M [U; p]``; the fused plan ``u`` is formed
        by Eq. (6) unless given."""
        n = self.n
        U_h = y[:n]
        return Predictions(U, U_h, fuse(U_h, U, self.reaction.alpha_h) if u is None else u,
                           y[n:3 * n + 2].reshape(2, n + 1).T, y[3 * n + 2:])

    def states(self, U, p) -> np.ndarray:
        """Predicted ``x_1 .. x_K`` [m/s, m], shape (K, 2)."""
        return self.predict(U, p).X

    def human_commands(self, U, p) -> np.ndarray:
        """Predicted human reaction ``u_{h,1..K-1}`` (Eq. (44)) [m/s^2]."""
        return self.predict(U, p).U_h

    def fused(self, U, p) -> np.ndarray:
        """Predicted fused accelerations (Eq. (6)) [m/s^2]: the plan to broadcast."""
        return self.predict(U, p).u

    def speeds(self, U, p) -> np.ndarray:
        """Predicted own speeds ``v_1 .. v_K`` [m/s]."""
        return self.predict(U, p).v

    def cost(self, U, p) -> float:
        """Machine cost (34) without the constant ``x_1`` term and constant offset."""
        U = np.asarray(U, dtype=float)
        return float(0.5 * U @ self.H @ U + (self.Fp @ p) @ U)


_DPOTRF, _DPOTRS = lapack.dpotrf, lapack.dpotrs


@functools.lru_cache(maxsize=32)
def _templates(n: int, dt: float) -> tuple:
    """Constant parts of the condensation for ``n`` controls and interval ``dt`` [s] (read-only).

    Returns ``(R0, sub, V0)``: ``R0`` (K, 2n+5), the dv-increments from ``x_1`` (row 0) and from
    ``a^p`` (``C = [dt, 0]^T``, Eq. (12)); ``sub``, the flat positions of ``(i + 1, i)`` in
    ``R0``; ``V0`` (K, 2n+5), the part of ``v_k`` not given by ``-dv_k``.
    """
    ncol = 2 * n + P_AP
    R0 = np.zeros((n + 1, ncol))
    R0[0, n + P_DV] = 1.0
    R0[1:, n + P_AP:] = dt * np.eye(n)
    V0 = np.zeros((n + 1, ncol))
    V0[:, n + P_V] = 1.0
    V0[:, n + P_DV] = 1.0
    V0[1:, n + P_AP:] = dt * np.tri(n)
    out = (R0, np.arange(n) * (ncol + 1) + ncol, V0)
    for a in out:
        a.flags.writeable = False
    return out


def _cost_rows(Z: np.ndarray, V: np.ndarray, machine: Weights, n: int) -> np.ndarray:
    """Rows over ``z = [U; p]`` of the quantities the machine's state cost weights.

    ``[dv_1..dv_K; e_1..e_K]`` with the gap error ``e_k = g_k - h s_k`` before the reference
    ``g_m^ref`` is subtracted: ``s_k = v_k`` (the speed rows ``V``) for the predicted headway,
    ``s_k = v_1`` (the entry ``P_V`` of ``p``) for the frozen one, and ``e_k = g_k`` for constant
    spacing (``h = 0``: ``Z`` itself, the paper's cost unchanged). docs/conventions.md, section 8.3.
    """
    if not machine.has_headway:
        return Z
    K = n + 1
    Y = Z.copy()
    if machine.headway_form == "frozen":
        Y[K:, n + P_V] -= machine.headway
    else:
        Y[K:] -= machine.headway * V
    return Y


@functools.lru_cache(maxsize=32)
def _state_weights(machine: Weights, K: int) -> np.ndarray:
    """Diagonal of ``Q_m`` over ``[dv_1..dv_K; g_1..g_K]``, shape (2K, 1), terminal weights last."""
    q = np.empty((2 * K, 1))
    q[:K], q[K:] = machine.q_v, machine.q_g
    q[K - 1], q[-1] = machine.Q_terminal[0, 0], machine.Q_terminal[1, 1]
    q.flags.writeable = False
    return q
