"""Ball enclosures of the follower over an ``alpha_h`` interval (the comparison method): the chain
of :mod:`verification.proofs.chain` in arb balls with a mean-value form in ``alpha_h``.

:class:`BallLTI` implements the :class:`~verification.proofs.enclosure.Enclosure` contract
(method ``"ball"`` of :mod:`verification.proofs.sweep`). The default method, Taylor models
(:mod:`verification.proofs.taylor`), keeps the dependency on ``alpha_h`` that balls lose; this one
is kept as an independent second implementation and for comparison.

The enclosure over an interval
------------------------------
The chain runs on forward derivatives (:class:`verification.proofs.chain.Dual`): at the centre
``alpha_c`` it gives tight balls of ``X(alpha_c)`` for ``X = A, B, C, D``, over the interval (a
ball ``[alpha]``) balls of ``X'([alpha])``, and the mean-value form
``X(alpha) in X(alpha_c) + X'([alpha]) (alpha - alpha_c)`` encloses ``X`` on the whole interval.
A wide interval overestimates ``X'`` (the dependency effect of the condensed solve grows with the
width), so ``X'`` may be enclosed as the union over ``pieces`` narrower sub-intervals.

The frequency response and its certificates
-------------------------------------------
``G(z_i) = C (z_i I - A)^{-1} B + D`` at ``z_i = exp(j theta_i)`` is a complex ball (acb); in
``alpha_h`` the mean-value form ``G' = C' R B + C R A' R B + C R B' + D'`` with ``R`` over the
interval. Two certificates of one ``alpha`` x ``theta`` box (:meth:`BallLTI.bound`):

1. the **entrywise form** (:func:`entrywise_bound`): ``G`` at ``theta_i`` as a ball, extended to
   ``|theta - theta_i| <= h`` by the resolvent bound
   ``||G(z) - G(z_i)||_2 <= h ||C R_i|| ||R_i B|| / (1 - h ||R_i||)`` (``|z - z_i| <= h``; norm
   bounds of :func:`verification.proofs.intervals.norm_upper`), and a Stein certificate
   ``P - G^H P G >= tau I`` with ``tau = 2 ||P G|| eps + ||P|| eps^2``
   (:mod:`verification.proofs.certificates`);
2. where that stays open on a ``theta`` interval, the **first-order form**
   (:func:`first_order_bound`): ``G`` expanded to first order in ``theta`` and ``alpha_h`` around
   the box centre (ball coefficients), remainders by norm bounds, and the Stein inequality tested
   with the *symmetric* sensitivities ``X^H P G_0 + G_0^H P X`` instead of
   ``2 ||P G_0|| ||X||``; for the non-normal ``G`` of the platoon (``||P||`` ~ 10-30) these are
   5-50 times smaller, so ``theta`` intervals may be that much wider.

Both balance ``G`` first (``S^{-1} G S`` with ``S`` diagonal powers of two: the same spectrum,
a better-conditioned certificate). Internal stability (:func:`certify_stability`): a Lyapunov
certificate at the centre and, over the interval, the arc cover of
:func:`verification.proofs.certificates.no_crossing`.

Limits
------
The ``alpha_h`` width of a box is limited by the enclosure of ``dG/d alpha`` at low frequency,
where ``||(z I - A)^{-1}||`` ~ 60 (the slow modes: eigenvalues 0.95 and the cruise-speed 1):
products of norms, or of entrywise balls, overestimate the second-order variation in ``alpha_h``
by orders of magnitude (boxes a few 1e-5 to 1e-4 wide near ``theta = 0.03``), against 0.04 with
Taylor models. At a single ``theta``, where the boxes near ``alpha*`` are narrow anyway, balls are
faster.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from hm_controller.core.controller import ControllerConfig
from hm_controller.validation import ParameterError, check_range

from ..lti import LoopParams
from .certificates import lyapunov_stable, no_crossing, psd_at_least, stein_ball
from .chain import Dual, follower_chain
from .enclosure import WITNESS_MARGIN, Enclosure
from .intervals import acb, acb_mat, arb, arb_mat, ball, midpoint, norm_upper, require_flint, to_acb

__all__ = ["BallLTI", "ball_lti", "resolvent", "entrywise_bound", "first_order_bound", "certify_stability"]


@dataclass(frozen=True)
class BallLTI(Enclosure):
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
    n : int
        Length of the plan ``n = K - 1`` (the horizon less one).
    speed_index : int or None
        The own-speed state of a time-headway follower (the last), else ``None``.
    offset : flint.arb or None
        A ball enclosing ``alpha - alpha_c`` over the interval (``None`` for a point).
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
    offset: object = None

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

    def midpoints(self) -> tuple:
        """Float midpoints of ``(A, B, C, D)``."""
        return tuple(midpoint(M) for M in (self.A, self.B, self.C, self.D))

    def _bound_impl(self, theta: float, h: float):
        """The entrywise form (:func:`entrywise_bound`), then, if it stays open on a ``theta``
        interval, the first-order form (:func:`first_order_bound`), which proves wider ``theta``
        intervals where the margin is large; at a single ``theta`` it adds nothing."""
        st, rho = entrywise_bound(self, theta, h)
        return (st, rho) if st != "open" or h == 0.0 else first_order_bound(self, theta, h)

    def _stable_impl(self, max_intervals: int) -> bool:
        """:func:`certify_stability`."""
        return certify_stability(self, max_intervals)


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

    Returns
    -------
    BallLTI
        The enclosure (module docstring).
    """
    require_flint()
    if not isinstance(config, ControllerConfig):
        raise ParameterError(f"config must be a ControllerConfig, got {type(config).__name__}")
    loop = LoopParams() if loop is None else loop
    if isinstance(alpha, tuple):
        lo = check_range("alpha_h lower end", alpha[0], 0.0, 1.0)
        hi = check_range("alpha_h upper end", alpha[1], lo, 1.0)
    else:
        lo = hi = check_range("alpha_h", alpha, 0.0, 1.0)
    c, w = 0.5 * (lo + hi), 0.5 * (hi - lo)
    cen = follower_chain(config, Dual(arb(c), arb(1)) if w == 0.0 else arb(c), loop, driver_scale)
    sidx = cen[0].V.nrows() - 1 if getattr(config.machine, "headway", 0.0) > 0 else None
    if w == 0.0:
        mats = tuple(M.V for M in cen[:4])
        return BallLTI(*mats, centre=mats, deriv=tuple(M.D for M in cen[:4]), half_width=0.0, gain=cen[4].V,
                       alpha=arb(c), n=config.horizon - 1, speed_index=sidx)
    edges = np.linspace(lo, hi, max(int(pieces), 1) + 1)
    edges[0], edges[-1] = lo, hi
    deriv = None
    for a, b in zip(edges[:-1], edges[1:]):     # derivative enclosure: union over the sub-boxes
        d = tuple(M.D for M in follower_chain(config, Dual(ball(a, b), arb(1)), loop, driver_scale)[:4])
        deriv = d if deriv is None else tuple(_union(X, Y) for X, Y in zip(deriv, d))
    rw = ball(lo, hi) - arb(c)                  # encloses alpha - alpha_c exactly
    mats = tuple(X.V + Y * rw for X, Y in zip(cen[:4], deriv))
    return BallLTI(*mats, centre=tuple(M.V for M in cen[:4]), deriv=deriv, half_width=w,
                   gain=cen[4].V, alpha=ball(lo, hi), n=config.horizon - 1, speed_index=sidx, offset=rw)


