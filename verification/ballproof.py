"""String-stability proofs that hold for every ``alpha_h`` of an interval: ball arithmetic (arb).

:mod:`verification.bounds` proves ``rho(G(exp(j theta))) <= 1`` at scan points in ``alpha_h``.
This module proves it for *every* ``alpha_h`` of an interval ``[a, b]`` and every ``theta`` of
``[theta_lo, theta_hi]``, with python-flint's arb balls (rigorous midpoint-radius intervals)
through the whole chain, an implementation independent of the floating-point one (items 1-3 live in
:mod:`verification.ballchain`, shared with the Taylor models of :mod:`verification.tmproof`):

1. **Theorem 1** (the human's reaction, Eqs. (19)-(26)) by the printed 2x2 recursion, ``F_k`` as
   an affine map of ``U_m`` (docs/conventions.md, section 3.2), with ``alpha_h`` (and, for a box
   of true drivers, the driver's ``q_v``, ``q_g``) an arb ball;
2. **Theorem 2** without active constraints: the condensed QP by step-by-step substitution of
   the shared dynamics (40) and the cost (34), and the law ``U_m = -H^{-1} F_p p`` by a ball
   solve (docs/conventions.md, section 4.2);
3. the **closed loop** of docs/simulation_loop.md (driver delay, V2V delay with ``shift_plan``,
   fusion Eq. (6), actuator lag) as ball matrices ``A, B, C, D`` (the realisation of
   :func:`verification.lti.follower_lti`, rebuilt here);
4. the **frequency response** ``G(z_i) = C (z_i I - A)^{-1} B + D`` at a grid point ``theta_i`` as
   a complex ball (acb), extended to ``|theta - theta_i| <= h`` by the resolvent bound
   ``||G(z) - G(z_i)||_2 <= h ||C R_i|| ||R_i B|| / (1 - h ||R_i||)`` (``|z - z_i| <= h``; norms
   bounded above rigorously by ``min(||X||_F, sqrt(||X||_1 ||X||_inf))`` of the entries' upper
   bounds);
5. a **Lyapunov (Stein) certificate**: a fixed exact Hermitian ``P`` (from the midpoint, in
   floating point) with ``P > 0`` and ``P - G^H P G > 0`` for *every* ``G`` of the enclosure
   proves ``rho(G) < 1`` (for an eigenvector ``G v = l v``: ``(1 - |l|^2) v^H P v > 0``).
   Positive definiteness of a ball matrix ``Q`` is proven by a floating-point Cholesky factor
   ``L`` of ``mid(Q) - s I`` and the ball residual ``E = Q - s I - L L^H``: ``||E|| < s - t``
   gives ``Q >= t I``;
6. **internal stability**: the same certificate for ``A`` (``rho(A) < 1`` for every ``alpha_h``
   of the interval).

A box that item 5 leaves open on a ``theta`` interval is tried with the **first-order form** of
:func:`_taylor_bound`: ``G`` expanded to first order in ``theta`` and ``alpha_h`` around the box
centre (ball coefficients), remainders by norm bounds, and the Stein inequality tested with the
*symmetric* sensitivities ``X^H P G_0 + G_0^H P X`` instead of ``2 ||P G_0|| ||X||``; for the
non-normal ``G`` of the platoon (``||P||`` ~ 10-30) these are 5-50 times smaller, so ``theta``
intervals may be that much wider. With balls the ``alpha_h`` width of a box is limited by the enclosure of ``dG/d alpha`` at low frequency,
where ``||(z I - A)^{-1}||`` ~ 60 (the slow modes: eigenvalues 0.95 and the cruise-speed 1):
products of norms, or of entrywise balls, overestimate the second-order variation in
``alpha_h`` by orders of magnitude (a few 1e-5 to 1e-4 wide boxes near ``theta = 0.03``).

The default ``method`` of :func:`prove_box` and :func:`prove_alpha_range` is therefore
``"taylor-model"``: the same chain (items 1-3) on Taylor models in ``alpha_h``
(:mod:`verification.tmproof`), whose boxes can be 0.04 wide over the whole band; ``"ball"`` is
the method above (faster at a single ``theta``, where the boxes near ``alpha*`` are narrow anyway).

What is proven, and under which assumptions
-------------------------------------------
For the preset's parameters as binary64 numbers (``dt = 0.1`` is the double nearest 0.1), the
linear regime (no active constraint of Theorem 2's QP, no actuator saturation, no speed clip;
the follower of :mod:`verification.lti`), a constant authority ``alpha_h`` and the chain
input/output ``w = [plan, a]`` (the monitors are not part of the claim): for every
``alpha_h`` in ``alpha_range`` the follower is internally stable (with a time-headway machine:
its relative dynamics; the cruise-speed mode, an eigenvalue exactly 1, is left out, see
:meth:`BallLTI.relative_A`) and ``rho(G(exp(j theta))) < 1`` for every ``theta`` in
``theta_range``. In ``alpha_h`` the enclosures use the mean-value form
``X(alpha) in X(alpha_c) + X'([alpha]) (alpha - alpha_c)`` (forward derivatives in balls), for
the matrices and for ``G``. Floating point enters only to *choose* certificates (``P``, Cholesky
factors, balancing scales, the midpoint's largest singular value, with a stated backward-error
allowance ``SVD_REL``); every inequality that proves is checked in ball arithmetic. The gap references enter only the affine part of the
law (``p``), not ``A, B, C, D``: the claim does not depend on them.

Low frequencies: ``G(1)`` has the eigenvalue 1 for a constant-spacing or headway platoon (a
constant acceleration offset of the predecessor is followed exactly), so ``rho -> 1`` as
``theta -> 0`` and no certificate with a margin reaches ``theta = 0``; the band is proven on
``[theta_lo, pi]`` and below ``theta_lo`` the result is sampled only (reported as such).

Boxes that fail are bisected (``theta`` first, then ``alpha_h``) until they are proven, a
floating-point witness (``rho > 1`` at a point) is found, or the budget is spent.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from hm_controller.core.controller import ControllerConfig
from hm_controller.validation import ParameterError, check_range

from .ballchain import (_Dual, _chain, _need_flint, acb, acb_mat, arb, arb_mat, available, ball,  # noqa: F401
                        no_crossing)
from .lti import LoopParams
from .tmproof import TMLTI

__all__ = ["BallLTI", "ball_lti", "ball", "certify_frequency", "certify_stability", "prove_box",
           "BoxResult", "BandProof", "prove_alpha_range", "alpha_star_band_proof", "available", "DRIVER_BOX",
           "driver_lti", "alpha_star_robust", "no_crossing", "METHODS", "TM_DEGREE"]

log = logging.getLogger(__name__)

# --- 3. the closed loop in balls -------------------------------------------------------------

@dataclass(frozen=True)
class BallLTI:
    """Ball enclosure of the follower's ``(A, B, C, D)`` over an interval of ``alpha_h``.

    Mean-value form: ``X(alpha) in X(alpha_c) + X'([alpha]) [-w, w]`` for ``X = A, B, C, D``
    (``alpha_c`` the centre, ``w`` the half-width; ``X'`` by forward differentiation in balls).

    Attributes
    ----------
    A, B, C, D : flint.arb_mat
        Enclosures over the interval, realisation of :func:`verification.lti.follower_lti` (same
        state, input and output order).
    centre : tuple of flint.arb_mat
        ``(A, B, C, D)`` at ``alpha_c`` (tight balls).
    deriv : tuple of flint.arb_mat
        ``d/d alpha_h`` of ``(A, B, C, D)`` enclosed over the interval.
    half_width : float
        ``w`` [-].
    gain : flint.arb_mat
        The unconstrained Theorem 2 law ``U_m = gain @ p`` (n, 5+n) at ``alpha_c``.
    alpha : flint.arb
        The ``alpha_h`` ball [-].
    """

    A: object
    B: object
    C: object
    D: object
    centre: tuple
    deriv: tuple
    half_width: float
    gain: object
    alpha: object
    n: int
    speed_index: int | None = None
    offset: object = None          # ball enclosing alpha - alpha_c over the interval

    def relative_A(self, A=None):
        """``A`` without the cruise-speed mode (with a speed state, :attr:`speed_index`).

        In the coordinates with ``v`` replaced by ``dv + v`` the row of that entry is exactly
        ``e^T`` (the predecessor's speed integrates ``a_in``), so ``A`` is block triangular and
        its other eigenvalues are those of the leading block: ``A_rel[i, j] = A[i, j]`` for
        ``j != 0`` and ``A[i, 0] - A[i, v]`` for ``j = 0`` (``i, j != v``).
        """
        A = self.A if A is None else A
        if self.speed_index is None:
            return A
        m = A.nrows() - 1
        out = arb_mat(m, m)
        for i in range(m):
            for j in range(m):
                out[i, j] = A[i, j] - A[i, m] if j == 0 else A[i, j]
        return out

    def bound(self, theta: float, h: float):
        """``(status, rho_mid)`` of the box ``|theta' - theta| <= h`` (:func:`_box_bound`)."""
        return _box_bound(self, theta, h)

    def point(self, theta: float) -> str:
        """Status at ``theta`` alone (:func:`_point_bound` with ``h = 0``)."""
        return _point_bound(self, theta, 0.0)[0]

    def midpoints(self) -> tuple:
        """Float midpoints of ``(A, B, C, D)``."""
        return tuple(_mid(M) for M in (self.A, self.B, self.C, self.D))


def _mid(M) -> np.ndarray:
    """Float midpoint of an arb_mat / acb_mat."""
    out = np.array([[complex(x.mid()) if isinstance(x, acb) else float(x.mid()) for x in row]
                    for row in M.tolist()])
    return out


def _union(X, Y):
    """Entrywise union of two arb_mat of one shape."""
    return arb_mat([[x.union(y) for x, y in zip(rx, ry)] for rx, ry in zip(X.tolist(), Y.tolist())])


def ball_lti(config: ControllerConfig, alpha, loop: LoopParams | None = None, driver_scale=None,
             pieces: int = 1) -> BallLTI:
    """The follower over a ball of ``alpha_h`` (and of true drivers), independent of the float chain.

    Parameters
    ----------
    config : ControllerConfig
        Controller (constraints assumed inactive).
    alpha : flint.arb or float or (float, float)
        ``alpha_h`` [-]: a ball, a point, or an interval ``(lo, hi)`` in [0, 1].
    loop : LoopParams, optional
        Driver delay, V2V delay and actuator lag.
    driver_scale : (arb, arb) or None
        The true driver (docs/conventions.md, section 8.1): multipliers (balls) of the belief's
        ``q_v`` and ``q_g`` [-]; the driver commands the first element of its own Theorem 1
        reaction to the machine's plan. ``None``: the driver is the machine's belief.
    pieces : int
        The derivative in ``alpha_h`` is enclosed over the interval as the union of its enclosures
        over ``pieces`` equal sub-intervals: the ball chain overestimates the derivative over a
        wide interval (the dependency effect of the condensed solve grows with the width), each
        narrow piece is tight, so the mean-value form of a wide box stays tight.
    """
    _need_flint()
    if not isinstance(config, ControllerConfig):
        raise ParameterError(f"config must be a ControllerConfig, got {type(config).__name__}")
    loop = LoopParams() if loop is None else loop
    if isinstance(alpha, tuple):
        lo = check_range("alpha_h lower end", alpha[0], 0.0, 1.0)
        hi = check_range("alpha_h upper end", alpha[1], lo, 1.0)
    else:
        lo = hi = check_range("alpha_h", alpha, 0.0, 1.0)
    c, w = 0.5 * (lo + hi), 0.5 * (hi - lo)
    cen = _chain(config, _Dual(arb(c), arb(1)) if w == 0.0 else arb(c), loop, driver_scale)
    sidx = cen[0].V.nrows() - 1 if getattr(config.machine, "headway", 0.0) > 0 else None
    if w == 0.0:
        mats = tuple(M.V for M in cen[:4])
        return BallLTI(*mats, centre=mats, deriv=tuple(M.D for M in cen[:4]), half_width=0.0, gain=cen[4].V,
                       alpha=arb(c), n=config.horizon - 1, speed_index=sidx)
    edges = np.linspace(lo, hi, max(int(pieces), 1) + 1)
    edges[0], edges[-1] = lo, hi
    deriv = None
    for a, b in zip(edges[:-1], edges[1:]):     # derivative enclosure: union over the sub-boxes
        d = tuple(M.D for M in _chain(config, _Dual(ball(a, b), arb(1)), loop, driver_scale)[:4])
        deriv = d if deriv is None else tuple(_union(X, Y) for X, Y in zip(deriv, d))
    rw = ball(lo, hi) - arb(c)                  # encloses alpha - alpha_c exactly
    mats = tuple(X.V + Y * rw for X, Y in zip(cen[:4], deriv))
    return BallLTI(*mats, centre=tuple(M.V for M in cen[:4]), deriv=deriv, half_width=w,
                   gain=cen[4].V, alpha=ball(lo, hi), n=config.horizon - 1, speed_index=sidx, offset=rw)


# --- 4./5. frequency certificates --------------------------------------------------------------

#: Relative bound on the error of a floating-point largest singular value (the SVD is backward
#: stable: the computed value is exact for a matrix within ``p(n) eps ||X||``; ``p(n) <= 1e5`` here).
SVD_REL = 1e-10


def _norm_ub(M) -> float:
    """Upper bound of the spectral norm of a ball matrix (or a float array).

    ``min(||X||_F, sqrt(||X||_1 ||X||_inf))`` of the entries' upper moduli, and, for a ball
    matrix, ``sigma_max(mid) (1 + SVD_REL) + ||rad||_F`` (Weyl), whichever is smaller.
    """
    if isinstance(M, np.ndarray):
        a = np.abs(M)
        best = math.inf
    else:
        ent = M.tolist()
        mid = np.array([[complex(x.mid()) if isinstance(x, acb) else float(x.mid()) for x in row] for row in ent])
        rad = np.array([[float(x.rad()) for x in row] for row in ent]) * (1.0 + 1e-12)
        a = np.abs(mid) + rad
        best = float(np.linalg.norm(mid, 2)) * (1.0 + SVD_REL) + math.sqrt(float(np.sum(rad * rad)))
    fro = math.sqrt(float(np.sum(a * a)))
    one = float(np.max(np.sum(a, axis=0)))
    inf = float(np.max(np.sum(a, axis=1)))
    return (1.0 + 1e-12) * min(fro, math.sqrt(one * inf), best) + 1e-300


def _to_acb(X: np.ndarray):
    """An exact complex ball matrix from a float (complex) array."""
    return acb_mat([[acb(complex(v).real, complex(v).imag) for v in row] for row in np.asarray(X)])


def _psd_at_least(Q, Qc: np.ndarray, tau: float) -> bool:
    """Proof that every Hermitian matrix in the ball ``Q`` satisfies ``Q >= tau I`` (``Qc``: its midpoint)."""
    Qc = 0.5 * (Qc + Qc.conj().T)
    lam = float(np.linalg.eigvalsh(Qc)[0])
    if not lam > tau:
        return False
    s = 0.5 * (lam + tau)
    try:
        Lf = np.linalg.cholesky(Qc - s * np.eye(Qc.shape[0]))
    except np.linalg.LinAlgError:
        return False
    Lb = _to_acb(Lf)
    m = Qc.shape[0]
    E = Q - Lb * Lb.transpose().conjugate()
    for i in range(m):
        E[i, i] = E[i, i] - s
    e = arb(_norm_ub(E))
    return bool(arb(s) - e > arb(tau))


def _lyapunov_stable(A) -> bool:
    """Proof that ``rho(A) < 1`` for every ``A`` of the ball (Lyapunov ``P > 0``, ``P - A^T P A > 0``)."""
    Am = _mid(A)
    try:
        P = sla.solve_discrete_lyapunov(Am.T, np.eye(Am.shape[0]))
    except (np.linalg.LinAlgError, ValueError):
        return False
    P = 0.5 * (P + P.T)
    if not np.all(np.isfinite(P)) or not _psd_at_least(_to_acb(P), P.astype(complex), 0.0):
        return False
    Pb = arb_mat(P.tolist())
    Q = Pb - A.transpose() * Pb * A
    return _psd_at_least(acb_mat(Q), _mid(Q).astype(complex), 0.0)


def _resolvent(A, theta: float):
    """``(exp(j theta) I - A)^{-1}`` as an acb ball matrix (raises ZeroDivisionError if not proven invertible)."""
    th = arb(theta)
    z = acb(th.cos(), th.sin())
    M = -acb_mat(A)
    for i in range(M.nrows()):
        M[i, i] = M[i, i] + z
    return M.inv()


def certify_stability(bsys: BallLTI, max_intervals: int = 4000) -> bool:
    """Proof that ``rho(A(alpha)) < 1`` for every ``alpha_h`` of ``bsys`` (module docstring item 6).

    At the centre a Lyapunov certificate; over the interval, continuity of the eigenvalues in
    ``alpha_h``: none crosses the unit circle because ``exp(j theta) I - A`` is proven invertible
    for every ``A`` of the enclosure and every ``theta`` in ``[0, pi]`` (``A`` is real), on
    intervals ``|theta - theta_i| <= h`` with ``h ||(z_i I - A)^{-1}|| < 1``.
    """
    if not _lyapunov_stable(bsys.relative_A(bsys.centre[0])):
        return False
    A_box = bsys.relative_A()
    if bsys.half_width == 0.0 or _lyapunov_stable(A_box):     # one P for the whole box, when it exists
        return True

    def norm(theta):
        try:
            return _norm_ub(_resolvent(A_box, theta))
        except ZeroDivisionError:
            return math.inf
    return no_crossing(norm, max_intervals)


def _stein(G, Gc: np.ndarray):
    """``(P, P G, P - G^H P G)`` for the exact ``P`` of the float Lyapunov equation of ``Gc`` (the
    midpoint of the ball ``G``), with ``P > 0`` proven; ``None`` if it cannot be had."""
    try:
        P = sla.solve_discrete_lyapunov(Gc.conj().T, np.eye(Gc.shape[0]))
    except (np.linalg.LinAlgError, ValueError):
        return None
    P = 0.5 * (P + P.conj().T)
    if not np.all(np.isfinite(P)) or not _psd_at_least(_to_acb(P), P, 0.0):
        return None
    Pb = _to_acb(P)
    PG = Pb * G
    return P, PG, Pb - G.transpose().conjugate() * PG


def _point_bound(bsys: BallLTI, theta: float, h: float, balance: bool = True):
    """Certificate data at ``theta`` [rad/sample] for ``|theta' - theta| <= h``.

    Returns ``(status, rho_mid)``: ``status`` ``"proven"`` (``rho < 1`` on the whole box),
    ``"witness"`` (``rho(mid G) > 1`` clearly, a floating-point sample) or ``"open"``.
    """
    Bc, Cc, Dc = (acb_mat(X) for X in bsys.centre[1:])
    try:
        Rc = _resolvent(bsys.centre[0], theta)
        R = Rc if bsys.half_width == 0.0 else _resolvent(bsys.A, theta)
    except ZeroDivisionError:
        return "open", float("nan")
    G = Cc * Rc * Bc + Dc
    if bsys.half_width == 0.0:
        CR, RB = Cc * Rc, Rc * Bc
    else:
        # mean-value form: G(z, alpha) in G(z, alpha_c) + G'(z, [alpha]) [-w, w],
        # G' = C' R B + C R A' R B + C R B' + D' with R = (z I - A)^{-1} over the interval
        dA, dB, dC, dD = (acb_mat(X) for X in bsys.deriv)
        B_, C_ = acb_mat(bsys.B), acb_mat(bsys.C)
        CR, RB = C_ * R, R * B_
        dG = dC * RB + CR * dA * RB + CR * dB + dD
        G = G + dG * acb(bsys.offset)
    Gc = _mid(G).astype(complex)
    rho = float(np.max(np.abs(np.linalg.eigvals(Gc))))
    if rho > 1.0 + 1e-9:
        return "witness", rho
    if balance:
        # same spectrum, better-conditioned certificate: S^{-1} G S with S diagonal powers of 2 (exact)
        sc = sla.matrix_balance(Gc, permute=False, separate=True)[1][0]
        S, Si = _to_acb(np.diag(sc)), _to_acb(np.diag(1.0 / sc))
        G, CR, RB = Si * G * S, Si * CR, RB * S
        Gc = _mid(G).astype(complex)
    if h > 0:
        r_n = _norm_ub(R)
        if h * r_n >= 1.0:
            return "open", rho
        eps = h * _norm_ub(CR) * _norm_ub(RB) / (1.0 - h * r_n) * (1 + 1e-12)
    else:
        eps = 0.0
    st = _stein(G, Gc)
    if st is None:
        return "open", rho
    P, PG, Q = st
    tau = 2.0 * _norm_ub(PG) * eps + _norm_ub(P) * eps * eps
    tau = tau * (1 + 1e-12)
    return ("proven" if _psd_at_least(Q, _mid(Q).astype(complex), tau) else "open"), rho


def _taylor_bound(bsys: BallLTI, theta: float, h: float, balance: bool = True):
    """Stein certificate with first-order expansions in ``theta`` and ``alpha_h`` (one box).

    With ``s = theta' - theta`` (``|s| <= h``), ``t = alpha - alpha_c`` (``|t| <= w``) and the
    centre's ``R = (z I - A_c)^{-1}``, ``G(alpha, theta') = G_0 + t D + s G_s + r``:

    * ``G_0 = C_c R B_c + D_c`` and ``G_s = -j z C_c R^2 B_c`` (tight balls at the centre);
    * ``D = C' R B + C R A' R B + C R B' + D'`` with the centre's ``C, R, B`` and the derivative
      balls ``X'`` over the box (mean value form per real component); the deviation of the
      factors over the box (``||R(xi) - R|| <= ||R||^2 e_A / (1 - ||R|| e_A)``, ``e_A = w ||A'||``)
      enters ``r`` through ``prod(||X_i|| + e_i) - prod(||X_i||)``;
    * ``r`` also holds ``t s dG_s/d alpha`` (norm bound) and the ``theta`` remainder from the
      resolvent identity ``R(z') = R - delta R^2 + delta^2 R^3 - delta^3 R^3 R(z')`` (``delta = z' - z``,
      ``|delta| <= |s|``, ``|delta - j z s| <= s^2 / 2``):
      ``s^2 (||C R^2 B|| / 2 + ||C R^3 B|| + h ||C R^3|| ||R B|| / (1 - h ||R||))`` at every ``alpha``.

    For the exact ``P`` (float Lyapunov solution of the balanced ``G_0``),
    ``Q = P - G^H P G = Q_0 - (Delta^H P G_0 + G_0^H P Delta) - Delta^H P Delta``; the first-order part
    uses the symmetric sensitivities ``S_X = X^H P G_0 + G_0^H P X`` (balls), much smaller than
    ``2 ||P G_0|| ||X||`` for the non-normal ``G`` of the platoon:
    ``tau = w ||S_D|| + h ||S_s|| + 2 ||P G_0|| rho_r + ||P|| (w ||D|| + h ||G_s|| + rho_r)^2``
    (``rho_r >= ||r||``). ``Q_0 >= tau I`` (proven in balls) and ``P > 0`` prove ``rho(G) < 1`` on
    the box.

    Returns ``(status, rho_mid)`` as :func:`_point_bound`.
    """
    B0, C0, D0 = (acb_mat(X) for X in bsys.centre[1:])
    try:
        R0 = _resolvent(bsys.centre[0], theta)
    except ZeroDivisionError:
        return "open", float("nan")
    CR, RB = C0 * R0, R0 * B0
    G0 = CR * B0 + D0
    Gc = _mid(G0).astype(complex)
    rho = float(np.max(np.abs(np.linalg.eigvals(Gc))))
    if rho > 1.0 + 1e-9:
        return "witness", rho
    w = 0.0 if bsys.half_width == 0.0 else (float(abs(bsys.offset.mid())) + float(bsys.offset.rad())) * (1 + 1e-12)
    nR, nB, nC = _norm_ub(R0), _norm_ub(B0), _norm_ub(C0)
    eR = eB = eC = 0.0
    terms, rem = [], 0.0                         # (X, radius): Delta = sum radius X + r, ||r|| <= rem

    def pd(fs):                                  # ||prod X_i(xi) - prod X_i|| from ||X_i|| and ||X_i(xi) - X_i||
        return math.prod(a + e for a, e in fs) - math.prod(a for a, _ in fs)

    if w > 0:
        dA, dB, dC, dD = (acb_mat(X) for X in bsys.deriv)
        ndA, ndB, ndC = _norm_ub(dA), _norm_ub(dB), _norm_ub(dC)
        eA = w * ndA
        if nR * eA >= 0.5:
            return "open", rho
        eR, eB, eC = nR * nR * eA / (1.0 - nR * eA), w * ndB, w * ndC
        terms.append((dC * RB + CR * dA * RB + CR * dB + dD, w))
        rem += w * (pd([(ndC, 0.0), (nR, eR), (nB, eB)]) + pd([(nC, eC), (nR, eR), (ndA, 0.0), (nR, eR), (nB, eB)])
                    + pd([(nC, eC), (nR, eR), (ndB, 0.0)]))
    if h > 0:
        th = arb(theta)
        jz = acb(th.cos(), th.sin()) * acb(0, 1)
        CR2 = CR * R0
        CR3 = CR2 * R0
        terms.append((-jz * (CR2 * B0), h))
        nRx = nR + eR
        if h * nRx >= 0.5:
            return "open", rho
        if w > 0:                                # t s dG_s/d alpha: centre factors (ball) + deviation (norms)
            RdAR = R0 * dA * R0
            terms.append((-jz * (dC * R0 * RB + C0 * RdAR * RB + CR * RdAR * B0 + CR2 * dB), w * h))
            rem += w * h * (pd([(ndC, 0.0), (nR, eR), (nR, eR), (nB, eB)])
                            + 2.0 * pd([(nC, eC), (nR, eR), (ndA, 0.0), (nR, eR), (nR, eR), (nB, eB)])
                            + pd([(nC, eC), (nR, eR), (nR, eR), (ndB, 0.0)]))
        c2 = _norm_ub(CR2 * B0) + pd([(nC, eC), (nR, eR), (nR, eR), (nB, eB)])
        c3 = _norm_ub(CR3 * B0) + pd([(nC, eC), (nR, eR), (nR, eR), (nR, eR), (nB, eB)])
        c3r = _norm_ub(CR3) + pd([(nC, eC), (nR, eR), (nR, eR), (nR, eR)])
        crb = _norm_ub(RB) + pd([(nR, eR), (nB, eB)])
        rem += h * h * (0.5 * c2 + c3 + h * c3r * crb / (1.0 - h * nRx))
    rem *= 1 + 1e-12
    if balance:
        # same spectrum, better-conditioned certificate: S^{-1} G S with S diagonal powers of 2 (exact);
        # the norm bound of the remainder is scaled by cond(S)
        sc = sla.matrix_balance(Gc, permute=False, separate=True)[1][0]
        S, Si = _to_acb(np.diag(sc)), _to_acb(np.diag(1.0 / sc))
        G0 = Si * G0 * S
        terms = [(Si * X * S, r) for X, r in terms]
        rem *= float(np.max(sc) / np.min(sc))
        Gc = _mid(G0).astype(complex)
    st = _stein(G0, Gc)
    if st is None:
        return "open", rho
    P, PG, Q = st
    lin, delta = 2.0 * _norm_ub(PG) * rem, rem
    for X, r in terms:
        XPG = X.transpose().conjugate() * PG
        lin += r * _norm_ub(XPG + XPG.transpose().conjugate())
        delta += r * _norm_ub(X)
    tau = (lin + _norm_ub(P) * delta * delta) * (1 + 1e-12)
    return ("proven" if _psd_at_least(Q, _mid(Q).astype(complex), tau) else "open"), rho

def _box_bound(bsys: BallLTI, theta: float, h: float):
    """The two certificates of one box: the entrywise ball form :func:`_point_bound`, then, if it
    stays open on a ``theta`` interval, the first-order form :func:`_taylor_bound` (which proves
    wider ``theta`` intervals where the margin is large; at a single ``theta`` it adds nothing)."""
    st, rho = _point_bound(bsys, theta, h)
    return (st, rho) if st != "open" or h == 0.0 else _taylor_bound(bsys, theta, h)

@dataclass(frozen=True)
class BoxResult:
    """Outcome of :func:`prove_box` on ``alpha in [alpha_lo, alpha_hi]``, ``theta in [theta_lo, theta_hi]``.

    Attributes
    ----------
    status : str
        ``"proven"``, ``"witness"`` (``rho > 1`` at a sample: floating point, not a proof of
        violation), ``"unstable"`` (internal stability not proven) or ``"undecided"``.
    witness_theta : float or None
        Frequency [rad/sample] of a witness or of the first interval that stayed open.
    max_rho_mid : float
        Largest ``rho`` at the grid midpoints [-] (sampled).
    evaluations : int
        Number of ball frequency evaluations.
    """

    alpha_lo: float
    alpha_hi: float
    theta_lo: float
    theta_hi: float
    status: str
    witness_theta: float | None
    max_rho_mid: float
    evaluations: int

    def to_dict(self) -> dict:
        """JSON-ready mapping."""
        return dict(vars(self))


#: Relative ``theta`` half-width below which an open interval of an ``alpha`` box is tested at its
#: centre frequency alone (:func:`certify_frequency`).
ALPHA_LIMITED = 0.02


def certify_frequency(bsys, theta_lo: float, theta_hi: float, n0: int = 64, min_width: float = 1e-7,
                      max_evaluations: int = 4000, deadline: float | None = None, edges=None,
                      leaves: list | None = None):
    """Prove ``rho(G(exp(j theta))) < 1`` on ``[theta_lo, theta_hi]`` for every system of ``bsys``.

    Intervals (log-spaced edges below 0.05 rad/sample) are bisected until proven. Returns
    ``(status, witness_theta, max_rho_mid, evaluations)``; ``"undecided"`` when the budget
    (``max_evaluations``, or ``deadline`` on :func:`time.perf_counter`) is spent. ``edges``: an
    initial partition of ``[theta_lo, theta_hi]`` instead (e.g. the proven intervals of a
    neighbouring ``alpha`` box: fewer intervals fail before they are split); the proven intervals
    are appended to ``leaves``.
    """
    if theta_hi == theta_lo:
        st, rho = bsys.bound(theta_lo, 0.0)
        return ("proven" if st == "proven" else st if st == "witness" else "undecided"), \
            (None if st == "proven" else theta_lo), rho, 1
    if edges is None:
        lo_edge = max(theta_lo, 1e-6)
        k_log = n0 // 3 if lo_edge < 0.05 else 0
        e_log = np.geomspace(lo_edge, min(0.05, theta_hi), k_log + 1) if k_log else np.array([theta_lo])
        e_lin = np.linspace(max(0.05, theta_lo), theta_hi, n0 - k_log + 1) if theta_hi > 0.05 else np.array([theta_hi])
        edges = np.concatenate([e_log, e_lin])
    edges = np.unique(np.clip(np.concatenate([[theta_lo], np.asarray(edges, dtype=float), [theta_hi]]),
                              theta_lo, theta_hi))
    stack = list(zip(edges[:-1], edges[1:]))[::-1]
    n_eval, rho_max = 0, 0.0
    while stack:
        a, b = stack.pop()
        if n_eval >= max_evaluations or (deadline is not None and time.perf_counter() > deadline):
            return "undecided", float(a), rho_max, n_eval
        # h slightly inflated: the float centre +- h covers [a, b] (and the true pi above the float pi)
        c, h = 0.5 * (a + b), 0.5 * (b - a) * (1.0 + 1e-9) + 1e-15
        st, rho = bsys.bound(c, h)
        n_eval += 1
        rho_max = max(rho_max, rho) if rho == rho else rho_max
        if st == "proven":
            if leaves is not None:
                leaves.append((float(a), float(b)))
            continue
        if st == "witness":
            return "witness", float(c), rho_max, n_eval
        if h < min_width:
            return "undecided", float(c), rho_max, n_eval
        if bsys.half_width > 0.0 and h < ALPHA_LIMITED * c:
            # narrow in theta and still open: if even the single frequency c is not proven for the
            # alpha box, splitting theta cannot help (the alpha box is too wide), so stop early
            n_eval += 1
            if bsys.point(c) != "proven":
                return "undecided", float(c), rho_max, n_eval
        stack += [(c, b), (a, c)]
    return "proven", None, rho_max, n_eval


#: Methods of :func:`prove_box`: Taylor models in ``alpha_h`` (:mod:`verification.tmproof`, the
#: default) or the ball chain with the mean-value form of this module.
METHODS = ("taylor-model", "ball")
#: Degree of the Taylor models in ``alpha_h`` [-].
TM_DEGREE = 8


def _system(config, loop, alpha_lo, alpha_hi, driver_scale, method):
    """The follower over ``[alpha_lo, alpha_hi]`` for ``method`` (None if the Taylor models cannot
    be had on so wide a box: a divisor or the condensed Hessian not proven away from 0)."""
    if method not in METHODS:
        raise ParameterError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if method == "ball":
        return ball_lti(config, (alpha_lo, alpha_hi), loop, _driver_balls(driver_scale))
    try:
        return TMLTI(config, loop, alpha_lo, alpha_hi, TM_DEGREE, _driver_balls(driver_scale))
    except ZeroDivisionError:
        return None


def _driver_balls(driver_scale):
    return None if driver_scale is None else (ball(*driver_scale[0]), ball(*driver_scale[1]))


def prove_box(config: ControllerConfig, loop: LoopParams, alpha_lo: float, alpha_hi: float, theta_lo: float,
              theta_hi: float, driver_scale=None, max_evaluations: int = 4000, stability: bool = True,
              deadline: float | None = None, theta_edges=None, leaves: list | None = None,
              method: str = "taylor-model") -> BoxResult:
    """Prove internal stability and ``rho < 1`` on one ``alpha`` x ``theta`` box (a map function).

    ``driver_scale``: ``((sv_lo, sv_hi), (sg_lo, sg_hi))`` multipliers of the true driver's
    ``q_v``, ``q_g`` or ``None`` (the belief). Independent boxes can be evaluated anywhere.
    ``stability=False`` leaves internal stability to the caller (:func:`prove_stability`).
    ``theta_edges``, ``leaves``: as ``edges``, ``leaves`` of :func:`certify_frequency`.
    ``method``: one of :data:`METHODS`.
    """
    bsys = _system(config, loop, alpha_lo, alpha_hi, driver_scale, method)
    if bsys is None:
        return BoxResult(alpha_lo, alpha_hi, theta_lo, theta_hi, "undecided", theta_lo, float("nan"), 0)
    st, wt, rmax, ne = certify_frequency(bsys, theta_lo, theta_hi, max_evaluations=max_evaluations, deadline=deadline,
                                         edges=theta_edges, leaves=leaves)
    if stability and st == "proven" and not _stable(bsys):   # the costlier proof only when needed
        st = "unstable"
    return BoxResult(alpha_lo, alpha_hi, theta_lo, theta_hi, st, wt, rmax, ne)


def _stable(bsys) -> bool:
    return certify_stability(bsys) if isinstance(bsys, BallLTI) else bsys.stable()


@dataclass(frozen=True)
class BandProof:
    """Result of :func:`prove_alpha_range`: what was proven, continuously in ``alpha_h``.

    Attributes
    ----------
    alpha_range : (float, float) or None
        ``[0, a]``: every ``alpha_h`` in it is proven (``None``: not even ``alpha_h = 0``).
    theta_range : (float, float)
        Frequencies [rad/sample] of the claim.
    boxes : list of dict
        Every box evaluated (:class:`BoxResult`).
    failure : dict or None
        The first box above ``alpha_range`` that was not proven.
    seconds : float
        Wall time [s].
    """

    alpha_range: tuple | None
    theta_range: tuple
    boxes: list = field(default_factory=list)
    failure: dict | None = None
    seconds: float = 0.0
    evaluations: int = 0

    def to_dict(self) -> dict:
        """JSON-ready mapping (``boxes`` summarised by their count)."""
        return {"alpha_range": None if self.alpha_range is None else list(self.alpha_range),
                "theta_range": list(self.theta_range), "n_boxes": len(self.boxes), "failure": self.failure,
                "seconds": self.seconds, "evaluations": self.evaluations}


def prove_stability(config: ControllerConfig, loop: LoopParams, alpha_lo: float, alpha_hi: float,
                    driver_scale=None, method: str = "taylor-model") -> bool:
    """Proof of internal stability for every ``alpha_h`` in ``[alpha_lo, alpha_hi]`` (:func:`certify_stability`
    or :meth:`verification.tmproof.TMLTI.stable`)."""
    bsys = _system(config, loop, alpha_lo, alpha_hi, driver_scale, method)
    return bsys is not None and _stable(bsys)


def _sweep(args) -> dict:
    """Map function: prove ``[lo, hi]`` upwards from ``lo`` with an adaptive box width.

    A proven box doubles the next width (up to ``width``), a box that is not proven is halved,
    down to ``min_width``; the sweep stops at a box that fails at ``min_width`` (or a witness)
    or when ``budget_s`` is spent. Returns ``{"top": a or None, "boxes": [...], "failure": ...}``:
    ``[lo, a]`` is covered by proven boxes without a gap.
    """
    config, loop, lo, hi, theta_lo, theta_hi, width, min_width, driver_scale, max_ev, until, method = args
    # ``until``: wall-clock deadline (time.time) shared by all pieces, wherever they run
    budget_s = None if until is None else until - time.time()
    t0 = time.perf_counter()
    a, w, boxes, failure = lo, min(width, hi - lo), [], None
    if hi == lo:
        res = prove_box(config, loop, lo, lo, theta_lo, theta_hi, driver_scale, max_ev, method=method)
        return {"top": lo if res.status == "proven" else None, "boxes": [res.to_dict()],
                "failure": None if res.status == "proven" else res.to_dict()}
    stable_to, ws = lo, min(width, hi - lo)     # internal stability: its own (wider) alpha boxes
    edges = None
    while a < hi:
        if budget_s is not None and time.perf_counter() - t0 > budget_s:
            failure = {"alpha_lo": float(a), "alpha_hi": float(min(a + w, hi)), "status": "budget spent"}
            break
        b = min(a + w, hi)
        if hi - b < 0.25 * min_width:
            b = hi
        leaves: list = []
        res = prove_box(config, loop, a, b, theta_lo, theta_hi, driver_scale, max_ev, stability=False,
                        deadline=None if budget_s is None else t0 + budget_s, theta_edges=edges, leaves=leaves,
                        method=method)
        if res.status == "proven" and theta_hi > theta_lo:   # the next box starts from this partition
            edges = [lo_ for lo_, _ in sorted(leaves)][1:]
        while res.status == "proven" and stable_to < b:
            top = min(stable_to + ws, hi)
            if prove_stability(config, loop, stable_to, top, driver_scale, method):
                stable_to, ws = top, min(2.0 * ws, width)
            elif ws > min_width:
                ws = max(0.5 * ws, min_width)
            else:
                res = BoxResult(a, b, theta_lo, theta_hi, "unstable", None, res.max_rho_mid, res.evaluations)
        boxes.append(res.to_dict())
        if res.status == "proven":
            a = b
            w = min(1.5 * w, width)
        elif res.status in ("witness", "unstable") or w <= min_width:
            failure = res.to_dict()
            break
        else:
            w = max(0.5 * w, min_width)
    return {"top": float(a) if a > lo or (failure is None and boxes) else None, "boxes": boxes, "failure": failure}


def prove_alpha_range(config: ControllerConfig, loop: LoopParams, alpha_hi: float, theta_lo: float,
                      theta_hi: float = math.pi, width: float | None = None, min_width: float = 2e-4,
                      driver_scale=None, mapper=map, max_evaluations: int = 4000,
                      budget_s: float | None = None, chunks: int = 1, spacing: str = "uniform",
                      method: str = "taylor-model") -> BandProof:
    """Cover ``[0, alpha_hi]`` by proven ``alpha`` boxes (an adaptive sweep upwards, :func:`_sweep`).

    The claim is the largest ``[0, a]`` covered without a gap. ``chunks`` independent pieces of
    ``[0, alpha_hi]`` are swept by ``mapper`` (``map``, or a distributed map with the same
    signature); the claim joins them from 0 up to the first piece that stops early.
    ``budget_s`` [s] bounds the whole proof, all pieces together (a wall-clock deadline: pieces
    that start after it stop at once; the claim is then what was proven in time).
    ``width``: the widest ``alpha`` box (default 0.04 with Taylor models, 0.02 with balls);
    ``method``: one of :data:`METHODS`.
    ``spacing``: ``"uniform"`` pieces, or ``"top"``: pieces narrower towards ``alpha_hi`` (equal
    steps in the square root of the distance to it), where the boxes that a proof near ``alpha*``
    needs are narrower, so that the pieces take similar times.
    """
    _need_flint()
    alpha_hi = check_range("alpha_hi", alpha_hi, 0.0, 1.0)
    if spacing not in ("uniform", "top"):
        raise ParameterError(f"spacing must be 'uniform' or 'top', got {spacing!r}")
    t0 = time.perf_counter()
    k = max(int(chunks), 1)
    if spacing == "top":
        edges = alpha_hi * (1.0 - (1.0 - np.arange(k + 1) / k) ** 2)
    else:
        edges = np.linspace(0.0, alpha_hi, k + 1)
    edges[0], edges[-1] = 0.0, alpha_hi
    if method not in METHODS:
        raise ParameterError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    width = (0.04 if method == "taylor-model" else 0.02) if width is None else width
    args = [(config, loop, float(a), float(b), theta_lo, theta_hi, width, min_width, driver_scale,
             max_evaluations, None if budget_s is None else time.time() + budget_s, method)
            for a, b in zip(edges[:-1], edges[1:])]
    parts = list(mapper(_sweep, args))
    boxes, top, failure = [], None, None
    for (_, _, a, b, *_), part in zip(args, parts):
        boxes += part["boxes"]
        if failure is not None:
            continue
        if part["top"] is not None and (top is None and a == 0.0 or top is not None and top >= a):
            top = part["top"]
        if part["failure"] is not None or part["top"] is None or part["top"] < b:
            failure = part["failure"] or {"alpha_lo": a, "alpha_hi": b, "status": "not proven"}
    n_eval = sum(bx["evaluations"] for bx in boxes)
    return BandProof(alpha_range=None if top is None else (0.0, float(top)), theta_range=(theta_lo, theta_hi),
                     boxes=boxes, failure=failure, seconds=time.perf_counter() - t0, evaluations=n_eval)


_METHOD_TEXT = {
    "ball": "arb ball arithmetic through Theorem 1 (2x2 recursion), the condensed Theorem 2 law, "
            "the closed loop and G(z); resolvent bound in theta, else a first-order form in theta and "
            "alpha with symmetric Stein sensitivities; Lyapunov/Stein certificate of rho(G) < 1 and of "
            "rho(A) < 1 per alpha x theta box; adaptive alpha boxes from 0 upwards",
    "taylor-model": "Taylor models of degree 8 in alpha_h (arb coefficients, rigorous remainders) through "
                    "Theorem 1 (2x2 recursion), the condensed Theorem 2 law and the closed loop; per "
                    "alpha x theta box the resolvent as a series in alpha with a residual bound, the resolvent "
                    "identity in theta, binary64 products with rounding-error bounds; the affine part of G "
                    "tested at the box corners with a Stein certificate of rho(G) < 1, the rest by norms; "
                    "rho(A) < 1 by a Lyapunov certificate at the corners; adaptive alpha boxes from 0 upwards",
}


def alpha_star_band_proof(config: ControllerConfig, loop: LoopParams, alpha_target: float | None,
                          theta_lo: float, theta_hi: float = math.pi, **kw) -> dict:
    """``alpha_star_band_proof`` of ``verify.json`` for the float ``alpha_target`` (or ``None``)."""
    if alpha_target is None:
        return {"alpha_range": None, "theta_range": [theta_lo, theta_hi], "continuous_in_alpha": False,
                "method": "none: the floating-point criterion already fails at alpha_h = 0 (a witness), "
                          "so there is no alpha interval to prove", "value": None}
    bp = prove_alpha_range(config, loop, alpha_target, theta_lo, theta_hi, **kw)
    return {"alpha_range": None if bp.alpha_range is None else list(bp.alpha_range),
            "theta_range": [theta_lo, theta_hi], "continuous_in_alpha": bp.alpha_range is not None,
            "method": _METHOD_TEXT[kw.get("method", "taylor-model")],
            "value": None if bp.alpha_range is None else bp.alpha_range[1], "detail": bp.to_dict()}


# --- robust alpha*: a box of true drivers ----------------------------------------------------

#: The box of true drivers around the belief: reaction delay [s] and multipliers of the belief's
#: ``q_v`` and ``q_g`` (``r`` fixed, so these are ``q_v/r`` and ``q_g/r``) [-]. The gap reference
#: (``gap_ref`` +- 20 %) enters only the affine part of the law, not ``A, B, C, D``.
DRIVER_BOX = {"reaction_delay_s": (0.5, 1.0), "q_v_scale": (0.5, 2.0), "q_g_scale": (0.5, 2.0),
              "gap_ref_scale": (0.8, 1.2)}


def driver_lti(config: ControllerConfig, alpha_h: float, loop: LoopParams, q_v_scale: float = 1.0,
               q_g_scale: float = 1.0):
    """Float follower (midpoints of :func:`ball_lti`) with a true driver apart from the belief.

    The driver commands the first element of its own Theorem 1 reaction (weights ``q_v``, ``q_g``
    of the belief times the scales) to the machine's plan (docs/conventions.md, section 8.1).
    Returns a :class:`verification.lti.FollowerLTI` without monitor outputs (zeros).
    """
    from .lti import FollowerLTI
    b = ball_lti(config, alpha_h, loop, (arb(q_v_scale), arb(q_g_scale)))
    A, B, C, D = b.midpoints()
    ns, nw = A.shape[0], B.shape[1]
    return FollowerLTI(config=config, alpha_h=float(alpha_h), loop=loop, A=A, B=B, C=C, D=D,
                       e_x=np.zeros(ns), e_y=np.zeros(nw), Cm=np.zeros((6, ns)), Dm=np.zeros((6, nw)),
                       e_m=np.zeros(6), speed_index=b.speed_index)


def _corner_value(args):
    """Map function: ``(rho at theta0, sampled sup rho over the band, theta of the sup)`` of one driver."""
    from .bounds import band_sup
    from .frequency import response_at
    config, loop, alpha_h, delay, sv, sg, theta0 = args
    sys = driver_lti(config, alpha_h, LoopParams(delay, loop.v2v_delay, loop.tau_a), sv, sg)
    r0 = float(np.max(np.abs(np.linalg.eigvals(response_at(sys, [theta0])[0]))))
    sup, where = band_sup(sys)
    return r0, sup, where


def alpha_star_robust(config: ControllerConfig, loop: LoopParams, theta0: float, box: dict | None = None,
                      scan_step: float = 0.05, tol: float = 5e-3, mapper=map) -> dict:
    """Largest ``alpha_h`` with every corner driver of ``box`` string stable (SAMPLED, a witness).

    Drivers: every reaction delay of the box in whole steps and the corners of the ``q_v``,
    ``q_g`` multipliers; for each ``alpha`` the corners are independent (``mapper``). Criteria:
    ``rho(G(exp(j theta0))) <= 1`` (Case 2 frequency) and the sampled band supremum
    (:func:`verification.bounds.band_sup`) ``<= 1``. The worst driver at the first failing
    ``alpha`` is the witness. This is a sampled result (corners, frequency grid), not a proof.
    """
    box = dict(DRIVER_BOX if box is None else box)
    dt = config.dt
    d0, d1 = box["reaction_delay_s"]
    delays = list(range(int(math.ceil(d0 / dt - 1e-9)), int(math.floor(d1 / dt + 1e-9)) + 1))
    corners = [(r, sv, sg) for r in delays for sv in box["q_v_scale"] for sg in box["q_g_scale"]]
    t0 = time.perf_counter()

    memo: dict = {}

    def worst(a):
        if a not in memo:     # both criteria come from the same evaluations
            memo[a] = list(mapper(_corner_value, [(config, loop, a, r, sv, sg, theta0) for r, sv, sg in corners]))
        vals = memo[a]
        i0 = int(np.argmax([v[0] for v in vals]))
        ib = int(np.argmax([v[1] for v in vals]))
        return vals, i0, ib

    out = {}
    for key, idx in (("theta0", 0), ("band", 1)):
        lo, hi, wit = None, None, None
        a = 0.0
        while a <= 1.0 + 1e-12:
            vals, i0, ib = worst(a)
            i = i0 if idx == 0 else ib
            if vals[i][idx] <= 1.0:
                lo = a
                a = round(a + scan_step, 10)
            else:
                hi = a
                break
        if lo is not None and hi is not None:
            while hi - lo > tol:
                m = 0.5 * (lo + hi)
                vals, i0, ib = worst(m)
                i = i0 if idx == 0 else ib
                if vals[i][idx] <= 1.0:
                    lo = m
                else:
                    hi = m
        if hi is not None:
            vals, i0, ib = worst(hi)
            i = i0 if idx == 0 else ib
            r, sv, sg = corners[i]
            wit = {"alpha_h": hi, "reaction_delay_s": r * dt, "q_v_scale": sv, "q_g_scale": sg,
                   "rho": vals[i][idx], "theta": theta0 if idx == 0 else vals[i][2]}
        out[key] = {"value": lo, "witness": wit}
    return {"box": box, "value": out["band"]["value"], "witness": out["band"]["witness"],
            "theta0": out["theta0"], "drivers": len(corners), "sampled": True,
            "method": "sampled: every reaction delay of the box (whole steps) x the q_v/q_g multiplier corners, "
                      "rho at the Case 2 frequency and the grid band supremum; the worst driver at the first "
                      "failing alpha_h is the witness; gap_ref does not enter A, B, C, D (affine part only)",
            "seconds": time.perf_counter() - t0}
