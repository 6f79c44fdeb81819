"""The machine's game-based MPC (GMPC), Eqs. (34)-(66).

Two equivalent forms of the machine's QP:

* :func:`theorem2_kkt` builds the literal Theorem 2 system, Eqs. (50)-(63), over
  ``(X, U_m, lambda)`` and solves its KKT system (61). It is the reference form.
* :class:`CondensedGMPC` eliminates ``X`` by forward substitution of the shared dynamics (40)
  (the human reaction function substituted into Eq. (12)), giving a dense QP in ``U_m`` alone.
  Everything that depends only on the authority sequence and the weights (Hessian, its Cholesky
  factor, the affine maps from the measured data to the gradient and to the constraints) is built
  once per authority sequence; a step then costs a few matrix-vector products.

The data of one step is the parameter vector (``n = K - 1``)::

    p = [dv_1, g_1, v_1, g_h^ref, g_m^ref, a^p_1, ..., a^p_n]

with the current state ``x_1 = [dv_1, g_1]`` [m/s, m], the own speed ``v_1`` [m/s] (used only by
the speed bounds), the two gap references [m] and the predecessor's previewed accelerations
[m/s^2] (Eq. (58)). Every predicted quantity is affine in ``(U_m, p)``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from .dynamics import PairModel
from .human import HumanReaction, alpha_sequence, human_reaction
from .params import Weights
from .validation import ParameterError, check_array, check_finite, check_int_range

__all__ = ["P_DV", "P_GAP", "P_V", "P_GH", "P_GM", "P_AP", "param_vector", "CondensedGMPC",
           "theorem2_kkt", "Theorem2Solution"]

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


@dataclass
class CondensedGMPC:
    """Condensed machine QP for one authority sequence (Eqs. (34)-(51) with ``X`` eliminated).

    ``min_U 0.5 U^T H U + (Fp p)^T U`` with predicted quantities

    * states ``x_k = X_U[k] U + X_p[k] p`` for ``k = 1 .. K`` (shape (K, 2, n) and (K, 2, 5+n)),
    * human commands ``u_h = Uh_U U + Uh_p p`` (Eq. (44) along the predicted states),
    * fused accelerations ``u = Uf_U U + Uf_p p`` (Eq. (6)),
    * own speeds ``v_k = V_U[k] U + V_p[k] p`` for ``k = 1 .. K``.

    Build with :meth:`build`.
    """

    model: PairModel
    reaction: HumanReaction
    machine: Weights
    X_U: np.ndarray
    X_p: np.ndarray
    Uh_U: np.ndarray
    Uh_p: np.ndarray
    Uf_U: np.ndarray
    Uf_p: np.ndarray
    V_U: np.ndarray
    V_p: np.ndarray
    H: np.ndarray
    Fp: np.ndarray
    _chol: tuple | None = field(default=None, repr=False)
    _gain: np.ndarray | None = field(default=None, repr=False)
    _solves: int = field(default=0, repr=False)
    _explicit: np.ndarray | None = field(default=None, repr=False)

    @property
    def n(self) -> int:
        """Number of decision variables ``K - 1``."""
        return self.H.shape[0]

    @property
    def alpha_h(self) -> np.ndarray:
        """Human authority sequence ``alpha_{h,1..K-1}``."""
        return self.reaction.alpha_h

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
            The players' weights; only ``human.gap_ref``'s role is taken from ``p`` at solve time.
        horizon : int
            ``K`` >= 2.
        """
        alpha = alpha_sequence(alpha_h, horizon)
        react = human_reaction(model, alpha, human, horizon)
        return cls.from_reaction(model, react, machine)

    @classmethod
    def from_reaction(cls, model: PairModel, react: HumanReaction, machine: Weights,
                      reference: bool = False) -> "CondensedGMPC":
        """Condense the GMPC given the human reaction function of Theorem 1.

        Parameters
        ----------
        reference : bool
            Use the step-by-step forward substitution (:func:`_predict_reference`) instead of the
            production triangular solve (:func:`_predict`); both give the same matrices.
        """
        if not isinstance(machine, Weights):
            raise ParameterError(f"machine weights must be a Weights instance, got {type(machine).__name__}")
        alpha = react.alpha_h
        n = alpha.size
        X_U, X_p, Uh_U, Uh_p = (_predict_reference if reference else _predict)(model, react)
        # Eq. (6): fused u = alpha_h u_h + alpha_m u_m
        Uf_U = alpha[:, None] * Uh_U
        Uf_U[np.arange(n), np.arange(n)] += 1.0 - alpha
        Uf_p = alpha[:, None] * Uh_p
        # speeds: v_{k+1} = v_k + dt u_k and dv_{k+1} = dv_k + dt (a^p_k - u_k) (Eq. (12)) give
        # v_k = v_1 + dv_1 - dv_k + dt sum_{j<k} a^p_j
        V_U = -X_U[:, 0, :]
        V_p = -X_p[:, 0, :]
        V_p[:, P_V] += 1.0
        V_p[:, P_DV] += 1.0
        V_p[1:, P_AP:] += model.dt * _lower_ones(n)
        # Machine cost (34), (38)-(39) on x_2..x_K (the x_1 term is a constant).
        # Q_m is diagonal: 0.5 sum_k (x_k - x_ref)^T Q (x_k - x_ref) = 0.5 |W (X - X_ref)|^2
        q = np.empty((n, 2))
        q[:] = (machine.q_v, machine.q_g)
        q[-1] = np.diag(machine.Q_terminal)
        XU = X_U[1:].reshape(2 * n, n)
        Xp = X_p[1:].reshape(2 * n, -1).copy()
        Xp[1::2, P_GM] -= 1.0                  # x - x_m^ref, x_m^ref = [0, g_m^ref]
        QXU = q.reshape(-1, 1) * XU
        H = XU.T @ QXU
        H[np.diag_indices(n)] += machine.r     # X_U^T diag(q) X_U + r I: symmetric by construction
        Fp = QXU.T @ Xp
        return cls(model=model, reaction=react, machine=machine, X_U=X_U, X_p=X_p, Uh_U=Uh_U,
                   Uh_p=Uh_p, Uf_U=Uf_U, Uf_p=Uf_p, V_U=V_U, V_p=V_p, H=H, Fp=Fp)

    # --- unconstrained solution -------------------------------------------------------------
    @property
    def cholesky(self):
        """Cholesky factor of ``H`` (computed once per authority sequence)."""
        if self._chol is None:
            self._chol = sla.cho_factor(self.H, lower=True, check_finite=False)
        return self._chol

    @property
    def gain(self) -> np.ndarray:
        """Explicit unconstrained law ``U_m = gain @ p``, ``gain = -H^{-1} Fp`` (shape (n, 5+n))."""
        if self._gain is None:
            self._gain = -sla.cho_solve(self.cholesky, self.Fp, check_finite=False)
        return self._gain

    def gradient(self, p: np.ndarray) -> np.ndarray:
        """Linear term ``f = Fp p`` of the condensed QP."""
        return self.Fp @ p

    @property
    def warm(self) -> bool:
        """True once the explicit gain has been formed (the authority has been reused)."""
        return self._gain is not None

    def unconstrained_outputs(self, p: np.ndarray):
        """Unconstrained minimiser and its predictions from one stacked explicit law.

        Returns ``(U_m, U_h, u, X, v)``: machine sequence, human commands (Eq. (44)), fused
        plan (Eq. (6)) [m/s^2], states ``x_1..x_K`` [m/s, m] (shape (K, 2)) and speeds
        ``v_1..v_K`` [m/s]. The stacked matrix is formed on the first call.
        """
        n, K = self.n, self.n + 1
        if self._explicit is None:
            G = self.gain
            self._explicit = np.vstack([G, self.Uh_U @ G + self.Uh_p, self.Uf_U @ G + self.Uf_p,
                                        self.X_U.reshape(2 * K, n) @ G + self.X_p.reshape(2 * K, -1),
                                        self.V_U @ G + self.V_p])
        out = self._explicit @ p
        return (out[:n], out[n:2 * n], out[2 * n:3 * n], out[3 * n:3 * n + 2 * K].reshape(K, 2),
                out[3 * n + 2 * K:])

    def solve_unconstrained(self, p: np.ndarray) -> np.ndarray:
        """Minimiser of the condensed QP without inequality constraints [m/s^2].

        The first solve for an authority sequence back-substitutes the Cholesky factor for this
        ``p`` only; from the second on the explicit gain (one matrix product) is used.
        """
        if self._gain is not None:
            return self._gain @ p
        self._solves += 1
        if self._solves >= 2:
            return self.gain @ p
        return -sla.cho_solve(self.cholesky, self.Fp @ p, check_finite=False)

    # --- predictions --------------------------------------------------------------------------
    def states(self, U, p) -> np.ndarray:
        """Predicted ``x_1 .. x_K`` [m/s, m], shape (K, 2)."""
        K = self.n + 1
        return (self.X_U.reshape(2 * K, -1) @ U + self.X_p.reshape(2 * K, -1) @ p).reshape(K, 2)

    def human_commands(self, U, p) -> np.ndarray:
        """Predicted human reaction ``u_{h,1..K-1}`` (Eq. (44)) [m/s^2]."""
        return self.Uh_U @ U + self.Uh_p @ p

    def fused(self, U, p) -> np.ndarray:
        """Predicted fused accelerations (Eq. (6)) [m/s^2]: the plan to broadcast."""
        return self.Uf_U @ U + self.Uf_p @ p

    def speeds(self, U, p) -> np.ndarray:
        """Predicted own speeds ``v_1 .. v_K`` [m/s]."""
        return self.V_U @ U + self.V_p @ p

    def cost(self, U, p) -> float:
        """Machine cost (34) without the constant ``x_1`` term and constant offset."""
        U = np.asarray(U, dtype=float)
        return 0.5 * U @ self.H @ U + (self.Fp @ p) @ U