# --- the frequency response and its certificates ------------------------------------------

def resolvent(A, theta: float):
    """``(exp(j theta) I - A)^{-1}`` as an acb ball matrix (raises ZeroDivisionError if not proven invertible)."""
    th = arb(theta)
    z = acb(th.cos(), th.sin())
    M = -acb_mat(A)
    for i in range(M.nrows()):
        M[i, i] = M[i, i] + z
    return M.inv()


def certify_stability(bsys: BallLTI, max_intervals: int = 4000) -> bool:
    """Proof that ``rho(A(alpha)) < 1`` for every ``alpha_h`` of ``bsys`` (its relative dynamics).

    At the centre a Lyapunov certificate; over the interval, continuity of the eigenvalues in
    ``alpha_h``: none crosses the unit circle because ``exp(j theta) I - A`` is proven invertible
    for every ``A`` of the enclosure and every ``theta`` in ``[0, pi]`` (``A`` is real), on
    intervals ``|theta - theta_i| <= h`` with ``h ||(z_i I - A)^{-1}|| < 1``.
    """
    if not lyapunov_stable(bsys.relative_A(bsys.centre[0])):
        return False
    A_box = bsys.relative_A()
    if bsys.half_width == 0.0 or lyapunov_stable(A_box):     # one P for the whole box, when it exists
        return True

    def norm(theta):
        try:
            return norm_upper(resolvent(A_box, theta))
        except ZeroDivisionError:
            return math.inf
    return no_crossing(norm, max_intervals)


def entrywise_bound(bsys: BallLTI, theta: float, h: float, balance: bool = True):
    """The entrywise form (module docstring, item 1) at ``theta`` [rad/sample] for
    ``|theta' - theta| <= h`` [rad/sample] and every ``alpha_h`` of ``bsys``.

    Returns ``(status, rho_mid)`` as :meth:`verification.proofs.enclosure.Enclosure.bound`:
    ``"proven"`` (``rho < 1`` on the whole box), ``"witness"`` (``rho(mid G) > 1`` clearly, a
    floating-point sample) or ``"open"``.
    """
    Bc, Cc, Dc = (acb_mat(X) for X in bsys.centre[1:])
    try:
        Rc = resolvent(bsys.centre[0], theta)
        R = Rc if bsys.half_width == 0.0 else resolvent(bsys.A, theta)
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
    Gc = midpoint(G).astype(complex)
    rho = float(np.max(np.abs(np.linalg.eigvals(Gc))))
    if rho > 1.0 + WITNESS_MARGIN:
        return "witness", rho
    if balance:
        # same spectrum, better-conditioned certificate: S^{-1} G S with S diagonal powers of 2 (exact)
        sc = sla.matrix_balance(Gc, permute=False, separate=True)[1][0]
        S, Si = to_acb(np.diag(sc)), to_acb(np.diag(1.0 / sc))
        G, CR, RB = Si * G * S, Si * CR, RB * S
        Gc = midpoint(G).astype(complex)
    if h > 0:
        r_n = norm_upper(R)
        if h * r_n >= 1.0:
            return "open", rho
        eps = h * norm_upper(CR) * norm_upper(RB) / (1.0 - h * r_n) * (1 + 1e-12)
    else:
        eps = 0.0
    st = stein_ball(G, Gc)
    if st is None:
        return "open", rho
    P, PG, Q = st
    tau = 2.0 * norm_upper(PG) * eps + norm_upper(P) * eps * eps
    tau = tau * (1 + 1e-12)
    return ("proven" if psd_at_least(Q, midpoint(Q).astype(complex), tau) else "open"), rho


def first_order_bound(bsys: BallLTI, theta: float, h: float, balance: bool = True):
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

    Returns ``(status, rho_mid)`` as :func:`entrywise_bound`.
    """
    B0, C0, D0 = (acb_mat(X) for X in bsys.centre[1:])
    try:
        R0 = resolvent(bsys.centre[0], theta)
    except ZeroDivisionError:
        return "open", float("nan")
    CR, RB = C0 * R0, R0 * B0
    G0 = CR * B0 + D0
    Gc = midpoint(G0).astype(complex)
    rho = float(np.max(np.abs(np.linalg.eigvals(Gc))))
    if rho > 1.0 + WITNESS_MARGIN:
        return "witness", rho
    w = 0.0 if bsys.half_width == 0.0 else (float(abs(bsys.offset.mid())) + float(bsys.offset.rad())) * (1 + 1e-12)
    nR, nB, nC = norm_upper(R0), norm_upper(B0), norm_upper(C0)
    eR = eB = eC = 0.0
    terms, rem = [], 0.0                         # (X, radius): Delta = sum radius X + r, ||r|| <= rem

    def pd(fs):                                  # ||prod X_i(xi) - prod X_i|| from ||X_i|| and ||X_i(xi) - X_i||
        return math.prod(a + e for a, e in fs) - math.prod(a for a, _ in fs)

    if w > 0:
        dA, dB, dC, dD = (acb_mat(X) for X in bsys.deriv)
        ndA, ndB, ndC = norm_upper(dA), norm_upper(dB), norm_upper(dC)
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
        c2 = norm_upper(CR2 * B0) + pd([(nC, eC), (nR, eR), (nR, eR), (nB, eB)])
        c3 = norm_upper(CR3 * B0) + pd([(nC, eC), (nR, eR), (nR, eR), (nR, eR), (nB, eB)])
        c3r = norm_upper(CR3) + pd([(nC, eC), (nR, eR), (nR, eR), (nR, eR)])
        crb = norm_upper(RB) + pd([(nR, eR), (nB, eB)])
        rem += h * h * (0.5 * c2 + c3 + h * c3r * crb / (1.0 - h * nRx))
    rem *= 1 + 1e-12
    if balance:
        # same spectrum, better-conditioned certificate: S^{-1} G S with S diagonal powers of 2 (exact);
        # the norm bound of the remainder is scaled by cond(S)
        sc = sla.matrix_balance(Gc, permute=False, separate=True)[1][0]
        S, Si = to_acb(np.diag(sc)), to_acb(np.diag(1.0 / sc))
        G0 = Si * G0 * S
        terms = [(Si * X * S, r) for X, r in terms]
        rem *= float(np.max(sc) / np.min(sc))
        Gc = midpoint(G0).astype(complex)
    st = stein_ball(G0, Gc)
    if st is None:
        return "open", rho
    P, PG, Q = st
    lin, delta = 2.0 * norm_upper(PG) * rem, rem
    for X, r in terms:
        XPG = X.transpose().conjugate() * PG
        lin += r * norm_upper(XPG + XPG.transpose().conjugate())
        delta += r * norm_upper(X)
    tau = (lin + norm_upper(P) * delta * delta) * (1 + 1e-12)
    return ("proven" if psd_at_least(Q, midpoint(Q).astype(complex), tau) else "open"), rho