@functools.lru_cache(maxsize=16)
def _lower_ones(n: int) -> np.ndarray:
    """``(n, n)`` lower-triangular matrix of ones (read-only, cached)."""
    out = np.tri(n)
    out.flags.writeable = False
    return out


def _predict_reference(model: PairModel, react: HumanReaction):
    """Shared dynamics (40) by step-by-step forward substitution (reference implementation).

    Returns ``X_U (K, 2, n)``, ``X_p (K, 2, npar)``, ``Uh_U (n, n)``, ``Uh_p (n, npar)`` with
    ``x_k = X_U[k] U + X_p[k] p`` and ``u_h = Uh_U U + Uh_p p`` (Eq. (44)).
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
    for i in range(n):
        ah = alpha[i]
        # Eq. (18)/(44): u_h = K x + L U + g_h ell
        Uh_U[i] = react.K_h[i] @ X_U[i] + react.L[i]
        Uh_p[i] = react.K_h[i] @ X_p[i]
        Uh_p[i, P_GH] += react.ell[i]
        # Eq. (40): x_{k+1} = A x + B (alpha_h u_h + alpha_m u_m) + C a^p
        fu_U = ah * Uh_U[i]
        fu_U[i] += 1.0 - ah
        X_U[i + 1] = A @ X_U[i] + np.outer(B, fu_U)
        X_p[i + 1] = A @ X_p[i] + np.outer(B, ah * Uh_p[i])
        X_p[i + 1, :, P_AP + i] += C
    return X_U, X_p, Uh_U, Uh_p


def _predict(model: PairModel, react: HumanReaction):
    """Shared dynamics (40) as one block lower-bidiagonal system, solved with the transition matrix.

    ``x_{k+1} - N_k x_k = (B_{h,k} L_k + B_{m,k} e_k^T) U + B_{h,k} ell_k g_h + C a^p_k``, with
    ``N_k = A + B_{h,k} K_{h,k}`` (Eq. (23)) and ``x_1`` from ``p``; same outputs as
    :func:`_predict_reference`.
    """
    alpha = react.alpha_h
    n = alpha.size
    npar = P_AP + n
    dt = model.dt
    idx = np.arange(n)
    # (I - L_N) is the transpose of the human's backward system: its inverse is transition^T.
    # The right-hand side is nonzero only in the rows of x_1 and in the dv-rows of x_2..x_K
    # (B and C have a zero second entry), so only those columns of the inverse are needed.
    Wt = react.transition.T
    W_dv = Wt[:, 2::2]                         # response to a unit dv-increment at x_2..x_K
    bh = -alpha * dt                           # first entry of B_{h,k}; the second is 0
    RU = bh[:, None] * react.L
    RU[idx, idx] += -(1.0 - alpha) * dt        # B_{m,k} e_k^T
    XU = W_dv @ RU
    Xp = np.zeros((2 * (n + 1), npar))
    Xp[:, P_DV] = Wt[:, 0]
    Xp[:, P_GAP] = Wt[:, 1]
    Xp[:, P_GH] = W_dv @ (bh * react.ell)
    Xp[:, P_AP:] = dt * W_dv                   # C = [dt, 0]
    X_U = XU.reshape(n + 1, 2, n)
    X_p = Xp.reshape(n + 1, 2, npar)
    Uh_U = react.K_h[:, 0:1] * X_U[:n, 0] + react.K_h[:, 1:2] * X_U[:n, 1] + react.L
    Uh_p = react.K_h[:, 0:1] * X_p[:n, 0] + react.K_h[:, 1:2] * X_p[:n, 1]
    Uh_p[:, P_GH] += react.ell
    return X_U, X_p, Uh_U, Uh_p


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
    react = human_reaction(model, alpha_h, human, horizon)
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
    # Eqs. (48)-(49) derived from the recursion (MATH.md section 3): stacked F_{k+1} = S_h1 U + S_h2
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
        calBh[2 * i + 2:2 * i + 4, i] = alpha[i] * B
        calBm[2 * i + 2:2 * i + 4, i] = (1.0 - alpha[i]) * B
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
